"""Cross-covariances along the chain of robots: how much of a follower's error it shares with those ahead.

A follower's camera measures where its predecessor is *relative to itself*; to
turn that into its own position it uses the predecessor's broadcast estimate.
Erratum 6 folds that estimate's covariance into the camera noise, which would
be right if the predecessor's error were fresh at every step. It is not: it
changes slowly, and after a few updates the follower's error *is* largely the
predecessor's error. Folding the same error in again at every step averages it
away as if it were noise, and the follower becomes overconfident (notebook 13b
measures it).

The remedy is bookkeeping. Robot ``k`` keeps ``E[e_k e_j^T]``, the
cross-covariance of its error with the error of every robot ``j`` ahead of it,
and uses the one with its predecessor in the camera update
(:func:`lfteach.ekf.consider_update`).
To keep these up to date, every robot broadcasts, besides its estimate and its
whole covariance, how its error moved during the step:

    e_j' = M_j e_j + N_j e_{j-1}' + (noise of its own)

``M_j = A_j F_j`` is its prediction's Jacobian followed by its updates
(``A = I - K H`` for each); ``N_j = -K_j J_j`` is how much of its predecessor's
error its camera update took in (zero for the leader, or when it fused no
camera reading). It relays the same pair for every robot ahead of it, and its
own cross-covariances with them.

With that, after its own prediction (``e_k' = F_k e_k + noise``) robot ``k``
has, robot by robot from the leader down (:func:`predict_cross`),

    T_j = F_k S_j M_j^T + T_{j-1} N_j^T       (T_{-1} = 0)

and after its camera update with gain ``K`` (:func:`update_cross`),

    S_j = A T_j - K J X_j,   X_j = E[e_{k-1} e_j^T]  (X_{k-1} = P_{k-1})

A step whose pair did not arrive (a lost message) is bridged with the last
pair received: the robots ahead move their errors in much the same way from one
step to the next. Only for a short while, though (``sim.BROADCAST_STALE_AFTER``,
a dropped message or two): over a link loss the robots ahead fuse readings the
follower never hears of, and a pair carried on for seconds would have their
errors move as they did before the loss (a robot that fused nothing then, moved
on by its prediction alone, keeps the shared error for ever). The follower then
forgets the transitions (``None``: the cross-covariances with those robots are
zero from there on) and starts counting again when it hears. Both are
approximations, and an approximate ``C`` can claim more correlation than the
two covariances allow; :func:`limit_cross` scales it
back before each update so that the part of the predecessor's position error
the follower's error explains, ``(C^T P^-1 C)[:2, :2]``, stays below
``CROSS_LIMIT`` times its position covariance. With every message received,
the bookkeeping is exact (to linearisation) and the limit does not act.

Every function works on one robot (``(n, n)`` arrays) or on a batch
(``(..., n, n)``), as the rest of the library.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["limit_cross", "predict_cross", "update_cross"]

#: The largest share of the predecessor's position covariance that the follower's error may explain.
CROSS_LIMIT = 0.99


def predict_cross(F, cross: Sequence, transitions: Sequence) -> list:
    """The follower's cross-covariances after its prediction and the steps of the robots ahead.

    Parameters
    ----------
    F : array_like, shape (..., n, n)
        The follower's prediction Jacobian for the step (at its prior).
    cross : sequence of arrays, shape (..., n, n)
        ``E[e_k e_j^T]`` for the robots ``j = 0 .. k-1`` ahead (leader first), before the step.
    transitions : sequence of (M_j, N_j) or None
        Each robot's ``M_j`` (``(..., n, n)``) and ``N_j`` (``(..., n, n)`` or None for zero)
        of this step, leader first; None where the follower did not receive it.

    Returns
    -------
    list of ndarray, shape (..., n, n)
        ``T_j``: ``E[e_k' e_j'^T]``, zero where a transition is missing.

    Examples
    --------
    >>> F = np.eye(3)
    >>> T = predict_cross(F, [np.eye(3) * 0.1], [(np.eye(3) * 0.5, None)])
    >>> float(T[0][0, 0])      # the leader's update halved its error: half the correlation is left
    0.05
    """
    F = np.asarray(F, dtype=float)
    if len(cross) != len(transitions):
        raise ValueError(f"cross and transitions must have one entry per robot ahead, got {len(cross)} "
                         f"and {len(transitions)}")
    out, prev = [], None
    for S, tr in zip(cross, transitions, strict=True):
        if tr is None:
            T = np.zeros(np.broadcast_shapes(F.shape, np.shape(S)))
        else:
            M, N = tr
            T = F @ np.asarray(S, dtype=float) @ np.asarray(M, dtype=float).mT
            if N is not None and prev is not None:
                T = T + prev @ np.asarray(N, dtype=float).mT
        out.append(T)
        prev = T
    return out


def update_cross(A, KJ, T: Sequence, predecessor_cross: Sequence, predecessor_P) -> list:
    """The follower's cross-covariances after its camera update.

    Parameters
    ----------
    A : array_like, shape (..., n, n)
        ``I - K H`` of the update (the identity where it fused nothing).
    KJ : array_like, shape (..., n, n)
        ``K J``, the gain times the reading's Jacobian with respect to the predecessor's state
        (zero where it fused nothing).
    T : sequence of arrays, shape (..., n, n)
        :func:`predict_cross`'s result, leader first.
    predecessor_cross : sequence of arrays, shape (..., n, n)
        The predecessor's own ``E[e_{k-1} e_j^T]`` for ``j = 0 .. k-2``, as broadcast this step.
    predecessor_P : array_like, shape (..., n, n)
        The predecessor's covariance, as broadcast this step.

    Returns
    -------
    list of ndarray, shape (..., n, n)

    Examples
    --------
    >>> T = [np.zeros((3, 3))]
    >>> S = update_cross(np.eye(3) * 0.5, np.eye(3) * 0.5, T, [], np.eye(3) * 0.2)
    >>> float(S[0][0, 0])      # the update took in half of the predecessor's error
    -0.1
    """
    A = np.asarray(A, dtype=float)
    KJ = np.asarray(KJ, dtype=float)
    X = [*predecessor_cross, predecessor_P]
    if len(X) != len(T):
        raise ValueError(f"the predecessor must relay one cross-covariance per robot ahead of it: "
                         f"{len(T) - 1} expected, got {len(predecessor_cross)}")
    return [A @ np.asarray(Tj, dtype=float) - KJ @ np.asarray(Xj, dtype=float)
            for Tj, Xj in zip(T, X, strict=True)]


def limit_cross(C, P, P_predecessor) -> np.ndarray:
    """``C`` scaled down, where needed, so the follower's error explains at most ``CROSS_LIMIT`` of the
    predecessor's position error.

    Parameters
    ----------
    C : array_like, shape (..., n, n)
        ``E[e_k e_{k-1}^T]``.
    P, P_predecessor : array_like, shape (..., n, n)
        The follower's and the predecessor's covariances.

    Returns
    -------
    ndarray, shape (..., n, n)
        ``g C`` with ``g = min(1, sqrt(CROSS_LIMIT / lambda))``, ``lambda`` the largest generalised
        eigenvalue of ``(C^T P^-1 C)[:2, :2]`` against ``P_predecessor[:2, :2]``.

    Examples
    --------
    >>> C = np.eye(3) * 0.2                   # claims more than P = P_predecessor = 0.1 I allows
    >>> float(limit_cross(C, np.eye(3) * 0.1, np.eye(3) * 0.1)[0, 0]) < 0.1
    True
    """
    C = np.asarray(C, dtype=float)
    P = np.asarray(P, dtype=float)
    L = np.asarray(P_predecessor, dtype=float)[..., :2, :2]
    with np.errstate(invalid="ignore", divide="ignore"):
        try:
            Pinv_C = np.linalg.solve(P, C)
        except np.linalg.LinAlgError:
            return C
        Y = (C.mT @ Pinv_C)[..., :2, :2]
        a = L[..., 0, 0] * L[..., 1, 1] - L[..., 0, 1] * L[..., 0, 1]
        b = Y[..., 0, 0] * L[..., 1, 1] + Y[..., 1, 1] * L[..., 0, 0] - 2.0 * Y[..., 0, 1] * L[..., 0, 1]
        c = Y[..., 0, 0] * Y[..., 1, 1] - Y[..., 0, 1] * Y[..., 0, 1]
        lam = (b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
        g = np.where(lam > CROSS_LIMIT, np.sqrt(CROSS_LIMIT / np.where(lam > CROSS_LIMIT, lam, 1.0)), 1.0)
    return C * g[..., None, None]
