"""The engine's float controller and pose low-pass equal the textbook's (lfteach._engine.control).

:mod:`lfteach._engine.control` repeats :func:`lfteach.pid.pid_step`,
:func:`lfteach.pid.distance_keeping_step` and :func:`lfteach.lowpass.lowpass_pose_step`
on Python floats for one robot. Each is run here beside its textbook function on
seeded random inputs, missing readings (NaN, +/-inf), holds that end exactly on a
step, saturation and conditional integration, and headings across +/-pi: the same
numbers (NaN where NaN) and the same Python types.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfteach import lowpass, pid
from lfteach._engine import control
from lfteach.angles import wrap_angle

MISSING = (math.nan, math.inf, -math.inf)


def _same(a, b) -> bool:
    """Equal values of the same type, NaN equal to NaN."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


def assert_same(twin, book, where=""):
    """Two NamedTuples (a PIDState or PIDTerms) field by field."""
    for name, a, b in zip(book._fields, twin, book, strict=True):
        assert _same(a, b), f"{type(book).__name__}.{name} {where}: engine {a!r}, textbook {b!r}"


def assert_same_step(twin, book, where=""):
    """Two ``(state, terms)`` results."""
    assert_same(twin[0], book[0], where)
    assert_same(twin[1], book[1], where)


def _random_config(rng) -> pid.PIDConfig:
    lo = float(rng.choice([-math.inf, -1.0, 0.0]))
    hi = float(rng.choice([math.inf, 0.5, 2.0]))
    return pid.PIDConfig(
        kp=float(rng.uniform(0.0, 3.0)),
        ki=float(rng.choice([0.0, rng.uniform(0.0, 5.0)])),
        kd=float(rng.choice([0.0, rng.uniform(0.0, 1.0)])),
        integral_limit=float(rng.choice([math.inf, rng.uniform(0.05, 1.0)])),
        output_min=lo,
        output_max=hi,
        hold_time=float(rng.choice([0.0, 0.3, rng.uniform(0.0, 1.0)])),
        stop_output=0.0,
    )


def _reading(rng, scale=5.0) -> float:
    u = rng.random()
    if u < 0.2:
        return float(rng.choice(MISSING))
    return float(rng.normal(scale=scale))


@pytest.mark.parametrize("seed", range(6))
def test_pid_step_twin_equals_the_textbook(seed):
    rng = np.random.default_rng(seed)
    for _ in range(8):
        cfg = _random_config(rng)
        book = twin = pid.pid_init(cfg, integral=float(rng.normal(scale=0.5)))
        for k in range(150):
            r, y, ff = float(rng.normal(scale=5.0)), _reading(rng), float(rng.normal())
            dt = float(rng.choice([0.1, rng.uniform(0.01, 0.3)]))
            # from the same state (the textbook's) ...
            book_step = pid.pid_step(cfg, book, r, y, dt, ff)
            assert_same_step(control.pid_step(cfg, book, r, y, dt, ff), book_step, f"step {k}")
            # ... and each along its own run
            book = book_step[0]
            twin, _ = control.pid_step(cfg, twin, r, y, dt, ff)
            assert_same(twin, book, f"run, step {k}")


@pytest.mark.parametrize("seed", range(4))
def test_distance_keeping_twin_equals_the_textbook(seed):
    rng = np.random.default_rng(100 + seed)
    cfg = pid.distance_keeping_config(v_max=float(rng.uniform(1.0, 3.0)))
    book = twin = pid.pid_init(cfg)
    for k in range(400):
        d_act = abs(_reading(rng, scale=3.0)) if rng.random() > 0.05 else 0.0
        v_l, d_des = float(rng.uniform(0.0, 2.0)), float(rng.choice([2.0, rng.uniform(0.5, 4.0)]))
        book_step = pid.distance_keeping_step(cfg, book, d_des, d_act, v_l, 0.1)
        twin_step = control.distance_keeping_step(cfg, book, d_des, d_act, v_l, 0.1)
        assert_same_step(twin_step, book_step, f"step {k}")
        book = book_step[0]
        twin, _ = control.distance_keeping_step(cfg, twin, d_des, d_act, v_l, 0.1)
        assert_same(twin, book, f"run, step {k}")


@pytest.mark.parametrize(("n", "dt"), [(1, 0.1), (3, 0.1), (5, 0.1), (7, 0.1), (6, 0.05), (10, 1 / 3)])
@pytest.mark.parametrize("step", [pid.pid_step, control.pid_step], ids=["textbook", "engine"])
def test_a_hold_of_n_steps_lasts_exactly_n_steps(n, dt, step):
    # n additions of dt may round above n * dt (0.1 + 0.1 + 0.1 > 0.3): the slack keeps the n-th step held
    cfg = pid.PIDConfig(kp=1.0, output_min=-5.0, output_max=5.0, hold_time=n * dt, stop_output=0.0)
    state, terms = step(cfg, pid.pid_init(cfg), 1.0, 0.0, dt, 0.0)
    u = terms.u
    kinds = []
    for _ in range(n + 3):
        state, terms = step(cfg, state, 1.0, math.nan, dt, 0.0)
        kinds.append("held" if terms.held else "stopped" if terms.stopped else "?")
        assert terms.u == (u if terms.held else cfg.stop_output)
    assert kinds == ["held"] * n + ["stopped"] * 3


@pytest.mark.parametrize("step", [pid.pid_step, control.pid_step], ids=["textbook", "engine"])
def test_zero_hold_time_stops_on_the_first_missing_reading(step):
    cfg = pid.PIDConfig(kp=1.0, hold_time=0.0, output_min=-1.0, output_max=1.0, stop_output=0.25)
    state, _ = step(cfg, pid.pid_init(cfg), 1.0, 0.0, 0.1, 0.0)
    _, terms = step(cfg, state, 1.0, math.inf, 0.1, 0.0)
    assert terms.stopped and not terms.held and terms.u == 0.25


def test_edges_of_the_law_agree():
    """First reading (no derivative), an output exactly on its bound, winding up and unwinding."""
    cases = [
        # (config, state, setpoint, measurement, dt, feedforward)
        (pid.PIDConfig(kp=1.0, kd=2.0), pid.PIDState(0.0, math.nan, 0.0, 0.0), 1.0, 0.25, 0.1, 0.0),
        (
            pid.PIDConfig(kp=1.0, output_min=0.0, output_max=1.0),
            pid.PIDState(0.0, 0.0, 0.0, 0.0),
            1.0,
            0.0,
            0.1,
            0.0,
        ),  # v == output_max: not saturated
        (
            pid.PIDConfig(kp=1.0, ki=1.0, output_min=0.0, output_max=1.0),
            pid.PIDState(0.2, 0.0, 1.0, 0.0),
            2.0,
            0.0,
            0.1,
            0.5,
        ),  # winding into saturation: I frozen
        (
            pid.PIDConfig(kp=0.0, ki=1.0, output_min=-1.0, output_max=1.0),
            pid.PIDState(0.9, 1.0, 1.0, 0.0),
            0.0,
            1.0,
            0.1,
            0.5,
        ),  # saturated, error pulls back: integrates
        (
            pid.PIDConfig(kp=1.0, ki=3.0, integral_limit=0.1),
            pid.PIDState(0.09, 0.5, 0.0, 0.0),
            1.0,
            0.0,
            0.1,
            0.0,
        ),  # the clamp of the integral
        (pid.PIDConfig(kd=1.0, hold_time=1.0), pid.PIDState(0.0, 1.0, 0.3, 0.3), 0.0, 1.4, 0.1, 0.0),
        (
            pid.PIDConfig(kp=1.0, output_min=-1.0, output_max=1.0),
            pid.PIDState(0.0, 0.0, 0.0, 0.0),
            -5.0,
            0.0,
            0.1,
            0.0,
        ),  # saturated low
    ]
    for k, (cfg, state, r, y, dt, ff) in enumerate(cases):
        assert_same_step(
            control.pid_step(cfg, state, r, y, dt, ff), pid.pid_step(cfg, state, r, y, dt, ff), f"case {k}"
        )
    # and what they agree on is the law: no derivative on the first reading, a bound reached is no saturation
    _, first = control.pid_step(*cases[0])
    _, on_bound = control.pid_step(*cases[1])
    assert first.d == 0.0 and on_bound.u == 1.0 and not on_bound.saturated


def test_the_engine_leaves_its_input_state_alone():
    cfg = pid.distance_keeping_config()
    state = pid.PIDState(0.1, -2.5, 1.2, 0.0)
    a = control.distance_keeping_step(cfg, state, 2.0, 2.7, 1.0, 0.1)
    b = control.distance_keeping_step(cfg, state, 2.0, math.nan, 1.0, 0.1)
    assert state == pid.PIDState(0.1, -2.5, 1.2, 0.0)
    assert a[0] != b[0]


# ------------------------------------------------------------------ the pose low-pass


def test_lowpass_pose_twin_equals_the_textbook(rng, poses):
    raw = poses + rng.normal(0.0, [0.3, 0.3, 0.5], poses.shape)
    raw[::25, 2] += 4 * np.pi  # an unwrapped heading
    raw[::31, 2] = -raw[::31, 2]  # headings across the cut
    raw[3, 0], raw[7, 2], raw[11, 1], raw[13, 2] = np.nan, np.inf, -np.inf, np.nan
    prevs = poses.copy()
    prevs[17, 2] = np.nan
    alphas = rng.uniform(0.01, 1.0, len(poses))
    alphas[::10] = 1.0
    for prev, new, alpha in zip(prevs, raw, alphas, strict=True):
        alpha = float(alpha)
        book = lowpass.lowpass_pose_step(prev, new, alpha)
        for a, b in ((prev, new), (tuple(prev.tolist()), tuple(new.tolist())), (prev.tolist(), new.tolist())):
            twin = control.lowpass_pose_step(a, b, alpha)
            assert type(twin) is np.ndarray and twin.shape == (3,) and twin.dtype == np.float64
            np.testing.assert_array_equal(twin, book)  # bit for bit, NaN where NaN
        assert not np.isfinite(book[2]) or -np.pi <= book[2] < np.pi


def test_lowpass_pose_twin_on_the_cut():
    # both sides of +/-pi, alpha = 1 (the raw heading, wrapped) and a heading of exactly pi
    cases = [
        ((0.0, 0.0, 3.1), (1.0, 1.0, -3.1), 0.5),
        ((0.0, 0.0, -math.pi), (0.0, 0.0, math.pi), 1.0),
        ((2.0, -1.0, 0.0), (2.0, -1.0, 7.0), 1.0),
        ((0.0, 0.0, 3.0), (0.0, 0.0, -3.0), 0.25),
        ((0.0, 0.0, 1e-300), (0.0, 0.0, -1e-300), 0.5),
    ]
    for prev, new, alpha in cases:
        np.testing.assert_array_equal(
            control.lowpass_pose_step(prev, new, alpha), lowpass.lowpass_pose_step(prev, new, alpha)
        )
    # 3.1 and -3.1 rad both point (nearly) west: halfway between them is due west, not east
    out = control.lowpass_pose_step((0.0, 0.0, 3.1), (1.0, 1.0, -3.1), 0.5)
    assert abs(wrap_angle(out[2] - math.pi)) < 1e-12 and -math.pi <= out[2] < math.pi


def test_safe_speed_twin_equals_the_textbook(rng):
    """The braking rule on floats against the textbook, NaN gaps and the safe distance itself included."""
    from lfteach.pid import safe_speed

    gaps = np.concatenate([rng.uniform(0.0, 5.0, 300), [1.5, 1.5 + 1e-12, 1.5 - 1e-12, 0.0, np.nan, np.inf]])
    vs = np.concatenate([rng.uniform(0.0, 2.0, 300), [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]])
    batch = safe_speed(vs, gaps, 1.5, 0.7)
    for v, gap, b in zip(vs.tolist(), gaps.tolist(), batch.tolist(), strict=True):
        one, twin = safe_speed(v, gap, 1.5, 0.7), control.safe_speed(v, gap, 1.5, 0.7)
        assert type(one) is float and type(twin) is float
        assert one == twin == b, (v, gap)
        if math.isfinite(gap):
            assert one <= max(0.0, (gap - 1.5) / 0.7) + 1e-15 and one <= v
        else:
            assert one == v


def test_safe_speed_never_lets_a_follower_into_the_safe_distance():
    """A follower at 1.5 m/s behind a robot that stops and goes: the gap stays above the safe distance."""
    from lfteach.pid import safe_speed

    dt, safe, gap, worst = 0.1, 1.5, 3.0, 3.0
    for k in range(600):
        v_ahead = 1.0 if (k // 100) % 2 else 0.0            # stop and go every 10 s
        v = safe_speed(1.5, gap, safe)                       # a controller that always asks for 1.5 m/s
        gap += (v_ahead - v) * dt
        worst = min(worst, gap)
    assert safe < worst < safe + 0.05                        # close to it, never across
    assert gap > safe                                        # and it drove on each time
