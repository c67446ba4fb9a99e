"""Computations behind notebook 03 (EKF prediction): covariance ellipses along a path, checked by Monte Carlo.

:func:`prediction_ellipses` runs the EKF prediction, Eqs. (3)-(4), for a robot
driving an arc at constant ``v`` and ``omega``, with additive process noise
``Q = q_scale * Q_unit`` per step, and alongside it a Monte Carlo experiment of
the same model: start poses drawn from ``N(x0, P0)``, each moved by Eq. (2) and
kicked by a draw from ``N(0, Q)`` every step. The predicted covariances should
match the sample covariances of the cloud while the heading uncertainty is small
enough for the linearisation to hold. :func:`draw_ellipses` draws the two side by
side with the belief's volume, ``log det P`` (the notebook's static figure and its widget's).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_covariance, check_finite, check_nonnegative, check_positive
from lfteach.angles import angle_diff, wrap_angle
from lfteach.ekf import predict
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step

__all__ = [
    "DEFAULT_P0",
    "DEFAULT_Q_UNIT",
    "MAX_SAMPLES",
    "PredictionEllipses",
    "draw_ellipses",
    "prediction_ellipses",
]

#: Start covariance of the lesson: 0.1 m in x and y, 2 degrees in heading.
DEFAULT_P0 = np.diag([0.1**2, 0.1**2, np.radians(2.0) ** 2])
#: Process noise per step for ``q_scale = 1``: 2 cm in x and y, 0.5 degree in heading.
DEFAULT_Q_UNIT = np.diag([0.02**2, 0.02**2, np.radians(0.5) ** 2])
#: Largest ``steps * runs`` one call simulates, so a slider stays responsive.
MAX_SAMPLES = 500_000


class PredictionEllipses(NamedTuple):
    """Predicted beliefs along an arc and the Monte Carlo cloud they describe, time-first.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s.
    xs : ndarray, shape (N + 1, 3)
        Predicted means, Eq. (3) (m, m, rad).
    Ps : ndarray, shape (N + 1, 3, 3)
        Predicted covariances, Eq. (4).
    samples : ndarray, shape (N + 1, M, 3)
        Monte Carlo poses.
    mc_cov : ndarray, shape (N + 1, 3, 3)
        Sample covariance of the Monte Carlo poses (heading differences wrapped).
    logdet : ndarray, shape (N + 1,)
        ``log det P`` of each predicted covariance.
    Q : ndarray, shape (3, 3)
        The process noise per step that was used.
    """

    ts: np.ndarray
    xs: np.ndarray
    Ps: np.ndarray
    samples: np.ndarray
    mc_cov: np.ndarray
    logdet: np.ndarray
    Q: np.ndarray


def _sqrt_psd(C: np.ndarray) -> np.ndarray:
    """A matrix ``L`` with ``L L^T = C`` for a symmetric PSD ``C`` (singular allowed)."""
    w, V = np.linalg.eigh(C)
    return V * np.sqrt(np.clip(w, 0.0, None))


def _sample_cov(samples: np.ndarray, centre: np.ndarray) -> np.ndarray:
    e = samples - centre[:, None, :]
    e[..., 2] = angle_diff(samples[..., 2], centre[:, None, 2])
    e -= e.mean(axis=1, keepdims=True)
    return np.einsum("kni,knj->kij", e, e) / (samples.shape[1] - 1)


def prediction_ellipses(
    q_scale: float = 1.0,
    turn_rate: float = 0.3,
    *,
    speed: float = 1.0,
    dt: float = 0.1,
    n_steps: int = 60,
    n_runs: int = 500,
    seed: int = 0,
    x0=(0.0, 0.0, 0.0),
    P0=None,
    Q_unit=None,
) -> PredictionEllipses:
    """Predict a belief along an arc with Eqs. (3)-(4), and simulate the same model many times.

    Parameters
    ----------
    q_scale : float, optional
        Multiplies ``Q_unit`` (>= 0; 0 means no process noise).
    turn_rate : float, optional
        ``omega`` of the drive, rad/s.
    speed : float, optional
        ``v`` of the drive, m/s.
    dt : float, optional
        Step length, s (> 0).
    n_steps : int, optional
        Number of prediction steps, >= 1.
    n_runs : int, optional
        Monte Carlo runs, >= 2.
    seed : int, optional
        Seed of the ``numpy.random.default_rng`` of the Monte Carlo runs.
    x0 : array_like, shape (3,), optional
        Start mean (m, m, rad).
    P0 : array_like, shape (3, 3), optional
        Start covariance (symmetric PSD); default :data:`DEFAULT_P0`.
    Q_unit : array_like, shape (3, 3), optional
        Process noise per step at ``q_scale = 1`` (symmetric PSD); default :data:`DEFAULT_Q_UNIT`.

    Returns
    -------
    PredictionEllipses

    Examples
    --------
    >>> pe = prediction_ellipses(q_scale=0.0, turn_rate=0.0, n_steps=10, n_runs=2)
    >>> pe.xs[-1].round(6)                        # 1 s straight ahead at 1 m/s
    array([1., 0., 0.])
    >>> # no process noise: the heading doubt turns into sideways doubt, 0.1^2 + (1 m * 2 deg)^2
    >>> round(float(pe.Ps[-1, 1, 1]), 6), round(float(0.1**2 + np.radians(2.0) ** 2), 6)
    (0.011218, 0.011218)
    >>> bool(np.allclose(pe.logdet, pe.logdet[0]))  # det F = 1: the volume is unchanged
    True
    """
    q_scale = check_nonnegative("q_scale", q_scale)
    turn_rate = check_finite("turn_rate", turn_rate)
    speed = check_finite("speed", speed)
    dt = check_positive("dt", dt)
    n_steps = check_count("n_steps", n_steps, 1)
    n_runs = check_count("n_runs", n_runs, 2)
    seed = check_count("seed", seed, 0)
    if n_steps * n_runs > MAX_SAMPLES:
        raise ValueError(f"n_steps * n_runs must be at most {MAX_SAMPLES}, got {n_steps * n_runs}")
    x0 = np.array(x0, dtype=float)
    if x0.shape != (3,) or not np.isfinite(x0).all():
        raise ValueError(f"x0 must be one finite pose of shape (3,), got {x0.tolist()!r}")
    P0 = DEFAULT_P0 if P0 is None else check_covariance("P0", P0, 3, positive_definite=False)
    if Q_unit is None:
        Q_unit = DEFAULT_Q_UNIT
    else:
        Q_unit = check_covariance("Q_unit", Q_unit, 3, positive_definite=False)
    Q = q_scale * np.asarray(Q_unit, dtype=float)
    u = np.array([speed, turn_rate])

    xs = np.empty((n_steps + 1, 3))
    Ps = np.empty((n_steps + 1, 3, 3))
    xs[0], Ps[0] = x0, P0
    for k in range(n_steps):
        xs[k + 1], Ps[k + 1] = predict(xs[k], Ps[k], unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))

    rng = np.random.default_rng(seed)
    L0, LQ = _sqrt_psd(np.asarray(P0, dtype=float)), _sqrt_psd(Q)
    samples = np.empty((n_steps + 1, n_runs, 3))
    samples[0] = x0 + rng.standard_normal((n_runs, 3)) @ L0.T
    samples[0, :, 2] = wrap_angle(samples[0, :, 2])
    for k in range(n_steps):
        s = unicycle_step(samples[k], u, dt) + rng.standard_normal((n_runs, 3)) @ LQ.T
        s[:, 2] = wrap_angle(s[:, 2])
        samples[k + 1] = s

    with np.errstate(divide="ignore"):       # a singular P (P0 = 0, Q = 0) has log det -inf
        logdet = np.linalg.slogdet(Ps)[1]
    return PredictionEllipses(dt * np.arange(n_steps + 1), xs, Ps, samples, _sample_cov(samples, xs),
                              logdet, Q)


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_ellipses(pe: PredictionEllipses, fig, every: int = 10) -> None:
    """Notebook 03's figure on ``fig``: predicted and Monte Carlo 3-sigma ellipses on the path (left),
    ``log det P`` against time (right).

    Parameters
    ----------
    pe : PredictionEllipses
        From :func:`prediction_ellipses`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    every : int, optional
        Draw the belief every ``every`` steps (10: every second at ``dt = 0.1`` s).
    """
    from lfteach.plotting import covariance_ellipse

    every = check_count("every", every, 1)
    ax_path, ax_det = fig.subplots(1, 2, width_ratios=(1.5, 1))
    ax_path.plot(pe.xs[:, 0], pe.xs[:, 1], color="0.3", lw=1)
    for k in range(0, len(pe.ts), every):
        ax_path.plot(pe.samples[k, :, 0], pe.samples[k, :, 1], ".", ms=1, color="C1", alpha=0.35)
        covariance_ellipse(ax_path, pe.xs[k], pe.Ps[k], edgecolor="C0", lw=1.5)
        covariance_ellipse(ax_path, pe.samples[k].mean(axis=0), pe.mc_cov[k], edgecolor="C3", lw=1, ls="--")
    ax_path.plot([], [], color="C0", label="3σ, predicted (Eq. 4)")
    ax_path.plot([], [], color="C3", ls="--", label="3σ, Monte Carlo")
    ax_path.plot([], [], ".", color="C1", label="Monte Carlo robots")
    ax_path.set_aspect("equal")
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title=f"belief every {every * (pe.ts[1] - pe.ts[0]):g} s")
    ax_path.legend(loc="upper left", fontsize=8)
    ax_det.plot(pe.ts, pe.logdet, color="C0")
    ax_det.axhline(pe.logdet[0], color="0.6", ls=":", lw=1, label="log det P₀")
    ax_det.set(xlabel="time [s]", ylabel="log det P (det P in m⁴ rad²)", title="volume of the belief")
    ax_det.legend(fontsize=8)
