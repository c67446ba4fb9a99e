"""Notebook 12 (the full simulation): the playground and the exercise checks."""

import logging

import matplotlib

matplotlib.use("Agg")    # headless, before pyplot is imported

import matplotlib.pyplot as plt
import numpy as np
import pytest
from figure_labels import unlabelled_axes

from lfteach import ScenarioError, load_scenario
from lfteach.exercises import full_simulation as ex
from lfteach.lessons.full_simulation import (
    CONTROLLER_INPUTS,
    PLAYGROUND_DURATION,
    PLAYGROUND_FAULTS,
    controller_input_runs,
    draw_commands,
    draw_playground,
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


# ------------------------------------------------------------------ the notebook's figures


def test_draw_playground_labels_every_axis_and_its_title_says_what_it_measures(run):
    fig = plt.figure(figsize=(10, 4.8), layout="constrained")
    draw_playground(run, fig)
    assert unlabelled_axes(fig) == []
    assert all("[" in ax.get_xlabel() and "[" in ax.get_ylabel() for ax in fig.axes)   # units
    res, m = run
    every = np.nanmax(np.abs(res.distance_error()[:, 1:]))
    normal = max(m["robots"][f]["distance_error_max_m"] for f in res.followers)
    (dist,) = [ax for ax in fig.axes if ax.get_ylabel() == "following distance [m]"]
    # both numbers, each named: the largest over every step is what the curve shows
    assert f"≤ {every:.2f} m" in dist.get_title() and f"normal driving ≤ {normal:.2f} m" in dist.get_title()
    assert every > 0.5 > normal
    plotted = max(np.max(np.abs(line.get_ydata() - res.desired_distance)) for line in dist.get_lines()
                  if len(line.get_ydata()) == res.n_steps)
    assert plotted == pytest.approx(every)
    plt.close(fig)


@pytest.fixture(scope="module")
def input_runs():
    return controller_input_runs(load_scenario().with_values({"simulation": {"duration": 60.0}}), seed=2)


def test_controller_input_runs_differ_only_in_what_the_controllers_see(input_runs):
    assert tuple(input_runs) == CONTROLLER_INPUTS == ("filtered", "raw")
    filt, raw = input_runs["filtered"], input_runs["raw"]
    assert filt.scenario["estimator"]["controller_input"] == "filtered"
    assert raw.scenario["estimator"]["controller_input"] == "raw"
    same = {k: v for k, v in filt.scenario.items() if k != "estimator"}
    assert same == {k: v for k, v in raw.scenario.items() if k != "estimator"} and filt.seed == raw.seed == 2
    np.testing.assert_array_equal(filt.t, raw.t)
    assert not np.array_equal(filt.commands, raw.commands)
    # what notebook 12 measures: the raw estimate makes the leader's steering at least twice as jerky
    rate = {ci: np.sqrt(np.mean(np.square(np.diff(r.commands[:, 0, 1]) / r.dt)))
            for ci, r in input_runs.items()}
    assert rate["raw"] > 2 * rate["filtered"]
    with pytest.raises(ValueError, match=r"^scenario must be"):
        controller_input_runs("default.toml")
    with pytest.raises(ValueError, match=r"^seed"):
        controller_input_runs(seed=-1)


@pytest.mark.parametrize(("command", "unit"), [("omega", "[rad/s]"), ("v", "[m/s]")])
def test_draw_commands_draws_both_runs_in_the_window_with_units(input_runs, command, unit):
    fig, ax = plt.subplots()
    assert draw_commands(ax, input_runs, "leader", window=(47.0, 55.0), command=command) is ax
    assert unlabelled_axes(fig) == [] and unit in ax.get_ylabel() and ax.get_xlabel() == "t [s]"
    raw_line, filt_line = sorted(ax.get_lines(), key=lambda ln: "raw" not in ln.get_label())
    inside = (input_runs["raw"].t >= 47.0 - 1e-9) & (input_runs["raw"].t <= 55.0 + 1e-9)
    j = 1 if command == "omega" else 0
    np.testing.assert_array_equal(raw_line.get_ydata(), input_runs["raw"].commands[inside, 0, j])
    np.testing.assert_array_equal(filt_line.get_ydata(), input_runs["filtered"].commands[inside, 0, j])
    assert ax.get_xlim() == (47.0, 55.0)
    plt.close(fig)


def test_draw_commands_names_a_bad_argument(input_runs):
    fig, ax = plt.subplots()
    with pytest.raises(ValueError, match=r"^runs must have the keys"):
        draw_commands(ax, {"filtered": input_runs["filtered"]})
    with pytest.raises(ValueError, match=r"^command must be"):
        draw_commands(ax, input_runs, command="w")
    with pytest.raises(ValueError, match=r"^window must"):
        draw_commands(ax, input_runs, window=(55.0, 47.0))
    plt.close(fig)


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
