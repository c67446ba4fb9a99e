"""Computations behind notebook 02b, the Kalman filter in one dimension (Eqs. 3-4, 9-13 with one state).

A robot drives along a line. Its encoder measures its speed ``u`` (the input of
the prediction) and a position fix measures ``x`` directly. With one state every
matrix of the EKF is a number:

* prediction (Eqs. 3-4): ``x⁻ = x + u dt``, ``P⁻ = P + Q`` (``F = 1``), where the
  encoder noise ``speed_std`` gives ``Q = (speed_std dt)²``;
* update (Eqs. 9-13 with ``H = 1``): ``K = P⁻ / (P⁻ + R)``, ``x = x⁻ + K (z - x⁻)``,
  ``P = (1 - K) P⁻``.

The functions:

* :func:`simulate_line`: the truth (from the true speeds only), the encoder
  readings and the fixes; every draw from the ``numpy.random.Generator`` passed in;
* :func:`kalman_1d`: the filter over a whole run (a NaN fix is skipped, so with no
  fixes at all it is dead reckoning);
* :func:`multiply_gaussians` and :func:`gaussian_product`: the update as the product
  of the prior and the fix's likelihood;
* :func:`posterior_variance`, :func:`optimal_gain` and :func:`gain_curve`: the gain
  that minimises ``(1 - K)² P⁻ + K² R``;
* :func:`steady_state`: where the gain and the variances settle for a fix every step;
* :func:`qr_study`, :func:`qr_sweep` and :func:`nees_band`: what a wrong ``Q/R``
  does to the error and to the filter's honesty (the NEES over many runs).

Everything is numpy (scipy only for the chi-square quantiles of :func:`nees_band`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_nonnegative, check_positive, check_rng

__all__ = [
    "DT",
    "FIX_STD",
    "SPEED_STD",
    "START_STD",
    "GainCurve",
    "LineDrive",
    "Product",
    "QRStudy",
    "QRSweep",
    "Run1D",
    "SteadyState",
    "gain_curve",
    "gaussian_pdf",
    "gaussian_product",
    "kalman_1d",
    "multiply_gaussians",
    "nees_band",
    "optimal_gain",
    "posterior_variance",
    "qr_study",
    "qr_sweep",
    "simulate_line",
    "steady_state",
    "true_speed",
]

#: Step length, s.
DT = 0.1
#: Noise of one encoder speed reading, m/s: the prediction's ``Q = (SPEED_STD * DT)**2 = 1e-4 m²``.
SPEED_STD = 0.1
#: Noise of one position fix, m: ``R = FIX_STD**2 = 1e-2 m²``.
FIX_STD = 0.1
#: How far the true start may be from the filter's first guess (0 m), m: ``P0 = START_STD**2``.
START_STD = 0.2


def true_speed(t):
    """The speed the robot really drives at time ``t`` (s): ``0.5 + 0.3 sin(2 pi t / 20 s)`` m/s.

    >>> float(true_speed(0.0)), round(float(true_speed(5.0)), 6)
    (0.5, 0.8)
    """
    return 0.5 + 0.3 * np.sin(2 * np.pi * np.asarray(t, dtype=float) / 20.0)


class LineDrive(NamedTuple):
    """One or many drives along a line: the truth and what the sensors reported, time-first.

    Step ``k`` goes from ``ts[k]`` to ``ts[k + 1]``: the robot drives at
    ``speeds[k]``, the encoder reports ``speed_readings[k]``, and at ``ts[k + 1]``
    the fix ``fixes[k]`` arrives. Trailing axes (``*batch``) are independent runs.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s.
    truth : ndarray, shape (N + 1, *batch)
        True positions, m. ``truth[0]`` is drawn from ``N(0, start_std²)``: the filter's
        first guess 0 m with variance ``start_std²`` is honest.
    speeds : ndarray, shape (N,)
        True speeds, m/s (:func:`true_speed` at the start of each step).
    speed_readings : ndarray, shape (N, *batch)
        Encoder readings, m/s: the true speed plus noise of ``speed_std``.
    fixes : ndarray, shape (N, *batch)
        Position fixes at ``ts[1:]``, m: the true position plus noise of ``fix_std``.
    dt, speed_std, fix_std, start_std : float
        Step (s) and the three noise levels (m/s, m, m).
    """

    ts: np.ndarray
    truth: np.ndarray
    speeds: np.ndarray
    speed_readings: np.ndarray
    fixes: np.ndarray
    dt: float
    speed_std: float
    fix_std: float
    start_std: float

    @property
    def Q(self) -> float:
        """The true process noise of one step, ``(speed_std dt)²``, m²."""
        return float((self.speed_std * self.dt) ** 2)

    @property
    def R(self) -> float:
        """The true variance of a fix, ``fix_std²``, m²."""
        return float(self.fix_std**2)

    @property
    def P0(self) -> float:
        """The variance of the true start around the filter's first guess, m²."""
        return float(self.start_std**2)


def _batch(batch) -> tuple[int, ...]:
    if isinstance(batch, int | np.integer) and not isinstance(batch, bool):
        batch = (batch,)
    try:
        out = tuple(check_count("batch", b, 1) for b in batch)
    except TypeError:
        raise ValueError(f"batch must be a tuple of positive integers, got {batch!r}") from None
    return out


def simulate_line(
    rng: np.random.Generator,
    duration: float = 60.0,
    *,
    dt: float = DT,
    speed_std: float = SPEED_STD,
    fix_std: float = FIX_STD,
    start_std: float = START_STD,
    batch=(),
) -> LineDrive:
    """A robot driving along a line at :func:`true_speed`, its encoder readings and its position fixes.

    The truth is simulated from the true state only: ``x_{k+1} = x_k + u_k dt`` with the
    true speed ``u_k``. The encoder reads ``u_k`` plus Gaussian noise of ``speed_std``;
    the fix reads ``x_{k+1}`` plus Gaussian noise of ``fix_std``. The standard normal
    draws are made in a fixed order (start, readings, fixes), so changing a noise level
    rescales the same errors.

    Parameters
    ----------
    rng : numpy.random.Generator
        Where every random draw comes from (``np.random.default_rng(seed)``).
    duration : float, optional
        Length of the drive, s; rounded to a whole number of steps (at least one).
    dt : float, optional
        Step, s (> 0).
    speed_std, fix_std, start_std : float, optional
        Noise of a speed reading (m/s), of a fix (m, > 0) and of the start (m), all >= 0.
    batch : int or tuple of int, optional
        Shape of independent runs (trailing axes of every series); ``()`` for one run.

    Returns
    -------
    LineDrive

    Examples
    --------
    >>> d = simulate_line(np.random.default_rng(0), 60.0)
    >>> d.truth.shape, d.fixes.shape, round(d.Q, 12), round(d.R, 12)
    ((601,), (600,), 0.0001, 0.01)
    >>> simulate_line(np.random.default_rng(0), 1.0, batch=(5,)).speed_readings.shape
    (10, 5)
    """
    rng = check_rng(rng)
    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    speed_std = check_nonnegative("speed_std", speed_std)
    fix_std = check_positive("fix_std", fix_std)
    start_std = check_nonnegative("start_std", start_std)
    shape = _batch(batch)
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"duration must be at least one step (dt = {dt}), got {duration}")
    ts = dt * np.arange(n + 1)
    speeds = true_speed(ts[:-1])
    start = start_std * rng.standard_normal(shape)
    readings = speeds.reshape(n, *([1] * len(shape))) + speed_std * rng.standard_normal((n, *shape))
    steps = (speeds * dt).reshape(n, *([1] * len(shape)))
    truth = np.concatenate([start[None], start + np.cumsum(np.broadcast_to(steps, (n, *shape)), axis=0)])
    fixes = truth[1:] + fix_std * rng.standard_normal((n, *shape))
    return LineDrive(ts, truth, speeds, readings, fixes, dt, speed_std, fix_std, start_std)


class Run1D(NamedTuple):
    """The 1-D filter over a run, time-first (trailing axes: runs, or filters with other Q and R).

    Attributes
    ----------
    xs, Ps : ndarray, shape (N + 1, ...)
        Estimate (m) and its variance (m²) after each step; ``xs[0], Ps[0]`` are the start.
    x_priors, P_priors : ndarray, shape (N, ...)
        The prediction of each step, before its fix (Eqs. 3-4).
    gains : ndarray, shape (N, ...)
        The gain of each step's update (Eq. 11); 0 where the fix was missing (NaN).
    """

    xs: np.ndarray
    Ps: np.ndarray
    x_priors: np.ndarray
    P_priors: np.ndarray
    gains: np.ndarray


def _nonneg_array(name, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return arr


def kalman_1d(x0, P0, speed_readings, fixes, dt: float, Q, R) -> Run1D:
    """The Kalman filter of a robot on a line: predict with the encoder, update with each fix.

    Implements Eqs. (3)-(4) and (9)-(13) of the paper with one state, ``f(x, u) = x + u dt``,
    ``F = 1`` and ``H = 1``::

        x⁻ = x + u dt             P⁻ = P + Q              (3), (4)
        K = P⁻ / (P⁻ + R)                                 (10), (11)
        x = x⁻ + K (z - x⁻)       P = (1 - K) P⁻          (9), (12), (13)

    ``P = (1 - K) P⁻`` is exact for this gain, the optimal one (erratum 5 is about
    round-off in matrices and about other gains). A NaN fix is skipped: the step is a
    prediction only, so with every fix NaN this is dead reckoning, ``P = P0 + k Q``.

    Parameters
    ----------
    x0, P0 : float or array_like
        The first estimate (m) and its variance (m², >= 0); broadcast over the runs.
    speed_readings : array_like, shape (N, ...)
        Encoder speeds, m/s, time-first.
    fixes : array_like, shape (N, ...)
        Position fixes, m (NaN: none), time-first; broadcast with ``speed_readings``.
    dt : float
        Step, s (> 0).
    Q, R : float or array_like
        The filter's process noise per step and fix variance, m² (Q >= 0, R > 0);
        arrays broadcast against the runs (a batch of filters with different Q and R).

    Returns
    -------
    Run1D

    Examples
    --------
    >>> run = kalman_1d(0.0, 1.0, [1.0], [0.3], 0.1, 0.0, 1.0)     # P⁻ = R: the gain is one half
    >>> float(run.x_priors[0]), float(run.gains[0]), float(run.xs[1]), float(run.Ps[1])
    (0.1, 0.5, 0.2, 0.5)
    >>> dr = kalman_1d(0.0, 0.0, [1.0, 1.0], [np.nan, np.nan], 0.1, 0.25, 1.0)   # no fixes
    >>> dr.xs.tolist(), dr.Ps.tolist()
    ([0.0, 0.1, 0.2], [0.0, 0.25, 0.5])
    """
    dt = check_positive("dt", dt)
    us = np.asarray(speed_readings, dtype=float)
    zs = np.asarray(fixes, dtype=float)
    if us.ndim == 0 or zs.ndim == 0:
        raise ValueError("speed_readings and fixes must be time series, shape (N, ...)")
    if len(us) != len(zs):
        raise ValueError(f"speed_readings and fixes must have the same number of steps, "
                         f"got {len(us)} and {len(zs)}")
    if not np.all(np.isfinite(us)):
        raise ValueError("speed_readings must be finite (a fix may be missing, NaN; a speed may not)")
    Q = _nonneg_array("Q", Q)
    R = _nonneg_array("R", R)
    if np.any(R == 0):
        raise ValueError(f"R must be > 0, got {R!r}")
    P0 = _nonneg_array("P0", P0)
    x0 = np.asarray(x0, dtype=float)
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be finite, got {x0!r}")
    shape = np.broadcast_shapes(us.shape[1:], zs.shape[1:], x0.shape, P0.shape, Q.shape, R.shape)
    n = len(us)
    xs, Ps = np.empty((n + 1, *shape)), np.empty((n + 1, *shape))
    x_priors, P_priors, gains = (np.empty((n, *shape)) for _ in range(3))
    x = np.broadcast_to(x0, shape).astype(float)
    P = np.broadcast_to(P0, shape).astype(float)
    xs[0], Ps[0] = x, P
    for k in range(n):
        x_prior = x + us[k] * dt                    # (3)  f(x, u) = x + u dt
        P_prior = P + Q                             # (4)  F P F^T + Q with F = 1
        z = zs[k]
        have = np.isfinite(z)
        K = np.where(have, P_prior / (P_prior + R), 0.0)      # (10), (11): S = P⁻ + R, K = P⁻ / S
        x = x_prior + K * np.where(have, z - x_prior, 0.0)    # (9), (12): y = z - x⁻
        P = (1.0 - K) * P_prior                               # (13)
        xs[k + 1], Ps[k + 1] = x, P
        x_priors[k], P_priors[k], gains[k] = x_prior, P_prior, K
    return Run1D(xs, Ps, x_priors, P_priors, gains)


# ------------------------------------------------------------------- the update as a product


def gaussian_pdf(x, mean, var):
    """The density of ``N(mean, var)`` at ``x`` (``var`` > 0 is a variance, not a std).

    >>> round(float(gaussian_pdf(0.0, 0.0, 1.0)), 6)
    0.398942
    """
    x, mean, var = (np.asarray(a, dtype=float) for a in (x, mean, var))
    return np.exp(-0.5 * (x - mean) ** 2 / var) / np.sqrt(2 * np.pi * var)


def multiply_gaussians(mean_a, var_a, mean_b, var_b) -> tuple[float, float]:
    """Mean and variance of the (normalised) product of the densities ``N(mean_a, var_a) N(mean_b, var_b)``.

    Completing the square in the sum of the two exponents gives ``1/var = 1/var_a + 1/var_b``
    and ``mean = var (mean_a / var_a + mean_b / var_b)``, the same as
    ``mean_a + K (mean_b - mean_a)``, ``var = (1 - K) var_a`` with ``K = var_a / (var_a + var_b)``.

    >>> multiply_gaussians(0.0, 1.0, 2.0, 1.0)          # two equal variances: halfway, half the variance
    (1.0, 0.5)
    >>> multiply_gaussians(0.0, 1.0, 2.0, 3.0)
    (0.5, 0.75)
    """
    var_a, var_b = check_positive("var_a", var_a), check_positive("var_b", var_b)
    mean_a, mean_b = check_finite("mean_a", mean_a), check_finite("mean_b", mean_b)
    K = var_a / (var_a + var_b)
    return float(mean_a + K * (mean_b - mean_a)), float((1.0 - K) * var_a)


class Product(NamedTuple):
    """The prior, the fix's likelihood and their product on a grid of positions (densities, 1/m).

    Attributes
    ----------
    grid : ndarray, shape (M,)
        Positions, m.
    prior, likelihood, posterior : ndarray, shape (M,)
        ``N(x; x⁻, P⁻)``, ``N(z; x, R)`` as a function of ``x``, and ``N(x; mean, var)`` from
        :func:`multiply_gaussians`.
    product : ndarray, shape (M,)
        ``prior * likelihood`` normalised numerically on the grid: it should equal ``posterior``.
    mean, var : float
        The posterior's mean (m) and variance (m²).
    """

    grid: np.ndarray
    prior: np.ndarray
    likelihood: np.ndarray
    posterior: np.ndarray
    product: np.ndarray
    mean: float
    var: float


def gaussian_product(prior_mean: float, prior_var: float, z: float, R: float, n: int = 2001) -> Product:
    """The update of one fix as two Gaussians multiplied, on a grid wide enough for both.

    >>> p = gaussian_product(0.0, 0.04, 0.3, 0.01)
    >>> round(p.mean, 6), round(p.var, 6)
    (0.24, 0.008)
    >>> bool(np.allclose(p.product, p.posterior, atol=1e-6 * p.posterior.max()))
    True
    """
    mean, var = multiply_gaussians(prior_mean, prior_var, z, R)
    n = check_count("n", n, 3)
    half = 5.0 * np.sqrt(max(prior_var, R))
    grid = np.linspace(min(prior_mean, z) - half, max(prior_mean, z) + half, n)
    prior = gaussian_pdf(grid, prior_mean, prior_var)
    likelihood = gaussian_pdf(z, grid, R)
    product = prior * likelihood
    product = product / np.trapezoid(product, grid)
    return Product(grid, prior, likelihood, gaussian_pdf(grid, mean, var), product, mean, var)


# ------------------------------------------------------------------- the gain that minimises the variance


def posterior_variance(K, P_prior, R):
    """The variance of ``x⁻ + K (z - x⁻)`` for any gain ``K``: ``(1 - K)² P⁻ + K² R`` (m²).

    The error after the update is ``(1 - K) e⁻ + K v`` (``e⁻`` the prediction's error,
    ``v`` the fix's noise, independent), so the two variances add with the weights
    squared. In matrices this is the Joseph form ``(I - KH) P⁻ (I - KH)^T + K R K^T``.

    >>> [posterior_variance(K, 4.0, 1.0) for K in (0.0, 0.8, 1.0)]       # smallest at K = 4 / (4 + 1)
    [4.0, 0.8, 1.0]
    """
    K = np.asarray(K, dtype=float)
    out = (1.0 - K) ** 2 * P_prior + K**2 * R
    return float(out) if out.ndim == 0 else out


def optimal_gain(P_prior: float, R: float) -> float:
    """The gain that minimises :func:`posterior_variance`: ``K = P⁻ / (P⁻ + R)`` (Eq. 11 with H = 1).

    Setting ``d/dK [(1 - K)² P⁻ + K² R] = -2 (1 - K) P⁻ + 2 K R`` to zero gives it.

    >>> optimal_gain(4.0, 1.0)
    0.8
    """
    P_prior, R = check_nonnegative("P_prior", P_prior), check_positive("R", R)
    return float(P_prior / (P_prior + R))


class GainCurve(NamedTuple):
    """The posterior variance against the gain (see :func:`gain_curve`).

    Attributes
    ----------
    gains : ndarray, shape (G,)
    variance : ndarray, shape (G,)
        ``(1 - K)² P⁻ + K² R``, m² (right for every gain).
    short_form : ndarray, shape (G,)
        ``(1 - K) P⁻``, m², Eq. (13): equal to ``variance`` only at the optimal gain.
    monte_carlo : ndarray, shape (G,)
        Sample variance of ``(1 - K) e⁻ + K v`` over ``n_samples`` draws, m².
    K_opt, P_opt : float
        The optimal gain and the smallest variance, ``(1 - K_opt) P⁻``, m².
    P_prior, R : float
    """

    gains: np.ndarray
    variance: np.ndarray
    short_form: np.ndarray
    monte_carlo: np.ndarray
    K_opt: float
    P_opt: float
    P_prior: float
    R: float


def gain_curve(P_prior: float, R: float, rng: np.random.Generator, gains=None, *,
               n_samples: int = 4000) -> GainCurve:
    """The variance after an update with each gain, by formula and by Monte Carlo.

    The same ``n_samples`` prediction errors ``e⁻ ~ N(0, P⁻)`` and fix noises
    ``v ~ N(0, R)`` are used for every gain.

    Parameters
    ----------
    P_prior, R : float
        Variance of the prediction and of the fix, m² (> 0).
    rng : numpy.random.Generator
        Where the Monte Carlo draws come from.
    gains : array_like, shape (G,), optional
        The gains to try; default 101 values from 0 to 1.2.
    n_samples : int, optional
        Monte Carlo samples (>= 2).

    Returns
    -------
    GainCurve

    Examples
    --------
    >>> c = gain_curve(0.04, 0.01, np.random.default_rng(0), [0.0, 0.8, 1.0])
    >>> c.K_opt, round(c.P_opt, 6), c.variance.round(6).tolist(), c.short_form.round(6).tolist()
    (0.8, 0.008, [0.04, 0.008, 0.01], [0.04, 0.008, 0.0])
    """
    P_prior, R = check_positive("P_prior", P_prior), check_positive("R", R)
    rng = check_rng(rng)
    n = check_count("n_samples", n_samples, 2)
    K = np.linspace(0.0, 1.2, 101) if gains is None else np.asarray(gains, dtype=float)
    if K.ndim != 1 or K.size == 0 or not np.all(np.isfinite(K)):
        raise ValueError(f"gains must be a 1-D array of finite numbers, got {gains!r}")
    e = np.sqrt(P_prior) * rng.standard_normal(n)
    v = np.sqrt(R) * rng.standard_normal(n)
    post = (1.0 - K[:, None]) * e + K[:, None] * v
    K_opt = optimal_gain(P_prior, R)
    return GainCurve(K, posterior_variance(K, P_prior, R), (1.0 - K) * P_prior, post.var(axis=1, ddof=1),
                     K_opt, float((1.0 - K_opt) * P_prior), P_prior, R)


class SteadyState(NamedTuple):
    """Where a filter with a fix every step settles (see :func:`steady_state`).

    Attributes
    ----------
    K : float
        The gain.
    P_prior, P : float
        The variance before and after each update, m².
    """

    K: float
    P_prior: float
    P: float


def steady_state(Q: float, R: float) -> SteadyState:
    """The gain and variances a filter with a fix every step converges to.

    In the steady state the prediction adds what the update removes:
    ``P⁻ = (1 - K) P⁻ + Q`` with ``K = P⁻ / (P⁻ + R)``, that is ``P⁻² - Q P⁻ - Q R = 0``,
    whose positive root is ``P⁻ = (Q + sqrt(Q² + 4 Q R)) / 2``. It depends on ``Q`` and
    ``R`` only through ``Q / R`` up to a scale: ``K`` depends on the ratio alone.

    >>> s = steady_state(1e-4, 1e-2)
    >>> round(s.K, 4), round(s.P_prior, 7), round(s.P, 7)
    (0.0951, 0.0010512, 0.0009512)
    """
    Q, R = check_nonnegative("Q", Q), check_positive("R", R)
    P_prior = (Q + np.sqrt(Q * Q + 4.0 * Q * R)) / 2.0
    K = P_prior / (P_prior + R)
    return SteadyState(float(K), float(P_prior), float((1.0 - K) * P_prior))


# ------------------------------------------------------------------- what Q and R mean


def nees_band(n_runs: int, probability: float = 0.95) -> tuple[float, float]:
    """Where the NEES of one state, averaged over ``n_runs`` runs, stays with this probability.

    For an honest filter each run's ``e² / P`` is chi-square with 1 degree of freedom, so
    ``n_runs`` times the average of independent runs is chi-square with ``n_runs``
    degrees of freedom (notebook 13 builds this test in full).

    >>> [round(v, 3) for v in nees_band(100)]
    [0.742, 1.296]
    """
    from scipy.stats import chi2

    n = check_count("n_runs", n_runs, 1)
    p = check_positive("probability", probability)
    if p >= 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability!r}")
    lo, hi = chi2.ppf([(1.0 - p) / 2.0, (1.0 + p) / 2.0], n)
    return float(lo / n), float(hi / n)


class QRStudy(NamedTuple):
    """Many runs of one filter whose ``Q`` is ``q_over_r`` times the true ``R`` (see :func:`qr_study`).

    Attributes
    ----------
    q_over_r, true_q_over_r : float
        The filter's ``Q / R`` and the true one (the filter's ``R`` is the true ``R``).
    ts : ndarray, shape (N + 1,)
        Times, s.
    errors : ndarray, shape (N + 1, M)
        Estimate minus truth of each run, m.
    sigmas : ndarray, shape (N + 1, M)
        The filter's own standard deviation, ``sqrt(P)``, m.
    fix_errors : ndarray, shape (N, M)
        Fix minus truth, m.
    nees : ndarray, shape (N + 1, M)
        ``errors² / P`` of every run and step.
    anees : ndarray, shape (N + 1,)
        The NEES averaged over the ``M`` runs at each step.
    band : (float, float)
        :func:`nees_band` for ``M`` runs.
    mean_nees : float
        ``anees`` averaged over the steps after the start.
    rmse : float
        Root mean square error over every run and step after the start, m.
    """

    q_over_r: float
    true_q_over_r: float
    ts: np.ndarray
    errors: np.ndarray
    sigmas: np.ndarray
    fix_errors: np.ndarray
    nees: np.ndarray
    anees: np.ndarray
    band: tuple
    mean_nees: float
    rmse: float


def _study_drive(seed, n_runs, duration) -> LineDrive:
    seed = check_count("seed", seed)
    n_runs = check_count("n_runs", n_runs, 2)
    return simulate_line(np.random.default_rng(seed), duration, batch=(n_runs,))


def qr_study(q_over_r: float = 0.01, *, n_runs: int = 100, duration: float = 30.0, seed: int = 0) -> QRStudy:
    """``n_runs`` drives filtered with ``Q = q_over_r R``: the error, its sigma and the NEES.

    The drives are :func:`simulate_line` with the default noises (true ``Q/R = 0.01``);
    the filter keeps the true ``R`` and starts honest (``x0 = 0``, ``P0 = START_STD²``),
    so only its ``Q`` is wrong when ``q_over_r`` is not 0.01. Too small a ``Q``
    makes it overconfident (NEES above 1), a larger one underconfident (below 1).

    Parameters
    ----------
    q_over_r : float, optional
        The filter's ``Q / R`` (> 0); 0.01 is the truth.
    n_runs : int, optional
        Independent runs (>= 2).
    duration : float, optional
        Length of each run, s.
    seed : int, optional
        Seed of the ``numpy.random.default_rng`` that draws every run.

    Returns
    -------
    QRStudy

    Examples
    --------
    >>> honest, overconfident = qr_study(0.01), qr_study(1e-4)
    >>> bool(honest.band[0] < honest.mean_nees < honest.band[1]), bool(overconfident.mean_nees > 2)
    (True, True)
    """
    q_over_r = check_positive("q_over_r", q_over_r)
    d = _study_drive(seed, n_runs, duration)
    run = kalman_1d(0.0, d.P0, d.speed_readings, d.fixes, d.dt, q_over_r * d.R, d.R)
    errors = run.xs - d.truth
    nees = errors**2 / run.Ps
    anees = nees.mean(axis=1)
    return QRStudy(q_over_r, d.Q / d.R, d.ts, errors, np.sqrt(run.Ps), d.fixes - d.truth[1:], nees, anees,
                   nees_band(nees.shape[1]), float(anees[1:].mean()),
                   float(np.sqrt(np.mean(errors[1:] ** 2))))


class QRSweep(NamedTuple):
    """The RMSE and the mean NEES of filters with many ``Q / R`` on the same runs (see :func:`qr_sweep`).

    Attributes
    ----------
    ratios : ndarray, shape (G,)
        The filters' ``Q / R``.
    rmse : ndarray, shape (G,)
        RMSE over every run and step after the start, m.
    mean_nees : ndarray, shape (G,)
        NEES averaged over the runs and the steps after the start.
    true_q_over_r : float
    rmse_fixes : float
        RMSE of the fixes alone, m.
    band : (float, float)
        :func:`nees_band` for the number of runs (the band of one step's run average).
    """

    ratios: np.ndarray
    rmse: np.ndarray
    mean_nees: np.ndarray
    true_q_over_r: float
    rmse_fixes: float
    band: tuple


def qr_sweep(ratios=None, *, n_runs: int = 100, duration: float = 30.0, seed: int = 0) -> QRSweep:
    """:func:`qr_study` for many ``Q / R`` at once (one batch of filters over the same runs).

    >>> s = qr_sweep([1e-4, 1e-2, 1.0])
    >>> int(np.argmin(s.rmse)), bool(s.mean_nees[0] > 1 > s.mean_nees[2])
    (1, True)
    """
    r = np.logspace(-5, 1, 25) if ratios is None else np.asarray(ratios, dtype=float)
    if r.ndim != 1 or r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"ratios must be a 1-D array of numbers > 0, got {ratios!r}")
    d = _study_drive(seed, n_runs, duration)
    run = kalman_1d(0.0, d.P0, d.speed_readings[..., None], d.fixes[..., None], d.dt, r * d.R, d.R)
    errors = run.xs[1:] - d.truth[1:, :, None]                    # (N, runs, ratios)
    nees = errors**2 / run.Ps[1:]
    return QRSweep(r, np.sqrt(np.mean(errors**2, axis=(0, 1))), nees.mean(axis=(0, 1)), d.Q / d.R,
                   float(np.sqrt(np.mean((d.fixes - d.truth[1:]) ** 2))), nees_band(n_runs))
