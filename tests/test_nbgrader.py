"""The course as an nbgrader course, through the real nbgrader (the ``instructor`` extra).

One round trip, in a throwaway course folder with throwaway Jupyter folders:
``lfteach course export --nbgrader``; ``nbgrader generate_assignment`` on the
command line for the graded assignment, and for all thirteen through
``nbgrader.apps.NbGraderAPI`` (the documented API behind formgrader's Generate
button: one process instead of thirteen, each of which spends seconds importing
nbgrader); every release notebook must be ``notebooks/exercises/`` cell for cell.
Then three submissions of one assignment go through ``nbgrader autograde`` and
the gradebook must hold full marks for the solution, nothing for the untouched
release, and exactly one lost point for one wrong answer.

nbgrader itself is only ever imported in the subprocesses.
"""

from __future__ import annotations

import ast
import copy
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from cli_checks import one_line_error

from lfteach import cli
from lfteach._exercisegen import cell_lines
from lfteach.course import COURSE
from lfteach.grading import POINTS_PER_EXERCISE, export_nbgrader

ROOT = Path(__file__).resolve().parents[1]
EXERCISES = ROOT / "notebooks" / "exercises"
ASSIGNMENTS = sorted(p.stem for p in (ROOT / "notebooks" / "solutions").glob("*.ipynb")
                     if not p.stem.startswith("00-"))
#: The graded round trip: the fastest notebook of the course to execute (benchmarks/README.md).
GRADED = "03-ekf-prediction"
#: One wrong but runnable answer: the sign of the Jacobian's d x / d theta entry flipped.
WRONG = ("exercise-1-answer", "-v * np.sin(theta) * dt", "v * np.sin(theta) * dt")

# Runs in the course folder: generate every assignment named in argv through the documented
# high-level API (with the course's nbgrader_config.py), print {"failed": {...}} and nbgrader's
# default and the course's GenerateAssignment.preprocessors (class names); then read one
# line {"db_url", "assignment", "students"} from stdin and print the gradebook's points per cell.
HELPER = r"""
import json, sys
from traitlets.config.loader import PyFileConfigLoader
from nbgrader.apps import NbGraderAPI
from nbgrader.api import Gradebook
from nbgrader.converters import GenerateAssignment

config = PyFileConfigLoader("nbgrader_config.py", path=".").load_config()
config.Exchange.root = sys.argv[1]
api = NbGraderAPI(config=config)
failed = {}
for name in sys.argv[2:]:
    result = api.generate_assignment(name)
    if not result["success"]:
        failed[name] = result.get("error", "") + result.get("log", "")
defaults = [c.__name__ for c in GenerateAssignment.class_traits()["preprocessors"].default()]
configured = [c.__name__ for c in config.GenerateAssignment.preprocessors]
print(json.dumps({"failed": failed, "defaults": defaults, "configured": configured}), flush=True)
ask = json.loads(sys.stdin.readline())
grades = {}
with Gradebook(ask["db_url"], course_id=ask["course_id"]) as gb:
    for student in ask["students"]:
        sub = gb.find_submission(ask["assignment"], student)
        nb = gb.find_submission_notebook(ask["assignment"], ask["assignment"], student)
        grades[student] = {
            "score": sub.score,
            "max_score": sub.max_score,
            "cells": {g.name: g.score for g in nb.grades},
        }
print(json.dumps(grades), flush=True)
"""


def _env(base: Path) -> dict:
    env = dict(os.environ)
    for name in ("JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR"):
        folder = base / name.lower()
        folder.mkdir()
        env[name] = str(folder)
    # nbgrader runs `alembic` from PATH when it creates a gradebook, and the kernel is `python`
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("JUPYTER_PATH", None)
    return env


def _nbgrader(*args, cwd: Path, env: dict) -> str:
    exe = Path(sys.executable).parent / "nbgrader"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "nbgrader"]
    done = subprocess.run([*cmd, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"nbgrader {' '.join(args)}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stderr


def _cells(path: Path) -> list[tuple[str, str]]:
    nb = json.loads(path.read_text())
    return [(c["cell_type"], "\n".join(cell_lines(c))) for c in nb["cells"]]


def _submission(release: dict, answers: dict, wrong=None) -> dict:
    """The release notebook with the solution typed into every answer cell (one of them wrongly)."""
    nb = copy.deepcopy(release)
    for cell in nb["cells"]:
        grade_id = cell["metadata"].get("nbgrader", {}).get("grade_id")
        if grade_id in answers:
            text = answers[grade_id]
            if wrong and grade_id == wrong[0]:
                assert text.count(wrong[1]) == 1, (wrong, text)
                text = text.replace(wrong[1], wrong[2])
            cell["source"] = text
    return nb


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """Export twice; generate all assignments (API) in one copy while the other goes
    through the command line: generate_assignment, three submissions, autograde."""
    base = tmp_path_factory.mktemp("nbgrader")
    env = _env(base)
    graded, every = base / "course", base / "course-api"
    assert cli.main(["course", "export", "--nbgrader", str(graded)]) == 0
    export_nbgrader(every)
    log = (base / "helper.log").open("w")  # a file, not a pipe: nbgrader logs a lot, a full pipe would block
    helper = subprocess.Popen(
        [sys.executable, "-c", HELPER, str(base / "exchange"), *ASSIGNMENTS],
        cwd=every, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, text=True,
    )  # fmt: skip
    try:
        _nbgrader("generate_assignment", GRADED, cwd=graded, env=env)
        release_path = graded / "release" / GRADED / f"{GRADED}.ipynb"
        release = json.loads(release_path.read_text())
        source = json.loads((graded / "source" / GRADED / f"{GRADED}.ipynb").read_text())
        answers = {
            c["metadata"]["nbgrader"]["grade_id"]: "\n".join(cell_lines(c))
            for c in source["cells"]
            if c["metadata"]["nbgrader"]["solution"]
        }
        submissions = {
            "solution": _submission(release, answers),
            "untouched": release,
            "one-wrong": _submission(release, answers, wrong=WRONG),
        }
        for student, nb in submissions.items():
            folder = graded / "submitted" / student / GRADED
            folder.mkdir(parents=True)
            (folder / f"{GRADED}.ipynb").write_text(json.dumps(nb))
        _nbgrader("autograde", GRADED, cwd=graded, env=env)
        first = json.loads(helper.stdout.readline() or "{}")
        ask = {
            "db_url": f"sqlite:///{graded / 'gradebook.db'}",
            "course_id": "lfteach",
            "assignment": GRADED,
            "students": list(submissions),
        }
        out, _ = helper.communicate(json.dumps(ask) + "\n", timeout=600)
    finally:
        if helper.poll() is None:
            helper.kill()
            helper.wait()
        log.close()
    err = (base / "helper.log").read_text()
    assert helper.returncode == 0 and first, f"NbGraderAPI helper failed:\n{err[-3000:]}"
    return {
        "graded": graded,
        "every": every,
        "api": first,
        "grades": json.loads(out),
        "autograded": graded / "autograded",
    }


def test_release_of_every_assignment_is_the_exercise_notebook(course):
    assert not course["api"]["failed"], course["api"]["failed"]
    assert ASSIGNMENTS == sorted(les.slug for les in COURSE if les.number != "00")   # every lesson but 00
    releases = [(course["every"], name) for name in ASSIGNMENTS] + [(course["graded"], GRADED)]
    for folder, name in releases:
        release = folder / "release" / name / f"{name}.ipynb"
        assert _cells(release) == _cells(EXERCISES / f"{name}.ipynb"), f"{release} differs from the exercises"
    assert "HIDDEN TESTS" not in (course["graded"] / "release" / GRADED / f"{GRADED}.ipynb").read_text()


def test_autograde_gives_full_none_and_all_but_one(course):
    grades = course["grades"]
    text = (ROOT / "notebooks" / "solutions" / f"{GRADED}.ipynb").read_text()
    n = len(re.findall(r"### Exercise \d+ ", text))   # the graded notebook's exercises
    exercises = [f"exercise-{i}" for i in range(1, n + 1)]
    p = float(POINTS_PER_EXERCISE)
    for student in grades:
        assert grades[student]["max_score"] == n * p
        # only the test cells carry points; the answer cells are graded by them
        assert sorted(grades[student]["cells"]) == exercises, grades[student]
    assert grades["solution"]["cells"] == dict.fromkeys(exercises, p)
    assert grades["solution"]["score"] == n * p
    assert grades["untouched"]["cells"] == dict.fromkeys(exercises, 0.0)
    assert grades["untouched"]["score"] == 0.0
    assert grades["one-wrong"]["cells"] == {**dict.fromkeys(exercises, p), "exercise-1": 0.0}
    assert grades["one-wrong"]["score"] == (n - 1) * p


def test_zero_points_come_from_the_hidden_assert_and_the_checks_feedback(course):
    """What failed in grading is the hidden ``assert feedback.ok``, carrying the check's own words."""

    def errors(student):
        nb = json.loads((course["autograded"] / student / GRADED / f"{GRADED}.ipynb").read_text())
        out = {}
        for cell in nb["cells"]:
            meta = cell["metadata"].get("nbgrader", {})
            if meta.get("grade"):
                assert "### BEGIN HIDDEN TESTS" in "".join(cell["source"]), "the hidden test was restored"
                out[meta["grade_id"]] = [
                    (o["ename"], o["evalue"]) for o in cell["outputs"] if o["output_type"] == "error"
                ]
        return out

    assert all(not e for e in errors("solution").values())
    for grade_id, errs in errors("untouched").items():
        assert [name for name, _ in errs] == ["AssertionError"], (grade_id, errs)
        assert errs[0][1].startswith("[not attempted]"), (grade_id, errs)
    wrong = errors("one-wrong")
    assert [name for name, _ in wrong.pop("exercise-1")] == ["AssertionError"]
    assert all(not e for e in wrong.values())


def test_export_marks_every_cell(tmp_path):
    for a in export_nbgrader(tmp_path / "c"):
        nb = json.loads(a.notebook.read_text())
        solution = json.loads((ROOT / "notebooks" / "solutions" / f"{a.name}.ipynb").read_text())
        assert nb["metadata"]["lfteach"] == {"notebook": f"{a.name}.ipynb"}
        assert len(nb["cells"]) == len(solution["cells"])
        ids = [c["metadata"]["nbgrader"]["grade_id"] for c in nb["cells"]]
        assert len(set(ids)) == len(ids), a.name
        kinds = []
        for cell, orig in zip(nb["cells"], solution["cells"], strict=True):
            meta, text = cell["metadata"]["nbgrader"], "".join(orig["source"])
            assert meta["schema_version"] == 3 and meta["task"] is False
            if orig["cell_type"] == "code" and "# BEGIN SOLUTION" in text:
                kinds.append("answer")
                assert (meta["solution"], meta["grade"], meta["locked"]) == (True, False, False)
                assert cell["source"] == orig["source"]
            elif orig["cell_type"] == "code" and "# solution-check" in text:
                kinds.append("test")
                assert (meta["solution"], meta["grade"], meta["locked"]) == (False, True, True)
                assert meta["points"] == POINTS_PER_EXERCISE
                lines = "".join(cell["source"]).split("\n")
                assert lines[-3:] == ["### BEGIN HIDDEN TESTS", "assert feedback.ok, feedback",
                                      "### END HIDDEN TESTS"], lines
                assert "solution-check" not in "".join(cell["source"])
            else:
                assert (meta["solution"], meta["grade"], meta["locked"]) == (False, False, True)
        # every exercise (two or more) is an answer cell followed by its test cell
        n = kinds.count("answer")
        assert n >= 2, a.name
        assert kinds == ["answer", "test"] * n, (a.name, kinds)
        assert (a.exercises, a.points) == (n, n * POINTS_PER_EXERCISE)
    assert sorted(p.name for p in (tmp_path / "c" / "source").iterdir()) == ASSIGNMENTS


def _broken_source(tmp_path: Path) -> Path:
    folder = tmp_path / "solutions"
    folder.mkdir()
    good = json.loads((ROOT / "notebooks" / "solutions" / f"{GRADED}.ipynb").read_text())
    bad = copy.deepcopy(good)
    for cell in bad["cells"]:
        if "# END SOLUTION" in "".join(cell["source"]):
            cell["source"] = [line for line in cell["source"] if "# END SOLUTION" not in line]
            break
    (folder / f"{GRADED}.ipynb").write_text(json.dumps(good))
    (folder / "04-broken.ipynb").write_text(json.dumps(bad))
    return folder


def test_bad_input_is_one_line_naming_the_file(tmp_path, capsys):
    a_file = tmp_path / "course.txt"
    a_file.write_text("x")
    assert cli.main(["course", "export", "--nbgrader", str(a_file)]) == 2
    one_line_error(capsys, "lfteach", str(a_file), "not a folder")

    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "gradebook.db").write_text("mine")
    assert cli.main(["course", "export", "--nbgrader", str(busy)]) == 2
    one_line_error(capsys, str(busy), "not empty", "--force")
    assert sorted(p.name for p in busy.iterdir()) == ["gradebook.db"]
    assert cli.main(["course", "export", "--nbgrader", str(busy), "--force"]) == 0
    assert (busy / "gradebook.db").read_text() == "mine", "--force keeps what the export does not write"
    assert (busy / "source" / GRADED / f"{GRADED}.ipynb").is_file()
    capsys.readouterr()

    source, out = _broken_source(tmp_path), tmp_path / "out"
    assert cli.main(["course", "export", "--nbgrader", str(out), "--source", str(source)]) == 2
    one_line_error(capsys, str(source / "04-broken.ipynb"), "cell", "no '# END SOLUTION'")
    assert not out.exists(), "nothing is written when a notebook is broken"
    with pytest.raises(ValueError, match=r"04-broken\.ipynb, cell \d+: '# BEGIN SOLUTION'"):
        export_nbgrader(out, source=source)

    assert cli.main(["course", "export"]) == 2
    one_line_error(capsys, "--nbgrader")


def test_lfteach_needs_nbgrader_only_for_grading(tmp_path):
    """No module of lfteach imports nbgrader; without it the CLI says what to install."""
    for path in (ROOT / "lfteach").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not [n for n in names if n.split(".")[0] == "nbgrader"], f"{path} imports nbgrader"
    code = (
        "import sys; sys.modules['nbgrader'] = None\n"
        "from lfteach import cli\n"
        f"sys.exit(cli.main(['course', 'export', '--nbgrader', {str(tmp_path / 'c')!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        "lfteach: course export: nbgrader is not installed (pip install 'lfteach[instructor]')"
    )
    assert not (tmp_path / "c").exists()


def test_the_course_runs_nbgraders_default_pipeline_with_clear_solutions_replaced(course):
    defaults, configured = course["api"]["defaults"], course["api"]["configured"]
    assert "ClearSolutions" in defaults and "ClearSolutions" not in configured
    assert configured == ["ExerciseVersion" if name == "ClearSolutions" else name for name in defaults]


def test_course_export_help_names_every_option(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["course", "export", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--nbgrader", "--force", "--source", "lfteach[instructor]", "generate_assignment"):
        assert flag in text, flag
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "course" in capsys.readouterr().out
