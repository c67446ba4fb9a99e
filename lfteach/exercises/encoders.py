"""Checks for the exercises of notebook 05 (wheel encoders, erratum 2).

* :func:`check_input_jacobian`: ``V(x, dt, r, b) = df/d[omega_l, omega_r]``,
  the input Jacobian of design (a);
* :func:`check_encoder_model`: ``h_enc(x, r, b)`` on the augmented state
  ``[x, y, theta, v, omega]`` (design b);
* :func:`check_encoder_jacobian`: ``H_enc(x, r, b)`` against finite differences
  of the library's ``h_enc``, with a hint for each entry that learners get wrong.

Examples
--------
>>> from lfteach.sensors import encoder_input_jacobian, encoder_jacobian, encoder_model
>>> check_input_jacobian(encoder_input_jacobian).status
'correct'
>>> check_encoder_jacobian(encoder_jacobian).status
'correct'
>>> def todo(x, r, b):
...     raise NotImplementedError
>>> check_encoder_model(todo).status
'not attempted'
"""

from __future__ import annotations

import numpy as np

from lfteach.exercises import Feedback, check_function, check_jacobian_attempt
from lfteach.sensors import encoder_input_jacobian, encoder_model

__all__ = ["check_encoder_jacobian", "check_encoder_model", "check_input_jacobian"]


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-9, atol=1e-12))


def _input_cases():
    rng = np.random.default_rng(505)
    cases = [(np.array([1.0, 2.0, 0.6]), 0.1, 0.05, 0.30)]
    for _ in range(4):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, float(rng.uniform(0.02, 0.5)), float(rng.uniform(0.03, 0.1)),
                      float(rng.uniform(0.2, 0.6))))
    return cases


def _diagnose_input(got, expected, args) -> str | None:
    dt = args[1]
    E = np.asarray(expected, dtype=float)
    G = np.asarray(got, dtype=float)
    if G.shape != E.shape:
        return None
    if _close(G[:2], E[:2]) and _close(G[2], -E[2]):
        return ("the heading row has the wrong sign: the right wheel turning faster turns the robot "
                "left (counter-clockwise), so d theta / d omega_r = +r dt / b.")
    if _close(G, E / dt):
        return "dt is missing: V says how far one step moves the pose per rad/s of wheel speed."
    if _close(G[:2], 2 * E[:2]) and _close(G[2], E[2]):
        return "the forward speed is v = r (omega_l + omega_r) / 2: each wheel contributes r / 2, not r."
    if _close(G[:2], E[:2]) and (_close(G[2], 2 * E[2]) or _close(G[2], E[2] / 2)):
        return "the turn rate is omega = r (omega_r - omega_l) / b: the heading row is -+ r dt / b."
    if _close(G[:2], E[[1, 0]]) and not _close(E[0], E[1]):
        return ("cos and sin are swapped: moving forward changes x by v cos(theta) dt "
                "and y by v sin(theta) dt.")
    return None


def check_input_jacobian(V) -> Feedback:
    """Check ``V(x, dt, r, b) -> (3, 2)``, the Jacobian of Eq. (2) with respect to the wheel speeds.

    Parameters
    ----------
    V : callable
        ``V(x (3,), dt, r, b) -> ndarray (3, 2)``: columns ``omega_l``, ``omega_r``.

    Returns
    -------
    Feedback
    """
    return check_function(V, encoder_input_jacobian, _input_cases(), name="input Jacobian V",
                          diagnose=_diagnose_input,
                          what="V = G W (pose by body velocity, body velocity by wheel speed) at five poses.")


R_WHEEL, B_WHEEL = 0.05, 0.30


def _model_cases():
    rng = np.random.default_rng(5050)
    cases = [(np.array([3.0, 4.0, 1.0, 0.0, 0.0]), R_WHEEL, B_WHEEL),       # parked: still wheels
             (np.array([3.0, 4.0, 0.2, 1.0, 0.5]), R_WHEEL, B_WHEEL)]       # turning left
    for _ in range(3):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-1, 1)])
        cases.append((x, float(rng.uniform(0.03, 0.1)), float(rng.uniform(0.2, 0.6))))
    return cases


def _diagnose_model(got, expected, args) -> str | None:
    x, r, b = args
    G, E = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    v, w = x[3], x[4]
    if G.shape == E.shape and _close(G[::-1], E):
        return ("left and right are swapped: turning left (omega > 0) the left wheel is the slower one, "
                "omega_l = (v - omega b/2) / r.")
    if _close(G, E * r):
        return "h gives the wheels' angular speeds (rad/s): divide the rim speed v -+ omega b/2 by r."
    if _close(G, [(v - w * b) / r, (v + w * b) / r]):
        return "each wheel is b/2 from the centre, not b: omega_l = (v - omega b/2) / r."
    if abs(x[3]) < 1e-12 and abs(x[4]) < 1e-12 and not _close(G, 0.0 * E):
        return ("this robot is parked (v = omega = 0), so its wheels are still, whatever its heading: "
                "h must not depend on theta (that was the mistake of the printed Eq. 8).")
    return None


def check_encoder_model(h_enc) -> Feedback:
    """Check ``h_enc(x, r, b)``: wheel speeds from the augmented state (design b).

    Parameters
    ----------
    h_enc : callable
        ``h_enc(x (5,), r, b) -> ndarray (2,)``, ``[omega_l, omega_r]`` in rad/s
        for ``x = [x, y, theta, v, omega]``.

    Returns
    -------
    Feedback
    """
    return check_function(h_enc, encoder_model, _model_cases(), name="encoder model h_enc",
                          diagnose=_diagnose_model,
                          what="[(v - omega b/2)/r, (v + omega b/2)/r] for a parked, a turning and three "
                               "random robots.")


_STATE_NAMES = ("x", "y", "theta", "v", "omega")
_THETA_HINT = ("the wheel speeds do not depend on the heading, so this column is zero: "
               "an entry here is exactly the mistake of the printed Eq. (8).")
_HINTS = {
    (0, 2): _THETA_HINT,
    (1, 2): _THETA_HINT,
    (0, 0): "the wheel speeds do not depend on the position: the x column is zero.",
    (1, 1): "the wheel speeds do not depend on the position: the y column is zero.",
    (0, 3): "d omega_l / d v = 1 / r: one more m/s of forward speed turns each wheel 1/r rad/s faster.",
    (1, 3): "d omega_r / d v = 1 / r: one more m/s of forward speed turns each wheel 1/r rad/s faster.",
    (0, 4): "d omega_l / d omega = -b / (2 r): turning left (omega > 0) slows the left wheel down.",
    (1, 4): "d omega_r / d omega = +b / (2 r): turning left (omega > 0) speeds the right wheel up.",
}


def check_encoder_jacobian(H_enc) -> Feedback:
    """Check ``H_enc(x, r, b) -> (2, 5)`` against finite differences of the library's ``h_enc``.

    Parameters
    ----------
    H_enc : callable
        ``H_enc(x (5,), r, b) -> ndarray (2, 5)``.

    Returns
    -------
    Feedback
    """
    rng = np.random.default_rng(5005)
    points = [np.array([3.0, 4.0, 1.0, 0.8, 0.4])]
    points += [np.array([*rng.uniform(0, 50, 2), rng.uniform(-3, 3), rng.uniform(-1.5, 1.5),
                         rng.uniform(-1, 1)]) for _ in range(3)]
    return check_jacobian_attempt(
        H_enc, encoder_model, points, name="encoder Jacobian H_enc", args=(R_WHEEL, B_WHEEL),
        output_names=("omega_l", "omega_r"), input_names=_STATE_NAMES, hints=_HINTS,
    )
