"""Tests for lfteach.pure_pursuit: geometry (reliability case 23), lookahead search,
wheel saturation and closed-loop driving on the built-in paths."""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest

from lfteach.kinematics import body_to_wheel, unicycle_exact_step, unicycle_step
from lfteach.paths import Path, figure_eight, lane_change, straight
from lfteach.pure_pursuit import (
    bicycle_steering_angle,
    bicycle_yaw_rate,
    find_lookahead,
    pure_pursuit_curvature,
    pure_pursuit_step,
    saturate_wheel_speeds,
)

R, B, WMAX = 0.05, 0.30, 30.0  # wheel radius (m), wheel base (m), max wheel speed (rad/s)
DT = 0.1
ROBOT = {"wheel_radius": R, "wheel_base": B, "max_wheel_speed": WMAX}


def random_pose_and_target(rng, n, alpha_max=0.97 * np.pi):
    """Random poses; targets at bearing alpha (0 < |alpha| <= alpha_max) and distance d."""
    pose = np.column_stack((rng.uniform(-20, 20, n), rng.uniform(-20, 20, n),
                            rng.uniform(-np.pi, np.pi, n)))
    alpha = rng.choice([-1.0, 1.0], n) * rng.uniform(0.01, alpha_max, n)
    d = rng.uniform(0.01, 15.0, n)
    heading = pose[:, 2] + alpha
    target = pose[:, :2] + d[:, None] * np.column_stack((np.cos(heading), np.sin(heading)))
    return pose, target, alpha, d


# ----------------------------------------------------------------- geometry: case 23


def test_arc_of_curvature_kappa_ends_on_the_target():
    rng = np.random.default_rng(23)
    pose, target, alpha, d = random_pose_and_target(rng, 400)
    assert (alpha > 0).sum() > 150 and (alpha < 0).sum() > 150
    assert (np.abs(alpha) > np.pi / 2).sum() > 100  # plenty of targets behind-ish
    kappa = pure_pursuit_curvature(pose, target)
    assert kappa.shape == (400,)
    arc = 2.0 * alpha / kappa  # arc length to the target, m
    assert (arc > 0).all()
    # drive each arc at speed `arc` for 1 s: one batched exact step
    end = unicycle_exact_step(pose, np.column_stack((arc, arc * kappa)), 1.0)
    miss = np.hypot(*(end[:, :2] - target).T)
    assert miss.max() <= 1e-9
    np.testing.assert_allclose(kappa, 2.0 * np.sin(alpha) / d, rtol=1e-9)


def test_mirrored_target_gives_minus_kappa():
    rng = np.random.default_rng(1)
    pose, target, _, _ = random_pose_and_target(rng, 200)
    # reflect the target in the robot's heading line
    u = np.column_stack((np.cos(pose[:, 2]), np.sin(pose[:, 2])))
    rel = target - pose[:, :2]
    along = (rel * u).sum(axis=1, keepdims=True) * u
    mirrored = pose[:, :2] + 2 * along - rel
    np.testing.assert_allclose(pure_pursuit_curvature(pose, mirrored),
                               -pure_pursuit_curvature(pose, target), rtol=1e-9, atol=1e-12)


def test_target_straight_ahead_gives_zero():
    assert pure_pursuit_curvature([1.0, 2.0, 0.0], [5.0, 2.0]) == 0.0
    rng = np.random.default_rng(2)
    th = rng.uniform(-np.pi, np.pi, 100)
    d = rng.uniform(0.01, 20.0, 100)
    pose = np.column_stack((np.zeros(100), np.zeros(100), th))
    ahead = d[:, None] * np.column_stack((np.cos(th), np.sin(th)))
    assert np.abs(pure_pursuit_curvature(pose, ahead)).max() <= 1e-12


def test_target_closer_than_a_millimetre_gives_zero_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pure_pursuit_curvature([3.0, 4.0, 1.0], [3.0, 4.0]) == 0.0
        assert pure_pursuit_curvature([3.0, 4.0, 1.0], [3.0, 4.0 + 9e-4]) == 0.0
        k = pure_pursuit_curvature([0.0, 0.0, 0.0], [[0.0, 0.0], [0.0, 1e-6], [0.0, 2e-3]])
    np.testing.assert_array_equal(k[:2], [0.0, 0.0])
    assert k[2] == pytest.approx(2.0 / 2e-3)  # just outside: the real curvature
    assert pure_pursuit_curvature([0.0, 0.0, 0.0], [0.0, 0.5], min_distance=1.0) == 0.0


def test_target_behind_is_finite_and_bounded():
    rng = np.random.default_rng(4)
    n = 300
    pose = np.column_stack((rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)))
    alpha = rng.choice([-1.0, 1.0], n) * rng.uniform(np.pi / 2, np.pi, n)
    alpha[:10] = np.pi  # exactly behind
    d = rng.uniform(1e-3, 10.0, n)
    h = pose[:, 2] + alpha
    target = pose[:, :2] + d[:, None] * np.column_stack((np.cos(h), np.sin(h)))
    kappa = pure_pursuit_curvature(pose, target)
    assert np.isfinite(kappa).all()
    assert (np.abs(kappa) <= 2.0 / d * (1 + 1e-9)).all()
    # the controller turns the robot round, at kappa = 2 / d towards the target's side
    path = straight()
    for th, side in ((np.pi, 0.0), (np.pi - 1e-3, -1.0), (-np.pi + 0.3, 1.0)):
        cmd = pure_pursuit_step(path, [10.0, 25.0, th], 5.0, lookahead=2.0, speed=1.0, **ROBOT)
        np.testing.assert_allclose(cmd.target, [12.0, 25.0])
        assert abs(cmd.kappa) == pytest.approx(1.0)  # 2 / d with d = 2 m
        if side:  # straight behind (side 0) either way is right
            assert np.sign(cmd.kappa) == side
        wl, wr = body_to_wheel(cmd.v, cmd.omega, R, B)
        assert np.isfinite([cmd.v, cmd.omega, cmd.kappa]).all()
        assert max(abs(wl), abs(wr)) <= WMAX + 1e-9


def test_curvature_broadcasts_over_batch_axes_and_returns_floats():
    assert type(pure_pursuit_curvature([0.0, 0.0, 0.0], [1.0, 1.0])) is float
    poses = np.zeros((5, 1, 3))
    poses[:, 0, 2] = np.linspace(-1, 1, 5)
    targets = np.stack([np.linspace(1, 7, 7), np.ones(7)], axis=-1)[None]  # (1, 7, 2)
    k = pure_pursuit_curvature(poses, targets)
    assert k.shape == (5, 7)
    assert k[2, 3] == pure_pursuit_curvature(poses[2, 0], targets[0, 3])
    assert pure_pursuit_curvature(np.zeros((4, 3)), [1.0, 1.0]).shape == (4,)


def test_curvature_rejects_bad_input_by_name():
    with pytest.raises(ValueError, match=r"^pose"):
        pure_pursuit_curvature([0.0, np.nan, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"^pose"):
        pure_pursuit_curvature([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"^target"):
        pure_pursuit_curvature([0.0, 0.0, 0.0], [np.inf, 1.0])
    with pytest.raises(ValueError, match=r"^min_distance"):
        pure_pursuit_curvature([0.0, 0.0, 0.0], [1.0, 1.0], min_distance=0.0)


# ----------------------------------------------------------------- the paper's bicycle law


def test_bicycle_law_gives_the_same_turn_rate_as_v_kappa():
    rng = np.random.default_rng(26)
    pose, target, alpha, d = random_pose_and_target(rng, 200, alpha_max=np.pi / 2 - 0.01)
    v = rng.uniform(-2.0, 2.0, 200)
    kappa = pure_pursuit_curvature(pose, target)
    for wheelbase in (0.3, 1.0, 2.7):
        delta = bicycle_steering_angle(alpha, d, wheelbase)
        assert (np.abs(delta) < np.pi / 2).all()
        np.testing.assert_allclose(np.tan(delta), 2 * wheelbase * np.sin(alpha) / d, rtol=1e-12)
        np.testing.assert_allclose(bicycle_yaw_rate(v, delta, wheelbase), v * kappa,
                                   rtol=1e-9, atol=1e-12)
    assert type(bicycle_steering_angle(0.3, 2.0, 1.0)) is float
    assert bicycle_yaw_rate(1.0, 0.0, 1.0) == 0.0


def test_bicycle_functions_reject_bad_input_by_name():
    with pytest.raises(ValueError, match=r"^alpha"):
        bicycle_steering_angle(np.nan, 2.0, 1.0)
    with pytest.raises(ValueError, match=r"^lookahead"):
        bicycle_steering_angle(0.1, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"^wheelbase"):
        bicycle_steering_angle(0.1, 2.0, -1.0)
    with pytest.raises(ValueError, match=r"^delta"):
        bicycle_yaw_rate(1.0, np.pi / 2, 1.0)
    with pytest.raises(ValueError, match=r"^v"):
        bicycle_yaw_rate(np.inf, 0.1, 1.0)


# ----------------------------------------------------------------- wheel saturation


def test_saturation_keeps_the_curvature_and_puts_the_fastest_wheel_at_the_limit():
    rng = np.random.default_rng(5)
    v = rng.uniform(-3.0, 3.0, 500)
    omega = rng.uniform(-15.0, 15.0, 500)
    v[:5] = 0.0  # spinning on the spot
    vs, ws = saturate_wheel_speeds(v, omega, R, B, WMAX)
    wl, wr = body_to_wheel(v, omega, R, B)
    fast_before = np.maximum(np.abs(wl), np.abs(wr))
    wl, wr = body_to_wheel(vs, ws, R, B)
    fast_after = np.maximum(np.abs(wl), np.abs(wr))
    over = fast_before > WMAX
    assert over.sum() > 100 and (~over).sum() > 50
    np.testing.assert_allclose(fast_after[over], WMAX, rtol=1e-12)
    np.testing.assert_array_equal(vs[~over], v[~over])
    np.testing.assert_array_equal(ws[~over], omega[~over])
    # same curvature (omega / v), same direction: one common factor in (0, 1]
    np.testing.assert_allclose(ws * v, vs * omega, rtol=1e-12, atol=1e-12)
    scale = fast_after / fast_before
    np.testing.assert_allclose(vs, scale * v, rtol=1e-12, atol=1e-15)
    assert (scale <= 1 + 1e-12).all() and (scale > 0).all()


def test_saturation_scalar_and_validation():
    v, w = saturate_wheel_speeds(2.0, 0.0, R, B, WMAX)  # 40 rad/s on both wheels
    assert (type(v), type(w)) == (float, float)
    assert (v, w) == (1.5, 0.0)
    assert saturate_wheel_speeds(0.5, 0.2, R, B, WMAX) == (0.5, 0.2)
    with pytest.raises(ValueError, match=r"^max_wheel_speed"):
        saturate_wheel_speeds(1.0, 0.0, R, B, 0.0)
    with pytest.raises(ValueError, match=r"^wheel_radius"):
        saturate_wheel_speeds(1.0, 0.0, -R, B, WMAX)
    with pytest.raises(ValueError, match=r"^omega"):
        saturate_wheel_speeds(1.0, np.nan, R, B, WMAX)


# ----------------------------------------------------------------- the lookahead point


def dist_to_polyline(points, xy):
    """Distance from each xy (M, 2) to a polyline (N, 2), by brute force over all segments."""
    a, d = points[:-1], np.diff(points, axis=0)
    xy = np.atleast_2d(xy)[:, None, :]
    t = np.clip(((xy - a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    return np.sqrt((((a + t[..., None] * d) - xy) ** 2).sum(-1)).min(axis=1)


def test_lookahead_point_is_on_the_path_at_the_lookahead_distance_and_first():
    p = figure_eight()
    rng = np.random.default_rng(6)
    dense = np.linspace(0.0, p.length, 100_001)
    dense_xy = p.point_at(dense)
    for _ in range(60):
        s_true = rng.uniform(0.0, p.length - 10.0)
        L = rng.uniform(0.5, 4.0)
        # a position up to 0.8 L beside the path at s_true
        h = p.heading_at(s_true)
        off = rng.uniform(-0.8, 0.8) * L
        xy = p.point_at(s_true) + off * np.array([-np.sin(h), np.cos(h)])
        start = max(0.0, s_true - rng.uniform(0.0, 1.0))
        la = find_lookahead(p, xy, L, progress=start)
        assert la.progress >= start and not la.at_end
        assert la.target_progress > la.progress
        assert np.hypot(*(la.target - xy)) == pytest.approx(L, abs=1e-9)
        assert dist_to_polyline(p.points, la.target)[0] <= 1e-9
        np.testing.assert_allclose(p.point_at(la.target_progress), la.target, atol=1e-9)
        between = (dense > la.progress) & (dense < la.target_progress)
        assert (np.hypot(*(dense_xy[between] - xy).T) <= L + 1e-9).all()  # the first crossing


def test_lookahead_on_a_straight_by_hand():
    p = straight()  # (5, 25) -> (45, 25)
    la = find_lookahead(p, [10.0, 26.2], 2.0)
    np.testing.assert_allclose(la.target, [11.6, 25.0], atol=1e-12)  # 1.2-1.6-2 triangle
    assert (la.progress, la.target_progress, la.at_end) == (5.0, pytest.approx(6.6), False)
    assert type(la.progress) is float and type(la.target_progress) is float
    # the rest of the path is inside the circle: aim at the end
    la = find_lookahead(p, [44.0, 25.5], 2.0, progress=38.0)
    assert la.at_end and la.target_progress == p.length
    np.testing.assert_array_equal(la.target, [45.0, 25.0])
    # more than a lookahead away from the path: head for the projection
    la = find_lookahead(p, [20.0, 30.0], 2.0, progress=10.0)
    np.testing.assert_allclose(la.target, [20.0, 25.0])
    assert la.progress == la.target_progress == 15.0


def test_progress_never_goes_backwards_and_does_not_jump_at_the_crossing():
    p = figure_eight()
    centre = p.points[0]
    # at the start: stays at the start, not half-way round or at the end
    assert find_lookahead(p, centre, 2.0, progress=0.0).progress == pytest.approx(0.0, abs=1e-9)
    # half-way, passing the centre again: continues, does not fall back to 0
    la = find_lookahead(p, centre, 2.0, progress=p.length / 2 - 1.0)
    assert la.progress == pytest.approx(p.length / 2, abs=1e-9)
    # a robot behind its recorded progress keeps the progress
    xy = p.point_at(30.0)
    assert find_lookahead(p, xy, 2.0, progress=31.0).progress == 31.0
    # progress past the end is clamped to the length
    assert find_lookahead(p, centre, 2.0, progress=1e6).progress == p.length


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lookahead": 0.0}, "lookahead"),
        ({"lookahead": np.nan}, "lookahead"),
        ({"position": [1.0, np.nan]}, "position"),
        ({"position": [1.0, 2.0, 0.0]}, "position"),
        ({"progress": -1.0}, "progress"),
        ({"progress": np.nan}, "progress"),
        ({"search_window": 0.0}, "search_window"),
        ({"path": [[0.0, 0.0], [1.0, 0.0]]}, "path"),
    ],
)
def test_find_lookahead_rejects_bad_input_by_name(kwargs, field):
    args = {"path": straight(), "position": [10.0, 25.0], "lookahead": 2.0} | kwargs
    with pytest.raises(ValueError, match="^" + field):
        find_lookahead(**args)


# ----------------------------------------------------------------- closed loop


@functools.cache
def drive(path_name: str, lookahead: float, start: tuple | None = None, speed: float = 1.0):
    """Follow a path with pure pursuit, truth integrated by Eq. (2) at dt = 0.1 s."""
    path = {"figure_eight": figure_eight, "lane_change": lane_change, "straight": straight}[
        path_name]()
    pose = (np.array([*path.point_at(0.0), path.heading_at(0.0)]) if start is None
            else np.array(start, dtype=float))
    progress = 0.0
    poses, cmds = [pose], []
    for _ in range(int(1.5 * path.length / (speed * DT)) + 200):
        cmd = pure_pursuit_step(path, pose, progress, lookahead=lookahead, speed=speed, **ROBOT)
        cmds.append(cmd)
        progress = cmd.progress
        if cmd.done:
            break
        pose = unicycle_step(pose, [cmd.v, cmd.omega], DT)
        poses.append(pose)
    poses = np.array(poses)
    return path, poses, cmds, dist_to_polyline(path.points, poses[:, :2])


@pytest.mark.parametrize(("name", "max_cross_track"), [("figure_eight", 0.05),
                                                       ("lane_change", 0.1)])
def test_closed_loop_drive_reaches_the_end_and_stays_on_the_path(name, max_cross_track):
    # Measured with lookahead 2 m, 1 m/s, dt 0.1 s: 0.019 m (figure eight), 0.049 m (lane
    # change); the bounds leave a margin of 2-2.5x.
    path, poses, cmds, xt = drive(name, 2.0)
    assert cmds[-1].done and cmds[-1].at_end
    assert cmds[-1].v == 0.0 and cmds[-1].omega == 0.0
    assert np.hypot(*(poses[-1, :2] - path.points[-1])) <= 0.1  # the goal tolerance
    progress = np.array([c.progress for c in cmds])
    assert (np.diff(progress) >= 0).all()
    assert progress[-1] >= path.length - 0.2
    assert xt.max() < max_cross_track
    assert len(cmds) < 1.2 * path.length / DT  # no stalling on the way
    v = np.array([c.v for c in cmds])
    w = np.array([c.omega for c in cmds])
    wl, wr = body_to_wheel(v, w, R, B)
    assert np.maximum(np.abs(wl), np.abs(wr)).max() <= WMAX + 1e-9
    np.testing.assert_allclose(w, v * np.array([c.kappa for c in cmds]), atol=1e-12)


def test_closed_loop_slows_down_on_the_final_approach():
    _, _, cmds, _ = drive("lane_change", 2.0)
    approach = [c for c in cmds if c.at_end and not c.done]
    assert len(approach) > 10
    v = np.array([c.v for c in approach])
    assert (np.diff(v) <= 1e-12).all() and v[0] > 0.8 and v[-1] < 0.1
    assert [c.at_end for c in cmds].index(True) > 0.8 * len(cmds)


def test_larger_lookahead_cuts_corners_more_and_a_tiny_one_stays_finite():
    _, _, _, xt2 = drive("figure_eight", 2.0)
    _, _, _, xt6 = drive("figure_eight", 6.0)
    assert xt6.max() > 3.0 * xt2.max()
    _, poses, cmds, xt_small = drive("lane_change", 0.2)
    assert np.isfinite(poses).all() and cmds[-1].done
    assert xt_small.max() < 0.05


def test_robot_off_the_path_converges_onto_it():
    # 1.5 m to the left of the lane change's start, heading 0.5 rad away from the path
    _, _, cmds, xt = drive("lane_change", 2.0, start=(5.0, 21.5, 0.5))
    assert cmds[-1].done
    progress = np.array([c.progress for c in cmds])
    assert xt[0] == pytest.approx(1.5)
    assert xt[progress > 8.0].max() < 0.1


@pytest.mark.parametrize("theta", [np.pi, np.pi - 1e-3, -np.pi + 0.3])
def test_robot_facing_backwards_turns_round_and_finishes(theta):
    # The arc law alone gives kappa ~ 0 for a target straight behind and the robot
    # would drive away; the step turns at 2 / d instead: a U-turn about L wide.
    _, poses, cmds, xt = drive("straight", 2.0, start=(5.0, 25.0, theta))
    assert cmds[-1].done
    assert np.isfinite(poses).all()
    assert xt.max() < 2.5 and poses[:, 0].min() > 3.5
    assert len(cmds) < 1.3 * 40.0 / DT


def test_step_end_of_path_and_start_of_a_closed_lap():
    p = straight()
    kw = {"lookahead": 2.0, "speed": 1.0, **ROBOT}
    cmd = pure_pursuit_step(p, [44.0, 25.0, 0.0], 38.0, **kw)
    assert cmd.at_end and not cmd.done and cmd.v == pytest.approx(0.5)  # 1 m of 2 m left
    cmd = pure_pursuit_step(p, [44.95, 25.0, 0.0], 39.0, **kw)
    assert cmd.done and (cmd.v, cmd.omega) == (0.0, 0.0)
    cmd = pure_pursuit_step(p, [44.95, 25.0, 0.0], 39.0, **kw | {"goal_tolerance": 0.01})
    assert not cmd.done and cmd.v > 0
    # a closed lap starts where it ends: not done at the start
    eight = figure_eight()
    start = [*eight.points[0], eight.heading_at(0.0)]
    cmd = pure_pursuit_step(eight, start, 0.0, **kw)
    assert not cmd.done and not cmd.at_end and cmd.v == 1.0
    assert pure_pursuit_step(p, [10.0, 25.0, 0.0], 5.0, **kw | {"speed": 0.0}).v == 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lookahead": 0.0}, "lookahead"),
        ({"lookahead": -2.0}, "lookahead"),
        ({"speed": -1.0}, "speed"),
        ({"speed": np.nan}, "speed"),
        ({"wheel_radius": 0.0}, "wheel_radius"),
        ({"wheel_base": -0.3}, "wheel_base"),
        ({"max_wheel_speed": np.inf}, "max_wheel_speed"),
        ({"goal_tolerance": 0.0}, "goal_tolerance"),
        ({"search_window": -1.0}, "search_window"),
        ({"pose": [10.0, 25.0, np.nan]}, "pose"),
        ({"pose": [10.0, 25.0]}, "pose"),
        ({"pose": [[10.0, 25.0, 0.0]]}, "pose"),
        ({"progress": -0.5}, "progress"),
        ({"path": "figure_eight"}, "path"),
    ],
)
def test_step_rejects_bad_input_by_name(kwargs, field):
    args = {"path": straight(), "pose": [10.0, 25.0, 0.0], "progress": 0.0,
            "lookahead": 2.0, "speed": 1.0, **ROBOT} | kwargs
    with pytest.raises(ValueError, match="^" + field):
        pure_pursuit_step(**args)


def test_step_accepts_a_csv_style_path_with_a_single_segment():
    p = Path([[0.0, 0.0], [3.0, 0.0]])
    cmd = pure_pursuit_step(p, [0.0, 0.0, 0.0], 0.0, lookahead=5.0, speed=1.0, **ROBOT)
    assert cmd.at_end and math.isclose(cmd.v, 3.0 / 5.0)


# ------------------------------------------- the search equals one written with Path's own methods


def reference_lookahead(path, position, lookahead, progress=0.0, search_window=None):
    """find_lookahead written with the public Path API for one robot: Path.project on the window,
    Path.point_at, and the distance to every vertex ahead."""
    P = np.asarray(position, dtype=float)
    L = lookahead
    s0 = min(progress, path.length)
    window = 3.0 * L if search_window is None else search_window
    s_p = path.project(P, s0, s0 + window)
    q = path.point_at(s_p)
    pts, cum = path.points, path.cumulative_length
    k0 = int(np.searchsorted(cum, s_p, side="right"))  # first vertex strictly after the projection
    if float(np.hypot(*(q - P))) >= L:
        return q, s_p, s_p, False
    outside = np.flatnonzero(np.hypot(pts[k0:, 0] - P[0], pts[k0:, 1] - P[1]) >= L)
    if outside.size == 0:
        return pts[-1].copy(), s_p, path.length, True
    k = k0 + int(outside[0])
    A, s_A = (q, s_p) if k == k0 else (pts[k - 1], float(cum[k - 1]))
    D = pts[k] - A
    a, b, c = float(D @ D), 2.0 * float(D @ (A - P)), float((A - P) @ (A - P)) - L * L
    t = min(max((-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a), 0.0), 1.0)
    return A + t * D, s_p, s_A + t * math.sqrt(a), False


def reference_step(path, pose, progress, *, lookahead, speed, wheel_radius, wheel_base,
                   max_wheel_speed, goal_tolerance=0.1, search_window=None):
    """pure_pursuit_step composed for one robot from reference_lookahead and the public functions."""
    x = np.asarray(pose, dtype=float)
    target, prog, _, at_end = reference_lookahead(path, x[:2], lookahead, progress, search_window)
    c, s = np.cos(x[2]), np.sin(x[2])
    dx, dy = target - x[:2]
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    d = math.hypot(x_r, y_r)
    if x_r < 0.0 and d >= 1e-3:
        kappa = -2.0 / d if y_r < 0.0 else 2.0 / d
    else:
        kappa = pure_pursuit_curvature(x, target)
    d_end = float(np.hypot(*(path.points[-1] - x[:2])))
    done = at_end and d_end <= goal_tolerance
    if done:
        v = omega = 0.0
    else:
        v = speed * min(1.0, d_end / lookahead) if at_end else speed
        v, omega = saturate_wheel_speeds(v, v * kappa, wheel_radius, wheel_base, max_wheel_speed)
    return v, omega, kappa, target, prog, at_end, done


def random_situations(rng, path, n):
    """Positions near and far from the path, progress anywhere along it (and beyond)."""
    s_true = rng.uniform(0.0, path.length, n)
    off = rng.choice([0.0, 0.3, 1.5, 4.0], n)[:, None] * rng.standard_normal((n, 2))
    xy = path.point_at(s_true) + off
    progress = np.clip(s_true - rng.uniform(-0.5, 2.0, n), 0.0, None)
    progress[::17] = path.length + 1.0  # clamped to the end
    progress[::13] = 0.0
    return xy, progress


PATHS = {
    "figure_eight": figure_eight(),
    "lane_change": lane_change(),
    "straight": straight(),
    "one_segment": Path([[0.0, 0.0], [3.0, 0.0]]),
    "zigzag": Path(np.column_stack([np.arange(12.0), np.tile([0.0, 0.7], 6)])),
}


@pytest.mark.parametrize("name", PATHS)
def test_find_lookahead_equals_the_search_with_path_project(name):
    path = PATHS[name]
    rng = np.random.default_rng(len(name))
    xy, progress = random_situations(rng, path, 300)
    branches = set()
    for P, s0, L in zip(xy, progress, rng.uniform(0.3, 5.0, len(xy)), strict=True):
        window = None if rng.random() < 0.5 else float(rng.uniform(0.5, 10.0))
        la = find_lookahead(path, P, L, s0, window)
        target, prog, target_prog, at_end = reference_lookahead(path, P, L, s0, window)
        assert la.at_end == at_end
        assert la.progress == pytest.approx(prog, abs=1e-12)
        assert la.target_progress == pytest.approx(target_prog, abs=1e-9)
        np.testing.assert_allclose(la.target, target, rtol=0, atol=1e-9)
        assert type(la.progress) is float and type(la.target_progress) is float
        assert type(la.at_end) is bool and la.target.shape == (2,)
        branches.add("end" if la.at_end else ("off" if la.progress == la.target_progress else "arc"))
    assert branches == {"end", "off", "arc"}  # every branch of the search was compared


@pytest.mark.parametrize("name", PATHS)
def test_find_lookahead_broadcasts_row_by_row(name):
    # positions (B, 2) with one progress per row, and (4, 5, 2) with one progress for all:
    # each row is the call on that row alone
    path = PATHS[name]
    rng = np.random.default_rng(7 + len(name))
    xy, progress = random_situations(rng, path, 120)
    L, window = float(rng.uniform(0.5, 4.0)), float(rng.uniform(1.0, 8.0))
    batch = find_lookahead(path, xy, L, progress, window)
    assert batch.target.shape == (120, 2) and batch.progress.shape == batch.at_end.shape == (120,)
    for i in range(120):
        one = find_lookahead(path, xy[i], L, float(progress[i]), window)
        np.testing.assert_allclose(batch.target[i], one.target, rtol=0, atol=1e-12)
        assert batch.progress[i] == pytest.approx(one.progress, abs=1e-12)
        assert batch.target_progress[i] == pytest.approx(one.target_progress, abs=1e-12)
        assert batch.at_end[i] == one.at_end
    grid = find_lookahead(path, xy[:20].reshape(4, 5, 2), L, 3.0)
    assert grid.target.shape == (4, 5, 2) and grid.progress.shape == (4, 5)
    one = find_lookahead(path, xy[13], L, 3.0)
    np.testing.assert_allclose(grid.target[2, 3], one.target, rtol=0, atol=1e-12)
    assert (grid.progress[2, 3], grid.at_end[2, 3]) == (pytest.approx(one.progress, abs=1e-12), one.at_end)
    with pytest.raises(ValueError, match=r"^progress"):
        find_lookahead(path, xy[:3], L, np.array([0.0, -1.0, 0.0]))
    with pytest.raises(ValueError, match=r"^position"):
        find_lookahead(path, xy[:3], L, np.zeros(4))


@pytest.mark.parametrize("name", PATHS)
def test_pure_pursuit_step_equals_the_array_composition(name):
    path = PATHS[name]
    rng = np.random.default_rng(100 + len(name))
    xy, progress = random_situations(rng, path, 200)
    theta = rng.uniform(-np.pi, np.pi, len(xy))
    outcomes = set()
    for P, s0, th in zip(xy, progress, theta, strict=True):
        kw = {"lookahead": float(rng.uniform(0.5, 4.0)), "speed": float(rng.uniform(0.0, 2.5)),
              "wheel_radius": R, "wheel_base": B, "max_wheel_speed": float(rng.choice([5.0, 30.0])),
              "goal_tolerance": float(rng.choice([0.1, 1.0]))}
        pose = np.array([*P, th])
        cmd = pure_pursuit_step(path, pose, s0, **kw)
        v, omega, kappa, target, prog, at_end, done = reference_step(path, pose, s0, **kw)
        assert type(cmd.at_end) is bool and type(cmd.done) is bool
        assert (cmd.at_end, cmd.done) == (at_end, done)
        np.testing.assert_allclose([cmd.v, cmd.omega, cmd.kappa, cmd.progress], [v, omega, kappa, prog],
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.target, target, rtol=0, atol=1e-9)
        assert all(type(a) is float for a in (cmd.v, cmd.omega, cmd.kappa, cmd.progress))
        outcomes.add((done, abs(omega) > 1e-9 and abs(v) < kw["speed"] - 1e-9 and not at_end))
    assert (False, True) in outcomes  # wheel saturation was exercised (path permitting)


# ------------------------------------------------------------------ batch


@pytest.mark.parametrize("make", [figure_eight, lane_change, straight])
def test_batch_step_equals_one_step_per_robot(make):
    # poses near the path, far off it, facing backwards, near the end; progress anywhere
    path = make()
    rng = np.random.default_rng(21)
    B = 300
    s = rng.uniform(0.0, path.length, B)
    xy = np.array([path.point_at(v) for v in s]) + rng.normal(0.0, 1.0, (B, 2))
    xy[::10] += rng.normal(0.0, 6.0, (len(xy[::10]), 2))            # far off the path
    theta = rng.uniform(-np.pi, np.pi, B)
    progress = np.maximum(s - rng.uniform(0.0, 2.0, B), 0.0)
    progress[::7] = path.length - rng.uniform(0.0, 1.5, len(progress[::7]))   # the final approach
    xy[::7] = path.points[-1] + rng.normal(0.0, 0.3, (len(xy[::7]), 2))
    poses = np.column_stack([xy, theta])
    kw = dict(lookahead=2.0, speed=1.4, wheel_radius=0.05, wheel_base=0.3, max_wheel_speed=30.0,
              goal_tolerance=0.2)
    batch = pure_pursuit_step(path, poses, progress, **kw)
    assert batch.v.shape == (B,) and batch.target.shape == (B, 2)
    seen = set()
    for i in range(B):
        one = pure_pursuit_step(path, poses[i], float(progress[i]), **kw)
        for name in ("v", "omega", "kappa", "progress"):
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(one, name), rtol=1e-12, atol=1e-12,
                                       err_msg=f"{name} of robot {i}")
        np.testing.assert_allclose(batch.target[i], one.target, rtol=1e-12, atol=1e-12)
        assert batch.at_end[i] == one.at_end and batch.done[i] == one.done
        seen |= {("at_end", one.at_end), ("done", one.done), ("behind", one.target is not None and (
            (one.target - poses[i, :2]) @ [np.cos(poses[i, 2]), np.sin(poses[i, 2])] < 0))}
        seen.add(("saturated", abs(one.v) < 1.4 and not one.at_end))
    # every branch met at least once
    assert {("at_end", True), ("done", True), ("behind", True), ("saturated", True)} <= seen


def test_batch_step_refuses_bad_input_by_name():
    p = straight()
    kw = dict(lookahead=2.0, speed=1.0, wheel_radius=0.05, wheel_base=0.3, max_wheel_speed=30.0)
    with pytest.raises(ValueError, match="progress"):
        pure_pursuit_step(p, np.zeros((2, 3)), np.array([0.0, -1.0]), **kw)
    with pytest.raises(ValueError, match="pose"):
        pure_pursuit_step(p, np.zeros((2, 3)), np.zeros(3), **kw)
    with pytest.raises(ValueError, match="pose"):
        pure_pursuit_step(p, [[0.0, np.nan, 0.0]], np.zeros(1), **kw)
