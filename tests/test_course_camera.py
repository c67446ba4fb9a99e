"""Notebook 06 (the camera, Eqs. 14-21): lessons.camera against hand values, filterpy, invariants; checks."""

import math

import numpy as np
import pytest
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
