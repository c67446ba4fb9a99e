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
    "ConsiderResult",
    "EKFConfig",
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


def _inv3(P: np.ndarray) -> np.ndarray:
    """Inverse of a stack ``(..., 3, 3)`` of symmetric matrices, by cofactors (LAPACK's loop over tiny
    matrices is slower); ``LinAlgError`` if one is singular."""
    p00, p01, p02 = P[..., 0, 0], P[..., 0, 1], P[..., 0, 2]
    p11, p12, p22 = P[..., 1, 1], P[..., 1, 2], P[..., 2, 2]
    a00, a01, a02 = p11 * p22 - p12 * p12, p02 * p12 - p01 * p22, p01 * p12 - p02 * p11
    a11, a12, a22 = p00 * p22 - p02 * p02, p01 * p02 - p00 * p12, p00 * p11 - p01 * p01
    det = p00 * a00 + p01 * a01 + p02 * a02
    if not _all_true(det != 0.0, axis=None):
        raise np.linalg.LinAlgError("singular matrix")
    out = np.stack([a00, a01, a02, a01, a11, a12, a02, a12, a22], axis=-1) / det[..., None]
    return out.reshape(P.shape)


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


class SingularInnovationError(ValueError):
    """The innovation covariance ``S = H P H^T + R`` (Eq. 10) cannot be inverted in floating point.

    With a positive definite ``R`` this only happens under extreme tuning (``H P
    H^T`` so large that ``R`` is lost in its round-off). A ``ValueError``, so code
    that catches that keeps working; the simulation catches this class to skip
    such a reading instead of ending the run.
    """


_SINGULAR_S = "update: S = H P H^T + R is singular; R must be positive definite"


def _entries(A: np.ndarray, rows: int, cols: int) -> list:
    """A stack ``(..., rows, cols)`` as nested lists of its entries, each a contiguous ``(...)`` array.

    One matrix for the whole batch (``A.ndim == 2``) gives Python floats, which
    broadcast against the batch's entries in the arithmetic below.
    """
    if A.ndim == 2:
        return A.tolist()
    flat = A.reshape(-1, rows * cols).T.copy().reshape(rows * cols, *A.shape[:-2])
    return [[flat[i * cols + j] for j in range(cols)] for i in range(rows)]


def _stacked(entries: list, shape: tuple) -> np.ndarray:
    """The inverse of :func:`_entries`: ``(*batch, *shape)`` from a flat list of ``(*batch)`` arrays."""
    out = np.stack(entries)
    return np.moveaxis(out.reshape(*shape, *out.shape[1:]), tuple(range(len(shape))),
                       tuple(range(-len(shape), 0)))


def _update_3x2(x, P, H, R, y, valid, angular_states):
    """Eqs. (10)-(13) for a batch of 3-state filters and a 2-component measurement, entry by entry.

    The same algebra as the general path of :func:`update`, the same Joseph form
    (erratum 5) and the same treatment of a missing component (``valid``
    False: its row of ``H`` and its innovation zeroed, unit variance), written
    out on one ``(...)`` array per matrix entry. numpy's stacked ``@`` on
    ``(B, 3, 3)`` runs a generic loop over tiny matrices; the ~250 element-wise
    operations on contiguous rows here cost less. Tested equal to the general
    path (to round-off) in ``tests/test_ekf.py``.
    """
    p, h, r = _entries(P, 3, 3), _entries(H, 2, 3), _entries(R, 2, 2)
    y0, y1 = np.moveaxis(y, -1, 0)
    if valid is None:
        dof = np.full(x.shape[:-1], 2)
    else:
        v0, v1 = np.moveaxis(valid, -1, 0)
        y0, y1 = np.where(v0, y0, 0.0), np.where(v1, y1, 0.0)
        h = [[hj * v0 for hj in h[0]], [hj * v1 for hj in h[1]]]
        both = v0 & v1
        r = [[np.where(v0, r[0][0], 1.0), np.where(both, r[0][1], 0.0)],
             [np.where(both, r[1][0], 0.0), np.where(v1, r[1][1], 1.0)]]
        dof = v0.astype(np.int64) + v1
    (h00, h01, h02), (h10, h11, h12) = h
    # C = P H^T (3 x 2); S = H C + R (10)
    c = [(pi[0] * h00 + pi[1] * h01 + pi[2] * h02, pi[0] * h10 + pi[1] * h11 + pi[2] * h12) for pi in p]
    s00 = h00 * c[0][0] + h01 * c[1][0] + h02 * c[2][0] + r[0][0]
    s01 = h00 * c[0][1] + h01 * c[1][1] + h02 * c[2][1] + r[0][1]
    s10 = h10 * c[0][0] + h11 * c[1][0] + h12 * c[2][0] + r[1][0]
    s11 = h10 * c[0][1] + h11 * c[1][1] + h12 * c[2][1] + r[1][1]
    det = s00 * s11 - s01 * s10
    if not _all_true(det != 0.0, axis=None):
        raise SingularInnovationError(_SINGULAR_S)
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    # K = C S^-1 (11); x = x + K y (12); NIS = y^T S^-1 y
    k = [(ci[0] * i00 + ci[1] * i10, ci[0] * i01 + ci[1] * i11) for ci in c]
    xs = np.moveaxis(x, -1, 0)
    x_new = [xs[i] + k[i][0] * y0 + k[i][1] * y1 for i in range(3)]
    for i in angular_states:
        x_new[i] = wrap_angle(x_new[i])
    nis = (y0 * i00 + y1 * i10) * y0 + (y0 * i01 + y1 * i11) * y1
    # (13), Joseph form: A P A^T + K R K^T with A = I - K H
    a = [[(1.0 if i == j else 0.0) - k[i][0] * h[0][j] - k[i][1] * h[1][j] for j in range(3)]
         for i in range(3)]
    ap = [[a[i][0] * p[0][j] + a[i][1] * p[1][j] + a[i][2] * p[2][j] for j in range(3)] for i in range(3)]
    kr = [(ki[0] * r[0][0] + ki[1] * r[1][0], ki[0] * r[0][1] + ki[1] * r[1][1]) for ki in k]
    upper = {}
    for i in range(3):
        for j in range(i, 3):
            upper[i, j] = (ap[i][0] * a[j][0] + ap[i][1] * a[j][1] + ap[i][2] * a[j][2]
                           + kr[i][0] * k[j][0] + kr[i][1] * k[j][1])
    # every off-diagonal entry computed once and mirrored: exactly symmetric
    batch = x.shape[:-1]
    P_new = np.stack([upper[min(i, j), max(i, j)] for i in range(3) for j in range(3)], axis=-1)
    return (np.stack(x_new, axis=-1), P_new.reshape(*batch, 3, 3), _stacked([y0, y1], (2,)),
            _stacked([s00, s01, s10, s11], (2, 2)), _stacked([kk for ki in k for kk in ki], (3, 2)), nis, dof)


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
        if m == 2 and x.ndim >= 2 and P.shape == (*x.shape, 3) and x.shape[-1] == 3:
            x_new, P_new, y, S, K, nis, dof = _update_3x2(x, P, H, R, y, None if all_valid else valid,
                                                          angular_states)
            return _finish_update(x, P, R, x_new, P_new, y, S, K, nis, dof, gate_probability)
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
            raise SingularInnovationError(_SINGULAR_S) from None
        K = PHt @ S_inv  # (11)
        x_new = x + _mv(K, y)  # (12)
        if y.ndim == 1:
            nis = y @ S_inv @ y
        else:
            nis = (y[..., None, :] @ S_inv @ y[..., :, None])[..., 0, 0]
        for i in angular_states:
            x_new[..., i] = wrap_angle(x_new[..., i])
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
            # C^T P^-1, (..., k, n)
            G = _Tc(C) @ _inv3(P) if n == 3 and P.ndim > 2 else _T(np.linalg.solve(P, C))
        except np.linalg.LinAlgError:
            raise ValueError("consider_update: P must be positive definite") from None
        H_eff = H + J @ G
        R_eff = np.asarray(R, dtype=float) + J @ (P_c - G @ C) @ _Tc(J)
    u = update(x, P, z, h, lambda *_: H_eff, R_eff, args=args, residual=residual,
               gate_probability=gate_probability, angular_states=angular_states)
    A = _eye(n) - u.K @ H
    C_new = A @ C - u.K @ J @ P_c
    acc = np.asarray(u.accepted)
    A = np.where(acc[..., None, None], A, _eye(n))
    C_new = np.where(acc[..., None, None], C_new, C)
    return ConsiderResult(u, C_new, A)


def _finish_update(x, P, R, x_new, P_new, y, S, K, nis, dof, gate_probability) -> UpdateResult:
    """The gate, and the prior kept wherever the update is rejected or came out non-finite."""
    accepted = (dof >= 1) & (nis < np.inf)  # an overflowed NIS (a 1e300 reading) is never fused
    if gate_probability is not None:
        accepted = accepted & (nis <= _gate_thresholds(gate_probability, dof))
    if x.ndim == 1:
        accepted = bool(accepted) and _all_finite(x_new) and _all_finite(P_new)
        if not accepted:
            _check_update_inputs(x, P, R)
            x_new, P_new = x.copy(), P.copy()
        return UpdateResult(x_new, P_new, y, S, K, float(nis), int(dof), accepted)
    n = x.shape[-1]
    finite = _all_true(np.isfinite(x_new), axis=-1) & _all_true(
        np.isfinite(P_new.reshape(*P_new.shape[:-2], n * n)), axis=-1)
    if not finite.all():
        _check_update_inputs(x, P, R)
    accepted = accepted & finite
    x_new = np.where(accepted[..., None], x_new, x)
    P_new = np.where(accepted[..., None, None], P_new, P)
    return UpdateResult(x_new, P_new, y, S, K, nis, dof, accepted)
