"""The monitors of :mod:`lfteach.outages` for one robot, on Python floats.

:func:`lfteach.outages.gps_monitor_step`, :func:`~lfteach.outages.link_monitor_step`
and :func:`~lfteach.outages.hold_step` are written once with numpy, for one
robot or a batch of rows. For one robot a step is a handful of comparisons,
and numpy's fixed cost per call (a microsecond or so, some twenty calls a
step) is most of the time a single run spends in them. Here they are again as
plain branches on floats and bools:

* :func:`gps_monitor_step`: §VII, an outage becomes persistent when the time
  since the last valid fix reaches the timeout, and ends at the next valid fix;
* :func:`link_monitor_step`: §VIII, a follower silent for the timeout dead
  reckons until the next accepted message;
* :func:`hold_step`: §VII.3, an invalid reading is bridged with the last valid
  one, and becomes a fault after ``hold_time``.

Each has the textbook's name, signature and return types (the NamedTuples of
:mod:`lfteach.outages`, ``None`` where nothing happened), logs the same
messages on the same logger, and skips the input checks: the system passes a
state it made and finite times in order. ``tests/test_engine_monitors.py``
holds every function equal to its textbook namesake, log messages included.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from lfteach.outages import (
    CLOCK_TOLERANCE,
    LOG_MESSAGES,
    PAPER_LINK_TIMEOUT,
    GpsMonitorState,
    GpsStatus,
    HoldOutput,
    HoldState,
    LinkMonitorState,
    LinkStatus,
)

__all__ = ["gps_monitor_step", "hold_step", "link_monitor_step"]

_log = logging.getLogger("lfteach.outages")  # the textbook's logger: the same messages, where a user looks


def gps_monitor_step(
    state: GpsMonitorState,
    t: float,
    fix_valid: bool,
    timeout: float,
    robot: str = "leader",
    *,
    log: bool = True,
) -> tuple[GpsMonitorState, GpsStatus]:
    """:func:`lfteach.outages.gps_monitor_step` for one monitor: a bool flag, a float state."""
    if fix_valid:
        event = None
        if state.persistent:
            event = "gps_restored"
            if log:
                _log.info(
                    LOG_MESSAGES["gps_restored"],
                    robot,
                    t,
                    t - state.t_last_valid,
                )
        return GpsMonitorState(t, False, t), GpsStatus("ok", event, 0.0)
    since = t - state.t_last_valid
    if state.persistent:
        return GpsMonitorState(state.t_last_valid, True, t), GpsStatus("persistent", None, since)
    if since >= timeout - CLOCK_TOLERANCE:
        if log:
            _log.warning(
                LOG_MESSAGES["gps_outage_persistent"],
                robot,
                t,
                since,
                timeout,
            )
        return (
            GpsMonitorState(state.t_last_valid, True, t),
            GpsStatus("persistent", "gps_outage_persistent", since),
        )
    return GpsMonitorState(state.t_last_valid, False, t), GpsStatus("outage", None, since)


def _rejection(stamp: float | None, t: float, last_stamp: float) -> str | None:
    """Why a message stamped ``stamp`` cannot be used at ``t``; None when it can."""
    if stamp is None:
        return "no_message"
    if not math.isfinite(stamp):
        return "not_finite"
    if stamp > t + CLOCK_TOLERANCE:
        return "from_future"
    if stamp <= last_stamp + CLOCK_TOLERANCE:
        return "duplicate" if stamp >= last_stamp - CLOCK_TOLERANCE else "out_of_order"
    return None


def link_monitor_step(
    state: LinkMonitorState,
    t: float,
    message_stamp: float | None,
    timeout: float = PAPER_LINK_TIMEOUT,
    robot: str = "follower_1",
    *,
    log: bool = True,
) -> tuple[LinkMonitorState, LinkStatus]:
    """:func:`lfteach.outages.link_monitor_step` for one monitor: a float stamp or None, a float state."""
    reason = _rejection(message_stamp, t, state.last_message_stamp)
    if reason is None:
        stamp = float(message_stamp)
        event = None
        if state.dead_reckoning:
            event = "comm_restored"
            if log:
                _log.info(LOG_MESSAGES["comm_restored"], robot, t, stamp)
        return LinkMonitorState(t, stamp, False, t), LinkStatus(
            "ok", True, event, None, 0.0, max(0.0, t - stamp)
        )

    if log and reason != "no_message":
        _log.debug(LOG_MESSAGES["message_ignored"], robot, float(message_stamp), t, reason)
    since = t - state.t_last_message
    age = t - state.last_message_stamp
    keep = (state.t_last_message, state.last_message_stamp)
    if state.dead_reckoning:
        return (
            LinkMonitorState(*keep, True, t),
            LinkStatus("dead_reckoning", False, None, reason, since, age),
        )
    if since >= timeout - CLOCK_TOLERANCE:
        if log:
            _log.warning(
                LOG_MESSAGES["comm_lost"],
                robot,
                t,
                since,
                timeout,
            )
        return (
            LinkMonitorState(*keep, True, t),
            LinkStatus("dead_reckoning", False, "comm_lost", reason, since, age),
        )
    return LinkMonitorState(*keep, False, t), LinkStatus("ok", False, None, reason, since, age)


def hold_step(
    state: HoldState, value, valid: bool, dt: float, hold_time: float
) -> tuple[HoldState, HoldOutput]:
    """:func:`lfteach.outages.hold_step` for one reading under one bool flag.

    ``value`` is a float (with a float ``state.last_valid``) or a 1-D float
    array (with a float ``state.last_valid`` or an array of its shape);
    ``state.time_invalid`` is a float. A valid value must be finite.
    """
    if isinstance(value, np.ndarray):
        if valid:
            out = value.astype(float)  # a copy: the state does not share the caller's array
            return HoldState(out, 0.0), HoldOutput(out.copy(), False, False)
        last = state.last_valid
        out = np.full(value.shape, last) if isinstance(last, float) else np.array(last, dtype=float)
        time_invalid = state.time_invalid + dt
        return (
            HoldState(out, time_invalid),
            HoldOutput(out.copy(), True, time_invalid >= hold_time - CLOCK_TOLERANCE),
        )
    if valid:
        out = float(value)
        return HoldState(out, 0.0), HoldOutput(out, False, False)
    time_invalid = state.time_invalid + dt
    return (
        HoldState(state.last_valid, time_invalid),
        HoldOutput(state.last_valid, True, time_invalid >= hold_time - CLOCK_TOLERANCE),
    )
