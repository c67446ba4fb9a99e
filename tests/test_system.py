"""The system is written once: the engine's runs equal the readable reference, and one edit reaches every run.

:mod:`lfteach.sim` describes a step once, as named phases over an array
backend. Three runs execute that description: the engine's single run (floats,
``lfteach._engine.single``), a Monte Carlo batch (rows, ``lfteach._engine.batch``)
and the readable reference (``sim.Reference``), whose sensors, monitors and
controllers are the textbook functions themselves and whose filter is written
with :mod:`lfteach.ekf` and :mod:`lfteach.crosscov` (``sim._TextbookPoseEKF``).
These tests hold the engine to the reference, and show that a change to a phase
reaches both a single run and a batch.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from safety_cases import CROSSING
from strategies import PATH_DIR, examples, valid_scenario_dicts

from lfteach import load_scenario, montecarlo, sim, simulate
from lfteach.scenario import scenario_from_dict

SERIES = ("truth", "estimate", "filtered", "covariance", "commands", "gps", "encoders", "camera", "gps_nis",
          "camera_nis")
#: How close the engine's arithmetic (written out entry by entry) stays to the textbook's (numpy's
#: matrix products, in another order): round-off, measured 1e-11 on the default scenario.
ROUND_OFF = 1e-9
#: The same on fuzzed scenarios, where a covariance can be large and nearly singular (a follower
#: 60 m^2 unsure of its position, its x and y errors 99.9 % correlated): there the two orders of
#: the same products part by 1e-8 relative (found by the long fuzzing run). A wrong sign, gate or
#: mask parts them by order one.
FUZZ_ROUND_OFF = 1e-6


def reference(scenario, seed):
    """The run of the readable reference: the same step, everything on the textbook functions."""
    return simulate(scenario, seed, textbook=True)


def assert_same_run(a, b, tol):
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        np.testing.assert_allclose(x, y, rtol=tol, atol=tol, err_msg=name)
    for name in ("gps_mode", "link_mode"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert [tuple(e) for e in a.events] == [tuple(e) for e in b.events]


@pytest.mark.parametrize("seed", [0, 7])
def test_the_engine_run_is_the_readable_reference_on_the_default_scenario(seed):
    sc = load_scenario()
    assert_same_run(simulate(sc, seed), reference(sc, seed), ROUND_OFF)


def test_the_engine_run_is_the_readable_reference_where_robots_give_way_and_step_aside():
    """The crossing of tests/safety_cases.py: the leader gives way, followers step aside."""
    sc = load_scenario().with_values(CROSSING)
    run = simulate(sc, 4)
    assert run.events_of("giving_way")
    assert_same_run(run, reference(sc, 4), ROUND_OFF)


def test_textbook_must_be_a_bool():
    with pytest.raises(ValueError, match="textbook must be True or False"):
        simulate(load_scenario(), 0, textbook="yes")


def test_the_reference_differs_where_the_filter_does():
    """Not vacuous: a reference whose filter trusts its GPS 4x more is another run."""
    sc = load_scenario().with_values({"simulation": {"duration": 20.0}})

    class Overconfident(sim._TextbookPoseEKF):
        def gps(self, z, fuse, R, gate, gate1):
            return super().gps(z, fuse, tuple(v / 4 for v in R), gate, gate1)

    other = sim.Run(sc, 0, [()], sim.Reference(), pose_filter=Overconfident).run().result()
    with pytest.raises(AssertionError):
        assert_same_run(simulate(sc, 0), other, ROUND_OFF)


@examples(15)
@given(valid_scenario_dicts(max_followers=3, max_steps=40), st.integers(0, 2**31 - 1))
def test_the_engine_run_is_the_readable_reference_on_any_scenario(data, seed):
    """Fuzzed scenarios (damped loops, as for the batch: a ringing loop amplifies any round-off)."""
    dt = data["simulation"]["dt"]
    fol, lead, rob = data["followers"], data["leader"], data["robot"]
    assume(fol["heading_gain"] * dt <= 1.0 and fol["kp"] * dt <= 1.0
           and lead["lookahead"] >= 2.0 * lead["speed"] * dt
           and dt * rob["wheel_radius"] / rob["wheel_base"] * data["sensors"]["encoder_noise_std"] <= 0.5)
    data["estimator"]["encoder_design"] = "input"
    sc = scenario_from_dict(data, source="<fuzz>", base_dir=PATH_DIR)
    assert_same_run(simulate(sc, seed), reference(sc, seed), FUZZ_ROUND_OFF)


def test_one_edit_to_a_phase_reaches_a_single_run_and_a_batch(monkeypatch):
    """The leader's steering law halved in one place: one run and every run of a batch drive it."""
    sc = load_scenario().with_values({"simulation": {"duration": 8.0}, "faults": []})
    before = simulate(sc, 0).commands[1:, 0, 0].max()
    steer = sim.steer_leader
    monkeypatch.setattr(sim, "steer_leader", lambda run, r, pose: tuple(0.5 * c for c in steer(run, r, pose)))
    one = simulate(sc, 0)
    batch = montecarlo.run(sc, n_runs=2, seed=0)
    assert one.commands[1:, 0, 0].max() == pytest.approx(0.5 * before, rel=1e-3)
    for i in range(2):
        alone = simulate(sc, np.random.SeedSequence(0).spawn(2)[i])
        assert alone.commands[1:, 0, 0].max() < 0.51 * before
        assert_same_run(batch.run(i), alone, 1e-9)
