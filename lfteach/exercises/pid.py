"""Checks for the exercises of notebook 08 (PID distance keeping, Eqs. 23-25).

The references are the library's controller (:mod:`lfteach.pid`); the checks name
the paper's sign (erratum 7), a missing feedforward and a one-sided clamp.

Examples
--------
>>> def printed_sign(d_desired, d_actual, v_leader, kp):
...     return v_leader + kp * (d_desired - d_actual)
>>> print(check_follower_speed(printed_sign).message)     # doctest: +ELLIPSIS
for (2, 3, 1, 0.8) expected 1.8, got 0.2.
This is the sign printed in Eq. (24)...: a follower that is too far ... slows down, ...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach.exercises import Feedback, attempted, check_function, check_value, incorrect
from lfteach.pid import PIDConfig, PIDState, distance_keeping_step, pid_init, pid_step

__all__ = ["check_follower_speed", "check_integral_clamp", "check_standing_error"]


def _close(a, b) -> bool:
    try:
        return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=1e-9))
    except (TypeError, ValueError):
        return False


def _follower_speed_reference(d_desired, d_actual, v_leader, kp):
    """``u`` of :func:`lfteach.pid.distance_keeping_step` for a P controller with feedforward."""
    cfg = PIDConfig(kp=kp)
    _, terms = distance_keeping_step(cfg, pid_init(cfg), d_desired, d_actual, v_leader, 0.1)
    return terms.u


# Too far first (the sign shows), then too close, at the distance, and a leader at rest.
_SPEED_CASES = [
    (2.0, 3.0, 1.0, 0.8),
    (2.0, 1.5, 1.0, 1.0),
    (3.0, 3.0, 0.8, 1.2),
    (3.0, 5.0, 0.0, 0.4),
]


def _diagnose_speed(got, expected, args):
    d_des, d_act, v_l, kp = args
    if _close(got, v_l + kp * (d_des - d_act)):
        return ("This is the sign printed in Eq. (24), e = d_desired - d_actual (erratum 7): a "
                "follower that is too far gets a negative error and slows down, so the gap grows. "
                "Use e = d_actual - d_desired, positive when the follower is too far.")
    if _close(got, kp * (d_act - d_des)):
        return ("The feedforward is missing: add v_leader (Eq. 25). Without it a follower at the "
                "right distance would stop.")
    if _close(got, kp * (d_des - d_act)):
        return "Both the feedforward v_leader and the sign of the error are wrong (see Eq. 25, erratum 7)."
    if _close(got, v_l + (d_act - d_des)):
        return "The gain is missing: multiply the error by kp."
    return None


def check_follower_speed(fn) -> Feedback:
    """Check ``fn(d_desired, d_actual, v_leader, kp)``: the P + feedforward speed command.

    Parameters
    ----------
    fn : callable
        The learner's ``my_follower_speed(d_desired, d_actual, v_leader, kp)``,
        distances in m, speeds in m/s, ``kp`` in m/s per m.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.pid.distance_keeping_step` (``ki = kd = 0``,
        unbounded output) with the follower too far, too close, at the distance.
    """
    return check_function(
        fn, _follower_speed_reference, _SPEED_CASES, name="follower speed (P + feedforward)",
        diagnose=_diagnose_speed,
        what="matches distance_keeping_step: faster than the leader when too far, slower when "
             "too close, the leader's speed at the right distance.",
    )


def _integral_reference(integral, error, ki, dt, limit):
    """The clamped integral of :func:`lfteach.pid.pid_step` (output unbounded, so no hold)."""
    cfg = PIDConfig(kp=0.0, ki=ki, integral_limit=limit)
    state = PIDState(integral=integral, previous_measurement=math.nan, last_output=0.0,
                     time_since_valid=0.0)
    _, terms = pid_step(cfg, state, setpoint=error, measurement=0.0, dt=dt)
    return terms.i


# Inside the bounds, over the top, under the bottom, far over, and a case where dt matters.
_CLAMP_CASES = [
    (0.1, 1.0, 0.1, 0.1, 0.5),
    (0.45, 2.0, 0.5, 0.1, 0.5),
    (-0.45, -2.0, 0.5, 0.1, 0.5),
    (0.5, 10.0, 1.0, 0.1, 0.5),
    (-0.2, 0.5, 0.2, 0.05, 1.0),
]


def _diagnose_clamp(got, expected, args):
    integral, error, ki, dt, limit = args
    raw = integral + ki * error * dt
    if _close(got, raw):
        side = "above +limit" if raw > limit else "below -limit"
        return (f"The new integral {raw:g} is {side} and was not clamped: return "
                "min(max(new, -limit), limit).")
    if _close(got, min(max(integral + ki * error, -limit), limit)):
        return "The time step is missing: the integral grows by ki * error * dt per step."
    if _close(got, -expected):
        return "The sign is flipped: a positive error makes the integral grow."
    return None


def check_integral_clamp(fn) -> Feedback:
    """Check ``fn(integral, error, ki, dt, limit)``: one anti-windup integral update.

    Parameters
    ----------
    fn : callable
        The learner's ``my_integral(integral, error, ki, dt, limit)``: the new
        integral term (m/s) after adding ``ki * error * dt``, clamped to
        ``[-limit, limit]``.

    Returns
    -------
    Feedback
        Compared with the integral of :func:`lfteach.pid.pid_step` inside the
        bounds, over the top, under the bottom and far over.
    """
    return check_function(
        fn, _integral_reference, _CLAMP_CASES, name="clamped integral (anti-windup)",
        diagnose=_diagnose_clamp,
        what="matches pid_step's integral: it grows by ki * e * dt and never leaves [-limit, limit].",
    )


def check_standing_error(value, v_leader: float = 0.8, kp: float = 0.5,
                         d_desired: float = 2.0) -> Feedback:
    """Check the standing error ``d_actual - d_desired`` of a P follower without feedforward.

    Without feedforward, ``u = K_p e``; the gap stops changing when ``u =
    v_leader``, so the follower settles at ``e = v_leader / K_p`` too far.

    Parameters
    ----------
    value : float or None
        The learner's error in metres (``None``: not attempted).
    v_leader, kp, d_desired : float, optional
        The exercise's leader speed (m/s), gain (m/s per m) and desired distance (m).

    Returns
    -------
    Feedback
    """
    name = "standing error without feedforward"
    expected = v_leader / kp
    if not attempted(value):
        return check_value(value, expected, name=name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return check_value(value, expected, name=name)
    slips = [
        (-expected, "Right size, wrong sign: the follower settles too FAR, so d_actual - d_desired > 0."),
        (d_desired + expected, "That is the gap d_actual itself; the error is d_actual - d_desired."),
        (kp / v_leader, "Upside down: at rest, kp * e = v_leader, so e = v_leader / kp."),
        (kp * v_leader, "Solve kp * e = v_leader for e: divide, do not multiply."),
    ]
    for wrong, hint in slips:
        if math.isclose(v, wrong, rel_tol=1e-3) and not math.isclose(v, expected, rel_tol=1e-3):
            return incorrect(name, f"expected {expected:.6g} m, got {v:.6g}.\n{hint}")
    return check_value(
        v, expected, name=name, rtol=1e-3,
        hint="In steady state the gap is constant, so the follower drives at the leader's speed: "
             "u = kp * e = v_leader.",
        what=f"{v:g} m: the follower trails {v:g} m too far, at exactly the leader's speed.",
    )
