"""Reliability cases that need several modules together (see the project's reliability notes).

Single-module cases live with their module's tests: 1 (test_jacobians), 2, 5, 9, 10,
18-20 (test_ekf), 3 (test_angles), 6 and 14-15 monitors (test_outages), 16
(test_kinematics), 23 (test_pure_pursuit), 24 (test_pid), 25 (test_sensors,
test_readme). Here: 4, 6-8 and 11-15 with several modules or the whole simulation;
the fuzz tests (test_fuzz_*.py) check 6, 10-12, 15-17 and 25 over generated inputs.
"""

import numpy as np
import pytest

from lfteach import ekf, load_scenario, outages, sensors, simulate
from lfteach import sim as sim_module
from lfteach._engine.single import PoseEKF
from lfteach.kinematics import DifferentialDrive, body_to_wheel, unicycle_jacobian_x, unicycle_step

ROBOT = DifferentialDrive(wheel_radius=0.05, wheel_base=0.30, max_wheel_speed=30.0)
DT = 0.1


def _leader_runs(rng, n_runs, t_end, outage, enc_std=0.05, gps_std=0.5, q0=1e-4):
    """n_runs leaders on a 10 m circle at 1 m/s, each with its own EKF (encoders as input).

    Returns the time axis, position errors (T, n_runs), and log det P (T, n_runs).
    """
    n = round(t_end / DT)
    u_true = np.array([1.0, 0.1])
    w_true = np.array(body_to_wheel(*u_true, ROBOT.wheel_radius, ROBOT.wheel_base))
    truth = np.broadcast_to([25.0, 15.0, 0.0], (n_runs, 3)).copy()
    x, P = truth.copy(), np.broadcast_to(np.diag([0.25, 0.25, 0.01]), (n_runs, 3, 3)).copy()
    Q0 = np.diag([q0, q0, q0 / 10])
    R = sensors.noise_covariance(gps_std, gps_std)
    ts, errs, logdets = [], [], []
    for k in range(1, n + 1):
        t = k * DT
        truth = unicycle_step(truth, u_true, DT)
        z_enc = sensors.read_encoders(np.broadcast_to(w_true, (n_runs, 2)), rng, noise_std=enc_std,
                                      max_wheel_speed=ROBOT.max_wheel_speed)
        u = sensors.encoder_to_body(z_enc, ROBOT.wheel_radius, ROBOT.wheel_base)
        Q = sensors.encoder_process_noise(x, DT, ROBOT.wheel_radius, ROBOT.wheel_base, enc_std) + Q0
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, DT))
        z = sensors.read_gps(truth, rng, noise_std=gps_std, available=not outage(t))
        res = ekf.update(x, P, z, sensors.gps_model, sensors.gps_jacobian, R)
        if outage(t):
            assert not res.accepted.any()
        x, P = res.x, res.P
        ts.append(t)
        errs.append(np.linalg.norm(x[:, :2] - truth[:, :2], axis=-1))
        logdets.append(np.linalg.slogdet(P)[1])
        assert np.isfinite(x).all() and np.isfinite(P).all()
    return np.array(ts), np.array(errs), np.array(logdets)


def test_case4_gps_lost_for_30_s_then_recovers(rng):
    """Predict only during the outage: P grows, the error grows, and comes back after."""
    t0, t1 = 30.0, 60.0

    def outage(t):
        return t0 <= t < t1 - 1e-9

    ts, errs, logdets = _leader_runs(rng, 40, 80.0, outage)
    rms = np.sqrt((errs**2).mean(axis=1))
    inside = (ts >= t0) & (ts < t1 - 1e-9)
    assert (np.diff(logdets[inside], axis=0) >= -1e-9).all()       # log det P never falls
    pre = rms[(ts >= 20) & (ts < t0)].mean()
    end = rms[inside][-1]
    assert end > 3 * pre                                            # the drift shows
    after = (ts >= t1) & (ts < t1 + 5.0)
    back = ts[after][rms[after] < 2 * pre]
    assert back.size and back[0] - t1 < 5.0                          # back under 2x within 5 s
    print(f"\ncase 4: RMS {pre:.2f} m before, {end:.2f} m at the end of the outage, "
          f"under 2x after {back[0] - t1:.1f} s")


def test_case11_invalid_encoders_are_bridged_then_flagged():
    """NaN, inf and over-speed readings are rejected; the last valid one is held, then a fault."""
    hold_time, wmax = 0.5, ROBOT.max_wheel_speed
    readings = [np.array([10.0, 12.0])] * 5 + [np.array([np.nan, 12.0]), np.array([np.inf, 0.0]),
                                               np.array([10.0, 45.0])] * 3 + [np.array([11.0, 11.0])] * 3
    state = outages.hold_init(np.zeros(2))
    x, P = np.array([5.0, 5.0, 0.0]), np.eye(3) * 0.01
    faults, rejected = [], 0
    for z in readings:
        valid = sensors.encoder_reading_valid(z, wmax)
        rejected += not valid
        state, out = outages.hold_step(state, z, valid, DT, hold_time)
        assert np.isfinite(out.value).all() and (np.abs(out.value) <= wmax).all()
        u = sensors.encoder_to_body(out.value, ROBOT.wheel_radius, ROBOT.wheel_base)
        Q = sensors.encoder_process_noise(x, DT, ROBOT.wheel_radius, ROBOT.wheel_base, 0.05)
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, DT))
        faults.append(out.fault)
    assert rejected == 9
    bad = np.array(faults[5:14])
    assert not bad[:4].any() and bad[6:].all()          # fault after about hold_time / dt steps
    assert not any(faults[14:])                          # a valid reading clears it
    assert np.isfinite(x).all() and np.isfinite(P).all()


def test_case12_invalid_camera_readings_are_skipped_and_counted(rng):
    x = np.array([10.0, 10.0, 0.0])
    P = np.diag([0.1, 0.1, 0.01])
    lead = np.array([13.0, 11.0])
    R = sensors.noise_covariance(0.05, np.radians(1.0))
    readings = [sensors.camera_model(x, lead), np.array([0.05, 0.3]), np.array([np.nan, 0.1]),
                np.array([3.0, np.inf]), np.array([3.2, 2.5]), sensors.camera_model(x, lead)]
    skipped = 0
    for z in readings:
        if not sensors.camera_reading_valid(z, min_range=0.2, field_of_view=np.radians(120)):
            skipped += 1
            continue
        res = ekf.update(x, P, z, sensors.camera_model, sensors.camera_jacobian, R, args=(lead,),
                         residual=sensors.camera_residual)
        assert res.accepted
        x, P = res.x, res.P
    assert skipped == 4
    # even without the check, a fully non-finite reading never reaches the state
    res = ekf.update(x, P, [np.nan, np.inf], sensors.camera_model, sensors.camera_jacobian, R,
                     args=(lead,), residual=sensors.camera_residual)
    assert not res.accepted and np.array_equal(res.x, x)


def test_case13_predecessor_behind_stays_bounded(rng):
    """Bearing near +/-pi: residual wrapped, bounded, no NaN."""
    x = np.array([0.0, 0.0, 0.0])
    P = np.diag([0.1, 0.1, 0.05])
    lead = np.array([-3.0, 0.001])
    R = sensors.noise_covariance(0.05, np.radians(1.0))
    for _ in range(200):
        z = sensors.read_camera(x, lead, rng, range_std=0.05, bearing_std=np.radians(1.0))
        res = ekf.update(x, P, z, sensors.camera_model, sensors.camera_jacobian, R, args=(lead,),
                         residual=sensors.camera_residual)
        assert abs(res.y[1]) < 0.2
        assert np.isfinite(res.x).all()


@pytest.mark.parametrize(
    "build,field",
    [
        (lambda: DifferentialDrive(wheel_radius=-0.05), "wheel_radius"),
        (lambda: DifferentialDrive(wheel_base=np.nan), "wheel_base"),
        (lambda: DifferentialDrive(max_wheel_speed=0), "max_wheel_speed"),
        (lambda: outages.BurstyOutage(1.5, 5.0, 0.1), "start_probability"),
        (lambda: outages.BurstyOutage(0.01, 0.0, 0.1), "mean_duration"),
        (lambda: outages.gps_monitor_step(outages.gps_monitor_init(), 1.0, True, timeout=0.0), "timeout"),
        (lambda: outages.link_monitor_step(outages.link_monitor_init(), 1.0, None, timeout=-5.0), "timeout"),
    ],
)
def test_case17_config_validation_names_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


# ----------------------------------------------------------------- cases 14-15 in the whole simulation
def _deliver(monkeypatch, robot_index, plan):
    """Wrap the simulation so that follower ``robot_index`` receives ``plan(k, history)`` at step k.

    ``history`` holds its predecessor's broadcasts of the steps before; ``plan`` returns a Message,
    None (nothing arrives) or ``"honest"``. Only the test changes what arrives; the library is untouched.
    """
    real = sim_module.estimate
    history = []

    def estimate(run, r, k, t, prev):
        if r.index != robot_index:
            return real(run, r, k, t, prev)
        honest = prev.message
        chosen = plan(k, history)
        prev.message = honest if chosen == "honest" else chosen
        try:
            real(run, r, k, t, prev)
        finally:
            prev.message = honest
            history.append(honest)

    monkeypatch.setattr(sim_module, "estimate", estimate)


QUIET = load_scenario().with_values({
    "simulation": {"duration": 12.0}, "faults": [],
    "sensors": {"gps_outage_probability": 0.0, "comm_drop_probability": 0.0},
})


def test_case14_a_late_message_is_used_for_steering_but_never_fused_as_exact(monkeypatch):
    """Found by fuzzing the message stream: a message that arrives late but is newer than the last one
    was fused by the camera update as if the predecessor were still where it was."""
    def plan(k, history):
        if 50 <= k < 55:
            return None                       # five steps of silence ...
        if k == 55:
            return history[-3]                # ... then the broadcast of step 52 arrives, 0.3 s late
        return "honest"

    _deliver(monkeypatch, 1, plan)
    res = simulate(QUIET, seed=0)
    assert np.isfinite(res.camera_nis[45:50, 1]).all()          # fresh messages: fused
    assert np.isnan(res.camera_nis[50:56, 1]).all()             # silence, then the late one: not fused
    assert np.isfinite(res.camera_nis[56:60, 1]).all()          # fresh again
    assert not res.events_of("comm_lost")                        # 0.6 s of silence is no link loss


def test_case15_stale_duplicate_and_future_messages_are_ignored(monkeypatch):
    """Older than the last accepted, the same again, from the future or NaN-stamped: ignored (no camera
    update, the link timer not reset), and the follower keeps steering by the newest one."""
    import dataclasses

    kinds = {}

    def plan(k, history):
        if 40 <= k < 100 and history:
            kind = ("duplicate", "old", "future", "nan")[k % 4]
            kinds[k] = kind
            last = history[38]                     # history[i] is step i + 1: the last one accepted, step 39
            return {"duplicate": last, "old": history[10],
                    "future": dataclasses.replace(last, t=k * 0.1 + 3.0),
                    "nan": dataclasses.replace(last, t=float("nan"))}[kind]
        return "honest"

    _deliver(monkeypatch, 1, plan)
    res = simulate(QUIET, seed=1)
    assert np.isnan(res.camera_nis[40:100, 1]).all()
    lost = res.events_of("comm_lost", "follower_1")
    restored = res.events_of("comm_restored", "follower_1")
    # none of them reset the timer: lost 5 s after the last good message (t = 3.9 s), back at step 100
    assert len(lost) == 1 and abs(lost[0].t - (3.9 + QUIET.sensors.comm_timeout)) <= 0.1 + 1e-9
    assert len(restored) == 1 and abs(restored[0].t - 10.0) < 1e-9
    assert np.isfinite(res.estimate).all() and set(kinds.values()) == {"duplicate", "old", "future", "nan"}


def _kidnap(monkeypatch, robot_index, k_jump, offset):
    """Move one robot's estimate by ``offset`` (m) at step ``k_jump``, its P unchanged: a filter sure
    of a wrong position (what a long encoder fault with a link loss leaves behind)."""
    real = sim_module.estimate

    def estimate(run, r, k, t, prev):
        if r.index == robot_index and k == k_jump:
            x, y, th = r.est.x
            r.est.x = (x + offset[0], y + offset[1], th)
        return real(run, r, k, t, prev)

    monkeypatch.setattr(sim_module, "estimate", estimate)


def test_case8_a_camera_gate_lock_out_is_ended_by_re_seeding_from_the_camera(monkeypatch):
    """Found by fuzzing the streams: a follower 4 m off with a small P had every camera reading gated
    to the end of the run (no GPS to re-seed from). Now the camera re-seeds it after
    reseed_after_rejections gated readings, and the error is back to normal within a few seconds."""
    sc = QUIET.with_values({"simulation": {"duration": 20.0}})
    clean = simulate(sc, seed=2)
    _kidnap(monkeypatch, 1, 50, (3.0, -2.5))
    res = simulate(sc, seed=2)
    n = sc.estimator.reseed_after_rejections
    gated = [e for e in res.events_of("measurement_rejected", "follower_1") if "camera: gated" in e.detail]
    reseeds = res.events_of("camera_reseeded", "follower_1")
    assert len(gated) >= n and reseeds and reseeds[0].t == pytest.approx(gated[n - 1].t)
    err, normal = res.position_error()[:, 1], clean.position_error()[30:, 1]
    assert err[51] > 3.5                                               # kidnapped
    back = np.flatnonzero(err[51:] < 2 * np.sqrt(np.mean(normal**2)) + 0.1)
    assert back.size and back[0] * 0.1 < 5.0                            # back within 5 s
    assert np.all(err[120:] < 0.5)                                      # and stays
    print(f"\ncamera lock-out: {len(gated)} readings gated, {len(reseeds)} re-seed(s), "
          f"back under 2x normal + 0.1 m after {back[0] * 0.1:.1f} s")


# ----------------------------------------------------------------- cases 6-8: GPS outages in the simulation
def _leader_outage(**sensors):
    return load_scenario().with_values({
        "simulation": {"duration": 60.0}, "followers": {"count": 0},
        "sensors": {"gps_outage_probability": 0.0, **sensors},
        "faults": [{"kind": "gps_outage", "robot": "leader", "start": 20.0, "end": 50.0}],
    })


def test_case6_persistent_outage_logged_once_predicting_throughout(caplog):
    """Persistent at the last fix + timeout (on the step grid), one warning, P grows while only the
    encoders drive the estimate, cleared with one info message on the first accepted fix."""
    import logging

    sc = _leader_outage()
    caplog.set_level(logging.INFO, logger="lfteach")
    res = simulate(sc, seed=4)
    (pers,) = res.events_of("gps_outage_persistent")
    (back,) = res.events_of("gps_restored")
    timeout = sc.sensors.gps_outage_timeout
    assert 19.9 + timeout - 1e-9 <= pers.t < 19.9 + timeout + res.dt         # last fix at 19.9 s
    assert back.t == pytest.approx(50.0) and np.isfinite(res.gps_nis[500, 0])  # the first fix, fused
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    infos = [r for r in caplog.records if r.levelno == logging.INFO and "restored" in r.getMessage()]
    assert len(warnings) == 1 and "persistent" in warnings[0].getMessage() and len(infos) == 1
    inside = (res.t >= 20.0 - 1e-9) & (res.t < 50.0 - 1e-9)
    logdet = np.linalg.slogdet(res.covariance[inside, 0, :2, :2])[1]
    assert np.all(np.diff(logdet) >= -1e-9) and logdet[-1] > logdet[0] + 2.0


def test_case7_the_first_fix_after_a_30_s_outage_passes_a_99_percent_gate():
    """With the project's own (correct) Q, the first fix after the outage has d^2 < 9.21 in all but
    a few runs (a 99% gate rejects 1% of good fixes: count them, do not assert none)."""
    sc = _leader_outage()
    first = np.array([simulate(sc, seed=s).gps_nis[500, 0] for s in range(60)])
    gate = ekf.chi2_gate_threshold(0.99, 2)
    print(f"\ncase 7: first-fix d^2 over 60 runs: mean {first.mean():.2f}, max {first.max():.2f}, "
          f"{(first > gate).sum()} above {gate:.2f}")
    assert np.isfinite(first).all()
    assert (first > gate).sum() <= 2            # measured 0 of 60
    assert first.mean() < 2.8                   # chi-square(2) has mean 2; measured 1.48 (Q conservative)


def test_case8_a_gps_gate_lock_out_is_ended_by_re_seeding(monkeypatch):
    """A filter whose Q is 100x too small drifts unseen through the outage; every fix after it is
    gated. Without re-seeding many runs stay locked out; re-seeding after 5 rejections converges."""
    real = PoseEKF.__init__

    def overconfident(self, x0, P0, Q0, r, b, encoder_var, **kw):
        real(self, x0, P0, np.asarray(Q0) * 0.01, r, b, encoder_var * 0.01, **kw)

    monkeypatch.setattr(PoseEKF, "__init__", overconfident)
    sc = _leader_outage(encoder_noise_std=0.5)
    summary = {}
    for n in (5, 10**9):
        runs = [simulate(sc.with_values({"estimator": {"reseed_after_rejections": n}}), seed=s)
                for s in range(40)]
        final = np.array([r.position_error()[-10:, 0].mean() for r in runs])
        locked = sum(len([e for e in r.events_of("measurement_rejected") if e.t > 50]) > 50 for r in runs)
        summary[n] = (float(np.sqrt(np.mean(final**2))), locked)
        if n == 5:
            for r in runs:
                for e in r.events_of("gps_reseeded"):
                    k = round(e.t / r.dt)
                    gated = [g for g in r.events_of("measurement_rejected") if k - 5 < round(g.t / r.dt) <= k]
                    assert len(gated) == 5                                  # after 5 gated fixes in a row
                    assert r.covariance[k, 0, 0, 0] < 1.2 * 0.5**2 + 0.01  # P reset to the GPS variance
    print(f"\ncase 8: final RMS with re-seeding {summary[5][0]:.2f} m ({summary[5][1]}/40 locked out), "
          f"without {summary[10**9][0]:.2f} m ({summary[10**9][1]}/40 locked out)")
    assert summary[10**9][1] >= 8 and summary[10**9][0] > 2.0       # measured 15/40, 4.64 m
    assert summary[5][1] == 0 and summary[5][0] < 1.0               # measured 0/40, 0.47 m


# ----------------------------------------------------------------- case 13 on the simulation's kernels
def test_case13_predecessor_behind_on_the_kernels(rng):
    """The plain-float camera update with the predecessor behind (bearing near +/-pi) equals the
    generic one, stays bounded and finite, and keeps the heading wrapped."""
    from lfteach._engine import floats as kernels

    x, P = (0.0, 0.0, 0.0), kernels.cov_tuple(np.diag([0.1, 0.1, 0.05]))
    lead = (-3.0, 0.001)
    R = (0.05**2, np.radians(1.0) ** 2)
    for _ in range(200):
        z = sensors.read_camera(np.array(x), np.array(lead), rng, range_std=0.05, bearing_std=np.radians(1.0))
        u = kernels.camera_update(x, P, tuple(z.tolist()), lead, R)
        g = ekf.update(np.array(x), np.array(P).reshape(3, 3), z, sensors.camera_model,
                       sensors.camera_jacobian, np.diag(R), args=(np.array(lead),),
                       residual=sensors.camera_residual)
        assert u.accepted and abs(g.y[1]) < 0.2
        assert np.allclose(u.x, g.x, atol=1e-12) and np.allclose(u.P, g.P.ravel(), atol=1e-12)
        x, P = u.x, u.P
        assert all(map(np.isfinite, (*x, *P))) and -np.pi <= x[2] < np.pi
