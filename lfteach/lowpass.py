"""First-order low-pass filter, Eq. (22) of the paper, on the line and on the circle.

The paper smooths its state estimates with an exponential moving average,

    x_f = alpha x + (1 - alpha) x_prev                       (Eq. 22)

where ``x_prev`` is the previous *filtered* value. It is the discrete version of
an RC low-pass filter: for a time constant ``RC = 1 / (2 pi f_c)`` sampled every
``dt`` seconds, ``alpha = dt / (RC + dt)`` (:func:`lowpass_alpha`). As a linear
filter it is ``scipy.signal.lfilter([alpha], [1, alpha - 1], xs)``: one pole at
``1 - alpha``, unit gain at zero frequency, and a step response that closes the
fraction ``1 - (1 - alpha)**k`` of the gap after ``k`` samples.

``alpha`` lies in ``(0, 1]``: ``alpha = 1`` passes the input through unchanged,
and a small ``alpha`` smooths hard but lags. ``alpha = 0`` would ignore the input
forever, so it is rejected.

A heading cannot be filtered as a plain number, because the number jumps by
``2 pi`` where the angle crosses ``+/-pi`` while the robot barely turns.
:func:`lowpass_angle_step` filters the *wrapped difference* instead (the same
update, written as ``x_prev + alpha (x - x_prev)`` with the difference taken on
the circle), and :func:`lowpass_pose_step` combines both for a pose
``[x, y, theta]``.

Missing data: NaN in, NaN out. A NaN sample gives a NaN output, and since the
filter has memory, every later output of a series is NaN too (an infinite sample
likewise leaves the output non-finite). The filter never invents a value for a
missing sample and never raises on one; decide upstream what to do with a gap
(the EKF, for instance, predicts through it and stays finite).
"""

from __future__ import annotations

import math

import numpy as np

from lfteach._validate import check_finite, check_positive, check_vector
from lfteach.angles import angle_diff, wrap_angle

__all__ = [
    "lowpass_alpha",
    "lowpass_angle_filter",
    "lowpass_angle_step",
    "lowpass_filter",
    "lowpass_pose_step",
    "lowpass_step",
]


def _check_alpha(alpha):
    """``alpha`` as a float (scalar input) or a float array, every entry in (0, 1]."""
    if np.ndim(alpha) == 0:
        a = check_finite("alpha", alpha)
        if not 0.0 < a <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {a!r}")
        return a
    try:
        arr = np.asarray(alpha, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be an array of numbers, got {alpha!r}") from None
    if not (np.isfinite(arr) & (arr > 0.0) & (arr <= 1.0)).all():
        raise ValueError(f"alpha must be in (0, 1] everywhere, got {arr.tolist()!r}")
    return arr


def _as_array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None


def _scalar_or_array(out: np.ndarray):
    out = np.asarray(out)
    if out.ndim == 0:
        return float(out)
    return out


def _check_series(name: str, value) -> np.ndarray:
    xs = _as_array(name, value)
    if xs.ndim == 0:
        raise ValueError(f"{name} must be a time series of shape (N, ...), got a scalar")
    return xs


def _line_step(x_prev, x, alpha):
    # Eq. (22). Callers keep numpy quiet about inf samples (inf - inf): the non-finite value
    # shows in the output
    return alpha * x + (1.0 - alpha) * x_prev


def _angle_step(theta_prev, theta, alpha):
    # Eq. (22) as x_prev + alpha (x - x_prev), the difference taken the short way round
    return wrap_angle(theta_prev + alpha * angle_diff(theta, theta_prev))


def lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Smoothing factor ``alpha`` of Eq. (22) for a cutoff frequency and a time step.

    Implements Eq. (22): its smoothing factor, ``alpha = dt / (RC + dt)``, ``RC = 1/(2 pi f_c)``.

    This is the backward-Euler discretisation of an RC low-pass filter. Its
    magnitude response at ``f_c`` is close to ``1/sqrt(2)`` (-3 dB) when the
    cutoff is far below the sampling rate (``f_c << 1/dt``); near the Nyquist
    frequency ``1/(2 dt)`` the discrete filter no longer matches the RC circuit.

    Parameters
    ----------
    cutoff_hz : float
        Cutoff frequency ``f_c`` in Hz, > 0.
    dt : float
        Sampling interval in seconds, > 0.

    Returns
    -------
    float
        ``alpha`` in ``(0, 1)``.

    Examples
    --------
    >>> round(lowpass_alpha(1.0, 0.1), 6)     # 1 Hz cutoff at 10 Hz sampling
    0.385870
    >>> lowpass_alpha(1.0, 0.1) < lowpass_alpha(2.0, 0.1)   # higher cutoff, less smoothing
    True
    """
    f_c = check_positive("cutoff_hz", cutoff_hz)
    dt = check_positive("dt", dt)
    RC = 1.0 / (2.0 * math.pi * f_c)
    return dt / (RC + dt)


def lowpass_step(previous, x, alpha):
    """One step of the low-pass filter, Eq. (22).

    Implements Eq. (22): ``x_f = alpha x + (1 - alpha) x_prev``.

    Parameters
    ----------
    previous : float or array_like, shape (...)
        The previous filtered value ``x_prev`` (same units as ``x``).
    x : float or array_like, shape (...)
        The new raw sample; broadcasts against ``previous``.
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``, e.g. from :func:`lowpass_alpha`; an array
        gives each component its own factor.

    Returns
    -------
    float or ndarray, shape (...)
        The new filtered value; a Python ``float`` for scalar input. NaN where
        ``x`` or ``previous`` is NaN (a missing sample is not hidden).

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1]``.

    Examples
    --------
    >>> lowpass_step(0.0, 1.0, 0.25)
    0.25
    >>> lowpass_step([0.0, 10.0], [1.0, 20.0], 0.5)
    array([ 0.5, 15. ])
    """
    alpha = _check_alpha(alpha)
    x = _as_array("x", x)
    x_prev = _as_array("previous", previous)
    with np.errstate(invalid="ignore"):
        return _scalar_or_array(_line_step(x_prev, x, alpha))


def lowpass_filter(xs, alpha, initial=None) -> np.ndarray:
    """Filter a time series with Eq. (22), one sample after the other.

    Implements Eq. (22) over a series: ``x_f[k] = alpha xs[k] + (1 - alpha) x_f[k-1]``.

    Two start conventions:

    * ``initial=None`` starts on the first sample, ``x_f[0] = xs[0]`` (no
      start-up transient from an arbitrary zero);
    * ``initial=c`` treats ``c`` as the filtered value *before* the first
      sample, so ``x_f[0] = alpha xs[0] + (1 - alpha) c``. With ``c = 0`` this is
      exactly ``scipy.signal.lfilter([alpha], [1, alpha - 1], xs, axis=0)``.

    Parameters
    ----------
    xs : array_like, shape (N, ...)
        Samples, time first (``N`` may be 0).
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``; broadcasts against one sample ``xs[k]``.
    initial : float or array_like, shape (...), optional
        Filtered value before the first sample (see above).

    Returns
    -------
    ndarray, shape (N, ...)
        The filtered series. A NaN sample makes that output and every later one
        NaN (the filter remembers it); nothing is skipped or interpolated.

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1]`` or ``xs`` is a scalar.

    Examples
    --------
    >>> lowpass_filter([1.0, 1.0, 1.0], 0.5, initial=0.0)     # a unit step from rest
    array([0.5  , 0.75 , 0.875])
    >>> lowpass_filter([2.0, 4.0, 4.0], 0.5)                  # start on the first sample
    array([2. , 3. , 3.5])
    """
    alpha = _check_alpha(alpha)
    xs = _check_series("xs", xs)
    sample_shape = np.broadcast_shapes(xs.shape[1:], np.shape(alpha))
    x_f = np.empty((xs.shape[0], *sample_shape))
    if xs.shape[0] == 0:
        return x_f
    with np.errstate(invalid="ignore"):
        x_f[0] = xs[0] if initial is None else _line_step(_as_array("initial", initial), xs[0], alpha)
        for k in range(1, xs.shape[0]):
            x_f[k] = _line_step(x_f[k - 1], xs[k], alpha)
    return x_f


def lowpass_angle_step(previous, theta, alpha):
    """One step of Eq. (22) for an angle, taken on the circle.

    Implements Eq. (22) on the circle: ``wrap(theta_prev + alpha wrap(theta - theta_prev))``.

    Why not filter the number itself? A robot heading west wobbles between
    ``+3.1`` and ``-3.1`` rad: two directions only 0.08 rad apart. Eq. (22) on the
    raw numbers with ``alpha = 0.5`` averages them to ``0.0`` rad, which points
    *east*, and every crossing of ``+/-pi`` sends the filtered heading on a
    ``2 pi`` detour through zero. On the line, ``alpha x + (1 - alpha) x_prev``
    equals ``x_prev + alpha (x - x_prev)``; on the circle the difference
    ``x - x_prev`` must be the short way round (:func:`lfteach.angles.angle_diff`),
    and the result is wrapped back to ``[-pi, pi)``.

    Parameters
    ----------
    previous : float or array_like, shape (...)
        Previous filtered angle in radians.
    theta : float or array_like, shape (...)
        New raw angle in radians, any range; broadcasts against ``previous``.
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``.

    Returns
    -------
    float or ndarray, shape (...)
        Filtered angle in ``[-pi, pi)``; a Python ``float`` for scalar input. NaN
        where an input is NaN or infinite.

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1]``.

    Examples
    --------
    >>> round(lowpass_angle_step(3.0, -3.1, 0.5), 4)   # both point west: so does the result
    3.0916
    >>> round(lowpass_step(3.0, -3.1, 0.5), 4)         # the raw numbers average to east
    -0.05
    """
    alpha = _check_alpha(alpha)
    theta_prev = _as_array("previous", previous)
    theta = _as_array("theta", theta)
    return _angle_step(theta_prev, theta, alpha)


def lowpass_angle_filter(thetas, alpha, initial=None) -> np.ndarray:
    """Filter a series of angles with Eq. (22) on the circle (see :func:`lowpass_angle_step`).

    Implements Eq. (22) on the circle, over a series of angles.

    The start conventions are those of :func:`lowpass_filter`: ``initial=None``
    starts on the (wrapped) first sample, a given ``initial`` is the filtered
    angle before the first sample. As long as consecutive samples move by less
    than ``pi``, the result equals the linear filter run on the unwrapped angles
    (``numpy.unwrap``), wrapped afterwards.

    Parameters
    ----------
    thetas : array_like, shape (N, ...)
        Angles in radians, time first.
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``; broadcasts against one sample.
    initial : float or array_like, shape (...), optional
        Filtered angle before the first sample, in radians.

    Returns
    -------
    ndarray, shape (N, ...)
        Filtered angles in ``[-pi, pi)``; NaN from the first NaN sample on.

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1]`` or ``thetas`` is a scalar.

    Examples
    --------
    >>> lowpass_angle_filter([3.0, -2.9, -2.9], 0.5).round(4)   # across +/-pi, no detour
    array([ 3.    , -3.0916, -2.9958])
    """
    alpha = _check_alpha(alpha)
    thetas = _check_series("thetas", thetas)
    sample_shape = np.broadcast_shapes(thetas.shape[1:], np.shape(alpha))
    theta_f = np.empty((thetas.shape[0], *sample_shape))
    if thetas.shape[0] == 0:
        return theta_f
    if initial is None:
        theta_f[0] = wrap_angle(thetas[0])
    else:
        theta_f[0] = _angle_step(_as_array("initial", initial), thetas[0], alpha)
    for k in range(1, thetas.shape[0]):
        theta_f[k] = _angle_step(theta_f[k - 1], thetas[k], alpha)
    return theta_f


def lowpass_pose_step(previous_pose, pose, alpha) -> np.ndarray:
    """One step of Eq. (22) for a pose ``[x, y, theta]``: linear on x, y, circular on theta.

    Implements Eq. (22) for a pose: linear on the position, on the circle for the heading.

    Parameters
    ----------
    previous_pose : array_like, shape (..., 3)
        Previous filtered pose (m, m, rad).
    pose : array_like, shape (..., 3)
        New raw pose, e.g. an EKF estimate (m, m, rad); batch axes broadcast
        against ``previous_pose``.
    alpha : float or array_like, shape (...)
        Smoothing factor in ``(0, 1]``, one per pose of the batch (or one for all).

    Returns
    -------
    ndarray, shape (..., 3)
        Filtered pose, theta in ``[-pi, pi)``. NaN entries propagate.

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1]`` or a pose does not have 3 entries on its
        last axis.

    Examples
    --------
    >>> lowpass_pose_step([0.0, 0.0, 3.0], [1.0, 2.0, -2.9], 0.5).round(4)
    array([ 0.5   ,  1.    , -3.0916])
    """
    alpha = _check_alpha(alpha)
    prev = check_vector("previous_pose", previous_pose, 3, finite=False)
    pose = check_vector("pose", pose, 3, finite=False)
    a = np.asarray(alpha, dtype=float)
    out = np.empty((*np.broadcast_shapes(prev.shape[:-1], pose.shape[:-1], a.shape), 3))
    with np.errstate(invalid="ignore"):
        out[..., :2] = _line_step(prev[..., :2], pose[..., :2], a[..., np.newaxis])
    out[..., 2] = _angle_step(prev[..., 2], pose[..., 2], a)
    return out
