"""The course from ``pip install``, no clone: a wheel built from this tree, in a fresh venv, far away.

One module-scoped build: the tracked files are copied out of the repository,
a wheel is built from the copy (``pip wheel``), and installed with
``--no-deps`` into a new virtual environment outside the repository. The new
venv borrows its *dependencies* (numpy, JupyterLab, ...) from the environment
running the tests through a ``.pth`` line added after the install, so the test
costs seconds instead of a full download; lfteach itself, its data and its
``lfteach`` command come only from the wheel (checked: the imported module
lives in the new venv, and the clone's editable install is not visible there,
because ``.pth`` files of a folder added by a ``.pth`` line are not read).

Then, in an empty folder, as a learner would: ``lfteach lab --dry-run`` copies
the course, one exercise notebook executes from the copy in a kernel of the
new venv, and the no-overwrite rule holds against a newer packaged version.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from importlib.metadata import version
from pathlib import Path

import pytest
from offline_checks import remote_loads

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = "exercises/03-ekf-prediction.ipynb"


def _run(cmd, **kwargs) -> subprocess.CompletedProcess:
    kwargs.setdefault("timeout", 600)
    proc = subprocess.run(cmd, capture_output=True, text=True, **kwargs)
    assert proc.returncode == 0, f"{cmd} exited with {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def _source_files() -> list[str]:
    """The files a clean clone has (tracked, plus new files not ignored): what a release is built from."""
    if shutil.which("git") and (ROOT / ".git").exists():
        out = _run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=ROOT).stdout
        return [f for f in out.split("\0") if f and (ROOT / f).is_file()]
    skip = {".git", ".venv", "build", "dist", "__pycache__", ".pytest_cache", ".hypothesis", "lfteach-course"}
    return [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*")
            if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]  # fmt: skip


def _setuptools_new_enough() -> bool:
    try:
        return int(version("setuptools").split(".")[0]) >= 68
    except Exception:  # not installed, or an odd version string
        return False


class Installed:
    """A fresh venv holding lfteach from the wheel, and the folders the test works in."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        src = tmp / "src"
        for name in _source_files():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
        dist = tmp / "dist"
        # build isolation needs the package index for setuptools; skip it when ours will do
        isolation = [] if not _setuptools_new_enough() else ["--no-build-isolation"]
        _run([sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-w", str(dist), str(src)])
        (self.wheel,) = dist.glob("lfteach-*.whl")
        self.venv = tmp / "venv"
        _run([sys.executable, "-m", "venv", "--without-pip", str(self.venv)])
        self.python = self.venv / "bin" / "python"
        _run([sys.executable, "-m", "pip", "--python", str(self.python), "install", "--no-deps",
              "--no-index", "--no-compile", str(self.wheel)])  # fmt: skip
        site = _run([str(self.python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
        self.site = Path(site.stdout.strip())
        ours = sysconfig.get_paths()
        (self.site / "_lfteach_test_dependencies.pth").write_text(
            "\n".join(dict.fromkeys([ours["purelib"], ours["platlib"]])) + "\n"
        )
        self.home = tmp / "home"
        self.env = {k: v for k, v in os.environ.items() if not k.startswith(("JUPYTER", "PYTHON"))}
        self.env.update(
            JUPYTER_CONFIG_DIR=str(self.home / "config"), JUPYTER_DATA_DIR=str(self.home / "data"),
            JUPYTER_RUNTIME_DIR=str(self.home / "runtime"), IPYTHONDIR=str(self.home / "ipython"),
            # our kernel first; then the data files (nbconvert's templates...) of the borrowed dependencies
            JUPYTER_PATH=os.pathsep.join([str(self.home / "kernels"), f"{sys.prefix}/share/jupyter"]),
            MPLBACKEND="Agg",
            PATH=f"{self.venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
        )  # fmt: skip
        # the notebooks' kernel ("python3") is this venv's Python, whatever else the machine has
        spec = self.home / "kernels" / "kernels" / "python3" / "kernel.json"
        spec.parent.mkdir(parents=True)
        spec.write_text(json.dumps({"argv": [str(self.python), "-m", "ipykernel_launcher", "-f",
                                             "{connection_file}"],
                                    "display_name": "Python 3", "language": "python"}))  # fmt: skip
        self.learner = tmp / "learner"              # an empty folder, far from the repository
        self.learner.mkdir()

    def lfteach(self, *args) -> subprocess.CompletedProcess:
        return _run([str(self.venv / "bin" / "lfteach"), *args], cwd=self.learner, env=self.env)

    def python_code(self, code: str) -> subprocess.CompletedProcess:
        return _run([str(self.python), "-c", textwrap.dedent(code)], cwd=self.learner, env=self.env)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    return Installed(tmp_path_factory.mktemp("wheel"))


def test_the_wheel_carries_the_course_and_its_data(installed):
    names = set(zipfile.ZipFile(installed.wheel).namelist())
    for part in ("exercises", "solutions"):
        for nb in (ROOT / "notebooks" / part).glob("*.ipynb"):
            assert f"lfteach/_course/{part}/{nb.name}" in names
    for f in (ROOT / "data").rglob("*"):
        if f.is_file():
            assert f"lfteach/_course/data/{f.relative_to(ROOT / 'data').as_posix()}" in names
    assert "lfteach/scenarios/default.toml" in names
    assert "lfteach/jupyter_config/labconfig/page_config.json" in names
    assert not any("/tests/" in n or n.startswith(("tests/", "notebooks/", "tools/")) for n in names)


def test_lfteach_runs_from_the_wheel_not_from_the_clone(installed):
    out = installed.python_code("""
        import lfteach, lfteach.coursefolder as cf
        print(lfteach.__file__)
        print(cf.course_source().kind)
    """).stdout.split()
    assert Path(out[0]).is_relative_to(installed.site), out
    assert out[1] == "package"
    scenario = installed.lfteach("scenario").stdout
    assert "[simulation]" in scenario and "duration" in scenario


def test_a_learner_copies_the_course_runs_an_exercise_and_keeps_their_changes(installed):
    course = installed.learner / "my-course"
    out = installed.lfteach("lab", "--dry-run", "--dir", "my-course").stdout
    assert "copied" in out and "-m jupyterlab" in out and "--notebook-dir=my-course" in out
    packaged = installed.site / "lfteach" / "_course"
    for nb in packaged.rglob("*.ipynb"):
        assert (course / nb.relative_to(packaged)).read_bytes() == nb.read_bytes()
    assert json.loads((course / ".lfteach-course.json").read_text())["source"] == "package"
    # the copied scenario files find their CSV paths inside the copy
    out = installed.lfteach("run", "my-course/data/scenarios/lane_change.toml", "--no-plots", "--quiet",
                            "--out", "run-out").stdout  # fmt: skip
    assert "follower_1" in out
    assert json.loads((installed.learner / "run-out" / "metrics.json").read_text())["robots"]

    # one exercise notebook runs from the copy, in the new venv, its checks saying "not attempted"
    executed = installed.python_code(f"""
        import nbformat, nbclient
        from pathlib import Path
        path = Path("my-course") / "{NOTEBOOK}"
        nb = nbformat.read(path, as_version=4)
        nb.cells.append(nbformat.v4.new_code_cell("import lfteach; print('LFTEACH', lfteach.__file__)"))
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={{"metadata": {{"path": str(path.parent)}}}}).execute()
        texts, html = [], []
        for cell in nb.cells:
            for o in cell.get("outputs", []):
                texts.append(o.get("text", "") + str(o.get("data", {{}}).get("text/plain", "")))
                html.append(str(o.get("data", {{}}).get("text/html", "")))
                assert o["output_type"] != "error", o
                assert o.get("name") != "stderr", o
        print("\\n".join(texts))
        Path("outputs.html").write_text("\\n".join(html))
    """).stdout
    (where,) = [line.split(" ", 1)[1] for line in executed.splitlines() if line.startswith("LFTEACH ")]
    assert Path(where).is_relative_to(installed.site)
    assert executed.count("not attempted") >= 3
    html = (installed.learner / "outputs.html").read_text()
    assert "not attempted" in html and remote_loads(html) == []          # the checks' boxes, offline

    # the learner works on a notebook; a newer lfteach changes it and another one
    mine, untouched = course / NOTEBOOK, course / "solutions" / "01-kinematics.ipynb"
    mine.write_text(mine.read_text().replace("your code here", "my attempt"))
    my_work = mine.read_bytes()
    for name in (NOTEBOOK, "solutions/01-kinematics.ipynb"):
        nb = json.loads((packaged / name).read_text())
        nb["cells"][0]["source"] = ["# a newer version\n", *nb["cells"][0]["source"]]
        (packaged / name).write_text(json.dumps(nb, indent=1))
    out = installed.lfteach("lab", "--dry-run", "--dir", "my-course").stdout
    assert mine.read_bytes() == my_work                                   # kept
    assert NOTEBOOK in out and "--update" in out                           # and named
    assert untouched.read_bytes() == (packaged / "solutions/01-kinematics.ipynb").read_bytes()  # updated
    out = installed.lfteach("lab", "--dry-run", "--update", "--dir", "my-course").stdout
    assert mine.read_bytes() == (packaged / NOTEBOOK).read_bytes()
    (backup,) = (course / "backups").rglob("03-ekf-prediction.ipynb")
    assert backup.read_bytes() == my_work and str(backup.relative_to(installed.learner)) in out


def test_the_static_site_builds_from_the_packaged_notebooks(installed):
    out = installed.lfteach("site", "--out", "site", "--notebooks", "00")
    assert "wrote" in out.stdout
    page = installed.learner / "site" / "00-start-here.html"
    assert page.is_file() and "Start here" in page.read_text()
