"""Checks for the exercises of notebook 03 (EKF prediction, Eqs. 3-4).

* :func:`check_motion_jacobian`: the learner's ``F = df/dx`` of Eq. (2), against
  central finite differences of :func:`lfteach.kinematics.unicycle_step`;
* :func:`check_predict_step`: one prediction step driven by noisy encoders,
  ``(x, P) -> (f(x, u), F P F^T + V M V^T)``, against :func:`lfteach.ekf.predict`;
* :func:`check_det_without_noise`: ``det P`` after many steps with ``Q = 0``;
* :func:`check_car_jacobian`: ``F`` of another model, a car-like robot whose state
  ``[x, y, theta, v]`` carries its speed, against central finite differences;
* :func:`check_speed_noise_Q`: ``Q = V M V^T`` for encoder noise that grows with the
  wheel speed, ``M = diag((kappa omega_l)^2, (kappa omega_r)^2)``.

Examples
--------
>>> from lfteach.kinematics import unicycle_jacobian_x
>>> check_motion_jacobian(unicycle_jacobian_x).status
'correct'
>>> def flipped(x, u, dt):
...     F = unicycle_jacobian_x(x, u, dt)
...     F[0, 2] = -F[0, 2]
...     return F
>>> print(check_motion_jacobian(flipped).message)
at x = [1. , 2. , 0.6]: d x' / d theta is wrong (entry [0, 2]): yours 0.0677571, finite differences ...
x' = x + v cos(theta) dt, and d cos(theta) / d theta = -sin(theta): the entry is -v sin(theta) dt. ...
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lfteach.angles import angle_diff, wrap_angle
from lfteach.ekf import predict
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    attempted,
    call_attempt,
    check_function,
    check_jacobian_attempt,
    check_value,
    correct,
    diagnose_by_variants,
    format_value,
    incorrect,
    known_mistake,
    matches,
    not_attempted,
)
from lfteach.kinematics import unicycle_jacobian_u, unicycle_jacobian_x, unicycle_step, wheel_jacobian
from lfteach.progress import exercise
from lfteach.sensors import encoder_process_noise, encoder_to_body

__all__ = [
    "DET_EXERCISE_P0",
    "check_car_jacobian",
    "check_det_without_noise",
    "check_motion_jacobian",
    "check_predict_step",
    "check_speed_noise_Q",
]

# ------------------------------------------------------------------ F, the Jacobian of Eq. (2)
_JACOBIAN_POINTS = [[1.0, 2.0, 0.6], [-3.0, 0.5, 2.4], [0.0, 0.0, -1.2], [2.0, -1.0, 3.1]]
_JACOBIAN_ARGS = [(np.array([1.2, 0.4]), 0.1), (np.array([-0.7, 1.5]), 0.25)]
_ZERO_ROW = ("theta' = theta + omega dt does not depend on x or y, so this entry is 0. If the matrix "
             "looks transposed: row i is output i (x', y', theta'), column j is input j (x, y, theta).")
_ZERO_XY = ("x' does not depend on y, nor y' on x: this entry is 0 (each new coordinate contains only "
            "its own old value, plus a term in theta).")
_JACOBIAN_HINTS = {
    (0, 2): "x' = x + v cos(theta) dt, and d cos(theta) / d theta = -sin(theta): the entry is "
            "-v sin(theta) dt. (A flipped sign here is the most common slip.)",
    (1, 2): "y' = y + v sin(theta) dt, and d sin(theta) / d theta = cos(theta): the entry is "
            "+v cos(theta) dt.",
    (0, 0): "x' contains x once, with coefficient 1: d x' / d x = 1.",
    (1, 1): "y' contains y once, with coefficient 1: d y' / d y = 1.",
    (2, 2): "theta' = theta + omega dt: d theta' / d theta = 1 (omega does not depend on theta).",
    (2, 0): _ZERO_ROW,
    (2, 1): _ZERO_ROW,
    (0, 1): _ZERO_XY,
    (1, 0): _ZERO_XY,
}


def _with_heading_column(first, second) -> Callable:
    """F of Eq. (2) with its heading column replaced, ``first(v, omega, theta, dt)`` on row 0 and
    ``second(...)`` on row 1: the known wrong versions of the two entries that are not 0 or 1."""
    def F(x, u, dt):
        out = unicycle_jacobian_x(x, u, dt)
        v, w, th = float(u[0]), float(u[1]), float(x[2])
        out[0, 2] = first(v, w, th, dt) if first is not None else out[0, 2]
        out[1, 2] = second(v, w, th, dt) if second is not None else out[1, 2]
        return out
    return F


_OMEGA_FOR_V = ("omega is where v belongs: x' = x + v cos(theta) dt and y' = y + v sin(theta) dt contain v, "
                "not omega, so the heading column is -v sin(theta) dt and +v cos(theta) dt (u = [v, omega]: "
                "v is u[0]). omega enters only theta' = theta + omega dt, whose row is [0, 0, 1].")
def _minus_omega_sin(v, w, th, dt):
    return -w * np.sin(th) * dt


def _omega_cos(v, w, th, dt):
    return w * np.cos(th) * dt


_MOTION_JACOBIAN_MISTAKES = [
    (_with_heading_column(_minus_omega_sin, _omega_cos), _OMEGA_FOR_V),
    (_with_heading_column(_minus_omega_sin, None), _OMEGA_FOR_V),
    (_with_heading_column(None, _omega_cos), _OMEGA_FOR_V),
    (_with_heading_column(lambda v, w, th, dt: w * np.sin(th) * dt, _omega_cos),
     _OMEGA_FOR_V + " (The sign of d x' / d theta is flipped as well.)"),
    (_with_heading_column(lambda v, w, th, dt: -v * np.sin(th), lambda v, w, th, dt: v * np.cos(th)),
     "dt is missing from the heading column: in one step x' moves by v cos(theta) dt, so d x' / d theta "
     "= -v sin(theta) dt (and d y' / d theta = v cos(theta) dt)."),
    (_with_heading_column(lambda v, w, th, dt: -v * np.cos(th) * dt,
                          lambda v, w, th, dt: v * np.sin(th) * dt),
     "sin and cos are swapped in the heading column: d cos(theta) / d theta = -sin(theta) and "
     "d sin(theta) / d theta = cos(theta), so the column is [-v sin(theta) dt, v cos(theta) dt, 1]."),
    (_with_heading_column(lambda v, w, th, dt: -v * np.cos(th) * dt, None),
     "d x' / d theta holds cos where sin belongs: d cos(theta) / d theta = -sin(theta), so the entry is "
     "-v sin(theta) dt."),
]


def _jacobian_feedback(fn, model, cases, *, name, shape, angular_outputs, output_names, input_names,
                       hints, mistakes, shape_hints=None, context=None) -> Feedback:
    """Check a learner's Jacobian at each ``(x, args)`` of ``cases``, naming known wrong matrices.

    The learner's matrix is compared with central finite differences of ``model`` (through
    :func:`lfteach.exercises.check_jacobian_attempt`). Where it differs, each ``(wrong, message)``
    of ``mistakes`` is evaluated at the same point; a whole wrong matrix that matches is named
    (a mistake that spreads over several entries, such as omega in place of v, is then named as
    itself, not as one wrong entry). Otherwise the entry hints of ``hints`` apply. Never raises.
    """
    context = context or (lambda args: "")
    first_args = cases[0][1]
    for x, args in cases:
        x = np.array(x, dtype=float)
        ctx = context(args)
        at = f"at x = {format_value(x)}" + (f", {ctx}," if ctx else "")
        prefix = "" if args is first_args or not ctx else f"{ctx}: "
        try:
            J = call_attempt(fn, x.copy(), *[a.copy() if isinstance(a, np.ndarray) else a for a in args])
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:
            return incorrect(name, f"{at} it raised {type(exc).__name__}: {exc}")
        try:
            J = np.array(J, dtype=float)
        except (TypeError, ValueError):
            return incorrect(name, f"{at} it returned {J!r}, which is not a matrix of numbers; "
                                   f"return an array of shape {shape}.")
        if J.shape != shape:
            extra = (shape_hints or {}).get(J.shape, "")
            msg = (f"{at} the Jacobian has shape {J.shape}; expected shape {shape} (one row per output, "
                   "one column per state entry).")
            return incorrect(name, msg + (f"\n{extra}" if extra else ""))
        common = {"name": name, "args": tuple(args), "angular_outputs": angular_outputs,
                  "output_names": output_names, "input_names": input_names}
        fb = check_jacobian_attempt(lambda *_, J=J: J, model, [x], **common)
        if fb.ok:
            continue
        known = None
        for wrong, message in mistakes:
            try:
                if matches(J, wrong(x, *args), rtol=1e-6, atol=1e-12):
                    known = message
                    break
            except Exception:  # a variant that cannot be evaluated here names nothing
                continue
        if known is None:
            fb = check_jacobian_attempt(lambda *_, J=J: J, model, [x], hints=hints, **common)
            return fb._replace(message=prefix + fb.message)
        return incorrect(name, f"{prefix}{fb.message}\n{known}")
    return correct(name, "")


@exercise("03", 1)
def check_motion_jacobian(fn: Callable) -> Feedback:
    """Check ``fn(x, u, dt) -> F``, the 3x3 Jacobian of the Euler step with respect to the pose.

    Parameters
    ----------
    fn : callable
        The learner's Jacobian: ``x = [x, y, theta]`` (m, m, rad), ``u = [v, omega]``
        (m/s, rad/s), ``dt`` in s; returns an array of shape (3, 3).

    Returns
    -------
    Feedback
        Names the wrong entry (and whether its sign is flipped), with a hint on
        how to differentiate it; checked at 4 poses for 2 different inputs. Whole
        wrong matrices are named as what they are: omega in place of v, a missing
        ``dt``, sin and cos swapped (a transposed matrix is named by
        :func:`lfteach.exercises.check_jacobian_attempt`).
    """
    name = "motion_jacobian"
    cases = [(x, args) for args in _JACOBIAN_ARGS for x in _JACOBIAN_POINTS]
    fb = _jacobian_feedback(
        fn, unicycle_step, cases, name=name, shape=(3, 3), angular_outputs=(2,),
        output_names=("x'", "y'", "theta'"), input_names=("x", "y", "theta"), hints=_JACOBIAN_HINTS,
        mistakes=_MOTION_JACOBIAN_MISTAKES,
        shape_hints={(3, 2): "A 3x2 matrix is G = df/du, the Jacobian with respect to u = [v, omega]; F "
                             "differentiates with respect to the pose."},
        context=lambda args: f"with u = {format_value(args[0])}, dt = {args[1]}",
    )
    if not fb.ok:
        return fb
    return correct(name, f"agrees with central finite differences of unicycle_step at "
                         f"{len(_JACOBIAN_POINTS)} poses for {len(_JACOBIAN_ARGS)} inputs.")


# ------------------------------------------------------------------ one prediction step, Eqs. (3)-(4)
_PREDICT_CASES = [
    # x, P, wheels [omega_l, omega_r], dt, noise_std, r, b
    (np.array([1.0, 2.0, 0.6]), np.diag([0.01, 0.01, 0.001]), np.array([10.0, 12.0]), 0.1, 0.5, 0.05, 0.30),
    (np.array([-2.0, 0.5, -2.0]),
     np.array([[0.05, 0.01, 0.002], [0.01, 0.03, -0.003], [0.002, -0.003, 0.005]]),
     np.array([14.0, 6.0]), 0.5, 0.5, 0.08, 0.40),
    (np.array([0.0, 0.0, 3.1]), np.diag([0.01, 0.02, 0.03]), np.array([9.0, 13.0]), 0.2, 0.2, 0.05, 0.30),
]


def _V(x, dt, r, b) -> np.ndarray:
    """V = G W: how the two wheel-speed errors move the pose in one step."""
    return unicycle_jacobian_u(x, [0.0, 0.0], dt) @ wheel_jacobian(r, b)


def _reference_predict(x, P, wheels, dt, noise_std, r, b):
    u = encoder_to_body(wheels, r, b)
    Q = encoder_process_noise(x, dt, r, b, noise_std)
    return predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))


def _diagnose_mean(x_got, x_exp, x, u, dt) -> str:
    w = u[1]
    if matches(x_got, [x_exp[0], x_exp[1], x[2] + w * dt]):
        return "the heading of the mean is not wrapped to [-pi, pi): wrap it after the step."
    if matches(x_got, x):
        return "the mean did not move: Eq. (3) says x = f(x, u), the motion model (unicycle_step)."
    if matches(x_got, [x_exp[0], x_exp[1], x[2]]):
        return "the heading of the mean did not turn: theta' = wrap(theta + omega dt)."
    if matches(x_got[2], wrap_angle(x[2] - w * dt)):
        return ("the mean turns the wrong way: are the wheels swapped? wheels = [omega_l, omega_r], and "
                "omega = r (omega_r - omega_l) / b.")
    return "the mean should be f(x, u) of Eq. (3): unicycle_step(x, [v, omega], dt)."


def _diagnose_cov(P_got, x, P, u, dt, s, r, b) -> str:
    F = unicycle_jacobian_x(x, u, dt)
    x_new = unicycle_step(x, u, dt)
    F_new = unicycle_jacobian_x(x_new, u, dt)
    V, V_new = _V(x, dt, r, b), _V(x_new, dt, r, b)
    Q = s**2 * V @ V.T
    G = unicycle_jacobian_u(x, u, dt)
    F_flip = F.copy()
    F_flip[0, 2] = -F_flip[0, 2]
    return known_mistake(P_got, [
        (F @ P @ F.T, "Q is missing: the noisy wheel speeds add V M V^T every step, "
                      "P = F P F^T + V M V^T."),
        (F @ P @ F.T + s * V @ V.T, "M holds VARIANCES: M = diag(sigma^2, sigma^2), not sigma."),
        (F @ P @ F.T + s**2 * G @ G.T, "the noise is on the WHEEL speeds, not on v and omega: chain the two "
                                       "Jacobians, V = G W, before forming V M V^T."),
        (F.T @ P @ F + Q, "the transposes are on the wrong side: P = F P F^T + Q (F on the left)."),
        (P + Q, "F is missing: the old uncertainty is carried through the model's Jacobian, F P F^T."),
        (F @ P + Q, "half of the sandwich: P = F P F^T + Q needs F^T on the right as well."),
        (F_new @ P @ F_new.T + s**2 * V_new @ V_new.T,
         "F and V were evaluated at the NEW mean; evaluate them at the prior mean, where the step starts."),
        (F_new @ P @ F_new.T + Q,
         "F was evaluated at the NEW mean; evaluate it at the prior mean, where the step starts."),
        (F_flip @ P @ F_flip.T + Q, "F[0, 2] has the wrong sign: d x' / d theta = -v sin(theta) dt."),
    ], rtol=1e-6, atol=1e-12) or ("the covariance should be F P F^T + V M V^T, with F and V evaluated "
                                  "at the prior mean and M = sigma^2 I.")


@exercise("03", 2)
def check_predict_step(fn: Callable) -> Feedback:
    """Check ``fn(x, P, wheels, dt, noise_std, wheel_radius, wheel_base) -> (x_pred, P_pred)``.

    One EKF prediction, Eqs. (3)-(4), driven by encoder readings ``wheels =
    [omega_l, omega_r]`` (rad/s) with noise ``noise_std`` (rad/s) on each, so the
    process noise is ``V M V^T`` (erratum 2, design a).

    Parameters
    ----------
    fn : callable
        The learner's prediction: ``x`` (3,), ``P`` (3, 3), ``wheels`` (2,),
        ``dt`` in s, ``noise_std`` in rad/s, ``r`` and ``b`` in m; returns the
        predicted mean (3,) and covariance (3, 3).

    Returns
    -------
    Feedback
        For the mean: a missing wrap, a mean that did not move or did not turn,
        swapped wheels. For the covariance: a missing Q, sigma for sigma^2, G for
        V, F^T P F, a missing F, F P without F^T, F (and V) at the new mean, and
        the flipped sign of -v sin(theta) dt.
    """
    name = "predict_step"
    for x, P, wheels, dt, s, r, b in _PREDICT_CASES:
        where = f"for x = {format_value(x)}, wheels = {format_value(wheels)}, dt = {dt}"
        try:
            out = call_attempt(fn, x.copy(), P.copy(), wheels.copy(), dt, s, r, b)
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:
            return incorrect(name, f"{where} it raised {type(exc).__name__}: {exc}")
        try:
            x_got, P_got = out
            x_got = np.asarray(x_got, dtype=float)
            P_got = np.asarray(P_got, dtype=float)
        except (TypeError, ValueError):
            return incorrect(name, f"{where} it returned {out!r}; return the pair (x_pred, P_pred).")
        x_exp, P_exp = _reference_predict(x, P, wheels, dt, s, r, b)
        if x_got.shape != (3,) or P_got.shape != (3, 3):
            return incorrect(name, f"{where} the shapes are {x_got.shape} and {P_got.shape}; expected "
                                   "(3,) for the mean and (3, 3) for the covariance.")
        u = encoder_to_body(wheels, r, b)
        if not (np.allclose(x_got[:2], x_exp[:2], rtol=1e-9, atol=1e-12)
                and abs(angle_diff(x_got[2], x_exp[2])) <= 1e-9 and -np.pi <= x_got[2] < np.pi):
            got, exp = format_value(x_got), format_value(x_exp)
            return incorrect(name, f"{where} the mean is {got}, expected {exp}.\n"
                                   + _diagnose_mean(x_got, x_exp, x, u, dt))
        if not np.allclose(P_got, P_exp, rtol=1e-9, atol=1e-14):
            got, exp = format_value(P_got), format_value(P_exp)
            return incorrect(name, f"{where} the covariance is\n{got},\nexpected\n{exp}.\n"
                                   + _diagnose_cov(P_got, x, P, u, dt, s, r, b))
    return correct(name, f"mean and covariance match lfteach.ekf.predict with Q = V M V^T on "
                         f"{len(_PREDICT_CASES)} cases (one crossing the +/-pi cut, one with a "
                         "correlated P).")


# ------------------------------------------------------------------ det P with no process noise
#: The start covariance of the determinant exercise (m^2, m^2, rad^2).
DET_EXERCISE_P0 = np.diag([0.04, 0.09, 0.01])


@exercise("03", 3)
def check_det_without_noise(value, P0=DET_EXERCISE_P0) -> Feedback:
    """Check ``det P`` after any number of prediction steps with ``Q = 0``, starting from ``P0``.

    ``det(F P F^T) = det(F)^2 det(P)`` and ``det F = 1`` for Eq. (2), so the
    determinant never changes: the answer is ``det P0`` whatever the path.

    Parameters
    ----------
    value : float or None
        The learner's answer (``None`` while not attempted).
    P0 : array_like, shape (3, 3), optional
        The exercise's start covariance; default :data:`DET_EXERCISE_P0`.

    Returns
    -------
    Feedback
    """
    P0 = np.asarray(P0, dtype=float)
    det0 = float(np.linalg.det(P0))
    hint = None
    if attempted(value):
        hint = known_mistake(value, [
            (1.0, "1 is det F. The question asks for det P = det(F)^2 det(P0) after the steps."),
            (0.0, "the determinant does not collapse: F is invertible (det F = 1), so F P F^T keeps it."),
            (float(np.trace(P0)), "that is the trace (the sum of the variances), not the determinant."),
            (float(np.sqrt(det0)), "that is sqrt(det P0); det(F P F^T) = det(F) det(P) det(F^T)."),
        ]) or ("the individual variances change along the path, but det(A B) = det(A) det(B) and "
               "det F = 1 (F is the identity plus entries above the diagonal).")
    return check_value(value, det0, name="det P with Q = 0", rtol=1e-6, atol=0.0, hint=hint,
                       what=f"{det0:.4g} = det P0: with det F = 1 and no Q, the volume of the "
                            "uncertainty ellipsoid never changes, however the ellipse is sheared.")


# ------------------------------------------------------------------ F of a car that carries its speed
_CAR_POINTS = [[1.0, 2.0, 0.6, 1.5], [-3.0, 0.5, 2.4, 0.8], [0.0, 0.0, -1.2, -0.6], [2.0, -1.0, 3.1, 2.0]]
_CAR_ARGS = [(np.array([0.5, 0.3]), 0.1, 0.5), (np.array([-1.0, -0.4]), 0.25, 1.2)]


def _car_step(x, u, dt, wheelbase):
    """The car of notebook 01 (Exercise 5) with its speed in the state: ``x = [x, y, theta, v]``,
    ``u = [a, delta]``: ``[x + v cos(theta) dt, y + v sin(theta) dt, wrap(theta + v tan(delta) dt / L),
    v + a dt]``."""
    px, py, th, v = np.asarray(x, dtype=float)
    a, delta = np.asarray(u, dtype=float)
    return np.array([px + v * np.cos(th) * dt, py + v * np.sin(th) * dt,
                     wrap_angle(th + v * np.tan(delta) * dt / wheelbase), v + a * dt])


def _car_jacobian(x, u, dt, wheelbase, *, turn=np.tan):
    """``F = d(_car_step) / dx``: Eq. (2)'s F plus the column of v; ``turn`` switches tan for a mistake."""
    _, _, th, v = np.asarray(x, dtype=float)
    delta = float(u[1])
    return np.array([[1.0, 0.0, -v * np.sin(th) * dt, np.cos(th) * dt],
                     [0.0, 1.0, v * np.cos(th) * dt, np.sin(th) * dt],
                     [0.0, 0.0, 1.0, turn(delta) * dt / wheelbase],
                     [0.0, 0.0, 0.0, 1.0]])


def _car_with(**entries) -> Callable:
    """The car's F with some entries replaced: ``e02=fn(x, u, dt, L)`` sets F[0, 2], and so on."""
    def F(x, u, dt, wheelbase):
        out = _car_jacobian(x, u, dt, wheelbase)
        for key, value in entries.items():
            out[int(key[1]), int(key[2])] = value(x, u, dt, wheelbase)
        return out
    return F


def _zero(*_):
    return 0.0


_CAR_MISTAKES = [
    (_car_with(e03=_zero, e13=_zero, e23=_zero),
     "the column of v is empty: v is part of the state now, so every line of the model that contains v "
     "depends on it. d x' / d v = cos(theta) dt, d y' / d v = sin(theta) dt, d theta' / d v = "
     "tan(delta) dt / L."),
    (_car_with(e23=_zero),
     "d theta' / d v is missing: the car turns at omega = v tan(delta) / L, so theta' = theta + "
     "v tan(delta) dt / L contains v, and its derivative is tan(delta) dt / L."),
    (_car_with(e23=lambda x, u, dt, L: x[3] * dt / (L * np.cos(u[1]) ** 2)),
     "the theta' entry of the last column is d theta' / d delta, the derivative with respect to the "
     "steering INPUT (it belongs in G = df/du). F differentiates with respect to the state: d theta' / d v "
     "= tan(delta) dt / L."),
    (lambda x, u, dt, L: _car_jacobian(x, u, dt, L, turn=np.sin),
     "sin(delta) where tan(delta) belongs: v is the speed of the rear axle, which turns about a centre "
     "L / tan(delta) away, so omega = v tan(delta) / L (notebook 01, Exercise 5)."),
    (lambda x, u, dt, L: _car_jacobian(x, u, dt, L, turn=lambda d: d),
     "delta where tan(delta) belongs: they agree only for small steering angles; omega = v tan(delta) / L."),
    (_car_with(e02=lambda x, u, dt, L: x[3] * np.sin(x[2]) * dt),
     "d x' / d theta has the wrong sign: d cos(theta) / d theta = -sin(theta), so the entry is "
     "-v sin(theta) dt, as in Exercise 1."),
    (_car_with(e03=lambda x, u, dt, L: np.sin(x[2]) * dt, e13=lambda x, u, dt, L: np.cos(x[2]) * dt),
     "sin and cos are swapped in the column of v: x' moves by cos(theta) dt per unit of v, y' by "
     "sin(theta) dt."),
    (_car_with(e02=lambda x, u, dt, L: -u[0] * np.sin(x[2]) * dt,
               e12=lambda x, u, dt, L: u[0] * np.cos(x[2]) * dt),
     "the heading column uses u[0], the acceleration a, where the speed belongs: the speed is the state's "
     "fourth entry now, x[3], so d x' / d theta = -x[3] sin(theta) dt."),
    (_car_with(e33=lambda x, u, dt, L: 1.0 + u[0] * dt),
     "d v' / d v is 1: v' = v + a dt, and a is an input, not a multiple of v."),
]
_CAR_HINTS = {
    **_JACOBIAN_HINTS,
    (0, 3): "x' = x + v cos(theta) dt: d x' / d v = cos(theta) dt.",
    (1, 3): "y' = y + v sin(theta) dt: d y' / d v = sin(theta) dt.",
    (2, 3): "theta' = theta + v tan(delta) dt / L: d theta' / d v = tan(delta) dt / L.",
    (3, 3): "v' = v + a dt: d v' / d v = 1.",
    (3, 0): "v' = v + a dt does not depend on the pose: the last row is [0, 0, 0, 1].",
    (3, 1): "v' = v + a dt does not depend on the pose: the last row is [0, 0, 0, 1].",
    (3, 2): "v' = v + a dt does not depend on the pose: the last row is [0, 0, 0, 1].",
    (2, 2): "theta' = theta + v tan(delta) dt / L: d theta' / d theta = 1.",
}


@exercise("03", 4)
def check_car_jacobian(fn: Callable) -> Feedback:
    """Check ``fn(x, u, dt, wheelbase) -> F``, the 4x4 Jacobian of a car whose state carries its speed.

    The state is ``x = [x, y, theta, v]`` (m, m, rad, m/s) at the middle of the rear axle,
    the input ``u = [a, delta]`` an acceleration (m/s^2) and the steering angle (rad),
    ``wheelbase`` the distance ``L`` (m) from the rear to the front axle. The model is
    Eq. (2) with the car's turn rate ``v tan(delta) / L``, and ``v' = v + a dt``.

    Parameters
    ----------
    fn : callable
        The learner's Jacobian; returns an array of shape (4, 4).

    Returns
    -------
    Feedback
        Checked against central finite differences at 4 states for 2 inputs. Names the
        mistake for an empty column of v (v treated as an input), a missing d theta' / d v,
        d theta' / d delta in its place, sin(delta) or delta for tan(delta), the flipped
        sign of -v sin(theta) dt, sin and cos swapped in the column of v, the acceleration
        for the speed, a v' row that depends on a, and the 3x3 F of Exercise 1 (a transposed
        matrix is named by :func:`lfteach.exercises.check_jacobian_attempt`).

    Examples
    --------
    >>> check_car_jacobian(_car_jacobian).status
    'correct'
    >>> print(check_car_jacobian(_car_with(e23=_zero)).message)  # doctest: +ELLIPSIS
    at x = [1. , 2. , 0.6, 1.5]: d theta' / d v is wrong ...
    d theta' / d v is missing: the car turns at omega = v tan(delta) / L, ...
    """
    name = "car_jacobian"
    cases = [(x, args) for args in _CAR_ARGS for x in _CAR_POINTS]
    fb = _jacobian_feedback(
        fn, _car_step, cases, name=name, shape=(4, 4), angular_outputs=(2,),
        output_names=("x'", "y'", "theta'", "v'"), input_names=("x", "y", "theta", "v"), hints=_CAR_HINTS,
        mistakes=_CAR_MISTAKES,
        shape_hints={(3, 3): "That is the size of Exercise 1's F. The state has four entries now, "
                             "[x, y, theta, v], and so does the model's output: F is 4x4."},
        context=lambda args: f"with u = {format_value(args[0])}, dt = {args[1]}, L = {args[2]}",
    )
    if not fb.ok:
        return fb
    return correct(name, f"agrees with central finite differences of the car's model at {len(_CAR_POINTS)} "
                         f"states for {len(_CAR_ARGS)} inputs (steering left and right, driving and "
                         "reversing).")


# ------------------------------------------------------------------ encoder noise that grows with speed
_SPEED_NOISE_CASES = [
    # pose, wheels [omega_l, omega_r] (rad/s), dt (s), kappa, r, b (m)
    (np.array([1.0, 2.0, 0.6]), np.array([8.0, 12.0]), 0.1, 0.02, 0.05, 0.30),
    (np.array([-2.0, 0.5, -2.0]), np.array([14.0, 6.0]), 0.5, 0.05, 0.08, 0.40),
    (np.array([0.0, 0.0, 3.0]), np.array([-10.0, 10.0]), 0.2, 0.03, 0.05, 0.30),    # a spin on the spot
    (np.array([0.5, -1.0, 1.2]), np.array([0.0, 20.0]), 0.1, 0.02, 0.05, 0.30),     # the left wheel stands
]


def _speed_noise_Q(pose, wheels, dt, kappa, wheel_radius, wheel_base, *, M=None, V=None):
    """``V M V^T``, ``M = diag((kappa omega_l)^2, (kappa omega_r)^2)``; ``M``, ``V`` switch in a mistake."""
    V = _V(pose, dt, wheel_radius, wheel_base) if V is None else V
    M = np.diag((kappa * np.asarray(wheels, dtype=float)) ** 2) if M is None else M
    return V @ M @ V.T


def _Q_with(M=None, V=None) -> Callable:
    def Q(pose, wheels, dt, kappa, r, b):
        return _speed_noise_Q(pose, wheels, dt, kappa, r, b,
                              M=None if M is None else M(wheels, kappa),
                              V=None if V is None else V(pose, dt, r, b))
    return Q


def _G(pose, dt) -> np.ndarray:
    return unicycle_jacobian_u(pose, [0.0, 0.0], dt)


_SPEED_NOISE_MISTAKES = [
    (_Q_with(M=lambda w, k: np.diag(k * np.abs(w))),
     "M holds VARIANCES: a wheel's standard deviation is kappa |omega|, so its variance is "
     "(kappa omega)^2."),
    (_Q_with(M=lambda w, k: np.diag(k**2 * np.asarray(w, dtype=float))),
     "only kappa was squared: the variance is (kappa omega)^2 = kappa^2 omega^2. (kappa^2 omega is not "
     "even positive for a wheel turning backwards: a covariance with a negative variance.)"),
    (_Q_with(M=lambda w, k: np.diag((k * np.asarray(w, dtype=float)[::-1]) ** 2)),
     "the two variances are swapped: the first column of W (and of V) belongs to the LEFT wheel, so "
     "M[0, 0] = (kappa omega_l)^2."),
    (_Q_with(M=lambda w, k: (k * np.mean(w)) ** 2 * np.eye(2)),
     "both wheels got the noise of their mean speed; each wheel's reading has its own noise, "
     "kappa |omega_l| and kappa |omega_r|."),
    (_Q_with(M=lambda w, k: (k * np.mean(np.abs(w))) ** 2 * np.eye(2)),
     "both wheels got the noise of their mean speed; each wheel's reading has its own noise, "
     "kappa |omega_l| and kappa |omega_r|."),
    (lambda p, w, dt, k, r, b: _G(p, dt) @ np.diag((k * np.asarray(w, dtype=float)) ** 2) @ _G(p, dt).T,
     "the wheel-speed variances were put through G = df/du, whose inputs are v and omega. Chain the "
     "Jacobians first, V = G W, then Q = V M V^T."),
    (_Q_with(V=lambda p, dt, r, b: _G(p, dt) @ wheel_jacobian(r, b).T),
     "W is transposed: W = d[v, omega] / d[omega_l, omega_r] has the row of v, [r/2, r/2], on top and "
     "the row of omega, [-r/b, r/b], below."),
    (_Q_with(V=lambda p, dt, r, b: _V(p, 1.0, r, b)),
     "dt is missing: one step moves the pose by the wheel-speed error times dt, so V = G W has dt in "
     "every entry."),
]
_diagnose_speed_noise = diagnose_by_variants(_SPEED_NOISE_MISTAKES, rtol=1e-6, atol=1e-15)


def _diagnose_speed_noise_or_explain(got, expected, args) -> str:
    return _diagnose_speed_noise(got, expected, args) or (
        "Q = V M V^T with V = G W as in Exercise 2 and M = diag((kappa omega_l)^2, (kappa omega_r)^2): "
        "only M changes."
    )


@exercise("03", 5)
def check_speed_noise_Q(fn: Callable) -> Feedback:
    """Check ``fn(pose, wheels, dt, kappa, wheel_radius, wheel_base) -> Q``, encoder noise growing with speed.

    Each encoder's noise has standard deviation ``kappa |omega|`` (rad/s) for a wheel turning
    at ``omega``, so ``M = diag((kappa omega_l)^2, (kappa omega_r)^2)`` and the process noise of
    one step is ``Q = V M V^T`` with ``V = G W`` at the pose (erratum 2, design a).

    Parameters
    ----------
    fn : callable
        The learner's function: ``pose`` (3,), ``wheels = [omega_l, omega_r]`` (rad/s), ``dt``
        in s, ``kappa`` (no unit), ``r`` and ``b`` in m; returns ``Q``, shape (3, 3).

    Returns
    -------
    Feedback
        Names the mistake for standard deviations in M, only kappa squared, the two wheels'
        variances swapped, one noise for both wheels, G in place of V, W transposed and
        a missing dt.

    Examples
    --------
    >>> check_speed_noise_Q(_speed_noise_Q).status
    'correct'
    """
    return check_function(
        fn, _speed_noise_Q, _SPEED_NOISE_CASES, name="speed_noise_Q", rtol=1e-9,
        atol=1e-15, diagnose=_diagnose_speed_noise_or_explain,
        what=f"matches V M V^T with M = diag((kappa omega_l)^2, (kappa omega_r)^2) on all "
             f"{len(_SPEED_NOISE_CASES)} cases, among them a spin on the spot and a wheel standing still.",
    )
