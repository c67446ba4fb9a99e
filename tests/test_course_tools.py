"""The course's tools: exercise checks, widgets, the course map, plotting building blocks."""

from __future__ import annotations

import math
import os
import re

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from offline_checks import remote_loads

from lfteach import exercises, kinematics, plotting, widgets
from lfteach.course import ALWAYS_ALLOWED, COURSE, lesson, taught_before
from lfteach.errata import paper_camera_jacobian
from lfteach.sensors import camera_jacobian, camera_model


# ----------------------------------------------------------------- exercises
def _ref(x):
    return 3.0 * np.asarray(x)


CASES = [(1.0,), (np.array([1.0, -2.0]),)]


def test_check_function_statuses_and_messages():
    assert exercises.check_function(_ref, _ref, CASES, name="t").ok
    fb = exercises.check_function(lambda x: 2.0 * np.asarray(x), _ref, CASES, name="t")
    assert fb.status == exercises.INCORRECT and "expected 3, got 2" in fb.message
    fb = exercises.check_function(lambda x: [1.0, 2.0, 3.0], _ref, CASES, name="t")
    assert fb.status == exercises.INCORRECT and "shape" in fb.message
    fb = exercises.check_function(lambda x: 1 / 0, _ref, CASES, name="t")
    assert fb.status == exercises.INCORRECT and "ZeroDivisionError" in fb.message
    fb = exercises.check_function(lambda x: "three", _ref, CASES, name="t")
    assert fb.status == exercises.INCORRECT and "not a number" in fb.message


@pytest.mark.parametrize("placeholder", [None, ..., lambda x: None, lambda x: ...])
def test_placeholders_are_not_attempted(placeholder):
    assert exercises.check_function(placeholder, _ref, CASES, name="t").status == exercises.NOT_ATTEMPTED


def test_not_implemented_is_not_attempted_and_says_what_to_do():
    def todo(x):
        raise NotImplementedError

    fb = exercises.check_function(todo, _ref, CASES, name="triple")
    assert fb.status == exercises.NOT_ATTEMPTED and "raise NotImplementedError" in fb.message
    assert not fb.ok


def test_diagnose_adds_the_known_mistake():
    def diagnose(got, expected, args):
        return "the sign is flipped" if np.allclose(got, -np.asarray(expected)) else None

    fb = exercises.check_function(lambda x: -_ref(x), _ref, CASES, name="t", diagnose=diagnose)
    assert fb.message.endswith("the sign is flipped")
    fb = exercises.check_function(lambda x: _ref(x) + 1, _ref, CASES, name="t", diagnose=diagnose)
    assert "sign" not in fb.message


def test_check_value():
    assert exercises.check_value(None, 1.0, name="v").status == exercises.NOT_ATTEMPTED
    assert exercises.check_value(1.0 + 1e-9, 1.0, name="v").ok
    fb = exercises.check_value(2.0, 1.0, name="v", hint="halve it")
    assert fb.status == exercises.INCORRECT and fb.message.endswith("halve it")
    assert exercises.check_value("a lot", 1.0, name="v").status == exercises.INCORRECT


def test_check_jacobian_attempt_catches_the_papers_camera_sign(rng):
    points = [np.array([1.0, 2.0, 0.3]), np.array([-3.0, 1.0, 2.9])]
    leader = (np.array([4.0, 5.0]),)
    ok = exercises.check_jacobian_attempt(
        camera_jacobian,
        camera_model,
        points,
        name="H",
        args=leader,
        angular_outputs=(1,),
        output_names=("d", "alpha"),
        input_names=("x", "y", "theta"),
    )
    assert ok.ok
    bad = exercises.check_jacobian_attempt(
        paper_camera_jacobian,
        camera_model,
        points,
        name="H",
        args=leader,
        angular_outputs=(1,),
        output_names=("d", "alpha"),
        input_names=("x", "y", "theta"),
        hints={(1, 0): "differentiate atan2(dy, dx) with respect to x again"},
    )
    assert bad.status == exercises.INCORRECT
    assert "d alpha / d x" in bad.message and "sign is flipped" in bad.message
    assert bad.message.endswith("with respect to x again")


def test_a_wrong_matrix_answer_is_shown_by_its_first_differing_entry_not_dumped_whole():
    """A 3x3 answer wrong in two entries: the message gives the first one in row-major order, its index
    and both values, and how many others differ; no array is printed. Small answers stay whole."""
    P = np.arange(9.0).reshape(3, 3)

    def wrong(x):
        out = x * P
        out[1, 2], out[2, 0] = -out[1, 2], 99.0
        return out

    fb = exercises.check_function(wrong, lambda x: x * P, [(2.0,)], name="P")
    assert "entry [1, 2] of the (3, 3) result: expected 10, got -10; 1 more of the 9 entries differ" \
        in fb.message
    assert "[[" not in fb.message
    fb = exercises.check_value(np.eye(3), np.diag([1.0, 2.0, 1.0]), name="I")
    assert "entry [1, 1] of the (3, 3) result: expected 2, got 1 (the only one that differs)" in fb.message
    assert "expected [3., 6.], got [6., 3.]" in exercises.check_function(
        lambda x: 3.0 * np.asarray(x)[::-1], _ref, [(np.array([1.0, 2.0]),)], name="t").message


def test_a_wrong_jacobian_is_called_yours_with_its_index_and_a_transposed_one_is_named():
    points, leader = [np.array([1.0, 2.0, 0.3])], (np.array([4.0, 5.0]),)
    kw = dict(name="H", args=leader, angular_outputs=(1,), output_names=("d", "alpha"),
              input_names=("x", "y", "theta"))
    fb = exercises.check_jacobian_attempt(paper_camera_jacobian, camera_model, points, **kw)
    assert re.search(r"d alpha / d x is wrong \(entry \[1, 0\]\): yours -?[\d.]+, finite differences",
                     fb.message)
    assert "analytic" not in fb.message and "[[" not in fb.message
    f = lambda x: np.array([x[0] + 2 * x[1], 3 * x[1], x[0] * x[2]])      # noqa: E731
    J = lambda x: np.array([[1.0, 2.0, 0.0], [0.0, 3.0, 0.0], [x[2], 0.0, x[0]]])      # noqa: E731
    x = [np.array([1.0, 2.0, 4.0])]
    assert exercises.check_jacobian_attempt(J, f, x, name="J").ok
    fb = exercises.check_jacobian_attempt(lambda x: J(x).T, f, x, name="J")
    assert "is the transpose of the Jacobian" in fb.message
    fb = exercises.check_jacobian_attempt(lambda x: -J(x), f, x, name="J")
    assert "is wrong (entry [0, 0])" in fb.message and "4 more of the 9 entries differ" in fb.message


def test_feedback_displays():
    fb = exercises.incorrect("ex <1>", "a < b\nsecond line")
    html = fb._repr_html_()
    assert "ex &lt;1&gt;" in html and "a &lt; b<br>second line" in html and "incorrect" in html
    assert str(fb) == "[incorrect] ex <1>: a < b\nsecond line"


# ----------------------------------------------------------------- widgets
def test_interactive_figure_recomputes_on_release():
    calls = []

    def compute(a, b, scale):
        calls.append((a, b))
        return np.arange(3) * a * scale + b

    def draw(data, fig):
        fig.gca().plot(data)

    controls = {"a": widgets.slider(1.0, 0.0, 5.0, 0.5, "a"), "b": widgets.int_slider(0, -3, 3, "b")}
    box = widgets.interactive_figure(compute, draw, controls, show=False, fixed={"scale": 2.0})
    assert calls == [(1.0, 0)]
    assert all(not w.continuous_update for w in controls.values())
    controls["a"].value = 2.5
    controls["b"].value = 1
    assert calls[-1] == (2.5, 1) and np.array_equal(box.last_data, [1.0, 6.0, 11.0])
    assert not plt.get_fignums()  # every figure it drew is closed


# ----------------------------------------------------------------- course map
def test_course_map_is_ordered_and_consistent():
    numbers = [les.number for les in COURSE]
    assert [n for n in numbers if len(n) == 2] == [f"{k:02d}" for k in range(14)]   # never renumbered
    assert numbers == sorted(numbers) and all(re.fullmatch(r"\d\d[a-z]?", n) for n in numbers)
    assert all(les.slug.startswith(les.number + "-") for les in COURSE)
    assert lesson("02b").slug == "02b-kalman-in-one-dimension"
    assert lesson("09").slug == lesson("09-pure-pursuit").slug
    with pytest.raises(ValueError, match="lesson"):
        lesson("14")
    assert "lfteach.ekf" not in taught_before("02") and "lfteach.ekf" in taught_before("03")
    assert set(ALWAYS_ALLOWED) <= taught_before("00")
    for les in COURSE:  # every module named exists
        for m in les.modules:
            __import__(m)


# ----------------------------------------------------------------- plotting building blocks
def test_covariance_ellipse_axes_follow_the_eigenvectors():
    fig, ax = plt.subplots()
    C = np.array([[4.0, 0.0], [0.0, 1.0]])
    e = plotting.covariance_ellipse(ax, [1.0, 2.0], C, nsigma=2.0)
    assert sorted([e.width, e.height]) == pytest.approx([4.0, 8.0])
    # rotated 30 degrees: the long axis points at 30 degrees
    a = math.radians(30)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    e2 = plotting.covariance_ellipse(ax, [0, 0], R @ C @ R.T, nsigma=1.0)
    long_is_width = e2.width > e2.height
    angle = e2.angle if long_is_width else e2.angle - 90
    assert math.isclose((angle - 30) % 180, 0, abs_tol=1e-6) or math.isclose(
        (angle - 30) % 180, 180, abs_tol=1e-6
    )
    with pytest.raises(ValueError, match="nsigma"):
        plotting.covariance_ellipse(ax, [0, 0], C, nsigma=0.0)
    plt.close(fig)


def test_draw_robot_points_along_its_heading():
    fig, ax = plt.subplots()
    poly = plotting.draw_robot(ax, [2.0, 3.0, math.pi / 2], size=1.0)
    tip = poly.get_xy()[0]
    assert np.allclose(tip, [2.0, 4.0])
    plt.close(fig)


def test_animation_frames_show_the_poses():
    ts = np.arange(50) * 0.1
    poses = np.zeros((50, 2, 3))
    poses[:, 0, 0] = ts
    poses[:, 1, 1] = ts
    anim = plotting.animate_poses(ts, poses, frames=5, trail=1.0)
    html = plotting.animation_html(anim)
    assert "<script" in html and html.count("frames[") >= 5
    with pytest.raises(ValueError, match="poses"):
        plotting.animate_poses(ts, poses[:-1])
    # the robot step the animation shows is the kinematics' (a straight drive along x)
    x = np.array([0.0, 0.0, 0.0])
    for _ in range(10):
        x = kinematics.unicycle_step(x, [1.0, 0.0], 0.1)
    assert np.allclose(x[:2], poses[10, 0, :2])


def test_the_animation_player_loads_nothing_from_the_network():
    """matplotlib's player links Font Awesome from a CDN; animation_html drops it and draws the icons."""
    ts = np.arange(10) * 0.1
    anim = plotting.animate_poses(ts, np.zeros((10, 3)), frames=3)
    raw = anim.to_jshtml(default_mode="once")
    html = plotting.animation_html(anim)
    assert not remote_loads(html), (
        "animation_html loads from the network: has matplotlib's to_jshtml markup changed so that "
        f"plotting.FONT_AWESOME_LINK no longer finds the Font Awesome link? {remote_loads(html)}"
    )
    assert plotting.FONT_AWESOME_LINK.search(raw) or not remote_loads(raw)
    # every icon of the player's buttons has a character of ours (a renamed icon would be blank)
    icons = set(re.findall(r'<i class="fa ([a-z-]+)', html))
    assert icons >= {"fa-play", "fa-pause", "fa-step-forward", "fa-step-backward"}, icons
    missing = {i for i in icons if f".{i}::before" not in plotting.PLAYER_CSS}
    assert not missing and f"<style>{plotting.PLAYER_CSS}</style>" in html, missing
    assert html.startswith('<div class="lf-animation">') and html.count("<img") == 1
    plt.close("all")
    # HTML without the player passes through untouched; a non-string is refused
    assert plotting.offline_player("<p>table</p>") == "<p>table</p>"
    with pytest.raises(ValueError, match=r"^html"):
        plotting.offline_player(None)


def test_log_slider_spans_the_range_and_rejects_a_bad_one():
    s = widgets.log_slider(0.1, 0.001, 10.0, "q")
    assert s.base == 10.0 and math.isclose(10**s.min, 0.001) and math.isclose(10**s.max, 10.0)
    assert not s.continuous_update and math.isclose(s.value, 0.1)
    with pytest.raises(ValueError, match="log_slider"):
        widgets.log_slider(1.0, 0.0, 10.0, "q")
