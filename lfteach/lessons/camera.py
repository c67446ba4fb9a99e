"""The computations behind notebook 06, the camera: range and bearing (Eqs. 14-21).

* :func:`camera_geometry`: range, bearing and the three versions of the
  Jacobian (corrected, finite differences, printed) for one follower pose: the
  compute function of the notebook's widget.
* :func:`simulate_circle`: a leader and a follower on the same circle, the
  follower's encoder readings and its camera readings of the leader.
* :func:`run_follower_ekf`: the follower's EKF fusing only the camera, with a
  Jacobian passed in, so the printed Eq. (18) (``lfteach.errata``) and the
  corrected one run on the same readings.

Pure numpy; random draws from ``np.random.default_rng(seed)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_positive, check_vector
from lfteach.angles import wrap_angle
from lfteach.ekf import predict, update
from lfteach.errata import paper_camera_jacobian
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_jacobian,
    camera_model,
    camera_residual,
    encoder_process_noise,
    encoder_to_body,
    noise_covariance,
    read_camera,
    read_encoders,
)
from lfteach.testing import numerical_jacobian

__all__ = [
    "CIRCLE_CENTRE",
    "CameraGeometry",
    "CircleDrive",
    "FollowerRun",
    "camera_geometry",
    "run_follower_ekf",
    "simulate_circle",
]

#: Centre of the circle both robots drive, m.
CIRCLE_CENTRE = (25.0, 25.0)
#: Where the widget's leader stands, m.
WIDGET_LEADER = (25.0, 26.0)


class CameraGeometry(NamedTuple):
    """One camera geometry (see :func:`camera_geometry`).

    Attributes
    ----------
    x : ndarray, shape (3,)
        Follower pose (m, m, rad).
    leader_xy : ndarray, shape (2,)
        Leader position, m.
    z : ndarray, shape (2,)
        ``[d, alpha]``, m and rad (Eq. 14).
    H : ndarray, shape (2, 3)
        The corrected Jacobian (Eqs. 15-20, erratum 1).
    H_numeric : ndarray, shape (2, 3)
        Central finite differences of the model.
    H_printed : ndarray, shape (2, 3)
        The Jacobian as printed (Eq. 18 with the wrong sign).
    """

    x: np.ndarray
    leader_xy: np.ndarray
    z: np.ndarray
    H: np.ndarray
    H_numeric: np.ndarray
    H_printed: np.ndarray


def camera_geometry(x: float = 20.0, y: float = 22.0, theta: float = 0.3, *,
                    leader_x: float = WIDGET_LEADER[0], leader_y: float = WIDGET_LEADER[1]) -> CameraGeometry:
    """Range, bearing and the camera Jacobian three ways, for one follower pose.

    The compute function of notebook 06's widget (sliders: the follower's
    ``x``, ``y`` and heading). Implements Eqs. (14)-(20): the model, the
    corrected Jacobian, its finite-difference check (bearing differences
    wrapped) and the printed form of Eq. (18) (erratum 1).

    Parameters
    ----------
    x, y : float, optional
        Follower position, m.
    theta : float, optional
        Follower heading, rad.
    leader_x, leader_y : float, optional
        Leader position, m; at least 1 cm from the follower.

    Returns
    -------
    CameraGeometry

    Examples
    --------
    >>> g = camera_geometry(0.0, 0.0, 0.0, leader_x=3.0, leader_y=4.0)
    >>> g.z.round(4)
    array([5.    , 0.9273])
    >>> float(g.H[1, 0]), float(g.H_printed[1, 0]), round(float(g.H_numeric[1, 0]), 6)
    (0.16, -0.16, 0.16)
    """
    pose = np.array([check_finite("x", x), check_finite("y", y), wrap_angle(check_finite("theta", theta))])
    lead = np.array([check_finite("leader_x", leader_x), check_finite("leader_y", leader_y)])
    if np.hypot(*(lead - pose[:2])) < 0.01:
        raise ValueError("x and y must be at least 0.01 m from the leader (the Jacobian holds 1/d)")
    return CameraGeometry(
        pose, lead, camera_model(pose, lead), camera_jacobian(pose, lead),
        numerical_jacobian(camera_model, pose, args=(lead,), angular_outputs=(1,)),
        paper_camera_jacobian(pose, lead),
    )


class CircleDrive(NamedTuple):
    """A leader and a follower on one circle, and what the follower's sensors read.

    Step ``k`` goes from ``ts[k]`` to ``ts[k + 1]``: the follower drives with
    ``wheel_readings[k]``, then its camera reads ``camera[k]`` of the leader at
    ``leader[k + 1]``.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s.
    leader : ndarray, shape (N + 1, 3)
        Leader poses (m, m, rad), exactly on the circle.
    truth : ndarray, shape (N + 1, 3)
        Follower's true poses.
    wheel_readings : ndarray, shape (N, 2)
        Follower's encoder readings, rad/s.
    camera : ndarray, shape (N, 2)
        Camera readings ``[d, alpha]`` of the leader, m and rad.
    dt, encoder_std, range_std, bearing_std : float
    slip_std : tuple of float
        Per-step pose noise of the follower (m, m, rad).
    """

    ts: np.ndarray
    leader: np.ndarray
    truth: np.ndarray
    wheel_readings: np.ndarray
    camera: np.ndarray
    dt: float
    encoder_std: float
    range_std: float
    bearing_std: float
    slip_std: tuple


R_WHEEL, B_WHEEL = 0.05, 0.30


def simulate_circle(seed: int = 6, *, duration: float = 60.0, dt: float = 0.1, radius: float = 10.0,
                    gap: float = 3.0, speed: float = 1.0, encoder_std: float = 0.05,
                    range_std: float = 0.05, bearing_std: float = float(np.radians(1.0)),
                    slip_std=(0.01, 0.01, 0.002)) -> CircleDrive:
    """A leader and a follower driving counter-clockwise around one circle (Eq. 14 readings).

    The leader drives the circle (Eq. 2 steps) without error; the follower
    starts ``gap`` metres of arc behind it with the same wheel commands, plus a
    small slip per step. The leader is always a little ahead and to the left,
    and the line of sight turns once round in a lap, so ``dy`` is rarely zero:
    the geometry where the sign of Eq. (18) matters.

    Parameters
    ----------
    seed : int, optional
        Seed of ``np.random.default_rng``.
    duration, dt : float, optional
        Length and step, s.
    radius, gap, speed : float, optional
        Circle radius (m), arc length between the robots (m), speed (m/s).
    encoder_std : float, optional
        Encoder noise, rad/s.
    range_std, bearing_std : float, optional
        Camera noise, m and rad.
    slip_std : sequence of 3 float, optional
        Follower's per-step pose noise (m, m, rad).

    Returns
    -------
    CircleDrive

    Examples
    --------
    >>> d = simulate_circle(duration=5.0, range_std=0.0, bearing_std=0.0, slip_std=(0, 0, 0))
    >>> round(float(d.camera[0, 0]), 3)     # chord of a 0.3 rad arc of a 10 m circle
    2.989
    """
    rng = np.random.default_rng(check_count("seed", seed))
    duration, dt = check_positive("duration", duration), check_positive("dt", dt)
    radius, gap = check_positive("radius", radius), check_positive("gap", gap)
    v = check_positive("speed", speed)
    slip = tuple(float(s) for s in check_vector("slip_std", slip_std, 3))
    if min(slip) < 0:
        raise ValueError(f"slip_std must be >= 0, got {slip}")
    n = max(1, round(duration / dt))
    ts = dt * np.arange(n + 1)
    w = v / radius
    c = np.asarray(CIRCLE_CENTRE)
    leader = np.empty((n + 1, 3))
    leader[0] = [c[0], c[1] - radius, 0.0]
    truth = np.empty((n + 1, 3))
    phi0 = -np.pi / 2 - gap / radius
    truth[0] = [c[0] + radius * np.cos(phi0), c[1] + radius * np.sin(phi0), wrap_angle(phi0 + np.pi / 2)]
    slips = rng.standard_normal((n, 3)) * np.array(slip)
    wl, wr = body_to_wheel(v, w, R_WHEEL, B_WHEEL)
    readings = read_encoders(np.tile([wl, wr], (n, 1)), rng, noise_std=encoder_std)
    for k in range(n):
        leader[k + 1] = unicycle_step(leader[k], [v, w], dt)
        x = unicycle_step(truth[k], [v, w], dt) + slips[k]
        x[2] = wrap_angle(x[2])
        truth[k + 1] = x
    camera = read_camera(truth[1:], leader[1:, :2], rng, range_std=range_std, bearing_std=bearing_std)
    return CircleDrive(ts, leader, truth, readings, camera, dt, float(encoder_std), float(range_std),
                       float(bearing_std), slip)


class FollowerRun(NamedTuple):
    """The follower's EKF on a :class:`CircleDrive`.

    Attributes
    ----------
    estimates : ndarray, shape (N + 1, 3)
        Means (m, m, rad); row 0 the initial guess.
    Ps : ndarray, shape (N + 1, 3, 3)
    position_error : ndarray, shape (N + 1,)
        ``|p_est - p_true|``, m.
    heading_error : ndarray, shape (N + 1,)
        ``wrap(theta_est - theta_true)``, rad.
    """

    estimates: np.ndarray
    Ps: np.ndarray
    position_error: np.ndarray
    heading_error: np.ndarray


#: The follower filter's initial error (m, m, rad) and covariance diagonal.
FOLLOWER_START_ERROR = (0.5, -0.5, 0.1)
FOLLOWER_START_P = (0.5, 0.5, 0.05)


def run_follower_ekf(drive: CircleDrive, jacobian: Callable = camera_jacobian) -> FollowerRun:
    """The follower's EKF: encoder prediction, then a camera update with the given Jacobian.

    Implements Eqs. (3)-(4) (encoders as input, erratum 2 design a) and the camera
    update of Eqs. (14)-(21) with a wrapped residual (erratum 4). The leader's
    position is taken as known exactly here (in the full system it is an
    estimate: erratum 6). Only ``jacobian`` differs between a correct filter
    (:func:`lfteach.sensors.camera_jacobian`) and the paper's
    (:func:`lfteach.errata.paper_camera_jacobian`).

    Parameters
    ----------
    drive : CircleDrive
    jacobian : callable, optional
        ``jacobian(x (3,), leader_xy (2,)) -> (2, 3)``.

    Returns
    -------
    FollowerRun

    Examples
    --------
    >>> d = simulate_circle(duration=30.0)
    >>> good = run_follower_ekf(d)
    >>> bad = run_follower_ekf(d, paper_camera_jacobian)
    >>> bool(good.position_error[-1] < 0.2 < 1.0 < bad.position_error[-1])
    True
    """
    if not callable(jacobian):
        raise ValueError(f"jacobian must be a function (x, leader_xy) -> H, got {jacobian!r}")
    R = noise_covariance(drive.range_std, drive.bearing_std)
    Q0 = np.diag(np.square(drive.slip_std))
    us = encoder_to_body(drive.wheel_readings, R_WHEEL, B_WHEEL)
    x = drive.truth[0] + np.array(FOLLOWER_START_ERROR)
    P = np.diag(FOLLOWER_START_P)
    n = len(drive.camera)
    xs, Ps = np.empty((n + 1, 3)), np.empty((n + 1, 3, 3))
    xs[0], Ps[0] = x, P
    for k in range(n):
        Q = encoder_process_noise(x, drive.dt, R_WHEEL, B_WHEEL, drive.encoder_std) + Q0
        x, P = predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(us[k], drive.dt))
        res = update(x, P, drive.camera[k], camera_model, jacobian, R, args=(drive.leader[k + 1, :2],),
                     residual=camera_residual)
        x, P = res.x, res.P
        xs[k + 1], Ps[k + 1] = x, P
    pos = np.linalg.norm(xs[:, :2] - drive.truth[:, :2], axis=1)
    head = wrap_angle(xs[:, 2] - drive.truth[:, 2])
    return FollowerRun(xs, Ps, pos, head)
