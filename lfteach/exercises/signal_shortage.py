"""Checks for the exercises of notebook 11 (follower signal shortage).

* :func:`check_accept_message`: the stale-message rule of the link monitor
  (ignore duplicates, out-of-order and impossible stamps);
* :func:`check_effective_noise`: fold the predecessor's covariance into the
  camera noise, ``R_eff = R_cam + J_l P_l J_l^T`` (erratum 6);
* :func:`check_extrapolation_error`: a value, how far the "last known valid
  velocity" puts a turning leader after a while;
* :func:`check_braking_error`: how far ahead of a predecessor that brakes to a
  stop its last-velocity guess runs (a transfer of exercise 3 to braking).

The safety layer's braking rule, once exercise 4 here, is notebook 11b's
(:mod:`lfteach.exercises.safety`).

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

from lfteach import outages, sensors
from lfteach.exercises import (
    Feedback,
    attempted,
    check_function,
    check_value,
    correct,
    diagnose_by_variants,
    incorrect,
    not_attempted,
)
from lfteach.lessons.outages import quiet_logs
from lfteach.progress import exercise

__all__ = [
    "BRAKING_CASES",
    "EXTRAPOLATION_SETTING",
    "accept_message",
    "braking_error",
    "check_accept_message",
    "check_braking_error",
    "check_effective_noise",
    "check_extrapolation_error",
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


@exercise("11", 1)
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


@exercise("11", 2)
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


@exercise("11", 3)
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


# ------------------------------------------- exercise 4: a predecessor that brakes

#: Exercise 4: ``(speed, deceleration, brake_after, age)`` cases (m/s, m/s^2, s, s): stopped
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


@exercise("11", 4)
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
