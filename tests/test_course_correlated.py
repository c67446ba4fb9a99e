"""Notebook 13b (correlated errors down the chain): lessons.correlated against closed forms, the
library's consider and joint updates and the full system; the exercise checks of
lfteach.exercises.correlated against independent references, fed every mistake they name.

The one-dimensional follower of :func:`lessons.correlated.repeated_readings` is held to exact
results: the folded filter is a scalar Kalman filter with the noise ``R + P_l`` (its variance
``1 / (1/P0 + n/(R + P_l))`` in closed form, its true error a weighted average of the readings),
and the tracked filter's claimed variance equals the variance of its error propagated exactly
through the linear recursion.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach import ekf
from lfteach.exercises import correlated as ex
from lfteach.lessons import correlated as lesson


# ----------------------------------------------------------------------- the full system
def test_the_full_system_claims_of_notebook_13b():
    """The notebook states, without running it, what the larger Q0 of earlier versions does with the
    cross-covariances ignored: the leader turns underconfident (about 1.7) and the followers look
    less overconfident (about 11 and 18) than with the right Q0. Check the claim on a smaller batch."""
    from lfteach import load_scenario, montecarlo

    sc = load_scenario().with_values({"simulation": {"duration": 30.0}, "faults": [],
                                      "estimator": {"cross_covariance": "ignored"}})
    old = sc.with_values({"estimator": {"process_position_std": 0.01, "process_heading_std": 0.002}})
    right = montecarlo.run(sc, n_runs=20, seed=13).consistency()["nees"]
    larger = montecarlo.run(old, n_runs=20, seed=13).consistency()["nees"]
    assert larger["leader"]["time_mean"] < 2.0 < 2.3 < right["leader"]["time_mean"] < 3.6
    assert 6.0 < larger["follower_1"]["time_mean"] < larger["follower_2"]["time_mean"] < 40.0
    assert right["follower_1"]["time_mean"] > 3 * larger["follower_1"]["time_mean"]
    assert right["follower_2"]["time_mean"] > 3 * larger["follower_2"]["time_mean"]


def _verdict(mean, share, passed, reason):
    return {"time_mean": mean, "share_in_band": share, "passed": passed, "reason": reason}


def test_report_table_has_a_row_per_robot_and_sensor_and_says_why_a_verdict_fails():
    report = {
        "nees": {"leader": _verdict(2.9, 0.91, True, "consistent: ..."),
                 "follower_1": _verdict(55.7, 0.0, False, "inconsistent: overconfident (P too small)")},
        "nis": {"camera": {"follower_1": _verdict(1.2, 0.3, False, "inconsistent: underconfident")}},
    }
    rows = lesson.report_table(report).splitlines()
    assert rows[0] == "| robot | what | mean | steps in band | verdict |" and len(rows) == 5
    assert rows[2] == "| leader | NEES | 2.9 | 91% | consistent |"
    assert rows[3] == "| follower_1 | NEES | 55.7 | 0% | overconfident (P too small) |"
    assert rows[4] == "| follower_1 | camera NIS | 1.2 | 30% | underconfident |"


class _Batch(NamedTuple):
    """What the lesson reads of a MonteCarloResult."""

    t: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    robots: tuple


def _batch(own_std, runs=40, steps=200, seed=1):
    """A follower whose position error is its leader's plus its own of std ``own_std`` (leader std 1)."""
    rng = np.random.default_rng(seed)
    t = 0.1 * np.arange(steps)
    e_lead = rng.standard_normal((runs, steps, 3))
    e_follow = e_lead + own_std * rng.standard_normal((runs, steps, 3))
    truth = rng.uniform(-5, 5, (runs, steps, 2, 3))
    estimate = truth - np.stack([e_lead, e_follow], axis=2)
    cov = np.broadcast_to(np.eye(3) * 0.01, (runs, steps, 2, 3, 3))
    return _Batch(t, truth, estimate, cov, ("leader", "follower_1"))


@pytest.mark.parametrize("own_std", [0.0, 0.5, 1.0, 3.0])
def test_error_correlation_is_the_correlation_of_the_two_position_errors(own_std):
    # corr(e, e + u) = 1 / sqrt(1 + s^2) for independent unit e and u of std s
    got = lesson.error_correlation(_batch(own_std), after=2.0)
    assert got == pytest.approx(1 / math.sqrt(1 + own_std**2), abs=0.03)
    with pytest.raises(ValueError, match=r"^after"):
        lesson.error_correlation(_batch(own_std), after=100.0)


def test_the_inherited_error_figure_draws_both_errors_and_the_claimed_band_with_labelled_axes():
    b = _batch(0.5)
    fig = Figure()
    ax = fig.subplots()
    assert lesson.draw_inherited_error(ax, b, run=3, title="t") is ax
    assert unlabelled_axes(fig) == []
    assert "[s]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
    lead, follow = ax.lines[:2]
    np.testing.assert_allclose(lead.get_ydata(), b.truth[3, :, 0, 0] - b.estimate[3, :, 0, 0])
    np.testing.assert_allclose(follow.get_ydata(), b.truth[3, :, 1, 0] - b.estimate[3, :, 1, 0])
    assert len(ax.collections) == 1                       # the +/-2 sigma band


# ------------------------------------------------------------- one dimension: a shared error
P0, PL, R = 1.0, 0.1**2, 0.05**2


@pytest.fixture(scope="module")
def demo():
    return lesson.repeated_readings(n_readings=30, n_runs=20_000, seed=3)


def test_the_folded_filter_claims_the_variance_of_independent_readings(demo):
    n = demo.n
    np.testing.assert_allclose(demo.claimed_std["ignored"] ** 2, 1 / (1 / P0 + n / (R + PL)), rtol=1e-12)


def test_the_folded_filters_true_error_is_a_weighted_average_that_keeps_the_leaders_error(demo):
    # e_n = P_n (e_0 / P0 + sum_k (e_l + v_k) / (R + PL)): its mean square in closed form
    n = demo.n
    Pn = 1 / (1 / P0 + n / (R + PL))
    mse = Pn**2 * (1 / P0 + n**2 * PL / (R + PL) ** 2 + n * R / (R + PL) ** 2)
    np.testing.assert_allclose(demo.actual_rms["ignored"] ** 2, mse, rtol=0.04)
    assert mse[-1] > PL > 20 * demo.claimed_std["ignored"][-1] ** 2      # the claim is far too small


def test_the_tracked_filter_claims_exactly_the_variance_its_errors_have():
    # propagate Var(e_f) and Cov(e_f, e_l) through e' = (1 + K) e - K e_l - K v with the filter's own K
    d = lesson.repeated_readings(n_readings=25, n_runs=20_000, seed=4)
    P, C, exact = P0, 0.0, [P0]
    for _ in range(25):
        S = P - 2 * C + PL + R
        K = (C - P) / S
        P, C = (1 + K) ** 2 * P - 2 * K * (1 + K) * C + K * K * (PL + R), (1 + K) * C - K * PL
        exact.append(P)
    np.testing.assert_allclose(d.claimed_std["tracked"] ** 2, exact, rtol=1e-10)
    np.testing.assert_allclose(d.actual_rms["tracked"], d.claimed_std["tracked"], rtol=0.03)
    # it levels off at the joint optimum (1/P0 + 1/PL)^-1, just under the leader's variance
    assert d.claimed_std["tracked"][-1] ** 2 == pytest.approx(1 / (1 / P0 + 1 / PL), rel=0.02)


def test_the_tracked_filter_is_the_librarys_consider_update_and_the_folded_one_its_update():
    d = lesson.repeated_readings(n_readings=10, n_runs=2)

    def h(x, c):
        return c - x

    def H(x, c):
        return -np.eye(1)

    def J(x, c):
        return np.eye(1)

    x, P, C = np.zeros(1), np.eye(1) * P0, np.zeros((1, 1))
    xf, Pf = np.zeros(1), np.eye(1) * P0
    for k in range(1, 11):
        r = ekf.consider_update(x, P, C, [0.3], h, H, J, np.eye(1) * R, np.eye(1) * PL, args=(np.zeros(1),),
                                angular_states=())
        x, P, C = r.update.x, r.update.P, r.C
        assert P[0, 0] == pytest.approx(d.claimed_std["tracked"][k] ** 2, rel=1e-9)
        f = ekf.update(xf, Pf, [0.3], lambda s: h(s, 0.0), lambda s: H(s, 0.0), np.eye(1) * (R + PL),
                       angular_states=())
        xf, Pf = f.x, f.P
        assert Pf[0, 0] == pytest.approx(d.claimed_std["ignored"][k] ** 2, rel=1e-9)


def test_repeated_readings_is_reproducible_and_rejects_bad_input():
    a, b = lesson.repeated_readings(5, 50, seed=2), lesson.repeated_readings(5, 50, seed=2)
    np.testing.assert_array_equal(a.actual_rms["tracked"], b.actual_rms["tracked"])
    for kwargs, field in [({"n_readings": 0}, "n_readings"), ({"n_runs": 1}, "n_runs"),
                          ({"leader_std": 0.0}, "leader_std"), ({"reading_std": -1.0}, "reading_std"),
                          ({"follower_std": np.nan}, "follower_std"), ({"seed": -1}, "seed")]:
        with pytest.raises(ValueError, match=rf"^{field}"):
            lesson.repeated_readings(**({"n_readings": 3, "n_runs": 10} | kwargs))


def test_the_repeated_readings_figure_labels_its_axes_and_draws_claims_and_truths(demo):
    fig = Figure()
    ax = fig.subplots()
    assert lesson.draw_repeated_readings(ax, demo) is ax
    assert unlabelled_axes(fig) == []
    assert "[m]" in ax.get_ylabel() and "[-]" in ax.get_xlabel()
    assert len(ax.lines) == 5                             # two filters x (claim, truth), and sigma_l
    np.testing.assert_allclose(ax.lines[3].get_ydata(), demo.claimed_std["ignored"][1:])


# --------------------------------------------------------------------- exercise 1: S with C
def _joint_S(H, J, P, C, P_l, R):
    """Independent reference: the covariance of [H J] [e_f; e_l] + v from the joint covariance."""
    G = np.hstack([H, J])
    return G @ np.block([[P, C], [C.T, P_l]]) @ G.T + R


def _todo(*args):
    raise NotImplementedError


def test_the_consider_S_reference_is_the_joint_covariance_of_the_reading():
    for case in ex.CONSIDER_CASES:
        np.testing.assert_allclose(ex.consider_S(*case), _joint_S(*case), rtol=1e-12)
        _, _, P, C, P_l, _ = case
        assert np.all(np.linalg.eigvalsh(np.block([[P, C], [C.T, P_l]])) > 0)     # a covariance
    # the cross terms matter on every case: both signs of H C J^T occur
    signs = {np.sign(np.trace(H @ C @ J.T)) for H, J, P, C, P_l, R in ex.CONSIDER_CASES}
    assert signs == {-1.0, 1.0}


def test_consider_S_check_passes_solutions_and_waits_for_an_attempt():
    assert ex.check_consider_S(_joint_S).ok
    assert ex.check_consider_S(lambda H, J, P, C, P_l, R: _joint_S(H, J, P, C, P_l, R).tolist()).ok
    assert ex.check_consider_S(_todo).status == "not attempted"
    assert ex.check_consider_S(lambda *a: None).status == "not attempted"


S_MISTAKES = {
    "The cross terms are missing": lambda H, J, P, C, Pl, R: H @ P @ H.T + J @ Pl @ J.T + R,
    "Only H C J^T is there": lambda H, J, P, C, Pl, R: H @ P @ H.T + H @ C @ J.T + J @ Pl @ J.T + R,
    "Only J C^T H^T is there": lambda H, J, P, C, Pl, R: H @ P @ H.T + J @ C.T @ H.T + J @ Pl @ J.T + R,
    "You doubled H C J^T": lambda H, J, P, C, Pl, R: H @ P @ H.T + 2 * H @ C @ J.T + J @ Pl @ J.T + R,
    "wrong sign": lambda H, J, P, C, Pl, R: _joint_S(H, J, P, -C, Pl, R),
    "P_l needs its Jacobian": lambda H, J, P, C, Pl, R: _joint_S(H, J, P, C, Pl, R) - J @ Pl @ J.T + Pl,
    "J P_l J^T is missing": lambda H, J, P, C, Pl, R: _joint_S(H, J, P, C, Pl, R) - J @ Pl @ J.T,
    "R is missing": lambda H, J, P, C, Pl, R: _joint_S(H, J, P, C, Pl, R) - R,
    "H P H^T is missing": lambda H, J, P, C, Pl, R: _joint_S(H, J, P, C, Pl, R) - H @ P @ H.T,
}


@pytest.mark.parametrize("text", S_MISTAKES)
def test_consider_S_check_names_each_mistake(text):
    fb = ex.check_consider_S(S_MISTAKES[text])
    assert fb.status == "incorrect" and text in fb.message, fb
    assert "test case 1 of 4" in fb.message and "CONSIDER_CASES[0]" in fb.message


def _named_on_cases(check, cases, wrong, text):
    """On how many cases a wrong function differs from the reference, and the check names it there."""
    differ = named = 0
    reference = ex.consider_S if check is ex.check_consider_S else ex.relative_cross
    for k in range(len(cases)):
        def only_here(*args, k=k):
            same = all(np.array_equal(a, b) for a, b in zip(args, cases[k], strict=True))
            return wrong(*args) if same else reference(*args)
        if np.allclose(wrong(*cases[k]), reference(*cases[k]), rtol=1e-7, atol=1e-12):
            continue
        differ += 1
        fb = check(only_here)
        named += fb.status == "incorrect" and text in fb.message
    return differ, named


@pytest.mark.parametrize("text", S_MISTAKES)
def test_consider_S_check_knows_each_mistake_on_every_case_it_shows_on(text):
    differ, named = _named_on_cases(ex.check_consider_S, ex.CONSIDER_CASES, S_MISTAKES[text], text)
    assert differ >= 3 and named == differ, (differ, named)


# ---------------------------------------------------------- exercise 2: a relative-position sensor
def _joint_cross(P, C, P_l, R):
    """Independent reference: the plain EKF on [x, y, theta, x_l, y_l], kept for its cross block."""
    Pj = np.block([[P, C], [C.T, P_l]])
    s0 = np.array([1.0, 2.0, 0.3, 4.0, 6.0])
    G = np.array([[-1.0, 0, 0, 1, 0], [0, -1.0, 0, 0, 1]])
    res = ekf.update(s0, Pj, G @ s0 + [0.1, -0.2], lambda s: G @ s, lambda s: G, R)
    return res.P[:3, 3:]


def _by_hand(P, C, P_l, R, *, H=None, J=None):
    H = np.array([[-1.0, 0, 0], [0, -1.0, 0]]) if H is None else H
    J = np.eye(2) if J is None else J
    S = H @ P @ H.T + H @ C @ J.T + J @ C.T @ H.T + J @ P_l @ J.T + R
    K = (P @ H.T + C @ J.T) @ np.linalg.inv(S)
    return K, S, H, J


def test_the_relative_cross_reference_is_the_joint_updates_cross_block():
    for case in ex.RELATIVE_CASES:
        np.testing.assert_allclose(ex.relative_cross(*case), _joint_cross(*case), rtol=1e-9, atol=1e-15)


def test_relative_cross_check_passes_solutions_including_the_sensor_read_the_other_way():
    assert ex.check_relative_cross(_joint_cross).ok
    # z = [x - x_l, y - y_l]: H and J both flipped is the same sensor; C' is the same
    flipped = lambda P, C, Pl, R: _cross_from(P, C, Pl, R, H=-ex.RELATIVE_H, J=-ex.RELATIVE_J)  # noqa: E731
    assert ex.check_relative_cross(flipped).ok
    assert ex.check_relative_cross(_todo).status == "not attempted"
    assert ex.check_relative_cross(None).status == "not attempted"


def _cross_from(P, C, Pl, R, **kw):
    K, _, H, J = _by_hand(P, C, Pl, R, **kw)
    return (np.eye(3) - K @ H) @ C - K @ J @ Pl


def _gain_without_cj(P, C, Pl, R):
    K, S, H, J = _by_hand(P, C, Pl, R)
    K = P @ H.T @ np.linalg.inv(S)
    return (np.eye(3) - K @ H) @ C - K @ J @ Pl


def _s_without_cross(P, C, Pl, R):
    H, J = ex.RELATIVE_H, ex.RELATIVE_J
    S = H @ P @ H.T + J @ Pl @ J.T + R
    K = (P @ H.T + C @ J.T) @ np.linalg.inv(S)
    return (np.eye(3) - K @ H) @ C - K @ J @ Pl


def _erratum_6_alone(P, C, Pl, R):
    H, J = ex.RELATIVE_H, ex.RELATIVE_J
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + J @ Pl @ J.T + R)
    return -K @ J @ Pl


def _variant(term):
    def wrong(P, C, Pl, R):
        K, _, H, J = _by_hand(P, C, Pl, R)
        return {"no KJP": (np.eye(3) - K @ H) @ C, "plus KJP": (np.eye(3) - K @ H) @ C + K @ J @ Pl,
                "no IKH": C - K @ J @ Pl}[term]
    return wrong


CROSS_MISTAKES = {
    "The gain lacks C J^T": _gain_without_cj,
    "S lacks its cross terms": _s_without_cross,
    "erratum 6 alone": _erratum_6_alone,
    "- K J P_l is missing": _variant("no KJP"),
    "K J P_l has the wrong sign": _variant("plus KJP"),
    "(I - K H) is missing": _variant("no IKH"),
    "The sign of H": lambda P, C, Pl, R: _cross_from(P, C, Pl, R, H=-ex.RELATIVE_H),
    "The sign of J": lambda P, C, Pl, R: _cross_from(P, C, Pl, R, J=-ex.RELATIVE_J),
}


@pytest.mark.parametrize("text", CROSS_MISTAKES)
def test_relative_cross_check_names_each_mistake(text):
    fb = ex.check_relative_cross(CROSS_MISTAKES[text])
    assert fb.status == "incorrect" and text in fb.message, fb


@pytest.mark.parametrize("text", CROSS_MISTAKES)
def test_relative_cross_check_knows_each_mistake_on_every_case_it_shows_on(text):
    differ, named = _named_on_cases(ex.check_relative_cross, ex.RELATIVE_CASES, CROSS_MISTAKES[text], text)
    assert differ >= 3 and named == differ, (differ, named)


def test_the_checks_catch_a_hard_coded_answer_and_explain_an_unknown_one():
    first = ex.relative_cross(*ex.RELATIVE_CASES[0])
    fb = ex.check_relative_cross(lambda *a: first)
    assert fb.status == "incorrect" and "test case 2 of 4" in fb.message
    assert "same as for test case 1" in fb.message and "does not follow its inputs" in fb.message
    fb = ex.check_relative_cross(lambda *a: 2 * ex.relative_cross(*a))
    assert fb.status == "incorrect" and "Work out H" in fb.message
    assert "entry [0, 0] of the (3, 2) result" in fb.message                # not the whole matrix
    fb = ex.check_consider_S(lambda *a: 3 * ex.consider_S(*a))
    assert fb.status == "incorrect" and "Expand E[y y^T]" in fb.message


@pytest.mark.parametrize("check", [ex.check_consider_S, ex.check_relative_cross], ids=lambda c: c.__name__)
@pytest.mark.parametrize("answer", [{}, object(), "S", [1, [2, 3]], np.full((3, 2), np.nan), (None, None),
                                    np.ones((2, 3)), np.inf],
                         ids=["dict", "object", "str", "ragged", "nan", "pair of None", "transposed", "inf"])
def test_checks_never_raise_on_an_answer_that_is_not_the_matrix(check, answer):
    fb = check(lambda *args: answer)
    assert fb.status == "incorrect" and fb.message, fb


@pytest.mark.parametrize("check", [ex.check_consider_S, ex.check_relative_cross], ids=lambda c: c.__name__)
def test_checks_report_an_attempt_that_raises_or_takes_the_wrong_arguments(check):
    fb = check(lambda *a: np.linalg.inv(np.zeros((2, 2))))
    assert fb.status == "incorrect" and "LinAlgError" in fb.message
    fb = check(lambda x: x)
    assert fb.status == "incorrect" and "TypeError" in fb.message
    assert check(42).status == "incorrect"
