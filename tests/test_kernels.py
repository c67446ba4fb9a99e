"""The plain-float kernels equal the generic numpy EKF, and filterpy, and keep P a covariance."""

import functools
import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from lfteach import ekf
from lfteach._engine import floats as kernels
from lfteach.angles import angle_diff, wrap_angle
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_effective_noise,
    camera_jacobian,
    camera_model,
    camera_residual,
    encoder_input_jacobian,
    encoder_process_noise,
    encoder_to_body,
    gps_jacobian,
    gps_model,
)

TOL = 1e-12
NAN = math.nan


def random_cov(rng, pos_scale=None, heading_scale=None):
    """A random SPD 3x3 with realistic, varied scales (m^2 on x, y; rad^2 on theta)."""
    A = rng.standard_normal((3, 3))
    C = (A @ A.T + 0.3 * np.eye(3)) / 3.0
    s = np.array([pos_scale or rng.uniform(0.05, 1.0), pos_scale or rng.uniform(0.05, 1.0),
                  heading_scale or rng.uniform(0.01, 0.3)])
    return C * np.outer(s, s)


def assert_belief_equal(kx, kP, gx, gP, tol=TOL):
    """Kernel tuples against generic arrays; theta compared on the circle."""
    kx = np.asarray(kx)
    np.testing.assert_allclose(kx[:2], gx[:2], rtol=0, atol=tol)
    assert abs(angle_diff(kx[2], gx[2])) <= tol
    assert -np.pi <= kx[2] < np.pi
    np.testing.assert_allclose(np.reshape(kP, (3, 3)), gP, rtol=0, atol=tol)


def assert_exactly_symmetric(P):
    M = np.reshape(P, (3, 3))
    assert np.array_equal(M, M.T)


# ------------------------------------------------------------------- predict


def test_unicycle_predict_equals_generic_predict(rng, poses):
    for pose in poses:
        P, Q = random_cov(rng), random_cov(rng, 0.01, 0.003)
        v, omega, dt = rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0), rng.uniform(0.01, 0.3)
        kx, kP = kernels.unicycle_predict(kernels.pose_tuple(pose), kernels.cov_tuple(P), v, omega, dt,
                                          kernels.cov_tuple(Q))
        gx, gP = ekf.predict(pose, P, unicycle_step, unicycle_jacobian_x, Q, args=((v, omega), dt))
        assert_belief_equal(kx, kP, gx, gP)
        assert_exactly_symmetric(kP)
        assert all(type(a) is float for a in (*kx, *kP))


@pytest.mark.parametrize("pair", [False, True])
def test_encoder_predict_equals_encoder_process_noise_plus_generic_predict(rng, poses, pair):
    r, b = 0.05, 0.3
    for pose in poses:
        P, Q0 = random_cov(rng), random_cov(rng, 1e-3, 1e-3)
        wl, wr, dt = rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(0.01, 0.3)
        if pair:
            var = (rng.uniform(0, 0.01), rng.uniform(0, 0.01))
            V = encoder_input_jacobian(pose, dt, r, b)
            Q = V @ np.diag(var) @ V.T + Q0
        else:
            sigma = rng.uniform(0, 0.1)
            var = sigma**2
            Q = encoder_process_noise(pose, dt, r, b, sigma) + Q0
        kx, kP = kernels.encoder_predict(tuple(pose), kernels.cov_tuple(P), wl, wr, dt, r, b, var,
                                         kernels.cov_tuple(Q0))
        u = encoder_to_body([wl, wr], r, b)
        gx, gP = ekf.predict(pose, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))
        assert_belief_equal(kx, kP, gx, gP)
        assert_exactly_symmetric(kP)


def test_encoder_noise_with_unequal_wheels_couples_position_and_heading():
    # hand-computed: theta = 0, one noisy wheel. V = [[g, g], [0, 0], [-h, h]], g = r dt/2, h = r dt/b
    r, b, dt = 0.05, 0.25, 0.1
    g, h = r * dt / 2, r * dt / b
    Z = (0.0,) * 9
    _, P = kernels.encoder_predict((0.0, 0.0, 0.0), Z, 0.0, 0.0, dt, r, b, (0.0, 4.0), Z)
    assert P[0] == pytest.approx(4.0 * g * g, rel=1e-14)
    assert P[2] == pytest.approx(4.0 * g * h, rel=1e-14)  # right wheel noise: forward and left turn together
    assert P[8] == pytest.approx(4.0 * h * h, rel=1e-14)
    assert P[4] == 0.0


# --------------------------------------------------------------------- GPS


def test_gps_update_equals_generic_update(rng, poses):
    R = np.array([[0.25, 0.03], [0.03, 0.2]])
    Rt = (0.25, 0.03, 0.2)
    for pose in poses:
        P = random_cov(rng)
        z = pose[:2] + rng.normal(0.0, 0.7, 2)
        res = kernels.gps_update(tuple(pose), kernels.cov_tuple(P), tuple(z), Rt)
        g = ekf.update(pose, P, z, gps_model, gps_jacobian, R)
        assert res.accepted and g.accepted and res.dof == g.dof == 2
        assert_belief_equal(res.x, res.P, g.x, g.P)
        assert res.nis == pytest.approx(g.nis, rel=1e-12, abs=1e-12)
        assert_exactly_symmetric(res.P)


@pytest.mark.parametrize("missing", [0, 1])
def test_gps_update_with_one_nan_axis_equals_the_reduced_update(rng, poses, missing):
    keep = 1 - missing
    r = (0.25, 0.0, 0.16)
    R = np.diag([0.25, 0.16])
    r_keep = R[keep, keep]
    for pose in poses[:200]:
        P = random_cov(rng)
        z = pose[:2] + rng.normal(0.0, 0.5, 2)
        z[missing] = NAN
        res = kernels.gps_update(tuple(pose), kernels.cov_tuple(P), tuple(z), r)
        g = ekf.update(pose, P, z, gps_model, gps_jacobian, R)
        # an independent reference: a 1-D update with h(x) = x[keep]
        one = ekf.update(pose, P, z[keep : keep + 1], lambda x: x[keep : keep + 1],
                         lambda x: np.eye(3)[keep : keep + 1], [[r_keep]])
        assert res.dof == g.dof == 1 and res.accepted
        assert_belief_equal(res.x, res.P, g.x, g.P)
        assert_belief_equal(res.x, res.P, one.x, one.P)
        assert res.nis == pytest.approx(one.nis, rel=1e-12)


def test_gps_update_with_no_finite_axis_keeps_the_prior(rng):
    x, P = (1.0, 2.0, 3.0), kernels.cov_tuple(random_cov(rng))
    res = kernels.gps_update(x, P, (NAN, math.inf), (0.25, 0.0, 0.25))
    assert res.x is x and res.P is P and not res.accepted and res.dof == 0 and math.isnan(res.nis)
    g = ekf.update(np.array(x), np.reshape(P, (3, 3)), [NAN, math.inf], gps_model, gps_jacobian,
                   np.eye(2) * 0.25)
    assert not g.accepted and g.dof == 0  # the generic path agrees (it reports nis 0.0)


@pytest.mark.parametrize("probability", [0.5, 0.9, 0.99])
def test_gps_gate_rejects_exactly_what_the_generic_gate_rejects(rng, poses, probability):
    gate2 = ekf.chi2_gate_threshold(probability, 2)
    gate1 = ekf.chi2_gate_threshold(probability, 1)
    R = np.eye(2) * 0.25
    n_rejected = 0
    for k, pose in enumerate(poses):
        P = random_cov(rng)
        z = pose[:2] + rng.normal(0.0, rng.choice([0.3, 3.0]), 2)
        if k % 3 == 0:
            z[k % 2] = NAN  # a 1-D fix, gated with one degree of freedom
        x, Pt = tuple(pose), kernels.cov_tuple(P)
        res = kernels.gps_update(x, Pt, tuple(z), (0.25, 0.0, 0.25), gate=gate2, gate1=gate1)
        g = ekf.update(pose, P, z, gps_model, gps_jacobian, R, gate_probability=probability)
        assert res.accepted == g.accepted and res.dof == g.dof
        assert res.nis == pytest.approx(g.nis, rel=1e-12, abs=1e-12)
        if not res.accepted:
            n_rejected += 1
            assert res.x is x and res.P is Pt  # the prior itself, unchanged
        else:
            assert_belief_equal(res.x, res.P, g.x, g.P)
    assert 10 < n_rejected < len(poses) - 10  # both branches exercised


# ------------------------------------------------------------------ update2


def test_update2_equals_generic_update_for_any_h(rng, poses):
    for pose in poses:
        P = random_cov(rng)
        H = rng.standard_normal((2, 3))
        A = rng.standard_normal((2, 2))
        R = A @ A.T + 0.1 * np.eye(2)
        y = rng.normal(0.0, 1.0, 2)
        res = kernels.update2(tuple(pose), kernels.cov_tuple(P), tuple(y), tuple(H.ravel()),
                              (R[0, 0], R[0, 1], R[1, 1]))
        g = ekf.update(pose, P, np.zeros(2), lambda x: np.zeros(2), lambda x, H=H: H, R,
                       residual=lambda z, zp, y=y: y)
        assert res.accepted and res.dof == 2
        assert_belief_equal(res.x, res.P, g.x, g.P)
        assert res.nis == pytest.approx(g.nis, rel=1e-11)
        assert_exactly_symmetric(res.P)


def test_update2_gate_and_nonfinite_residual():
    x, P = (0.0, 0.0, 0.0), kernels.cov_tuple(np.eye(3))
    H, R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0), (1.0, 0.0, 1.0)
    # S = 2 I, y = (2, 2): nis = 4, by hand
    assert kernels.update2(x, P, (2.0, 2.0), H, R, gate=4.0).accepted  # the threshold itself passes
    res = kernels.update2(x, P, (2.0, 2.0), H, R, gate=3.99)
    assert not res.accepted and res.x is x and res.P is P and res.nis == pytest.approx(4.0)
    res = kernels.update2(x, P, (NAN, 1.0), H, R)
    assert not res.accepted and res.x is x and res.dof == 0 and math.isnan(res.nis)


# ------------------------------------------------------------------- camera


def camera_generic(pose, P, z, leader, R_pair, leader_P=None, gate_probability=None):
    R = np.diag(R_pair)
    if leader_P is not None:
        R = camera_effective_noise(pose, leader, R, leader_P)
    return ekf.update(pose, P, z, camera_model, camera_jacobian, R, args=(leader,),
                      residual=camera_residual, gate_probability=gate_probability)


@pytest.mark.parametrize("with_leader_P", [False, True])
def test_camera_update_equals_generic_update(rng, poses, leaders, with_leader_P):
    R_pair = (0.05**2, np.radians(1.0) ** 2)
    leaders = leaders.copy()
    # a fifth of the leaders straight behind: the bearing sits on the +/-pi cut
    k = len(poses) // 5
    behind = poses[-k:, 2] + np.pi + rng.uniform(-1e-3, 1e-3, k)
    leaders[-k:] = poses[-k:, :2] + 3.0 * np.column_stack([np.cos(behind), np.sin(behind)])
    crossed = 0
    for pose, leader in zip(poses, leaders, strict=True):
        P = random_cov(rng, 0.3, 0.05)
        z_true = camera_model(pose, leader)
        z = np.array([z_true[0] + rng.normal(0, 0.05), wrap_angle(z_true[1] + rng.normal(0, 0.02))])
        crossed += abs(z[1] - z_true[1]) > np.pi
        A = rng.standard_normal((2, 2))
        PL = A @ A.T * 0.05 if with_leader_P else None
        lp = (PL[0, 0], PL[0, 1], PL[1, 1]) if with_leader_P else None
        res = kernels.camera_update(tuple(pose), kernels.cov_tuple(P), tuple(z), tuple(leader), R_pair, lp)
        g = camera_generic(pose, P, z, leader, R_pair, PL)
        assert res.accepted and g.accepted and res.dof == 2
        assert_belief_equal(res.x, res.P, g.x, g.P)
        assert res.nis == pytest.approx(g.nis, rel=1e-10, abs=1e-12)
        assert res.nis < 50.0  # the wrapped residual: no 2 pi innovation
    assert crossed >= 5  # the residual really crossed the cut


def test_camera_gate_equals_generic_gate(rng, poses, leaders):
    R_pair = (0.05**2, np.radians(1.0) ** 2)
    gate = ekf.chi2_gate_threshold(0.95, 2)
    outcomes = set()
    for pose, leader in zip(poses, leaders, strict=True):
        P = random_cov(rng, 0.1, 0.02)
        z = camera_model(pose, leader) + rng.normal(0, [0.3, 0.1])
        x, Pt = tuple(pose), kernels.cov_tuple(P)
        res = kernels.camera_update(x, Pt, tuple(z), tuple(leader), R_pair, gate=gate)
        g = camera_generic(pose, P, z, leader, R_pair, gate_probability=0.95)
        assert res.accepted == g.accepted
        assert res.nis == pytest.approx(g.nis, rel=1e-10)
        outcomes.add(res.accepted)
        if not res.accepted:
            assert res.x is x and res.P is Pt
    assert outcomes == {True, False}


@pytest.mark.parametrize("offset", [0.0, 1e-10])
def test_camera_update_skips_a_degenerate_geometry(rng, offset):
    x, P = (10.0, 20.0, 0.3), kernels.cov_tuple(random_cov(rng))
    leader = (10.0 + offset, 20.0)
    res = kernels.camera_update(x, P, (1.0, 0.2), leader, (0.01, 0.001))
    assert res.x is x and res.P is P and not res.accepted and res.dof == 0 and math.isnan(res.nis)
    if offset == 0.0:  # the generic path also keeps the prior (H is not finite there)
        g = camera_generic(np.array(x), np.reshape(P, (3, 3)), [1.0, 0.2], np.array(leader), (0.01, 0.001))
        assert not g.accepted


def test_camera_update_skips_a_nonfinite_reading(rng):
    x, P = (10.0, 20.0, 0.3), kernels.cov_tuple(random_cov(rng))
    for z in [(NAN, 0.1), (2.0, NAN), (math.inf, 0.0)]:
        res = kernels.camera_update(x, P, z, (12.0, 21.0), (0.01, 0.001))
        assert res.x is x and not res.accepted and res.dof == 0


# ----------------------------------------------------- long run, filterpy


def test_a_long_run_keeps_P_symmetric_positive_definite(rng):
    """1e4 steps of encoders, GPS with outages and outliers, camera to a moving leader."""
    n, r, b, dt = 10_000, 0.05, 0.3, 0.1
    k = np.arange(n)
    wheels = np.column_stack([10.0 + 3.0 * np.sin(k / 300), 10.0 + 3.0 * np.cos(k / 170)])
    truth = np.empty((n, 3))
    pose = np.array([25.0, 25.0, 0.0])
    for i in range(n):
        pose = truth[i] = unicycle_step(pose, encoder_to_body(wheels[i], r, b), dt)
    enc = wheels + rng.normal(0, 0.05, (n, 2))
    gps = truth[:, :2] + rng.normal(0, 0.5, (n, 2))
    gps[::970] += 20.0  # outliers for the gate
    gps[::70, 1] = NAN  # fixes with one axis missing
    leaders = truth[:, :2] + 2.0 * np.column_stack([np.cos(truth[:, 2] + 0.3), np.sin(truth[:, 2] + 0.3)])
    cam = camera_model(truth, leaders) + rng.normal(0, [0.05, 0.02], (n, 2))
    enc, gps, leaders, cam = enc.tolist(), gps.tolist(), leaders.tolist(), cam.tolist()

    x, P = (25.0, 25.0, 0.0), kernels.cov_tuple(np.diag([0.25, 0.25, 0.01]))
    Q0 = kernels.cov_tuple(np.diag([1e-6, 1e-6, 1e-7]))
    gate2, gate1 = ekf.chi2_gate_threshold(0.99, 2), ekf.chi2_gate_threshold(0.99, 1)
    n_gps = n_cam = 0
    for i in range(n):
        x, P = kernels.encoder_predict(x, P, *enc[i], dt, r, b, 0.05**2, Q0)
        if i % 10 == 0 and (i // 500) % 4 != 3:  # GPS at 1 Hz, with long outages
            res = kernels.gps_update(x, P, gps[i], (0.25, 0.0, 0.25), gate=gate2, gate1=gate1)
            x, P = res.x, res.P
            n_gps += res.accepted
        res = kernels.camera_update(x, P, cam[i], leaders[i], (0.05**2, 0.02**2), (0.01, 0.0, 0.01))
        x, P = res.x, res.P
        n_cam += res.accepted
        assert P[1] == P[3] and P[2] == P[6] and P[5] == P[7] and all(map(math.isfinite, P))
        if i % 10 == 0:
            np.linalg.cholesky(np.reshape(P, (3, 3)))  # raises if not positive definite
    np.linalg.cholesky(np.reshape(P, (3, 3)))
    assert n_gps > 500 and n_cam > 9_000
    assert np.hypot(*(np.array(x[:2]) - truth[-1, :2])) < 2.0  # and it still tracks the truth


class _UnicycleEKF(ExtendedKalmanFilter):
    def __init__(self, u, dt):
        super().__init__(dim_x=3, dim_z=2)
        self.u, self.dt = u, dt

    def predict_x(self, u=0):
        self.x = unicycle_step(self.x, self.u, self.dt)


def test_kernels_equal_filterpy_ekf_over_a_few_steps(rng):
    u, dt = np.array([1.0, 0.2]), 0.1
    Q = np.diag([1e-4, 1e-4, 1e-5])
    R_gps, R_cam = np.eye(2) * 0.25, np.diag([0.05**2, 0.01**2])
    x0, P0 = np.array([20.0, 10.0, 2.9]), np.diag([0.25, 0.25, 0.04])
    f = _UnicycleEKF(u, dt)
    f.x, f.P, f.Q = x0.copy(), P0.copy(), Q.copy()
    x, P, Qt = tuple(x0), kernels.cov_tuple(P0), kernels.cov_tuple(Q)
    truth = x0.copy()
    for k in range(30):
        truth = unicycle_step(truth, u, dt)
        f.F = unicycle_jacobian_x(f.x, u, dt)
        f.predict()
        x, P = kernels.unicycle_predict(x, P, u[0], u[1], dt, Qt)
        if k % 2 == 0:
            z = truth[:2] + rng.normal(0, 0.5, 2)
            f.update(z, gps_jacobian, gps_model, R=R_gps)
            x, P = kernels.gps_update(x, P, tuple(z), (0.25, 0.0, 0.25))[:2]
        else:
            leader = truth[:2] + np.array([1.5, -2.0])
            z = camera_model(truth, leader) + rng.normal(0, [0.05, 0.01])
            f.update(z, camera_jacobian, camera_model, R=R_cam, args=(leader,), hx_args=(leader,),
                     residual=camera_residual)
            f.x[2] = wrap_angle(f.x[2])
            x, P = kernels.camera_update(x, P, tuple(z), tuple(leader), (0.05**2, 0.01**2))[:2]
        np.testing.assert_allclose(np.reshape(P, (3, 3)), f.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x[:2], f.x[:2], rtol=0, atol=1e-11)
        assert abs(angle_diff(x[2], f.x[2])) < 1e-12


# ------------------------------------------------------- inputs and helpers


def test_conversions_check_and_give_python_floats():
    P = np.array([[0.3, 0.1, 0.0], [0.1, 0.2, 0.01], [0.0, 0.01, 0.05]])
    t = kernels.cov_tuple(P)
    assert t == tuple(P.ravel()) and all(type(v) is float for v in t)
    x = kernels.pose_tuple(np.array([1.0, 2.0, 3.0]))
    assert x == (1.0, 2.0, 3.0) and all(type(v) is float for v in x)
    with pytest.raises(ValueError, match="P must be symmetric"):
        kernels.cov_tuple([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="P must be 3x3"):
        kernels.cov_tuple(np.eye(2))
    with pytest.raises(ValueError, match="x must"):
        kernels.pose_tuple([1.0, 2.0])
    with pytest.raises(ValueError, match="x must be finite"):
        kernels.pose_tuple([1.0, NAN, 0.0])


def test_numpy_inputs_give_python_floats_out():
    """A numpy scalar must not leak into the tuples (it would make every later step slower)."""
    x, P = np.array([1.0, 2.0, 0.5]), np.eye(3).ravel() * 0.1
    outs = [
        kernels.unicycle_predict(x, P, np.float64(1.0), np.float64(0.1), np.float64(0.1), P),
        kernels.encoder_predict(x, P, np.float64(10.0), np.float64(11.0), 0.1, 0.05, 0.3,
                                np.array([1e-3, 2e-3]), P),
        kernels.gps_update(x, P, np.array([1.1, 2.1]), np.array([0.25, 0.0, 0.25]))[:2],
        kernels.gps_update(x, P, np.array([1.1, NAN]), np.array([0.25, 0.0, 0.25]))[:2],
        kernels.camera_update(x, P, np.array([2.0, 0.3]), np.array([3.0, 2.5]), np.array([0.01, 0.001]),
                              np.array([0.1, 0.0, 0.1]))[:2],
        kernels.update2(x, P, np.array([0.1, 0.1]), np.array([1.0, 0, 0, 0, 1, 0]),
                        np.array([1.0, 0, 1]))[:2],
    ]
    for xo, Po in outs:
        assert all(type(v) is float for v in (*xo, *Po))


X, P1, Q1 = (1.0, 2.0, 0.5), kernels.cov_tuple(np.eye(3)), kernels.cov_tuple(np.eye(3) * 1e-4)
RG = (0.25, 0.0, 0.25)
PRED = kernels.unicycle_predict
ENC = functools.partial(kernels.encoder_predict, X, P1)  # (omega_l, omega_r, dt, r, b, var, Q0)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: PRED(X, P1, 1.0, 0.0, 0.0, Q1), "dt must be > 0"),
        (lambda: PRED(X, P1, NAN, 0.0, 0.1, Q1), "v must be finite"),
        (lambda: PRED(X, P1, 1.0, "fast", 0.1, Q1), "omega must be a number"),
        (lambda: PRED((1.0, 2.0), P1, 1.0, 0.0, 0.1, Q1), "x must hold 3"),
        (lambda: PRED(X, P1[:6], 1.0, 0.0, 0.1, Q1), "P must hold 9"),
        (lambda: PRED((1.0, 2.0, math.inf), P1, 1.0, 0.0, 0.1, Q1), r"x\[2\] must be finite"),
        (lambda: PRED(X, (NAN,) * 9, 1.0, 0.0, 0.1, Q1), r"P\[0\] must be finite"),
        (lambda: PRED(X, P1, 1.0, 0.0, 0.1, (math.inf,) * 9), r"Q\[0\] must be finite"),
        (lambda: ENC(1.0, 1.0, 0.1, 0.0, 0.3, 0.01, Q1), "wheel_radius must be > 0"),
        (lambda: ENC(1.0, 1.0, 0.1, 0.05, -1, 0.01, Q1), "wheel_base must be > 0"),
        (lambda: ENC(1.0, 1.0, 0.1, 0.05, 0.3, -0.01, Q1), "encoder_var must be"),
        (lambda: ENC(1.0, 1.0, 0.1, 0.05, 0.3, (1, 2, 3), Q1), "encoder_var must be"),
        (lambda: ENC(NAN, 1.0, 0.1, 0.05, 0.3, 0.01, Q1), "omega_l must be finite"),
        (lambda: ENC(1.0, 1.0, 0.0, 0.05, 0.3, 0.01, Q1), "dt must be > 0"),
        (lambda: kernels.gps_update(X, P1, (1.0, 2.0), (0.25, 0.3, 0.25)), "R must be finite and positive"),
        (lambda: kernels.gps_update(X, P1, (1.0, 2.0), (NAN, 0.0, 0.25)), "R must be finite and positive"),
        (lambda: kernels.gps_update(X, P1, (1.0, 2.0), RG, gate=NAN), "gate must be"),
        (lambda: kernels.gps_update(X, P1, (1.0, NAN), RG, gate1=-1.0), "gate1 must be"),
        (lambda: kernels.gps_update(X, P1, (1.0, 2.0, 3.0), RG), "z must hold 2"),
        (lambda: kernels.gps_update(X, P1, ("a", 2.0), RG), r"z\[0\] must be a number"),
        (lambda: kernels.gps_update((NAN, 0.0, 0.0), P1, (1.0, 2.0), RG), r"x\[0\] must be finite"),
        (lambda: kernels.gps_update(X, (NAN,) * 9, (1.0, 2.0), RG), r"P\[0\] must be finite"),
        (lambda: kernels.gps_update(X, (NAN,) * 9, (NAN, NAN), RG), r"P\[0\] must be finite"),
        (lambda: kernels.update2(X, P1, (1.0, 2.0), (1.0,) * 5, RG), "H must hold 6"),
        (lambda: kernels.camera_update(X, P1, (1.0, 0.1), (3.0, 3.0), (0.0, 0.1)), "R must be two"),
        (lambda: kernels.camera_update(X, P1, (1.0, 0.1), (3.0, 3.0), (0.1, 0.1, 0.1)), "R must be the pair"),
        (lambda: kernels.camera_update(X, P1, (1.0, 0.1), (3.0, 3.0), (0.1, 0.1), (1.0, 2.0, 1.0)),
         "predecessor_P must be"),
        (lambda: kernels.camera_update(X, P1, (1.0, 0.1), (3.0, 3.0), (0.1, 0.1), (NAN, 0.0, 1.0)),
         "predecessor_P must be"),
        (lambda: kernels.camera_update(X, P1, (1.0, 0.1), (3.0,), (0.1, 0.1)), "predecessor_xy must hold 2"),
    ],
)
def test_bad_input_raises_a_value_error_naming_the_field(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_wrap_angle_on_floats_is_the_textbook_wrap_bit_for_bit(rng):
    """The engine's one-angle wrap against the textbook's, across the cut, huge angles and the edges."""
    pi = math.pi
    edges = [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, math.nextafter(pi, 0.0),
             math.nextafter(-pi, 0.0), math.nextafter(-pi, -4.0), -1e-17, 1e-17, 1e6, -1e6, 1e300, -1e300]
    angles = edges + (rng.standard_normal(2000) * 10.0 ** rng.integers(-3, 8, 2000)).tolist()
    array = wrap_angle(np.array(angles))
    for a, b in zip(angles, array.tolist(), strict=True):
        one = kernels.wrap_angle(a)
        assert type(one) is float and one == b == wrap_angle(a), a
        assert -pi <= one < pi
    for bad in (math.nan, math.inf, -math.inf):
        assert math.isnan(kernels.wrap_angle(bad)) and math.isnan(wrap_angle(bad))
