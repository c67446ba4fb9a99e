"""Figures of one run: trajectories, the low-pass zoom, estimation errors, following distance.

This is the only module of the package that imports matplotlib. Every function
takes a :class:`lfteach.result.SimResult` and returns the matplotlib ``Figure``
it drew on; the single-axes ones also accept ``ax=`` to draw into a figure of
your own. New figures come from ``matplotlib.pyplot.subplots`` with constrained
layout, so they show inline in a notebook. Nothing here changes global
``rcParams``.

One plotting vocabulary throughout:

* each robot keeps its colour in every figure (:func:`robot_color`);
* true pose: solid line (wide and pale on the map, so that the estimates drawn
  over it stay visible); EKF estimate: dashed; low-pass filtered estimate
  (Eq. 22): dotted, black where the robot's colour is taken by the EKF's;
* GPS outages are orange and link losses (a follower dead reckoning without
  its predecessor's messages) purple, as shaded time spans or as a thick
  translucent overlay on a trajectory.

Every artist that carries data has a ``gid`` (``"leader:truth"``,
``"follower_1:estimate"``, ``"gps_outage"``, ``"desired_distance"``...), so a
test, or a curious learner, can find it with ``[a for a in ax.get_children() if
a.get_gid() == ...]``.

:func:`save_figures` writes all four figures (:data:`FIGURES`) to a folder, as
the command line does after a run.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from lfteach._io import atomic_file
from lfteach._validate import check_nonnegative, check_positive
from lfteach.outages import CLOCK_TOLERANCE, outage_runs
from lfteach.result import SimResult

__all__ = [
    "FIGURES",
    "FONT_AWESOME_LINK",
    "GPS_OUTAGE_COLOR",
    "LINK_LOSS_COLOR",
    "PLAYER_CSS",
    "ROBOT_COLORS",
    "animate_poses",
    "animate_result",
    "animation_html",
    "covariance_ellipse",
    "draw_robot",
    "lowpass_zoom_window",
    "offline_player",
    "plot_consistency",
    "plot_following_distance",
    "plot_lowpass_zoom",
    "plot_position_errors",
    "plot_trajectories",
    "robot_color",
    "save_figures",
]

#: One colour per robot (robot ``i`` gets ``ROBOT_COLORS[i % len]``); none is orange or purple.
ROBOT_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
#: Colour of GPS outages: shaded spans and trajectory overlays.
GPS_OUTAGE_COLOR = "#ff7f0e"
#: Colour of link losses (dead reckoning): shaded spans and trajectory overlays.
LINK_LOSS_COLOR = "#7b3fb5"

_SPAN_ALPHA = 0.22
#: Two jitter scores within this (m) are a tie; the earlier window wins.
_TIE_M = 1e-9


def robot_color(index: int) -> str:
    """The colour of robot ``index`` in every figure, as a hex string.

    Examples
    --------
    >>> robot_color(0), robot_color(1)
    ('#1f77b4', '#d62728')
    >>> robot_color(len(ROBOT_COLORS)) == robot_color(0)
    True
    """
    return ROBOT_COLORS[int(index) % len(ROBOT_COLORS)]


def _check_result(result) -> SimResult:
    if not isinstance(result, SimResult):
        raise ValueError(f"result must be a lfteach.result.SimResult, got {type(result).__name__}")
    return result


def _figure_axes(ax, figsize):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        return fig, ax
    if not hasattr(ax, "plot") or not hasattr(ax, "figure"):
        raise ValueError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax.figure, ax


def _shade(ax, result: SimResult, mask, color: str, gid: str, label: str) -> bool:
    """Shade the time spans of ``mask``; label only the first. True if anything was shaded."""
    spans = result.intervals(mask)
    for k, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color=color, alpha=_SPAN_ALPHA, lw=0, zorder=0, gid=gid,
                   label=label if k == 0 else "_nolegend_")
    return bool(spans)


# ---------------------------------------------------------------------- trajectories


def plot_trajectories(result: SimResult, ax=None):
    """Every robot's true, estimated and filtered trajectory on the map, one panel per robot.

    Three robots on one figure eight draw three paths a few decimetres apart, and an
    estimate a few centimetres off its truth hides under it; so each robot gets its own
    panel (all panels share the same x and y range, equal aspect). In each, in the
    robot's colour: the true trajectory as a wide pale line, the EKF estimate dashed and
    the low-pass filtered estimate (Eq. 22) dotted in black on top of it, so an estimate
    that leaves the truth shows as a line leaving the pale band; a circle where the robot
    started; the leader's path as a thin grey line. Where a robot's GPS was in an outage
    its true trajectory is overlaid by a thick translucent orange band, and where it had
    lost its link (dead reckoning) by a purple one; a band covers the samples of the
    outage plus the next one, the time span ``[t_start, t_end)`` of
    :meth:`SimResult.intervals`. The view is the trajectories and the path plus a
    margin of 1 m, inside the map ``0..map_size`` if
    ``result.scenario["simulation"]["map_size"]`` is given.

    Parameters
    ----------
    result : SimResult
        The run.
    ax : matplotlib.axes.Axes, optional
        Draw every robot into this one axes instead (a compact overview); by default a
        new figure with one panel per robot, stacked, and the legend to the right.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from lfteach.result import load_result
    >>> fig = plot_trajectories(load_result("run.npz"))    # doctest: +SKIP
    """
    res = _check_result(result)
    if ax is None:
        R = res.n_robots
        fig, grid = plt.subplots(R, 1, sharex=True, sharey=True, squeeze=False, layout="constrained",
                                 figsize=(9.0, 0.9 + 3.0 * R))
        panels = [(a, [i]) for i, a in enumerate(grid[:, 0])]
    else:
        fig, ax = _figure_axes(ax, None)
        panels = [(ax, list(range(res.n_robots)))]
    overlays = {"gps_outage": (res.gps_outage_mask, GPS_OUTAGE_COLOR),
                "link_loss": (res.link_loss_mask, LINK_LOSS_COLOR)}
    shown = set()
    for a, robots in panels:
        a.plot(res.path[:, 0], res.path[:, 1], color="0.6", lw=0.8, zorder=1, gid="path")
        for i in robots:
            name, c = res.robots[i], robot_color(i)
            truth, est, filt = res.truth[:, i], res.estimate[:, i], res.filtered[:, i]
            for kind, (mask_of, color) in overlays.items():
                for start, n in outage_runs(mask_of(i)).tolist():
                    seg = truth[start:min(start + n + 1, res.n_steps)]
                    a.plot(seg[:, 0], seg[:, 1], color=color, lw=8, alpha=0.35, solid_capstyle="butt",
                           zorder=2, gid=f"{name}:{kind}")
                    shown.add(kind)
            a.plot(truth[:, 0], truth[:, 1], color=c, lw=3.5, alpha=0.35, zorder=3, gid=f"{name}:truth")
            a.plot(est[:, 0], est[:, 1], color=c, lw=1.1, ls="--", zorder=4, gid=f"{name}:estimate")
            a.plot(filt[:, 0], filt[:, 1], color="k", lw=0.9, ls=":", zorder=4, gid=f"{name}:filtered")
            a.plot(truth[0, 0], truth[0, 1], ls="none", marker="o", ms=7, mfc=c, mec="k", zorder=5,
                   gid=f"{name}:start")
        if len(robots) == 1:
            a.set_title(res.robots[robots[0]], loc="left", fontsize="medium", color=robot_color(robots[0]))
        a.set_ylabel("y [m]")
        a.set_aspect("equal", adjustable="box")
    last = panels[-1][0]
    last.set_xlabel("x [m]")
    last.set_xlim(*_view(res, 0))
    last.set_ylim(*_view(res, 1))

    # one panel per robot names its robot in the panel's title (in its colour); one axes needs the colours
    handles = ([] if ax is None else
               [Line2D([], [], color=robot_color(i), lw=2, label=name) for i, name in enumerate(res.robots)])
    handles += [
        Line2D([], [], color="0.3", lw=3.5, alpha=0.35, label="true"),
        Line2D([], [], color="0.3", lw=1.1, ls="--", label="EKF estimate"),
        Line2D([], [], color="k", lw=0.9, ls=":", label="low-pass filtered (Eq. 22)"),
        Line2D([], [], color="0.6", lw=0.8, label="leader's path"),
        Line2D([], [], ls="none", marker="o", mfc="w", mec="k", label="start"),
    ]
    if "gps_outage" in shown:
        handles.append(Patch(color=GPS_OUTAGE_COLOR, alpha=0.35, label="GPS outage"))
    if "link_loss" in shown:
        handles.append(Patch(color=LINK_LOSS_COLOR, alpha=0.35, label="link loss (dead reckoning)"))
    panels[0][0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    title = f"Trajectories (seed {res.seed}, {res.duration:g} s)"
    if ax is None:
        fig.suptitle(title)
    else:
        ax.set_title(title)
    return fig


def _view(res: SimResult, axis: int) -> tuple[float, float]:
    """Limits of one axis (0: x, 1: y), m: every trajectory and the path plus 1 m, inside the map."""
    values = np.concatenate([res.truth[..., axis].ravel(), res.estimate[..., axis].ravel(),
                             res.filtered[..., axis].ravel(), res.path[:, axis]])
    values = values[np.isfinite(values)]
    lo, hi = float(values.min()) - 1.0, float(values.max()) + 1.0
    map_size = res.scenario.get("simulation", {}).get("map_size")
    if isinstance(map_size, int | float) and not isinstance(map_size, bool) and map_size > 0:
        inside = max(lo, 0.0), min(hi, float(map_size))
        if inside[0] < inside[1]:
            return inside
    return lo, hi


# ---------------------------------------------------------------------- the low-pass zoom


def lowpass_zoom_window(result: SimResult, robot="leader", width: float = 6.0, skip: float = 5.0):
    """The ``width``-second window where a robot's raw EKF estimate jitters most, in normal operation.

    The jitter of step ``k`` is the size of the second difference of the
    estimated position, ``|p[k+1] - 2 p[k] + p[k-1]|`` (m): zero on a straight
    line at constant speed, large where a correction kicks the estimate. The
    window of ``round(width / dt)`` steps with the largest total jitter wins
    (the earliest, on a tie within 1e-9 m). Normal operation means the window
    holds no step of the first ``skip`` seconds (the filter converging), of a
    GPS outage or link loss of the robot, or of the ``skip`` seconds after one
    (the big corrections of a recovery); if no window qualifies, only the first
    ``skip`` seconds are avoided, and if the run is too short for that either,
    the window starts as late as it can.

    Parameters
    ----------
    result : SimResult
        The run.
    robot : str or int
        Robot name or index.
    width : float
        Length of the window, s (> 0). A shorter run gives the whole run.
    skip : float
        Seconds avoided at the start and after each outage or link loss, s (>= 0).

    Returns
    -------
    (float, float)
        ``(t0, t1)``, both sample times, ``t1 - t0`` = ``width`` to a step.
    """
    res = _check_result(result)
    i = res.robot_index(robot)
    width = check_positive("width", width)
    skip = check_nonnegative("skip", skip)
    n_win = max(1, round(width / res.dt))
    N = res.n_steps
    if n_win >= N - 1:
        return 0.0, res.duration
    p = res.estimate[:, i, :2]
    jitter = np.zeros(N)
    jitter[1:-1] = np.linalg.norm(p[2:] - 2.0 * p[1:-1] + p[:-2], axis=-1)
    total = np.concatenate(([0.0], np.cumsum(jitter)))
    score = total[n_win + 1:] - total[:N - n_win]           # score[k]: steps k .. k + n_win

    early = res.t < skip - CLOCK_TOLERANCE
    disturbed = early | res.gps_outage_mask(i) | res.link_loss_mask(i)
    for _, end in res.intervals(res.gps_outage_mask(i) | res.link_loss_mask(i)):
        disturbed |= (res.t >= end - CLOCK_TOLERANCE) & (res.t < end + skip - CLOCK_TOLERANCE)
    for bad in (disturbed, early):
        n_bad = np.concatenate(([0], np.cumsum(bad)))
        clean = (n_bad[n_win + 1:] - n_bad[:N - n_win]) == 0     # window k holds no bad step
        if clean.any():
            break
    else:
        clean = np.zeros(N - n_win, dtype=bool)
        clean[-1] = True
    best = score[clean].max()
    # the earliest window within _TIE_M of the best: rounding noise on a calm straight line is no jitter
    k = int(np.flatnonzero(clean & (score >= best - _TIE_M))[0])
    return float(res.t[k]), float(res.t[k + n_win])


def _check_window(window, result: SimResult) -> tuple[float, float]:
    try:
        t0, t1 = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be a pair (t0, t1) of times in s, got {window!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise ValueError(f"window must have finite t0 < t1, got {window!r}")
    inside = (result.t >= t0 - CLOCK_TOLERANCE) & (result.t <= t1 + CLOCK_TOLERANCE)
    if inside.sum() < 2:
        raise ValueError(
            f"window must hold at least two samples of the run (0..{result.duration:g} s), got {window!r}"
        )
    return t0, t1


def plot_lowpass_zoom(result: SimResult, robot="leader", window=None, ax=None):
    """A close-up of a few seconds of one robot: how far the raw and the filtered estimate are off.

    On the map the low-pass filter's lag cannot be seen: the filtered estimate
    trails the raw one *along* the path, on the path. So the close-up is in the
    robot's own frame, against time: the error ``truth - estimate`` split into
    the part along the robot's true heading ("behind", > 0 when the estimate is
    behind the robot) and the part across it ("beside", > 0 when the estimate
    is to the robot's right), for the raw EKF estimate (the robot's colour,
    with a marker per step) and the low-pass filtered one of Eq. (22) (black).
    Zero is the truth. The filter shows twice: its "behind" line sits about a
    lag above the raw one (an arrow near the start marks the lag that Eq. (22)
    predicts at constant speed, ``(1 - alpha) / alpha`` steps times the
    distance driven per step, the window's mean commanded speed times ``dt``),
    and its lines are smoother where the raw estimate jumps at a correction.

    Parameters
    ----------
    result : SimResult
        The run.
    robot : str or int
        Robot name or index (default the leader).
    window : (float, float), optional
        ``(t0, t1)`` in s. Default: :func:`lowpass_zoom_window`, the 6 s where
        the raw estimate jitters most in normal operation (not in the first
        5 s, an outage or a link loss, nor in the 5 s after one).
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure (8 x 4 in) if omitted.

    Returns
    -------
    matplotlib.figure.Figure
        Lines with gids ``"<robot>:estimate"`` / ``"<robot>:filtered"`` (behind),
        ``"<robot>:estimate_beside"`` / ``"<robot>:filtered_beside"``,
        ``"<robot>:truth"`` (zero), and the arrow ``"lag"`` if the scenario gives ``lowpass_alpha``.

    Examples
    --------
    >>> from lfteach.result import load_result
    >>> fig = plot_lowpass_zoom(load_result("run.npz"), window=(47.0, 55.0))   # doctest: +SKIP
    """
    res = _check_result(result)
    i = res.robot_index(robot)
    name = res.robots[i]
    t0, t1 = _check_window(lowpass_zoom_window(res, i) if window is None else window, res)
    fig, ax = _figure_axes(ax, (8.0, 4.0))
    sel = (res.t >= t0 - CLOCK_TOLERANCE) & (res.t <= t1 + CLOCK_TOLERANCE)
    t = res.t[sel]
    c = robot_color(i)
    ax.axhline(0.0, color="0.5", lw=0.8, gid=f"{name}:truth", label="truth (zero error)")
    for kind, arr, color, marker, what in (
            ("estimate", res.estimate, c, "o", "EKF estimate (raw)"),
            ("filtered", res.filtered, "k", ".", "low-pass filtered (Eq. 22)")):
        behind, beside = _behind_beside(res, i, arr)
        ax.plot(t, behind[sel], color=color, lw=1.3, marker=marker, ms=3, label=f"{what}: behind",
                gid=f"{name}:{kind}")
        ax.plot(t, beside[sel], color=color, lw=0.9, ls="--", label=f"{what}: beside",
                gid=f"{name}:{kind}_beside")
    alpha = res.scenario.get("estimator", {}).get("lowpass_alpha")
    if isinstance(alpha, int | float) and not isinstance(alpha, bool) and 0.0 < alpha <= 1.0:
        # at constant speed v, Eq. (22) trails its input by (1 - alpha) / alpha steps: v dt each
        lag = (1.0 - alpha) / alpha * float(np.mean(np.abs(res.commands[sel, i, 0]))) * res.dt
        k = np.flatnonzero(sel)[min(int(0.06 * sel.sum()), sel.sum() - 1)]
        y0 = float(_behind_beside(res, i, res.estimate)[0][k])
        ax.annotate("", xy=(res.t[k], y0 + lag), xytext=(res.t[k], y0), gid="lag",
                    arrowprops={"arrowstyle": "<->", "lw": 0.9, "shrinkA": 0, "shrinkB": 0})
        ax.annotate(f" lag of Eq. (22):\n (1 − α)/α · v dt = {lag:.2f} m", (res.t[k], y0 + lag / 2),
                    va="center", fontsize="x-small")
        title = f"{name}: low-pass filter, α = {alpha:g}, t = {t0:.1f}–{t1:.1f} s"
    else:
        title = f"{name}: low-pass filter, t = {t0:.1f}–{t1:.1f} s"
    ax.set_title(title)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("truth − estimate [m]")
    ax.set_xlim(t0, t1)
    ax.legend(loc="best", fontsize="x-small", ncols=2)
    return fig


def _behind_beside(res: SimResult, i: int, estimate) -> tuple[np.ndarray, np.ndarray]:
    """``truth - estimate`` of robot ``i`` in its true frame, m: along its heading (behind), to its right."""
    e = res.truth[:, i, :2] - estimate[:, i, :2]
    c, s_ = np.cos(res.truth[:, i, 2]), np.sin(res.truth[:, i, 2])
    return e[:, 0] * c + e[:, 1] * s_, e[:, 1] * c - e[:, 0] * s_


# ---------------------------------------------------------------------- time series


def plot_position_errors(result: SimResult):
    """Each robot's x and y estimation error against time, inside its ±3σ band.

    One row of axes per robot. The errors are truth minus EKF estimate (m);
    the shaded band is ``±3 sqrt(P_xx)`` (the x error should stay inside it
    about 99.7 % of the time if the filter is consistent) and the thin dashed
    lines ``±3 sqrt(P_yy)``. Time spans of a GPS outage are shaded orange,
    link losses purple.

    Parameters
    ----------
    result : SimResult
        The run.

    Returns
    -------
    matplotlib.figure.Figure
        With ``R`` axes sharing the time axis.

    Examples
    --------
    >>> from lfteach.result import load_result
    >>> fig = plot_position_errors(load_result("run.npz"))    # doctest: +SKIP
    """
    res = _check_result(result)
    R = res.n_robots
    fig, axes = plt.subplots(R, 1, sharex=True, squeeze=False, layout="constrained",
                             figsize=(9.0, 1.2 + 2.0 * R))
    t = res.t
    for i, (name, ax) in enumerate(zip(res.robots, axes[:, 0], strict=True)):
        c = robot_color(i)
        err = res.truth[:, i, :2] - res.estimate[:, i, :2]
        three_sx = 3.0 * np.sqrt(np.maximum(res.covariance[:, i, 0, 0], 0.0))
        three_sy = 3.0 * np.sqrt(np.maximum(res.covariance[:, i, 1, 1], 0.0))
        _shade(ax, res, res.gps_outage_mask(i), GPS_OUTAGE_COLOR, "gps_outage", "GPS outage")
        _shade(ax, res, res.link_loss_mask(i), LINK_LOSS_COLOR, "link_loss", "link loss")
        ax.fill_between(t, -three_sx, three_sx, color=c, alpha=0.15, lw=0, label="±3σ x",
                        gid=f"{name}:3sigma_x")
        ax.plot(t, three_sy, color="0.3", lw=0.7, ls="--", label="±3σ y", gid=f"{name}:3sigma_y")
        ax.plot(t, -three_sy, color="0.3", lw=0.7, ls="--", gid=f"{name}:3sigma_y")
        ax.plot(t, err[:, 0], color=c, lw=1.0, label="x error", gid=f"{name}:x_error")
        ax.plot(t, err[:, 1], color="k", lw=0.8, alpha=0.7, label="y error", gid=f"{name}:y_error")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_ylabel("error [m]")
        ax.set_title(f"{name}: truth − EKF estimate", loc="left", fontsize="medium")
        ax.legend(loc="upper right", fontsize="x-small", ncols=3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 0].set_xlim(t[0], t[-1] + (res.dt if res.n_steps > 1 else 1.0))
    fig.suptitle("Position estimation error and its ±3σ band")
    return fig


#: Colour of the scripted fault windows in the consistency figure (neither orange nor purple).
FAULT_COLOR = "#c8b400"


def plot_consistency(mc_result):
    """NEES of every robot and NIS of every sensor, averaged over a Monte Carlo batch, with their bands.

    Top axes: the run-averaged NEES of each robot's pose (3 dof) against
    time; bottom axes: the run-averaged NIS of the GPS updates (solid) and of
    the camera updates (dashed), 2 dof, of every robot that has them. Each
    axes shows the two-sided 95 % chi-square band for the batch's number of
    runs (:func:`lfteach.consistency.chi2_band`) as a grey band (gid
    ``"nees_band"`` / ``"nis_band"``), and the scenario's scripted fault
    windows lightly shaded (gid ``"fault"``). A consistent filter keeps its
    average inside the band most of the time. The NEES at ``t = 0`` (the
    initial belief) is left out; the NIS is averaged over the runs that
    attempted an update at that step.

    Parameters
    ----------
    mc_result : lfteach.montecarlo.MonteCarloResult
        The batch.

    Returns
    -------
    matplotlib.figure.Figure
        With two axes sharing the time axis. Lines have gids
        ``"nees:<robot>"`` and ``"nis:<sensor>:<robot>"``.

    Examples
    --------
    >>> from lfteach import montecarlo
    >>> fig = plot_consistency(montecarlo.run(n_runs=50))    # doctest: +SKIP
    """
    from lfteach.consistency import average_over_runs, chi2_band, result_windows
    from lfteach.montecarlo import MonteCarloResult

    if not isinstance(mc_result, MonteCarloResult):
        raise ValueError(
            f"mc_result must be a lfteach.montecarlo.MonteCarloResult, got {type(mc_result).__name__}"
        )
    res = mc_result
    t = res.t
    fig, (ax_nees, ax_nis) = plt.subplots(2, 1, sharex=True, layout="constrained", figsize=(9.0, 6.5))
    windows = result_windows(res)
    for ax in (ax_nees, ax_nis):
        for k, (a, b) in enumerate(windows):
            ax.axvspan(a, b, color=FAULT_COLOR, alpha=0.12, lw=0, zorder=0, gid="fault",
                       label="scripted fault" if k == 0 else "_nolegend_")
    nees = res.nees()
    nees[:, 0] = np.nan
    lo, hi = chi2_band(3, res.n_runs)
    ax_nees.axhspan(lo, hi, color="0.5", alpha=0.25, lw=0, gid="nees_band",
                    label=f"95% band, {res.n_runs} runs")
    for i, name in enumerate(res.robots):
        ax_nees.plot(t, average_over_runs(nees[:, :, i]), color=robot_color(i), lw=1.0, label=name,
                     gid=f"nees:{name}")
    ax_nees.axhline(3.0, color="k", lw=0.6, ls=":")
    ax_nees.set_yscale("log")
    ax_nees.set_ylabel("ANEES (3 dof)")
    ax_nees.set_title("Pose NEES averaged over the runs", loc="left", fontsize="medium")
    ax_nees.legend(loc="upper right", fontsize="x-small", ncols=3)
    lo, hi = chi2_band(2, res.n_runs)
    ax_nis.axhspan(lo, hi, color="0.5", alpha=0.25, lw=0, gid="nis_band",
                   label=f"95% band, {res.n_runs} runs")
    for sensor, ls in (("gps", "-"), ("camera", "--")):
        values = res.nis(sensor)
        for i, name in enumerate(res.robots):
            if np.isfinite(values[:, :, i]).any():
                ax_nis.plot(t, average_over_runs(values[:, :, i]), color=robot_color(i), lw=1.0, ls=ls,
                            label=f"{sensor} {name}", gid=f"nis:{sensor}:{name}")
    ax_nis.axhline(2.0, color="k", lw=0.6, ls=":")
    ax_nis.set_yscale("log")
    ax_nis.set_ylabel("ANIS (2 dof)")
    ax_nis.set_xlabel("t [s]")
    ax_nis.set_title("Innovation NIS averaged over the runs that updated", loc="left", fontsize="medium")
    ax_nis.legend(loc="upper right", fontsize="x-small", ncols=3)
    ax_nis.set_xlim(t[0], t[-1] + (res.dt if res.n_steps > 1 else 1.0))
    fig.suptitle(f"Filter consistency over {res.n_runs} Monte Carlo runs")
    return fig


def plot_following_distance(result: SimResult):
    """Each follower's true distance to its predecessor against time.

    One row of axes per follower: the true following distance (m), the desired
    distance as a solid horizontal line, the safe distance
    (:attr:`SimResult.safe_distance`, half the desired unless set) dashed, and
    the time spans of the follower's link losses shaded purple. A run without
    followers gives one empty axes saying so.

    Parameters
    ----------
    result : SimResult
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from lfteach.result import load_result
    >>> fig = plot_following_distance(load_result("run.npz"))    # doctest: +SKIP
    """
    res = _check_result(result)
    F = len(res.followers)
    if F == 0:
        fig, ax = plt.subplots(figsize=(9.0, 2.5), layout="constrained")
        ax.text(0.5, 0.5, "no followers in this run", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return fig
    fig, axes = plt.subplots(F, 1, sharex=True, squeeze=False, layout="constrained",
                             figsize=(9.0, 1.2 + 2.0 * F))
    distance = res.following_distance()
    d, safe = res.desired_distance, res.safe_distance
    for i, ax in enumerate(axes[:, 0], start=1):
        name = res.robots[i]
        _shade(ax, res, res.link_loss_mask(i), LINK_LOSS_COLOR, "link_loss", "link loss")
        ax.plot(res.t, distance[:, i], color=robot_color(i), lw=1.2, label="true distance",
                gid=f"{name}:distance")
        ax.axhline(d, color="k", lw=1.0, label=f"desired {d:g} m", gid="desired_distance")
        ax.axhline(safe, color="k", lw=1.0, ls="--", label=f"safe {safe:g} m", gid="safe_distance")
        top = max(1.35 * d, 1.1 * float(np.max(distance[:, i])))     # room for the legend above the lines
        ax.set_ylim(0.0, top)
        ax.set_ylabel("distance [m]")
        ax.set_title(f"{name} to {res.robots[i - 1]}", loc="left", fontsize="medium")
        ax.legend(loc="upper right", fontsize="x-small", ncols=4)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 0].set_xlim(res.t[0], res.t[-1] + (res.dt if res.n_steps > 1 else 1.0))
    fig.suptitle("Following distance")
    return fig


# ---------------------------------------------------------------------- saving


FIGURES = {
    "trajectories": plot_trajectories,
    "lowpass_zoom": plot_lowpass_zoom,
    "position_errors": plot_position_errors,
    "following_distance": plot_following_distance,
}


def save_figures(result: SimResult, out_dir, *, dpi: float = 120, formats=("png",)) -> list[Path]:
    """Draw every figure of :data:`FIGURES` and write it to ``out_dir/<name>.<format>``.

    Each file is written atomically (a temporary file renamed into place), so an
    interrupted run never leaves a truncated figure. Each figure is closed once
    written (also if writing fails), so a long session or a batch of runs does
    not pile up open figures.

    Parameters
    ----------
    result : SimResult
        The run.
    out_dir : str or os.PathLike
        Folder to write into; created (with its parents) if missing.
    dpi : float
        Resolution of raster formats, dots per inch (> 0).
    formats : str or sequence of str
        File formats matplotlib can write, e.g. ``("png", "pdf")``.

    Returns
    -------
    list of pathlib.Path
        The files written, figure by figure, format by format.

    Examples
    --------
    >>> from lfteach.result import load_result
    >>> save_figures(load_result("run.npz"), "figures")    # doctest: +SKIP
    [PosixPath('figures/trajectories.png'), PosixPath('figures/lowpass_zoom.png'), ...]
    """
    res = _check_result(result)
    dpi = check_positive("dpi", dpi)
    formats = (formats,) if isinstance(formats, str) else tuple(formats)
    supported = FigureCanvasBase.get_supported_filetypes()
    if not formats or any(not isinstance(f, str) or f not in supported for f in formats):
        raise ValueError(f"formats must be a non-empty sequence of {sorted(supported)}, got {formats!r}")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out_dir {str(out)!r} cannot be created ({exc.strerror or exc})") from None
    paths = []
    for name, draw in FIGURES.items():
        fig = draw(res)
        try:
            for fmt in formats:
                path = out / f"{name}.{fmt}"
                with atomic_file(path) as f:   # never a half-written figure
                    fig.savefig(f, dpi=dpi, format=fmt)
                paths.append(path)
        finally:
            plt.close(fig)
    return paths


# ----------------------------------------------------------------- building blocks for the notebooks
def covariance_ellipse(ax, mean, cov, *, nsigma: float = 3.0, **style):
    """Draw the ``nsigma`` ellipse of a 2-D Gaussian (position block of P) on ``ax``.

    The ellipse's axes are the eigenvectors of ``cov`` with half-lengths
    ``nsigma * sqrt(eigenvalue)``: the region a ``nsigma``-sigma error stays in.

    Parameters
    ----------
    ax : matplotlib Axes
    mean : array_like, shape (2,) or more
        Centre, m (only the first two entries are used).
    cov : array_like, shape (2, 2) or larger
        Covariance, m^2 (only the top-left 2x2 block is used).
    nsigma : float, optional
        How many standard deviations, > 0.
    **style
        Passed to :class:`matplotlib.patches.Ellipse` (``edgecolor``, ``alpha``...).

    Returns
    -------
    matplotlib.patches.Ellipse
    """
    from matplotlib.patches import Ellipse

    nsigma = check_positive("nsigma", nsigma)
    m = np.asarray(mean, dtype=float)[:2]
    C = np.asarray(cov, dtype=float)[:2, :2]
    if not (np.isfinite(m).all() and np.isfinite(C).all()):
        raise ValueError("mean and cov must be finite")
    vals, vecs = np.linalg.eigh(0.5 * (C + C.T))
    vals = np.clip(vals, 0.0, None)
    angle = math.degrees(math.atan2(vecs[1, 1], vecs[0, 1]))
    style.setdefault("facecolor", "none")
    style.setdefault("edgecolor", "C0")
    e = Ellipse(m, 2 * nsigma * math.sqrt(vals[1]), 2 * nsigma * math.sqrt(vals[0]), angle=angle, **style)
    ax.add_patch(e)
    return e


def draw_robot(ax, pose, *, size: float = 0.6, color: str = "C0", **style):
    """Draw a robot as a triangle pointing along its heading; returns the Polygon."""
    from matplotlib.patches import Polygon

    x, y, th = (float(v) for v in np.asarray(pose, dtype=float)[:3])
    size = check_positive("size", size)
    c, s_ = math.cos(th), math.sin(th)
    local = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    pts = local @ np.array([[c, s_], [-s_, c]]) + [x, y]
    style.setdefault("alpha", 0.9)
    poly = Polygon(pts, closed=True, facecolor=color, edgecolor="black", linewidth=0.6, **style)
    ax.add_patch(poly)
    return poly


def animate_poses(ts, poses, *, path=None, estimates=None, labels=None, frames: int = 40,
                  trail: float = 10.0, figsize=(6.0, 6.0), limits=None, interval: int = 100):
    """An animation of robots moving: triangles at their poses, with a fading trail.

    Parameters
    ----------
    ts : array_like, shape (N,)
        Times, s.
    poses : array_like, shape (N, R, 3) or (N, 3)
        True poses of R robots.
    path : array_like, shape (M, 2), optional
        A path to draw underneath (grey).
    estimates : array_like, shape like ``poses``, optional
        Estimated poses, drawn as dashed trails.
    labels : sequence of str, optional
        One label per robot.
    frames : int, optional
        Number of frames (evenly spaced over the run); keep it small, each is drawn.
    trail : float, optional
        Seconds of trail behind each robot.
    figsize, limits, interval
        Figure size (in), axis limits ``((x0, x1), (y0, y1))`` (default: fit
        the data), milliseconds between frames.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Show it in a notebook with :func:`animation_html` (``to_jshtml``: no ffmpeg needed).
    """
    from matplotlib.animation import FuncAnimation

    ts = np.asarray(ts, dtype=float)
    X = np.asarray(poses, dtype=float)
    if X.ndim == 2:
        X = X[:, None, :]
    if X.ndim != 3 or X.shape[0] != ts.shape[0] or X.shape[2] < 3:
        raise ValueError(f"poses must have shape (N, R, 3) with N = len(ts) = {ts.shape[0]}, got {X.shape}")
    E = None
    if estimates is not None:
        E = np.asarray(estimates, dtype=float)
        E = E[:, None, :] if E.ndim == 2 else E
        if E.shape[:2] != X.shape[:2]:
            raise ValueError(f"estimates must have the shape of poses {X.shape}, got {E.shape}")
    n_frames = int(check_positive("frames", frames))
    idx = np.unique(np.linspace(0, len(ts) - 1, n_frames).round().astype(int))
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    plt.close(fig)                      # the animation shows it; no stray static copy
    if path is not None:
        P = np.asarray(path, dtype=float)
        ax.plot(P[:, 0], P[:, 1], color="0.75", lw=1, zorder=0)
    if limits is None:
        pts = X[:, :, :2].reshape(-1, 2)
        lo, hi = pts.min(axis=0) - 2, pts.max(axis=0) + 2
        limits = ((lo[0], hi[0]), (lo[1], hi[1]))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    names = list(labels) if labels is not None else [f"robot {i}" for i in range(X.shape[1])]
    trails = [ax.plot([], [], color=robot_color(i), lw=2, label=names[i])[0] for i in range(X.shape[1])]
    est_trails = ([ax.plot([], [], color=robot_color(i), lw=1, ls="--")[0] for i in range(X.shape[1])]
                  if E is not None else [])
    title = ax.set_title("")
    bodies: list = []
    dt = ts[1] - ts[0] if len(ts) > 1 else 1.0
    n_trail = max(1, round(trail / dt))
    ax.legend(loc="upper right", fontsize=8)
    # lay the figure out once, then freeze it: re-running the layout on every frame
    # costs about a quarter of the animation's time
    fig.get_layout_engine().execute(fig)
    fig.set_layout_engine("none")

    def update(frame):
        k = idx[frame]
        for b in bodies:
            b.remove()
        bodies.clear()
        k0 = max(0, k - n_trail)
        for i, line in enumerate(trails):
            line.set_data(X[k0:k + 1, i, 0], X[k0:k + 1, i, 1])
            bodies.append(draw_robot(ax, X[k, i], color=robot_color(i)))
        for i, line in enumerate(est_trails):
            line.set_data(E[k0:k + 1, i, 0], E[k0:k + 1, i, 1])
        title.set_text(f"t = {ts[k]:.1f} s")
        return [*trails, *est_trails, *bodies, title]

    return FuncAnimation(fig, update, frames=len(idx), interval=interval, blit=False)


def animate_result(result: SimResult, *, frames: int = 40, trail: float = 10.0, **kw):
    """:func:`animate_poses` for a run: every robot's true pose, estimates dashed, over the path."""
    result = _check_result(result)
    size = result.scenario.get("simulation", {}).get("map_size")
    limits = ((0.0, float(size)), (0.0, float(size))) if size else None
    return animate_poses(result.t, result.truth, path=result.path, estimates=result.estimate,
                         labels=result.robots, frames=frames, trail=trail, limits=limits, **kw)


#: matplotlib's animation player (:meth:`~matplotlib.animation.Animation.to_jshtml`) links Font
#: Awesome from a CDN for its button icons: a ``<link>`` element whose address names font-awesome.
FONT_AWESOME_LINK = re.compile(r"""<link\b[^>]*\bhref\s*=\s*["']?[^"'>\s]*font-?awesome[^>]*>""", re.I)

#: The player's button icons without Font Awesome: one or two characters each, drawn by CSS on the
#: icon classes of the player's markup (``fa-play``...), so the buttons read the same offline.
PLAYER_CSS = """
.anim-buttons .fa { font-style: normal; font-family: sans-serif; }
.anim-buttons .fa-minus::before { content: "\\2212"; }
.anim-buttons .fa-plus::before { content: "+"; }
.anim-buttons .fa-fast-backward::before { content: "|\\25C0\\25C0"; }
.anim-buttons .fa-step-backward::before { content: "|\\25C0"; }
.anim-buttons .fa-play::before { content: "\\25B6"; }
.anim-buttons .fa-pause::before { content: "\\2016"; }
.anim-buttons .fa-step-forward::before { content: "\\25B6|"; }
.anim-buttons .fa-fast-forward::before { content: "\\25B6\\25B6|"; }
.anim-buttons .fa-play.fa-flip-horizontal { display: inline-block; transform: scaleX(-1); }
"""


def offline_player(html: str) -> str:
    """``html`` with matplotlib's Font Awesome link replaced by the player's icons drawn inline.

    Every ``<link>`` that loads Font Awesome (:data:`FONT_AWESOME_LINK`) is
    dropped and, if there was one, a ``<style>`` with :data:`PLAYER_CSS` is put
    in front, so the play, pause and step buttons keep recognisable icons with
    nothing loaded from the network. HTML without such a link comes back
    unchanged, so this can be applied to any HTML output (the static site does).

    Parameters
    ----------
    html : str
        HTML, e.g. from :meth:`matplotlib.animation.Animation.to_jshtml`.

    Returns
    -------
    str

    Examples
    --------
    >>> page = '<link rel="stylesheet" href="https://cdn.example/font-awesome/4.4.0/x.css"><div>player</div>'
    >>> out = offline_player(page)
    >>> "font-awesome" in out, out.startswith("<style>"), out.endswith("<div>player</div>")
    (False, True, True)
    >>> offline_player("<p>no player</p>")
    '<p>no player</p>'
    """
    if not isinstance(html, str):
        raise ValueError(f"html must be a string, got {type(html).__name__}")
    html, n_links = FONT_AWESOME_LINK.subn("", html)
    return f"<style>{PLAYER_CSS}</style>\n{html}" if n_links else html


def animation_html(anim) -> str:
    """The animation as self-contained HTML/JavaScript (``to_jshtml``; needs no ffmpeg or network).

    Every frame is embedded in the page, and the player's button icons are drawn
    by an inline style instead of Font Awesome from a CDN (:func:`offline_player`),
    so the player works offline. The whole player sits in a
    ``<div class="lf-animation">``.

    In a notebook: ``IPython.display.HTML(animation_html(anim))``.
    """
    return f'<div class="lf-animation">\n{offline_player(anim.to_jshtml(default_mode="once"))}\n</div>'
