"""Many runs of the whole system at once: a Monte Carlo batch through the same code as one run.

One simulation (:func:`lfteach.simulate`) says how *one* realisation of the
noise went. Whether a filter is honest about its uncertainty (the NEES and NIS
tests of :mod:`lfteach.consistency`), how often a link loss ends in a large
following error, how the error spreads during a GPS outage: these need many
runs. :func:`run` makes them as one batch, every array carrying a leading
runs axis:

* **The same code.** A batch runs the one description of the system's step
  in :mod:`lfteach.sim` (its named phases: encoders, GPS, link, camera,
  broadcast, control), on an array backend whose values carry a leading runs
  axis: every gate, re-seed, monitor, event and control law is the one a single
  run executes. Only the numbers are held differently: the filter of each
  robot keeps one row of ``B`` numbers per entry (the private engine's
  ``rows`` kernels, the same formulas as one run's float kernels), a branch of
  one run becomes a mask, and events go to a table.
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
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfteach._engine.batch import SERIES as _SERIES
from lfteach._engine.batch import Batch
from lfteach._validate import check_count
from lfteach.result import (
    EVENT_KINDS,
    Event,
    SimResult,
    events_from_arrays,
    events_to_arrays,
    npz_path,
    read_npz,
    write_npz,
)
from lfteach.scenario import Scenario, load_scenario
from lfteach.sim import EVENT_CODES, Run, check_seed, event_text

__all__ = ["EVENT_CODES", "FORMAT_VERSION", "PROGRESS_MIN_ROBOT_STEPS", "MonteCarloResult", "load", "run"]

#: Version of the ``.npz`` layout written by :meth:`MonteCarloResult.save`.
FORMAT_VERSION = 1
#: ``progress=None`` shows a bar from this many run-steps (runs x steps) on, in a terminal or notebook.
PROGRESS_MIN_ROBOT_STEPS = 200_000

#: What each event code of the batch's event table stands for: ``(kind, detail)``, the one
#: table of :data:`lfteach.sim.EVENT_CODES`. The detail is formatted with the event's ``value``
#: (a NIS, or seconds). A new kind goes at the end (a saved batch keeps the codes).
EVENT_CODES = EVENT_CODES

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
        happened, sorted by run and step, and within a step in the order recorded
        (as one run records them: sensing robot by robot, then control robot by robot).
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
            events.append(Event(float(k * self.dt), self.robots[r], *event_text(c, v, reseed)))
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
    seed, _ = check_seed(seed)
    if scenario.estimator.encoder_design != "input":
        raise ValueError(
            "[estimator] encoder_design must be 'input' for a Monte Carlo batch (design a of erratum 2), "
            f"got {scenario.estimator.encoder_design!r}; run design b with lfteach.simulate"
        )
    if progress is not None and not isinstance(progress, bool | np.bool_):
        raise ValueError(f"progress must be True, False or None, got {progress!r}")
    batch = _new_batch(scenario, seed, n_runs)
    steps = batch.N - 1
    show = progress if progress is not None else (
        n_runs * steps >= PROGRESS_MIN_ROBOT_STEPS and (sys.stderr.isatty() or _in_notebook())
    )
    if not show:
        return _result(batch.run(None))
    from tqdm.auto import tqdm

    with tqdm(total=steps, unit="step", desc=f"{n_runs} runs", leave=False) as bar:
        return _result(batch.run(bar.update))


def _new_batch(scenario: Scenario, seed: int, n_runs: int) -> Run:
    """The batch's state: the system of :mod:`lfteach.sim` on the batch backend, run ``i`` keyed ``(i,)``."""
    return Run(scenario, seed, [(i,) for i in range(n_runs)], Batch(n_runs))


def _result(run: Run) -> MonteCarloResult:
    """The batch's :class:`MonteCarloResult`: the logged series runs first, the event table sorted."""
    ops = run.ops
    if ops.events:
        table = [np.concatenate(col) for col in zip(*ops.events, strict=True)]
    else:
        table = [np.zeros(0, dtype=int)] * 4 + [np.zeros(0)]
    step, runs, robot, code, value = table
    order = np.lexsort((step, runs))  # stable: a step's events in the order recorded, as in one run
    sc = run.sc
    return MonteCarloResult(
        t=run.t, robots=run.names, path=np.asarray(sc.path.points, dtype=float),
        desired_distance=sc.followers.desired_distance, dt=run.dt, seed=run.seed, n_runs=ops.B,
        scenario=sc.to_dict(), scripted_events=tuple(run.scripted_events),
        event_step=step[order].astype(np.int32), event_run=runs[order].astype(np.int32),
        event_robot=robot[order].astype(np.int16), event_code=code[order].astype(np.int8),
        event_value=value[order].astype(float),
        **{name: np.moveaxis(a, 0, 1) for name, a in ops.log.items()},
    )
