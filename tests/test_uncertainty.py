"""Tests of lielib.uncertainty: Jacobians by finite differences, propagation against Monte Carlo,
the two sides through the adjoint, pytransform3d as an oracle, sample statistics, bad input.

Monte Carlo tolerances are not guessed: each entry of a sample second moment is compared with its
own standard error estimated from the same samples, at a z-bound ``Z(m)`` that a correct
prediction exceeds with probability 1e-6 over the ``m`` entries compared (Bonferroni).
"""

import numpy as np
import pytest
from pytransform3d import transformations as pt
from pytransform3d import uncertainty as pu
from scipy import stats

from lielib import se3, so3
from lielib import uncertainty as u

ALPHA = 1e-6
# (rho, phi) <-> (omega, v): pytransform3d orders twists rotation first.
P = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])
SIDES = ["right", "left"]
GROUPS = ["SE3", "SO3"]


def z_bound(m):
    return stats.norm.isf(ALPHA / (2 * m))


def mc_z(x, S_pred, centre=None):
    """Largest |sample second moment - S_pred| / standard error over the upper triangle."""
    x = x if centre is None else x - centre
    prod = x[:, :, None] * x[:, None, :]
    iu = np.triu_indices(x.shape[1])
    est = prod.mean(axis=0)[iu]
    se = prod.std(axis=0, ddof=1)[iu] / np.sqrt(len(x))
    assert np.all(se > 0)
    return np.max(np.abs(est - S_pred[iu]) / se), z_bound(len(se))


def assert_mc(x, S_pred, centre=None):
    z, bound = mc_z(x, S_pred, centre)
    assert z <= bound, f"Monte Carlo disagrees: z = {z:.2f} > {bound:.2f}"


def assert_mc_rejects(x, S_wrong, centre=None):
    # The same check must tell a wrong formula apart, or passing it would mean nothing.
    z, bound = mc_z(x, S_wrong, centre)
    assert z > bound, f"Monte Carlo cannot tell the wrong covariance apart: z = {z:.2f}"


def random_cov(rng, d, s):
    A = rng.standard_normal((d, d))
    return s ** 2 * (A @ A.T / d + 0.2 * np.eye(d))


def element(rng, group, angle=0.8, translation=1.5):
    """A generic group element: rotation angle ``angle`` about a random axis."""
    axis = rng.standard_normal(3)
    phi = angle * axis / np.linalg.norm(axis)
    if group == "SO3":
        return so3.exp(phi)
    return se3.from_rt(so3.exp(phi), translation * rng.standard_normal(3))


def dim(group):
    return 6 if group == "SE3" else 3


def G(group):
    return se3 if group == "SE3" else so3


def minus(group, X, Y, side):
    if side == "right":
        return G(group).minus(X, Y)
    return G(group).minus_left(X, Y)


def plus(group, X, d, side):
    return G(group).plus(X, d) if side == "right" else G(group).plus_left(X, d)


# ---------------------------------------------------------------------------------------------
# Jacobians by central differences


def numeric_jacobian(f, d, h=1e-6):
    cols = []
    for i in range(d):
        e = np.zeros(d)
        e[i] = h
        cols.append((f(e) - f(-e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_jacobians_match_finite_differences(rng, group, side):
    d = dim(group)
    T1, T2, T3 = (element(rng, group) for _ in range(3))
    p = rng.standard_normal(3)

    J1, J2 = u.jac_compose(T1, T2, side)
    T = T1 @ T2
    num1 = numeric_jacobian(lambda e: minus(group, T, plus(group, T1, e, side) @ T2, side), d)
    num2 = numeric_jacobian(lambda e: minus(group, T, T1 @ plus(group, T2, e, side), side), d)
    np.testing.assert_allclose(J1, num1, atol=1e-8)
    np.testing.assert_allclose(J2, num2, atol=1e-8)

    Ti = np.linalg.inv(T1)
    num = numeric_jacobian(
        lambda e: minus(group, Ti, np.linalg.inv(plus(group, T1, e, side)), side), d)
    np.testing.assert_allclose(u.jac_inverse(T1, side), num, atol=1e-8)

    def point(M, q):
        y = M[:3, :3] @ q
        return y + M[:3, 3] if group == "SE3" else y

    J_T, J_p = u.jac_act(T1, p, side)
    np.testing.assert_allclose(J_T, numeric_jacobian(
        lambda e: point(plus(group, T1, e, side), p), d), atol=1e-8)
    np.testing.assert_allclose(J_p, numeric_jacobian(lambda e: point(T1, p + e), 3), atol=1e-8)

    Tc, J = u.jac_chain([T1, T2, T3], side)
    np.testing.assert_allclose(Tc, T1 @ T2 @ T3, atol=1e-14)

    def perturbed_chain(e):
        links = [plus(group, Tk, e[k * d:(k + 1) * d], side) for k, Tk in enumerate((T1, T2, T3))]
        return minus(group, Tc, links[0] @ links[1] @ links[2], side)

    np.testing.assert_allclose(J, numeric_jacobian(perturbed_chain, 3 * d), atol=1e-8)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_plus_minus_and_inverse_action_jacobians_match_finite_differences(rng, group, side):
    d = dim(group)
    X, Y = element(rng, group), element(rng, group)
    tau = minus(group, X, Y, side)
    p = rng.standard_normal(3)
    Gp = G(group)

    def plus_(A, t):                       # X (+) tau (right) or tau [+] X (left)
        return plus(group, A, t, side)

    J_X, J_tau = u.jac_plus(X, tau, side)
    out = plus_(X, tau)
    np.testing.assert_allclose(J_X, numeric_jacobian(
        lambda e: minus(group, out, plus_(plus_(X, e), tau), side), d), atol=1e-8)
    np.testing.assert_allclose(J_tau, numeric_jacobian(
        lambda e: minus(group, out, plus_(X, tau + e), side), d), atol=1e-8)

    J_X, J_Y = u.jac_minus(X, Y, side)
    np.testing.assert_allclose(J_X, numeric_jacobian(
        lambda e: minus(group, plus_(X, e), Y, side), d), atol=1e-7)
    np.testing.assert_allclose(J_Y, numeric_jacobian(
        lambda e: minus(group, X, plus_(Y, e), side), d), atol=1e-7)
    np.testing.assert_allclose(J_tau @ J_Y, np.eye(d), atol=1e-12)   # Y = X (+) tau
    np.testing.assert_allclose(u.jac_minus(X, X, side)[1], np.eye(d), atol=1e-12)

    def inverse_point(M, q):
        y = Gp.act(np.linalg.inv(M), q) if group == "SE3" else M.T @ q
        return y

    J_T, J_p = u.jac_act_inverse(X, p, side)
    assert J_T.shape == (3, d) and J_p.shape == (3, 3)
    np.testing.assert_allclose(J_T, numeric_jacobian(
        lambda e: inverse_point(plus_(X, e), p), d), atol=1e-8)
    np.testing.assert_allclose(J_p, numeric_jacobian(lambda e: inverse_point(X, p + e), 3),
                               atol=1e-8)
    # The action of T^-1 is that of the inverse element: J_T = J_act(T^-1) jac_inverse(T).
    Xi = np.linalg.inv(X)
    np.testing.assert_allclose(J_T, u.jac_act(Xi, p, side)[0] @ u.jac_inverse(X, side),
                               atol=1e-12)


def test_jacobians_are_the_rows_of_gallo_table_16(rng):
    """Closed forms of Gallo (2022) Table 16 in (rho, phi) order, written out independently."""
    T, N = element(rng, "SE3"), element(rng, "SE3")
    p = rng.standard_normal(3)
    R, t = T[:3, :3], T[:3, 3]

    def Ad(M):
        A = np.zeros((6, 6))
        A[:3, :3] = A[3:, 3:] = M[:3, :3]
        A[:3, 3:] = so3.hat(M[:3, 3]) @ M[:3, :3]
        return A

    np.testing.assert_allclose(u.jac_inverse(T, "right"), -Ad(T), atol=1e-14)
    np.testing.assert_allclose(u.jac_inverse(T, "left"), -np.linalg.inv(Ad(T)), atol=1e-12)
    np.testing.assert_allclose(u.jac_compose(T, N, "right")[0], np.linalg.inv(Ad(N)), atol=1e-12)
    np.testing.assert_allclose(u.jac_compose(T, N, "left")[1], Ad(T), atol=1e-14)
    np.testing.assert_allclose(u.jac_act(T, p, "right")[0],
                               np.hstack([R, -R @ so3.hat(p)]), atol=1e-14)
    np.testing.assert_allclose(u.jac_act(T, p, "left")[0],
                               np.hstack([np.eye(3), -so3.hat(R @ p) - so3.hat(t)]), atol=1e-14)


# ---------------------------------------------------------------------------------------------
# First-order propagation against Monte Carlo (small noise: first order is accurate)

N_MC = 100_000
SIGMA = 0.01


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_compose_against_monte_carlo(rng, group, side):
    d = dim(group)
    T1, T2 = element(rng, group), element(rng, group)
    S1, S2 = random_cov(rng, d, SIGMA), random_cov(rng, d, SIGMA)
    T, S = u.compose(T1, S1, T2, S2, side)
    np.testing.assert_allclose(T, T1 @ T2, atol=1e-15)
    samples = u.sample(T1, S1, N_MC, rng, side) @ u.sample(T2, S2, N_MC, rng, side)
    xi = minus(group, T, samples, side)
    assert_mc(xi, S)
    other = "left" if side == "right" else "right"
    assert_mc_rejects(xi, u.compose(T1, S1, T2, S2, other)[1])


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_compose_of_a_pose_with_itself_uses_the_cross_covariance(rng, group, side):
    d = dim(group)
    T, S = element(rng, group), random_cov(rng, d, SIGMA)
    T2, S2 = u.compose(T, S, T, S, side, S12=S)
    one = u.sample(T, S, N_MC, rng, side)
    xi = minus(group, T2, one @ one, side)
    assert_mc(xi, S2)
    assert_mc_rejects(xi, u.compose(T, S, T, S, side)[1])


@pytest.mark.parametrize("side", SIDES)
def test_compose_with_a_general_cross_covariance(rng, side):
    T1, T2 = element(rng, "SE3"), element(rng, "SE3")
    S_joint = random_cov(rng, 12, SIGMA)
    S1, S2, S12 = S_joint[:6, :6], S_joint[6:, 6:], S_joint[:6, 6:]
    T, S = u.compose(T1, S1, T2, S2, side, S12=S12)
    x = rng.multivariate_normal(np.zeros(12), S_joint, size=N_MC)
    samples = plus("SE3", T1, x[:, :6], side) @ plus("SE3", T2, x[:, 6:], side)
    assert_mc(minus("SE3", T, samples, side), S)
    # The same through chain with a joint covariance.
    np.testing.assert_allclose(u.chain([T1, T2], side=side, S_joint=S_joint)[1], S,
                               rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_inverse_against_monte_carlo(rng, group, side):
    T, S = element(rng, group), random_cov(rng, dim(group), 0.05)
    Ti, Si = u.inverse(T, S, side)
    np.testing.assert_allclose(Ti @ T, np.eye(T.shape[-1]), atol=1e-14)
    xi = minus(group, Ti, np.linalg.inv(u.sample(T, S, N_MC, rng, side)), side)
    assert_mc(xi, Si)
    assert_mc_rejects(xi, S)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_act_against_monte_carlo(rng, group, side):
    T, S = element(rng, group), random_cov(rng, dim(group), SIGMA)
    p, Sp = rng.standard_normal(3), random_cov(rng, 3, SIGMA)
    y, Sy = u.act(T, S, p, Sp, side)
    samples = u.sample(T, S, N_MC, rng, side)
    q = p + rng.multivariate_normal(np.zeros(3), Sp, size=N_MC)
    ys = (samples[:, :3, :3] @ q[:, :, None])[:, :, 0]
    if group == "SE3":
        ys = ys + samples[:, :3, 3]
    assert_mc(ys, Sy, centre=y)
    assert_mc_rejects(ys, u.act(T, S, p, None, side)[1], centre=y)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_chain_against_monte_carlo(rng, group, side):
    d = dim(group)
    Ts = [element(rng, group) for _ in range(4)]
    Ss = [random_cov(rng, d, SIGMA) for _ in range(4)]
    T, S = u.chain(Ts, Ss, side)
    np.testing.assert_allclose(T, Ts[0] @ Ts[1] @ Ts[2] @ Ts[3], atol=1e-14)
    product = np.eye(T.shape[-1])
    for Tk, Sk in zip(Ts, Ss):
        product = product @ u.sample(Tk, Sk, N_MC, rng, side)
    xi = minus(group, T, product, side)
    assert_mc(xi, S)
    # A chain of two is compose.
    np.testing.assert_allclose(u.chain(Ts[:2], Ss[:2], side)[1],
                               u.compose(Ts[0], Ss[0], Ts[1], Ss[1], side)[1],
                               rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_chain_samples_have_the_first_order_covariance_of_chain(rng, group, side):
    d = dim(group)
    Ts = [element(rng, group) for _ in range(3)]
    Ss = [random_cov(rng, d, SIGMA) for _ in range(3)]
    T, S = u.chain(Ts, Ss, side)
    # No error is the nominal chain; one error is the product written out.
    np.testing.assert_allclose(u.chain_samples(Ts, np.zeros(3 * d), side), T, atol=1e-14)
    x = 0.1 * rng.standard_normal(3 * d)
    links = [plus(group, Tk, x[k * d:(k + 1) * d], side) for k, Tk in enumerate(Ts)]
    np.testing.assert_allclose(u.chain_samples(Ts, x, side), links[0] @ links[1] @ links[2],
                               atol=1e-14)
    # Statistics: the second moments of the tip error against chain(), within the Bonferroni
    # z bound of the Monte Carlo standard errors (the O(sigma^2) bias is far below them).
    S_joint = np.zeros((3 * d, 3 * d))
    for k, Sk in enumerate(Ss):
        S_joint[k * d:(k + 1) * d, k * d:(k + 1) * d] = Sk
    xi = rng.multivariate_normal(np.zeros(3 * d), S_joint, size=N_MC)
    samples = u.chain_samples(Ts, xi, side)
    assert samples.shape == (N_MC,) + T.shape
    err = minus(group, T, samples, side)
    assert_mc(err, S)
    assert_mc_rejects(err, sum(Ss))            # the links' covariances without the adjoints


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_fourth_order_chain_compounds_link_by_link(rng, group, side):
    d = dim(group)
    Ts = [element(rng, group) for _ in range(3)]
    Ss = [random_cov(rng, d, 0.2) for _ in range(3)]
    # Two links are compose_fourth_order; three are two compositions in turn.
    T2, S2 = u.fourth_order_chain(Ts[:2], Ss[:2], side)
    T2_ref, S2_ref = u.compose_fourth_order(Ts[0], Ss[0], Ts[1], Ss[1], side)
    np.testing.assert_allclose(T2, T2_ref, atol=1e-15)
    np.testing.assert_allclose(S2, S2_ref, rtol=1e-13, atol=1e-16)
    T3, S3 = u.fourth_order_chain(Ts, Ss, side)
    T3_ref, S3_ref = u.compose_fourth_order(T2_ref, S2_ref, Ts[2], Ss[2], side)
    np.testing.assert_allclose(T3, T3_ref, atol=1e-15)
    np.testing.assert_allclose(S3, S3_ref, rtol=1e-13, atol=1e-16)
    # At small sigma the fourth-order terms vanish like sigma^4 against chain()'s sigma^2.
    small = [1e-4 * Sk for Sk in Ss]
    _, S_first = u.chain(Ts, small, side)
    _, S_fourth = u.fourth_order_chain(Ts, small, side)
    assert np.max(np.abs(S_fourth - S_first)) < 1e-4 * np.max(np.abs(S_first))
    with pytest.raises(ValueError, match="one covariance per link"):
        u.fourth_order_chain(Ts, Ss[:2], side)


@pytest.mark.parametrize("side", SIDES)
def test_chain_with_correlated_links_against_monte_carlo(rng, side):
    Ts = [element(rng, "SE3") for _ in range(3)]
    S_joint = random_cov(rng, 18, SIGMA)
    T, S = u.chain(Ts, side=side, S_joint=S_joint)
    x = rng.multivariate_normal(np.zeros(18), S_joint, size=N_MC)
    product = np.eye(4)
    for k, Tk in enumerate(Ts):
        product = product @ plus("SE3", Tk, x[:, 6 * k:6 * k + 6], side)
    xi = minus("SE3", T, product, side)
    assert_mc(xi, S)
    independent = [S_joint[6 * k:6 * k + 6, 6 * k:6 * k + 6] for k in range(3)]
    assert_mc_rejects(xi, u.chain(Ts, independent, side)[1])


# ---------------------------------------------------------------------------------------------
# The two sides are the same distribution, through the adjoint


@pytest.mark.parametrize("group", GROUPS)
def test_right_and_left_results_agree_through_the_adjoint(rng, group):
    d = dim(group)
    T1, T2, T3 = (element(rng, group) for _ in range(3))
    S1, S2, S3 = (random_cov(rng, d, 0.1) for _ in range(3))
    L1, L2, L3 = u.to_left(T1, S1), u.to_left(T2, S2), u.to_left(T3, S3)
    np.testing.assert_allclose(u.to_right(T1, L1), S1, rtol=1e-12, atol=1e-16)

    T, S = u.compose(T1, S1, T2, S2, "right")
    np.testing.assert_allclose(u.to_right(T, u.compose(T1, L1, T2, L2, "left")[1]), S,
                               rtol=1e-10, atol=1e-14)
    S12 = 0.5 * np.linalg.cholesky(S1) @ np.linalg.cholesky(S2).T
    # The cross-covariance moves to the left with each pose's own adjoint.
    L12 = G(group).adjoint(T1) @ S12 @ G(group).adjoint(T2).T
    np.testing.assert_allclose(
        u.to_right(T, u.compose(T1, L1, T2, L2, "left", S12=L12)[1]),
        u.compose(T1, S1, T2, S2, "right", S12=S12)[1], rtol=1e-10, atol=1e-14)

    Ti, Si = u.inverse(T1, S1, "right")
    np.testing.assert_allclose(u.to_right(Ti, u.inverse(T1, L1, "left")[1]), Si,
                               rtol=1e-10, atol=1e-14)
    Tc, Sc = u.chain([T1, T2, T3], [S1, S2, S3], "right")
    np.testing.assert_allclose(u.to_right(Tc, u.chain([T1, T2, T3], [L1, L2, L3], "left")[1]),
                               Sc, rtol=1e-10, atol=1e-14)
    p = rng.standard_normal(3)
    np.testing.assert_allclose(u.act(T1, L1, p, side="left")[1], u.act(T1, S1, p)[1],
                               rtol=1e-10, atol=1e-14)
    T4, S4 = u.compose_fourth_order(T1, L1, T2, L2)
    np.testing.assert_allclose(u.compose_fourth_order(T1, S1, T2, S2, side="right")[1],
                               u.to_right(T4, S4), rtol=1e-10, atol=1e-14)


def test_to_left_is_the_covariance_of_the_left_perturbation(rng):
    T, S = element(rng, "SE3"), random_cov(rng, 6, 0.2)
    samples = u.sample(T, S, 2000, rng, "right")
    # Exact on every sample, not only in distribution: T Exp(xi) = Exp(Ad_T xi) T.
    np.testing.assert_allclose(se3.minus_left(T, samples),
                               se3.minus(T, samples) @ se3.adjoint(T).T, atol=1e-12)
    np.testing.assert_allclose(u.covariance(samples, T, "left", ddof=0),
                               u.to_left(T, u.covariance(samples, T, "right", ddof=0)),
                               rtol=1e-10, atol=1e-14)


# ---------------------------------------------------------------------------------------------
# Fourth order: pytransform3d as oracle, and Monte Carlo


def test_fourth_order_matches_pytransform3d(rng):
    """pytransform3d: concat_globally_uncertain_transforms(mean_A2B, cov_A2B, mean_B2C, cov_B2C)
    is B2C @ A2B with left noise, covariances in (omega, v) order. Our T1 T2 is its B2C @ A2B:
    T1 = mean_B2C, T2 = mean_A2B, and every covariance is conjugated by P."""
    for _ in range(5):
        T1, T2 = element(rng, "SE3", angle=2.0), element(rng, "SE3", angle=2.5)
        S1, S2 = random_cov(rng, 6, 0.3), random_cov(rng, 6, 0.4)
        T, S = u.compose_fourth_order(T1, S1, T2, S2)
        T_pt, S_pt = pu.concat_globally_uncertain_transforms(T2, P @ S2 @ P, T1, P @ S1 @ P)
        np.testing.assert_allclose(T, T_pt, atol=1e-14)
        np.testing.assert_allclose(S, P @ S_pt @ P, rtol=1e-10, atol=1e-12 * np.abs(S).max())


def test_first_order_matches_pytransform3d(rng):
    """concat_locally_uncertain_transforms(mean_A2B, mean_B2C, cov_A, cov_B): right noise,
    B2C @ A2B, cov_A on A2B and cov_B on B2C; invert_uncertain_transform: left noise."""
    T1, T2 = element(rng, "SE3"), element(rng, "SE3")
    S1, S2 = random_cov(rng, 6, 0.3), random_cov(rng, 6, 0.3)
    _, S_pt = pu.concat_locally_uncertain_transforms(T2, T1, P @ S2 @ P, P @ S1 @ P)
    np.testing.assert_allclose(u.compose(T1, S1, T2, S2, "right")[1], P @ S_pt @ P,
                               rtol=1e-10, atol=1e-14)
    _, Si_pt = pu.invert_uncertain_transform(T1, P @ S1 @ P)
    np.testing.assert_allclose(u.inverse(T1, S1, "left")[1], P @ Si_pt @ P, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(se3.adjoint(T1), P @ pt.adjoint_from_transform(T1) @ P, atol=1e-14)


def test_fourth_order_is_closer_to_monte_carlo_than_first_order(rng):
    T1 = se3.exp(np.array([1.0, 0.5, -0.3, 0.3, -0.2, 0.5]))
    T2 = se3.exp(np.array([0.2, -1.0, 0.4, -0.4, 0.6, 0.1]))
    s = 0.4  # rotation standard deviations of 0.2 to 0.4 rad per axis
    S1 = np.diag([0.5, 0.8, 0.3, 1.0, 0.6, 0.8]) * s ** 2
    S2 = np.diag([0.9, 0.3, 0.6, 0.5, 1.0, 0.7]) * s ** 2
    n = 200_000
    samples = u.sample(T1, S1, n, rng, "left") @ u.sample(T2, S2, n, rng, "left")
    T, S4 = u.compose_fourth_order(T1, S1, T2, S2)
    # Barfoot and Furgale's covariance is E[xi xi^T] of T = Exp(xi) T1 T2.
    xi = se3.minus_left(T, samples)
    assert_mc(xi, S4)
    S1st = u.compose(T1, S1, T2, S2, "left")[1]
    assert_mc_rejects(xi, S1st)
    S_mc = xi.T @ xi / n
    assert np.linalg.norm(S_mc - S4) < 0.5 * np.linalg.norm(S_mc - S1st)


def test_fourth_order_on_so3_is_the_rotation_block_of_se3(rng):
    R1, R2 = element(rng, "SO3", 1.0), element(rng, "SO3", 2.0)
    S1, S2 = random_cov(rng, 3, 0.3), random_cov(rng, 3, 0.3)
    R, S = u.compose_fourth_order(R1, S1, R2, S2)
    T1, T2 = se3.from_rt(R1, np.zeros(3)), se3.from_rt(R2, np.zeros(3))
    E1, E2 = np.zeros((6, 6)), np.zeros((6, 6))
    E1[3:, 3:], E2[3:, 3:] = S1, S2
    T, E = u.compose_fourth_order(T1, E1, T2, E2)
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-15)
    np.testing.assert_allclose(S, E[3:, 3:], rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(E[:3, :], 0.0, atol=1e-16)
    n = 200_000
    xr = so3.minus_left(R, u.sample(R1, S1, n, rng, "left") @ u.sample(R2, S2, n, rng, "left"))
    assert_mc(xr, S)


# ---------------------------------------------------------------------------------------------
# Sampling, mean, covariance


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_sample_has_the_requested_distribution(rng, group, side):
    T, S = element(rng, group), random_cov(rng, dim(group), 0.2)
    samples = u.sample(T, S, 50_000, rng, side)
    assert samples.shape == (50_000,) + T.shape
    assert_mc(minus(group, T, samples, side), S)
    again = u.sample(T, S, 10, np.random.default_rng(7), side)
    np.testing.assert_array_equal(again, u.sample(T, S, 10, 7, side))  # same seed, same numbers
    assert u.sample(T, S, 0, rng, side).shape == (0,) + T.shape


def test_sample_with_a_singular_covariance(rng):
    T = element(rng, "SE3")
    S = np.zeros((6, 6))
    S[3:, 3:] = random_cov(rng, 3, 0.1)  # rotation only: the translation does not move
    samples = u.sample(T, S, 20_000, rng)
    xi = se3.minus(T, samples)
    np.testing.assert_allclose(xi[:, :3], 0.0, atol=1e-13)  # rounding of T^-1 T Exp(0, phi)
    # the samples have the covariance S itself, not that of its eigenvalues
    assert_mc(xi[:, 3:], S[3:, 3:])
    assert_mc_rejects(xi[:, 3:], np.diag(np.linalg.eigvalsh(S[3:, 3:])))
    # rank 4 in directions that mix translation and rotation
    A = rng.standard_normal((6, 4)) * 0.08
    S4 = A @ A.T
    xi = se3.minus(T, u.sample(T, S4, 20_000, rng))
    assert_mc(xi, S4)
    assert_mc_rejects(xi, np.diag(np.linalg.eigvalsh(S4)))
    # nothing leaves the range of S4 but rounding: its zero eigenvalues come back as a few eps
    # of the largest, the factor takes their roots, and a draw is at most ~6 standard normals
    null = np.linalg.svd(A)[0][:, 4:]
    eps_w = 6 * np.finfo(float).eps * np.linalg.eigvalsh(S4)[-1]
    np.testing.assert_allclose(xi @ null, 0.0, atol=6 * np.sqrt(eps_w))


@pytest.mark.parametrize("group", GROUPS)
def test_mean_is_the_centre_of_symmetric_samples(rng, group):
    T0 = element(rng, group, angle=2.5)
    d = dim(group)
    steps = 0.3 * rng.standard_normal((20, d))
    Ts = np.concatenate([plus(group, T0, steps, "right"), plus(group, T0, -steps, "right")])
    Ts = Ts[rng.permutation(len(Ts))]
    np.testing.assert_allclose(u.mean(Ts), T0, atol=1e-12)


@pytest.mark.parametrize("group", GROUPS)
def test_mean_converges_and_is_equivariant(rng, group):
    T, S = element(rng, group, angle=2.0), random_cov(rng, dim(group), 0.3)
    Ts = u.sample(T, S, 500, rng)
    M = u.mean(Ts)
    # The defining property, on both sides.
    np.testing.assert_allclose(minus(group, M, Ts, "right").mean(axis=0), 0.0, atol=1e-11)
    np.testing.assert_allclose(minus(group, M, Ts, "left").mean(axis=0), 0.0, atol=1e-11)
    A, B = element(rng, group, angle=2.8), element(rng, group, angle=1.1)
    np.testing.assert_allclose(u.mean(A @ Ts), A @ M, atol=1e-10)
    np.testing.assert_allclose(u.mean(Ts @ B), M @ B, atol=1e-10)
    # A different start reaches the same mean.
    np.testing.assert_allclose(u.mean(Ts, T0=Ts[17]), M, atol=1e-11)


def test_sample_mean_is_near_the_true_mean(rng):
    T, S = element(rng, "SE3"), random_cov(rng, 6, 0.1)
    n = 20_000
    M = u.mean(u.sample(T, S, n, rng))
    # The error of the mean is about N(0, S / n): n d^2 is chi-square with 6 degrees of freedom.
    d2 = n * u.mahalanobis(M, T, S) ** 2
    assert d2 <= stats.chi2.isf(ALPHA, 6)


def test_mean_raises_when_it_does_not_converge(rng):
    Ts = u.sample(element(rng, "SE3"), random_cov(rng, 6, 0.3), 100, rng)
    with pytest.raises(u.ConvergenceError, match="did not converge in 1 iterations"):
        u.mean(Ts, max_iter=1)
    # Uniformly spread rotations converge slowly: three iterations are not enough.
    with pytest.raises(u.ConvergenceError, match="last step"):
        u.mean(so3.random(rng, 50), max_iter=3)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_covariance_recovers_the_sampling_covariance(rng, group, side):
    T, S = element(rng, group), random_cov(rng, dim(group), 0.2)
    Ts = u.sample(T, S, 20_000, rng, side)
    M = u.mean(Ts)
    C = u.covariance(Ts, M, side)
    xi = minus(group, M, Ts, side)
    np.testing.assert_allclose(C, xi.T @ xi / (len(Ts) - 1), rtol=1e-12)
    # Against the known covariance, entry by entry within the sampling error.
    assert_mc(xi, S)
    assert_mc_rejects(xi, 0.9 * S)


# ---------------------------------------------------------------------------------------------
# Mahalanobis distance and coverage


def rounding_distance(T, S):
    """The Mahalanobis distance rounding alone can put between T and T itself.

    ``Log(T^-1 T)`` is the rounding of a product of 4x4 matrices: at most ~16 eps per entry of
    size ``1 + |t|`` (a generous count of the operations), and the whitening divides it by at
    most the smallest standard deviation of ``S``.
    """
    size = 1.0 + np.linalg.norm(T[:3, 3])
    return 16 * np.finfo(float).eps * size * np.sqrt(6) / np.sqrt(np.linalg.eigvalsh(S)[0])


def test_mahalanobis_is_the_whitened_norm(rng):
    T, S = element(rng, "SE3"), random_cov(rng, 6, 0.2)
    Ts = u.sample(T, S, 50, rng)
    xi = se3.minus(T, Ts)
    expected = np.sqrt(np.einsum("ni,ij,nj->n", xi, np.linalg.inv(S), xi))
    np.testing.assert_allclose(u.mahalanobis(Ts, T, S), expected, rtol=1e-10)
    # The distance does not depend on the side the covariance is written on.
    np.testing.assert_allclose(u.mahalanobis(Ts, T, u.to_left(T, S), "left"), expected, rtol=1e-10)
    # Log(T^-1 T) is rounding, a few eps per unit of |t| (its size depends on the BLAS kernel),
    # and the distance divides it by at most the smallest standard deviation of S.
    assert u.mahalanobis(T, T, S) <= rounding_distance(T, S)


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("side", SIDES)
def test_coverage_accepts_the_right_covariance_and_rejects_a_smaller_one(rng, group, side):
    T, S = element(rng, group), random_cov(rng, dim(group), 0.1)
    Ts = u.sample(T, S, 20_000, rng, side)
    good = u.coverage(Ts, T, S, 0.95, side)
    assert abs(good.fraction - 0.95) < 4 * np.sqrt(0.95 * 0.05 / len(Ts))
    assert good.pvalue > 1e-3
    bad = u.coverage(Ts, T, 0.8 * S, 0.95, side)
    assert bad.fraction < 0.95 and bad.pvalue < ALPHA
    frac, p = u.coverage(Ts, T, S, level=0.5, side=side)
    assert p > 1e-3 and abs(frac - 0.5) < 0.02


def test_coverage_of_a_propagated_covariance(rng):
    T1, T2 = element(rng, "SE3"), element(rng, "SE3")
    S1, S2 = random_cov(rng, 6, 0.02), random_cov(rng, 6, 0.02)
    T, S = u.compose(T1, S1, T2, S2)
    samples = u.sample(T1, S1, 20_000, rng) @ u.sample(T2, S2, 20_000, rng)
    assert u.coverage(samples, T, S).pvalue > 1e-3
    # Forgetting the second pose's noise is caught.
    assert u.coverage(samples, T, u.compose(T1, S1, T2, 0.0 * S2)[1] + 1e-12 * np.eye(6)).pvalue \
        < ALPHA


# ---------------------------------------------------------------------------------------------
# GaussianPose


def test_gaussian_pose_wraps_the_functions(rng):
    T1, T2 = element(rng, "SE3"), element(rng, "SE3")
    S1, S2 = random_cov(rng, 6, 0.1), random_cov(rng, 6, 0.1)
    a, b = u.GaussianPose(T1, S1), u.GaussianPose(T2, S2)
    c = a @ b
    T, S = u.compose(T1, S1, T2, S2)
    np.testing.assert_allclose(c.mean, T)
    np.testing.assert_allclose(c.cov, S)
    assert c.side == "right" and a.to_left().side == "left"
    np.testing.assert_allclose(a.to_left().to_right().cov, S1, rtol=1e-12, atol=1e-16)
    # Mixed sides are converted to the left operand's side.
    np.testing.assert_allclose((a @ b.to_left()).cov, S, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(a.inverse().cov, u.inverse(T1, S1)[1])
    assert a.sample(5, 1).shape == (5, 4, 4)
    assert a.mahalanobis(T1) <= rounding_distance(T1, S1)
    with pytest.raises(ValueError, match="side"):
        u.GaussianPose(T1, S1, "up")
    with pytest.raises(ValueError, match="cov"):
        u.GaussianPose(T1, np.eye(3))


# ---------------------------------------------------------------------------------------------
# Batching


def test_batched_arguments_broadcast(rng):
    T1 = np.stack([element(rng, "SE3") for _ in range(4)])
    S1 = np.stack([random_cov(rng, 6, 0.1) for _ in range(4)])
    T2, S2 = element(rng, "SE3"), random_cov(rng, 6, 0.1)
    T, S = u.compose(T1, S1, T2, S2)
    assert T.shape == (4, 4, 4) and S.shape == (4, 6, 6)
    for k in range(4):
        np.testing.assert_allclose(S[k], u.compose(T1[k], S1[k], T2, S2)[1], rtol=1e-12)
    p = rng.standard_normal((4, 3))
    y, Sy = u.act(T1, S1, p)
    assert y.shape == (4, 3) and Sy.shape == (4, 3, 3)
    np.testing.assert_allclose(Sy[2], u.act(T1[2], S1[2], p[2])[1], rtol=1e-12)
    np.testing.assert_allclose(u.to_left(T1, S1)[1], u.to_left(T1[1], S1[1]), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input


def test_bad_input_raises_value_error(rng):
    T, S = element(rng, "SE3"), random_cov(rng, 6, 0.1)
    R, S3 = element(rng, "SO3"), random_cov(rng, 3, 0.1)
    not_symmetric = S.copy()
    not_symmetric[0, 1] += 1e-3
    not_psd = S - 2.0 * np.linalg.eigvalsh(S).max() * np.outer(np.eye(6)[0], np.eye(6)[0])
    cases = [
        (lambda: u.compose(T, not_symmetric, T, S), "symmetric"),
        (lambda: u.compose(T, S, T, not_psd), "positive semi-definite"),
        (lambda: u.compose(T, S3, T, S), r"\(\.\.\., 6, 6\)"),
        (lambda: u.compose(T, S, R, S3), "SE\\(3\\)"),
        (lambda: u.compose(T, S, T, S, side="middle"), "side"),
        (lambda: u.compose(T, S, T, S, side=None), "side"),
        (lambda: u.compose(T, S, T, S, S12=np.eye(3)), "S12"),
        (lambda: u.compose(T, S, T, S, S12=10.0 * np.eye(6)), "positive semi-definite"),
        (lambda: u.compose(np.stack([T, T]), np.stack([S, S, S]), T, S), "broadcast"),
        (lambda: u.inverse(np.eye(5), S), "pose"),
        (lambda: u.inverse(2.0 * T, S), "rotation"),
        (lambda: u.act(T, S, np.zeros(2)), "p"),
        (lambda: u.act(T, S, np.zeros(3), Sp=-np.eye(3)), "Sp"),
        (lambda: u.chain([T, T], [S]), "one covariance per link"),
        (lambda: u.chain([T, T], [S, S], S_joint=np.eye(12)), "exactly one"),
        (lambda: u.chain([T, T]), "exactly one"),
        (lambda: u.chain([T, T], S_joint=np.eye(6)), "S_joint"),
        (lambda: u.chain([], [], "right"), "at least one"),
        (lambda: u.chain([T, R], [S, S3]), "Ts\\[1\\]"),
        (lambda: u.to_left(T, S3), "S"),
        (lambda: u.to_right(R, not_psd), "S"),
        (lambda: u.compose_fourth_order(T, S, T, not_symmetric), "S2"),
        (lambda: u.fourth_order_terms(np.eye(4), np.eye(4)), "S1"),
        (lambda: u.fourth_order_terms(S, not_psd), "S2"),
        (lambda: u.sample(T, S, -1, rng), "n must"),
        (lambda: u.sample(T, S, 2.5, rng), "n must"),
        (lambda: u.sample(T, not_psd, 10, rng), "positive semi-definite"),
        (lambda: u.sample(T, S, 10, rng, side="global"), "side"),
        (lambda: u.mean(np.zeros((0, 4, 4))), "at least one"),
        (lambda: u.mean(T), "samples"),
        (lambda: u.mean(np.stack([T, T]), max_iter=0), "max_iter"),
        (lambda: u.mean(np.stack([T, T]), tol=-1.0), "tol"),
        (lambda: u.covariance(np.stack([T]), T), "more samples"),
        (lambda: u.covariance(np.stack([T, T]), R), "T_mean"),
        (lambda: u.mahalanobis(T, T, np.zeros((6, 6))), "positive definite"),
        (lambda: u.mahalanobis(R, T, S), "T has shape"),
        (lambda: u.coverage(np.stack([T, T]), T, S, level=1.5), "level"),
        (lambda: u.coverage(T, T, S), "samples"),
        (lambda: u.jac_act(T, np.zeros(4)), "p"),
        (lambda: u.jac_compose(T, R), "same group"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match=message):
            call()
    nan = T.copy()
    nan[0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        u.inverse(nan, S)
