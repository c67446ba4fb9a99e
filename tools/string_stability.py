"""String stability of the convoy: does a distance error grow from one follower to the next?

    python tools/string_stability.py             # the table for the scenario's defaults
    python tools/string_stability.py --search    # and for a grid of candidate gains
    python tools/string_stability.py --consistency   # and the Monte Carlo consistency verdicts

The measure
-----------
A chain of ``CHAIN_FOLLOWERS`` (10, the most a scenario allows) followers drives an
open path (``"straight"``, and ``"lane_change"``, whose S-curve adds geometry) from
rest, once: the leader starts at its cruise speed at ``t = 0`` (a step in its speed
from 0) and, at the end of the path, pure pursuit slows it to a stop (a second,
smoother change of speed). The scenario's gains, limits and estimator settings are
kept; only what would hide the dynamics is switched off (:data:`QUIET`):

* ``[sensors]``: ``gps_noise_std``, ``encoder_noise_std``, ``camera_range_std`` and
  ``camera_bearing_std`` = ``NOISE`` (1e-6 in their units: a scenario key must be
  > 0), ``gps_outage_probability = 0``, ``comm_drop_probability = 0``;
* ``[estimator]``: ``initial_position_std`` and ``initial_heading_std`` = ``NOISE``;
* ``faults = []``; ``duration = CHAIN_DURATION`` (80 s: the leader is parked by 45 s).

The estimates then equal the truth to about 1e-5 m, so what is measured is the
controller's response, not the sensors'. For follower ``k`` (1..10) and an event,

    peak_k = max over the event's window of |gap_k(t) - desired_distance|

with ``gap_k`` the *true* distance to robot ``k - 1`` (:meth:`lfteach.SimResult.distance_error`).
The windows: ``"start"`` is ``0 <= t < START_WINDOW`` (20 s; by then the start's
errors have died down to about 1 % of their peak); ``"stop"`` runs from the first
step at or after ``START_WINDOW`` where the leader's commanded speed is below
``SLOWING`` (99 %) of its cruise speed to the end of the run. The ratio of link
``k -> k+1`` is ``peak_{k+1} / peak_k``; above 1, the chain amplifies.

A chain whose errors are all tiny has ratios of round-off, so a link counts as
amplifying only when ``peak_{k+1} > (1 + TOLERANCE) peak_k + FLOOR`` (1 % and
1 mm: a hundred times the estimation error of the quiet run, and below the 2-10 mm
an amplifying chain adds per link at the start). On the lane change the rear
followers are still in the S-curve when the leader stops, where the straight-line
gap differs from the distance along the path by the curve's geometry (a few mm,
different for each follower by where on the curve it is), not by the controller;
that is why ``tests/test_string_stability.py``, which asserts with these same
functions that no link amplifies, checks the lane change's start but not its stop.

One more limit hides amplification: a follower cannot exceed ``max_speed``
(1.5 m/s), so at the start of a long chain the peaks stop growing once a follower
drives at that limit (at 0.15 m with the defaults and no low-pass filter): a ratio
of 1.000 behind a saturated follower is the limit's, not the controller's.

Alongside, :func:`linear_peak_gain` gives the largest gain, over all frequencies,
from one follower's speed to the next one's in the linearised loop (no limits,
no safety layer): the low-pass filter of Eq. (22) on both positions, the PID of
Eqs. (23)-(25), and the predecessor's speed as feedforward, ``feedforward_delay``
steps old. Above 1 the chain amplifies some input, whatever the measured
scenarios show.

What was measured (issue 15). With the predecessor's *encoder* speed as the
feedforward (one step late: the encoders report the step just driven; the law up
to session 7), every link amplified: 1.02-1.07 per link at the start and the stop
on the straight path, up to 1.18 on the lane change, and ``|H| = 1.104`` at the
worst frequency; no gains of :data:`GRID` brought every ratio below 1. The
follower now feeds forward the speed its predecessor *commanded* this step (the
second part of its broadcast, :func:`lfteach.sim.control`): delay 0, ``|H| = 1``
at every frequency, and in the quiet chain a follower copies its predecessor's
change of speed exactly, so on the straight path no follower's gap moves at all,
and on the lane change each follower's peak is below its predecessor's.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys

import numpy as np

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
#: The candidates of ``--search``: every combination of these.
GRID = {"kp": (0.5, 1.0, 2.0), "ki": (0.0, 0.1), "kd": (0.0, 0.2), "lowpass_alpha": (0.3, 1.0)}


def chain_scenario(scenario=None, *, path: str = "straight", count: int = CHAIN_FOLLOWERS,
                   duration: float = CHAIN_DURATION):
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
    from lfteach import load_scenario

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


def measure(scenario=None, *, path: str = "straight", seed: int = 0) -> dict:
    """The measure of the module docstring on one quiet chain: peaks and ratios per event.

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
        the sensors are quiet).
    """
    from lfteach import simulate

    sc = chain_scenario(scenario, path=path)
    result = simulate(sc, seed=seed)
    windows = event_windows(result.t, result.commands[:, 0, 0], sc.leader.speed)
    peaks = peak_errors(result.distance_error()[:, 1:], windows)
    return {
        "peaks": peaks,
        "ratios": {name: link_ratios(p) for name, p in peaks.items()},
        "amplifying": {name: amplifying_links(p) for name, p in peaks.items()},
        "estimate_error_m": float(result.position_error().max()),
    }


def linear_peak_gain(kp: float, ki: float, kd: float, lowpass_alpha: float, dt: float,
                     feedforward_delay: int = 1) -> float:
    """Largest ``|H(e^{j w dt})|`` of the linearised link, follower ``k``'s speed to follower ``k+1``'s.

    The loop, per step: ``x(n+1) = x(n) + dt u(n)``; both positions through the
    low-pass filter ``L(z) = alpha z / (z - 1 + alpha)`` (Eq. 22); the PID
    ``C(z) = kp + ki dt z / (z - 1) + kd (1 - 1/z) / dt`` (Eq. 23, derivative on
    the measured gap) on the filtered gap; the predecessor's speed as
    feedforward, ``feedforward_delay`` steps old (Eq. 25). With ``G = C L dt / (z - 1)``,

        H(z) = (z^-delay + G) / (1 + G),

    and the distance errors obey the same ratio (``E_{k+1} / E_k = H``).
    ``H(1) = 1``; a delay of 0 makes ``H = 1`` at every frequency.

    Examples
    --------
    >>> linear_peak_gain(1.0, 0.1, 0.0, 1.0, 0.1) > 1.0      # one step late: amplifies
    True
    >>> linear_peak_gain(1.0, 0.1, 0.0, 0.3, 0.1, feedforward_delay=0)
    1.0
    """
    theta = np.concatenate([np.geomspace(1e-6, 0.1, 2000), np.linspace(0.1, math.pi, 4000)])
    z = np.exp(1j * theta)
    L = lowpass_alpha * z / (z - 1.0 + lowpass_alpha)
    C = kp + ki * dt * z / (z - 1.0) + kd * (1.0 - 1.0 / z) / dt
    G = C * L * dt / (z - 1.0)
    H = (z ** -float(feedforward_delay) + G) / (1.0 + G)
    return round(float(np.abs(H).max()), 12)


def nominal_rmse(scenario=None, seeds=range(8)) -> float:
    """Mean over seeds and followers of ``distance_error_rmse_m`` (outside faults) in the scenario itself."""
    from lfteach import load_scenario, simulate

    sc = load_scenario() if scenario is None else scenario
    values = []
    for seed in seeds:
        robots = simulate(sc, seed=seed).metrics()["robots"]
        values += [robots[f]["distance_error_rmse_m"] for f in sc.robot_names[1:]]
    return float(np.mean(values))


def consistency_passed(scenario=None, n_runs: int = 30, seed: int = 0) -> bool:
    """Whether every NEES and NIS verdict of a Monte Carlo batch of the scenario passes."""
    from lfteach import load_scenario, montecarlo

    rep = montecarlo.run(load_scenario() if scenario is None else scenario, n_runs=n_runs,
                         seed=seed).consistency()
    verdicts = [*rep["nees"].values(), *(v for sensor in rep["nis"].values() for v in sensor.values())]
    return all(v["passed"] for v in verdicts)


def _row(label: str, peaks, ratios) -> str:
    # a link whose two peaks are both below the floor has a ratio of round-off: "-"
    cells = " | ".join("-" if max(a, b) < FLOOR or not np.isfinite(r) else f"{r:.3f}"
                       for a, b, r in zip(peaks[:-1], peaks[1:], ratios, strict=True))
    return f"| {label} | {1000 * peaks[0]:.1f} | {1000 * peaks[-1]:.1f} | {cells} |"


def _candidate(values: dict):
    from lfteach import load_scenario

    fol = {k: v for k, v in values.items() if k != "lowpass_alpha"}
    return load_scenario().with_values({"followers": fol,
                                        "estimator": {"lowpass_alpha": values["lowpass_alpha"]}})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--search", action="store_true", help="also the candidate gains of GRID")
    parser.add_argument("--consistency", action="store_true", help="also the Monte Carlo verdicts (slow)")
    args = parser.parse_args(argv)
    from lfteach import load_scenario

    sc = load_scenario()
    fol = sc.followers
    print(f"Defaults: kp={fol.kp:g} ki={fol.ki:g} kd={fol.kd:g} heading_gain={fol.heading_gain:g} "
          f"desired={fol.desired_distance:g} m lowpass_alpha={sc.estimator.lowpass_alpha:g} "
          f"dt={sc.simulation.dt:g} s; {CHAIN_FOLLOWERS} followers, noise {NOISE:g}, no faults\n")
    links = " | ".join(f"{k}->{k + 1}" for k in range(1, CHAIN_FOLLOWERS))
    print(f"| path, event | peak f1 (mm) | peak f{CHAIN_FOLLOWERS} (mm) | {links} |")
    print("|---" * (CHAIN_FOLLOWERS + 2) + "|")
    bad = False
    for path in CHAIN_PATHS:
        m = measure(sc, path=path)
        for event in EVENTS:
            print(_row(f"{path}, {event}", m["peaks"][event], m["ratios"][event]))
            bad |= bool(m["amplifying"][event])
    gains = [linear_peak_gain(fol.kp, fol.ki, fol.kd, sc.estimator.lowpass_alpha, sc.simulation.dt,
                              feedforward_delay=delay) for delay in (0, 1)]
    print(f"\nlinearised link, largest |H|: {gains[0]:.4f} (the predecessor's command of this step "
          f"fed forward), {gains[1]:.4f} (its encoder speed, a step late); "
          f"distance RMSE outside faults (default scenario, 8 seeds): {nominal_rmse(sc):.4f} m")
    if args.consistency:
        print(f"consistency verdicts of the default scenario (30 runs): "
              f"{'pass' if consistency_passed(sc) else 'FAIL'}")
    print("\nverdict:", "the chain AMPLIFIES (some link above the tolerance)" if bad else "no link amplifies")
    if args.search:
        print("\n| kp | ki | kd | lowpass_alpha | largest ratio, start | largest ratio, stop | "
              "links amplifying | largest linear gain |H| | RMSE outside faults (m) |")
        print("|---" * 9 + "|")
        for combo in itertools.product(*GRID.values()):
            values = dict(zip(GRID, combo, strict=True))
            cand = _candidate(values)
            worst = {e: 0.0 for e in EVENTS}
            n_bad = 0
            for path in CHAIN_PATHS:
                m = measure(cand, path=path)
                for e in EVENTS:
                    worst[e] = max(worst[e], float(np.nanmax(m["ratios"][e], initial=0.0)))
                    n_bad += len(m["amplifying"][e])
            gain = linear_peak_gain(*(values[k] for k in GRID), cand.simulation.dt, feedforward_delay=0)
            print(f"| {values['kp']:g} | {values['ki']:g} | {values['kd']:g} | {values['lowpass_alpha']:g} "
                  f"| {worst['start']:.3f} | {worst['stop']:.3f} | {n_bad} | {gain:.4f} "
                  f"| {nominal_rmse(cand, seeds=range(4)):.4f} |", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
