"""Notebook 02 (dead reckoning): the Monte Carlo spread against closed forms, and the exercise checks."""

import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from lfteach.angles import wrap_angle
from lfteach.dead_reckoning import integrate_encoders
from lfteach.exercises import dead_reckoning as ex
from lfteach.lessons import dead_reckoning as les

R, B, SIGMA = 0.05, 0.30, 0.05
SIGMA_OMEGA = math.sqrt(2) * R * SIGMA / B     # omega = r (wr - wl) / b: two independent readings
SIGMA_V = R * SIGMA / math.sqrt(2)             # v = r (wl + wr) / 2


def lateral_variance(k, v, dt, sigma_omega):
    """Straight drive: y_k = v dt sum_{j<k} theta_j and theta_j = dt sum_{i<j} eps_i (linear in eps)."""
    return v**2 * dt**4 * sigma_omega**2 * (k - 1) * k * (2 * k - 1) / 6


def test_predicted_covariance_of_a_straight_drive_has_the_closed_form():
    s = les.dead_reckoning_spread(noise_std=SIGMA, duration=30.0, speed=0.5, n_runs=2)
    k = np.arange(len(s.ts))
    np.testing.assert_allclose(s.Ps[:, 2, 2], k * 0.1**2 * SIGMA_OMEGA**2, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(s.Ps[:, 0, 0], k * 0.1**2 * SIGMA_V**2, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(s.Ps[:, 1, 1], lateral_variance(k, 0.5, 0.1, SIGMA_OMEGA), rtol=1e-9,
                               atol=1e-18)
    # heading like sqrt(N), sideways like N^1.5
    slope_th = np.polyfit(np.log(k[100:]), np.log(np.sqrt(s.Ps[100:, 2, 2])), 1)[0]
    slope_y = np.polyfit(np.log(k[100:]), np.log(np.sqrt(s.Ps[100:, 1, 1])), 1)[0]
    assert slope_th == pytest.approx(0.5, abs=1e-9)
    assert slope_y == pytest.approx(1.5, abs=0.01)


def test_truth_is_the_noise_free_drive():
    s = les.dead_reckoning_spread(duration=10.0, speed=0.5, turn_rate=0.2, n_runs=3)
    np.testing.assert_allclose(s.wheel_speeds, [(0.5 - 0.2 * B / 2) / R, (0.5 + 0.2 * B / 2) / R])
    np.testing.assert_allclose(s.truth, integrate_encoders(np.zeros(3), np.tile(s.wheel_speeds, (100, 1)),
                                                           0.1, R, B))
    np.testing.assert_allclose(s.truth[-1, 2], 2.0)
    np.testing.assert_allclose(s.ts, 0.1 * np.arange(101))


def test_monte_carlo_agrees_with_the_prediction_sideways_and_in_heading():
    s = les.dead_reckoning_spread(noise_std=SIGMA, duration=30.0, n_runs=2000, seed=3)
    # the sample variance of 2000 runs has a relative standard error of sqrt(2 / 1999) ~ 3%
    for i in (1, 2):
        assert s.mc_cov[-1, i, i] == pytest.approx(s.Ps[-1, i, i], rel=0.12)
    # the sample covariance is an independent computation: check it by hand at one step
    e = s.runs[150] - s.truth[150]
    np.testing.assert_allclose(s.mc_cov[150], np.cov(e.T), rtol=1e-12, atol=1e-18)
    # 3-sigma ellipse of the predicted position block holds ~98.9% of the runs (chi^2, 2 dof)
    e = s.runs[-1, :, :2] - s.truth[-1, :2]
    d2 = np.einsum("ni,ij,nj->n", e, np.linalg.inv(s.Ps[-1, :2, :2]), e)
    # the along-track spread is larger than linearised (second order in the heading): fewer inside
    assert 0.9 < np.mean(d2 <= 9.0) <= 1.0


def test_heading_errors_are_wrapped_in_the_sample_covariance():
    # a drive that crosses the +/-pi cut: a wrapped error stays small, an unwrapped one would be ~2 pi
    s = les.dead_reckoning_spread(noise_std=SIGMA, duration=33.0, speed=0.5, turn_rate=0.1, n_runs=50)
    assert np.abs(s.truth[:, 2]).max() > 3.0
    assert np.sqrt(s.mc_cov[:, 2, 2]).max() < 0.1
    assert s.runs[..., 2].min() >= -np.pi and s.runs[..., 2].max() < np.pi


def test_no_noise_no_spread_and_the_seed_decides_the_noise():
    quiet = les.dead_reckoning_spread(noise_std=0.0, duration=5.0, n_runs=4)
    np.testing.assert_array_equal(quiet.runs, np.broadcast_to(quiet.truth[:, None], quiet.runs.shape))
    np.testing.assert_array_equal(quiet.Ps, 0.0)
    a = les.dead_reckoning_spread(duration=5.0, n_runs=4, seed=7)
    b = les.dead_reckoning_spread(duration=5.0, n_runs=4, seed=7)
    c = les.dead_reckoning_spread(duration=5.0, n_runs=4, seed=8)
    np.testing.assert_array_equal(a.runs, b.runs)
    assert not np.array_equal(a.runs, c.runs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"noise_std": -0.1}, "noise_std"),
        ({"noise_std": np.nan}, "noise_std"),
        ({"duration": 0.0}, "duration"),
        ({"duration": 0.01}, "duration"),
        ({"duration": 1e5}, "duration"),
        ({"speed": np.inf}, "speed"),
        ({"turn_rate": "left"}, "turn_rate"),
        ({"dt": -0.1}, "dt"),
        ({"n_runs": 1}, "n_runs"),
        ({"n_runs": 10.0}, "n_runs"),
        ({"seed": -1}, "seed"),
        ({"wheel_radius": 0.0}, "wheel_radius"),
    ],
)
def test_spread_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        les.dead_reckoning_spread(**kwargs)


def test_the_spread_figure_draws_the_runs_and_both_ellipses_with_every_axis_labelled():
    spread = les.dead_reckoning_spread(duration=5.0, n_runs=40)
    fig = Figure()
    les.draw_spread(spread, fig, shown=10)
    ax_runs, ax_end = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_end.get_xlabel() == "along-track error [m]" and ax_end.get_ylabel() == "sideways error [m]"
    assert len(ax_runs.lines) == 10 + 1 and ax_runs.get_title() == "10 dead-reckoned runs"    # and the truth
    np.testing.assert_allclose(ax_end.lines[0].get_xydata(), spread.runs[-1, :, :2] - spread.truth[-1, :2])
    assert sum(isinstance(p, Ellipse) for p in ax_end.patches) == 2


# ------------------------------------------------------------------ exercise checks
def todo(*args):
    raise NotImplementedError


def my_integrate(x0, readings, dt, r, b):
    poses = [np.asarray(x0, dtype=float)]
    for wl, wr in readings:
        v, w = r * (wl + wr) / 2, r * (wr - wl) / b
        x, y, th = poses[-1]
        poses.append(np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt, wrap_angle(th + w * dt)]))
    return np.array(poses)


def test_integrate_encoders_check():
    assert ex.check_integrate_encoders(integrate_encoders).ok
    assert ex.check_integrate_encoders(my_integrate).ok
    assert ex.check_integrate_encoders(todo).status == "not attempted"
    assert ex.check_integrate_encoders(lambda *a: None).status == "not attempted"

    def unwrapped(x0, readings, dt, r, b):
        poses = [np.asarray(x0, dtype=float)]
        for wl, wr in readings:
            v, w = r * (wl + wr) / 2, r * (wr - wl) / b
            x, y, th = poses[-1]
            poses.append(np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt, th + w * dt]))
        return np.array(poses)

    def new_heading(x0, readings, dt, r, b):
        poses = [np.asarray(x0, dtype=float)]
        for wl, wr in readings:
            v, w = r * (wl + wr) / 2, r * (wr - wl) / b
            x, y, th = poses[-1]
            th = th + w * dt
            poses.append(np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt, wrap_angle(th)]))
        return np.array(poses)

    mistakes = {
        "return 6, starting with x0": lambda x0, z, dt, r, b: my_integrate(x0, z, dt, r, b)[1:],
        "not wrapped": unwrapped,
        "wrong way": lambda x0, z, dt, r, b: my_integrate(x0, z[:, ::-1], dt, r, b),
        "NEW heading": new_heading,
        "wheel radius": lambda x0, z, dt, r, b: my_integrate(x0, z / r, dt, r, b) * [1, 1, 0]
        + my_integrate(x0, z, dt, r, b) * [0, 0, 1],
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_integrate_encoders(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    fb = ex.check_integrate_encoders(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def test_integrate_encoders_check_catches_a_wrong_start():
    fb = ex.check_integrate_encoders(lambda x0, z, dt, r, b: my_integrate(np.zeros(3), z, dt, r, b))
    assert fb.status == "incorrect" and "expected" in fb.message


def test_heading_std_check():
    def heading_std(n, dt, s, r, b):
        return math.sqrt(n) * dt * math.sqrt(2) * r * s / b

    assert ex.check_heading_std(heading_std).ok
    # the closed form is the std of the library's own covariance prediction, for any drive
    s = les.dead_reckoning_spread(noise_std=0.2, duration=40.0, turn_rate=0.3, n_runs=2)
    assert math.sqrt(s.Ps[-1, 2, 2]) == pytest.approx(heading_std(400, 0.1, 0.2, R, B), rel=1e-9)
    assert ex.check_heading_std(todo).status == "not attempted"
    mistakes = {
        "not sqrt(N)": lambda n, dt, s, r, b: n * dt * math.sqrt(2) * r * s / b,
        "that is the variance": lambda n, dt, s, r, b: heading_std(n, dt, s, r, b) ** 2,
        "TWO independent": lambda n, dt, s, r, b: math.sqrt(n) * dt * r * s / b,
        "averaged": lambda n, dt, s, r, b: math.sqrt(n) * dt * r * s / (math.sqrt(2) * b),
        "not b / 2": lambda n, dt, s, r, b: math.sqrt(n) * dt * math.sqrt(2) * r * s / (b / 2),
        "dt is missing": lambda n, dt, s, r, b: math.sqrt(n) * math.sqrt(2) * r * s / b,
        "ONE step": lambda n, dt, s, r, b: dt * math.sqrt(2) * r * s / b,
        "AVERAGE": lambda n, dt, s, r, b: dt * math.sqrt(2) * r * s / b / math.sqrt(n),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_heading_std(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_lateral_std_check():
    def exact(n, dt, v, s, r, b):
        return math.sqrt(lateral_variance(n, v, dt, math.sqrt(2) * r * s / b))

    def approx(n, dt, v, s, r, b):
        return v * dt**2 * (math.sqrt(2) * r * s / b) * n**1.5 / math.sqrt(3)

    assert ex.check_lateral_std(exact).ok
    assert ex.check_lateral_std(approx).ok
    assert ex.check_lateral_std(todo).status == "not attempted"
    mistakes = {
        "variance": lambda *a: exact(*a) ** 2,
        "speed is missing": lambda n, dt, v, s, r, b: exact(n, dt, v, s, r, b) / v,
        "1/sqrt(3)": lambda n, dt, v, s, r, b: approx(n, dt, v, s, r, b) * math.sqrt(3),
        "heading's law": lambda n, dt, v, s, r, b: v * dt**2 * (math.sqrt(2) * r * s / b) * math.sqrt(n),
        "N^1.0": lambda n, dt, v, s, r, b: v * dt**2 * (math.sqrt(2) * r * s / b) * n,
        "N^2.0": lambda n, dt, v, s, r, b: v * dt**2 * (math.sqrt(2) * r * s / b) * n**2,
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_lateral_std(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    assert ex.check_lateral_std(lambda *a: 1.0).status == "incorrect"
    assert ex.check_lateral_std(lambda *a: "far").status == "incorrect"


# ------------------------------------------------------------------ transfer: one wheel 1 % too big
def radius_drift(t, v, eps, b):
    return eps * v**2 * t**2 / (2 * b)


def test_radius_drift_reference_is_the_simulated_circle():
    # constant wheel speeds drive a circle: the exact arc of radius v_true / omega_true, against the
    # check's simulation in Euler steps of 0.01 s, which lag the arc by about dt / t (0.25 % at 4 s);
    # and the simulation does not depend on the wheel radius
    for t, v, eps, b in ex._RADIUS_CASES:
        v_true, w_true = v * (1 + eps / 2), eps * v / b
        exact = v_true / w_true * (1 - math.cos(w_true * t))
        assert ex._radius_drift(t, v, eps, b) == pytest.approx(exact, rel=4e-3)
    told = np.tile([10.0, 10.0], (500, 1))
    for r in (0.03, 0.08):
        truth = integrate_encoders(np.zeros(3), told * [1.0, 1.01] * 0.05 / r, 0.01, r, 0.3)
        assert truth[-1, 1] == pytest.approx(ex._radius_drift(5.0, 0.5, 0.01, 0.3), rel=1e-12)


def test_radius_drift_check():
    assert ex.check_radius_drift(radius_drift).ok
    assert ex.check_radius_drift(ex._radius_drift).ok             # the simulation itself
    def circle(t, v, eps, b):
        return b * (1 + eps / 2) / eps * (1 - math.cos(eps * v * t / b))

    assert ex.check_radius_drift(circle).ok
    assert ex.check_radius_drift(todo).status == "not attempted"
    assert ex.check_radius_drift(lambda *a: None).status == "not attempted"
    mistakes = {
        "the sign is flipped": lambda t, v, eps, b: -radius_drift(t, v, eps, b),
        "twice the simulated offset": lambda t, v, eps, b: (eps * v * t / b) * v * t,
        "or the turn rate used b / 2": lambda t, v, eps, b: radius_drift(t, v, eps, b / 2),
        "heading error in radians": lambda t, v, eps, b: eps * v * t / b,
        "one factor of v is missing": lambda t, v, eps, b: eps * v * t**2 / (2 * b),
        "do not multiply it by 100": lambda t, v, eps, b: radius_drift(t, v, 100 * eps, b),
        "do not divide it by 100": lambda t, v, eps, b: radius_drift(t, v, eps / 100, b),
        "it grows like t^1.5": lambda t, v, eps, b: eps * v**2 * t**1.5 / (2 * b),
        "it grows like t^3.0": lambda t, v, eps, b: eps * v**2 * t**3 / (2 * b),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_radius_drift(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    # a dropped sign passes the drives with eps > 0 and is named on the one with eps < 0
    fb = ex.check_radius_drift(lambda t, v, eps, b: abs(radius_drift(t, v, eps, b)))
    assert fb.status == "incorrect" and fb.message.startswith("for (30, 0.2, -0.01, 0.3)")
    assert "the sign is flipped" in fb.message


def test_radius_drift_mistakes_are_named_on_every_case():
    wrong = {
        "the sign is flipped": lambda t, v, eps, b: -radius_drift(t, v, eps, b),
        "twice the simulated offset": lambda t, v, eps, b: 2 * radius_drift(t, v, eps, b),
        "heading error in radians": lambda t, v, eps, b: eps * v * t / b,
        "one factor of v is missing": lambda t, v, eps, b: eps * v * t**2 / (2 * b),
        "do not multiply it by 100": lambda t, v, eps, b: 100 * radius_drift(t, v, eps, b),
        "do not divide it by 100": lambda t, v, eps, b: radius_drift(t, v, eps, b) / 100,
        "it grows like t^1.5": lambda t, v, eps, b: eps * v**2 * t**1.5 / (2 * b),
    }
    for phrase, fn in wrong.items():
        for args in ex._RADIUS_CASES:
            said = ex._diagnose_radius(fn(*args), ex._radius_drift(*args), args)
            assert phrase in said, (phrase, args, said)


def test_radius_drift_check_without_a_known_mistake_shows_the_case():
    fb = ex.check_radius_drift(lambda *a: 1.0)
    assert fb.status == "incorrect" and "expected 0.267336, got 1." in fb.message
    assert "grow like t; the sideways offset" in fb.message
    fb = ex.check_radius_drift(lambda *a: "far")
    assert fb.status == "incorrect" and "not a number" in fb.message
    fb = ex.check_radius_drift(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    for odd in (-1.0, math.inf, -math.inf, math.nan, 1e308, 0.0, 1j, [1.0, 2.0]):   # never raises
        assert ex.check_radius_drift(lambda *a, odd=odd: odd).status == "incorrect", odd
