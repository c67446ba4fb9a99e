"""The float kernels of :mod:`lfteach._engine.floats` for a batch of runs: the same lines, one number per run.

:mod:`lfteach._engine.floats` writes the 3-state EKF of one robot out entry by entry,
on Python floats, because numpy's fixed cost per call dominates on 3x3
matrices. A Monte Carlo batch (:mod:`lfteach.montecarlo`) has the opposite
problem: a thousand runs, the same tiny matrices in each. numpy's stacked
``@`` on ``(1000, 3, 3)`` arrays runs a generic loop over tiny matrices (about
30 us a product, as long as some fifty element-wise operations on 1000
numbers), and a step of the batch spent most of its time in such calls and in
the bookkeeping around them.

This module takes the kernels' layout and gives each *entry* a row of numbers,
one per run: a pose is a tuple ``(x, y, theta)`` of ``(B,)`` arrays, a
covariance a tuple of 9 ``(B,)`` arrays, row-major, exactly as the kernels hold
9 floats. The arithmetic is the kernels' own, line for line, so every run of
a batch computes the same numbers as :mod:`lfteach._engine.floats` does for it
alone (``tests/test_batchkernels.py`` holds each function, row by row, equal to
its textbook counterpart in :mod:`lfteach.ekf` and :mod:`lfteach.crosscov`, and
``tests/test_montecarlo.py`` a whole batch to single runs).
The kernels that are arithmetic only (:func:`lfteach._engine.floats.mm3`,
:func:`lfteach._engine.floats.error_transition`, :func:`lfteach._engine.floats.cross_predict`,
:func:`lfteach._engine.floats.cross_update`) take such tuples as they are and are not
repeated here, and neither are the kernels' arithmetic blocks: ``P H^T`` and
``S``, the two Joseph forms, the consider update's effective ``H`` and ``R``
and ``K J`` are the same functions of :mod:`lfteach._engine.floats` for floats and for
rows. What is written here is what must differ:

* the sines, cosines, square roots and arctangents are numpy's (``np.arctan2``
  and Python's ``math.atan2`` may differ in the last bit);
* a rejection: where a kernel returns early (a singular ``S``, a gated NIS, a
  non-finite result, no geometry), these compute every row and keep the prior
  wherever the kernel would have returned it, with an ``accepted`` mask.

The inputs are not checked: :mod:`lfteach.montecarlo` checks the scenario once,
and these run a thousand times per batch.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._engine.floats import (
    CROSS_LIMIT,
    MIN_CAMERA_RANGE,
    considered,
    cross_update,
    error_transition,
    gain_times_j,
    gps_joseph,
    joseph2,
    mm3t,
    pht_and_s,
)
from lfteach.angles import wrap_angle

__all__ = [
    "RowUpdate",
    "camera_consider_update",
    "camera_update",
    "choice",
    "cross_limit",
    "encoder_predict",
    "gps_update",
    "motion_cross_predict",
    "rows",
    "where",
]

_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


class RowUpdate(NamedTuple):
    """An update of every run: :class:`lfteach._engine.floats.KernelUpdate` with one number per run.

    Attributes
    ----------
    x, P : tuples of 3 and 9 arrays (B,)
        The posterior where ``accepted``, the prior elsewhere.
    nis : ndarray (B,)
        ``y^T S^-1 y``; NaN where nothing was fused (no reading, no geometry, singular ``S``).
    accepted : ndarray of bool (B,)
    K : tuple of 6 arrays (B,)
        The gain, row-major 3x2 (meaningful where ``accepted``).
    """

    x: tuple
    P: tuple
    nis: np.ndarray
    accepted: np.ndarray
    K: tuple


def rows(a: np.ndarray) -> tuple:
    """A stack ``(B, ...)`` as the tuple of its entries, row-major, each a contiguous ``(B,)`` array.

    >>> x = np.arange(6.0).reshape(2, 3)        # two runs' poses
    >>> rows(x)[2]                               # every run's heading
    array([2., 5.])
    """
    B = a.shape[0]
    return tuple(a.reshape(B, -1).T.copy())


def choice(mask: np.ndarray):
    """``mask`` as :func:`where` takes it fastest: True if all of it is, False if none is, else itself.

    For a mask that selects several tuples: the two reductions are then done once.
    """
    if mask.all():
        return True
    if not mask.any():
        return False
    return mask


def where(mask, new: tuple, old: tuple) -> tuple:
    """Entry by entry, ``new`` where ``mask`` and ``old`` elsewhere.

    ``mask`` is a boolean array (B,), or what :func:`choice` made of one.
    """
    if mask is True or mask is False:
        return tuple(new if mask else old)
    mask = choice(mask)
    if mask is True or mask is False:
        return tuple(new if mask else old)
    return tuple(a if a is b else np.where(mask, a, b) for a, b in zip(new, old, strict=True))


# --------------------------------------------------------------------- prediction
def encoder_predict(x, P, omega_l, omega_r, dt: float, wheel_radius: float, wheel_base: float,
                    encoder_var, Q0):
    """:func:`lfteach._engine.floats.encoder_predict` for every run (one encoder variance for both wheels).

    Parameters
    ----------
    x, P : tuples of 3 and 9 arrays (B,)
        The prior.
    omega_l, omega_r : ndarray (B,)
        The held encoder readings, rad/s.
    dt, wheel_radius, wheel_base : float
    encoder_var : ndarray (B,) or float
        Each run's encoder variance (inflated where the encoders are faulty), (rad/s)^2.
    Q0 : tuple of 9 floats
        The model error added at every step.

    Returns
    -------
    x, P : tuples
        The prediction.
    v, omega : ndarray (B,)
        The body velocities of Eq. (1).
    F : tuple of 9 arrays (B,) or floats
        The motion Jacobian at the prior, ``(1, 0, a, 0, 1, b, 0, 0, 1)``.
    """
    px, py, th = x
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    q00, q01, q02, _, q11, q12, _, _, q22 = Q0
    r, b = wheel_radius, wheel_base
    var_l = var_r = encoder_var
    v = r * (omega_l + omega_r) / 2.0
    omega = r * (omega_r - omega_l) / b
    c = np.cos(th)
    s = np.sin(th)
    g = dt * (r / 2.0)
    h = dt * (r / b)
    sum_var = var_l + var_r
    cg, sg = c * g, s * g
    # V M V^T + Q0 (floats.encoder_predict)
    q00 = cg * cg * sum_var + q00
    q01 = cg * sg * sum_var + q01
    q02 = cg * h * (var_r - var_l) + q02
    q11 = sg * sg * sum_var + q11
    q12 = sg * h * (var_r - var_l) + q12
    q22 = h * h * sum_var + q22
    # Eq. (2) and F P F^T + Q (floats.unicycle_predict)
    x_new = (px + v * c * dt, py + v * s * dt, wrap_angle(th + omega * dt))
    vdt = v * dt
    a = -vdt * s
    bb = vdt * c
    n02 = p02 + a * p22
    n12 = p12 + bb * p22
    n00 = p00 + a * p02 + a * n02 + q00
    n01 = p01 + a * p12 + bb * n02 + q01
    n11 = p11 + bb * p12 + bb * n12 + q11
    n02 = n02 + q02
    n12 = n12 + q12
    n22 = p22 + q22
    F = (1.0, 0.0, a, 0.0, 1.0, bb, 0.0, 0.0, 1.0)
    return x_new, (n00, n01, n02, n01, n11, n12, n02, n12, n22), v, omega, F


# --------------------------------------------------------------------- updates
def _finish(x, P, x_new, n, nis, ok, K) -> RowUpdate:
    """Keep the prior wherever the kernel would have (gated, singular, not finite)."""
    n00, n01, n02, n11, n12, n22 = n
    finite = np.isfinite(x_new[0] + x_new[1] + x_new[2] + n00 + n01 + n02 + n11 + n12 + n22)
    acc = ok & finite
    keep = choice(acc)
    q00, q01, q02, q11, q12, q22 = where(keep, n, (P[0], P[1], P[2], P[4], P[5], P[8]))
    return RowUpdate(where(keep, x_new, x), (q00, q01, q02, q01, q11, q12, q02, q12, q22), nis, acc, K)


def _joseph(x, P, y0, y1, h, r, k):
    """Eqs. (12)-(13) of :func:`lfteach._engine.floats.update2`: the mean, and the Joseph form's upper
    triangle."""
    px, py, th = x
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    k00, k01, k10, k11, k20, k21 = k
    x_new = (px + k00 * y0 + k01 * y1, py + k10 * y0 + k11 * y1, wrap_angle(th + k20 * y0 + k21 * y1))
    return x_new, joseph2(p00, p01, p02, p11, p12, p22, *h, *r, *k)


def update2(x, P, y, H, R, gate: float = np.inf, fuse=None) -> RowUpdate:
    """:func:`lfteach._engine.floats.update2` for every run: Eqs. (9)-(13), Joseph form (erratum 5).

    ``fuse`` (B,) bool, optional: the runs that have a reading; the others keep their prior
    with a NaN NIS, as do runs whose ``y`` is not finite.
    """
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    y0, y1 = y
    r00, r01, r11 = R
    with np.errstate(all="ignore"):
        a0, a1, a2, b0, b1, b2, S00, S01, S11 = pht_and_s(p00, p01, p02, p11, p12, p22, *H, r00, r01, r11)
        det = S00 * S11 - S01 * S01
        i00, i01, i11 = S11 / det, -S01 / det, S00 / det
        nis = y0 * (i00 * y0 + i01 * y1) + y1 * (i01 * y0 + i11 * y1)
        k = (a0 * i00 + b0 * i01, a0 * i01 + b0 * i11,
             a1 * i00 + b1 * i01, a1 * i01 + b1 * i11,
             a2 * i00 + b2 * i01, a2 * i01 + b2 * i11)
        x_new, n = _joseph(x, P, y0, y1, H, R, k)
        good = det > 0.0
        if fuse is not None:
            good = good & fuse
        nis = np.where(good & np.isfinite(y0) & np.isfinite(y1), nis, np.nan)
        ok = good & (nis <= gate) & (nis != np.inf)
        return _finish(x, P, x_new, n, nis, ok, k)


def gps_update(x, P, z, R, gate: float = np.inf, fuse=None, gate1: float = np.inf) -> RowUpdate:
    """:func:`lfteach._engine.floats.gps_update` for every run (``fuse``: the runs with a fix).

    ``H = [[1, 0, 0], [0, 1, 0]]`` multiplied out, Joseph form; a run without a fix
    keeps its prior with a NaN NIS. A run whose fix has one axis (the other NaN,
    :func:`lfteach.sensors.gps_fix_to_fuse`) gets the 1-D update of that axis,
    gated by ``gate1``: the same formulas with that axis's row of ``S^-1`` only
    (``1 / S_ii``) and the other innovation zero, which makes the other column of
    ``K`` zero.
    """
    px, py, th = x
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    z0, z1 = z
    r00, r01, r11 = R
    with np.errstate(all="ignore"):
        has0, has1 = np.isfinite(z0), np.isfinite(z1)
        both, only0, only1 = has0 & has1, has0 & ~has1, has1 & ~has0
        y0, y1 = np.where(has0, z0 - px, 0.0), np.where(has1, z1 - py, 0.0)
        S00, S01, S11 = p00 + r00, p01 + r01, p11 + r11
        det = S00 * S11 - S01 * S01
        i00 = np.where(both, S11 / det, np.where(only0, 1.0 / S00, 0.0))
        i01 = np.where(both, -S01 / det, 0.0)
        i11 = np.where(both, S00 / det, np.where(only1, 1.0 / S11, 0.0))
        nis = y0 * (i00 * y0 + i01 * y1) + y1 * (i01 * y0 + i11 * y1)
        k00, k01 = p00 * i00 + p01 * i01, p00 * i01 + p01 * i11
        k10, k11 = p01 * i00 + p11 * i01, p01 * i01 + p11 * i11
        k20, k21 = p02 * i00 + p12 * i01, p02 * i01 + p12 * i11
        x_new = (px + k00 * y0 + k01 * y1, py + k10 * y0 + k11 * y1, wrap_angle(th + k20 * y0 + k21 * y1))
        n = gps_joseph(p00, p01, p02, p11, p12, p22, r00, r01, r11, k00, k01, k10, k11, k20, k21)
        good = (both & (det > 0.0)) | (only0 & (S00 > 0.0)) | (only1 & (S11 > 0.0))
        if fuse is not None:
            good = good & fuse
        nis = np.where(good, nis, np.nan)
        ok = good & (nis <= np.where(both, gate, gate1)) & (nis != np.inf)
        return _finish(x, P, x_new, n, nis, ok, (k00, k01, k10, k11, k20, k21))


def _inv_sym3(p00, p01, p02, p11, p12, p22):
    """:func:`lfteach._engine.floats._inv_sym3` for every run, and where ``P`` is positive definite."""
    a00, a01, a02 = p11 * p22 - p12 * p12, p02 * p12 - p01 * p22, p01 * p12 - p02 * p11
    a11, a12, a22 = p00 * p22 - p02 * p02, p01 * p02 - p00 * p12, p00 * p11 - p01 * p01
    det = p00 * a00 + p01 * a01 + p02 * a02
    return (a00 / det, a01 / det, a02 / det, a11 / det, a12 / det, a22 / det), det > 0.0


def _camera_geometry(x, z, predecessor_xy):
    """:func:`lfteach._engine.floats._camera_geometry` for every run: Eqs. (14)-(21), errata 1 and 4.

    Returns the wrapped residual, ``H``, ``dx``, ``dy``, ``d``, ``q`` and where there is a
    geometry to linearise at and a finite reading (elsewhere the kernel skips the reading).
    """
    px, py, th = x
    z0, z1 = z
    lx, ly = predecessor_xy
    dx, dy = lx - px, ly - py
    q = dx * dx + dy * dy
    d = np.sqrt(q)
    ok = (d >= MIN_CAMERA_RANGE) & (d < np.inf) & np.isfinite(z0) & np.isfinite(z1)
    alpha = wrap_angle(np.arctan2(dy, dx) - th)
    y = (z0 - d, wrap_angle(z1 - alpha))
    H = (-dx / d, -dy / d, 0.0, dy / q, -dx / q, -1.0)
    return y, H, dx, dy, d, q, ok


def camera_update(x, P, z, predecessor_xy, R, predecessor_P=None, gate: float = np.inf,
                  fuse=None) -> RowUpdate:
    """:func:`lfteach._engine.floats.camera_update` for every run: the predecessor's covariance folded into
    ``R`` (erratum 6), no cross-covariance (``estimator.cross_covariance = "ignored"``).

    ``predecessor_P``: the pair's position covariances ``(pxx, pxy, pyy)`` as rows, or None;
    ``fuse``: the runs that fuse a reading. The rest as :func:`camera_consider_update`.
    """
    sd2, sa2 = R
    with np.errstate(all="ignore"):
        y, H, dx, dy, d, q, ok = _camera_geometry(x, z, predecessor_xy)
        r00, r01, r11 = sd2, 0.0, sa2
        if predecessor_P is not None:
            lxx, lxy, lyy = predecessor_P
            j00, j01, j10, j11 = dx / d, dy / d, -dy / q, dx / q
            u0, u1 = j00 * lxx + j01 * lxy, j00 * lxy + j01 * lyy
            w0, w1 = j10 * lxx + j11 * lxy, j10 * lxy + j11 * lyy
            r00 = r00 + (u0 * j00 + u1 * j01)
            r01 = r01 + (u0 * j10 + u1 * j11)
            r11 = r11 + (w0 * j10 + w1 * j11)
    if fuse is not None:
        ok = ok & fuse
    return update2(x, P, y, H, (r00, r01, r11), gate, fuse=ok)


def _inverse_times_columns(inv, c00, c01, c10, c11, c20, c21):
    """Columns 0 and 1 of ``P^-1 C`` (= rows 0 and 1 of ``C^T P^-1``), ``inv`` the upper triangle of
    ``P^-1``: the products the kernels' consider update and cross-covariance limit both form."""
    a00, a01, a02, a11, a12, a22 = inv
    return ((c00 * a00 + c10 * a01 + c20 * a02, c00 * a01 + c10 * a11 + c20 * a12,
             c00 * a02 + c10 * a12 + c20 * a22),
            (c01 * a00 + c11 * a01 + c21 * a02, c01 * a01 + c11 * a11 + c21 * a12,
             c01 * a02 + c11 * a12 + c21 * a22))


def camera_consider_update(x, P, z, predecessor_xy, R, predecessor_P, C, gate: float = np.inf, fuse=None, *,
                           masked: bool = True, shared=None):
    """:func:`lfteach._engine.floats.camera_consider_update` for every run.

    Parameters
    ----------
    x, P : tuples of 3 and 9 arrays (B,)
        The followers' priors.
    z : pair of arrays (B,)
        The readings ``(d, alpha)``.
    predecessor_xy : pair of arrays (B,)
        The predecessors' broadcast positions.
    R : pair of floats
        ``(sigma_d^2, sigma_alpha^2)``.
    predecessor_P, C : tuples of 9 arrays (B,)
        The predecessors' covariances and the cross-covariances ``E[e_f e_l^T]``.
    gate : float
        Chi-square threshold for 2 degrees of freedom.
    fuse : ndarray of bool (B,), optional
        The runs that fuse a reading (a fresh broadcast, a valid reading).
    masked : bool, optional
        False: return ``C'``, ``A`` and ``K J`` as computed in every run, meaningful only where
        accepted (for a caller that selects the accepted runs itself).
    shared : tuple, optional
        What ``cross_limit(C, P, predecessor_P, products=True)`` returned beside this ``C``: ``P^-1``
        and ``P^-1 C`` are then not computed again.

    Returns
    -------
    update : RowUpdate
    C, A, KJ : tuples of 9 arrays (B,)
        ``C'``, ``I - K H`` and ``K J`` where accepted; ``C``, the identity and zero elsewhere.
    """
    sd2, sa2 = R
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    l00, l01, _, _, l11, _, _, _, _ = predecessor_P
    c00, c01, _, c10, c11, _, c20, c21, _ = C
    with np.errstate(all="ignore"):
        y, H, *_, geometry = _camera_geometry(x, z, predecessor_xy)
        inv, pd, cols = shared if shared is not None else (*_inv_sym3(p00, p01, p02, p11, p12, p22), None)
        # G = C^T P^-1, rows 0 and 1 (J has no heading column)
        if cols is None:
            cols = _inverse_times_columns(inv, c00, c01, c10, c11, c20, c21)
        He, R_eff = considered(H, (*cols[0], *cols[1]), (c00, c01, c10, c11, c20, c21), l00, l01, l11,
                                sd2, sa2)
    ok = geometry & pd
    if fuse is not None:
        ok = ok & fuse
    u = update2(x, P, y, He, R_eff, gate, fuse=ok)
    acc = u.accepted
    with np.errstate(all="ignore"):
        A = error_transition(u.K, H)
        KJ = gain_times_j(u.K, H)
        C_new = cross_update(A, KJ, (C,), (), predecessor_P)[0]
    if not masked:
        return u, C_new, A, KJ
    acc = choice(acc)
    return u, where(acc, C_new, C), where(acc, A, _I9), where(acc, KJ, (0.0,) * 9)


def motion_cross_predict(a, b, cross, transitions) -> tuple:
    """:func:`lfteach._engine.floats.cross_predict` for a follower whose error transition this step is
    still its motion Jacobian ``F = (1, 0, a, 0, 1, b, 0, 0, 1)`` (no GPS update before its camera).

    ``F S`` is ``S`` with ``a`` and ``b`` times its last row added to its first two rows: the
    products with ``F``'s zeros and ones are left out, which changes no finite number.
    ``transitions`` holds an ``(M, N)`` pair for every robot ahead (rows of zeros for a pair
    never received).
    """
    out, prev = [], None
    for S, (M, N) in zip(cross, transitions, strict=True):
        s0, s1, s2, s3, s4, s5, s6, s7, s8 = S
        FS = (s0 + a * s6, s1 + a * s7, s2 + a * s8, s3 + b * s6, s4 + b * s7, s5 + b * s8, s6, s7, s8)
        T = mm3t(FS, M)
        if prev is not None:
            T = tuple(t + u for t, u in zip(T, mm3t(prev, N), strict=True))
        out.append(T)
        prev = T
    return tuple(out)


def cross_limit(C, P, predecessor_P, *, products: bool = False):
    """:func:`lfteach._engine.floats.cross_limit` for every run: ``C`` scaled down where it claims too much.

    ``products=True`` returns ``(C, shared)`` instead, ``shared`` being what the limit computed
    that :func:`camera_consider_update` would compute again: ``P^-1`` (and where ``P`` is positive
    definite) and, if no run's ``C`` was scaled, columns 0 and 1 of ``P^-1 C`` (else None).
    """
    p00, p01, p02, _, p11, p12, _, _, p22 = P
    c00, c01, _, c10, c11, _, c20, c21, _ = C
    l00, l01, l11 = predecessor_P[0], predecessor_P[1], predecessor_P[4]
    with np.errstate(all="ignore"):
        inv, pd = _inv_sym3(p00, p01, p02, p11, p12, p22)
        # columns 0, 1 of P^-1 C, then Y = (C^T P^-1 C)[:2, :2]
        (u0, u1, u2), (v0, v1, v2) = _inverse_times_columns(inv, c00, c01, c10, c11, c20, c21)
        y00 = c00 * u0 + c10 * u1 + c20 * u2
        y01 = c00 * v0 + c10 * v1 + c20 * v2
        y11 = c01 * v0 + c11 * v1 + c21 * v2
        a = l00 * l11 - l01 * l01
        b = y00 * l11 + y11 * l00 - 2.0 * y01 * l01
        c = y00 * y11 - y01 * y01
        lam = (b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
        scale = pd & (a > 0.0) & (lam > CROSS_LIMIT)
        if not scale.any():
            return (tuple(C), (inv, pd, ((u0, u1, u2), (v0, v1, v2)))) if products else tuple(C)
        g = np.where(scale, np.sqrt(CROSS_LIMIT / np.where(scale, lam, 1.0)), 1.0)
    C = tuple(g * v for v in C)
    return (C, (inv, pd, None)) if products else C
