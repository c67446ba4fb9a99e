"""Checks for the exercises of notebook 04 (the GPS update, Eqs. 9-13).

* :func:`check_innovation_covariance`: the value ``S = H P H^T + R`` for
  :data:`P_EXERCISE` and :data:`R_EXERCISE` (Eq. 10);
* :func:`check_kalman_gain`: a function ``gain(P, H, R) -> K`` (Eq. 11);
* :func:`check_joseph`: a function ``joseph(P, K, H, R) -> P_new``, the Joseph
  form of Eq. (13) (erratum 5), tested with gains that are *not* optimal;
* :func:`check_compass_update` (transfer): ``compass_update(x, P, z, sigma) ->
  (x_new, P_new)``, Eqs. (9)-(13) for a sensor the notebook did not work, a
  compass measuring the heading alone, ``h(x) = theta``, across the +/-pi cut;
* :func:`check_beacon_jacobian` (transfer): ``H(x, beacon) -> (1, 3)``, the
  Jacobian of a range-only beacon, ``h(x) = ||p - b||``, the course's first
  nonlinear measurement model.

Each returns a :class:`lfteach.exercises.Feedback` naming the known mistake it sees.

Examples
--------
>>> import numpy as np
>>> check_innovation_covariance(None).status
'not attempted'
>>> H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
>>> check_innovation_covariance(H @ P_EXERCISE @ H.T + R_EXERCISE).status
'correct'
"""

from __future__ import annotations

import numpy as np

from lfteach import ekf
from lfteach.angles import wrap_angle
from lfteach.ekf import joseph_update
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    attempted,
    call_attempt,
    check_function,
    check_jacobian_cases,
    correct,
    format_value,
    incorrect,
    mistake_diagnosis,
    not_attempted,
)
from lfteach.progress import exercise
from lfteach.sensors import camera_jacobian, gps_jacobian, noise_covariance

__all__ = [
    "P_EXERCISE",
    "R_EXERCISE",
    "beacon_range",
    "check_beacon_jacobian",
    "check_compass_update",
    "check_innovation_covariance",
    "check_joseph",
    "check_kalman_gain",
    "compass_model",
]

#: The predicted covariance of the S exercise (m^2, m^2, rad^2; m rad off the diagonal).
P_EXERCISE = np.array([[0.30, 0.05, 0.02], [0.05, 0.20, -0.01], [0.02, -0.01, 0.04]])
#: The GPS noise of the S exercise: 0.5 m on each axis.
R_EXERCISE = noise_covariance(0.5, 0.5)

_H_GPS = gps_jacobian(np.zeros(3))


def _close(a, b) -> bool:
    try:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    except (TypeError, ValueError):
        return False
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-9, atol=1e-12))


@exercise("04", 1)
def check_innovation_covariance(S) -> Feedback:
    """Check ``S = H P H^T + R`` (Eq. 10) for :data:`P_EXERCISE`, :data:`R_EXERCISE` and the GPS ``H``.

    Parameters
    ----------
    S : array_like, shape (2, 2), or None
        The learner's answer; None while not attempted.

    Returns
    -------
    Feedback
    """
    name = "S = H P H^T + R"
    if not attempted(S):
        return not_attempted(name, "Replace ``None`` with your S, run the cell, then run this check again.")
    P, R, H = P_EXERCISE, R_EXERCISE, _H_GPS
    expected = H @ P @ H.T + R
    try:
        got = np.asarray(S, dtype=float)
    except (TypeError, ValueError):
        return incorrect(name, f"S must be a 2x2 array of numbers, got {S!r}")
    if got.shape != (2, 2):
        hint = (" That is the size of P: project it onto the measurement with H first, H P H^T."
                if got.shape == (3, 3) else "")
        return incorrect(name, f"S has shape {got.shape}; it has one row and column per measured "
                               f"component, so for a GPS fix it is 2x2.{hint}")
    if _close(got, expected):
        return correct(name, f"S = {np.round(expected, 4).tolist()}: the predicted position spread plus the "
                             "fix noise.")
    known = [
        (H @ P @ H.T, "R is missing: S is the spread of the whole innovation, the prediction's part H P H^T "
                      "plus the fix's own noise R."),
        (H @ P @ H.T + np.sqrt(R), "R holds variances: for 0.5 m of noise it is 0.5**2 = 0.25 on the "
                                   "diagonal, not 0.5."),
        (R, "H P H^T is missing: the prediction's uncertainty adds to the fix noise."),
        (H @ P @ H.T - R, "R is added, not subtracted: two independent errors add their variances."),
    ]
    msg = f"expected {np.round(expected, 4).tolist()}, got {np.round(got, 4).tolist()}."
    for value, hint in known:
        if _close(got, value):
            return incorrect(name, f"{msg}\n{hint}")
    return incorrect(name, msg + "\nCompute H @ P @ H.T + R with the H of Eq. (7).")


def _gain_cases():
    rng = np.random.default_rng(404)
    cases = [(P_EXERCISE, _H_GPS, R_EXERCISE)]
    x = np.array([10.0, 12.0, 0.4])
    H_cam = camera_jacobian(x, [13.0, 16.0])         # a measurement that is not just the position
    cases.append((P_EXERCISE, H_cam, noise_covariance(0.05, np.radians(1.0))))
    for _ in range(3):
        A = rng.standard_normal((3, 3))
        P = A @ A.T + 0.1 * np.eye(3)
        cases.append((P, _H_GPS, noise_covariance(*rng.uniform(0.2, 1.0, 2))))
    return cases


def _reference_gain(P, H, R):
    S = H @ P @ H.T + R
    return P @ H.T @ np.linalg.inv(S)


def _diagnose_gain(got, expected, args) -> str | None:
    P, H, R = args
    S = H @ P @ H.T + R
    known = [
        (P @ H.T @ np.linalg.inv(R), "you divided by R; divide by the whole innovation covariance "
                                     "S = H P H^T + R (Eq. 11), or the fix is trusted too much."),
        (H.T @ np.linalg.inv(S), "P is missing in front: K = P H^T S^-1."),
        (P @ H.T @ S, "S must be inverted: K = P H^T S^-1 (np.linalg.inv(S), or solve)."),
        (P @ H.T @ np.linalg.inv(H @ P @ H.T), "S is missing R: S = H P H^T + R."),
    ]
    for value, hint in known:
        if _close(got, value):
            return hint
    if not _close(H, _H_GPS) and _close(got, _reference_gain(P, _H_GPS, R)):
        return ("your function ignores the H it is given: this is the gain of the GPS H = [[1, 0, 0], "
                "[0, 1, 0]] (P[:, :2] and P[:2, :2] written out), but this case is a camera, whose H is "
                "not a selection of x and y. Compute S = H @ P @ H.T + R and K = P @ H.T @ inv(S) from "
                "the argument H.")
    return None


@exercise("04", 2)
def check_kalman_gain(gain) -> Feedback:
    """Check a learner's ``gain(P, H, R) -> K = P H^T (H P H^T + R)^-1`` (Eqs. 10-11).

    Tested with the GPS ``H`` and a camera ``H`` (where ``H`` is not a
    selection of the state), shape ``(3, 2)`` expected.

    Parameters
    ----------
    gain : callable
        ``gain(P (3, 3), H (2, 3), R (2, 2)) -> K (3, 2)``.

    Returns
    -------
    Feedback
    """
    return check_function(gain, _reference_gain, _gain_cases(), name="Kalman gain K", diagnose=_diagnose_gain,
                          what="K = P H^T S^-1 on the GPS, a camera and three random cases.")


def _joseph_cases():
    cases = []
    for c, (P, H, R) in zip((0.5, 1.7, 0.8, 1.3, 1.0), _gain_cases(), strict=True):
        cases.append((P, c * _reference_gain(P, H, R), H, R))      # c != 1: not the optimal gain
    return cases


def _diagnose_joseph(got, expected, args) -> str | None:
    P, K, H, R = args
    A = np.eye(3) - K @ H
    known = [
        (A @ P, "that is the short form of Eq. (13), (I - K H) P. It is right only for the optimal gain, "
                "and these test gains are not optimal: use (I - K H) P (I - K H)^T + K R K^T."),
        (A @ P @ A.T, "the K R K^T term is missing: the fix's noise, passed through the gain, adds to "
                      "the posterior uncertainty."),
        (A.T @ P @ A + K @ R @ K.T, "the transposes are on the wrong side: (I - K H) P (I - K H)^T, "
                                    "as in F P F^T."),
        (A @ P @ A.T - K @ R @ K.T, "K R K^T is added, not subtracted."),
    ]
    for value, hint in known:
        if _close(got, value):
            return hint
    return None


@exercise("04", 3)
def check_joseph(joseph) -> Feedback:
    """Check a learner's Joseph-form update ``joseph(P, K, H, R)`` (Eq. 13, erratum 5).

    The test gains are ``c K_opt`` with ``c`` in 0.5 ... 1.7, so the short form
    ``(I - K H) P`` fails (and is named) while the Joseph form passes.

    Parameters
    ----------
    joseph : callable
        ``joseph(P (3, 3), K (3, 2), H (2, 3), R (2, 2)) -> P_new (3, 3)``.

    Returns
    -------
    Feedback
    """
    return check_function(joseph, joseph_update, _joseph_cases(), name="Joseph form",
                          diagnose=_diagnose_joseph,
                          what="(I - K H) P (I - K H)^T + K R K^T for five gains, optimal and not.")


# ------------------------------------------------------------------- transfer exercises
#
# ---------------------------------------------------------------------- a compass, h(x) = theta


def compass_model(x) -> np.ndarray:
    """A compass reads the heading alone: ``h(x) = [theta]`` (rad), shape ``(..., 1)``.

    >>> compass_model([3.0, 4.0, 0.5])
    array([0.5])
    """
    return np.asarray(x, dtype=float)[..., 2:3]


def _compass_jacobian(x) -> np.ndarray:
    return np.broadcast_to(np.array([[0.0, 0.0, 1.0]]), (*np.shape(x)[:-1], 1, 3)).copy()


def _angle_residual(z, z_pred):
    return wrap_angle(np.subtract(z, z_pred))


def _compass_reference(x, P, z, sigma):
    res = ekf.update(x, P, [z], compass_model, _compass_jacobian, [[sigma**2]], residual=_angle_residual)
    return res.x, res.P


def _update_with(x, P, y, R, *, wrap_heading=True, heading_only=False):
    """Eqs. (10)-(13) for the compass with a given innovation ``y`` and noise ``R`` (for the variants)."""
    H, R = np.array([[0.0, 0.0, 1.0]]), np.array([[R]])
    S = H @ P @ H.T + R
    K = P @ H.T / S[0, 0]
    if heading_only:
        K = K * np.array([[0.0], [0.0], [1.0]])
    x_new = x + K[:, 0] * y
    if wrap_heading:
        x_new[2] = wrap_angle(x_new[2])
    A = np.eye(3) - K @ H
    return x_new, A @ P @ A.T + K @ R @ K.T


def _compass_cases():
    rng = np.random.default_rng(4040)
    P1 = np.array([[0.30, 0.05, 0.06], [0.05, 0.20, -0.04], [0.06, -0.04, 0.09]])
    cases = [
        (np.array([10.0, 5.0, 0.3]), P1, 0.45, 0.1),              # an ordinary reading
        (np.array([4.0, -2.0, 3.1]), P_EXERCISE, -3.12, 0.05),    # across the cut: the residual is +0.06
        (np.array([0.0, 1.0, -3.05]), P1, 3.0, 0.2),              # across it the other way
    ]
    for _ in range(2):
        A = rng.standard_normal((3, 3))
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, 0.1 * (A @ A.T) + 0.05 * np.eye(3), float(wrap_angle(x[2] + rng.uniform(-0.5, 0.5))),
                      float(rng.uniform(0.03, 0.3))))
    return cases


def _compass_x_variants():
    return [
        (lambda x, P, z, s: _update_with(x, P, z - x[2], s**2)[0],
         "the residual z - theta is not wrapped: here the reading and the heading sit on either side of "
         "+/-pi, close together, but their plain difference is almost 2 pi. Wrap it, wrap_angle(z - x[2]) "
         "(erratum 4), as every angular residual."),
        (lambda x, P, z, s: _update_with(x, P, wrap_angle(z - x[2]), s)[0],
         "R holds a variance: for a compass of sigma rad it is sigma**2, not sigma."),
        (lambda x, P, z, s: _update_with(x, P, wrap_angle(x[2] - z), s**2)[0],
         "the innovation has the wrong sign: it is measured minus predicted, y = z - h(x) (Eq. 9)."),
        (lambda x, P, z, s: _update_with(x, P, wrap_angle(z - x[2]), s**2, heading_only=True)[0],
         "only the heading was corrected: K = P H^T S^-1 has three rows, and through P[0:2, 2] a "
         "heading reading corrects x and y too (as a GPS fix corrects the heading)."),
        (lambda x, P, z, s: _update_with(x, P, wrap_angle(z - x[2]), s**2, wrap_heading=False)[0],
         "the corrected heading has left [-pi, pi): wrap x_new[2] after the update, as ekf.update does."),
    ]


def _compass_P_variants():
    H = np.array([[0.0, 0.0, 1.0]])
    return [
        (lambda x, P, z, s: P,
         "P_new is the prior: the update shrinks the covariance too, (I - K H) P (I - K H)^T + K R K^T."),
        (lambda x, P, z, s: (np.eye(3) - (P @ H.T / (P[2, 2] + s**2)) @ H) @ P
         @ (np.eye(3) - (P @ H.T / (P[2, 2] + s**2)) @ H).T,
         "the K R K^T term of the Joseph form is missing."),
    ]


@exercise("04", 4)
def check_compass_update(compass_update) -> Feedback:
    """Check ``compass_update(x, P, z, sigma) -> (x_new, P_new)``: Eqs. (9)-(13) with ``h(x) = theta``.

    The reference is :func:`lfteach.ekf.update` with :func:`compass_model`, its
    ``H = [[0, 0, 1]]``, ``R = [[sigma**2]]`` and the wrapped residual. The cases
    include readings across the +/-pi cut, where an unwrapped residual is almost
    2 pi, and a corrected heading that must be wrapped back. Never raises.

    Parameters
    ----------
    compass_update : callable
        ``compass_update(x (3,), P (3, 3), z (float, rad), sigma (float, rad))``
        returning the pair ``x_new (3,), P_new (3, 3)``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_compass_update(_compass_reference).status
    'correct'
    >>> print(check_compass_update(None).status)
    not attempted
    """
    name = "compass update"
    cases = _compass_cases()
    for args in cases:
        where = f"for x = {format_value(args[0])}, z = {args[2]:.4g} rad, sigma = {args[3]:.4g} rad"
        try:
            out = call_attempt(compass_update, *args)
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
            return incorrect(name, f"{where} it raised {type(exc).__name__}: {exc}")
        try:
            x_got, P_got = (np.asarray(a, dtype=float) for a in out)
        except (TypeError, ValueError):
            return incorrect(name, f"{where} it returned {out!r}; return two things, x_new (3,) and "
                                   "P_new (3, 3): return x_new, P_new")
        for i, (part, got, variants) in enumerate((("x_new", x_got, _compass_x_variants()),
                                                   ("P_new", P_got, _compass_P_variants()))):
            expected = _compass_reference(*args)[i]
            if got.shape != expected.shape:
                return incorrect(name, f"{where} {part} has shape {got.shape}; expected {expected.shape}.")
            if not np.allclose(got, expected, rtol=1e-9, atol=1e-12):
                diagnose = mistake_diagnosis(_part(compass_update, i), cases,
                                                   _part(_compass_reference, i), variants)
                hint = diagnose(got, expected, args) or (
                    "Write the lines of the GPS update with H = [[0, 0, 1]], R = [[sigma**2]] and "
                    "y = wrap_angle(z - x[2]).")
                return incorrect(name, f"{where} expected {part} = {format_value(expected)}, "
                                       f"got {format_value(got)}.\n{hint}")
    return correct(name, f"matches ekf.update with h(x) = theta on all {len(cases)} cases, two of them "
                         "across the +/-pi cut.")


def _part(fn, i):
    """The ``i``-th of the things ``fn`` returns, as a function of the same arguments."""
    def part(*args):
        return call_attempt(fn, *args)[i]
    return part


# ---------------------------------------------------------------------- a range-only beacon


def beacon_range(x, beacon) -> np.ndarray:
    """The range from a beacon at ``beacon (2,)`` to the robot, ``h(x) = [||p - b||]`` (m), shape (..., 1).

    >>> beacon_range([3.0, 4.0, 0.5], [0.0, 0.0])
    array([5.])
    """
    x, b = np.asarray(x, dtype=float), np.asarray(beacon, dtype=float)
    return np.hypot(x[..., 0] - b[..., 0], x[..., 1] - b[..., 1])[..., None]


def _beacon_reference(x, b):
    dx, dy = x[0] - b[0], x[1] - b[1]
    d = np.hypot(dx, dy)
    return np.array([[dx / d, dy / d, 0.0]])


def _beacon_cases():
    rng = np.random.default_rng(4004)
    cases = [(np.array([3.0, 4.0, 0.5]), np.array([0.0, 0.0])),        # 3-4-5: d = 5
             (np.array([12.0, 7.0, -2.0]), np.array([20.0, 1.0])),     # the beacon ahead-right of the map
             (np.array([-5.0, 9.0, 3.0]), np.array([-2.0, 15.0]))]
    for _ in range(2):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, x[:2] + rng.uniform(-20, 20, 2)))
    return cases


def _beacon_variants():
    def row(fn):
        def H(x, b):
            dx, dy = x[0] - b[0], x[1] - b[1]
            return np.array([fn(dx, dy, np.hypot(dx, dy))], dtype=float)
        return H

    return [
        (row(lambda dx, dy, d: [-dx / d, -dy / d, 0.0]),
         "the sign is flipped: the range grows as the robot moves away from the beacon, so "
         "d d / d x = (x - x_b) / d, with x - x_b from the beacon to the robot."),
        (row(lambda dx, dy, d: [2 * dx, 2 * dy, 0.0]),
         "that is the derivative of d**2 = (x - x_b)**2 + (y - y_b)**2; the sensor measures d = sqrt(...), "
         "so the chain rule divides by 2 d: (x - x_b) / d."),
        (row(lambda dx, dy, d: [dx / d**2, dy / d**2, 0.0]),
         "divide by d, not d**2: d sqrt(q) / dq = 1 / (2 sqrt(q)). (A bearing's derivatives have d**2, a "
         "range's have d.)"),
        (row(lambda dx, dy, d: [dy / d, dx / d, 0.0]),
         "x and y are swapped: column 0 is d d / d x = (x - x_b) / d, column 1 d d / d y = (y - y_b) / d."),
        (row(lambda dx, dy, d: [dx / d, dy / d, 1.0]),
         "the range from a beacon does not depend on the heading: the theta column is 0."),
        (row(lambda dx, dy, d: [dx / d, dy / d, -1.0]),
         "the range from a beacon does not depend on the heading: the theta column is 0."),
    ]


@exercise("04", 5)
def check_beacon_jacobian(H) -> Feedback:
    """Check ``H(x, beacon) -> (1, 3)``, the Jacobian of :func:`beacon_range`, against finite differences.

    Five robot poses, each with its own beacon, so an ``H`` written out for one
    geometry fails; a known mistake (a flipped sign, the derivative of ``d**2``,
    ``d**2`` for ``d``, swapped columns, a heading entry) is named. Never raises.

    Parameters
    ----------
    H : callable
        ``H(x (3,), beacon (2,)) -> ndarray (1, 3)``, columns ``x, y, theta``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_beacon_jacobian(_beacon_reference).status
    'correct'
    >>> check_beacon_jacobian(lambda x, b: -_beacon_reference(x, b)).status
    'incorrect'
    """
    return check_jacobian_cases(
        H, beacon_range, _beacon_reference, _beacon_cases(), _beacon_variants(),
        name="beacon Jacobian H", output_names=("d",), input_names=("x", "y", "theta"),
        what="agrees with central finite differences of ||p - b|| at five poses, each with its own beacon.",
        shape_hint=("H has one row per measured number and one column per state entry: a range is one "
                    "number and the state is [x, y, theta], so H is 1x3, np.array([[..., ..., ...]])."),
        where=lambda beacon: f"with the beacon at {format_value(beacon)}",
    )
