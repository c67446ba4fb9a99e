"""Where am I in the course: every exercise check's outcome, kept in the learner's course folder.

Each public check of :mod:`lfteach.exercises` carries its notebook and exercise
number through :func:`exercise` (``@exercise("01", 1)`` above ``def
check_body_to_wheel``; ``tools/tag_exercises.py`` writes these from the solution
notebooks). When the check runs, the :class:`~lfteach.exercises.Feedback` it
returns is appended to :data:`PROGRESS_FILE` in the course folder and returned
unchanged. Nothing leaves the machine.

**Where is the course folder?** The folder that ``lfteach lab`` made holds its
record ``.lfteach-course.json`` (:mod:`lfteach.coursefolder`). A notebook's kernel
runs in the notebook's own folder (``<course>/exercises/``), so
:func:`find_course_folder` walks up from the current folder, at most
:data:`MAX_LEVELS_UP` folders, to the first one holding the record; failing that
it takes the folder named by the environment variable ``LFTEACH_COURSE_DIR``
(which ``lfteach lab`` sets) if the current folder is inside it. When there is no
course folder, nothing is recorded and nothing is said: the notebooks also run in
the repository under nbval, which must never get a progress file.

**The file** is a log of JSON lines, one record per check run, appended and never
rewritten::

    {"v": 1, "time": "2025-03-02T14:05:31+01:00", "notebook": "01", "exercise": 1,
     "check": "check_body_to_wheel", "status": "incorrect", "name": "body_to_wheel",
     "message": "for (0.55, 0.333333, 0.05, 0.3) expected [10., 12.], got [12., 10.].",
     "mistake": "left and right are swapped: ...", "folder": "exercises"}

(one line in the file). ``status`` is the feedback's (``"correct"``,
``"incorrect"``, ``"not attempted"``), ``message`` its message (when incorrect,
the first line: what failed), ``mistake`` the rest (the mistake the check named,
or null),
``folder`` where the notebook ran, relative to the course folder: checks run in
``solutions/`` are kept but not counted as the learner's.

**Why concurrent notebooks lose no record.** Each record is one ``os.write`` of
one whole line on a file opened with ``O_APPEND``: the kernel moves the offset
to the end of the file and writes in one step, so two kernels appending at once
each get their own place; a line is never written over and never lands inside
another (on a local POSIX file system; on a network file system or on Windows
interleaving is possible, though rare, and such a line is skipped on reading).
Nothing ever reads, edits and rewrites the file, so there is no lost update. A
line cut short (a full disk) is skipped on reading with one warning, and the next
record starts on a fresh line.

**Recording never raises** into the learner's notebook: an unwritable folder or
file gives one warning line on stderr (once per kernel) and the check's feedback
as usual.

``lfteach progress`` (and :func:`show_progress` in notebook 00) turns the log into
a table per notebook; ``lfteach info`` (:func:`show_setup`) prints the setup an
instructor asks for first.

Examples
--------
>>> import tempfile
>>> from lfteach.coursefolder import prepare_course
>>> course = Path(tempfile.mkdtemp()) / "course"
>>> _ = prepare_course(course)
>>> class Fb(NamedTuple):  # what a check returns: lfteach.exercises.Feedback
...     status: str
...     exercise: str
...     message: str
>>> record("01", 1, Fb("incorrect", "body_to_wheel", "expected 1, got 2.\\nthe sign is flipped"),
...        folder=course)["mistake"]
'the sign is flipped'
>>> report = progress_report(course)
>>> report["notebooks"][0]["exercises"][0]["status"], report["next"]["notebook"]
('wrong', '01')
"""

from __future__ import annotations

import contextvars
import datetime as _dt
import functools
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from lfteach.coursefolder import COURSE_ENV, RECORD

__all__ = [
    "COURSE_ENV",
    "MAX_LEVELS_UP",
    "PROGRESS_FILE",
    "SETUP_PACKAGES",
    "Exercise",
    "ListedExercise",
    "course_copy_status",
    "exercise",
    "find_course_folder",
    "listed_exercises",
    "progress_report",
    "progress_table",
    "read_records",
    "record",
    "reset_progress",
    "setup_report",
    "setup_table",
    "show_progress",
    "show_setup",
]

#: The progress log, in the course folder.
PROGRESS_FILE = ".lfteach-progress.jsonl"
#: How many folders above the current one :func:`find_course_folder` looks.
MAX_LEVELS_UP = 3
#: The packages whose versions ``lfteach info`` reports (besides lfteach and Python).
SETUP_PACKAGES = ("numpy", "matplotlib", "ipywidgets", "jupyterlab", "filterpy", "nbval")

_FORMAT = 1
_STATUSES = ("correct", "incorrect", "not attempted")
#: What the table calls an exercise, from its records.
PASSED, WRONG, NOT_ATTEMPTED = "passed", "wrong", "not attempted"
_MAX_TEXT = 400  # characters of a message kept in a record
_HEADING = re.compile(r"^### Exercise (\d+)(?: \(([^)]*)\))?:[ \t]*(.*?)[ \t]*$", re.M)

# Only the outermost decorated check of a call records (a check that calls another records once).
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("lfteach_check_depth", default=0)
# The warnings already given in this process (a kernel says each at most once).
_WARNED: set[str] = set()
# The progress files already looked over for damaged lines in this process.
_LOOKED_OVER: set[str] = set()


# ------------------------------------------------------------------ tagging and recording
class Exercise(NamedTuple):
    """Which exercise a check belongs to: the notebook's number (``"01"``, ``"02b"``) and the exercise's."""

    notebook: str
    number: int


def exercise(notebook: str, number: int) -> Callable[[Callable], Callable]:
    """Decorator: record every run of a check as exercise ``number`` of notebook ``notebook``.

    Parameters
    ----------
    notebook : str
        The notebook's number in :data:`lfteach.course.COURSE` (``"01"``, ``"02b"``).
    number : int
        The exercise's number in that notebook (its ``### Exercise N`` heading), from 1.

    Returns
    -------
    callable
        A decorator. The decorated check returns what the check returns, unchanged;
        if that is a feedback (``status``, ``exercise``, ``message``) and the current
        folder is inside a course folder, the outcome is appended to its progress
        file. Recording never raises: a problem is one warning line on stderr. The
        tag is the wrapper's ``lfteach_exercise`` attribute; a check tagged again
        gets the new tag (not two).

    Raises
    ------
    ValueError
        ``notebook`` is not in the course map or ``number`` is not a whole number >= 1.

    Examples
    --------
    >>> @exercise("01", 1)
    ... def check_answer(value):
    ...     return ("correct", "answer", "42 is right.")
    >>> check_answer(42)  # outside a course folder: nothing recorded
    ('correct', 'answer', '42 is right.')
    >>> check_answer.lfteach_exercise, check_answer.__name__
    (Exercise(notebook='01', number=1), 'check_answer')
    """
    from lfteach.course import lesson

    lesson(notebook)  # ValueError for a notebook the course does not have
    if isinstance(number, bool) or not isinstance(number, int) or number < 1:
        raise ValueError(f"number must be a whole number >= 1, got {number!r}")
    tag = Exercise(lesson(notebook).number, number)

    def decorate(check: Callable) -> Callable:
        check = getattr(check, "__wrapped__", check) if hasattr(check, "lfteach_exercise") else check

        @functools.wraps(check)
        def recorded_check(*args, **kwargs):
            depth = _DEPTH.get()
            token = _DEPTH.set(depth + 1)
            try:
                feedback = check(*args, **kwargs)
            finally:
                _DEPTH.reset(token)
            if depth == 0:
                _record_quietly(tag, check.__name__, feedback)
            return feedback

        recorded_check.lfteach_exercise = tag
        return recorded_check

    return decorate


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:  # a folder we may not look into is no course folder
        return False


def find_course_folder(start=None, environ=None) -> Path | None:
    """The course folder the current folder (or ``start``) is in, or None.

    The first of ``start`` and the :data:`MAX_LEVELS_UP` folders above it that
    holds ``.lfteach-course.json``; failing that, the folder named by the
    environment variable :data:`COURSE_ENV` (``lfteach lab`` sets it), if it holds
    the record and ``start`` is inside it.

    Examples
    --------
    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp()).resolve()
    >>> (root / "exercises").mkdir()
    >>> find_course_folder(root / "exercises", environ={}) is None
    True
    >>> _ = (root / RECORD).write_text("{}")
    >>> find_course_folder(root / "exercises", environ={}) == root
    True
    """
    try:
        here = Path(start if start is not None else Path.cwd()).resolve()
    except OSError:  # the current folder was removed
        return None
    for folder in [here, *here.parents][: MAX_LEVELS_UP + 1]:
        if _is_file(folder / RECORD):
            return folder
    named = (os.environ if environ is None else environ).get(COURSE_ENV)
    if named:
        try:
            root = Path(named).resolve()
        except (OSError, RuntimeError):
            return None
        if _is_file(root / RECORD) and here.is_relative_to(root):
            return root
    return None


def _text(value, limit: int = _MAX_TEXT) -> str:
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."


def _where(folder: Path) -> str:
    """The current folder relative to the course folder (``"exercises"``), or ``""``."""
    try:
        rel = Path.cwd().resolve().relative_to(folder.resolve())
    except (OSError, ValueError):
        return ""
    return "" if rel == Path(".") else rel.as_posix()


def record(notebook: str, number: int, feedback, *, check: str | None = None, folder=None,
           now: _dt.datetime | None = None) -> dict | None:
    """Append one check's outcome to the course folder's progress file.

    Parameters
    ----------
    notebook : str
        The notebook's number (``"01"``).
    number : int
        The exercise's number.
    feedback : Feedback
        What the check returned (``status``, ``exercise``, ``message``).
    check : str, optional
        The check function's name (``"check_body_to_wheel"``).
    folder : str or os.PathLike, optional
        The course folder (default: :func:`find_course_folder`).
    now : datetime, optional
        The time of the record (default: now, local time).

    Returns
    -------
    dict or None
        The record written; None (nothing written) when there is no course folder
        or ``feedback`` is not a check's feedback.

    Raises
    ------
    OSError
        The progress file cannot be written (the decorator turns this into a warning).
    """
    status = getattr(feedback, "status", None)
    if status not in _STATUSES:
        return None
    folder = find_course_folder() if folder is None else Path(folder)
    if folder is None:
        return None
    lines = str(getattr(feedback, "message", "")).strip().splitlines() or [""]
    named = status == "incorrect" and len(lines) > 1  # what failed, then the mistake the check named
    message = lines[0] if status == "incorrect" else " ".join(lines)
    mistake = _text(" ".join(lines[1:])) if named else None
    rec = {
        "v": _FORMAT,
        "time": (now or _dt.datetime.now()).astimezone().isoformat(timespec="seconds"),
        "notebook": str(notebook),
        "exercise": int(number),
        "check": check,
        "status": status,
        "name": _text(getattr(feedback, "exercise", ""), 100),
        "message": _text(message),
        "mistake": mistake or None,
        "folder": _where(folder),
    }
    _append(folder / PROGRESS_FILE, rec)
    return rec


def _append(path: Path, rec: dict) -> None:
    """One record: one line, one ``os.write``, on a file opened with ``O_APPEND`` (the module docstring)."""
    data = (json.dumps(rec, ensure_ascii=False, separators=(", ", ": ")) + "\n").encode("utf-8")
    flags = os.O_RDWR | os.O_APPEND | os.O_CREAT | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags, 0o644)
    try:
        size = os.fstat(fd).st_size
        if size and _last_byte(fd, size) != b"\n":
            data = b"\n" + data  # a line cut short before: start on a fresh one
        written = os.write(fd, data)
        if written != len(data):
            raise OSError(f"only {written} of {len(data)} bytes written (is the disk full?)")
    finally:
        os.close(fd)


def _last_byte(fd: int, size: int) -> bytes:
    if hasattr(os, "pread"):
        return os.pread(fd, 1, size - 1)
    os.lseek(fd, size - 1, os.SEEK_SET)  # pragma: no cover - Windows: O_APPEND writes go to the end anyway
    return os.read(fd, 1)  # pragma: no cover


def _warn_once(key: str, text: str, stream=None) -> None:
    if key in _WARNED:
        return
    _WARNED.add(key)
    print(f"lfteach: {text}", file=stream or sys.stderr)


def _record_quietly(tag: Exercise, check: str, feedback) -> None:
    """:func:`record` for the decorator: never raises; a problem is one warning line, once per process."""
    path = None
    try:
        folder = find_course_folder()
        if folder is None:
            return
        path = folder / PROGRESS_FILE
        if record(tag.notebook, tag.number, feedback, check=check, folder=folder) is None:
            return
        if str(path) not in _LOOKED_OVER:
            _LOOKED_OVER.add(str(path))
            _, skipped = read_records(path)
            if skipped:
                _warn_once(f"damaged {path}", _damaged_text(path, skipped))
    except OSError as exc:
        where = exc.filename or path
        reason = exc.strerror or str(exc)
        _warn_once(f"write {where}", f"your progress is not being recorded ({where}: {reason}); the checks "
                                     "work as usual")
    except Exception as exc:  # recording must never break a learner's check
        why = f"{type(exc).__name__}: {exc}"
        _warn_once(f"error {type(exc).__name__}", f"your progress is not being recorded ({why}); the checks "
                                                  "work as usual")


def _damaged_text(path, skipped: int) -> str:
    return (f"{path}: {skipped} damaged line(s) skipped; the rest of your progress is read, and new "
            "checks are recorded, as usual")


def _valid(rec) -> bool:
    return (isinstance(rec, dict) and isinstance(rec.get("notebook"), str)
            and isinstance(rec.get("exercise"), int) and not isinstance(rec.get("exercise"), bool)
            and rec.get("status") in _STATUSES)


def read_records(path) -> tuple[list[dict], int]:
    """The records of a progress file, in the order they were written, and how many lines were skipped.

    A missing file has no records. A line that is not a record (damaged, cut
    short) is skipped and counted; blank lines are not counted.

    Raises
    ------
    OSError
        The file exists and cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / PROGRESS_FILE
    >>> _ = p.write_text('{"notebook": "01", "exercise": 1, "status": "correct"}\\n{"notebo\\n')
    >>> records, skipped = read_records(p)
    >>> len(records), skipped
    (1, 1)
    """
    path = Path(path)
    if not path.exists():
        return [], 0
    records, skipped = [], 0
    for raw in path.read_bytes().split(b"\n"):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            skipped += 1
            continue
        if _valid(rec):
            records.append(rec)
        else:
            skipped += 1
    return records, skipped


def reset_progress(folder) -> int:
    """Remove the course folder's progress file; how many records it held (0 if there was none).

    Raises
    ------
    OSError
        It cannot be removed.
    """
    path = Path(folder) / PROGRESS_FILE
    if not path.exists() and not path.is_symlink():
        return 0
    try:
        n = len(read_records(path)[0])
    except OSError:
        n = 0
    path.unlink()
    return n


# ------------------------------------------------------------------ the course's exercises
class ListedExercise(NamedTuple):
    """One ``### Exercise N (kind): title`` heading of a solution notebook."""

    number: int
    kind: str | None
    title: str


def listed_exercises(notebook) -> list[ListedExercise]:
    """The exercises a notebook lists under its ``### Exercise N`` headings, in order.

    Raises
    ------
    OSError, ValueError
        The notebook cannot be read or is not a notebook.

    Examples
    --------
    >>> from lfteach.coursefolder import course_source
    >>> listed_exercises(course_source().files["solutions/01-kinematics.ipynb"])[0]
    ListedExercise(number=1, kind='warm-up', title='wheel speeds for a wanted motion')
    """
    nb = json.loads(Path(notebook).read_text(encoding="utf-8"))
    found: dict[int, ListedExercise] = {}
    for cell in nb["cells"]:
        if cell.get("cell_type") != "markdown":
            continue
        src = cell.get("source", "")
        text = "".join(src) if isinstance(src, list) else str(src)
        for n, kind, title in _HEADING.findall(text):
            found.setdefault(int(n), ListedExercise(int(n), kind or None, title))
    return list(found.values())


def _solution_notebook(folder: Path | None, slug: str) -> tuple[Path | None, str]:
    """The solution notebook listing a lesson's exercises: the course folder's, else the installed one."""
    if folder is not None:
        mine = folder / "solutions" / f"{slug}.ipynb"
        if _is_file(mine):
            return mine, "course folder"
    try:
        from lfteach.coursefolder import course_source

        theirs = course_source().folder("solutions") / f"{slug}.ipynb"
    except (FileNotFoundError, ValueError):
        return None, ""
    return (theirs, "installed") if _is_file(theirs) else (None, "")


# ------------------------------------------------------------------ progress
def _exercise_state(recs: list[dict]) -> dict[str, Any]:
    passed = any(r["status"] == "correct" for r in recs)
    wrong = [r for r in recs if r["status"] == "incorrect"]
    if passed:
        status, mistake = PASSED, None
    elif wrong:
        status, mistake = WRONG, wrong[-1].get("mistake") or wrong[-1].get("message") or "wrong"
    else:
        status, mistake = NOT_ATTEMPTED, None
    return {
        "status": status,
        "runs": len(recs),
        "last_run": recs[-1].get("time") if recs else None,
        "last_mistake": mistake,
    }


def progress_report(folder) -> dict[str, Any]:
    """A learner's progress in a course folder, notebook by notebook (``lfteach progress --json``).

    Parameters
    ----------
    folder : str or os.PathLike
        The course folder.

    Returns
    -------
    dict
        ``course_folder``, ``progress_file``; ``checks`` (runs counted), ``not_counted``
        (runs in ``solutions/``, and runs of exercises no notebook lists), ``skipped_lines``
        (damaged lines); ``last_check`` (time or None); ``notebooks``: one entry per notebook
        with exercises, in course order: ``notebook``, ``slug``, ``title``, ``passed``,
        ``total``, ``started``, ``finished``, ``listed_in`` (``"course folder"`` or
        ``"installed"``: whose solution notebook lists the exercises) and ``exercises``, each
        ``exercise``, ``kind``, ``title``, ``status`` (``"passed"``, ``"wrong"`` or ``"not
        attempted"``), ``runs``, ``last_run``, ``last_mistake``; ``next``: the first notebook in
        course order with an unfinished exercise (``notebook``, ``slug``, ``title``, ``exercise``,
        ``path``, ``in_course_folder``), or None when all are done; ``warnings``: lines to show.

    Raises
    ------
    OSError
        The progress file exists and cannot be read.
    """
    from lfteach.course import COURSE

    folder = Path(folder)
    path = folder / PROGRESS_FILE
    records, skipped = read_records(path)
    warnings = [_damaged_text(path, skipped)] if skipped else []
    counted = [r for r in records if not str(r.get("folder") or "").startswith("solutions")]
    by_exercise: dict[tuple[str, int], list[dict]] = {}
    for r in counted:
        by_exercise.setdefault((r["notebook"], r["exercise"]), []).append(r)
    notebooks, used, next_up = [], 0, None
    for les in COURSE:
        nb_path, listed_in = _solution_notebook(folder, les.slug)
        if nb_path is None:
            continue
        try:
            listed = listed_exercises(nb_path)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            warnings.append(f"{nb_path}: cannot list its exercises ({exc})")
            continue
        if not listed:
            continue
        exercises = []
        for ex in listed:
            recs = by_exercise.get((les.number, ex.number), [])
            used += len(recs)
            exercises.append({"exercise": ex.number, "kind": ex.kind, "title": ex.title,
                              **_exercise_state(recs)})
        passed = sum(e["status"] == PASSED for e in exercises)
        entry = {
            "notebook": les.number, "slug": les.slug, "title": les.title, "passed": passed,
            "total": len(exercises), "started": any(e["runs"] for e in exercises),
            "finished": passed == len(exercises), "listed_in": listed_in, "exercises": exercises,
        }  # fmt: skip
        notebooks.append(entry)
        if next_up is None and not entry["finished"]:
            first = next(e for e in exercises if e["status"] != PASSED)
            name = f"exercises/{les.slug}.ipynb"
            next_up = {"notebook": les.number, "slug": les.slug, "title": les.title,
                       "exercise": first["exercise"], "exercise_title": first["title"], "path": name,
                       "in_course_folder": _is_file(folder / name)}
    return {
        "format": _FORMAT,
        "course_folder": str(folder),
        "progress_file": str(path),
        "checks": used,
        "not_counted": len(records) - used,
        "skipped_lines": skipped,
        "last_check": records[-1].get("time") if records else None,
        "notebooks": notebooks,
        "next": next_up,
        "warnings": warnings,
    }


def _cut(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 3].rstrip() + "..."


def progress_table(report: dict, width: int = 100) -> str:
    """The table ``lfteach progress`` prints, from :func:`progress_report`.

    One line per notebook (exercises passed / all), under a notebook a line for
    each unfinished exercise with the last mistake its check named, and the next
    notebook to open.

    Examples
    --------
    >>> ex = {"exercise": 2, "kind": "warm-up", "title": "t", "status": "wrong", "runs": 2,
    ...       "last_run": "2025-03-02T14:05:31+01:00", "last_mistake": "the sign is flipped"}
    >>> done = dict(ex, exercise=1, status="passed", last_mistake=None)
    >>> nb = {"notebook": "01", "slug": "01-kinematics", "title": "Kinematics", "passed": 1, "total": 2,
    ...       "started": True, "finished": False, "exercises": [done, ex]}
    >>> print(progress_table({"course_folder": "course", "checks": 3, "not_counted": 0,
    ...     "last_check": "2025-03-02T14:05:31+01:00", "notebooks": [nb],
    ...     "next": {"notebook": "01", "path": "exercises/01-kinematics.ipynb", "exercise": 2,
    ...              "exercise_title": "t", "in_course_folder": True}}))
    progress in course: 3 checks run, the last on 2025-03-02 14:05
    notebook         passed
    01 Kinematics       1/2
       exercise 2   wrong: the sign is flipped
    next: open exercises/01-kinematics.ipynb, exercise 2 (t)
    """
    rows = report["notebooks"]
    if report["checks"]:
        last = str(report.get("last_check") or "")
        when = f", the last on {last[:10]} {last[11:16]}" if len(last) >= 16 else ""
        head = f"progress in {report['course_folder']}: {report['checks']} checks run{when}"
    else:
        head = (f"progress in {report['course_folder']}: no checks run yet (each exercise check you run in "
                "a notebook of this folder is recorded)")
    lines = [head]
    if report.get("not_counted"):
        lines.append(f"({report['not_counted']} checks run in solutions/, or of exercises the notebooks no "
                     "longer list, are not counted)")
    names = [f"{nb['notebook']} {nb['title']}" for nb in rows]
    w = max([len("notebook"), *(len(n) for n in names)])
    lines.append(f"{'notebook'.ljust(w)}  passed")
    for name, nb in zip(names, rows, strict=True):
        state = "  done" if nb["finished"] else ("" if nb["started"] else "  not started")
        lines.append(f"{name.ljust(w)}  {nb['passed']:>3}/{nb['total']:<2}{state}".rstrip())
        if not nb["started"] or nb["finished"]:
            continue
        for ex in nb["exercises"]:
            if ex["status"] == PASSED:
                continue
            what = f"wrong: {ex['last_mistake']}" if ex["status"] == WRONG else "not attempted yet"
            lines.append(_cut(f"   exercise {ex['exercise']:<3}{what}", width))
    nxt = report.get("next")
    if nxt is None:
        lines.append("next: every exercise of the course is done" if rows else "next: no notebook lists "
                     "exercises")
    else:
        title = f" ({nxt['exercise_title']})" if nxt.get("exercise_title") else ""
        lines.append(f"next: open {nxt['path']}, exercise {nxt['exercise']}{title}")
        if not nxt.get("in_course_folder", True):
            lines.append(f"      (not in {report['course_folder']} yet: `lfteach lab --dir "
                         f"{report['course_folder']}` copies it)")
    return "\n".join(lines)


def _no_course_folder_text() -> str:
    return (f"no course folder here: none of the current folder and the {MAX_LEVELS_UP} above it holds "
            f"{RECORD} (the folder `lfteach lab` makes)")


def show_progress(folder=None) -> None:
    """Print the learner's progress table (the one-call cell of notebook 00).

    Parameters
    ----------
    folder : str or os.PathLike, optional
        The course folder (default: the one the notebook runs in, :func:`find_course_folder`).

    Examples
    --------
    >>> import tempfile
    >>> show_progress(tempfile.mkdtemp())  # doctest: +ELLIPSIS
    progress in ...: no checks run yet (each exercise check you run in a notebook of this folder is recorded)
    notebook ...
    01 Kinematics of a differential drive ...
    """
    folder = find_course_folder() if folder is None else Path(folder)
    if folder is None:
        print(f"{_no_course_folder_text()}; progress is recorded only in a course folder.")
        return
    try:
        report = progress_report(folder)
    except OSError as exc:
        print(f"lfteach: cannot read the progress in {folder} ({exc.strerror or exc})", file=sys.stderr)
        return
    for line in report["warnings"]:
        print(f"lfteach: {line}", file=sys.stderr)
    print(progress_table(report))


# ------------------------------------------------------------------ the setup banner
def _version_key(text: str) -> tuple[int, ...] | None:
    parts = re.findall(r"\d+", str(text).split("+")[0])
    return tuple(int(p) for p in parts[:3]) if parts else None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def course_copy_status(folder) -> dict[str, Any]:
    """Whether a course copy is older than the installed lfteach, from its record ``.lfteach-course.json``.

    Compares the SHA-256 the record keeps of every file lfteach wrote into the
    folder with the installed course files, and the version that made the copy
    with the installed one (the learner's own changes do not count: the record
    keeps what lfteach wrote).

    Returns
    -------
    dict
        ``status`` (``"up to date"``, ``"older"``, ``"newer"`` — made by a later lfteach — or
        ``"unknown"``), ``made_by`` (the version in the record), ``changed`` (files the
        installed lfteach has another version of), ``new`` (files it has that the copy
        lacks), ``removed`` (files of the copy it no longer has), ``detail`` (a sentence).
    """
    from lfteach import __version__
    from lfteach.coursefolder import course_source

    folder = Path(folder)
    out: dict[str, Any] = {"status": "unknown", "made_by": None, "changed": [], "new": [], "removed": []}
    try:
        data = json.loads((folder / RECORD).read_text(encoding="utf-8"))
        files = data["files"]
        if not isinstance(files, dict):
            raise TypeError("files is not a table")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        out["detail"] = f"unknown: {folder / RECORD} is unreadable ({exc})"
        return out
    out["made_by"] = str(data.get("lfteach_version", "?"))
    try:
        src = course_source()
        out["changed"] = [n for n, p in src.files.items() if n in files and files[n] != _sha256(p)]
    except (FileNotFoundError, OSError) as exc:
        out["detail"] = f"unknown: cannot read the installed course ({exc})"
        return out
    out["new"] = [n for n in src.files if n not in files]
    out["removed"] = sorted(n for n in files if n not in src.files)
    made, installed = _version_key(out["made_by"]), _version_key(__version__)
    copy_made = f"copied by lfteach {out['made_by']}"
    if not (out["changed"] or out["new"] or out["removed"]):
        out["status"] = "up to date"
        out["detail"] = f"up to date with the installed lfteach {__version__} ({copy_made})"
        return out
    counts = ", ".join(f"{len(out[k])} {what}" for k, what in (
        ("changed", "changed since"), ("new", "new"), ("removed", "no longer in lfteach")) if out[k])
    if made is not None and installed is not None and made > installed:
        out["status"] = "newer"
        out["detail"] = (f"made by a newer lfteach than the installed {__version__} ({copy_made}; "
                         f"files: {counts})")
    else:
        out["status"] = "older"
        out["detail"] = (f"older than the installed lfteach {__version__} ({copy_made}; course files: "
                         f"{counts}); `lfteach lab --dir {folder}` updates it, keeping your changes")
    return out


def setup_report(folder=None) -> dict[str, Any]:
    """The setup ``lfteach info`` prints: versions, the course folder, and whether the copy is older.

    Parameters
    ----------
    folder : str or os.PathLike, optional
        The course folder (default: :func:`find_course_folder`, else ``./lfteach-course``
        if it is one).

    Returns
    -------
    dict
        ``lfteach`` (version), ``lfteach_location``, ``python``, ``python_executable``,
        ``platform``, ``packages`` (name to version, None if not installed; read with
        :mod:`importlib.metadata`), ``course_folder`` (str or None), ``course_copy``
        (:func:`course_copy_status`, or None without a course folder).
    """
    import importlib.metadata
    import platform

    import lfteach
    from lfteach.coursefolder import DEFAULT_FOLDER

    packages: dict[str, str | None] = {}
    for name in SETUP_PACKAGES:
        try:
            packages[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            packages[name] = None
    if folder is None:
        folder = find_course_folder()
        if folder is None and _is_file(Path(DEFAULT_FOLDER) / RECORD):
            folder = Path(DEFAULT_FOLDER).resolve()
    folder = None if folder is None else Path(folder)
    return {
        "lfteach": lfteach.__version__,
        "lfteach_location": str(Path(lfteach.__file__).resolve().parent),
        "python": platform.python_version(),
        "python_executable": sys.executable,
        "platform": platform.platform(),
        "packages": packages,
        "course_folder": None if folder is None else str(folder),
        "course_copy": None if folder is None else course_copy_status(folder),
    }


def setup_table(report: dict) -> str:
    """``lfteach info``'s lines, ``name`` and value separated by at least two spaces.

    Examples
    --------
    >>> print(setup_table({"lfteach": "0.1.0", "lfteach_location": "/x/lfteach", "python": "3.11.7",
    ...     "python_executable": "/x/python", "platform": "Linux", "packages": {"numpy": "2.1.0",
    ...     "nbval": None}, "course_folder": None, "course_copy": None}))
    lfteach        0.1.0 (/x/lfteach)
    Python         3.11.7 (/x/python)
    platform       Linux
    numpy          2.1.0
    nbval          not installed
    course folder  none found (`lfteach lab` makes one; or give --dir)
    course copy    -
    """
    rows = [
        ("lfteach", f"{report['lfteach']} ({report['lfteach_location']})"),
        ("Python", f"{report['python']} ({report['python_executable']})"),
        ("platform", report["platform"]),
        *((name, version or "not installed") for name, version in report["packages"].items()),
        ("course folder", report["course_folder"] or "none found (`lfteach lab` makes one; or give --dir)"),
        ("course copy", (report["course_copy"] or {}).get("detail", "-")),
    ]
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(w)}  {v}" for k, v in rows)


def show_setup(folder=None) -> None:
    """Print the setup banner (``lfteach info``): for a cell of notebook 00, and to paste into a question.

    Examples
    --------
    >>> show_setup()  # doctest: +ELLIPSIS
    lfteach        ...
    Python         ...
    ...
    course copy    ...
    """
    print(setup_table(setup_report(folder)))
