"""Computations behind notebook 11 (follower signal shortage): a follower behind a turning leader.

The paper's followers fall back on dead reckoning when their predecessor has
been silent for 5 s (§VIII). What the follower does with its camera in the
meantime matters more than the timeout: its camera still sees the leader, but
the *position* it needs to turn a range and bearing into its own position comes
from the leader's broadcasts, and the last one grows older every step.

:func:`stale_link_runs` runs one small scenario for three policies at once, on
the same noise (a paired comparison):

``"exact"``
    fuse the camera against the leader's last broadcast position, carried
    forward with its last velocity, as if it were exact (``R = R_cam``): the
    paper's camera update of Eqs. (14)-(21) taken literally;
``"fold"``
    fold the broadcast covariance into the camera noise, ``R_eff = R_cam + J_l
    P_l J_l^T`` (erratum 6, :func:`lfteach.sensors.camera_effective_noise`),
    with ``P_l`` grown by ``(speed_std * age)**2`` per axis while the message
    is old;
``"skip"``
    the same as ``"fold"`` for a fresh message, but no camera update at all
    while the message is stale: the follower dead reckons on its encoders.

:func:`extrapolate_last_velocity` is the "last known valid velocity" of §VIII:
the predecessor's last pose carried forward in a straight line, and
:func:`draw_policies` draws the three policies' errors and NEES (the notebook's
figure and its widget's). What the follower *does* during the silence, the
steering and the safety layer, is notebook 11b's (:mod:`lfteach.lessons.safety`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach import ekf, outages, sensors
from lfteach._validate import check_count, check_nonnegative, check_positive
from lfteach.angles import angle_diff
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step
from lfteach.lessons.outages import quiet_logs

__all__ = [
    "POLICIES",
    "POLICY_COLORS",
    "POLICY_LABELS",
    "StaleLinkRuns",
    "draw_policies",
    "extrapolate_last_velocity",
    "stale_link_runs",
]

#: The three ways of using the camera while the predecessor's message is stale.
POLICIES = ("exact", "fold", "skip")
#: Labels for figures and tables.
POLICY_LABELS = {
    "exact": "stale position fused as exact",
    "fold": "its covariance folded into R",
    "skip": "camera not fused while stale",
}
#: Their colours in the figures.
POLICY_COLORS = {"exact": "tab:red", "fold": "tab:orange", "skip": "tab:green"}

# The scenario: the default scenario's robot, sensors and estimator tuning.
_R_WHEEL, _B_WHEEL = 0.05, 0.30
_U = (1.0, 0.1)                      # m/s, rad/s: both robots on a 10 m circle
_LAG_STEPS = 30                      # the follower drives the leader's path 3 s (3 m) later
_ENC_STD, _GPS_STD = 0.05, 0.5       # rad/s, m
_R_CAM = sensors.noise_covariance(0.05, np.radians(1.0))
_Q0 = np.diag([0.01**2, 0.01**2, 0.002**2])
_P0 = np.diag([0.5**2, 0.5**2, 0.05**2])


def extrapolate_last_velocity(pose, speed, age):
    """Where a robot would be after ``age`` seconds at its last speed and heading.

    Dead reckoning of the predecessor with its "last known valid velocity"
    (§VIII): a straight line, ``[x + v age cos(theta), y + v age sin(theta)]``.
    It ignores any turn, so its error grows with the age of the message.

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        Last broadcast pose ``[x, y, theta]`` (m, m, rad).
    speed : float or array_like, shape (...)
        Last broadcast speed, m/s.
    age : float or array_like, shape (...)
        Seconds since the broadcast, >= 0.

    Returns
    -------
    ndarray, shape (..., 2)
        Extrapolated position, m.

    Examples
    --------
    >>> extrapolate_last_velocity([0.0, 0.0, np.pi / 2], 1.0, 3.0).round(12)
    array([0., 3.])
    """
    p = np.asarray(pose, dtype=float)
    v = np.asarray(speed, dtype=float)
    a = np.asarray(age, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"pose must have shape (..., 3), got {p.shape}")
    if not (np.isfinite(p).all() and np.isfinite(v).all() and np.isfinite(a).all()):
        raise ValueError("pose, speed and age must be finite")
    if (a < 0).any():
        raise ValueError(f"age must be >= 0, got {age!r}")
    th = p[..., 2]
    return np.stack([p[..., 0] + v * a * np.cos(th), p[..., 1] + v * a * np.sin(th)], axis=-1)


class StaleLinkRuns(NamedTuple):
    """Result of :func:`stale_link_runs`: three policies on the same runs.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Step times, s.
    policies : tuple of str
        :data:`POLICIES`, the order of the first axis below.
    lost : ndarray of bool, shape (N,)
        True where no message arrived (the scripted link loss).
    dead_reckoning : ndarray of bool, shape (N,)
        The link monitor's mode (§VIII): True once 5 s of silence have passed.
    message_age : ndarray, shape (N,)
        Age of the newest accepted message, s.
    rms_error : ndarray, shape (3, N)
        RMS over the runs of the follower's position error, m.
    predicted_std : ndarray, shape (3, N)
        ``sqrt(P_xx + P_yy)`` averaged over the runs, m.
    nees : ndarray, shape (3, N)
        NEES ``e^T P^-1 e`` (3 states, heading wrapped) averaged over the runs.
    anees : dict of str to float
        Mean of ``nees`` over the loss window, per policy (3 for a consistent filter).
    rms_at_loss_end : dict of str to float
        ``rms_error`` at the last step of the loss, m.
    extrapolation_error : ndarray, shape (N,)
        RMS over the runs of the distance between the leader's true position
        and the one the follower uses (fresh or extrapolated), m.
    comm_lost_at, comm_restored_at : float
        Times of the monitor's events, s (NaN if none).
    """

    t: np.ndarray
    policies: tuple
    lost: np.ndarray
    dead_reckoning: np.ndarray
    message_age: np.ndarray
    rms_error: np.ndarray
    predicted_std: np.ndarray
    nees: np.ndarray
    anees: dict
    rms_at_loss_end: dict
    extrapolation_error: np.ndarray
    comm_lost_at: float
    comm_restored_at: float


def _circle_truth(n: int, dt: float) -> np.ndarray:
    """Leader poses for steps -LAG..n on the circle, by Eq. (2) from (25, 15, 0)."""
    x = np.array([25.0, 15.0, 0.0])
    out = np.empty((n + _LAG_STEPS + 1, 3))
    for k in range(out.shape[0]):
        out[k] = x
        x = unicycle_step(x, _U, dt)
    return out


def _odometry(wheels, rng) -> np.ndarray:
    """Encoder readings of the true wheel speeds, as ``[v, omega]`` (erratum 2, design a)."""
    z = sensors.read_encoders(wheels, rng, noise_std=_ENC_STD)
    return sensors.encoder_to_body(z, _R_WHEEL, _B_WHEEL)


def stale_link_runs(
    loss_duration: float = 20.0,
    *,
    loss_start: float = 10.0,
    recovery: float = 10.0,
    n_runs: int = 10,
    speed_std: float = 0.1,
    timeout: float = outages.PAPER_LINK_TIMEOUT,
    dt: float = 0.1,
    seed: int = 0,
) -> StaleLinkRuns:
    """A follower 3 m behind a leader on a 10 m circle loses the link; three camera policies.

    Both robots drive at 1 m/s and 0.1 rad/s; the follower drives the leader's
    path 3 s later. The leader's EKF fuses GPS (0.5 m) at every step and
    broadcasts its pose, speed and covariance each step; from ``loss_start``
    for ``loss_duration`` seconds no message arrives. The follower has no GPS:
    its EKF predicts with its encoders and fuses its camera's range and bearing
    to the leader (0.05 m, 1 degree) against the leader's broadcast position,
    fresh or carried forward with :func:`extrapolate_last_velocity`, in the way
    each policy of :data:`POLICIES` says. The link monitor of §VIII
    (:func:`lfteach.outages.link_monitor_step`) records when the follower
    notices (its log messages are silenced, so a widget that re-runs this
    stays quiet; the times are in the result). Robot, sensors and tuning
    are the default scenario's; there is no gate, so each policy shows what
    its arithmetic does.

    Parameters
    ----------
    loss_duration : float, optional
        Length of the link loss, s, >= 0 (0: no loss).
    loss_start : float, optional
        Start of the loss, s, >= 0.
    recovery : float, optional
        Seconds simulated after the loss, >= 0.
    n_runs : int, optional
        Independent runs (noise and initial errors), >= 1.
    speed_std : float, optional
        Uncertainty of the broadcast speed, m/s, >= 0: the ``"fold"`` policy
        grows the stale covariance by ``(speed_std * age)**2`` per axis.
    timeout : float, optional
        Link timeout, s, > 0 (paper: 5 s).
    dt : float, optional
        Step length, s, > 0.
    seed : int, optional
        Seed of ``numpy.random.default_rng``, >= 0.

    Returns
    -------
    StaleLinkRuns

    Examples
    --------
    >>> res = stale_link_runs(10.0, loss_start=5.0, recovery=2.0, n_runs=4, seed=1)
    >>> res.rms_error.shape, round(res.comm_lost_at, 1), round(res.comm_restored_at, 1)
    ((3, 170), 9.9, 15.0)
    >>> bool(res.rms_at_loss_end["exact"] > res.rms_at_loss_end["skip"])
    True
    """
    length = check_nonnegative("loss_duration", loss_duration)
    start = check_nonnegative("loss_start", loss_start)
    after = check_nonnegative("recovery", recovery)
    n_runs = check_count("n_runs", n_runs, 1)
    speed_var = check_nonnegative("speed_std", speed_std) ** 2
    timeout = check_positive("timeout", timeout)
    dt = check_positive("dt", dt)
    rng = np.random.default_rng(check_count("seed", seed))
    n = max(1, round((start + length + after) / dt))
    ts = dt * np.arange(1, n + 1)
    lost = (outages.scripted_outage_active(ts, [(start, start + length)]) if length > 0
            else np.zeros(n, dtype=bool))

    path = _circle_truth(n, dt)                  # leader at step k: path[k + LAG]
    wheels = np.broadcast_to(body_to_wheel(*_U, _R_WHEEL, _B_WHEEL), (n_runs, 2))
    sd0 = np.sqrt(np.diag(_P0))
    # leader: batch (n_runs,); follower: batch (3 policies, n_runs)
    xl = path[_LAG_STEPS] + rng.standard_normal((n_runs, 3)) * sd0
    Pl = np.broadcast_to(_P0, (n_runs, 3, 3)).copy()
    xf = np.broadcast_to(path[0] + rng.standard_normal((n_runs, 3)) * sd0, (3, n_runs, 3)).copy()
    Pf = np.broadcast_to(_P0, (3, n_runs, 3, 3)).copy()
    R_gps = sensors.noise_covariance(_GPS_STD, _GPS_STD)
    # the last message the follower accepted: time, pose, speed, position covariance
    msg_t, msg_pose, msg_v, msg_P = 0.0, xl.copy(), np.zeros(n_runs), Pl[:, :2, :2].copy()
    monitor = outages.link_monitor_init(0.0)
    rms = np.empty((3, n))
    std = np.empty((3, n))
    nees = np.empty((3, n))
    ext_err = np.empty(n)
    dr = np.zeros(n, dtype=bool)
    age = np.empty(n)
    lost_at = restored_at = float("nan")
    with quiet_logs():  # the monitor's events are returned; no warning on every re-run
        for k, t in enumerate(ts.tolist()):
            lead_true, foll_true = path[k + 1 + _LAG_STEPS], path[k + 1]
            # both robots predict with their encoders, in one batch: the leader first,
            # then the follower of each policy (the same readings for every policy)
            u_l = _odometry(wheels, rng)
            u_f = _odometry(wheels, rng)
            x4 = np.concatenate([xl[None], xf])
            u4 = np.concatenate([u_l[None], np.broadcast_to(u_f, (3, n_runs, 2))])
            Q = sensors.encoder_process_noise(x4, dt, _R_WHEEL, _B_WHEEL, _ENC_STD) + _Q0
            x4, P4 = ekf.predict(x4, np.concatenate([Pl[None], Pf]), unicycle_step, unicycle_jacobian_x, Q,
                                 args=(u4, dt))
            xf, Pf = x4[1:], P4[1:]
            # the leader fuses GPS at every step
            z = sensors.read_gps(np.broadcast_to(lead_true, (n_runs, 3)), rng, noise_std=_GPS_STD)
            xl, Pl = ekf.update(x4[0], P4[0], z, sensors.gps_model, sensors.gps_jacobian, R_gps)[:2]
            # the link (§VIII): a message this step unless it is lost
            monitor, status = outages.link_monitor_step(monitor, t, None if lost[k] else t, timeout)
            if status.accepted:
                msg_t, msg_pose, msg_v, msg_P = t, xl.copy(), u_l[:, 0].copy(), Pl[:, :2, :2].copy()
            if status.event == "comm_lost" and np.isnan(lost_at):
                lost_at = t
            elif status.event == "comm_restored" and np.isnan(restored_at):
                restored_at = t
            dr[k], age[k] = status.mode == "dead_reckoning", t - msg_t
            fresh = status.accepted
            lead_xy = extrapolate_last_velocity(msg_pose, msg_v, age[k])
            ext_err[k] = np.sqrt(np.mean(np.sum((lead_xy - lead_true[:2]) ** 2, axis=-1)))
            P_used = msg_P + np.eye(2) * speed_var * age[k] ** 2
            # the camera sees the true leader; each policy decides what to fuse it against
            zc = sensors.read_camera(np.broadcast_to(foll_true, (n_runs, 3)),
                                     np.broadcast_to(lead_true[:2], (n_runs, 2)), rng,
                                     range_std=0.05, bearing_std=np.radians(1.0))
            R_fold = sensors.camera_effective_noise(xf[1:], lead_xy, _R_CAM, P_used)
            R = np.concatenate([np.broadcast_to(_R_CAM, (1, n_runs, 2, 2)), R_fold])
            z_all = np.broadcast_to(zc, (3, n_runs, 2)).copy()
            if not fresh:
                z_all[2] = np.nan                    # "skip": nothing to fuse against
            res = ekf.update(xf, Pf, z_all, sensors.camera_model, sensors.camera_jacobian, R,
                             args=(np.broadcast_to(lead_xy, (3, n_runs, 2)),),
                             residual=sensors.camera_residual)
            xf, Pf = res.x, res.P
            e = np.concatenate([foll_true[:2] - xf[..., :2],
                                angle_diff(foll_true[2], xf[..., 2])[..., None]], axis=-1)
            Pinv_e = np.linalg.solve(Pf, e[..., None])[..., 0]
            nees[:, k] = np.einsum("...i,...i->...", e, Pinv_e).mean(axis=1)
            rms[:, k] = np.sqrt((e[..., 0] ** 2 + e[..., 1] ** 2).mean(axis=1))
            std[:, k] = np.sqrt(Pf[..., 0, 0] + Pf[..., 1, 1]).mean(axis=1)
    if lost.any():
        anees = {p: float(nees[i, lost].mean()) for i, p in enumerate(POLICIES)}
        last = int(np.flatnonzero(lost)[-1])
        at_end = {p: float(rms[i, last]) for i, p in enumerate(POLICIES)}
    else:
        anees = {p: float("nan") for p in POLICIES}
        at_end = {p: float("nan") for p in POLICIES}
    return StaleLinkRuns(
        t=ts,
        policies=POLICIES,
        lost=lost,
        dead_reckoning=dr,
        message_age=age,
        rms_error=rms,
        predicted_std=std,
        nees=nees,
        anees=anees,
        rms_at_loss_end=at_end,
        extrapolation_error=ext_err,
        comm_lost_at=lost_at,
        comm_restored_at=restored_at,
    )


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_policies(res: StaleLinkRuns, fig) -> None:
    """Notebook 11's figure on ``fig``: each policy's error and σ (left) and its NEES (right).

    The link loss is shaded; the NEES panel marks 3, the mean of an honest filter with three states.

    Parameters
    ----------
    res : StaleLinkRuns
        From :func:`stale_link_runs`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    """
    ax_err, ax_nees = fig.subplots(1, 2)
    for ax in (ax_err, ax_nees):
        if res.lost.any():
            lo, hi = res.t[res.lost][0], res.t[res.lost][-1] + (res.t[1] - res.t[0])
            ax.axvspan(lo, hi, color="#7b3fb5", alpha=0.12, lw=0)
        ax.set(xlabel="time [s]", yscale="log")
    for i, p in enumerate(res.policies):
        ax_err.plot(res.t, res.rms_error[i], color=POLICY_COLORS[p], label=POLICY_LABELS[p])
        ax_err.plot(res.t, res.predicted_std[i], color=POLICY_COLORS[p], ls=":", lw=1)
        ax_nees.plot(res.t, res.nees[i], color=POLICY_COLORS[p], label=p)
    ax_nees.axhline(3.0, color="k", lw=0.8, ls="--", label="3 (honest)")
    ax_err.set(ylabel="follower position error [m]", ylim=(0.01, 50),
               title="RMS error (solid) and the filter's σ (dotted)")
    ax_nees.set(ylabel="mean NEES (no unit)", ylim=(0.3, 1e7), title="consistency")
    ax_err.legend(fontsize=7, loc="upper left")
    ax_nees.legend(fontsize=7, loc="upper left", ncols=2)
