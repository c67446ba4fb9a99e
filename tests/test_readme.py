"""The README stays true: equation index, errata list, set-up command, example."""

import ast
import re
import sys
import tomllib
from pathlib import Path

import pytest

from lfteach import _equation_index, errata

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_equation_index_matches_the_docstrings():
    readme = _equation_index.readme_pairs(README)
    docs = _equation_index.docstring_pairs()
    missing = sorted(set(docs) - set(readme))
    extra = sorted(set(readme) - set(docs))
    assert not missing, f"in docstrings, not in the README index: {missing}"
    assert not extra, f"in the README index, no Implements line: {extra}"
    wrong = {f: (readme[f], docs[f]) for f in docs if readme[f] != docs[f]}
    assert not wrong, f"README and docstring cite different equations: {wrong}"


def test_every_paper_equation_is_indexed():
    cited = set().union(*(eqs for eqs, _ in _equation_index.docstring_pairs().values()))
    assert cited == set(range(1, 34)), f"not implemented anywhere: {sorted(set(range(1, 34)) - cited)}"


def test_index_parser_reads_ranges_and_sections():
    assert _equation_index.references("Implements Eqs. (27)-(29) and §VII.3") == ({27, 28, 29}, {"VII.3"})
    assert _equation_index.references("(15)–(20), (2)") == (set(range(15, 21)) | {2}, set())


def test_errata_list_matches_the_errata_module():
    body = README.split("<!-- errata:begin -->")[1].split("<!-- errata:end -->")[0]
    items = re.findall(r"^(\d+)\. \*\*Eqs?\. ([^,*]+(?:, \([^*]+?\))*),", body, flags=re.M)
    assert [int(n) for n, _ in items] == [e.number for e in errata.ERRATA]
    for (_, eqs), e in zip(items, errata.ERRATA, strict=True):
        assert _equation_index.references(eqs)[0] == _equation_index.references(e.equations)[0], e
        for where in e.where.split(", "):
            assert where in body, f"erratum {e.number}: README does not name {where}"


def test_ci_runs_the_readme_test_command():
    block = README.split("<!-- test-command -->")[1].split("<!-- /test-command -->")[0]
    command = [line for line in block.splitlines() if line and not line.startswith("```")]
    assert len(command) == 1, "the README's test command must be one line"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "<!-- test-command -->" in ci, ".ci/run must take its command from the README"
    assert "ruff check" in ci


@pytest.mark.parametrize("index", range(len(re.findall(r"```python\n", README))))
def test_readme_examples_run(index, capsys):
    block = re.findall(r"```python\n(.*?)```", README, flags=re.S)[index]
    exec(compile(block, f"README example {index + 1}", "exec"), {})
    assert capsys.readouterr().out.strip(), "a README example should show its result"


def test_readme_main_job_command_installs_and_runs_the_cli():
    block = README.split("<!-- main-command -->")[1].split("<!-- /main-command -->")[0]
    command = [line for line in block.splitlines() if line and not line.startswith("```")]
    assert len(command) == 1, "the README's main-job command must be one line"
    assert "pip install" in command[0] and command[0].endswith("lfteach run")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["scripts"]["lfteach"] == "lfteach.cli:main"


def _imported_top_levels(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_every_import_is_declared_in_pyproject():
    """A module the code imports must be stdlib, lfteach, or a declared dependency."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {re.split(r"[<>=!~ \[]", d)[0].lower() for d in meta["dependencies"]}
    # the test extra, and the extras it pulls in by naming lfteach itself ("lfteach[instructor]")
    extras, todo = meta["optional-dependencies"], ["test"]
    while todo:
        for d in extras[todo.pop()]:
            m = re.match(r"\s*([A-Za-z0-9_.-]+)\s*(?:\[([^\]]*)\])?", d)
            if m[1].lower() == "lfteach":
                todo += [e.strip() for e in (m[2] or "").split(",") if e.strip()]
            else:
                declared.add(m[1].lower())
    assert {"pytest", "nbgrader"} <= declared
    # arrives with a declared dependency: scipy with filterpy (design card), IPython with
    # ipywidgets, nbformat with nbval, jupyter_client and traitlets with nbclient (its own requirements),
    # zmq (pyzmq) with jupyter_client
    provided_by = {"scipy": "filterpy", "IPython": "ipywidgets", "nbformat": "nbval",
                   "jupyter_client": "nbclient", "traitlets": "nbclient", "zmq": "nbclient"}
    # the repo's own modules
    local = {"lfteach", "conftest", "synthetic", "strategies", "browser_util", "cli_checks", "make_exercises",
             "nb", "offline_checks", "safety_cases", "figure_labels", "tag_exercises", "exercise_cases",
             "test_safety", "probe_cases"}
    allowed = set(sys.stdlib_module_names) | local | declared
    for path in [*ROOT.glob("lfteach/**/*.py"), *ROOT.glob("tests/**/*.py"), *ROOT.glob("tools/*.py")]:
        for name in _imported_top_levels(path):
            ok = name in allowed or provided_by.get(name) in declared
            assert ok, f"{path.relative_to(ROOT)} imports {name!r}, which pyproject.toml does not declare"


# presentation modules, and the heavy libraries each may use (filterpy: tests only)
PRESENTATION = {
    "plotting.py": {"matplotlib"},
    "cli.py": {"matplotlib"},
    "widgets.py": {"matplotlib", "ipywidgets"},
}


def test_core_layers_import_nothing_heavy():
    """The numpy core never imports matplotlib, ipywidgets or filterpy; presentation modules only theirs."""
    for path in ROOT.glob("lfteach/*.py"):
        heavy = _imported_top_levels(path) & {"matplotlib", "ipywidgets", "filterpy"}
        heavy -= PRESENTATION.get(path.name, set())
        assert not heavy, f"{path.name} imports {heavy}"


def test_no_global_random_state():
    """Case 25: every random draw comes from a Generator passed in; no legacy global RNG."""
    legacy = re.compile(r"np\.random\.(seed|rand|randn|randint|random|normal|uniform|choice|shuffle)\(")
    for path in ROOT.glob("lfteach/**/*.py"):
        text = path.read_text()
        assert not legacy.search(text), f"{path.name} uses the global numpy RNG"
        assert not re.search(r"^\s*import random\b", text, flags=re.M), f"{path.name} imports random"
        assert "default_rng()" not in text.replace(">>> ", ""), f"{path.name} seeds from entropy"


def test_readme_course_map_is_the_course():
    from lfteach.course import course_map_markdown

    block = README.split("<!-- course-map:begin -->")[1].split("<!-- course-map:end -->")[0]
    assert block.strip() == course_map_markdown().strip(), "regenerate the README course map"
