"""Notebook 03 (EKF prediction): the ellipses against hand-computed covariances and Monte Carlo,
and the exercise checks."""

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from lfteach.angles import wrap_angle
from lfteach.ekf import predict
from lfteach.exercises import prediction as ex
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.lessons import prediction as les

P0 = np.diag([0.04, 0.09, 0.01])


def test_straight_drive_without_noise_is_hand_computable():
    # theta stays 0, so F^N = [[1, 0, 0], [0, 1, v N dt], [0, 0, 1]] and P_N = F^N P0 (F^N)^T
    pe = les.prediction_ellipses(q_scale=0.0, turn_rate=0.0, speed=2.0, n_steps=25, n_runs=2, P0=P0)
    L = 2.0 * 25 * 0.1
    want = np.array([[0.04, 0.0, 0.0], [0.0, 0.09 + L**2 * 0.01, L * 0.01], [0.0, L * 0.01, 0.01]])
    np.testing.assert_allclose(pe.Ps[-1], want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(pe.xs[-1], [L, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pe.logdet, np.log(0.04 * 0.09 * 0.01), rtol=1e-12)


def test_mean_follows_the_euler_polygon_and_heading_variance_adds_up():
    v, w, dt, n = 1.0, 0.3, 0.1, 60
    pe = les.prediction_ellipses(q_scale=2.0, turn_rate=w, speed=v, n_steps=n, n_runs=2)
    z = v * dt * np.sum(np.exp(1j * w * dt * np.arange(n)))   # n chords, each turned w dt further
    np.testing.assert_allclose(pe.xs[-1], [z.real, z.imag, wrap_angle(w * dt * n)], atol=1e-12)
    # theta' = theta + omega dt + noise: linear, so its variance grows by Q[2, 2] per step exactly
    q = 2.0 * les.DEFAULT_Q_UNIT[2, 2]
    np.testing.assert_allclose(pe.Ps[:, 2, 2], les.DEFAULT_P0[2, 2] + q * np.arange(n + 1), rtol=1e-12)
    np.testing.assert_allclose(pe.Q, 2.0 * les.DEFAULT_Q_UNIT)


def test_log_det_is_constant_without_noise_and_never_falls_with_it():
    flat = les.prediction_ellipses(q_scale=0.0, turn_rate=0.8, n_steps=80, n_runs=2)
    np.testing.assert_allclose(flat.logdet, flat.logdet[0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(flat.Ps), np.linalg.det(les.DEFAULT_P0), rtol=1e-9)
    assert not np.allclose(flat.Ps[-1], flat.Ps[0])          # the ellipse is sheared, not kept
    for q in (0.5, 3.0):
        pe = les.prediction_ellipses(q_scale=q, turn_rate=-0.6, n_steps=80, n_runs=2)
        assert np.all(np.diff(pe.logdet) > 0)
    # with a singular start and no noise, log det is -inf throughout, quietly
    zero = les.prediction_ellipses(q_scale=0.0, n_steps=3, n_runs=2, P0=np.zeros((3, 3)))
    assert np.all(np.isneginf(zero.logdet))


def test_monte_carlo_matches_the_prediction():
    pe = les.prediction_ellipses(n_runs=4000, seed=11)
    k = [20, 40, 60]
    # a sample variance of 4000 draws has a relative standard error of ~2%
    np.testing.assert_allclose(np.diagonal(pe.mc_cov[k], axis1=1, axis2=2),
                               np.diagonal(pe.Ps[k], axis1=1, axis2=2), rtol=0.1)
    # and the means agree (the heading doubt is small enough for the linearisation)
    np.testing.assert_allclose(pe.samples[-1, :, :2].mean(axis=0), pe.xs[-1, :2], atol=0.03)
    # the sample covariance is an independent computation: check it by hand at one step
    e = pe.samples[30] - pe.xs[30]
    np.testing.assert_allclose(pe.mc_cov[30], np.cov(e.T), rtol=1e-12, atol=1e-15)


def test_heading_differences_are_wrapped_near_the_cut():
    pe = les.prediction_ellipses(x0=(0.0, 0.0, 3.1), turn_rate=0.5, n_runs=500)
    assert pe.samples[..., 2].min() >= -np.pi and pe.samples[..., 2].max() < np.pi
    np.testing.assert_allclose(pe.mc_cov[-1, 2, 2], pe.Ps[-1, 2, 2], rtol=0.2)


def test_the_seed_decides_the_cloud():
    a = les.prediction_ellipses(n_steps=5, n_runs=10, seed=4)
    b = les.prediction_ellipses(n_steps=5, n_runs=10, seed=4)
    c = les.prediction_ellipses(n_steps=5, n_runs=10, seed=5)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert not np.array_equal(a.samples, c.samples)
    np.testing.assert_array_equal(a.Ps, c.Ps)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"q_scale": -1.0}, "q_scale"),
        ({"turn_rate": np.nan}, "turn_rate"),
        ({"speed": np.inf}, "speed"),
        ({"dt": 0.0}, "dt"),
        ({"n_steps": 0}, "n_steps"),
        ({"n_steps": 2.5}, "n_steps"),
        ({"n_runs": 1}, "n_runs"),
        ({"seed": -3}, "seed"),
        ({"n_steps": 1000, "n_runs": 1000}, "n_steps"),
        ({"x0": [0.0, 0.0]}, "x0"),
        ({"x0": [0.0, np.nan, 0.0]}, "x0"),
        ({"P0": -np.eye(3)}, "P0"),
        ({"P0": np.eye(2)}, "P0"),
        ({"Q_unit": [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "Q_unit"),
    ],
)
def test_prediction_ellipses_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        les.prediction_ellipses(**kwargs)


def test_the_ellipse_figure_draws_both_beliefs_and_log_det_with_every_axis_labelled():
    pe = les.prediction_ellipses(n_steps=20, n_runs=50)
    fig = Figure()
    les.draw_ellipses(pe, fig, every=5)
    ax_path, ax_det = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_path.get_xlabel() == "x [m]" and "m⁴ rad²" in ax_det.get_ylabel()
    assert sum(isinstance(p, Ellipse) for p in ax_path.patches) == 2 * 5     # steps 0, 5, 10, 15, 20
    assert ax_path.get_title() == "belief every 0.5 s"
    np.testing.assert_allclose(ax_det.lines[0].get_ydata(), pe.logdet)
    with pytest.raises(ValueError, match=r"^every"):
        les.draw_ellipses(pe, Figure(), every=0)


# ------------------------------------------------------------------ exercise checks
def todo(*args):
    raise NotImplementedError


def my_F(x, u, dt):
    v, th = u[0], x[2]
    return np.array([[1.0, 0.0, -v * np.sin(th) * dt], [0.0, 1.0, v * np.cos(th) * dt], [0.0, 0.0, 1.0]])


def with_entry(i, j, value_fn):
    def F(x, u, dt):
        out = my_F(x, u, dt)
        out[i, j] = value_fn(out, x, u, dt)
        return out
    return F


def test_motion_jacobian_check():
    assert ex.check_motion_jacobian(unicycle_jacobian_x).ok
    assert ex.check_motion_jacobian(my_F).ok
    assert ex.check_motion_jacobian(todo).status == "not attempted"
    mistakes = {
        "-v sin(theta) dt. (A flipped sign": with_entry(0, 2, lambda F, x, u, dt: -F[0, 2]),
        "+v cos(theta) dt": with_entry(1, 2, lambda F, x, u, dt: -F[1, 2]),
        "is the transpose of the Jacobian": lambda x, u, dt: my_F(x, u, dt).T,
        "d theta' / d theta = 1": with_entry(2, 2, lambda F, x, u, dt: 0.0),
        "d x' / d x = 1": with_entry(0, 0, lambda F, x, u, dt: 0.0),
        "x' does not depend on y": with_entry(0, 1, lambda F, x, u, dt: 0.5),
        "shape": lambda x, u, dt: my_F(x, u, dt)[:, :2],
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_motion_jacobian(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    # sin and cos swapped, in one entry or in both: named as that
    fb = ex.check_motion_jacobian(with_entries({(0, 2): lambda x, u, dt: -u[0] * np.cos(x[2]) * dt}))
    assert fb.status == "incorrect" and "holds cos where sin belongs" in fb.message
    fb = ex.check_motion_jacobian(with_entries({(0, 2): lambda x, u, dt: -u[0] * np.cos(x[2]) * dt,
                                                (1, 2): lambda x, u, dt: u[0] * np.sin(x[2]) * dt}))
    assert fb.status == "incorrect" and "sin and cos are swapped in the heading column" in fb.message


def test_motion_jacobian_check_tries_a_second_input():
    # a hard-coded dt passes the first input and fails the second, which the message names
    def fixed_dt(x, u, dt):
        return my_F(x, u, 0.1)

    fb = ex.check_motion_jacobian(fixed_dt)
    assert fb.status == "incorrect" and fb.message.startswith("with u = [-0.7,  1.5], dt = 0.25:")
    fb = ex.check_motion_jacobian(lambda x, u, dt: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def with_entries(entries):
    """my_F with entries replaced: ``{(i, j): fn(x, u, dt)}``."""
    def F(x, u, dt):
        out = my_F(x, u, dt)
        for (i, j), fn in entries.items():
            out[i, j] = fn(x, u, dt)
        return out
    return F


OMEGA_X = {(0, 2): lambda x, u, dt: -u[1] * np.sin(x[2]) * dt}
OMEGA_Y = {(1, 2): lambda x, u, dt: u[1] * np.cos(x[2]) * dt}


def test_motion_jacobian_check_names_omega_in_place_of_v():
    """The blind spot of 03.1: -omega dt sin(theta) in place of -v dt sin(theta) was taken for a slip in
    differentiating one entry; it is named as what it is, in one entry or both, on every input."""
    for entries in (OMEGA_X | OMEGA_Y, OMEGA_X, OMEGA_Y):
        fb = ex.check_motion_jacobian(with_entries(entries))
        assert fb.status == "incorrect" and "omega is where v belongs" in fb.message, fb.message
        assert "the entry is -v sin(theta) dt" not in fb.message          # the old misdiagnosis
        assert "the entry is +v cos(theta) dt" not in fb.message
    fb = ex.check_motion_jacobian(with_entries({(0, 2): lambda x, u, dt: u[1] * np.sin(x[2]) * dt} | OMEGA_Y))
    assert "omega is where v belongs" in fb.message and "flipped as well" in fb.message
    # named at every pose and for both inputs of the check, not only where it first fails
    for args in ex._JACOBIAN_ARGS:
        for x in ex._JACOBIAN_POINTS:
            fb = ex._jacobian_feedback(
                with_entries(OMEGA_X | OMEGA_Y), unicycle_step, [(x, args)], name="F", shape=(3, 3),
                angular_outputs=(2,), output_names=None, input_names=None, hints={},
                mistakes=ex._MOTION_JACOBIAN_MISTAKES)
            assert "omega is where v belongs" in fb.message, (x, args, fb.message)


def test_motion_jacobian_check_names_a_missing_dt():
    fb = ex.check_motion_jacobian(with_entries({(0, 2): lambda x, u, dt: -u[0] * np.sin(x[2]),
                                                (1, 2): lambda x, u, dt: u[0] * np.cos(x[2])}))
    assert fb.status == "incorrect" and "dt is missing from the heading column" in fb.message


def test_motion_jacobian_check_never_raises_on_odd_answers():
    for odd, phrase in [({"F": 1}, "not a matrix of numbers"), ("F", "not a matrix of numbers"),
                        (np.full((3, 3), np.nan), "d x' / d x = 1"), (np.eye(3)[:, :2], "G = df/du")]:
        fb = ex.check_motion_jacobian(lambda x, u, dt, odd=odd: odd)
        assert fb.status == "incorrect" and phrase in fb.message, (odd, fb.message)


def my_V(x, dt, r, b):
    G = np.array([[np.cos(x[2]) * dt, 0.0], [np.sin(x[2]) * dt, 0.0], [0.0, dt]])
    W = np.array([[r / 2, r / 2], [-r / b, r / b]])
    return G @ W


def my_predict(x, P, wheels, dt, s, r, b, *, F_at=None, V_at=None, wrap=True):
    """One predict step from the formulas, with switches for the known mistakes."""
    v, w = r * (wheels[0] + wheels[1]) / 2, r * (wheels[1] - wheels[0]) / b
    u = np.array([v, w])
    th = x[2] + w * dt
    x_new = np.array([x[0] + v * np.cos(x[2]) * dt, x[1] + v * np.sin(x[2]) * dt,
                      wrap_angle(th) if wrap else th])
    F = my_F(x if F_at is None else F_at(x, x_new), u, dt)
    V = my_V(x if V_at is None else V_at(x, x_new), dt, r, b)
    return x_new, F @ P @ F.T + s**2 * V @ V.T


def test_predict_step_check():
    assert ex.check_predict_step(my_predict).ok
    assert ex.check_predict_step(todo).status == "not attempted"
    assert ex.check_predict_step(lambda *a: None).status == "not attempted"
    # the reference is the library's dead-reckoning step (notebook 02)
    from lfteach.dead_reckoning import dead_reckon

    x, P, wheels = np.array([1.0, 2.0, 0.6]), np.diag([0.01, 0.01, 0.001]), np.array([10.0, 12.0])
    dr = dead_reckon(x, P, wheels[None], 0.1, 0.05, 0.3, 0.5)
    x1, P1 = my_predict(x, P, wheels, 0.1, 0.5, 0.05, 0.3)
    np.testing.assert_allclose(dr.xs[1], x1, atol=1e-15)
    np.testing.assert_allclose(dr.Ps[1], P1, rtol=1e-12)

    def cov(P_fn):
        def fn(x, P, wheels, dt, s, r, b):
            x_new, _ = my_predict(x, P, wheels, dt, s, r, b)
            v, w = r * (wheels[0] + wheels[1]) / 2, r * (wheels[1] - wheels[0]) / b
            F, V = my_F(x, [v, w], dt), my_V(x, dt, r, b)
            G = np.array([[np.cos(x[2]) * dt, 0.0], [np.sin(x[2]) * dt, 0.0], [0.0, dt]])
            return x_new, P_fn(F, V, G, P, s)
        return fn

    def flipped(F, V, G, P, s):
        F = F.copy()
        F[0, 2] *= -1
        return F @ P @ F.T + s**2 * V @ V.T

    new = {"F_at": lambda x, x_new: x_new}
    mistakes = {
        "Q is missing": cov(lambda F, V, G, P, s: F @ P @ F.T),
        "M holds VARIANCES": cov(lambda F, V, G, P, s: F @ P @ F.T + s * V @ V.T),
        "WHEEL speeds": cov(lambda F, V, G, P, s: F @ P @ F.T + s**2 * G @ G.T),
        "wrong side": cov(lambda F, V, G, P, s: F.T @ P @ F + s**2 * V @ V.T),
        "F is missing": cov(lambda F, V, G, P, s: P + s**2 * V @ V.T),
        "half of the sandwich": cov(lambda F, V, G, P, s: F @ P + s**2 * V @ V.T),
        "F and V were evaluated at the NEW mean": lambda *a: my_predict(*a, **new, V_at=new["F_at"]),
        "F was evaluated at the NEW mean": lambda *a: my_predict(*a, **new),
        "F[0, 2] has the wrong sign": cov(flipped),
        "should be F P F^T + V M V^T": cov(lambda F, V, G, P, s: 2 * P),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_predict_step(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_predict_step_check_diagnoses_the_mean_and_the_return_value():
    def mean(m_fn):
        def fn(x, P, wheels, dt, s, r, b):
            x_new, P_new = my_predict(x, P, wheels, dt, s, r, b)
            return m_fn(x, x_new, wheels, dt, r, b), P_new
        return fn

    mistakes = {
        "not wrapped": lambda *a: my_predict(*a, wrap=False),
        "did not move": mean(lambda x, x_new, *a: x),
        "did not turn": mean(lambda x, x_new, *a: np.array([x_new[0], x_new[1], x[2]])),
        "wheels swapped": mean(lambda x, x_new, wh, dt, r, b: np.array(
            [x_new[0], x_new[1], wrap_angle(x[2] - r * (wh[1] - wh[0]) / b * dt)])),
        "f(x, u) of Eq. (3)": mean(lambda *a: np.zeros(3)),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_predict_step(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    fb = ex.check_predict_step(lambda x, P, *a: np.zeros(3))
    assert fb.status == "incorrect" and "return the pair" in fb.message
    fb = ex.check_predict_step(lambda x, P, *a: (x, P[0]))
    assert fb.status == "incorrect" and "shapes" in fb.message
    fb = ex.check_predict_step(lambda x, P, *a: P @ np.eye(2))
    assert fb.status == "incorrect" and "ValueError" in fb.message


def test_det_without_noise_check():
    assert ex.check_det_without_noise(0.04 * 0.09 * 0.01).ok
    assert ex.check_det_without_noise(3.6e-5).ok
    assert ex.check_det_without_noise(None).status == "not attempted"
    mistakes = {"is det F": 1.0, "does not collapse": 0.0, "trace": 0.14, "sqrt(det P0)": 0.006,
                "det(A B) = det(A) det(B)": 1e-3}
    for phrase, value in mistakes.items():
        fb = ex.check_det_without_noise(value)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    # the claim the check rests on: the library's prediction keeps det P along a turning path
    x, P = np.array([1.0, 2.0, 0.3]), ex.DET_EXERCISE_P0
    for _ in range(100):
        x, P = predict(x, P, unicycle_step, unicycle_jacobian_x, np.zeros((3, 3)), args=([1.5, 0.7], 0.1))
    assert np.linalg.det(P) == pytest.approx(3.6e-5, rel=1e-9)


# ------------------------------------------------------------------ transfer: F of a car with its speed
def my_car_F(x, u, dt, L):
    th, v, delta = x[2], x[3], u[1]
    return np.array([[1.0, 0.0, -v * np.sin(th) * dt, np.cos(th) * dt],
                     [0.0, 1.0, v * np.cos(th) * dt, np.sin(th) * dt],
                     [0.0, 0.0, 1.0, np.tan(delta) * dt / L],
                     [0.0, 0.0, 0.0, 1.0]])


def car_with(entries):
    def F(x, u, dt, L):
        out = my_car_F(x, u, dt, L)
        for (i, j), fn in entries.items():
            out[i, j] = fn(x, u, dt, L)
        return out
    return F


def test_car_model_is_notebook_01s_bicycle_with_the_speed_in_the_state():
    from lfteach.exercises.kinematics import _bicycle_step
    from lfteach.testing import check_jacobian

    for x in ex._CAR_POINTS:
        for u, dt, L in ex._CAR_ARGS:
            nxt = ex._car_step(x, u, dt, L)
            car = _bicycle_step(np.array(x[:3]), [x[3], u[1]], dt, L)
            np.testing.assert_allclose(nxt[:3], car, atol=1e-15)
            assert nxt[3] == pytest.approx(x[3] + u[0] * dt)
            check_jacobian(ex._car_step, ex._car_jacobian, x, args=(u, dt, L), angular_outputs=(2,))


def test_car_jacobian_check():
    assert ex.check_car_jacobian(my_car_F).ok
    assert ex.check_car_jacobian(todo).status == "not attempted"
    assert ex.check_car_jacobian(lambda *a: None).status == "not attempted"

    def zero(*a):
        return 0.0

    mistakes = {
        "the column of v is empty": car_with({(0, 3): zero, (1, 3): zero, (2, 3): zero}),
        "d theta' / d v is missing": car_with({(2, 3): zero}),
        "derivative with respect to the steering INPUT": car_with(
            {(2, 3): lambda x, u, dt, L: x[3] * dt / (L * np.cos(u[1]) ** 2)}),
        "sin(delta) where tan(delta) belongs": car_with({(2, 3): lambda x, u, dt, L: np.sin(u[1]) * dt / L}),
        "delta where tan(delta) belongs": car_with({(2, 3): lambda x, u, dt, L: u[1] * dt / L}),
        "d x' / d theta has the wrong sign": car_with({(0, 2): lambda x, u, dt, L: x[3] * np.sin(x[2]) * dt}),
        "sin and cos are swapped in the column of v": car_with(
            {(0, 3): lambda x, u, dt, L: np.sin(x[2]) * dt, (1, 3): lambda x, u, dt, L: np.cos(x[2]) * dt}),
        "the acceleration a, where the speed belongs": car_with(
            {(0, 2): lambda x, u, dt, L: -u[0] * np.sin(x[2]) * dt,
             (1, 2): lambda x, u, dt, L: u[0] * np.cos(x[2]) * dt}),
        "d v' / d v is 1": car_with({(3, 3): lambda x, u, dt, L: 1 + u[0] * dt}),
        "size of Exercise 1's F": lambda x, u, dt, L: my_car_F(x, u, dt, L)[:3, :3],
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_car_jacobian(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_car_jacobian_mistakes_are_named_at_every_state_and_input():
    for wrong, message in ex._CAR_MISTAKES:
        for args in ex._CAR_ARGS:
            for x in ex._CAR_POINTS:
                fb = ex._jacobian_feedback(
                    wrong, ex._car_step, [(x, args)], name="F", shape=(4, 4), angular_outputs=(2,),
                    output_names=None, input_names=None, hints={}, mistakes=ex._CAR_MISTAKES)
                assert fb.status == "incorrect" and message in fb.message, (message, x, args, fb.message)


def test_car_jacobian_check_without_a_known_mistake_names_the_entry():
    fb = ex.check_car_jacobian(car_with({(1, 3): lambda *a: 5.0}))
    assert fb.status == "incorrect" and "d y' / d v" in fb.message
    assert "y' = y + v sin(theta) dt: d y' / d v = sin(theta) dt." in fb.message
    fb = ex.check_car_jacobian(car_with({(3, 1): lambda *a: 0.2}))
    assert fb.status == "incorrect" and "v' = v + a dt does not depend on the pose" in fb.message
    # a hard-coded second input fails there, and the message says which input
    fb = ex.check_car_jacobian(lambda x, u, dt, L: my_car_F(x, ex._CAR_ARGS[0][0], 0.1, 0.5))
    assert fb.status == "incorrect" and fb.message.startswith("with u = [-1. , -0.4], dt = 0.25, L = 1.2:")
    fb = ex.check_car_jacobian(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_car_jacobian(lambda x, *a: my_car_F(x, *a).T)
    assert fb.status == "incorrect" and "transpose" in fb.message


# ------------------------------------------------------------------ transfer: noise growing with speed
def my_speed_Q(pose, wheels, dt, kappa, r, b):
    M = np.diag([(kappa * wheels[0]) ** 2, (kappa * wheels[1]) ** 2])
    V = my_V(pose, dt, r, b)
    return V @ M @ V.T


def test_speed_noise_Q_is_the_spread_of_a_simulated_step():
    # Monte Carlo: wheel readings with noise kappa |omega|, one Euler step each, against V M V^T
    from lfteach.kinematics import wheel_to_body

    rng = np.random.default_rng(7)
    pose, wheels, dt, kappa, r, b = ex._SPEED_NOISE_CASES[1]
    noisy = wheels + kappa * np.abs(wheels) * rng.standard_normal((200_000, 2))
    u = np.column_stack(wheel_to_body(noisy[:, 0], noisy[:, 1], r, b))
    ends = unicycle_step(np.broadcast_to(pose, (len(u), 3)), u, dt)
    Q = ex._speed_noise_Q(pose, wheels, dt, kappa, r, b)
    np.testing.assert_allclose(np.cov(ends.T), Q, rtol=0.02, atol=1e-3 * np.abs(Q).max())


def test_speed_noise_Q_check():
    assert ex.check_speed_noise_Q(my_speed_Q).ok
    assert ex.check_speed_noise_Q(todo).status == "not attempted"
    assert ex.check_speed_noise_Q(lambda *a: None).status == "not attempted"

    def with_M(M_fn=None, V_fn=None):
        def Q(pose, wheels, dt, kappa, r, b):
            M = M_fn(np.asarray(wheels, dtype=float), kappa)
            V = my_V(pose, dt, r, b) if V_fn is None else V_fn(pose, dt, r, b)
            return V @ M @ V.T
        return Q

    def G(pose, dt):
        return np.array([[np.cos(pose[2]) * dt, 0.0], [np.sin(pose[2]) * dt, 0.0], [0.0, dt]])

    right = with_M(lambda w, k: np.diag((k * w) ** 2))
    mistakes = {
        "M holds VARIANCES": with_M(lambda w, k: np.diag(k * np.abs(w))),
        "only kappa was squared": with_M(lambda w, k: np.diag(k**2 * w)),
        "the two variances are swapped": with_M(lambda w, k: np.diag((k * w[::-1]) ** 2)),
        "noise of their mean speed": with_M(lambda w, k: (k * (w[0] + w[1]) / 2) ** 2 * np.eye(2)),
        "put through G = df/du": lambda p, w, dt, k, r, b: G(p, dt) @ np.diag((k * w) ** 2) @ G(p, dt).T,
        "W is transposed": with_M(lambda w, k: np.diag((k * w) ** 2), lambda p, dt, r, b: G(p, dt) @ np.array(
            [[r / 2, r / 2], [-r / b, r / b]]).T),
        "dt is missing": lambda p, w, dt, k, r, b: right(p, w, 1.0, k, r, b),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_speed_noise_Q(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_speed_noise_Q_mistakes_are_named_on_more_than_one_case():
    for wrong, message in ex._SPEED_NOISE_MISTAKES:
        named = 0
        for args in ex._SPEED_NOISE_CASES:
            got, expected = wrong(*args), ex._speed_noise_Q(*args)
            if np.allclose(got, expected, rtol=1e-9, atol=1e-15):
                continue
            said = ex._diagnose_speed_noise(got, expected, args)
            assert said == message, (message, args, said)
            named += 1
        assert named >= 2, message


def test_speed_noise_Q_check_without_a_known_mistake_shows_the_case():
    fb = ex.check_speed_noise_Q(lambda *a: np.eye(3))
    assert fb.status == "incorrect" and "entry [0, 0]" in fb.message and "got 1" in fb.message
    assert "only M changes" in fb.message
    fb = ex.check_speed_noise_Q(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_speed_noise_Q(lambda *a: np.eye(2))
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = ex.check_speed_noise_Q(lambda *a: "Q")
    assert fb.status == "incorrect" and "not a number" in fb.message


@pytest.mark.parametrize("check", [ex.check_motion_jacobian, ex.check_car_jacobian, ex.check_speed_noise_Q])
def test_checks_never_raise(check):
    odd = [np.inf, np.nan, 1e308, 1j, "x", {}, [], [[1, 2], [3]], object(), np.zeros(0),
           np.full((4, 4), np.inf), np.full((3, 3), 1e308), np.full((3, 3), np.nan), True]
    for value in odd:
        assert check(lambda *a, value=value: value).status == "incorrect", value
    for fn in (5, "f", np.eye(3)):
        assert check(fn).status == "incorrect", fn
    assert check(None).status == check(...).status == "not attempted"
