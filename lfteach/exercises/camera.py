"""Checks for the exercises of notebook 06 (the camera, Eqs. 14-21).

* :func:`check_camera_model`: ``h(x, leader_xy) -> [d, alpha]`` with the
  bearing wrapped (Eq. 14, erratum 4);
* :func:`check_camera_jacobian`: its Jacobian (Eqs. 15-20) against finite
  differences, naming the entry that is off and, for ``d alpha / d x``, the
  mistake of the printed Eq. (18) (erratum 1);
* :func:`check_bearing_residual`: ``z - h(x)`` with the bearing wrapped (Eq. 21,
  erratum 4);
* :func:`check_offset_camera_jacobian` (transfer): the Jacobian of a camera
  mounted ``a`` metres ahead of the axle (:func:`offset_camera_model`), whose
  heading column is new;
* :func:`check_marker_jacobian` (transfer): the Jacobian of a camera that reports
  the robot ahead as a position in the follower's frame (:func:`marker_model`).

Examples
--------
>>> from lfteach.sensors import camera_jacobian, camera_model, camera_residual
>>> check_camera_model(camera_model).status, check_camera_jacobian(camera_jacobian).status
('correct', 'correct')
>>> check_bearing_residual(lambda z, zp: np.subtract(z, zp)).status      # not wrapped
'incorrect'
"""

from __future__ import annotations

import numpy as np

from lfteach.angles import wrap_angle
from lfteach.exercises import (
    Feedback,
    check_function,
    check_jacobian_attempt,
    check_jacobian_cases,
    format_value,
)
from lfteach.progress import exercise
from lfteach.sensors import camera_jacobian, camera_model, camera_residual

__all__ = [
    "JACOBIAN_LEADER",
    "check_bearing_residual",
    "check_camera_jacobian",
    "check_camera_model",
    "check_marker_jacobian",
    "check_offset_camera_jacobian",
    "marker_model",
    "offset_camera_model",
]


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-9, atol=1e-9))


def _model_cases():
    rng = np.random.default_rng(606)
    cases = [
        (np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0])),        # the 3-4-5 triangle
        (np.array([5.0, 5.0, 0.5]), np.array([8.0, 3.0])),        # a bearing in (-pi, 0): right, not wrapped
        (np.array([10.0, 10.0, -3.0]), np.array([13.0, 10.5])),   # atan2 - theta > pi: needs the wrap
        (np.array([10.0, 10.0, 2.5]), np.array([7.0, 11.0])),     # leader behind-left: quadrant II
        (np.array([20.0, 5.0, 1.2]), np.array([17.0, 1.0])),      # quadrant III
    ]
    for _ in range(3):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, x[:2] + rng.uniform(-8, 8, 2)))
    return cases


_ZERO_TO_TWO_PI = ("a leader to the right has a negative bearing, not one near 2 pi. Wrap with "
                   "lfteach.angles.wrap_angle, not % (2 pi).")
_NOT_WRAPPED = ("the bearing is not wrapped: atan2(dy, dx) - theta can leave [-pi, pi); "
                "wrap it (erratum 4), e.g. with lfteach.angles.wrap_angle.")


def _diagnose_model(got, expected, args) -> str | None:
    x, lead = args
    g, e = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    if g.shape != (2,):
        return None
    dx, dy = lead[0] - x[0], lead[1] - x[1]
    th = x[2]
    if _close(g[0], e[0]):
        a = g[1]
        raw = np.arctan2(dy, dx) - th
        zero_to_two_pi = _close(a, np.mod(e[1], 2 * np.pi))
        if _close(a, raw) and zero_to_two_pi:       # the two mistakes give the same number here
            return f"{_NOT_WRAPPED}\nOr is it wrapped to [0, 2 pi)? {_ZERO_TO_TWO_PI}"
        if _close(a, raw):
            return _NOT_WRAPPED
        if zero_to_two_pi:
            return f"the bearing is wrapped to [0, 2 pi) instead of [-pi, pi): {_ZERO_TO_TWO_PI}"
        if _close(wrap_angle(np.radians(a)), e[1]):
            return ("the bearing is in degrees: the filter works in radians (np.arctan2 returns radians; "
                    "do not convert with np.degrees except for printing).")
        if _close(wrap_angle(a), e[1]):
            return _NOT_WRAPPED
        if _close(wrap_angle(a), wrap_angle(np.arctan2(dx, dy) - th)):
            return "atan2 takes (dy, dx), y first: np.arctan2(dy, dx)."
        if _close(wrap_angle(a), wrap_angle(np.arctan2(dy, dx))):
            return ("the bearing is measured in the follower's frame: subtract its heading theta "
                    "from the direction atan2(dy, dx).")
        if dx < 0 and _close(wrap_angle(a), wrap_angle(np.arctan(dy / dx) - th)):
            return "use atan2(dy, dx), not atan(dy / dx): atan loses the quadrant when dx < 0."
        if _close(wrap_angle(a), wrap_angle(e[1] + np.pi)):
            return ("the bearing points the wrong way: dx = x_l - x and dy = y_l - y go from the "
                    "follower to the leader.")
    if _close(g[0], dx * dx + dy * dy):
        return "d is the distance, the square root of dx**2 + dy**2 (np.hypot(dx, dy))."
    return None


@exercise("06", 1)
def check_camera_model(h) -> Feedback:
    """Check ``h(x, leader_xy) -> [d, alpha]`` (Eq. 14) with alpha wrapped to [-pi, pi).

    Parameters
    ----------
    h : callable
        ``h(x (3,), leader_xy (2,)) -> ndarray (2,)``: range in m, bearing in rad.

    Returns
    -------
    Feedback
    """
    return check_function(h, camera_model, _model_cases(), name="camera model h", diagnose=_diagnose_model,
                          what="range and wrapped bearing in all four quadrants and across +/-pi.")


#: The leader position used by :func:`check_camera_jacobian`, m.
JACOBIAN_LEADER = np.array([25.0, 26.0])

_DALPHA_DX = ("d alpha / d x = (y_l - y) / d^2. Differentiate atan2(dy, dx) with respect to x again: "
              "dx = x_l - x, so d(dx)/dx = -1 (the printed Eq. 18 gets this sign wrong, erratum 1).")
_DALPHA_DY = ("d alpha / d y = (x - x_l) / d^2: differentiate atan2(dy, dx) with respect to y, "
              "with d(dy)/dy = -1.")
_DD = ("d d / d x = (x - x_l) / d and d d / d y = (y - y_l) / d: moving towards the leader "
       "shortens the range.")
_HINTS = {
    (1, 0): _DALPHA_DX,
    (1, 1): _DALPHA_DY,
    (0, 0): _DD,
    (0, 1): _DD,
    (0, 2): "the range does not depend on the heading: d d / d theta = 0.",
    (1, 2): "d alpha / d theta = -1: turning left by some angle moves the leader right by the same angle.",
}


@exercise("06", 2)
def check_camera_jacobian(H) -> Feedback:
    """Check ``H(x, leader_xy) -> (2, 3)`` (Eqs. 15-20) against finite differences of the camera model.

    The follower poses all have ``dy != 0`` (a leader straight ahead along +x
    would hide the sign error of Eq. 18), and one sees the leader behind it.

    Parameters
    ----------
    H : callable
        ``H(x (3,), leader_xy (2,)) -> ndarray (2, 3)``, rows ``d, alpha``,
        columns ``x, y, theta``.

    Returns
    -------
    Feedback
    """
    points = [np.array([20.0, 22.0, 0.3]), np.array([28.0, 21.0, 2.0]),
              np.array([31.0, 30.0, 0.5]),            # leader behind: bearing near +/-pi
              np.array([22.0, 29.0, -1.0])]
    return check_jacobian_attempt(
        H, camera_model, points, name="camera Jacobian H", args=(JACOBIAN_LEADER,),
        angular_outputs=(1,), output_names=("d", "alpha"), input_names=("x", "y", "theta"), hints=_HINTS,
    )


_RESIDUAL_CASES = [
    (np.array([3.0, -np.pi + 0.01]), np.array([2.9, np.pi - 0.01])),   # across the cut
    (np.array([2.0, 0.3]), np.array([2.2, 0.1])),                       # nothing special
    (np.array([8.0, 3.1]), np.array([2.0, -3.1])),                      # a range difference above pi
    (np.array([5.0, -3.0]), np.array([5.0, 3.0])),
    (np.array([4.5, 0.1]), np.array([4.0, 0.4])),                       # a negative bearing difference
    (np.array([3.0, 1.0]), np.array([3.4, 0.8])),                       # a negative range difference
]


def _diagnose_residual(got, expected, args) -> str | None:
    z, zp = (np.asarray(a, dtype=float) for a in args)
    g = np.asarray(got, dtype=float)
    if _close(g, z - zp):
        return ("the bearing difference is not wrapped: two bearings on either side of +/-pi are close, "
                "but their plain difference is almost 2 pi (erratum 4: Eq. 21 as printed).")
    if _close(g, wrap_angle(z - zp)):
        return "only the bearing is an angle: wrap alpha - alpha_pred, but leave the range difference alone."
    e = np.asarray(expected, dtype=float)
    if _close(g, -e):
        flipped = "the innovation is measured minus predicted: z - h(x) (Eq. 21)."
        return flipped + (" Or is it an absolute value? Keep the sign." if np.all(e < 0) else "")
    absolute = ("this is an absolute value: the sign of the residual says which way to correct (a leader "
                "measured further away than predicted moves the estimate away from it, one measured nearer "
                "moves it closer; an absolute value always pushes the same way), so keep it: d - d_pred, "
                "and wrap(alpha - alpha_pred), negative when the leader is further right than predicted.")
    if any(_close(g, a) for a in (np.abs(e), [abs(e[0]), e[1]], [e[0], abs(e[1])])):
        return absolute
    if any(_close(g, a) for a in (np.abs(z - zp), [z[0] - zp[0], abs(z[1] - zp[1])])):
        return f"{absolute}\nAnd the bearing difference is not wrapped (erratum 4)."
    return None


@exercise("06", 3)
def check_bearing_residual(residual) -> Feedback:
    """Check ``residual(z, z_pred) -> [d - d_pred, wrap(alpha - alpha_pred)]`` (Eq. 21, erratum 4).

    Parameters
    ----------
    residual : callable
        ``residual(z (2,), z_pred (2,)) -> ndarray (2,)``.

    Returns
    -------
    Feedback
    """
    return check_function(residual, camera_residual, _RESIDUAL_CASES, name="wrapped residual",
                          diagnose=_diagnose_residual,
                          what="range difference as is, bearing difference wrapped, across the +/-pi cut.")


# --------------------------------------------------------- transfer: a camera ahead of the axle


def offset_camera_model(x, leader_xy, a) -> np.ndarray:
    """Range and bearing (Eq. 14) seen from a camera ``a`` metres ahead of the axle.

    The camera sits at ``c = (x + a cos(theta), y + a sin(theta))`` and looks
    along the heading: ``d = ||l - c||``, ``alpha = wrap(atan2(l_y - c_y, l_x -
    c_x) - theta)``. With ``a = 0`` it is :func:`lfteach.sensors.camera_model`.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        The follower's pose (m, m, rad); its ``(x, y)`` is the middle of the axle.
    leader_xy : array_like, shape (..., 2)
        The robot ahead, m.
    a : float
        How far the camera sits ahead of the axle, m (negative: behind it).

    Returns
    -------
    ndarray, shape (..., 2)
        ``[d, alpha]`` in m and rad.

    Examples
    --------
    >>> offset_camera_model([0.0, 0.0, 0.0], [3.5, 4.0], 0.5)
    array([5.        , 0.92729522])
    """
    x = np.asarray(x, dtype=float)
    th = x[..., 2]
    cam = np.stack([x[..., 0] + a * np.cos(th), x[..., 1] + a * np.sin(th), th], axis=-1)
    return camera_model(cam, leader_xy)


def _offset_reference(x, leader_xy, a):
    c, s = np.cos(x[2]), np.sin(x[2])
    dx, dy = leader_xy[0] - (x[0] + a * c), leader_xy[1] - (x[1] + a * s)
    q = dx * dx + dy * dy
    d = np.sqrt(q)
    ddx, ddy = a * s, -a * c                      # d(dx)/d theta, d(dy)/d theta: the lever arm
    return np.array([[-dx / d, -dy / d, (dx * ddx + dy * ddy) / d],
                     [dy / q, -dx / q, (dx * ddy - dy * ddx) / q - 1.0]])


def _offset_cases():
    return [
        (np.array([20.0, 22.0, 0.3]), np.array([25.0, 26.0]), 0.25),
        (np.array([28.0, 21.0, 2.0]), np.array([25.0, 26.0]), 0.40),
        (np.array([10.0, 5.0, -2.5]), np.array([7.0, 1.0]), 0.30),       # leader behind-right
        (np.array([31.0, 30.0, 0.5]), np.array([25.0, 26.0]), -0.15),    # a camera behind the axle
        (np.array([3.0, -4.0, 1.2]), np.array([2.0, 1.0]), 0.60),
    ]


def _camera_pose(x, a):
    return np.array([x[0] + a * np.cos(x[2]), x[1] + a * np.sin(x[2]), x[2]])


def _offset_variants():
    ref = _offset_reference

    def lever_flipped(x, lead, a):
        # the theta column is the axle's [0, -1] plus the lever-arm terms: flip only those
        H = ref(x, lead, a)
        return _with_theta(H, 2 * np.array([0.0, -1.0]) - H[:, 2])

    def no_minus_one(x, lead, a):
        H = ref(x, lead, a)
        H[1, 2] += 1.0
        return H

    def printed_18(x, lead, a):
        H = ref(x, lead, a)
        H[1, 0] *= -1
        return H

    return [
        (lambda x, lead, a: camera_jacobian(x, lead),
         "that is the Jacobian of a camera on the axle (Eqs. 15-20). Here the line of sight starts at the "
         "camera, Delta x = x_l - (x + a cos(theta)), Delta y = y_l - (y + a sin(theta)), and turning the "
         "robot swings the camera round the axle, which adds to the theta column."),
        (lambda x, lead, a: camera_jacobian(_camera_pose(x, a), lead),
         _THETA_COLUMN),
        (lambda x, lead, a: _with_theta(camera_jacobian(x, lead), ref(x, lead, a)[:, 2]),
         "the x and y columns use the axle's line of sight: measure Delta x and Delta y from the camera, "
         "at (x + a cos(theta), y + a sin(theta)), in every column."),
        (lever_flipped,
         "the lever-arm terms of the theta column have the wrong sign: Delta x = x_l - x - a cos(theta), so "
         "d(Delta x)/d theta = +a sin(theta) and d(Delta y)/d theta = -a cos(theta)."),
        (no_minus_one,
         "the -1 of Eq. (20) is missing from d alpha / d theta: alpha = atan2(Delta y, Delta x) - theta, "
         "and the lever arm only adds to it."),
        (printed_18,
         "d alpha / d x has the sign of the printed Eq. (18) (erratum 1): it is +Delta y / q."),
    ]


_THETA_COLUMN = ("the theta column is still the axle camera's [0, -1]: turning the robot swings the camera "
                 "round the axle, so Delta x and Delta y change with theta too (d(Delta x)/d theta = "
                 "a sin(theta), d(Delta y)/d theta = -a cos(theta)): both the range and the bearing get a "
                 "lever-arm term.")


def _with_theta(H, column):
    H = np.array(H, dtype=float)
    H[:, 2] = column
    return H


@exercise("06", 4)
def check_offset_camera_jacobian(H) -> Feedback:
    """Check ``H(x, leader_xy, a) -> (2, 3)``, the Jacobian of :func:`offset_camera_model`.

    Five poses around their leaders with offsets from -0.15 to 0.6 m, all with
    ``Delta y != 0``. Named mistakes: the axle camera's Jacobian, the axle's
    ``[0, -1]`` kept as the theta column, the axle's line of sight in the x and
    y columns, the lever arm's sign, the -1 of Eq. (20) dropped, the printed
    Eq. (18), and an answer written out for one case. Never raises.

    Parameters
    ----------
    H : callable
        ``H(x (3,), leader_xy (2,), a (m)) -> ndarray (2, 3)``, rows ``d, alpha``,
        columns ``x, y, theta``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_offset_camera_jacobian(_offset_reference).status
    'correct'
    >>> check_offset_camera_jacobian(lambda x, lead, a: camera_jacobian(x, lead)).status
    'incorrect'
    """
    return check_jacobian_cases(
        H, offset_camera_model, _offset_reference, _offset_cases(), _offset_variants(),
        name="off-centre camera Jacobian H", angular_outputs=(1,), output_names=("d", "alpha"),
        input_names=("x", "y", "theta"),
        what="agrees with central finite differences at five poses, cameras 0.15 m behind to 0.6 m ahead.",
        shape_hint="H has a row per measured number (d, alpha) and a column per state entry: 2x3.",
        where=lambda lead, a: f"with the leader at {format_value(lead)} and the camera {a:g} m ahead",
    )


# ---------------------------------------------- transfer: a camera that reports a position


def marker_model(x, leader_xy) -> np.ndarray:
    """The robot ahead as a position in the follower's frame: ``[x_r, y_r]`` (m, ahead and to the left).

    ``x_r = cos(theta) Delta x + sin(theta) Delta y``, ``y_r = -sin(theta) Delta x +
    cos(theta) Delta y``: the line of sight ``[Delta x, Delta y]`` turned by ``-theta``.
    What a camera reading a marker on the robot ahead reports; no angle in it to wrap.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        The follower's pose (m, m, rad).
    leader_xy : array_like, shape (..., 2)
        The robot ahead, m.

    Returns
    -------
    ndarray, shape (..., 2)

    Examples
    --------
    >>> marker_model([1.0, 1.0, np.pi / 2], [0.0, 4.0]).round(12)     # 3 m ahead, 1 m to the left
    array([3., 1.])
    """
    x, lead = np.asarray(x, dtype=float), np.asarray(leader_xy, dtype=float)
    dx, dy = lead[..., 0] - x[..., 0], lead[..., 1] - x[..., 1]
    c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def _marker_reference(x, leader_xy):
    c, s = np.cos(x[2]), np.sin(x[2])
    x_r, y_r = marker_model(x, leader_xy)
    return np.array([[-c, -s, y_r], [s, -c, -x_r]])


def _marker_cases():
    rng = np.random.default_rng(6060)
    cases = [(np.array([20.0, 22.0, 0.3]), np.array([25.0, 26.0])),
             (np.array([10.0, 10.0, 2.5]), np.array([7.0, 11.0])),
             (np.array([20.0, 5.0, -1.2]), np.array([17.0, 1.0]))]
    for _ in range(2):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, x[:2] + rng.uniform(-8, 8, 2)))
    return cases


def _marker_variants():
    ref = _marker_reference

    def block(fn):
        def H(x, lead):
            c, s = np.cos(x[2]), np.sin(x[2])
            M = ref(x, lead)
            M[:, :2] = fn(c, s)
            return M
        return H

    def theta(fn):
        def H(x, lead):
            x_r, y_r = marker_model(x, lead)
            return _with_theta(ref(x, lead), fn(x_r, y_r))
        return H

    def rotated_the_other_way(x, lead):
        c, s = np.cos(x[2]), np.sin(x[2])
        dx, dy = lead[0] - x[0], lead[1] - x[1]
        return np.array([[-c, s, -s * dx - c * dy], [-s, -c, c * dx - s * dy]])

    transposed = ("the rotation is transposed: the line of sight is turned into the follower's frame by "
                  "-theta, x_r = cos(theta) Delta x + sin(theta) Delta y, y_r = -sin(theta) Delta x + "
                  "cos(theta) Delta y; so d x_r / d y = -sin(theta) and d y_r / d x = +sin(theta).")
    return [
        (block(lambda c, s: [[-c, s], [-s, -c]]), transposed),
        (rotated_the_other_way, transposed),
        (block(lambda c, s: [[c, s], [-s, c]]),
         "the x and y columns have the wrong sign: Delta x = x_l - x, so d(Delta x)/dx = -1 and "
         "d(Delta y)/dy = -1; a follower that moves towards the leader sees it come nearer."),
        (theta(lambda x_r, y_r: [0.0, 0.0]),
         "the theta column is not zero: when the follower turns, the leader moves across its view even if "
         "nobody moves on the map."),
        (theta(lambda x_r, y_r: [-y_r, x_r]),
         "the theta column has the wrong sign: turning left (theta up) moves a leader straight ahead to the "
         "follower's right (y_r down): d y_r / d theta = -x_r, d x_r / d theta = +y_r."),
    ]


@exercise("06", 5)
def check_marker_jacobian(H) -> Feedback:
    """Check ``H(x, leader_xy) -> (2, 3)``, the Jacobian of :func:`marker_model`, against finite differences.

    Named mistakes: the rotation transposed (in the x and y columns, or in the
    whole model), the sign of the x and y columns, a zero theta column, its
    sign, and an answer written out for one case. Never raises.

    Parameters
    ----------
    H : callable
        ``H(x (3,), leader_xy (2,)) -> ndarray (2, 3)``, rows ``x_r, y_r``,
        columns ``x, y, theta``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_marker_jacobian(_marker_reference).status
    'correct'
    """
    return check_jacobian_cases(
        H, marker_model, _marker_reference, _marker_cases(), _marker_variants(),
        name="marker camera Jacobian H", output_names=("x_r", "y_r"), input_names=("x", "y", "theta"),
        what="agrees with central finite differences at five poses, leaders all round.",
        shape_hint="H has a row per measured number (x_r, y_r) and a column per state entry: 2x3.",
        where=lambda lead: f"with the leader at {format_value(lead)}",
    )
