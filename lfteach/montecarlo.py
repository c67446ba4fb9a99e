"""Many runs of the whole system at once: a Monte Carlo batch through the same code as one run.

One simulation (:func:`lfteach.simulate`) says how *one* realisation of the
noise went. Whether a filter is honest about its uncertainty (the NEES and NIS
tests of :mod:`lfteach.consistency`), how often a link loss ends in a large
following error, how the error spreads during a GPS outage: these need many
runs. :func:`run` makes them as one batch, every array carrying a leading
runs axis:

* **The same code.** The batch loop calls the library's own functions with
  that leading axis: the sensor models, readers and validity checks of
  :mod:`lfteach.sensors`, :func:`lfteach.lowpass.lowpass_pose_step`, the hold,
  GPS and link monitors of :mod:`lfteach.outages`, :func:`lfteach.pid.distance_keeping_step`
  and :func:`lfteach.pure_pursuit.pure_pursuit_step`. The filter is the one a
  single run uses, :mod:`lfteach.kernels` (erratum 2 design a, the Joseph form,
  the consider update and the cross-covariance bookkeeping of
  :mod:`lfteach.crosscov`), with one row of numbers per run instead of one
  float (:mod:`lfteach.batchkernels`: the same lines, tested equal run by run,
  and the whole batch against :func:`lfteach.simulate` on fuzzed scenarios).
  Only the loop is here; :mod:`lfteach.sim` is its specification, step by step.
* **The same random streams.** Run ``i`` of a batch seeded with ``seed`` is
  seeded with ``numpy.random.SeedSequence(seed).spawn(n_runs)[i]``. Each run's
  noise is drawn up front from that run's own generators, in the order and
  shapes :func:`lfteach.simulate` draws it, so :meth:`MonteCarloResult.run`
  ``(i)`` is, to round-off (1e-12), ``simulate(scenario,
  SeedSequence(seed).spawn(n_runs)[i])``: any run of a batch can be replayed,
  inspected and plotted alone.
* **Events without logging.** A batch does not log a message per run; it
  records each event (a GPS outage turning persistent, a link lost, a gated
  fix...) as a row of a small table, counts them per run
  (:attr:`MonteCarloResult.event_counts`) and rebuilds a run's event list on
  demand.

Only the default estimator design runs in a batch (``[estimator]
encoder_design = "input"``, erratum 2 design a, the 3-state filter); the
augmented design (b) runs in :func:`lfteach.simulate` only.

Memory: the batch keeps every series of every run, about 230 bytes per robot
and step (the covariance is 72 of them), plus about 50 bytes of pre-drawn noise
while it runs: 1000 runs of the default scenario (1001 steps, 3 robots) hold
0.63 GiB of results and 0.14 GiB of noise.
"""

from __future__ import annotations

import json
import math
import mmap
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lfteach._validate import check_count
from lfteach.angles import wrap_angle
from lfteach.batchkernels import (
    camera_consider_update,
    camera_update,
    choice,
    cross_limit,
    encoder_predict,
    gps_update,
    motion_cross_predict,
    where,
)
from lfteach.kernels import cross_predict, cross_update, error_transition, mm3
from lfteach.kinematics import body_to_wheel, unicycle_step
from lfteach.lowpass import lowpass_pose_step
from lfteach.outages import (
    gps_monitor_init,
    gps_monitor_step,
    hold_init,
    hold_step,
    link_monitor_init,
    link_monitor_step,
    outage_mask_bursty,
    outage_mask_independent,
)
from lfteach.pid import PIDState, distance_keeping_config, distance_keeping_step, pid_init
from lfteach.pure_pursuit import pure_pursuit_step, saturate_wheel_speeds
from lfteach.result import (
    EVENT_KINDS,
    GPS_NONE,
    GPS_OK,
    GPS_OUTAGE,
    GPS_PERSISTENT,
    LINK_DEAD_RECKONING,
    LINK_NONE,
    LINK_OK,
    Event,
    SimResult,
    events_from_arrays,
    events_to_arrays,
    npz_path,
    read_npz,
    write_npz,
)
from lfteach.scenario import Scenario, load_scenario
from lfteach.sensors import (
    camera_reading_valid,
    encoder_reading_valid,
    gps_fix_valid,
    read_camera,
    read_encoders,
    read_gps,
)
from lfteach.sim import (
    _H_GPS,
    CAMERA_RESEED_HEADING_STD,
    ENCODER_FAULT_INFLATION,
    ENCODER_HOLD_TIME,
    _check_seed,
    _gate,
    _initial_poses,
    robot_streams,
)

__all__ = ["EVENT_CODES", "FORMAT_VERSION", "PROGRESS_MIN_ROBOT_STEPS", "MonteCarloResult", "load", "run"]

#: Version of the ``.npz`` layout written by :meth:`MonteCarloResult.save`.
FORMAT_VERSION = 1
#: ``progress=None`` shows a bar from this many run-steps (runs x steps) on, in a terminal or notebook.
PROGRESS_MIN_ROBOT_STEPS = 200_000

#: What each event code of the batch's event table stands for: ``(kind, detail)``.
#: The detail is formatted with the event's ``value`` (a NIS, or seconds), and the
#: codes are in the order :func:`lfteach.simulate` records events within one
#: robot's step, so sorting by (step, robot, code) gives a run's event order.
EVENT_CODES = (
    ("measurement_rejected", "encoders: reading not finite or above the limit"),
    ("encoder_fault", "no valid encoder reading for {hold:g} s"),
    ("measurement_rejected", "gps: fix not finite, absurd or off the map"),
    ("measurement_rejected", "gps: gated (NIS {value:.1f})"),
    ("gps_reseeded", "{reseed} fixes gated in a row"),
    ("gps_outage_persistent", "{value:.1f} s since the last valid fix"),
    ("gps_restored", "{value:.1f} s since the last valid fix"),
    ("gps_outage", "no valid fix"),
    ("comm_lost", "last message {value:.1f} s ago"),
    ("comm_restored", "last message {value:.1f} s ago"),
    ("measurement_rejected", "camera: out of range or field of view"),
    ("measurement_rejected", "camera: gated (NIS {value:.1f})"),
    ("camera_reseeded", "{reseed} camera readings gated in a row"),
)
(_ENC_REJECTED, _ENC_FAULT, _GPS_INVALID, _GPS_GATED, _GPS_RESEEDED, _GPS_PERSISTENT_EVENT, _GPS_RESTORED,
 _GPS_OUTAGE_EVENT, _COMM_LOST, _COMM_RESTORED, _CAM_INVALID, _CAM_GATED,
 _CAM_RESEEDED) = range(len(EVENT_CODES))

# per-run series: name -> trailing shape after (runs, N, R)
_SERIES = {
    "truth": (3,), "estimate": (3,), "filtered": (3,), "covariance": (3, 3),
    "gps": (2,), "encoders": (2,), "camera": (2,), "commands": (2,),
    "gps_nis": (), "camera_nis": (), "gps_mode": (), "link_mode": (),
}
_TABLE = ("event_step", "event_run", "event_robot", "event_code", "event_value")
_SCRIPTED = ("scripted_t", "scripted_robot", "scripted_kind", "scripted_detail")


@dataclass(frozen=True, eq=False, repr=False)
class MonteCarloResult:
    """A batch of runs of one scenario: the arrays of :class:`lfteach.result.SimResult`, runs first.

    Made by :func:`run` (or :meth:`load`); not meant to be built by hand.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s (shared by every run).
    robots : tuple of str, length R
        Robot names; robot 0 leads.
    truth, estimate, filtered : ndarray, shape (runs, N, R, 3)
        True pose, EKF estimate, low-pass filtered estimate (m, m, rad).
    covariance : ndarray, shape (runs, N, R, 3, 3)
        EKF pose covariance.
    gps, encoders, camera, commands : ndarray, shape (runs, N, R, 2)
        Readings (NaN where none) and commanded ``[v, omega]``, as in SimResult.
    gps_mode, link_mode : ndarray of int8, shape (runs, N, R)
        Mode codes, as in SimResult.
    gps_nis, camera_nis : ndarray, shape (runs, N, R)
        NIS of every attempted update (2 dof), NaN where none.
    path : ndarray, shape (M, 2)
        The leader's path, m.
    desired_distance, dt : float
        Following distance (m) and time step (s).
    seed : int
        The batch's seed: run ``i`` was seeded with ``SeedSequence(seed).spawn(n_runs)[i]``.
    n_runs : int
        Number of runs.
    scenario : dict
        The resolved scenario (``Scenario.to_dict()``).
    event_step, event_run, event_robot, event_code : ndarray of int, shape (E,)
        The batch's event table: at step ``event_step``, run ``event_run``,
        robot ``event_robot``, something of kind ``EVENT_CODES[event_code]``
        happened, sorted by run, step, robot and code.
    event_value : ndarray, shape (E,)
        The number in its detail (a NIS, or seconds); NaN where there is none.
    scripted_events : tuple of Event
        The start and end of the scripted faults, the same in every run.
    event_counts : ndarray of int, shape (runs, len(EVENT_KINDS))
        How many events of each kind of :data:`lfteach.result.EVENT_KINDS` each
        run had (scripted ones included): what ``run(i).metrics()["event_counts"]``
        says, for every run at once.

    Examples
    --------
    >>> from lfteach import load_scenario
    >>> from lfteach.montecarlo import run
    >>> sc = load_scenario().with_values({"simulation": {"duration": 2.0}, "faults": []})
    >>> mc = run(sc, n_runs=4, seed=1)
    >>> mc
    MonteCarloResult(n_runs=4, robots=('leader', 'follower_1', 'follower_2'), n_steps=21, dt=0.1, seed=1)
    >>> mc.estimate.shape, mc.run(2).estimate.shape
    ((4, 21, 3, 3), (21, 3, 3))
    """

    t: np.ndarray
    robots: tuple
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
    n_runs: int
    scenario: dict
    event_step: np.ndarray
    event_run: np.ndarray
    event_robot: np.ndarray
    event_code: np.ndarray
    event_value: np.ndarray
    scripted_events: tuple
    event_counts: np.ndarray = None

    def __post_init__(self):
        put = object.__setattr__
        B, N, R = self.n_runs, self.t.size, len(self.robots)
        for name, tail in _SERIES.items():
            arr = np.asarray(getattr(self, name))
            if arr.shape != (B, N, R, *tail):
                raise ValueError(f"{name} must have shape {(B, N, R, *tail)}, got {arr.shape}")
            arr.setflags(write=False)
            put(self, name, arr)
        sizes = {np.shape(getattr(self, k)) for k in _TABLE}
        if len(sizes) != 1 or len(next(iter(sizes))) != 1:
            raise ValueError("the five event_* arrays must be 1-D of one length")
        if self.event_counts is None:
            put(self, "event_counts", self._count_events())
        for name in ("t", "path", *_TABLE, "event_counts"):
            getattr(self, name).setflags(write=False)

    def _count_events(self) -> np.ndarray:
        kind_index = {k: i for i, k in enumerate(EVENT_KINDS)}
        code_kind = np.array([kind_index[k] for k, _ in EVENT_CODES])
        counts = np.zeros((self.n_runs, len(EVENT_KINDS)), dtype=np.int64)
        np.add.at(counts, (self.event_run, code_kind[self.event_code]), 1)
        for e in self.scripted_events:
            counts[:, kind_index[e.kind]] += 1
        return counts

    def __repr__(self) -> str:
        return (
            f"MonteCarloResult(n_runs={self.n_runs}, robots={self.robots}, n_steps={self.n_steps}, "
            f"dt={self.dt}, seed={self.seed})"
        )

    @property
    def n_steps(self) -> int:
        """Number of samples N per run, the initial state included."""
        return int(self.t.size)

    @property
    def n_robots(self) -> int:
        """Number of robots R."""
        return len(self.robots)

    # ------------------------------------------------------------------ one run

    def _run_index(self, i) -> int:
        ok = isinstance(i, int | np.integer) and not isinstance(i, bool | np.bool_)
        if not (ok and -self.n_runs <= i < self.n_runs):
            raise ValueError(f"i must be a run index in [0, {self.n_runs}), got {i!r}")
        return int(i) % self.n_runs

    def events_of_run(self, i) -> tuple[Event, ...]:
        """The event list of run ``i``, as :func:`lfteach.simulate` would have recorded it.

        Parameters
        ----------
        i : int
            Run index, ``0 <= i < n_runs`` (negative counts from the end).

        Returns
        -------
        tuple of Event
            Sorted by time; the scripted fault events first among equal times.
        """
        i = self._run_index(i)
        rows = np.flatnonzero(self.event_run == i)
        reseed = self.scenario.get("estimator", {}).get("reseed_after_rejections", "?")
        events = list(self.scripted_events)
        for k, r, c, v in zip(self.event_step[rows].tolist(), self.event_robot[rows].tolist(),
                              self.event_code[rows].tolist(), self.event_value[rows].tolist(), strict=True):
            kind, detail = EVENT_CODES[c]
            events.append(Event(float(k * self.dt), self.robots[r], kind,
                                detail.format(value=v, hold=ENCODER_HOLD_TIME, reseed=reseed)))
        return tuple(sorted(events, key=lambda e: e.t))

    def run(self, i) -> SimResult:
        """Run ``i`` of the batch as a :class:`lfteach.result.SimResult`.

        It equals ``simulate(scenario, seed=SeedSequence(seed).spawn(n_runs)[i])``
        to round-off (its ``seed`` is the batch's, its ``spawn_key`` ``(i,)``),
        events included.

        Parameters
        ----------
        i : int
            Run index, ``0 <= i < n_runs`` (negative counts from the end).

        Returns
        -------
        SimResult
        """
        i = self._run_index(i)
        return SimResult(
            t=self.t, robots=self.robots, path=self.path, desired_distance=self.desired_distance, dt=self.dt,
            seed=self.seed, spawn_key=(i,), events=self.events_of_run(i), scenario=self.scenario,
            **{name: getattr(self, name)[i] for name in _SERIES},
        )

    # ------------------------------------------------------------------ statistics

    def nees(self) -> np.ndarray:
        """NEES of every robot's pose estimate, shape (runs, N, R): chi-square(3) if consistent."""
        from lfteach.consistency import result_nees

        return result_nees(self)

    def nis(self, sensor: str) -> np.ndarray:
        """NIS of the ``"gps"`` or ``"camera"`` updates, shape (runs, N, R), NaN where none (2 dof)."""
        from lfteach.consistency import result_nis

        return result_nis(self, sensor)

    def consistency(self, *, probability: float = 0.95, after: float = 10.0) -> dict:
        """The batch's consistency verdicts, per robot and per sensor, and per fault phase.

        Uses :mod:`lfteach.consistency`: the NEES of each robot's pose (3 dof)
        and the NIS of each robot's GPS and camera updates (2 dof), averaged
        over the runs at every step, against their chi-square bands
        (:func:`lfteach.consistency.consistency_verdict`), and split into the
        phases before, during and after the scenario's scripted faults
        (:func:`lfteach.consistency.phase_breakdown`; every fault's window counts).
        The step ``t = 0`` (the initial belief, before any update) is left out
        of the NEES.

        Parameters
        ----------
        probability : float, optional
            Coverage of the per-step chi-square band, in (0, 1).
        after : float, optional
            Length of the recovery phase after a fault, s.

        Returns
        -------
        dict
            JSON-serialisable: ``n_runs``, ``fault_windows`` (list of [start,
            end] s), ``nees`` and ``nis``: ``nees[robot]`` and
            ``nis[sensor][robot]`` (only robots with such updates) are dicts with
            ``passed``, ``share_in_band``, ``time_mean`` (the ANEES / ANIS),
            ``band``, ``mean_band``, ``dof``, ``n_steps``, ``reason`` and
            ``phases`` (:func:`lfteach.consistency.phase_breakdown`).
        """
        from lfteach.consistency import consistency_verdict, phase_breakdown, result_windows

        windows = result_windows(self)

        def report(values, dof):
            v = consistency_verdict(values, dof, probability=probability)
            out = {k: _plain(getattr(v, k)) for k in v._fields}
            out["phases"] = _plain(phase_breakdown(values, self.t, windows, dof, after=after,
                                                   probability=probability))
            return out

        nees = self.nees()
        nees[:, 0] = np.nan
        out = {"n_runs": self.n_runs, "fault_windows": [list(w) for w in windows], "nees": {}, "nis": {}}
        for r, name in enumerate(self.robots):
            out["nees"][name] = report(nees[:, :, r], 3)
        for sensor in ("gps", "camera"):
            values = self.nis(sensor)
            out["nis"][sensor] = {
                name: report(values[:, :, r], 2)
                for r, name in enumerate(self.robots)
                if np.isfinite(values[:, :, r]).any()
            }
        return out

    # ------------------------------------------------------------------ files

    def save(self, path) -> Path:
        """Write the batch to a compressed ``.npz`` file that loads without pickle.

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
        arrays = {name: getattr(self, name) for name in (*_SERIES, *_TABLE, "t", "path", "event_counts")}
        arrays.update(
            format_version=np.array(FORMAT_VERSION),
            robots=np.array(self.robots, dtype=str),
            desired_distance=np.array(self.desired_distance),
            dt=np.array(self.dt),
            seed=np.array(self.seed, dtype=np.int64),
            n_runs=np.array(self.n_runs, dtype=np.int64),
            scenario=np.array(json.dumps(self.scenario), dtype=str),
            **events_to_arrays(self.scripted_events, "scripted"),
        )
        return write_npz(p, arrays, "Monte Carlo file")

    @classmethod
    def load(cls, path) -> MonteCarloResult:
        """Read a batch written by :meth:`save` (``np.load`` with ``allow_pickle=False``).

        Raises
        ------
        ValueError
            Naming the file (and the key) if it is missing or not such a file.
        """
        p = Path(path)
        keys = ("format_version", "robots", "desired_distance", "dt", "seed", "n_runs", "scenario",
                "t", "path", "event_counts", *_SERIES, *_TABLE, *_SCRIPTED)
        values = read_npz(p, keys, "Monte Carlo file", "MonteCarloResult.save")
        if int(values.pop("format_version")) != FORMAT_VERSION:
            raise ValueError(f"{p}: format_version must be {FORMAT_VERSION}")
        try:
            scripted = events_from_arrays(values, "scripted")
            return cls(
                robots=tuple(str(r) for r in values.pop("robots").tolist()),
                desired_distance=float(values.pop("desired_distance")),
                dt=float(values.pop("dt")),
                seed=int(values.pop("seed")),
                n_runs=int(values.pop("n_runs")),
                scenario=json.loads(str(values.pop("scenario"))),
                scripted_events=scripted,
                **values,
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{p}: invalid Monte Carlo file: {exc}") from None


def load(path) -> MonteCarloResult:
    """Read a batch written by :meth:`MonteCarloResult.save`; same as :meth:`MonteCarloResult.load`."""
    return MonteCarloResult.load(path)


def _plain(value):
    """numpy scalars, tuples and NaN made JSON-friendly (NaN -> None)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# ---------------------------------------------------------------------- the batch


def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ip = shell.get_ipython()
    return ip is not None and "IPKernelApp" in getattr(ip, "config", {})


def run(scenario: Scenario | None = None, n_runs: int = 100, seed: int | None = None, *,
        progress: bool | None = None) -> MonteCarloResult:
    """Run a scenario ``n_runs`` times at once, each run with its own noise.

    Implements the system of :func:`lfteach.simulate` (§VI-VIII of the paper:
    Eqs. 2-26 with errata 1-7) for a batch, every function called with a leading
    runs axis.

    Parameters
    ----------
    scenario : Scenario, optional
        From :func:`lfteach.load_scenario`; default: the embedded default.
        Its ``[estimator] encoder_design`` must be ``"input"``.
    n_runs : int, optional
        Number of runs, >= 1.
    seed : int, optional
        Seed of the batch, >= 0; run ``i`` is seeded with
        ``numpy.random.SeedSequence(seed).spawn(n_runs)[i]``. Default:
        ``scenario.simulation.seed``.
    progress : bool, optional
        Show a ``tqdm.auto`` progress bar (a terminal's or a notebook's).
        Default: when ``n_runs`` times the number of steps is at least
        :data:`PROGRESS_MIN_ROBOT_STEPS` and stderr is a terminal or this runs
        in a notebook.

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    ValueError
        If ``n_runs`` or ``seed`` is not a valid count, ``scenario`` is not a
        Scenario, or it uses ``encoder_design = "measurement"``.

    Examples
    --------
    >>> import numpy as np
    >>> from lfteach import load_scenario, simulate
    >>> sc = load_scenario().with_values({"simulation": {"duration": 3.0}, "faults": []})
    >>> mc = run(sc, n_runs=5, seed=2)
    >>> alone = simulate(sc, seed=np.random.SeedSequence(2).spawn(5)[3])   # run 3, on its own
    >>> bool(np.allclose(mc.estimate[3], alone.estimate, rtol=0, atol=1e-12))
    True
    """
    if scenario is None:
        scenario = load_scenario()
    if not isinstance(scenario, Scenario):
        raise ValueError(
            f"scenario must be a lfteach Scenario (see load_scenario), got {type(scenario).__name__}"
        )
    n_runs = check_count("n_runs", n_runs, 1)
    if seed is None:
        seed = scenario.simulation.seed
    elif isinstance(seed, np.random.SeedSequence):
        raise ValueError("seed must be a non-negative integer (the batch spawns one SeedSequence per run)")
    seed, _ = _check_seed(seed)
    if scenario.estimator.encoder_design != "input":
        raise ValueError(
            "[estimator] encoder_design must be 'input' for a Monte Carlo batch (design a of erratum 2), "
            f"got {scenario.estimator.encoder_design!r}; run design b with lfteach.simulate"
        )
    if progress is not None and not isinstance(progress, bool | np.bool_):
        raise ValueError(f"progress must be True, False or None, got {progress!r}")
    batch = _Batch(scenario, seed, n_runs)
    steps = batch.N - 1
    show = progress if progress is not None else (
        n_runs * steps >= PROGRESS_MIN_ROBOT_STEPS and (sys.stderr.isatty() or _in_notebook())
    )
    if not show:
        return batch.run(None)
    from tqdm.auto import tqdm

    with tqdm(total=steps, unit="step", desc=f"{n_runs} runs", leave=False) as bar:
        return batch.run(bar.update)


class _Batch:
    """The state of ``B`` runs at once; :meth:`run` is the time loop of :mod:`lfteach.sim`, vectorised.

    State arrays have shape (B, R, ...): runs first, then robots. Where the
    single run loops robot by robot, the batch does every robot at once
    wherever the robots do not depend on each other (prediction, GPS, control);
    only the camera updates go robot by robot, because a follower fuses the
    broadcast its predecessor makes after its own update of the same step.
    """

    def __init__(self, sc: Scenario, seed: int, n_runs: int):
        self.sc, self.seed, self.B = sc, seed, n_runs
        sim, sen, est, fol = sc.simulation, sc.sensors, sc.estimator, sc.followers
        self.dt, self.N = sim.dt, sim.n_steps + 1
        self.names = sc.robot_names
        B, N, R = n_runs, self.N, len(self.names)
        self.R = R
        self.t = np.arange(N) * self.dt
        self.pid_cfg = replace(distance_keeping_config(fol.max_speed), kp=fol.kp, ki=fol.ki, kd=fol.kd)
        p_std = np.array([est.initial_position_std, est.initial_position_std, est.initial_heading_std])
        # scripted faults as per-step masks, and their events (the same in every run)
        scripted, self.scripted_events = {}, []
        for f in sc.faults:
            if f.start > self.t[-1] + 1e-9:
                continue
            m = scripted.setdefault((f.kind, f.robot), np.zeros(N, dtype=bool))
            m |= f.active(self.t)
            what = f"{f.kind} scripted from {f.start:g} s to {f.end:g} s"
            self.scripted_events.append(Event(float(f.start), f.robot, "fault_start", what))
            if f.end <= self.t[-1] + 1e-9:
                self.scripted_events.append(Event(float(f.end), f.robot, "fault_end", what))
        none = np.zeros(N, dtype=bool)
        self.has_gps = np.array([i == 0 or fol.gps for i in range(R)])
        self.gps_robots = np.flatnonzero(self.has_gps)
        # every run's random numbers, drawn from its own streams as simulate draws them
        init = np.empty((B, R, 3))
        self.gps_off = _zeros((N, B, R), dtype=bool)
        self.link_off = _zeros((N, B, R), dtype=bool)
        self.enc_noise = _zeros((N, B, R, 2))
        self.gps_noise = _zeros((N, B, R, 2))
        self.cam_noise = _zeros((N, B, R, 2))
        for b in range(B):
            for i, rngs in enumerate(robot_streams(seed, (b,), R)):
                init[b, i] = rngs["init"].standard_normal(3)
                self.enc_noise[1:, b, i] = rngs["encoders"].standard_normal((N - 1, 2))
                if self.has_gps[i]:
                    self.gps_noise[1:, b, i] = rngs["gps"].standard_normal((N - 1, 2))
                    if sen.gps_outage_probability > 0:
                        self.gps_off[:, b, i] = outage_mask_bursty(
                            N, self.dt, sen.gps_outage_probability, sen.gps_outage_mean_duration,
                            rngs["gps_outages"],
                        )
                if i > 0:
                    self.cam_noise[1:, b, i] = rngs["camera"].standard_normal((N - 1, 2))
                    if sen.comm_drop_probability > 0:
                        self.link_off[:, b, i] = outage_mask_independent(N, sen.comm_drop_probability,
                                                                         rngs["link"])
        self.cam_off = np.zeros((N, R), dtype=bool)
        for i, name in enumerate(self.names):
            self.gps_off[:, :, i] |= scripted.get(("gps_outage", name), none)[:, None]
            self.link_off[:, :, i] |= scripted.get(("comm_loss", name), none)[:, None]
            self.cam_off[:, i] = scripted.get(("camera_loss", name), none)
        # initial state: the truth on the path, the estimate off by the initial uncertainty
        self.truth = np.broadcast_to(np.array(_initial_poses(sc)), (B, R, 3)).copy()
        x0 = self.truth + p_std * init
        x0[..., 2] = wrap_angle(x0[..., 2])
        # the estimates, stored entry by entry (the rows of lfteach.batchkernels): X[i, r] is entry i of
        # robot r's pose in every run, PP[3 i + j, r] entry (i, j) of its covariance; x and P are
        # (B, R, 3) and (B, R, 3, 3) views of them
        self.X = np.ascontiguousarray(x0.transpose(2, 1, 0))
        self.PP = np.ascontiguousarray(np.broadcast_to(np.diag(p_std**2).reshape(9, 1, 1), (9, R, B)))
        self.Q0_rows = tuple(np.diag([est.process_position_std**2] * 2
                                     + [est.process_heading_std**2]).ravel().tolist())
        self.gate2 = _gate(est.gate_probability, 2)
        self.R_gps_rows = (sen.gps_noise_std**2, 0.0, sen.gps_noise_std**2)
        self.R_cam_rows = (sen.camera_range_std**2, sen.camera_bearing_std**2)
        self.enc_var = sen.encoder_noise_std**2
        self.filtered = x0.copy()
        self.wheels = np.zeros((B, R, 2))
        self.hold = hold_init(np.zeros((B, R, 2)))
        self.hold = self.hold._replace(time_invalid=np.zeros((B, R)))
        self.enc_fault = np.zeros((B, R), dtype=bool)
        self.velocity = np.zeros((B, R, 2))  # [v, omega] from the wheel speeds of the last prediction
        G = self.gps_robots.size
        self.gps_mon = gps_monitor_init(0.0)._replace(t_last_valid=np.zeros((B, G)),
                                                      persistent=np.zeros((B, G), dtype=bool))
        self.gps_was_ok = np.ones((B, G), dtype=bool)
        self.rejections = np.zeros((B, G), dtype=np.int64)
        F = R - 1
        self.link_mon = link_monitor_init(0.0)._replace(
            t_last_message=np.zeros((B, F)), last_message_stamp=np.full((B, F), -math.inf),
            dead_reckoning=np.zeros((B, F), dtype=bool),
        )
        self.pid = PIDState(*(np.full((B, F), v, dtype=float) for v in pid_init(self.pid_cfg)))
        self.progress = np.zeros(B)
        # the last accepted broadcast of each follower's predecessor: t, pose, filtered, v, omega
        self.msg_t = np.zeros((B, F))
        self.msg_pose = x0[:, :-1].copy()
        self.msg_filtered = x0[:, :-1].copy()
        self.msg_vel = np.zeros((B, F, 2))
        # the cross-covariance bookkeeping of lfteach.crosscov (estimator.cross_covariance = "tracked"):
        # this step's error transitions M, N of every robot; each follower's cross-covariances with
        # the robots ahead and the (M, N) it last received for them (zero: never received)
        # (row-major 3x3 matrices as 9-tuples of (B,) rows, the layout of lfteach.batchkernels)
        self.tracked = est.cross_covariance == "tracked"
        self._zero, self._one = zero, one = np.zeros(B), np.ones(B)  # never written to
        eye = (one, zero, zero, zero, one, zero, zero, zero, one)
        self.err_M = [eye] * R
        self.err_N = [(zero,) * 9] * R
        self.cross = [[(zero,) * 9] * f for f in range(R)]
        self.relay = [[((zero,) * 9, (zero,) * 9)] * f for f in range(R)]
        self.cam_rejections = np.zeros((B, R), dtype=np.int64)
        # time-first while running (each step writes one contiguous block), runs-first views at the end
        self.log = {name: _zeros((N, B, R, *tail)) for name, tail in _SERIES.items()}
        for name in ("gps_mode", "link_mode"):
            self.log[name] = _zeros((N, B, R), dtype=np.int8)
        self.events: list[tuple] = []

    @property
    def x(self) -> np.ndarray:
        """The estimates, (B, R, 3): a view of :attr:`X`."""
        return self.X.transpose(2, 1, 0)

    @property
    def P(self) -> np.ndarray:
        """The covariances, (B, R, 3, 3): a view of :attr:`PP`."""
        return self.PP.reshape(3, 3, self.R, self.B).transpose(3, 2, 0, 1)

    # ------------------------------------------------------------------ helpers
    def _event(self, k: int, code: int, mask: np.ndarray, robots, values=None):
        """Record an event for every True of ``mask`` (B, len(robots)) or (B,) for one robot."""
        if not mask.any():
            return
        m = mask if mask.ndim == 2 else mask[:, None]
        runs, cols = np.nonzero(m)
        rob = np.asarray(robots).reshape(-1)[cols]
        if values is None:
            val = np.full(runs.size, np.nan)
        else:
            val = (values if values.ndim == 2 else values[:, None])[runs, cols]
        self.events.append((np.full(runs.size, k), runs, rob, np.full(runs.size, code), val))

    # ------------------------------------------------------------------ sensing + estimation
    def _estimate(self, k: int, t: float):
        sc, dt, B, R = self.sc, self.dt, self.B, self.R
        rob, sen, est = sc.robot, sc.sensors, sc.estimator
        all_robots = np.arange(R)
        # encoders: the wheel speeds driven during the last step
        z_enc = read_encoders(self.wheels, noise=self.enc_noise[k], noise_std=sen.encoder_noise_std,
                              max_wheel_speed=rob.max_wheel_speed)
        valid = encoder_reading_valid(z_enc, rob.max_wheel_speed)
        self._event(k, _ENC_REJECTED, ~valid, all_robots)
        self.hold, held = hold_step(self.hold, z_enc, valid, dt, ENCODER_HOLD_TIME)
        self._event(k, _ENC_FAULT, held.fault & ~self.enc_fault, all_robots)
        self.enc_fault = held.fault
        # prediction (erratum 2, design a): the held readings are the input, their noise V M V^T
        # (kernels.encoder_predict, every robot of every run at once: rows robot-major, b + B i)
        var = np.where(self.enc_fault, self.enc_var * ENCODER_FAULT_INFLATION, self.enc_var)
        w = held.value.transpose(2, 1, 0).reshape(2, R * B)
        x, P, v, omega, F = encoder_predict(tuple(self.X.reshape(3, R * B)), tuple(self.PP.reshape(9, R * B)),
                                            w[0], w[1], dt, rob.wheel_radius, rob.wheel_base,
                                            var.T.reshape(-1), self.Q0_rows)
        self.X = np.stack(x).reshape(3, R, B)
        self.PP = np.stack(P).reshape(9, R, B)
        self.velocity = np.stack([v, omega], axis=-1).reshape(R, B, 2).transpose(1, 0, 2)
        if self.tracked:
            zero, one = self._zero, self._one  # the same objects every step: batchkernels.where skips them
            self.err_M = [(one, zero, F[2][i * B:(i + 1) * B], zero, one, F[5][i * B:(i + 1) * B],
                           zero, zero, one) for i in range(R)]
            self.err_N = [(zero,) * 9] * R

        gps_log = np.full((B, R, 2), np.nan)
        gps_nis = np.full((B, R), np.nan)
        gps_mode = np.full((B, R), GPS_NONE, dtype=np.int8)
        G = self.gps_robots
        if G.size:
            out = self.gps_off[k][:, G]
            zg = read_gps(self.truth[:, G], noise=self.gps_noise[k][:, G], noise_std=sen.gps_noise_std,
                          map_size=sc.simulation.map_size, available=~out)
            fix_ok = ~out & gps_fix_valid(zg, sc.simulation.map_size)
            self._event(k, _GPS_INVALID, ~out & ~fix_ok, G)
            if fix_ok.any():
                # kernels.gps_update, robot by robot (a fix is fused whole or not at all)
                nis, accepted = np.full(fix_ok.shape, np.nan), np.zeros(fix_ok.shape, dtype=bool)
                for gi, i in enumerate(G):
                    u = gps_update(tuple(self.X[:, i]), tuple(self.PP[:, i]), (zg[:, gi, 0], zg[:, gi, 1]),
                                   self.R_gps_rows, self.gate2, fuse=fix_ok[:, gi])
                    self.X[:, i], self.PP[:, i] = u.x, u.P
                    nis[:, gi], accepted[:, gi] = u.nis, u.accepted
                    if self.tracked:
                        M = self.err_M[i]
                        self.err_M[i] = where(u.accepted, mm3(error_transition(u.K, _H_GPS), M), M)
                gated = fix_ok & ~accepted
                self.rejections = np.where(accepted, 0, self.rejections + gated)
                self._event(k, _GPS_GATED, gated, G, nis)
                reseed = gated & (self.rejections >= est.reseed_after_rejections)
            else:  # no run has a fix (a scripted outage): an update would fuse nothing anywhere
                nis = np.full(fix_ok.shape, np.nan)
                reseed = fix_ok
            if reseed.any():
                x, P = self.x[:, G], self.P[:, G]  # copies
                x[..., :2] = np.where(reseed[..., None], zg, x[..., :2])
                Pr = P.copy()
                Pr[..., :2, :] = 0.0
                Pr[..., :, :2] = 0.0
                Pr[..., 0, 0] = Pr[..., 1, 1] = sen.gps_noise_std**2
                P = np.where(reseed[..., None, None], Pr, P)
                if self.tracked:  # the position error is now the fix's own
                    for gi, i in enumerate(G):
                        M = self.err_M[i]
                        self.err_M[i] = where(reseed[:, gi], (0.0,) * 6 + M[6:], M)
                self.rejections = np.where(reseed, 0, self.rejections)
                self._event(k, _GPS_RESEEDED, reseed, G)
                self.x[:, G], self.P[:, G] = x, P
            self.gps_mon, status = gps_monitor_step(self.gps_mon, t, fix_ok, sen.gps_outage_timeout,
                                                    log=False)
            gps_mode[:, G] = np.where(fix_ok, GPS_OK, np.where(status.status == "persistent", GPS_PERSISTENT,
                                                               GPS_OUTAGE))
            self._event(k, _GPS_PERSISTENT_EVENT, status.event == "gps_outage_persistent", G,
                        status.time_since_fix)
            self._event(k, _GPS_RESTORED, status.event == "gps_restored", G, status.time_since_fix)
            self._event(k, _GPS_OUTAGE_EVENT, self.gps_was_ok & ~fix_ok, G)
            self.gps_was_ok = fix_ok
            gps_log[:, G] = zg
            gps_nis[:, G] = nis

        cam_log = np.full((B, R, 2), np.nan)
        cam_nis = np.full((B, R), np.nan)
        link_mode = np.full((B, R), LINK_NONE, dtype=np.int8)
        if R > 1:
            followers = np.arange(1, R)
            # every predecessor broadcasts at t; the link drops some of the messages
            stamps = np.where(self.link_off[k][:, 1:], np.nan, t)
            self.link_mon, link = link_monitor_step(self.link_mon, t, stamps, sen.comm_timeout, log=False)
            self._event(k, _COMM_LOST, link.event == "comm_lost", followers, link.time_since_message)
            self._event(k, _COMM_RESTORED, link.event == "comm_restored", followers, link.time_since_message)
            link_mode[:, 1:] = np.where(link.mode == "dead_reckoning", LINK_DEAD_RECKONING, LINK_OK)
            # every follower's camera at once (the readings depend on the truth only)
            seen = ~self.cam_off[k, 1:]
            Z = read_camera(self.truth[:, 1:], self.truth[:, :-1, :2], noise=self.cam_noise[k][:, 1:],
                            range_std=sen.camera_range_std, bearing_std=sen.camera_bearing_std,
                            available=seen)
            cam_log[:, 1:] = Z
            Z_ok = camera_reading_valid(Z, min_range=sen.camera_min_range, max_range=sen.camera_max_range,
                                        field_of_view=sen.camera_field_of_view)
            for f in followers:
                if self.tracked:
                    # the relay of lfteach.sim: what the predecessor broadcast, or the last one received
                    got = choice(link.accepted[:, f - 1])
                    sent = [*self.relay[f - 1], (self.err_M[f - 1], self.err_N[f - 1])]
                    self.relay[f] = [(where(got, Ms, Mo), where(got, Ns, No))
                                     for (Ms, Ns), (Mo, No) in zip(sent, self.relay[f], strict=True)]
                    M = self.err_M[f]
                    T = (cross_predict(M, self.cross[f], self.relay[f]) if self.has_gps[f] else
                         motion_cross_predict(M[2], M[5], self.cross[f], self.relay[f]))  # M is still F
                    self.cross[f] = list(T)
                if not seen[f - 1]:
                    continue
                zc, ok = Z[:, f - 1], Z_ok[:, f - 1]
                self._event(k, _CAM_INVALID, ~ok, f)
                fuse = ok & link.accepted[:, f - 1]  # a fresh broadcast only (erratum 6)
                if not fuse.any():
                    continue
                # the predecessor's estimate, after its own update of this step, with its covariance
                if self.tracked:
                    # kernels.cross_limit and kernels.camera_consider_update, every run at once
                    Pf, Pl = tuple(self.PP[:, f]), tuple(self.PP[:, f - 1])
                    C, shared = cross_limit(T[-1], Pf, Pl, products=True)
                    u, C_new, A, KJ = camera_consider_update(
                        tuple(self.X[:, f]), Pf, (zc[:, 0], zc[:, 1]), (self.X[0, f - 1], self.X[1, f - 1]),
                        self.R_cam_rows, Pl, C, self.gate2, fuse=fuse, masked=False, shared=shared)
                    self.X[:, f], self.PP[:, f] = u.x, u.P
                    acc = choice(u.accepted)
                    # with the predecessor: from the update itself; with the robots ahead of it: crosscov
                    ahead = self.cross[f - 1]
                    new = [*(cross_update(A, KJ, T[:-1], ahead[:-1], ahead[-1]) if f > 1 else ()), C_new]
                    self.cross[f] = [where(acc, n, o) for n, o in zip(new, self.cross[f], strict=True)]
                    Mf = self.err_M[f]
                    self.err_M[f] = where(acc, mm3(A, Mf), Mf)
                    self.err_N[f] = where(acc, tuple(-v for v in KJ), (self._zero,) * 9)
                else:  # erratum 6 alone: kernels.camera_update, the predecessor's covariance folded into R
                    Pl = self.PP[:, f - 1]
                    u = camera_update(tuple(self.X[:, f]), tuple(self.PP[:, f]), (zc[:, 0], zc[:, 1]),
                                      (self.X[0, f - 1], self.X[1, f - 1]), self.R_cam_rows,
                                      (Pl[0], Pl[1], Pl[4]), self.gate2, fuse=fuse)
                    self.X[:, f], self.PP[:, f] = u.x, u.P
                nis = np.where(fuse, u.nis, np.nan)
                cam_nis[:, f] = nis
                self._event(k, _CAM_GATED, fuse & ~u.accepted, f, nis)
                self._camera_lockout(k, f, fuse, u, zc)
        self.filtered = lowpass_pose_step(self.filtered, self.x, est.lowpass_alpha)
        if R > 1:
            got = link.accepted
            self.msg_t = np.where(got, t, self.msg_t)
            self.msg_pose = np.where(got[..., None], self.x[:, :-1], self.msg_pose)
            self.msg_filtered = np.where(got[..., None], self.filtered[:, :-1], self.msg_filtered)
            self.msg_vel = np.where(got[..., None], self.velocity[:, :-1], self.msg_vel)
        lg = self.log
        lg["gps"][k] = gps_log
        lg["encoders"][k] = z_enc
        lg["camera"][k] = cam_log
        lg["gps_mode"][k] = gps_mode
        lg["link_mode"][k] = link_mode
        lg["gps_nis"][k] = gps_nis
        lg["camera_nis"][k] = cam_nis

    def _camera_lockout(self, k: int, f: int, tried, u, zc):
        """The camera gate lock-out of :mod:`lfteach.sim` (``_Run._camera_reseed``), for the rows in it."""
        sen, est = self.sc.sensors, self.sc.estimator
        rej = self.cam_rejections[:, f]
        rej = np.where(tried, np.where(u.accepted | ~np.isfinite(u.nis), 0, rej + 1), rej)
        now = tried & (rej >= est.reseed_after_rejections)
        self.cam_rejections[:, f] = np.where(now, 0, rej)
        if not now.any():
            return
        d, alpha = zc[:, 0], zc[:, 1]
        x, P, Pp = self.x[:, f], self.P[:, f], self.P[:, f - 1]
        var_th = np.maximum(P[:, 2, 2], CAMERA_RESEED_HEADING_STD**2)
        phi = x[:, 2] + alpha
        var = (sen.camera_range_std**2 + d * d * (sen.camera_bearing_std**2 + var_th)
               + np.maximum(Pp[:, 0, 0], Pp[:, 1, 1]))
        xr = x.copy()
        xr[:, 0] = self.x[:, f - 1, 0] - d * np.cos(phi)
        xr[:, 1] = self.x[:, f - 1, 1] - d * np.sin(phi)
        Pr = P.copy()
        Pr[:, :2, :] = 0.0
        Pr[:, :, :2] = 0.0
        Pr[:, 0, 0] = Pr[:, 1, 1] = var
        Pr[:, 2, 2] = var_th
        self.x[:, f] = np.where(now[:, None], xr, x)
        self.P[:, f] = np.where(now[:, None, None], Pr, P)
        if self.tracked:  # a new start: what it shared with the robots ahead is not known any more
            M, zero = self.err_M[f], (0.0,) * 9
            self.err_M[f] = where(now, zero[:6] + M[6:], M)
            self.err_N[f] = where(now, zero, self.err_N[f])
            self.cross[f] = [where(now, zero, Cj) for Cj in self.cross[f]]
        self._event(k, _CAM_RESEEDED, now, f)

    def _initial_log(self):
        lg = self.log
        for name in ("gps", "encoders", "camera", "gps_nis", "camera_nis"):
            lg[name][0] = np.nan
        lg["gps_mode"][0] = np.where(self.has_gps, GPS_OK, GPS_NONE)
        lg["link_mode"][0] = np.where(np.arange(self.R) > 0, LINK_OK, LINK_NONE)

    # ------------------------------------------------------------------ control
    def _control(self, t: float) -> np.ndarray:
        sc, B, R = self.sc, self.B, self.R
        rob, fol = sc.robot, sc.followers
        use_filtered = sc.estimator.controller_input == "filtered"
        pose = self.filtered if use_filtered else self.x
        cmd = np.empty((B, R, 2))
        lead = pure_pursuit_step(sc.path, pose[:, 0], self.progress, lookahead=sc.leader.lookahead,
                                 speed=sc.leader.speed, wheel_radius=rob.wheel_radius,
                                 wheel_base=rob.wheel_base, max_wheel_speed=rob.max_wheel_speed)
        self.progress = lead.progress
        cmd[:, 0, 0], cmd[:, 0, 1] = lead.v, lead.omega
        if R > 1:
            # the predecessor's last broadcast, carried forward to now on a constant-turn arc
            px, py = _position_at(self.msg_filtered if use_filtered else self.msg_pose, self.msg_vel,
                                  t - self.msg_t)
            own = pose[:, 1:]
            dx, dy = px - own[..., 0], py - own[..., 1]
            d = np.hypot(dx, dy)
            bearing = np.where(d > 1e-9, wrap_angle(np.arctan2(dy, dx) - own[..., 2]), 0.0)
            self.pid, terms = distance_keeping_step(self.pid_cfg, self.pid, fol.desired_distance, d,
                                                    self.msg_vel[..., 0], self.dt)
            v, w = saturate_wheel_speeds(terms.u, fol.heading_gain * bearing, rob.wheel_radius,
                                         rob.wheel_base, rob.max_wheel_speed)
            cmd[:, 1:, 0], cmd[:, 1:, 1] = v, w
        return cmd

    # ------------------------------------------------------------------ the loop
    def run(self, progress=None) -> MonteCarloResult:
        rob, lg = self.sc.robot, self.log
        for k in range(self.N):
            t = k * self.dt
            if k > 0:
                self._estimate(k, t)
                if progress is not None:
                    progress(1)
            else:
                self._initial_log()
            cmd = self._control(t)
            wl, wr = body_to_wheel(cmd[..., 0], cmd[..., 1], rob.wheel_radius, rob.wheel_base)
            self.wheels = np.stack([wl, wr], axis=-1)
            lg["truth"][k] = self.truth
            lg["estimate"][k] = self.x
            lg["filtered"][k] = self.filtered
            lg["covariance"][k] = self.P
            lg["commands"][k] = cmd
            # Eq. (2): the truth moves with the true wheel speeds, nothing else
            self.truth = unicycle_step(self.truth, cmd, self.dt)
        return self._result()

    def _result(self) -> MonteCarloResult:
        if self.events:
            table = [np.concatenate(col) for col in zip(*self.events, strict=True)]
        else:
            table = [np.zeros(0, dtype=int)] * 4 + [np.zeros(0)]
        step, runs, robot, code, value = table
        order = np.lexsort((code, robot, step, runs))
        return MonteCarloResult(
            t=self.t, robots=self.names, path=np.asarray(self.sc.path.points, dtype=float),
            desired_distance=self.sc.followers.desired_distance, dt=self.dt, seed=self.seed, n_runs=self.B,
            scenario=self.sc.to_dict(), scripted_events=tuple(self.scripted_events),
            event_step=step[order].astype(np.int32), event_run=runs[order].astype(np.int32),
            event_robot=robot[order].astype(np.int16), event_code=code[order].astype(np.int8),
            event_value=value[order].astype(float),
            **{name: np.moveaxis(a, 0, 1) for name, a in self.log.items()},
        )


def _zeros(shape: tuple, dtype=float) -> np.ndarray:
    """``np.zeros(shape, dtype)`` in its own anonymous memory map, for the batch's big arrays.

    numpy asks the kernel for huge pages on large arrays; where the kernel then
    compacts memory on the first touch of each page (``defrag = madvise``, common
    on virtual machines) that first write costs several times an ordinary page
    fault. A plain anonymous map is zero-filled, takes ordinary pages, and is
    released when the last array using it goes. The numbers are the same.
    """
    dtype = np.dtype(dtype)
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes < 1 << 22:  # small: numpy's own allocation is as good
        return np.zeros(shape, dtype=dtype)
    return np.frombuffer(mmap.mmap(-1, nbytes), dtype=dtype).reshape(shape)


def _position_at(pose: np.ndarray, velocity: np.ndarray, age: np.ndarray):
    """``Message.position_at`` of :mod:`lfteach.sim` for arrays: ``(x, y)`` carried ``age`` s forward."""
    x, y, th = pose[..., 0], pose[..., 1], pose[..., 2]
    v, w = velocity[..., 0], velocity[..., 1]
    straight = np.abs(w * age) < 1e-9
    w_safe = np.where(straight, 1.0, w)
    r = v / w_safe
    th1 = th + w * age
    c, s = np.cos(th), np.sin(th)
    arc_x = x + r * (np.sin(th1) - s)
    arc_y = y - r * (np.cos(th1) - c)
    line_x = x + v * age * c
    line_y = y + v * age * s
    fresh = age <= 0.0
    return (np.where(fresh, x, np.where(straight, line_x, arc_x)),
            np.where(fresh, y, np.where(straight, line_y, arc_y)))
