"""A chain that does not amplify (issue 15, item 7): the measure of :mod:`lfteach.lessons.chain`.

Ten followers, sensors quiet, the leader starting from rest and stopping at the end
of an open path: the peak distance error of follower k+1 is at most that of
follower k (plus 1 % and 1 mm, ``TOLERANCE`` and ``FLOOR``; the module's docstring
defines the measure). The measuring functions live in the library, once;
``tools/string_stability.py`` prints their table with the very same functions.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lfteach.lessons import chain as ss

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def chain(path: str) -> dict:
    """:func:`lfteach.lessons.chain.measure` with the scenario's defaults, once per path."""
    return ss.measure(path=path)


# ------------------------------------------------------------------ the property
@pytest.mark.parametrize(("path", "event"), [("straight", "start"), ("straight", "stop"),
                                             ("lane_change", "start")])
def test_a_chain_of_ten_does_not_amplify_a_change_of_the_leaders_speed(path, event):
    m = chain(path)
    peaks = m["peaks"][event]
    assert peaks.shape == (ss.CHAIN_FOLLOWERS,)
    assert m["amplifying"][event] == [], (
        f"{path}, {event}: peaks (mm) {np.round(1000 * peaks, 2).tolist()}, "
        f"ratios {np.round(m['ratios'][event], 3).tolist()}"
    )


def test_each_follower_feeds_forward_the_speed_its_predecessor_commanded_in_the_same_step():
    """Quiet chain, straight road: the gap is the desired one from the start, so the PID terms are
    round-off and every follower's command is its predecessor's command *of the same step*: the
    leader's step from 0 to cruise speed at t = 0 and its braking at the end show up in every
    follower at once (fed forward a step late, as the encoders give it, follower k would lag k steps)."""
    from lfteach import simulate

    sc = ss.chain_scenario(path="straight", count=3)
    v = simulate(sc, seed=0).commands[:, :, 0]
    assert v[0, 0] == pytest.approx(sc.leader.speed)
    np.testing.assert_allclose(v[:, 1:], v[:, :-1], atol=1e-3)


def test_the_chain_is_quiet_enough_that_the_ratios_measure_the_controller():
    for path in ss.CHAIN_PATHS:
        m = chain(path)
        # every estimate within 1/20 of the floor of the truth: what the ratios see is the controller's
        assert m["estimate_error_m"] < ss.FLOOR / 20


# ------------------------------------------------------------------ the measure itself
def test_windows_split_the_start_from_the_leaders_stop():
    t = np.arange(0.0, 30.0, 1.0)
    v = np.where(t < 25.0, 1.0, np.maximum(0.0, 1.0 - 0.5 * (t - 24.0)))
    w = ss.event_windows(t, v, 1.0, start_window=10.0)
    assert t[w["start"]].tolist() == list(range(10))
    assert t[w["stop"]][0] == 25.0 and w["stop"][-1]        # from the first slower step to the end
    # a slowdown inside the start window does not start the stop window
    v[3] = 0.5
    assert ss.event_windows(t, v, 1.0, start_window=10.0)["stop"].argmax() == 25


def test_peaks_ratios_and_the_tolerance_by_hand():
    e = np.zeros((5, 3))
    e[1] = [0.10, -0.12, 0.0]
    e[3] = [0.0, 0.05, 0.1205]
    peaks = ss.peak_errors(e, {"a": np.ones(5, bool), "late": np.arange(5) >= 3})
    np.testing.assert_allclose(peaks["a"], [0.10, 0.12, 0.1205])
    np.testing.assert_allclose(peaks["late"], [0.0, 0.05, 0.1205])
    np.testing.assert_allclose(ss.link_ratios(peaks["a"]), [1.2, 0.1205 / 0.12])
    # 0.12 > 1.01 * 0.10 + 0.001 amplifies; 0.1205 <= 1.01 * 0.12 + 0.001 does not
    assert ss.amplifying_links(peaks["a"]) == [1]
    assert np.isnan(ss.link_ratios([0.0, 0.0])[0])
    assert ss.amplifying_links([0.0, 0.0009]) == []          # below the floor: round-off
    assert ss.amplifying_links([0.0, 0.0011]) == [1]


def test_the_linearised_link_amplifies_with_a_late_feedforward_and_not_with_a_prompt_one():
    # raw positions (alpha = 1), P only: at the Nyquist frequency z = -1, G = kp dt / (z - 1) = -c/2
    # with c = kp dt, so H(-1) = (-1 - c/2) / (1 - c/2), the largest |H| (1.105 for kp = 1, dt = 0.1)
    c = 1.0 * 0.1
    assert ss.linear_peak_gain(1.0, 0.0, 0.0, 1.0, 0.1) == pytest.approx((1 + c / 2) / (1 - c / 2), rel=1e-6)
    for kp, ki, kd, alpha in [(1.0, 0.1, 0.0, 0.3), (0.5, 0.0, 0.2, 1.0), (2.0, 0.1, 0.2, 0.3)]:
        assert ss.linear_peak_gain(kp, ki, kd, alpha, 0.1) > 1.01
        assert ss.linear_peak_gain(kp, ki, kd, alpha, 0.1, feedforward_delay=0) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: ss.chain_scenario(path="circle"), "path"),
        (lambda: ss.chain_scenario(count=1), "count"),
        (lambda: ss.chain_scenario(count=11), "count"),
        (lambda: ss.event_windows([0.0, 1.0], [1.0, 1.0], 1.0, start_window=0.5), "leader_speed"),
        (lambda: ss.event_windows([0.0, 1.0], [1.0], 1.0), "leader_speed"),
        (lambda: ss.peak_errors(np.full((2, 2), np.nan), {"a": [True, True]}), "distance_error"),
        (lambda: ss.peak_errors(np.zeros((2, 2)), {"a": [False, False]}), "windows"),
    ],
)
def test_bad_input_names_its_field(call, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        call()


def test_the_tool_measures_with_the_librarys_functions_not_a_copy():
    spec = importlib.util.spec_from_file_location("string_stability", ROOT / "tools" / "string_stability.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.measure is ss.measure and tool.linear_peak_gain is ss.linear_peak_gain
    for name in ("chain_scenario", "event_windows", "peak_errors", "link_ratios", "amplifying_links"):
        assert not hasattr(tool, name), f"tools/string_stability.py defines or re-exports {name}"


def test_measure_is_run_chain_without_the_run():
    run = ss.run_chain(path="straight", count=2)
    assert run.result.n_robots == 3 and run.peaks["start"].shape == (2,)
    assert run.ratios["stop"].shape == (1,) and run.amplifying == {"start": [], "stop": []}
    m = chain("straight")
    assert set(m) == {"peaks", "ratios", "amplifying", "estimate_error_m"}
