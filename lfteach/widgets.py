"""Interactive figures for the notebooks: sliders that re-run a library function on release.

The pattern of every widget in the course:

1. a **compute** function from the library (``lfteach.lessons.<topic>``), pure
   numpy, tested like any other function: ``compute(**values) -> data``;
2. a **draw** function that plots ``data`` on a figure it is given;
3. :func:`interactive_figure` wires sliders to both. A slider re-runs
   ``compute`` when it is *released* (``continuous_update=False``), so a slow
   computation never queues up a backlog of redraws.

A notebook shows the same figure statically first (so it reads without a
kernel, and in CI), then the widget. This is the only module of the package
that imports ipywidgets.

Examples
--------
>>> import numpy as np
>>> def compute(gain):
...     t = np.linspace(0, 1, 5)
...     return t, gain * t
>>> def draw(data, fig):
...     t, y = data
...     fig.gca().plot(t, y)
>>> box = interactive_figure(compute, draw, {"gain": slider(1.0, 0.0, 2.0, 0.1, "gain")}, show=False)
>>> type(box).__name__, len(box.children)
('VBox', 2)
>>> box.controls["gain"].value = 1.5          # what releasing the slider does
>>> float(box.last_data[1][-1])
1.5
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import ipywidgets as widgets
import matplotlib.pyplot as plt

__all__ = ["choice", "int_slider", "interactive_figure", "log_slider", "slider", "toggle"]

_STYLE = {"description_width": "initial"}
_LAYOUT = {"width": "420px"}


def slider(
    value: float, min: float, max: float, step: float, description: str, readout_format: str = ".3g"
) -> widgets.FloatSlider:
    """A float slider that reports its value on release (``continuous_update=False``)."""
    return widgets.FloatSlider(
        value=value,
        min=min,
        max=max,
        step=step,
        description=description,
        continuous_update=False,
        readout_format=readout_format,
        style=_STYLE,
        layout=_LAYOUT,
    )


def log_slider(
    value: float, min: float, max: float, description: str, steps: int = 40, readout_format: str = ".3g"
) -> widgets.FloatLogSlider:
    """A slider over a logarithmic range ``[min, max]`` (both > 0), reporting its value on release.

    >>> s = log_slider(1.0, 0.01, 100.0, "Q scale")
    >>> s.value, s.min, s.max              # the exponents are what ipywidgets stores
    (1.0, -2.0, 2.0)
    """
    import math

    if not (0 < min < max and min <= value <= max):
        raise ValueError(f"log_slider needs 0 < min <= value <= max, got {min!r}, {value!r}, {max!r}")
    lo, hi = math.log10(min), math.log10(max)
    return widgets.FloatLogSlider(
        value=value,
        base=10.0,
        min=lo,
        max=hi,
        step=(hi - lo) / steps,
        description=description,
        continuous_update=False,
        readout_format=readout_format,
        style=_STYLE,
        layout=_LAYOUT,
    )


def int_slider(value: int, min: int, max: int, description: str, step: int = 1) -> widgets.IntSlider:
    """An integer slider that reports its value on release."""
    return widgets.IntSlider(
        value=value,
        min=min,
        max=max,
        step=step,
        description=description,
        continuous_update=False,
        style=_STYLE,
        layout=_LAYOUT,
    )


def choice(options, value, description: str) -> widgets.Dropdown:
    """A drop-down list of options."""
    return widgets.Dropdown(options=options, value=value, description=description, style=_STYLE)


def toggle(value: bool, description: str) -> widgets.Checkbox:
    """A check box."""
    return widgets.Checkbox(value=value, description=description, style=_STYLE)


def interactive_figure(
    compute: Callable[..., object],
    draw: Callable[[object, object], None],
    controls: Mapping[str, widgets.ValueWidget],
    *,
    figsize=(7.0, 4.0),
    show: bool = True,
    fixed: Mapping[str, object] | None = None,
) -> widgets.VBox:
    """Sliders (``controls``) above a figure that ``draw(compute(**values), fig)`` redraws.

    Parameters
    ----------
    compute : callable
        ``compute(**values, **fixed) -> data``; the keys of ``controls`` name its arguments.
    draw : callable
        ``draw(data, fig)``: plots into the (cleared) matplotlib figure ``fig``.
    controls : mapping of str to widget
        From :func:`slider`, :func:`int_slider`, :func:`choice`, :func:`toggle`.
    figsize : (float, float), optional
        Figure size in inches.
    show : bool, optional
        Display the widget at once (in a notebook). ``False`` only builds it.
    fixed : mapping, optional
        Extra keyword arguments passed to ``compute`` unchanged.

    Returns
    -------
    ipywidgets.VBox
        Controls and the figure's output area. ``box.controls`` holds the
        controls by name and ``box.last_data`` the last result of ``compute``.
        On the page the box has the CSS class ``lf-interactive`` and the
        figure's output area ``lf-interactive-figure``.
    """
    fixed = dict(fixed or {})
    out = widgets.Output()
    names = list(controls)
    ui = widgets.HBox(list(controls.values()), layout={"flex_flow": "row wrap"})
    box = widgets.VBox([ui, out])
    box.add_class("lf-interactive")  # hooks for a page, a style or a test: the widget, its figure
    out.add_class("lf-interactive-figure")
    box.controls = dict(controls)
    box.last_data = None

    def redraw(_change=None):
        values = {name: controls[name].value for name in names}
        data = compute(**values, **fixed)
        box.last_data = data
        with plt.ioff():
            fig = plt.figure(figsize=figsize, layout="constrained")
            draw(data, fig)
        if show:
            from IPython.display import display

            out.clear_output(wait=True)
            with out:
                display(fig)
        plt.close(fig)

    for w in controls.values():
        w.observe(redraw, names="value")
    redraw()
    if show:
        from IPython.display import display

        display(box)
    return box
