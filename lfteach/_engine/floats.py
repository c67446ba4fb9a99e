"""The EKF of one robot written out entry by entry: the same algebra as :mod:`lfteach.ekf`, in floats.

:func:`lfteach.ekf.predict` and :func:`lfteach.ekf.update` are written once for
any state size and any batch of robots, with numpy. For a single robot the
matrices are tiny (the state has n = 3 entries, a GPS fix or a camera reading
m = 2), and then numpy's fixed cost per call, about a microsecond, dominates:
one predict plus one update is some twenty numpy calls on 3x3 and 2x2 arrays,
each of which does only a handful of multiplications. A simulation loop that
runs three robots for a thousand steps, again on every slider move, pays that
cost tens of thousands of times.

This module is the same filter with every matrix product multiplied out by
hand for n = 3, m = 2, on plain Python floats:

* :func:`unicycle_predict` is Eqs. (2)-(4): the mean through the Euler step,
  ``P = F P F^T + Q``;
* :func:`encoder_predict` is the same with the wheel encoders as the input and
  their noise ``V M V^T`` added to ``Q`` (erratum 2, design a);
* :func:`update2` is Eqs. (9)-(13) for any two-component measurement, with the
  Joseph form of the covariance update (erratum 5);
* :func:`gps_update` and :func:`camera_update` are that update for the GPS
  (Eqs. 5, 7) and the camera (Eqs. 14-21, errata 1, 4 and 6).

Nothing new is taught here: a line such as ``S00 = p00 + r00`` is one entry of
``S = H P H^T + R`` for ``H = [[1, 0, 0], [0, 1, 0]]``. The tests hold every
kernel equal to the generic numpy path to 1e-12 on hundreds of random states, so
a learner can read :mod:`lfteach.ekf` and trust this module to do the same.

Data layout: a pose ``x`` is a tuple ``(x, y, theta)`` (m, m, rad); a covariance
``P`` is a tuple of 9 floats, the 3x3 matrix row by row. ``P`` and ``Q`` are
symmetric by contract and the kernels read only their upper triangle; every
``P`` a kernel returns is exactly symmetric (each off-diagonal entry is computed
once and mirrored, which is what symmetrising does). :func:`pose_tuple` and
:func:`cov_tuple` convert (and check) numpy arrays.

The behaviour of :mod:`lfteach.ekf` is kept: a rejected update returns the
prior *objects* unchanged with ``accepted`` False; a non-finite measurement
component is dropped (GPS) or the reading skipped (camera); bad input raises a
``ValueError`` naming the field, and a non-finite prior is reported, never
propagated. Two deliberate differences: an update that fused nothing reports
``nis = nan`` with ``dof = 0`` (the generic path reports 0.0), and the gate is
a chi-square *threshold* passed in (``ekf.chi2_gate_threshold(p, dof)``), not a
probability, so no quantile is looked up in the loop.
"""

from __future__ import annotations

import math
import operator
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_covariance, check_finite, check_vector
from lfteach.crosscov import CROSS_LIMIT  # one number, beside the textbook's limit_cross

__all__ = [
    "ConsiderUpdate",
    "KernelUpdate",
    "camera_consider_update",
    "camera_update",
    "considered",
    "cov_tuple",
    "cross_limit",
    "cross_predict",
    "cross_update",
    "encoder_predict",
    "error_transition",
    "gain_times_j",
    "gps_joseph",
    "gps_update",
    "joseph2",
    "mm3",
    "mm3t",
    "pht_and_s",
    "pose_tuple",
    "unicycle_predict",
    "update2",
    "wrap_angle",
]

_INF = math.inf
_NAN = math.nan
_f = float
_isfinite = math.isfinite
_cos = math.cos
_sin = math.sin
_sqrt = math.sqrt
_atan2 = math.atan2
_add = operator.add  # for floats, and for the rows of lfteach._engine.rows

#: A predicted camera range below this (m) is no geometry: H holds 1/d and 1/d^2.
MIN_CAMERA_RANGE = 1e-9
#: Relative round-off allowed in the PSD test of a 2x2 covariance: ``pxy^2 <= pxx pyy (1 + PSD_SLACK)``.
PSD_SLACK = 1e-9
_PI = math.pi
_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """:func:`lfteach.angles.wrap_angle` for one angle, on Python floats: ``[-pi, pi)``, NaN for NaN/inf.

    Python's ``%`` is numpy's ``fmod`` plus ``2 pi`` where negative, so the same
    bits as the textbook's (held equal in ``tests/test_kernels.py``).
    """
    a = float(angle)
    if not -_INF < a < _INF:
        return _NAN
    out = (a + _PI) % _TWO_PI - _PI
    # a tiny negative a + pi rounds up to exactly 2 pi; fold that edge back
    return out - _TWO_PI if out >= _PI else out



class KernelUpdate(NamedTuple):
    """What every update kernel returns.

    Attributes
    ----------
    x : tuple of 3 floats
        Posterior pose ``(x, y, theta)``; the prior object itself if not accepted.
    P : tuple of 9 floats
        Posterior covariance, row-major 3x3, exactly symmetric; the prior object
        itself if not accepted.
    nis : float
        Normalised innovation squared ``y^T S^-1 y`` (chi-square with ``dof``
        degrees of freedom for a consistent filter); NaN when nothing was fused
        or ``S`` was not positive definite.
    accepted : bool
        Whether the belief changed.
    dof : int
        Number of measurement components in the update (0 when the measurement
        held none that could be used).
    K : tuple of 6 floats or None
        The gain applied, row-major 3x2 (for a GPS update of one axis, the other
        column is zero); None when not accepted. With it, ``I - K H`` says how the
        update moved the prior's error (:func:`error_transition`).
    """

    x: tuple
    P: tuple
    nis: float
    accepted: bool
    dof: int
    K: tuple | None = None


# ----------------------------------------------------------------- conversion


def pose_tuple(x) -> tuple:
    """A pose as the tuple of three Python floats the kernels take.

    Parameters
    ----------
    x : array_like, shape (3,)
        Pose ``[x, y, theta]`` (m, m, rad), finite.

    Returns
    -------
    tuple of 3 floats

    Examples
    --------
    >>> pose_tuple(np.array([1.0, 2.0, 0.5]))
    (1.0, 2.0, 0.5)
    """
    arr = check_vector("x", x, 3)
    if arr.shape != (3,):
        raise ValueError(f"x must have shape (3,), got {arr.shape}")
    return tuple(arr.tolist())


def cov_tuple(P) -> tuple:
    """A 3x3 covariance as the row-major tuple of nine Python floats the kernels take.

    The matrix is checked (finite, symmetric to 1e-9, positive semi-definite)
    and symmetrised, so the kernels may read its upper triangle only.

    Parameters
    ----------
    P : array_like, shape (3, 3)
        Covariance (units of the state squared).

    Returns
    -------
    tuple of 9 floats

    Examples
    --------
    >>> cov_tuple(np.diag([0.25, 0.25, 0.01]))
    (0.25, 0.0, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0, 0.01)
    """
    arr = check_covariance("P", P, 3, positive_definite=False)
    if arr.shape != (3, 3):
        raise ValueError(f"P must have shape (3, 3), got {arr.shape}")
    return tuple((0.5 * (arr + arr.T)).ravel().tolist())


# ------------------------------------------------------------------ diagnosis
# Called only when something went wrong, to say which input is to blame.


def _check_sizes(**named) -> None:
    sizes = {"x": 3, "P": 9, "Q": 9, "Q0": 9, "y": 2, "z": 2, "H": 6, "R": 3, "predecessor_xy": 2,
             "predecessor_P": 3, "C": 9}
    for name, value in named.items():
        try:
            n = len(value)
        except TypeError:
            raise ValueError(f"{name} must be a sequence of {sizes[name]} floats, got {value!r}") from None
        if n != sizes[name]:
            raise ValueError(f"{name} must hold {sizes[name]} floats, got {n}")


def _check_numbers(**named) -> None:
    """Raise naming the first argument that is not a number (or a sequence of numbers)."""
    for name, value in named.items():
        items = enumerate(value) if isinstance(value, tuple | list | np.ndarray) else [(None, value)]
        for i, v in items:
            label = name if i is None else f"{name}[{i}]"
            if isinstance(v, bool | str | bytes) or not isinstance(v, int | float | np.number):
                raise ValueError(f"{label} must be a number, got {v!r}")


def _check_all_finite(**named) -> None:
    """Raise naming the first argument that is not a finite number (or sequence of them)."""
    for name, value in named.items():
        if isinstance(value, tuple | list | np.ndarray):
            for i, v in enumerate(value):
                check_finite(f"{name}[{i}]", v)
        else:
            check_finite(name, value)


def _reject(x, P, nis: float, dof: int) -> KernelUpdate:
    """The prior unchanged; a non-finite prior is an error, not a rejection (as in ekf.update)."""
    _check_all_finite(x=x, P=P)
    return KernelUpdate(x, P, nis, False, dof)


def _accept2(x, P, x_new, upper, nis: float, gains) -> KernelUpdate:
    """A fused 2-component update: the new state and its covariance (upper triangle, mirrored),
    or the prior unchanged if the result is not finite (an overflow is a rejection, as in ekf.update)."""
    n00, n01, n02, n11, n12, n22 = upper
    if not _isfinite(x_new[0] + x_new[1] + x_new[2] + n00 + n01 + n02 + n11 + n12 + n22):
        if not all(map(_isfinite, (*x_new, *upper))):
            return _reject(x, P, nis, 2)
    return KernelUpdate(x_new, (n00, n01, n02, n01, n11, n12, n02, n12, n22), nis, True, 2, gains)


def _check_R(R, r00, r01, r11) -> None:
    if not (0.0 < r00 < _INF and 0.0 < r11 < _INF and r01 * r01 < r00 * r11):
        raise ValueError(f"R must be finite and positive definite (r00, r01, r11), got {R!r}")


def _check_gate(name: str, gate) -> None:
    if not gate > 0.0:
        raise ValueError(f"{name} must be a chi-square threshold > 0 (math.inf for none), got {gate!r}")


# -------------------------------------------------------------------- predict


def unicycle_predict(x, P, v: float, omega: float, dt: float, Q) -> tuple[tuple, tuple]:
    """EKF prediction for the unicycle, multiplied out: Euler step and ``F P F^T + Q``.

    Implements Eqs. (2)-(4) for one robot.

        x' = (x + v cos(theta) dt,  y + v sin(theta) dt,  wrap(theta + omega dt))   (2), (3)
        P' = F P F^T + Q,   F = [[1, 0, a], [0, 1, b], [0, 0, 1]]                    (4)

    with ``a = -v dt sin(theta)`` and ``b = v dt cos(theta)``, at the prior
    heading. The same result as :func:`lfteach.ekf.predict` with
    :func:`lfteach.kinematics.unicycle_step` and
    :func:`lfteach.kinematics.unicycle_jacobian_x`.

    Parameters
    ----------
    x : tuple of 3 floats
        Prior pose ``(x, y, theta)`` (m, m, rad).
    P : tuple of 9 floats
        Prior covariance, row-major 3x3, symmetric (upper triangle read).
    v : float
        Forward speed over the step, m/s.
    omega : float
        Turn rate over the step, rad/s.
    dt : float
        Step length, s, > 0.
    Q : tuple of 9 floats
        Process noise for the step, row-major 3x3, symmetric PSD (upper triangle read).

    Returns
    -------
    x : tuple of 3 floats
        Predicted pose, theta in ``[-pi, pi)``.
    P : tuple of 9 floats
        Predicted covariance, exactly symmetric.

    Raises
    ------
    ValueError
        If ``dt <= 0``, a sequence has the wrong length, or an input is not
        finite (naming it).

    Examples
    --------
    >>> x, P = unicycle_predict((0.0, 0.0, 0.0), cov_tuple(np.eye(3) * 0.01), 1.0, 0.0, 0.1,
    ...                         cov_tuple(np.eye(3) * 1e-4))
    >>> x
    (0.1, 0.0, 0.0)
    >>> P[5]                # P[1, 2]: heading uncertainty now moves the robot sideways
    0.001
    """
    try:
        px, py, th = x
        p00, p01, p02, _, p11, p12, _, _, p22 = P
        q00, q01, q02, _, q11, q12, _, _, q22 = Q
    except (TypeError, ValueError):
        _check_sizes(x=x, P=P, Q=Q)
        raise
    try:
        px, py, th = _f(px), _f(py), _f(th)
        p00, p01, p02, p11, p12, p22 = _f(p00), _f(p01), _f(p02), _f(p11), _f(p12), _f(p22)
        q00, q01, q02, q11, q12, q22 = _f(q00), _f(q01), _f(q02), _f(q11), _f(q12), _f(q22)
        v, omega, dt = _f(v), _f(omega), _f(dt)
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        c = _cos(th)
        s = _sin(th)
        # Eq. (2); the same expressions as kinematics.unicycle_step, so the same bits
        x_new = (px + v * c * dt, py + v * s * dt, wrap_angle(th + omega * dt))
        vdt = v * dt
        a = -vdt * s  # F[0, 2]
        b = vdt * c  # F[1, 2]
        # Eq. (4): F P F^T entry by entry (F differs from I only in its last column), plus Q
        n02 = p02 + a * p22
        n12 = p12 + b * p22
        n00 = p00 + a * p02 + a * n02 + q00
        n01 = p01 + a * p12 + b * n02 + q01
        n11 = p11 + b * p12 + b * n12 + q11
        n02 += q02
        n12 += q12
        n22 = p22 + q22
    except TypeError:
        _check_numbers(x=x, P=P, v=v, omega=omega, dt=dt, Q=Q)
        raise
    except ValueError:  # dt, or cos(inf)
        _check_all_finite(x=x, P=P, v=v, omega=omega, dt=dt, Q=Q)
        raise
    if not _isfinite(x_new[0] + x_new[1] + x_new[2] + n00 + n01 + n02 + n11 + n12 + n22):
        _check_all_finite(x=x, P=P, v=v, omega=omega, dt=dt, Q=Q)
        if not all(map(_isfinite, (*x_new, n00, n01, n02, n11, n12, n22))):
            raise ValueError("predict: the predicted state overflowed (not finite); check v, omega, dt and Q")
    return x_new, (n00, n01, n02, n01, n11, n12, n02, n12, n22)


def encoder_predict(x, P, omega_l: float, omega_r: float, dt: float, wheel_radius: float,
                    wheel_base: float, encoder_var, Q0) -> tuple[tuple, tuple]:
    """EKF prediction driven by the wheel encoders, their noise entering as ``V M V^T``.

    Implements Eqs. (1)-(4) with the encoder readings of Eq. (6) as the input, correcting Eq. (8) (erratum 2).

    Design (a) of erratum 2: the measured wheel speeds give the body velocities
    (Eq. 1, :func:`lfteach.kinematics.wheel_to_body`),

        v = r (omega_l + omega_r) / 2,    omega = r (omega_r - omega_l) / b,

    and their noise ``M = diag(var_l, var_r)`` moves the pose through
    ``V = df/d[omega_l, omega_r]`` (:func:`lfteach.sensors.encoder_input_jacobian`):

        V = [[c g, c g], [s g, s g], [-h, h]],   g = r dt / 2,  h = r dt / b,
        Q = V M V^T + Q0

    (``c, s`` the cosine and sine of the prior heading), then
    :func:`unicycle_predict`. The same result as
    :func:`lfteach.sensors.encoder_process_noise` plus ``Q0`` fed to
    :func:`lfteach.ekf.predict`.

    Parameters
    ----------
    x : tuple of 3 floats
        Prior pose (m, m, rad).
    P : tuple of 9 floats
        Prior covariance, row-major, symmetric.
    omega_l, omega_r : float
        Measured wheel speeds, rad/s.
    dt : float
        Step length, s, > 0.
    wheel_radius, wheel_base : float
        ``r`` and ``b``, m, > 0.
    encoder_var : float or pair of floats
        Variance of each wheel-speed reading, (rad/s)^2 (``sigma**2``; paper
        0.05**2), or ``(var_l, var_r)``; >= 0.
    Q0 : tuple of 9 floats
        Extra process noise (slip, model error), row-major, symmetric PSD.

    Returns
    -------
    x, P : tuples
        As :func:`unicycle_predict`.

    Examples
    --------
    >>> Z = (0.0,) * 9
    >>> x, P = encoder_predict((0.0, 0.0, 0.0), Z, 10.0, 10.0, 0.1, 0.05, 0.3, 0.05**2, Z)
    >>> x                   # 0.5 m/s for 0.1 s
    (0.05, 0.0, 0.0)
    >>> P[4]                # heading along +x: wheel noise spreads x and theta, not y
    0.0
    >>> round(P[8] / (2 * 0.05**2 * (0.1 * 0.05 / 0.3) ** 2), 12)   # var(theta) = 2 sigma^2 (r dt / b)^2
    1.0
    """
    try:
        r, b, dt = _f(wheel_radius), _f(wheel_base), _f(dt)
        omega_l, omega_r = _f(omega_l), _f(omega_r)
        var_l, var_r = (encoder_var, encoder_var) if isinstance(encoder_var, float | int) else encoder_var
        var_l, var_r = _f(var_l), _f(var_r)
    except (TypeError, ValueError):
        _check_numbers(omega_l=omega_l, omega_r=omega_r, dt=dt, wheel_radius=wheel_radius,
                       wheel_base=wheel_base)
        raise ValueError(f"encoder_var must be a float or a pair of floats, got {encoder_var!r}") from None
    r_ok, b_ok, dt_ok = 0.0 < r < _INF, 0.0 < b < _INF, dt > 0.0
    if not (r_ok and b_ok and dt_ok and 0.0 <= var_l < _INF and 0.0 <= var_r < _INF):
        for name, ok, value in (("wheel_radius", r_ok, r), ("wheel_base", b_ok, b), ("dt", dt_ok, dt)):
            if not ok:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        raise ValueError(f"encoder_var must be finite and >= 0, got {encoder_var!r}")
    # Eq. (1): the body velocities from the measured wheel speeds
    v = r * (omega_l + omega_r) / 2.0
    omega = r * (omega_r - omega_l) / b
    if not _isfinite(v + omega):
        _check_all_finite(omega_l=omega_l, omega_r=omega_r)
    try:
        q00, q01, q02, _, q11, q12, _, _, q22 = Q0
        th = x[2]
        c = _cos(th)
        s = _sin(th)
    except (TypeError, ValueError, IndexError):
        _check_sizes(x=x, Q0=Q0)
        _check_numbers(x=x)
        _check_all_finite(x=x)
        raise
    g = dt * (r / 2.0)
    h = dt * (r / b)
    sum_var = var_l + var_r
    cg, sg = c * g, s * g
    # V M V^T, entry by entry (rows of V: (cg, cg), (sg, sg), (-h, h))
    Q = (cg * cg * sum_var + q00, cg * sg * sum_var + q01, cg * h * (var_r - var_l) + q02,
         0.0, sg * sg * sum_var + q11, sg * h * (var_r - var_l) + q12,
         0.0, 0.0, h * h * sum_var + q22)
    return unicycle_predict(x, P, v, omega, dt, Q)


# --------------------------------------------------------------------- update


def pht_and_s(p00, p01, p02, p11, p12, p22, h00, h01, h02, h10, h11, h12, r00, r01, r11):
    """``P H^T`` column by column (``a = P H[0]^T``, ``b = P H[1]^T``) and Eq. (10), ``S = H P H^T + R``
    (its entries 00, 01, 11), multiplied out. Pure arithmetic: floats, or the rows of
    :mod:`lfteach._engine.rows`."""
    a0 = p00 * h00 + p01 * h01 + p02 * h02
    a1 = p01 * h00 + p11 * h01 + p12 * h02
    a2 = p02 * h00 + p12 * h01 + p22 * h02
    b0 = p00 * h10 + p01 * h11 + p02 * h12
    b1 = p01 * h10 + p11 * h11 + p12 * h12
    b2 = p02 * h10 + p12 * h11 + p22 * h12
    S00 = h00 * a0 + h01 * a1 + h02 * a2 + r00
    S01 = h00 * b0 + h01 * b1 + h02 * b2 + r01
    S11 = h10 * b0 + h11 * b1 + h12 * b2 + r11
    return a0, a1, a2, b0, b1, b2, S00, S01, S11


def joseph2(p00, p01, p02, p11, p12, p22, h00, h01, h02, h10, h11, h12, r00, r01, r11,
             k00, k01, k10, k11, k20, k21):
    """Eq. (13) in Joseph form for a two-component update, multiplied out: the upper triangle of
    ``(I - K H) P (I - K H)^T + K R K^T`` (erratum 5). Pure arithmetic, so it serves the floats of
    :func:`update2` and the rows of :func:`lfteach._engine.rows.update2` alike."""
    # A = I - K H ...
    A00, A01, A02 = 1.0 - (k00 * h00 + k01 * h10), -(k00 * h01 + k01 * h11), -(k00 * h02 + k01 * h12)
    A10, A11, A12 = -(k10 * h00 + k11 * h10), 1.0 - (k10 * h01 + k11 * h11), -(k10 * h02 + k11 * h12)
    A20, A21, A22 = -(k20 * h00 + k21 * h10), -(k20 * h01 + k21 * h11), 1.0 - (k20 * h02 + k21 * h12)
    # ... M = A P ...
    m00 = A00 * p00 + A01 * p01 + A02 * p02
    m01 = A00 * p01 + A01 * p11 + A02 * p12
    m02 = A00 * p02 + A01 * p12 + A02 * p22
    m10 = A10 * p00 + A11 * p01 + A12 * p02
    m11 = A10 * p01 + A11 * p11 + A12 * p12
    m12 = A10 * p02 + A11 * p12 + A12 * p22
    m20 = A20 * p00 + A21 * p01 + A22 * p02
    m21 = A20 * p01 + A21 * p11 + A22 * p12
    m22 = A20 * p02 + A21 * p12 + A22 * p22
    # ... G = K R, then P' = M A^T + G K^T (upper triangle, mirrored)
    g00, g01 = k00 * r00 + k01 * r01, k00 * r01 + k01 * r11
    g10, g11 = k10 * r00 + k11 * r01, k10 * r01 + k11 * r11
    g20, g21 = k20 * r00 + k21 * r01, k20 * r01 + k21 * r11
    n00 = m00 * A00 + m01 * A01 + m02 * A02 + g00 * k00 + g01 * k01
    n01 = m00 * A10 + m01 * A11 + m02 * A12 + g00 * k10 + g01 * k11
    n02 = m00 * A20 + m01 * A21 + m02 * A22 + g00 * k20 + g01 * k21
    n11 = m10 * A10 + m11 * A11 + m12 * A12 + g10 * k10 + g11 * k11
    n12 = m10 * A20 + m11 * A21 + m12 * A22 + g10 * k20 + g11 * k21
    n22 = m20 * A20 + m21 * A21 + m22 * A22 + g20 * k20 + g21 * k21
    return n00, n01, n02, n11, n12, n22


def update2(x, P, y, H, R, gate: float = _INF) -> KernelUpdate:
    """EKF update with a two-component measurement, multiplied out, Joseph form.

    Implements Eqs. (9)-(13), with Eq. (13) in Joseph form (erratum 5).

        S = H P H^T + R                   (10)
        K = P H^T S^-1                    (11)
        x = x + K y                       (12), theta wrapped
        P = (I-KH) P (I-KH)^T + K R K^T   (13), Joseph form

    The innovation ``y`` (Eq. 9) is computed by the caller, an angular
    component already wrapped (:func:`camera_update` does this for the camera).
    The update is rejected and the prior returned unchanged when ``S`` is not
    positive definite, the NIS ``y^T S^-1 y`` is not finite or exceeds
    ``gate``, or the result is not finite (a degenerate geometry).

    Parameters
    ----------
    x : tuple of 3 floats
        Predicted pose (m, m, rad).
    P : tuple of 9 floats
        Predicted covariance, row-major, symmetric.
    y : tuple of 2 floats
        Innovation ``z - h(x)``, in the measurement's units.
    H : tuple of 6 floats
        Measurement Jacobian, row-major 2x3.
    R : tuple of 3 floats
        Measurement noise ``(r00, r01, r11)`` of the symmetric 2x2 matrix,
        positive definite.
    gate : float, optional
        Chi-square threshold on the NIS for 2 degrees of freedom, e.g.
        ``ekf.chi2_gate_threshold(0.99, 2)``; ``math.inf`` (default) for no gate.

    Returns
    -------
    KernelUpdate
        ``(x, P, nis, accepted, dof)``; ``dof`` is 2, or 0 if ``y`` is not finite.

    Raises
    ------
    ValueError
        If ``R`` is not finite and positive definite, ``gate`` is not > 0, a
        sequence has the wrong length, or the prior is not finite.

    Examples
    --------
    >>> I3 = cov_tuple(np.eye(3))
    >>> res = update2((0.0, 0.0, 0.0), I3, (1.0, 2.0), (1, 0, 0, 0, 1, 0), (1.0, 0.0, 1.0))
    >>> res.x, res.nis, res.accepted
    ((0.5, 1.0, 0.0), 2.5, True)
    >>> res.P[:3]
    (0.5, 0.0, 0.0)
    """
    try:
        px, py, th = x
        p00, p01, p02, _, p11, p12, _, _, p22 = P
        y0, y1 = y
        h00, h01, h02, h10, h11, h12 = H
        r00, r01, r11 = R
    except (TypeError, ValueError):
        _check_sizes(x=x, P=P, y=y, H=H, R=R)
        raise
    try:
        px, py, th = _f(px), _f(py), _f(th)
        p00, p01, p02, p11, p12, p22 = _f(p00), _f(p01), _f(p02), _f(p11), _f(p12), _f(p22)
        y0, y1 = _f(y0), _f(y1)
        h00, h01, h02, h10, h11, h12 = _f(h00), _f(h01), _f(h02), _f(h10), _f(h11), _f(h12)
        r00, r01, r11 = _f(r00), _f(r01), _f(r11)
    except (TypeError, ValueError):
        _check_numbers(x=x, P=P, y=y, H=H, R=R)
        raise
    try:
        _check_R(R, r00, r01, r11)
        _check_gate("gate", gate)
        # P H^T and (10) S = H P H^T + R
        a0, a1, a2, b0, b1, b2, S00, S01, S11 = pht_and_s(p00, p01, p02, p11, p12, p22,
                                                           h00, h01, h02, h10, h11, h12, r00, r01, r11)
        det = S00 * S11 - S01 * S01
        if not det > 0.0:
            return _reject(x, P, _NAN, 2)
        # S^-1 = [[S11, -S01], [-S01, S00]] / det
        i00, i01, i11 = S11 / det, -S01 / det, S00 / det
        nis = y0 * (i00 * y0 + i01 * y1) + y1 * (i01 * y0 + i11 * y1)
        if not nis <= gate or nis == _INF:  # also a NaN NIS; an overflowed one is never fused
            if _isfinite(nis):
                return KernelUpdate(x, P, nis, False, 2)
            if _isfinite(y0) and _isfinite(y1):
                return _reject(x, P, nis, 2)
            return _reject(x, P, _NAN, 0)
        # (11) K = P H^T S^-1
        k00, k01 = a0 * i00 + b0 * i01, a0 * i01 + b0 * i11
        k10, k11 = a1 * i00 + b1 * i01, a1 * i01 + b1 * i11
        k20, k21 = a2 * i00 + b2 * i01, a2 * i01 + b2 * i11
        # (12)
        x_new = (px + k00 * y0 + k01 * y1, py + k10 * y0 + k11 * y1, wrap_angle(th + k20 * y0 + k21 * y1))
        # (13) Joseph form
        n00, n01, n02, n11, n12, n22 = joseph2(p00, p01, p02, p11, p12, p22, h00, h01, h02, h10, h11, h12,
                                                r00, r01, r11, k00, k01, k10, k11, k20, k21)
        return _accept2(x, P, x_new, (n00, n01, n02, n11, n12, n22), nis, (k00, k01, k10, k11, k20, k21))
    except TypeError:
        _check_numbers(x=x, P=P, y=y, H=H, R=R, gate=gate)
        raise


def _update_axis(x, P, px, py, th, p00, p01, p02, p11, p12, p22, i: int, z_i: float, r: float,
                 gate1: float) -> KernelUpdate:
    """GPS update with only axis ``i`` (0: x, 1: y) of the fix: H = e_i^T, m = 1."""
    y = z_i - (px if i == 0 else py)
    # column i of P (= row i, P symmetric) is P H^T
    c0, c1, c2 = (p00, p01, p02) if i == 0 else (p01, p11, p12)
    S = (p00 if i == 0 else p11) + r  # (10), a scalar
    if not S > 0.0:
        return _reject(x, P, _NAN, 1)
    nis = y * y / S
    if not nis <= gate1 or nis == _INF:  # an overflowed NIS (a 1e300 fix) is never fused
        return KernelUpdate(x, P, nis, False, 1) if _isfinite(nis) else _reject(x, P, nis, 1)
    k0, k1, k2 = c0 / S, c1 / S, c2 / S  # (11)
    x_new = (px + k0 * y, py + k1 * y, wrap_angle(th + k2 * y))  # (12)
    # (13) Joseph form with A = I - K e_i^T: (A P)_jl = p_jl - k_j c_l, its column i is
    # w_j = c_j - k_j c_i, and P' = A P A^T + r K K^T has entries p_jl - k_j c_l - w_j k_l + r k_j k_l
    ci = c0 if i == 0 else c1
    w0, w1, w2 = c0 - k0 * ci, c1 - k1 * ci, c2 - k2 * ci
    n00 = p00 - k0 * c0 - w0 * k0 + r * k0 * k0
    n01 = p01 - k0 * c1 - w0 * k1 + r * k0 * k1
    n02 = p02 - k0 * c2 - w0 * k2 + r * k0 * k2
    n11 = p11 - k1 * c1 - w1 * k1 + r * k1 * k1
    n12 = p12 - k1 * c2 - w1 * k2 + r * k1 * k2
    n22 = p22 - k2 * c2 - w2 * k2 + r * k2 * k2
    if not all(map(_isfinite, (*x_new, n00, n01, n02, n11, n12, n22))):
        return _reject(x, P, nis, 1)
    K = (k0, 0.0, k1, 0.0, k2, 0.0) if i == 0 else (0.0, k0, 0.0, k1, 0.0, k2)
    return KernelUpdate(x_new, (n00, n01, n02, n01, n11, n12, n02, n12, n22), nis, True, 1, K)


def gps_joseph(p00, p01, p02, p11, p12, p22, r00, r01, r11, k00, k01, k10, k11, k20, k21):
    """Eq. (13) in Joseph form for a GPS fix, ``H = [[1, 0, 0], [0, 1, 0]]``: the upper triangle of
    ``(I - K H) P (I - K H)^T + K R K^T`` with ``H``'s zeros and ones multiplied out. Pure
    arithmetic: floats, or the rows of :mod:`lfteach._engine.rows`."""
    # A = I - K H = [[1-k00, -k01, 0], [-k10, 1-k11, 0], [-k20, -k21, 1]]
    A00, A11 = 1.0 - k00, 1.0 - k11
    # M = A P
    m00, m01, m02 = A00 * p00 - k01 * p01, A00 * p01 - k01 * p11, A00 * p02 - k01 * p12
    m10, m11, m12 = A11 * p01 - k10 * p00, A11 * p11 - k10 * p01, A11 * p12 - k10 * p02
    m20, m21, m22 = p02 - k20 * p00 - k21 * p01, p12 - k20 * p01 - k21 * p11, p22 - k20 * p02 - k21 * p12
    # G = K R
    g00, g01 = k00 * r00 + k01 * r01, k00 * r01 + k01 * r11
    g10, g11 = k10 * r00 + k11 * r01, k10 * r01 + k11 * r11
    g20, g21 = k20 * r00 + k21 * r01, k20 * r01 + k21 * r11
    # P' = M A^T + G K^T, upper triangle
    n00 = m00 * A00 - m01 * k01 + g00 * k00 + g01 * k01
    n01 = m01 * A11 - m00 * k10 + g00 * k10 + g01 * k11
    n02 = m02 - m00 * k20 - m01 * k21 + g00 * k20 + g01 * k21
    n11 = m11 * A11 - m10 * k10 + g10 * k10 + g11 * k11
    n12 = m12 - m10 * k20 - m11 * k21 + g10 * k20 + g11 * k21
    n22 = m22 - m20 * k20 - m21 * k21 + g20 * k20 + g21 * k21
    return n00, n01, n02, n11, n12, n22


def gps_update(x, P, z, R, gate: float = _INF, gate1: float = _INF) -> KernelUpdate:
    """EKF update with a GPS fix, ``H = [[1, 0, 0], [0, 1, 0]]`` multiplied out, Joseph form.

    Implements Eqs. (5), (7) and (9)-(13), with Eq. (13) in Joseph form (erratum 5).

    With this ``H``, ``H P H^T`` is the top-left 2x2 block of ``P`` and
    ``P H^T`` its first two columns, so

        y = z - (x, y)                                        (5), (9)
        S = [[p00 + r00, p01 + r01], [p01 + r01, p11 + r11]]   (7), (10)

    and the rest is :func:`update2`. A fix with one non-finite axis fuses the
    other (a 1-D update, ``dof = 1``, gated by ``gate1``), as
    :func:`lfteach.ekf.update` does; a fix with none is skipped.

    Parameters
    ----------
    x : tuple of 3 floats
        Predicted pose (m, m, rad).
    P : tuple of 9 floats
        Predicted covariance, row-major, symmetric.
    z : tuple of 2 floats
        The fix ``(x, y)``, m; NaN for a missing axis.
    R : tuple of 3 floats
        GPS noise ``(r00, r01, r11)``, m^2, positive definite (paper: 0.25, 0, 0.25).
    gate : float, optional
        Chi-square threshold for a 2-D fix (``ekf.chi2_gate_threshold(p, 2)``);
        ``math.inf`` (default) for no gate.
    gate1 : float, optional
        Threshold for a 1-D fix (``ekf.chi2_gate_threshold(p, 1)``).

    Returns
    -------
    KernelUpdate
        ``(x, P, nis, accepted, dof)``; with no finite axis ``(x, P, nan, False, 0)``.

    Examples
    --------
    >>> I3 = cov_tuple(np.eye(3))
    >>> gps_update((0.0, 0.0, 0.0), I3, (1.0, 2.0), (1.0, 0.0, 1.0))[:4]
    ((0.5, 1.0, 0.0), (0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0), 2.5, True)
    >>> gps_update((0.0, 0.0, 0.0), I3, (float("nan"), 2.0), (1.0, 0.0, 1.0)).x  # y axis only
    (0.0, 1.0, 0.0)
    """
    try:
        px, py, th = x
        p00, p01, p02, _, p11, p12, _, _, p22 = P
        z0, z1 = z
        r00, r01, r11 = R
    except (TypeError, ValueError):
        _check_sizes(x=x, P=P, z=z, R=R)
        raise
    try:
        px, py, th = _f(px), _f(py), _f(th)
        p00, p01, p02, p11, p12, p22 = _f(p00), _f(p01), _f(p02), _f(p11), _f(p12), _f(p22)
        z0, z1, r00, r01, r11 = _f(z0), _f(z1), _f(r00), _f(r01), _f(r11)
    except (TypeError, ValueError):
        _check_numbers(x=x, P=P, z=z, R=R)
        raise
    try:
        _check_R(R, r00, r01, r11)
        _check_gate("gate", gate)
        _check_gate("gate1", gate1)
        z_ok = _isfinite(z0) and _isfinite(z1)
        if not z_ok:
            if _isfinite(z0):
                return _update_axis(x, P, px, py, th, p00, p01, p02, p11, p12, p22, 0, z0, r00, gate1)
            if _isfinite(z1):
                return _update_axis(x, P, px, py, th, p00, p01, p02, p11, p12, p22, 1, z1, r11, gate1)
            return _reject(x, P, _NAN, 0)
        # (9) innovation, (10) S: the top-left block of P plus R
        y0, y1 = z0 - px, z1 - py
        S00, S01, S11 = p00 + r00, p01 + r01, p11 + r11
        det = S00 * S11 - S01 * S01
        if not det > 0.0:
            return _reject(x, P, _NAN, 2)
        i00, i01, i11 = S11 / det, -S01 / det, S00 / det
        nis = y0 * (i00 * y0 + i01 * y1) + y1 * (i01 * y0 + i11 * y1)
        if not nis <= gate or nis == _INF:  # an overflowed NIS (a 1e300 fix) is never fused
            return KernelUpdate(x, P, nis, False, 2) if _isfinite(nis) else _reject(x, P, nis, 2)
        # (11) K = P H^T S^-1, P H^T being the first two columns of P
        k00, k01 = p00 * i00 + p01 * i01, p00 * i01 + p01 * i11
        k10, k11 = p01 * i00 + p11 * i01, p01 * i01 + p11 * i11
        k20, k21 = p02 * i00 + p12 * i01, p02 * i01 + p12 * i11
        # (12)
        x_new = (px + k00 * y0 + k01 * y1, py + k10 * y0 + k11 * y1, wrap_angle(th + k20 * y0 + k21 * y1))
        # (13) Joseph form
        n00, n01, n02, n11, n12, n22 = gps_joseph(p00, p01, p02, p11, p12, p22, r00, r01, r11,
                                                   k00, k01, k10, k11, k20, k21)
        return _accept2(x, P, x_new, (n00, n01, n02, n11, n12, n22), nis, (k00, k01, k10, k11, k20, k21))
    except TypeError:
        _check_numbers(x=x, P=P, z=z, R=R, gate=gate, gate1=gate1)
        raise


def _camera_geometry(x, P, z, predecessor_xy, R):
    """Eqs. (14)-(21) at the prior: the wrapped residual, H, and the geometry, or the rejection."""
    try:
        px, py, th = x
        z0, z1 = z
        lx, ly = predecessor_xy
        sd2, sa2 = R
    except (TypeError, ValueError):
        _check_sizes(x=x, z=z, predecessor_xy=predecessor_xy)
        raise ValueError(f"R must be the pair (sigma_d^2, sigma_alpha^2), got {R!r}") from None
    try:
        px, py, th = _f(px), _f(py), _f(th)
        z0, z1, lx, ly, sd2, sa2 = _f(z0), _f(z1), _f(lx), _f(ly), _f(sd2), _f(sa2)
    except (TypeError, ValueError):
        _check_numbers(x=x, z=z, predecessor_xy=predecessor_xy, R=R)
        raise
    if not (0.0 < sd2 < _INF and 0.0 < sa2 < _INF):
        raise ValueError(f"R must be two finite variances > 0, got {R!r}")
    if not (_isfinite(z0) and _isfinite(z1)):
        return _reject(x, P, _NAN, 0)
    dx, dy = lx - px, ly - py
    q = dx * dx + dy * dy
    d = _sqrt(q)
    if not MIN_CAMERA_RANGE <= d < _INF:
        return _reject(x, P, _NAN, 0)
    # (14) predicted reading, (21) residual with the bearing wrapped (erratum 4)
    alpha = wrap_angle(_atan2(dy, dx) - th)
    y = (z0 - d, wrap_angle(z1 - alpha))
    # (15)-(20), with d alpha / dx = +dy / q (erratum 1)
    H = (-dx / d, -dy / d, 0.0, dy / q, -dx / q, -1.0)
    return y, H, dx, dy, d, q, sd2, sa2


def camera_update(x, P, z, predecessor_xy, R, predecessor_P=None, gate: float = _INF) -> KernelUpdate:
    """EKF update with the camera's range and bearing to the robot ahead.

    Implements Eqs. (14)-(21) with the corrected Eq. (18) (erratum 1), the wrapped bearing
    residual (erratum 4), the Joseph form (erratum 5) and the predecessor's uncertainty (erratum 6).

    With ``dx = x_l - x``, ``dy = y_l - y``, ``q = dx^2 + dy^2``, ``d = sqrt(q)``:

        h(x) = (d, wrap(atan2(dy, dx) - theta))                  (14)
        H    = [[-dx/d, -dy/d, 0], [dy/q, -dx/q, -1]]            (15)-(20), erratum 1
        y    = (z_d - d, wrap(z_alpha - alpha))                  (21), erratum 4
        R    = diag(sigma_d^2, sigma_alpha^2) + J P_l J^T,  J = -H[:, :2]   (erratum 6)

    then :func:`update2`. The same as :func:`lfteach.ekf.update` with
    :func:`lfteach.sensors.camera_model`, :func:`lfteach.sensors.camera_jacobian`,
    :func:`lfteach.sensors.camera_residual` and
    :func:`lfteach.sensors.camera_effective_noise`.

    Parameters
    ----------
    x : tuple of 3 floats
        Predicted follower pose (m, m, rad).
    P : tuple of 9 floats
        Predicted covariance, row-major, symmetric.
    z : tuple of 2 floats
        Reading ``(d, alpha)`` in m and rad. If either is not finite the
        reading is skipped: ``(x, P, nan, False, 0)``.
    predecessor_xy : tuple of 2 floats
        Position of the robot ahead (its estimate), m.
    R : tuple of 2 floats
        ``(sigma_d^2, sigma_alpha^2)``, m^2 and rad^2, both > 0.
    predecessor_P : tuple of 3 floats, optional
        ``(pxx, pxy, pyy)``: covariance of ``predecessor_xy``, m^2, symmetric PSD
        (for a predecessor whose kernel covariance is ``PL``: ``(PL[0], PL[1], PL[4])``).
        None treats the predecessor's position as exact.
    gate : float, optional
        Chi-square threshold for 2 degrees of freedom; ``math.inf`` for none.

    Returns
    -------
    KernelUpdate
        Skipped, ``(x, P, nan, False, 0)``, when the predicted range is below
        ``MIN_CAMERA_RANGE`` or not finite (no geometry to linearise at).

    Examples
    --------
    >>> I3 = cov_tuple(np.eye(3) * 0.1)
    >>> res = camera_update((0.0, 0.0, 0.0), I3, (5.2, 0.93), (3.0, 4.0), (0.01, 0.001))
    >>> res.accepted, res.dof, [round(v, 3) for v in res.x]   # 0.2 m farther: the follower moves back
    (True, 2, [-0.109, -0.146, -0.003])
    >>> camera_update((3.0, 4.0, 0.0), I3, (5.2, 0.93), (3.0, 4.0), (0.01, 0.001)).accepted
    False
    """
    g = _camera_geometry(x, P, z, predecessor_xy, R)
    if type(g) is KernelUpdate:
        return g
    y, H, dx, dy, d, q, sd2, sa2 = g
    r00, r01, r11 = sd2, 0.0, sa2
    if predecessor_P is not None:
        try:
            lxx, lxy, lyy = predecessor_P
            lxx, lxy, lyy = _f(lxx), _f(lxy), _f(lyy)
        except (TypeError, ValueError):
            _check_sizes(predecessor_P=predecessor_P)
            _check_numbers(predecessor_P=predecessor_P)
            raise
        if not (0.0 <= lxx < _INF and 0.0 <= lyy < _INF and lxy * lxy <= lxx * lyy * (1.0 + PSD_SLACK)):
            raise ValueError(f"predecessor_P must be a finite PSD (pxx, pxy, pyy), got {predecessor_P!r}")
        # erratum 6: R += J P_l J^T with J = -H[:, :2] = [[dx/d, dy/d], [-dy/q, dx/q]]
        j00, j01, j10, j11 = dx / d, dy / d, -dy / q, dx / q
        u0, u1 = j00 * lxx + j01 * lxy, j00 * lxy + j01 * lyy  # row 0 of J P_l
        w0, w1 = j10 * lxx + j11 * lxy, j10 * lxy + j11 * lyy  # row 1
        r00 += u0 * j00 + u1 * j01
        r01 += u0 * j10 + u1 * j11
        r11 += w0 * j10 + w1 * j11
    return update2(x, P, y, H, (r00, r01, r11), gate)


class ConsiderUpdate(NamedTuple):
    """What :func:`camera_consider_update` returns (:class:`lfteach.ekf.ConsiderResult` in floats).

    Attributes
    ----------
    update : KernelUpdate
        The follower's update.
    C : tuple of 9 floats
        Cross-covariance ``E[e_f e_l^T]`` of the follower's and the predecessor's pose errors after
        the update, row-major 3x3 (rows: the follower); the prior's when not accepted.
    A : tuple of 9 floats
        ``I - K H``: how the update moved the follower's own prior error (the identity when not
        accepted).
    KJ : tuple of 9 floats or None
        ``K J``: how much of the predecessor's pose error the update took in (its heading column is
        zero); None when not accepted.
    """

    update: KernelUpdate
    C: tuple
    A: tuple
    KJ: tuple | None = None


_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def error_transition(K, H) -> tuple:
    """``I - K H`` for a 3x2 gain and a 2x3 Jacobian, both row-major: how an update maps the prior's error.

    >>> error_transition((0.5, 0.0, 0.0, 0.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    (0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0)
    """
    k00, k01, k10, k11, k20, k21 = K
    h00, h01, h02, h10, h11, h12 = H
    return (1.0 - k00 * h00 - k01 * h10, -k00 * h01 - k01 * h11, -k00 * h02 - k01 * h12,
            -k10 * h00 - k11 * h10, 1.0 - k10 * h01 - k11 * h11, -k10 * h02 - k11 * h12,
            -k20 * h00 - k21 * h10, -k20 * h01 - k21 * h11, 1.0 - k20 * h02 - k21 * h12)


def _inv_sym3(p00, p01, p02, p11, p12, p22):
    """The upper triangle of the inverse of a symmetric 3x3, by cofactors; None if not positive definite."""
    a00, a01, a02 = p11 * p22 - p12 * p12, p02 * p12 - p01 * p22, p01 * p12 - p02 * p11
    a11, a12, a22 = p00 * p22 - p02 * p02, p01 * p02 - p00 * p12, p00 * p11 - p01 * p01
    det = p00 * a00 + p01 * a01 + p02 * a02
    if not det > 0.0:
        return None
    return a00 / det, a01 / det, a02 / det, a11 / det, a12 / det, a22 / det


def camera_consider_update(x, P, z, predecessor_xy, R, predecessor_P, C,
                           gate: float = _INF) -> ConsiderUpdate:
    """The camera update with the predecessor's pose *considered* (:func:`lfteach.ekf.consider_update`).

    Implements Eqs. (14)-(21) (errata 1, 4 and 6) with the cross-covariance ``C`` between the
    follower's error and the predecessor's kept, so an error the two estimates share is not
    counted as fresh noise at every step. ``C = 0`` gives :func:`camera_update` with
    ``predecessor_P`` folded into ``R``.

    The predecessor's pose error ``e_l`` splits into the part the follower's error explains,
    ``G e_f`` with ``G = C^T P^-1``, and an independent rest with covariance ``P_l - G C``. With
    ``J = dh/d(pose_l) = [-H[:, :2], 0]`` the reading then depends on the follower through
    ``H + J G`` and its noise gains ``J (P_l - G C) J^T``: :func:`update2` does the rest. Then

        A  = I - K H                (the follower's own error, moved by the update)
        C' = A C - K J P_l

    Parameters
    ----------
    x, P : tuples of 3 and 9 floats
        The follower's prior pose and covariance.
    z, predecessor_xy, R, gate
        As :func:`camera_update`.
    predecessor_P : tuple of 9 floats
        The predecessor's whole pose covariance, row-major.
    C : tuple of 9 floats
        ``E[e_f e_l^T]``, row-major 3x3.

    Returns
    -------
    ConsiderUpdate
        ``(update, C, A)``.
    """
    g = _camera_geometry(x, P, z, predecessor_xy, R)
    if type(g) is KernelUpdate:
        return ConsiderUpdate(g, C, _I9)
    y, H, *_, sd2, sa2 = g
    try:
        p00, p01, p02, _, p11, p12, _, _, p22 = map(_f, P)
        l00, l01, _, _, l11, _, _, _, _ = map(_f, predecessor_P)
        c00, c01, _, c10, c11, _, c20, c21, _ = map(_f, C)
    except (TypeError, ValueError):
        _check_sizes(P=P, C=C)
        if len(predecessor_P) != 9:
            raise ValueError(f"predecessor_P must hold 9 floats (row-major 3x3), "
                             f"got {len(predecessor_P)}") from None
        _check_numbers(P=P, predecessor_P=predecessor_P, C=C)
        raise
    inv = _inv_sym3(p00, p01, p02, p11, p12, p22)  # P^-1
    if inv is None:
        raise ValueError(f"P must be positive definite, got {P!r}")
    a00, a01, a02, a11, a12, a22 = inv
    # G = C^T P^-1, rows 0 and 1 only (J has no heading column): g_a = column a of C, times P^-1
    g00 = c00 * a00 + c10 * a01 + c20 * a02
    g01 = c00 * a01 + c10 * a11 + c20 * a12
    g02 = c00 * a02 + c10 * a12 + c20 * a22
    g10 = c01 * a00 + c11 * a01 + c21 * a02
    g11 = c01 * a01 + c11 * a11 + c21 * a12
    g12 = c01 * a02 + c11 * a12 + c21 * a22
    He, R_eff = considered(H, (g00, g01, g02, g10, g11, g12), (c00, c01, c10, c11, c20, c21), l00, l01, l11,
                            sd2, sa2)
    u = update2(x, P, y, He, R_eff, gate)
    if not u.accepted:
        return ConsiderUpdate(u, C, _I9)
    A = error_transition(u.K, H)
    KJ = gain_times_j(u.K, H)
    return ConsiderUpdate(u, cross_update(A, KJ, (C,), (), predecessor_P)[0], A, KJ)


def considered(H, G, C, l00, l01, l11, sd2, sa2):
    """The consider update's effective ``H`` and ``R`` (:func:`camera_consider_update`), multiplied out.

    ``G`` holds rows 0 and 1 of ``C^T P^-1`` and ``C`` columns 0 and 1 of the cross-covariance (the
    camera's ``J`` has no heading column). Pure arithmetic: floats, or the rows of
    :mod:`lfteach._engine.rows`.
    """
    g00, g01, g02, g10, g11, g12 = G
    c00, c01, c10, c11, c20, c21 = C
    # J's position block, = -H[:, :2]
    j00, j01, j10, j11 = -H[0], -H[1], -H[3], -H[4]
    # H_eff = H + J G (2x3)
    He = (H[0] + j00 * g00 + j01 * g10, H[1] + j00 * g01 + j01 * g11, H[2] + j00 * g02 + j01 * g12,
          H[3] + j10 * g00 + j11 * g10, H[4] + j10 * g01 + j11 * g11, H[5] + j10 * g02 + j11 * g12)
    # X = P_l - G C, its position block (symmetric)
    x00 = l00 - (g00 * c00 + g01 * c10 + g02 * c20)
    x01 = l01 - (g00 * c01 + g01 * c11 + g02 * c21)
    x11 = l11 - (g10 * c01 + g11 * c11 + g12 * c21)
    # R_eff = R + J X J^T
    u0, u1 = j00 * x00 + j01 * x01, j00 * x01 + j01 * x11
    w0, w1 = j10 * x00 + j11 * x01, j10 * x01 + j11 * x11
    return He, (sd2 + u0 * j00 + u1 * j01, u0 * j10 + u1 * j11, sa2 + w0 * j10 + w1 * j11)


def gain_times_j(K, H):
    """``K J`` for the camera (3x3, row-major, last column zero), ``J = [-H[:, :2], 0]``."""
    k00, k01, k10, k11, k20, k21 = K
    j00, j01, j10, j11 = -H[0], -H[1], -H[3], -H[4]
    return (k00 * j00 + k01 * j10, k00 * j01 + k01 * j11, 0.0,
            k10 * j00 + k11 * j10, k10 * j01 + k11 * j11, 0.0,
            k20 * j00 + k21 * j10, k20 * j01 + k21 * j11, 0.0)


def mm3(a, b) -> tuple:
    """``a @ b`` for two row-major 3x3 tuples."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (
        a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21,
        a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21,
        a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21,
        a20 * b02 + a21 * b12 + a22 * b22,
    )


def mm3t(a, b) -> tuple:
    """``a @ b^T`` for two row-major 3x3 tuples."""
    return mm3(a, (b[0], b[3], b[6], b[1], b[4], b[7], b[2], b[5], b[8]))


_Z9 = (0.0,) * 9


def cross_predict(F, cross, transitions) -> tuple:
    """:func:`lfteach.crosscov.predict_cross` on row-major 3x3 tuples (one robot, design a).

    >>> cross_predict(_I9, [tuple(0.1 * v for v in _I9)], [(tuple(0.5 * v for v in _I9), None)])[0][0]
    0.05
    """
    out, prev = [], None
    for S, tr in zip(cross, transitions, strict=True):
        if tr is None:
            T = _Z9
        else:
            M, N = tr
            T = mm3t(mm3(F, S), M)
            if N is not None and prev is not None:
                T = tuple(map(_add, T, mm3t(prev, N)))
        out.append(T)
        prev = T
    return tuple(out)


def cross_update(A, KJ, T, predecessor_cross, predecessor_P) -> tuple:
    """:func:`lfteach.crosscov.update_cross` on row-major 3x3 tuples (one robot, design a)."""
    X = (*predecessor_cross, predecessor_P)
    if len(X) != len(T):
        raise ValueError(f"the predecessor must relay one cross-covariance per robot ahead of it: "
                         f"{len(T) - 1} expected, got {len(predecessor_cross)}")
    return tuple(_ab_minus_cd(A, Tj, KJ, Xj) for Tj, Xj in zip(T, X, strict=True))


def _ab_minus_cd(a, b, c, d) -> tuple:
    """``a @ b - c @ d`` for row-major 3x3 tuples, in one pass."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = c
    d00, d01, d02, d10, d11, d12, d20, d21, d22 = d
    return (
        a00 * b00 + a01 * b10 + a02 * b20 - c00 * d00 - c01 * d10 - c02 * d20,
        a00 * b01 + a01 * b11 + a02 * b21 - c00 * d01 - c01 * d11 - c02 * d21,
        a00 * b02 + a01 * b12 + a02 * b22 - c00 * d02 - c01 * d12 - c02 * d22,
        a10 * b00 + a11 * b10 + a12 * b20 - c10 * d00 - c11 * d10 - c12 * d20,
        a10 * b01 + a11 * b11 + a12 * b21 - c10 * d01 - c11 * d11 - c12 * d21,
        a10 * b02 + a11 * b12 + a12 * b22 - c10 * d02 - c11 * d12 - c12 * d22,
        a20 * b00 + a21 * b10 + a22 * b20 - c20 * d00 - c21 * d10 - c22 * d20,
        a20 * b01 + a21 * b11 + a22 * b21 - c20 * d01 - c21 * d11 - c22 * d21,
        a20 * b02 + a21 * b12 + a22 * b22 - c20 * d02 - c21 * d12 - c22 * d22,
    )


def cross_limit(C, P, predecessor_P) -> tuple:
    """:func:`lfteach.crosscov.limit_cross` on row-major 3x3 tuples (one robot, design a)."""
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    inv = _inv_sym3(p00, p01, p02, p11, p12, p22)
    if inv is None:
        return C
    a00, a01, a02, a11, a12, a22 = inv
    c00, c01, _, c10, c11, _, c20, c21, _ = C
    # columns 0, 1 of P^-1 C, then Y = (C^T P^-1 C)[:2, :2]
    u0 = a00 * c00 + a01 * c10 + a02 * c20
    u1 = a01 * c00 + a11 * c10 + a12 * c20
    u2 = a02 * c00 + a12 * c10 + a22 * c20
    v0 = a00 * c01 + a01 * c11 + a02 * c21
    v1 = a01 * c01 + a11 * c11 + a12 * c21
    v2 = a02 * c01 + a12 * c11 + a22 * c21
    y00 = c00 * u0 + c10 * u1 + c20 * u2
    y01 = c00 * v0 + c10 * v1 + c20 * v2
    y11 = c01 * v0 + c11 * v1 + c21 * v2
    l00, l01, l11 = predecessor_P[0], predecessor_P[1], predecessor_P[4]
    # the largest lambda with det(Y - lambda L) = 0
    a = l00 * l11 - l01 * l01
    b = y00 * l11 + y11 * l00 - 2.0 * y01 * l01
    c = y00 * y11 - y01 * y01
    if not a > 0.0:
        return C
    lam = (b + _sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    if not lam > CROSS_LIMIT:
        return C
    g = _sqrt(CROSS_LIMIT / lam)
    return tuple(g * v for v in C)
