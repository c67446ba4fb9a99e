"""String stability of the convoy: does a distance error grow from one follower to the next?

    python tools/string_stability.py             # the table for the scenario's defaults
    python tools/string_stability.py --search    # and for a grid of candidate gains
    python tools/string_stability.py --consistency   # and the Monte Carlo consistency verdicts

The measure (a quiet chain of ten followers on an open path; the peak
``|gap - desired|`` of each follower in a start window and a stop window; the
ratio per link; :func:`linear_peak_gain` of the linearised link) is defined in
the docstring of :mod:`lfteach.lessons.chain`, and its functions live there, once:
this command prints their table, ``tests/test_string_stability.py`` asserts with
them, and notebook 12b draws them.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a clone without lfteach installed
    sys.path.insert(0, str(ROOT))

from lfteach.lessons.chain import (  # noqa: E402
    CHAIN_FOLLOWERS,
    CHAIN_PATHS,
    EVENTS,
    FLOOR,
    NOISE,
    linear_peak_gain,
    measure,
)

__all__ = ["GRID", "consistency_passed", "main", "nominal_rmse"]

#: The candidates of ``--search``: every combination of these.
GRID = {"kp": (0.5, 1.0, 2.0), "ki": (0.0, 0.1), "kd": (0.0, 0.2), "lowpass_alpha": (0.3, 1.0)}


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
