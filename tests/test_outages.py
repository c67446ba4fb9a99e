"""Behaviour of the outage processes, the GPS and link monitors and the encoder hold.

Statistical tolerances are derived from the statistics of each process (binomial,
geometric and two-state Markov chain variances) at 4 sigma, with fixed seeds.
"""

from __future__ import annotations

import inspect
import logging
import math
import re

import numpy as np
import pytest

from lfteach.outages import (
    PAPER_GPS_OUTAGE_PROBABILITY,
    BurstyOutage,
    bursty_outage_step,
    check_outage_windows,
    expected_outage_fraction,
    expected_steps_to_run,
    gps_monitor_init,
    gps_monitor_step,
    hold_init,
    hold_step,
    independent_outage_step,
    link_monitor_init,
    link_monitor_step,
    outage_mask_bursty,
    outage_mask_independent,
    outage_runs,
    probability_of_run,
    probability_outage_lasts,
    scripted_outage_active,
    steps_to_timeout,
)
from lfteach.sensors import encoder_reading_valid

LOGGER = "lfteach.outages"
DT = 0.1


def _rng(seed=0):
    return np.random.default_rng(seed)


def _interior_runs(mask):
    """Runs not cut off by either end of the series (their length is fully observed)."""
    runs = outage_runs(mask)
    keep = (runs[:, 0] > 0) & (runs[:, 0] + runs[:, 1] < len(mask))
    return runs[keep]


# ----------------------------------------------------------------- independent


@pytest.mark.parametrize("p", [0.005, 0.3, 0.9])
def test_independent_rate_inside_binomial_band(p):
    n = 100_000
    count = int(outage_mask_independent(n, p, _rng(11)).sum())
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(count - n * p) < 4 * sigma


def test_independent_step_batch_rate_inside_binomial_band():
    p, shape = 0.2, (500, 200)
    flags = independent_outage_step(_rng(3), p, shape=shape)
    assert flags.shape == shape and flags.dtype == bool
    n = flags.size
    assert abs(int(flags.sum()) - n * p) < 4 * math.sqrt(n * p * (1 - p))


def test_independent_extremes_and_scalar_type():
    rng = _rng(0)
    assert not outage_mask_independent(1000, 0.0, rng).any()
    assert outage_mask_independent(1000, 1.0, rng).all()
    assert type(independent_outage_step(rng, 0.5)) is bool


def test_independent_mask_is_the_same_as_stepping():
    mask = outage_mask_independent(200, 0.3, _rng(5), shape=3)
    rng = _rng(5)
    steps = np.array([independent_outage_step(rng, 0.3, shape=3) for _ in range(200)])
    np.testing.assert_array_equal(mask, steps)


# ---------------------------------------------------------------------- bursty


def test_bursty_mean_run_length_and_outage_fraction():
    n, p_s, mean_duration = 200_000, 0.01, 1.0
    p_e = DT / mean_duration  # 0.1: outages last 10 steps on average
    mask = outage_mask_bursty(n, DT, p_s, mean_duration, _rng(21))

    # run lengths are geometric on {1, 2, ...} with mean 1/p_e and sd sqrt(1-p_e)/p_e
    lengths = _interior_runs(mask)[:, 1]
    k = len(lengths)
    assert k > 1000
    se = math.sqrt(1 - p_e) / p_e / math.sqrt(k)
    assert abs(lengths.mean() - 1 / p_e) < 4 * se

    # the time average of a two-state chain has variance
    # pi (1 - pi) / n * (1 + lam) / (1 - lam), lam = 1 - p_s - p_e its second eigenvalue
    pi = p_s / (p_s + p_e)
    lam = 1 - p_s - p_e
    sd = math.sqrt(pi * (1 - pi) / n * (1 + lam) / (1 - lam))
    assert abs(mask.mean() - pi) < 4 * sd


def test_bursty_run_survival_matches_probability_outage_lasts():
    p_s, mean_duration, n_long = 0.01, 0.5, 10
    p_e = DT / mean_duration  # 0.2
    lengths = _interior_runs(outage_mask_bursty(200_000, DT, p_s, mean_duration, _rng(8)))[:, 1]
    q = (1 - p_e) ** (n_long - 1)  # hand formula for P(length >= n_long)
    assert probability_outage_lasts(p_e, n_long) == pytest.approx(q, rel=1e-12)
    k = len(lengths)
    assert abs((lengths >= n_long).mean() - q) < 4 * math.sqrt(q * (1 - q) / k)


@pytest.mark.parametrize(("p_s", "p_e"), [(0.005, 0.02), (0.3, 0.7), (1.0, 0.25), (0.0, 1.0)])
def test_expected_outage_fraction_is_the_stationary_distribution(p_s, p_e):
    # independent reference: the eigenvector of the transition matrix for eigenvalue 1
    T = np.array([[1 - p_s, p_s], [p_e, 1 - p_e]])
    w, V = np.linalg.eig(T.T)
    pi = np.real(V[:, np.argmin(abs(w - 1))])
    pi = pi / pi.sum()
    assert expected_outage_fraction(p_s, p_e) == pytest.approx(pi[1], abs=1e-12)


@pytest.mark.parametrize("initial", [False, True])
# p_start below, near and above the end probability (dt / mean 0.25, 0.5, 1), and the edges 0 and 1:
# every kind of step of the chain (set down, set up, stay, flip) occurs
@pytest.mark.parametrize("p_start, mean", [(0.05, 0.4), (0.3, 0.2), (0.9, 0.2), (0.0, 0.4), (1.0, 0.1)])
def test_bursty_mask_is_the_same_as_stepping(initial, p_start, mean):
    args = (DT, p_start, mean)
    mask = outage_mask_bursty(300, *args, _rng(4), initial=initial)
    rng, s, steps = _rng(4), initial, []
    for _ in range(300):
        s = bursty_outage_step(s, rng, p_start, mean, DT)
        steps.append(s)
    np.testing.assert_array_equal(mask, steps)
    assert all(type(x) is bool for x in steps)

    batch = outage_mask_bursty(300, *args, _rng(4), initial=np.array([initial, not initial]), shape=2)
    rng, s, steps = _rng(4), np.array([initial, not initial]), []
    for _ in range(300):
        s = bursty_outage_step(s, rng, p_start, mean, DT)
        steps.append(s)
    np.testing.assert_array_equal(batch, np.array(steps))


def test_bursty_config():
    cfg = BurstyOutage(start_probability=0.005, mean_duration=5.0, dt=0.1)
    assert cfg.end_probability == pytest.approx(0.02)
    assert cfg.mean_run_steps == pytest.approx(50.0)
    assert cfg.outage_fraction == pytest.approx(0.005 / 0.025)
    with pytest.raises(AttributeError):
        cfg.dt = 0.2  # frozen
    np.testing.assert_array_equal(cfg.mask(500, _rng(2)), outage_mask_bursty(500, 0.1, 0.005, 5.0, _rng(2)))
    assert cfg.step(True, _rng(2)) == bursty_outage_step(True, _rng(2), 0.005, 5.0, 0.1)


def test_bursty_mean_duration_below_dt_gives_one_step_outages():
    cfg = BurstyOutage(start_probability=0.3, mean_duration=0.01, dt=0.1)
    assert cfg.end_probability == 1.0
    runs = outage_runs(cfg.mask(5000, _rng(6)))
    assert len(runs) > 100 and (runs[:, 1] == 1).all()


# --------------------------------------------------- the modelling gap (erratum 8)


def test_paper_outages_never_reach_a_2s_timeout_but_bursty_ones_do():
    n = 100_000
    n_timeout = steps_to_timeout(2.0, DT)
    independent = outage_mask_independent(n, PAPER_GPS_OUTAGE_PROBABILITY, _rng(30))
    bursty = outage_mask_bursty(n, DT, PAPER_GPS_OUTAGE_PROBABILITY, 5.0, _rng(30))
    assert outage_runs(independent)[:, 1].max() < n_timeout
    assert outage_runs(bursty)[:, 1].max() >= n_timeout


def test_probability_of_run_paper_value():
    # 0.005**20 = 5**20 * 1e-60 = 95367431640625e-60
    assert probability_of_run(0.005, 20) == pytest.approx(9.5367431640625e-47, rel=1e-12)
    assert probability_of_run(0.3, 0) == 1.0
    assert type(probability_of_run(0.5, 2)) is float


def test_steps_to_timeout_is_robust_to_round_off():
    assert steps_to_timeout(2.0, 0.1) == 20
    assert steps_to_timeout(sum([0.1] * 20), 0.1) == 20  # 2.0000000000000004
    assert steps_to_timeout(0.1 * 3, 0.1) == 3  # 0.30000000000000004
    assert steps_to_timeout(5.0, 0.1) == 50
    assert steps_to_timeout(2.05, 0.1) == 21
    assert steps_to_timeout(0.05, 0.1) == 1
    assert type(steps_to_timeout(2.0, 0.1)) is int


def test_expected_steps_to_run():
    assert expected_steps_to_run(0.5, 3) == pytest.approx(14.0)  # textbook: 14 tosses for HHH
    assert expected_steps_to_run(0.5, 1) == pytest.approx(2.0)  # geometric mean 1/p
    assert expected_steps_to_run(1.0, 7) == 7.0
    assert expected_steps_to_run(0.0, 1) == math.inf
    assert expected_steps_to_run(0.3, 0) == 0.0
    assert expected_steps_to_run(0.005, 20) > 1e46
    assert expected_steps_to_run(0.005, 1000) == math.inf  # overflow, no warning


def test_expected_steps_to_run_matches_simulation():
    p, n_run, trials = 0.4, 2, 4000
    rng = _rng(9)
    waits = []
    for _ in range(trials):
        mask = outage_mask_independent(400, p, rng)
        # end index of the first run of n_run, counted in steps
        runs = outage_runs(mask)
        first = runs[runs[:, 1] >= n_run][0]
        waits.append(first[0] + n_run)
    waits = np.array(waits, dtype=float)
    mean = (p**-n_run - 1) / (1 - p)
    assert abs(waits.mean() - mean) < 4 * waits.std() / math.sqrt(trials)
    assert expected_steps_to_run(p, n_run) == pytest.approx(mean, rel=1e-12)


@pytest.mark.parametrize(
    "sampler",
    [
        lambda rng: outage_mask_independent(2000, 0.1, rng),
        lambda rng: outage_mask_bursty(2000, DT, 0.05, 1.0, rng),
    ],
)
def test_same_seed_same_mask_different_seed_differs(sampler):
    np.testing.assert_array_equal(sampler(_rng(42)), sampler(_rng(42)))
    assert not np.array_equal(sampler(_rng(42)), sampler(_rng(43)))


# ---------------------------------------------------------------- runs, windows


@pytest.mark.parametrize(
    ("mask", "expected"),
    [
        ([], []),
        ([0, 0, 0], []),
        ([1, 1, 1], [[0, 3]]),
        ([1, 0, 1, 1, 0, 0, 1], [[0, 1], [2, 2], [6, 1]]),
        ([False, True, True, True, False], [[1, 3]]),
    ],
)
def test_outage_runs(mask, expected):
    runs = outage_runs(np.asarray(mask, dtype=bool) if mask == [] else mask)
    assert runs.shape == (len(expected), 2)
    np.testing.assert_array_equal(runs, np.asarray(expected, dtype=int).reshape(-1, 2))


def test_outage_runs_rejects_non_boolean_values():
    with pytest.raises(ValueError, match=r"^mask\b"):
        outage_runs([0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match=r"^mask\b"):
        outage_runs(np.zeros((2, 3), dtype=bool))


def test_scripted_windows_half_open_and_accumulated_time():
    windows = [(1.0, 2.0), (1.5, 3.0), (5.0, 5.5)]
    assert scripted_outage_active(1.0, windows) is True
    assert scripted_outage_active(3.0, windows) is False  # end is excluded
    assert scripted_outage_active(0.999, windows) is False
    assert scripted_outage_active(4.0, windows) is False
    assert scripted_outage_active(5.2, windows) is True
    # a clock built by adding dt hits both edges as a person would expect
    t, ts = 0.0, []
    for _ in range(60):
        t += DT
        ts.append(t)
    active = scripted_outage_active(np.array(ts), windows)
    expected = [(1.0 - 1e-6 <= s < 3.0 - 1e-6) or (5.0 - 1e-6 <= s < 5.5 - 1e-6) for s in ts]
    np.testing.assert_array_equal(active, expected)
    assert int(active.sum()) == 20 + 5
    assert scripted_outage_active(2.0, []) is False


@pytest.mark.parametrize(
    ("windows", "field"),
    [
        ([(5.0, 3.0)], "windows[0]"),
        ([(0.0, 1.0), (2.0, 2.0)], "windows[1]"),
        ([(0.0, 1.0), (-1.0, 2.0)], "windows[1]"),
        ([(0.0, np.nan)], "windows[0]"),
        ([(0.0, np.inf)], "windows[0]"),
        ([(0.0, 1.0, 2.0)], "windows"),
        ("soon", "windows"),
    ],
)
def test_bad_windows_name_the_window(windows, field):
    with pytest.raises(ValueError, match="^" + re.escape(field)):
        check_outage_windows(windows)
    with pytest.raises(ValueError, match="^" + re.escape(field)):
        scripted_outage_active(1.0, windows)


# ----------------------------------------------------------------- GPS monitor


def _run_gps(fix_at, t_end, timeout, robot="leader"):
    """Step the monitor on a clock built by adding DT; return [(t, valid, status)]."""
    state, t, out = gps_monitor_init(), 0.0, []
    while t < t_end - 1e-9:
        t += DT
        valid = fix_at(t)
        state, status = gps_monitor_step(state, t, valid, timeout, robot=robot)
        out.append((t, valid, status))
    return out


def _records(caplog, level):
    return [r for r in caplog.records if r.name == LOGGER and r.levelno == level]


def test_gps_outage_becomes_persistent_once_and_clears_on_first_fix(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    timeout = 2.0
    out = _run_gps(lambda t: t < 3.0 + 1e-9 or t > 12.0 + 1e-9, 15.0, timeout)
    t_last = max(t for t, valid, _ in out if valid and t < 5.0)
    events = [(t, s.event) for t, _, s in out if s.event is not None]

    assert [e for _, e in events] == ["gps_outage_persistent", "gps_restored"]
    t_persistent, t_restored = events[0][0], events[1][0]
    assert abs(t_persistent - (t_last + timeout)) <= DT + 1e-9
    assert t_restored == min(t for t, valid, _ in out if valid and t > 5.0)

    for t, valid, s in out:
        if t_last < t < t_persistent:
            assert s.status == "outage"
        elif t_persistent <= t < t_restored:
            assert s.status == "persistent"  # stays persistent, silently
            assert s.time_since_fix == pytest.approx(t - t_last)
        else:
            assert valid and s.status == "ok" and s.time_since_fix == 0.0

    warnings = _records(caplog, logging.WARNING)
    assert len(warnings) == 1
    assert "leader" in warnings[0].getMessage()
    assert f"{t_persistent:.3f}" in warnings[0].getMessage()
    assert len(_records(caplog, logging.INFO)) == 1


def test_gps_each_long_outage_is_reported_once(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    out = _run_gps(lambda t: not (1.0 < t < 5.0 or 8.0 < t < 12.0), 15.0, 2.0, robot="rover_7")
    events = [s.event for _, _, s in out if s.event]
    assert events == ["gps_outage_persistent", "gps_restored"] * 2
    warnings = _records(caplog, logging.WARNING)
    assert len(warnings) == 2 and all("rover_7" in r.getMessage() for r in warnings)


def test_gps_short_outage_produces_no_event(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    out = _run_gps(lambda t: not (3.0 < t < 4.5), 8.0, 2.0)
    assert all(s.event is None for _, _, s in out)
    assert {s.status for _, _, s in out} == {"ok", "outage"}
    assert not _records(caplog, logging.WARNING) and not _records(caplog, logging.INFO)


def test_gps_no_fix_ever_is_persistent_after_timeout_from_start():
    out = _run_gps(lambda t: False, 3.0, 2.0)
    first = next(t for t, _, s in out if s.status == "persistent")
    assert abs(first - 2.0) <= DT + 1e-9


def test_gps_time_going_backwards_raises():
    state, _ = gps_monitor_step(gps_monitor_init(), 1.0, True, 2.0)
    state, _ = gps_monitor_step(state, 1.0, False, 2.0)  # the same time again is fine
    with pytest.raises(ValueError, match=r"^t\b"):
        gps_monitor_step(state, 0.9, False, 2.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"timeout": 0.0}, "timeout"),
        ({"timeout": -1.0}, "timeout"),
        ({"timeout": np.nan}, "timeout"),
        ({"t": np.nan}, "t"),
        ({"t": np.inf}, "t"),
        ({"fix_valid": np.nan}, "fix_valid"),
        ({"robot": 3}, "robot"),
    ],
)
def test_gps_monitor_bad_inputs(kwargs, field):
    args = {"t": 1.0, "fix_valid": False, "timeout": 2.0, "robot": "leader"} | kwargs
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        gps_monitor_step(gps_monitor_init(), **args)


# ---------------------------------------------------------------- link monitor


def _run_link(stamp_at, t_end, **kw):
    state, t, out = link_monitor_init(), 0.0, []
    while t < t_end - 1e-9:
        t += DT
        state, status = link_monitor_step(state, t, stamp_at(t), **kw)
        out.append((t, status, state))
    return out


def test_link_default_timeout_is_the_papers_5s():
    assert inspect.signature(link_monitor_step).parameters["timeout"].default == 5.0


def test_link_loss_of_20s(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    out = _run_link(lambda t: t if not 10.0 + 1e-9 < t < 30.0 - 1e-9 else None, 35.0)
    t_last = max(t for t, s, _ in out if s.accepted and t < 20.0)
    events = [(t, s.event) for t, s, _ in out if s.event]
    assert [e for _, e in events] == ["comm_lost", "comm_restored"]
    t_lost, t_back = events[0][0], events[1][0]
    assert abs(t_lost - (t_last + 5.0)) <= DT + 1e-9
    assert t_back == min(t for t, s, _ in out if s.accepted and t > 20.0)
    for t, s, _ in out:
        expected = "dead_reckoning" if t_lost <= t < t_back else "ok"
        assert s.mode == expected
    warnings = _records(caplog, logging.WARNING)
    assert len(warnings) == 1 and "follower_1" in warnings[0].getMessage()
    assert len(_records(caplog, logging.INFO)) == 1


def test_link_loss_shorter_than_timeout_produces_no_event(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    out = _run_link(lambda t: None if 2.0 < t < 6.5 else t, 10.0)
    assert all(s.event is None and s.mode == "ok" for _, s, _ in out)
    assert max(s.time_since_message for _, s, _ in out) == pytest.approx(4.5, abs=DT)
    assert not _records(caplog, logging.WARNING)


def test_link_ignores_bad_messages_without_resetting_the_timer(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    state, status = link_monitor_step(link_monitor_init(), 1.0, 1.0)
    assert status.accepted and status.reason is None
    bad = [
        (1.0, "duplicate"),
        (0.5, "out_of_order"),
        (np.nan, "not_finite"),
        (np.inf, "not_finite"),
        (-np.inf, "not_finite"),
        (None, "no_message"),
    ]
    t, lost_at = 1.0, None
    for k in range(70):
        t += DT
        stamp, reason = bad[k % len(bad)]
        if k % 7 == 6:
            stamp, reason = t + 1.0, "from_future"
        state, status = link_monitor_step(state, t, stamp, robot="follower_2")
        assert not status.accepted and status.reason == reason
        assert state.last_message_stamp == 1.0 and state.t_last_message == 1.0
        assert status.time_since_message == pytest.approx(t - 1.0)
        if status.event == "comm_lost":
            assert lost_at is None
            lost_at = t
    assert lost_at is not None and abs(lost_at - 6.0) <= DT + 1e-9
    assert len(_records(caplog, logging.WARNING)) == 1
    assert "follower_2" in _records(caplog, logging.WARNING)[0].getMessage()


def test_link_message_age_and_late_but_newer_message():
    state, status = link_monitor_step(link_monitor_init(), 2.0, 1.5)
    assert status.accepted and status.message_age == pytest.approx(0.5)
    state, status = link_monitor_step(state, 2.1, None)
    assert not status.accepted and status.message_age == pytest.approx(0.6)
    assert status.time_since_message == pytest.approx(0.1)
    state, status = link_monitor_step(state, 9.0, None)
    assert status.event == "comm_lost"
    # newer than the last accepted stamp, though late: accepted, and its age says so
    state, status = link_monitor_step(state, 9.1, 3.0)
    assert status.event == "comm_restored" and status.mode == "ok"
    assert status.message_age == pytest.approx(6.1)


def test_link_before_any_message_age_is_infinite():
    _, status = link_monitor_step(link_monitor_init(), 0.1, None)
    assert status.message_age == math.inf and status.mode == "ok"


def test_link_custom_timeout():
    out = _run_link(lambda t: 0.0 if t < 0.15 else None, 3.0, timeout=1.0)
    t_lost = next(t for t, s, _ in out if s.event == "comm_lost")
    assert abs(t_lost - 1.1) <= DT + 1e-9


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"timeout": 0.0}, "timeout"),
        ({"timeout": -5.0}, "timeout"),
        ({"t": np.nan}, "t"),
        ({"t": -1.0}, "t"),  # before the start: time went backwards
        ({"message_stamp": "now"}, "message_stamp"),
        ({"message_stamp": True}, "message_stamp"),
    ],
)
def test_link_monitor_bad_inputs(kwargs, field):
    args = {"t": 1.0, "message_stamp": None, "timeout": 5.0} | kwargs
    with pytest.raises(ValueError, match=rf"^{field}\b"):
        link_monitor_step(link_monitor_init(), **args)


# ------------------------------------------------------------- encoder hold


def test_hold_bridges_then_faults_then_recovers():
    dt, hold_time = DT, 0.5
    state = hold_init([0.0, 0.0])
    for _ in range(3):
        state, out = hold_step(state, [4.0, 5.0], True, dt, hold_time)
        assert not out.held and not out.fault
    first_fault = None
    for k in range(1, 11):
        state, out = hold_step(state, [np.nan, 5.0], False, dt, hold_time)
        np.testing.assert_array_equal(out.value, [4.0, 5.0])
        assert out.held is True
        if out.fault and first_fault is None:
            first_fault = k
        if first_fault is not None:
            assert out.fault is True  # stays faulted while invalid
    assert first_fault is not None and abs(first_fault * dt - hold_time) <= dt + 1e-9
    state, out = hold_step(state, [6.0, 7.0], True, dt, hold_time)
    np.testing.assert_array_equal(out.value, [6.0, 7.0])
    assert out.held is False and out.fault is False


def test_hold_first_reading_invalid_uses_initial_value():
    _, out = hold_step(hold_init(0.0), np.inf, False, DT, 1.0)
    assert out.value == 0.0 and type(out.value) is float and out.held and not out.fault


def test_hold_zero_hold_time_faults_at_once():
    state, _ = hold_step(hold_init(), 1.0, True, DT, 0.0)
    _, out = hold_step(state, np.nan, False, DT, 0.0)
    assert out.fault and out.value == 1.0


def test_hold_batch_of_robots():
    state = hold_init(np.zeros((2, 2)))
    state, _ = hold_step(state, [[1.0, 2.0], [3.0, 4.0]], np.array([True, True]), DT, 0.2)
    for _ in range(2):
        state, out = hold_step(state, [[np.nan, 9.0], [5.0, 6.0]], np.array([False, True]), DT, 0.2)
    np.testing.assert_array_equal(out.value, [[1.0, 2.0], [5.0, 6.0]])
    np.testing.assert_array_equal(out.held, [True, False])
    np.testing.assert_array_equal(out.fault, [True, False])


def test_hold_rejects_nan_marked_valid_and_bad_shapes():
    with pytest.raises(ValueError, match=r"^value\b"):
        hold_step(hold_init([0.0, 0.0]), [np.nan, 1.0], True, DT, 1.0)
    with pytest.raises(ValueError, match=r"^valid\b"):
        hold_step(hold_init([0.0, 0.0]), [1.0, 1.0], np.array([True, True, True]), DT, 1.0)
    with pytest.raises(ValueError, match=r"^valid\b"):
        hold_step(hold_init([0.0, 0.0]), [1.0, 1.0], 1, DT, 1.0)
    with pytest.raises(ValueError, match=r"^initial\b"):
        hold_init([np.nan])


@pytest.mark.parametrize(
    ("z", "expected"),
    [
        ([1.0, -2.0], True),
        ([20.0, -20.0], True),  # clamped to the limit (Eq. 29): still valid
        ([np.nan, 0.0], False),
        ([0.0, np.inf], False),
        ([-np.inf, 0.0], False),
        ([20.001, 0.0], False),
        ([0.0, -20.001], False),
    ],
)
def test_encoder_reading_valid(z, expected):
    assert encoder_reading_valid(z, max_wheel_speed=20.0) is expected


def test_encoder_reading_valid_batch():
    z = np.array([[1.0, 2.0], [np.nan, 2.0], [1.0, -25.0], [0.0, 0.0]])
    np.testing.assert_array_equal(encoder_reading_valid(z, 20.0), [True, False, False, True])


# ------------------------------------------------------------------ bad inputs


BAD_INPUTS = [
    (lambda: independent_outage_step(_rng(), -0.1), "probability"),
    (lambda: independent_outage_step(_rng(), 1.1), "probability"),
    (lambda: independent_outage_step(_rng(), np.nan), "probability"),
    (lambda: independent_outage_step(None, 0.1), "rng"),
    (lambda: independent_outage_step(_rng(), 0.1, shape=(-1,)), "shape"),
    (lambda: outage_mask_independent(10, 2.0, _rng()), "probability"),
    (lambda: outage_mask_independent(-1, 0.1, _rng()), "n_steps"),
    (lambda: outage_mask_independent(2.5, 0.1, _rng()), "n_steps"),
    (lambda: outage_mask_independent(10, 0.1, np.random.RandomState(0)), "rng"),
    (lambda: bursty_outage_step(False, _rng(), 1.5, 5.0, 0.1), "start_probability"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, 0.0, 0.1), "mean_duration"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, -1.0, 0.1), "mean_duration"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, np.nan, 0.1), "mean_duration"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, 5.0, 0.0), "dt"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, 5.0, -0.1), "dt"),
    (lambda: bursty_outage_step(False, _rng(), 0.1, 5.0, np.inf), "dt"),
    (lambda: bursty_outage_step(0.5, _rng(), 0.1, 5.0, 0.1), "in_outage"),
    (lambda: BurstyOutage(-0.1, 5.0, 0.1), "start_probability"),
    (lambda: BurstyOutage(0.1, 0.0, 0.1), "mean_duration"),
    (lambda: BurstyOutage(0.1, 5.0, np.nan), "dt"),
    (lambda: outage_mask_bursty(10, 0.0, 0.1, 5.0, _rng()), "dt"),
    (lambda: outage_mask_bursty(10, 0.1, np.nan, 5.0, _rng()), "start_probability"),
    (lambda: outage_mask_bursty(10, 0.1, 0.1, -2.0, _rng()), "mean_duration"),
    (lambda: outage_mask_bursty(10, 0.1, 0.1, 5.0, _rng(), initial=[True] * 3, shape=2), "initial"),
    (lambda: probability_of_run(1.5, 3), "probability"),
    (lambda: probability_of_run(0.5, -1), "n_steps"),
    (lambda: expected_steps_to_run(-0.5, 3), "probability"),
    (lambda: probability_outage_lasts(2.0, 3), "end_probability"),
    (lambda: expected_outage_fraction(0.0, 0.0), "start_probability"),
    (lambda: expected_outage_fraction(0.1, 1.2), "end_probability"),
    (lambda: expected_outage_fraction(np.nan, 0.1), "start_probability"),
    (lambda: steps_to_timeout(0.0, 0.1), "timeout"),
    (lambda: steps_to_timeout(2.0, -0.1), "dt"),
    (lambda: gps_monitor_init(np.nan), "t0"),
    (lambda: link_monitor_init(np.inf), "t0"),
    (lambda: hold_step(hold_init(), 1.0, True, 0.0, 1.0), "dt"),
    (lambda: hold_step(hold_init(), 1.0, True, 0.1, -1.0), "hold_time"),
    (lambda: hold_step(hold_init(), 1.0, True, 0.1, np.nan), "hold_time"),
    (lambda: encoder_reading_valid([1.0, 2.0], 0.0), "max_wheel_speed"),
    (lambda: encoder_reading_valid([1.0, 2.0], np.nan), "max_wheel_speed"),
    (lambda: encoder_reading_valid(1.0, 20.0), "z"),
]


@pytest.mark.parametrize(("call", "field"), BAD_INPUTS)
def test_bad_input_raises_value_error_naming_the_field(call, field):
    with pytest.raises(ValueError, match=rf"^{re.escape(field)}\b"):
        call()


@pytest.mark.parametrize("initial, shape", [(0.0, ()), (0.0, (2,)), ([1.0, -1.0], (2,)), (3.0, (3,))])
def test_hold_numpy_bool_flag_is_a_bool_flag(initial, shape):
    """A state_b of numpy's bool gives what a Python bool gives: same results, same (Python) types."""
    rng = np.random.default_rng(11)
    state_b, state_n = hold_init(initial), hold_init(initial)
    seen = set()
    for k in range(300):
        valid = bool(rng.random() < 0.6)
        value = rng.normal(10.0, 2.0, shape) if shape else float(rng.normal(10.0, 2.0))
        if not valid and k % 3 == 0:
            value = value * np.nan  # an invalid reading may be garbage
        dt, hold_time = float(rng.choice([0.1, 0.05])), float(rng.choice([0.0, 0.2, 0.5]))
        state_b, out_b = hold_step(state_b, value, valid, dt, hold_time)
        state_n, out_n = hold_step(state_n, value, np.bool_(valid), dt, hold_time)
        for a, b in (
            (state_b.last_valid, state_n.last_valid),
            (state_b.time_invalid, state_n.time_invalid),
            (out_b.value, out_n.value),
            (out_b.held, out_n.held),
            (out_b.fault, out_n.fault),
        ):
            assert type(a) is type(b)
            np.testing.assert_array_equal(a, b)
        if shape:
            assert not np.shares_memory(out_b.value, state_b.last_valid)
            assert not np.shares_memory(state_b.last_valid, value)
        seen.add((out_b.held, out_b.fault))
    assert seen == {(False, False), (True, False), (True, True)}


def test_hold_rejects_a_non_finite_value_under_a_python_bool_flag():
    with pytest.raises(ValueError, match="value must be finite"):
        hold_step(hold_init(0.0), math.nan, True, 0.1, 1.0)
    with pytest.raises(ValueError, match="value must be finite"):
        hold_step(hold_init([0.0, 0.0]), np.array([1.0, np.inf]), True, 0.1, 1.0)


# ------------------------------------------------------------------ batch monitors


def test_gps_monitor_batch_equals_one_monitor_per_row(caplog):
    from lfteach.outages import gps_monitor_init, gps_monitor_step

    rng = np.random.default_rng(3)
    B, n = 40, 120
    # bursty fix flags so that many rows reach the 1 s timeout and recover
    flags = np.ones((n, B), dtype=bool)
    for b in range(B):
        for _ in range(3):
            start = rng.integers(0, n)
            flags[start : start + rng.integers(1, 30), b] = False
    singles = [gps_monitor_init() for _ in range(B)]
    batch = gps_monitor_init()
    seen = set()
    with caplog.at_level(logging.INFO, logger="lfteach.outages"):
        for k in range(n):
            t = 0.1 * (k + 1)
            batch, st = gps_monitor_step(batch, t, flags[k], 1.0, log=False)
            assert not caplog.records  # a batch with log=False logs nothing
            for b in range(B):
                singles[b], one = gps_monitor_step(singles[b], t, bool(flags[k, b]), 1.0, log=False)
                assert st.status[b] == one.status
                assert st.event[b] == (one.event or "")
                assert st.time_since_fix[b] == one.time_since_fix
                assert batch.t_last_valid[b] == singles[b].t_last_valid
                assert batch.persistent[b] == singles[b].persistent
            seen |= set(st.event.tolist())
    assert isinstance(batch.t, float)
    assert {"gps_outage_persistent", "gps_restored"} <= seen


def test_gps_monitor_batch_logs_one_message_per_row_event(caplog):
    from lfteach.outages import gps_monitor_init, gps_monitor_step

    s = gps_monitor_init()
    with caplog.at_level(logging.INFO, logger="lfteach.outages"):
        s, st = gps_monitor_step(s, 2.0, np.array([False, True, False]), 2.0, robot="leader")
    assert st.event.tolist() == ["gps_outage_persistent", "", "gps_outage_persistent"]
    assert [r.levelname for r in caplog.records] == ["WARNING", "WARNING"]
    with pytest.raises(ValueError, match="fix_valid"):
        gps_monitor_step(s, 2.1, np.array([1, 0]), 2.0)
    with pytest.raises(ValueError, match="t_last_valid"):
        gps_monitor_step(s, 2.1, np.array([True, False]), 2.0)


def test_link_monitor_batch_equals_one_monitor_per_row(caplog):
    from lfteach.outages import link_monitor_init, link_monitor_step

    rng = np.random.default_rng(4)
    B, n = 30, 150
    received = rng.random((n, B)) > 0.1
    for b in range(0, B, 3):  # a long silence on every third link: dead reckoning
        start = rng.integers(0, n - 60)
        received[start : start + 40, b] = False
    late = rng.random((n, B)) < 0.05  # some messages stamped a step late (duplicates, out of order)
    singles = [link_monitor_init() for _ in range(B)]
    batch = link_monitor_init()
    seen = set()
    with caplog.at_level(logging.DEBUG, logger="lfteach.outages"):
        for k in range(n):
            t = 0.1 * (k + 1)
            stamps = np.where(received[k], np.where(late[k], t - 0.1 * (1 + k % 2), t), np.nan)
            batch, st = link_monitor_step(batch, t, stamps, 2.0, log=False)
            assert not caplog.records
            for b in range(B):
                stamp = None if not received[k, b] else float(stamps[b])
                singles[b], one = link_monitor_step(singles[b], t, stamp, 2.0, log=False)
                assert st.mode[b] == one.mode
                assert st.accepted[b] == one.accepted
                assert st.event[b] == (one.event or "")
                assert st.reason[b] == (one.reason or "")
                assert st.time_since_message[b] == one.time_since_message
                assert st.message_age[b] == one.message_age
                assert batch.t_last_message[b] == singles[b].t_last_message
                assert batch.last_message_stamp[b] == singles[b].last_message_stamp
                assert batch.dead_reckoning[b] == singles[b].dead_reckoning
            seen |= set(st.event.tolist()) | set(st.reason.tolist())
    assert {"comm_lost", "comm_restored", "duplicate", "out_of_order", "no_message"} <= seen


def test_link_monitor_batch_reports_its_events_and_logs_them(caplog):
    from lfteach.outages import link_monitor_init, link_monitor_step

    s = link_monitor_init()
    with caplog.at_level(logging.INFO, logger="lfteach.outages"):
        s, st = link_monitor_step(s, 5.0, np.array([np.nan, 4.9, np.inf, 6.0]), 5.0)
        assert st.event.tolist() == ["comm_lost", "", "comm_lost", "comm_lost"]
        assert st.reason.tolist() == ["no_message", "", "not_finite", "from_future"]
        s, st = link_monitor_step(s, 5.1, np.array([5.1, 4.9, 5.0, np.nan]), 5.0)
        assert st.event.tolist() == ["comm_restored", "", "comm_restored", ""]
        assert st.reason.tolist() == ["", "duplicate", "", "no_message"]
    assert [r.levelname for r in caplog.records] == ["WARNING"] * 3 + ["INFO"] * 2
    with pytest.raises(ValueError, match="message_stamp"):
        link_monitor_step(s, 5.2, np.array(["a", "b"]), 5.0)
