"""Checks for the exercises of notebook 07 (low-pass filter, Eq. 22).

Each check runs the learner's answer against the library (:mod:`lfteach.lowpass`)
and returns a :class:`lfteach.exercises.Feedback`; it names the usual mistakes
(the weights swapped, the difference taken the long way round the circle, the
``2 pi`` forgotten in the cutoff) instead of only saying "wrong".

* :func:`check_lowpass_step` (warm-up): one step of Eq. (22), floats and arrays;
* :func:`check_angle_step` (warm-up): the step on the circle, in ``[-pi, pi)``;
* :func:`check_alpha_for_cutoff` (warm-up): ``alpha`` for a cutoff frequency;
* :func:`check_sine_delay` (transfer): ``delay(alpha, f, dt)``, how late a sine
  comes out (the filter's phase, where the notebook measured only its gain);
* :func:`check_compass_filter` (transfer): Eq. (22) on compass headings in
  degrees on ``[0, 360)``: the circle of the notebook in other units.

Examples
--------
>>> from lfteach.lowpass import lowpass_step
>>> check_lowpass_step(lowpass_step).status
'correct'
>>> def swapped(previous, x, alpha):
...     return alpha * previous + (1 - alpha) * x
>>> print(check_lowpass_step(swapped).message)     # doctest: +ELLIPSIS
for (0, 1, 0.25) expected 0.25, got 0.75.
The weights are swapped: ...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach.angles import angle_diff, wrap_angle
from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    check_value,
    diagnose_by_variants,
    incorrect,
)
from lfteach.lowpass import lowpass_alpha, lowpass_angle_step, lowpass_step
from lfteach.progress import exercise

__all__ = [
    "check_alpha_for_cutoff",
    "check_angle_step",
    "check_compass_filter",
    "check_lowpass_step",
    "check_sine_delay",
    "compass_filter",
    "sine_delay",
]


def _close(a, b) -> bool:
    try:
        return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                                rtol=1e-9, atol=1e-9))
    except (TypeError, ValueError):
        return False


def _or_else(diagnose, hint: str):
    """``diagnose``, or ``hint`` when it names no known mistake (the case, expected and got come first)."""

    def with_hint(got, expected, args):
        return diagnose(got, expected, args) or hint

    return with_hint


# Cases that tell the usual mistakes apart: alpha != 0.5 first (a swap shows), then
# arrays, a per-component alpha and alpha = 1 (pass-through).
_STEP_CASES = [
    (0.0, 1.0, 0.25),
    (2.0, -1.0, 0.8),
    (np.array([0.0, 10.0]), np.array([1.0, 20.0]), 0.5),
    (np.array([1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0]), np.array([0.1, 0.5, 1.0])),
    (5.0, 7.0, 1.0),
]


def _diagnose_step(got, expected, args):
    previous, x, alpha = (np.asarray(a, dtype=float) for a in args)
    if _close(got, alpha * previous + (1 - alpha) * x):
        return ("The weights are swapped: alpha multiplies the NEW sample x, and (1 - alpha) the "
                "previous filtered value. A small alpha should trust the past.")
    if _close(got, alpha * x):
        return "The (1 - alpha) * previous term is missing: the filter remembers its last output."
    if _close(got, (1 - alpha) * previous):
        return "The alpha * x term is missing: the new sample must enter the output."
    if _close(got, alpha * x + (1 - alpha) * np.asarray(x)):
        return "Use the previous *filtered* value in the second term, not the new sample again."
    return None


@exercise("07", 1)
def check_lowpass_step(fn) -> Feedback:
    """Check ``fn(previous, x, alpha)``: one step of Eq. (22), for floats and arrays.

    Parameters
    ----------
    fn : callable
        The learner's ``my_lowpass_step(previous, x, alpha)``.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.lowpass.lowpass_step` on scalars, arrays, an
        ``alpha`` per component and ``alpha = 1``.
    """
    return check_function(
        fn, lowpass_step, _STEP_CASES, name="one low-pass step", diagnose=_diagnose_step,
        what=f"matches lowpass_step on all {len(_STEP_CASES)} cases (floats, arrays, an alpha "
             "per component, alpha = 1).",
    )


# Crossings of +/-pi in both directions, one that must be wrapped after the step,
# a case far from the cut, and arrays.
_ANGLE_CASES = [
    (3.0, -3.1, 0.5),
    (-3.0, 3.0, 0.25),
    (3.1, -3.1, 0.9),
    (0.1, 0.3, 0.5),
    (np.array([3.0, -0.5]), np.array([-3.0, -0.2]), 0.2),
]


def _diagnose_angle(got, expected, args):
    previous, theta, alpha = (np.asarray(a, dtype=float) for a in args)
    g = np.asarray(got, dtype=float)
    if _close(g, alpha * theta + (1 - alpha) * previous):
        return ("This is Eq. (22) on the plain numbers: across +/-pi it averages two headings that "
                "point the same way into one that points the other way. Move previous by alpha "
                "times the *wrapped* difference: angle_diff(theta, previous).")
    if _close(wrap_angle(g), expected):
        return ("Right angle, wrong range: the result must lie in [-pi, pi). Wrap it with "
                "wrap_angle(...) after the step.")
    if _close(g, wrap_angle(theta + alpha * (previous - theta))) or _close(
        g, wrap_angle(previous + (1 - alpha) * (theta - previous))
    ):
        return "alpha and (1 - alpha) are swapped: alpha weights the new angle theta."
    if _close(g, wrap_angle(previous - alpha * wrap_angle(theta - previous))):
        return "The step goes the wrong way: add alpha * angle_diff(theta, previous) to previous."
    return None


@exercise("07", 2)
def check_angle_step(fn) -> Feedback:
    """Check ``fn(previous, theta, alpha)``: one step of Eq. (22) on the circle.

    Parameters
    ----------
    fn : callable
        The learner's ``my_angle_step(previous, theta, alpha)``, angles in radians.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.lowpass.lowpass_angle_step` across ``+/-pi``
        both ways, away from it, and on arrays; the result must be in ``[-pi, pi)``.
    """
    return check_function(
        fn, lowpass_angle_step, _ANGLE_CASES, name="low-pass step on the circle",
        diagnose=_diagnose_angle,
        what=f"matches lowpass_angle_step on all {len(_ANGLE_CASES)} cases, across +/-pi both ways.",
    )


@exercise("07", 3)
def check_alpha_for_cutoff(value, cutoff_hz: float = 0.5, dt: float = 0.1) -> Feedback:
    """Check a value of ``alpha`` for a cutoff frequency ``cutoff_hz`` at step ``dt``.

    The expected answer is :func:`lfteach.lowpass.lowpass_alpha`, ``dt / (RC + dt)``
    with ``RC = 1 / (2 pi f_c)``; three common slips are named.

    Parameters
    ----------
    value : float or None
        The learner's alpha (``None``: not attempted).
    cutoff_hz : float, optional
        Cutoff frequency of the exercise, Hz.
    dt : float, optional
        Sampling interval of the exercise, s.

    Returns
    -------
    Feedback
        Correct within 0.2 % (a rounded answer such as 0.239 passes).
    """
    name = f"alpha for a {cutoff_hz:g} Hz cutoff at dt = {dt:g} s"
    expected = lowpass_alpha(cutoff_hz, dt)
    if not attempted(value):
        return check_value(value, expected, name=name)
    RC = 1.0 / (2.0 * math.pi * cutoff_hz)
    slips = [
        (dt / (1.0 / cutoff_hz + dt),
         "You used RC = 1 / f_c: the time constant of a cutoff f_c is RC = 1 / (2 pi f_c)."),
        (RC / (RC + dt),
         "That is 1 - alpha: alpha = dt / (RC + dt) is the weight of the new sample, small for a "
         "low cutoff."),
        (dt / RC,
         f"That is dt / RC, the approximation for dt << RC; here it is "
         f"{100 * (dt / RC / expected - 1):.0f} % too large. Use the exact alpha = dt / (RC + dt)."),
    ]
    try:
        v = float(value)
    except (TypeError, ValueError):
        return check_value(value, expected, name=name)
    for wrong, hint in slips:
        if math.isclose(v, wrong, rel_tol=2e-3) and not math.isclose(v, expected, rel_tol=2e-3):
            return incorrect(name, f"expected {expected:.6g}, got {v:.6g}.\n{hint}")
    return check_value(
        v, expected, name=name, rtol=2e-3,
        hint="alpha = dt / (RC + dt) with RC = 1 / (2 pi f_c), the time constant in seconds.",
        what=f"alpha = {v:.4g}: the filter keeps frequencies below {cutoff_hz:g} Hz.",
    )


# ------------------------------------------------------------------ Exercise 4: the delay of a sine


def sine_delay(alpha, f, dt):
    """How many seconds Eq. (22) delays a sine of frequency ``f``, in steady state.

    Eq. (22) is ``H(z) = alpha / (1 - (1 - alpha) z^-1)``; at ``z = exp(j w)``,
    ``w = 2 pi f dt`` (radians per sample), its phase is
    ``-atan2((1 - alpha) sin w, 1 - (1 - alpha) cos w)``, and a phase lag
    ``phi`` at ``f`` Hz is a delay of ``phi / (2 pi f)`` seconds. For slow
    signals it tends to the ramp lag ``(1 - alpha) / alpha`` samples.

    Parameters
    ----------
    alpha : float
        Smoothing factor in ``(0, 1]``.
    f : float
        Frequency of the sine, Hz, > 0 (below the Nyquist frequency ``1 / (2 dt)``).
    dt : float
        Sampling interval, s, > 0.

    Returns
    -------
    float
        The delay in seconds, >= 0.

    Examples
    --------
    >>> round(sine_delay(0.2, 0.5, 0.1), 4)          # a 0.5 Hz weave: 0.26 s late
    0.2553
    >>> round(sine_delay(0.2, 1e-4, 0.1), 4)         # slow: the ramp lag, 4 samples
    0.4
    """
    w = 2.0 * math.pi * f * dt
    return math.atan2((1.0 - alpha) * math.sin(w), 1.0 - (1.0 - alpha) * math.cos(w)) / (2.0 * math.pi * f)


def _rc_delay(alpha, f, dt):
    """The delay of the RC circuit Eq. (22) imitates, ``atan(2 pi f RC) / (2 pi f)``."""
    rc = dt * (1.0 - alpha) / alpha
    return math.atan(2.0 * math.pi * f * rc) / (2.0 * math.pi * f)


def _delay_no_fs(alpha, f, dt):
    """``freqz`` called without ``fs``: ``f`` read as radians per sample."""
    return math.atan2((1.0 - alpha) * math.sin(f), 1.0 - (1.0 - alpha) * math.cos(f)) / (2.0 * math.pi * f)


def _phase(alpha, f, dt):
    return sine_delay(alpha, f, dt) * 2.0 * math.pi * f


# alpha != 0.5 with a fast sine first (the ramp lag and the RC delay are far off), then
# other step sizes and a nearly transparent filter.
_DELAY_CASES = [
    (0.2, 0.5, 0.1),
    (0.5, 1.25, 0.1),
    (0.1, 0.2, 0.05),
    (0.8, 2.0, 0.1),
]

_DELAY_MISTAKES = [
    (lambda a, f, dt: sine_delay(a, f, dt) * 180.0 / math.pi,
     "Degrees instead of radians: this is the phase in degrees divided by 2 pi f. np.angle "
     "returns radians unless you ask for deg=True; keep radians, then divide by 2 pi f."),
    (lambda a, f, dt: sine_delay(a, f, dt) * 2.0 * math.pi,
     "You divided the phase by f: a phase in radians turns into seconds through the angular "
     "frequency, delay = -phase / (2 pi f)."),
    (lambda a, f, dt: _phase(a, f, dt),
     "That is the phase lag in radians, not a time: divide it by 2 pi f to get seconds."),
    (lambda a, f, dt: -_phase(a, f, dt),
     "That is the phase of H itself (radians, negative for a lag): the delay in seconds is "
     "-phase / (2 pi f)."),
    (lambda a, f, dt: -sine_delay(a, f, dt),
     "Right size, wrong sign: the filtered sine comes LATER than the raw one, so the delay is "
     "positive. The phase of H is negative; take minus it."),
    (lambda a, f, dt: (1.0 - a) / a * dt,
     "That is the ramp lag (1 - alpha) / alpha samples, the limit for slow signals. At f Hz the "
     "delay is shorter: compute the phase of H at that frequency."),
    (_rc_delay,
     "That is the delay of the analogue RC circuit, atan(2 pi f RC) / (2 pi f). Eq. (22) is the "
     "sampled filter, whose phase differs once f is not far below the sampling rate: use "
     "H = alpha / (1 - (1 - alpha) e^(-j 2 pi f dt)), or freqz."),
    (_delay_no_fs,
     "freqz read your frequency in radians per sample: without fs it does not know dt. Call "
     "freqz(..., worN=[f], fs=1 / dt), as the notebook does, or use w = 2 pi f dt."),
]


@exercise("07", 4)
def check_sine_delay(fn) -> Feedback:
    """Check ``fn(alpha, f, dt)``: the delay in seconds of a sine of ``f`` Hz through Eq. (22).

    Parameters
    ----------
    fn : callable
        The learner's ``my_sine_delay(alpha, f, dt)``; returns seconds.

    Returns
    -------
    Feedback
        Compared with :func:`sine_delay` for four filters and frequencies; names
        degrees, a missing ``2 pi``, the phase returned as it is, the sign, the
        ramp lag, the RC circuit's delay and ``freqz`` without ``fs``.

    Examples
    --------
    >>> check_sine_delay(sine_delay).status
    'correct'
    >>> fb = check_sine_delay(lambda a, f, dt: (1 - a) / a * dt)      # the ramp lag
    >>> fb.status, fb.message.splitlines()[-1][:40]
    ('incorrect', 'That is the ramp lag (1 - alpha) / alpha')
    """
    def real(alpha, f, dt):
        # H itself is complex; numpy would drop its imaginary part with a warning: say so instead
        out = fn(alpha, f, dt)
        if np.iscomplexobj(out):
            raise TypeError("the result is a complex number (the response H itself?). The delay is "
                            "a time: take the phase with np.angle(H), then -phase / (2 pi f)")
        return out

    return check_function(
        real if callable(fn) else fn, sine_delay, _DELAY_CASES, name="the delay of a sine",
        rtol=1e-6, atol=1e-9,
        diagnose=_or_else(diagnose_by_variants(_DELAY_MISTAKES, rtol=1e-6, atol=1e-12),
                          "Take the phase of H at f (np.angle, radians, negative for a lag), then "
                          "delay = -phase / (2 pi f). It must lie between 0 and the ramp lag "
                          "(1 - alpha) / alpha * dt."),
        what=f"matches the phase of Eq. (22) on all {len(_DELAY_CASES)} cases: at 0.5 Hz and "
             f"alpha = 0.2 a sine comes out {sine_delay(0.2, 0.5, 0.1):.3f} s late, less than the "
             "ramp lag of 0.4 s.",
    )


# ------------------------------------------------------------------ Exercise 5: a compass in degrees


def _series(headings) -> np.ndarray:
    h = np.asarray(headings, dtype=float)
    if h.ndim != 1 or h.size == 0:
        raise ValueError(f"headings must be a non-empty 1-D series, got shape {h.shape}")
    return h


def compass_filter(headings_deg, alpha) -> np.ndarray:
    """Eq. (22) on compass headings in degrees, on the circle, started on the first sample.

    Each step moves the filtered heading by ``alpha`` times the difference the
    short way round (in ``[-180, 180)``) and wraps the result into ``[0, 360)``.

    Parameters
    ----------
    headings_deg : array_like, shape (N,)
        Compass headings in degrees.
    alpha : float
        Smoothing factor in ``(0, 1]``.

    Returns
    -------
    ndarray, shape (N,)
        Filtered headings in ``[0, 360)`` degrees.

    Examples
    --------
    >>> compass_filter([350.0, 10.0, 10.0], 0.5)      # across north, not via south
    array([350., 0., 5.])
    """
    h = _series(headings_deg)
    out = np.empty(h.size)
    out[0] = h[0] % 360.0
    for k in range(1, h.size):
        step = (h[k] - out[k - 1] + 180.0) % 360.0 - 180.0
        out[k] = (out[k - 1] + alpha * step) % 360.0
    return out


def _compass_generic(headings, alpha, diff, wrap, start):
    h = _series(headings)
    out = np.empty(h.size)
    out[0] = start(h[0])
    for k in range(1, h.size):
        out[k] = wrap(out[k - 1] + alpha * diff(h[k], out[k - 1]))
    return out


def _plain(headings, alpha):
    return _compass_generic(headings, alpha, lambda x, p: x - p, lambda v: v, lambda x: x)


def _no_final_wrap(headings, alpha):
    return _compass_generic(headings, alpha, lambda x, p: (x - p + 180.0) % 360.0 - 180.0,
                            lambda v: v, lambda x: x % 360.0)


def _radian_tools(headings, alpha):
    return _compass_generic(headings, alpha, angle_diff, wrap_angle, wrap_angle)


def _swapped(headings, alpha):
    return compass_filter(headings, 1.0 - alpha) if alpha < 1.0 else np.full(len(headings), np.nan)


def _from_zero(headings, alpha):
    h = _series(headings)
    return compass_filter(np.concatenate([[0.0], h]), alpha)[1:]


def _unwrap_radians(headings, alpha):
    h = np.unwrap(_series(headings))          # period 2 pi: the default, for radians
    out = np.empty(h.size)
    out[0] = h[0]
    for k in range(1, h.size):
        out[k] = out[k - 1] + alpha * (h[k] - out[k - 1])
    return out % 360.0


_COMPASS_MISTAKES = [
    (_plain,
     "This is Eq. (22) on the plain numbers: across north it averages 359 and 1 degrees into "
     "about 180, due south. Take the difference the short way round, "
     "(theta - previous + 180) % 360 - 180, and add alpha times that."),
    (lambda h, a: (compass_filter(h, a) + 180.0) % 360.0 - 180.0,
     "Right directions, wrong range: your headings lie in [-180, 180). A compass reads "
     "[0, 360): finish each step with % 360."),
    (_no_final_wrap,
     "Right directions, but some headings left [0, 360) (a step past north gives 361 or -1): "
     "wrap each new value with % 360."),
    (lambda h, a: np.radians(compass_filter(h, a)),
     "These are radians: you converted to radians and did not convert back. Return "
     "np.degrees(...) % 360."),
    (lambda h, a: wrap_angle(np.radians(compass_filter(h, a))),
     "These are radians in [-pi, pi): you filtered with the library's tools and did not convert "
     "back. Return np.degrees(...) % 360."),
    (_radian_tools,
     "angle_diff and wrap_angle work in RADIANS: applied to degrees they wrap by 2 pi = 6.28 "
     "degrees. Either convert to radians first (np.radians) and back at the end, or wrap by 360."),
    (_unwrap_radians,
     "np.unwrap assumes radians (a period of 2 pi): on degrees it 'repairs' every step larger "
     "than 3.14 degrees. Give it period=360, or take the wrapped difference yourself."),
    (_swapped,
     "alpha and (1 - alpha) are swapped: alpha weights the NEW reading."),
    (_from_zero,
     "The filter started from 0 degrees (north) instead of the first reading: start on "
     "headings[0], as the notebook's filters do."),
]


def _compass_case(k: int) -> np.ndarray:
    t = np.arange(k, dtype=float)
    return np.round((298.0 + 4.0 * t + 3.0 * np.sin(1.3 * t)) % 360.0, 1)


# Across north both ways first (every mistake shows), then far from the cut (plain
# numbers are right there), around south ([-180, 180) shows), and a turn through north.
_COMPASS_CASES = [
    (np.array([350.0, 355.0, 2.0, 8.0, 5.0, 358.0, 3.0]), 0.3),
    (np.array([10.0, 20.0, 30.0, 40.0, 45.0]), 0.4),
    (np.array([185.0, 170.0, 200.0, 178.0, 190.0]), 0.6),
    (_compass_case(40), 0.2),
]


@exercise("07", 5)
def check_compass_filter(fn) -> Feedback:
    """Check ``fn(headings_deg, alpha)``: Eq. (22) on compass headings in degrees.

    Parameters
    ----------
    fn : callable
        The learner's ``my_compass_filter(headings_deg, alpha)``; returns the
        filtered series in degrees in ``[0, 360)``, started on the first reading.

    Returns
    -------
    Feedback
        Compared with :func:`compass_filter` across north both ways, far from
        it, around south and on a turn through north; names the plain-number
        average, the range, radians left over, the radian tools on degrees,
        ``np.unwrap`` without ``period``, swapped weights and a start from 0.

    Examples
    --------
    >>> check_compass_filter(compass_filter).status
    'correct'
    """
    return check_function(
        fn, compass_filter, _COMPASS_CASES, name="a compass heading, filtered", rtol=1e-9, atol=1e-6,
        diagnose=_or_else(diagnose_by_variants(_COMPASS_MISTAKES, rtol=1e-9, atol=1e-6),
                          "Compare your series with the expected one entry by entry: the first "
                          "that differs shows the step that goes wrong. Each step is previous + alpha * "
                          "(the difference the short way round, in [-180, 180)), then % 360."),
        what=f"matches Eq. (22) on the circle in degrees on all {len(_COMPASS_CASES)} series, "
             "across north both ways and on a turn through it.",
    )
