"""The axis-label check that nbval runs inside every notebook kernel (tests/figure_labels.py)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from figure_labels import install, unlabelled_axes

from lfteach import load_scenario, plotting, simulate


def test_an_axis_without_a_label_is_named_and_a_shared_one_is_not():
    fig, (a, b) = plt.subplots(2, 1, sharex=True)
    a.plot([0, 1], [0, 1])
    b.plot([0, 1], [1, 0])
    a.set(ylabel="gap [m]", title="top")
    b.set(xlabel="time [s]")                       # b has no y label; a's x is shared with b's
    assert unlabelled_axes(fig) == ["axes 1 ('untitled'): no y label"]
    b.set_ylabel("speed [m/s]")
    assert unlabelled_axes(fig) == []
    image = a.imshow(np.eye(3))
    bar = fig.colorbar(image, ax=a)
    assert unlabelled_axes(fig) == ["axes 2 ('untitled'): the colour bar has no label"]
    bar.set_label("density [1/m]")
    assert unlabelled_axes(fig) == []
    plt.close(fig)


def test_an_empty_or_hidden_axes_needs_no_label():
    fig, (_empty, b) = plt.subplots(1, 2)
    b.plot([0, 1], [0, 1])
    b.set_axis_off()                               # the first is empty, b is hidden
    assert unlabelled_axes(fig) == []
    plt.close(fig)


def test_installed_show_raises_on_an_unlabelled_figure_once():
    install()
    try:
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1])
        ax.set_xlabel("t [s]")
        with pytest.raises(AssertionError, match="no y label"):
            plt.show()
        plt.show()                                 # checked once: the next show passes
        plt.close(fig)
    finally:
        plt.close("all")


@pytest.fixture(scope="module")
def default_run():
    sc = load_scenario().with_values({"simulation": {"duration": 20.0}})
    return simulate(sc, seed=0)


@pytest.mark.parametrize("draw", [plotting.plot_trajectories, plotting.plot_position_errors,
                                  plotting.plot_following_distance, plotting.plot_lowpass_zoom])
def test_the_library_figures_label_every_axis(default_run, draw):
    out = draw(default_run)
    fig = out if hasattr(out, "axes") and not hasattr(out, "plot") else plt.gcf()
    assert unlabelled_axes(fig) == []
    plt.close("all")
