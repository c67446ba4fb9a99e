"""Shared fixtures: random states that exercise the awkward corners."""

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
