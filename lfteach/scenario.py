"""Scenario files: one TOML file configures one run of the three-robot simulation.

A scenario says how long the run is, what the robots are, which path the leader
drives, how noisy the sensors are, how the estimators are tuned and which faults
are scripted. The package carries a default scenario
(``lfteach/scenarios/default.toml``, printed by :func:`default_scenario_text`);
its values are the defaults of every key, so a file of your own gives only what
it changes::

    # slower leader, no scripted faults
    faults = []

    [leader]
    speed = 0.5          # m/s

Layering rules
--------------
* A section's keys are merged one by one: keys the file does not give keep their
  default value.
* ``[[faults]]`` is a list, not a table: a file that gives any ``[[faults]]``
  entry (or ``faults = []``) replaces the whole default list.
* ``leader.path`` is a built-in path name (:data:`lfteach.paths.PATH_NAMES`) or a
  CSV file, relative to the folder of the scenario file. It is loaded when the
  scenario is, so a bad path fails at once, not in the middle of a run.

Everything is checked when the file is read. A mistake raises
:class:`ScenarioError` (a ``ValueError``) whose one-line message names the file,
the section and the key: ``"my.toml: [sensors] gps_noise_std must be > 0, got
-0.5"``. A misspelt key is reported with the closest known one, never ignored.

Examples
--------
>>> s = load_scenario()                      # the embedded default
>>> s.sensors.gps_noise_std, s.sensors.comm_timeout, s.simulation.n_steps
(0.5, 5.0, 1000)
>>> s.robot_names
('leader', 'follower_1', 'follower_2')
>>> s.path
Path(name='figure_eight', n_points=401, length=104.878)
>>> quiet = s.with_values({"sensors": {"gps_outage_probability": 0.0}, "faults": []})
>>> quiet.faults, quiet.sensors.gps_outage_probability
((), 0.0)
>>> s.with_values({"leader": {"sped": 1.5}})
Traceback (most recent call last):
...
lfteach.scenario.ScenarioError: <default> (modified): [leader] sped: unknown key; did you mean 'speed'?
known keys: path, speed, lookahead, laps
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import os
import tomllib
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path as _FilePath
from typing import NamedTuple

from lfteach import outages, paths
from lfteach._validate import (
    check_count,
    check_finite,
    check_nonnegative,
    check_positive,
    check_probability,
)
from lfteach.kinematics import DifferentialDrive

__all__ = [
    "CONTROLLER_INPUTS",
    "CROSS_COVARIANCES",
    "ENCODER_DESIGNS",
    "FAULT_KINDS",
    "KEY_DOMAINS",
    "LINK_LOSS_POLICIES",
    "MAX_FOLLOWERS",
    "MAX_STEPS",
    "WHOLE_STEPS_RTOL",
    "EstimatorConfig",
    "Fault",
    "FaultError",
    "FollowersConfig",
    "KeyDomain",
    "LeaderConfig",
    "Scenario",
    "ScenarioError",
    "SensorConfig",
    "SimulationConfig",
    "default_scenario_text",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_toml",
]

ENCODER_DESIGNS = ("input", "measurement")
CROSS_COVARIANCES = ("tracked", "ignored")
CONTROLLER_INPUTS = ("filtered", "raw")
FAULT_KINDS = ("gps_outage", "comm_loss", "camera_loss")
LINK_LOSS_POLICIES = ("camera", "last_velocity")
#: ``[leader] laps``: drive a closed path again and again until the run ends.
UNTIL_END = "until_end"
#: ``[followers] safe_distance``: half of ``desired_distance``.
AUTO = "auto"
MAX_FOLLOWERS = 10
MAX_STEPS = 1_000_000   # a typo such as duration = 1200000 should not freeze a notebook
#: A duration is a whole number of steps when ``round(duration / dt) * dt`` is within this of it, relative.
WHOLE_STEPS_RTOL = 1e-9

_TWO_PI = 2.0 * math.pi
_FAULT_KEYS = ("kind", "robot", "start", "end")


class KeyDomain(NamedTuple):
    """What one scenario key accepts on its own: its type and its range.

    Attributes
    ----------
    kind : str
        ``"number"`` (int or float, finite), ``"integer"`` (int, not bool),
        ``"bool"``, ``"text"`` or ``"choice"`` (one of ``choices``).
    low, high : float
        Bounds of a number or integer (``-inf``/``inf``: unbounded).
    low_open, high_open : bool
        Whether the bound itself is excluded.
    choices : tuple of str
        The allowed words of a ``"choice"``; for a number or an integer, the
        words it takes besides (``"auto"``, ``"until_end"``).
    """

    kind: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    def contains(self, value) -> bool:
        """Whether ``value`` is inside this domain (type and range).

        Examples
        --------
        >>> d = KEY_DOMAINS["sensors"]["gps_outage_probability"]
        >>> d.contains(0.0), d.contains(1.0), d.contains(1.5), d.contains(True)
        (True, True, False, False)
        """
        if self.kind == "bool":
            return isinstance(value, bool)
        if self.kind == "text":
            return isinstance(value, str)
        if self.kind == "choice" or isinstance(value, str):
            return isinstance(value, str) and value in self.choices
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.kind == "integer" and not isinstance(value, int):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return math.isfinite(value) and above and below


_POSITIVE = KeyDomain("number", 0.0, math.inf, low_open=True)
_NONNEGATIVE = KeyDomain("number", 0.0)
_PROBABILITY = KeyDomain("number", 0.0, 1.0)
_UNIT = KeyDomain("number", 0.0, 1.0, low_open=True)

#: Every key of a scenario file, section by section, with what it accepts on its
#: own (``"faults"``: the keys of one ``[[faults]]`` entry). Relations between
#: keys are checked on top of this (:class:`Scenario`): ``duration`` a whole
#: number of ``dt`` steps (at most :data:`MAX_STEPS`); speeds within the wheels'
#: top speed; ``camera_min_range < desired_distance < camera_max_range``; a
#: fault's ``end > start`` on a robot that exists and can have it; the path
#: inside the map. The fuzz tests draw their scenarios from this table, so a new
#: key must be added here (``tests/test_fuzz_scenarios.py`` checks the table
#: against the default file and against the checks).
KEY_DOMAINS: dict[str, dict[str, KeyDomain]] = {
    "simulation": {"dt": _POSITIVE, "duration": _POSITIVE, "seed": KeyDomain("integer", 0),
                   "map_size": _POSITIVE},
    "robot": {"wheel_radius": _POSITIVE, "wheel_base": _POSITIVE, "max_wheel_speed": _POSITIVE},
    "leader": {"path": KeyDomain("text"), "speed": _POSITIVE, "lookahead": _POSITIVE,
               "laps": KeyDomain("integer", 1, choices=(UNTIL_END,))},
    "followers": {"count": KeyDomain("integer", 0, MAX_FOLLOWERS), "desired_distance": _POSITIVE,
                  "kp": _NONNEGATIVE, "ki": _NONNEGATIVE, "kd": _NONNEGATIVE, "max_speed": _POSITIVE,
                  "heading_gain": _POSITIVE, "gps": KeyDomain("bool"),
                  "safe_distance": KeyDomain("number", 0.0, math.inf, low_open=True, choices=(AUTO,)),
                  "link_loss_policy": KeyDomain("choice", choices=LINK_LOSS_POLICIES)},
    "sensors": {
        **dict.fromkeys(("gps_noise_std", "encoder_noise_std", "camera_range_std", "camera_bearing_std",
                         "camera_min_range", "camera_max_range"), _POSITIVE),
        "camera_field_of_view": KeyDomain("number", 0.0, _TWO_PI, low_open=True),
        "gps_outage_probability": _PROBABILITY,
        **dict.fromkeys(("gps_outage_mean_duration", "gps_outage_timeout", "comm_timeout"), _POSITIVE),
        "comm_drop_probability": _PROBABILITY,
    },
    "estimator": {
        "encoder_design": KeyDomain("choice", choices=ENCODER_DESIGNS),
        "controller_input": KeyDomain("choice", choices=CONTROLLER_INPUTS),
        "cross_covariance": KeyDomain("choice", choices=CROSS_COVARIANCES),
        "lowpass_alpha": _UNIT,
        **dict.fromkeys(("initial_position_std", "initial_heading_std", "process_position_std",
                         "process_heading_std", "process_speed_std", "process_yaw_rate_std"), _POSITIVE),
        "gate_probability": _UNIT,
        "reseed_after_rejections": KeyDomain("integer", 1),
    },
    "faults": {"kind": KeyDomain("choice", choices=FAULT_KINDS), "robot": KeyDomain("text"),
               "start": _NONNEGATIVE, "end": KeyDomain("number")},
}


class ScenarioError(ValueError):
    """A scenario file or dict is wrong; the one-line message names file, section and key.

    Examples
    --------
    >>> str(ScenarioError("my.toml: [leader] speed must be > 0,\\ngot 0.0"))
    'my.toml: [leader] speed must be > 0, got 0.0'
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class FaultError(ScenarioError):
    """A ``[[faults]]`` entry does not fit the scenario (a :class:`ScenarioError` like any other)."""


# ------------------------------------------------------------------------ field checks


def _number_or_word(name: str, value, word: str) -> float:
    """A finite number, for a key that also takes the word ``word`` (handled by the caller)."""
    if isinstance(value, str):
        raise ValueError(f"{name} must be a number or {word!r}, got {value!r}")
    try:
        return check_positive(name, value)
    except ValueError:
        raise ValueError(f"{name} must be a number > 0 or {word!r}, got {value!r}") from None


def _laps(name: str, value) -> int | str:
    if isinstance(value, str) and value == UNTIL_END:
        return value
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1 or {UNTIL_END!r}, got {value!r}")
    return int(value)


def _one_of(name: str, value, allowed: tuple[str, ...]) -> str:
    text = _string(name, value)
    if text not in allowed:
        close = difflib.get_close_matches(text, allowed, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {text!r}{hint}")
    return text


def _string(name: str, value) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {type(value).__name__} {value!r}")
    return value


def _flag(name: str, value) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {type(value).__name__} {value!r}")
    return value


def _unit_interval(name: str, value) -> float:
    """A number in (0, 1]."""
    out = check_finite(name, value)
    if not 0.0 < out <= 1.0:
        raise ValueError(f"{name} must be in (0, 1], got {out!r}")
    return out


def _checked(obj, checks: dict) -> None:
    """Run ``checks[name](name, value)`` on every field and store the normalised value."""
    for name, check in checks.items():
        object.__setattr__(obj, name, check(name, getattr(obj, name)))


# ----------------------------------------------------------------------- config classes


@dataclass(frozen=True)
class SimulationConfig:
    """The ``[simulation]`` section: time axis, seed and map.

    Attributes
    ----------
    dt : float
        Time step, s (> 0).
    duration : float
        Length of the run, s (> 0); a whole number of steps, within ``WHOLE_STEPS_RTOL`` relative.
    seed : int
        Seed of the random generator used when the simulation is given none (>= 0).
    map_size : float
        Side of the square map, m (> 0); GPS fixes are clamped to ``[0, map_size]``.

    Examples
    --------
    >>> SimulationConfig(dt=0.1, duration=120.0, seed=0, map_size=50.0).n_steps
    1200
    >>> SimulationConfig(dt=0.1, duration=1.25, seed=0, map_size=50.0)
    Traceback (most recent call last):
    ...
    ValueError: duration must be a whole number of steps dt = 0.1 s, got 1.25 s (12.5 steps)
    """

    dt: float
    duration: float
    seed: int
    map_size: float

    def __post_init__(self):
        _checked(self, {"dt": check_positive, "duration": check_positive,
                        "seed": check_count, "map_size": check_positive})
        steps = self.duration / self.dt
        if abs(round(steps) * self.dt - self.duration) > WHOLE_STEPS_RTOL * self.duration or round(steps) < 1:
            raise ValueError(f"duration must be a whole number of steps dt = {self.dt:g} s, "
                             f"got {self.duration:g} s ({steps:.6g} steps)")
        if round(steps) > MAX_STEPS:
            raise ValueError(f"duration must be at most {MAX_STEPS} steps of dt = {self.dt:g} s, "
                             f"got {self.duration:g} s ({round(steps)} steps)")

    @property
    def n_steps(self) -> int:
        """Number of steps in the run, ``round(duration / dt)``."""
        return round(self.duration / self.dt)


@dataclass(frozen=True)
class LeaderConfig:
    """The ``[leader]`` section.

    Attributes
    ----------
    path : str
        A built-in path name (:data:`lfteach.paths.PATH_NAMES`) or a CSV file,
        kept as written; :attr:`Scenario.path` holds the loaded path.
    speed : float
        Cruise speed, m/s (> 0).
    lookahead : float
        Pure-pursuit lookahead distance, m (> 0).
    laps : int or "until_end"
        How many times the leader drives a closed path (one whose ends meet:
        the figure eight, the circle, a CSV path back at its start), >= 1; or
        ``"until_end"`` (the default): lap after lap until the run ends, so a
        longer ``duration`` is a longer drive. An open path is driven once and
        the leader stops at its end.

    Examples
    --------
    >>> LeaderConfig(path="circle", speed=1, lookahead=2.0).speed
    1.0
    >>> LeaderConfig(path="circle", speed=1.0, lookahead=2.0, laps=0)
    Traceback (most recent call last):
    ...
    ValueError: laps must be an integer >= 1 or 'until_end', got 0
    """

    path: str
    speed: float
    lookahead: float
    laps: int | str = UNTIL_END

    def __post_init__(self):
        _checked(self, {"path": _string, "speed": check_positive, "lookahead": check_positive,
                        "laps": _laps})


@dataclass(frozen=True)
class FollowersConfig:
    """The ``[followers]`` section: how many followers, and their PID distance keeping.

    Attributes
    ----------
    count : int
        Number of followers, 0 to :data:`MAX_FOLLOWERS`; robot k follows robot k-1.
    desired_distance : float
        Distance to keep to the predecessor, m (> 0).
    kp, ki, kd : float
        PID gains on the distance error, in 1/s, 1/s^2 and - (>= 0).
    max_speed : float
        Limit on the commanded speed, m/s (> 0).
    heading_gain : float
        Turn rate per radian of bearing to the predecessor, 1/s (> 0).
    gps : bool
        Whether the followers have GPS too.
    safe_distance : float or "auto"
        The gap a follower's safety layer never lets it close, m, with
        ``0 < safe_distance < desired_distance``; ``"auto"`` (the default) is half
        of ``desired_distance``. Read back as a number; :meth:`Scenario.to_dict`
        keeps ``"auto"``, so a new ``desired_distance`` moves it along.
    link_loss_policy : str
        What a follower steers by when its predecessor's broadcast is stale:
        ``"camera"`` (the default: the camera's range and bearing, under the
        safety layer and the blind stop of :mod:`lfteach.sim`) or
        ``"last_velocity"`` (the paper's Sec. VIII as printed: the last broadcast
        carried forward, no safety layer; for the lesson, it can collide).

    Examples
    --------
    >>> FollowersConfig(count=11, desired_distance=3.0, kp=1.0, ki=0.1, kd=0.0,
    ...                 max_speed=1.5, heading_gain=2.0, gps=False)
    Traceback (most recent call last):
    ...
    ValueError: count must be at most 10, got 11
    >>> FollowersConfig(count=2, desired_distance=3.0, kp=1.0, ki=0.1, kd=0.0,
    ...                 max_speed=1.5, heading_gain=2.0, gps=False).safe_distance
    1.5
    """

    count: int
    desired_distance: float
    kp: float
    ki: float
    kd: float
    max_speed: float
    heading_gain: float
    gps: bool
    safe_distance: float | str = AUTO
    link_loss_policy: str = "camera"

    def __post_init__(self):
        _checked(self, {"count": check_count, "desired_distance": check_positive,
                        "kp": check_nonnegative, "ki": check_nonnegative, "kd": check_nonnegative,
                        "max_speed": check_positive, "heading_gain": check_positive, "gps": _flag,
                        "link_loss_policy": lambda n, v: _one_of(n, v, LINK_LOSS_POLICIES)})
        if self.count > MAX_FOLLOWERS:
            raise ValueError(f"count must be at most {MAX_FOLLOWERS}, got {self.count}")
        auto = isinstance(self.safe_distance, str) and self.safe_distance == AUTO
        d = self.desired_distance
        safe = d / 2.0 if auto else _number_or_word("safe_distance", self.safe_distance, AUTO)
        if not 0.0 < safe < d:
            raise ValueError(f"safe_distance must be > 0 and < desired_distance ({d:g} m), got {safe!r}")
        object.__setattr__(self, "safe_distance", safe)
        object.__setattr__(self, "_safe_auto", auto)  # what to_dict writes back


@dataclass(frozen=True)
class SensorConfig:
    """The ``[sensors]`` section: noise, camera limits, outage and link models.

    Attributes
    ----------
    gps_noise_std : float
        GPS noise per axis, m (> 0; paper: 0.5, Eq. 32).
    encoder_noise_std : float
        Wheel-encoder noise, rad/s (> 0; paper: 0.05, Eqs. 27-28).
    camera_range_std, camera_bearing_std : float
        Camera noise, m and rad (> 0).
    camera_min_range, camera_max_range : float
        The camera sees a robot (the predecessor, or any other) only between
        these distances, m (0 < min < max).
    camera_field_of_view : float
        Full viewing angle, rad, in (0, 2 pi].
    gps_outage_probability : float
        Chance per step that a random GPS outage starts, in [0, 1] (paper: 0.005, Eq. 30).
    gps_outage_mean_duration : float
        Mean length of a random outage, s (> 0; bursty model, erratum 8).
    gps_outage_timeout : float
        An outage longer than this is persistent, s (> 0; Sec. VII).
    comm_timeout : float
        Link silence longer than this is a link loss, s (> 0; paper: 5, Sec. VIII).
    comm_drop_probability : float
        Chance that one broadcast message is lost, in [0, 1].

    Examples
    --------
    >>> s = load_scenario().sensors
    >>> import dataclasses
    >>> dataclasses.replace(s, camera_min_range=40.0)
    Traceback (most recent call last):
    ...
    ValueError: camera_min_range must be < camera_max_range (30.0 m), got 40.0
    """

    gps_noise_std: float
    encoder_noise_std: float
    camera_range_std: float
    camera_bearing_std: float
    camera_min_range: float
    camera_max_range: float
    camera_field_of_view: float
    gps_outage_probability: float
    gps_outage_mean_duration: float
    gps_outage_timeout: float
    comm_timeout: float
    comm_drop_probability: float

    def __post_init__(self):
        checks = dict.fromkeys((f.name for f in fields(self)), check_positive)
        checks["gps_outage_probability"] = checks["comm_drop_probability"] = check_probability
        _checked(self, checks)
        if self.camera_min_range >= self.camera_max_range:
            raise ValueError(f"camera_min_range must be < camera_max_range ({self.camera_max_range!r} m), "
                             f"got {self.camera_min_range!r}")
        if self.camera_field_of_view > _TWO_PI:
            raise ValueError(f"camera_field_of_view must be in (0, 2 pi] rad (2 pi = {_TWO_PI:.10f}), "
                             f"got {self.camera_field_of_view!r}")


@dataclass(frozen=True)
class EstimatorConfig:
    """The ``[estimator]`` section: EKF design and tuning.

    Attributes
    ----------
    encoder_design : str
        ``"input"`` (encoders drive the prediction, erratum 2 design a) or
        ``"measurement"`` (augmented state, design b).
    controller_input : str
        ``"filtered"`` (the controller sees the Eq. (22) low-passed estimate) or ``"raw"``.
    cross_covariance : str
        ``"tracked"``: each follower keeps the cross-covariance of its error with the errors of
        the robots ahead and fuses its camera with a consider update (:mod:`lfteach.crosscov`);
        ``"ignored"``: the predecessor's covariance is folded into the camera noise at every step
        as if its error were fresh (erratum 6 alone; overconfident followers, notebook 13b).
    lowpass_alpha : float
        Smoothing factor of Eq. (22), in (0, 1].
    initial_position_std, initial_heading_std : float
        Initial uncertainty, m and rad (> 0).
    process_position_std, process_heading_std : float
        Model error per step, m and rad (> 0).
    process_speed_std, process_yaw_rate_std : float
        Random walk per step of speed and turn rate, m/s and rad/s (> 0; design b).
    gate_probability : float
        Chi-square gate on GPS and camera updates, in (0, 1]; 1 disables the gate.
    reseed_after_rejections : int
        Consecutive rejected GPS fixes before the position is re-seeded from GPS (>= 1).

    Examples
    --------
    >>> import dataclasses
    >>> dataclasses.replace(load_scenario().estimator, encoder_design="inputs")
    Traceback (most recent call last):
    ...
    ValueError: encoder_design must be one of 'input', 'measurement'; got 'inputs' (did you mean 'input'?)
    """

    encoder_design: str
    controller_input: str
    cross_covariance: str
    lowpass_alpha: float
    initial_position_std: float
    initial_heading_std: float
    process_position_std: float
    process_heading_std: float
    process_speed_std: float
    process_yaw_rate_std: float
    gate_probability: float
    reseed_after_rejections: int

    def __post_init__(self):
        checks = dict.fromkeys((f.name for f in fields(self)), check_positive)
        checks.update(
            encoder_design=lambda n, v: _one_of(n, v, ENCODER_DESIGNS),
            controller_input=lambda n, v: _one_of(n, v, CONTROLLER_INPUTS),
            cross_covariance=lambda n, v: _one_of(n, v, CROSS_COVARIANCES),
            lowpass_alpha=_unit_interval, gate_probability=_unit_interval,
            reseed_after_rejections=lambda n, v: check_count(n, v, 1),
        )
        _checked(self, checks)


def _check_robot_name(name: str, value) -> str:
    text = _string(name, value)
    k = text.removeprefix("follower_")
    if text != "leader" and not (k != text and k.isdigit() and k[0] != "0"):
        raise ValueError(f"{name} must be 'leader' or 'follower_<k>' (k = 1, 2, ...), got {text!r}")
    return text


@dataclass(frozen=True)
class Fault:
    """One scripted fault: ``kind`` fails on ``robot`` for ``start <= t < end``.

    Attributes
    ----------
    kind : str
        ``"gps_outage"`` (no GPS fix), ``"comm_loss"`` (the robot hears nothing
        from its predecessor) or ``"camera_loss"`` (its camera reports nothing).
    robot : str
        ``"leader"`` or ``"follower_<k>"``.
    start, end : float
        The half-open window ``[start, end)``, s; ``0 <= start < end``, finite.

    Examples
    --------
    >>> f = Fault(kind="comm_loss", robot="follower_1", start=70, end=78.0)
    >>> f.active(70.0), f.active(77.9), f.active(78.0)
    (True, True, False)
    >>> f.duration
    8.0
    """

    kind: str
    robot: str
    start: float
    end: float

    def __post_init__(self):
        _checked(self, {"kind": lambda n, v: _one_of(n, v, FAULT_KINDS), "robot": _check_robot_name,
                        "start": check_nonnegative, "end": check_finite})
        if self.end <= self.start:
            raise ValueError(f"end must be > start ({self.start!r} s), got {self.end!r}")

    @property
    def duration(self) -> float:
        """Length of the window, s."""
        return self.end - self.start

    def active(self, t):
        """Whether the fault is active at time ``t``: ``start <= t < end``.

        Edges are compared with the 1e-9 s tolerance of
        :func:`lfteach.outages.scripted_outage_active`, so a clock built by adding
        ``dt`` repeatedly switches on the step a person expects.

        Parameters
        ----------
        t : float or array_like, shape (...)
            Time(s), s, finite.

        Returns
        -------
        bool or ndarray of bool, shape (...)
            A Python ``bool`` for a scalar ``t``.

        Examples
        --------
        >>> import numpy as np
        >>> Fault("gps_outage", "leader", 0.2, 0.4).active(np.arange(6) * 0.1)
        array([False, False,  True,  True, False, False])
        """
        return outages.scripted_outage_active(t, [(self.start, self.end)])


# ---------------------------------------------------------------------------- scenario

_SECTIONS = {
    "simulation": SimulationConfig,
    "robot": DifferentialDrive,
    "leader": LeaderConfig,
    "followers": FollowersConfig,
    "sensors": SensorConfig,
    "estimator": EstimatorConfig,
}


@dataclass(frozen=True, eq=False, repr=False)
class Scenario:
    """One validated scenario: every section as a config object, the loaded path, the faults.

    Build one with :func:`load_scenario` or :func:`scenario_from_dict`; vary one
    with :meth:`with_values`. Compare two with ``a.to_dict() == b.to_dict()``.

    Attributes
    ----------
    simulation : SimulationConfig
    robot : lfteach.kinematics.DifferentialDrive
        Every robot's geometry and wheel limit.
    leader : LeaderConfig
    followers : FollowersConfig
    sensors : SensorConfig
    estimator : EstimatorConfig
    faults : tuple of Fault
        Scripted faults, in file order.
    path : lfteach.paths.Path
        The leader's path, loaded from ``leader.path``; inside the map.
    source : str
        Where the scenario came from: a file name, ``"<default>"`` or ``"<dict>"``;
        it starts every error message.
    base_dir : str or None
        Folder a relative CSV ``leader.path`` was resolved against (None: the
        current directory).

    Raises
    ------
    ScenarioError
        If the sections contradict each other: leader or robot speeds the wheels
        cannot reach, a desired distance the camera cannot measure, a fault on a
        robot that does not exist or that cannot have it, a path outside the map.
    """

    simulation: SimulationConfig
    robot: DifferentialDrive
    leader: LeaderConfig
    followers: FollowersConfig
    sensors: SensorConfig
    estimator: EstimatorConfig
    faults: tuple[Fault, ...]
    path: paths.Path
    source: str = "<dict>"
    base_dir: str | None = None

    def __post_init__(self):
        src = self.source
        for name, cls in [*_SECTIONS.items(), ("path", paths.Path)]:
            if not isinstance(getattr(self, name), cls):
                raise ScenarioError(f"{src}: {name} must be a {cls.__name__}, "
                                    f"got {type(getattr(self, name)).__name__}")
        faults = tuple(self.faults)
        if not all(isinstance(f, Fault) for f in faults):
            raise ScenarioError(f"{src}: faults must be a sequence of Fault")
        object.__setattr__(self, "faults", faults)
        top = self.robot.max_speed
        top_text = (f"the robot's top speed {top:g} m/s "
                    f"([robot] wheel_radius * max_wheel_speed)")
        if self.leader.speed > top:
            raise ScenarioError(f"{src}: [leader] speed must be <= {top_text}, got {self.leader.speed!r}")
        if self.followers.max_speed > top:
            raise ScenarioError(f"{src}: [followers] max_speed must be <= {top_text}, "
                                f"got {self.followers.max_speed!r}")
        cam = self.sensors
        if not cam.camera_min_range < self.followers.desired_distance < cam.camera_max_range:
            raise ScenarioError(
                f"{src}: [followers] desired_distance must lie between [sensors] camera_min_range "
                f"({cam.camera_min_range!r} m) and camera_max_range ({cam.camera_max_range!r} m), "
                f"got {self.followers.desired_distance!r}")
        if not self.path.inside_map(self.simulation.map_size):
            lo, hi = self.path.points.min(axis=0).round(3), self.path.points.max(axis=0).round(3)
            raise ScenarioError(
                f"{src}: [leader] path {self.leader.path!r} leaves the map [0, "
                f"{self.simulation.map_size:g}] m ([simulation] map_size): it spans "
                f"x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g}")
        if self.leader.laps != UNTIL_END and self.leader.laps > 1 and not self.path.closed:
            raise ScenarioError(
                f"{src}: [leader] laps = {self.leader.laps} needs a closed path (one that ends where it "
                f"starts, like 'figure_eight' or 'circle'); {self.leader.path!r} is open: use laps = 1")
        for i, fault in enumerate(faults, start=1):
            where = f"{src}: [[faults]] entry {i}"
            if fault.robot not in self.robot_names:
                raise FaultError(f"{where}: robot {fault.robot!r} does not exist; with [followers] "
                                 f"count = {self.followers.count} the robots are "
                                 f"{', '.join(self.robot_names)}")
            if fault.kind in ("comm_loss", "camera_loss") and fault.robot == "leader":
                raise FaultError(f"{where}: kind {fault.kind!r} cannot be on the leader: it follows "
                                 "no one, so it has no link or camera to lose; use a follower")
            if fault.kind == "gps_outage" and fault.robot != "leader" and not self.followers.gps:
                raise FaultError(f"{where}: kind 'gps_outage' on {fault.robot!r}, which has no GPS; "
                                 "set [followers] gps = true or put the outage on the leader")

    def __repr__(self) -> str:
        return (f"Scenario(source={self.source!r}, robots={len(self.robot_names)}, "
                f"duration={self.simulation.duration!r}, path={self.leader.path!r}, "
                f"faults={len(self.faults)})")

    @functools.cached_property
    def route(self) -> paths.Path:
        """The path the leader drives in this run: :attr:`path` lap after lap (``[leader] laps``).

        With ``laps = "until_end"`` a closed path is repeated more often than the
        leader can drive in ``duration`` at its cruise speed, so it never reaches
        the end; an open path is driven once.

        Examples
        --------
        >>> sc = load_scenario().with_values({"simulation": {"duration": 300.0}})
        >>> round(sc.route.length / sc.path.length)        # 300 m at 1 m/s: 2 laps and the next
        4
        >>> one = sc.with_values({"leader": {"laps": 1}})
        >>> one.route is one.path                            # one lap: the path itself
        True
        """
        laps = self.leader.laps
        if laps == UNTIL_END:
            reach = self.leader.speed * self.simulation.duration + 2.0 * self.leader.lookahead
            laps = math.floor(reach / self.path.length) + 2 if self.path.closed else 1
        return self.path.repeated(laps)

    @property
    def robot_names(self) -> tuple[str, ...]:
        """``("leader", "follower_1", ..., "follower_<count>")``; index k is robot k.

        Examples
        --------
        >>> load_scenario().with_values({"followers": {"count": 0}, "faults": []}).robot_names
        ('leader',)
        """
        return ("leader", *(f"follower_{k}" for k in range(1, self.followers.count + 1)))

    def to_dict(self) -> dict:
        """The scenario as a nested dict of TOML types (str, int, float, bool, list, dict).

        ``leader.path`` is kept as written. ``scenario_from_dict(s.to_dict(),
        base_dir=s.base_dir)`` rebuilds the same scenario.

        Examples
        --------
        >>> d = load_scenario().to_dict()
        >>> d["leader"], d["faults"][0]
        ({'path': 'figure_eight', 'speed': 1.0, 'lookahead': 2.0, 'laps': 'until_end'},
         {'kind': 'gps_outage', 'robot': 'leader', 'start': 30.0, 'end': 50.0})
        """
        out = {name: {f.name: getattr(getattr(self, name), f.name) for f in fields(cls)}
               for name, cls in _SECTIONS.items()}
        if getattr(self.followers, "_safe_auto", False):
            out["followers"]["safe_distance"] = AUTO
        out["faults"] = [{k: getattr(f, k) for k in _FAULT_KEYS} for f in self.faults]
        return out

    def with_values(self, changes: dict) -> Scenario:
        """A copy with some keys changed, checked exactly as a file would be.

        Parameters
        ----------
        changes : dict
            Same layout as a file: ``{"leader": {"speed": 1.5}}``; a ``"faults"``
            list replaces the whole list (``"faults": []`` for none).

        Returns
        -------
        Scenario
            Its ``source`` is this one's followed by ``" (modified)"``.

        Raises
        ------
        ScenarioError
            As :func:`scenario_from_dict`.

        Examples
        --------
        >>> s = load_scenario().with_values({"leader": {"speed": 1.5}, "faults": []})
        >>> s.leader.speed, s.faults, s.source
        (1.5, (), '<default> (modified)')
        >>> s.with_values({"leader": {"speed": 2.0}})
        Traceback (most recent call last):
        ...
        lfteach.scenario.ScenarioError: <default> (modified): [leader] speed must be <= the robot's top
        speed 1.5 m/s ([robot] wheel_radius * max_wheel_speed), got 2.0
        """
        source = self.source if self.source.endswith(" (modified)") else f"{self.source} (modified)"
        merged, given_faults = _layer(self.to_dict(), changes, source)
        inherited = None if given_faults else f"the faults of {self.source}"
        return _build(merged, source, self.base_dir, inherited_faults=inherited)

    def faults_for(self, robot: str, kind: str | None = None) -> tuple[Fault, ...]:
        """The scripted faults of one robot, optionally of one kind, in file order.

        Parameters
        ----------
        robot : str
            One of :attr:`robot_names`.
        kind : str, optional
            One of :data:`FAULT_KINDS`; None: every kind.

        Returns
        -------
        tuple of Fault

        Examples
        --------
        >>> s = load_scenario()
        >>> s.faults_for("leader", "gps_outage")
        (Fault(kind='gps_outage', robot='leader', start=30.0, end=50.0),)
        >>> s.faults_for("follower_2", "camera_loss")
        ()
        """
        if robot not in self.robot_names:
            raise ValueError(f"robot must be one of {', '.join(self.robot_names)}; got {robot!r}")
        if kind is not None:
            _one_of("kind", kind, FAULT_KINDS)
        return tuple(f for f in self.faults if f.robot == robot and (kind is None or f.kind == kind))


# ------------------------------------------------------------------------------ loading


def default_scenario_text() -> str:
    """The text of the embedded default scenario, ``lfteach/scenarios/default.toml``.

    Returns
    -------
    str

    Examples
    --------
    >>> print(default_scenario_text())  # doctest: +ELLIPSIS
    # The default lfteach scenario...
    [simulation]
    dt = 0.1 ...
    """
    return resources.files("lfteach").joinpath("scenarios", "default.toml").read_text(encoding="utf-8")


def _defaults() -> dict:
    return tomllib.loads(default_scenario_text())


def _unknown(what: str, name: str, known) -> str:
    known = list(known)
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ";"
    return f"{name}: unknown {what}{hint} known {what}s: {', '.join(known)}"


def _layer(base: dict, data, source: str) -> tuple[dict, bool]:
    """``data`` laid over ``base`` (a full scenario dict), section by section; checks names and shapes.

    Returns the merged dict and whether ``data`` gave its own faults.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a table (dict), got {type(data).__name__}")
    merged = copy.deepcopy(base)
    for name, value in data.items():
        if name == "faults":
            continue
        if name not in _SECTIONS:
            home = [s for s in _SECTIONS if name in base[s]]
            if home:
                raise ScenarioError(f"{source}: {name}: not a section; the key {name!r} belongs under "
                                    f"[{home[0]}]")
            known = ", ".join(f"[{s}]" for s in _SECTIONS)
            close = difflib.get_close_matches(name, list(_SECTIONS), n=1)
            hint = f"; did you mean [{close[0]}]?" if close else ";"
            raise ScenarioError(f"{source}: [{name}]: unknown section{hint} known sections: {known}, "
                                "[[faults]]")
        if not isinstance(value, dict):
            raise ScenarioError(f"{source}: [{name}] must be a table (a [{name}] section), "
                                f"got {type(value).__name__} {value!r}")
        for key, item in value.items():
            if key not in base[name]:
                raise ScenarioError(f"{source}: [{name}] {_unknown('key', key, base[name])}")
            merged[name][key] = item
    if "faults" in data:
        merged["faults"] = _fault_list(data["faults"], source)
    return merged, "faults" in data


def _fault_list(value, source: str) -> list[dict]:
    if isinstance(value, dict):
        raise ScenarioError(f"{source}: faults must be an array of tables: write [[faults]] "
                            "(double brackets) for each fault, or faults = [] for none")
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ScenarioError(f"{source}: faults must be an array of tables ([[faults]] entries, "
                            f"or faults = [] for none), got {value!r}")
    for i, entry in enumerate(value, start=1):
        for key in entry:
            if key not in _FAULT_KEYS:
                raise ScenarioError(f"{source}: [[faults]] entry {i}: {_unknown('key', key, _FAULT_KEYS)}")
        missing = [k for k in _FAULT_KEYS if k not in entry]
        if missing:
            raise ScenarioError(f"{source}: [[faults]] entry {i}: {missing[0]}: missing key; every fault "
                                f"needs {', '.join(_FAULT_KEYS)}")
    return [dict(entry) for entry in value]


def _resolve_path(name: str, map_size: float, source: str, base_dir) -> paths.Path:
    if name in paths.PATH_NAMES:
        return paths.builtin_path(name, map_size)
    file = _FilePath(base_dir if base_dir is not None else os.getcwd()) / name
    if not file.is_file():
        close = difflib.get_close_matches(name, paths.PATH_NAMES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ScenarioError(
            f"{source}: [leader] path {name!r} is neither a built-in path "
            f"({', '.join(paths.PATH_NAMES)}) nor a file: there is no file {str(file)!r}{hint}")
    try:
        return paths.load_path_csv(file, map_size)
    except ValueError as exc:
        raise ScenarioError(f"{source}: [leader] path {name!r} cannot be loaded: {exc}") from None


def _build(data: dict, source: str, base_dir, *, inherited_faults: str | None) -> Scenario:
    """A Scenario from a full, name-checked dict (the output of :func:`_layer`).

    ``inherited_faults`` says where the faults came from when the caller's data
    gave none, so that a fault error can say how to replace them.
    """
    sections = {}
    for name, cls in _SECTIONS.items():
        try:
            sections[name] = cls(**data[name])
        except ValueError as exc:
            raise ScenarioError(f"{source}: [{name}] {exc}") from None
    faults = []
    for i, entry in enumerate(data["faults"], start=1):
        try:
            faults.append(Fault(**entry))
        except ValueError as exc:
            raise ScenarioError(f"{source}: [[faults]] entry {i}: {exc}") from None
    path = _resolve_path(sections["leader"].path, sections["simulation"].map_size, source, base_dir)
    try:
        return Scenario(**sections, faults=tuple(faults), path=path, source=source,
                        base_dir=None if base_dir is None else str(base_dir))
    except FaultError as exc:
        if inherited_faults:
            raise ScenarioError(f"{exc} (this fault is one of {inherited_faults}: give faults = [] or "
                                "your own [[faults]] entries to replace them)") from None
        raise


def scenario_from_dict(data: dict, *, source: str = "<dict>", base_dir=None) -> Scenario:
    """A scenario from a nested dict laid over the defaults, checked like a file.

    Parameters
    ----------
    data : dict
        Same layout as a scenario file: ``{"section": {"key": value}}`` and an
        optional ``"faults"`` list of ``{"kind", "robot", "start", "end"}`` dicts,
        which replaces the default list.
    source : str, optional
        Name used at the start of error messages and kept as :attr:`Scenario.source`.
    base_dir : str or os.PathLike, optional
        Folder a relative CSV ``leader.path`` is looked up in (default: the
        current directory).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On an unknown section or key, a wrong type, a value out of range, or
        sections that contradict each other.

    Examples
    --------
    >>> s = scenario_from_dict({"followers": {"count": 4}, "faults": []})
    >>> s.robot_names[-1], s.sensors.gps_noise_std
    ('follower_4', 0.5)
    >>> scenario_from_dict({"followers": {"count": 1.5}})
    Traceback (most recent call last):
    ...
    lfteach.scenario.ScenarioError: <dict>: [followers] count must be an integer >= 0, got 1.5
    """
    merged, given_faults = _layer(_defaults(), data, source)
    return _build(merged, source, base_dir, inherited_faults=None if given_faults else "the default faults")


def load_scenario(path=None) -> Scenario:
    """Read a scenario file (TOML), laid over the embedded defaults.

    Parameters
    ----------
    path : str or os.PathLike, optional
        The file. None: the embedded default scenario (source ``"<default>"``).
        A relative CSV ``leader.path`` is looked up next to this file.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file is missing or unreadable, is not valid TOML (the message
        gives the line and column), or holds a mistake; the one-line message
        starts with the file name and names the section and key.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> f = pathlib.Path(tmp.name) / "slow.toml"
    >>> _ = f.write_text("faults = []\\n[leader]\\nspeed = 0.5   # m/s\\n")
    >>> s = load_scenario(f)
    >>> s.leader.speed, s.leader.lookahead, s.faults
    (0.5, 2.0, ())
    >>> _ = f.write_text("[sensors]\\ngps_noise_std = -0.5\\n")
    >>> load_scenario(f)
    Traceback (most recent call last):
    ...
    lfteach.scenario.ScenarioError: ...slow.toml: [sensors] gps_noise_std must be > 0, got -0.5
    >>> tmp.cleanup()
    """
    if path is None:
        return scenario_from_dict({}, source="<default>")
    if not isinstance(path, str | os.PathLike):
        raise ScenarioError(f"path must be a file name (str or os.PathLike), got {path!r}")
    file = _FilePath(path)
    source = str(path)
    if not file.is_file():
        raise ScenarioError(f"{source}: the scenario file does not exist or is not a file")
    try:
        text = file.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{source}: cannot be read as UTF-8 text: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return scenario_from_dict(data, source=source, base_dir=file.resolve().parent)


# ------------------------------------------------------------------------------ writing


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)          # finite here; repr gives the shortest exact form
    if isinstance(value, str):
        escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
                   "\r": "\\r"}
        out = "".join(escapes.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                      for c in value)
        return f'"{out}"'
    raise ValueError(f"cannot write {type(value).__name__} {value!r} as TOML")


def _key_comments() -> dict[tuple[str, str], str]:
    """``(section, key) -> comment`` from the default file (``"faults"`` for fault entries)."""
    comments, section = {}, ""
    for raw in default_scenario_text().splitlines():
        line = raw.strip()
        if line.startswith("["):
            section = line.split("#")[0].strip().strip("[]")
        elif "=" in line and not line.startswith("#"):
            key, _, rest = line.partition("=")
            if "#" in rest:
                comments[(section, key.strip())] = rest.split("#", 1)[1].strip()
    return comments


def scenario_to_toml(scenario: Scenario) -> str:
    """Write a scenario as a complete TOML file that :func:`load_scenario` reads back.

    Every key is written, with the unit comment of the default file.
    ``leader.path`` is written as it was given: a relative CSV name still refers
    to the folder of the original file.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    str

    Examples
    --------
    >>> s = load_scenario().with_values({"leader": {"speed": 0.8}, "faults": []})
    >>> text = scenario_to_toml(s)
    >>> print(text[text.index("[leader]"):text.index("[followers]")])
    [leader]
    path = "figure_eight"   # "figure_eight" | "circle" | "lane_change" | "straight" | CSV file, path driven
    speed = 0.8             # m/s, cruise speed along the path
    lookahead = 2.0         # m, pure-pursuit lookahead distance
    laps = "until_end"      # -, laps of a closed path (a whole number), or "until_end": lap after lap
    <BLANKLINE>
    <BLANKLINE>
    >>> scenario_from_dict(tomllib.loads(text)).to_dict() == s.to_dict()
    True
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    data = scenario.to_dict()
    comments = _key_comments()
    lines = [f"# lfteach scenario, written by scenario_to_toml from {scenario.source}", ""]
    if not data["faults"]:
        lines += ["faults = []            # no scripted faults", ""]

    def table(header: str, section: str, values: dict) -> None:
        pairs = [f"{k} = {_toml_value(v)}" for k, v in values.items()]
        width = max(len(p) for p in pairs) + 3
        lines.append(header)
        for (key, _), pair in zip(values.items(), pairs, strict=True):
            note = comments.get((section, key))
            lines.append(f"{pair:<{width}}# {note}" if note else pair)
        lines.append("")

    for name in _SECTIONS:
        table(f"[{name}]", name, data[name])
    for entry in data["faults"]:
        table("[[faults]]", "faults", entry)
    return "\n".join(lines)
