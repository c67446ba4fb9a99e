"""Notebook 07's library side: lfteach.lessons.lowpass and lfteach.exercises.lowpass.

References are independent: scipy.signal.lfilter, numpy.unwrap, closed forms.
"""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from lfteach.angles import angle_diff, wrap_angle
from lfteach.exercises.lowpass import check_alpha_for_cutoff, check_angle_step, check_lowpass_step
from lfteach.lessons.lowpass import curve_demo, heading_demo, noise_gain, ramp_lag_steps, smoothing_vs_lag
from lfteach.lowpass import lowpass_step


def _ema(xs, alpha):
    """Eq. (22) started on the first sample, by scipy: y0 = x0 needs zi = (1 - alpha) x0."""
    xs = np.asarray(xs, dtype=float)
    y, _ = lfilter([alpha], [1.0, alpha - 1.0], xs, zi=[(1.0 - alpha) * xs[0]])
    return y


# ------------------------------------------------------------------ noise_gain, ramp_lag_steps


@pytest.mark.parametrize("alpha", [0.02, 0.1, 0.37, 0.8, 1.0])
def test_noise_gain_is_the_root_of_the_summed_squared_impulse_response(alpha):
    impulse = np.zeros(4000)
    impulse[0] = 1.0
    h = lfilter([alpha], [1.0, alpha - 1.0], impulse)
    assert noise_gain(alpha) == pytest.approx(math.sqrt((h**2).sum()), rel=1e-9)


def test_noise_gain_and_lag_take_arrays_and_reject_bad_alpha():
    alphas = np.array([0.1, 0.5, 1.0])
    assert noise_gain(alphas).shape == (3,)
    assert np.allclose(ramp_lag_steps(alphas), [9.0, 1.0, 0.0])
    assert isinstance(noise_gain(0.5), float) and isinstance(ramp_lag_steps(0.5), float)
    for bad in (0.0, -0.1, 1.5, math.nan, "a"):
        with pytest.raises(ValueError, match=r"^alpha"):
            noise_gain(bad)
        with pytest.raises(ValueError, match=r"^alpha"):
            ramp_lag_steps(bad)


@pytest.mark.parametrize("alpha", [0.05, 0.2, 0.6])
def test_ramp_lag_matches_scipy_on_a_long_ramp(alpha):
    k = np.arange(3000, dtype=float)
    y = lfilter([alpha], [1.0, alpha - 1.0], k)   # from rest
    assert k[-1] - y[-1] == pytest.approx(ramp_lag_steps(alpha), rel=1e-9)


# ------------------------------------------------------------------ smoothing_vs_lag


def test_smoothing_demo_signal_and_filter():
    demo = smoothing_vs_lag(0.3, noise_std=0.2, speed=1.5, dt=0.1, duration=20.0, start=4.0, seed=3)
    assert demo.ts.shape == (201,)
    assert np.allclose(np.diff(demo.ts), 0.1)
    # standing still, then 1.5 m/s
    assert np.all(demo.truth[demo.ts <= 4.0 + 1e-9] == 0.0)
    assert demo.truth[-1] == pytest.approx(1.5 * 16.0)
    assert np.allclose(demo.filtered, _ema(demo.samples, 0.3), atol=1e-12)
    assert demo.alpha == 0.3


def test_smoothing_demo_measures_the_lag_and_noise_of_the_theory():
    demo = smoothing_vs_lag(0.2, noise_std=0.5, duration=400.0, start=5.0, seed=11)
    assert demo.lag_steps == pytest.approx(4.0, abs=1e-6)
    assert demo.lag_steps_theory == pytest.approx(4.0)
    assert demo.noise_std_theory == pytest.approx(0.5 * math.sqrt(0.2 / 1.8))
    assert demo.noise_std_out == pytest.approx(demo.noise_std_theory, rel=0.1)
    # the noise that went in has the requested std
    assert np.std(demo.samples - demo.truth) == pytest.approx(0.5, rel=0.05)


def test_smoothing_demo_without_noise_and_alpha_one():
    quiet = smoothing_vs_lag(0.1, noise_std=0.0)
    assert quiet.noise_std_out == 0.0
    raw = smoothing_vs_lag(1.0, seed=2)
    assert np.array_equal(raw.filtered, raw.samples)
    assert raw.lag_steps == pytest.approx(0.0, abs=1e-9)


def test_smoothing_demo_is_deterministic_and_seeded():
    a, b = smoothing_vs_lag(0.2, seed=5), smoothing_vs_lag(0.2, seed=5)
    assert np.array_equal(a.samples, b.samples)
    assert not np.array_equal(a.samples, smoothing_vs_lag(0.2, seed=6).samples)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"alpha": 0.0}, "alpha"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"speed": 0.0}, "speed"),
        ({"dt": -0.1}, "dt"),
        ({"duration": math.inf}, "duration"),
        ({"start": 50.0}, "start"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_smoothing_demo_rejects_bad_input_by_name(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        smoothing_vs_lag(**kwargs)


# ------------------------------------------------------------------ curve_demo


def test_curve_demo_geometry_and_filter():
    demo = curve_demo(0.25, radius=8.0, speed=1.2, dt=0.1, noise_std=0.3, duration=20.0,
                      center=(10.0, 20.0), seed=4)
    r = np.hypot(demo.truth[:, 0] - 10.0, demo.truth[:, 1] - 20.0)
    assert np.allclose(r, 8.0)
    assert demo.truth[0] == pytest.approx([10.0, 12.0])           # the lowest point
    step = np.hypot(*np.diff(demo.truth, axis=0).T)
    chord = 2 * 8.0 * math.sin(1.2 * 0.1 / (2 * 8.0))
    assert np.allclose(step, chord)
    assert demo.truth[1, 0] > demo.truth[0, 0]                     # counter-clockwise: +x first
    for axis in (0, 1):
        assert np.allclose(demo.filtered[:, axis], _ema(demo.noisy[:, axis], 0.25), atol=1e-12)


def test_curve_demo_filter_smooths_the_track_and_trails_the_truth():
    demo = curve_demo(0.2, noise_std=0.3, duration=200.0, seed=9)
    assert demo.offtrack_filtered < 0.5 * demo.offtrack_noisy
    # along the track the filter is about lag x speed x dt behind
    assert demo.behind_m == pytest.approx(ramp_lag_steps(0.2) * 1.0 * 0.1, rel=0.1)
    noiseless = curve_demo(0.5, noise_std=0.0)
    assert noiseless.rms_noisy == 0.0 and noiseless.offtrack_noisy == pytest.approx(0.0, abs=1e-12)
    assert noiseless.behind_m == pytest.approx(0.1, rel=0.05)
    # a very small alpha on a curve also cuts inside the circle (offtrack grows again)
    assert curve_demo(0.03, noise_std=0.0).offtrack_filtered > 0.1


def test_curve_demo_rejects_bad_input_by_name():
    with pytest.raises(ValueError, match=r"^radius"):
        curve_demo(radius=0.0)
    with pytest.raises(ValueError, match=r"^center"):
        curve_demo(center=(1.0, math.nan))
    with pytest.raises(ValueError, match=r"^noise_std"):
        curve_demo(noise_std=-0.1)


# ------------------------------------------------------------------ heading_demo


def test_heading_demo_filters_match_independent_references():
    demo = heading_demo(0.3, turn_rate=0.6, noise_std=0.05, duration=25.0, initial=1.0, seed=8)
    assert np.all((demo.samples >= -np.pi) & (demo.samples < np.pi))
    assert np.allclose(demo.truth, wrap_angle(1.0 + 0.6 * demo.ts))
    # naive: Eq. (22) on the wrapped numbers
    assert np.allclose(demo.naive, _ema(demo.samples, 0.3), atol=1e-12)
    # circular: filter the unwrapped angle, wrap afterwards (steps are far below pi)
    ref = wrap_angle(_ema(np.unwrap(demo.samples), 0.3))
    assert np.allclose(angle_diff(demo.circular, ref), 0.0, atol=1e-9)
    assert np.allclose(demo.error_naive, angle_diff(demo.naive, demo.truth))


def test_heading_demo_shows_the_naive_failure_across_pi():
    demo = heading_demo(0.2, seed=1)
    crossings = np.flatnonzero(np.abs(np.diff(demo.truth)) > np.pi)
    assert len(crossings) == 2
    assert np.abs(demo.error_naive).max() > 3.0
    # circular error: noise plus the lag of a turning heading, turn_rate dt (1 - a) / a = 0.2 rad
    assert np.abs(demo.error_circular).max() < 0.4
    assert np.mean(demo.error_circular[50:]) == pytest.approx(-0.5 * 0.1 * 4.0, abs=0.03)


def test_heading_demo_agrees_away_from_the_cut():
    demo = heading_demo(0.4, turn_rate=0.0, initial=0.5, noise_std=0.1, seed=2)
    assert np.allclose(demo.naive, demo.circular, atol=1e-12)


# ------------------------------------------------------------------ exercise checks


def _todo(*args):
    raise NotImplementedError


def test_check_lowpass_step():
    assert check_lowpass_step(lowpass_step).ok
    assert check_lowpass_step(lambda p, x, a: np.asarray(p) + np.asarray(a) * (np.asarray(x) - p)).ok
    fb = check_lowpass_step(lambda p, x, a: a * p + (1 - a) * np.asarray(x))
    assert fb.status == "incorrect" and "weights are swapped" in fb.message
    fb = check_lowpass_step(lambda p, x, a: a * np.asarray(x))
    assert fb.status == "incorrect" and "(1 - alpha) * previous term is missing" in fb.message
    fb = check_lowpass_step(lambda p, x, a: (1 - a) * np.asarray(p))
    assert "alpha * x term is missing" in fb.message
    assert check_lowpass_step(_todo).status == "not attempted"
    assert check_lowpass_step(lambda p, x, a: None).status == "not attempted"
    fb = check_lowpass_step(lambda p, x, a: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


def test_check_angle_step():
    def mine(p, t, a):
        p = np.asarray(p, dtype=float)
        d = (np.asarray(t) - p + np.pi) % (2 * np.pi) - np.pi
        return (p + a * d + np.pi) % (2 * np.pi) - np.pi

    assert check_angle_step(mine).ok
    fb = check_angle_step(lambda p, t, a: a * np.asarray(t) + (1 - a) * np.asarray(p))
    assert fb.status == "incorrect" and "plain numbers" in fb.message and "angle_diff" in fb.message
    fb = check_angle_step(lambda p, t, a: p + a * angle_diff(t, p))
    assert fb.status == "incorrect" and "wrong range" in fb.message
    fb = check_angle_step(lambda p, t, a: wrap_angle(p - a * angle_diff(t, p)))
    assert fb.status == "incorrect" and "wrong way" in fb.message
    assert check_angle_step(_todo).status == "not attempted"


def test_check_alpha_for_cutoff():
    exact = 0.1 / (1 / (2 * math.pi * 0.5) + 0.1)
    assert check_alpha_for_cutoff(exact).ok
    assert check_alpha_for_cutoff(0.239).ok                     # rounded
    fb = check_alpha_for_cutoff(0.1 / (2.0 + 0.1))
    assert fb.status == "incorrect" and "2 pi" in fb.message
    fb = check_alpha_for_cutoff(1 - exact)
    assert fb.status == "incorrect" and "1 - alpha" in fb.message
    fb = check_alpha_for_cutoff(2 * math.pi * 0.5 * 0.1)
    assert fb.status == "incorrect" and "approximation" in fb.message and "31 %" in fb.message
    fb = check_alpha_for_cutoff(0.5)
    assert fb.status == "incorrect" and "RC = 1 / (2 pi f_c)" in fb.message
    assert check_alpha_for_cutoff(None).status == "not attempted"
    assert check_alpha_for_cutoff("a lot").status == "incorrect"
    # other numbers of the exercise
    assert check_alpha_for_cutoff(0.1 / (1 / (2 * math.pi * 2.0) + 0.1), cutoff_hz=2.0).ok
