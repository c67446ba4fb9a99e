"""Checks for the exercises of notebook 02 (dead reckoning).

* :func:`check_integrate_encoders`: a function that dead-reckons a series of
  wheel-speed readings (compared with :func:`lfteach.dead_reckoning.integrate_encoders`);
* :func:`check_heading_std`: the heading's standard deviation after N steps of
  noisy encoders, a random walk that grows like ``sqrt(N)``;
* :func:`check_lateral_std`: the sideways standard deviation after N steps of a
  straight drive, which grows like ``N ** 1.5``;
* :func:`check_radius_drift`: the sideways drift from a wheel radius that is off by a
  fraction, a systematic error that grows like ``t ** 2``.

Examples
--------
>>> import numpy as np
>>> def heading_std(n_steps, dt, noise_std, wheel_radius, wheel_base):
...     return np.sqrt(n_steps) * dt * np.sqrt(2) * wheel_radius * noise_std / wheel_base
>>> check_heading_std(heading_std).status
'correct'
>>> def too_fast(n_steps, dt, noise_std, wheel_radius, wheel_base):
...     return n_steps * dt * np.sqrt(2) * wheel_radius * noise_std / wheel_base
>>> print(check_heading_std(too_fast).message)
for (100, 0.05, 0.05, 0.05, 0.3) expected 0.00589256, got 0.0589256.
it grows like N, not sqrt(N): ...
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from lfteach.angles import wrap_angle
from lfteach.dead_reckoning import integrate_encoders
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    call_attempt,
    check_function,
    incorrect,
    known_mistake,
    not_attempted,
)
from lfteach.kinematics import wheel_to_body
from lfteach.progress import exercise

__all__ = ["check_heading_std", "check_integrate_encoders", "check_lateral_std", "check_radius_drift"]


# ------------------------------------------------------------------ integrating encoder readings
def _readings(seed: int, n: int, left: float, right: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([left, right]) + 0.5 * rng.standard_normal((n, 2))


_INTEGRATE_CASES = [
    # x0, readings (N, 2), dt, r, b
    (np.array([0.0, 0.0, 0.0]), np.full((5, 2), 10.0), 0.1, 0.05, 0.30),
    (np.array([1.0, -2.0, 2.9]), _readings(1, 12, 9.0, 12.0), 0.2, 0.05, 0.30),   # crosses +pi
    (np.array([-3.0, 4.0, -0.5]), _readings(2, 8, 14.0, 6.0), 0.1, 0.08, 0.40),
]


def _integrate_variant(x0, readings, dt, r, b, *, wrap=True, swap=False, new_heading=False, radius=True):
    """Dead reckoning with one known mistake switched on (for the diagnosis)."""
    w = readings[:, ::-1] if swap else readings
    xs = [np.array(x0, dtype=float)]
    for wl, wr in w:
        v, omega = wheel_to_body(wl, wr, r if radius else 1.0, b)
        if not radius:
            omega *= r
        px, py, th = xs[-1]
        th_new = th + omega * dt
        th_move = th_new if new_heading else th
        xs.append(np.array([px + v * math.cos(th_move) * dt, py + v * math.sin(th_move) * dt,
                            wrap_angle(th_new) if wrap else th_new]))
    return np.array(xs)


def _diagnose_integrate(got, expected, args) -> str | None:
    return known_mistake(got, [
        (_integrate_variant(*args, wrap=False),
         "the heading is not wrapped: after crossing +/-pi it left [-pi, pi). Wrap it after every step."),
        (_integrate_variant(*args, swap=True),
         "the robot turns the wrong way: the readings are [omega_l, omega_r] (left first), and "
         "omega = r (omega_r - omega_l) / b."),
        (_integrate_variant(*args, new_heading=True),
         "each step moved along the NEW heading: update x and y with theta_k first, then theta."),
        (_integrate_variant(*args, radius=False),
         "the forward speed is missing the wheel radius: v = r (omega_l + omega_r) / 2, in m/s."),
    ])


@exercise("02", 1)
def check_integrate_encoders(fn: Callable) -> Feedback:
    """Check ``fn(x0, readings, dt, wheel_radius, wheel_base) -> poses``.

    Parameters
    ----------
    fn : callable
        The learner's dead reckoning: ``x0`` shape (3,) (m, m, rad), ``readings``
        shape (N, 2) of ``[omega_l, omega_r]`` in rad/s, ``dt`` in s, ``r`` and
        ``b`` in m; returns the poses, shape (N + 1, 3), starting with ``x0``.

    Returns
    -------
    Feedback
        Names the mistake for a missing start pose, a missing wrap, swapped
        wheels, the new heading used for the move, and a missing wheel radius.
    """
    name = "integrate_encoders"
    x0, readings, *rest = _INTEGRATE_CASES[0]
    try:
        got = call_attempt(fn, x0.copy(), readings.copy(), *rest)
    except NotAttempted:
        return not_attempted(name)
    except Exception as exc:
        return incorrect(name, f"calling it on 5 readings raised {type(exc).__name__}: {exc}")
    if np.shape(got) == (len(readings), 3):
        return incorrect(name, f"it returned {len(readings)} poses for {len(readings)} readings; return "
                               f"{len(readings) + 1}, starting with x0 (poses[0] = x0).")
    return check_function(
        fn, integrate_encoders, _INTEGRATE_CASES, name=name, diagnose=_diagnose_integrate,
        what="matches lfteach.dead_reckoning.integrate_encoders on 3 series of readings, one of them "
             "crossing the +/-pi cut.",
    )


# ------------------------------------------------------------------ the heading's random walk
_STD_CASES = [
    (100, 0.05, 0.05, 0.05, 0.30),
    (400, 0.1, 0.05, 0.05, 0.30),
    (7, 0.5, 0.2, 0.10, 0.50),
    (2500, 0.02, 0.5, 0.03, 0.25),
]


def _heading_std(n_steps, dt, noise_std, wheel_radius, wheel_base) -> float:
    sigma_omega = math.sqrt(2.0) * wheel_radius * noise_std / wheel_base
    return math.sqrt(n_steps) * dt * sigma_omega


def _diagnose_heading(got, expected, args) -> str | None:
    n, dt = args[:2]
    return known_mistake(got, [
        (expected * math.sqrt(n),
         "it grows like N, not sqrt(N): the N heading increments are independent, so their "
         "VARIANCES add up (N times the variance of one), and the std is the square root of that."),
        (expected**2, "that is the variance; the question asks for the standard deviation, its square root."),
        (expected / math.sqrt(2),
         "a factor sqrt(2) is missing: omega = r (omega_r - omega_l) / b has TWO independent noisy "
         "readings, so its variance is r^2 (s^2 + s^2) / b^2."),
        (expected / 2,
         "half the answer: omega = r (omega_r - omega_l) / b has variance r^2 (s^2 + s^2) / b^2; it "
         "looks like the two readings were averaged, as for v, instead of subtracted."),
        (expected * 2, "twice too large: the wheel base b is the lever of omega, not b / 2."),
        (expected / dt, "dt is missing: each step adds omega dt to the heading, so one step's std is "
                        "sigma_omega dt."),
        (expected / math.sqrt(n), "that is the std of ONE step's heading increment; after N steps the "
                                  "heading holds the sum of N independent increments."),
        (expected / n, "that shrinks with N, like the std of an AVERAGE; the heading is the SUM of the "
                       "N increments, so its spread grows."),
    ])


@exercise("02", 2)
def check_heading_std(fn: Callable) -> Feedback:
    """Check ``fn(n_steps, dt, noise_std, wheel_radius, wheel_base) -> std`` of the heading, rad.

    The heading of a robot dead-reckoning with encoder noise ``noise_std`` on each
    wheel (rad/s), started with no uncertainty, after ``n_steps`` steps of ``dt``.

    Parameters
    ----------
    fn : callable
        The learner's function; returns a float in rad.

    Returns
    -------
    Feedback
        Names the mistake for growth like N, a variance instead of a std, a
        missing or misplaced sqrt(2), b / 2, a missing dt and an average for a sum.
    """
    return check_function(
        fn, _heading_std, _STD_CASES, name="heading_std", rtol=1e-6, diagnose=_diagnose_heading,
        what="sqrt(N) dt sqrt(2) r sigma / b on 4 cases: the heading is a random walk.",
    )


# ------------------------------------------------------------------ the sideways drift
_LATERAL_CASES = [
    # n_steps, dt, speed, noise_std, r, b  (large N: the N^3 / 3 approximation is accepted)
    (600, 0.1, 0.5, 0.05, 0.05, 0.30),
    (2400, 0.05, 1.0, 0.05, 0.05, 0.30),
    (1000, 0.02, 2.0, 0.5, 0.03, 0.25),
]
_LATERAL_RTOL = 5e-3


def _lateral_std(n_steps, dt, speed, noise_std, wheel_radius, wheel_base) -> float:
    sigma_omega = math.sqrt(2.0) * wheel_radius * noise_std / wheel_base
    n = n_steps
    return speed * dt**2 * sigma_omega * math.sqrt((n - 1) * n * (2 * n - 1) / 6)


def _diagnose_lateral(got, expected, args) -> str | None:
    n, dt, v, s, r, b = args
    sw = math.sqrt(2.0) * r * s / b
    power = None
    try:
        g = float(got)
        if g > 0:
            # which power of N fits, with the right prefactor
            power = math.log(g / (v * dt**2 * sw)) / math.log(n)
    except (TypeError, ValueError):
        pass
    known = known_mistake(got, [
        (expected**2, "that is the variance; take its square root."),
        (expected / v, "the speed is missing: a heading error theta moves the robot sideways at v theta."),
        (expected * math.sqrt(3), "a factor 1/sqrt(3) is missing: sum k^2 for k < N is about N^3 / 3."),
        (v * dt * sw * dt * math.sqrt(n), "that grows like sqrt(N), the heading's law: the sideways error "
                                          "adds up the heading errors, which themselves grow."),
    ], rtol=2 * _LATERAL_RTOL)
    if known:
        return known
    if power is not None and abs(power - round(power * 2) / 2) < 0.02 and round(power * 2) != 3:
        return (f"it grows like N^{power:.1f}; the sideways std should grow like N^1.5. Write y_N as a "
                "sum of the heading errors, and the heading errors as sums of the noise.")
    return None


@exercise("02", 3)
def check_lateral_std(fn: Callable) -> Feedback:
    """Check ``fn(n_steps, dt, speed, noise_std, wheel_radius, wheel_base) -> std`` of the sideways error, m.

    A robot driving straight along +x at ``speed`` m/s, dead reckoning with
    encoder noise ``noise_std`` rad/s per wheel, started with no uncertainty.
    Both the exact sum and its large-N form ``N ** 1.5 / sqrt(3)`` are accepted
    (the cases have N >= 600, where they agree to 0.2%).

    Parameters
    ----------
    fn : callable
        The learner's function; returns a float in m.

    Returns
    -------
    Feedback
    """
    return check_function(
        fn, _lateral_std, _LATERAL_CASES, name="lateral_std", rtol=_LATERAL_RTOL, atol=0.0,
        diagnose=_diagnose_lateral,
        what="v dt^2 sigma_omega sqrt(sum of k^2) ~ v dt^2 sigma_omega N^1.5 / sqrt(3) on 3 cases.",
    )


# ------------------------------------------------------------------ a systematic error: one wheel too big
_RADIUS_CASES = [
    # duration (s), speed (m/s), eps (the right wheel's radius is (1 + eps) r), wheel base b (m)
    (10.0, 0.4, 0.01, 0.30),
    (20.0, 0.3, 0.005, 0.30),
    (4.0, 1.5, 0.02, 0.50),
    (30.0, 0.2, -0.01, 0.30),     # the right wheel is the smaller one: the robot curves right
]
_RADIUS_RTOL = 0.02
_RADIUS_DT = 0.01                 # the simulation's step (s)
_RADIUS_R = 0.05                  # the simulation's wheel radius (m); the answer does not depend on it


@functools.lru_cache(maxsize=16)
def _radius_drift(duration, speed, eps, wheel_base) -> float:
    """The sideways offset (m) of the true robot from its dead-reckoned path, by simulation.

    Both encoders read ``speed / r``; dead reckoning, which takes both radii to be ``r``, says
    the robot drives straight along +x. The truth is a robot whose right rim moves ``1 + eps``
    times as fast: the same readings with the right one scaled by ``1 + eps``.
    """
    n = round(duration / _RADIUS_DT)
    wheel = speed / _RADIUS_R
    told = np.tile([wheel, wheel], (n, 1))
    truth = integrate_encoders(np.zeros(3), told * [1.0, 1.0 + eps], _RADIUS_DT, _RADIUS_R, wheel_base)
    estimate = integrate_encoders(np.zeros(3), told, _RADIUS_DT, _RADIUS_R, wheel_base)
    return float(truth[-1, 1] - estimate[-1, 1])


def _radius_leading(duration, speed, eps, wheel_base) -> float:
    """The small-angle closed form, ``eps v^2 t^2 / (2 b)``."""
    return eps * speed**2 * duration**2 / (2.0 * wheel_base)


def _diagnose_radius(got, expected, args) -> str | None:
    t, v, eps, b = args
    lead = _radius_leading(*args)
    known = known_mistake(got, [
        (-lead, "the sign is flipped: a larger right wheel (eps > 0) rolls further, so the robot curves "
                "LEFT, to +y (and to -y for eps < 0). Return the true y minus the estimate's, which is 0."),
        (2 * lead, "twice the simulated offset. Either the final heading error was multiplied by the whole "
                   "distance (the heading error grows from 0, so on average it is half its final value), "
                   "or the turn rate used b / 2 (omega = (difference of the rim speeds) / b)."),
        (eps * v * t / b, "that is the heading error in radians, eps v t / b. The sideways offset, in "
                          "metres, adds up the sideways speed v theta over the drive."),
        (lead / v, "one factor of v is missing: the turn rate eps v / b grows with the speed, and a heading "
                   "error theta moves the robot sideways at v theta."),
        (100 * lead, "100 times too large: eps is a fraction (0.01 for 1 %), already; do not multiply it by "
                     "100."),
        (lead / 100, "100 times too small: eps is a fraction (0.01 for 1 %), already; do not divide it by "
                     "100."),
    ], rtol=2 * _RADIUS_RTOL)
    if known:
        return known
    try:
        g = float(got)
        power = math.log(g / (eps * v**2 / (2.0 * b))) / math.log(t) if g * eps > 0 else None
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        power = None
    if power is not None and not math.isfinite(power):
        power = None
    if power is not None and abs(power - round(power * 2) / 2) < 0.02 and round(power * 2) != 4:
        return (f"it grows like t^{power:.1f}; a constant error grows the heading like t and the "
                "sideways offset like t^2. (Random noise gave sqrt(t) and t^1.5: this error does "
                "not average out.)")
    return ("a constant turn rate eps v / b makes the heading error grow like t; the sideways offset "
            "is the sum of v theta dt over the drive.")


@exercise("02", 4)
def check_radius_drift(fn: Callable) -> Feedback:
    """Check ``fn(duration, speed, eps, wheel_base) -> offset``, the drift from a wheel that is too big (m).

    The robot's right wheel has radius ``(1 + eps) r``, but dead reckoning takes it to be ``r``.
    Both encoders read ``speed / r``: the estimate drives straight along +x, the robot a
    curve. The answer is the true ``y`` after ``duration`` seconds (the estimate's is 0),
    compared with a simulation of both (Eq. 2 in steps of 0.01 s) to within 2 %, so the
    small-angle form ``eps v^2 t^2 / (2 b)`` passes.

    Parameters
    ----------
    fn : callable
        The learner's closed form; ``duration`` in s, ``speed`` in m/s, ``eps`` a fraction
        (0.01 for 1 %), ``wheel_base`` in m; returns a float in m.

    Returns
    -------
    Feedback
        Names the mistake for a flipped sign, a factor 2 (the final heading error times the
        distance, or b / 2), the heading error for the offset, a missing factor of v, eps
        taken as a percentage, and a wrong power of t.

    Examples
    --------
    >>> check_radius_drift(lambda t, v, eps, b: eps * v**2 * t**2 / (2 * b)).status
    'correct'
    >>> print(check_radius_drift(lambda t, v, eps, b: eps * v * t / b).message)
    for (10, 0.4, 0.01, 0.3) expected 0.267336, got 0.133333.
    that is the heading error in radians, ...
    """
    return check_function(
        fn, _radius_drift, _RADIUS_CASES, name="radius_drift", rtol=_RADIUS_RTOL, atol=0.0,
        diagnose=_diagnose_radius,
        what="agrees within 2 % with a simulation of the true robot and its dead reckoning on 4 drives, "
             "one with the right wheel the smaller: eps v^2 t^2 / (2 b), growing like t^2.",
    )
