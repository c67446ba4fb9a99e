"""Checks for the exercises of notebook 01 (kinematics of a differential drive).

Each check runs the learner's attempt on a few cases, compares it with the
library (:mod:`lfteach.kinematics`) and, when the answer matches a mistake
learners often make, says which one.

Examples
--------
>>> from lfteach.kinematics import body_to_wheel
>>> check_body_to_wheel(body_to_wheel).status
'correct'
>>> def swapped(v, omega, wheel_radius, wheel_base):
...     return body_to_wheel(v, -omega, wheel_radius, wheel_base)
>>> print(check_body_to_wheel(swapped).message)
for (0.55, 0.333333, 0.05, 0.3) expected [10., 12.], got [12., 10.].
left and right are swapped: ...
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lfteach.angles import wrap_angle
from lfteach.exercises import Feedback, attempted, check_function, check_value, known_mistake
from lfteach.kinematics import body_to_wheel, unicycle_step, wheel_to_body

__all__ = ["check_body_to_wheel", "check_turn_radius", "check_wheel_step"]

#: The wheel-speed command of the turn-radius exercise: omega_l, omega_r (rad/s), r, b (m).
TURN_EXERCISE = (8.0, 12.0, 0.05, 0.30)


# ------------------------------------------------------------------ body velocities to wheel speeds
_BODY_CASES = [
    (0.55, 1 / 3, 0.05, 0.30),
    (1.0, -0.5, 0.10, 0.50),
    (0.0, 2.0, 0.05, 0.30),
    (0.8, 0.0, 0.08, 0.40),
    (-0.3, 0.7, 0.03, 0.25),
]


def _diagnose_body(got, expected, args) -> str | None:
    wl, wr = expected
    v, w, r, b = args
    return known_mistake(got, [
        ((wr, wl), "left and right are swapped: to turn counter-clockwise (omega > 0) the RIGHT wheel "
                   "must be the faster one, omega_r = (v + omega b / 2) / r."),
        (((v - w * b) / r, (v + w * b) / r),
         "each wheel is b / 2 from the middle of the axle, not b: its rim moves at v -/+ omega b / 2."),
        ((v - w * b / 2, v + w * b / 2),
         "those are the rim speeds in m/s; a wheel of radius r turns at (rim speed) / r rad/s."),
        (((v - w * b / 2) * r, (v + w * b / 2) * r),
         "multiply and divide are mixed up: rim speed = r * omega_wheel, so omega_wheel = rim speed / r."),
        ((v / r, v / r), "that is Eqs. (27)-(28) without noise: both wheels at v / r holds only for a "
                         "straight drive. Add the turn: each rim moves at v -/+ omega b / 2."),
    ])


def check_body_to_wheel(fn: Callable) -> Feedback:
    """Check ``fn(v, omega, wheel_radius, wheel_base) -> (omega_l, omega_r)``, the inverse of Eq. (1)'s drive.

    Parameters
    ----------
    fn : callable
        The learner's function; ``v`` in m/s, ``omega`` in rad/s, ``r`` and ``b``
        in m; returns the wheel speeds in rad/s.

    Returns
    -------
    Feedback
        Names the mistake for swapped wheels, ``b`` where ``b / 2`` belongs, rim
        speeds not divided by ``r`` (or multiplied), and the straight-drive-only
        form of Eqs. (27)-(28).
    """
    return check_function(
        fn, body_to_wheel, _BODY_CASES, name="body_to_wheel", diagnose=_diagnose_body,
        what=f"matches lfteach.kinematics.body_to_wheel on all {len(_BODY_CASES)} cases, including a "
             "spin in place and a straight drive.",
    )


# ------------------------------------------------------------------ one step from wheel speeds
_STEP_CASES = [
    (np.array([0.0, 0.0, 0.7]), np.array([10.0, 12.0]), 0.1, 0.05, 0.30),
    (np.array([-1.0, 0.5, -2.5]), np.array([6.0, 14.0]), 0.5, 0.05, 0.30),
    (np.array([1.0, 2.0, 3.1]), np.array([9.0, 11.0]), 0.5, 0.05, 0.30),     # crosses +pi
    (np.array([4.0, -3.0, -3.1]), np.array([16.0, 10.0]), 0.2, 0.05, 0.30),  # crosses -pi
]


def _wheel_step(x, wheels, dt, wheel_radius, wheel_base):
    """The reference: wheel speeds to (v, omega), then the Euler step of Eq. (2)."""
    return unicycle_step(x, wheel_to_body(wheels[0], wheels[1], wheel_radius, wheel_base), dt)


def _diagnose_step(got, expected, args) -> str | None:
    x, wheels, dt, r, b = args
    v, w = wheel_to_body(wheels[0], wheels[1], r, b)
    px, py, th = x
    c, s = np.cos(th), np.sin(th)
    return known_mistake(got, [
        ([px + v * c * dt, py + v * s * dt, th + w * dt],
         "the heading is not wrapped: theta + omega dt left [-pi, pi). Wrap it, e.g. with "
         "lfteach.angles.wrap_angle (or (a + pi) % (2 pi) - pi)."),
        ([px + v * s * dt, py + v * c * dt, wrap_angle(th + w * dt)],
         "sin and cos are swapped: theta is measured from the x axis, so x moves with v cos(theta) "
         "and y with v sin(theta)."),
        ([px + v * c * dt, py + v * s * dt, wrap_angle(th - w * dt)],
         "the robot turns the wrong way: omega has the wrong sign. Are the wheels swapped? "
         "wheels = [omega_l, omega_r], and omega = r (omega_r - omega_l) / b is positive "
         "(counter-clockwise) when the right wheel is faster."),
        ([px + v * np.cos(th + w * dt) * dt, py + v * np.sin(th + w * dt) * dt, wrap_angle(th + w * dt)],
         "you moved along the NEW heading: Eq. (2) uses theta_k, the heading at the start of the "
         "step, for both x and y. Update theta last."),
        ([px + v * c, py + v * s, wrap_angle(th + w)],
         "dt is missing: v and omega are rates, multiply them by the step length."),
        ([px + wheels.mean() * c * dt, py + wheels.mean() * s * dt, wrap_angle(th + w * dt)],
         "the position moved with the mean WHEEL speed (rad/s); the robot's speed is v = r times it."),
    ])


def check_wheel_step(fn: Callable) -> Feedback:
    """Check ``fn(x, wheels, dt, wheel_radius, wheel_base) -> x_next``: Eq. (2) driven by wheel speeds.

    Parameters
    ----------
    fn : callable
        The learner's step: ``x = [x, y, theta]`` (m, m, rad), ``wheels =
        [omega_l, omega_r]`` (rad/s), ``dt`` in s, ``r`` and ``b`` in m; returns the
        next pose, shape (3,), heading in ``[-pi, pi)``.

    Returns
    -------
    Feedback
        Names the mistake for a missing wrap, swapped sin/cos, a turn in the wrong
        direction (swapped wheels), the new heading used for the move, a missing
        ``dt`` and a wheel speed used as a forward speed.
    """
    return check_function(
        fn, _wheel_step, _STEP_CASES, name="wheel_step", diagnose=_diagnose_step,
        what="matches wheel_to_body followed by lfteach.kinematics.unicycle_step on 4 cases, two of "
             "them crossing the +/-pi cut (the heading is wrapped).",
    )


# ------------------------------------------------------------------ the turn radius
def check_turn_radius(value, omega_l: float = TURN_EXERCISE[0], omega_r: float = TURN_EXERCISE[1],
                      wheel_radius: float = TURN_EXERCISE[2], wheel_base: float = TURN_EXERCISE[3]
                      ) -> Feedback:
    """Check the radius (m) of the circle the middle of the axle drives for given wheel speeds.

    Parameters
    ----------
    value : float or None
        The learner's answer, m (``None`` while not attempted).
    omega_l, omega_r, wheel_radius, wheel_base : float, optional
        The exercise's command (rad/s) and robot (m); defaults: :data:`TURN_EXERCISE`.

    Returns
    -------
    Feedback
    """
    v, w = wheel_to_body(omega_l, omega_r, wheel_radius, wheel_base)
    if w == 0.0:
        raise ValueError("omega_r must differ from omega_l: a straight drive has no finite turn radius")
    radius = v / w
    b = wheel_base
    hint = None
    if attempted(value):
        hint = known_mistake(value, [
            (w / v if v else np.inf,
             "that is omega / v, the curvature (1/m). The radius is its inverse, v / omega."),
            (2 * radius, "twice the answer: v = r (omega_l + omega_r) / 2 has a factor 1/2."),
            (radius / 2, "half the answer: omega = r (omega_r - omega_l) / b uses the whole wheel base b."),
            (-radius, "the sign is flipped: the right wheel is faster, so the robot turns left "
                      "(omega > 0) and the radius v / omega is positive."),
            (radius - b / 2, "that is the circle of the inner (left) wheel; the question asks about the "
                             "middle of the axle, b / 2 further out."),
            (radius + b / 2, "that is the circle of the outer (right) wheel; the question asks about the "
                             "middle of the axle, b / 2 further in."),
        ])
        hint = hint or ("find v and omega first (wheel_to_body); a circle driven at speed v and turn "
                        "rate omega has radius v / omega.")
    return check_value(
        value, radius, name="turn radius", hint=hint,
        what=f"{radius:.4g} m = v / omega = (b / 2) (omega_r + omega_l) / (omega_r - omega_l).",
    )
