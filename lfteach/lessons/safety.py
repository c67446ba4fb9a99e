"""Computations behind notebook 11b (followers never collide): steering through a link loss.

Notebook 11 settled what a follower *believes* while its predecessor's broadcasts
stop; this module is about what it *does*:

* :func:`stopped_predecessor_runs`: the full simulation (:func:`lfteach.simulate`)
  of a leader that stops at the end of a straight path while its follower hears
  nothing, once with the paper's fallback (``link_loss_policy =
  "last_velocity"``, which drives on towards where the last message says the
  leader should be) and once with the default (``"camera"``: the camera's range,
  the safety layer and the blind stop);
* :func:`stop_and_go_run`: a braking rule such as :func:`lfteach.pid.safe_speed`
  on its own, behind a predecessor that stops dead twice on a straight road
  (the test drive of the notebook's first exercise);
* :func:`draw_stop` and :func:`draw_stop_and_go`: the notebook's figures of the
  two, on a matplotlib figure (the static ones and the widget's).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_nonnegative, check_positive
from lfteach.lessons.outages import quiet_logs
from lfteach.scenario import load_scenario
from lfteach.sim import simulate

__all__ = [
    "LEADER_BRAKES_AT",
    "STEERING_COLORS",
    "STEERING_LABELS",
    "STEERING_POLICIES",
    "STOP_AND_GO_PROFILE",
    "StopAndGo",
    "StoppedPredecessor",
    "draw_stop",
    "draw_stop_and_go",
    "stop_and_go_run",
    "stopped_predecessor_runs",
]

# ------------------------------------------------------- steering through a link loss

#: The two ``[followers] link_loss_policy`` values, in the order of :class:`StoppedPredecessor`'s rows.
STEERING_POLICIES = ("last_velocity", "camera")
#: Labels for figures and tables.
STEERING_LABELS = {
    "last_velocity": "last velocity (the paper, Sec. VIII)",
    "camera": "camera + safety layer (default)",
}
#: Their colours in the figures.
STEERING_COLORS = {"last_velocity": "tab:red", "camera": "tab:green"}
#: When the leader of :func:`stopped_predecessor_runs` starts to brake, s: it drives the built-in
#: straight path (40 m on the 50 m map) once at 1 m/s, and pure pursuit glides in from one
#: lookahead (2 m) before the end: (40 - 2) m / (1 m/s). It stands still about 5 s later.
LEADER_BRAKES_AT = 38.0
_SETTLE = 8.0       # s simulated after the link returns (and at least 12 s after the leader brakes)


class StoppedPredecessor(NamedTuple):
    """Result of :func:`stopped_predecessor_runs`: one scenario, both link-loss policies, the same seed.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Step times, s.
    policies : tuple of str
        :data:`STEERING_POLICIES`, the order of the first axis below.
    gap : ndarray, shape (2, N)
        True distance from the follower to the leader, m (what the referee sees).
    follower_speed : ndarray, shape (2, N)
        The follower's commanded speed, m/s.
    leader_speed : ndarray, shape (N,)
        The leader's commanded speed, m/s (the same in both runs).
    link_lost, camera_lost : ndarray of bool, shape (N,)
        Where the scripted link loss and camera loss are active.
    loss_start, loss_end : float
        The scripted link loss, s (equal when there is none).
    leader_brakes_at, leader_stopped_at : float
        First step at which the leader is slower than its cruise speed, and first
        step at which it stands still, s (NaN if it does not within the run).
    desired_distance, safe_distance : float
        The followers' desired and safe distances, m.
    cruise_speed, kp : float
        The leader's cruise speed, m/s, and the followers' proportional gain, 1/s:
        without feedforward a follower at ``cruise_speed`` needs a distance error
        of about ``cruise_speed / kp``.
    min_gap, time_below_safe : dict of str to float
        Per policy: ``min_separation_m`` and ``time_below_safe_distance_s`` of the
        follower from :meth:`lfteach.result.SimResult.metrics`, m and s.
    events : dict of str to tuple
        Per policy: the follower's events as ``(t, kind, detail)``, without
        ``measurement_rejected``.
    """

    t: np.ndarray
    policies: tuple
    gap: np.ndarray
    follower_speed: np.ndarray
    leader_speed: np.ndarray
    link_lost: np.ndarray
    camera_lost: np.ndarray
    loss_start: float
    loss_end: float
    leader_brakes_at: float
    leader_stopped_at: float
    desired_distance: float
    safe_distance: float
    cruise_speed: float
    kp: float
    min_gap: dict
    time_below_safe: dict
    events: dict


def _first_time(t: np.ndarray, mask: np.ndarray) -> float:
    return float(t[np.argmax(mask)]) if mask.any() else float("nan")


def stopped_predecessor_runs(
    loss_duration: float = 12.0,
    stop_after: float = 3.0,
    *,
    camera_loss: tuple[float, float] | None = None,
    seed: int = 0,
) -> StoppedPredecessor:
    """A leader stops at the end of its path while its follower hears nothing: both link-loss policies.

    The default scenario with one follower, the leader on the built-in straight
    path driven once (``laps = 1``; it starts to brake at
    :data:`LEADER_BRAKES_AT` and stands still about 5 s later), no random GPS
    outages, and one scripted link loss on ``follower_1`` that starts
    ``stop_after`` seconds before the leader brakes and lasts ``loss_duration``
    seconds. The same scenario and seed run with ``link_loss_policy =
    "last_velocity"`` (the paper's fallback of Sec. VIII) and ``"camera"`` (the
    default). The monitors' log messages are silenced (the events are in the
    result), so a widget can re-run this quietly; a run takes well under 0.1 s.

    Parameters
    ----------
    loss_duration : float, optional
        Length of the link loss, s, >= 0 (0: none).
    stop_after : float, optional
        How long after the link is lost the leader starts to brake, s, in [0, 30].
    camera_loss : (float, float), optional
        A scripted camera loss on ``follower_1`` from ``start`` to ``end``, s
        (``0 <= start < end``); None: the camera works throughout.
    seed : int, optional
        Seed of the run, >= 0.

    Returns
    -------
    StoppedPredecessor

    Raises
    ------
    ValueError
        If a value is out of its range, naming it.

    Examples
    --------
    >>> runs = stopped_predecessor_runs(12.0, 3.0)
    >>> runs.loss_start, runs.loss_end
    (35.0, 47.0)
    >>> bool(runs.min_gap["last_velocity"] < 0.3 < runs.safe_distance < runs.min_gap["camera"])
    True
    >>> runs.time_below_safe["camera"]
    0.0
    """
    length = check_nonnegative("loss_duration", loss_duration)
    lead = check_finite("stop_after", stop_after)
    if not 0.0 <= lead <= 30.0:
        raise ValueError(f"stop_after must be in [0, 30] s, got {stop_after!r}")
    seed = check_count("seed", seed)
    start = round(LEADER_BRAKES_AT - lead, 1)
    end = round(start + length, 1)
    faults = []
    if end > start:
        faults.append({"kind": "comm_loss", "robot": "follower_1", "start": start, "end": end})
    last = end
    if camera_loss is not None:
        try:
            c0, c1 = (check_finite("camera_loss", c) for c in camera_loss)
        except TypeError:
            raise ValueError(f"camera_loss must be (start, end) in s, got {camera_loss!r}") from None
        if not 0.0 <= c0 < c1:
            raise ValueError(f"camera_loss must have 0 <= start < end, got {camera_loss!r}")
        faults.append({"kind": "camera_loss", "robot": "follower_1", "start": c0, "end": c1})
        last = max(last, c1)
    duration = float(np.ceil(max(LEADER_BRAKES_AT + 12.0, last + _SETTLE)))
    base = load_scenario().with_values({
        "simulation": {"duration": duration},
        "leader": {"path": "straight", "laps": 1},
        "followers": {"count": 1},
        "sensors": {"gps_outage_probability": 0.0},
        "faults": faults,
    })
    gaps, speeds, events, min_gap, below = [], [], {}, {}, {}
    with quiet_logs():
        for policy in STEERING_POLICIES:
            res = simulate(base.with_values({"followers": {"link_loss_policy": policy}}), seed=seed)
            gaps.append(res.following_distance()[:, 1])
            speeds.append(res.commands[:, 1, 0])
            m = res.metrics()["robots"]["follower_1"]
            min_gap[policy], below[policy] = m["min_separation_m"], m["time_below_safe_distance_s"]
            events[policy] = tuple((e.t, e.kind, e.detail) for e in res.events_of(robot="follower_1")
                                   if e.kind != "measurement_rejected")
    t, v_lead = res.t, res.commands[:, 0, 0]
    cruise = base.leader.speed
    return StoppedPredecessor(
        t=t,
        policies=STEERING_POLICIES,
        gap=np.array(gaps),
        follower_speed=np.array(speeds),
        leader_speed=v_lead,
        link_lost=res.fault_mask("comm_loss", 1),
        camera_lost=res.fault_mask("camera_loss", 1),
        loss_start=start,
        loss_end=max(start, end),
        leader_brakes_at=_first_time(t, (t > 1.0) & (v_lead < cruise - 1e-6)),
        leader_stopped_at=_first_time(t, (t > 1.0) & (v_lead == 0.0)),
        desired_distance=base.followers.desired_distance,
        safe_distance=base.followers.safe_distance,
        cruise_speed=cruise,
        kp=base.followers.kp,
        min_gap=min_gap,
        time_below_safe=below,
        events=events,
    )


# ------------------------------------------------------- the braking rule on a 1-D road

#: The predecessor of :func:`stop_and_go_run`: ``(from t in s, speed in m/s)``, a step profile.
#: It stands, drives off, stops dead, drives off again and stops again.
STOP_AND_GO_PROFILE = ((0.0, 0.0), (2.0, 1.0), (10.0, 0.0), (16.0, 1.0), (22.0, 0.0))


class StopAndGo(NamedTuple):
    """Result of :func:`stop_and_go_run`, time-first, one entry per step.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Step times, s.
    predecessor, follower : ndarray, shape (N,)
        Positions along the road, m.
    gap : ndarray, shape (N,)
        ``predecessor - follower``, m (the truth).
    measured : ndarray, shape (N,)
        The gap the braking rule was given at each step: the true gap one step
        earlier (the camera's frame is a step old when it is used), m.
    predecessor_speed : ndarray, shape (N,)
        The predecessor's speed over ``[t_k, t_k + dt)``, m/s.
    speed : ndarray, shape (N,)
        The follower's speed over ``[t_k, t_k + dt)``: what the rule returned, m/s.
    command : float
        The speed the controller above the rule asks for throughout, m/s.
    safe_distance, safety_time, dt : float
        The rule's parameters and the step, m, s, s.
    """

    t: np.ndarray
    predecessor: np.ndarray
    follower: np.ndarray
    gap: np.ndarray
    measured: np.ndarray
    predecessor_speed: np.ndarray
    speed: np.ndarray
    command: float
    safe_distance: float
    safety_time: float
    dt: float


def stop_and_go_run(
    rule,
    *,
    safe_distance: float = 1.5,
    safety_time: float = 1.0,
    command: float = 1.0,
    start_gap: float = 1.2,
    duration: float = 30.0,
    dt: float = 0.1,
) -> StopAndGo:
    """A follower behind a stop-and-go predecessor on a straight road, braked by ``rule``.

    The predecessor follows :data:`STOP_AND_GO_PROFILE`. The controller above
    the safety layer asks for ``command`` all the time, as a follower that
    trusts a stale broadcast ("the predecessor drives on") would; the follower
    drives at ``rule(command, measured_gap, safe_distance, safety_time)``. The
    measured gap is the true one of the step before (a camera frame is a step
    old by the time it is used), so a rule that closes the whole margin in one
    step overshoots. The follower starts ``start_gap`` behind the standing
    predecessor (inside the safe distance, by default).

    Parameters
    ----------
    rule : callable
        ``rule(v, gap, safe_distance, safety_time) -> float``, e.g.
        :func:`lfteach.pid.safe_speed`.
    safe_distance : float, optional
        m, > 0.
    safety_time : float, optional
        s, > 0.
    command : float, optional
        The controller's speed command, m/s, >= 0.
    start_gap : float, optional
        Initial gap, m, >= 0.
    duration : float, optional
        Length of the run, s, > 0.
    dt : float, optional
        Step, s, > 0.

    Returns
    -------
    StopAndGo

    Raises
    ------
    ValueError
        A parameter out of range, or ``rule`` returned something that is not a
        finite number (the message says at which step).

    Examples
    --------
    >>> from lfteach.pid import safe_speed
    >>> run = stop_and_go_run(safe_speed)
    >>> bool(run.gap.min() >= 1.2 and run.speed.min() >= 0.0), round(float(run.gap[-1]), 2)
    (True, 1.5)
    """
    safe = check_positive("safe_distance", safe_distance)
    T = check_positive("safety_time", safety_time)
    v_cmd = check_nonnegative("command", command)
    g0 = check_nonnegative("start_gap", start_gap)
    dt = check_positive("dt", dt)
    n = max(1, round(check_positive("duration", duration) / dt)) + 1
    t = dt * np.arange(n)
    starts = np.array([s for s, _ in STOP_AND_GO_PROFILE])
    vp = np.array([v for _, v in STOP_AND_GO_PROFILE])[np.searchsorted(starts, t + 1e-9, side="right") - 1]
    p, x = np.empty(n), np.empty(n)
    v, measured = np.empty(n), np.empty(n)
    p[0], x[0] = g0, 0.0
    for k in range(n):
        measured[k] = p[max(k - 1, 0)] - x[max(k - 1, 0)]
        out = rule(v_cmd, float(measured[k]), safe, T)
        try:
            v[k] = float(out)
        except (TypeError, ValueError):
            raise ValueError(f"rule returned {out!r} at t = {t[k]:.1f} s, not a number") from None
        if not np.isfinite(v[k]):
            raise ValueError(f"rule returned {v[k]} at t = {t[k]:.1f} s, not a finite number")
        if k + 1 < n:
            p[k + 1], x[k + 1] = p[k] + vp[k] * dt, x[k] + v[k] * dt
    return StopAndGo(t=t, predecessor=p, follower=x, gap=p - x, measured=measured, predecessor_speed=vp,
                     speed=v, command=v_cmd, safe_distance=safe, safety_time=T, dt=dt)


# --------------------------------------------------------------------- figures (no matplotlib import)
def _shade(ax, t, mask, color, alpha) -> None:
    """Shade each stretch of ``t`` where ``mask`` holds, to the end of its last step."""
    if mask.any():
        dt = t[1] - t[0]
        edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=alpha, lw=0)


def draw_stop(runs: StoppedPredecessor, fig) -> None:
    """Notebook 11b's figure on ``fig``: the true gap (top) and the speeds (bottom) of both policies.

    The link loss is shaded purple, a camera loss orange; the dotted line is where the
    leader starts to brake. The time axis starts 8 s before the link loss.

    Parameters
    ----------
    runs : StoppedPredecessor
        From :func:`stopped_predecessor_runs`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes sharing the time axis are added to it.
    """
    ax_gap, ax_v = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    for ax in (ax_gap, ax_v):
        _shade(ax, runs.t, runs.link_lost, "#7b3fb5", 0.12)
        _shade(ax, runs.t, runs.camera_lost, "tab:orange", 0.25)
        ax.axvline(runs.leader_brakes_at, color="0.4", ls=":", lw=1)
    for i, p in enumerate(runs.policies):
        ax_gap.plot(runs.t, runs.gap[i], color=STEERING_COLORS[p],
                    label=f"{STEERING_LABELS[p]}: min {runs.min_gap[p]:.2f} m")
        ax_v.plot(runs.t, runs.follower_speed[i], color=STEERING_COLORS[p], lw=1.2)
    ax_v.plot(runs.t, runs.leader_speed, color="k", lw=1, label="leader")
    ax_gap.axhline(runs.desired_distance, color="k", lw=0.8, label="desired distance")
    ax_gap.axhline(runs.safe_distance, color="k", lw=0.8, ls="--", label="safe distance")
    window = runs.t >= runs.loss_start - 8.0
    top = min(16.0, max(6.0, 1.1 * runs.gap[:, window].max()))
    ax_gap.set(ylabel="true gap to the leader [m]", ylim=(0, top), xlim=(runs.t[window][0], runs.t[-1]),
               title="link lost (purple); the leader brakes at the dotted line")
    ax_v.set(xlabel="time [s]", ylabel="speed [m/s]", ylim=(-0.05, 1.6))
    ax_gap.legend(fontsize=7, loc="upper left")
    ax_v.legend(fontsize=7, loc="upper left")


def draw_stop_and_go(drive: StopAndGo, fig, *, title: str = "the braking rule, stop and go") -> None:
    """Notebook 11b's figure of :func:`stop_and_go_run` on ``fig``: the gap (top), both speeds (bottom).

    Parameters
    ----------
    drive : StopAndGo
        From :func:`stop_and_go_run`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes sharing the time axis are added to it.
    title : str, optional
        The top panel's title.
    """
    ax_gap, ax_v = fig.subplots(2, 1, sharex=True)
    ax_gap.plot(drive.t, drive.gap, color="tab:green", label="gap")
    ax_gap.axhline(drive.safe_distance, color="k", ls="--", lw=0.8, label="safe distance")
    ax_gap.set(ylabel="gap [m]", ylim=(0, max(3.2, 1.05 * float(drive.gap.max()))), title=title)
    ax_v.plot(drive.t, drive.predecessor_speed, color="k", lw=1, label="predecessor")
    ax_v.plot(drive.t, drive.speed, color="tab:green", label="follower")
    ax_v.set(xlabel="time [s]", ylabel="speed [m/s]")
    for ax in (ax_gap, ax_v):
        ax.legend(fontsize=7, loc="upper right")
