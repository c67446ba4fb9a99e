"""Scenario files: defaults, layering, every error a learner can make, round trips."""

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lfteach import paths
from lfteach.kinematics import DifferentialDrive
from lfteach.scenario import (
    Fault,
    Scenario,
    ScenarioError,
    default_scenario_text,
    load_scenario,
    scenario_from_dict,
    scenario_to_toml,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "data" / "scenarios").glob("*.toml"))

# The schema of the task's contract, written out by hand: names and default values.
CONTRACT = {
    "simulation": {"dt": 0.1, "duration": 100.0, "seed": 0, "map_size": 50.0},
    "robot": {"wheel_radius": 0.05, "wheel_base": 0.30, "max_wheel_speed": 30.0},
    "leader": {"path": "figure_eight", "speed": 1.0, "lookahead": 2.0, "laps": "until_end"},
    "followers": {"count": 2, "desired_distance": 3.0, "kp": 1.0, "ki": 0.1, "kd": 0.0,
                  "max_speed": 1.5, "heading_gain": 2.0, "gps": False, "safe_distance": "auto",
                  "link_loss_policy": "camera"},
    "sensors": {"gps_noise_std": 0.5, "encoder_noise_std": 0.05, "camera_range_std": 0.05,
                "camera_bearing_std": 0.0174533, "camera_min_range": 0.2, "camera_max_range": 30.0,
                "camera_field_of_view": 6.2831853, "gps_outage_probability": 0.005,
                "gps_outage_mean_duration": 1.0, "gps_outage_timeout": 2.0, "comm_timeout": 5.0,
                "comm_drop_probability": 0.02},
    "estimator": {"encoder_design": "input", "controller_input": "filtered", "cross_covariance": "tracked",
                  "lowpass_alpha": 0.3, "initial_position_std": 0.5, "initial_heading_std": 0.05,
                  "process_position_std": 0.001, "process_heading_std": 0.0005,
                  "process_speed_std": 0.05, "process_yaw_rate_std": 0.05,
                  "gate_probability": 0.9999, "reseed_after_rejections": 5},
    "faults": [
        {"kind": "gps_outage", "robot": "leader", "start": 30.0, "end": 50.0},
        {"kind": "comm_loss", "robot": "follower_1", "start": 55.0, "end": 63.0},
        {"kind": "comm_loss", "robot": "follower_2", "start": 70.0, "end": 78.0},
    ],
}


def write(tmp_path, text, name="my_scenario.toml"):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def load_error(tmp_path, text, name="my_scenario.toml") -> str:
    f = write(tmp_path, text, name)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message, f"not one line: {message!r}"
    assert message.startswith(f"{f}: "), f"does not start with the file name: {message!r}"
    return message


# ------------------------------------------------------------------------------- defaults


def test_defaults_are_the_paper_values():
    s = load_scenario()
    assert s.sensors.gps_noise_std == 0.5            # Eq. (32)
    assert s.sensors.encoder_noise_std == 0.05       # Eqs. (27)-(28)
    assert s.sensors.gps_outage_probability == 0.005  # Eq. (30)
    assert s.sensors.comm_timeout == 5.0             # Sec. VIII
    assert s.source == "<default>"


def test_defaults_match_the_contract_names_and_values():
    assert load_scenario().to_dict() == CONTRACT
    assert tomllib.loads(default_scenario_text()) == CONTRACT


def test_default_values_have_the_right_types():
    d = load_scenario().to_dict()
    assert isinstance(d["simulation"]["seed"], int) and isinstance(d["followers"]["count"], int)
    assert isinstance(d["followers"]["gps"], bool)
    assert isinstance(d["robot"]["wheel_base"], float)


def test_default_objects():
    s = load_scenario()
    assert isinstance(s.robot, DifferentialDrive)
    assert math.isclose(s.robot.max_speed, 0.05 * 30.0)
    assert s.simulation.n_steps == 1000
    assert s.robot_names == ("leader", "follower_1", "follower_2")
    assert s.path.name == "figure_eight"
    np.testing.assert_allclose(s.path.points, paths.figure_eight(50.0).points)
    assert s.path.inside_map(50.0)


def test_every_key_of_default_toml_has_a_unit_comment():
    units = {"s", "m", "m/s", "rad", "rad/s", "1/s", "1/s^2", "-"}
    keys = 0
    for line in default_scenario_text().splitlines():
        m = re.match(r"^\s*([A-Za-z_]\w*)\s*=\s*(.*)$", line)
        if not m:
            continue
        keys += 1
        _, _, comment = m.group(2).partition("#")
        assert comment.strip(), f"no comment: {line!r}"
        first = comment.split(",")[0].strip()
        allowed_values = re.fullmatch(r'"\w+"( \| ("\w+"|\.\.\.|[\w ]+))+', first)
        assert first in units or allowed_values, f"comment does not start with a unit: {line!r}"
        assert len(comment.split(",", 1)) == 2 and comment.split(",", 1)[1].strip(), (
            f"no meaning after the unit: {line!r}")
    n_keys = sum(len(v) for k, v in CONTRACT.items() if k != "faults") + 4 * len(CONTRACT["faults"])
    assert keys == n_keys


def test_default_faults_exercise_every_mechanism():
    s = load_scenario()
    (gps,) = s.faults_for("leader", "gps_outage")
    assert gps.duration > s.sensors.gps_outage_timeout      # turns persistent
    for robot in s.robot_names[1:]:
        losses = s.faults_for(robot, "comm_loss")
        assert losses, f"no link loss on {robot}"
        assert max(f.duration for f in losses) > s.sensors.comm_timeout
    assert s.sensors.gps_outage_probability > 0.0            # random outages too
    for f in s.faults:
        assert f.end <= s.simulation.duration


# ------------------------------------------------------------------------------- layering


def test_a_partial_file_changes_only_its_keys(tmp_path):
    f = write(tmp_path, "[leader]\nspeed = 0.5\n\n[sensors]\ngps_noise_std = 1\n")
    s = load_scenario(f)
    expected = {**CONTRACT, "leader": {**CONTRACT["leader"], "speed": 0.5},
                "sensors": {**CONTRACT["sensors"], "gps_noise_std": 1.0}}
    assert s.to_dict() == expected
    assert isinstance(s.sensors.gps_noise_std, float)       # TOML integer 1 becomes 1.0
    assert s.source == str(f)


def test_a_faults_list_replaces_the_default_list(tmp_path):
    f = write(tmp_path, '[[faults]]\nkind = "camera_loss"\nrobot = "follower_2"\nstart = 5\nend = 6.5\n')
    assert load_scenario(f).faults == (Fault("camera_loss", "follower_2", 5.0, 6.5),)
    assert load_scenario(write(tmp_path, "faults = []\n")).faults == ()
    assert len(load_scenario(write(tmp_path, "[leader]\nspeed = 0.5\n")).faults) == 3


def test_an_empty_file_is_the_default(tmp_path):
    assert load_scenario(write(tmp_path, "# nothing\n")).to_dict() == CONTRACT


def test_a_relative_csv_path_is_found_next_to_the_file(tmp_path, monkeypatch):
    (tmp_path / "scen").mkdir()
    (tmp_path / "scen" / "corner.csv").write_text("x,y\n5,5\n20,5\n20,20\n")
    f = write(tmp_path / "scen", 'faults = []\n[leader]\npath = "corner.csv"\n')
    monkeypatch.chdir(tmp_path)                      # not the file's folder
    s = load_scenario(f)
    assert s.leader.path == "corner.csv"             # kept as written
    np.testing.assert_array_equal(s.path.points, [[5, 5], [20, 5], [20, 20]])
    assert math.isclose(s.path.length, 30.0)
    with pytest.raises(ScenarioError, match=r"corner\.csv"):   # a dict resolves against the cwd
        scenario_from_dict({"leader": {"path": "corner.csv"}, "faults": []})
    s = scenario_from_dict({"leader": {"path": "corner.csv"}}, base_dir=tmp_path / "scen")
    assert s.path.length == 30.0


def test_the_lane_change_example_reads_the_shipped_csv():
    s = load_scenario(ROOT / "data" / "scenarios" / "lane_change.toml")
    reference = paths.load_path_csv(ROOT / "data" / "paths" / "lane_change.csv")
    np.testing.assert_array_equal(s.path.points, reference.points)


@pytest.mark.parametrize("file", EXAMPLES, ids=lambda p: p.name)
def test_every_example_scenario_loads_and_says_what_it_teaches(file):
    s = load_scenario(file)
    assert s.source == str(file)
    assert file.read_text().startswith("# "), "no header comment"
    assert "Teaches:" in file.read_text()
    data = tomllib.loads(file.read_text())
    assert set(data) <= set(CONTRACT), "an example should give only sections it changes"
    assert data != {}, "an example that changes nothing teaches nothing"


def test_the_examples_readme_lists_every_example():
    readme = (ROOT / "data" / "scenarios" / "README.md").read_text()
    listed = set(re.findall(r"`([\w.]+\.toml)`", readme)) - {"default.toml"}
    assert listed == {f.name for f in EXAMPLES}
    assert len(EXAMPLES) >= 5


def test_five_robots_example_names_its_robots():
    s = load_scenario(ROOT / "data" / "scenarios" / "five_robots.toml")
    assert s.robot_names == ("leader", "follower_1", "follower_2", "follower_3", "follower_4")


# --------------------------------------------------------------------------- file errors


def test_missing_file(tmp_path):
    f = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match=r"nope\.toml: .*does not exist"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="not a file"):
        load_scenario(tmp_path)


def test_unreadable_file(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(b"# caf\xe9\n")
    with pytest.raises(ScenarioError, match=r"latin1\.toml: cannot be read as UTF-8"):
        load_scenario(f)


def test_invalid_toml_gives_the_line(tmp_path):
    message = load_error(tmp_path, "[leader]\nspeed = 1.0\nlookahead 2.0\n")
    assert "invalid TOML" in message and "line 3" in message


# --------------------------------------------------------------------------- name errors


def test_unknown_section_is_named_with_a_suggestion(tmp_path):
    message = load_error(tmp_path, "[sensor]\ngps_noise_std = 0.5\n")
    assert "[sensor]" in message and "unknown section" in message
    assert "did you mean [sensors]" in message and "[estimator]" in message


def test_a_key_outside_any_section_says_where_it_belongs(tmp_path):
    message = load_error(tmp_path, "dt = 0.05\n")
    assert "dt" in message and "[simulation]" in message


def test_unknown_key_is_named_with_the_known_keys_and_a_suggestion(tmp_path):
    message = load_error(tmp_path, "[sensors]\ngps_noise_sd = 0.5\n")
    assert "[sensors] gps_noise_sd: unknown key" in message
    assert "did you mean 'gps_noise_std'" in message
    assert "comm_drop_probability" in message        # the known keys are listed


def test_unknown_key_in_a_fault_entry(tmp_path):
    text = ('[[faults]]\nkind = "gps_outage"\nrobot = "leader"\nstart = 1.0\nend = 2.0\n'
            '[[faults]]\nkind = "gps_outage"\nrobot = "leader"\nstart = 1.0\nstop = 2.0\n')
    message = load_error(tmp_path, text)
    assert "[[faults]] entry 2" in message and "stop: unknown key" in message
    assert "kind, robot, start, end" in message


def test_missing_key_in_a_fault_entry(tmp_path):
    message = load_error(tmp_path, '[[faults]]\nkind = "gps_outage"\nrobot = "leader"\nstart = 1.0\n')
    assert "[[faults]] entry 1: end: missing key" in message


# --------------------------------------------------------------------------- type errors


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('[simulation]\ndt = "0.1"\n', "[simulation] dt must be a number, got str '0.1'"),
        ("[sensors]\ngps_noise_std = true\n", "[sensors] gps_noise_std must be a number, got bool True"),
        ("[followers]\ncount = 1.5\n", "[followers] count must be an integer"),
        ("[followers]\ncount = true\n", "[followers] count must be an integer"),
        ("[simulation]\nseed = 1.0\n", "[simulation] seed must be an integer"),
        ("[followers]\ngps = 1\n", "[followers] gps must be true or false"),
        ("[leader]\npath = 3\n", "[leader] path must be a string"),
        ('[estimator]\nencoder_design = ["input"]\n', "[estimator] encoder_design must be a string"),
        ("leader = 3\n", "[leader] must be a table"),
        ("faults = 3\n", "faults must be an array of tables"),
        ("faults = [1, 2]\n", "faults must be an array of tables"),
        ('[faults]\nkind = "gps_outage"\n', "write [[faults]]"),
        ("[sensors]\ncomm_timeout = 1979-05-27\n", "[sensors] comm_timeout must be a number"),
        ('[[faults]]\nkind = "gps_outage"\nrobot = 0\nstart = 1.0\nend = 2.0\n',
         "[[faults]] entry 1: robot must be a string"),
        ('[[faults]]\nkind = "gps_outage"\nrobot = "leader"\nstart = "1"\nend = 2.0\n',
         "[[faults]] entry 1: start must be a number"),
    ],
)
def test_wrong_types(tmp_path, text, expected):
    assert expected in load_error(tmp_path, text)


# ------------------------------------------------------------------------- range errors

POSITIVE = [
    ("simulation", "dt"), ("simulation", "duration"), ("simulation", "map_size"),
    ("robot", "wheel_radius"), ("robot", "wheel_base"), ("robot", "max_wheel_speed"),
    ("leader", "speed"), ("leader", "lookahead"),
    ("followers", "desired_distance"), ("followers", "max_speed"), ("followers", "heading_gain"),
    *[("sensors", k) for k in CONTRACT["sensors"] if k.endswith(("_std", "_timeout", "_duration"))],
    *[("estimator", k) for k in CONTRACT["estimator"] if k.endswith("_std")],
]


@pytest.mark.parametrize(("section", "key"), POSITIVE)
@pytest.mark.parametrize("bad", ["0.0", "-1.0", "nan", "inf"])
def test_values_that_must_be_positive_and_finite(tmp_path, section, key, bad):
    message = load_error(tmp_path, f"[{section}]\n{key} = {bad}\n")
    assert f"[{section}] {key} must be" in message


def test_the_positive_list_covers_every_std_and_timeout():
    keys = {k for _, k in POSITIVE}
    assert {"comm_timeout", "gps_outage_timeout", "gps_outage_mean_duration", "camera_bearing_std",
            "process_yaw_rate_std", "initial_heading_std"} <= keys


@pytest.mark.parametrize("key", ["kp", "ki", "kd"])
def test_gains_may_be_zero_but_not_negative(tmp_path, key):
    assert getattr(load_scenario(write(tmp_path, f"[followers]\n{key} = 0\n")).followers, key) == 0.0
    assert f"[followers] {key} must be >= 0" in load_error(tmp_path, f"[followers]\n{key} = -0.1\n")


@pytest.mark.parametrize(
    ("section", "key", "good", "bad"),
    [
        ("sensors", "gps_outage_probability", ["0", "1"], ["-0.01", "1.01", "nan"]),
        ("sensors", "comm_drop_probability", ["0", "1"], ["-0.01", "1.5"]),
        ("estimator", "lowpass_alpha", ["1.0", "0.01"], ["0", "-0.3", "1.0001"]),
        ("estimator", "gate_probability", ["1.0", "0.5"], ["0", "1.1"]),
        ("followers", "count", ["0", "10"], ["-1", "11"]),
        ("simulation", "seed", ["0", "123456789012"], ["-1"]),
        ("estimator", "reseed_after_rejections", ["1"], ["0", "-2"]),
        ("sensors", "camera_field_of_view", [f"{2 * math.pi!r}", "0.5"], ["0", "6.2832", "7"]),
    ],
)
def test_interval_bounds(tmp_path, section, key, good, bad):
    for value in good:
        text = f"faults = []\n[{section}]\n{key} = {value}\n"
        s = load_scenario(write(tmp_path, text))
        assert getattr(getattr(s, section), key) == tomllib.loads(text)[section][key]
    for value in bad:
        assert f"[{section}] {key} must" in load_error(tmp_path, f"[{section}]\n{key} = {value}\n")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('[estimator]\nencoder_design = "inputs"\n',
         "[estimator] encoder_design must be one of 'input', 'measurement'; got 'inputs'"),
        ('[estimator]\ncontroller_input = "smooth"\n',
         "[estimator] controller_input must be one of 'filtered', 'raw'"),
        ('[[faults]]\nkind = "gps_loss"\nrobot = "leader"\nstart = 1.0\nend = 2.0\n',
         "[[faults]] entry 1: kind must be one of 'gps_outage', 'comm_loss', 'camera_loss'"),
    ],
)
def test_enum_values_list_the_allowed_ones(tmp_path, text, expected):
    assert expected in load_error(tmp_path, text)


def test_duration_must_be_a_whole_number_of_steps(tmp_path):
    message = load_error(tmp_path, "[simulation]\ndt = 0.1\nduration = 10.05\n")
    assert "[simulation] duration must be a whole number of steps" in message
    assert "dt must be" not in message
    s = load_scenario(write(tmp_path, "faults = []\n[simulation]\ndt = 0.02\nduration = 0.3\n"))
    assert s.simulation.n_steps == 15                # 0.3 / 0.02 is 14.999999999999998 in floats
    assert "duration must be" in load_error(tmp_path, "[simulation]\ndt = 0.1\nduration = 0.04\n")


def test_a_run_too_long_to_hold_is_refused(tmp_path):
    message = load_error(tmp_path, "[simulation]\ndt = 0.001\nduration = 100000.0\n")
    assert "[simulation] duration must be at most" in message


def test_camera_ranges_must_be_ordered(tmp_path):
    message = load_error(tmp_path, "[sensors]\ncamera_min_range = 30.0\n")
    assert "[sensors] camera_min_range must be < camera_max_range" in message


def test_the_leader_speed_must_be_reachable(tmp_path):
    top = 0.05 * 30.0
    assert load_scenario(write(tmp_path, f"[leader]\nspeed = {top}\n")).leader.speed == top
    message = load_error(tmp_path, "[leader]\nspeed = 1.6\n")
    assert "[leader] speed must be <=" in message and "1.5 m/s" in message
    # a faster wheel makes the same speed reachable
    s = load_scenario(write(tmp_path, "[leader]\nspeed = 1.6\n[robot]\nmax_wheel_speed = 40.0\n"))
    assert s.leader.speed == 1.6


def test_the_desired_distance_must_be_measurable_by_the_camera(tmp_path):
    message = load_error(tmp_path, "[followers]\ndesired_distance = 0.2\n")
    assert "[followers] desired_distance must lie between [sensors] camera_min_range" in message
    message = load_error(tmp_path, "[sensors]\ncamera_max_range = 2.5\n")
    assert "desired_distance" in message and "camera_max_range (2.5 m)" in message


# ------------------------------------------------------------------------- fault errors


def fault(kind="gps_outage", robot="leader", start=1.0, end=2.0):
    return f'[[faults]]\nkind = "{kind}"\nrobot = "{robot}"\nstart = {start}\nend = {end}\n'


def test_a_fault_on_a_robot_that_does_not_exist(tmp_path):
    message = load_error(tmp_path, fault("comm_loss", "follower_3"))
    assert "[[faults]] entry 1: robot 'follower_3' does not exist" in message
    assert "leader, follower_1, follower_2" in message
    assert "'follower_0'" in load_error(tmp_path, fault("comm_loss", "follower_0"))
    assert "must be 'leader' or 'follower_<k>'" in load_error(tmp_path, fault("comm_loss", "Leader"))


def test_fewer_followers_than_the_default_faults_need_says_how_to_fix_it(tmp_path):
    message = load_error(tmp_path, "[followers]\ncount = 1\n")
    assert "robot 'follower_2' does not exist" in message and "faults = []" in message
    assert load_scenario(write(tmp_path, "faults = []\n[followers]\ncount = 1\n")).robot_names == (
        "leader", "follower_1")


@pytest.mark.parametrize(
    ("start", "end", "expected"),
    [(-1.0, 2.0, "start must be >= 0"), (3.0, 3.0, "end must be > start"), (3.0, 1.0, "end must be > start"),
     (1.0, "inf", "end must be finite"), ("nan", 2.0, "start must be finite")],
)
def test_fault_windows(tmp_path, start, end, expected):
    message = load_error(tmp_path, fault(start=start, end=end))
    assert f"[[faults]] entry 1: {expected}" in message


@pytest.mark.parametrize("kind", ["comm_loss", "camera_loss"])
def test_the_leader_has_no_link_or_camera_to_lose(tmp_path, kind):
    message = load_error(tmp_path, fault(kind, "leader"))
    assert f"[[faults]] entry 1: kind '{kind}' cannot be on the leader" in message


def test_a_follower_gps_outage_needs_follower_gps(tmp_path):
    message = load_error(tmp_path, fault("gps_outage", "follower_1"))
    assert "[[faults]] entry 1" in message and "gps = true" in message
    s = load_scenario(write(tmp_path, "[followers]\ngps = true\n" + fault("gps_outage", "follower_1")))
    assert s.faults_for("follower_1", "gps_outage") == (Fault("gps_outage", "follower_1", 1.0, 2.0),)


def test_faults_may_lie_after_the_end_of_the_run(tmp_path):
    # shortening a run must not force the learner to edit the fault list
    s = load_scenario(write(tmp_path, "[simulation]\nduration = 30.0\n"))
    assert s.simulation.duration == 30.0 and len(s.faults) == 3


# -------------------------------------------------------------------------- path errors


def test_unknown_path_name_names_the_key_and_the_file_looked_for(tmp_path):
    message = load_error(tmp_path, '[leader]\npath = "figure8"\n')
    assert "[leader] path 'figure8'" in message and "figure_eight, circle" in message
    assert str(tmp_path / "figure8") in message and "did you mean 'figure_eight'" in message


def test_a_csv_that_fails_to_load_wraps_the_loaders_message(tmp_path):
    (tmp_path / "bad.csv").write_text("x,z\n1,2\n3,4\n")
    message = load_error(tmp_path, '[leader]\npath = "bad.csv"\n')
    assert "[leader] path 'bad.csv' cannot be loaded" in message
    assert "line 1: the header must be 'x,y'" in message


def test_a_csv_path_outside_the_map(tmp_path):
    (tmp_path / "far.csv").write_text("x,y\n5,5\n60,5\n")
    message = load_error(tmp_path, '[leader]\npath = "far.csv"\n')
    assert "[leader] path 'far.csv'" in message and "outside the map [0, 50] m" in message
    text = 'faults = []\n[simulation]\nmap_size = 70.0\n[leader]\npath = "far.csv"\n'
    s = load_scenario(write(tmp_path, text))
    assert s.path.length == 55.0


def test_a_scenario_built_by_hand_checks_its_path_against_the_map():
    s = load_scenario()
    with pytest.raises(ScenarioError, match=r"\[leader\] path .* leaves the map \[0, 50\] m"):
        dataclasses.replace(s, path=paths.straight(100.0))


def test_builtin_paths_scale_with_the_map():
    s = scenario_from_dict({"simulation": {"map_size": 100.0}, "leader": {"path": "circle"}})
    np.testing.assert_allclose(s.path.points, paths.circle(100.0).points)


# ------------------------------------------------------------------- with_values, dicts


def test_with_values_changes_a_copy():
    s = load_scenario()
    t = s.with_values({"leader": {"speed": 1.25}, "followers": {"count": 3}})
    assert t.leader.speed == 1.25 and t.leader.lookahead == 2.0 and len(t.robot_names) == 4
    assert s.leader.speed == 1.0 and s.followers.count == 2
    assert t.to_dict()["faults"] == CONTRACT["faults"]
    assert t.with_values({"faults": []}).faults == ()
    assert t.source == "<default> (modified)" == t.with_values({}).source


def test_with_values_is_validated_like_a_file():
    s = load_scenario()
    cases = [({"leader": {"speed": "fast"}}, "[leader] speed must be a number"),
             ({"leader": {"sped": 1.0}}, "[leader] sped: unknown key; did you mean 'speed'"),
             ({"lead": {}}, "[lead]: unknown section; did you mean [leader]"),
             ({"leader": 1.0}, "[leader] must be a table"),
             ({"faults": [{"kind": "comm_loss", "robot": "leader", "start": 0.0, "end": 1.0}]},
              "cannot be on the leader"),
             ({"followers": {"count": 1}}, "follower_2' does not exist"),
             ({"sensors": {"comm_timeout": -5.0}}, "[sensors] comm_timeout must be > 0")]
    for changes, expected in cases:
        with pytest.raises(ScenarioError) as info:
            s.with_values(changes)
        assert expected in str(info.value), changes
        assert str(info.value).startswith("<default> (modified): ")
    with pytest.raises(ScenarioError, match="must be a table"):
        s.with_values([("leader", {})])


def test_scenario_from_dict_names_the_source():
    with pytest.raises(ScenarioError, match=r"^lesson 3: \[robot\] wheel_base must be > 0"):
        scenario_from_dict({"robot": {"wheel_base": 0.0}}, source="lesson 3")


def test_to_dict_holds_toml_types_only_and_round_trips():
    s = load_scenario(ROOT / "data" / "scenarios" / "five_robots.toml")
    d = s.to_dict()

    def walk(x):
        if isinstance(x, dict):
            assert all(isinstance(k, str) for k in x)
            return all(walk(v) for v in x.values())
        if isinstance(x, list):
            return all(walk(v) for v in x)
        return type(x) in (str, int, float, bool)

    assert walk(d)
    assert scenario_from_dict(d, base_dir=s.base_dir).to_dict() == d
    d["leader"]["speed"] = 0.1                        # a copy, not a view
    assert s.leader.speed == 1.0


@pytest.mark.parametrize("file", EXAMPLES, ids=lambda p: p.name)
def test_scenario_to_toml_round_trips(tmp_path, file):
    s = load_scenario(file)
    text = scenario_to_toml(s)
    back = scenario_from_dict(tomllib.loads(text), base_dir=s.base_dir)
    assert back.to_dict() == s.to_dict()
    np.testing.assert_array_equal(back.path.points, s.path.points)


def test_scenario_to_toml_escapes_strings_and_writes_no_faults(tmp_path):
    name = 'odd "name" \\ é.csv'
    (tmp_path / name).write_text("x,y\n5,5\n20,5\n")
    s = scenario_from_dict({"leader": {"path": name}, "faults": []}, base_dir=tmp_path)
    text = scenario_to_toml(s)
    assert tomllib.loads(text)["leader"]["path"] == name
    assert tomllib.loads(text)["faults"] == []
    f = write(tmp_path, text, "written.toml")      # next to the CSV, so it resolves again
    assert load_scenario(f).to_dict() == s.to_dict()


def test_scenario_to_toml_of_the_default_keeps_the_unit_comments():
    text = scenario_to_toml(load_scenario())
    assert "gps_noise_std = 0.5" in text and "# m, GPS noise per axis" in text
    assert tomllib.loads(text) == CONTRACT


# ------------------------------------------------------------------------ small objects


def test_fault_windows_are_half_open():
    f = Fault("comm_loss", "follower_1", 70.0, 78.0)
    ts = np.round(np.arange(0, 1201) * 0.1, 10)
    on = f.active(ts)
    assert on.sum() == 80                              # 8 s at 10 Hz
    assert ts[on][0] == 70.0 and math.isclose(ts[on][-1], 77.9)
    assert f.active(78.0) is False and f.active(70.0) is True
    clock = sum([0.1] * 700)                           # 70.00000000000001 or 69.99999999999...
    assert f.active(clock) is True


def test_faults_for_filters_and_checks_its_arguments():
    s = load_scenario()
    assert [f.robot for f in s.faults_for("follower_1")] == ["follower_1"]
    assert s.faults_for("leader", "comm_loss") == ()
    with pytest.raises(ValueError, match="robot must be one of leader, follower_1, follower_2"):
        s.faults_for("follower_3")
    with pytest.raises(ValueError, match="kind must be one of"):
        s.faults_for("leader", "gps")


def test_scenario_objects_are_frozen():
    s = load_scenario()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.leader.speed = 2.0
    assert isinstance(s.faults, tuple)
    assert repr(s) == "Scenario(source='<default>', robots=3, duration=100.0, path='figure_eight', faults=3)"


def test_scenario_checks_its_parts():
    s = load_scenario()
    with pytest.raises(ScenarioError, match="sensors must be a SensorConfig"):
        dataclasses.replace(s, sensors=s.estimator)
    with pytest.raises(ScenarioError, match="faults must be a sequence of Fault"):
        dataclasses.replace(s, faults=({"kind": "comm_loss"},))
    assert isinstance(s, Scenario)


def test_the_follower_top_speed_must_be_reachable(tmp_path):
    message = load_error(tmp_path, "[followers]\nmax_speed = 1.6\n")
    assert "[followers] max_speed must be <=" in message and "1.5 m/s" in message
    s = load_scenario(write(tmp_path, "[followers]\nmax_speed = 1.6\n[robot]\nmax_wheel_speed = 40.0\n"))
    assert s.followers.max_speed == 1.6


def test_a_fault_that_no_longer_fits_says_whether_it_was_inherited():
    """Fewer followers than the default faults name: the error says the fault came from the defaults."""
    with pytest.raises(ScenarioError, match=r"one of the default faults: give faults = \[\]"):
        scenario_from_dict({"followers": {"count": 0}})
    own = [{"kind": "comm_loss", "robot": "follower_1", "start": 1.0, "end": 2.0}]
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({"followers": {"count": 0}, "faults": own})
    assert "follower_1" in str(info.value) and "default faults" not in str(info.value)
    # an error elsewhere in the scenario is not blamed on the faults
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({"followers": {"count": 1, "desired_distance": 1e6}})
    assert "default faults" not in str(info.value)
