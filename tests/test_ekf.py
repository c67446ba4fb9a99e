"""EKF predict/update against filterpy and against the algebra they must satisfy."""

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter

from lfteach import ekf, errata
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_jacobian,
    camera_model,
    camera_residual,
    gps_jacobian,
    gps_model,
    noise_covariance,
)


def random_spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T + n * np.eye(n)) / n


def linear(H):
    return (lambda x: x @ H.T), (lambda x: np.broadcast_to(H, x.shape[:-1] + H.shape))


@pytest.mark.parametrize("n,m", [(3, 2), (5, 2), (4, 3), (3, 1)])
def test_linear_update_equals_filterpy_kalman_filter(rng, n, m):
    for _ in range(20):
        x = rng.standard_normal(n)
        P = random_spd(rng, n)
        H = rng.standard_normal((m, n))
        R = random_spd(rng, m, 0.3)
        z = rng.standard_normal(m)
        kf = KalmanFilter(dim_x=n, dim_z=m)
        kf.x, kf.P, kf.H, kf.R = x.copy(), P.copy(), H.copy(), R.copy()
        kf.update(z)
        h, Hj = linear(H)
        res = ekf.update(x, P, z, h, Hj, R, angular_states=())
        np.testing.assert_allclose(res.x, kf.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.P, kf.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.K, kf.K, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.S, kf.S, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.y, kf.y, rtol=0, atol=1e-12)
        assert res.nis == pytest.approx(float(kf.y @ np.linalg.solve(kf.S, kf.y)), abs=1e-10)


def test_linear_predict_equals_filterpy_kalman_filter(rng):
    for _ in range(20):
        n = 4
        x, P, Q = rng.standard_normal(n), random_spd(rng, n), random_spd(rng, n, 0.1)
        F = rng.standard_normal((n, n))
        kf = KalmanFilter(dim_x=n, dim_z=1)
        kf.x, kf.P, kf.F, kf.Q = x.copy(), P.copy(), F.copy(), Q.copy()
        kf.predict()
        belief = ekf.predict(x, P, lambda x, F: x @ F.T, lambda x, F: F, Q, args=(F,))
        np.testing.assert_allclose(belief.x, kf.x, atol=1e-12)
        np.testing.assert_allclose(belief.P, kf.P, atol=1e-12)


class _UnicycleEKF(ExtendedKalmanFilter):
    """filterpy's EKF predicts linearly (F @ x); give it the nonlinear Eq. (2)."""

    def __init__(self, u, dt):
        super().__init__(dim_x=3, dim_z=2)
        self.u, self.dt = u, dt

    def predict_x(self, u=0):
        self.x = unicycle_step(self.x, self.u, self.dt)


def test_nonlinear_predict_and_camera_update_equal_filterpy_ekf(rng):
    dt = 0.1
    R = noise_covariance(0.05, np.radians(1.0))
    for _ in range(50):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-2.5, 2.5)])
        P = random_spd(rng, 3, 0.2)
        Q = random_spd(rng, 3, 0.01)
        u = np.array([rng.uniform(0.2, 1.5), rng.uniform(-0.5, 0.5)])
        lxy = x[:2] + rng.uniform(2, 5) * np.array([np.cos(x[2] + 0.4), np.sin(x[2] + 0.4)])
        z = camera_model(unicycle_step(x, u, dt), lxy) + rng.standard_normal(2) * [0.05, 0.02]

        ref = _UnicycleEKF(u, dt)
        ref.x, ref.P, ref.Q, ref.R = x.copy(), P.copy(), Q.copy(), R.copy()
        ref.F = unicycle_jacobian_x(x, u, dt)
        ref.predict()
        ref.update(z, camera_jacobian, camera_model, args=(lxy,), hx_args=(lxy,),
                   residual=camera_residual)

        xp, Pp = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))
        res = ekf.update(xp, Pp, z, camera_model, camera_jacobian, R, args=(lxy,),
                         residual=camera_residual)
        np.testing.assert_allclose(res.x, ref.x, atol=1e-12)
        np.testing.assert_allclose(res.P, ref.P, atol=1e-12)
        np.testing.assert_allclose(res.S, ref.S, atol=1e-12)


def test_batch_equals_samples_one_at_a_time(rng):
    """A batch through predict and update gives each sample's own numbers exactly."""
    B, dt = 64, 0.1
    xs = np.column_stack([rng.uniform(0, 50, (B, 2)), rng.uniform(-np.pi, np.pi, B)])
    Ps = np.stack([random_spd(rng, 3, 0.3) for _ in range(B)])
    us = np.column_stack([rng.uniform(0, 1.5, B), rng.uniform(-0.5, 0.5, B)])
    Q = np.diag([1e-3, 1e-3, 1e-4])
    R = noise_covariance(0.5, 0.5)
    zs = xs[:, :2] + rng.standard_normal((B, 2))
    zs[::7, 0] = np.nan      # some samples lack an axis
    zs[::11] = np.nan        # some have no fix at all
    zs[5] += 30.0            # one outlier for the gate
    xb, Pb = ekf.predict(xs, Ps, unicycle_step, unicycle_jacobian_x, Q, args=(us, dt))
    rb = ekf.update(xb, Pb, zs, gps_model, gps_jacobian, R, gate_probability=0.99)
    assert not rb.accepted[5]
    for k in range(B):
        x1, P1 = ekf.predict(xs[k], Ps[k], unicycle_step, unicycle_jacobian_x, Q, args=(us[k], dt))
        np.testing.assert_array_equal(xb[k], x1)
        np.testing.assert_array_equal(Pb[k], P1)
        r1 = ekf.update(x1, P1, zs[k], gps_model, gps_jacobian, R, gate_probability=0.99)
        np.testing.assert_allclose(rb.x[k], r1.x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(rb.P[k], r1.P, rtol=0, atol=1e-14)
        assert rb.accepted[k] == r1.accepted
        assert rb.dof[k] == r1.dof
        assert rb.nis[k] == pytest.approx(r1.nis, abs=1e-12)


def test_nan_component_is_dropped_and_the_rest_fused(rng):
    """Case 5: one GPS axis NaN equals an update with the y axis alone; no NaN enters x."""
    for _ in range(20):
        x, P = rng.standard_normal(3), random_spd(rng, 3)
        R = random_spd(rng, 2, 0.5)
        z = np.array([np.nan, rng.standard_normal()])
        res = ekf.update(x, P, z, gps_model, gps_jacobian, R)
        H1 = np.array([[0.0, 1.0, 0.0]])
        h1, Hj1 = linear(H1)
        ref = ekf.update(x, P, z[1:], h1, Hj1, R[1:, 1:])
        np.testing.assert_allclose(res.x, ref.x, atol=1e-13)
        np.testing.assert_allclose(res.P, ref.P, atol=1e-13)
        assert res.nis == pytest.approx(ref.nis, abs=1e-12)
        assert res.dof == 1 and res.accepted
        assert np.isfinite(res.x).all()


def test_filterpy_lets_a_nan_measurement_into_the_state():
    """Why the drop matters: the reference filter's state becomes NaN."""
    kf = KalmanFilter(dim_x=3, dim_z=2)
    kf.x, kf.P, kf.H, kf.R = np.zeros(3), np.eye(3), gps_jacobian(np.zeros(3)), np.eye(2)
    kf.update(np.array([np.nan, 1.0]))
    assert np.isnan(kf.x).any()
    res = ekf.update(np.zeros(3), np.eye(3), [np.nan, 1.0], gps_model, gps_jacobian, np.eye(2))
    assert np.isfinite(res.x).all() and np.isfinite(res.P).all()


@pytest.mark.parametrize("bad", [[np.nan, np.nan], [np.inf, 1.0], [-np.inf, np.inf]])
def test_non_finite_fix_is_never_fused(bad):
    """Case 10: inf/NaN components never reach the state."""
    x, P = np.array([5.0, 5.0, 0.3]), np.eye(3)
    res = ekf.update(x, P, bad, gps_model, gps_jacobian, np.eye(2) * 0.25)
    assert np.isfinite(res.x).all()
    finite = np.isfinite(bad)
    np.testing.assert_array_equal(res.x[:2][~finite], x[:2][~finite]) if finite.any() else None
    if not finite.any():
        assert not res.accepted
        np.testing.assert_array_equal(res.x, x)
        np.testing.assert_array_equal(res.P, P)


def test_gate_rejects_a_20m_jump_and_accepts_normal_fixes(rng):
    """Case 9: a +20 m GPS jump is rejected by a 99% gate; the estimate moves < 0.1 m."""
    x, P = np.array([10.0, 10.0, 0.0]), np.diag([0.1, 0.1, 0.01])
    R = noise_covariance(0.5, 0.5)
    res = ekf.update(x, P, [30.0, 10.0], gps_model, gps_jacobian, R, gate_probability=0.99)
    assert not res.accepted and res.nis > 9.21
    assert np.linalg.norm(res.x[:2] - x[:2]) < 0.1
    # consistent fixes pass the gate about 99% of the time
    S = P[:2, :2] + R
    zs = x[:2] + rng.multivariate_normal(np.zeros(2), S, size=4000)
    res = ekf.update(np.broadcast_to(x, (4000, 3)), np.broadcast_to(P, (4000, 3, 3)), zs,
                     gps_model, gps_jacobian, R, gate_probability=0.99)
    assert 0.985 < res.accepted.mean() < 0.995


def test_nis_is_chi_square_for_consistent_measurements(rng):
    from scipy.stats import chi2

    x, P = np.array([10.0, 10.0, 0.0]), np.diag([0.3, 0.2, 0.01])
    R = noise_covariance(0.5, 0.5)
    n = 20000
    zs = x[:2] + rng.multivariate_normal(np.zeros(2), P[:2, :2] + R, size=n)
    res = ekf.update(np.broadcast_to(x, (n, 3)), np.broadcast_to(P, (n, 3, 3)), zs,
                     gps_model, gps_jacobian, R)
    assert abs(res.nis.mean() - 2.0) < 4 * np.sqrt(4.0 / n)   # var of chi2(2) is 4
    assert abs(np.mean(res.nis > chi2.ppf(0.95, 2)) - 0.05) < 0.01


def test_stacked_and_sequential_fusion_agree(rng):
    """Case 20: two independent fixes fused at once or one after the other agree."""
    for _ in range(20):
        x, P = rng.standard_normal(3), random_spd(rng, 3)
        R1, R2 = random_spd(rng, 2, 0.4), random_spd(rng, 2, 0.6)
        z1, z2 = rng.standard_normal(2), rng.standard_normal(2)
        H2 = np.vstack([gps_jacobian(x), gps_jacobian(x)])
        R = np.block([[R1, np.zeros((2, 2))], [np.zeros((2, 2)), R2]])
        h, Hj = linear(H2)
        stacked = ekf.update(x, P, np.concatenate([z1, z2]), h, Hj, R, angular_states=())
        a = ekf.update(x, P, z1, gps_model, gps_jacobian, R1, angular_states=())
        b = ekf.update(a.x, a.P, z2, gps_model, gps_jacobian, R2, angular_states=())
        np.testing.assert_allclose(stacked.x, b.x, atol=1e-12)
        np.testing.assert_allclose(stacked.P, b.P, atol=1e-12)


def test_joseph_form_matches_monte_carlo_for_a_non_optimal_gain(rng):
    """Case 19: with a non-optimal gain Joseph is right and Eq. (13) as printed is not."""
    P = np.array([[1.0, 0.3], [0.3, 0.5]])
    H = np.array([[1.0, 0.0]])
    R = np.array([[0.2]])
    K = 0.5 * P @ H.T @ np.linalg.inv(H @ P @ H.T + R)      # half the optimal gain
    n = 200_000
    x_true = rng.multivariate_normal(np.zeros(2), P, size=n)    # prior mean 0
    z = x_true @ H.T + rng.normal(0.0, np.sqrt(R[0, 0]), (n, 1))
    x_post = (K @ z.T).T                                       # 0 + K (z - H 0)
    mc = np.cov((x_true - x_post).T)
    joseph = ekf.joseph_update(P, K, H, R)
    short = errata.paper_covariance_update(P, K, H)
    np.testing.assert_allclose(joseph, mc, atol=0.01)
    assert abs(short[0, 0] - mc[0, 0]) > 0.1
    # and with the optimal gain the two forms agree
    K_opt = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    np.testing.assert_allclose(ekf.joseph_update(P, K_opt, H, R),
                               errata.paper_covariance_update(P, K_opt, H), atol=1e-12)


def test_bearing_residual_across_pi_moves_heading_a_little():
    """Case 2: predicted pi - 0.01, measured -pi + 0.01: residual +0.02, small correction."""
    x = np.array([0.0, 0.0, 0.0])
    lxy = 3.0 * np.array([np.cos(np.pi - 0.01), np.sin(np.pi - 0.01)])  # behind, slightly left
    P = np.diag([0.01, 0.01, 0.05])
    z = np.array([3.0, -np.pi + 0.01])
    R = noise_covariance(0.05, np.radians(1.0))
    res = ekf.update(x, P, z, camera_model, camera_jacobian, R, args=(lxy,),
                     residual=camera_residual)
    assert res.y[1] == pytest.approx(0.02, abs=1e-9)
    assert abs(res.x[2] - x[2]) < 0.05
    unwrapped = errata.paper_bearing_residual(z, camera_model(x, lxy))
    assert abs(unwrapped[1]) > 6.0


def test_heading_is_wrapped_after_an_update():
    x = np.array([0.0, 0.0, np.pi - 0.001])
    lxy = np.array([3.0, 0.0])
    z = camera_model(np.array([0.0, 0.0, -np.pi + 0.05]), lxy)  # the truth is across the cut
    res = ekf.update(x, np.eye(3), z, camera_model, camera_jacobian, np.eye(2) * 1e-4,
                     args=(lxy,), residual=camera_residual)
    assert -np.pi <= res.x[2] < np.pi


def test_degenerate_camera_geometry_is_rejected_without_nan():
    """Leader exactly at the follower: H holds 1/0; the update is refused, the prior kept."""
    x, P = np.array([1.0, 1.0, 0.0]), np.eye(3)
    with np.errstate(all="ignore"):
        res = ekf.update(x, P, [0.5, 0.1], camera_model, camera_jacobian, np.eye(2) * 0.01,
                         args=(x[:2],), residual=camera_residual)
    assert not res.accepted
    np.testing.assert_array_equal(res.x, x)
    np.testing.assert_array_equal(res.P, P)


def test_update_keeps_P_symmetric_positive_definite(rng):
    """Case 18: a 1e5-step run stays symmetric to 1e-12 and Cholesky-factorable."""
    dt, v, w = 0.1, 1.0, 0.1       # a 10 m circle
    x_true = np.array([25.0, 15.0, 0.0])
    x, P = x_true.copy(), np.diag([0.25, 0.25, 0.01])
    Q = np.diag([1e-4, 1e-4, 1e-5])
    R = noise_covariance(0.5, 0.5)
    u = np.array([v, w])
    worst = 0.0
    for k in range(100_000):
        x_true = unicycle_step(x_true, u, dt)
        assert -np.pi <= x_true[2] < np.pi       # case 3: heading always wrapped
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))
        if k % 10 == 0:
            z = x_true[:2] + 0.5 * rng.standard_normal(2)
            x, P = ekf.update(x, P, z, gps_model, gps_jacobian, R)[:2]
        if k % 997 == 0:
            worst = max(worst, np.abs(P - P.T).max() / np.abs(P).max())
            np.linalg.cholesky(P)
    assert worst <= 1e-12
    assert np.isfinite(x).all() and np.isfinite(P).all()
    np.linalg.cholesky(P)
    assert np.linalg.norm(x[:2] - x_true[:2]) < 2.0


def test_chi2_gate_threshold_matches_scipy():
    from scipy.stats import chi2

    for p in (0.9, 0.95, 0.99):
        for dof in (1, 2, 3):
            assert ekf.chi2_gate_threshold(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-12)
    d2, ok = ekf.mahalanobis_gate([1.0, 1.0], np.eye(2))
    assert d2 == pytest.approx(2.0) and ok


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(R=np.eye(3)), "R must be 2x2"),
        (dict(R=np.full((2, 2), np.nan)), "R must be finite"),
        (dict(x=[np.nan, 0.0, 0.0]), "prior x and P must be finite"),
        (dict(gate_probability=1.5), "gate_probability"),
    ],
)
def test_update_bad_input_names_the_field(kwargs, match):
    args = dict(x=np.zeros(3), P=np.eye(3), z=[1.0, 1.0], h=gps_model, H_jacobian=gps_jacobian,
                R=np.eye(2))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ekf.update(**args)


def test_predict_refuses_to_produce_nan():
    with pytest.raises(ValueError, match="not finite"):
        ekf.predict(np.zeros(3), np.eye(3), unicycle_step, unicycle_jacobian_x, np.eye(3),
                    args=([np.nan, 0.0], 0.1))
    with pytest.raises(ValueError, match="prior"):
        ekf.predict(np.zeros(3), np.full((3, 3), np.inf), unicycle_step, unicycle_jacobian_x,
                    np.eye(3), args=([1.0, 0.0], 0.1))


def test_camera_batch_equals_samples_one_at_a_time(rng):
    """A batch of 3-state, 2-component updates gives each row's own numbers: range and bearing
    with a per-row R, bearings across +-pi, missing
    components, a gated outlier and a degenerate geometry, in a 2-D batch."""
    from lfteach.sensors import camera_jacobian, camera_model, camera_residual

    B = 48
    xs = np.column_stack([rng.uniform(0, 20, (B, 2)), rng.uniform(-np.pi, np.pi, B)])
    Ps = np.stack([random_spd(rng, 3, 0.3) for _ in range(B)])
    lead = xs[:, :2] + rng.uniform(-5, 5, (B, 2))
    lead[3] = xs[3, :2]                            # zero range: H holds 1/d, the update is refused
    Rs = np.stack([random_spd(rng, 2, 0.05) for _ in range(B)])
    zs = camera_model(xs, lead) + rng.normal(size=(B, 2)) * 0.05
    zs[::6, 1] = np.pi - 1e-3                      # bearings near the wrap
    zs[::9, 0] = np.nan
    zs[::13] = np.nan
    zs[7, 0] += 40.0                               # an outlier for the gate
    shape = (4, B // 4)
    rb = ekf.update(xs.reshape(*shape, 3), Ps.reshape(*shape, 3, 3), zs.reshape(*shape, 2), camera_model,
                    camera_jacobian, Rs.reshape(*shape, 2, 2), args=(lead.reshape(*shape, 2),),
                    residual=camera_residual, gate_probability=0.99)
    flat = {name: np.asarray(getattr(rb, name)).reshape(B, *np.shape(getattr(rb, name))[2:])
            for name in ("x", "P", "S", "K", "nis", "dof", "accepted")}
    assert not flat["accepted"][3] and not flat["accepted"][7]
    assert flat["accepted"].sum() > B // 2
    for k in range(B):
        if k == 3:       # one row alone: the degenerate geometry is refused there too
            continue
        r1 = ekf.update(xs[k], Ps[k], zs[k], camera_model, camera_jacobian, Rs[k], args=(lead[k],),
                        residual=camera_residual, gate_probability=0.99)
        assert flat["accepted"][k] == r1.accepted and flat["dof"][k] == r1.dof
        for name in ("x", "P", "S", "K"):
            np.testing.assert_allclose(flat[name][k], getattr(r1, name), rtol=1e-12, atol=1e-13,
                                       err_msg=f"row {k}: {name}")
        assert flat["nis"][k] == pytest.approx(r1.nis, rel=1e-12, abs=1e-13)
    np.testing.assert_array_equal(flat["P"], np.swapaxes(flat["P"], -1, -2))   # exactly symmetric
    np.testing.assert_array_equal(flat["x"][3], xs[3])


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("batch", [(), (5,)])   # one filter, and a batch with one singular S among them
def test_a_singular_S_raises_its_own_error_class_which_is_a_value_error(n, batch):
    P = np.diag([0.0, 0.0] + [1.0] * (n - 2))
    if batch:
        P = np.broadcast_to(np.eye(n), (*batch, n, n)).copy()
        P[2, :2, :2] = 0.0
    x, z = np.zeros((*batch, n)), np.full((*batch, 2), 0.1)
    H = np.eye(2, n)
    with pytest.raises(ekf.SingularInnovationError, match="singular") as info:
        ekf.update(x, P, z, lambda s: s[..., :2], lambda s: np.broadcast_to(H, (*batch, 2, n)),
                   np.zeros((2, 2)))
    assert isinstance(info.value, ValueError)


def test_one_filter_gets_python_numbers_and_a_batch_gets_arrays(rng):
    x, P = np.array([1.0, 2.0, 0.3]), random_spd(rng, 3)
    for z in ([1.5, 2.5], [np.nan, 2.5], [np.nan, np.nan], [40.0, 2.0]):
        r = ekf.update(x, P, z, gps_model, gps_jacobian, np.eye(2), gate_probability=0.99)
        assert type(r.nis) is float and type(r.dof) is int and type(r.accepted) is bool
        assert r.x.shape == (3,) and r.P.shape == (3, 3)
    rb = ekf.update(np.stack([x, x]), np.stack([P, P]), [[1.5, 2.5], [np.nan, np.nan]], gps_model,
                    gps_jacobian, np.eye(2))
    assert rb.nis.shape == rb.dof.shape == rb.accepted.shape == (2,)
    assert rb.accepted.tolist() == [True, False] and rb.dof.tolist() == [2, 0]
    assert type(ekf.consider_update(x, P, np.zeros((3, 2)), [1.5, 2.5], gps_model, gps_jacobian,
                                    lambda s: np.zeros((2, 2)), np.eye(2), np.eye(2)).update.nis) is float
