"""Computations behind notebook 01 (kinematics): the Euler step of Eq. (2) against the exact arc.

Three pure functions, each returning the arrays one figure draws, and one draw function:

* :func:`euler_vs_exact`: one wheel-speed command held for a while, integrated
  with the Euler step of Eq. (2) and with the exact arc (the widget of the notebook);
* :func:`euler_step_errors`: the Euler error against the step length ``dt``, per
  step and over a fixed time (the log-log figure: slopes 2 and 1);
* :func:`drive_commands`: a robot driving a list of wheel-speed commands (the
  animation);
* :func:`draw_euler_vs_exact`: the figure of :func:`euler_vs_exact` on a matplotlib
  figure (the static one and the widget's).

The robot is the course's default differential drive: wheel radius 0.05 m,
wheel base 0.30 m.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_finite, check_positive, check_vector
from lfteach.kinematics import unicycle_exact_step, unicycle_step, wheel_to_body

__all__ = [
    "Drive",
    "EulerVsExact",
    "StepErrors",
    "draw_euler_vs_exact",
    "drive_commands",
    "euler_step_errors",
    "euler_vs_exact",
]

#: The most steps one call integrates; a slider can never ask for an endless loop.
MAX_STEPS = 20_000
_FINE_POINTS = 200


class EulerVsExact(NamedTuple):
    """One constant command integrated two ways, time-first.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times of the Euler steps, s (``ts[0] = 0``).
    euler : ndarray, shape (N + 1, 3)
        Poses from the Euler step, Eq. (2) (m, m, rad).
    exact : ndarray, shape (N + 1, 3)
        The exact poses at the same times (m, m, rad).
    exact_fine : ndarray, shape (201, 3)
        The exact path at 201 evenly spaced times over the same interval, for drawing.
    error : ndarray, shape (N + 1,)
        Distance between the Euler and the exact position at each time, m.
    v, omega : float
        The body velocities of the command, m/s and rad/s.
    """

    ts: np.ndarray
    euler: np.ndarray
    exact: np.ndarray
    exact_fine: np.ndarray
    error: np.ndarray
    v: float
    omega: float


class StepErrors(NamedTuple):
    """Euler position error against the step length.

    Attributes
    ----------
    dts : ndarray, shape (K,)
        Step lengths, s.
    one_step : ndarray, shape (K,)
        Position error after a single step of each length, m (shrinks like ``dt**2``).
    fixed_time : ndarray, shape (K,)
        Position error after ``round(duration / dt)`` steps, m (shrinks like ``dt``).
    """

    dts: np.ndarray
    one_step: np.ndarray
    fixed_time: np.ndarray


class Drive(NamedTuple):
    """A robot driving a list of wheel-speed commands with the Euler step, time-first.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s.
    poses : ndarray, shape (N + 1, 3)
        Poses (m, m, rad), heading wrapped to ``[-pi, pi)``.
    wheel_speeds : ndarray, shape (N, 2)
        The command ``[omega_l, omega_r]`` (rad/s) held over each step.
    """

    ts: np.ndarray
    poses: np.ndarray
    wheel_speeds: np.ndarray


def _n_steps(name: str, duration: float, dt: float) -> int:
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"{name} must be at least one step long (dt = {dt}), got {duration}")
    if n > MAX_STEPS:
        raise ValueError(f"{name} / dt must be at most {MAX_STEPS} steps, got {n}")
    return n


def euler_vs_exact(
    dt: float = 0.5,
    omega_l: float = 9.0,
    omega_r: float = 11.0,
    duration: float = 12.0,
    *,
    x0=(0.0, 0.0, 0.0),
    wheel_radius: float = 0.05,
    wheel_base: float = 0.30,
) -> EulerVsExact:
    """Integrate one wheel-speed command with the Euler step and with the exact arc.

    With both wheel speeds constant, ``v`` and ``omega`` are constant, so the exact
    path is an arc of radius ``v / omega`` and chaining exact steps is exact. The
    Euler step of Eq. (2) moves along the heading at the *start* of each step, so
    on a turn it cuts outwards and spirals away from the circle.

    Parameters
    ----------
    dt : float, optional
        Euler step length, s (> 0).
    omega_l, omega_r : float, optional
        Left and right wheel speeds, rad/s.
    duration : float, optional
        How long the command is held, s; rounded to a whole number of steps.
    x0 : array_like, shape (3,), optional
        Start pose (m, m, rad).
    wheel_radius, wheel_base : float, optional
        ``r`` and ``b``, m.

    Returns
    -------
    EulerVsExact

    Examples
    --------
    >>> run = euler_vs_exact(dt=0.5, omega_l=9.0, omega_r=11.0, duration=12.0)
    >>> run.v, round(run.omega, 4)          # m/s, rad/s: a circle of radius 1.5 m
    (0.5, 0.3333)
    >>> run.euler.shape, round(float(run.error[-1]), 3)   # metres off after 12 s
    ((25, 3), 0.227)
    """
    dt = check_positive("dt", dt)
    check_finite("omega_l", omega_l)
    check_finite("omega_r", omega_r)
    duration = check_positive("duration", duration)
    x0 = check_vector("x0", x0, 3)
    if x0.shape != (3,):
        raise ValueError(f"x0 must be one pose of shape (3,), got {x0.shape}")
    n = _n_steps("duration", duration, dt)
    v, omega = wheel_to_body(omega_l, omega_r, wheel_radius, wheel_base)
    u = np.array([v, omega])
    euler = np.empty((n + 1, 3))
    exact = np.empty((n + 1, 3))
    euler[0] = exact[0] = x0
    for k in range(n):
        euler[k + 1] = unicycle_step(euler[k], u, dt)
        exact[k + 1] = unicycle_exact_step(exact[k], u, dt)
    fine = np.empty((_FINE_POINTS + 1, 3))
    fine[0] = x0
    for k in range(_FINE_POINTS):
        fine[k + 1] = unicycle_exact_step(fine[k], u, n * dt / _FINE_POINTS)
    error = np.hypot(*(euler[:, :2] - exact[:, :2]).T)
    return EulerVsExact(dt * np.arange(n + 1), euler, exact, fine, error, v, omega)


def euler_step_errors(dts, v: float = 0.5, omega: float = 0.5, duration: float = 4.0) -> StepErrors:
    """Position error of the Euler step against the exact arc, for several step lengths.

    For each ``dt`` the robot starts at the origin facing +x with constant ``v``
    and ``omega``. The error of one step is of order ``v omega dt**2 / 2`` (the
    local error); over a fixed ``duration`` there are ``duration / dt`` steps, so
    the accumulated (global) error is of order ``dt``. On a log-log plot the two
    are lines of slope 2 and 1.

    Parameters
    ----------
    dts : array_like, shape (K,)
        Step lengths, s (> 0). Pick values that divide ``duration``; it is rounded
        to a whole number of steps.
    v : float, optional
        Forward speed, m/s.
    omega : float, optional
        Turn rate, rad/s.
    duration : float, optional
        The fixed time of the global error, s.

    Returns
    -------
    StepErrors

    Examples
    --------
    >>> err = euler_step_errors([0.1, 0.05])
    >>> round(float(err.one_step[0] / err.one_step[1]), 2)      # half the step, a quarter the error
    4.0
    >>> round(float(err.fixed_time[0] / err.fixed_time[1]), 2)  # ... but twice the steps: a half
    2.0
    """
    dts = check_vector("dts", dts)
    if dts.ndim != 1 or (dts <= 0).any():
        raise ValueError(f"dts must be a 1-D array of step lengths > 0, got {dts.tolist()!r}")
    u = np.array([check_finite("v", v), check_finite("omega", omega)])
    duration = check_positive("duration", duration)
    x0 = np.zeros(3)
    one, fixed = np.empty(len(dts)), np.empty(len(dts))
    for i, dt in enumerate(dts.tolist()):
        one[i] = np.hypot(*(unicycle_step(x0, u, dt) - unicycle_exact_step(x0, u, dt))[:2])
        n = _n_steps("duration", duration, dt)
        x = x0
        for _ in range(n):
            x = unicycle_step(x, u, dt)
        fixed[i] = np.hypot(*(x - unicycle_exact_step(x0, u, n * dt))[:2])
    return StepErrors(dts, one, fixed)


def drive_commands(
    commands,
    dt: float = 0.1,
    *,
    x0=(0.0, 0.0, 0.0),
    wheel_radius: float = 0.05,
    wheel_base: float = 0.30,
) -> Drive:
    """Drive a list of wheel-speed commands, each held for a while, with the Euler step.

    Parameters
    ----------
    commands : array_like, shape (K, 3)
        Rows ``(omega_l, omega_r, duration)``: wheel speeds in rad/s held for
        ``duration`` seconds (rounded to whole steps, at least one).
    dt : float, optional
        Step length, s (> 0).
    x0 : array_like, shape (3,), optional
        Start pose (m, m, rad).
    wheel_radius, wheel_base : float, optional
        ``r`` and ``b``, m.

    Returns
    -------
    Drive

    Examples
    --------
    >>> # 2 s straight at 0.5 m/s, then spin in place for 1 s
    >>> drive = drive_commands([(10.0, 10.0, 2.0), (-5.0, 5.0, 1.0)], dt=0.1)
    >>> drive.poses.shape, drive.poses[-1].round(4)
    ((31, 3), array([1.    , 0.    , 1.6667]))
    """
    cmds = check_vector("commands", commands, 3)
    if cmds.ndim != 2 or len(cmds) == 0:
        raise ValueError(f"commands must have shape (K, 3) with K >= 1, got {cmds.shape}")
    dt = check_positive("dt", dt)
    x0 = check_vector("x0", x0, 3)
    if x0.shape != (3,):
        raise ValueError(f"x0 must be one pose of shape (3,), got {x0.shape}")
    if (cmds[:, 2] <= 0).any():
        raise ValueError(f"commands durations (third column) must be > 0, got {cmds[:, 2].tolist()!r}")
    counts = [_n_steps(f"commands[{k}] duration", float(c[2]), dt) for k, c in enumerate(cmds)]
    if sum(counts) > MAX_STEPS:
        raise ValueError(f"commands must add up to at most {MAX_STEPS} steps, got {sum(counts)}")
    wheels = np.repeat(cmds[:, :2], counts, axis=0)
    v, omega = wheel_to_body(wheels[:, 0], wheels[:, 1], wheel_radius, wheel_base)
    us = np.column_stack([v, omega])
    poses = np.empty((len(us) + 1, 3))
    poses[0] = x0
    for k, u in enumerate(us):
        poses[k + 1] = unicycle_step(poses[k], u, dt)
    return Drive(dt * np.arange(len(us) + 1), poses, wheels)


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_euler_vs_exact(run: EulerVsExact, fig) -> None:
    """Notebook 01's figure on ``fig``: both paths with the robots at the end (left), the gap (right).

    Parameters
    ----------
    run : EulerVsExact
        From :func:`euler_vs_exact`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    """
    from lfteach.plotting import draw_robot

    ax_path, ax_err = fig.subplots(1, 2, width_ratios=(1.2, 1))
    ax_path.plot(run.exact_fine[:, 0], run.exact_fine[:, 1], color="0.3", lw=2, label="exact arc")
    ax_path.plot(run.euler[:, 0], run.euler[:, 1], "o-", ms=3, color="C3", label="Euler, Eq. (2)")
    draw_robot(ax_path, run.exact[-1], size=0.15, color="0.3")
    draw_robot(ax_path, run.euler[-1], size=0.15, color="C3")
    ax_path.set_aspect("equal")
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title=f"v = {run.v:.2f} m/s, ω = {run.omega:.2f} rad/s")
    ax_path.legend(loc="lower right", fontsize=8)
    ax_err.plot(run.ts, 100 * run.error, color="C3")
    ax_err.set(xlabel="time [s]", ylabel="position error [cm]", title=f"Δt = {run.ts[1]:.2f} s")
