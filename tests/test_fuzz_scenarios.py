"""Fuzzing scenarios: every valid one runs cleanly, every broken one is refused by name.

The valid scenarios come from ``strategies.valid_scenario_dicts`` (every key of
``lfteach.scenario.KEY_DOMAINS`` over its whole range); the runs are short (1 to
80 steps) so a few hundred fit in CI. ``LFTEACH_FUZZ=long`` runs 10^4 examples
per property (``tools/fuzz_long.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import DEFAULTS, PATH_DIR, examples, in_domain, valid_scenario_dicts

from lfteach import simulate
from lfteach.result import GPS_NONE, GPS_OK, GPS_PERSISTENT, LINK_DEAD_RECKONING, LINK_NONE, LINK_OK
from lfteach.scenario import KEY_DOMAINS, ScenarioError, default_scenario_text, scenario_from_dict

TOL = 1e-9


def _build(data):
    return scenario_from_dict(data, source="<fuzz>", base_dir=PATH_DIR)


# ------------------------------------------------------------------ the table is the scenario's keys
def test_key_domains_cover_exactly_the_keys_of_the_default_file():
    import tomllib

    default = tomllib.loads(default_scenario_text())
    assert {s: set(v) for s, v in KEY_DOMAINS.items() if s != "faults"} == \
        {s: set(v) for s, v in default.items() if s != "faults"}
    assert set(KEY_DOMAINS["faults"]) == set(default["faults"][0])
    for section, keys in KEY_DOMAINS.items():
        for key, domain in keys.items():
            if section != "faults":
                assert domain.contains(DEFAULTS[section][key]), (section, key)


@examples(300)
@given(st.data())
def test_every_value_inside_a_domain_is_accepted(data):
    """One key at a time, any value of its domain (within the relations to the other keys) builds."""
    section = data.draw(st.sampled_from([s for s in KEY_DOMAINS if s != "faults"]))
    key = data.draw(st.sampled_from(sorted(KEY_DOMAINS[section])))
    domain = KEY_DOMAINS[section][key]
    if domain.kind == "text":
        return                                              # the path: names and files, drawn elsewhere
    value = data.draw(in_domain(domain, DEFAULTS[section][key]))
    try:
        sc = _build({section: {key: value}})
    except ScenarioError as exc:
        # only a relation to another key may refuse it, and the message says which
        relations = ("top speed", "camera_min_range", "camera_max_range", "whole number of steps",
                     "at most", "leaves the map", "does not exist", "has no GPS", "desired_distance")
        assert any(r in str(exc) for r in relations), str(exc)
        return
    assert getattr(getattr(sc, section), key) == value


# ------------------------------------------------------------------ valid scenarios never break the run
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


@examples(250)
@given(valid_scenario_dicts())
def test_valid_scenarios_run_cleanly(data):
    sc = _build(data)
    res = simulate(sc, seed=sc.simulation.seed)
    check_run(sc, res)


@examples(40)
@given(valid_scenario_dicts(max_steps=40), st.integers(0, 2**32))
def test_the_same_seed_gives_the_same_run(data, seed):
    sc = _build(data)
    a, b = simulate(sc, seed=seed), simulate(sc, seed=seed)
    for name in ("truth", "estimate", "covariance", "gps", "encoders", "camera", "gps_mode", "link_mode",
                 "commands", "gps_nis", "camera_nis"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.events == b.events


def test_the_checks_catch_a_broken_run():
    """``check_run`` is not vacuous: a run whose events or covariances are corrupted fails it."""
    import dataclasses

    sc = _build({"simulation": {"duration": 12.0}, "sensors": {"gps_outage_probability": 0.0},
                 "faults": [{"kind": "gps_outage", "robot": "leader", "start": 2.0, "end": 8.0}]})
    res = simulate(sc, seed=0)
    check_run(sc, res)
    no_restore = tuple(e for e in res.events if e.kind != "gps_restored")
    with pytest.raises(AssertionError):
        check_run(sc, dataclasses.replace(res, events=no_restore))
    only_restore = tuple(e for e in res.events if e.kind != "gps_outage_persistent")
    with pytest.raises(AssertionError):
        check_run(sc, dataclasses.replace(res, events=only_restore))
    P = res.covariance.copy()
    P[5, 0] = 0.0                                  # singular (SimResult itself refuses an asymmetric P)
    with pytest.raises(np.linalg.LinAlgError):
        check_run(sc, dataclasses.replace(res, covariance=P))


# ------------------------------------------------------------------ bugs the fuzzing found (regressions)
def test_a_tiny_gate_probability_rejects_fixes_instead_of_crashing():
    """Found by fuzzing: gate_probability = 5e-324 (valid, in (0, 1]) made the 1-D chi-square threshold
    underflow to 0, which kernels.gps_update refuses: the run raised ValueError at the first fix."""
    sc = _build({"simulation": {"duration": 3.0}, "estimator": {"gate_probability": 5e-324},
                 "sensors": {"gps_outage_probability": 0.0}, "faults": []})
    res = simulate(sc, seed=0)
    check_run(sc, res)
    gated = [e for e in res.events_of("measurement_rejected", "leader") if "gated" in e.detail]
    assert len(gated) == sc.simulation.n_steps                        # every fix gated ...
    assert len(res.events_of("gps_reseeded")) == sc.simulation.n_steps // 5   # ... and re-seeded from
