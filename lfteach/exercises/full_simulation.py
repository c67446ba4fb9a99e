"""Checks for the exercises of notebook 12 (the full three-robot simulation).

* :func:`check_persistent_outage`: a change to :func:`exercise_scenario` that
  makes the leader's GPS outage persistent, checked by running it and reading
  its events;
* :func:`check_rmse`: the RMS position error computed from a result's arrays,
  against ``result.metrics()``;
* :func:`check_comm_lost_time`: a value read from the event list.

Examples
--------
>>> print(check_persistent_outage(None))       # doctest: +ELLIPSIS
[not attempted] persistent outage: not attempted yet. ...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    check_value,
    correct,
    diagnose_by_variants,
    incorrect,
    not_attempted,
)
from lfteach.lessons.outages import quiet_logs
from lfteach.progress import exercise
from lfteach.result import SimResult
from lfteach.scenario import Scenario, load_scenario
from lfteach.sim import simulate

__all__ = [
    "EXERCISE_CHANGES",
    "check_comm_lost_time",
    "check_persistent_outage",
    "check_rmse",
    "exercise_scenario",
    "rmse_position",
]

#: How :func:`exercise_scenario` differs from the default: 30 s, no random outages, one short GPS outage.
EXERCISE_CHANGES = {
    "simulation": {"duration": 30.0},
    "sensors": {"gps_outage_probability": 0.0},
    "faults": [{"kind": "gps_outage", "robot": "leader", "start": 10.0, "end": 11.5}],
}


def exercise_scenario() -> Scenario:
    """The scenario of exercise 1: the default, 30 s long, with a single 1.5 s leader GPS outage.

    Random GPS outages are off, so the only outage is the scripted one; it is
    shorter than the 2 s ``gps_outage_timeout``, so it never turns persistent.

    Returns
    -------
    Scenario

    Examples
    --------
    >>> sc = exercise_scenario()
    >>> sc.faults, sc.sensors.gps_outage_timeout
    ((Fault(kind='gps_outage', robot='leader', start=10.0, end=11.5),), 2.0)
    """
    return load_scenario().with_values(EXERCISE_CHANGES)


def _leader_gps_windows(sc: Scenario) -> list[tuple[float, float]]:
    return [(f.start, f.end) for f in sc.faults_for("leader", "gps_outage")]


@exercise("12", 1)
def check_persistent_outage(changes, seed: int = 0) -> Feedback:
    """Check a change to :func:`exercise_scenario` that makes the leader's GPS outage persistent.

    The changes are applied with ``exercise_scenario().with_values(changes)``
    and the scenario is run (seed ``seed``, its messages silenced). Correct when
    the leader has a ``gps_outage_persistent`` event; the feedback says when it
    came and when the GPS was restored.

    Parameters
    ----------
    changes : dict or None
        Same layout as a scenario file, e.g. ``{"sensors": {...}}`` or
        ``{"faults": [...]}``.
    seed : int, optional
        Seed of the run.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> print(check_persistent_outage({}))       # doctest: +ELLIPSIS
    [incorrect] persistent outage: no persistent outage: the leader's longest GPS outage lasts 1.5 s ...
    """
    name = "persistent outage"
    if not attempted(changes):
        return not_attempted(name, "Replace ``None`` with a dict of changes, run the cell, then run this "
                                   "check again.")
    if not isinstance(changes, dict):
        return incorrect(name, f"changes must be a dict laid out like a scenario file, e.g. "
                               f"{{'sensors': {{'gps_outage_timeout': 1.0}}}}; got {type(changes).__name__}")
    try:
        sc = exercise_scenario().with_values(changes)
    except ValueError as exc:  # ScenarioError: one line naming the section and key
        return incorrect(name, f"the scenario does not accept these changes: {exc}")
    with quiet_logs():
        result = simulate(sc, seed=seed)
    persistent = result.events_of("gps_outage_persistent", "leader")
    restored = result.events_of("gps_restored", "leader")
    timeout = sc.sensors.gps_outage_timeout
    if not persistent:
        windows = _leader_gps_windows(sc)
        longest = max((b - a for a, b in windows), default=0.0)
        if not windows and sc.sensors.gps_outage_probability == 0.0:
            return incorrect(name, "the leader has no GPS outage at all any more (no scripted gps_outage "
                                   "fault and no random outages): an outage has to happen first.")
        if sc.simulation.duration <= min((a for a, _ in windows), default=math.inf):
            return incorrect(name, f"the run ends at {sc.simulation.duration:g} s, before the outage starts.")
        return incorrect(name, f"no persistent outage: the leader's longest GPS outage lasts {longest:g} s "
                               f"but gps_outage_timeout is {timeout:g} s. The monitor of §VII declares an "
                               "outage persistent only when the time since the last valid fix reaches the "
                               "timeout: make the outage longer, or the timeout shorter.")
    first = persistent[0]
    after = [e for e in restored if e.t > first.t]
    tail = (f" and the first valid fix ended it at t = {after[0].t:.1f} s (gps_restored)." if after else
            ", and it lasted to the end of the run (no gps_restored event).")
    return correct(name, f"the leader's outage turned persistent at t = {first.t:.1f} s "
                         f"(timeout {timeout:g} s){tail}")


# ------------------------------------------------------------------ exercise 2: RMSE


def rmse_position(result: SimResult, robot: str) -> float:
    """The reference: ``result.metrics()["robots"][robot]["rmse_position_m"]``.

    Parameters
    ----------
    result : SimResult
    robot : str
        Robot name.

    Returns
    -------
    float
        Root mean square of the distance between true and estimated position over every step, m.
    """
    return float(result.metrics()["robots"][robot]["rmse_position_m"])


def _err(result, robot):
    i = result.robot_index(robot)
    return result.truth[:, i, :2] - result.estimate[:, i, :2]


_RMSE_MISTAKES = [
    (lambda res, r: float(np.mean(np.sum(_err(res, r) ** 2, axis=-1))),
     "That is the mean squared error: take its square root (RMSE = sqrt(mean(e^2)))."),
    (lambda res, r: float(np.mean(np.hypot(*_err(res, r).T))),
     "That is the mean error distance. RMS squares first, averages, then takes the root: "
     "sqrt(mean(dx^2 + dy^2))."),
    (lambda res, r: float(np.sqrt(np.mean(_err(res, r) ** 2))),
     "You averaged over x and y separately (the mean of 2N squares): the position error of a step is "
     "the distance sqrt(dx^2 + dy^2), so average dx^2 + dy^2 over the N steps."),
    (lambda res, r: float(np.sqrt(np.mean(np.sum(
        (res.truth[:, res.robot_index(r), :2] - res.filtered[:, res.robot_index(r), :2]) ** 2, axis=-1)))),
     "You used result.filtered (the low-pass estimate); rmse_position_m is about the EKF estimate, "
     "result.estimate."),
    (lambda res, r: float(np.sqrt(np.mean(np.sum(
        (res.truth[:, res.robot_index(r)] - res.estimate[:, res.robot_index(r)]) ** 2, axis=-1)))),
     "You included the heading: the position error uses only x and y (the first two entries)."),
    (lambda res, r: float(np.sqrt(np.mean(np.sum(
        (res.truth[:, res.robot_index(r), :2] - res.gps[:, res.robot_index(r)]) ** 2, axis=-1)))),
     "You compared with the GPS fixes; the estimate is result.estimate."),
]


@exercise("12", 2)
def check_rmse(fn, result: SimResult) -> Feedback:
    """Check ``fn(result, robot) -> float``: the RMS position error of one robot over the run.

    Parameters
    ----------
    fn : callable
        The learner's function.
    result : SimResult
        A run (the notebook's).

    Returns
    -------
    Feedback
        Compared with ``result.metrics()`` for every robot of the run.
    """
    if not isinstance(result, SimResult):
        raise ValueError(f"result must be a SimResult, got {type(result).__name__}")
    return check_function(
        fn,
        rmse_position,
        [(result, name) for name in result.robots],
        name="RMS position error",
        rtol=1e-9,
        diagnose=diagnose_by_variants(_RMSE_MISTAKES),
        what=f"equals result.metrics()['robots'][robot]['rmse_position_m'] for all {len(result.robots)} "
             "robots.",
    )


# -------------------------------------------------------- exercise 3: the event list


@exercise("12", 3)
def check_comm_lost_time(value, result: SimResult, robot: str = "follower_1") -> Feedback:
    """Check the time at which ``robot`` declared its link lost (its first ``comm_lost`` event).

    Parameters
    ----------
    value : float or None
        The learner's answer, s.
    result : SimResult
        The run the question is about.
    robot : str, optional
        The follower.

    Returns
    -------
    Feedback
    """
    name = f"when {robot} lost its link"
    if not isinstance(result, SimResult):
        raise ValueError(f"result must be a SimResult, got {type(result).__name__}")
    if not attempted(value):
        return not_attempted(name, "Replace ``None`` with your answer, run the cell, then run this check "
                                   "again.")
    lost = result.events_of("comm_lost", robot)
    if not lost:
        raise ValueError(f"robot {robot!r} never lost its link in this run")
    expected = lost[0].t
    known = []
    starts = [e.t for e in result.events_of("fault_start", robot)]
    if starts:
        known.append((starts[0], "That is when the scripted link loss started. The follower cannot know it "
                                 "then: it declares the link lost only after comm_timeout seconds without "
                                 "a message (look for the kind 'comm_lost')."))
    known += [(e.t, "That is when the link came back (comm_restored); the question is when it was lost.")
              for e in result.events_of("comm_restored", robot)]
    known += [(e.t, f"That is {e.robot}'s comm_lost event; the question is about {robot}.")
              for e in result.events_of("comm_lost") if e.robot != robot]
    try:
        v = float(value)
    except (TypeError, ValueError):
        return incorrect(name, f"expected a time in seconds, got {value!r}")
    hint = next((msg for t, msg in known if math.isclose(v, t, abs_tol=0.05)), None)
    if hint is None:
        hint = "Filter the events: result.events_of('comm_lost', robot) and read the t of the first."
    return check_value(v, expected, name=name, atol=0.05, rtol=0.0, hint=hint,
                       what=f"t = {expected:.1f} s ({lost[0].detail}).")
