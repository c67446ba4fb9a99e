"""Checks for the exercises of notebook 07 (low-pass filter, Eq. 22).

Each check runs the learner's answer against the library (:mod:`lfteach.lowpass`)
and returns a :class:`lfteach.exercises.Feedback`; it names the usual mistakes
(the weights swapped, the difference taken the long way round the circle, the
``2 pi`` forgotten in the cutoff) instead of only saying "wrong".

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

from lfteach.angles import wrap_angle
from lfteach.exercises import Feedback, attempted, check_function, check_value, incorrect
from lfteach.lowpass import lowpass_alpha, lowpass_angle_step, lowpass_step

__all__ = ["check_alpha_for_cutoff", "check_angle_step", "check_lowpass_step"]


def _close(a, b) -> bool:
    try:
        return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                                rtol=1e-9, atol=1e-9))
    except (TypeError, ValueError):
        return False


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
