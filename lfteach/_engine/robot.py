"""One robot's sensor readers and motion on Python floats, for the single run.

Each function here has the name, the signature and the return type of its
textbook namesake in :mod:`lfteach.sensors` or :mod:`lfteach.kinematics`, and
gives the same result for the input the system passes: a pose or a pair of
wheel speeds of one robot (floats, or a 1-D float array), a
``numpy.random.Generator`` and validated parameters. Equal, or within 1e-12
where ``math`` and numpy round a sine or a hypotenuse differently in the last
bit. The readers make the same random draws in the same order (one
``standard_normal(2)`` per reading, available or not), so a run draws the same
stream with these as with the textbook.

What they skip is the checking: a bad parameter is the textbook's to explain,
and none reaches the system (its configs are validated when they are built).
Held equal to the textbook by ``tests/test_engine_robot.py``.
"""

from __future__ import annotations

import math

import numpy as np

from lfteach._engine.floats import wrap_angle
from lfteach.sensors import ABSURD_POSITION_M

__all__ = [
    "body_to_wheel",
    "camera_reading_valid",
    "encoder_reading_valid",
    "gps_fix_to_fuse",
    "gps_fix_valid",
    "read_camera",
    "read_encoders",
    "read_gps",
    "unicycle_step_floats",
]

_NAN2 = (math.nan, math.nan)


def _floats(z):
    """The entries of one reading or pose as Python floats (a list or tuple is taken as it is)."""
    return z.tolist() if type(z) is np.ndarray else z


def _normals(rng, noise):
    """The two standard normal draws of one reading: from ``rng``, or the ``noise`` given instead."""
    return (rng.standard_normal(2) if noise is None else np.asarray(noise, dtype=float)).tolist()


def _clip(z: float, lo: float, hi: float) -> float:
    """``np.clip`` on one float: NaN stays NaN (both comparisons are false)."""
    return lo if z < lo else (hi if z > hi else z)


# --------------------------------------------------------------------------- GPS
def read_gps(
    xy_true,
    rng: np.random.Generator | None = None,
    *,
    noise_std: float = 0.5,
    map_size: float | None = None,
    available=True,
    noise=None,
) -> np.ndarray:
    """:func:`lfteach.sensors.read_gps` for one robot."""
    xy = _floats(xy_true)
    n0, n1 = _normals(rng, noise)
    if not available:
        return np.array(_NAN2)
    z0, z1 = xy[0] + noise_std * n0, xy[1] + noise_std * n1
    if map_size is not None:
        z0, z1 = _clip(z0, 0.0, map_size), _clip(z1, 0.0, map_size)
    return np.array([z0, z1])


def gps_fix_valid(z, map_size: float | None = None, margin: float = 10.0) -> bool:
    """:func:`lfteach.sensors.gps_fix_valid` for one fix."""
    for c in _floats(z):
        if not (math.isfinite(c) and abs(c) < ABSURD_POSITION_M):
            return False
        if map_size is not None and not (-margin <= c <= map_size + margin):
            return False
    return True


def gps_fix_to_fuse(z, xy_estimate, map_size: float | None = None) -> np.ndarray:
    """:func:`lfteach.sensors.gps_fix_to_fuse` for one fix."""
    z0, z1 = _floats(z)
    if map_size is None:
        return np.array([z0, z1])
    e = _floats(xy_estimate)
    out = []
    for c, x in ((z0, e[0]), (z1, e[1])):
        out.append(math.nan if (c <= 0.0 and x <= 0.0) or (c >= map_size and x >= map_size) else c)
    return np.array(out)


# ---------------------------------------------------------------------- encoders
def read_encoders(
    wheel_speeds_true,
    rng: np.random.Generator | None = None,
    *,
    noise_std: float = 0.05,
    max_wheel_speed: float | None = None,
    noise=None,
) -> np.ndarray:
    """:func:`lfteach.sensors.read_encoders` for one pair of wheels."""
    w0, w1 = _floats(wheel_speeds_true)
    n0, n1 = _normals(rng, noise)
    z0, z1 = w0 + noise_std * n0, w1 + noise_std * n1
    if max_wheel_speed is not None:
        m = max_wheel_speed
        z0, z1 = _clip(z0, -m, m), _clip(z1, -m, m)
    return np.array([z0, z1])


def encoder_reading_valid(z, max_wheel_speed: float) -> bool:
    """:func:`lfteach.sensors.encoder_reading_valid` for one reading."""
    return all(math.isfinite(c) and abs(c) <= max_wheel_speed for c in _floats(z))


# ------------------------------------------------------------------------ camera
def read_camera(
    x_true,
    leader_xy_true,
    rng: np.random.Generator | None = None,
    *,
    range_std: float = 0.05,
    bearing_std: float = np.radians(1.0),
    available=True,
    noise=None,
) -> np.ndarray:
    """:func:`lfteach.sensors.read_camera` for one follower."""
    x, lead = _floats(x_true), _floats(leader_xy_true)
    dx, dy = lead[0] - x[0], lead[1] - x[1]
    d = math.hypot(dx, dy)
    alpha = wrap_angle(math.atan2(dy, dx) - x[2])
    n0, n1 = _normals(rng, noise)
    if not available:
        return np.array(_NAN2)
    return np.array([abs(d + n0 * range_std), wrap_angle(alpha + n1 * bearing_std)])


def camera_reading_valid(
    z, *, min_range: float = 0.2, max_range: float = np.inf, field_of_view: float = 2 * np.pi
) -> bool:
    """:func:`lfteach.sensors.camera_reading_valid` for one reading."""
    d, a = _floats(z)
    return (
        math.isfinite(d) and math.isfinite(a) and min_range < d <= max_range and abs(a) <= field_of_view / 2.0
    )


# -------------------------------------------------------------------- kinematics
def unicycle_step_floats(x, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """:func:`lfteach.kinematics.unicycle_step` for one robot: Eq. (2) on floats, the pose as a tuple."""
    px, py, th = x
    return px + v * math.cos(th) * dt, py + v * math.sin(th) * dt, wrap_angle(th + omega * dt)


def body_to_wheel(v, omega, wheel_radius: float, wheel_base: float) -> tuple[float, float]:
    """:func:`lfteach.kinematics.body_to_wheel` for one command of Python floats."""
    r, b = wheel_radius, wheel_base
    return (v - omega * b / 2.0) / r, (v + omega * b / 2.0) / r
