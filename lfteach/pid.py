"""PID control and the follower's distance keeping: Eqs. (23)-(25), sign fixed (erratum 7).

The textbook PID law of Eq. (23) turns an error ``e = setpoint - measurement``
into a command

    u = K_p e + K_i integral(e dt) + K_d de/dt                (Eq. 23)

and a follower adds the leader's speed as a feedforward term (Eq. 25). The
discrete controller here (:func:`pid_step`) makes the choices a real robot needs
and the paper leaves open:

* **explicit time step** ``dt`` in seconds (no wall clock), validated;
* **derivative on the measurement**: the D term is ``-K_d dy/dt`` instead of
  ``K_d de/dt``. Both agree while the setpoint is constant, but when the
  setpoint jumps, ``de/dt`` has a spike of size ``jump / dt`` (a "derivative
  kick") that the measurement does not have;
* **bounded output** ``u`` in ``[output_min, output_max]`` (a follower cannot
  drive backwards or faster than ``v_max``);
* **anti-windup**, two ways at once: the integral term is clamped to
  ``+/-integral_limit``, and it is *not integrated further* while the output is
  saturated in the direction the error pushes (conditional integration).
  Without this, a long saturation (a follower far behind, already at full speed)
  builds up a huge integral that must be unwound by an equally long error of the
  other sign: a large overshoot;
* **missing measurements** (NaN or inf): the last command is held for up to
  ``hold_time`` seconds, then the controller outputs the safe ``stop_output``
  until a valid measurement returns. The integral and the state stay finite.

The controller state is explicit (:class:`PIDState` in, :class:`PIDState` out)
and the P, I, D terms of every step are returned (:class:`PIDTerms`) for
plotting.

Sign convention for distance keeping (erratum 7)
------------------------------------------------
Eq. (24) defines ``e = d_desired - d_actual`` and Eq. (25) commands
``u = v_leader + K_p e + ...``. The gap between the robots changes at the
leader's speed minus the follower's,

    d(d_actual)/dt = v_leader - u = -K_p (d_desired - d_actual) = K_p (d_actual - d_desired),

so with the printed signs the distance error *grows* exponentially: a follower
that is too far (``d_actual > d_desired``, ``e < 0``) slows down and falls
further behind, and one that is too close speeds up and closes in. That is
positive feedback. :func:`distance_keeping_step` uses

    e = d_actual - d_desired          (positive when the follower is too far)

so that ``d(d_actual - d_desired)/dt = -K_p (d_actual - d_desired)``: the error
decays like ``exp(-K_p t)``, and a too-far follower speeds up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lfteach._validate import as_float, check_finite, check_nonnegative, check_positive

__all__ = [
    "HOLD_SLACK",
    "PIDConfig",
    "PIDState",
    "PIDTerms",
    "distance_keeping_config",
    "distance_keeping_step",
    "pid_init",
    "pid_step",
    "safe_speed",
]

#: Slack on ``hold_time``, relative to ``dt``: a hold of ``N * dt`` lasts exactly ``N`` steps
#: although ``N`` additions of ``dt`` may round a little above ``N * dt``.
HOLD_SLACK = 1e-9


def _check_limit(name: str, value, allowed_inf: float) -> float:
    """A finite float, or exactly ``allowed_inf`` (``+inf`` or ``-inf``)."""
    out = as_float(name, value)
    if out == allowed_inf:
        return out
    return check_finite(name, out)


@dataclass(frozen=True)
class PIDConfig:
    """Gains and limits of a PID controller (Eq. 23).

    The paper gives no gains; :func:`distance_keeping_config` returns the ones
    recommended for the follower.

    Parameters
    ----------
    kp : float
        Proportional gain ``K_p`` (output units per error unit), >= 0.
    ki : float
        Integral gain ``K_i`` (output units per error unit per second), >= 0.
    kd : float
        Derivative gain ``K_d`` (output units per error unit per second of
        rate, i.e. output * s / error), >= 0.
    integral_limit : float
        Bound on the integral term's contribution ``|I| <= integral_limit``, in
        output units, > 0; ``inf`` (the default) turns the clamp off (the
        conditional integration still acts).
    output_min, output_max : float
        Bounds on the command ``u``; ``output_min < output_max``. Defaults
        ``-inf`` and ``inf`` (unbounded).
    hold_time : float
        Seconds a missing (NaN/inf) measurement may hold the last command before
        the controller switches to ``stop_output``; finite, >= 0 (0 stops at
        once). Default 0.5 s (5 steps at 10 Hz).
    stop_output : float
        The safe command after ``hold_time`` without a measurement, also the
        "last command" before the first step; finite and within the output
        bounds. Default 0.0 (stand still).

    Raises
    ------
    ValueError
        Naming the first field that is out of range.

    Examples
    --------
    >>> cfg = PIDConfig(kp=1.0, ki=0.1, output_min=0.0, output_max=2.0)
    >>> cfg.kd, cfg.hold_time
    (0.0, 0.5)
    >>> PIDConfig(kp=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: kp must be >= 0, got -1.0
    """

    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.0
    integral_limit: float = math.inf
    output_min: float = -math.inf
    output_max: float = math.inf
    hold_time: float = 0.5
    stop_output: float = 0.0

    def __post_init__(self) -> None:
        def put(name: str, value: float) -> None:
            object.__setattr__(self, name, value)

        put("kp", check_nonnegative("kp", self.kp))
        put("ki", check_nonnegative("ki", self.ki))
        put("kd", check_nonnegative("kd", self.kd))
        limit = _check_limit("integral_limit", self.integral_limit, math.inf)
        if limit <= 0.0:
            raise ValueError(f"integral_limit must be > 0, got {limit!r}")
        put("integral_limit", limit)
        put("output_min", _check_limit("output_min", self.output_min, -math.inf))
        put("output_max", _check_limit("output_max", self.output_max, math.inf))
        if not self.output_min < self.output_max:
            raise ValueError(
                f"output_min must be < output_max, got {self.output_min!r} >= {self.output_max!r}"
            )
        put("hold_time", check_nonnegative("hold_time", self.hold_time))
        stop = check_finite("stop_output", self.stop_output)
        if not self.output_min <= stop <= self.output_max:
            raise ValueError(
                f"stop_output must be within [output_min, output_max] = "
                f"[{self.output_min!r}, {self.output_max!r}], got {stop!r}"
            )
        put("stop_output", stop)


class PIDState(NamedTuple):
    """What a PID controller remembers between steps.

    Attributes
    ----------
    integral : float
        The integral term ``I = K_i integral(e dt)``, in output units (so a gain
        change does not make the output jump), within ``+/-integral_limit``.
    previous_measurement : float
        The last valid measurement; NaN before the first one, which means no
        derivative on the first step.
    last_output : float
        The last command sent (held while measurements are missing).
    time_since_valid : float
        Seconds since the last valid measurement (0 right after one).
    """

    integral: float
    previous_measurement: float
    last_output: float
    time_since_valid: float


class PIDTerms(NamedTuple):
    """Diagnostics of one PID step, for plotting and tests.

    Attributes
    ----------
    u : float
        The command sent, within ``[output_min, output_max]``.
    p, i, d : float
        The proportional, integral and derivative terms. NaN on a step without
        a valid measurement (nothing was computed; ``u`` is held or stopped).
    feedforward : float
        The feedforward term added to ``p + i + d``.
    error : float
        ``e = setpoint - measurement``; NaN without a valid measurement.
    saturated : bool
        ``feedforward + p + i + d`` was outside the output bounds and was clipped.
    held : bool
        The measurement was missing and the last command was repeated.
    stopped : bool
        The measurement has been missing for longer than ``hold_time``: ``u`` is
        ``stop_output`` (a fault a supervisor should see).
    """

    u: float
    p: float
    i: float
    d: float
    feedforward: float
    error: float
    saturated: bool
    held: bool
    stopped: bool


def pid_init(config: PIDConfig, integral: float = 0.0) -> PIDState:
    """Initial state of a PID controller: no measurement yet, last command ``stop_output``.

    Parameters
    ----------
    config : PIDConfig
        The controller's configuration.
    integral : float, optional
        Initial integral term in output units (a warm start), clamped to
        ``+/-integral_limit``. Default 0.

    Returns
    -------
    PIDState

    Examples
    --------
    >>> pid_init(PIDConfig(integral_limit=0.5), integral=2.0)
    PIDState(integral=0.5, previous_measurement=nan, last_output=0.0, time_since_valid=0.0)
    """
    I0 = check_finite("integral", integral)
    lim = config.integral_limit
    return PIDState(
        integral=min(max(I0, -lim), lim),
        previous_measurement=math.nan,
        last_output=config.stop_output,
        time_since_valid=0.0,
    )


def _numbers(name: str, value, *, finite: bool) -> np.ndarray:
    """``value`` as a float array (0-d for a number), rejected by name if it is none (or not finite)."""
    try:
        scalar = np.ndim(value) == 0
    except ValueError:  # a ragged nested list: numpy cannot even say its shape
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if scalar:
        return np.asarray(check_finite(name, value) if finite else as_float(name, value))
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if finite and not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()!r}")
    return arr


def _python_if_0d(value: np.ndarray):
    """A Python ``float`` / ``bool`` for a 0-d result (one controller), the array otherwise."""
    return value.item() if value.ndim == 0 else value


def pid_step(
    config: PIDConfig,
    state: PIDState,
    setpoint: float,
    measurement: float,
    dt: float,
    feedforward: float = 0.0,
) -> tuple[PIDState, PIDTerms]:
    """One step of a discrete PID controller with feedforward, anti-windup and a hold.

    Implements Eq. (23), with derivative on the measurement, anti-windup and bounded output.

    With a valid measurement ``y`` (``e = setpoint - y``):

        P = K_p e
        I = clip(I_prev + K_i e dt, -integral_limit, integral_limit)
            (kept at I_prev if the output would saturate in the direction of e)
        D = -K_d (y - y_prev) / t_elapsed      (0 on the first measurement)
        u = clip(feedforward + P + I + D, output_min, output_max)

    where ``t_elapsed`` is the time since the previous valid measurement (``dt``
    unless measurements were missing). With a NaN/inf measurement, ``u`` is the
    last command for up to ``hold_time`` seconds, then ``stop_output``; the
    integral is frozen.

    Parameters
    ----------
    config : PIDConfig
        Gains and limits.
    state : PIDState
        State after the previous step (:func:`pid_init` at the start).
    setpoint : float
        Desired value of the measured quantity; finite.
    measurement : float
        Measured value, same units as ``setpoint``; NaN or inf when missing.
    dt : float
        Time since the previous step in seconds, > 0.
    feedforward : float, optional
        Term added to the command before clipping (output units), finite.

    Returns
    -------
    state : PIDState
        The new state (finite integral and output).
    terms : PIDTerms
        The command ``u`` and its parts.

    Raises
    ------
    ValueError
        If ``dt`` is not > 0 and finite, or ``setpoint`` / ``feedforward`` is not finite.

    Notes
    -----
    **Batch.** ``measurement`` (and ``setpoint``, ``feedforward``) may be
    arrays of shape (B,), and the state's fields arrays of that shape (a
    state from :func:`pid_init` broadcasts): then ``B`` controllers with the
    same configuration step at once, every field of the returned state and
    terms is an array of the broadcast shape, and row ``i`` equals the call
    on row ``i`` alone (tested). A Monte Carlo batch of followers uses this.
    For one controller every field is a Python ``float`` (or ``bool``).

    Examples
    --------
    >>> cfg = PIDConfig(kp=2.0, ki=1.0, kd=0.5, output_min=-10.0, output_max=10.0)
    >>> state, terms = pid_step(cfg, pid_init(cfg), setpoint=1.0, measurement=0.0, dt=0.1)
    >>> terms.u, terms.p, terms.i, terms.d        # no derivative on the first step
    (2.1, 2.0, 0.1, 0.0)
    >>> state, terms = pid_step(cfg, state, setpoint=1.0, measurement=0.2, dt=0.1)
    >>> round(terms.d, 12)                        # -K_d * 0.2 m / 0.1 s
    -1.0
    >>> _, terms = pid_step(cfg, pid_init(cfg), 1.0, np.array([0.0, 0.5, np.nan]), 0.1)  # a batch
    >>> terms.u, terms.held
    (array([2.1 , 1.05, 0.  ]), array([False, False,  True]))
    """
    dt = check_positive("dt", dt)
    r, ff, y, I_prev, y_prev, u_prev, t_prev = np.broadcast_arrays(
        _numbers("setpoint", setpoint, finite=True),
        _numbers("feedforward", feedforward, finite=True),
        _numbers("measurement", measurement, finite=False),
        *(np.asarray(v, dtype=float) for v in state),
    )
    lo, hi = config.output_min, config.output_max
    ok = np.isfinite(y)
    # time since the last valid measurement, this step included
    t_elapsed = t_prev + dt
    # No measurement: hold the last command for hold_time, then stop.
    held = ~ok & (t_elapsed <= config.hold_time + HOLD_SLACK * dt)
    stopped = ~ok & ~held
    with np.errstate(invalid="ignore", over="ignore"):  # rows without a measurement are dropped below
        # Eq. (23): the error
        e = r - y
        p = config.kp * e
        # derivative on the measurement: de/dt = -dy/dt while the setpoint is constant
        d = np.where(np.isnan(y_prev), 0.0, -config.kd * (y - y_prev) / t_elapsed)
        # integral, clamped to +/- integral_limit
        lim = config.integral_limit
        i = np.clip(I_prev + config.ki * e * dt, -lim, lim)
        v = ff + p + i + d
        # conditional integration: do not wind further into a saturated output
        wind = ((v > hi) & (e > 0.0)) | ((v < lo) & (e < 0.0))
        i = np.where(wind, I_prev, i)
        v = ff + p + i + d
        u_ok = np.clip(v, lo, hi)
    u = np.where(ok, u_ok, np.where(held, u_prev, config.stop_output))
    nan = np.nan
    new_state = PIDState(
        integral=np.where(ok, i, I_prev),
        previous_measurement=np.where(ok, y, y_prev),
        last_output=u,
        time_since_valid=np.where(ok, 0.0, t_elapsed),
    )
    terms = PIDTerms(
        u=u,
        p=np.where(ok, p, nan),
        i=np.where(ok, i, nan),
        d=np.where(ok, d, nan),
        feedforward=ff.copy(),
        error=np.where(ok, e, nan),
        saturated=ok & (u_ok != v),
        held=held,
        stopped=stopped,
    )
    return PIDState(*map(_python_if_0d, new_state)), PIDTerms(*map(_python_if_0d, terms))


def distance_keeping_config(v_max: float = 2.0) -> PIDConfig:
    """Recommended PID gains for a follower keeping its distance (Eq. 25, erratum 7).

    Tuned for the course's reference case: leader at 1 m/s, desired distance
    2 m, ``dt = 0.1`` s. With the corrected sign and ``e = d_actual - d_desired``,
    the gap obeys ``e' = v_leader - u``, so the loop is ``e' = -K_p e - I - K_d e'``:

    * ``kp = 1.0`` (m/s per m): a distance error decays with a time constant of
      about ``1/K_p = 1`` s, and ``K_p dt = 0.1`` is far inside the discrete
      stability limit ``K_p dt < 2``;
    * ``ki = 0.1`` (m/s per m s): small; it removes a steady error left by a
      biased ``v_leader`` or wheel slip. ``K_p^2 > 4 K_i`` keeps the loop
      overdamped (a 1 m error overshoots by about 6 cm);
    * ``kd = 0.0``: the gap is a pure integrator of the command, so a derivative
      term only rescales the gains by ``1 / (1 + K_d)`` (and adds a step of lag
      in discrete time) while amplifying camera noise by ``K_d / dt``. Use a
      small ``kd`` (0.05-0.1) only for a follower whose speed lags its command;
    * ``integral_limit = 0.5`` m/s: the I term may correct up to half the
      leader's speed;
    * output in ``[0, v_max]``: a follower does not reverse, and ``v_max``
      (default 2 m/s, twice the leader's speed) leaves room to catch up;
    * ``hold_time = 0.5`` s (5 camera frames), then ``stop_output = 0`` (stand
      still).

    Parameters
    ----------
    v_max : float, optional
        Top speed of the follower in m/s, > 0.

    Returns
    -------
    PIDConfig

    Examples
    --------
    >>> cfg = distance_keeping_config(v_max=1.5)
    >>> cfg.kp, cfg.ki, cfg.kd, cfg.output_min, cfg.output_max
    (1.0, 0.1, 0.0, 0.0, 1.5)
    """
    v_max = check_positive("v_max", v_max)
    return PIDConfig(
        kp=1.0,
        ki=0.1,
        kd=0.0,
        integral_limit=0.5,
        output_min=0.0,
        output_max=v_max,
        hold_time=0.5,
        stop_output=0.0,
    )


def distance_keeping_step(
    config: PIDConfig,
    state: PIDState,
    d_desired: float,
    d_actual: float,
    v_leader: float,
    dt: float,
) -> tuple[PIDState, PIDTerms]:
    """Follower speed command that keeps a distance to its predecessor.

    Implements Eqs. (24)-(25) with the sign corrected (erratum 7): ``e = d_actual - d_desired``.

    The command is ``u = v_leader + K_p e + K_i integral(e dt) + K_d de/dt``
    with ``e = d_actual - d_desired``: positive when the follower is too far, so
    it drives faster than the leader and closes the gap (the paper's printed
    ``e = d_desired - d_actual`` does the opposite; see the module docstring for
    the derivation). ``v_leader`` is the feedforward: with it, a follower at the
    right distance drives at the leader's speed with zero error, where a
    feedback-only loop would need a standing error of ``v_leader / K_p`` to move
    at all.

    Internally this is :func:`pid_step` on the follower's position *relative to
    the leader* along the path, ``-d_actual``, with setpoint ``-d_desired``:
    the error ``-d_desired - (-d_actual)`` is the one above, and the derivative
    on the measurement is ``K_d d(d_actual)/dt`` (the gap opening makes the
    follower speed up). The state's ``previous_measurement`` therefore holds
    ``-d_actual``.

    Parameters
    ----------
    config : PIDConfig
        Gains and limits, e.g. :func:`distance_keeping_config`; the output is a
        speed in m/s.
    state : PIDState
        Controller state (:func:`pid_init` at the start).
    d_desired : float
        Desired distance to the predecessor in metres, > 0.
    d_actual : float
        Measured (or estimated) distance in metres, >= 0; NaN or inf when there
        is no measurement (the last command is held, then the follower stops).
    v_leader : float
        Speed of the predecessor in m/s (the feedforward), finite.
    dt : float
        Time step in seconds, > 0.

    ``d_actual`` and ``v_leader`` may be arrays of shape (B,) with an array
    state: a batch of followers, as in :func:`pid_step` (Notes there).

    Returns
    -------
    state : PIDState
    terms : PIDTerms
        ``terms.u`` is the follower's speed command in m/s; ``terms.error`` is
        ``d_actual - d_desired``.

    Raises
    ------
    ValueError
        If ``d_desired`` is not > 0, ``d_actual`` is negative, ``v_leader`` is
        not finite, or ``dt`` is not > 0.

    Examples
    --------
    >>> cfg = distance_keeping_config(v_max=2.0)
    >>> state = pid_init(cfg)
    >>> state, terms = distance_keeping_step(cfg, state, 2.0, 3.0, 1.0, 0.1)  # 1 m too far
    >>> terms.error, round(terms.u, 3)          # faster than the leader's 1 m/s
    (1.0, 2.0)
    >>> _, terms = distance_keeping_step(cfg, pid_init(cfg), 2.0, 1.5, 1.0, 0.1)  # too close
    >>> round(terms.u, 3)                       # slower than the leader
    0.495
    """
    d_des = check_positive("d_desired", d_desired)
    d_act = _numbers("d_actual", d_actual, finite=False)
    too_close = np.isfinite(d_act) & (d_act < 0.0)  # NaN/inf: a missing measurement, held
    if too_close.any():
        raise ValueError(f"d_actual must be >= 0, got {float(d_act[too_close][0])!r}")
    v_l = _numbers("v_leader", v_leader, finite=True)
    return pid_step(config, state, setpoint=-d_des, measurement=-d_act, dt=dt, feedforward=v_l)


def safe_speed(v, gap, safe_distance: float, safety_time: float = 1.0):
    """A speed command limited so that the gap to the robot ahead never closes below a safe distance.

    The safety layer under the distance keeper (issue "followers never collide";
    the paper has none): whatever the controller asks for, a follower drives at
    most

        v_max = max(0, (gap - safe_distance) / safety_time)

    so the margin left above the safe distance closes no faster than in
    ``safety_time`` seconds (an exponential approach, never a crossing, if the
    robot ahead stands still), and at or below the safe distance the follower
    stands still. It never reverses: a predecessor that moves away opens the gap,
    and the follower drives on.

    Parameters
    ----------
    v : float or array_like
        The controller's speed command, m/s (>= 0 for a robot that does not reverse).
    gap : float or array_like
        The measured distance to the robot ahead, m (the camera's range, or the
        estimated gap when the camera sees nothing); broadcasts against ``v``.
    safe_distance : float
        The gap never to close, m, > 0.
    safety_time : float, optional
        Time to close what is left above the safe distance, s, > 0.

    Returns
    -------
    float or ndarray
        ``min(v, v_max)``; a Python float for scalar input. NaN ``gap`` (nothing
        measured) leaves ``v`` unchanged.

    Examples
    --------
    >>> safe_speed(1.0, 3.0, 1.5)          # 1.5 m of margin: 1 m/s is allowed
    1.0
    >>> safe_speed(1.0, 2.0, 1.5)          # 0.5 m left: at most 0.5 m/s
    0.5
    >>> safe_speed(1.0, 1.2, 1.5)          # inside the safe distance: stand still
    0.0
    >>> safe_speed([1.0, 1.0], [2.0, 1.0], 1.5)
    array([0.5, 0. ])
    """
    safe = check_positive("safe_distance", safe_distance)
    T = check_positive("safety_time", safety_time)
    v = _numbers("v", v, finite=True)
    gap = _numbers("gap", gap, finite=False)
    v_max = np.maximum((gap - safe) / T, 0.0)
    return _python_if_0d(np.where(v_max < v, v_max, v))  # NaN gap: v_max < v is False, v stays
