"""Checks for the exercises of notebook 11b (followers never collide).

* :func:`check_safe_speed`: the safety layer's braking rule, driven behind a
  stop-and-go predecessor (:func:`lfteach.lessons.safety.stop_and_go_run`) and
  compared with :func:`lfteach.pid.safe_speed`;
* :func:`check_layer_speed`: the same rule for a predecessor off to the side,
  where only the part of the speed that closes the gap is capped (what
  ``lfteach.sim.safety_layer`` does with the camera's bearing): a transfer of
  exercise 1 from the straight road to the plane.

Examples
--------
>>> check_safe_speed(pid.safe_speed).status
'correct'
>>> check_layer_speed(layer_speed).status
'correct'
>>> print(check_layer_speed(lambda v, gap, bearing, safe, T: pid.safe_speed(v, gap, safe, T)))
... # doctest: +ELLIPSIS
[incorrect] closing part of the speed: for (1.2, 2, 1.0472, 1.5, 1) expected 1, got 0.5.
You capped the whole speed, as on the straight road...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach import pid
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    call_attempt,
    check_function,
    correct,
    format_value,
    incorrect,
    not_attempted,
)
from lfteach.lessons.safety import STOP_AND_GO_PROFILE, stop_and_go_run
from lfteach.progress import exercise

__all__ = [
    "LAYER_SPEED_CASES",
    "SAFE_SPEED_CASES",
    "check_layer_speed",
    "check_safe_speed",
    "layer_speed",
]


# ---------------------------------------------------------- exercise 1: the braking rule

#: Exercise 1: ``(v, gap, safe_distance, safety_time)`` cases the rule must agree with
#: :func:`lfteach.pid.safe_speed` on (after the stop-and-go drive); safety times other than 1 s.
SAFE_SPEED_CASES = (
    (1.0, 3.0, 1.5, 1.0),        # room enough: the command stands
    (1.0, 2.0, 1.5, 1.0),        # 0.5 m of margin: at most 0.5 m/s
    (1.0, 1.55, 1.5, 1.0),       # 5 cm: 0.05 m/s
    (1.0, 1.2, 1.5, 1.0),        # inside the safe distance: stand still
    (1.0, 1.5, 1.5, 1.0),        # on the line: stand still
    (1.2, 1.9, 1.5, 0.5),        # a shorter safety time allows more: 0.8 m/s
    (1.5, 2.1, 1.0, 2.0),        # a longer one less: 0.55 m/s
    (0.3, 1.8, 1.5, 2.0),        # 0.15 m/s
    (0.8, 2.5, 1.5, 0.5),        # the command is the lower one
    (0.0, 5.0, 1.5, 1.0),        # a follower asked to stand stands
)
_DT_GUESS = 0.1                  # the step a learner may divide by instead of the safety time

_SAFE_SPEED_MISTAKES = [
    (lambda v, g, s, T: min(v, max(0.0, (s - g) / T)),
     "The margin is gap - safe_distance (positive while there is room); with safe_distance - gap "
     "the follower stands when the gap is wide and drives when it is too close."),
    (lambda v, g, s, T: min(v, (s - g) / T),
     "The margin is gap - safe_distance (positive while there is room), not safe_distance - gap; "
     "and clamp the limit at 0 with max(0.0, ...)."),
    (lambda v, g, s, T: min(v, max(0.0, (g - s) / _DT_GUESS)),
     "You divided the margin by the time step (0.1 s) instead of safety_time: that closes the whole "
     "margin in a single step, with nothing left for a reading that is a step old (or noisy), so "
     "the follower overshoots into the safe distance. Divide by safety_time."),
    (lambda v, g, s, T: min(v, max(0.0, (g - s) * T)),
     "Divide the margin by safety_time, do not multiply: (gap - safe_distance) / safety_time is a "
     "speed (m / s); a longer safety time must mean a gentler approach."),
    (lambda v, g, s, T: min(v, (g - s) / T),
     "Inside the safe distance (gap - safe_distance) / safety_time is negative, and the follower "
     "backs up. Robots here never reverse: clamp the limit at 0, max(0.0, ...)."),
    (lambda v, g, s, T: max(v, max(0.0, (g - s) / T)),
     "Take the smaller of the command and the limit, min(v, limit): the rule may only slow the "
     "follower down, never speed it up."),
    (lambda v, g, s, T: max(0.0, (g - s) / T),
     "You returned the limit itself; return min(v, limit): the safety layer may slow the controller's "
     "command down, but not replace it (with a wide gap the follower would race)."),
    (lambda v, g, s, T: v if g > s else 0.0,
     "This brakes only at the line: at full speed until the gap reaches safe_distance, then 0. "
     "A reading a step old (or a robot that cannot stop at once) carries it over the line. Slow down "
     "before it: at most (gap - safe_distance) / safety_time."),
]
_GO_TIMES = tuple(t for (t, v), (_, v_before) in zip(STOP_AND_GO_PROFILE[1:], STOP_AND_GO_PROFILE[:-1],
                                                                  strict=True)
                  if v > 0.0 and v_before == 0.0)
_RESUME_WITHIN = 4.0             # s after the predecessor drives off: the follower must be moving


def _safe_speed_hint(fn, args) -> str:
    """The known mistake that the learner's rule is, judged at ``args`` and on every case, or ''.

    Only a variant that agrees with the learner's answers on :data:`SAFE_SPEED_CASES`
    as well as at ``args`` names the mistake (a rule of the learner's own, or one
    that remembers, agrees with none: then the behaviour speaks for itself).
    """
    cases = [tuple(args), *SAFE_SPEED_CASES]
    try:
        got = [float(fn(*c)) for c in cases]
    except Exception:  # a failing call says nothing here; the caller already reported what happened
        return ""
    for wrong, message in _SAFE_SPEED_MISTAKES:
        if all(math.isclose(g, float(wrong(*c)), rel_tol=1e-9, abs_tol=1e-12)
               for g, c in zip(got, cases, strict=True)):
            return message
    return ""


@exercise("11b", 1)
def check_safe_speed(fn) -> Feedback:
    """Check ``fn(v, gap, safe_distance, safety_time) -> float``: the braking rule of the safety layer.

    First a drive: :func:`lfteach.lessons.safety.stop_and_go_run` with
    ``fn`` as the rule (a controller that always asks for 1 m/s, a predecessor
    that stops dead twice, a gap reading one step old, the follower starting
    inside the safe distance). The follower must never reverse, never drive
    faster than it was asked to, never close a gap that is at or below the safe
    distance nor cross it from above, and drive on within 4 s each time the
    predecessor leaves. Then the rule must equal :func:`lfteach.pid.safe_speed`,
    ``min(v, max(0, (gap - safe_distance) / safety_time))``, on
    :data:`SAFE_SPEED_CASES`. A wrong answer is matched against known mistakes
    (a flipped sign, the time step instead of the safety time, reversing, a
    rule that brakes only at the line, ...), and a follower that stays stopped
    is reported as such.

    Parameters
    ----------
    fn : callable
        The learner's rule.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_safe_speed(pid.safe_speed).status
    'correct'
    >>> print(check_safe_speed(lambda v, gap, safe, T: min(v, (gap - safe) / T)))  # doctest: +ELLIPSIS
    [incorrect] braking rule: the follower reversed: at t = 0.0 s, with a gap of 1.2 m (the safe...
    """
    name = "braking rule"
    probe = SAFE_SPEED_CASES[0]
    try:
        first = call_attempt(fn, *probe)
    except NotAttempted:
        return not_attempted(name)
    except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
        return incorrect(name, f"calling it with ({', '.join(map(format_value, probe))}) raised "
                               f"{type(exc).__name__}: {exc}")
    try:
        float(first)
    except (TypeError, ValueError):
        return incorrect(name, f"it returned {first!r}; return a speed, a number in m/s.")
    try:
        run = stop_and_go_run(fn)
    except NotImplementedError:
        return not_attempted(name)
    except Exception as exc:
        return incorrect(name, f"on the stop-and-go drive {type(exc).__name__}: {exc}")
    problem = _drive_problem(run)
    if problem is not None:
        k, what = problem
        args = (run.command, float(run.measured[k]), run.safe_distance, run.safety_time)
        hint = _safe_speed_hint(fn, args)
        return incorrect(name, what + (f"\n{hint}" if hint else ""))
    fb = check_function(fn, pid.safe_speed, SAFE_SPEED_CASES, name=name, rtol=1e-9, atol=1e-9,
                        diagnose=lambda got, expected, args: _safe_speed_hint(fn, args))
    if not fb.ok:
        return fb
    resumed = [float(run.t[np.argmax((run.t >= t0) & (run.speed > 0.5 * run.command))] - t0)
               for t0 in _GO_TIMES]
    return correct(name, f"behind the stop-and-go predecessor the gap never fell below "
                         f"{run.gap.min():.2f} m (its start; safe distance {run.safe_distance:g} m), "
                         f"the follower never reversed, and it was driving again "
                         f"{max(resumed):.1f} s after each departure; it equals "
                         f"min(v, max(0, (gap - safe_distance) / safety_time)) on all "
                         f"{len(SAFE_SPEED_CASES)} cases.")


def _drive_problem(run) -> tuple[int, str] | None:
    """The first thing that went wrong on the drive: ``(step, what)``, or None."""
    safe, tol = run.safe_distance, 1e-9
    found = []
    back = np.flatnonzero(run.speed < -tol)
    if back.size:
        k = int(back[0])
        found.append((k, f"the follower reversed: at t = {run.t[k]:.1f} s, with a gap of "
                         f"{run.measured[k]:.3g} m (the safe distance is {safe:g} m), your rule "
                         f"returned {run.speed[k]:.3g} m/s."))
    fast = np.flatnonzero(run.speed > run.command + tol)
    if fast.size:
        k = int(fast[0])
        found.append((k, f"at t = {run.t[k]:.1f} s the controller asked for {run.command:g} m/s and your "
                         f"rule returned {run.speed[k]:.3g} m/s: a safety layer may only slow down."))
    closed = np.flatnonzero(run.gap[1:] < np.minimum(run.gap[:-1], safe) - tol)
    if closed.size:
        k = int(closed[0])
        before, after = run.gap[k], run.gap[k + 1]
        what = (f"at t = {run.t[k]:.1f} s the gap was {before:.3f} m, already at or inside the safe "
                f"distance {safe:g} m, and your rule drove on at {run.speed[k]:.3g} m/s, closing it to "
                f"{after:.3f} m."
                if before <= safe + tol else
                f"the follower crossed the safe distance: at t = {run.t[k + 1]:.1f} s the gap was "
                f"{after:.3f} m < {safe:g} m (the smallest on the drive: {run.gap[k:].min():.3f} m; the "
                f"rule saw {run.measured[k]:.3f} m and returned {run.speed[k]:.3g} m/s).")
        found.append((k, what))
    for t0 in _GO_TIMES:
        window = (run.t >= t0) & (run.t < t0 + _RESUME_WITHIN)
        if window.any() and run.speed[window].max() <= 0.5 * run.command:
            k = int(np.flatnonzero(window)[-1])
            moved = "never moved" if run.speed.max() <= tol else "did not drive on"
            found.append((k, f"the predecessor drove off at t = {t0:g} s, but the follower {moved}: "
                             f"{_RESUME_WITHIN:g} s later the gap was {run.measured[k]:.3g} m, well above "
                             f"the safe distance {safe:g} m, and your rule returned {run.speed[k]:.3g} m/s. "
                             "The limit must come from the gap now: a stopped follower whose gap opens "
                             "again may drive (if your rule remembers that it stopped, with a flag or "
                             "a global, drop that)."))
            break
    return min(found, default=None, key=lambda f: f[0])


# ---------------------------------------------------- exercise 2: only the closing part is capped

#: Below this ``cos(bearing)`` nothing of the speed closes the gap (``lfteach.sim.SAME_POINT``).
_SQUARE = 1e-9


def layer_speed(v, gap, bearing, safe_distance, safety_time) -> float:
    """The reference: the speed the safety layer lets through with the predecessor at ``bearing``.

    The part of the speed that closes the gap is ``v cos(bearing)`` (all of it driving
    straight at the predecessor, none driving square to it or away); only that part is
    capped, at ``max(0, (gap - safe_distance) / safety_time)``
    (:func:`lfteach.pid.safe_speed`), and the speed is scaled back to match. This is
    ``lfteach.sim.safety_layer`` for a follower that is not blind.

    Parameters
    ----------
    v : float
        The controller's speed command, m/s, >= 0.
    gap : float
        The camera's range to the predecessor, m.
    bearing : float
        The camera's bearing to the predecessor, rad, relative to the follower's heading.
    safe_distance : float
        m, > 0.
    safety_time : float
        s, > 0.

    Returns
    -------
    float
        m/s, in ``[0, v]``.

    Examples
    --------
    >>> layer_speed(1.2, 2.0, math.pi / 3, 1.5, 1.0)      # 0.6 m/s would close; 0.5 m/s may
    1.0
    >>> layer_speed(0.3, 1.0, 3 * math.pi / 4, 1.5, 1.0)  # inside, but driving away: let go
    0.3
    """
    closing = max(math.cos(bearing), 0.0)
    if closing <= _SQUARE:
        return float(v)
    return float(min(v, pid.safe_speed(v * closing, gap, safe_distance, safety_time) / closing))


#: Exercise 2: ``(v, gap, bearing, safe_distance, safety_time)`` cases (m/s, m, rad, m, s).
LAYER_SPEED_CASES = (
    (1.2, 2.0, math.pi / 3, 1.5, 1.0),        # 0.6 m/s would close the gap: cut to 0.5 closing, 1.0 in all
    (1.0, 2.0, 3 * math.pi / 4, 1.5, 1.0),    # driving away from it: nothing to cap
    (1.5, 3.0, -0.8, 1.5, 2.0),               # to the right, a longer safety time: 0.75 closing
    (0.8, 2.5, 1.2, 2.0, 0.5),                # little of it closes: the command stands
    (1.0, 1.2, 0.4, 1.5, 1.0),                # inside the safe distance, nearly straight at it: stand
    (0.5, 1.2, 1.7, 1.5, 1.0),                # inside, but just past square to it: it opens, let go
    (0.3, 1.0, 3 * math.pi / 4, 1.5, 1.0),    # inside, driving away
    (1.0, 2.0, 0.0, 1.5, 1.0),                # straight at it: exercise 1's rule
    (1.0, 4.0, 0.5, 1.5, 1.0),                # room enough: the command stands
    (0.0, 5.0, 0.3, 1.5, 1.0),                # asked to stand, it stands
)


def _limit(g, s, T):
    return max(0.0, (g - s) / T)


def _ratio(a, b):
    """``a / b`` as numpy divides floats: a zero divisor gives inf or NaN, not an exception."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(a) / np.float64(b))


_LAYER_MISTAKES = [
    (lambda v, g, b, s, T: min(v, _limit(g, s, T)),
     "You capped the whole speed, as on the straight road: the bearing does not enter. Off to the "
     "side only v cos(bearing) closes the gap; cap that part at (gap - safe_distance) / safety_time "
     "and divide the cap by cos(bearing) to get the speed."),
    (lambda v, g, b, s, T: min(v, _limit(g, s, T) * math.cos(b)),
     "Multiplied by cos(bearing) where it divides: the cap is on v cos(bearing), so v itself may be "
     "as large as cap / cos(bearing), more than the cap when the predecessor is off to the side."),
    (lambda v, g, b, s, T: min(v * math.cos(b), _limit(g, s, T)),
     "You returned the closing part of the speed, min(v cos(bearing), cap); the robot drives at the "
     "whole speed v along its heading: return min(v, cap / cos(bearing))."),
    (lambda v, g, b, s, T: min(v, _ratio(_limit(g, s, T), math.cos(math.radians(b)))),
     "The bearing is in radians already (the camera's bearing): math.cos(bearing), without "
     "math.radians."),
    (lambda v, g, b, s, T: min(v, _ratio(_limit(g, s, T), math.sin(b))),
     "The part of the speed towards the predecessor is v cos(bearing), not v sin(bearing): the "
     "bearing is the angle between the heading and the line to the predecessor."),
    (lambda v, g, b, s, T: min(v, _ratio(_limit(g, s, T), math.cos(b))),
     "With the predecessor beside or behind (cos(bearing) <= 0) nothing of the speed closes the "
     "gap: let the command through. Dividing by a negative cosine gave a negative speed (or 0)."),
    (lambda v, g, b, s, T: min(v, _ratio(_limit(g, s, T), abs(math.cos(b)))),
     "abs(cos(bearing)) caps a follower that drives away from its predecessor (cos < 0 opens the "
     "gap): cap only when cos(bearing) > 0, else let the command through."),
    (lambda v, g, b, s, T: 0.0 if math.cos(b) <= 0.0 else min(v, _limit(g, s, T) / math.cos(b)),
     "A follower whose predecessor is beside or behind it does not have to stand: driving away, or "
     "square to it, closes nothing. Let the command v through when cos(bearing) <= 0."),
    (lambda v, g, b, s, T: v if math.cos(b) <= 0.0 else min(v, (g - s) / T / math.cos(b)),
     "Inside the safe distance (gap - safe_distance) / safety_time is negative and the follower "
     "backs up. Robots here never reverse: clamp the cap at 0, max(0.0, ...)."),
    (lambda v, g, b, s, T: v if math.cos(b) <= 0.0 else _limit(g, s, T) / math.cos(b),
     "You returned the allowed speed itself; return min(v, ...): the safety layer may slow the "
     "controller's command down, never speed it up."),
]


def _layer_hint(fn):
    """A ``diagnose`` callback: the known mistake the learner's function is.

    A mistake that agrees with the learner on every case of :data:`LAYER_SPEED_CASES` is
    named; failing that (two mistakes at once, or one of the learner's own), every mistake
    that gives the learner's answer on the failing case, or else the case's numbers.
    """
    def on(f, args):
        try:
            return float(f(*args))
        except Exception:  # a call that fails says nothing here
            return math.nan

    def same(a, b):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)

    def diagnose(got, expected, args):
        try:
            g = float(got)
        except (TypeError, ValueError):
            return None
        learner = [on(fn, c) for c in LAYER_SPEED_CASES]
        for wrong, message in _LAYER_MISTAKES:
            if all(same(a, on(wrong, c)) for a, c in zip(learner, LAYER_SPEED_CASES, strict=True)):
                return message
        here = [message for wrong, message in _LAYER_MISTAKES if same(g, on(wrong, args))]
        if len(here) == 1:
            return here[0]
        if here:
            return (f"{len(here)} known mistakes give this answer here; yours may be more than one of them.\n"
                    + "\n".join(f"* {message}" for message in here))
        v, gap, bearing, safe, T = args
        closing = math.cos(bearing)
        return (f"For this case: the part of the speed that closes the gap is v cos(bearing) = "
                f"{v * closing:.4g} m/s; the cap on it is max(0, (gap - safe_distance) / safety_time) = "
                f"{_limit(gap, safe, T):.4g} m/s.")

    return diagnose


@exercise("11b", 2)
def check_layer_speed(fn) -> Feedback:
    """Check ``fn(v, gap, bearing, safe_distance, safety_time) -> float``: only the closing part is capped.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`layer_speed` on :data:`LAYER_SPEED_CASES` (a predecessor ahead,
        to the side, beside and behind; outside and inside the safe distance). A mismatch
        names the known mistake: the whole speed capped, a product for the quotient, the
        closing part returned, the bearing converted to radians again, the sine, a divisor
        that turns negative, ``abs(cos)``, a stop for a predecessor behind, no clamp at 0,
        the ``min`` with ``v`` forgotten.

    Examples
    --------
    >>> check_layer_speed(layer_speed).ok
    True
    """
    return check_function(
        fn,
        layer_speed,
        LAYER_SPEED_CASES,
        name="closing part of the speed",
        rtol=1e-9,
        atol=1e-12,
        diagnose=_layer_hint(fn),
        what=f"on all {len(LAYER_SPEED_CASES)} cases: the predecessor ahead, to either side, beside and "
             "behind, outside and inside the safe distance.",
    )
