"""Computations behind notebook 12b (the chain: string stability) and ``tools/string_stability.py``.

Does a distance error grow from one follower to the next? This module holds the
one measure of it (the tool prints its table, ``tests/test_string_stability.py``
asserts with it, the notebook draws it), the linearised link that explains it,
and the notebook's widget.

The measure
-----------
A chain of :data:`CHAIN_FOLLOWERS` (10, the most a scenario allows) followers drives an
open path (``"straight"``, and ``"lane_change"``, whose S-curve adds geometry) from
rest, once: the leader starts at its cruise speed at ``t = 0`` (a step in its speed
from 0) and, at the end of the path, pure pursuit slows it to a stop (a second,
smoother change of speed). The scenario's gains, limits and estimator settings are
kept; only what would hide the dynamics is switched off (:data:`QUIET`):

* ``[sensors]``: ``gps_noise_std``, ``encoder_noise_std``, ``camera_range_std`` and
  ``camera_bearing_std`` = :data:`NOISE` (1e-6 in their units: a scenario key must be
  > 0), ``gps_outage_probability = 0``, ``comm_drop_probability = 0``;
* ``[estimator]``: ``initial_position_std`` and ``initial_heading_std`` = :data:`NOISE`;
* ``faults = []``; ``duration =`` :data:`CHAIN_DURATION` (80 s: the leader is parked by about 46 s).

The estimates then equal the truth to about 1e-5 m, so what is measured is the
controller's response, not the sensors'. For follower ``k`` (1..10) and an event,

    peak_k = max over the event's window of |gap_k(t) - desired_distance|

with ``gap_k`` the *true* distance to robot ``k - 1`` (:meth:`lfteach.SimResult.distance_error`).
The windows: ``"start"`` is ``0 <= t <`` :data:`START_WINDOW` (20 s); ``"stop"`` runs
from the first step at or after :data:`START_WINDOW` where the leader's commanded
speed is below :data:`SLOWING` (99 %) of its cruise speed to the end of the run. The
ratio of link ``k -> k+1`` is ``peak_{k+1} / peak_k``; above 1, the chain amplifies.

A chain whose errors are all tiny has ratios of round-off, so a link counts as
amplifying only when ``peak_{k+1} > (1 + TOLERANCE) peak_k + FLOOR`` (1 % and
1 mm: a hundred times the estimation error of the quiet run, and below the 2-10 mm
an amplifying chain adds per link at the start). On the lane change the followers
reach the S-curve one after another, about 3 s apart, so the rear followers' bumps
fall after the start window (followers 3-7 peak at its last step) and some are
still in the curve when the leader stops: there the straight-line gap differs from
the distance along the path by the curve's geometry (a few mm, different for each
follower by where on the curve it is), not by the controller. That is why
``tests/test_string_stability.py``, which asserts with these functions that no link
amplifies, checks the lane change's start but not its stop; over the whole run the
lane change's peaks fall at every link (15.4 mm for follower 1 to 2.0 mm for follower 10).

One more limit hides amplification: a follower cannot exceed ``max_speed``
(1.5 m/s), so at the start of a long chain the peaks stop growing once a follower
drives at that limit (at 0.15 m with the defaults and no low-pass filter): a ratio
of 1.000 behind a saturated follower is the limit's, not the controller's.

The linearised link
-------------------
:func:`link_response` is the gain, at each angular frequency ``omega`` (rad/s),
from one follower's speed to the next one's in the linearised loop (no limits, no
safety layer, a straight line): the low-pass filter of Eq. (22) on both positions,
the PID of Eqs. (23)-(25) with the sign of erratum 7, and the predecessor's speed as
feedforward, ``feedforward_delay`` steps old. :func:`linear_peak_gain` is its largest
magnitude; above 1 the chain amplifies some input, whatever the measured scenarios
show. :func:`linear_chain` runs the same loop in time, for any leader speed profile.

What was measured (issue 15). With the predecessor's *encoder* speed as the
feedforward (one step late: the encoders report the step just driven; the law up
to session 7), every link amplified: 1.02-1.07 per link at the start and the stop
on the straight path, up to 1.18 on the lane change, and ``|H| = 1.104`` at the
worst frequency; no gains of the tool's ``GRID`` brought every ratio below 1. The
follower now feeds forward the speed its predecessor *commanded* this step (the
second part of its broadcast, :func:`lfteach.sim.control`): delay 0, ``|H| = 1``
at every frequency, and in the quiet chain a follower copies its predecessor's
change of speed exactly, so on the straight path no follower's gap moves at all,
and on the lane change each follower's peak is below its predecessor's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_nonnegative, check_positive
from lfteach.result import SimResult
from lfteach.scenario import Scenario, load_scenario
from lfteach.sim import simulate

__all__ = [
    "CHAIN_DURATION",
    "CHAIN_FOLLOWERS",
    "CHAIN_PATHS",
    "DELAYS",
    "EVENTS",
    "FLOOR",
    "NOISE",
    "QUIET",
    "RESPONSE_DURATION",
    "SLOWING",
    "START_WINDOW",
    "TOLERANCE",
    "ChainResponse",
    "ChainRun",
    "LinearChain",
    "amplifying_links",
    "chain_response",
    "chain_scenario",
    "draw_chain_response",
    "draw_link_gain",
    "draw_measured",
    "event_windows",
    "frequency_grid",
    "linear_chain",
    "linear_peak_gain",
    "link_ratios",
    "link_response",
    "measure",
    "peak_errors",
    "run_chain",
]

CHAIN_FOLLOWERS = 10
CHAIN_DURATION = 80.0
CHAIN_PATHS = ("straight", "lane_change")
NOISE = 1e-6
START_WINDOW = 20.0
SLOWING = 0.99
TOLERANCE = 0.01
FLOOR = 1e-3
EVENTS = ("start", "stop")
QUIET = {
    "sensors": {
        "gps_noise_std": NOISE, "encoder_noise_std": NOISE, "camera_range_std": NOISE,
        "camera_bearing_std": NOISE, "gps_outage_probability": 0.0, "comm_drop_probability": 0.0,
    },
    "estimator": {"initial_position_std": NOISE, "initial_heading_std": NOISE},
    "faults": [],
}
#: The two feedforward laws: the predecessor's command of this step (0), its encoder speed (1 step late).
DELAYS = (0, 1)
#: Length of a :func:`chain_response` run, s: long enough for ``kp = 0.2`` to settle, short for a slider.
RESPONSE_DURATION = 60.0
#: Labels of the two laws in the figures.
_LAW = {0: "command fed forward (delay 0, today)", 1: "encoder speed fed forward (1 step late)"}
_LAW_SHORT = {0: "the command (delay 0)", 1: "encoder speed (1 step late)"}
_LAW_STYLE = {0: {"color": "C0", "marker": "o"}, 1: {"color": "C3", "marker": "s"}}


# --------------------------------------------------------------------- the measure
def chain_scenario(scenario: Scenario | None = None, *, path: str = "straight", count: int = CHAIN_FOLLOWERS,
                   duration: float = CHAIN_DURATION) -> Scenario:
    """The quiet chain of the measure: ``scenario`` (default: the default one) with :data:`QUIET`.

    Parameters
    ----------
    scenario : lfteach.Scenario, optional
        Its gains, limits and estimator settings are kept.
    path : str
        An open built-in path (``"straight"`` or ``"lane_change"``): the leader must stop.
    count : int
        Number of followers, 2..10 (at least one link).
    duration : float
        Length of the run, s.

    Returns
    -------
    lfteach.Scenario

    Examples
    --------
    >>> sc = chain_scenario(path="lane_change")
    >>> sc.followers.count, sc.sensors.gps_noise_std, sc.faults
    (10, 1e-06, ())
    """
    if path not in CHAIN_PATHS:
        raise ValueError(f"path must be one of {CHAIN_PATHS} (open: the leader stops), got {path!r}")
    if isinstance(count, bool) or not isinstance(count, int) or not 2 <= count <= CHAIN_FOLLOWERS:
        raise ValueError(f"count must be a whole number in 2..{CHAIN_FOLLOWERS}, got {count!r}")
    base = load_scenario() if scenario is None else scenario
    return base.with_values(QUIET).with_values({
        "simulation": {"duration": float(duration)},
        "leader": {"path": path},
        "followers": {"count": count},
    })


def event_windows(t, leader_speed, cruise_speed: float, start_window: float = START_WINDOW) -> dict:
    """The steps of each event, ``{"start": (N,) bool, "stop": (N,) bool}``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time of each step, s.
    leader_speed : array_like, shape (N,)
        The leader's commanded speed at each step, m/s.
    cruise_speed : float
        The leader's cruise speed (``scenario.leader.speed``), m/s, > 0.
    start_window : float
        Length of the start's window, s, > 0.

    Raises
    ------
    ValueError
        If the leader does not slow down after ``start_window`` (a closed path, or
        a run too short for the leader to reach the end of its path).

    Examples
    --------
    >>> w = event_windows([0, 1, 2, 3, 4], [1, 1, 1, 0.5, 0], 1.0, start_window=2.0)
    >>> w["start"].tolist(), w["stop"].tolist()
    ([True, True, False, False, False], [False, False, False, True, True])
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(leader_speed, dtype=float)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"leader_speed must have the shape of t {t.shape}, got {v.shape}")
    if not cruise_speed > 0 or not start_window > 0:
        raise ValueError(f"cruise_speed and start_window must be > 0, got {cruise_speed!r}, {start_window!r}")
    start = t < start_window
    slowing = ~start & (v < SLOWING * cruise_speed)
    if not slowing.any():
        raise ValueError(
            f"leader_speed: the leader never slows below {SLOWING:.0%} of its cruise speed after "
            f"{start_window:g} s; drive an open path and make the run long enough to reach its end"
        )
    return {"start": start, "stop": np.arange(t.size) >= np.argmax(slowing)}


def peak_errors(distance_error, windows: dict) -> dict:
    """``{event: (F,) array}``: the largest ``|distance error|`` of each follower in each window, m.

    Parameters
    ----------
    distance_error : array_like, shape (N, F)
        True gap minus desired distance of each follower, m (NaN is not allowed).
    windows : dict
        ``{event: (N,) bool}``, from :func:`event_windows`.

    Examples
    --------
    >>> e = np.array([[0.0, 0.0], [0.1, -0.2], [0.0, 0.05]])
    >>> peak_errors(e, {"all": np.array([True, True, True])})["all"].tolist()
    [0.1, 0.2]
    """
    e = np.abs(np.asarray(distance_error, dtype=float))
    if e.ndim != 2 or not np.isfinite(e).all():
        raise ValueError(f"distance_error must be a finite (N, F) array, got shape {e.shape}")
    out = {}
    for name, mask in windows.items():
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != e.shape[:1] or not mask.any():
            raise ValueError(f"windows[{name!r}] must be a non-empty (N,) = {e.shape[:1]} mask")
        out[name] = e[mask].max(axis=0)
    return out


def link_ratios(peaks) -> np.ndarray:
    """``peak_{k+1} / peak_k`` for each link, shape (F - 1,); NaN where ``peak_k`` is 0.

    Examples
    --------
    >>> link_ratios([0.1, 0.11, 0.0, 0.0]).round(3).tolist()
    [1.1, 0.0, nan]
    """
    p = np.asarray(peaks, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p[:-1] > 0, p[1:] / np.where(p[:-1] > 0, p[:-1], 1.0), np.nan)


def amplifying_links(peaks, tolerance: float = TOLERANCE, floor: float = FLOOR) -> list[int]:
    """The links ``k -> k+1`` (``k`` from 1) with ``peak_{k+1} > (1 + tolerance) peak_k + floor``.

    Examples
    --------
    >>> amplifying_links([0.1, 0.1005, 0.2])      # 0.1005 is within the tolerance
    [2]
    """
    p = np.asarray(peaks, dtype=float)
    return [k + 1 for k in range(p.size - 1) if p[k + 1] > (1.0 + tolerance) * p[k] + floor]


class ChainRun(NamedTuple):
    """One quiet chain, run and measured (:func:`run_chain`).

    Attributes
    ----------
    result : lfteach.SimResult
        The run (``result.distance_error()[:, 1:]`` are the followers' errors, m).
    windows : dict
        ``{event: (N,) bool}``, :func:`event_windows`.
    peaks : dict
        ``{event: (F,) array}``, m, :func:`peak_errors`.
    ratios : dict
        ``{event: (F - 1,) array}``, :func:`link_ratios`.
    amplifying : dict
        ``{event: [link, ...]}``, :func:`amplifying_links`.
    estimate_error_m : float
        Largest position error of any robot over the run, m: the check that the sensors are quiet.
    """

    result: SimResult
    windows: dict
    peaks: dict
    ratios: dict
    amplifying: dict
    estimate_error_m: float


def run_chain(scenario: Scenario | None = None, *, path: str = "straight", seed: int = 0,
              count: int = CHAIN_FOLLOWERS) -> ChainRun:
    """Run the quiet chain of the measure on one path and measure it (the module docstring).

    Parameters
    ----------
    scenario : lfteach.Scenario, optional
        Its gains, limits and estimator settings (default: the default scenario).
    path : str
        ``"straight"`` or ``"lane_change"``.
    seed : int
        Seed of the run (with the noise at :data:`NOISE`, hardly matters).
    count : int
        Number of followers, 2..10 (the measure: 10).

    Returns
    -------
    ChainRun
    """
    sc = chain_scenario(scenario, path=path, count=count)
    result = simulate(sc, seed=check_count("seed", seed))
    windows = event_windows(result.t, result.commands[:, 0, 0], sc.leader.speed)
    peaks = peak_errors(result.distance_error()[:, 1:], windows)
    return ChainRun(
        result=result,
        windows=windows,
        peaks=peaks,
        ratios={name: link_ratios(p) for name, p in peaks.items()},
        amplifying={name: amplifying_links(p) for name, p in peaks.items()},
        estimate_error_m=float(result.position_error().max()),
    )


def measure(scenario: Scenario | None = None, *, path: str = "straight", seed: int = 0) -> dict:
    """The measure of the module docstring on one quiet chain of ten: peaks and ratios per event.

    Parameters
    ----------
    scenario : lfteach.Scenario, optional
        Its gains, limits and estimator settings (default: the default scenario).
    path : str
        ``"straight"`` or ``"lane_change"``.
    seed : int
        Seed of the run (with the noise at :data:`NOISE`, hardly matters).

    Returns
    -------
    dict
        ``peaks`` and ``ratios`` (``{event: array}``, shapes (10,) and (9,)),
        ``amplifying`` (``{event: [link, ...]}``, :func:`amplifying_links`), and
        ``estimate_error_m`` (largest position error of any robot: the check that
        the sensors are quiet). :func:`run_chain` gives the run as well.
    """
    run = run_chain(scenario, path=path, seed=seed)
    return {"peaks": run.peaks, "ratios": run.ratios, "amplifying": run.amplifying,
            "estimate_error_m": run.estimate_error_m}


# --------------------------------------------------------------------- the linearised link
def link_response(omega, kp: float, ki: float, kd: float, lowpass_alpha: float, dt: float,
                  feedforward_delay: int = 1) -> np.ndarray:
    """``H(e^{j omega dt})``: the linearised link, follower ``k``'s speed to follower ``k+1``'s.

    The loop, per step of ``dt``: ``x(n+1) = x(n) + dt u(n)``; both positions through
    the low-pass filter ``L(z) = alpha z / (z - 1 + alpha)`` (Eq. 22); the PID
    ``C(z) = kp + ki dt z / (z - 1) + kd (1 - 1/z) / dt`` (Eq. 23, derivative on the
    measured gap) on the filtered gap error ``gap - desired`` (Eq. 24 with the sign of
    erratum 7); the predecessor's speed as feedforward, ``feedforward_delay`` steps old
    (Eq. 25). With ``G = C L dt / (z - 1)``,

        H(z) = (z^-delay + G) / (1 + G),

    and the distance errors obey the same ratio (``E_{k+1} / E_k = H``).
    ``H(1) = 1``; a delay of 0 makes ``H = 1`` at every frequency.

    Parameters
    ----------
    omega : float or array_like
        Angular frequency, rad/s, in ``(0, pi / dt]`` (``pi / dt`` is the Nyquist frequency).
    kp, ki, kd : float
        The PID gains, >= 0: 1/s, 1/s^2 and (dimensionless).
    lowpass_alpha : float
        The smoothing factor of Eq. (22), in (0, 1].
    dt : float
        The control step, s, > 0.
    feedforward_delay : int, optional
        How many steps old the fed-forward speed is, >= 0.

    Returns
    -------
    complex ndarray, the shape of ``omega``

    Examples
    --------
    >>> float(abs(link_response(np.pi / 0.1, 1.0, 0.0, 0.0, 1.0, 0.1)))   # (1 + c/2) / (1 - c/2), c = kp dt
    1.1052631578947...
    >>> np.abs(link_response([0.5, 5.0], 1.0, 0.1, 0.0, 0.3, 0.1, feedforward_delay=0)).round(12)
    array([1., 1.])
    """
    alpha = check_positive("lowpass_alpha", lowpass_alpha)
    if alpha > 1.0:
        raise ValueError(f"lowpass_alpha must be in (0, 1], got {alpha!r}")
    kp, ki, kd = (check_nonnegative(n, v) for n, v in (("kp", kp), ("ki", ki), ("kd", kd)))
    dt = check_positive("dt", dt)
    delay = check_count("feedforward_delay", feedforward_delay)
    z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
    L = alpha * z / (z - 1.0 + alpha)                       # Eq. (22)
    C = kp + ki * dt * z / (z - 1.0) + kd * (1.0 - 1.0 / z) / dt   # Eq. (23), discrete
    G = C * L * dt / (z - 1.0)                              # gap error from a speed difference
    return (z ** -float(delay) + G) / (1.0 + G)


def frequency_grid(dt: float, n: int = 600) -> np.ndarray:
    """Angular frequencies for a figure of ``|H|``: ``n`` points, log-spaced, 0.01 rad/s to ``pi / dt``.

    >>> w = frequency_grid(0.1)
    >>> w.shape, float(w[0]), round(float(w[-1]), 4)
    ((600,), 0.01, 31.4159)
    """
    dt = check_positive("dt", dt)
    return np.geomspace(0.01, math.pi / dt, check_count("n", n, 2))


def linear_peak_gain(kp: float, ki: float, kd: float, lowpass_alpha: float, dt: float,
                     feedforward_delay: int = 1) -> float:
    """Largest ``|H(e^{j w dt})|`` of the linearised link over all frequencies (:func:`link_response`).

    Examples
    --------
    >>> linear_peak_gain(1.0, 0.1, 0.0, 1.0, 0.1) > 1.0      # one step late: amplifies
    True
    >>> linear_peak_gain(1.0, 0.1, 0.0, 0.3, 0.1, feedforward_delay=0)
    1.0
    """
    theta = np.concatenate([np.geomspace(1e-6, 0.1, 2000), np.linspace(0.1, math.pi, 4000)])
    dt = check_positive("dt", dt)
    H = link_response(theta / dt, kp, ki, kd, lowpass_alpha, dt, feedforward_delay)
    return round(float(np.abs(H).max()), 12)


class LinearChain(NamedTuple):
    """A run of the linearised chain (:func:`linear_chain`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time of each step, s.
    speed : ndarray, shape (N, F + 1)
        Each robot's speed during each step, m/s; column 0 is the leader.
    position : ndarray, shape (N, F + 1)
        Each robot's position along the line at each step, m (the leader starts at 0,
        follower ``k`` at ``-k * desired``).
    error : ndarray, shape (N, F)
        Each follower's true gap minus the desired distance, m (positive: too far).
    """

    t: np.ndarray
    speed: np.ndarray
    position: np.ndarray
    error: np.ndarray


def linear_chain(leader_speed, followers: int = CHAIN_FOLLOWERS, kp: float = 1.0, ki: float = 0.1,
                 kd: float = 0.0, *, lowpass_alpha: float = 0.3, dt: float = 0.1, feedforward_delay: int = 0,
                 desired: float = 3.0) -> LinearChain:
    """Run the linearised chain of :func:`link_response` in time: robots on a line, no limits.

    Every robot starts at rest at the desired distance behind the one ahead. At step
    ``n`` each follower ``k``, in convoy order, filters both positions (Eq. 22, the
    filter started at the first position), takes the gap error
    ``e = xf_{k-1} - xf_k - desired`` (erratum 7: positive when too far), and commands

        u_k(n) = u_{k-1}(n - delay) + kp e + I + kd (e - e_prev) / dt,   I += ki dt e

    (Eq. 25; a speed from before the start is 0); then every robot moves by
    ``dt u``. The speeds obey ``U_{k+1} = H U_k`` exactly.

    Parameters
    ----------
    leader_speed : array_like, shape (N,)
        The leader's speed during each step, m/s, finite.
    followers : int, optional
        Number of followers, >= 1.
    kp, ki, kd : float, optional
        PID gains, >= 0.
    lowpass_alpha : float, optional
        Smoothing factor of Eq. (22), in (0, 1].
    dt : float, optional
        Control step, s, > 0.
    feedforward_delay : int, optional
        Age of the fed-forward speed in steps: 0 (the predecessor's command of this
        step, today's law) or more (1: its encoder speed, the old law).
    desired : float, optional
        Desired distance, m, > 0.

    Returns
    -------
    LinearChain

    Examples
    --------
    >>> step = np.ones(100)                       # the leader starts at 1 m/s
    >>> bool(np.abs(linear_chain(step, 3).error).max() < 1e-12)    # the command fed forward: nothing moves
    True
    >>> late = linear_chain(step, 3, 1.0, 0.0, 0.0, lowpass_alpha=1.0, feedforward_delay=1)
    >>> late.error[:3, 0].round(6).tolist()     # v dt (1 - kp dt)^(n - 1)
    [0.0, 0.1, 0.09]
    """
    v0 = np.asarray(leader_speed, dtype=float)
    if v0.ndim != 1 or v0.size < 1 or not np.isfinite(v0).all():
        raise ValueError(f"leader_speed must be a finite (N,) array, got shape {v0.shape}")
    F = check_count("followers", followers, 1)
    kp, ki, kd = (check_nonnegative(n, v) for n, v in (("kp", kp), ("ki", ki), ("kd", kd)))
    alpha = check_positive("lowpass_alpha", lowpass_alpha)
    if alpha > 1.0:
        raise ValueError(f"lowpass_alpha must be in (0, 1], got {alpha!r}")
    dt = check_positive("dt", dt)
    delay = check_count("feedforward_delay", feedforward_delay)
    d = check_positive("desired", desired)
    N = v0.size
    u = np.zeros((N, F + 1))
    u[:, 0] = v0
    x = np.empty((N, F + 1))
    pos = -d * np.arange(F + 1.0)
    xf = pos.copy()                      # the filter starts at the first position
    integral = np.zeros(F + 1)
    e_prev = np.zeros(F + 1)             # at rest at the desired distance: no error before the start
    for n in range(N):
        x[n] = pos
        xf = alpha * pos + (1.0 - alpha) * xf                    # Eq. (22)
        for k in range(1, F + 1):
            e = xf[k - 1] - xf[k] - d                            # Eq. (24), erratum 7
            integral[k] += ki * dt * e
            ff = u[n - delay, k - 1] if n >= delay else 0.0      # the predecessor's speed, delay steps old
            u[n, k] = ff + kp * e + integral[k] + kd * (e - e_prev[k]) / dt   # Eq. (25)
            e_prev[k] = e
        pos = pos + dt * u[n]
    return LinearChain(t=np.arange(N) * dt, speed=u, position=x, error=x[:, :-1] - x[:, 1:] - d)


class ChainResponse(NamedTuple):
    """What the widget of notebook 12b draws (:func:`chain_response`).

    Attributes
    ----------
    index : ndarray of int, shape (F,)
        Follower numbers, 1..F.
    peaks : dict
        ``{delay: (F,) array}``: each follower's largest ``|gap - desired|`` in the
        linearised chain after the leader's step to its cruise speed, m, for the
        feedforward delays of :data:`DELAYS`.
    omega : ndarray, shape (W,)
        Angular frequencies, rad/s (:func:`frequency_grid`).
    gain : dict
        ``{delay: (W,) array}``: ``|H(omega)|`` of the link (:func:`link_response`).
    peak_gain : dict
        ``{delay: float}``: :func:`linear_peak_gain`.
    """

    index: np.ndarray
    peaks: dict
    omega: np.ndarray
    gain: dict
    peak_gain: dict


def chain_response(kp: float = 1.0, ki: float = 0.1, kd: float = 0.0, followers: int = CHAIN_FOLLOWERS, *,
                   lowpass_alpha: float = 0.3, dt: float = 0.1, speed: float = 1.0,
                   duration: float = RESPONSE_DURATION) -> ChainResponse:
    """The widget's computation: the linearised chain after a step of the leader's speed, both laws.

    The leader steps from rest to ``speed`` at ``t = 0``; :func:`linear_chain` runs
    ``followers`` followers for ``duration`` seconds with each feedforward delay of
    :data:`DELAYS`, and :func:`link_response` gives ``|H|`` on :func:`frequency_grid`.
    Pure numpy, a few milliseconds for ten followers.

    Parameters
    ----------
    kp, ki, kd : float, optional
        PID gains, >= 0 (defaults: the scenario's).
    followers : int, optional
        Number of followers, 1..10.
    lowpass_alpha, dt : float, optional
        Eq. (22)'s smoothing factor and the step, s (defaults: the scenario's).
    speed : float, optional
        The leader's cruise speed, m/s, > 0.
    duration : float, optional
        Length of the run, s, > 0.

    Returns
    -------
    ChainResponse

    Examples
    --------
    >>> r = chain_response()
    >>> bool(r.peaks[0].max() < 1e-12), r.peak_gain[0], round(r.peak_gain[1], 3)
    (True, 1.0, 1.104)
    >>> (r.peaks[1] * 1000).round(1)[[0, -1]].tolist()      # mm: follower 1 and follower 10
    [100.0, 161.0]
    """
    F = check_count("followers", followers, 1)
    if F > CHAIN_FOLLOWERS:
        raise ValueError(f"followers must be in 1..{CHAIN_FOLLOWERS}, got {F!r}")
    v = check_positive("speed", speed)
    n = max(1, round(check_positive("duration", duration) / check_positive("dt", dt)))
    step = np.full(n, v)
    omega = frequency_grid(dt)
    peaks, gain, peak_gain = {}, {}, {}
    for delay in DELAYS:
        run = linear_chain(step, F, kp, ki, kd, lowpass_alpha=lowpass_alpha, dt=dt, feedforward_delay=delay)
        peaks[delay] = np.abs(run.error).max(axis=0)
        gain[delay] = np.abs(link_response(omega, kp, ki, kd, lowpass_alpha, dt, delay))
        peak_gain[delay] = linear_peak_gain(kp, ki, kd, lowpass_alpha, dt, delay)
    return ChainResponse(index=np.arange(1, F + 1), peaks=peaks, omega=omega, gain=gain, peak_gain=peak_gain)


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_link_gain(ax, omega, gain: dict, peak_gain: dict | None = None):
    """``|H(omega)|`` of each law on ``ax`` (log frequency axis), with the line ``|H| = 1``; returns ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    omega : array_like, shape (W,)
        Angular frequencies, rad/s.
    gain : dict
        ``{delay: (W,) array}`` of ``|H|``.
    peak_gain : dict, optional
        ``{delay: float}``: the largest ``|H|``, written in the legend.
    """
    for delay, g in gain.items():
        style = _LAW_STYLE.get(delay, {})
        top = "" if peak_gain is None else f", largest {peak_gain[delay]:.3f}"
        g = np.asarray(g, dtype=float)
        colour = style.get("color")
        ax.semilogx(omega, g, color=colour, lw=1.6, label=_LAW_SHORT.get(delay, f"delay {delay}") + top)
        if np.ptp(g) > 1e-9:          # mark the worst frequency (a flat curve has none)
            i = int(np.argmax(g))
            ax.plot(omega[i], g[i], ls="none", marker=style.get("marker", "o"), color=colour, ms=5)
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="|H| = 1")
    ax.set(xlabel="angular frequency ω [rad/s]", ylabel="|H(ω)| (speed out / speed in) [-]",
           title="the link's gain")
    ax.legend(fontsize=8, loc="upper left")
    return ax


def _draw_peaks(ax, index, peaks: dict):
    for delay, p in peaks.items():
        style = _LAW_STYLE.get(delay, {})
        ax.plot(index, 1000 * np.asarray(p), lw=1.2, label=_LAW.get(delay, f"delay {delay}"), **style)
    ax.set(xlabel="follower", ylabel="peak |gap − desired| [mm]", xticks=index,
           title="the leader steps to its cruise speed")
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=8, loc="center right")
    return ax


def draw_chain_response(data: ChainResponse, fig) -> None:
    """The widget's figure on ``fig``: peak error per follower (left) and ``|H(omega)|`` (right)."""
    left, right = fig.subplots(1, 2)
    _draw_peaks(left, data.index, data.peaks)
    late = data.peaks[1]
    if late.size > 1:
        r = late[1:] / late[:-1]
        left.set_title(f"leader's step; late law: {r.min():.3f}-{r.max():.3f} per link", fontsize=10)
    draw_link_gain(right, data.omega, data.gain, data.peak_gain)


def draw_measured(runs: dict, fig, traces=(1, 2, 5, 10), trace_path: str = "lane_change") -> None:
    """Notebook 12b's measured figure on ``fig``: peaks per follower (left), gap errors in time (right).

    Parameters
    ----------
    runs : dict
        ``{path: ChainRun}`` (:func:`run_chain`).
    fig : matplotlib.figure.Figure
    traces : sequence of int
        The followers whose ``gap - desired`` is drawn against time.
    trace_path : str
        The run of ``runs`` they are taken from; its windows are shaded.
    """
    left, right = fig.subplots(1, 2)
    styles = {"start": "o", "stop": "s"}
    for j, (path, run) in enumerate(runs.items()):
        index = np.arange(1, run.peaks["start"].size + 1)
        for event, p in run.peaks.items():
            left.plot(index, 1000 * p, color=f"C{j}", marker=styles.get(event, "^"), lw=1.2,
                      ls="-" if event == "start" else ":", label=f"{path}, {event}")
        if path == trace_path:
            every = {"whole": np.ones(run.result.t.size, bool)}
            whole = peak_errors(run.result.distance_error()[:, 1:], every)["whole"]
            left.plot(index, 1000 * whole, color=f"C{j}", lw=0.8, ls="--", label=f"{path}, whole run")
    left.set(xlabel="follower", ylabel="peak |gap − desired| [mm]", xticks=index, title="peak per follower")
    left.set_ylim(bottom=0.0)
    left.legend(fontsize=8)
    run = runs[trace_path]
    res = run.result
    e = res.distance_error()
    for k in traces:
        right.plot(res.t, 1000 * e[:, k], lw=1.0, label=f"follower {k}")
    right.axvspan(res.t[run.windows["start"]][0], res.t[run.windows["start"]][-1], color="0.85", lw=0,
                  label="start window")
    right.axvspan(res.t[run.windows["stop"]][0], res.t[-1], color="#f3d9b1", lw=0, label="stop window")
    right.set(xlabel="t [s]", ylabel="gap − desired [mm]", title=f"{trace_path}: the bumps travel down")
    right.legend(fontsize=8, ncol=2)
