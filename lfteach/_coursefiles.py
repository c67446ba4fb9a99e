"""Which files make up the course, and where each comes from.

Standard library only: ``setup.py`` loads this file on its own (before lfteach
or numpy can be imported) to copy the course into the wheel, and
:mod:`lfteach.coursefolder` uses it to find the course at run time. One list,
so the wheel, a clone of the repository and a learner's copy hold the same
files under the same names.

A course file has a *name*: its path inside a learner's course folder, with
``/`` separators (``exercises/01-kinematics.ipynb``, ``data/paths/lane_change.csv``).

Examples
--------
>>> [part.name for part in PARTS]
['exercises', 'solutions', 'data']
>>> PARTS[0].repository
'notebooks/exercises'
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

__all__ = ["PACKAGED", "PARTS", "Part", "files_in"]


class Part(NamedTuple):
    """One folder of the course.

    Attributes
    ----------
    name : str
        The folder in a course copy (and in the wheel's ``lfteach/_course/``).
    repository : str
        The same folder in a clone of the repository.
    patterns : tuple of str
        Which files it holds (``Path.rglob`` patterns); hidden files and
        ``.ipynb_checkpoints`` are never part of the course.
    """

    name: str
    repository: str
    patterns: tuple[str, ...]


#: The course's folders, in the order a learner meets them.
PARTS: tuple[Part, ...] = (
    Part("exercises", "notebooks/exercises", ("*.ipynb",)),
    Part("solutions", "notebooks/solutions", ("*.ipynb",)),
    Part("data", "data", ("*",)),
)

#: The folder inside the installed package that holds the course (wheel installs only).
PACKAGED = "_course"


def files_in(root, layout: str) -> dict[str, Path]:
    """The course files under ``root``, by name.

    Parameters
    ----------
    root : str or os.PathLike
        A clone of the repository (``layout="repository"``) or a folder laid out
        like a course copy (``layout="course"``: the wheel's ``lfteach/_course/``).
    layout : {"repository", "course"}
        Which of :class:`Part`'s two folders to read.

    Returns
    -------
    dict of str to Path
        Name (``exercises/01-kinematics.ipynb``) to the file, sorted by name;
        empty when ``root`` holds none of the folders.

    Examples
    --------
    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp())
    >>> (root / "notebooks" / "exercises").mkdir(parents=True)
    >>> _ = (root / "notebooks" / "exercises" / "01-a.ipynb").write_text("{}")
    >>> list(files_in(root, "repository"))
    ['exercises/01-a.ipynb']
    """
    if layout not in ("repository", "course"):
        raise ValueError(f"layout must be 'repository' or 'course', got {layout!r}")
    root = Path(root)
    found: dict[str, Path] = {}
    for part in PARTS:
        folder = root / (part.repository if layout == "repository" else part.name)
        if not folder.is_dir():
            continue
        for pattern in part.patterns:
            for path in folder.rglob(pattern):
                rel = path.relative_to(folder)
                if not path.is_file() or any(p.startswith(".") or p == "__pycache__" for p in rel.parts):
                    continue
                found[f"{part.name}/{rel.as_posix()}"] = path
    return dict(sorted(found.items()))
