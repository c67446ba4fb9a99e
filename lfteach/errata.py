"""The paper's printed forms that are wrong, kept runnable so lessons can show why.

The course follows the paper's structure but not its mistakes. Each erratum is
listed in :data:`ERRATA` (the README's errata list is checked against it), and
where a wrong equation can be *run*, its printed form is a function here, so a
notebook or a test can put it next to the corrected one and watch it fail: a
finite-difference check, a diverging follower, an estimate that jumps by 2 pi.

Nothing in the library uses these functions; they exist to be compared against.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach.sensors import camera_jacobian

__all__ = [
    "ERRATA",
    "Erratum",
    "paper_bearing_residual",
    "paper_camera_jacobian",
    "paper_covariance_update",
    "paper_encoder_jacobian",
    "paper_encoder_model",
    "paper_pid_error",
]


class Erratum(NamedTuple):
    """One mistake of the paper and where the course corrects it."""

    number: int
    equations: str
    title: str
    correction: str
    where: str


ERRATA: tuple[Erratum, ...] = (
    Erratum(1, "(18)", "sign of d alpha / d x",
            "d alpha / d x = (y_l - y) / d^2", "lfteach.sensors.camera_jacobian"),
    Erratum(2, "(6), (8)", "encoder Jacobian is not a function of a 3-state",
            "encoders as the prediction's input (V M V^T), or the augmented state with H_enc",
            "lfteach.sensors.encoder_process_noise, lfteach.sensors.encoder_jacobian"),
    Erratum(3, "(26)", "bicycle steering law used for a differential drive",
            "omega = v kappa with kappa = 2 sin(alpha) / L_d",
            "lfteach.pure_pursuit.pure_pursuit_curvature"),
    Erratum(4, "(14), (21)", "bearing and its residual not wrapped",
            "wrap alpha and z_alpha - h_alpha(x) to [-pi, pi)", "lfteach.sensors.camera_residual"),
    Erratum(5, "(13)", "short-form covariance update: right for the optimal gain, fragile in floating point",
            "Joseph form (I - K H) P (I - K H)^T + K R K^T, then symmetrise (a numerical caution)",
            "lfteach.ekf.joseph_update"),
    Erratum(6, "(14)-(21)", "leader position fused as if exact",
            "fold the leader's covariance into R; never fuse a stale position as exact",
            "lfteach.sensors.camera_effective_noise"),
    Erratum(7, "(24)-(25)", "PID sign: a follower that is too far slows down",
            "e = d_actual - d_desired, so a too-far follower speeds up",
            "lfteach.pid.distance_keeping_step"),
    Erratum(8, "(30)", "independent outages never reach the persistent-outage timeout",
            "a bursty two-state outage process and scripted outage windows",
            "lfteach.outages.bursty_outage_step"),
)


def paper_camera_jacobian(x, leader_xy) -> np.ndarray:
    """The camera Jacobian as printed, Eqs. (15)-(20): Eq. (18) has the wrong sign.

    Printed form of Eqs. (15)-(20) (wrong: erratum 1).

    The printed Eq. (18) reads ``-(-(y - y_l) / d^2) = (y - y_l) / d^2``; the
    derivative of ``atan2(y_l - y, x_l - x)`` with respect to ``x`` is
    ``(y_l - y) / d^2``. The two agree only when ``y = y_l``.

    Parameters
    ----------
    x : array_like, shape (..., n)
        Follower state.
    leader_xy : array_like, shape (..., 2)
        Leader position, m.

    Returns
    -------
    ndarray, shape (..., 2, n)

    Examples
    --------
    >>> float(paper_camera_jacobian([0.0, 0.0, 0.0], [3.0, 4.0])[1, 0])   # correct: +0.16
    -0.16
    """
    H = np.array(camera_jacobian(x, leader_xy))
    H[..., 1, 0] = -H[..., 1, 0]
    return H


def paper_encoder_jacobian() -> np.ndarray:
    """The encoder Jacobian as printed, Eq. (8) (wrong: erratum 2).

    Printed form of Eq. (8): entries only in the heading column.

    The printed entries are garbled; read as ``[[0, 0, -1], [0, 0, 1]]`` it says
    the wheel speeds are ``[-theta, theta]``: a parked robot facing 1 rad would
    have spinning wheels. With the state ``[x, y, theta]`` no matrix can describe
    the encoders, because wheel speeds are not a function of the pose.

    Returns
    -------
    ndarray, shape (2, 3)

    Examples
    --------
    >>> paper_encoder_jacobian()
    array([[ 0.,  0., -1.],
           [ 0.,  0.,  1.]])
    """
    return np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])


def paper_encoder_model(x) -> np.ndarray:
    """The wheel speeds the printed Eq. (8) implies: ``H x = [-theta, theta]``.

    Printed form of Eq. (8) used as a model (wrong: erratum 2).

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose (m, m, rad).

    Returns
    -------
    ndarray, shape (..., 2)
        "Wheel speeds", rad/s.

    Examples
    --------
    >>> paper_encoder_model([0.0, 0.0, 1.0])     # parked, yet the wheels spin
    array([-1.,  1.])
    """
    return np.asarray(x, dtype=float) @ paper_encoder_jacobian().T


def paper_covariance_update(P, K, H) -> np.ndarray:
    """The covariance update as printed, Eq. (13): ``(I - K H) P``.

    Printed form of Eq. (13): exact for the optimal gain, wrong for any other, and fragile under
    round-off (erratum 5, a numerical caution).

    Parameters
    ----------
    P : array_like, shape (..., n, n)
    K : array_like, shape (..., n, m)
    H : array_like, shape (..., m, n)

    Returns
    -------
    ndarray, shape (..., n, n)

    Examples
    --------
    >>> float(paper_covariance_update([[1.0]], [[0.25]], [[1.0]])[0, 0])  # Joseph: 0.625
    0.75
    """
    P = np.asarray(P, dtype=float)
    return (np.eye(P.shape[-1]) - np.asarray(K) @ np.asarray(H)) @ P


def paper_bearing_residual(z, z_pred) -> np.ndarray:
    """The camera innovation as printed, Eq. (21): ``z - h(x)`` with no wrap.

    Printed form of Eq. (21) (wrong for bearings: erratum 4).

    Examples
    --------
    >>> paper_bearing_residual([2.0, -np.pi + 0.01], [2.0, np.pi - 0.01]).round(4)
    array([ 0.    , -6.2632])
    """
    return np.asarray(z, dtype=float) - np.asarray(z_pred, dtype=float)


def paper_pid_error(d_desired, d_actual):
    """The distance error as printed, Eq. (24): ``e = d_desired - d_actual``.

    Printed form of Eq. (24) (wrong sign with Eq. 25: erratum 7).

    With Eq. (25), ``u = v_leader + Kp e + ...``, a follower that is too far
    (``d_actual > d_desired``) gets ``e < 0`` and slows down, so the gap grows.

    Examples
    --------
    >>> paper_pid_error(2.0, 3.0)    # too far, negative error: the follower brakes
    -1.0
    """
    out = np.subtract(d_desired, d_actual, dtype=float)
    return float(out) if out.ndim == 0 else out
