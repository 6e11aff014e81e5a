"""Tests of lielib.registration: the closed-form registration against scipy and brute force, the
determinant fix, FRE/TRE predictions and the registration covariance against Monte Carlo, pivot
calibration and its covariance, Taylor's vector-pair rotation, ICP, and bad input.

Monte Carlo tolerances are derived, not guessed: an estimated mean is compared with its
prediction in units of its own standard error, at the z-bound that a correct prediction exceeds
with probability ALPHA over all the comparisons of one test (Bonferroni). Each test also shows a
plausible wrong prediction failing the same comparison.
"""

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from lielib import registration as rg
from lielib import se3, so3

ALPHA = 1e-6
# Exact-data recoveries: a few hundred float64 operations on coordinates of order 1-10, so
# errors of a few hundred ulps of the largest coordinate.
EXACT = 1e-11
# Two independent algorithms (SVD here, quaternion eigenvector or scipy's Kabsch there) on
# well-conditioned sets of unit-scale coordinates: they agree to ~1e-14; 1e-10 leaves room
# for the conditioning of the gap between singular values.
AGREE = 1e-10


def z_bound(m):
    return stats.norm.isf(ALPHA / (2 * m))


def mean_z(samples, predicted):
    """|mean - predicted| / standard error of the mean, per column of samples (n, m)."""
    samples = np.asarray(samples)
    se = samples.std(axis=0, ddof=1) / np.sqrt(len(samples))
    return np.abs(samples.mean(axis=0) - predicted) / se


def apply(T, P):
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], P) + T[..., None, :3, 3]


def arun_without_fix(A, B):
    """The registration as Arun et al. print it, R = V U^T, with no determinant fix."""
    X, Y = A - A.mean(0), B - B.mean(0)
    U, _, Vt = np.linalg.svd(X.T @ Y)
    R = Vt.T @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, B.mean(0) - R @ A.mean(0)
    return T


# ---------------------------------------------------------------------------------------------
# register


def test_register_recovers_exact_transform_batched():
    rng = np.random.default_rng(1)
    T = se3.random(rng, (5,), translation_scale=10.0)
    A = rng.normal(size=(5, 7, 3)) * 3
    est = rg.register(A, apply(T, A))
    np.testing.assert_allclose(est, T, atol=EXACT * 10)
    # broadcasting one A against a batch of B
    est = rg.register(A[0], apply(T, A[0]))
    np.testing.assert_allclose(est, T, atol=EXACT * 10)


def test_register_matches_scipy_align_vectors_with_weights():
    rng = np.random.default_rng(2)
    for _ in range(10):
        A = rng.normal(size=(6, 3))
        B = apply(se3.random(rng), A) + 0.1 * rng.normal(size=(6, 3))
        w = rng.uniform(0.1, 2.0, 6)
        T = rg.register(A, B, weights=w)
        a, b = w @ A / w.sum(), w @ B / w.sum()
        R_ref, _ = Rotation.align_vectors(B - b, A - a, weights=w)
        np.testing.assert_allclose(T[:3, :3], R_ref.as_matrix(), atol=AGREE)
        np.testing.assert_allclose(T[:3, 3], b - R_ref.as_matrix() @ a, atol=AGREE)


def cost(T, A, B, w=None):
    r = apply(T, A) - B
    w = np.ones(len(A)) if w is None else w
    return float(np.sum(w * np.sum(r * r, axis=-1)))


def test_register_is_the_minimum_over_a_dense_set_of_rotations():
    """Brute force: no rotation from a dense sample beats the closed form (with t optimal)."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 3))
    B = apply(se3.random(rng), A) + 0.3 * rng.normal(size=(4, 3))
    T = rg.register(A, B)
    X, Y = A - A.mean(0), B - B.mean(0)
    Rs = so3.random(rng, 200000)
    costs = np.sum((np.einsum("kij,nj->kni", Rs, X) - Y) ** 2, axis=(1, 2))
    best = cost(T, A, B)
    assert best <= costs.min() + 1e-12 * best          # rounding of a sum of squares
    # the dense sample comes close to it (so it does probe the neighbourhood of the optimum)
    assert costs.min() - best < 0.05 * best


def test_proper_rotation_when_svd_gives_a_reflection():
    """Noisy coplanar data matched to a mirror image: V U^T is a reflection (det -1)."""
    rng = np.random.default_rng(4)
    A = np.c_[rng.normal(size=(8, 2)), 0.01 * rng.normal(size=8)]
    B = A * np.array([1.0, 1.0, -1.0]) + 0.05 * rng.normal(size=(8, 3))
    naive = arun_without_fix(A, B)
    assert np.linalg.det(naive[:3, :3]) < 0           # the reflection the fix must remove
    T = rg.register(A, B)
    assert so3.is_rotation(T[:3, :3], 1e-12)           # SVD factors: orthogonal to ~1e-15
    # and it is the best rotation: scipy's align_vectors (quaternion method) agrees
    R_ref, _ = Rotation.align_vectors(B - B.mean(0), A - A.mean(0))
    # nearly planar data: the smallest singular value is small, the conditioning worse
    np.testing.assert_allclose(T[:3, :3], R_ref.as_matrix(), atol=10 * AGREE)
    # the test catches the missing fix: a proper-rotation check fails on the naive answer
    assert not so3.is_rotation(naive[:3, :3], 1e-6)


def test_register_coplanar_points_exact():
    """Exactly planar sets (rank-2 cross-covariance): the fix picks the unique rotation."""
    rng = np.random.default_rng(5)
    A = np.c_[rng.normal(size=(5, 2)), np.zeros(5)]
    T = se3.random(rng)
    np.testing.assert_allclose(rg.register(A, apply(T, A)), T, atol=EXACT)


@pytest.mark.parametrize("A, B, match", [
    (np.zeros((2, 3)), np.zeros((2, 3)), "at least 3 points"),
    (np.zeros((4, 3)), np.zeros((5, 3)), "same number of points"),
    (np.zeros((4, 2)), np.zeros((4, 2)), r"shape \(\.\.\., 3\)"),
    (np.ones(3), np.ones(3), r"shape \(\.\.\., n, 3\)"),
    (np.outer(np.arange(5.0), [1.0, 2.0, 3.0]), np.random.default_rng(0).normal(size=(5, 3)),
     "A is collinear"),
    (np.random.default_rng(0).normal(size=(5, 3)), np.outer(np.arange(5.0), [1.0, 2.0, 3.0]),
     "B is collinear"),
    (np.ones((4, 3)), np.random.default_rng(0).normal(size=(4, 3)), "A is collinear"),
])
def test_register_bad_input(A, B, match):
    with pytest.raises(ValueError, match=match):
        rg.register(A, B)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_register_rejects_non_finite(bad):
    A = np.random.default_rng(0).normal(size=(4, 3))
    B = A.copy()
    B[2, 1] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        rg.register(A, B)
    with pytest.raises(ValueError, match="NaN or inf"):
        rg.register(B, A)


def test_register_bad_weights():
    A = np.random.default_rng(0).normal(size=(4, 3))
    for w, match in (([1, 1, 1], r"shape \(\.\.\., 4\)"), ([1, -1, 1, 1], "non-negative"),
                     ([1, 1, 0, 0], "at least 3 points"), ([1, np.nan, 1, 1], "NaN or inf")):
        with pytest.raises(ValueError, match=match):
            rg.register(A, A, weights=w)


# ---------------------------------------------------------------------------------------------
# FRE, TRE and the registration covariance


def test_fre_is_the_rms_residual():
    rng = np.random.default_rng(6)
    A, B = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    T = se3.random(rng)
    r = apply(T, A) - B
    # the same formula, summed in another order: a few ulps
    assert rg.fre(A, B, T) == pytest.approx(np.sqrt(np.mean(np.sum(r**2, axis=1))), rel=1e-14)
    assert rg.fre(A, apply(T, A), T) < EXACT


def fiducial_configs(rng, k=6):
    """Random fiducial sets of 4 to 9 points with unequal spreads, and targets near and far."""
    out = []
    for _ in range(k):
        N = int(rng.integers(4, 10))
        F = rng.normal(size=(N, 3)) * rng.uniform(0.3, 2.0, 3) + rng.normal(size=3)
        targets = F.mean(0) + rng.normal(size=(3, 3)) * np.array([[0.1], [2.0], [6.0]])
        out.append((F, targets))
    return out


def simulate(F, targets, fle, n, rng):
    """n registrations of F onto a noisy copy of itself under a random pose: TRE^2 and FRE^2."""
    T = se3.random(rng)
    B = apply(T, F) + fle / np.sqrt(3) * rng.standard_normal((n,) + F.shape)
    est = rg.register(F, B)
    tre2 = np.sum((apply(est, targets) - apply(T, targets)) ** 2, axis=-1)
    fre2 = rg.fre(F, B, est) ** 2
    return tre2, fre2


def test_tre_expected_against_monte_carlo_and_wrong_formulas_fail():
    rng = np.random.default_rng(7)
    fle, n = 0.01, 4000       # FLE small against the fiducial spread: first order holds
    configs = fiducial_configs(rng)
    z = z_bound(3 * len(configs))
    worst, wrong_no_third, wrong_no_one = 0.0, 0.0, 0.0
    for F, targets in configs:
        tre2, _ = simulate(F, targets, fle, n, rng)
        pred = rg.tre_expected(F, targets, fle) ** 2
        worst = max(worst, mean_z(tre2, pred).max())
        # the formula with the 1/3 dropped, and with the "1 +" (centroid term) dropped
        N = len(F)
        ratio = (pred * N / fle**2 - 1) * 3
        wrong_no_third = max(wrong_no_third, mean_z(tre2, fle**2 / N * (1 + ratio)).max())
        wrong_no_one = max(wrong_no_one, mean_z(tre2, fle**2 / N * ratio / 3).max())
    assert worst < z
    assert wrong_no_third > z and wrong_no_one > z


def test_fre_fle_relation_against_monte_carlo():
    """E[FRE^2] = (1 - 2/N) FLE^2 (Fitzpatrick et al. 1998); (1 - 1/N) fails."""
    rng = np.random.default_rng(8)
    fle, n = 0.01, 4000
    configs = fiducial_configs(rng)
    z = z_bound(len(configs))
    for F, targets in configs:
        _, fre2 = simulate(F, targets, fle, n, rng)
        N = len(F)
        assert mean_z(fre2[:, None], (1 - 2 / N) * fle**2)[0] < z
        assert mean_z(fre2[:, None], (1 - 1 / N) * fle**2)[0] > z


def test_registration_covariance_trace_is_tre_squared():
    rng = np.random.default_rng(9)
    for F, targets in fiducial_configs(rng):
        S = rg.registration_covariance(F, 0.2)
        for r, tre in zip(targets, rg.tre_expected(F, targets, 0.2)):
            J = np.hstack([np.eye(3), -so3.hat(r)])
            # principal axes (eigh) against L^-1 (inv): two float64 routes to one number
            assert np.trace(J @ S @ J.T) == pytest.approx(tre**2, rel=1e-10)


def test_registration_covariance_against_monte_carlo_and_a_sign_error_fails():
    rng = np.random.default_rng(10)
    F = rng.normal(size=(6, 3)) * [2.0, 1.0, 0.5] + [3.0, -1.0, 2.0]   # centroid off the origin
    fle, n = 0.005, 20000
    T = se3.random(rng)
    B = apply(T, F) + fle / np.sqrt(3) * rng.standard_normal((n,) + F.shape)
    xi = se3.log(se3.inverse(T) @ rg.register(F, B))             # right perturbation
    S = rg.registration_covariance(F, fle)
    iu = np.triu_indices(6)
    prod = (xi[:, :, None] * xi[:, None, :])[:, iu[0], iu[1]]
    z = z_bound(len(iu[0]))
    assert mean_z(prod, S[iu]).max() < z
    # the same covariance with the centroid lever arm of the wrong sign (rho = delta - a x phi)
    a = F.mean(0)
    S_wrong = S.copy()
    K, Kw = so3.hat(a), -so3.hat(a)
    S_phi = S[3:, 3:]
    S_wrong[:3, :3] = S[:3, :3] - K @ S_phi @ K.T + Kw @ S_phi @ Kw.T
    S_wrong[:3, 3:], S_wrong[3:, :3] = Kw @ S_phi, (Kw @ S_phi).T
    assert mean_z(prod, S_wrong[iu]).max() > z


def test_tre_bad_input():
    F = np.random.default_rng(0).normal(size=(4, 3))
    with pytest.raises(ValueError, match="fiducials is collinear"):
        rg.tre_expected(np.outer(np.arange(4.0), [1, 0, 0]), F, 0.1)
    with pytest.raises(ValueError, match="fle_rms"):
        rg.tre_expected(F, F, -1.0)
    with pytest.raises(ValueError, match="targets"):
        rg.tre_expected(F, np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="at least 3"):
        rg.registration_covariance(F[:2], 0.1)


# ---------------------------------------------------------------------------------------------
# Taylor's rotation from vector pairs


def test_rotation_from_vector_pairs_exact_and_rank_deficient():
    rng = np.random.default_rng(11)
    R = so3.random(rng)
    a = rng.normal(size=(5, 3))
    np.testing.assert_allclose(rg.rotation_from_vector_pairs(a, a @ R.T), R, atol=EXACT)
    # three points, centred: the three vectors sum to zero, A has rank 2
    P = rng.normal(size=(3, 3))
    c = P - P.mean(0)
    with pytest.raises(ValueError, match="span less than 3"):
        rg.rotation_from_vector_pairs(c, c @ R.T)


# ---------------------------------------------------------------------------------------------
# Pivot calibration


def pivot_poses(rng, n, spread, tip=(0.01, -0.02, 0.15), pivot=(0.3, 0.1, 1.2), noise=0.0):
    """Poses of a tool whose tip (tool frame) stays at the pivot (tracker frame)."""
    tip, pivot = np.asarray(tip), np.asarray(pivot)
    R = so3.exp(rng.normal(size=(n, 3)) * spread) @ so3.exp([np.pi, 0.0, 0.0])
    p = pivot - R @ tip + noise * rng.normal(size=(n, 3))
    return se3.from_rt(R, p), tip, pivot


def test_pivot_exact_recovery_and_swapped_sign_fails():
    rng = np.random.default_rng(12)
    T, tip, pivot = pivot_poses(rng, 12, 0.4)
    b_tip, b_post, rms = rg.pivot_calibration(T)
    np.testing.assert_allclose(b_tip, tip, atol=EXACT)
    np.testing.assert_allclose(b_post, pivot, atol=EXACT)
    assert rms < EXACT
    # the system with the sign of p swapped ([R, -I] x = +p) solves a different problem
    M = np.concatenate([T[:, :3, :3], np.broadcast_to(-np.eye(3), (12, 3, 3))], -1)
    x_wrong = np.linalg.lstsq(M.reshape(-1, 6), T[:, :3, 3].reshape(-1), rcond=None)[0]
    assert np.abs(x_wrong[:3] - tip).max() > 1e-3


def test_pivot_batched():
    rng = np.random.default_rng(13)
    Ts = np.stack([pivot_poses(rng, 8, 0.5)[0] for _ in range(3)])
    b_tip, b_post, rms = rg.pivot_calibration(Ts)
    assert b_tip.shape == (3, 3) and b_post.shape == (3, 3) and rms.shape == (3,)
    np.testing.assert_allclose(b_tip[1], rg.pivot_calibration(Ts[1])[0], atol=EXACT)


def test_pivot_covariance_against_monte_carlo():
    """Noise N(0, s^2 I) on the positions: the spread of the estimates is s^2 (M^T M)^-1, and
    the residual estimate of s^2 is unbiased (3n - 6 degrees of freedom); 3n fails."""
    rng = np.random.default_rng(14)
    T0, tip, pivot = pivot_poses(rng, 10, 0.3)
    s, n = 1e-3, 4000
    noisy = np.broadcast_to(T0, (n,) + T0.shape).copy()
    noisy[..., :3, 3] += s * rng.standard_normal((n, 10, 3))
    b_tip, b_post, rms = rg.pivot_calibration(noisy)
    x = np.concatenate([b_tip, b_post], -1) - np.r_[tip, pivot]
    S = rg.pivot_covariance(T0, sigma=s)
    iu = np.triu_indices(6)
    prod = (x[:, :, None] * x[:, None, :])[:, iu[0], iu[1]]
    z = z_bound(len(iu[0]) + 2)
    assert mean_z(prod, S[iu]).max() < z
    assert mean_z(prod, 0.5 * S[iu]).max() > z            # covariance wrong by a factor
    s2_hat = np.trace(rg.pivot_covariance(noisy), axis1=-2, axis2=-1) / np.trace(
        rg.pivot_covariance(T0, sigma=1.0))
    assert mean_z(s2_hat[:, None], s**2)[0] < z
    s2_biased = 10 * rms**2 / 30                           # RSS / (3n), the biased estimate
    assert mean_z(s2_biased[:, None], s**2)[0] > z


@pytest.mark.parametrize("kind", ["too few", "one axis", "no rotation"])
def test_pivot_unobservable(kind):
    rng = np.random.default_rng(15)
    tip, pivot = np.array([0.0, 0.0, 0.15]), np.zeros(3)
    if kind == "too few":
        R = so3.random(rng, 2)
    elif kind == "one axis":
        R = so3.from_axis_angle(np.array([0.3, 0.4, 0.5]) / np.sqrt(0.5),
                                rng.uniform(-1, 1, 8)) @ so3.random(rng)
    else:
        R = np.broadcast_to(so3.random(rng), (6, 3, 3))
    T = se3.from_rt(R, pivot - R @ tip)
    match = "at least 3 poses" if kind == "too few" else "single axis"
    with pytest.raises(ValueError, match=match):
        rg.pivot_calibration(T)
    with pytest.raises(ValueError, match=match):
        rg.pivot_covariance(T)


def test_pivot_bad_input():
    with pytest.raises(ValueError, match="poses"):
        rg.pivot_calibration(np.eye(4))
    T = np.broadcast_to(np.eye(4), (4, 4, 4)).copy()
    T[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        rg.pivot_calibration(T)
    good, _, _ = pivot_poses(np.random.default_rng(0), 6, 0.5)
    with pytest.raises(ValueError, match="sigma"):
        rg.pivot_covariance(good, sigma=-1.0)


# ---------------------------------------------------------------------------------------------
# ICP


def bumpy_surface(rng, n=1500):
    """Points on a bumpy ellipsoid: no symmetry a rigid motion could slide along."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = 1 + 0.2 * np.sin(3 * d[:, 0]) * np.cos(2 * d[:, 1]) + 0.1 * d[:, 2] ** 2
    return d * r[:, None] * [1.5, 1.0, 0.7]


def test_icp_converges_from_a_small_offset_and_not_from_a_large_one():
    rng = np.random.default_rng(16)
    target = bumpy_surface(rng)
    src_true = target[rng.choice(len(target), 300, replace=False)]
    T_small = se3.exp(np.r_[0.05, -0.02, 0.03, np.radians(15) * np.array([0.6, 0.8, 0.0])])
    source = apply(se3.inverse(T_small), src_true)
    res = rg.icp(source, target, max_iter=100, tol=1e-10)
    assert res.converged
    # the source points are target points: ICP lands on the exact pose; it stops when the RMS
    # changes by less than 1e-10 of its start (~0.1), so the pose is right to ~1e-8
    np.testing.assert_allclose(res.T, T_small, atol=1e-8)
    assert res.rms < 1e-8
    # ICP never increases the RMS (up to rounding of an RMS of order 0.1)
    assert np.all(np.diff(res.history) <= 1e-12)
    T_big = se3.exp(np.r_[0.0, 0.0, 0.0, np.radians(150) * np.array([0.0, 0.6, 0.8])])
    bad = rg.icp(apply(se3.inverse(T_big), src_true), target, max_iter=100)
    assert np.linalg.norm(so3.log(bad.T[:3, :3].T @ T_big[:3, :3])) > np.radians(10)


def test_icp_bad_input():
    P = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(ValueError, match="trim"):
        rg.icp(P, P, trim=0.0)
    with pytest.raises(ValueError, match="single point sets"):
        rg.icp(P[None], P)
    with pytest.raises(ValueError, match="source is collinear"):
        rg.icp(np.outer(np.arange(5.0), [1, 1, 0]), P)


def test_cross_covariance_is_the_matrix_register_decomposes():
    rng = np.random.default_rng(17)
    A = rng.normal(size=(7, 3))
    B = apply(se3.random(rng), A) + 0.2 * rng.normal(size=(7, 3))
    w = rng.uniform(0.5, 2.0, 7)
    H = rg.cross_covariance(A, B, weights=w)
    a, b = w @ A / w.sum(), w @ B / w.sum()
    # the same sums in another order: a few ulps of entries of order 1
    np.testing.assert_allclose(H, (w[:, None] * (A - a)).T @ (B - b) / w.sum(), atol=1e-14)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    np.testing.assert_allclose(rg.register(A, B, weights=w)[:3, :3], R, atol=EXACT)
    # weights act only through their ratios
    np.testing.assert_allclose(rg.register(A, B, weights=10 * w), rg.register(A, B, weights=w),
                               atol=EXACT)
