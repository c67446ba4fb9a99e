"""Checks for the exercises of notebook 02b (the Kalman filter in one dimension).

* :func:`check_step` (warm-up): ``step(x, P, u, z, dt, Q, R) -> (x_new, P_new)``, one
  prediction with the encoder speed and one update with a fix;
* :func:`check_steady_state` (transfer): ``steady_state(speed_std, dt, fix_std) -> (K, P)``,
  the gain and the variance after an update once a filter with a fix every step has settled;
* :func:`check_linear_update` (transfer): ``linear_update(x, P, z, h, c, R) -> (x_new, P_new)``,
  the update for a sensor that reads ``z = h x + c + v`` (a range finder to a wall, a fix in
  centimetres, a fix with a known offset): Eqs. (9)-(13) with ``H = [h]``;
* :func:`check_two_fixes` (transfer): ``two_fixes(x, P, z1, std1, z2, std2) -> (x_new, P_new)``,
  two fixes of different quality fused in one update.

Each answer is a pair of numbers; 1x1 arrays (the matrix form) are accepted. Each
check compares the learner's function with the reference on several cases, names the
known mistake it recognises (with how to find it), says when an answer does not follow
its inputs (one written out for a single example), and never raises.

Examples
--------
>>> def step(x, P, u, z, dt, Q, R):
...     x_prior, P_prior = x + u * dt, P + Q
...     K = P_prior / (P_prior + R)
...     return x_prior + K * (z - x_prior), (1 - K) * P_prior
>>> check_step(step).status
'correct'
>>> def no_q(x, P, u, z, dt, Q, R):
...     return step(x, P, u, z, dt, 0.0, R)
>>> print(check_step(no_q).message)          # doctest: +ELLIPSIS
for (0, 0.04, 0.5, 0.08, 0.1, 0.0004, 0.01) expected [0.07..., 0.00...], got [...].
the prediction did not add Q: ...
>>> check_step(None).status
'not attempted'
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from lfteach.exercises import (
    Feedback,
    NotAttempted,
    attempted,
    call_attempt,
    check_function,
    format_value,
    incorrect,
    matches,
    not_attempted,
)
from lfteach.progress import exercise

__all__ = ["check_linear_update", "check_steady_state", "check_step", "check_two_fixes"]

_RTOL, _ATOL = 1e-9, 1e-12


# ---------------------------------------------------------------------- shared machinery


def _scalar(value) -> float:
    arr = np.asarray(value, dtype=float)
    if arr.size != 1:
        raise ValueError("not one number")
    return float(arr.reshape(-1)[0])


def _as_pair(fn: Callable) -> Callable:
    """``fn`` with its two results as one float array ``[a, b]``: ``1x1`` arrays pass, a placeholder stays."""
    def pair(*args):
        if fn is None or fn is Ellipsis:
            return None
        out = fn(*args)                       # NotImplementedError goes through to call_attempt
        if not attempted(out):
            return out
        try:
            a, b = out
            return np.array([_scalar(a), _scalar(b)])
        except (TypeError, ValueError):
            return out                        # check_function reports what it is
    return pair


def _is_pair(out) -> bool:
    try:
        a, b = out
        _scalar(a), _scalar(b)
    except (TypeError, ValueError):
        return False
    return True


def _close(a, b) -> bool:
    return bool(np.isclose(a, b, rtol=_RTOL, atol=_ATOL))


def _hard_coded(fn, cases, reference, got, expected, args) -> str | None:
    """A message if ``fn`` gives ``got`` on another case too, whose right answer is different."""
    for k, other in enumerate(cases, start=1):
        if len(other) == len(args) and all(np.array_equal(np.asarray(a), np.asarray(b))
                                           for a, b in zip(other, args, strict=True)):
            continue
        try:
            if matches(reference(*other), expected) or not matches(call_attempt(fn, *other), got):
                continue
        except Exception:  # the learner's function fails elsewhere: that tells us nothing here
            continue
        return (f"your answer is the same as for test case {k}, whose right answer differs: it does not "
                "follow its inputs. Numbers written out for one example only fit that example; compute the "
                "answer from the arguments.")
    return None


def _diagnose(fn, cases, reference, variants, names, fallback) -> Callable:
    """A ``diagnose`` for :func:`check_function` on a pair answer; never raises.

    First a variant (a known wrong version, same signature) giving the whole pair; then a
    variant giving the part that is wrong (when the other part is right); then an answer
    that does not follow its inputs; else which part is wrong and ``fallback``.
    """
    def diagnose(got, expected, args):
        try:
            g, e = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
            wrongs = []
            for wrong, message in variants:
                try:
                    wrongs.append((np.asarray(wrong(*args), dtype=float), message))
                except Exception:  # a variant that cannot run on this case says nothing
                    continue
            named = [message for w, message in wrongs if matches(g, w, rtol=_RTOL, atol=_ATOL)]
            if len(named) == 1:
                return named[0]
            if named:                         # two mistakes that give the same numbers on this case
                return ("Two known mistakes give exactly your answer on this case; it is one of them:\n"
                        + "\n".join(f"* {m}" for m in named))
            bad = [i for i in (0, 1) if not _close(g[i], e[i])]
            if len(bad) == 1:
                i = bad[0]
                for w, message in wrongs:
                    if _close(g[i], w[i]) and not _close(w[i], e[i]):
                        return f"({names[1 - i]} is right, {names[i]} is not.) {message}"
            hard = _hard_coded(fn, cases, reference, got, expected, args)
            if hard:
                return hard
            which = (f"{names[bad[0]]} is wrong, {names[1 - bad[0]]} is right" if len(bad) == 1
                     else f"both {names[0]} and {names[1]} are wrong")
            return f"{which}. {fallback}"
        except Exception:
            return fallback
    return diagnose


def _check_pair(fn, reference, cases, variants, *, name, names, fallback, what) -> Feedback:
    """Compare a learner's pair-returning function with ``reference`` on ``cases``; never raises."""
    cases = [tuple(c) for c in cases]
    try:
        first = call_attempt(fn, *cases[0])
    except NotAttempted:
        return not_attempted(name)
    except Exception:
        first = None                          # check_function reports the exception with its case
    if first is not None and not _is_pair(first):
        return incorrect(name, f"for ({', '.join(format_value(a) for a in cases[0])}) it returned "
                               f"{_shown(first)}; {_pair_problem(first, names)} return two numbers: "
                               f"return {names[0]}, {names[1]}")
    pair = _as_pair(fn)
    try:
        diagnose = _diagnose(pair, cases, reference, variants, names, fallback)
        return check_function(pair, reference, cases, name=name, rtol=_RTOL, atol=_ATOL, diagnose=diagnose,
                              what=what)
    except Exception as exc:  # never crash a notebook
        return incorrect(name, f"the check could not run your function: {type(exc).__name__}: {exc}")


def _shown(value) -> str:
    return format_value(value) if _numeric(value) else repr(value)


def _pair_problem(out, names) -> str:
    """What is wrong with an answer that is not two numbers."""
    if isinstance(out, str | bytes):
        return "that is text, not numbers;"
    try:
        parts = list(out)
    except TypeError:
        return "that is one thing, not two;"
    if len(parts) != 2:
        return f"that is {len(parts)} thing{'s' if len(parts) != 1 else ''}, not two;"
    for part, label in zip(parts, names, strict=True):
        if not _numeric(part):
            return f"{label} is not a number;"
        if np.size(part) != 1:
            return f"{label} has shape {np.shape(part)}, but it should be one number;"
    return ""


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _reference(fn: Callable) -> Callable:
    def ref(*args):
        a, b = fn(*args)
        return np.array([float(a), float(b)])
    return ref


def _variants(pairs: Sequence[tuple[Callable, str]]) -> list[tuple[Callable, str]]:
    return [(_reference(f), m) for f, m in pairs]


# ---------------------------------------------------------------------- Exercise 1: one step


def _step(x, P, u, z, dt, Q, R, *, q=True, dt_in=True, gain_from_prior=True, swap=False, sign=1.0,
          var="1-K", update=True):
    x_prior = x + u * (dt if dt_in else 1.0)
    P_prior = P + (Q if q else 0.0)
    if not update:
        return x_prior, P_prior
    Pk = P_prior if gain_from_prior else P
    K = (R if swap else Pk) / (Pk + R)
    x_new = x_prior + K * sign * (z - x_prior)
    P_new = {"1-K": (1 - K) * P_prior, "K": K * P_prior, "prior": P_prior}[var]
    return x_new, P_new


_STEP_CASES = [
    # x (m), P (m²), u (m/s), z (m), dt (s), Q (m²), R (m²)
    (0.0, 0.04, 0.5, 0.08, 0.1, 4e-4, 0.01),
    (2.0, 0.25, -0.3, 1.5, 0.5, 0.05, 0.5),
    (-1.0, 1.0, 1.2, 0.9, 1.0, 0.2, 4.0),
    (10.0, 0.001, 0.0, 10.3, 0.1, 0.002, 0.09),
    (5.0, 0.3, 2.0, 4.0, 0.2, 0.0, 0.1),
]

_STEP_VARIANTS = _variants([
    (lambda *a: _step(*a, update=False),
     "you returned the prediction: the fix was not used. After x⁻ = x + u dt and P⁻ = P + Q comes the "
     "update, K = P⁻ / (P⁻ + R), x⁻ + K (z - x⁻), (1 - K) P⁻. Find it: your answer does not change "
     "when you change z."),
    (lambda *a: _step(*a, q=False),
     "the prediction did not add Q: P⁻ = P + Q (Eq. 4 with F = 1) comes before the gain. Find it: print "
     "your P⁻ for P = 0.04, Q = 0.0004; it should be 0.0404."),
    (lambda *a: _step(*a, gain_from_prior=False),
     "the gain was computed from P, before the prediction: use K = P⁻ / (P⁻ + R) with P⁻ = P + Q. Find "
     "it: print K beside P⁻; it must be P⁻ / (P⁻ + R)."),
    (lambda *a: _step(*a, swap=True),
     "K = R / (P⁻ + R) is swapped: the gain is the prediction's share, P⁻ / (P⁻ + R), so that a vague "
     "prediction (large P⁻) moves the estimate towards the fix. Find it: with R much larger than P⁻ "
     "your K should be close to 0."),
    (lambda *a: _step(*a, var="K"),
     "the variance was updated with K: the part left is (1 - K) P⁻, not K P⁻. Find it: with K close to 1 "
     "(a precise fix) the variance must become small."),
    (lambda *a: _step(*a, var="prior"),
     "the variance was not updated: after the fix it is (1 - K) P⁻, smaller than P⁻. Find it: your P_new "
     "equals P + Q."),
    (lambda *a: _step(*a, sign=-1.0),
     "the innovation has the wrong sign: it is measured minus predicted, y = z - x⁻ (Eq. 9). Find it: "
     "a fix ahead of the prediction must move the estimate forward."),
    (lambda *a: _step(*a, dt_in=False),
     "the prediction moved by u, not by u dt: the encoder gives a speed (m/s), the step lasts dt "
     "seconds. Find it: check the units of x + u dt."),
])


@exercise("02b", 1)
def check_step(step) -> Feedback:
    """Check ``step(x, P, u, z, dt, Q, R) -> (x_new, P_new)``: one prediction and one update.

    The reference is ``x⁻ = x + u dt``, ``P⁻ = P + Q``, ``K = P⁻ / (P⁻ + R)``,
    ``x_new = x⁻ + K (z - x⁻)``, ``P_new = (1 - K) P⁻`` (Eqs. 3-4, 9-13 with one state),
    on five cases. Never raises.
    """
    return _check_pair(step, _reference(_step), _STEP_CASES, _STEP_VARIANTS, name="one filter step",
                       names=("x_new", "P_new"),
                       fallback="Write the five lines of the filter: x⁻, P⁻, K, x_new, P_new.",
                       what=f"predict and update agree with the filter on all {len(_STEP_CASES)} cases.")


# ---------------------------------------------------------------------- Exercise 2: the steady state


def _steady(speed_std, dt, fix_std, *, Q=None, R=None, root=1.0, give="P", approx=False):
    Q = (speed_std * dt) ** 2 if Q is None else Q
    R = fix_std**2 if R is None else R
    if approx:
        K = math.sqrt(Q / R)
        return K, K * R
    P_prior = (Q + root * math.sqrt(Q * Q + 4 * Q * R)) / 2
    K = P_prior / (P_prior + R)
    return K, (1 - K) * P_prior if give == "P" else P_prior


_STEADY_CASES = [
    # speed_std (m/s), dt (s), fix_std (m)
    (0.1, 0.1, 0.1),
    (0.05, 0.2, 0.5),
    (0.3, 0.05, 0.02),
    (0.5, 1.0, 0.4),
    (0.2, 0.5, 0.3),
]

_VARIANCE = ("Find it: print your Q and R for speed_std = 0.1 m/s, dt = 0.1 s, fix_std = 0.1 m; they "
             "should be 1e-4 m² and 1e-2 m².")
_STEADY_VARIANTS = _variants([
    (lambda s, dt, f: _steady(s, dt, f, Q=s * dt, R=f),
     "Q and R are variances, and you used standard deviations: Q = (speed_std dt)², R = fix_std². "
     + _VARIANCE),
    (lambda s, dt, f: _steady(s, dt, f, Q=s * dt),
     "Q is a variance: the step's position error is speed_std dt, so Q = (speed_std dt)², not "
     "speed_std dt. " + _VARIANCE),
    (lambda s, dt, f: _steady(s, dt, f, R=f),
     "R is a variance: R = fix_std², not fix_std. " + _VARIANCE),
    (lambda s, dt, f: _steady(s, dt, f, Q=s * s),
     "Q is missing dt: a speed error of speed_std m/s moves the robot by speed_std dt metres in one "
     "step, so Q = (speed_std dt)². " + _VARIANCE),
    (lambda s, dt, f: _steady(s, dt, f, Q=s * s * dt),
     "Q = speed_std² dt is the rule for white noise in continuous time; here each step has its own "
     "speed error, held for dt seconds, so Q = (speed_std dt)². " + _VARIANCE),
    (lambda s, dt, f: _steady(s, dt, f, give="P_prior"),
     "the second number is the variance before the update, P⁻; the exercise asks for the variance "
     "after it, P = (1 - K) P⁻. Find it: your P must be smaller than R."),
    (lambda s, dt, f: _steady(s, dt, f, root=-1.0),
     "that is the other root of P⁻² - Q P⁻ - Q R = 0: it is negative, and no variance is. Take "
     "P⁻ = (Q + sqrt(Q² + 4 Q R)) / 2. Find it: your K must lie between 0 and 1."),
    (lambda s, dt, f: _steady(s, dt, f, approx=True),
     "K = sqrt(Q / R) is the approximation for Q much smaller than R; the check wants the exact "
     "steady state. Find it: solve P⁻ = (1 - K) P⁻ + Q with K = P⁻ / (P⁻ + R) exactly (a quadratic)."),
])


@exercise("02b", 2)
def check_steady_state(steady_state) -> Feedback:
    """Check ``steady_state(speed_std, dt, fix_std) -> (K, P)``: where a filter with a fix every step settles.

    The reference: ``Q = (speed_std dt)²``, ``R = fix_std²``, ``P⁻ = (Q + sqrt(Q² + 4 Q R)) / 2``,
    ``K = P⁻ / (P⁻ + R)`` and the variance after the update ``P = (1 - K) P⁻``, on five
    cases (the first is the notebook's). Never raises.

    >>> print(check_steady_state(lambda s, dt, f: (0.5, 1.0)).status)
    incorrect
    """
    return _check_pair(steady_state, _reference(_steady), _STEADY_CASES, _STEADY_VARIANTS,
                       name="steady state", names=("K", "P"),
                       fallback="In the steady state the prediction adds what the update takes away: "
                                "P⁻ = (1 - K) P⁻ + Q with K = P⁻ / (P⁻ + R). Check your answer by running "
                                "the filter for a few hundred steps and printing its last gain.",
                       what=f"the settled gain and variance are right on all {len(_STEADY_CASES)} cases.")


# ---------------------------------------------------------------------- Exercise 3: z = h x + c + v


def _linear(x, P, z, h, c, R, *, model="right", offset=True, sign=1.0):
    y = sign * (z - (h * x + (c if offset else 0.0)))
    if model == "H=1":                        # the notebook's update copied, with H = 1
        K = P / (P + R)
        return x + K * y, (1 - K) * P
    if model == "converted":                  # the reading turned into a position, R kept
        K = P / (P + R)
        return x + K * ((z - c) / h - x), (1 - K) * P
    S = (h * P if model == "h not squared" else h * h * P) + R
    K = (P if model == "no h in K" else P * h) / S
    P_new = (1 - K) * P if model == "1-K" else (1 - K * h) * P
    return x + K * y, P_new


_LINEAR_CASES = [
    # x (m), P (m²), z, h, c, R: z = h x + c + v
    (2.0, 0.04, 2.9, -1.0, 5.0, 0.01),            # a range finder to a wall at 5 m
    (1.0, 0.09, 112.0, 100.0, 0.0, 25.0),         # a fix in centimetres, 5 cm noise
    (0.5, 0.2, 0.9, 1.0, 0.3, 0.05),              # a fix with a known offset of 0.3 m
    (3.0, 0.5, 6.5, 2.0, 0.0, 0.4),               # a sensor that reads 2 x
    (4.0, 0.25, 95.0, -100.0, 500.0, 16.0),       # the wall at 5 m, read in centimetres
]

_LINEAR_VARIANTS = _variants([
    (lambda *a: _linear(*a, model="H=1"),
     "this is the update for H = 1, the notebook's: with z = h x + c the matrix form gives "
     "S = h² P + R and K = P h / S, and P_new = (1 - K h) P. Find it: for the wall (h = -1) the gain "
     "must be negative, since a larger reading means the robot is further from the wall."),
    (lambda *a: _linear(*a, model="h not squared"),
     "S = h P + R: h enters S = H P Hᵀ + R twice, so S = h² P + R. Find it: for h = -1 your S must "
     "still be larger than R."),
    (lambda *a: _linear(*a, model="no h in K"),
     "K = P / S has lost its Hᵀ: K = P Hᵀ S⁻¹ = P h / S. Find it: a sensor in centimetres (h = 100) "
     "needs a gain about a hundred times smaller than one in metres."),
    (lambda *a: _linear(*a, model="1-K"),
     "the variance update lost its h: P_new = (1 - K h) P (Eq. 13 with H = [h]), not (1 - K) P. Find it: "
     "for h = -1 your (1 - K) is larger than 1, and the variance grew."),
    (lambda *a: _linear(*a, offset=False),
     "the offset c is missing from the prediction of the reading: y = z - (h x + c). Find it: the wall "
     "case, c = 5 m, gives an innovation of metres."),
    (lambda *a: _linear(*a, model="converted"),
     "turning the reading into a position, (z - c) / h, is a good idea, but that position has the "
     "variance R / h², not R. Find it: a fix in centimetres with R = 25 cm² is a fix in metres with "
     "R = 0.0025 m²."),
    (lambda *a: _linear(*a, sign=-1.0),
     "the innovation has the wrong sign: y = z - (h x + c), measured minus predicted (Eq. 9). Find it: a "
     "reading larger than the predicted h x + c must move h x towards it."),
])


@exercise("02b", 3)
def check_linear_update(linear_update) -> Feedback:
    """Check ``linear_update(x, P, z, h, c, R) -> (x_new, P_new)`` for a sensor ``z = h x + c + v``.

    The reference is Eqs. (9)-(13) with ``H = [h]``: ``y = z - (h x + c)``, ``S = h² P + R``,
    ``K = P h / S``, ``x_new = x + K y``, ``P_new = (1 - K h) P``, on five cases (a wall
    range finder, a fix in centimetres, a fix with an offset, a sensor reading 2 x, the
    wall in centimetres). Never raises.

    >>> def update(x, P, z, h, c, R):
    ...     S = h * h * P + R
    ...     K = P * h / S
    ...     return x + K * (z - h * x - c), (1 - K * h) * P
    >>> check_linear_update(update).status
    'correct'
    """
    return _check_pair(linear_update, _reference(_linear), _LINEAR_CASES, _LINEAR_VARIANTS,
                       name="sensor z = h x + c", names=("x_new", "P_new"),
                       fallback="Write Eqs. (9)-(13) with H = [h]: y = z - (h x + c), S = h² P + R, "
                                "K = P h / S, x + K y, (1 - K h) P.",
                       what=f"the update agrees with Eqs. (9)-(13) for H = [h] on all {len(_LINEAR_CASES)} "
                            "cases, a wall range finder and a fix in centimetres among them.")


# ---------------------------------------------------------------------- Exercise 4: two fixes at once


def _two(x, P, z1, s1, z2, s2, *, var=True):
    R1, R2 = (s1 * s1, s2 * s2) if var else (s1, s2)
    P_new = 1.0 / (1.0 / P + 1.0 / R1 + 1.0 / R2)
    return P_new * (x / P + z1 / R1 + z2 / R2), P_new


def _update(x, P, z, R):
    K = P / (P + R)
    return x + K * (z - x), (1 - K) * P


def _two_stale_P(x, P, z1, s1, z2, s2):
    x1, P1 = _update(x, P, z1, s1 * s1)
    K2 = P / (P + s2 * s2)                    # the second gain from the prior
    return x1 + K2 * (z2 - x1), (1 - K2) * P1


def _two_both_from_prior(x, P, z1, s1, z2, s2):
    K1, K2 = P / (P + s1 * s1), P / (P + s2 * s2)
    return x + K1 * (z1 - x) + K2 * (z2 - x), (1 - K1 - K2) * P


def _two_average(x, P, z1, s1, z2, s2):
    return _update(x, P, (z1 + z2) / 2, (s1 * s1 + s2 * s2) / 4)


def _two_first_P_kept(x, P, z1, s1, z2, s2):
    x1, P1 = _update(x, P, z1, s1 * s1)
    x2, _ = _update(x1, P1, z2, s2 * s2)
    return x2, P1


_TWO_CASES = [
    # x (m), P (m²), z1 (m), std1 (m), z2 (m), std2 (m)
    (0.0, 0.04, 0.12, 0.1, 0.05, 0.2),
    (1.0, 0.5, 1.4, 0.3, 0.9, 0.6),
    (2.0, 0.1, 2.2, 0.2, 2.5, 0.2),
    (-3.0, 2.0, -1.0, 1.5, -2.5, 0.5),
    (10.0, 0.01, 10.2, 0.05, 9.9, 0.3),
]

_TWO_VARIANTS = _variants([
    (lambda *a: _two(*a, var=False),
     "R holds variances: a fix with a standard deviation of std has R = std², not std. Find it: print "
     "the R you use for std = 0.1 m; it should be 0.01 m²."),
    (lambda *a: _update(*a[:2], a[4], a[5] ** 2),
     "only the second fix was used: the first update's result was overwritten. Feed the result of "
     "the first update (x1, P1) into the second. Find it: your answer does not change when you change z1."),
    (lambda *a: _update(*a[:3], a[3] ** 2),
     "only the first fix was used: the second update is missing, or it did not change x and P. Find it: "
     "your answer does not change when you change z2."),
    (_two_stale_P,
     "the second gain was computed from the prior P: after the first fix the variance is P1 = (1 - K1) P, "
     "and the second update starts from x1 and P1. Find it: print both gains; K2 must use P1."),
    (_two_both_from_prior,
     "both corrections were computed from the prior and added: that counts the prior twice (with two "
     "precise fixes (1 - K1 - K2) P is negative). Fuse one fix, then the other from the result. Find it: "
     "with std1 = std2 = 0.01 m and P = 1 m² your variance must be tiny and positive."),
    (_two_average,
     "the plain average of the fixes treats them as equally good: a fix with half the standard "
     "deviation deserves four times the weight (1/std²). Fuse them one after the other, each with its "
     "own R. Find it: with std2 huge, the answer must be the update with the first fix alone."),
    (_two_first_P_kept,
     "P_new is the variance after the first fix only: the second update shrinks it again, "
     "P2 = (1 - K2) P1. Find it: swap the two fixes; the variance after both must not change."),
])


@exercise("02b", 4)
def check_two_fixes(two_fixes) -> Feedback:
    """Check ``two_fixes(x, P, z1, std1, z2, std2) -> (x_new, P_new)``: two fixes fused at once.

    The reference: ``1/P_new = 1/P + 1/std1² + 1/std2²`` and
    ``x_new = P_new (x/P + z1/std1² + z2/std2²)``, which is what one update after the
    other gives, or the matrix form with ``H = [[1], [1]]``; on five cases. Never raises.

    >>> def two(x, P, z1, s1, z2, s2):
    ...     for z, s in ((z1, s1), (z2, s2)):
    ...         K = P / (P + s * s)
    ...         x, P = x + K * (z - x), (1 - K) * P
    ...     return x, P
    >>> check_two_fixes(two).status
    'correct'
    """
    return _check_pair(two_fixes, _reference(_two), _TWO_CASES, _TWO_VARIANTS, name="two fixes",
                       names=("x_new", "P_new"),
                       fallback="Fuse the first fix with the update of this notebook, then the second fix "
                                "starting from the result (or use H = [[1], [1]], R = diag(std1², std2²) in "
                                "Eqs. (10)-(13)).",
                       what=f"two fixes fused agree with the reference on all {len(_TWO_CASES)} cases, equal "
                            "and unequal fixes among them.")
