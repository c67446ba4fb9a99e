"""wrap_angle / angle_diff: the one place angles are wrapped (reliability case 3)."""

import math

import numpy as np
import pytest

from lfteach.angles import angle_diff, wrap_angle


def test_wrap_range_and_equivalence(rng):
    a = rng.uniform(-1e4, 1e4, 100_000)
    w = wrap_angle(a)
    assert ((w >= -np.pi) & (w < np.pi)).all()
    # same point on the circle
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-9)


def test_half_open_interval_edges():
    assert wrap_angle(np.pi) == -np.pi
    assert wrap_angle(-np.pi) == -np.pi
    # a tiny negative angle + pi rounds to 2 pi inside np.mod: must still land below pi
    for a in (-1e-17, -1e-300, -np.pi - 1e-16):
        assert -np.pi <= wrap_angle(a) < np.pi
        assert -np.pi <= wrap_angle(np.array([a]))[0] < np.pi


def test_scalar_and_array_paths_agree(rng):
    a = np.concatenate([rng.uniform(-50, 50, 2000), [np.pi, -np.pi, 0.0, 3 * np.pi, -1e-17]])
    arr = wrap_angle(a)
    for ai, wi in zip(a, arr, strict=True):
        assert wrap_angle(float(ai)) == wi
    assert isinstance(wrap_angle(1.0), float)
    assert isinstance(wrap_angle(np.float64(1.0)), float)


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_non_finite_gives_nan_without_hanging_or_warning(bad):
    assert math.isnan(wrap_angle(bad))
    out = wrap_angle(np.array([bad, 1.0]))
    assert math.isnan(out[0]) and out[1] == 1.0


def test_angle_diff_is_the_short_way_round():
    assert angle_diff(-np.pi + 0.01, np.pi - 0.01) == pytest.approx(0.02)
    assert angle_diff(np.pi - 0.01, -np.pi + 0.01) == pytest.approx(-0.02)
    assert angle_diff(0.3, 0.1) == pytest.approx(0.2)
    np.testing.assert_allclose(angle_diff(np.array([0.0, 3.0]), np.array([6.2, -3.0])),
                               [2 * np.pi - 6.2, 6.0 - 2 * np.pi])


def test_many_turns_stay_wrapped():
    """Case 3: integrating a heading for 1e5 steps never leaves [-pi, pi)."""
    th = 0.0
    for _ in range(100_000):
        th = wrap_angle(th + 0.1)
        assert -np.pi <= th < np.pi


def test_array_wrap_has_the_bits_of_the_np_mod_formula():
    """The array path computes np.mod by hand (fmod, then + 2 pi where negative): the same bits,
    signs of zero included, at every scale and at the interval's edges."""
    rng = np.random.default_rng(7)
    edges = [np.pi, -np.pi, 0.0, -0.0, np.nextafter(np.pi, 0), -np.nextafter(np.pi, 4), 2 * np.pi,
             -2 * np.pi, 5e-324, -5e-324, np.nan, np.inf, -np.inf]
    for scale in (1e-300, 1e-10, 1.0, np.pi, 10.0, 1e3, 1e8, 1e15, 1e300):
        a = np.concatenate([rng.normal(size=20_000) * scale, edges])
        ref = np.mod(np.where(np.isfinite(a), a, np.nan) + np.pi, 2 * np.pi) - np.pi
        ref[ref >= np.pi] -= 2 * np.pi
        got = wrap_angle(a)
        np.testing.assert_array_equal(got, ref)
        assert np.array_equal(np.signbit(got), np.signbit(ref))
