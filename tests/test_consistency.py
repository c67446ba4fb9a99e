"""Filter consistency: NEES/NIS against direct algebra, the chi-square band against its
distribution, and the Monte Carlo recipe of the reliability notes (case 21, 22) on a
camera-only follower: the correct filter passes, injected faults fail."""

import functools
import re
import warnings

import numpy as np
import pytest

from lfteach import ekf, errata
from lfteach.consistency import (
    MEAN_BAND_FACTOR,
    PHASES,
    average_over_runs,
    chi2_band,
    consistency_verdict,
    nees,
    nis,
    phase_breakdown,
    phase_masks,
    result_nees,
    result_nis,
    result_windows,
)
from lfteach.kinematics import body_to_wheel, unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_jacobian,
    camera_model,
    camera_residual,
    encoder_process_noise,
    encoder_to_body,
    noise_covariance,
    read_camera,
    read_encoders,
)

pytest_plugins = ["synthetic"]


def random_spd(rng, shape, n):
    A = rng.standard_normal((*shape, n, n))
    return (A @ A.swapaxes(-1, -2) + 0.5 * np.eye(n)) / n


def wrap_reference(a):
    """An independent wrap to [-pi, pi), written out here rather than taken from lfteach.angles."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# ------------------------------------------------------------------ NEES and NIS


def test_nees_equals_the_direct_quadratic_form_batch_and_single(rng):
    P = random_spd(rng, (40,), 3)
    truth = rng.uniform(-5, 5, (40, 3))
    est = truth + rng.standard_normal((40, 3))
    truth[:, 2] = rng.uniform(-np.pi, np.pi, 40)
    est[:, 2] = rng.uniform(-np.pi, np.pi, 40)          # differences up to 2 pi: most need a wrap
    e = truth - est
    e[:, 2] = wrap_reference(e[:, 2])
    expected = np.array([e[i] @ np.linalg.inv(P[i]) @ e[i] for i in range(40)])
    np.testing.assert_allclose(nees(truth, est, P), expected, rtol=1e-10)
    for i in range(3):                                     # one state: a Python float, same value
        value = nees(truth[i], est[i], P[i])
        assert type(value) is float
        assert value == pytest.approx(expected[i], rel=1e-10)
    # leading axes broadcast: one P for a (4, 10) batch of states
    t2, e2 = truth.reshape(4, 10, 3), est.reshape(4, 10, 3)
    d = t2 - e2
    d[..., 2] = wrap_reference(d[..., 2])
    ref = np.einsum("...i,ij,...j->...", d, np.linalg.inv(P[0]), d)
    np.testing.assert_allclose(nees(t2, e2, P[0]), ref, rtol=1e-10)


def test_heading_error_of_two_pi_minus_a_bit_counts_as_minus_a_bit():
    P = np.diag([1.0, 1.0, 0.01])
    truth = [0.0, 0.0, np.pi - 0.005]
    est = [0.0, 0.0, -np.pi + 0.005]                      # truth - est = 2 pi - 0.01
    assert nees(truth, est, P) == pytest.approx(0.01**2 / 0.01, rel=1e-9)
    assert nees(truth, est, P, angular=()) == pytest.approx((2 * np.pi - 0.01) ** 2 / 0.01, rel=1e-9)
    # the other way round and a position error on top
    assert nees([0.5, 0.0, -np.pi + 0.005], [0.0, 0.0, np.pi - 0.005], P) == pytest.approx(0.25 + 0.01)


def test_nis_equals_the_direct_quadratic_form(rng):
    S = random_spd(rng, (5, 6), 2)
    y = rng.standard_normal((5, 6, 2))
    ref = np.einsum("...i,...ij,...j->...", y, np.linalg.inv(S), y)
    np.testing.assert_allclose(nis(y, S), ref, rtol=1e-10)
    assert nis(y[0, 0], S[0, 0]) == pytest.approx(ref[0, 0], rel=1e-10)
    # the NIS that ekf.update reports is the same quantity
    res = ekf.update(np.zeros(3), np.eye(3), [1.0, 2.0], lambda x: x[..., :2],
                     lambda x: np.eye(3)[:2], np.eye(2) * 0.5)
    assert nis(res.y, res.S) == pytest.approx(res.nis, rel=1e-12)


def test_nan_where_p_is_not_positive_definite_or_an_input_is_not_finite(rng):
    P = random_spd(rng, (6,), 3)
    truth = rng.standard_normal((6, 3))
    est = np.zeros((6, 3))
    P[1] = np.diag([1.0, -1.0, 1.0])                     # indefinite
    P[2] = np.diag([1.0, 1.0, 0.0])                      # singular
    truth[3, 0] = np.nan
    P[4, 0, 0] = np.inf
    est[5, 2] = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = nees(truth, est, P)
    assert np.isnan(out[1:]).all()
    assert out[0] == pytest.approx(truth[0] @ np.linalg.inv(P[0]) @ truth[0], rel=1e-10)
    assert np.isnan(nis([1.0, 0.0], [[1.0, 2.0], [2.0, 1.0]]))
    assert np.isnan(nis([np.nan, 0.0], np.eye(2)))


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: nees(np.zeros(3), np.zeros(3), np.eye(2)), "P"),
        (lambda: nees(np.zeros(3), np.zeros(2), np.eye(3)), "estimate"),
        (lambda: nees(np.zeros(3), np.zeros(3), [[1, 1, 0], [0, 1, 0], [0, 0, 1]]), "P must be symmetric"),
        (lambda: nees(np.zeros(2), np.zeros(2), np.eye(2)), "angular"),
        (lambda: nees(np.zeros((4, 3)), np.zeros((4, 3)), np.tile(np.eye(3), (5, 1, 1))), "P batch"),
        (lambda: nis(np.zeros(2), np.eye(3)), "S"),
        (lambda: chi2_band(0, 50), "dof"),
        (lambda: chi2_band(3, 50, 1.0), "probability"),
        (lambda: chi2_band(3, 2.5), "n_runs"),
        (lambda: average_over_runs(np.zeros(3), axis=1), "axis"),
        (lambda: consistency_verdict(np.ones(5), 3), "values"),
        (lambda: consistency_verdict(-np.ones((2, 5)), 3), "values"),
        (lambda: consistency_verdict(np.full((2, 5), np.nan), 3), "values"),
        (lambda: consistency_verdict(np.ones((2, 5)), 3, min_share=1.5), "min_share"),
        (lambda: consistency_verdict(np.ones((2, 5)), 3, mean_band=(4, 2)), "mean_band"),
        (lambda: phase_masks(np.arange(3.0), [(2.0, 1.0)]), "windows[0]"),
        (lambda: phase_masks(np.arange(3.0), [(1.0, 2.0)], after=-1.0), "after"),
        (lambda: phase_masks(np.zeros((2, 2)), []), "t"),
        (lambda: phase_breakdown(np.ones((2, 4)), np.arange(3.0), [], 3), "values"),
        (lambda: result_nis(object(), "camera"), "result"),
        (lambda: result_nis(object(), "lidar"), "sensor"),
    ],
)
def test_bad_input_raises_a_value_error_naming_the_field(call, field):
    with pytest.raises(ValueError, match="^" + re.escape(field)):
        call()


# ------------------------------------------------------------ chi-square band


def test_chi2_band_reproduces_the_recipes_bands():
    assert [round(v, 2) for v in chi2_band(3, 50)] == [2.36, 3.72]
    assert [round(v, 2) for v in chi2_band(2, 50)] == [1.48, 2.59]


def test_chi2_band_for_one_run_is_the_closed_form_chi2_2_quantiles():
    # chi-square(2) is exponential with mean 2: quantile q is -2 ln(1 - q)
    lo, hi = chi2_band(2, 1, probability=0.9)
    assert lo == pytest.approx(-2 * np.log(0.95), rel=1e-9)
    assert hi == pytest.approx(-2 * np.log(0.05), rel=1e-9)


def test_chi2_band_covers_the_mean_of_chi2_draws_at_its_probability(rng):
    means = rng.chisquare(3, size=(40_000, 50)).mean(axis=1)
    lo, hi = chi2_band(3, 50)
    assert np.mean((lo <= means) & (means <= hi)) == pytest.approx(0.95, abs=0.005)
    lo, hi = chi2_band(3, 50, probability=0.5)
    assert np.mean((lo <= means) & (means <= hi)) == pytest.approx(0.5, abs=0.01)


def test_average_over_runs_ignores_nan_and_is_quiet_about_empty_steps():
    values = np.array([[1.0, np.nan, np.nan, 2.0], [3.0, 4.0, np.nan, 6.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(average_over_runs(values), [2.0, 4.0, np.nan, 4.0])
        np.testing.assert_array_equal(average_over_runs(values, axis=1), [1.5, 13 / 3])
        assert average_over_runs([1.0, np.nan, 5.0]) == 3.0


# ----------------------------------------------- the verdict on exact samples


def _samples(rng, n_runs=50, n_steps=400, n=3):
    """Errors drawn from N(0, P) with a different random P at every run and step."""
    P = random_spd(rng, (n_runs, n_steps), n)
    e = (np.linalg.cholesky(P) @ rng.standard_normal((n_runs, n_steps, n, 1)))[..., 0]
    return e, P


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_errors_drawn_from_p_pass_and_a_scaled_p_fails(seed):
    rng = np.random.default_rng(seed)
    e, P = _samples(rng)
    zero = np.zeros_like(e)
    good = consistency_verdict(nees(e, zero, P, angular=()), 3)
    assert good.passed, good.reason
    assert good.share_in_band > 0.9                       # independent steps: about 95%
    assert good.time_mean == pytest.approx(3.0, abs=0.05)
    assert (good.dof, good.n_runs, good.n_steps) == (3, 50, 400)
    assert good.band == chi2_band(3, 50)
    assert good.mean_band == pytest.approx((2.5, 3.6))
    small = consistency_verdict(nees(e, zero, 0.3 * P, angular=()), 3)
    assert not small.passed and small.time_mean == pytest.approx(10.0, rel=0.03)
    assert small.reason.startswith("inconsistent: overconfident")
    large = consistency_verdict(nees(e, zero, 3.0 * P, angular=()), 3)
    assert not large.passed and large.time_mean == pytest.approx(1.0, rel=0.03)
    assert large.reason.startswith("inconsistent: underconfident")
    # a NIS with 2 components: the same test with 2 dof
    y, S = _samples(rng, n=2)
    assert consistency_verdict(nis(y, S), 2).passed
    assert not consistency_verdict(nis(y, 0.3 * S), 2).passed


def test_default_mean_band_is_a_factor_around_dof():
    values = np.full((10, 20), 2.0)
    v = consistency_verdict(values, 2)
    assert v.mean_band == pytest.approx((2 / MEAN_BAND_FACTOR, 2 * MEAN_BAND_FACTOR))
    assert v.passed and v.share_in_band == 1.0 and v.time_mean == 2.0


def test_verdict_share_counts_only_steps_with_values_and_uses_their_run_count():
    # 50 runs everywhere but the last 10 steps, where only 1 run has a value of 6.0:
    # inside chi2_band(3, 1) (about [0.22, 9.35]) but far outside the 50-run band.
    values = np.full((50, 40), 3.0)
    values[1:, 30:] = np.nan
    values[0, 30:] = 6.0
    values[:, 35:] = np.nan                                 # no value at all: not a step
    v = consistency_verdict(values, 3)
    assert v.n_steps == 35 and v.share_in_band == 1.0
    assert v.time_mean == pytest.approx((30 * 3.0 + 5 * 6.0) / 35)
    # steps far above the band lower the share; below 75% the verdict fails
    values[:, 26:30] = 20.0
    v = consistency_verdict(values, 3)
    assert v.share_in_band == pytest.approx(31 / 35)
    values[:, 17:30] = 20.0
    v = consistency_verdict(values, 3, mean_band=(0.0, 100.0))
    assert v.share_in_band == pytest.approx(22 / 35) and not v.passed
    assert "only 63% of 35 steps" in v.reason and "37% above, 0% below" in v.reason


# ---------------------------------------------- the recipe on a filter (case 21)

DT = 0.1
RADIUS, SPEED, LAG_STEPS = 10.0, 1.0, 30          # 10 m circle at 1 m/s; follower 3 m behind
WHEEL_RADIUS, WHEEL_BASE = 0.05, 0.30
ENCODER_STD = 0.5                                  # rad/s
R_CAM = noise_covariance(0.05, np.radians(1.0))    # 0.05 m, 1 degree
Q0 = np.eye(3) * 1e-8
P0 = np.diag([0.2**2, 0.2**2, 0.05**2])
N_RUNS, N_STEPS = 50, 600


def flipped_dalpha_dy(x, leader_xy):
    """The library's camera Jacobian with d alpha / d y negated: a fault for the test to inject."""
    H = camera_jacobian(x, leader_xy)
    H[..., 1, 1] = -H[..., 1, 1]
    return H


@functools.cache
def camera_follower_mc(seed=0, *, jacobian=camera_jacobian, q_scale=1.0, stale=None):
    """N_RUNS follower EKFs as one batch: encoders as the input, a camera update every step.

    The leader drives the circle and its position is known exactly; the follower drives
    the same circle LAG_STEPS behind. With ``stale = (k0, k1)`` the filter, from step k0
    to k1, fuses a constant-velocity extrapolation of the leader's last position as if it
    were exact (the camera keeps seeing the real leader). Returns the NEES and the camera
    NIS, each (runs, steps).
    """
    rng = np.random.default_rng(seed)
    u_true = np.array([SPEED, SPEED / RADIUS])
    wheels = np.array(body_to_wheel(*u_true, WHEEL_RADIUS, WHEEL_BASE))
    circle = np.empty((N_STEPS + LAG_STEPS + 1, 3))
    circle[0] = [RADIUS, 0.0, np.pi / 2]
    for k in range(len(circle) - 1):
        circle[k + 1] = unicycle_step(circle[k], u_true, DT)
    follower, leader = circle[: N_STEPS + 1], circle[LAG_STEPS:]
    x = follower[0] + rng.standard_normal((N_RUNS, 3)) @ np.linalg.cholesky(P0).T
    P = np.broadcast_to(P0, (N_RUNS, 3, 3)).copy()
    xs = np.empty((N_STEPS, N_RUNS, 3))
    Ps = np.empty((N_STEPS, N_RUNS, 3, 3))
    cam_nis = np.empty((N_STEPS, N_RUNS))
    for k in range(N_STEPS):
        z_enc = read_encoders(np.broadcast_to(wheels, (N_RUNS, 2)), rng, noise_std=ENCODER_STD)
        u = encoder_to_body(z_enc, WHEEL_RADIUS, WHEEL_BASE)
        Q = q_scale * (encoder_process_noise(x, DT, WHEEL_RADIUS, WHEEL_BASE, ENCODER_STD) + Q0)
        x, P = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, DT))
        z = read_camera(np.broadcast_to(follower[k + 1], (N_RUNS, 3)), leader[k + 1, :2], rng)
        leader_xy = leader[k + 1, :2]
        if stale is not None and stale[0] <= k < stale[1]:
            last = leader[stale[0]]
            heading = np.array([np.cos(last[2]), np.sin(last[2])])
            leader_xy = last[:2] + SPEED * (k + 1 - stale[0]) * DT * heading
        res = ekf.update(x, P, z, camera_model, jacobian, R_CAM, args=(leader_xy,), residual=camera_residual)
        x, P = res.x, res.P
        xs[k], Ps[k], cam_nis[k] = x, P, res.nis
    return nees(follower[1:, None, :], xs, Ps).T, cam_nis.T


def test_the_monte_carlo_rotates_the_line_of_sight_and_crosses_the_heading_cut():
    """The recipe's geometry: on a straight line the paper's d alpha / d x error would be invisible."""
    circle = [np.array([RADIUS, 0.0, np.pi / 2])]
    for _ in range(N_STEPS + LAG_STEPS):
        circle.append(unicycle_step(circle[-1], [SPEED, SPEED / RADIUS], DT))
    circle = np.array(circle)
    heading = circle[: N_STEPS + 1, 2]
    assert heading.max() > 3.0 and heading.min() < -3.0          # crosses +/- pi
    los = circle[LAG_STEPS:, :2] - circle[: N_STEPS + 1, :2]
    bearing = np.unwrap(np.arctan2(los[:, 1], los[:, 0]))
    assert np.ptp(bearing) > 5.0                                   # turns almost all the way round
    assert np.linalg.norm(los, axis=1) == pytest.approx(3.0, abs=0.05)


def test_correct_filter_passes_nees_and_camera_nis():
    eps, cam = camera_follower_mc()
    v = consistency_verdict(eps, 3)
    assert v.passed, v.reason
    assert 2.8 < v.time_mean < 3.3 and v.share_in_band > 0.85    # five batches: 2.93-3.18, 94-98%
    w = consistency_verdict(cam, 2)                                # case 22: ANIS in its band
    assert w.passed, w.reason
    assert 1.9 < w.time_mean < 2.1


def test_paper_dalpha_dx_fails():
    eps, cam = camera_follower_mc(jacobian=errata.paper_camera_jacobian)
    v = consistency_verdict(eps, 3)
    assert not v.passed and v.time_mean > 100, v.reason
    assert not consistency_verdict(cam, 2).passed


def test_flipped_dalpha_dy_fails_nees_while_nis_still_passes():
    eps, cam = camera_follower_mc(jacobian=flipped_dalpha_dy)
    v = consistency_verdict(eps, 3)
    assert not v.passed, v.reason
    assert v.share_in_band < 0.75                    # the time-mean alone (3.2-3.6) would not see it
    assert consistency_verdict(cam, 2).passed        # case 22: NIS alone misses this fault


def test_q_too_small_fails_as_overconfident():
    eps, _ = camera_follower_mc(q_scale=0.1)
    v = consistency_verdict(eps, 3)
    assert not v.passed and v.time_mean > 8.0
    assert v.reason.startswith("inconsistent: overconfident")


def test_stale_predecessor_fused_as_exact_fails_in_its_phase():
    k0, k1 = 200, 400
    eps, _ = camera_follower_mc(stale=(k0, k1))
    t = (np.arange(N_STEPS) + 1) * DT
    assert not consistency_verdict(eps, 3).passed
    phases = phase_breakdown(eps, t, [(t[k0], t[k1])], 3)
    assert 2.5 < phases["before"]["mean"] < 3.6 and phases["before"]["share_in_band"] > 0.85
    assert phases["during"]["mean"] > 1e3 and phases["during"]["share_in_band"] < 0.1
    assert phases["during"]["n_steps"] == k1 - k0
    # before the link went stale, the run is exactly the correct filter's run
    np.testing.assert_array_equal(eps[:, :k0], camera_follower_mc()[0][:, :k0])


# -------------------------------------------------------------------- phases


def test_phase_masks_on_a_hand_made_time_axis():
    t = np.arange(100.0)
    m = phase_masks(t, [(55.0, 63.0), (30.0, 50.0)], after=10.0)
    assert list(m) == list(PHASES)
    idx = {k: np.flatnonzero(v).tolist() for k, v in m.items()}
    assert idx["before"] == list(range(30))
    assert idx["during"] == list(range(30, 50)) + list(range(55, 63))
    assert idx["after"] == list(range(50, 55)) + list(range(63, 73))
    assert idx["nominal"] == list(range(73, 100))
    stacked = np.stack(list(m.values()))
    assert (stacked.sum(axis=0) == 1).all()                 # disjoint and covering


def test_phase_masks_edge_cases():
    t = np.arange(10.0)
    m = phase_masks(t, [])
    assert m["nominal"].all() and not (m["before"] | m["during"] | m["after"]).any()
    m = phase_masks(t, [(2.0, 5.0), (4.0, 6.0)], after=0.0)   # overlapping, no recovery phase
    assert np.flatnonzero(m["during"]).tolist() == [2, 3, 4, 5]
    assert not m["after"].any()
    assert np.flatnonzero(m["nominal"]).tolist() == [6, 7, 8, 9]
    m = phase_masks(t, [(-5.0, 1.0)], after=2.0)              # a fault from the start
    assert not m["before"].any()
    assert np.flatnonzero(m["during"]).tolist() == [0]
    assert np.flatnonzero(m["after"]).tolist() == [1, 2]


def test_phase_breakdown_on_hand_made_values():
    t = np.arange(20.0)
    values = np.full((50, 20), 3.0)            # before: in band
    values[:, 5:10] = 12.0                     # during: far above
    values[:, 10:12] = 5.0                     # recovering: above the band
    values[:, 12:14] = 3.1
    values[:25, 15:] = np.nan                  # nominal: half the runs missing, still 3
    values[:, 19] = np.nan                     # and one step without any value
    out = phase_breakdown(values, t, [(5.0, 10.0)], 3, after=4.0)
    band = chi2_band(3, 50)
    assert out["before"] == {"mean": 3.0, "share_in_band": 1.0, "n_steps": 5, "band": band}
    assert out["during"] == {"mean": 12.0, "share_in_band": 0.0, "n_steps": 5, "band": band}
    assert out["after"]["mean"] == pytest.approx((2 * 5.0 + 2 * 3.1) / 4)
    assert out["after"]["share_in_band"] == 0.5 and out["after"]["n_steps"] == 4
    assert out["nominal"] == {"mean": 3.0, "share_in_band": 1.0, "n_steps": 5, "band": band}
    empty = phase_breakdown(values, t, [(0.0, 20.0)], 3)
    assert empty["before"] == {"mean": None, "share_in_band": None, "n_steps": 0, "band": band}


# --------------------------------------------------------------- SimResults


def test_result_nees_of_a_synthetic_run(make_fields, make_result):
    # the synthetic run: estimate +0.3 m in x and 0.05 rad low, P = diag(0.04, 0.09, 0.01)
    expected = 0.3**2 / 0.04 + 0.05**2 / 0.01
    res = make_result(n_steps=11)
    out = result_nees(res)
    assert out.shape == (11, 3)
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    # headings on either side of the cut: the error is still 0.05 rad
    fields = make_fields(n_steps=11)
    fields["truth"][..., 2] = -np.pi + 0.02
    fields["estimate"][..., 2] = np.pi - 0.03
    fields["filtered"][..., 2] = np.pi - 0.03
    wrapped = make_result(n_steps=11, **{k: fields[k] for k in ("truth", "estimate", "filtered")})
    np.testing.assert_allclose(result_nees(wrapped), expected, rtol=1e-9)
    # a batch of runs stacks on a new leading axis
    batch = result_nees([res, wrapped])
    assert batch.shape == (2, 11, 3)
    np.testing.assert_allclose(batch, expected, rtol=1e-9)
    with pytest.raises(ValueError, match=r"^results must all have the same truth shape"):
        result_nees([res, make_result(n_steps=12)])


def test_result_nis_reads_the_logged_values(make_result):
    res = make_result(n_steps=21)
    gps = result_nis(res, "gps")
    np.testing.assert_array_equal(gps, res.gps_nis)
    gps[0, 0] = 99.0                                   # a copy, not a view of the result
    assert res.gps_nis[0, 0] == 1.0
    assert np.isnan(result_nis(res, "camera")).all()
    assert result_nis([res, res], "gps").shape == (2, 21, 3)
    with pytest.raises(ValueError, match="no innovation and no NIS"):
        result_nis(res, "encoders")


def test_result_windows_reads_the_scripted_faults(make_result):
    faults = [
        {"kind": "comm_loss", "robot": "follower_1", "start": 1.0, "end": 1.5},
        {"kind": "gps_outage", "robot": "leader", "start": 0.5, "end": 0.8},
    ]
    res = make_result(n_steps=21, scenario={"faults": faults})
    assert result_windows(res) == [(0.5, 0.8), (1.0, 1.5)]
    assert result_windows(res, kind="comm_loss") == [(1.0, 1.5)]
    assert result_windows(res, robot="leader") == [(0.5, 0.8)]
    assert result_windows(make_result(n_steps=3)) == []
    m = phase_masks(res.t, result_windows(res, kind="gps_outage"), after=0.3)
    assert np.flatnonzero(m["during"]).tolist() == [5, 6, 7]
    assert np.flatnonzero(m["after"]).tolist() == [8, 9, 10]
