"""Checks for the exercises of notebook 09 (pure pursuit, Eq. 26 and erratum 3).

The curvature is compared with :func:`lfteach.pure_pursuit.pure_pursuit_curvature`;
the checks name the usual mistakes: the paper's bicycle steering angle where a
differential drive needs a curvature, a flipped sign, a rotation the wrong way
round, a missing square, ``atan`` where the quadrant needs ``atan2``, degrees
where ``sin`` and ``cos`` want radians.

* :func:`check_curvature` (warm-up): ``kappa = 2 y_r / (x_r^2 + y_r^2)``, behind
  the robot too;
* :func:`check_robot_frame` (warm-up): a world point in the robot's frame;
* :func:`check_target_curvature` (transfer): one curvature for a pose the
  notebook did not draw;
* :func:`check_lookahead_for_radius` (transfer): the law turned round, the
  lookahead that makes a robot beside a straight path turn back on an arc of a
  chosen radius.

Examples
--------
>>> def my_curvature(x_r, y_r):
...     return 2 * y_r / (x_r**2 + y_r**2)
>>> check_curvature(my_curvature).status
'correct'
>>> def steering_angle(x_r, y_r):                   # Eq. (26) with L = 1
...     return np.arctan(2 * y_r / (x_r**2 + y_r**2))
>>> print(check_curvature(steering_angle).message)     # doctest: +ELLIPSIS
for (2, 1) expected 0.4, got 0.380506.
This is the steering angle of Eq. (26)...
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
from lfteach.paths import straight
from lfteach.progress import exercise
from lfteach.pure_pursuit import find_lookahead, pure_pursuit_curvature

__all__ = [
    "check_curvature",
    "check_lookahead_for_radius",
    "check_robot_frame",
    "check_target_curvature",
    "lookahead_radius_run",
    "robot_frame",
]


def robot_frame(pose, point) -> np.ndarray:
    """A world point in the robot's frame: x forward, y to the left.

    ``[x_r, y_r] = R(-theta) (point - position)``, with ``R(-theta)`` the rotation
    by minus the heading.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Robot pose ``[x, y, theta]`` (m, m, rad).
    point : array_like, shape (2,)
        Point ``[x, y]`` in the world frame, m.

    Returns
    -------
    ndarray, shape (2,)
        ``[x_r, y_r]``, m.

    Examples
    --------
    >>> robot_frame([1.0, 2.0, np.pi / 2], [0.0, 4.0]).round(12)   # 2 m ahead, 1 m to the left
    array([2., 1.])
    """
    x, y, th = (float(v) for v in np.asarray(pose, dtype=float)[:3])
    dx, dy = np.asarray(point, dtype=float)[:2] - (x, y)
    c, s = math.cos(th), math.sin(th)
    return np.array([c * dx + s * dy, -s * dx + c * dy])


def _close(a, b) -> bool:
    try:
        return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                                rtol=1e-9, atol=1e-9))
    except (TypeError, ValueError):
        return False


def _or_else(diagnose, hint: str):
    """``diagnose``, or ``hint`` when it names no known mistake (the case, expected and got come first)."""

    def with_hint(got, expected, args):
        return diagnose(got, expected, args) or hint

    return with_hint


def _curvature_reference(x_r, y_r):
    """The library's curvature for a target at ``(x_r, y_r)`` in the robot's frame."""
    return pure_pursuit_curvature(np.zeros(3), np.array([x_r, y_r], dtype=float))


# Both sides, distances != 1 (so a missing square shows), straight ahead, and two behind
# (left and right: atan(y_r / x_r) puts both in the wrong quadrant).
_CURVATURE_CASES = [
    (2.0, 1.0),
    (3.0, -1.5),
    (0.5, 2.0),
    (4.0, 0.0),
    (-1.0, 1.0),
    (-2.0, -1.0),
]


def _atan_curvature(x_r, y_r):
    """The polar form with ``atan(y_r / x_r)`` as the bearing: the wrong quadrant behind."""
    return 2 * math.sin(math.atan(y_r / x_r)) / math.hypot(x_r, y_r)


def _diagnose_curvature(got, expected, args):
    x_r, y_r = args
    d2 = x_r**2 + y_r**2
    try:
        g = float(np.asarray(got, dtype=float))
    except (TypeError, ValueError):
        return None
    if x_r < 0.0 and _close(g, _atan_curvature(x_r, y_r)):
        return ("For a target behind the robot (x_r < 0) the bearing is in the wrong quadrant: "
                "atan(y_r / x_r) only returns angles in (-pi/2, pi/2), the direction of the point "
                "opposite the target, so kappa comes out with the wrong sign. Use "
                "np.arctan2(y_r, x_r), or the Cartesian form 2 y_r / (x_r^2 + y_r^2), which needs "
                "no angle at all.")
    if _close(g, -expected):
        return ("The sign is flipped: in the robot's frame y points to the LEFT, and a target on "
                "the left needs a left turn, kappa > 0.")
    for L in (1.0, 0.3, 0.5, 2.0):
        if abs(g) < math.pi / 2 and _close(g, math.atan(L * expected)):
            return ("This is the steering angle of Eq. (26), delta = atan(2 L sin(alpha) / L_d): the "
                    "bicycle law (erratum 3). A differential drive has no steering wheel; it needs "
                    "the curvature itself, kappa = 2 sin(alpha) / L_d = 2 y_r / L_d^2.")
    if _close(g, 2 * y_r / math.sqrt(d2)):
        return "Divide by the squared distance: kappa = 2 y_r / (x_r^2 + y_r^2), a length to the power -1."
    if _close(g, 2 * x_r / d2):
        return "x_r and y_r are swapped: the curvature comes from the sideways offset y_r."
    if _close(g, y_r / d2):
        return "The factor 2 is missing: kappa = 2 y_r / L_d^2."
    if x_r != 0.0 and _close(g, 2 * y_r / x_r**2):
        return "L_d is the distance to the target, sqrt(x_r^2 + y_r^2), not the forward offset x_r."
    return None


@exercise("09", 1)
def check_curvature(fn) -> Feedback:
    """Check ``fn(x_r, y_r)``: the pure pursuit curvature of a target in the robot's frame.

    Parameters
    ----------
    fn : callable
        The learner's ``my_curvature(x_r, y_r)``, the target ``x_r`` m ahead and
        ``y_r`` m to the left of the robot; returns ``kappa`` in 1/m.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.pure_pursuit.pure_pursuit_curvature` for
        targets on both sides, straight ahead and behind (left and right).

    Examples
    --------
    >>> def quadrant(x_r, y_r):                       # the polar form with atan, not atan2
    ...     return 2 * np.sin(np.arctan(y_r / x_r)) / np.hypot(x_r, y_r)
    >>> fb = check_curvature(quadrant)
    >>> fb.status, fb.message.splitlines()[-1][:76]
    ('incorrect', 'For a target behind the robot (x_r < 0) the bearing is in the wrong quadrant')
    """
    return check_function(
        fn, _curvature_reference, _CURVATURE_CASES, name="pure pursuit curvature",
        diagnose=_diagnose_curvature,
        what=f"matches pure_pursuit_curvature on all {len(_CURVATURE_CASES)} targets (left, right, "
             "straight ahead, behind).",
    )


_FRAME_CASES = [
    (np.array([1.0, 2.0, np.pi / 2]), np.array([0.0, 4.0])),
    (np.array([0.0, 0.0, 0.0]), np.array([3.0, -1.0])),
    (np.array([5.0, 5.0, -2.5]), np.array([3.0, 2.0])),
    (np.array([-1.0, 4.0, 3.0]), np.array([-4.0, 5.0])),
]


def _diagnose_frame(got, expected, args):
    pose, point = args
    th = pose[2]
    c, s = math.cos(th), math.sin(th)
    dx, dy = point - pose[:2]
    g = np.asarray(got, dtype=float).ravel()
    if g.shape != (2,):
        return None
    if _close(g, [c * dx - s * dy, s * dx + c * dy]):
        return ("The rotation goes the wrong way (by +theta): to express a world vector in the "
                "robot's frame, rotate it by -theta: x_r = cos dx + sin dy, y_r = -sin dx + cos dy.")
    x0, y0 = point
    if _close(g, [c * x0 + s * y0, -s * x0 + c * y0]):
        return "Subtract the robot's position first: the frame's origin is the robot."
    if _close(g, [expected[1], expected[0]]):
        return "x_r and y_r are swapped: x_r is along the heading (forward), y_r to the left."
    if _close(g, [expected[0], -expected[1]]):
        return "y_r has the wrong sign: the robot's y axis points to its LEFT (counter-clockwise from x)."
    if _close(g, [dx, dy]):
        return "The rotation is missing: (dx, dy) is still along the world axes."
    return None


@exercise("09", 2)
def check_robot_frame(fn) -> Feedback:
    """Check ``fn(pose, point)``: a world point in the robot's frame, ``[x_r, y_r]``.

    Parameters
    ----------
    fn : callable
        The learner's ``my_robot_frame(pose, point)``; returns an array ``(2,)`` in m.

    Returns
    -------
    Feedback
        Compared with :func:`robot_frame` for four poses facing all round.
    """
    return check_function(
        fn, robot_frame, _FRAME_CASES, name="robot-frame transform", diagnose=_diagnose_frame,
        what="x_r forward and y_r to the left, for headings all round.",
    )


_DEGREES = ("Degrees where radians are needed: np.sin and np.cos (and math.sin, math.cos) take "
            "radians, so a heading of 90 must be written pi / 2 (or np.radians(90)), and a bearing "
            "in degrees converted back before sin(...).")


def _degree_curvatures(pose, target):
    """The curvatures a learner gets by feeding degrees to ``sin`` and ``cos``.

    Three ways: the rotation into the robot's frame with the heading in degrees;
    the polar form with the bearing worked out in degrees and put into ``sin``;
    the polar form with ``atan2`` (radians) minus the heading in degrees.
    """
    th = float(np.asarray(pose, dtype=float)[2])
    th_deg = math.degrees(th)
    dx, dy = np.asarray(target, dtype=float)[:2] - np.asarray(pose, dtype=float)[:2]
    d = math.hypot(dx, dy)
    out = []
    c, s = math.cos(th_deg), math.sin(th_deg)
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    if x_r**2 + y_r**2 > 0.0:
        out.append(2 * y_r / (x_r**2 + y_r**2))
    if d > 0.0:
        bearing_deg = math.degrees(math.atan2(dy, dx)) - th_deg
        out.append(2 * math.sin(bearing_deg) / d)
        out.append(2 * math.sin(math.atan2(dy, dx) - th_deg) / d)
        wrapped = (bearing_deg + 180.0) % 360.0 - 180.0
        out.append(2 * math.sin(wrapped) / d)
    return out


@exercise("09", 3)
def check_target_curvature(value, pose=(1.0, 2.0, math.pi / 2), target=(0.0, 4.0)) -> Feedback:
    """Check a value of ``kappa`` for one robot pose and target (defaults: the notebook's).

    Parameters
    ----------
    value : float or None
        The learner's curvature in 1/m (``None``: not attempted).
    pose : sequence of 3 float, optional
        The robot pose ``[x, y, theta]`` (m, m, rad).
    target : sequence of 2 float, optional
        The target ``[x, y]``, m.

    Returns
    -------
    Feedback
    """
    name = "curvature for the given target"
    expected = pure_pursuit_curvature(np.asarray(pose, dtype=float), np.asarray(target, dtype=float))
    if not attempted(value):
        return check_value(value, expected, name=name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return check_value(value, expected, name=name)
    x_r, y_r = robot_frame(pose, target)
    dx, dy = np.asarray(target, dtype=float) - np.asarray(pose, dtype=float)[:2]
    d2 = x_r**2 + y_r**2
    slips = [
        (-expected, "Right size, wrong sign: the target is on the robot's left (y_r > 0), so kappa > 0."),
        (2 * dy / d2, "That is 2 dy / d^2 with the world-frame dy (which, facing +y, is x_r): rotate the "
                      "target into the robot's frame and use the sideways offset y_r."),
        (2 * y_r / math.sqrt(d2), "Divide by the squared distance L_d^2, not by L_d."),
        (math.atan(expected), "That is atan(...), a bicycle steering angle (Eq. 26, erratum 3), not a "
                              "curvature."),
        (2 * x_r / d2, "That uses x_r; the curvature comes from the sideways offset y_r."),
        (2 * dx / d2, "That uses the world-frame dx; rotate the target into the robot's frame first."),
    ]
    slips += [(wrong, _DEGREES) for wrong in _degree_curvatures(pose, target)]
    for wrong, hint in slips:
        if math.isclose(v, wrong, rel_tol=1e-3) and not math.isclose(v, expected, rel_tol=1e-3):
            return incorrect(name, f"expected {expected:.6g} 1/m, got {v:.6g}.\n{hint}")
    return check_value(
        v, expected, name=name, rtol=1e-3,
        hint="Transform the target into the robot's frame, then kappa = 2 y_r / (x_r^2 + y_r^2).",
        what=f"kappa = {v:g} 1/m: a left turn of radius {1 / v:g} m." if v else "",
    )


# ------------------------------------------------------------------ Exercise 4: the lookahead for a radius


def _lookahead_for_radius(offset, radius):
    """``L_d`` for a robot ``offset`` m left of a straight path, facing along it, to turn on ``radius``.

    The lookahead point is on the path, so in the robot's frame ``y_r = -offset``
    and ``|kappa| = 2 |offset| / L_d^2 = 1 / radius``: ``L_d = sqrt(2 |offset| radius)``.
    """
    return math.sqrt(2.0 * abs(offset) * radius)


def lookahead_radius_run(offset: float, lookahead: float) -> float:
    """The turning radius the library commands for a robot beside a straight path.

    The robot is ``offset`` m to the left of :func:`lfteach.paths.straight` (the
    line ``y = 25`` m), at ``x = 15`` m, facing along it; its lookahead point is
    :func:`lfteach.pure_pursuit.find_lookahead`'s and its curvature
    :func:`lfteach.pure_pursuit.pure_pursuit_curvature`'s.

    Parameters
    ----------
    offset : float
        Signed distance to the path, m, left positive, not 0.
    lookahead : float
        ``L_d``, m, larger than ``|offset|``.

    Returns
    -------
    float
        The signed radius ``1 / kappa``, m (negative: a right turn).

    Examples
    --------
    >>> round(lookahead_radius_run(0.5, 2.0), 9)       # 0.5 m left, L_d = 2 m: right, R = 4 m
    -4.0
    """
    pose = np.array([15.0, 25.0 + offset, 0.0])
    la = find_lookahead(straight(), pose[:2], lookahead, progress=10.0)   # the path starts at x = 5 m
    return 1.0 / pure_pursuit_curvature(pose, la.target)


def _no_abs(offset, radius):
    with np.errstate(invalid="ignore"):
        return float(np.sqrt(2.0 * offset * radius))


def _along_path(offset, radius):
    with np.errstate(invalid="ignore"):
        return float(np.sqrt(2.0 * abs(offset) * radius - offset**2))


# Left of the path first, then right (a missing abs shows), a long radius and one
# shorter than the offset (where the distance along the path and L_d differ most).
_LOOKAHEAD_CASES = [
    (0.5, 4.0),
    (-0.3, 2.0),
    (1.0, 10.0),
    (0.4, 0.5),
]

_LOOKAHEAD_MISTAKES = [
    (lambda e, r: 2.0 * abs(e) * r,
     "That is L_d^2: from 1 / R = 2 |offset| / L_d^2 you get L_d^2 = 2 |offset| R; take the "
     "square root."),
    (lambda e, r: math.sqrt(abs(e) * r),
     "The factor 2 is missing: kappa = 2 y_r / L_d^2, so L_d^2 = 2 |offset| R."),
    (lambda e, r: math.sqrt(2.0 * abs(e) / r),
     "The radius and the curvature are swapped: R = 1 / kappa, and 1 / R = 2 |offset| / L_d^2 "
     "gives L_d^2 = 2 |offset| R (a wider turn needs a LONGER lookahead)."),
    (_along_path,
     "That is x_r, how far ahead along the path the lookahead point lies. L_d is its distance "
     "from the robot, sqrt(x_r^2 + y_r^2), with y_r = -offset."),
    (_no_abs,
     "For a robot on the right of the path (offset < 0) you took the root of a negative number. "
     "The offset's sign only says which way the robot turns; the lookahead is a distance: "
     "use |offset|."),
    (lambda e, r: -math.sqrt(2.0 * abs(e) * r),
     "Right size, wrong sign: a lookahead distance is positive whichever side the path is on."),
    (lambda e, r: math.sqrt(2.0) * r,
     "Only the radius went in: L_d depends on how far the robot is from the path, "
     "L_d = sqrt(2 |offset| R)."),
]


@exercise("09", 4)
def check_lookahead_for_radius(fn) -> Feedback:
    """Check ``fn(offset, radius)``: the lookahead that turns a robot back to a straight path on ``radius``.

    Parameters
    ----------
    fn : callable
        The learner's ``my_lookahead(offset, radius)``: ``L_d`` in m for a robot
        ``offset`` m to the left of a straight path (negative: to the right),
        facing along it, that should turn on an arc of radius ``radius`` m.

    Returns
    -------
    Feedback
        Compared with ``sqrt(2 |offset| radius)`` on both sides of the path; a
        pass also reports the radius that :func:`lfteach.pure_pursuit.find_lookahead`
        and :func:`lfteach.pure_pursuit.pure_pursuit_curvature` command with it
        (:func:`lookahead_radius_run`).

    Examples
    --------
    >>> print(check_lookahead_for_radius(lambda e, r: (2 * abs(e) * r) ** 0.5).message)  # doctest: +ELLIPSIS
    matches L_d = sqrt(2 |offset| R) on all 4 cases... a right turn of radius 4 m...
    >>> fb = check_lookahead_for_radius(lambda e, r: 2 * abs(e) * r)
    >>> fb.status, fb.message.splitlines()[-1][:14]
    ('incorrect', 'That is L_d^2:')
    """
    name = "the lookahead for a turn of a given radius"
    no_abs = _LOOKAHEAD_MISTAKES[4][1]

    def guarded(offset, radius):
        # math.sqrt of a negative number raises instead of giving NaN: name the mistake all the same
        try:
            return fn(offset, radius)
        except ValueError as exc:
            if offset < 0 and "domain" in str(exc):
                raise ValueError(f"{exc}.\n{no_abs}") from None
            raise

    fb = check_function(
        guarded if callable(fn) else fn, _lookahead_for_radius, _LOOKAHEAD_CASES, name=name,
        rtol=1e-6, atol=1e-9,
        diagnose=_or_else(diagnose_by_variants(_LOOKAHEAD_MISTAKES, rtol=1e-6, atol=1e-12),
                          "The lookahead point is on the path, so y_r = -offset. Put that into "
                          "kappa = 2 y_r / L_d^2 with |kappa| = 1 / radius and solve for L_d."),
    )
    if not fb.ok:
        return fb
    offset, radius = _LOOKAHEAD_CASES[0]
    L = _lookahead_for_radius(offset, radius)
    try:
        turn = lookahead_radius_run(offset, L)
        side = "right" if turn < 0 else "left"
        run = f"a {side} turn of radius {abs(turn):.3g} m"
    except Exception:  # the run only illustrates; the closed form decided
        run = "the same radius"
    return fb._replace(message=(
        f"matches L_d = sqrt(2 |offset| R) on all {len(_LOOKAHEAD_CASES)} cases, on both sides of "
        f"the path. A robot {offset:g} m left of paths.straight() with L_d = {L:.3g} m: "
        f"find_lookahead and pure_pursuit_curvature command {run}, as asked."
    ))
