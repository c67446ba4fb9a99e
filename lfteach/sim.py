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
     unchanged, and it runs on the private engine's plain-float kernels.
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
     shares with its predecessor is not counted again at every step (over a
     link loss longer than ``BROADCAST_STALE_AFTER`` it forgets what it shared
     with the robots ahead, and starts counting again when it hears);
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
6. **Control**, robot by robot in convoy order. The leader follows its path
   with pure pursuit (erratum 3: the differential-drive curvature law), lap
   after lap on a closed path (``[leader] laps``); at the end of an open path
   it stops for good. A follower steers toward its
   predecessor, ``omega = heading_gain * bearing``, and sets its speed with the
   PID distance keeper of Eq. (25) (sign of erratum 7). Its feedforward is the
   speed the predecessor commanded this step, the second part of its broadcast
   (lost with the first): fed forward a step late, as the encoders would give
   it, every link of a convoy would amplify a change of speed. With a fresh
   broadcast the gap is to the predecessor's broadcast pose, carried forward
   to now with the broadcast velocity (a constant-turn arc) when a message or
   two are missing; the follower steers by its camera's bearing whenever the
   camera sees the predecessor. When the broadcast is stale
   (``link_loss_policy = "camera"``, the default) the camera's range keeps the
   gap and the feedforward fades out; the paper's fallback
   (``"last_velocity"``, §VIII) drives on the carried-forward pose instead. A
   safety layer below the controller caps the speed by the measured gap, so a
   follower never closes in on ``safe_distance``, and a follower blind and deaf
   (no broadcast, no camera reading) stops within ``BLIND_STOP_TIME``. Wheel
   speeds are saturated keeping the curvature, and the truth moves with them.
   Every robot, the leader too, also gives way (``"camera"``) to any robot in
   the lane ahead of it, which it knows of from that robot's broadcast (every
   robot hears every broadcast), allowing for what both positions may be off,
   and a follower given way to steps aside: the figure eight crosses itself,
   and a convoy can double back after a long stop. A follower also steps out
   of its predecessor's lane when its camera puts it there (a predecessor that
   cannot hear does not know its follower is in the way); the lane's heading
   is the broadcast one, or, when the follower hears nothing either, the
   heading of its camera's own track of the predecessor. A follower's camera
   sees every robot in its view, not only the predecessor (each carries a
   marker), and a robot it sees in the lane ahead is in its way whatever the
   broadcasts say: a follower that hears nothing still brakes for it.
   The simulator's referee compares the *true* gaps with ``safe_distance``
   (events ``safe_distance_violated`` and ``safe_distance_restored``); no robot
   sees what it finds.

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

from lfteach._engine.single import Single
from lfteach._engine.textbook import Textbook
from lfteach.angles import wrap_angle
from lfteach.crosscov import limit_cross, predict_cross, update_cross
from lfteach.ekf import SingularInnovationError, chi2_gate_threshold, consider_update
from lfteach.ekf import predict as ekf_predict
from lfteach.ekf import update as ekf_update
from lfteach.kinematics import (
    unicycle_cv_jacobian,
    unicycle_cv_step,
    unicycle_jacobian_x,
    unicycle_step,
    wheel_to_body,
)
from lfteach.outages import (
    CLOCK_TOLERANCE,
    gps_monitor_init,
    hold_init,
    link_monitor_init,
    outage_mask_bursty,
    outage_mask_independent,
)
from lfteach.pid import PIDState, distance_keeping_config, pid_init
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
    camera_residual,
    encoder_jacobian,
    encoder_model,
    encoder_process_noise,
    gps_jacobian,
    gps_model,
)

__all__ = [
    "CAMERA_RESEED_HEADING_STD", "ENCODER_FAULT_INFLATION", "ENCODER_HOLD_TIME", "EVENT_CODES", "STREAMS",
    "Message", "carried_forward", "robot_streams", "simulate",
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

#: A message older than this (s) was not sent this step: the camera may not fuse it.
SAME_STEP = 1e-9
#: Below this turn (rad) a carried-forward arc is a straight line (no division by a zero turn rate).
STRAIGHT_ARC = 1e-9
#: Closer than this (m), the predecessor has no bearing: steer straight.
SAME_POINT = 1e-9
#: A broadcast older than this (s) is stale: under the ``"camera"`` policy the follower steers
#: by its own camera instead (5 steps of 0.1 s: a dropped message or two is bridged, a link loss is not).
BROADCAST_STALE_AFTER = 0.5
#: The safety layer lets a follower drive at most ``(gap - safe_distance) / SAFETY_TIME`` (m/s): it
#: closes what is left above the safe distance no faster than in this time (s), and not at all below it.
SAFETY_TIME = 1.0
#: Blind and deaf (a stale broadcast and no camera reading), a follower slows to a stop within this (s).
BLIND_STOP_TIME = 2.0
#: Standard deviations (:func:`gap_std`) the safety layer takes off an estimated gap (no camera reading),
#: and giving way off the distance to another robot's broadcast position. A 2-D error beyond k sigma of
#: sqrt(tr P) has probability exp(-k^2) (Rayleigh): 1.8 % at 2, 0.01 % at 3. Two were not enough for a
#: follower blind and without GPS for a minute from a start 2.8 sigma off (``BLIND_FROM_A_BAD_START``).
GAP_SIGMAS = 3.0
#: Standard deviations of both positions by which :func:`give_way` widens the lane ahead, as it shortens
#: the distance by ``GAP_SIGMAS``: a robot may be as much farther to the side as it may be nearer. A robot
#: held where its estimate put it, 2.3 m from the truth, was driven into once that point left the lane
#: (``HELD_WHERE_IT_SEEMED`` in tests/safety_cases.py).
LANE_SIGMAS = GAP_SIGMAS
#: Speed (m/s) at which a follower steps out of another robot's way (:func:`step_aside`).
STEP_ASIDE_SPEED = 0.3
#: How much wider (m) the lane is for a robot already given way to (:func:`give_way`): it must step
#: that far clear of the lane before the robot drives on. Its broadcast position can be half a metre
#: off after a deaf spell (``UNSEEN_WHILE_STEPPING_ASIDE`` in tests/safety_cases.py), and without the
#: margin the two switch on and off at the lane's edge.
YIELD_CLEARANCE = 0.5
#: How long (s) the camera's track of the predecessor (:func:`track_predecessor`) averages its velocity
#: over. Its noise is about the noise of one reading's position divided by this; it lags by about as much.
TRACK_TIME = 1.0
#: Standard deviations of the track's speed noise (both axes together: sqrt(range_std^2 + (d bearing_std)^2)
#: / TRACK_TIME) a speed must exceed for the predecessor to count as moving. A standing predecessor looks
#: faster with probability exp(-TRACK_SIGMAS^2) when both axes are as noisy (1e-4 at 3), and at most
#: 0.3 % when one axis has all the noise.
TRACK_SIGMAS = 3.0

#: The random streams of each robot, in the order they are spawned (:func:`robot_streams`).
STREAMS = ("init", "encoders", "gps", "gps_outages", "camera", "link", "sightings")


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
        pose = self.filtered if filtered else self.pose
        return carried_forward(pose, self.v, self.omega, t - self.t, Single)




# --------------------------------------------------------------------- events
#: Every event a step can record, ``(kind, detail)``; an event's code is its index here, which a
#: Monte Carlo batch saves (so a new kind goes at the end). The detail is formatted with the
#: event's ``value`` (a NIS, a gap in m, or seconds). One run keeps the text; a Monte Carlo batch
#: keeps the code and the value (:data:`lfteach.montecarlo.EVENT_CODES`), in the order recorded.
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
    ("safe_distance_violated", "true gap to the predecessor {value:.2f} m"),
    ("safe_distance_restored", "after {value:.1f} s below the safe distance"),
    ("blind_stop", "no fresh broadcast and no camera reading: stopping within {blind:g} s"),
    ("blind_stop_ended", "after {value:.1f} s"),
    ("giving_way", "a robot in the way {value:.2f} m ahead: braking"),
    ("giving_way_ended", "after {value:.1f} s"),
)
#: What a step logs of each robot: after sensing, and after moving (the fields of SimResult).
SENSED = ("gps", "encoders", "camera", "gps_mode", "link_mode", "gps_nis", "camera_nis")
MOVED = ("truth", "estimate", "filtered", "covariance", "commands")
(ENC_REJECTED, ENC_FAULT, GPS_INVALID, GPS_GATED, GPS_RESEEDED, GPS_PERSISTENT_EVENT, GPS_RESTORED,
 GPS_OUTAGE_EVENT, COMM_LOST, COMM_RESTORED, CAM_INVALID, CAM_GATED, CAM_RESEEDED, SAFE_VIOLATED,
 SAFE_RESTORED, BLIND_STOP, BLIND_ENDED, GIVING_WAY, GIVING_WAY_ENDED) = range(len(EVENT_CODES))


def event_text(code: int, value, reseed_after) -> tuple[str, str]:
    """``(kind, detail)`` of event ``code`` with its number ``value`` (None: it has none)."""
    kind, detail = EVENT_CODES[code]
    return kind, detail.format(value=math.nan if value is None else value, hold=ENCODER_HOLD_TIME,
                               reseed=reseed_after, blind=BLIND_STOP_TIME)


def carried_forward(pose, v, omega, age, ops):
    """A broadcast position ``(x, y)`` carried ``age`` s forward on a constant-turn arc.

    ``pose`` is ``(x, y, theta)``, ``v`` and ``omega`` the broadcast velocity; a
    message from now or the future (``age <= 0``) is where it says. ``ops`` is the
    array backend (``math``-like for one run, numpy for a batch).
    """
    x, y, th = pose
    straight = abs(omega * age) < STRAIGHT_ARC
    r = v / ops.where(straight, 1.0, omega)
    th1 = th + omega * age
    arc_x = x + r * (ops.sin(th1) - ops.sin(th))
    arc_y = y - r * (ops.cos(th1) - ops.cos(th))
    line_x = x + v * age * ops.cos(th)
    line_y = y + v * age * ops.sin(th)
    now = age <= 0.0
    return (ops.where(now, x, ops.where(straight, line_x, arc_x)),
            ops.where(now, y, ops.where(straight, line_y, arc_y)))


# --------------------------------------------------------------------- one robot
@dataclass(slots=True)
class _Robot:
    """What one robot carries from step to step (floats in one run, rows (B,) in a batch)."""

    name: str
    index: int
    has_gps: bool
    est: object  # its filter (lfteach._engine.single.PoseEKF, ..., or the textbook _TextbookEKF)
    truth: object
    filtered: object
    rngs: dict | None  # its random streams (one run) ...
    noise: dict | None  # ... or its pre-drawn noise (a batch)
    gps_off: object  # per step: no GPS fix (scripted or random outage)
    link_off: object  # per step: no message (scripted loss or random drop)
    camera_off: list  # per step: scripted camera loss (the same in every run)
    wheels: object = None  # true wheel speeds being driven
    hold: object = None
    enc_fault: object = False
    gps_mon: object = None
    gps_was_ok: object = True
    rejections: object = 0
    cam_rejections: object = 0
    link_mon: object = None
    last: Message | None = None  # the predecessor's last accepted broadcast
    cross: tuple = ()  # E[e_self e_j^T] for every robot j ahead (crosscov)
    relay: tuple = ()  # the (M, N) pairs of the robots ahead, as last received
    pid: object = None
    progress: object = 0.0
    arrived: object = False  # the leader has reached the end of its open path (and stays there)
    message: Message | None = None  # this step's broadcast
    seen: object = False  # this step's camera reading of the predecessor is valid
    z_cam: object = None  # ... and that reading (range, bearing)
    v_cmd: object = 0.0  # the speed commanded last step
    fresh: object = False  # this step's broadcast of the predecessor arrived
    heard_cmd: object = 0.0  # the predecessor's commanded speed, as last received (the feedforward)
    make_way: object = False  # a robot gives way to this follower: it steps aside ...
    yielder: tuple = (0.0, 0.0, 0.0)  # ... out of the lane of that robot's broadcast pose
    odometry: object = None  # the pose dead-reckoned from the encoders alone (track_predecessor's frame)
    track: tuple = ()  # the camera's track of the predecessor in that frame: (x, y, vx, vy, readings)
    blind: object = False  # blind and deaf: stopping (blind_stop)
    blind_since: object = 0.0
    violated: object = False  # the true gap is below the safe distance (the referee's)
    violated_since: object = 0.0
    others: dict = field(default_factory=dict)  # robot index -> (t, x, y, standing) last heard
    sightings: dict = field(default_factory=dict)  # robot index -> (valid, reading): the camera's view
    giving_way: object = False  # braking for a robot in the way (give_way)
    yielding_to: object = -1  # ... the index of the nearest one it brakes for (-1: none)
    giving_way_since: object = 0.0


# --------------------------------------------------------------------- the phases of a step
def sense_encoders(run, r: _Robot, k: int, t: float):
    """Encoders, validity hold and prediction (§VII.3, erratum 2): returns the reading.

    The encoders read the wheel speeds driven during the last step. A reading
    that is not finite or above the wheel-speed limit is rejected and the last
    valid one held; after ``ENCODER_HOLD_TIME`` of that, an ``encoder_fault``,
    and the held reading drives the prediction with ``ENCODER_FAULT_INFLATION``
    times the encoder variance.
    """
    ops, rob = run.ops, run.sc.robot
    z = ops.read_encoders(r.wheels, **ops.draws(r, "encoders", k), noise_std=run.sc.sensors.encoder_noise_std,
                      max_wheel_speed=rob.max_wheel_speed)
    valid = ops.encoder_reading_valid(z, rob.max_wheel_speed)
    run.event(k, t, r, ENC_REJECTED, ops.no(valid))
    r.hold, held = ops.hold_step(r.hold, z, valid, run.dt, ENCODER_HOLD_TIME)
    run.event(k, t, r, ENC_FAULT, held.fault & ops.no(r.enc_fault))
    r.enc_fault = held.fault
    r.est.predict(held.value, run.dt, ops.where(r.enc_fault, ENCODER_FAULT_INFLATION, 1.0))
    return z


def sense_gps(run, r: _Robot, k: int, t: float):
    """GPS: validity, the chi-square gate, the re-seed after a lock-out, the monitor (§VII).

    Returns ``(fix, nis, mode)`` for the log. A fix that is not finite or off the
    map is rejected; a valid one is fused through the gate, less a coordinate
    clamped to the map's edge where the filter puts the robot at or past that
    edge too (:func:`lfteach.sensors.gps_fix_to_fuse`: it says nothing, and a
    follower that starts behind the map's edge would otherwise be pulled onto
    it, against its camera). After ``reseed_after_rejections`` gated fixes in a
    row (a filter too sure of a drifted estimate) the position is re-seeded from
    the fix (a coordinate left out keeps the estimate's). The monitor
    declares an outage persistent after ``gps_outage_timeout`` without a fix.
    """
    ops, sc = run.ops, run.sc
    sen, est = sc.sensors, sc.estimator
    out = r.gps_off[k]
    z = ops.read_gps(r.truth, **ops.draws(r, "gps", k), noise_std=sen.gps_noise_std,
                 map_size=sc.simulation.map_size, available=ops.no(out))
    fix_ok = ops.no(out) & ops.gps_fix_valid(z, sc.simulation.map_size)
    run.event(k, t, r, GPS_INVALID, ops.no(out) & ops.no(fix_ok))
    nis = ops.fill(math.nan)
    if ops.any(fix_ok):
        estimate = r.est.pose()
        z_fuse = ops.gps_fix_to_fuse(z, ops.position(estimate), sc.simulation.map_size)
        nis, accepted = r.est.gps(z_fuse, fix_ok, run.R_gps, run.gate2, run.gate1)
        gated = fix_ok & ops.no(accepted) & ops.isfinite(nis)  # not a fix clamped where the filter is too
        r.rejections = ops.where(accepted, 0, r.rejections + gated)
        run.event(k, t, r, GPS_GATED, gated, nis)
        reseed = gated & (r.rejections >= est.reseed_after_rejections)
        if ops.any(reseed):
            (zx, zy), (ex, ey) = ops.position_rows(z_fuse), ops.position_rows(estimate)
            xy = (ops.where(ops.isfinite(zx), zx, ex), ops.where(ops.isfinite(zy), zy, ey))
            r.est.reseed(reseed, xy, sen.gps_noise_std**2)
            r.rejections = ops.where(reseed, 0, r.rejections)
            run.event(k, t, r, GPS_RESEEDED, reseed)
    r.gps_mon, status = ops.gps_monitor_step(r.gps_mon, t, fix_ok, sen.gps_outage_timeout, r.name,
                                             log=ops.single)
    mode = ops.where(fix_ok, GPS_OK, ops.where(status.status == "persistent", GPS_PERSISTENT, GPS_OUTAGE))
    run.event(k, t, r, GPS_PERSISTENT_EVENT, status.event == "gps_outage_persistent", status.time_since_fix)
    run.event(k, t, r, GPS_RESTORED, status.event == "gps_restored", status.time_since_fix)
    run.event(k, t, r, GPS_OUTAGE_EVENT, r.gps_was_ok & ops.no(fix_ok))
    r.gps_was_ok = fix_ok
    return z, nis, mode


def listen(run, r: _Robot, k: int, t: float, msg: Message):
    """The link (§VIII): this step's broadcast of the predecessor, unless dropped; the link monitor.

    Returns ``(fresh, mode)``: whether a broadcast of this very step arrived (the
    only kind the camera update may fuse, erratum 6), and the link mode for the
    log. The follower keeps the last accepted message for its controller; the
    monitor switches it to dead reckoning after ``comm_timeout`` of silence. With
    ``cross_covariance = "tracked"`` the cross-covariances with the robots ahead
    are carried through the step here (:mod:`lfteach.crosscov`); a lost message is
    bridged with the last transitions received (the robots ahead move their errors
    in much the same way from one step to the next) for ``BROADCAST_STALE_AFTER``,
    and after that the transitions are forgotten: over a link loss the robots ahead
    correct their errors in ways this follower does not hear of.
    """
    ops = run.ops
    stamp = None if msg is None else ops.stamp(r.link_off[k], msg.t)
    r.link_mon, link = ops.link_monitor_step(r.link_mon, t, stamp, run.sc.sensors.comm_timeout, r.name,
                                             log=ops.single)
    r.last = ops.where_message(link.accepted, msg, r.last)
    run.event(k, t, r, COMM_LOST, link.event == "comm_lost", link.time_since_message)
    run.event(k, t, r, COMM_RESTORED, link.event == "comm_restored", link.time_since_message)
    mode = ops.where(link.mode == "dead_reckoning", LINK_DEAD_RECKONING, LINK_OK)
    fresh = link.accepted & (link.message_age <= SAME_STEP)
    r.fresh = fresh
    if run.tracked:
        if ops.any(fresh):
            r.relay = ops.where_rows(fresh, (*msg.relay, (msg.M, msg.N)), r.relay)
        lost = ops.no(fresh) & (t - r.last.t > BROADCAST_STALE_AFTER)
        if ops.any(lost):
            r.relay = ops.where_rows(lost, (ops.no_transition(r.est),) * len(r.relay), r.relay)
        r.cross = r.est.cross_predict(r.cross, r.relay)
    return fresh, mode


def sense_camera(run, r: _Robot, k: int, t: float, prev: _Robot, msg: Message, fresh):
    """The camera on the predecessor (Eqs. 14-21, errata 1, 4, 6): returns ``(reading, nis)``.

    A reading too close, too far or outside the field of view is rejected. A
    valid one is fused only against a fresh broadcast: the predecessor's
    estimated position with its uncertainty, through a consider update that
    keeps the cross-covariance (``"tracked"``) or with that uncertainty folded
    into the camera noise (``"ignored"``). After ``reseed_after_rejections``
    camera readings gated in a row the position is re-seeded from the camera
    (:func:`camera_reseed`).
    """
    ops = run.ops
    z, ok = look_at(run, r, k, prev, "camera")
    nis = ops.fill(math.nan)
    r.z_cam, r.seen = z, ok
    if r.camera_off[k]:
        return z, nis
    run.event(k, t, r, CAM_INVALID, ops.no(ok))
    fuse = ok & fresh
    if not ops.any(fuse):
        return z, nis
    lead_xy = ops.position_rows(msg.pose)
    if run.tracked:
        T = r.cross
        nis, accepted, A, KJ, C = r.est.camera_consider(z, lead_xy, run.R_cam, msg.P, T[-1], run.gate2, fuse)
        if ops.any(accepted):  # with the predecessor: from the update itself; with the robots ahead: crosscov
            ahead = r.est.cross_update(A, KJ, T[:-1], msg.cross[:-1], msg.cross[-1]) if r.index > 1 else ()
            r.cross = ops.where_rows(accepted, (*ahead, C), T)
    else:
        nis, accepted = r.est.camera(z, lead_xy, run.R_cam, msg.P_xy, run.gate2, fuse)
    nis = ops.where(fuse, nis, math.nan)
    run.event(k, t, r, CAM_GATED, fuse & ops.no(accepted), nis)
    rejected = ops.where(accepted | ops.no(ops.isfinite(nis)), 0, r.cam_rejections + 1)
    r.cam_rejections = ops.where(fuse, rejected, r.cam_rejections)
    lockout = fuse & (r.cam_rejections >= run.sc.estimator.reseed_after_rejections)
    if ops.any(lockout):
        camera_reseed(run, r, k, t, z, msg, lockout)
    return z, nis


def look_at(run, r: _Robot, k: int, other: _Robot, stream: str, slot: int | None = None):
    """One camera reading of ``other`` from ``r`` at step ``k`` (Eq. 14): ``(reading, valid)``.

    Range and bearing from ``r``'s true pose to ``other``'s true position, with the
    camera's noise from ``stream`` (``slot``: which reading of the step); valid
    within the camera's range and field of view, and never while it is out (the
    reading is then NaN, its noise drawn all the same).
    """
    ops, sen = run.ops, run.sc.sensors
    z = ops.read_camera(r.truth, ops.position(other.truth), **ops.draws(r, stream, k, slot),
                        range_std=sen.camera_range_std, bearing_std=sen.camera_bearing_std,
                        available=not r.camera_off[k])
    if r.camera_off[k]:
        return z, ops.fill(False, bool)
    return z, ops.camera_reading_valid(z, min_range=sen.camera_min_range, max_range=sen.camera_max_range,
                                       field_of_view=sen.camera_field_of_view)


def sense_robots(run, r: _Robot, k: int) -> None:
    """The camera's view of every other robot in its field of view (``"camera"`` policy), for giving way.

    The camera that reads the predecessor (:func:`sense_camera`, Eq. 14) sees the
    other robots too, as any camera does: each carries a marker of its own, as the
    predecessor does, so a reading says which robot it is. Each is a reading of the
    same kind as the predecessor's (:func:`look_at`), from its own random stream. The
    filter fuses none of them: the paper's camera update (Eqs. 15-21) fuses the
    predecessor's reading against the predecessor's broadcast; fusing the others
    would be another filter.
    :func:`give_way` brakes for a robot seen in the lane ahead, which needs no
    message: a follower that hears nothing still sees a robot stopped in its way.
    ``r.sightings`` maps each robot's index (not the follower's own, nor its
    predecessor's) to ``(valid, reading)``.
    """
    others = [other for other in run.robots if other.index not in (r.index, r.index - 1)]
    for slot, other in enumerate(others):
        z, ok = look_at(run, r, k, other, "sightings", slot)
        r.sightings[other.index] = (ok, z)


def reading_std(run, d):
    """How far off one camera reading at range ``d`` puts a robot, m: both axes together.

    ``sqrt(range_std^2 + (d bearing_std)^2)``: the range noise along the line of
    sight and the bearing noise across it (as :func:`position_var` for an estimate).
    """
    sen = run.sc.sensors
    return (sen.camera_range_std**2 + (d * sen.camera_bearing_std) ** 2) ** 0.5


def camera_reseed(run, r: _Robot, k: int, t: float, z, msg: Message, where):
    """A gate lock-out on the camera: put the position where the reading says it is.

    After ``reseed_after_rejections`` camera readings gated in a row, the
    filter is sure of a position the camera keeps contradicting (a long
    encoder fault, a link loss). Like the GPS re-seed, the position is set
    from the measurement, ``p = p_pred - d [cos(theta + alpha), sin(theta + alpha)]``,
    with a variance covering the reading, the heading and the predecessor's
    uncertainty: ``sigma_d^2 + d^2 (sigma_alpha^2 + P_theta) + max(P_pred)``.
    What the follower shared with the robots ahead is not known any more.
    """
    ops, sen = run.ops, run.sc.sensors
    d, alpha = ops.split(z)
    th = ops.split(r.est.pose())[2]
    var_th = ops.maximum(r.est.heading_var(), CAMERA_RESEED_HEADING_STD**2)
    lx, ly = ops.position_rows(msg.pose)
    P_xx, _, P_yy = msg.P_xy
    phi = th + alpha
    var = sen.camera_range_std**2 + d * d * (sen.camera_bearing_std**2 + var_th) + ops.maximum(P_xx, P_yy)
    r.est.reseed(where, (lx - d * ops.cos(phi), ly - d * ops.sin(phi)), var, var_th, forget=run.tracked)
    r.cam_rejections = ops.where(where, 0, r.cam_rejections)
    if run.tracked:
        r.cross = ops.where_rows(where, tuple(r.est.zero_cross() for _ in r.cross), r.cross)
    run.event(k, t, r, CAM_RESEEDED, where)


def broadcast(run, r: _Robot, t: float) -> Message:
    """Low-pass filter (Eq. 22) and this step's message to the robot behind (§VIII)."""
    pose = r.est.pose()
    r.filtered = run.ops.lowpass_pose_step(r.filtered, pose, run.sc.estimator.lowpass_alpha)
    if run.ops.single:
        r.filtered = tuple(r.filtered.tolist())
    v, w = r.est.velocity()
    if not run.tracked:
        return Message(t, pose, r.filtered, v, w, r.est.P_xy())
    return Message(t, pose, r.filtered, v, w, r.est.P_xy(), r.est.P, r.est.M, r.est.N, r.relay,
                   tuple(r.cross))


def steer_leader(run, r: _Robot, pose):
    """The leader's command: pure pursuit on its path (Eq. 26, erratum 3), giving way (:func:`give_way`).

    At the end of an open path (or of its last lap) it stops, and stays stopped.
    """
    sc = run.sc
    rob = sc.robot
    cmd = run.ops.pure_pursuit_step(sc.route, pose, r.progress, lookahead=sc.leader.lookahead,
                                    speed=sc.leader.speed, wheel_radius=rob.wheel_radius,
                                    wheel_base=rob.wheel_base, max_wheel_speed=rob.max_wheel_speed)
    r.progress = cmd.progress
    # at the end of an open path it stays there: its estimate wanders on with the GPS noise, and chasing
    # it the leader would creep round and round its end point, turning to face its own convoy
    r.arrived = r.arrived | cmd.done
    v, omega = run.ops.where(r.arrived, 0.0, cmd.v), run.ops.where(r.arrived, 0.0, cmd.omega)
    if not run.camera_policy:
        return v, omega
    slowed = give_way(run, r, run.k, run.t[run.k], pose, v)
    # slowed for a robot in the way, it keeps to its path: the same curvature
    return slowed, omega * slowed / run.ops.maximum(v, SAME_POINT)


def steer_follower(run, r: _Robot, pose, t: float, filtered: bool):
    """A follower's command: steer at the predecessor, PID on the gap (Eq. 25, erratum 7), the safety layer.

    It steers by the camera's bearing whenever the camera sees the predecessor: a
    measured bearing is relative to the robot's true heading, and an estimated one
    is as wrong as the estimated heading (a follower whose heading estimate was
    half a turn off drove away from its predecessor into its own follower). With a
    fresh broadcast (at most ``BROADCAST_STALE_AFTER`` old), the gap is the one to
    the predecessor's broadcast position carried forward to now (a constant-turn
    arc, :func:`carried_forward`), and so is the bearing when the camera sees
    nothing. The PID's feedforward is the speed the predecessor *commanded* this
    step, which it broadcasts as soon as it has decided it (:func:`control`), not
    the speed it estimated from its encoders:
    that one is a step late (the encoders read the step just driven), and a step of
    delay in the feedforward makes every link of the chain amplify a change of speed
    a little (``tools/string_stability.py``: 2-7 % per link, 10 % at the worst
    frequency), so a long convoy would magnify the leader's every change of speed.

    When the broadcast is stale (a link loss), what the follower measures outranks
    what it was last told (``"camera"`` policy): the camera's range, and the
    feedforward fades out over ``SAFETY_TIME``. A stale speed is exactly what
    must not drive the follower on (its predecessor may have stopped), a cut at once
    would brake from cruise speed to almost nothing in one step, and a speed
    differentiated from the camera's range would feed its noise into the command.
    Without it the gap widens until the proportional term alone matches the
    predecessor's speed (by about ``v / kp``: 1 m at 1 m/s with the default gains),
    which errs on the safe side; the integral is held meanwhile, so that it has not
    wound up on that deliberate error when the broadcast returns. The paper's fallback
    (``"last_velocity"``: the last broadcast carried forward and the last command
    received, Sec. VIII) is kept for the lesson, as the paper has it: without the
    safety layer, and nobody gives way. Then :func:`safety_layer` limits the speed,
    :func:`give_way` too, and wheel speeds are saturated keeping the curvature,
    which can only slow the robot further.
    """
    ops, sc = run.ops, run.sc
    rob, fol = sc.robot, sc.followers
    msg = r.last
    age = t - msg.t
    sent = ops.split(msg.filtered if filtered else msg.pose)
    px, py = carried_forward(sent, msg.v, msg.omega, age, ops)
    x, y, th = ops.split(pose)
    dx, dy = px - x, py - y
    d = ops.hypot(dx, dy)
    bearing = ops.where(d > SAME_POINT, ops.wrap_angle(ops.atan2(dy, dx) - th), 0.0)
    if not run.camera_policy:
        r.pid, terms = ops.distance_keeping_step(run.pid_cfg, r.pid, fol.desired_distance, d, r.heard_cmd,
                                                 run.dt)
        return ops.saturate_wheel_speeds(terms.u, fol.heading_gain * bearing, rob.wheel_radius,
                                         rob.wheel_base, rob.max_wheel_speed)
    stale = age > BROADCAST_STALE_AFTER
    cam_range, cam_bearing = ops.split(r.z_cam)
    by_camera = stale & r.seen
    gap = ops.where(by_camera, cam_range, d)
    bearing = ops.where(r.seen, cam_bearing, bearing)
    fade = ops.maximum(1.0 - ops.maximum(age - BROADCAST_STALE_AFTER, 0.0) / SAFETY_TIME, 0.0)
    integral = r.pid.integral
    r.pid, terms = ops.distance_keeping_step(run.pid_cfg, r.pid, fol.desired_distance, gap,
                                             fade * r.heard_cmd, run.dt)
    # the wider gap without feedforward is on purpose, and so is stepping aside: the integral does not
    # wind up on either
    r.pid = r.pid._replace(integral=ops.where(stale | r.make_way, integral, r.pid.integral))
    v = terms.u
    if ops.any(r.make_way):  # in another robot's way (it gives way to this one): step aside, or both wait
        aside, aside_v = step_aside(run, r.yielder, pose)
        v = ops.where(r.make_way, aside_v, v)
    v = safety_layer(run, r, v, ops.where(r.seen, cam_range, d - GAP_SIGMAS * gap_std(r, msg)),
                     ops.where(r.seen, cam_bearing, 0.0))
    v = give_way(run, r, run.k, t, pose, v)
    if ops.any(r.make_way):
        bearing = ops.where(r.make_way, aside, bearing)
    return ops.saturate_wheel_speeds(v, fol.heading_gain * bearing, rob.wheel_radius, rob.wheel_base,
                                     rob.max_wheel_speed)


def gap_std(r: _Robot, msg: Message):
    """How far off the estimated gap can be, m: both positions' standard deviations, as if independent.

    ``sqrt(tr P_xy + tr P_xy_predecessor)``, from the follower's own covariance and
    the one its predecessor broadcast. It ignores what the two errors share, which
    makes it larger than the gap's own uncertainty: the two estimates can be off
    together (a follower without GPS inherits its predecessor's error through the
    camera), and when the predecessor's estimate is corrected (its link is back) the
    follower's, while its camera is out, is not, and the shared error becomes a gap
    error at once.
    """
    return (position_var(r.est.P_xy()) + position_var(msg.P_xy)) ** 0.5


def position_var(P_xy):
    """``tr P_xy``, m^2: the variance of a position estimate's distance error, both axes together."""
    P_xx, _, P_yy = P_xy
    return P_xx + P_yy


def safety_layer(run, r: _Robot, v, gap, bearing):
    """Below the controller, whatever the estimator believes: never drive into the safe distance.

    ``gap`` is the measured one: the camera's range when it sees the predecessor,
    else the estimated gap less ``GAP_SIGMAS`` times what it may be off
    (:func:`gap_std`): a follower that cannot see keeps a margin for what it does
    not know. ``bearing`` is measured too, the camera's; with no reading it is 0
    (an estimated heading can be far off). The part of the speed that closes the
    gap, ``v cos(bearing)`` (all of it driving straight at the predecessor, none
    driving square to it or away), is at most ``(gap - safe_distance) /
    SAFETY_TIME`` (:func:`lfteach.pid.safe_speed`), so what is left above the
    safe distance closes no faster than in ``SAFETY_TIME``, and below it the
    follower does not drive towards its predecessor at all. Robots never reverse
    (the distance keeper's output is ``>= 0``); a predecessor that moves away
    opens the gap again and the follower drives on. Blind and deaf
    (:func:`watch_predecessor`) the speed ramps down to 0 within ``BLIND_STOP_TIME``.
    """
    ops, fol = run.ops, run.sc.followers
    closing = ops.maximum(ops.cos(bearing), 0.0)
    limited = ops.safe_speed(v * closing, gap, fol.safe_distance, SAFETY_TIME)
    capped = (closing > SAME_POINT) & (limited < v * closing)
    v = ops.where(capped, limited / ops.maximum(closing, SAME_POINT), v)
    ramp = ops.maximum(r.v_cmd - fol.max_speed / BLIND_STOP_TIME * run.dt, 0.0)
    return ops.where(r.blind & (ramp < v), ramp, v)


def give_way(run, r: _Robot, k: int, t: float, pose, v):
    """Every robot, the leader too: never drive at a robot in the way (``giving_way``, ``"camera"`` policy).

    A follower's distance keeping watches its predecessor only; where the path
    crosses itself (the figure eight's centre) or a convoy doubles back, another
    robot can be in the lane ahead: the leader coming round to the crossing as the
    convoy's tail goes through it, a follower turning after its predecessor towards
    the followers behind it. Every broadcast is heard by every robot whose radio
    works (a follower in a link loss hears no one), so each robot knows where the
    others were at their last broadcast it heard (held for at most
    ``BROADCAST_STALE_AFTER``, its distance shortened by what the fastest robot
    can have driven since). A robot that stood still in its last broadcast, and this
    robot's own follower, are held where they were for as long as this one hears
    nothing (:func:`stays_put`): a follower that loses its radio must not drive,
    steering after its predecessor by camera, into a robot that was waiting in its
    way and cannot reverse out of it. Any other robot that was moving has moved
    on; one held may have left since, and then this one waits at a free spot until
    it hears again, which is the safe side to err on. A robot (not the
    predecessor: the camera and the distance keeper watch that one) in the lane
    ahead, less than ``safe_distance`` to the side of the heading, caps the speed
    as the predecessor does in :func:`safety_layer`, at ``(distance -
    safe_distance) / SAFETY_TIME``, the distance shortened by ``GAP_SIGMAS``
    standard deviations of both positions, and the lane widened by ``LANE_SIGMAS``
    of them (the broadcast position is an estimate, and its covariance comes with
    it); one passing farther to the side is let pass.

    What a follower's camera sees outranks what it was told (:func:`sense_robots`).
    A robot seen in the lane ahead is in the way whatever its broadcast says: the
    lane is along the camera's axis (the true heading), widened by ``LANE_SIGMAS``
    times the reading's own noise (:func:`reading_std`), and the distance is the
    measured range less ``GAP_SIGMAS`` range sigmas. A robot seen is not held
    where it was last heard: the reading says where it is now. A follower that
    lost its radio while a robot was moving still brakes for it once it has
    stopped in the way (``LEADER_UNHEARD_AT_THE_CROSSING`` in
    tests/safety_cases.py: catching up across the figure eight's centre, a deaf
    follower drove into the leader, which heard it and stopped).

    The nearest one it brakes for on a fresh broadcast or a sighting is kept in
    ``r.yielding_to`` and broadcast: a follower given way to steps aside
    (:func:`step_aside`), or the two could wait for each other for ever (a follower
    turning after its predecessor towards its own follower; the leader at the
    crossing, the convoy stopped behind it). The robot it gives way to must clear a
    lane ``YIELD_CLEARANCE`` wider before this one drives on: its broadcast position
    is an estimate, and a follower stepping aside just past the lane's edge by its own
    estimate may still stand in it.
    Returns the speed.
    """
    ops, sc = run.ops, run.sc
    safe = sc.followers.safe_distance
    fastest = max(sc.leader.speed, sc.followers.max_speed)
    range_margin = GAP_SIGMAS * sc.sensors.camera_range_std
    heard = ops.no(r.link_off[k])
    x, y, th = ops.split(pose)
    c, s = ops.cos(th), ops.sin(th)
    own_var = position_var(r.est.P_xy())
    capped = v
    closest = ops.fill(math.inf)
    yielding_to = ops.fill(-1, int)
    for other in run.robots:
        if other.index in (r.index, r.index - 1):
            continue
        ox, oy, _ = ops.split(other.message.pose)
        held = r.others.get(other.index, (-math.inf, 0.0, 0.0, False, 0.0))
        standing = stays_put(r, other)
        seen_t, seen_x, seen_y, was_standing, seen_var = r.others[other.index] = ops.where_rows(
            heard, (t, ox, oy, standing, position_var(other.message.P_xy)), held)
        dx, dy = seen_x - x, seen_y - y
        side = dy * c - dx * s
        age = t - seen_t
        fresh = age <= BROADCAST_STALE_AFTER
        lane = ops.where(r.yielding_to == other.index, safe + YIELD_CLEARANCE, safe)  # hysteresis
        # as gap_std for the predecessor: what the two positions may be off, as if independent; the robot
        # may be that much nearer, and that much farther to the side
        std = (own_var + seen_var) ** 0.5
        reach = lane + LANE_SIGMAS * std
        seen, z = r.sightings.get(other.index, (False, None))  # the leader has no camera
        # a hold is a guess of where the robot is now; a sighting measures it
        told = fresh | (was_standing & ops.no(seen))
        in_way = told & (dx * c + dy * s > 0.0) & (side * side < reach * reach)
        distance = ops.hypot(dx, dy) - fastest * ops.where(in_way & fresh, age, 0.0) - GAP_SIGMAS * std
        if z is not None:
            # where the reading puts it, relative to the camera's axis: the robot's true heading
            d, alpha = (ops.where(seen, zi, 0.0) for zi in ops.split(z))
            side_seen, reach_seen = d * ops.sin(alpha), lane + LANE_SIGMAS * reading_std(run, d)
            in_sight = seen & (ops.cos(alpha) > 0.0) & (side_seen * side_seen < reach_seen * reach_seen)
            nearer = in_sight & (ops.no(in_way) | (d - range_margin < distance))
            distance = ops.where(nearer, d - range_margin, distance)
            in_way = in_way | in_sight
        if not ops.any(in_way):
            continue
        limit = ops.safe_speed(v, distance, safe, SAFETY_TIME)
        nearest = in_way & (limit < v) & (distance < closest)
        closest = ops.where(nearest, distance, closest)
        named = fresh | seen
        yielding_to = ops.where(nearest & named, other.index, ops.where(nearest, -1, yielding_to))
        capped = ops.where(in_way, ops.minimum(capped, limit), capped)
    braking = capped < v
    run.event(k, t, r, GIVING_WAY, braking & ops.no(r.giving_way), closest)
    run.event(k, t, r, GIVING_WAY_ENDED, r.giving_way & ops.no(braking), t - r.giving_way_since)
    r.giving_way_since = ops.where(braking & ops.no(r.giving_way), t, r.giving_way_since)
    r.giving_way, r.yielding_to = braking, yielding_to
    return capped


def stays_put(r: _Robot, other: _Robot):
    """Whether ``r``, once it hears no more, holds ``other`` where it last heard it (:func:`give_way`).

    A robot that stood still in that broadcast (its command, sent with its pose)
    may still stand there. So may this robot's own follower, moving or not: it
    keeps its distance to this robot and never reverses, so when this robot
    comes back towards it (its path turns back, the convoy bunched up) it has
    stood still since this robot slowed, or at most followed this robot's own
    trail, where its own stepping aside (:func:`predecessor_coming`) is the
    second guard. A predecessor that lost its radio where its path turns back
    (``DEAF_BACK_AT_ITS_FOLLOWER`` in tests/safety_cases.py) must not steer after
    its own predecessor into the follower it last heard stepping aside, which
    stopped just after.
    """
    return (other.v_cmd <= SAME_POINT) | (other.index == r.index + 1)


def yielded_to(run, r: _Robot, k: int):
    """Whether a robot gives way to this follower (:func:`give_way`), as the latest broadcasts say.

    Each robot broadcasts, with its command, the robot it gives way to; a
    follower that hears one giving way to it keeps that robot's broadcast pose in
    ``r.yielder`` (the first in convoy order, if there are more) and steps aside.
    """
    ops = run.ops
    heard = ops.no(r.link_off[k])
    found = ops.fill(False, bool)
    x, y, th = r.yielder
    for other in run.robots:
        if other is r or not ops.any(other.yielding_to == r.index):
            continue
        now = heard & ops.no(found) & (other.yielding_to == r.index)
        ox, oy, oth = ops.split(other.message.pose)
        x, y, th = ops.where(now, ox, x), ops.where(now, oy, y), ops.where(now, oth, th)
        found = found | now
    r.yielder = (x, y, th)
    return found


def seen_at(run, r: _Robot, pose):
    """Where this step's camera reading puts the predecessor, seen from ``pose``: ``(x, y)``.

    ``x + d cos(theta + alpha)``, ``y + d sin(theta + alpha)`` for a valid reading
    ``(d, alpha)``; ``pose`` itself where the camera saw nothing valid.
    """
    ops = run.ops
    x, y, th = ops.split(pose)
    d, alpha = (ops.where(r.seen, z, 0.0) for z in ops.split(r.z_cam))  # a valid reading only
    return x + d * ops.cos(th + alpha), y + d * ops.sin(th + alpha)


def track_predecessor(run, r: _Robot) -> None:
    """The camera's own track of the predecessor: how it moves, from this follower's readings alone.

    A follower that hears nothing has no broadcast heading of its predecessor, but
    its camera still sees it. Each valid reading puts the predecessor at a point
    of the follower's *dead-reckoned* frame (its pose carried by its own encoders
    alone, ``r.odometry``: no GPS fix, camera update or re-seed moves that frame,
    so a correction of the follower's estimate is not taken for a move of its
    predecessor). Consecutive points give a velocity, ``(q_k - q_{k-1}) / dt``,
    averaged over ``TRACK_TIME``: the mean of the first ones, then an exponential
    average of weight ``dt / TRACK_TIME``. A step without a valid reading starts
    the track afresh. ``r.track`` is ``(qx, qy, vx, vy, readings in a row)``.
    """
    ops, dt = run.ops, run.dt
    v, w = r.est.velocity()
    r.odometry = ops.drive(r.odometry, v, w, dt)
    qx, qy = seen_at(run, r, r.odometry)
    last_x, last_y, vx, vy, n = r.track
    n = ops.where(r.seen, n + 1, 0)
    weight = ops.maximum(dt / TRACK_TIME, 1.0 / ops.maximum(n - 1, 1))
    moved = n >= 2
    vx = ops.where(moved, vx + weight * ((qx - last_x) / dt - vx), 0.0)
    vy = ops.where(moved, vy + weight * ((qy - last_y) / dt - vy), 0.0)
    r.track = (qx, qy, vx, vy, n)


def predecessor_coming(run, r: _Robot, pose, t: float):
    """Whether the predecessor drives at this follower: ``(mask, its pose)`` to step out of its lane.

    Robots that hear this follower give way to it (:func:`give_way`); a predecessor
    whose radio is out does not know it is there, and where its path turns back
    (steering after its own predecessor across a figure eight) it may drive at its
    follower, which cannot reverse out of the way. The follower sees it with its
    camera: the reading puts it relative to this follower (so its position
    estimate's error drops out), and its heading is the one it broadcast while the
    broadcast is fresh, else the heading of the camera's own track of it
    (:func:`track_predecessor`, once it has averaged over ``TRACK_TIME``; a
    follower that hears nothing still sees where its predecessor goes). When this
    follower stands in that lane, ahead of the predecessor and less than
    ``safe_distance + YIELD_CLEARANCE`` to the side (the heading is an estimate),
    while the predecessor moves (its broadcast command, or a track faster than
    ``TRACK_SIGMAS`` times its noise), the follower steps aside
    (:func:`step_aside`) as for a robot that gives way to it.
    """
    ops, msg = run.ops, r.last
    x, y, th = ops.split(pose)
    px, py = seen_at(run, r, pose)
    d = ops.where(r.seen, ops.split(r.z_cam)[0], 0.0)
    told = t - msg.t <= BROADCAST_STALE_AFTER
    _, _, vx, vy, n = r.track
    # the track's speed noise: a reading's position noise (range, and bearing across it) over TRACK_TIME
    noise = TRACK_SIGMAS * reading_std(run, d) / TRACK_TIME
    tracked = (n * run.dt >= TRACK_TIME) & (vx * vx + vy * vy > noise * noise)
    moving = ops.where(told, r.heard_cmd > SAME_POINT, tracked)
    # the track's heading is in the dead-reckoned frame: turned into the frame of ``pose``
    p_th = ops.where(told, ops.split(msg.pose)[2], th + ops.atan2(vy, vx) - ops.split(r.odometry)[2])
    c, s = ops.cos(p_th), ops.sin(p_th)
    ahead, side = (x - px) * c + (y - py) * s, (y - py) * c - (x - px) * s
    lane = run.sc.followers.safe_distance + YIELD_CLEARANCE
    coming = r.seen & moving & (ahead > 0.0) & (side * side < lane * lane)
    return coming, (px, py, p_th)


def step_aside(run, yielder, pose):
    """Out of another robot's lane: ``(heading error, speed)`` to drive square to its heading.

    When a robot gives way to a follower (the follower stands in the lane the robot
    must drive into, :func:`give_way`), the follower turns to a right angle with
    that robot's broadcast heading (``yielder``, a pose), towards the side of the
    lane it is on already, and drives off at ``STEP_ASIDE_SPEED`` (turning on the
    spot while it points more than 45 degrees off). Once it is out of the lane the
    robot drives past, and the follower falls in behind its predecessor again.
    """
    ops = run.ops
    px, py, p_th = yielder
    x, y, th = ops.split(pose)
    side = (y - py) * ops.cos(p_th) - (x - px) * ops.sin(p_th)
    error = ops.wrap_angle(p_th + ops.where(side < 0.0, -0.5, 0.5) * math.pi - th)
    return error, ops.where(error * error < (0.25 * math.pi) ** 2, STEP_ASIDE_SPEED * ops.cos(error), 0.0)


def watch_predecessor(run, r: _Robot, k: int, t: float) -> None:
    """Blind and deaf: no fresh broadcast and no camera reading of the predecessor (``"camera"`` policy).

    The follower cannot know where its predecessor is, so :func:`safety_layer`
    brings it to a stop within ``BLIND_STOP_TIME`` (``blind_stop``); it drives on
    as soon as either a fresh broadcast or a camera reading comes back
    (``blind_stop_ended``, with how long it lasted).
    """
    ops = run.ops
    blind = (t - r.last.t > BROADCAST_STALE_AFTER) & ops.no(r.seen)
    run.event(k, t, r, BLIND_STOP, blind & ops.no(r.blind))
    run.event(k, t, r, BLIND_ENDED, r.blind & ops.no(blind), t - r.blind_since)
    r.blind_since = ops.where(blind & ops.no(r.blind), t, r.blind_since)
    r.blind = blind


def referee(run, r: _Robot, k: int, t: float, prev: _Robot) -> None:
    """The simulator's own check, on the truth (no robot sees it): the true gap against the safe distance."""
    ops = run.ops
    x, y, _ = ops.split(r.truth)
    px, py, _ = ops.split(prev.truth)
    gap = ops.hypot(px - x, py - y)
    below = gap < run.sc.followers.safe_distance
    run.event(k, t, r, SAFE_VIOLATED, below & ops.no(r.violated), gap)
    run.event(k, t, r, SAFE_RESTORED, r.violated & ops.no(below), t - r.violated_since)
    r.violated_since = ops.where(below & ops.no(r.violated), t, r.violated_since)
    r.violated = below


def estimate(run, r: _Robot, k: int, t: float, prev: _Robot | None) -> None:
    """One robot's sensing and estimation at step ``k``, in order: the referee's look at the true gap,
    encoders, GPS, link, camera, whether the follower has lost its predecessor, broadcast."""
    ops = run.ops
    if prev is not None:
        referee(run, r, k, t, prev)
    z_enc = sense_encoders(run, r, k, t)
    z_gps, gps_nis, gps_mode = run.nan2, ops.fill(math.nan), GPS_NONE
    if r.has_gps:
        z_gps, gps_nis, gps_mode = sense_gps(run, r, k, t)
    z_cam, cam_nis, link_mode = run.nan2, ops.fill(math.nan), LINK_NONE
    if prev is not None:
        msg = prev.message
        fresh, link_mode = listen(run, r, k, t, msg)
        z_cam, cam_nis = sense_camera(run, r, k, t, prev, msg, fresh)
        if run.camera_policy:
            sense_robots(run, r, k)
            watch_predecessor(run, r, k, t)
            track_predecessor(run, r)
    r.message = broadcast(run, r, t)
    ops.write(k, r, SENSED, (ops.steps(z_gps), ops.steps(z_enc), ops.steps(z_cam), gps_mode, link_mode,
                             gps_nis, cam_nis))


def control(run, r: _Robot, t: float, prev: _Robot | None):
    """One robot's command ``(v, omega)`` from its estimates only, and the truth moving with it (Eq. 2).

    Robots decide in convoy order, so a follower's predecessor has decided its
    command already: the command is the second part of the predecessor's
    broadcast, sent with the first and lost with it (a follower that received
    this step's broadcast hears this step's command; one that did not keeps the
    last it heard).
    """
    ops, sc = run.ops, run.sc
    rob = sc.robot
    filtered = sc.estimator.controller_input == "filtered"
    pose = r.filtered if filtered else r.est.pose()
    if prev is None:
        v, w = steer_leader(run, r, pose)
    else:
        r.heard_cmd = ops.where(r.fresh, prev.v_cmd, r.heard_cmd)
        r.make_way = yielded_to(run, r, run.k)
        if run.camera_policy:
            coming, ahead_of = predecessor_coming(run, r, pose, t)
            r.yielder = ops.where_rows(coming & ops.no(r.make_way), ahead_of, r.yielder)
            r.make_way = r.make_way | coming
        v, w = steer_follower(run, r, pose, t, filtered)
    v, w = ops.command(v, w)
    r.v_cmd = v
    r.wheels = ops.pair(*ops.body_to_wheel(v, w, rob.wheel_radius, rob.wheel_base))
    ops.write(run.k, r, MOVED, (r.truth, r.est.pose(), r.filtered, r.est.cov(), ops.pair(v, w)))
    # Eq. (2): the truth moves with the true wheel speeds, nothing else
    r.truth = ops.drive(r.truth, v, w, run.dt)


# --------------------------------------------------------------------- the textbook filters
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


class _TextbookEKF:
    """A robot's filter written with the textbook functions of :mod:`lfteach.ekf` and :mod:`lfteach.crosscov`.

    The updates (GPS, camera, the consider update), the re-seed and the
    cross-covariance bookkeeping for any state that starts with ``[x, y, theta]``;
    the prediction is the design's (:class:`_TextbookPoseEKF`, :class:`_AugmentedEKF`).
    ``M`` and ``N`` are this step's error transition (:mod:`lfteach.crosscov`).
    """

    def __init__(self, x, P):
        self.x, self.P = x, P
        n = x.size
        self.M, self.N = np.eye(n), None

    def gps(self, z, fuse, R, gate, gate1):
        Rm = np.array([[R[0], R[1]], [R[1], R[2]]])
        u = _update(self.x, self.P, np.asarray(z, dtype=float), gps_model, gps_jacobian, Rm)
        if u is None:
            return math.nan, False
        ok = bool(u.accepted) and u.dof > 0 and u.nis <= (gate if u.dof == 2 else gate1)
        if ok:
            self.x, self.P = u.x, u.P
            self.M = (np.eye(self.x.size) - u.K @ gps_jacobian(self.x)) @ self.M
        return (float(u.nis) if u.dof else math.nan), ok

    def camera(self, z, lead_xy, R, lead_P_xy, gate, fuse):
        lxy = np.asarray(lead_xy, dtype=float)
        if math.hypot(lxy[0] - self.x[0], lxy[1] - self.x[1]) < SAME_POINT:
            return math.nan, False
        # erratum 6: the predecessor's position covariance joins the camera noise
        Pl = np.array([[lead_P_xy[0], lead_P_xy[1]], [lead_P_xy[1], lead_P_xy[2]]])
        Rm = camera_effective_noise(self.x, lxy, np.diag(R), Pl)
        u = _update(self.x, self.P, np.asarray(z, dtype=float), camera_model, camera_jacobian, Rm,
                    args=(lxy,), residual=camera_residual)
        if u is None:
            return math.nan, False
        ok = bool(u.accepted) and u.dof == 2 and u.nis <= gate
        if ok:
            self.x, self.P = u.x, u.P
        return (float(u.nis) if u.dof else math.nan), ok

    def camera_consider(self, z, lead_xy, R, lead_P, C, gate, fuse):
        lxy = np.asarray(lead_xy, dtype=float)
        lead_P = np.asarray(lead_P, dtype=float).reshape(self.P.shape)
        C = limit_cross(np.asarray(C, dtype=float).reshape(self.P.shape), self.P, lead_P)
        if math.hypot(lxy[0] - self.x[0], lxy[1] - self.x[1]) < SAME_POINT:
            return math.nan, False, None, None, None
        n = self.x.size

        def J(x, lead):
            out = np.zeros((2, n))
            out[:, :2] = camera_jacobian_leader(x, lead)
            return out

        try:
            c = consider_update(self.x, self.P, C, np.asarray(z, dtype=float), camera_model, camera_jacobian,
                                J, np.diag(R), lead_P, args=(lxy,), residual=camera_residual)
        except SingularInnovationError:  # as _update
            return math.nan, False, None, None, None
        u = c.update
        if not (bool(u.accepted) and u.dof == 2 and u.nis <= gate):
            return (float(u.nis) if u.dof else math.nan), False, None, None, None
        KJ = u.K @ J(self.x, lxy)
        self.x, self.P = u.x, u.P
        self.M, self.N = c.A @ self.M, -KJ
        return float(u.nis), True, c.A, KJ, c.C

    def cross_predict(self, cross, relay):
        return predict_cross(self.M, [np.asarray(c, dtype=float).reshape(self.P.shape) for c in cross],
                             [None if tr is None else tuple(None if m is None else
                                                            np.asarray(m, dtype=float).reshape(self.P.shape)
                                                            for m in tr) for tr in relay])

    def cross_update(self, A, KJ, T, predecessor_cross, predecessor_last):
        shape = self.P.shape
        return update_cross(A, KJ, T, [np.asarray(c, dtype=float).reshape(shape) for c in predecessor_cross],
                            np.asarray(predecessor_last, dtype=float).reshape(shape))

    def reseed(self, where, xy, var, heading_var=None, forget=False):
        keep = np.ones(self.x.size)
        keep[:2] = 0.0
        self.M = np.diag(keep) @ self.M
        self.x = self.x.copy()
        self.x[:2] = xy
        self.P = self.P.copy()
        self.P[:2, :] = 0.0
        self.P[:, :2] = 0.0
        self.P[0, 0] = self.P[1, 1] = var
        if heading_var is not None:
            self.P[2, :] = self.P[:, 2] = 0.0
            self.P[2, 2] = heading_var
        if forget:
            self.N = None

    def zero_cross(self):
        return np.zeros(self.P.shape)

    def pose(self):
        return (float(self.x[0]), float(self.x[1]), float(self.x[2]))

    def cov(self):
        return tuple(float(v) for v in self.P[:3, :3].ravel())

    def P_xy(self):
        return (float(self.P[0, 0]), float(self.P[0, 1]), float(self.P[1, 1]))

    def heading_var(self):
        return float(self.P[2, 2])


class _TextbookPoseEKF(_TextbookEKF):
    """Design (a) of erratum 2 on the textbook functions: the reference the engine's filter is held to.

    The measured wheel speeds are the input of Eq. (2), their noise enters as
    ``V M V^T`` (:func:`lfteach.sensors.encoder_process_noise`) beside ``Q0``.
    """

    def __init__(self, x0, P0, Q0, wheel_radius, wheel_base, encoder_var, track=True):
        super().__init__(np.array(x0, dtype=float), np.asarray(P0, dtype=float).copy())
        self.Q0 = np.asarray(Q0, dtype=float)
        self.r, self.b, self.var = wheel_radius, wheel_base, encoder_var
        self.u = np.zeros(2)

    def predict(self, wheels, dt, var_scale):
        self.u = u = np.asarray(wheel_to_body(wheels[0], wheels[1], self.r, self.b), dtype=float)
        Q = self.Q0 + encoder_process_noise(self.x, dt, self.r, self.b, math.sqrt(self.var * var_scale))
        self.M, self.N = unicycle_jacobian_x(self.x, u, dt), None
        self.x, self.P = ekf_predict(self.x, self.P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))

    def velocity(self):
        return float(self.u[0]), float(self.u[1])


class _AugmentedEKF(_TextbookEKF):
    """Design (b) of erratum 2: ``[x, y, theta, v, omega]``, the encoders fused as a measurement."""

    def __init__(self, x0, P0, Q, wheel_radius, wheel_base, encoder_var, track=True):
        super().__init__(np.array([*x0, 0.0, 0.0], dtype=float), np.asarray(P0, dtype=float).copy())
        self.Q = np.asarray(Q, dtype=float)
        self.r, self.b = wheel_radius, wheel_base
        self.R_enc = np.eye(2) * encoder_var

    def predict(self, wheels, dt, var_scale):
        # The readings are the wheel speeds of the step just driven: fuse them into
        # [v, omega] first, then move the pose with them (fusing after the motion
        # would use them one step late).
        u = _update(self.x, self.P, np.asarray(wheels, dtype=float), encoder_model, encoder_jacobian,
                    self.R_enc * var_scale, args=(self.r, self.b))
        A = np.eye(5)
        if u is not None and u.accepted:
            self.x, self.P = u.x, u.P
            A = A - u.K @ encoder_jacobian(self.x, self.r, self.b)
        self.M, self.N = unicycle_cv_jacobian(self.x, dt) @ A, None
        self.x, self.P = ekf_predict(self.x, self.P, unicycle_cv_step, unicycle_cv_jacobian, self.Q,
                                     args=(dt,))

    def velocity(self):
        return float(self.x[3]), float(self.x[4])


class Reference(Textbook, Single):
    """The backend of the readable reference: one run on the textbook's own functions.

    Every sensor reader, monitor, controller (:class:`lfteach._engine.textbook.Textbook`)
    and the pose filter (:class:`_TextbookPoseEKF`, on :mod:`lfteach.ekf` and
    :mod:`lfteach.crosscov`) is the one the notebooks teach; only the bookkeeping
    of one run (floats, events, logs) is :class:`lfteach._engine.single.Single`'s.
    ``Run(scenario, seed, [()], Reference()).run().result()`` is the run
    :func:`simulate` gives, computed the slow, plain way; the tests hold the two
    equal (``tests/test_system.py``).
    """

    pose_filter = _TextbookPoseEKF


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


def check_seed(seed) -> tuple[int, tuple[int, ...]]:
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
    textbook: bool = False,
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
    textbook : bool, optional
        True: run the same step on the textbook's own functions (every reader,
        monitor, controller and the EKF of :mod:`lfteach.ekf`; :class:`Reference`),
        about ten times slower. The result is the same run to round-off: the
        default computes it with the private engine's twins of those functions,
        and the tests hold the two equal.

    Returns
    -------
    SimResult
        Time-first arrays for every robot, the event list and the scenario.

    Raises
    ------
    ValueError
        If ``seed`` is not a non-negative integer, ``scenario`` is not a Scenario
        or ``textbook`` not a bool.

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
    seed, key = (scenario.simulation.seed, ()) if seed is None else check_seed(seed)
    if not isinstance(textbook, bool | np.bool_):
        raise ValueError(f"textbook must be True or False, got {textbook!r}")
    return Run(scenario, seed, [key], Reference() if textbook else Single()).run(progress).result()




# --------------------------------------------------------------------- a run
def _scripted(sc: Scenario, t: np.ndarray) -> tuple[dict, list]:
    """The scripted faults as per-step masks ``{(kind, robot): (N,) bool}``, and their events."""
    masks, events = {}, []
    for f in sc.faults:
        if f.start > t[-1] + CLOCK_TOLERANCE:  # after the end of this run: nothing happens
            continue
        m = masks.setdefault((f.kind, f.robot), np.zeros(t.size, dtype=bool))
        m |= f.active(t)
        what = f"{f.kind} scripted from {f.start:g} s to {f.end:g} s"
        events.append(Event(float(f.start), f.robot, "fault_start", what))
        if f.end <= t[-1] + CLOCK_TOLERANCE:
            events.append(Event(float(f.end), f.robot, "fault_end", what))
    return masks, events


class Run:
    """The state of one run, or of a batch of runs, and the time loop (:meth:`run`).

    ``ops`` is the array backend: :class:`lfteach._engine.single.Single` (one run,
    ``keys`` one spawn key) or :class:`lfteach._engine.batch.Batch` (a run per key).
    ``filters`` makes each robot's filter: the engine's for the default design, the
    textbook's (:class:`_TextbookPoseEKF`) for the reference run.
    """

    def __init__(self, sc: Scenario, seed: int, keys: list, ops, pose_filter=None):
        self.sc, self.seed, self.keys, self.ops = sc, seed, keys, ops
        sim, rob, sen, est, fol = sc.simulation, sc.robot, sc.sensors, sc.estimator, sc.followers
        self.dt, self.N = sim.dt, sim.n_steps + 1
        self.t = np.arange(self.N) * self.dt
        self.names = sc.robot_names
        self.tracked = est.cross_covariance == "tracked"
        self.camera_policy = fol.link_loss_policy == "camera"
        self.gate2, self.gate1 = (_gate(est.gate_probability, dof) for dof in (2, 1))
        self.R_gps = (sen.gps_noise_std**2, 0.0, sen.gps_noise_std**2)
        self.R_cam = (sen.camera_range_std**2, sen.camera_bearing_std**2)
        self.pid_cfg = replace(distance_keeping_config(fol.max_speed), kp=fol.kp, ki=fol.ki, kd=fol.kd)
        self.nan2 = (math.nan, math.nan)
        self.k = 0
        masks, self.scripted_events = _scripted(sc, self.t)
        none = np.zeros(self.N, dtype=bool)
        p_std = np.array([est.initial_position_std, est.initial_position_std, est.initial_heading_std])
        enc_var = sen.encoder_noise_std**2
        R = len(self.names)
        streams = [robot_streams(seed, key, R) for key in keys]
        self.robots: list[_Robot] = []
        for i, (name, pose) in enumerate(zip(self.names, _initial_poses(sc), strict=True)):
            rngs = [s[i] for s in streams]
            has_gps = i == 0 or fol.gps
            # the draws made before the first step: the initial error, the random outages and drops
            init = ops.gather([g["init"].standard_normal(3) for g in rngs])
            gps_off = ops.gather_steps([
                outage_mask_bursty(self.N, self.dt, sen.gps_outage_probability, sen.gps_outage_mean_duration,
                                   g["gps_outages"]) if has_gps and sen.gps_outage_probability > 0 else none
                for g in rngs], masks.get(("gps_outage", name), none))
            link_off = ops.gather_steps([
                outage_mask_independent(self.N, sen.comm_drop_probability, g["link"])
                if i > 0 and sen.comm_drop_probability > 0 else none
                for g in rngs], masks.get(("comm_loss", name), none))
            truth = ops.poses(np.broadcast_to(np.array(pose), init.shape))
            x0 = np.array(pose) + p_std * init
            x0[..., 2] = wrap_angle(x0[..., 2])
            if est.encoder_design == "input":
                P0 = np.diag(np.square(p_std))
                Q0 = np.diag([est.process_position_std**2] * 2 + [est.process_heading_std**2])
                make = pose_filter or ops.pose_filter
                ekf = make(ops.poses(x0), P0, Q0, rob.wheel_radius, rob.wheel_base, enc_var,
                           track=self.tracked)
            else:
                P0 = np.diag([*np.square(p_std), 0.1**2, 0.1**2])
                Q = np.diag([est.process_position_std**2] * 2 + [est.process_heading_std**2,
                                                                 est.process_speed_std**2,
                                                                 est.process_yaw_rate_std**2])
                ekf = _AugmentedEKF(ops.poses(x0), P0, Q, rob.wheel_radius, rob.wheel_base, enc_var)
            zero = ops.fill(0.0)
            r = _Robot(
                name=name, index=i, has_gps=has_gps, est=ekf, truth=truth, filtered=ops.poses(x0),
                rngs=rngs[0] if ops.single else None,
                noise=None if ops.single else ops.predraw(rngs, has_gps, i > 0, self.N,
                                                          R - 2 if i > 0 and self.camera_policy else 0),
                gps_off=gps_off, link_off=link_off,
                camera_off=masks.get(("camera_loss", name), none).tolist(),
                wheels=ops.pair(zero, zero),
                hold=hold_init(ops.pair(zero, zero))._replace(time_invalid=zero),
                enc_fault=ops.fill(False, bool), gps_was_ok=ops.fill(True, bool),
                rejections=ops.fill(0, int), cam_rejections=ops.fill(0, int), progress=zero,
                z_cam=ops.pair(ops.fill(math.nan), ops.fill(math.nan)), seen=ops.fill(False, bool),
                v_cmd=zero, blind=ops.fill(False, bool), blind_since=zero, violated=ops.fill(False, bool),
                violated_since=zero, giving_way=ops.fill(False, bool), giving_way_since=zero,
                yielding_to=ops.fill(-1, int), make_way=ops.fill(False, bool), yielder=(zero, zero, zero),
                odometry=ops.poses(x0), track=(zero, zero, zero, zero, ops.fill(0, int)),
            )
            if has_gps:
                r.gps_mon = gps_monitor_init(0.0)._replace(t_last_valid=zero,
                                                           persistent=ops.fill(False, bool))
            if i > 0:
                r.link_mon = link_monitor_init(0.0)._replace(t_last_message=zero,
                                                             last_message_stamp=ops.fill(-math.inf),
                                                             dead_reckoning=ops.fill(False, bool))
                r.pid = PIDState(*(ops.fill(v) for v in pid_init(self.pid_cfg)))
                r.cross = tuple(ekf.zero_cross() for _ in range(i))
                r.relay = (ops.no_transition(ekf),) * i
            self.robots.append(r)
        ops.start_log(self.N, R)
        ops.describe = self._text
        #: ``event(k, t, robot, code, mask, value=None)``: record event ``code`` of ``robot`` wherever
        #: ``mask`` holds, ``value`` the number in its text (:data:`EVENT_CODES`)
        self.event = ops.record

    def _text(self, code, value):
        return event_text(code, value, self.sc.estimator.reseed_after_rejections)

    def _start(self, r: _Robot, t: float, prev: _Robot | None):
        """Step 0: the initial belief is broadcast, nothing is measured."""
        ops = self.ops
        pose = r.est.pose()
        v, w = r.est.velocity()
        if self.tracked:
            r.message = Message(t, pose, r.filtered, v, w, r.est.P_xy(), r.est.P, r.est.M, r.est.N, r.relay,
                                tuple(r.cross))
        else:
            r.message = Message(t, pose, r.filtered, v, w, r.est.P_xy())
        if prev is not None:
            r.last, r.fresh = prev.message, ops.fill(True, bool)
        ops.write(0, r, SENSED, (self.nan2, self.nan2, self.nan2, GPS_OK if r.has_gps else GPS_NONE,
                                 LINK_OK if r.index else LINK_NONE, math.nan, math.nan))

    def run(self, progress=None) -> Run:
        """The time loop: every robot senses and estimates (leader first), then every robot moves."""
        every = self.ops.progress_every
        for k in range(self.N):
            self.k = k
            t = k * self.dt
            prev = None
            for r in self.robots:
                if k > 0:
                    estimate(self, r, k, t, prev)
                else:
                    self._start(r, t, prev)
                prev = r
            prev = None
            for r in self.robots:
                control(self, r, t, prev)
                prev = r
            if progress is not None and k and k % every == 0:
                progress(every)
        if progress is not None and (self.N - 1) % every:
            progress((self.N - 1) % every)
        return self

    def result(self) -> SimResult:
        """One run's :class:`lfteach.result.SimResult`."""
        N, R = self.N, len(self.robots)
        log = {}
        for names, rows in self.ops.log.items():
            log.update(zip(names, zip(*rows, strict=True), strict=True))

        def arr(key, *shape, dtype=float):
            return np.array(log[key], dtype=dtype).reshape(N, R, *shape)

        events = tuple(sorted([*self.scripted_events, *self.ops.events], key=lambda e: e.t))
        return SimResult(
            t=self.t.copy(), robots=self.names, truth=arr("truth", 3), estimate=arr("estimate", 3),
            filtered=arr("filtered", 3), covariance=arr("covariance", 3, 3), gps=arr("gps", 2),
            encoders=arr("encoders", 2), camera=arr("camera", 2), gps_mode=arr("gps_mode", dtype=np.int8),
            link_mode=arr("link_mode", dtype=np.int8), commands=arr("commands", 2), gps_nis=arr("gps_nis"),
            camera_nis=arr("camera_nis"), path=np.asarray(self.sc.path.points, dtype=float),
            desired_distance=self.sc.followers.desired_distance, dt=self.dt, seed=self.seed, events=events,
            scenario=self.sc.to_dict(), spawn_key=self.keys[0],
        )
