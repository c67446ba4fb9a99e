"""The computations behind notebook 04, the GPS update (Eqs. 5, 7, 9-13).

* :func:`simulate_drive`: a robot driving S-curves, its wheel-encoder readings
  and its GPS fixes (with a short outage), all from one seed. Notebooks 04 and 05
  run their filters on it, so both designs of notebook 05 see the same readings.
* :func:`run_gps_ekf`: the 3-state EKF on that drive: prediction from the
  encoders (Eqs. 3-4), then the GPS update (Eqs. 9-13, Joseph form).
* :func:`gps_study`: what the notebook's widget draws: one run, and the filter's
  RMSE for a sweep of process-noise scales, against the raw GPS.
* :func:`gain_study` and :func:`short_form_roundoff`: why the covariance update
  is written in Joseph form (erratum 5): the printed Eq. (13) is wrong for a gain
  that is not the optimal one, and loses positive definiteness to round-off.

Everything is pure numpy; the random draws come from ``np.random.default_rng(seed)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_covariance, check_finite, check_nonnegative, check_positive
from lfteach.angles import wrap_angle
from lfteach.ekf import predict, update
from lfteach.errata import paper_covariance_update
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    encoder_process_noise,
    encoder_to_body,
    gps_jacobian,
    gps_model,
    noise_covariance,
    read_encoders,
    read_gps,
)

__all__ = [
    "GAIN_FACTORS",
    "GAIN_STUDY_P",
    "SLIP_STD",
    "SWEEP_LOG10_Q",
    "Drive",
    "GPSRun",
    "GPSStudy",
    "GainStudy",
    "Roundoff",
    "gain_study",
    "gps_study",
    "position_rmse",
    "process_noise",
    "rmse_vs_q_scale",
    "run_gps_ekf",
    "short_form_roundoff",
    "simulate_drive",
]

#: Per-step random pose error the encoders cannot see (wheel slip), std in m, m, rad.
SLIP_STD = (0.02, 0.02, 0.004)

#: Where every drive starts, and how wrong the filter's first guess is (m, m, rad).
START_POSE = (5.0, 25.0, -0.8)
START_ERROR = (0.6, -0.4, 0.1)
#: The filter's initial covariance (m^2, m^2, rad^2).
START_P = (1.0, 1.0, 0.05)


class Drive(NamedTuple):
    """A simulated drive: the truth and everything the robot's sensors reported.

    Step ``k`` goes from ``ts[k]`` to ``ts[k + 1]``: the robot drives with the
    wheel speeds measured as ``wheel_readings[k]`` and then receives ``fixes[k]``.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s (``ts[0] = 0``).
    truth : ndarray, shape (N + 1, 3)
        True poses (m, m, rad).
    commands : ndarray, shape (N, 2)
        Body velocities ``[v, omega]`` commanded during each step (m/s, rad/s).
    wheel_readings : ndarray, shape (N, 2)
        Encoder readings ``[omega_l, omega_r]`` during each step, rad/s.
    fixes : ndarray, shape (N, 2)
        GPS fix at the end of each step, m; NaN during the outage.
    dt, gps_std, encoder_std : float
        Step (s), GPS noise std (m), encoder noise std (rad/s).
    slip_std : tuple of float
        Per-step pose noise of the truth (m, m, rad).
    wheel_radius, wheel_base : float
        ``r`` and ``b``, m.
    """

    ts: np.ndarray
    truth: np.ndarray
    commands: np.ndarray
    wheel_readings: np.ndarray
    fixes: np.ndarray
    dt: float
    gps_std: float
    encoder_std: float
    slip_std: tuple
    wheel_radius: float
    wheel_base: float


def _seed(seed) -> int:
    return check_count("seed", seed)


def simulate_drive(
    seed: int = 4,
    *,
    duration: float = 40.0,
    dt: float = 0.1,
    gps_std: float = 0.5,
    encoder_std: float = 0.05,
    slip_std=SLIP_STD,
    outage=(20.0, 25.0),
    wheel_radius: float = 0.05,
    wheel_base: float = 0.30,
) -> Drive:
    """A robot driving S-curves at 1 m/s, with noisy encoders and GPS (Eqs. 5-6).

    The commanded turn rate is ``0.25 sin(2 pi t / 20 s)`` rad/s. The true pose
    follows Eq. (2) plus a small random slip per step (``slip_std``), which the
    encoders do not see; the encoders read the commanded wheel speeds plus noise
    (Eqs. 27-28) and the GPS reads the true position plus noise (Eq. 32), except
    during the ``outage`` window, where the fix is NaN (Eq. 31).

    The noise is drawn in blocks (slip, then encoders, then GPS), so changing
    ``gps_std`` rescales the same GPS errors and leaves the rest unchanged.

    Parameters
    ----------
    seed : int, optional
        Seed of ``np.random.default_rng``.
    duration, dt : float, optional
        Length of the drive and the step, s.
    gps_std : float, optional
        GPS noise std per axis, m (> 0; paper: 0.5).
    encoder_std : float, optional
        Encoder noise std, rad/s (>= 0; paper: 0.05).
    slip_std : sequence of 3 float, optional
        Per-step std of the pose slip (m, m, rad), each >= 0.
    outage : (float, float) or None, optional
        Start and end of the GPS outage, s; None for none.
    wheel_radius, wheel_base : float, optional
        ``r`` and ``b``, m.

    Returns
    -------
    Drive

    Examples
    --------
    >>> drive = simulate_drive(seed=1, duration=10.0)
    >>> drive.truth.shape, drive.fixes.shape
    ((101, 3), (100, 2))
    >>> bool(np.isnan(drive.fixes).any())     # no outage inside the first 10 s
    False
    """
    rng = np.random.default_rng(_seed(seed))
    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    gps_std = check_positive("gps_std", gps_std)
    encoder_std = check_nonnegative("encoder_std", encoder_std)
    slip = tuple(check_nonnegative(f"slip_std[{i}]", s) for i, s in enumerate(slip_std))
    if len(slip) != 3:
        raise ValueError(f"slip_std must have 3 entries (x, y, theta), got {len(slip)}")
    n = max(1, round(duration / dt))
    ts = dt * np.arange(n + 1)
    omega = 0.25 * np.sin(2.0 * np.pi * ts[:-1] / 20.0)
    commands = np.column_stack([np.ones(n), omega])
    wl, wr = body_to_wheel(commands[:, 0], commands[:, 1], wheel_radius, wheel_base)
    slips = rng.standard_normal((n, 3)) * np.array(slip)
    readings = read_encoders(np.column_stack([wl, wr]), rng, noise_std=encoder_std)
    truth = np.empty((n + 1, 3))
    truth[0] = START_POSE
    for k in range(n):
        x = unicycle_step(truth[k], commands[k], dt) + slips[k]
        x[2] = wrap_angle(x[2])
        truth[k + 1] = x
    available = np.ones(n, dtype=bool)
    if outage is not None:
        t0, t1 = (check_finite(f"outage[{i}]", t) for i, t in enumerate(outage))
        if t1 < t0:
            raise ValueError(f"outage must be (start, end) with start <= end, got {tuple(outage)}")
        available = ~((ts[1:] >= t0) & (ts[1:] < t1))
    fixes = read_gps(truth[1:], rng, noise_std=gps_std, available=available)
    return Drive(ts, truth, commands, readings, fixes, dt, gps_std, encoder_std, slip,
                 float(wheel_radius), float(wheel_base))


def process_noise(drive: Drive, x, q_scale=1.0) -> np.ndarray:
    """The filter's process noise for one step: ``q_scale (V M V^T + Q0)``.

    ``V M V^T`` is the encoder noise pushed through the motion model (erratum 2,
    design a; notebook 05), ``Q0 = diag(slip_std**2)`` the slip. With
    ``q_scale = 1`` the filter assumes exactly the noise the drive has.

    Parameters
    ----------
    drive : Drive
    x : array_like, shape (..., 3)
        Pose(s) at which to linearise.
    q_scale : float or array_like, shape (...), optional
        Factor on the whole matrix, >= 0.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> drive = simulate_drive(duration=1.0)
    >>> Q = process_noise(drive, drive.truth[0])
    >>> bool(np.allclose(np.diag(Q)[:2], 0.02 ** 2, rtol=0.01))   # slip dominates
    True
    """
    q = np.asarray(q_scale, dtype=float)
    if not np.isfinite(q).all() or (q < 0).any():
        raise ValueError(f"q_scale must be finite and >= 0, got {q_scale!r}")
    Q0 = np.diag(np.square(drive.slip_std))
    VMV = encoder_process_noise(x, drive.dt, drive.wheel_radius, drive.wheel_base, drive.encoder_std)
    return q[..., None, None] * (VMV + Q0)


def _filter(drive: Drive, q: np.ndarray):
    """Run the EKF for a batch of process-noise scales ``q (...)``; time-first arrays."""
    n = len(drive.fixes)
    x = np.broadcast_to(np.add(START_POSE, START_ERROR), q.shape + (3,)).copy()
    P = np.broadcast_to(np.diag(START_P), q.shape + (3, 3)).copy()
    R = noise_covariance(drive.gps_std, drive.gps_std)
    xs = np.empty((n + 1, *x.shape))
    Ps = np.empty((n + 1, *P.shape))
    xs[0], Ps[0] = x, P
    us = encoder_to_body(drive.wheel_readings, drive.wheel_radius, drive.wheel_base)
    for k in range(n):
        Q = process_noise(drive, x, q)
        x, P = predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(us[k], drive.dt))   # (3)-(4)
        z = np.broadcast_to(drive.fixes[k], x.shape[:-1] + (2,))
        res = update(x, P, z, gps_model, gps_jacobian, R)                                      # (9)-(13)
        x, P = res.x, res.P
        xs[k + 1], Ps[k + 1] = x, P
    return xs, Ps


def position_rmse(estimates, truth) -> float:
    """Root-mean-square position error, m: ``sqrt(mean(|p_est - p_true|^2))``.

    Rows with a NaN estimate (a missing GPS fix) are left out.

    Parameters
    ----------
    estimates : array_like, shape (N, 2) or (N, n)
        Estimated (or measured) positions first; extra columns are ignored.
    truth : array_like, shape (N, 2) or (N, n)
        True positions first.

    Returns
    -------
    float

    Examples
    --------
    >>> position_rmse([[3.0, 4.0], [0.0, 0.0], [np.nan, np.nan]], [[0.0, 0.0]] * 3)
    3.5355339059327378
    """
    e = np.asarray(estimates, dtype=float)[..., :2] - np.asarray(truth, dtype=float)[..., :2]
    sq = np.sum(e * e, axis=-1)
    sq = sq[np.isfinite(sq)]
    if sq.size == 0:
        raise ValueError("estimates must have at least one finite row")
    return float(np.sqrt(np.mean(sq)))


class GPSRun(NamedTuple):
    """One EKF run on a :class:`Drive`.

    Attributes
    ----------
    estimates : ndarray, shape (N + 1, 3)
        Filter means, starting with the initial guess (m, m, rad).
    Ps : ndarray, shape (N + 1, 3, 3)
        Filter covariances.
    rmse_filter_m : float
        Position RMSE of the filter over ``ts[1:]``, m.
    rmse_gps_m : float
        Position RMSE of the raw fixes that exist, m.
    """

    estimates: np.ndarray
    Ps: np.ndarray
    rmse_filter_m: float
    rmse_gps_m: float


def run_gps_ekf(drive: Drive, q_scale: float = 1.0) -> GPSRun:
    """The 3-state EKF on a drive: encoder prediction, then the GPS update.

    Implements Eqs. (3)-(4) with the encoders as input, then Eqs. (9)-(13) with
    the GPS model of Eqs. (5) and (7) and the Joseph form (erratum 5).

    A NaN fix (the outage) is skipped: the prediction alone carries the
    estimate, and its covariance grows.

    Parameters
    ----------
    drive : Drive
        From :func:`simulate_drive`.
    q_scale : float, optional
        Scale of the process noise the filter assumes (:func:`process_noise`);
        1 is the truth, below 1 overconfident, above 1 timid.

    Returns
    -------
    GPSRun

    Examples
    --------
    >>> run = run_gps_ekf(simulate_drive(duration=20.0))
    >>> bool(run.rmse_filter_m < run.rmse_gps_m)      # the filter beats the raw fixes
    True
    """
    q = check_nonnegative("q_scale", q_scale)
    xs, Ps = _filter(drive, np.asarray(q))
    return GPSRun(xs, Ps, position_rmse(xs[1:], drive.truth[1:]),
                  position_rmse(drive.fixes, drive.truth[1:]))


def rmse_vs_q_scale(drive: Drive, q_scales) -> np.ndarray:
    """Filter position RMSE (m) for each process-noise scale, as one batch of filters.

    Parameters
    ----------
    drive : Drive
    q_scales : array_like, shape (K,)
        Scales, each >= 0.

    Returns
    -------
    ndarray, shape (K,)
        RMSE of the filter run with each scale (the same as :func:`run_gps_ekf`).

    Examples
    --------
    >>> drive = simulate_drive(duration=20.0)
    >>> rmse = rmse_vs_q_scale(drive, [1e-3, 1.0, 1e3])
    >>> bool(rmse[1] < rmse[0] and rmse[1] < rmse[2])    # the true Q is the best of the three
    True
    """
    q = np.asarray(q_scales, dtype=float)
    if q.ndim != 1 or q.size == 0 or not np.isfinite(q).all() or (q < 0).any():
        raise ValueError(f"q_scales must be a 1-D array of finite numbers >= 0, got {q_scales!r}")
    xs, _ = _filter(drive, q)
    err = xs[1:, :, :2] - drive.truth[1:, None, :2]
    return np.sqrt(np.mean(np.sum(err * err, axis=-1), axis=0))


#: ``log10`` of the process-noise scales of the widget's RMSE curve.
SWEEP_LOG10_Q = tuple(float(v) for v in np.linspace(-3.0, 3.0, 13))
#: Gain factors of :func:`gain_study`.
GAIN_FACTORS = tuple(float(v) for v in np.linspace(0.0, 2.0, 11))


class GPSStudy(NamedTuple):
    """What the GPS widget draws (see :func:`gps_study`)."""

    drive: Drive
    run: GPSRun
    q_scale: float
    q_scales: np.ndarray
    rmse_sweep: np.ndarray


def gps_study(gps_std: float = 0.5, log10_q_scale: float = 0.0, *, seed: int = 4,
              sweep=SWEEP_LOG10_Q) -> GPSStudy:
    """A GPS-aided drive for one GPS noise and process-noise scale, and a sweep of scales.

    The compute function of notebook 04's widget (sliders: GPS std, log10 of the
    Q scale). Implements Eqs. (9)-(13) on the drive of :func:`simulate_drive`.

    Parameters
    ----------
    gps_std : float, optional
        GPS noise std, m (> 0).
    log10_q_scale : float, optional
        ``log10`` of the process-noise scale of the shown run (0: the true Q).
    seed : int, optional
        Seed of the drive.
    sweep : sequence of float, optional
        ``log10`` of the scales for the RMSE curve.

    Returns
    -------
    GPSStudy
        ``drive``, the shown ``run``, its ``q_scale``, and ``q_scales (K,)`` with
        ``rmse_sweep (K,)`` (m).

    Examples
    --------
    >>> s = gps_study(gps_std=0.5, log10_q_scale=0.0)
    >>> round(s.run.rmse_gps_m, 2), bool(s.run.rmse_filter_m < 0.5 * s.run.rmse_gps_m)
    (0.72, True)
    """
    q = 10.0 ** check_finite("log10_q_scale", log10_q_scale)
    drive = simulate_drive(seed, gps_std=gps_std)
    q_scales = 10.0 ** np.asarray(sweep, dtype=float)
    return GPSStudy(drive, run_gps_ekf(drive, q), q, q_scales, rmse_vs_q_scale(drive, q_scales))


class GainStudy(NamedTuple):
    """Posterior covariances for gains ``c K_opt`` (see :func:`gain_study`).

    Attributes
    ----------
    factors : ndarray, shape (K,)
        The factors ``c``.
    monte_carlo : ndarray, shape (K, n, n)
        Sample covariance of the posterior error, from simulated errors and noise.
    joseph : ndarray, shape (K, n, n)
        The Joseph form, ``(I - K H) P (I - K H)^T + K R K^T``.
    short : ndarray, shape (K, n, n)
        The printed Eq. (13), ``(I - K H) P``.
    """

    factors: np.ndarray
    monte_carlo: np.ndarray
    joseph: np.ndarray
    short: np.ndarray


#: The prior covariance of the gain study: 1 m on each axis, some heading correlation.
GAIN_STUDY_P = np.array([[1.0, 0.2, 0.05], [0.2, 0.8, -0.04], [0.05, -0.04, 0.05]])


def gain_study(factors=GAIN_FACTORS, *, gps_std: float = 0.5,
               n_samples: int = 4000, seed: int = 0, P=GAIN_STUDY_P) -> GainStudy:
    """The covariance after a GPS update with the gain ``c K_opt``, three ways.

    Implements the check behind erratum 5 for Eq. (13): for each factor ``c`` the
    prior error ``e ~ N(0, P)`` and the fix noise ``v ~ N(0, R)`` are sampled, and
    the posterior error ``(I - K H) e + K v`` is formed; its sample covariance is
    the independent reference. The Joseph form equals it for every gain; the
    printed ``(I - K H) P`` only at ``c = 1``; for ``c > 1`` it claims less
    uncertainty than there is, and for a large enough gain a negative variance.

    Parameters
    ----------
    factors : array_like, shape (K,)
        Gain factors ``c`` (any finite numbers).
    gps_std : float, optional
        GPS noise std, m (> 0).
    n_samples : int, optional
        Monte Carlo samples per factor (>= 2); the same samples for every factor.
    seed : int, optional
        Seed of the samples.
    P : array_like, shape (3, 3), optional
        Prior covariance (symmetric positive definite).

    Returns
    -------
    GainStudy

    Examples
    --------
    >>> g = gain_study([1.0, 2.0])
    >>> round(float(g.joseph[0, 0, 0]), 3), round(float(g.short[0, 0, 0]), 3)  # optimal gain: equal
    (0.198, 0.198)
    >>> round(float(g.joseph[1, 0, 0]), 3), round(float(g.short[1, 0, 0]), 3)  # a doubled gain
    (1.0, -0.603)
    """
    c = np.asarray(factors, dtype=float)
    if c.ndim != 1 or c.size == 0 or not np.isfinite(c).all():
        raise ValueError(f"factors must be a 1-D array of finite numbers, got {factors!r}")
    P = check_covariance("P", P, 3)
    n = check_count("n_samples", n_samples, 2)
    R = noise_covariance(check_positive("gps_std", gps_std), gps_std)
    H = gps_jacobian(np.zeros(3))
    K_opt = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    rng = np.random.default_rng(_seed(seed))
    e = rng.standard_normal((n, 3)) @ np.linalg.cholesky(P).T
    v = rng.standard_normal((n, 2)) * np.sqrt(np.diag(R))
    eye = np.eye(3)
    mc, jos, short = (np.empty((c.size, 3, 3)) for _ in range(3))
    for i, ci in enumerate(c):
        K = ci * K_opt
        A = eye - K @ H
        post = e @ A.T + v @ K.T
        mc[i] = np.cov(post, rowvar=False)
        jos[i] = A @ P @ A.T + K @ R @ K.T
        short[i] = paper_covariance_update(P, K, H)
    return GainStudy(c, mc, jos, short)


class Roundoff(NamedTuple):
    """One update computed in a given precision (see :func:`short_form_roundoff`).

    Attributes
    ----------
    prior : ndarray, shape (3, 3)
        The prior covariance (in the chosen precision).
    short, joseph : ndarray, shape (3, 3)
        Posterior by the printed Eq. (13) and by the Joseph form (symmetrised).
    exact : ndarray, shape (3, 3)
        The posterior in float64 by the information form ``(P^-1 + H^T R^-1 H)^-1``.
    """

    prior: np.ndarray
    short: np.ndarray
    joseph: np.ndarray
    exact: np.ndarray


def short_form_roundoff(prior_std: float = 10.0, fix_std: float = 1e-3, dtype="float32") -> Roundoff:
    """A very precise fix on a vague prior, with the arithmetic done in ``dtype``.

    Implements Eq. (13) as printed and in Joseph form (erratum 5), side by side.

    The prior is 10 m on each axis (one Eq. 4 step from ``diag(prior_std^2,
    prior_std^2, 1)`` at 1 m/s, heading 0.5 rad) and the fix 1 mm. In single
    precision, as on many microcontrollers, the short form's position variances
    come out at round-off level, often negative; the Joseph form gives
    ``fix_std^2`` as it should.

    Parameters
    ----------
    prior_std : float, optional
        Prior position std, m (> 0).
    fix_std : float, optional
        Fix std, m (> 0).
    dtype : str or numpy dtype, optional
        Floating-point type of the arithmetic (``"float32"`` or ``"float64"``).

    Returns
    -------
    Roundoff

    Examples
    --------
    >>> r = short_form_roundoff()
    >>> bool(np.isclose(r.joseph[0, 0], 1e-6, rtol=1e-4))     # 1 mm, squared
    True
    >>> bool(np.linalg.eigvalsh(r.short.astype(float)).min() < 1e-9)   # lost
    True
    """
    s0 = check_positive("prior_std", prior_std)
    sz = check_positive("fix_std", fix_std)
    dt = np.dtype(dtype)
    if dt.kind != "f":
        raise ValueError(f"dtype must be a floating-point type, got {dtype!r}")
    x, u = np.array([0.0, 0.0, 0.5]), np.array([1.0, 0.3])
    F = unicycle_jacobian_x(x, u, 0.1)
    P64 = F @ np.diag([s0**2, s0**2, 1.0]) @ F.T + np.diag([1e-4, 1e-4, 1e-6])
    H64 = gps_jacobian(x)
    R64 = noise_covariance(sz, sz)
    P, H, R = P64.astype(dt), H64.astype(dt), R64.astype(dt)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    A = np.eye(3, dtype=dt) - K @ H
    short = A @ P                # errata.paper_covariance_update, kept in this precision
    joseph = A @ P @ A.T + K @ R @ K.T
    joseph = (joseph + joseph.T) / dt.type(2)
    exact = np.linalg.inv(np.linalg.inv(P64) + H64.T @ np.linalg.inv(R64) @ H64)
    return Roundoff(P, short, joseph, exact)
