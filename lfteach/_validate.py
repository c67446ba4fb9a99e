"""Input checks shared by every module: one clear ``ValueError`` naming the field.

A learner who passes ``dt=-0.1`` or a 2x3 covariance should read *what* is wrong
in one line, not a traceback from deep inside numpy, and never get a silent NaN.
Every public function that takes a parameter from a user calls one of these.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "PSD_RTOL",
    "SYMMETRY_RTOL",
    "as_float",
    "bool_or_array",
    "check_count",
    "check_covariance",
    "check_finite",
    "check_nonnegative",
    "check_positive",
    "check_probability",
    "check_rng",
    "check_vector",
]


def as_float(name: str, value) -> float:
    """Return ``value`` as a float (NaN and inf pass); raise ``ValueError`` naming ``name`` if no number.

    A bool or a string is no number here, although ``float()`` takes them.
    """
    if isinstance(value, bool | str | bytes):
        raise ValueError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    return out


_INF = math.inf


def check_finite(name: str, value) -> float:
    """Return ``value`` as a float; raise ``ValueError`` naming ``name`` if NaN/inf."""
    if type(value) is float and -_INF < value < _INF:   # the common case, checked first
        return value
    out = as_float(name, value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {out!r}")
    return out


def check_positive(name: str, value) -> float:
    """Return ``value`` as a float; it must be finite and > 0."""
    if type(value) is float and 0.0 < value < _INF:
        return value
    out = check_finite(name, value)
    if out <= 0.0:
        raise ValueError(f"{name} must be > 0, got {out!r}")
    return out


def check_nonnegative(name: str, value) -> float:
    """Return ``value`` as a float; it must be finite and >= 0."""
    if type(value) is float and 0.0 <= value < _INF:
        return value
    out = check_finite(name, value)
    if out < 0.0:
        raise ValueError(f"{name} must be >= 0, got {out!r}")
    return out


def check_probability(name: str, value) -> float:
    """Return ``value`` as a float in [0, 1]."""
    out = check_finite(name, value)
    if not 0.0 <= out <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {out!r}")
    return out


def check_vector(name: str, value, size: int | None = None, *, finite: bool = True) -> np.ndarray:
    """Return ``value`` as a float array whose last axis has ``size`` entries."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None
    if arr.ndim == 0:
        raise ValueError(f"{name} must be a vector, got the scalar {value!r}")
    if size is not None and arr.shape[-1] != size:
        raise ValueError(f"{name} must have {size} entries on its last axis, got shape {arr.shape}")
    if finite and not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()!r}")
    return arr


#: A covariance is symmetric when ``|P - P^T| <= SYMMETRY_RTOL * max|P|`` (round-off of its products).
SYMMETRY_RTOL = 1e-9
#: ... and positive semi-definite when no eigenvalue is below ``-PSD_RTOL * max|P|`` (eigvalsh's round-off).
PSD_RTOL = 1e-12


def check_covariance(
    name: str, value, n: int | None = None, *, positive_definite: bool = True
) -> np.ndarray:
    """Return ``value`` as a float array ``(..., n, n)``: finite, symmetric, and PD or PSD.

    Symmetry is checked to a relative tolerance of ``SYMMETRY_RTOL``. With
    ``positive_definite=False`` the matrix may be singular (a process noise
    ``Q`` with a zero block), but no eigenvalue may be negative.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value
    if arr.ndim < 2 or arr.shape[-1] != arr.shape[-2]:
        raise ValueError(f"{name} must be a square matrix, got shape {np.shape(value)}")
    if n is not None and arr.shape[-1] != n:
        raise ValueError(f"{name} must be {n}x{n}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.abs(arr).max(initial=0.0)), 1e-300)
    if np.abs(arr - np.swapaxes(arr, -1, -2)).max(initial=0.0) > SYMMETRY_RTOL * scale:
        raise ValueError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(arr)
    if positive_definite:
        if (eig <= 0.0).any():
            raise ValueError(f"{name} must be positive definite (smallest eigenvalue {eig.min():.3g})")
    elif (eig < -PSD_RTOL * scale).any():
        raise ValueError(f"{name} must be positive semi-definite (smallest eigenvalue {eig.min():.3g})")
    return arr


def check_count(name: str, value, minimum: int = 0) -> int:
    """Return ``value`` as an int; it must be a whole number (not a bool, not a float) >= ``minimum``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_rng(rng) -> np.random.Generator:
    """Return ``rng`` if it is a ``numpy.random.Generator``; every random draw comes from one."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(
            "rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


def bool_or_array(ok: np.ndarray):
    """A Python ``bool`` for a 0-d result, the boolean array otherwise."""
    return bool(ok) if ok.ndim == 0 else ok
