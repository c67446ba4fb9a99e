"""SimResult: validation, derived series, masks, metrics against hand-computed values, files."""

import json
import math
import zipfile

import numpy as np
import pytest

from lfteach import load_scenario
from lfteach.result import (
    EVENT_KINDS,
    GPS_OUTAGE,
    GPS_PERSISTENT,
    LINK_DEAD_RECKONING,
    Event,
    SimResult,
    intervals,
    load_result,
    summary_table,
)

pytest_plugins = ["synthetic"]

ARRAY_FIELDS = (
    "t", "truth", "estimate", "filtered", "covariance", "gps", "encoders", "camera", "gps_mode",
    "link_mode", "commands", "gps_nis", "camera_nis", "path",
)


# ---------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("field", "shape", "message"),
    [
        ("estimate", (201, 2, 3), "estimate must have shape (N, R, 3) = (201, 3, 3), got (201, 2, 3)"),
        ("truth", (200, 3, 3), "truth must have shape (N, R, 3) = (201, 3, 3), got (200, 3, 3)"),
        ("covariance", (201, 3, 3), "covariance must have shape (N, R, 3, 3) = (201, 3, 3, 3)"),
        ("gps", (201, 3, 3), "gps must have shape (N, R, 2) = (201, 3, 2)"),
        ("gps_nis", (201, 3, 1), "gps_nis must have shape (N, R) = (201, 3)"),
        ("commands", (3, 2), "commands must have shape (N, R, 2)"),
        ("path", (4, 3), "path must have shape (M, 2), got (4, 3)"),
        ("t", (201, 1), "t must have shape (N,)"),
    ],
)
def test_a_wrong_shape_names_the_field_and_both_shapes(make_fields, field, shape, message):
    fields = make_fields()
    fields[field] = np.zeros(shape)
    with pytest.raises(ValueError) as err:
        SimResult(**fields)
    assert str(err.value).startswith(message)


@pytest.mark.parametrize("field", ["gps_mode", "link_mode"])
def test_mode_arrays_are_checked_for_shape_dtype_and_codes(make_fields, field):
    fields = make_fields()
    fields[field] = fields[field][:, :2]
    with pytest.raises(ValueError, match=rf"^{field} must have shape \(N, R\) = \(201, 3\)"):
        SimResult(**fields)
    fields = make_fields()
    fields[field] = fields[field].astype(float)
    with pytest.raises(ValueError, match=rf"^{field} must hold integer codes"):
        SimResult(**fields)
    fields = make_fields()
    fields[field][5, 1] = 7
    with pytest.raises(ValueError, match=rf"^{field} must hold only the codes .* got \[7\]"):
        SimResult(**fields)


@pytest.mark.parametrize(
    ("field", "index", "value", "message"),
    [
        ("truth", (4, 1, 0), np.nan, "truth must be finite, got a non-finite value at step 4 for follower_1"),
        ("estimate", (0, 0, 2), np.inf, "estimate must be finite"),
        ("filtered", (9, 2, 1), np.nan, "filtered must be finite"),
        ("commands", (3, 0, 0), np.nan, "commands must be finite"),
        ("covariance", (2, 0, 0, 1), 0.5, "covariance must be symmetric"),
        ("covariance", (2, 0, 0, 0), -1.0, "covariance must be positive semi-definite"),
        ("gps_nis", (2, 0), -1.0, "gps_nis must be >= 0"),
        ("camera", (2, 0, 0), 1.0, "camera must be NaN for the leader (leader)"),
        ("link_mode", (2, 0), 0, "link_mode must be LINK_NONE for the leader"),
        ("link_mode", (2, 1), -1, "link_mode must be LINK_OK or LINK_DEAD_RECKONING for every follower"),
        ("path", (0, 0), np.nan, "path must be finite"),
        ("t", (5,), 0.55, "t must be t[k] = k * dt"),
    ],
)
def test_bad_values_raise_a_clear_error_naming_the_field(make_fields, field, index, value, message):
    fields = make_fields()
    fields[field][index] = value
    with pytest.raises(ValueError) as err:
        SimResult(**fields)
    assert str(err.value).startswith(message)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"dt": -0.1}, "dt must be > 0"),
        ({"desired_distance": 0.0}, "desired_distance must be > 0"),
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"seed": 1.5}, "seed must be an integer >= 0"),
        ({"robots": ("leader", "leader", "f")}, "robots must be unique"),
        ({"robots": "leader"}, "robots must be a sequence of robot names"),
        ({"t": ["a"] * 201}, "t must be an array of numbers"),
        ({"events": [Event(1.0, "leader", "gps_lost", "")]}, "events[0].kind must be one of"),
        ({"events": [Event(1.0, "follower_9", "gps_outage", "")]}, "events[0].robot must be one of"),
        ({"events": [(99.0, "leader", "gps_outage", "")]}, "events[0].t must be in [0, 20.1"),
        ({"events": [(1.0, "leader")]}, "events[0] must be an Event"),
        ({"events": [(1.0, "leader", "gps_outage", 3)]}, "events[0].detail must be a str"),
        ({"scenario": [1]}, "scenario must be a dict"),
        ({"scenario": {"x": object()}}, "scenario must be JSON-serialisable"),
        ({"scenario": {"faults": {"kind": "comm_loss"}}}, "scenario['faults'] must be a list"),
        (
            {"scenario": {"faults": [{"kind": "comm_loss", "robot": "follower_1"}]}},
            "scenario['faults'][0] must be a dict with kind, robot, start, end",
        ),
        (
            {"scenario": {"faults": [{"kind": "comm_loss", "robot": "follower_7", "start": 1, "end": 2}]}},
            "scenario['faults'][0]['robot'] must be one of",
        ),
        (
            {"scenario": {"faults": [{"kind": "comm_loss", "robot": "follower_1", "start": "1", "end": 2}]}},
            "scenario['faults'][0]['start'] must be a number",
        ),
        (
            {"scenario": {"faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 3, "end": 2}]}},
            "scenario['faults'][0] must have end > start",
        ),
    ],
)
def test_bad_scalars_events_and_scenario_raise_clear_errors(make_result, changes, message):
    with pytest.raises(ValueError) as err:
        make_result(**changes)
    assert str(err.value).startswith(message)


def test_arrays_are_copied_read_only_floats_and_int8_modes(make_fields):
    fields = make_fields()
    res = SimResult(**fields)
    fields["truth"][:] = 0.0
    assert res.truth[5, 0, 0] == pytest.approx(5.5)
    for name in ARRAY_FIELDS:
        arr = getattr(res, name)
        assert not arr.flags.writeable, name
        assert arr.dtype == (np.int8 if name.endswith("_mode") else np.float64), name
    with pytest.raises(ValueError):
        res.estimate[0, 0, 0] = 1.0


def test_basic_properties_and_robot_index(make_result):
    res = make_result()
    assert (res.n_steps, res.n_robots) == (201, 3)
    assert res.followers == ("follower_1", "follower_2")
    assert res.duration == pytest.approx(20.0)
    assert isinstance(res.duration, float)
    assert res.robot_index("follower_2") == 2
    assert res.robot_index(np.int64(1)) == 1
    names = r"\('leader', 'follower_1', 'follower_2'\)"
    for bad in ("follower_3", 3, -1, True, 1.0):
        with pytest.raises(ValueError, match=rf"^robot must be one of {names} "):
            res.robot_index(bad)
    assert repr(res) == (
        "SimResult(robots=('leader', 'follower_1', 'follower_2'), n_steps=201, dt=0.1, seed=3, events=0)"
    )


def test_a_clock_built_by_adding_dt_is_accepted(make_fields):
    fields = make_fields()
    fields["t"] = np.cumsum(np.r_[0.0, np.full(200, 0.1)])     # 0.1 + 0.1 + ... drifts by ~1e-15
    assert not np.array_equal(fields["t"], np.arange(201) * 0.1)
    assert SimResult(**fields).n_steps == 201


# ---------------------------------------------------------------------- derived series


def test_derived_series_equal_the_constructed_offsets(make_result):
    res = make_result()
    np.testing.assert_allclose(res.position_error(), 0.3, atol=1e-12)
    np.testing.assert_allclose(res.filtered_position_error(), 0.4, atol=1e-12)
    np.testing.assert_allclose(res.heading_error(), 0.05, atol=1e-12)        # truth - estimate
    np.testing.assert_allclose(res.position_std(), math.sqrt(0.2**2 + 0.3**2), atol=1e-12)
    d = res.following_distance()
    assert np.isnan(d[:, 0]).all()
    np.testing.assert_allclose(d[:, 1:], 3.0, atol=1e-12)
    assert np.isnan(res.distance_error()[:, 0]).all()
    np.testing.assert_allclose(res.distance_error()[:, 1:], 0.0, atol=1e-12)


def test_position_error_is_euclidean_and_heading_error_wraps(make_fields):
    fields = make_fields()
    fields["estimate"][7, 1, :2] = fields["truth"][7, 1, :2] + [3.0, -4.0]
    fields["truth"][7, 2, 2] = np.pi - 0.01
    fields["estimate"][7, 2, 2] = -np.pi + 0.01
    res = SimResult(**fields)
    assert res.position_error()[7, 1] == pytest.approx(5.0)
    assert res.heading_error()[7, 2] == pytest.approx(-0.02)


def test_following_distance_is_to_the_predecessor_not_to_the_leader(make_fields):
    fields = make_fields()
    fields["truth"][:, 2, :2] = fields["truth"][:, 1, :2] + [0.0, 4.0]   # follower_2 4 m beside follower_1
    res = SimResult(**fields)
    np.testing.assert_allclose(res.following_distance()[:, 2], 4.0)
    np.testing.assert_allclose(res.distance_error()[:, 2], 1.0)


# ---------------------------------------------------------------------- masks and intervals


def test_intervals_by_hand():
    t = np.arange(6) * 0.5
    assert intervals([True, True, False, False, True, True], t) == [(0.0, 1.0), (2.0, 3.0)]
    assert intervals([False, False, False, True, False, False], t, dt=0.5) == [(1.5, 2.0)]
    assert intervals([True] * 6, t) == [(0.0, 3.0)]
    assert intervals([True], [0.0], dt=0.1) == [(0.0, 0.1)]
    with pytest.raises(ValueError, match=r"^mask must have the shape of t"):
        intervals([True, False], t)
    with pytest.raises(ValueError, match=r"^dt must be given"):
        intervals([True], [0.0])
    with pytest.raises(ValueError, match=r"^mask must hold only booleans"):
        intervals([0, 2, 0, 0, 0, 0], t)


def test_gps_outage_mask_counts_outage_and_persistent(make_fields):
    fields = make_fields()
    fields["gps_mode"][20:40, 0] = GPS_OUTAGE
    fields["gps_mode"][40:60, 0] = GPS_PERSISTENT
    fields["gps_mode"][100, 0] = GPS_OUTAGE
    res = SimResult(**fields)
    mask = res.gps_outage_mask("leader")
    assert mask.shape == (201,)
    assert np.flatnonzero(mask).tolist() == [*range(20, 60), 100]
    np.testing.assert_allclose(res.intervals(mask), [(2.0, 6.0), (10.0, 10.1)])
    assert not res.gps_outage_mask("follower_1").any()        # GPS_NONE is not an outage


def test_link_loss_mask_joins_dead_reckoning_and_the_scripted_window(make_fields):
    fields = make_fields()
    fields["scenario"] = {"faults": [
        {"kind": "comm_loss", "robot": "follower_1", "start": 7.0, "end": 12.0},
        {"kind": "gps_outage", "robot": "leader", "start": 1.0, "end": 2.0},
    ]}
    fields["link_mode"][120:125, 1] = LINK_DEAD_RECKONING      # timeout fired at 12.0 s, ends at 12.5 s
    res = SimResult(**fields)
    loss = res.link_loss_mask("follower_1")
    assert np.flatnonzero(loss).tolist() == list(range(70, 125))      # 7.0 s <= t < 12.5 s
    np.testing.assert_allclose(res.intervals(loss), [(7.0, 12.5)])
    assert not res.link_loss_mask("follower_2").any()
    assert not res.link_loss_mask("leader").any()
    assert np.flatnonzero(res.fault_mask("gps_outage", "leader")).tolist() == list(range(10, 20))
    assert not res.fault_mask("camera_loss", "follower_1").any()
    with pytest.raises(ValueError, match=r"^kind must be one of"):
        res.fault_mask("comm_los", "follower_1")


def test_fault_window_edges_are_half_open_on_an_accumulated_clock(make_fields):
    fields = make_fields()
    fields["t"] = np.cumsum(np.r_[0.0, np.full(200, 0.1)])     # t[30] = 3.0000000000000013
    fields["scenario"] = {"faults": [{"kind": "comm_loss", "robot": "follower_2", "start": 0.3, "end": 3.0}]}
    res = SimResult(**fields)
    assert np.flatnonzero(res.fault_mask("comm_loss", 2)).tolist() == list(range(3, 30))


def test_events_are_sorted_stably_and_filtered(make_result):
    events = [
        Event(5.0, "follower_1", "comm_lost", "b"),
        (1.0, "leader", "gps_outage", "a"),
        Event(5.0, "leader", "gps_outage", "c"),
        Event(9.0, "leader", "gps_restored", ""),
    ]
    res = make_result(events=events)
    assert [e.detail for e in res.events] == ["a", "b", "c", ""]
    assert all(isinstance(e, Event) for e in res.events)
    assert [e.detail for e in res.events_of("gps_outage")] == ["a", "c"]
    assert [e.detail for e in res.events_of(robot="leader")] == ["a", "c", ""]
    assert [e.detail for e in res.events_of("gps_outage", robot=0)] == ["a", "c"]
    assert res.events_of("encoder_fault") == ()
    with pytest.raises(ValueError, match=r"^kind must be one of"):
        res.events_of("gps_lost")
    with pytest.raises(ValueError, match=r"^robot must be one of"):
        res.events_of(robot="nobody")


# ---------------------------------------------------------------------- metrics


def _plain_json(value):
    """True if value is made only of dict/list/str/int/float/bool/None (no numpy scalars)."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain_json(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain_json(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def test_estimation_metrics_equal_the_constructed_errors(make_result):
    m = make_result().metrics()
    for name in ("leader", "follower_1", "follower_2"):
        row = m["robots"][name]
        assert row["rmse_position_m"] == pytest.approx(0.3)
        assert row["rmse_position_filtered_m"] == pytest.approx(0.4)
        assert row["rmse_heading_rad"] == pytest.approx(0.05)
        assert row["max_position_error_m"] == pytest.approx(0.3)
    assert m["robots"]["leader"]["rmse_position_gps_ok_m"] == pytest.approx(0.3)
    assert m["robots"]["leader"]["mean_gps_error_m"] == pytest.approx(0.5)
    assert m["robots"]["follower_1"]["rmse_position_gps_ok_m"] is None        # no GPS receiver
    assert m["robots"]["follower_1"]["mean_gps_error_m"] is None
    assert "distance_error_rmse_m" not in m["robots"]["leader"]
    assert m["robots"]["follower_2"]["distance_error_rmse_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["robots"]["follower_2"]["distance_error_max_link_loss_m"] is None   # never lost its link
    assert (m["seed"], m["n_steps"]) == (3, 201)
    assert m["duration_s"] == pytest.approx(20.0)
    assert m["dt_s"] == pytest.approx(0.1)
    assert m["min_separation_m"] == pytest.approx(3.0)


def test_rmse_over_gps_ok_steps_leaves_the_outage_out(make_fields):
    fields = make_fields()
    fields["gps_mode"][50:80, 0] = GPS_OUTAGE                    # 30 of 201 steps
    fields["estimate"][50:80, 0, 0] = fields["truth"][50:80, 0, 0] + 1.0
    fields["gps"][50:80, 0] = np.nan
    row = SimResult(**fields).metrics()["robots"]["leader"]
    assert row["rmse_position_gps_ok_m"] == pytest.approx(0.3)
    assert row["rmse_position_m"] == pytest.approx(math.sqrt((30 * 1.0 + 171 * 0.09) / 201))
    assert row["max_position_error_m"] == pytest.approx(1.0)


def test_mean_gps_error_is_the_rms_over_steps_with_a_fix(make_fields):
    fields = make_fields(n_steps=11)
    fields["gps"][:, 0] = np.nan
    fields["gps"][2, 0] = fields["truth"][2, 0, :2] + [3.0, 4.0]     # 5 m off
    fields["gps"][6, 0] = fields["truth"][6, 0, :2] + [0.0, 1.0]     # 1 m off
    fields["gps"][8, 0, 0] = 7.0                                     # half a fix: not a fix
    row = SimResult(**fields).metrics()["robots"]["leader"]
    assert row["mean_gps_error_m"] == pytest.approx(math.sqrt((25 + 1) / 2))


def _distance_profile_fields(make_fields):
    """follower_1's distance error: 2.0 while settling, 1.5 during a link loss [12, 15) s (1.7 at
    13 s), 0.8 during the 10 s after it, then 0.1, except -0.2 at t = 30 s. follower_2 keeps 3 m
    behind follower_1 exactly. The loss is a scripted comm_loss [12, 14) then dead reckoning [14, 15)."""
    fields = make_fields(n_steps=401)
    t = fields["t"]
    err = np.where(t < 10 - 1e-9, 2.0, 0.1)
    err[120:150] = 1.5
    err[130] = 1.7
    err[150:250] = 0.8
    err[300] = -0.2
    fields["truth"][:, 1, 0] = fields["truth"][:, 0, 0] - (3.0 + err)
    fields["truth"][:, 2, 0] = fields["truth"][:, 1, 0] - 3.0
    fields["estimate"][..., :2] = fields["truth"][..., :2] + [0.3, 0.0]
    fields["filtered"][..., :2] = fields["truth"][..., :2] + [0.0, 0.4]
    fields["scenario"] = {
        "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 12.0, "end": 14.0}]
    }
    fields["link_mode"][140:150, 1] = LINK_DEAD_RECKONING
    return fields, err


def test_safety_metrics_count_every_step(make_fields):
    """The all-time RMS, the smallest gap and the time below the safe distance, worked out by hand."""
    fields, _ = _distance_profile_fields(make_fields)
    row = SimResult(**fields).metrics()["robots"]["follower_1"]
    # 100 steps of 2.0, 20 + 150 of 0.1, 29 of 1.5 and one of 1.7, 100 of 0.8, one of -0.2: 401 steps
    squares = 100 * 4.0 + 170 * 0.01 + 29 * 2.25 + 1.7**2 + 100 * 0.64 + 0.04
    assert row["distance_error_rmse_all_m"] == pytest.approx(math.sqrt(squares / 401))
    assert row["min_separation_m"] == pytest.approx(2.8)
    assert row["time_below_safe_distance_s"] == 0.0          # "auto": 1.5 m, never reached
    # 15 steps at 1.8 m, below a safe distance of 2 m: 1.5 s
    fields["truth"][300:315, 1, 0] = fields["truth"][300:315, 0, 0] - 1.8
    fields["truth"][:, 2, 0] = fields["truth"][:, 1, 0] - 3.0
    fields["scenario"] = {**fields["scenario"], "followers": {"safe_distance": 2.0}}
    res = SimResult(**fields)
    row = res.metrics()["robots"]["follower_1"]
    assert res.safe_distance == 2.0
    assert row["min_separation_m"] == pytest.approx(1.8)
    assert row["time_below_safe_distance_s"] == pytest.approx(1.5)
    assert res.metrics()["robots"]["follower_2"]["time_below_safe_distance_s"] == 0.0


def test_distance_metrics_skip_settling_link_loss_and_recovery(make_fields):
    fields, _ = _distance_profile_fields(make_fields)
    res = SimResult(**fields)
    row = res.metrics()["robots"]["follower_1"]
    # counted: t in [10, 12) (20 steps) and t in [25, 40] (151 steps); one of them is |-0.2|
    assert row["distance_error_rmse_m"] == pytest.approx(math.sqrt((170 * 0.01 + 0.04) / 171))
    assert row["distance_error_max_m"] == pytest.approx(0.2)
    assert row["distance_error_max_link_loss_m"] == pytest.approx(1.7)
    keep = res.distance_evaluation_mask("follower_1")
    assert np.flatnonzero(keep).tolist() == [*range(100, 120), *range(250, 401)]
    assert not res.distance_evaluation_mask("leader").any()


def test_settle_and_recovery_times_move_the_window(make_fields):
    fields, _ = _distance_profile_fields(make_fields)
    res = SimResult(**fields)
    row = res.metrics(settle_time=0.0, recovery_time=0.0)["robots"]["follower_1"]
    # counted: 100 settling steps at 2.0, 20 at 0.1, 100 recovery steps at 0.8, 151 after (one 0.2)
    expected = math.sqrt((100 * 4.0 + 20 * 0.01 + 100 * 0.64 + 150 * 0.01 + 0.04) / 371)
    assert row["distance_error_rmse_m"] == pytest.approx(expected)
    assert row["distance_error_max_m"] == pytest.approx(2.0)
    late = res.metrics(settle_time=45.0)["robots"]["follower_1"]
    assert late["distance_error_rmse_m"] is None and late["distance_error_max_m"] is None
    with pytest.raises(ValueError, match=r"^settle_time must be >= 0"):
        res.metrics(settle_time=-1.0)
    with pytest.raises(ValueError, match=r"^recovery_time must be finite"):
        res.metrics(recovery_time=np.nan)


def test_metrics_are_plain_json_without_nan(make_fields):
    fields, _ = _distance_profile_fields(make_fields)
    fields["events"] = [
        Event(12.0, "follower_1", "fault_start", "comm_loss"),
        Event(14.0, "follower_1", "comm_lost", ""),
    ]
    m = SimResult(**fields).metrics(settle_time=45.0)
    text = json.dumps(m, allow_nan=False)                        # raises on NaN or inf
    assert json.loads(text) == m
    assert _plain_json(m)
    assert set(m) == {
        "seed", "duration_s", "dt_s", "n_steps", "robots", "min_separation_m", "event_counts", "events",
    }
    assert list(m["event_counts"]) == list(EVENT_KINDS)
    assert m["event_counts"]["fault_start"] == 1 and m["event_counts"]["comm_lost"] == 1
    assert sum(m["event_counts"].values()) == 2
    assert m["events"][1] == {"t": 14.0, "robot": "follower_1", "kind": "comm_lost", "detail": ""}


def test_min_separation_is_over_every_pair_and_every_step(make_fields):
    fields = make_fields()
    # at step 50 follower_2 swings beside the leader, 1.25 m from it (and far from follower_1)
    fields["truth"][50, 2, :2] = fields["truth"][50, 0, :2] + [0.75, 1.0]
    assert SimResult(**fields).metrics()["min_separation_m"] == pytest.approx(1.25)
    single = make_fields(n_followers=0)
    assert SimResult(**single).metrics()["min_separation_m"] is None


# ---------------------------------------------------------------------- files


def _rich_result(make_fields):
    fields, _ = _distance_profile_fields(make_fields)
    fields["gps_mode"][50:80, 0] = GPS_PERSISTENT
    fields["gps_nis"][::7, 0] = np.linspace(0.0, 9.0, len(fields["gps_nis"][::7, 0]))
    fields["events"] = [
        Event(12.0, "follower_1", "fault_start", "comm_loss on follower_1"),
        Event(5.0, "leader", "gps_outage", "ünïcode détail"),
        Event(5.0, "leader", "measurement_rejected", ""),
    ]
    fields["scenario"]["simulation"] = {"dt": 0.1, "duration": 40.0, "map_size": 50.0, "seed": 3}
    return SimResult(**fields)


def test_save_and_load_round_trip_exactly(tmp_path, make_fields):
    res = _rich_result(make_fields)
    written = res.save(tmp_path / "run")
    assert written == tmp_path / "run.npz" and written.is_file()
    back = load_result(written)
    for name in ARRAY_FIELDS:
        a, b = getattr(res, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name     # NaN in the same places
    assert back.robots == res.robots
    assert back.events == res.events
    assert back.scenario == res.scenario
    assert (back.desired_distance, back.dt, back.seed) == (res.desired_distance, res.dt, res.seed)
    assert back.metrics() == res.metrics()
    assert SimResult.load(written).events == res.events


def test_saved_file_holds_no_object_arrays_and_loads_without_pickle(tmp_path, make_result):
    path = make_result().save(tmp_path / "run.npz")
    with np.load(path, allow_pickle=False) as data:
        kinds = {key: data[key].dtype.kind for key in data.files}
        assert "O" not in kinds.values()
        assert kinds["robots"] == kinds["event_kind"] == kinds["scenario"] == "U"
        assert data["scenario"].shape == () and json.loads(str(data["scenario"])) == {}
        assert int(data["format_version"]) == 1
        assert data["event_t"].shape == (0,)


def test_loading_a_missing_or_corrupt_file_names_it(tmp_path):
    with pytest.raises(ValueError, match=r"nothing\.npz: no such result file"):
        load_result(tmp_path / "nothing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip file at all" * 10)
    with pytest.raises(ValueError, match=r"junk\.npz: not a result file"):
        load_result(junk)
    single = tmp_path / "single.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(ValueError, match=r"single\.npy: not a result file"):
        load_result(single)


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    np.savez(dst, **arrays)
    return dst


def test_loading_a_file_with_a_missing_or_bad_key_names_the_file_and_the_key(tmp_path, make_result):
    good = make_result().save(tmp_path / "good.npz")
    no_truth = _rewrite(good, tmp_path / "no_truth.npz", truth=None)
    with pytest.raises(ValueError, match=r"no_truth\.npz: missing key 'truth'"):
        load_result(no_truth)
    pickled = _rewrite(good, tmp_path / "pickled.npz", robots=np.array(["leader", 1, None], dtype=object))
    with pytest.raises(ValueError, match=r"pickled\.npz: cannot read key 'robots'"):
        load_result(pickled)
    future = _rewrite(good, tmp_path / "future.npz", format_version=np.array(99))
    with pytest.raises(ValueError, match=r"future\.npz: incompatible result file: it has format_version 99, "
                       r"this version of lfteach reads format_version 1"):
        load_result(future)
    # a later layout may rename keys: the version is what the message must name
    renamed = _rewrite(future, tmp_path / "renamed.npz", truth=None)
    with pytest.raises(ValueError, match=r"renamed\.npz: incompatible result file: it has format_version 99"):
        load_result(renamed)
    short = _rewrite(good, tmp_path / "short.npz", estimate=np.zeros((5, 3, 3)))
    with pytest.raises(ValueError, match=r"short\.npz: invalid result: estimate must have shape"):
        load_result(short)


def test_a_file_that_is_not_ours_is_refused_by_name(tmp_path, make_result):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3), truth=np.zeros((2, 1, 3)))
    with pytest.raises(ValueError, match=r"foreign\.npz: not a result file written by SimResult\.save: "
                       r"it has no format_version"):
        load_result(foreign)
    good = make_result().save(tmp_path / "good.npz")
    with np.load(good) as data:
        assert str(data["lfteach_file"]) == "result file"
    other = _rewrite(good, tmp_path / "other.npz", lfteach_file=np.array("Monte Carlo file"))
    with pytest.raises(ValueError, match=r"other\.npz: this is a Monte Carlo file of lfteach, not a result"):
        load_result(other)
    # a file written before the marker existed still loads
    old = _rewrite(good, tmp_path / "old.npz", lfteach_file=None)
    assert np.array_equal(load_result(old).truth, load_result(good).truth)


def test_a_monte_carlo_file_is_not_a_result_file(tmp_path):
    from lfteach import montecarlo

    sc = load_scenario().with_values({"simulation": {"duration": 2.0}, "faults": []})
    mc = montecarlo.run(sc, n_runs=2, seed=0, progress=False).save(tmp_path / "mc.npz")
    with pytest.raises(ValueError, match=r"mc\.npz: this is a Monte Carlo file of lfteach, not a result"):
        load_result(mc)


def test_a_truncated_file_is_reported_not_raised_from_zipfile(tmp_path, make_result):
    good = make_result().save(tmp_path / "good.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ValueError, match=r"cut\.npz"):
        load_result(cut)
    assert not issubclass(zipfile.BadZipFile, ValueError)        # so the wrapping above matters


def test_saving_into_a_missing_folder_is_a_clear_error(tmp_path, make_result):
    with pytest.raises(ValueError, match=r"run\.npz: cannot write"):
        make_result().save(tmp_path / "no" / "such" / "folder" / "run.npz")


# ---------------------------------------------------------------------- the table


def test_summary_table_lists_every_robot_with_its_numbers(make_fields):
    fields, _ = _distance_profile_fields(make_fields)
    fields["events"] = [Event(12.0, "follower_1", "comm_lost", "")]
    m = SimResult(**fields).metrics()
    table = summary_table(m)
    lines = table.splitlines()
    rows = {line.split()[0]: line.split()[1:] for line in lines if line.split()[0] in m["robots"]}
    assert set(rows) == {"leader", "follower_1", "follower_2"}
    assert rows["leader"] == ["0.300", "0.400", "0.0500", "0.300", "-", "-", "-", "-"]
    expected_rmse = math.sqrt((170 * 0.01 + 0.04) / 171)
    assert rows["follower_1"] == ["0.300", "0.400", "0.0500", "0.300", f"{expected_rmse:.3f}", "0.200",
                                  "2.800", "0.0"]
    assert rows["follower_2"][4:] == ["0.000", "0.000", "3.000", "0.0"]
    assert "seed 3" in lines[0] and "min separation 2.800 m" in lines[0]   # follower_1 at 2.8 m, t = 30 s
    events = " ".join(lines[lines.index(next(x for x in lines if x.startswith("events:"))):])
    for kind in EVENT_KINDS:
        assert f"{kind} {1 if kind == 'comm_lost' else 0}" in events
    assert all(len(line) <= 100 for line in lines)
    assert summary_table(json.loads(json.dumps(m))) == table        # works on the JSON read back


def test_summary_table_rejects_something_else():
    with pytest.raises(ValueError, match=r"^metrics must have the key 'robots'"):
        summary_table({"seed": 0, "duration_s": 1.0, "dt_s": 0.1, "n_steps": 2, "event_counts": {}})
    with pytest.raises(ValueError, match=r"^metrics must be the dict"):
        summary_table([1, 2])


def test_spawn_key_is_kept_checked_and_round_trips(tmp_path, make_fields):
    fields = make_fields()
    plain = SimResult(**fields)
    assert plain.spawn_key == ()
    keyed = SimResult(**fields, spawn_key=[4])
    assert keyed.spawn_key == (4,) and "spawn_key=(4,)" in repr(keyed)
    back = load_result(keyed.save(tmp_path / "keyed"))
    assert back.spawn_key == (4,)
    with np.load(plain.save(tmp_path / "plain"), allow_pickle=False) as data:
        assert "spawn_key" not in data.files        # an int-seeded run's file is as before
    assert load_result(tmp_path / "plain.npz").spawn_key == ()
    for bad in ([-1], "3", [1.5], 7):
        with pytest.raises(ValueError, match="spawn_key"):
            SimResult(**fields, spawn_key=bad)
