"""Computations behind notebook 08 (PID distance keeping, Eqs. 23-25): a follower on a line.

The toy model keeps only what distance keeping is about. Leader and follower
drive along one line; the leader at a constant speed ``v_leader``, the follower
at whatever speed ``u`` its controller commands (a perfect motor, limited to
``[0, v_max]``: it cannot reverse). The gap ``d`` between them changes at the
difference of the speeds,

    d_(k+1) = d_k + (v_leader - u_k) dt,

so the gap is the integral of the speed difference, and the controller sees the
gap itself (a perfect range measurement).

:func:`simulate_gap` runs the loop with one of three controllers:

* the library's corrected distance keeping, :func:`lfteach.pid.distance_keeping_step`
  (``e = d_actual - d_desired``, erratum 7), with its anti-windup;
* the paper's printed sign (``paper_sign=True``): ``e = d_desired - d_actual``
  (:func:`lfteach.errata.paper_pid_error`) with Eq. (25) as printed;
* a textbook PID without anti-windup (``anti_windup=False``): the integral
  grows without bound while the output is clipped, to show integral windup.

:func:`draw_gap` and :func:`draw_windup` draw the notebook's figures of such runs
on a matplotlib figure. Pure numpy and floats; no randomness.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_finite, check_nonnegative, check_positive
from lfteach.errata import paper_pid_error
from lfteach.pid import PIDConfig, pid_init, pid_step

__all__ = ["GapRun", "draw_gap", "draw_windup", "simulate_gap"]


class GapRun(NamedTuple):
    """Result of :func:`simulate_gap`.

    Attributes
    ----------
    ts : ndarray, shape (N + 1,)
        Times, s, from 0 to ``N dt``.
    gap : ndarray, shape (N + 1,)
        Distance from the follower to the leader, m (negative: the follower has
        run into the leader; the toy model lets it pass through).
    u : ndarray, shape (N,)
        Follower speed commanded and driven during each step, m/s.
    error : ndarray, shape (N,)
        The controller's error at each step, m: ``d_actual - d_desired``, or the
        paper's ``d_desired - d_actual`` with ``paper_sign``.
    integral : ndarray, shape (N,)
        The integral term after each step, m/s.
    saturated : ndarray of bool, shape (N,)
        The command was clipped to ``[0, v_max]``.
    """

    ts: np.ndarray
    gap: np.ndarray
    u: np.ndarray
    error: np.ndarray
    integral: np.ndarray
    saturated: np.ndarray


def simulate_gap(kp: float = 1.0, ki: float = 0.1, kd: float = 0.0, *, feedforward: bool = True,
                 anti_windup: bool = True, paper_sign: bool = False, d_desired: float = 2.0,
                 d0: float = 5.0, v_leader: float = 1.0, v_max: float = 2.0,
                 integral_limit: float = 0.5, dt: float = 0.1, duration: float = 30.0) -> GapRun:
    """Run a follower keeping its distance to a leader on a line (the toy model above).

    At each step the controller gets the gap ``d_actual`` and returns the
    follower's speed ``u``; the gap then moves by ``(v_leader - u) dt``.

    * ``anti_windup=True`` (default): :func:`lfteach.pid.pid_step` with the
      integral clamped to ``+/-integral_limit`` and held while the output is
      saturated in the error's direction. With the corrected sign and
      feedforward this is exactly :func:`lfteach.pid.distance_keeping_step`.
    * ``anti_windup=False``: a textbook discrete PID, ``I += K_i e dt``
      without any bound, ``D = K_d (e - e_prev) / dt`` (0 on the first step),
      ``u = clip(feedforward + K_p e + I + D, 0, v_max)``.
    * ``paper_sign=True``: the error is the paper's ``e = d_desired - d_actual``
      (Eq. 24 as printed) in Eq. (25) as printed, ``u = v_leader + K_p e + ...``.

    Parameters
    ----------
    kp, ki, kd : float, optional
        PID gains (m/s per m, m/s per m s, m/s per m/s), >= 0.
    feedforward : bool, optional
        Add ``v_leader`` to the command (Eq. 25). Without it the follower must
        be too far to move at all.
    anti_windup : bool, optional
        Use the library's clamped, conditional integral (see above).
    paper_sign : bool, optional
        Use the paper's printed error sign (erratum 7).
    d_desired : float, optional
        Distance to keep, m, > 0.
    d0 : float, optional
        Gap at ``t = 0``, m, finite.
    v_leader : float, optional
        Leader speed, m/s, >= 0.
    v_max : float, optional
        Follower top speed, m/s, > 0; commands are clipped to ``[0, v_max]``.
    integral_limit : float, optional
        Bound on the integral term with ``anti_windup``, m/s, > 0.
    dt : float, optional
        Control step, s, > 0.
    duration : float, optional
        Length of the run, s, >= ``dt``.

    Returns
    -------
    GapRun

    Raises
    ------
    ValueError
        Naming the first parameter out of range.

    Examples
    --------
    >>> run = simulate_gap(kp=1.0, ki=0.0, d0=3.0)     # 1 m too far: it closes the gap
    >>> run.ts.shape, run.u.shape
    ((301,), (300,))
    >>> round(float(run.u[0]), 3), round(float(run.gap[-1]), 3)    # 1 + 1 * (3 - 2)
    (2.0, 2.0)
    >>> run = simulate_gap(kp=1.0, ki=0.0, d0=3.0, paper_sign=True)  # printed sign: it falls back
    >>> round(float(run.u[0]), 3), bool(run.gap[-1] > 30.0)
    (0.0, True)
    """
    kp = check_nonnegative("kp", kp)
    ki = check_nonnegative("ki", ki)
    kd = check_nonnegative("kd", kd)
    d_des = check_positive("d_desired", d_desired)
    gap = check_finite("d0", d0)
    v_l = check_nonnegative("v_leader", v_leader)
    v_max = check_positive("v_max", v_max)
    limit = check_positive("integral_limit", integral_limit)
    dt = check_positive("dt", dt)
    T = check_positive("duration", duration)
    n = math.floor(T / dt + 1e-9)
    if n < 1:
        raise ValueError(f"duration must be at least one time step dt = {dt!r} s, got {T!r}")
    ff = v_l if feedforward else 0.0

    gaps = np.empty(n + 1)
    us, errors, integrals = np.empty(n), np.empty(n), np.empty(n)
    saturated = np.zeros(n, dtype=bool)
    gaps[0] = gap
    if anti_windup:
        cfg = PIDConfig(kp=kp, ki=ki, kd=kd, integral_limit=limit, output_min=0.0, output_max=v_max,
                        hold_time=0.0, stop_output=0.0)
        state = pid_init(cfg)
    else:
        integral, e_prev = 0.0, math.nan
    for k in range(n):
        if anti_windup:
            if paper_sign:
                # Eq. (24) as printed: e = d_desired - d_actual (setpoint d_desired, measured d_actual)
                state, terms = pid_step(cfg, state, setpoint=d_des, measurement=gap, dt=dt, feedforward=ff)
            else:
                # distance_keeping_step's own call (e = d_actual - d_desired), also for a
                # gap < 0 (a collision, which distance_keeping_step would reject) and without
                # feedforward
                state, terms = pid_step(cfg, state, setpoint=-d_des, measurement=-gap, dt=dt,
                                        feedforward=ff)
            u, e, i_term, sat = terms.u, terms.error, terms.i, terms.saturated
        else:
            e = float(paper_pid_error(d_des, gap)) if paper_sign else gap - d_des
            integral += ki * e * dt  # no bound, no condition: this is what winds up
            d_term = 0.0 if math.isnan(e_prev) else kd * (e - e_prev) / dt
            e_prev = e
            v = ff + kp * e + integral + d_term
            u = min(max(v, 0.0), v_max)
            i_term, sat = integral, u != v
        gap = gap + (v_l - u) * dt
        gaps[k + 1], us[k], errors[k], integrals[k], saturated[k] = gap, u, e, i_term, sat
    return GapRun(ts=np.arange(n + 1) * dt, gap=gaps, u=us, error=errors, integral=integrals,
                  saturated=saturated)


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_gap(run: GapRun, fig, *, d_desired: float = 2.0, v_leader: float = 1.0) -> None:
    """Notebook 08's widget figure on ``fig``: the gap (left), the command and its integral term (right).

    Parameters
    ----------
    run : GapRun
        From :func:`simulate_gap`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    d_desired, v_leader : float, optional
        The distance to keep (m) and the leader's speed (m/s) of ``run``, drawn as reference lines.
    """
    ax_d, ax_u = fig.subplots(1, 2)
    ax_d.plot(run.ts, run.gap, color="C0")
    ax_d.axhline(d_desired, color="0.5", ls="--", lw=1)
    ax_d.set(xlabel="time [s]", ylabel="gap [m]", ylim=(0, 6),
             title=f"gap: {run.gap[-1]:.2f} m after {run.ts[-1]:.0f} s")
    ax_u.plot(run.ts[:-1], run.u, color="C2", label="u")
    ax_u.plot(run.ts[:-1], run.integral, color="C1", ls="--", label="integral term I")
    ax_u.axhline(v_leader, color="0.5", ls=":", lw=1)
    ax_u.set(xlabel="time [s]", ylabel="speed [m/s]", ylim=(-0.6, 2.1), title="command and integral")
    ax_u.legend(fontsize=8)


def draw_windup(runs: dict, fig, *, d_desired: float = 2.0, title: str = "") -> None:
    """Notebook 08's windup figure on ``fig``: gap, command and integral term of the runs, top to bottom.

    Parameters
    ----------
    runs : dict
        ``{label: GapRun}`` from :func:`simulate_gap`, in colours C3, C0, C1, ...; the steps in
        which the last run was saturated are shaded in the lower two panels.
    fig : matplotlib.figure.Figure
        An empty figure; three axes sharing the time axis are added to it.
    d_desired : float, optional
        The distance to keep, m, drawn as a reference line.
    title : str, optional
        Title of the top panel.
    """
    axes = fig.subplots(3, 1, sharex=True)
    colours = ["C3", "C0", "C1", "C2", "C4"]
    for (label, run), colour in zip(runs.items(), colours, strict=False):
        axes[0].plot(run.ts, run.gap, color=colour, label=label)
        axes[1].plot(run.ts[:-1], run.u, color=colour)
        axes[2].plot(run.ts[:-1], run.integral, color=colour)
    axes[0].axhline(d_desired, color="0.5", ls="--", lw=1)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set(ylabel="gap [m]", title=title)
    axes[0].legend(fontsize=8)
    axes[1].set(ylabel="u [m/s]")
    axes[2].set(ylabel="integral term [m/s]", xlabel="time [s]")
    last = list(runs.values())[-1]
    for ax in axes[1:]:
        ax.fill_between(last.ts[:-1], 0, 1, where=last.saturated, color="0.85",
                        transform=ax.get_xaxis_transform(), lw=0)
