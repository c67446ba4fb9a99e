"""Computations behind notebook 07 (low-pass filter, Eq. 22): smoothing against lag.

The exponential moving average of Eq. (22), ``x_f = alpha x + (1 - alpha) x_prev``,
trades noise for delay with a single number:

* on white noise of standard deviation ``sigma`` its output has the standard
  deviation ``sigma sqrt(alpha / (2 - alpha))`` (:func:`noise_gain`): the sum of
  the squared weights ``alpha (1 - alpha)^k`` of its impulse response;
* on a ramp (a robot driving at constant speed) it settles ``(1 - alpha) / alpha``
  samples behind (:func:`ramp_lag_steps`): the mean age of those same weights.

:func:`smoothing_vs_lag` measures both on a noisy position, :func:`curve_demo`
shows the filter on a noisy trajectory along a circle (the paper's zoom view),
and :func:`heading_demo` filters a turning robot's heading both naively and on
the circle. All are pure numpy; each draws its noise from
``np.random.default_rng(seed)``. :func:`draw_smoothing`, :func:`draw_curve` and
:func:`draw_heading` draw the notebook's figure of each on a matplotlib figure.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_positive
from lfteach.angles import angle_diff, wrap_angle
from lfteach.lowpass import lowpass_angle_filter, lowpass_filter

__all__ = [
    "CurveDemo",
    "HeadingDemo",
    "SmoothingDemo",
    "curve_demo",
    "draw_curve",
    "draw_heading",
    "draw_smoothing",
    "heading_demo",
    "noise_gain",
    "ramp_lag_steps",
    "smoothing_vs_lag",
]


def _alpha_array(alpha) -> np.ndarray:
    try:
        a = np.asarray(alpha, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a number or an array of numbers, got {alpha!r}") from None
    if not (np.isfinite(a) & (a > 0.0) & (a <= 1.0)).all():
        raise ValueError(f"alpha must be in (0, 1], got {a.tolist()!r}")
    return a


def _float_or_array(out: np.ndarray):
    return float(out) if out.ndim == 0 else out


def _steps(duration: float, dt: float) -> int:
    """Number of samples ``N`` in ``[0, duration]`` at spacing ``dt``, at least 2."""
    n = math.floor(duration / dt + 1e-9) + 1
    if n < 2:
        raise ValueError(f"duration must be at least one time step dt = {dt!r} s, got {duration!r}")
    return n


def _rng(seed) -> np.random.Generator:
    return np.random.default_rng(check_count("seed", seed, 0))


def noise_gain(alpha):
    """Ratio of output to input noise standard deviation of Eq. (22) on white noise.

    The filter's output is ``sum_k alpha (1 - alpha)^k x_(n-k)``; for independent
    samples of variance ``sigma^2`` its variance is ``sigma^2 alpha^2 sum_k (1 -
    alpha)^(2k) = sigma^2 alpha / (2 - alpha)``.

    Parameters
    ----------
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``.

    Returns
    -------
    float or ndarray, shape (...)
        ``sqrt(alpha / (2 - alpha))``, in ``(0, 1]`` (1 for ``alpha = 1``: no smoothing).

    Examples
    --------
    >>> noise_gain(1.0)
    1.0
    >>> round(noise_gain(0.1), 4)        # a tenth of the new sample: noise std x 0.23
    0.2294
    """
    a = _alpha_array(alpha)
    return _float_or_array(np.sqrt(a / (2.0 - a)))


def ramp_lag_steps(alpha):
    """How many samples the output of Eq. (22) trails a ramp once it has settled.

    For ``x_k = c k`` the filtered value settles at ``c (k - (1 - alpha) / alpha)``:
    the filter reports where the signal was ``(1 - alpha) / alpha`` samples ago
    (the mean age ``sum_k k alpha (1 - alpha)^k`` of its weights). Multiply by
    ``dt`` for seconds, and by the speed for metres behind.

    Parameters
    ----------
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``.

    Returns
    -------
    float or ndarray, shape (...)
        ``(1 - alpha) / alpha`` samples, >= 0.

    Examples
    --------
    >>> ramp_lag_steps(0.1), ramp_lag_steps(0.5), ramp_lag_steps(1.0)
    (9.0, 1.0, 0.0)
    """
    a = _alpha_array(alpha)
    return _float_or_array((1.0 - a) / a)


class SmoothingDemo(NamedTuple):
    """Result of :func:`smoothing_vs_lag`.

    Attributes
    ----------
    ts : ndarray, shape (N,)
        Sample times, s.
    truth : ndarray, shape (N,)
        True position along a line, m: standing still, then driving at constant speed.
    samples : ndarray, shape (N,)
        ``truth`` plus white noise, m (a jittery estimate).
    filtered : ndarray, shape (N,)
        ``samples`` through Eq. (22), started on the first sample, m.
    alpha : float
        The smoothing factor used.
    noise_std_out : float
        Measured standard deviation of the noise left in ``filtered`` (the filter
        applied to the noise alone) over the second half of the run, m.
    noise_std_theory : float
        ``noise_std * noise_gain(alpha)``, m.
    lag_steps : float
        Measured delay on the ramp at the last sample: ``(truth - filtered
        truth) / (speed dt)``, samples.
    lag_steps_theory : float
        ``ramp_lag_steps(alpha)``, samples.
    """

    ts: np.ndarray
    truth: np.ndarray
    samples: np.ndarray
    filtered: np.ndarray
    alpha: float
    noise_std_out: float
    noise_std_theory: float
    lag_steps: float
    lag_steps_theory: float


def smoothing_vs_lag(alpha: float = 0.2, *, noise_std: float = 0.3, speed: float = 1.0,
                     dt: float = 0.1, duration: float = 40.0, start: float = 5.0,
                     seed: int = 0) -> SmoothingDemo:
    """Filter a noisy position with Eq. (22) and measure the noise left and the lag.

    A robot stands still until ``start``, then drives along a line at ``speed``.
    Its position is observed every ``dt`` with white Gaussian noise of standard
    deviation ``noise_std`` and filtered with smoothing factor ``alpha``. The
    filter is linear, so the filtered samples are the filtered truth plus the
    filtered noise, and the two effects can be measured apart: the noise's
    standard deviation (over the second half of the run, when the filter has
    forgotten its start) and the lag behind the ramp at the end.

    Parameters
    ----------
    alpha : float, optional
        Smoothing factor in ``(0, 1]``.
    noise_std : float, optional
        Standard deviation of the position noise, m, >= 0.
    speed : float, optional
        Speed after ``start``, m/s, > 0.
    dt : float, optional
        Sampling interval, s, > 0.
    duration : float, optional
        Length of the run, s, > ``start``. The lag is measured at the end, so the
        ramp should last several ``1 / alpha`` samples.
    start : float, optional
        Time the robot starts driving, s, >= 0.
    seed : int, optional
        Seed of ``np.random.default_rng`` for the noise.

    Returns
    -------
    SmoothingDemo

    Raises
    ------
    ValueError
        Naming the first parameter out of range.

    Examples
    --------
    >>> demo = smoothing_vs_lag(0.2, seed=1)
    >>> demo.ts.shape, round(demo.lag_steps, 3), demo.lag_steps_theory
    ((401,), 4.0, 4.0)
    >>> demo.noise_std_out < 0.5 * 0.3           # the noise is more than halved
    True
    """
    a = float(_alpha_array(alpha))
    sigma = check_finite("noise_std", noise_std)
    if sigma < 0.0:
        raise ValueError(f"noise_std must be >= 0, got {sigma!r}")
    v = check_positive("speed", speed)
    dt = check_positive("dt", dt)
    T = check_positive("duration", duration)
    t0 = check_finite("start", start)
    if not 0.0 <= t0 < T:
        raise ValueError(f"start must be in [0, duration) = [0, {T!r}), got {t0!r}")
    n = _steps(T, dt)
    ts = np.arange(n) * dt
    truth = v * np.clip(ts - t0, 0.0, None)
    noise = sigma * _rng(seed).standard_normal(n)
    samples = truth + noise
    filtered = lowpass_filter(samples, a)
    clean = lowpass_filter(truth, a)
    left = (filtered - clean)[n // 2:]
    return SmoothingDemo(
        ts=ts,
        truth=truth,
        samples=samples,
        filtered=filtered,
        alpha=a,
        noise_std_out=float(np.std(left)),
        noise_std_theory=sigma * float(noise_gain(a)),
        lag_steps=float((truth[-1] - clean[-1]) / (v * dt)),
        lag_steps_theory=float(ramp_lag_steps(a)),
    )


class CurveDemo(NamedTuple):
    """Result of :func:`curve_demo`.

    Attributes
    ----------
    ts : ndarray, shape (N,)
        Sample times, s.
    truth : ndarray, shape (N, 2)
        True positions on the circle, m.
    noisy : ndarray, shape (N, 2)
        ``truth`` plus white noise on each axis, m (a jittery estimate).
    filtered : ndarray, shape (N, 2)
        ``noisy`` through Eq. (22), m.
    rms_noisy, rms_filtered : float
        Root-mean-square distance to the true position at the same time, over
        the second half of the run, m. The filtered one includes the lag.
    offtrack_noisy, offtrack_filtered : float
        Root-mean-square distance to the circle itself (``| |p - center| -
        radius |``) over the second half, m: how far off the track the points
        lie, whatever their timing. The lag hardly shows here.
    behind_m : float
        Mean distance, along the direction of travel, by which the filtered
        position trails the truth over the second half, m (about
        ``speed dt ramp_lag_steps(alpha)`` on a gentle curve).
    """

    ts: np.ndarray
    truth: np.ndarray
    noisy: np.ndarray
    filtered: np.ndarray
    rms_noisy: float
    rms_filtered: float
    offtrack_noisy: float
    offtrack_filtered: float
    behind_m: float


def curve_demo(alpha: float = 0.2, *, radius: float = 10.0, speed: float = 1.0, dt: float = 0.1,
               noise_std: float = 0.3, duration: float = 30.0, center=(25.0, 25.0),
               seed: int = 0) -> CurveDemo:
    """A noisy position estimate along a circle, smoothed by Eq. (22) on each axis.

    The robot drives counter-clockwise on a circle of ``radius`` round
    ``center``, starting at its lowest point heading +x. The noisy estimate is
    the truth plus independent Gaussian noise of ``noise_std`` on x and y (a
    stand-in for a jittery estimate); the filter runs on x and y separately, as
    :func:`lfteach.lowpass.lowpass_pose_step` does for a pose.

    Parameters
    ----------
    alpha : float, optional
        Smoothing factor in ``(0, 1]``.
    radius : float, optional
        Radius of the circle, m, > 0.
    speed : float, optional
        Speed along the circle, m/s, > 0.
    dt : float, optional
        Sampling interval, s, > 0.
    noise_std : float, optional
        Standard deviation of the noise on each axis, m, >= 0.
    duration : float, optional
        Length of the run, s, > 0.
    center : array_like, shape (2,), optional
        Centre of the circle, m.
    seed : int, optional
        Seed of ``np.random.default_rng`` for the noise.

    Returns
    -------
    CurveDemo

    Examples
    --------
    >>> demo = curve_demo(0.2, seed=1)
    >>> demo.truth.shape, demo.filtered.shape
    ((301, 2), (301, 2))
    >>> demo.offtrack_filtered < 0.5 * demo.offtrack_noisy     # on the map: smoother ...
    True
    >>> round(demo.behind_m, 1)                  # ... in time: 4 steps x 0.1 m behind
    0.4
    """
    a = float(_alpha_array(alpha))
    R = check_positive("radius", radius)
    v = check_positive("speed", speed)
    dt = check_positive("dt", dt)
    sigma = check_finite("noise_std", noise_std)
    if sigma < 0.0:
        raise ValueError(f"noise_std must be >= 0, got {sigma!r}")
    T = check_positive("duration", duration)
    c = np.asarray(center, dtype=float)
    if c.shape != (2,) or not np.isfinite(c).all():
        raise ValueError(f"center must be 2 finite numbers, got {center!r}")
    n = _steps(T, dt)
    ts = np.arange(n) * dt
    phi = -np.pi / 2 + v * ts / R
    truth = c + R * np.column_stack((np.cos(phi), np.sin(phi)))
    noisy = truth + sigma * _rng(seed).standard_normal((n, 2))
    filtered = lowpass_filter(noisy, a)
    half = slice(n // 2, None)
    err_noisy = np.hypot(*(noisy - truth)[half].T)
    err_filt = np.hypot(*(filtered - truth)[half].T)
    tangent = np.column_stack((-np.sin(phi), np.cos(phi)))[half]
    behind = ((truth - filtered)[half] * tangent).sum(axis=1)
    off_noisy = np.hypot(*(noisy - c)[half].T) - R
    off_filt = np.hypot(*(filtered - c)[half].T) - R
    return CurveDemo(
        ts=ts,
        truth=truth,
        noisy=noisy,
        filtered=filtered,
        rms_noisy=float(np.sqrt(np.mean(err_noisy**2))),
        rms_filtered=float(np.sqrt(np.mean(err_filt**2))),
        offtrack_noisy=float(np.sqrt(np.mean(off_noisy**2))),
        offtrack_filtered=float(np.sqrt(np.mean(off_filt**2))),
        behind_m=float(np.mean(behind)),
    )


class HeadingDemo(NamedTuple):
    """Result of :func:`heading_demo`.

    Attributes
    ----------
    ts : ndarray, shape (N,)
        Sample times, s.
    truth : ndarray, shape (N,)
        True heading in ``[-pi, pi)``, rad.
    samples : ndarray, shape (N,)
        Noisy heading, wrapped to ``[-pi, pi)``, rad.
    naive : ndarray, shape (N,)
        Eq. (22) applied to the numbers ``samples`` (wrong across ``+/-pi``), rad.
    circular : ndarray, shape (N,)
        Eq. (22) on the circle (:func:`lfteach.lowpass.lowpass_angle_filter`), rad.
    error_naive, error_circular : ndarray, shape (N,)
        ``angle_diff(filtered, truth)``, rad: the true angular error of each.
    """

    ts: np.ndarray
    truth: np.ndarray
    samples: np.ndarray
    naive: np.ndarray
    circular: np.ndarray
    error_naive: np.ndarray
    error_circular: np.ndarray


def heading_demo(alpha: float = 0.2, *, turn_rate: float = 0.5, dt: float = 0.1,
                 noise_std: float = 0.05, duration: float = 30.0, initial: float = 0.0,
                 seed: int = 0) -> HeadingDemo:
    """A turning robot's noisy heading, filtered as a number and on the circle.

    The heading starts at ``initial`` and grows at ``turn_rate``; every time it
    passes ``pi`` the wrapped number jumps to ``-pi``. The naive filter averages
    the numbers and swings the long way round (through 0) after each jump; the
    circular filter moves by the wrapped difference and stays on the heading.

    Parameters
    ----------
    alpha : float, optional
        Smoothing factor in ``(0, 1]``.
    turn_rate : float, optional
        Turn rate, rad/s, finite (the default crosses ``+/-pi`` twice in 30 s).
    dt : float, optional
        Sampling interval, s, > 0.
    noise_std : float, optional
        Standard deviation of the heading noise, rad, >= 0.
    duration : float, optional
        Length of the run, s, > 0.
    initial : float, optional
        Heading at ``t = 0``, rad.
    seed : int, optional
        Seed of ``np.random.default_rng`` for the noise.

    Returns
    -------
    HeadingDemo

    Examples
    --------
    >>> demo = heading_demo(0.2, seed=1)
    >>> bool(np.abs(demo.error_naive).max() > 3.0)       # pointing the other way
    True
    >>> bool(np.abs(demo.error_circular).max() < 0.4)   # noise and lag only
    True
    """
    a = float(_alpha_array(alpha))
    w = check_finite("turn_rate", turn_rate)
    dt = check_positive("dt", dt)
    sigma = check_finite("noise_std", noise_std)
    if sigma < 0.0:
        raise ValueError(f"noise_std must be >= 0, got {sigma!r}")
    T = check_positive("duration", duration)
    th0 = check_finite("initial", initial)
    n = _steps(T, dt)
    ts = np.arange(n) * dt
    unwrapped = th0 + w * ts
    truth = wrap_angle(unwrapped)
    samples = wrap_angle(unwrapped + sigma * _rng(seed).standard_normal(n))
    naive = lowpass_filter(samples, a)
    circular = lowpass_angle_filter(samples, a)
    return HeadingDemo(
        ts=ts,
        truth=truth,
        samples=samples,
        naive=naive,
        circular=circular,
        error_naive=angle_diff(naive, truth),
        error_circular=angle_diff(circular, truth),
    )


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_smoothing(demo: SmoothingDemo, fig) -> None:
    """Notebook 07's smoothing figure on ``fig``: the run (left), noise and lag against ``alpha`` (right).

    Parameters
    ----------
    demo : SmoothingDemo
        From :func:`smoothing_vs_lag` (its default drive: still for 5 s, then 1 m/s).
    fig : matplotlib.figure.Figure
        An empty figure; two axes and a twin are added to it.
    """
    ax_t, ax_a = fig.subplots(1, 2, width_ratios=(1.4, 1))
    ax_t.plot(demo.ts, demo.samples, ".", ms=3, color="0.6", label="noisy estimate")
    ax_t.plot(demo.ts, demo.truth, color="k", lw=1.5, label="truth")
    ax_t.plot(demo.ts, demo.filtered, ":", color="C0", lw=2.5, label="filtered, Eq. (22)")
    ax_t.set(xlim=(2, 14), ylim=(-1.0, 9.5), xlabel="time [s]", ylabel="position [m]",
             title=f"α = {demo.alpha:.2f}: noise {demo.noise_std_out:.3f} m, lag {demo.lag_steps:.1f} steps")
    ax_t.legend(fontsize=8, loc="upper left")
    alphas = np.linspace(0.02, 1.0, 200)
    ax_a.plot(alphas, noise_gain(alphas), color="C1", label="noise left √(α/(2−α))")
    noise_in = demo.noise_std_theory / noise_gain(demo.alpha)
    if noise_in > 0:
        ax_a.plot(demo.alpha, demo.noise_std_out / noise_in, "o", color="C1")
    ax_a.set(xlabel="α (no unit)", ylabel="noise std out / in (no unit)", ylim=(0, 1.05))
    ax_lag = ax_a.twinx()
    ax_lag.plot(alphas, ramp_lag_steps(alphas), color="C2", label="lag (1−α)/α")
    ax_lag.plot(demo.alpha, demo.lag_steps, "s", color="C2")
    ax_lag.set(ylabel="lag [steps]", ylim=(0, 20))
    ax_a.legend(handles=ax_a.lines[:1] + ax_lag.lines[:1], fontsize=8, loc="upper center")
    ax_a.set_title("the price of smoothing")


def draw_curve(curve: CurveDemo, fig, *, zoom=(31.0, 37.0, 27.0, 33.0), alpha: float | None = None) -> None:
    """Notebook 07's zoom view on ``fig``: the whole run with the zoom box (left), the zoom (right).

    The course's line styles: truth solid, estimate dashed, filtered estimate dotted.

    Parameters
    ----------
    curve : CurveDemo
        From :func:`curve_demo`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    zoom : (float, float, float, float), optional
        ``(x0, x1, y0, y1)`` of the zoomed part, m.
    alpha : float, optional
        The smoothing factor of ``curve``, for the legend.
    """
    from matplotlib.patches import Rectangle

    x0, x1, y0, y1 = (check_finite("zoom", z) for z in zoom)
    label = "filtered" if alpha is None else f"filtered, α = {alpha:g}"
    ax_map, ax_zoom = fig.subplots(1, 2)
    for ax in (ax_map, ax_zoom):
        ax.plot(*curve.noisy.T, "--", color="C0", lw=0.8, alpha=0.7, label="estimate (noisy)")
        ax.plot(*curve.truth.T, color="k", lw=1.5, label="truth")
        ax.plot(*curve.filtered.T, ":", color="C3", lw=2.5, label=label)
        ax.set_aspect("equal")
        ax.set(xlabel="x [m]", ylabel="y [m]")
    ax_map.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1))
    ax_map.set_title("the run")
    ax_map.legend(fontsize=8, loc="lower left")
    ax_zoom.set(xlim=(x0, x1), ylim=(y0, y1), title="zoom: smoother, and a little behind")


def _cut_at_wrap(theta: np.ndarray) -> np.ndarray:
    """A copy with NaN where the wrapped angle jumps by more than pi: a line plot skips the jump."""
    out = np.array(theta, dtype=float)
    out[1:][np.abs(np.diff(out)) > np.pi] = np.nan
    return out


def draw_heading(head: HeadingDemo, fig) -> None:
    """Notebook 07's heading figure on ``fig``: both filtered headings (top), their true errors (bottom).

    Parameters
    ----------
    head : HeadingDemo
        From :func:`heading_demo`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes sharing the time axis are added to it.
    """
    ax_h, ax_e = fig.subplots(2, 1, sharex=True)
    ax_h.plot(head.ts, head.samples, ".", ms=2, color="0.6", label="noisy heading")
    ax_h.plot(head.ts, head.naive, color="C3", lw=1.5, label="Eq. (22) on the numbers")
    ax_h.plot(head.ts, _cut_at_wrap(head.circular), ":", color="C0", lw=2.5, label="Eq. (22) on the circle")
    ax_h.set(ylabel="θ [rad]", yticks=[-np.pi, 0, np.pi], yticklabels=["−π", "0", "π"])
    ax_h.legend(fontsize=8, loc="lower right")
    ax_e.plot(head.ts, head.error_naive, color="C3")
    ax_e.plot(head.ts, head.error_circular, ":", color="C0", lw=2.5)
    ax_e.set(xlabel="time [s]", ylabel="angular error [rad]")
