"""The exercise notebooks from the solution notebooks: the one generator of the course.

``python tools/make_exercises.py`` writes ``notebooks/exercises/`` with it, and
:mod:`lfteach.grading` runs it inside ``nbgrader generate_assignment``, so the
two student versions of the course cannot drift apart.

What changes from a solution notebook to its exercise notebook:

* In a code cell, the lines between ``# BEGIN SOLUTION`` and ``# END SOLUTION``
  are replaced by one placeholder line at the marker's indentation. By default it
  is ``raise NotImplementedError  # your code here`` (for the body of a function).
  At the top level of a cell a ``raise`` would stop the notebook, so there the
  marker names its placeholder: ``# BEGIN SOLUTION: answer = None`` becomes
  ``answer = None  # your answer here``.
* Lines ending in ``# solution-check`` are dropped (they assert that the
  solution passes its check; an exercise notebook must run with no attempt).
* In a markdown cell, everything between ``<!-- BEGIN SOLUTION -->`` and
  ``<!-- END SOLUTION -->`` is replaced by a pointer to the solution notebook.
* Outputs and execution counts are cleared; the first cell says it is generated.

The notebooks are JSON; this module reads and writes them with ``json`` only, in
the layout nbformat writes (one-space indent, sorted keys), so a diff shows the
real change. It imports nothing outside the standard library.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

__all__ = [
    "BANNER",
    "EXERCISES",
    "SOLUTIONS",
    "NotebookError",
    "build",
    "cell_lines",
    "dumps",
    "is_check_line",
    "load_notebook",
    "make_exercise",
    "set_cell_lines",
    "solution_regions",
    "strip_code",
]

ROOT = Path(__file__).resolve().parents[1]
#: The source of the course (worked solutions) and the generated exercise set, in a clone of the repository.
SOLUTIONS = ROOT / "notebooks" / "solutions"
EXERCISES = ROOT / "notebooks" / "exercises"

BEGIN = re.compile(r"^(?P<indent>[ \t]*)# BEGIN SOLUTION(?::\s*(?P<placeholder>.+?))?\s*$")
END = re.compile(r"^[ \t]*# END SOLUTION\s*$")
CHECK_MARK = "# solution-check"
MD_BEGIN = "<!-- BEGIN SOLUTION -->"
MD_REGION = re.compile(r"<!-- BEGIN SOLUTION -->.*?<!-- END SOLUTION -->", re.S)
#: The first cell of every exercise notebook; ``{name}`` is the solution notebook's file name.
BANNER = (
    "> **Exercise version.** Generated from `notebooks/solutions/{name}` by `tools/make_exercises.py`: "
    "edit the solution notebook, not this one. Your work goes where a cell says *your code here*."
)
BANNER_ID = "generated-banner"


class NotebookError(ValueError):
    """A solution notebook breaks the marker rules; the message names the file and the cell."""


def cell_lines(cell) -> list[str]:
    """The source of a notebook cell as lines without their newlines.

    Parameters
    ----------
    cell : dict
        A notebook cell; its ``source`` is a string or a list of strings (both are nbformat).

    Returns
    -------
    list of str

    Examples
    --------
    >>> cell_lines({"source": ["x = 1\\n", "x"]})
    ['x = 1', 'x']
    >>> cell_lines({"source": "x = 1\\nx"})
    ['x = 1', 'x']
    """
    src = cell.get("source", "")
    text = "".join(src) if isinstance(src, list) else src
    return text.split("\n")


def set_cell_lines(cell, lines: list[str]) -> None:
    """Set a cell's source from lines, as the list of newline-ended strings nbformat writes.

    Parameters
    ----------
    cell : dict
        Changed in place.
    lines : list of str
        Without newlines.

    Examples
    --------
    >>> cell = {}
    >>> set_cell_lines(cell, ["x = 1", "x"])
    >>> cell["source"]
    ['x = 1\\n', 'x']
    """
    text = "\n".join(lines)
    parts = text.split("\n")
    cell["source"] = [p + "\n" for p in parts[:-1]] + ([parts[-1]] if parts[-1] else [])


def is_check_line(line: str) -> bool:
    """True for a line that asserts a solution passes its check (it ends in ``# solution-check``).

    Examples
    --------
    >>> is_check_line("assert feedback.ok, feedback  # solution-check")
    True
    >>> is_check_line("feedback")
    False
    """
    return line.rstrip().endswith(CHECK_MARK)


def solution_regions(lines: list[str], where: str) -> list[tuple[int, int, str]]:
    """The solution regions of one code cell, checked against the marker rules.

    Parameters
    ----------
    lines : list of str
        The cell's source lines.
    where : str
        Names the notebook and cell in an error message (``"01-kinematics.ipynb, cell 22"``).

    Returns
    -------
    list of (int, int, str)
        For each region, the indices of its ``# BEGIN SOLUTION`` and ``# END SOLUTION`` lines
        and the placeholder line that replaces it in the exercise version.

    Raises
    ------
    NotebookError
        For an ``END`` without a ``BEGIN``, a nested or unclosed region, or a top-level
        region without a placeholder. The message starts with ``where``.

    Examples
    --------
    >>> solution_regions(["def f():", "    # BEGIN SOLUTION", "    return 1", "    # END SOLUTION"], "t")
    [(1, 3, '    raise NotImplementedError  # your code here')]
    >>> solution_regions(["# END SOLUTION"], "t")
    Traceback (most recent call last):
    ...
    lfteach._exercisegen.NotebookError: t: '# END SOLUTION' without a '# BEGIN SOLUTION' (line 1)
    """
    regions, i = [], 0
    while i < len(lines):
        m = BEGIN.match(lines[i])
        if not m:
            if END.match(lines[i]):
                raise NotebookError(f"{where}: '# END SOLUTION' without a '# BEGIN SOLUTION' (line {i + 1})")
            i += 1
            continue
        indent, placeholder = m.group("indent"), m.group("placeholder")
        j = i + 1
        while j < len(lines) and not END.match(lines[j]):
            if BEGIN.match(lines[j]):
                raise NotebookError(f"{where}: nested '# BEGIN SOLUTION' (line {j + 1})")
            j += 1
        if j == len(lines):
            raise NotebookError(f"{where}: '# BEGIN SOLUTION' (line {i + 1}) has no '# END SOLUTION'")
        if placeholder:
            stub = f"{indent}{placeholder}  # your answer here"
        elif indent == "":
            raise NotebookError(
                f"{where}: a top-level solution region (line {i + 1}) needs a placeholder, e.g. "
                "'# BEGIN SOLUTION: answer = None' (a bare raise would stop the notebook)"
            )
        else:
            stub = f"{indent}raise NotImplementedError  # your code here"
        regions.append((i, j, stub))
        i = j + 1
    return regions


def strip_code(lines: list[str], where: str) -> list[str]:
    """Replace each solution region of one code cell by its placeholder line; drop the solution checks.

    Parameters
    ----------
    lines : list of str
        The cell's source lines.
    where : str
        Names the notebook and cell in an error message.

    Returns
    -------
    list of str
        The exercise version of the lines.

    Raises
    ------
    NotebookError
        When the markers break the rules (see :func:`solution_regions`).

    Examples
    --------
    >>> strip_code(["# BEGIN SOLUTION: answer = None", "answer = 3", "# END SOLUTION",
    ...             "assert check(answer).ok  # solution-check", "check(answer)"], "t")
    ['answer = None  # your answer here', 'check(answer)']
    """
    out, i = [], 0
    for begin, end, stub in solution_regions(lines, where):
        out += [line for line in lines[i:begin] if not is_check_line(line)]
        out.append(stub)
        i = end + 1
    out += [line for line in lines[i:] if not is_check_line(line)]
    return out


def make_exercise(notebook: dict, name: str) -> dict:
    """The exercise version of one solution notebook (a new dict; ``notebook`` is not changed).

    Parameters
    ----------
    notebook : dict
        A notebook as ``json.load`` (or nbformat) gives it.
    name : str
        The solution notebook's file name (``"01-kinematics.ipynb"``): in error messages,
        the banner and the pointer that replaces a markdown solution.

    Returns
    -------
    dict
        The exercise notebook: solutions replaced, checks dropped, outputs cleared,
        the banner cell first. Cell sources are lists of lines.

    Raises
    ------
    NotebookError
        When a cell breaks the marker rules; the message names ``name`` and the cell.

    Examples
    --------
    >>> nb = {"cells": [{"cell_type": "code", "metadata": {}, "outputs": [], "execution_count": 3,
    ...                  "source": "x = 2  # solution-check\\nx"}]}
    >>> ex = make_exercise(nb, "01-x.ipynb")
    >>> [c["cell_type"] for c in ex["cells"]], ex["cells"][1]["source"], ex["cells"][1]["execution_count"]
    (['markdown', 'code'], ['x'], None)
    """
    nb = copy.deepcopy(notebook)
    for k, cell in enumerate(nb.get("cells", [])):
        where = f"{name}, cell {k + 1}"
        if cell.get("cell_type") == "code":
            set_cell_lines(cell, strip_code(cell_lines(cell), where))
            cell["outputs"] = []
            cell["execution_count"] = None
        elif cell.get("cell_type") == "markdown":
            text = "\n".join(cell_lines(cell))
            if MD_BEGIN in text and not MD_REGION.search(text):
                raise NotebookError(f"{where}: '{MD_BEGIN}' has no '<!-- END SOLUTION -->'")
            text = MD_REGION.sub(f"*The solution is in `notebooks/solutions/{name}`.*", text)
            set_cell_lines(cell, text.split("\n"))
    banner = {
        "cell_type": "markdown",
        "id": BANNER_ID,
        "metadata": {"tags": ["generated"]},
        "source": [],
    }
    set_cell_lines(banner, [BANNER.format(name=name)])
    nb["cells"] = [banner, *nb.get("cells", [])]
    return nb


def dumps(nb: dict) -> str:
    """Notebook JSON as nbformat writes it (one-space indent, sorted keys, a final newline).

    Examples
    --------
    >>> print(dumps({"nbformat": 4, "cells": []}), end="")
    {
     "cells": [],
     "nbformat": 4
    }
    """
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def load_notebook(path) -> dict:
    """Read a notebook file as JSON.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    dict

    Raises
    ------
    NotebookError
        When the file is not valid JSON; the message starts with the file name.
    """
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise NotebookError(f"{path.name}: not valid notebook JSON ({exc})") from None


def build(check: bool = False, solutions=SOLUTIONS, exercises=EXERCISES) -> list[str]:
    """Write (or, with ``check``, compare) every exercise notebook.

    Parameters
    ----------
    check : bool
        Only compare: write and remove nothing.
    solutions, exercises : str or os.PathLike
        The source folder and the generated one (default: the repository's
        ``notebooks/solutions/`` and ``notebooks/exercises/``).

    Returns
    -------
    list of str
        The file names that were (or, with ``check``, would be) written or removed:
        an exercise notebook with no solution notebook is removed.

    Raises
    ------
    NotebookError
        When a solution notebook is not valid JSON or breaks the marker rules.

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> (tmp / "sol").mkdir()
    >>> _ = (tmp / "sol" / "01-a.ipynb").write_text(json.dumps({"cells": []}))
    >>> build(solutions=tmp / "sol", exercises=tmp / "ex")
    ['01-a.ipynb']
    >>> build(check=True, solutions=tmp / "sol", exercises=tmp / "ex")
    []
    """
    solutions, exercises = Path(solutions), Path(exercises)
    if not check:
        exercises.mkdir(parents=True, exist_ok=True)
    changed = []
    expected = set()
    for src in sorted(solutions.glob("*.ipynb")):
        text = dumps(make_exercise(load_notebook(src), src.name))
        dst = exercises / src.name
        expected.add(dst.name)
        if not dst.exists() or dst.read_text(encoding="utf-8") != text:
            changed.append(dst.name)
            if not check:
                dst.write_text(text, encoding="utf-8")
    for extra in sorted(exercises.glob("*.ipynb")):
        if extra.name not in expected:
            changed.append(extra.name)
            if not check:
                extra.unlink()
    return changed
