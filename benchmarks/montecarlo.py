"""A 1000-run Monte Carlo batch against 1000 serial single runs of the default scenario.

Run by hand:  python benchmarks/montecarlo.py [--runs 1000] [--serial 50]

It times, warm (imports and scipy's chi-square quantiles loaded first):

* ``lfteach.montecarlo.run(load_scenario(), n_runs, seed)``: the whole batch,
  and separately its set-up (every run's noise pre-drawn from its own
  ``SeedSequence`` spawn) and its time loop;
* ``lfteach.simulate`` on ``--serial`` seeds, scaled to ``n_runs`` (1000
  serial runs would take minutes; each run costs the same, so the scaling is
  linear; the script says so in its output);
* one ``lfteach.ekf.update`` call on a batch of ``n_runs`` rows (GPS and
  camera), the part of the loop this module cannot make faster.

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
from lfteach.ekf import update
from lfteach.sensors import camera_jacobian, camera_model, camera_residual, gps_jacobian, gps_model


def _ekf_update_cost(B: int) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(B, 3))
    P = np.broadcast_to(np.eye(3) * 0.1, (B, 3, 3)).copy()
    z = x[:, :2] + rng.normal(size=(B, 2)) * 0.1
    gps = min(timeit.repeat(lambda: update(x, P, z, gps_model, gps_jacobian, np.eye(2) * 0.25,
                                           gate_probability=0.9999), number=20, repeat=5)) / 20
    lxy = x[:, :2] + 3.0
    zc = camera_model(x, lxy) + 0.01
    Rm = np.broadcast_to(np.eye(2) * 0.01, (B, 2, 2))
    cam = min(timeit.repeat(lambda: update(x, P, zc, camera_model, camera_jacobian, Rm, args=(lxy,),
                                           residual=camera_residual, gate_probability=0.9999),
                            number=20, repeat=5)) / 20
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
        batch = montecarlo._Batch(sc, 1, args.runs)
        w1, c1 = time.perf_counter(), time.process_time()
        res = batch.run()
        w2, c2 = time.perf_counter(), time.process_time()
        keep("setup", w1 - w0, c1 - c0)
        keep("loop", w2 - w1, c2 - c1)
        keep("total", w2 - w0, c2 - c0)
        noise_bytes = sum(a.nbytes for a in (batch.enc_noise, batch.gps_noise, batch.cam_noise,
                                             batch.gps_off, batch.link_off))
        log_bytes = sum(getattr(res, k).nbytes for k in montecarlo._SERIES)
        del batch, res
        w0, c0 = time.perf_counter(), time.process_time()
        for s in range(per_round):
            lfteach.simulate(sc, seed=s)
        keep("serial_one", (time.perf_counter() - w0) / per_round, (time.process_time() - c0) / per_round)
    (setup, _), (loop, loop_cpu), (total, total_cpu) = best["setup"], best["loop"], best["total"]
    serial_one, serial_one_cpu = best["serial_one"]
    serial, serial_cpu = serial_one * args.runs, serial_one_cpu * args.runs

    gps, cam = _ekf_update_cost(args.runs)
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
    print(f"  ekf.update, {args.runs} rows       gps {gps * 1e3:.2f} ms, camera {cam * 1e3:.2f} ms per call;"
          f" 3 calls per step = {(gps + 2 * cam) / (args.runs * n_robots) * 1e6:.2f} us per robot-step")
    print(f"  memory: pre-drawn noise and masks {noise_bytes / 2**20:.0f} MiB,"
          f" logged series {log_bytes / 2**30:.2f} GiB")


if __name__ == "__main__":
    main()
