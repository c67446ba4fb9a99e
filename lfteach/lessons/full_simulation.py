"""Computations behind notebook 12 (the full three-robot simulation): a playground that re-runs it.

The playground widget changes a few numbers of the default scenario (GPS noise,
the rate at which random GPS outages start, the followers' PID gains, the
leader's lookahead) and runs :func:`lfteach.simulate` again. To answer within a
slider release the run is short, :data:`PLAYGROUND_DURATION` seconds, with the
default scenario's three faults (a leader GPS outage, then a link loss on each
follower's link) placed at the same points of the shorter run and kept long
enough to outlast their timeouts, so every mechanism still shows.

The monitors of §VII-VIII log a warning each time an outage turns persistent
or a link is lost; :func:`quiet_logs` (from :mod:`lfteach.lessons.outages`)
silences them while the widget re-runs, so a slider move does not print a page
of messages.

The notebook's figures that need more than a few lines are drawn here:
:func:`draw_playground` (the playground's figure, static and in the widget) and
:func:`draw_commands` (one robot's commands when the controllers see the
low-passed estimate against the raw one, from :func:`controller_input_runs`).
Like every drawing function of the lessons they take an Axes or a Figure and
never import matplotlib themselves.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_nonnegative, check_positive, check_probability
from lfteach.lessons.outages import quiet_logs
from lfteach.result import SimResult
from lfteach.scenario import Scenario, load_scenario
from lfteach.sim import simulate

__all__ = [
    "CONTROLLER_INPUTS",
    "PLAYGROUND_DURATION",
    "PLAYGROUND_FAULTS",
    "Playground",
    "controller_input_runs",
    "draw_commands",
    "draw_playground",
    "playground_run",
    "playground_scenario",
    "quiet_logs",
]

#: What the controllers can be given (``[estimator] controller_input``): Eq. (22)'s output, or the EKF's.
CONTROLLER_INPUTS = ("filtered", "raw")

#: Length of a playground run, s: short enough for a slider (about 60 ms).
PLAYGROUND_DURATION = 40.0
#: The playground's scripted faults: (kind, robot, start, end), start and end as fractions of the run.
PLAYGROUND_FAULTS = (
    ("gps_outage", "leader", 0.25, 0.45),
    ("comm_loss", "follower_1", 0.50, 0.68),
    ("comm_loss", "follower_2", 0.75, 0.93),
)


def playground_scenario(
    gps_noise_std: float = 0.5,
    gps_outage_probability: float = 0.005,
    kp: float = 1.0,
    ki: float = 0.1,
    kd: float = 0.0,
    lookahead: float = 2.0,
    *,
    duration: float = PLAYGROUND_DURATION,
    base: Scenario | None = None,
) -> Scenario:
    """The default scenario, shortened, with the playground's numbers in it.

    Parameters
    ----------
    gps_noise_std : float, optional
        GPS noise per axis, m, > 0 (``[sensors] gps_noise_std``; paper: 0.5).
    gps_outage_probability : float, optional
        Chance per step that a random GPS outage starts, in [0, 1]
        (``[sensors] gps_outage_probability``; paper: 0.005).
    kp, ki, kd : float, optional
        The followers' PID gains, >= 0 (``[followers]``), in 1/s, 1/s^2, -.
    lookahead : float, optional
        The leader's pure-pursuit lookahead, m, > 0 (``[leader] lookahead``).
    duration : float, optional
        Length of the run, s (a whole number of steps); the faults of
        :data:`PLAYGROUND_FAULTS` are placed at their fractions of it.
    base : Scenario, optional
        Scenario to start from; default: the embedded default scenario.

    Returns
    -------
    Scenario

    Raises
    ------
    lfteach.ScenarioError
        If a value is out of range; the message names the section and key.

    Examples
    --------
    >>> sc = playground_scenario(kp=2.0)
    >>> sc.simulation.duration, sc.followers.kp, sc.faults[0]
    (40.0, 2.0, Fault(kind='gps_outage', robot='leader', start=10.0, end=18.0))
    """
    base = load_scenario() if base is None else base
    if not isinstance(base, Scenario):
        raise ValueError(f"base must be a Scenario, got {type(base).__name__}")
    duration = check_positive("duration", duration)
    faults = [
        {"kind": kind, "robot": robot, "start": round(a * duration, 6), "end": round(b * duration, 6)}
        for kind, robot, a, b in PLAYGROUND_FAULTS
        if robot in base.robot_names
    ]
    return base.with_values({
        "simulation": {"duration": duration},
        "sensors": {
            "gps_noise_std": check_positive("gps_noise_std", gps_noise_std),
            "gps_outage_probability": check_probability("gps_outage_probability", gps_outage_probability),
        },
        "followers": {
            "kp": check_nonnegative("kp", kp),
            "ki": check_nonnegative("ki", ki),
            "kd": check_nonnegative("kd", kd),
        },
        "leader": {"lookahead": check_positive("lookahead", lookahead)},
        "faults": faults,
    })


class Playground(NamedTuple):
    """One playground run: the result and its metrics.

    Attributes
    ----------
    result : SimResult
        The run (arrays, events, scenario).
    metrics : dict
        ``result.metrics()``.
    """

    result: SimResult
    metrics: dict


def playground_run(
    gps_noise_std: float = 0.5,
    gps_outage_probability: float = 0.005,
    kp: float = 1.0,
    ki: float = 0.1,
    kd: float = 0.0,
    lookahead: float = 2.0,
    *,
    duration: float = PLAYGROUND_DURATION,
    seed: int = 0,
) -> Playground:
    """Run the shortened default scenario with the playground's numbers, quietly.

    :func:`playground_scenario` builds the scenario; :func:`lfteach.simulate`
    runs it with ``seed``; the monitors' log messages are silenced
    (:func:`quiet_logs`), the events are still in ``result.events``.

    Parameters
    ----------
    gps_noise_std, gps_outage_probability, kp, ki, kd, lookahead : float, optional
        As in :func:`playground_scenario`.
    duration : float, optional
        Length of the run, s.
    seed : int, optional
        Seed of the run, >= 0.

    Returns
    -------
    Playground

    Examples
    --------
    >>> run = playground_run(seed=1)
    >>> run.result.truth.shape
    (401, 3, 3)
    >>> [e.kind for e in run.result.events_of(robot="follower_1") if e.kind.startswith("comm")]
    ['comm_lost', 'comm_restored']
    """
    sc = playground_scenario(gps_noise_std, gps_outage_probability, kp, ki, kd, lookahead, duration=duration)
    with quiet_logs():
        result = simulate(sc, seed=check_count("seed", seed))
    return Playground(result, result.metrics())


def draw_playground(run: Playground, fig) -> None:
    """The playground's figure on ``fig``: the map (left), position errors and following distance (right).

    Left: the leader's path (grey), each robot's true (solid) and estimated
    (dashed) trajectory. Top right: each robot's position error against time,
    the leader's GPS outages shaded orange, the leader's RMSE (every step) in
    the title. Bottom right: each follower's true following distance, the
    desired one as a black line, link losses shaded purple; the title gives the
    largest distance error over every step and over normal driving alone (the
    window of ``distance_error_max_m``: after the first 10 s, outside each link
    loss and the 10 s after it), so that what the title says is what the curve
    shows.

    Parameters
    ----------
    run : Playground
        From :func:`playground_run`.
    fig : matplotlib.figure.Figure
        An empty figure to draw on.
    """
    from lfteach import plotting

    res, m = run
    axes = fig.subplot_mosaic([["map", "err"], ["map", "dist"]], width_ratios=(1.15, 1))
    ax = axes["map"]
    ax.plot(res.path[:, 0], res.path[:, 1], color="0.75", lw=0.8)
    for i, name in enumerate(res.robots):
        c = plotting.robot_color(i)
        ax.plot(res.truth[:, i, 0], res.truth[:, i, 1], color=c, lw=1.4, label=name)
        ax.plot(res.estimate[:, i, 0], res.estimate[:, i, 1], color=c, lw=0.8, ls="--")
        axes["err"].plot(res.t, res.position_error()[:, i], color=c, lw=1)
    for k, (a, b) in enumerate(res.intervals(res.gps_outage_mask("leader"))):
        axes["err"].axvspan(a, b, color=plotting.GPS_OUTAGE_COLOR, alpha=0.2, lw=0,
                            label="leader's GPS outage" if k == 0 else "_nolegend_")
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]", title="true (solid), estimated (dashed)")
    ax.legend(fontsize=7)
    axes["err"].set(xlabel="t [s]", ylabel="position error [m]")
    axes["err"].set_title(f"leader's RMSE {m['robots']['leader']['rmse_position_m']:.2f} m", fontsize=10)
    d = res.following_distance()
    for i in range(1, res.n_robots):
        axes["dist"].plot(res.t, d[:, i], color=plotting.robot_color(i), lw=1)
        for a, b in res.intervals(res.link_loss_mask(i)):
            first = not any(p.get_label() == "link loss" for p in axes["dist"].patches)
            axes["dist"].axvspan(a, b, color=plotting.LINK_LOSS_COLOR, alpha=0.12, lw=0,
                                 label="link loss" if first else "_nolegend_")
    axes["dist"].axhline(res.desired_distance, color="k", lw=0.8)
    normal = max((m["robots"][f]["distance_error_max_m"] or 0.0 for f in res.followers), default=0.0)
    every = float(np.nanmax(np.abs(res.distance_error()[:, 1:]))) if res.followers else 0.0
    axes["dist"].set(xlabel="t [s]", ylabel="following distance [m]")
    axes["dist"].set_title(f"distance error ≤ {every:.2f} m; in normal driving ≤ {normal:.2f} m", fontsize=10)
    for name, where in (("err", "upper right"), ("dist", "upper left")):
        if axes[name].patches:
            axes[name].legend(fontsize=7, loc=where)


def controller_input_runs(scenario: Scenario | None = None, seed: int = 0) -> dict[str, SimResult]:
    """The same run twice: the controllers given the low-passed estimate (Eq. 22), and the raw EKF one.

    Only ``[estimator] controller_input`` differs; the seed, and so every noise
    and outage, is the same. The monitors' log messages are silenced.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the embedded default scenario.
    seed : int, optional
        Seed of both runs, >= 0.

    Returns
    -------
    dict
        ``{"filtered": SimResult, "raw": SimResult}`` (the keys of :data:`CONTROLLER_INPUTS`).

    Examples
    --------
    >>> sc = load_scenario().with_values({"simulation": {"duration": 5.0}})
    >>> runs = controller_input_runs(sc)
    >>> [r.scenario["estimator"]["controller_input"] for r in runs.values()]
    ['filtered', 'raw']
    """
    sc = load_scenario() if scenario is None else scenario
    if not isinstance(sc, Scenario):
        raise ValueError(f"scenario must be a Scenario or None, got {type(sc).__name__}")
    seed = check_count("seed", seed)
    with quiet_logs():
        return {ci: simulate(sc.with_values({"estimator": {"controller_input": ci}}), seed=seed)
                for ci in CONTROLLER_INPUTS}


def draw_commands(ax, runs: dict, robot="leader", window=(47.0, 55.0), command: str = "omega"):
    """One robot's commanded turn rate (or speed) in both runs of :func:`controller_input_runs`; returns ax.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    runs : dict
        ``{"filtered": SimResult, "raw": SimResult}``.
    robot : str or int
        Robot name or index.
    window : (float, float)
        Times shown, s (``t0 < t1``).
    command : str
        ``"omega"`` (turn rate, rad/s) or ``"v"`` (speed, m/s).
    """
    if set(runs) != set(CONTROLLER_INPUTS):
        raise ValueError(f"runs must have the keys {CONTROLLER_INPUTS}, got {sorted(runs)}")
    if command not in ("omega", "v"):
        raise ValueError(f"command must be 'omega' or 'v', got {command!r}")
    t0, t1 = (float(w) for w in window)
    if not t0 < t1:
        raise ValueError(f"window must have t0 < t1, got {window!r}")
    j = 1 if command == "omega" else 0
    style = {"filtered": {"color": "k", "lw": 1.6, "label": "sees the low-passed estimate (default)"},
             "raw": {"color": "C1", "lw": 1.0, "label": "sees the raw EKF estimate"}}
    for ci in CONTROLLER_INPUTS:
        res = runs[ci]
        i = res.robot_index(robot)
        sel = (res.t >= t0 - 1e-9) & (res.t <= t1 + 1e-9)
        ax.plot(res.t[sel], res.commands[sel, i, j], **style[ci])
    name = runs["filtered"].robots[runs["filtered"].robot_index(robot)]
    ax.set(xlabel="t [s]", ylabel="commanded turn rate ω [rad/s]" if j else "commanded speed v [m/s]",
           title=f"{name}'s command, same run and noise", xlim=(t0, t1))
    ax.legend(fontsize=8)
    return ax
