"""How long one default run of the whole system takes (the widget re-runs it on every slider move).

Run by hand:  python benchmarks/sim_run.py [--repeat R]

It times ``lfteach.simulate(load_scenario(), seed)`` warm (imports and the first
run excluded), and, in the same process, two references:

* filterpy's ``ExtendedKalmanFilter`` doing only predict + GPS update for the
  same number of robot-steps (what the estimation alone would cost with it);
* the default run with plots: ``save_figures`` on the result, which is what
  ``lfteach run`` adds.

It prints the times, the cost per robot-step and the ratios. Record the results,
with the machine, in benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import logging
import platform
import tempfile
import timeit

import numpy as np
from ekf_step import cpu_name, make_fixes, run_filterpy

import lfteach


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    logging.disable(logging.WARNING)  # the monitors' messages are not what is measured
    sc = lfteach.load_scenario()
    lfteach.simulate(sc, seed=0)  # warm: imports, scipy's chi-square quantiles
    runs = timeit.repeat(lambda: lfteach.simulate(sc, seed=1), number=1, repeat=args.repeat)
    best = min(runs)
    robot_steps = sc.simulation.n_steps * len(sc.robot_names)
    zs = make_fixes(robot_steps)
    fp = min(timeit.repeat(lambda: run_filterpy(zs), number=1, repeat=max(3, args.repeat // 2)))
    res = lfteach.simulate(sc, seed=1)
    import matplotlib

    matplotlib.use("Agg")
    from lfteach.plotting import save_figures

    with tempfile.TemporaryDirectory() as tmp:
        save_figures(res, tmp)  # warm
        figs = min(timeit.repeat(lambda: save_figures(res, tmp), number=1, repeat=3))
    print(
        f"machine: {cpu_name()}, {platform.python_implementation()} {platform.python_version()},"
        f" numpy {np.__version__}"
    )
    print(
        f"default scenario: {sc.simulation.n_steps} steps x {len(sc.robot_names)} robots"
        f" = {robot_steps} robot-steps; best of {args.repeat}"
    )
    print(
        f"  lfteach.simulate             {best * 1e3:8.1f} ms"
        f"  ({best / robot_steps * 1e6:.1f} us per robot-step; median {np.median(runs) * 1e3:.1f} ms)"
    )
    print(
        f"  filterpy predict+update only {fp * 1e3:8.1f} ms  ({fp / robot_steps * 1e6:.1f} us per robot-step)"
    )
    print(
        f"  ratio                        {fp / best:8.2f}x"
        "  (filterpy estimation alone / the whole lfteach run)"
    )
    print(f"  budget 0.2 s                 {best / 0.2:8.2f} of it")
    print(f"  save_figures (4 PNG, 120 dpi) {figs * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
