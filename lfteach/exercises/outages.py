"""Checks for the exercises of notebook 10 (sensors and GPS outages).

* :func:`check_probability_of_run`: ``p**n``, the chance of ``n`` independent
  outages in a row (Eq. 30);
* :func:`check_persistent_rule`: the persistent-outage rule of §VII, as flags
  over a series of fixes;
* :func:`check_persistent_share`: a value, the share of bursty outages that
  outlast the timeout.

Each check compares with the library (:mod:`lfteach.outages`) and, for the
mistakes learners make, says which one it is.

Examples
--------
>>> from lfteach.outages import probability_of_run
>>> check_probability_of_run(probability_of_run).status
'correct'
>>> print(check_probability_of_run(lambda p, n: p * n))       # doctest: +ELLIPSIS
[incorrect] probability of a run: for (0.005, 20) expected 9.53674e-47, got 0.1.
You multiplied p by n. ...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach import outages
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    attempted,
    call_attempt,
    check_function,
    check_value,
    correct,
    diagnose_by_variants,
    incorrect,
    not_attempted,
)
from lfteach.lessons.outages import quiet_logs

__all__ = [
    "SHARE_SETTING",
    "check_persistent_rule",
    "check_persistent_share",
    "check_probability_of_run",
    "diagnose_by_variants",
    "persistent_flags",
]


# ---------------------------------------------------------------- exercise 1: p ** n

_RUN_CASES = [(0.005, 20), (0.5, 3), (0.1, 1), (0.2, 0), (1.0, 5), (0.3, 4), (0.9, 19)]

_RUN_MISTAKES = [
    (lambda p, n: p * n,
     "You multiplied p by n. Independent events happen together with the product of their "
     "probabilities: p times itself n times, p**n."),
    (lambda p, n: (1 - p) ** n,
     "That is the chance of n steps that all HAVE a fix, (1 - p)**n. An outage step has probability p."),
    (lambda p, n: 1 - (1 - p) ** n,
     "That is the chance of at least one outage among n steps. A run needs every one of the n steps "
     "to be an outage."),
    (lambda p, n: p ** (n - 1),
     "Off by one: p**(n - 1). All n steps of the run are outages, each with probability p."),
    (lambda p, n: p ** (n + 1),
     "Off by one: p**(n + 1). The run has exactly n outage steps."),
]


def check_probability_of_run(fn) -> Feedback:
    """Check ``fn(p, n)``: the chance that ``n`` given steps are all outages, each with probability ``p``.

    Parameters
    ----------
    fn : callable
        The learner's ``probability_of_run(p, n) -> float``.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.outages.probability_of_run` to a relative
        1e-9 (no absolute slack: ``1e-46`` is not ``0``).
    """
    return check_function(
        fn,
        outages.probability_of_run,
        _RUN_CASES,
        name="probability of a run",
        rtol=1e-9,
        atol=0.0,
        diagnose=diagnose_by_variants(_RUN_MISTAKES),
        what=f"p**n on all {len(_RUN_CASES)} cases, down to 0.005**20 ~ 1e-46.",
    )


# ----------------------------------------------------- exercise 2: the persistent rule


def persistent_flags(ts, fix_valid, timeout: float) -> np.ndarray:
    """The reference: where :func:`lfteach.outages.gps_monitor_step` reports ``"persistent"``.

    The monitor starts at ``t = 0`` as if a fix had just arrived; its log
    messages are silenced.

    Parameters
    ----------
    ts : array_like, shape (N,)
        Step times, s (non-decreasing, >= 0).
    fix_valid : array_like of bool, shape (N,)
        Whether each step brought a valid fix.
    timeout : float
        Persistent-outage timeout, s.

    Returns
    -------
    ndarray of bool, shape (N,)

    Examples
    --------
    >>> persistent_flags([0.5, 1.0, 1.5, 2.0], [False] * 4, 1.0)
    array([False,  True,  True,  True])
    """
    state = outages.gps_monitor_init(0.0)
    out = []
    with quiet_logs():
        for t, ok in zip(np.asarray(ts, dtype=float).tolist(), np.asarray(fix_valid, dtype=bool).tolist(),
                         strict=True):
            state, status = outages.gps_monitor_step(state, t, ok, timeout, robot="exercise")
            out.append(status.status == "persistent")
    return np.array(out, dtype=bool)


def _rule_variant(ts, fix_valid, timeout, *, strict=False, tol=1e-9, reset=True, sticky=False):
    last, on, out = 0.0, False, []
    for t, ok in zip(np.asarray(ts, dtype=float).tolist(), np.asarray(fix_valid, dtype=bool).tolist(),
                     strict=True):
        if ok and reset:
            last = t
        gap = t - last
        late = gap > timeout if strict else gap >= timeout - tol
        on = (on or late) if sticky else late and not ok
        out.append(bool(on))
    return np.array(out, dtype=bool)


def _case_series():
    """(label, ts, fix_valid, timeout) of the four series the rule is checked on."""
    cases = []
    ts = 0.5 * np.arange(1, 12)                               # exact binary times
    cases.append(("0.5 s steps, last fix at 0.5 s", ts,
                  np.array([1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0], dtype=bool), 2.0))
    fix = np.ones(60, dtype=bool)
    fix[23:50] = False                                        # last fix at 2.3 s; 4.3 - 2.3 < 2.0 in floats
    cases.append(("a 0.1 s clock, last fix at 2.3 s", 0.1 * np.arange(1, 61), fix, 2.0))
    cases.append(("no fix at all, timeout 1 s", 0.25 * np.arange(1, 13), np.zeros(12, dtype=bool), 1.0))
    fix = np.ones(40, dtype=bool)
    fix[5:20] = False                                         # 1.5 s gap ...
    fix[21:36] = False                                        # ... a fix, another 1.5 s gap
    cases.append(("two 1.5 s gaps with a fix between", 0.1 * np.arange(1, 41), fix, 2.0))
    return cases


_RULE_MISTAKES = [
    (lambda ts, f, T: _rule_variant(ts, f, T, tol=0.0),
     "Close: on a clock built by adding 0.1 s steps, 4.3 - 2.3 is 1.9999999999999996, which is "
     "not >= 2.0. Compare with a small tolerance: t - t_last_valid >= timeout - 1e-9."),
    (lambda ts, f, T: _rule_variant(ts, f, T, strict=True),
     "Your outage becomes persistent one step late: the rule is 'time since the last valid fix "
     ">= timeout', not '>'."),
    (lambda ts, f, T: _rule_variant(ts, f, T, reset=False),
     "Every valid fix must restart the clock: set t_last_valid = t on a step with a fix."),
    (lambda ts, f, T: _rule_variant(ts, f, T, sticky=True),
     "A valid fix ends a persistent outage: the flag is False on the step with the fix and after it, "
     "until the gap reaches the timeout again."),
]


def check_persistent_rule(fn) -> Feedback:
    """Check ``fn(ts, fix_valid, timeout)``: flags of the steps in a persistent GPS outage (§VII).

    The rule: the monitor starts at ``t = 0`` as if a fix had just arrived;
    a step is in a persistent outage when it has no valid fix and the time
    since the last valid fix has reached the timeout (within 1e-9 s).

    Parameters
    ----------
    fn : callable
        The learner's ``persistent(ts, fix_valid, timeout) -> array of bool (N,)``.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.outages.gps_monitor_step` on four series
        (exact times, a 0.1 s clock, no fix at all, short gaps that must not
        count); a mismatch names the series and its first wrong step.

    Examples
    --------
    >>> check_persistent_rule(persistent_flags).status
    'correct'
    >>> print(check_persistent_rule(lambda ts, f, T: np.zeros(len(ts), dtype=bool)))
    [incorrect] persistent-outage rule: series '0.5 s steps, last fix at 0.5 s': at step 4 (t = 2.5 s)
    expected True, got False.
    """
    name = "persistent-outage rule"
    cases = _case_series()
    for label, ts, fix, timeout in cases:
        expected = persistent_flags(ts, fix, timeout)
        try:
            got = call_attempt(fn, ts.copy(), fix.copy(), timeout)
        except NotAttempted:
            return not_attempted(name)
        except Exception as exc:
            return incorrect(name, f"on the series {label!r} it raised {type(exc).__name__}: {exc}")
        g = np.asarray(got)
        if g.dtype != bool:
            try:
                g = np.asarray(got, dtype=float)
            except (TypeError, ValueError):
                return incorrect(name, f"return an array of True/False, one per step; got {got!r}")
        if g.shape != expected.shape:
            return incorrect(name, f"on the series {label!r} the result has shape {g.shape}; expected "
                                   f"one flag per step, shape {expected.shape}")
        if g.dtype != bool and not np.isin(g, (0.0, 1.0)).all():
            return incorrect(name, "return True/False flags (one per step), not other numbers")
        g = g.astype(bool)
        wrong = np.flatnonzero(g != expected)
        if wrong.size:
            k = int(wrong[0])
            msg = (f"series {label!r}: at step {k} (t = {ts[k]:.1f} s) expected {bool(expected[k])}, "
                   f"got {bool(g[k])}.")
            hint = diagnose_by_variants(_RULE_MISTAKES)(g, expected, (ts, fix, timeout))
            return incorrect(name, msg + (f"\n{hint}" if hint else ""))
    return correct(name, f"agrees with the §VII monitor on all {len(cases)} series (exact times, a 0.1 s "
                         "clock, no fix at all, short gaps that must not count).")


# ---------------------------------------------------------- exercise 3: a value

#: The setting of exercise 3: the default scenario's bursty GPS outages.
SHARE_SETTING = {"mean_duration": 1.0, "dt": 0.1, "timeout": 2.0}


def _share(mean_duration=1.0, dt=0.1, timeout=2.0) -> float:
    p_end = min(1.0, dt / mean_duration)
    return outages.probability_outage_lasts(p_end, outages.steps_to_timeout(timeout, dt))


def check_persistent_share(value) -> Feedback:
    """Check the share of bursty outages (mean 1 s, dt 0.1 s) that outlast a 2 s timeout.

    Parameters
    ----------
    value : float or None
        The learner's answer, a probability.

    Returns
    -------
    Feedback
        Expected ``(1 - 0.1)**19``: the first outage step is given, and each of
        the 19 more steps the timeout needs continues it with probability 0.9.

    Examples
    --------
    >>> check_persistent_share(0.9 ** 19).status
    'correct'
    >>> print(check_persistent_share(0.9 ** 20))       # doctest: +ELLIPSIS
    [incorrect] share of outages that turn persistent: expected 0.135085, got 0.121577.
    Off by one...
    """
    name = "share of outages that turn persistent"
    if not attempted(value):
        return not_attempted(name, "Replace ``None`` with your answer, run the cell, then run this check "
                             "again.")
    expected = _share(**SHARE_SETTING)
    known = [
        (0.9**20, "Off by one: the outage's first step is given (it is what starts the outage), so only "
                  "the 19 steps after it must continue the outage: (1 - p_end)**19."),
        (0.9**21, "Off by two: the timeout needs 20 outage steps in all, the first of which is given."),
        (0.1**19, "You used p_end as the chance to continue; each step continues the outage with "
                  "probability 1 - p_end = 0.9."),
        (0.1**20, "You used p_end as the chance to continue; each step continues the outage with "
                  "probability 1 - p_end = 0.9."),
        (1 - 0.9**19, "That is the share that ends BEFORE the timeout."),
        (0.005**20, "That is the independent model of Eq. (30); here an outage, once started, "
                    "continues with probability 1 - p_end each step."),
    ]
    try:
        v = float(value)
    except (TypeError, ValueError):
        return incorrect(name, f"expected a number (a probability), got {value!r}")
    if not math.isfinite(v):
        return incorrect(name, f"expected a probability in [0, 1], got {v!r}")
    hint = next((msg for w, msg in known if math.isclose(v, w, rel_tol=1e-3)), None)
    if hint is None and not 0.0 <= v <= 1.0:
        hint = "A share of outages is a probability, between 0 and 1."
    if hint is None:
        hint = ("p_end = dt / mean_duration = 0.1; the monitor fires after steps_to_timeout(2.0, 0.1) = 20 "
                "outage steps; the first is given and each further one continues with 1 - p_end.")
    return check_value(v, expected, name=name, rtol=1e-3, hint=hint,
                       what=f"{v:.4g}: about one outage in {1 / expected:.1f} turns persistent.")
