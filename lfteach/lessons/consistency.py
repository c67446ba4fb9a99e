"""The computations behind notebook 13, is the filter honest? (NEES and NIS over many runs).

* :func:`camera_follower_runs`: a batch of follower EKFs on a circle, each
  fusing its camera against a leader whose position it knows exactly, with a
  fault chosen by its parameters (a wrong Jacobian, a scaled ``Q`` or ``R``, a
  stale leader position fused as exact). Faults are parameters here because this
  is teaching code that must show them; the library's filter has no switches.
* :func:`summarise`: the run-averaged NEES and NIS of such a batch, their
  chi-square bands and verdicts; :func:`honesty_check`, the notebook's widget,
  runs a batch and summarises it.
* :func:`mystery_filter`: a batch with one bug planted, chosen by the seed, for
  the exercise that names the bug from the NEES and NIS plots alone
  (:func:`reveal_planted_bug` gives it away).
* :func:`draw_checks`, :func:`draw_jacobian_faults` and :func:`draw_nees_widget` draw
  the notebook's figures of such checks on a matplotlib figure (every axis labelled);
  :func:`verdict_line` and :func:`verdict_table` put their verdicts into words.

The geometry is the one of the reliability notes' consistency recipe: a leader on
a 10 m circle at 1 m/s, the follower on the same circle 30 steps (3 m) behind,
so the line of sight turns all the way round in a lap (on a straight line along
``+x`` the sign error of Eq. (18) would be invisible).

Pure numpy; every random draw from ``np.random.default_rng(seed)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from lfteach._validate import check_count, check_finite, check_positive
from lfteach.consistency import Verdict, average_over_runs, chi2_band, consistency_verdict, nees
from lfteach.ekf import predict, update
from lfteach.errata import paper_camera_jacobian
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_jacobian,
    camera_model,
    camera_residual,
    encoder_process_noise,
    encoder_to_body,
    noise_covariance,
    read_camera,
    read_encoders,
)

__all__ = [
    "DT",
    "FAULTS",
    "FAULT_LABELS",
    "PLANTED_BUGS",
    "FollowerRuns",
    "HonestyCheck",
    "camera_follower_runs",
    "draw_checks",
    "draw_jacobian_faults",
    "draw_nees_widget",
    "flipped_dalpha_dy",
    "honesty_check",
    "mystery_filter",
    "reveal_planted_bug",
    "summarise",
    "verdict_line",
    "verdict_table",
]

#: Time step, s.
DT = 0.1
#: Radius of the circle (m), speed of both robots (m/s), steps the follower is behind.
RADIUS, SPEED, LAG_STEPS = 10.0, 1.0, 30
#: Wheel radius and wheel base, m.
WHEEL_RADIUS, WHEEL_BASE = 0.05, 0.30
#: Encoder noise, rad/s (noisy on purpose: the camera has to do the work).
ENCODER_STD = 0.5
#: Camera noise: 0.05 m in range, 1 degree in bearing.
R_CAM = noise_covariance(0.05, float(np.radians(1.0)))
#: Model-error part of Q (tiny: the truth moves exactly by Eq. 2).
Q0 = np.eye(3) * 1e-8
#: Initial covariance (m^2, m^2, rad^2); the initial error is drawn from it.
P0 = np.diag([0.2**2, 0.2**2, 0.05**2])


def flipped_dalpha_dy(x, leader_xy) -> np.ndarray:
    """The camera Jacobian with the sign of ``d alpha / d y`` flipped: a fault to inject.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Follower pose (m, m, rad).
    leader_xy : array_like, shape (..., 2)
        Leader position, m.

    Returns
    -------
    ndarray, shape (..., 2, 3)
        :func:`lfteach.sensors.camera_jacobian` with entry ``[1, 1]`` negated.

    Examples
    --------
    >>> flipped_dalpha_dy(np.zeros(3), [3.0, 4.0])[1].round(2)
    array([ 0.16,  0.12, -1.  ])
    """
    H = np.array(camera_jacobian(x, leader_xy), dtype=float)
    H[..., 1, 1] = -H[..., 1, 1]
    return H


#: The camera Jacobians the widget offers, by name.
FAULTS: dict[str, Callable] = {
    "correct": camera_jacobian,
    "paper": paper_camera_jacobian,
    "flipped": flipped_dalpha_dy,
}
#: What each entry of :data:`FAULTS` is, for legends and drop-down lists.
FAULT_LABELS = {
    "correct": "correct Jacobian",
    "paper": "paper's ∂α/∂x (Eq. 18)",
    "flipped": "∂α/∂y sign flipped",
}


class FollowerRuns(NamedTuple):
    """A batch of camera-follower EKFs (see :func:`camera_follower_runs`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times of the updates, s (``DT`` to ``N DT``).
    leader : ndarray, shape (N, 3)
        Leader's true pose at each update (m, m, rad); the same in every run.
    truth : ndarray, shape (N, 3)
        Follower's true pose; the same in every run (only the noise differs).
    estimates : ndarray, shape (runs, N, 3)
        The filters' estimates after each update.
    covariances : ndarray, shape (runs, N, 3, 3)
        Their covariances.
    nees : ndarray, shape (runs, N)
        ``e^T P^-1 e`` with ``e = truth - estimate``, heading wrapped (3 dof).
    nis : ndarray, shape (runs, N)
        ``y^T S^-1 y`` of each camera update (2 dof).
    """

    t: np.ndarray
    leader: np.ndarray
    truth: np.ndarray
    estimates: np.ndarray
    covariances: np.ndarray
    nees: np.ndarray
    nis: np.ndarray


def _circle(n_steps: int) -> np.ndarray:
    """Poses along the circle, one per step, starting at (RADIUS, 0) heading north."""
    u = np.array([SPEED, SPEED / RADIUS])
    poses = np.empty((n_steps + LAG_STEPS + 1, 3))
    poses[0] = [RADIUS, 0.0, np.pi / 2]
    for k in range(len(poses) - 1):
        poses[k + 1] = unicycle_step(poses[k], u, DT)
    return poses


def _stale_window(stale) -> tuple[float, float] | None:
    if stale is None:
        return None
    try:
        start, end = (float(v) for v in stale)
    except (TypeError, ValueError):
        raise ValueError(f"stale must be None or a pair (start, end) in s, got {stale!r}") from None
    if not (np.isfinite(start) and np.isfinite(end) and start < end):
        raise ValueError(f"stale must be finite with start < end, got {stale!r}")
    return start, end


def camera_follower_runs(
    n_runs: int = 50,
    n_steps: int = 300,
    *,
    jacobian: Callable = camera_jacobian,
    q_scale: float = 1.0,
    r_scale: float = 1.0,
    stale=None,
    seed: int = 0,
) -> FollowerRuns:
    """Many follower EKFs on a circle: encoders as the input, a camera update every step.

    Implements Eqs. (3)-(4) (encoders as the prediction's input, erratum 2
    design a) and the camera update of Eqs. (9)-(21) with the wrapped residual
    (erratum 4) and the Joseph form (erratum 5), for ``n_runs`` runs at once.
    The leader drives the circle and the follower knows its position exactly
    (erratum 6 does not arise), so a correct filter is consistent. The truth
    moves exactly by Eq. (2); only the encoder and camera readings and the
    initial error are random.

    The fault parameters change only the *filter*, never the truth or the
    readings: ``jacobian`` replaces the camera Jacobian, ``q_scale`` and
    ``r_scale`` scale the ``Q`` and ``R`` the filter uses, and ``stale``
    makes it fuse, during a time window, the leader's last position before the
    window carried forward at its speed and heading as if it were exact (the
    camera keeps seeing the real leader).

    Parameters
    ----------
    n_runs : int, optional
        Number of runs, >= 1.
    n_steps : int, optional
        Number of steps of ``DT`` = 0.1 s, >= 1 (300: 30 s, half a lap).
    jacobian : callable, optional
        ``jacobian(x (..., 3), leader_xy (2,)) -> (..., 2, 3)``, e.g. from :data:`FAULTS`.
    q_scale, r_scale : float, optional
        Factors (> 0) on the filter's process noise ``Q = V M V^T + Q0`` and
        camera noise ``R``; the readings keep their true noise.
    stale : (float, float), optional
        Window ``(start, end)`` in s, active for ``start <= t < end``, in which
        the leader position fused is a straight-line extrapolation of the last
        one before ``start``.
    seed : int, optional
        Seed of ``np.random.default_rng``, >= 0.

    Returns
    -------
    FollowerRuns

    Raises
    ------
    ValueError
        If a count, scale or the window is invalid, or ``jacobian`` is not callable.

    Examples
    --------
    >>> runs = camera_follower_runs(n_runs=4, n_steps=20)
    >>> runs.estimates.shape, runs.covariances.shape, runs.nees.shape, runs.nis.shape
    ((4, 20, 3), (4, 20, 3, 3), (4, 20), (4, 20))
    >>> float(runs.t[-1]), round(float(np.hypot(*(runs.leader[0, :2] - runs.truth[0, :2]))), 2)
    (2.0, 3.0)
    """
    n_runs = check_count("n_runs", n_runs, 1)
    n_steps = check_count("n_steps", n_steps, 1)
    if not callable(jacobian):
        raise ValueError(f"jacobian must be a function (x, leader_xy) -> H, got {jacobian!r}")
    q_scale = check_positive("q_scale", q_scale)
    r_scale = check_positive("r_scale", r_scale)
    window = _stale_window(stale)
    rng = np.random.default_rng(check_count("seed", seed))

    circle = _circle(n_steps)
    follower, leader = circle[: n_steps + 1], circle[LAG_STEPS:]
    t = DT * np.arange(1, n_steps + 1)
    stale_at = np.zeros(n_steps, dtype=bool) if window is None else (window[0] <= t) & (t < window[1])
    k_last = int(np.argmax(stale_at)) if stale_at.any() else 0     # leader[k_last]: the last fresh one

    # the readings, all drawn up front: they do not depend on the filter
    x = follower[0] + rng.standard_normal((n_runs, 3)) @ np.linalg.cholesky(P0).T
    wheel_speeds = body_to_wheel(SPEED, SPEED / RADIUS, WHEEL_RADIUS, WHEEL_BASE)
    wheels = np.broadcast_to(wheel_speeds, (n_runs, n_steps, 2))
    us = encoder_to_body(read_encoders(wheels, rng, noise_std=ENCODER_STD), WHEEL_RADIUS, WHEEL_BASE)
    zs = read_camera(np.broadcast_to(follower[1:], (n_runs, n_steps, 3)), leader[1 : n_steps + 1, :2], rng)

    R = r_scale * R_CAM
    P = np.broadcast_to(P0, (n_runs, 3, 3)).copy()
    xs = np.empty((n_runs, n_steps, 3))
    Ps = np.empty((n_runs, n_steps, 3, 3))
    nis = np.empty((n_runs, n_steps))
    for k in range(n_steps):
        Q = q_scale * (encoder_process_noise(x, DT, WHEEL_RADIUS, WHEEL_BASE, ENCODER_STD) + Q0)
        x, P = predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(us[:, k], DT))
        z = zs[:, k]
        leader_xy = leader[k + 1, :2]
        if stale_at[k]:
            last = leader[k_last]                     # carried forward at its speed and heading
            heading = np.array([np.cos(last[2]), np.sin(last[2])])
            leader_xy = last[:2] + SPEED * (k + 1 - k_last) * DT * heading
        res = update(x, P, z, camera_model, jacobian, R, args=(leader_xy,), residual=camera_residual)
        x, P = res.x, res.P
        xs[:, k], Ps[:, k], nis[:, k] = x, P, res.nis
    truth = follower[1:]
    return FollowerRuns(t, leader[1 : n_steps + 1].copy(), truth.copy(), xs, Ps, nees(truth, xs, Ps), nis)


class HonestyCheck(NamedTuple):
    """The run-averaged NEES and NIS of a batch and their verdicts (see :func:`honesty_check`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times, s.
    anees : ndarray, shape (N,)
        NEES averaged over the runs at each step (3 for an honest filter).
    anis : ndarray, shape (N,)
        Camera NIS averaged over the runs (2 for an honest filter).
    nees_band, nis_band : tuple of float
        95 % chi-square bands for the averages (:func:`lfteach.consistency.chi2_band`).
    nees_verdict, nis_verdict : Verdict
        :func:`lfteach.consistency.consistency_verdict` on the NEES (3 dof) and NIS (2 dof).
    q_scale : float
        Factor on ``Q``.
    fault : str
        Key of :data:`FAULTS`.
    n_runs : int
        Number of runs.
    """

    t: np.ndarray
    anees: np.ndarray
    anis: np.ndarray
    nees_band: tuple
    nis_band: tuple
    nees_verdict: Verdict
    nis_verdict: Verdict
    q_scale: float
    fault: str
    n_runs: int


def summarise(runs: FollowerRuns, *, q_scale: float = 1.0, fault: str = "correct") -> HonestyCheck:
    """The run-averaged NEES and NIS of a batch, their bands and verdicts.

    Parameters
    ----------
    runs : FollowerRuns
        From :func:`camera_follower_runs`.
    q_scale : float, optional
        The factor on ``Q`` the batch used (a label: it is only stored).
    fault : str, optional
        A name for the batch's fault (a label too).

    Returns
    -------
    HonestyCheck

    Examples
    --------
    >>> h = summarise(camera_follower_runs(n_runs=10, n_steps=30), fault="none")
    >>> h.anees.shape, h.nees_verdict.dof, h.nis_verdict.dof, h.fault
    ((30,), 3, 2, 'none')
    """
    if not isinstance(runs, FollowerRuns):
        raise ValueError(f"runs must be the FollowerRuns of camera_follower_runs, got {type(runs).__name__}")
    n_runs = runs.nees.shape[0]
    return HonestyCheck(
        runs.t, average_over_runs(runs.nees), average_over_runs(runs.nis), chi2_band(3, n_runs),
        chi2_band(2, n_runs), consistency_verdict(runs.nees, 3), consistency_verdict(runs.nis, 2),
        q_scale, fault, n_runs,
    )


def honesty_check(
    q_scale_log10: float = 0.0, fault: str = "correct", *, n_runs: int = 50, n_steps: int = 300, seed: int = 0
) -> HonestyCheck:
    """Is the camera follower's filter honest? The compute function of notebook 13's widget.

    Runs :func:`camera_follower_runs` with ``Q`` scaled by ``10 ** q_scale_log10``
    and the camera Jacobian ``FAULTS[fault]``, then averages the NEES and NIS
    over the runs and judges them (:func:`lfteach.consistency.consistency_verdict`).

    Parameters
    ----------
    q_scale_log10 : float, optional
        Base-10 logarithm of the factor on ``Q`` (0: the right ``Q``; -1: ten times too small).
    fault : str, optional
        ``"correct"``, ``"paper"`` (Eq. 18 as printed) or ``"flipped"`` (``d alpha / d y`` negated).
    n_runs, n_steps, seed : int, optional
        As in :func:`camera_follower_runs`.

    Returns
    -------
    HonestyCheck

    Examples
    --------
    >>> h = honesty_check(n_runs=20, n_steps=100)
    >>> h.anees.shape, [round(v, 2) for v in h.nees_band]
    ((100,), [2.02, 4.16])
    >>> honesty_check(-1.0, n_runs=20, n_steps=100).nees_verdict.reason
    'inconsistent: overconfident ...'
    """
    q_scale = 10.0 ** check_finite("q_scale_log10", q_scale_log10)
    if fault not in FAULTS:
        raise ValueError(f"fault must be one of {', '.join(map(repr, FAULTS))}, got {fault!r}")
    runs = camera_follower_runs(n_runs, n_steps, jacobian=FAULTS[fault], q_scale=q_scale, seed=seed)
    return summarise(runs, q_scale=q_scale, fault=fault)


# ------------------------------------------------------------ the planted bug

#: The bugs :func:`mystery_filter` may plant, and what each changes in the filter.
PLANTED_BUGS = ("Q too small", "R too large", "d alpha / d y flipped")
_BUG_SETTINGS = {
    "Q too small": {"q_scale": 0.1},
    "R too large": {"r_scale": 4.0},
    "d alpha / d y flipped": {"jacobian": flipped_dalpha_dy},
}


def reveal_planted_bug(seed: int) -> str:
    """Which bug :func:`mystery_filter` plants for this seed (the exercise's answer: no peeking).

    Parameters
    ----------
    seed : int
        The mystery's seed, >= 0.

    Returns
    -------
    str
        One of :data:`PLANTED_BUGS`.

    Examples
    --------
    >>> reveal_planted_bug(0) in PLANTED_BUGS
    True
    """
    seed = check_count("seed", seed)
    return PLANTED_BUGS[int(np.random.default_rng([seed, 13]).integers(len(PLANTED_BUGS)))]


def mystery_filter(seed: int = 0, *, n_runs: int = 50, n_steps: int = 300) -> HonestyCheck:
    """A camera-follower batch with one hidden bug: find it from its NEES and NIS.

    The bug is one of :data:`PLANTED_BUGS`, chosen by ``seed``: ``Q`` ten times
    too small, ``R`` four times too large, or the sign of ``d alpha / d y``
    flipped in the camera Jacobian. Each leaves its own pattern in the NEES and
    NIS against their bands.

    Parameters
    ----------
    seed : int, optional
        Chooses the bug and seeds the noise, >= 0.
    n_runs, n_steps : int, optional
        As in :func:`camera_follower_runs`.

    Returns
    -------
    HonestyCheck
        Its ``fault`` is ``"hidden"`` and its ``q_scale`` NaN: they would give it away.

    Examples
    --------
    >>> m = mystery_filter(3, n_runs=10, n_steps=50)
    >>> m.fault, m.anees.shape
    ('hidden', (50,))
    """
    bug = reveal_planted_bug(seed)
    runs = camera_follower_runs(n_runs, n_steps, seed=seed, **_BUG_SETTINGS[bug])
    return summarise(runs, q_scale=float("nan"), fault="hidden")


# ------------------------------------------------------------ words and figures (no matplotlib import)
#: Line colours of the checks drawn together, in order (the first is the correct filter's).
COLORS = ("C0", "C3", "C1", "C2", "C4")
#: Axis labels of the run-averaged statistics; both are numbers without a unit.
NEES_LABEL = "run-averaged NEES [-] (3 dof)"
NIS_LABEL = "run-averaged NIS [-] (2 dof)"
TIME_LABEL = "time t [s]"


def verdict_line(name: str, verdict: Verdict) -> str:
    """One line for a title: ``"NEES passes: mean 3.05, 97% in band"``.

    Examples
    --------
    >>> verdict_line("NIS", honesty_check(n_runs=50, n_steps=300).nis_verdict)    # doctest: +ELLIPSIS
    'NIS passes: mean 2..., ...% in band'
    """
    result = "passes" if verdict.passed else "fails"
    return f"{name} {result}: mean {verdict.time_mean:.3g}, {verdict.share_in_band:.0%} in band"


def verdict_table(checks: dict) -> str:
    """A Markdown table of the NEES and NIS verdicts of several checks, one row each.

    Parameters
    ----------
    checks : dict
        ``{label: HonestyCheck}``.

    Returns
    -------
    str
        Markdown (a notebook shows it with ``IPython.display.Markdown``).

    Examples
    --------
    >>> print(verdict_table({"correct": honesty_check(n_runs=10, n_steps=30)}).splitlines()[0])
    | filter | mean NEES | steps in band | NEES verdict | mean NIS | steps in band | NIS verdict |
    """
    rows = ["| filter | mean NEES | steps in band | NEES verdict | mean NIS | steps in band | NIS verdict |",
            "|---|---|---|---|---|---|---|"]
    for label, h in checks.items():
        cells = [label]
        for v in (h.nees_verdict, h.nis_verdict):
            cells += [f"{v.time_mean:.3g}", f"{v.share_in_band:.0%}", "pass" if v.passed else "FAIL"]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _band(ax, band, n_runs: int, dof: int | None = None) -> None:
    ax.axhspan(*band, color="0.5", alpha=0.3, lw=0, label=f"95 % band, {n_runs} runs")
    if dof is not None:
        ax.axhline(dof, color="k", lw=0.6, ls=":")


def draw_checks(checks: dict, fig, *, titles: bool = True, windows=(), window_color: str | None = None):
    """Run-averaged NEES (left) and NIS (right) of several checks, each with its 95 % band.

    A panel gets a log scale when a curve on it goes above 30, else a linear one from 0.

    Parameters
    ----------
    checks : dict
        ``{label: HonestyCheck}``, all with the same number of runs (the bands are the first's).
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    titles : bool, optional
        With one check, write its two verdicts as the panels' titles (the mystery of
        the exercise hides them).
    windows : sequence of (float, float), optional
        Time windows (s) to shade on both panels, e.g. a stale predecessor's.
    window_color : str, optional
        Their colour (the course's link-loss colour by default).

    Returns
    -------
    tuple of matplotlib.axes.Axes
        ``(ax_nees, ax_nis)``.
    """
    if not checks:
        raise ValueError("checks must hold at least one HonestyCheck")
    if window_color is None:
        from lfteach.plotting import LINK_LOSS_COLOR as window_color
    ax_e, ax_n = fig.subplots(1, 2)
    first = next(iter(checks.values()))
    panels = [(ax_e, first.nees_band, 3, NEES_LABEL), (ax_n, first.nis_band, 2, NIS_LABEL)]
    for ax, band, dof, label in panels:
        _band(ax, band, first.n_runs, dof)
        for start, end in windows:
            ax.axvspan(start, end, color=window_color, alpha=0.12, lw=0)
        ax.set(xlabel=TIME_LABEL, ylabel=label)
    for (label, h), color in zip(checks.items(), COLORS * len(checks), strict=False):
        ax_e.plot(h.t, h.anees, color=color, lw=1.2, label=label)
        ax_n.plot(h.t, h.anis, color=color, lw=1.2, label=label)
    for ax, key in [(ax_e, "anees"), (ax_n, "anis")]:          # a log scale only where needed
        if max(getattr(h, key).max() for h in checks.values()) > 30:
            ax.set_yscale("log")
        else:
            ax.set_ylim(bottom=0)
    if titles and len(checks) == 1:
        ax_e.set_title(verdict_line("NEES", first.nees_verdict), fontsize=9)
        ax_n.set_title(verdict_line("NIS", first.nis_verdict), fontsize=9)
    ax_e.legend(fontsize=7, loc="upper left")
    return ax_e, ax_n


def draw_jacobian_faults(checks: dict, fig, *, paper: str = "paper", flipped: str = "flipped"):
    """The errata figure: three panels of run-averaged statistics for the camera Jacobians.

    Left, the NEES of every check but the flipped entry's, on a log scale (the paper's
    ``d alpha / d x`` climbs by orders of magnitude); middle, the NEES of every check but
    the paper's, on a linear scale from 0 to 8 (the flipped ``d alpha / d y`` leaves its
    band on both sides); right, every NIS on a log scale.

    Parameters
    ----------
    checks : dict
        ``{label: HonestyCheck}``; the checks whose ``fault`` is ``paper`` and ``flipped``
        are kept off the middle and the left panel.
    fig : matplotlib.figure.Figure
        An empty figure; three axes are added to it.
    paper, flipped : str, optional
        The ``fault`` names of the two broken Jacobians.

    Returns
    -------
    tuple of matplotlib.axes.Axes
        ``(ax_paper, ax_flipped, ax_nis)``.
    """
    if not checks:
        raise ValueError("checks must hold at least one HonestyCheck")
    ax_p, ax_f, ax_n = fig.subplots(1, 3)
    first = next(iter(checks.values()))
    for ax, band in [(ax_p, first.nees_band), (ax_f, first.nees_band), (ax_n, first.nis_band)]:
        _band(ax, band, first.n_runs)
        ax.set_xlabel(TIME_LABEL)
    for (label, h), color in zip(checks.items(), COLORS * len(checks), strict=False):
        if h.fault != flipped:
            ax_p.plot(h.t, h.anees, color=color, lw=1.2, label=label)
        if h.fault != paper:
            ax_f.plot(h.t, h.anees, color=color, lw=1.2, label=label)
        ax_n.plot(h.t, h.anis, color=color, lw=1.2, label=label)
    ax_p.set(yscale="log", ylabel=NEES_LABEL, title="the paper's ∂α/∂x (log scale)")
    ax_f.set(ylim=(0, 8), ylabel=NEES_LABEL, title="a flipped ∂α/∂y (linear scale)")
    ax_n.set(yscale="log", ylabel=NIS_LABEL, title="their NIS")
    for ax in (ax_p, ax_f, ax_n):
        ax.legend(fontsize=7, loc="upper right")
    return ax_p, ax_f, ax_n


def draw_nees_widget(h: HonestyCheck, fig):
    """The widget's figure on ``fig``: the run-averaged NEES of one check, both verdicts in its title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = fig.subplots()
    _band(ax, h.nees_band, h.n_runs, 3)
    label = f"{FAULT_LABELS.get(h.fault, h.fault)}, Q × {h.q_scale:.2g}"
    ax.plot(h.t, h.anees, color="C0", lw=1.2, label=label)
    ax.set(xlabel=TIME_LABEL, ylabel=NEES_LABEL, yscale="log" if h.anees.max() > 30 else "linear")
    title = verdict_line("NEES", h.nees_verdict) + ";  " + verdict_line("NIS", h.nis_verdict)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    return ax
