"""A learner's progress (issue 17): real checks recorded in a course folder, and read back by the CLI.

Each test works in a fresh course folder made by :func:`lfteach.coursefolder.prepare_course`,
from its ``exercises/`` folder, as a notebook's kernel does; the checks are the course's own,
tagged here with :func:`lfteach.progress.exercise` (``tools/tag_exercises.py`` tags them in
the modules; ``tests/test_progress_tags.py`` holds the two in sync).
"""

from __future__ import annotations

import importlib.metadata
import inspect
import json
import os
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from cli_checks import one_line_error

import lfteach.exercises.kinematics as kinematics
from lfteach import progress
from lfteach.cli import main
from lfteach.course import COURSE
from lfteach.coursefolder import COURSE_ENV, RECORD, course_source, prepare_course
from lfteach.exercises import Feedback
from lfteach.kinematics import body_to_wheel
from lfteach.progress import PROGRESS_FILE, exercise, listed_exercises, read_records, record

ROOT = progress.Path(__file__).resolve().parents[1]
#: The check itself, without the tag tools/tag_exercises.py may have put on it (that would record too).
UNTAGGED = inspect.unwrap(kinematics.check_body_to_wheel)


@pytest.fixture(autouse=True)
def fresh_process_state(monkeypatch):
    """Each test is a new kernel: no warning given yet, no progress file looked over."""
    monkeypatch.setattr(progress, "_WARNED", set())
    monkeypatch.setattr(progress, "_LOOKED_OVER", set())
    monkeypatch.delenv(COURSE_ENV, raising=False)


@pytest.fixture
def course(tmp_path, monkeypatch):
    """A course folder as `lfteach lab` makes it; the current folder is its exercises/ (a kernel's)."""
    folder = tmp_path / "course"
    prepare_course(folder)
    monkeypatch.chdir(folder / "exercises")
    return folder


def todo(v, omega, wheel_radius, wheel_base):
    raise NotImplementedError


def swapped(v, omega, wheel_radius, wheel_base):
    return body_to_wheel(v, -omega, wheel_radius, wheel_base)


def progress_json(capsys, *argv) -> dict:
    capsys.readouterr()
    assert main(["progress", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def notebook(report: dict, number: str) -> dict:
    (nb,) = [nb for nb in report["notebooks"] if nb["notebook"] == number]
    return nb


def test_a_real_check_round_trips_into_the_file_and_out_of_lfteach_progress_json(course, capsys):
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    n_listed = len(listed_exercises(course / "solutions" / "01-kinematics.ipynb"))

    fb = check(todo)
    assert fb.status == "not attempted"
    report = progress_json(capsys)
    ex1 = notebook(report, "01")["exercises"][0]
    assert (ex1["status"], ex1["runs"], ex1["last_mistake"]) == ("not attempted", 1, None)

    fb = check(swapped)
    assert fb == UNTAGGED(swapped)          # the feedback, unchanged
    assert fb.status == "incorrect" and "left and right are swapped" in fb.message
    records, skipped = read_records(course / PROGRESS_FILE)
    assert skipped == 0 and [r["status"] for r in records] == ["not attempted", "incorrect"]
    last = records[-1]
    assert (last["notebook"], last["exercise"], last["check"], last["folder"]) == (
        "01", 1, "check_body_to_wheel", "exercises")
    assert last["message"].startswith("for (") and last["mistake"].startswith("left and right are swapped")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d[+-]\d\d:\d\d", last["time"])

    report = progress_json(capsys)
    nb = notebook(report, "01")
    assert (nb["passed"], nb["total"], nb["started"], nb["finished"]) == (0, n_listed, True, False)
    assert nb["exercises"][0]["status"] == "wrong"
    assert nb["exercises"][0]["last_mistake"].startswith("left and right are swapped")
    assert report["next"]["notebook"] == "01" and report["next"]["exercise"] == 1
    assert report["checks"] == 2 and report["skipped_lines"] == 0

    assert check(body_to_wheel).ok
    report = progress_json(capsys)
    nb = notebook(report, "01")
    assert nb["passed"] == 1 and nb["exercises"][0]["status"] == "passed"
    assert nb["exercises"][0]["last_mistake"] is None and nb["exercises"][0]["runs"] == 3
    assert (report["next"]["notebook"], report["next"]["exercise"]) == ("01", 2)
    assert report["next"]["path"] == "exercises/01-kinematics.ipynb" and report["next"]["in_course_folder"]

    assert main(["progress"]) == 0
    table = capsys.readouterr().out
    assert re.search(rf"^01 Kinematics of a differential drive\s+1/{n_listed}\s*$", table, re.M), table
    assert "next: open exercises/01-kinematics.ipynb, exercise 2" in table


def test_a_wrong_answer_with_no_named_mistake_shows_what_failed(course, capsys):
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    check(lambda *a: (1.0, 2.0))
    ex1 = notebook(progress_json(capsys), "01")["exercises"][0]
    assert ex1["status"] == "wrong" and ex1["last_mistake"].startswith("for (")
    assert main(["progress"]) == 0
    assert re.search(r"^   exercise 1 +wrong: for \(", capsys.readouterr().out, re.M)


def test_a_check_records_once_even_when_it_calls_another_or_is_tagged_twice(course):
    inner = exercise("01", 2)(kinematics.check_body_to_wheel)

    @exercise("01", 1)
    def outer(fn):
        return inner(fn)

    outer(body_to_wheel)
    retagged = exercise("01", 3)(exercise("01", 4)(kinematics.check_body_to_wheel))
    assert retagged.lfteach_exercise == ("01", 3)
    retagged(body_to_wheel)
    records, _ = read_records(course / PROGRESS_FILE)
    assert [(r["exercise"], r["status"]) for r in records] == [(1, "correct"), (3, "correct")]


def test_a_bad_tag_is_refused_when_the_module_is_imported():
    with pytest.raises(ValueError, match="lesson must be one of"):
        exercise("99", 1)
    with pytest.raises(ValueError, match="number must be"):
        exercise("01", 0)


_WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from lfteach.exercises import Feedback
    from lfteach.progress import exercise

    go, who, n = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])

    @exercise("01", 1)
    def check(i):
        return Feedback("incorrect", "race", f"case {who} {i}\\n" + "a long named mistake " * 12)

    while not go.exists():
        time.sleep(0.002)
    for i in range(n):
        check(i)
""")


def test_two_processes_recording_at_once_lose_no_record(course, tmp_path):
    go, n = tmp_path / "go", 400
    env = {k: v for k, v in os.environ.items() if k != COURSE_ENV}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER, str(go), who, str(n)],
                                cwd=course / "exercises", env=env, stderr=subprocess.PIPE, text=True)
               for who in ("A", "B")]
    time.sleep(1.5)  # both importing, then waiting for the start
    go.touch()
    for w in writers:
        _, err = w.communicate(timeout=120)
        assert w.returncode == 0 and err == "", err
    records, skipped = read_records(course / PROGRESS_FILE)
    assert skipped == 0
    got = sorted(r["message"] for r in records)
    assert got == sorted(f"case {who} {i}" for who in "AB" for i in range(n))


def test_a_damaged_progress_file_gives_one_warning_and_the_feedback_as_usual(course, capsys):
    path = course / PROGRESS_FILE
    good = json.dumps({"v": 1, "notebook": "01", "exercise": 2, "status": "correct", "folder": "exercises"})
    cut_short = b'{"notebook": "01", "exer'
    path.write_bytes(b"not json\n" + good.encode() + b"\n\xff\xfe\x00binary\n[1, 2]\n" + cut_short)
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    capsys.readouterr()
    fb = check(swapped)
    assert fb.status == "incorrect" and "left and right are swapped" in fb.message
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged line" in err[0] and str(path) in err[0], err
    assert check(body_to_wheel).ok
    assert capsys.readouterr().err == ""                              # once per kernel
    records, skipped = read_records(path)
    assert skipped == 4                                               # the line cut short is one of them
    assert [(r["exercise"], r["status"]) for r in records] == [
        (2, "correct"), (1, "incorrect"), (1, "correct")]

    assert main(["progress"]) == 0
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and "4 damaged line(s) skipped" in err
    assert re.search(r"^01 Kinematics of a differential drive\s+2/", out, re.M)


def test_an_unwritable_progress_file_gives_one_warning_and_the_feedback_as_usual(course, capsys):
    (course / PROGRESS_FILE).mkdir()                                  # a folder where the file should be
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    capsys.readouterr()
    fb = check(swapped)
    assert fb == UNTAGGED(swapped)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not being recorded" in err[0] and PROGRESS_FILE in err[0], err
    assert check(body_to_wheel).ok and capsys.readouterr().err == ""
    assert main(["progress"]) == 2
    one_line_error(capsys, "cannot read", PROGRESS_FILE)


def test_an_unwritable_course_folder_gives_one_warning_and_the_feedback_as_usual(course, capsys, monkeypatch):
    real_open = os.open

    def refuse(path, flags, *args, **kwargs):
        if str(path).endswith(PROGRESS_FILE):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(progress.os, "open", refuse)
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    capsys.readouterr()
    for _ in range(3):
        assert check(body_to_wheel).ok
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Permission denied" in err[0] and "the checks work as usual" in err[0], err


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_course_folder_really(course, capsys):
    course.chmod(0o555)
    try:
        assert exercise("01", 1)(kinematics.check_body_to_wheel)(body_to_wheel).ok
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not being recorded" in err[0]
    finally:
        course.chmod(0o755)


def _pass_all(folder, numbers, status="correct"):
    report = progress.progress_report(folder)
    for nb in report["notebooks"]:
        if nb["notebook"] in numbers:
            for ex in nb["exercises"]:
                record(nb["notebook"], ex["exercise"], Feedback(status, "x", "ok"), folder=folder)


def test_the_next_notebook_is_the_first_in_course_order_with_an_unfinished_exercise(course, capsys):
    with_exercises = [nb["notebook"] for nb in progress.progress_report(course)["notebooks"]]
    assert with_exercises == [les.number for les in COURSE if les.number in with_exercises]  # course order
    first, second, third = with_exercises[:3]
    _pass_all(course, {first, third})
    record(second, 2, Feedback("incorrect", "x", "what failed\nthe sign is flipped"), folder=course)
    report = progress_json(capsys)
    assert (report["next"]["notebook"], report["next"]["exercise"]) == (second, 1)
    assert notebook(report, first)["finished"] and notebook(report, third)["finished"]
    assert notebook(report, second)["exercises"][1]["last_mistake"] == "the sign is flipped"

    _pass_all(course, {second})
    assert progress_json(capsys)["next"]["notebook"] == with_exercises[3]
    _pass_all(course, set(with_exercises))
    report = progress_json(capsys)
    assert report["next"] is None and all(nb["finished"] for nb in report["notebooks"])
    assert main(["progress"]) == 0
    assert "next: every exercise of the course is done" in capsys.readouterr().out


def test_a_lettered_notebook_comes_where_the_course_map_puts_it(course, capsys, monkeypatch):
    lettered = [les for les in COURSE if not les.number.isdigit()]
    if not lettered or not (course / "solutions" / f"{lettered[0].slug}.ipynb").exists():
        pytest.skip("no lettered notebook in the course yet")
    les = lettered[0]
    before = [x.number for x in COURSE[: COURSE.index(les)]]
    _pass_all(course, set(before))
    report = progress_json(capsys)
    assert report["next"]["notebook"] == les.number                   # "02b" before "03", never "2" or last


def test_checks_run_in_the_solutions_folder_are_not_counted(course, capsys, monkeypatch):
    monkeypatch.chdir(course / "solutions")
    exercise("01", 1)(kinematics.check_body_to_wheel)(body_to_wheel)
    (rec,), _ = read_records(course / PROGRESS_FILE)
    assert rec["folder"] == "solutions"
    report = progress_json(capsys)
    assert report["checks"] == 0 and report["not_counted"] == 1
    assert notebook(report, "01")["passed"] == 0


def test_no_course_folder_no_record_and_no_word(tmp_path, monkeypatch, capsys):
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    monkeypatch.chdir(tmp_path)
    assert check(swapped).status == "incorrect"
    monkeypatch.chdir(ROOT / "notebooks" / "solutions")                # where nbval runs the notebooks
    assert check(body_to_wheel).ok
    assert capsys.readouterr() == ("", "")
    assert list(tmp_path.rglob(PROGRESS_FILE)) == [] and not (ROOT / PROGRESS_FILE).exists()
    assert not (ROOT / "notebooks" / PROGRESS_FILE).exists()


def test_the_environment_variable_of_lfteach_lab_finds_the_folder_from_deep_inside_only(course, tmp_path,
                                                                                      monkeypatch):
    check = exercise("01", 1)(kinematics.check_body_to_wheel)
    deep = course / "exercises" / "a" / "b" / "c" / "d"
    deep.mkdir(parents=True)
    monkeypatch.chdir(deep)
    check(body_to_wheel)                                               # more than 3 levels down: not found
    assert not (course / PROGRESS_FILE).exists()
    monkeypatch.setenv(COURSE_ENV, str(course))
    check(body_to_wheel)
    (rec,), _ = read_records(course / PROGRESS_FILE)
    assert rec["folder"] == "exercises/a/b/c/d"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)                                       # outside the named folder: nothing
    check(body_to_wheel)
    assert len(read_records(course / PROGRESS_FILE)[0]) == 1


def test_lab_names_the_course_folder_for_its_kernels(tmp_path, capsys):
    assert main(["lab", "--dir", str(tmp_path / "c"), "--dry-run"]) == 0
    cmd = capsys.readouterr().out.strip().splitlines()[-1]
    assert f"{COURSE_ENV}={tmp_path.resolve() / 'c'} " in cmd


def test_progress_finds_the_folder_and_says_so_in_one_line_when_it_cannot(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["progress"]) == 2
    one_line_error(capsys, "no course folder", "--dir")
    assert main(["progress", "--dir", str(tmp_path)]) == 2
    one_line_error(capsys, "not a course folder", RECORD)
    assert main(["progress", "--dir", str(tmp_path / "nope")]) == 2
    one_line_error(capsys, "no such folder")
    prepare_course(tmp_path / "lfteach-course")                        # where `lfteach lab` puts it
    assert main(["progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["course_folder"] == "lfteach-course"


def test_progress_reset_asks_unless_yes(course, capsys, monkeypatch):
    record("01", 1, Feedback("correct", "x", "ok"), folder=course)
    path = course / PROGRESS_FILE
    answers = iter(["n", "yes"])
    monkeypatch.setattr("builtins.input", lambda prompt: next(answers))
    assert main(["progress", "--reset"]) == 1 and path.exists()
    assert "not reset" in capsys.readouterr().err
    assert main(["progress", "--reset"]) == 0 and not path.exists()
    assert "removed" in capsys.readouterr().out

    def no_questions(prompt):
        raise AssertionError("asked although --yes")

    record("01", 1, Feedback("correct", "x", "ok"), folder=course)
    monkeypatch.setattr("builtins.input", no_questions)
    assert main(["progress", "--reset", "--yes", "--dir", str(course)]) == 0 and not path.exists()
    assert main(["progress", "--reset", "--yes"]) == 0
    assert "nothing to reset" in capsys.readouterr().out

    def eof(prompt):
        raise EOFError

    record("01", 1, Feedback("correct", "x", "ok"), folder=course)
    monkeypatch.setattr("builtins.input", eof)                        # no terminal to answer: not reset
    assert main(["progress", "--reset"]) == 1 and path.exists()
    capsys.readouterr()
    assert main(["progress", "--yes"]) == 2
    one_line_error(capsys, "--yes goes with --reset")
    assert main(["progress", "--json", "--reset"]) == 2
    one_line_error(capsys, "not allowed with")


@pytest.mark.parametrize("command", ["progress", "info"])
def test_help_explains_every_option(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    from lfteach.cli import build_parser

    (sub,) = [a for a in build_parser()._subparsers._group_actions[0].choices.values()
              if a.prog.endswith(f" {command}")]
    for action in sub._actions:
        for flag in action.option_strings:
            assert flag in text
        assert action.help and action.help.split()[0] in text


def _info_lines(text: str) -> dict[str, str]:
    rows = [re.split(r"\s{2,}", line, maxsplit=1) for line in text.strip().splitlines()]
    assert all(len(r) == 2 for r in rows), rows
    return dict(rows)


def test_info_prints_the_versions_and_the_course_folder(course, capsys, monkeypatch):
    monkeypatch.setattr(progress, "SETUP_PACKAGES", (*progress.SETUP_PACKAGES, "no-such-package-lfteach"))
    assert main(["info"]) == 0
    info = _info_lines(capsys.readouterr().out)
    import lfteach

    assert info["lfteach"].split()[0] == lfteach.__version__
    assert info["Python"].split()[0] == ".".join(map(str, sys.version_info[:3]))
    for name in ("numpy", "matplotlib", "ipywidgets", "jupyterlab", "filterpy", "nbval"):
        assert info[name] == importlib.metadata.version(name)
    assert info["no-such-package-lfteach"] == "not installed"
    assert info["course folder"] == str(course.resolve())
    assert info["course copy"].startswith("up to date with the installed lfteach")

    assert main(["info", "--json", "--dir", str(course)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["packages"]["numpy"] == np.__version__ and report["course_copy"]["status"] == "up to date"


def test_info_says_when_the_course_copy_is_older_than_the_installed_lfteach(course, capsys):
    rec = json.loads((course / RECORD).read_text())
    name = "solutions/01-kinematics.ipynb"
    rec["files"][name] = "0" * 64                                     # what an older lfteach wrote
    del rec["files"]["exercises/01-kinematics.ipynb"]                 # a notebook it did not have
    (course / RECORD).write_text(json.dumps(rec))
    assert main(["info", "--json"]) == 0
    copy = json.loads(capsys.readouterr().out)["course_copy"]
    assert copy["status"] == "older" and copy["changed"] == [name]
    assert copy["new"] == ["exercises/01-kinematics.ipynb"]
    assert main(["info"]) == 0
    line = _info_lines(capsys.readouterr().out)["course copy"]
    assert line.startswith("older than the installed lfteach") and "lfteach lab --dir" in line
    assert set(course_source().files) >= {name}

    (course / RECORD).write_text("{damaged")
    assert main(["info"]) == 0
    assert _info_lines(capsys.readouterr().out)["course copy"].startswith("unknown")


def test_info_outside_a_course_folder_says_none_found(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["info"]) == 0
    info = _info_lines(capsys.readouterr().out)
    assert info["course folder"].startswith("none found") and info["course copy"] == "-"


def test_show_progress_and_show_setup_are_one_call_each(course, capsys):
    progress.show_progress()
    out = capsys.readouterr().out
    assert out.startswith(f"progress in {course.resolve()}: no checks run yet")
    progress.show_setup()
    assert _info_lines(capsys.readouterr().out)["course folder"] == str(course.resolve())
