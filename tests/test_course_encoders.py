"""Notebook 05 (wheel encoders, erratum 2): lessons.encoders against filterpy and invariants; the checks."""

import numpy as np
import pytest
from exercise_cases import named_on_every_case
from filterpy.kalman import ExtendedKalmanFilter

from lfteach.exercises import encoders as ex
from lfteach.kinematics import body_to_wheel, unicycle_cv_jacobian, unicycle_cv_step, unicycle_step
from lfteach.lessons import encoders, gps
from lfteach.sensors import gps_jacobian, gps_model, noise_covariance
from lfteach.testing import numerical_jacobian

R_W, B_W = 0.05, 0.30


class _CVEKF(ExtendedKalmanFilter):
    def predict_x(self, u=0):
        self.x = unicycle_cv_step(self.x, 0.1)


def test_augmented_run_equals_filterpy_step_by_step():
    d = gps.simulate_drive(6, duration=20.0, outage=(5.0, 12.0))
    walk = (0.03, 0.04)
    run = encoders.run_augmented_ekf(d, walk)
    ref = _CVEKF(dim_x=5, dim_z=2)
    ref.x = np.array([*np.add(gps.START_POSE, gps.START_ERROR), 0.0, 0.0])
    ref.P = np.diag([*gps.START_P, 1.0, 0.25])
    ref.Q = np.diag([*np.square(gps.SLIP_STD), 0.03**2, 0.04**2])
    H_enc = np.array([[0, 0, 0, 1 / R_W, -B_W / (2 * R_W)], [0, 0, 0, 1 / R_W, B_W / (2 * R_W)]])
    for k in range(len(d.fixes)):
        ref.update(d.wheel_readings[k], lambda x: H_enc, lambda x: H_enc @ x, R=noise_covariance(0.05, 0.05))
        ref.F = unicycle_cv_jacobian(ref.x, 0.1)
        ref.predict()
        if np.isfinite(d.fixes[k]).all():
            ref.update(d.fixes[k], gps_jacobian, gps_model, R=noise_covariance(0.5, 0.5))
        np.testing.assert_allclose(run.estimates[k + 1], ref.x, atol=1e-9)
        np.testing.assert_allclose(run.Ps[k + 1], ref.P, atol=1e-10)


def test_design_b_learns_the_velocities_and_is_consistent():
    nees = []
    for seed in range(6):
        d = gps.simulate_drive(seed, outage=(15.0, 30.0))
        run = encoders.run_augmented_ekf(d)
        late = slice(50, None)
        assert np.abs(run.estimates[late, 3] - 1.0).max() < 0.05
        omega_err = run.estimates[1:, 4][49:] - d.commands[49:, 1]
        assert np.sqrt(np.mean(omega_err**2)) < 0.03
        e = run.estimates[:, :3] - d.truth
        e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(run.Ps[:, :3, :3]), e)[late].mean())
    assert 2.0 < np.mean(nees) < 4.5


def test_both_designs_are_equally_accurate_with_the_paper_encoders():
    for seed in range(4):
        d = gps.simulate_drive(seed, outage=(15.0, 30.0))
        ra = gps.run_gps_ekf(d).rmse_filter_m
        rb = gps.position_rmse(encoders.run_augmented_ekf(d).estimates[1:], d.truth[1:])
        assert rb == pytest.approx(ra, rel=0.05)


def test_a_stiff_velocity_model_lags_and_costs_accuracy():
    loose = encoders.compare_designs(0.5, 0.05)
    stiff = encoders.compare_designs(0.5, 0.005)
    truth_w = loose.drive.commands[:, 1]

    def omega_rmse(c):
        return np.sqrt(np.mean((c.b.estimates[:-1, 4][50:] - truth_w[50:]) ** 2))

    assert omega_rmse(stiff) > 1.5 * omega_rmse(loose)
    assert np.mean(stiff.error_b) > np.mean(loose.error_b)
    np.testing.assert_array_equal(stiff.error_a, loose.error_a)    # design (a) has no velocity model


def test_comparison_runs_both_designs_on_the_same_drive():
    c = encoders.compare_designs(0.1, seed=3)
    d = gps.simulate_drive(3, encoder_std=0.1, outage=encoders.COMPARISON_OUTAGE)
    np.testing.assert_array_equal(c.drive.wheel_readings, d.wheel_readings)
    np.testing.assert_array_equal(c.drive.fixes, d.fixes)
    np.testing.assert_allclose(c.error_a, np.hypot(*(c.a.estimates[:, :2] - d.truth[:, :2]).T))
    np.testing.assert_allclose(c.sigma_b, np.sqrt(c.b.Ps[:, 0, 0] + c.b.Ps[:, 1, 1]))
    start, end = np.searchsorted(d.ts, encoders.COMPARISON_OUTAGE)
    for s in (c.sigma_a, c.sigma_b):
        assert np.all(np.diff(s[start:end]) > 0)         # only the encoders: the uncertainty grows
        assert s[end + 20] < 0.5 * s[end - 1]


@pytest.mark.parametrize(
    ("call", "field"),
    [(lambda: encoders.run_augmented_ekf(gps.simulate_drive(duration=1.0), (0.0, 0.1)), "velocity_walk_std"),
     (lambda: encoders.run_augmented_ekf(gps.simulate_drive(duration=1.0, encoder_std=0.0)),
      "drive.encoder_std"),
     (lambda: encoders.compare_designs(-0.1), "encoder_std")],
)
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        call()


# --------------------------------------------------------------------------- the exercises


def _V_by_finite_differences(x, dt, r, b):
    def f(w):
        v, om = (w[0] + w[1]) * r / 2, (w[1] - w[0]) * r / b
        return unicycle_step(x, [v, om], dt)

    return numerical_jacobian(f, np.array([10.0, 12.0]))


def _todo(*args):
    raise NotImplementedError


def _V(x, dt, r, b, *, rs=0.5, wb=1.0, heading=1.0, use_dt=True, swap=False):
    c, s = np.cos(x[2]), np.sin(x[2])
    if swap:
        c, s = s, c
    k = dt if use_dt else 1.0
    return np.array([[rs * r * c * k] * 2, [rs * r * s * k] * 2,
                     [-heading * r / (wb * b) * k, heading * r / (wb * b) * k]])


def test_input_jacobian_check():
    assert ex.check_input_jacobian(_V_by_finite_differences).ok
    assert ex.check_input_jacobian(_todo).status == "not attempted"
    mistakes = {
        "heading row has the wrong sign": lambda x, dt, r, b: _V(x, dt, r, b, heading=-1.0),
        "dt is missing": lambda x, dt, r, b: _V(x, dt, r, b, use_dt=False),
        "r / 2, not r": lambda x, dt, r, b: _V(x, dt, r, b, rs=1.0),
        "r (omega_r - omega_l) / b": lambda x, dt, r, b: _V(x, dt, r, b, wb=0.5),
        "cos and sin are swapped": lambda x, dt, r, b: _V(x, dt, r, b, swap=True),
    }
    for text, fn in mistakes.items():
        fb = ex.check_input_jacobian(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_input_jacobian(lambda x, dt, r, b: _V(x, dt, r, b).T)
    assert fb.status == "incorrect" and "shape" in fb.message
    # the Jacobian with respect to [v, omega] instead of the wheel speeds is named
    fb = ex.check_input_jacobian(lambda x, dt, r, b: _G(x, dt))
    assert fb.status == "incorrect" and "G = df/d[v, omega]" in fb.message, fb
    assert "V = df/d[omega_l, omega_r] = G W" in fb.message


def _G(x, dt):
    c, s = np.cos(x[2]), np.sin(x[2])
    return np.array([[c * dt, 0.0], [s * dt, 0.0], [0.0, dt]])


def _h_by_body_to_wheel(x, r, b):
    return np.array(body_to_wheel(float(x[3]), float(x[4]), r, b))


def test_encoder_model_check():
    assert ex.check_encoder_model(_h_by_body_to_wheel).ok
    assert ex.check_encoder_model(_todo).status == "not attempted"
    mistakes = {
        "left and right are swapped": lambda x, r, b: _h_by_body_to_wheel(x, r, b)[::-1],
        "divide the rim speed": lambda x, r, b: _h_by_body_to_wheel(x, r, b) * r,
        "b/2 from the centre": lambda x, r, b: np.array([(x[3] - x[4] * b) / r, (x[3] + x[4] * b) / r]),
        "parked": lambda x, r, b: np.array([-x[2], x[2]]),       # the printed Eq. (8), used as h
    }
    for text, fn in mistakes.items():
        fb = ex.check_encoder_model(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)


def test_encoder_jacobian_check():
    def by_fd(x, r, b):
        return numerical_jacobian(lambda s: _h_by_body_to_wheel(s, r, b), x)

    assert ex.check_encoder_jacobian(by_fd).ok
    assert ex.check_encoder_jacobian(_todo).status == "not attempted"
    H = np.array([[0, 0, 0, 1 / R_W, -B_W / (2 * R_W)], [0, 0, 0, 1 / R_W, B_W / (2 * R_W)]])

    printed = H.copy()
    printed[:, 2] = [-1.0, 1.0]
    fb = ex.check_encoder_jacobian(lambda x, r, b: printed)
    assert fb.status == "incorrect" and "printed Eq. (8)" in fb.message
    assert "d omega_l / d theta" in fb.message

    whole_b = H.copy()
    whole_b[:, 4] *= 2
    fb = ex.check_encoder_jacobian(lambda x, r, b: whole_b)
    assert fb.status == "incorrect" and "b / (2 r)" in fb.message

    swapped = H.copy()
    swapped[:, 4] *= -1
    fb = ex.check_encoder_jacobian(lambda x, r, b: swapped)
    assert fb.status == "incorrect" and "sign is flipped" in fb.message and "turning left" in fb.message

    fb = ex.check_encoder_jacobian(lambda x, r, b: H[:, :3])
    assert fb.status == "incorrect" and "shape" in fb.message


# ------------------------------------------------------------------ the transfer exercises


def _V_lr_by_finite_differences(x, dt, r_l, r_r, b):
    def f(w):
        v, om = (r_l * w[0] + r_r * w[1]) / 2, (r_r * w[1] - r_l * w[0]) / b
        return unicycle_step(x, [v, om], dt)

    return numerical_jacobian(f, np.array([10.0, 12.0]))


def _V_lr(x, dt, r_l, r_r, b, *, swap=False, radius=None, heading=1.0, use_dt=True, half=0.5, cs=False):
    if swap:
        r_l, r_r = r_r, r_l
    if radius is not None:
        r_l = r_r = radius(r_l, r_r)
    c, s = np.cos(x[2]), np.sin(x[2])
    if cs:
        c, s = s, c
    k = dt if use_dt else 1.0
    return np.array([[half * r_l * c * k, half * r_r * c * k], [half * r_l * s * k, half * r_r * s * k],
                     [-heading * r_l / b * k, heading * r_r / b * k]])


def test_unequal_wheels_input_jacobian_check():
    assert ex.check_input_jacobian_unequal(_V_lr_by_finite_differences).ok
    assert ex.check_input_jacobian_unequal(_todo).status == "not attempted"
    assert ex.check_input_jacobian_unequal(None).status == "not attempted"
    mistakes = {
        "the radii are swapped": dict(swap=True),
        "there is no single r": dict(radius=lambda a, b: (a + b) / 2),
        "no single r: the left column": dict(radius=lambda a, b: a),
        "the left column carries r_l": dict(radius=lambda a, b: b),
        "heading row has the wrong sign": dict(heading=-1.0),
        "dt is missing": dict(use_dt=False),
        "half its rim speed": dict(half=1.0),
        "cos and sin are swapped": dict(cs=True),
    }
    cases = ex._unequal_cases()
    for text, kw in mistakes.items():
        def wrong(*a, kw=kw):
            return _V_lr(*a, **kw)
        fb = ex.check_input_jacobian_unequal(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        named_on_every_case(ex.check_input_jacobian_unequal, cases, _V_lr, wrong, text, atol=1e-12)
    fb = ex.check_input_jacobian_unequal(lambda x, dt, r_l, r_r, b: _G(x, dt))
    assert fb.status == "incorrect" and "G = df/d[v, omega]" in fb.message, fb


def test_unequal_wheels_check_catches_a_hard_coded_answer_and_explains_other_failures():
    V1 = _V_lr(*ex._unequal_cases()[0])
    fb = ex.check_input_jacobian_unequal(lambda *a: V1)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    fb = ex.check_input_jacobian_unequal(lambda *a: _V_lr(*a) * 1.1)       # no known mistake
    assert fb.status == "incorrect" and "expected" in fb.message and "got" in fb.message
    assert "0.05, 0.06, 0.3" in fb.message                                    # the case is named
    fb = ex.check_input_jacobian_unequal(lambda *a: _V_lr(*a).T)
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = ex.check_input_jacobian_unequal(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def _V_gyro_by_finite_differences(x, dt, r):
    def f(u):
        return unicycle_step(x, [r * (u[0] + u[1]) / 2, u[2]], dt)

    return numerical_jacobian(f, np.array([10.0, 12.0, 0.3]))


def _V_gyro(x, dt, r, *, wheel_b=None, gyro=True, use_dt=True, gyro_dt=True, half=0.5, cs=False):
    c, s = np.cos(x[2]), np.sin(x[2])
    if cs:
        c, s = s, c
    k = dt if use_dt else 1.0
    V = np.array([[half * r * c * k, half * r * c * k, 0.0], [half * r * s * k, half * r * s * k, 0.0],
                  [0.0, 0.0, (k if gyro_dt else 1.0) if gyro else 0.0]])
    if wheel_b is not None:
        V[2, :2] = [-r / wheel_b * k, r / wheel_b * k]
    return V


def test_gyro_input_jacobian_check():
    assert ex.check_input_jacobian_gyro(_V_gyro_by_finite_differences).ok
    assert ex.check_input_jacobian_gyro(_todo).status == "not attempted"
    assert ex.check_input_jacobian_gyro(None).status == "not attempted"
    mistakes = {
        "the heading now comes from the gyro alone": dict(wheel_b=0.30),
        "wheel base b is not in V at all": dict(wheel_b=0.45, gyro=False),       # any b, no gyro entry
        "dt is missing: V says": dict(use_dt=False),
        "dt is missing in the gyro's column": dict(gyro_dt=False),
        "each wheel contributes r / 2": dict(half=1.0),
        "cos and sin are swapped": dict(cs=True),
    }
    cases = ex._gyro_cases()
    for text, kw in mistakes.items():
        def wrong(*a, kw=kw):
            return _V_gyro(*a, **kw)
        fb = ex.check_input_jacobian_gyro(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        named_on_every_case(ex.check_input_jacobian_gyro, cases, _V_gyro, wrong, text, atol=1e-12)
    for three_by_two in (lambda x, dt, r: _V_gyro(x, dt, r)[:, :2], lambda x, dt, r: _G(x, dt),
                         lambda x, dt, r: _V(x, dt, r, 0.30)):
        fb = ex.check_input_jacobian_gyro(three_by_two)
        assert fb.status == "incorrect" and "shape (3, 2)" in fb.message, fb
        assert "gyro's omega_g" in fb.message


def test_gyro_check_catches_a_hard_coded_answer_and_explains_other_failures():
    V1 = _V_gyro(*ex._gyro_cases()[0])
    fb = ex.check_input_jacobian_gyro(lambda *a: V1)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    fb = ex.check_input_jacobian_gyro(lambda *a: _V_gyro(*a) + 0.01)        # no known mistake
    assert fb.status == "incorrect" and "expected" in fb.message and "got" in fb.message
    assert "0.1, 0.05" in fb.message
    fb = ex.check_input_jacobian_gyro(lambda *a: np.eye(2))
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = ex.check_input_jacobian_gyro(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


@pytest.mark.parametrize(
    "check",
    [ex.check_input_jacobian,
     ex.check_encoder_model,
     ex.check_encoder_jacobian,
     ex.check_input_jacobian_unequal,
     ex.check_input_jacobian_gyro],
    ids=lambda c: c.__name__,
)
@pytest.mark.parametrize("answer", [{}, object(), "H", [1, [2, 3]], np.full((3, 3), np.nan), (None, None)],
                         ids=["dict", "object", "str", "ragged", "nan", "pair of None"])
def test_checks_never_raise_on_an_answer_that_is_not_numbers(check, answer):
    fb = check(lambda *args: answer)
    assert fb.status == "incorrect" and fb.message, fb
