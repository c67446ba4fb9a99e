"""Pure pursuit path tracking for a differential-drive robot: Eq. (26), corrected.

Pure pursuit chases a point that runs ahead of the robot along the path. At
each step it

1. finds how far along the path the robot is (its *progress*, the arc length of
   its projection on the path), searching only a short window ahead of the last
   progress so the progress never goes backwards and cannot jump where the path
   crosses itself (:func:`find_lookahead`);
2. picks the *lookahead point*: the first path point past the projection whose
   distance from the robot is the lookahead distance ``L_d``;
3. drives the circular arc that leaves the robot along its heading and passes
   through that point (Coulter 1992). With the point at ``(x_r, y_r)`` in the
   robot's frame (x forward, y left), at bearing ``alpha`` and distance ``d``,

       kappa = 2 y_r / (x_r^2 + y_r^2) = 2 sin(alpha) / d,      omega = v kappa.

Erratum 3: the paper's Eq. (26), ``delta = atan(2 L sin(alpha) / L_d)``, is the
steering angle of a *car* (a bicycle model with wheelbase ``L``). A differential
drive has no steering angle; it needs the turn rate ``omega = v kappa`` directly.
The two agree: a bicycle steered by Eq. (26) turns at ``v tan(delta) / L =
2 v sin(alpha) / L_d``, the same ``v kappa`` (:func:`bicycle_yaw_rate`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_nonnegative, check_positive, check_vector
from lfteach.kinematics import body_to_wheel
from lfteach.paths import Path

__all__ = [
    "MIN_DISTANCE",
    "LookaheadPoint",
    "PurePursuitCommand",
    "bicycle_steering_angle",
    "bicycle_yaw_rate",
    "find_lookahead",
    "pure_pursuit_curvature",
    "pure_pursuit_step",
    "saturate_wheel_speeds",
]

#: Targets closer than this (m) give no arc worth driving: kappa = 0, and no division by ~0.
MIN_DISTANCE = 1e-3


class LookaheadPoint(NamedTuple):
    """Result of :func:`find_lookahead`.

    Attributes
    ----------
    target : ndarray, shape (2,)
        The lookahead point ``[x, y]`` in metres (world frame).
    progress : float
        Arc length of the robot's projection on the path (m); never less than
        the progress passed in.
    target_progress : float
        Arc length of ``target`` along the path (m), >= ``progress``.
    at_end : bool
        True when the rest of the path lies within the lookahead distance of
        the robot; the target is then the path's final point.
    """

    target: np.ndarray
    progress: float
    target_progress: float
    at_end: bool


class PurePursuitCommand(NamedTuple):
    """Result of :func:`pure_pursuit_step`.

    Attributes
    ----------
    v : float
        Forward speed command (m/s), after end-of-path slow-down and wheel saturation.
    omega : float
        Turn rate command (rad/s); ``omega = v kappa``.
    kappa : float
        Commanded curvature (1/m, positive turns left): the arc through the
        target, or ``+/-2 / d`` for a target behind the robot.
    target : ndarray, shape (2,)
        The lookahead point (m).
    progress : float
        The robot's progress along the path (m): pass it to the next step.
    at_end : bool
        The target is the path's final point.
    done : bool
        The robot is within ``goal_tolerance`` of the final point on the final
        approach; ``v`` and ``omega`` are then 0.
    """

    v: float
    omega: float
    kappa: float
    target: np.ndarray
    progress: float
    at_end: bool
    done: bool


def _check_path(path) -> Path:
    if not isinstance(path, Path):
        raise ValueError(f"path must be a lfteach.paths.Path, got {type(path).__name__}")
    return path


def _check_progress(progress) -> np.ndarray:
    """One progress (a number) or one per robot (an array), finite and >= 0, as an array."""
    if np.ndim(progress) == 0:
        return np.asarray(check_nonnegative("progress", progress))
    prog = np.asarray(progress, dtype=float)
    if not (np.isfinite(prog).all() and (prog >= 0.0).all()):
        raise ValueError(f"progress must be finite and >= 0, got {prog.tolist()!r}")
    return prog


def _scalar(x):
    """A 0-d result as a Python ``float`` or ``bool``; an array as it is."""
    return x.item() if np.ndim(x) == 0 else x


def _project(path: Path, P: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """:meth:`Path.project` for points ``P`` (..., 2), each in its own window ``[lo, hi]`` (...).

    Every segment's closest point to each robot, the window's segments kept:
    the closest of those, the first (smallest arc length) among equally close.
    """
    pts, cum = path.points, path.cumulative_length
    ax, ay = pts[:-1, 0], pts[:-1, 1]  # segment starts (n,)
    dx, dy = np.diff(pts[:, 0]), np.diff(pts[:, 1])  # segment vectors (n,)
    n = np.hypot(dx, dy)  # segment lengths (n,)
    c = cum[:-1]  # arc length at each segment's start (n,)
    lo = np.clip(lo, 0.0, path.length)[..., None]
    hi = np.clip(hi, 0.0, path.length)[..., None]
    px, py = P[..., 0, None], P[..., 1, None]  # (..., 1): against every segment
    along = np.clip(((px - ax) * dx + (py - ay) * dy) / n, 0.0, n)  # foot of the perpendicular
    s = np.clip(c + along, lo, hi)
    t = (s - c) / n
    ex, ey = ax + t * dx - px, ay + t * dy - py
    d2 = ex * ex + ey * ey
    overlaps = (cum[1:] >= lo) & (c <= hi)  # the segments [cum_i, cum_i+1] in the window
    j = np.where(overlaps, d2, np.inf).argmin(axis=-1)
    return np.take_along_axis(s, j[..., None], axis=-1)[..., 0]


def _to_robot_frame(pose: np.ndarray, target: np.ndarray):
    """Target coordinates ``(x_r, y_r)`` in the robot's frame: x forward, y to the left."""
    th = pose[..., 2]
    dx = target[..., 0] - pose[..., 0]
    dy = target[..., 1] - pose[..., 1]
    c, s = np.cos(th), np.sin(th)
    return c * dx + s * dy, -s * dx + c * dy


def find_lookahead(
    path: Path, position, lookahead: float, progress: float = 0.0, search_window: float | None = None
) -> LookaheadPoint:
    """Find the robot's progress along the path and its lookahead point.

    The progress is the arc length of the point of ``path`` closest to the
    robot, searched only in ``[progress, progress + search_window]``: it never
    decreases, and where the path crosses itself (the figure eight's centre)
    the part of the path already driven, or still far ahead, is not considered.

    The target is the first point past the projection at distance
    ``lookahead`` from the robot: the exact intersection of the circle of
    radius ``lookahead`` round the robot with the path's segments. Two special
    cases:

    * the rest of the path lies inside that circle: the target is the path's
      final point and ``at_end`` is True;
    * the robot is more than ``lookahead`` from the path: the target is the
      projection itself, so the robot heads straight back to the path.

    Parameters
    ----------
    path : Path
        The path to follow.
    position : array_like, shape (2,) or (..., 2)
        Robot position ``[x, y]`` in metres; positions ``(..., 2)`` are a batch
        of robots on the same path, each row searched on its own.
    lookahead : float
        Lookahead distance ``L_d`` in metres, > 0.
    progress : float or array_like, shape (...), optional
        Progress returned by the previous call (m), >= 0; 0 at the start; one
        per robot for a batch (it broadcasts against the positions' leading
        axes). Values past the end of the path are clamped to its length.
    search_window : float, optional
        How far past ``progress`` the projection is searched (m), > 0. It must
        exceed the distance the robot drives between calls. Default
        ``3 * lookahead``.

    Returns
    -------
    LookaheadPoint
        ``(target, progress, target_progress, at_end)``: Python floats and a
        bool for one robot; for a batch, arrays with its leading axes
        (``target`` ``(..., 2)``).

    Examples
    --------
    >>> from lfteach.paths import straight
    >>> p = straight()                            # (5, 25) -> (45, 25)
    >>> la = find_lookahead(p, [10.0, 26.2], 2.0)  # 1.2 m left of the path
    >>> la.target.round(6), la.progress, round(la.target_progress, 6)
    (array([11.6, 25. ]), 5.0, 6.6)
    >>> find_lookahead(p, [44.0, 25.0], 2.0, progress=38.0)   # the last 1 m
    LookaheadPoint(target=array([45., 25.]), progress=39.0, target_progress=40.0, at_end=True)
    >>> find_lookahead(p, [[10.0, 26.2], [44.0, 25.0]], 2.0, progress=[0.0, 38.0]).at_end
    array([False,  True])
    """
    path = _check_path(path)
    P = check_vector("position", position, 2)
    L = check_positive("lookahead", lookahead)
    s0 = np.minimum(_check_progress(progress), path.length)
    window = 3.0 * L if search_window is None else check_positive("search_window", search_window)
    try:
        shape = np.broadcast_shapes(P.shape[:-1], s0.shape)
    except ValueError:
        raise ValueError(
            f"position must have shape (..., 2) with progress (...), got {P.shape} and {s0.shape}"
        ) from None
    P = np.broadcast_to(P, (*shape, 2))
    pts, cum = path.points, path.cumulative_length
    N = len(pts)
    px, py = P[..., 0], P[..., 1]

    # 1. progress: the closest point of the window [s0, s0 + window]
    s_p = _project(path, P, s0, s0 + window)
    q = path.point_at(s_p)
    off_path = np.hypot(q[..., 0] - px, q[..., 1] - py) >= L  # the target is the projection

    # 2. the first vertex after the projection at or beyond L: distance is convex along each
    # segment, so the segment that ends there holds the first crossing of the circle
    k0 = np.searchsorted(cum, s_p, side="right")  # first vertex strictly after the projection
    dist = np.hypot(pts[:, 0] - px[..., None], pts[:, 1] - py[..., None])  # (..., N)
    outside = (np.arange(N) >= k0[..., None]) & (dist >= L)
    k = np.where(outside.any(axis=-1), outside.argmax(axis=-1), N)
    at_end = ~off_path & (k == N)  # the rest of the path is inside the circle
    crossing = ~off_path & ~at_end

    # 3. the crossing on the segment from A (the projection, or the vertex before k) to vertex k:
    # |A + t D - P|^2 = L^2; A is inside the circle and vertex k is not, so the larger root of
    # a t^2 + b t + c = 0 lies in (0, 1]
    k = np.minimum(k, N - 1)
    first = k == k0
    Ax = np.where(first, q[..., 0], pts[k - 1, 0])
    Ay = np.where(first, q[..., 1], pts[k - 1, 1])
    s_A = np.where(first, s_p, cum[k - 1])
    Dx, Dy = pts[k, 0] - Ax, pts[k, 1] - Ay
    ex, ey = Ax - px, Ay - py
    a = np.where(crossing, Dx * Dx + Dy * Dy, 1.0)  # no crossing to solve elsewhere (a may be 0)
    b = 2.0 * (Dx * ex + Dy * ey)
    c = ex * ex + ey * ey - L * L
    t = np.clip((-b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))) / (2.0 * a), 0.0, 1.0)

    tx = np.where(off_path, q[..., 0], np.where(at_end, pts[-1, 0], Ax + t * Dx))
    ty = np.where(off_path, q[..., 1], np.where(at_end, pts[-1, 1], Ay + t * Dy))
    s_t = np.where(off_path, s_p, np.where(at_end, path.length, s_A + t * np.sqrt(a)))
    return LookaheadPoint(np.stack([tx, ty], axis=-1), _scalar(s_p), _scalar(s_t), _scalar(at_end))


def pure_pursuit_curvature(pose, target, *, min_distance: float = MIN_DISTANCE):
    """Curvature of the arc from ``pose`` through ``target``: the pure pursuit law.

    The arc leaves the robot tangent to its heading. With the target at
    ``(x_r, y_r)`` in the robot's frame (x forward, y to the left),

        kappa = 2 y_r / (x_r^2 + y_r^2) = 2 sin(alpha) / d,

    ``alpha`` the target's bearing and ``d`` its actual distance (used as
    ``L_d``). Driving this arc for an arc length ``2 alpha / kappa`` ends exactly
    on the target. A differential drive turns at ``omega = v kappa``.

    Implements Eq. (26), corrected for a differential drive (erratum 3).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        Robot pose ``[x, y, theta]`` (m, m, rad).
    target : array_like, shape (..., 2)
        Target ``[x, y]`` in the world frame (m); broadcasts against ``pose``.
    min_distance : float, optional
        Targets closer than this (m, > 0) give ``kappa = 0``: there is no arc
        worth driving, and no division by a vanishing distance.

    Returns
    -------
    float or ndarray, shape (...)
        ``kappa`` in 1/m, positive for a target on the left. Always finite,
        ``|kappa| <= 2 / d``; a target straight ahead or straight behind gives 0
        (behind is the degenerate case: any sideways offset gives a tight turn).
        A Python ``float`` for a single pose and target.

    Examples
    --------
    >>> pure_pursuit_curvature([0.0, 0.0, 0.0], [1.0, 1.0])     # radius 1 m
    1.0
    >>> pure_pursuit_curvature([0.0, 0.0, np.pi / 2], [1.0, 1.0])  # now on the right
    -1.0
    >>> pure_pursuit_curvature([0.0, 0.0, 0.0], [[2.0, 0.0], [0.0, 1e-4]])
    array([0., 0.])
    """
    x = check_vector("pose", pose, 3)
    T = check_vector("target", target, 2)
    dmin = check_positive("min_distance", min_distance)
    x_r, y_r = _to_robot_frame(x, T)
    d2 = x_r**2 + y_r**2
    near = d2 < dmin * dmin
    kappa = np.where(near, 0.0, 2.0 * y_r / np.where(near, 1.0, d2))
    if kappa.ndim == 0:
        return float(kappa)
    return kappa


def bicycle_steering_angle(alpha, lookahead, wheelbase: float):
    """Steering angle of a car-like (bicycle) robot, the paper's printed Eq. (26).

        delta = atan(2 L sin(alpha) / L_d)

    This is right for a car, whose front wheel is steered; a differential
    drive has no steering angle (erratum 3): use :func:`pure_pursuit_curvature`
    and ``omega = v kappa``. Kept here so a lesson can compare the two.

    Implements Eq. (26) as printed (the bicycle law; erratum 3).

    Parameters
    ----------
    alpha : float or array_like, shape (...)
        Bearing of the lookahead point in the robot's frame (rad).
    lookahead : float or array_like, shape (...)
        ``L_d``, distance to the lookahead point (m), > 0.
    wheelbase : float
        ``L``, the car's distance from rear to front axle (m), > 0. Not the
        differential drive's ``wheel_base`` (the track between its two wheels).

    Returns
    -------
    float or ndarray, shape (...)
        ``delta`` in radians, in ``(-pi/2, pi/2)``; a Python ``float`` for scalars.

    Examples
    --------
    >>> round(bicycle_steering_angle(np.pi / 6, 2.0, 1.0), 6)   # atan(0.5)
    0.463648
    """
    a = np.asarray(alpha, dtype=float)
    Ld = np.asarray(lookahead, dtype=float)
    if not np.isfinite(a).all():
        raise ValueError(f"alpha must be finite, got {a.tolist()!r}")
    if not (np.isfinite(Ld).all() and (Ld > 0).all()):
        raise ValueError(f"lookahead must be finite and > 0, got {Ld.tolist()!r}")
    L = check_positive("wheelbase", wheelbase)
    delta = np.arctan(2.0 * L * np.sin(a) / Ld)
    if delta.ndim == 0:
        return float(delta)
    return delta


def bicycle_yaw_rate(v, delta, wheelbase: float):
    """Yaw rate of a kinematic bicycle: ``omega = v tan(delta) / L``.

    With ``delta`` from Eq. (26) (:func:`bicycle_steering_angle`) this is
    ``v tan(atan(2 L sin(alpha) / L_d)) / L = 2 v sin(alpha) / L_d = v kappa``:
    the car and the differential drive turn at the same rate. The paper's law
    is right for a car; the differential drive needs ``omega = v kappa`` directly.

    Parameters
    ----------
    v : float or array_like, shape (...)
        Forward speed (m/s).
    delta : float or array_like, shape (...)
        Steering angle (rad), ``|delta| < pi/2``.
    wheelbase : float
        ``L``, rear-to-front axle distance (m), > 0.

    Returns
    -------
    float or ndarray, shape (...)
        Yaw rate in rad/s; a Python ``float`` for scalars.

    Examples
    --------
    >>> alpha, Ld, v = 0.4, 2.0, 1.0
    >>> omega_car = bicycle_yaw_rate(v, bicycle_steering_angle(alpha, Ld, 0.5), 0.5)
    >>> target = Ld * np.array([np.cos(alpha), np.sin(alpha)])   # robot at 0, heading +x
    >>> kappa = pure_pursuit_curvature([0.0, 0.0, 0.0], target)
    >>> round(omega_car, 12), round(v * kappa, 12)
    (0.389418342309, 0.389418342309)
    """
    vv = np.asarray(v, dtype=float)
    dd = np.asarray(delta, dtype=float)
    if not np.isfinite(vv).all():
        raise ValueError(f"v must be finite, got {vv.tolist()!r}")
    if not (np.isfinite(dd).all() and (np.abs(dd) < np.pi / 2).all()):
        raise ValueError(f"delta must be finite with |delta| < pi/2, got {dd.tolist()!r}")
    L = check_positive("wheelbase", wheelbase)
    omega = vv * np.tan(dd) / L
    if omega.ndim == 0:
        return float(omega)
    return omega


def saturate_wheel_speeds(v, omega, wheel_radius: float, wheel_base: float, max_wheel_speed: float):
    """Scale ``v`` and ``omega`` together so neither wheel exceeds ``max_wheel_speed``.

    The wheel speeds come from :func:`lfteach.kinematics.body_to_wheel`. If the
    faster wheel would spin faster than the limit, both body velocities are
    multiplied by ``max_wheel_speed / max(|omega_l|, |omega_r|)``: the robot
    slows down but keeps the curvature ``omega / v`` (it stays on the pure
    pursuit arc), and the faster wheel runs exactly at the limit. Clipping each
    wheel on its own would change the arc instead.

    Parameters
    ----------
    v : float or array_like, shape (...)
        Forward speed (m/s).
    omega : float or array_like, shape (...)
        Turn rate (rad/s).
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres, > 0.
    max_wheel_speed : float
        Largest allowed wheel speed magnitude (rad/s), > 0.

    Returns
    -------
    v, omega : float or ndarray, shape (...)
        The scaled commands; Python floats for scalar input.

    Examples
    --------
    >>> # 1 m/s on a 0.2 m radius turn needs 35 rad/s on the outer wheel
    >>> v, w = saturate_wheel_speeds(1.0, 5.0, 0.05, 0.3, 30.0)
    >>> round(v, 4), round(w / v, 4), max(body_to_wheel(v, w, 0.05, 0.3))
    (0.8571, 5.0, 30.0)
    """
    vv = np.asarray(v, dtype=float)
    ww = np.asarray(omega, dtype=float)
    if not np.isfinite(vv).all():
        raise ValueError(f"v must be finite, got {vv.tolist()!r}")
    if not np.isfinite(ww).all():
        raise ValueError(f"omega must be finite, got {ww.tolist()!r}")
    wmax = check_positive("max_wheel_speed", max_wheel_speed)
    wl, wr = body_to_wheel(vv, ww, wheel_radius, wheel_base)
    fastest = np.maximum(np.abs(wl), np.abs(wr))
    scale = wmax / np.maximum(fastest, wmax)  # 1 where no wheel is too fast
    v_out, w_out = vv * scale, ww * scale
    if v_out.ndim == 0 and w_out.ndim == 0:
        return float(v_out), float(w_out)
    return v_out, w_out


def pure_pursuit_step(
    path: Path,
    pose,
    progress: float,
    *,
    lookahead: float,
    speed: float,
    wheel_radius: float,
    wheel_base: float,
    max_wheel_speed: float,
    goal_tolerance: float = 0.1,
    search_window: float | None = None,
) -> PurePursuitCommand:
    """One pure pursuit control step: body velocity command to follow ``path``.

    1. :func:`find_lookahead` gives the new progress and the target;
    2. :func:`pure_pursuit_curvature` gives ``kappa`` (Eq. 26, erratum 3). For a
       target behind the robot (``x_r < 0``, ``|alpha| > 90 deg``) that arc grows
       without bound as the target moves straight behind, and a robot facing
       away from its path would drive off. The step then uses ``kappa = 2 / d``
       towards the target's side (left when y_r is exactly 0), the value at
       ``alpha = +/-90 deg``, so the command is continuous there and the robot
       turns round;
    3. on the final approach (``at_end``: the target is the path's end) the
       speed falls in proportion to the distance ``d_end`` to the end,
       ``v = speed * d_end / lookahead``, so the robot glides in instead of
       overshooting; within ``goal_tolerance`` of the end it stops
       (``v = omega = 0``, ``done``);
    4. ``omega = v kappa``, then :func:`saturate_wheel_speeds` keeps both wheels
       within ``max_wheel_speed`` without leaving the arc.

    The step is pure: the caller keeps ``progress`` and passes it back. On a
    closed path (the figure eight, the circle) the start is also the end; the
    robot is done only after driving the lap, because ``at_end`` needs the
    progress to be within a lookahead of the end.

    Parameters
    ----------
    path : Path
        The path to follow.
    pose : array_like, shape (3,) or (B, 3)
        Robot pose ``[x, y, theta]`` (m, m, rad): the estimate, for a real robot.
        Poses ``(B, 3)`` with progresses ``(B,)`` run ``B`` robots on the same
        path at once (a Monte Carlo batch): every field of the command is then
        an array with the batch axis first, and row ``i`` equals the step of
        robot ``i`` alone (tested). More leading axes work alike: poses
        ``(..., 3)`` with progresses ``(...)``.
    progress : float or array_like, shape (B,)
        Progress from the previous step (m), >= 0; 0 at the start. An array
        of one progress per robot selects the batch.
    lookahead : float
        Lookahead distance ``L_d`` (m), > 0. The project default is 2 m.
    speed : float
        Cruise speed (m/s), >= 0. The leader's default is 1 m/s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` (m), > 0; defaults 0.05 m and 0.30 m.
    max_wheel_speed : float
        Wheel speed limit (rad/s), > 0; default 30 rad/s.
    goal_tolerance : float, optional
        Distance from the path's end at which the robot stops (m), > 0.
    search_window : float, optional
        Passed to :func:`find_lookahead` (default ``3 * lookahead``).

    Returns
    -------
    PurePursuitCommand
        ``(v, omega, kappa, target, progress, at_end, done)``.

    Examples
    --------
    >>> from lfteach.paths import straight
    >>> cmd = pure_pursuit_step(straight(), [10.0, 26.0, 0.0], 0.0, lookahead=2.0,
    ...                         speed=1.0, wheel_radius=0.05, wheel_base=0.3,
    ...                         max_wheel_speed=30.0)
    >>> cmd.v, round(cmd.kappa, 4), cmd.done      # 1 m left of the path: turn right
    (1.0, -0.5, False)
    >>> cmds = pure_pursuit_step(straight(), [[10.0, 26.0, 0.0], [10.0, 24.0, 0.0]], [0.0, 0.0],
    ...                          lookahead=2.0, speed=1.0, wheel_radius=0.05, wheel_base=0.3,
    ...                          max_wheel_speed=30.0)
    >>> cmds.kappa.round(4)                       # a batch: one robot left of the path, one right
    array([-0.5,  0.5])
    """
    path = _check_path(path)
    x = check_vector("pose", pose, 3)
    prog = _check_progress(progress)
    if prog.ndim == 0 and x.shape != (3,):
        raise ValueError(f"pose must have shape (3,), got {x.shape}")
    if x.shape != (*prog.shape, 3):
        raise ValueError(f"pose must have shape (B, 3) with progress (B,), got {x.shape} and {prog.shape}")
    L = check_positive("lookahead", lookahead)
    v_cruise = check_nonnegative("speed", speed)
    tol = check_positive("goal_tolerance", goal_tolerance)
    # (wheel_radius, wheel_base and max_wheel_speed: checked by saturate_wheel_speeds)

    la = find_lookahead(path, x[..., :2], L, prog, search_window)
    target, at_end = la.target, np.asarray(la.at_end)
    # the arc through the target (Eq. 26, erratum 3); a target behind: the arc at alpha = +/-90 deg
    x_r, y_r = _to_robot_frame(x, target)
    d = np.hypot(x_r, y_r)
    behind = (x_r < 0.0) & (d >= MIN_DISTANCE)
    turn_round = np.where(y_r < 0.0, -2.0, 2.0) / np.where(behind, d, 1.0)  # left on a tie
    kappa = np.where(behind, turn_round, pure_pursuit_curvature(x, target))
    # the final approach: glide in, stop within goal_tolerance of the end
    end = path.points[-1]
    d_end = np.hypot(end[0] - x[..., 0], end[1] - x[..., 1])
    done = at_end & (d_end <= tol)
    v = np.where(at_end, v_cruise * np.minimum(1.0, d_end / L), v_cruise)
    v, omega = saturate_wheel_speeds(v, v * kappa, wheel_radius, wheel_base, max_wheel_speed)
    v, omega = np.where(done, 0.0, v), np.where(done, 0.0, omega)
    return PurePursuitCommand(
        _scalar(v), _scalar(omega), _scalar(kappa), target, la.progress, la.at_end, _scalar(done)
    )
