"""lfteach.batchkernels: every run of a batch gets what the float kernel gives that run alone."""

import math

import numpy as np
import pytest

from lfteach._engine import floats as kernels
from lfteach._engine import rows as bk
from lfteach.ekf import chi2_gate_threshold

B = 400
TOL = 1e-13  # the same formulas: only sin, cos and atan2 may differ in the last bit


def random_covs(rng, n, pos=(0.02, 1.0), heading=(0.005, 0.3)):
    A = rng.standard_normal((n, 3, 3))
    C = (A @ A.transpose(0, 2, 1) + 0.3 * np.eye(3)) / 3.0
    s = np.stack([rng.uniform(*pos, n), rng.uniform(*pos, n), rng.uniform(*heading, n)], axis=1)
    C = C * s[:, :, None] * s[:, None, :]
    return (C + C.transpose(0, 2, 1)) / 2.0   # exactly symmetric, as every covariance of the batch is


def random_cross(rng, P, Pl, share):
    """A cross-covariance that a joint covariance [[P, C], [C^T, Pl]] allows (mostly; some claim too much)."""
    Lf, Ll = np.linalg.cholesky(P), np.linalg.cholesky(Pl)
    return share[:, None, None] * Lf @ rng.standard_normal(P.shape) / 3.0 @ Ll.transpose(0, 2, 1)


def poses(rng, n):
    return np.stack([rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), rng.uniform(-np.pi, np.pi, n)], axis=1)


def row(t, i):
    return tuple(float(np.broadcast_to(v, (B,))[i]) for v in t)


def assert_rows(batch, single, i, what):
    np.testing.assert_allclose(row(batch, i), single, rtol=TOL, atol=TOL, err_msg=f"{what}, run {i}")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def test_encoder_predict_is_the_kernel_in_every_run(rng):
    x, P = poses(rng, B), random_covs(rng, B)
    w = rng.uniform(-12, 12, (B, 2))
    var = np.where(rng.random(B) < 0.2, 2.5e-3 * 1000, 2.5e-3)
    Q0 = tuple(np.diag([1e-6, 1e-6, 2.5e-7]).ravel().tolist())
    xb, Pb, v, omega, F = bk.encoder_predict(bk.rows(x), bk.rows(P), w[:, 0], w[:, 1], 0.1, 0.05, 0.3,
                                             var, Q0)
    for i in range(B):
        xs, Ps = kernels.encoder_predict(tuple(x[i]), tuple(P[i].ravel()), w[i, 0], w[i, 1], 0.1, 0.05, 0.3,
                                         float(var[i]), Q0)
        assert_rows(xb, xs, i, "x")
        assert_rows(Pb, Ps, i, "P")
        assert v[i] == 0.05 * (w[i, 0] + w[i, 1]) / 2.0 and omega[i] == 0.05 * (w[i, 1] - w[i, 0]) / 0.3
        vdt = 0.05 * (w[i, 0] + w[i, 1]) / 2.0 * 0.1   # the Jacobian lfteach.sim keeps for crosscov
        assert_rows(F, (1.0, 0.0, -vdt * math.sin(x[i, 2]), 0.0, 1.0, vdt * math.cos(x[i, 2]), 0.0, 0.0, 1.0),
                    i, "F")


def test_gps_update_is_the_kernel_in_every_run_gated_or_not(rng):
    x, P = poses(rng, B), random_covs(rng, B)
    # most fixes near the estimate, some far (gated), some missing (not fused at all)
    far = rng.random(B) < 0.15
    z = x[:, :2] + rng.standard_normal((B, 2)) * np.where(far, 8.0, 0.6)[:, None]
    fuse = rng.random(B) > 0.1
    z[~fuse] = np.nan
    R, gate = (0.25, 0.0, 0.25), chi2_gate_threshold(0.999, 2)
    u = bk.gps_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]), R, gate, fuse=fuse)
    assert 0 < (fuse & ~u.accepted).sum() < B // 4, "the case must hold gated fixes"
    for i in range(B):
        if not fuse[i]:
            assert not u.accepted[i] and math.isnan(u.nis[i])
            assert row(u.x, i) == tuple(x[i]) and row(u.P, i) == tuple(P[i].ravel())
            continue
        s = kernels.gps_update(tuple(x[i]), tuple(P[i].ravel()), tuple(z[i]), R, gate=gate)
        assert bool(u.accepted[i]) == s.accepted
        assert math.isclose(u.nis[i], s.nis, rel_tol=1e-12)
        assert_rows(u.x, s.x, i, "x")
        assert_rows(u.P, s.P, i, "P")
        if s.accepted:
            assert_rows(u.K, s.K, i, "K")


def test_camera_consider_update_is_the_kernel_in_every_run(rng):
    x, P, Pl = poses(rng, B), random_covs(rng, B), random_covs(rng, B)
    C = random_cross(rng, P, Pl, rng.uniform(0, 1.2, B))
    lead = x[:, :2] + rng.uniform(1.0, 6.0, (B, 1)) * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], axis=1)
    lead[:5] = x[:5, :2]                      # no geometry: the kernel skips these
    d = np.hypot(*(lead - x[:, :2]).T)
    alpha = np.arctan2(lead[:, 1] - x[:, 1], lead[:, 0] - x[:, 0]) - x[:, 2]
    bad = rng.random(B) < 0.1                  # readings far off: gated
    z = np.stack([d + rng.normal(0, 0.05, B) + bad * 3.0, alpha + rng.normal(0, 0.02, B)], axis=1)
    z[5:10] = np.nan                           # no reading
    fuse = rng.random(B) > 0.05
    R, gate = (0.01, 0.001), chi2_gate_threshold(0.999, 2)
    Cl = bk.cross_limit(bk.rows(C), bk.rows(P), bk.rows(Pl))
    u, C_new, A, KJ = bk.camera_consider_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]),
                                                (lead[:, 0], lead[:, 1]), R, bk.rows(Pl), Cl, gate, fuse=fuse)
    assert 0 < (fuse & ~u.accepted & np.isfinite(u.nis)).sum() < B // 4, "the case must hold gated readings"
    # what the limit computed, passed on (the batch loop does): the same numbers, bit for bit, whether
    # some run's C was scaled (P^-1 C then computed again) or none was (P^-1 C passed on too)
    scaled = np.any([np.asarray(c) != r for c, r in zip(Cl, bk.rows(C), strict=True)], axis=0)
    for sel, none_scaled in ((np.arange(B), False), (np.flatnonzero(~scaled), True)):
        def pick(t, sel=sel):
            return tuple(np.asarray(np.broadcast_to(v, (B,)))[sel] for v in t)
        Cs, shared = bk.cross_limit(pick(bk.rows(C)), pick(bk.rows(P)), pick(bk.rows(Pl)), products=True)
        assert (shared[2] is not None) == none_scaled
        args = (pick(bk.rows(x)), pick(bk.rows(P)), pick((z[:, 0], z[:, 1])), pick((lead[:, 0], lead[:, 1])),
                R, pick(bk.rows(Pl)), Cs, gate)
        got = bk.camera_consider_update(*args, fuse=fuse[sel], shared=shared)
        ref = bk.camera_consider_update(*args, fuse=fuse[sel])
        for g, r in zip((*got[0].x, *got[0].P, got[0].nis, *got[1], *got[2], *got[3]),
                        (*ref[0].x, *ref[0].P, ref[0].nis, *ref[1], *ref[2], *ref[3]), strict=True):
            np.testing.assert_array_equal(g, r)
    limited = 0
    for i in range(B):
        Ci = kernels.cross_limit(tuple(C[i].ravel()), tuple(P[i].ravel()), tuple(Pl[i].ravel()))
        assert_rows(Cl, Ci, i, "limited C")
        limited += Ci != tuple(C[i].ravel())
        if not fuse[i]:
            assert not u.accepted[i] and math.isnan(u.nis[i])
            assert row(u.x, i) == tuple(x[i]) and row(C_new, i) == Ci and row(KJ, i) == (0.0,) * 9
            continue
        s = kernels.camera_consider_update(tuple(x[i]), tuple(P[i].ravel()), tuple(z[i]), tuple(lead[i]), R,
                                           tuple(Pl[i].ravel()), Ci, gate=gate)
        assert bool(u.accepted[i]) == s.update.accepted, i
        assert (math.isnan(u.nis[i]) and math.isnan(s.update.nis)) or math.isclose(u.nis[i], s.update.nis,
                                                                                   rel_tol=1e-11)
        assert_rows(u.x, s.update.x, i, "x")
        assert_rows(u.P, s.update.P, i, "P")
        assert_rows(C_new, s.C, i, "C'")
        assert_rows(A, s.A, i, "A")
        assert_rows(KJ, s.KJ if s.KJ is not None else (0.0,) * 9, i, "KJ")
    assert limited > 10, "the case must hold cross-covariances that the limit scales down"


def test_camera_update_is_the_kernel_in_every_run(rng):
    # erratum 6 alone (estimator.cross_covariance = "ignored"): the predecessor's covariance in R
    x, P, Pl = poses(rng, B), random_covs(rng, B), random_covs(rng, B)
    lead = x[:, :2] + rng.uniform(1.0, 6.0, (B, 1)) * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], axis=1)
    lead[:5] = x[:5, :2]
    d = np.hypot(*(lead - x[:, :2]).T)
    alpha = np.arctan2(lead[:, 1] - x[:, 1], lead[:, 0] - x[:, 0]) - x[:, 2]
    z = np.stack([d + rng.normal(0, 0.05, B) + (rng.random(B) < 0.1) * 3.0, alpha + rng.normal(0, 0.02, B)],
                 axis=1)
    z[5:10] = np.nan
    fuse = rng.random(B) > 0.05
    R, gate = (0.01, 0.001), chi2_gate_threshold(0.999, 2)
    lP = (Pl[:, 0, 0], Pl[:, 0, 1], Pl[:, 1, 1])
    u = bk.camera_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]), (lead[:, 0], lead[:, 1]), R, lP, gate,
                         fuse=fuse)
    assert 0 < (fuse & ~u.accepted & np.isfinite(u.nis)).sum() < B // 4, "the case must hold gated readings"
    for i in range(B):
        if not fuse[i]:
            assert not u.accepted[i] and math.isnan(u.nis[i]) and row(u.x, i) == tuple(x[i])
            continue
        s = kernels.camera_update(tuple(x[i]), tuple(P[i].ravel()), tuple(z[i]), tuple(lead[i]), R,
                                  leader_P=tuple(float(v[i]) for v in lP), gate=gate)
        assert bool(u.accepted[i]) == s.accepted, i
        assert (math.isnan(u.nis[i]) and math.isnan(s.nis)) or math.isclose(u.nis[i], s.nis, rel_tol=1e-11)
        assert_rows(u.x, s.x, i, "x")
        assert_rows(u.P, s.P, i, "P")


def test_the_arithmetic_kernels_take_rows_as_they_are(rng):
    a, b = rng.standard_normal((B, 3, 3)), rng.standard_normal((B, 3, 3))
    np.testing.assert_allclose(bk.from_rows(kernels.mm3(bk.rows(a), bk.rows(b)), (3, 3)), a @ b, atol=1e-14)
    T = kernels.cross_predict(bk.rows(a), [bk.rows(b), bk.rows(a)], [(bk.rows(b), bk.rows(a)),
                                                                     (bk.rows(a), bk.rows(b))])
    T1 = a @ a @ a.transpose(0, 2, 1) + (a @ b @ b.transpose(0, 2, 1)) @ b.transpose(0, 2, 1)
    np.testing.assert_allclose(bk.from_rows(T[1], (3, 3)), T1, atol=1e-12)


def test_motion_cross_predict_is_cross_predict_with_the_motion_jacobian(rng):
    a, b = rng.normal(0, 0.2, B), rng.normal(0, 0.2, B)
    one, zero = np.ones(B), np.zeros(B)
    F = (one, zero, a, zero, one, b, zero, zero, one)
    cross = [bk.rows(rng.normal(size=(B, 3, 3))) for _ in range(2)]
    transitions = [(bk.rows(rng.normal(size=(B, 3, 3))), bk.rows(rng.normal(size=(B, 3, 3))))
                   for _ in range(2)]
    fast = bk.motion_cross_predict(a, b, cross, transitions)
    full = kernels.cross_predict(F, cross, transitions)
    for T1, T2 in zip(fast, full, strict=True):
        for e1, e2 in zip(T1, T2, strict=True):
            np.testing.assert_array_equal(e1, e2)   # the same bits: only products with 0 and 1 left out


def test_rows_round_trip_and_where_shortcuts(rng):
    P = random_covs(rng, 7)
    r = bk.rows(P)
    assert len(r) == 9 and all(v.flags.c_contiguous and v.shape == (7,) for v in r)
    assert np.array_equal(bk.from_rows(r, (3, 3)), P)
    other = bk.rows(P * 2.0)
    assert bk.where(np.ones(7, bool), r, other) == r
    assert bk.where(np.zeros(7, bool), r, other) == other
    m = np.arange(7) % 2 == 0
    np.testing.assert_array_equal(bk.from_rows(bk.where(m, r, other), (3, 3)),
                                  np.where(m[:, None, None], P, P * 2))
