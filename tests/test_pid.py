"""Tests for lfteach.pid: the corrected distance-keeping sign, anti-windup, hold, bounds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lfteach.pid import (
    PIDConfig,
    PIDState,
    distance_keeping_config,
    distance_keeping_step,
    pid_init,
    pid_step,
)

DT = 0.1
V_LEADER = 1.0
D_DESIRED = 2.0


def closed_loop(controller, d0, *, steps=600, v_leader=V_LEADER, dt=DT):
    """1-D leader-follower: the leader drives at v_leader, the follower at its command.

    ``controller(d_actual) -> u`` is called once per step; returns the distances.
    """
    s_leader, s_follower = d0, 0.0
    ds = np.empty(steps)
    for k in range(steps):
        ds[k] = s_leader - s_follower
        u = controller(ds[k])
        s_leader += v_leader * dt
        s_follower += u * dt
    return ds


def library_controller(config, *, feedforward=True):
    state = pid_init(config)

    def controller(d):
        nonlocal state
        state, terms = distance_keeping_step(
            config, state, D_DESIRED, d, V_LEADER if feedforward else 0.0, DT
        )
        return terms.u

    return controller


# --- erratum 7: the sign -----------------------------------------------------------------


@pytest.mark.parametrize("d0", [3.0, 6.0, 20.0])
def test_too_far_follower_closes_the_gap(d0):
    ds = closed_loop(library_controller(distance_keeping_config()), d0, steps=1000)
    assert ds[1] < ds[0]  # it speeds up at once
    assert abs(ds[-1] - D_DESIRED) < 1e-3
    assert ds.min() > 0.5 * D_DESIRED  # and never comes dangerously close


@pytest.mark.parametrize("d0", [1.0, 0.3])
def test_too_close_follower_opens_the_gap(d0):
    ds = closed_loop(library_controller(distance_keeping_config()), d0)
    assert ds[1] > ds[0]
    assert abs(ds[-1] - D_DESIRED) < 1e-3
    assert ds.min() > 0.0


def test_paper_printed_sign_diverges():
    kp, v_max = 1.0, 2.0

    def printed(d):
        e = D_DESIRED - d  # Eq. (24) as printed
        return min(max(V_LEADER + kp * e, 0.0), v_max)  # Eq. (25), P only

    too_far = closed_loop(printed, 3.0, steps=300)
    assert (np.diff(too_far) > 0).all()  # it falls further behind every step
    assert too_far[-1] > 20.0
    too_close = closed_loop(printed, 1.5, steps=300)
    assert too_close.min() <= 0.0  # it drives into its predecessor


def test_error_sign_convention():
    cfg = distance_keeping_config()
    _, far = distance_keeping_step(cfg, pid_init(cfg), D_DESIRED, 2.5, V_LEADER, DT)
    _, close = distance_keeping_step(cfg, pid_init(cfg), D_DESIRED, 1.5, V_LEADER, DT)
    assert far.error == pytest.approx(0.5) and far.u > V_LEADER
    assert close.error == pytest.approx(-0.5) and close.u < V_LEADER


def test_feedforward_removes_the_steady_state_error_of_p_only():
    kp = 1.0
    cfg = PIDConfig(kp=kp, output_min=0.0, output_max=3.0)
    with_ff = closed_loop(library_controller(cfg, feedforward=True), 4.0)
    without = closed_loop(library_controller(cfg, feedforward=False), 4.0)
    assert abs(with_ff[-1] - D_DESIRED) < 1e-6
    # P only must lag by v_leader / kp to drive at the leader's speed at all
    assert without[-1] - D_DESIRED == pytest.approx(V_LEADER / kp, rel=1e-4)


def test_integral_removes_a_biased_feedforward():
    cfg = distance_keeping_config()
    state = pid_init(cfg)

    def biased(d):  # the follower believes the leader drives at 0.8 m/s
        nonlocal state
        state, terms = distance_keeping_step(cfg, state, D_DESIRED, d, 0.8, DT)
        return terms.u

    ds = closed_loop(biased, 3.0, steps=1500)
    assert abs(ds[-1] - D_DESIRED) < 1e-3
    assert state.integral == pytest.approx(0.2, abs=1e-3)


# --- anti-windup -----------------------------------------------------------------------------


def test_anti_windup_bounds_the_overshoot_after_a_long_saturation():
    cfg = dataclasses.replace(distance_keeping_config(v_max=2.0), ki=0.2, integral_limit=1.0)
    d0 = 22.0  # 20 m behind: about 20 s at full speed

    def no_anti_windup():
        integral = 0.0

        def controller(d):
            nonlocal integral
            e = d - D_DESIRED
            integral += cfg.ki * e * DT  # always integrates, never clamped
            return min(max(V_LEADER + cfg.kp * e + integral, cfg.output_min), cfg.output_max)

        return controller

    ours = closed_loop(library_controller(cfg), d0, steps=1200)
    ref = closed_loop(no_anti_windup(), d0, steps=1200)
    assert (np.abs(ours[:100] - ours[0] + np.arange(100) * DT) < 1e-9).all()  # saturated
    overshoot = D_DESIRED - ours.min()
    overshoot_ref = D_DESIRED - ref.min()
    assert overshoot < 0.3  # bounded: like a 1 m step, not like a 20 m one
    assert overshoot_ref > 10 * overshoot
    assert abs(ours[-1] - D_DESIRED) < 1e-3


def test_integral_is_clamped_and_frozen_while_saturated():
    cfg = PIDConfig(kp=1.0, ki=5.0, integral_limit=0.3, output_min=-1.0, output_max=1.0)
    state = pid_init(cfg)
    # a large positive error: the output saturates high and the integral must not grow
    for _ in range(50):
        state, terms = pid_step(cfg, state, 10.0, 0.0, DT)
        assert terms.saturated and terms.u == 1.0
        assert abs(state.integral) <= cfg.integral_limit
    assert state.integral == 0.0  # conditional integration: not one step of windup
    # unsaturated, a small error integrates up to the clamp and stops there
    for _ in range(50):
        state, terms = pid_step(cfg, state, 0.05, 0.0, DT)
        assert not terms.saturated
    assert state.integral == pytest.approx(cfg.integral_limit)


def test_integral_unwinds_when_the_error_pushes_out_of_saturation():
    cfg = PIDConfig(kp=0.0, ki=1.0, output_min=-1.0, output_max=1.0)
    state = pid_init(cfg, integral=0.9)
    # saturated high but the error is negative: integrating is allowed (it unwinds)
    state, terms = pid_step(cfg, state, 0.0, 1.0, DT, feedforward=0.5)
    assert terms.saturated and state.integral == pytest.approx(0.8)


# --- derivative on the measurement -------------------------------------------------------------


def test_no_derivative_kick_on_a_setpoint_step():
    cfg = PIDConfig(kp=1.0, ki=0.0, kd=2.0)
    state = pid_init(cfg)
    state, _ = pid_step(cfg, state, 0.0, 0.5, DT)
    state, _ = pid_step(cfg, state, 0.0, 0.5, DT)
    state, terms = pid_step(cfg, state, 5.0, 0.5, DT)  # the setpoint jumps by 5
    assert terms.d == 0.0
    assert terms.p == pytest.approx(4.5)
    assert terms.u == pytest.approx(4.5)  # a d(e)/dt controller would add kd * 5 / dt = 100


def test_derivative_is_minus_kd_times_the_measurement_rate():
    kd = 0.7
    cfg = PIDConfig(kp=0.0, ki=0.0, kd=kd)
    rng = np.random.default_rng(11)
    ys = rng.normal(size=20)
    state = pid_init(cfg)
    state, terms = pid_step(cfg, state, 0.0, ys[0], DT)
    assert terms.d == 0.0  # no previous measurement on the first step
    for k in range(1, len(ys)):
        state, terms = pid_step(cfg, state, rng.normal(), ys[k], DT)
        assert terms.d == pytest.approx(-kd * (ys[k] - ys[k - 1]) / DT, rel=1e-12)


def test_derivative_after_a_gap_uses_the_elapsed_time():
    cfg = PIDConfig(kp=0.0, kd=1.0, hold_time=1.0)
    state, _ = pid_step(cfg, pid_init(cfg), 0.0, 1.0, DT)
    for _ in range(3):
        state, _ = pid_step(cfg, state, 0.0, math.nan, DT)
    state, terms = pid_step(cfg, state, 0.0, 1.4, DT)
    assert terms.d == pytest.approx(-0.4 / (4 * DT))


# --- missing measurements ------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_missing_measurement_holds_then_stops(bad):
    cfg = dataclasses.replace(distance_keeping_config(), hold_time=0.5)
    state = pid_init(cfg)
    for _ in range(30):  # drive normally, 1 m too far: a command above the leader's speed
        state, terms = distance_keeping_step(cfg, state, D_DESIRED, 3.0, V_LEADER, DT)
    last_u = terms.u
    assert last_u > 0.0
    held = 0
    for k in range(1, 31):
        state, terms = distance_keeping_step(cfg, state, D_DESIRED, bad, V_LEADER, DT)
        if terms.held:
            assert terms.u == last_u and not terms.stopped
            assert held == k - 1  # holding only happens before stopping
            held += 1
        else:
            assert terms.stopped and terms.u == cfg.stop_output
        assert all(math.isfinite(x) for x in (state.integral, state.last_output))
        assert math.isnan(terms.error) and math.isnan(terms.p)
    assert abs(held * DT - cfg.hold_time) <= DT + 1e-12
    # a valid measurement brings the controller back at once
    state, terms = distance_keeping_step(cfg, state, D_DESIRED, 3.0, V_LEADER, DT)
    assert not terms.held and not terms.stopped and terms.u > V_LEADER


def test_zero_hold_time_stops_at_once():
    cfg = PIDConfig(kp=1.0, hold_time=0.0, stop_output=0.0)
    state, _ = pid_step(cfg, pid_init(cfg), 1.0, 0.0, DT)
    _, terms = pid_step(cfg, state, 1.0, math.nan, DT)
    assert terms.stopped and terms.u == 0.0


# --- bounds, purity, validation --------------------------------------------------------------


def test_output_always_within_bounds():
    rng = np.random.default_rng(12)
    cfg = PIDConfig(
        kp=3.0, ki=2.0, kd=0.5, integral_limit=1.0, output_min=-0.5, output_max=1.5, hold_time=0.3
    )
    state = pid_init(cfg)
    for _ in range(2000):
        y = rng.normal(scale=5.0) if rng.random() > 0.1 else math.nan
        state, terms = pid_step(
            cfg, state, rng.normal(scale=5.0), y, rng.uniform(0.01, 0.2), rng.normal()
        )
        assert cfg.output_min <= terms.u <= cfg.output_max
        if not (terms.held or terms.stopped):
            assert terms.saturated == (terms.u != terms.feedforward + terms.p + terms.i + terms.d)
        assert math.isfinite(state.integral) and abs(state.integral) <= cfg.integral_limit
        assert math.isfinite(state.last_output) and math.isfinite(state.time_since_valid)


def test_same_inputs_same_outputs():
    cfg = distance_keeping_config()
    state = PIDState(integral=0.1, previous_measurement=-2.5, last_output=1.2, time_since_valid=0.0)
    a = distance_keeping_step(cfg, state, 2.0, 2.7, 1.0, DT)
    b = distance_keeping_step(cfg, state, 2.0, 2.7, 1.0, DT)
    assert a == b
    assert state == PIDState(0.1, -2.5, 1.2, 0.0)  # the input state is untouched


def test_scalar_outputs_are_python_floats():
    cfg = distance_keeping_config()
    state, terms = distance_keeping_step(cfg, pid_init(cfg), 2.0, 2.5, 1.0, DT)
    assert all(type(x) is float for x in (*state, terms.u, terms.p, terms.i, terms.d))
    assert type(terms.saturated) is bool


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf, None])
def test_bad_dt_is_rejected(dt):
    cfg = distance_keeping_config()
    with pytest.raises(ValueError, match=r"^dt"):
        pid_step(cfg, pid_init(cfg), 1.0, 0.0, dt)
    with pytest.raises(ValueError, match=r"^dt"):
        distance_keeping_step(cfg, pid_init(cfg), 2.0, 2.5, 1.0, dt)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("kp", -1.0),
        ("ki", math.nan),
        ("kd", -0.1),
        ("kp", math.inf),
        ("integral_limit", 0.0),
        ("integral_limit", -1.0),
        ("integral_limit", -math.inf),
        ("integral_limit", math.nan),
        ("output_min", math.inf),
        ("output_min", math.nan),
        ("output_max", -math.inf),
        ("output_min", 5.0),  # not below output_max = 2
        ("hold_time", -0.5),
        ("hold_time", math.inf),
        ("stop_output", 3.0),  # outside [0, 2]
        ("stop_output", math.nan),
    ],
)
def test_bad_config_fields_are_rejected(field, value):
    with pytest.raises(ValueError, match=rf"^{field}"):
        PIDConfig(**{"output_min": 0.0, "output_max": 2.0, field: value})


def test_bad_inputs_are_rejected():
    cfg = distance_keeping_config()
    s = pid_init(cfg)
    with pytest.raises(ValueError, match=r"^setpoint"):
        pid_step(cfg, s, math.nan, 0.0, DT)
    with pytest.raises(ValueError, match=r"^feedforward"):
        pid_step(cfg, s, 0.0, 0.0, DT, feedforward=math.inf)
    with pytest.raises(ValueError, match=r"^measurement"):
        pid_step(cfg, s, 0.0, "far", DT)
    with pytest.raises(ValueError, match=r"^d_desired"):
        distance_keeping_step(cfg, s, 0.0, 2.0, 1.0, DT)
    with pytest.raises(ValueError, match=r"^d_actual"):
        distance_keeping_step(cfg, s, 2.0, -1.0, 1.0, DT)
    with pytest.raises(ValueError, match=r"^v_leader"):
        distance_keeping_step(cfg, s, 2.0, 2.0, math.nan, DT)
    with pytest.raises(ValueError, match=r"^integral"):
        pid_init(cfg, integral=math.nan)
    with pytest.raises(ValueError, match=r"^v_max"):
        distance_keeping_config(v_max=0.0)


def test_defaults():
    cfg = PIDConfig()
    assert (cfg.integral_limit, cfg.output_min, cfg.output_max) == (math.inf, -math.inf, math.inf)
    assert cfg.hold_time == 0.5 and cfg.stop_output == 0.0
    state = pid_init(cfg)
    assert math.isnan(state.previous_measurement) and state.last_output == 0.0
    dk = distance_keeping_config()
    assert (dk.output_min, dk.output_max) == (0.0, 2.0)


# ------------------------------------------------------------------ batch


@pytest.mark.parametrize("distance", [False, True])
def test_batch_equals_one_controller_per_row(distance):
    # every branch: first step, derivative after a gap, hold, stop, clamp, conditional integration
    from lfteach.pid import distance_keeping_step

    rng = np.random.default_rng(11)
    B, n, dt = 25, 80, 0.1
    cfg = PIDConfig(kp=1.5, ki=0.8, kd=0.2, integral_limit=0.6, output_min=0.0, output_max=2.0,
                    hold_time=0.3)
    meas = rng.uniform(0.0, 6.0, (n, B))
    meas[rng.random((n, B)) < 0.15] = np.nan
    meas[20:30, ::4] = np.inf          # long gaps: held, then stopped
    ff = rng.uniform(0.0, 1.5, (n, B))
    singles = [pid_init(cfg, integral=0.1 * b % 0.5) for b in range(B)]
    batch = PIDState(*(np.array([getattr(s, f) for s in singles]) for f in PIDState._fields))
    for k in range(n):
        if distance:
            batch, terms = distance_keeping_step(cfg, batch, 3.0, meas[k], ff[k], dt)
        else:
            batch, terms = pid_step(cfg, batch, 3.0, meas[k], dt, feedforward=ff[k])
        for b in range(B):
            if distance:
                singles[b], one = distance_keeping_step(cfg, singles[b], 3.0, float(meas[k, b]),
                                                        float(ff[k, b]), dt)
            else:
                singles[b], one = pid_step(cfg, singles[b], 3.0, float(meas[k, b]), dt,
                                           feedforward=float(ff[k, b]))
            for name, value in one._asdict().items():
                np.testing.assert_equal(getattr(terms, name)[b], value, err_msg=f"{name} step {k}")
            for name, value in singles[b]._asdict().items():
                np.testing.assert_equal(getattr(batch, name)[b], value, err_msg=f"state {name} step {k}")
    assert terms.u.shape == (B,)


def test_batch_refuses_bad_input_naming_the_field():
    from lfteach.pid import distance_keeping_config, distance_keeping_step

    cfg = distance_keeping_config()
    with pytest.raises(ValueError, match="d_actual"):
        distance_keeping_step(cfg, pid_init(cfg), 3.0, np.array([1.0, -1.0]), np.zeros(2), 0.1)
    with pytest.raises(ValueError, match="v_leader"):
        distance_keeping_step(cfg, pid_init(cfg), 3.0, np.array([1.0, 2.0]), np.array([0.0, np.nan]), 0.1)
    with pytest.raises(ValueError, match="feedforward"):
        pid_step(cfg, pid_init(cfg), 1.0, np.array([1.0]), 0.1, feedforward=np.array([np.inf]))


def test_a_ragged_measurement_is_refused_by_name():
    cfg = distance_keeping_config()
    with pytest.raises(ValueError, match=r"^d_actual must be a number or an array of numbers"):
        distance_keeping_step(cfg, pid_init(cfg), 3.0, [1.0, [2.0, 3.0]], 1.0, 0.1)
