"""The layout of CONVENTIONS.md ("textbook, system, engine") holds: who may import what.

Read from the source with :mod:`ast`, so a new import that breaks the rule fails
here, not in a learner's notebook the day the engine changes.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lfteach"
TEXTBOOK = ("angles", "kinematics", "sensors", "paths", "outages", "dead_reckoning", "ekf", "crosscov",
            "lowpass", "pid", "pure_pursuit", "consistency", "errata", "testing")
#: Private modules whose public names any module may use (validation, file writing).
SHARED_HELPERS = ("lfteach._validate", "lfteach._io")


def imports(source: str):
    """``(module, name)`` for each ``from module import name``; ``(module, None)`` for ``import module``."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                yield node.module, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None


def offences(source: str, *, engine_ok: bool):
    for module, name in imports(source):
        if not module.startswith("lfteach"):
            continue
        if not engine_ok and (module.startswith("lfteach._engine") or name == "_engine"):
            yield f"imports the engine ({module}{'.' + name if name else ''})"
        private_module = any(part.startswith("_") for part in module.split(".")[1:])
        if private_module and module not in SHARED_HELPERS and not module.startswith("lfteach._engine"):
            continue  # the course tooling's private modules are not part of this rule
        if name and name.startswith("_") and not name.startswith("__") and name != "_engine":
            yield f"imports a private name ({module}.{name})"


@pytest.mark.parametrize("name", TEXTBOOK)
def test_a_textbook_module_imports_neither_the_engine_nor_private_names(name):
    found = list(offences((PACKAGE / f"{name}.py").read_text(), engine_ok=False))
    assert not found, f"lfteach/{name}.py " + "; ".join(found)


def test_lessons_exercises_and_notebooks_never_import_the_engine():
    sources = {p: p.read_text() for folder in ("lessons", "exercises")
               for p in (PACKAGE / folder).glob("*.py")}
    for nb in sorted((ROOT / "notebooks").rglob("*.ipynb")):
        cells = json.loads(nb.read_text())["cells"]
        code = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        magic = ("%", "!")
        sources[nb] = "\n".join(line for line in code.splitlines() if not line.lstrip().startswith(magic))
    assert len(sources) > 20
    bad = {str(p.relative_to(ROOT)): found for p, s in sources.items()
           if (found := [o for o in offences(s, engine_ok=False) if "engine" in o])}
    assert not bad


def test_no_module_imports_a_private_name_of_another():
    found = {str(p.relative_to(PACKAGE)): f for p in sorted(PACKAGE.rglob("*.py"))
             if (f := [o for o in offences(p.read_text(), engine_ok=True) if "private" in o])}
    assert not found


def test_the_engine_never_imports_the_system():
    for path in (PACKAGE / "_engine").glob("*.py"):
        for module, _ in imports(path.read_text()):
            assert module not in ("lfteach.sim", "lfteach.montecarlo"), f"{path.name} imports {module}"


def test_the_rule_is_not_vacuous():
    """The checker finds what it is looking for."""
    assert list(offences("from lfteach._engine import robot", engine_ok=False))
    assert list(offences("from lfteach.ekf import _inv3", engine_ok=False))
    assert list(offences("import lfteach._engine.floats", engine_ok=False))
    assert not list(offences("from lfteach._validate import check_positive\nimport numpy", engine_ok=False))
