"""Notebook 10 (sensors and GPS outages): the lesson computations and the exercise checks."""

import logging
import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach import outages
from lfteach.exercises import outages as ex
from lfteach.lessons.outages import (
    GPS_STATUS_CODES,
    bursty_outage_runs,
    draw_outage_runs,
    draw_recovery,
    gps_monitor_series,
    gps_outage_recovery,
    quiet_logs,
)


class _ListHandler(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def lfteach_records():
    logger = logging.getLogger("lfteach")
    handler = _ListHandler()
    logger.addHandler(handler)
    saved = logger.level
    logger.setLevel(logging.INFO)
    yield handler.records
    logger.removeHandler(handler)
    logger.setLevel(saved)


def _runs_by_hand(mask):
    """Lengths of the runs of True, by a plain loop (independent of outages.outage_runs)."""
    out, n = [], 0
    for m in mask.tolist():
        if m:
            n += 1
        elif n:
            out.append(n)
            n = 0
    if n:
        out.append(n)
    return out


# ------------------------------------------------------------------ bursty_outage_runs


def test_bursty_runs_are_the_runs_of_the_mask_and_match_the_chain_formulas():
    p_s, T, dt = 0.01, 2.0, 0.1
    res = bursty_outage_runs(p_s, T, timeout=2.0, dt=dt, duration=20_000.0, seed=3)
    assert res.mask.shape == res.t.shape == (200_000,)
    np.testing.assert_allclose(res.t[:3], [0.1, 0.2, 0.3])
    by_hand = _runs_by_hand(res.mask)
    np.testing.assert_allclose(res.run_lengths, np.array(by_hand) * dt)
    assert res.fraction == pytest.approx(res.mask.mean())
    p_e = dt / T                                           # 0.05
    assert res.expected_fraction == pytest.approx(p_s / (p_s + p_e))        # 1/6
    assert res.expected_persistent_share == pytest.approx((1 - p_e) ** 19)  # 20 steps, the first given
    # long series: measured close to the formulas (about 3300 runs)
    assert res.fraction == pytest.approx(res.expected_fraction, abs=0.02)
    assert res.persistent_share == pytest.approx(res.expected_persistent_share, abs=0.04)
    # run lengths are geometric with mean T / dt steps
    assert np.mean(by_hand) == pytest.approx(T / dt, rel=0.08)


def test_persistent_share_counts_runs_that_reach_the_timeout():
    res = bursty_outage_runs(0.02, 0.5, timeout=0.3, dt=0.1, duration=2000.0, seed=1)
    n = np.array(_runs_by_hand(res.mask))
    assert res.persistent_share == pytest.approx(np.mean(n >= 3))


def test_no_outage_starts_when_the_start_probability_is_zero():
    res = bursty_outage_runs(0.0, 1.0, duration=100.0)
    assert not res.mask.any() and res.run_lengths.size == 0
    assert res.fraction == 0.0 and res.expected_fraction == 0.0
    assert math.isnan(res.persistent_share)


def test_bursty_runs_reach_the_timeout_that_independent_outages_never_reach():
    """Erratum 8: the same 0.005 per step, read as a start probability, gives persistent outages."""
    res = bursty_outage_runs(0.005, 1.0, duration=6000.0, seed=0)
    indep = outages.outage_mask_independent(60_000, 0.005, np.random.default_rng(0))
    assert max(_runs_by_hand(indep)) < 20
    assert res.run_lengths.max() >= 2.0


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"start_probability": 1.5}, "start_probability"),
    ({"mean_duration": 0.0}, "mean_duration"),
    ({"timeout": -1.0}, "timeout"),
    ({"dt": np.nan}, "dt"),
    ({"duration": 0.0}, "duration"),
    ({"seed": -1}, "seed"),
])
def test_bursty_runs_name_a_bad_argument(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        bursty_outage_runs(**kwargs)


def test_the_outage_figure_draws_the_pattern_and_the_run_lengths_with_every_axis_labelled():
    runs = bursty_outage_runs(duration=400.0, seed=3)
    fig = Figure()
    draw_outage_runs(runs, fig)
    ax_strip, ax_hist = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_strip.get_xlabel() == "time [s]" and ax_hist.get_xlabel() == "outage length [s]"
    assert sum(bar.get_height() for bar in ax_hist.patches) == len(runs.run_lengths)
    assert ax_strip.get_xlim() == (0.0, 300.0) and "first 5 minutes" in ax_strip.get_title()
    fig = Figure()
    draw_outage_runs(bursty_outage_runs(0.0, duration=60.0), fig, shown=60.0)   # no outage at all
    assert unlabelled_axes(fig) == [] and "first 1 minutes" in fig.axes[0].get_title()


# ------------------------------------------------------------------ gps_monitor_series


def test_monitor_series_by_hand(lfteach_records):
    # 0.5 s steps, timeout 1.5 s; the monitor starts at t = 0 as if a fix had arrived
    ts = 0.5 * np.arange(1, 11)
    fix = np.array([0, 0, 0, 0, 1, 0, 0, 1, 1, 0], dtype=bool)
    codes, events = gps_monitor_series(ts, fix, timeout=1.5)
    ok, out, pers = (GPS_STATUS_CODES[k] for k in ("ok", "outage", "persistent"))
    # gaps: 0.5 1.0 1.5(persistent) 2.0 | fix | 0.5 1.0 | fix fix | 0.5
    assert codes.tolist() == [out, out, pers, pers, ok, out, out, ok, ok, out]
    assert events == [(1.5, "gps_outage_persistent"), (2.5, "gps_restored")]
    assert [r.levelname for r in lfteach_records] == ["WARNING", "INFO"]


def test_monitor_series_rejects_bad_input():
    with pytest.raises(ValueError, match=r"^fix_valid"):
        gps_monitor_series([0.1, 0.2], [1, 0])
    with pytest.raises(ValueError, match=r"^ts"):
        gps_monitor_series([[0.1]], [[True]])
    with pytest.raises(ValueError, match=r"^timeout"):
        gps_monitor_series([0.1], [True], timeout=0.0)


# ------------------------------------------------------------------ quiet_logs


def test_quiet_logs_silences_the_monitors_and_restores(lfteach_records):
    s = outages.gps_monitor_init()
    with quiet_logs():
        for k in range(1, 40):
            s, _ = outages.gps_monitor_step(s, 0.1 * k, False, timeout=2.0)
    assert lfteach_records == []
    assert logging.getLogger("lfteach").level == logging.INFO
    with pytest.raises(RuntimeError), quiet_logs():
        raise RuntimeError("boom")
    assert logging.getLogger("lfteach").level == logging.INFO
    outages.gps_monitor_step(outages.gps_monitor_init(), 3.0, False, timeout=2.0)
    assert len(lfteach_records) == 1
    with pytest.raises(ValueError, match=r"^name"):
        with quiet_logs(3):
            pass


# ------------------------------------------------------------------ gps_outage_recovery


@pytest.fixture(scope="module")
def recovery():
    with quiet_logs():
        return gps_outage_recovery(10.0, 15.0, t_end=32.0, n_runs=12, encoder_noise_std=0.5, seed=2)


def test_recovery_outage_window_and_monitor_times(recovery):
    rec = recovery
    assert rec.t[0] == pytest.approx(0.1) and rec.t[-1] == pytest.approx(32.0)
    inside = (rec.t >= 10.0 - 1e-9) & (rec.t < 25.0 - 1e-9)
    assert (rec.outage == inside).all()
    assert rec.persistent_at == pytest.approx(9.9 + 2.0)   # last fix at 9.9 s, timeout 2 s
    assert rec.restored_at == pytest.approx(25.0)
    assert rec.gate == pytest.approx(9.2103, abs=1e-3)    # chi-square 99 %, 2 dof


def test_recovery_predicts_only_during_the_outage_and_pulls_back_after(recovery):
    rec = recovery
    out = rec.outage
    # det F = 1 and Q >= 0: log det P never falls while nothing is fused
    assert (np.diff(rec.logdet[out]) >= -1e-9).all()
    assert (np.diff(rec.predicted_std[out]) > 0).all()
    pre = rec.rms_error[(rec.t > 5.0) & (rec.t < 10.0)].mean()
    assert rec.rms_error[out][-1] > 3 * pre                 # the drift shows
    after = rec.t >= 25.0
    back = rec.t[after][rec.rms_error[after] < 2 * pre]
    assert back.size and back[0] - 25.0 < 3.0               # back under twice the pre-outage error
    assert np.isfinite(rec.errors).all()


def test_first_fix_after_the_outage_passes_the_gate(recovery):
    nis = recovery.first_fix_nis
    assert nis.shape == (12,) and np.isfinite(nis).all()
    assert (nis < recovery.gate).mean() >= 0.9              # a consistent filter: about 99 % pass
    assert np.median(nis) < 4.0                             # chi-square(2) median 1.39


def test_recovery_runs_that_end_inside_the_outage_have_no_first_fix():
    with quiet_logs():
        rec = gps_outage_recovery(1.0, 5.0, t_end=3.0, n_runs=3)
    assert np.isnan(rec.first_fix_nis).all() and math.isnan(rec.restored_at)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"outage_start": -1.0}, "outage_start"),
    ({"outage_duration": 0.0}, "outage_duration"),
    ({"n_runs": 0}, "n_runs"),
    ({"gate_probability": 1.0}, "gate_probability"),
    ({"encoder_noise_std": 0.0}, "encoder_noise_std"),
    ({"t_end": -5.0}, "t_end"),
])
def test_recovery_names_a_bad_argument(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        gps_outage_recovery(**kwargs)


def test_the_recovery_figure_labels_every_axis(recovery):
    fig = Figure()
    draw_recovery(recovery, fig)
    ax_err, ax_det, ax_nis = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_err.get_ylabel() == "position error [m]" and ax_det.get_xlabel() == "time [s]"
    np.testing.assert_allclose(ax_err.lines[0].get_ydata(), recovery.rms_error)
    np.testing.assert_allclose(ax_det.lines[0].get_ydata(), recovery.logdet)
    assert sum(bar.get_height() for bar in ax_nis.patches) == np.isfinite(recovery.first_fix_nis).sum()
    assert len(ax_err.patches) == 1                                   # the outage, shaded


# ------------------------------------------------------------------ exercise checks


def _not_yet(*args):
    raise NotImplementedError


def test_probability_of_run_check():
    assert ex.check_probability_of_run(lambda p, n: p**n).ok
    assert ex.check_probability_of_run(_not_yet).status == "not attempted"
    assert ex.check_probability_of_run(lambda p, n: None).status == "not attempted"
    mistakes = {
        (lambda p, n: p * n): "multiplied p by n",
        (lambda p, n: (1 - p) ** n): "all HAVE a fix",
        (lambda p, n: 1 - (1 - p) ** n): "at least one outage",
        (lambda p, n: p ** (n - 1)): "p**(n - 1)",
        (lambda p, n: p ** (n + 1)): "p**(n + 1)",
    }
    for fn, words in mistakes.items():
        fb = ex.check_probability_of_run(fn)
        assert fb.status == "incorrect" and words in fb.message, fb
    # a result of 0 instead of 1e-46 is wrong: no absolute slack
    fb = ex.check_probability_of_run(lambda p, n: 0.0 if n > 10 else p**n)
    assert fb.status == "incorrect" and "9.53674e-47" in fb.message


def _persistent_by_hand(ts, fix, timeout):
    last, out = 0.0, []
    for t, ok in zip(ts, fix, strict=True):
        if ok:
            last = t
        out.append(bool(not ok and t - last >= timeout - 1e-9))
    return np.array(out)


def test_persistent_rule_check():
    assert ex.check_persistent_rule(_persistent_by_hand).ok
    assert ex.check_persistent_rule(_not_yet).status == "not attempted"

    def strict(ts, fix, timeout):
        last, out = 0.0, []
        for t, ok in zip(ts, fix, strict=True):
            last = t if ok else last
            out.append(bool(not ok and t - last > timeout))
        return np.array(out)

    def no_tolerance(ts, fix, timeout):
        last, out = 0.0, []
        for t, ok in zip(ts, fix, strict=True):
            last = t if ok else last
            out.append(bool(not ok and t - last >= timeout))
        return np.array(out)

    def no_reset(ts, fix, timeout):
        return np.array([bool(not ok and t >= timeout) for t, ok in zip(ts, fix, strict=True)])

    def sticky(ts, fix, timeout):
        last, on, out = 0.0, False, []
        for t, ok in zip(ts, fix, strict=True):
            last = t if ok else last
            on = on or t - last >= timeout - 1e-9
            out.append(on)
        return np.array(out)

    expected = {strict: "not '>'", no_tolerance: "1.9999999999999996", no_reset: "restart the clock",
                sticky: "ends a persistent outage"}
    for fn, words in expected.items():
        fb = ex.check_persistent_rule(fn)
        assert fb.status == "incorrect" and words in fb.message, fb
    fb = ex.check_persistent_rule(lambda ts, f, T: np.zeros(3, dtype=bool))
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = ex.check_persistent_rule(lambda ts, f, T: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def test_persistent_flags_reference_is_silent(lfteach_records):
    flags = ex.persistent_flags([0.5, 1.0, 1.5], [False, False, False], 1.0)
    assert flags.tolist() == [False, True, True]
    assert lfteach_records == []


def test_persistent_share_check():
    assert ex.check_persistent_share(0.9**19).ok
    assert ex.check_persistent_share(round(0.9**19, 4)).ok
    assert ex.check_persistent_share(None).status == "not attempted"
    wrong = {0.9**20: "Off by one", 0.1**19: "1 - p_end = 0.9", 1 - 0.9**19: "BEFORE the timeout",
             0.005**20: "independent model", 1.7: "between 0 and 1", 0.5: "steps_to_timeout",
             "abc": "expected a number"}
    for value, words in wrong.items():
        fb = ex.check_persistent_share(value)
        assert fb.status == "incorrect" and words in fb.message, fb


def test_diagnose_by_variants_names_the_first_matching_mistake():
    diag = ex.diagnose_by_variants([(lambda x: 1 / 0, "never"), (lambda x: 2 * x, "doubled"),
                                    (lambda x: 2 * x, "second")])
    assert diag(4.0, 2.0, (2.0,)) == "doubled"
    assert diag("text", 2.0, (2.0,)) is None


# ------------------------------------------------------------------ exercise 4: the persistent interval


def _named_on_cases(reference, cases, mistakes, hint, rtol):
    """For each known mistake: on how many cases it differs from the reference, and is named."""
    out = []
    for wrong, message in mistakes:
        differ = named = 0
        for args in cases:
            got, expected = wrong(*args), reference(*args)
            if np.allclose(got, expected, rtol=rtol, atol=0.0):
                continue
            differ += 1
            named += hint(got, expected, args) == message
        out.append((message, differ, named))
    return out


def _interval_by_hand(p_start, mean_duration, dt, timeout, *, n_steps=None, share_up=True, exponent=-1,
                      cont=None, p_end=None, unit=None):
    p_e = dt / mean_duration if p_end is None else p_end
    n = outages.steps_to_timeout(timeout, dt) if n_steps is None else n_steps(timeout, dt)
    q = ((1 - p_e) if cont is None else cont(p_e)) ** (n + exponent)
    up = {True: p_e / (p_start + p_e), False: 1.0, "out": p_start / (p_start + p_e)}[share_up]
    return (dt if unit is None else unit) / (up * p_start * q)


def test_persistent_interval_reference_by_hand_and_against_a_long_bursty_run():
    # the default: p_end 0.1, P(up) = 0.1 / 0.105, one outage in 0.9**19 turns persistent
    by_hand = 0.1 * 0.105 / (0.005 * 0.1 * 0.9**19)
    assert ex.persistent_interval(0.005, 1.0, 0.1, 2.0) == pytest.approx(by_hand)
    assert ex.persistent_interval(0.005, 1.0, 0.1, 2.0) == pytest.approx(155.457, abs=1e-3)
    assert ex.persistent_interval(0.0, 1.0, 0.1, 2.0) == math.inf          # no outage ever starts
    for p_s, T, dt, timeout in [(0.005, 1.0, 0.1, 2.0), (0.02, 0.5, 0.1, 0.7)]:
        n_steps = 1_000_000
        mask = outages.outage_mask_bursty(n_steps, dt, p_s, T, np.random.default_rng(7))
        lengths = np.array(_runs_by_hand(mask))
        persistent = int(np.sum(lengths >= outages.steps_to_timeout(timeout, dt)))
        assert persistent > 400
        measured = n_steps * dt / persistent
        assert measured == pytest.approx(ex.persistent_interval(p_s, T, dt, timeout), rel=0.12)


def test_persistent_interval_check_passes_a_solution_and_waits_for_an_attempt():
    assert ex.check_persistent_interval(_interval_by_hand).ok
    fb = ex.check_persistent_interval(ex.persistent_interval)
    assert fb.ok and "8 cases" in fb.message
    assert ex.check_persistent_interval(_not_yet).status == "not attempted"
    assert ex.check_persistent_interval(lambda *a: None).status == "not attempted"
    assert ex.check_persistent_interval(None).status == "not attempted"


def test_persistent_interval_check_names_each_mistake():
    mistakes = {
        "while the GPS is up": lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, share_up=False),
        "multiplied by P(out)": lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, share_up="out"),
        "(1 - p_end)**n.": lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, exponent=0),
        "p_end as the chance that an outage continues":
            lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, cont=lambda pe: pe),
        "not 1 / mean_duration": lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, p_end=1 / T),
        "int() makes it 6":
            lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, n_steps=lambda t, d: int(t / d)),
        "math.ceil makes it 8":
            lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, n_steps=lambda t, d: math.ceil(t / d)),
        "number of STEPS": lambda ps, T, dt, to: _interval_by_hand(ps, T, dt, to, unit=1.0),
        "That is the rate": lambda ps, T, dt, to: 1 / _interval_by_hand(ps, T, dt, to),
        "independent outages (Eq. 30": lambda ps, T, dt, to: (
            (ps ** -outages.steps_to_timeout(to, dt) - 1) / (1 - ps) * dt),
    }
    for words, fn in mistakes.items():
        fb = ex.check_persistent_interval(fn)
        assert fb.status == "incorrect" and words in fb.message, (words, fb)


def test_persistent_interval_check_knows_each_mistake_on_more_than_one_case():
    table = _named_on_cases(ex.persistent_interval, ex.INTERVAL_CASES, ex._INTERVAL_MISTAKES,
                            ex._interval_hint, rtol=1e-6)
    for message, differ, named in table:
        assert differ >= 2 and named >= 2, (message, differ, named)


def test_persistent_interval_check_on_a_hard_coded_or_unknown_answer():
    fb = ex.check_persistent_interval(lambda ps, T, dt, to: 155.457)           # the default, hard-coded
    assert fb.status == "incorrect" and "(0.01, 3, 0.1, 1.5)" in fb.message
    assert "p_end = 0.0333333, n = 15 steps" in fb.message and "P(up) = 0.769231" in fb.message
    fb = ex.check_persistent_interval(lambda ps, T, dt, to: 2 * ex.persistent_interval(ps, T, dt, to))
    assert fb.status == "incorrect" and "Compare your intermediate numbers" in fb.message
    fb = ex.check_persistent_interval(lambda ps, T, dt, to: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_persistent_interval(lambda ps, T, dt, to: "often")
    assert fb.status == "incorrect" and "not a number" in fb.message


# ------------------------------------------------------------------ exercise 5: the clamp's bias


def _bias_by_hand(d, s, *, tail=None, scale=None, a=None, subtract=True, pdf=None):
    from scipy.stats import norm

    a = d / s if a is None else a
    scale = s if scale is None else scale
    density = norm.pdf(a) if pdf is None else pdf(a)
    clamped = norm.cdf(-a) if tail is None else tail(a)
    mean_fix = d + scale * density - d * clamped
    return float(mean_fix - d if subtract else mean_fix)


def test_clamp_bias_reference_against_scipy_and_a_simulation():
    from lfteach import sensors

    assert ex.clamp_bias(0.0, 0.5) == pytest.approx(0.5 / math.sqrt(2 * math.pi))     # the text's edge value
    rng = np.random.default_rng(11)
    for d, s in [(0.2, 0.5), (0.5, 1.0), (0.8, 0.5)]:
        assert ex.clamp_bias(d, s) == pytest.approx(_bias_by_hand(d, s), rel=1e-12)
        truth = np.column_stack([np.full(200_000, d), np.full(200_000, 25.0)])
        fixes = sensors.read_gps(truth, rng, noise_std=s, map_size=50.0)
        assert fixes[:, 0].mean() - d == pytest.approx(ex.clamp_bias(d, s), abs=4 * s / math.sqrt(200_000))


def test_clamp_bias_check_passes_a_solution_and_waits_for_an_attempt():
    assert ex.check_clamp_bias(_bias_by_hand).ok
    assert ex.check_clamp_bias(ex.clamp_bias).ok
    assert ex.check_clamp_bias(_not_yet).status == "not attempted"
    assert ex.check_clamp_bias(lambda d, s: None).status == "not attempted"


def test_clamp_bias_check_names_each_mistake():
    from scipy.stats import norm

    mistakes = {
        "You left out the clamped fixes": lambda d, s: s * norm.pdf(d / s),
        "not Phi(d / sigma)": lambda d, s: _bias_by_hand(d, s, tail=norm.cdf),
        "That is the mean fix": lambda d, s: _bias_by_hand(d, s, subtract=False),
        "the variance sigma**2 where": lambda d, s: _bias_by_hand(d, s, scale=s**2, a=d / s**2),
        "not the variance": lambda d, s: _bias_by_hand(d, s, scale=s**2),
        "the bias at the edge itself": lambda d, s: s / math.sqrt(2 * math.pi),
        "the 1 / sqrt(2 pi) is missing": lambda d, s: _bias_by_hand(d, s, pdf=lambda a: math.exp(-a * a / 2)),
        "The sign is flipped": lambda d, s: -_bias_by_hand(d, s),
        "E[X - d | X > 0]": lambda d, s: s * norm.pdf(d / s) / norm.cdf(d / s),
    }
    for words, fn in mistakes.items():
        fb = ex.check_clamp_bias(fn)
        assert fb.status == "incorrect" and words in fb.message, (words, fb)


def test_clamp_bias_check_knows_each_mistake_on_more_than_one_case():
    table = _named_on_cases(ex.clamp_bias, ex.CLAMP_CASES, ex._CLAMP_MISTAKES, ex._clamp_hint, rtol=1e-6)
    for message, differ, named in table:
        assert differ >= 2 and named >= 2, (message, differ, named)


def test_clamp_bias_check_on_a_hard_coded_or_unknown_answer():
    fb = ex.check_clamp_bias(lambda d, s: 0.1152194184737265)          # the first case, hard-coded
    assert fb.status == "incorrect" and "(0.5, 1)" in fb.message
    fb = ex.check_clamp_bias(lambda d, s: d * s)
    assert fb.status == "incorrect" and "(0.2, 0.5)" in fb.message
    assert "a = d / sigma = 0.4" in fb.message and "Phi(-a) = 0.344578" in fb.message
    fb = ex.check_clamp_bias(lambda d, s: math.log(-1.0))
    assert fb.status == "incorrect" and "ValueError" in fb.message
