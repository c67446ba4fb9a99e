"""Followers never collide (issue 15): the acceptance tests.

1. A property over realistic scenarios with faults of every kind: under the default
   ``link_loss_policy = "camera"`` no follower's true gap to its predecessor drops
   below ``safe_distance - MARGIN`` and no two robots come closer than the wheel base.
2. The paper's fallback (``"last_velocity"``) breaks it on one concrete scenario.
3. The safety layer leaves the filter honest and the distance keeping as good as before.
4. Events and metrics on scripted runs whose numbers are worked out by hand.
5. ``lfteach run`` for 180 s on the default path: the convoy keeps driving, no violation.
"""

from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from safety_cases import (
    BLIND_FROM_A_BAD_START,
    BOTH_DEAF_AT_THE_TURN,
    CATCHING_UP_DEAF,
    CORRECTED_WHILE_BLIND,
    DEAF_AT_THE_CROSSING,
    DEAF_BACK_AT_ITS_FOLLOWER,
    GIVEN_WAY_TO_AN_ESTIMATE,
    HALF_A_TURN_OFF,
    HEADING_ASTRAY,
    HELD_WHERE_IT_SEEMED,
    LEADER_UNHEARD_AT_THE_CROSSING,
    LONG_BLIND_STOP,
    PASSED_BY_A_DEAF_PREDECESSOR,
    RESEEDS_FIGHT,
    STRETCHED_AT_THE_CROSSING,
    UNSEEN_WHILE_STEPPING_ASIDE,
)
from strategies import examples, to_toml

from lfteach import cli, load_scenario, montecarlo, paths, sim, simulate
from lfteach._engine.single import Single
from lfteach.angles import wrap_angle
from lfteach.result import load_result

# ------------------------------------------------------------------ the margin
#: Sigmas of camera range noise the property allows below the safe distance. The safety
#: layer caps the speed at ``(range - safe) / SAFETY_TIME`` on the *measured* range, so a
#: reading that is ``n`` too long lets the follower close ``n dt / SAFETY_TIME`` more than
#: it should in that step. Below the safe distance only readings longer than the remaining
#: shortfall move it at all, so the shortfall is a ratchet that grows by ``dt / T`` times
#: the excess of a reading over it: ~0.008 sigma per step at 1 sigma, ~4e-4 sigma at 3
#: sigma. Standing for minutes behind a stopped predecessor it creeps to about 2 sigma;
#: 3 sigma is reached only after ~10^4 steps of standing, far beyond these runs.
NOISE_SIGMAS = 3.0


def margin(sc) -> float:
    """How far (m) below the safe distance the property lets a true gap go, in this scenario.

    ``NOISE_SIGMAS`` camera range sigmas (see above), plus one step of travel of the
    predecessor: the follower decides on the gap measured at the start of a step, and the
    robot ahead may come towards it during the step (a turn on a small path) before the
    next reading.
    """
    top = max(sc.leader.speed, sc.followers.max_speed)
    return NOISE_SIGMAS * sc.sensors.camera_range_std + top * sc.simulation.dt


def gaps(res):
    """``(gap to the predecessor (N, F), smallest distance between any two robots (N,))``, m, true."""
    xy = res.truth[:, :, :2]
    pair = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    i, j = np.triu_indices(res.n_robots, 1)
    return res.following_distance()[:, 1:], pair[:, i, j].min(axis=1)


# ------------------------------------------------------------------ realistic scenarios
#: Longest camera loss (s) drawn inside a link loss: blind and deaf, the follower stands still
#: meanwhile and its predecessor drives on, round a lobe of the figure eight and back at it.
BLIND_AT_MOST = 60.0


def _fault(kind, robot, start, length):
    return {"kind": kind, "robot": robot, "start": float(start), "end": float(start + length)}


@st.composite
def safety_scenarios(draw):
    """A scenario dict inside the range a course would use, where the danger lies.

    Not the full fuzz domain of ``strategies.valid_scenario_dicts``: there, a camera noise
    of metres makes the camera meaningless and a safe distance of a centimetre is below the
    robot's own size; no braking rule can hold a gap it cannot measure. Here:

    * every built-in path, on a 30, 40 or 50 m map, laps 1 or ``"until_end"`` (the figure
      eight ends at its own crossing); the run lasts 20 to 120 s but ends at most 5 to 40 s
      after the leader stops (the end of an open path, or of its one lap), so that stop
      falls inside most runs;
    * 1 to 10 followers, 1.5 to 5 m apart, the convoy up to half the path (on the figure
      eight, stretched by a stop, it meets its own leader at the crossing);
    * the followers' top speed 0.5 to 1.5 m/s, the leader at 30 to 100 % of it (at 100 % a
      follower left behind never catches up);
    * sensor noise from a good to a poor robot (camera range 0.01 to 0.1 m, bearing 0.3 to
      3 degrees, GPS 0.2 to 1 m, encoders 0.01 to 0.1 rad/s), 0 to 20 % of messages dropped,
      random GPS outages, followers with or without GPS;
    * a camera that sees all round (the default) or only 40 to 360 degrees ahead, as far as 8 to
      30 m: a narrower camera loses its predecessor in bends and sees fewer of the other robots;
    * safe distance ``"auto"`` or 30 to 70 % of the desired distance; dt 0.05, 0.1 or 0.2 s;
    * 1 to 6 faults, most starting up to 20 s before the leader stops (the predecessor stops
      or slows during the loss): link losses of 0.5 to 60 s, camera losses of 0.5 to
      ``BLIND_AT_MOST`` s inside them (blind and deaf), camera losses alone of up to 20 s,
      GPS outages of up to 30 s.
    """
    name = draw(st.sampled_from(paths.PATH_NAMES))
    map_size = draw(st.sampled_from([50.0, 40.0, 30.0]))
    path = paths.builtin_path(name, map_size)
    laps = draw(st.sampled_from([1, "until_end"]))
    max_speed = draw(st.floats(0.5, 1.5))
    speed = max_speed * draw(st.floats(0.3, 1.0))
    desired = draw(st.floats(1.5, 5.0))
    count = max(1, min(draw(st.integers(1, 10)), int(0.5 * path.length / desired)))
    safe = draw(st.one_of(st.just("auto"), st.floats(0.3, 0.7).map(lambda f: f * desired)))
    dt = draw(st.sampled_from([0.1, 0.05, 0.2]))
    # when the leader stops (the end of an open path, or of its one lap), roughly
    stops = path.length / speed if (laps == 1 or not path.closed) else math.inf
    duration = round(min(draw(st.floats(20.0, 120.0)), stops + draw(st.floats(5.0, 40.0))) / dt) * dt
    followers = [f"follower_{k}" for k in range(1, count + 1)]
    gps = draw(st.booleans())
    faults = []
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["comm_loss", "comm_loss", "camera_loss", "blind", "gps_outage"]))
        robot = draw(st.sampled_from(followers))
        if kind == "gps_outage":
            faults.append(_fault("gps_outage", draw(st.sampled_from(["leader"] + (followers if gps else []))),
                                 draw(st.floats(0.0, duration)), draw(st.floats(0.5, 30.0))))
            continue
        # faults start around the leader's stop when it stops within the run
        around = stops if stops < duration else draw(st.floats(0.0, duration))
        start = max(0.0, around - draw(st.floats(0.0, 20.0)))
        if kind == "camera_loss":
            faults.append(_fault("camera_loss", robot, start, draw(st.floats(0.5, 20.0))))
            continue
        length = draw(st.floats(0.5, 60.0))
        faults.append(_fault("comm_loss", robot, start, length))
        if kind == "blind":                     # the camera lost too, for part of the link loss
            faults.append(_fault("camera_loss", robot, max(0.0, start + draw(st.floats(-5.0, length))),
                                 draw(st.floats(0.5, BLIND_AT_MOST))))
    return {
        "simulation": {"dt": dt, "duration": duration, "map_size": map_size,
                       "seed": draw(st.integers(0, 2**31))},
        "leader": {"path": name, "speed": speed, "laps": laps},
        "followers": {"count": count, "desired_distance": desired, "max_speed": max_speed,
                      "safe_distance": safe, "gps": gps},
        "sensors": {
            "camera_range_std": draw(st.floats(0.01, 0.1)),
            "camera_bearing_std": math.radians(draw(st.floats(0.3, 3.0))),
            "gps_noise_std": draw(st.floats(0.2, 1.0)),
            "encoder_noise_std": draw(st.floats(0.01, 0.1)),
            "comm_drop_probability": draw(st.floats(0.0, 0.2)),
            "gps_outage_probability": draw(st.floats(0.0, 0.02)),
            "camera_field_of_view": draw(st.one_of(st.just(2 * math.pi),
                                                   st.floats(40.0, 360.0).map(math.radians))),
            "camera_max_range": draw(st.floats(8.0, 30.0)),
        },
        "faults": faults,
    }


def _scenario(data, policy="camera"):
    followers = {**data["followers"], "link_loss_policy": policy}
    return load_scenario().with_values({**data, "followers": followers})


def check_safety(sc, res):
    """The property: no true gap below ``safe_distance - margin(sc)``, no two robots within a wheel base."""
    follow, closest = gaps(res)
    safe, m = sc.followers.safe_distance, margin(sc)
    k, j = np.unravel_index(np.argmin(follow), follow.shape)
    assert follow[k, j] >= safe - m, (f"{res.followers[j]} {follow[k, j]:.3f} m behind its predecessor "
                                      f"at t = {res.t[k]:.1f} s (safe {safe:g} m)")
    k = int(np.argmin(closest))
    assert closest[k] >= sc.robot.wheel_base, f"two robots {closest[k]:.3f} m apart at t = {res.t[k]:.1f} s"


# ------------------------------------------------------------------ 1. the property
@examples(25)
@given(safety_scenarios())
def test_no_follower_closes_in_below_the_safe_distance(data):
    """Any realistic scenario, faults of every kind: the camera policy keeps every gap."""
    sc = _scenario(data)
    check_safety(sc, simulate(sc))


# ------------------------------------------------------------------ 2. the paper's fallback breaks it
#: The issue's case, on a short straight road: the leader glides to a stop at its end (x = 45 m,
#: about 40 s) while follower_1 hears nothing from 30 s to 55 s.
LEADER_STOPS_IN_A_LINK_LOSS = {
    "simulation": {"duration": 60.0},
    "leader": {"path": "straight", "speed": 1.0, "laps": 1},
    "followers": {"count": 2},
    "sensors": {"comm_drop_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 30.0, "end": 55.0}],
}


def test_the_papers_last_velocity_fallback_fails_the_property_where_the_camera_holds():
    """``"last_velocity"`` drives follower_1 on at the stale speed into the stopped leader."""
    camera = _scenario(LEADER_STOPS_IN_A_LINK_LOSS)
    paper = _scenario(LEADER_STOPS_IN_A_LINK_LOSS, "last_velocity")
    check_safety(camera, simulate(camera, seed=3))
    res = simulate(paper, seed=3)
    with pytest.raises(AssertionError, match="follower_1"):
        check_safety(paper, res)
    assert gaps(res)[0][:, 0].min() < paper.robot.wheel_base        # not a graze: it drives into it


def test_a_stale_broadcast_fades_the_feedforward_out_instead_of_braking_in_one_step():
    """follower_1's link goes at 30 s (last message 29.9 s), the leader still cruising at 1 m/s:
    from 30.5 s the feedforward fades out over SAFETY_TIME, 0.1 m/s per step, instead of the whole
    1 m/s in one step. On the camera's gap the command also jitters by the range noise through the
    PID (up to about 0.2 m/s per step here), so no step may brake by more than 0.3 m/s; a second
    later the follower drives on the camera's gap alone, well below the leader's speed."""
    sc = _scenario(LEADER_STOPS_IN_A_LINK_LOSS)
    res = simulate(sc, seed=3)
    v = res.commands[:, 1, 0]
    k0 = round(30.0 / res.dt)
    drops = -np.diff(v[k0:k0 + 20])
    assert drops.max() <= 0.3, drops.round(3)
    assert v[k0 - 1] > 0.9 and v[k0 + 15] < 0.7


def test_a_follower_that_cannot_see_keeps_a_margin_for_what_its_estimate_does_not_know(monkeypatch):
    """With the camera out, the estimated gap is taken ``GAP_SIGMAS`` standard deviations short
    (``sim.gap_std``): the case of ``CORRECTED_WHILE_BLIND`` keeps its gaps; trusting the estimated
    gap as it is (``GAP_SIGMAS = 0``), follower_4 drives to 0.4 m behind follower_3."""
    sc = _scenario(CORRECTED_WHILE_BLIND)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "GAP_SIGMAS", 0.0)
    with pytest.raises(AssertionError, match="follower_4"):
        check_safety(sc, simulate(sc))


@pytest.mark.parametrize("case", [HEADING_ASTRAY, HALF_A_TURN_OFF], ids=["heading-astray", "half-a-turn-off"])
def test_the_camera_bearing_outranks_an_estimated_heading(case):
    """Two cases of the long fuzzing run where a follower's estimated heading goes far off: with the
    bearing taken from the estimate, follower_7 swung round into its predecessor (0.77 m) and
    follower_5 turned round into its follower (0.42 m). The safety layer and the steering take the
    camera's bearing, relative to the true heading, and every gap holds."""
    sc = _scenario(case)
    check_safety(sc, simulate(sc))


@pytest.mark.parametrize(("bearing_deg", "v", "gap", "expected"), [
    (0.0, 1.0, 2.0, 0.5),      # straight at it: (2.0 - 1.5) / 1 s
    (60.0, 1.0, 2.0, 1.0),     # half the speed closes the gap: 0.5 m/s, just allowed
    (60.0, 1.2, 2.0, 1.0),     # 0.6 m/s would close it: cut to 0.5 m/s closing, 1.0 m/s in all
    (0.0, 1.0, 1.0, 0.0),      # inside the safe distance, straight at it: stand
    (90.0, 0.3, 1.0, 0.3),     # inside, but driving square to it: nothing closes, let go
    (135.0, 0.3, 1.0, 0.3),    # inside, driving away
])
def test_the_safety_layer_caps_the_part_of_the_speed_that_closes_the_gap(bearing_deg, v, gap, expected):
    """By hand, safe distance 1.5 m and SAFETY_TIME 1 s: ``v cos(bearing) <= (gap - 1.5) / 1``; one run's
    floats and a batch's rows alike."""
    from lfteach._engine.batch import Batch
    from lfteach._engine.single import Single

    sc = SimpleNamespace(followers=SimpleNamespace(safe_distance=1.5, max_speed=1.5))
    one = SimpleNamespace(ops=Single(), sc=sc, dt=0.1)
    got = sim.safety_layer(one, SimpleNamespace(v_cmd=v, blind=False), v, gap, math.radians(bearing_deg))
    assert got == pytest.approx(expected, abs=1e-12)
    rows = SimpleNamespace(ops=Batch(2), sc=sc, dt=0.1)
    r = SimpleNamespace(v_cmd=np.full(2, v), blind=np.zeros(2, bool))
    got = sim.safety_layer(rows, r, np.full(2, v), np.full(2, gap), np.full(2, math.radians(bearing_deg)))
    np.testing.assert_allclose(got, expected, atol=1e-12)


# ------------------------------------------------------------------ 3. honest filter, same distance keeping
def test_the_default_scenario_is_still_consistent_over_its_whole_run():
    """NEES and NIS verdicts of the default scenario, 100 s and 30 runs, with the safety layer on.

    ``tests/test_consider.py::test_the_full_system_is_honest_only_with_the_cross_covariances_kept``
    checks the first 60 s (the GPS outage, the start of follower_1's link loss); this adds the rest:
    both link losses in full (the camera steering, the held integral) and the 20 s after them,
    and the leader's GPS NIS.
    """
    rep = montecarlo.run(load_scenario(), n_runs=30, seed=5).consistency()
    verdicts = {("nees", r): v for r, v in rep["nees"].items()}
    verdicts |= {(sensor, r): v for sensor in ("gps", "camera") for r, v in rep["nis"][sensor].items()}
    assert set(verdicts) == {("nees", "leader"), ("nees", "follower_1"), ("nees", "follower_2"),
                             ("gps", "leader"), ("camera", "follower_1"), ("camera", "follower_2")}
    for key, v in verdicts.items():
        assert v["passed"], (key, v["reason"])


def test_distance_keeping_outside_faults_stays_at_its_level():
    """``distance_error_rmse_m`` of both followers over five seeds: 0.02-0.04 m, as before issue 15
    (0.020-0.036 m at 96009c1^); a safety layer that brakes when it need not shows here first."""
    sc = load_scenario()
    rmse = np.array([[simulate(sc, seed=s).metrics()["robots"][f]["distance_error_rmse_m"]
                      for f in ("follower_1", "follower_2")] for s in range(5)])
    assert np.all((0.015 <= rmse) & (rmse <= 0.04)), rmse
    assert 0.02 <= rmse.mean() <= 0.035, rmse


# ------------------------------------------------------------------ 4. events and metrics by hand
#: Blind and deaf, twice, on a straight 80 m road at 1 m/s, no random message drops:
#: follower_1's camera goes at 18 s and its link at 20 s (last message 19.9 s); the camera
#: comes back first, at 26 s. follower_2's camera goes at 40 s, its link 42-50 s; the link
#: comes back first.
BLIND_TWICE = {
    "simulation": {"duration": 60.0, "map_size": 100.0},
    "leader": {"path": "straight", "speed": 1.0},
    "sensors": {"comm_drop_probability": 0.0},
    "faults": [{"kind": "camera_loss", "robot": "follower_1", "start": 18.0, "end": 26.0},
               {"kind": "comm_loss", "robot": "follower_1", "start": 20.0, "end": 30.0},
               {"kind": "camera_loss", "robot": "follower_2", "start": 40.0, "end": 55.0},
               {"kind": "comm_loss", "robot": "follower_2", "start": 42.0, "end": 50.0}],
}


def _seconds(event) -> float:
    (value,) = re.findall(r"(\d+(?:\.\d+)?) s", event.detail)
    return float(value)


@pytest.mark.parametrize(("robot", "last_message", "back"),
                         [("follower_1", 19.9, 26.0), ("follower_2", 41.9, 50.0)])
def test_blind_stop_starts_when_the_broadcast_goes_stale_and_ends_when_a_sense_returns(robot, last_message,
                                                                                       back):
    """blind_stop at the first step later than last message + BROADCAST_STALE_AFTER (19.9 + 0.5 s:
    20.5 s); blind_stop_ended when the camera (26 s) or the link (50 s) is back, after 5.5 s / 7.5 s;
    the speed at most the ramp, and 0 within BLIND_STOP_TIME."""
    sc = load_scenario().with_values(BLIND_TWICE)
    res = simulate(sc, seed=3)
    dt = res.dt
    stale = last_message + sim.BROADCAST_STALE_AFTER + dt           # the first step *after* 0.5 s
    (stop,) = res.events_of("blind_stop", robot)
    (ended,) = res.events_of("blind_stop_ended", robot)
    assert stop.t == pytest.approx(stale, abs=1e-9)
    assert ended.t == pytest.approx(back, abs=1e-9)
    assert _seconds(ended) == pytest.approx(back - stale, abs=0.05)
    j = res.robot_index(robot)
    v = res.commands[:, j, 0]
    k0, k1 = (round(x / dt) for x in (stale, back))
    step_down = sc.followers.max_speed / sim.BLIND_STOP_TIME * dt   # 0.075 m/s per step
    for k in range(k0, k1):
        assert v[k] <= max(v[k - 1] - step_down, 0.0) + 1e-12, (res.t[k], v[k - 1], v[k])
    assert v[k0 - 1] > 0.5                                           # it was driving ...
    assert np.all(v[k0 + round(sim.BLIND_STOP_TIME / dt) - 1:k1] == 0.0)   # ... and stands within 2 s
    assert v[k1 + 20] > 0.5                                          # and drives on
    assert not res.events_of("safe_distance_violated")


def test_a_violation_of_the_safe_distance_is_reported_with_its_gap_and_duration():
    """The paper's fallback into the stopped leader: safe_distance_violated on the first step below
    1.5 m, with that gap; restored on the first step above, after as long as the metrics say. Driving
    through the leader at about 1 m/s it is below 1.5 m for about 2 x 1.5 m / (1 m/s) = 3 s."""
    sc = _scenario(LEADER_STOPS_IN_A_LINK_LOSS, "last_velocity")
    res = simulate(sc, seed=3)
    gap = res.following_distance()[:, 1]
    below = gap < sc.followers.safe_distance
    (bad,) = res.events_of("safe_distance_violated", "follower_1")
    (good,) = res.events_of("safe_distance_restored", "follower_1")
    k0, k1 = (round(e.t / res.dt) for e in (bad, good))
    assert below[k0] and not below[k0 - 1] and not below[k1] and np.all(below[k0:k1])
    assert float(re.search(r"(\d+\.\d+) m", bad.detail).group(1)) == pytest.approx(gap[k0], abs=0.005)
    t_below = res.metrics()["robots"]["follower_1"]["time_below_safe_distance_s"]
    assert t_below == pytest.approx((k1 - k0) * res.dt, abs=1e-9)
    assert _seconds(good) == pytest.approx(t_below, abs=0.05)
    assert t_below == pytest.approx(2 * sc.followers.safe_distance / sc.leader.speed, abs=0.5)
    # the camera policy on the same run: nothing to report
    camera = simulate(_scenario(LEADER_STOPS_IN_A_LINK_LOSS), seed=3)
    assert not camera.events_of("safe_distance_violated")
    assert camera.metrics()["robots"]["follower_1"]["time_below_safe_distance_s"] == 0.0


# ------------------------------------------------------------------ 5. lfteach run, 180 s
@pytest.mark.parametrize("link_loss_at_100_s", [False, True], ids=["default", "issue-15-case"])
def test_lfteach_run_for_180_s_keeps_the_convoy_driving_without_a_violation(tmp_path, link_loss_at_100_s):
    """The default scenario for 180 s (and the issue's case: a 12 s link loss on follower_1 from 100 s,
    when the leader used to stop at the end of its one lap): lap after lap, no violation."""
    data = {"simulation": {"duration": 180.0}}
    if link_loss_at_100_s:
        data["faults"] = [*load_scenario().to_dict()["faults"],
                          {"kind": "comm_loss", "robot": "follower_1", "start": 100.0, "end": 112.0}]
    (tmp_path / "long.toml").write_text(to_toml(data))
    out = tmp_path / "out"
    argv = ["run", str(tmp_path / "long.toml"), "--out", str(out), "--no-plots", "--quiet", "--no-progress"]
    assert cli.main(argv) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    res = load_result(out / "result.npz")
    lap = load_scenario().path.length                              # 104.9 m
    driven = np.hypot(*np.diff(res.truth[:, :, :2], axis=0).T).sum(axis=-1)  # per robot, m
    assert np.all(driven > 1.5 * lap), driven                       # 180 s at 1 m/s: over 1.7 laps
    assert np.all(res.commands[-50:, 0, 0] > 0.5)                  # the leader still cruising at the end
    assert metrics["event_counts"]["safe_distance_violated"] == 0
    assert all(metrics["robots"][f]["time_below_safe_distance_s"] == 0.0 for f in res.followers)
    assert metrics["min_separation_m"] > load_scenario().followers.safe_distance


@pytest.mark.parametrize("path", ["straight", "lane_change"])
def test_at_the_end_of_an_open_path_the_leader_stops_for_good(path):
    """Once at its end point (by its estimate), the leader stands for the rest of the run. Its
    estimate wanders on with the GPS noise; before, the leader chased it and crept round its end
    point, turning to face its own convoy (0.06 m/s, 200 s into a 300 s run on the straight path)."""
    sc = load_scenario().with_values({"simulation": {"duration": 150.0}, "leader": {"path": path},
                                      "faults": []})
    res = simulate(sc, seed=1)
    v, w = res.commands[:, 0, 0], res.commands[:, 0, 1]
    arrived = int(np.argmax((v == 0.0) & (res.t > 10.0)))
    assert 0 < arrived < res.n_steps - 200, "the leader never arrived"
    assert np.all(v[arrived:] == 0.0) and np.all(w[arrived:] == 0.0)
    drift = np.hypot(*(res.truth[arrived:, 0, :2] - res.truth[arrived, 0, :2]).T).max()
    assert drift < 1e-9, f"the leader moved {drift:.3f} m after it arrived"


# ------------------------------------------------------------------ 6. robots in each other's way
def _longest_standstill(v, dt) -> float:
    """The longest run of steps (s) with a speed command below 0.05 m/s."""
    longest = run = 0
    for x in v:
        run = run + 1 if x < 0.05 else 0
        longest = max(longest, run)
    return longest * dt


def _without_giving_way(monkeypatch):
    """The system as it was before give_way: every robot watches its predecessor only."""
    monkeypatch.setattr(sim, "give_way", lambda run, r, k, t, pose, v: v)


@pytest.mark.parametrize("case", [LONG_BLIND_STOP, STRETCHED_AT_THE_CROSSING], ids=["long-blind-stop",
                                                                                   "stretched-convoy"])
def test_robots_give_way_where_the_figure_eight_brings_them_together(case, monkeypatch):
    """Both cases collide when a robot watches its predecessor only (follower_3 0.13 m from follower_2
    after the long blind stop; the leader 0.06 m from follower_3 at the crossing). Giving way keeps
    every gap, the leader gives way, no robot waits for another for ever, and after the long blind
    stop the convoy is in line again 70 s later. (The stretched convoy, its leader as fast as it,
    never closes up: it meets its leader at the crossing lap after lap, and gives way each time.)"""
    sc = load_scenario().with_values(case)
    res = simulate(sc, seed=0)
    check_safety(sc, res)
    assert res.events_of("giving_way", "leader")
    # nobody waits for another for ever: after the fault, no robot stands still for 10 s
    after = res.t >= max(f.end for f in sc.faults)
    assert all(_longest_standstill(res.commands[after, j, 0], res.dt) < 10.0 for j in range(res.n_robots))
    if case is LONG_BLIND_STOP:                                              # 70 s later: in line again
        np.testing.assert_allclose(res.following_distance()[-1, 1:], sc.followers.desired_distance, atol=0.3)
    _without_giving_way(monkeypatch)
    with pytest.raises(AssertionError):
        check_safety(sc, simulate(sc, seed=0))


def test_a_robot_gives_way_within_the_distance_its_braking_rule_needs():
    """``giving_way`` starts when the cap ``(d - safe) / SAFETY_TIME`` first falls below the speed:
    at a distance (less the margin for both positions) of at most ``safe + v SAFETY_TIME`` (2.5 m at
    the leader's 1.5 m/s; a robot that comes into the lane from the side, or as this one turns, can
    be nearer already), and for the leader, which comes at its convoy's tail at the crossing from
    afar, not below the safe distance (1 m here); it ends
    with how long it lasted, and the two alternate per robot."""
    sc = load_scenario().with_values(STRETCHED_AT_THE_CROSSING)
    res = simulate(sc, seed=0)
    safe, top = sc.followers.safe_distance, sc.leader.speed * sim.SAFETY_TIME
    met = res.events_of("giving_way", "leader")                     # the leader, driving at the crossing
    assert met and all(safe - 0.005 <= float(re.search(r"(\d+\.\d+) m", e.detail).group(1)) for e in met)
    for robot in res.robots:
        starts, ends = res.events_of("giving_way", robot), res.events_of("giving_way_ended", robot)
        for e in starts:
            d = float(re.search(r"(-?\d+\.\d+) m", e.detail).group(1))
            assert d <= safe + top + 0.005, (robot, e)
        assert len(starts) - len(ends) in (0, 1)
        for s, e in zip(starts, ends, strict=False):
            assert s.t < e.t and _seconds(e) == pytest.approx(e.t - s.t, abs=0.051)


def _camera_sees_predecessor_only(monkeypatch):
    """The camera as it was before ``sim.sense_robots``: it reads the predecessor and no other robot.

    The rules found before the camera saw every robot in view hold what a camera with a
    narrower view (or a shorter range) misses; their cases are shown without the sightings.
    """
    monkeypatch.setattr(sim, "sense_robots", lambda run, r, k: None)


def _nobody_coming(run, r, pose, t):
    """``sim.predecessor_coming`` as it was before: no follower steps out of its predecessor's lane."""
    return run.ops.fill(False, bool), r.yielder


def test_a_follower_that_loses_its_radio_does_not_drive_into_a_robot_standing_in_its_way(monkeypatch):
    """``DEAF_AT_THE_CROSSING`` (found by the long fuzzing run): follower_4 stands at the figure
    eight's crossing as follower_3, its predecessor, comes round at it; follower_3 loses its radio,
    steers after follower_2 by camera, and the camera sees follower_2 only. Before a deaf robot held
    the robots that stood where it last heard them, follower_3 drove to 0.35 m of follower_4 (safe
    1.72 m). Now it waits for the robot it last heard standing in its way, and every gap is kept.
    (follower_4 also steps out of its predecessor's lane now, ``predecessor_coming``, and then
    follower_3 never has to wait: that is left out here, to test the waiting.)"""
    sc = _scenario(DEAF_AT_THE_CROSSING)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "predecessor_coming", _nobody_coming)
    res = simulate(sc)
    check_safety(sc, res)
    deaf = (res.t > 92.3) & (res.t < 115.0)
    assert res.events_of("giving_way", "follower_3")
    assert res.commands[deaf, res.robots.index("follower_3"), 0].min() == 0.0   # it waited

# ------------------------------------------------------------------ giving way to an estimate
def _four_robots():
    """A run of the default scenario with three followers and no faults, set up but not stepped."""
    sc = load_scenario().with_values({"simulation": {"duration": 1.0}, "followers": {"count": 3},
                                      "sensors": {"comm_drop_probability": 0.0}, "faults": []})
    return sim.Run(sc, 0, [()], Single())


def _leader_meets(side: float, yielding_to: int, var: float = 1e-6) -> float:
    """The leader's speed after give_way, at 1.5 m/s with follower_3 broadcast 1.5 m ahead, ``side`` m
    to its left, standing, with a variance ``var`` (m^2) on each axis of its position (the leader's own
    is 1e-6 m^2); ``yielding_to`` is whom the leader gave way to last step (-1: nobody)."""
    run = _four_robots()
    leader = run.robots[0]
    poses = [(0.0, 0.0, 0.0), (-3.0, 0.0, 0.0), (-6.0, 0.0, 0.0), (1.5, side, 1.6)]
    for r, pose in zip(run.robots, poses, strict=True):
        r.message = sim.Message(0.0, pose, pose, 0.0, 0.0, (var, 0.0, var))
        r.v_cmd = 0.0
    leader.est.P = (1e-6, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 1e-6)
    leader.yielding_to = yielding_to
    return sim.give_way(run, leader, 0, 0.0, (0.0, 0.0, 0.0), 1.5)


def test_a_robot_given_way_to_must_clear_a_lane_wider_by_the_yield_clearance():
    """Hysteresis: a robot just outside the lane (the safe distance to the side) is let pass by a robot
    that was not giving way to it, and still braked for by one that was, until it is
    ``YIELD_CLEARANCE`` clear."""
    safe = load_scenario().followers.safe_distance
    just_out = safe + 0.5 * sim.YIELD_CLEARANCE
    assert _leader_meets(just_out, yielding_to=-1) == 1.5
    assert _leader_meets(just_out, yielding_to=3) < 1.5
    assert _leader_meets(safe + 1.1 * sim.YIELD_CLEARANCE, yielding_to=3) == 1.5
    assert _leader_meets(0.5 * safe, yielding_to=-1) < 1.5          # inside the lane: braked for by all


def test_a_robot_whose_position_is_uncertain_is_braked_for_as_far_to_the_side_as_it_may_be():
    """The lane is wider by what both positions may be off (``GAP_SIGMAS`` sigma, as the distance is
    shorter by it): a robot broadcast 1 m outside the lane, with a sigma of 0.7 m on each axis (1 m in
    all), may be in it. ``HELD_WHERE_IT_SEEMED``: a deaf follower held a deaf robot where that one's
    estimate put it, 2.3 m from the truth (sigma 1.1 m), judged the lane by that point alone and
    drove into it (0.15 m)."""
    safe = load_scenario().followers.safe_distance
    assert _leader_meets(safe + 1.0, yielding_to=-1) == 1.5                  # sure of where it is: let pass
    assert _leader_meets(safe + 1.0, yielding_to=-1, var=0.5) < 1.5          # it may be in the lane


def test_a_deaf_robot_allows_for_how_far_off_a_held_robot_may_be(monkeypatch):
    """``HELD_WHERE_IT_SEEMED``: follower_2, deaf, gives way to follower_6, held where its last heard
    broadcast put it, 2.3 m from the truth; it drives on when the held point leaves its lane, and on
    the old rule (the lane judged by that point alone, ``LANE_SIGMAS = 0``) it came to 0.15 m of
    follower_6. With the lane widened by the uncertainty it keeps every gap. (Shown with a camera that
    sees its predecessor only: follower_2's camera sees follower_6 and holds the case on its own.)"""
    sc = _scenario(HELD_WHERE_IT_SEEMED)
    check_safety(sc, simulate(sc))
    _camera_sees_predecessor_only(monkeypatch)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "LANE_SIGMAS", 0.0)
    with pytest.raises(AssertionError, match="two robots"):
        check_safety(sc, simulate(sc))


def test_a_robot_waits_until_a_follower_whose_estimate_is_off_has_stepped_clear():
    """``UNSEEN_WHILE_STEPPING_ASIDE`` (found by the long fuzzing run): follower_6's estimate was 0.5 m
    off after a deaf spell, its filter sure of it; stepping aside for follower_5, it left the lane by
    its broadcast (1.40 m to the side at 46.6 s, safe 1.39 m) and not in truth (1.11 m), and follower_5
    drove on to 1.12 m of it (margin 0.22 m). Two changes hold it now: the lane ``YIELD_CLEARANCE``
    wider for the robot given way to, and the cross-covariances no longer bridged over a long link
    loss (the filters behind follower_2 had claimed 99 % of its error as theirs when it heard again,
    a NEES of 10^5; ``test_consider``)."""
    sc = _scenario(UNSEEN_WHILE_STEPPING_ASIDE)
    check_safety(sc, simulate(sc))


def test_giving_way_allows_for_what_both_positions_may_be_off(monkeypatch):
    """``GIVEN_WAY_TO_AN_ESTIMATE``: the leader gives way to a deaf follower whose broadcast position is
    1.5 m off; taking ``GAP_SIGMAS`` sigma of both positions off the distance, it stops in time.
    Without the margin it creeps on to 0.22 m. (Shown with a camera that sees its predecessor only:
    the deaf follower's camera sees the leader and holds the case on its own.)"""
    sc = _scenario(GIVEN_WAY_TO_AN_ESTIMATE)
    res = simulate(sc)
    check_safety(sc, res)
    assert res.events_of("giving_way", "leader")
    _camera_sees_predecessor_only(monkeypatch)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "GAP_SIGMAS", 0.0)
    with pytest.raises(AssertionError, match="two robots"):
        check_safety(sc, simulate(sc))


def test_a_follower_blind_from_a_bad_start_keeps_three_sigma_of_its_estimated_gap(monkeypatch):
    """``BLIND_FROM_A_BAD_START``: follower_3, blind and without GPS for 63 s from a start 2.0 m off
    (sigma 0.71 m), keeps every gap with three sigma off its estimated gap, and not with two."""
    sc = _scenario(BLIND_FROM_A_BAD_START)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "GAP_SIGMAS", 2.0)
    with pytest.raises(AssertionError, match="follower_3"):
        check_safety(sc, simulate(sc))


def test_a_follower_steps_out_of_the_way_of_a_deaf_predecessor_coming_at_it(monkeypatch):
    """``PASSED_BY_A_DEAF_PREDECESSOR``: follower_2, deaf, drives past follower_3, which stands; the
    camera puts follower_2 in a lane follower_3 stands in, and follower_3 steps aside. Without
    stepping aside, and with the lanes of giving way as narrow as when the case was found
    (``LANE_SIGMAS = 0``: the lanes widened later change the whole run), the gap comes to 1.28 m
    (safe 1.70 m). (And with a camera that sees its predecessor only, as when the case was found.)"""
    sc = _scenario(PASSED_BY_A_DEAF_PREDECESSOR)
    check_safety(sc, simulate(sc))
    _camera_sees_predecessor_only(monkeypatch)
    monkeypatch.setattr(sim, "LANE_SIGMAS", 0.0)
    check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "predecessor_coming", _nobody_coming)
    with pytest.raises(AssertionError, match="follower_3"):
        check_safety(sc, simulate(sc))


def _only_standing_robots_stay_put(r, other):
    """``sim.stays_put`` as it was before: a deaf robot holds only the robots that stood still."""
    return other.v_cmd <= sim.SAME_POINT


def test_a_deaf_robot_holds_its_own_follower_where_it_last_heard_it(monkeypatch):
    """``DEAF_BACK_AT_ITS_FOLLOWER``: follower_4, deaf, steers after follower_3 where the figure eight
    turns back, at follower_5, which it last heard stepping aside and which has stopped since. Holding
    its follower there, follower_4 waits; taking it to have moved on, it passes it at 1.13 m (safe
    2.26 m), quicker than follower_5 can step aside. (Shown with the lanes of giving way as narrow as
    when the case was found, ``LANE_SIGMAS = 0``, and a camera that sees its predecessor only: the
    wider lanes and follower_4's view of follower_5 each hold this case on their own.)"""
    sc = _scenario(DEAF_BACK_AT_ITS_FOLLOWER)
    check_safety(sc, simulate(sc))
    _camera_sees_predecessor_only(monkeypatch)
    monkeypatch.setattr(sim, "LANE_SIGMAS", 0.0)
    res = simulate(sc)
    check_safety(sc, res)
    assert res.events_of("giving_way", "follower_4")
    monkeypatch.setattr(sim, "stays_put", _only_standing_robots_stay_put)
    with pytest.raises(AssertionError, match="follower_5"):
        check_safety(sc, simulate(sc))


def test_a_follower_that_hears_nothing_steps_out_of_the_way_of_a_deaf_predecessor(monkeypatch):
    """``BOTH_DEAF_AT_THE_TURN``: follower_4 and its predecessor follower_3 both lose their radios, and
    follower_3 comes round at the standing follower_4. Two rules keep the gap, each on its own: follower_3
    holds its follower where it last heard it and waits (``stays_put``), and follower_4, its broadcast
    heading stale, steps aside by the camera's own track of follower_3 (``track_predecessor``). Without
    both, follower_4 stands and follower_3 passes it at 1.68 m (safe 2.33 m, margin 0.32 m). (Shown
    with the lanes of giving way as narrow as when the case was found, ``LANE_SIGMAS = 0``, and a
    camera that sees its predecessor only.)"""
    sc = _scenario(BOTH_DEAF_AT_THE_TURN)
    check_safety(sc, simulate(sc))
    _camera_sees_predecessor_only(monkeypatch)
    monkeypatch.setattr(sim, "LANE_SIGMAS", 0.0)
    check_safety(sc, simulate(sc))
    with monkeypatch.context() as only_the_track:
        only_the_track.setattr(sim, "stays_put", _only_standing_robots_stay_put)
        check_safety(sc, simulate(sc))
    monkeypatch.setattr(sim, "TRACK_SIGMAS", math.inf)        # the track never says "moving"
    check_safety(sc, simulate(sc))                              # only the hold
    monkeypatch.setattr(sim, "stays_put", _only_standing_robots_stay_put)
    with pytest.raises(AssertionError, match="follower_4"):
        check_safety(sc, simulate(sc))


# ------------------------------------------------------------------ the camera sees every robot in view
@pytest.mark.parametrize("case, deaf", [(LEADER_UNHEARD_AT_THE_CROSSING, "follower_3"),
                                        (CATCHING_UP_DEAF, "follower_6")],
                         ids=["leader-unheard-at-the-crossing", "catching-up-deaf"])
def test_a_deaf_follower_brakes_for_a_robot_its_camera_sees_in_its_way(case, deaf, monkeypatch):
    """``LEADER_UNHEARD_AT_THE_CROSSING``: follower_3, deaf and 16 m behind its predecessor, drives on
    at 1.46 m/s across the figure eight's centre as the leader comes round; the leader hears it and
    stops. ``CATCHING_UP_DEAF``: the same between follower_6, catching up after a blind start, and
    follower_1. No message tells the deaf follower of the robot stopped in its way; its camera sees
    it (``sim.sense_robots``), and it gives way. With a camera that sees its predecessor only it drives
    into the stopped robot (0.12 m; 0.057 m)."""
    sc = _scenario(case)
    res = simulate(sc)
    check_safety(sc, res)
    assert res.events_of("giving_way", deaf)
    _camera_sees_predecessor_only(monkeypatch)
    with pytest.raises(AssertionError, match="two robots"):
        check_safety(sc, simulate(sc))


def _deaf_follower_meets(reading, *, heading_error=0.0, held=None, camera=True, v=1.2):
    """follower_2's speed after give_way, deaf, at ``v`` m/s, its camera reading follower_3 at
    ``reading`` (range m, bearing rad; None: not in view). Its estimated heading is ``heading_error``
    rad off (the truth faces +x); ``held``: the (x, y) where it last heard follower_3 standing."""
    run = _four_robots()
    r, other = run.robots[2], run.robots[3]
    r.link_off = [True] * run.N                                   # it hears nothing
    for robot in run.robots:                                      # what it would hear: far away
        robot.message = sim.Message(0.0, (50.0, 50.0, 0.0), (50.0, 50.0, 0.0), 0.0, 0.0, (1e-6, 0.0, 1e-6))
    if held is not None:
        r.others[other.index] = (0.0, *held, True, 1e-6)
    r.est.P = (1e-6, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 1e-6)
    z = np.array([math.nan, math.nan]) if reading is None else np.array(reading, dtype=float)
    r.sightings = {0: (False, np.array([math.nan, math.nan])), other.index: (reading is not None, z)}
    if not camera:
        r.sightings = {}
    return sim.give_way(run, r, 1, 10.0, (0.0, 0.0, heading_error), v)


def test_a_deaf_follower_brakes_for_a_robot_seen_in_its_lane_at_the_measured_distance():
    """No message is needed: a robot seen 2.5 m straight ahead caps the speed as the predecessor does,
    at ``(d - GAP_SIGMAS range_std - safe) / SAFETY_TIME``, whatever the estimated heading says (the
    lane is the camera's axis, the true heading); one seen 0.3 m outside the lane (the safe distance
    plus ``LANE_SIGMAS`` reading sigmas to the side) is let pass, and so is one behind."""
    sc = load_scenario()
    safe, sen = sc.followers.safe_distance, sc.sensors
    expected = (2.5 - sim.GAP_SIGMAS * sen.camera_range_std - safe) / sim.SAFETY_TIME
    assert 0.0 < expected < 1.2
    assert _deaf_follower_meets((2.5, 0.0)) == pytest.approx(expected)
    assert _deaf_follower_meets((2.5, 0.0), heading_error=2.0) == pytest.approx(expected)
    d = safe + 1.0                                                  # near enough to brake for
    reach = safe + sim.LANE_SIGMAS * math.hypot(sen.camera_range_std, d * sen.camera_bearing_std)
    assert _deaf_follower_meets((d, math.asin((reach + 0.3) / d))) == 1.2          # to the side
    assert _deaf_follower_meets((d, math.asin((reach - 0.1) / d))) < 1.2           # just inside
    assert _deaf_follower_meets((2.5, math.pi)) == 1.2                              # behind
    assert _deaf_follower_meets(None) == 1.2                                        # out of view


def test_what_the_camera_sees_now_outranks_where_a_robot_was_last_heard():
    """A deaf follower holds a robot it last heard standing 2.5 m ahead; once its camera sees that
    robot elsewhere (4 m off, well to the side) it drives on. Without a sighting (out of view, or the
    camera out) the hold stands."""
    assert _deaf_follower_meets(None, held=(2.5, 0.0)) < 1.2
    assert _deaf_follower_meets(None, held=(2.5, 0.0), camera=False) < 1.2
    assert _deaf_follower_meets((4.0, 1.2), held=(2.5, 0.0)) == 1.2


def test_the_camera_reads_every_other_robot_where_it_truly_is_within_its_view(monkeypatch):
    """``sense_robots``, on the default convoy at its start: follower_2 reads the leader (not its
    predecessor follower_1, nor itself) at the true range and bearing within 4 sigma; a camera
    that looks ahead only (a 90 degree view) does not see the leader behind it, nor does one that is
    out (a camera fault)."""
    sc = load_scenario().with_values({"followers": {"count": 2}, "faults": []})
    run = sim.Run(sc, 0, [()], Single())
    f2 = run.robots[2]
    sim.sense_robots(run, f2, 1)
    assert sorted(f2.sightings) == [0]
    ok, (d, alpha) = f2.sightings[0]
    lx, ly, _ = run.robots[0].truth
    x, y, th = f2.truth
    sen = sc.sensors
    assert ok
    assert abs(d - math.hypot(lx - x, ly - y)) < 4 * sen.camera_range_std
    assert abs(wrap_angle(alpha - (math.atan2(ly - y, lx - x) - th))) < 4 * sen.camera_bearing_std
    ahead_only = {"sensors": {"camera_field_of_view": math.radians(90.0)}, "followers": {"count": 2},
                  "faults": []}
    narrow = sim.Run(load_scenario().with_values(ahead_only), 0, [()], Single())
    f1 = narrow.robots[1]
    sim.sense_robots(narrow, f1, 1)
    assert sorted(f1.sightings) == [2] and not f1.sightings[2][0]       # follower_2 is behind it
    f2.camera_off = [True] * run.N
    sim.sense_robots(run, f2, 1)
    assert not f2.sightings[0][0]


# ------------------------------------------------------------------ the camera's own track
def _tracked(velocity, *, steps=40, turn=0.0, heading_error=0.0, jump=False, seed=1):
    """follower_1 stands at the origin (turning on the spot at ``turn`` rad/s) and hears nothing; its
    predecessor starts 5 m ahead of it and drives at ``velocity`` (x, y, m/s). The follower's estimate
    (and with it its dead-reckoned frame) is ``heading_error`` rad off; with ``jump`` the estimate is
    corrected by 1.1 m half way (a GPS fix, a re-seed). Returns the run, follower_1 and its true pose
    after ``steps`` steps of camera readings with the scenario's noise."""
    sc = load_scenario().with_values({"followers": {"count": 1}, "faults": []})
    run = sim.Run(sc, 0, [()], Single())
    r, sen, dt = run.robots[1], sc.sensors, sc.simulation.dt
    rng = np.random.default_rng(seed)
    r.last = sim.Message(-10.0, (5.0, 0.0, 0.0), (5.0, 0.0, 0.0), 0.0, 0.0, (0.01, 0.0, 0.01))  # stale
    truth, lead = (0.0, 0.0, 0.0), np.array([5.0, 0.0])
    r.odometry = (0.0, 0.0, heading_error)
    wheel = turn * sc.robot.wheel_base / (2.0 * sc.robot.wheel_radius)
    r.est.w = (-wheel, wheel)                                 # what the encoders read: a turn on the spot
    for k in range(steps):
        if jump and k == steps // 2:
            x, y, th = r.est.x
            r.est.x = (x + 1.0, y - 0.5, th)
        truth = Single.drive(truth, 0.0, turn, dt)
        lead = lead + np.asarray(velocity) * dt
        dx, dy = lead - truth[:2]
        r.z_cam = (math.hypot(dx, dy) + sen.camera_range_std * rng.standard_normal(),
                   math.atan2(dy, dx) - truth[2] + sen.camera_bearing_std * rng.standard_normal())
        r.seen = True
        sim.track_predecessor(run, r)
    return run, r, truth


def test_the_camera_track_measures_the_predecessors_velocity_in_the_followers_own_frame():
    """The track's velocity is the predecessor's, within its noise (a reading's noise over
    ``TRACK_TIME``), while the follower turns on the spot (its dead-reckoned frame turns with it) and
    when its estimate is corrected (the frame does not move with a correction)."""
    sen = load_scenario().sensors
    noise = (sen.camera_range_std**2 + (5.0 * sen.camera_bearing_std) ** 2) ** 0.5 / sim.TRACK_TIME
    for velocity, turn, jump in [((-0.8, 0.0), 0.0, False), ((0.3, 0.6), 0.5, False),
                                 ((0.0, -1.2), -0.8, False), ((-0.8, 0.0), 0.0, True)]:
        _, r, _ = _tracked(velocity, turn=turn, jump=jump)
        _, _, vx, vy, n = r.track
        assert n == 40
        assert math.hypot(vx - velocity[0], vy - velocity[1]) < 3.0 * noise, (velocity, turn, vx, vy)


def test_the_camera_track_starts_afresh_after_a_step_without_a_reading():
    run, r, _ = _tracked((-0.8, 0.0))
    assert r.track[4] == 40
    r.seen = False
    sim.track_predecessor(run, r)
    assert r.track[4] == 0 and r.track[2:4] == (0.0, 0.0)


@pytest.mark.parametrize("heading_error", [0.0, 0.4, -2.0])
def test_a_deaf_follower_steps_aside_when_its_camera_track_says_the_predecessor_comes_at_it(heading_error):
    """A predecessor 5 m ahead driving at the follower: coming, and the heading handed to
    ``step_aside`` is its true one turned into the follower's estimated frame, however far off that
    frame is. Driving away, across well to the side, or standing (only noise in the track): not."""
    def coming(velocity):
        run, r, truth = _tracked(velocity, heading_error=heading_error)
        pose = (0.0, 0.0, truth[2] + heading_error)                # the follower's estimate
        mask, (_, _, p_th) = sim.predecessor_coming(run, r, pose, 0.0)
        return mask, wrap_angle(p_th - heading_error)   # back in the true frame

    mask, p_th = coming((-0.8, 0.0))
    assert mask and abs(wrap_angle(p_th - math.pi)) < 0.2
    assert not coming((0.8, 0.0))[0]                                # driving away from it
    assert not coming((0.0, 0.8))[0]                                # across, 5 m to its side
    assert not coming((0.0, 0.0))[0]                                # standing
    mask, p_th = coming((-0.6, 0.2))                               # at it, slantwise: 1.6 m to its side
    assert mask and abs(wrap_angle(p_th - math.atan2(0.2, -0.6))) < 0.2


# ------------------------------------------------------------------ behind the map's edge
def test_followers_that_start_behind_the_map_edge_keep_their_heading_and_their_gaps():
    """``RESEEDS_FIGHT`` (found by the long fuzzing run): eight followers 4.5 m apart start in a line
    behind the circle's start, the last ones up to 16 m past the map's edge, where the GPS clamps
    every fix to x = 0 (Eq. 33). Fused whole, those fixes pulled the filters onto the edge, the camera
    pulled them back, GPS and camera re-seeded by turns every half second, a heading went a radian
    astray and follower_5 backed into follower_6. With the clamped coordinate left out
    (``sensors.gps_fix_to_fuse``) no filter re-seeds at all, every heading stays within 0.3 rad and
    every gap is kept."""
    sc = _scenario(RESEEDS_FIGHT)
    res = simulate(sc)
    check_safety(sc, res)
    assert not [e for e in res.events if e.kind in ("gps_reseeded", "camera_reseeded")]
    err = np.abs(np.angle(np.exp(1j * (res.estimate[..., 2] - res.truth[..., 2]))))
    assert err.max() < 0.3, f"a heading estimate {err.max():.2f} rad off"
