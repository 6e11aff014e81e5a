"""lielib.estimation: the error-state EKF on SO(3) and SE(3).

Every covariance is checked against Monte Carlo through the exact (nonlinear) error map with
``check.covariance`` (tolerance from the Wishart standard error, Bonferroni over the entries);
means with a z-test whose critical value comes from the same Bonferroni level. Each check is
shown to fail for a plausible wrong variant: the adjoint with the wrong sign, the left instead
of the right perturbation, the noise Jacobian dropped, the reset Jacobian dropped or replaced
by Gallo's eq. (216), the correction applied on the left.
"""

from statistics import NormalDist

import numpy as np
import pytest
from scipy import stats

from lielib import estimation as est
from lielib import se3, so3
from lielib.symbolic import check
from lielib.symbolic.check import CheckFailed

F_PRED = check.formula("test.ekf_predict", "error-state EKF time update", "gallo2022lie",
                       "§4.7, eqs. (207)-(209)")
F_UPD = check.formula("test.ekf_update", "error-state EKF update with reset", "gallo2022lie",
                      "§4.7, eqs. (211)-(218)")

GROUPS = {
    "SO3": dict(exp=so3.exp, log=so3.log, ad=so3.adjoint, inv=lambda X: np.swapaxes(X, -1, -2),
                X=so3.exp([0.4, -0.9, 0.3]), tau=np.array([0.5, -0.4, 0.45]),
                scale=np.array([1.0, 2.0, 3.0])),
    "SE3": dict(exp=se3.exp, log=se3.log, ad=se3.adjoint, inv=se3.inverse,
                X=se3.exp([1.0, -2.0, 0.5, 0.4, -0.9, 0.3]),
                tau=np.array([0.8, 0.3, -0.5, 0.5, -0.4, 0.45]),
                scale=np.array([1.0, 1.5, 2.0, 1.0, 2.0, 3.0])),
}


def anisotropic(scale, sigma, seed):
    """A full covariance with standard deviations ``sigma * scale`` and random correlations."""
    rng = np.random.default_rng(seed)
    Qr = np.linalg.qr(rng.standard_normal((len(scale), len(scale))))[0]
    return sigma**2 * Qr @ np.diag(scale**2) @ Qr.T


def mean_z(samples, cov):
    """Largest |sample mean| in standard errors, and the Bonferroni critical value (alpha 1e-6)."""
    n, d = samples.shape
    z = np.abs(samples.mean(axis=0)) / np.sqrt(np.diag(cov) / n)
    return float(z.max()), NormalDist().inv_cdf(1 - 1e-6 / (2 * d))


# ---------------------------------------------------------------------------------------------
# predict


def predict_errors(g, P_scale, Q_scale):
    """Error map of one motion step: (delta, w) -> Log(X'^-1 X Exp(delta) Exp(tau + w))."""
    X, tau = g["X"], g["tau"]
    X1 = X @ g["exp"](tau)
    d = len(tau)

    def errors(s):
        truth = X @ g["exp"](s[:, :d]) @ g["exp"](tau + s[:, d:])
        return g["log"](g["inv"](X1) @ truth)
    return errors


@pytest.mark.parametrize("name", GROUPS)
@pytest.mark.parametrize("which", ["state", "noise"])
def test_predict_covariance_matches_monte_carlo(name, which):
    g = GROUPS[name]
    d = len(g["tau"])
    P = anisotropic(g["scale"], 0.01, 1) if which == "state" else np.zeros((d, d))
    Q = anisotropic(g["scale"][::-1], 0.01, 2) if which == "noise" else np.zeros((d, d))
    X1, P1 = est.predict(g["X"], P, g["tau"], Q)
    np.testing.assert_allclose(X1, g["X"] @ g["exp"](g["tau"]), rtol=0, atol=1e-14)
    cov = np.block([[P, np.zeros((d, d))], [np.zeros((d, d)), Q]])
    check.covariance(F_PRED, predict_errors(g, P, Q), cov, P1, seed=3)


def wrong_predictions(g, P, Q):
    """Plausible mistakes: Ad with the wrong sign, the left-perturbation formula, no J_r on Q."""
    tau, X = g["tau"], g["X"]
    X1 = X @ g["exp"](tau)
    Ad_plus, J = g["ad"](g["exp"](tau)), est.reset_jacobian(X, tau)
    Ad_X1 = g["ad"](X1)
    return {
        "Ad sign": Ad_plus @ P @ Ad_plus.T + J @ Q @ J.T,
        "left": P + Ad_X1 @ J @ Q @ J.T @ Ad_X1.T,
        "no J_r": np.linalg.inv(Ad_plus) @ P @ np.linalg.inv(Ad_plus).T + Q,
    }


@pytest.mark.parametrize("name", GROUPS)
@pytest.mark.parametrize("variant", ["Ad sign", "left", "no J_r"])
def test_predict_check_fails_for_wrong_variants(name, variant):
    g = GROUPS[name]
    d = len(g["tau"])
    # "no J_r" only shows in the noise, the other two in both: test each where it shows.
    P = anisotropic(g["scale"], 0.01, 1) if variant != "no J_r" else np.zeros((d, d))
    Q = anisotropic(g["scale"][::-1], 0.01, 2)
    wrong = wrong_predictions(g, P, Q)[variant]
    cov = np.block([[P, np.zeros((d, d))], [np.zeros((d, d)), Q]])
    with pytest.raises(CheckFailed):
        check.covariance(F_PRED, predict_errors(g, P, Q), cov, wrong, seed=3)


def test_predict_batches_like_a_loop():
    rng = np.random.default_rng(5)
    X = so3.exp(rng.normal(size=(4, 3)))
    tau = rng.normal(size=(4, 3))
    P, Q = anisotropic(np.ones(3), 0.1, 6), anisotropic(np.ones(3), 0.05, 7)
    Xb, Pb = est.predict(X, P, tau, Q)
    for i in range(4):
        Xi, Pi = est.predict(X[i], P, tau[i], Q)
        np.testing.assert_allclose(Xb[i], Xi, rtol=0, atol=1e-14)   # same products, any order
        np.testing.assert_allclose(Pb[i], Pi, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# update and reset


def posterior(P, H, R, z):
    """Exact posterior of delta for z = H delta + v, delta ~ N(0, P), v ~ N(0, R): the Gaussian
    conditional of the joint (delta, z), written from the joint covariance, not from the gain."""
    Sxy, Syy = P @ H.T, H @ P @ H.T + R
    return Sxy @ np.linalg.solve(Syy, z), P - Sxy @ np.linalg.solve(Syy, Sxy.T)


def update_case(name):
    """A prior of 0.4 rad and 0.4 m, and an accurate linear measurement of the perturbation: the
    posterior correction is large (|dx| ~ 0.5), the posterior error small (~0.01)."""
    g = GROUPS[name]
    d = len(g["tau"])
    P = anisotropic(g["scale"], 0.2, 11)
    H = np.eye(d)[: d - 1] + 0.1 * np.random.default_rng(12).standard_normal((d - 1, d))
    H = np.vstack([H, np.ones(d) / d])
    R = anisotropic(np.ones(d), 0.01, 13)
    z = np.linspace(0.2, -0.15, d)
    return g, P, H, R, z


def update_errors(g, X_plus, m, C):
    """Error at X_plus of the truth X Exp(delta), delta ~ N(m, C) the exact posterior."""
    def errors(s):
        return g["log"](g["inv"](X_plus) @ g["X"] @ g["exp"](m + s))
    return errors


def updated(name):
    """The update case of ``name`` run through est.update, with its exact posterior N(m, C)."""
    g, P, H, R, z = update_case(name)
    m, C = posterior(P, H, R, z)
    X_plus, P_plus = est.update(g["X"], P, z, np.zeros(len(z)), H, R)
    return g, m, C, X_plus, P_plus


@pytest.mark.parametrize("name", GROUPS)
def test_update_posterior_error_matches_monte_carlo(name):
    g, m, C, X_plus, P_plus = updated(name)
    check.covariance(F_UPD, update_errors(g, X_plus, m, C), C, P_plus, seed=14)


@pytest.mark.parametrize("name", GROUPS)
@pytest.mark.parametrize("variant", ["no reset", "Gallo (216)", "J_l"])
def test_update_check_fails_without_the_right_reset(name, variant):
    g, m, C, X_plus, P_plus = updated(name)
    d = len(m)
    J = est.reset_jacobian(g["X"], m)
    P_joseph = np.linalg.solve(J, np.linalg.solve(J, P_plus).T)       # undo the reset
    D = {"no reset": np.eye(d), "Gallo (216)": np.linalg.inv(g["ad"](g["exp"](m))),
         "J_l": J.T if name == "SO3" else se3.jac_left(m)}[variant]
    with pytest.raises(CheckFailed):
        check.covariance(F_UPD, update_errors(g, X_plus, m, C), C, D @ P_joseph @ D.T, seed=14)


@pytest.mark.parametrize("name", GROUPS)
@pytest.mark.parametrize("side", ["right", "left"])
def test_update_error_has_zero_mean_only_with_the_correction_on_the_right(name, side):
    """X Exp(dx), as derived, leaves an error of mean zero; Exp(dx) X (the correction on the
    left) leaves it off centre, and the same mean test rejects it."""
    g, m, C, X_plus, P_plus = updated(name)
    X_corrected = X_plus if side == "right" else g["exp"](m) @ g["X"]
    e = update_errors(g, X_corrected, m, C)(np.random.default_rng(15).multivariate_normal(
        np.zeros(len(m)), C, 20_000))
    zmax, zcrit = mean_z(e, P_plus)
    assert (zmax < zcrit) == (side == "right"), (zmax, zcrit)


def test_gain_and_joseph_match_the_posterior():
    """For the linear model the gain is the conditional-mean map and the Joseph form the
    conditional covariance (the reset aside): exact linear algebra, to rounding."""
    g, P, H, R, z = update_case("SE3")
    m, C = posterior(P, H, R, z)
    K = est.gain(P, H, est.innovation_covariance(P, H, R))
    np.testing.assert_allclose(K @ z, m, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(est.joseph(P, K, H, R), C, rtol=1e-9, atol=1e-14)


def test_joseph_is_the_error_covariance_for_any_gain():
    rng = np.random.default_rng(21)
    P, R = anisotropic(np.array([1.0, 2.0, 3.0]), 0.3, 22), anisotropic(np.ones(2), 0.1, 23)
    H, K = rng.standard_normal((2, 3)), 0.3 * rng.standard_normal((3, 2))  # not the optimal gain

    def errors(s):
        delta, v = s[:, :3], s[:, 3:]
        return delta - (delta @ H.T + v) @ K.T
    cov = np.block([[P, np.zeros((3, 2))], [np.zeros((2, 3)), R]])
    check.covariance(F_UPD, errors, cov, est.joseph(P, K, H, R), seed=24)
    with pytest.raises(CheckFailed):               # the "short form" holds for the optimal K only
        check.covariance(F_UPD, errors, cov, P - K @ H @ P, seed=24)


def test_reset_is_the_update_step():
    g, P, H, R, z = update_case("SO3")
    K = est.gain(P, H, est.innovation_covariance(P, H, R))
    X1, P1 = est.update(g["X"], P, z, np.zeros(3), H, R)
    X2, P2 = est.reset(g["X"], est.joseph(P, K, H, R), K @ z)
    np.testing.assert_allclose(X1, X2, rtol=0, atol=1e-14)
    np.testing.assert_allclose(P1, P2, rtol=0, atol=1e-15)


def test_reset_jacobian_is_the_derivative_of_plus():
    rng = np.random.default_rng(31)
    for X, dx in ((so3.exp([0.1, 0.2, 0.3]), rng.normal(size=3)),
                  (se3.exp(rng.normal(size=6)), rng.normal(size=6))):
        log, exp = (so3.log, so3.exp) if X.shape == (3, 3) else (se3.log, se3.exp)
        inv = np.linalg.inv(exp(dx))
        check.jacobian(F_UPD, lambda x, e: log(inv @ exp(x + e)),
                       lambda x: est.reset_jacobian(X, x), [dx])


# ---------------------------------------------------------------------------------------------
# measurement models


U = np.array([0.3, -0.5, 0.8])


def vector_reading(X, e):
    exp = so3.exp if X.shape == (3, 3) else se3.exp
    return (X @ exp(e))[:3, :3].T @ U


MEASUREMENTS = {
    "vector, SO(3)": (vector_reading, lambda X: est.vector_measurement(X, U)[1],
                      list(so3.random(np.random.default_rng(51), 3))),
    "vector, SE(3)": (vector_reading, lambda X: est.vector_measurement(X, U)[1],
                      list(se3.random(np.random.default_rng(52), 3))),
    "position": (lambda T, e: (T @ se3.exp(e))[:3, 3], lambda T: est.position_measurement(T)[1],
                 list(se3.random(np.random.default_rng(53), 3))),
}


@pytest.mark.parametrize("name", MEASUREMENTS)
def test_measurement_jacobians_match_finite_differences(name):
    func, J, points = MEASUREMENTS[name]
    check.jacobian(F_UPD, func, J, points)
    h = est.vector_measurement(points[0], U)[0] if "vector" in name else \
        est.position_measurement(points[0])[0]
    np.testing.assert_allclose(h, func(points[0], np.zeros(J(points[0]).shape[-1])),
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("name, wrong", [
    ("vector, SO(3)", lambda X: -est.vector_measurement(X, U)[1]),             # sign
    ("vector, SO(3)", lambda X: so3.hat(U)),                                    # world frame
    ("position", lambda T: np.hstack([np.eye(3), np.zeros((3, 3))])),          # R dropped
    ("position", lambda T: np.hstack([np.zeros((3, 3)), T[:3, :3]])),          # (phi, rho) order
])
def test_measurement_jacobian_check_fails_for_wrong_variants(name, wrong):
    func, _, points = MEASUREMENTS[name]
    with pytest.raises(CheckFailed):
        check.jacobian(F_UPD, func, wrong, points)


def test_update_batches_like_a_loop():
    rng = np.random.default_rng(54)
    X = so3.exp(rng.normal(size=(4, 3)))
    P = anisotropic(np.array([1.0, 2.0, 3.0]), 0.1, 55)
    h, H = est.vector_measurement(X, U)
    z = h + 0.05 * rng.normal(size=(4, 3))
    Rm = 0.05**2 * np.eye(3)
    Xb, Pb = est.update(X, P, z, h, H, Rm)
    for i in range(4):
        Xi, Pi = est.update(X[i], P, z[i], h[i], H[i], Rm)
        np.testing.assert_allclose(Xb[i], Xi, rtol=0, atol=1e-14)   # same products, any order
        np.testing.assert_allclose(Pb[i], Pi, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# consistency statistics


def test_nees_of_exact_samples_is_chi_square():
    rng = np.random.default_rng(41)
    T = se3.exp([0.3, -0.2, 1.0, 0.5, 0.1, -0.7])
    P = anisotropic(GROUPS["SE3"]["scale"], 0.05, 42)
    xi = rng.multivariate_normal(np.zeros(6), P, 5000)
    q = est.nees(T @ se3.exp(xi), T, P)
    assert stats.kstest(q, stats.chi2(6).cdf).pvalue > 1e-6
    assert stats.kstest(q, stats.chi2(5).cdf).pvalue < 1e-6       # the wrong dof is seen


def test_nis_and_average_band():
    rng = np.random.default_rng(43)
    S = anisotropic(np.array([1.0, 3.0]), 0.2, 44)
    r = rng.multivariate_normal(np.zeros(2), S, (2000, 50))
    avg = est.nis(r, S).mean(axis=1)                               # 2000 averages over 50 runs
    lo, hi = est.average_band(2, 50)
    inside = int(np.count_nonzero((avg >= lo) & (avg <= hi)))
    assert stats.binomtest(inside, 2000, 0.95).pvalue > 1e-6
    inside_wrong = int(np.count_nonzero((1.3 * avg >= lo) & (1.3 * avg <= hi)))  # S 30 % small
    assert stats.binomtest(inside_wrong, 2000, 0.95).pvalue < 1e-6


# ---------------------------------------------------------------------------------------------
# bad input


R0, P3 = so3.exp([0.1, 0.2, 0.3]), np.eye(3) * 1e-2


@pytest.mark.parametrize("args, match", [
    ((R0, np.array([[1e-2, 1e-3, 0], [0, 1e-2, 0], [0, 0, 1e-2]]), np.zeros(3), P3), "symmetric"),
    ((R0, np.diag([1e-2, -1e-2, 1e-2]), np.zeros(3), P3), "semi-definite"),
    ((R0, P3, np.zeros(3), np.diag([1.0, np.nan, 1.0])), "NaN"),
    ((R0, P3, np.array([0.0, np.nan, 0.0]), P3), "NaN"),
    ((R0, np.eye(6), np.zeros(3), P3), r"\(\.\.\., 3, 3\)"),
    ((R0, P3, np.zeros(6), P3), r"tau must have shape \(\.\.\., 3\)"),
    ((np.eye(4), P3, np.zeros(3), P3), r"P must have shape \(\.\.\., 6, 6\)"),
    ((R0 * 1.1, P3, np.zeros(3), P3), "not a rotation"),
    ((so3.exp(np.zeros((2, 3))), np.broadcast_to(P3, (3, 3, 3)), np.zeros(3), P3), "broadcast"),
])
def test_predict_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        est.predict(*args)


@pytest.mark.parametrize("z, h, H, R, match", [
    (np.zeros(2), np.zeros(3), np.ones((2, 3)), np.eye(2), r"h must have shape \(\.\.\., 2\)"),
    (np.zeros(2), np.zeros(2), np.ones((2, 6)), np.eye(2), r"H must have shape \(\.\.\., 2, 3\)"),
    (np.zeros(2), np.zeros(2), np.ones((2, 3)), np.eye(3), r"R must have shape \(\.\.\., 2, 2\)"),
    (np.zeros(2), np.zeros(2), np.ones((2, 3)), np.diag([1.0, -1.0]), "semi-definite"),
    (np.array([0.0, np.inf]), np.zeros(2), np.ones((2, 3)), np.eye(2), "NaN or inf"),
    (np.zeros(2), np.zeros(2), np.ones((2, 3)), np.zeros((2, 2)), "singular"),
])
def test_update_rejects_bad_input(z, h, H, R, match):
    P = np.diag([1e-2, 1e-2, 0.0])                     # singular prior, so R = 0 makes S singular
    H = H * np.array([1.0, 0.0, 0.0]) if match == "singular" else H
    with pytest.raises(ValueError, match=match):
        est.update(R0, P, z, h, H, R)


def test_consistency_statistics_reject_bad_input():
    with pytest.raises(ValueError, match="positive definite"):
        est.nis(np.ones(2), np.diag([1.0, 0.0]))
    with pytest.raises(ValueError, match="X_true"):
        est.nees(np.eye(4), R0, P3)
    with pytest.raises(ValueError, match="runs"):
        est.average_band(3, 0)
    with pytest.raises(ValueError, match="level"):
        est.average_band(3, 10, level=1.5)
    with pytest.raises(ValueError, match=r"u must have shape \(\.\.\., 3\)"):
        est.vector_measurement(R0, np.ones(2))
    with pytest.raises(ValueError, match="T must have shape"):
        est.position_measurement(R0)
