"""The course as an nbgrader course: exported, released, collected and autograded.

::

    lfteach course export --nbgrader course/        # or export_nbgrader("course/")
    cd course
    nbgrader generate_assignment 01-kinematics       # release/01-kinematics/: the exercise version
    nbgrader autograde 01-kinematics                 # grades submitted/<student>/01-kinematics/

:func:`export_nbgrader` writes an nbgrader course folder: ``nbgrader_config.py``
and ``source/<assignment>/<notebook>.ipynb``, one assignment per notebook that
has exercises (01-13; assignment = the notebook's stem). The source notebooks
are the solution notebooks with nbgrader's cell metadata (schema version 3):

========================================  =====================================================
cell of the solution notebook             in the nbgrader source notebook
========================================  =====================================================
code with a ``# BEGIN SOLUTION`` region   solution cell (``exercise-N-answer``), editable
code with ``# solution-check`` lines      autograded test cell (``exercise-N``), locked, worth
                                          :data:`POINTS_PER_EXERCISE`; the check lines become
                                          a ``### BEGIN HIDDEN TESTS`` block at its end
any other cell                            read-only (locked)
========================================  =====================================================

``nbgrader generate_assignment`` then runs :class:`ExerciseVersion` instead of
nbgrader's ``ClearSolutions`` (the written ``nbgrader_config.py`` says so):
it calls the course's one generator, :func:`lfteach._exercisegen.make_exercise`,
so the release notebook is ``notebooks/exercises/`` cell for cell, and the
hidden asserts are removed by nbgrader's ``ClearHiddenTests`` as usual.

How the points work. A check function of :mod:`lfteach.exercises` never
raises; it returns its feedback (correct, incorrect or not attempted), and that
is all a learner sees in the exercise version. The hidden test
``assert feedback.ok, feedback`` is what grading adds: ``feedback.ok`` is true
only for *correct*, so in ``nbgrader autograde`` a wrong answer and an
unattempted one both raise, and the test cell scores 0 of its point; a correct
one scores it. The hidden block goes at the end of the check cell so that the
cell's result is only "raised or not": nbgrader reads a displayed value at the
end of a test cell as partial credit, and the check cells end by displaying
their feedback.

This module is the only one of lfteach that needs nbgrader (the ``instructor``
extra), and it imports it only in the ``nbgrader_config.py`` it writes; nbconvert
(for :class:`ExerciseVersion`) comes with the core installation.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import NamedTuple

import nbformat
from nbconvert.preprocessors import Preprocessor

from lfteach._exercisegen import (
    BANNER_ID,
    NotebookError,
    cell_lines,
    dumps,
    is_check_line,
    load_notebook,
    make_exercise,
    set_cell_lines,
    solution_regions,
)
from lfteach._io import write_text_atomic

__all__ = [
    "POINTS_PER_EXERCISE",
    "Assignment",
    "ExerciseVersion",
    "export_nbgrader",
    "nbgrader_config",
    "nbgrader_source",
]

#: Points of one exercise (one autograded test cell).
POINTS_PER_EXERCISE = 1
#: The notebook-level metadata key under which the export records the solution notebook's file name.
METADATA_KEY = "lfteach"
HIDDEN_BEGIN = "### BEGIN HIDDEN TESTS"
HIDDEN_END = "### END HIDDEN TESTS"
CONFIG_FILE = "nbgrader_config.py"


class Assignment(NamedTuple):
    """One assignment of an exported course.

    Attributes
    ----------
    name : str
        The assignment id, the notebook's stem (``"01-kinematics"``).
    notebook : pathlib.Path
        The nbgrader source notebook written (``<out>/source/<name>/<name>.ipynb``).
    exercises : int
        Its autograded test cells.
    points : float
        Its total points.
    """

    name: str
    notebook: Path
    exercises: int
    points: float


def _meta(grade_id: str, *, solution=False, grade=False, locked=False, points=None) -> dict:
    meta = {
        "grade": grade,
        "grade_id": grade_id,
        "locked": locked,
        "schema_version": 3,
        "solution": solution,
        "task": False,
    }
    if points is not None:
        meta["points"] = points
    return {"nbgrader": meta}


def _hidden_tests(lines: list[str]) -> list[str]:
    """The check lines of a test cell as one hidden-test block at its end, without their comment."""
    kept = [line for line in lines if not is_check_line(line)]
    checks = [line.rstrip()[: -len("# solution-check")].rstrip() for line in lines if is_check_line(line)]
    return [*kept, HIDDEN_BEGIN, *checks, HIDDEN_END]


def nbgrader_source(notebook: dict, name: str, points: float = POINTS_PER_EXERCISE) -> dict:
    """The nbgrader source version of one solution notebook (a new dict).

    Parameters
    ----------
    notebook : dict
        A solution notebook as ``json.load`` gives it.
    name : str
        Its file name (``"01-kinematics.ipynb"``): in error messages, and recorded in the
        notebook metadata (``metadata.lfteach.notebook``) for :class:`ExerciseVersion`.
    points : float
        Points of each autograded test cell (> 0).

    Returns
    -------
    dict
        The notebook with nbgrader cell metadata (schema version 3) on every cell; see the
        module docstring for which cell gets which.

    Raises
    ------
    NotebookError
        When the markers break the rules of :mod:`lfteach._exercisegen`, a cell holds both a
        solution region and a check, or two cells would get the same grade id. The message
        starts with ``name`` and the cell.

    Examples
    --------
    >>> code = lambda src: {"cell_type": "code", "metadata": {}, "outputs": [],
    ...                     "execution_count": None, "source": src}
    >>> nb = {"metadata": {}, "cells": [
    ...     code("# BEGIN SOLUTION: x = None\\nx = 2\\n# END SOLUTION"),
    ...     code("feedback = check(x)\\nassert feedback.ok, feedback  # solution-check\\nfeedback")]}
    >>> src = nbgrader_source(nb, "01-x.ipynb")
    >>> [(c["metadata"]["nbgrader"]["grade_id"], c["metadata"]["nbgrader"]["grade"]) for c in src["cells"]]
    [('exercise-1-answer', False), ('exercise-1', True)]
    >>> print("".join(src["cells"][1]["source"]))
    feedback = check(x)
    feedback
    ### BEGIN HIDDEN TESTS
    assert feedback.ok, feedback
    ### END HIDDEN TESTS
    """
    if not points > 0:
        raise ValueError(f"points must be > 0, got {points!r}")
    make_exercise(notebook, name)  # the generator's rules first: they name the cell
    nb = copy.deepcopy(notebook)
    answers = checks = 0
    seen: dict[str, int] = {}
    for k, cell in enumerate(nb.get("cells", [])):
        where = f"{name}, cell {k + 1}"
        lines = cell_lines(cell)
        is_code = cell.get("cell_type") == "code"
        regions = solution_regions(lines, where) if is_code else []
        has_check = is_code and any(is_check_line(line) for line in lines)
        if regions and has_check:
            raise NotebookError(
                f"{where}: a solution region and a '# solution-check' line in one cell "
                "(the check goes in a cell of its own, after the answer)"
            )
        if regions:
            answers += 1
            meta = _meta(f"exercise-{answers}-answer", solution=True)
        elif has_check:
            checks += 1
            meta = _meta(f"exercise-{checks}", grade=True, locked=True, points=points)
            set_cell_lines(cell, _hidden_tests(lines))
        else:
            meta = _meta(str(cell.get("id") or f"cell-{k + 1}"), locked=True)
        grade_id = meta["nbgrader"]["grade_id"]
        if grade_id in seen:
            raise NotebookError(f"{where}: grade id {grade_id!r} is also cell {seen[grade_id] + 1}'s")
        seen[grade_id] = k
        cell["metadata"] = {**cell.get("metadata", {}), **meta}
    nb.setdefault("metadata", {})[METADATA_KEY] = {"notebook": name}
    return nb


class ExerciseVersion(Preprocessor):
    """nbgrader's ``ClearSolutions``, replaced by the course's own exercise generator.

    ``nbgrader generate_assignment`` runs it (``c.GenerateAssignment.preprocessors`` in the
    ``nbgrader_config.py`` that :func:`export_nbgrader` writes) on a source notebook made by
    :func:`nbgrader_source`: solution regions become their placeholders, markdown solutions a
    pointer, and the banner cell comes first, exactly as in ``notebooks/exercises/``. The
    hidden tests are left for nbgrader's ``ClearHiddenTests``; cells the generator adds
    (the banner) become read-only nbgrader cells.

    Examples
    --------
    >>> code = lambda src: {"cell_type": "code", "metadata": {}, "outputs": [],
    ...                     "execution_count": None, "source": src}
    >>> src = nbgrader_source({"metadata": {}, "cells": [
    ...     code("# BEGIN SOLUTION: x = None\\nx = 2\\n# END SOLUTION"),
    ...     code("feedback = check(x)\\nassert feedback.ok, feedback  # solution-check\\nfeedback")]},
    ...     "01-x.ipynb")
    >>> nb, _ = ExerciseVersion().preprocess(nbformat.from_dict(src), {})
    >>> [c.metadata.nbgrader.grade_id for c in nb.cells]
    ['generated-banner', 'exercise-1-answer', 'exercise-1']
    >>> nb.cells[1].source
    'x = None  # your answer here'
    """

    def __init__(self, **kw):
        # On by default, unlike nbconvert's own preprocessors: where it is listed, leaving it
        # off would release the solutions to the students.
        kw.setdefault("enabled", True)
        super().__init__(**kw)

    def preprocess(self, nb, resources):
        """Replace the notebook by its exercise version, then each cell by :meth:`preprocess_cell`."""
        name = nb.get("metadata", {}).get(METADATA_KEY, {}).get("notebook")
        if not name:
            stem = (resources or {}).get("metadata", {}).get("name")
            if not stem:
                raise ValueError(
                    f"the notebook has no metadata.{METADATA_KEY}.notebook: export the course with "
                    "`lfteach course export --nbgrader DIR`"
                )
            name = f"{stem}.ipynb"
        exercise = make_exercise(nb, name)
        for cell in exercise["cells"]:  # nbgrader's preprocessors work on string sources
            cell["source"] = "\n".join(cell_lines(cell))
        return super().preprocess(nbformat.from_dict(exercise), resources)

    def preprocess_cell(self, cell, resources, index):
        """Give a cell the generator added (no nbgrader metadata) read-only metadata; keep the others."""
        if "nbgrader" not in cell.metadata:
            grade_id = cell.get("id") or BANNER_ID
            cell.metadata.update(_meta(grade_id, locked=True))
            cell.metadata["deletable"] = False
            cell.metadata["editable"] = False
        return cell, resources


def nbgrader_config(course_id: str = "lfteach") -> str:
    """The text of the course's ``nbgrader_config.py``.

    nbgrader 0.9's default ``GenerateAssignment.preprocessors``, with :class:`ExerciseVersion`
    in the place of ``ClearSolutions``.

    Examples
    --------
    >>> text = nbgrader_config()
    >>> "ExerciseVersion,  # instead of nbgrader's ClearSolutions" in text, "ClearSolutions," in text
    (True, False)
    """
    return f'''\
# nbgrader configuration of the lfteach course, written by `lfteach course export --nbgrader`.
#
# The student version of every notebook is lfteach's exercise version, made by the same
# generator as notebooks/exercises/ (tools/make_exercises.py): lfteach.grading.ExerciseVersion
# takes the place of nbgrader's ClearSolutions; the rest is nbgrader 0.9's default list.
# Add your own settings (exchange, timeouts, ...) below.
from nbgrader.preprocessors import (
    CheckCellMetadata,
    ClearHiddenTests,
    ClearMarkScheme,
    ClearOutput,
    ComputeChecksums,
    IncludeHeaderFooter,
    InstantiateTests,
    LockCells,
    SaveCells,
)

from lfteach.grading import ExerciseVersion

c = get_config()  # noqa: F821 (nbgrader defines it)

c.CourseDirectory.course_id = {course_id!r}
c.GenerateAssignment.preprocessors = [
    IncludeHeaderFooter,
    InstantiateTests,
    LockCells,
    ExerciseVersion,  # instead of nbgrader's ClearSolutions
    ClearOutput,
    CheckCellMetadata,
    ComputeChecksums,
    SaveCells,
    ClearHiddenTests,
    ClearMarkScheme,
    ComputeChecksums,
    CheckCellMetadata,
]
'''


def export_nbgrader(
    out_dir,
    *,
    source=None,
    force: bool = False,
    course_id: str = "lfteach",
    points: float = POINTS_PER_EXERCISE,
) -> list[Assignment]:
    """Write the course as an nbgrader course folder.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The course folder, created if missing. It gets ``nbgrader_config.py`` and
        ``source/<assignment>/<assignment>.ipynb`` per notebook with exercises.
    source : str or os.PathLike, optional
        The solution notebooks (default: the installed course's, ``notebooks/solutions/``
        in a clone, see :func:`lfteach.coursefolder.course_source`).
        A notebook without checks (``00-start-here``) is not an assignment: it has
        nothing to grade; hand it out as it is.
    force : bool
        Write into a folder that is not empty: rewrite ``nbgrader_config.py`` and the
        source notebook of each assignment, keep everything else (the gradebook,
        ``release/``, ``submitted/``, ``autograded/``, ``feedback/``). Without it a folder
        that is not empty is refused.
    course_id : str
        ``CourseDirectory.course_id`` in the config.
    points : float
        Points per exercise (> 0).

    Returns
    -------
    list of Assignment
        In the order of the course.

    Raises
    ------
    ValueError
        When ``out_dir`` is a file or a folder that is not empty (without ``force``), or
        ``source`` holds no solution notebooks; :class:`lfteach._exercisegen.NotebookError`
        (a ``ValueError``) when a solution notebook breaks the marker rules. The message
        starts with the file. Nothing is written then.
    OSError
        When the folder cannot be written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "course"
    >>> course = export_nbgrader(out)
    >>> course[0].name, course[0].points, len(course)    # every lesson after 00, a point per exercise
    ('01-kinematics', 5, 17)
    >>> sorted(p.name for p in out.iterdir())
    ['nbgrader_config.py', 'source']
    >>> export_nbgrader(out)
    Traceback (most recent call last):
    ...
    ValueError: .../course: not empty (force=True, or --force, rewrites its config and source notebooks)
    """
    out = Path(out_dir)
    if source is None:
        from lfteach.coursefolder import course_source

        try:
            src_dir = course_source().folder("solutions")
        except FileNotFoundError as exc:
            raise ValueError(f"source: {exc}") from None
    else:
        src_dir = Path(source)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(
            f"{out}: not empty (force=True, or --force, rewrites its config and source notebooks)"
        )
    notebooks = sorted(src_dir.glob("*.ipynb")) if src_dir.is_dir() else []
    if not notebooks:
        raise ValueError(f"{src_dir}: no solution notebooks (*.ipynb) there")
    exported = []
    for path in notebooks:  # everything is checked before anything is written
        try:
            nb = nbgrader_source(load_notebook(path), path.name, points)
        except NotebookError as exc:
            message = str(exc)
            if message.startswith(path.name):  # name the file with its folder
                message = message[len(path.name):]
            raise NotebookError(f"{path}{message}") from None
        cells = [c for c in nb["cells"] if c["metadata"]["nbgrader"]["grade"]]
        if cells:
            exported.append((path.stem, nb, len(cells)))
    assignments = []
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / CONFIG_FILE, nbgrader_config(course_id))
    for stem, nb, n in exported:
        folder = out / "source" / stem
        folder.mkdir(parents=True, exist_ok=True)
        notebook = write_text_atomic(folder / f"{stem}.ipynb", dumps(nb))
        assignments.append(Assignment(stem, notebook, n, n * points))
    return assignments
