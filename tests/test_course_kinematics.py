"""Notebook 01 (kinematics): the lesson computations against closed forms, and the exercise checks."""

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach.angles import wrap_angle
from lfteach.exercises import kinematics as ex
from lfteach.kinematics import body_to_wheel, wheel_to_body
from lfteach.lessons import kinematics as les


def euler_polygon(v, w, dt, n):
    """Euler vertices from the origin facing +x: a sum of n chords of length v dt, each turned w dt."""
    k = np.arange(n + 1)
    z = v * dt * np.array([np.sum(np.exp(1j * w * dt * np.arange(m))) for m in k])
    return np.column_stack([z.real, z.imag])


def arc(v, w, t):
    """The exact position at time t on the circle of radius v / w from the origin facing +x."""
    return np.column_stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t))])


# ------------------------------------------------------------------ euler_vs_exact
def test_euler_vs_exact_against_closed_forms():
    run = les.euler_vs_exact(dt=0.5, omega_l=9.0, omega_r=11.0, duration=12.0)
    # v = r (wl + wr) / 2 = 0.05 * 20 / 2, omega = r (wr - wl) / b = 0.05 * 2 / 0.3
    assert run.v == pytest.approx(0.5) and run.omega == pytest.approx(1 / 3)
    np.testing.assert_allclose(run.ts, 0.5 * np.arange(25))
    np.testing.assert_allclose(run.euler[:, :2], euler_polygon(0.5, 1 / 3, 0.5, 24), atol=1e-12)
    np.testing.assert_allclose(run.exact[:, :2], arc(0.5, 1 / 3, run.ts), atol=1e-12)
    np.testing.assert_allclose(run.euler[:, 2], wrap_angle(run.ts / 3), atol=1e-12)
    np.testing.assert_allclose(run.error, np.linalg.norm(run.euler[:, :2] - run.exact[:, :2], axis=1))
    # the fine exact path covers the same interval and stays on the circle
    centre = np.array([0.0, 1.5])
    np.testing.assert_allclose(np.linalg.norm(run.exact_fine[:, :2] - centre, axis=1), 1.5, atol=1e-12)
    np.testing.assert_allclose(run.exact_fine[-1], run.exact[-1], atol=1e-12)


def test_euler_points_lie_on_a_larger_shifted_circle():
    """Chords of length v dt, each turned by w dt: a regular polygon on a circle of radius
    v dt / (2 sin(w dt / 2)), a little larger than v / w, with its centre turned back by w dt / 2."""
    v, w, dt = 0.5, 1 / 3, 0.5
    run = les.euler_vs_exact(dt=dt, duration=60.0)
    a = w * dt / 2
    radius = v * dt / (2 * np.sin(a))
    centre = radius * np.array([np.sin(a), np.cos(a)])
    np.testing.assert_allclose(np.linalg.norm(run.euler[:, :2] - centre, axis=1), radius, atol=1e-12)
    assert radius > v / w
    # both go round once in 2 pi / w = 18.8 s, so the error does not keep growing: it comes back
    first_turn = run.ts <= 2 * np.pi / w
    assert run.error.max() <= run.error[first_turn].max() * 1.01
    assert run.error[first_turn][-1] < 0.1 * run.error.max()
    fine = les.euler_vs_exact(dt=0.05, duration=60.0)
    assert fine.error.max() < run.error.max() / 5


def test_euler_vs_exact_straight_line_has_no_error():
    run = les.euler_vs_exact(dt=0.3, omega_l=10.0, omega_r=10.0, duration=3.0, x0=(1.0, 2.0, 0.5))
    np.testing.assert_allclose(run.error, 0.0, atol=1e-12)
    np.testing.assert_allclose(run.euler[-1], [1 + 1.5 * np.cos(0.5), 2 + 1.5 * np.sin(0.5), 0.5])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": np.nan}, "dt"),
        ({"omega_l": np.inf}, "omega_l"),
        ({"omega_r": "fast"}, "omega_r"),
        ({"duration": -1.0}, "duration"),
        ({"duration": 0.1, "dt": 0.5}, "duration"),
        ({"duration": 1e6, "dt": 0.01}, "duration"),
        ({"x0": [0.0, 0.0]}, "x0"),
        ({"x0": [[0.0, 0.0, 0.0]]}, "x0"),
        ({"wheel_radius": 0.0}, "wheel_radius"),
    ],
)
def test_euler_vs_exact_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        les.euler_vs_exact(**kwargs)


def test_the_euler_figure_draws_both_paths_and_the_gap_with_every_axis_labelled():
    run = les.euler_vs_exact(dt=0.25, duration=6.0)
    fig = Figure()
    les.draw_euler_vs_exact(run, fig)
    ax_path, ax_err = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_path.get_xlabel() == "x [m]" and ax_err.get_ylabel() == "position error [cm]"
    exact, euler = ax_path.lines[:2]
    np.testing.assert_allclose(euler.get_xydata(), run.euler[:, :2])
    np.testing.assert_allclose(exact.get_xydata(), run.exact_fine[:, :2])
    assert len(ax_path.patches) == 2                            # the two robots at the end
    np.testing.assert_allclose(ax_err.lines[0].get_ydata(), 100 * run.error)


# ------------------------------------------------------------------ euler_step_errors
def test_one_step_error_matches_the_chord_formula():
    v, w = 0.5, 0.5
    dts = np.array([0.4, 0.2, 0.1, 0.05])
    err = les.euler_step_errors(dts, v=v, omega=w)
    # exact move: a chord v dt sinc at angle w dt / 2; Euler: v dt along +x (law of cosines)
    a = w * dts / 2
    s = np.sin(a) / a
    np.testing.assert_allclose(err.one_step, v * dts * np.sqrt(s**2 - 2 * s * np.cos(a) + 1), rtol=1e-9)
    # leading term v w dt^2 / 2
    np.testing.assert_allclose(err.one_step[-1], v * w * 0.05**2 / 2, rtol=2e-3)


def test_error_slopes_are_two_per_step_and_one_over_a_fixed_time():
    dts = np.array([0.2, 0.1, 0.05, 0.025])
    err = les.euler_step_errors(dts, v=1.0, omega=0.4, duration=4.0)
    slope_one = np.polyfit(np.log(dts), np.log(err.one_step), 1)[0]
    slope_fixed = np.polyfit(np.log(dts), np.log(err.fixed_time), 1)[0]
    assert slope_one == pytest.approx(2.0, abs=0.02)
    assert slope_fixed == pytest.approx(1.0, abs=0.05)
    # the global error equals the closed-form distance between polygon and arc
    for dt, e in zip(dts, err.fixed_time, strict=True):
        n = round(4.0 / dt)
        want = np.linalg.norm(euler_polygon(1.0, 0.4, dt, n)[-1] - arc(1.0, 0.4, np.array([n * dt]))[0])
        assert e == pytest.approx(want, rel=1e-9)


def test_straight_drive_has_no_euler_error():
    err = les.euler_step_errors([0.5, 0.1], v=2.0, omega=0.0)
    np.testing.assert_allclose(err.one_step, 0.0, atol=1e-12)
    np.testing.assert_allclose(err.fixed_time, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("args", "kwargs", "field"),
    [
        (([0.1, -0.1],), {}, "dts"),
        (([[0.1]],), {}, "dts"),
        (([0.1],), {"v": np.nan}, "v"),
        (([0.1],), {"omega": np.inf}, "omega"),
        (([0.1],), {"duration": 0.0}, "duration"),
    ],
)
def test_euler_step_errors_rejects_bad_input(args, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        les.euler_step_errors(*args, **kwargs)


# ------------------------------------------------------------------ drive_commands
def test_drive_commands_hand_computed():
    # 2 s straight at v = 0.05 * 10 = 0.5 m/s, then 1 s spinning at omega = 0.05 * 10 / 0.3
    drive = les.drive_commands([(10.0, 10.0, 2.0), (-5.0, 5.0, 1.0)], dt=0.1, x0=(1.0, -1.0, 0.0))
    assert drive.poses.shape == (31, 3) and drive.wheel_speeds.shape == (30, 2)
    np.testing.assert_allclose(drive.ts[[0, 20, 30]], [0.0, 2.0, 3.0])
    np.testing.assert_allclose(drive.poses[20], [2.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(drive.poses[-1], [2.0, -1.0, 0.5 / 0.3], atol=1e-12)
    np.testing.assert_array_equal(drive.wheel_speeds[19], [10.0, 10.0])
    np.testing.assert_array_equal(drive.wheel_speeds[20], [-5.0, 5.0])


def test_drive_commands_keeps_the_heading_wrapped_over_many_turns():
    drive = les.drive_commands([(-20.0, 20.0, 60.0)], dt=0.1)    # omega = 6.67 rad/s: 64 turns
    th = drive.poses[:, 2]
    assert th.min() >= -np.pi and th.max() < np.pi
    np.testing.assert_allclose(drive.poses[:, :2], 0.0)
    np.testing.assert_allclose(np.cos(th[-1]), np.cos(600 * 0.1 * 20 / 3))


@pytest.mark.parametrize(
    ("commands", "kwargs", "field"),
    [
        ([], {}, "commands"),
        ([(1.0, 2.0)], {}, "commands"),
        ([(1.0, np.nan, 1.0)], {}, "commands"),
        ([(1.0, 1.0, -1.0)], {}, "commands"),
        ([(1.0, 1.0, 0.01)], {}, r"commands\[0\] duration"),
        ([(1.0, 1.0, 1.0)], {"dt": -0.1}, "dt"),
        ([(1.0, 1.0, 1.0)], {"x0": [0.0]}, "x0"),
        ([(1.0, 1.0, 1500.0)] * 2, {}, "commands"),
    ],
)
def test_drive_commands_rejects_bad_input(commands, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        les.drive_commands(commands, **kwargs)


# ------------------------------------------------------------------ exercise checks
def todo(*args):
    raise NotImplementedError


def test_body_to_wheel_check():
    assert ex.check_body_to_wheel(body_to_wheel).ok
    assert ex.check_body_to_wheel(todo).status == "not attempted"
    assert ex.check_body_to_wheel(lambda v, w, r, b: None).status == "not attempted"

    def from_formula(v, w, r, b):
        return (v - w * b / 2) / r, (v + w * b / 2) / r

    assert ex.check_body_to_wheel(from_formula).ok
    mistakes = {
        "left and right are swapped": lambda v, w, r, b: ((v + w * b / 2) / r, (v - w * b / 2) / r),
        "b / 2 from the middle": lambda v, w, r, b: ((v - w * b) / r, (v + w * b) / r),
        "rim speeds in m/s": lambda v, w, r, b: (v - w * b / 2, v + w * b / 2),
        "mixed up": lambda v, w, r, b: ((v - w * b / 2) * r, (v + w * b / 2) * r),
        "Eqs. (27)-(28)": lambda v, w, r, b: (v / r, v / r),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_body_to_wheel(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_body_to_wheel_check_reports_crashes_and_shapes():
    fb = ex.check_body_to_wheel(lambda v, w, r, b: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_body_to_wheel(lambda v, w, r, b: v / r)
    assert fb.status == "incorrect" and "shape" in fb.message


def my_wheel_step(x, wheels, dt, r, b):
    v = r * (wheels[0] + wheels[1]) / 2
    w = r * (wheels[1] - wheels[0]) / b
    return np.array([x[0] + v * np.cos(x[2]) * dt, x[1] + v * np.sin(x[2]) * dt,
                     (x[2] + w * dt + np.pi) % (2 * np.pi) - np.pi])


def test_wheel_step_check():
    assert ex.check_wheel_step(my_wheel_step).ok
    assert ex.check_wheel_step(todo).status == "not attempted"
    assert ex.check_wheel_step(lambda *a: None).status == "not attempted"

    def body(wheels, r, b):
        return np.array(wheel_to_body(wheels[0], wheels[1], r, b))

    def move(x, v, dt, th=None):
        th = x[2] if th is None else th
        return [x[0] + v * np.cos(th) * dt, x[1] + v * np.sin(th) * dt]

    mistakes = {
        "not wrapped": lambda x, wh, dt, r, b: np.array(
            [*move(x, body(wh, r, b)[0], dt), x[2] + body(wh, r, b)[1] * dt]),
        "sin and cos are swapped": lambda x, wh, dt, r, b: np.array(
            [x[0] + body(wh, r, b)[0] * np.sin(x[2]) * dt, x[1] + body(wh, r, b)[0] * np.cos(x[2]) * dt,
             wrap_angle(x[2] + body(wh, r, b)[1] * dt)]),
        "wheels swapped": lambda x, wh, dt, r, b: my_wheel_step(x, wh[::-1], dt, r, b),
        "NEW heading": lambda x, wh, dt, r, b: np.array(
            [*move(x, body(wh, r, b)[0], dt, x[2] + body(wh, r, b)[1] * dt),
             wrap_angle(x[2] + body(wh, r, b)[1] * dt)]),
        "dt is missing": lambda x, wh, dt, r, b: my_wheel_step(x, wh, 1.0, r, b),
        "mean WHEEL speed": lambda x, wh, dt, r, b: np.array(
            [*move(x, wh.mean(), dt), wrap_angle(x[2] + body(wh, r, b)[1] * dt)]),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_wheel_step(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_wheel_step_check_without_a_known_mistake_still_shows_the_case():
    fb = ex.check_wheel_step(lambda *a: np.zeros(3))
    assert fb.status == "incorrect" and "expected" in fb.message and "got [0" in fb.message


def test_turn_radius_check():
    # v = 0.05 * 20 / 2 = 0.5 m/s, omega = 0.05 * 4 / 0.3 = 2/3 rad/s: radius 0.75 m
    assert ex.check_turn_radius(0.75).ok
    assert ex.check_turn_radius(0.15 * 20 / 4).ok
    assert ex.check_turn_radius(None).status == "not attempted"
    mistakes = {
        "curvature": 4 / 3,
        "factor 1/2": 1.5,
        "whole wheel base": 0.375,
        "sign is flipped": -0.75,
        "inner (left) wheel": 0.6,
        "outer (right) wheel": 0.9,
        "find v and omega first": 2.0,
    }
    for phrase, value in mistakes.items():
        fb = ex.check_turn_radius(value)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)
    assert ex.check_turn_radius("big").status == "incorrect"
    # another command: equal and opposite wheels give a zero radius (spin in place)
    assert ex.check_turn_radius(0.0, omega_l=-3.0, omega_r=3.0).ok
    with pytest.raises(ValueError, match=r"^omega_r"):
        ex.check_turn_radius(1.0, omega_l=3.0, omega_r=3.0)


# ------------------------------------------------------------------ transfer: the centre of the turn
def assert_named_on_several_cases(mistakes, cases, reference, diagnose):
    """Each known mistake is named on at least two of the check's cases.

    The diagnosis runs on whichever case fails first, so a mistake must be recognised on every case
    where it shows; on a case where two mistakes give the same numbers (a dropped sign and the wrong
    side, for a right turn) the first of them is named, which is then right too.
    """
    for wrong, message in mistakes:
        named = 0
        for args in cases:
            try:
                got = wrong(*args)
            except ZeroDivisionError:       # e.g. the curvature of a spin on the spot
                continue
            expected = reference(*args)
            if np.allclose(got, expected):
                continue
            said = diagnose(got, expected, args)
            if said != message:
                earlier = [w for w, m in mistakes if m == said]
                assert earlier and np.allclose(earlier[0](*args), got), (message, args, said)
                continue
            named += 1
        assert named >= 2, message
def my_turn_centre(pose, wheels, r, b):
    v, w = wheel_to_body(wheels[0], wheels[1], r, b)
    R = v / w
    return np.array([pose[0] - R * np.sin(pose[2]), pose[1] + R * np.cos(pose[2])])


def test_turn_centre_reference_is_the_centre_of_the_exact_arc():
    from lfteach.kinematics import unicycle_exact_step

    for pose, wheels, r, b in ex._CENTRE_CASES:
        u = np.array(wheel_to_body(wheels[0], wheels[1], r, b))
        centre = ex._turn_centre(pose, wheels, r, b)
        path = np.array([unicycle_exact_step(pose, u, t) for t in np.linspace(0.5, 5.0, 10)])
        np.testing.assert_allclose(np.linalg.norm(path[:, :2] - centre, axis=1), abs(u[0] / u[1]), atol=1e-12)


def test_turn_centre_check():
    assert ex.check_turn_centre(my_turn_centre).ok
    assert ex.check_turn_centre(todo).status == "not attempted"
    assert ex.check_turn_centre(lambda *a: None).status == "not attempted"
    assert ex.check_turn_centre(None).status == "not attempted"

    def radius(w, r, b):
        v, om = wheel_to_body(w[0], w[1], r, b)
        return v / om

    def left(p):
        return np.array([-np.sin(p[2]), np.cos(p[2])])

    mistakes = {
        "sign of R = v / omega was dropped": lambda p, w, r, b: p[:2] + abs(radius(w, r, b)) * left(p),
        "on the wrong side": lambda p, w, r, b: p[:2] - radius(w, r, b) * left(p),
        "robot's own frame": lambda p, w, r, b: p[:2] + np.array([0.0, radius(w, r, b)]),
        "add the robot's position": lambda p, w, r, b: radius(w, r, b) * left(p),
        "AHEAD of the robot": lambda p, w, r, b: p[:2] + radius(w, r, b) * np.array(
            [np.cos(p[2]), np.sin(p[2])]),
        "the curvature (1/m)": lambda p, w, r, b: p[:2] + left(p) / radius(w, r, b),
        "twice as far": lambda p, w, r, b: p[:2] + 2 * radius(w, r, b) * left(p),
        "half as far": lambda p, w, r, b: p[:2] + radius(w, r, b) / 2 * left(p),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_turn_centre(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_turn_centre_mistakes_are_named_on_more_than_one_case():
    # the diagnosis is computed for whichever case fails, so a mistake is named wherever it shows
    assert_named_on_several_cases(ex._CENTRE_MISTAKES, ex._CENTRE_CASES, ex._turn_centre,
                                  ex._diagnose_centre)


def test_turn_centre_check_without_a_known_mistake_shows_the_case():
    fb = ex.check_turn_centre(lambda *a: np.array([7.0, 7.0]))
    assert fb.status == "incorrect"
    assert "expected [0.64043, 2.65819]" in fb.message and "got [7., 7.]" in fb.message
    assert "find the signed radius R = v / omega first" in fb.message
    fb = ex.check_turn_centre(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_turn_centre(lambda *a: "here")
    assert fb.status == "incorrect" and "not a number" in fb.message
    fb = ex.check_turn_centre(lambda p, *a: p)
    assert fb.status == "incorrect" and "shape" in fb.message


def test_turn_centre_check_is_not_fooled_by_an_attempt_that_changes_its_input():
    def in_place(pose, wheels, r, b):
        pose[2] = 0.0               # changes the learner's copy only
        return my_turn_centre(pose, wheels, r, b)

    assert ex.check_turn_centre(in_place).status == "incorrect"
    assert ex.check_turn_centre(my_turn_centre).ok
    assert ex._CENTRE_CASES[0][0][2] == 0.5


# ------------------------------------------------------------------ transfer: a car-like robot
def my_bicycle_step(pose, u, dt, L):
    v, delta = u
    w = v * np.tan(delta) / L
    return np.array([pose[0] + v * np.cos(pose[2]) * dt, pose[1] + v * np.sin(pose[2]) * dt,
                     wrap_angle(pose[2] + w * dt)])


def test_bicycle_reference_turns_at_the_yaw_rate_of_the_pure_pursuit_notebook():
    from lfteach.kinematics import unicycle_step
    from lfteach.pure_pursuit import bicycle_yaw_rate

    for pose, u, dt, L in ex._BICYCLE_CASES:
        want = unicycle_step(pose, [u[0], bicycle_yaw_rate(u[0], u[1], L)], dt)
        np.testing.assert_allclose(ex._bicycle_step(pose, u, dt, L), want, atol=1e-15)


def test_bicycle_step_check():
    assert ex.check_bicycle_step(my_bicycle_step).ok
    assert ex.check_bicycle_step(todo).status == "not attempted"
    assert ex.check_bicycle_step(lambda *a: None).status == "not attempted"

    def step(rate=None, move=None, wrap=True):
        def fn(p, u, dt, L):
            v, d = u
            w = v * np.tan(d) / L if rate is None else rate(v, d, L)
            th = p[2] if move is None else move(p[2], w, d, dt)
            th_new = p[2] + w * dt
            return np.array([p[0] + v * np.cos(th) * dt, p[1] + v * np.sin(th) * dt,
                             wrap_angle(th_new) if wrap else th_new])
        return fn

    mistakes = {
        "not wrapped": step(wrap=False),
        "FRONT wheel": step(rate=lambda v, d, L: v * np.sin(d) / L),
        "small steering angles": step(rate=lambda v, d, L: v * d / L),
        "already in radians": step(rate=lambda v, d, L: v * np.tan(np.deg2rad(d)) / L),
        "wheelbase L is missing": step(rate=lambda v, d, L: v * np.tan(d)),
        "curvature of the path": step(rate=lambda v, d, L: np.tan(d) / L),
        "theta + delta": step(move=lambda th, w, d, dt: th + d),
        "NEW heading": step(move=lambda th, w, d, dt: th + w * dt),
        "turns the wrong way": step(rate=lambda v, d, L: -v * np.tan(d) / L),
    }
    for phrase, fn in mistakes.items():
        fb = ex.check_bicycle_step(fn)
        assert fb.status == "incorrect" and phrase in fb.message, (phrase, fb.message)


def test_bicycle_mistakes_are_named_on_more_than_one_case():
    assert_named_on_several_cases(ex._BICYCLE_MISTAKES, ex._BICYCLE_CASES, ex._bicycle_step,
                                  ex._diagnose_bicycle)


def test_bicycle_step_check_without_a_known_mistake_shows_the_case():
    fb = ex.check_bicycle_step(lambda p, u, dt, L: np.asarray(p) + 1.0)
    assert fb.status == "incorrect" and "expected" in fb.message and "got [1." in fb.message
    assert "find the centre of the turn" in fb.message
    fb = ex.check_bicycle_step(lambda *a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_bicycle_step(lambda p, u, dt, L: p[:2])
    assert fb.status == "incorrect" and "shape" in fb.message


@pytest.mark.parametrize("check", [ex.check_turn_centre, ex.check_bicycle_step])
def test_transfer_checks_never_raise(check):
    odd = [np.inf, np.nan, 1e308, 1j, "x", {}, [], [[1, 2], [3]], object(), np.zeros(0),
           np.full(3, np.inf), True]
    for value in odd:
        assert check(lambda *a, value=value: value).status == "incorrect", value
    for fn in (5, "f", np.eye(3)):
        assert check(fn).status == "incorrect", fn
    assert check(None).status == check(...).status == "not attempted"
