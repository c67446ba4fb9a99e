"""Every analytic Jacobian against central finite differences (reliability case 1)."""

import numpy as np
import pytest

from lfteach import errata, kinematics, sensors
from lfteach.testing import JacobianMismatch, check_jacobian, numerical_jacobian

R_WHEEL, B_WHEEL, DT = 0.05, 0.30, 0.1


@pytest.fixture
def inputs(rng, poses):
    n = len(poses)
    return np.column_stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n)])


def test_unicycle_jacobian_x(poses, inputs):
    for x, u in zip(poses, inputs, strict=True):
        check_jacobian(kinematics.unicycle_step, kinematics.unicycle_jacobian_x, x,
                       args=(u, DT), angular_outputs=(2,))


def test_unicycle_jacobian_u(poses, inputs):
    for x, u in zip(poses, inputs, strict=True):
        check_jacobian(lambda uu, xx: kinematics.unicycle_step(xx, uu, DT),
                       lambda uu, xx: kinematics.unicycle_jacobian_u(xx, uu, DT), u,
                       args=(x,), angular_outputs=(2,))


def test_det_F_is_one(poses, inputs):
    F = kinematics.unicycle_jacobian_x(poses, inputs, DT)
    np.testing.assert_allclose(np.linalg.det(F), 1.0, atol=1e-12)


def test_wheel_jacobian(rng):
    W = kinematics.wheel_jacobian(R_WHEEL, B_WHEEL)
    for w in rng.uniform(-30, 30, (200, 2)):
        num = numerical_jacobian(
            lambda ww: np.array(kinematics.wheel_to_body(ww[0], ww[1], R_WHEEL, B_WHEEL)), w)
        np.testing.assert_allclose(W, num, atol=1e-8)


def test_encoder_input_jacobian(poses, rng):
    """V = d f / d[omega_l, omega_r] for the odometry design (erratum 2a)."""
    wheels = rng.uniform(-30, 30, (len(poses), 2))

    def f(w, x):
        return kinematics.unicycle_step(x, sensors.encoder_to_body(w, R_WHEEL, B_WHEEL), DT)

    for x, w in zip(poses, wheels, strict=True):
        check_jacobian(f, lambda w, x: sensors.encoder_input_jacobian(x, DT, R_WHEEL, B_WHEEL),
                       w, args=(x,), angular_outputs=(2,))


def test_unicycle_cv_jacobian(poses, inputs):
    states = np.column_stack([poses, inputs])
    for x in states:
        check_jacobian(kinematics.unicycle_cv_step, kinematics.unicycle_cv_jacobian, x,
                       args=(DT,), angular_outputs=(2,))


def test_gps_jacobian(poses):
    for n in (3, 5):
        for x in np.column_stack([poses, np.ones((len(poses), 2))])[:, :n]:
            check_jacobian(sensors.gps_model, sensors.gps_jacobian, x)


def test_encoder_jacobian(poses, inputs):
    for x in np.column_stack([poses, inputs]):
        check_jacobian(sensors.encoder_model, sensors.encoder_jacobian, x,
                       args=(R_WHEEL, B_WHEEL))


def test_camera_jacobian(poses, leaders):
    assert (np.abs(leaders[:, 1] - poses[:, 1]) > 1e-3).all()  # dy != 0 everywhere
    for x, lxy in zip(poses, leaders, strict=True):
        check_jacobian(sensors.camera_model, sensors.camera_jacobian, x, args=(lxy,),
                       angular_outputs=(1,), output_names=("d", "alpha"),
                       input_names=("x", "y", "theta"))


def test_camera_jacobian_augmented_state(poses, leaders, inputs):
    for x, lxy in zip(np.column_stack([poses, inputs]), leaders, strict=True):
        check_jacobian(sensors.camera_model, sensors.camera_jacobian, x, args=(lxy,),
                       angular_outputs=(1,))


def test_camera_jacobian_leader(poses, leaders):
    for x, lxy in zip(poses, leaders, strict=True):
        check_jacobian(lambda lead, xx: sensors.camera_model(xx, lead),
                       lambda lead, xx: sensors.camera_jacobian_leader(xx, lead), lxy, args=(x,),
                       angular_outputs=(1,))


def test_paper_dalpha_dx_fails_the_check(poses, leaders):
    """Erratum 1, demonstrated: the printed Eq. (18) fails the finite-difference check."""
    failures = 0
    for x, lxy in zip(poses, leaders, strict=True):
        with pytest.raises(JacobianMismatch) as info:
            check_jacobian(sensors.camera_model, errata.paper_camera_jacobian, x, args=(lxy,),
                           angular_outputs=(1,), output_names=("d", "alpha"),
                           input_names=("x", "y", "theta"))
        assert (info.value.row, info.value.col) == (1, 0)
        assert "d alpha / d x" in str(info.value) and "sign is flipped" in str(info.value)
        failures += 1
    assert failures == len(poses)


def test_paper_dalpha_dx_is_invisible_straight_ahead():
    """With the leader straight ahead along +x (dy = 0) the printed form happens to be right."""
    x = np.array([1.0, 2.0, 0.0])
    lxy = np.array([4.0, 2.0])
    np.testing.assert_allclose(errata.paper_camera_jacobian(x, lxy),
                               sensors.camera_jacobian(x, lxy), atol=1e-15)
    check_jacobian(sensors.camera_model, errata.paper_camera_jacobian, x, args=(lxy,),
                   angular_outputs=(1,))


def test_jacobians_broadcast_over_a_batch(poses, leaders, inputs):
    """A batch gives the same numbers as its samples one at a time."""
    Hb = sensors.camera_jacobian(poses, leaders)
    Fb = kinematics.unicycle_jacobian_x(poses, inputs, DT)
    Vb = sensors.encoder_input_jacobian(poses, DT, R_WHEEL, B_WHEEL)
    for k in range(0, len(poses), 17):
        np.testing.assert_array_equal(Hb[k], sensors.camera_jacobian(poses[k], leaders[k]))
        np.testing.assert_array_equal(Fb[k], kinematics.unicycle_jacobian_x(poses[k], inputs[k], DT))
        np.testing.assert_array_equal(Vb[k], sensors.encoder_input_jacobian(poses[k], DT, R_WHEEL, B_WHEEL))
