"""The Extended Kalman Filter: predict (Eqs. 3-4) and update (Eqs. 9-13).

The filter's belief about a robot is a mean ``x`` and a covariance ``P``. Two
pure functions move it:

* :func:`predict` pushes the mean through the nonlinear motion model ``f``
  (Eq. 3) and the covariance through its Jacobian ``F`` (Eq. 4):
  ``P = F P F^T + Q``.
* :func:`update` corrects the prediction with a measurement ``z``:
  innovation ``y = z - h(x)`` (Eq. 9, with a residual function so an angle is
  wrapped, erratum 4), ``S = H P H^T + R`` (Eq. 10), ``K = P H^T S^-1``
  (Eq. 11), ``x = x + K y`` (Eq. 12) and the covariance in **Joseph form**
  ``P = (I - K H) P (I - K H)^T + K R K^T`` (erratum 5, a numerical caution: Eq. 13
  as printed is exact for the optimal gain, but loses symmetry and positive
  definiteness to round-off, and is wrong for any other gain), then symmetrised.

Nothing is stored on an object: :func:`update` returns the new belief with its
diagnostics (innovation, S, K, NIS). Both functions broadcast over leading batch
axes, so a Monte Carlo batch of filters is one call.

Robustness, so NaN or inf never reaches the state:

* a measurement component that is NaN or inf is *dropped*; the finite
  components are still fused (a GPS fix with one NaN axis updates the other);
  with no finite component the update is skipped;
* an optional Mahalanobis gate rejects outliers (``gate_probability``);
* if an update would produce a non-finite mean or covariance (a degenerate
  geometry), it is rejected and the prior kept; ``accepted`` says which.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_probability
from lfteach.angles import wrap_angle

__all__ = [
    "Belief",
    "ConsiderResult",
    "SingularInnovationError",
    "UpdateResult",
    "chi2_gate_threshold",
    "consider_update",
    "joseph_update",
    "mahalanobis_gate",
    "predict",
    "update",
]



class Belief(NamedTuple):
    """A Gaussian belief: mean ``x`` (..., n) and covariance ``P`` (..., n, n)."""

    x: np.ndarray
    P: np.ndarray


class UpdateResult(NamedTuple):
    """What :func:`update` returns: the new belief and the step's diagnostics.

    Attributes
    ----------
    x : ndarray, shape (..., n)
        Posterior mean (the prior where the update was not accepted).
    P : ndarray, shape (..., n, n)
        Posterior covariance, symmetric (the prior where not accepted).
    y : ndarray, shape (..., m)
        Innovation ``z - h(x)`` (Eq. 9); 0 for dropped components.
    S : ndarray, shape (..., m, m)
        Innovation covariance (Eq. 10).
    K : ndarray, shape (..., n, m)
        Kalman gain (Eq. 11).
    nis : float or ndarray, shape (...)
        Normalised innovation squared ``y^T S^-1 y``; chi-square with ``dof``
        degrees of freedom for a consistent filter.
    dof : int or ndarray, shape (...)
        Number of measurement components that were finite and fused.
    accepted : bool or ndarray, shape (...)
        Whether the update changed the belief.
    """

    x: np.ndarray
    P: np.ndarray
    y: np.ndarray
    S: np.ndarray
    K: np.ndarray
    nis: float | np.ndarray
    dof: int | np.ndarray
    accepted: bool | np.ndarray


class ConsiderResult(NamedTuple):
    """What :func:`consider_update` returns.

    Attributes
    ----------
    update : UpdateResult
        The update of the filter's own state, as :func:`update` returns it (its
        ``K`` is the consider gain).
    C : ndarray, shape (..., n, k)
        Cross-covariance ``E[e_x e_c^T]`` between the state's error and the
        considered quantity's error after the update (the prior's where the update
        was not accepted).
    A : ndarray, shape (..., n, n)
        ``I - K H``: how the update maps the prior's own error into the
        posterior's (the identity where not accepted). A robot that broadcasts its
        estimate also broadcasts this, so that the robots using its estimate can
        keep their cross-covariance with it.
    """

    update: UpdateResult
    C: np.ndarray
    A: np.ndarray


class SingularInnovationError(ValueError):
    """The innovation covariance ``S = H P H^T + R`` (Eq. 10) cannot be inverted in floating point.

    With a positive definite ``R`` this only happens under extreme tuning (``H P
    H^T`` so large that ``R`` is lost in its round-off). A ``ValueError``, so code
    that catches that keeps working; the simulation catches this class to skip
    such a reading instead of ending the run.
    """


_SINGULAR_S = "update: S = H P H^T + R is singular; R must be positive definite"


def _inverse(S: np.ndarray) -> np.ndarray:
    """``S^-1`` for Eq. (11); :class:`SingularInnovationError` if ``S`` cannot be inverted."""
    try:
        return np.linalg.inv(S)
    except np.linalg.LinAlgError:
        raise SingularInnovationError(_SINGULAR_S) from None


def _scalar(a):
    """A 0-d result as a Python number (one filter's NIS prints ``2.5``, not ``np.float64(2.5)``)."""
    return np.asarray(a).item() if np.ndim(a) == 0 else a


def _all_finite(a: np.ndarray) -> bool:
    return bool(np.isfinite(a).all())


def predict(
    x,
    P,
    f: Callable[..., np.ndarray],
    F_jacobian: Callable[..., np.ndarray],
    Q,
    args: Sequence = (),
) -> Belief:
    """EKF prediction: mean through the model, covariance through its Jacobian.

    Implements Eqs. (3)-(4).

        x = f(x, *args)                 (3)
        P = F P F^T + Q,  F = df/dx     (4)

    ``F`` is evaluated at the prior mean. The result is symmetrised.

    Parameters
    ----------
    x : array_like, shape (..., n)
        Prior mean.
    P : array_like, shape (..., n, n)
        Prior covariance.
    f : callable
        Motion model ``f(x, *args) -> (..., n)``, e.g.
        :func:`lfteach.kinematics.unicycle_step` with ``args=(u, dt)``.
    F_jacobian : callable
        Its Jacobian ``F_jacobian(x, *args) -> (..., n, n)``.
    Q : array_like, shape (..., n, n)
        Process noise covariance for this step (symmetric, PSD).
    args : sequence, optional
        Extra arguments passed to both ``f`` and ``F_jacobian``.

    Returns
    -------
    Belief
        ``(x, P)`` after the step.

    Raises
    ------
    ValueError
        If the prior or the predicted belief is not finite (for instance a NaN
        wheel speed in ``args``), naming which.

    Examples
    --------
    >>> from lfteach.kinematics import unicycle_step, unicycle_jacobian_x
    >>> x, P = predict([0.0, 0.0, 0.0], np.eye(3) * 0.01, unicycle_step, unicycle_jacobian_x,
    ...                np.eye(3) * 1e-4, args=([1.0, 0.0], 0.1))
    >>> x
    array([0.1, 0. , 0. ])
    >>> float(P[1, 2])     # heading uncertainty now moves the robot sideways
    0.001
    """
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    F = F_jacobian(x, *args)
    x_new = f(x, *args)
    with np.errstate(invalid="ignore", over="ignore"):  # checked below, with a clear message
        P_new = F @ P @ F.mT + Q  # (4)
        P_new = 0.5 * (P_new + P_new.mT)
    # Checking the result is enough: a non-finite prior, input or Q shows up here.
    if not (_all_finite(x_new) and _all_finite(P_new)):
        if not (_all_finite(x) and _all_finite(P)):
            raise ValueError("predict: the prior x and P must be finite")
        raise ValueError(
            "predict: the predicted state is not finite; check the model inputs (args) and Q"
        )
    return Belief(x_new, P_new)


def joseph_update(P, K, H, R) -> np.ndarray:
    """Covariance after an update with gain ``K``, in Joseph form, symmetrised.

    Implements Eq. (13), corrected to the Joseph form (erratum 5).

        P = (I - K H) P (I - K H)^T + K R K^T

    It equals the printed ``(I - K H) P`` only for the optimal gain, and only in
    exact arithmetic; it is right for *any* gain and stays symmetric positive
    semi-definite under round-off.

    Parameters
    ----------
    P : array_like, shape (..., n, n)
        Prior covariance.
    K : array_like, shape (..., n, m)
        The gain actually applied.
    H : array_like, shape (..., m, n)
        Measurement Jacobian.
    R : array_like, shape (..., m, m)
        Measurement noise covariance.

    Returns
    -------
    ndarray, shape (..., n, n)

    Examples
    --------
    >>> # scalar: P = 1, R = 1, optimal K = 0.5 gives 0.5; a half-size gain gives more
    >>> float(joseph_update([[1.0]], [[0.5]], [[1.0]], [[1.0]])[0, 0])
    0.5
    >>> float(joseph_update([[1.0]], [[0.25]], [[1.0]], [[1.0]])[0, 0])
    0.625
    """
    P = np.asarray(P, dtype=float)
    K = np.asarray(K, dtype=float)
    I_KH = np.eye(P.shape[-1]) - K @ np.asarray(H, dtype=float)
    P_new = I_KH @ P @ I_KH.mT + K @ np.asarray(R, dtype=float) @ K.mT  # (13), Joseph form
    return 0.5 * (P_new + P_new.mT)


@functools.lru_cache(maxsize=256)
def _chi2_ppf(probability: float, dof: int) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(probability, dof))


def chi2_gate_threshold(probability: float, dof: int) -> float:
    """Squared Mahalanobis distance that a fraction ``probability`` of good measurements stays under.

    Implements the outlier gate used with Eqs. (9)-(10).

    For a consistent filter the NIS ``y^T S^-1 y`` is chi-square distributed with
    ``dof`` degrees of freedom; a 99% gate on a 2-D fix is 9.21.

    Parameters
    ----------
    probability : float
        Gate probability in (0, 1), e.g. 0.99.
    dof : int
        Degrees of freedom (number of measurement components), >= 1.

    Returns
    -------
    float

    Examples
    --------
    >>> round(chi2_gate_threshold(0.99, 2), 2)
    9.21
    """
    p = check_probability("gate_probability", probability)
    if not 0.0 < p < 1.0:
        raise ValueError(f"gate_probability must be in (0, 1), got {p!r}")
    if int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a whole number >= 1, got {dof!r}")
    return _chi2_ppf(p, int(dof))


def mahalanobis_gate(y, S, probability: float = 0.99):
    """Mahalanobis distance of an innovation and whether it passes a chi-square gate.

    Implements the outlier gate used with Eqs. (9)-(10).

    Parameters
    ----------
    y : array_like, shape (..., m)
        Innovation.
    S : array_like, shape (..., m, m)
        Its covariance.
    probability : float, optional
        Gate probability; the threshold is :func:`chi2_gate_threshold` with m dof.

    Returns
    -------
    d2 : float or ndarray, shape (...)
        ``y^T S^-1 y``.
    accepted : bool or ndarray, shape (...)
        ``d2 <= threshold``.

    Examples
    --------
    >>> mahalanobis_gate([20.0, 0.0], np.eye(2) * 0.5)
    (800.0, False)
    """
    y = np.asarray(y, dtype=float)
    S = np.asarray(S, dtype=float)
    d2 = np.einsum("...i,...i->...", y, np.linalg.solve(S, y[..., None])[..., 0])
    ok = d2 <= chi2_gate_threshold(probability, y.shape[-1])
    if np.ndim(d2) == 0:
        return float(d2), bool(ok)
    return d2, ok


@functools.lru_cache(maxsize=64)
def _gate_table(probability: float, top: int) -> np.ndarray:
    """Gate thresholds for 0..top degrees of freedom (none for 0: nothing fused, nothing gated)."""
    table = np.array([np.inf] + [chi2_gate_threshold(probability, k) for k in range(1, top + 1)])
    table.flags.writeable = False
    return table


def _gate_thresholds(probability: float, dof) -> np.ndarray:
    dof = np.asarray(dof)
    top = int(dof.max(initial=0))
    return _gate_table(probability, top)[np.clip(dof, 0, top)]


def _check_update_inputs(x: np.ndarray, P: np.ndarray, R: np.ndarray) -> None:
    """Called only when an update came out non-finite: say which input is to blame.

    If the inputs are fine, the cause is the geometry (``h`` or ``H`` not finite
    at ``x``) and the update is simply rejected.
    """
    if not (_all_finite(x) and _all_finite(P)):
        raise ValueError("update: the prior x and P must be finite")
    if not _all_finite(R):
        raise ValueError("update: R must be finite")


def update(
    x,
    P,
    z,
    h: Callable[..., np.ndarray],
    H_jacobian: Callable[..., np.ndarray],
    R,
    *,
    args: Sequence = (),
    residual: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    gate_probability: float | None = None,
    angular_states: Sequence[int] = (2,),
) -> UpdateResult:
    """EKF measurement update with a wrapped residual and the Joseph form.

    Implements Eqs. (9)-(13), with Eq. (13) in Joseph form (erratum 5) and a wrapped residual (erratum 4).

        y = residual(z, h(x))           (9)
        S = H P H^T + R                 (10)
        K = P H^T S^-1                  (11)
        x = x + K y                     (12)
        P = (I-KH) P (I-KH)^T + K R K^T (13, Joseph form)

    Parameters
    ----------
    x : array_like, shape (..., n)
        Predicted mean.
    P : array_like, shape (..., n, n)
        Predicted covariance.
    z : array_like, shape (..., m)
        Measurement. Non-finite components are dropped (see Notes).
    h : callable
        Measurement model ``h(x, *args) -> (..., m)``.
    H_jacobian : callable
        Its Jacobian ``H_jacobian(x, *args) -> (..., m, n)``.
    R : array_like, shape (..., m, m)
        Measurement noise covariance (symmetric positive definite).
    args : sequence, optional
        Extra arguments for ``h`` and ``H_jacobian`` (e.g. the leader position).
    residual : callable, optional
        ``residual(z, z_pred) -> (..., m)``; default ``z - z_pred``. Pass
        :func:`lfteach.sensors.camera_residual` for range and bearing.
    gate_probability : float, optional
        If given, an update whose NIS exceeds the chi-square quantile at this
        probability (dof = number of fused components) is rejected.
    angular_states : sequence of int, optional
        Indices of state entries that are angles, wrapped after the update
        (default: the heading, index 2).

    Returns
    -------
    UpdateResult
        ``(x, P, y, S, K, nis, dof, accepted)``; where ``accepted`` is False the
        prior is returned unchanged.

    Notes
    -----
    A component of ``z`` that is NaN or inf is removed from the update by zeroing
    its row of ``H`` and its innovation and giving it unit variance uncorrelated
    with the rest; the result equals an update with only the finite components
    (tested). This keeps a batch of filters one array even when some of them lack
    part of a fix.

    Examples
    --------
    >>> from lfteach.sensors import gps_model, gps_jacobian
    >>> res = update([0.0, 0.0, 0.0], np.eye(3), [1.0, 2.0], gps_model, gps_jacobian,
    ...              np.eye(2))
    >>> res.x, res.nis
    (array([0.5, 1. , 0. ]), 2.5)
    >>> update([0.0, 0.0, 0.0], np.eye(3), [np.nan, 2.0], gps_model, gps_jacobian,
    ...        np.eye(2)).x     # the NaN axis is dropped, the other one fused
    array([0., 1., 0.])
    """
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    z = np.asarray(z, dtype=float)
    R = np.asarray(R, dtype=float)
    m = z.shape[-1]
    if R.shape[-2:] != (m, m):
        raise ValueError(f"update: R must be {m}x{m} for a {m}-component z, got shape {R.shape}")

    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        # Non-finite numbers (a NaN prior, a degenerate geometry) are caught once,
        # on the result, below; no warning from inside numpy in the meantime.
        z_pred = np.asarray(h(x, *args), dtype=float)
        H = np.asarray(H_jacobian(x, *args), dtype=float)
        # A dropped component: zero innovation, zero row of H, unit variance uncorrelated with the rest.
        valid = np.isfinite(z)
        z = np.where(valid, z, z_pred)
        y = residual(z, z_pred) if residual is not None else z - z_pred  # (9)
        y = np.where(valid, y, 0.0)
        H = H * valid[..., :, None]
        keep = valid[..., :, None] & valid[..., None, :]
        R = np.where(keep, R, 0.0) + np.where(valid, 0.0, 1.0)[..., None] * np.eye(m)
        dof = valid.sum(axis=-1)

        PHt = P @ H.mT
        S = H @ PHt + R  # (10)
        S_inv = _inverse(S)
        K = PHt @ S_inv  # (11)
        x_new = x + (K @ y[..., None])[..., 0]  # (12)
        for i in angular_states:
            x_new[..., i] = wrap_angle(x_new[..., i])
        nis = (y[..., None, :] @ S_inv @ y[..., :, None])[..., 0, 0]
        P_new = joseph_update(P, K, H, R)  # (13), Joseph form
    return _finish_update(x, P, R, x_new, P_new, y, S, K, nis, dof, gate_probability)


def consider_update(
    x,
    P,
    C,
    z,
    h: Callable[..., np.ndarray],
    H_jacobian: Callable[..., np.ndarray],
    J_jacobian: Callable[..., np.ndarray],
    R,
    P_c,
    *,
    args: Sequence = (),
    residual: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    gate_probability: float | None = None,
    angular_states: Sequence[int] = (2,),
) -> ConsiderResult:
    """An update with a measurement that also depends on an uncertain quantity the filter does not estimate.

    Implements Eqs. (9)-(13) for a measurement ``z = h(x, c) + v`` of the
    state ``x`` *and* of a quantity ``c`` known only through an estimate with
    covariance ``P_c``, whose error is correlated with the state's:
    ``C = E[e_x e_c^T]``. This is Schmidt's *consider* update: ``c`` is not
    corrected, but its uncertainty and its correlation with ``x`` are
    accounted for. For the camera of Eqs. (14)-(21), ``c`` is the broadcast
    position (or pose) of the robot ahead. With ``C = 0`` it is the update with
    ``c``'s covariance folded into the noise, ``R + J P_c J^T`` (erratum 6);
    with ``C != 0`` it no longer counts an error the two estimates share as
    fresh noise at every step.

    With ``J = dh/dc``, the gain and covariances are those of the joint
    update of ``[x, c]`` with covariance ``[[P, C], [C^T, P_c]]``, kept for the
    rows of ``x`` (tested):

        S  = H P H^T + H C J^T + J C^T H^T + J P_c J^T + R
        K  = (P H^T + C J^T) S^-1
        C' = (I - K H) C - K J P_c

    It is computed by splitting ``c``'s error into the part explained by
    ``x``'s, ``C^T P^-1 e_x``, and the rest, independent of ``e_x``: the
    measurement then depends on ``x`` through ``H + J C^T P^-1`` and its noise
    gains ``J (P_c - C^T P^-1 C) J^T``, and :func:`update` does the rest
    (Joseph form, gate, dropped components, rejections) unchanged.

    Parameters
    ----------
    x, P : array_like, shapes (..., n) and (..., n, n)
        Predicted mean and covariance.
    C : array_like, shape (..., n, k)
        Cross-covariance between ``x``'s error and ``c``'s.
    z : array_like, shape (..., m)
        Measurement; non-finite components are dropped as in :func:`update`.
    h : callable
        ``h(x, *args) -> (..., m)``, with ``c``'s estimate among ``args``.
    H_jacobian, J_jacobian : callable
        ``dh/dx -> (..., m, n)`` and ``dh/dc -> (..., m, k)``, same arguments as ``h``.
    R : array_like, shape (..., m, m)
        Measurement noise covariance.
    P_c : array_like, shape (..., k, k)
        Covariance of ``c``'s estimate; ``[[P, C], [C^T, P_c]]`` must be positive
        semi-definite.
    args, residual, gate_probability, angular_states
        As :func:`update`.

    Returns
    -------
    ConsiderResult
        ``(update, C, A)``.

    Examples
    --------
    >>> from lfteach.sensors import gps_model, gps_jacobian
    >>> # a "GPS" that reads x + c: with c uncorrelated, its variance adds to R
    >>> h = lambda x, c: gps_model(x) + c
    >>> J = lambda x, c: np.eye(2)
    >>> r = consider_update(np.zeros(3), np.eye(3), np.zeros((3, 2)), [1.0, 1.0], h,
    ...                     lambda x, c: gps_jacobian(x), J, np.eye(2), np.eye(2), args=(np.zeros(2),))
    >>> r.update.x.round(3), r.C[0].round(3)
    (array([0.333, 0.333, 0.   ]), array([-0.333,  0.   ]))
    """
    x = np.asarray(x, dtype=float)
    P = np.asarray(P, dtype=float)
    C = np.asarray(C, dtype=float)
    P_c = np.asarray(P_c, dtype=float)
    n, k = x.shape[-1], P_c.shape[-1]
    if C.shape[-2:] != (n, k):
        raise ValueError(f"consider_update: C must be {n}x{k} (state x considered), got shape {C.shape}")
    H = np.asarray(H_jacobian(x, *args), dtype=float)
    J = np.asarray(J_jacobian(x, *args), dtype=float)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        try:
            G = np.linalg.solve(P, C).mT  # C^T P^-1 (P is symmetric), (..., k, n)
        except np.linalg.LinAlgError:
            raise ValueError("consider_update: P must be positive definite") from None
        H_eff = H + J @ G
        R_eff = np.asarray(R, dtype=float) + J @ (P_c - G @ C) @ J.mT
    u = update(x, P, z, h, lambda *_: H_eff, R_eff, args=args, residual=residual,
               gate_probability=gate_probability, angular_states=angular_states)
    accepted = np.asarray(u.accepted)[..., None, None]
    A = np.eye(n) - u.K @ H
    C_new = A @ C - u.K @ J @ P_c
    A = np.where(accepted, A, np.eye(n))
    C_new = np.where(accepted, C_new, C)
    return ConsiderResult(u, C_new, A)


def _finish_update(x, P, R, x_new, P_new, y, S, K, nis, dof, gate_probability) -> UpdateResult:
    """The gate, and the prior kept wherever the update is rejected or came out non-finite."""
    accepted = (dof >= 1) & (nis < np.inf)  # an overflowed NIS (a 1e300 reading) is never fused
    if gate_probability is not None:
        accepted = accepted & (nis <= _gate_thresholds(gate_probability, dof))
    finite = np.isfinite(x_new).all(axis=-1) & np.isfinite(P_new).all(axis=(-2, -1))
    if not finite.all():
        _check_update_inputs(x, P, R)
    accepted = accepted & finite
    x_new = np.where(accepted[..., None], x_new, x)
    P_new = np.where(accepted[..., None, None], P_new, P)
    return UpdateResult(x_new, P_new, y, S, K, _scalar(nis), _scalar(dof), _scalar(accepted))
