"""The course as files: where the installed lfteach keeps it, and a learner's own copy.

The course travels with the package. A wheel of lfteach carries both notebook
sets and the data files in ``lfteach/_course/``; a clone of the repository has
the same files in ``notebooks/`` and ``data/`` (:mod:`lfteach._coursefiles`
lists them once, for both). :func:`course_source` finds whichever is there.

``lfteach lab`` never opens the installed files themselves: it copies the course
into a working folder of the learner's (:func:`prepare_course`, by default
``./lfteach-course``) and opens that. The copy records what it wrote in
``.lfteach-course.json`` (a SHA-256 of every file), so a later run can tell a
notebook the learner changed from one they never touched:

==========================  ===================================  ==================
the learner's file          the package's file                   what happens
==========================  ===================================  ==================
missing                     any                                  copied
as lfteach wrote it         the same                             nothing
as lfteach wrote it         newer                                updated
changed by the learner      the same as when it was copied       kept (it is theirs)
changed by the learner      newer                                kept, and reported;
                                                                 ``update=True``
                                                                 takes the new one
                                                                 and keeps theirs in
                                                                 ``backups/<time>/``
==========================  ===================================  ==================

A learner's change is never overwritten without ``update=True``, and never lost
with it. A folder without a readable record (made by hand, or the record
damaged) is treated the same way: every file that differs from the package's
counts as the learner's.

Examples
--------
>>> import tempfile
>>> folder = Path(tempfile.mkdtemp()) / "course"
>>> report = prepare_course(folder)
>>> report.count("copied") == len(course_source().files)
True
>>> prepare_course(folder).count("up to date") == len(course_source().files)
True
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import NamedTuple

from lfteach import __version__
from lfteach._coursefiles import PACKAGED, PARTS, files_in
from lfteach._io import atomic_file, write_text_atomic

__all__ = [
    "COURSE_ENV",
    "DEFAULT_FOLDER",
    "RECORD",
    "CourseSource",
    "FileAction",
    "PrepareReport",
    "course_source",
    "jupyter_config_dir",
    "lab_environment",
    "prepare_course",
]

#: Where ``lfteach lab`` puts the course when no ``--dir`` is given (relative to the current folder).
DEFAULT_FOLDER = "lfteach-course"
#: The record of what lfteach wrote into a course folder.
RECORD = ".lfteach-course.json"
#: The environment variable ``lfteach lab`` sets to the course folder (absolute) for JupyterLab and its
#: kernels: :func:`lfteach.progress.find_course_folder` falls back on it.
COURSE_ENV = "LFTEACH_COURSE_DIR"
_RECORD_FORMAT = 1

# what prepare_course did (or, in a dry run, would do) with one file
COPIED, UPDATED, UP_TO_DATE, YOURS, KEPT, REPLACED = (
    "copied", "updated", "up to date", "yours", "kept", "replaced",
)  # fmt: skip


class CourseSource(NamedTuple):
    """Where this installation's course files are.

    Attributes
    ----------
    kind : str
        ``"repository"`` (a clone, ``pip install -e``) or ``"package"`` (a wheel).
    root : Path
        The clone's top folder, or the package's ``_course`` folder.
    files : dict of str to Path
        Course file name (``exercises/01-kinematics.ipynb``) to its file.
    """

    kind: str
    root: Path
    files: dict[str, Path]

    def folder(self, part: str) -> Path:
        """The folder holding one part of the course (``"exercises"``, ``"solutions"`` or ``"data"``)."""
        if self.kind == "package":
            return self.root / part
        for p in PARTS:
            if p.name == part:
                return self.root / p.repository
        raise ValueError(f"part must be one of {[p.name for p in PARTS]}, got {part!r}")


def course_source() -> CourseSource:
    """The course files of this installation: the clone's if lfteach runs from one, else the wheel's.

    Raises
    ------
    FileNotFoundError
        Neither is there (an installation built without the course); the message says what to do.

    Examples
    --------
    >>> src = course_source()
    >>> "exercises/01-kinematics.ipynb" in src.files and "solutions/01-kinematics.ipynb" in src.files
    True
    """
    here = Path(__file__).resolve().parent
    repo = here.parent
    if (repo / "pyproject.toml").is_file() and (repo / "notebooks" / "exercises").is_dir():
        files = files_in(repo, "repository")
        if files:
            return CourseSource("repository", repo, files)
    packaged = here / PACKAGED
    files = files_in(packaged, "course")
    if files:
        return CourseSource("package", packaged, files)
    raise FileNotFoundError(
        f"this installation of lfteach ({here}) carries no course files: reinstall it from a wheel "
        "(pip install lfteach) or from a clone of the repository (pip install -e .)"
    )


class FileAction(NamedTuple):
    """What :func:`prepare_course` did (or would do) with one course file.

    Attributes
    ----------
    name : str
        The file's name in the course folder (``exercises/04-gps-update.ipynb``).
    action : str
        ``"copied"`` (it was missing), ``"updated"`` (untouched by the learner, newer in the
        package), ``"up to date"``, ``"yours"`` (changed by the learner, the package has
        nothing newer), ``"kept"`` (changed by the learner *and* newer in the package: not
        taken) or ``"replaced"`` (the same, with ``update=True``: the package's version
        taken, the learner's in ``backup``).
    backup : Path or None
        Where the learner's version went, for ``"replaced"``.
    """

    name: str
    action: str
    backup: Path | None = None


class PrepareReport(NamedTuple):
    """The outcome of :func:`prepare_course`.

    Attributes
    ----------
    folder : Path
        The course folder.
    actions : tuple of FileAction
        One per course file, sorted by name.
    dry_run : bool
        True if nothing was written.
    warnings : tuple of str
        Things the learner should know (a damaged record, say).
    """

    folder: Path
    actions: tuple[FileAction, ...]
    dry_run: bool
    warnings: tuple[str, ...] = ()

    def count(self, action: str) -> int:
        """How many files had this action."""
        return sum(a.action == action for a in self.actions)

    def names(self, action: str) -> list[str]:
        """The files that had this action."""
        return [a.name for a in self.actions if a.action == action]

    def lines(self) -> list[str]:
        """What happened, in a few lines for a person (the ``lfteach lab`` output)."""
        would = "would be " if self.dry_run else ""
        out = list(self.warnings)
        for action, label in ((COPIED, "copied into"), (UPDATED, "updated (you had not changed them) in")):
            if self.count(action):
                out.append(f"{self.count(action)} course files {would}{label} {self.folder}")
        kept = self.names(KEPT)
        if kept:
            out.append(
                f"kept your version of {len(kept)} file(s) that the installed lfteach has a newer "
                f"version of: {', '.join(kept)}. To take the new versions (yours are kept in "
                f"{self.folder / 'backups'}), run: lfteach lab --update --dir {self.folder}"
            )
        for a in self.actions:
            if a.action == REPLACED:
                out.append(f"{a.name}: {would}replaced by the installed version; yours {would}kept as "
                           f"{a.backup}")
        if not out:
            out.append(f"the course in {self.folder} is up to date")
        return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def _read_record(folder: Path) -> tuple[dict[str, str], tuple[str, ...]]:
    """The hashes lfteach last wrote, by file name; a damaged record gives none, and a warning."""
    path = folder / RECORD
    if not path.exists():
        return {}, ()
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        files = data["files"]
        if not isinstance(files, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in files.items()
        ):
            raise TypeError("files is not a table of names to hashes")
        return dict(files), ()
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return {}, (
            f"{path}: unreadable record of the course copy ({exc}); every file that differs "
            "from the installed version is treated as yours and kept",
        )


def prepare_course(folder=DEFAULT_FOLDER, *, update: bool = False, dry_run: bool = False,
                   source: CourseSource | None = None, now: _dt.datetime | None = None) -> PrepareReport:
    """Copy the course into ``folder``, or bring an earlier copy up to date, never losing a change.

    Parameters
    ----------
    folder : str or os.PathLike, default ``"lfteach-course"``
        The learner's course folder; created if missing.
    update : bool, default False
        Take the package's newer version of files the learner changed, keeping the
        learner's in ``folder/backups/<YYYYmmdd-HHMMSS>/``.
    dry_run : bool, default False
        Work out and report what would happen; write nothing.
    source : CourseSource, optional
        Where to copy from (default :func:`course_source`).
    now : datetime, optional
        The time that names the backup folder (default: now, local time).

    Returns
    -------
    PrepareReport
        One :class:`FileAction` per course file; ``lines()`` says it in words.

    Raises
    ------
    ValueError
        ``folder`` exists and is not a folder.
    OSError
        The folder or a file in it cannot be written.

    Examples
    --------
    A learner changes a notebook; a newer lfteach changes it too. Theirs is kept
    until they ask for the new one:

    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp())
    >>> pkg = root / "pkg" / "exercises"
    >>> pkg.mkdir(parents=True)
    >>> _ = (pkg / "01.ipynb").write_text("v1")
    >>> src = CourseSource("package", root / "pkg", {"exercises/01.ipynb": pkg / "01.ipynb"})
    >>> mine = root / "course"
    >>> prepare_course(mine, source=src).names("copied")
    ['exercises/01.ipynb']
    >>> _ = (mine / "exercises" / "01.ipynb").write_text("my answer")
    >>> _ = (pkg / "01.ipynb").write_text("v2")
    >>> prepare_course(mine, source=src).names("kept")
    ['exercises/01.ipynb']
    >>> (mine / "exercises" / "01.ipynb").read_text()
    'my answer'
    >>> report = prepare_course(mine, source=src, update=True)
    >>> (mine / "exercises" / "01.ipynb").read_text(), report.actions[0].backup.read_text()
    ('v2', 'my answer')
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"course folder {folder}: exists and is not a folder")
    src = source if source is not None else course_source()
    record, warnings = _read_record(folder) if folder.is_dir() else ({}, ())
    stamp = (now or _dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    backups = folder / "backups" / stamp
    actions, new_record, writes = [], {}, []
    for name, path in sorted(src.files.items()):
        target = folder / name
        p = _sha256(path)
        h = _sha256(target) if target.is_file() else None
        m = record.get(name)
        backup = None
        if h is None:
            action = COPIED
        elif h == p:
            action = UP_TO_DATE
        elif m is not None and h == m:
            action = UPDATED
        elif m == p:
            action = YOURS
        elif update:
            action, backup = REPLACED, backups / name
        else:
            action = KEPT
        if action in (COPIED, UPDATED, REPLACED):
            writes.append((path, target, backup))
            new_record[name] = p
        elif action == UP_TO_DATE:
            new_record[name] = p
        elif m is not None:
            new_record[name] = m  # theirs: remember what lfteach had written
        actions.append(FileAction(name, action, backup))
    report = PrepareReport(folder, tuple(actions), dry_run, warnings)
    if dry_run:
        return report
    folder.mkdir(parents=True, exist_ok=True)
    for path, target, backup in writes:
        target.parent.mkdir(parents=True, exist_ok=True)
        if backup is not None:
            backup.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(target, backup)
        with atomic_file(target) as f, open(path, "rb") as g:
            shutil.copyfileobj(g, f)
    record_text = json.dumps(
        {"format": _RECORD_FORMAT, "lfteach_version": __version__, "source": src.kind,
         "files": new_record},
        indent=1, sort_keys=True,
    )  # fmt: skip
    write_text_atomic(folder / RECORD, record_text + "\n")
    return report


def jupyter_config_dir() -> Path:
    """A Jupyter config folder that ``lfteach lab`` adds to ``JUPYTER_CONFIG_PATH``.

    It holds ``labconfig/page_config.json`` disabling JupyterLab's announcements
    plugin (``@jupyterlab/apputils-extension:announcements``, the one that asks
    "Would you like to get notified about official Jupyter news?" and checks for
    updates), which is what ``jupyter labextension disable`` writes; here it
    applies to the course's JupyterLab only, and the learner's own settings stay
    untouched. The folder lives inside the package.

    Examples
    --------
    >>> import json
    >>> config = json.loads((jupyter_config_dir() / "labconfig" / "page_config.json").read_text())
    >>> config["disabledExtensions"]["@jupyterlab/apputils-extension:announcements"]
    True
    """
    return Path(__file__).resolve().parent / "jupyter_config"


def lab_environment(environ=None, folder=None) -> dict[str, str]:
    """The environment ``lfteach lab`` starts JupyterLab with: :func:`jupyter_config_dir` first on the path.

    With ``folder`` (the course folder), :data:`COURSE_ENV` is set to its absolute
    path, so that the kernels' exercise checks find the course folder to record
    the learner's progress in (:mod:`lfteach.progress`) from any folder inside it.

    Examples
    --------
    >>> env = lab_environment({"JUPYTER_CONFIG_PATH": "/somewhere"})
    >>> env["JUPYTER_CONFIG_PATH"].split(os.pathsep)[1]
    '/somewhere'
    >>> Path(lab_environment({}, folder="course")[COURSE_ENV]).is_absolute()
    True
    """
    env = dict(os.environ if environ is None else environ)
    paths = [str(jupyter_config_dir())]
    if env.get("JUPYTER_CONFIG_PATH"):
        paths.append(env["JUPYTER_CONFIG_PATH"])
    env["JUPYTER_CONFIG_PATH"] = os.pathsep.join(paths)
    if folder is not None:
        env[COURSE_ENV] = str(Path(folder).resolve())
    return env
