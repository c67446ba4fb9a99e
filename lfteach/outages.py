"""Outages: when a sensor or a radio link goes quiet, and how a robot notices.

The paper loses GPS at random (Eq. 30: each step is an outage with probability
``p = 0.005``), declares an outage *persistent* once no valid fix has arrived for
a timeout (§VII), switches a follower to dead reckoning when its predecessor has
been silent for 5 s (§VIII), and falls back on the last valid encoder reading
when a reading is absurd (§VII.3). This module holds all of that, as small pure
state machines: a step takes the old state and this step's inputs and returns
the new state plus a status record. Nothing is stored between calls.

The modelling gap (erratum 8)
-----------------------------
Independent outages almost never last long. At 10 Hz a 2 s timeout needs 20
missing fixes in a row; if each step fails on its own with ``p = 0.005`` that
happens with probability ``0.005**20 ~ 1e-46`` per step, and you would wait about
``1e46`` steps (``3e37`` years) to see it once. The paper's persistent-outage
branch is dead code under its own outage model. Real outages come in bursts (a
tunnel, a building, a jammer), so this module adds two processes that do reach
the timeout:

* a **bursty** two-state (Gilbert-Elliott) chain: ``p_start`` is the chance an
  outage starts at a step, and the mean outage duration ``T`` sets the chance
  it ends, ``p_end = min(1, dt / T)``; outages last ``T / dt`` steps on average;
* **scripted** windows ``[start, end)`` in seconds, for lessons and scenarios
  that need an outage at a known time.

:func:`steps_to_timeout`, :func:`probability_of_run`,
:func:`expected_steps_to_run`, :func:`probability_outage_lasts` and
:func:`expected_outage_fraction` are the arithmetic behind that argument.

Time conventions
----------------
Times are in seconds. Every timeout here fires when the elapsed time reaches the
limit, ``elapsed >= limit``, within :data:`CLOCK_TOLERANCE` (1e-9 s) so that a
clock built by adding ``dt`` repeatedly (``0.1 + 0.1 + ...`` is
``2.0000000000000004`` after 20 steps) fires on the step a person would expect.
The same tolerance applies to the edges of scripted windows and to comparing
message stamps.

Batches
-------
The monitors and the hold are written once, with numpy: a scalar state and
scalar inputs give Python scalars (``"ok"``, ``None``, ``2.1``), and a state or
inputs with a leading axis of ``B`` rows run ``B`` monitors on one clock, row
``i`` exactly the monitor fed row ``i`` alone.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lfteach._validate import (
    bool_or_array,
    check_count,
    check_finite,
    check_nonnegative,
    check_positive,
    check_probability,
    check_rng,
)

__all__ = [
    "CLOCK_TOLERANCE",
    "LOG_MESSAGES",
    "PAPER_GPS_OUTAGE_PROBABILITY",
    "PAPER_LINK_TIMEOUT",
    "BurstyOutage",
    "GpsMonitorState",
    "GpsStatus",
    "HoldOutput",
    "HoldState",
    "LinkMonitorState",
    "LinkStatus",
    "bursty_outage_step",
    "check_outage_windows",
    "expected_outage_fraction",
    "expected_steps_to_run",
    "gps_monitor_init",
    "gps_monitor_step",
    "hold_init",
    "hold_step",
    "independent_outage_step",
    "link_monitor_init",
    "link_monitor_step",
    "outage_mask_bursty",
    "outage_mask_independent",
    "outage_runs",
    "probability_of_run",
    "probability_outage_lasts",
    "scripted_outage_active",
    "steps_to_timeout",
]

_log = logging.getLogger("lfteach.outages")

#: Per-step GPS outage probability of the paper, Eq. (30).
PAPER_GPS_OUTAGE_PROBABILITY = 0.005
#: Communication timeout of the paper, §VIII, in seconds.
PAPER_LINK_TIMEOUT = 5.0

#: Seconds: two clock readings closer than this are the same instant, so a clock built
#: by adding ``dt`` counts whole steps (a timeout of ``N * dt`` fires after exactly ``N``
#: steps, a window edge at ``k * dt`` holds step ``k``, a stamp equal to the last one is a
#: duplicate).
CLOCK_TOLERANCE = 1e-9
#: The monitors' log messages (logger ``lfteach.outages``), %-style with the robot's name first;
#: the engine's monitors log the same.
LOG_MESSAGES = {
    "gps_outage_persistent": (
        "%s: persistent GPS outage at t=%.3f s (no valid fix for %.3f s, timeout %.3f s)"
    ),
    "gps_restored": "%s: GPS restored at t=%.3f s after %.3f s without a valid fix",
    "message_ignored": "%s: ignored a message stamped %r at t=%.3f s (%s)",
    "comm_lost": "%s: communication lost at t=%.3f s (no message for %.3f s, timeout %.3f s); dead reckoning",
    "comm_restored": "%s: communication restored at t=%.3f s (message stamped %.3f s)",
}


# --------------------------------------------------------------------------- helpers


def _check_shape(shape) -> tuple[int, ...]:
    dims = (shape,) if isinstance(shape, int | np.integer) else shape
    try:
        out = tuple(check_count("shape", d) for d in dims)
    except TypeError:
        raise ValueError(f"shape must be a tuple of non-negative integers, got {shape!r}") from None
    return out


def _check_bool_array(name: str, value) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != bool:
        raise ValueError(f"{name} must be a bool or an array of bools, got {value!r}")
    return arr


def _check_flags(name: str, value) -> np.ndarray:
    """A flag (``bool`` or ``np.bool_``) or an array of flags, as a boolean array."""
    if isinstance(value, np.ndarray):
        return _check_bool_array(name, value)
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return np.asarray(value)


def _check_robot(robot) -> str:
    if not isinstance(robot, str):
        raise ValueError(f"robot must be a string naming the robot, got {robot!r}")
    return robot


def _check_clock(t, t_prev: float) -> float:
    t = check_finite("t", t)
    if t < t_prev:
        raise ValueError(f"t must not go backwards: got {t!r} after a step at {t_prev!r}")
    return t


def _end_probability(mean_duration: float, dt: float) -> float:
    return min(1.0, dt / mean_duration)


def _batch_shape(name: str, shape: tuple, state, fields: tuple) -> tuple:
    """The batch shape of a monitor step: the input's, which every state field must fit."""
    out = shape
    for field in fields:
        try:
            out = np.broadcast_shapes(out, np.shape(getattr(state, field)))
        except ValueError:
            raise ValueError(
                f"state.{field} has shape {np.shape(getattr(state, field))}, which does not fit "
                f"{name} {shape}"
            ) from None
    return out


def _rows(shape: tuple, value, dtype) -> np.ndarray:
    """A state field or an input as an array of the batch's shape (a scalar broadcasts)."""
    return np.broadcast_to(np.asarray(value, dtype=dtype), shape)


def _each(mask: np.ndarray):
    """The index of every row where ``mask`` holds (``()`` for a 0-d mask that holds)."""
    return map(tuple, np.argwhere(mask)) if mask.any() else ()


def _item(a):
    """A Python scalar for a 0-d result (``float``, ``bool``, ``str``), the array otherwise."""
    return a.item() if a.ndim == 0 else a


def _label(a):
    """:func:`_item` for an event or a reason: one row's ``""`` (nothing happened) is None."""
    out = _item(a)
    return None if isinstance(out, str) and not out else out


# ------------------------------------------------------------- independent (Eq. 30)


def independent_outage_step(rng, probability: float, shape=()):
    """Draw this step's outage flags, each an independent coin with probability ``p``.

    Implements Eq. (30) of the paper (``gpsOutageProbability = 0.005`` per step).

    A uniform number in ``[0, 1)`` is drawn per robot and compared with ``p``,
    as the paper describes, so ``p = 0`` never gives an outage and ``p = 1``
    always does.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the draws.
    probability : float
        ``p``, the chance of an outage at each step, in ``[0, 1]``.
    shape : int or tuple of int, optional
        Batch shape (one flag per robot or run). Default ``()``: one flag.

    Returns
    -------
    bool or ndarray of bool, shape ``shape``
        True where this step is an outage. A Python ``bool`` for ``shape=()``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> independent_outage_step(rng, 0.0)
    False
    >>> independent_outage_step(rng, 1.0, shape=3)
    array([ True,  True,  True])
    """
    rng = check_rng(rng)
    p = check_probability("probability", probability)
    return bool_or_array(rng.random(_check_shape(shape)) < p)


def outage_mask_independent(n_steps: int, probability: float, rng, *, shape=()) -> np.ndarray:
    """A whole time series of independent outages, Eq. (30) at every step.

    Implements Eq. (30) of the paper over ``n_steps`` steps.

    The draws are the same as calling :func:`independent_outage_step` ``n_steps``
    times with the same generator, so a lesson can switch between the two.

    Parameters
    ----------
    n_steps : int
        Number of steps, >= 0.
    probability : float
        ``p`` per step, in ``[0, 1]``.
    rng : numpy.random.Generator
        Source of the draws.
    shape : int or tuple of int, optional
        Batch shape; the mask is time-first.

    Returns
    -------
    ndarray of bool, shape (n_steps, *shape)
        True where the step is an outage.

    Examples
    --------
    >>> mask = outage_mask_independent(100_000, 0.005, np.random.default_rng(1))
    >>> mask.shape, mask.dtype
    ((100000,), dtype('bool'))
    >>> int(outage_runs(mask)[:, 1].max()) < 20      # never a 2 s gap at 10 Hz
    True
    """
    n = check_count("n_steps", n_steps)
    p = check_probability("probability", probability)
    rng = check_rng(rng)
    return rng.random((n, *_check_shape(shape))) < p


# ------------------------------------------------------------ bursty (erratum 8)


@dataclass(frozen=True)
class BurstyOutage:
    """A bursty (Gilbert-Elliott) outage process: outages start rarely and last a while.

    Not in the paper: this is the outage model erratum 8 asks for, so that the
    persistent-outage timeout of §VII is actually reached.

    Parameters
    ----------
    start_probability : float
        ``p_start``, the chance per step that an outage starts while the signal
        is up, in ``[0, 1]``. The paper's 0.005 (Eq. 30) read this way gives
        about one outage every 20 s at 10 Hz.
    mean_duration : float
        Mean length of an outage in seconds, > 0.
    dt : float
        Step length in seconds, > 0.

    Attributes
    ----------
    end_probability : float
        ``p_end = min(1, dt / mean_duration)``, the chance per step that an
        ongoing outage ends. A ``mean_duration`` shorter than ``dt`` gives
        ``p_end = 1``: every outage lasts exactly one step.
    outage_fraction : float
        Long-run fraction of steps in outage, ``p_start / (p_start + p_end)``.
    mean_run_steps : float
        Mean outage length in steps, ``1 / p_end``.

    Examples
    --------
    >>> cfg = BurstyOutage(start_probability=0.005, mean_duration=5.0, dt=0.1)
    >>> cfg.end_probability, cfg.mean_run_steps
    (0.02, 50.0)
    >>> round(cfg.outage_fraction, 3)
    0.2
    >>> mask = cfg.mask(1000, np.random.default_rng(0))
    >>> mask.shape
    (1000,)
    """

    start_probability: float
    mean_duration: float
    dt: float

    def __post_init__(self):
        p_s = check_probability("start_probability", self.start_probability)
        object.__setattr__(self, "start_probability", p_s)
        T = check_positive("mean_duration", self.mean_duration)
        object.__setattr__(self, "mean_duration", T)
        object.__setattr__(self, "dt", check_positive("dt", self.dt))

    @property
    def end_probability(self) -> float:
        return _end_probability(self.mean_duration, self.dt)

    @property
    def outage_fraction(self) -> float:
        return expected_outage_fraction(self.start_probability, self.end_probability)

    @property
    def mean_run_steps(self) -> float:
        return 1.0 / self.end_probability

    def step(self, in_outage, rng):
        """:func:`bursty_outage_step` with this configuration."""
        return bursty_outage_step(in_outage, rng, self.start_probability, self.mean_duration, self.dt)

    def mask(self, n_steps: int, rng, *, initial=False, shape=()) -> np.ndarray:
        """:func:`outage_mask_bursty` with this configuration."""
        return outage_mask_bursty(
            n_steps,
            self.dt,
            self.start_probability,
            self.mean_duration,
            rng,
            initial=initial,
            shape=shape,
        )


def bursty_outage_step(in_outage, rng, start_probability: float, mean_duration: float, dt: float):
    """Advance the bursty two-state outage chain by one step.

    While the signal is up an outage starts with probability ``p_start``; while
    in an outage it ends with probability ``p_end = min(1, dt / mean_duration)``.
    Outage lengths are then geometric with a mean of ``mean_duration / dt``
    steps, and in the long run a fraction ``p_start / (p_start + p_end)`` of
    the steps is in outage (:func:`expected_outage_fraction`). One uniform
    number is drawn per element of ``in_outage``.

    Parameters
    ----------
    in_outage : bool or array_like of bool, shape (...)
        State after the previous step (True = in an outage); one entry per
        robot or run.
    rng : numpy.random.Generator
        Source of the draws.
    start_probability : float
        ``p_start`` in ``[0, 1]``.
    mean_duration : float
        Mean outage length in seconds, > 0.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    bool or ndarray of bool, shape (...)
        The state for this step; a Python ``bool`` for scalar input.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> bursty_outage_step(False, rng, 0.0, 5.0, 0.1)     # an outage never starts
    False
    >>> bursty_outage_step(True, rng, 0.0, 0.05, 0.1)     # shorter than a step: it ends
    False
    >>> bursty_outage_step(np.array([False, False]), rng, 1.0, 5.0, 0.1)
    array([ True,  True])
    """
    state = _check_bool_array("in_outage", in_outage)
    rng = check_rng(rng)
    p_s = check_probability("start_probability", start_probability)
    p_e = _end_probability(check_positive("mean_duration", mean_duration), check_positive("dt", dt))
    u = rng.random(state.shape)
    # stay in the outage unless u < p_end; leave the good state only if u < p_start
    return bool_or_array(np.where(state, u >= p_e, u < p_s))


def outage_mask_bursty(
    n_steps: int,
    dt: float,
    start_probability: float,
    mean_duration: float,
    rng,
    initial=False,
    *,
    shape=(),
) -> np.ndarray:
    """A whole time series of the bursty outage chain of :func:`bursty_outage_step`.

    The draws are the same as stepping :func:`bursty_outage_step` ``n_steps``
    times from ``initial`` with the same generator.

    Parameters
    ----------
    n_steps : int
        Number of steps, >= 0.
    dt : float
        Step length in seconds, > 0.
    start_probability : float
        ``p_start`` in ``[0, 1]``.
    mean_duration : float
        Mean outage length in seconds, > 0.
    rng : numpy.random.Generator
        Source of the draws.
    initial : bool or array_like of bool, shape ``shape``, optional
        State before the first step. Default False (signal up).
    shape : int or tuple of int, optional
        Batch shape; the mask is time-first.

    Returns
    -------
    ndarray of bool, shape (n_steps, *shape)
        True where the step is an outage.

    Examples
    --------
    >>> mask = outage_mask_bursty(100_000, 0.1, 0.005, 5.0, np.random.default_rng(1))
    >>> int(outage_runs(mask)[:, 1].max()) >= 20     # 2 s gaps do happen
    True
    >>> outage_mask_bursty(4, 0.1, 0.0, 5.0, np.random.default_rng(1), initial=True, shape=2).shape
    (4, 2)
    """
    n = check_count("n_steps", n_steps)
    p_e = _end_probability(check_positive("mean_duration", mean_duration), check_positive("dt", dt))
    p_s = check_probability("start_probability", start_probability)
    rng = check_rng(rng)
    shape = _check_shape(shape)
    state = _check_bool_array("initial", initial)
    if state.shape not in ((), shape):
        raise ValueError(f"initial must be a bool or have shape {shape}, got shape {state.shape}")
    u = rng.random((n, *shape))
    # Stepping the chain is s_k = (u_k >= p_e) if s_{k-1} else (u_k < p_s). Each step is one of
    # four maps of the previous state: "down" or "up" whatever it was (both branches agree), "stay",
    # or "flip". So s_k is the value of the last step that set the state outright (or the initial
    # state), flipped once for every "flip" since: the same series as the loop, without the loop.
    if_up, if_down = u >= p_e, u < p_s
    sets = if_up == if_down
    flips = np.cumsum(if_down & ~if_up, axis=0)
    steps = np.arange(n).reshape(n, *(1,) * len(shape))
    last = np.maximum.accumulate(np.where(sets, steps, -1), axis=0)
    at = np.maximum(last, 0)
    set_value = np.where(last >= 0, np.take_along_axis(if_down, at, axis=0), state)
    flips_since = flips - np.where(last >= 0, np.take_along_axis(flips, at, axis=0), 0)
    return set_value ^ (flips_since % 2 == 1)


# ---------------------------------------------------------- scripted (erratum 8)


def check_outage_windows(windows) -> np.ndarray:
    """Validate scripted outage windows and return them as an array.

    Parameters
    ----------
    windows : sequence of (start, end) pairs, or array_like, shape (K, 2)
        Half-open windows ``[start, end)`` in seconds; each finite, with
        ``start >= 0`` and ``end > start``. They may overlap. ``[]`` is no window.

    Returns
    -------
    ndarray, shape (K, 2)

    Raises
    ------
    ValueError
        Naming the offending window, e.g. ``windows[1] must have end > start``.

    Examples
    --------
    >>> check_outage_windows([(10, 30), (50.5, 51)])
    array([[10. , 30. ],
           [50.5, 51. ]])
    >>> check_outage_windows([]).shape
    (0, 2)
    """
    try:
        w = np.asarray(windows, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"windows must be a sequence of (start, end) pairs, got {windows!r}") from None
    if w.size == 0:
        return np.zeros((0, 2))
    if w.ndim != 2 or w.shape[1] != 2:
        raise ValueError(f"windows must be a sequence of (start, end) pairs, got shape {w.shape}")
    for i, (start, end) in enumerate(w.tolist()):
        if not (math.isfinite(start) and math.isfinite(end)):
            raise ValueError(f"windows[{i}] must be finite, got ({start!r}, {end!r})")
        if start < 0.0:
            raise ValueError(f"windows[{i}] must start at t >= 0, got ({start!r}, {end!r})")
        if end <= start:
            raise ValueError(f"windows[{i}] must have end > start, got ({start!r}, {end!r})")
    return w


def scripted_outage_active(t, windows):
    """Whether time ``t`` falls inside a scripted outage window ``[start, end)``.

    Not in the paper: scripted windows (erratum 8) put an outage where a lesson
    needs it, e.g. "no GPS from 10 s to 40 s". Pass the whole time axis ``ts``
    to get a mask.

    Parameters
    ----------
    t : float or array_like, shape (...)
        Time(s) in seconds, finite.
    windows : sequence of (start, end) pairs, shape (K, 2)
        See :func:`check_outage_windows`. Times within ``CLOCK_TOLERANCE`` of an edge count as
        on the edge, so ``start`` is inside and ``end`` is outside even when
        ``t`` is a sum of many ``dt``.

    Returns
    -------
    bool or ndarray of bool, shape (...)
        True inside any window; a Python ``bool`` for scalar ``t``.

    Examples
    --------
    >>> scripted_outage_active(10.0, [(10.0, 30.0)])
    True
    >>> scripted_outage_active(30.0, [(10.0, 30.0)])    # half-open
    False
    >>> ts = np.arange(6) * 0.5
    >>> scripted_outage_active(ts, [(0.5, 1.0), (2.0, 9.0)])
    array([False,  True, False, False,  True,  True])
    """
    w = check_outage_windows(windows)
    tt = np.asarray(t, dtype=float)
    if not np.isfinite(tt).all():
        raise ValueError(f"t must be finite, got {t!r}")
    tk = tt[..., None]
    inside = (tk >= w[:, 0] - CLOCK_TOLERANCE) & (tk < w[:, 1] - CLOCK_TOLERANCE)
    return bool_or_array(inside.any(axis=-1))


# ------------------------------------------------------------------- run analysis


def outage_runs(mask) -> np.ndarray:
    """The runs of consecutive outage steps in a mask: where each starts and how long.

    Parameters
    ----------
    mask : array_like of bool, shape (N,)
        True where a step is an outage (0/1 integers are accepted too).

    Returns
    -------
    ndarray of int, shape (K, 2)
        One row ``(start_index, length)`` per maximal run of True, in time
        order; ``(0, 2)`` if there is none. A run cut off by either end of the
        series is included as it appears.

    Examples
    --------
    >>> outage_runs([False, True, True, False, True])
    array([[1, 2],
           [4, 1]])
    >>> outage_runs(np.zeros(5, dtype=bool)).shape
    (0, 2)
    """
    m = np.asarray(mask)
    if m.ndim != 1:
        raise ValueError(f"mask must be 1-D (one series), got shape {m.shape}")
    if m.dtype != bool:
        if not np.isin(m, (0, 1)).all():
            raise ValueError("mask must hold only booleans (or 0 and 1)")
        m = m.astype(bool)
    edges = np.diff(np.concatenate(([0], m.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    return np.stack([starts, ends - starts], axis=-1).astype(int).reshape(-1, 2)


# -------------------------------------------------------- the arithmetic (erratum 8)


def steps_to_timeout(timeout: float, dt: float) -> int:
    """How many consecutive missing steps it takes for a timeout to fire.

    ``ceil(timeout / dt)``, computed so that float round-off cannot add a step:
    ``steps_to_timeout(2.0, 0.1)`` is 20 even when the timeout arrives as
    ``0.1 + 0.1 + ...``. This matches the monitors in this module, which fire
    when ``elapsed >= timeout`` (within ``CLOCK_TOLERANCE``). A timeout shorter than a step
    still needs one missing step.

    Parameters
    ----------
    timeout : float
        Seconds, > 0.
    dt : float
        Step length in seconds, > 0.

    Returns
    -------
    int

    Examples
    --------
    >>> steps_to_timeout(2.0, 0.1)
    20
    >>> steps_to_timeout(sum([0.1] * 20), 0.1)     # 2.0000000000000004 s
    20
    >>> steps_to_timeout(2.05, 0.1)
    21
    """
    timeout = check_positive("timeout", timeout)
    dt = check_positive("dt", dt)
    return max(1, math.ceil((timeout - CLOCK_TOLERANCE) / dt))


def probability_of_run(probability: float, n_steps: int) -> float:
    """Chance that ``n`` given consecutive steps are all outages under Eq. (30).

    With independent outages of probability ``p`` per step this is ``p**n``: the
    chance that a given step begins ``n`` outages in a row. It is why the paper's
    persistent-outage branch never runs: at 10 Hz a 2 s timeout needs 20 steps,
    and ``0.005**20 ~ 9.5e-47``. Compare a bursty process with
    :func:`probability_outage_lasts`.

    Parameters
    ----------
    probability : float
        ``p`` per step, in ``[0, 1]``.
    n_steps : int
        Run length ``n``, >= 0 (``n = 0`` gives 1).

    Returns
    -------
    float

    Examples
    --------
    >>> probability_of_run(0.005, 20)
    9.5367431640625e-47
    >>> probability_of_run(0.5, 3)
    0.125
    """
    p = check_probability("probability", probability)
    n = check_count("n_steps", n_steps)
    return float(p**n)


def expected_steps_to_run(probability: float, n_steps: int) -> float:
    """Mean number of steps until ``n`` independent outages in a row first occur.

    For independent outages of probability ``p`` the waiting time to the end of
    the first run of ``n`` is ``(p**-n - 1) / (1 - p)`` steps (``n`` if
    ``p = 1``, infinite if ``p = 0``). For ``p = 0.005`` and ``n = 20`` it is
    about ``1e46`` steps: at 10 Hz, some ``3e37`` years.

    Parameters
    ----------
    probability : float
        ``p`` per step, in ``[0, 1]``.
    n_steps : int
        Run length ``n``, >= 0.

    Returns
    -------
    float
        Expected number of steps; ``inf`` if it is infinite or too large for a
        float.

    Examples
    --------
    >>> expected_steps_to_run(0.5, 3)      # fair coin: 14 tosses to see HHH
    14.0
    >>> f"{expected_steps_to_run(0.005, 20) / 10 / 3.156e7:.1e} years at 10 Hz"
    '3.3e+37 years at 10 Hz'
    """
    p = check_probability("probability", probability)
    n = check_count("n_steps", n_steps)
    if n == 0:
        return 0.0
    if p == 0.0:
        return math.inf
    if p == 1.0:
        return float(n)
    try:
        return float((p**-n - 1.0) / (1.0 - p))
    except OverflowError:
        return math.inf


def probability_outage_lasts(end_probability: float, n_steps: int) -> float:
    """Chance that an outage of the bursty chain, once started, lasts at least ``n`` steps.

    The first step of an outage is given; each further step continues it with
    probability ``1 - p_end``, so the answer is ``(1 - p_end)**(n - 1)``. With a
    5 s mean at 10 Hz (``p_end = 0.02``) two outages in three outlast a 2 s
    timeout, against ``1e-46`` for independent outages (:func:`probability_of_run`).

    Parameters
    ----------
    end_probability : float
        ``p_end`` per step, in ``[0, 1]`` (``BurstyOutage.end_probability``).
    n_steps : int
        Run length ``n``, >= 0 (``n <= 1`` gives 1).

    Returns
    -------
    float

    Examples
    --------
    >>> round(probability_outage_lasts(0.02, 20), 3)
    0.681
    """
    p_e = check_probability("end_probability", end_probability)
    n = check_count("n_steps", n_steps)
    return float((1.0 - p_e) ** max(n - 1, 0))


def expected_outage_fraction(start_probability: float, end_probability: float) -> float:
    """Long-run fraction of steps spent in outage by the bursty two-state chain.

    The stationary probability of the outage state, ``p_s / (p_s + p_e)``. With
    the paper's 0.005 as a start probability and a 5 s mean at 10 Hz, a fifth
    of the time has no GPS.

    Parameters
    ----------
    start_probability : float
        ``p_s`` in ``[0, 1]``.
    end_probability : float
        ``p_e`` in ``[0, 1]``. Not both 0 (a chain that never moves has no
        single long-run fraction).

    Returns
    -------
    float

    Examples
    --------
    >>> expected_outage_fraction(0.005, 0.02)
    0.2
    """
    p_s = check_probability("start_probability", start_probability)
    p_e = check_probability("end_probability", end_probability)
    if p_s + p_e == 0.0:
        raise ValueError(
            "start_probability and end_probability must not both be 0 (the chain never changes state)"
        )
    return float(p_s / (p_s + p_e))


# ------------------------------------------------------------- GPS monitor (§VII)


class GpsMonitorState(NamedTuple):
    """State of the persistent-GPS-outage monitor (:func:`gps_monitor_step`).

    Attributes
    ----------
    t_last_valid : float
        Time of the last valid fix, s (the start time before the first fix).
    persistent : bool
        Whether a persistent outage has been declared and not yet cleared.
    t : float
        Time of the latest step, s; the next step may not be earlier.
    """

    t_last_valid: float
    persistent: bool
    t: float


class GpsStatus(NamedTuple):
    """What :func:`gps_monitor_step` reports for one step.

    Attributes
    ----------
    status : str
        ``"ok"`` (valid fix this step), ``"outage"`` (no fix, not yet for a
        whole timeout) or ``"persistent"``.
    event : str or None
        ``"gps_outage_persistent"`` on the one step the outage becomes
        persistent, ``"gps_restored"`` on the first valid fix after that,
        otherwise None.
    time_since_fix : float
        Seconds since the last valid fix (0 on a step with a fix).
    """

    status: str
    event: str | None
    time_since_fix: float


def gps_monitor_init(t0: float = 0.0) -> GpsMonitorState:
    """Start a GPS outage monitor at time ``t0``.

    The clock starts as if a fix had arrived at ``t0``, so a robot that never
    gets one is declared persistent at ``t0 + timeout``.

    Parameters
    ----------
    t0 : float, optional
        Start time in seconds, finite.

    Returns
    -------
    GpsMonitorState

    Examples
    --------
    >>> gps_monitor_init()
    GpsMonitorState(t_last_valid=0.0, persistent=False, t=0.0)
    """
    t0 = check_finite("t0", t0)
    return GpsMonitorState(t_last_valid=t0, persistent=False, t=t0)


def gps_monitor_step(
    state: GpsMonitorState,
    t: float,
    fix_valid: bool,
    timeout: float,
    robot: str = "leader",
    *,
    log: bool = True,
) -> tuple[GpsMonitorState, GpsStatus]:
    """Advance the persistent-GPS-outage monitor by one step.

    Implements §VII of the paper: an outage becomes persistent when the time
    since the last valid fix reaches the GPS outage timeout, and ends at the next
    valid fix.

    The outage becomes persistent on the first step with
    ``t - t_last_valid >= timeout`` (within ``CLOCK_TOLERANCE``), that is at
    ``t_last_valid + timeout``, or the first step after it. That step alone
    carries the event ``"gps_outage_persistent"`` and logs one warning on the
    ``"lfteach.outages"`` logger naming the robot and the time (the paper prints
    a console message). Later steps without a fix stay ``"persistent"``
    silently. The first valid fix clears it with the event ``"gps_restored"``,
    logged at info level; a fix that ends an outage shorter than the timeout
    produces no event. What to do during an outage (predict only, use the
    encoders) is up to the estimator.

    Parameters
    ----------
    state : GpsMonitorState
        From :func:`gps_monitor_init` or the previous step.
    t : float
        Time of this step in seconds, finite, not earlier than the previous step.
    fix_valid : bool or ndarray of bool, shape (B,)
        Whether this step brought a valid fix (a reader returns NaN when there
        is none, so typically ``bool(np.isfinite(z).all())``). An array runs a
        batch of ``B`` monitors on one clock (see Notes).
    timeout : float
        GPS outage timeout in seconds, > 0 (the paper gives no value).
    robot : str, optional
        Name used in the log messages.
    log : bool, optional
        Whether to log the warning and the info message (default True). A
        Monte Carlo batch passes False and counts the events instead.

    Returns
    -------
    state : GpsMonitorState
    status : GpsStatus

    Notes
    -----
    **Batch.** With ``fix_valid`` an array of shape (B,) (or a state whose
    ``t_last_valid`` and ``persistent`` are such arrays), every row is a
    monitor of its own, all on the clock ``t``: the state's ``t_last_valid``
    and ``persistent`` become arrays (its ``t`` stays a float), and the status
    fields are arrays: ``status`` of str, ``event`` of str with ``""`` where
    a single monitor gives None, ``time_since_fix`` of float. Row ``i`` equals
    the monitor fed row ``i`` alone (tested). With ``log`` one message is
    logged per row with an event.

    Examples
    --------
    >>> s = gps_monitor_init()
    >>> for k in range(1, 25):
    ...     s, st = gps_monitor_step(s, 0.1 * k, k <= 2 or k == 24, timeout=2.0)
    ...     if st.event:
    ...         print(round(0.1 * k, 1), st.status, st.event)
    2.2 persistent gps_outage_persistent
    2.4 ok gps_restored
    >>> s, st = gps_monitor_step(gps_monitor_init(), 2.0, np.array([True, False]), timeout=2.0,
    ...                          log=False)               # two monitors at once
    >>> st.status.tolist(), st.event.tolist()
    (['ok', 'persistent'], ['', 'gps_outage_persistent'])
    """
    t = _check_clock(t, state.t)
    valid = _check_flags("fix_valid", fix_valid)
    timeout = check_positive("timeout", timeout)
    robot = _check_robot(robot)
    shape = _batch_shape("fix_valid", valid.shape, state, ("t_last_valid", "persistent"))
    valid = _rows(shape, valid, bool)
    t_last_valid = _rows(shape, state.t_last_valid, float)
    was = _rows(shape, state.persistent, bool)

    since = t - t_last_valid
    becomes = ~valid & ~was & (since >= timeout - CLOCK_TOLERANCE)
    restored = valid & was
    persistent = ~valid & (was | becomes)
    if log:
        for i in _each(becomes):
            _log.warning(
                LOG_MESSAGES["gps_outage_persistent"],
                robot,
                t,
                float(since[i]),
                timeout,
            )
        for i in _each(restored):
            _log.info(LOG_MESSAGES["gps_restored"], robot, t, float(since[i]))
    # the strings picked by small integer codes (numpy's where on string arrays is several times slower)
    status = _GPS_STATUSES[np.where(valid, 0, np.where(persistent, 2, 1))]
    event = _GPS_EVENTS[np.where(becomes, 1, np.where(restored, 2, 0))]
    new = GpsMonitorState(_item(np.where(valid, t, t_last_valid)), _item(persistent), t)
    return new, GpsStatus(_item(status), _label(event), _item(np.where(valid, 0.0, since)))


_GPS_STATUSES = np.array(["ok", "outage", "persistent"])
_GPS_EVENTS = np.array(["", "gps_outage_persistent", "gps_restored"])


# ------------------------------------------------------------ link monitor (§VIII)


class LinkMonitorState(NamedTuple):
    """State of the communication-loss monitor (:func:`link_monitor_step`).

    Attributes
    ----------
    t_last_message : float
        Receive time of the last accepted message, s (the start time before
        the first one).
    last_message_stamp : float
        Time stamp of the last accepted message, s; ``-inf`` before the first.
    dead_reckoning : bool
        Whether the link has been declared lost and not yet restored.
    t : float
        Time of the latest step, s; the next step may not be earlier.
    """

    t_last_message: float
    last_message_stamp: float
    dead_reckoning: bool
    t: float


class LinkStatus(NamedTuple):
    """What :func:`link_monitor_step` reports for one step.

    Attributes
    ----------
    mode : str
        ``"ok"`` or ``"dead_reckoning"``.
    accepted : bool
        Whether a message was accepted this step (its content may be used).
    event : str or None
        ``"comm_lost"`` on the one step the link is declared lost,
        ``"comm_restored"`` on the first accepted message after that, else None.
    reason : str or None
        Why there is nothing to use this step: ``"no_message"``,
        ``"not_finite"`` (NaN or inf stamp), ``"from_future"`` (stamp later
        than ``t``), ``"duplicate"`` (same stamp as the last accepted message)
        or ``"out_of_order"`` (older than it). None when a message was accepted.
    time_since_message : float
        Seconds since the last accepted message was received.
    message_age : float
        ``t`` minus the stamp of the newest accepted message, s: how old the
        follower's data about its predecessor is (``inf`` before the first).
    """

    mode: str
    accepted: bool
    event: str | None
    reason: str | None
    time_since_message: float
    message_age: float


def link_monitor_init(t0: float = 0.0) -> LinkMonitorState:
    """Start a communication-loss monitor at time ``t0``.

    The silence timer starts at ``t0`` (as if a message had just arrived), but
    no message stamp is known yet, so any finite stamp up to ``t`` is accepted.

    Parameters
    ----------
    t0 : float, optional
        Start time in seconds, finite.

    Returns
    -------
    LinkMonitorState

    Examples
    --------
    >>> link_monitor_init()
    LinkMonitorState(t_last_message=0.0, last_message_stamp=-inf, dead_reckoning=False, t=0.0)
    """
    t0 = check_finite("t0", t0)
    return LinkMonitorState(t_last_message=t0, last_message_stamp=-math.inf, dead_reckoning=False, t=t0)


def _check_stamps(message_stamp, rows: bool) -> np.ndarray:
    """Message stamps as a float array; a single monitor's None (no message) is NaN."""
    if message_stamp is None:
        if rows:
            raise ValueError(
                "message_stamp must be an array of stamps (NaN: no message) for a batch of monitors"
            )
        return np.asarray(math.nan)
    stamp = np.asarray(message_stamp)
    if rows and stamp.dtype.kind not in "iuf":
        raise ValueError(f"message_stamp must be an array of numbers (NaN: no message), got {stamp.dtype}")
    if not rows and (stamp.dtype.kind not in "iuf" or stamp.ndim):
        raise ValueError(f"message_stamp must be a number or None, got {message_stamp!r}")
    return stamp.astype(float)


def link_monitor_step(
    state: LinkMonitorState,
    t: float,
    message_stamp: float | None,
    timeout: float = PAPER_LINK_TIMEOUT,
    robot: str = "follower_1",
    *,
    log: bool = True,
) -> tuple[LinkMonitorState, LinkStatus]:
    """Advance a follower's communication-loss monitor by one step.

    Implements §VIII of the paper: a follower that has heard nothing from its
    predecessor for the timeout (5 s) enters dead reckoning, and leaves it on
    the next update.

    A message is accepted only if its stamp is finite, not later than ``t``
    and newer than the last accepted one. Anything else (a duplicate, a message
    overtaken by a newer one, a NaN stamp, a stamp from the future) is ignored
    with a ``reason`` and does not reset the timer, so an estimator driven by
    accepted messages never has to predict backwards (reliability case 15).

    On the first step with ``t - t_last_message >= timeout`` (within ``CLOCK_TOLERANCE``)
    the mode becomes ``"dead_reckoning"`` with the event ``"comm_lost"`` and
    one warning on the ``"lfteach.outages"`` logger; it stays so, silently,
    until the next accepted message, which gives mode ``"ok"`` and the event
    ``"comm_restored"`` (logged at info level). A silence shorter than the
    timeout produces no event.

    The timer runs on receive time, so a late but newer message still counts as
    contact; ``message_age`` says how old its content is, and the follower must
    not fuse an old predecessor position as if it were current (erratum 6).

    Parameters
    ----------
    state : LinkMonitorState
        From :func:`link_monitor_init` or the previous step.
    t : float
        Time of this step (receive time), s; finite, not earlier than the
        previous step.
    message_stamp : float or None, or ndarray of float, shape (B,)
        Time stamp of the message received this step, s, or None if none came.
        An array runs a batch of ``B`` monitors (see Notes); there NaN stands
        for "no message".
    timeout : float, optional
        Seconds of silence before the link is declared lost, > 0. Default 5 s,
        the paper's value.
    robot : str, optional
        Name used in the log messages.
    log : bool, optional
        Whether to log (default True). A Monte Carlo batch passes False.

    Returns
    -------
    state : LinkMonitorState
    status : LinkStatus

    Notes
    -----
    **Batch.** With ``message_stamp`` an array of shape (B,) (or a state whose
    fields other than ``t`` are such arrays), every row is a monitor of its
    own, all on the clock ``t``. A NaN stamp means no message came (reason
    ``"no_message"``: an array has no None; a single monitor calls a NaN stamp
    ``"not_finite"``, with the same effect). The state's fields become arrays
    (``t`` stays a float) and so do the status fields: ``mode``, ``event`` and
    ``reason`` of str, with ``""`` where a single monitor gives None. Row ``i``
    equals the monitor fed row ``i`` alone (tested). With ``log`` one message is
    logged per row with an event or an ignored message.

    Examples
    --------
    >>> s = link_monitor_init()
    >>> s, st = link_monitor_step(s, 0.1, 0.1)
    >>> st.mode, st.accepted, st.reason
    ('ok', True, None)
    >>> s, st = link_monitor_step(s, 0.2, 0.05)         # older than the last one
    >>> st.accepted, st.reason
    (False, 'out_of_order')
    >>> s, st = link_monitor_step(s, 5.1, None)         # 5 s of silence
    >>> st.mode, st.event
    ('dead_reckoning', 'comm_lost')
    >>> s, st = link_monitor_step(s, 6.0, 5.9)
    >>> st.mode, st.event, round(st.message_age, 3)
    ('ok', 'comm_restored', 0.1)
    >>> s, st = link_monitor_step(link_monitor_init(), 0.1, np.array([0.1, np.nan]), log=False)
    >>> st.accepted.tolist(), st.reason.tolist()        # two links, the second heard nothing
    ([True, False], ['', 'no_message'])
    """
    t = _check_clock(t, state.t)
    timeout = check_positive("timeout", timeout)
    robot = _check_robot(robot)
    fields = ("t_last_message", "last_message_stamp", "dead_reckoning")
    rows = isinstance(message_stamp, np.ndarray) or any(
        isinstance(getattr(state, f), np.ndarray) for f in fields
    )
    stamp = _check_stamps(message_stamp, rows)
    shape = _batch_shape("message_stamp", stamp.shape, state, fields)
    stamp = _rows(shape, stamp, float)
    t_last_message = _rows(shape, state.t_last_message, float)
    last_stamp = _rows(shape, state.last_message_stamp, float)
    was = _rows(shape, state.dead_reckoning, bool)

    # an array has no None: there a NaN stamp is "no message"; a single NaN stamp is "not_finite"
    none = np.isnan(stamp) if rows else np.asarray(message_stamp is None)
    finite = np.isfinite(stamp)
    future = finite & (stamp > t + CLOCK_TOLERANCE)
    old = finite & ~future & (stamp <= last_stamp + CLOCK_TOLERANCE)
    duplicate = old & (stamp >= last_stamp - CLOCK_TOLERANCE)
    accepted = finite & ~future & ~old
    # the strings picked by small integer codes (numpy's where on string arrays is several times slower)
    rejected = np.where(future, 3, np.where(duplicate, 4, 5))
    why = np.where(accepted, 0, np.where(none, 1, np.where(~finite, 2, rejected)))
    since = np.where(accepted, 0.0, t - t_last_message)
    age = np.where(accepted, np.maximum(0.0, t - stamp), t - last_stamp)
    lost = ~accepted & ~was & (since >= timeout - CLOCK_TOLERANCE)
    restored = accepted & was
    dead = ~accepted & (was | lost)
    if log:
        for i in _each(~accepted & ~none):
            _log.debug(
                LOG_MESSAGES["message_ignored"],
                robot,
                float(stamp[i]),
                t,
                _LINK_REASONS[why[i]],
            )
        for i in _each(lost):
            _log.warning(
                LOG_MESSAGES["comm_lost"],
                robot,
                t,
                float(since[i]),
                timeout,
            )
        for i in _each(restored):
            _log.info(LOG_MESSAGES["comm_restored"], robot, t, float(stamp[i]))
    new = LinkMonitorState(
        _item(np.where(accepted, t, t_last_message)),
        _item(np.where(accepted, stamp, last_stamp)),
        _item(dead),
        t,
    )
    status = LinkStatus(
        _item(_LINK_MODES[dead.view(np.int8)]),
        _item(accepted),
        _label(_LINK_EVENTS[np.where(lost, 1, np.where(restored, 2, 0))]),
        _label(_LINK_REASONS[why]),
        _item(since),
        _item(age),
    )
    return new, status


_LINK_REASONS = np.array(["", "no_message", "not_finite", "from_future", "duplicate", "out_of_order"])
_LINK_MODES = np.array(["ok", "dead_reckoning"])
_LINK_EVENTS = np.array(["", "comm_lost", "comm_restored"])


# ------------------------------------------------- encoder validity hold (§VII.3)


class HoldState(NamedTuple):
    """State of a last-valid-value hold (:func:`hold_step`).

    Attributes
    ----------
    last_valid : float or ndarray
        The last valid value (the initial value before the first one).
    time_invalid : float or ndarray
        Seconds since the last valid value, 0 right after one; shaped like the
        ``valid`` flags.
    """

    last_valid: float | np.ndarray
    time_invalid: float | np.ndarray


class HoldOutput(NamedTuple):
    """What :func:`hold_step` returns for one step.

    Attributes
    ----------
    value : float or ndarray
        The value to use: this step's value if valid, else the last valid one.
        Always finite.
    held : bool or ndarray of bool
        True where ``value`` is a held (old) value.
    fault : bool or ndarray of bool
        True where the input has been invalid for ``hold_time`` or longer.
    """

    value: float | np.ndarray
    held: bool | np.ndarray
    fault: bool | np.ndarray


def hold_init(initial=0.0) -> HoldState:
    """Start a hold with the value to use until the first valid reading arrives.

    Parameters
    ----------
    initial : float or array_like, shape (...), optional
        Finite starting value, e.g. ``[0.0, 0.0]`` wheel speeds for a robot
        that starts at rest. Default 0.0, which broadcasts to any value shape.

    Returns
    -------
    HoldState

    Examples
    --------
    >>> hold_init([0.0, 0.0])
    HoldState(last_valid=array([0., 0.]), time_invalid=0.0)
    """
    v = np.array(initial, dtype=float)
    if not np.isfinite(v).all():
        raise ValueError(f"initial must be finite, got {initial!r}")
    return HoldState(last_valid=float(v) if v.ndim == 0 else v, time_invalid=0.0)


def hold_step(state: HoldState, value, valid, dt: float, hold_time: float) -> tuple[HoldState, HoldOutput]:
    """Pass a valid value through; bridge an invalid one with the last valid value.

    Implements §VII.3 of the paper: an invalid measurement is replaced by the
    previous valid one, here for a bounded time (reliability case 11).

    A valid value is returned and remembered. An invalid one is replaced by the
    last valid value and flagged ``held``. Once the input has been invalid for
    ``hold_time`` seconds or more (``time_invalid >= hold_time`` within ``CLOCK_TOLERANCE``,
    so after ``steps_to_timeout(hold_time, dt)`` invalid steps) ``fault`` is
    True as well. The value returned during a fault is still the last valid
    one: it keeps anything integrating it finite, and the caller decides what
    a fault means (stop the robot, stop trusting the encoders, inflate Q). The
    first valid value clears ``held`` and ``fault``. ``hold_time = 0`` means
    no hold: the first invalid step is already a fault.

    Parameters
    ----------
    state : HoldState
        From :func:`hold_init` or the previous step.
    value : float or array_like, shape (..., m) or (...)
        This step's reading. Only entries flagged valid are used, and those
        must be finite.
    valid : bool or array_like of bool, shape (...)
        Validity of each reading, e.g. from :func:`lfteach.sensors.encoder_reading_valid`; its
        shape is the leading part of ``value``'s shape, so one flag can cover
        both wheels of a robot.
    dt : float
        Step length in seconds, > 0.
    hold_time : float
        Longest time, in seconds, to bridge with an old value, >= 0.

    Returns
    -------
    state : HoldState
    output : HoldOutput

    Examples
    --------
    >>> s = hold_init([0.0, 0.0])
    >>> s, out = hold_step(s, [10.0, 12.0], True, dt=0.1, hold_time=0.2)
    >>> for _ in range(3):
    ...     s, out = hold_step(s, [np.nan, 12.0], False, dt=0.1, hold_time=0.2)
    ...     print(out.value, out.held, out.fault)
    [10. 12.] True False
    [10. 12.] True True
    [10. 12.] True True
    """
    dt = check_positive("dt", dt)
    hold_time = check_nonnegative("hold_time", hold_time)
    ok = _check_bool_array("valid", valid)
    v = np.asarray(value, dtype=float)
    if ok.shape != v.shape[: ok.ndim]:
        raise ValueError(f"valid must have the leading shape of value {v.shape}, got shape {ok.shape}")
    ok_v = ok.reshape(ok.shape + (1,) * (v.ndim - ok.ndim))
    if (ok_v & ~np.isfinite(v)).any():
        raise ValueError("value must be finite where valid is True")
    last = np.asarray(state.last_valid, dtype=float)
    if np.broadcast_shapes(last.shape, v.shape) != v.shape:
        raise ValueError(f"state.last_valid has shape {last.shape}, which does not fit value {v.shape}")
    prev_invalid = np.asarray(state.time_invalid, dtype=float)
    if np.broadcast_shapes(prev_invalid.shape, ok.shape) != ok.shape:
        raise ValueError(
            f"state.time_invalid has shape {prev_invalid.shape}, which does not fit valid {ok.shape}"
        )

    out = np.where(ok_v, v, last)
    time_invalid = np.where(ok, 0.0, prev_invalid + dt)
    held = ~ok
    fault = held & (time_invalid >= hold_time - CLOCK_TOLERANCE)

    new = HoldState(last_valid=_item(out), time_invalid=_item(time_invalid))
    return new, HoldOutput(value=_item(out.copy()), held=_item(held), fault=_item(fault))
