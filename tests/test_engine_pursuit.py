"""The engine's pure pursuit (lfteach._engine.pursuit) equals the textbook (lfteach.pure_pursuit).

The twins on Python floats (one robot) and on rows (a Monte Carlo batch) are
held to the textbook function of the same name on random situations on every
built-in path and on degenerate ones (one segment, a zigzag, a hairpin that
doubles back), at the edges of each branch (a vertex or the projection exactly
one lookahead away, the robot exactly ``goal_tolerance`` from the end, progress
exactly at or past the end), with NaN and inf refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfteach import pure_pursuit as textbook
from lfteach._engine import pursuit as engine
from lfteach.kinematics import body_to_wheel
from lfteach.paths import Path, figure_eight, lane_change, straight

ROBOT = {"wheel_radius": 0.05, "wheel_base": 0.3, "max_wheel_speed": 30.0}

PATHS = {
    "figure_eight": figure_eight(),
    "lane_change": lane_change(),
    "straight": straight(),
    "one_segment": Path([[0.0, 0.0], [3.0, 0.0]]),
    "zigzag": Path(np.column_stack([np.arange(12.0), np.tile([0.0, 0.7], 6)])),
    "hairpin": Path([[0.0, 0.0], [10.0, 0.0], [10.0, 0.5], [0.0, 0.5]]),  # back along itself
}


def situations(rng, path, n):
    """Positions near and far from the path, progress anywhere along it, at its end and beyond."""
    s_true = rng.uniform(0.0, path.length, n)
    off = rng.choice([0.0, 0.3, 1.5, 4.0], n)[:, None] * rng.standard_normal((n, 2))
    xy = path.point_at(s_true) + off
    xy[::11] = path.points[rng.integers(0, len(path.points), len(xy[::11]))]  # exactly on a vertex
    progress = np.clip(s_true - rng.uniform(-0.5, 2.0, n), 0.0, None)
    progress[::17] = path.length + 1.0  # clamped to the end
    progress[::19] = path.length  # exactly the end
    progress[::13] = 0.0
    return xy, progress


def branch(la) -> str:
    return "end" if la.at_end else ("off" if la.progress == la.target_progress else "arc")


def assert_same_lookahead(got, want):
    assert got.at_end == want.at_end
    assert got.progress == pytest.approx(want.progress, rel=0, abs=1e-12)
    assert got.target_progress == pytest.approx(want.target_progress, rel=0, abs=1e-12)
    np.testing.assert_allclose(got.target, want.target, rtol=0, atol=1e-12)


def assert_same_command(got, want, err_msg=""):
    assert (got.at_end, got.done) == (want.at_end, want.done), err_msg
    np.testing.assert_allclose(
        [got.v, got.omega, got.kappa, got.progress],
        [want.v, want.omega, want.kappa, want.progress],
        rtol=1e-12,
        atol=1e-12,
        err_msg=err_msg,
    )
    np.testing.assert_allclose(got.target, want.target, rtol=0, atol=1e-12, err_msg=err_msg)


# ----------------------------------------------------------------- one robot, floats


@pytest.mark.parametrize("name", PATHS)
def test_find_lookahead_twin_equals_the_textbook(name):
    path = PATHS[name]
    rng = np.random.default_rng(len(name))
    xy, progress = situations(rng, path, 300)
    branches = set()
    for P, s0, L in zip(xy, progress, rng.uniform(0.3, 5.0, len(xy)), strict=True):
        window = None if rng.random() < 0.5 else float(rng.uniform(0.5, 10.0))
        got = engine.find_lookahead(path, tuple(P.tolist()), float(L), float(s0), window)
        want = textbook.find_lookahead(path, P, float(L), float(s0), window)
        assert_same_lookahead(got, want)
        assert type(got.progress) is float and type(got.target_progress) is float
        assert type(got.at_end) is bool and got.target.shape == (2,)
        branches.add(branch(want))
    assert branches == {"end", "off", "arc"}  # every branch of the search was compared


def test_find_lookahead_twin_at_the_edges_of_each_branch():
    p = straight()  # (5, 25) -> (45, 25)
    cases = [
        ([10.0, 27.0], 2.0, 0.0, "off"),  # the projection exactly one lookahead away: head for it
        ([43.0, 25.0], 2.0, 30.0, "off"),  # the window ends 2 m behind: exactly one lookahead away
        ([43.0, 25.0], 2.0, 37.0, "arc"),  # the last vertex exactly one lookahead away: the target
        ([43.0 + 1e-12, 25.0], 2.0, 37.0, "end"),  # just inside: the end
        ([45.0, 25.0], 2.0, p.length, "end"),  # on the end, progress exactly the length
        ([20.0, 25.0], 2.0, 15.0, "arc"),  # on the path, window starting at the projection
    ]
    for P, L, s0, kind in cases:
        want = textbook.find_lookahead(p, P, L, s0)
        assert branch(want) == kind, (P, branch(want))
        assert_same_lookahead(engine.find_lookahead(p, P, L, s0), want)
    la = engine.find_lookahead(p, [43.0, 25.0], 2.0, 37.0)
    np.testing.assert_array_equal(la.target, [45.0, 25.0])
    # the hairpin's way back lies 0.5 m from its way out: a window on the way out never sees it;
    # half-way between them both are exactly as close, and the first (smallest arc length) wins
    hairpin = PATHS["hairpin"]
    want = textbook.find_lookahead(hairpin, [5.0, 0.25], 0.1, 0.0, 20.0)
    assert want.progress == 5.0  # not 15.5, on the way back
    assert_same_lookahead(engine.find_lookahead(hairpin, [5.0, 0.25], 0.1, 0.0, 20.0), want)
    for s0 in (0.0, 2.0, 9.0):
        want = textbook.find_lookahead(hairpin, [3.0, 0.4], 1.0, s0, 2.0)
        assert want.progress <= s0 + 2.0
        assert_same_lookahead(engine.find_lookahead(hairpin, [3.0, 0.4], 1.0, s0, 2.0), want)


@pytest.mark.parametrize("name", PATHS)
def test_pure_pursuit_step_twin_equals_the_textbook(name):
    path = PATHS[name]
    rng = np.random.default_rng(100 + len(name))
    xy, progress = situations(rng, path, 200)
    theta = rng.uniform(-np.pi, np.pi, len(xy))
    theta[::23] = np.pi  # straight behind: the tie turns left
    seen = set()
    for P, s0, th in zip(xy, progress, theta, strict=True):
        kw = {
            "lookahead": float(rng.uniform(0.5, 4.0)),
            "speed": float(rng.uniform(0.0, 2.5)),
            "wheel_radius": 0.05,
            "wheel_base": 0.3,
            "max_wheel_speed": float(rng.choice([5.0, 30.0])),
            "goal_tolerance": float(rng.choice([0.1, 1.0])),
            "search_window": None if rng.random() < 0.5 else float(rng.uniform(0.5, 10.0)),
        }
        pose = (float(P[0]), float(P[1]), float(th))
        got = engine.pure_pursuit_step(path, pose, float(s0), **kw)
        want = textbook.pure_pursuit_step(path, pose, float(s0), **kw)
        assert_same_command(got, want, err_msg=f"{pose} {s0} {kw}")
        assert all(type(a) is float for a in (got.v, got.omega, got.kappa, got.progress))
        assert type(got.at_end) is bool and type(got.done) is bool
        wl, wr = body_to_wheel(want.v, want.omega, 0.05, 0.3)
        seen.add(("saturated", math.isclose(max(abs(wl), abs(wr)), kw["max_wheel_speed"])))
        seen.add(("behind", abs(want.kappa) * math.hypot(*(want.target - P)) == pytest.approx(2.0)))
    assert {("saturated", True), ("behind", True)} <= seen  # (done: at the edges, below)


def test_pure_pursuit_step_twin_at_the_goal_tolerance_and_at_the_end():
    p = straight()
    kw = {"lookahead": 2.0, "speed": 1.0, **ROBOT}
    for pose, s0, tol in [
        ((44.5, 25.0, 0.0), 39.0, 0.5),  # exactly goal_tolerance from the end: done
        ((44.5, 25.0, 0.0), 39.0, 0.25),  # outside it: the glide in
        ((45.0, 25.0, 0.0), p.length, 0.1),  # on the end
        ((10.0, 25.0, 0.0), 5.0, 0.1),
    ]:  # speed 0 below
        want = textbook.pure_pursuit_step(p, pose, s0, **kw | {"goal_tolerance": tol})
        assert_same_command(engine.pure_pursuit_step(p, pose, s0, **kw | {"goal_tolerance": tol}), want)
    assert textbook.pure_pursuit_step(p, (44.5, 25.0, 0.0), 39.0, **kw | {"goal_tolerance": 0.5}).done
    assert not textbook.pure_pursuit_step(p, (44.5, 25.0, 0.0), 39.0, **kw | {"goal_tolerance": 0.25}).done
    want = textbook.pure_pursuit_step(p, (10.0, 25.0, 0.0), 5.0, **kw | {"speed": 0.0})
    assert_same_command(engine.pure_pursuit_step(p, (10.0, 25.0, 0.0), 5.0, **kw | {"speed": 0.0}), want)
    # a target exactly behind (y_r == 0 exactly): turn left, kappa = +2 / d
    back = Path([[45.0, 25.0], [5.0, 25.0]])
    want = textbook.pure_pursuit_step(back, (20.0, 25.0, 0.0), 25.0, **kw)
    assert want.kappa == 1.0 and want.omega > 0.0
    assert_same_command(engine.pure_pursuit_step(back, (20.0, 25.0, 0.0), 25.0, **kw), want)
    # a pose as an array gives the same floats
    got = engine.pure_pursuit_step(p, np.array([10.0, 26.0, 0.3]), 2.0, **kw)
    assert_same_command(got, textbook.pure_pursuit_step(p, [10.0, 26.0, 0.3], 2.0, **kw))
    assert type(got.v) is float


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_the_twins_refuse_a_non_finite_pose_by_name(bad):
    p = straight()
    kw = {"lookahead": 2.0, "speed": 1.0, **ROBOT}
    for i in range(3):
        pose = [10.0, 25.0, 0.0]
        pose[i] = bad
        for step in (engine.pure_pursuit_step, textbook.pure_pursuit_step):
            with pytest.raises(ValueError, match=r"^pose must be finite"):
                step(p, tuple(pose), 0.0, **kw)
        with pytest.raises(ValueError, match=r"^pose must be finite"):
            engine.pure_pursuit_step_rows(p, np.array([pose, [10.0, 25.0, 0.0]]), np.zeros(2), **kw)
    for find in (engine.find_lookahead, textbook.find_lookahead):
        with pytest.raises(ValueError, match=r"^position must be finite"):
            find(p, (10.0, bad), 2.0)


EDGE = [0.0, -0.0, 1.0, -1.0, 1.5, 30.0 * 0.05, -30.0 * 0.05, 0.2, 5.0, -12.0, 55.0, 1e6, -1e6, 1e7]


def test_saturate_wheel_speeds_twin_equals_the_textbook():
    rng = np.random.default_rng(85)
    v = np.concatenate([rng.uniform(-3, 3, 300), np.repeat(EDGE, len(EDGE))])
    w = np.concatenate([rng.uniform(-20, 20, 300), np.tile(EDGE, len(EDGE))])
    # the outer wheel exactly at the limit: (v + omega b / 2) / r = 30 with v = 1, b / 2 = 0.15
    # and a wheel at exactly 30 rad/s (1.5 / 0.05 == 30.0), and a hair above it
    v = np.append(v, [1.0, 1.5, -1.5, 1.5 * (1 + 1e-9), -1.5 * (1 + 1e-9), 0.0])
    w = np.append(w, [(30.0 * 0.05 - 1.0) / 0.15, 0.0, 0.0, 0.0, 0.0, 20.0 * (1 + 1e-9)])
    vb, wb = textbook.saturate_wheel_speeds(v, w, 0.05, 0.3, 30.0)
    over = 0
    for i in range(len(v)):
        one = textbook.saturate_wheel_speeds(float(v[i]), float(w[i]), 0.05, 0.3, 30.0)
        twin = engine.saturate_wheel_speeds(float(v[i]), float(w[i]), 0.05, 0.3, 30.0)
        assert one == (vb[i], wb[i])  # row i of the batch is the call on row i alone
        assert twin == pytest.approx(one, rel=1e-12, abs=1e-300)
        assert all(type(x) is float for x in (*one, *twin))
        over += twin != (v[i], w[i])
    assert 50 < over < len(v) - 50  # both sides of the limit were compared
    assert engine.saturate_wheel_speeds(1.5, 0.0, 0.05, 0.3, 30.0) == (1.5, 0.0)  # exactly at it: as is
    for bad in (math.nan, math.inf, -math.inf):
        for saturate in (engine.saturate_wheel_speeds, textbook.saturate_wheel_speeds):
            with pytest.raises(ValueError, match=r"^v must be finite"):
                saturate(bad, 0.0, 0.05, 0.3, 30.0)
            with pytest.raises(ValueError, match=r"^omega must be finite"):
                saturate(1.0, bad, 0.05, 0.3, 30.0)


# ----------------------------------------------------------------- a batch, rows


@pytest.mark.parametrize("name", PATHS)
def test_rows_twin_equals_the_textbook_batch(name, monkeypatch):
    # poses near the path, far off it, facing backwards, near the end; progress anywhere
    path = PATHS[name]
    # the rows search the first BAND segments of each window, then the whole window only for the
    # robots whose answer might lie further on: count both, so both are held to the textbook
    searched = {"band": 0, "whole": 0}
    project = engine._project_batch

    def counting(path_, i0, width, *args):
        searched["band" if width == engine.BAND else "whole"] += len(i0)
        return project(path_, i0, width, *args)

    monkeypatch.setattr(engine, "_project_batch", counting)
    rng = np.random.default_rng(21 + len(name))
    B = 300
    s = rng.uniform(0.0, path.length, B)
    xy = path.point_at(s) + rng.normal(0.0, 1.0, (B, 2))
    xy[::10] += rng.normal(0.0, 6.0, (len(xy[::10]), 2))  # far off the path
    theta = rng.uniform(-np.pi, np.pi, B)
    progress = np.maximum(s - rng.uniform(0.0, 2.0, B), 0.0)
    progress[::7] = path.length - rng.uniform(0.0, 1.5, len(progress[::7]))  # the final approach
    xy[::7] = path.points[-1] + rng.normal(0.0, 0.3, (len(xy[::7]), 2))
    progress[::29] = path.length + 2.0
    poses = np.column_stack([xy, theta])
    kw = dict(lookahead=2.0, speed=1.4, goal_tolerance=0.2, **ROBOT)
    want = textbook.pure_pursuit_step(path, poses, progress, **kw)
    got = engine.pure_pursuit_step_rows(path, poses, progress, **kw)
    assert got.v.shape == (B,) and got.target.shape == (B, 2) and got.done.dtype == bool
    for field in ("v", "omega", "kappa", "progress", "target"):
        np.testing.assert_allclose(
            getattr(got, field), getattr(want, field), rtol=1e-12, atol=1e-12, err_msg=field
        )
    np.testing.assert_array_equal(got.at_end, want.at_end)
    np.testing.assert_array_equal(got.done, want.done)
    assert want.at_end.any() and want.done.any() and not want.at_end.all()
    if len(path.points) <= engine.BAND:  # a handful of segments: every window fits in the first search
        assert searched == {"band": 0, "whole": B}
    elif name in ("figure_eight", "lane_change"):
        assert searched["band"] == B and 0 < searched["whole"] < B, searched
    # and row i of the rows twin is the float twin on robot i
    for i in range(0, B, 7):
        one = engine.pure_pursuit_step(path, poses[i], float(progress[i]), **kw)
        assert_same_command(type(one)(*(np.asarray(f)[i] for f in got)), one, err_msg=f"robot {i}")


def test_rows_twin_with_one_robot_and_with_a_search_window():
    path = PATHS["figure_eight"]
    rng = np.random.default_rng(3)
    xy, progress = situations(rng, path, 50)
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, 50)])
    kw = dict(lookahead=1.5, speed=1.0, search_window=7.0, **ROBOT)
    want = textbook.pure_pursuit_step(path, poses, progress, **kw)
    got = engine.pure_pursuit_step_rows(path, poses, progress, **kw)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-12)
    one = engine.pure_pursuit_step_rows(path, poses[:1], progress[:1], **kw)
    assert one.v.shape == (1,) and one.v[0] == pytest.approx(want.v[0], rel=1e-12, abs=1e-12)


def test_rows_twin_on_the_ties():
    # equally close on the hairpin's way out and way back: the first; a target exactly behind: left
    kw = dict(speed=1.0, **ROBOT)
    cases = [
        (PATHS["hairpin"], [[5.0, 0.25, 0.0], [5.0, 0.25, 2.0]], [0.0, 0.0], 0.1, 20.0),
        (Path([[45.0, 25.0], [5.0, 25.0]]), [[20.0, 25.0, 0.0], [21.0, 25.0, 0.0]], [25.0, 24.0], 2.0, None),
        # the projection exactly one lookahead away; the end 1.5 mm behind (just past MIN_DISTANCE)
        (straight(), [[10.0, 27.0, 0.0], [45.0015, 25.0, 0.0]], [0.0, 40.0], 2.0, None),
    ]
    for path, poses, progress, L, window in cases:
        poses, progress = np.array(poses), np.array(progress)
        want = textbook.pure_pursuit_step(path, poses, progress, lookahead=L, search_window=window, **kw)
        got = engine.pure_pursuit_step_rows(path, poses, progress, lookahead=L, search_window=window, **kw)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-12)
    assert want.progress[0] == want.target[0, 0] - 5.0 == 5.0 and not want.at_end[0]  # the projection
    assert want.kappa[1] == pytest.approx(2.0 / 1.5e-3) and want.done[1]
    for i in range(2):
        one = engine.pure_pursuit_step(straight(), poses[i], float(progress[i]), lookahead=2.0, **kw)
        assert_same_command(
            one, textbook.pure_pursuit_step(straight(), poses[i], progress[i], lookahead=2.0, **kw)
        )
    hairpin = textbook.pure_pursuit_step(
        PATHS["hairpin"], np.array(cases[0][1]), np.zeros(2), lookahead=0.1, search_window=20.0, **kw
    )
    np.testing.assert_array_equal(hairpin.progress, [5.0, 5.0])
    back = textbook.pure_pursuit_step(
        cases[1][0], np.array(cases[1][1]), np.array(cases[1][2]), lookahead=2.0, **kw
    )
    assert (back.kappa == 1.0).all()  # 2 / d with d = 2 m, to the left
