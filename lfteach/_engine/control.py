"""The PID controller and the pose low-pass of one robot, on Python floats (:mod:`lfteach.pid`, ``lowpass``).

:func:`lfteach.pid.pid_step`, :func:`lfteach.pid.distance_keeping_step` and
:func:`lfteach.lowpass.lowpass_pose_step` are written once, with numpy, for one
controller or a batch of them. For one robot every value is a single number, and
numpy's fixed cost per call (a few dozen calls a step, a microsecond each) is
most of the time a single run spends in them. The functions here have the same
names, signatures and return types and do the same arithmetic, line for line, on
Python floats; ``tests/test_engine_control.py`` holds each equal to its textbook
function (NaN and inf readings, a hold of exactly ``N`` steps, the conditional
integration, headings across +/-pi). Nothing new is taught here.

They skip the textbook's input checks: the system hands them validated numbers
(a finite ``dt > 0``, finite setpoints and feedforward, Python floats).
"""

from __future__ import annotations

import math

import numpy as np

from lfteach._engine.floats import wrap_angle
from lfteach.pid import HOLD_SLACK, PIDConfig, PIDState, PIDTerms

__all__ = ["distance_keeping_step", "lowpass_pose_step", "pid_step"]


def pid_step(
    config: PIDConfig,
    state: PIDState,
    setpoint: float,
    measurement: float,
    dt: float,
    feedforward: float = 0.0,
) -> tuple[PIDState, PIDTerms]:
    """:func:`lfteach.pid.pid_step` for one controller, on floats (no input checks)."""
    lo, hi = config.output_min, config.output_max
    y = measurement
    if not math.isfinite(y):
        # No measurement: hold the last command for hold_time, then stop.
        t = state.time_since_valid + dt
        held = t <= config.hold_time + HOLD_SLACK * dt
        u = state.last_output if held else config.stop_output
        nan = math.nan
        return (
            state._replace(last_output=u, time_since_valid=t),
            PIDTerms(u, nan, nan, nan, feedforward, nan, False, held, not held),
        )
    # Eq. (23): the error
    e = setpoint - y
    p = config.kp * e
    # derivative on the measurement: de/dt = -dy/dt while the setpoint is constant
    y_prev = state.previous_measurement
    d = 0.0 if math.isnan(y_prev) else -config.kd * (y - y_prev) / (state.time_since_valid + dt)
    # integral, clamped to +/- integral_limit
    lim = config.integral_limit
    i = min(max(state.integral + config.ki * e * dt, -lim), lim)
    v = feedforward + p + i + d
    # conditional integration: do not wind further into a saturated output
    if (v > hi and e > 0.0) or (v < lo and e < 0.0):
        i = state.integral
        v = feedforward + p + i + d
    u = min(max(v, lo), hi)
    return (
        PIDState(integral=i, previous_measurement=y, last_output=u, time_since_valid=0.0),
        PIDTerms(u, p, i, d, feedforward, e, u != v, False, False),
    )


def distance_keeping_step(
    config: PIDConfig,
    state: PIDState,
    d_desired: float,
    d_actual: float,
    v_leader: float,
    dt: float,
) -> tuple[PIDState, PIDTerms]:
    """:func:`lfteach.pid.distance_keeping_step` for one follower, on floats (no input checks)."""
    return pid_step(config, state, -d_desired, -d_actual, dt, v_leader)


def safe_speed(v, gap, safe_distance: float, safety_time: float = 1.0):
    """:func:`lfteach.pid.safe_speed` for one follower, on Python floats (NaN gap: ``v`` unchanged)."""
    v_max = max((gap - safe_distance) / safety_time, 0.0)
    return v_max if v_max < v else v


def lowpass_pose_step(previous_pose, pose, alpha) -> np.ndarray:
    """:func:`lfteach.lowpass.lowpass_pose_step` for one pose of three floats and one float ``alpha``."""
    (x0, y0, th0), (x1, y1, th1) = previous_pose, pose
    b = 1.0 - alpha
    theta = wrap_angle(th0 + alpha * wrap_angle(th1 - th0))
    return np.array([alpha * x1 + b * x0, alpha * y1 + b * y0, theta])
