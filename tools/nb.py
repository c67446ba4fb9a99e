"""Write a course notebook from Python: ``Notebook(slug).md(...).code(...).save()``.

A convenience for authors; the ``.ipynb`` it writes is the source that is
committed (and edited in JupyterLab afterwards like any notebook). It writes
notebooks without outputs, with stable cell ids (``<slug>-<n>``, so rewriting
a notebook does not churn every id) and the plain ``python3`` kernel.

    import sys; sys.path.insert(0, "tools")
    from nb import Notebook
    nb = Notebook("01-kinematics")
    nb.md("# 01 · Kinematics ...")
    nb.code("import numpy as np")
    nb.save()                      # notebooks/solutions/01-kinematics.ipynb

Then ``python tools/make_exercises.py`` writes the exercise version.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]

KERNEL = {"display_name": "Python 3", "language": "python", "name": "python3"}
LANGUAGE = {"name": "python", "pygments_lexer": "ipython3"}


class Notebook:
    """Cells in order; :meth:`save` writes ``notebooks/solutions/<slug>.ipynb``."""

    def __init__(self, slug: str):
        self.slug = slug
        self.cells: list = []

    def _id(self) -> str:
        return f"{self.slug}-{len(self.cells) + 1}"

    def md(self, text: str) -> Notebook:
        cell = nbformat.v4.new_markdown_cell(textwrap.dedent(text).strip("\n"))
        cell["id"] = self._id()
        self.cells.append(cell)
        return self

    def code(self, text: str, tags: tuple[str, ...] = ()) -> Notebook:
        cell = nbformat.v4.new_code_cell(textwrap.dedent(text).strip("\n"))
        cell["id"] = self._id()
        if tags:
            cell["metadata"]["tags"] = list(tags)
        self.cells.append(cell)
        return self

    def save(self, folder: str | Path = ROOT / "notebooks" / "solutions") -> Path:
        nb = nbformat.v4.new_notebook(
            cells=self.cells, metadata={"kernelspec": KERNEL, "language_info": LANGUAGE}
        )
        nbformat.validate(nb)
        path = Path(folder) / f"{self.slug}.ipynb"
        path.parent.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, path)
        return path
