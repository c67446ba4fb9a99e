"""The array backend of one run: Python floats and bools, the filter on :mod:`lfteach._engine.floats`.

:mod:`lfteach.sim` writes the system's step once, over a *backend*: the
values a phase computes with (floats here, one row per run in
:mod:`lfteach._engine.batch`), the few operations whose spelling differs
between the two (``where``, ``any``, ``not``), where the noise comes from,
how events and logs are kept, and the robot's filter. Nothing here decides
what the system does; it only says how one run holds its numbers.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from lfteach._engine import control, monitors, pursuit, robot
from lfteach._engine import floats as kernels
from lfteach.result import Event

_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
_Z9 = (0.0,) * 9
_H_GPS = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
#: The error transition of a position re-seed: the position error is the fix's own, the heading's is kept.
_RESEED = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


class PoseEKF:
    """Design (a) of erratum 2: the 3-state EKF, encoders as the prediction's input, in floats.

    Holds ``x`` (3 floats) and ``P`` (9 floats, row-major) and, for the
    cross-covariance bookkeeping of :mod:`lfteach.crosscov`, this step's error
    transition ``M`` and ``N`` (``N`` None when nothing of the robot ahead was fused).
    """

    __slots__ = ("M", "N", "P", "Q0", "b", "r", "track", "var", "w", "x")

    def __init__(self, x0, P0, Q0, wheel_radius, wheel_base, encoder_var, track=True):
        self.track = track
        self.x = tuple(float(v) for v in x0)
        self.P = tuple(float(v) for v in np.asarray(P0, dtype=float).ravel())
        self.Q0 = tuple(float(v) for v in np.asarray(Q0, dtype=float)[:3, :3].ravel())
        self.r, self.b, self.var = wheel_radius, wheel_base, encoder_var
        self.w = (0.0, 0.0)
        self.M = _I9
        self.N = None

    def predict(self, wheels, dt, var_scale):
        omega_l, omega_r = wheels.tolist()
        self.w = (omega_l, omega_r)
        if self.track:
            vdt = self.r * (omega_l + omega_r) / 2.0 * dt
            th = self.x[2]
            self.M = (1.0, 0.0, -vdt * math.sin(th), 0.0, 1.0, vdt * math.cos(th), 0.0, 0.0, 1.0)
            self.N = None
        self.x, self.P = kernels.encoder_predict(
            self.x, self.P, omega_l, omega_r, dt, self.r, self.b, self.var * var_scale, self.Q0
        )

    def gps(self, z, fuse, R, gate, gate1):
        u = kernels.gps_update(self.x, self.P, z.tolist(), R, gate=gate, gate1=gate1)
        if u.accepted:
            self.x, self.P = u.x, u.P
            if self.track:
                self.M = kernels.mm3(kernels.error_transition(u.K, _H_GPS), self.M)
        return u.nis, u.accepted

    def camera(self, z, lead_xy, R, lead_P_xy, gate, fuse):
        u = kernels.camera_update(self.x, self.P, z.tolist(), lead_xy, R, predecessor_P=lead_P_xy, gate=gate)
        if u.accepted:
            self.x, self.P = u.x, u.P
        return u.nis, u.accepted

    def camera_consider(self, z, lead_xy, R, lead_P, C, gate, fuse):
        """The consider update with the limited cross-covariance: nis, accepted, A, K J, C'."""
        C = kernels.cross_limit(C, self.P, lead_P)
        c = kernels.camera_consider_update(self.x, self.P, z.tolist(), lead_xy, R, lead_P, C, gate=gate)
        u = c.update
        if not u.accepted:
            return u.nis, False, None, None, None
        self.x, self.P = u.x, u.P
        self.M = kernels.mm3(c.A, self.M)
        self.N = tuple(-v for v in c.KJ)
        return u.nis, True, c.A, c.KJ, c.C

    def cross_predict(self, cross, relay):
        return kernels.cross_predict(self.M, cross, relay)

    @staticmethod
    def cross_update(A, KJ, T, predecessor_cross, predecessor_last):
        return kernels.cross_update(A, KJ, T, predecessor_cross, predecessor_last)

    def reseed(self, where, xy, var, heading_var=None, forget=False):
        P = list(self.P)
        for i in (0, 1):
            for j in range(3):
                P[3 * i + j] = P[3 * j + i] = 0.0
        P[0] = P[4] = var
        if heading_var is not None:
            P[8] = heading_var
        self.x, self.P = (float(xy[0]), float(xy[1]), self.x[2]), tuple(P)
        self.M = kernels.mm3(_RESEED, self.M)
        if forget:
            self.N = None

    def zero_cross(self):
        return _Z9

    def pose(self):
        return self.x

    def cov(self):
        return self.P

    def P_xy(self):
        P = self.P
        return (P[0], P[1], P[4])

    def heading_var(self):
        return self.P[8]

    def velocity(self):
        wl, wr = self.w
        return self.r * (wl + wr) / 2.0, self.r * (wr - wl) / self.b


class Single:
    """One run: values are Python floats and bools, noise comes from the robot's Generators."""

    single = True
    pose_filter = PoseEKF
    nan = math.nan
    cos, sin, hypot, atan2, isfinite = math.cos, math.sin, math.hypot, math.atan2, math.isfinite
    maximum, minimum = staticmethod(max), staticmethod(min)
    #: ``progress`` is called every this many steps.
    progress_every = 100

    # ---- the textbook's sensors, monitors and controllers (lfteach._engine.textbook), on floats
    wrap_angle = staticmethod(kernels.wrap_angle)
    read_encoders = staticmethod(robot.read_encoders)
    encoder_reading_valid = staticmethod(robot.encoder_reading_valid)
    read_gps = staticmethod(robot.read_gps)
    gps_fix_valid = staticmethod(robot.gps_fix_valid)
    gps_fix_to_fuse = staticmethod(robot.gps_fix_to_fuse)
    read_camera = staticmethod(robot.read_camera)
    camera_reading_valid = staticmethod(robot.camera_reading_valid)
    hold_step = staticmethod(monitors.hold_step)
    gps_monitor_step = staticmethod(monitors.gps_monitor_step)
    link_monitor_step = staticmethod(monitors.link_monitor_step)
    lowpass_pose_step = staticmethod(control.lowpass_pose_step)
    pure_pursuit_step = staticmethod(pursuit.pure_pursuit_step)
    distance_keeping_step = staticmethod(control.distance_keeping_step)
    safe_speed = staticmethod(control.safe_speed)
    saturate_wheel_speeds = staticmethod(pursuit.saturate_wheel_speeds)
    body_to_wheel = staticmethod(robot.body_to_wheel)

    def __init__(self):
        self.events: list[Event] = []
        self.log: dict[str, list] = {}

    # ---- the operations whose spelling differs between one run and a batch
    @staticmethod
    def where(mask, a, b):
        return a if mask else b

    @staticmethod
    def any(mask) -> bool:
        return bool(mask)

    @staticmethod
    def no(mask) -> bool:
        return not mask

    @staticmethod
    def fill(value, dtype=float):
        return value

    @staticmethod
    def stamp(lost, t):
        """The stamp of a message through the link: None when it was lost."""
        return None if lost else t

    @staticmethod
    def position(pose):
        """The ``(x, y)`` of a pose, for a sensor reader."""
        return pose[:2]

    @staticmethod
    def position_rows(pose):
        """The ``(x, y)`` of a pose, for the filter."""
        return pose[0], pose[1]

    @staticmethod
    def split(pose):
        """The entries of a pose (or a reading), one value each."""
        return pose

    @staticmethod
    def where_message(mask, new, old):
        return new if mask else old

    @staticmethod
    def where_rows(mask, new, old):
        return new if mask else old

    @staticmethod
    def drive(truth, v, w, dt):
        return robot.unicycle_step_floats(truth, v, w, dt)

    @staticmethod
    def pair(a, b):
        return (float(a), float(b))

    @staticmethod
    def command(v, w):
        return float(v), float(w)

    @staticmethod
    def steps(values):
        return values.tolist() if isinstance(values, np.ndarray) else values

    # ---- the state of a run
    @staticmethod
    def gather(per_run):
        """One run's draws, as drawn."""
        return per_run[0]

    @staticmethod
    def gather_steps(per_run, scripted):
        """A per-step mask of one run (its random part or the scripted one), as a list of bools."""
        return (per_run[0] | scripted).tolist()

    @staticmethod
    def poses(a):
        return tuple(a.tolist())

    @staticmethod
    def no_transition(ekf):
        """What a follower holds for a robot ahead before it has heard of its error transition."""
        return None

    def start_log(self, n_steps, n_robots):
        self.log = collections.defaultdict(list)

    # ---- noise, events, logs
    @staticmethod
    def draws(robot, stream, k, slot=None):
        """What a sensor reader takes as its source of noise: the robot's Generator of that stream.

        ``slot`` numbers the readings of one stream in a step (the camera's sightings of the
        other robots); one run draws them in that order from the same Generator.
        """
        return {"rng": robot.rngs[stream]}

    def record(self, k, t, robot, code, mask, value=None):
        """Keep the event ``code`` of ``robot`` if ``mask`` holds (its text: ``describe(code, value)``)."""
        if mask:
            kind, detail = self.describe(code, value)
            self.events.append(Event(float(t), robot.name, kind, detail))

    def write(self, k, robot, names, values):
        """Log this step's ``values`` of one robot (robot by robot, in order), named ``names``."""
        self.log[names].append(values)
