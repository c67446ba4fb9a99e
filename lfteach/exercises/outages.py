"""Checks for the exercises of notebook 10 (sensors and GPS outages).

* :func:`check_probability_of_run`: ``p**n``, the chance of ``n`` independent
  outages in a row (Eq. 30);
* :func:`check_persistent_rule`: the persistent-outage rule of §VII, as flags
  over a series of fixes;
* :func:`check_persistent_share`: a value, the share of bursty outages that
  outlast the timeout;
* :func:`check_persistent_interval`: the mean time between persistent outages
  of a bursty chain, for other numbers than the notebook's (a transfer);
* :func:`check_clamp_bias`: the bias of the map clamp (Eq. 33) in closed form,
  at any distance from the edge and any noise (a transfer).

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
from lfteach.progress import exercise

__all__ = [
    "CLAMP_CASES",
    "INTERVAL_CASES",
    "SHARE_SETTING",
    "check_clamp_bias",
    "check_persistent_interval",
    "check_persistent_rule",
    "check_persistent_share",
    "check_probability_of_run",
    "clamp_bias",
    "diagnose_by_variants",
    "persistent_flags",
    "persistent_interval",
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


@exercise("10", 1)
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


@exercise("10", 2)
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


@exercise("10", 3)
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


# ------------------------------------------- exercise 4: how often does the branch run?

#: Exercise 4: ``(p_start, mean_duration, dt, timeout)`` cases. The first is not the notebook's
#: default (a hard-coded 155 s fails at once), and its timeout is exactly 15 steps. In floats
#: 0.7 / 0.1 and 2.3 / 0.1 fall just short of 7 and 23, and 2.1 / 0.3 and 1.05 / 0.15 just exceed
#: 7, so a timeout counted in steps with a bare int() or math.ceil is caught, twice each.
INTERVAL_CASES = (
    (0.01, 3.0, 0.1, 1.5),
    (0.005, 1.0, 0.1, 2.0),
    (0.02, 0.5, 0.1, 0.7),
    (0.002, 5.0, 0.05, 2.0),
    (0.001, 10.0, 0.2, 5.0),
    (0.004, 2.0, 0.3, 2.1),
    (0.01, 1.5, 0.15, 1.05),
    (0.01, 3.0, 0.1, 2.3),
)


def _interval(p_start, mean_duration, dt, timeout, *, n=None, p_end=None, lasts=None, up=True,
              seconds=True, rate=False):
    """The mean time between persistent outages, or one of its known wrong versions."""
    p_e = min(1.0, dt / mean_duration) if p_end is None else p_end
    n = outages.steps_to_timeout(timeout, dt) if n is None else n
    q = (1.0 - p_e) ** (n - 1) if lasts is None else lasts(p_e, n)
    if up is True:
        share = p_e / (p_start + p_e)                    # P(up): an outage starts only from up
    elif up is False:
        share = 1.0
    else:
        share = p_start / (p_start + p_e)                # P(out), the wrong state
    per_step = share * p_start * q                       # persistent outages per step
    if rate:
        return per_step / dt
    with np.errstate(divide="ignore"):
        steps = float(np.divide(1.0, per_step))
    return steps * dt if seconds else steps


def persistent_interval(p_start: float, mean_duration: float, dt: float, timeout: float) -> float:
    """The reference: mean time (s) between persistent outages of the bursty GPS chain.

    In the long run the chain is up a fraction ``P(up) = p_end / (p_start + p_end)``
    of the steps, and an outage starts on a step with probability ``P(up) p_start``.
    Each outage independently lasts long enough to be declared persistent with
    probability ``(1 - p_end)**(n - 1)``, ``n = steps_to_timeout(timeout, dt)``.
    Persistent outages therefore come at a rate of ``P(up) p_start (1 - p_end)**(n - 1)``
    per step, and the mean time between two of them is ``dt`` over that rate.

    Parameters
    ----------
    p_start : float
        Chance per step that an outage starts while the GPS is up, in (0, 1].
    mean_duration : float
        Mean outage length ``T``, s (``p_end = min(1, dt / T)``).
    dt : float
        Step, s.
    timeout : float
        Persistent-outage timeout, s.

    Returns
    -------
    float
        Seconds; ``inf`` when no outage can ever turn persistent.

    Examples
    --------
    >>> round(persistent_interval(0.005, 1.0, 0.1, 2.0), 1)      # the default: every 2.6 minutes
    155.5
    """
    return _interval(p_start, mean_duration, dt, timeout)


def _floor_steps(timeout, dt):
    return int(timeout / dt)


def _ceil_steps(timeout, dt):
    return math.ceil(timeout / dt)


_INTERVAL_MISTAKES = [
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, up=False),
     "You used p_start as the chance per step that an outage starts. It is that only while the GPS is "
     "up, and the chain is up a fraction P(up) = p_end / (p_start + p_end) of the time: starts per step "
     "= P(up) * p_start. (With a long mean duration the difference is large.)"),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, up=None),
     "You multiplied by P(out) = p_start / (p_start + p_end). An outage starts from the up state: "
     "starts per step = P(up) * p_start, with P(up) = p_end / (p_start + p_end)."),
    # before the exponent off by one, which gives the same number where ceil adds a step; the first
    # case has an exact timeout, so a wrong exponent fails there and is named by the next entry
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, n=_ceil_steps(to, dt)),
     "Your timeout in steps is one too many on a case like 2.1 s at 0.3 s: 2.1 / 0.3 is "
     "7.000000000000001 in floats, and math.ceil makes it 8. Use outages.steps_to_timeout(timeout, dt)."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, lasts=lambda pe, n: (1 - pe) ** n),
     "Off by one: (1 - p_end)**n. The outage's first step is given (it starts the outage); only the "
     "n - 1 steps after it must continue it: (1 - p_end)**(n - 1), as in Exercise 3."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, lasts=lambda pe, n: pe ** (n - 1)),
     "You used p_end as the chance that an outage continues; each step continues it with "
     "probability 1 - p_end."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, p_end=min(1.0, 1.0 / T)),
     "p_end is the chance per STEP that an outage ends: dt / mean_duration, not 1 / mean_duration "
     "(that would be per second)."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, n=_floor_steps(to, dt)),
     "Your timeout in steps is one short on a case like 0.7 s at 0.1 s: 0.7 / 0.1 is "
     "6.999999999999999 in floats, and int() makes it 6. Use outages.steps_to_timeout(timeout, dt)."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, seconds=False),
     "That is the mean number of STEPS between persistent outages; the question asks for seconds: "
     "multiply by dt."),
    (lambda ps, T, dt, to: _interval(ps, T, dt, to, rate=True),
     "That is the rate (persistent outages per second); the mean time between two of them is its "
     "inverse."),
    (lambda ps, T, dt, to: outages.expected_steps_to_run(ps, outages.steps_to_timeout(to, dt)) * dt,
     "That is the wait under independent outages (Eq. 30, erratum 8). Here outages are bursty: one "
     "starts with p_start and then continues with 1 - p_end per step."),
]


def _interval_hint(got, expected, args) -> str:
    """A known mistake, or the intermediate numbers of the failing case to compare with."""
    known = diagnose_by_variants(_INTERVAL_MISTAKES, rtol=1e-6)(got, expected, args)
    if known:
        return known
    p_s, T, dt, timeout = args
    p_e = min(1.0, dt / T)
    n = outages.steps_to_timeout(timeout, dt)
    q = (1 - p_e) ** (n - 1)
    up = p_e / (p_s + p_e)
    return (f"Compare your intermediate numbers for this case: p_end = {p_e:.6g}, n = {n} steps, "
            f"share that turns persistent {q:.6g}, P(up) = {up:.6g}, persistent outages per step "
            f"{up * p_s * q:.6g}; the mean time between them is dt over that.")


@exercise("10", 4)
def check_persistent_interval(fn) -> Feedback:
    """Check ``fn(p_start, mean_duration, dt, timeout)``: seconds between persistent outages, on average.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`persistent_interval` on :data:`INTERVAL_CASES` to a
        relative 1e-6. A mismatch names the known mistake (P(up) left out, an
        exponent off by one, p_end for the chance to continue, 1 / T for p_end, a
        timeout in steps rounded by int or ceil, steps instead of seconds, the
        rate instead of the time, the independent model), or else prints the
        case's intermediate numbers.

    Examples
    --------
    >>> check_persistent_interval(persistent_interval).status
    'correct'
    >>> print(check_persistent_interval(lambda ps, T, dt, to: 155.457))     # doctest: +ELLIPSIS
    [incorrect] mean time between persistent outages: for (0.01, 3, 0.1, 1.5) expected 20.8963, got 155.457.
    Compare your intermediate numbers for this case: p_end = 0.0333333, n = 15 steps, ...
    """
    return check_function(
        fn,
        persistent_interval,
        INTERVAL_CASES,
        name="mean time between persistent outages",
        rtol=1e-6,
        atol=0.0,
        diagnose=_interval_hint,
        what=f"P(up) p_start (1 - p_end)**(n - 1) persistent outages per step, on all "
             f"{len(INTERVAL_CASES)} cases (timeouts of 0.7 s to 5 s, steps of 0.05 s to 0.3 s).",
    )


# ------------------------------------------------ exercise 5: the clamp's bias in closed form

#: Exercise 5: ``(distance from the edge, sigma)`` cases, m. The first is the notebook's 0.2 m, 0.5 m.
CLAMP_CASES = ((0.2, 0.5), (0.5, 1.0), (1.0, 2.0), (0.05, 0.1), (0.0, 0.5), (0.8, 0.5), (1.5, 0.5))


def _pdf(a):
    return math.exp(-0.5 * a * a) / math.sqrt(2.0 * math.pi)


def _cdf(a):
    return 0.5 * math.erfc(-a / math.sqrt(2.0))


def clamp_bias(distance: float, sigma: float) -> float:
    """The reference: mean GPS fix minus truth for a robot ``distance`` metres inside the map's edge.

    A fix is ``X = d + sigma * noise`` clamped at the edge, ``max(X, 0)`` (Eq. 33; the
    far edge is ignored). With ``a = d / sigma``, the fixes the clamp leaves alone
    (``X > 0``) contribute ``sigma * phi(a)`` above the truth on average, and those it
    moves onto the edge sit ``d`` below the truth, with probability ``Phi(-a)``::

        bias = sigma * phi(a) - d * Phi(-a)

    Parameters
    ----------
    distance : float
        ``d >= 0``, m from the edge.
    sigma : float
        Noise standard deviation, m (> 0).

    Returns
    -------
    float
        m, positive: the fixes are biased into the map.

    Examples
    --------
    >>> round(clamp_bias(0.0, 0.5), 4), round(clamp_bias(0.2, 0.5), 4)   # at the edge: sigma / sqrt(2 pi)
    (0.1995, 0.1152)
    """
    d, s = float(distance), float(sigma)
    a = d / s
    return s * _pdf(a) - d * _cdf(-a)


def _clamp_variant(d, s, *, scale=None, a=None, pdf=_pdf, tail=lambda a: _cdf(-a), minus_d=True):
    scale = s if scale is None else scale
    a = d / s if a is None else a
    mean_fix = scale * pdf(a) - d * tail(a) + d
    return mean_fix - d if minus_d else mean_fix


_CLAMP_MISTAKES = [
    (lambda d, s: s * _pdf(d / s),
     "You left out the clamped fixes: those that would land beyond the edge sit on it, d below the "
     "truth, with probability Phi(-d / sigma). Add their share, -d * Phi(-d / sigma)."),
    (lambda d, s: _clamp_variant(d, s, tail=lambda a: _cdf(a)),
     "The chance that a fix lands beyond the edge is Phi(-d / sigma) (small for a robot far inside), "
     "not Phi(d / sigma)."),
    (lambda d, s: _clamp_variant(d, s, minus_d=False),
     "That is the mean fix, measured from the edge. The bias is the mean fix minus the truth: "
     "subtract d."),
    (lambda d, s: _clamp_variant(d, s, scale=s * s, a=d / (s * s)),
     "You used the variance sigma**2 where the standard deviation sigma belongs (a = d / sigma, and "
     "sigma * phi(a)). With sigma = 0.5 m the two differ by a factor of two."),
    (lambda d, s: _clamp_variant(d, s, scale=s * s),
     "The first term is sigma * phi(d / sigma), with the standard deviation, not the variance "
     "sigma**2."),
    (lambda d, s: s / math.sqrt(2.0 * math.pi),
     "That is the bias at the edge itself, sigma / sqrt(2 pi), whatever d is. Further in, fewer fixes "
     "are clamped: the bias depends on a = d / sigma."),
    (lambda d, s: _clamp_variant(d, s, pdf=lambda a: math.exp(-0.5 * a * a)),
     "The normal density is exp(-a**2 / 2) / sqrt(2 pi): the 1 / sqrt(2 pi) is missing."),
    (lambda d, s: -clamp_bias(d, s),
     "The sign is flipped: the bias is the mean fix minus the truth, and the clamp moves fixes INTO "
     "the map, so it is positive."),
    (lambda d, s: s * _pdf(d / s) / _cdf(d / s),
     "That is the mean error of the fixes the clamp left alone, E[X - d | X > 0]. The clamped ones "
     "count too: they sit on the edge, d below the truth."),
]


def _clamp_hint(got, expected, args) -> str:
    known = diagnose_by_variants(_CLAMP_MISTAKES, rtol=1e-6, atol=1e-12)(got, expected, args)
    if known:
        return known
    d, s = args
    a = d / s
    return (f"Compare your pieces for this case: a = d / sigma = {a:.6g}, sigma * phi(a) = {s * _pdf(a):.6g} "
            f"(the unclamped fixes), Phi(-a) = {_cdf(-a):.6g} (the share that is clamped), "
            f"d * Phi(-a) = {d * _cdf(-a):.6g}; the bias is the first minus the last.")


@exercise("10", 5)
def check_clamp_bias(fn) -> Feedback:
    """Check ``fn(distance, sigma)``: the bias of the map clamp (Eq. 33) in closed form.

    Parameters
    ----------
    fn : callable
        The learner's ``clamp_bias(d, sigma) -> float``, m.

    Returns
    -------
    Feedback
        Compared with :func:`clamp_bias` on :data:`CLAMP_CASES` (relative 1e-6; the
        far cases to 1e-9 m). A mismatch names the known mistake (the clamped fixes
        left out, Phi(d / sigma) for the tail, the mean fix instead of the bias,
        the variance for the deviation, the edge's value everywhere, the density
        without 1 / sqrt(2 pi), the sign, the mean of the unclamped fixes only), or
        else prints the case's intermediate numbers.

    Examples
    --------
    >>> check_clamp_bias(clamp_bias).status
    'correct'
    >>> print(check_clamp_bias(lambda d, s: 0.5 / math.sqrt(2 * math.pi)))    # doctest: +ELLIPSIS
    [incorrect] bias of the map clamp: for (0.2, 0.5) expected 0.115219, got 0.199471.
    That is the bias at the edge itself...
    """
    return check_function(
        fn,
        clamp_bias,
        CLAMP_CASES,
        name="bias of the map clamp",
        rtol=1e-6,
        atol=1e-9,
        diagnose=_clamp_hint,
        what=f"sigma phi(d / sigma) - d Phi(-d / sigma) on all {len(CLAMP_CASES)} cases, from the edge to "
             "3 sigma inside, for sigma from 0.1 m to 2 m.",
    )
