"""Sensor models and noisy readers (Eqs. 5-8, 14-21, 27-33)."""

import numpy as np
import pytest

from lfteach import sensors as s
from lfteach.angles import angle_diff
from lfteach.kinematics import body_to_wheel

R_WHEEL, B_WHEEL = 0.05, 0.30
N = 200_000
#: Two roundings of a hypot, an atan2 or a wrap may differ in the last bit (relative, and rad).
LAST_BITS = 1e-12


def _std_band(sigma, n=N):
    """4-sigma band on a sample standard deviation (its sd is about sigma / sqrt(2n))."""
    return 4 * sigma / np.sqrt(2 * n)


def test_gps_noise_matches_sigma(rng):
    xy = np.broadcast_to([20.0, 30.0], (N, 2))
    z = s.read_gps(xy, rng, noise_std=0.5)
    err = z - xy
    assert np.abs(err.mean(axis=0)).max() < 4 * 0.5 / np.sqrt(N)
    np.testing.assert_allclose(err.std(axis=0), 0.5, atol=_std_band(0.5))
    assert abs(np.corrcoef(err.T)[0, 1]) < 4 / np.sqrt(N)


def test_gps_outage_gives_nan_and_keeps_the_stream(rng):
    xy = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    avail = np.array([True, False, True])
    a = s.read_gps(xy, np.random.default_rng(1), available=avail)
    b = s.read_gps(xy, np.random.default_rng(1))
    assert np.isnan(a[1]).all()
    np.testing.assert_array_equal(a[[0, 2]], b[[0, 2]])  # the outage did not shift the noise


def test_gps_clamp_to_map_and_its_bias(rng):
    """Eq. (33): fixes stay on the map; near an edge the clamp biases them inward."""
    xy = np.broadcast_to([0.1, 25.0], (N, 2))
    z = s.read_gps(xy, rng, noise_std=0.5, map_size=50.0)
    assert (z >= 0).all() and (z <= 50).all()
    assert z[:, 0].mean() - 0.1 > 0.1  # pushed inward by about 0.13 m
    assert abs(z[:, 1].mean() - 25.0) < 0.01


def test_a_clamped_fix_past_the_edge_leaves_a_robot_off_the_map_where_it_is(rng):
    """``gps_fix_to_fuse``: a robot 5 m off the map gets fixes clamped to x = 0 (Eq. 33). Fused whole,
    they drag its estimate onto the edge; with the clamped coordinate left out (the clamp's slope is
    0 past the edge) the estimate stays off the map and is honest, and y is still fused. A robot
    inside the map near its edge keeps every coordinate (slope 1 there)."""
    from lfteach import ekf
    truth, R = np.array([-5.0, 20.0, 0.0]), 0.5**2 * np.eye(2)
    ends = {}
    for name, pick in (("whole", lambda z, x: z), ("fused part", lambda z, x: s.gps_fix_to_fuse(z, x, 40.0))):
        x, P = truth + [0.3, -0.4, 0.0], np.diag([0.5, 0.5, 0.01])
        for _ in range(200):
            z = s.read_gps(truth, rng, noise_std=0.5, map_size=40.0)
            u = ekf.update(x, P, pick(z, x), s.gps_model, s.gps_jacobian, R)
            x, P = (u.x, u.P) if u.accepted else (x, P)
        ends[name] = x, P
    (x_whole, _), (x_part, P_part) = ends["whole"], ends["fused part"]
    assert x_whole[0] > -1.0                                  # pulled 4+ m, onto the edge
    assert abs(x_part[0] - truth[0]) < 3 * np.sqrt(P_part[0, 0])   # where it is, within its own sigma
    assert abs(x_part[1] - truth[1]) < 0.15 and P_part[1, 1] < 0.01   # y fused all along
    assert P_part[0, 0] > 0.1                                 # x learnt nothing from the clamped fixes
    near = s.gps_fix_to_fuse([[0.0, 20.0], [40.0, 3.0]], [[0.4, 20.0], [39.0, 3.0]], 40.0)
    np.testing.assert_array_equal(near, [[0.0, 20.0], [40.0, 3.0]])   # the estimate on the map: kept
    np.testing.assert_array_equal(s.gps_fix_to_fuse([40.0, 7.0], [41.0, 7.0], None), [40.0, 7.0])


def test_gps_fix_validity():
    assert s.gps_fix_valid([10.0, 10.0], map_size=50.0)
    assert s.gps_fix_valid([30.0, 10.0], map_size=50.0)  # a jump is for the gate
    for bad in ([np.nan, 1.0], [np.inf, 1.0], [1.0, -np.inf], [2e6, 1.0], [1.0, -1e300]):
        assert not s.gps_fix_valid(bad)
    assert not s.gps_fix_valid([80.0, 10.0], map_size=50.0)
    np.testing.assert_array_equal(s.gps_fix_valid([[1.0, 1.0], [np.nan, 1.0]]), [True, False])


def test_encoder_noise_and_clamp(rng):
    w = np.broadcast_to([10.0, 12.0], (N, 2))
    z = s.read_encoders(w, rng, noise_std=0.05)
    np.testing.assert_allclose((z - w).std(axis=0), 0.05, atol=_std_band(0.05))
    assert np.abs((z - w).mean(axis=0)).max() < 4 * 0.05 / np.sqrt(N)
    z = s.read_encoders(
        np.broadcast_to([29.99, -29.99], (1000, 2)), rng, noise_std=0.05, max_wheel_speed=30.0
    )
    assert (np.abs(z) <= 30.0).all() and (np.abs(z) == 30.0).any()


def test_encoder_model_agrees_with_wheel_kinematics(rng):
    vs, ws = rng.uniform(-1.5, 1.5, 100), rng.uniform(-1, 1, 100)
    x = np.column_stack([np.zeros((100, 3)), vs, ws])
    wl, wr = body_to_wheel(vs, ws, R_WHEEL, B_WHEEL)
    np.testing.assert_allclose(s.encoder_model(x, R_WHEEL, B_WHEEL), np.column_stack([wl, wr]))
    np.testing.assert_allclose(
        s.encoder_to_body(np.column_stack([wl, wr]), R_WHEEL, B_WHEEL), np.column_stack([vs, ws]), atol=1e-12
    )


def test_encoder_process_noise_matches_monte_carlo(rng):
    """V M V^T is the covariance of one step's pose change caused by wheel noise."""
    from lfteach.kinematics import unicycle_step

    x, dt, sigma = np.array([3.0, 4.0, 0.7]), 0.1, 0.5
    w_true = np.array([18.0, 22.0])
    zs = w_true + sigma * rng.standard_normal((N, 2))
    steps = unicycle_step(np.broadcast_to(x, (N, 3)), s.encoder_to_body(zs, R_WHEEL, B_WHEEL), dt)
    mc = np.cov(steps.T)
    Q = s.encoder_process_noise(x, dt, R_WHEEL, B_WHEEL, sigma)
    np.testing.assert_allclose(mc, Q, atol=2e-3 * np.abs(Q).max())


def test_camera_model_geometry():
    # leader 3 m ahead-left at 90 degrees: bearing +pi/2
    z = s.camera_model([1.0, 1.0, 0.0], [1.0, 4.0])
    np.testing.assert_allclose(z, [3.0, np.pi / 2])
    # the bearing is in the follower's frame: turning the follower changes it
    z = s.camera_model([1.0, 1.0, np.pi / 2], [1.0, 4.0])
    np.testing.assert_allclose(z, [3.0, 0.0], atol=1e-12)
    # straight behind is -pi (wrapped), never +pi
    z = s.camera_model([0.0, 0.0, 0.0], [-2.0, 0.0])
    assert z[1] == -np.pi


def test_camera_noise_matches_sigma(rng):
    x = np.broadcast_to([10.0, 10.0, 0.3], (N, 3))
    lead = np.broadcast_to([13.0, 14.0], (N, 2))
    z = s.read_camera(x, lead, rng, range_std=0.05, bearing_std=0.02)
    err = s.camera_residual(z, s.camera_model(x, lead))
    np.testing.assert_allclose(err.std(axis=0), [0.05, 0.02], rtol=4 / np.sqrt(2 * N))
    assert (np.abs(z[:, 1]) < np.pi).all()


def test_camera_reader_wraps_the_bearing(rng):
    x = np.broadcast_to([0.0, 0.0, 0.0], (1000, 3))
    lead = np.broadcast_to([-3.0, 0.0], (1000, 2))  # straight behind, alpha = -pi
    z = s.read_camera(x, lead, rng, bearing_std=0.05)
    assert ((z[:, 1] >= -np.pi) & (z[:, 1] < np.pi)).all()
    assert (z[:, 1] > 0).any() and (z[:, 1] < 0).any()  # noise spreads it across the cut


def test_camera_validity():
    """Case 12: too close, NaN/inf, outside the field of view: not usable."""
    ok = s.camera_reading_valid
    assert ok([3.0, 0.2])
    assert not ok([0.1, 0.2])  # below min range
    assert not ok([np.nan, 0.2]) and not ok([3.0, np.inf])
    assert not ok([3.0, 1.2], field_of_view=np.radians(120))
    assert ok([3.0, 1.0], field_of_view=np.radians(120))
    assert not ok([50.0, 0.0], max_range=20.0)
    np.testing.assert_array_equal(ok([[3.0, 0.0], [0.0, 0.0]]), [True, False])


def test_effective_noise_matches_monte_carlo_of_leader_uncertainty(rng):
    """Erratum 6: R_eff = R + J P_l J^T is the spread of z when the leader position is uncertain."""
    x = np.array([0.0, 0.0, 0.2])
    lead = np.array([4.0, 2.0])
    P_l = np.array([[0.04, 0.01], [0.01, 0.09]])
    R = s.noise_covariance(0.05, np.radians(1.0))
    leads = lead + rng.multivariate_normal(np.zeros(2), P_l, size=N)
    z = s.camera_model(np.broadcast_to(x, (N, 3)), leads)
    z = z + rng.standard_normal((N, 2)) * np.sqrt(np.diag(R))
    mc = np.cov(s.camera_residual(z, s.camera_model(x, lead)).T)
    np.testing.assert_allclose(s.camera_effective_noise(x, lead, R, P_l), mc, rtol=0.05, atol=1e-5)


@pytest.mark.parametrize(
    "call,field",
    [
        (lambda r: s.read_gps([0.0, 0.0], r, noise_std=-1.0), "noise_std"),
        (lambda r: s.read_gps([0.0, 0.0], r, map_size=0.0), "map_size"),
        (lambda r: s.read_encoders([0.0, 0.0], r, noise_std=np.nan), "noise_std"),
        (lambda r: s.read_encoders([0.0, 0.0], r, max_wheel_speed=-3.0), "max_wheel_speed"),
        (lambda r: s.read_encoders([0.0, 0.0, 0.0], r), "wheel_speeds_true"),
        (lambda r: s.read_camera([0.0, 0.0, 0.0], [1.0, 1.0], r, range_std=-0.1), "range_std"),
        (lambda r: s.camera_reading_valid([1.0, 0.0], min_range=-1.0), "min_range"),
        (lambda r: s.encoder_model(np.zeros(3), 0.05, 0.3), "x must be the augmented state"),
        (lambda r: s.noise_covariance(0.5, np.inf), r"stds\[1\]"),
        (lambda r: s.read_gps([0.0, 0.0], None), "rng must be a numpy.random.Generator"),
        (lambda r: s.read_encoders([0.0, 0.0], np.random.RandomState(0)), "rng"),
        (lambda r: s.read_camera([0.0, 0.0, 0.0], [1.0, 1.0], 42), "rng"),
    ],
)
def test_bad_input_names_the_field(rng, call, field):
    with pytest.raises(ValueError, match=field):
        call(rng)


def test_same_seed_same_readings():
    """Case 25: readers draw only from the generator passed in."""
    a = s.read_gps([[1.0, 2.0]] * 10, np.random.default_rng(7))
    b = s.read_gps([[1.0, 2.0]] * 10, np.random.default_rng(7))
    c = s.read_gps([[1.0, 2.0]] * 10, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_one_reading_equals_a_batch_of_one_and_draws_the_same(poses, leaders):
    """A reading of one robot and the same robot as a batch of one (a leading axis of 1).

    Both must give the same readings from generators with the same seed, and leave the
    generators in the same state (the same draws, in the same order).
    """
    flags = np.random.default_rng(5).random(len(poses)) < 0.8
    wheels = np.random.default_rng(6).uniform(-35.0, 35.0, (len(poses), 2))
    cases = [
        ("gps", {}),
        ("gps", {"map_size": 50.0, "noise_std": 2.0}),
        ("encoders", {}),
        ("encoders", {"max_wheel_speed": 30.0, "noise_std": 0.5}),
        ("camera", {"bearing_std": 0.3}),
    ]
    for sensor, kw in cases:
        g_one, g_array = np.random.default_rng(1), np.random.default_rng(1)
        one, array = [], []
        for pose, leader, wheel, ok in zip(poses, leaders, wheels, flags, strict=True):
            if sensor == "gps":
                one.append(s.read_gps(pose, g_one, available=bool(ok), **kw))
                array.append(s.read_gps(pose[None], g_array, available=np.array([ok]), **kw)[0])
            elif sensor == "encoders":
                one.append(s.read_encoders(wheel, g_one, **kw))
                array.append(s.read_encoders(wheel[None], g_array, **kw)[0])
            else:
                one.append(s.read_camera(pose, leader, g_one, available=bool(ok), **kw))
                array.append(
                    s.read_camera(pose[None], leader[None], g_array, available=np.array([ok]), **kw)[0]
                )
        assert g_one.bit_generator.state == g_array.bit_generator.state, sensor
        assert g_one.standard_normal() == g_array.standard_normal()
        one, array = np.array(one), np.array(array)
        if sensor == "camera":
            # numpy may round a 0-d hypot and a row's differently in the last bit; bearings on the circle
            np.testing.assert_allclose(one[flags, 0], array[flags, 0], rtol=LAST_BITS, atol=0)
            assert np.abs(angle_diff(one[flags, 1], array[flags, 1])).max() <= LAST_BITS
        else:
            np.testing.assert_array_equal(one, array)  # bit for bit
        if sensor != "encoders":
            assert np.isnan(one[~flags]).all() and np.isfinite(one[flags]).all()


def test_readers_with_supplied_noise_equal_readers_drawing_it():
    # noise= (a batch's pre-drawn standard normals) gives the reading a generator that drew
    # the same numbers gives: per reading and stacked, with outages and clamping
    rng = np.random.default_rng(5)
    n_read = 50
    poses = np.column_stack([rng.uniform(-1, 51, (n_read, 2)), rng.uniform(-4, 4, n_read)])
    leaders = poses[:, :2] + rng.uniform(-5, 5, (n_read, 2))
    wheels = rng.uniform(-31, 31, (n_read, 2))
    flags = rng.random(n_read) < 0.7
    draws = np.random.default_rng(9).standard_normal((n_read, 2))
    cases = [
        ("gps", {"map_size": 50.0, "noise_std": 2.0}),
        ("encoders", {"max_wheel_speed": 30.0, "noise_std": 0.5}),
        ("camera", {"bearing_std": 0.3, "range_std": 0.2}),
    ]
    for sensor, kw in cases:
        g = np.random.default_rng(9)  # draws the same numbers, one reading at a time
        one = []
        for pose, leader, wheel, ok in zip(poses, leaders, wheels, flags, strict=True):
            if sensor == "gps":
                one.append(s.read_gps(pose, g, available=bool(ok), **kw))
            elif sensor == "encoders":
                one.append(s.read_encoders(wheel, g, **kw))
            else:
                one.append(s.read_camera(pose, leader, g, available=bool(ok), **kw))
        one = np.array(one)
        if sensor == "gps":
            batch = s.read_gps(poses, noise=draws, available=flags, **kw)
        elif sensor == "encoders":
            batch = s.read_encoders(wheels, noise=draws, **kw)
        else:
            batch = s.read_camera(poses, leaders, noise=draws, available=flags, **kw)
        assert batch.shape == (n_read, 2)
        if sensor == "camera":
            np.testing.assert_allclose(batch[flags, 0], one[flags, 0], rtol=LAST_BITS, atol=0)
            assert np.abs(angle_diff(batch[flags, 1], one[flags, 1])).max() <= LAST_BITS
            assert np.isnan(batch[~flags]).all()
        else:
            np.testing.assert_array_equal(batch, one)
    # by hand: 0.5 m noise, draws (1, -2) move the fix by (+0.5, -1.0)
    np.testing.assert_array_equal(s.read_gps([[3.0, 4.0]], noise=[[1.0, -2.0]]), [[3.5, 3.0]])


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: s.read_gps([[0.0, 0.0]], noise=[[0.0, 0.0, 0.0]]), "noise"),
        (lambda: s.read_gps([[0.0, 0.0]], np.random.default_rng(0), noise=[[0.0, 0.0]]), "read_gps"),
        (lambda: s.read_encoders([[0.0, 0.0]], noise=[[np.nan, 0.0]]), "noise"),
        (lambda: s.read_camera([[0.0, 0.0, 0.0]], [[1.0, 1.0]], noise=[0.0, 0.0]), "noise"),
        (lambda: s.read_camera([[0.0, 0.0, 0.0]], [[1.0, 1.0]]), "rng"),
    ],
)
def test_readers_refuse_bad_supplied_noise(call, field):
    with pytest.raises(ValueError, match=field):
        call()
