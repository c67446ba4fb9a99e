"""The computations behind notebook 05, wheel encoders two ways (Eqs. 6 and 8, erratum 2).

With the state ``[x, y, theta]`` the wheel speeds are not a function of the
state, so the printed Eq. (8) cannot be an encoder Jacobian. The two consistent
designs are run here on the *same* drive (same seed, same encoder readings, same
GPS fixes, from :func:`lfteach.lessons.gps.simulate_drive`):

(a) the encoders are the prediction's **input**, their noise entering as
    ``V M V^T``: that is :func:`lfteach.lessons.gps.run_gps_ekf`;
(b) the state is augmented to ``[x, y, theta, v, omega]``, the velocities
    follow a random walk (:func:`lfteach.kinematics.unicycle_cv_step`) and the
    encoders are a **measurement** of them (:func:`lfteach.sensors.encoder_model`):
    :func:`run_augmented_ekf`.

:func:`compare_designs` is the compute function of the notebook's widget.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_positive
from lfteach.ekf import predict, update
from lfteach.kinematics import unicycle_cv_jacobian, unicycle_cv_step
from lfteach.lessons.gps import START_ERROR, START_P, START_POSE, Drive, GPSRun, run_gps_ekf, simulate_drive
from lfteach.sensors import encoder_jacobian, encoder_model, gps_jacobian, gps_model, noise_covariance

__all__ = [
    "COMPARISON_OUTAGE",
    "VELOCITY_WALK_STD",
    "AugmentedRun",
    "EncoderComparison",
    "compare_designs",
    "run_augmented_ekf",
]

#: Random walk of the velocities per step in design (b): m/s and rad/s (the simulation's defaults).
VELOCITY_WALK_STD = (0.05, 0.05)
#: Initial guess and variance of the velocities in design (b): the filter starts not knowing them.
START_VELOCITY = (0.0, 0.0)
START_VELOCITY_VAR = (1.0, 0.25)


class AugmentedRun(NamedTuple):
    """One run of design (b).

    Attributes
    ----------
    estimates : ndarray, shape (N + 1, 5)
        Means ``[x, y, theta, v, omega]`` (m, m, rad, m/s, rad/s); row 0 is the
        initial guess, row ``k + 1`` the estimate after the fix of step ``k``.
    Ps : ndarray, shape (N + 1, 5, 5)
        Covariances.
    """

    estimates: np.ndarray
    Ps: np.ndarray


def _start(drive: Drive):
    x = np.array([*np.add(START_POSE, START_ERROR), *START_VELOCITY])
    P = np.diag([*START_P, *START_VELOCITY_VAR])
    return x, P


def run_augmented_ekf(drive: Drive, velocity_walk_std=VELOCITY_WALK_STD) -> AugmentedRun:
    """Design (b): the 5-state EKF with the encoders as a measurement, then GPS.

    Implements Eqs. (6) and (8) corrected (erratum 2, design b): the prediction
    is Eq. (2) on ``[x, y, theta, v, omega]`` with the velocities as a random walk
    (Eqs. 3-4), and the encoder reading is fused with
    ``h_enc = [(v - omega b/2)/r, (v + omega b/2)/r]`` and its Jacobian ``H_enc``
    (Eqs. 9-13); the GPS fix (Eqs. 5, 7) is fused after it.

    Step ``k``: the reading ``wheel_readings[k]`` measures the wheel speeds
    *during* the step, so it updates ``v, omega`` first; then the pose is moved
    (with the same slip noise ``Q0`` as design a, plus the velocity walk) and
    the fix ``fixes[k]`` is fused. A NaN fix is skipped.

    Parameters
    ----------
    drive : Drive
        From :func:`lfteach.lessons.gps.simulate_drive`.
    velocity_walk_std : (float, float), optional
        Std per step of the random walk of ``v`` (m/s) and ``omega`` (rad/s), each > 0.

    Returns
    -------
    AugmentedRun

    Examples
    --------
    >>> drive = simulate_drive(seed=1, duration=5.0)
    >>> run = run_augmented_ekf(drive)
    >>> run.estimates.shape
    (51, 5)
    >>> round(float(run.estimates[-1, 3]), 2)     # it has learned the speed: 1 m/s
    1.0
    """
    qv, qw = (check_positive(f"velocity_walk_std[{i}]", s) for i, s in enumerate(velocity_walk_std))
    r, b = drive.wheel_radius, drive.wheel_base
    enc_std = check_positive("drive.encoder_std", drive.encoder_std)
    R_enc = noise_covariance(enc_std, enc_std)
    R_gps = noise_covariance(drive.gps_std, drive.gps_std)
    Q = np.diag([*np.square(drive.slip_std), qv**2, qw**2])
    x, P = _start(drive)
    n = len(drive.fixes)
    xs, Ps = np.empty((n + 1, 5)), np.empty((n + 1, 5, 5))
    xs[0], Ps[0] = x, P
    for k in range(n):
        res = update(x, P, drive.wheel_readings[k], encoder_model, encoder_jacobian, R_enc, args=(r, b))
        x, P = predict(res.x, res.P, unicycle_cv_step, unicycle_cv_jacobian, Q, args=(drive.dt,))
        res = update(x, P, drive.fixes[k], gps_model, gps_jacobian, R_gps)
        x, P = res.x, res.P
        xs[k + 1], Ps[k + 1] = x, P
    return AugmentedRun(xs, Ps)


class EncoderComparison(NamedTuple):
    """Both designs on one drive (see :func:`compare_designs`).

    Attributes
    ----------
    drive : Drive
    a : GPSRun
        Design (a), encoders as input.
    b : AugmentedRun
        Design (b), encoders as a measurement.
    error_a, error_b : ndarray, shape (N + 1,)
        Position error of each design, m.
    sigma_a, sigma_b : ndarray, shape (N + 1,)
        Each filter's own RMS position std ``sqrt(P_xx + P_yy)``, m.
    """

    drive: Drive
    a: GPSRun
    b: AugmentedRun
    error_a: np.ndarray
    error_b: np.ndarray
    sigma_a: np.ndarray
    sigma_b: np.ndarray


#: The GPS outage of the comparison, s: long enough that only the encoders carry the position.
COMPARISON_OUTAGE = (15.0, 30.0)


def compare_designs(encoder_std: float = 0.05, velocity_walk_std: float = VELOCITY_WALK_STD[0], *,
                    seed: int = 5, outage=COMPARISON_OUTAGE, duration: float = 40.0) -> EncoderComparison:
    """Designs (a) and (b) of erratum 2 on the same drive, readings and fixes.

    The compute function of notebook 05's widget (sliders: encoder noise, and
    how fast design b lets the velocities change). Implements the comparison of
    the two corrections of Eq. (8) (erratum 2).

    Parameters
    ----------
    encoder_std : float, optional
        Encoder noise std, rad/s (> 0; paper: 0.05). Both the simulated
        readings and both filters use it.
    velocity_walk_std : float, optional
        Random walk per step of design (b)'s ``v`` (m/s) and ``omega`` (rad/s), > 0.
        Small values make a stiff velocity model that lags the real motion.
    seed : int, optional
        Seed of the drive.
    outage : (float, float) or None, optional
        GPS outage window, s.
    duration : float, optional
        Length of the drive, s.

    Returns
    -------
    EncoderComparison

    Examples
    --------
    >>> c = compare_designs()
    >>> c.error_a.shape == c.error_b.shape == (401,)
    True
    >>> bool(c.sigma_a[300] > c.sigma_a[150])     # in the outage both filters lose confidence
    True
    """
    check_positive("encoder_std", encoder_std)
    drive = simulate_drive(seed, encoder_std=encoder_std, outage=outage, duration=duration)
    a = run_gps_ekf(drive)
    b = run_augmented_ekf(drive, (velocity_walk_std, velocity_walk_std))

    def error(xs):
        return np.linalg.norm(xs[:, :2] - drive.truth[:, :2], axis=1)

    def sigma(Ps):
        return np.sqrt(Ps[:, 0, 0] + Ps[:, 1, 1])

    return EncoderComparison(drive, a, b, error(a.estimates), error(b.estimates), sigma(a.Ps), sigma(b.Ps))

