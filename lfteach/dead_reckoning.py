"""Dead reckoning: integrate wheel-encoder readings into a trajectory (paper §II).

Without GPS or a camera, a robot can still estimate where it is by adding up its
own motion: each encoder reading gives ``[v, omega]``
(:func:`lfteach.kinematics.wheel_to_body`) and Eq. (2) moves the pose. The
readings are noisy, so the errors add up too: the estimate drifts, and the
drift is not bounded. The covariance of that estimate grows by the EKF's own
prediction step with no update, ``P = F P F^T + V M V^T + Q0`` (erratum 2,
design a), which is what a filter does during a GPS outage (§VII) or a link loss
(§VIII).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_covariance, check_positive, check_vector
from lfteach.ekf import predict
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.sensors import encoder_process_noise, encoder_to_body

__all__ = ["DeadReckoning", "dead_reckon", "integrate_encoders"]


class DeadReckoning(NamedTuple):
    """A dead-reckoned trajectory and its covariance, time-first.

    Attributes
    ----------
    xs : ndarray, shape (N + 1, ..., 3)
        Poses, starting with the initial pose.
    Ps : ndarray, shape (N + 1, ..., 3, 3)
        Covariances, starting with the initial covariance.
    """

    xs: np.ndarray
    Ps: np.ndarray


def _wheel_series(wheel_speeds) -> np.ndarray:
    w = check_vector("wheel_speeds", wheel_speeds, 2)
    if w.ndim < 2:
        raise ValueError(f"wheel_speeds must be a time series of shape (N, ..., 2), got {w.shape}")
    return w


def integrate_encoders(x0, wheel_speeds, dt: float, wheel_radius: float, wheel_base: float):
    """Integrate wheel-speed readings into poses with Eq. (2).

    Implements dead reckoning (§II): Eq. (2) driven by the Eq. (6) readings.

    Parameters
    ----------
    x0 : array_like, shape (..., 3)
        Initial pose (m, m, rad).
    wheel_speeds : array_like, shape (N, ..., 2)
        Readings ``[omega_l, omega_r]`` in rad/s, one per step (time-first).
    dt : float
        Step length, s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.

    Returns
    -------
    ndarray, shape (N + 1, ..., 3)
        Poses, ``xs[0] = x0``.

    Examples
    --------
    >>> # 10 steps of 0.1 s straight ahead at 0.5 m/s
    >>> xs = integrate_encoders([0.0, 0.0, 0.0], np.full((10, 2), 10.0), 0.1, 0.05, 0.3)
    >>> xs.shape, xs[-1].round(12)
    ((11, 3), array([0.5, 0. , 0. ]))
    """
    x = check_vector("x0", x0, 3)
    w = _wheel_series(wheel_speeds)
    check_positive("dt", dt)
    us = encoder_to_body(w, wheel_radius, wheel_base)
    xs = np.empty((len(w) + 1,) + np.broadcast_shapes(x.shape, us.shape[1:-1] + (3,)))
    xs[0] = x
    for k, u in enumerate(us):
        xs[k + 1] = unicycle_step(xs[k], u, dt)
    return xs


def dead_reckon(
    x0,
    P0,
    wheel_speeds,
    dt: float,
    wheel_radius: float,
    wheel_base: float,
    encoder_noise_std: float,
    Q0=None,
) -> DeadReckoning:
    """Dead-reckoned poses and the open-loop growth of their covariance.

    Implements Eqs. (2)-(4) with encoder input noise (erratum 2, design a) and no update.

        x_{k+1} = f(x_k, u_k)
        P_{k+1} = F P_k F^T + V M V^T + Q0

    Parameters
    ----------
    x0 : array_like, shape (3,)
        Initial pose (m, m, rad).
    P0 : array_like, shape (3, 3)
        Initial covariance (symmetric PSD).
    wheel_speeds : array_like, shape (N, ..., 2)
        Encoder readings in rad/s, time-first.
    dt : float
        Step length, s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.
    encoder_noise_std : float
        Standard deviation of each reading, rad/s.
    Q0 : array_like, shape (3, 3), optional
        Extra process noise per step (wheel slip, model error); default zero.

    Returns
    -------
    DeadReckoning
        ``xs (N + 1, ..., 3)`` and ``Ps (N + 1, ..., 3, 3)``.

    Examples
    --------
    >>> dr = dead_reckon([0.0, 0.0, 0.0], np.zeros((3, 3)), np.full((100, 2), 10.0), 0.1,
    ...                  0.05, 0.3, 0.05)
    >>> bool(dr.Ps[-1, 1, 1] > dr.Ps[10, 1, 1] > 0.0)   # sideways uncertainty keeps growing
    True
    """
    x = check_vector("x0", x0, 3)
    P0 = check_covariance("P0", P0, 3, positive_definite=False)
    Q0 = np.zeros((3, 3)) if Q0 is None else check_covariance("Q0", Q0, 3, positive_definite=False)
    w = _wheel_series(wheel_speeds)
    check_positive("dt", dt)
    us = encoder_to_body(w, wheel_radius, wheel_base)
    batch = np.broadcast_shapes(x.shape[:-1], us.shape[1:-1])
    xs = np.empty((len(w) + 1,) + batch + (3,))
    Ps = np.empty((len(w) + 1,) + batch + (3, 3))
    xs[0], Ps[0] = x, P0
    for k, u in enumerate(us):
        Q = encoder_process_noise(xs[k], dt, wheel_radius, wheel_base, encoder_noise_std) + Q0
        xs[k + 1], Ps[k + 1] = predict(
            xs[k], Ps[k], unicycle_step, unicycle_jacobian_x, Q, args=(u, dt)
        )
    return DeadReckoning(xs, Ps)
