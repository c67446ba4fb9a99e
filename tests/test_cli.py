"""The ``lfteach`` command: what it writes, what it prints, how it refuses bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from cli_checks import one_line_error

from lfteach import load_result, load_scenario, simulate
from lfteach.cli import build_parser, main

SHORT = """
[simulation]
duration = 20.0   # s
"""


@pytest.fixture()
def short_file(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


def test_run_writes_metrics_result_and_prints_a_summary(tmp_path, short_file, capsys):
    out = tmp_path / "out"
    assert main(["run", str(short_file), "--seed", "4", "--out", str(out), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    for name in ("leader", "follower_1", "follower_2"):
        assert name in printed
    metrics = json.loads((out / "metrics.json").read_text())
    for name in ("leader", "follower_1", "follower_2"):
        for key in (
            "rmse_position_m",
            "rmse_position_filtered_m",
            "rmse_heading_rad",
            "max_position_error_m",
        ):
            assert isinstance(metrics["robots"][name][key], float)
    for name in ("follower_1", "follower_2"):
        assert {"distance_error_rmse_m", "distance_error_max_m"} <= set(metrics["robots"][name])
    assert "event_counts" in metrics and isinstance(metrics["events"], list)
    # the files hold the same run as the API with the same seed
    res = load_result(out / "result.npz")
    ref = simulate(load_scenario(short_file), seed=4)
    assert np.array_equal(res.estimate, ref.estimate)
    assert (
        metrics["robots"]["leader"]["rmse_position_m"] == ref.metrics()["robots"]["leader"]["rmse_position_m"]
    )
    assert not list(out.glob("*.png"))


def test_run_writes_the_four_figures(tmp_path, short_file):
    out = tmp_path / "figs"
    assert main(["run", str(short_file), "--out", str(out)]) == 0
    names = sorted(p.stem for p in out.glob("*.png"))
    assert names == ["following_distance", "lowpass_zoom", "position_errors", "trajectories"]
    assert all(p.stat().st_size > 10_000 for p in out.glob("*.png"))


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("[leader]\nsped = 1.0\n", ["bad.toml", "sped", "speed"]),
        ("[sensors]\ngps_noise_std = -1.0\n", ["bad.toml", "gps_noise_std"]),
        ('[sensors]\ngps_noise_std = "big"\n', ["bad.toml", "gps_noise_std"]),
        (
            '[[faults]]\nkind = "comm_loss"\nrobot = "follower_7"\nstart = 1.0\nend = 2.0\n',
            ["bad.toml", "follower_7"],
        ),
        ('[leader]\npath = "no_such_path.csv"\n', ["bad.toml", "path", "no_such_path.csv"]),
        ("[leader\n", ["bad.toml"]),
    ],
)
def test_bad_scenario_file_is_one_line_and_exit_2(tmp_path, capsys, text, needles):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["run", str(bad), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    one_line_error(capsys, *needles)
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_missing_scenario_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    one_line_error(capsys, "nope.toml")


@pytest.mark.parametrize(
    "argv", [["run", "--seed", "-1"], ["run", "--seed", "x"], ["run", "--bogus"], ["fly"], []]
)
def test_bad_arguments_are_one_line_and_exit_2(capsys, argv):
    assert main(argv) == 2
    one_line_error(capsys, "lfteach")


def test_out_that_is_a_file(tmp_path, short_file, capsys):
    f = tmp_path / "taken"
    f.write_text("x")
    assert main(["run", str(short_file), "--out", str(f), "--no-plots"]) == 2
    one_line_error(capsys, "--out", "taken")


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    run = next(
        a for a in build_parser()._subparsers._group_actions[0].choices.values() if a.prog.endswith("run")
    )
    for action in run._actions:
        for flag in action.option_strings:
            assert flag in text
        if action.help:
            assert action.help.split()[0] in text
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "run" in capsys.readouterr().out


def test_scenario_command_prints_the_default(tmp_path, capsys):
    assert main(["scenario"]) == 0
    text = capsys.readouterr().out
    assert "[simulation]" in text and "gps_noise_std" in text
    p = tmp_path / "mine.toml"
    p.write_text(text)
    assert load_scenario(p).to_dict() == load_scenario().to_dict()


def test_console_script_runs_without_traceback(tmp_path):
    """The installed module entry point: bad input gives exit 2 and one stderr line."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\ndt = 0\n")
    proc = subprocess.run(
        [sys.executable, "-m", "lfteach", "run", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "dt" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_reader_that_goes_away_ends_the_output_quietly(tmp_path):
    """``lfteach scenario | head -0``: the pipe is closed before the command writes. No traceback of a
    BrokenPipeError (nor of the interpreter's last flush), and the exit code says it did not finish."""
    proc = subprocess.Popen([sys.executable, "-m", "lfteach", "scenario"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    proc.stdout.close()                       # the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err

def test_run_messages_progress_and_quiet(tmp_path, capsys):
    """Monitor messages reach stderr as ``lfteach: ...`` lines unless --quiet; --progress draws a bar."""
    import logging

    handlers = list(logging.getLogger("lfteach").handlers)  # the library's NullHandler
    p = tmp_path / "lossy.toml"
    p.write_text(
        "[simulation]\nduration = 12.0\n"
        '[[faults]]\nkind = "comm_loss"\nrobot = "follower_1"\nstart = 2.0\nend = 9.0\n'
    )
    assert main(["run", str(p), "--out", str(tmp_path / "a"), "--no-plots", "--progress"]) == 0
    err = capsys.readouterr().err
    assert "lfteach: follower_1: communication lost" in err
    assert "lfteach: follower_1: communication restored" in err
    assert "simulating" in err                      # the tqdm bar
    assert main(["run", str(p), "--out", str(tmp_path / "b"), "--no-plots", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert logging.getLogger("lfteach").handlers == handlers   # nothing left behind, nothing taken away


# `lfteach lab` (the course copied into a folder of the learner's): tests/test_coursefolder.py


# ----------------------------------------------------------------- nothing lost (atomic outputs)
def _no_work(*args, **kwargs):
    raise AssertionError("the simulation started although the output folder is unusable")


@pytest.mark.parametrize("command", ["run", "montecarlo"])
def test_unwritable_out_folder_is_refused_before_any_work(tmp_path, short_file, capsys, monkeypatch, command):
    import lfteach.montecarlo
    import lfteach.sim

    monkeypatch.setattr(lfteach.sim, "simulate", _no_work)
    monkeypatch.setattr(lfteach.montecarlo, "run", _no_work)
    # /proc/self is a folder nobody, not even root, can create a file in
    assert main([command, str(short_file), "--out", "/proc/self", "--no-plots"]) == 2
    one_line_error(capsys, "--out /proc/self", "cannot write")
    assert main([command, str(short_file), "--out", "/proc/self/new/folder", "--no-plots"]) == 2
    one_line_error(capsys, "--out /proc/self/new/folder")


def _run_twice_with_a_failing_second_save(tmp_path, short_file, monkeypatch, fail):
    """Run once (good files), then again with ``fail`` patched in; return (out folder, old bytes)."""
    out = tmp_path / "out"
    assert main(["run", str(short_file), "--out", str(out), "--no-plots", "--seed", "1"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(before) == ["metrics.json", "result.npz"]
    fail(monkeypatch)
    return out, before


def test_a_full_disk_leaves_the_previous_files_whole(tmp_path, short_file, capsys, monkeypatch):
    import errno

    import lfteach._io

    def fail(mp):
        def full(fd):
            raise OSError(errno.ENOSPC, "No space left on device")

        mp.setattr(lfteach._io.os, "fsync", full)

    out, before = _run_twice_with_a_failing_second_save(tmp_path, short_file, monkeypatch, fail)
    capsys.readouterr()
    assert main(["run", str(short_file), "--out", str(out), "--no-plots", "--seed", "2"]) == 2
    one_line_error(capsys, "No space left on device")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before   # untouched, no temporary files


def test_an_interrupted_save_leaves_no_truncated_result(tmp_path, short_file, capsys, monkeypatch):
    import lfteach.result

    def fail(mp):
        real = np.savez_compressed

        def interrupted(file, **arrays):
            real(file, **arrays)
            file.truncate(file.tell() // 2)       # half the archive is on disk...
            raise KeyboardInterrupt                # ... when the learner presses Ctrl-C

        mp.setattr(lfteach.result.np, "savez_compressed", interrupted)

    out, before = _run_twice_with_a_failing_second_save(tmp_path, short_file, monkeypatch, fail)
    capsys.readouterr()
    assert main(["run", str(short_file), "--out", str(out), "--no-plots", "--seed", "2"]) == 130
    assert capsys.readouterr().err.strip() == "lfteach: interrupted"
    files = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(files) == ["metrics.json", "result.npz"]            # no .part file left
    assert files["result.npz"] == before["result.npz"]                 # the old result, whole
    assert load_result(out / "result.npz").seed == 1
    assert json.loads(files["metrics.json"])                           # the new metrics, whole


def test_outputs_are_written_with_the_usual_file_mode(tmp_path, short_file):
    import os

    out = tmp_path / "mode"
    assert main(["run", str(short_file), "--out", str(out)]) == 0
    umask = os.umask(0)
    os.umask(umask)
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert len(modes) == 6 and set(modes.values()) == {0o666 & ~umask}


def test_montecarlo_on_a_full_disk_leaves_nothing_behind(tmp_path, short_file, capsys, monkeypatch):
    import errno

    import lfteach._io

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(lfteach._io.os, "fsync", full)
    out = tmp_path / "mc"
    assert main(["montecarlo", str(short_file), "--runs", "2", "--out", str(out), "--no-progress"]) == 2
    one_line_error(capsys, "No space left on device")
    assert list(out.iterdir()) == []
