"""Notebook 12 (the full simulation): the playground and the exercise checks."""

import logging

import numpy as np
import pytest

from lfteach import ScenarioError, load_scenario
from lfteach.exercises import full_simulation as ex
from lfteach.lessons.full_simulation import (
    PLAYGROUND_DURATION,
    PLAYGROUND_FAULTS,
    playground_run,
    playground_scenario,
)


class _ListHandler(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture(scope="module")
def run():
    return playground_run(seed=3)


# ------------------------------------------------------------------ playground_scenario


def test_playground_scenario_sets_the_slider_values_and_places_the_faults():
    sc = playground_scenario(0.8, 0.01, 2.0, 0.2, 0.05, 3.0)
    assert sc.sensors.gps_noise_std == 0.8 and sc.sensors.gps_outage_probability == 0.01
    assert (sc.followers.kp, sc.followers.ki, sc.followers.kd) == (2.0, 0.2, 0.05)
    assert sc.leader.lookahead == 3.0
    assert sc.simulation.duration == PLAYGROUND_DURATION == 40.0
    # everything else is the default scenario's
    default = load_scenario()
    assert sc.estimator == default.estimator and sc.robot == default.robot
    assert sc.sensors.gps_outage_timeout == default.sensors.gps_outage_timeout
    got = [(f.kind, f.robot, f.start, f.end) for f in sc.faults]
    assert got == [("gps_outage", "leader", 10.0, 18.0), ("comm_loss", "follower_1", 20.0, 27.2),
                   ("comm_loss", "follower_2", 30.0, 37.2)]
    # each fault outlasts its timeout, so every mechanism shows
    for f in sc.faults:
        timeout = sc.sensors.gps_outage_timeout if f.kind == "gps_outage" else sc.sensors.comm_timeout
        assert f.duration > timeout + 1.0


def test_playground_faults_scale_with_the_duration_and_the_robots():
    sc = playground_scenario(duration=80.0)
    assert [(f.start, f.end) for f in sc.faults] == [(20.0, 36.0), (40.0, 54.4), (60.0, 74.4)]
    assert len(PLAYGROUND_FAULTS) == 3
    one = load_scenario().with_values({"followers": {"count": 1}, "faults": []})
    assert [f.robot for f in playground_scenario(base=one).faults] == ["leader", "follower_1"]


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"gps_noise_std": -0.5}, "gps_noise_std"),
    ({"gps_outage_probability": 2.0}, "gps_outage_probability"),
    ({"kp": -1.0}, "kp"),
    ({"lookahead": 0.0}, "lookahead"),
    ({"duration": 0.0}, "duration"),
])
def test_playground_names_a_bad_value(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}"):
        playground_scenario(**kwargs)
    with pytest.raises(ValueError, match=r"^base"):
        playground_scenario(base="default.toml")
    with pytest.raises(ScenarioError, match="duration"):
        playground_scenario(duration=40.05)


# ------------------------------------------------------------------ playground_run


def test_playground_run_shows_every_mechanism(run):
    res, m = run
    assert res.t[-1] == pytest.approx(40.0) and res.robots == ("leader", "follower_1", "follower_2")
    assert m == res.metrics()
    pers = [e.t for e in res.events_of("gps_outage_persistent", "leader")]
    assert any(10.0 + 1.9 <= t <= 10.0 + 2.0 + 1e-9 for t in pers)      # 2 s after the last fix at 9.9 s
    for robot, start in (("follower_1", 20.0), ("follower_2", 30.0)):
        lost = [e.t for e in res.events_of("comm_lost", robot)]
        assert lost and lost[0] == pytest.approx(start - 0.1 + 5.0)
    assert res.seed == 3


def test_playground_run_is_silent_and_leaves_logging_as_it_was():
    logger = logging.getLogger("lfteach")
    handler = _ListHandler()
    logger.addHandler(handler)
    saved = logger.level
    logger.setLevel(logging.INFO)
    try:
        res = playground_run(duration=20.0, seed=0).result
        assert res.events_of("gps_outage_persistent")           # something worth a warning happened
        assert handler.records == []
        assert logger.level == logging.INFO
    finally:
        logger.removeHandler(handler)
        logger.setLevel(saved)


def test_the_playground_sliders_change_the_run():
    a = playground_run(duration=20.0, seed=1).result
    b = playground_run(gps_noise_std=2.0, duration=20.0, seed=1).result
    gps_a = np.nanstd(a.gps[:, 0] - a.truth[:, 0, :2])
    gps_b = np.nanstd(b.gps[:, 0] - b.truth[:, 0, :2])
    assert gps_b == pytest.approx(4 * gps_a, rel=0.3)


# ------------------------------------------------------------------ exercise 1


def test_exercise_scenario_has_one_short_outage():
    sc = ex.exercise_scenario()
    assert sc.simulation.duration == 30.0 and sc.sensors.gps_outage_probability == 0.0
    assert [(f.kind, f.start, f.end) for f in sc.faults] == [("gps_outage", 10.0, 11.5)]


def test_persistent_outage_check():
    longer = {"faults": [{"kind": "gps_outage", "robot": "leader", "start": 10.0, "end": 14.0}]}
    fb = ex.check_persistent_outage(longer)
    assert fb.ok and "11.9 s" in fb.message and "14.0 s" in fb.message
    fb = ex.check_persistent_outage({"sensors": {"gps_outage_timeout": 1.0}})
    assert fb.ok and "10.9 s" in fb.message
    endless = {"faults": [{"kind": "gps_outage", "robot": "leader", "start": 10.0, "end": 40.0}]}
    fb = ex.check_persistent_outage(endless)
    assert fb.ok and "to the end of the run" in fb.message
    assert ex.check_persistent_outage(None).status == "not attempted"
    cases = {
        "{}": ({}, "lasts 1.5 s but gps_outage_timeout is 2 s"),
        "no faults": ({"faults": []}, "no GPS outage at all"),
        "typo": ({"sensors": {"gps_outage_timeot": 1.0}}, "did you mean 'gps_outage_timeout'"),
        "list": ([1, 2], "must be a dict"),
        "too short": ({"simulation": {"duration": 5.0}}, "before the outage starts"),
    }
    for what, (changes, words) in cases.items():
        fb = ex.check_persistent_outage(changes)
        assert fb.status == "incorrect" and words in fb.message, (what, fb)


# ------------------------------------------------------------------ exercise 2


def test_rmse_check(run):
    res = run.result

    def by_hand(result, robot):
        i = list(result.robots).index(robot)
        d = result.truth[:, i, :2] - result.estimate[:, i, :2]
        return float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2)))

    assert ex.check_rmse(by_hand, res).ok
    for name in res.robots:
        assert ex.rmse_position(res, name) == pytest.approx(by_hand(res, name), rel=1e-12)

    def not_yet(result, robot):
        raise NotImplementedError

    assert ex.check_rmse(not_yet, res).status == "not attempted"

    def err(result, robot, field="estimate", k=2):
        i = list(result.robots).index(robot)
        return result.truth[:, i, :k] - getattr(result, field)[:, i, :k]

    mistakes = {
        (lambda r, n: float(np.mean(np.sum(err(r, n) ** 2, axis=1)))): "square root",
        (lambda r, n: float(np.mean(np.linalg.norm(err(r, n), axis=1)))): "mean error distance",
        (lambda r, n: float(np.sqrt(np.mean(err(r, n) ** 2)))): "separately",
        (lambda r, n: float(np.sqrt(np.mean(np.sum(err(r, n, "filtered") ** 2, axis=1))))): "result.filtered",
        (lambda r, n: float(np.sqrt(np.mean(np.sum(err(r, n, k=3) ** 2, axis=1))))): "heading",
    }
    for fn, words in mistakes.items():
        fb = ex.check_rmse(fn, res)
        assert fb.status == "incorrect" and words in fb.message, fb
    with pytest.raises(ValueError, match=r"^result"):
        ex.check_rmse(by_hand, "run.npz")


# ------------------------------------------------------------------ exercise 3


def test_comm_lost_time_check(run):
    res = run.result
    assert ex.check_comm_lost_time(24.9, res).ok                    # messages stopped at 20 s, 5 s timeout
    assert ex.check_comm_lost_time(None, res).status == "not attempted"
    wrong = {20.0: "scripted link loss started", 27.2: "came back", 34.9: "follower_2's comm_lost",
             25.5: "events_of('comm_lost'", "soon": "expected a time"}
    for value, words in wrong.items():
        fb = ex.check_comm_lost_time(value, res)
        assert fb.status == "incorrect" and words in fb.message, (value, fb)
    assert ex.check_comm_lost_time(34.9, res, robot="follower_2").ok
    with pytest.raises(ValueError, match="never lost"):
        ex.check_comm_lost_time(1.0, res, robot="leader")
