"""Pure pursuit written out for speed: the twins of :mod:`lfteach.pure_pursuit`.

:mod:`lfteach.pure_pursuit` writes each step of the controller once, with numpy
broadcasting over leading axes. That is the version to read. This module holds
the same search and formulas twice more, for the two ways the system runs it:

* on Python floats, for one robot (:func:`find_lookahead`,
  :func:`pure_pursuit_step`, :func:`saturate_wheel_speeds`): a single run calls
  them once per robot and step, where numpy's fixed cost per call would
  dominate. The projection walks the segments of the window only and skips
  the ones that cannot be closer; the vertex search stops at the first vertex
  outside the lookahead circle;
* on rows, for a Monte Carlo batch (:func:`pure_pursuit_step_rows`): poses
  ``(B, 3)`` with progresses ``(B,)``. The textbook compares every robot with
  every segment; this searches each robot's first :data:`BAND` segments of its
  window, then the whole window only for the robots whose answer might lie
  further on, and the vertices a few at a time from the first one that can be
  outside the circle.

Each function has its textbook namesake's signature and return types and gives
its results (equal, or within 1e-12; ``tests/test_engine_pursuit.py``). The
inputs are the system's, already validated: the configuration is not checked
again here, only that the values of a step are finite.
"""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np

from lfteach.paths import Path
from lfteach.pure_pursuit import MIN_DISTANCE, LookaheadPoint, PurePursuitCommand

__all__ = ["BAND", "find_lookahead", "pure_pursuit_step", "pure_pursuit_step_rows", "saturate_wheel_speeds"]

#: Relative margin above round-off when a segment is skipped because it cannot beat the closest one.
SKIP_MARGIN = 1e-6
#: Margin (relative and absolute, m) far above round-off in the bounds of the rows' search.
ROWS_MARGIN = 1e-9
#: Segments the rows' projection searches first (a robot is near the start of its window).
BAND = 6


def _floats(name: str, value) -> list:
    """A point or pose as a list of Python floats; NaN or inf raise (a bug upstream, never silent)."""
    out = value.tolist() if isinstance(value, np.ndarray) else [float(v) for v in value]
    if not all(map(math.isfinite, out)):
        raise ValueError(f"{name} must be finite, got {out!r}")
    return out


# ----------------------------------------------------------------- one robot, Python floats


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
    segments = list(
        zip(
            pts[:-1, 0].tolist(),
            pts[:-1, 1].tolist(),
            seg[:, 0].tolist(),
            seg[:, 1].tolist(),
            seg_len.tolist(),
            cum[:-1].tolist(),
            strict=True,
        )
    )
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
        if ex * ex + ey * ey > (n + reach) * (n + reach) * (1.0 + SKIP_MARGIN):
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


def find_lookahead(
    path: Path, position, lookahead: float, progress: float = 0.0, search_window: float | None = None
) -> LookaheadPoint:
    """:func:`lfteach.pure_pursuit.find_lookahead` for one robot, on Python floats."""
    px, py = _floats("position", position)
    s0 = min(progress, path.length)
    window = 3.0 * lookahead if search_window is None else search_window
    tx, ty, s_p, s_t, at_end = _lookahead(path, px, py, lookahead, s0, window)
    return LookaheadPoint(np.array([tx, ty]), s_p, s_t, at_end)


def saturate_wheel_speeds(v, omega, wheel_radius: float, wheel_base: float, max_wheel_speed: float):
    """:func:`lfteach.pure_pursuit.saturate_wheel_speeds` for one command, on Python floats."""
    if not math.isfinite(v):
        raise ValueError(f"v must be finite, got {v!r}")
    if not math.isfinite(omega):
        raise ValueError(f"omega must be finite, got {omega!r}")
    half_track = omega * wheel_base / 2.0  # lfteach.kinematics.body_to_wheel
    fastest = max(abs((v - half_track) / wheel_radius), abs((v + half_track) / wheel_radius))
    scale = max_wheel_speed / fastest if fastest > max_wheel_speed else 1.0
    return v * scale, omega * scale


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
    """:func:`lfteach.pure_pursuit.pure_pursuit_step` for one robot, on Python floats."""
    px, py, th = _floats("pose", pose)
    L = lookahead
    s0 = min(progress, path.length)
    window = 3.0 * L if search_window is None else search_window
    tx, ty, s_p, _, at_end = _lookahead(path, px, py, L, s0, window)
    c, s = math.cos(th), math.sin(th)
    dx, dy = tx - px, ty - py
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy  # target in the robot's frame
    d = math.hypot(x_r, y_r)
    if x_r < 0.0 and d >= MIN_DISTANCE:
        # Target behind: turn as for alpha = +/-90 deg, the tightest pure pursuit arc at this
        # distance; left on a tie.
        kappa = -2.0 / d if y_r < 0.0 else 2.0 / d
    else:
        d2 = x_r**2 + y_r**2
        kappa = 0.0 if d2 < MIN_DISTANCE * MIN_DISTANCE else 2.0 * y_r / d2  # Eq. (26), erratum 3
    xs, ys = _path_table(path)[:2]
    d_end = math.hypot(xs[-1] - px, ys[-1] - py)
    done = at_end and d_end <= goal_tolerance
    if done:
        v = omega = 0.0
    else:
        v = speed * min(1.0, d_end / L) if at_end else speed
        v, omega = saturate_wheel_speeds(v, v * kappa, wheel_radius, wheel_base, max_wheel_speed)
    return PurePursuitCommand(v, omega, kappa, np.array([tx, ty]), s_p, at_end, done)


# ----------------------------------------------------------------- a batch of robots, rows


@functools.lru_cache(maxsize=32)
@functools.lru_cache(maxsize=32)
def _path_arrays(path: Path):
    """The table of :func:`_path_table` as numpy arrays, for a batch of robots: (xs, ys, cum, seg).

    Cached, read-only: building them costs as much as a path is long (a path of many laps).
    """
    xs, ys, cum, segments = _path_table(path)
    arrays = np.array(xs), np.array(ys), np.array(cum), np.array(segments).T.copy()
    for a in arrays:
        a.flags.writeable = False
    return arrays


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
    # gathered, then made contiguous (numpy's take would copy the whole view first: a path of many laps)
    ax, ay, dx, dy, n, c = np.ascontiguousarray(_windows(path, 0, 6, width)[:, i0])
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
    if width <= BAND:
        _, s_p = _project_batch(path, i0, width, inside, px, py, lo, hi)
    else:
        # The first few segments of a window hold its projection almost always (the window starts
        # at the last one). A segment further on is left out only where it cannot be as close: no
        # point of it is nearer than its midpoint's distance less half its length, and that bound
        # must beat the best distance by far more than round-off. The other rows search their whole
        # window, so every row gets the whole search's answer.
        d2, s_p = _project_batch(path, i0, BAND, inside[:, :BAND], px, py, lo, hi)
        mx, my, half = np.ascontiguousarray(_windows(path, 6, 9, width - BAND)[:, i0 + BAND])
        reach = np.sqrt(d2) * (1.0 + ROWS_MARGIN) + ROWS_MARGIN
        ex, ey = mx - px[:, None], my - py[:, None]
        np.multiply(ex, ex, out=ex)
        np.multiply(ey, ey, out=ey)
        ex += ey
        half += reach[:, None]
        np.multiply(half, half, out=half)
        maybe = ((ex <= half) & inside[:, BAND:]).any(axis=1)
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
    near = np.searchsorted(cum, s_p + (L - reach) - ROWS_MARGIN * (1.0 + L), side="left")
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


def pure_pursuit_step_rows(
    path: Path,
    pose,
    progress,
    *,
    lookahead: float,
    speed: float,
    wheel_radius: float,
    wheel_base: float,
    max_wheel_speed: float,
    goal_tolerance: float = 0.1,
    search_window: float | None = None,
) -> PurePursuitCommand:
    """:func:`lfteach.pure_pursuit.pure_pursuit_step` for poses ``(B, 3)`` and progresses ``(B,)``."""
    x = np.asarray(pose, dtype=float)
    B = x.shape[0]
    if not np.isfinite(x).all():
        raise ValueError(f"pose must be finite, got {x.tolist()!r}")
    L, v_cruise, r, b, wmax, tol = lookahead, speed, wheel_radius, wheel_base, max_wheel_speed, goal_tolerance
    window = 3.0 * L if search_window is None else search_window
    s0 = np.minimum(np.broadcast_to(np.asarray(progress, dtype=float), (B,)), path.length)
    px, py, th = (np.ascontiguousarray(x[:, i]) for i in range(3))  # rows of a (B, 3): strided views
    tx, ty, s_p, _, at_end = _lookahead_batch(path, px, py, L, s0, window)
    c, s = np.cos(th), np.sin(th)
    dx, dy = tx - px, ty - py
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    d = np.hypot(x_r, y_r)
    behind = (x_r < 0.0) & (d >= MIN_DISTANCE)
    d2 = x_r**2 + y_r**2
    near = d2 < MIN_DISTANCE * MIN_DISTANCE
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
