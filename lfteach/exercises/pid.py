"""Checks for the exercises of notebook 08 (PID distance keeping, Eqs. 23-25).

The references are the library's controller (:mod:`lfteach.pid`); the checks name
the paper's sign (erratum 7), a missing feedforward and a one-sided clamp.

* :func:`check_follower_speed` (warm-up): the P + feedforward speed of Eq. (25)
  with the corrected sign;
* :func:`check_integral_clamp` (warm-up): one anti-windup integral update;
* :func:`check_standing_error` (warm-up): the standing error without feedforward;
* :func:`check_accel_error` (transfer): the standing-error argument carried to a
  PI follower behind a leader that keeps accelerating, ``e = a / K_i``.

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

from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    check_value,
    diagnose_by_variants,
    incorrect,
)
from lfteach.pid import PIDConfig, PIDState, distance_keeping_step, pid_init, pid_step
from lfteach.progress import exercise

__all__ = [
    "accel_error_run",
    "check_accel_error",
    "check_follower_speed",
    "check_integral_clamp",
    "check_standing_error",
]


def _close(a, b) -> bool:
    try:
        return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=1e-9))
    except (TypeError, ValueError):
        return False


def _or_else(diagnose, hint: str):
    """``diagnose``, or ``hint`` when it names no known mistake (the case, expected and got come first)."""

    def with_hint(got, expected, args):
        return diagnose(got, expected, args) or hint

    return with_hint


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


@exercise("08", 1)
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


@exercise("08", 2)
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


@exercise("08", 3)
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


# ------------------------------------------------------------------ Exercise 4: an accelerating leader


def _accel_error(accel, kp, ki):
    """The settled error of a PI follower without feedforward behind a leader accelerating at ``accel``.

    Settled means ``e`` is constant, so the follower's speed ``u = K_p e + I`` must
    grow at the leader's rate: ``du/dt = K_i e = accel``, ``e = accel / K_i``.
    """
    return accel / ki


def accel_error_run(accel: float, kp: float, ki: float, *, dt: float = 0.1, duration: float = 150.0,
                    d_desired: float = 2.0, v0: float = 1.0) -> float:
    """The error ``d_actual - d_desired`` at the end of a run behind an accelerating leader.

    The follower is :func:`lfteach.pid.distance_keeping_step` with no feedforward
    (``v_leader = 0`` passed as the feedforward), no clamp and no speed limit;
    the leader starts at ``v0`` (m/s) and changes its speed by ``accel`` (m/s^2);
    the follower starts at the desired distance with an empty integral.

    Parameters
    ----------
    accel : float
        The leader's acceleration, m/s^2 (negative: braking).
    kp, ki : float
        The follower's gains, m/s per m and m/s per m s, > 0.
    dt, duration : float, optional
        Step and length of the run, s.
    d_desired, v0 : float, optional
        The distance to keep (m) and the leader's speed at the start (m/s).

    Returns
    -------
    float
        The error at the end of the run, m.

    Examples
    --------
    >>> round(accel_error_run(0.05, 1.0, 0.1), 6)      # the closed form says 0.05 / 0.1
    0.5
    """
    cfg = PIDConfig(kp=kp, ki=ki)
    state, gap, v = pid_init(cfg), float(d_desired), float(v0)
    for _ in range(round(duration / dt)):
        state, terms = distance_keeping_step(cfg, state, d_desired, gap, 0.0, dt)
        gap += (v - terms.u) * dt
        v += accel * dt
    return gap - d_desired


# The notebook's numbers first, then other gains, a braking leader (the sign shows), and
# gains for which a / K_p and a / (K_p K_i) differ from a / K_i on every case.
_ACCEL_CASES = [
    (0.05, 1.0, 0.1),
    (0.2, 0.5, 0.25),
    (-0.1, 2.0, 0.4),
    (0.3, 1.5, 1.2),
]

_ACCEL_MISTAKES = [
    (lambda a, kp, ki: a / kp,
     "That is a / K_p, the reasoning of Exercise 3 (K_p e = the speed needed). Here the speed "
     "needed keeps growing, but with e constant the P term K_p e stays constant: only the "
     "integral can grow, by K_i e per second. Set that growth equal to a."),
    (lambda a, kp, ki: 0.0,
     "Zero is right only for a leader at constant speed: then the integral builds up that speed "
     "and stops. A leader that keeps accelerating needs an integral that keeps growing, which "
     "takes a constant error."),
    (lambda a, kp, ki: -a / ki,
     "Right size, wrong sign: a leader that speeds up pulls away, so the follower settles too "
     "FAR, e = d_actual - d_desired > 0 (and a braking leader leaves it too close)."),
    (lambda a, kp, ki: ki / a,
     "Upside down: the integral grows by K_i e per second and must keep up with a, so "
     "K_i e = a, e = a / K_i."),
    (lambda a, kp, ki: a * ki,
     "Solve K_i e = a for e: divide by K_i, do not multiply."),
    (lambda a, kp, ki: a / (kp * ki),
     "K_p does not enter: with e constant the P term does not change. Only K_i e = a."),
]


@exercise("08", 4)
def check_accel_error(fn) -> Feedback:
    """Check ``fn(accel, kp, ki)``: the settled error of a PI follower behind an accelerating leader.

    Parameters
    ----------
    fn : callable
        The learner's ``my_accel_error(accel, kp, ki)``: the error
        ``d_actual - d_desired`` (m) once it no longer changes, for a follower with
        ``u = K_p e + I`` (no feedforward, no clamp) and a leader whose speed
        changes by ``accel`` m/s^2.

    Returns
    -------
    Feedback
        Compared with ``accel / ki`` for four leaders (one braking); a pass also
        reports a run of :func:`lfteach.pid.distance_keeping_step`
        (:func:`accel_error_run`) that settles there.

    Examples
    --------
    >>> print(check_accel_error(lambda a, kp, ki: a / ki).message)     # doctest: +ELLIPSIS
    matches e = a / K_i on all 4 leaders (one braking)...settles 0.5 m too far, as yours says.
    >>> fb = check_accel_error(lambda a, kp, ki: a / kp)
    >>> fb.status, fb.message.splitlines()[-1][:42]
    ('incorrect', 'That is a / K_p, the reasoning of Exercise')
    """
    name = "the error behind an accelerating leader"
    fb = check_function(
        fn, _accel_error, _ACCEL_CASES, name=name, rtol=1e-6, atol=1e-9,
        diagnose=_or_else(diagnose_by_variants(_ACCEL_MISTAKES, rtol=1e-6, atol=1e-12),
                          "Settled means e is constant: the follower's speed must then grow at a, "
                          "like the leader's. Which term of u = K_p e + I grows, and how fast?"),
    )
    if not fb.ok:
        return fb
    a, kp, ki = _ACCEL_CASES[0]
    try:
        run = accel_error_run(a, kp, ki)
    except Exception:  # the run only illustrates; the closed form decided
        run = math.nan
    return fb._replace(message=(
        f"matches e = a / K_i on all {len(_ACCEL_CASES)} leaders (one braking). A run of "
        f"distance_keeping_step with a = {a:g} m/s^2, K_p = {kp:g}, K_i = {ki:g} and no feedforward "
        f"settles {run:.3g} m too far, as yours says."
    ))
