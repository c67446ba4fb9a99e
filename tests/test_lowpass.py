"""Tests for lfteach.lowpass: Eq. (22) against scipy.signal, on the line and on the circle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from lfteach.angles import angle_diff, wrap_angle
from lfteach.lowpass import (
    lowpass_alpha,
    lowpass_angle_filter,
    lowpass_angle_step,
    lowpass_filter,
    lowpass_pose_step,
    lowpass_step,
)

ALPHAS = [0.05, 0.3, 0.9, 1.0]


# --- scipy.signal.lfilter as the independent reference --------------------------------


@pytest.mark.parametrize("alpha", ALPHAS)
def test_initial_zero_equals_lfilter(alpha):
    rng = np.random.default_rng(1)
    xs = rng.normal(size=(300, 3))
    expected = signal.lfilter([alpha], [1.0, alpha - 1.0], xs, axis=0)
    np.testing.assert_allclose(lowpass_filter(xs, alpha, initial=0.0), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_initial_value_equals_lfilter_with_state(alpha):
    rng = np.random.default_rng(2)
    xs = rng.normal(size=(200, 2))
    initial = np.array([5.0, -3.0])
    # direct form II transposed: y[0] = b0 x[0] + z0 with z0 = -a1 * y[-1]
    zi = ((1.0 - alpha) * initial)[np.newaxis, :]
    expected, _ = signal.lfilter([alpha], [1.0, alpha - 1.0], xs, axis=0, zi=zi)
    np.testing.assert_allclose(lowpass_filter(xs, alpha, initial=initial), expected, atol=1e-12)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_first_sample_start_equals_lfilter_steady_state(alpha):
    rng = np.random.default_rng(3)
    xs = rng.normal(loc=4.0, size=250)
    b, a = [alpha], [1.0, alpha - 1.0]
    # lfilter_zi is the state of a filter that has settled on a unit input
    expected, _ = signal.lfilter(b, a, xs, zi=signal.lfilter_zi(b, a) * xs[0])
    out = lowpass_filter(xs, alpha)
    assert out[0] == xs[0]
    np.testing.assert_allclose(out, expected, atol=1e-12)


def test_step_matches_filter_and_broadcasts():
    rng = np.random.default_rng(4)
    xs = rng.normal(size=(50, 4))
    alpha = np.array([0.1, 0.4, 0.7, 1.0])
    prev = xs[0]
    for k in range(1, len(xs)):
        prev = lowpass_step(prev, xs[k], alpha)
    np.testing.assert_allclose(prev, lowpass_filter(xs, alpha)[-1], atol=1e-14)
    # per-component alpha: each column is its own scipy filter
    for j, a in enumerate(alpha):
        ref, _ = signal.lfilter([a], [1, a - 1], xs[:, j], zi=[(1 - a) * xs[0, j]])
        np.testing.assert_allclose(lowpass_filter(xs, alpha)[:, j], ref, atol=1e-12)


def test_scalar_step_returns_python_float():
    out = lowpass_step(1.0, 2.0, 0.5)
    assert type(out) is float and out == 1.5
    assert type(lowpass_angle_step(0.0, 1.0, 0.5)) is float


# --- physical invariants ------------------------------------------------------------------


@pytest.mark.parametrize("alpha", ALPHAS)
def test_constant_input_is_a_fixed_point(alpha):
    c = -3.7
    np.testing.assert_allclose(lowpass_filter(np.full(100, c), alpha), c, rtol=1e-15)
    np.testing.assert_allclose(lowpass_filter(np.full(100, c), alpha, initial=c), c, rtol=1e-15)
    assert lowpass_step(c, c, alpha) == pytest.approx(c, rel=1e-15)


@pytest.mark.parametrize("alpha", [0.02, 0.25, 0.6])
def test_step_response(alpha):
    k = np.arange(1, 61)
    out = lowpass_filter(np.ones(60), alpha, initial=0.0)
    np.testing.assert_allclose(out, 1.0 - (1.0 - alpha) ** k, atol=1e-12)


def test_alpha_one_is_the_identity():
    rng = np.random.default_rng(5)
    xs = rng.normal(scale=10.0, size=(40, 3))
    np.testing.assert_array_equal(lowpass_filter(xs, 1.0, initial=np.ones(3)), xs)
    np.testing.assert_array_equal(lowpass_filter(xs, 1.0), xs)
    np.testing.assert_array_equal(lowpass_step(xs[:-1], xs[1:], 1.0), xs[1:])
    thetas = rng.uniform(-10.0, 10.0, size=40)
    np.testing.assert_allclose(
        angle_diff(lowpass_angle_filter(thetas, 1.0), thetas), 0.0, atol=1e-12
    )


def test_lowpass_alpha_formula_and_range():
    dt, f_c = 0.1, 1.0
    RC = 1.0 / (2.0 * math.pi * f_c)
    assert lowpass_alpha(f_c, dt) == pytest.approx(dt / (RC + dt), rel=1e-15)
    assert type(lowpass_alpha(f_c, dt)) is float
    # alpha is always in (0, 1), growing with the cutoff and with the step
    assert 0.0 < lowpass_alpha(1e-3, 1e-3) < lowpass_alpha(1.0, 1e-3) < lowpass_alpha(1.0, 1.0) < 1


@pytest.mark.parametrize("f_c", [0.2, 1.0, 5.0])
def test_gain_at_cutoff_from_transfer_function(f_c):
    dt = 1e-4  # f_c * dt << 1: the discrete filter behaves like the RC circuit
    alpha = lowpass_alpha(f_c, dt)
    _, h = signal.freqz([alpha], [1.0, alpha - 1.0], worN=[f_c], fs=1.0 / dt)
    assert abs(h[0]) == pytest.approx(1.0 / math.sqrt(2.0), abs=2e-3)


def test_gain_at_cutoff_from_a_sine_run():
    f_c, dt = 1.0, 1e-3
    alpha = lowpass_alpha(f_c, dt)
    t = np.arange(0.0, 12.0, dt)
    out = lowpass_filter(np.sin(2 * np.pi * f_c * t), alpha, initial=0.0)
    # the transient decays with RC = 0.16 s; fit the last 10 periods to a sine and a cosine
    keep = t >= 2.0
    basis = np.column_stack([np.sin(2 * np.pi * f_c * t[keep]), np.cos(2 * np.pi * f_c * t[keep])])
    coef, *_ = np.linalg.lstsq(basis, out[keep], rcond=None)
    gain = math.hypot(*coef)
    assert gain == pytest.approx(1.0 / math.sqrt(2.0), abs=5e-3)
    # and the phase lag of a first-order filter at its cutoff is 45 degrees
    assert math.atan2(-coef[1], coef[0]) == pytest.approx(math.pi / 4, abs=1e-2)


# --- headings on the circle ------------------------------------------------------------------


def _heading_across_pi(rng, n=200):
    """A heading that turns slowly through +/-pi, with noise, as a wrapped series."""
    unwrapped = np.linspace(2.6, 3.7, n) + rng.normal(scale=0.05, size=n)
    return unwrapped, wrap_angle(unwrapped)


def test_heading_across_pi_has_no_jump_and_stays_wrapped():
    rng = np.random.default_rng(6)
    _, thetas = _heading_across_pi(rng)
    assert np.abs(np.diff(thetas)).max() > 6.0  # the raw numbers do jump
    out = lowpass_angle_filter(thetas, 0.2)
    assert (out >= -np.pi).all() and (out < np.pi).all()
    assert np.abs(angle_diff(out[1:], out[:-1])).max() < 0.1
    # the filtered heading follows the raw one on the circle (a lag, not a detour)
    assert np.abs(angle_diff(out, thetas)).max() < 0.4
    # filtering the raw number instead swings far off near the cut
    naive = lowpass_filter(thetas, 0.2)
    assert np.abs(angle_diff(naive, thetas)).max() > 2.0


@pytest.mark.parametrize("initial", [None, -3.0])
def test_heading_filter_equals_linear_filter_on_unwrapped_angles(initial):
    rng = np.random.default_rng(7)
    unwrapped, thetas = _heading_across_pi(rng)
    alpha = 0.3
    if initial is None:
        ref, _ = signal.lfilter([alpha], [1, alpha - 1], unwrapped, zi=[(1 - alpha) * unwrapped[0]])
    else:
        # -3.0 rad is 2 pi - 3.0 = 3.28 rad on the unwrapped branch near the start (2.6 rad)
        start = initial + 2 * np.pi
        ref, _ = signal.lfilter([alpha], [1, alpha - 1], unwrapped, zi=[(1 - alpha) * start])
    out = lowpass_angle_filter(thetas, alpha, initial=initial)
    np.testing.assert_allclose(angle_diff(out, wrap_angle(ref)), 0.0, atol=1e-12)


def test_angle_step_takes_the_short_way():
    # 3.0 rad and -3.0 rad are 0.28 rad apart through +/-pi
    out = lowpass_angle_step(3.0, -3.0, 0.25)
    assert out == pytest.approx(3.0 + 0.25 * (2 * np.pi - 6.0), abs=1e-12)
    # batch
    prev = np.array([3.0, -3.0, 0.0])
    new = np.array([-3.0, 3.0, 1.0])
    np.testing.assert_allclose(
        lowpass_angle_step(prev, new, 0.5),
        wrap_angle(prev + 0.5 * np.array([2 * np.pi - 6.0, 6.0 - 2 * np.pi, 1.0])),
        atol=1e-12,
    )


def test_pose_step_is_linear_on_position_and_circular_on_heading():
    rng = np.random.default_rng(8)
    prev = np.column_stack([rng.normal(size=(5, 2)), rng.uniform(-np.pi, np.pi, 5)])
    pose = np.column_stack([rng.normal(size=(5, 2)), rng.uniform(-np.pi, np.pi, 5)])
    alpha = np.linspace(0.1, 1.0, 5)
    out = lowpass_pose_step(prev, pose, alpha)
    assert out.shape == (5, 3)
    np.testing.assert_allclose(
        out[:, :2], alpha[:, None] * pose[:, :2] + (1 - alpha[:, None]) * prev[:, :2], atol=1e-15
    )
    for b in range(5):
        assert out[b, 2] == pytest.approx(lowpass_angle_step(prev[b, 2], pose[b, 2], alpha[b]))
    assert ((out[:, 2] >= -np.pi) & (out[:, 2] < np.pi)).all()
    # one pose against a batch
    single = lowpass_pose_step(prev[0], pose, 0.5)
    assert single.shape == (5, 3)
    with pytest.raises(ValueError, match=r"^pose"):
        lowpass_pose_step(prev, pose[:, :2], 0.5)


# --- bad input, missing data ---------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.5, math.nan, math.inf, "a", True, [0.5, 0.0]])
def test_bad_alpha_is_rejected(alpha):
    for call in (
        lambda: lowpass_step(0.0, 1.0, alpha),
        lambda: lowpass_filter([1.0, 2.0], alpha),
        lambda: lowpass_angle_step(0.0, 1.0, alpha),
        lambda: lowpass_angle_filter([1.0, 2.0], alpha),
        lambda: lowpass_pose_step([0, 0, 0], [1, 1, 1], alpha),
    ):
        with pytest.raises(ValueError, match=r"^alpha"):
            call()


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, None])
def test_bad_cutoff_or_dt_is_rejected(bad):
    with pytest.raises(ValueError, match=r"^cutoff_hz"):
        lowpass_alpha(bad, 0.1)
    with pytest.raises(ValueError, match=r"^dt"):
        lowpass_alpha(1.0, bad)


def test_scalar_series_is_rejected():
    with pytest.raises(ValueError, match=r"^xs"):
        lowpass_filter(1.0, 0.5)
    with pytest.raises(ValueError, match=r"^thetas"):
        lowpass_angle_filter(1.0, 0.5)


def test_empty_series():
    assert lowpass_filter(np.empty((0, 3)), 0.5).shape == (0, 3)
    assert lowpass_angle_filter([], 0.5).shape == (0,)


def test_nan_propagates_and_is_not_hidden():
    xs = np.array([1.0, 2.0, np.nan, 3.0, 4.0])
    out = lowpass_filter(xs, 0.5)
    assert np.isfinite(out[:2]).all()
    assert np.isnan(out[2:]).all()  # the filter remembers the missing sample
    assert math.isnan(lowpass_step(1.0, math.nan, 0.5))
    assert math.isnan(lowpass_step(math.nan, 1.0, 0.5))
    # an infinite sample does not come out finite either (and raises no warning)
    assert not np.isfinite(lowpass_filter([1.0, math.inf, 1.0, -math.inf, 1.0], 0.5)[1:]).any()
    assert not np.isfinite(lowpass_filter([1.0, math.inf, 1.0], 1.0)[1])
    # headings: NaN and inf give NaN, still without a warning
    th = lowpass_angle_filter([0.1, np.nan, 0.2, np.inf], 0.5)
    assert np.isfinite(th[0]) and np.isnan(th[1:]).all()
    assert math.isnan(lowpass_angle_step(0.0, math.inf, 0.5))
    pose = lowpass_pose_step([0.0, 0.0, 0.0], [np.nan, 1.0, np.nan], 0.5)
    assert np.isnan(pose[0]) and pose[1] == 0.5 and np.isnan(pose[2])


def test_pose_batch_row_equals_the_pose_alone(rng, poses):
    """Row ``i`` of a batch (one alpha per row) equals the call on pose ``i`` alone, as an array, a list
    or a tuple: the same numbers, bit for bit, NaN and inf included."""
    raw = poses + rng.normal(0.0, [0.3, 0.3, 0.5], poses.shape)
    raw[::25, 2] += 4 * np.pi  # an unwrapped heading
    raw[3, 0], raw[7, 2], raw[11, 1] = np.nan, np.inf, -np.inf
    alphas = rng.uniform(0.01, 1.0, len(poses))
    alphas[::10] = 1.0
    batch = lowpass_pose_step(poses, raw, alphas)
    assert batch.shape == poses.shape
    for i, (prev, new, alpha) in enumerate(zip(poses, raw, alphas, strict=True)):
        alpha = float(alpha)
        one = lowpass_pose_step(prev, new, alpha)
        assert one.shape == (3,) and one.dtype == np.float64
        np.testing.assert_array_equal(one, batch[i])
        np.testing.assert_array_equal(lowpass_pose_step(prev.tolist(), tuple(new), alpha), batch[i])
        assert not np.isfinite(one[2]) or -np.pi <= one[2] < np.pi


def test_pose_step_float_alpha_equals_an_alpha_per_pose(rng, poses):
    """One float alpha for a batch equals the same alpha given per pose, on (runs, robots, 3) and on a
    transposed view (how the Monte Carlo batch holds its estimates), NaN and inf included."""
    prev = np.stack([poses, poses[::-1]], axis=1)  # (n, 2, 3): runs x robots
    new = prev + rng.normal(0.0, [0.3, 0.3, 0.5], prev.shape)
    new[::7, 0, 2] += 4 * np.pi
    new[3, 1, 0], new[5, 0, 2], new[9, 1, 1] = np.nan, np.inf, -np.inf
    for alpha in (0.05, 0.5, 1.0):
        out = lowpass_pose_step(prev, new, alpha)
        np.testing.assert_array_equal(out, lowpass_pose_step(prev, new, np.full(prev.shape[:-1], alpha)))
        np.testing.assert_array_equal(out[4, 1], lowpass_pose_step(prev[4, 1], new[4, 1], alpha))
        view = np.ascontiguousarray(new.transpose(2, 1, 0)).transpose(2, 1, 0)
        np.testing.assert_array_equal(lowpass_pose_step(prev, view, alpha), out)
