"""Checks for the exercises of notebook 04 (the GPS update, Eqs. 9-13).

* :func:`check_innovation_covariance`: the value ``S = H P H^T + R`` for
  :data:`P_EXERCISE` and :data:`R_EXERCISE` (Eq. 10);
* :func:`check_kalman_gain`: a function ``gain(P, H, R) -> K`` (Eq. 11);
* :func:`check_joseph`: a function ``joseph(P, K, H, R) -> P_new``, the Joseph
  form of Eq. (13) (erratum 5), tested with gains that are *not* optimal.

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

from lfteach.ekf import joseph_update
from lfteach.exercises import Feedback, attempted, check_function, correct, incorrect, not_attempted
from lfteach.sensors import camera_jacobian, gps_jacobian, noise_covariance

__all__ = ["P_EXERCISE", "R_EXERCISE", "check_innovation_covariance", "check_joseph", "check_kalman_gain"]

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
    return None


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
