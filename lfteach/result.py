"""The record of one simulation run: time-first arrays, an event list, metrics, a file.

A run of the leader-follower simulation produces one :class:`SimResult`. It
holds, for every time step and every robot, what really happened (``truth``),
what each robot believed (``estimate``, and the low-pass ``filtered`` estimate of
Eq. 22 that its controller sees), how sure it was (``covariance``), what its
sensors read, which mode its GPS and its radio link were in, and what it was
commanded to do. Everything is a plain NumPy array with time on the first axis
and the robot on the second, so a whole run can be sliced, plotted and compared
without loops:

==============  ================  ====================================================
field           shape             meaning
==============  ================  ====================================================
``t``           (N,)              time, s; ``t[0] = 0`` is the initial state
``truth``       (N, R, 3)         true pose ``[x m, y m, theta rad]``
``estimate``    (N, R, 3)         EKF estimate of the pose
``filtered``    (N, R, 3)         low-pass filtered estimate (Eq. 22)
``covariance``  (N, R, 3, 3)      EKF pose covariance
``gps``         (N, R, 2)         GPS fix as received, m (NaN: no fix)
``encoders``    (N, R, 2)         wheel speeds ``[omega_l, omega_r]``, rad/s (NaN: none)
``camera``      (N, R, 2)         ``[range m, bearing rad]`` to the predecessor (NaN: none)
``gps_mode``    (N, R) int8       ``GPS_NONE``, ``GPS_OK``, ``GPS_OUTAGE``, ``GPS_PERSISTENT``
``link_mode``   (N, R) int8       ``LINK_NONE``, ``LINK_OK``, ``LINK_DEAD_RECKONING``
``commands``    (N, R, 2)         commanded ``[v m/s, omega rad/s]`` after saturation
``gps_nis``     (N, R)            NIS of the GPS update tried at that step (NaN: none)
``camera_nis``  (N, R)            NIS of the camera update (NaN: none)
``path``        (M, 2)            the leader's path, m
==============  ================  ====================================================

Robot 0 is the leader and robot ``k`` follows robot ``k - 1``. A missing
measurement is NaN, as everywhere in the package. The run also keeps the
scalars ``desired_distance`` (m), ``dt`` (s) and ``seed``, a time-sorted tuple
of :class:`Event` records (a fault starting, a GPS outage turning persistent,
a link lost...) and the resolved scenario as a plain JSON-able dict.

From these the result derives the series a lesson looks at (estimation error,
following distance...), masks of the time steps spent in a GPS outage or a link
loss, the run's :meth:`SimResult.metrics` as a JSON-able dict, and a compact
``.npz`` file (:meth:`SimResult.save`, :func:`load_result`) that loads without
pickle. Plots live in :mod:`lfteach.plotting`; this module needs only NumPy.

Time windows here are half-open, ``start <= t < end``, and their edges are
compared with :data:`lfteach.outages.CLOCK_TOLERANCE` (1e-9 s), so a clock
built by adding ``dt`` repeatedly still lands on the step a person would expect.
"""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from lfteach._io import atomic_file
from lfteach._validate import check_count, check_covariance, check_nonnegative, check_positive
from lfteach.angles import angle_diff
from lfteach.outages import CLOCK_TOLERANCE, outage_runs

__all__ = [
    "EVENT_KINDS",
    "FAULT_KINDS",
    "FORMAT_VERSION",
    "GPS_NONE",
    "GPS_OK",
    "GPS_OUTAGE",
    "GPS_PERSISTENT",
    "LINK_DEAD_RECKONING",
    "LINK_NONE",
    "LINK_OK",
    "Event",
    "SimResult",
    "intervals",
    "load_result",
    "summary_table",
]

#: ``gps_mode`` codes (int8): no GPS receiver, fix expected, outage, persistent outage.
GPS_NONE, GPS_OK, GPS_OUTAGE, GPS_PERSISTENT = -1, 0, 1, 2
#: ``link_mode`` codes (int8): no link (the leader), messages arriving, dead reckoning.
LINK_NONE, LINK_OK, LINK_DEAD_RECKONING = -1, 0, 1

EVENT_KINDS = (
    "fault_start", "fault_end", "gps_outage", "gps_outage_persistent", "gps_restored",
    "comm_lost", "comm_restored", "measurement_rejected", "gps_reseeded", "encoder_fault",
    "camera_reseeded", "safe_distance_violated", "safe_distance_restored", "blind_stop", "blind_stop_ended",
    "giving_way", "giving_way_ended",
)
#: Kinds of scripted fault a scenario can hold in ``scenario["faults"]``.
FAULT_KINDS = ("gps_outage", "comm_loss", "camera_loss")
#: Version of the ``.npz`` layout written by :meth:`SimResult.save`.
FORMAT_VERSION = 1

_GPS_CODES = (GPS_NONE, GPS_OK, GPS_OUTAGE, GPS_PERSISTENT)
_LINK_CODES = (LINK_NONE, LINK_OK, LINK_DEAD_RECKONING)

# field name -> trailing shape after (N, R); "M" marks the path's own length
_SERIES = {
    "truth": (3,), "estimate": (3,), "filtered": (3,), "covariance": (3, 3),
    "gps": (2,), "encoders": (2,), "camera": (2,), "commands": (2,),
    "gps_nis": (), "camera_nis": (),
}
_FINITE = ("truth", "estimate", "filtered", "covariance", "commands")
_MODES = {"gps_mode": _GPS_CODES, "link_mode": _LINK_CODES}
_ARRAY_KEYS = ("t", *_SERIES, *_MODES, "path")
_SCALAR_KEYS = ("desired_distance", "dt", "seed")
_EVENT_KEYS = ("event_t", "event_robot", "event_kind", "event_detail")
_FILE_KEYS = ("format_version", "robots", *_ARRAY_KEYS, *_SCALAR_KEYS, *_EVENT_KEYS, "scenario")


class Event(NamedTuple):
    """Something that happened during a run, at one time, to one robot.

    Attributes
    ----------
    t : float
        Time of the event, s.
    robot : str
        Name of the robot it concerns (``"leader"``, ``"follower_1"``, ...).
    kind : str
        One of :data:`EVENT_KINDS`.
    detail : str
        A short free-text explanation (may be empty).

    Examples
    --------
    >>> Event(40.0, "leader", "fault_start", "gps_outage")
    Event(t=40.0, robot='leader', kind='fault_start', detail='gps_outage')
    """

    t: float
    robot: str
    kind: str
    detail: str


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _float_array(name: str, value) -> np.ndarray:
    try:
        return np.array(value, dtype=float, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {type(value).__name__}") from None


def _shape_text(symbols: tuple, sizes: tuple) -> str:
    return f"({', '.join(map(str, symbols))}) = ({', '.join(map(str, sizes))})"


def intervals(mask, t, dt: float | None = None) -> list[tuple[float, float]]:
    """The time spans where a boolean series is True, as ``(t_start, t_end)`` pairs.

    Each maximal run of consecutive True steps ``i..j`` becomes the span
    ``(t[i], t[j] + dt)``: a step stands for the time from its sample to the
    next one, so the span is half-open ``[t_start, t_end)`` and a single True
    step is ``dt`` long. This is what :mod:`lfteach.plotting` shades.

    Parameters
    ----------
    mask : array_like of bool, shape (N,)
        True at the steps of interest (e.g. :meth:`SimResult.gps_outage_mask`).
    t : array_like, shape (N,)
        Sample times, s, increasing.
    dt : float, optional
        Step length, s. Default ``t[1] - t[0]`` (required when ``N == 1``).

    Returns
    -------
    list of (float, float)
        The spans in time order; ``[]`` if the mask is all False.

    Raises
    ------
    ValueError
        If ``mask`` and ``t`` differ in length, ``mask`` is not boolean, or
        ``dt`` is not positive (or cannot be inferred).

    Examples
    --------
    >>> t = np.arange(8) * 0.5
    >>> intervals([False, True, True, False, False, True, False, True], t)
    [(0.5, 1.5), (2.5, 3.0), (3.5, 4.0)]
    >>> intervals(np.zeros(8, dtype=bool), t)
    []
    """
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {tt.shape}")
    m = np.asarray(mask)
    if m.shape != tt.shape:
        raise ValueError(f"mask must have the shape of t {tt.shape}, got {m.shape}")
    if dt is None:
        if tt.size < 2:
            raise ValueError("dt must be given when t has fewer than two samples")
        dt = tt[1] - tt[0]
    step = check_positive("dt", dt)
    runs = outage_runs(m)
    return [(float(tt[i]), float(tt[i + n - 1] + step)) for i, n in runs.tolist()]


@dataclass(frozen=True, eq=False, repr=False)
class SimResult:
    """One run of the leader-follower simulation, as time-first arrays.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s: ``t[k] = k * dt`` (within ``1e-6 dt``), ``N >= 1``.
    robots : sequence of str, length R
        Robot names, unique; robot 0 leads and robot ``k`` follows ``k - 1``.
    truth, estimate, filtered : array_like, shape (N, R, 3)
        True pose, EKF estimate and low-pass filtered estimate (Eq. 22),
        ``[x m, y m, theta rad]``. Must be finite.
    covariance : array_like, shape (N, R, 3, 3)
        EKF pose covariance (m^2, m rad, rad^2): finite, symmetric, no negative
        eigenvalue.
    gps : array_like, shape (N, R, 2)
        GPS fix as received, m; NaN where there is none.
    encoders : array_like, shape (N, R, 2)
        Wheel-speed readings ``[omega_l, omega_r]``, rad/s; NaN where none.
    camera : array_like, shape (N, R, 2)
        ``[range m, bearing rad]`` to the predecessor; NaN where none, and
        always NaN for the leader (it has no predecessor).
    gps_mode : array_like of int, shape (N, R)
        One of ``GPS_NONE, GPS_OK, GPS_OUTAGE, GPS_PERSISTENT`` per step.
    link_mode : array_like of int, shape (N, R)
        One of ``LINK_NONE, LINK_OK, LINK_DEAD_RECKONING``; ``LINK_NONE`` for
        the leader, never ``LINK_NONE`` for a follower.
    commands : array_like, shape (N, R, 2)
        Commanded ``[v m/s, omega rad/s]`` after wheel saturation. Finite.
    gps_nis, camera_nis : array_like, shape (N, R)
        Normalised innovation squared of the GPS / camera update attempted at
        that step (-), NaN where none was attempted; never negative.
    path : array_like, shape (M, 2), or lfteach.paths.Path
        The leader's path points, m. Finite.
    desired_distance : float
        Following distance the followers aim for, m (> 0).
    dt : float
        Time step, s (> 0).
    seed : int
        Seed of the run's random generator (>= 0).
    events : sequence of Event or of (t, robot, kind, detail)
        Stored as a tuple of :class:`Event` sorted by time (stable). Each
        ``kind`` is in :data:`EVENT_KINDS`, each ``robot`` in ``robots``,
        ``0 <= t <= t[-1] + dt``.
    scenario : dict
        The resolved scenario as a plain JSON-able dict (may be ``{}``). It is
        copied through JSON, so tuples become lists. If it has ``"faults"``,
        that is a list of ``{"kind", "robot", "start", "end"}`` dicts
        (scripted windows ``start <= t < end``, s).
    spawn_key : tuple of int, optional
        Spawn key of the run's ``numpy.random.SeedSequence``: ``()`` (the
        default) for a run seeded with the int ``seed``, ``(i,)`` for run ``i``
        of a Monte Carlo batch (:mod:`lfteach.montecarlo`), which
        ``simulate(scenario, numpy.random.SeedSequence(seed, spawn_key=(i,)))``
        reproduces. Each entry >= 0.

    Raises
    ------
    ValueError
        Naming the field, e.g. ``estimate must have shape (N, R, 3) = (1201,
        3, 3), got (1201, 2, 3)``.

    Notes
    -----
    Arrays are copied and stored read-only (float64, the two modes int8), so
    a result cannot change after it is made. Derived series are computed from
    the arrays on each call.

    Examples
    --------
    Two robots, three steps; the leader's estimate is 0.3 m off in x throughout.

    >>> N, R = 3, 2
    >>> truth = np.zeros((N, R, 3)); truth[:, 1, 0] = -3.0        # follower 3 m behind
    >>> est = truth.copy(); est[:, 0, 0] += 0.3
    >>> nan = np.full((N, R, 2), np.nan)
    >>> res = SimResult(
    ...     t=np.arange(N) * 0.1, robots=("leader", "follower_1"),
    ...     truth=truth, estimate=est, filtered=est, covariance=np.tile(np.eye(3), (N, R, 1, 1)),
    ...     gps=nan, encoders=nan, camera=nan,
    ...     gps_mode=[[GPS_OK, GPS_NONE]] * N, link_mode=[[LINK_NONE, LINK_OK]] * N,
    ...     commands=np.zeros((N, R, 2)), gps_nis=nan[..., 0], camera_nis=nan[..., 0],
    ...     path=[[0.0, 0.0], [10.0, 0.0]], desired_distance=3.0, dt=0.1, seed=7,
    ...     events=[], scenario={})
    >>> res
    SimResult(robots=('leader', 'follower_1'), n_steps=3, dt=0.1, seed=7, events=0)
    >>> res.position_error()[:, 0]
    array([0.3, 0.3, 0.3])
    >>> res.distance_error()[:, 1]
    array([0., 0., 0.])
    >>> res.metrics(settle_time=0.0)["robots"]["leader"]["rmse_position_m"]
    0.3
    """

    t: np.ndarray
    robots: tuple[str, ...]
    truth: np.ndarray
    estimate: np.ndarray
    filtered: np.ndarray
    covariance: np.ndarray
    gps: np.ndarray
    encoders: np.ndarray
    camera: np.ndarray
    gps_mode: np.ndarray
    link_mode: np.ndarray
    commands: np.ndarray
    gps_nis: np.ndarray
    camera_nis: np.ndarray
    path: np.ndarray
    desired_distance: float
    dt: float
    seed: int
    events: tuple[Event, ...]
    scenario: dict
    spawn_key: tuple[int, ...] = ()

    # ------------------------------------------------------------------ validation

    def __post_init__(self):
        put = object.__setattr__
        dt = check_positive("dt", self.dt)
        put(self, "dt", dt)
        put(self, "desired_distance", check_positive("desired_distance", self.desired_distance))
        put(self, "seed", check_count("seed", self.seed))
        key = self.spawn_key
        if isinstance(key, str | bytes) or not hasattr(key, "__iter__"):
            raise ValueError(f"spawn_key must be a tuple of integers >= 0, got {key!r}")
        put(self, "spawn_key", tuple(check_count(f"spawn_key[{i}]", k) for i, k in enumerate(key)))

        robots = self.robots
        if isinstance(robots, str) or not all(isinstance(r, str) for r in robots):
            raise ValueError(f"robots must be a sequence of robot names (str), got {robots!r}")
        robots = tuple(str(r) for r in robots)
        if not robots:
            raise ValueError("robots must name at least one robot (the leader)")
        if len(set(robots)) != len(robots):
            raise ValueError(f"robots must be unique names, got {robots!r}")
        put(self, "robots", robots)
        R = len(robots)

        t = _float_array("t", self.t)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f"t must have shape (N,) with N >= 1, got {t.shape}")
        N = t.size
        expected = np.arange(N) * dt
        if not np.isfinite(t).all() or np.abs(t - expected).max() > 1e-6 * dt:
            raise ValueError(f"t must be t[k] = k * dt with dt = {dt!r}, got t[:3] = {t[:3].tolist()!r}")
        put(self, "t", _readonly(t))

        for name, tail in _SERIES.items():
            arr = _float_array(name, getattr(self, name))
            if arr.shape != (N, R, *tail):
                symbols = ("N", "R", *tail)
                raise ValueError(
                    f"{name} must have shape {_shape_text(symbols, (N, R, *tail))}, got {arr.shape}"
                )
            if name in _FINITE and not np.isfinite(arr).all():
                k, r = np.argwhere(~np.isfinite(arr))[0][:2]
                raise ValueError(f"{name} must be finite, got a non-finite value at step {k} for {robots[r]}")
            put(self, name, _readonly(arr))
        check_covariance("covariance", self.covariance, 3, positive_definite=False)
        if (self.gps_nis < 0).any() or (self.camera_nis < 0).any():
            which = "gps_nis" if (self.gps_nis < 0).any() else "camera_nis"
            raise ValueError(f"{which} must be >= 0 (or NaN where no update was tried)")
        if np.isfinite(self.camera[:, 0]).any():
            raise ValueError(f"camera must be NaN for the leader ({robots[0]}): it has no predecessor")

        for name, codes in _MODES.items():
            raw = np.asarray(getattr(self, name))
            if raw.shape != (N, R):
                raise ValueError(f"{name} must have shape {_shape_text(('N', 'R'), (N, R))}, got {raw.shape}")
            if raw.dtype.kind not in "iu":
                raise ValueError(f"{name} must hold integer codes {codes}, got dtype {raw.dtype}")
            if not np.isin(raw, codes).all():
                bad = sorted(set(np.unique(raw).tolist()) - set(codes))
                raise ValueError(f"{name} must hold only the codes {codes}, got {bad}")
            put(self, name, _readonly(raw.astype(np.int8)))
        if (self.link_mode[:, 0] != LINK_NONE).any():
            raise ValueError(f"link_mode must be LINK_NONE for the leader ({robots[0]})")
        if (self.link_mode[:, 1:] == LINK_NONE).any():
            raise ValueError("link_mode must be LINK_OK or LINK_DEAD_RECKONING for every follower")

        path = getattr(self.path, "points", self.path)
        path = _float_array("path", path)
        if path.ndim != 2 or path.shape[1] != 2:
            raise ValueError(f"path must have shape (M, 2), got {path.shape}")
        if not np.isfinite(path).all():
            raise ValueError("path must be finite")
        put(self, "path", _readonly(path))

        put(self, "events", self._checked_events(self.events, robots, float(t[-1]) + dt))
        put(self, "scenario", self._checked_scenario(self.scenario, robots))

    @staticmethod
    def _checked_events(events, robots, t_max) -> tuple[Event, ...]:
        if isinstance(events, str | bytes | dict):
            raise ValueError(f"events must be a sequence of Event, got {type(events).__name__}")
        out = []
        for i, e in enumerate(events):
            try:
                t_e, robot, kind, detail = e
            except (TypeError, ValueError):
                raise ValueError(f"events[{i}] must be an Event(t, robot, kind, detail), got {e!r}") from None
            try:
                t_e = float(t_e)
            except (TypeError, ValueError):
                raise ValueError(f"events[{i}].t must be a number, got {t_e!r}") from None
            if not (math.isfinite(t_e) and -CLOCK_TOLERANCE <= t_e <= t_max + CLOCK_TOLERANCE):
                raise ValueError(f"events[{i}].t must be in [0, {t_max}] s, got {t_e!r}")
            if robot not in robots:
                raise ValueError(f"events[{i}].robot must be one of {robots}, got {robot!r}")
            if kind not in EVENT_KINDS:
                raise ValueError(f"events[{i}].kind must be one of {EVENT_KINDS}, got {kind!r}")
            if not isinstance(detail, str):
                raise ValueError(f"events[{i}].detail must be a str, got {detail!r}")
            out.append(Event(t_e, str(robot), str(kind), detail))
        return tuple(sorted(out, key=lambda e: e.t))

    @staticmethod
    def _checked_scenario(scenario, robots) -> dict:
        if not isinstance(scenario, dict):
            raise ValueError(f"scenario must be a dict (may be empty), got {type(scenario).__name__}")
        try:
            copy = json.loads(json.dumps(scenario))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"scenario must be JSON-serialisable: {exc}") from None
        faults = copy.get("faults", [])
        if not isinstance(faults, list):
            raise ValueError(f"scenario['faults'] must be a list of fault dicts, got {faults!r}")
        for i, f in enumerate(faults):
            where = f"scenario['faults'][{i}]"
            if not isinstance(f, dict) or not {"kind", "robot", "start", "end"} <= set(f):
                raise ValueError(f"{where} must be a dict with kind, robot, start, end; got {f!r}")
            if not isinstance(f["kind"], str):
                raise ValueError(f"{where}['kind'] must be a str, got {f['kind']!r}")
            if f["robot"] not in robots:
                raise ValueError(f"{where}['robot'] must be one of {robots}, got {f['robot']!r}")
            for key in ("start", "end"):
                v = f[key]
                if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                    raise ValueError(f"{where}['{key}'] must be a number, got {v!r}")
            if not f["end"] > f["start"]:
                raise ValueError(f"{where} must have end > start, got start={f['start']!r}, end={f['end']!r}")
        return copy

    def __repr__(self) -> str:
        key = f", spawn_key={self.spawn_key}" if self.spawn_key else ""
        return (
            f"SimResult(robots={self.robots}, n_steps={self.n_steps}, dt={self.dt}, "
            f"seed={self.seed}{key}, events={len(self.events)})"
        )

    # ------------------------------------------------------------------ basics

    @property
    def n_steps(self) -> int:
        """Number of samples N, the initial state included."""
        return int(self.t.size)

    @property
    def n_robots(self) -> int:
        """Number of robots R, the leader included."""
        return len(self.robots)

    @property
    def followers(self) -> tuple[str, ...]:
        """Names of the followers, ``robots[1:]``."""
        return self.robots[1:]

    @property
    def duration(self) -> float:
        """Time of the last sample ``t[-1]``, s (``(N - 1) * dt``)."""
        return float(self.t[-1])

    def robot_index(self, robot) -> int:
        """Index of a robot, given its name or its index.

        Parameters
        ----------
        robot : str or int
            A name in :attr:`robots`, or an index ``0 <= robot < R``.

        Returns
        -------
        int

        Raises
        ------
        ValueError
            Listing the valid names, if ``robot`` is neither.
        """
        if isinstance(robot, str):
            if robot in self.robots:
                return self.robots.index(robot)
        elif isinstance(robot, int | np.integer) and not isinstance(robot, bool | np.bool_):
            if 0 <= robot < self.n_robots:
                return int(robot)
        raise ValueError(
            f"robot must be one of {self.robots} (or an index 0..{self.n_robots - 1}), got {robot!r}"
        )

    # ------------------------------------------------------------------ derived series

    def position_error(self) -> np.ndarray:
        """Distance between true and estimated position, shape (N, R), m."""
        return np.hypot(*np.moveaxis(self.truth[..., :2] - self.estimate[..., :2], -1, 0))

    def filtered_position_error(self) -> np.ndarray:
        """Distance between true and low-pass filtered position, shape (N, R), m."""
        return np.hypot(*np.moveaxis(self.truth[..., :2] - self.filtered[..., :2], -1, 0))

    def heading_error(self) -> np.ndarray:
        """True minus estimated heading, wrapped to ``[-pi, pi)``, shape (N, R), rad."""
        return angle_diff(self.truth[..., 2], self.estimate[..., 2])

    def position_std(self) -> np.ndarray:
        """``sqrt(P_xx + P_yy)``, the 1-sigma size of the position uncertainty, shape (N, R), m."""
        return np.sqrt(np.maximum(self.covariance[..., 0, 0] + self.covariance[..., 1, 1], 0.0))

    def following_distance(self) -> np.ndarray:
        """True distance from robot k to robot k - 1, shape (N, R), m; NaN for the leader."""
        out = np.full((self.n_steps, self.n_robots), np.nan)
        gap = self.truth[:, 1:, :2] - self.truth[:, :-1, :2]
        out[:, 1:] = np.hypot(gap[..., 0], gap[..., 1])
        return out

    def distance_error(self) -> np.ndarray:
        """``following_distance() - desired_distance``, shape (N, R), m; NaN for the leader."""
        return self.following_distance() - self.desired_distance

    @property
    def safe_distance(self) -> float:
        """The followers' safe distance, m: ``scenario["followers"]["safe_distance"]``.

        ``"auto"`` there, or a result saved before the key existed, is half of
        :attr:`desired_distance` (the scenario's default).
        """
        value = self.scenario.get("followers", {}).get("safe_distance", "auto")
        return self.desired_distance / 2.0 if isinstance(value, str) else float(value)

    # ------------------------------------------------------------------ masks

    def gps_outage_mask(self, robot) -> np.ndarray:
        """Steps where the robot's GPS is in an outage (``GPS_OUTAGE`` or ``GPS_PERSISTENT``), shape (N,)."""
        return self.gps_mode[:, self.robot_index(robot)] > GPS_OK

    def fault_mask(self, kind: str, robot) -> np.ndarray:
        """Steps inside a scripted fault window of this kind and robot, shape (N,) bool.

        The windows are the entries of ``scenario["faults"]`` with this
        ``kind`` and ``robot``; a step is inside when ``start <= t < end``
        (edges within ``CLOCK_TOLERANCE`` count as on the edge).

        Parameters
        ----------
        kind : str
            A fault kind, one of :data:`FAULT_KINDS` (or a kind the scenario uses).
        robot : str or int
            Robot name or index.
        """
        name = self.robots[self.robot_index(robot)]
        faults = self.scenario.get("faults", [])
        if kind not in FAULT_KINDS and kind not in {f["kind"] for f in faults}:
            raise ValueError(f"kind must be one of {FAULT_KINDS}, got {kind!r}")
        mask = np.zeros(self.n_steps, dtype=bool)
        for f in faults:
            if f["kind"] == kind and f["robot"] == name:
                mask |= (self.t >= f["start"] - CLOCK_TOLERANCE) & (self.t < f["end"] - CLOCK_TOLERANCE)
        return mask

    def link_loss_mask(self, robot) -> np.ndarray:
        """Steps where the robot has lost its link, shape (N,) bool.

        True where ``link_mode == LINK_DEAD_RECKONING`` or ``t`` lies inside a
        scripted ``comm_loss`` fault of this robot: the scripted window covers
        the seconds before the link timeout fires, when the robot is already
        without messages but has not noticed yet. Always False for the leader.
        """
        i = self.robot_index(robot)
        return (self.link_mode[:, i] == LINK_DEAD_RECKONING) | self.fault_mask("comm_loss", i)

    def intervals(self, mask) -> list[tuple[float, float]]:
        """Time spans where a mask of this run is True: :func:`intervals` with this ``t`` and ``dt``."""
        return intervals(mask, self.t, self.dt)

    def events_of(self, kind: str | None = None, robot=None) -> tuple[Event, ...]:
        """The events of one kind and/or one robot, in time order.

        Parameters
        ----------
        kind : str, optional
            One of :data:`EVENT_KINDS`; ``None`` for every kind.
        robot : str or int, optional
            Robot name or index; ``None`` for every robot.

        Returns
        -------
        tuple of Event
        """
        if kind is not None and kind not in EVENT_KINDS:
            raise ValueError(f"kind must be one of {EVENT_KINDS} or None, got {kind!r}")
        name = None if robot is None else self.robots[self.robot_index(robot)]
        return tuple(
            e for e in self.events if (kind is None or e.kind == kind) and (name is None or e.robot == name)
        )

    # ------------------------------------------------------------------ metrics

    def distance_evaluation_mask(self, robot, settle_time: float = 10.0, recovery_time: float = 10.0):
        """Steps that count towards a follower's distance-keeping metrics, shape (N,) bool.

        A step counts when ``t >= settle_time``, the follower's link is not
        lost (:meth:`link_loss_mask`), and it is not within ``recovery_time``
        seconds after the end of a link loss (``t_end <= t < t_end +
        recovery_time``, with ``t_end`` as in :meth:`intervals`). All False for
        the leader.
        """
        settle = check_nonnegative("settle_time", settle_time)
        recovery = check_nonnegative("recovery_time", recovery_time)
        i = self.robot_index(robot)
        if i == 0:
            return np.zeros(self.n_steps, dtype=bool)
        loss = self.link_loss_mask(i)
        keep = (self.t >= settle - CLOCK_TOLERANCE) & ~loss
        for _, end in self.intervals(loss):
            keep &= ~((self.t >= end - CLOCK_TOLERANCE) & (self.t < end + recovery - CLOCK_TOLERANCE))
        return keep

    def metrics(self, settle_time: float = 10.0, recovery_time: float = 10.0) -> dict:
        """The run's numbers as a JSON-serialisable dict (no NaN: ``None`` where undefined).

        Parameters
        ----------
        settle_time : float
            Seconds at the start excluded from the distance-keeping metrics (>= 0).
        recovery_time : float
            Seconds after each link loss excluded from them too (>= 0).

        Returns
        -------
        dict
            ``seed``, ``duration_s`` (``t[-1]``), ``dt_s``, ``n_steps`` (N), and:

            ``robots`` : one dict per robot name with

            - ``rmse_position_m``: root mean square of :meth:`position_error`
              over the whole run (every step, ``t >= 0``);
            - ``rmse_position_filtered_m``: the same for the filtered estimate;
            - ``rmse_heading_rad``: RMS of :meth:`heading_error`;
            - ``max_position_error_m``: largest position error;
            - ``rmse_position_gps_ok_m``: RMS position error over the steps with
              ``gps_mode == GPS_OK``; ``None`` if the robot has no GPS or no such step;
            - ``mean_gps_error_m``: RMS distance between the raw GPS fix and the
              true position over the steps with a finite fix; ``None`` if none.

            and for each follower also

            - ``distance_error_rmse_m``, ``distance_error_max_m``: RMS and largest
              ``|distance_error()|`` over :meth:`distance_evaluation_mask`:
              the steps after ``settle_time``, outside link losses and outside the
              ``recovery_time`` after each (how well it keeps the distance when
              nothing is wrong); ``None`` if no step qualifies;
            - ``distance_error_rmse_all_m``: the same RMS over every step of the
              run, start, link losses and recoveries included;
            - ``distance_error_max_link_loss_m``: largest ``|distance_error()|``
              over the :meth:`link_loss_mask` steps; ``None`` if no link loss;
            - ``min_separation_m``: smallest true distance to its predecessor, every step;
            - ``time_below_safe_distance_s``: how long that distance was below
              :attr:`safe_distance`, every step (steps times ``dt``).

            ``min_separation_m`` : smallest true distance between any two robots
            (not only neighbours) at any step (``None`` with one robot).

            ``event_counts`` : ``{kind: count}`` for every kind in :data:`EVENT_KINDS`.

            ``events`` : ``[{"t", "robot", "kind", "detail"}, ...]`` in time order.
        """
        err = self.position_error()
        ferr = self.filtered_position_error()
        herr = self.heading_error()
        derr = np.abs(self.distance_error())
        gps_err = np.hypot(*np.moveaxis(self.gps - self.truth[..., :2], -1, 0))
        gap, safe = self.following_distance(), self.safe_distance
        robots = {}
        for i, name in enumerate(self.robots):
            gps_ok = self.gps_mode[:, i] == GPS_OK
            row = {
                "rmse_position_m": _rms(err[:, i]),
                "rmse_position_filtered_m": _rms(ferr[:, i]),
                "rmse_heading_rad": _rms(herr[:, i]),
                "max_position_error_m": _max(err[:, i]),
                "rmse_position_gps_ok_m": _rms(err[gps_ok, i]),
                "mean_gps_error_m": _rms(gps_err[np.isfinite(gps_err[:, i]), i]),
            }
            if i > 0:
                keep = self.distance_evaluation_mask(i, settle_time, recovery_time)
                loss = self.link_loss_mask(i)
                row["distance_error_rmse_m"] = _rms(derr[keep, i])
                row["distance_error_max_m"] = _max(derr[keep, i])
                row["distance_error_rmse_all_m"] = _rms(derr[:, i])
                row["distance_error_max_link_loss_m"] = _max(derr[loss, i])
                row["min_separation_m"] = _min(gap[:, i])
                row["time_below_safe_distance_s"] = float(np.count_nonzero(gap[:, i] < safe)) * self.dt
            robots[name] = row
        xy = self.truth[..., :2]
        pair = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
        upper = np.triu_indices(self.n_robots, k=1)
        return {
            "seed": self.seed,
            "duration_s": self.duration,
            "dt_s": self.dt,
            "n_steps": self.n_steps,
            "robots": robots,
            "min_separation_m": _min(pair[:, upper[0], upper[1]]),
            "event_counts": {kind: len(self.events_of(kind)) for kind in EVENT_KINDS},
            "events": [e._asdict() for e in self.events],
        }

    # ------------------------------------------------------------------ files

    def save(self, path) -> Path:
        """Write the result to a compressed ``.npz`` file that loads without pickle.

        Every array is stored as it is; the events as four arrays
        (``event_t`` float, ``event_robot``/``event_kind``/``event_detail``
        fixed-width unicode), ``robots`` as a unicode array, the scenario as a
        JSON string in a 0-d unicode array, the scalars as 0-d arrays, the
        ``spawn_key`` as an int64 array (only when it is not empty, so a file
        of an int-seeded run is as before), and a ``format_version``. No array
        has object dtype.

        Parameters
        ----------
        path : str or os.PathLike
            File to write; ``.npz`` is appended if the name lacks it.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        ValueError
            If the file cannot be written (naming the file).
        """
        p = npz_path(path)
        arrays = {name: getattr(self, name) for name in _ARRAY_KEYS}
        arrays.update(
            format_version=np.array(FORMAT_VERSION),
            robots=np.array(self.robots, dtype=str),
            desired_distance=np.array(self.desired_distance),
            dt=np.array(self.dt),
            seed=np.array(self.seed, dtype=np.int64),
            scenario=np.array(json.dumps(self.scenario), dtype=str),
            **events_to_arrays(self.events, "event"),
        )
        if self.spawn_key:
            arrays["spawn_key"] = np.array(self.spawn_key, dtype=np.int64)
        return write_npz(p, arrays, "result file")

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a result written by :meth:`save` (``np.load`` with ``allow_pickle=False``).

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file.

        Returns
        -------
        SimResult
            Equal, array for array, to the one saved (NaN in the same places).

        Raises
        ------
        ValueError
            Naming the file (and the key) if it is missing, not a result file
            (junk, someone else's ``.npz``, a Monte Carlo file), from an
            incompatible version (its ``format_version`` is not
            :data:`FORMAT_VERSION`), lacks a key, or holds an invalid result.
        """
        p = Path(path)
        values = read_npz(p, _FILE_KEYS, "result file", "SimResult.save", optional=("spawn_key",),
                          version=FORMAT_VERSION)
        spawn_key = ()
        if "spawn_key" in values:
            raw = values.pop("spawn_key")
            if raw.ndim != 1 or raw.dtype.kind not in "iu":
                raise ValueError(f"{p}: spawn_key must be a 1-D integer array, got {raw.dtype}")
            spawn_key = tuple(raw.tolist())
        values.pop("format_version")  # checked by read_npz
        try:
            scenario = json.loads(str(values.pop("scenario")))
            events = events_from_arrays(values, "event")
            return cls(
                robots=tuple(str(r) for r in values.pop("robots").tolist()),
                desired_distance=float(values.pop("desired_distance")),
                dt=float(values.pop("dt")),
                seed=int(values.pop("seed")),
                events=events,
                scenario=scenario,
                spawn_key=spawn_key,
                **values,
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{p}: invalid result: {exc}") from None

# ---------------------------------------------------------------------- .npz files (no pickle)
def npz_path(path) -> Path:
    """``path`` as a Path, with ``.npz`` appended if it lacks it."""
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def write_npz(path: Path, arrays: dict, noun: str) -> Path:
    """``np.savez_compressed``, atomically, with a ``ValueError`` naming the file if it cannot be written.

    The ``noun`` is stored as the key ``lfteach_file``, so :func:`read_npz` can
    tell one kind of lfteach file from another. The archive is written to a
    temporary file beside ``path`` and renamed onto it
    (:func:`lfteach._io.atomic_file`): an interrupted save or a full disk never
    leaves a truncated file.
    """
    try:
        with atomic_file(path) as f:
            np.savez_compressed(f, **arrays, lfteach_file=np.array(noun))
    except OSError as exc:
        raise ValueError(f"{path}: cannot write the {noun} ({exc.strerror or exc})") from None
    return path


def read_npz(path, keys, noun: str, writer: str, optional=(), version: int | None = None) -> dict:
    """Read ``keys`` (and those of ``optional`` present) from an ``.npz`` written without pickle.

    Every failure is a ``ValueError`` naming the file and, where it applies, the
    key: a missing file, junk bytes, a bare ``.npy``, another kind of lfteach
    file (its ``lfteach_file`` says which), and, when ``version`` is given, a
    file with no ``format_version`` (not one of ours) or another
    ``format_version`` (checked before the other keys, whose layout may
    differ); then a missing or unreadable key.
    """
    p = Path(path)
    try:
        data = np.load(p, allow_pickle=False)
    except FileNotFoundError:
        raise ValueError(f"{p}: no such {noun}") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{p}: not a {noun} written by {writer} ({exc})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(f"{p}: not a {noun} written by {writer} (a single .npy array)")
    values = {}
    with data:
        _check_identity(p, data, noun, writer, version)
        for key in (*keys, *optional):
            if key not in data.files:
                if key in optional:
                    continue
                raise ValueError(f"{p}: missing key {key!r}: not a {noun} written by {writer}")
            try:
                values[key] = data[key]
            except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                raise ValueError(f"{p}: cannot read key {key!r} ({exc})") from None
    return values


def _check_identity(p: Path, data, noun: str, writer: str, version: int | None) -> None:
    """The ``lfteach_file`` and ``format_version`` checks of :func:`read_npz`."""
    try:
        kind = str(data["lfteach_file"]) if "lfteach_file" in data.files else noun
        found = data["format_version"] if "format_version" in data.files else None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise ValueError(f"{p}: not a {noun} written by {writer} ({exc})") from None
    if kind != noun:
        raise ValueError(f"{p}: this is a {kind} of lfteach, not a {noun} written by {writer}")
    if version is None:
        return
    if found is None:
        raise ValueError(f"{p}: not a {noun} written by {writer}: it has no format_version")
    if found.shape != () or found.dtype.kind not in "iu":
        raise ValueError(f"{p}: format_version must be an integer, got {found!r}")
    if int(found) != version:
        raise ValueError(f"{p}: incompatible {noun}: it has format_version {int(found)}, this version "
                         f"of lfteach reads format_version {version} (re-run to write it again)")


def events_to_arrays(events, prefix: str) -> dict:
    """Four plain arrays (``<prefix>_t``, ``_robot``, ``_kind``, ``_detail``) for an event list."""
    return {
        f"{prefix}_t": np.array([e.t for e in events], dtype=float),
        f"{prefix}_robot": np.array([e.robot for e in events], dtype=str),
        f"{prefix}_kind": np.array([e.kind for e in events], dtype=str),
        f"{prefix}_detail": np.array([e.detail for e in events], dtype=str),
    }


def events_from_arrays(values: dict, prefix: str) -> tuple[Event, ...]:
    """The inverse of :func:`events_to_arrays`; pops the four arrays from ``values``."""
    cols = [values.pop(f"{prefix}_{k}") for k in ("t", "robot", "kind", "detail")]
    if len({c.shape for c in cols}) != 1 or cols[0].ndim != 1:
        raise ValueError("the four event arrays must be 1-D of one length")
    return tuple(Event(float(t), str(r), str(k), str(d))
                 for t, r, k, d in zip(*(c.tolist() for c in cols), strict=True))


def load_result(path) -> SimResult:
    """Read a result written by :meth:`SimResult.save`; same as :meth:`SimResult.load`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> load_result(folder / "missing.npz")
    Traceback (most recent call last):
    ...
    ValueError: .../missing.npz: no such result file
    """
    return SimResult.load(path)


def _rms(values: np.ndarray) -> float | None:
    """Root mean square as a Python float, ``None`` for an empty selection."""
    if values.size == 0:
        return None
    return _finite_or_none(math.sqrt(float(np.mean(np.square(values)))))


def _max(values: np.ndarray) -> float | None:
    """Largest value as a Python float, ``None`` for an empty selection."""
    return None if values.size == 0 else _finite_or_none(float(np.max(values)))


def _min(values: np.ndarray) -> float | None:
    """Smallest value as a Python float, ``None`` for an empty selection."""
    return None if values.size == 0 else _finite_or_none(float(np.min(values)))


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------- the CLI's table


def _cell(value, fmt: str = ".3f") -> str:
    return "-" if value is None else format(value, fmt)


def summary_table(metrics: dict) -> str:
    """The short plain-text table of a run's metrics that the command line prints.

    One row per robot: RMS position error of the EKF and of the filtered
    estimate (m), RMS heading error (rad), largest position error (m) and, for
    followers, the RMS and largest distance-keeping error (m, outside link
    losses), the smallest true gap to the predecessor (m) and the time spent
    below the safe distance (s); ``-`` where a value is undefined. A header
    line gives seed, duration and the smallest separation; the event counts
    follow on the last lines.

    Parameters
    ----------
    metrics : dict
        As returned by :meth:`SimResult.metrics` (or read back from its JSON).

    Returns
    -------
    str
        Lines joined by ``"\\n"``, no trailing newline.

    Raises
    ------
    ValueError
        Naming the missing key, if ``metrics`` does not look like
        :meth:`SimResult.metrics` output.

    Examples
    --------
    >>> m = {"seed": 0, "duration_s": 1.0, "dt_s": 0.1, "n_steps": 11, "min_separation_m": 2.5,
    ...      "robots": {"leader": {"rmse_position_m": 0.25, "rmse_position_filtered_m": 0.2,
    ...                            "rmse_heading_rad": 0.01, "max_position_error_m": 0.5}},
    ...      "event_counts": {"gps_outage": 2, "comm_lost": 0}}
    >>> print(summary_table(m))
    seed 0 | 1 s, dt 0.1 s, 11 steps | min separation 2.500 m
    robot   RMSE pos  filtered   heading   max err  dist RMSE  dist max   min gap    < safe
                 [m]       [m]     [rad]       [m]        [m]       [m]       [m]       [s]
    leader     0.250     0.200    0.0100     0.500          -         -         -         -
    events: gps_outage 2, comm_lost 0
    """
    if not isinstance(metrics, dict):
        raise ValueError(f"metrics must be the dict from SimResult.metrics(), got {type(metrics).__name__}")
    for key in ("seed", "duration_s", "dt_s", "n_steps", "robots", "event_counts"):
        if key not in metrics:
            raise ValueError(f"metrics must have the key {key!r} (the dict from SimResult.metrics())")
    robots = metrics["robots"]
    width = max(len("robot"), *(len(name) for name in robots))
    cols = ("RMSE pos", "filtered", "heading", "max err", "dist RMSE", "dist max", "min gap", "< safe")
    units = ("[m]", "[m]", "[rad]", "[m]", "[m]", "[m]", "[m]", "[s]")
    widths = [max(8, len(c)) for c in cols]
    lines = [
        f"seed {metrics['seed']} | {metrics['duration_s']:g} s, dt {metrics['dt_s']:g} s, "
        f"{metrics['n_steps']} steps | min separation {_cell(metrics.get('min_separation_m'))} m",
        "robot".ljust(width) + "".join(f"  {c:>{w}}" for c, w in zip(cols, widths, strict=True)),
        " " * width + "".join(f"  {u:>{w}}" for u, w in zip(units, widths, strict=True)),
    ]
    for name, row in robots.items():
        keys = ("rmse_position_m", "rmse_position_filtered_m", "rmse_heading_rad", "max_position_error_m")
        missing = [k for k in keys if k not in row]
        if missing:
            raise ValueError(f"metrics['robots'][{name!r}] must have the key {missing[0]!r}")
        cells = [
            _cell(row["rmse_position_m"]), _cell(row["rmse_position_filtered_m"]),
            _cell(row["rmse_heading_rad"], ".4f"), _cell(row["max_position_error_m"]),
            _cell(row.get("distance_error_rmse_m")), _cell(row.get("distance_error_max_m")),
            _cell(row.get("min_separation_m")), _cell(row.get("time_below_safe_distance_s"), ".1f"),
        ]
        lines.append(name.ljust(width) + "".join(f"  {c:>{w}}" for c, w in zip(cells, widths, strict=True)))
    line = "events:"
    for kind, n in metrics["event_counts"].items():      # wrap at 100 characters, never inside a pair
        item = f" {kind} {n},"
        if len(line) + len(item) > 100:
            lines.append(line)
            line = "       "
        line += item
    lines.append(line.rstrip(","))
    return "\n".join(lines)
