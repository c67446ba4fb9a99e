"""EKF step benchmark: lfteach's predict + GPS update against filterpy's ExtendedKalmanFilter.

All filters run the same problem in the same process: the unicycle model of
Eq. (2) with its Jacobian, and a GPS fix every step. filterpy gets the models
written out here for one pose (``_fx``, ``_F``, ``_hx``, ``_H``, checked equal
to lfteach's in ``main``), so the reference's speed does not move when lfteach's
textbook functions change theirs: the ratio measures the filters.
filterpy's EKF predicts linearly (``F @ x``), so it gets the nonlinear model
through its documented hook, ``predict_x``.

Three lfteach paths are timed: the generic ``ekf.predict`` + ``ekf.update``
(numpy, any n, any batch), the plain-float kernels ``kernels.unicycle_predict``
+ ``kernels.gps_update`` (one robot, n = 3), and the generic path on a batch of
1000 robots per call. Each is checked against filterpy's answer first.

Run by hand:  python benchmarks/ekf_step.py [--steps N] [--repeat R]
It prints the time per step of each and the ratio (filterpy / lfteach).
Record the results, with the machine, in benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import math
import platform
import timeit

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from lfteach import ekf
from lfteach._engine import floats as kernels
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.sensors import gps_jacobian, gps_model

DT = 0.1
U = np.array([1.0, 0.1])
Q = np.diag([1e-4, 1e-4, 1e-5])
R = np.eye(2) * 0.25
X0 = np.array([25.0, 15.0, 0.0])
P0 = np.diag([0.25, 0.25, 0.01])


def make_fixes(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x, zs = X0.copy(), np.empty((n, 2))
    for k in range(n):
        x = unicycle_step(x, U, DT)
        zs[k] = x[:2] + 0.5 * rng.standard_normal(2)
    return zs


def run_lfteach(zs: np.ndarray) -> np.ndarray:
    x, P = X0.copy(), P0.copy()
    for z in zs:
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(U, DT))
        x, P = ekf.update(x, P, z, gps_model, gps_jacobian, R)[:2]
    return x


def run_kernels(zs: np.ndarray) -> np.ndarray:
    x, P, Q_t = kernels.pose_tuple(X0), kernels.cov_tuple(P0), kernels.cov_tuple(Q)
    R_t = (float(R[0, 0]), float(R[0, 1]), float(R[1, 1]))
    v, omega = U.tolist()
    for z in zs.tolist():
        x, P = kernels.unicycle_predict(x, P, v, omega, DT, Q_t)
        x, P = kernels.gps_update(x, P, z, R_t)[:2]
    return np.array(x)


def _fx(x: np.ndarray) -> np.ndarray:
    """Eq. (2) for one pose, the heading wrapped to [-pi, pi): the reference's own model."""
    v, omega = U.tolist()
    px, py, th = x.tolist()
    th = (th + omega * DT + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([px + v * math.cos(x[2]) * DT, py + v * math.sin(x[2]) * DT, th])


def _F(x: np.ndarray) -> np.ndarray:
    """The Jacobian of :func:`_fx`."""
    vdt, th = float(U[0]) * DT, float(x[2])
    return np.array([[1.0, 0.0, -vdt * math.sin(th)], [0.0, 1.0, vdt * math.cos(th)], [0.0, 0.0, 1.0]])


_H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _hx(x: np.ndarray) -> np.ndarray:
    return x[:2]


def _Hj(x: np.ndarray) -> np.ndarray:
    return _H


class _UnicycleEKF(ExtendedKalmanFilter):
    def predict_x(self, u=0):
        self.x = _fx(self.x)


def run_filterpy(zs: np.ndarray) -> np.ndarray:
    f = _UnicycleEKF(dim_x=3, dim_z=2)
    f.x, f.P, f.Q, f.R = X0.copy(), P0.copy(), Q.copy(), R.copy()
    for z in zs:
        f.F = _F(f.x)
        f.predict()
        f.update(z, _Hj, _hx)
    return f.x


def run_lfteach_batch(zs: np.ndarray, batch: int) -> np.ndarray:
    """The same filter for ``batch`` robots at once: one predict and one update call per step."""
    x = np.broadcast_to(X0, (batch, 3)).copy()
    P = np.broadcast_to(P0, (batch, 3, 3)).copy()
    us = np.broadcast_to(U, (batch, 2))
    Z = np.broadcast_to(zs[:, None, :], (len(zs), batch, 2))
    for z in Z:
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(us, DT))
        x, P = ekf.update(x, P, z, gps_model, gps_jacobian, R)[:2]
    return x


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    zs = make_fixes(args.steps)
    # the reference's models are lfteach's
    rng = np.random.default_rng(1)
    for x in rng.uniform(-10.0, 10.0, (50, 3)):
        assert np.allclose(_fx(x), unicycle_step(x, U, DT), rtol=0, atol=1e-12)
        assert np.allclose(_F(x), unicycle_jacobian_x(x, U, DT), rtol=0, atol=1e-12)
        assert np.array_equal(_hx(x), gps_model(x)) and np.array_equal(_Hj(x), gps_jacobian(x))
    # same answer first: the benchmark compares implementations of one filter
    ref = run_filterpy(zs)
    for name, fn in (("lfteach", run_lfteach), ("kernels", run_kernels)):
        out = fn(zs)
        assert np.allclose(out, ref, atol=1e-9), (name, out, ref)
    times = {}
    for name, fn in (("lfteach", run_lfteach), ("kernels", run_kernels), ("filterpy", run_filterpy)):
        best = min(timeit.repeat(lambda fn=fn: fn(zs), number=1, repeat=args.repeat))
        times[name] = best / args.steps * 1e6
    fp = times["filterpy"]
    print(f"machine: {cpu_name()}, {platform.python_implementation()} {platform.python_version()},"
          f" numpy {np.__version__}")
    print(f"predict + GPS update, {args.steps} steps, best of {args.repeat}")
    print(f"  filterpy                   {fp:7.1f} us/step")
    print(f"  lfteach ekf (numpy)        {times['lfteach']:7.1f} us/step"
          f"   ratio {fp / times['lfteach']:5.2f}x  (filterpy / this)")
    verdict = "met" if fp / times["kernels"] >= 2 else "NOT met"
    print(f"  lfteach kernels (floats)   {times['kernels']:7.1f} us/step"
          f"   ratio {fp / times['kernels']:5.2f}x  (goal >= 2: {verdict})")
    print(f"  kernels vs generic ekf     {times['lfteach'] / times['kernels']:5.2f}x faster")
    batch, steps = 1000, max(20, args.steps // 20)
    xb = run_lfteach_batch(zs[:steps], batch)
    assert np.allclose(xb[0], run_lfteach(zs[:steps]), atol=1e-9)
    best = min(timeit.repeat(lambda: run_lfteach_batch(zs[:steps], batch), number=1,
                             repeat=args.repeat))
    per = best / (steps * batch) * 1e6
    print(f"  lfteach ekf, {batch} filters per call: {per:.3f} us per filter-step"
          f"   ratio {fp / per:5.1f}x  (filterpy's single filter / this)")


if __name__ == "__main__":
    main()
