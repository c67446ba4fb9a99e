"""Differential-drive kinematics, Eqs. (1)-(2), checked against exact solutions."""

import numpy as np
import pytest

from lfteach import kinematics as k

R_WHEEL, B_WHEEL = 0.05, 0.30


def test_wheel_body_round_trip(rng):
    wl, wr = rng.uniform(-30, 30, (2, 500))
    v, w = k.wheel_to_body(wl, wr, R_WHEEL, B_WHEEL)
    wl2, wr2 = k.body_to_wheel(v, w, R_WHEEL, B_WHEEL)
    np.testing.assert_allclose(wl2, wl, atol=1e-12)
    np.testing.assert_allclose(wr2, wr, atol=1e-12)


def test_wheel_to_body_physics():
    # equal wheels: straight, v = r omega
    assert k.wheel_to_body(10.0, 10.0, R_WHEEL, B_WHEEL) == pytest.approx((0.5, 0.0))
    # opposite wheels: spin in place, counter-clockwise when the right wheel is faster
    v, w = k.wheel_to_body(-10.0, 10.0, R_WHEEL, B_WHEEL)
    assert v == pytest.approx(0.0) and w == pytest.approx(2 * 0.5 / B_WHEEL)
    # a turn of radius rho: the outer wheel travels (rho + b/2) / (rho - b/2) times farther
    rho = 2.0
    wl, wr = k.body_to_wheel(1.0, 1.0 / rho, R_WHEEL, B_WHEEL)
    assert wr / wl == pytest.approx((rho + B_WHEEL / 2) / (rho - B_WHEEL / 2))


def test_derivative_matches_step_for_small_dt(rng):
    for _ in range(50):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-3, 3)])
        u = rng.uniform(-1, 1, 2)
        dt = 1e-7
        num = (k.unicycle_step(x, u, dt) - x) / dt
        np.testing.assert_allclose(num, k.unicycle_derivative(x, u), atol=1e-6)


def test_euler_equals_exact_on_a_straight_line(rng):
    for _ in range(20):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        u = np.array([rng.uniform(-2, 2), 0.0])
        np.testing.assert_allclose(k.unicycle_step(x, u, 0.7), k.unicycle_exact_step(x, u, 0.7),
                                   atol=1e-12)


def test_exact_step_is_a_circle():
    """Constant v, omega: the robot stays on a circle of radius v/omega around a fixed centre."""
    x = np.array([3.0, -1.0, 0.4])
    v, w = 1.2, 0.3
    centre = x[:2] + (v / w) * np.array([-np.sin(x[2]), np.cos(x[2])])
    for t in np.linspace(0.1, 30, 40):
        xt = k.unicycle_exact_step(x, [v, w], t)
        assert np.linalg.norm(xt[:2] - centre) == pytest.approx(v / w, abs=1e-12)
        assert xt[2] == pytest.approx(k.wrap_angle(x[2] + w * t), abs=1e-12)


def test_euler_error_shrinks_like_dt():
    """Global error of Eq. (2) over a fixed time is first order in dt (local error dt^2)."""
    x0, u, T = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.5]), 4.0
    exact = k.unicycle_exact_step(x0, u, T)
    errors = []
    for n in (40, 80, 160, 320):
        x = x0
        for _ in range(n):
            x = k.unicycle_step(x, u, T / n)
        errors.append(np.linalg.norm(x[:2] - exact[:2]))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.05)


def test_heading_is_wrapped_after_a_step():
    x = k.unicycle_step([0.0, 0.0, np.pi - 0.01], [0.0, 1.0], 0.1)
    assert x[2] == pytest.approx(-np.pi + 0.09)


def test_batch_equals_single(rng):
    xs = np.column_stack([rng.uniform(0, 50, (100, 2)), rng.uniform(-np.pi, np.pi, 100)])
    us = rng.uniform(-1, 1, (100, 2))
    for fn in (k.unicycle_step, k.unicycle_jacobian_x, k.unicycle_jacobian_u, k.unicycle_exact_step):
        batch = fn(xs, us, 0.1)
        for i in range(0, 100, 7):
            np.testing.assert_allclose(batch[i], fn(xs[i], us[i], 0.1), rtol=0, atol=1e-15)
    # one input broadcast over many poses
    np.testing.assert_allclose(k.unicycle_step(xs, us[0], 0.1)[3], k.unicycle_step(xs[3], us[0], 0.1),
                               atol=1e-15)


@pytest.mark.parametrize("dt", [0.0, -0.1, np.nan, np.inf, "0.1", None])
def test_dt_validation(dt):
    """Case 16: dt <= 0, NaN, inf or not a number gives a clear error naming dt."""
    with pytest.raises(ValueError, match=r"^dt "):
        k.unicycle_step([0.0, 0.0, 0.0], [1.0, 0.0], dt)
    with pytest.raises(ValueError, match=r"^dt "):
        k.unicycle_jacobian_x([0.0, 0.0, 0.0], [1.0, 0.0], dt)


@pytest.mark.parametrize("field,args", [("wheel_radius", (0.0, 0.3)), ("wheel_base", (0.05, -1.0)),
                                        ("wheel_radius", (np.nan, 0.3))])
def test_geometry_validation(field, args):
    with pytest.raises(ValueError, match=f"^{field} "):
        k.wheel_to_body(1.0, 1.0, *args)
    with pytest.raises(ValueError, match=f"^{field} "):
        k.body_to_wheel(1.0, 1.0, *args)
