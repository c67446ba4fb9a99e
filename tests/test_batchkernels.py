"""lfteach._engine.rows: every run of a batch gets what the textbook (lfteach.ekf, lfteach.crosscov) gives.

The rows functions hold the 3-state filter of a Monte Carlo batch with one ``(B,)`` array per matrix
entry. Each is held here to its textbook counterpart, called on the whole batch as ``(B, 3)`` and
``(B, 3, 3)`` arrays: gated readings, missing ones, runs that do not fuse, degenerate geometry and
cross-covariances that claim too much included.
"""

import numpy as np
import pytest

from lfteach import crosscov, ekf
from lfteach._engine import floats
from lfteach._engine import rows as bk
from lfteach.kinematics import unicycle_jacobian_x, unicycle_step
from lfteach.sensors import (
    camera_effective_noise,
    camera_jacobian,
    camera_jacobian_leader,
    camera_model,
    camera_residual,
    encoder_process_noise,
    encoder_to_body,
    gps_jacobian,
    gps_model,
)

B = 400
#: Rows and textbook run the same algebra in a different order: they agree to round-off.
TOL = 1e-11
#: The NIS, relative: ``S^-1`` by cofactors in rows, by LAPACK in the textbook.
NIS_RTOL = 1e-10
GATE_P = 0.999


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


def stack(entries, shape):
    """The test's own inverse of ``rows.rows``: ``(B, *shape)`` from a tuple of ``(B,)`` rows or numbers."""
    return np.stack([np.broadcast_to(np.asarray(e, dtype=float), (B,)) for e in entries], axis=-1).reshape(
        B, *shape)


def close(got, want, what, tol=TOL):
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol, err_msg=what)


def camera_case(rng, gated_share=0.1):
    """Poses, a predecessor 1-6 m ahead of each (exactly on top in the first five), readings with
    outliers (gated) and a missing component in some, and which runs fuse."""
    x, P = poses(rng, B), random_covs(rng, B)
    lead = x[:, :2] + rng.uniform(1.0, 6.0, (B, 1)) * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], axis=1)
    lead[:5] = x[:5, :2]                       # no geometry: skipped
    d = np.hypot(*(lead - x[:, :2]).T)
    alpha = np.arctan2(lead[:, 1] - x[:, 1], lead[:, 0] - x[:, 0]) - x[:, 2]
    bad = rng.random(B) < gated_share          # readings far off: gated
    z = np.stack([d + rng.normal(0, 0.05, B) + bad * 3.0, alpha + rng.normal(0, 0.02, B)], axis=1)
    z[np.arange(5, 10), rng.integers(0, 2, 5)] = np.nan   # a component missing: the reading is skipped
    fuse = rng.random(B) > 0.05
    return x, P, lead, z, fuse


def textbook_reading(z, fuse):
    """What the textbook sees of the rows' reading: none (all NaN) where the rows skip it."""
    return np.where((fuse & np.isfinite(z).all(axis=1))[:, None], z, np.nan)


def assert_update_is_textbook(u, ref, x, P, fused):
    """A RowUpdate against ekf.update's UpdateResult on the same batch."""
    acc = np.asarray(ref.accepted)
    np.testing.assert_array_equal(u.accepted, acc)
    close(stack(u.x, (3,)), ref.x, "x")
    close(stack(u.P, (3, 3)), ref.P, "P")
    np.testing.assert_array_equal(stack(u.x, (3,))[~acc], x[~acc])      # the prior itself
    np.testing.assert_array_equal(stack(u.P, (3, 3))[~acc], P[~acc])
    assert np.isnan(u.nis[~fused]).all()
    np.testing.assert_allclose(u.nis[fused], ref.nis[fused], rtol=NIS_RTOL, atol=1e-13)
    close(stack(u.K, (3, 2))[acc], ref.K[acc], "K")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def test_encoder_predict_is_the_textbook_prediction(rng):
    x, P = poses(rng, B), random_covs(rng, B)
    w = rng.uniform(-12, 12, (B, 2))
    var = np.where(rng.random(B) < 0.2, 2.5e-3 * 1000, 2.5e-3)     # some runs with faulty encoders
    r, b, dt = 0.05, 0.3, 0.1
    Q0 = np.diag([1e-6, 1e-6, 2.5e-7])
    xb, Pb, v, omega, F = bk.encoder_predict(bk.rows(x), bk.rows(P), w[:, 0], w[:, 1], dt, r, b, var,
                                             tuple(Q0.ravel().tolist()))
    u = encoder_to_body(w, r, b)
    Q = var[:, None, None] * encoder_process_noise(x, dt, r, b, 1.0) + Q0     # V (var I) V^T + Q0
    ref = ekf.predict(x, P, unicycle_step, unicycle_jacobian_x, Q, args=(u, dt))
    close(stack(xb, (3,)), ref.x, "x")
    close(stack(Pb, (3, 3)), ref.P, "P")
    close(np.stack([v, omega], axis=1), u, "v, omega")
    close(stack(F, (3, 3)), unicycle_jacobian_x(x, u, dt), "F")   # the Jacobian the cross-covariances use


def test_gps_update_is_the_textbook_update_gated_or_not(rng):
    x, P = poses(rng, B), random_covs(rng, B)
    far = rng.random(B) < 0.15                 # most fixes near the estimate, some far (gated)
    z = x[:, :2] + rng.standard_normal((B, 2)) * np.where(far, 8.0, 0.6)[:, None]
    fuse = rng.random(B) > 0.1                 # some runs have no fix at all
    z[~fuse] = np.nan
    R = (0.25, 0.01, 0.2)
    u = bk.gps_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]), R,
                      ekf.chi2_gate_threshold(GATE_P, 2), fuse=fuse)
    ref = ekf.update(x, P, z, gps_model, gps_jacobian, np.array([[R[0], R[1]], [R[1], R[2]]]),
                     gate_probability=GATE_P)
    assert 0 < (fuse & ~ref.accepted).sum() < B // 4, "the case must hold gated fixes"
    assert_update_is_textbook(u, ref, x, P, fuse)


def test_gps_update_with_one_axis_left_out_is_the_textbook_1d_update(rng):
    """A fix with one coordinate NaN (``sensors.gps_fix_to_fuse``: clamped where the filter is past the
    edge) is the 1-D update of the other axis, gated at one degree of freedom, as ``ekf.update`` does."""
    x, P = poses(rng, B), random_covs(rng, B)
    far = rng.random(B) < 0.15
    z = x[:, :2] + rng.standard_normal((B, 2)) * np.where(far, 6.0, 0.6)[:, None]
    which = rng.integers(0, 4, B)              # 0: whole fix, 1: x left out, 2: y left out, 3: no fix
    z[which == 1, 0] = np.nan
    z[which == 2, 1] = np.nan
    z[which == 3] = np.nan
    fuse = which < 3
    R = (0.25, 0.01, 0.2)
    u = bk.gps_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]), R, ekf.chi2_gate_threshold(GATE_P, 2),
                      fuse=fuse, gate1=ekf.chi2_gate_threshold(GATE_P, 1))
    ref = ekf.update(x, P, z, gps_model, gps_jacobian, np.array([[R[0], R[1]], [R[1], R[2]]]),
                     gate_probability=GATE_P)
    for case in (1, 2):
        assert 0 < (~ref.accepted[which == case]).sum() < (which == case).sum() // 2, "gated 1-D fixes too"
    assert_update_is_textbook(u, ref, x, P, fuse)


def test_update2_is_the_textbook_update_for_any_H(rng):
    x, P = poses(rng, B), random_covs(rng, B)
    H = rng.standard_normal((B, 2, 3))
    A = rng.standard_normal((B, 2, 2))
    R = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(2)
    y = rng.standard_normal((B, 2))
    y[:6, 1] = np.nan                          # a non-finite innovation: not fused
    fuse = rng.random(B) > 0.1
    u = bk.update2(bk.rows(x), bk.rows(P), tuple(y.T), bk.rows(H), (R[:, 0, 0], R[:, 0, 1], R[:, 1, 1]),
                   ekf.chi2_gate_threshold(GATE_P, 2), fuse=fuse)
    fused = fuse & np.isfinite(y).all(axis=1)
    ref = ekf.update(x, P, np.where(fused[:, None], np.zeros((B, 2)), np.nan), lambda s: np.zeros((B, 2)),
                     lambda s: H, R,
                     residual=lambda z, zp: y, gate_probability=GATE_P)
    assert not u.accepted[:6].any() and 0 < (fused & ~ref.accepted).sum() < B // 4
    assert_update_is_textbook(u, ref, x, P, fused)


@pytest.mark.parametrize("with_predecessor_P", [False, True])
def test_camera_update_is_the_textbook_update(rng, with_predecessor_P):
    # erratum 6 alone (estimator.cross_covariance = "ignored"): the predecessor's covariance in R
    x, P, lead, z, fuse = camera_case(rng)
    Pl = random_covs(rng, B)[:, :2, :2]
    R = (0.01, 0.001)
    lP = (Pl[:, 0, 0], Pl[:, 0, 1], Pl[:, 1, 1]) if with_predecessor_P else None
    u = bk.camera_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]), (lead[:, 0], lead[:, 1]), R, lP,
                         ekf.chi2_gate_threshold(GATE_P, 2), fuse=fuse)
    geometry = np.arange(B) >= 5
    zt = textbook_reading(z, fuse)
    with np.errstate(all="ignore"):            # R + J P_l J^T holds 1/0 where there is no geometry
        Rt = camera_effective_noise(x, lead, np.diag(R), Pl) if with_predecessor_P else np.diag(R)
    Rt = np.where(geometry[:, None, None], Rt, np.diag(R))
    ref = ekf.update(x, P, zt, camera_model, camera_jacobian, Rt, args=(lead,), residual=camera_residual,
                     gate_probability=GATE_P)
    fused = np.isfinite(zt).all(axis=1) & geometry
    assert not ref.accepted[:10].any() and 0 < (fused & ~ref.accepted).sum() < B // 4
    assert_update_is_textbook(u, ref, x, P, fused)


def _pose_considered():
    """The camera's h, H and J with the predecessor's whole pose considered (its heading has no column)."""
    def h(x, c):
        return camera_model(x, c[..., :2])

    def H(x, c):
        return camera_jacobian(x, c[..., :2])

    def J(x, c):
        Jxy = camera_jacobian_leader(x, c[..., :2])
        return np.concatenate([Jxy, np.zeros((*Jxy.shape[:-1], 1))], axis=-1)

    return h, H, J


def test_camera_consider_update_is_the_textbook_consider_update(rng):
    x, P, lead, z, fuse = camera_case(rng)
    Pl = random_covs(rng, B)
    C = random_cross(rng, P, Pl, rng.uniform(0, 1.2, B))
    R = (0.01, 0.001)
    Cl = stack(bk.cross_limit(bk.rows(C), bk.rows(P), bk.rows(Pl)), (3, 3))
    u, C_new, A, KJ = bk.camera_consider_update(bk.rows(x), bk.rows(P), (z[:, 0], z[:, 1]),
                                                (lead[:, 0], lead[:, 1]), R, bk.rows(Pl), bk.rows(Cl),
                                                ekf.chi2_gate_threshold(GATE_P, 2), fuse=fuse)
    # no geometry (the first five runs): the reading is skipped, nothing of the predecessor taken in
    assert not u.accepted[:5].any() and np.isnan(u.nis[:5]).all()
    np.testing.assert_array_equal(stack(C_new, (3, 3))[:5], Cl[:5])
    np.testing.assert_array_equal(stack(A, (3, 3))[:5], np.broadcast_to(np.eye(3), (5, 3, 3)))
    np.testing.assert_array_equal(stack(KJ, (3, 3))[:5], 0.0)
    # the rest against the textbook, as one batch
    s = slice(5, None)
    h, H, J = _pose_considered()
    lead_pose = np.concatenate([lead, rng.uniform(-np.pi, np.pi, (B, 1))], axis=1)
    zt = textbook_reading(z, fuse)[s]
    ref = ekf.consider_update(x[s], P[s], Cl[s], zt, h, H, J, np.diag(R), Pl[s], args=(lead_pose[s],),
                              residual=camera_residual, gate_probability=GATE_P)
    r, acc = ref.update, ref.update.accepted
    fused = np.isfinite(zt).all(axis=1)
    assert 0 < (fused & ~acc).sum() < B // 4, "the case must hold gated readings"
    np.testing.assert_array_equal(u.accepted[s], acc)
    close(stack(u.x, (3,))[s], r.x, "x")
    close(stack(u.P, (3, 3))[s], r.P, "P")
    np.testing.assert_allclose(u.nis[s][fused], r.nis[fused], rtol=NIS_RTOL)
    assert np.isnan(u.nis[s][~fused]).all()
    close(stack(C_new, (3, 3))[s], ref.C, "C'")
    close(stack(A, (3, 3))[s], ref.A, "A")
    KJ_ref = np.where(acc[:, None, None], r.K @ J(x[s], lead_pose[s]), 0.0)
    close(stack(KJ, (3, 3))[s], KJ_ref, "K J")


def test_what_the_limit_passes_on_changes_no_number(rng):
    """``cross_limit(..., products=True)`` hands P^-1 (and P^-1 C) to the consider update: the same bits
    whether some run's C was scaled (P^-1 C then computed again) or none was (P^-1 C passed on too)."""
    x, P, lead, z, fuse = camera_case(rng)
    Pl = random_covs(rng, B)
    C = random_cross(rng, P, Pl, rng.uniform(0, 1.2, B))
    Cl = bk.cross_limit(bk.rows(C), bk.rows(P), bk.rows(Pl))
    scaled = np.any([np.asarray(c) != r for c, r in zip(Cl, bk.rows(C), strict=True)], axis=0)
    assert 10 < scaled.sum() < B - 10
    for sel, none_scaled in ((np.arange(B), False), (np.flatnonzero(~scaled), True)):
        def pick(t, sel=sel):
            return tuple(np.asarray(np.broadcast_to(v, (B,)))[sel] for v in t)
        Cs, shared = bk.cross_limit(pick(bk.rows(C)), pick(bk.rows(P)), pick(bk.rows(Pl)), products=True)
        assert (shared[2] is not None) == none_scaled
        args = (pick(bk.rows(x)), pick(bk.rows(P)), pick(tuple(z.T)), pick(tuple(lead.T)), (0.01, 0.001),
                pick(bk.rows(Pl)), Cs, ekf.chi2_gate_threshold(GATE_P, 2))
        got = bk.camera_consider_update(*args, fuse=fuse[sel], shared=shared)
        ref = bk.camera_consider_update(*args, fuse=fuse[sel])
        for g, r in zip((*got[0].x, *got[0].P, got[0].nis, *got[1], *got[2], *got[3]),
                        (*ref[0].x, *ref[0].P, ref[0].nis, *ref[1], *ref[2], *ref[3]), strict=True):
            np.testing.assert_array_equal(g, r)


def test_cross_limit_is_the_textbook_limit_and_a_batch_is_its_rows(rng):
    P, Pl = random_covs(rng, B), random_covs(rng, B)
    C = random_cross(rng, P, Pl, rng.uniform(0, 1.5, B))
    ref = crosscov.limit_cross(C, P, Pl)
    close(stack(bk.cross_limit(bk.rows(C), bk.rows(P), bk.rows(Pl)), (3, 3)), ref, "limited C")
    scaled = ~np.all(ref == C, axis=(1, 2))
    assert 10 < scaled.sum() < B - 10, "the case must hold cross-covariances that the limit scales down"
    for i in range(0, B, 7):                    # the textbook's batch: each row what the row alone gives
        close(ref[i], crosscov.limit_cross(C[i], P[i], Pl[i]), f"row {i}", tol=1e-13)


def test_the_arithmetic_kernels_take_rows_and_are_the_textbook_bookkeeping(rng):
    a, b, c, d = (rng.standard_normal((B, 3, 3)) for _ in range(4))
    close(stack(floats.mm3(bk.rows(a), bk.rows(b)), (3, 3)), a @ b, "mm3", tol=1e-13)
    K, H = rng.standard_normal((B, 3, 2)), rng.standard_normal((B, 2, 3))
    close(stack(floats.error_transition(bk.rows(K), bk.rows(H)), (3, 3)), np.eye(3) - K @ H, "I - K H",
          tol=1e-13)
    transitions = [(b, None), (a, d)]
    T = floats.cross_predict(bk.rows(c), [bk.rows(a), bk.rows(b)],
                             [(bk.rows(M), None if N is None else bk.rows(N)) for M, N in transitions])
    for got, want in zip(T, crosscov.predict_cross(c, [a, b], transitions), strict=True):
        close(stack(got, (3, 3)), want, "T", tol=1e-12)
    S = floats.cross_update(bk.rows(a), bk.rows(b), T, (bk.rows(c),), bk.rows(d))
    T_ref = crosscov.predict_cross(c, [a, b], transitions)
    for got, want in zip(S, crosscov.update_cross(a, b, T_ref, [c], d), strict=True):
        close(stack(got, (3, 3)), want, "S", tol=1e-12)


def test_motion_cross_predict_is_the_textbook_prediction_with_the_motion_jacobian(rng):
    a, b = rng.normal(0, 0.2, B), rng.normal(0, 0.2, B)
    F = np.broadcast_to(np.eye(3), (B, 3, 3)).copy()
    F[:, 0, 2], F[:, 1, 2] = a, b
    cross = [rng.normal(size=(B, 3, 3)) for _ in range(2)]
    transitions = [tuple(rng.normal(size=(B, 3, 3)) for _ in range(2)) for _ in range(2)]
    got = bk.motion_cross_predict(a, b, [bk.rows(S) for S in cross],
                                  [(bk.rows(M), bk.rows(N)) for M, N in transitions])
    # the robot ahead of the first has no predecessor: its N never enters
    for T, want in zip(got, crosscov.predict_cross(F, cross, transitions), strict=True):
        close(stack(T, (3, 3)), want, "T", tol=1e-12)


def test_rows_and_where(rng):
    P = random_covs(rng, B)
    r = bk.rows(P)
    assert len(r) == 9 and all(v.flags.c_contiguous and v.shape == (B,) for v in r)
    np.testing.assert_array_equal(stack(r, (3, 3)), P)
    other = bk.rows(P * 2.0)
    assert bk.where(np.ones(B, bool), r, other) == r
    assert bk.where(np.zeros(B, bool), r, other) == other
    m = np.arange(B) % 2 == 0
    np.testing.assert_array_equal(stack(bk.where(m, r, other), (3, 3)), np.where(m[:, None, None], P, P * 2))
    assert bk.choice(m) is m and bk.choice(m | True) is True and bk.choice(m & False) is False

