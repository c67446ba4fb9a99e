"""The whole system in one run: a leader and its followers, each with its own EKF.

This module is the time loop that puts every earlier lesson together (§VI-VIII
of the paper). :func:`simulate` takes a :class:`lfteach.scenario.Scenario` and a
seed and returns a :class:`lfteach.result.SimResult`.

What happens in one step ``k`` (time ``t_k = k dt``), robot by robot, leader first:

1. **Sensors sample the truth.** The encoders read the wheel speeds the robot
   really drove during the last step; the GPS reads the true position (NaN in an
   outage); a follower's camera reads the true range and bearing to its
   predecessor. The truth itself is only ever moved by Eq. (2) from the true
   wheel speeds, never rebuilt from an estimate.
2. **Validity checks** (§VII.3). An encoder reading that is NaN or above the
   wheel-speed limit is rejected and the last valid reading is held for a short
   time (then an ``encoder_fault`` event, and the held reading is trusted much
   less). A GPS fix that is not finite, absurd or off the map, or a camera
   reading too close, too far or outside the field of view, is rejected and
   counted (``measurement_rejected``).
3. **Estimation.** Each robot runs its own EKF on its own measurements:

   * predict with the encoders. The default design (``encoder_design =
     "input"``, erratum 2 design a) uses the measured wheel speeds as the input
     of Eq. (2) and lets their noise into P through ``V M V^T``: the state stays
     the paper's ``[x, y, theta]``, so every Jacobian of the course applies
     unchanged, and it runs on the plain-float kernels of :mod:`lfteach.kernels`.
     ``"measurement"`` (design b) estimates ``[x, y, theta, v, omega]`` and fuses
     the encoders as a measurement with the generic :mod:`lfteach.ekf`;
   * the leader fuses GPS through a chi-square gate. The GPS monitor of §VII
     declares an outage persistent after ``gps_outage_timeout`` without a fix;
     during any outage only the encoders move the estimate, and the first valid
     fix ends the outage and pulls the drift back. After
     ``reseed_after_rejections`` gated fixes in a row (a filter too sure of a
     drifted estimate) the position is re-seeded from the fix;
   * a follower fuses its camera reading of the predecessor, but only against a
     *fresh* broadcast (received this step): the predecessor's estimated
     position with its uncertainty (erratum 6). By default
     (``cross_covariance = "tracked"``) the follower also keeps the
     cross-covariance of its error with the errors of the robots ahead and
     fuses with a consider update (:mod:`lfteach.crosscov`), so an error it
     shares with its predecessor is not counted again at every step;
     ``"ignored"`` folds the predecessor's covariance into the camera noise
     and nothing more. A late or missing message means no camera update that
     step, so a stale position is never fused as if it were exact. After
     ``reseed_after_rejections`` camera readings gated in a row (a follower
     sure of a wrong position, with no GPS to re-seed from) the position is
     re-seeded from the camera reading (event ``camera_reseeded``).
4. **Low-pass filter** (Eq. 22) on each estimate: what the controllers see
   when ``controller_input = "filtered"``.
5. **Broadcast.** Each robot sends ``(t, pose, v, omega, P)`` to the robot
   behind it (with ``"tracked"`` also how its error moved this step, and what
   it received of the robots ahead: :class:`Message`). The link drops a
   message at random (``comm_drop_probability``) and drops all of them during
   a scripted ``comm_loss``. The link monitor of
   §VIII switches the follower to dead-reckoning mode after ``comm_timeout``
   without a message, and back on the next one.
6. **Control.** The leader follows its path with pure pursuit (erratum 3:
   the differential-drive curvature law). A follower steers toward its
   predecessor, ``omega = heading_gain * bearing``, and sets its speed with the
   PID distance keeper of Eq. (25) (sign of erratum 7), with the predecessor's
   broadcast speed as feedforward. Both use estimates only: the follower's own
   pose and the predecessor's last broadcast pose, carried forward to now with
   the broadcast velocity (a constant-turn arc) when it is late. In dead
   reckoning that carried-forward pose, driven by the last valid velocity, is
   all the follower has (§VIII). Wheel speeds are saturated keeping the
   curvature, and the truth moves with them.

Random numbers: the seed makes one ``numpy.random.Generator``; each robot's
sensors, outages and link get their own child stream (``Generator.spawn``), so
the same seed gives bit-identical arrays, and changing one robot's sensor does
not shift the noise of the others.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from lfteach import kernels
from lfteach.angles import wrap_angle
from lfteach.crosscov import limit_cross, predict_cross, update_cross
from lfteach.ekf import SingularInnovationError, chi2_gate_threshold, consider_update
from lfteach.ekf import predict as ekf_predict
from lfteach.ekf import update as ekf_update
from lfteach.kinematics import body_to_wheel, unicycle_cv_jacobian, unicycle_cv_step, unicycle_step_floats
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
from lfteach.pid import distance_keeping_config, distance_keeping_step, pid_init
from lfteach.pure_pursuit import pure_pursuit_step, saturate_wheel_speeds
from lfteach.result import (
    GPS_NONE,
    GPS_OK,
    GPS_OUTAGE,
    GPS_PERSISTENT,
    LINK_DEAD_RECKONING,
    LINK_NONE,
    LINK_OK,
    Event,
    SimResult,
)
from lfteach.scenario import Scenario, load_scenario
from lfteach.sensors import (
    camera_effective_noise,
    camera_jacobian,
    camera_jacobian_leader,
    camera_model,
    camera_reading_valid,
    camera_residual,
    encoder_jacobian,
    encoder_model,
    encoder_reading_valid,
    gps_fix_valid,
    gps_jacobian,
    gps_model,
    read_camera,
    read_encoders,
    read_gps,
)

__all__ = [
    "CAMERA_RESEED_HEADING_STD", "ENCODER_FAULT_INFLATION", "ENCODER_HOLD_TIME", "STREAMS", "Message",
    "robot_streams", "simulate",
]

#: How long (s) an invalid encoder reading is bridged by the last valid one (§VII.3).
ENCODER_HOLD_TIME = 0.5
#: Factor on the encoder variance once the hold time has run out: the held
#: reading still drives the prediction, but P grows fast enough to say so. With
#: the default 0.05 rad/s encoder noise, 1000 makes it ~1.6 rad/s per wheel: about
#: what the commanded wheel speeds change by between a straight and a bend of the
#: path, which a held reading cannot see. (100 was overconfident: after 4.8 s of
#: invalid readings through a turn the leader was 1.2 m and 1.1 rad off with
#: sigmas of 0.1 m and 0.08 rad, and its GPS fixes were gated for 20 s; found by
#: the long fuzzing run.)
ENCODER_FAULT_INFLATION = 1000.0

#: Heading uncertainty (rad) a camera re-seed leaves at least: the lock-out says the
#: heading may be as wrong as the position, and one reading cannot tell it.
CAMERA_RESEED_HEADING_STD = 0.3

_GPS_CODES = {"ok": GPS_OK, "outage": GPS_OUTAGE, "persistent": GPS_PERSISTENT}
#: The random streams of each robot, in the order they are spawned (:func:`robot_streams`).
STREAMS = ("init", "encoders", "gps", "gps_outages", "camera", "link")


@dataclass(frozen=True, slots=True)
class Message:
    """What a robot broadcasts to the robot behind it each step (§VIII).

    Attributes
    ----------
    t : float
        Time stamp, s.
    pose : tuple of 3 float
        Estimated ``[x, y, theta]`` (m, m, rad), the raw EKF estimate (what
        the camera update of the robot behind uses).
    filtered : tuple of 3 float
        The low-pass filtered estimate (what its controller compares with its
        own filtered pose, so both sides carry the same filter lag).
    v, omega : float
        Estimated speed (m/s) and turn rate (rad/s).
    P_xy : tuple of 3 float
        ``(P_xx, P_xy, P_yy)`` of the estimate's position covariance, m^2.
    P : tuple of 9 floats (design a) or ndarray, shape (5, 5) (design b), optional
        The whole covariance of the estimate (what a follower's consider update needs).
    M, N : the same kind as P, optional
        How the sender's error moved this step, ``e' = M e + N e_ahead' + noise``
        (:mod:`lfteach.crosscov`); N is None when it fused nothing of the robot ahead.
    relay : tuple, optional
        The ``(M, N)`` pairs the sender received this step for every robot ahead of
        it, leader first (None where it received nothing).
    cross : tuple of ndarray, optional
        The sender's cross-covariances ``E[e_sender e_j^T]`` with every robot ahead.
    """

    t: float
    pose: tuple
    filtered: tuple
    v: float
    omega: float
    P_xy: tuple
    P: tuple | np.ndarray | None = None
    M: tuple | np.ndarray | None = None
    N: tuple | np.ndarray | None = None
    relay: tuple = ()
    cross: tuple = ()

    def position_at(self, t: float, filtered: bool = False) -> tuple[float, float]:
        """The broadcast position (raw or filtered) carried forward to ``t`` on a constant-turn arc."""
        age = t - self.t
        x, y, th = self.filtered if filtered else self.pose
        if age <= 0.0:
            return x, y
        w = self.omega
        if abs(w * age) < 1e-9:
            return x + self.v * age * math.cos(th), y + self.v * age * math.sin(th)
        r = self.v / w
        th1 = th + w * age
        return x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th))


# --------------------------------------------------------------------- estimators
_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
_H_GPS = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
_Z9 = (0.0,) * 9


class _PoseEKF:
    """Design (a): 3-state EKF, encoders as the prediction's input, plain-float kernels."""

    __slots__ = ("F", "M", "N", "P", "Q0", "b", "r", "track", "var", "w", "x")

    def __init__(self, x0, P0, Q0, wheel_radius, wheel_base, encoder_var, track=True):
        self.track = track  # keep F, M, N for the cross-covariance bookkeeping
        self.x = tuple(float(v) for v in x0)
        self.P = tuple(float(v) for v in np.asarray(P0, dtype=float).ravel())
        self.Q0 = tuple(float(v) for v in np.asarray(Q0, dtype=float)[:3, :3].ravel())
        self.r, self.b, self.var = wheel_radius, wheel_base, encoder_var
        self.w = (0.0, 0.0)
        # this step's Jacobian F and error transition M, N (row-major 3x3 tuples; lfteach.crosscov)
        self.F = self.M = _I9
        self.N = None

    def predict(self, omega_l, omega_r, dt, var_scale=1.0):
        self.w = (omega_l, omega_r)
        if self.track:
            vdt = self.r * (omega_l + omega_r) / 2.0 * dt
            th = self.x[2]
            self.F = self.M = (1.0, 0.0, -vdt * math.sin(th), 0.0, 1.0, vdt * math.cos(th), 0.0, 0.0, 1.0)
            self.N = None
        self.x, self.P = kernels.encoder_predict(
            self.x, self.P, omega_l, omega_r, dt, self.r, self.b, self.var * var_scale, self.Q0
        )

    def gps(self, z, R, gate, gate1):
        u = kernels.gps_update(self.x, self.P, z, R, gate=gate, gate1=gate1)
        if u.accepted:
            self.x, self.P = u.x, u.P
            if self.track:
                self.M = kernels.mm3(kernels.error_transition(u.K, _H_GPS), self.M)
        return u.nis, u.accepted

    def camera(self, z, leader_xy, R, leader_P, gate):
        u = kernels.camera_update(self.x, self.P, z, leader_xy, R, leader_P=leader_P, gate=gate)
        if u.accepted:
            self.x, self.P = u.x, u.P
        return u.nis, u.accepted

    def camera_consider(self, z, leader_xy, R, leader_P, C, gate):
        """The consider update (:func:`kernels.camera_consider_update`): nis, accepted, A, K J, C."""
        c = kernels.camera_consider_update(self.x, self.P, z, leader_xy, R, leader_P, C, gate=gate)
        u = c.update
        if not u.accepted:
            return u.nis, False, None, None, None
        self.x, self.P = u.x, u.P
        self.M = kernels.mm3(c.A, self.M)
        self.N = tuple(-v for v in c.KJ)
        return u.nis, True, c.A, c.KJ, c.C

    def reseed(self, z, var, heading_var=None):
        P = list(self.P)
        for i in (0, 1):
            for j in range(3):
                P[3 * i + j] = P[3 * j + i] = 0.0
        P[0] = P[4] = var
        if heading_var is not None:
            P[8] = heading_var
        self.x, self.P = (z[0], z[1], self.x[2]), tuple(P)
        # the position error is now the fix's own, independent of the past
        self.M = kernels.mm3((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), self.M)

    def pose(self):
        return self.x

    def cov(self):
        return self.P

    def velocity(self):
        wl, wr = self.w
        return self.r * (wl + wr) / 2.0, self.r * (wr - wl) / self.b


def _update(*args, **kwargs):
    """:func:`lfteach.ekf.update`, or None when its ``S`` is numerically singular.

    With extreme but valid tuning (a turn-rate variance of 50^2 seen through a
    wheel Jacobian of ``b / 2r = 3000``, against an encoder variance of 2.5e-7)
    ``H P H^T`` dwarfs ``R`` and ``S`` cannot be inverted in floating point;
    the reading is skipped (predict only) rather than ending the run.
    """
    try:
        return ekf_update(*args, **kwargs)
    except SingularInnovationError:
        return None


class _AugmentedEKF:
    """Design (b): ``[x, y, theta, v, omega]``, encoders as a measurement, generic numpy EKF."""

    __slots__ = ("F", "M", "N", "P", "Q", "R_enc", "b", "r", "var", "x")

    def __init__(self, x0, P0, Q, wheel_radius, wheel_base, encoder_var):
        self.x = np.array([*x0, 0.0, 0.0], dtype=float)
        self.P = np.asarray(P0, dtype=float).copy()
        self.Q = np.asarray(Q, dtype=float)
        self.r, self.b, self.var = wheel_radius, wheel_base, encoder_var
        self.R_enc = np.eye(2) * encoder_var
        self.F = self.M = np.eye(5)
        self.N = None

    def predict(self, omega_l, omega_r, dt, var_scale=1.0):
        # The readings are the wheel speeds of the step just driven: fuse them into
        # [v, omega] first, then move the pose with them (fusing after the motion
        # would use them one step late).
        u = _update(
            self.x,
            self.P,
            np.array([omega_l, omega_r]),
            encoder_model,
            encoder_jacobian,
            self.R_enc * var_scale,
            args=(self.r, self.b),
        )
        A = np.eye(5)
        if u is not None and u.accepted:
            self.x, self.P = u.x, u.P
            A = A - u.K @ encoder_jacobian(self.x, self.r, self.b)
        self.F = unicycle_cv_jacobian(self.x, dt)
        self.M, self.N = self.F @ A, None
        self.x, self.P = ekf_predict(
            self.x, self.P, unicycle_cv_step, unicycle_cv_jacobian, self.Q, args=(dt,)
        )

    def gps(self, z, R, gate, gate1):
        Rm = np.array([[R[0], R[1]], [R[1], R[2]]])
        u = _update(self.x, self.P, np.asarray(z, dtype=float), gps_model, gps_jacobian, Rm)
        if u is None:
            return math.nan, False
        ok = bool(u.accepted) and u.dof > 0 and u.nis <= (gate if u.dof == 2 else gate1)
        if ok:
            self.x, self.P = u.x, u.P
            self.M = (np.eye(5) - u.K @ gps_jacobian(self.x)) @ self.M
        return (float(u.nis) if u.dof else math.nan), ok

    def camera(self, z, leader_xy, R, leader_P, gate):
        lxy = np.asarray(leader_xy, dtype=float)
        if math.hypot(lxy[0] - self.x[0], lxy[1] - self.x[1]) < 1e-9:
            return math.nan, False
        # erratum 6: the predecessor's position covariance joins the camera noise
        Pl = np.array([[leader_P[0], leader_P[1]], [leader_P[1], leader_P[2]]])
        Rm = camera_effective_noise(self.x, lxy, np.diag(R), Pl)
        u = _update(
            self.x,
            self.P,
            np.asarray(z, dtype=float),
            camera_model,
            camera_jacobian,
            Rm,
            args=(lxy,),
            residual=camera_residual,
        )
        if u is None:
            return math.nan, False
        ok = bool(u.accepted) and u.dof == 2 and u.nis <= gate
        if ok:
            self.x, self.P = u.x, u.P
        return (float(u.nis) if u.dof else math.nan), ok

    def camera_consider(self, z, leader_xy, R, leader_P, C, gate):
        lxy = np.asarray(leader_xy, dtype=float)
        if math.hypot(lxy[0] - self.x[0], lxy[1] - self.x[1]) < 1e-9:
            return math.nan, False, None, None, None
        n = self.x.size

        def J(x, lead):
            out = np.zeros((2, n))
            out[:, :2] = camera_jacobian_leader(x, lead)
            return out

        try:
            c = consider_update(self.x, self.P, C, np.asarray(z, dtype=float), camera_model, camera_jacobian,
                                J, np.diag(R), leader_P, args=(lxy,), residual=camera_residual)
        except SingularInnovationError:  # as _update
            return math.nan, False, None, None, None
        u = c.update
        if not (bool(u.accepted) and u.dof == 2 and u.nis <= gate):
            return (float(u.nis) if u.dof else math.nan), False, None, None, None
        KJ = u.K @ J(self.x, lxy)
        self.x, self.P = u.x, u.P
        self.M, self.N = c.A @ self.M, -KJ
        return float(u.nis), True, c.A, KJ, c.C

    def reseed(self, z, var, heading_var=None):
        self.M = np.diag([0.0, 0.0, 1.0, 1.0, 1.0]) @ self.M
        self.x = self.x.copy()
        self.x[:2] = z
        self.P = self.P.copy()
        self.P[:2, :] = 0.0
        self.P[:, :2] = 0.0
        self.P[0, 0] = self.P[1, 1] = var
        if heading_var is not None:
            self.P[2, :] = self.P[:, 2] = 0.0
            self.P[2, 2] = heading_var

    def pose(self):
        return (float(self.x[0]), float(self.x[1]), float(self.x[2]))

    def cov(self):
        return tuple(float(v) for v in self.P[:3, :3].ravel())

    def velocity(self):
        return float(self.x[3]), float(self.x[4])


# --------------------------------------------------------------------- one robot
@dataclass(slots=True)
class _Robot:
    name: str
    index: int
    has_gps: bool
    ekf: object
    truth: tuple
    filtered: tuple
    rng: dict
    gps_off: list  # (N,) bool per step: no GPS fix (scripted or random outage)
    link_off: list  # (N,) bool per step: no message (scripted loss or random drop)
    camera_off: list  # (N,) bool per step: scripted camera loss
    wheels: tuple = (0.0, 0.0)  # true wheel speeds being driven
    enc_hold: object = None
    enc_fault: bool = False
    gps_mon: object = None
    gps_was_ok: bool = True
    rejections: int = 0
    camera_rejections: int = 0
    link_mon: object = None
    last_msg: Message | None = None
    cross: list = field(default_factory=list)  # E[e_self e_j^T] for every robot j ahead (crosscov)
    relay: tuple = ()  # the (M, N) pairs of the robots ahead received this step
    pid: object = None
    progress: float = 0.0
    message: Message | None = None  # this step's broadcast


def robot_streams(seed: int, spawn_key: tuple[int, ...], n_robots: int) -> list[dict]:
    """The random streams of one run: per robot a dict of Generators named as in ``STREAMS``.

    ``numpy.random.default_rng(SeedSequence(seed, spawn_key=spawn_key))`` spawns
    one generator per robot, and each of those one per stream, so each robot's
    sensors, outages and link draw from their own stream. Not validated:
    :func:`simulate` and :func:`lfteach.montecarlo.run` check the seed first.

    Examples
    --------
    >>> streams = robot_streams(0, (), 3)
    >>> len(streams), sorted(streams[0]) == sorted(STREAMS)
    (3, True)
    """
    root = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=spawn_key))
    return [dict(zip(STREAMS, g.spawn(len(STREAMS)), strict=True)) for g in root.spawn(n_robots)]


def _initial_poses(scenario: Scenario) -> list[tuple[float, float, float]]:
    """Leader at the start of its path; follower k a distance k d behind it, same heading."""
    path = scenario.path
    x0, y0 = (float(v) for v in path.point_at(0.0))
    th = float(wrap_angle(path.heading_at(0.0)))
    d = scenario.followers.desired_distance
    return [
        (x0 - k * d * math.cos(th), y0 - k * d * math.sin(th), th)
        for k in range(scenario.followers.count + 1)
    ]


def _gate(probability: float, dof: int) -> float:
    """The chi-square gate of a scenario's ``gate_probability``: ``inf`` for 1, never 0.

    A tiny probability (1e-300 is valid) has a threshold that underflows to 0,
    which the kernels refuse; the smallest positive float gates the same way.
    """
    if probability >= 1.0:
        return math.inf
    return max(chi2_gate_threshold(probability, dof), math.ulp(0.0))


def _check_seed(seed) -> tuple[int, tuple[int, ...]]:
    """``(entropy, spawn_key)`` of a seed: a non-negative int, or a SeedSequence made from one."""
    if isinstance(seed, np.random.SeedSequence):
        entropy, key = seed.entropy, tuple(seed.spawn_key)
        if (isinstance(entropy, bool) or not isinstance(entropy, int | np.integer)
                or not 0 <= entropy < 2**63 or seed.pool_size != np.random.SeedSequence().pool_size):
            raise ValueError(
                "seed must be a non-negative integer or a SeedSequence made from one "
                f"(SeedSequence(seed) or its spawn), got entropy {entropy!r}"
            )
        return int(entropy), tuple(int(k) for k in key)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed), ()


def simulate(
    scenario: Scenario | None = None,
    seed: int | np.random.SeedSequence | None = None,
    *,
    progress: Callable[[int], object] | None = None,
) -> SimResult:
    """Run the leader and its followers through a scenario.

    Implements the full system of §VI-VIII of the paper: Eq. (2) for the truth,
    Eqs. (3)-(13) per robot (encoders as in erratum 2), the camera update of
    Eqs. (14)-(21) with erratum 6, Eq. (22) on the estimates, Eq. (25) for
    distance keeping, Eq. (26) as the differential-drive pure pursuit, and the
    outage handling of §VII-VIII.

    Parameters
    ----------
    scenario : Scenario, optional
        From :func:`lfteach.load_scenario`; default: the embedded default scenario.
    seed : int or numpy.random.SeedSequence, optional
        Seed of every random draw, >= 0. Default: ``scenario.simulation.seed``.
        A ``SeedSequence`` made from an int seed, such as run ``i`` of a Monte
        Carlo batch, ``SeedSequence(seed).spawn(n_runs)[i]``
        (:func:`lfteach.montecarlo.run`), is used through its entropy and
        spawn key only (as ``SeedSequence(entropy, spawn_key=key)``), and the
        result records both (``SimResult.seed``, ``SimResult.spawn_key``). An
        int seed is the same as ``SeedSequence(seed)``.
    progress : callable, optional
        Called now and then with the number of steps done since the last call
        (``tqdm``'s ``update`` fits).

    Returns
    -------
    SimResult
        Time-first arrays for every robot, the event list and the scenario.

    Raises
    ------
    ValueError
        If ``seed`` is not a non-negative integer or ``scenario`` is not a Scenario.

    Examples
    --------
    >>> from lfteach import load_scenario, simulate
    >>> sc = load_scenario().with_values({"simulation": {"duration": 20.0}, "faults": []})
    >>> result = simulate(sc, seed=1)
    >>> result.truth.shape          # 201 steps, 3 robots, [x, y, theta]
    (201, 3, 3)
    >>> bool((result.position_error()[:, 0] < 1.5).all())
    True
    >>> run_3 = simulate(sc, seed=np.random.SeedSequence(1).spawn(10)[3])   # run 3 of a batch
    >>> run_3.seed, run_3.spawn_key
    (1, (3,))
    """
    if scenario is None:
        scenario = load_scenario()
    if not isinstance(scenario, Scenario):
        raise ValueError(
            f"scenario must be a lfteach Scenario (see load_scenario), got {type(scenario).__name__}"
        )
    seed, key = (scenario.simulation.seed, ()) if seed is None else _check_seed(seed)
    return _Run(scenario, seed, key).run(progress)


class _Run:
    """The state of one run; :meth:`run` is the time loop."""

    def __init__(self, sc: Scenario, seed: int, spawn_key: tuple[int, ...] = ()):
        self.sc, self.seed, self.spawn_key = sc, seed, spawn_key
        sim, rob, sen, est, fol = sc.simulation, sc.robot, sc.sensors, sc.estimator, sc.followers
        self.dt, self.N = sim.dt, sim.n_steps + 1
        self.names = sc.robot_names
        self.events: list[Event] = []
        enc_var = sen.encoder_noise_std**2
        self.gate2, self.gate1 = (_gate(est.gate_probability, dof) for dof in (2, 1))
        self.R_gps = (sen.gps_noise_std**2, 0.0, sen.gps_noise_std**2)
        self.R_cam = (sen.camera_range_std**2, sen.camera_bearing_std**2)
        pid_cfg = replace(distance_keeping_config(fol.max_speed), kp=fol.kp, ki=fol.ki, kd=fol.kd)
        self.pid_cfg = pid_cfg
        p_std = (est.initial_position_std, est.initial_position_std, est.initial_heading_std)
        # scripted faults as per-step masks
        ts = np.arange(self.N) * self.dt
        self.t = ts
        scripted = {}
        for f in sc.faults:
            if f.start > ts[-1] + 1e-9:  # after the end of this run: nothing happens
                continue
            m = scripted.setdefault((f.kind, f.robot), np.zeros(self.N, dtype=bool))
            m |= f.active(ts)
            what = f"{f.kind} scripted from {f.start:g} s to {f.end:g} s"
            self._event(f.start, f.robot, "fault_start", what)
            if f.end <= ts[-1] + 1e-9:
                self._event(f.end, f.robot, "fault_end", what)
        none = np.zeros(self.N, dtype=bool)
        streams = robot_streams(seed, spawn_key, len(self.names))
        self.robots: list[_Robot] = []
        for i, (name, pose) in enumerate(zip(self.names, _initial_poses(sc), strict=True)):
            rngs = streams[i]
            x0 = tuple(
                p + s * n for p, s, n in zip(pose, p_std, rngs["init"].standard_normal(3), strict=True)
            )
            x0 = (x0[0], x0[1], float(wrap_angle(x0[2])))
            has_gps = i == 0 or fol.gps
            if est.encoder_design == "input":
                P0 = np.diag(np.square(p_std))
                Q0 = np.diag([est.process_position_std**2] * 2 + [est.process_heading_std**2])
                ekf = _PoseEKF(x0, P0, Q0, rob.wheel_radius, rob.wheel_base, enc_var,
                               track=est.cross_covariance == "tracked")
            else:
                P0 = np.diag([*np.square(p_std), 0.1**2, 0.1**2])
                Q = np.diag(
                    [est.process_position_std**2] * 2
                    + [est.process_heading_std**2, est.process_speed_std**2, est.process_yaw_rate_std**2]
                )
                ekf = _AugmentedEKF(x0, P0, Q, rob.wheel_radius, rob.wheel_base, enc_var)
            gps_mask = none
            if has_gps and sen.gps_outage_probability > 0:
                gps_mask = outage_mask_bursty(
                    self.N,
                    self.dt,
                    sen.gps_outage_probability,
                    sen.gps_outage_mean_duration,
                    rngs["gps_outages"],
                )
            drop = none
            if i > 0 and sen.comm_drop_probability > 0:
                drop = outage_mask_independent(self.N, sen.comm_drop_probability, rngs["link"])
            r = _Robot(
                name=name,
                index=i,
                has_gps=has_gps,
                ekf=ekf,
                truth=pose,
                filtered=x0,
                rng=rngs,
                gps_off=(gps_mask | scripted.get(("gps_outage", name), none)).tolist(),
                link_off=(drop | scripted.get(("comm_loss", name), none)).tolist(),
                camera_off=scripted.get(("camera_loss", name), none).tolist(),
            )
            r.enc_hold = hold_init((0.0, 0.0))
            r.gps_mon = gps_monitor_init(0.0) if has_gps else None
            r.link_mon = link_monitor_init(0.0) if i > 0 else None
            r.pid = pid_init(pid_cfg) if i > 0 else None
            r.cross = [_Z9 if est.encoder_design == "input" else np.zeros((5, 5)) for _ in range(i)]
            r.relay = (None,) * i
            self.robots.append(r)
        self.tracked = est.cross_covariance == "tracked"
        self.log = {
            key: []
            for key in (
                "truth",
                "estimate",
                "filtered",
                "cov",
                "gps",
                "enc",
                "cam",
                "gps_mode",
                "link_mode",
                "cmd",
                "gps_nis",
                "cam_nis",
            )
        }

    # ------------------------------------------------------------------ helpers
    def _message(self, r: _Robot, t: float, pose, v, w, P) -> Message:
        """This step's broadcast: the estimate, and what the robot behind needs for its bookkeeping."""
        if not self.tracked:
            return Message(t, pose, r.filtered, v, w, (P[0], P[1], P[4]))
        return Message(t, pose, r.filtered, v, w, (P[0], P[1], P[4]), r.ekf.P, r.ekf.M, r.ekf.N, r.relay,
                       tuple(r.cross))

    def _event(self, t, robot, kind, detail=""):
        self.events.append(Event(float(t), robot, kind, detail))

    # ------------------------------------------------------------------ sensing + estimation
    def _estimate(self, r: _Robot, k: int, t: float, prev: _Robot | None):
        sc, dt = self.sc, self.dt
        rob, sen = sc.robot, sc.sensors
        # encoders: the wheel speeds driven during the last step
        z_enc = read_encoders(
            r.wheels, r.rng["encoders"], noise_std=sen.encoder_noise_std, max_wheel_speed=rob.max_wheel_speed
        )
        valid = encoder_reading_valid(z_enc, rob.max_wheel_speed)
        if not valid:
            self._event(t, r.name, "measurement_rejected", "encoders: reading not finite or above the limit")
        r.enc_hold, held = hold_step(r.enc_hold, z_enc, valid, dt, ENCODER_HOLD_TIME)
        if held.fault and not r.enc_fault:
            self._event(t, r.name, "encoder_fault", f"no valid encoder reading for {ENCODER_HOLD_TIME:g} s")
        r.enc_fault = bool(held.fault)
        wl, wr = held.value.tolist()
        r.ekf.predict(wl, wr, dt, ENCODER_FAULT_INFLATION if r.enc_fault else 1.0)

        gps_nis = math.nan
        z_gps = (math.nan, math.nan)
        gps_mode = GPS_NONE
        if r.has_gps:
            out = r.gps_off[k]
            zg = read_gps(
                r.truth,
                r.rng["gps"],
                noise_std=sen.gps_noise_std,
                map_size=sc.simulation.map_size,
                available=not out,
            )
            z_gps = zg.tolist()
            fix_ok = not out and gps_fix_valid(z_gps, sc.simulation.map_size)
            if not out and not fix_ok:
                self._event(t, r.name, "measurement_rejected", "gps: fix not finite, absurd or off the map")
            if fix_ok:
                gps_nis, accepted = r.ekf.gps(z_gps, self.R_gps, self.gate2, self.gate1)
                if accepted:
                    r.rejections = 0
                else:
                    r.rejections += 1
                    self._event(t, r.name, "measurement_rejected", f"gps: gated (NIS {gps_nis:.1f})")
                    if r.rejections >= sc.estimator.reseed_after_rejections:
                        r.ekf.reseed(z_gps, sen.gps_noise_std**2)
                        r.rejections = 0
                        self._event(
                            t,
                            r.name,
                            "gps_reseeded",
                            f"{sc.estimator.reseed_after_rejections} fixes gated in a row",
                        )
            r.gps_mon, status = gps_monitor_step(r.gps_mon, t, fix_ok, sen.gps_outage_timeout, r.name)
            gps_mode = _GPS_CODES[status.status]
            if status.event is not None:
                self._event(
                    t, r.name, status.event, f"{status.time_since_fix:.1f} s since the last valid fix"
                )
            if r.gps_was_ok and not fix_ok:
                self._event(t, r.name, "gps_outage", "no valid fix")
            r.gps_was_ok = fix_ok

        cam_nis = math.nan
        z_cam = (math.nan, math.nan)
        link_mode = LINK_NONE
        if prev is not None:
            # the predecessor's broadcast of this step, through the link
            lost = r.link_off[k]
            msg = None if lost else prev.message
            r.link_mon, link = link_monitor_step(
                r.link_mon, t, None if msg is None else msg.t, sen.comm_timeout, r.name
            )
            if link.accepted:
                r.last_msg = msg
            if link.event is not None:
                self._event(t, r.name, link.event, f"last message {link.time_since_message:.1f} s ago")
            link_mode = LINK_DEAD_RECKONING if link.mode == "dead_reckoning" else LINK_OK
            fresh = link.accepted and link.message_age <= 1e-9  # sent this step
            if self.tracked:
                # the cross-covariances with the robots ahead, carried through this step (crosscov);
                # a lost message is bridged with the last transitions received (the robots ahead move
                # their errors in much the same way from one step to the next)
                if fresh:
                    r.relay = (*msg.relay, (msg.M, msg.N))
                floats = isinstance(r.ekf, _PoseEKF)
                T = (kernels.cross_predict if floats else predict_cross)(r.ekf.M, r.cross, r.relay)
                r.cross = T
            cam_off = r.camera_off[k]
            zc = read_camera(
                r.truth,
                prev.truth[:2],
                r.rng["camera"],
                range_std=sen.camera_range_std,
                bearing_std=sen.camera_bearing_std,
                available=not cam_off,
            )
            z_cam = zc.tolist()
            if not cam_off:
                if not camera_reading_valid(
                    zc,
                    min_range=sen.camera_min_range,
                    max_range=sen.camera_max_range,
                    field_of_view=sen.camera_field_of_view,
                ):
                    self._event(t, r.name, "measurement_rejected", "camera: out of range or field of view")
                elif fresh:
                    # fresh broadcast only (erratum 6): a late message, though newer than the last
                    # one, holds where the predecessor was, not where it is
                    if self.tracked:
                        C = (kernels.cross_limit if floats else limit_cross)(T[-1], r.ekf.P, msg.P)
                        T = (*T[:-1], C)
                        cam_nis, ok, A, KJ, C_new = r.ekf.camera_consider(z_cam, msg.pose[:2], self.R_cam,
                                                                          msg.P, C, self.gate2)
                        if ok:  # the predecessor's from the update itself, the others' as crosscov says
                            ahead = ((kernels.cross_update if floats else update_cross)(
                                A, KJ, T[:-1], msg.cross[:-1], msg.cross[-1]) if r.index > 1 else ())
                            r.cross = (*ahead, C_new)
                    else:
                        cam_nis, ok = r.ekf.camera(z_cam, msg.pose[:2], self.R_cam, msg.P_xy, self.gate2)
                    if not ok:
                        self._event(t, r.name, "measurement_rejected", f"camera: gated (NIS {cam_nis:.1f})")
                    r.camera_rejections = 0 if ok or not math.isfinite(cam_nis) else r.camera_rejections + 1
                    if r.camera_rejections >= sc.estimator.reseed_after_rejections:
                        self._camera_reseed(r, t, z_cam, msg)
        pose = r.ekf.pose()
        r.filtered = tuple(lowpass_pose_step(r.filtered, pose, sc.estimator.lowpass_alpha).tolist())
        P = r.ekf.cov()
        v, w = r.ekf.velocity()
        r.message = self._message(r, t, pose, v, w, P)
        lg = self.log
        lg["gps"].append(z_gps)
        lg["enc"].append(z_enc.tolist())
        lg["cam"].append(z_cam)
        lg["gps_mode"].append(gps_mode)
        lg["link_mode"].append(link_mode)
        lg["gps_nis"].append(gps_nis)
        lg["cam_nis"].append(cam_nis)

    def _camera_reseed(self, r: _Robot, t: float, z_cam, msg: Message):
        """A gate lock-out on the camera: put the position where the reading says it is.

        After ``reseed_after_rejections`` camera readings gated in a row, the
        filter is sure of a position the camera keeps contradicting (a long
        encoder fault, a link loss). Like the GPS re-seed, the position is set
        from the measurement, ``p = p_pred - d [cos(theta + alpha), sin(theta + alpha)]``,
        with a variance covering the reading, the heading and the predecessor's
        uncertainty: ``sigma_d^2 + d^2 (sigma_alpha^2 + P_theta) + max(P_pred)``.
        """
        sen = self.sc.sensors
        d, alpha = z_cam
        th = r.ekf.pose()[2]
        var_th = max(r.ekf.cov()[8], CAMERA_RESEED_HEADING_STD**2)
        lx, ly = msg.pose[:2]
        phi = th + alpha
        var = (sen.camera_range_std**2 + d * d * (sen.camera_bearing_std**2 + var_th)
               + max(msg.P_xy[0], msg.P_xy[2]))
        r.ekf.reseed((lx - d * math.cos(phi), ly - d * math.sin(phi)), var, var_th)
        r.camera_rejections = 0
        if self.tracked:  # a new start: what it shared with the robots ahead is not known any more
            r.cross = tuple(np.zeros_like(np.asarray(c, dtype=float)) if not isinstance(c, tuple) else _Z9
                            for c in r.cross)
            r.ekf.N = None
        self._event(t, r.name, "camera_reseeded",
                    f"{self.sc.estimator.reseed_after_rejections} camera readings gated in a row")

    # ------------------------------------------------------------------ control
    def _control(self, r: _Robot, t: float) -> tuple[float, float]:
        sc = self.sc
        rob = sc.robot
        use_filtered = sc.estimator.controller_input == "filtered"
        pose = r.filtered if use_filtered else r.ekf.pose()
        if r.index == 0:
            cmd = pure_pursuit_step(
                sc.path,
                pose,
                r.progress,
                lookahead=sc.leader.lookahead,
                speed=sc.leader.speed,
                wheel_radius=rob.wheel_radius,
                wheel_base=rob.wheel_base,
                max_wheel_speed=rob.max_wheel_speed,
            )
            r.progress = cmd.progress
            return cmd.v, cmd.omega
        msg = r.last_msg
        if msg is None:
            return 0.0, 0.0
        px, py = msg.position_at(t, filtered=use_filtered)
        dx, dy = px - pose[0], py - pose[1]
        d = math.hypot(dx, dy)
        bearing = float(wrap_angle(math.atan2(dy, dx) - pose[2])) if d > 1e-9 else 0.0
        r.pid, terms = distance_keeping_step(
            self.pid_cfg, r.pid, sc.followers.desired_distance, d, msg.v, self.dt
        )
        v, w = saturate_wheel_speeds(
            terms.u,
            sc.followers.heading_gain * bearing,
            rob.wheel_radius,
            rob.wheel_base,
            rob.max_wheel_speed,
        )
        return float(v), float(w)

    # ------------------------------------------------------------------ the loop
    def run(self, progress=None) -> SimResult:
        dt, rob = self.dt, self.sc.robot
        lg = self.log
        for k in range(self.N):
            if progress is not None and k and k % 100 == 0:
                progress(100)
            t = k * dt
            prev = None
            for r in self.robots:
                if k > 0:
                    self._estimate(r, k, t, prev)
                else:
                    self._initial_log(r, t)
                prev = r
            for r in self.robots:
                v, w = self._control(r, t)
                wl, wr = body_to_wheel(v, w, rob.wheel_radius, rob.wheel_base)
                r.wheels = (float(wl), float(wr))
                lg["truth"].append(r.truth)
                lg["estimate"].append(r.ekf.pose())
                lg["filtered"].append(r.filtered)
                lg["cov"].append(r.ekf.cov())
                lg["cmd"].append((v, w))
                # Eq. (2): the truth moves with the true wheel speeds, nothing else
                r.truth = unicycle_step_floats(r.truth, v, w, dt)
        if progress is not None and (self.N - 1) % 100:
            progress((self.N - 1) % 100)
        return self._result()

    def _initial_log(self, r: _Robot, t: float):
        pose = r.ekf.pose()
        P = r.ekf.cov()
        r.message = self._message(r, t, pose, 0.0, 0.0, P)
        if r.index > 0:
            r.last_msg = self.robots[r.index - 1].message
        lg = self.log
        nan2 = (math.nan, math.nan)
        lg["gps"].append(nan2)
        lg["enc"].append(nan2)
        lg["cam"].append(nan2)
        lg["gps_mode"].append(GPS_OK if r.has_gps else GPS_NONE)
        lg["link_mode"].append(LINK_OK if r.index > 0 else LINK_NONE)
        lg["gps_nis"].append(math.nan)
        lg["cam_nis"].append(math.nan)

    def _result(self) -> SimResult:
        N, R = self.N, len(self.robots)
        lg = self.log

        def arr(key, *shape, dtype=float):
            return np.array(lg[key], dtype=dtype).reshape(N, R, *shape)

        events = tuple(sorted(self.events, key=lambda e: e.t))
        return SimResult(
            t=self.t.copy(),
            robots=self.names,
            truth=arr("truth", 3),
            estimate=arr("estimate", 3),
            filtered=arr("filtered", 3),
            covariance=arr("cov", 3, 3),
            gps=arr("gps", 2),
            encoders=arr("enc", 2),
            camera=arr("cam", 2),
            gps_mode=arr("gps_mode", dtype=np.int8),
            link_mode=arr("link_mode", dtype=np.int8),
            commands=arr("cmd", 2),
            gps_nis=arr("gps_nis"),
            camera_nis=arr("cam_nis"),
            path=np.asarray(self.sc.path.points, dtype=float),
            desired_distance=self.sc.followers.desired_distance,
            dt=self.dt,
            seed=self.seed,
            events=events,
            scenario=self.sc.to_dict(),
            spawn_key=self.spawn_key,
        )


