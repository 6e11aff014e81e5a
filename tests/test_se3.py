"""Tests of lielib.se3: high-precision references, group properties, batching, cross-checks."""

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import RigidTransform, Rotation

from tests.numeric import assert_close, central_difference, to_np

from lielib import se3, so3

# Series/closed-form thresholds: 1 (SO(3) coefficients) and 2 (Q coefficients); pi branch.
ANGLES = [0.0, 1e-9, 1e-5, 0.3, 1.0, 1.999, 2.0, 2.001, np.pi - 1e-6, np.pi - 1e-9, np.pi]
# Generic axis and translation: no entry of J, J^-1 or Q vanishes, so entries are compared with
# a purely relative tolerance (exact zeros of the block structure compare exactly).
AXIS = np.array([1.0, 2.0, -2.0]) / 3.0
RHO = np.array([0.7, -0.4, 1.3])


def twist(angle, rho=RHO, axis=AXIS):
    return np.concatenate([rho, angle * axis])


# ---------------------------------------------------------------------------------------------
# mpmath references (40 digits) from the definitions: the 4x4 matrix exponential, ad(xi) from
# the commutator of hat matrices, and J = sum_k (+-ad)^k / (k + 1)!.


def mp_hat(xi):
    r1, r2, r3, x, y, z = xi
    return mp.matrix([[0, -z, y, r1], [z, 0, -x, r2], [-y, x, 0, r3], [0, 0, 0, 0]])


def mp_vee(X):
    return [X[0, 3], X[1, 3], X[2, 3], X[2, 1], X[0, 2], X[1, 0]]


def mp_ad(xi):
    X = mp_hat(xi)
    cols = []
    for j in range(6):
        e = [0] * 6
        e[j] = 1
        E = mp_hat(e)
        cols.append(mp_vee(X * E - E * X))
    return mp.matrix([[cols[j][i] for j in range(6)] for i in range(6)])


def mp_series_jacobian(ad, sign):
    term = mp.eye(6)
    total = mp.eye(6)
    k = 0
    while mp.mnorm(term, 1) > mp.mpf(10) ** -45:
        k += 1
        term = term * (sign * ad) / (k + 1)
        total += term
    return total


def mp_float(v):
    return [mp.mpf(float(x)) for x in v]


@pytest.mark.parametrize("angle", ANGLES)
def test_exp_against_mpmath(angle):
    xi = twist(angle)
    with mp.workdps(40):
        ref = to_np(mp.expm(mp_hat(mp_float(xi))))
    assert_close(se3.exp(xi), ref, atol=0.0)


@pytest.mark.parametrize("angle", ANGLES[:-1])
def test_log_inverts_mpmath_exp(angle):
    xi = twist(angle)
    with mp.workdps(40):
        T = to_np(mp.expm(mp_hat(mp_float(xi))))
    assert_close(se3.log(T), xi, atol=1e-15)


def test_log_at_exactly_pi():
    xi = twist(np.pi)
    T = se3.exp(xi)
    v = se3.log(T)
    assert abs(np.linalg.norm(v[3:]) - np.pi) < 1e-15
    assert_close(se3.exp(v), T, atol=1e-14)
    T = se3.from_rt(np.diag([1.0, -1.0, -1.0]), [1.0, 2.0, 3.0])
    assert_close(se3.exp(se3.log(T)), T, atol=1e-15)


JACOBIANS = {
    "jac_right": lambda xi: mp_series_jacobian(mp_ad(xi), -1),
    "jac_left": lambda xi: mp_series_jacobian(mp_ad(xi), +1),
    "jac_right_inv": lambda xi: mp.inverse(mp_series_jacobian(mp_ad(xi), -1)),
    "jac_left_inv": lambda xi: mp.inverse(mp_series_jacobian(mp_ad(xi), +1)),
}


@pytest.mark.parametrize("name", sorted(JACOBIANS))
@pytest.mark.parametrize("angle", ANGLES)
def test_jacobians_against_mpmath(name, angle):
    xi = twist(angle)
    with mp.workdps(40):
        ref = to_np(JACOBIANS[name](mp_float(xi)))
    assert_close(getattr(se3, name)(xi), ref, atol=0.0)


def test_q_matrix_is_upper_right_block_of_jac_left():
    xi = twist(0.8)
    np.testing.assert_array_equal(se3.q_matrix(xi), se3.jac_left(xi)[:3, 3:])


# ---------------------------------------------------------------------------------------------
# Properties

unit_interval = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def twists(draw, max_angle=np.pi - 1e-6, scale=2.0):
    v = np.array([draw(unit_interval) for _ in range(3)])
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, 1.0])
    angle = draw(st.floats(0.0, max_angle))
    rho = scale * np.array([draw(unit_interval) for _ in range(3)])
    return np.concatenate([rho, angle * v / np.linalg.norm(v)])


@st.composite
def poses(draw):
    return se3.exp(draw(twists()))


@given(twists())
def test_log_exp_round_trip(xi):
    assert_close(se3.log(se3.exp(xi)), xi, rtol=1e-10, atol=1e-12)


@given(poses(), poses(), poses())
def test_group_axioms(X, Y, Z):
    assert_close(se3.compose(se3.compose(X, Y), Z), se3.compose(X, se3.compose(Y, Z)), atol=1e-13)
    assert_close(se3.compose(X, np.eye(4)), X, atol=0)
    assert_close(se3.compose(X, se3.inverse(X)), np.eye(4), atol=1e-14)
    assert_close(se3.compose(se3.inverse(X), X), np.eye(4), atol=1e-14)
    assert_close(se3.inverse(X), np.linalg.inv(X), atol=1e-13)
    assert_close(se3.exp(-se3.log(X)), se3.inverse(X), atol=1e-13)


@given(poses(), poses(), twists())
def test_adjoint(X, Y, xi):
    assert_close(se3.adjoint(X @ Y), se3.adjoint(X) @ se3.adjoint(Y), atol=1e-13)
    assert_close(X @ se3.exp(xi) @ se3.inverse(X), se3.exp(se3.adjoint(X) @ xi), atol=1e-12)
    assert_close(se3.hat(se3.adjoint(X) @ xi), X @ se3.hat(xi) @ se3.inverse(X), atol=1e-13)
    assert_close(np.linalg.inv(se3.adjoint(X)), se3.adjoint(se3.inverse(X)), atol=1e-12)


@given(twists(max_angle=3.1))
def test_jacobian_identities(xi):
    Jr, Jl = se3.jac_right(xi), se3.jac_left(xi)
    assert_close(Jr, se3.jac_left(-xi), atol=0)
    assert_close(se3.jac_right_inv(xi), se3.jac_left_inv(-xi), atol=0)
    assert_close(Jr @ se3.jac_right_inv(xi), np.eye(6), atol=1e-13)
    assert_close(Jl @ se3.jac_left_inv(xi), np.eye(6), atol=1e-13)
    assert_close(se3.adjoint(se3.exp(xi)), Jl @ se3.jac_right_inv(xi), atol=1e-12)


@given(twists(max_angle=3.0))
def test_jacobians_against_finite_differences(xi):
    T = se3.exp(xi)
    fd = {
        "jac_right": central_difference(lambda v: se3.minus(T, se3.exp(v)), xi),
        "jac_left": central_difference(lambda v: se3.minus_left(T, se3.exp(v)), xi),
        "jac_right_inv": central_difference(lambda d: se3.log(se3.plus(T, d)), np.zeros(6)),
        "jac_left_inv": central_difference(lambda d: se3.log(se3.plus_left(T, d)), np.zeros(6)),
    }
    for name, J in fd.items():
        np.testing.assert_allclose(getattr(se3, name)(xi), J, atol=1e-7, err_msg=name)


@given(poses(), poses(), twists())
def test_plus_minus_round_trips(X, Y, xi):
    assert_close(se3.plus(X, se3.minus(X, Y)), Y, atol=1e-12)
    assert_close(se3.plus_left(X, se3.minus_left(X, Y)), Y, atol=1e-12)
    assert_close(se3.minus(X, se3.plus(X, xi)), xi, rtol=1e-9, atol=1e-11)
    assert_close(se3.minus_left(X, se3.plus_left(X, xi)), xi, rtol=1e-9, atol=1e-11)
    # The two sides are related by the adjoint: Exp(Ad_X xi) X = X Exp(xi).
    assert_close(se3.plus_left(X, se3.adjoint(X) @ xi), se3.plus(X, xi), atol=1e-12)


@given(poses(), poses())
def test_interpolate_endpoints_and_constant_twist(T0, T1):
    assert_close(se3.interpolate(T0, T1, 0.0), T0, atol=1e-15)
    assert_close(se3.interpolate(T0, T1, 1.0), T1, atol=1e-12)
    path = se3.interpolate(T0, T1, np.linspace(0.0, 1.0, 6))
    assert path.shape == (6, 4, 4)
    steps = se3.minus(path[:-1], path[1:])
    assert_close(steps, np.broadcast_to(se3.minus(T0, T1) / 5, steps.shape), atol=1e-11)


@given(poses())
def test_act_and_rt(T):
    R, t = se3.to_rt(T)
    np.testing.assert_array_equal(se3.from_rt(R, t), T)
    p = np.array([[0.1, 0.2, 0.3], [-1.0, 2.0, 0.5]])
    assert_close(se3.act(T, p), p @ R.T + t, atol=1e-15)
    homogeneous = np.c_[p, np.ones(2)] @ T.T
    assert_close(se3.act(T, p), homogeneous[:, :3], atol=1e-15)


def test_hat_vee(rng):
    xi = rng.normal(size=(4, 6))
    np.testing.assert_array_equal(se3.vee(se3.hat(xi)), xi)
    X = se3.hat([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(X[:3, 3], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(X[3], np.zeros(4))


# ---------------------------------------------------------------------------------------------
# Batching and broadcasting


def test_batched_equals_loop(rng):
    xi = rng.normal(size=(5, 7, 6))
    T = se3.exp(xi)
    assert T.shape == (5, 7, 4, 4)
    for i in range(5):
        for j in range(7):
            np.testing.assert_array_equal(T[i, j], se3.exp(xi[i, j]))
    np.testing.assert_array_equal(se3.log(T)[1, 2], se3.log(T[1, 2]))
    np.testing.assert_array_equal(se3.adjoint(T)[3, 4], se3.adjoint(T[3, 4]))
    for name in ("jac_right", "jac_left", "jac_right_inv", "jac_left_inv"):
        J = getattr(se3, name)(xi)
        assert J.shape == (5, 7, 6, 6)
        np.testing.assert_array_equal(J[4, 6], getattr(se3, name)(xi[4, 6]))


def test_broadcasting(rng):
    X = se3.random(rng, (5, 1))
    Y = se3.random(rng, (1, 7))
    XY = se3.compose(X, Y)
    assert XY.shape == (5, 7, 4, 4)
    assert_close(XY[2, 3], X[2, 0] @ Y[0, 3], atol=0)
    assert se3.plus(X, rng.normal(size=(1, 7, 6))).shape == (5, 7, 4, 4)
    assert se3.minus(X, Y).shape == (5, 7, 6)
    assert se3.act(X, rng.normal(size=(1, 7, 3))).shape == (5, 7, 3)
    assert se3.from_rt(so3.random(rng, (5, 1)), np.zeros((7, 3))).shape == (5, 7, 4, 4)
    assert se3.interpolate(X, Y, rng.uniform(size=(5, 7))).shape == (5, 7, 4, 4)


def test_random(rng):
    np.testing.assert_array_equal(se3.random(5, 3), se3.random(5, 3))
    T = se3.random(rng, 4000, translation_scale=2.0)
    assert T.shape == (4000, 4, 4)
    assert abs(T[:, :3, 3].std() - 2.0) < 0.05
    assert se3.random().shape == (4, 4)


# ---------------------------------------------------------------------------------------------
# Cross-checks with scipy and pytransform3d. Both order exponential coordinates rotation first,
# (omega, v); lielib orders them translation first, (rho, phi). The permutation is explicit.

SWAP = np.r_[3:6, 0:3]   # lielib (rho, phi) <-> (phi, rho)


def test_against_scipy_rigid_transform(rng):
    xi = rng.normal(size=(200, 6))
    xi[:, 3:] *= (rng.uniform(0, np.pi - 1e-3, 200) / np.linalg.norm(xi[:, 3:], axis=-1))[:, None]
    scipy_T = RigidTransform.from_exp_coords(xi[:, SWAP])
    np.testing.assert_allclose(se3.exp(xi), scipy_T.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(se3.log(se3.exp(xi)), scipy_T.as_exp_coords()[:, SWAP], atol=1e-11)
    T = se3.random(rng, 50)
    p = rng.normal(size=(50, 3))
    np.testing.assert_allclose(se3.act(T, p), RigidTransform.from_matrix(T).apply(p), atol=1e-14)
    R, t = se3.to_rt(T)
    np.testing.assert_allclose(
        se3.from_rt(R, t), RigidTransform.from_components(t, Rotation.from_matrix(R)).as_matrix(),
        atol=1e-15)
    np.testing.assert_allclose(se3.inverse(T), RigidTransform.from_matrix(T).inv().as_matrix(),
                               atol=1e-14)


def test_against_pytransform3d(rng):
    pt = pytest.importorskip("pytransform3d.transformations")
    P = np.eye(6)[SWAP]   # P @ (omega, v) = (v, omega)
    for _ in range(20):
        xi = rng.normal(size=6)
        T = se3.exp(xi)
        assert_close(se3.adjoint(T), P @ pt.adjoint_from_transform(T) @ P.T, atol=1e-14)
        assert_close(se3.jac_left(xi), P @ pt.left_jacobian_SE3(xi[SWAP]) @ P.T, atol=1e-12)
        assert_close(se3.jac_left_inv(xi), P @ pt.left_jacobian_SE3_inv(xi[SWAP]) @ P.T,
                     atol=1e-11)
    # The geodesic interpolation is the ScLERP of unit dual quaternions.
    T0, T1 = se3.random(rng, 2)
    dq0, dq1 = pt.dual_quaternion_from_transform(T0), pt.dual_quaternion_from_transform(T1)
    for t in (0.25, 0.5, 0.9):
        sclerp = pt.transform_from_dual_quaternion(pt.dual_quaternion_sclerp(dq0, dq1, t))
        assert_close(se3.interpolate(T0, T1, t), sclerp, atol=1e-13)


# ---------------------------------------------------------------------------------------------
# Bad input

BAD_POSE = np.eye(4)
BAD_POSE[3, 0] = 0.5


@pytest.mark.parametrize("func, args, match", [
    (se3.exp, (np.zeros(3),), r"xi must have shape \(\.\.\., 6\), got shape \(3,\)"),
    (se3.hat, (np.zeros((2, 5)),), r"xi must have shape \(\.\.\., 6\), got shape \(2, 5\)"),
    (se3.exp, ([0, 0, 0, np.nan, 0, 0],), r"xi contains NaN"),
    (se3.jac_right, (np.zeros(7),), r"xi must have shape"),
    (se3.jac_left_inv, (np.full(6, np.inf),), r"xi contains NaN or inf"),
    (se3.q_matrix, (np.zeros(3),), r"xi must have shape"),
    (se3.vee, (np.zeros((3, 3)),), r"X must have shape \(\.\.\., 4, 4\), got shape \(3, 3\)"),
    (se3.log, (np.eye(3),), r"T must have shape \(\.\.\., 4, 4\), got shape \(3, 3\)"),
    (se3.log, (2 * np.eye(4),), r"T\[\.\.\., :3, :3\] is not a rotation matrix"),
    (se3.log, (BAD_POSE,), r"T must have bottom row \(0, 0, 0, 1\) \(shape \(4, 4\)\)"),
    (se3.adjoint, (np.diag([1.0, 1, -1, 1]),), r"T\[\.\.\., :3, :3\] is not a rotation"),
    (se3.compose, (np.eye(4), np.full((4, 4), np.nan)), r"T2 contains NaN"),
    (se3.inverse, (np.zeros((2, 4, 4)),), r"T\[\.\.\., :3, :3\] is not a rotation"),
    (se3.act, (np.eye(4), np.zeros(4)), r"p must have shape \(\.\.\., 3\), got shape \(4,\)"),
    (se3.from_rt, (2 * np.eye(3), np.zeros(3)), r"R is not a rotation matrix"),
    (se3.from_rt, (np.eye(3), np.zeros(2)), r"t must have shape"),
    (se3.minus, (np.eye(4), BAD_POSE), r"Y must have bottom row"),
    (se3.minus_left, (BAD_POSE, np.eye(4)), r"X must have bottom row"),
    (se3.plus, (np.eye(4), np.zeros(3)), r"xi must have shape"),
    (se3.interpolate, (np.eye(4), np.eye(4), [np.nan]), r"t contains NaN"),
    (se3.interpolate, (np.eye(4), BAD_POSE, 0.5), r"T1 must have bottom row"),
])
def test_bad_input_raises(func, args, match):
    with pytest.raises(ValueError, match=match):
        func(*args)


# The documented Q coefficients against their closed forms in 80 digits, on both sides of
# SERIES_BELOW_Q (their closed forms cancel like t^4: evaluated below it they lose ~eps/t^4).
Q_CLOSED = [lambda t: (t - mp.sin(t)) / t ** 3,
            lambda t: (t ** 2 + 2 * mp.cos(t) - 2) / (2 * t ** 4),
            lambda t: (2 * t - 3 * mp.sin(t) + t * mp.cos(t)) / (2 * t ** 5)]


@pytest.mark.parametrize("t", [1e-9, 1e-5, 1e-3, 0.1, 0.3, 0.5, 1.0, 1.5, 1.999, 2.0, 2.001, 3.0,
                               np.pi - 1e-6, np.pi])
def test_q_coefficients_against_mpmath(t):
    with mp.workdps(80):        # the closed forms cancel 36 digits at t = 1e-9
        ref = [float(f(mp.mpf(t))) for f in Q_CLOSED]
    # 5e-15 relative, the book's accuracy standard for the core's coefficients.
    np.testing.assert_allclose(se3.q_coefficients(t), ref, rtol=5e-15, atol=0)
