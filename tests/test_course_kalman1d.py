"""Notebook 02b (the Kalman filter in one dimension): lessons.kalman1d against closed forms and filterpy;
the exercise checks: the solution passes, the placeholder is not attempted, each named mistake is named."""

import math

import numpy as np
import pytest
from exercise_cases import named_on_every_case, only_on
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from lfteach.exercises import kalman1d as ex
from lfteach.lessons import kalman1d as k1

# ----------------------------------------------------------------------------- the drive


def test_truth_comes_from_the_true_speeds_only_and_the_sensors_have_their_noise():
    d = k1.simulate_line(np.random.default_rng(3), 100.0, batch=(20,))
    n = 1000
    assert d.ts.shape == (n + 1,) and d.truth.shape == (n + 1, 20) and d.fixes.shape == (n, 20)
    np.testing.assert_allclose(d.speeds, 0.5 + 0.3 * np.sin(2 * np.pi * d.ts[:-1] / 20.0), atol=1e-15)
    # x_{k+1} = x_k + u_k dt with the *true* speed, never the reading
    steps = np.broadcast_to(d.speeds[:, None] * 0.1, (n, 20))
    np.testing.assert_allclose(np.diff(d.truth, axis=0), steps, atol=1e-12)
    assert np.std(d.speed_readings - d.speeds[:, None]) == pytest.approx(k1.SPEED_STD, rel=0.03)
    assert np.std(d.fixes - d.truth[1:]) == pytest.approx(k1.FIX_STD, rel=0.03)
    assert np.std(d.truth[0]) == pytest.approx(k1.START_STD, rel=0.5)
    assert (d.Q, d.R, d.P0) == pytest.approx((1e-4, 1e-2, 0.04))


def test_changing_a_noise_rescales_the_same_draws():
    a = k1.simulate_line(np.random.default_rng(5), 10.0)
    b = k1.simulate_line(np.random.default_rng(5), 10.0, speed_std=0.3, fix_std=0.5)
    np.testing.assert_array_equal(a.truth, b.truth)
    np.testing.assert_allclose((a.fixes - a.truth[1:]) / 0.1, (b.fixes - b.truth[1:]) / 0.5, atol=1e-12)
    np.testing.assert_allclose((a.speed_readings - a.speeds) / 0.1, (b.speed_readings - b.speeds) / 0.3,
                               atol=1e-12)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"duration": -1.0}, "duration"), ({"dt": 0.0}, "dt"), ({"fix_std": 0.0}, "fix_std"),
    ({"speed_std": -1.0}, "speed_std"), ({"batch": (0,)}, "batch"), ({"batch": "x"}, "batch"),
])
def test_drive_rejects_bad_input_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        k1.simulate_line(np.random.default_rng(0), **kwargs)


def test_drive_needs_a_generator():
    with pytest.raises(ValueError, match=r"^rng"):
        k1.simulate_line(0)


# ----------------------------------------------------------------------------- the filter


def _by_hand(x, P, us, zs, dt, Q, R):
    xs, Ps = [x], [P]
    for u, z in zip(us, zs, strict=True):
        x, P = x + u * dt, P + Q
        if not math.isnan(z):
            K = P / (P + R)
            x, P = x + K * (z - x), (1 - K) * P
        xs.append(x)
        Ps.append(P)
    return np.array(xs), np.array(Ps)


def test_filter_equals_the_scalar_equations_by_hand_with_a_missing_fix():
    d = k1.simulate_line(np.random.default_rng(1), 5.0)
    zs = d.fixes.copy()
    zs[10:15] = np.nan
    run = k1.kalman_1d(0.0, d.P0, d.speed_readings, zs, d.dt, d.Q, d.R)
    xs, Ps = _by_hand(0.0, d.P0, d.speed_readings, zs, d.dt, d.Q, d.R)
    np.testing.assert_allclose(run.xs, xs, rtol=0, atol=1e-14)
    np.testing.assert_allclose(run.Ps, Ps, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(run.gains[10:15], 0.0)
    np.testing.assert_allclose(run.P_priors, run.Ps[:-1] + d.Q, atol=1e-15)


def test_filter_equals_filterpy_kalman_filter():
    d = k1.simulate_line(np.random.default_rng(7), 30.0)
    run = k1.kalman_1d(0.0, d.P0, d.speed_readings, d.fixes, d.dt, d.Q, d.R)
    kf = KalmanFilter(dim_x=1, dim_z=1, dim_u=1)
    kf.x, kf.P = np.array([[0.0]]), np.array([[d.P0]])
    kf.F, kf.H, kf.B = np.array([[1.0]]), np.array([[1.0]]), np.array([[d.dt]])
    kf.Q, kf.R = np.array([[d.Q]]), np.array([[d.R]])
    for k, (u, z) in enumerate(zip(d.speed_readings, d.fixes, strict=True)):
        kf.predict(u=np.array([[u]]))
        assert kf.x[0, 0] == pytest.approx(run.x_priors[k], abs=1e-12)
        assert kf.P[0, 0] == pytest.approx(run.P_priors[k], abs=1e-12)
        kf.update(np.array([[z]]))
        assert kf.K[0, 0] == pytest.approx(run.gains[k], abs=1e-12)
        assert kf.x[0, 0] == pytest.approx(run.xs[k + 1], abs=1e-12)
        assert kf.P[0, 0] == pytest.approx(run.Ps[k + 1], abs=1e-12)


def test_no_fixes_is_dead_reckoning():
    d = k1.simulate_line(np.random.default_rng(2), 10.0)
    dr = k1.kalman_1d(0.3, 0.04, d.speed_readings, np.full(len(d.fixes), np.nan), d.dt, d.Q, d.R)
    np.testing.assert_allclose(dr.xs, 0.3 + np.r_[0.0, np.cumsum(d.speed_readings * d.dt)], atol=1e-12)
    np.testing.assert_allclose(dr.Ps, 0.04 + d.Q * np.arange(len(dr.Ps)), atol=1e-15)


def test_a_batch_of_filters_equals_single_runs_and_only_the_ratio_sets_the_estimate():
    d = k1.simulate_line(np.random.default_rng(4), 5.0, batch=(3,))
    Qs = np.array([1e-5, 1e-4, 1e-2])
    batch = k1.kalman_1d(0.0, d.P0, d.speed_readings[..., None], d.fixes[..., None], d.dt, Qs, d.R)
    for i in range(3):
        for j, Q in enumerate(Qs):
            single = k1.kalman_1d(0.0, d.P0, d.speed_readings[:, i], d.fixes[:, i], d.dt, Q, d.R)
            np.testing.assert_allclose(batch.xs[:, i, j], single.xs, atol=1e-14)
    a = k1.kalman_1d(0.0, d.P0, d.speed_readings, d.fixes, d.dt, d.Q, d.R)
    b = k1.kalman_1d(0.0, 10 * d.P0, d.speed_readings, d.fixes, d.dt, 10 * d.Q, 10 * d.R)
    np.testing.assert_allclose(a.xs, b.xs, atol=1e-12)
    np.testing.assert_allclose(b.Ps, 10 * a.Ps, rtol=1e-12)


@pytest.mark.parametrize(("args", "text"), [
    ((0.0, 1.0, [1.0], [1.0], 0.0, 0.1, 0.1), "dt"),
    ((0.0, 1.0, [1.0], [1.0], 0.1, -0.1, 0.1), "Q"),
    ((0.0, 1.0, [1.0], [1.0], 0.1, 0.1, 0.0), "R"),
    ((0.0, 1.0, [1.0, 2.0], [1.0], 0.1, 0.1, 0.1), "same number"),
    ((0.0, 1.0, [np.nan], [1.0], 0.1, 0.1, 0.1), "speed_readings"),
    ((np.nan, 1.0, [1.0], [1.0], 0.1, 0.1, 0.1), "x0"),
    ((0.0, -1.0, [1.0], [1.0], 0.1, 0.1, 0.1), "P0"),
    ((0.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1), "time series"),
])
def test_filter_rejects_bad_input(args, text):
    with pytest.raises(ValueError, match=text):
        k1.kalman_1d(*args)


def test_filter_is_honest_over_many_runs():
    d = k1.simulate_line(np.random.default_rng(11), 20.0, batch=(400,))
    run = k1.kalman_1d(0.0, d.P0, d.speed_readings, d.fixes, d.dt, d.Q, d.R)
    err = run.xs - d.truth
    ratio = err[1:].var(axis=1) / run.Ps[1:, 0]
    assert abs(np.mean(ratio) - 1) < 0.05 and np.all(np.abs(ratio - 1) < 0.4)


# ----------------------------------------------------------------------------- product and gain


def test_product_of_gaussians_is_the_update_and_the_grid_agrees():
    for ma, va, mb, vb in [(0.0, 0.04, 0.3, 0.01), (-2.0, 3.0, 1.0, 0.5), (5.0, 1e-3, 4.0, 1.0)]:
        mean, var = k1.multiply_gaussians(ma, va, mb, vb)
        assert 1 / var == pytest.approx(1 / va + 1 / vb, rel=1e-12)
        assert mean == pytest.approx(var * (ma / va + mb / vb), rel=1e-12, abs=1e-12)
        p = k1.gaussian_product(ma, va, mb, vb)
        assert (p.mean, p.var) == (mean, var)
        np.testing.assert_allclose(p.product, p.posterior, atol=1e-6 * p.posterior.max())
        assert np.trapezoid(p.prior, p.grid) == pytest.approx(1.0, abs=1e-6)
        # mean and variance of the numerical product, by moments
        m1 = np.trapezoid(p.grid * p.product, p.grid)
        assert m1 == pytest.approx(mean, abs=1e-6 * math.sqrt(var) + 1e-9)
        assert np.trapezoid((p.grid - m1) ** 2 * p.product, p.grid) == pytest.approx(var, rel=1e-4)
    with pytest.raises(ValueError, match="var_b"):
        k1.multiply_gaussians(0.0, 1.0, 0.0, 0.0)


def test_gain_curve_is_smallest_at_the_optimal_gain_and_the_short_form_touches_it_there():
    c = k1.gain_curve(0.04, 0.01, np.random.default_rng(0), np.linspace(0, 1.2, 121), n_samples=20_000)
    assert c.K_opt == pytest.approx(0.8) and c.P_opt == pytest.approx(0.008)
    assert c.gains[np.argmin(c.variance)] == pytest.approx(0.8)
    assert np.all(c.variance >= c.P_opt - 1e-15)
    i = np.argmin(abs(c.gains - 0.8))
    assert c.short_form[i] == pytest.approx(c.variance[i])
    # the line (1 - K) P⁻ meets the parabola at K = 0 and K_opt only; past K_opt it claims too little
    gap = c.variance - c.short_form
    np.testing.assert_allclose(gap, c.gains * (0.04 + 0.01) * (c.gains - 0.8), atol=1e-15)
    assert np.all(gap[c.gains > 0.8 + 1e-9] > 0) and np.all(gap[(c.gains > 0) & (c.gains < 0.8 - 1e-9)] < 0)
    np.testing.assert_allclose(c.monte_carlo, c.variance, rtol=0.05)
    # by finite differences: the derivative of the variance is zero at K_opt
    h = 1e-6
    var = k1.posterior_variance
    slope = (var(0.8 + h, 0.04, 0.01) - var(0.8 - h, 0.04, 0.01)) / (2 * h)
    assert abs(slope) < 1e-9


def test_steady_state_is_the_fixed_point_of_the_filter():
    for Q, R in [(1e-4, 1e-2), (0.3, 0.1), (1e-5, 0.1)]:
        s = k1.steady_state(Q, R)
        assert s.P_prior == pytest.approx(s.P + Q, rel=1e-12)
        assert s.K == pytest.approx(s.P_prior / (s.P_prior + R), rel=1e-12)
        run = k1.kalman_1d(0.0, 1.0, np.zeros(3000), np.zeros(3000), 0.1, Q, R)
        assert run.gains[-1] == pytest.approx(s.K, rel=1e-6)
        assert run.Ps[-1] == pytest.approx(s.P, rel=1e-6)


# ----------------------------------------------------------------------------- Q and R, NEES


def test_nees_band_is_the_chi_square_quantiles_over_the_runs():
    lo, hi = k1.nees_band(100)
    assert (lo, hi) == pytest.approx((chi2.ppf(0.025, 100) / 100, chi2.ppf(0.975, 100) / 100))
    rng = np.random.default_rng(0)
    means = rng.chisquare(1, size=(4000, 100)).mean(axis=1)
    assert np.mean((means > lo) & (means < hi)) == pytest.approx(0.95, abs=0.015)
    with pytest.raises(ValueError, match="probability"):
        k1.nees_band(10, 1.0)


def test_qr_study_is_honest_at_the_truth_and_over_or_underconfident_elsewhere():
    honest = k1.qr_study(0.01)
    inside = np.mean((honest.anees[1:] > honest.band[0]) & (honest.anees[1:] < honest.band[1]))
    assert inside > 0.85 and abs(honest.mean_nees - 1) < 0.1
    assert k1.qr_study(1e-4).mean_nees > 5                    # Q too small: overconfident
    assert k1.qr_study(0.1).mean_nees < honest.band[0]        # Q too large: underconfident
    assert honest.errors.shape == honest.sigmas.shape == (301, 100)
    np.testing.assert_allclose(honest.nees, honest.errors**2 / honest.sigmas**2, rtol=1e-12)


def test_qr_sweep_equals_the_studies_and_has_its_best_rmse_at_the_true_ratio():
    ratios = [1e-4, 1e-2, 1.0]
    s = k1.qr_sweep(ratios)
    for i, r in enumerate(ratios):
        st = k1.qr_study(r)
        assert s.rmse[i] == pytest.approx(st.rmse, rel=1e-12)
        assert s.mean_nees[i] == pytest.approx(st.mean_nees, rel=1e-12)
    full = k1.qr_sweep()
    assert full.ratios[np.argmin(full.rmse)] == pytest.approx(full.true_q_over_r, rel=0.3)
    assert np.all(full.rmse < full.rmse_fixes)
    with pytest.raises(ValueError, match="ratios"):
        k1.qr_sweep([0.0])


def test_the_widget_wiring_runs_with_its_defaults():
    from lfteach import widgets

    box = widgets.interactive_figure(k1.qr_study, lambda data, fig: fig.gca().plot(data.ts, data.anees),
                                     {"q_over_r": widgets.log_slider(0.01, 1e-5, 10.0, "Q/R")}, show=False)
    assert box.last_data.q_over_r == pytest.approx(0.01)
    box.controls["q_over_r"].value = 1e-4
    assert box.last_data.mean_nees > 5


# ----------------------------------------------------------------------------- the exercise checks


def _todo(*args):
    raise NotImplementedError


def _assert_check(check, cases, right, mistakes):
    assert check(right).ok, check(right)
    assert check(_todo).status == "not attempted"
    assert check(None).status == "not attempted"
    for text, wrong in mistakes.items():
        fb = check(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        named_on_every_case(check, cases, right, wrong, text, rtol=1e-9, atol=1e-12)


def _assert_unknown_and_hard_coded(check, cases, right, first_case_text):
    fixed = right(*cases[0])
    fb = check(lambda *a: fixed)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    # a wrong answer with no known mistake: the case, expected against got
    fb = check(lambda *a: (right(*a)[0] * 1.37 + 0.011, right(*a)[1]))
    assert fb.status == "incorrect" and first_case_text in fb.message, fb
    assert "expected" in fb.message and "got" in fb.message and "is wrong" in fb.message, fb
    for bad, text in [(lambda *a: 1 / 0, "ZeroDivisionError"), (lambda *a: "x", "return two numbers"),
                      (lambda *a: right(*a)[0], "return two numbers"),
                      (lambda *a: (np.zeros(2), 1.0), "shape")]:
        fb = check(bad)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)


# Exercise 1: one step, written independently of the check module


def _step(x, P, u, z, dt, Q, R):
    x_prior = x + u * dt
    P_prior = P + Q
    S = P_prior + R
    K = P_prior / S
    return x_prior + K * (z - x_prior), P_prior - K * S * K     # (1 - K) P⁻ written another way


def _step_matrix(x, P, u, z, dt, Q, R):
    F, B, H = np.eye(1), np.array([[dt]]), np.eye(1)
    xm, Pm = F @ [[x]] + B * u, F @ [[P]] @ F.T + Q
    S = H @ Pm @ H.T + R
    K = Pm @ H.T @ np.linalg.inv(S)
    return xm + K @ (np.array([[z]]) - H @ xm), (np.eye(1) - K @ H) @ Pm     # 1x1 arrays


def _step_wrong(x, P, u, z, dt, Q, R, *, q=1.0, move=None, gain=None, var=None, sign=1.0, fuse=True):
    xp = x + (u * dt if move is None else move(u, dt))
    Pp = P + q * Q
    if not fuse:
        return xp, Pp
    K = Pp / (Pp + R) if gain is None else gain(P, Pp, R)
    Pn = (1 - K) * Pp if var is None else var(K, Pp)
    return xp + K * sign * (z - xp), Pn


STEP_MISTAKES = {
    "the fix was not used": lambda *a: _step_wrong(*a, fuse=False),
    "did not add Q": lambda *a: _step_wrong(*a, q=0.0),
    "computed from P, before the prediction": lambda *a: _step_wrong(*a, gain=lambda P, Pp, R: P / (P + R)),
    "K = R / (P⁻ + R) is swapped": lambda *a: _step_wrong(*a, gain=lambda P, Pp, R: R / (Pp + R)),
    "updated with K": lambda *a: _step_wrong(*a, var=lambda K, Pp: K * Pp),
    "the variance was not updated": lambda *a: _step_wrong(*a, var=lambda K, Pp: Pp),
    "the wrong sign": lambda *a: _step_wrong(*a, sign=-1.0),
    "moved by u, not by u dt": lambda *a: _step_wrong(*a, move=lambda u, dt: u),
}


def test_step_check():
    assert ex.check_step(_step_matrix).ok
    _assert_check(ex.check_step, ex._STEP_CASES, _step, STEP_MISTAKES)


def test_step_check_catches_a_hard_coded_answer_and_explains_other_failures():
    _assert_unknown_and_hard_coded(ex.check_step, ex._STEP_CASES, _step, "for (0, 0.04, 0.5, 0.08")


# Exercise 2: the steady state


def _steady(speed_std, dt, fix_std):
    # iterate the filter's variance to its fixed point (no formula)
    Q, R, P = (speed_std * dt) ** 2, fix_std**2, 1.0
    for _ in range(100_000):
        Pp = P + Q
        K = Pp / (Pp + R)
        P_next = (1 - K) * Pp
        if abs(P_next - P) <= 1e-18 + 1e-15 * P:
            break
        P = P_next
    return K, P_next


def _steady_closed(speed_std, dt, fix_std, *, Q=None, R=None, sign=1.0, second="P", approx=False):
    Q = (speed_std * dt) ** 2 if Q is None else Q
    R = fix_std**2 if R is None else R
    if approx:
        return math.sqrt(Q / R), math.sqrt(Q / R) * R
    Pp = Q / 2 + sign * math.sqrt(Q**2 / 4 + Q * R)
    K = Pp / (Pp + R)
    return K, {"P": K * R, "P_prior": Pp}[second]


STEADY_MISTAKES = {
    "you used standard deviations": lambda s, dt, f: _steady_closed(s, dt, f, Q=s * dt, R=f),
    "Q = (speed_std dt)², not speed_std dt": lambda s, dt, f: _steady_closed(s, dt, f, Q=s * dt),
    "R = fix_std², not fix_std": lambda s, dt, f: _steady_closed(s, dt, f, R=f),
    "Q is missing dt": lambda s, dt, f: _steady_closed(s, dt, f, Q=s**2),
    "continuous time": lambda s, dt, f: _steady_closed(s, dt, f, Q=s**2 * dt),
    "variance before the update, P⁻": lambda s, dt, f: _steady_closed(s, dt, f, second="P_prior"),
    "the other root": lambda s, dt, f: _steady_closed(s, dt, f, sign=-1.0),
    "approximation for Q much smaller than R": lambda s, dt, f: _steady_closed(s, dt, f, approx=True),
}


def test_steady_state_check():
    assert ex.check_steady_state(_steady_closed).ok
    _assert_check(ex.check_steady_state, ex._STEADY_CASES, _steady, STEADY_MISTAKES)


def test_steady_state_check_catches_a_hard_coded_answer_and_explains_other_failures():
    _assert_unknown_and_hard_coded(ex.check_steady_state, ex._STEADY_CASES, _steady, "for (0.1, 0.1, 0.1)")
    # the notebook's numbers alone: right on case 1, named as not following its inputs elsewhere
    fb = ex.check_steady_state(lambda *a: (0.0951249219725039, 0.000951249219725039))
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb


def test_two_mistakes_with_the_same_numbers_are_both_named():
    # on the notebook's numbers (dt = speed_std = 0.1) Q = speed_std dt and Q = speed_std² coincide
    fb = ex.check_steady_state(only_on(ex._STEADY_CASES[0], STEADY_MISTAKES["Q is missing dt"], _steady))
    assert "Two known mistakes" in fb.message and "Q is missing dt" in fb.message
    assert "not speed_std dt" in fb.message


# Exercise 3: z = h x + c + v


def _linear_matrix(x, P, z, h, c, R):
    H = np.array([[h]])
    y = np.array([[z - c]]) - H @ [[x]]
    S = H @ [[P]] @ H.T + R
    K = np.array([[P]]) @ H.T @ np.linalg.inv(S)
    return x + (K @ y)[0, 0], ((np.eye(1) - K @ H) @ [[P]])[0, 0]


def _linear_converted(x, P, z, h, c, R):
    # the reading as a position, (z - c) / h, with variance R / h²: the same update
    xz, Rz = (z - c) / h, R / h**2
    K = P / (P + Rz)
    return x + K * (xz - x), (1 - K) * P


def _linear_wrong(x, P, z, h, c, R, *, S=None, K=None, offset=True, var=None, sign=1.0):
    y = sign * (z - h * x - (c if offset else 0.0))
    S_ = h * h * P + R if S is None else S(P, h, R)
    K_ = P * h / S_ if K is None else K(P, h, S_, R)
    P_new = (1 - K_ * h) * P if var is None else var(K_, P)
    return x + K_ * y, P_new


LINEAR_MISTAKES = {
    "the update for H = 1": lambda *a: _linear_wrong(*a, K=lambda P, h, S, R: P / (P + R),
                                                     var=lambda K, P: (1 - K) * P),
    "S = h P + R": lambda *a: _linear_wrong(*a, S=lambda P, h, R: h * P + R),
    "lost its Hᵀ": lambda *a: _linear_wrong(*a, K=lambda P, h, S, R: P / S),
    "the variance update lost its h": lambda *a: _linear_wrong(*a, var=lambda K, P: (1 - K) * P),
    "the offset c is missing": lambda *a: _linear_wrong(*a, offset=False),
    "variance R / h², not R": lambda x, P, z, h, c, R: _linear_converted(x, P, z, h, c, R * h * h),
    "the wrong sign": lambda *a: _linear_wrong(*a, sign=-1.0),
}


def test_linear_update_check():
    assert ex.check_linear_update(_linear_converted).ok
    _assert_check(ex.check_linear_update, ex._LINEAR_CASES, _linear_matrix, LINEAR_MISTAKES)


def test_linear_update_check_catches_a_hard_coded_answer_and_explains_other_failures():
    _assert_unknown_and_hard_coded(ex.check_linear_update, ex._LINEAR_CASES, _linear_matrix,
                                   "for (2, 0.04, 2.9, -1, 5, 0.01)")


# Exercise 4: two fixes at once


def _two_matrix(x, P, z1, s1, z2, s2):
    H = np.array([[1.0], [1.0]])
    R = np.diag([s1**2, s2**2])
    S = H @ [[P]] @ H.T + R
    K = np.array([[P]]) @ H.T @ np.linalg.inv(S)
    x_new = x + K @ (np.array([z1, z2]) - H[:, 0] * x)
    A = np.eye(1) - K @ H
    return x_new, A @ [[P]] @ A.T + K @ R @ K.T


def _fuse(x, P, z, R):
    K = P / (P + R)
    return x + K * (z - x), (1 - K) * P


def _two_seq(x, P, z1, s1, z2, s2, *, R=lambda s: s * s):
    x1, P1 = _fuse(x, P, z1, R(s1))
    return _fuse(x1, P1, z2, R(s2))


def _two_stale(x, P, z1, s1, z2, s2):
    x1, P1 = _fuse(x, P, z1, s1**2)
    K2 = P / (P + s2**2)
    return x1 + K2 * (z2 - x1), (1 - K2) * P1


def _two_added(x, P, z1, s1, z2, s2):
    K1, K2 = P / (P + s1**2), P / (P + s2**2)
    return x + K1 * (z1 - x) + K2 * (z2 - x), (1 - K1 - K2) * P


def _two_first_P(x, P, z1, s1, z2, s2):
    x1, P1 = _fuse(x, P, z1, s1**2)
    return _fuse(x1, P1, z2, s2**2)[0], P1


TWO_MISTAKES = {
    "R = std², not std": lambda *a: _two_seq(*a, R=lambda s: s),
    "only the second fix was used": lambda x, P, z1, s1, z2, s2: _fuse(x, P, z2, s2**2),
    "only the first fix was used": lambda x, P, z1, s1, z2, s2: _fuse(x, P, z1, s1**2),
    "the second gain was computed from the prior P": _two_stale,
    "counts the prior twice": _two_added,
    "plain average": lambda x, P, z1, s1, z2, s2: _fuse(x, P, (z1 + z2) / 2, (s1**2 + s2**2) / 4),
    "after the first fix only": _two_first_P,
}


def test_two_fixes_check():
    assert ex.check_two_fixes(_two_matrix).ok
    _assert_check(ex.check_two_fixes, ex._TWO_CASES, _two_seq, TWO_MISTAKES)


def test_two_fixes_check_catches_a_hard_coded_answer_and_explains_other_failures():
    _assert_unknown_and_hard_coded(ex.check_two_fixes, ex._TWO_CASES, _two_seq, "for (0, 0.04, 0.12, 0.1")


@pytest.mark.parametrize("check", [ex.check_step, ex.check_steady_state, ex.check_linear_update,
                                   ex.check_two_fixes])
def test_checks_never_raise(check):
    for bad in (lambda *a: (np.nan, np.nan), lambda *a: (None, 1.0), lambda *a: [1.0, 2.0, 3.0],
                lambda *a: (np.ones((2, 2)), 1.0), lambda *a: ..., lambda: 1.0, 42):
        fb = check(bad)
        assert fb.status in ("incorrect", "not attempted"), fb
