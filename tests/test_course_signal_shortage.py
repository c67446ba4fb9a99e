"""Notebook 11 (follower signal shortage): the stale-link runner, its figure and the exercise checks."""

import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach import sensors
from lfteach.exercises import signal_shortage as ex
from lfteach.lessons.outages import quiet_logs
from lfteach.lessons.signal_shortage import (
    POLICIES,
    draw_policies,
    extrapolate_last_velocity,
    stale_link_runs,
)

# ------------------------------------------------------------------ extrapolate_last_velocity


def test_extrapolation_is_a_straight_line_at_the_last_speed():
    np.testing.assert_allclose(extrapolate_last_velocity([1.0, 2.0, 0.0], 2.0, 1.5), [4.0, 2.0])
    np.testing.assert_allclose(extrapolate_last_velocity([0.0, 0.0, math.pi / 4], 1.0, math.sqrt(2)),
                               [1.0, 1.0], atol=1e-12)
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, math.pi]])
    out = extrapolate_last_velocity(poses, np.array([1.0, 2.0]), 0.5)
    np.testing.assert_allclose(out, [[0.5, 0.0], [0.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(extrapolate_last_velocity([3.0, 4.0, 1.0], 5.0, 0.0), [3.0, 4.0])


def test_extrapolation_error_matches_the_arc_geometry():
    """Against the closed form: a robot on a circle, v = 1 m/s, omega = 0.2 rad/s."""
    v, w, T = 1.0, 0.2, 10.0
    rho = v / w
    true = np.array([rho * math.sin(w * T), rho * (1 - math.cos(w * T))])
    guess = extrapolate_last_velocity([0.0, 0.0, 0.0], v, T)
    assert np.linalg.norm(guess - true) == pytest.approx(ex.extrapolation_error(v, w, T))
    assert ex.extrapolation_error(v, 0.0, T) == 0.0
    # small angles: the error is about (1/2) v omega T^2
    assert ex.extrapolation_error(1.0, 0.01, 2.0) == pytest.approx(0.5 * 0.01 * 4.0, rel=1e-2)


def test_extrapolation_rejects_bad_input():
    with pytest.raises(ValueError, match=r"^pose"):
        extrapolate_last_velocity([0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match=r"^age"):
        extrapolate_last_velocity([0.0, 0.0, 0.0], 1.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        extrapolate_last_velocity([0.0, np.nan, 0.0], 1.0, 1.0)


# ------------------------------------------------------------------ stale_link_runs


@pytest.fixture(scope="module")
def runs():
    with quiet_logs():
        return stale_link_runs(20.0, loss_start=10.0, recovery=5.0, n_runs=8, seed=5)


def test_link_monitor_times_and_message_age(runs):
    r = runs
    assert r.policies == POLICIES == ("exact", "fold", "skip")
    assert r.t.shape == (350,) and r.rms_error.shape == (3, 350)
    inside = (r.t >= 10.0 - 1e-9) & (r.t < 30.0 - 1e-9)
    assert (r.lost == inside).all()
    # the last message came at 9.9 s; 5 s of silence: lost at 14.9 s; the next one at 30 s
    assert r.comm_lost_at == pytest.approx(14.9)
    assert r.comm_restored_at == pytest.approx(30.0)
    assert (r.dead_reckoning == ((r.t >= 14.9 - 1e-9) & (r.t < 30.0 - 1e-9))).all()
    np.testing.assert_allclose(r.message_age[inside], r.t[inside] - 9.9, atol=1e-9)
    np.testing.assert_allclose(r.message_age[~inside], 0.0, atol=1e-9)


def test_the_stale_position_drifts_like_a_straight_line_from_an_arc(runs):
    r = runs
    last = np.flatnonzero(r.lost)[-1]
    # the leader turned at 0.1 rad/s for 20 s: the straight line is off by the arc's geometry
    expected = ex.extrapolation_error(1.0, 0.1, r.message_age[last])
    assert r.extrapolation_error[last] == pytest.approx(expected, abs=0.5)
    assert (r.extrapolation_error[~r.lost][5:] < 0.6).all()      # a fresh message: the leader's own error


def test_fold_and_skip_differ_only_while_stale():
    with quiet_logs():
        r = stale_link_runs(0.0, loss_start=5.0, recovery=5.0, n_runs=4, seed=2)
    assert not r.lost.any() and math.isnan(r.comm_lost_at)
    np.testing.assert_array_equal(r.rms_error[1], r.rms_error[2])
    np.testing.assert_array_equal(r.nees[1], r.nees[2])
    assert all(math.isnan(v) for v in r.anees.values())


def test_skipping_is_dead_reckoning_while_stale(runs):
    r = runs
    skip = POLICIES.index("skip")
    # nothing fused: the predicted uncertainty only grows
    assert (np.diff(r.predicted_std[skip, r.lost]) > 0).all()
    assert r.rms_at_loss_end["skip"] < 1.0
    assert r.anees["skip"] < 6.0                                    # consistent or conservative


def test_a_stale_position_fused_as_exact_is_the_trap(runs):
    r = runs
    assert r.rms_at_loss_end["exact"] > 5.0
    assert r.rms_at_loss_end["exact"] > r.rms_at_loss_end["fold"] > r.rms_at_loss_end["skip"]
    assert r.anees["exact"] > 100 * r.anees["fold"] > 100 * r.anees["skip"]
    exact = POLICIES.index("exact")
    # the filter believes it: its predicted std stays far below its error
    assert r.predicted_std[exact, np.flatnonzero(r.lost)[-1]] < 0.1 * r.rms_at_loss_end["exact"]


def test_after_the_link_returns_skip_recovers_at_once(runs):
    r = runs
    skip = POLICIES.index("skip")
    after = r.t >= 31.0
    assert r.rms_error[skip, after].max() < 0.5
    assert np.isfinite(r.nees).all()


def test_the_policies_figure_draws_each_policy_with_every_axis_labelled(runs):
    fig = Figure()
    draw_policies(runs, fig)
    ax_err, ax_nees = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_err.get_ylabel() == "follower position error [m]" and ax_nees.get_xlabel() == "time [s]"
    for i in range(len(POLICIES)):
        np.testing.assert_allclose(ax_err.lines[2 * i].get_ydata(), runs.rms_error[i])
        np.testing.assert_allclose(ax_err.lines[2 * i + 1].get_ydata(), runs.predicted_std[i])
        np.testing.assert_allclose(ax_nees.lines[i].get_ydata(), runs.nees[i])
    assert len(ax_err.patches) == 1                                   # the link loss, shaded
    with quiet_logs():
        quiet = stale_link_runs(0.0, loss_start=1.0, recovery=1.0, n_runs=2)
    fig = Figure()
    draw_policies(quiet, fig)                                         # no loss: nothing shaded
    assert unlabelled_axes(fig) == [] and not fig.axes[0].patches


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"loss_duration": -1.0}, "loss_duration"),
    ({"loss_start": np.inf}, "loss_start"),
    ({"n_runs": 0}, "n_runs"),
    ({"speed_std": -0.1}, "speed_std"),
    ({"timeout": 0.0}, "timeout"),
    ({"dt": 0.0}, "dt"),
    ({"seed": 1.5}, "seed"),
])
def test_runner_names_a_bad_argument(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        stale_link_runs(**kwargs)


# ------------------------------------------------------------------ exercise checks


def _not_yet(*args):
    raise NotImplementedError


def _accept_by_hand(stamp, last_stamp, t):
    return stamp is not None and math.isfinite(stamp) and last_stamp < stamp <= t


def test_accept_message_check():
    assert ex.check_accept_message(_accept_by_hand).ok
    assert ex.check_accept_message(_not_yet).status == "not attempted"
    assert ex.check_accept_message(None).status == "not attempted"

    def empty(stamp, last_stamp, t):
        pass

    assert ex.check_accept_message(empty).status == "not attempted"

    def half(stamp, last_stamp, t):
        if stamp is not None and stamp > last_stamp:
            return True

    fb = ex.check_accept_message(half)
    assert fb.status == "incorrect" and "return True or False on every path" in fb.message

    mistakes = {
        (lambda s, last, t: s is not None and last <= s <= t): "duplicate",
        (lambda s, last, t: s is not None and math.isfinite(s) and s != last and s <= t): "out of order",
        (lambda s, last, t: s is not None and math.isfinite(s) and s > last): "from the future",
        (lambda s, last, t: s is not None and not s <= last and not s > t): "NaN",
        (lambda s, last, t: s is not None and math.isfinite(s) and last < s < t): "stamp <= t",
        (lambda s, last, t: s is not None and math.isfinite(s) and math.isfinite(last) and last < s <= t):
        "first message",
    }
    for fn, words in mistakes.items():
        fb = ex.check_accept_message(fn)
        assert fb.status == "incorrect" and words in fb.message, fb
    fb = ex.check_accept_message(lambda s, last, t: 1)
    assert fb.status == "incorrect" and "return True or False" in fb.message


def test_accept_message_reference_agrees_with_the_rule():
    for _, args, _ in ex._MESSAGE_CASES:
        assert ex.accept_message(*args) == _accept_by_hand(*args), args


def test_effective_noise_check():
    def by_hand(x, lxy, R, P):
        dx, dy = lxy[0] - x[0], lxy[1] - x[1]
        q = dx * dx + dy * dy
        J = np.array([[dx / math.sqrt(q), dy / math.sqrt(q)], [-dy / q, dx / q]])   # d(d, alpha)/d(x_l, y_l)
        return R + J @ P @ J.T

    assert ex.check_effective_noise(by_hand).ok
    assert ex.check_effective_noise(sensors.camera_effective_noise).ok
    assert ex.check_effective_noise(_not_yet).status == "not attempted"

    def J(x, lxy):
        return sensors.camera_jacobian_leader(x, lxy)

    mistakes = {
        (lambda x, lxy, R, P: R): "R_cam unchanged",
        (lambda x, lxy, R, P: R + P): "added P_l to R_cam directly",
        (lambda x, lxy, R, P: R + J(x, lxy).T @ P @ J(x, lxy)): "not J_l^T P_l J_l",
        (lambda x, lxy, R, P: R + J(x, lxy) @ P @ J(x, lxy)): "Transpose the second",
        (lambda x, lxy, R, P: R - J(x, lxy) @ P @ J(x, lxy).T): "with a plus",
        (lambda x, lxy, R, P: R + np.diag(np.diag(J(x, lxy) @ P @ J(x, lxy).T))): "off-diagonal",
    }
    for fn, words in mistakes.items():
        fb = ex.check_effective_noise(fn)
        assert fb.status == "incorrect" and words in fb.message, fb


def test_extrapolation_value_check():
    assert ex.check_extrapolation_error(8.937).ok
    assert ex.check_extrapolation_error(None).status == "not attempted"
    rho, phi = 5.0, 2.0
    wrong = {10.0: "small-angle", rho * (1 - math.cos(phi)): "only the sideways part",
             10.0 - rho * math.sin(phi): "only the along-track part", 2 * rho * math.sin(1.0): "chord",
             math.hypot(10 - rho * math.sin(math.degrees(2.0)), rho * (1 - math.cos(math.degrees(2.0)))):
             "radians", 3.0: "In the frame of the last pose", "x": "expected a distance"}
    for value, words in wrong.items():
        fb = ex.check_extrapolation_error(value)
        assert fb.status == "incorrect" and words in fb.message, (value, fb)


def test_the_runner_is_silent_but_reports_the_monitor_events():
    import logging

    records = []
    handler = logging.Handler()
    handler.emit = records.append
    logger = logging.getLogger("lfteach")
    logger.addHandler(handler)
    try:
        r = stale_link_runs(6.0, loss_start=1.0, recovery=1.0, n_runs=2)
    finally:
        logger.removeHandler(handler)
    assert records == []
    assert r.comm_lost_at == pytest.approx(5.9) and r.comm_restored_at == pytest.approx(7.0)


# ------------------------------------------------------------------ blind spots of exercises 2 and 3


def test_effective_noise_check_names_a_forgotten_r_cam():
    def J(x, lxy):                                          # d(range, bearing) / d(x_l, y_l), by hand
        dx, dy = lxy[0] - x[0], lxy[1] - x[1]
        q = dx * dx + dy * dy
        return np.array([[dx / math.sqrt(q), dy / math.sqrt(q)], [-dy / q, dx / q]])

    forgot = {
        (lambda x, lxy, R, P: J(x, lxy) @ P @ J(x, lxy).T): ("R_cam is missing", "only J_l P_l J_l^T"),
        (lambda x, lxy, R, P: -J(x, lxy) @ P @ -J(x, lxy).T): ("R_cam is missing", "only J_l P_l J_l^T"),
        (lambda x, lxy, R, P: J(x, lxy).T @ P @ J(x, lxy)): ("R_cam is missing", "wrong way round"),
        (lambda x, lxy, R, P: np.array(P)): ("R_cam is missing", "P_l, the predecessor's position"),
        (lambda x, lxy, R, P: np.array(R)): ("R_cam unchanged",),               # the other half, named before
    }
    for fn, words in forgot.items():
        fb = ex.check_effective_noise(fn)
        assert fb.status == "incorrect" and all(w in fb.message for w in words), fb


def test_effective_noise_check_knows_a_forgotten_r_cam_on_more_than_one_case():
    diagnose = ex.diagnose_by_variants(ex._R_MISTAKES)
    only_folded = ex._R_MISTAKES[1]
    assert "R_cam is missing" in only_folded[1]
    named = [diagnose(only_folded[0](*case), None, case) == only_folded[1] for case in ex._CASES_R]
    assert sum(named) >= 3                                  # all but P_l = 0, where it returns zeros


def test_extrapolation_check_names_every_angle_in_degrees():
    v, w, T = 1.0, 0.2, 10.0
    w_deg = math.degrees(w)

    def answer(rho, angle):
        return math.hypot(v * T - rho * math.sin(angle), rho * (1 - math.cos(angle)))

    in_degrees = {
        answer(v / w, math.degrees(w * T)): "not the sine of 2 degrees",       # sin of 114.6 (read as rad)
        answer(v / w, math.radians(w * T)): "you read phi = 2 as degrees",    # np.sin(np.deg2rad(2.0))
        answer(v / w_deg, w * T): "the radius v / omega is 0.0873 m",         # omega in deg/s for the radius
        answer(v / w_deg, math.radians(w_deg * T)): "the radius v / omega is 0.0873 m",
        answer(v / w_deg, w_deg * T): "the radius v / omega is 0.0873 m",     # degrees throughout
    }
    for value, words in in_degrees.items():
        for given in (value, round(value, 3)):               # to 3 decimals, as a learner might type it
            fb = ex.check_extrapolation_error(given)
            assert fb.status == "incorrect" and "radians" in fb.message.lower() and words in fb.message, (
                given, fb)


# ------------------------------------------------------------------ exercise 4: a braking predecessor


def _braking_by_hand(v, a, brake_after, age, *, stops=True, delay=True, clamp=True, stop_factor=2.0):
    tau = age - brake_after if delay else age
    tau = max(tau, 0.0) if clamp else tau
    if stops and tau >= v / a:
        return v * tau - v * v / (stop_factor * a)
    return a * tau * tau / 2


def test_braking_error_reference_by_a_simulation():
    dt = 1e-4
    for v, a, tb, age in ex.BRAKING_CASES:
        speed, pos, t = v, 0.0, 0.0
        while t < age - dt / 2:                             # the predecessor, by small steps
            if t >= tb - dt / 2:
                speed = max(0.0, speed - a * dt)
            pos += speed * dt
            t += dt
        assert ex.braking_error(v, a, tb, age) == pytest.approx(v * age - pos, abs=2e-3), (v, a, tb, age)


def test_braking_error_check_passes_a_solution_and_waits_for_an_attempt():
    assert ex.check_braking_error(_braking_by_hand).ok
    fb = ex.check_braking_error(ex.braking_error)
    assert fb.ok and "once it stands" in fb.message
    assert ex.check_braking_error(_not_yet).status == "not attempted"
    assert ex.check_braking_error(lambda *a: None).status == "not attempted"


def test_braking_error_check_names_each_mistake():
    mistakes = {
        "never stops": lambda v, a, tb, age: _braking_by_hand(v, a, tb, age, stops=False),
        "Count the braking time": lambda v, a, tb, age: _braking_by_hand(v, a, tb, age, delay=False),
        "not v**2 / a": lambda v, a, tb, age: _braking_by_hand(v, a, tb, age, stop_factor=1.0),
        "at once": lambda v, a, tb, age: v * max(0.0, age - tb),
        "how far the predecessor drove": lambda v, a, tb, age: v * age - _braking_by_hand(v, a, tb, age),
        "The sign": lambda v, a, tb, age: -_braking_by_hand(v, a, tb, age),
        "squares a negative tau": lambda v, a, tb, age: _braking_by_hand(v, a, tb, age, clamp=False),
    }
    for words, fn in mistakes.items():
        fb = ex.check_braking_error(fn)
        assert fb.status == "incorrect" and words in fb.message, (words, fb)


def test_braking_error_check_knows_each_mistake_on_more_than_one_case():
    for wrong, message in ex._BRAKING_MISTAKES:
        differ = named = 0
        for args in ex.BRAKING_CASES:
            got, expected = wrong(*args), ex.braking_error(*args)
            if math.isclose(got, expected, rel_tol=1e-9, abs_tol=1e-12):
                continue
            differ += 1
            named += ex._braking_hint(got, expected, args) == message
        assert differ >= 2 and named >= 2, (message, differ, named)


def test_braking_error_check_on_a_hard_coded_or_unknown_answer():
    fb = ex.check_braking_error(lambda v, a, tb, age: 8.0)           # the first case, hard-coded
    assert fb.status == "incorrect" and "(1.5, 0.3, 2, 10)" in fb.message
    assert "tau = 8 s" in fb.message and "v / a = 5 s" in fb.message
    fb = ex.check_braking_error(lambda v, a, tb, age: v * age / 2)
    assert fb.status == "incorrect" and "the guess is v * age = 12 m" in fb.message
    fb = ex.check_braking_error(lambda v, a, tb, age: [1.0, 2.0])
    assert fb.status == "incorrect" and "shape" in fb.message
