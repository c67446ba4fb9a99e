"""The computations behind notebook 13b, correlated errors down the chain.

* :func:`report_table`: the verdicts of a Monte Carlo batch of the full system
  (:meth:`lfteach.montecarlo.MonteCarloResult.consistency`) as one Markdown table.
* :func:`error_correlation` and :func:`draw_inherited_error`: how much of a
  follower's position error is its predecessor's, in numbers and in a figure.
* :func:`repeated_readings` and :func:`draw_repeated_readings`: the mechanism in
  one dimension. A follower stands still and reads, again and again, its distance
  to a leader that stands still too, whose position it knows only through an
  estimate with a fixed error. One filter folds the leader's variance into the
  noise at every reading (erratum 6 alone), the other keeps the cross-covariance
  (the consider update, :func:`lfteach.ekf.consider_update`, in one dimension);
  both against the truth of many runs.

Pure numpy (the draw functions take a matplotlib Axes and import nothing from it);
every random draw from ``np.random.default_rng(seed)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_positive

__all__ = [
    "FILTERS",
    "RepeatedReadings",
    "draw_inherited_error",
    "draw_repeated_readings",
    "error_correlation",
    "repeated_readings",
    "report_table",
]


# ------------------------------------------------------------ the full system's verdicts
def _short(verdict: dict) -> str:
    if verdict["passed"]:
        return "consistent"
    reason = verdict["reason"]
    return reason.split(":", 1)[1].strip() if ":" in reason else reason


def report_table(report: dict) -> str:
    """The NEES of every robot and the NIS of every sensor of a batch, as a Markdown table.

    Parameters
    ----------
    report : dict
        :meth:`lfteach.montecarlo.MonteCarloResult.consistency`: ``report["nees"][robot]`` and
        ``report["nis"][sensor][robot]``, each a dict with ``time_mean``, ``share_in_band``,
        ``passed`` and ``reason``.

    Returns
    -------
    str
        Markdown (a notebook shows it with ``IPython.display.Markdown``): one row per robot
        and statistic, the verdict in words (``consistent``, or why not).

    Examples
    --------
    >>> v = {"time_mean": 3.1, "share_in_band": 0.9, "passed": True, "reason": "consistent: ..."}
    >>> print(report_table({"nees": {"leader": v}, "nis": {"gps": {"leader": v}}}))
    | robot | what | mean | steps in band | verdict |
    |---|---|---|---|---|
    | leader | NEES | 3.1 | 90% | consistent |
    | leader | gps NIS | 3.1 | 90% | consistent |
    """
    rows = ["| robot | what | mean | steps in band | verdict |", "|---|---|---|---|---|"]
    rows += [f"| {robot} | NEES | {v['time_mean']:.3g} | {v['share_in_band']:.0%} | {_short(v)} |"
             for robot, v in report["nees"].items()]
    rows += [f"| {robot} | {sensor} NIS | {v['time_mean']:.3g} | {v['share_in_band']:.0%} | {_short(v)} |"
             for sensor, per_robot in report["nis"].items() for robot, v in per_robot.items()]
    return "\n".join(rows)


def _position_errors(mc) -> np.ndarray:
    """Truth minus estimate of every robot's position: ``(runs, steps, robots, 2)``, m."""
    return np.asarray(mc.truth)[..., :2] - np.asarray(mc.estimate)[..., :2]


def error_correlation(mc, *, after: float = 10.0, predecessor: int = 0, follower: int = 1) -> float:
    """The correlation of a follower's position error with its predecessor's, over a whole batch.

    Both errors' x and y entries of every run and every step after ``after`` are pooled
    into one sample each, and their correlation coefficient is returned: near 0 if the
    follower's error were its own, near 1 if it were the predecessor's.

    Parameters
    ----------
    mc : lfteach.montecarlo.MonteCarloResult
        A batch of the full system.
    after : float, optional
        Leave out the first seconds (the initial errors), s.
    predecessor, follower : int, optional
        Robot indices (0 is the leader).

    Returns
    -------
    float
    """
    err = _position_errors(mc)
    late = np.asarray(mc.t) > after
    if not late.any():
        raise ValueError(f"after must be less than the batch's duration, got {after!r}")
    a, b = err[:, late, predecessor].ravel(), err[:, late, follower].ravel()
    return float(np.corrcoef(a, b)[0, 1])


def draw_inherited_error(ax, mc, *, run: int = 0, follower: int = 1, title: str | None = None):
    """The leader's and a follower's x error in one run, with the follower's claimed ``+/-2 sigma``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    mc : lfteach.montecarlo.MonteCarloResult
    run, follower : int, optional
        Which run, and which robot (its predecessor's error is drawn with it).
    title : str, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    from lfteach.plotting import robot_color

    err = _position_errors(mc)
    t = np.asarray(mc.t)
    names = list(mc.robots)
    lead = follower - 1
    sigma = np.sqrt(np.asarray(mc.covariance)[run, :, follower, 0, 0])
    ax.plot(t, err[run, :, lead, 0], color=robot_color(lead), label=f"{names[lead]}'s x error")
    ax.plot(t, err[run, :, follower, 0], color=robot_color(follower), label=f"{names[follower]}'s x error")
    ax.fill_between(t, -2 * sigma, 2 * sigma, color=robot_color(follower), alpha=0.15, lw=0,
                    label=f"{names[follower]}'s claimed ±2σ")
    ax.set(xlabel="time t [s]", ylabel="x error, truth − estimate [m]", ylim=(-0.4, 0.4))
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncols=3, loc="upper right")
    return ax


# ------------------------------------------------------------ one dimension: a shared error
#: The two filters of :func:`repeated_readings`.
FILTERS = ("ignored", "tracked")


class RepeatedReadings(NamedTuple):
    """What a follower that keeps reading the same leader claims, and what is true.

    Attributes
    ----------
    n : ndarray, shape (K + 1,)
        Readings fused so far, 0 to K.
    claimed_std : dict
        ``{filter: (K + 1,) array}``: the follower's claimed ``sqrt(P)``, m.
    actual_rms : dict
        ``{filter: (K + 1,) array}``: the RMS of its true error over the runs, m.
    leader_std, reading_std : float
        ``sqrt(P_l)`` and ``sqrt(R)``, m.
    n_runs : int
    """

    n: np.ndarray
    claimed_std: dict
    actual_rms: dict
    leader_std: float
    reading_std: float
    n_runs: int


def repeated_readings(
    n_readings: int = 40,
    n_runs: int = 4000,
    *,
    follower_std: float = 1.0,
    leader_std: float = 0.1,
    reading_std: float = 0.05,
    seed: int = 0,
) -> RepeatedReadings:
    """A follower standing still reads its distance to a leader standing still, ``n_readings`` times.

    The reading is ``z = x_l - x_f + v`` with fresh noise ``v ~ N(0, R)`` each time;
    ``H = dz/dx_f = -1`` and ``J = dz/dx_l = +1``. The follower knows the leader's
    position through an estimate whose error ``e_l ~ N(0, P_l)`` is drawn once per
    run and stays (the leader has nothing new to fuse). Its own prior error is drawn
    from ``N(0, P_f0)``. Two filters run on the same readings (Eqs. 9-13 in one
    dimension):

    * ``"ignored"``: erratum 6 alone, ``S = P + P_l + R``, ``K = -P / S``, ``C = 0``;
    * ``"tracked"``: the consider update with ``C = E[e_f e_l]``:
      ``S = P - 2 C + P_l + R``, ``K = (C - P) / S``, ``C' = (1 + K) C - K P_l``.

    Both update ``P' = P - K^2 S`` and the estimate by ``K y``; the true error follows
    ``e_f' = e_f - K (e_l - e_f + v)``.

    Parameters
    ----------
    n_readings, n_runs : int, optional
        Readings per run (>= 1) and runs (>= 2).
    follower_std, leader_std, reading_std : float, optional
        ``sqrt(P_f0)``, ``sqrt(P_l)`` and ``sqrt(R)``, m, > 0.
    seed : int, optional
        Seed of ``np.random.default_rng``, >= 0.

    Returns
    -------
    RepeatedReadings

    Examples
    --------
    >>> d = repeated_readings(n_readings=40, n_runs=2000)
    >>> [round(float(d.claimed_std[f][-1]), 3) for f in FILTERS]      # what each filter claims, m
    [0.018, 0.1]
    >>> [round(float(d.actual_rms[f][-1]), 2) for f in FILTERS]       # what is true, m
    [0.1, 0.1]
    """
    n_readings = check_count("n_readings", n_readings, 1)
    n_runs = check_count("n_runs", n_runs, 2)
    P_f0 = check_positive("follower_std", follower_std) ** 2
    P_l = check_positive("leader_std", leader_std) ** 2
    R = check_positive("reading_std", reading_std) ** 2
    rng = np.random.default_rng(check_count("seed", seed))
    e_f0 = np.sqrt(P_f0) * rng.standard_normal(n_runs)
    e_l = np.sqrt(P_l) * rng.standard_normal(n_runs)
    v = np.sqrt(R) * rng.standard_normal((n_readings, n_runs))

    claimed, actual = {}, {}
    for name in FILTERS:
        P, C, e = P_f0, 0.0, e_f0.copy()
        Ps, rms = [P], [np.sqrt(np.mean(e**2))]
        for k in range(n_readings):
            if name == "ignored":
                S = P + P_l + R                     # H P H + (J P_l J + R), H = -1, J = 1
                K = -P / S                          # P H / S
            else:
                S = P - 2.0 * C + P_l + R           # H P H + H C J + J C H + J P_l J + R
                K = (C - P) / S                     # (P H + C J) / S
                C = (1.0 + K) * C - K * P_l         # (1 - K H) C - K J P_l
            y = -e + e_l + v[k]                     # the innovation: H e_f + J e_l + v
            e = e - K * y
            P = P - K * K * S
            Ps.append(P)
            rms.append(np.sqrt(np.mean(e**2)))
        claimed[name] = np.sqrt(np.array(Ps))
        actual[name] = np.array(rms)
    return RepeatedReadings(np.arange(n_readings + 1), claimed, actual, float(np.sqrt(P_l)),
                            float(np.sqrt(R)), n_runs)


def draw_repeated_readings(ax, demo: RepeatedReadings, *, first: int = 1):
    """What each filter of :func:`repeated_readings` claims (dashed) against its true RMS error.

    From reading ``first`` on (the prior before it is much wider); the true errors of the two
    filters nearly coincide, so the folded filter's is drawn as dots. The leader's ``sigma_l``
    is a dotted line.

    Returns
    -------
    matplotlib.axes.Axes
    """
    k = slice(first, None)
    n = demo.n[k]
    folded, kept = "folded into R (erratum 6 alone)", "cross-covariance kept"
    ax.plot(n, demo.actual_rms["tracked"][k], color="C0", lw=1.6, label=f"{kept}: true RMS error")
    ax.plot(n, demo.claimed_std["tracked"][k], color="C0", lw=1.2, ls="--", label=f"{kept}: claimed σ")
    ax.plot(n, demo.actual_rms["ignored"][k], color="C3", lw=0, marker="o", ms=3.5, markevery=3,
            label=f"{folded}: true RMS error")
    ax.plot(n, demo.claimed_std["ignored"][k], color="C3", lw=1.2, ls="--", label=f"{folded}: claimed σ")
    ax.axhline(demo.leader_std, color="k", lw=0.8, ls=":", label=f"leader's σ_l = {demo.leader_std:g} m")
    top = max(float(demo.actual_rms[f][k].max()) for f in FILTERS)
    ax.set(xlabel="readings fused [-]", ylabel="follower's position error [m]", ylim=(0.0, 1.2 * top),
           title=f"one leader error, the same in every reading ({demo.n_runs} runs)")
    ax.legend(fontsize=7, loc="center right")
    return ax
