"""Computations behind notebook 10 (sensors and GPS outages): outage runs, the monitor, recovery.

Three functions, each pure numpy and seeded:

* :func:`bursty_outage_runs` draws a long series of the bursty (Gilbert-Elliott)
  outage chain of erratum 8 and measures it: the runs of consecutive outage
  steps, the fraction of time without GPS, and the share of outages long
  enough to become persistent, next to what the chain's formulas predict. It is
  the widget of the notebook (start probability and mean duration on sliders).
* :func:`gps_monitor_series` runs the persistent-outage monitor of §VII
  (:func:`lfteach.outages.gps_monitor_step`) over a whole series of fix flags.
* :func:`quiet_logs` silences the monitors' log messages inside a ``with`` block.
* :func:`gps_outage_recovery` drives a batch of leaders round a circle with an
  EKF (encoders as input, GPS at every step), switches the GPS off for a while,
  and records the error, ``log det P`` and the NIS of the first fix after the
  outage, against the chi-square gate.

:func:`draw_outage_runs` and :func:`draw_recovery` draw the notebook's figures of the
first and the last of them on a matplotlib figure (the static ones and the widget's).
"""

from __future__ import annotations

import contextlib
import logging
from typing import NamedTuple

import numpy as np

from lfteach import ekf, outages, sensors
from lfteach._validate import check_count, check_finite, check_nonnegative, check_positive, check_probability
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step

__all__ = [
    "GPS_STATUS_CODES",
    "OutageRuns",
    "Recovery",
    "bursty_outage_runs",
    "draw_outage_runs",
    "draw_recovery",
    "gps_monitor_series",
    "gps_outage_recovery",
    "quiet_logs",
]


@contextlib.contextmanager
def quiet_logs(name: str = "lfteach"):
    """Silence a logger (default: every lfteach logger) inside a ``with`` block.

    The monitors log on ``"lfteach.outages"``, a child of ``"lfteach"``; raising
    the parent's level above ``CRITICAL`` stops every record below it from
    being made at all. The previous level is restored on the way out, also
    after an exception.

    Parameters
    ----------
    name : str, optional
        Logger name.

    Examples
    --------
    >>> import logging
    >>> before = logging.getLogger("lfteach").level
    >>> with quiet_logs():
    ...     logging.getLogger("lfteach.outages").isEnabledFor(logging.CRITICAL)
    False
    >>> logging.getLogger("lfteach").level == before
    True
    """
    if not isinstance(name, str):
        raise ValueError(f"name must be a logger name (a string), got {name!r}")
    logger = logging.getLogger(name)
    saved = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield logger
    finally:
        logger.setLevel(saved)


#: Integer codes of :func:`gps_monitor_series`: valid fix, outage, persistent outage.
GPS_STATUS_CODES = {"ok": 0, "outage": 1, "persistent": 2}


class OutageRuns(NamedTuple):
    """A measured series of the bursty outage chain (:func:`bursty_outage_runs`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Step times, s (``t[k] = (k + 1) dt``).
    mask : ndarray of bool, shape (N,)
        True where the step is an outage.
    run_lengths : ndarray, shape (K,)
        Length of each run of consecutive outage steps, s, in time order.
    fraction : float
        Measured fraction of steps in outage.
    expected_fraction : float
        Long-run fraction the chain predicts, ``p_start / (p_start + p_end)``.
    persistent_share : float
        Measured share of runs that last at least ``timeout`` (NaN if no run).
    expected_persistent_share : float
        Chance that one outage lasts that long, ``(1 - p_end)**(n - 1)`` with
        ``n = steps_to_timeout(timeout, dt)``.
    timeout : float
        The persistent-outage timeout used, s.
    """

    t: np.ndarray
    mask: np.ndarray
    run_lengths: np.ndarray
    fraction: float
    expected_fraction: float
    persistent_share: float
    expected_persistent_share: float
    timeout: float


def bursty_outage_runs(
    start_probability: float = 0.005,
    mean_duration: float = 1.0,
    *,
    timeout: float = 2.0,
    dt: float = 0.1,
    duration: float = 600.0,
    seed: int = 0,
) -> OutageRuns:
    """Draw the bursty GPS outage chain for a while and measure its runs.

    The chain is :class:`lfteach.outages.BurstyOutage`: an outage starts with
    probability ``p_start`` per step and ends with ``p_end = min(1, dt /
    mean_duration)``. A run of ``n`` outage steps reaches the persistent-outage
    timeout when ``n >= steps_to_timeout(timeout, dt)`` (the monitor fires when
    the time since the last fix reaches the timeout).

    Parameters
    ----------
    start_probability : float, optional
        ``p_start`` per step, in [0, 1]. Default 0.005, the paper's number (Eq. 30)
        read as the chance an outage *starts*.
    mean_duration : float, optional
        Mean outage length, s, > 0. Default 1 s, the default scenario's value.
    timeout : float, optional
        Persistent-outage timeout, s, > 0 (default 2 s, the default scenario's).
    dt : float, optional
        Step length, s, > 0.
    duration : float, optional
        Length of the series, s, > 0 (``round(duration / dt)`` steps, at least one).
    seed : int, optional
        Seed of ``numpy.random.default_rng``, >= 0.

    Returns
    -------
    OutageRuns

    Examples
    --------
    >>> runs = bursty_outage_runs(0.005, 1.0, duration=600.0, seed=0)
    >>> runs.mask.shape, runs.expected_fraction
    ((6000,), 0.047619047619047616)
    >>> round(runs.expected_persistent_share, 3)     # 0.9 ** 19
    0.135
    >>> bool(abs(runs.fraction - runs.expected_fraction) < 0.03)
    True
    """
    cfg = outages.BurstyOutage(
        check_probability("start_probability", start_probability),
        check_positive("mean_duration", mean_duration),
        check_positive("dt", dt),
    )
    timeout = check_positive("timeout", timeout)
    n = max(1, round(check_positive("duration", duration) / dt))
    seed = check_count("seed", seed)
    mask = cfg.mask(n, np.random.default_rng(seed))
    runs = outages.outage_runs(mask)
    lengths = runs[:, 1].astype(float) * dt
    n_timeout = outages.steps_to_timeout(timeout, dt)
    share = float((runs[:, 1] >= n_timeout).mean()) if len(runs) else float("nan")
    p_s, p_e = cfg.start_probability, cfg.end_probability
    expected = outages.expected_outage_fraction(p_s, p_e) if p_s + p_e > 0 else 0.0
    return OutageRuns(
        t=dt * np.arange(1, n + 1),
        mask=mask,
        run_lengths=lengths,
        fraction=float(mask.mean()),
        expected_fraction=expected,
        persistent_share=share,
        expected_persistent_share=outages.probability_outage_lasts(p_e, n_timeout),
        timeout=timeout,
    )


def gps_monitor_series(ts, fix_valid, timeout: float = 2.0, t0: float = 0.0):
    """Run the persistent-outage monitor of §VII over a series of fix flags.

    The monitor (:func:`lfteach.outages.gps_monitor_step`) starts at ``t0`` as
    if a fix had just arrived and is stepped once per entry. Its warnings are
    logged as usual (logger ``"lfteach.outages"``).

    Parameters
    ----------
    ts : array_like, shape (N,)
        Step times, s, finite, non-decreasing, not before ``t0``.
    fix_valid : array_like of bool, shape (N,)
        Whether each step brought a valid fix (e.g. ``~mask`` of an outage mask).
    timeout : float, optional
        Persistent-outage timeout, s, > 0.
    t0 : float, optional
        Start time of the monitor, s.

    Returns
    -------
    codes : ndarray of int, shape (N,)
        :data:`GPS_STATUS_CODES`: 0 valid fix, 1 outage, 2 persistent outage.
    events : list of (float, str)
        ``(t, "gps_outage_persistent")`` and ``(t, "gps_restored")`` in time order.

    Examples
    --------
    >>> ts = 0.5 * np.arange(1, 9)                     # 0.5 s steps
    >>> fix = [True, False, False, False, False, False, True, True]
    >>> codes, events = gps_monitor_series(ts, fix, timeout=2.0)
    >>> codes
    array([0, 1, 1, 1, 2, 2, 0, 0])
    >>> events
    [(2.5, 'gps_outage_persistent'), (3.5, 'gps_restored')]
    """
    t_arr = np.asarray(ts, dtype=float)
    ok = np.asarray(fix_valid)
    if t_arr.ndim != 1:
        raise ValueError(f"ts must be 1-D, got shape {t_arr.shape}")
    if ok.shape != t_arr.shape or ok.dtype != bool:
        raise ValueError(f"fix_valid must be booleans of the shape of ts {t_arr.shape}, got {ok!r}")
    timeout = check_positive("timeout", timeout)
    state = outages.gps_monitor_init(check_finite("t0", t0))
    codes = np.empty(t_arr.shape, dtype=int)
    events = []
    for k, (t, valid) in enumerate(zip(t_arr.tolist(), ok.tolist(), strict=True)):
        state, status = outages.gps_monitor_step(state, t, valid, timeout)
        codes[k] = GPS_STATUS_CODES[status.status]
        if status.event is not None:
            events.append((t, status.event))
    return codes, events


class Recovery(NamedTuple):
    """A batch of leaders through one long GPS outage (:func:`gps_outage_recovery`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Step times, s.
    outage : ndarray of bool, shape (N,)
        True where the GPS gives no fix.
    errors : ndarray, shape (N, n_runs)
        Position error of each run's EKF, m.
    rms_error : ndarray, shape (N,)
        Root mean square of ``errors`` over the runs, m.
    predicted_std : ndarray, shape (N,)
        ``sqrt(P_xx + P_yy)`` averaged over the runs: the error the filter expects, m.
    logdet : ndarray, shape (N,)
        ``log det P`` averaged over the runs.
    first_fix_nis : ndarray, shape (n_runs,)
        NIS ``y^T S^-1 y`` of each run's first fix after the outage (NaN if the
        run ends inside the outage).
    gate : float
        The chi-square threshold the NIS is compared with (2 degrees of freedom).
    persistent_at, restored_at : float
        When the monitor of §VII declared the outage persistent and when the
        first fix ended it, s (NaN if it did not happen).
    """

    t: np.ndarray
    outage: np.ndarray
    errors: np.ndarray
    rms_error: np.ndarray
    predicted_std: np.ndarray
    logdet: np.ndarray
    first_fix_nis: np.ndarray
    gate: float
    persistent_at: float
    restored_at: float


# The recovery scenario: the default scenario's robot, sensors and estimator tuning.
_R_WHEEL, _B_WHEEL = 0.05, 0.30
_U_CIRCLE = (1.0, 0.1)               # m/s, rad/s: a 10 m circle
_ENC_STD, _GPS_STD = 0.05, 0.5       # rad/s, m
_Q0 = np.diag([0.01**2, 0.01**2, 0.002**2])
_P0 = np.diag([0.5**2, 0.5**2, 0.05**2])


def gps_outage_recovery(
    outage_start: float = 20.0,
    outage_duration: float = 20.0,
    *,
    t_end: float | None = None,
    n_runs: int = 20,
    timeout: float = 2.0,
    gate_probability: float = 0.99,
    encoder_noise_std: float = _ENC_STD,
    dt: float = 0.1,
    seed: int = 0,
) -> Recovery:
    """Leaders on a 10 m circle lose GPS for a while; how their EKFs drift and recover.

    Each run's leader drives at 1 m/s and 0.1 rad/s from ``(25, 15)``. Its EKF
    predicts with the measured wheel speeds (encoders as input, erratum 2
    design a, noise 0.05 rad/s) and fuses a GPS fix (0.5 m per axis) at every
    step outside the outage, ungated, so that the NIS of the first fix after the
    outage can be compared with the gate afterwards. The robot, noise and
    process noise are those of the default scenario.

    Parameters
    ----------
    outage_start : float, optional
        Start of the outage, s, >= 0.
    outage_duration : float, optional
        Its length, s, > 0 (the GPS is off for ``start <= t < start + duration``).
    t_end : float, optional
        End of the runs, s; default 15 s after the outage.
    n_runs : int, optional
        Number of independent runs, >= 1.
    timeout : float, optional
        Persistent-outage timeout of the monitor, s, > 0.
    gate_probability : float, optional
        Probability of the chi-square gate the first fix is compared with, in (0, 1).
    encoder_noise_std : float, optional
        Noise of each wheel-speed reading, rad/s, > 0 (default 0.05, the paper's,
        Eqs. 27-28). The filter is told the same value.
    dt : float, optional
        Step length, s, > 0.
    seed : int, optional
        Seed of ``numpy.random.default_rng``, >= 0.

    Returns
    -------
    Recovery

    Examples
    --------
    >>> rec = gps_outage_recovery(10.0, 10.0, t_end=25.0, n_runs=5, seed=1)
    >>> rec.errors.shape, round(rec.gate, 2)
    ((250, 5), 9.21)
    >>> round(rec.persistent_at, 1), round(rec.restored_at, 1)
    (12.0, 20.0)
    >>> bool(rec.rms_error[rec.t < 20].max() > 3 * rec.rms_error[rec.t < 10].mean())
    True
    """
    start = check_nonnegative("outage_start", outage_start)
    length = check_positive("outage_duration", outage_duration)
    dt = check_positive("dt", dt)
    end = start + length + 15.0 if t_end is None else check_positive("t_end", t_end)
    n_runs = check_count("n_runs", n_runs, 1)
    timeout = check_positive("timeout", timeout)
    gate = ekf.chi2_gate_threshold(gate_probability, 2)
    enc_std = check_positive("encoder_noise_std", encoder_noise_std)
    rng = np.random.default_rng(check_count("seed", seed))
    n = max(1, round(end / dt))
    ts = dt * np.arange(1, n + 1)
    off = outages.scripted_outage_active(ts, [(start, start + length)]).tolist()

    u_true = np.array(_U_CIRCLE)
    wheels = np.broadcast_to(body_to_wheel(*u_true, _R_WHEEL, _B_WHEEL), (n_runs, 2))
    truth = np.broadcast_to([25.0, 15.0, 0.0], (n_runs, 3)).copy()
    x = truth + rng.standard_normal((n_runs, 3)) * np.sqrt(np.diag(_P0))
    P = np.broadcast_to(_P0, (n_runs, 3, 3)).copy()
    R = sensors.noise_covariance(_GPS_STD, _GPS_STD)
    errors = np.empty((n, n_runs))
    std = np.empty(n)
    logdet = np.empty(n)
    first_nis = np.full(n_runs, np.nan)
    seen_outage = False
    monitor = outages.gps_monitor_init(0.0)
    persistent_at = restored_at = float("nan")
    for k, t in enumerate(ts.tolist()):
        truth = unicycle_step(truth, u_true, dt)
        z_enc = sensors.read_encoders(wheels, rng, noise_std=enc_std)
        u = sensors.encoder_to_body(z_enc, _R_WHEEL, _B_WHEEL)
        Q = sensors.encoder_process_noise(x, dt, _R_WHEEL, _B_WHEEL, enc_std) + _Q0
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))
        z = sensors.read_gps(truth, rng, noise_std=_GPS_STD, available=not off[k])
        if not off[k]:
            res = ekf.update(x, P, z, sensors.gps_model, sensors.gps_jacobian, R)
            if seen_outage and np.isnan(first_nis).all():
                first_nis = np.asarray(res.nis, dtype=float).copy()
            x, P = res.x, res.P
        else:
            seen_outage = True
        monitor, status = outages.gps_monitor_step(monitor, t, not off[k], timeout, robot="leader")
        if status.event == "gps_outage_persistent" and np.isnan(persistent_at):
            persistent_at = t
        elif status.event == "gps_restored" and np.isnan(restored_at):
            restored_at = t
        errors[k] = np.hypot(x[:, 0] - truth[:, 0], x[:, 1] - truth[:, 1])
        std[k] = np.sqrt(P[:, 0, 0] + P[:, 1, 1]).mean()
        logdet[k] = np.linalg.slogdet(P)[1].mean()
    return Recovery(
        t=ts,
        outage=np.array(off, dtype=bool),
        errors=errors,
        rms_error=np.sqrt((errors**2).mean(axis=1)),
        predicted_std=std,
        logdet=logdet,
        first_fix_nis=first_nis,
        gate=gate,
        persistent_at=persistent_at,
        restored_at=restored_at,
    )


# --------------------------------------------------------------------- figures (no matplotlib import)
def draw_outage_runs(runs: OutageRuns, fig, *, shown: float = 300.0) -> None:
    """Notebook 10's figure of :func:`bursty_outage_runs` on ``fig``: the outage pattern, the run lengths.

    Parameters
    ----------
    runs : OutageRuns
        From :func:`bursty_outage_runs`.
    fig : matplotlib.figure.Figure
        An empty figure; two axes are added to it.
    shown : float, optional
        How many seconds of the series the top strip shows.
    """
    ax_strip, ax_hist = fig.subplots(2, 1, height_ratios=(1, 2.2))
    show = runs.t <= shown
    ax_strip.fill_between(runs.t[show], 0, runs.mask[show], step="pre", color="tab:orange", lw=0)
    ax_strip.set(xlim=(0, shown), ylim=(0, 1), yticks=[], xlabel="time [s]", ylabel="no fix",
                 title=f"GPS outages in the first {shown / 60:g} minutes")
    bins = np.arange(0.05, max(runs.run_lengths.max(initial=0.0), runs.timeout) + 0.6, 0.1)
    ax_hist.hist(runs.run_lengths, bins=bins, color="tab:orange", alpha=0.8)
    ax_hist.axvline(runs.timeout, color="k", ls="--", lw=1.2, label=f"timeout {runs.timeout:g} s")
    ax_hist.set(xlabel="outage length [s]", ylabel="number of outages")
    ax_hist.set_title(f"outage fraction {runs.fraction:.3f} (chain: {runs.expected_fraction:.3f});  "
                      f"persistent share {runs.persistent_share:.2f} (chain: "
                      f"{runs.expected_persistent_share:.2f})", fontsize=9)
    ax_hist.legend(fontsize=8)


def draw_recovery(rec: Recovery, fig) -> None:
    """Notebook 10's figure of :func:`gps_outage_recovery` on ``fig``: error, ``log det P``, first NIS.

    Left, the RMS position error over the runs against the filter's own
    ``sqrt(P_xx + P_yy)``, with the moment the monitor declares the outage
    persistent; middle, ``log det P``; right, the histogram of the NIS of the first
    fix after the outage against the chi-square gate.

    Parameters
    ----------
    rec : Recovery
        From :func:`gps_outage_recovery`.
    fig : matplotlib.figure.Figure
        An empty figure; three axes are added to it.
    """
    ax_err, ax_det, ax_nis = fig.subplots(1, 3, width_ratios=(1.4, 1.4, 1))
    for ax in (ax_err, ax_det):
        if rec.outage.any():
            lo, hi = rec.t[rec.outage][0], rec.t[rec.outage][-1] + (rec.t[1] - rec.t[0])
            ax.axvspan(lo, hi, color="tab:orange", alpha=0.2, lw=0, label="GPS outage")
        ax.set_xlabel("time [s]")
    ax_err.plot(rec.t, rec.rms_error, label=f"RMS error over {rec.errors.shape[1]} runs")
    ax_err.plot(rec.t, rec.predicted_std, "--", label="filter's √(P_xx + P_yy)")
    ax_err.axvline(rec.persistent_at, color="tab:red", lw=1, label="declared persistent")
    ax_err.set(ylabel="position error [m]", title="error and what the filter expects")
    ax_err.legend(fontsize=7)
    ax_det.plot(rec.t, rec.logdet)
    ax_det.set(ylabel="log det P (det P in m⁴ rad²)", title="the uncertainty only grows in the outage")
    ax_nis.hist(rec.first_fix_nis, bins=np.arange(0, 10.5, 0.5), color="C2")
    ax_nis.axvline(rec.gate, color="k", ls="--", label=f"χ² gate {rec.gate:.2f}")
    ax_nis.set(xlabel="NIS of the first fix after the outage (no unit)", ylabel="number of runs",
               title="back in the gate")
    ax_nis.legend(fontsize=7)
