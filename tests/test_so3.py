"""Tests of lielib.so3: high-precision references, group properties, batching, cross-checks."""

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats
from scipy.spatial.transform import Rotation

from tests.numeric import assert_close, central_difference, to_np

from lielib import so3

# Angles that exercise the series (< 1), both sides of the series threshold and of the switch
# of log to the symmetric-part axis (pi/2), and the pi branch.
ANGLES = [0.0, 1e-9, 1e-5, 0.3, 0.999, 1.001, 1.5707963, 1.5707964, 2.0,
          np.pi - 1e-6, np.pi - 1e-9, np.pi]
# The first axis is generic: every entry of the matrices below is nonzero, so they are compared
# entry by entry with a purely relative tolerance (which a closed form without its series fails
# at small angles); the others have exact zeros and get an absolute floor.
AXES = [np.array([1.0, 2.0, -2.0]) / 3.0, np.array([0.0, 0.6, 0.8]), np.array([0.0, 0.0, 1.0])]


def rotvec(angle, axis):
    return angle * axis


# ---------------------------------------------------------------------------------------------
# mpmath references (40 digits), built only from the definitions: the matrix exponential of the
# hat matrix and the series J = sum_k (+-ad)^k / (k + 1)!, with ad(w) v = [w^, v^]^vee.


def mp_hat(w):
    x, y, z = w
    return mp.matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def mp_ad(w):
    W = mp_hat(w)
    cols = []
    for j in range(3):
        e = [0, 0, 0]
        e[j] = 1
        C = W * mp_hat(e) - mp_hat(e) * W
        cols.append([C[2, 1], C[0, 2], C[1, 0]])
    return mp.matrix([[cols[j][i] for j in range(3)] for i in range(3)])


def mp_series_jacobian(ad, sign):
    n = ad.rows
    term = mp.eye(n)
    total = mp.eye(n)
    k = 0
    while mp.mnorm(term, 1) > mp.mpf(10) ** -45:
        k += 1
        term = term * (sign * ad) / (k + 1)
        total += term
    return total


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("angle", ANGLES)
def test_exp_against_mpmath(angle, axis):
    w = rotvec(angle, axis)
    with mp.workdps(40):
        ref = to_np(mp.expm(mp_hat([mp.mpf(float(x)) for x in w])))
    assert_close(so3.exp(w), ref, atol=0.0 if axis is AXES[0] else 1e-15)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("angle", ANGLES[:-1])
def test_log_inverts_mpmath_exp(angle, axis):
    w = rotvec(angle, axis)
    with mp.workdps(40):
        R = to_np(mp.expm(mp_hat([mp.mpf(float(x)) for x in w])))
    assert_close(so3.log(R), w, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("axis", AXES)
def test_log_at_exactly_pi(axis):
    w = np.pi * axis
    R = so3.exp(w)
    v = so3.log(R)
    assert abs(np.linalg.norm(v) - np.pi) < 1e-15
    # Both +-pi n are logarithms at pi; the result must be one of them.
    assert min(np.abs(v - w).max(), np.abs(v + w).max()) < 1e-14
    assert_close(so3.exp(v), R, atol=1e-15)


def test_log_at_pi_sign_is_deterministic():
    for i, R in enumerate([np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]):
        expected = np.zeros(3)
        expected[i] = np.pi
        np.testing.assert_array_equal(so3.log(R), expected)


JACOBIANS = {
    "jac_right": lambda w: mp_series_jacobian(mp_ad(w), -1),
    "jac_left": lambda w: mp_series_jacobian(mp_ad(w), +1),
    "jac_right_inv": lambda w: mp.inverse(mp_series_jacobian(mp_ad(w), -1)),
    "jac_left_inv": lambda w: mp.inverse(mp_series_jacobian(mp_ad(w), +1)),
}


@pytest.mark.parametrize("name", sorted(JACOBIANS))
@pytest.mark.parametrize("angle", ANGLES)
def test_jacobians_against_mpmath(name, angle):
    w = rotvec(angle, AXES[0])
    with mp.workdps(40):
        ref = to_np(JACOBIANS[name]([mp.mpf(float(x)) for x in w]))
    assert_close(getattr(so3, name)(w), ref, atol=0.0)


# ---------------------------------------------------------------------------------------------
# Properties

unit_interval = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def rotation_vectors(draw, max_angle=np.pi - 1e-6):
    v = np.array([draw(unit_interval) for _ in range(3)])
    if np.linalg.norm(v) < 1e-3:
        v = np.array([1.0, 0.0, 0.0])
    angle = draw(st.floats(0.0, max_angle))
    return angle * v / np.linalg.norm(v)


@st.composite
def rotations(draw):
    return so3.exp(draw(rotation_vectors()))


@given(rotation_vectors())
def test_log_exp_round_trip(w):
    assert_close(so3.log(so3.exp(w)), w, rtol=1e-10, atol=1e-13)


@given(rotations(), rotations(), rotations())
def test_group_axioms(X, Y, Z):
    assert_close((X @ Y) @ Z, X @ (Y @ Z), atol=1e-14)
    assert so3.is_rotation(X @ Y)
    assert_close(so3.plus(X, np.zeros(3)), X, atol=0)
    assert_close(X @ X.T, np.eye(3), atol=1e-14)
    assert_close(so3.exp(-so3.log(X)), X.T, atol=1e-14)


@given(rotations(), rotations(), rotation_vectors())
def test_adjoint(X, Y, w):
    assert_close(so3.adjoint(X @ Y), so3.adjoint(X) @ so3.adjoint(Y), atol=1e-14)
    assert_close(X @ so3.exp(w) @ X.T, so3.exp(so3.adjoint(X) @ w), atol=1e-13)


@given(rotation_vectors(max_angle=3.1))
def test_jacobian_identities(w):
    Jr, Jl = so3.jac_right(w), so3.jac_left(w)
    assert_close(Jr, so3.jac_left(-w), atol=1e-15)
    assert_close(Jr, Jl.T, atol=1e-15)
    assert_close(so3.jac_right_inv(w), so3.jac_left_inv(-w), atol=1e-15)
    assert_close(Jr @ so3.jac_right_inv(w), np.eye(3), atol=1e-13)
    assert_close(Jl @ so3.jac_left_inv(w), np.eye(3), atol=1e-13)
    assert_close(so3.adjoint(so3.exp(w)), Jl @ so3.jac_right_inv(w), atol=1e-13)


@given(rotation_vectors(max_angle=3.0))
def test_jacobians_against_finite_differences(w):
    R = so3.exp(w)
    fd = {
        "jac_right": central_difference(lambda v: so3.minus(R, so3.exp(v)), w),
        "jac_left": central_difference(lambda v: so3.minus_left(R, so3.exp(v)), w),
        "jac_right_inv": central_difference(lambda d: so3.log(so3.plus(R, d)), np.zeros(3)),
        "jac_left_inv": central_difference(lambda d: so3.log(so3.plus_left(R, d)), np.zeros(3)),
    }
    for name, J in fd.items():
        np.testing.assert_allclose(getattr(so3, name)(w), J, atol=1e-8, err_msg=name)


@given(rotations(), rotations(), rotation_vectors())
def test_plus_minus_round_trips(X, Y, w):
    assert_close(so3.plus(X, so3.minus(X, Y)), Y, atol=1e-13)
    assert_close(so3.plus_left(X, so3.minus_left(X, Y)), Y, atol=1e-13)
    assert_close(so3.minus(X, so3.plus(X, w)), w, rtol=1e-9, atol=1e-12)
    assert_close(so3.minus_left(X, so3.plus_left(X, w)), w, rtol=1e-9, atol=1e-12)


@given(rotations(), rotations())
def test_slerp_endpoints_and_constant_speed(R0, R1):
    assert_close(so3.slerp(R0, R1, 0.0), R0, atol=1e-15)
    assert_close(so3.slerp(R0, R1, 1.0), R1, atol=1e-13)
    t = np.linspace(0.0, 1.0, 6)
    path = so3.slerp(R0, R1, t)
    assert path.shape == (6, 3, 3)
    steps = so3.minus(path[:-1], path[1:])
    # Constant angular velocity about a fixed axis: every step is the same body rotation.
    assert_close(steps, np.broadcast_to(so3.minus(R0, R1) / 5, steps.shape), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Batching and broadcasting


def test_batched_exp_equals_loop(rng):
    w = rng.normal(size=(5, 7, 3)) * 2
    R = so3.exp(w)
    assert R.shape == (5, 7, 3, 3)
    for i in range(5):
        for j in range(7):
            np.testing.assert_array_equal(R[i, j], so3.exp(w[i, j]))
    np.testing.assert_array_equal(so3.log(R)[2, 3], so3.log(R[2, 3]))
    for name in ("jac_right", "jac_left", "jac_right_inv", "jac_left_inv"):
        J = getattr(so3, name)(w)
        assert J.shape == (5, 7, 3, 3)
        np.testing.assert_array_equal(J[4, 6], getattr(so3, name)(w[4, 6]))


def test_broadcasting(rng):
    X = so3.random(rng, (5, 1))
    w = rng.normal(size=(1, 7, 3))
    Y = so3.plus(X, w)
    assert Y.shape == (5, 7, 3, 3)
    assert_close(Y[3, 4], X[3, 0] @ so3.exp(w[0, 4]), atol=0)
    Z = so3.random(rng, (1, 7))
    assert so3.minus(X, Z).shape == (5, 7, 3)
    assert so3.slerp(X, Z, rng.uniform(size=(5, 7))).shape == (5, 7, 3, 3)


def test_empty_batch():
    assert so3.exp(np.zeros((0, 3))).shape == (0, 3, 3)
    assert so3.log(np.zeros((0, 3, 3))).shape == (0, 3)


# ---------------------------------------------------------------------------------------------
# Cross-checks with scipy


def test_against_scipy_rotation(rng):
    w = rng.normal(size=(200, 3))
    w *= (rng.uniform(0, np.pi - 1e-3, size=200) / np.linalg.norm(w, axis=-1))[:, None]
    np.testing.assert_allclose(so3.exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-15)
    R = so3.random(rng, 200)
    np.testing.assert_allclose(so3.log(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Representations


def test_hat_vee():
    w = np.array([0.1, -0.2, 0.3])
    v = np.array([1.0, 2.0, 3.0])
    assert_close(so3.hat(w) @ v, np.cross(w, v), atol=1e-15)
    np.testing.assert_array_equal(so3.vee(so3.hat(w)), w)
    assert_close(so3.vee(so3.hat(w) + np.eye(3)), w, atol=0)  # symmetric part ignored
    with pytest.raises(ValueError, match="W is not skew-symmetric"):
        so3.vee(np.eye(3), tol=1e-9)


def test_axis_angle(rng):
    axis, angle = so3.to_axis_angle(np.eye(3))
    np.testing.assert_array_equal(axis, [1.0, 0.0, 0.0])
    assert angle == 0.0
    R = so3.random(rng, 50)
    axis, angle = so3.to_axis_angle(R)
    assert_close(np.linalg.norm(axis, axis=-1), np.ones(50), atol=1e-15)
    assert_close(so3.from_axis_angle(axis, angle), R, atol=1e-14)
    # Rodrigues' vector form, Taylor's notes slide 34.
    b = np.array([0.3, -1.0, 2.0])
    n, a = AXES[0], 0.7
    rodrigues = b * np.cos(a) + np.cross(n, b) * np.sin(a) + n * (n @ b) * (1 - np.cos(a))
    assert_close(so3.from_axis_angle(n, a) @ b, rodrigues, atol=1e-15)
    with pytest.raises(ValueError, match="axis must have unit norm"):
        so3.from_axis_angle([1.0, 1.0, 0.0], 0.3)


def test_cayley(rng):
    R = so3.random(rng, 100)
    c = so3.to_cayley(R)
    axis, angle = so3.to_axis_angle(R)
    assert_close(c, np.tan(angle / 2)[:, None] * axis, rtol=1e-12, atol=1e-14)
    assert_close(so3.from_cayley(c), R, atol=1e-14)
    # Taylor's notes: skew(c) = (R - I)(I + R)^-1 and R = (I + A)(I - A)^-1.
    A = so3.hat(c)
    assert_close(A, (R - np.eye(3)) @ np.linalg.inv(np.eye(3) + R), atol=1e-12)
    assert_close(so3.from_cayley(c), (np.eye(3) + A) @ np.linalg.inv(np.eye(3) - A), atol=1e-12)
    tiny = np.array([1e-9, -2e-9, 3e-9])
    assert_close(so3.to_cayley(so3.exp(tiny)), tiny / 2, rtol=1e-12)
    with pytest.raises(ValueError, match="within .* of pi"):
        so3.to_cayley(np.diag([1.0, -1.0, -1.0]))
    with pytest.raises(ValueError, match="within .* of pi"):
        so3.to_cayley(so3.exp([0.0, np.pi - 1e-12, 0.0]))


def test_random_is_haar_and_reproducible(rng):
    np.testing.assert_array_equal(so3.random(3, 4), so3.random(3, 4))
    R = so3.random(rng, 20000)
    assert R.shape == (20000, 3, 3) and so3.is_rotation(R).all()
    assert np.abs(R.mean(axis=0)).max() < 4 / np.sqrt(3 * 20000)  # E[R] = 0, var(R_ij) = 1/3
    # Haar measure: the angle has density (1 - cos t) / pi on [0, pi].
    angle = np.linalg.norm(so3.log(R), axis=-1)
    assert stats.kstest(angle, lambda t: (t - np.sin(t)) / np.pi).pvalue > 1e-3
    assert so3.random(None).shape == (3, 3)


def test_is_rotation():
    assert so3.is_rotation(np.eye(3))
    R = np.stack([np.eye(3), 2 * np.eye(3), np.diag([1.0, 1, -1]), np.full((3, 3), np.nan)])
    np.testing.assert_array_equal(so3.is_rotation(R), [True, False, False, False])
    assert not so3.is_rotation(np.eye(3) + 1e-8)
    assert so3.is_rotation(np.eye(3) + 1e-8, tol=1e-6)
    with pytest.raises(ValueError, match=r"R must have shape \(\.\.\., 3, 3\), got shape \(4, 4\)"):
        so3.is_rotation(np.eye(4))


def test_renormalize(rng):
    R0 = so3.random(rng, 30)
    eps = 1e-4
    E = rng.normal(size=(30, 3, 3))
    noisy = R0 + eps * E
    svd, cross = so3.renormalize(noisy), so3.renormalize(noisy, method="cross")
    assert so3.is_rotation(svd).all() and so3.is_rotation(cross).all()
    # Taylor's method keeps the direction of the third column.
    z = noisy[..., :, 2] / np.linalg.norm(noisy[..., :, 2], axis=-1, keepdims=True)
    assert_close(cross[..., :, 2], z, atol=1e-15)
    # svd is the nearest rotation: no rotation sampled nearby is closer in the Frobenius norm.
    d_svd = np.linalg.norm(noisy - svd, axis=(-2, -1))
    near = so3.plus(svd[:, None], 3 * eps * rng.normal(size=(30, 200, 3)))
    assert (np.linalg.norm(noisy[:, None] - near, axis=(-2, -1)) >= d_svd[:, None]).all()
    assert (np.linalg.norm(noisy - cross, axis=(-2, -1)) >= d_svd - 1e-15).all()
    # Both are first-order accurate; for a tangent (skew) deviation they agree to second order.
    assert np.abs(so3.minus(svd, cross)).max() < 10 * eps
    skew = R0 @ (np.eye(3) + eps * so3.hat(rng.normal(size=(30, 3))))
    diff = so3.minus(so3.renormalize(skew), so3.renormalize(skew, method="cross"))
    assert np.abs(diff).max() < 50 * eps ** 2
    # Projection is idempotent on rotations.
    assert_close(so3.renormalize(R0), R0, atol=1e-14)
    assert_close(so3.renormalize(R0, "cross"), R0, atol=1e-14)
    assert np.linalg.det(so3.renormalize(np.diag([1.0, 1, -1]))) > 0
    with pytest.raises(ValueError, match="method must be"):
        so3.renormalize(R0, method="qr")
    with pytest.raises(ValueError, match="parallel"):
        so3.renormalize(np.ones((3, 3)), method="cross")


# ---------------------------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize("func, args, match", [
    (so3.exp, ([1.0, 2.0],), r"w must have shape \(\.\.\., 3\), got shape \(2,\)"),
    (so3.exp, ([1.0, np.nan, 0.0],), r"w contains NaN"),
    (so3.hat, (np.zeros((3, 4)),), r"w must have shape \(\.\.\., 3\), got shape \(3, 4\)"),
    (so3.jac_right, (np.zeros(4),), r"w must have shape"),
    (so3.jac_left_inv, ([np.inf, 0, 0],), r"w contains NaN or inf"),
    (so3.log, (np.zeros((3, 4)),), r"R must have shape \(\.\.\., 3, 3\), got shape \(3, 4\)"),
    (so3.log, (2 * np.eye(3),), r"R is not a rotation matrix .*shape \(3, 3\)"),
    (so3.log, (np.diag([1.0, 1, -1]),), r"R is not a rotation matrix .*det = -1"),
    (so3.adjoint, (np.ones((2, 3, 3)),), r"R is not a rotation matrix .*shape \(2, 3, 3\)"),
    (so3.minus, (np.eye(3), 2 * np.eye(3)), r"Y is not a rotation matrix"),
    (so3.minus_left, (np.zeros((3, 3)), np.eye(3)), r"X is not a rotation matrix"),
    (so3.plus, (np.eye(3), [0.0, 0.0]), r"w must have shape"),
    (so3.slerp, (np.eye(3), np.eye(3), np.nan), r"t contains NaN"),
    (so3.slerp, (np.eye(3), 2 * np.eye(3), 0.5), r"R1 is not a rotation matrix"),
    (so3.from_axis_angle, ([0.0, 0.0, 2.0], 1.0), r"axis must have unit norm.*shape \(3,\)"),
    (so3.from_cayley, ([1.0, 2.0],), r"c must have shape"),
    (so3.to_cayley, (np.eye(3) * 1.1,), r"R is not a rotation matrix"),
    (so3.renormalize, (np.zeros(3),), r"R must have shape"),
])
def test_bad_input_raises(func, args, match):
    with pytest.raises(ValueError, match=match):
        func(*args)


# ---------------------------------------------------------------------------------------------
# The documented coefficients, each against its closed form in 40-digit arithmetic, on both
# sides of every threshold where lielib switches between a series and a closed form. A closed
# form that cancels (1 - sin(t)/t, 1 - (t/2) cot(t/2)) loses about eps / t^2 relative, 1e-12 at
# t = 1e-2, so evaluating it below its documented threshold fails this test.

COEFFICIENTS = {
    "sin_over_t": lambda t: mp.sin(t) / t,
    "one_minus_cos_over_t2": lambda t: (1 - mp.cos(t)) / t ** 2,
    "t_minus_sin_over_t3": lambda t: (t - mp.sin(t)) / t ** 3,
    "inv_t2_minus_cot_half_over_2t": lambda t: 1 / t ** 2 - mp.cot(t / 2) / (2 * t),
    "tan_half_over_t": lambda t: mp.tan(t / 2) / t,
}
COEFFICIENT_ANGLES = sorted({1e-9, 1e-5, 1e-3, 0.999e-3, 1.001e-3, 1e-2, 0.05, 0.0999, 0.1001,
                             0.3, 0.5, 0.999, 1.0, 1.001, 2.0, np.pi - 1e-6, np.pi - 1e-9})


@pytest.mark.parametrize("name", sorted(COEFFICIENTS))
def test_coefficients_against_mpmath(name):
    f = getattr(so3, name)
    for t in COEFFICIENT_ANGLES:
        if name == "tan_half_over_t" and t > 3:      # infinite at pi: conditioned like 1/(pi - t)
            continue
        with mp.workdps(40):
            ref = float(COEFFICIENTS[name](mp.mpf(t)))
        # The book's accuracy standard, 5e-15 relative; the closed forms above the thresholds
        # reach ~7 ulp (1 - (t/2) cot(t/2) at t = 1 cancels by a factor 12).
        assert abs(f(t) - ref) <= 5e-15 * abs(ref), (name, t, f(t), ref)


@pytest.mark.parametrize("name", sorted(COEFFICIENTS))
def test_coefficients_at_zero_are_their_limits(name):
    limits = {"sin_over_t": 1.0, "one_minus_cos_over_t2": 0.5, "t_minus_sin_over_t3": 1 / 6,
              "inv_t2_minus_cot_half_over_2t": 1 / 12, "tan_half_over_t": 0.5}
    assert abs(getattr(so3, name)(0.0) - limits[name]) <= np.finfo(float).eps * limits[name]


@pytest.mark.parametrize("series, threshold, closed", [
    (so3.T_MINUS_SIN_OVER_T3_SERIES, so3.SERIES_BELOW, COEFFICIENTS["t_minus_sin_over_t3"]),
    (so3.INV_T2_MINUS_COT_HALF_OVER_2T_SERIES, so3.SERIES_BELOW,
     COEFFICIENTS["inv_t2_minus_cot_half_over_2t"]),
    (so3.TAN_HALF_OVER_T_SERIES, so3.TAN_HALF_SERIES_BELOW, COEFFICIENTS["tan_half_over_t"]),
])
def test_series_are_exact_to_rounding_at_their_threshold(series, threshold, closed):
    # The truncated series at the threshold (where its truncation error is largest) against the
    # closed form: the public coefficients are the Taylor coefficients (each rounded to double),
    # summed far enough that truncation and their rounding stay below half an ulp.
    with mp.workdps(40):
        t = mp.mpf(threshold)
        partial = sum(mp.mpf(c) * t ** (2 * k) for k, c in enumerate(series))
        assert abs(partial / closed(t) - 1) < np.finfo(float).eps / 2
