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

from lielib import dualquat, quaternion, se3, so3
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
    n1, z1 = check.covariance_sample_size(6, resolution=0.05)
    n2, _ = check.covariance_sample_size(6, resolution=0.025)
    assert abs((n2 - 1) / (n1 - 1) - 4) < 1e-3  # half the resolution, four times the draws
    _, z_loose = check.covariance_sample_size(6, alpha=1e-2)
    assert z_loose < z1
    # the critical value is the Bonferroni quantile over the 21 entries of a 6 x 6 covariance
    from statistics import NormalDist
    assert z1 == pytest.approx(NormalDist().inv_cdf(1 - 1e-6 / 42))
    # with n from the formula, a deviation of the resolution is caught, a true covariance is not
    P = np.eye(2)
    n, z = check.covariance_sample_size(2, resolution=0.05)
    se = check.covariance_standard_error(P, n)
    assert 0.05 / se[0, 1] > z + 3.0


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
