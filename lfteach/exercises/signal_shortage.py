"""Checks for the exercises of notebook 11 (follower signal shortage).

* :func:`check_accept_message`: the stale-message rule of the link monitor
  (ignore duplicates, out-of-order and impossible stamps);
* :func:`check_effective_noise`: fold the predecessor's covariance into the
  camera noise, ``R_eff = R_cam + J_l P_l J_l^T`` (erratum 6);
* :func:`check_extrapolation_error`: a value, how far the "last known valid
  velocity" puts a turning leader after a while;
* :func:`check_safe_speed`: the safety layer's braking rule, driven behind a
  stop-and-go predecessor (:func:`lfteach.lessons.signal_shortage.stop_and_go_run`)
  and compared with :func:`lfteach.pid.safe_speed`;
* :func:`check_braking_error`: how far ahead of a predecessor that brakes to a
  stop its last-velocity guess runs (a transfer of exercise 3 to braking).

Examples
--------
>>> check_accept_message(accept_message).status
'correct'
>>> print(check_accept_message(lambda stamp, last, t: stamp is not None))   # doctest: +ELLIPSIS
[incorrect] stale-message rule: for a duplicate (stamp 0.9 s, last accepted 0.9 s, now 1 s) expected
False, got True.
A message with the same stamp as the last accepted one is a duplicate...
"""

from __future__ import annotations

import math

import numpy as np

from lfteach import outages, pid, sensors
from lfteach.exercises import (
    Feedback,
    NotAttempted,
    attempted,
    call_attempt,
    check_function,
    check_value,
    correct,
    diagnose_by_variants,
    format_value,
    incorrect,
    not_attempted,
)
from lfteach.lessons.outages import quiet_logs
from lfteach.lessons.signal_shortage import STOP_AND_GO_PROFILE, stop_and_go_run

__all__ = [
    "BRAKING_CASES",
    "EXTRAPOLATION_SETTING",
    "SAFE_SPEED_CASES",
    "accept_message",
    "braking_error",
    "check_accept_message",
    "check_braking_error",
    "check_effective_noise",
    "check_extrapolation_error",
    "check_safe_speed",
    "extrapolation_error",
]


# ---------------------------------------------------------- exercise 1: stale messages


def accept_message(stamp, last_stamp, t) -> bool:
    """The reference: whether :func:`lfteach.outages.link_monitor_step` accepts a message.

    Parameters
    ----------
    stamp : float or None
        Time stamp of the message received now, s; None when none arrived.
    last_stamp : float
        Stamp of the last accepted message, s (``-inf`` before the first).
    t : float
        Now (receive time), s.

    Returns
    -------
    bool

    Examples
    --------
    >>> accept_message(1.0, 0.9, 1.0), accept_message(0.8, 0.9, 1.0), accept_message(None, 0.9, 1.0)
    (True, False, False)
    """
    state = outages.LinkMonitorState(t_last_message=t, last_message_stamp=last_stamp,
                                      dead_reckoning=False, t=t)
    with quiet_logs():
        return bool(outages.link_monitor_step(state, t, stamp)[1].accepted)


_NAN, _INF = float("nan"), float("inf")
# (what the case is, (stamp, last_stamp, t), the mistake a wrong answer on it means)
_MESSAGE_CASES = [
    ("a fresh message", (1.0, 0.9, 1.0),
     "A message newer than the last accepted one and stamped no later than now is to be used; one "
     "stamped exactly now is the usual, fresh case (stamp <= t, not stamp < t)."),
    ("a duplicate", (0.9, 0.9, 1.0),
     "A message with the same stamp as the last accepted one is a duplicate: accept only stamps "
     "strictly newer than last_stamp."),
    ("a message older than the last one", (0.8, 0.9, 1.0),
     "This message is older than the last accepted one: it arrived out of order. Using it would mean "
     "predicting backwards in time (a negative dt); ignore it."),
    ("a stamp from the future", (1.2, 0.9, 1.0),
     "A stamp later than now cannot be right (a clock error): ignore the message."),
    ("a NaN stamp", (_NAN, 0.9, 1.0),
     "A stamp that is NaN is not a time at all: ignore it (math.isfinite(stamp) is False). Note that "
     "every comparison with NaN is False, so 'not (stamp <= last_stamp)' lets it through."),
    ("an infinite stamp", (_INF, 0.9, 1.0),
     "An infinite stamp is not a time: ignore it (check math.isfinite(stamp))."),
    ("no message (None)", (None, 0.9, 1.0),
     "None means that no message arrived this step: there is nothing to accept."),
    ("the first message", (0.5, -_INF, 1.0),
     "Before the first message last_stamp is -inf, so any finite stamp up to now is newer: accept it."),
    ("a late but newer message", (0.95, 0.9, 1.0),
     "A late message that is still newer than the last accepted one is fine: its content is old, "
     "but it is the newest there is (its age says how old)."),
]


def check_accept_message(fn) -> Feedback:
    """Check ``fn(stamp, last_stamp, t) -> bool``: accept a message only if it is new and possible.

    Accept when the stamp is a finite number, not later than ``t``, and
    strictly newer than ``last_stamp``; reject None (no message), duplicates,
    out-of-order messages, stamps from the future, NaN and inf.

    Parameters
    ----------
    fn : callable
        The learner's rule.

    Returns
    -------
    Feedback
        Compared with the link monitor of §VIII on nine cases, each named in the feedback.
    """
    name = "stale-message rule"
    if fn is None or fn is Ellipsis:
        return not_attempted(name)
    for what, args, hint in _MESSAGE_CASES:
        expected = accept_message(*args)
        stamp, last, t = args
        where = (f"{what} (stamp {stamp:g} s, last accepted {last:g} s, now {t:g} s)" if stamp is not None
                 else f"{what} (last accepted {last:g} s, now {t:g} s)")
        try:
            got = fn(*args)
        except NotImplementedError:
            return not_attempted(name)
        except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
            return incorrect(name, f"for {where} it raised {type(exc).__name__}: {exc}")
        if not attempted(got):
            if _all_none(fn):
                return not_attempted(name)
            return incorrect(name, f"for {where} it returned {got!r}; return True or False on every path.")
        if not isinstance(got, bool | np.bool_):
            return incorrect(name, f"for {where} it returned {got!r}; return True or False.")
        if bool(got) != expected:
            return incorrect(name, f"for {where} expected {expected}, got {bool(got)}.\n{hint}")
    return correct(name, f"agrees with the link monitor on all {len(_MESSAGE_CASES)} cases: fresh, late, "
                         "first, duplicate, out of order, from the future, NaN, inf, none.")


def _all_none(fn) -> bool:
    """Whether ``fn`` returns a placeholder on every case (an empty body such as ``pass``)."""
    for _, args, _ in _MESSAGE_CASES:
        try:
            if attempted(fn(*args)):
                return False
        except Exception:
            return False
    return True


# ---------------------------------------------------- exercise 2: fold P into R

_CASES_R = [
    (np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0]), np.diag([0.05**2, np.radians(1.0) ** 2]),
     np.diag([0.04, 0.04])),
    (np.array([10.0, 5.0, 1.0]), np.array([12.0, 3.0]), np.diag([0.01, 0.001]),
     np.array([[0.09, 0.03], [0.03, 0.05]])),
    (np.array([-2.0, 7.0, -2.5]), np.array([-4.5, 9.0]), np.diag([0.0025, 0.0003]),
     np.array([[0.2, -0.05], [-0.05, 0.1]])),
    (np.array([25.0, 25.0, 3.0]), np.array([22.0, 25.5]), np.diag([0.0025, 0.0003]), np.zeros((2, 2))),
]


def _J(x, lxy):
    return sensors.camera_jacobian_leader(x, lxy)


_R_MISTAKES = [
    (lambda x, lxy, R, P: np.asarray(R, dtype=float),
     "You returned R_cam unchanged: that fuses the predecessor's position as if it were exact. Add "
     "J_l P_l J_l^T, the predecessor's uncertainty seen through the camera model."),
    (lambda x, lxy, R, P: _J(x, lxy) @ P @ _J(x, lxy).T,
     "R_cam is missing: you returned only J_l P_l J_l^T, the predecessor's uncertainty. The camera's "
     "own noise is still there: R_eff = R_cam + J_l P_l J_l^T. (With P_l = 0 yours would say the "
     "reading is exact.)"),
    (lambda x, lxy, R, P: _J(x, lxy).T @ P @ _J(x, lxy),
     "R_cam is missing, and the product is the wrong way round: R_eff = R_cam + J_l P_l J_l^T."),
    (lambda x, lxy, R, P: np.asarray(P, dtype=float),
     "You returned P_l, the predecessor's position covariance, alone. R_cam is missing, and P_l is in "
     "m^2 of x and y while the camera measures range (m) and bearing (rad): R_cam + J_l P_l J_l^T."),
    (lambda x, lxy, R, P: np.asarray(R) + np.asarray(P),
     "You added P_l to R_cam directly. P_l is a position covariance (m^2); the camera measures range "
     "(m) and bearing (rad). Map it through J_l = d h / d(x_l, y_l): R_cam + J_l P_l J_l^T."),
    (lambda x, lxy, R, P: np.asarray(R) + _J(x, lxy).T @ P @ _J(x, lxy),
     "The order is J_l P_l J_l^T (2x2 camera space), not J_l^T P_l J_l."),
    (lambda x, lxy, R, P: np.asarray(R) + _J(x, lxy) @ P @ _J(x, lxy),
     "Transpose the second Jacobian: J_l P_l J_l^T."),
    (lambda x, lxy, R, P: np.asarray(R) - _J(x, lxy) @ P @ _J(x, lxy).T,
     "Uncertainty adds: R_eff = R_cam + J_l P_l J_l^T, with a plus."),
    (lambda x, lxy, R, P: np.asarray(R) + np.diag(np.diag(_J(x, lxy) @ P @ _J(x, lxy).T)),
     "Keep the off-diagonal terms of J_l P_l J_l^T: an error in the leader's position moves range "
     "and bearing together."),
]


def check_effective_noise(fn) -> Feedback:
    """Check ``fn(x, leader_xy, R_cam, P_leader) -> (2, 2)``: ``R_cam + J_l P_l J_l^T`` (erratum 6).

    Parameters
    ----------
    fn : callable
        The learner's function; ``J_l`` is the Jacobian of the camera model
        with respect to the leader's position (``-H[:, :2]``, or ``H[:, :2]``:
        the sign cancels in the product).

    Returns
    -------
    Feedback
        Compared with :func:`lfteach.sensors.camera_effective_noise` on four
        geometries with a sideways offset (so every entry of ``J_l`` matters).

    Examples
    --------
    >>> check_effective_noise(sensors.camera_effective_noise).status
    'correct'
    """
    return check_function(
        fn,
        sensors.camera_effective_noise,
        [tuple(a.copy() for a in case) for case in _CASES_R],
        name="fold the covariance into R",
        rtol=1e-9,
        atol=1e-12,
        diagnose=diagnose_by_variants(_R_MISTAKES),
        what="equals R_cam + J_l P_l J_l^T on four geometries, correlated P_l and P_l = 0 included.",
    )


# ---------------------------------------------------------- exercise 3: a value

#: Exercise 3: a leader on a circle at this speed (m/s) and turn rate (rad/s), message this old (s).
EXTRAPOLATION_SETTING = {"speed": 1.0, "turn_rate": 0.2, "age": 10.0}


def extrapolation_error(speed: float, turn_rate: float, age: float) -> float:
    """Distance between a leader on a circle and its straight-line extrapolation after ``age`` seconds.

    The leader drives an arc of radius ``rho = v / omega``; after ``age`` it
    has turned ``phi = omega age`` and, in the frame of its last pose, sits at
    ``rho (sin phi, 1 - cos phi)``. The straight line of its last velocity puts
    it at ``(v age, 0)``.

    Parameters
    ----------
    speed : float
        ``v``, m/s.
    turn_rate : float
        ``omega``, rad/s (0: a straight line, no error).
    age : float
        Seconds since the message.

    Returns
    -------
    float
        The distance, m.

    Examples
    --------
    >>> round(extrapolation_error(1.0, 0.2, 10.0), 3)
    8.937
    >>> extrapolation_error(1.0, 0.0, 10.0)
    0.0
    """
    if turn_rate == 0.0:
        return 0.0
    rho, phi = speed / turn_rate, turn_rate * age
    return float(math.hypot(speed * age - rho * math.sin(phi), rho * (1.0 - math.cos(phi))))


def _degree_mistakes(v: float, w: float, T: float) -> list[tuple[float, str]]:
    """Answers to exercise 3 with an angle in degrees somewhere, each with what went wrong.

    The turn rate ``w`` is in rad/s and the angle ``phi = w T`` in rad. Besides the sine
    of ``phi`` in degrees (listed with the other mistakes), a learner may read ``phi``
    as degrees (``sin(radians(2.0))``), or turn the rate into deg/s, which shrinks the
    radius ``v / w`` by 57.3 whether or not the angle is converted back for the sine.
    """
    w_deg, phi = math.degrees(w), w * T
    rho, rho_deg = v / w, v / w_deg

    def error(radius, angle):
        return math.hypot(v * T - radius * math.sin(angle), radius * (1.0 - math.cos(angle)))

    radius_msg = (f"An angle in degrees: with omega = {w_deg:.4g} deg/s the radius v / omega is "
                  f"{rho_deg:.3g} m, not {rho:g} m. Keep omega = {w:g} rad/s: rho = v / omega = {rho:g} m, "
                  f"phi = omega T = {phi:g} rad, and math.sin(phi) of the radians.")
    return [
        (error(rho, math.radians(phi)),
         f"An angle in degrees: you read phi = {phi:g} as degrees (math.radians(phi), or "
         f"np.sin(np.deg2rad(phi))). omega T = {phi:g} is already in radians, about a third of a turn: "
         "use math.sin(phi) directly."),
        (error(rho_deg, phi), radius_msg),
        (error(rho_deg, w_deg * T), radius_msg),
    ]


def check_extrapolation_error(value) -> Feedback:
    """Check the distance between the leader and its straight-line extrapolation (exercise 3).

    Setting: :data:`EXTRAPOLATION_SETTING` (1 m/s, 0.2 rad/s, a message 10 s old).

    Parameters
    ----------
    value : float or None
        The learner's answer, m.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> print(check_extrapolation_error(10.0))      # doctest: +ELLIPSIS
    [incorrect] extrapolation error: expected 8.93743, got 10.
    That is the small-angle approximation...
    """
    name = "extrapolation error"
    if not attempted(value):
        return not_attempted(name, "Replace ``None`` with your answer, run the cell, then run this check "
                                   "again.")
    v, w, T = (EXTRAPOLATION_SETTING[k] for k in ("speed", "turn_rate", "age"))
    rho, phi = v / w, w * T
    expected = extrapolation_error(v, w, T)
    known = [
        (0.5 * v * w * T**2, "That is the small-angle approximation (1/2) v omega T^2; after 10 s the leader "
                             "has turned 2 rad, far from small. Use the arc: rho (sin phi, 1 - cos phi)."),
        (rho * (1 - math.cos(phi)), "That is only the sideways part; the along-track part v T - rho sin(phi) "
                                    "counts too: take the length of the whole difference vector."),
        (v * T - rho * math.sin(phi), "That is only the along-track part; the sideways part "
                                      "rho (1 - cos phi) counts too."),
        (2 * rho * math.sin(phi / 2), "That is the chord from the old position to the true one: compare the "
                                      "true position with the extrapolated one, (v T, 0)."),
        (math.hypot(v * T - rho * math.sin(math.degrees(phi)), rho * (1 - math.cos(math.degrees(phi)))),
         "The angle phi = omega T is in radians: use math.sin(2.0), not the sine of 2 degrees."),
        *_degree_mistakes(v, w, T),
    ]
    try:
        val = float(value)
    except (TypeError, ValueError):
        return incorrect(name, f"expected a distance in metres, got {value!r}")
    hint = next((msg for wrong, msg in known
                 if math.isfinite(val) and math.isclose(val, wrong, rel_tol=1e-3)), None)
    if hint is None:
        hint = ("In the frame of the last pose: true position rho (sin phi, 1 - cos phi) with "
                "rho = v / omega, phi = omega T; extrapolated (v T, 0); the error is the distance "
                "between them.")
    return check_value(val, expected, name=name, rtol=1e-3, hint=hint,
                       what=f"{val:.3g} m: after 10 s the last velocity is already useless for fusing.")


# ---------------------------------------------------------- exercise 4: the braking rule

#: Exercise 4: ``(v, gap, safe_distance, safety_time)`` cases the rule must agree with
#: :func:`lfteach.pid.safe_speed` on (after the stop-and-go drive); safety times other than 1 s.
SAFE_SPEED_CASES = (
    (1.0, 3.0, 1.5, 1.0),        # room enough: the command stands
    (1.0, 2.0, 1.5, 1.0),        # 0.5 m of margin: at most 0.5 m/s
    (1.0, 1.55, 1.5, 1.0),       # 5 cm: 0.05 m/s
    (1.0, 1.2, 1.5, 1.0),        # inside the safe distance: stand still
    (1.0, 1.5, 1.5, 1.0),        # on the line: stand still
    (1.2, 1.9, 1.5, 0.5),        # a shorter safety time allows more: 0.8 m/s
    (1.5, 2.1, 1.0, 2.0),        # a longer one less: 0.55 m/s
    (0.3, 1.8, 1.5, 2.0),        # 0.15 m/s
    (0.8, 2.5, 1.5, 0.5),        # the command is the lower one
    (0.0, 5.0, 1.5, 1.0),        # a follower asked to stand stands
)
_DT_GUESS = 0.1                  # the step a learner may divide by instead of the safety time

_SAFE_SPEED_MISTAKES = [
    (lambda v, g, s, T: min(v, max(0.0, (s - g) / T)),
     "The margin is gap - safe_distance (positive while there is room); with safe_distance - gap "
     "the follower stands when the gap is wide and drives when it is too close."),
    (lambda v, g, s, T: min(v, (s - g) / T),
     "The margin is gap - safe_distance (positive while there is room), not safe_distance - gap; "
     "and clamp the limit at 0 with max(0.0, ...)."),
    (lambda v, g, s, T: min(v, max(0.0, (g - s) / _DT_GUESS)),
     "You divided the margin by the time step (0.1 s) instead of safety_time: that closes the whole "
     "margin in a single step, with nothing left for a reading that is a step old (or noisy), so "
     "the follower overshoots into the safe distance. Divide by safety_time."),
    (lambda v, g, s, T: min(v, max(0.0, (g - s) * T)),
     "Divide the margin by safety_time, do not multiply: (gap - safe_distance) / safety_time is a "
     "speed (m / s); a longer safety time must mean a gentler approach."),
    (lambda v, g, s, T: min(v, (g - s) / T),
     "Inside the safe distance (gap - safe_distance) / safety_time is negative, and the follower "
     "backs up. Robots here never reverse: clamp the limit at 0, max(0.0, ...)."),
    (lambda v, g, s, T: max(v, max(0.0, (g - s) / T)),
     "Take the smaller of the command and the limit, min(v, limit): the rule may only slow the "
     "follower down, never speed it up."),
    (lambda v, g, s, T: max(0.0, (g - s) / T),
     "You returned the limit itself; return min(v, limit): the safety layer may slow the controller's "
     "command down, but not replace it (with a wide gap the follower would race)."),
    (lambda v, g, s, T: v if g > s else 0.0,
     "This brakes only at the line: at full speed until the gap reaches safe_distance, then 0. "
     "A reading a step old (or a robot that cannot stop at once) carries it over the line. Slow down "
     "before it: at most (gap - safe_distance) / safety_time."),
]
_GO_TIMES = tuple(t for (t, v), (_, v_before) in zip(STOP_AND_GO_PROFILE[1:], STOP_AND_GO_PROFILE[:-1],
                                                                  strict=True)
                  if v > 0.0 and v_before == 0.0)
_RESUME_WITHIN = 4.0             # s after the predecessor drives off: the follower must be moving


def _safe_speed_hint(fn, args) -> str:
    """The known mistake that the learner's rule is, judged at ``args`` and on every case, or ''.

    Only a variant that agrees with the learner's answers on :data:`SAFE_SPEED_CASES`
    as well as at ``args`` names the mistake (a rule of the learner's own, or one
    that remembers, agrees with none: then the behaviour speaks for itself).
    """
    cases = [tuple(args), *SAFE_SPEED_CASES]
    try:
        got = [float(fn(*c)) for c in cases]
    except Exception:  # a failing call says nothing here; the caller already reported what happened
        return ""
    for wrong, message in _SAFE_SPEED_MISTAKES:
        if all(math.isclose(g, float(wrong(*c)), rel_tol=1e-9, abs_tol=1e-12)
               for g, c in zip(got, cases, strict=True)):
            return message
    return ""


def check_safe_speed(fn) -> Feedback:
    """Check ``fn(v, gap, safe_distance, safety_time) -> float``: the braking rule of the safety layer.

    First a drive: :func:`lfteach.lessons.signal_shortage.stop_and_go_run` with
    ``fn`` as the rule (a controller that always asks for 1 m/s, a predecessor
    that stops dead twice, a gap reading one step old, the follower starting
    inside the safe distance). The follower must never reverse, never drive
    faster than it was asked to, never close a gap that is at or below the safe
    distance nor cross it from above, and drive on within 4 s each time the
    predecessor leaves. Then the rule must equal :func:`lfteach.pid.safe_speed`,
    ``min(v, max(0, (gap - safe_distance) / safety_time))``, on
    :data:`SAFE_SPEED_CASES`. A wrong answer is matched against known mistakes
    (a flipped sign, the time step instead of the safety time, reversing, a
    rule that brakes only at the line, ...), and a follower that stays stopped
    is reported as such.

    Parameters
    ----------
    fn : callable
        The learner's rule.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_safe_speed(pid.safe_speed).status
    'correct'
    >>> print(check_safe_speed(lambda v, gap, safe, T: min(v, (gap - safe) / T)))  # doctest: +ELLIPSIS
    [incorrect] braking rule: the follower reversed: at t = 0.0 s, with a gap of 1.2 m (the safe...
    """
    name = "braking rule"
    probe = SAFE_SPEED_CASES[0]
    try:
        first = call_attempt(fn, *probe)
    except NotAttempted:
        return not_attempted(name)
    except Exception as exc:  # the learner's code failed: say how, do not crash the notebook
        return incorrect(name, f"calling it with ({', '.join(map(format_value, probe))}) raised "
                               f"{type(exc).__name__}: {exc}")
    try:
        float(first)
    except (TypeError, ValueError):
        return incorrect(name, f"it returned {first!r}; return a speed, a number in m/s.")
    try:
        run = stop_and_go_run(fn)
    except NotImplementedError:
        return not_attempted(name)
    except Exception as exc:
        return incorrect(name, f"on the stop-and-go drive {type(exc).__name__}: {exc}")
    problem = _drive_problem(run)
    if problem is not None:
        k, what = problem
        args = (run.command, float(run.measured[k]), run.safe_distance, run.safety_time)
        hint = _safe_speed_hint(fn, args)
        return incorrect(name, what + (f"\n{hint}" if hint else ""))
    fb = check_function(fn, pid.safe_speed, SAFE_SPEED_CASES, name=name, rtol=1e-9, atol=1e-9,
                        diagnose=lambda got, expected, args: _safe_speed_hint(fn, args))
    if not fb.ok:
        return fb
    resumed = [float(run.t[np.argmax((run.t >= t0) & (run.speed > 0.5 * run.command))] - t0)
               for t0 in _GO_TIMES]
    return correct(name, f"behind the stop-and-go predecessor the gap never fell below "
                         f"{run.gap.min():.2f} m (its start; safe distance {run.safe_distance:g} m), "
                         f"the follower never reversed, and it was driving again "
                         f"{max(resumed):.1f} s after each departure; it equals "
                         f"min(v, max(0, (gap - safe_distance) / safety_time)) on all "
                         f"{len(SAFE_SPEED_CASES)} cases.")


def _drive_problem(run) -> tuple[int, str] | None:
    """The first thing that went wrong on the drive: ``(step, what)``, or None."""
    safe, tol = run.safe_distance, 1e-9
    found = []
    back = np.flatnonzero(run.speed < -tol)
    if back.size:
        k = int(back[0])
        found.append((k, f"the follower reversed: at t = {run.t[k]:.1f} s, with a gap of "
                         f"{run.measured[k]:.3g} m (the safe distance is {safe:g} m), your rule "
                         f"returned {run.speed[k]:.3g} m/s."))
    fast = np.flatnonzero(run.speed > run.command + tol)
    if fast.size:
        k = int(fast[0])
        found.append((k, f"at t = {run.t[k]:.1f} s the controller asked for {run.command:g} m/s and your "
                         f"rule returned {run.speed[k]:.3g} m/s: a safety layer may only slow down."))
    closed = np.flatnonzero(run.gap[1:] < np.minimum(run.gap[:-1], safe) - tol)
    if closed.size:
        k = int(closed[0])
        before, after = run.gap[k], run.gap[k + 1]
        what = (f"at t = {run.t[k]:.1f} s the gap was {before:.3f} m, already at or inside the safe "
                f"distance {safe:g} m, and your rule drove on at {run.speed[k]:.3g} m/s, closing it to "
                f"{after:.3f} m."
                if before <= safe + tol else
                f"the follower crossed the safe distance: at t = {run.t[k + 1]:.1f} s the gap was "
                f"{after:.3f} m < {safe:g} m (the smallest on the drive: {run.gap[k:].min():.3f} m; the "
                f"rule saw {run.measured[k]:.3f} m and returned {run.speed[k]:.3g} m/s).")
        found.append((k, what))
    for t0 in _GO_TIMES:
        window = (run.t >= t0) & (run.t < t0 + _RESUME_WITHIN)
        if window.any() and run.speed[window].max() <= 0.5 * run.command:
            k = int(np.flatnonzero(window)[-1])
            moved = "never moved" if run.speed.max() <= tol else "did not drive on"
            found.append((k, f"the predecessor drove off at t = {t0:g} s, but the follower {moved}: "
                             f"{_RESUME_WITHIN:g} s later the gap was {run.measured[k]:.3g} m, well above "
                             f"the safe distance {safe:g} m, and your rule returned {run.speed[k]:.3g} m/s. "
                             "The limit must come from the gap now: a stopped follower whose gap opens "
                             "again may drive (if your rule remembers that it stopped, with a flag or "
                             "a global, drop that)."))
            break
    return min(found, default=None, key=lambda f: f[0])


# ------------------------------------------- exercise 5: a predecessor that brakes

#: Exercise 5: ``(speed, deceleration, brake_after, age)`` cases (m/s, m/s^2, s, s): stopped
#: (the first two), still braking, not braking yet, braking from the last message on.
BRAKING_CASES = (
    (1.0, 0.5, 3.0, 12.0),       # the notebook's link loss: brakes 3 s in, stands after 2 s more
    (1.5, 0.3, 2.0, 10.0),
    (1.0, 0.5, 3.0, 4.0),        # 1 s into the braking
    (0.8, 2.0, 1.0, 1.3),
    (1.0, 0.5, 3.0, 2.0),        # before it brakes the guess is right
    (2.0, 1.0, 0.0, 5.0),        # brakes as the last message leaves
    (2.0, 0.8, 1.5, 0.5),        # not braking yet
)


def _braking(v, a, tb, age, *, stops=True, delay=True, clamp=True, stop_distance=None, instant=False,
             what="error"):
    tau = age - tb if delay else age
    if clamp:
        tau = max(0.0, tau)
    t_stop = v / a
    if instant:
        lost = v * tau                                      # the guess's lead over a robot that stood at once
    elif stops and tau > t_stop:
        lost = v * tau - (v * v / (2.0 * a) if stop_distance is None else stop_distance(v, a))
    else:
        lost = 0.5 * a * tau * tau
    if what == "travelled":                                 # how far the predecessor drove
        return v * age - lost
    return lost if what == "error" else -lost


def braking_error(speed: float, deceleration: float, brake_after: float, age: float) -> float:
    """The reference: distance (m) from a braking predecessor to its last-velocity guess.

    The predecessor drove straight at ``speed`` when its last message left. It keeps
    that speed for ``brake_after`` seconds, then brakes at a constant ``deceleration``
    until it stands (after ``speed / deceleration`` s), and then stays. The guess of
    Sec. VIII carries it on at ``speed``. After ``age`` seconds, with ``tau = max(0,
    age - brake_after)``, the guess is ahead by ``a tau**2 / 2`` while it brakes and by
    ``v tau - v**2 / (2 a)`` once it stands.

    Parameters
    ----------
    speed : float
        ``v``, m/s (> 0).
    deceleration : float
        ``a``, m/s^2 (> 0).
    brake_after : float
        s from the last message to the start of the braking (>= 0).
    age : float
        s since the last message (>= 0).

    Returns
    -------
    float
        m, >= 0.

    Examples
    --------
    >>> [braking_error(1.0, 0.5, 3.0, age) for age in (12.0, 4.0, 2.0)]    # stands, brakes, not yet
    [8.0, 0.25, 0.0]
    """
    return float(_braking(float(speed), float(deceleration), float(brake_after), float(age)))


_BRAKING_MISTAKES = [
    (lambda v, a, tb, age: _braking(v, a, tb, age, stops=False),
     "Your predecessor never stops: a tau**2 / 2 for all times means it brakes on into reversing. It "
     "stands after v / a seconds of braking and stays; from then on the guess gains v per second: "
     "v tau - v**2 / (2 a)."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, delay=False),
     "The predecessor brakes only brake_after seconds after its last message; until then the guess "
     "is right. Count the braking time from there: tau = age - brake_after."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, stop_distance=lambda v, a: v * v / a),
     "The braking distance from v at a constant deceleration a is v**2 / (2 a), not v**2 / a (the "
     "average speed while braking is v / 2)."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, instant=True),
     "You stopped the predecessor at once, v * tau. It brakes at a: it still drives v**2 / (2 a) "
     "before it stands."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, what="travelled"),
     "That is how far the predecessor drove since its last message. The question is how far the "
     "guess, v * age, is ahead of it: the difference."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, what="behind"),
     "The sign: the guess runs ahead of the braking predecessor, so the distance is positive "
     "(guess minus truth, or its absolute value)."),
    (lambda v, a, tb, age: _braking(v, a, tb, age, clamp=False),
     "Before the predecessor brakes (age < brake_after) the guess is exact: tau = max(0, age - "
     "brake_after). Yours squares a negative tau."),
]


def _braking_hint(got, expected, args) -> str:
    known = diagnose_by_variants(_BRAKING_MISTAKES, rtol=1e-9, atol=1e-12)(got, expected, args)
    if known:
        return known
    v, a, tb, age = args
    tau = max(0.0, age - tb)
    guess = v * age
    return (f"For this case: the guess is v * age = {guess:.6g} m ahead of the last message; the "
            f"predecessor braked for tau = {tau:.6g} s (it needs v / a = {v / a:.6g} s to stand) and "
            f"drove {guess - expected:.6g} m in all; the distance is the difference.")


def check_braking_error(fn) -> Feedback:
    """Check ``fn(speed, deceleration, brake_after, age)``: the lead of the last-velocity guess, m.

    Parameters
    ----------
    fn : callable
        The learner's function.

    Returns
    -------
    Feedback
        Compared with :func:`braking_error` on :data:`BRAKING_CASES` (stopped,
        braking, not yet braking). A mismatch names the known mistake (a
        predecessor that never stops, the braking counted from the last message,
        ``v**2 / a``, a stop at once, the distance driven instead of the gap, the
        sign, a negative braking time squared), or else prints the case's numbers.

    Examples
    --------
    >>> check_braking_error(braking_error).status
    'correct'
    >>> print(check_braking_error(lambda v, a, tb, age: 0.5 * a * (age - tb) ** 2))   # doctest: +ELLIPSIS
    [incorrect] last velocity behind a braking predecessor: for (1, 0.5, 3, 12) expected 8, got 20.25.
    Your predecessor never stops...
    """
    return check_function(
        fn,
        braking_error,
        BRAKING_CASES,
        name="last velocity behind a braking predecessor",
        rtol=1e-9,
        atol=1e-12,
        diagnose=_braking_hint,
        what=f"on all {len(BRAKING_CASES)} cases: before the braking, while it brakes and once it stands.",
    )
