"""The engine's one-robot readers and motion equal the textbook's; a textbook row equals its single call.

:mod:`lfteach._engine.robot` holds the single run's twins of the sensor readers,
validity checks and motion of :mod:`lfteach.sensors` and
:mod:`lfteach.kinematics`, on Python floats. Each is held here equal to its
textbook namesake on seeded random input with the awkward corners mixed in
(NaN and inf readings, values exactly on a limit, a leader on top of its
follower or straight behind it, headings at the +/-pi cut), and each reader is
held to draw the same numbers in the same order (the golden record depends on
it). Then, for the textbook itself: row ``i`` of a batch call equals the call on
row ``i`` alone, which is what lets one broadcasting version serve a single run
and a Monte Carlo batch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfteach import kinematics, sensors
from lfteach._engine import robot
from lfteach.angles import angle_diff

#: math.hypot / math.atan2 / math.cos and numpy's may round differently in the last bit.
LAST_BITS = 1e-12
MAP = 50.0
WMAX = 30.0

#: Values a reading or a coordinate may take at the edges: limits exactly, beyond them, NaN, inf.
#: Just past a limit: the smallest step the checks must see.
PAST = 1e-9
EDGE = [
    *(0.0, -0.0, 1.0, -1.0, 0.2, math.pi, -math.pi),
    *(WMAX, -WMAX, WMAX + PAST, MAP, MAP + 10.0, MAP + 10.0 + PAST, -10.0, -10.0 - PAST),
    *(1e6, -1e6, 1e7, math.nan, math.inf, -math.inf),
]


def _with_edges(rng, values, p=0.3):
    """``values`` with about a fraction ``p`` of its entries replaced by :data:`EDGE` values."""
    picks = rng.choice(EDGE, size=values.shape)
    return np.where(rng.random(values.shape) < p, picks, values)


@pytest.fixture
def cases(rng, poses, leaders):
    """Follower poses, leader positions, wheel speeds and availability flags, awkward corners included."""
    n = len(poses)
    poses = poses.copy()
    leaders = leaders.copy()
    poses[:40, :2] = _with_edges(rng, poses[:40, :2], p=0.5)  # off the map, on its edge, NaN, inf
    leaders[40:50] = poses[40:50, :2]  # on top of the follower: d = 0
    leaders[50:60] = poses[50:60, :2] - [[3.0, 0.0]]  # straight behind
    poses[50:60, 2] = 0.0  # ... at a bearing of exactly -pi
    # a leader at an infinite distance: not both infinite (inf - inf has no meaning)
    leaders[:40] = np.where(np.isfinite(poses[:40, :2]), leaders[:40], 5.0)
    wheels = _with_edges(rng, rng.uniform(-35.0, 35.0, (n, 2)))
    flags = rng.random(n) < 0.8
    return poses, leaders, wheels, flags


def _same_reading(a, b, angle_last: bool):
    """Equal readings; a bearing (the last entry of a camera reading) compared on the circle."""
    assert type(a) is np.ndarray and a.shape == b.shape == (2,)
    if not angle_last:
        np.testing.assert_array_equal(a, b)
        return
    finite = np.isfinite(b)
    np.testing.assert_array_equal(a[~finite], b[~finite])  # NaN where NaN, inf where inf
    assert np.isfinite(a[finite]).all()
    if finite[0]:
        assert abs(a[0] - b[0]) <= LAST_BITS * max(1.0, abs(b[0]))
    if finite[1]:
        assert abs(angle_diff(a[1], b[1])) <= LAST_BITS


# ------------------------------------------------------------------ readers: same draws, same readings
READERS = [
    ("gps", {}),
    ("gps", {"map_size": MAP, "noise_std": 2.0}),
    ("gps", {"map_size": MAP, "noise_std": 0.0}),
    ("encoders", {}),
    ("encoders", {"max_wheel_speed": WMAX, "noise_std": 0.5}),
    ("encoders", {"max_wheel_speed": WMAX, "noise_std": 0.0}),  # a reading exactly at the limit stays
    ("camera", {}),
    ("camera", {"range_std": 0.3, "bearing_std": 0.3}),
]


def _read(module, sensor, pose, leader, wheel, ok, kw, **source):
    if sensor == "gps":
        return module.read_gps(pose, **source, available=ok, **kw)
    if sensor == "encoders":
        return module.read_encoders(wheel, **source, **kw)
    return module.read_camera(pose, leader, **source, available=ok, **kw)


@pytest.mark.parametrize(("sensor", "kw"), READERS)
@pytest.mark.parametrize("as_tuple", [True, False], ids=["floats", "array"])
def test_engine_readers_equal_the_textbook_and_draw_the_same(cases, sensor, kw, as_tuple):
    g_engine, g_book = np.random.default_rng(3), np.random.default_rng(3)
    for pose, leader, wheel, ok in zip(*cases, strict=True):
        args = (
            (tuple(pose.tolist()), tuple(leader.tolist()), tuple(wheel.tolist()))
            if as_tuple
            else (pose, leader, wheel)
        )
        got = _read(robot, sensor, *args, bool(ok), kw, rng=g_engine)
        want = _read(sensors, sensor, pose, leader, wheel, bool(ok), kw, rng=g_book)
        _same_reading(got, want, angle_last=sensor == "camera")
    # the same numbers drawn, in the same order: the streams are in the same state
    assert g_engine.bit_generator.state == g_book.bit_generator.state


@pytest.mark.parametrize(("sensor", "kw"), READERS)
def test_engine_readers_take_supplied_noise_as_the_textbook_does(cases, sensor, kw):
    draws = np.random.default_rng(4).standard_normal((len(cases[0]), 2))
    for pose, leader, wheel, ok, n in zip(*cases, draws, strict=True):
        got = _read(robot, sensor, tuple(pose.tolist()), leader, wheel, bool(ok), kw, noise=n)
        want = _read(sensors, sensor, pose, leader, wheel, bool(ok), kw, noise=n)
        _same_reading(got, want, angle_last=sensor == "camera")


def test_engine_readers_give_nan_when_unavailable_and_still_draw():
    g = np.random.default_rng(0)
    assert np.isnan(robot.read_gps((1.0, 2.0, 0.0), g, available=False)).all()
    assert np.isnan(robot.read_camera((1.0, 2.0, 0.0), (4.0, 6.0), g, available=False)).all()
    expected = np.random.default_rng(0)
    expected.standard_normal(4)
    assert g.bit_generator.state == expected.bit_generator.state


# ------------------------------------------------------------------ validity checks
@pytest.mark.parametrize("map_size", [None, MAP])
@pytest.mark.parametrize("margin", [10.0, 0.0])
def test_engine_gps_fix_valid_equals_the_textbook(rng, map_size, margin):
    zs = _with_edges(rng, rng.uniform(-70.0, 70.0, (400, 2)), p=0.5)
    for z in zs:
        for given in (z, z.tolist()):
            got = robot.gps_fix_valid(given, map_size, margin)
            assert got is sensors.gps_fix_valid(z, map_size, margin)


@pytest.mark.parametrize("map_size", [None, MAP])
def test_engine_gps_fix_to_fuse_equals_the_textbook(rng, map_size):
    zs = np.clip(rng.uniform(-20.0, MAP + 20.0, (400, 2)), 0.0, MAP)   # a third on an edge, clamped
    xys = rng.uniform(-10.0, MAP + 10.0, (400, 2))
    xys[::7] = np.where(rng.random((58, 2)) < 0.5, 0.0, MAP)          # the estimate exactly on an edge
    for z, xy in zip(zs, xys, strict=True):
        for given in ((z, xy), (z.tolist(), tuple(xy.tolist()))):
            got = robot.gps_fix_to_fuse(*given, map_size)
            np.testing.assert_array_equal(got, sensors.gps_fix_to_fuse(z, xy, map_size))


def test_engine_encoder_reading_valid_equals_the_textbook(rng):
    zs = _with_edges(rng, rng.uniform(-40.0, 40.0, (400, 2)), p=0.5)
    for z in zs:
        for given in (z, z.tolist()):
            assert robot.encoder_reading_valid(given, WMAX) is sensors.encoder_reading_valid(z, WMAX)


@pytest.mark.parametrize(
    "limits",
    [
        {},
        {"min_range": 0.2, "max_range": WMAX, "field_of_view": math.radians(90.0)},
        {"min_range": 0.0, "max_range": MAP, "field_of_view": 2.0},
    ],
)
def test_engine_camera_reading_valid_equals_the_textbook(rng, limits):
    zs = np.column_stack([rng.uniform(0.0, 60.0, 400), rng.uniform(-math.pi, math.pi, 400)])
    zs = _with_edges(rng, zs, p=0.4)
    zs[::7, 1] = limits.get("field_of_view", 2 * math.pi) / 2.0  # a bearing exactly at the edge of view
    for z in zs:
        for given in (z, z.tolist()):
            assert robot.camera_reading_valid(given, **limits) is sensors.camera_reading_valid(z, **limits)


# ------------------------------------------------------------------ motion
def test_engine_unicycle_step_floats_equals_the_textbook_step(poses, rng):
    u = rng.uniform([-2.0, -3.0], [2.0, 3.0], size=(len(poses), 2))
    u[:20] = 0.0  # standing still
    for x, ui in zip(poses, u, strict=True):
        for dt in (0.1, 0.05):
            got = robot.unicycle_step_floats(tuple(x.tolist()), float(ui[0]), float(ui[1]), dt)
            want = kinematics.unicycle_step(x, ui, dt)
            assert type(got) is tuple and all(type(c) is float for c in got)
            scale = max(1.0, np.abs(want[:2]).max())
            assert np.abs(np.subtract(got[:2], want[:2])).max() <= LAST_BITS * scale
            assert abs(angle_diff(got[2], want[2])) <= LAST_BITS
            assert -math.pi <= got[2] < math.pi


def test_engine_unicycle_step_floats_keeps_nan():
    x = robot.unicycle_step_floats((math.nan, 1.0, 0.5), 1.0, 0.0, 0.1)
    want = kinematics.unicycle_step([math.nan, 1.0, 0.5], [1.0, 0.0], 0.1)
    assert math.isnan(x[0]) and np.isnan(want[0])
    assert x[1:] == tuple(want[1:].tolist())


def test_engine_body_to_wheel_equals_the_textbook(rng):
    v, w = rng.uniform(-2.0, 2.0, 300), rng.uniform(-3.0, 3.0, 300)
    v[:10], w[10:20] = 0.0, 0.0
    for vi, wi in zip(v.tolist(), w.tolist(), strict=True):
        got = robot.body_to_wheel(vi, wi, 0.05, 0.3)
        assert got == kinematics.body_to_wheel(vi, wi, 0.05, 0.3)
        assert all(type(c) is float for c in got)


# ------------------------------------------------------------------ the textbook: a row of a batch = one call
@pytest.mark.parametrize(("sensor", "kw"), READERS)
def test_textbook_reader_row_equals_the_reader_on_that_row(cases, sensor, kw):
    """A batch drawing (B, 2) normals reads what B single calls drawing 2 each read, in the same order."""
    poses, leaders, wheels, flags = cases
    g_rows, g_batch = np.random.default_rng(6), np.random.default_rng(6)
    batch = _read(sensors, sensor, poses, leaders, wheels, flags, kw, rng=g_batch)
    assert batch.shape == (len(poses), 2)
    for i in range(len(poses)):
        one = _read(sensors, sensor, poses[i], leaders[i], wheels[i], bool(flags[i]), kw, rng=g_rows)
        _same_reading(one, batch[i], angle_last=sensor == "camera")
    assert g_rows.bit_generator.state == g_batch.bit_generator.state
    if sensor != "encoders":
        assert np.isnan(batch[~flags]).all()


def test_textbook_validity_row_equals_the_check_on_that_row(rng):
    zs = _with_edges(rng, rng.uniform(-70.0, 70.0, (300, 2)), p=0.5)
    checks = [
        lambda z: sensors.gps_fix_valid(z),
        lambda z: sensors.gps_fix_valid(z, MAP, 0.0),
        lambda z: sensors.encoder_reading_valid(z, WMAX),
        lambda z: sensors.camera_reading_valid(z, min_range=0.2, max_range=WMAX, field_of_view=2.0),
    ]
    for check in checks:
        batch = check(zs)
        assert batch.shape == (len(zs),) and batch.dtype == bool
        for z, b in zip(zs, batch, strict=True):
            assert check(z) is bool(b)
            assert check(z.tolist()) is bool(b)


def test_textbook_motion_row_equals_the_step_on_that_row(poses, rng):
    u = rng.uniform([-2.0, -3.0], [2.0, 3.0], size=(len(poses), 2))
    steps = kinematics.unicycle_step(poses, u, 0.1)
    Fs = kinematics.unicycle_jacobian_x(poses, u, 0.1)
    wl, wr = kinematics.body_to_wheel(u[:, 0], u[:, 1], 0.05, 0.3)
    v, w = kinematics.wheel_to_body(wl, wr, 0.05, 0.3)
    for i in range(len(poses)):
        np.testing.assert_array_equal(kinematics.unicycle_step(poses[i], u[i], 0.1), steps[i])
        np.testing.assert_array_equal(kinematics.unicycle_jacobian_x(poses[i], u[i], 0.1), Fs[i])
        one = kinematics.body_to_wheel(float(u[i, 0]), float(u[i, 1]), 0.05, 0.3)
        assert one == (wl[i], wr[i]) and all(type(c) is float for c in one)
        back = kinematics.wheel_to_body(one[0], one[1], 0.05, 0.3)
        assert back == (v[i], w[i]) and all(type(c) is float for c in back)
