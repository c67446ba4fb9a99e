"""Notebook 13 (is the filter honest?): lessons.consistency against geometry, direct algebra,
chi-square statistics and the recipe's verdicts, its figures drawn with every axis labelled; the
exercise checks against scipy and by hand. (The full system on trial is notebook 13b's:
tests/test_course_correlated.py.)"""

import functools
import math
import re

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure
from scipy.stats import chi2

from lfteach import errata
from lfteach.consistency import consistency_verdict, phase_breakdown
from lfteach.exercises import consistency as ex
from lfteach.lessons import consistency as lesson


@functools.cache
def runs(**kwargs):
    return lesson.camera_follower_runs(**kwargs)


def _wrap(a):
    """An independent wrap to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# --------------------------------------------------------------- the batch of followers


def test_both_robots_drive_the_circle_three_metres_apart_and_the_line_of_sight_turns():
    r = runs()
    assert r.t.shape == (300,) and r.t[0] == pytest.approx(0.1) and r.t[-1] == pytest.approx(30.0)
    # Euler steps are tangents: each leaves the circle by at most (v dt)^2 / (2 R)
    bound = (300 + lesson.LAG_STEPS) * 0.1**2 / (2 * 10.0)
    for robot in (r.leader, r.truth):
        assert np.abs(np.hypot(robot[:, 0], robot[:, 1]) - 10.0).max() <= bound
    # 3 m of arc on a 10 m circle: chord 2 R sin(0.15)
    los = r.leader[:, :2] - r.truth[:, :2]
    np.testing.assert_allclose(np.hypot(*los.T), 20 * math.sin(0.15), atol=0.02)
    # the line of sight turns by omega t = 3 rad in 30 s, so dy = y_l - y takes both signs
    assert np.ptp(np.unwrap(np.arctan2(los[:, 1], los[:, 0]))) == pytest.approx(3.0, abs=0.05)
    assert los[:, 1].min() < -1.0 and los[:, 1].max() > 1.0


def test_nees_is_the_quadratic_form_with_the_heading_wrapped():
    r = runs()
    rng = np.random.default_rng(5)
    for i, k in zip(rng.integers(0, 50, 20), rng.integers(0, 300, 20), strict=True):
        e = r.truth[k] - r.estimates[i, k]
        e[2] = _wrap(e[2])
        assert r.nees[i, k] == pytest.approx(e @ np.linalg.inv(r.covariances[i, k]) @ e, rel=1e-9)
    # the truth crosses the heading cut, where an unwrapped error would be about 2 pi
    assert np.abs(np.diff(r.truth[:, 2])).max() > 6.0
    assert r.nees.max() < 50.0


def test_the_correct_filter_is_honest_and_its_nis_is_chi_square_2():
    r = runs()
    v = consistency_verdict(r.nees, 3)
    assert v.passed and 2.8 < v.time_mean < 3.3, v.reason
    w = consistency_verdict(r.nis, 2)
    assert w.passed and 1.9 < w.time_mean < 2.1, w.reason
    # every single NIS, 15 000 of them, follows chi-square(2): its quantiles land where they should
    for q in (0.1, 0.5, 0.9):
        assert np.mean(r.nis < chi2.ppf(q, 2)) == pytest.approx(q, abs=0.02)
    # and the covariance stays a covariance
    assert np.allclose(r.covariances, r.covariances.swapaxes(-1, -2))
    assert (np.linalg.eigvalsh(r.covariances) > 0).all()


def test_the_papers_dalpha_dx_is_caught_by_nees_and_nis():
    r = runs(jacobian=errata.paper_camera_jacobian)
    v = consistency_verdict(r.nees, 3)
    assert not v.passed and v.time_mean > 1e3
    assert consistency_verdict(r.nis, 2).time_mean > 5.0


def test_a_flipped_dalpha_dy_fails_nees_on_both_sides_while_nis_passes():
    r = runs(jacobian=lesson.flipped_dalpha_dy)
    v = consistency_verdict(r.nees, 3)
    assert not v.passed and v.share_in_band < 0.75, v.reason
    assert 2.5 < v.time_mean < 3.6                             # the time-mean alone would not see it
    above, below = (int(re.search(rf"(\d+)% {side}", v.reason).group(1)) for side in ("above", "below"))
    assert above > 10 and below > 5                            # out of its band on both sides
    assert consistency_verdict(r.nis, 2).passed


def test_flipped_dalpha_dy_negates_exactly_one_entry():
    x, lead = np.array([1.0, 2.0, 0.5]), np.array([4.0, 6.0])
    H = lesson.FAULTS["correct"](x, lead)
    np.testing.assert_allclose(lesson.flipped_dalpha_dy(x, lead), H * np.array([[1, 1, 1], [1, -1, 1]]))
    np.testing.assert_allclose(H[1, 1], -3.0 / 25.0)              # (x - x_l) / q by hand


@pytest.mark.parametrize(
    ("kwargs", "nees_side", "nis_side"),
    [({"q_scale": 0.1}, "over", "over"), ({"r_scale": 4.0}, "under", "under"),
     ({"r_scale": 0.25}, "over", "over")],
)
def test_wrong_noise_levels_are_over_or_underconfident(kwargs, nees_side, nis_side):
    r = runs(**kwargs)
    assert consistency_verdict(r.nees, 3).reason.startswith(f"inconsistent: {nees_side}confident")
    assert consistency_verdict(r.nis, 2).reason.startswith(f"inconsistent: {nis_side}confident")


def test_q_ten_times_too_large_shows_most_in_the_nis():
    r = runs(q_scale=10.0)
    v = consistency_verdict(r.nees, 3)
    assert 2.2 < v.time_mean < 2.7                           # a little low, near the edge of the verdict
    w = consistency_verdict(r.nis, 2)
    assert w.reason.startswith("inconsistent: underconfident") and w.share_in_band < 0.4


def test_a_stale_leader_fused_as_exact_breaks_the_filter_only_from_its_window_on():
    good, bad = runs(), runs(stale=(10.0, 20.0))
    k0 = int(np.argmax(bad.t >= 10.0 - 1e-9))
    # the faults change the filter, not the truth or the readings: before the window it is the same run
    np.testing.assert_array_equal(bad.estimates[:, :k0], good.estimates[:, :k0])
    np.testing.assert_array_equal(bad.truth, good.truth)
    phases = phase_breakdown(bad.nees, bad.t, [(10.0, 20.0)], 3)
    assert 2.5 < phases["before"]["mean"] < 3.6
    assert phases["during"]["mean"] > 1e3 and phases["during"]["n_steps"] == 100
    # the position it fused: a straight line from the leader's last fresh pose, 10 s later 10 m along it
    last = good.leader[k0 - 1]
    guess = last[:2] + 10.0 * np.array([np.cos(last[2]), np.sin(last[2])])
    assert np.hypot(*(guess - good.leader[k0 + 99, :2])) > 3.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"n_runs": 0}, "n_runs"), ({"n_steps": 1.5}, "n_steps"), ({"q_scale": 0.0}, "q_scale"),
     ({"r_scale": -1.0}, "r_scale"), ({"stale": (5.0, 2.0)}, "stale"), ({"stale": "soon"}, "stale"),
     ({"stale": (0.0, np.inf)}, "stale"), ({"jacobian": np.eye(3)}, "jacobian"), ({"seed": -1}, "seed")],
)
def test_camera_follower_runs_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        lesson.camera_follower_runs(**({"n_runs": 2, "n_steps": 3} | kwargs))


# --------------------------------------------------------------------------- the widget


def test_honesty_check_averages_the_runs_and_uses_the_chi_square_bands():
    h = lesson.honesty_check(-1.0, "flipped", n_runs=20, n_steps=80, seed=3)
    r = lesson.camera_follower_runs(20, 80, jacobian=lesson.flipped_dalpha_dy, q_scale=0.1, seed=3)
    np.testing.assert_allclose(h.anees, r.nees.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(h.anis, r.nis.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(h.nees_band, chi2.ppf([0.025, 0.975], 60) / 20, rtol=1e-9)
    np.testing.assert_allclose(h.nis_band, chi2.ppf([0.025, 0.975], 40) / 20, rtol=1e-9)
    assert h.q_scale == pytest.approx(0.1) and h.fault == "flipped" and h.n_runs == 20
    assert h.nees_verdict.time_mean == pytest.approx(r.nees.mean())
    assert set(lesson.FAULT_LABELS) == set(lesson.FAULTS)


@pytest.mark.parametrize(("args", "field"),
                         [((np.nan, "correct"), "q_scale_log10"), ((0.0, "nope"), "fault")])
def test_honesty_check_rejects_bad_input(args, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        lesson.honesty_check(*args, n_runs=2, n_steps=2)


# --------------------------------------------------------------------------- the figures
@functools.cache
def checks():
    return {lesson.FAULT_LABELS[f]: lesson.honesty_check(0.0, f, n_runs=8, n_steps=60) for f in lesson.FAULTS}


def _labels_have_units(ax):
    return "[s]" in ax.get_xlabel() and "[-]" in ax.get_ylabel()


def test_draw_checks_draws_each_check_against_its_bands_with_every_axis_labelled():
    fig = Figure()
    ax_e, ax_n = lesson.draw_checks(checks(), fig)
    assert unlabelled_axes(fig) == [] and all(_labels_have_units(ax) for ax in (ax_e, ax_n))
    assert "NEES" in ax_e.get_ylabel() and "NIS" in ax_n.get_ylabel()
    first = next(iter(checks().values()))
    for ax, key, band in [(ax_e, "anees", first.nees_band), (ax_n, "anis", first.nis_band)]:
        drawn = [line for line in ax.get_lines() if len(line.get_xdata()) == first.t.size]
        assert len(drawn) == 3
        for line, h in zip(drawn, checks().values(), strict=True):
            np.testing.assert_allclose(line.get_ydata(), getattr(h, key))
        shade = ax.patches[0]                                     # the 95 % band
        assert (shade.get_y(), shade.get_y() + shade.get_height()) == pytest.approx(band)
        lo, hi = ax.get_ylim()
        assert lo <= band[0] < band[1] <= hi
    assert ax_e.get_yscale() == "log"                             # the paper's entry goes above 30
    assert ax_e.get_title() == ""                                 # titles only for a single check


def test_draw_checks_titles_a_single_check_with_its_verdicts_and_shades_windows():
    h = checks()[lesson.FAULT_LABELS["correct"]]
    fig = Figure()
    ax_e, ax_n = lesson.draw_checks({"one": h}, fig, windows=[(1.0, 2.0), (3.0, 4.0)], window_color="C5")
    assert ax_e.get_title() == lesson.verdict_line("NEES", h.nees_verdict)
    assert ax_n.get_title().startswith("NIS ")
    assert ax_e.get_yscale() == "linear" and ax_e.get_ylim()[0] == 0.0
    assert len(ax_e.patches) == len(ax_n.patches) == 3            # the band and two windows
    fig = Figure()
    ax_e, _ = lesson.draw_checks({"one": h}, fig, titles=False)
    assert ax_e.get_title() == "" and unlabelled_axes(fig) == []
    with pytest.raises(ValueError, match=r"^checks"):
        lesson.draw_checks({}, Figure())


def test_draw_jacobian_faults_keeps_each_broken_entry_on_its_own_scale():
    fig = Figure()
    ax_p, ax_f, ax_n = lesson.draw_jacobian_faults(checks(), fig)
    assert unlabelled_axes(fig) == [] and all(_labels_have_units(ax) for ax in (ax_p, ax_f, ax_n))
    labels = [[line.get_label() for line in ax.get_lines()] for ax in (ax_p, ax_f, ax_n)]
    assert labels[0] == [lesson.FAULT_LABELS["correct"], lesson.FAULT_LABELS["paper"]]
    assert labels[1] == [lesson.FAULT_LABELS["correct"], lesson.FAULT_LABELS["flipped"]]
    assert len(labels[2]) == 3
    assert ax_p.get_yscale() == ax_n.get_yscale() == "log" and ax_f.get_ylim() == (0.0, 8.0)


def test_the_widget_figure_and_the_verdicts_in_words():
    h = lesson.honesty_check(-1.0, "flipped", n_runs=8, n_steps=40)
    fig = Figure()
    ax = lesson.draw_nees_widget(h, fig)
    assert unlabelled_axes(fig) == [] and _labels_have_units(ax)
    assert ax.get_lines()[-1].get_label() == f"{lesson.FAULT_LABELS['flipped']}, Q × 0.1"
    assert ax.get_title() == (lesson.verdict_line("NEES", h.nees_verdict) + ";  "
                              + lesson.verdict_line("NIS", h.nis_verdict))
    v = h.nees_verdict
    assert lesson.verdict_line("NEES", v) == (f"NEES {'passes' if v.passed else 'fails'}: mean "
                                              f"{v.time_mean:.3g}, {v.share_in_band:.0%} in band")
    rows = lesson.verdict_table(checks()).splitlines()
    assert len(rows) == 2 + len(checks()) and rows[1] == "|---|---|---|---|---|---|---|"
    assert rows[3].startswith(f"| {lesson.FAULT_LABELS['paper']} | ") and rows[3].count("FAIL") >= 1


# ---------------------------------------------------------------------- the planted bug


def test_every_bug_is_planted_for_some_seed_and_the_choice_is_stable():
    seen = [lesson.reveal_planted_bug(s) for s in range(30)]
    assert set(seen) == set(lesson.PLANTED_BUGS)
    assert seen == [lesson.reveal_planted_bug(s) for s in range(30)]


def _first_seed(bug):
    return next(s for s in range(100) if lesson.reveal_planted_bug(s) == bug)


@pytest.mark.parametrize("bug", lesson.PLANTED_BUGS)
def test_each_planted_bug_leaves_its_signature(bug):
    m = lesson.mystery_filter(_first_seed(bug))
    assert m.fault == "hidden" and math.isnan(m.q_scale)
    nees_reason, nis = m.nees_verdict.reason, m.nis_verdict
    if bug == "Q too small":
        assert nees_reason.startswith("inconsistent: overconfident") and m.nees_verdict.time_mean > 8
        assert nis.reason.startswith("inconsistent: overconfident")
    elif bug == "R too large":
        assert nees_reason.startswith("inconsistent: underconfident")
        assert nis.reason.startswith("inconsistent: underconfident")
    else:
        assert not m.nees_verdict.passed and 2.5 < m.nees_verdict.time_mean < 3.6
        assert nis.passed


# ----------------------------------------------------------------------- the exercises


def _todo(*args):
    raise NotImplementedError


def _nees_by_hand(truth, estimate, P):
    e = [truth[i] - estimate[i] for i in range(3)]
    e[2] = math.remainder(e[2], 2 * math.pi)
    Pinv = np.linalg.inv(P)
    return float(sum(e[i] * Pinv[i, j] * e[j] for i in range(3) for j in range(3)))


def test_nees_check():
    assert ex.check_nees(_nees_by_hand).ok
    assert ex.check_nees(lambda t, e, P: _nees_by_hand(e, t, P)).ok        # e = estimate - truth: the same
    assert ex.check_nees(_todo).status == "not attempted"
    assert ex.check_nees(lambda t, e, P: None).status == "not attempted"

    def err(t, e, wrap=(2,)):
        d = np.subtract(t, e)
        for i in wrap:
            d[i] = math.remainder(d[i], 2 * math.pi)
        return d

    mistakes = {
        "not wrapped": lambda t, e, P: float(err(t, e, ()) @ np.linalg.solve(P, err(t, e, ()))),
        "P where P^-1 belongs": lambda t, e, P: float(err(t, e) @ P @ err(t, e)),
        "plain squared error": lambda t, e, P: float(err(t, e) @ err(t, e)),
        "square root": lambda t, e, P: math.sqrt(_nees_by_hand(t, e, P)),
        "diagonal of P only": lambda t, e, P: float(sum(err(t, e) ** 2 / np.diag(P))),
        "Only the heading is an angle": lambda t, e, P: float(
            err(t, e, (0, 1, 2)) @ np.linalg.solve(P, err(t, e, (0, 1, 2)))),
    }
    for text, fn in mistakes.items():
        fb = ex.check_nees(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_nees(lambda t, e, P: np.array([[_nees_by_hand(t, e, P)]]))
    assert fb.status == "incorrect" and "shape" in fb.message


def test_band_check():
    right = chi2.ppf([0.025, 0.975], 60) / 30
    assert right.round(2).tolist() == [1.35, 2.78]
    assert ex.check_band(tuple(right)).ok
    assert ex.check_band(list(right.round(4))).ok
    assert ex.check_band(None).status == "not attempted"
    sd = math.sqrt(4 / 30)
    mistakes = {
        "swap the two numbers": right[::-1],
        "*sum*": chi2.ppf([0.025, 0.975], 60),
        "band for one NIS value": chi2.ppf([0.025, 0.975], 2),
        "does not give the mean's band": chi2.ppf([0.025, 0.975], 2) / 30,
        "a 90 % band": chi2.ppf([0.05, 0.95], 60) / 30,
        "NEES band for three states": chi2.ppf([0.025, 0.975], 90) / 30,
        "normal approximation": [2 - 1.96 * sd, 2 + 1.96 * sd],
    }
    for text, value in mistakes.items():
        fb = ex.check_band(tuple(value))
        assert fb.status == "incorrect" and text in fb.message, (text, fb)
    fb = ex.check_band((1.0, 3.0))
    assert fb.status == "incorrect" and "60 degrees of freedom" in fb.message
    assert "pair" in ex.check_band(1.35).message and "pair" in ex.check_band("low").message


def test_parse_bug():
    assert ex.parse_bug(0) == "Q too small" and ex.parse_bug(2) == "d alpha / d y flipped"
    assert ex.parse_bug(3) is None and ex.parse_bug(True) is None and ex.parse_bug(1.0) is None
    assert ex.parse_bug("R TOO LARGE") == ex.parse_bug("r_too_large") == "R too large"
    assert ex.parse_bug("a flipped sign in the Jacobian") == "d alpha / d y flipped"
    assert ex.parse_bug("Q too small or R too large") is None
    assert ex.parse_bug("R too small") is None


def test_planted_bug_check():
    assert ex.check_planted_bug(None, 0).status == "not attempted"
    for bug in lesson.PLANTED_BUGS:
        seed = _first_seed(bug)
        assert ex.check_planted_bug(bug, seed).ok
        assert ex.check_planted_bug(lesson.PLANTED_BUGS.index(bug), seed).ok
        for wrong in lesson.PLANTED_BUGS:
            if wrong == bug:
                continue
            fb = ex.check_planted_bug(wrong, seed)
            assert fb.status == "incorrect" and f"not {wrong!r}" in fb.message
            assert bug not in fb.message                        # the hint does not give the answer away
    fb = ex.check_planted_bug("a gremlin", 0)
    assert fb.status == "incorrect" and "0: 'Q too small'" in fb.message
    # the hints point at the pattern: which side of the band, and whether the NIS agrees
    q_seed, r_seed, f_seed = (_first_seed(b) for b in lesson.PLANTED_BUGS)
    assert "Does the NIS agree with the NEES?" in ex.check_planted_bug("Q too small", f_seed).message
    assert "Above means P is too small" in ex.check_planted_bug("Q too small", r_seed).message
    assert "below their bands" in ex.check_planted_bug("R too large", q_seed).message


def test_summarise_rejects_what_is_not_a_batch():
    with pytest.raises(ValueError, match=r"^runs"):
        lesson.summarise(np.zeros((3, 4)))


# --------------------------------------------------------------- exercise 4: a compass's NIS


def _compass_by_hand(z, x, P, sigma_deg, *, wrap=True, R=None, HPH=None, power=2, invert=False):
    y = z - x[2]
    if wrap:
        y = math.remainder(y, 2 * math.pi)
    R = (sigma_deg * math.pi / 180) ** 2 if R is None else R(sigma_deg)
    S = (P[2][2] if HPH is None else HPH(np.asarray(P))) + R
    value = abs(y) ** power / S ** (power / 2)
    return float(1 / value if invert else value)


def test_compass_nis_reference_is_chi_square_1_for_an_honest_filter():
    rng = np.random.default_rng(4)
    x_prior = np.array([3.0, -1.0, 3.0])                       # near the cut, so readings wrap
    P = np.array([[0.3, 0.1, 0.01], [0.1, 0.2, 0.0], [0.01, 0.0, 0.02]])
    truth = rng.multivariate_normal(x_prior, P, size=20_000)
    z = _wrap(truth[:, 2] + np.radians(3.0) * rng.standard_normal(20_000))
    nis = np.array([ex.compass_nis(zi, x_prior, P, 3.0) for zi in z])
    assert nis.mean() == pytest.approx(1.0, abs=0.04)           # one component: mean 1, not 2
    assert np.mean(nis < chi2.ppf(0.95, 1)) == pytest.approx(0.95, abs=0.01)
    for z_, x_, P_, sd in ex.COMPASS_CASES:
        assert ex.compass_nis(z_, x_, P_, sd) == pytest.approx(_compass_by_hand(z_, x_, P_, sd), rel=1e-12)


def test_compass_nis_check_passes_a_solution_and_waits_for_an_attempt():
    assert ex.check_compass_nis(_compass_by_hand).ok
    assert ex.check_compass_nis(lambda z, x, P, sd: _compass_by_hand(z + 2 * math.pi, x, P, sd)).ok
    fb = ex.check_compass_nis(ex.compass_nis)
    assert fb.ok and "+/-pi" in fb.message
    assert ex.check_compass_nis(_todo).status == "not attempted"
    assert ex.check_compass_nis(lambda *a: None).status == "not attempted"


def test_compass_nis_check_names_each_mistake():
    mistakes = {
        "not wrapped": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, wrap=False),
        "You added sigma itself": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, R=math.radians),
        "given in degrees": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, R=lambda s: s * s),
        "the degrees themselves": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, R=lambda s: s),
        "R is missing": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, R=lambda s: 0.0),
        "H P H^T is missing": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, HPH=lambda P: 0.0),
        "Wrong entry of P": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, HPH=lambda P: P[0, 0]),
        "the trace": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, HPH=np.trace),
        "the whole third row": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, HPH=lambda M: M[2].sum()),
        "square root of the NIS": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, power=1),
        "Upside down": lambda z, x, P, sd: _compass_by_hand(z, x, P, sd, invert=True),
    }
    for text, fn in mistakes.items():
        fb = ex.check_compass_nis(fn)
        assert fb.status == "incorrect" and text in fb.message, (text, fb)


def test_compass_nis_check_knows_each_mistake_on_more_than_one_case():
    cases = [(z, np.array(x), np.array(P), sd) for z, x, P, sd in ex.COMPASS_CASES]
    for wrong, message in ex._COMPASS_MISTAKES:
        differ = named = 0
        for args in cases:
            got, expected = wrong(*args), ex.compass_nis(*args)
            if math.isclose(got, expected, rel_tol=1e-9):
                continue
            differ += 1
            named += ex._compass_hint(got, expected, args) == message
        assert differ >= 2 and named >= 2, (message, differ, named)


def test_compass_nis_check_on_a_hard_coded_or_unknown_answer():
    first = ex.compass_nis(*ex.COMPASS_CASES[0])
    fb = ex.check_compass_nis(lambda z, x, P, sd: first)           # the first case, hard-coded
    assert fb.status == "incorrect" and "(3.1, " in fb.message
    assert "y = wrap(z - theta) = -0.0831853 rad" in fb.message and "R = radians(sigma)**2" in fb.message
    fb = ex.check_compass_nis(lambda z, x, P, sd: 3 * _compass_by_hand(z, x, P, sd))
    assert fb.status == "incorrect" and "Compare your pieces" in fb.message
    fb = ex.check_compass_nis(lambda z, x, P, sd: P[3][3])
    assert fb.status == "incorrect" and "IndexError" in fb.message
