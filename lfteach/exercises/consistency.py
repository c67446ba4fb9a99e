"""Checks for the exercises of notebook 13 (is the filter honest? NEES and NIS).

* :func:`check_nees`: ``e^T P^-1 e`` for one pose, with the heading error
  wrapped, against :func:`lfteach.consistency.nees`; names the usual mistakes
  (the heading not wrapped, ``P`` where ``P^-1`` belongs, no ``P`` at all, the
  square root, the diagonal of ``P`` only, every entry wrapped);
* :func:`check_band`: a value, the 95 % chi-square band of a run-averaged NIS,
  against ``scipy.stats.chi2``;
* :func:`check_planted_bug`: which bug :func:`lfteach.lessons.consistency.mystery_filter`
  planted, read from the NEES and NIS plots; a wrong answer gets a hint about
  the pattern to look for;
* :func:`check_compass_nis`: the NIS of a sensor the notebook did not test, a
  compass (``H = [0, 0, 1]``, the innovation wrapped, ``sigma`` given in degrees).

Examples
--------
>>> from lfteach.consistency import nees
>>> check_nees(nees).status
'correct'
>>> print(check_nees(lambda t, e, P: float((np.subtract(t, e)) @ np.linalg.solve(P, np.subtract(t, e)))))
... # doctest: +ELLIPSIS
[incorrect] NEES: for (...) expected ..., got ....
The heading error is not wrapped...
"""

from __future__ import annotations

import numpy as np

from lfteach.angles import wrap_angle
from lfteach.consistency import chi2_band, nees
from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    correct,
    diagnose_by_variants,
    format_value,
    incorrect,
    known_mistake,
    not_attempted,
)
from lfteach.lessons.consistency import PLANTED_BUGS, reveal_planted_bug
from lfteach.progress import exercise

__all__ = [
    "BAND_SETTING",
    "COMPASS_CASES",
    "check_band",
    "check_compass_nis",
    "check_nees",
    "check_planted_bug",
    "compass_nis",
    "parse_bug",
]


# ------------------------------------------------------------ exercise 1: NEES


def _error(truth, estimate) -> np.ndarray:
    return np.asarray(truth, dtype=float) - np.asarray(estimate, dtype=float)


def _quad(e, M) -> float:
    return float(e @ M @ e)


def _unwrapped(truth, estimate, P):
    e = _error(truth, estimate)
    return _quad(e, np.linalg.inv(P))


def _wrapped_error(truth, estimate) -> np.ndarray:
    e = _error(truth, estimate)
    e[2] = wrap_angle(e[2])
    return e


_NEES_MISTAKES = [
    (lambda t, e, P: _unwrapped(t, e, P),
     "The heading error is not wrapped: truth 3.1 rad and estimate -3.1 rad are 0.08 rad apart, not "
     "6.2. Wrap the third entry of e with wrap_angle (lfteach.angles) before the quadratic form."),
    (lambda t, e, P: _quad(_wrapped_error(t, e), np.asarray(P)),
     "You used P where P^-1 belongs: e^T P e grows when the filter is *less* sure. Solve with "
     "np.linalg.solve(P, e) (or multiply by np.linalg.inv(P))."),
    (lambda t, e, P: _quad(_wrapped_error(t, e), np.eye(3)),
     "That is e^T e, the plain squared error. The NEES measures e in the filter's own units: "
     "e^T P^-1 e."),
    (lambda t, e, P: float(np.sqrt(_quad(_wrapped_error(t, e), np.linalg.inv(P)))),
     "That is the square root of the NEES (the Mahalanobis distance). Leave it squared: e^T P^-1 e, "
     "whose mean is 3 for three states."),
    (lambda t, e, P: float(np.sum(_wrapped_error(t, e) ** 2 / np.diag(P))),
     "You divided by the diagonal of P only. P has off-diagonal terms (x and y errors are "
     "correlated): use the whole inverse, e^T P^-1 e."),
    (lambda t, e, P: _quad(wrap_angle(_error(t, e)), np.linalg.inv(P)),
     "Only the heading is an angle: a 4 m error in x is 4 m, not 4 - 2 pi. Wrap the third entry of e "
     "and leave x and y alone."),
]

_P_CORRELATED = np.array([[0.04, 0.015, 0.002], [0.015, 0.09, -0.004], [0.002, -0.004, 0.01]])
_NEES_CASES = [
    # correlated P, small errors: P vs P^-1, no P, sqrt and the diagonal show here
    (np.array([2.0, 1.0, 0.3]), np.array([1.8, 1.25, 0.25]), _P_CORRELATED),
    # headings on either side of the cut: the wrap
    (np.array([5.0, -2.0, 3.1]), np.array([5.1, -2.1, -3.1]), _P_CORRELATED),
    # a position error larger than pi: wrapping every entry is wrong
    (np.array([10.0, 3.0, -0.5]), np.array([6.0, 3.5, -0.45]), np.diag([9.0, 4.0, 0.01])),
    (np.array([0.0, 0.0, -3.0]), np.array([0.3, -0.2, 3.0]), np.diag([0.25, 0.5, 0.04])),
]


@exercise("13", 1)
def check_nees(fn) -> Feedback:
    """Check ``fn(truth, estimate, P) -> float``: the NEES ``e^T P^-1 e`` of one pose, heading wrapped.

    Parameters
    ----------
    fn : callable
        ``fn(truth (3,), estimate (3,), P (3, 3)) -> float`` with ``e = truth - estimate``
        (m, m, rad) and ``P`` the filter's covariance.

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.consistency.nees` on four cases: a
        correlated ``P``, headings across the +/-pi cut, a position error
        larger than pi.

    Examples
    --------
    >>> print(check_nees(lambda t, e, P: None))     # doctest: +ELLIPSIS
    [not attempted] NEES: not attempted yet. ...
    """
    return check_function(
        fn, nees, [tuple(np.array(a, dtype=float) for a in case) for case in _NEES_CASES], name="NEES",
        rtol=1e-9, atol=1e-12, diagnose=diagnose_by_variants(_NEES_MISTAKES),
        what="equals e^T P^-1 e with the heading wrapped, for a correlated P, headings across +/-pi "
             "and a position error larger than pi.",
    )


# ------------------------------------------------------------ exercise 2: the band

#: Exercise 2: the band for the run-averaged NIS of a 2-component sensor over 30 runs, 95 %.
BAND_SETTING = {"dof": 2, "n_runs": 30, "probability": 0.95}


def _band_mistakes() -> list[tuple[object, str]]:
    from scipy.stats import chi2

    m, n, p = (BAND_SETTING[k] for k in ("dof", "n_runs", "probability"))
    lo_q, hi_q = (1 - p) / 2, (1 + p) / 2
    lo, hi = chi2_band(m, n, p)
    sd = np.sqrt(2 * m / n)
    return [
        ((hi, lo), "The band is (low, high): swap the two numbers."),
        ((chi2.ppf(lo_q, m * n), chi2.ppf(hi_q, m * n)),
         "That band is for the *sum* of the 30 NIS values. The notebook plots their mean: divide both "
         "quantiles by the number of runs."),
        ((chi2.ppf(lo_q, m), chi2.ppf(hi_q, m)),
         "That is the band for one NIS value (chi-square with 2 dof). The mean of 30 runs is much less "
         "spread: 30 times the mean is chi-square with 2 * 30 dof; take its quantiles and divide by 30."),
        ((chi2.ppf(lo_q, m) / n, chi2.ppf(hi_q, m) / n),
         "Dividing the one-value quantiles by 30 does not give the mean's band: the sum of 30 values is "
         "chi-square with 2 * 30 degrees of freedom; take the quantiles of that, then divide by 30."),
        (tuple(v / n for v in (chi2.ppf(0.05, m * n), chi2.ppf(0.95, m * n))),
         "Those are the 5 % and 95 % quantiles: a 90 % band. A two-sided 95 % band leaves 2.5 % out on "
         "each side: quantiles 0.025 and 0.975."),
        (chi2_band(3, n, p),
         "That is the NEES band for three states. A camera NIS has two components (range and bearing): "
         "2 degrees of freedom per run."),
        ((m - 1.96 * sd, m + 1.96 * sd),
         "That is the normal approximation, mean +/- 1.96 standard deviations. It is close, but the "
         "chi-square distribution is skewed: use scipy.stats.chi2.ppf."),
    ]


@exercise("13", 2)
def check_band(value) -> Feedback:
    """Check ``(low, high)``, the 95 % band of a run-averaged NIS (2 dof) over 30 runs.

    Setting: :data:`BAND_SETTING`. The expected value is
    ``chi2.ppf([0.025, 0.975], 2 * 30) / 30`` (``lfteach.consistency.chi2_band``).

    Parameters
    ----------
    value : pair of float or None
        The learner's band.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> from scipy.stats import chi2
    >>> check_band(tuple(chi2.ppf([0.025, 0.975], 60) / 30)).status
    'correct'
    >>> print(check_band((1.284, 2.716)))       # doctest: +ELLIPSIS
    [incorrect] NIS band: expected [1.349..., 2.776...], got [1.284, 2.716].
    That is the normal approximation...
    """
    name = "NIS band"
    if not attempted(value):
        return not_attempted(name, "Replace ``None`` with your (low, high) pair, run the cell, then run "
                                   "this check again.")
    try:
        got = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return incorrect(name, f"expected a pair of numbers (low, high), got {value!r}")
    if got.shape != (2,):
        return incorrect(name, f"expected a pair of numbers (low, high), got shape {got.shape}: {value!r}")
    expected = np.array(chi2_band(**BAND_SETTING))
    if np.allclose(got, expected, rtol=2e-3, atol=0.0):
        return correct(name, f"[{got[0]:.3f}, {got[1]:.3f}]: 95 % of the 30-run averages of an honest "
                             "NIS fall inside it.")
    hint = known_mistake(got, _band_mistakes(), rtol=2e-3, atol=1e-3) or (
        "30 times the mean of 30 chi-square(2) values is chi-square with 60 degrees of freedom: take its "
        "0.025 and 0.975 quantiles (scipy.stats.chi2.ppf) and divide them by 30."
    )
    return incorrect(name, f"expected {format_value(expected)}, got {format_value(got)}.\n{hint}")


# ------------------------------------------------------------ exercise 3: the planted bug

_KEYWORDS = {
    "Q too small": ("q too small", "q small", "small q", "q is too small", "q too low"),
    "R too large": ("r too large", "r large", "large r", "r too big", "r is too large", "r too high"),
    "d alpha / d y flipped": ("d alpha / d y flipped", "dalpha/dy", "d alpha/dy", "flipped", "jacobian",
                              "∂α/∂y", "dalpha/dy flipped"),
}

#: What each planted bug does to the two curves.
_SIGNATURES = {
    "Q too small": "the NEES far above its band all the time and the NIS above its band too: the filter "
                   "is overconfident everywhere (P too small)",
    "R too large": "the NEES and the NIS both below their bands all the time: the filter is "
                   "underconfident (it thinks its camera is worse than it is)",
    "d alpha / d y flipped": "the NIS inside its band while the NEES wanders out of its band, below it at "
                             "some times and above it at others, as the line of sight turns",
}


def parse_bug(answer) -> str | None:
    """Which of :data:`lfteach.lessons.consistency.PLANTED_BUGS` an answer names, or None.

    Accepts the index (0, 1, 2), the exact name, or a recognisable phrase
    ("Q too small", "R too large", "flipped"), case-insensitive.

    Examples
    --------
    >>> parse_bug(1), parse_bug("q too SMALL"), parse_bug("the flipped Jacobian entry"), parse_bug("?")
    ('R too large', 'Q too small', 'd alpha / d y flipped', None)
    """
    if isinstance(answer, bool | np.bool_):
        return None
    if isinstance(answer, int | np.integer):
        return PLANTED_BUGS[int(answer)] if 0 <= int(answer) < len(PLANTED_BUGS) else None
    if not isinstance(answer, str):
        return None
    text = " ".join(answer.lower().replace("_", " ").split())
    found = {bug for bug, words in _KEYWORDS.items() if any(w.lower() in text for w in words)}
    return found.pop() if len(found) == 1 else None


@exercise("13", 3)
def check_planted_bug(answer, seed: int) -> Feedback:
    """Check the learner's diagnosis of ``mystery_filter(seed)``.

    Parameters
    ----------
    answer : str or int or None
        One of :data:`lfteach.lessons.consistency.PLANTED_BUGS` (or its index).
    seed : int
        The seed given to :func:`lfteach.lessons.consistency.mystery_filter`.

    Returns
    -------
    Feedback
        Right, or wrong with what the named bug would look like and what to
        compare instead.

    Examples
    --------
    >>> print(check_planted_bug(None, 0))     # doctest: +ELLIPSIS
    [not attempted] planted bug: not attempted yet. ...
    >>> check_planted_bug(reveal_planted_bug(4), 4).status
    'correct'
    """
    name = "planted bug"
    if not attempted(answer):
        return not_attempted(name, "Replace ``None`` with the bug you see, e.g. \"Q too small\", run the "
                                   "cell, then run this check again.")
    truth = reveal_planted_bug(seed)
    bug = parse_bug(answer)
    if bug is None:
        options = ", ".join(f"{i}: {b!r}" for i, b in enumerate(PLANTED_BUGS))
        return incorrect(name, f"{answer!r} is not one of the bugs; answer one of {options}.")
    if bug == truth:
        return correct(name, f"it is {truth!r}: {_SIGNATURES[truth]}.")
    look = {
        "Q too small": "Is the NIS inside its band, or out of it on the same side as the NEES? And how far "
                       "is the NEES from 3?",
        "R too large": "Which side of its band is each curve on? Above means P is too small "
                       "(overconfident), below means too large (underconfident).",
        "d alpha / d y flipped": "Does the NIS agree with the NEES? A wrong Jacobian entry can leave the "
                                 "innovations looking right while the state errors are not.",
    }[truth]
    return incorrect(name, f"not {bug!r}: that bug would show {_SIGNATURES[bug]}. "
                           f"That is not what this plot shows. {look}")


# ------------------------------------------------------------ exercise 4: a compass's NIS

#: Exercise 4: ``(z, x_prior, P_prior, sigma_deg)`` cases: a compass reading (rad), the prior pose
#: and covariance, and the compass's noise in degrees. The second and third straddle +/-pi.
COMPASS_CASES = (
    (0.42, np.array([1.0, 2.0, 0.3]), _P_CORRELATED, 2.0),
    (3.1, np.array([4.0, -1.0, -3.1]), np.array([[0.3, 0.1, 0.01], [0.1, 0.2, 0.0], [0.01, 0.0, 0.004]]),
     3.0),
    (-3.0, np.array([0.0, 5.0, 3.05]), np.diag([0.5, 0.5, 0.02]), 1.0),
    (1.0, np.array([10.0, 3.0, 0.8]), np.array([[2.0, 0.3, 0.05], [0.3, 1.0, -0.02], [0.05, -0.02, 0.0025]]),
     5.0),
)


def _compass(z, x, P, sigma_deg, *, wrap=True, r=None, s=None, root=False, inverted=False):
    y = float(z) - float(np.asarray(x, dtype=float)[2])
    if wrap:
        y = float(wrap_angle(y))
    P = np.asarray(P, dtype=float)
    R = np.radians(sigma_deg) ** 2 if r is None else r(sigma_deg)
    S = P[2, 2] + R if s is None else s(P, R)
    if root:
        return abs(y) / np.sqrt(S)
    return S / y**2 if inverted else y**2 / S


def compass_nis(z, x_prior, P_prior, sigma_deg) -> float:
    """The reference: the NIS of one compass reading, ``y**2 / S``.

    A compass measures the heading: ``h(x) = theta``, ``H = [0, 0, 1]``. So the
    innovation is ``y = wrap(z - theta)`` (an angle), ``S = H P H^T + R =
    P[2, 2] + sigma**2`` with ``sigma`` in radians, and the NIS is ``y**2 / S``
    (chi-square with 1 degree of freedom for an honest filter).

    Parameters
    ----------
    z : float
        The compass reading, rad.
    x_prior : array_like, shape (3,)
        The predicted pose ``[x, y, theta]``.
    P_prior : array_like, shape (3, 3)
        Its covariance.
    sigma_deg : float
        The compass's noise standard deviation, in degrees (as a data sheet gives it).

    Returns
    -------
    float

    Examples
    --------
    >>> round(compass_nis(0.42, [1.0, 2.0, 0.3], np.diag([0.04, 0.09, 0.01]), 2.0), 4)
    1.2836
    """
    return float(_compass(z, x_prior, P_prior, sigma_deg))


_COMPASS_MISTAKES = [
    (lambda z, x, P, sd: _compass(z, x, P, sd, wrap=False),
     "The innovation is not wrapped: a reading of 3.1 rad against a predicted -3.1 rad is 0.08 rad off, "
     "not 6.2. Wrap it, y = wrap_angle(z - theta), as for the camera's bearing (erratum 4)."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, r=lambda sd: np.radians(sd)),
     "R is the variance: sigma**2, in rad**2. You added sigma itself, in rad."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, r=lambda sd: sd**2),
     "The compass's sigma is given in degrees and everything else is in radians: convert it first, "
     "np.radians(sigma_deg), then square it."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, r=lambda sd: sd),
     "R must be sigma**2 in rad**2: convert sigma from degrees (np.radians) and square it. You added "
     "the degrees themselves."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, r=lambda sd: 0.0),
     "R is missing: S = H P H^T + R. Without the compass's own noise the filter expects a perfect "
     "reading."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, s=lambda P, R: R),
     "H P H^T is missing: S = P[2, 2] + R. The predicted heading is uncertain too; that uncertainty is "
     "part of the innovation's spread."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, s=lambda P, R: P[0, 0] + R),
     "Wrong entry of P: the compass measures the heading, the third state. H = [0, 0, 1], so "
     "H P H^T = P[2, 2] (P[0, 0] is the variance of x)."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, s=lambda P, R: float(np.trace(P)) + R),
     "H P H^T with H = [0, 0, 1] picks one entry of P, P[2, 2]; the trace adds the position "
     "variances, in m^2, to an angle's."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, s=lambda P, R: float(np.sum(P[2])) + R),
     "H P H^T with H = [0, 0, 1] is the single entry P[2, 2]; you summed the whole third row."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, root=True),
     "That is the square root of the NIS, |y| / sqrt(S). The NIS is y**2 / S: chi-square with one "
     "degree of freedom, mean 1."),
    (lambda z, x, P, sd: _compass(z, x, P, sd, inverted=True),
     "Upside down: the NIS is y**2 / S (the innovation in units of its expected spread), not S / y**2."),
]


def _compass_hint(got, expected, args) -> str:
    known = diagnose_by_variants(_COMPASS_MISTAKES, rtol=1e-9, atol=1e-12)(got, expected, args)
    if known:
        return known
    z, x, P, sd = args
    y = float(wrap_angle(float(z) - float(x[2])))
    R = float(np.radians(sd) ** 2)
    return (f"Compare your pieces for this case: y = wrap(z - theta) = {y:.6g} rad, H P H^T = "
            f"P[2, 2] = {float(P[2, 2]):.6g}, R = radians(sigma)**2 = {R:.6g}, S = {float(P[2, 2]) + R:.6g}; "
            "the NIS is y**2 / S.")


@exercise("13", 4)
def check_compass_nis(fn) -> Feedback:
    """Check ``fn(z, x_prior, P_prior, sigma_deg) -> float``: the NIS of a compass reading.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`compass_nis` on :data:`COMPASS_CASES` (a correlated
        ``P``, readings across +/-pi, noise from 1 to 5 degrees). A mismatch names the
        known mistake (no wrap, sigma for sigma**2, degrees, R or H P H^T left out,
        another entry of P, the trace or the row of P, the square root, the ratio upside
        down), or else prints the case's pieces.

    Examples
    --------
    >>> check_compass_nis(compass_nis).status
    'correct'
    >>> print(check_compass_nis(lambda z, x, P, sd: (z - x[2]) ** 2 / (P[2][2] + np.radians(sd) ** 2)))
    ... # doctest: +ELLIPSIS
    [incorrect] compass NIS: for (3.1, ...) expected 1.02644, got 5701.95.
    The innovation is not wrapped...
    """
    cases = [(z, np.array(x, dtype=float), np.array(P, dtype=float), sd) for z, x, P, sd in COMPASS_CASES]
    return check_function(
        fn, compass_nis, cases, name="compass NIS", rtol=1e-9, atol=1e-12, diagnose=_compass_hint,
        what=f"y**2 / (P[2, 2] + sigma**2) with y wrapped and sigma in radians, on all {len(cases)} cases "
             "(readings across +/-pi included).",
    )
