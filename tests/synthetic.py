"""Hand-built SimResults with known values, so result and plotting tests need no simulation.

Loaded by the test modules as a pytest plugin (``pytest_plugins = ["synthetic"]``),
which provides the fixtures below. (A plain ``import synthetic`` would trip
``tests/test_readme.py``'s check that every import is a declared dependency.)
``--doctest-modules`` imports this file before the plugin is registered, so it
opts out of assertion rewriting (PYTEST_DONT_REWRITE); it asserts nothing.

The default run: ``n_steps`` samples at ``dt = 0.1`` s; the leader drives along
``y = 10`` m at 1 m/s from ``x = 5`` m (heading 0); follower k drives the same
line exactly ``3 k`` m behind it, so every following distance is exactly the
desired 3 m. Every EKF estimate is the truth shifted by +0.3 m in x (position
error 0.3 m everywhere), the filtered estimate by +0.4 m in y, and the heading
estimate is 0.05 rad low. The covariance is ``diag(0.04, 0.09, 0.01)``
(sigma_x 0.2 m, sigma_y 0.3 m). The leader has GPS (mode ``GPS_OK``, fixes 0.5 m
off in x every 10th step); the followers have none. No events, no faults.
Tests change the fields they need and build the result themselves.
"""

from __future__ import annotations

import numpy as np
import pytest

from lfteach.result import GPS_NONE, GPS_OK, LINK_NONE, LINK_OK, SimResult

DT = 0.1
SPEED = 1.0
DESIRED = 3.0
EST_DX = 0.3
FILT_DY = 0.4
HEADING_BIAS = 0.05
GPS_DX = 0.5
SIGMAS = (0.2, 0.3, 0.1)


def synthetic_fields(n_steps: int = 201, n_followers: int = 2) -> dict:
    """The keyword arguments of the default synthetic SimResult, as writable arrays."""
    N, R = n_steps, n_followers + 1
    t = np.arange(N) * DT
    truth = np.zeros((N, R, 3))
    for k in range(R):
        truth[:, k, 0] = 5.0 + SPEED * t - DESIRED * k
        truth[:, k, 1] = 10.0
    estimate = truth.copy()
    estimate[..., 0] += EST_DX
    estimate[..., 2] -= HEADING_BIAS
    filtered = truth.copy()
    filtered[..., 1] += FILT_DY
    covariance = np.tile(np.diag(np.square(SIGMAS)), (N, R, 1, 1))
    gps = np.full((N, R, 2), np.nan)
    gps[::10, 0] = truth[::10, 0, :2] + [GPS_DX, 0.0]
    gps_mode = np.full((N, R), GPS_NONE, dtype=np.int8)
    gps_mode[:, 0] = GPS_OK
    link_mode = np.full((N, R), LINK_OK, dtype=np.int8)
    link_mode[:, 0] = LINK_NONE
    camera = np.full((N, R, 2), np.nan)
    camera[:, 1:, 0] = DESIRED
    camera[:, 1:, 1] = HEADING_BIAS
    commands = np.zeros((N, R, 2))
    commands[..., 0] = SPEED
    gps_nis = np.full((N, R), np.nan)
    gps_nis[::10, 0] = 1.0
    return {
        "t": t,
        "robots": ("leader", *(f"follower_{k}" for k in range(1, R))),
        "truth": truth,
        "estimate": estimate,
        "filtered": filtered,
        "covariance": covariance,
        "gps": gps,
        "encoders": np.full((N, R, 2), SPEED / 0.05),
        "camera": camera,
        "gps_mode": gps_mode,
        "link_mode": link_mode,
        "commands": commands,
        "gps_nis": gps_nis,
        "camera_nis": np.full((N, R), np.nan),
        "path": np.array([[0.0, 10.0], [50.0, 10.0]]),
        "desired_distance": DESIRED,
        "dt": DT,
        "seed": 3,
        "events": (),
        "scenario": {},
    }


def synthetic_result(n_steps: int = 201, n_followers: int = 2, **changes) -> SimResult:
    """The default synthetic SimResult, with any field replaced by ``changes``."""
    fields = synthetic_fields(n_steps, n_followers)
    fields.update(changes)
    return SimResult(**fields)


@pytest.fixture
def make_fields():
    """``synthetic_fields``: build the writable field dict."""
    return synthetic_fields


@pytest.fixture
def make_result():
    """``synthetic_result``: build a SimResult, replacing some fields."""
    return synthetic_result
