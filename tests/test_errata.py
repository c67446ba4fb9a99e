"""The paper's printed forms, run next to the corrected ones, fail the way the errata say."""

import numpy as np

from lfteach import errata, pid, sensors
from lfteach.angles import angle_diff


def test_errata_are_numbered_one_to_eight():
    assert [e.number for e in errata.ERRATA] == list(range(1, 9))


def test_paper_encoder_model_spins_the_wheels_of_a_parked_robot():
    """Erratum 2: the printed H makes wheel speeds a function of the heading."""
    parked = np.array([3.0, 4.0, 1.0])
    assert np.abs(errata.paper_encoder_model(parked)).max() == 1.0
    # the corrected design-b model: a parked robot (v = omega = 0) has still wheels,
    # whatever its heading
    for theta in (-3.0, 0.0, 1.0, 2.5):
        np.testing.assert_array_equal(
            sensors.encoder_model([3.0, 4.0, theta, 0.0, 0.0], 0.05, 0.3), [0.0, 0.0])


def test_unwrapped_bearing_residual_jumps_by_two_pi():
    """Erratum 4: across +/-pi the printed residual is ~2 pi; the wrapped one is small."""
    z, zp = np.array([3.0, -np.pi + 0.02]), np.array([3.0, np.pi - 0.02])
    assert abs(errata.paper_bearing_residual(z, zp)[1]) > 6.2
    assert sensors.camera_residual(z, zp)[1] == angle_diff(z[1], zp[1])
    assert abs(sensors.camera_residual(z, zp)[1] - 0.04) < 1e-12


def _gap_after(error_fn, d0, steps=300, dt=0.1, kp=1.0, v_leader=1.0, d_des=2.0):
    """1-D follower: the gap changes at v_leader - u, with u = v_leader + kp e."""
    d = d0
    for _ in range(steps):
        u = v_leader + kp * error_fn(d_des, d)
        d += (v_leader - u) * dt
    return d


def test_paper_pid_sign_lets_a_too_far_follower_fall_behind():
    """Erratum 7: with e = d_desired - d_actual (Eq. 24) the gap grows; corrected, it closes."""
    far = _gap_after(errata.paper_pid_error, 3.0, steps=50)
    assert far > 50.0
    corrected = _gap_after(lambda dd, da: da - dd, 3.0)
    assert abs(corrected - 2.0) < 1e-3
    # the library's controller closes the same gap
    cfg = pid.PIDConfig(kp=1.0)
    state, d = pid.pid_init(cfg), 3.0
    for _ in range(300):
        state, terms = pid.distance_keeping_step(cfg, state, 2.0, d, 1.0, 0.1)
        d += (1.0 - terms.u) * 0.1
    assert abs(d - 2.0) < 1e-3


def test_paper_camera_jacobian_differs_only_in_dalpha_dx(rng):
    x = np.column_stack([rng.uniform(0, 50, (50, 2)), rng.uniform(-3, 3, 50)])
    lead = x[:, :2] + rng.uniform(1, 5, (50, 2))
    diff = errata.paper_camera_jacobian(x, lead) - sensors.camera_jacobian(x, lead)
    mask = np.zeros((2, 3), bool)
    mask[1, 0] = True
    assert (diff[:, ~mask] == 0).all()
    np.testing.assert_allclose(diff[:, 1, 0], -2 * sensors.camera_jacobian(x, lead)[:, 1, 0])
