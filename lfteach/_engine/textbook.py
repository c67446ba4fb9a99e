"""The textbook functions the phases of :mod:`lfteach.sim` call, by the names a backend gives them.

A phase reads a sensor, runs a monitor or a controller through its backend
(``ops.read_gps(...)``, ``ops.pid...``), so that one description of the step
runs on either kind of values:

- :class:`Textbook` hands over the textbook functions themselves. They
  broadcast over leading axes, so the Monte Carlo batch
  (:class:`lfteach._engine.batch.Batch`, one row per run) uses them as they
  are, and the readable reference run (:class:`lfteach.sim.Reference`) uses them
  on one robot.
- :class:`lfteach._engine.single.Single` hands over their twins on Python
  floats (:mod:`lfteach._engine.robot`, :mod:`~lfteach._engine.monitors`,
  :mod:`~lfteach._engine.control`, :mod:`~lfteach._engine.pursuit`), each held
  equal to its textbook namesake by the tests.
"""

from __future__ import annotations

from lfteach import angles, kinematics, lowpass, outages, pid, pure_pursuit, sensors


class Textbook:
    """The sensors, monitors, filters and controllers of a step, as the textbook writes them."""

    wrap_angle = staticmethod(angles.wrap_angle)
    read_encoders = staticmethod(sensors.read_encoders)
    encoder_reading_valid = staticmethod(sensors.encoder_reading_valid)
    read_gps = staticmethod(sensors.read_gps)
    gps_fix_valid = staticmethod(sensors.gps_fix_valid)
    gps_fix_to_fuse = staticmethod(sensors.gps_fix_to_fuse)
    read_camera = staticmethod(sensors.read_camera)
    camera_reading_valid = staticmethod(sensors.camera_reading_valid)
    hold_step = staticmethod(outages.hold_step)
    gps_monitor_step = staticmethod(outages.gps_monitor_step)
    link_monitor_step = staticmethod(outages.link_monitor_step)
    lowpass_pose_step = staticmethod(lowpass.lowpass_pose_step)
    pure_pursuit_step = staticmethod(pure_pursuit.pure_pursuit_step)
    distance_keeping_step = staticmethod(pid.distance_keeping_step)
    safe_speed = staticmethod(pid.safe_speed)
    saturate_wheel_speeds = staticmethod(pure_pursuit.saturate_wheel_speeds)
    body_to_wheel = staticmethod(kinematics.body_to_wheel)
