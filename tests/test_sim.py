"""The full simulation: the acceptance criteria of the main job, as tests.

The default scenario is run for 20 seeds once per test session (module fixture);
each test checks one property of the system over all of them. Thresholds are
loose but meaningful: each one fails for a filter or a controller that is wrong
(a sign, a stale position fused as exact, no dead reckoning).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfteach import kinematics, load_scenario, simulate
from lfteach.result import GPS_NONE, GPS_OK, GPS_PERSISTENT, LINK_DEAD_RECKONING, LINK_NONE

SEEDS = range(20)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


@pytest.fixture(scope="module")
def runs(scenario):
    return [simulate(scenario, seed=s) for s in SEEDS]


def _gps_fault(scenario):
    (f,) = scenario.faults_for("leader", "gps_outage")
    return f


def _window(t, a, b):
    return (t >= a - 1e-9) & (t < b - 1e-9)


# ----------------------------------------------------------------- the leader's EKF
def test_leader_beats_its_gps_while_gps_is_available(runs):
    for res in runs:
        ok = res.gps_mode[:, 0] == GPS_OK
        ok[0] = False
        err = res.position_error()[ok, 0]
        gps_err = np.hypot(*(res.gps[ok, 0] - res.truth[ok, 0, :2]).T)
        gps_err = gps_err[np.isfinite(gps_err)]
        assert np.sqrt(np.mean(err**2)) < 0.5 * np.sqrt(np.mean(gps_err**2))


def test_log_det_p_never_decreases_in_the_persistent_outage(runs, scenario):
    f = _gps_fault(scenario)
    timeout = scenario.sensors.gps_outage_timeout
    for res in runs:
        t = res.t
        persistent = (res.gps_mode[:, 0] == GPS_PERSISTENT) & _window(t, f.start, f.end)
        idx = np.flatnonzero(persistent)
        # persistent from the last valid fix + timeout (within a step; a random outage just
        # before the scripted one makes it earlier) to the end of the window
        t_last_fix = t[(t < f.start - 1e-9) & (res.gps_mode[:, 0] == GPS_OK)][-1]
        assert abs(t[idx[0]] - (t_last_fix + timeout)) <= res.dt + 1e-9
        assert abs(t[idx[-1]] - (f.end - res.dt)) <= 1e-9
        logdet = np.linalg.slogdet(res.covariance[idx, 0, :2, :2])[1]
        assert np.all(np.diff(logdet) >= -1e-9)


def _ensemble_rms(runs, t0, t1):
    """RMS of the leader's position error over the seeds and the window [t0, t1)."""
    t = runs[0].t
    err = np.array([res.position_error()[_window(t, t0, t1), 0] for res in runs])
    return float(np.sqrt(np.mean(err**2)))


def test_error_grows_in_the_outage_and_recovers_within_5_s(runs, scenario):
    """Over the 20 seeds: the error grows while only the encoders drive the estimate, and
    is back under twice its pre-outage level within 5 s of the first fix.

    Checked on the ensemble RMS: one seed's error is a random walk (it can even shrink for a
    while), and a random outage can follow the scripted one in a few seeds.
    """
    f = _gps_fault(scenario)
    pre = _ensemble_rms(runs, f.start - 10, f.start)
    late = _ensemble_rms(runs, f.end - 2, f.end)
    after = _ensemble_rms(runs, f.end + 4, f.end + 5)
    print(f"leader RMS error: before {pre:.3f} m, end of outage {late:.3f} m, 4-5 s after {after:.3f} m")
    assert late > 2 * pre
    assert after < 2 * pre


def test_persistent_outage_events_once_each(runs, scenario):
    f = _gps_fault(scenario)
    timeout = scenario.sensors.gps_outage_timeout
    for res in runs:
        t_last_fix = res.t[(res.t < f.start - 1e-9) & (res.gps_mode[:, 0] == GPS_OK)][-1]
        pers = [e for e in res.events_of("gps_outage_persistent", "leader") if t_last_fix < e.t <= f.end]
        assert len(pers) == 1 and abs(pers[0].t - (t_last_fix + timeout)) <= res.dt + 1e-9
        # restored on the first valid fix after the window (a random outage may delay it)
        first_fix = res.t[(res.t >= f.end - 1e-9) & (res.gps_mode[:, 0] == GPS_OK)][0]
        restored = [e for e in res.events_of("gps_restored", "leader") if f.end - 1e-9 <= e.t]
        assert math.isclose(restored[0].t, first_fix)


# ----------------------------------------------------------------- the followers
def test_followers_keep_their_distance(runs):
    worst = {}
    for res in runs:
        m = res.metrics()
        for name in res.followers:
            rm = m["robots"][name]
            assert rm["distance_error_rmse_m"] <= 0.3, (res.seed, name, rm["distance_error_rmse_m"])
            worst[name] = max(worst.get(name, 0.0), rm["distance_error_max_link_loss_m"])
    # during a link loss the distance error stays bounded (maximum over the seeds, reported)
    print("largest distance error during a link loss:", worst)
    assert all(v < 0.5 * runs[0].desired_distance for v in worst.values())


def test_no_two_robots_closer_than_the_safe_distance(runs):
    for res in runs:
        xy = res.truth[:, :, :2]
        d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
        i, j = np.triu_indices(res.n_robots, 1)
        assert d[:, i, j].min() >= 0.5 * res.desired_distance
        assert math.isclose(res.metrics()["min_separation_m"], float(d[:, i, j].min()))


def test_link_loss_turns_into_dead_reckoning_and_back(runs, scenario):
    timeout = scenario.sensors.comm_timeout
    for res in runs:
        for name in res.followers:
            (f,) = scenario.faults_for(name, "comm_loss")
            j = res.robot_index(name)
            dr = np.flatnonzero(res.link_mode[:, j] == LINK_DEAD_RECKONING)
            in_win = dr[_window(res.t[dr], f.start, f.end + res.dt)]
            # timeout after the last message received: at the latest start + timeout (a randomly
            # dropped message just before the loss makes it a little earlier)
            t_dr = res.t[in_win[0]]
            assert f.start + timeout - 1.0 <= t_dr <= f.start + timeout + 1e-9
            lost = [e for e in res.events_of("comm_lost", name) if f.start <= e.t <= f.end]
            back = [e for e in res.events_of("comm_restored", name) if f.end - 1e-9 <= e.t <= f.end + 1]
            assert len(lost) == 1 and len(back) == 1
            # predict only: no camera update while the link is dead, and P grows
            assert np.all(np.isnan(res.camera_nis[in_win, j]))
            logdet = np.linalg.slogdet(res.covariance[in_win, j, :2, :2])[1]
            assert logdet[-1] > logdet[0]


def test_every_scripted_fault_produces_its_events(runs, scenario):
    for res in runs:
        for f in scenario.faults:
            starts = [e for e in res.events_of("fault_start", f.robot) if math.isclose(e.t, f.start)]
            ends = [e for e in res.events_of("fault_end", f.robot) if math.isclose(e.t, f.end)]
            assert len(starts) == 1 and len(ends) == 1 and f.kind in starts[0].detail


def test_nothing_is_nan_and_covariances_stay_healthy(runs):
    for res in runs:
        for name in ("truth", "estimate", "filtered", "covariance", "commands"):
            assert np.isfinite(getattr(res, name)).all(), name
        P = res.covariance
        assert np.allclose(P, np.swapaxes(P, -1, -2), rtol=0, atol=1e-12)
        np.linalg.cholesky(P)  # raises if any is not positive definite


# ----------------------------------------------------------------- the truth is the truth
def test_truth_moves_only_with_the_commands(runs):
    """Eq. (2) applied to the recorded commands rebuilds the true trajectory exactly."""
    res = runs[0]
    x = res.truth[:-1].reshape(-1, 3)
    u = res.commands[:-1].reshape(-1, 2)
    nxt = kinematics.unicycle_step(x, u, res.dt).reshape(res.truth[1:].shape)
    assert np.array_equal(nxt, res.truth[1:])


def test_sensors_sample_the_truth(runs, scenario):
    res = runs[0]
    gps_err = (res.gps - res.truth[..., :2])[:, 0]
    gps_err = gps_err[np.isfinite(gps_err).all(axis=1)]
    assert gps_err.shape[0] > 500
    assert abs(gps_err.std() - scenario.sensors.gps_noise_std) < 0.05
    assert np.all(np.abs(gps_err.mean(axis=0)) < 0.1)
    for j in range(1, res.n_robots):
        d_true = np.linalg.norm(res.truth[:, j - 1, :2] - res.truth[:, j, :2], axis=1)
        ok = np.isfinite(res.camera[:, j, 0])
        assert abs((res.camera[ok, j, 0] - d_true[ok]).std() - scenario.sensors.camera_range_std) < 0.01
    assert np.all(np.isnan(res.camera[:, 0]))  # the leader has no camera
    assert np.all(res.link_mode[:, 0] == LINK_NONE)
    assert np.all(res.gps_mode[:, 1:] == GPS_NONE)  # followers have no GPS by default
    assert np.all(np.isnan(res.gps[:, 1:]))


# ----------------------------------------------------------------- reproducible
def test_same_seed_gives_identical_arrays(scenario, runs):
    again = simulate(scenario, seed=3)
    ref = runs[3]
    for name in (
        "t",
        "truth",
        "estimate",
        "filtered",
        "covariance",
        "gps",
        "encoders",
        "camera",
        "gps_mode",
        "link_mode",
        "commands",
        "gps_nis",
        "camera_nis",
    ):
        assert np.array_equal(getattr(again, name), getattr(ref, name), equal_nan=True), name
    assert again.events == ref.events
    assert not np.array_equal(runs[4].truth, ref.truth)


def test_seed_defaults_to_the_scenario_seed(scenario):
    short = scenario.with_values({"simulation": {"duration": 5.0, "seed": 7}})
    a, b = simulate(short), simulate(short, seed=7)
    assert a.seed == 7 and np.array_equal(a.estimate, b.estimate)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seed(scenario, seed):
    with pytest.raises(ValueError, match="seed"):
        simulate(scenario, seed=seed)


def test_bad_scenario_object():
    with pytest.raises(ValueError, match="scenario"):
        simulate({"leader": {}})


# ----------------------------------------------------------------- switches
def _short(scenario, **changes):
    base = {"simulation": {"duration": 40.0}, "faults": []}
    for k, v in changes.items():
        base[k] = v
    return scenario.with_values(base)


def test_encoder_design_measurement_also_tracks(scenario):
    res = simulate(_short(scenario, estimator={"encoder_design": "measurement"}), seed=1)
    m = res.metrics()
    assert m["robots"]["leader"]["rmse_position_m"] < 0.35
    for name in res.followers:
        assert m["robots"][name]["distance_error_rmse_m"] < 0.3


def test_followers_with_gps(scenario):
    res = simulate(_short(scenario, followers={"gps": True}), seed=2)
    assert np.all(res.gps_mode[:, 1:] >= GPS_OK)
    assert np.isfinite(res.gps_nis[:, 1:]).sum() > 300
    assert np.isfinite(res.camera_nis[:, 1:]).sum() > 300


def test_number_of_followers_is_a_parameter(scenario):
    res = simulate(_short(scenario, followers={"count": 4}), seed=0)
    assert res.robots == ("leader", "follower_1", "follower_2", "follower_3", "follower_4")
    assert res.truth.shape[1] == 5
    assert res.metrics()["min_separation_m"] >= 0.5 * res.desired_distance


def test_controller_input_switch_changes_what_the_controller_sees(scenario):
    raw = simulate(_short(scenario, estimator={"controller_input": "raw"}), seed=5)
    filt = simulate(_short(scenario), seed=5)
    assert not np.array_equal(raw.commands, filt.commands)
    # the filtered estimate is smoother: smaller step-to-step heading-command jitter
    jitter = [np.abs(np.diff(r.commands[:, 0, 1])).mean() for r in (raw, filt)]
    assert jitter[1] < jitter[0]


def test_camera_loss_fault_stops_camera_updates(scenario):
    sc = _short(scenario, faults=[{"kind": "camera_loss", "robot": "follower_2", "start": 10.0, "end": 16.0}])
    res = simulate(sc, seed=0)
    w = _window(res.t, 10.0, 16.0)
    assert np.all(np.isnan(res.camera[w, 2])) and np.all(np.isnan(res.camera_nis[w, 2]))
    assert np.isfinite(res.camera_nis[w, 1]).any()  # follower 1 is not affected
    assert res.metrics()["robots"]["follower_2"]["distance_error_max_m"] < 1.5


def test_progress_callback_counts_every_step(scenario):
    sc = _short(scenario, simulation={"duration": 25.3})
    seen = []
    simulate(sc, seed=0, progress=seen.append)
    assert sum(seen) == sc.simulation.n_steps


def test_invalid_camera_readings_are_rejected_and_counted(scenario):
    """A narrow field of view (reliability case 12): readings outside it are skipped, counted, and
    the run stays finite; the followers keep their distance on the encoders and later readings."""
    sc = _short(scenario, sensors={"camera_field_of_view": math.radians(8.0)})
    res = simulate(sc, seed=3)
    rejected = res.events_of("measurement_rejected")
    assert rejected and all("camera" in e.detail for e in rejected)
    half = math.radians(4.0)
    outside = np.abs(res.camera[:, 1:, 1]) > half
    assert np.all(np.isnan(res.camera_nis[:, 1:][outside]))
    assert res.metrics()["event_counts"]["measurement_rejected"] == len(rejected) == outside.sum()
    assert np.isfinite(res.estimate).all()


def test_a_seed_sequence_seed_is_its_entropy_and_spawn_key(scenario):
    short = scenario.with_values({"simulation": {"duration": 3.0}})
    plain = simulate(short, seed=5)
    same = simulate(short, seed=np.random.SeedSequence(5))
    assert same.seed == 5 and same.spawn_key == () and np.array_equal(same.estimate, plain.estimate)
    child = np.random.SeedSequence(5).spawn(4)[2]
    run = simulate(short, seed=child)
    assert (run.seed, run.spawn_key) == (5, (2,))
    again = simulate(short, seed=np.random.SeedSequence(5, spawn_key=(2,)))
    assert np.array_equal(run.estimate, again.estimate) and np.array_equal(run.gps, again.gps, equal_nan=True)
    assert not np.array_equal(run.estimate, plain.estimate)
    # a SeedSequence that already spawned children still gives the run of its (entropy, key)
    used = np.random.SeedSequence(5, spawn_key=(2,))
    used.spawn(3)
    assert np.array_equal(simulate(short, seed=used).estimate, run.estimate)


@pytest.mark.parametrize("seed", [np.random.SeedSequence(), np.random.SeedSequence([1, 2]),
                                  np.random.SeedSequence(3, pool_size=8)])
def test_bad_seed_sequence(scenario, seed):
    with pytest.raises(ValueError, match="seed"):
        simulate(scenario, seed=seed)
