"""lielib.symbolic: the sympy counterparts agree with lielib, and every check passes on a right
formula and raises on a wrong one (a sign flip, a missing term, a wrong Jacobian, a wrong
covariance); the Monte Carlo tolerance follows from statistics; records survive the trip
through HTML and JSON."""

import json
import math
import re
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from scipy import stats
from scipy.linalg import block_diag

from lielib import dualquat, quaternion, se3, so3
from lielib import uncertainty as u
from lielib.symbolic import cases, check, dual as D, dualquat as SDQ, quaternion as SQ
from lielib.symbolic import se3 as SE, so3 as S, scalar, vector, zero
from lielib.symbolic.check import CheckFailed

n, a, b, v, w = (vector(x) for x in "nabvw")
theta, t = scalar("theta"), scalar("t")
UNIT = [check.unit(n)]
I3 = sp.eye(3)
F = check.formula("test.formula", "a formula the tests check", "gallo2022lie", "§5.3")


def numeric(expr, symbols):
    """Float evaluation of a sympy matrix at numpy values of its symbols."""
    f = sp.lambdify(symbols, expr, modules="numpy")
    return lambda *vals: np.array(f(*vals), dtype=float)


# ---------------------------------------------------------------------------------------------
# The sympy counterparts are the formulas lielib computes


def test_so3_counterparts_match_lielib(rng):
    wv = rng.standard_normal(3)
    subs = dict(zip(w, wv))
    for sym, num in [(S.hat(w), so3.hat(wv)), (S.exp(w), so3.exp(wv)),
                     (S.jac_left(w), so3.jac_left(wv)), (S.jac_right(w), so3.jac_right(wv)),
                     (S.jac_left_inv(w), so3.jac_left_inv(wv)),
                     (S.jac_right_inv(w), so3.jac_right_inv(wv)),
                     (S.from_cayley(w), so3.from_cayley(wv)),
                     (S.from_cayley_closed(w), so3.from_cayley(wv))]:
        np.testing.assert_allclose(np.array(sym.subs(subs), dtype=float), num, atol=1e-13)
    R = so3.exp(wv)
    Rs = sp.Matrix(R)
    np.testing.assert_allclose(np.array(S.to_cayley(Rs), dtype=float).ravel(), so3.to_cayley(R),
                               atol=1e-12)
    np.testing.assert_allclose(np.array(S.log(Rs), dtype=float).ravel(), so3.log(R), atol=1e-12)
    np.testing.assert_allclose(np.array(S.vee(S.hat(w)).subs(subs), dtype=float).ravel(), wv)
    axis = wv / np.linalg.norm(wv)
    for form in (S.rodrigues, S.exp_axis_angle):
        np.testing.assert_allclose(np.array(form(sp.Matrix(axis), 0.7), dtype=float),
                                   so3.from_axis_angle(axis, 0.7), atol=1e-14)


def test_se3_counterparts_match_lielib(rng):
    xi_v = rng.standard_normal(6)
    xi = vector("xi", 6)
    subs = dict(zip(xi, xi_v))
    T = se3.exp(xi_v)
    for sym, num in [(SE.hat(xi), se3.hat(xi_v)), (SE.exp(xi), T), (SE.exp_gallo(xi), T),
                     (SE.q_matrix(xi), se3.q_matrix(xi_v)), (SE.jac_left(xi), se3.jac_left(xi_v)),
                     (SE.jac_right(xi), se3.jac_right(xi_v)),
                     (SE.adjoint(sp.Matrix(T)), se3.adjoint(T))]:
        np.testing.assert_allclose(np.array(sym.subs(subs), dtype=float), num, atol=1e-12)
    np.testing.assert_allclose(np.array(SE.vee(SE.hat(xi)).subs(subs), dtype=float).ravel(), xi_v)
    # the series of the matrix exponential converges to the closed form
    np.testing.assert_allclose(np.array(SE.exp_series(sp.Matrix(xi_v), 30), dtype=float), T,
                               atol=1e-10)


def test_curly_hat_is_the_commutator():
    x1, x2 = vector("x", 6), vector("y", 6)
    lhs = SE.hat(x1) * SE.hat(x2) - SE.hat(x2) * SE.hat(x1)
    assert sp.expand(lhs - SE.hat(SE.curly_hat(x1) * x2)) == sp.zeros(4, 4)


def test_quaternion_counterparts_match_lielib(rng):
    pv, qv = rng.standard_normal(4), rng.standard_normal(4)
    p, q = SQ.quaternion("p"), SQ.quaternion("q")
    subs = {**dict(zip(p, pv)), **dict(zip(q, qv))}
    num = lambda e: np.array(e.subs(subs), dtype=float).ravel()
    np.testing.assert_allclose(num(SQ.multiply(p, q)), quaternion.multiply(pv, qv), atol=1e-14)
    np.testing.assert_allclose(num(SQ.conjugate(q)), quaternion.conjugate(qv))
    np.testing.assert_allclose(num(SQ.left_matrix(p) * q), quaternion.multiply(pv, qv), atol=1e-14)
    np.testing.assert_allclose(num(SQ.right_matrix(q) * p), quaternion.multiply(pv, qv), atol=1e-14)
    qu = qv / np.linalg.norm(qv)
    np.testing.assert_allclose(np.array(SQ.to_matrix(sp.Matrix(qu)), dtype=float),
                               quaternion.to_matrix(qu), atol=1e-14)
    vv = rng.standard_normal(3)
    np.testing.assert_allclose(np.array(SQ.rotate(sp.Matrix(qu), sp.Matrix(vv)), dtype=float).ravel(),
                               quaternion.rotate(qu, vv), atol=1e-14)
    # R v = q v q* exactly, for any unit quaternion (Gallo eq. 250)
    check.identity(F, SQ.to_matrix(q) * v, SQ.rotate(q, v), assume=[check.unit(q)])
    check.identity(F, SQ.to_matrix(SQ.from_axis_angle(n, theta)), S.rodrigues(n, theta),
                   assume=UNIT)


def test_dual_numbers_follow_eps_squared_zero():
    x, y, u, z, e = sp.symbols("x y u z e", real=True)
    p, q = D.Dual(x, y), D.Dual(u, z)
    prod = p * q
    assert sp.expand(prod.re - x * u) == 0 and sp.expand(prod.du - (x * z + y * u)) == 0
    assert (p / q) * q == p
    assert D.from_expr(sp.expand((x + e * y) * (u + e * z)), e) == prod
    assert D.from_expr(sp.sin(x + e * y), e) == D.sin(p)
    assert (p ** 3) == p * p * p and (p ** -1) * p == D.Dual(1, 0)
    assert D.sqrt(p) * D.sqrt(p) == p
    assert (p - q).conjugate() == D.Dual(x - u, z - y)
    with pytest.raises(ValueError, match="real part is zero"):
        p / D.Dual(0, 1)


def test_dual_quaternion_counterparts_match_lielib(rng):
    R, tv = so3.random(rng), rng.standard_normal(3)
    dq = dualquat.from_rt(R, tv)
    q = sp.Matrix(dq[:4])
    sdq = SDQ.from_qt(q, sp.Matrix(tv))
    np.testing.assert_allclose(np.array(sdq, dtype=float).ravel(), dq, atol=1e-14)
    np.testing.assert_allclose(np.array(SDQ.translation(sdq), dtype=float).ravel(), tv, atol=1e-13)
    pv = rng.standard_normal(3)
    np.testing.assert_allclose(np.array(SDQ.act(sdq, sp.Matrix(pv)), dtype=float).ravel(),
                               R @ pv + tv, atol=1e-13)
    dq2 = dualquat.from_rt(so3.random(rng), rng.standard_normal(3))
    prod = SDQ.multiply(sdq, sp.Matrix(dq2))
    np.testing.assert_allclose(np.array(prod, dtype=float).ravel(), dualquat.multiply(dq, dq2),
                               atol=1e-13)
    # the Dual view of the eight numbers is the same algebra
    X, Y = SDQ.dual_quaternion("X"), SDQ.dual_quaternion("Y")
    xs, ys = SDQ.as_duals(X), SDQ.as_duals(Y)
    w1, x1, y1, z1 = xs
    w2, x2, y2, z2 = ys
    hamilton = [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]
    assert sp.expand(SDQ.from_duals(hamilton) - SDQ.multiply(X, Y)) == sp.zeros(8, 1)
    assert SDQ.conjugate_dual(X)[4:, :] == -X[4:, :]
    assert SDQ.conjugate_both(X)[5:, :] == X[5:, :]


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="3-vector"):
        S.hat(vector("x", 4))
    with pytest.raises(ValueError, match="3x3"):
        S.vee(sp.eye(4))
    with pytest.raises(ValueError, match="square"):
        S.exp_series(sp.ones(2, 3), 2)
    with pytest.raises(ValueError, match="6-vector"):
        SE.exp(vector("x", 5))


# ---------------------------------------------------------------------------------------------
# The exact zero test


def test_zero_decides_the_book_identities():
    assert zero.is_zero_matrix(S.rodrigues(n, theta) - S.exp_axis_angle(n, theta), UNIT)[0]
    assert zero.is_zero_matrix(S.from_cayley_closed(sp.tan(theta / 2) * n) - S.rodrigues(n, theta),
                               UNIT)[0]
    assert zero.is_zero(sp.sin(3 * t) - 3 * sp.sin(t) + 4 * sp.sin(t) ** 3)[0]
    assert zero.is_zero(sp.tan(t) - 2 * sp.tan(t / 2) / (1 - sp.tan(t / 2) ** 2))[0]
    # without the unit constraint the same difference is not zero
    assert not zero.is_zero_matrix(S.rodrigues(n, theta) - S.exp_axis_angle(n, theta))[0]
    assert not zero.is_zero(sp.sin(t) ** 2 - sp.cos(t) ** 2)[0]


def test_unit_constraint_samples_exact_unit_vectors():
    import mpmath
    with mpmath.workdps(50):
        pt = check.unit(n).sample(np.random.default_rng(0))
        assert abs(sum(x * x for x in pt.values()) - 1) < mpmath.mpf(10) ** -45
    with pytest.raises(ValueError, match="plain symbols"):
        check.unit(n * 2)


# ---------------------------------------------------------------------------------------------
# identity


def test_identity_proves_a_right_formula_and_rejects_a_sign_flip():
    ok = check.identity(F, S.exp_axis_angle(n, theta), S.rodrigues(n, theta), assume=UNIT)
    assert ok.passed and ok.status == "proved"
    with pytest.raises(CheckFailed, match="differ") as err:
        check.identity(F, S.exp_axis_angle(n, -theta), S.rodrigues(n, theta), assume=UNIT)
    assert not err.value.verdict.passed and err.value.verdict.max_error > 1e-3


def test_identity_rejects_a_missing_term():
    missing = I3 + sp.sin(theta) * S.hat(n)  # Rodrigues without (1 - cos) K^2
    with pytest.raises(CheckFailed):
        check.identity(F, missing, S.exp_axis_angle(n, theta), assume=UNIT)
    with pytest.raises(ValueError, match="shape"):
        check.identity(F, I3, sp.eye(2))


def test_identity_sympy_cannot_close_is_numeric_and_honest():
    v_num = check.identity(F, 2 * sp.atan(sp.tan(theta / 2)), theta, domain={theta: (-3, 3)})
    assert v_num.status == "numeric" and v_num.passed
    assert "could not reduce" in v_num.how and "checked numerically to 1e-30" in v_num.how
    assert "mpmath" in v_num.how and v_num.label == "✔ checked numerically"
    with pytest.raises(CheckFailed):
        check.identity(F, 2 * sp.atan(sp.tan(theta / 2)), theta, domain={theta: (-3, 3)},
                       strict=True)
    # and a false identity outside the normal-form class still fails
    with pytest.raises(CheckFailed):
        check.identity(F, 2 * sp.atan(sp.tan(theta / 2)), 1.0001 * theta, domain={theta: (-3, 3)})


# ---------------------------------------------------------------------------------------------
# first_order


def test_first_order_passes_and_reports_the_dropped_term():
    ver = check.first_order(F, S.exp(a), S.small_angle(a), [a])
    assert ver.residual_order == 2
    assert sp.expand(ver.residual - S.hat(a) ** 2 / 2) == sp.zeros(3, 3)
    lin = check.first_order(F, S.exp_series(S.hat(a), 3) * S.exp_series(S.hat(b), 3),
                            S.exp_series(S.hat(a + b), 3), [a, b], look_ahead=1)
    assert sp.expand(lin.residual - S.hat(a.cross(b)) / 2) == sp.zeros(3, 3)


def test_first_order_rejects_a_wrong_first_order_term():
    with pytest.raises(CheckFailed, match="order-1"):
        check.first_order(F, S.exp(a), I3 - S.hat(a), [a])
    with pytest.raises(CheckFailed, match="order-0"):
        check.first_order(F, S.exp(a), 2 * I3 + S.hat(a), [a])
    with pytest.raises(ValueError, match="symbols"):
        check.first_order(F, S.exp(a), S.small_angle(a), [a[0] + 1])


# ---------------------------------------------------------------------------------------------
# series


def test_series_against_lielib_coefficients():
    ver = check.series(F, sp.tan(t / 2) / t, t, so3.TAN_HALF_OVER_T_SERIES, threshold=0.1)
    assert ver.passed and ver.details["first_omitted_term"] < 1e-30
    exact = [Fraction((-1) ** k, math.factorial(2 * k + 1)) for k in range(6)]
    check.series(F, sp.sin(t) / t, t, exact)


def test_series_rejects_a_wrong_coefficient_and_an_early_cut():
    wrong = list(so3.TAN_HALF_OVER_T_SERIES)
    wrong[2] = -wrong[2]
    with pytest.raises(CheckFailed):
        check.series(F, sp.tan(t / 2) / t, t, wrong)
    one_ulp_off = list(so3.TAN_HALF_OVER_T_SERIES)
    one_ulp_off[1] = np.nextafter(np.nextafter(one_ulp_off[1], 1.0), 1.0)
    with pytest.raises(CheckFailed):
        check.series(F, sp.tan(t / 2) / t, t, one_ulp_off)
    # sin(t)/t = 1 is fine below 1e-8 but not below 1e-3 (t^2/6 is far above half an ulp)
    check.series(F, sp.sin(t) / t, t, [1], threshold=1e-8)
    with pytest.raises(CheckFailed, match="first omitted term"):
        check.series(F, sp.sin(t) / t, t, [1], threshold=1e-3)
    with pytest.raises(CheckFailed, match="pole"):
        check.series(F, 1 / t, t, [1])


# ---------------------------------------------------------------------------------------------
# agree


def test_agree_passes_with_lielib_and_rejects_a_wrong_function():
    c = cases.axis_angle_cases(rng=0, n=8)
    ver = check.agree(F, S.rodrigues(n, theta), [n, theta], so3.from_axis_angle, c, tol=4e-15)
    assert ver.passed and ver.max_error < 4e-15 and set(ver.details["cases"]) == set(c)
    transposed = lambda axes, angles: np.swapaxes(so3.from_axis_angle(axes, angles), -1, -2)
    with pytest.raises(CheckFailed):
        check.agree(F, S.rodrigues(n, theta), [n, theta], transposed, c, tol=4e-15)


def test_agree_reference_is_exact_where_float_cancels():
    # (1 - cos t)/t^2 in float64 is 0 at t = 1e-9; the mpmath reference is 1/2
    naive = lambda th: (1 - np.cos(th)) / th ** 2
    tiny = {"t = 1e-9": (np.full(3, 1e-9),)}
    with pytest.raises(CheckFailed):
        check.agree(F, (1 - sp.cos(t)) / t ** 2, [t], naive, tiny, tol=1e-10)
    good = lambda th: 2 * (np.sin(th / 2) / th) ** 2
    check.agree(F, (1 - sp.cos(t)) / t ** 2, [t], good, tiny, tol=1e-15)


def test_agree_tolerances_zero_dict_and_callable():
    vc = cases.vector_cases(rng=1, n=5)
    check.agree(F, S.hat(a), [a], so3.hat, vc, tol=0.0)
    shifted = lambda x: so3.hat(x) + 1e-15
    with pytest.raises(CheckFailed):
        check.agree(F, S.hat(a), [a], shifted, vc, tol=0.0)
    ac = cases.axis_angle_cases(rng=2, n=6)
    cond = lambda axes, angles: 16 * np.finfo(float).eps * (1 + angles / np.sin(angles))
    check.agree(F, sp.tan(theta / 2) * n, [n, theta],
                lambda axes, angles: so3.to_cayley(so3.from_axis_angle(axes, angles)), ac, tol=cond)
    per_case = {k: (1e-8 if "π" in k and "−" in k else 1e-13) for k in ac}
    check.agree(F, sp.tan(theta / 2) * n, [n, theta],
                lambda axes, angles: so3.to_cayley(so3.from_axis_angle(axes, angles)), ac,
                tol=per_case)
    with pytest.raises(ValueError, match="shape"):
        check.agree(F, S.hat(a), [a], lambda x: x, vc)


# ---------------------------------------------------------------------------------------------
# jacobian


POINTS = list(np.random.default_rng(5).standard_normal((4, 3))) + [np.array([1e-9, 0, 0]),
                                                                     np.array([0, 3.1, 0])]


def right_step(x, d):
    return so3.minus(so3.exp(x), so3.exp(x + d))


def test_jacobian_passes_the_right_jacobian():
    ver = check.jacobian(F, right_step, so3.jac_right, POINTS)
    assert ver.passed and ver.max_error < ver.tolerance < 1e-7


def test_jacobian_rejects_wrong_jacobians():
    with pytest.raises(CheckFailed):
        check.jacobian(F, right_step, so3.jac_left, POINTS)  # the other side
    with pytest.raises(CheckFailed):
        check.jacobian(F, right_step, lambda x: so3.jac_right(-x), POINTS[:4])  # sign flip
    # an error far below the entries but far above the derived tolerance is caught
    with pytest.raises(CheckFailed):
        check.jacobian(F, right_step, lambda x: so3.jac_right(x) + 1e-6, POINTS[:4])


def test_jacobian_tolerance_is_derived_from_the_differences():
    # a smooth polynomial: Richardson is exact to rounding, the tolerance is tiny
    poly = lambda x, d: np.array([(x[0] + d[0]) ** 3])
    ver = check.jacobian(F, poly, lambda x: np.array([[3 * x[0] ** 2]]), [np.array([1.5])])
    assert ver.tolerance < 1e-8
    # a function with large higher derivatives: the tolerance grows with them
    wiggle = lambda x, d: np.array([np.sin(40 * (x[0] + d[0]))])
    ver2 = check.jacobian(F, wiggle, lambda x: np.array([[40 * np.cos(40 * x[0])]]),
                          [np.array([0.3])])
    assert ver2.tolerance > 10 * ver.tolerance


# ---------------------------------------------------------------------------------------------
# covariance


R0 = so3.exp([0.3, -1.2, 0.8])
C0 = np.diag([1e-4, 4e-4, 9e-4]) + 1e-5


def to_global(x):
    return so3.minus_left(R0, R0 @ so3.exp(x))  # Log(R0 Exp(x) R0^T) = R0 x


def test_covariance_passes_the_right_propagation():
    ver = check.covariance(F, to_global, C0, R0 @ C0 @ R0.T, seed=3)
    assert ver.passed and ver.details["n"] == check.covariance_sample_size(3)[0]


def test_covariance_rejects_wrong_covariances():
    with pytest.raises(CheckFailed):
        check.covariance(F, to_global, C0, C0, seed=3)  # the adjoint left out
    with pytest.raises(CheckFailed):
        check.covariance(F, to_global, C0, 1.15 * R0 @ C0 @ R0.T, seed=3)  # 15 % too large
    with pytest.raises(CheckFailed):
        check.covariance(F, to_global, C0, R0 @ np.diag(np.diag(C0)) @ R0.T, seed=3)  # missing terms


def test_covariance_standard_error_matches_repeated_experiments():
    P = np.array([[2.0, 0.6], [0.6, 1.0]])
    L = np.linalg.cholesky(P)
    n_draws, repeats = 400, 2000
    rng = np.random.default_rng(7)
    x = rng.standard_normal((repeats, n_draws, 2)) @ L.T
    xc = x - x.mean(axis=1, keepdims=True)
    S_all = np.einsum("rni,rnj->rij", xc, xc) / (n_draws - 1)
    observed = S_all.std(axis=0)
    predicted = check.covariance_standard_error(P, n_draws)
    # the spread of 2000 standard deviations estimates itself to about 1/sqrt(2 * 2000) = 1.6 %
    np.testing.assert_allclose(observed, predicted, rtol=0.06)


def test_covariance_sample_size_follows_the_resolution_and_the_level():
    n1, c1 = check.covariance_sample_size(6, resolution=0.05)
    n2, _ = check.covariance_sample_size(6, resolution=0.025)
    # the eigenvalue interval shrinks as 1/sqrt(n): half the resolution, about four times the draws
    assert 3.6 < (n2 - 1) / (n1 - 1) < 4.4
    _, c_loose = check.covariance_sample_size(6, alpha=1e-2)
    assert c_loose < c1
    # the critical value is the chi-square quantile over the 21 free entries of a 6 x 6 covariance
    assert c1 == pytest.approx(stats.chi2.isf(1e-6, 21))
    # n is the first size at which the power bound reaches the asked power
    assert check.covariance_power(6, n1, 0.05) >= 0.999 > check.covariance_power(6, n1 - 1, 0.05)
    # a single eigenvalue at the end of its interval alone makes the statistic critical
    lo, hi = check.eigenvalue_interval(6, n1)
    for edge in (lo, hi):
        lam = np.ones(6)
        lam[0] = edge
        assert check.covariance_statistic(lam, n1) == pytest.approx(c1, rel=1e-9)
    with pytest.raises(ValueError, match="resolution"):
        check.covariance_sample_size(3, resolution=1.5)


def wishart_statistics(m, n, D, repeats, seed):
    """The statistic of ``repeats`` sample covariances of ``n`` draws of ``N(0, D)`` against ``I``."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((repeats, n, m)) * np.sqrt(D)
    zc = z - z.mean(axis=1, keepdims=True)
    S = np.einsum("rni,rnj->rij", zc, zc) / (n - 1)
    return np.array([check.covariance_statistic(check.whitened_eigenvalues(s, np.eye(m)), n)
                     for s in S])


def test_covariance_has_no_false_alarms_at_its_level():
    # Under a right covariance the statistic exceeds the critical value with probability alpha:
    # over 4000 experiments the count of false alarms is Binomial(4000, alpha), and a count
    # outside its 1e-6 two-sided interval would mean the chi-square law is wrong.
    m, n, repeats, alpha = 3, 300, 4000, 0.05
    T = wishart_statistics(m, n, np.ones(m), repeats, seed=11)
    alarms = int(np.count_nonzero(T > check.covariance_critical(m, n, alpha)))
    lo, hi = check.coverage_interval(repeats, alpha, 1e-6)
    assert lo <= alarms <= hi, (alarms, lo, hi)
    # the same through check.covariance itself, on an exactly linear map
    A = np.array([[1.0, 0.3, 0.0], [0.0, 2.0, -0.5], [0.4, 0.0, 0.1]])
    fails = 0
    for seed in range(200):
        try:
            check.covariance(F, lambda x: x @ A.T, C0, A @ C0 @ A.T, seed=seed, n=300, alpha=alpha)
        except CheckFailed:
            fails += 1
    lo, hi = check.coverage_interval(200, alpha, 1e-6)
    assert lo <= fails <= hi, (fails, lo, hi)


@pytest.mark.parametrize("factor", [1.0 + 0.1, 1.0 - 0.1])
def test_covariance_fails_a_variance_wrong_by_its_resolution_with_the_promised_power(factor):
    # One direction's variance off by the resolution: the power bound promises >= 0.9 rejections.
    m, alpha, power = 3, 1e-3, 0.9
    n, crit = check.covariance_sample_size(m, resolution=0.1, alpha=alpha, power=power)
    T = wishart_statistics(m, n, np.array([factor, 1.0, 1.0]), 600, seed=12)
    rejected = int(np.count_nonzero(T > crit))
    # the lower end of a 1e-6 binomial interval at the promised power
    assert rejected >= check.coverage_interval(600, power, 1e-6)[0], rejected


def test_covariance_sees_a_wrong_thin_direction():
    # 8 % too little variance along the thinnest axis of P (the largest entry error, about
    # 8 % of the smallest variance, is a tiny fraction of sqrt(P_ii P_jj) of the large ones)
    w, V = np.linalg.eigh(R0 @ C0 @ R0.T)
    wrong = V @ np.diag(w * [1 / 1.08, 1.0, 1.0]) @ V.T
    with pytest.raises(CheckFailed, match="likelihood-ratio"):
        check.covariance(F, to_global, C0, wrong, seed=3)
    with pytest.raises(ValueError, match="positive definite"):
        check.covariance(F, to_global, C0, np.diag([1e-4, 1e-4, 0.0]), seed=3)


def three_link_arm(joint_sigma):
    """The gallery's planar arm: links 0.5, 0.4, 0.3 m, joints 20, 35, 30 deg, right joint noise."""
    lengths = np.array([0.5, 0.4, 0.3])
    B = se3.from_rt(np.eye(3), np.c_[lengths, np.zeros((3, 2))])
    A = [se3.exp(np.r_[0, 0, 0, 0, 0, q]) for q in np.radians([20.0, 35.0, 30.0])]
    links = [A[0], B[0] @ A[1], B[1] @ A[2], B[2]]
    J = np.diag([0.005, 0.005, 0.005, 0.01, 0.01, joint_sigma]) ** 2
    T, P = u.chain(links, [J, J, J, np.zeros((6, 6))])

    def tool_error(x):
        return se3.minus(T, u.chain_samples(links, np.c_[x, np.zeros((len(x), 6))]))

    return tool_error, block_diag(J, J, J), P


def test_covariance_fails_the_gallery_arm_at_a_quarter_radian():
    # The first-order covariance of the arm at 0.25 rad is too small by a factor 2.3 along one
    # direction (the entry-wise check of the past passed it); at 0.02 rad it is right.
    func, cov, P = three_link_arm(0.25)
    with pytest.raises(CheckFailed) as failed:
        check.covariance(F, func, cov, P)
    lam = failed.value.verdict.details["eigenvalues"]
    assert 2.2 < lam[-1] < 2.45 and all(0.95 < x < 1.05 for x in lam[:-1])
    with pytest.raises(CheckFailed) as failed:
        check.covariance(F, func, cov, P, coverage=0.95)
    assert 0.86 < failed.value.verdict.details["inside"] < 0.9
    func, cov, P = three_link_arm(0.02)
    ver = check.covariance(F, func, cov, P, coverage=0.95)
    assert ver.passed and ver.details["n"] == check.covariance_sample_size(6, alpha=5e-7)[0]


def test_coverage_sees_a_biased_mean_and_heavy_tails():
    P = R0 @ C0 @ R0.T
    assert check.covariance(F, to_global, C0, P, seed=3, coverage=0.95).passed
    # the same samples around a centre 0.3 sigma off along the widest axis
    w, V = np.linalg.eigh(P)
    with pytest.raises(CheckFailed) as failed:
        check.covariance(F, to_global, C0, P, seed=3, coverage=0.95,
                         center=0.3 * np.sqrt(w[-1]) * V[:, -1])
    assert_outside_coverage(failed.value.verdict)
    # Student-t tails with the right covariance: the covariance test alone cannot see them
    def heavy(x):
        g = np.random.default_rng(5).chisquare(8, len(x))[:, None] / 8
        return to_global(x) / np.sqrt(g) * np.sqrt(6 / 8)
    with pytest.raises(CheckFailed) as failed:
        check.covariance(F, heavy, C0, P, seed=3, coverage=0.95, resolution=0.2)
    assert_outside_coverage(failed.value.verdict)


def assert_outside_coverage(verdict):
    lo, hi = verdict.details["coverage_interval"]
    assert not lo <= verdict.details["inside"] <= hi, verdict.text()


def test_replicates_accepts_the_right_mean_and_rejects_a_shifted_one():
    rng = np.random.default_rng(21)
    v = rng.normal([0.95, 0.5], [0.005, 0.01], size=(40, 2))
    ver = check.replicates(F, v, [0.95, 0.5], how="a test")
    assert ver.passed and ver.method == "Monte Carlo" and "Student t" in ver.how
    # a shift of 1 % in the first column: 0.01 / (0.005 / sqrt(40)) = 12.6 standard errors
    with pytest.raises(CheckFailed):
        check.replicates(F, v, [0.94, 0.5])
    with pytest.raises(ValueError, match="at least 3"):
        check.replicates(F, v[:2], [0.95, 0.5])
    # no false alarms beyond the level: at alpha = 0.05, 2000 experiments of 10 replicates
    alarms = 0
    for seed in range(2000):
        x = np.random.default_rng(seed).normal(0.0, 1.0, size=(10, 1))
        try:
            check.replicates(F, x, [0.0], alpha=0.05)
        except CheckFailed:
            alarms += 1
    lo, hi = check.coverage_interval(2000, 0.05, 1e-6)
    assert lo <= alarms <= hi, alarms


def test_moments_of_standard_normals_follow_isserlis():
    from lielib.symbolic import moments
    t = vector("theta", 3)
    assert moments.expectation(t[0] ** 4, t) == 3 and moments.expectation(t[0] ** 6, t) == 15
    assert moments.expectation(t[0] ** 2 * t[1] ** 2, t) == 1
    assert moments.expectation(t[0] ** 3 * t[1] + t[2], t) == 0
    # against scipy's moments of N(0, 1) up to order 8
    for k in range(9):
        assert float(moments.expectation(t[0] ** k, t)) == pytest.approx(stats.norm.moment(k))
    # the covariance of an affine map, derived, is A M M^T A^T and not A^T M M^T A
    from lielib.symbolic import matrix
    A, M, mu, c = matrix("A"), matrix("M"), vector("mu"), vector("c")
    C = moments.covariance_of(A * (mu + M * t) + c, t)
    assert sp.expand(C - A * M * M.T * A.T) == sp.zeros(3, 3)
    assert sp.expand(C - A.T * M * M.T * A) != sp.zeros(3, 3)


# ---------------------------------------------------------------------------------------------
# refutations and errata


def test_refute_identity_passes_on_a_wrong_formula_only():
    ref = check.refute_identity(S.hat(w) ** 3, -S.hat(w), what="r^3 = -r")
    assert ref.status == "refuted" and ref.passed and ref.max_error > 0.1
    assert ref.details["hits"] == 20
    with pytest.raises(CheckFailed, match="equals"):
        check.refute_identity(S.hat(w) ** 3, -w.dot(w) * S.hat(w))
    with pytest.raises(CheckFailed):
        check.refute_identity(S.hat(n) ** 3, -S.hat(n), assume=UNIT)  # true for unit vectors


def test_refute_value_needs_more_than_rounding():
    assert check.refute_value([1.25, 2.0], [1.2, 2.0], tol=0.005).passed
    with pytest.raises(CheckFailed):
        check.refute_value([1.25, 2.0], [1.2501, 2.0], tol=0.005)


def test_erratum_requires_refuting_evidence():
    ref = check.refute_identity(S.hat(w) ** 3, -S.hat(w))
    proof = check.identity(F, S.hat(w) ** 3, -w.dot(w) * S.hat(w))
    e = check.erratum("gallo2022lie", "§5.3", r"\hat r^3 = -\hat r", r"\hat r^3 = -|r|^2\hat r",
                      ref, "mathematical", support=[proof])
    assert e.record()["evidence"][0]["status"] == "refuted"
    with pytest.raises(CheckFailed, match="no evidence"):
        check.erratum("gallo2022lie", "§5.3", "x", "y", [], "mathematical")
    with pytest.raises(CheckFailed, match="does not refute"):
        check.erratum("gallo2022lie", "§5.3", "x", "y", proof, "mathematical")
    with pytest.raises(ValueError, match="kind"):
        check.erratum("gallo2022lie", "§5.3", "x", "y", ref, "typo")
    with pytest.raises(CheckFailed, match="support"):
        check.erratum("gallo2022lie", "§5.3", "x", "y", ref, "transcription", support=[ref])


# ---------------------------------------------------------------------------------------------
# formulas, verdicts and their records


def records_in(html):
    found = re.findall(r'<script type="application/json" class="lielib-record">(.*?)</script>',
                       html, re.S)
    return [json.loads(x) for x in found]


def test_formula_declaration_rules():
    with pytest.raises(ValueError, match="group.name"):
        check.formula("NoDots", "x", "k", "w")
    with pytest.raises(ValueError, match="where"):
        check.formula("test.empty", "x", "k", " ")
    again = check.formula("test.formula", "a formula the tests check", "gallo2022lie", "§5.3")
    assert again is F
    with pytest.raises(ValueError, match="already declared"):
        check.formula("test.formula", "something else", "gallo2022lie", "§5.3")
    with pytest.raises(ValueError, match="Formula"):
        check.identity("test.never_declared", I3, I3)


def test_records_serialise_through_html():
    f = check.formula("test.records", "records </script> survive", "taylor2023cartesian",
                      'slide "x" & <y>', latex=r"a < b")
    ver = check.identity(f, S.hat(a) * v, a.cross(v), what="a </script> in the text")
    (frec,) = records_in(f._repr_html_())
    (vrec,) = records_in(ver._repr_html_())
    assert frec == f.record() and vrec == ver.record()
    assert vrec["type"] == "check" and vrec["formula"] == "test.records" and vrec["passed"]
    assert vrec["sources"] == [{"key": "taylor2023cartesian", "where": 'slide "x" & <y>'}]
    assert f'id="{ver.anchor}"' in ver._repr_html_() and f'id="{f.anchor}"' in f._repr_html_()
    assert "</script> survive" not in f._repr_html_().split("<script")[0]
    ver2 = check.identity(f, S.hat(a).T, -S.hat(a))
    assert ver2.anchor != ver.anchor  # one page, two checks of one formula: two anchors
    assert ver.text() in ver._repr_markdown_() and "✔ proved" in repr(ver)


def test_erratum_and_numeric_records_serialise():
    ref = check.refute_identity(S.hat(w) ** 2, w * w.T - I3)
    e = check.erratum("gallo2022lie", "§5.3", r"\hat r^2 = r r^T - I", r"\hat r^2 = r r^T - |r|^2 I",
                      ref, "mathematical", note="holds for unit r")
    (rec,) = [r for r in records_in(e._repr_html_()) if r["type"] == "erratum"]
    assert rec == e.record() and rec["kind"] == "mathematical" and rec["evidence"]
    ver = check.covariance(F, to_global, C0, R0 @ C0 @ R0.T, seed=4)
    (crec,) = records_in(ver._repr_html_())
    assert crec["method"] == "covariance" and crec["tolerance"] == pytest.approx(ver.tolerance)
    json.dumps(crec, allow_nan=False)  # no NaN or inf in a record
