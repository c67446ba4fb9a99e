"""The monitors on floats (lfteach._engine.monitors) equal the textbook's (lfteach.outages).

Each twin is stepped beside its textbook namesake through long random series
that visit every branch: fixes and bursts of missing ones, timeouts of exactly
``N`` steps on a clock built by adding ``dt``, messages that are missing, not
finite, from the future, duplicated, out of order or late but newer, readings
that are garbage while flagged invalid. Every field of every state and status
must be equal and of the same type (so the textbook's scalar results are
Python scalars, as the twin's are), and so must the log messages. Then the
textbook's batch: row ``i`` of a call on ``(B,)`` arrays equals the call on
row ``i`` alone.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from lfteach import outages
from lfteach._engine import monitors

LOGGER = "lfteach.outages"
#: Steps per series: enough for every branch to occur many times.
N_STEPS = 400
#: Step lengths whose multiples are not exact in binary (0.1, 1/3) and ones that are (0.25).
DTS = (0.1, 0.05, 0.25, 1 / 3)


class _Messages(logging.Handler):
    """Every message logged on the outages logger, as (level, text)."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.seen: list[tuple[int, str]] = []

    def emit(self, record):
        self.seen.append((record.levelno, record.getMessage()))


@pytest.fixture
def messages():
    log = logging.getLogger(LOGGER)
    handler, level = _Messages(), log.level
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    yield handler.seen
    log.removeHandler(handler)
    log.setLevel(level)


def _same(a, b):
    """Two NamedTuples with equal fields of the same types (arrays equal entry by entry, NaN equal)."""
    assert type(a) is type(b)
    for name, x, y in zip(a._fields, a, b, strict=True):
        assert type(x) is type(y), (name, x, y)
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape and x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)


def _step_both(messages, textbook, twin, *args, **kwargs):
    """Call both, each with its own log; the results and the messages must be equal."""
    n = len(messages)
    out = textbook(*args, **kwargs)
    logged = messages[n:]
    del messages[n:]
    out_twin = twin(*args, **kwargs)
    assert messages[n:] == logged
    for a, b in zip(out, out_twin, strict=True):
        _same(a, b)
    return out


def _clock(rng, n):
    """A clock built by adding dt, with now and then the same time twice (allowed)."""
    dt = float(rng.choice(DTS))
    t, ts = 0.0, []
    for _ in range(n):
        if rng.random() > 0.05:
            t += dt
        ts.append(t)
    return dt, ts


def _bursts(rng, n, p_start, max_len):
    """True (signal present) except in bursts of 1 to max_len steps."""
    ok = np.ones(n, dtype=bool)
    for start in np.flatnonzero(rng.random(n) < p_start):
        ok[start : start + rng.integers(1, max_len + 1)] = False
    return ok


# ------------------------------------------------------------------------ GPS monitor


@pytest.mark.parametrize("seed", range(6))
def test_gps_monitor_twin_equals_the_textbook(seed, messages):
    rng = np.random.default_rng(seed)
    dt, ts = _clock(rng, N_STEPS)
    n_timeout = int(rng.integers(1, 12))
    # a timeout of exactly N steps (as a product, as a user writes it), or one between two steps
    timeout = n_timeout * dt if seed % 2 == 0 else (n_timeout + 0.5) * dt
    fixes = _bursts(rng, N_STEPS, 0.05, 3 * n_timeout)
    state = outages.gps_monitor_init(0.0)
    seen = set()
    for t, ok in zip(ts, fixes.tolist(), strict=True):
        state, status = _step_both(
            messages,
            outages.gps_monitor_step,
            monitors.gps_monitor_step,
            state,
            t,
            ok,
            timeout,
            "rover",
            log=bool(rng.random() < 0.8),
        )
        seen.add((status.status, status.event))
    assert seen == {
        ("ok", None),
        ("outage", None),
        ("persistent", None),
        ("persistent", "gps_outage_persistent"),
        ("ok", "gps_restored"),
    }
    assert any(level == logging.WARNING for level, _ in messages)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("n_timeout", [1, 2, 20])
def test_gps_timeout_of_exactly_n_steps_fires_on_step_n(dt, n_timeout, messages):
    """The edge: a fix at step 0, none after; both are persistent first at step n, not n + 1."""
    state = outages.gps_monitor_init(0.0)
    t, first = 0.0, []
    for k in range(1, n_timeout + 3):
        t += dt
        state, status = _step_both(
            messages, outages.gps_monitor_step, monitors.gps_monitor_step, state, t, False, n_timeout * dt
        )
        if status.event == "gps_outage_persistent":
            first.append(k)
    assert first == [n_timeout]


# ----------------------------------------------------------------------- link monitor


def _stamp(rng, t, dt, last_stamp):
    """A message stamp of every kind the monitor tells apart (None: no message)."""
    kind = rng.integers(0, 12)
    if kind == 0:
        return None
    if kind == 1:
        return float(rng.choice([math.nan, math.inf, -math.inf]))
    if kind == 2:
        return t + float(rng.choice([1.0, dt]))  # from the future
    if kind == 3:
        return t + 0.5 * outages.CLOCK_TOLERANCE  # "now", to within the clock's tolerance
    if kind == 4 and math.isfinite(last_stamp):
        return last_stamp + float(rng.choice([0.0, 0.5, -0.5])) * outages.CLOCK_TOLERANCE  # duplicate
    if kind == 5:
        return t - dt * int(rng.integers(1, 4))  # late: out of order, or late but newer
    return t if rng.random() < 0.9 else None


@pytest.mark.parametrize("seed", range(6))
def test_link_monitor_twin_equals_the_textbook(seed, messages):
    rng = np.random.default_rng(100 + seed)
    dt, ts = _clock(rng, N_STEPS)
    n_timeout = int(rng.integers(1, 12))
    timeout = n_timeout * dt if seed % 2 == 0 else (n_timeout + 0.5) * dt
    heard = _bursts(rng, N_STEPS, 0.04, 3 * n_timeout)
    state = outages.link_monitor_init(0.0)
    seen = set()
    for t, on in zip(ts, heard.tolist(), strict=True):
        stamp = _stamp(rng, t, dt, state.last_message_stamp) if on else None
        state, status = _step_both(
            messages,
            outages.link_monitor_step,
            monitors.link_monitor_step,
            state,
            t,
            stamp,
            timeout,
            "follower_3",
            log=bool(rng.random() < 0.8),
        )
        seen.add((status.mode, status.event, status.reason))
    reasons = {r for _, _, r in seen}
    assert reasons == {None, "no_message", "not_finite", "from_future", "duplicate", "out_of_order"}
    assert {("dead_reckoning", "comm_lost"), ("ok", "comm_restored")} <= {(m, e) for m, e, _ in seen}
    assert {level for level, _ in messages} == {logging.DEBUG, logging.INFO, logging.WARNING}


def test_link_twin_before_any_message_and_with_the_default_timeout(messages):
    state = outages.link_monitor_init(0.0)
    for k in range(1, 60):
        stamp = None if k < 55 else 0.1 * k
        state, status = _step_both(
            messages, outages.link_monitor_step, monitors.link_monitor_step, state, 0.1 * k, stamp
        )
        if k < 55:
            assert status.message_age == math.inf  # nothing heard yet
        assert (status.event == "comm_lost") == (k == 50) and (status.event == "comm_restored") == (k == 55)
    assert [level for level, _ in messages] == [logging.WARNING, logging.INFO]


# ------------------------------------------------------------------------------- hold


@pytest.mark.parametrize("shape, initial", [((), 0.0), ((2,), 0.0), ((2,), [1.0, -1.0]), ((3,), 3.0)])
@pytest.mark.parametrize("seed", range(3))
def test_hold_twin_equals_the_textbook(shape, initial, seed, messages):
    rng = np.random.default_rng(200 + seed)
    state = outages.hold_init(initial)
    dt = float(rng.choice(DTS))
    # no hold, a hold of exactly N steps, and one between two steps
    hold_time = float(rng.choice([0.0, 3 * dt, 3.5 * dt]))
    valid = _bursts(rng, N_STEPS, 0.1, 6)
    seen = set()
    for ok in valid.tolist():
        value = rng.normal(10.0, 2.0, shape) if shape else float(rng.normal(10.0, 2.0))
        if not ok and rng.random() < 0.5:
            value = value * float(rng.choice([math.nan, math.inf]))  # garbage, flagged invalid
        new, out = _step_both(
            messages, outages.hold_step, monitors.hold_step, state, value, ok, dt, hold_time
        )
        new_twin, out_twin = monitors.hold_step(state, value, ok, dt, hold_time)
        if shape:  # neither keeps or hands out the caller's array, nor one array twice
            for s, o in ((new, out), (new_twin, out_twin)):
                assert not np.shares_memory(s.last_valid, value)
                assert not np.shares_memory(o.value, s.last_valid)
        state = new
        seen.add((out.held, out.fault))
    assert seen == {(False, False), (True, False), (True, True)} or hold_time == 0.0
    assert not messages


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("n_hold", [1, 2, 7])
def test_hold_of_exactly_n_steps_faults_on_step_n(dt, n_hold, messages):
    state = outages.hold_init([1.0, 2.0])
    faults = []
    for _ in range(n_hold + 2):
        state, out = _step_both(
            messages,
            outages.hold_step,
            monitors.hold_step,
            state,
            np.array([np.nan, 2.0]),
            False,
            dt,
            n_hold * dt,
        )
        faults.append(out.fault)
    assert faults == [False] * (n_hold - 1) + [True] * 3


# ------------------------------------------------------------ the textbook's batch, row by row


def test_gps_batch_row_equals_the_call_on_that_row():
    rng = np.random.default_rng(300)
    B = 25
    state = outages.GpsMonitorState(rng.uniform(0.0, 2.0, B), rng.random(B) < 0.4, 2.0)
    rows = [outages.GpsMonitorState(float(a), bool(p), state.t) for a, p in zip(*state[:2], strict=True)]
    for k in range(60):
        t = 2.0 + 0.1 * (k + 1)
        flags = rng.random(B) < 0.6
        state, status = outages.gps_monitor_step(state, t, flags, 1.5, log=False)
        for i in range(B):
            rows[i], one = outages.gps_monitor_step(rows[i], t, bool(flags[i]), 1.5, log=False)
            _same(
                rows[i],
                outages.GpsMonitorState(float(state.t_last_valid[i]), bool(state.persistent[i]), state.t),
            )
            _same(
                one,
                outages.GpsStatus(
                    str(status.status[i]), str(status.event[i]) or None, float(status.time_since_fix[i])
                ),
            )


def test_link_batch_row_equals_the_call_on_that_row():
    """A NaN stamp in a batch is "no message": the row alone gets None."""
    rng = np.random.default_rng(301)
    B, dt = 20, 0.1
    state = outages.link_monitor_init(0.0)
    rows = [state] * B
    for k in range(80):
        t = dt * (k + 1)
        stamps = []
        for i in range(B):
            s = _stamp(rng, t, dt, rows[i].last_message_stamp) if rng.random() > 0.15 else None
            # inside a batch NaN is "no message", so a NaN reading of a row is left out here
            stamps.append(None if s is not None and math.isnan(s) else s)
        batch_stamps = np.array([math.nan if s is None else s for s in stamps])
        state, status = outages.link_monitor_step(state, t, batch_stamps, 1.0, log=False)
        for i in range(B):
            rows[i], one = outages.link_monitor_step(rows[i], t, stamps[i], 1.0, log=False)
            _same(
                rows[i],
                outages.LinkMonitorState(
                    float(state.t_last_message[i]),
                    float(state.last_message_stamp[i]),
                    bool(state.dead_reckoning[i]),
                    state.t,
                ),
            )
            _same(
                one,
                outages.LinkStatus(
                    str(status.mode[i]),
                    bool(status.accepted[i]),
                    str(status.event[i]) or None,
                    str(status.reason[i]) or None,
                    float(status.time_since_message[i]),
                    float(status.message_age[i]),
                ),
            )


def test_hold_batch_row_equals_the_call_on_that_row():
    rng = np.random.default_rng(302)
    B, dt, hold_time = 20, 0.1, 0.3
    state = outages.hold_init(np.zeros((B, 2)))._replace(time_invalid=np.zeros(B))
    rows = [outages.hold_init(np.zeros(2)) for _ in range(B)]
    for _ in range(80):
        valid = rng.random(B) < 0.6
        z = np.where(valid[:, None], rng.normal(5.0, 1.0, (B, 2)), np.nan)
        state, out = outages.hold_step(state, z, valid, dt, hold_time)
        for i in range(B):
            rows[i], one = outages.hold_step(rows[i], z[i], bool(valid[i]), dt, hold_time)
            _same(rows[i], outages.HoldState(state.last_valid[i], float(state.time_invalid[i])))
            _same(one, outages.HoldOutput(out.value[i], bool(out.held[i]), bool(out.fault[i])))


def test_batch_logs_one_message_per_row_event(messages):
    """The rows of a batch log what each row alone logs (order: ignored, lost, restored)."""
    stamps = np.array([np.nan, 0.5, np.inf, 9.0, 0.9])
    state = outages.LinkMonitorState(
        np.zeros(5),
        np.array([-math.inf, 0.5, 0.2, 0.2, 0.2]),
        np.array([False, False, False, False, True]),
        0.0,
    )
    outages.link_monitor_step(state, 1.0, stamps, 1.0, robot="f")
    batch = sorted(messages)
    del messages[:]
    for i in range(5):
        one = outages.LinkMonitorState(
            0.0, float(state.last_message_stamp[i]), bool(state.dead_reckoning[i]), 0.0
        )
        outages.link_monitor_step(one, 1.0, None if np.isnan(stamps[i]) else float(stamps[i]), 1.0, robot="f")
    assert batch == sorted(messages) and len(batch) == 8
