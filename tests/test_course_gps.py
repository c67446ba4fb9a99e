"""Notebook 04 (the GPS update): lessons.gps against independent references, and the exercise checks."""

import math

import numpy as np
import pytest
from exercise_cases import named_on_every_case
from filterpy.kalman import ExtendedKalmanFilter

from lfteach.exercises import gps as ex
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.lessons import gps
from lfteach.sensors import encoder_to_body, gps_jacobian, gps_model, noise_covariance
from lfteach.testing import numerical_jacobian

R_W, B_W = 0.05, 0.30


# ----------------------------------------------------------------------------- the drive


def test_noise_free_drive_follows_the_commands_by_hand():
    d = gps.simulate_drive(3, duration=5.0, encoder_std=0.0, slip_std=(0.0, 0.0, 0.0), outage=None)
    x, y, th = gps.START_POSE
    for k in range(len(d.commands)):
        t = 0.1 * k
        v, w = 1.0, 0.25 * math.sin(2 * math.pi * t / 20.0)
        assert d.commands[k] == pytest.approx([v, w], abs=1e-15)
        # Eq. (6) by hand: the wheel speeds of (v, omega)
        assert d.wheel_readings[k] == pytest.approx([(v - w * B_W / 2) / R_W, (v + w * B_W / 2) / R_W])
        x, y, th = x + v * math.cos(th) * 0.1, y + v * math.sin(th) * 0.1, th + w * 0.1
        np.testing.assert_allclose(d.truth[k + 1], [x, y, th], atol=1e-12)
    assert d.ts[0] == 0.0 and d.ts[-1] == pytest.approx(5.0)


def test_gps_fixes_have_the_stated_noise_and_the_outage_is_nan():
    d = gps.simulate_drive(11, duration=60.0, gps_std=0.8, outage=(20.0, 25.0))
    missing = np.isnan(d.fixes).any(axis=1)
    t_fix = d.ts[1:]
    np.testing.assert_array_equal(missing, (t_fix >= 20.0) & (t_fix < 25.0))
    err = d.fixes[~missing] - d.truth[1:][~missing, :2]
    assert abs(err.mean()) < 0.1
    assert err.std() == pytest.approx(0.8, rel=0.08)


def test_changing_gps_std_rescales_the_same_errors_and_nothing_else():
    a = gps.simulate_drive(5, duration=10.0, gps_std=0.5)
    b = gps.simulate_drive(5, duration=10.0, gps_std=2.0)
    np.testing.assert_array_equal(a.truth, b.truth)
    np.testing.assert_array_equal(a.wheel_readings, b.wheel_readings)
    np.testing.assert_allclose((a.fixes - a.truth[1:, :2]) / 0.5, (b.fixes - b.truth[1:, :2]) / 2.0,
                               atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"gps_std": 0.0}, "gps_std"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
     ({"duration": -1.0}, "duration"), ({"outage": (5.0, 2.0)}, "outage"),
     ({"slip_std": (0.1, 0.1)}, "slip_std"), ({"encoder_std": np.nan}, "encoder_std")],
)
def test_drive_rejects_bad_input_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        gps.simulate_drive(**kwargs)


# ---------------------------------------------------------------------------- the filter


def test_process_noise_is_the_scaled_encoder_term_plus_slip_by_hand():
    d = gps.simulate_drive(duration=1.0)
    x = np.array([3.0, 4.0, 0.7])
    c, s, dt = math.cos(0.7), math.sin(0.7), d.dt
    V = np.array([[R_W / 2 * c * dt] * 2, [R_W / 2 * s * dt] * 2, [-R_W / B_W * dt, R_W / B_W * dt]])
    expected = V @ V.T * 0.05**2 + np.diag(np.square(gps.SLIP_STD))
    np.testing.assert_allclose(gps.process_noise(d, x), expected, atol=1e-15)
    np.testing.assert_allclose(gps.process_noise(d, x, 3.0), 3.0 * expected, atol=1e-15)
    np.testing.assert_array_equal(gps.process_noise(d, x, 0.0), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^q_scale"):
        gps.process_noise(d, x, -1.0)


def test_position_rmse_by_hand():
    assert gps.position_rmse([[3.0, 4.0, 9.0], [0.0, 0.0, 9.0]], np.zeros((2, 3))) == pytest.approx(
        math.sqrt(12.5))
    assert gps.position_rmse([[1.0, 1.0], [np.nan, 0.0]], [[0.0, 0.0], [0.0, 0.0]]) == pytest.approx(
        math.sqrt(2.0))
    with pytest.raises(ValueError, match=r"^estimates"):
        gps.position_rmse([[np.nan, np.nan]], [[0.0, 0.0]])


class _UnicycleEKF(ExtendedKalmanFilter):
    def predict_x(self, u):
        self.x = unicycle_step(self.x, u, 0.1)


@pytest.mark.parametrize("q_scale", [0.1, 1.0, 30.0])
def test_run_equals_filterpy_step_by_step(q_scale):
    d = gps.simulate_drive(7, duration=30.0)
    run = gps.run_gps_ekf(d, q_scale)
    ref = _UnicycleEKF(dim_x=3, dim_z=2)
    ref.x = np.add(gps.START_POSE, gps.START_ERROR)
    ref.P = np.diag(gps.START_P)
    R = noise_covariance(0.5, 0.5)
    us = encoder_to_body(d.wheel_readings, R_W, B_W)
    for k, z in enumerate(d.fixes):
        ref.F = unicycle_jacobian_x(ref.x, us[k], 0.1)
        ref.Q = gps.process_noise(d, ref.x, q_scale)
        ref.predict(u=us[k])
        if np.isfinite(z).all():
            ref.update(z, gps_jacobian, gps_model, R=R)
        np.testing.assert_allclose(run.estimates[k + 1], ref.x, atol=1e-9)
        np.testing.assert_allclose(run.Ps[k + 1], ref.P, atol=1e-11)


def test_filter_beats_raw_gps_and_is_consistent_on_average():
    nees = []
    for seed in range(8):
        d = gps.simulate_drive(seed)
        run = gps.run_gps_ekf(d)
        assert run.rmse_filter_m < 0.5 * run.rmse_gps_m
        e = run.estimates - d.truth
        e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(run.Ps), e)[50:].mean())
    # chi-square with 3 dof has mean 3: the filter's P describes its own errors
    assert 2.0 < np.mean(nees) < 4.5


def test_covariance_grows_only_during_the_outage():
    d = gps.simulate_drive(2)
    run = gps.run_gps_ekf(d)
    gap = np.flatnonzero(np.isnan(d.fixes[:, 0])) + 1
    logdet = np.linalg.slogdet(run.Ps)[1]
    assert np.all(np.diff(logdet[np.r_[gap[0] - 1, gap]]) >= -1e-12)
    assert logdet[gap[-1] + 1] < logdet[gap[-1]]          # the first fix after it shrinks P


def test_batch_of_q_scales_equals_single_runs():
    d = gps.simulate_drive(9, duration=15.0)
    scales = [1e-2, 0.5, 1.0, 40.0]
    batch = gps.rmse_vs_q_scale(d, scales)
    for q, r in zip(scales, batch, strict=True):
        assert r == pytest.approx(gps.run_gps_ekf(d, q).rmse_filter_m, rel=1e-12)
    with pytest.raises(ValueError, match=r"^q_scales"):
        gps.rmse_vs_q_scale(d, [1.0, -2.0])
    with pytest.raises(ValueError, match=r"^q_scale"):
        gps.run_gps_ekf(d, np.nan)


def test_study_has_its_best_q_near_the_truth_and_worse_gps_hurts():
    s = gps.gps_study()
    assert s.q_scale == 1.0
    assert 0.1 <= s.q_scales[np.argmin(s.rmse_sweep)] <= 10.0
    np.testing.assert_allclose(np.log10(s.q_scales), np.linspace(-3, 3, 13))
    worse = gps.gps_study(gps_std=2.0, log10_q_scale=1.0)
    assert worse.q_scale == pytest.approx(10.0)
    assert worse.run.rmse_gps_m == pytest.approx(4 * s.run.rmse_gps_m)
    assert worse.run.rmse_filter_m > s.run.rmse_filter_m
    with pytest.raises(ValueError, match=r"^log10_q_scale"):
        gps.gps_study(log10_q_scale=np.inf)


# ------------------------------------------------------------------- erratum 5, Joseph form


def test_gain_study_joseph_matches_monte_carlo_and_short_form_only_at_the_optimum():
    g = gps.gain_study(np.linspace(0.0, 2.0, 9), n_samples=20000, seed=3)
    # Monte Carlo is the independent reference: within sampling error of the Joseph form
    np.testing.assert_allclose(g.monte_carlo, g.joseph, atol=0.03)
    P = gps.GAIN_STUDY_P
    np.testing.assert_allclose(g.joseph[0], P, atol=1e-15)     # c = 0: no update
    np.testing.assert_allclose(g.short[0], P, atol=1e-15)
    i1 = 4                                                     # c = 1
    np.testing.assert_allclose(g.short[i1], g.joseph[i1], atol=1e-12)
    traces = np.trace(g.joseph, axis1=1, axis2=2)
    assert np.argmin(traces) == i1                             # the optimal gain is optimal
    assert g.short[-1, 0, 0] < 0 < g.monte_carlo[-1, 0, 0]
    # the information form gives the optimal posterior independently
    H = gps_jacobian(np.zeros(3))
    info = np.linalg.inv(np.linalg.inv(P) + H.T @ H / 0.25)
    np.testing.assert_allclose(g.joseph[i1], info, atol=1e-12)


def test_gain_study_rejects_bad_input():
    with pytest.raises(ValueError, match=r"^factors"):
        gps.gain_study([np.nan])
    with pytest.raises(ValueError, match=r"^P"):
        gps.gain_study([1.0], P=-np.eye(3))
    with pytest.raises(ValueError, match=r"^n_samples"):
        gps.gain_study([1.0], n_samples=1)


def test_short_form_loses_a_precise_fix_in_single_precision():
    r = gps.short_form_roundoff()
    assert r.short.dtype == np.float32 and r.joseph.dtype == np.float32
    exact = np.diag(r.exact)[:2]
    np.testing.assert_allclose(exact, 1e-6, rtol=1e-4)
    np.testing.assert_allclose(np.diag(r.joseph)[:2], exact, rtol=1e-3)
    assert np.all(np.abs(np.diag(r.short)[:2] - exact) > 0.5 * exact)
    assert np.min(np.linalg.eigvalsh(r.joseph.astype(float))) > 0
    # in double precision both forms are fine for this case
    r64 = gps.short_form_roundoff(dtype="float64")
    np.testing.assert_allclose(np.diag(r64.short)[:2], exact, rtol=1e-6)
    with pytest.raises(ValueError, match=r"^dtype"):
        gps.short_form_roundoff(dtype="int32")
    with pytest.raises(ValueError, match=r"^fix_std"):
        gps.short_form_roundoff(fix_std=0.0)


# --------------------------------------------------------------------------- the exercises

H_GPS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_innovation_covariance_check():
    P, R = ex.P_EXERCISE, ex.R_EXERCISE
    right = P[:2, :2] + np.diag([0.25, 0.25])
    assert ex.check_innovation_covariance(right).ok
    assert ex.check_innovation_covariance(None).status == "not attempted"
    assert ex.check_innovation_covariance(...).status == "not attempted"
    mistakes = {
        "R is missing": P[:2, :2],
        "R holds variances": P[:2, :2] + np.diag([0.5, 0.5]),
        "H P H^T is missing": R,
        "added, not subtracted": P[:2, :2] - R,
    }
    for text, value in mistakes.items():
        fb = ex.check_innovation_covariance(value)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_innovation_covariance(P + 0.25 * np.eye(3))
    assert fb.status == "incorrect" and "2x2" in fb.message and "H P H^T" in fb.message
    assert ex.check_innovation_covariance("S").status == "incorrect"


def _gain_by_solve(P, H, R):
    # K^T = S^-1 H P (S and P symmetric), a different route to Eq. (11)
    return np.linalg.solve(H @ P @ H.T + R, H @ P).T


def _todo(*args):
    raise NotImplementedError


def test_kalman_gain_check():
    assert ex.check_kalman_gain(_gain_by_solve).ok
    assert ex.check_kalman_gain(_todo).status == "not attempted"
    mistakes = {
        "divided by R": lambda P, H, R: P @ H.T @ np.linalg.inv(R),
        "P is missing": lambda P, H, R: H.T @ np.linalg.inv(H @ P @ H.T + R),
        "must be inverted": lambda P, H, R: P @ H.T @ (H @ P @ H.T + R),
        "S is missing R": lambda P, H, R: P @ H.T @ np.linalg.inv(H @ P @ H.T),
    }
    for text, fn in mistakes.items():
        fb = ex.check_kalman_gain(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_kalman_gain(lambda P, H, R: _gain_by_solve(P, H, R).T)
    assert fb.status == "incorrect" and "shape" in fb.message
    # a gain that only works when H selects x and y fails on the camera case, and is named
    fb = ex.check_kalman_gain(lambda P, H, R: P[:, :2] @ np.linalg.inv(P[:2, :2] + R))
    assert fb.status == "incorrect" and "ignores the H it is given" in fb.message, fb
    assert "camera" in fb.message
    fb = ex.check_kalman_gain(lambda P, H, R: _gain_by_solve(P, H_GPS, R))     # H hard-coded inside
    assert fb.status == "incorrect" and "ignores the H it is given" in fb.message, fb


def _joseph_expanded(P, K, H, R):
    # (I-KH) P (I-KH)^T + K R K^T multiplied out: P - K H P - P H^T K^T + K S K^T
    S = H @ P @ H.T + R
    return P - K @ H @ P - P @ H.T @ K.T + K @ S @ K.T


def test_joseph_check():
    assert ex.check_joseph(_joseph_expanded).ok
    assert ex.check_joseph(_todo).status == "not attempted"
    eye = np.eye(3)
    mistakes = {
        "short form": lambda P, K, H, R: (eye - K @ H) @ P,
        "K R K^T term is missing": lambda P, K, H, R: (eye - K @ H) @ P @ (eye - K @ H).T,
        "wrong side": lambda P, K, H, R: (eye - K @ H).T @ P @ (eye - K @ H) + K @ R @ K.T,
        "added, not subtracted": lambda P, K, H, R: (eye - K @ H) @ P @ (eye - K @ H).T - K @ R @ K.T,
    }
    for text, fn in mistakes.items():
        fb = ex.check_joseph(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_joseph(lambda P, K, H, R: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


# ------------------------------------------------------------------ the transfer exercises


def _compass_by_scalars(x, P, z, sigma):
    # the update of a scalar measurement of theta, written out: S = P22 + sigma^2, K = P[:, 2] / S
    y = math.remainder(z - x[2], 2 * math.pi)
    s = P[2, 2] + sigma**2
    k = P[:, 2] / s
    x_new = x + k * y
    x_new[2] = math.remainder(x_new[2], 2 * math.pi)
    return x_new, P - np.outer(k, k) * s


def _compass(x, P, z, sigma, *, r=None, sign=1.0, wrap_y=True, wrap_theta=True, only_theta=False,
             krk=True, update_P=True):
    H = np.array([[0.0, 0.0, 1.0]])
    R = np.array([[sigma**2 if r is None else r(sigma)]])
    y = sign * ((z - x[2] + np.pi) % (2 * np.pi) - np.pi if wrap_y else z - x[2])
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    if only_theta:
        K = K * np.array([[0.0], [0.0], [1.0]])
    x_new = x + K[:, 0] * y
    if wrap_theta:
        x_new[2] = (x_new[2] + np.pi) % (2 * np.pi) - np.pi
    A = np.eye(3) - K @ H
    P_new = A @ P @ A.T + (K @ R @ K.T if krk else 0.0)
    return x_new, (P_new if update_P else P)


COMPASS_MISTAKES = {
    "residual z - theta is not wrapped": dict(wrap_y=False),
    "R holds a variance": dict(r=lambda s: s),
    "measured minus predicted": dict(sign=-1.0),
    "only the heading was corrected": dict(only_theta=True),
    "corrected heading has left [-pi, pi)": dict(wrap_theta=False),
    "K R K^T term of the Joseph form is missing": dict(krk=False),
    "P_new is the prior": dict(update_P=False),
}


def test_compass_update_check():
    assert ex.check_compass_update(_compass_by_scalars).ok
    assert ex.check_compass_update(_compass).ok
    assert ex.check_compass_update(_todo).status == "not attempted"
    assert ex.check_compass_update(None).status == "not attempted"
    for text, kw in COMPASS_MISTAKES.items():
        def wrong(*a, kw=kw):
            return _compass(*a, **kw)
        fb = ex.check_compass_update(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        named_on_every_case(ex.check_compass_update, ex._compass_cases(), _compass, wrong, text)


def test_compass_update_check_catches_a_hard_coded_answer_and_explains_other_failures():
    first = ex._compass_cases()[0]
    fixed = _compass(*first)
    fb = ex.check_compass_update(lambda *a: fixed)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    # a wrong answer with no known mistake: the case, expected against got
    fb = ex.check_compass_update(lambda x, P, z, s: (_compass(x, P, z, s)[0] + 0.01, P))
    assert fb.status == "incorrect" and "for x = [10." in fb.message and "expected x_new" in fb.message
    assert "got" in fb.message and "H = [[0, 0, 1]]" in fb.message
    for bad, text in [(lambda *a: 1 / 0, "ZeroDivisionError"), (lambda *a: "x", "return two things"),
                      (lambda *a: (np.zeros(2), np.eye(3)), "shape (2,)"),
                      (lambda x, P, z, s: _compass(x, P, z, s)[0], "return two things")]:
        fb = ex.check_compass_update(bad)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)


def _beacon_by_fd(x, beacon):
    return numerical_jacobian(lambda s: np.array([math.dist(s[:2], beacon)]), np.asarray(x, dtype=float))


def _beacon(x, b, *, f=lambda dx, dy, d: (dx / d, dy / d, 0.0)):
    dx, dy = x[0] - b[0], x[1] - b[1]
    return np.array([f(dx, dy, math.hypot(dx, dy))])


BEACON_MISTAKES = {
    "the sign is flipped": lambda dx, dy, d: (-dx / d, -dy / d, 0.0),
    "derivative of d**2": lambda dx, dy, d: (2 * dx, 2 * dy, 0.0),
    "divide by d, not d**2": lambda dx, dy, d: (dx / d**2, dy / d**2, 0.0),
    "x and y are swapped": lambda dx, dy, d: (dy / d, dx / d, 0.0),
    "does not depend on the heading": lambda dx, dy, d: (dx / d, dy / d, -1.0),
}


def test_beacon_jacobian_check():
    assert ex.check_beacon_jacobian(_beacon_by_fd).ok
    assert ex.check_beacon_jacobian(_todo).status == "not attempted"
    assert ex.check_beacon_jacobian(None).status == "not attempted"
    cases = ex._beacon_cases()
    for text, f in BEACON_MISTAKES.items():
        def wrong(x, b, f=f):
            return _beacon(x, b, f=f)
        fb = ex.check_beacon_jacobian(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        assert "with the beacon at" in fb.message
        named_on_every_case(ex.check_beacon_jacobian, cases, _beacon, wrong, text)


def test_beacon_jacobian_check_catches_a_hard_coded_answer_a_shape_and_others():
    fb = ex.check_beacon_jacobian(lambda x, b: np.array([[0.6, 0.8, 0.0]]))   # right for case 1 only
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    for wrong in (lambda x, b: np.array([0.6, 0.8, 0.0]), lambda x, b: _beacon(x, b)[:, :2]):
        fb = ex.check_beacon_jacobian(wrong)
        assert fb.status == "incorrect" and "shape" in fb.message and "1x3" in fb.message, fb
    # no known mistake: which entry, yours against the finite differences, at which pose and beacon
    fb = ex.check_beacon_jacobian(lambda x, b: _beacon(x, b) * 1.1)
    assert fb.status == "incorrect" and "d d / d x" in fb.message and "at x = [3." in fb.message, fb
    assert "beacon at [0., 0.]" in fb.message
    fb = ex.check_beacon_jacobian(lambda x, b: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


@pytest.mark.parametrize(
    "check",
    [ex.check_kalman_gain,
     ex.check_joseph,
     ex.check_compass_update,
     ex.check_beacon_jacobian],
    ids=lambda c: c.__name__,
)
@pytest.mark.parametrize("answer", [{}, object(), "H", [1, [2, 3]], np.full((3, 3), np.nan), (None, None)],
                         ids=["dict", "object", "str", "ragged", "nan", "pair of None"])
def test_checks_never_raise_on_an_answer_that_is_not_numbers(check, answer):
    fb = check(lambda *args: answer)
    assert fb.status == "incorrect" and fb.message, fb
