"""Notebook 06 (the camera, Eqs. 14-21): lessons.camera against hand values, filterpy, invariants; checks."""

import math

import numpy as np
import pytest
from exercise_cases import named_on_every_case, only_on
from filterpy.kalman import ExtendedKalmanFilter

from lfteach import errata
from lfteach.angles import wrap_angle
from lfteach.exercises import camera as ex
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.lessons import camera
from lfteach.sensors import (
    camera_jacobian,
    camera_model,
    camera_residual,
    encoder_process_noise,
    encoder_to_body,
    noise_covariance,
)
from lfteach.testing import numerical_jacobian

# ------------------------------------------------------------------------- the geometry


def test_geometry_by_hand_on_a_3_4_5_triangle():
    g = camera.camera_geometry(1.0, 2.0, 0.5, leader_x=4.0, leader_y=6.0)
    assert g.z[0] == pytest.approx(5.0)
    assert g.z[1] == pytest.approx(math.atan2(4.0, 3.0) - 0.5)
    # d alpha / d x = (y_l - y) / q = 4 / 25; the printed Eq. (18) says -4 / 25
    np.testing.assert_allclose(g.H, [[-0.6, -0.8, 0.0], [0.16, -0.12, -1.0]], atol=1e-12)
    np.testing.assert_allclose(g.H_numeric, g.H, atol=1e-7)
    np.testing.assert_allclose(g.H_printed, [[-0.6, -0.8, 0.0], [-0.16, -0.12, -1.0]], atol=1e-12)


def test_geometry_wraps_heading_and_bearing_and_differences_across_the_cut():
    # leader behind the follower, bearing near +pi: the finite differences must be wrapped too
    g = camera.camera_geometry(30.0, 25.0, 4 * np.pi, leader_x=26.0, leader_y=25.01)
    assert g.x[2] == pytest.approx(0.0, abs=1e-12)
    assert -np.pi <= g.z[1] < np.pi and abs(abs(g.z[1]) - np.pi) < 0.01
    np.testing.assert_allclose(g.H_numeric, g.H, atol=1e-6)


@pytest.mark.parametrize(("kwargs", "field"), [({"x": np.nan}, "x"), ({"theta": np.inf}, "theta"),
                                               ({"x": 25.0, "y": 26.0}, "x and y")])
def test_geometry_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        camera.camera_geometry(**kwargs)


# ---------------------------------------------------------------------- the circle drive


def test_noise_free_circle_keeps_both_robots_on_the_discrete_circle():
    d = camera.simulate_circle(duration=20.0, encoder_std=0.0, range_std=0.0, bearing_std=0.0,
                               slip_std=(0.0, 0.0, 0.0))
    c = np.array(camera.CIRCLE_CENTRE)
    # an Euler step is a tangent: it leaves the circle by at most (v dt)^2 / (2 R) per step
    bound = len(d.camera) * 0.1**2 / (2 * 10.0)
    for robot in (d.leader, d.truth):
        assert np.abs(np.linalg.norm(robot[:, :2] - c, axis=1) - 10.0).max() <= bound
    # the follower is 3 m of arc (0.3 rad) behind: the chord is 2 R sin(0.15)
    np.testing.assert_allclose(d.camera[:, 0], 20.0 * math.sin(0.15), atol=0.02)
    # the camera reads the true range and bearing
    np.testing.assert_allclose(d.camera, camera_model(d.truth[1:], d.leader[1:, :2]), atol=1e-12)
    # and the leader is ahead to the left: half the chord angle
    np.testing.assert_allclose(d.camera[:, 1], 0.15, atol=0.01)


def test_circle_noise_has_the_stated_size():
    d = camera.simulate_circle(3, duration=60.0, range_std=0.1, bearing_std=0.02)
    err = d.camera - camera_model(d.truth[1:], d.leader[1:, :2])
    err[:, 1] = wrap_angle(err[:, 1])
    assert err[:, 0].std() == pytest.approx(0.1, rel=0.1)
    assert err[:, 1].std() == pytest.approx(0.02, rel=0.1)


@pytest.mark.parametrize(("kwargs", "field"), [({"radius": 0.0}, "radius"), ({"seed": -2}, "seed"),
                                               ({"slip_std": (0.1, 0.1)}, "slip_std"),
                                               ({"slip_std": (0.1, -0.1, 0.0)}, "slip_std")])
def test_circle_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        camera.simulate_circle(**kwargs)


# ---------------------------------------------------------------------- the follower EKF


class _UnicycleEKF(ExtendedKalmanFilter):
    def predict_x(self, u):
        self.x = unicycle_step(self.x, u, 0.1)


def test_follower_run_equals_filterpy_with_a_wrapped_residual():
    d = camera.simulate_circle(2, duration=15.0)
    run = camera.run_follower_ekf(d)
    ref = _UnicycleEKF(dim_x=3, dim_z=2)
    ref.x = d.truth[0] + np.array(camera.FOLLOWER_START_ERROR)
    ref.P = np.diag(camera.FOLLOWER_START_P)
    R = noise_covariance(0.05, np.radians(1.0))
    us = encoder_to_body(d.wheel_readings, 0.05, 0.30)
    for k, z in enumerate(d.camera):
        ref.F = unicycle_jacobian_x(ref.x, us[k], 0.1)
        ref.Q = encoder_process_noise(ref.x, 0.1, 0.05, 0.30, 0.05) + np.diag(np.square(d.slip_std))
        ref.predict(u=us[k])
        lead = d.leader[k + 1, :2]
        ref.update(z, camera_jacobian, camera_model, R=R, args=(lead,), hx_args=(lead,),
                   residual=camera_residual)
        ref.x[2] = wrap_angle(ref.x[2])
        np.testing.assert_allclose(run.estimates[k + 1], ref.x, atol=1e-9)
        np.testing.assert_allclose(run.Ps[k + 1], ref.P, atol=1e-10)


def test_corrected_jacobian_tracks_and_printed_one_loses_the_follower():
    for seed in range(3):
        d = camera.simulate_circle(seed)
        good = camera.run_follower_ekf(d)
        bad = camera.run_follower_ekf(d, errata.paper_camera_jacobian)
        late = d.ts > 10
        assert good.position_error[late].max() < 0.3
        assert np.abs(good.heading_error[late]).max() < np.radians(5)
        assert bad.position_error[late].max() > 3.0
        assert np.median(bad.position_error[late]) > 10 * np.median(good.position_error[late])
        np.testing.assert_allclose(good.position_error,
                                   np.hypot(*(good.estimates[:, :2] - d.truth[:, :2]).T))


def test_follower_rejects_a_jacobian_that_is_not_a_function():
    with pytest.raises(ValueError, match=r"^jacobian"):
        camera.run_follower_ekf(camera.simulate_circle(duration=1.0), jacobian=np.eye(3))


# --------------------------------------------------------------------------- the exercises


def _h_by_hand(x, lead):
    dx, dy = lead[0] - x[0], lead[1] - x[1]
    return np.array([math.sqrt(dx * dx + dy * dy), math.remainder(math.atan2(dy, dx) - x[2], 2 * math.pi)])


def _todo(*args):
    raise NotImplementedError


def test_camera_model_check():
    assert ex.check_camera_model(_h_by_hand).ok
    assert ex.check_camera_model(_todo).status == "not attempted"

    def raw(x, lead, f=np.arctan2, sign=1.0, theta=True):
        dx, dy = sign * (lead[0] - x[0]), sign * (lead[1] - x[1])
        return np.array([math.hypot(dx, dy), f(dy, dx) - (x[2] if theta else 0.0)])

    def wrapped(**kw):
        return lambda x, lead: np.array([_h_by_hand(x, lead)[0], wrap_angle(raw(x, lead, **kw)[1])])

    mistakes = {
        "not wrapped": raw,
        "y first": wrapped(f=lambda a, b: np.arctan2(b, a)),
        "subtract its heading": wrapped(theta=False),
        "wrong way": wrapped(sign=-1.0),
        "atan loses the quadrant": wrapped(f=lambda a, b: np.arctan(a / b)),
        "square root": lambda x, lead: np.array([raw(x, lead)[0] ** 2, wrap_angle(raw(x, lead)[1])]),
    }
    for text, fn in mistakes.items():
        fb = ex.check_camera_model(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)


def _h_bearing(f):
    def h(x, lead):
        return np.array([_h_by_hand(x, lead)[0], f(math.atan2(lead[1] - x[1], lead[0] - x[0]) - x[2])])
    return h


@pytest.mark.parametrize(
    ("bearing", "text"),
    [(lambda a: math.degrees(wrap_angle(a)), "the bearing is in degrees"),
     (math.degrees, "the bearing is in degrees"),
     (lambda a: math.degrees(a) % 360.0, "the bearing is in degrees"),
     (lambda a: a % (2 * math.pi), "wrapped to [0, 2 pi) instead of [-pi, pi)"),
     (lambda a: (a + 2 * math.pi) % (2 * math.pi), "wrapped to [0, 2 pi) instead of [-pi, pi)")],
)
def test_camera_model_check_names_degrees_and_a_bearing_in_0_to_2pi(bearing, text):
    wrong = _h_bearing(bearing)
    fb = ex.check_camera_model(wrong)
    assert fb.status == "incorrect" and text in fb.message, fb
    # and on every case where the mistake shows, not only the first one
    shown = [c for c in ex._model_cases() if not np.allclose(wrong(*c), _h_by_hand(*c))]
    assert len(shown) >= 2
    key = "[0, 2 pi)" if "2 pi" in text else text
    for case in shown:
        fb = ex.check_camera_model(only_on(case, wrong, _h_by_hand))
        assert fb.status == "incorrect" and key in fb.message, (case, fb)


def test_camera_jacobian_check():
    def by_hand(x, lead):
        dx, dy = lead[0] - x[0], lead[1] - x[1]
        q = dx * dx + dy * dy
        return np.array([[-dx / math.sqrt(q), -dy / math.sqrt(q), 0.0], [dy / q, -dx / q, -1.0]])

    assert ex.check_camera_jacobian(by_hand).ok
    assert ex.check_camera_jacobian(_todo).status == "not attempted"
    fb = ex.check_camera_jacobian(errata.paper_camera_jacobian)
    assert fb.status == "incorrect"
    assert "d alpha / d x is wrong" in fb.message and "sign is flipped" in fb.message
    assert "differentiate atan2(dy, dx) with respect to x again" in fb.message.lower()

    def changed(row, col, value):
        def H(x, lead):
            M = by_hand(x, lead)
            M[row, col] = value(M)
            return M
        return H

    cases = {
        "d alpha / d theta = -1": changed(1, 2, lambda M: 1.0),
        "does not depend on the heading": changed(0, 2, lambda M: 0.3),
        "moving towards the leader": changed(0, 0, lambda M: -M[0, 0]),
        "d(dy)/dy = -1": changed(1, 1, lambda M: -M[1, 1]),
    }
    for text, fn in cases.items():
        fb = ex.check_camera_jacobian(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_camera_jacobian(lambda x, lead: by_hand(x, lead)[:, :2])
    assert fb.status == "incorrect" and "shape" in fb.message


def test_bearing_residual_check():
    def by_hand(z, zp):
        return np.array([z[0] - zp[0], math.remainder(z[1] - zp[1], 2 * math.pi)])

    assert ex.check_bearing_residual(by_hand).ok
    assert ex.check_bearing_residual(_todo).status == "not attempted"
    mistakes = {
        "not wrapped": errata.paper_bearing_residual,
        "leave the range difference alone": lambda z, zp: wrap_angle(np.subtract(z, zp)),
        "measured minus predicted": lambda z, zp: -by_hand(z, zp),
    }
    for text, fn in mistakes.items():
        fb = ex.check_bearing_residual(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    # the absolute value of a residual, of either component or both, on every case where it shows
    absolute = {
        "both": lambda z, zp: np.abs(by_hand(z, zp)),
        "range": lambda z, zp: np.array([abs(z[0] - zp[0]), by_hand(z, zp)[1]]),
        "bearing": lambda z, zp: np.array([z[0] - zp[0], abs(by_hand(z, zp)[1])]),
    }
    for which, fn in absolute.items():
        fb = ex.check_bearing_residual(fn)
        assert fb.status == "incorrect" and "this is an absolute value" in fb.message, (which, fb)
        shown = [c for c in ex._RESIDUAL_CASES if not np.allclose(fn(*c), by_hand(*c))]
        assert len(shown) >= 2, which
        for case in shown:
            fb = ex.check_bearing_residual(only_on(case, fn, by_hand))
            assert fb.status == "incorrect" and "this is an absolute value" in fb.message, (which, case, fb)
    fb = ex.check_bearing_residual(lambda z, zp: np.abs(np.subtract(z, zp)))
    assert "this is an absolute value" in fb.message and "not wrapped" in fb.message, fb
    # no known mistake: the case, expected against got
    fb = ex.check_bearing_residual(lambda z, zp: by_hand(z, zp) + [0.0, 0.1])
    assert fb.status == "incorrect" and "expected" in fb.message and "got" in fb.message
    assert "3.13159" in fb.message


# ------------------------------------------------------------------ the transfer exercises


def _offset_by_fd(x, lead, a):
    def h(s):
        c = np.array([s[0] + a * math.cos(s[2]), s[1] + a * math.sin(s[2]), s[2]])
        return _h_by_hand(c, lead)
    return numerical_jacobian(h, np.asarray(x, dtype=float), angular_outputs=(1,))


def _offset(x, lead, a, *, centre_xy=False, theta="right", printed=False):
    """The off-centre camera's Jacobian by hand, with the mistakes a learner makes switched on."""
    c, s = math.cos(x[2]), math.sin(x[2])
    cx, cy = x[0] + a * c, x[1] + a * s
    dx, dy = lead[0] - cx, lead[1] - cy
    q = dx * dx + dy * dy
    d = math.sqrt(q)
    lever = {"right": 1.0, "flipped": -1.0, "axle": 0.0}.get(theta, 1.0)
    d_th = lever * (dx * a * s - dy * a * c) / d
    a_th = lever * (-dx * a * c - dy * a * s) / q + (0.0 if theta == "no -1" else -1.0)
    if centre_xy:
        dx, dy = lead[0] - x[0], lead[1] - x[1]
        q = dx * dx + dy * dy
        d = math.sqrt(q)
    return np.array([[-dx / d, -dy / d, d_th], [(-dy if printed else dy) / q, -dx / q, a_th]])


OFFSET_MISTAKES = {
    "Jacobian of a camera on the axle": dict(centre_xy=True, theta="axle"),
    "still the axle camera's [0, -1]": dict(theta="axle"),
    "use the axle's line of sight": dict(centre_xy=True),
    "lever-arm terms of the theta column have the wrong sign": dict(theta="flipped"),
    "the -1 of Eq. (20) is missing": dict(theta="no -1"),
    "printed Eq. (18)": dict(printed=True),
}


def test_offset_camera_model_and_its_reference_jacobian():
    x, lead = np.array([1.0, 2.0, 0.7]), np.array([6.0, 4.0])
    np.testing.assert_allclose(ex.offset_camera_model(x, lead, 0.0), camera_model(x, lead), atol=1e-15)
    c = x[:2] + 0.5 * np.array([math.cos(0.7), math.sin(0.7)])
    assert ex.offset_camera_model(x, lead, 0.5)[0] == pytest.approx(math.dist(c, lead))
    for case in ex._offset_cases():
        np.testing.assert_allclose(ex._offset_reference(*case), _offset_by_fd(*case), atol=1e-7)
        np.testing.assert_allclose(_offset(*case), _offset_by_fd(*case), atol=1e-7)
        assert case[1][1] != case[0][1]                        # Delta y != 0: erratum 1 can show


def test_offset_camera_jacobian_check():
    assert ex.check_offset_camera_jacobian(_offset_by_fd).ok
    assert ex.check_offset_camera_jacobian(_todo).status == "not attempted"
    assert ex.check_offset_camera_jacobian(None).status == "not attempted"
    for text, kw in OFFSET_MISTAKES.items():
        def wrong(*a, kw=kw):
            return _offset(*a, **kw)
        fb = ex.check_offset_camera_jacobian(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        assert "camera" in fb.message and "m ahead" in fb.message
        named_on_every_case(ex.check_offset_camera_jacobian, ex._offset_cases(), _offset, wrong, text)


def test_offset_camera_check_catches_a_hard_coded_answer_and_explains_other_failures():
    H1 = _offset(*ex._offset_cases()[0])
    fb = ex.check_offset_camera_jacobian(lambda *a: H1)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    fb = ex.check_offset_camera_jacobian(lambda *a: _offset(*a) * [[1.0, 1.0, 1.0], [1.0, 1.2, 1.0]])
    assert fb.status == "incorrect" and "d alpha / d y" in fb.message and "at x = [20." in fb.message, fb
    fb = ex.check_offset_camera_jacobian(lambda *a: _offset(*a)[:, :2])
    assert fb.status == "incorrect" and "shape" in fb.message and "2x3" in fb.message
    fb = ex.check_offset_camera_jacobian(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def _marker_by_fd(x, lead):
    def h(s):
        dx, dy = lead[0] - s[0], lead[1] - s[1]
        c, sn = math.cos(s[2]), math.sin(s[2])
        return np.array([c * dx + sn * dy, -sn * dx + c * dy])
    return numerical_jacobian(h, np.asarray(x, dtype=float))


def _marker(x, lead, *, transpose=False, whole_model_transposed=False, sign=1.0, theta=1.0):
    c, s = math.cos(x[2]), math.sin(x[2])
    dx, dy = lead[0] - x[0], lead[1] - x[1]
    if whole_model_transposed:                  # h = R(theta) [dx, dy] differentiated correctly
        return np.array([[-c, s, -s * dx - c * dy], [-s, -c, c * dx - s * dy]])
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    block = np.array([[-c, -s], [s, -c]])
    if transpose:
        block = block.T
    return np.column_stack([sign * block, theta * np.array([y_r, -x_r])])


MARKER_MISTAKES = {
    "the rotation is transposed": dict(transpose=True),
    "rotation is transposed: the line of sight": dict(whole_model_transposed=True),
    "the x and y columns have the wrong sign": dict(sign=-1.0),
    "the theta column is not zero": dict(theta=0.0),
    "the theta column has the wrong sign": dict(theta=-1.0),
}


def test_marker_model_by_hand():
    # facing north (theta = pi/2): a leader 3 m north and 1 m west is 3 m ahead and 1 m to the left
    np.testing.assert_allclose(ex.marker_model([1.0, 1.0, math.pi / 2], [0.0, 4.0]), [3.0, 1.0], atol=1e-12)
    x, lead = np.array([2.0, -1.0, 0.4]), np.array([5.0, 3.0])
    assert np.hypot(*ex.marker_model(x, lead)) == pytest.approx(camera_model(x, lead)[0])
    bearing = math.atan2(*ex.marker_model(x, lead)[::-1])
    assert bearing == pytest.approx(camera_model(x, lead)[1])
    for case in ex._marker_cases():
        np.testing.assert_allclose(ex._marker_reference(*case), _marker_by_fd(*case), atol=1e-7)


def test_marker_jacobian_check():
    assert ex.check_marker_jacobian(_marker_by_fd).ok
    assert ex.check_marker_jacobian(_marker).ok
    assert ex.check_marker_jacobian(_todo).status == "not attempted"
    assert ex.check_marker_jacobian(None).status == "not attempted"
    for text, kw in MARKER_MISTAKES.items():
        def wrong(*a, kw=kw):
            return _marker(*a, **kw)
        fb = ex.check_marker_jacobian(wrong)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
        named_on_every_case(ex.check_marker_jacobian, ex._marker_cases(), _marker, wrong, text)


def test_marker_check_catches_a_hard_coded_answer_and_explains_other_failures():
    H1 = _marker(*ex._marker_cases()[0])
    fb = ex.check_marker_jacobian(lambda *a: H1)
    assert fb.status == "incorrect" and "same as for test case 1" in fb.message, fb
    fb = ex.check_marker_jacobian(lambda *a: _marker(*a) * 1.5)
    assert fb.status == "incorrect" and "d x_r / d x" in fb.message and "leader at [25., 26.]" in fb.message
    fb = ex.check_marker_jacobian(lambda *a: _marker(*a).T)
    assert fb.status == "incorrect" and "shape" in fb.message and "2x3" in fb.message
    fb = ex.check_marker_jacobian(lambda *a: "H")
    assert fb.status == "incorrect"


@pytest.mark.parametrize(
    "check",
    [ex.check_camera_model,
     ex.check_camera_jacobian,
     ex.check_bearing_residual,
     ex.check_offset_camera_jacobian,
     ex.check_marker_jacobian],
    ids=lambda c: c.__name__,
)
@pytest.mark.parametrize("answer", [{}, object(), "H", [1, [2, 3]], np.full((3, 3), np.nan), (None, None)],
                         ids=["dict", "object", "str", "ragged", "nan", "pair of None"])
def test_checks_never_raise_on_an_answer_that_is_not_numbers(check, answer):
    fb = check(lambda *args: answer)
    assert fb.status == "incorrect" and fb.message, fb
