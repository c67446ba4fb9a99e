"""lfteach.montecarlo: a batch of runs through the same code as one run, with the same random streams."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from cli_checks import one_line_error
from safety_cases import BOTH_DEAF_AT_THE_TURN, CROSSING, DEAF_AT_THE_CROSSING, DEAF_BACK_AT_ITS_FOLLOWER

from lfteach import load_scenario, simulate
from lfteach import montecarlo as mc
from lfteach.result import EVENT_KINDS, LINK_DEAD_RECKONING

STATES = ("truth", "estimate", "filtered", "covariance", "commands", "gps", "encoders", "camera")
NIS = ("gps_nis", "camera_nis")
MODES = ("gps_mode", "link_mode")

# every mechanism in 14 s: a persistent GPS outage, a link loss into dead reckoning, a camera loss,
# random outages and dropped messages (more of both than by default)
FAULTY = {
    "simulation": {"duration": 14.0},
    "sensors": {"gps_outage_probability": 0.05, "comm_drop_probability": 0.1},
    "faults": [
        {"kind": "gps_outage", "robot": "leader", "start": 2.0, "end": 5.5},
        {"kind": "comm_loss", "robot": "follower_1", "start": 4.0, "end": 10.0},
        {"kind": "camera_loss", "robot": "follower_2", "start": 6.0, "end": 7.0},
    ],
}


@pytest.fixture(scope="module")
def faulty():
    return load_scenario().with_values(FAULTY)


@pytest.fixture(scope="module")
def batch(faulty):
    return mc.run(faulty, n_runs=6, seed=11)


def _spawned(seed, n, i):
    return np.random.SeedSequence(seed).spawn(n)[i]


def _assert_same_run(a, b, tol=1e-12):
    for name in STATES:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        np.testing.assert_allclose(x, y, rtol=tol, atol=tol, err_msg=name)
    for name in NIS:   # a NIS divides by S: compare relatively
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=tol, err_msg=name)
    for name in MODES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.events == b.events


@pytest.mark.parametrize("i", [0, 3, 5])
def test_run_i_of_the_batch_is_the_single_run_with_its_seed(batch, faulty, i):
    alone = simulate(faulty, seed=_spawned(11, 6, i))
    one = batch.run(i)
    assert (one.seed, one.spawn_key) == (alone.seed, alone.spawn_key) == (11, (i,))
    _assert_same_run(one, alone)
    assert np.array_equal(one.t, alone.t) and np.array_equal(one.path, alone.path)


def test_the_faulty_batch_meets_every_mechanism(batch):
    counts = dict(zip(EVENT_KINDS, batch.event_counts.sum(axis=0).tolist(), strict=True))
    for kind in ("gps_outage", "gps_outage_persistent", "gps_restored", "comm_lost", "comm_restored",
                 "fault_start", "fault_end"):
        assert counts[kind] > 0, kind
    assert (batch.link_mode == LINK_DEAD_RECKONING).any()
    assert np.isnan(batch.camera[:, batch.t.searchsorted(6.5), 2]).all()  # the camera loss


def test_followers_with_gps_and_raw_controller_input_also_match(faulty):
    sc = faulty.with_values({"followers": {"gps": True, "count": 3},
                             "estimator": {"controller_input": "raw", "gate_probability": 1.0}})
    res = mc.run(sc, n_runs=3, seed=4)
    assert res.robots == ("leader", "follower_1", "follower_2", "follower_3")
    for i in (0, 2):
        _assert_same_run(res.run(i), simulate(sc, seed=_spawned(4, 3, i)))
    assert np.isfinite(res.gps_nis[:, 1:, 1:]).any()


def test_followers_that_ignore_the_cross_covariances_also_match(faulty):
    # erratum 6 alone: the followers' camera through the generic ekf.update with the batch axis
    sc = faulty.with_values({"estimator": {"cross_covariance": "ignored"}})
    res = mc.run(sc, n_runs=4, seed=8)
    for i in (1, 3):
        _assert_same_run(res.run(i), simulate(sc, seed=_spawned(8, 4, i)))
    assert np.isfinite(res.camera_nis[:, 1:, 1:]).any()


def test_a_lone_leader_runs_too():
    sc = load_scenario().with_values({"simulation": {"duration": 3.0}, "followers": {"count": 0},
                                      "faults": []})
    res = mc.run(sc, n_runs=2, seed=0)
    _assert_same_run(res.run(1), simulate(sc, seed=_spawned(0, 2, 1)))


def test_without_random_processes_and_with_tiny_noise_every_run_is_the_same_run():
    # noise switched off (as far as a scenario allows: no random outages or drops, sensor and
    # initial noise a millionth of the defaults): the runs differ by no more than that noise
    quiet = load_scenario().with_values({
        "simulation": {"duration": 8.0},
        "sensors": {"gps_outage_probability": 0.0, "comm_drop_probability": 0.0, "gps_noise_std": 5e-7,
                    "encoder_noise_std": 5e-8, "camera_range_std": 5e-8, "camera_bearing_std": 1.7e-8},
        "estimator": {"initial_position_std": 5e-7, "initial_heading_std": 5e-8, "gate_probability": 1.0},
        "faults": [],
    })
    res = mc.run(quiet, n_runs=4, seed=3)
    for i in range(4):
        _assert_same_run(res.run(i), simulate(quiet, seed=_spawned(3, 4, i)))
    spread = np.abs(res.truth - res.truth[:1]).max()
    assert spread < 1e-4
    assert not res.event_counts[:, EVENT_KINDS.index("gps_outage")].any()


def test_error_statistics_of_the_batch_agree_with_serial_runs():
    # the batch's runs and serial runs with other seeds are samples of one distribution:
    # their mean RMS errors agree within 4 standard errors of the difference
    sc = load_scenario().with_values({"simulation": {"duration": 10.0}, "faults": []})
    n = 60
    res = mc.run(sc, n_runs=n, seed=1)
    err = np.hypot(*np.moveaxis(res.truth[..., :2] - res.estimate[..., :2], -1, 0))   # (runs, N, R)
    batch_rms = np.sqrt((err**2).mean(axis=1))                                       # (runs, R)
    serial_rms = np.array([
        np.sqrt((simulate(sc, seed=1000 + s).position_error() ** 2).mean(axis=0)) for s in range(n)
    ])
    diff = batch_rms.mean(axis=0) - serial_rms.mean(axis=0)
    se = np.sqrt(batch_rms.var(axis=0, ddof=1) / n + serial_rms.var(axis=0, ddof=1) / n)
    assert (np.abs(diff) < 4 * se).all(), (diff, se)
    assert (batch_rms.std(axis=0) > 0).all()  # the runs do differ


def test_event_counts_are_each_runs_metrics(batch):
    for i in range(batch.n_runs):
        counts = batch.run(i).metrics()["event_counts"]
        assert batch.event_counts[i].tolist() == [counts[k] for k in EVENT_KINDS]


def test_the_batch_logs_nothing(faulty, caplog):
    with caplog.at_level(logging.DEBUG, logger="lfteach"):
        mc.run(faulty, n_runs=2, seed=0)
    assert not caplog.records


def test_save_and_load_round_trip_without_pickle(batch, tmp_path):
    path = batch.save(tmp_path / "batch")
    assert path.name == "batch.npz"
    with np.load(path, allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)
    back = mc.load(path)
    assert back.n_runs == batch.n_runs and back.robots == batch.robots and back.seed == batch.seed
    for name in (*STATES, *NIS, *MODES, "event_counts", "event_value"):
        np.testing.assert_array_equal(getattr(back, name), getattr(batch, name), err_msg=name)
    assert back.run(2).events == batch.run(2).events
    with pytest.raises(ValueError, match="no such"):
        mc.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(ValueError, match="missing key"):
        mc.load(tmp_path / "other.npz")


def test_consistency_reports_the_verdicts_of_lfteach_consistency(batch):
    from lfteach.consistency import consistency_verdict, result_nees, result_nis

    rep = batch.consistency()
    json.dumps(rep)                               # plain JSON
    assert set(rep["nees"]) == set(batch.robots)
    assert set(rep["nis"]["gps"]) == {"leader"}
    assert set(rep["nis"]["camera"]) == {"follower_1", "follower_2"}
    assert rep["fault_windows"] == [[2.0, 5.5], [4.0, 10.0], [6.0, 7.0]]
    # the same numbers from the runs taken one by one (t = 0 left out of the NEES)
    runs = [batch.run(i) for i in range(batch.n_runs)]
    nees = result_nees(runs)[:, 1:, 1]
    v = consistency_verdict(nees, 3)
    assert rep["nees"]["follower_1"]["time_mean"] == pytest.approx(v.time_mean, rel=1e-9)
    assert rep["nees"]["follower_1"]["passed"] == v.passed
    cam = consistency_verdict(result_nis(runs, "camera")[:, :, 2], 2)
    assert rep["nis"]["camera"]["follower_2"]["share_in_band"] == pytest.approx(cam.share_in_band)
    assert set(rep["nees"]["leader"]["phases"]) == {"before", "during", "after", "nominal"}


def test_progress_bar_when_asked(faulty, capsys):
    mc.run(faulty.with_values({"simulation": {"duration": 1.0}}), n_runs=2, seed=0, progress=True)
    assert "2 runs:" in capsys.readouterr().err     # tqdm's bar (cleared when done)
    mc.run(faulty.with_values({"simulation": {"duration": 1.0}}), n_runs=2, seed=0, progress=False)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_runs": 0}, "n_runs"),
        ({"n_runs": 2.5}, "n_runs"),
        ({"seed": -1}, "seed"),
        ({"seed": np.random.SeedSequence(1)}, "seed"),
        ({"progress": "yes"}, "progress"),
        ({"scenario": {"leader": {}}}, "scenario"),
        ({"scenario": load_scenario().with_values({"estimator": {"encoder_design": "measurement"}})},
         r"\[estimator\] encoder_design"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    kwargs = {"n_runs": 2, **kwargs}
    with pytest.raises(ValueError, match=field):
        mc.run(**kwargs)


def test_run_index_is_checked(batch):
    with pytest.raises(ValueError, match="run index"):
        batch.run(6)
    assert batch.run(-1).spawn_key == (5,)


# ------------------------------------------------------------------ figure and command line

SHORT = """
[simulation]
duration = 6.0   # s

[[faults]]
kind = "gps_outage"
robot = "leader"
start = 2.0
end = 4.5
"""


def test_plot_consistency_draws_the_run_averages_and_their_bands(batch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfteach.consistency import average_over_runs, chi2_band
    from lfteach.plotting import plot_consistency

    fig = plot_consistency(batch)
    try:
        ax_nees, ax_nis = fig.axes[:2]
        lines = {ln.get_gid(): ln for ln in ax_nees.lines + ax_nis.lines if ln.get_gid()}
        nees = batch.nees()
        for i, name in enumerate(batch.robots):
            y = lines[f"nees:{name}"].get_ydata()
            np.testing.assert_allclose(y[1:], average_over_runs(nees[:, 1:, i]))
            assert np.isnan(y[0])
        np.testing.assert_allclose(lines["nis:camera:follower_2"].get_ydata(),
                                   average_over_runs(batch.camera_nis[:, :, 2]))
        assert "nis:gps:follower_1" not in lines and "nis:gps:leader" in lines
        band = [p for p in ax_nees.patches if p.get_gid() == "nees_band"]
        assert len(band) == 1
        lo, hi = band[0].get_y(), band[0].get_y() + band[0].get_height()
        np.testing.assert_allclose([lo, hi], chi2_band(3, batch.n_runs))
        faults = [p for p in ax_nis.patches if p.get_gid() == "fault"]
        assert len(faults) == 3
    finally:
        plt.close(fig)
    with pytest.raises(ValueError, match="mc_result"):
        plot_consistency(batch.run(0))


@pytest.fixture()
def short_file(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


def test_cli_montecarlo_writes_the_verdicts_and_the_figure(tmp_path, short_file, capsys):
    from lfteach.cli import main

    out = tmp_path / "mc"
    assert main(["montecarlo", str(short_file), "--runs", "8", "--seed", "3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for needle in ("8 runs", "NEES", "NIS gps", "NIS camera", "follower_2", "montecarlo.json",
                   "nees_nis.png"):
        assert needle in printed, needle
    data = json.loads((out / "montecarlo.json").read_text())
    assert (data["n_runs"], data["seed"], data["robots"]) == (8, 3, ["leader", "follower_1", "follower_2"])
    # the same numbers as the API with the same seed
    ref = mc.run(load_scenario(short_file), n_runs=8, seed=3).consistency()
    assert data["nees"]["leader"]["time_mean"] == pytest.approx(ref["nees"]["leader"]["time_mean"])
    assert data["nis"]["camera"]["follower_1"]["passed"] == ref["nis"]["camera"]["follower_1"]["passed"]
    assert data["nees"]["leader"]["phases"]["during"]["n_steps"] == 25
    assert data["runs_with_event"]["gps_outage_persistent"] == 8
    assert (out / "nees_nis.png").stat().st_size > 10_000
    argv = ["montecarlo", str(short_file), "--runs", "2", "--out", str(tmp_path / "np"), "--no-plots"]
    assert main(argv) == 0
    assert not (tmp_path / "np" / "nees_nis.png").exists()


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--runs", "0"], ("--runs", ">= 1")),
        (["--runs", "many"], ("--runs",)),
        (["--seed", "-2"], ("--seed",)),
        (["--bogus"], ("--bogus",)),
    ],
)
def test_cli_montecarlo_refuses_bad_arguments_in_one_line(argv, needles, capsys):
    from lfteach.cli import main

    assert main(["montecarlo", *argv]) == 2
    one_line_error(capsys, *needles)


def test_cli_montecarlo_refuses_design_b_and_an_unwritable_folder(tmp_path, capsys):
    from lfteach.cli import main

    b = tmp_path / "b.toml"
    b.write_text('[estimator]\nencoder_design = "measurement"\n[simulation]\nduration = 1.0\n')
    assert main(["montecarlo", str(b), "--runs", "2", "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "encoder_design")
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["montecarlo", "--runs", "2", "--out", str(blocker)]) == 2
    one_line_error(capsys, "--out")


# the leader giving way at the figure eight's crossing, followers stepping aside, a deaf robot holding its
# follower, a deaf follower stepping aside by its camera's track (tests/safety_cases.py)
@pytest.mark.parametrize("case", [CROSSING, DEAF_AT_THE_CROSSING, BOTH_DEAF_AT_THE_TURN,
                                  DEAF_BACK_AT_ITS_FOLLOWER],
                         ids=["crossing", "deaf-at-the-crossing", "both-deaf-at-the-turn", "deaf-back"])
def test_giving_way_and_stepping_aside_run_the_same_in_a_batch(case):
    sc = load_scenario().with_values(case)
    batch = mc.run(sc, n_runs=3, seed=4)
    counts = dict(zip(EVENT_KINDS, batch.event_counts.sum(axis=0).tolist(), strict=True))
    assert counts["giving_way"] > 0 and counts["giving_way_ended"] > 0
    for i in (0, 2):
        _assert_same_run(batch.run(i), simulate(sc, seed=_spawned(4, 3, i)))
