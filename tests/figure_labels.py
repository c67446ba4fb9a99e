"""Every axis of every course figure has a label: a check that runs inside the notebooks' kernels.

The course's figures are drawn in notebook cells and in :mod:`lfteach.plotting`, and shown
with ``plt.show()``. The root ``conftest.py`` puts a startup file into a temporary
``IPYTHONDIR`` (IPython runs every file in ``profile_default/startup`` when a kernel
starts), so each kernel nbval starts imports this module and calls :func:`install`:
from then on ``plt.show()`` first checks every figure it has not checked yet and raises
``AssertionError`` naming the axes whose label is missing, so the cell fails under nbval.

What counts: a visible axes that draws something (lines, collections, patches, images)
needs a label on x and on y. An axes whose x (or y) axis is shared with another axes of the
figure that carries the label is fine (``sharex=True`` labels the bottom row only), and a
colour bar needs its one label.
"""

from __future__ import annotations

__all__ = ["install", "unlabelled_axes"]


def _draws(ax) -> bool:
    return bool(ax.lines or ax.collections or ax.patches or ax.images or ax.containers)


def _shared_label(ax, which: str) -> bool:
    group = (ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()).get_siblings(ax)
    get = "get_xlabel" if which == "x" else "get_ylabel"
    return any(getattr(other, get)().strip() for other in group if other is not ax)


def unlabelled_axes(fig) -> list[str]:
    """What lacks a label in ``fig``: one line per axis, naming the axes by its title."""
    title = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    problems = []
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        name = f"axes {k} ({ax.get_title() or title or 'untitled'!r})"
        if getattr(ax, "_colorbar", None) is not None:
            if not (ax.get_xlabel().strip() or ax.get_ylabel().strip()):
                problems.append(f"{name}: the colour bar has no label")
            continue
        if not _draws(ax):
            continue
        for which in ("x", "y"):
            label = ax.get_xlabel() if which == "x" else ax.get_ylabel()
            if not label.strip() and not _shared_label(ax, which):
                problems.append(f"{name}: no {which} label")
    return problems


def install() -> None:
    """Make ``plt.show()`` check the figures it shows (each once) before showing them."""
    import matplotlib.pyplot as plt

    if getattr(plt.show, "_checks_labels", False):
        return
    show, checked = plt.show, set()

    def checked_show(*args, **kwargs):
        problems = []
        for num in plt.get_fignums():
            fig = plt.figure(num)
            if id(fig) in checked:
                continue
            checked.add(id(fig))
            problems += unlabelled_axes(fig)
        if problems:
            raise AssertionError("every axis of a course figure needs a label with its unit: "
                                 + "; ".join(problems))
        return show(*args, **kwargs)

    checked_show._checks_labels = True
    plt.show = checked_show
