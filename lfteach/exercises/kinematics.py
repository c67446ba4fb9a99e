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
from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    check_value,
    diagnose_by_variants,
    known_mistake,
)
from lfteach.kinematics import body_to_wheel, unicycle_step, wheel_to_body
from lfteach.progress import exercise

__all__ = [
    "check_bicycle_step",
    "check_body_to_wheel",
    "check_turn_centre",
    "check_turn_radius",
    "check_wheel_step",
]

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


@exercise("01", 1)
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


@exercise("01", 2)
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
@exercise("01", 3)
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


# ------------------------------------------------------------------ shared by the new checks
# ------------------------------------------------------------------ the centre of the turn
_CENTRE_CASES = [
    # pose [x, y, theta], wheels [omega_l, omega_r], r, b
    (np.array([1.0, 2.0, 0.5]), np.array([8.0, 12.0]), 0.05, 0.30),     # left turn, R = 0.75 m
    (np.array([-1.0, 0.5, 2.5]), np.array([14.0, 6.0]), 0.05, 0.30),    # right turn, R = -0.375 m
    (np.array([0.0, 0.0, -2.0]), np.array([-3.0, 3.0]), 0.05, 0.30),    # spin on the spot, R = 0
    (np.array([3.0, -2.0, 3.0]), np.array([10.0, 11.0]), 0.08, 0.40),   # gentle left, R = 4.2 m
    (np.array([0.5, 0.5, 1.0]), np.array([-12.0, -8.0]), 0.05, 0.30),   # reversing round a bend, R < 0
]


def _turn_centre(pose, wheels, wheel_radius, wheel_base, *, scale=1.0, side=1.0, absolute=False):
    """The centre of rotation, ``R = v / omega`` to the robot's left; switches for known mistakes."""
    v, w = wheel_to_body(wheels[0], wheels[1], wheel_radius, wheel_base)
    radius = scale * v / w
    if absolute:
        radius = abs(radius)
    x, y, th = pose
    return np.array([x - side * radius * np.sin(th), y + side * radius * np.cos(th)])


def _centre_radius(pose, wheels, r, b):
    v, w = wheel_to_body(wheels[0], wheels[1], r, b)
    return v / w


_CENTRE_MISTAKES = [
    (lambda p, wh, r, b: _turn_centre(p, wh, r, b, absolute=True),
     "the sign of R = v / omega was dropped: when it is negative (a right turn, or reversing round a "
     "left bend) the centre is on the robot's RIGHT. Keep the sign and the one formula covers both."),
    (lambda p, wh, r, b: _turn_centre(p, wh, r, b, side=-1.0),
     "the centre is on the wrong side: for omega > 0 (a left turn) it lies to the robot's LEFT, along "
     "theta + 90 degrees, whose unit vector is (-sin(theta), cos(theta))."),
    (lambda p, wh, r, b: np.array([p[0], p[1] + _centre_radius(p, wh, r, b)]),
     "(0, R) is the centre in the robot's own frame (x forward, y to the left); turn that offset by theta "
     "into the world frame: (-R sin(theta), R cos(theta))."),
    (lambda p, wh, r, b: _turn_centre(p, wh, r, b) - p[:2],
     "that is where the centre lies relative to the robot; add the robot's position (x, y)."),
    (lambda p, wh, r, b: p[:2] + _centre_radius(p, wh, r, b) * np.array([np.cos(p[2]), np.sin(p[2])]),
     "that point is R AHEAD of the robot, along its heading. The wheels roll along the heading, so the "
     "centre they turn about lies square to it, on the line of the axle."),
    (lambda p, wh, r, b: p[:2] + 1.0 / _centre_radius(p, wh, r, b)
     * np.array([-np.sin(p[2]), np.cos(p[2])]),
     "the distance used is omega / v, the curvature (1/m); the radius is its inverse, R = v / omega."),
    (lambda p, wh, r, b: _turn_centre(p, wh, r, b, scale=2.0),
     "the direction is right but the centre is twice as far: v = r (omega_l + omega_r) / 2 has a "
     "factor 1/2 (Exercise 3)."),
    (lambda p, wh, r, b: _turn_centre(p, wh, r, b, scale=0.5),
     "the direction is right but the centre is half as far: omega = r (omega_r - omega_l) / b uses the "
     "whole wheel base b (Exercise 3)."),
]
_diagnose_centre = diagnose_by_variants(_CENTRE_MISTAKES, rtol=1e-9, atol=1e-12)


def _diagnose_centre_or_explain(got, expected, args) -> str:
    return _diagnose_centre(got, expected, args) or (
        "find the signed radius R = v / omega first (Exercise 3), then step R from the middle of the "
        "axle towards the robot's left (a negative R steps to its right)."
    )


@exercise("01", 4)
def check_turn_centre(fn: Callable) -> Feedback:
    """Check ``fn(pose, wheels, wheel_radius, wheel_base) -> [x_c, y_c]``, the centre of the turn (m).

    For constant wheel speeds the middle of the axle drives a circle (the exact arc of Eq. 1)
    about the instantaneous centre of rotation, ``R = v / omega`` to the robot's left.

    Parameters
    ----------
    fn : callable
        The learner's function: ``pose = [x, y, theta]`` (m, m, rad), ``wheels =
        [omega_l, omega_r]`` (rad/s), ``r`` and ``b`` in m; returns the centre in the
        world frame, shape (2,). Checked on turning commands only (``omega != 0``).

    Returns
    -------
    Feedback
        Names the mistake for a dropped sign of R, the wrong side, the robot-frame offset
        not turned by theta, the offset without the robot's position, a point ahead instead
        of to the side, the curvature for the radius, and R off by a factor of 2.

    Examples
    --------
    >>> def centre(pose, wheels, wheel_radius, wheel_base):
    ...     v, omega = wheel_to_body(wheels[0], wheels[1], wheel_radius, wheel_base)
    ...     return pose[:2] + v / omega * np.array([-np.sin(pose[2]), np.cos(pose[2])])
    >>> check_turn_centre(centre).status
    'correct'
    >>> print(check_turn_centre(lambda pose, *a: centre(pose, *a) - pose[:2]).message)
    for ([1. , 2. , 0.5], [ 8., 12.], 0.05, 0.3) expected [0.64043, 2.65819], got [-0.35957,  0.65819].
    that is where the centre lies relative to the robot; add the robot's position (x, y).
    """
    return check_function(
        fn, _turn_centre, _CENTRE_CASES, name="turn_centre", atol=1e-12,
        diagnose=_diagnose_centre_or_explain,
        what=f"matches the centre R = v / omega to the robot's left on all {len(_CENTRE_CASES)} cases: "
             "left and right turns, a spin on the spot (the centre is the robot) and a reversing robot.",
    )


# ------------------------------------------------------------------ a car-like robot (kinematic bicycle)
_BICYCLE_CASES = [
    # pose at the rear axle [x, y, theta], u = [v (m/s), delta (rad)], dt (s), wheelbase L (m)
    (np.array([0.0, 0.0, 0.3]), np.array([1.2, 0.4]), 0.1, 0.5),
    (np.array([2.0, -1.0, 3.0]), np.array([2.0, 0.3]), 0.5, 1.2),      # crosses +pi
    (np.array([-1.0, 3.0, -2.0]), np.array([0.8, -0.5]), 0.2, 0.4),    # steering right
    (np.array([1.0, 1.0, -3.0]), np.array([-1.5, 0.35]), 0.3, 0.6),    # reversing, crosses -pi
]


def _bicycle_step(pose, u, dt, wheelbase, *, turn=np.tan, rate=None, wrap=True, heading=None):
    """The car's Euler step, ``omega = v tan(delta) / L``; switches for the known mistakes."""
    v, delta = u
    w = v * turn(delta) / wheelbase if rate is None else rate(v, delta, wheelbase)
    x, y, th = pose
    th_move = th if heading is None else heading(th, w, delta, dt)
    th_new = th + w * dt
    return np.array([x + v * np.cos(th_move) * dt, y + v * np.sin(th_move) * dt,
                     wrap_angle(th_new) if wrap else th_new])


_BICYCLE_MISTAKES = [
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, wrap=False),
     "the heading is not wrapped: theta + omega dt left [-pi, pi). Wrap it after the step."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, turn=np.sin),
     "omega = v sin(delta) / L is the turn rate when v is the speed of the FRONT wheel. Here v is the "
     "speed of the rear axle's middle, which is L / tan(delta) from the centre: omega = v tan(delta) / L."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, turn=lambda d: d),
     "delta in place of tan(delta): the two agree only for small steering angles (at 0.4 rad they "
     "differ by 6 %). The centre is L / tan(delta) from the rear axle."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, turn=lambda d: np.tan(np.radians(d))),
     "delta was converted from degrees, but it is already in radians (the course works in SI units "
     "and radians; degrees are only for labels)."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, rate=lambda v, d, L_: v * np.tan(d)),
     "the wheelbase L is missing: the centre is R = L / tan(delta) from the rear axle, so "
     "omega = v / R = v tan(delta) / L."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, rate=lambda v, d, L_: np.tan(d) / L_),
     "tan(delta) / L is the curvature of the path (1/m), not a turn rate: multiply it by v."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, heading=lambda th, w, d, dt_: th + d),
     "x and y moved along theta + delta, the direction of the FRONT wheel. The pose is the middle of "
     "the rear axle, whose wheels roll along theta."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, heading=lambda th, w, d, dt_: th + w * dt_),
     "you moved along the NEW heading: Eq. (2) moves x and y with theta_k, the heading at the start "
     "of the step. Update theta last."),
    (lambda p, u, dt, L: _bicycle_step(p, u, dt, L, rate=lambda v, d, L_: -v * np.tan(d) / L_),
     "the car turns the wrong way: delta > 0 steers to the left, so omega = v tan(delta) / L is "
     "positive (counter-clockwise) for v > 0."),
]
_diagnose_bicycle = diagnose_by_variants(_BICYCLE_MISTAKES, rtol=1e-9, atol=1e-12)


def _diagnose_bicycle_or_explain(got, expected, args) -> str:
    return _diagnose_bicycle(got, expected, args) or (
        "the step is Eq. (2) with the car's turn rate: find the centre of the turn from the two wheels' "
        "rolling directions, then omega = v / R."
    )


@exercise("01", 5)
def check_bicycle_step(fn: Callable) -> Feedback:
    """Check ``fn(pose, u, dt, wheelbase) -> pose_next``: one Euler step of a car-like robot.

    The pose ``[x, y, theta]`` is the middle of the rear axle, ``u = [v, delta]`` its
    speed (m/s) and the steering angle of the front wheels (rad, positive to the left),
    ``wheelbase`` the distance ``L`` (m) from the rear to the front axle. The car turns
    at ``omega = v tan(delta) / L`` (the kinematic bicycle; Eq. (26) is its steering
    law, erratum 3), and the step is Eq. (2) with that ``omega``.

    Parameters
    ----------
    fn : callable
        The learner's step; returns the next pose, shape (3,), heading in ``[-pi, pi)``.

    Returns
    -------
    Feedback
        Names the mistake for a missing wrap, ``sin(delta)`` or ``delta`` for
        ``tan(delta)``, delta taken for degrees, a missing wheelbase, the curvature for
        the turn rate, a move along ``theta + delta`` or along the new heading, and a
        turn the wrong way.

    Examples
    --------
    >>> from lfteach.kinematics import unicycle_step
    >>> def car(pose, u, dt, wheelbase):
    ...     return unicycle_step(pose, [u[0], u[0] * np.tan(u[1]) / wheelbase], dt)
    >>> check_bicycle_step(car).status
    'correct'
    """
    return check_function(
        fn, _bicycle_step, _BICYCLE_CASES, name="bicycle_step", atol=1e-12,
        diagnose=_diagnose_bicycle_or_explain,
        what=f"matches Eq. (2) with omega = v tan(delta) / L on all {len(_BICYCLE_CASES)} cases: steering "
             "left and right, reversing, and crossing the +/-pi cut both ways.",
    )
