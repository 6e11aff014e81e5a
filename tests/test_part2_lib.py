"""Tests of the functions Part II added to lielib: powers, angular velocities and twists, BCH,
screws (Chasles), dual-number differentiation and dual vectors, lines under dual quaternions,
dual-quaternion linear blending, screw-axis drawing. Each check also shows that a plausible wrong
answer fails it."""

import numpy as np
import pytest
from scipy.linalg import expm, logm

from lielib import dual, dualquat, screw, se3, so3, viz
from lielib.dual import Dual
from lielib.viz import screwaxis

# Tolerances: every quantity below is O(1) and computed in a handful of float64 operations,
# so 1e-12 is a few hundred ulp; a wrong formula misses by O(1) (or by the dropped BCH order).
TOL = 1e-12
rng = np.random.default_rng(20261217)


def random_twist(angle):
    axis = rng.standard_normal(3)
    return np.r_[rng.standard_normal(3), angle * axis / np.linalg.norm(axis)]


# -- powers -------------------------------------------------------------------------------------
@pytest.mark.parametrize("t", [-2.5, -1.0, -0.3, 0.0, 0.5, 1.0, 2.0])
def test_so3_power_is_matrix_power_for_any_real_t(t):
    R = so3.exp(np.array([0.3, -0.7, 0.4]))
    ref = np.real(expm(t * logm(R)))
    np.testing.assert_allclose(so3.power(R, t), ref, atol=TOL)
    if t < 0:   # Gallo's (273) as printed, sin|t r|, is Exp(|t| r) there: not R^t
        assert np.abs(so3.power(R, abs(t)) - ref).max() > 0.1


def test_so3_power_integer_is_repeated_product():
    R = so3.random(rng)
    np.testing.assert_allclose(so3.power(R, 3.0), R @ R @ R, atol=1e-11)
    np.testing.assert_allclose(so3.power(R, -1.0), R.T, atol=TOL)


@pytest.mark.parametrize("t", [-1.5, -0.5, 0.25, 2.0])
def test_se3_power(t):
    T = se3.exp(random_twist(1.1))
    np.testing.assert_allclose(se3.power(T, t), np.real(expm(t * logm(T))), atol=1e-11)
    np.testing.assert_allclose(se3.power(T, 2.0), T @ T, atol=1e-11)


def test_power_rejects_bad_input():
    with pytest.raises(ValueError, match="R"):
        so3.power(np.eye(3) * 2, 0.5)
    with pytest.raises(ValueError, match="t"):
        so3.power(np.eye(3), np.nan)
    with pytest.raises(ValueError, match="T"):
        se3.power(np.ones((4, 4)), 0.5)


# -- angular velocity and twists ------------------------------------------------------------------
def test_angular_velocities_eqs_229_230():
    R0, w = so3.random(rng), rng.standard_normal(3)
    R_dot = R0 @ so3.hat(w)                       # body angular velocity w
    np.testing.assert_allclose(so3.body_angular_velocity(R0, R_dot), w, atol=TOL)
    np.testing.assert_allclose(so3.space_angular_velocity(R0, R_dot), R0 @ w, atol=TOL)
    # the wrong side reads R^T w, not R w
    assert np.abs(so3.space_angular_velocity(R0, R_dot) - R0.T @ w).max() > 0.1


def test_twists_and_adjoint():
    T, xi = se3.random(rng), rng.standard_normal(6)
    T_dot = T @ se3.hat(xi)
    np.testing.assert_allclose(se3.body_twist(T, T_dot), xi, atol=TOL)
    np.testing.assert_allclose(se3.space_twist(T, T_dot), se3.adjoint(T) @ xi, atol=1e-11)
    assert np.abs(se3.space_twist(T, T_dot) - xi).max() > 0.1


def test_velocity_shape_errors():
    with pytest.raises(ValueError, match="R_dot"):
        so3.body_angular_velocity(np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="T_dot"):
        se3.space_twist(np.eye(4), np.zeros((3, 3)))


# -- BCH --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("group,dim", [(so3, 3), (se3, 6)])
def test_bch_error_shrinks_with_fourth_power(group, dim):
    a, b = rng.standard_normal(dim), rng.standard_normal(dim)
    errs = {}
    for order in (1, 2, 3):
        errs[order] = []
        for s in (1e-1, 5e-2):
            exact = group.log(group.exp(s * a) @ group.exp(s * b))
            errs[order].append(np.abs(group.bch(s * a, s * b, order) - exact).max())
    # halving the size divides the error of order k by about 2^(k+1)
    for order, expected in ((1, 4.0), (2, 8.0), (3, 16.0)):
        ratio = errs[order][0] / errs[order][1]
        assert expected * 0.7 < ratio < expected * 1.4, (order, ratio)


def test_bch_commuting_arguments_add():
    a = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(so3.bch(a, 2 * a), 3 * a, atol=TOL)
    with pytest.raises(ValueError, match="order"):
        so3.bch(a, a, order=4)
    with pytest.raises(ValueError, match="b"):
        se3.bch(np.zeros(6), np.zeros(3))


def test_curly_hat_is_the_bracket():
    a, b = rng.standard_normal(6), rng.standard_normal(6)
    A, B = se3.hat(a), se3.hat(b)
    np.testing.assert_allclose(se3.hat(se3.curly_hat(a) @ b), A @ B - B @ A, atol=TOL)
    np.testing.assert_allclose(expm(se3.curly_hat(a)), se3.adjoint(se3.exp(a)), atol=1e-11)
    # the transposed block (hat(rho) below the diagonal) is not the bracket
    wrong = se3.curly_hat(a).copy()
    wrong[3:, :3], wrong[:3, 3:] = wrong[:3, 3:], 0.0
    assert np.abs(se3.hat(wrong @ b) - (A @ B - B @ A)).max() > 0.1


# -- screws -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("angle", [1e-9, 1e-4, 1.0, 2.5, np.pi - 1e-6])
def test_screw_round_trips(angle):
    xi = random_twist(angle)
    l, m, theta, d = screw.from_twist(xi)
    np.testing.assert_allclose(screw.to_twist(l, m, theta, d), xi, atol=1e-12)
    T = se3.exp(xi)
    np.testing.assert_allclose(screw.to_pose(l, m, theta, d), T, atol=1e-11)
    if angle > 1e-3:    # Gallo's (383) from the pose; cot(theta/2) amplifies rounding below
        for a, b in zip(screw.from_pose(T), (l, m, theta, d)):
            np.testing.assert_allclose(a, b, atol=1e-9)
    for a, b in zip(dualquat.to_screw(dualquat.from_matrix(T)), (l, m, theta, d)):
        np.testing.assert_allclose(a, b, atol=1e-7 if angle < 1e-3 else 1e-10)


def test_screw_against_pytransform3d():
    pt = pytest.importorskip("pytransform3d.transformations")
    T = se3.exp(random_twist(1.7))
    q, s, h, th = pt.screw_parameters_from_dual_quaternion(pt.dual_quaternion_from_transform(T))
    l, m, theta, d = screw.from_pose(T)
    np.testing.assert_allclose([theta, screw.pitch(theta, d)], [th, h], atol=1e-12)
    np.testing.assert_allclose(l, s, atol=1e-12)
    # q is some point on the axis: the axis point of (l, m) differs from it along l only
    diff = screw.axis_point(l, m) - q
    np.testing.assert_allclose(diff - np.dot(diff, l) * l, 0.0, atol=1e-12)
    # the wrong sign of the moment (m = l x p) puts the axis through -p
    diff_wrong = screw.axis_point(l, -m) - q
    assert np.linalg.norm(diff_wrong - np.dot(diff_wrong, l) * l) > 1e-3


def test_pure_translation_and_pitch():
    l, m, theta, d = screw.from_twist(np.array([0.0, 0.0, 2.0, 0, 0, 0]))
    np.testing.assert_allclose(l, [0, 0, 1.0])
    assert theta == 0.0 and d == pytest.approx(2.0) and np.all(m == 0.0)
    assert screw.pitch(0.0, 2.0) == np.inf and screw.pitch(0.0, 0.0) == 0.0
    assert screw.pitch(2.0, 1.0) == pytest.approx(0.5)
    np.testing.assert_allclose(screw.to_pose(l, m, theta, d)[:3, 3], [0, 0, 2.0])


def test_screw_errors():
    with pytest.raises(ValueError, match="perpendicular"):
        screw.to_twist([1.0, 0, 0], [1.0, 0, 0], 1.0, 0.0)
    with pytest.raises(ValueError, match="unit"):
        screw.to_pose([2.0, 0, 0], [0, 1.0, 0], 1.0, 0.0)
    with pytest.raises(ValueError, match="xi"):
        screw.from_twist(np.zeros(5))


# -- dual numbers -------------------------------------------------------------------------------------
def test_forward_mode_derivative():
    x = np.linspace(0.2, 3.0, 9)
    f = lambda z: dual.sin(z) * dual.exp(z) / (1.0 + z * z)
    val, der = dual.derivative(f, x)
    ref = (np.cos(x) * np.exp(x) + np.sin(x) * np.exp(x)) / (1 + x**2) \
        - np.sin(x) * np.exp(x) * 2 * x / (1 + x**2) ** 2
    np.testing.assert_allclose(val, np.sin(x) * np.exp(x) / (1 + x**2), rtol=TOL)
    np.testing.assert_allclose(der, ref, rtol=1e-12)
    assert np.abs(der - np.cos(x) * np.exp(x) / (1 + x**2)).max() > 0.1   # dropped product rule
    with pytest.raises(ValueError, match="Dual"):
        dual.derivative(lambda z: 1.0, x)


def test_dual_dot_and_cross_of_lines():
    # two lines: z axis, and a line along x through (0, 2, 0): distance 2, angle 90 degrees
    l1, m1 = np.array([0, 0, 1.0]), np.zeros(3)
    p2, l2 = np.array([0, 2.0, 0]), np.array([1.0, 0, 0])
    L1, L2 = Dual(l1, m1), Dual(l2, np.cross(p2, l2))
    c = dual.dot(L1, L2)                    # cos(theta + eps d) = cos theta - eps d sin theta
    assert abs(float(c.re)) < TOL and float(c.du) == pytest.approx(-2.0)
    # the element-wise list that eq. (343) prints is a vector, not this dual number
    assert np.shape(L1.re * L2.re) == (3,) and np.shape(c.re) == ()
    X = dual.cross(L1, L2)
    np.testing.assert_allclose(X.re, np.cross(l1, l2))
    with pytest.raises(ValueError, match="3-vector"):
        dual.dot(Dual(np.zeros(2)), L1)
    with pytest.raises(ValueError, match="3-vector"):
        dual.cross(L1, Dual(np.zeros(4)))


# -- dual quaternions: lines and DLB ---------------------------------------------------------------
def test_act_line_moves_the_line():
    T = se3.random(rng)
    q = dualquat.from_matrix(T)
    p, l = rng.standard_normal(3), np.array([0.0, 0.6, 0.8])
    l2, m2 = dualquat.act_line(q, l, np.cross(p, l))
    R, t = T[:3, :3], T[:3, 3]
    np.testing.assert_allclose(l2, R @ l, atol=TOL)
    np.testing.assert_allclose(m2, np.cross(R @ p + t, R @ l), atol=1e-11)
    # the point conjugate (used for points) does not move lines
    L = np.r_[0, l, 0, np.cross(p, l)]
    wrong = dualquat.multiply(dualquat.multiply(q, L), dualquat.conjugate_both(q))[5:]
    assert np.abs(wrong - m2).max() > 1e-3
    with pytest.raises(ValueError, match="dq"):
        dualquat.act_line(np.ones(8), l, l)


def test_dlb_two_poses_endpoints_and_frame_invariance():
    A, B = se3.random(rng), se3.random(rng)
    qa, qb = dualquat.from_matrix(A), dualquat.from_matrix(B)
    stack = np.stack([qa, -qb])             # sign of the second flipped: DLB must align it
    for w, ref in (((1.0, 0.0), A), ((0.0, 1.0), B)):
        np.testing.assert_allclose(dualquat.to_matrix(dualquat.dlb(stack, np.array(w))), ref,
                                   atol=1e-12)
    mid = dualquat.dlb(stack, np.array([0.5, 0.5]))
    qr, qd = mid[:4], mid[4:]
    assert abs(np.linalg.norm(qr) - 1) < TOL and abs(qr @ qd) < TOL
    C = dualquat.from_matrix(se3.random(rng))
    left = dualquat.dlb(np.stack([dualquat.multiply(C, qa), dualquat.multiply(C, qb)]),
                        np.array([0.3, 0.7]))
    right = dualquat.multiply(C, dualquat.dlb(np.stack([qa, qb]), np.array([0.3, 0.7])))
    np.testing.assert_allclose(dualquat.to_matrix(left), dualquat.to_matrix(right), atol=1e-12)
    # without the sign alignment the blend of q and -q cancels
    with pytest.raises(ValueError, match="vanishing"):
        dualquat.dlb(np.stack([qa, qa]), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="weights"):
        dualquat.dlb(np.stack([qa, qb]), np.array([1.0]))
    with pytest.raises(ValueError, match="stack"):
        dualquat.dlb(qa, np.array([1.0]))


def test_dlb_agrees_with_sclerp_at_the_midpoint_only():
    A = np.eye(4)
    B = se3.exp(np.array([1.0, 0.0, 0.5, 0.0, 0.0, 2.0]))
    qa, qb = dualquat.from_matrix(A), dualquat.from_matrix(B)

    def both(t):
        s = dualquat.to_matrix(dualquat.sclerp(qa, qb, t))
        b = dualquat.to_matrix(dualquat.dlb(np.stack([qa, qb]), np.array([1 - t, t])))
        return s, b

    # (1 + q) / |1 + q| = q^(1/2) exactly: the dual number 2 cos(theta_hat/2) divides out
    s, b = both(0.5)
    np.testing.assert_allclose(b, s, atol=1e-12)
    s, b = both(0.25)
    assert np.abs(s - b).max() > 1e-2


# -- viz --------------------------------------------------------------------------------------------
def test_axis_segment_and_scene():
    l, m = np.array([0, 0, 1.0]), np.cross([1.0, 2.0, 0.0], [0, 0, 1.0])
    seg = screwaxis.axis_segment(l, m, 2.0)
    np.testing.assert_allclose(seg, [[1, 2, -2], [1, 2, 2]], atol=TOL)
    seg_c = screwaxis.axis_segment(l, m, 1.0, center=[0, 0, 5.0])
    np.testing.assert_allclose(seg_c.mean(axis=0), [1, 2, 5], atol=TOL)
    scene = screwaxis.scene_screw_axis(viz.Scene(), "axis", l, m)
    assert len(scene.commands) > 5
    with pytest.raises(ValueError, match="one line"):
        screwaxis.axis_segment(np.tile(l, (2, 1)), np.tile(m, (2, 1)))


# -- the free algebra behind the BCH derivation ------------------------------------------------------
def test_freealg_bch_terms_exact_and_wrong_sign_fails():
    from lielib.symbolic import freealg as fa
    series, terms = fa.bch_series(4), fa.bch_commutators(4)
    for k in range(1, 5):
        assert fa.add(fa.degree_part(series, k), fa.scale(-1, terms[k - 1])) == {}
    wrong = fa.scale(-1, terms[1])                       # -[X, Y]/2
    assert fa.add(fa.degree_part(series, 2), fa.scale(-1, wrong)) != {}
    X, Y = fa.letter("X"), fa.letter("Y")
    assert fa.bracket(X, X, 2) == {}
    with pytest.raises(ValueError, match="degrees"):
        fa.bch_commutators(5)


def test_to_pose_accurate_at_small_angles_where_391_cancels():
    v = rng.standard_normal(3)
    xi = np.r_[rng.standard_normal(3), 1e-9 * v / np.linalg.norm(v)]
    l, m, theta, d = screw.from_twist(xi)
    ref = se3.exp(xi)
    np.testing.assert_allclose(screw.to_pose(l, m, theta, d), ref, atol=1e-14)
    p = screw.axis_point(l, m)                      # Gallo's (391) evaluated as printed
    naive = p - np.sin(theta) * np.cross(l, p) - np.cos(theta) * p + d * l
    assert np.abs(naive - ref[:3, 3]).max() > 1e-10
