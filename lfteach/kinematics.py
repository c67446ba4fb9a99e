"""Differential-drive kinematics: Eqs. (1)-(2) of the paper and their Jacobians.

A differential-drive robot has two driven wheels of radius ``r`` a track ``b``
apart. Its pose is ``x = [x, y, theta]`` (metres, metres, radians) and its
body velocities are ``u = [v, omega]`` (m/s, rad/s). The continuous model is
Eq. (1); one forward-Euler step of length ``dt`` is Eq. (2):

    x'     = x + v cos(theta) dt
    y'     = y + v sin(theta) dt
    theta' = wrap(theta + omega dt)

The Jacobians live beside the model (``F = df/dx`` for Eq. 4, ``G = df/du`` for
how input noise enters the prediction). Every function broadcasts over leading
batch axes: a pose may be ``(3,)`` or ``(..., 3)``.

Design (b) of the encoder erratum (erratum 2) augments the state with the body
velocities, ``[x, y, theta, v, omega]``, modelled as a random walk;
:func:`unicycle_cv_step` and :func:`unicycle_cv_jacobian` are that model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfteach._validate import check_positive
from lfteach.angles import wrap_angle

__all__ = [
    "DifferentialDrive",
    "body_to_wheel",
    "unicycle_cv_jacobian",
    "unicycle_cv_step",
    "unicycle_derivative",
    "unicycle_exact_step",
    "unicycle_jacobian_u",
    "unicycle_jacobian_x",
    "unicycle_step",
    "wheel_jacobian",
    "wheel_to_body",
]


@dataclass(frozen=True)
class DifferentialDrive:
    """The geometry and limits of a differential-drive robot.

    Attributes
    ----------
    wheel_radius : float
        ``r``, metres (> 0).
    wheel_base : float
        ``b``, distance between the wheels, metres (> 0).
    max_wheel_speed : float
        Largest wheel speed the motors reach and the encoders report, rad/s (> 0).

    Examples
    --------
    >>> robot = DifferentialDrive(wheel_radius=0.05, wheel_base=0.3, max_wheel_speed=30.0)
    >>> robot.max_speed     # m/s, driving straight
    1.5
    >>> DifferentialDrive(wheel_radius=0.0)
    Traceback (most recent call last):
    ...
    ValueError: wheel_radius must be > 0, got 0.0
    """

    wheel_radius: float = 0.05
    wheel_base: float = 0.30
    max_wheel_speed: float = 30.0

    def __post_init__(self):
        for name in ("wheel_radius", "wheel_base", "max_wheel_speed"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))

    @property
    def max_speed(self) -> float:
        """Forward speed with both wheels at the maximum, m/s."""
        return self.wheel_radius * self.max_wheel_speed


def _check_dt(dt) -> float:
    return check_positive("dt", dt)


def _float_or_array(a: np.ndarray):
    """A Python ``float`` for a 0-d result, the array otherwise."""
    return float(a) if a.ndim == 0 else a


def _batch_shape(x: np.ndarray, u: np.ndarray) -> tuple:
    """Common leading (batch) shape of a state and an input."""
    return np.broadcast_shapes(x.shape[:-1], u.shape[:-1])


def unicycle_derivative(x, u) -> np.ndarray:
    """Time derivative of the pose, Eq. (1): ``[v cos(theta), v sin(theta), omega]``.

    Implements Eq. (1).

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose ``[x, y, theta]`` in m, m, rad. Extra trailing entries are ignored.
    u : array_like, shape (..., 2)
        Body velocities ``[v, omega]`` in m/s and rad/s.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[dx/dt, dy/dt, dtheta/dt]`` in m/s, m/s, rad/s.

    Examples
    --------
    >>> unicycle_derivative([0.0, 0.0, np.pi / 2], [2.0, 0.1]).round(12)
    array([0. , 2. , 0.1])
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    v = u[..., 0]
    return np.stack(np.broadcast_arrays(v * np.cos(th), v * np.sin(th), u[..., 1]), axis=-1)


def unicycle_step(x, u, dt: float) -> np.ndarray:
    """One forward-Euler step of the unicycle, Eq. (2), with the heading wrapped.

    Implements Eq. (2); it is the motion model ``f(x, u)`` of the prediction, Eq. (3).

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose ``[x, y, theta]`` (m, m, rad).
    u : array_like, shape (..., 2)
        Body velocities ``[v, omega]`` (m/s, rad/s), held constant over the step.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 3)
        The pose after ``dt``; theta in ``[-pi, pi)``.

    Examples
    --------
    >>> unicycle_step([0.0, 0.0, 0.0], [1.0, 0.5], 0.1)
    array([0.1 , 0.  , 0.05])
    """
    dt = _check_dt(dt)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    v = u[..., 0]
    out = np.empty(_batch_shape(x, u) + (3,))
    out[..., 0] = x[..., 0] + v * np.cos(th) * dt
    out[..., 1] = x[..., 1] + v * np.sin(th) * dt
    out[..., 2] = wrap_angle(th + u[..., 1] * dt)
    return out


def unicycle_exact_step(x, u, dt: float) -> np.ndarray:
    """Exact solution of Eq. (1) over ``dt`` for constant ``v`` and ``omega``.

    Implements the exact integral of Eq. (1).

    The robot drives an arc of radius ``v / omega`` (a straight line when
    ``omega`` is 0). Comparing this with :func:`unicycle_step` shows the Euler
    error of Eq. (2), which shrinks like ``dt**2`` per step.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose ``[x, y, theta]`` (m, m, rad).
    u : array_like, shape (..., 2)
        Body velocities ``[v, omega]`` (m/s, rad/s).
    dt : float
        Duration in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 3)
        The pose after ``dt``; theta in ``[-pi, pi)``.

    Examples
    --------
    >>> # a quarter circle of radius 1 m
    >>> unicycle_exact_step([0.0, 0.0, 0.0], [1.0, 1.0], np.pi / 2).round(12)
    array([1.        , 1.        , 1.57079633])
    """
    dt = _check_dt(dt)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th, v, w = x[..., 2], u[..., 0], u[..., 1]
    dth = w * dt
    # sin(dth/2)/(dth/2) is the chord-to-arc ratio; np.sinc(t) = sin(pi t)/(pi t)
    # is smooth at 0, so the straight-line case needs no special branch.
    chord = v * dt * np.sinc(dth / (2.0 * np.pi))
    mid = th + dth / 2.0
    out = np.empty(_batch_shape(x, u) + (3,))
    out[..., 0] = x[..., 0] + chord * np.cos(mid)
    out[..., 1] = x[..., 1] + chord * np.sin(mid)
    out[..., 2] = wrap_angle(th + dth)
    return out


def unicycle_jacobian_x(x, u, dt: float) -> np.ndarray:
    """Jacobian ``F = df/dx`` of Eq. (2), used in the covariance prediction Eq. (4).

    Implements the matrix F of Eq. (4).

        F = [[1, 0, -v sin(theta) dt],
             [0, 1,  v cos(theta) dt],
             [0, 0,  1              ]]          (det F = 1)

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose at which to linearise (m, m, rad).
    u : array_like, shape (..., 2)
        Body velocities ``[v, omega]`` (m/s, rad/s).
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> unicycle_jacobian_x([0.0, 0.0, np.pi / 6], [2.0, 0.0], 0.5).round(3)
    array([[ 1.   ,  0.   , -0.5  ],
           [ 0.   ,  1.   ,  0.866],
           [ 0.   ,  0.   ,  1.   ]])
    """
    dt = _check_dt(dt)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    vdt = u[..., 0] * dt
    F = np.zeros(_batch_shape(x, u) + (3, 3))
    F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
    F[..., 0, 2] = -vdt * np.sin(th)
    F[..., 1, 2] = vdt * np.cos(th)
    return F


def unicycle_jacobian_u(x, u, dt: float) -> np.ndarray:
    """Jacobian ``G = df/du`` of Eq. (2) with respect to ``u = [v, omega]``.

    Implements the input Jacobian of Eq. (2), used by erratum 2 (design a).

        G = [[cos(theta) dt, 0 ],
             [sin(theta) dt, 0 ],
             [0,             dt]]

    Noise on the body velocities enters the prediction as ``G M_u G^T``; chained
    with :func:`wheel_jacobian` it gives the encoder-input noise of erratum 2,
    design (a).

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose (m, m, rad).
    u : array_like, shape (..., 2)
        Body velocities (m/s, rad/s); ``f`` is linear in ``u``, so ``G`` does not
        depend on it, but it is taken for a uniform signature and batch shape.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 3, 2)

    Examples
    --------
    >>> unicycle_jacobian_u([0.0, 0.0, 0.0], [1.0, 0.0], 0.1)
    array([[0.1, 0. ],
           [0. , 0. ],
           [0. , 0.1]])
    """
    dt = _check_dt(dt)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    G = np.zeros(_batch_shape(x, u) + (3, 2))
    G[..., 0, 0] = np.cos(th) * dt
    G[..., 1, 0] = np.sin(th) * dt
    G[..., 2, 1] = dt
    return G


def wheel_to_body(omega_l, omega_r, wheel_radius: float, wheel_base: float):
    """Wheel angular speeds to body velocities (the differential drive behind Eq. 1).

    Implements the body velocities of Eq. (1) from the wheel speeds of Eq. (6).

        v     = r (omega_l + omega_r) / 2
        omega = r (omega_r - omega_l) / b

    Parameters
    ----------
    omega_l, omega_r : float or array_like, shape (...)
        Left and right wheel speeds in rad/s (positive drives forward).
    wheel_radius : float
        ``r`` in metres, > 0.
    wheel_base : float
        ``b``, the distance between the wheels' contact points, in metres, > 0.

    Returns
    -------
    v, omega : float or ndarray, shape (...)
        Forward speed (m/s) and turn rate (rad/s, positive counter-clockwise).
        Python floats for scalar input.

    Examples
    --------
    >>> wheel_to_body(10.0, 12.0, 0.05, 0.3)
    (0.55, 0.333)
    """
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    wl = np.asarray(omega_l, dtype=float)
    wr = np.asarray(omega_r, dtype=float)
    v = r * (wl + wr) / 2.0
    w = r * (wr - wl) / b
    return _float_or_array(v), _float_or_array(w)


def body_to_wheel(v, omega, wheel_radius: float, wheel_base: float):
    """Body velocities to wheel angular speeds: the inverse of :func:`wheel_to_body`.

    Implements the wheel speeds of Eqs. (27)-(28) for any turn rate (they assume omega = 0).

        omega_l = (v - omega b / 2) / r
        omega_r = (v + omega b / 2) / r

    Parameters
    ----------
    v : float or array_like, shape (...)
        Forward speed in m/s.
    omega : float or array_like, shape (...)
        Turn rate in rad/s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres, > 0.

    Returns
    -------
    omega_l, omega_r : float or ndarray, shape (...)
        Wheel speeds in rad/s; Python floats for scalar input.

    Examples
    --------
    >>> body_to_wheel(0.55, 0.4, 0.05, 0.3)
    (9.8, 12.2)
    """
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    v = np.asarray(v, dtype=float)
    w = np.asarray(omega, dtype=float)
    wl = (v - w * b / 2.0) / r
    wr = (v + w * b / 2.0) / r
    return _float_or_array(wl), _float_or_array(wr)


def wheel_jacobian(wheel_radius: float, wheel_base: float) -> np.ndarray:
    """Jacobian ``W = d[v, omega] / d[omega_l, omega_r]`` of :func:`wheel_to_body`.

    Implements part of the correction of Eq. (8) (erratum 2, design a).

        W = [[ r/2, r/2],
             [-r/b, r/b]]

    ``G @ W`` (with ``G`` from :func:`unicycle_jacobian_u`) is the matrix ``V`` of
    erratum 2, design (a).

    Parameters
    ----------
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres, > 0.

    Returns
    -------
    ndarray, shape (2, 2)

    Examples
    --------
    >>> wheel_jacobian(0.05, 0.25)
    array([[ 0.025,  0.025],
           [-0.2  ,  0.2  ]])
    """
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    return np.array([[r / 2.0, r / 2.0], [-r / b, r / b]])


def unicycle_cv_step(x, dt: float) -> np.ndarray:
    """Motion model of the augmented state ``[x, y, theta, v, omega]`` (erratum 2, design b).

    Implements Eq. (2) on the augmented state of the Eq. (8) correction (erratum 2).

    The pose moves by Eq. (2) with the velocities carried in the state; the
    velocities themselves are predicted to stay constant (a random walk, whose
    spread is set by the process noise).

    Parameters
    ----------
    x : array_like, shape (..., 5)
        ``[x, y, theta, v, omega]`` in m, m, rad, m/s, rad/s.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 5)

    Examples
    --------
    >>> unicycle_cv_step([0.0, 0.0, 0.0, 1.0, 0.5], 0.1)
    array([0.1 , 0.  , 0.05, 1.  , 0.5 ])
    """
    x = np.asarray(x, dtype=float)
    out = np.empty(x.shape)
    out[..., :3] = unicycle_step(x[..., :3], x[..., 3:5], dt)
    out[..., 3:] = x[..., 3:]
    return out


def unicycle_cv_jacobian(x, dt: float) -> np.ndarray:
    """Jacobian of :func:`unicycle_cv_step` (erratum 2, design b).

    Implements the matrix F of Eq. (4) for the augmented state (erratum 2, design b).

        F = [[1, 0, -v sin(theta) dt, cos(theta) dt, 0 ],
             [0, 1,  v cos(theta) dt, sin(theta) dt, 0 ],
             [0, 0,  1,               0,             dt],
             [0, 0,  0,               1,             0 ],
             [0, 0,  0,               0,             1 ]]

    Parameters
    ----------
    x : array_like, shape (..., 5)
        ``[x, y, theta, v, omega]``.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    ndarray, shape (..., 5, 5)

    Examples
    --------
    >>> unicycle_cv_jacobian([0.0, 0.0, np.pi / 2, 1.0, 0.0], 0.1)[:3].round(3)
    array([[ 1. ,  0. , -0.1,  0. ,  0. ],
           [ 0. ,  1. ,  0. ,  0.1,  0. ],
           [ 0. ,  0. ,  1. ,  0. ,  0.1]])
    """
    dt = _check_dt(dt)
    x = np.asarray(x, dtype=float)
    th, v = x[..., 2], x[..., 3]
    c, s = np.cos(th), np.sin(th)
    F = np.zeros(x.shape[:-1] + (5, 5))
    idx = np.arange(5)
    F[..., idx, idx] = 1.0
    F[..., 0, 2] = -v * s * dt
    F[..., 1, 2] = v * c * dt
    F[..., 0, 3] = c * dt
    F[..., 1, 3] = s * dt
    F[..., 2, 4] = dt
    return F
