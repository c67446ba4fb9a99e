"""Is the filter honest about its own uncertainty? NEES, NIS and the chi-square test.

An EKF reports a covariance ``P`` next to every estimate. A filter is
*consistent* when that covariance matches the errors it actually makes: the
errors are as large as ``P`` says, no larger (overconfident) and no smaller
(underconfident). Two normalised squared errors measure this:

* **NEES**, the normalised estimation error squared, ``eps = e^T P^-1 e`` with
  ``e = truth - estimate`` (the heading difference wrapped). It needs the truth,
  so it exists only in simulation. For a consistent filter with ``n`` states it
  is chi-square distributed with ``n`` degrees of freedom: mean ``n``.
* **NIS**, the normalised innovation squared, ``nu = y^T S^-1 y`` with the
  innovation ``y`` of Eq. (9) and its covariance ``S`` of Eq. (10). It needs no
  truth, so a real robot can compute it; chi-square with ``m`` (the number of
  measurement components) degrees of freedom.

One run is too noisy to judge, so the test averages over ``N`` Monte Carlo runs
at every step: ``N`` times the average of ``N`` chi-square(n) values is
chi-square(``N n``), which gives a band the *run average* should stay inside
95% of the time (:func:`chi2_band`; 50 runs, 3 states: [2.36, 3.72]).

Two things make the textbook test too strict for a whole trajectory, and the
verdict (:func:`consistency_verdict`) allows for both:

* The step averages are strongly correlated in time (the filter's error at one
  step is mostly the error of the step before), so the share of steps inside
  the band scatters much more than for independent steps. The verdict asks for
  at least 75% of the steps inside, not 95%.
* For the same reason, the time-mean of the averages carries far less
  information than its ``N x steps`` values suggest; a chi-square band on it
  would be under 2% wide (50 runs of 600 steps) and fail good filters. The
  verdict instead asks that the time-mean lies within a factor
  :data:`MEAN_BAND_FACTOR` (1.2) of ``n``: for 3 states ``[2.5, 3.6]``. A
  covariance scaled by ``c`` scales the NEES by ``1 / c``, so this accepts a
  covariance that is right to within 20% either way, which is as well as a
  50-run batch can tell.

NEES catches faults that NIS misses. With a flipped sign of ``d alpha / d y``
the camera innovations still look plausible, yet the state errors do not match
``P``. The reverse happens too: with ``Q`` ten times too large the NEES can
still scrape through while the NIS sits below its band. And NIS is all a robot
has outside simulation.

The wheel encoders give no NIS in the simulation's default design (erratum 2,
design a): they are the prediction's *input*, not a measurement, so there is no
encoder innovation. Design (b), the state augmented with ``[v, omega]`` and the
encoders as a measurement, would give one (chi-square with 2 dof).

Everything here broadcasts over leading batch axes and accepts NaN for "no
value" (a step without an update, a run that stopped); no function warns.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from lfteach._validate import SYMMETRY_RTOL, check_count, check_nonnegative, check_probability
from lfteach.angles import angle_diff

__all__ = [
    "MEAN_BAND_FACTOR",
    "PHASES",
    "Verdict",
    "average_over_runs",
    "chi2_band",
    "consistency_verdict",
    "nees",
    "nis",
    "phase_breakdown",
    "phase_masks",
    "result_nees",
    "result_nis",
    "result_windows",
]

#: The time-mean of the run-averaged NEES/NIS must lie in ``[dof / 1.2, 1.2 dof]``.
MEAN_BAND_FACTOR = 1.2

#: The phases of :func:`phase_masks`, in order.
PHASES = ("before", "during", "after", "nominal")


# ---------------------------------------------------------------- small checks


def _float_array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None


def _open_probability(name: str, value) -> float:
    p = check_probability(name, value)
    if not 0.0 < p < 1.0:
        raise ValueError(f"{name} must be in (0, 1), got {p!r}")
    return p


def _band(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high) of numbers, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"{name} must be a finite pair with low <= high, got {value!r}")
    return lo, hi


def _runs_by_time(name: str, values) -> np.ndarray:
    v = _float_array(name, values)
    if v.ndim != 2:
        raise ValueError(f"{name} must have shape (runs, time), got {v.shape}")
    if (v < 0).any():        # NaN compares False: "no value" is allowed
        raise ValueError(f"{name} must be >= 0 (a NEES or NIS) or NaN, got a negative value")
    return v


# ------------------------------------------------------------ NEES and NIS


def _cholesky(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cholesky factors of a batch ``(..., n, n)`` and where they exist; identity elsewhere."""
    n = P.shape[-1]
    eye = np.eye(n)
    try:
        return np.linalg.cholesky(P), np.ones(P.shape[:-2], dtype=bool)
    except np.linalg.LinAlgError:
        pass
    # Some matrices are not positive definite: find them, then factor the rest.
    pd = np.linalg.eigvalsh(P).min(axis=-1) > 0.0
    P = np.where(pd[..., None, None], P, eye)
    try:
        return np.linalg.cholesky(P), pd
    except np.linalg.LinAlgError:       # an eigenvalue barely above 0 that Cholesky refuses
        flat = P.reshape(-1, n, n)
        L = np.empty_like(flat)
        ok = pd.reshape(-1).copy()
        for i, A in enumerate(flat):
            try:
                L[i] = np.linalg.cholesky(A)
            except np.linalg.LinAlgError:
                L[i], ok[i] = eye, False
        return L.reshape(P.shape), ok.reshape(pd.shape)


def _normalised_square(e: np.ndarray, P, e_name: str, P_name: str):
    """``e^T P^-1 e`` over a batch, NaN where ``e`` or ``P`` is not finite or ``P`` is not PD."""
    P = _float_array(P_name, P)
    if e.ndim < 1:
        raise ValueError(f"{e_name} must be a vector (..., n), got a scalar")
    n = e.shape[-1]
    if P.ndim < 2 or P.shape[-2:] != (n, n):
        raise ValueError(f"{P_name} must have shape (..., {n}, {n}) for {n}-entry {e_name}, got {P.shape}")
    try:
        batch = np.broadcast_shapes(e.shape[:-1], P.shape[:-2])
    except ValueError:
        raise ValueError(
            f"{P_name} batch shape {P.shape[:-2]} does not broadcast with {e_name}'s {e.shape[:-1]}"
        ) from None
    e = np.broadcast_to(e, (*batch, n))
    P = np.broadcast_to(P, (*batch, n, n))
    ok = np.isfinite(e).all(axis=-1) & np.isfinite(P).all(axis=(-1, -2))
    P = np.where(ok[..., None, None], P, np.eye(n))
    e = np.where(ok[..., None], e, 0.0)
    asym = np.abs(P - P.mT).max(axis=(-1, -2), initial=0.0)
    if (asym > SYMMETRY_RTOL * np.abs(P).max(axis=(-1, -2), initial=0.0)).any():
        raise ValueError(f"{P_name} must be symmetric (a covariance)")
    L, pd = _cholesky(P)
    ok &= pd
    z = np.linalg.solve(L, e[..., None])[..., 0]        # L z = e, so |z|^2 = e^T P^-1 e
    out = np.where(ok, np.einsum("...i,...i->...", z, z), np.nan)
    return float(out) if out.ndim == 0 else out


def nees(truth, estimate, P, *, angular: Sequence[int] = (2,)):
    """Normalised estimation error squared ``e^T P^-1 e``, ``e = truth - estimate``.

    The angular entries of ``e`` are wrapped with :func:`lfteach.angles.angle_diff`,
    so a heading error of ``2 pi - 0.01`` counts as ``-0.01``. For a consistent
    filter the NEES is chi-square distributed with ``n`` degrees of freedom.

    Parameters
    ----------
    truth, estimate : array_like, shape (..., n)
        True and estimated states (for a pose: m, m, rad); they broadcast.
    P : array_like, shape (..., n, n)
        The filter's covariance of ``estimate`` (units of ``e`` squared),
        symmetric. It broadcasts against the states.
    angular : sequence of int, optional
        Indices of the entries that are angles (default: the heading, 2). Pass
        ``()`` for none.

    Returns
    -------
    float or ndarray, shape (...)
        NEES, dimensionless; a Python ``float`` for a single state. NaN where an
        input is NaN/inf or ``P`` is not positive definite.

    Raises
    ------
    ValueError
        If the shapes do not fit, ``P`` is not symmetric, or an ``angular`` index
        is outside the state.

    Examples
    --------
    >>> nees([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], np.diag([4.0, 1.0, 1.0]))
    0.25
    >>> # headings pi - 0.01 and -pi + 0.01 are 0.02 rad apart, not 6.26
    >>> round(nees([0.0, 0.0, np.pi - 0.01], [0.0, 0.0, -np.pi + 0.01], np.diag([1.0, 1.0, 0.01])), 6)
    0.04
    >>> nees([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], np.diag([1.0, 1.0, 0.0]))   # P singular
    nan
    """
    truth = _float_array("truth", truth)
    estimate = _float_array("estimate", estimate)
    if truth.ndim < 1 or estimate.ndim < 1:
        raise ValueError("truth and estimate must be state vectors (..., n), got a scalar")
    n = truth.shape[-1]
    if estimate.shape[-1] != n:
        raise ValueError(f"estimate must have {n} entries on its last axis like truth, got {estimate.shape}")
    try:
        with np.errstate(invalid="ignore"):      # inf - inf: NaN, reported as NaN below
            e = np.array(np.subtract(truth, estimate))
    except ValueError:
        raise ValueError(
            f"truth {truth.shape} and estimate {estimate.shape} must have broadcastable shapes"
        ) from None
    for i in angular:
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < n:
            raise ValueError(f"angular must hold state indices in [0, {n}), got {tuple(angular)!r}")
        a, b = np.broadcast_arrays(truth[..., i], estimate[..., i])
        with np.errstate(invalid="ignore"):
            e[..., i] = angle_diff(a, b)
    return _normalised_square(e, P, "truth - estimate", "P")


def nis(y, S):
    """Normalised innovation squared ``y^T S^-1 y``.

    The innovation ``y`` is Eq. (9) (its angles already wrapped, as
    :func:`lfteach.ekf.update` returns it) and ``S`` is Eq. (10). For a
    consistent filter the NIS is chi-square distributed with ``m`` degrees of
    freedom. :func:`lfteach.ekf.update` returns it as ``nis`` already; this is
    for innovations logged or computed elsewhere.

    Parameters
    ----------
    y : array_like, shape (..., m)
        Innovations, in the measurement's units.
    S : array_like, shape (..., m, m)
        Their covariances, symmetric; broadcasts against ``y``.

    Returns
    -------
    float or ndarray, shape (...)
        NIS, dimensionless; a Python ``float`` for one innovation. NaN where an
        input is NaN/inf or ``S`` is not positive definite.

    Examples
    --------
    >>> nis([1.0, 2.0], np.diag([1.0, 4.0]))
    2.0
    >>> nis([[1.0, 0.0], [0.0, 1.0]], np.eye(2) * 0.5)
    array([2., 2.])
    """
    y = _float_array("y", y)
    return _normalised_square(y, S, "y", "S")


# ------------------------------------------------------------- chi-square band


@functools.lru_cache(maxsize=512)
def _chi2_ppf(q: float, df: int) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(q, df))


def chi2_band(dof: int, n_runs: int, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided band on the mean of ``n_runs`` independent chi-square(``dof``) values.

    The sum of ``n_runs`` chi-square(``dof``) values is chi-square(``dof * n_runs``),
    so the mean stays inside

        [chi2.ppf((1 - p) / 2, dof n) / n,  chi2.ppf((1 + p) / 2, dof n) / n]

    with probability ``p``. It is the band for the run-averaged NEES or NIS at
    one step.

    Parameters
    ----------
    dof : int
        Degrees of freedom of each value (states for NEES, measurement
        components for NIS), >= 1.
    n_runs : int
        Number of values averaged (Monte Carlo runs), >= 1.
    probability : float, optional
        Coverage of the band, in (0, 1).

    Returns
    -------
    lo, hi : float

    Examples
    --------
    >>> [round(v, 2) for v in chi2_band(3, 50)]
    [2.36, 3.72]
    >>> [round(v, 2) for v in chi2_band(2, 50)]
    [1.48, 2.59]
    """
    dof = check_count("dof", dof, 1)
    n_runs = check_count("n_runs", n_runs, 1)
    p = _open_probability("probability", probability)
    df = dof * n_runs
    return _chi2_ppf((1.0 - p) / 2.0, df) / n_runs, _chi2_ppf((1.0 + p) / 2.0, df) / n_runs


def _average(v: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the non-NaN values along ``axis`` (NaN where none) and their count."""
    present = ~np.isnan(v)
    count = present.sum(axis=axis)
    with np.errstate(invalid="ignore"):          # inf + (-inf): NaN, as it should be
        total = np.where(present, v, 0.0).sum(axis=axis)
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return mean, count


def average_over_runs(values, axis: int = 0):
    """Average over Monte Carlo runs, ignoring NaN: the ANEES or ANIS per step.

    Like ``numpy.nanmean``, but a step where no run has a value gives NaN
    without a warning (no camera update at that step, for instance).

    Parameters
    ----------
    values : array_like, shape (runs, time, ...)
        NEES or NIS values, NaN where there is none.
    axis : int, optional
        The runs axis (default 0).

    Returns
    -------
    float or ndarray
        ``values`` with ``axis`` averaged out; a Python ``float`` for 1-D input.

    Examples
    --------
    >>> average_over_runs([[1.0, np.nan, np.nan], [3.0, 4.0, np.nan]])
    array([ 2.,  4., nan])
    """
    v = _float_array("values", values)
    if v.ndim == 0:
        raise ValueError("values must have a runs axis, got a scalar")
    if isinstance(axis, bool) or not isinstance(axis, int | np.integer) or not -v.ndim <= axis < v.ndim:
        raise ValueError(f"axis must be an axis of values (ndim {v.ndim}), got {axis!r}")
    mean, _ = _average(v, int(axis))
    return float(mean) if mean.ndim == 0 else mean


# ------------------------------------------------------------------- verdict


class Verdict(NamedTuple):
    """Outcome of :func:`consistency_verdict`.

    Attributes
    ----------
    passed : bool
        Both conditions hold: enough steps in ``band`` and the time-mean in ``mean_band``.
    share_in_band : float
        Fraction of the steps whose run average lies in the per-step band.
    time_mean : float
        Mean over the steps of the run averages (ANEES or ANIS).
    band : tuple of float
        Per-step band :func:`chi2_band` for ``n_runs`` runs (a step where fewer
        runs have a value uses the band for that many).
    mean_band : tuple of float
        Band the time-mean must lie in.
    dof : int
        Degrees of freedom.
    n_runs : int
        Number of runs (rows of ``values``).
    n_steps : int
        Number of steps at which at least one run has a value.
    reason : str
        One line saying what passed or what failed, and which way.
    """

    passed: bool
    share_in_band: float
    time_mean: float
    band: tuple
    mean_band: tuple
    dof: int
    n_runs: int
    n_steps: int
    reason: str


def _in_step_band(avg: np.ndarray, count: np.ndarray, dof: int, probability: float):
    """Per step: below, inside and above the chi-square band for the runs present there."""
    lo = np.full(avg.shape, np.nan)
    hi = np.full(avg.shape, np.nan)
    for c in np.unique(count[count > 0]).tolist():
        lo[count == c], hi[count == c] = chi2_band(dof, int(c), probability)
    present = count > 0
    with np.errstate(invalid="ignore"):
        below = present & (avg < lo)
        above = present & ~(avg <= hi) & ~below      # NaN average (inf - inf) counts as above
    inside = present & ~below & ~above
    return below, inside, above


def consistency_verdict(
    values, dof: int, *, probability: float = 0.95, min_share: float = 0.75, mean_band=None
) -> Verdict:
    """The Monte Carlo consistency test: is the filter's covariance honest?

    The recipe (see the module notes for why it is not the textbook 95%):

    1. average the values over runs at every step (:func:`average_over_runs`);
    2. count the steps whose average lies in :func:`chi2_band` ``(dof, n_runs)``;
    3. pass when at least ``min_share`` of the steps (those where some run has a
       value) are inside **and** the time-mean of the averages lies in
       ``mean_band``.

    Parameters
    ----------
    values : array_like, shape (runs, time)
        NEES or NIS per run and step, NaN where there is none; never negative.
    dof : int
        Degrees of freedom: 3 for the NEES of a pose, 2 for a camera or GPS NIS.
    probability : float, optional
        Coverage of the per-step band, in (0, 1).
    min_share : float, optional
        Share of steps that must be inside the band, in [0, 1].
    mean_band : (float, float), optional
        Band for the time-mean. Default ``[dof / 1.2, 1.2 dof]``
        (:data:`MEAN_BAND_FACTOR`): for 3 states ``[2.5, 3.6]``. The time
        correlation of the averages makes a chi-square band on the time-mean far
        too narrow; this one accepts a covariance that is right to within 20%,
        because a covariance scaled by ``c`` scales the NEES by ``1 / c``.

    Returns
    -------
    Verdict

    Raises
    ------
    ValueError
        If ``values`` is not 2-D, has a negative value, or has no value at all.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> e = rng.standard_normal((50, 200, 3))         # errors that match P = I exactly
    >>> v = consistency_verdict(nees(e, 0.0 * e, np.eye(3), angular=()), dof=3)
    >>> v.passed, v.mean_band
    (True, (2.5, 3.6))
    >>> v.reason
    'consistent: ...% of 200 steps in [2.36, 3.72] ...'
    >>> consistency_verdict(nees(e, 0.0 * e, np.eye(3) * 0.3, angular=()), dof=3).reason
    'inconsistent: overconfident ...'
    """
    v = _runs_by_time("values", values)
    dof = check_count("dof", dof, 1)
    p = _open_probability("probability", probability)
    need = check_probability("min_share", min_share)
    if mean_band is None:
        mean_band = (dof / MEAN_BAND_FACTOR, dof * MEAN_BAND_FACTOR)
    m_lo, m_hi = _band("mean_band", mean_band)
    n_runs = v.shape[0]
    avg, count = _average(v, 0)
    present = count > 0
    n_steps = int(present.sum())
    if n_steps == 0:
        raise ValueError("values must hold at least one value that is not NaN")
    below, inside, above = _in_step_band(avg, count, dof, p)
    share = float(inside.sum()) / n_steps
    with np.errstate(invalid="ignore"):
        time_mean = float(avg[present].mean())
    lo, hi = chi2_band(dof, n_runs, p)
    mean_ok = m_lo <= time_mean <= m_hi
    share_ok = share >= need
    passed = bool(mean_ok and share_ok)
    band_text = f"[{lo:.2f}, {hi:.2f}]"
    mean_text = f"[{m_lo:.2f}, {m_hi:.2f}]"
    if passed:
        reason = (f"consistent: {share:.0%} of {n_steps} steps in {band_text} (need {need:.0%}), "
                  f"time-mean {time_mean:.3g} in {mean_text}")
    else:
        if time_mean < m_lo:
            problems = [f"underconfident (P too large): time-mean {time_mean:.3g} below {mean_text}"]
        elif time_mean > m_hi:
            problems = [f"overconfident (P too small): time-mean {time_mean:.3g} above {mean_text}"]
        elif mean_ok:
            problems = [f"time-mean {time_mean:.3g} in {mean_text}"]
        else:
            problems = ["the time-mean is not a number (values of +inf and -inf?)"]
        if not share_ok:
            problems.append(
                f"only {share:.0%} of {n_steps} steps in {band_text} (need {need:.0%}; "
                f"{above.sum() / n_steps:.0%} above, {below.sum() / n_steps:.0%} below)"
            )
        reason = "inconsistent: " + "; ".join(problems)
    return Verdict(passed, share, time_mean, (lo, hi), (m_lo, m_hi), dof, n_runs, n_steps, reason)


# -------------------------------------------------------------------- phases


def _times(t) -> np.ndarray:
    tt = _float_array("t", t)
    if tt.ndim != 1:
        raise ValueError(f"t must have shape (N,), got {tt.shape}")
    if not np.isfinite(tt).all():
        raise ValueError("t must be finite")
    return tt


def _windows(windows) -> list[tuple[float, float]]:
    if isinstance(windows, str | bytes | dict) or not isinstance(windows, Sequence):
        raise ValueError(f"windows must be a list of (start, end) pairs in s, got {windows!r}")
    out = []
    for i, w in enumerate(windows):
        try:
            start, end = (float(v) for v in w)
        except (TypeError, ValueError):
            raise ValueError(f"windows[{i}] must be a pair (start, end) in s, got {w!r}") from None
        if not (math.isfinite(start) and math.isfinite(end) and start < end):
            raise ValueError(f"windows[{i}] must be finite with start < end, got {w!r}")
        out.append((start, end))
    return out


def phase_masks(t, windows, *, after: float = 10.0) -> dict[str, np.ndarray]:
    """Split a time axis into phases around fault windows.

    A window ``(start, end)`` is active for ``start <= t < end`` (as the
    scenario's scripted faults are). The phases, disjoint and covering ``t``:

    * ``"before"``: earlier than the first window's start;
    * ``"during"``: inside any window;
    * ``"after"``: not inside a window, but less than ``after`` s after a window
      ended (``end <= t < end + after``): the recovery;
    * ``"nominal"``: everything else.

    With no windows every step is ``"nominal"``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s.
    windows : sequence of (float, float)
        Fault windows ``(start, end)`` in s, ``start < end``; any order, may overlap.
    after : float, optional
        Length of the recovery phase after each window, s (>= 0).

    Returns
    -------
    dict of str to ndarray of bool, shape (N,)
        Keys :data:`PHASES` in order.

    Examples
    --------
    >>> m = phase_masks(np.arange(10.0), [(2.0, 4.0)], after=3.0)
    >>> {k: np.flatnonzero(v).tolist() for k, v in m.items()}
    {'before': [0, 1], 'during': [2, 3], 'after': [4, 5, 6], 'nominal': [7, 8, 9]}
    """
    tt = _times(t)
    ws = _windows(windows)
    rec = check_nonnegative("after", after)
    during = np.zeros(tt.shape, dtype=bool)
    recovering = np.zeros(tt.shape, dtype=bool)
    for start, end in ws:
        during |= (start <= tt) & (tt < end)
        recovering |= (end <= tt) & (tt < end + rec)
    first = min((s for s, _ in ws), default=-math.inf)
    before = (tt < first) & ~during
    recovering &= ~during & ~before
    nominal = ~(before | during | recovering)
    return {"before": before, "during": during, "after": recovering, "nominal": nominal}


def phase_breakdown(
    values, t, windows, dof: int, *, after: float = 10.0, probability: float = 0.95
) -> dict[str, dict]:
    """The run-averaged NEES or NIS per phase of a run with faults.

    A fault (a GPS outage, a lost link) is where a filter is most likely to
    become inconsistent; one verdict over the whole run would hide it. This
    splits the steps with :func:`phase_masks` and reports each phase.

    Parameters
    ----------
    values : array_like, shape (runs, N)
        NEES or NIS per run and step; NaN where there is none; never negative.
    t : array_like, shape (N,)
        Sample times, s.
    windows : sequence of (float, float)
        Fault windows ``(start, end)`` in s.
    dof : int
        Degrees of freedom of the values.
    after : float, optional
        Length of the recovery phase, s.
    probability : float, optional
        Coverage of the per-step band.

    Returns
    -------
    dict of str to dict
        For each phase of :data:`PHASES`: ``"mean"`` (time-mean of the run
        averages, or None for a phase without values), ``"share_in_band"``
        (share of its steps inside the per-step band, or None), ``"n_steps"``
        (steps with a value) and ``"band"`` (the per-step band for all runs).

    Examples
    --------
    >>> t = np.arange(6.0)
    >>> values = np.array([[3.0, 3.0, 30.0, 30.0, 5.0, 3.0]] * 50)
    >>> out = phase_breakdown(values, t, [(2.0, 4.0)], dof=3, after=1.0)
    >>> out["during"]["mean"], out["after"]["share_in_band"], out["nominal"]["n_steps"]
    (30.0, 0.0, 1)
    """
    v = _runs_by_time("values", values)
    tt = _times(t)
    if v.shape[1] != tt.size:
        raise ValueError(f"values must have {tt.size} steps (one per t), got shape {v.shape}")
    dof = check_count("dof", dof, 1)
    p = _open_probability("probability", probability)
    masks = phase_masks(tt, windows, after=after)
    avg, count = _average(v, 0)
    _, inside, _ = _in_step_band(avg, count, dof, p)
    band = chi2_band(dof, v.shape[0], p)
    out = {}
    for name, mask in masks.items():
        sel = mask & (count > 0)
        n = int(sel.sum())
        with np.errstate(invalid="ignore"):
            mean = float(avg[sel].mean()) if n else None
        share = float(inside[sel].sum()) / n if n else None
        out[name] = {"mean": mean, "share_in_band": share, "n_steps": n, "band": band}
    return out


# ------------------------------------------------------------- for SimResults


def _fields(result, names: tuple[str, ...]) -> list[np.ndarray]:
    """The named arrays of a result, or of a sequence of results stacked on a new runs axis."""
    if all(hasattr(result, n) for n in names):
        return [_float_array(n, getattr(result, n)) for n in names]
    if isinstance(result, Sequence) and not isinstance(result, str | bytes) and len(result) > 0:
        if all(all(hasattr(r, n) for n in names) for r in result):
            out = []
            for n in names:
                arrays = [_float_array(n, getattr(r, n)) for r in result]
                if len({a.shape for a in arrays}) != 1:
                    raise ValueError(f"results must all have the same {n} shape to be stacked, "
                                     f"got {sorted({a.shape for a in arrays})}")
                out.append(np.stack(arrays))
            return out
    raise ValueError(
        f"result must be a SimResult (or have the arrays {', '.join(names)}) or a non-empty "
        f"sequence of them, got {type(result).__name__}"
    )


def result_nees(result) -> np.ndarray:
    """NEES of every robot's pose estimate at every step of a run (or of many).

    Uses the run's ``truth``, ``estimate`` and ``covariance``, with the heading
    error wrapped (:func:`nees`).

    Parameters
    ----------
    result : SimResult, or an object with arrays truth, estimate (..., N, R, 3) and covariance
        (..., N, R, 3, 3), or a sequence of SimResults of one shape
        A batch (for instance from a Monte Carlo) keeps its leading axes.

    Returns
    -------
    ndarray, shape (N, R), or (runs, N, R) for a sequence
        Chi-square with 3 dof for a consistent filter; NaN where the covariance
        is singular.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> truth = np.zeros((2, 1, 3)); est = truth + [0.3, 0.0, 0.0]
    >>> run = SimpleNamespace(truth=truth, estimate=est, covariance=np.tile(np.eye(3), (2, 1, 1, 1)))
    >>> result_nees(run)
    array([[0.09],
           [0.09]])
    """
    truth, estimate, covariance = _fields(result, ("truth", "estimate", "covariance"))
    return np.asarray(nees(truth, estimate, covariance, angular=(2,)))


def result_nis(result, sensor: str) -> np.ndarray:
    """NIS of each robot's GPS or camera update at every step of a run (or of many).

    The simulation logs the NIS of every update it attempts (``gps_nis``,
    ``camera_nis``: 2 dof each, NaN where no update was attempted). The wheel
    encoders have none: in the default design (erratum 2, design a) they are
    the prediction's input, not a measurement. Design (b), encoders as a
    measurement of the augmented state, would give one.

    Parameters
    ----------
    result : SimResult, or an object with arrays gps_nis / camera_nis (..., N, R), or a sequence
        of SimResults of one shape
    sensor : {"gps", "camera"}
        Which update.

    Returns
    -------
    ndarray, shape (N, R), or (runs, N, R) for a sequence
        A copy.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> run = SimpleNamespace(camera_nis=np.array([[np.nan, 1.5]]), gps_nis=np.array([[2.0, np.nan]]))
    >>> result_nis(run, "camera")
    array([[nan, 1.5]])
    >>> result_nis(run, "encoders")
    Traceback (most recent call last):
    ...
    ValueError: sensor must be 'gps' or 'camera', got 'encoders' (the encoders are the prediction's ...
    """
    if sensor in ("encoder", "encoders"):
        raise ValueError(
            f"sensor must be 'gps' or 'camera', got {sensor!r} (the encoders are the prediction's input "
            "in design (a) of erratum 2, so they have no innovation and no NIS)"
        )
    if sensor not in ("gps", "camera"):
        raise ValueError(f"sensor must be 'gps' or 'camera', got {sensor!r}")
    (values,) = _fields(result, (f"{sensor}_nis",))
    return np.array(values)


def result_windows(result, *, kind: str | None = None, robot: str | None = None) -> list[tuple[float, float]]:
    """The scripted fault windows of a run, for :func:`phase_masks` and :func:`phase_breakdown`.

    Parameters
    ----------
    result : SimResult
        A run; its ``scenario["faults"]`` lists ``{"kind", "robot", "start", "end"}``.
    kind, robot : str, optional
        Keep only faults of this kind (``"gps_outage"``, ``"comm_loss"``,
        ``"camera_loss"``) or of this robot.

    Returns
    -------
    list of (float, float)
        ``(start, end)`` in s, sorted by start; empty when the run had no scripted faults.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> run = SimpleNamespace(scenario={"faults": [
    ...     {"kind": "comm_loss", "robot": "follower_1", "start": 55.0, "end": 63.0},
    ...     {"kind": "gps_outage", "robot": "leader", "start": 30.0, "end": 50.0}]})
    >>> result_windows(run), result_windows(run, kind="gps_outage")
    ([(30.0, 50.0), (55.0, 63.0)], [(30.0, 50.0)])
    """
    scenario = getattr(result, "scenario", None)
    if not isinstance(scenario, dict):
        raise ValueError(f"result must be a SimResult with a scenario dict, got {type(result).__name__}")
    faults = scenario.get("faults", [])
    if not isinstance(faults, list):
        raise ValueError(f"result.scenario['faults'] must be a list of fault dicts, got {faults!r}")
    out = []
    for i, f in enumerate(faults):
        try:
            if (kind is None or f["kind"] == kind) and (robot is None or f["robot"] == robot):
                out.append((float(f["start"]), float(f["end"])))
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"result.scenario['faults'][{i}] must have kind, robot, start and end, got {f!r}"
            ) from None
    return sorted(out)
