"""Computations behind notebook 09 (pure pursuit, Eq. 26 and erratum 3).

* :func:`pursuit_arc`: the geometry of one pure pursuit decision, the circular
  arc that leaves the robot along its heading and passes through the target,
  as points to draw (its end is the target);
* :func:`cross_track_error`: signed distance from points to a path (positive
  on the path's left);
* :func:`track_path`: a robot driving a path with pure pursuit, its true pose
  fed back (no estimator), with an optional latency between the command and the
  wheels. Small lookaheads then oscillate, large ones cut corners;
* :func:`draw_lookahead`: the notebook's first figure, a robot, its lookahead
  circle and the two points :func:`lfteach.pure_pursuit.find_lookahead` finds.

Pure numpy and floats; no randomness.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_nonnegative, check_positive, check_vector
from lfteach.angles import wrap_angle
from lfteach.kinematics import unicycle_step
from lfteach.paths import Path, builtin_path
from lfteach.pure_pursuit import (
    bicycle_steering_angle,
    find_lookahead,
    pure_pursuit_curvature,
    pure_pursuit_step,
    saturate_wheel_speeds,
)

__all__ = ["PursuitArc", "TrackRun", "cross_track_error", "draw_lookahead", "pursuit_arc", "track_path"]


class PursuitArc(NamedTuple):
    """Result of :func:`pursuit_arc`.

    Attributes
    ----------
    kappa : float
        Curvature of the arc, 1/m (positive: turning left).
    x_r, y_r : float
        The target in the robot's frame (x forward, y to the left), m.
    alpha : float
        Bearing of the target from the heading, rad, in ``[-pi, pi)``.
    distance : float
        Distance to the target, m (the ``L_d`` of the curvature law).
    arc_length : float
        Length of the arc from the robot to the target, m: ``2 alpha / kappa``
        (``distance`` for a target straight ahead).
    points : ndarray, shape (n_points, 2)
        Points of the arc in the world frame, m, from the robot to the target.
    center : ndarray, shape (2,)
        Centre of the circle the arc belongs to, m; NaN for a straight line.
    """

    kappa: float
    x_r: float
    y_r: float
    alpha: float
    distance: float
    arc_length: float
    points: np.ndarray
    center: np.ndarray


def pursuit_arc(pose, target, n_points: int = 50) -> PursuitArc:
    """The arc pure pursuit drives from ``pose`` towards ``target``, as points.

    The arc is tangent to the heading at the robot and passes through the
    target; its curvature is :func:`lfteach.pure_pursuit.pure_pursuit_curvature`.
    It is traced by the exact motion of a robot that drives at constant
    curvature ``kappa``: after an arc length ``s`` the heading has turned by
    ``kappa s`` and the robot has moved by the chord ``s sinc(kappa s / 2)``
    along the mean heading ``theta + kappa s / 2``. The target is reached at
    ``s = 2 alpha / kappa``: the heading turns by twice the target's bearing.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Robot pose ``[x, y, theta]`` (m, m, rad).
    target : array_like, shape (2,)
        Target ``[x, y]`` in the world frame, m, at least 1 mm from the robot
        and not straight behind it (no arc along the heading reaches such a point).
    n_points : int, optional
        Number of points on the arc, >= 2.

    Returns
    -------
    PursuitArc

    Raises
    ------
    ValueError
        If an input is invalid, the target is closer than 1 mm, or straight behind.

    Examples
    --------
    >>> arc = pursuit_arc([0.0, 0.0, 0.0], [1.0, 1.0])     # a quarter of a 1 m circle
    >>> arc.kappa, round(arc.arc_length, 6), arc.center.tolist()
    (1.0, 1.570796, [0.0, 1.0])
    >>> arc.points[-1].round(12).tolist()                 # it ends on the target
    [1.0, 1.0]
    """
    x = check_vector("pose", pose, 3)
    T = check_vector("target", target, 2)
    if x.shape != (3,) or T.shape != (2,):
        raise ValueError(f"pose must have shape (3,) and target (2,), got {x.shape} and {T.shape}")
    n = check_count("n_points", n_points, 2)
    px, py, th = x.tolist()
    dx, dy = T[0] - px, T[1] - py
    c, s = math.cos(th), math.sin(th)
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    d = math.hypot(x_r, y_r)
    if d < 1e-3:
        raise ValueError(f"target must be at least 1 mm from the robot, got {d!r} m")
    alpha = wrap_angle(math.atan2(y_r, x_r))
    kappa = pure_pursuit_curvature(x, T)
    if kappa == 0.0:
        if x_r < 0.0:
            raise ValueError("target must not be straight behind the robot: no arc along the "
                             "heading reaches it")
        length = d
    else:
        length = 2.0 * alpha / kappa
    arc_s = np.linspace(0.0, length, n)
    turn = kappa * arc_s
    chord = arc_s * np.sinc(turn / (2.0 * np.pi))  # np.sinc(t) = sin(pi t) / (pi t)
    mid = th + turn / 2.0
    points = np.column_stack((px + chord * np.cos(mid), py + chord * np.sin(mid)))
    if kappa == 0.0:
        center = np.full(2, np.nan)
    else:
        center = np.array([px - s / kappa, py + c / kappa])
    return PursuitArc(kappa, float(x_r), float(y_r), float(alpha), float(d), float(length),
                      points, center)


def _check_path(path) -> Path:
    if isinstance(path, str):
        return builtin_path(path)
    if not isinstance(path, Path):
        raise ValueError(f"path must be a lfteach.paths.Path or a built-in path name, got {path!r}")
    return path


def cross_track_error(path, points) -> np.ndarray:
    """Signed distance from each point to the nearest point of a path.

    Parameters
    ----------
    path : Path or str
        The path (a :class:`lfteach.paths.Path` or a built-in name such as
        ``"lane_change"``).
    points : array_like, shape (N, 2)
        Positions, m.

    Returns
    -------
    ndarray, shape (N,)
        Distance in metres to the closest point of any segment; positive when
        the point lies to the left of that segment (seen along the path's
        direction), negative to the right.

    Examples
    --------
    >>> from lfteach.paths import straight
    >>> cross_track_error(straight(), [[10.0, 26.0], [20.0, 24.5], [50.0, 25.0]])
    array([ 1. , -0.5,  5. ])
    """
    p = _check_path(path)
    P = check_vector("points", points, 2)
    if P.ndim != 2:
        raise ValueError(f"points must have shape (N, 2), got {P.shape}")
    A = p.points[:-1]
    D = np.diff(p.points, axis=0)
    n2 = (D**2).sum(axis=1)
    rel = P[:, None, :] - A[None, :, :]  # (N, M, 2)
    t = np.clip((rel * D).sum(axis=-1) / n2, 0.0, 1.0)
    off = rel - t[..., None] * D  # from the foot on each segment to the point
    dist2 = (off**2).sum(axis=-1)
    j = np.argmin(dist2, axis=1)
    rows = np.arange(P.shape[0])
    cross = D[j, 0] * off[rows, j, 1] - D[j, 1] * off[rows, j, 0]
    sign = np.where(cross < 0.0, -1.0, 1.0)
    return sign * np.sqrt(dist2[rows, j])


class TrackRun(NamedTuple):
    """Result of :func:`track_path`.

    Attributes
    ----------
    ts : ndarray, shape (N,)
        Times, s.
    poses : ndarray, shape (N, 3)
        True poses ``[x, y, theta]`` (m, m, rad), from the start of the path.
    cross_track : ndarray, shape (N,)
        Signed distance to the path, m (:func:`cross_track_error`).
    v, omega : ndarray, shape (N - 1,)
        The speed and turn rate the wheels drove during each step (after the
        latency), m/s and rad/s.
    path : Path
        The path that was followed.
    rms_cross_track, max_cross_track : float
        Root-mean-square and largest absolute cross-track error over the run, m.
    done : bool
        The robot reached the end of the path within the time allowed.
    """

    ts: np.ndarray
    poses: np.ndarray
    cross_track: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    path: Path
    rms_cross_track: float
    max_cross_track: float
    done: bool


def track_path(lookahead: float = 2.0, speed: float = 1.0, *, path="lane_change",
               latency: float = 0.3, law: str = "curvature", dt: float = 0.1,
               duration: float | None = None, wheel_radius: float = 0.05, wheel_base: float = 0.30,
               max_wheel_speed: float = 30.0) -> TrackRun:
    """Drive a robot along a path with pure pursuit and record how closely it follows.

    The robot starts on the path's first point, heading along its first
    segment, at rest. Every ``dt`` the controller looks at the true pose and
    computes a command; the wheels receive it ``latency`` seconds later (sensing,
    computing and motors are not instantaneous), rounded to whole steps. The pose
    moves by Eq. (2) (:func:`lfteach.kinematics.unicycle_step`).

    * ``law="curvature"`` (the course's law, erratum 3):
      :func:`lfteach.pure_pursuit.pure_pursuit_step`, ``omega = v kappa`` with
      ``kappa = 2 y_r / L_d^2``, slowing down for the end of the path;
    * ``law="paper"``: Eq. (26) as printed, ``delta = atan(2 L sin(alpha) / L_d)``
      with ``L`` the wheel base, sent to the differential drive as its turn rate
      ``omega = delta`` at the cruise ``speed`` (a steering angle used as if it
      were what a differential drive commands). It glides in at the end like the
      curvature law and stops there, or as soon as it has passed the end.

    Both scale ``v`` and ``omega`` together when a wheel would exceed
    ``max_wheel_speed``. The run ends when the robot is done or after ``duration``.

    Parameters
    ----------
    lookahead : float, optional
        Lookahead distance ``L_d``, m, > 0.
    speed : float, optional
        Cruise speed, m/s, > 0.
    path : Path or str, optional
        The path, or a built-in name (``"lane_change"``, ``"figure_eight"``...).
    latency : float, optional
        Delay from the controller to the wheels, s, >= 0.
    law : {"curvature", "paper"}, optional
        The steering law (see above).
    dt : float, optional
        Control and simulation step, s, > 0.
    duration : float, optional
        Longest run, s, > 0; default ``(1.2 * path.length + 5 * lookahead) / speed + 5``
        (time to glide in at the end, where the speed falls with the distance).
    wheel_radius, wheel_base, max_wheel_speed : float, optional
        The robot: ``r`` (m), ``b`` (m), wheel speed limit (rad/s), all > 0.

    Returns
    -------
    TrackRun

    Raises
    ------
    ValueError
        Naming the first parameter out of range.

    Examples
    --------
    >>> run = track_path(lookahead=2.0, speed=1.0)            # the lane change
    >>> run.done, round(run.max_cross_track, 2)
    (True, 0.04)
    >>> round(track_path(lookahead=6.0).max_cross_track, 2)   # a long lookahead cuts the corners
    0.33
    """
    p = _check_path(path)
    L = check_positive("lookahead", lookahead)
    v_cruise = check_positive("speed", speed)
    delay = round(check_nonnegative("latency", latency) / check_positive("dt", dt))
    if law not in ("curvature", "paper"):
        raise ValueError(f"law must be 'curvature' or 'paper', got {law!r}")
    dt = float(dt)
    if duration is None:
        T = (1.2 * p.length + 5.0 * L) / v_cruise + 5.0
    else:
        T = check_positive("duration", duration)
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    wmax = check_positive("max_wheel_speed", max_wheel_speed)
    n = max(1, math.floor(T / dt + 1e-9))

    d0 = p.points[1] - p.points[0]
    pose = (float(p.points[0, 0]), float(p.points[0, 1]), math.atan2(float(d0[1]), float(d0[0])))
    poses = [pose]
    queue = [(0.0, 0.0)] * delay  # commands on their way to the wheels
    vs, omegas = [], []
    progress, done = 0.0, False
    end = p.points[-1]
    for _ in range(n):
        if law == "curvature":
            cmd = pure_pursuit_step(p, pose, progress, lookahead=L, speed=v_cruise, wheel_radius=r,
                                    wheel_base=b, max_wheel_speed=wmax)
            progress, command, done = cmd.progress, (cmd.v, cmd.omega), cmd.done
        else:
            la = find_lookahead(p, pose[:2], L, progress)
            progress = la.progress
            x_r = math.cos(pose[2]) * (la.target[0] - pose[0]) + math.sin(pose[2]) * (la.target[1] - pose[1])
            y_r = -math.sin(pose[2]) * (la.target[0] - pose[0]) + math.cos(pose[2]) * (la.target[1] - pose[1])
            dist = math.hypot(x_r, y_r)
            d_end = math.hypot(end[0] - pose[0], end[1] - pose[1])
            # the same end as pure_pursuit_step (glide in, stop within 0.1 m), and also stop
            # once the end has been passed: this law may not turn back to it
            done = la.at_end and (d_end <= 0.1 or x_r <= 0.0)
            if done or dist < 1e-3:
                command = (0.0, 0.0)
            else:
                v = v_cruise * min(1.0, d_end / L) if la.at_end else v_cruise
                delta = bicycle_steering_angle(math.atan2(y_r, x_r), dist, b)  # Eq. (26) as printed
                command = saturate_wheel_speeds(v, delta, r, b, wmax)
        if done:
            break
        queue.append(command)
        v, omega = queue.pop(0)
        pose = unicycle_step(pose, (v, omega), dt)
        poses.append(pose)
        vs.append(v)
        omegas.append(omega)
    X = np.array(poses)
    e = cross_track_error(p, X[:, :2])
    return TrackRun(
        ts=np.arange(X.shape[0]) * dt,
        poses=X,
        cross_track=e,
        v=np.array(vs),
        omega=np.array(omegas),
        path=p,
        rms_cross_track=float(np.sqrt(np.mean(e**2))),
        max_cross_track=float(np.abs(e).max()),
        done=bool(done),
    )


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_lookahead(ax, path, pose, found, *, lookahead: float):
    """A robot beside ``path`` on ``ax``: the circle of radius ``lookahead``, its progress and its target.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    path : Path or str
        The path (or a built-in name).
    pose : array_like, shape (3,)
        The robot's pose ``[x, y, theta]`` (m, m, rad).
    found : lfteach.pure_pursuit.LookaheadPoint
        What :func:`lfteach.pure_pursuit.find_lookahead` found for this pose and ``lookahead``.
    lookahead : float
        The lookahead distance ``L_d``, m (> 0).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``, in metres on both axes, with equal scales.
    """
    from matplotlib.patches import Circle

    from lfteach.plotting import draw_robot

    p = _check_path(path)
    x = check_vector("pose", pose, 3)
    L = check_positive("lookahead", lookahead)
    size = 0.3 * L
    ax.plot(*p.points.T, color="0.6")
    ax.add_patch(Circle(x[:2], L, fill=False, ls=":", color="C0"))
    ax.plot(*p.point_at(found.progress), "o", color="0.3", ms=4, label="closest point (progress)")
    ax.plot(*found.target, "*", color="C3", ms=12, label=f"lookahead point, L_d = {L:g} m")
    draw_robot(ax, x, size=size, color="C0")
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="upper left")
    return ax
