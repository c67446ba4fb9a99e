"""Checks for the exercises of notebook 05 (wheel encoders, erratum 2).

* :func:`check_input_jacobian`: ``V(x, dt, r, b) = df/d[omega_l, omega_r]``,
  the input Jacobian of design (a);
* :func:`check_encoder_model`: ``h_enc(x, r, b)`` on the augmented state
  ``[x, y, theta, v, omega]`` (design b);
* :func:`check_encoder_jacobian`: ``H_enc(x, r, b)`` against finite differences
  of the library's ``h_enc``, with a hint for each entry that learners get wrong;
* :func:`check_input_jacobian_unequal` (transfer): ``V(x, dt, r_l, r_r, b)`` for
  a robot whose two wheels have different radii, an odometry the notebook did
  not work;
* :func:`check_input_jacobian_gyro` (transfer): ``V(x, dt, r) -> (3, 3)`` for a
  robot that takes its speed from the encoders and its turn rate from a gyro,
  ``u = [omega_l, omega_r, omega_g]``.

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

from lfteach.exercises import (
    Feedback,
    NotAttempted,
    call_attempt,
    check_function,
    check_jacobian_attempt,
    incorrect,
    mistake_diagnosis,
    not_attempted,
)
from lfteach.progress import exercise
from lfteach.sensors import encoder_input_jacobian, encoder_model

__all__ = [
    "check_encoder_jacobian",
    "check_encoder_model",
    "check_input_jacobian",
    "check_input_jacobian_gyro",
    "check_input_jacobian_unequal",
]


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
    if _close(G, _body_velocity_jacobian(args[0], dt)):
        return _WRT_V_OMEGA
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


_WRT_V_OMEGA = ("that is G = df/d[v, omega], the Jacobian with respect to the body velocities (notebook 03). "
                "The encoders read the wheel speeds, so V = df/d[omega_l, omega_r] = G W, with "
                "W = d[v, omega]/d[omega_l, omega_r], the radii and the wheel base in it.")


def _body_velocity_jacobian(x, dt) -> np.ndarray:
    """G = df/d[v, omega] of Eq. (2) at the pose x (3,)."""
    c, s = np.cos(x[2]), np.sin(x[2])
    return np.array([[c * dt, 0.0], [s * dt, 0.0], [0.0, dt]])


@exercise("05", 1)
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


@exercise("05", 2)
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


@exercise("05", 3)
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


# ---------------------------------------------------------------- transfer: wheels of two sizes


def _input_jacobian_unequal(x, dt, r_l, r_r, b) -> np.ndarray:
    """V = G W for v = (r_l omega_l + r_r omega_r) / 2, omega = (r_r omega_r - r_l omega_l) / b."""
    W = np.array([[r_l / 2, r_r / 2], [-r_l / b, r_r / b]])
    return _body_velocity_jacobian(x, dt) @ W


def _unequal_cases():
    rng = np.random.default_rng(5055)
    cases = [(np.array([1.0, 2.0, 0.6]), 0.1, 0.05, 0.06, 0.30)]      # a spare wheel, 1 cm larger
    for _ in range(4):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        r_l, r_r = rng.uniform(0.03, 0.1, 2)
        cases.append((x, float(rng.uniform(0.02, 0.5)), float(r_l), float(r_r), float(rng.uniform(0.2, 0.6))))
    return cases


def _unequal_variants():
    ref = _input_jacobian_unequal

    def sign_flip(x, dt, r_l, r_r, b):
        V = ref(x, dt, r_l, r_r, b)
        V[2] *= -1
        return V

    def whole_radius(x, dt, r_l, r_r, b):
        V = ref(x, dt, r_l, r_r, b)
        V[:2] *= 2
        return V

    def cos_sin_swapped(x, dt, r_l, r_r, b):
        return ref(x, dt, r_l, r_r, b)[[1, 0, 2]]

    one_r = ("with two different wheels there is no single r: the left column carries r_l and the right "
             "column r_r, because omega_l moves the left rim at r_l omega_l and omega_r the right at "
             "r_r omega_r.")
    return [
        (lambda x, dt, r_l, r_r, b: ref(x, dt, r_r, r_l, b),
         "the radii are swapped: column 0 is the left wheel, so it carries r_l (v = (r_l omega_l + "
         "r_r omega_r) / 2), and column 1 carries r_r."),
        (lambda x, dt, r_l, r_r, b: encoder_input_jacobian(x, dt, (r_l + r_r) / 2, b), one_r),
        (lambda x, dt, r_l, r_r, b: encoder_input_jacobian(x, dt, r_l, b), one_r),
        (lambda x, dt, r_l, r_r, b: encoder_input_jacobian(x, dt, r_r, b), one_r),
        (lambda x, dt, r_l, r_r, b: _body_velocity_jacobian(x, dt), _WRT_V_OMEGA),
        (sign_flip, "the heading row has the wrong sign: omega = (r_r omega_r - r_l omega_l) / b, so the "
                    "right wheel turns the robot left: d theta / d omega_r = +r_r dt / b."),
        (lambda x, dt, r_l, r_r, b: ref(x, dt, r_l, r_r, b) / dt,
         "dt is missing: V says how far one step moves the pose per rad/s of wheel speed."),
        (whole_radius, "the forward speed is v = (r_l omega_l + r_r omega_r) / 2: each wheel contributes "
                       "half its rim speed, r_l / 2 and r_r / 2."),
        (cos_sin_swapped, "cos and sin are swapped: moving forward changes x by v cos(theta) dt and y by "
                          "v sin(theta) dt."),
    ]


@exercise("05", 4)
def check_input_jacobian_unequal(V) -> Feedback:
    """Check ``V(x, dt, r_l, r_r, b) -> (3, 2)`` for wheels of different radii ``r_l != r_r``.

    With ``v = (r_l omega_l + r_r omega_r) / 2`` and ``omega = (r_r omega_r - r_l
    omega_l) / b`` in Eq. (2), ``V = G W`` with ``W = [[r_l/2, r_r/2], [-r_l/b,
    r_r/b]]``. Five cases with their own radii, so a matrix written out for one
    robot fails; the named mistakes are swapped radii, a single radius, the
    Jacobian with respect to ``[v, omega]``, the heading row's sign, a missing
    ``dt``, whole radii for halves, and cos/sin swapped. Never raises.

    Parameters
    ----------
    V : callable
        ``V(x (3,), dt (s), r_l (m), r_r (m), b (m)) -> ndarray (3, 2)``: columns
        ``omega_l``, ``omega_r``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_input_jacobian_unequal(_input_jacobian_unequal).status
    'correct'
    >>> check_input_jacobian_unequal(lambda x, dt, r_l, r_r, b: encoder_input_jacobian(x, dt, r_l, b)).status
    'incorrect'
    """
    cases = _unequal_cases()
    return check_function(
        V, _input_jacobian_unequal, cases, name="input Jacobian V, two wheel sizes",
        diagnose=mistake_diagnosis(V, cases, _input_jacobian_unequal, _unequal_variants()),
        what="V = G W with the left wheel's r_l and the right wheel's r_r, for five robots.",
    )


# ------------------------------------------------------------- transfer: a gyro for the heading


_GYRO_WHEELS = ("the heading now comes from the gyro alone: omega = omega_g, so the wheel speeds do not turn "
                "the robot in this model, d theta / d omega_l = d theta / d omega_r = 0 (the wheel base b "
                "is not in V at all).")


def _input_jacobian_gyro(x, dt, r) -> np.ndarray:
    """V = G W for v = r (omega_l + omega_r) / 2 from the encoders and omega = omega_g from a gyro."""
    W = np.array([[r / 2, r / 2, 0.0], [0.0, 0.0, 1.0]])
    return _body_velocity_jacobian(x, dt) @ W


def _gyro_cases():
    rng = np.random.default_rng(5500)
    cases = [(np.array([1.0, 2.0, 0.6]), 0.1, 0.05)]
    for _ in range(4):
        x = np.array([*rng.uniform(0, 50, 2), rng.uniform(-np.pi, np.pi)])
        cases.append((x, float(rng.uniform(0.02, 0.5)), float(rng.uniform(0.03, 0.1))))
    return cases


def _gyro_variants():
    ref = _input_jacobian_gyro
    wheels = _GYRO_WHEELS

    def with_wheel_heading(keep_gyro):
        def V(x, dt, r):
            M = ref(x, dt, r)
            M[2, :2] = [-r / B_WHEEL * dt, r / B_WHEEL * dt]
            if not keep_gyro:
                M[2, 2] = 0.0
            return M
        return V

    def whole_radius(x, dt, r):
        M = ref(x, dt, r)
        M[:2] *= 2
        return M

    return [
        (with_wheel_heading(True), wheels),
        (with_wheel_heading(False), wheels),
        (lambda x, dt, r: ref(x, dt, r) / dt,
         "dt is missing: V says how far one step moves the pose per unit of each reading."),
        (lambda x, dt, r: np.column_stack([ref(x, dt, r)[:, :2], [0.0, 0.0, 1.0]]),
         "dt is missing in the gyro's column: one step turns the robot by omega_g dt, so "
         "d theta / d omega_g = dt."),
        (whole_radius, "the forward speed is v = r (omega_l + omega_r) / 2: each wheel contributes "
                       "r / 2, not r."),
        (lambda x, dt, r: ref(x, dt, r)[[1, 0, 2]],
         "cos and sin are swapped: moving forward changes x by v cos(theta) dt and y by v sin(theta) dt."),
    ]


@exercise("05", 5)
def check_input_jacobian_gyro(V) -> Feedback:
    """Check ``V(x, dt, r) -> (3, 3)``: Eq. (2) with ``v`` from the encoders and ``omega`` from a gyro.

    The input is ``u = [omega_l, omega_r, omega_g]``; ``V = G W`` with ``W =
    [[r/2, r/2, 0], [0, 0, 1]]``. Named mistakes: a heading row still taken from
    the wheels, the gyro's column left out (a 3x2 answer), ``dt`` missing (in all
    of V or in the gyro's entry), ``r`` for ``r / 2``, cos and sin swapped, and an
    answer written out for one case. Never raises.

    Parameters
    ----------
    V : callable
        ``V(x (3,), dt (s), r (m)) -> ndarray (3, 3)``: columns ``omega_l``,
        ``omega_r``, ``omega_g``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_input_jacobian_gyro(_input_jacobian_gyro).status
    'correct'
    >>> check_input_jacobian_gyro(lambda x, dt, r: _input_jacobian_gyro(x, dt, r)[:, :2]).status
    'incorrect'
    """
    name = "input Jacobian V with a gyro"
    cases = _gyro_cases()
    try:
        first = np.asarray(call_attempt(V, *cases[0]), dtype=float)
    except NotAttempted:
        return not_attempted(name)
    except Exception:  # check_function below reports what went wrong, with the case
        first = None
    if first is not None and first.shape == (3, 2):
        x, dt, r = cases[0]
        return incorrect(name, f"for x = {x.tolist()}, dt = {dt}, r = {r} your V has shape (3, 2); it needs "
                               "(3, 3): one column per reading, and the gyro's omega_g is the third. A 3x2 V "
                               "is the wheels-only V of the notebook, or G = df/d[v, omega].")
    by_variant = mistake_diagnosis(V, cases, _input_jacobian_gyro, _gyro_variants())

    def diagnose(got, expected, args):
        g = np.asarray(got, dtype=float)
        gyro_entry_ok = g.shape == (3, 3) and (_close(g[2, 2], expected[2, 2]) or g[2, 2] == 0.0)
        if gyro_entry_ok and _close(g[:2], expected[:2]) and g[2, 0] != 0 and _close(g[2, 0], -g[2, 1]):
            return _GYRO_WHEELS                 # -r/b dt and +r/b dt, whatever b the learner took
        return by_variant(got, expected, args)

    return check_function(V, _input_jacobian_gyro, cases, name=name, diagnose=diagnose,
                          what="V = G W with W = [[r/2, r/2, 0], [0, 0, 1]] at five poses and time steps.")
