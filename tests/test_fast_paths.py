"""One reading, one command: the same answer as its row in a batch, and bad input rejected by name.

A single pose or reading (Python floats, the simulation's values) must give
exactly what the same values give as one row of a batch, including at the
edges (NaN, inf, values exactly on a limit). The one-robot twins on floats in
:mod:`lfteach._engine` are held to their textbook functions in
``tests/test_engine_*.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfteach import _validate, kinematics, sensors

EDGE = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    30.0,
    -30.0,
    30.000000001,
    1e6,
    -1e6,
    1e7,
    math.nan,
    math.inf,
    -math.inf,
    0.2,
    math.pi,
    -math.pi,
    55.0,
    -12.0,
]


def _pairs(rng, n=300):
    picks = rng.choice(EDGE, size=(n, 2))
    mix = rng.uniform(-70, 70, size=(n, 2))
    use_edge = rng.random((n, 2)) < 0.4
    return np.where(use_edge, picks, mix)


def test_encoder_reading_valid_single_equals_batch(rng):
    zs = _pairs(rng)
    batch = sensors.encoder_reading_valid(zs, 30.0)
    for z, b in zip(zs, batch, strict=True):
        assert sensors.encoder_reading_valid(z.tolist(), 30.0) is bool(b)
        assert sensors.encoder_reading_valid(z, 30.0) is bool(b)


@pytest.mark.parametrize("map_size", [None, 50.0])
def test_gps_fix_valid_single_equals_batch(rng, map_size):
    zs = _pairs(rng)
    batch = sensors.gps_fix_valid(zs, map_size)
    for z, b in zip(zs, batch, strict=True):
        assert sensors.gps_fix_valid(z.tolist(), map_size) is bool(b)
        assert sensors.gps_fix_valid(tuple(z.tolist()), map_size, 0.0) is bool(
            sensors.gps_fix_valid(z[None], map_size, 0.0)[0]
        )


def test_camera_reading_valid_single_equals_batch(rng):
    zs = np.abs(_pairs(rng)) * np.array([1.0, 0.05])
    zs[::3, 1] *= -1
    for fov in (2 * math.pi, math.radians(90.0)):
        batch = sensors.camera_reading_valid(zs, min_range=0.2, max_range=30.0, field_of_view=fov)
        for z, b in zip(zs, batch, strict=True):
            got = sensors.camera_reading_valid(z.tolist(), min_range=0.2, max_range=30.0, field_of_view=fov)
            assert got is bool(b)


def test_body_to_wheel_single_equals_batch(rng):
    v, w = rng.uniform(-2, 2, 300), rng.uniform(-3, 3, 300)
    wl, wr = kinematics.body_to_wheel(v, w, 0.05, 0.3)
    for i in range(300):
        assert kinematics.body_to_wheel(float(v[i]), float(w[i]), 0.05, 0.3) == (wl[i], wr[i])
    with pytest.raises(ValueError, match="wheel_radius"):
        kinematics.body_to_wheel(1.0, 0.0, -0.05, 0.3)


@pytest.mark.parametrize(
    "check", [_validate.check_finite, _validate.check_positive, _validate.check_nonnegative]
)
def test_validators_float_shortcut_keeps_every_rule(check):
    for value in (1.5, 1e-300, 2.0**60):
        assert check("x", value) == value
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match=r"^x must be finite"):
            check("x", bad)
    if check is not _validate.check_finite:
        with pytest.raises(ValueError, match=r"^x must be"):
            check("x", -1.0)
    if check is not _validate.check_positive:
        assert check("x", 0.0) == 0.0
    else:
        with pytest.raises(ValueError, match=r"^x must be > 0"):
            check("x", 0.0)
