"""Every exercise check records the exercise the solution notebooks put it under (issue 17).

The notebooks are the source: under ``### Exercise N`` of notebook ``NN``, the check
cell calls ``check_xxx(...)`` of ``lfteach.exercises.<topic>``, and that function must
carry ``@exercise("NN", N)`` (:func:`lfteach.progress.exercise`), or a learner's
progress is recorded under the wrong exercise, or not at all. After renumbering an
exercise or giving it another check, run ``python tools/tag_exercises.py``.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

from lfteach.course import COURSE
from lfteach.coursefolder import course_source
from lfteach.progress import Exercise, listed_exercises

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import tag_exercises  # noqa: E402

USES, BARE = tag_exercises.scan_notebooks(ROOT)


def test_the_tags_are_up_to_date(capsys):
    assert tag_exercises.main(["--check"]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("use", USES, ids=lambda u: f"{u.notebook}-{u.exercise}-{u.function}")
def test_each_check_records_the_exercise_it_is_called_under(use):
    check = getattr(importlib.import_module(use.module), use.function)
    assert getattr(check, "lfteach_exercise", None) == Exercise(use.notebook, use.exercise), (
        f"{use.module}.{use.function} (called in {use.where}) needs @exercise({use.notebook!r}, "
        f"{use.exercise}): run python tools/tag_exercises.py"
    )


def test_every_exercise_of_the_course_has_a_tagged_check():
    assert not BARE, f"exercises with no check call under their heading: {BARE}"
    tagged = {(u.notebook, u.exercise) for u in USES}
    solutions = course_source().folder("solutions")
    for les in COURSE:
        path = solutions / f"{les.slug}.ipynb"
        if not path.exists():
            continue
        for ex in listed_exercises(path):
            assert (les.number, ex.number) in tagged, f"{les.slug} exercise {ex.number} records no progress"


def test_a_tagged_check_records_itself_in_a_course_folder(tmp_path, monkeypatch):
    from lfteach.coursefolder import COURSE_ENV, prepare_course
    from lfteach.exercises.kinematics import check_body_to_wheel
    from lfteach.kinematics import body_to_wheel
    from lfteach.progress import PROGRESS_FILE, read_records

    prepare_course(tmp_path / "course")
    monkeypatch.delenv(COURSE_ENV, raising=False)
    monkeypatch.chdir(tmp_path / "course" / "exercises")
    assert check_body_to_wheel(body_to_wheel).ok
    (rec,), skipped = read_records(tmp_path / "course" / PROGRESS_FILE)
    assert (rec["notebook"], rec["exercise"], rec["status"], skipped) == ("01", 1, "correct", 0)


def test_an_exercise_notebook_run_in_its_folder_records_its_checks(tmp_path, monkeypatch):
    """As JupyterLab runs it: the kernel in the notebook's folder; every check 'not attempted'."""
    import nbclient
    import nbformat

    from lfteach.coursefolder import COURSE_ENV, prepare_course
    from lfteach.progress import PROGRESS_FILE, read_records

    prepare_course(tmp_path / "course")
    monkeypatch.delenv(COURSE_ENV, raising=False)
    path = tmp_path / "course" / "exercises" / "01-kinematics.ipynb"
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stderr"]
    assert not errors, errors
    records, skipped = read_records(tmp_path / "course" / PROGRESS_FILE)
    n = len(listed_exercises(tmp_path / "course" / "solutions" / "01-kinematics.ipynb"))
    assert skipped == 0 and sorted(r["exercise"] for r in records) == list(range(1, n + 1))
    assert {(r["notebook"], r["status"], r["folder"]) for r in records} == {
        ("01", "not attempted", "exercises")}
