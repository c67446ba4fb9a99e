"""Computations behind notebook 02 (dead reckoning): many noisy runs against the predicted covariance.

:func:`dead_reckoning_spread` drives one robot many times with the same wheel
commands, each time reading the wheel speeds through noisy encoders (Eqs.
27-28: true speed plus Gaussian noise), and dead-reckons each run with Eq. (2).
It returns the runs, their sample covariance at every step, and the covariance
that :func:`lfteach.dead_reckoning.dead_reckon` predicts for the same drive, so a
figure can put the Monte Carlo cloud and the predicted ellipse side by side;
:func:`draw_spread` is that figure (the notebook's static one and its widget's).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_nonnegative, check_positive
from lfteach.angles import angle_diff
from lfteach.dead_reckoning import dead_reckon, integrate_encoders
from lfteach.kinematics import body_to_wheel
from lfteach.sensors import read_encoders

__all__ = ["MAX_SAMPLES", "Spread", "dead_reckoning_spread", "draw_spread"]

#: Largest ``steps * runs`` one call simulates (about 25 MB of poses), so a slider stays responsive.
MAX_SAMPLES = 1_000_000


class Spread(NamedTuple):
    """Monte Carlo dead reckoning and its predicted covariance, time-first.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s.
    truth : ndarray, shape (N + 1, 3)
        The pose driven with the true wheel speeds (m, m, rad).
    runs : ndarray, shape (N + 1, M, 3)
        ``M`` dead-reckoned poses per step, each from its own noisy encoder readings.
    mc_cov : ndarray, shape (N + 1, 3, 3)
        Sample covariance of the runs' errors at each step (heading error wrapped), m and rad.
    Ps : ndarray, shape (N + 1, 3, 3)
        The covariance :func:`lfteach.dead_reckoning.dead_reckon` predicts (start: zero).
    wheel_speeds : ndarray, shape (2,)
        The true ``[omega_l, omega_r]``, rad/s.
    noise_std : float
        Standard deviation of each encoder reading, rad/s.
    """

    ts: np.ndarray
    truth: np.ndarray
    runs: np.ndarray
    mc_cov: np.ndarray
    Ps: np.ndarray
    wheel_speeds: np.ndarray
    noise_std: float


def _errors(runs: np.ndarray, truth: np.ndarray) -> np.ndarray:
    e = runs - truth[:, None, :]
    e[..., 2] = angle_diff(runs[..., 2], truth[:, None, 2])
    return e


def dead_reckoning_spread(
    noise_std: float = 0.05,
    duration: float = 60.0,
    *,
    speed: float = 0.5,
    turn_rate: float = 0.0,
    dt: float = 0.1,
    n_runs: int = 200,
    seed: int = 0,
    wheel_radius: float = 0.05,
    wheel_base: float = 0.30,
) -> Spread:
    """Dead-reckon ``n_runs`` noisy copies of one drive and predict their spread.

    The robot starts at the origin facing +x, certain of its pose, and drives at
    ``speed`` and ``turn_rate`` for ``duration``. Every step each run reads the
    wheel speeds with independent Gaussian noise of ``noise_std`` rad/s
    (:func:`lfteach.sensors.read_encoders`) and moves with Eq. (2).

    Parameters
    ----------
    noise_std : float, optional
        Encoder noise, rad/s (>= 0; the paper uses 0.05).
    duration : float, optional
        Length of the drive, s; rounded to a whole number of steps.
    speed, turn_rate : float, optional
        The true ``v`` (m/s) and ``omega`` (rad/s).
    dt : float, optional
        Step length, s (> 0).
    n_runs : int, optional
        Number of Monte Carlo runs, >= 2.
    seed : int, optional
        Seed of the ``numpy.random.default_rng`` that draws the noise.
    wheel_radius, wheel_base : float, optional
        ``r`` and ``b``, m.

    Returns
    -------
    Spread

    Examples
    --------
    >>> s = dead_reckoning_spread(noise_std=0.05, duration=60.0, n_runs=200, seed=0)
    >>> s.runs.shape, s.truth[-1].round(6)            # 600 steps of 0.1 s at 0.5 m/s
    ((601, 200, 3), array([30.,  0.,  0.]))
    >>> round(float(np.sqrt(s.Ps[-1, 1, 1])), 3)      # predicted sideways std after 60 s, m
    0.5
    """
    sigma = check_nonnegative("noise_std", noise_std)
    duration = check_positive("duration", duration)
    speed = check_finite("speed", speed)
    turn_rate = check_finite("turn_rate", turn_rate)
    dt = check_positive("dt", dt)
    n_runs = check_count("n_runs", n_runs, 2)
    seed = check_count("seed", seed, 0)
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"duration must be at least one step (dt = {dt}), got {duration}")
    if n * n_runs > MAX_SAMPLES:
        raise ValueError(f"duration / dt * n_runs must be at most {MAX_SAMPLES}, got {n * n_runs}")
    wheels = np.array(body_to_wheel(speed, turn_rate, wheel_radius, wheel_base))
    true_series = np.broadcast_to(wheels, (n, 2))
    rng = np.random.default_rng(seed)
    readings = read_encoders(np.broadcast_to(wheels, (n, n_runs, 2)), rng, noise_std=sigma)
    x0 = np.zeros(3)
    truth = integrate_encoders(x0, true_series, dt, wheel_radius, wheel_base)
    runs = integrate_encoders(x0, readings, dt, wheel_radius, wheel_base)
    e = _errors(runs, truth)
    e -= e.mean(axis=1, keepdims=True)
    mc_cov = np.einsum("kni,knj->kij", e, e) / (n_runs - 1)
    Ps = dead_reckon(x0, np.zeros((3, 3)), true_series, dt, wheel_radius, wheel_base, sigma).Ps
    return Spread(dt * np.arange(n + 1), truth, runs, mc_cov, Ps, wheels, sigma)


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_spread(spread: Spread, fig, *, shown: int = 30) -> None:
    """Notebook 02's figure on ``fig``: runs (left), their end points and two 3-sigma ellipses (right).

    Parameters
    ----------
    spread : Spread
        From :func:`dead_reckoning_spread`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    shown : int, optional
        How many of the runs the left panel draws.
    """
    from lfteach.plotting import covariance_ellipse

    ax_runs, ax_end = fig.subplots(1, 2)
    for run in spread.runs[:, :shown].transpose(1, 0, 2):
        ax_runs.plot(run[:, 0], run[:, 1], lw=0.7, alpha=0.6)
    ax_runs.plot(spread.truth[:, 0], spread.truth[:, 1], "k", lw=2, label="true path")
    ax_runs.set(xlabel="x [m]", ylabel="y [m] (stretched)",
                title=f"{min(shown, spread.runs.shape[1])} dead-reckoned runs")
    ax_runs.legend(loc="upper left", fontsize=8)
    end = spread.runs[-1, :, :2] - spread.truth[-1, :2]
    ax_end.plot(end[:, 0], end[:, 1], ".", ms=3, color="0.4", label=f"{len(end)} end points")
    covariance_ellipse(ax_end, [0, 0], spread.Ps[-1], edgecolor="C0", lw=2,
                       label="3σ, predicted (dead_reckon)")
    covariance_ellipse(ax_end, end.mean(axis=0), spread.mc_cov[-1], edgecolor="C3", lw=1.5, ls="--",
                       label="3σ, Monte Carlo")
    ax_end.autoscale_view()
    ax_end.set(xlabel="along-track error [m]", ylabel="sideways error [m]",
               title=f"after {spread.ts[-1]:.0f} s, σ = {spread.noise_std:g} rad/s")
    ax_end.legend(loc="upper left", fontsize=8)
