"""Notebook 08's library side: lfteach.lessons.pid and lfteach.exercises.pid.

The toy model is checked against closed forms (geometric decay of the error, the
standing error v/Kp, the gap as the integral of the speed difference) and
against the library's controller run by hand.
"""

import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach.exercises import pid as pid_checks
from lfteach.exercises.pid import (
    accel_error_run,
    check_accel_error,
    check_follower_speed,
    check_integral_clamp,
    check_standing_error,
)
from lfteach.lessons.pid import draw_gap, draw_windup, simulate_gap
from lfteach.pid import PIDConfig, distance_keeping_step, pid_init


def test_gap_integrates_the_speed_difference_and_commands_are_bounded():
    run = simulate_gap(kp=1.5, ki=0.2, d0=8.0, v_leader=0.7, v_max=1.2, dt=0.05, duration=20.0)
    assert run.ts.shape == (401,) and run.u.shape == (400,)
    assert np.allclose(np.diff(run.gap), (0.7 - run.u) * 0.05, atol=1e-12)
    assert np.all((run.u >= 0.0) & (run.u <= 1.2))
    assert np.all(np.isin(run.u[run.saturated], [0.0, 1.2]))
    assert run.saturated[0]                            # 6 m too far: full speed at first
    assert np.all(np.abs(run.integral) <= 0.5 + 1e-12)
    assert np.allclose(run.error, run.gap[:-1] - 2.0)


def test_corrected_controller_is_distance_keeping_step_run_by_hand():
    cfg = PIDConfig(kp=0.8, ki=0.3, integral_limit=0.5, output_min=0.0, output_max=2.0,
                    hold_time=0.0, stop_output=0.0)
    state, gap, us = pid_init(cfg), 4.0, []
    for _ in range(150):
        state, terms = distance_keeping_step(cfg, state, 2.0, gap, 1.0, 0.1)
        us.append(terms.u)
        gap += (1.0 - terms.u) * 0.1
    run = simulate_gap(kp=0.8, ki=0.3, d0=4.0, duration=15.0)
    assert np.allclose(run.u, us, atol=1e-12)
    assert run.gap[-1] == pytest.approx(gap, abs=1e-9)


def test_p_with_feedforward_decays_geometrically():
    # e_(k+1) = e_k - kp e_k dt, so e_k = e_0 (1 - kp dt)^k while nothing saturates
    run = simulate_gap(kp=1.0, ki=0.0, d0=3.0, v_max=10.0, duration=5.0)
    k = np.arange(51)
    assert np.allclose(run.gap - 2.0, 1.0 * 0.9**k, atol=1e-12)


def test_paper_sign_makes_a_too_far_follower_fall_behind():
    run = simulate_gap(kp=1.0, ki=0.0, d0=3.0, paper_sign=True, v_max=10.0, duration=30.0)
    assert np.allclose(run.error, 2.0 - run.gap[:-1])             # Eq. (24) as printed
    assert np.all(np.diff(run.gap) > 0.0)                         # the gap only grows
    # growth (1 + kp dt)^k until the command hits 0; then the gap grows at v_leader
    assert run.gap[1] - 2.0 == pytest.approx(1.1)
    stopped = run.u == 0.0
    assert stopped[-1] and np.allclose(np.diff(run.gap)[stopped], 0.1)
    # and a follower that is too close speeds up into the leader
    close = simulate_gap(kp=1.0, ki=0.0, d0=1.5, paper_sign=True, duration=10.0)
    assert close.gap.min() < 0.0
    assert not simulate_gap(kp=1.0, ki=0.0, d0=1.5, duration=10.0).gap.min() < 1.4


def test_without_feedforward_the_follower_trails_by_v_over_kp():
    for kp, v in ((1.0, 1.0), (0.5, 0.8), (2.0, 0.6)):
        run = simulate_gap(kp=kp, ki=0.0, feedforward=False, v_leader=v, v_max=5.0, d0=2.0,
                           duration=60.0)
        assert run.gap[-1] - 2.0 == pytest.approx(v / kp, abs=1e-6)
        assert run.u[-1] == pytest.approx(v, abs=1e-6)
    with_ff = simulate_gap(kp=1.0, ki=0.0, d0=2.0, duration=60.0)
    assert with_ff.gap[-1] == pytest.approx(2.0, abs=1e-9)


def test_integral_removes_the_standing_error_up_to_its_clamp():
    run = simulate_gap(kp=1.0, ki=0.2, feedforward=False, integral_limit=2.0, duration=120.0)
    assert run.gap[-1] == pytest.approx(2.0, abs=1e-3)
    # a clamp of 0.5 m/s leaves (v - 0.5) / kp
    clamped = simulate_gap(kp=1.0, ki=0.2, feedforward=False, integral_limit=0.5, duration=120.0)
    assert clamped.gap[-1] == pytest.approx(2.5, abs=1e-3)


def test_windup_without_anti_windup_and_bounded_overshoot_with_it():
    kw = dict(kp=1.0, ki=0.1, d0=12.0, v_max=1.5, duration=60.0)
    naive = simulate_gap(anti_windup=False, **kw)
    guarded = simulate_gap(anti_windup=True, **kw)
    # both saturate at full speed for a long time at first
    assert naive.saturated[:100].all() and guarded.saturated[:100].all()
    # the textbook integral is the plain running sum of ki e dt ...
    assert np.allclose(naive.integral, np.cumsum(0.1 * naive.error * 0.1), atol=1e-12)
    assert naive.integral.max() > 5.0
    # ... which carries the follower through the leader; the guarded one overshoots < 0.1 m
    assert naive.gap.min() < 0.0
    assert guarded.gap.min() > 2.0 - 0.1
    assert np.abs(guarded.integral).max() <= 0.5


def test_textbook_derivative_term_by_hand():
    # kp = ki = 0, no feedforward: u0 = 0 (no derivative on the first step), then the gap
    # grows by v dt, so u1 = kd (e1 - e0) / dt = kd v
    run = simulate_gap(kp=0.0, ki=0.0, kd=0.5, feedforward=False, anti_windup=False, duration=0.2)
    assert run.u.tolist() == pytest.approx([0.0, 0.5])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"kp": -1.0}, "kp"),
        ({"ki": math.nan}, "ki"),
        ({"kd": -0.1}, "kd"),
        ({"d_desired": 0.0}, "d_desired"),
        ({"d0": math.inf}, "d0"),
        ({"v_leader": -1.0}, "v_leader"),
        ({"v_max": 0.0}, "v_max"),
        ({"integral_limit": 0.0}, "integral_limit"),
        ({"dt": 0.0}, "dt"),
        ({"duration": 0.01}, "duration"),
    ],
)
def test_simulate_gap_rejects_bad_input_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        simulate_gap(**kwargs)


# ------------------------------------------------------------------ the figures
def test_the_gap_figure_draws_gap_command_and_integral_with_every_axis_labelled():
    run = simulate_gap(kp=1.5, ki=0.2, duration=10.0)
    fig = Figure()
    draw_gap(run, fig, d_desired=2.0, v_leader=1.0)
    assert unlabelled_axes(fig) == []
    ax_d, ax_u = fig.axes
    assert ax_d.get_ylabel() == "gap [m]" and ax_u.get_ylabel() == "speed [m/s]"
    np.testing.assert_allclose(ax_d.lines[0].get_ydata(), run.gap)
    np.testing.assert_allclose(ax_u.lines[0].get_ydata(), run.u)
    np.testing.assert_allclose(ax_u.lines[1].get_ydata(), run.integral)


def test_the_windup_figure_shades_the_last_runs_saturation_and_labels_every_axis():
    textbook = simulate_gap(d0=12.0, v_max=1.5, anti_windup=False, duration=40.0)
    guarded = simulate_gap(d0=12.0, v_max=1.5, duration=40.0)
    fig = Figure()
    draw_windup({"textbook": textbook, "guarded": guarded}, fig, title="windup")
    assert unlabelled_axes(fig) == []                   # the upper two share the bottom one's time label
    top, middle, bottom = fig.axes
    assert top.get_title() == "windup" and bottom.get_xlabel() == "time [s]"
    assert [line.get_label() for line in top.lines[:2]] == ["textbook", "guarded"]
    np.testing.assert_allclose(bottom.lines[0].get_ydata(), textbook.integral)
    assert guarded.saturated.any() and len(middle.collections) == len(bottom.collections) == 1


# ------------------------------------------------------------------ exercise checks


def _todo(*args):
    raise NotImplementedError


def test_check_follower_speed():
    assert check_follower_speed(lambda dd, da, v, kp: v + kp * (da - dd)).ok
    fb = check_follower_speed(lambda dd, da, v, kp: v + kp * (dd - da))
    assert fb.status == "incorrect" and "Eq. (24)" in fb.message and "erratum 7" in fb.message
    fb = check_follower_speed(lambda dd, da, v, kp: kp * (da - dd))
    assert fb.status == "incorrect" and "feedforward is missing" in fb.message
    fb = check_follower_speed(lambda dd, da, v, kp: kp * (dd - da))
    assert "Both the feedforward" in fb.message
    fb = check_follower_speed(lambda dd, da, v, kp: v + (da - dd))
    assert "gain is missing" in fb.message
    assert check_follower_speed(_todo).status == "not attempted"
    fb = check_follower_speed(lambda dd, da, v, kp: undefined_name)  # noqa: F821
    assert fb.status == "incorrect" and "NameError" in fb.message


def test_check_integral_clamp():
    assert check_integral_clamp(lambda i, e, ki, dt, lim: float(np.clip(i + ki * e * dt, -lim, lim))).ok
    fb = check_integral_clamp(lambda i, e, ki, dt, lim: i + ki * e * dt)
    assert fb.status == "incorrect" and "above +limit and was not clamped" in fb.message
    fb = check_integral_clamp(lambda i, e, ki, dt, lim: min(i + ki * e * dt, lim))
    assert fb.status == "incorrect" and "below -limit" in fb.message
    fb = check_integral_clamp(lambda i, e, ki, dt, lim: min(max(i + ki * e, -lim), lim))
    assert "time step is missing" in fb.message
    fb = check_integral_clamp(lambda i, e, ki, dt, lim: -min(max(i + ki * e * dt, -lim), lim))
    assert "sign is flipped" in fb.message
    assert check_integral_clamp(_todo).status == "not attempted"


def test_check_standing_error():
    assert check_standing_error(1.6).ok
    assert check_standing_error(0.8 / 0.5).ok
    for wrong, words in ((-1.6, "wrong sign"), (3.6, "the gap d_actual itself"),
                         (0.625, "Upside down"), (0.4, "divide, do not multiply")):
        fb = check_standing_error(wrong)
        assert fb.status == "incorrect" and words in fb.message, (wrong, fb)
    fb = check_standing_error(1.0)
    assert fb.status == "incorrect" and "u = kp * e = v_leader" in fb.message
    assert check_standing_error(None).status == "not attempted"
    assert check_standing_error(...).status == "not attempted"
    assert check_standing_error(2.0, v_leader=1.0, kp=0.5).ok


# ------------------------------------------------------------------ Exercise 4: an accelerating leader


def _wrong_after(n, right, wrong):
    """A learner's function that is right on the check's first ``n`` cases and wrong from then on."""
    calls = []

    def fn(*args):
        calls.append(args)
        return right(*args) if len(calls) <= n else wrong(*args)

    return fn


def _settled_error_by_hand(a, kp, ki, dt=0.1, steps=3000):
    """The toy model run by hand, u = kp e + I, I += ki e dt, no feedforward, no bounds."""
    e, integral, v, u = 0.0, 0.0, 1.0, 0.0
    for _ in range(steps):
        integral += ki * e * dt
        u = kp * e + integral
        e += (v - u) * dt
        v += a * dt
    return e


@pytest.mark.parametrize("a, kp, ki", pid_checks._ACCEL_CASES)
def test_accel_error_is_what_a_run_settles_at(a, kp, ki):
    assert _settled_error_by_hand(a, kp, ki) == pytest.approx(a / ki, abs=1e-6)
    if a > 0:
        assert accel_error_run(a, kp, ki) == pytest.approx(a / ki, abs=1e-4)
    else:  # a braking leader: start it fast and far enough behind, stop before it stands still
        run = accel_error_run(a, kp, ki, d_desired=10.0, v0=3.0, duration=28.0)
        assert run == pytest.approx(a / ki, abs=0.01)
    # with the feedforward of Eq. (25) the error goes to zero instead (here from 1 m too far)
    cfg = PIDConfig(kp=kp, ki=ki)
    state, gap, v = pid_init(cfg), 11.0, 3.0
    for _ in range(1500):
        state, terms = distance_keeping_step(cfg, state, 10.0, gap, v, 0.1)
        gap += (v - terms.u) * 0.1
        v += a * 0.1
    assert gap - 10.0 == pytest.approx(0.0, abs=1e-6)


# What a learner may write wrong, and the words the check must use for it.
_ACCEL_WRONG = {
    "a / kp": (lambda a, kp, ki: a / kp, "a / K_p, the reasoning of Exercise 3"),
    "zero": (lambda a, kp, ki: 0.0, "Zero is right only for a leader at constant speed"),
    "sign": (lambda a, kp, ki: -a / ki, "wrong sign"),
    "upside down": (lambda a, kp, ki: ki / a, "Upside down"),
    "multiplied": (lambda a, kp, ki: a * ki, "divide by K_i, do not multiply"),
    "kp in it": (lambda a, kp, ki: a / (kp * ki), "K_p does not enter"),
}


def test_check_accel_error_passes_the_solution_and_is_kind_to_the_placeholder():
    fb = check_accel_error(lambda a, kp, ki: a / ki)
    assert fb.ok, fb
    assert "settles 0.5 m too far" in fb.message               # the run agrees
    assert check_accel_error(lambda a, kp, ki: np.float64(a) / ki).ok
    assert check_accel_error(_todo).status == "not attempted"
    assert check_accel_error(lambda a, kp, ki: None).status == "not attempted"
    assert check_accel_error(...).status == "not attempted"


@pytest.mark.parametrize("mistake", list(_ACCEL_WRONG))
def test_check_accel_error_names_each_mistake_on_every_case(mistake):
    wrong, words = _ACCEL_WRONG[mistake]
    fb = check_accel_error(wrong)
    assert fb.status == "incorrect" and words in fb.message, fb
    named = 0
    for n, args in enumerate(pid_checks._ACCEL_CASES):
        if math.isclose(wrong(*args), args[0] / args[2]):
            continue                                 # this mistake does no harm on this case (K_p = 1)
        fb = check_accel_error(_wrong_after(n, lambda a, kp, ki: a / ki, wrong))
        assert fb.status == "incorrect" and words in fb.message, (n, fb)
        assert f"({', '.join(f'{x:g}' for x in args)})" in fb.message, (n, fb)
        named += 1
    assert named >= 3


def test_check_accel_error_without_a_known_mistake_and_odd_answers():
    fb = check_accel_error(lambda a, kp, ki: 1.0)
    assert fb.status == "incorrect"
    assert "(0.05, 1, 0.1)" in fb.message and "0.5" in fb.message and "1" in fb.message
    assert "Which term of u = K_p e + I grows" in fb.message
    # a hard-coded right answer for the notebook's numbers fails on the next leader
    fb = check_accel_error(lambda a, kp, ki: 0.5)
    assert fb.status == "incorrect" and "(0.2, 0.5, 0.25)" in fb.message
    fb = check_accel_error(lambda a, kp, ki: a / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = check_accel_error(lambda a, kp, ki: "far")
    assert fb.status == "incorrect"
