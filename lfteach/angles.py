"""Angles on the circle: the one place in the project where angles are wrapped.

A heading is a point on a circle, not a number on a line: 3.1 rad and -3.1 rad
are 0.08 rad apart, not 6.2. Every motion step (Eq. 2), every bearing (Eq. 14)
and every angular residual (Eq. 21, see erratum 4) goes through
:func:`wrap_angle` or :func:`angle_diff`, so the convention lives here once:
angles are wrapped to the half-open interval ``[-pi, pi)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["angle_diff", "wrap_angle"]

_TWO_PI = 2.0 * np.pi


def wrap_angle(angle):
    """Wrap an angle to ``[-pi, pi)``.

    Implements the heading wrap of Eq. (2) and of the bearing in Eq. (14) (erratum 4).

    Parameters
    ----------
    angle : float or array_like, shape (...)
        Angle in radians, any magnitude.

    Returns
    -------
    float or ndarray, shape (...)
        The same angle in ``[-pi, pi)``. A Python ``float`` for scalar input.
        NaN and +/-inf give NaN (there is no angle to wrap), without a warning.

    Examples
    --------
    >>> wrap_angle(3 * np.pi / 2)
    -1.5707963267948966
    >>> wrap_angle(np.pi)          # the interval is half-open
    -3.141592653589793
    >>> wrap_angle([0.5, -7.0]).round(4)
    array([ 0.5   , -0.7168])
    """
    a = np.asarray(angle, dtype=float)
    a = np.where(np.isfinite(a), a, np.nan)  # no angle to wrap; NaN passes through fmod quietly
    # (a + pi) mod 2 pi, then back by pi: fmod keeps the sign of a + pi, so add 2 pi where negative
    out = np.fmod(a + np.pi, _TWO_PI)
    out = np.where(out < 0.0, out + _TWO_PI, out) - np.pi
    # a tiny negative a + pi rounds up to exactly 2 pi; fold that edge back
    out = np.where(out >= np.pi, out - _TWO_PI, out)
    return out.item() if out.ndim == 0 else out


def angle_diff(a, b):
    """Signed smallest difference ``a - b`` between two angles, in ``[-pi, pi)``.

    Implements the wrapped bearing innovation of Eq. (21) (erratum 4).

    This is the residual for any angular quantity: a heading error, a bearing
    innovation ``z_alpha - h_alpha(x)``.

    Parameters
    ----------
    a, b : float or array_like, shape (...)
        Angles in radians; they broadcast against each other.

    Returns
    -------
    float or ndarray, shape (...)
        ``wrap_angle(a - b)``; a Python ``float`` for scalar input.

    Examples
    --------
    >>> round(angle_diff(-np.pi + 0.01, np.pi - 0.01), 6)   # across the cut
    0.02
    >>> angle_diff(0.3, 0.1) > 0
    True
    """
    return wrap_angle(np.subtract(a, b, dtype=float))
