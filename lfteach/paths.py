"""Predefined paths for the leader (Sec. VI of the paper) and CSV path files.

The paper's leader "navigates a predefined path" with pure pursuit but never
says which one. The course uses a small set of built-in paths, each a polyline
strictly inside the square map ``0..map_size`` (50 m by default):

================  ===========================================================
name              shape
================  ===========================================================
``figure_eight``  lemniscate of Bernoulli; turns both ways, crosses itself
``circle``        one counter-clockwise lap
``lane_change``   straight, S-curve to the next lane, straight
``straight``      a straight line along +x
================  ===========================================================

Their default sizes keep the radius of curvature at 6.7 m or more, so a robot at
1 m/s with a 2 m lookahead follows them closely. A path may also be read from a
CSV file with a header ``x,y`` (metres); :func:`save_path_csv` writes one. The
files in ``data/paths/`` were written with::

    save_path_csv(figure_eight(), "data/paths/figure_eight.csv", comment=...)

A :class:`Path` measures position along itself by arc length ``s`` (metres from
the first point). Pure pursuit uses :meth:`Path.project` to find how far along
the path the robot is, and :meth:`Path.point_at` to look ahead.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path as _FilePath

import numpy as np

from lfteach._validate import check_count, check_finite, check_positive, check_vector

__all__ = [
    "CLOSED_TOLERANCE",
    "PATH_NAMES",
    "Path",
    "builtin_path",
    "circle",
    "figure_eight",
    "lane_change",
    "load_path_csv",
    "save_path_csv",
    "straight",
]

PATH_NAMES = ("figure_eight", "circle", "lane_change", "straight")
#: A path whose last point is within this of its first (m) is closed: it can be driven lap after lap.
CLOSED_TOLERANCE = 0.01


@dataclass(frozen=True, eq=False, repr=False)
class Path:
    """A polyline path, measured by arc length from its first point.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Vertices ``[x, y]`` in metres, in driving order; N >= 2. They are copied
        and stored read-only. A point equal to the one before it is dropped (a
        zero-length segment has no direction); at least two distinct points
        must remain.
    name : str, optional
        A label for plots and messages.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        The vertices (m), read-only, repeated points removed.
    cumulative_length : ndarray, shape (N,)
        Arc length at each vertex (m): 0 at the first, :attr:`length` at the last.
        Read-only.
    length : float
        Total length of the path (m).

    Raises
    ------
    ValueError
        If ``points`` is not ``(N, 2)``, holds NaN or inf, or has fewer than two
        distinct points; if ``name`` is not a string.

    Examples
    --------
    >>> p = Path([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 10.0]], name="demo")
    >>> p
    Path(name='demo', n_points=3, length=11.0)
    >>> p.cumulative_length
    array([ 0.,  5., 11.])
    >>> p.point_at(2.5)
    array([1.5, 2. ])
    """

    points: np.ndarray
    name: str = "path"
    cumulative_length: np.ndarray = field(init=False)
    length: float = field(init=False)
    _segments: np.ndarray = field(init=False)  # (N-1, 2) vertex-to-vertex vectors, m
    _segment_lengths: np.ndarray = field(init=False)  # (N-1,), m, all > 0

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a str, got {self.name!r}")
        try:
            pts = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("points must be an array of numbers with shape (N, 2)") from None
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got shape {pts.shape}")
        if pts.shape[0] < 2:
            raise ValueError(f"points must hold at least 2 points, got {pts.shape[0]}")
        bad = ~np.isfinite(pts).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"points must be finite: row {i} is {pts[i].tolist()}")
        keep = np.concatenate(([True], (np.diff(pts, axis=0) != 0.0).any(axis=1)))
        pts = pts[keep]
        if pts.shape[0] < 2:
            raise ValueError("points must hold at least 2 distinct points, got all points equal")
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        cum = np.concatenate(([0.0], np.cumsum(seg_len)))
        for arr in (pts, seg, seg_len, cum):
            arr.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "cumulative_length", cum)
        object.__setattr__(self, "length", float(cum[-1]))
        object.__setattr__(self, "_segments", seg)
        object.__setattr__(self, "_segment_lengths", seg_len)

    def __repr__(self) -> str:
        n, length = len(self.points), round(self.length, 3)
        return f"Path(name={self.name!r}, n_points={n}, length={length!r})"

    def _locate(self, s):
        """Segment index and arc length into that segment for arc lengths ``s``."""
        s = np.asarray(s, dtype=float)
        if not np.isfinite(s).all():
            raise ValueError(f"s must be finite, got {s.tolist()!r}")
        s = np.clip(s, 0.0, self.length)
        # Segment i covers [cum[i], cum[i+1]); the end point belongs to the last one.
        i = np.clip(np.searchsorted(self.cumulative_length, s, side="right") - 1,
                    0, len(self._segment_lengths) - 1)
        return i, s - self.cumulative_length[i]

    def point_at(self, s) -> np.ndarray:
        """Point at arc length ``s`` along the path.

        Parameters
        ----------
        s : float or array_like, shape (...)
            Arc length from the first point, in metres. Values outside
            ``[0, length]`` are clamped to the path's ends.

        Returns
        -------
        ndarray, shape (..., 2)
            ``[x, y]`` in metres.

        Examples
        --------
        >>> p = straight()
        >>> p.point_at([0.0, 20.0, 1e9])
        array([[ 5., 25.],
               [25., 25.],
               [45., 25.]])
        """
        i, ds = self._locate(s)
        t = ds / self._segment_lengths[i]
        return self.points[i] + t[..., None] * self._segments[i]

    def heading_at(self, s):
        """Direction of the path's tangent at arc length ``s``.

        On a vertex the heading of the segment that starts there is returned
        (the last segment's at the end point).

        Parameters
        ----------
        s : float or array_like, shape (...)
            Arc length in metres, clamped to ``[0, length]``.

        Returns
        -------
        float or ndarray, shape (...)
            Heading in radians in ``[-pi, pi]``, counter-clockwise from +x. A
            Python ``float`` for scalar input.

        Examples
        --------
        >>> round(circle().heading_at(0.0), 3)     # first chord: pi/200 rad left of +x
        0.016
        >>> round(figure_eight().heading_at(0.0), 3)
        0.785
        """
        i, _ = self._locate(s)
        seg = self._segments[i]
        out = np.arctan2(seg[..., 1], seg[..., 0])
        if out.ndim == 0:
            return float(out)
        return out

    def project(self, xy, s_min: float = 0.0, s_max: float | None = None) -> float:
        """Arc length of the path point closest to ``xy``, searched in ``[s_min, s_max]``.

        Restricting the search to a window is what keeps a tracker's progress
        from jumping where the path comes close to or crosses itself (the figure
        eight's centre). Among equally close points the one with the smallest
        arc length is returned.

        Parameters
        ----------
        xy : array_like, shape (2,)
            A position ``[x, y]`` in metres.
        s_min : float, optional
            Start of the search window (m); clamped to ``[0, length]``.
        s_max : float, optional
            End of the search window (m), >= ``s_min``; clamped to
            ``[0, length]``. Default: the end of the path.

        Returns
        -------
        float
            Arc length in ``[s_min, s_max]`` (after clamping), in metres.

        Examples
        --------
        >>> p = straight()                       # (5, 25) -> (45, 25)
        >>> p.project([12.0, 30.0])
        7.0
        >>> p.project([12.0, 30.0], s_min=10.0)  # the window starts further on
        10.0
        """
        xy = check_vector("xy", xy, 2)
        if xy.shape != (2,):
            raise ValueError(f"xy must have shape (2,), got {xy.shape}")
        lo = check_finite("s_min", s_min)
        hi = self.length if s_max is None else check_finite("s_max", s_max)
        if hi < lo:
            raise ValueError(f"s_max must be >= s_min ({lo!r}), got {hi!r}")
        lo = min(max(lo, 0.0), self.length)
        hi = min(max(hi, 0.0), self.length)
        cum = self.cumulative_length
        # Segments [cum[i], cum[i+1]] that overlap the window [lo, hi].
        i0 = int(np.searchsorted(cum[1:], lo, side="left"))
        i1 = int(np.searchsorted(cum[:-1], hi, side="right")) - 1
        i0 = min(i0, len(self._segment_lengths) - 1)
        i1 = max(i1, i0)
        a = self.points[i0 : i1 + 1]
        d = self._segments[i0 : i1 + 1]
        n = self._segment_lengths[i0 : i1 + 1]
        along = np.clip(((xy - a) * d).sum(axis=1) / n, 0.0, n)  # foot of the perpendicular
        s = np.clip(cum[i0 : i1 + 1] + along, lo, hi)
        foot = a + ((s - cum[i0 : i1 + 1]) / n)[:, None] * d
        dist2 = ((foot - xy) ** 2).sum(axis=1)
        return float(s[int(np.argmin(dist2))])

    def inside_map(self, map_size: float) -> bool:
        """Whether every point lies in the square ``[0, map_size] x [0, map_size]``.

        The map is convex, so the segments between the points are inside too.

        Parameters
        ----------
        map_size : float
            Side of the square map in metres, > 0.

        Returns
        -------
        bool

        Examples
        --------
        >>> figure_eight().inside_map(50.0), figure_eight().inside_map(40.0)
        (True, False)
        """
        m = check_positive("map_size", map_size)
        return bool(((self.points >= 0.0) & (self.points <= m)).all())

    @property
    def closed(self) -> bool:
        """Whether the path ends where it starts (within :data:`CLOSED_TOLERANCE`), so it has laps.

        Examples
        --------
        >>> figure_eight().closed, circle().closed, lane_change().closed
        (True, True, False)
        """
        gap = self.points[-1] - self.points[0]
        return bool(np.hypot(gap[0], gap[1]) <= CLOSED_TOLERANCE)

    def repeated(self, laps: int) -> Path:
        """The path driven ``laps`` times over: one path, its arc length running on through the laps.

        Each lap starts where the one before ended (on a closed path, that is its
        own start), so a controller's progress grows without a jump from one lap
        to the next.

        Parameters
        ----------
        laps : int
            Number of laps, >= 1; more than one needs a :attr:`closed` path.

        Returns
        -------
        Path
            ``laps * length`` long (one lap: this path itself).

        Raises
        ------
        ValueError
            If ``laps`` is not an integer >= 1, or the path is open and ``laps > 1``.

        Examples
        --------
        >>> eight = figure_eight()
        >>> round(eight.repeated(3).length / eight.length, 9)
        3.0
        >>> lane_change().repeated(2)
        Traceback (most recent call last):
        ...
        ValueError: laps = 2 needs a closed path; lane_change ends 41.231 m from where it starts
        """
        n = check_count("laps", laps, 1)
        if n == 1:
            return self
        if not self.closed:
            gap = float(np.hypot(*(self.points[-1] - self.points[0])))
            raise ValueError(f"laps = {n} needs a closed path; {self.name} ends {gap:.3f} m "
                             "from where it starts")
        return Path(np.concatenate([self.points] * n), name=f"{self.name} x{n}")


# --------------------------------------------------------------------------- builders


def _strictly_inside(path: Path, map_size: float, fields: str) -> Path:
    pts = path.points
    if not ((pts > 0.0) & (pts < map_size)).all():
        lo, hi = pts.min(axis=0).round(3).tolist(), pts.max(axis=0).round(3).tolist()
        raise ValueError(
            f"{fields} put the {path.name} outside the map (0, {map_size:g}) m: "
            f"it spans x {lo[0]}..{hi[0]}, y {lo[1]}..{hi[1]}"
        )
    return path


def figure_eight(map_size: float = 50.0, n_points: int = 401, *,
                 half_width: float | None = None) -> Path:
    """A figure eight centred on the map: one lap of a lemniscate of Bernoulli.

        x = c + a sin(t) / (1 + cos(t)^2)
        y = c + a sin(t) cos(t) / (1 + cos(t)^2),     t in [0, 2 pi]

    The lap starts and ends at the centre ``(c, c)``, heading 45 degrees,
    runs clockwise round the right lobe and counter-clockwise round the left
    one, and crosses itself at the centre half-way. Its smallest radius of
    curvature is ``a / 3`` (at the lobes' tips); its height is ``a / sqrt(2)``.

    Parameters
    ----------
    map_size : float, optional
        Side of the square map (m), > 0; ``c = map_size / 2``.
    n_points : int, optional
        Number of vertices (>= 8), equally spaced in ``t``; the last repeats the first.
    half_width : float, optional
        ``a``, half the extent along x (m), > 0. Default ``0.4 * map_size``
        (20 m on the 50 m map: radius of curvature >= 6.7 m, length 105 m).

    Returns
    -------
    Path
        Named ``"figure_eight"``.

    Raises
    ------
    ValueError
        If a parameter is invalid or the eight does not fit strictly inside the map.

    Examples
    --------
    >>> p = figure_eight()
    >>> round(p.length, 1), p.points[0].tolist(), p.points[-1].round(9).tolist()
    (104.9, [25.0, 25.0], [25.0, 25.0])
    """
    m = check_positive("map_size", map_size)
    n = check_count("n_points", n_points, 8)
    a = 0.4 * m if half_width is None else check_positive("half_width", half_width)
    t = np.linspace(0.0, 2.0 * np.pi, n)
    s, c = np.sin(t), np.cos(t)
    den = 1.0 + c**2
    pts = np.column_stack((m / 2 + a * s / den, m / 2 + a * s * c / den))
    pts[-1] = pts[0]  # close the lap exactly
    return _strictly_inside(Path(pts, name="figure_eight"), m, "map_size and half_width")


def circle(map_size: float = 50.0, n_points: int = 201, *, radius: float | None = None) -> Path:
    """One counter-clockwise lap of a circle centred on the map.

    The lap starts and ends at the bottom of the circle, heading +x.

    Parameters
    ----------
    map_size : float, optional
        Side of the square map (m), > 0.
    n_points : int, optional
        Number of vertices (>= 8); the last repeats the first.
    radius : float, optional
        Radius in metres, > 0. Default ``0.3 * map_size`` (15 m on the 50 m map).

    Returns
    -------
    Path
        Named ``"circle"``.

    Examples
    --------
    >>> p = circle()
    >>> round(p.length, 2), round(2 * np.pi * 15.0, 2)   # the polygon is a bit shorter
    (94.24, 94.25)
    """
    m = check_positive("map_size", map_size)
    n = check_count("n_points", n_points, 8)
    r = 0.3 * m if radius is None else check_positive("radius", radius)
    t = np.linspace(-np.pi / 2, 1.5 * np.pi, n)
    pts = np.column_stack((m / 2 + r * np.cos(t), m / 2 + r * np.sin(t)))
    pts[-1] = pts[0]
    return _strictly_inside(Path(pts, name="circle"), m, "map_size and radius")


def lane_change(map_size: float = 50.0, n_points: int = 201, *,
                offset: float | None = None, transition: float | None = None) -> Path:
    """A lane change: straight, a smooth S-curve sideways by ``offset``, straight.

    The path runs along +x from ``x = 0.1 map_size`` to ``0.9 map_size``. In the
    middle, over a length ``transition``, it moves sideways on a half cosine,

        y = y0 + offset (1 - cos(pi u)) / 2,      u = (x - x_start) / transition,

    whose curvature is largest (``pi^2 offset / (2 transition^2)``) where the
    S begins and ends.

    Parameters
    ----------
    map_size : float, optional
        Side of the square map (m), > 0. The first lane is at ``y0 = 0.4 map_size``.
    n_points : int, optional
        Number of vertices (>= 8), equally spaced in x.
    offset : float, optional
        Sideways shift in metres (positive: to the left). Default ``0.2 map_size``
        (10 m on the 50 m map).
    transition : float, optional
        Length along x of the S-curve (m), > 0 and at most ``0.8 map_size``.
        Default ``0.4 map_size`` (20 m: radius of curvature >= 8.1 m).

    Returns
    -------
    Path
        Named ``"lane_change"``.

    Examples
    --------
    >>> p = lane_change()
    >>> p.points[[0, -1]]
    array([[ 5., 20.],
           [45., 30.]])
    """
    m = check_positive("map_size", map_size)
    n = check_count("n_points", n_points, 8)
    dy = 0.2 * m if offset is None else check_finite("offset", offset)
    w = 0.4 * m if transition is None else check_positive("transition", transition)
    x0, x1 = 0.1 * m, 0.9 * m
    if w > x1 - x0:
        raise ValueError(f"transition must be <= {x1 - x0:g} m (0.8 map_size), got {w!r}")
    x = np.linspace(x0, x1, n)
    u = np.clip((x - (x0 + x1 - w) / 2) / w, 0.0, 1.0)
    y = 0.4 * m + dy * (1.0 - np.cos(np.pi * u)) / 2.0
    return _strictly_inside(Path(np.column_stack((x, y)), name="lane_change"), m,
                            "map_size and offset")


def straight(map_size: float = 50.0, n_points: int = 2, *,
             start=None, end=None) -> Path:
    """A straight line, by default along +x across the middle of the map.

    Parameters
    ----------
    map_size : float, optional
        Side of the square map (m), > 0.
    n_points : int, optional
        Number of equally spaced vertices, >= 2.
    start, end : array_like, shape (2,), optional
        End points in metres. Defaults ``(0.1, 0.5) map_size`` and
        ``(0.9, 0.5) map_size``: (5, 25) to (45, 25) on the 50 m map.

    Returns
    -------
    Path
        Named ``"straight"``.

    Examples
    --------
    >>> straight(start=[10.0, 10.0], end=[40.0, 50.0 - 10.0]).length
    42.42640687119285
    """
    m = check_positive("map_size", map_size)
    n = check_count("n_points", n_points, 2)
    a = np.array([0.1 * m, 0.5 * m]) if start is None else check_vector("start", start, 2)
    b = np.array([0.9 * m, 0.5 * m]) if end is None else check_vector("end", end, 2)
    if a.shape != (2,) or b.shape != (2,):
        raise ValueError("start and end must have shape (2,)")
    if np.array_equal(a, b):
        raise ValueError(f"end must differ from start, got both {a.tolist()}")
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return _strictly_inside(Path(pts, name="straight"), m, "map_size, start and end")


def builtin_path(name: str, map_size: float = 50.0) -> Path:
    """A built-in path by name, with its default size for the given map.

    Parameters
    ----------
    name : str
        One of :data:`PATH_NAMES`: ``"figure_eight"``, ``"circle"``,
        ``"lane_change"``, ``"straight"``.
    map_size : float, optional
        Side of the square map (m), > 0.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``name`` is not a built-in path; the message lists the valid names.

    Examples
    --------
    >>> builtin_path("circle")
    Path(name='circle', n_points=201, length=94.244)
    >>> builtin_path("spiral")
    Traceback (most recent call last):
    ...
    ValueError: name must be one of 'figure_eight', 'circle', 'lane_change',
    'straight'; got 'spiral'
    """
    builders = {"figure_eight": figure_eight, "circle": circle,
                "lane_change": lane_change, "straight": straight}
    if name not in builders:
        valid = ", ".join(repr(k) for k in PATH_NAMES)
        raise ValueError(f"name must be one of {valid}; got {name!r}")
    return builders[name](map_size)


# --------------------------------------------------------------------------- CSV files


def _file_label(file) -> tuple[_FilePath, str]:
    if not isinstance(file, str | os.PathLike):
        raise ValueError(f"file must be a path (str or os.PathLike), got {file!r}")
    p = _FilePath(file)
    return p, f"file '{p}'"


def load_path_csv(file, map_size: float | None = None) -> Path:
    """Read a path from a CSV file with a header ``x,y`` (metres).

    Format: lines starting with ``#`` and blank lines are ignored anywhere; the
    first other line is the header ``x,y``; each further line is one point,
    two numbers separated by a comma, in driving order::

        # a right angle, metres
        x,y
        5.0,5.0
        20.0,5.0
        20.0,20.0

    Parameters
    ----------
    file : str or os.PathLike
        The CSV file.
    map_size : float, optional
        If given (m, > 0), every point must lie in ``[0, map_size]`` on both axes.

    Returns
    -------
    Path
        Named after the file (its name without the suffix).

    Raises
    ------
    ValueError
        For every problem, with a message that starts with the file's name and,
        where it helps, gives the line number: the file is missing or
        unreadable, has no header or a wrong one, a line does not have exactly
        two values, a value is not a number or not finite, a point is outside
        the map, or fewer than two distinct points are given.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> f = pathlib.Path(tmp.name) / "corner.csv"
    >>> _ = f.write_text("# metres\\nx,y\\n5,5\\n20,5\\n20,20\\n")
    >>> load_path_csv(f, map_size=50.0)
    Path(name='corner', n_points=3, length=30.0)
    >>> _ = f.write_text("x,y\\n5,5\\n20,five\\n")
    >>> load_path_csv(f)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: file '...corner.csv', line 3: y is not a number: 'five'
    >>> tmp.cleanup()
    """
    p, where = _file_label(file)
    limit = None if map_size is None else check_positive("map_size", map_size)
    if not p.is_file():
        raise ValueError(f"{where} does not exist or is not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where} cannot be read as UTF-8 text: {exc}") from None
    header_seen = False
    rows: list[tuple[float, float]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if not header_seen:
            if [c.lower() for c in cells] != ["x", "y"]:
                raise ValueError(
                    f"{where}, line {lineno}: the header must be 'x,y' (metres), got {line!r}"
                )
            header_seen = True
            continue
        if len(cells) != 2:
            raise ValueError(
                f"{where}, line {lineno}: expected 2 values 'x,y', got {len(cells)}: {line!r}"
            )
        values = []
        for label, cell in zip(("x", "y"), cells, strict=True):
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(
                    f"{where}, line {lineno}: {label} is not a number: {cell!r}"
                ) from None
            if not math.isfinite(value):
                raise ValueError(f"{where}, line {lineno}: {label} must be finite, got {cell!r}")
            values.append(value)
        if limit is not None and not all(0.0 <= v <= limit for v in values):
            raise ValueError(
                f"{where}, line {lineno}: point {values} is outside the map [0, {limit:g}] m"
            )
        rows.append((values[0], values[1]))
    if not header_seen:
        raise ValueError(f"{where} is empty: expected a header 'x,y' and at least 2 points")
    if len(rows) < 2:
        raise ValueError(f"{where} has {len(rows)} point(s); a path needs at least 2")
    try:
        return Path(np.array(rows), name=p.stem)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def save_path_csv(path: Path, file, *, decimals: int = 3, comment: str | None = None) -> None:
    """Write a path as CSV (header ``x,y``, metres) that :func:`load_path_csv` reads.

    Parameters
    ----------
    path : Path
        The path to write.
    file : str or os.PathLike
        Destination; overwritten if it exists.
    decimals : int, optional
        Decimal places kept (3: millimetres).
    comment : str, optional
        Text written first, each of its lines prefixed with ``# ``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> f = pathlib.Path(tmp.name) / "line.csv"
    >>> save_path_csv(straight(), f, comment="a straight line\\nunits: metres")
    >>> print(f.read_text())
    # a straight line
    # units: metres
    x,y
    5.000,25.000
    45.000,25.000
    <BLANKLINE>
    >>> tmp.cleanup()
    """
    if not isinstance(path, Path):
        raise ValueError(f"path must be a lfteach.paths.Path, got {type(path).__name__}")
    p, _ = _file_label(file)
    k = check_count("decimals", decimals, 0)
    lines = [] if comment is None else [f"# {c}".rstrip() for c in comment.splitlines()]
    lines.append("x,y")
    lines.extend(f"{x:.{k}f},{y:.{k}f}" for x, y in path.points)
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
