"""A 1000-run Monte Carlo batch against 1000 serial single runs of the default scenario.

Run by hand:  python benchmarks/montecarlo.py [--runs 1000] [--serial 50]

It times, warm (imports and scipy's chi-square quantiles loaded first):

* ``lfteach.montecarlo.run(load_scenario(), n_runs, seed)``: the whole batch,
  and separately its set-up (every run's noise pre-drawn from its own
  ``SeedSequence`` spawn) and its time loop;
* ``lfteach.simulate`` on ``--serial`` seeds, scaled to ``n_runs`` (1000
  serial runs would take minutes; each run costs the same, so the scaling is
  linear; the script says so in its output);
* one GPS update and one camera consider update of :mod:`lfteach._engine.rows`
  on ``n_runs`` rows, the filter's share of a step.

It prints the times, the ratio (goal >= 30x), the cost per robot-step inside
the batch (goal <= 2 us) and the memory held. Record the results, with the
machine, in benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import platform
import time
import timeit

import numpy as np
from ekf_step import cpu_name

import lfteach
from lfteach import montecarlo
from lfteach._engine import rows as batchkernels
from lfteach.ekf import chi2_gate_threshold


def _update_cost(B: int) -> tuple[float, float]:
    """One GPS update and one camera consider update (with its cross-covariance limit) on B rows."""
    rng = np.random.default_rng(0)
    x = (rng.normal(size=B), rng.normal(size=B), rng.uniform(-3.0, 3.0, B))
    P = tuple(np.full(B, v) for v in (0.1, 0.01, 0.0, 0.01, 0.1, 0.0, 0.0, 0.0, 0.05))
    C = tuple(0.3 * v for v in P)
    fuse = np.ones(B, dtype=bool)
    zg = (x[0] + rng.normal(0.0, 0.5, B), x[1] + rng.normal(0.0, 0.5, B))
    lead = (x[0] + 3.0, x[1] + 1.0)
    zc = (np.hypot(3.0, 1.0) + rng.normal(0.0, 0.05, B), np.arctan2(1.0, 3.0) - x[2])
    gate = chi2_gate_threshold(0.9999, 2)

    def camera():
        Cl = batchkernels.cross_limit(C, P, P)
        return batchkernels.camera_consider_update(x, P, zc, lead, (0.0025, 3e-4), P, Cl, gate, fuse=fuse,
                                                   masked=False)

    gps = min(timeit.repeat(lambda: batchkernels.gps_update(x, P, zg, (0.25, 0.0, 0.25), gate, fuse=fuse),
                            number=50, repeat=5)) / 50
    cam = min(timeit.repeat(camera, number=50, repeat=5)) / 50
    return gps, cam


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--serial", type=int, default=50, help="serial runs actually timed (scaled to --runs)")
    ap.add_argument("--rounds", type=int, default=2, help="alternating batch / serial rounds (best kept)")
    args = ap.parse_args()
    logging.disable(logging.WARNING)  # the monitors' messages are not what is measured
    sc = lfteach.load_scenario()
    n_steps, n_robots = sc.simulation.n_steps, len(sc.robot_names)
    load0 = f"{os.getloadavg()[0]:.2f}"
    montecarlo.run(sc, n_runs=2, seed=0)  # warm
    lfteach.simulate(sc, seed=0)

    # Batch and serial alternate, round by round, so that a change in the machine's load
    # (other jobs on a shared box) reaches both; each figure is the best of its rounds. Wall
    # time and this process's CPU time are both kept (the work is single-threaded).
    best = {}

    def keep(name, wall, cpu):
        w, c = best.get(name, (math.inf, math.inf))
        best[name] = (min(w, wall), min(c, cpu))

    per_round = max(1, args.serial // args.rounds)
    for _ in range(args.rounds):
        w0, c0 = time.perf_counter(), time.process_time()
        batch = montecarlo._new_batch(sc, 1, args.runs)
        w1, c1 = time.perf_counter(), time.process_time()
        res = montecarlo._result(batch.run())
        w2, c2 = time.perf_counter(), time.process_time()
        keep("setup", w1 - w0, c1 - c0)
        keep("loop", w2 - w1, c2 - c1)
        keep("total", w2 - w0, c2 - c0)
        noise_bytes = sum(a.nbytes for r in batch.robots for a in (*r.noise.values(), r.gps_off, r.link_off)
                          if isinstance(a, np.ndarray))
        log_bytes = sum(getattr(res, k).nbytes for k in montecarlo._SERIES)
        del batch, res
        w0, c0 = time.perf_counter(), time.process_time()
        for s in range(per_round):
            lfteach.simulate(sc, seed=s)
        keep("serial_one", (time.perf_counter() - w0) / per_round, (time.process_time() - c0) / per_round)
    (setup, _), (loop, loop_cpu), (total, total_cpu) = best["setup"], best["loop"], best["total"]
    serial_one, serial_one_cpu = best["serial_one"]
    serial, serial_cpu = serial_one * args.runs, serial_one_cpu * args.runs

    gps, cam = _update_cost(args.runs)
    robot_steps = args.runs * n_steps * n_robots
    print(
        f"machine: {cpu_name()}, {platform.python_implementation()} {platform.python_version()},"
        f" numpy {np.__version__}"
    )
    print(f"default scenario: {n_steps} steps x {n_robots} robots; {args.runs} runs = {robot_steps} "
          "robot-steps")
    print(f"  batch montecarlo.run          {total:8.2f} s  ({total / robot_steps * 1e6:.2f} us per "
          "robot-step)")
    print(f"    set-up (noise pre-drawn)    {setup:8.2f} s")
    print(f"    time loop                   {loop:8.2f} s  ({loop / robot_steps * 1e6:.2f} us per robot-step,"
          f" {loop / n_steps * 1e3:.1f} ms per step)")
    print(f"  serial simulate x {args.runs:<5d}      {serial:8.2f} s  (measured on {args.serial} runs: "
          f"{serial_one * 1e3:.1f} ms each, scaled linearly)")
    print(f"  ratio serial / batch          {serial / total:8.1f}x  (goal >= 30x)")
    print(f"  the same in CPU time          {serial_cpu / total_cpu:8.1f}x  (batch {total_cpu:.2f} s, loop "
          f"{loop_cpu / robot_steps * 1e6:.2f} us per robot-step; serial {serial_one_cpu * 1e3:.1f} ms/run)")
    print(f"  best of {args.rounds} alternating rounds; load average before/after: {load0} / "
          f"{os.getloadavg()[0]:.2f}")
    print(f"  batchkernels, {args.runs} rows     gps {gps * 1e3:.2f} ms, camera {cam * 1e3:.2f} ms per call;"
          f" 3 calls per step = {(gps + 2 * cam) / (args.runs * n_robots) * 1e6:.2f} us per robot-step")
    print(f"  memory: pre-drawn noise and masks {noise_bytes / 2**20:.0f} MiB,"
          f" logged series {log_bytes / 2**30:.2f} GiB")


if __name__ == "__main__":
    main()
