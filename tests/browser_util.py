"""Helpers of the browser tests: a throwaway JupyterLab server and a headless Chromium.

Used by ``tests/test_browser.py`` (the course driven in JupyterLab) and
``tests/test_site.py`` (the static site). Nothing here talks to anything but
127.0.0.1: the server binds to loopback, and every page gets a route that aborts
any other request (and records it, so a test can say what was tried).

Chromium is Debian's (``apt-get install chromium``); Playwright cannot download
its own browser here. Without it the browser tests are skipped with the reason,
unless ``LFTEACH_REQUIRE_BROWSER=1`` (set by ``.ci/run``), which makes them fail.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Flags for Chromium as root in a closed network: without the background-networking ones
#: it keeps trying to reach Google's services.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

#: JupyterLab's user settings for the test server: no news or update checks (they would
#: fetch from the internet), the notebook's kernel started without asking, and every
#: cell attached to the page so that the test sees all of them.
LAB_SETTINGS = {
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": {
        "fetchNews": "false",
        "checkForUpdates": False,
    },
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {
        "autoStartDefaultKernel": True,
        "windowingMode": "none",
    },
}

#: Where the screenshots go unless ``LFTEACH_SCREENSHOTS`` names another folder.
DEFAULT_SCREENSHOTS = ROOT / "build" / "screenshots"

#: The folder the screenshots of this session went to, for the terminal summary.
SCREENSHOTS_KEY = pytest.StashKey[Path]()


def require_browser() -> str:
    """Path of Chromium and a working Playwright, or skip (fail under ``LFTEACH_REQUIRE_BROWSER=1``)."""
    problem = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problem = "the playwright package is not installed (it is in the [test] extra)"
    exe = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if problem is None and exe is None:
        problem = "no chromium on PATH (Debian: apt-get install chromium)"
    if problem is not None:
        if os.environ.get("LFTEACH_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser test required (LFTEACH_REQUIRE_BROWSER=1), but {problem}", pytrace=False)
        pytest.skip(problem)
    return exe


def screenshot_folder(config) -> Path:
    """``$LFTEACH_SCREENSHOTS`` or ``build/screenshots/``, created, and remembered for the summary."""
    folder = Path(os.environ.get("LFTEACH_SCREENSHOTS") or DEFAULT_SCREENSHOTS).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    config.stash[SCREENSHOTS_KEY] = folder
    return folder


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_process(proc: subprocess.Popen, grace: float = 10.0) -> None:
    """Terminate a process started in its own session; kill its whole group if it lingers."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            pass
    with contextlib.suppress(ProcessLookupError):  # kernels left behind by a killed server
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


class JupyterLab:
    """``jupyter lab`` from this environment on 127.0.0.1, with its own config and runtime folders.

    Parameters
    ----------
    root : Path
        The folder it serves (a copy of the notebooks: running them saves them).
    home : Path
        An empty folder for the Jupyter config, runtime and data folders, IPython's folder
        and the server's log.
    """

    def __init__(self, root: Path, home: Path, *, timeout: float = 60.0):
        self.root = root
        self.port = free_port()
        self.token = secrets.token_hex(24)
        self.base = f"http://127.0.0.1:{self.port}"
        self.log_path = home / "server.log"
        config = home / "config"
        for name, values in LAB_SETTINGS.items():
            path = config / "lab" / "user-settings" / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(values))
        no_news = {"news_url": None, "check_for_updates_class": "jupyterlab.NeverCheckForUpdate"}
        (config / "jupyter_server_config.json").write_text(json.dumps({"LabApp": no_news}))
        env = dict(
            os.environ,
            JUPYTER_CONFIG_DIR=str(config),
            JUPYTER_RUNTIME_DIR=str(home / "runtime"),
            JUPYTER_DATA_DIR=str(home / "data"),  # the environment's share/jupyter is still searched
            IPYTHONDIR=str(home / "ipython"),
        )
        env.pop("MPLBACKEND", None)  # CI sets Agg; a learner's kernel draws inline
        cmd = [
            sys.executable, "-m", "jupyter", "lab", "--no-browser", "--allow-root",
            "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
            f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={root}",
        ]  # fmt: skip
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(
                cmd, env=env, cwd=root, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
        try:
            self._wait_ready(timeout)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited with {self.proc.returncode}:\n{self.log_tail()}")
            with contextlib.suppress(OSError):
                self.api("/api/status")
                return
            time.sleep(0.2)
        raise RuntimeError(f"jupyter lab did not answer /api/status within {timeout} s:\n{self.log_tail()}")

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])

    def api(self, path: str, method: str = "GET"):
        """JSON answer of the server's REST API (authenticated with the token)."""
        request = urllib.request.Request(
            self.base + path, method=method, headers={"Authorization": f"token {self.token}"}
        )
        with urllib.request.urlopen(request, timeout=10) as response:
            body = response.read()
        return json.loads(body) if body else None

    def url(self, notebook: str, workspace: str) -> str:
        """Open ``notebook`` in a fresh workspace of its own (no tabs restored from before)."""
        quoted = urllib.parse.quote(notebook)
        return f"{self.base}/lab/workspaces/{workspace}/tree/{quoted}?reset&token={self.token}"

    def session(self, notebook: str) -> dict | None:
        """The server's session of ``notebook`` (with its kernel), or None."""
        for s in self.api("/api/sessions"):
            if s.get("path") == notebook:
                return s
        return None

    def stop(self) -> None:
        stop_process(self.proc)


@contextlib.contextmanager
def chromium(executable: str):
    """A headless Chromium driven by Playwright; closed (with Playwright's driver) on exit."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS, headless=True)
        try:
            yield browser
        finally:
            browser.close()


def loopback_only(context) -> list[str]:
    """Abort every request of ``context`` that is not to 127.0.0.1 (or a file/data URL).

    Returns the list the aborted URLs are appended to.
    """
    blocked: list[str] = []

    def handle(route):
        url = route.request.url
        scheme = urllib.parse.urlsplit(url).scheme
        host = urllib.parse.urlsplit(url).hostname
        local = scheme in ("data", "blob", "file") or (host == "127.0.0.1" and scheme in ("http", "ws"))
        if local:
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    context.route("**/*", handle)
    return blocked
