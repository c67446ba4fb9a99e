"""Measurement streams from hell: NaN, +-inf, 1e300, outlier bursts, duplicate, out-of-order, stale and
future messages, jittered and zero time steps.

Two levels. The estimators' kernels (``lfteach._engine.floats``, ``lfteach.ekf``) are fed
bad numbers directly. The whole simulation is fed bad streams by the test
alone: the sensor readers and the broadcast a follower receives are wrapped
(``pytest.MonkeyPatch``) for a window of steps, nothing in the library is
switched. Properties: the state stays finite, every rejected measurement is
counted, nothing stale or rejected is fused, and after the stream turns normal
the error is back under twice its normal level within a bounded time.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from strategies import check_run, examples

from lfteach import ekf, load_scenario, sensors
from lfteach import sim as sim_module
from lfteach._engine import floats as kernels
from lfteach._engine.single import Single
from lfteach.sim import ENCODER_HOLD_TIME, simulate

BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e200, -1e200]


# ------------------------------------------------------------------ the kernels on their own
@st.composite
def covariances(draw):
    """3x3 symmetric positive definite, scales from 1e-6 to 1e4, any correlation."""
    a = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9))).reshape(3, 3)
    scale = 10.0 ** draw(st.floats(-6.0, 4.0))
    P = scale * (a @ a.T + 1e-3 * np.eye(3))
    return kernels.cov_tuple((P + P.T) / 2)


POSES = st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-math.pi, math.pi - 1e-9))
READING = st.one_of(st.sampled_from(BAD_NUMBERS), st.floats(-1e6, 1e6))
GATES = st.sampled_from([math.inf, 9.21, 18.42])


def _assert_healthy(x, P):
    assert all(map(math.isfinite, x)) and all(map(math.isfinite, P))
    Pm = np.array(P).reshape(3, 3)
    assert np.allclose(Pm, Pm.T, rtol=1e-12, atol=0)
    np.linalg.cholesky(Pm)
    assert -math.pi <= x[2] < math.pi


@examples(300)
@given(POSES, covariances(), st.tuples(READING, READING), GATES)
def test_a_gps_fix_from_hell_never_breaks_the_state(x, P, z, gate):
    u = kernels.gps_update(x, P, z, (0.25, 0.0, 0.25), gate=gate, gate1=gate)
    _assert_healthy(u.x, u.P)
    if not u.accepted:
        assert u.x == x and u.P == P                          # rejected: the prior, untouched
    finite = [math.isfinite(c) for c in z]
    if not any(finite):
        assert not u.accepted and u.dof == 0
    if u.accepted:
        assert math.isfinite(u.nis) and u.nis <= gate and u.dof == sum(finite)
    # the generic EKF agrees on what it fuses
    g = ekf.update(np.array(x), np.array(P).reshape(3, 3), np.array(z), sensors.gps_model,
                   sensors.gps_jacobian, np.eye(2) * 0.25)
    assert np.all(np.isfinite(g.x)) and (bool(g.accepted) or not u.accepted or gate < math.inf)


@examples(300)
@given(POSES, covariances(), st.tuples(READING, READING),
       st.tuples(st.floats(-100, 100), st.floats(-100, 100)), GATES)
def test_a_camera_reading_from_hell_never_breaks_the_state(x, P, z, leader, gate):
    u = kernels.camera_update(x, P, z, leader, (0.05**2, math.radians(1.0) ** 2), gate=gate)
    _assert_healthy(u.x, u.P)
    if not u.accepted:
        assert u.x == x and u.P == P
    else:
        assert math.isfinite(u.nis) and u.nis <= gate


def test_an_overflowing_reading_is_rejected_even_without_a_gate():
    """Found by fuzzing the kernels: with no gate, a 1e300 fix was fused (x ~ 3e299 m, NIS inf)."""
    x, P = (1.0, 2.0, 0.3), kernels.cov_tuple(np.diag([0.1, 0.1, 0.01]))
    for z in [(1e300, 1e300), (1e300, math.nan), (-1e300, 5.0)]:
        u = kernels.gps_update(x, P, z, (0.25, 0.0, 0.25))
        assert not u.accepted and u.x == x and u.nis == math.inf
    u = kernels.camera_update(x, P, (1e300, 0.1), (4.0, 2.0), (0.0025, 3e-4))
    assert not u.accepted and u.x == x
    g = ekf.update(np.array(x), np.diag([0.1, 0.1, 0.01]), np.array([1e300, 1e300]), sensors.gps_model,
                   sensors.gps_jacobian, np.eye(2) * 0.25)
    assert not g.accepted and np.array_equal(g.x, x)


JITTERED = st.lists(st.one_of(st.floats(1e-9, 2.0), st.just(1e-12), st.just(5.0)), min_size=1, max_size=50)


@examples(200)
@given(POSES, covariances(), JITTERED, st.floats(-30, 30), st.floats(-30, 30))
def test_jittered_time_steps_keep_P_healthy_and_growing(x, P, dts, wl, wr):
    """Predict only, any positive step: P stays SPD and log det P never falls (det F = 1, Q >= 0)."""
    Q0 = kernels.cov_tuple(np.diag([1e-4, 1e-4, 1e-5]))
    logdet = np.linalg.slogdet(np.array(P).reshape(3, 3))[1]
    for dt in dts:
        x, P = kernels.encoder_predict(x, P, wl, wr, dt, 0.05, 0.3, 0.05**2, Q0)
        _assert_healthy(x, P)
        new = np.linalg.slogdet(np.array(P).reshape(3, 3))[1]
        assert new >= logdet - 1e-9 * max(1.0, abs(logdet))
        logdet = new


@pytest.mark.parametrize("dt", [0.0, -0.1, -1e-12, math.nan, math.inf, -math.inf])
def test_a_zero_negative_or_non_finite_time_step_is_a_clear_error(dt):
    x, P, Q0 = (1.0, 2.0, 0.3), kernels.cov_tuple(np.eye(3) * 0.1), kernels.cov_tuple(np.eye(3) * 1e-4)
    with pytest.raises(ValueError, match=r"^dt must be"):
        kernels.encoder_predict(x, P, 10.0, 10.0, dt, 0.05, 0.3, 0.05**2, Q0)
    with pytest.raises(ValueError, match=r"\bdt\b"):
        kernels.unicycle_predict(x, P, 1.0, 0.1, dt, Q0)


# ------------------------------------------------------------------ the whole simulation, fed from hell
DT = 0.1
HELL_START, HELL_MAX, T_END = 8.0, 5.0, 35.0
# measured: leader at most 4.4 s, followers 11.5 s over 300 examples; the long run found a follower
# at 15.4 s (five camera outliers in a row re-seed it onto the fifth: see the README)
RECOVERY_S = 20.0
FOLLOWER_FLOOR_M = 0.25
SCENARIO = load_scenario().with_values({
    "simulation": {"duration": T_END}, "faults": [],
    "sensors": {"gps_outage_probability": 0.0, "comm_drop_probability": 0.0},
})

GPS_KINDS = ["normal", "nan", "inf", "one_axis", "absurd", "outlier"]
ENC_KINDS = ["normal", "nan", "inf", "overspeed", "absurd"]
CAM_KINDS = ["normal", "nan", "inf", "absurd", "zero", "negative", "outlier"]
LINK_KINDS = ["normal", "none", "duplicate", "out_of_order", "stale", "future", "nan"]


@st.composite
def hell(draw):
    """Which stream goes bad, when, and how, step by step."""
    n = draw(st.integers(1, round(HELL_MAX / DT)))
    streams = {}
    for name, kinds in (("gps", GPS_KINDS), ("encoders", ENC_KINDS), ("camera", CAM_KINDS),
                        ("link", LINK_KINDS)):
        if draw(st.booleans()):
            burst = draw(st.sampled_from(kinds[1:]))      # a burst of one kind, or a mixture
            mixed = st.lists(st.sampled_from(kinds), min_size=n, max_size=n)
            streams[name] = [burst] * n if draw(st.booleans()) else draw(mixed)
    values = draw(st.lists(st.floats(0.0, 1.0), min_size=4 * n, max_size=4 * n))
    return n, streams, values


def _bad_gps(kind, z, truth, u):
    if kind == "nan":
        return np.array([math.nan, math.nan])
    if kind == "inf":
        return np.array([math.inf if u < 0.5 else -math.inf, z[1]])
    if kind == "one_axis":
        return np.array([z[0], math.nan])
    if kind == "absurd":
        return np.array([1e300, -1e300]) if u < 0.5 else np.array([2e6, 10.0])
    if kind == "outlier":          # 50-500 m off in any direction
        r, a = 50.0 + 450.0 * u, 2 * math.pi * (u * 7.3 % 1.0)
        return np.array([truth[0] + r * math.cos(a), truth[1] + r * math.sin(a)])
    return z


def _bad_encoders(kind, z, u, wmax):
    if kind == "nan":
        return np.array([math.nan, z[1]])
    if kind == "inf":
        return np.array([z[0], -math.inf])
    if kind == "overspeed":
        return np.array([wmax * (1.01 + 10 * u), z[1]])
    if kind == "absurd":
        return np.array([1e300, -1e300])
    return z


def _bad_camera(kind, z, u):
    if kind == "nan":
        return np.array([math.nan, z[1]])
    if kind == "inf":
        return np.array([math.inf, z[1]])
    if kind == "absurd":
        return np.array([1e300, 1e300 if u < 0.5 else z[1]])
    if kind == "zero":
        return np.array([0.0, z[1]])
    if kind == "negative":
        return np.array([-z[0], z[1]])
    if kind == "outlier":          # a reflection: range 5-50 m too long, or the bearing 0.5-3 rad off
        return np.array([z[0] + 5 + 45 * u, z[1]]) if u < 0.5 else np.array([z[0], z[1] + 0.5 + 2.5 * u])
    return z


class _Injector:
    """Wraps the simulation's readers and the broadcast a follower receives, for steps [k0, k0 + n)."""

    def __init__(self, sc, n, streams, values):
        self.sc, self.n, self.streams, self.values = sc, n, streams, values
        self.k0 = round(HELL_START / DT)
        self.R = sc.followers.count + 1
        self.calls = {"gps": 0, "encoders": 0, "camera": 0}
        self.sighting = False       # inside sim.sense_robots: the camera reads the other robots
        self.injected = {}          # (stream, k, robot) -> (kind, value)
        self.history = {}           # robot -> broadcasts of its predecessor, in order
        self.last_used = {}         # robot -> stamps of the message it was using, step by step

    def _kind(self, stream, k):
        i = k - self.k0
        kinds = self.streams.get(stream)
        return kinds[i] if kinds is not None and 0 <= i < self.n else "normal"

    def _u(self, k, j):
        return self.values[(4 * (k - self.k0) + j) % len(self.values)]

    def install(self, mp):
        # a single run reads its sensors through its backend (lfteach._engine.single.Single)
        real_gps, real_enc, real_cam = Single.read_gps, Single.read_encoders, Single.read_camera
        real_estimate, real_sense_robots = sim_module.estimate, sim_module.sense_robots

        def sense_robots(run, r, k):
            # the camera's view of the robots other than the predecessor goes to giving way only, never
            # into the filter: its readings pass through, and are not counted as the predecessor's
            self.sighting = True
            try:
                real_sense_robots(run, r, k)
            finally:
                self.sighting = False

        def read_gps(truth, rng, **kw):
            z = real_gps(truth, rng, **kw)
            k = self.calls["gps"] + 1           # only the leader has GPS: one call per step
            self.calls["gps"] += 1
            kind = self._kind("gps", k)
            if kind != "normal" and kw.get("available", True):
                z = _bad_gps(kind, z, truth, self._u(k, 0))
                self.injected[("gps", k, 0)] = (kind, z)
            return z

        def read_encoders(wheels, rng, **kw):
            z = real_enc(wheels, rng, **kw)
            i = self.calls["encoders"]
            self.calls["encoders"] += 1
            k, j = i // self.R + 1, i % self.R
            kind = self._kind("encoders", k)
            if kind != "normal":
                z = _bad_encoders(kind, z, self._u(k, 1), self.sc.robot.max_wheel_speed)
                self.injected[("encoders", k, j)] = (kind, z)
            return z

        def read_camera(truth, lead, rng, **kw):
            z = real_cam(truth, lead, rng, **kw)
            if self.sighting:
                return z
            i = self.calls["camera"]
            self.calls["camera"] += 1
            k, j = i // (self.R - 1) + 1, i % (self.R - 1) + 1
            kind = self._kind("camera", k)
            if kind != "normal" and kw.get("available", True):
                z = _bad_camera(kind, z, self._u(k, 2))
                self.injected[("camera", k, j)] = (kind, z)
            return z

        def estimate(run, r, k, t, prev):
            if prev is None:
                return real_estimate(run, r, k, t, prev)
            past = self.history.setdefault(r.index, [])
            honest = prev.message
            kind = self._kind("link", k)
            delivered = honest
            if kind != "normal" and past:
                last = r.last if r.last is not None else past[-1]
                delivered = {
                    "none": None,
                    "duplicate": last,
                    "out_of_order": past[max(0, len(past) - 2 - int(8 * self._u(k, 3)))],
                    "stale": past[-1] if len(past) < 3 else past[-3],
                    "future": dataclasses.replace(honest, t=t + 1.0 + 5 * self._u(k, 3)),
                    "nan": dataclasses.replace(honest, t=math.nan),
                }[kind]
                self.injected[("link", k, r.index)] = (kind, delivered)
            past.append(honest)
            prev.message = delivered            # None: nothing arrives this step
            try:
                real_estimate(run, r, k, t, prev)
            finally:
                prev.message = honest
            self.last_used.setdefault(r.index, []).append(r.last.t)

        mp.setattr(Single, "read_gps", staticmethod(read_gps))
        mp.setattr(Single, "read_encoders", staticmethod(read_encoders))
        mp.setattr(Single, "read_camera", staticmethod(read_camera))
        mp.setattr(sim_module, "estimate", estimate)
        mp.setattr(sim_module, "sense_robots", sense_robots)


def _rejections_by_step(res) -> dict:
    """``(step, robot index) -> [details]`` of the run's measurement_rejected events."""
    index = {name: j for j, name in enumerate(res.robots)}
    out = {}
    for e in res.events_of("measurement_rejected"):
        out.setdefault((round(e.t / res.dt), index[e.robot]), []).append(e.detail)
    return out


def _windowed_rms(err, width):
    c = np.cumsum(np.concatenate([[0.0], err**2]))
    return np.sqrt((c[width:] - c[:-width]) / width)       # [i] = RMS of err[i : i + width]


@functools.cache
def _clean_run(seed: int):
    return simulate(SCENARIO, seed=seed)


@examples(40)
@given(hell(), st.integers(0, 31))
# found by the long run: GPS and encoders invalid together for 4.8 s through a bend; with the held
# readings' variance only 100x the encoder noise, the leader came out 1.2 m and 1.1 rad off, sure of
# itself to 0.1 m, and its fixes stayed gated for 20 s (sim.ENCODER_FAULT_INFLATION)
@example(spec=(48, {"gps": ["nan"] * 48, "encoders": ["nan"] * 48}, [0.0] * 192), seed=9)
def test_the_simulation_survives_streams_from_hell_and_recovers(spec, seed):
    n, streams, values = spec
    sc = SCENARIO
    clean = _clean_run(seed)
    inj = _Injector(sc, n, streams, values)
    with pytest.MonkeyPatch.context() as mp:
        inj.install(mp)
        res = simulate(sc, seed=seed)
    check_run(sc, res)                                      # finite, P SPD, events and modes agree
    k1 = inj.k0 + n
    wmax, map_size = sc.robot.max_wheel_speed, sc.simulation.map_size
    cam = sc.sensors
    rejected_at = _rejections_by_step(res)

    def rejections(k, j, what):
        return [d for d in rejected_at.get((k, j), []) if d.startswith(what)]

    for (stream, k, j), (kind, value) in inj.injected.items():
        if stream == "gps":
            rejected = rejections(k, j, "gps")
            if not sensors.gps_fix_valid(value, map_size):
                assert len(rejected) == 1 and "not finite" in rejected[0]    # invalid: counted
                assert math.isnan(res.gps_nis[k, j])                               # and never fused
            else:                                                                   # fused, or gated
                assert len(rejected) == 1 or math.isfinite(res.gps_nis[k, j])
        elif stream == "encoders":
            if not sensors.encoder_reading_valid(value, wmax):
                assert len(rejections(k, j, "encoders")) == 1
        elif stream == "camera":
            valid = sensors.camera_reading_valid(value, min_range=cam.camera_min_range,
                                                 max_range=cam.camera_max_range,
                                                 field_of_view=cam.camera_field_of_view)
            if not valid:
                assert len(rejections(k, j, "camera")) == 1 and math.isnan(res.camera_nis[k, j])
        elif kind != "normal" and value is not None and not value.t == res.t[k]:
            # a duplicate, old, stale, future or NaN-stamped message: never fused by the camera
            assert math.isnan(res.camera_nis[k, j]), (kind, value.t, res.t[k])
    # the message a follower steers by never goes back in time (never a prediction with dt < 0)
    for stamps in inj.last_used.values():
        assert np.all(np.diff(stamps) >= 0)
    # an invalid encoder run longer than the hold time raises a fault, a short one does not
    hold = round(ENCODER_HOLD_TIME / DT)
    for j in range(res.n_robots):
        bad = np.zeros(res.n_steps, dtype=bool)
        for (stream, k, jj), (_, value) in inj.injected.items():
            if stream == "encoders" and jj == j and not sensors.encoder_reading_valid(value, wmax):
                bad[k] = True
        runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(int), [0]]))))[::2]
        longest = runs.max(initial=0)
        faults = res.events_of("encoder_fault", res.robots[j])
        if longest >= hold + 2:
            assert faults
        elif longest < hold:
            assert not faults
    # recovery: once the streams are normal again, each robot's 1 s RMS error is back under twice
    # its normal level (the clean run's RMS after settling; for a follower, which sees its absolute
    # position only through its predecessor, at least FOLLOWER_FLOOR_M) within RECOVERY_S
    settle = res.t >= 5.0
    width = round(1.0 / DT)
    for j in range(res.n_robots):
        normal = float(np.sqrt(np.mean(clean.position_error()[settle, j] ** 2)))
        normal = max(normal, FOLLOWER_FLOOR_M) if j else normal
        rms = _windowed_rms(res.position_error()[:, j], width)
        after = np.flatnonzero(rms[k1:] < 2 * normal)
        assert after.size, (res.robots[j], normal)
        assert after[0] * DT <= RECOVERY_S, (res.robots[j], after[0] * DT, normal)
