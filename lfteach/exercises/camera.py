"""Checks for the exercises of notebook 06 (the camera, Eqs. 14-21).

* :func:`check_camera_model`: ``h(x, leader_xy) -> [d, alpha]`` with the
  bearing wrapped (Eq. 14, erratum 4);
* :func:`check_camera_jacobian`: its Jacobian (Eqs. 15-20) against finite
  differences, naming the entry that is off and, for ``d alpha / d x``, the
  mistake of the printed Eq. (18) (erratum 1);
* :func:`check_bearing_residual`: ``z - h(x)`` with the bearing wrapped (Eq. 21,
  erratum 4).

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
from lfteach.exercises import Feedback, check_function, check_jacobian_attempt
from lfteach.sensors import camera_model, camera_residual

__all__ = ["JACOBIAN_LEADER", "check_bearing_residual", "check_camera_jacobian", "check_camera_model"]


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-9, atol=1e-9))


def _model_cases():
    rng = np.random.default_rng(606)
    cases = [
        (np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0])),        # the 3-4-5 triangle
        (np.array([10.0, 10.0, -3.0]), np.array([13.0, 10.5])),   # atan2 - theta > pi: needs the wrap
        (np.array([10.0, 10.0, 2.5]), np.array([7.0, 11.0])),     # leader behind-left: quadrant II
        (np.array([20.0, 5.0, 1.2]), np.array([17.0, 1.0])),      # quadrant III
    ]
    for _ in range(3):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, x[:2] + rng.uniform(-8, 8, 2)))
    return cases


def _diagnose_model(got, expected, args) -> str | None:
    x, lead = args
    g, e = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    if g.shape != (2,):
        return None
    dx, dy = lead[0] - x[0], lead[1] - x[1]
    th = x[2]
    if _close(g[0], e[0]):
        a = g[1]
        if _close(wrap_angle(a), e[1]):
            return ("the bearing is not wrapped: atan2(dy, dx) - theta can leave [-pi, pi); "
                    "wrap it (erratum 4), e.g. with lfteach.angles.wrap_angle.")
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
]


def _diagnose_residual(got, expected, args) -> str | None:
    z, zp = (np.asarray(a, dtype=float) for a in args)
    g = np.asarray(got, dtype=float)
    if _close(g, z - zp):
        return ("the bearing difference is not wrapped: two bearings on either side of +/-pi are close, "
                "but their plain difference is almost 2 pi (erratum 4: Eq. 21 as printed).")
    if _close(g, wrap_angle(z - zp)):
        return "only the bearing is an angle: wrap alpha - alpha_pred, but leave the range difference alone."
    if _close(g, -np.asarray(expected)):
        return "the innovation is measured minus predicted: z - h(x) (Eq. 21)."
    return None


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
