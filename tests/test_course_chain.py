"""Notebook 12b (the chain: string stability): lfteach.lessons.chain's linearised link and chain,
the widget's computation and figures, and the exercise checks of lfteach.exercises.chain.

The linearised link is held to closed forms (``H = 1`` at every frequency with the
command fed forward; ``(1 + c/2) / (1 - c/2)`` at Nyquist for a P link a step late) and
the linearised chain to the link (a sine's amplitude ratio is ``|H|``) and to physical
invariants (positions integrate speeds, every follower ends at the leader's speed).
The measure itself is tested in ``tests/test_string_stability.py``.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from lfteach.exercises import chain as ex
from lfteach.lessons import chain

DT = 0.1


# ------------------------------------------------------------------ the linearised link
def test_the_command_fed_forward_passes_every_frequency_unchanged():
    rng = np.random.default_rng(7)
    omega = chain.frequency_grid(DT)
    for _ in range(20):
        kp, ki, kd = rng.uniform(0.05, 3.0), rng.uniform(0.0, 0.5), rng.uniform(0.0, 0.5)
        alpha = rng.uniform(0.05, 1.0)
        H = chain.link_response(omega, kp, ki, kd, alpha, DT, feedforward_delay=0)
        np.testing.assert_allclose(H, 1.0, atol=1e-12)
        assert chain.linear_peak_gain(kp, ki, kd, alpha, DT, 0) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("kp", [0.5, 1.0, 2.0, 5.0])
def test_a_p_link_on_raw_positions_at_nyquist_by_hand(kp):
    # z = -1: G = kp dt / (z - 1) = -c/2, c = kp dt; H = (z^-d - c/2) / (1 - c/2)
    c = kp * DT
    nyquist = math.pi / DT
    late = chain.link_response(nyquist, kp, 0.0, 0.0, 1.0, DT, 1)
    assert abs(late) == pytest.approx((1 + c / 2) / (1 - c / 2), rel=1e-12)
    assert abs(chain.link_response(nyquist, kp, 0.0, 0.0, 1.0, DT, 2)) == pytest.approx(1.0, rel=1e-12)
    assert chain.linear_peak_gain(kp, 0.0, 0.0, 1.0, DT) == pytest.approx((1 + c / 2) / (1 - c / 2), rel=1e-9)


def test_every_link_passes_a_constant_speed_unchanged_and_amplifies_with_a_late_feedforward():
    gains = [(1.0, 0.1, 0.0, 0.3), (0.5, 0.0, 0.2, 1.0), (2.0, 0.1, 0.2, 0.3), (0.2, 0.0, 0.0, 0.5)]
    for kp, ki, kd, alpha in gains:
        for delay in (1, 2, 3):
            low = abs(chain.link_response(1e-5, kp, ki, kd, alpha, DT, delay))
            assert low == pytest.approx(1.0, abs=1e-3)
            assert chain.linear_peak_gain(kp, ki, kd, alpha, DT, delay) > 1.005
    # the scenario's gains: the number the tool prints
    assert chain.linear_peak_gain(1.0, 0.1, 0.0, 0.3, DT) == pytest.approx(1.1039, abs=1e-4)


def test_frequency_grid_runs_up_to_nyquist():
    w = chain.frequency_grid(0.05, n=11)
    assert w[0] == pytest.approx(0.01) and w[-1] == pytest.approx(math.pi / 0.05)
    assert np.all(np.diff(np.log(w)) == pytest.approx(np.log(w[1] / w[0])))


# ------------------------------------------------------------------ the linearised chain in time
def test_with_the_command_fed_forward_nothing_moves_whatever_the_leader_does():
    rng = np.random.default_rng(1)
    leader = np.cumsum(rng.normal(0.0, 0.1, 300)) + 1.0
    run = chain.linear_chain(leader, 6, 1.7, 0.3, 0.2, lowpass_alpha=0.4, feedforward_delay=0)
    np.testing.assert_allclose(run.error, 0.0, atol=1e-9)
    np.testing.assert_allclose(run.speed, np.repeat(leader[:, None], 7, axis=1), atol=1e-9)


def test_a_late_p_link_on_raw_positions_decays_geometrically():
    # e(1) = v dt (follower 1 starts a step late), then e(n+1) = (1 - kp dt) e(n)
    v, kp = 0.8, 1.5
    run = chain.linear_chain(np.full(60, v), 1, kp, 0.0, 0.0, lowpass_alpha=1.0, feedforward_delay=1)
    n = np.arange(1, 60)
    np.testing.assert_allclose(run.error[1:, 0], v * DT * (1 - kp * DT) ** (n - 1), atol=1e-14)
    assert run.error[0, 0] == 0.0


def test_positions_integrate_the_speeds_and_every_follower_ends_at_the_leaders_speed():
    run = chain.linear_chain(np.full(800, 1.2), 4, 1.0, 0.1, 0.1, lowpass_alpha=0.3, feedforward_delay=1,
                             desired=2.5)
    np.testing.assert_allclose(np.diff(run.position, axis=0), DT * run.speed[:-1], atol=1e-12)
    np.testing.assert_allclose(run.position[0], -2.5 * np.arange(5))
    np.testing.assert_allclose(run.error, run.position[:, :-1] - run.position[:, 1:] - 2.5, atol=1e-12)
    np.testing.assert_allclose(run.speed[-1], 1.2, atol=1e-6)        # H(1) = 1
    np.testing.assert_allclose(run.error[-1], 0.0, atol=1e-5)        # the integral removes the rest


@pytest.mark.parametrize(("omega", "gains"), [(2.0, (1.0, 0.1, 0.0, 0.3)), (6.0, (2.0, 0.0, 0.2, 1.0)),
                                              (0.7, (0.5, 0.1, 0.0, 0.5))])
def test_a_sine_through_the_chain_grows_by_the_links_gain(omega, gains):
    kp, ki, kd, alpha = gains
    n = 6000
    t = np.arange(n) * DT
    run = chain.linear_chain(1.0 + 0.1 * np.sin(omega * t), 2, kp, ki, kd, lowpass_alpha=alpha,
                             feedforward_delay=1)
    tail = t > t[-1] - 2 * 2 * math.pi / omega - 1.0          # the last two periods and more, settled
    amp = np.ptp(run.speed[tail], axis=0)
    H = abs(chain.link_response(omega, kp, ki, kd, alpha, DT, 1))
    assert amp[1] / amp[0] == pytest.approx(H, rel=2e-3)
    assert amp[2] / amp[1] == pytest.approx(H, rel=2e-3)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"leader_speed": [[1.0]]}, "leader_speed"), ({"leader_speed": [1.0, math.nan]}, "leader_speed"),
     ({"followers": 0}, "followers"), ({"kp": -1.0}, "kp"), ({"lowpass_alpha": 1.5}, "lowpass_alpha"),
     ({"dt": 0.0}, "dt"), ({"feedforward_delay": 0.5}, "feedforward_delay"), ({"desired": 0.0}, "desired")],
)
def test_linear_chain_names_a_bad_value(kwargs, field):
    args = {"leader_speed": np.ones(5), **kwargs}
    with pytest.raises(ValueError, match=f"^{field}"):
        chain.linear_chain(**args)


def test_link_response_names_a_bad_value():
    with pytest.raises(ValueError, match=r"^lowpass_alpha"):
        chain.link_response(1.0, 1.0, 0.0, 0.0, 0.0, DT)
    with pytest.raises(ValueError, match=r"^feedforward_delay"):
        chain.link_response(1.0, 1.0, 0.0, 0.0, 1.0, DT, -1)


# ------------------------------------------------------------------ the widget
def test_chain_response_defaults_show_the_two_laws():
    r = chain.chain_response()
    assert r.index.tolist() == list(range(1, 11))
    assert np.abs(r.peaks[0]).max() < 1e-12                          # today's law: nothing moves
    assert r.peaks[1][0] == pytest.approx(0.1, rel=1e-9)              # v dt: the step the feedforward lags
    ratios = r.peaks[1][1:] / r.peaks[1][:-1]
    assert np.all(ratios > 1.02) and np.all(ratios < r.peak_gain[1])  # grows, within the worst frequency's
    assert r.peak_gain == {0: 1.0, 1: chain.linear_peak_gain(1.0, 0.1, 0.0, 0.3, DT)}
    np.testing.assert_allclose(r.gain[0], 1.0, atol=1e-12)
    assert r.gain[1].max() <= r.peak_gain[1] + 1e-9 and r.gain[1].max() > 1.1


def test_chain_response_follows_its_sliders():
    one = chain.chain_response(followers=1)
    assert one.index.tolist() == [1] and one.peaks[1].shape == (1,)
    stiff = chain.chain_response(kp=3.0, kd=0.5, followers=4)
    soft = chain.chain_response(kp=0.2, followers=4)
    assert stiff.peak_gain[1] > soft.peak_gain[1] > 1.0
    assert stiff.peaks[1][-1] > soft.peaks[1][-1]
    with pytest.raises(ValueError, match=r"^followers"):
        chain.chain_response(followers=11)


def _labels_have_units(ax):
    return "[" in ax.get_xlabel() and "[" in ax.get_ylabel()


def test_the_widget_figure_and_the_gain_figure_label_their_axes():
    fig = plt.figure()
    chain.draw_chain_response(chain.chain_response(followers=3), fig)
    left, right = fig.axes
    assert "follower" in left.get_xlabel() and "[mm]" in left.get_ylabel()
    assert _labels_have_units(right) and right.get_xscale() == "log"
    plt.close(fig)
    fig, ax = plt.subplots()
    r = chain.chain_response()
    assert chain.draw_link_gain(ax, r.omega, r.gain) is ax
    assert any(line.get_ydata()[0] == 1.0 for line in ax.get_lines())      # the line |H| = 1
    plt.close(fig)


def test_the_measured_figure_draws_peaks_and_traces():
    runs = {"straight": chain.run_chain(path="straight", count=2)}
    fig = plt.figure()
    chain.draw_measured(runs, fig, traces=(1, 2), trace_path="straight")
    left, right = fig.axes
    assert "[mm]" in left.get_ylabel() and _labels_have_units(right)
    assert len(right.get_lines()) == 2
    plt.close(fig)


# ------------------------------------------------------------------ exercise 1: ratios per link
def _my_link_ratios(peaks):
    p = np.asarray(peaks, dtype=float)
    return p[1:] / p[:-1]


def _todo(*args):
    raise NotImplementedError


def test_link_ratios_check():
    assert ex.check_link_ratios(_my_link_ratios).ok
    assert ex.check_link_ratios(_todo).status == "not attempted"
    cases = {
        "upside down": lambda p: np.asarray(p)[:-1] / np.asarray(p)[1:],
        "by follower 1's": lambda p: np.asarray(p)[1:] / np.asarray(p)[0],
        "differences": lambda p: np.diff(p),
        "one per follower": lambda p: np.asarray(p) / np.concatenate([[p[0]], np.asarray(p)[:-1]]),
    }
    for words, wrong in cases.items():
        fb = ex.check_link_ratios(wrong)
        assert fb.status == "incorrect" and words in fb.message, (words, fb.message)
    hard = ex.check_link_ratios(lambda p: np.array([1.2, 13 / 12]))       # the first case's answer
    assert hard.status == "incorrect"
    odd = ex.check_link_ratios(lambda p: _my_link_ratios(p) + 0.5)
    assert odd.status == "incorrect" and "expected" in odd.message
    boom = ex.check_link_ratios(lambda p: p.shape)                          # a list has no shape
    assert boom.status == "incorrect" and "AttributeError" in boom.message


# ------------------------------------------------------------------ exercise 2: the stop's ratios
def _my_stop_ratios(t, gaps, desired, t_stop):
    err = np.abs(np.asarray(gaps) - desired)
    peaks = err[np.asarray(t) >= t_stop].max(axis=0)
    return peaks[1:] / peaks[:-1]


def test_exercise_gaps_are_a_late_chain_braking():
    g = ex.exercise_gaps()
    assert g.gaps.shape == (500, 5) and g.t.shape == (500,)
    e = g.gaps - g.desired
    stop = g.t >= g.t_stop
    assert np.abs(e[~stop]).max() > 1.5 * np.abs(e[stop]).max()      # the start leaves larger errors
    assert e[stop].min() < -0.04                                      # braking: they close in
    assert np.all(ex.stop_ratios(*g) > 1.0)                           # the old law amplifies the stop too
    for case in range(len(ex.GAP_CASES)):
        assert ex.exercise_gaps(case).gaps.shape[1] == ex.GAP_CASES[case][0]
    with pytest.raises(ValueError, match=r"^case"):
        ex.exercise_gaps(len(ex.GAP_CASES))


def test_stop_ratios_check():
    assert ex.check_stop_ratios(_my_stop_ratios).ok
    assert ex.check_stop_ratios(_todo).status == "not attempted"

    def ratios(p):
        return p[1:] / p[:-1]

    cases = {
        "signed": lambda t, g, d, ts: ratios((g - d)[t >= ts].max(axis=0)),
        "start window": lambda t, g, d, ts: ratios(np.abs(g - d).max(axis=0)),
        "gaps themselves": lambda t, g, d, ts: ratios(np.abs(g)[t >= ts].max(axis=0)),
        "upside down": lambda t, g, d, ts: 1 / ratios(np.abs(g - d)[t >= ts].max(axis=0)),
        "axis=0": lambda t, g, d, ts: ratios(np.abs(g - d)[t >= ts].max(axis=1)),
        "one per\nfollower": lambda t, g, d, ts: np.abs(g - d)[t >= ts].max(axis=0),
    }
    for words, wrong in cases.items():
        fb = ex.check_stop_ratios(wrong)
        assert fb.status == "incorrect" and words.split("\n")[0] in fb.message, (words, fb.message)
    def in_place(t, g, d, ts):                 # changes the array it was given: still right
        g -= d
        np.abs(g, out=g)
        return ratios(g[t >= ts].max(axis=0))

    assert ex.check_stop_ratios(in_place).ok
    notebook = _my_stop_ratios(*ex.exercise_gaps())
    hard = ex.check_stop_ratios(lambda t, g, d, ts: notebook)          # fitted to the notebook's array
    assert hard.status == "incorrect"
    odd = ex.check_stop_ratios(lambda t, g, d, ts: _my_stop_ratios(t, g, d, ts) * 1.1)
    assert odd.status == "incorrect" and "expected" in odd.message


# ------------------------------------------------------------------ exercise 3: |H| by hand
def _my_link_gain(kp, dt, omega, delay):
    z = np.exp(1j * omega * dt)
    G = kp * dt / (z - 1)
    return float(abs((z ** -delay + G) / (1 + G)))


def _gain(kp, dt, omega, delay, *, angle=None, sign=-1, ff=True, g_dt=True):
    z = np.exp(1j * (omega * dt if angle is None else angle))
    G = kp * (dt if g_dt else 1.0) / (z - 1)
    return float(abs(((z ** (sign * delay)) if ff else 0.0) + G) / abs(1 + G))


def test_link_gain_check():
    assert ex.check_link_gain(_my_link_gain).ok
    assert ex.check_link_gain(_todo).status == "not attempted"
    cases = {
        "hertz": lambda kp, dt, w, d: _gain(kp, dt, w, d, angle=2 * np.pi * w * dt),
        "missing from z": lambda kp, dt, w, d: _gain(kp, dt, w, d, angle=w),
        "wrong sign": lambda kp, dt, w, d: _gain(kp, dt, w, d, sign=+1),
        "feedforward is missing": lambda kp, dt, w, d: _gain(kp, dt, w, d, ff=False),
        "lost its dt": lambda kp, dt, w, d: _gain(kp, dt, w, d, g_dt=False),
        "decibels": lambda kp, dt, w, d: 20 * np.log10(_my_link_gain(kp, dt, w, d)),
        "complex": lambda kp, dt, w, d: (np.exp(-1j * w * dt * d) + kp * dt / (np.exp(1j * w * dt) - 1))
        / (1 + kp * dt / (np.exp(1j * w * dt) - 1)),
    }
    for words, wrong in cases.items():
        fb = ex.check_link_gain(wrong)
        assert fb.status == "incorrect" and words in fb.message, (words, fb.message)
    hard = ex.check_link_gain(lambda kp, dt, w, d: _my_link_gain(2.0, 0.1, 5.0, 1))
    assert hard.status == "incorrect"
    odd = ex.check_link_gain(lambda kp, dt, w, d: 1.0)
    assert odd.status == "incorrect" and "expected" in odd.message
    assert ex.check_link_gain(lambda kp, dt, w, d: "one").status == "incorrect"


# ------------------------------------------------------------------ exercise 4: the longest convoy
def _my_longest_convoy(first_peak, ratio, limit):
    return 1 + math.floor(math.log(limit / first_peak) / math.log(ratio))


def test_longest_convoy_by_hand():
    assert ex.longest_convoy(0.12, 1.05, 1.5) == 52          # the old law's numbers: 0.12 m * 1.05^51 < 1.5 m
    assert 0.12 * 1.05**51 <= 1.5 < 0.12 * 1.05**52
    assert ex.longest_convoy(1.0, 2.0, 4.5) == 3             # peaks 1, 2, 4 fit; 8 does not


def test_longest_convoy_check():
    assert ex.check_longest_convoy(_my_longest_convoy).ok
    assert ex.check_longest_convoy(_todo).status == "not attempted"
    cases = {
        "One short": lambda p, r, lim: math.floor(math.log(lim / p) / math.log(r)),
        "rounded up": lambda p, r, lim: 1 + math.ceil(math.log(lim / p) / math.log(r)),
        "linearly": lambda p, r, lim: 1 + math.floor((lim / p - 1) / (r - 1)),
        "inverted": lambda p, r, lim: 1 + math.floor(math.log(lim / p) / math.log(1 / r)),
    }
    for words, wrong in cases.items():
        fb = ex.check_longest_convoy(wrong)
        assert fb.status == "incorrect" and words in fb.message, (words, fb.message)
    assert ex.check_longest_convoy(lambda p, r, lim: 52).status == "incorrect"   # the notebook's answer
    odd = ex.check_longest_convoy(lambda p, r, lim: 7)
    assert odd.status == "incorrect" and "expected" in odd.message
    assert ex.check_longest_convoy(lambda p, r, lim: 1 / 0).status == "incorrect"


def test_the_widget_redraws_on_release():
    from lfteach import widgets

    box = widgets.interactive_figure(
        chain.chain_response, chain.draw_chain_response,
        {"kp": widgets.slider(1.0, 0.1, 3.0, 0.1, "K_p [1/s]"),
         "followers": widgets.int_slider(10, 1, 10, "followers")},
        show=False,
    )
    assert box.last_data.index.size == 10
    box.controls["followers"].value = 3                 # what releasing the slider does
    box.controls["kp"].value = 2.0
    assert box.last_data.index.tolist() == [1, 2, 3]
    assert box.last_data.peak_gain[1] == chain.linear_peak_gain(2.0, 0.1, 0.0, 0.3, DT)
