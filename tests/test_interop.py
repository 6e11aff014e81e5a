"""lielib.interop: each converter against the other library's own operations.

Covariances are checked by Monte Carlo in the other library's coordinates: the sample covariance
is whitened by the claimed one, and each entry of the whitened matrix is compared with its exact
sampling distribution (Wishart with the mean known: n W_ii ~ chi2(n), W_ij with variance 1/n),
with a Bonferroni split of alpha over the 21 entries. A converter that swaps the halves, or takes
the wrong side, fails that test by far; the tests show it.
"""

import gtsam
import numpy as np
import pytest
from pytransform3d import transformations as pt
from pytransform3d import uncertainty as pu
from scipy import stats
from scipy.spatial.transform import RigidTransform, Rotation

from lielib import interop, quaternion, se3, so3, uncertainty

ALPHA = 1e-6  # false-alarm rate of one whitened Monte Carlo test
N_MC = 20000


def random_pose(rng, angle=1.0, size=()):
    xi = rng.normal(size=size + (6,))
    xi[..., 3:] *= angle / np.sqrt(3)
    return se3.exp(xi)


def random_covariance(rng, rot=0.02, trans=0.5):
    """Rotation variances ~rot^2 rad^2, translation ~trans^2: the two halves differ in scale,
    as in any real pose covariance, so a swap cannot hide."""
    A = rng.normal(size=(6, 6)) * np.r_[trans, trans, trans, rot, rot, rot][:, None]
    return A @ A.T + np.diag(np.r_[[trans**2] * 3, [rot**2] * 3]) * 0.1


def whitened_ok(samples, claimed, alpha=ALPHA):
    """True when zero-mean ``samples`` (n, d) are consistent with covariance ``claimed``."""
    n, d = samples.shape
    L = np.linalg.cholesky(claimed)
    z = np.linalg.solve(L, samples.T)  # whitened: N(0, I) under the claim
    W = z @ z.T / n
    m = d * (d + 1) // 2
    a = alpha / m
    lo, hi = stats.chi2.ppf([a / 2, 1 - a / 2], n) / n
    zcrit = stats.norm.ppf(1 - a / 2) / np.sqrt(n)
    diag_ok = np.all((np.diag(W) > lo) & (np.diag(W) < hi))
    off = W[np.triu_indices(d, 1)]
    return bool(diag_ok and np.all(np.abs(off) < zcrit))


def close(a, b, scale=1.0, ulps=64):
    """Agreement to a few dozen roundings of the operands' scale (products of 4x4 matrices)."""
    np.testing.assert_allclose(a, b, rtol=0, atol=ulps * np.finfo(float).eps * scale)


# ---------------------------------------------------------------------------------------------
# Monte Carlo helper: the whitened test itself must accept a right claim and reject wrong ones


def test_whitened_test_accepts_the_truth_and_rejects_a_thin_error(rng):
    S = random_covariance(rng)
    x = rng.multivariate_normal(np.zeros(6), S, size=N_MC)
    assert whitened_ok(x, S)
    w, V = np.linalg.eigh(S)
    wrong = V @ np.diag(w * np.r_[1.15, 1, 1, 1, 1, 1]) @ V.T  # 15 % off along the thinnest
    assert not whitened_ok(x, wrong)


# ---------------------------------------------------------------------------------------------
# scipy


def test_scipy_rotations_act_as_lielib_does(rng):
    R = so3.exp(rng.normal(size=(5, 3)))
    v = rng.normal(size=(5, 3))
    r = interop.to_scipy(R)
    assert isinstance(r, Rotation) and len(r) == 5
    close(r.apply(v), np.einsum("nij,nj->ni", R, v), scale=4)
    close(interop.from_scipy(r), R, scale=2)
    # scipy's own quaternion, scalar first, is lielib's up to the sign of the double cover
    q = quaternion.from_matrix(R)
    qs = r.as_quat(scalar_first=True)
    close(np.abs(np.einsum("ni,ni->n", q, qs)), np.ones(5), ulps=16)


def test_scipy_rigid_transforms_act_as_lielib_does(rng):
    T = random_pose(rng, size=(2, 3))
    p = rng.normal(size=(6, 3))
    rt = interop.to_scipy(T)
    assert isinstance(rt, RigidTransform) and len(rt) == 6
    flat = T.reshape(6, 4, 4)
    close(rt.apply(p), se3.act(flat, p), scale=8)
    close(interop.from_scipy(rt), flat, scale=4)


def test_scipy_exponential_coordinates_are_phi_first(rng):
    """scipy's RigidTransform.from_exp_coords takes (phi, rho): lielib's halves swapped."""
    xi = rng.normal(size=(4, 6))
    swapped = np.concatenate([xi[:, 3:], xi[:, :3]], axis=1)
    close(RigidTransform.from_exp_coords(swapped).as_matrix(), se3.exp(xi), scale=8)
    assert not np.allclose(RigidTransform.from_exp_coords(xi).as_matrix(), se3.exp(xi))


def test_quaternion_storage_order_against_scipy(rng):
    q = quaternion.normalize(rng.normal(size=(7, 4)))
    close(Rotation.from_quat(interop.quaternion_to_xyzw(q)).as_matrix(),
          quaternion.to_matrix(q), scale=4)
    back = interop.quaternion_from_xyzw(Rotation.from_matrix(quaternion.to_matrix(q)).as_quat())
    close(np.abs(np.einsum("ni,ni->n", back, q)), np.ones(7), ulps=16)
    # the silent mistake: a scalar-first quaternion handed to scipy as if it were scalar last
    assert not np.allclose(Rotation.from_quat(q).as_matrix(), quaternion.to_matrix(q))


# ---------------------------------------------------------------------------------------------
# GTSAM


def test_gtsam_poses_and_rotations_round_trip(rng):
    T = random_pose(rng, size=(3,))
    poses = interop.to_gtsam(T)
    assert len(poses) == 3 and all(isinstance(P, gtsam.Pose3) for P in poses)
    close(interop.from_gtsam(poses), T, scale=4)
    R = T[0, :3, :3]
    assert isinstance(interop.to_gtsam(R), gtsam.Rot3)
    close(interop.from_gtsam(interop.to_gtsam(R)), R, scale=2)


def test_gtsam_expmap_logmap_and_between_agree_with_lielib(rng):
    for xi in rng.normal(size=(10, 6)):
        g = interop.tangent_to_gtsam(xi)
        close(gtsam.Pose3.Expmap(g).matrix(), se3.exp(xi), scale=8)
        T = se3.exp(xi)
        close(interop.tangent_from_gtsam(gtsam.Pose3.Logmap(interop.to_gtsam(T))), se3.log(T),
              scale=8, ulps=256)
    A, B = random_pose(rng, size=(2,))
    between = interop.to_gtsam(A).between(interop.to_gtsam(B)).matrix()
    close(between, se3.compose(se3.inverse(A), B), scale=8)
    # without the swap, GTSAM would read the translation as a rotation
    xi = rng.normal(size=6)
    assert not np.allclose(gtsam.Pose3.Expmap(xi).matrix(), se3.exp(xi))


def test_tangent_conversions_are_inverse_and_batched(rng):
    xi = rng.normal(size=(2, 5, 6))
    g = interop.tangent_to_gtsam(xi)
    assert g.shape == xi.shape
    np.testing.assert_array_equal(g[..., :3], xi[..., 3:])  # a copy of entries: exact
    np.testing.assert_array_equal(interop.tangent_from_gtsam(g), xi)


def test_gtsam_marginals_are_lielib_right_compounding(rng):
    """A prior on x0 and a between factor x0 -> x1; GTSAM's marginal of x1, converted back,
    is lielib's first-order right compounding Ad_{T01^-1} S0 Ad^T + S01 (exact at the
    linearization point, where the factor's Jacobians are -Ad and I)."""
    T0, T01 = random_pose(rng, size=(2,))
    S0, S01 = random_covariance(rng), random_covariance(rng)
    graph = gtsam.NonlinearFactorGraph()
    cov = gtsam.noiseModel.Gaussian.Covariance
    graph.add(gtsam.PriorFactorPose3(0, interop.to_gtsam(T0),
                                     cov(interop.covariance_to_gtsam(S0))))
    graph.add(gtsam.BetweenFactorPose3(0, 1, interop.to_gtsam(T01),
                                       cov(interop.covariance_to_gtsam(S01))))
    values = gtsam.Values()
    values.insert(0, interop.to_gtsam(T0))
    values.insert(1, interop.to_gtsam(se3.compose(T0, T01)))
    marginal = gtsam.Marginals(graph, values).marginalCovariance(1)
    _, expected = uncertainty.compose(T0, S0, T01, S01, side="right")
    got = interop.covariance_from_gtsam(marginal)
    np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    # read without the swap, GTSAM's marginal is positive definite but wrong
    assert not np.allclose(marginal, expected, rtol=1e-3)


@pytest.mark.parametrize("side", ["right", "left"])
def test_gtsam_covariance_by_monte_carlo_in_gtsam_coordinates(rng, side):
    """Samples perturbed by lielib on `side`, read back with GTSAM's own localCoordinates."""
    T = random_pose(rng, angle=2.0)
    S = random_covariance(rng)
    xi = rng.multivariate_normal(np.zeros(6), S, size=N_MC)
    E = se3.exp(xi)
    samples = se3.compose(T, E) if side == "right" else se3.compose(E, T)
    P = interop.to_gtsam(T)
    local = np.array([P.localCoordinates(Q) for Q in interop.to_gtsam(samples)])
    claimed = interop.covariance_to_gtsam(S, T, side=side)
    # GTSAM's local coordinates are exact logs, so the linear map is exact: no bias term
    assert whitened_ok(local, claimed)
    other = "left" if side == "right" else "right"
    assert not whitened_ok(local, interop.covariance_to_gtsam(S, T, side=other))
    assert not whitened_ok(local, S)  # forgot the order swap
    back = interop.covariance_from_gtsam(claimed, T, side=side)
    np.testing.assert_allclose(back, S, rtol=1e-9, atol=1e-12 * np.abs(S).max())


# ---------------------------------------------------------------------------------------------
# pytransform3d


def test_pytransform3d_concatenation_matches_lielib_fourth_order(rng):
    """pytransform3d's own concat (Barfoot-Furgale, global, (omega, v)) on converted inputs,
    converted back, is lielib's compose_fourth_order (right side here)."""
    T1, T2 = random_pose(rng, angle=0.5, size=(2,))
    S1, S2 = random_covariance(rng, 0.05, 0.1), random_covariance(rng, 0.05, 0.1)
    # pytransform3d concatenates B2C after A2B: T_A2C = T_B2C T_A2B, so T1 plays B2C
    T_pt, S_pt = pu.concat_globally_uncertain_transforms(
        T2, interop.covariance_to_pytransform3d(S2, T2),
        T1, interop.covariance_to_pytransform3d(S1, T1))
    T_ll, S_ll = uncertainty.compose_fourth_order(T1, S1, T2, S2, side="right")
    close(T_pt, T_ll, scale=8)
    got = interop.covariance_from_pytransform3d(S_pt, T_pt)
    np.testing.assert_allclose(got, S_ll, rtol=1e-8, atol=1e-10 * np.abs(S_ll).max())


def test_pytransform3d_covariance_by_monte_carlo_in_its_coordinates(rng):
    """Samples drawn the way pytransform3d defines them, Exp(xi) T with its own exponential,
    read by lielib on the right: the covariance is covariance_from_pytransform3d's."""
    T = random_pose(rng, angle=2.0)
    S = random_covariance(rng)
    S_pt = interop.covariance_to_pytransform3d(S, T)
    xi = rng.multivariate_normal(np.zeros(6), S_pt, size=N_MC // 4)
    samples = np.array([pt.transform_from_exponential_coordinates(x) @ T for x in xi])
    right = se3.log(se3.compose(se3.inverse(T), samples))
    assert whitened_ok(right, interop.covariance_from_pytransform3d(S_pt, T, side="right"))
    assert not whitened_ok(right, interop.covariance_from_pytransform3d(S_pt, T, side="left"))
    assert not whitened_ok(right, S_pt)


def test_lielib_left_perturbation_is_pytransform3d_global_one(rng):
    """With no covariance on the first pose, pytransform3d moves the second one by Ad: the
    left (global) side, as the converter assumes."""
    T1, T2 = random_pose(rng, size=(2,))
    S2 = random_covariance(rng)
    _, S_pt = pu.concat_globally_uncertain_transforms(
        T2, interop.covariance_to_pytransform3d(S2, T2), T1, np.zeros((6, 6)))
    _, expected = uncertainty.compose(T1, np.zeros((6, 6)), T2, S2, side="right")
    np.testing.assert_allclose(interop.covariance_from_pytransform3d(S_pt, T1 @ T2), expected,
                               rtol=1e-8, atol=1e-10 * np.abs(expected).max())


# ---------------------------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize("call, match", [
    (lambda: interop.to_scipy(np.eye(5)), "rotation .* or a pose"),
    (lambda: interop.to_gtsam(np.diag([1.0, 1.0, -1.0])), "not a rotation"),
    (lambda: interop.to_scipy(np.full((3, 3), np.nan)), "NaN"),
    (lambda: interop.from_scipy(np.eye(3)), "Rotation or RigidTransform"),
    (lambda: interop.from_gtsam(np.eye(3)), "gtsam"),
    (lambda: interop.from_gtsam([]), "gtsam"),
    (lambda: interop.from_gtsam([gtsam.Rot3(), gtsam.Pose3()]), "mixes"),
    (lambda: interop.tangent_to_gtsam(np.zeros(5)), "xi"),
    (lambda: interop.covariance_to_gtsam(np.eye(5)), "S"),
    (lambda: interop.covariance_to_gtsam(np.eye(6), side="global"), "side"),
    (lambda: interop.covariance_to_gtsam(np.eye(6), side="left"), "mean pose"),
    (lambda: interop.covariance_from_gtsam(-np.eye(6)), "positive semi-definite"),
    (lambda: interop.covariance_to_pytransform3d(np.eye(6), None), "mean pose"),
    (lambda: interop.covariance_to_pytransform3d(np.eye(6), np.eye(3)), "T must have shape"),
    (lambda: interop.quaternion_to_xyzw(np.zeros(3)), "q"),
])
def test_bad_input_is_a_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ---------------------------------------------------------------------------------------------
# The passport's probes tell conventions apart, and the tested rows are what the converters assume


def test_probes_tell_each_convention_from_the_other(rng):
    q_first = lambda a: quaternion.from_axis_angle(np.array([0.0, 0.0, 1.0]), a)  # noqa: E731
    assert interop.probe_quaternion_order(q_first).startswith("scalar first")
    assert interop.probe_quaternion_order(lambda a: np.roll(q_first(a), -1)).startswith(
        "scalar last")
    assert interop.probe_tangent_order(se3.exp).startswith("(rho, phi)")
    assert interop.probe_tangent_order(
        lambda x: se3.exp(np.r_[x[3:], x[:3]])).startswith("(phi, rho)")
    right = lambda T, x: T @ se3.exp(x)  # noqa: E731
    left = lambda T, x: se3.exp(x) @ T  # noqa: E731
    assert interop.probe_perturbation_side(right, se3.exp).startswith("right")
    assert interop.probe_perturbation_side(left, se3.exp).startswith("left")
    with pytest.raises(ValueError):
        interop.probe_quaternion_order(lambda a: np.full(4, 0.5))


def test_passport_rows_agree_with_the_converters():
    rows = {r["library"]: r for r in interop.passport()}
    assert set(rows) >= {"lielib", "scipy", "GTSAM", "pytransform3d", "Sophus", "manif",
                         "Eigen", "ROS messages"}
    tested = [r for r in rows.values() if r["status"] == "tested"]
    assert {r["library"] for r in tested} == {"lielib", "scipy", "GTSAM", "pytransform3d"}
    assert all(r["status"].startswith("documented") for r in rows.values() if r not in tested)
    # the converters swap the halves for GTSAM and pytransform3d, move sides only for the latter
    assert rows["GTSAM"]["tangent"].startswith("(phi, rho)")
    assert rows["GTSAM"]["side"].startswith("right")
    assert rows["pytransform3d"]["tangent"].startswith("(phi, rho)")
    assert rows["pytransform3d"]["side"].startswith("left")
    assert rows["scipy"]["quaternion"].startswith("scalar last")
    assert rows["lielib"]["quaternion"].startswith("scalar first")
