"""Tests for lfteach.paths: the Path type, the built-in paths and CSV path files."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pathlib

import numpy as np
import pytest

from lfteach.angles import angle_diff
from lfteach.paths import (
    PATH_NAMES,
    Path,
    builtin_path,
    circle,
    figure_eight,
    lane_change,
    load_path_csv,
    save_path_csv,
    straight,
)

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "paths"
MAP = 50.0


def signed_curvature(points: np.ndarray) -> np.ndarray:
    """Curvature of the circle through each three consecutive vertices (Menger), signed."""
    a, b, c = points[:-2], points[1:-1], points[2:]
    u, w = b - a, c - b
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    return 2.0 * cross / (
        np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1) * np.linalg.norm(c - a, axis=1)
    )


# ----------------------------------------------------------------- built-in paths


@pytest.mark.parametrize("name", PATH_NAMES)
def test_builtin_paths_are_strictly_inside_the_map(name):
    p = builtin_path(name)
    assert isinstance(p, Path) and p.name == name
    assert (p.points > 0.0).all() and (p.points < MAP).all()
    assert p.inside_map(MAP)
    big = builtin_path(name, map_size=200.0)
    assert (big.points > 0.0).all() and (big.points < 200.0).all()
    assert big.length > 3.9 * p.length  # the defaults scale with the map


@pytest.mark.parametrize("name", PATH_NAMES)
def test_builtin_paths_bend_gently_enough_for_a_2m_lookahead(name):
    p = builtin_path(name)
    if len(p.points) >= 3:
        assert np.abs(signed_curvature(p.points)).max() <= 1.0 / 5.0


def test_figure_eight_turns_both_ways_and_crosses_itself():
    p = figure_eight()
    k = signed_curvature(p.points)
    assert k.max() > 0.1 and k.min() < -0.1
    # Half-way round, the lap passes the start again in a different direction.
    half = p.length / 2
    np.testing.assert_allclose(p.point_at(half), p.points[0], atol=1e-9)
    assert abs(angle_diff(p.heading_at(half), p.heading_at(0.0))) > 1.0
    np.testing.assert_allclose(p.points[-1], p.points[0], atol=1e-12)  # a closed lap


def test_circle_and_lane_change_shapes():
    c = circle()
    r = np.hypot(c.points[:, 0] - 25.0, c.points[:, 1] - 25.0)
    np.testing.assert_allclose(r, 15.0, atol=1e-12)
    assert (signed_curvature(c.points) > 0).all()  # counter-clockwise throughout
    lc = lane_change()
    np.testing.assert_allclose(lc.points[[0, -1]], [[5.0, 20.0], [45.0, 30.0]], atol=1e-12)
    k = signed_curvature(lc.points)
    assert k.max() > 0.05 and k.min() < -0.05  # an S: left, then right
    assert (np.diff(lc.points[:, 0]) > 0).all()


def test_builtin_path_rejects_an_unknown_name_and_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"^name") as err:
        builtin_path("spiral")
    for name in PATH_NAMES:
        assert name in str(err.value)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: figure_eight(map_size=-1.0), "map_size"),
        (lambda: figure_eight(n_points=3), "n_points"),
        (lambda: figure_eight(n_points=20.5), "n_points"),
        (lambda: figure_eight(half_width=30.0), "map_size and half_width"),
        (lambda: circle(radius=0.0), "radius"),
        (lambda: circle(radius=26.0), "map_size and radius"),
        (lambda: lane_change(offset=float("nan")), "offset"),
        (lambda: lane_change(transition=41.0), "transition"),
        (lambda: lane_change(offset=40.0), "map_size and offset"),
        (lambda: straight(start=[1.0, 1.0], end=[1.0, 1.0]), "end"),
        (lambda: straight(end=[60.0, 1.0]), "map_size, start and end"),
    ],
)
def test_generators_reject_bad_parameters_by_name(call, field):
    with pytest.raises(ValueError, match=r"^" + field):
        call()


# ----------------------------------------------------------------- the Path type


def test_cumulative_length_and_length_against_a_direct_sum():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 50.0, size=(30, 2))
    p = Path(pts)
    expected = [0.0]
    for a, b in itertools.pairwise(pts):
        expected.append(expected[-1] + math.dist(a, b))
    np.testing.assert_allclose(p.cumulative_length, expected, rtol=1e-13)
    assert isinstance(p.length, float)
    assert p.length == pytest.approx(expected[-1], rel=1e-13)
    np.testing.assert_allclose(p.point_at(p.cumulative_length), pts, atol=1e-12)


def test_point_at_and_heading_at_on_a_straight():
    p = straight(start=[10.0, 6.0], end=[40.0, 46.0])  # length 50, heading atan2(4, 3)
    assert p.length == pytest.approx(50.0)
    np.testing.assert_allclose(p.point_at(0.0), [10.0, 6.0])
    np.testing.assert_allclose(p.point_at(50.0), [40.0, 46.0])
    np.testing.assert_allclose(p.point_at(25.0), [25.0, 26.0])
    np.testing.assert_allclose(p.point_at(-5.0), [10.0, 6.0])  # clamped
    np.testing.assert_allclose(p.point_at(1e6), [40.0, 46.0])
    assert p.point_at(np.zeros((4, 3))).shape == (4, 3, 2)
    h = p.heading_at(12.0)
    assert isinstance(h, float) and h == pytest.approx(math.atan2(4.0, 3.0))
    assert p.heading_at([0.0, 50.0]).shape == (2,)


def test_heading_at_follows_the_circle_tangent():
    p = circle()
    s = np.linspace(0.0, p.length, 57)
    xy = p.point_at(s)
    tangent = np.arctan2(xy[:, 1] - 25.0, xy[:, 0] - 25.0) + np.pi / 2
    # a chord's direction is within half the chord's angle (pi/200) of the tangent
    assert np.abs(angle_diff(p.heading_at(s), tangent)).max() <= np.pi / 200 + 1e-9


def test_project_matches_a_dense_search_within_the_window():
    p = figure_eight()
    rng = np.random.default_rng(7)
    s_dense = np.linspace(0.0, p.length, 200_001)
    xy_dense = p.point_at(s_dense)
    for _ in range(40):
        xy = rng.uniform(5.0, 45.0, size=2)
        lo = rng.uniform(0.0, p.length)
        hi = lo + rng.uniform(0.0, 20.0)
        s = p.project(xy, lo, hi)
        assert lo <= s <= min(hi, p.length)
        inside = (s_dense >= lo) & (s_dense <= hi)
        best = np.hypot(*(xy_dense[inside] - xy).T).min()
        assert np.hypot(*(p.point_at(s) - xy)) <= best + 1e-9


def test_project_window_keeps_the_figure_eight_crossing_apart():
    p = figure_eight()
    centre = p.points[0]
    assert p.project(centre, 0.0, 6.0) == pytest.approx(0.0, abs=1e-9)
    assert p.project(centre, 48.0, 54.0) == pytest.approx(p.length / 2, abs=1e-9)
    assert p.project(centre, 100.0, 200.0) == pytest.approx(p.length, abs=1e-9)
    with pytest.raises(ValueError, match=r"^s_max"):
        p.project(centre, 10.0, 5.0)
    with pytest.raises(ValueError, match=r"^xy"):
        p.project([1.0, float("nan")])


def test_arrays_are_copied_and_read_only():
    pts = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 3.0]])
    p = Path(pts)
    pts[0, 0] = 99.0
    assert p.points[0, 0] == 1.0
    with pytest.raises(ValueError):
        p.points[0, 0] = 5.0
    with pytest.raises(ValueError):
        p.cumulative_length[1] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.name = "other"
    renamed = dataclasses.replace(p, name="other")
    assert renamed.name == "other" and renamed.length == p.length


def test_consecutive_duplicates_are_dropped():
    p = Path([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    np.testing.assert_array_equal(p.points, [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    assert p.length == 3.0
    closed = Path([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])  # not consecutive: kept
    assert len(closed.points) == 4


@pytest.mark.parametrize(
    ("points", "name", "field"),
    [
        ([[0.0, 0.0]], "p", "points"),
        ([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]], "p", "points"),
        ([0.0, 1.0, 2.0], "p", "points"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], "p", "points"),
        ([[0.0, 0.0], [np.nan, 1.0]], "p", "points"),
        ([[0.0, 0.0], [np.inf, 1.0]], "p", "points"),
        ([["a", "b"], ["c", "d"]], "p", "points"),
        ([[0.0, 0.0], [1.0, 1.0]], 7, "name"),
    ],
)
def test_path_rejects_bad_input_by_field(points, name, field):
    with pytest.raises(ValueError, match=r"^" + field):
        Path(points, name=name)


def test_bad_arc_lengths_and_map_sizes_are_rejected():
    p = straight()
    with pytest.raises(ValueError, match=r"^s must be finite"):
        p.point_at(float("nan"))
    with pytest.raises(ValueError, match=r"^map_size"):
        p.inside_map(0.0)
    assert not Path([[-1.0, 5.0], [5.0, 5.0]]).inside_map(MAP)


# ----------------------------------------------------------------- CSV files


@pytest.mark.parametrize(("stem", "generator"), [("figure_eight", figure_eight),
                                                 ("lane_change", lane_change)])
def test_shipped_csv_equals_its_generator_to_a_millimetre(stem, generator):
    f = DATA / f"{stem}.csv"
    first = f.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("#")
    assert "metres" in f.read_text(encoding="utf-8").split("x,y")[0]
    p = load_path_csv(f, map_size=MAP)
    ref = generator()
    assert p.name == stem
    assert p.points.shape == ref.points.shape
    assert np.abs(p.points - ref.points).max() <= 0.5e-3 + 1e-9  # rounded to the mm
    assert p.length == pytest.approx(ref.length, abs=1e-2)


@pytest.mark.parametrize("name", PATH_NAMES)
def test_csv_round_trip(tmp_path, name):
    ref = builtin_path(name)
    f = tmp_path / f"{name}.csv"
    save_path_csv(ref, f, comment="test\nunits: metres")
    back = load_path_csv(f, map_size=MAP)
    assert np.abs(back.points - ref.points).max() <= 0.5e-3 + 1e-9
    save_path_csv(ref, f, decimals=12)
    assert np.abs(load_path_csv(f).points - ref.points).max() <= 1e-11


def test_csv_allows_comments_blank_lines_spaces_and_crlf(tmp_path):
    f = tmp_path / "corner.csv"
    f.write_bytes(b"# a corner\r\n\r\n X , Y \r\n5, 5\r\n# half-way\r\n20 ,5\r\n\r\n20,20\r\n")
    p = load_path_csv(f, map_size=MAP)
    np.testing.assert_array_equal(p.points, [[5, 5], [20, 5], [20, 20]])
    assert p.name == "corner"
    assert load_path_csv(str(f)).length == 30.0


BAD_CSV = {
    "empty": ("", None, "empty"),
    "only_comments": ("# nothing\n\n# here\n", None, "empty"),
    "bad_header": ("# c\nx;y\n1;2\n", 2, "header"),
    "no_header": ("1.0,2.0\n3.0,4.0\n", 1, "header"),
    "three_header_columns": ("x,y,z\n1,2,3\n", 1, "header"),
    "non_numeric": ("x,y\n1,2\n3,abc\n", 3, "y is not a number"),
    "empty_value": ("x,y\n1,2\n,4\n", 3, "x is not a number"),
    "nan": ("x,y\n1,2\nnan,4\n", 3, "x must be finite"),
    "inf": ("x,y\n1,2\n3,inf\n", 3, "y must be finite"),
    "three_columns": ("x,y\n1,2\n3,4,5\n", 3, "expected 2 values"),
    "one_column": ("x,y\n1,2\n# c\n3\n", 4, "expected 2 values"),
    "one_point": ("x,y\n1,2\n", None, "at least 2"),
    "no_points": ("x,y\n", None, "at least 2"),
    "all_equal": ("x,y\n1,2\n1,2\n1,2\n", None, "2 distinct"),
    "outside_high": ("x,y\n1,2\n51,2\n", 3, "outside the map"),
    "outside_low": ("x,y\n1,2\n3,-0.5\n", 3, "outside the map"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_gives_a_value_error_naming_the_file_and_line(tmp_path, case):
    text, line, what = BAD_CSV[case]
    f = tmp_path / f"{case}.csv"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError) as err:
        load_path_csv(f, map_size=MAP)
    msg = str(err.value)
    assert msg.startswith(f"file '{f}'")
    assert what in msg
    if line is not None:
        assert f"line {line}:" in msg


def test_unreadable_or_missing_csv_names_the_file(tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(ValueError, match=r"nope.csv' does not exist"):
        load_path_csv(missing)
    with pytest.raises(ValueError, match=r"does not exist or is not a file"):
        load_path_csv(tmp_path)  # a directory
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"x,y\n\xff\xfe\n")
    with pytest.raises(ValueError, match=r"binary.csv' cannot be read"):
        load_path_csv(binary)
    with pytest.raises(ValueError, match=r"^file must be a path"):
        load_path_csv(42)
    good = tmp_path / "good.csv"
    good.write_text("x,y\n1,1\n2,2\n")
    with pytest.raises(ValueError, match=r"^map_size"):
        load_path_csv(good, map_size=-5.0)
