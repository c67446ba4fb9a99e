"""Shared fixtures: random states for the awkward corners; the static site built beside the suite."""

import numpy as np
import pytest

N_STATES = 250


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture
def poses(rng):
    """250 poses on the map; a fifth of them within 1e-3 rad of the +/-pi cut."""
    n = N_STATES
    xs = np.column_stack(
        [rng.uniform(0, 50, n), rng.uniform(0, 50, n), rng.uniform(-np.pi, np.pi, n)]
    )
    k = n // 5
    near_cut = np.pi + rng.uniform(-1e-3, 1e-3, k)
    xs[:k, 2] = (near_cut + np.pi) % (2 * np.pi) - np.pi
    return xs


@pytest.fixture
def leaders(rng, poses):
    """A leader position around each pose, 0.5-10 m away, never with dy = 0."""
    n = len(poses)
    d = rng.uniform(0.5, 10.0, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    # keep |dy| >= 0.05 d, so the paper's d alpha / d x error is visible everywhere
    phi = np.where(np.abs(np.sin(phi)) < 0.05, phi + 0.3, phi)
    return poses[:, :2] + np.column_stack([d * np.cos(phi), d * np.sin(phi)])


def pytest_terminal_summary(terminalreporter, config):
    """Say where the browser tests put their screenshots (tests/browser_util.py)."""
    from browser_util import SCREENSHOTS_KEY

    folder = config.stash.get(SCREENSHOTS_KEY, None)
    if folder is not None:
        terminalreporter.write_line(f"browser screenshots (what a learner sees): {folder}")


# ----------------------------------------------------------------- the static site, built beside the suite
#: The running build of the whole static site that tests/test_site.py checks (see below).
SITE_BUILD = pytest.StashKey[dict]()
#: What the background process runs: every lesson, a cell timeout far above the slowest cell (< 15 s).
_SITE_SCRIPT = """
import sys
from lfteach import site
from lfteach.course import COURSE
site.build_site(sys.argv[1], notebooks=[les.number for les in COURSE], progress=print, timeout=120)
"""


def pytest_collection_finish(session):
    """Start building the static site as soon as the tests are collected, if test_site will check it.

    Building it executes all fourteen worked notebooks: about a minute of work,
    mostly one kernel at a time. In a process of its own it runs on the second
    core beside the rest of the suite, and ``test_site``'s ``built`` fixture waits
    for it. The process runs the library's own ``build_site``.
    """
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    wanted = any(item.path.name == "test_site.py" and "built" in getattr(item, "fixturenames", ())
                 for item in session.items)  # fmt: skip
    if not wanted:
        return
    root = Path(tempfile.mkdtemp(prefix="lfteach-test-site-"))
    log = open(root / "build.log", "w+")  # closed in pytest_sessionfinish
    proc = subprocess.Popen([sys.executable, "-c", _SITE_SCRIPT, str(root / "site")],
                            stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    session.config.stash[SITE_BUILD] = {"proc": proc, "out": root / "site", "log": log, "root": root}


def pytest_sessionfinish(session):
    """Stop a build nobody waited for (a failed or interrupted session) and remove its folder."""
    import shutil

    job = session.config.stash.get(SITE_BUILD, None)
    if job is not None:
        if job["proc"].poll() is None:
            job["proc"].kill()
            job["proc"].wait()
        job["log"].close()
        shutil.rmtree(job["root"], ignore_errors=True)
