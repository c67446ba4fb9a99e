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
"""

from __future__ import annotations

from typing import NamedTuple

from lfteach._validate import check_count, check_nonnegative, check_positive, check_probability
from lfteach.lessons.outages import quiet_logs
from lfteach.result import SimResult
from lfteach.scenario import Scenario, load_scenario
from lfteach.sim import simulate

__all__ = [
    "PLAYGROUND_DURATION",
    "PLAYGROUND_FAULTS",
    "Playground",
    "playground_run",
    "playground_scenario",
    "quiet_logs",
]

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
