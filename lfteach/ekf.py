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
  ``P = (I - K H) P (I - K H)^T + K R K^T`` (erratum 5: Eq. 13 as printed loses
  symmetry and positive definiteness to round-off, and is wrong for any gain
  other than the optimal one), then symmetrised.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_covariance, check_probability
from lfteach.angles import wrap_angle

__all__ = [
    "Belief",
    "EKFConfig",
    "UpdateResult",
    "chi2_gate_threshold",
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


def _read_only(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class EKFConfig:
    """The numbers that define one robot's filter, checked once when it is built.

    Attributes
    ----------
    P0 : array_like, shape (n, n)
        Initial covariance: finite, symmetric, positive definite.
    Q : array_like, shape (n, n)
        Process noise per step (on top of any input noise): finite, symmetric,
        positive semi-definite.
    R : mapping of str to array_like (m, m)
        Measurement noise per sensor name (``"gps"``, ``"camera"``, ...): each
        finite, symmetric, positive definite.
    gate_probability : float, optional
        Chi-square gate for updates, in (0, 1), or None for no gate.

    Examples
    --------
    >>> cfg = EKFConfig(P0=np.eye(3), Q=np.diag([1e-4, 1e-4, 1e-5]), R={"gps": np.eye(2) * 0.25})
    >>> cfg.n, sorted(cfg.R)
    (3, ['gps'])
    >>> EKFConfig(P0=-np.eye(3), Q=np.zeros((3, 3)))
    Traceback (most recent call last):
    ...
    ValueError: P0 must be positive definite (smallest eigenvalue -1)
    """

    P0: np.ndarray
    Q: np.ndarray
    R: Mapping[str, np.ndarray] = field(default_factory=dict)
    gate_probability: float | None = None

    def __post_init__(self):
        P0 = _read_only(check_covariance("P0", self.P0))
        n = P0.shape[-1]
        Q = _read_only(check_covariance("Q", self.Q, n, positive_definite=False))
        if not isinstance(self.R, Mapping):
            raise ValueError(f"R must map sensor names to matrices, got {type(self.R).__name__}")
        R = {str(k): _read_only(check_covariance(f"R[{k!r}]", v)) for k, v in self.R.items()}
        if self.gate_probability is not None:
            p = check_probability("gate_probability", self.gate_probability)
            if not 0.0 < p < 1.0:
                raise ValueError(f"gate_probability must be in (0, 1), got {p!r}")
            object.__setattr__(self, "gate_probability", p)
        object.__setattr__(self, "P0", P0)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", MappingProxyType(R))

    @property
    def n(self) -> int:
        """Size of the state."""
        return int(self.P0.shape[-1])


def _T(A: np.ndarray) -> np.ndarray:
    return A.mT


def _Tc(A: np.ndarray) -> np.ndarray:
    """``A.mT`` as a right-hand operand of ``@``: a contiguous copy for a batch.

    numpy's stacked matmul is about twice as slow on a transposed (strided)
    operand as on a contiguous one; the copy costs less than the difference
    and changes no number.
    """
    return A.mT if A.ndim == 2 else np.ascontiguousarray(A.mT)


def _mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Matrix times vector for one ``(n, m) @ (m,)`` or a batch ``(..., n, m) @ (..., m)``."""
    if v.ndim == 1 and A.ndim == 2:
        return A @ v
    return (A @ v[..., None])[..., 0]


def _inv(S: np.ndarray) -> np.ndarray:
    """Inverse of the innovation covariance; a single 2x2 (every sensor here) by its formula."""
    if S.shape == (2, 2):
        a, b, c, d = S.ravel().tolist()
        det = a * d - b * c
        if det == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return np.array([[d, -b], [-c, a]]) / det
    if S.shape[-2:] == (2, 2):  # a batch of 2x2: the same formula on arrays (LAPACK's loop is slower)
        a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
        det = a * d - b * c
        if (det == 0.0).any():
            raise np.linalg.LinAlgError("singular matrix")
        out = np.empty_like(S)
        out[..., 0, 0] = d / det
        out[..., 0, 1] = -b / det
        out[..., 1, 0] = -c / det
        out[..., 1, 1] = a / det
        return out
    return np.linalg.inv(S)


_all_true = np.logical_and.reduce  # the C reduction, without ndarray.all's Python wrapper


def _all_finite(a: np.ndarray) -> bool:
    return bool(_all_true(np.isfinite(a), axis=None))


@functools.lru_cache(maxsize=16)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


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
        P_new = F @ P @ _Tc(F) + Q
        P_new = 0.5 * (P_new + _T(P_new))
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
    I_KH = _eye(P.shape[-1]) - K @ np.asarray(H, dtype=float)
    P_new = I_KH @ P @ _Tc(I_KH) + K @ np.asarray(R, dtype=float) @ _Tc(K)
    P_new = 0.5 * (P_new + _T(P_new))
    return P_new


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


def _gate_thresholds(probability: float, dof) -> np.ndarray:
    dof = np.asarray(dof)
    top = int(dof.max(initial=0))
    table = np.array([np.inf] + [chi2_gate_threshold(probability, k) for k in range(1, top + 1)])
    return table[np.clip(dof, 0, top)]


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
        valid = np.isfinite(z)
        all_valid = bool(_all_true(valid, axis=None))
        if not all_valid:
            z = np.where(valid, z, z_pred)  # a dropped component gets a zero innovation
        y = residual(z, z_pred) if residual is not None else z - z_pred
        if not all_valid:
            y = np.where(valid, y, 0.0)
            H = H * valid[..., :, None]
            keep = valid[..., :, None] & valid[..., None, :]
            R = np.where(keep, R, 0.0) + np.where(~valid, 1.0, 0.0)[..., None] * np.eye(m)
            dof = valid.sum(axis=-1)
        else:
            dof = m if z.ndim == 1 else np.full(z.shape[:-1], m)

        PHt = P @ _Tc(H)
        S = H @ PHt + R  # (10)
        try:
            S_inv = _inv(S)
        except np.linalg.LinAlgError:
            raise ValueError(
                "update: S = H P H^T + R is singular; R must be positive definite"
            ) from None
        K = PHt @ S_inv  # (11)
        x_new = x + _mv(K, y)  # (12)
        if y.ndim == 1:
            nis = y @ S_inv @ y
        else:
            nis = (y[..., None, :] @ S_inv @ y[..., :, None])[..., 0, 0]
        for i in angular_states:
            x_new[..., i] = wrap_angle(x_new[..., i])
        P_new = joseph_update(P, K, H, R)  # (13), Joseph form

    accepted = (dof >= 1) & (nis < np.inf)  # an overflowed NIS (a 1e300 reading) is never fused
    if gate_probability is not None:
        accepted = accepted & (nis <= _gate_thresholds(gate_probability, dof))
    if x.ndim == 1:
        accepted = bool(accepted) and _all_finite(x_new) and _all_finite(P_new)
        if not accepted:
            _check_update_inputs(x, P, R)
            x_new, P_new = x.copy(), P.copy()
        return UpdateResult(x_new, P_new, y, S, K, float(nis), int(dof), accepted)
    finite = np.isfinite(x_new).all(axis=-1) & np.isfinite(P_new).all(axis=(-1, -2))
    if not finite.all():
        _check_update_inputs(x, P, R)
    accepted = accepted & finite
    x_new = np.where(accepted[..., None], x_new, x)
    P_new = np.where(accepted[..., None, None], P_new, P)
    return UpdateResult(x_new, P_new, y, S, K, nis, dof, accepted)
