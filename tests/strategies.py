"""Hypothesis strategies for the fuzz tests, the two settings profiles, and the run checks.

Valid scenarios are drawn key by key from :data:`lfteach.scenario.KEY_DOMAINS`
(the scenario module's own table of keys and ranges), so a key added there is
fuzzed without touching this file; only the relations between keys (speeds
under the wheels' top speed, the camera's range around the desired distance, a
short time axis, faults on robots that exist) are arranged here.

Profiles (environment variable ``LFTEACH_FUZZ``):

* ``ci`` (default): a few hundred examples in all, derandomized (the same
  examples on every run, so CI is deterministic), no example database.
* ``long``: :data:`LONG_EXAMPLES` examples per property (10^4, or
  ``LFTEACH_FUZZ_EXAMPLES``), fresh random examples every run; run by hand with
  ``tools/fuzz_long.py``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from lfteach import paths
from lfteach.result import GPS_NONE, GPS_OK, GPS_PERSISTENT, LINK_DEAD_RECKONING, LINK_NONE, LINK_OK
from lfteach.scenario import KEY_DOMAINS, KeyDomain, _toml_value, load_scenario

ROOT = Path(__file__).resolve().parents[1]
PATH_DIR = ROOT / "data" / "paths"
CSV_PATHS = tuple(sorted(p.name for p in PATH_DIR.glob("*.csv")))
DEFAULTS = load_scenario().to_dict()
TOL = 1e-9
LONG_EXAMPLES = int(os.environ.get("LFTEACH_FUZZ_EXAMPLES", "10000"))

settings.register_profile(
    "ci", deadline=None, derandomize=True, database=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "long", parent=settings.get_profile("ci"), derandomize=False, max_examples=LONG_EXAMPLES,
)
PROFILE = os.environ.get("LFTEACH_FUZZ", "ci")
if PROFILE not in ("ci", "long"):
    raise RuntimeError(f"LFTEACH_FUZZ must be 'ci' or 'long', got {PROFILE!r}")
settings.load_profile(PROFILE)


def examples(ci: int) -> settings:
    """Settings for one property: ``ci`` examples in the CI profile, :data:`LONG_EXAMPLES` in the long one."""
    return settings(max_examples=ci if PROFILE == "ci" else LONG_EXAMPLES)


# ------------------------------------------------------------------ values inside a key's domain
def _log_around(scale: float, lo_decades: float, hi_decades: float):
    """Positive floats, log-uniform over ``scale * 10**[lo, hi]``."""
    return st.floats(lo_decades, hi_decades).map(lambda e: scale * 10.0**e)


def in_domain(domain: KeyDomain, default):
    """A strategy for values a key accepts on its own, from tiny to large."""
    if domain.choices and domain.kind != "choice":      # a number that also takes a word ("auto")
        numbers = in_domain(domain._replace(choices=()), None if isinstance(default, str) else default)
        return st.one_of(st.sampled_from(domain.choices), numbers)
    if domain.kind == "bool":
        return st.booleans()
    if domain.kind == "choice":
        return st.sampled_from(domain.choices)
    if domain.kind == "integer":
        hi = min(domain.high, domain.low + 20)
        return st.integers(int(domain.low), int(hi))
    if domain.kind != "number":
        raise ValueError(f"no generic strategy for {domain.kind!r} keys")
    lo, hi = domain.low, domain.high
    if math.isfinite(lo) and math.isfinite(hi):          # a bounded interval: edges and inside
        edges = [v for v, is_open in ((lo, domain.low_open), (hi, domain.high_open)) if not is_open]
        inside = st.floats(lo, hi, exclude_min=domain.low_open, exclude_max=domain.high_open)
        return st.one_of(inside, *(st.just(e) for e in edges)) if edges else inside
    scale = abs(default) if default else 1.0
    if lo == 0.0:                                          # (0, inf) or [0, inf): "zero" to large
        values = _log_around(scale, -4.0, 3.0)
        return values if domain.low_open else st.one_of(st.just(0.0), values)
    return st.floats(-1e3 * scale, 1e3 * scale)


# keys whose value must respect another key; drawn by valid_scenarios itself
_RELATED = {
    ("simulation", "dt"), ("simulation", "duration"), ("simulation", "map_size"),
    ("robot", "wheel_radius"), ("robot", "max_wheel_speed"),
    ("leader", "path"), ("leader", "speed"),
    ("leader", "laps"),
    ("followers", "count"), ("followers", "desired_distance"), ("followers", "max_speed"),
    ("followers", "safe_distance"),
    ("sensors", "camera_min_range"), ("sensors", "camera_max_range"),
}


def _fraction():
    """A share in (0, 1], often exactly 1 (at the limit)."""
    return st.one_of(st.just(1.0), st.floats(0.01, 1.0))


@st.composite
def valid_scenario_dicts(draw, max_followers: int = 4, max_steps: int = 80):
    """A scenario dict every key of which is inside its domain and consistent with the others.

    Time axis: 1 to ``max_steps`` steps of 0.01 to 0.5 s. 0 to ``max_followers``
    followers. Faults: 0 to 6 windows of any kind on any robot that can have it,
    overlapping, back to back, at t = 0 and running past the end.
    """
    data = {}
    for section, keys in KEY_DOMAINS.items():
        if section == "faults":
            continue
        data[section] = {key: draw(in_domain(dom, DEFAULTS[section][key]))
                         for key, dom in keys.items() if (section, key) not in _RELATED}
    sim, rob, lead, fol, sen = (data[s] for s in ("simulation", "robot", "leader", "followers", "sensors"))
    dt = draw(st.floats(0.01, 0.5))
    n_steps = draw(st.integers(1, max_steps))
    sim.update(dt=dt, duration=n_steps * dt)
    path = draw(st.sampled_from(paths.PATH_NAMES + CSV_PATHS))
    smallest = 50.0 if path in CSV_PATHS else 1.0        # the CSV paths span 5..45 m
    sim["map_size"] = draw(st.one_of(st.just(smallest), st.floats(smallest, 2000.0)))
    lead["path"] = path
    rob["wheel_radius"] = draw(_log_around(0.05, -1.0, 1.0))
    rob["max_wheel_speed"] = draw(_log_around(30.0, -1.0, 1.0))
    top = rob["wheel_radius"] * rob["max_wheel_speed"]
    lead["speed"] = top * draw(_fraction())
    fol["max_speed"] = top * draw(_fraction())
    fol["count"] = draw(st.integers(0, max_followers))
    # two nearly equal ranges would leave no float strictly between them for the desired distance
    lo = draw(_log_around(3.0, -2.0, 1.0))
    hi = lo * 10.0 ** draw(st.floats(0.01, 3.0))
    sen.update(camera_min_range=lo, camera_max_range=hi)
    fol["desired_distance"] = lo + (hi - lo) * draw(st.floats(0.01, 0.99))
    fol["safe_distance"] = draw(st.one_of(st.just("auto"),
                                          st.floats(0.01, 0.99).map(lambda f: f * fol["desired_distance"])))
    closed = path in ("figure_eight", "circle")
    lead["laps"] = draw(st.one_of(st.just("until_end"), st.integers(1, 5 if closed else 1)))
    duration = n_steps * dt
    data["faults"] = draw(fault_lists(fol["count"], fol["gps"], duration, dt))
    return data


@st.composite
def fault_lists(draw, count: int, followers_gps: bool, duration: float, dt: float):
    """0 to 6 scripted faults; windows overlap, touch, start at 0 or run past the end."""
    robots = ["leader", *(f"follower_{k}" for k in range(1, count + 1))]
    kinds_of = {r: ["gps_outage"] if r == "leader" else
                (["comm_loss", "camera_loss"] + (["gps_outage"] if followers_gps else [])) for r in robots}
    faults = []
    for _ in range(draw(st.integers(0, 6))):
        robot = draw(st.sampled_from(robots))
        kind = draw(st.sampled_from(kinds_of[robot]))
        previous_ends = [f["end"] for f in faults]
        start = draw(st.one_of(
            st.just(0.0),
            st.floats(0.0, 1.2 * duration),
            *( [st.sampled_from(previous_ends)] if previous_ends else [] ),   # back to back
            st.integers(0, round(duration / dt)).map(lambda k: k * dt),      # on a step
        ))
        length = draw(st.one_of(st.floats(1e-3, 2.0 * duration + 1.0), st.just(dt), st.just(duration)))
        end = start + length
        if not end > start:
            end = math.nextafter(start, math.inf)
        faults.append({"kind": kind, "robot": robot, "start": float(start), "end": float(end)})
    return faults


# ------------------------------------------------------------------ writing TOML (also broken TOML)
def toml_value(value) -> str:
    """A TOML literal: the scenario writer's, plus non-finite floats, arrays and inline tables."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return _toml_value(value)


def to_toml(data: dict) -> str:
    """A scenario dict as a TOML file (sections as tables, faults as [[faults]])."""
    faults = data.get("faults")
    tables = isinstance(faults, list) and faults and all(isinstance(f, dict) for f in faults)
    # plain values first: after a [table] header they would belong to that table
    lines = [f"{k} = {toml_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not (k == "faults" and tables)]
    for section, values in data.items():
        if isinstance(values, dict):
            lines.append(f"[{section}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in values.items()]
    for fault in faults if tables else []:
        lines.append("[[faults]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in fault.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ what every run must satisfy
def _transitions(mode: np.ndarray, into: int) -> np.ndarray:
    """Steps k where ``mode`` becomes ``into`` (``mode[k] == into != mode[k-1]``)."""
    m = mode
    return np.flatnonzero((m[1:] == into) & (m[:-1] != into)) + 1


def _event_times(res, kind, robot) -> list[float]:
    return [e.t for e in res.events_of(kind, robot)]


def _check_monitor(res, j, mode, bad, ok, lost, restored, timeout, faults):
    """Events of one monitor (GPS or link) against its mode series and the scripted faults."""
    name, t = res.robots[j], res.t
    kinds = [e.kind for e in res.events if e.robot == name and e.kind in (lost, restored)]
    # they alternate, lost first: never a "restored" without a "lost"
    assert kinds == [lost, restored] * (len(kinds) // 2) + [lost] * (len(kinds) % 2), kinds
    # the mode series says the same as the events, step for step
    assert np.allclose(_event_times(res, lost, name), t[_transitions(mode, bad)], rtol=0, atol=TOL)
    back = np.flatnonzero((mode[1:] == ok) & (mode[:-1] == bad)) + 1
    assert np.allclose(_event_times(res, restored, name), t[back], rtol=0, atol=TOL)
    assert set(np.unique(mode[1:][mode[:-1] == bad])) <= {ok, bad}   # leaves only on a message/fix
    for f in faults:
        # a scripted fault longer than the timeout: lost from start + timeout to its end ...
        deep = f.active(t) & (t >= f.start + timeout - TOL)
        assert np.all(mode[deep] == bad), (f, timeout)
        if deep.any():
            first = np.flatnonzero(deep)[0]
            assert any(tl <= t[first] + TOL for tl in _event_times(res, lost, name))
            # ... and restored on the first step it is back
            after = np.flatnonzero((t >= f.end - TOL) & (mode == ok))
            if after.size and np.all(mode[np.flatnonzero(deep)[-1]:after[0]] != ok):
                assert any(math.isclose(tr, t[after[0]], abs_tol=TOL)
                           for tr in _event_times(res, restored, name))


def check_run(sc, res):
    """Every property a run of a valid scenario must have."""
    t, dt = res.t, res.dt
    for name in ("truth", "estimate", "filtered", "covariance", "commands"):
        assert np.isfinite(getattr(res, name)).all(), name
    P = res.covariance
    scale = np.abs(P).max(axis=(-1, -2), keepdims=True)
    assert np.all(np.abs(P - np.swapaxes(P, -1, -2)) <= 1e-12 * scale)
    np.linalg.cholesky(P)                                   # every P positive definite
    assert np.all(np.abs(res.estimate[..., 2]) <= math.pi)  # headings wrapped
    # scripted faults: their own start and end events
    starts = [f for f in sc.faults if f.start <= t[-1] + TOL]
    assert len(res.events_of("fault_start")) == len(starts)
    assert len(res.events_of("fault_end")) == sum(f.end <= t[-1] + TOL for f in sc.faults)
    for f in starts:
        mine = res.events_of("fault_start", f.robot)
        assert any(math.isclose(e.t, f.start) and f.kind in e.detail for e in mine)
    for j, name in enumerate(res.robots):
        gps = res.gps_mode[:, j]
        if not (j == 0 or sc.followers.gps):
            assert np.all(gps == GPS_NONE) and not res.events_of("gps_outage_persistent", name)
        else:
            faults = sc.faults_for(name, "gps_outage")
            _check_monitor(res, j, gps, GPS_PERSISTENT, GPS_OK, "gps_outage_persistent", "gps_restored",
                           sc.sensors.gps_outage_timeout, faults)
            # case 6: persistent exactly a timeout after the last valid fix (on the step grid)
            for k in _transitions(gps, GPS_PERSISTENT):
                waited = t[k] - t[:k][gps[:k] == GPS_OK][-1]
                timeout = sc.sensors.gps_outage_timeout
                assert timeout - TOL <= waited < timeout + dt + TOL
            for f in faults:
                assert np.all(np.isnan(res.gps[f.active(t), j]))
        link = res.link_mode[:, j]
        if j == 0:
            assert np.all(link == LINK_NONE)
            continue
        _check_monitor(res, j, link, LINK_DEAD_RECKONING, LINK_OK, "comm_lost", "comm_restored",
                       sc.sensors.comm_timeout, sc.faults_for(name, "comm_loss"))
        silent = np.zeros(len(t), dtype=bool)
        for f in sc.faults_for(name, "comm_loss"):
            silent |= f.active(t)
        assert np.all(np.isnan(res.camera_nis[silent, j]))  # no message, no camera update
        for f in sc.faults_for(name, "camera_loss"):
            assert np.all(np.isnan(res.camera[f.active(t), j]))
