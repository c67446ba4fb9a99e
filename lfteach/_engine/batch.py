"""The array backend of a Monte Carlo batch: one row of ``B`` numbers per run, the filter on
:mod:`lfteach._engine.rows`.

The counterpart of :mod:`lfteach._engine.single` for ``B`` runs at once: every
value of a phase of :mod:`lfteach.sim` is an array with the runs on its first
axis, a branch of one run becomes a mask, the noise is drawn up front from each
run's own streams (in the order and shapes one run draws it), and events go to
a table instead of a list.
"""

from __future__ import annotations

import math
import mmap

import numpy as np

from lfteach._engine import pursuit
from lfteach._engine import rows as rk
from lfteach._engine.floats import cross_predict, cross_update, error_transition, mm3
from lfteach._engine.single import PoseEKF
from lfteach._engine.textbook import Textbook
from lfteach.kinematics import unicycle_step

_H_GPS = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
#: The series a batch logs: name -> trailing shape after (runs, N, R).
SERIES = {
    "truth": (3,), "estimate": (3,), "filtered": (3,), "covariance": (3, 3),
    "gps": (2,), "encoders": (2,), "camera": (2,), "commands": (2,),
    "gps_nis": (), "camera_nis": (), "gps_mode": (), "link_mode": (),
}


def zeros(shape: tuple, dtype=float) -> np.ndarray:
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


def _where_nested(mask, new, old):
    if new is old:
        return new
    if isinstance(new, tuple):
        return tuple(_where_nested(mask, a, b) for a, b in zip(new, old, strict=True))
    return np.where(mask, new, old)


class RowsPoseEKF(PoseEKF):
    """:class:`lfteach._engine.single.PoseEKF` for ``B`` runs: each entry of ``x`` and ``P`` a row (B,)."""

    __slots__ = ("one", "vel", "zero")

    def __init__(self, x0, P0, Q0, wheel_radius, wheel_base, encoder_var, track=True):
        B = x0.shape[0]
        self.track = track
        self.x = tuple(np.ascontiguousarray(x0.T))
        self.P = tuple(np.full(B, float(v)) for v in np.asarray(P0, dtype=float).ravel())
        self.Q0 = tuple(np.asarray(Q0, dtype=float)[:3, :3].ravel().tolist())
        self.r, self.b, self.var = wheel_radius, wheel_base, encoder_var
        # the same objects every step: rows.where skips an entry that is one object on both sides
        self.zero, self.one = zero, one = np.zeros(B), np.ones(B)
        self.M = (one, zero, zero, zero, one, zero, zero, zero, one)
        self.N = (zero,) * 9
        self.vel = (zero, zero)

    def predict(self, wheels, dt, var_scale):
        x, P, v, omega, F = rk.encoder_predict(self.x, self.P, wheels[:, 0], wheels[:, 1], dt, self.r, self.b,
                                               self.var * var_scale, self.Q0)
        self.x, self.P, self.vel = x, P, (v, omega)
        if self.track:
            zero, one = self.zero, self.one
            self.M = (one, zero, F[2], zero, one, F[5], zero, zero, one)
            self.N = (zero,) * 9

    def gps(self, z, fuse, R, gate, gate1):
        u = rk.gps_update(self.x, self.P, (z[:, 0], z[:, 1]), R, gate, fuse=fuse, gate1=gate1)
        self.x, self.P = u.x, u.P
        if self.track:
            self.M = rk.where(u.accepted, mm3(error_transition(u.K, _H_GPS), self.M), self.M)
        return u.nis, u.accepted

    def camera(self, z, lead_xy, R, lead_P_xy, gate, fuse):
        u = rk.camera_update(self.x, self.P, (z[:, 0], z[:, 1]), lead_xy, R, lead_P_xy, gate, fuse=fuse)
        self.x, self.P = u.x, u.P
        return u.nis, u.accepted

    def camera_consider(self, z, lead_xy, R, lead_P, C, gate, fuse):
        C, shared = rk.cross_limit(C, self.P, lead_P, products=True)
        u, C_new, A, KJ = rk.camera_consider_update(self.x, self.P, (z[:, 0], z[:, 1]), lead_xy, R, lead_P, C,
                                                    gate, fuse=fuse, masked=False, shared=shared)
        self.x, self.P = u.x, u.P
        acc = rk.choice(u.accepted)
        self.M = rk.where(acc, mm3(A, self.M), self.M)
        self.N = rk.where(acc, tuple(-v for v in KJ), (self.zero,) * 9)
        return u.nis, u.accepted, A, KJ, C_new

    def cross_predict(self, cross, relay):
        M = self.M
        if M[0] is self.one and M[4] is self.one and M[8] is self.one:  # still the motion Jacobian
            return rk.motion_cross_predict(M[2], M[5], cross, relay)
        return cross_predict(M, cross, relay)

    @staticmethod
    def cross_update(A, KJ, T, predecessor_cross, predecessor_last):
        return cross_update(A, KJ, T, predecessor_cross, predecessor_last)

    def reseed(self, where, xy, var, heading_var=None, forget=False):
        z = self.zero
        p = list(self.P)
        for i in (0, 1):
            for j in range(3):
                p[3 * i + j] = p[3 * j + i] = z
        p[0] = p[4] = np.broadcast_to(var, z.shape)
        if heading_var is not None:
            p[8] = heading_var
        self.x = rk.where(where, (xy[0], xy[1], self.x[2]), self.x)
        self.P = rk.where(where, p, self.P)
        M = self.M
        self.M = rk.where(where, (z,) * 6 + M[6:], M)
        if forget:
            self.N = rk.where(where, (z,) * 9, self.N)

    def zero_cross(self):
        return (self.zero,) * 9

    def pose(self):
        return np.stack(self.x, axis=-1)

    def cov(self):
        return np.stack(self.P, axis=-1).reshape(-1, 3, 3)

    def velocity(self):
        return self.vel


class Batch(Textbook):
    """``B`` runs: values are arrays with the runs first, noise drawn up front, events in a table."""

    single = False
    pose_filter = RowsPoseEKF
    nan = math.nan
    cos, sin, hypot, atan2, isfinite = np.cos, np.sin, np.hypot, np.arctan2, np.isfinite
    maximum, minimum = staticmethod(np.maximum), staticmethod(np.minimum)
    progress_every = 1
    #: the textbook's functions broadcast over the runs as they are; pure pursuit's search has a rows twin
    pure_pursuit_step = staticmethod(pursuit.pure_pursuit_step_rows)

    def __init__(self, n_runs: int):
        self.B = n_runs
        self.events: list[tuple] = []
        self.log: dict[str, np.ndarray] = {}

    @staticmethod
    def where(mask, a, b):
        return np.where(mask, a, b)

    @staticmethod
    def any(mask) -> bool:
        return bool(np.any(mask))

    @staticmethod
    def no(mask):
        return ~mask

    def fill(self, value, dtype=float):
        return np.full(self.B, value, dtype=dtype)

    @staticmethod
    def stamp(lost, t):
        return np.where(lost, np.nan, t)

    @staticmethod
    def position(pose):
        return pose[:, :2]

    @staticmethod
    def position_rows(pose):
        return np.ascontiguousarray(pose[:, 0]), np.ascontiguousarray(pose[:, 1])

    @staticmethod
    def split(pose):
        return pose.T

    @staticmethod
    def where_message(mask, new, old):
        """The last accepted broadcast: ``new`` where ``mask``, ``old`` elsewhere (what control reads)."""
        m = rk.choice(mask)
        if m is True or m is False:
            return new if m else old
        return new.__class__(
            np.where(m, new.t, old.t), np.where(m[:, None], new.pose, old.pose),
            np.where(m[:, None], new.filtered, old.filtered), np.where(m, new.v, old.v),
            np.where(m, new.omega, old.omega),
            tuple(np.where(m, a, b) for a, b in zip(new.P_xy, old.P_xy, strict=True)),
        )

    @staticmethod
    def where_rows(mask, new, old):
        """Nested tuples of rows (a 3x3 matrix is 9 rows; the relay pairs of them): ``new`` where ``mask``."""
        m = rk.choice(mask)
        if m is True or m is False:
            return new if m else old
        return _where_nested(m, new, old)

    @staticmethod
    def drive(truth, v, w, dt):
        return unicycle_step(truth, np.stack([v, w], axis=-1), dt)

    @staticmethod
    def pair(a, b):
        return np.stack([a, b], axis=-1)

    @staticmethod
    def command(v, w):
        return v, w

    @staticmethod
    def steps(values):
        return values

    @staticmethod
    def gather(per_run):
        """The runs' draws stacked, runs first."""
        return np.stack(per_run)

    @staticmethod
    def gather_steps(per_run, scripted):
        """Per-step masks of every run, (N, B): each run's random part or the scripted one."""
        return np.stack(per_run, axis=1) | scripted[:, None]

    @staticmethod
    def poses(a):
        return np.array(a, dtype=float)

    @staticmethod
    def no_transition(ekf):
        return ((ekf.zero,) * 9, (ekf.zero,) * 9)

    def predraw(self, rngs, has_gps: bool, follower: bool, n_steps: int, sightings: int = 0) -> dict:
        """Every run's sensor noise of one robot, (N, B, 2), drawn in the order and shapes of one run.

        ``sightings`` readings a step of the ``"sightings"`` stream (the camera's view of the other
        robots) come as (N, B, sightings, 2): one run draws them slot by slot each step.
        """
        streams = ["encoders", *(["gps"] if has_gps else []), *(["camera"] if follower else [])]
        noise = {}
        for stream in streams:
            noise[stream] = out = zeros((n_steps, self.B, 2))
            for b, g in enumerate(rngs):
                out[1:, b] = g[stream].standard_normal((n_steps - 1, 2))
        if sightings:
            noise["sightings"] = out = zeros((n_steps, self.B, sightings, 2))
            for b, g in enumerate(rngs):
                out[1:, b] = g["sightings"].standard_normal((n_steps - 1, sightings, 2))
        return noise

    def start_log(self, n_steps, n_robots):
        shape = (n_steps, self.B, n_robots)
        self.log = {name: zeros((*shape, *tail), dtype=np.int8 if name.endswith("_mode") else float)
                    for name, tail in SERIES.items()}

    @staticmethod
    def draws(robot, stream, k, slot=None):
        noise = robot.noise[stream][k]
        return {"noise": noise if slot is None else noise[:, slot]}

    def record(self, k, t, robot, code, mask, value=None):
        if not mask.any():
            return
        runs = np.flatnonzero(mask)
        val = np.full(runs.size, np.nan) if value is None else np.broadcast_to(value, mask.shape)[runs]
        n = runs.size
        self.events.append((np.full(n, k), runs, np.full(n, robot.index), np.full(n, code), val))

    def write(self, k, robot, names, values):
        log = self.log
        for key, v in zip(names, values, strict=True):
            log[key][k, :, robot.index] = v
