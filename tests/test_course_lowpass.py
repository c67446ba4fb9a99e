"""Notebook 07's library side: lfteach.lessons.lowpass and lfteach.exercises.lowpass.

References are independent: scipy.signal.lfilter, numpy.unwrap, closed forms.
"""

import math

import numpy as np
import pytest
from figure_labels import unlabelled_axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from scipy.signal import freqz, lfilter

from lfteach.angles import angle_diff, wrap_angle
from lfteach.exercises import lowpass as lowpass_checks
from lfteach.exercises.lowpass import (
    check_alpha_for_cutoff,
    check_angle_step,
    check_compass_filter,
    check_lowpass_step,
    check_sine_delay,
    compass_filter,
    sine_delay,
)
from lfteach.lessons import lowpass as les
from lfteach.lessons.lowpass import curve_demo, heading_demo, noise_gain, ramp_lag_steps, smoothing_vs_lag
from lfteach.lowpass import lowpass_angle_filter, lowpass_step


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


# ------------------------------------------------------------------ the figures
def test_the_smoothing_figure_marks_the_measured_noise_and_lag_with_every_axis_labelled():
    demo = smoothing_vs_lag(0.3, noise_std=0.2, seed=1)
    fig = Figure()
    les.draw_smoothing(demo, fig)
    assert unlabelled_axes(fig) == []
    ax_t, ax_a, ax_lag = fig.axes
    assert ax_t.get_ylabel() == "position [m]" and ax_lag.get_ylabel() == "lag [steps]"
    assert ax_a.lines[1].get_ydata()[0] == pytest.approx(demo.noise_std_out / 0.2)     # out / in
    assert ax_lag.lines[1].get_ydata()[0] == pytest.approx(demo.lag_steps)
    quiet = Figure()
    les.draw_smoothing(smoothing_vs_lag(0.3, noise_std=0.0), quiet)   # no noise: no noise marker
    assert len(quiet.axes[1].lines) == 1 and unlabelled_axes(quiet) == []


def test_the_curve_figure_boxes_the_zoom_and_labels_every_axis():
    curve = curve_demo(0.2, duration=20.0, seed=3)
    fig = Figure()
    les.draw_curve(curve, fig, zoom=(1.0, 3.0, 4.0, 7.0), alpha=0.2)
    assert unlabelled_axes(fig) == []
    ax_map, ax_zoom = fig.axes
    [box] = [p for p in ax_map.patches if isinstance(p, Rectangle)]
    assert box.get_xy() == (1.0, 4.0) and (box.get_width(), box.get_height()) == (2.0, 3.0)
    assert ax_zoom.get_xlim() == (1.0, 3.0) and ax_zoom.get_ylim() == (4.0, 7.0)
    assert ax_map.lines[2].get_label() == "filtered, α = 0.2"
    with pytest.raises(ValueError, match=r"^zoom"):
        les.draw_curve(curve, Figure(), zoom=(0.0, math.nan, 0.0, 1.0))


def test_the_heading_figure_does_not_draw_the_jump_at_pi_and_labels_every_axis():
    head = heading_demo(0.2, turn_rate=0.5, noise_std=0.05, seed=7)
    fig = Figure()
    les.draw_heading(head, fig)
    assert unlabelled_axes(fig) == []                 # the top axes shares the bottom one's time label
    ax_h, ax_e = fig.axes
    drawn = ax_h.lines[2].get_ydata()
    jumps = np.flatnonzero(np.abs(np.diff(head.circular)) > np.pi) + 1
    assert jumps.size and np.isnan(drawn[jumps]).all()
    assert np.count_nonzero(np.isnan(drawn)) == jumps.size
    assert ax_e.get_ylabel() == "angular error [rad]"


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


def _wrong_after(n, right, wrong):
    """A learner's function that is right on the check's first ``n`` cases and wrong from then on."""
    calls = []

    def fn(*args):
        calls.append(args)
        return right(*args) if len(calls) <= n else wrong(*args)

    return fn


def _args_text(args):
    from lfteach.exercises import format_value

    return ", ".join(format_value(a) for a in args)


# ------------------------------------------------------------------ Exercise 4: the delay of a sine


def _measured_delay(alpha, f, dt, periods=60):
    """The delay of a sine through Eq. (22), measured on a run: fit a sin + b cos to the settled output."""
    t = np.arange(round(periods / (f * dt))) * dt
    y = lfilter([alpha], [1.0, alpha - 1.0], np.sin(2 * np.pi * f * t))
    keep = t > t[-1] / 2                                    # the start-up transient has died out
    w = 2 * np.pi * f
    A = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep])])
    a, b = np.linalg.lstsq(A, y[keep], rcond=None)[0]       # y = g sin(w (t - tau)), a = g cos, b = -g sin
    return math.atan2(-b, a) / w


@pytest.mark.parametrize("alpha, f, dt", lowpass_checks._DELAY_CASES + [(0.3, 0.01, 0.1), (1.0, 1.0, 0.1)])
def test_sine_delay_is_the_phase_of_the_filter_and_the_delay_of_a_run(alpha, f, dt):
    _, H = freqz([alpha], [1.0, alpha - 1.0], worN=[f], fs=1 / dt)
    assert sine_delay(alpha, f, dt) == pytest.approx(-np.angle(H[0]) / (2 * np.pi * f), rel=1e-12, abs=1e-15)
    assert sine_delay(alpha, f, dt) == pytest.approx(_measured_delay(alpha, f, dt), rel=1e-6, abs=1e-12)
    # never more than the ramp lag, which it tends to for slow sines
    assert 0.0 <= sine_delay(alpha, f, dt) <= (1 - alpha) / alpha * dt + 1e-15
    assert sine_delay(alpha, 1e-6, dt) == pytest.approx((1 - alpha) / alpha * dt, rel=1e-6)


def _delay_freqz(alpha, f, dt):
    _, H = freqz([alpha], [1.0, alpha - 1.0], worN=[f], fs=1 / dt)
    return -np.angle(H[0]) / (2 * np.pi * f)


def _delay_by_hand(alpha, f, dt):
    H = alpha / (1 - (1 - alpha) * np.exp(-2j * np.pi * f * dt))
    return -np.angle(H) / (2 * np.pi * f)


# What a learner may write wrong, and the words the check must use for it.
_DELAY_WRONG = {
    "degrees": (lambda a, f, dt: -np.angle(
        freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0], deg=True) / (2 * np.pi * f),
        "Degrees instead of radians"),
    "divided by f": (lambda a, f, dt: -np.angle(
        freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0]) / f, "You divided the phase by f"),
    "phase lag": (lambda a, f, dt: -np.angle(freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0]),
                  "phase lag in radians, not a time"),
    "phase": (lambda a, f, dt: np.angle(freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0]),
              "phase of H itself"),
    "sign": (lambda a, f, dt: np.angle(freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0])
             / (2 * np.pi * f), "wrong sign"),
    "ramp lag": (lambda a, f, dt: (1 - a) / a * dt, "ramp lag"),
    # RC from alpha = dt / (RC + dt), then the circuit's phase atan(2 pi f RC)
    "RC circuit": (lambda a, f, dt: np.arctan(2 * np.pi * f * dt * (1 - a) / a) / (2 * np.pi * f),
                   "analogue RC circuit"),
    "freqz without fs": (lambda a, f, dt: -np.angle(freqz([a], [1.0, a - 1.0], worN=[f])[1][0])
                         / (2 * np.pi * f), "without fs"),
}


def test_check_sine_delay_passes_the_solution_and_is_kind_to_the_placeholder():
    for fn in (sine_delay, _delay_freqz, _delay_by_hand):
        fb = check_sine_delay(fn)
        assert fb.ok, fb
        assert "ramp lag of 0.4 s" in fb.message
    assert check_sine_delay(_todo).status == "not attempted"
    assert check_sine_delay(lambda a, f, dt: None).status == "not attempted"
    assert check_sine_delay(None).status == "not attempted"


@pytest.mark.parametrize("mistake", list(_DELAY_WRONG))
def test_check_sine_delay_names_each_mistake_on_every_case(mistake):
    wrong, words = _DELAY_WRONG[mistake]
    fb = check_sine_delay(wrong)
    assert fb.status == "incorrect" and words in fb.message, fb
    # not only on the first case: right on the first n cases, wrong from case n on
    named = 0
    for n, args in enumerate(lowpass_checks._DELAY_CASES):
        fb = check_sine_delay(_wrong_after(n, _delay_freqz, wrong))
        assert fb.status == "incorrect", (n, fb)
        assert _args_text(args) in fb.message, (n, fb)
        named += words in fb.message
    assert named >= 3, (mistake, named)


def test_check_sine_delay_without_a_known_mistake_and_odd_answers():
    fb = check_sine_delay(lambda a, f, dt: 0.1)
    assert fb.status == "incorrect"
    assert "(0.2, 0.5, 0.1)" in fb.message and "0.255274" in fb.message and "0.1" in fb.message
    assert "-phase / (2 pi f)" in fb.message                 # what to compute, when no mistake is known
    fb = check_sine_delay(lambda a, f, dt: freqz([a], [1.0, a - 1.0], worN=[f], fs=1 / dt)[1][0])   # H itself
    assert fb.status == "incorrect" and "complex" in fb.message and "np.angle" in fb.message
    fb = check_sine_delay(lambda a, f, dt: np.array([_delay_freqz(a, f, dt)]))   # H not indexed: shape (1,)
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = check_sine_delay(lambda a, f, dt: "late")
    assert fb.status == "incorrect"
    fb = check_sine_delay(lambda a, f, dt: 1 / 0)
    assert fb.status == "incorrect" and "ZeroDivisionError" in fb.message


# ------------------------------------------------------------------ Exercise 5: a compass in degrees


def test_compass_filter_is_the_library_filter_in_degrees():
    for headings, alpha in lowpass_checks._COMPASS_CASES:
        ref = np.degrees(lowpass_angle_filter(np.radians(headings), alpha)) % 360.0
        got = compass_filter(headings, alpha)
        assert np.all((got >= 0.0) & (got < 360.0))
        assert np.allclose((got - ref + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
        # no output within 0.1 degree of the cut, so an exact comparison is fair to every right answer
        assert np.min(np.minimum(got, 360.0 - got)) > 0.1
    assert compass_filter([350.0, 10.0, 10.0], 0.5).tolist() == pytest.approx([350.0, 0.0, 5.0])
    # the cases cross north both ways and pass south
    first = lowpass_checks._COMPASS_CASES[0][0]
    assert np.any(np.diff(first) < -300) and np.any(np.diff(first) > 300)


def _compass_degrees(h, a):
    out = np.empty(len(h))
    out[0] = h[0] % 360
    for k in range(1, len(h)):
        out[k] = (out[k - 1] + a * ((h[k] - out[k - 1] + 180) % 360 - 180)) % 360
    return out


def _compass_via_radians(h, a):
    return np.degrees(lowpass_angle_filter(np.radians(h), a)) % 360


def _compass_unwrap(h, a):
    return lfilter([a], [1.0, a - 1.0], np.unwrap(h, period=360), zi=[(1 - a) * h[0]])[0] % 360


def _compass_loop(h, a, diff, wrap, first=lambda x: x):
    out = np.empty(len(h))
    out[0] = first(h[0])
    for k in range(1, len(h)):
        out[k] = wrap(out[k - 1] + a * diff(h[k], out[k - 1]))
    return out


_COMPASS_WRONG = {
    "plain numbers": (lambda h, a: _compass_loop(h, a, lambda x, p: x - p, lambda v: v), "plain numbers"),
    "[-180, 180)": (lambda h, a: (_compass_degrees(h, a) + 180) % 360 - 180, "wrong range"),
    "no final wrap": (lambda h, a: _compass_loop(h, a, lambda x, p: (x - p + 180) % 360 - 180, lambda v: v),
                      "left [0, 360)"),
    "radians": (lambda h, a: lowpass_angle_filter(np.radians(h), a) % (2 * np.pi), "converted to radians"),
    "radians in [-pi, pi)": (lambda h, a: lowpass_angle_filter(np.radians(h), a), "radians in [-pi, pi)"),
    "radian tools on degrees": (lambda h, a: _compass_loop(h, a, angle_diff, wrap_angle, wrap_angle),
                                "work in RADIANS"),
    "np.unwrap without period": (
        lambda h, a: lfilter([a], [1.0, a - 1.0], np.unwrap(h), zi=[(1 - a) * np.unwrap(h)[0]])[0] % 360,
        "np.unwrap assumes radians"),
    "weights swapped": (lambda h, a: _compass_degrees(h, 1 - a), "swapped"),
    "started from 0": (lambda h, a: _compass_loop(h, a, lambda x, p: (x - p + 180) % 360 - 180,
                                                  lambda v: v % 360,
                                                  first=lambda x: (a * ((x + 180) % 360 - 180)) % 360),
                       "started from 0 degrees"),
}


def test_check_compass_filter_passes_the_solution_and_is_kind_to_the_placeholder():
    for fn in (compass_filter, _compass_degrees, _compass_via_radians, _compass_unwrap):
        fb = check_compass_filter(fn)
        assert fb.ok, fb
    assert check_compass_filter(_todo).status == "not attempted"
    assert check_compass_filter(lambda h, a: None).status == "not attempted"


@pytest.mark.parametrize("mistake", list(_COMPASS_WRONG))
def test_check_compass_filter_names_each_mistake_on_more_than_one_case(mistake):
    wrong, words = _COMPASS_WRONG[mistake]
    fb = check_compass_filter(wrong)
    assert fb.status == "incorrect" and words in fb.message, fb
    named = 0
    for n, (h, a) in enumerate(lowpass_checks._COMPASS_CASES):
        if np.allclose(wrong(h, a), compass_filter(h, a), atol=1e-6):
            continue                                 # this mistake does no harm on this case
        fb = check_compass_filter(_wrong_after(n, compass_filter, wrong))
        assert fb.status == "incorrect", (n, fb)
        named += words in fb.message
    assert named >= 2, (mistake, named)


def test_check_compass_filter_without_a_known_mistake_and_odd_answers():
    fb = check_compass_filter(lambda h, a: np.full(len(h), 90.0))
    assert fb.status == "incorrect"
    assert "[350., 355.," in fb.message                      # the case ...
    assert "350" in fb.message and "90" in fb.message        # ... expected and got
    assert "entry by entry" in fb.message                    # how to find the step that goes wrong
    fb = check_compass_filter(lambda h, a: _compass_degrees(h, a)[1:])
    assert fb.status == "incorrect" and "shape" in fb.message
    fb = check_compass_filter(lambda h, a: h.append(0))
    assert fb.status == "incorrect" and "AttributeError" in fb.message
