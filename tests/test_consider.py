"""ekf.consider_update (Schmidt's consider update) against an independent reference: the joint update.

A follower's camera reading depends on its own pose and on its predecessor's position,
which it knows only through the predecessor's estimate. Updating the joint state
``[x, c]`` with covariance ``[[P, C], [C^T, P_c]]`` by the plain EKF and keeping the
rows of ``x`` must give exactly what ``consider_update`` gives, for any
cross-covariance ``C``.
"""

import numpy as np
import pytest

from lfteach import ekf
from lfteach.sensors import (
    camera_effective_noise,
    camera_jacobian,
    camera_jacobian_leader,
    camera_model,
    camera_residual,
    noise_covariance,
)

R_CAM = noise_covariance(0.05, np.radians(1.0))


def joint_covariance(rng, n=3, k=2, scale=0.2):
    A = rng.standard_normal((n + k, n + k)) * scale
    Pj = A @ A.T + 1e-3 * np.eye(n + k)
    return Pj[:n, :n], Pj[:n, n:], Pj[n:, n:], Pj


def camera_case(rng):
    x = np.array([*rng.uniform(0, 20, 2), rng.uniform(-np.pi, np.pi)])
    c = x[:2] + rng.uniform(2, 6, 2) * rng.choice([-1, 1], 2)
    z = camera_model(x, c) + rng.normal(size=2) * [0.05, 0.02]
    return x, c, z


def joint_reference(x, c, P, C, Pc, z, gate=None):
    """The plain EKF on [x, y, theta, x_c, y_c]: the camera sees both robots."""
    xj = np.concatenate([x, c])
    Pj = np.block([[P, C], [C.T, Pc]])

    def h(s):
        return camera_model(s[:3], s[3:5])

    def H(s):
        Hx = camera_jacobian(s[:3], s[3:5])
        return np.hstack([Hx, camera_jacobian_leader(s[:3], s[3:5])])

    return ekf.update(xj, Pj, z, h, H, R_CAM, residual=camera_residual, gate_probability=gate)


def consider(x, c, P, C, Pc, z, gate=None):
    return ekf.consider_update(x, P, C, z, camera_model, camera_jacobian, camera_jacobian_leader, R_CAM, Pc,
                               args=(c,), residual=camera_residual, gate_probability=gate)


@pytest.mark.parametrize("seed", range(40))
def test_consider_update_is_the_joint_update_kept_for_the_state(seed):
    rng = np.random.default_rng(seed)
    P, C, Pc, _ = joint_covariance(rng)
    x, c, z = camera_case(rng)
    ref = joint_reference(x, c, P, C, Pc, z)
    r = consider(x, c, P, C, Pc, z)
    assert r.update.accepted and ref.accepted
    np.testing.assert_allclose(r.update.x, ref.x[:3], rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.update.P, ref.P[:3, :3], rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.C, ref.P[:3, 3:], rtol=0, atol=1e-10)      # the cross block, too
    np.testing.assert_allclose(r.update.S, ref.S, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.update.K, ref.K[:3], rtol=0, atol=1e-10)
    assert r.update.nis == pytest.approx(ref.nis, rel=1e-9)
    # A = I - K H maps the prior's own error into the posterior's
    np.testing.assert_allclose(r.A, np.eye(3) - r.update.K @ camera_jacobian(x, c), atol=1e-12)


def test_without_correlation_it_is_the_folded_noise_of_erratum_6():
    rng = np.random.default_rng(3)
    P, _, Pc, _ = joint_covariance(rng)
    x, c, z = camera_case(rng)
    r = consider(x, c, P, np.zeros((3, 2)), Pc, z)
    folded = ekf.update(x, P, z, camera_model, camera_jacobian, camera_effective_noise(x, c, R_CAM, Pc),
                        args=(c,), residual=camera_residual)
    np.testing.assert_allclose(r.update.x, folded.x, atol=1e-12)
    np.testing.assert_allclose(r.update.P, folded.P, atol=1e-12)


def test_a_shared_error_is_not_averaged_away():
    """Repeating the same reading of a predecessor whose error is shared: the folded-noise filter
    keeps shrinking P (it counts the same error again), the consider filter stops at the floor
    the predecessor's uncertainty sets."""
    rng = np.random.default_rng(5)
    x, c, _ = camera_case(rng)
    Pc = np.eye(2) * 0.04
    z = camera_model(x, c)
    P0 = np.eye(3) * 0.25
    P_fold, P_cons, C = P0, P0, np.zeros((3, 2))
    for _ in range(200):
        Rm = camera_effective_noise(x, c, R_CAM, Pc)
        P_fold = ekf.update(x, P_fold, z, camera_model, camera_jacobian, Rm, args=(c,),
                            residual=camera_residual).P
        r = consider(x, c, P_cons, C, Pc, z)
        P_cons, C = r.update.P, r.C
    # Along the line of sight the range ties the follower's position to the predecessor's: however
    # often it is read, it adds no more than the predecessor's own position (0.04 m^2) to what the
    # prior knew (0.25 m^2), so the variance there cannot fall below 1 / (1/0.25 + 1/0.04).
    floor = 1.0 / (1.0 / 0.25 + 1.0 / 0.04)
    u = (c - x[:2]) / np.linalg.norm(c - x[:2])
    assert u @ P_cons[:2, :2] @ u == pytest.approx(floor, rel=0.05)
    assert u @ P_fold[:2, :2] @ u < 0.05 * floor


def test_batch_equals_rows_with_gate_and_missing_components():
    rng = np.random.default_rng(11)
    B = 24
    cases = [camera_case(rng) for _ in range(B)]
    covs = [joint_covariance(rng) for _ in range(B)]
    x = np.stack([cs[0] for cs in cases])
    c = np.stack([cs[1] for cs in cases])
    z = np.stack([cs[2] for cs in cases])
    z[::5, 1] = np.nan
    z[7, 0] += 30.0                                  # an outlier for the gate
    P, C, Pc = (np.stack([cv[i] for cv in covs]) for i in range(3))
    rb = consider(x, c, P, C, Pc, z, gate=0.99)
    assert not rb.update.accepted[7]
    np.testing.assert_array_equal(rb.C[7], C[7])
    np.testing.assert_array_equal(rb.A[7], np.eye(3))
    for i in range(B):
        r1 = consider(x[i], c[i], P[i], C[i], Pc[i], z[i], gate=0.99)
        assert r1.update.accepted == rb.update.accepted[i]
        np.testing.assert_allclose(rb.update.x[i], r1.update.x, atol=1e-12)
        np.testing.assert_allclose(rb.update.P[i], r1.update.P, atol=1e-12)
        np.testing.assert_allclose(rb.C[i], r1.C, atol=1e-12)
        if i % 5 == 0:   # a missing bearing: the joint reference fuses the range alone, too
            ref = joint_reference(x[i], c[i], P[i], C[i], Pc[i], z[i], gate=0.99)
            np.testing.assert_allclose(r1.update.x, ref.x[:3], atol=1e-10)
            np.testing.assert_allclose(r1.C, ref.P[:3, 3:], atol=1e-10)


def test_bad_shapes_are_named():
    x, P = np.zeros(3), np.eye(3)
    with pytest.raises(ValueError, match="C must be 3x2"):
        ekf.consider_update(x, P, np.zeros((3, 3)), [5.0, 0.1], camera_model, camera_jacobian,
                            camera_jacobian_leader, R_CAM, np.eye(2), args=(np.array([5.0, 0.0]),),
                            residual=camera_residual)


def test_the_float_kernel_equals_the_numpy_consider_update():
    """kernels.camera_consider_update (one robot, floats) against ekf.consider_update (numpy), with the
    predecessor's whole pose considered (its heading enters through the cross-covariance only)."""
    from lfteach._engine import floats as kernels

    def J_pose(x, c):
        return np.hstack([camera_jacobian_leader(x, c[:2]), np.zeros((2, 1))])

    def h_pose(x, c):
        return camera_model(x, c[:2])

    def H_pose(x, c):
        return camera_jacobian(x, c[:2])

    R_pair = (0.05**2, np.radians(1.0) ** 2)
    for seed in range(60):
        rng = np.random.default_rng(100 + seed)
        P, C, Pl, _ = joint_covariance(rng, n=3, k=3)
        if seed % 4 == 0:
            C = np.zeros((3, 3))
        x, c, z = camera_case(rng)
        lead = np.array([*c, rng.uniform(-np.pi, np.pi)])
        ref = ekf.consider_update(x, P, C, z, h_pose, H_pose, J_pose, np.diag(R_pair), Pl, args=(lead,),
                                  residual=camera_residual, gate_probability=0.999)
        k = kernels.camera_consider_update(tuple(x), kernels.cov_tuple(P), tuple(z), tuple(c), R_pair,
                                           kernels.cov_tuple(Pl), tuple(C.ravel()),
                                           gate=ekf.chi2_gate_threshold(0.999, 2))
        assert k.update.accepted == ref.update.accepted
        np.testing.assert_allclose(k.update.x, ref.update.x, atol=1e-11)
        np.testing.assert_allclose(np.reshape(k.update.P, (3, 3)), ref.update.P, atol=1e-11)
        np.testing.assert_allclose(np.reshape(k.C, (3, 3)), ref.C, atol=1e-11)
        np.testing.assert_allclose(np.reshape(k.A, (3, 3)), ref.A, atol=1e-11)
        assert k.update.nis == pytest.approx(ref.update.nis, rel=1e-9)
        if seed % 4 == 0:   # no correlation: the folded-noise camera kernel of erratum 6
            f = kernels.camera_update(tuple(x), kernels.cov_tuple(P), tuple(z), tuple(c), R_pair,
                                      predecessor_P=(Pl[0, 0], Pl[0, 1], Pl[1, 1]),
                                      gate=ekf.chi2_gate_threshold(0.999, 2))
            np.testing.assert_allclose(k.update.P, f.P, atol=1e-12)


def _tuple(a):
    return tuple(np.asarray(a, dtype=float).ravel().tolist())


def test_the_float_bookkeeping_equals_the_numpy_bookkeeping():
    """kernels.cross_predict / cross_update / cross_limit (tuples, one robot) against lfteach.crosscov
    (numpy), for a follower with two robots ahead, missing transitions included."""
    from lfteach import crosscov
    from lfteach._engine import floats as kernels

    rng = np.random.default_rng(21)
    for trial in range(30):
        F = np.eye(3) + rng.normal(size=(3, 3)) * 0.1
        cross = [rng.normal(size=(3, 3)) * 0.05 for _ in range(2)]
        trans = [(np.eye(3) + rng.normal(size=(3, 3)) * 0.1, None),
                 (np.eye(3) + rng.normal(size=(3, 3)) * 0.1, rng.normal(size=(3, 3)) * 0.2)]
        if trial % 5 == 0:
            trans[0] = None
        T = crosscov.predict_cross(F, cross, trans)
        as_tuples = [None if t is None else (_tuple(t[0]), None if t[1] is None else _tuple(t[1]))
                     for t in trans]
        Tk = kernels.cross_predict(_tuple(F), [_tuple(c) for c in cross], as_tuples)
        for a, b in zip(T, Tk, strict=True):
            np.testing.assert_allclose(np.reshape(b, (3, 3)), a, atol=1e-14)
        A, KJ = np.eye(3) - rng.normal(size=(3, 3)) * 0.2, rng.normal(size=(3, 3)) * 0.2
        pred_cross, pred_P = [rng.normal(size=(3, 3)) * 0.05], joint_covariance(rng)[0]
        S = crosscov.update_cross(A, KJ, T, pred_cross, pred_P)
        Sk = kernels.cross_update(_tuple(A), _tuple(KJ), Tk, [_tuple(pred_cross[0])], _tuple(pred_P))
        for a, b in zip(S, Sk, strict=True):
            np.testing.assert_allclose(np.reshape(b, (3, 3)), a, atol=1e-14)
        P, C, Pl, _ = joint_covariance(rng, n=3, k=3)
        C = C * (1.0 if trial % 2 else 3.0)          # every other one claims too much
        np.testing.assert_allclose(np.reshape(kernels.cross_limit(_tuple(C), _tuple(P), _tuple(Pl)), (3, 3)),
                                   crosscov.limit_cross(C, P, Pl), atol=1e-13)


def test_the_limit_keeps_the_joint_covariance_valid_and_leaves_a_valid_one_alone():
    from lfteach import crosscov

    rng = np.random.default_rng(8)
    untouched = 0
    for _ in range(200):
        P, C, Pl, _ = joint_covariance(rng, n=3, k=3)
        lim = crosscov.limit_cross(C, P, Pl)
        untouched += np.array_equal(lim, C)      # a C from a valid joint covariance mostly passes
        Cs = crosscov.limit_cross(C * 5.0, P, Pl)
        Y = (Cs.T @ np.linalg.solve(P, Cs))[:2, :2]
        # what the follower's error explains of the predecessor's position is at most CROSS_LIMIT of it
        assert np.linalg.eigvalsh(crosscov.CROSS_LIMIT * Pl[:2, :2] - Y).min() > -1e-12
    assert untouched > 150


def test_the_full_system_is_honest_only_with_the_cross_covariances_kept():
    """The default system through a GPS outage and a link loss (60 s, 30 runs): with the
    cross-covariances kept every robot passes the recipe; with the predecessor's covariance only
    folded into R (erratum 6 alone) both followers fail it, overconfident."""
    from lfteach import load_scenario, montecarlo

    sc = load_scenario().with_values({"simulation": {"duration": 60.0}})
    kept = montecarlo.run(sc, n_runs=30, seed=5).consistency()
    for robot, v in kept["nees"].items():
        assert v["passed"], (robot, v["reason"])
    for robot, v in kept["nis"]["camera"].items():
        assert v["passed"], (robot, v["reason"])
    ignored = montecarlo.run(sc.with_values({"estimator": {"cross_covariance": "ignored"}}), n_runs=30,
                             seed=5).consistency()
    assert ignored["nees"]["leader"]["passed"]
    for robot in ("follower_1", "follower_2"):
        v = ignored["nees"][robot]
        assert not v["passed"] and v["time_mean"] > 3.6, robot


def test_a_long_link_loss_is_not_bridged_with_stale_transitions():
    """follower_1 deaf from 0 to 20 s, follower_2 from 10 to 40 s, no GPS on the followers (20 runs).
    A lost message is bridged with the last ``(M, N)`` pairs received, but for at most
    ``BROADCAST_STALE_AFTER``: bridged for 30 s with follower_1's pair of a step in which it fused
    nothing, the cross-covariances of the robots behind follower_2 claimed most of its error as
    theirs, and when it heard again and corrected its estimate, they took its correction for their
    own: follower_3's time-mean NEES was 642 and follower_4's 70. With the transitions forgotten they
    are 3.75 and 4.0 (a transient overconfidence right after follower_2 hears again is left; the
    band is [2.5, 3.6]), and every robot whose chain was not cut passes the recipe."""
    from lfteach import load_scenario, montecarlo

    sc = load_scenario().with_values({
        "simulation": {"duration": 50.0, "map_size": 50.0},
        "leader": {"path": "circle", "speed": 0.8},
        "followers": {"count": 4, "desired_distance": 2.5, "max_speed": 1.2, "gps": False},
        "sensors": {"comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
        "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 20.0},
                   {"kind": "comm_loss", "robot": "follower_2", "start": 10.0, "end": 40.0}]})
    verdicts = montecarlo.run(sc, n_runs=20, seed=3).consistency()["nees"]
    for robot in ("leader", "follower_1", "follower_2"):
        assert verdicts[robot]["passed"], (robot, verdicts[robot]["reason"])
    for robot in ("follower_3", "follower_4"):
        assert verdicts[robot]["time_mean"] < 5.0, (robot, verdicts[robot]["reason"])
