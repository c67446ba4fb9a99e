"""Notebook 11b (followers never collide): the stopped-predecessor runs, the stop-and-go drive,
their figures and the exercise checks."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure

from lfteach import sim
from lfteach.exercises import safety as ex
from lfteach.lessons import safety as les


def _not_yet(*args):
    raise NotImplementedError


# ------------------------------------------------------------------ a predecessor that stops


@pytest.fixture(scope="module")
def stopped():
    from lfteach.lessons.safety import stopped_predecessor_runs

    return stopped_predecessor_runs()          # a 12 s loss from 35 s; the leader brakes at ~38 s


def test_the_papers_fallback_hits_a_stopped_leader_and_the_camera_keeps_the_gap(stopped):
    from lfteach.lessons.safety import LEADER_BRAKES_AT, STEERING_POLICIES

    r = stopped
    assert r.policies == STEERING_POLICIES == ("last_velocity", "camera")
    assert (r.loss_start, r.loss_end) == (35.0, 47.0)
    assert r.link_lost[(r.t >= 35.0 + 1e-9) & (r.t < 47.0 - 1e-9)].all()
    assert not r.link_lost[r.t < 34.95].any()
    # the leader: 38 m to the glide-in at 1 m/s, standing still some seconds later; the same in both runs
    assert abs(r.leader_brakes_at - LEADER_BRAKES_AT) <= 0.5
    assert r.leader_brakes_at < r.leader_stopped_at < 47.0
    assert (r.leader_speed[r.t >= r.leader_stopped_at] == 0.0).all()
    lv, cam = 0, 1
    assert r.min_gap["last_velocity"] < 0.30                   # closer than a wheel base: the robots touched
    assert r.time_below_safe["last_velocity"] > 1.0
    assert r.min_gap["camera"] > r.safe_distance == 1.5 and r.time_below_safe["camera"] == 0.0
    assert r.min_gap["last_velocity"] == pytest.approx(r.gap[lv].min())
    # behind the standing leader the camera-guided follower stands about 3 m back, before the link returns
    standing = (r.t > r.leader_stopped_at + 3.0) & r.link_lost
    assert standing.any() and np.all(np.abs(r.gap[cam][standing] - r.desired_distance) < 0.2)
    # without feedforward the gap opens (by up to about v / kp = 1 m) while the leader still drives
    driving = (r.t > 36.0) & (r.t < r.leader_brakes_at)
    assert 3.4 < r.gap[cam][driving].max() < 4.2
    kinds = [k for _, k, _ in r.events["last_velocity"]]
    assert kinds.index("safe_distance_violated") < kinds.index("safe_distance_restored")
    assert not [k for _, k, _ in r.events["camera"] if k.startswith("safe_distance")]


def test_a_loss_that_ends_before_the_leader_brakes_is_harmless_for_both():
    from lfteach.lessons.safety import stopped_predecessor_runs

    r = stopped_predecessor_runs(2.0, 3.0)                     # 35 s to 37 s; braking from ~38 s
    assert min(r.min_gap.values()) > r.safe_distance
    r = stopped_predecessor_runs(0.0, 3.0)
    assert r.loss_start == r.loss_end and not r.link_lost.any()
    assert not [e for e in r.events["camera"] if e[1] == "fault_start"]


def test_blind_and_deaf_the_follower_stops_within_the_blind_stop_time():
    from lfteach.lessons.safety import stopped_predecessor_runs

    r = stopped_predecessor_runs(camera_loss=(36.0, 40.0))
    ev = {k: (t, d) for t, k, d in r.events["camera"]}
    assert ev["blind_stop"][0] == 36.0 and ev["blind_stop_ended"] == (40.0, "after 4.0 s")
    assert "within 2 s" in ev["blind_stop"][1]
    v = r.follower_speed[1]
    assert (v[(r.t >= 36.0 + 2.0 - 1e-9) & (r.t < 40.0 - 1e-9)] == 0.0).all()    # sim.BLIND_STOP_TIME = 2 s
    assert v[(r.t > 40.0) & (r.t < 42.0)].max() > 0.5                  # it sees again, and drives on
    assert r.camera_lost[(r.t >= 36.0) & (r.t < 40.0 - 1e-9)].all() and r.camera_lost.sum() == 40
    assert "blind_stop" not in [k for _, k, _ in r.events["last_velocity"]]      # that policy never looks


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"loss_duration": -1.0}, "loss_duration"),
    ({"stop_after": 31.0}, "stop_after"),
    ({"stop_after": float("nan")}, "stop_after"),
    ({"camera_loss": (40.0, 36.0)}, "camera_loss"),
    ({"camera_loss": 3.0}, "camera_loss"),
    ({"seed": -1}, "seed"),
])
def test_stopped_predecessor_runs_names_a_bad_value(kwargs, field):
    from lfteach.lessons.safety import stopped_predecessor_runs

    with pytest.raises(ValueError, match=rf"^{field}"):
        stopped_predecessor_runs(**kwargs)


# ------------------------------------------------------------------ the stop-and-go drive (exercise 1)


def test_the_stop_and_go_drive_with_the_librarys_rule():
    from lfteach.lessons.safety import stop_and_go_run
    from lfteach.pid import safe_speed

    r = stop_and_go_run(safe_speed)
    assert r.t[-1] == pytest.approx(30.0) and r.t.shape == (301,)
    # the predecessor by hand: stands 2 s, 8 m at 1 m/s, stands, 6 m, stands
    assert r.predecessor[[0, 20, 100, 160, 220, 300]] == pytest.approx([1.2, 1.2, 9.2, 9.2, 15.2, 15.2])
    np.testing.assert_allclose(np.diff(r.follower), r.speed[:-1] * r.dt, atol=1e-12)
    np.testing.assert_allclose(r.measured[1:], r.gap[:-1])          # the rule sees last step's gap
    opened = int(np.argmax(r.gap >= r.safe_distance))
    assert (r.speed[:opened] == 0.0).all() and r.speed.min() >= 0.0 and r.speed.max() <= r.command
    assert r.gap[opened:].min() >= r.safe_distance - 1e-12
    # behind a predecessor at 1 m/s it settles where the rule allows 1 m/s: safe + command * T
    assert r.gap[99] == pytest.approx(r.safe_distance + r.command * r.safety_time, abs=0.01)
    assert r.gap[-1] == pytest.approx(r.safe_distance, abs=1e-3)


def test_the_stop_and_go_drive_names_a_bad_rule_or_value():
    from lfteach.lessons.safety import stop_and_go_run

    with pytest.raises(ValueError, match="not a number"):
        stop_and_go_run(lambda v, g, s, T: "fast")
    with pytest.raises(ValueError, match="not a finite number"):
        stop_and_go_run(lambda v, g, s, T: float("nan"))
    for field in ("safe_distance", "safety_time", "dt", "duration"):
        with pytest.raises(ValueError, match=rf"^{field}"):
            stop_and_go_run(min, **{field: 0.0})
    with pytest.raises(ValueError, match=r"^command"):
        stop_and_go_run(min, command=-1.0)


def test_safe_speed_check_passes_the_reference_and_a_hand_written_rule():
    from lfteach.pid import safe_speed

    assert ex.check_safe_speed(safe_speed).ok
    fb = ex.check_safe_speed(lambda v, gap, safe, T: min(v, max(0.0, (gap - safe) / T)))
    assert fb.ok and "never reversed" in fb.message and "10 cases" in fb.message
    for args in ex.SAFE_SPEED_CASES:                       # the cases by hand
        v, gap, safe, T = args
        assert safe_speed(*args) == pytest.approx(min(v, max(0.0, (gap - safe) / T)), abs=1e-12)


def test_safe_speed_check_reports_not_attempted():
    assert ex.check_safe_speed(_not_yet).status == "not attempted"
    assert ex.check_safe_speed(lambda *a: None).status == "not attempted"
    assert ex.check_safe_speed(None).status == "not attempted"


def test_safe_speed_check_diagnoses_the_typical_mistakes():
    mistakes = {
        # the sign: the margin taken the wrong way round: drives while too close
        (lambda v, g, s, T: min(v, max(0.0, (s - g) / T))): ("already at or inside", "gap - safe_distance"),
        # divided by the time step: closes the margin in one step and overshoots on a late reading
        (lambda v, g, s, T: min(v, max(0.0, (g - s) / 0.1))): ("closing it to 1.400 m", "time step"),
        # no clamp at 0: backs up inside the safe distance
        (lambda v, g, s, T: min(v, (g - s) / T)): ("reversed", "never reverse"),
        # multiplied by the safety time: invisible with T = 1 s, caught on the cases
        (lambda v, g, s, T: min(v, max(0.0, (g - s) * T))): ("(1.2, 1.9, 1.5, 0.5)", "do not multiply"),
        (lambda v, g, s, T: max(v, max(0.0, (g - s) / T))): ("already at or inside", "min(v, limit)"),
        (lambda v, g, s, T: max(0.0, (g - s) / T)): ("expected 1, got 1.5", "the limit itself"),
        (lambda v, g, s, T: v if g > s else 0.0): ("closing it to", "only at the line"),
        (lambda v, g, s, T: 0.0): ("never moved", "gap now"),
        (lambda v, g, s, T: 2.0): ("asked for 1 m/s", "only slow down"),
    }
    for fn, words in mistakes.items():
        fb = ex.check_safe_speed(fn)
        assert fb.status == "incorrect" and all(w in fb.message for w in words), fb


def test_safe_speed_check_catches_a_follower_that_never_resumes():
    def latched():
        stopped = False

        def rule(v, gap, safe, T):
            nonlocal stopped
            stopped = stopped or gap < safe + 0.05          # an emergency stop that is never released
            return 0.0 if stopped else min(v, max(0.0, (gap - safe) / T))

        return rule

    fb = ex.check_safe_speed(latched())
    assert fb.status == "incorrect" and "drove off at t = 2 s" in fb.message and "flag" in fb.message, fb

    def sticky():                                           # resumes the first time, not the second
        calls = []

        def rule(v, gap, safe, T):
            calls.append(gap)
            if len(calls) > 100 and gap < safe + 0.05:
                calls.append(None)
            return 0.0 if None in calls else min(v, max(0.0, (gap - safe) / T))

        return rule

    fb = ex.check_safe_speed(sticky())
    assert fb.status == "incorrect" and "drove off at t = 16 s" in fb.message
    assert "did not drive on" in fb.message


def test_safe_speed_check_reports_a_crash_or_a_non_number():
    fb = ex.check_safe_speed(lambda v, g, s, T: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_safe_speed(lambda v, g, s, T: "slow")
    assert fb.status == "incorrect" and "return a speed" in fb.message
    fb = ex.check_safe_speed(lambda v, g, s, T: v if g > 2.9 else float("nan"))
    assert fb.status == "incorrect" and "not a finite number" in fb.message


# ------------------------------------------------------------------ the figures


def test_the_stop_figure_draws_both_policies_with_every_axis_labelled(stopped):
    fig = Figure()
    les.draw_stop(stopped, fig)
    ax_gap, ax_v = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_gap.get_ylabel() == "true gap to the leader [m]" and ax_v.get_xlabel() == "time [s]"
    for i, p in enumerate(stopped.policies):
        line = next(ln for ln in ax_gap.lines if ln.get_label().startswith(les.STEERING_LABELS[p]))
        np.testing.assert_allclose(line.get_ydata(), stopped.gap[i])
        assert f"min {stopped.min_gap[p]:.2f} m" in line.get_label()
    assert ax_gap.get_xlim()[0] == pytest.approx(stopped.loss_start - 8.0, abs=0.11)
    assert len(ax_gap.patches) == 1                 # one stretch of link loss, no camera loss


def test_the_stop_figure_shades_a_camera_loss_too():
    fig = Figure()
    les.draw_stop(les.stopped_predecessor_runs(camera_loss=(36.0, 40.0)), fig)
    assert unlabelled_axes(fig) == [] and len(fig.axes[0].patches) == 2


def test_the_stop_and_go_figure_labels_every_axis():
    drive = les.stop_and_go_run(min)                # a rule that never brakes: the gap goes negative
    fig = Figure()
    les.draw_stop_and_go(drive, fig)
    ax_gap, ax_v = fig.axes
    assert unlabelled_axes(fig) == []
    assert ax_gap.get_ylabel() == "gap [m]" and ax_v.get_ylabel() == "speed [m/s]"
    np.testing.assert_allclose(ax_gap.lines[0].get_ydata(), drive.gap)
    np.testing.assert_allclose(ax_v.lines[1].get_ydata(), drive.speed)


def test_the_stopped_runs_carry_the_gain_and_the_cruise_speed(stopped):
    assert (stopped.kp, stopped.cruise_speed) == (1.0, 1.0)
    # without feedforward the camera-guided follower opens the gap by about v / kp
    driving = (stopped.t > 36.0) & (stopped.t < stopped.leader_brakes_at)
    widest = stopped.gap[1][driving].max()
    assert abs(widest - (stopped.desired_distance + stopped.cruise_speed / stopped.kp)) < 0.4


# ------------------------------------------------------------------ exercise 2: the closing part


def _layer_by_sim(v, gap, bearing, safe, T):
    """``sim.safety_layer`` itself, for a follower that is not blind (a run of one, its floats)."""
    from lfteach._engine.single import Single

    assert T == sim.SAFETY_TIME or T != T          # the simulation's safety time is a constant
    run = SimpleNamespace(ops=Single(), dt=0.1,
                          sc=SimpleNamespace(followers=SimpleNamespace(safe_distance=safe, max_speed=1.5)))
    return sim.safety_layer(run, SimpleNamespace(v_cmd=v, blind=False), v, gap, bearing)


def test_the_layer_speed_reference_is_the_simulations_safety_layer():
    cases = [c for c in ex.LAYER_SPEED_CASES if c[4] == sim.SAFETY_TIME]
    assert len(cases) >= 7
    cases += [(0.3, 1.0, math.pi / 2, 1.5, 1.0), (0.7, 2.5, -2.0, 1.0, 1.0), (1.5, 1.9, -0.2, 1.5, 1.0)]
    for args in cases:
        assert ex.layer_speed(*args) == pytest.approx(_layer_by_sim(*args), abs=1e-12), args


def test_the_layer_speed_reference_by_hand():
    for v, gap, bearing, safe, T in ex.LAYER_SPEED_CASES:
        closing = math.cos(bearing)
        got = ex.layer_speed(v, gap, bearing, safe, T)
        assert 0.0 <= got <= v
        if closing <= 0.0:
            assert got == v                           # beside or behind: nothing closes
        else:                                         # the closing part is within the cap, and on it if cut
            assert got * closing <= max(0.0, (gap - safe) / T) + 1e-12 or got == v
            assert got == v or got * closing == pytest.approx(max(0.0, (gap - safe) / T))
    assert ex.layer_speed(1.0, 2.0, 0.0, 1.5, 1.0) == pytest.approx(0.5)      # exercise 1's rule ahead


def _layer_by_hand(v, gap, bearing, safe, T):
    c = np.cos(bearing)
    return v if c <= 0 else min(v, max(0.0, (gap - safe) / T) / c)


def test_layer_speed_check_passes_a_solution_and_waits_for_an_attempt():
    assert ex.check_layer_speed(_layer_by_hand).ok
    fb = ex.check_layer_speed(ex.layer_speed)
    assert fb.ok and "behind" in fb.message
    assert ex.check_layer_speed(_not_yet).status == "not attempted"
    assert ex.check_layer_speed(lambda *a: None).status == "not attempted"
    assert ex.check_layer_speed(None).status == "not attempted"


def _limit(g, s, T):
    return max(0.0, (g - s) / T)


def _div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(a) / np.float64(b))


LAYER_MISTAKES = {
    "capped the whole speed": lambda v, g, b, s, T: min(v, _limit(g, s, T)),
    "Multiplied by cos(bearing)": lambda v, g, b, s, T: min(v, _limit(g, s, T) * np.cos(b)),
    "returned the closing part": lambda v, g, b, s, T: min(v * np.cos(b), _limit(g, s, T)),
    "radians already": lambda v, g, b, s, T: min(v, _div(_limit(g, s, T), np.cos(np.deg2rad(b)))),
    "not v sin(bearing)": lambda v, g, b, s, T: min(v, _div(_limit(g, s, T), np.sin(b))),
    "Dividing by a negative cosine": lambda v, g, b, s, T: min(v, _div(_limit(g, s, T), np.cos(b))),
    "abs(cos(bearing))": lambda v, g, b, s, T: min(v, _div(_limit(g, s, T), abs(np.cos(b)))),
    "does not have to stand":
        lambda v, g, b, s, T: 0.0 if np.cos(b) <= 0 else min(v, _limit(g, s, T) / np.cos(b)),
    "never reverse": lambda v, g, b, s, T: v if np.cos(b) <= 0 else min(v, (g - s) / T / np.cos(b)),
    "min(v, ...)": lambda v, g, b, s, T: v if np.cos(b) <= 0 else _limit(g, s, T) / np.cos(b),
}


@pytest.mark.parametrize("words", list(LAYER_MISTAKES))
def test_layer_speed_check_names_each_mistake(words):
    fb = ex.check_layer_speed(LAYER_MISTAKES[words])
    assert fb.status == "incorrect" and words in fb.message, fb


def test_each_layer_mistake_is_told_apart_on_the_cases():
    """No two known mistakes give the same answers on every case (or one would hide the other)."""
    answers = [[wrong(*c) for c in ex.LAYER_SPEED_CASES] for wrong, _ in ex._LAYER_MISTAKES]
    expected = [ex.layer_speed(*c) for c in ex.LAYER_SPEED_CASES]
    for i, a in enumerate(answers):
        assert not np.allclose(a, expected, atol=1e-9, equal_nan=True), ex._LAYER_MISTAKES[i][1]
        for b in answers[i + 1:]:
            assert not np.allclose(a, b, atol=1e-9, equal_nan=True)


def test_layer_speed_check_with_two_mistakes_or_none_it_knows():
    # no clamp at 0 and no case for cos <= 0: on the failing case two known mistakes give its answer
    fb = ex.check_layer_speed(lambda v, g, b, s, T: min(v, (g - s) / T / np.cos(b)))
    assert fb.status == "incorrect" and "2 known mistakes give this answer" in fb.message
    assert "negative cosine" in fb.message and "returned the closing part" in fb.message
    fb = ex.check_layer_speed(lambda v, g, b, s, T: 0.9 * _layer_by_hand(v, g, b, s, T))
    assert fb.status == "incorrect" and "For this case" in fb.message
    assert "v cos(bearing) = 0.6 m/s" in fb.message


def test_layer_speed_check_reports_a_crash_or_a_non_number():
    fb = ex.check_layer_speed(lambda v, g, b, s, T: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message
    fb = ex.check_layer_speed(lambda v, g, b, s, T: "slow")
    assert fb.status == "incorrect" and "not a number" in fb.message
