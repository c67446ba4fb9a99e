"""A learner's copy of the course (``lfteach lab``): copied whole, updated, never a change lost.

The wheel round trip (the course from ``pip install``, no clone) is in
``tests/test_wheel.py``; here the copy rules are held on small made-up courses and
on this installation's own course, and JupyterLab started by ``lfteach lab``
is opened in a browser to see that no first-run dialog waits for the learner.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import secrets
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from browser_util import chromium, free_port, loopback_only, require_browser, stop_process
from cli_checks import one_line_error

from lfteach._coursefiles import PARTS, files_in
from lfteach.cli import main
from lfteach.coursefolder import RECORD, CourseSource, course_source, prepare_course

NOW = dt.datetime(2026, 12, 20, 9, 30, 0)


@pytest.fixture()
def package(tmp_path):
    """A made-up installed course of three files, and a way to publish a newer version of one."""
    root = tmp_path / "pkg"
    content = {"exercises/01-a.ipynb": "a1", "solutions/01-a.ipynb": "sa1", "data/paths/p.csv": "0,0\n1,1\n"}
    for name, text in content.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)

    def source() -> CourseSource:
        return CourseSource("package", root, files_in(root, "course"))

    def publish(name: str, text: str) -> None:
        (root / name).write_text(text)

    source.publish = publish
    return source


def _tree(folder: Path) -> dict[str, bytes]:
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in files}


def test_a_first_copy_holds_every_course_file_byte_for_byte_and_a_record(tmp_path, package):
    folder = tmp_path / "course"
    report = prepare_course(folder, source=package())
    assert report.names("copied") == sorted(package().files)
    for name, path in package().files.items():
        assert (folder / name).read_bytes() == path.read_bytes()
    record = json.loads((folder / RECORD).read_text())
    assert sorted(record["files"]) == sorted(package().files)
    assert "copied" in report.lines()[0]


def test_the_installed_course_is_complete_and_copies_whole(tmp_path):
    src = course_source()
    names = set(src.files)
    for part in PARTS[:2]:                       # both notebook sets, the same notebooks
        stems = {n.split("/", 1)[1] for n in names if n.startswith(part.name + "/")}
        assert len(stems) >= 14 and all(s.endswith(".ipynb") for s in stems)
    assert {n.replace("exercises/", "") for n in names if n.startswith("exercises/")} == {
        n.replace("solutions/", "") for n in names if n.startswith("solutions/")
    }
    # every scenario file that names a CSV path finds it inside the copy
    folder = tmp_path / "course"
    prepare_course(folder)
    from lfteach.scenario import load_scenario

    for toml in (folder / "data" / "scenarios").glob("*.toml"):
        load_scenario(toml)


def test_running_again_changes_nothing(tmp_path, package):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file() and p.name != RECORD}
    report = prepare_course(folder, source=package())
    assert report.count("up to date") == 3 and report.lines() == [f"the course in {folder} is up to date"]
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_a_file_the_learner_never_touched_follows_the_package(tmp_path, package):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    package.publish("solutions/01-a.ipynb", "sa2")
    report = prepare_course(folder, source=package())
    assert report.names("updated") == ["solutions/01-a.ipynb"]
    assert (folder / "solutions/01-a.ipynb").read_text() == "sa2"


def test_a_changed_notebook_is_never_overwritten_and_is_named_when_the_package_has_a_newer_one(
    tmp_path, package
):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    mine = folder / "exercises/01-a.ipynb"
    mine.write_text("my work")
    # nothing newer in the package: theirs, quietly
    report = prepare_course(folder, source=package())
    assert report.names("yours") == ["exercises/01-a.ipynb"] and mine.read_text() == "my work"
    assert report.lines() == [f"the course in {folder} is up to date"]
    # a newer version arrives: still theirs, and the learner is told how to take it
    package.publish("exercises/01-a.ipynb", "a2")
    for _ in range(2):                            # and again on the next run
        report = prepare_course(folder, source=package())
        assert report.names("kept") == ["exercises/01-a.ipynb"] and mine.read_text() == "my work"
        text = "\n".join(report.lines())
        assert "exercises/01-a.ipynb" in text and "--update" in text


def test_update_takes_the_new_version_and_keeps_the_learners_in_a_backup(tmp_path, package):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    (folder / "exercises/01-a.ipynb").write_text("my work")
    package.publish("exercises/01-a.ipynb", "a2")
    report = prepare_course(folder, source=package(), update=True, now=NOW)
    (action,) = [a for a in report.actions if a.action == "replaced"]
    assert action.backup == folder / "backups" / "20261220-093000" / "exercises/01-a.ipynb"
    assert action.backup.read_text() == "my work"
    assert (folder / "exercises/01-a.ipynb").read_text() == "a2"
    assert str(action.backup) in "\n".join(report.lines())
    assert prepare_course(folder, source=package()).count("up to date") == 3
    # --update never touches a changed file the package has nothing newer for
    (folder / "solutions/01-a.ipynb").write_text("my notes")
    assert prepare_course(folder, source=package(), update=True).names("yours") == ["solutions/01-a.ipynb"]
    assert (folder / "solutions/01-a.ipynb").read_text() == "my notes"


def test_a_dry_run_writes_nothing(tmp_path, package):
    folder = tmp_path / "course"
    report = prepare_course(folder, source=package(), dry_run=True)
    assert report.count("copied") == 3 and not folder.exists()
    assert "would be copied" in report.lines()[0]
    prepare_course(folder, source=package())
    (folder / "exercises/01-a.ipynb").write_text("my work")
    package.publish("exercises/01-a.ipynb", "a2")
    package.publish("solutions/01-a.ipynb", "sa2")
    before = _tree(folder)
    report = prepare_course(folder, source=package(), dry_run=True, update=True)
    assert sorted(a.action for a in report.actions) == ["replaced", "up to date", "updated"]
    assert _tree(folder) == before


def test_a_deleted_file_comes_back_and_the_learners_own_files_are_left_alone(tmp_path, package):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    (folder / "data/paths/p.csv").unlink()
    (folder / "exercises/my-notes.ipynb").write_text("{}")
    assert prepare_course(folder, source=package()).names("copied") == ["data/paths/p.csv"]
    assert (folder / "exercises/my-notes.ipynb").read_text() == "{}"


@pytest.mark.parametrize("junk", ["{not json", '{"files": 3}', '{"files": {"x": 1}}', "[]", ""])
def test_a_damaged_record_never_costs_the_learner_a_change(tmp_path, package, junk):
    folder = tmp_path / "course"
    prepare_course(folder, source=package())
    (folder / "exercises/01-a.ipynb").write_text("my work")
    package.publish("exercises/01-a.ipynb", "a2")
    package.publish("solutions/01-a.ipynb", "sa2")          # untouched, but the record cannot say so
    (folder / RECORD).write_text(junk)
    report = prepare_course(folder, source=package())
    assert report.warnings and RECORD in report.warnings[0]
    assert report.names("kept") == ["exercises/01-a.ipynb", "solutions/01-a.ipynb"]
    assert (folder / "exercises/01-a.ipynb").read_text() == "my work"
    json.loads((folder / RECORD).read_text())                 # written anew


def test_a_course_folder_that_is_a_file_is_refused(tmp_path, package, capsys):
    target = tmp_path / "course"
    target.write_text("")
    with pytest.raises(ValueError, match=r"course folder .*not a folder"):
        prepare_course(target, source=package())
    assert main(["lab", "--dir", str(target), "--dry-run"]) == 2
    one_line_error(capsys, "--dir", str(target), "not a folder")


def test_a_course_folder_that_cannot_be_made_is_one_line(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["lab", "--dir", str(blocker / "course"), "--dry-run"]) == 2
    one_line_error(capsys, "--dir", "cannot write")


def test_lab_copies_the_course_and_opens_jupyterlab_there(tmp_path, capsys):
    folder = tmp_path / "course"
    assert main(["lab", "--dir", str(folder), "--dry-run", "--", "--no-browser"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith("lfteach lab: ") and "copied" in out[0]
    cmd = out[-1]
    assert "-m jupyterlab" in cmd and cmd.endswith(f"--notebook-dir={folder} --no-browser")
    assert cmd.startswith("JUPYTER_CONFIG_PATH=") and "jupyter_config" in cmd
    assert _tree(folder).keys() >= set(course_source().files)
    assert main(["lab", "--dir", str(folder), "--dry-run"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_the_default_course_folder_is_lfteach_course_in_the_current_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["lab", "--dry-run"]) == 0
    assert (tmp_path / "lfteach-course" / "exercises" / "00-start-here.ipynb").is_file()
    assert capsys.readouterr().out.strip().endswith("--notebook-dir=lfteach-course")


# ----------------------------------------------------------------- no dialog before the course
NEWS = "official Jupyter news"


def _start(cmd, env, cwd, log):
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip
    return proc


def _wait_for_server(base: str, token: str, proc, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited with {proc.returncode}")
        with contextlib.suppress(OSError):
            auth = {"Authorization": f"token {token}"}
            request = urllib.request.Request(f"{base}/api/status", headers=auth)
            with urllib.request.urlopen(request, timeout=5):
                return
        time.sleep(0.2)
    raise RuntimeError(f"no answer from {base} within {timeout} s")


def _kernel_idle(base: str, token: str, notebook: str) -> bool:
    request = urllib.request.Request(f"{base}/api/sessions", headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(request, timeout=5) as response:
        sessions = json.loads(response.read())
    return any(s.get("path") == notebook and (s.get("kernel") or {}).get("execution_state") == "idle"
               for s in sessions)  # fmt: skip


def _first_screen(browser, base: str, token: str, wait_s: float, notebook: str | None = None):
    """Open JupyterLab as a learner would, watch ``wait_s`` seconds for the news prompt.

    With ``notebook``, then open it too (a kernel choice or any other dialog would show then).
    Returns the seconds until the prompt showed (None: it never did), the number of dialogs,
    and the URLs that were blocked (anything not on 127.0.0.1).
    """
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    blocked = loopback_only(context)
    page = context.new_page()
    try:
        page.goto(f"{base}/lab?token={token}", wait_until="domcontentloaded", timeout=60_000)
        page.get_by_text("File", exact=True).first.wait_for(timeout=60_000)   # the menu bar: the app is up
        start = time.monotonic()                   # the prompt comes once the workspace is restored
        shown = None
        while time.monotonic() < start + wait_s and shown is None:
            if page.get_by_text(NEWS).count() > 0:
                shown = time.monotonic() - start
            page.wait_for_timeout(100)
        dialogs = page.get_by_role("dialog").count()
        if notebook is not None:
            page.goto(f"{base}/lab/tree/{notebook}?token={token}", wait_until="domcontentloaded")
            page.locator(".jp-NotebookPanel").first.wait_for(timeout=60_000)
            deadline = time.monotonic() + 60.0                         # its kernel starts, unasked
            while time.monotonic() < deadline and not _kernel_idle(base, token, notebook):
                page.wait_for_timeout(250)
            assert _kernel_idle(base, token, notebook), "the notebook's kernel did not start"
            page.wait_for_timeout(1000)
            dialogs += page.get_by_role("dialog").count()
            if shown is None and page.get_by_text(NEWS).count() > 0:
                shown = time.monotonic() - start
        return shown, dialogs, blocked
    finally:
        context.close()


@pytest.mark.browser
def test_jupyterlab_from_lfteach_lab_opens_on_the_course_with_no_prompt(tmp_path):
    """A learner's first JupyterLab asks about Jupyter news; the one ``lfteach lab`` starts does not.

    The control (plain ``jupyter lab``, the same fresh settings) shows the prompt, so the check
    is not blind; ``lfteach lab`` is then watched for three times as long as the control took
    to show it (at least 3 s).
    """
    exe = require_browser()
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items() if not k.startswith("JUPYTER")}
    env.update(JUPYTER_CONFIG_DIR=str(home / "config"), JUPYTER_RUNTIME_DIR=str(home / "runtime"),
               JUPYTER_DATA_DIR=str(home / "data"), IPYTHONDIR=str(home / "ipython"))  # fmt: skip
    token = secrets.token_hex(16)
    server = ["--no-browser", "--allow-root", "--ServerApp.ip=127.0.0.1", "--ServerApp.port_retries=0",
              f"--IdentityProvider.token={token}"]  # fmt: skip
    course = tmp_path / "course"
    results = {}
    with chromium(exe) as browser:
        for name, cmd, notebook in (
            ("plain", [sys.executable, "-m", "jupyterlab", f"--notebook-dir={tmp_path}"], None),
            ("lfteach lab", [sys.executable, "-m", "lfteach", "lab", "--dir", str(course), "--"],
             "exercises/00-start-here.ipynb"),
        ):
            port = free_port()
            log = open(tmp_path / f"{name}.log", "wb")  # closed below
            proc = _start([*cmd, *server, f"--ServerApp.port={port}"], env, tmp_path, log)
            try:
                base = f"http://127.0.0.1:{port}"
                _wait_for_server(base, token, proc)
                control = results.get("plain", (None,))[0]
                wait = 15.0 if control is None else max(3.0, 3 * control)
                results[name] = _first_screen(browser, base, token, wait, notebook)
            finally:
                stop_process(proc)
                log.close()
    assert results["plain"][0] is not None, "the control shows no news prompt: the check cannot see it"
    shown, dialogs, blocked = results["lfteach lab"]
    assert shown is None and dialogs == 0
    assert blocked == [], blocked
    assert (course / "exercises" / "00-start-here.ipynb").is_file()
