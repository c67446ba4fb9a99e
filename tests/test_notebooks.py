"""The notebook set: numbered and complete, stored without outputs, honest about randomness,
importing only what has been taught, and the exercise set generated from the solutions.

The notebooks themselves are executed by nbval (``--nbval-lax``: the ``assert``
cells are the checks), from the same ``pytest`` command.
"""

from __future__ import annotations

import ast
import json
import re
import sys
from pathlib import Path

import pytest

from lfteach.course import COURSE, taught_before

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import make_exercises  # noqa: E402

SETS = ("solutions", "exercises")
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*/*.ipynb"))
SOLUTIONS = sorted((ROOT / "notebooks" / "solutions").glob("*.ipynb"))


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def _cells(nb: dict, kind: str):
    for cell in nb["cells"]:
        if cell["cell_type"] == kind:
            src = cell["source"]
            yield "".join(src) if isinstance(src, list) else src


def _code(nb: dict) -> str:
    # IPython magics and shell lines are not Python: drop them before parsing
    lines = [ln for c in _cells(nb, "code") for ln in c.split("\n") if not ln.lstrip().startswith(("%", "!"))]
    return "\n".join(lines)



def _number(path: Path) -> str:
    """The lesson number a notebook's name starts with: ``"07"``, or ``"02b"`` for one inserted later."""
    return path.stem.split("-")[0]

def test_every_lesson_of_the_course_map_has_both_notebooks():
    for les in COURSE:
        for s in SETS:
            assert (ROOT / "notebooks" / s / f"{les.slug}.ipynb").exists(), f"{s}/{les.slug}.ipynb is missing"
    names = {p.stem for p in SOLUTIONS}
    assert names == {les.slug for les in COURSE}, "every solution notebook is in lfteach.course.COURSE"


def test_names_are_numbered_and_unique():
    for s in SETS:
        stems = [p.stem for p in (ROOT / "notebooks" / s).glob("*.ipynb")]
        numbers = [re.match(r"^(\d\d[a-z]?)-[a-z0-9-]+$", stem) for stem in stems]
        assert all(numbers), f"notebook names must look like '07-low-pass-filter' or '02b-...': {stems}"
        nums = [m.group(1) for m in numbers]
        assert len(nums) == len(set(nums)), f"two notebooks share a number in {s}: {sorted(nums)}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_stored_without_outputs(path):
    nb = _load(path)
    for k, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [], f"{path.name} cell {k + 1} has stored outputs"
            assert cell.get("execution_count") is None, f"{path.name} cell {k + 1} has an execution count"


GLOBAL_RNG = re.compile(
    r"np\.random\.(seed|rand|randn|randint|normal|uniform|random|choice|shuffle)\(|"
    r"^\s*import random\b|^\s*from random import",
    re.M,
)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_global_random_state(path):
    code = _code(_load(path))
    hit = GLOBAL_RNG.search(code)
    assert hit is None, f"{path.name} uses the global RNG ({hit.group(0)!r}); use np.random.default_rng(seed)"


def _lfteach_imports(code: str) -> set[str]:
    """lfteach modules a piece of code imports (``from lfteach import simulate`` counts as lfteach.sim)."""
    import lfteach

    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.split(".")[0] == "lfteach")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "lfteach":
            if node.module != "lfteach":
                names.add(node.module)
                continue
            for a in node.names:
                if (ROOT / "lfteach" / f"{a.name}.py").exists() or (ROOT / "lfteach" / a.name).is_dir():
                    names.add(f"lfteach.{a.name}")
                else:
                    names.add(lfteach._LAZY.get(a.name, "lfteach"))
    return names


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.name)
def test_imports_only_what_has_been_taught(path):
    allowed = taught_before(_number(path))
    for name in _lfteach_imports(_code(_load(path))):
        parts = name.split(".")
        prefixes = {".".join(parts[:i]) for i in range(2, len(parts) + 1)} or {name}
        assert prefixes & allowed, (
            f"{path.name} imports {name}, which no notebook up to {_number(path)} has taught"
        )


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.name)
def test_each_notebook_has_the_course_structure(path):
    nb = _load(path)
    md = "\n".join(_cells(nb, "markdown"))
    code = _code(nb)
    assert re.search(rf"^# {_number(path)}\b", md, re.M), f"{path.name}: the title starts with its number"
    for heading in ("## Learning goals", "## Summary"):
        assert heading in md, f"{path.name} needs a '{heading}' section"
    if _number(path) != "00":
        assert "## Exercises" in md, f"{path.name} needs a '## Exercises' section"
        checks = re.findall(r"\bcheck_\w+\(", code)
        assert len(checks) >= 2, f"{path.name}: two exercises or more, each with a check ({len(checks)})"
        assert "<details>" in md, f"{path.name}: exercise hints go in <details>"
        assert re.search(r"plt\.|plotting\.|interactive_figure", code), f"{path.name} needs a figure"
        assert re.search(r"^\s*assert\b", code, re.M), (
            f"{path.name}: an assert ties the notebook to the library"
        )


def test_exercise_notebooks_are_generated_from_the_solutions():
    stale = make_exercises.build(check=True)
    assert not stale, f"run `python tools/make_exercises.py`: out of date: {stale}"


def test_exercise_generator_rules():
    lines = [
        "def f(x):",
        "    # BEGIN SOLUTION",
        "    return 2 * x",
        "    # END SOLUTION",
        "# BEGIN SOLUTION: answer = None",
        "answer = 3",
        "# END SOLUTION",
        "assert check(f).ok  # solution-check",
        "check(f)",
    ]
    out = make_exercises.strip_code(lines, "t")
    assert out == [
        "def f(x):",
        "    raise NotImplementedError  # your code here",
        "answer = None  # your answer here",
        "check(f)",
    ]
    for bad in (
        ["# BEGIN SOLUTION", "x = 1", "# END SOLUTION"],
        ["    # BEGIN SOLUTION", "x = 1"],
        ["# END SOLUTION"],
    ):
        with pytest.raises(make_exercises.NotebookError, match=r"^t: "):
            make_exercises.strip_code(bad, "t")
