"""Fuzzing scenarios: every valid one runs cleanly, every broken one is refused by name.

The valid scenarios come from ``strategies.valid_scenario_dicts`` (every key of
``lfteach.scenario.KEY_DOMAINS`` over its whole range); the runs are short (1 to
80 steps) so a few hundred fit in CI. ``LFTEACH_FUZZ=long`` runs 10^4 examples
per property (``tools/fuzz_long.py``).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from strategies import DEFAULTS, PATH_DIR, check_run, examples, in_domain, valid_scenario_dicts

from lfteach import montecarlo, simulate
from lfteach.scenario import KEY_DOMAINS, ScenarioError, default_scenario_text, scenario_from_dict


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
    assert sc.to_dict()[section][key] == value     # a word such as "auto" is kept as written


# ------------------------------------------------------------------ valid scenarios never break the run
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


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _same_events(a, b, rtol):
    """Event for event: the same time, robot, kind and words; the numbers in the words to ``rtol``."""
    assert len(a) == len(b), (a, b)
    for ea, eb in zip(a, b, strict=True):
        assert (ea.t, ea.robot, ea.kind) == (eb.t, eb.robot, eb.kind), (ea, eb)
        assert _NUMBER.sub("#", ea.detail) == _NUMBER.sub("#", eb.detail), (ea, eb)
        na, nb = (np.array(_NUMBER.findall(e.detail), dtype=float) for e in (ea, eb))
        np.testing.assert_allclose(na, nb, rtol=rtol, atol=0.051, err_msg=f"{ea} / {eb}")  # printed to 0.1


@examples(30)
@given(valid_scenario_dicts(max_followers=3, max_steps=40), st.integers(0, 2**32))
def test_a_monte_carlo_batch_of_any_scenario_is_its_single_runs(data, seed):
    """The batch (lfteach.batchkernels: the float kernels' formulas on rows of runs) against simulate.

    numpy's and Python's arctangent and hypot differ in the last bit now and then, so the two agree
    to round-off only where the closed loops do not amplify round-off: a follower's heading loop with
    a gain per step (heading_gain dt) above 2, or the leader's pure pursuit with a lookahead shorter
    than a step's travel, rings and grows any difference until the runs part. Those scenarios are
    valid (and fuzzed above); here the loops are damped, and the encoders' heading noise per step
    stays below half a radian (beyond, the heading is noise and round-off decorrelates it). A wrong
    mask, gate or re-seed in the batch shows as a difference of order one, or as another event.
    """
    dt = data["simulation"]["dt"]
    fol, lead, rob = data["followers"], data["leader"], data["robot"]
    assume(fol["heading_gain"] * dt <= 1.0 and fol["kp"] * dt <= 1.0
           and lead["lookahead"] >= 2.0 * lead["speed"] * dt
           # the heading noise the encoders add in a step (dt r / b sigma) under half a radian
           and dt * rob["wheel_radius"] / rob["wheel_base"] * data["sensors"]["encoder_noise_std"] <= 0.5)
    data["estimator"]["encoder_design"] = "input"   # the only design a batch runs
    sc = _build(data)
    batch = montecarlo.run(sc, n_runs=3, seed=seed % 2**31)
    for i in (0, 2):
        one = batch.run(i)
        alone = simulate(sc, seed=np.random.SeedSequence(seed % 2**31).spawn(3)[i])
        for name in ("truth", "estimate", "covariance", "commands", "gps", "encoders", "camera",
                     "gps_nis", "camera_nis"):
            a, b = getattr(one, name), getattr(alone, name)
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-8, err_msg=name)
        for name in ("gps_mode", "link_mode"):
            assert np.array_equal(getattr(one, name), getattr(alone, name)), name
        _same_events(one.events, alone.events, rtol=1e-5)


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


def test_an_ill_conditioned_encoder_update_is_skipped_instead_of_crashing():
    """Found by the long fuzzing run: design b with a huge turn-rate random walk (50 rad/s per step),
    a 30 m wheel base on 5 mm wheels and a tiny encoder noise made S = H P H^T + R numerically
    singular, and ekf.update's ValueError ended the run."""
    sc = _build({
        "simulation": {"dt": 0.5, "duration": 1.5, "map_size": 1.0},
        "robot": {"wheel_base": 30.0, "wheel_radius": 0.005},
        "leader": {"speed": 0.15}, "followers": {"count": 0, "max_speed": 0.15},
        "sensors": {"encoder_noise_std": 0.0005, "gps_outage_probability": 0.0},
        "estimator": {"encoder_design": "measurement", "process_speed_std": 5e-06,
                      "process_yaw_rate_std": 50.0, "gate_probability": 1.0, "reseed_after_rejections": 1},
        "faults": [],
    })
    res = simulate(sc, seed=0)
    check_run(sc, res)
