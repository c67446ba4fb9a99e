"""Checks for the exercises of notebook 12b (the chain: string stability).

* :func:`check_link_ratios` (warm-up): the ratio per link from the peaks per follower;
* :func:`check_stop_ratios` (transfer): the per-link ratios of the *stop* from a gap
  array (:func:`exercise_gaps` gives one);
* :func:`check_link_gain` (transfer): ``|H|`` of a P-only link on raw positions, at
  any frequency and feedforward delay, by hand;
* :func:`check_longest_convoy` (transfer): how many followers a convoy may have
  before the last one's peak error passes a limit, given a ratio per link.

The references are :mod:`lfteach.lessons.chain`'s; every check names the typical
mistakes of its exercise and says how to find each.

Examples
--------
>>> def inverted(peaks):
...     p = np.asarray(peaks, dtype=float)
...     return p[:-1] / p[1:]
>>> print(check_link_ratios(inverted).message)     # doctest: +ELLIPSIS
for (...) expected [1.2 ..., 1.08333], got [0.83333, 0.92308].
The ratio is upside down: ...
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lfteach.exercises import (
    Feedback,
    NotAttempted,
    call_attempt,
    check_function,
    correct,
    diagnose_by_variants,
    format_value,
    incorrect,
    not_attempted,
)
from lfteach.lessons.chain import linear_chain, link_ratios, link_response
from lfteach.progress import exercise

__all__ = [
    "GAP_CASES",
    "ExerciseGaps",
    "check_link_gain",
    "check_link_ratios",
    "check_longest_convoy",
    "check_stop_ratios",
    "exercise_gaps",
    "longest_convoy",
    "p_link_gain",
    "stop_ratios",
]


def _first_call(fn, args):
    """``("ok", value)``, ``("not attempted", None)`` or ``("raised", exc)``: never raises."""
    try:
        return "ok", call_attempt(fn, *args)
    except NotAttempted:
        return "not attempted", None
    except Exception as exc:  # the learner's code failed: check_function reports it
        return "raised", exc


def _check_labelled(fn, reference, cases, labels, *, name, diagnose, what, rtol=1e-9, atol=1e-12) -> Feedback:
    """:func:`lfteach.exercises.check_function` for cases too big to print: each is named by its label."""
    for args, label in zip(cases, labels, strict=True):
        expected = np.asarray(reference(*args), dtype=float)
        # a copy for the learner: an in-place ``gaps -= desired`` must not change the case itself
        status, got = _first_call(fn, tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        if status == "not attempted":
            return not_attempted(name)
        if status == "raised":
            return incorrect(name, f"calling it on {label} raised {type(got).__name__}: {got}")
        try:
            g = np.asarray(got, dtype=float)
        except (TypeError, ValueError):
            return incorrect(name, f"for {label} it returned {got!r}, not an array of numbers; "
                                   f"expected {format_value(expected)}")
        if g.shape != expected.shape:
            return incorrect(name, f"for {label} the result has shape {g.shape}; expected shape "
                                   f"{expected.shape} ({format_value(expected)})")
        if not np.allclose(g, expected, rtol=rtol, atol=atol, equal_nan=True):
            msg = f"for {label} expected {format_value(expected)}, got {format_value(g)}."
            hint = diagnose(got, expected, args)
            return incorrect(name, msg + (f"\n{hint}" if hint else ""))
    return correct(name, what)


# --------------------------------------------------------------------- exercise 1: ratios per link
_RATIO_CASES = [
    ([0.10, 0.12, 0.13],),
    ([5.0, 4.0, 4.4, 2.0],),
    ([0.2, 0.1],),
    ([1.0, 2.0, 3.0, 4.0, 5.0],),
]


def _ratios_reference(peaks):
    return link_ratios(peaks)


_RATIO_MISTAKES = [
    (lambda p: np.asarray(p, float)[:-1] / np.asarray(p, float)[1:],
     "The ratio is upside down: you divided each follower's peak by the peak of the one *behind* it. "
     "A link k -> k+1 passes follower k's error on to follower k+1, so its ratio is "
     "peaks[k+1] / peaks[k], above 1 when the error grew. Find it: for [0.1, 0.2] the one ratio is 2."),
    (lambda p: np.asarray(p, float)[1:] / np.asarray(p, float)[0],
     "You divided every peak by follower 1's: that is how much the error grew since the first "
     "follower, not what one link does. Divide each peak by its neighbour ahead: for [1, 2, 4] the "
     "ratios are [2, 2], not [2, 4]."),
    (lambda p: np.diff(np.asarray(p, float)),
     "These are differences of the peaks (in metres), not ratios: a link that adds 1 mm to a 1 mm "
     "error doubles it, one that adds 1 mm to a metre hardly changes it. Divide instead of subtracting."),
]


@exercise("12b", 1)
def check_link_ratios(fn) -> Feedback:
    """Check ``fn(peaks)``: ``peaks[k+1] / peaks[k]`` for each link, shape ``(F - 1,)``.

    Parameters
    ----------
    fn : callable
        The learner's ``my_link_ratios(peaks)``; ``peaks`` is a list of the
        followers' peak errors (m, all > 0), follower 1 first.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.lessons.chain.link_ratios` on four chains;
        names an inverted ratio, a ratio to follower 1, differences, and one
        ratio per follower instead of per link.
    """
    name = "ratio per link"
    status, got = _first_call(fn, _RATIO_CASES[1])
    if status == "not attempted":
        return not_attempted(name)
    if status == "ok":
        peaks = _RATIO_CASES[1][0]
        if np.shape(got) == (len(peaks),):
            return incorrect(name, f"for {peaks} you returned {len(peaks)} numbers, one per follower. "
                                   f"{len(peaks)} followers have {len(peaks) - 1} links (1->2, 2->3, ...): "
                                   "the first follower has no follower ahead of it to compare with, so "
                                   "drop it from the denominators: peaks[1:] / peaks[:-1].")
    return check_function(fn, _ratios_reference, _RATIO_CASES, name=name,
                          diagnose=diagnose_by_variants(_RATIO_MISTAKES),
                          what="peaks[k+1] / peaks[k] for each link, on chains that grow, shrink and "
                               "do both.")


# --------------------------------------------------------------------- exercise 2: the stop's ratios
class ExerciseGaps(NamedTuple):
    """A gap array to measure (exercise 2): a linearised chain with the old, late feedforward.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time of each step, s.
    gaps : ndarray, shape (N, F)
        True distance of each follower to the robot ahead, m (follower 1 first).
    desired : float
        The desired distance, m.
    t_stop : float
        When the leader starts to brake, s: the stop window is ``t >= t_stop``.
    """

    t: np.ndarray
    gaps: np.ndarray
    desired: float
    t_stop: float


#: The chains of exercise 2: followers, (kp, ki, kd), lowpass_alpha, cruise speed (m/s), braking
#: start and length (s), run length (s), desired distance (m). Case 0 is the one the notebook shows.
GAP_CASES = (
    (5, (1.0, 0.1, 0.0), 0.3, 1.0, 30.05, 2.0, 50.0, 3.0),
    (4, (2.0, 0.0, 0.2), 1.0, 0.8, 25.05, 1.0, 40.0, 2.0),
    (6, (0.5, 0.1, 0.0), 0.5, 1.2, 35.05, 3.0, 60.0, 3.0),
    (3, (1.5, 0.2, 0.1), 0.4, 0.6, 20.05, 0.5, 35.0, 2.5),
)


def exercise_gaps(case: int = 0) -> ExerciseGaps:
    """The gap array of exercise 2: case ``case`` of :data:`GAP_CASES` (0 is the notebook's).

    The leader of :func:`lfteach.lessons.chain.linear_chain` steps to its cruise
    speed at ``t = 0``, drives on, and from ``t_stop`` brakes to a stop along a
    ramp; each follower feeds forward its predecessor's speed one step late (the
    old law), so the errors grow down the chain, at the start more than at the stop.

    Examples
    --------
    >>> g = exercise_gaps()
    >>> g.gaps.shape, g.desired, g.t_stop
    ((500, 5), 3.0, 30.05)
    """
    if isinstance(case, bool) or not isinstance(case, int) or not 0 <= case < len(GAP_CASES):
        raise ValueError(f"case must be in 0..{len(GAP_CASES) - 1}, got {case!r}")
    F, (kp, ki, kd), alpha, v, t_stop, brake, duration, desired = GAP_CASES[case]
    dt = 0.1
    t = np.arange(round(duration / dt)) * dt
    speed = v * np.clip(1.0 - (t - t_stop) / brake, 0.0, 1.0)
    run = linear_chain(speed, F, kp, ki, kd, lowpass_alpha=alpha, dt=dt, feedforward_delay=1, desired=desired)
    return ExerciseGaps(t=run.t, gaps=run.error + desired, desired=desired, t_stop=t_stop)


def stop_ratios(t, gaps, desired, t_stop) -> np.ndarray:
    """The reference of exercise 2: per-link ratios of ``max |gap - desired|`` over ``t >= t_stop``."""
    e = np.abs(np.asarray(gaps, dtype=float) - desired)
    stop = np.asarray(t, dtype=float) >= t_stop
    return link_ratios(e[stop].max(axis=0))


def _ratios_of(peaks):
    p = np.asarray(peaks, dtype=float)
    return p[1:] / p[:-1]


_STOP_MISTAKES = [
    (lambda t, g, d, ts: _ratios_of((np.asarray(g) - d)[np.asarray(t) >= ts].max(axis=0)),
     "You took the largest *signed* error. When the leader brakes, the followers close in and their "
     "errors turn negative: the largest signed value is whatever positive error is left over, not the "
     "peak. Take np.abs(gaps - desired) before the max. Find it: plot gaps[:, 0] - desired after t_stop."),
    (lambda t, g, d, ts: _ratios_of(np.abs(np.asarray(g) - d).max(axis=0)),
     "Your peaks include the start window: the leader's step at t = 0 leaves larger errors than its "
     "braking, and they win the max. Keep only the steps with t >= t_stop (a boolean mask on t) "
     "before taking the max over time."),
    (lambda t, g, d, ts: _ratios_of(np.abs(np.asarray(g))[np.asarray(t) >= ts].max(axis=0)),
     "You compared the gaps themselves (a few metres each, so every ratio is close to 1), not their "
     "errors: subtract the desired distance first, |gap - desired|."),
    (lambda t, g, d, ts: 1.0 / _ratios_of(np.abs(np.asarray(g) - d)[np.asarray(t) >= ts].max(axis=0)),
     "The peaks are right but the ratio is upside down: link k -> k+1 is peak[k+1] / peak[k] "
     "(the rear follower's over the one ahead of it)."),
]


def _stop_cases():
    return [tuple(exercise_gaps(case)) for case in range(len(GAP_CASES))]


@exercise("12b", 2)
def check_stop_ratios(fn) -> Feedback:
    """Check ``fn(t, gaps, desired, t_stop)``: the stop's ratio per link from a gap array.

    Parameters
    ----------
    fn : callable
        The learner's ``my_stop_ratios(t, gaps, desired, t_stop)``: ``t`` (N,) s,
        ``gaps`` (N, F) m, ``desired`` m, ``t_stop`` s; returns (F - 1,) ratios.

    Returns
    -------
    Feedback
        Compared with :func:`stop_ratios` on the four chains of :data:`GAP_CASES`
        (3-6 followers, different gains and braking), so an answer fitted to the
        notebook's array fails; names a signed peak, the start window left in, the
        gaps instead of their errors, an inverted ratio, the max over the wrong axis
        (one number per step) and one number per follower.
    """
    name = "the stop's ratio per link"
    cases = _stop_cases()
    status, got = _first_call(fn, cases[0])
    if status == "not attempted":
        return not_attempted(name)
    t, gaps = cases[0][0], cases[0][1]
    n_steps, n_followers = gaps.shape
    if status == "ok":
        shape = np.shape(got)
        if shape and shape[0] in (n_steps, n_steps - 1, int((t >= cases[0][3]).sum()),
                                  int((t >= cases[0][3]).sum()) - 1):
            return incorrect(name, f"for the notebook's array (gaps of shape {gaps.shape}) your result "
                                   f"has shape {shape}: one number per *step*. The array is time-first, "
                                   "(N steps, F followers): the peak of each follower is the max over time, "
                                   "axis=0, "
                                   f"which leaves {n_followers} peaks and {n_followers - 1} ratios.")
        if shape == (n_followers,):
            return incorrect(name, f"for the notebook's array your result has {n_followers} entries, one per "
                                   f"follower: those are peaks (or ratios with one too many). {n_followers} "
                                   f"followers have {n_followers - 1} links: peak[1:] / peak[:-1].")
    labels = [f"exercise_gaps({i}) ({GAP_CASES[i][0]} followers, t_stop = {GAP_CASES[i][4]} s)"
              for i in range(len(cases))]
    return _check_labelled(fn, stop_ratios, cases, labels, name=name,
                           diagnose=diagnose_by_variants(_STOP_MISTAKES),
                           what="max |gap - desired| over t >= t_stop per follower, then "
                                f"peak[k+1] / peak[k], on {len(GAP_CASES)} chains of 3-6 followers.")


# --------------------------------------------------------------------- exercise 3: |H| by hand
def p_link_gain(kp, dt, omega, delay):
    """The reference of exercise 3: ``|H(e^{j omega dt})|`` of a P-only link on raw positions."""
    return float(abs(link_response(omega, kp, 0.0, 0.0, 1.0, dt, delay)))


def _by_hand(kp, dt, omega, delay, *, hertz=False, no_dt=False, sign=-1, feedforward=True, g_dt=True):
    angle = (2 * math.pi * omega if hertz else omega) * (1.0 if no_dt else dt)
    z = complex(math.cos(angle), math.sin(angle))
    G = kp * (dt if g_dt else 1.0) / (z - 1.0)
    return abs(((z ** (sign * delay)) if feedforward else 0.0) + G) / abs(1.0 + G)


_GAIN_MISTAKES = [
    (lambda kp, dt, w, d: _by_hand(kp, dt, w, d, hertz=True),
     "You read omega as hertz (z = e^{j 2 pi omega dt}). omega is an angular frequency in rad/s "
     "already: z = e^{j omega dt}. Find it: at omega = pi / dt (Nyquist) z must be -1."),
    (lambda kp, dt, w, d: _by_hand(kp, dt, w, d, no_dt=True),
     "The step is missing from z: z = e^{j omega dt}, the angle turned per step (rad/s times s). "
     "Find it: at omega = pi / dt your z should be -1."),
    (lambda kp, dt, w, d: _by_hand(kp, dt, w, d, sign=+1),
     "The delay has the wrong sign: a speed d steps old is z^(-d) times this step's (z^-1 is one "
     "step of delay), not z^(+d) (that would be a speed from the future)."),
    (lambda kp, dt, w, d: _by_hand(kp, dt, w, d, feedforward=False),
     "The feedforward is missing: H = (z^-d + G) / (1 + G). Without the fed-forward speed z^-d the "
     "follower moves only when its gap is already wrong, and |H| falls below 1 at high frequency."),
    (lambda kp, dt, w, d: _by_hand(kp, dt, w, d, g_dt=False),
     "G has lost its dt: a speed u moves the robot by dt u per step, so X = dt U / (z - 1) and "
     "G = kp dt / (z - 1). Find it: G at z = -1 must be -kp dt / 2."),
    (lambda kp, dt, w, d: 20.0 * math.log10(p_link_gain(kp, dt, w, d)),
     "That is |H| in decibels (20 log10 |H|). Return the plain magnitude abs(H): 1 means the "
     "link passes a speed change on unchanged."),
]

_GAIN_CASES = [
    (2.0, 0.1, 5.0, 1),
    (1.0, 0.1, math.pi / 0.1, 1),
    (0.5, 0.05, 2.0, 2),
    (1.5, 0.1, 3.0, 0),
    (1.0, 0.2, 1.0, 3),
]


@exercise("12b", 3)
def check_link_gain(fn) -> Feedback:
    """Check ``fn(kp, dt, omega, delay)``: ``|H|`` of the P-only link on raw positions.

    ``H = (z^-delay + G) / (1 + G)``, ``G = kp dt / (z - 1)``, ``z = e^{j omega dt}``:
    :func:`lfteach.lessons.chain.link_response` with ``ki = kd = 0``, ``alpha = 1``.

    Parameters
    ----------
    fn : callable
        The learner's ``my_link_gain(kp, dt, omega, delay)``, ``kp`` 1/s, ``dt`` s,
        ``omega`` rad/s, ``delay`` a whole number of steps; returns a float.

    Returns
    -------
    Feedback
        Compared on five cases (delays 0-3, the Nyquist frequency among them);
        names hertz for rad/s, a z without dt, the delay's sign, a missing
        feedforward, G without dt, decibels, and a complex H returned.
    """
    name = "|H| by hand"
    status, got = _first_call(fn, _GAIN_CASES[0])
    if status == "not attempted":
        return not_attempted(name)
    if status == "ok" and np.iscomplexobj(got):
        return incorrect(name, f"for {_GAIN_CASES[0]} you returned a complex number, H itself. The gain is "
                               "its magnitude: return abs(H), a float.")
    return check_function(fn, p_link_gain, _GAIN_CASES, name=name, rtol=1e-9,
                          diagnose=diagnose_by_variants(_GAIN_MISTAKES),
                          what="|H(e^{j omega dt})| of the P-only link for delays 0-3, at Nyquist too.")


# --------------------------------------------------------------------- exercise 4: the longest convoy
def longest_convoy(first_peak, ratio, limit):
    """The reference of exercise 4: the most followers with ``first_peak * ratio**(F - 1) <= limit``."""
    return 1 + math.floor(math.log(limit / first_peak) / math.log(ratio))


_CONVOY_MISTAKES = [
    (lambda p, r, lim: math.floor(math.log(lim / p) / math.log(r)),
     "One short: follower F's peak is first_peak * ratio**(F - 1), F - 1 links behind follower 1, not "
     "ratio**F. Find it: with ratio 2, first_peak 1 and limit 4, followers 1, 2 and 3 (peaks 1, 2, 4) fit."),
    (lambda p, r, lim: 1 + math.ceil(math.log(lim / p) / math.log(r)),
     "One too many: you rounded up. The last follower that fits is the largest F whose peak is still "
     "at most the limit: round the number of links down (math.floor). Check your answer's follower: "
     "its peak first_peak * ratio**(F - 1) must not exceed the limit."),
    (lambda p, r, lim: 1 + math.floor((lim / p - 1.0) / (r - 1.0)),
     "You let the error grow by the same amount per link (linearly). A ratio multiplies: each link "
     "scales the error by `ratio`, so the peaks grow geometrically, first_peak * ratio**(F - 1): "
     "solve with a logarithm."),
    (lambda p, r, lim: 1 + math.floor(math.log(lim / p) / math.log(1.0 / r)),
     "Your answer is negative: the ratio is inverted (log(1 / ratio) < 0). A ratio above 1 means the "
     "error grows: F - 1 = log(limit / first_peak) / log(ratio)."),
]

_CONVOY_CASES = [
    (0.12, 1.05, 1.5),
    (0.10, 1.2, 1.0),
    (0.05, 1.02, 0.5),
    (0.3, 1.5, 1.0),
    (0.2, 1.1, 0.25),
]


@exercise("12b", 4)
def check_longest_convoy(fn) -> Feedback:
    """Check ``fn(first_peak, ratio, limit)``: the most followers whose peaks all stay within ``limit``.

    Parameters
    ----------
    fn : callable
        The learner's ``my_longest_convoy(first_peak, ratio, limit)``: follower 1's
        peak error (m), the ratio per link (> 1), the largest peak allowed (m,
        >= ``first_peak``); returns a whole number of followers.

    Returns
    -------
    Feedback
        Compared with :func:`longest_convoy` on five cases; names one short
        (``ratio**F``), rounding up, linear growth and an inverted ratio.
    """
    return check_function(fn, longest_convoy, _CONVOY_CASES, name="the longest convoy", rtol=0.0, atol=1e-9,
                          diagnose=diagnose_by_variants(_CONVOY_MISTAKES),
                          what="1 + floor(log(limit / first_peak) / log(ratio)) on five convoys.")
