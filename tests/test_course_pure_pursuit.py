"""Notebook 09's library side: lfteach.lessons.pure_pursuit and lfteach.exercises.pure_pursuit.

The arc is checked against the exact unicycle motion (lfteach.kinematics), the
robot frame against a rotation matrix, the tracking runs against the wheel
limits and the motion model.
"""

import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from lfteach.exercises import pure_pursuit as pp_checks
from lfteach.exercises.pure_pursuit import (
    check_curvature,
    check_lookahead_for_radius,
    check_robot_frame,
    check_target_curvature,
    lookahead_radius_run,
    robot_frame,
)
from lfteach.kinematics import body_to_wheel, unicycle_exact_step, unicycle_step
from lfteach.lessons.pure_pursuit import cross_track_error, draw_lookahead, pursuit_arc, track_path
from lfteach.paths import circle, figure_eight, lane_change, straight
from lfteach.pure_pursuit import find_lookahead, pure_pursuit_curvature

# ------------------------------------------------------------------ pursuit_arc


def _targets(rng, n=200):
    poses = np.column_stack([rng.uniform(0, 50, n), rng.uniform(0, 50, n), rng.uniform(-np.pi, np.pi, n)])
    d = rng.uniform(0.3, 8.0, n)
    bearing = rng.uniform(-3.0, 3.0, n)           # behind the robot too, but not straight behind
    heading = poses[:, 2] + bearing
    targets = poses[:, :2] + np.column_stack([d * np.cos(heading), d * np.sin(heading)])
    return poses, targets


def test_the_arc_ends_on_the_target_as_the_exact_motion_does(rng):
    poses, targets = _targets(rng)
    for pose, target in zip(poses, targets, strict=True):
        arc = pursuit_arc(pose, target, n_points=20)
        assert np.allclose(arc.points[-1], target, atol=1e-9)
        assert np.allclose(arc.points[0], pose[:2], atol=1e-12)
        # a robot driving at 1 m/s with omega = kappa for arc_length seconds gets there too
        end = unicycle_exact_step(pose, [1.0, arc.kappa], arc.arc_length)
        assert np.allclose(end[:2], target, atol=1e-9)
        # every point lies on the circle of radius 1/|kappa| round the centre
        r = np.hypot(*(arc.points - arc.center).T)
        assert np.allclose(r, 1.0 / abs(arc.kappa), rtol=1e-9)
        # kappa = 2 sin(alpha) / d, the polar form
        assert arc.kappa == pytest.approx(2 * math.sin(arc.alpha) / arc.distance, rel=1e-9, abs=1e-12)
        assert arc.x_r**2 + arc.y_r**2 == pytest.approx(arc.distance**2)


def test_the_arc_leaves_along_the_heading():
    arc = pursuit_arc([2.0, 3.0, 0.7], [5.0, 6.0], n_points=2001)
    step = arc.points[1] - arc.points[0]
    assert math.atan2(step[1], step[0]) == pytest.approx(0.7, abs=1e-3)


def test_arc_special_cases():
    ahead = pursuit_arc([0.0, 0.0, 0.0], [3.0, 0.0])
    assert ahead.kappa == 0.0 and ahead.arc_length == 3.0 and np.isnan(ahead.center).all()
    assert np.allclose(ahead.points[:, 1], 0.0)
    left, right = pursuit_arc([0.0, 0.0, 0.0], [1.0, 1.0]), pursuit_arc([0.0, 0.0, 0.0], [1.0, -1.0])
    assert left.kappa == 1.0 and right.kappa == -1.0
    assert left.arc_length == pytest.approx(math.pi / 2) == right.arc_length
    with pytest.raises(ValueError, match=r"^target"):
        pursuit_arc([0.0, 0.0, 0.0], [-2.0, 0.0])               # straight behind
    with pytest.raises(ValueError, match=r"^target"):
        pursuit_arc([0.0, 0.0, 0.0], [1e-4, 0.0])               # on top of the robot
    with pytest.raises(ValueError, match=r"^pose"):
        pursuit_arc([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"^n_points"):
        pursuit_arc([0.0, 0.0, 0.0], [1.0, 1.0], n_points=1)


# ------------------------------------------------------------------ cross_track_error


def test_cross_track_error_on_a_line_and_a_circle():
    e = cross_track_error(straight(), [[10.0, 26.0], [20.0, 24.5], [50.0, 25.0], [0.0, 25.0]])
    assert e.tolist() == pytest.approx([1.0, -0.5, 5.0, 5.0])
    # counter-clockwise circle of radius 15 round (25, 25): inside is on the left
    c = circle()
    phi = np.linspace(0.0, 2 * np.pi, 37)[:-1]
    for delta in (-0.7, 0.4):
        pts = 25.0 + (15.0 + delta) * np.column_stack([np.cos(phi), np.sin(phi)])
        e = cross_track_error(c, pts)
        sagitta = 15.0 * (1 - math.cos(math.pi / 200))   # polygon chords sit a little inside
        assert np.allclose(-e, delta, atol=sagitta + 1e-9)
    assert cross_track_error("lane_change", [[5.0, 20.0]]).tolist() == [0.0]
    with pytest.raises(ValueError, match=r"^points"):
        cross_track_error(c, [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^path"):
        cross_track_error(42, [[1.0, 2.0]])


# ------------------------------------------------------------------ track_path


def test_tracking_follows_the_motion_model_and_the_wheel_limit():
    run = track_path(lookahead=2.0, speed=1.5, path="figure_eight", latency=0.2)
    assert run.done and run.path.name == "figure_eight"
    # the first two commands are still on their way: the robot waits 0.2 s
    assert run.v[:2].tolist() == [0.0, 0.0] and run.v[2] > 0.0
    # every pose is the Euler step of the previous one with the recorded command
    nxt = unicycle_step(run.poses[:-1], np.column_stack([run.v, run.omega]), 0.1)
    assert np.allclose(nxt, run.poses[1:], atol=1e-9)
    wl, wr = body_to_wheel(run.v, run.omega, 0.05, 0.30)
    assert np.abs(wl).max() <= 30.0 + 1e-9 and np.abs(wr).max() <= 30.0 + 1e-9
    assert np.allclose(run.cross_track, cross_track_error(run.path, run.poses[:, :2]))
    assert run.rms_cross_track == pytest.approx(np.sqrt(np.mean(run.cross_track**2)))


def test_lookahead_corner_cutting_against_oscillation():
    errors = {L: track_path(lookahead=L, speed=1.0, latency=0.3).max_cross_track for L in (0.5, 2.0, 6.0)}
    assert errors[2.0] < 0.1
    assert errors[6.0] > 3 * errors[2.0]                 # a long lookahead cuts the bends
    assert errors[0.5] > 3 * errors[2.0]                 # a short one oscillates with latency
    # the oscillation comes from the latency: without it the short lookahead is fine
    assert track_path(lookahead=0.5, speed=1.0, latency=0.0).max_cross_track < 0.05
    # cutting: in the first (left) bend of the lane change the robot is inside, on the left
    cut = track_path(lookahead=6.0, speed=1.0, latency=0.0)
    first_bend = (cut.poses[:, 0] > 15.0) & (cut.poses[:, 0] < 20.0)
    assert cut.cross_track[first_bend].max() > 0.3
    assert cut.cross_track[first_bend].min() > 0.1


def test_paper_law_as_a_turn_rate_depends_on_speed():
    good = {v: track_path(lookahead=2.0, speed=v, path="figure_eight", latency=0.0) for v in (0.5, 1.0, 1.5)}
    bad = {v: track_path(lookahead=2.0, speed=v, path="figure_eight", latency=0.0, law="paper")
           for v in (0.5, 1.0, 1.5)}
    # omega = v kappa: the same arc at every speed; omega = delta: a wider arc the faster it goes
    assert all(run.max_cross_track < 0.05 for run in good.values())
    errs = [bad[v].max_cross_track for v in (0.5, 1.0, 1.5)]
    assert errs[0] > 0.1 and errs[1] > 2 * errs[0] and errs[2] > 1.0
    # the error grows about like v^2 (a turn rate that does not scale with v); the laps end
    assert errs[2] / errs[0] > 4.0 and all(run.done for run in bad.values())
    bad = bad[1.5]
    # an angle used as a turn rate: never above pi/2 rad/s, whatever the speed
    assert np.abs(bad.omega).max() < math.pi / 2


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"lookahead": 0.0}, "lookahead"),
        ({"speed": -1.0}, "speed"),
        ({"latency": -0.1}, "latency"),
        ({"law": "bicycle"}, "law"),
        ({"path": "spiral"}, "name"),
        ({"path": 3}, "path"),
        ({"dt": 0.0}, "dt"),
        ({"duration": -1.0}, "duration"),
        ({"wheel_base": 0.0}, "wheel_base"),
    ],
)
def test_track_path_rejects_bad_input_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        track_path(**kwargs)


def test_track_path_accepts_a_path_object():
    run = track_path(lookahead=2.0, path=lane_change(offset=5.0), latency=0.0)
    assert run.done and run.max_cross_track < 0.05
    assert figure_eight().length > 0  # the built-ins are what the names give


# ------------------------------------------------------------------ the lookahead figure
def test_the_lookahead_figure_draws_the_circle_and_both_points_with_every_axis_labelled():
    path, pose = figure_eight(), np.array([38.0, 17.0, 3.0])
    found = find_lookahead(path, pose[:2], lookahead=4.0, progress=35.0)
    ax = Figure().subplots()
    assert draw_lookahead(ax, path, pose, found, lookahead=4.0) is ax
    assert unlabelled_axes(ax.figure) == [] and (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    [circle] = [p for p in ax.patches if isinstance(p, Circle)]
    assert circle.get_radius() == 4.0 and tuple(circle.center) == (38.0, 17.0)
    np.testing.assert_allclose(ax.lines[2].get_xydata()[0], found.target)
    assert np.hypot(*(found.target - pose[:2])) == pytest.approx(4.0)
    with pytest.raises(ValueError, match=r"^lookahead"):
        draw_lookahead(Figure().subplots(), "figure_eight", pose, found, lookahead=0.0)


# ------------------------------------------------------------------ exercise checks


def test_robot_frame_reference_is_a_rotation_by_minus_theta(poses, leaders):
    for pose, point in zip(poses[:50], leaders[:50], strict=True):
        th = pose[2]
        R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        expected = np.linalg.solve(R, point - pose[:2])
        got = robot_frame(pose, point)
        assert np.allclose(got, expected, atol=1e-9)
        x_r, y_r = got
        assert pure_pursuit_curvature(pose, point) == pytest.approx(2 * y_r / (x_r**2 + y_r**2))


def _todo(*args):
    raise NotImplementedError


def test_check_curvature():
    def mine(x_r, y_r):
        return 2 * y_r / (x_r**2 + y_r**2)

    def polar(x_r, y_r):
        return 2 * math.sin(math.atan2(y_r, x_r)) / math.hypot(x_r, y_r)

    assert check_curvature(mine).ok and check_curvature(polar).ok
    fb = check_curvature(lambda x, y: -mine(x, y))
    assert fb.status == "incorrect" and "sign is flipped" in fb.message
    fb = check_curvature(lambda x, y: math.atan(mine(x, y)))
    assert "bicycle law" in fb.message and "erratum 3" in fb.message
    assert "bicycle law" in check_curvature(lambda x, y: math.atan(0.3 * mine(x, y))).message
    assert "squared distance" in check_curvature(lambda x, y: 2 * y / math.hypot(x, y)).message
    assert "swapped" in check_curvature(lambda x, y: 2 * x / (x**2 + y**2)).message
    assert "factor 2" in check_curvature(lambda x, y: mine(x, y) / 2).message
    assert "not the forward offset" in check_curvature(lambda x, y: 2 * y / x**2).message
    fb = check_curvature(lambda x, y: 2 * y / (x**2 + y**2) if x > 0 else 0.0)   # forgets the case behind
    assert fb.status == "incorrect" and "(-1, 1)" in fb.message
    assert check_curvature(_todo).status == "not attempted"


def test_check_robot_frame():
    assert check_robot_frame(robot_frame).ok

    def plus_theta(p, q):
        c, s = math.cos(p[2]), math.sin(p[2])
        dx, dy = q[0] - p[0], q[1] - p[1]
        return np.array([c * dx - s * dy, s * dx + c * dy])

    assert "wrong way" in check_robot_frame(plus_theta).message
    fb = check_robot_frame(lambda p, q: robot_frame([0, 0, p[2]], q))
    assert "Subtract the robot's position" in fb.message
    assert "swapped" in check_robot_frame(lambda p, q: robot_frame(p, q)[::-1]).message
    assert "LEFT" in check_robot_frame(lambda p, q: robot_frame(p, q) * [1, -1]).message
    assert "rotation is missing" in check_robot_frame(lambda p, q: np.asarray(q) - p[:2]).message
    fb = check_robot_frame(lambda p, q: 1.0)
    assert fb.status == "incorrect" and "shape" in fb.message
    assert check_robot_frame(_todo).status == "not attempted"


def test_check_target_curvature():
    # robot at (1, 2) facing +y; target (0, 4) is 2 m ahead and 1 m to the left
    assert check_target_curvature(0.4).ok
    for wrong, words in ((-0.4, "wrong sign"), (0.8, "world-frame dy"), (2 / math.sqrt(5), "not by L_d"),
                         (math.atan(0.4), "bicycle"), (0.3, "2 y_r / (x_r^2 + y_r^2)")):
        fb = check_target_curvature(wrong)
        assert fb.status == "incorrect" and words in fb.message, (wrong, fb)
    assert check_target_curvature(None).status == "not attempted"
    assert check_target_curvature(-1.0, pose=(0.0, 0.0, 0.0), target=(1.0, -1.0)).ok


def _wrong_after(n, right, wrong):
    """A learner's function that is right on the check's first ``n`` cases and wrong from then on."""
    calls = []

    def fn(*args):
        calls.append(args)
        return right(*args) if len(calls) <= n else wrong(*args)

    return fn


# ------------------------------------------------------------------ blind spot: atan, not atan2 (09.1)


def _atan_polar(x_r, y_r):
    """The polar form with the bearing from atan(y_r / x_r): right in front, wrong behind."""
    return 2 * np.sin(np.arctan(y_r / x_r)) / np.hypot(x_r, y_r)


def test_check_curvature_names_atan_instead_of_atan2_not_a_flipped_sign():
    fb = check_curvature(_atan_polar)
    assert fb.status == "incorrect"
    assert "(-1, 1)" in fb.message                              # the first target behind
    assert "wrong quadrant" in fb.message and "arctan2" in fb.message
    assert "sign is flipped" not in fb.message
    # it is named on the other target behind too (right of the robot), and with math.atan
    fb = check_curvature(_wrong_after(5, lambda x, y: 2 * y / (x**2 + y**2), _atan_polar))
    assert "(-2, -1)" in fb.message and "wrong quadrant" in fb.message, fb
    fb = check_curvature(lambda x, y: 2 * math.sin(math.atan(y / x)) / math.hypot(x, y))
    assert "wrong quadrant" in fb.message
    # a sign flipped everywhere is still a flipped sign (it fails in front of the robot first)
    fb = check_curvature(lambda x, y: -2 * y / (x**2 + y**2))
    assert "sign is flipped" in fb.message and "quadrant" not in fb.message


# ------------------------------------------------------------------ blind spot: degrees, not radians (09.3)


def _kappa_rotation_in_degrees(pose, target):
    """Exercise 3 by a learner who writes the heading in degrees: cos(90), sin(90)."""
    theta = math.degrees(pose[2])
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    x_r = math.cos(theta) * dx + math.sin(theta) * dy
    y_r = -math.sin(theta) * dx + math.cos(theta) * dy
    return 2 * y_r / (x_r**2 + y_r**2)


def _kappa_bearing_in_degrees(pose, target):
    """... who works the bearing out in degrees (26.57) and puts it into sin."""
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    bearing = math.degrees(math.atan2(dy, dx)) - math.degrees(pose[2])
    return 2 * math.sin(bearing) / math.hypot(dx, dy)


def _kappa_mixed_units(pose, target):
    """... who subtracts the heading in degrees from a bearing in radians."""
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    return 2 * math.sin(math.atan2(dy, dx) - math.degrees(pose[2])) / math.hypot(dx, dy)


@pytest.mark.parametrize(
    "learner", [_kappa_rotation_in_degrees, _kappa_bearing_in_degrees, _kappa_mixed_units]
)
@pytest.mark.parametrize("pose, target", [
    ((1.0, 2.0, math.pi / 2), (0.0, 4.0)),                      # the notebook's numbers
    ((2.0, -1.0, math.pi / 3), (2.5, 1.0)),
    ((0.0, 0.0, -2.0), (-1.0, -2.5)),
])
def test_check_target_curvature_names_degrees_instead_of_radians(learner, pose, target):
    wrong = learner(pose, target)
    assert not math.isclose(wrong, pure_pursuit_curvature(pose, target), rel_tol=1e-3)
    fb = check_target_curvature(wrong, pose=pose, target=target)
    assert fb.status == "incorrect" and "Degrees where radians are needed" in fb.message, fb
    assert "pi / 2" in fb.message
    # and the right answer for those numbers passes
    assert check_target_curvature(pure_pursuit_curvature(pose, target), pose=pose, target=target).ok


def test_check_target_curvature_degrees_do_not_shadow_the_other_mistakes():
    assert "wrong sign" in check_target_curvature(-0.4).message
    assert check_target_curvature(0.0, pose=(0.0, 0.0, 0.0), target=(3.0, 0.0)).ok   # theta = 0: no degrees
    fb = check_target_curvature(0.5)
    assert fb.status == "incorrect" and "Degrees" not in fb.message


# ------------------------------------------------------------------ Exercise 4: the lookahead for a radius


@pytest.mark.parametrize("offset, radius", pp_checks._LOOKAHEAD_CASES + [(2.0, 1.0), (-1.5, 30.0)])
def test_lookahead_for_radius_is_what_the_library_steers_with(offset, radius):
    L = pp_checks._lookahead_for_radius(offset, radius)
    assert L >= abs(offset) - 1e-12
    turn = lookahead_radius_run(offset, L)
    assert abs(turn) == pytest.approx(radius, rel=1e-9)
    assert math.copysign(1.0, turn) == -math.copysign(1.0, offset)     # always back towards the path
    # the robot reaches the path: drive the arc, exactly, to the lookahead point (notebook 01's motion)
    pose = np.array([15.0, 25.0 + offset, 0.0])
    target = find_lookahead(straight(), pose[:2], L, progress=10.0).target
    assert target[1] == pytest.approx(25.0)
    kappa = 1.0 / turn
    alpha = math.atan2(target[1] - pose[1], target[0] - pose[0])
    end = unicycle_exact_step(pose, [1.0, kappa], 2 * alpha / kappa)
    assert np.allclose(end[:2], target, atol=1e-9)


def _lookahead(offset, radius):
    return np.sqrt(2 * abs(offset) * radius)


# What a learner may write wrong, and the words the check must use for it.
_LOOKAHEAD_WRONG = {
    "no square root": (lambda e, r: 2 * abs(e) * r, "take the square root"),
    "factor 2": (lambda e, r: np.sqrt(abs(e) * r), "factor 2 is missing"),
    "radius for curvature": (lambda e, r: np.sqrt(2 * abs(e) / r), "radius and the curvature are swapped"),
    "along the path": (lambda e, r: np.sqrt(2 * abs(e) * r - e**2), "how far ahead along the path"),
    "no abs (numpy)": (lambda e, r: np.sqrt(2 * e * r), "use |offset|"),
    "no abs (math)": (lambda e, r: math.sqrt(2 * e * r), "use |offset|"),
    "negative": (lambda e, r: -np.sqrt(2 * abs(e) * r), "wrong sign"),
    "radius only": (lambda e, r: np.sqrt(2) * r, "Only the radius went in"),
}


def test_check_lookahead_passes_the_solution_and_is_kind_to_the_placeholder():
    fb = check_lookahead_for_radius(_lookahead)
    assert fb.ok, fb
    assert "right turn of radius 4 m" in fb.message                # the library agrees
    assert check_lookahead_for_radius(lambda e, r: math.hypot(e, math.sqrt(2 * abs(e) * r - e**2))).ok
    assert check_lookahead_for_radius(_todo).status == "not attempted"
    assert check_lookahead_for_radius(lambda e, r: None).status == "not attempted"


@pytest.mark.parametrize("mistake", list(_LOOKAHEAD_WRONG))
def test_check_lookahead_names_each_mistake_on_more_than_one_case(mistake):
    wrong, words = _LOOKAHEAD_WRONG[mistake]
    with np.errstate(invalid="ignore"):
        fb = check_lookahead_for_radius(wrong)
        assert fb.status == "incorrect" and words in fb.message, fb
        named = 0
        for n, args in enumerate(pp_checks._LOOKAHEAD_CASES):
            try:
                harmless = np.isclose(wrong(*args), _lookahead(*args))
            except ValueError:
                harmless = False
            if harmless:
                continue                             # this mistake does no harm on this case
            fb = check_lookahead_for_radius(_wrong_after(n, _lookahead, wrong))
            assert fb.status == "incorrect" and words in fb.message, (n, fb)
            assert f"({args[0]:g}, {args[1]:g})" in fb.message, (n, fb)
            named += 1
    # a mistake that only shows on the right of the path is there once; every other on all cases
    assert named >= (1 if "abs" in mistake else 3), (mistake, named)


def test_check_lookahead_without_a_known_mistake_and_odd_answers():
    fb = check_lookahead_for_radius(lambda e, r: 1.5)
    assert fb.status == "incorrect"
    assert "(0.5, 4)" in fb.message and "2" in fb.message and "1.5" in fb.message
    assert "y_r = -offset" in fb.message                       # where to start, when no mistake is known
    fb = check_lookahead_for_radius(lambda e, r: 2.0)          # right for the first case only
    assert fb.status == "incorrect" and "(-0.3, 2)" in fb.message
    fb = check_lookahead_for_radius(lambda e, r: [2.0, 2.0])
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = check_lookahead_for_radius(lambda e, r: int("two"))
    assert fb.status == "incorrect" and "ValueError" in fb.message and "|offset|" not in fb.message
