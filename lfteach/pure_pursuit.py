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

import bisect
import functools
import math
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_nonnegative, check_positive, check_vector
from lfteach.kinematics import body_to_wheel
from lfteach.paths import Path

__all__ = [
    "LookaheadPoint",
    "PurePursuitCommand",
    "bicycle_steering_angle",
    "bicycle_yaw_rate",
    "find_lookahead",
    "pure_pursuit_curvature",
    "pure_pursuit_step",
    "saturate_wheel_speeds",
]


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


def _check_single(name: str, value, size: int) -> np.ndarray:
    arr = check_vector(name, value, size)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def _positive(name: str, value) -> float:
    """``check_positive`` with a fast lane for an ordinary float (the common case in a loop)."""
    if type(value) is float and 0.0 < value < math.inf:
        return value
    return check_positive(name, value)


def _nonnegative(name: str, value) -> float:
    if type(value) is float and 0.0 <= value < math.inf:
        return value
    return check_nonnegative(name, value)


def _floats(name: str, value, size: int) -> list:
    """A single point or pose as Python floats, checked as :func:`_check_single` does."""
    if type(value) is np.ndarray and value.shape == (size,) and value.dtype == np.float64:
        out = value.tolist()
    elif type(value) in (list, tuple) and len(value) == size and all(type(v) is float for v in value):
        out = list(value)
    else:
        return _check_single(name, value, size).tolist()
    if not all(map(math.isfinite, out)):
        raise ValueError(f"{name} must be finite, got {out!r}")
    return out


@functools.lru_cache(maxsize=32)
def _path_table(path: Path):
    """A path's vertices and segments as Python floats, built once per (immutable) Path.

    Returns ``(xs, ys, cum, segments)`` with ``segments[i] = (x_i, y_i, dx_i, dy_i, n_i, cum_i)``:
    start point, vector to the next vertex, its length and the arc length at its
    start, in metres. The numbers are the ones :class:`lfteach.paths.Path` computes.
    """
    pts = path.points
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = path.cumulative_length
    segments = list(zip(pts[:-1, 0].tolist(), pts[:-1, 1].tolist(), seg[:, 0].tolist(),
                        seg[:, 1].tolist(), seg_len.tolist(), cum[:-1].tolist(), strict=True))
    return pts[:, 0].tolist(), pts[:, 1].tolist(), cum.tolist(), segments


def _project(table, length: float, px: float, py: float, lo: float, hi: float) -> float:
    """:meth:`Path.project` on Python floats: closest point in the window ``[lo, hi]`` (clamped)."""
    _, _, cum, segments = table
    lo = min(max(lo, 0.0), length)
    hi = min(max(hi, 0.0), length)
    n_seg = len(segments)
    # Segments [cum[i], cum[i+1]] that overlap the window (bisect = np.searchsorted).
    i0 = min(bisect.bisect_left(cum, lo, 1) - 1, n_seg - 1)
    i1 = max(bisect.bisect_right(cum, hi, 0, n_seg) - 1, i0)
    best, s_best = math.inf, lo
    reach = math.inf  # sqrt(best): the distance to beat
    for ax, ay, dx, dy, n, c in segments[i0 : i1 + 1]:
        ex, ey = px - ax, py - ay
        # Every point of this segment is at least |e| - n from the robot: if that cannot
        # beat the best so far (with a margin far above round-off), skip the segment.
        if ex * ex + ey * ey > (n + reach) * (n + reach) * (1.0 + 1e-6):
            continue
        along = (ex * dx + ey * dy) / n  # foot of the perpendicular
        along = 0.0 if along < 0.0 else (n if along > n else along)
        s = c + along
        s = lo if s < lo else (hi if s > hi else s)
        t = (s - c) / n
        ex = ax + t * dx - px
        ey = ay + t * dy - py
        d2 = ex * ex + ey * ey
        if d2 < best:  # strict: among equally close points the first (smallest s)
            best, s_best, reach = d2, s, math.sqrt(d2)
    return s_best


def _lookahead(path: Path, px: float, py: float, L: float, s0: float, window: float):
    """The search of :func:`find_lookahead` on Python floats; returns plain numbers."""
    table = _path_table(path)
    xs, ys, cum, segments = table
    length = path.length
    s_p = _project(table, length, px, py, s0, s0 + window)
    # the projection's point (Path.point_at)
    i = min(max(bisect.bisect_right(cum, s_p) - 1, 0), len(segments) - 1)
    ax, ay, dx, dy, n, c = segments[i]
    t = (s_p - c) / n
    qx, qy = ax + t * dx, ay + t * dy
    if math.hypot(qx - px, qy - py) >= L:
        return qx, qy, s_p, s_p, False
    # First vertex strictly after the projection, then the first vertex at or beyond L:
    # distance is convex along each segment, so that vertex's segment holds the crossing.
    k0 = bisect.bisect_right(cum, s_p)
    k = k0
    n_pts = len(xs)
    while k < n_pts and math.hypot(xs[k] - px, ys[k] - py) < L:
        k += 1
    if k == n_pts:
        return xs[-1], ys[-1], s_p, length, True
    Ax, Ay, s_A = (qx, qy, s_p) if k == k0 else (xs[k - 1], ys[k - 1], cum[k - 1])
    Dx, Dy = xs[k] - Ax, ys[k] - Ay
    # |A + t D - P|^2 = L^2: A is inside the circle, pts[k] is not, so the larger root
    # of  a t^2 + b t + c = 0  lies in (0, 1].
    ex, ey = Ax - px, Ay - py
    a = Dx * Dx + Dy * Dy
    b = 2.0 * (Dx * ex + Dy * ey)
    c = ex * ex + ey * ey - L * L
    t = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    t = min(max(t, 0.0), 1.0)
    return Ax + t * Dx, Ay + t * Dy, s_p, s_A + t * math.sqrt(a), False


@functools.lru_cache(maxsize=32)
def _path_arrays(path: Path):
    """The table of :func:`_path_table` as numpy arrays, for a batch of robots: (xs, ys, cum, seg)."""
    xs, ys, cum, segments = _path_table(path)
    return np.array(xs), np.array(ys), np.array(cum), np.array(segments).T.copy()


@functools.lru_cache(maxsize=32)
def _path_segment_rows(path: Path) -> np.ndarray:
    """The six segment columns of :func:`_path_arrays`, then the midpoints' x, y and the half
    lengths, as rows of one (9, 2 n) array, each padded with
    as many copies of the last segment as there are segments: ``rows[:, i : i + w]`` is then the
    window of ``w`` segments from ``i``, clamped at the end, for any ``i`` and ``w`` up to ``n``."""
    seg = _path_arrays(path)[3]
    ax, ay, dx, dy, n = seg[:5]
    seg = np.concatenate([seg, [ax + dx / 2.0, ay + dy / 2.0, n / 2.0]])  # + midpoints, half lengths
    rows = np.concatenate([seg, np.repeat(seg[:, -1:], seg.shape[1], axis=1)], axis=1)
    rows.flags.writeable = False  # cached: shared by every call
    return rows


def _first_true(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis (the axis length where there is none)."""
    return np.where(mask.any(axis=-1), mask.argmax(axis=-1), mask.shape[-1])


@functools.lru_cache(maxsize=256)
def _windows(path: Path, first: int, stop: int, width: int) -> np.ndarray:
    """Rows ``first:stop`` of :func:`_path_segment_rows` as windows of ``width`` columns: a read-only
    view ``(stop - first, columns - width + 1, width)``, cached (``sliding_window_view`` checks its
    arguments at a cost larger than the arithmetic it serves here)."""
    return np.lib.stride_tricks.sliding_window_view(_path_segment_rows(path)[first:stop], width, axis=1)


def _project_batch(path, i0, width, inside, px, py, lo, hi):
    """The window search of :func:`_project` for B robots over segments ``i0 .. i0 + width - 1``.

    Returns the squared distance to the closest point of each robot's window and that point's
    arc length (the first of equally close points, as the loop).
    """
    # segments i0 .. i0 + width - 1 of each row (the last one repeated past the end): whole
    # windows of the padded columns, all six gathered by one index, (6, B, width)
    ax, ay, dx, dy, n, c = np.take(_windows(path, 0, 6, width), i0, axis=1)  # contiguous, unlike [:, i0]
    pxc, pyc = px[:, None], py[:, None]
    # the same operations as _project, in place (no temporaries of shape (B, width) per step)
    ex, ey = pxc - ax, pyc - ay
    along = ex * dx
    np.multiply(ey, dy, out=ey)
    along += ey
    along /= n
    np.maximum(along, 0.0, out=along)
    np.minimum(along, n, out=along)
    s = np.add(c, along, out=along)
    np.maximum(s, lo[:, None], out=s)
    np.minimum(s, hi[:, None], out=s)
    t = np.subtract(s, c, out=ex)
    t /= n
    ex = np.multiply(t, dx, out=dx)  # ax + t * dx - px
    ex += ax
    ex -= pxc
    ey = np.multiply(t, dy, out=dy)
    ey += ay
    ey -= pyc
    d2 = np.multiply(ex, ex, out=ex)
    np.multiply(ey, ey, out=ey)
    d2 += ey
    d2[~inside] = np.inf
    j = d2.argmin(axis=1)
    rows = np.arange(px.shape[0])
    return d2[rows, j], s[rows, j]


#: Segments the batch projection searches first (a robot is near the start of its window).
_BAND = 6


def _lookahead_batch(path: Path, px, py, L: float, s0, window: float):
    """:func:`_lookahead` for B robots at once: the same search and formulas, as arrays (B,)."""
    xs, ys, cum, (sax, say, sdx, sdy, sn, sc) = _path_arrays(path)
    length = path.length
    n_seg, n_pts = sn.size, xs.size
    B = px.shape[0]
    # the projection on the window [lo, hi]: every overlapping segment at once (_project)
    lo = np.minimum(np.maximum(s0, 0.0), length)
    hi = np.minimum(np.maximum(s0 + window, 0.0), length)
    i0 = np.minimum(np.searchsorted(cum[1:], lo, side="left"), n_seg - 1)
    i1 = np.maximum(np.searchsorted(cum[:n_seg], hi, side="right") - 1, i0)
    width = int((i1 - i0).max()) + 1 if B else 1
    inside = np.arange(width) <= (i1 - i0)[:, None]
    if width <= _BAND:
        _, s_p = _project_batch(path, i0, width, inside, px, py, lo, hi)
    else:
        # The first few segments of a window hold its projection almost always (the window starts
        # at the last one). A segment further on is left out only where it cannot be as close: no
        # point of it is nearer than its midpoint's distance less half its length, and that bound
        # must beat the best distance by far more than round-off. The other rows search their whole
        # window, so every row gets the whole search's answer.
        d2, s_p = _project_batch(path, i0, _BAND, inside[:, :_BAND], px, py, lo, hi)
        mx, my, half = np.take(_windows(path, 6, 9, width - _BAND), i0 + _BAND, axis=1)
        reach = np.sqrt(d2) * (1.0 + 1e-9) + 1e-9
        ex, ey = mx - px[:, None], my - py[:, None]
        np.multiply(ex, ex, out=ex)
        np.multiply(ey, ey, out=ey)
        ex += ey
        half += reach[:, None]
        np.multiply(half, half, out=half)
        maybe = ((ex <= half) & inside[:, _BAND:]).any(axis=1)
        if maybe.any():
            r = np.flatnonzero(maybe)
            _, s_p[r] = _project_batch(path, i0[r], width, inside[r], px[r], py[r], lo[r], hi[r])
    # the projection's point (Path.point_at)
    k0 = np.searchsorted(cum, s_p, side="right")  # the first vertex strictly after the projection
    i = np.minimum(np.maximum(k0 - 1, 0), n_seg - 1)
    t = (s_p - sc[i]) / sn[i]
    qx, qy = sax[i] + t * sdx[i], say[i] + t * sdy[i]
    reach = np.hypot(qx - px, qy - py)
    off_path = reach >= L
    # the first vertex after the projection at or beyond L, a few vertices at a time
    k = np.full(B, n_pts)
    todo = ~off_path
    # A vertex whose arc length past the projection plus the robot's distance to the path is
    # below L is inside the circle (a chord is no longer than its arc): start after those
    # (with a margin far above round-off), as the loop would have skipped them one by one.
    near = np.searchsorted(cum, s_p + (L - reach) - 1e-9 * (1.0 + L), side="left")
    start = np.maximum(k0, np.minimum(near, n_pts))
    chunk = 4
    while todo.any():
        r = np.flatnonzero(todo)
        kk = start[r, None] + np.arange(chunk)
        ok = kk < n_pts
        kk = np.minimum(kk, n_pts - 1)
        out = ok & (np.hypot(xs[kk] - px[r, None], ys[kk] - py[r, None]) >= L)
        j = _first_true(out)
        found = j < chunk
        k[r[found]] = start[r[found]] + j[found]
        spent = ~found & ~ok[:, -1]  # ran past the last vertex: the rest of the path is inside
        todo[r[found | spent]] = False
        start[r] += chunk
        chunk *= 2
    at_end = ~off_path & (k == n_pts)
    kc = np.minimum(k, n_pts - 1)
    first = k == k0
    Ax = np.where(first, qx, xs[kc - 1])
    Ay = np.where(first, qy, ys[kc - 1])
    s_A = np.where(first, s_p, cum[kc - 1])
    Dx, Dy = xs[kc] - Ax, ys[kc] - Ay
    ex, ey = Ax - px, Ay - py
    a = Dx * Dx + Dy * Dy
    b = 2.0 * (Dx * ex + Dy * ey)
    cq = ex * ex + ey * ey - L * L
    cross = ~off_path & ~at_end
    a_safe = np.where(cross, a, 1.0)
    tt = (-b + np.sqrt(np.maximum(b * b - 4.0 * a_safe * cq, 0.0))) / (2.0 * a_safe)
    tt = np.minimum(np.maximum(tt, 0.0), 1.0)
    tx = np.where(off_path, qx, np.where(at_end, xs[-1], Ax + tt * Dx))
    ty = np.where(off_path, qy, np.where(at_end, ys[-1], Ay + tt * Dy))
    s_t = np.where(off_path, s_p, np.where(at_end, length, s_A + tt * np.sqrt(a_safe)))
    return tx, ty, s_p, s_t, at_end


def _to_robot_frame(pose: np.ndarray, target: np.ndarray):
    """Target coordinates ``(x_r, y_r)`` in the robot's frame: x forward, y to the left."""
    th = pose[..., 2]
    dx = target[..., 0] - pose[..., 0]
    dy = target[..., 1] - pose[..., 1]
    c, s = np.cos(th), np.sin(th)
    return c * dx + s * dy, -s * dx + c * dy


def find_lookahead(path: Path, position, lookahead: float, progress: float = 0.0,
                   search_window: float | None = None) -> LookaheadPoint:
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
    position : array_like, shape (2,)
        Robot position ``[x, y]`` in metres.
    lookahead : float
        Lookahead distance ``L_d`` in metres, > 0.
    progress : float, optional
        Progress returned by the previous call (m), >= 0; 0 at the start.
        Values past the end of the path are clamped to its length.
    search_window : float, optional
        How far past ``progress`` the projection is searched (m), > 0. It must
        exceed the distance the robot drives between calls. Default
        ``3 * lookahead``.

    Returns
    -------
    LookaheadPoint
        ``(target, progress, target_progress, at_end)``.

    Notes
    -----
    The search runs on Python floats: a control loop calls this once per robot
    and step, where numpy's per-call overhead would dominate. The path's
    vertices are converted once per :class:`~lfteach.paths.Path` (it is
    immutable) and cached. The tests hold it equal to the same search written
    with numpy (``_find_lookahead_vectorised``).

    Examples
    --------
    >>> from lfteach.paths import straight
    >>> p = straight()                            # (5, 25) -> (45, 25)
    >>> la = find_lookahead(p, [10.0, 26.2], 2.0)  # 1.2 m left of the path
    >>> la.target.round(6), la.progress, round(la.target_progress, 6)
    (array([11.6, 25. ]), 5.0, 6.6)
    >>> find_lookahead(p, [44.0, 25.0], 2.0, progress=38.0)   # the last 1 m
    LookaheadPoint(target=array([45., 25.]), progress=39.0, target_progress=40.0, at_end=True)
    """
    path = _check_path(path)
    px, py = _floats("position", position, 2)
    L = _positive("lookahead", lookahead)
    s0 = min(_nonnegative("progress", progress), path.length)
    window = 3.0 * L if search_window is None else _positive("search_window", search_window)
    tx, ty, s_p, s_t, at_end = _lookahead(path, px, py, L, s0, window)
    return LookaheadPoint(np.array([tx, ty]), s_p, s_t, at_end)


def _find_lookahead_vectorised(path: Path, position, lookahead: float, progress: float = 0.0,
                               search_window: float | None = None) -> LookaheadPoint:
    """:func:`find_lookahead` written with numpy over the whole window and path.

    The same search, as array operations (:meth:`Path.project`,
    :meth:`Path.point_at`, distances to every vertex ahead). It is the
    reference the loop in :func:`_lookahead` is tested against; the loop is
    several times faster for one robot because it stops at the first vertex
    outside the lookahead circle and pays no per-call numpy overhead.
    """
    path = _check_path(path)
    P = _check_single("position", position, 2)
    L = check_positive("lookahead", lookahead)
    s0 = min(check_nonnegative("progress", progress), path.length)
    window = 3.0 * L if search_window is None else check_positive("search_window", search_window)

    s_p = path.project(P, s0, s0 + window)
    q = path.point_at(s_p)
    pts = path.points
    cum = path.cumulative_length
    # First vertex strictly after the projection.
    k0 = int(np.searchsorted(cum, s_p, side="right"))
    if float(np.hypot(*(q - P))) >= L:
        return LookaheadPoint(q, s_p, s_p, False)
    # Distance from the robot is convex along each segment, so the first vertex
    # at or beyond L tells which segment holds the first crossing of the circle.
    dist = np.hypot(pts[k0:, 0] - P[0], pts[k0:, 1] - P[1])
    outside = np.flatnonzero(dist >= L)
    if outside.size == 0:
        return LookaheadPoint(pts[-1].copy(), s_p, path.length, True)
    k = k0 + int(outside[0])
    A, s_A = (q, s_p) if k == k0 else (pts[k - 1], float(cum[k - 1]))
    D = pts[k] - A
    # |A + t D - P|^2 = L^2: A is inside the circle, pts[k] is not, so the larger
    # root of  a t^2 + b t + c = 0  lies in (0, 1].
    a = float(D @ D)
    b = 2.0 * float(D @ (A - P))
    c = float((A - P) @ (A - P)) - L * L
    t = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    t = min(max(t, 0.0), 1.0)
    target = A + t * D
    return LookaheadPoint(target, s_p, s_A + t * math.sqrt(a), False)


def pure_pursuit_curvature(pose, target, *, min_distance: float = 1e-3):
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


def saturate_wheel_speeds(v, omega, wheel_radius: float, wheel_base: float,
                          max_wheel_speed: float):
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
    if type(v) is float and type(omega) is float:      # one command: plain floats, same rule
        if not math.isfinite(v):
            raise ValueError(f"v must be finite, got {v!r}")
        if not math.isfinite(omega):
            raise ValueError(f"omega must be finite, got {omega!r}")
        wmax = check_positive("max_wheel_speed", max_wheel_speed)
        wl, wr = body_to_wheel(v, omega, wheel_radius, wheel_base)
        fastest = max(abs(wl), abs(wr))
        scale = wmax / fastest if fastest > wmax else 1.0
        return v * scale, omega * scale
    vv = np.asarray(v, dtype=float)
    ww = np.asarray(omega, dtype=float)
    if not np.isfinite(vv).all():
        raise ValueError(f"v must be finite, got {vv.tolist()!r}")
    if not np.isfinite(ww).all():
        raise ValueError(f"omega must be finite, got {ww.tolist()!r}")
    wmax = check_positive("max_wheel_speed", max_wheel_speed)
    wl, wr = body_to_wheel(vv, ww, wheel_radius, wheel_base)
    fastest = np.maximum(np.abs(wl), np.abs(wr))
    scale = np.where(fastest > wmax, wmax / np.where(fastest > wmax, fastest, 1.0), 1.0)
    v_out, w_out = vv * scale, ww * scale
    if v_out.ndim == 0 and w_out.ndim == 0:
        return float(v_out), float(w_out)
    return v_out, w_out


def pure_pursuit_step(path: Path, pose, progress: float, *, lookahead: float, speed: float,
                      wheel_radius: float, wheel_base: float, max_wheel_speed: float,
                      goal_tolerance: float = 0.1,
                      search_window: float | None = None) -> PurePursuitCommand:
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
        robot ``i`` alone (tested).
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
    if not isinstance(progress, float | int) and np.ndim(progress) == 1:
        return _pure_pursuit_batch(path, pose, progress, lookahead, speed, wheel_radius, wheel_base,
                                   max_wheel_speed, goal_tolerance, search_window)
    path = _check_path(path)
    px, py, th = _floats("pose", pose, 3)
    L = _positive("lookahead", lookahead)
    v_cruise = _nonnegative("speed", speed)
    r = _positive("wheel_radius", wheel_radius)
    b = _positive("wheel_base", wheel_base)
    wmax = _positive("max_wheel_speed", max_wheel_speed)
    tol = _positive("goal_tolerance", goal_tolerance)
    s0 = min(_nonnegative("progress", progress), path.length)
    window = 3.0 * L if search_window is None else _positive("search_window", search_window)

    # One robot, so everything below is on Python floats: the same formulas as
    # find_lookahead, pure_pursuit_curvature and saturate_wheel_speeds (tested equal).
    tx, ty, s_p, _, at_end = _lookahead(path, px, py, L, s0, window)
    c, s = math.cos(th), math.sin(th)
    dx, dy = tx - px, ty - py
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy  # target in the robot's frame
    d = math.hypot(x_r, y_r)
    if x_r < 0.0 and d >= 1e-3:
        # Target behind: the arc through it widens as it moves straight behind
        # (kappa -> 0, the robot would drive away). Turn as for alpha = +/-90 deg
        # instead, the tightest pure pursuit arc at this distance; left on a tie.
        kappa = -2.0 / d if y_r < 0.0 else 2.0 / d
    else:
        d2 = x_r**2 + y_r**2
        kappa = 0.0 if d2 < 1e-3 * 1e-3 else 2.0 * y_r / d2  # Eq. (26), erratum 3
    xs, ys = _path_table(path)[:2]
    d_end = math.hypot(xs[-1] - px, ys[-1] - py)
    done = at_end and d_end <= tol
    if done:
        v = omega = 0.0
    else:
        v = v_cruise * min(1.0, d_end / L) if at_end else v_cruise
        omega = v * kappa
        # saturate_wheel_speeds: scale v and omega together if a wheel is too fast
        half_track = omega * b / 2.0
        fastest = max(abs((v - half_track) / r), abs((v + half_track) / r))
        if fastest > wmax:
            scale = wmax / fastest
            v, omega = v * scale, omega * scale
    return PurePursuitCommand(v, omega, kappa, np.array([tx, ty]), s_p, at_end, done)


def _pure_pursuit_batch(path, pose, progress, lookahead, speed, wheel_radius, wheel_base,
                        max_wheel_speed, goal_tolerance, search_window) -> PurePursuitCommand:
    """:func:`pure_pursuit_step` for poses (B, 3): the same formulas, as arrays."""
    path = _check_path(path)
    x = check_vector("pose", pose, 3)
    B = x.shape[0]
    prog = np.asarray(progress, dtype=float)
    if x.ndim != 2 or prog.shape != (B,):
        raise ValueError(f"pose must have shape (B, 3) with progress (B,), got {x.shape} and {prog.shape}")
    if not (np.isfinite(prog).all() and (prog >= 0.0).all()):
        raise ValueError(f"progress must be finite and >= 0, got {prog.tolist()!r}")
    L = check_positive("lookahead", lookahead)
    v_cruise = check_nonnegative("speed", speed)
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    wmax = check_positive("max_wheel_speed", max_wheel_speed)
    tol = check_positive("goal_tolerance", goal_tolerance)
    window = 3.0 * L if search_window is None else check_positive("search_window", search_window)
    s0 = np.minimum(np.broadcast_to(prog, (B,)), path.length)
    px, py, th = (np.ascontiguousarray(x[:, i]) for i in range(3))  # rows of a (B, 3): strided views
    tx, ty, s_p, _, at_end = _lookahead_batch(path, px, py, L, s0, window)
    c, s = np.cos(th), np.sin(th)
    dx, dy = tx - px, ty - py
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    d = np.hypot(x_r, y_r)
    behind = (x_r < 0.0) & (d >= 1e-3)
    d2 = x_r**2 + y_r**2
    near = d2 < 1e-3 * 1e-3
    with np.errstate(divide="ignore", invalid="ignore"):  # the rows where d is 0 are replaced
        ahead = np.where(near, 0.0, 2.0 * y_r / np.where(near, 1.0, d2))  # Eq. (26), erratum 3
        kappa = np.where(behind, np.where(y_r < 0.0, -2.0 / d, 2.0 / d), ahead)
    xs, ys = _path_table(path)[:2]
    d_end = np.hypot(xs[-1] - px, ys[-1] - py)
    done = at_end & (d_end <= tol)
    v = np.where(at_end, v_cruise * np.minimum(1.0, d_end / L), v_cruise)
    omega = v * kappa
    half_track = omega * b / 2.0
    fastest = np.maximum(np.abs((v - half_track) / r), np.abs((v + half_track) / r))
    scale = np.where(fastest > wmax, wmax / np.where(fastest > wmax, fastest, 1.0), 1.0)
    fast = fastest > wmax
    v = np.where(done, 0.0, np.where(fast, v * scale, v))
    omega = np.where(done, 0.0, np.where(fast, omega * scale, omega))
    return PurePursuitCommand(v, omega, kappa, np.stack([tx, ty], axis=-1), s_p, at_end, done)
