"""Dead reckoning (§II): trajectory integration and the open-loop growth of P."""

import numpy as np
import pytest

from lfteach import dead_reckoning as dr
from lfteach.kinematics import body_to_wheel, unicycle_exact_step, unicycle_step
from lfteach.sensors import read_encoders

R_WHEEL, B_WHEEL, DT = 0.05, 0.30, 0.1


def test_integration_equals_stepping_the_model(rng):
    w = rng.uniform(5, 25, (50, 2))
    xs = dr.integrate_encoders([1.0, 2.0, 0.3], w, DT, R_WHEEL, B_WHEEL)
    x = np.array([1.0, 2.0, 0.3])
    for k in range(50):
        v = R_WHEEL * (w[k, 0] + w[k, 1]) / 2
        om = R_WHEEL * (w[k, 1] - w[k, 0]) / B_WHEEL
        x = unicycle_step(x, [v, om], DT)
        np.testing.assert_allclose(xs[k + 1], x, atol=1e-12)


def test_noise_free_encoders_follow_a_circle():
    wl, wr = body_to_wheel(1.0, 0.1, R_WHEEL, B_WHEEL)
    xs = dr.integrate_encoders([0.0, 0.0, 0.0], np.tile([wl, wr], (100, 1)), 0.01, R_WHEEL, B_WHEEL)
    exact = unicycle_exact_step([0.0, 0.0, 0.0], [1.0, 0.1], 1.0)
    np.testing.assert_allclose(xs[-1], exact, atol=1e-3)   # Euler error at dt = 0.01 s


def test_covariance_matches_monte_carlo_drift(rng):
    """P from dead_reckon is the spread of many noisy dead-reckoned runs (first order)."""
    n_steps, n_runs, sigma = 100, 4000, 0.5
    wl, wr = body_to_wheel(1.0, 0.2, R_WHEEL, B_WHEEL)
    w_true = np.tile([wl, wr], (n_steps, 1))
    x0 = np.array([10.0, 10.0, 0.5])
    truth = dr.integrate_encoders(x0, w_true, DT, R_WHEEL, B_WHEEL)
    readings = read_encoders(np.broadcast_to(w_true[:, None, :], (n_steps, n_runs, 2)), rng,
                             noise_std=sigma)
    runs = dr.integrate_encoders(np.broadcast_to(x0, (n_runs, 3)), readings, DT, R_WHEEL, B_WHEEL)
    err = runs - truth[:, None, :]
    err[..., 2] = (err[..., 2] + np.pi) % (2 * np.pi) - np.pi
    model = dr.dead_reckon(x0, np.zeros((3, 3)), w_true, DT, R_WHEEL, B_WHEEL, sigma)
    for k in (20, 50, 100):
        mc = np.cov(err[k].T)
        np.testing.assert_allclose(np.diag(mc), np.diag(model.Ps[k]), rtol=0.1)


def test_drift_grows_without_bound(rng):
    wl, wr = body_to_wheel(1.0, 0.0, R_WHEEL, B_WHEEL)
    model = dr.dead_reckon([0.0, 0.0, 0.0], np.diag([0.01, 0.01, 1e-4]),
                           np.tile([wl, wr], (600, 1)), DT, R_WHEEL, B_WHEEL, 0.05)
    logdet = np.linalg.slogdet(model.Ps)[1]
    assert (np.diff(logdet) >= -1e-12).all()            # det F = 1, Q >= 0
    lateral = model.Ps[:, 1, 1]
    assert lateral[600] > 10 * lateral[60]              # heading error turns into position error


def test_batch_of_robots(rng):
    w = rng.uniform(5, 25, (30, 4, 2))
    x0 = rng.uniform(0, 10, (4, 3))
    xs = dr.integrate_encoders(x0, w, DT, R_WHEEL, B_WHEEL)
    assert xs.shape == (31, 4, 3)
    for i in range(4):
        np.testing.assert_allclose(xs[:, i], dr.integrate_encoders(x0[i], w[:, i], DT, R_WHEEL, B_WHEEL),
                                   atol=1e-14)


@pytest.mark.parametrize(
    "kwargs,field",
    [(dict(x0=[0.0, 0.0]), "x0"), (dict(wheel_speeds=np.ones(2)), "wheel_speeds"),
     (dict(wheel_speeds=[[np.nan, 1.0]]), "wheel_speeds"), (dict(dt=0.0), "dt"),
     (dict(P0=-np.eye(3)), "P0"), (dict(encoder_noise_std=-1.0), "encoder_noise_std")],
)
def test_bad_input_names_the_field(kwargs, field):
    args = dict(x0=[0.0, 0.0, 0.0], P0=np.eye(3), wheel_speeds=np.ones((5, 2)), dt=DT,
                wheel_radius=R_WHEEL, wheel_base=B_WHEEL, encoder_noise_std=0.05)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"^{field}"):
        dr.dead_reckon(**args)
