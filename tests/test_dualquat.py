"""Dual quaternions: poses, products, norms, exp/log, screws, ScLERP, dual Rodrigues parameters.

Cross-checked against lielib.se3 (matrices), scipy's RigidTransform and pytransform3d, and
against Yu, Ge, Langer, Arbab (2023), Tables 1-4 (seeds/000_84c861579eec850e.txt).
"""

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import RigidTransform, Rotation

import pytransform3d.transformations as pt
from lielib import dualquat as dq
from lielib import se3, so3
from lielib.dual import Dual


def same_pose(a, b, atol=1e-12):
    """a == b or a == -b row by row (dq and -dq are the same pose)."""
    a, b = np.broadcast_arrays(np.asarray(a), np.asarray(b))
    s = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, s * b, atol=atol, rtol=0)


def rand_dq(rng, size=(), scale=1.0):
    return dq.from_matrix(se3.random(rng, size, translation_scale=scale))


def twist(rng, n, angle=None):
    """(n, 6) twists (rho, phi) with |phi| = angle (or uniform in [0, pi))."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    ang = rng.uniform(0, np.pi, n) if angle is None else np.full(n, angle)
    return np.concatenate([rng.normal(size=(n, 3)), ang[:, None] * axis], axis=-1)


def half_twist(xi):
    # se3 twist xi = (rho, phi)  ->  pure dual quaternion (0, phi/2) + eps (0, rho/2)
    z = np.zeros(xi.shape[:-1] + (1,))
    return np.concatenate([z, xi[..., 3:] / 2, z, xi[..., :3] / 2], axis=-1)


# -- poses -------------------------------------------------------------------------------------
def test_matrix_round_trip_and_layout(rng):
    T = se3.random(rng, (4, 5), translation_scale=3.0)
    Q = dq.from_matrix(T)
    assert Q.shape == (4, 5, 8) and Q.dtype == np.float64
    np.testing.assert_allclose(dq.to_matrix(Q), T, atol=1e-14)
    R, t = dq.to_rt(Q)
    np.testing.assert_allclose(R, T[..., :3, :3], atol=1e-15)
    np.testing.assert_allclose(t, T[..., :3, 3], atol=1e-14)
    # qd = 1/2 t qr, written out for one pose (Hamilton, scalar first)
    w, v = Q[0, 0, 0], Q[0, 0, 1:4]
    tt = T[0, 0, :3, 3]
    np.testing.assert_allclose(Q[0, 0, 4:], 0.5 * np.r_[-tt @ v, w * tt + np.cross(tt, v)], atol=1e-15)
    assert np.all(Q[..., 0] >= 0)


def test_from_rt_broadcasts(rng):
    R = so3.random(rng, (5,))
    Q = dq.from_rt(R, np.array([1.0, 2.0, 3.0]))
    assert Q.shape == (5, 8)
    np.testing.assert_allclose(dq.to_rt(Q)[1], np.tile([1.0, 2.0, 3.0], (5, 1)), atol=1e-14)
    assert dq.from_rt(R[0], rng.normal(size=(2, 3, 3))).shape == (2, 3, 8)


def test_matches_scipy_rigid_transform(rng):
    # scipy >= 1.16: as_dual_quat(scalar_first=True) is (qr_w, qr_xyz, qd_w, qd_xyz), qd = 1/2 t qr,
    # i.e. our layout exactly; its sign choice differs (dq ~ -dq), so compare up to sign.
    T = se3.random(rng, (50,), translation_scale=2.0)
    ours = dq.from_matrix(T)
    theirs = RigidTransform.from_matrix(T).as_dual_quat(scalar_first=True)
    same_pose(ours, theirs)
    back = RigidTransform.from_dual_quat(ours, scalar_first=True).as_matrix()
    np.testing.assert_allclose(back, T, atol=1e-13)
    # scipy's default scalar-last layout is (qr_xyz, qr_w, qd_xyz, qd_w)
    last = RigidTransform.from_matrix(T).as_dual_quat()
    same_pose(ours, last[:, [3, 0, 1, 2, 7, 4, 5, 6]])


def test_matches_pytransform3d(rng):
    # pytransform3d: (pw, px, py, pz, qw, qx, qy, qz) = real then dual, scalar first: our layout
    T = se3.random(rng, (20,), translation_scale=2.0)
    for Ti, Qi in zip(T, dq.from_matrix(T)):
        same_pose(Qi, pt.dual_quaternion_from_transform(Ti))
        np.testing.assert_allclose(pt.transform_from_dual_quaternion(Qi), Ti, atol=1e-13)


# -- algebra -----------------------------------------------------------------------------------
def test_multiply_is_compose(rng):
    A = se3.random(rng, (30,), translation_scale=2.0)
    B = se3.random(rng, (30,), translation_scale=2.0)
    same_pose(dq.multiply(dq.from_matrix(A), dq.from_matrix(B)), dq.from_matrix(se3.compose(A, B)))
    # inverse = quaternion conjugate (Gallo eq. 365); identity
    Q = dq.from_matrix(A)
    same_pose(dq.conjugate_quaternion(Q), dq.from_matrix(se3.inverse(A)))
    same_pose(dq.multiply(Q, dq.conjugate_quaternion(Q)), dq.identity(30))
    same_pose(dq.multiply(dq.identity(), Q), Q, atol=0)


def test_multiply_associative_and_broadcasting(rng):
    a, b, c = rng.normal(size=(3, 7, 8))
    np.testing.assert_allclose(dq.multiply(dq.multiply(a, b), c), dq.multiply(a, dq.multiply(b, c)),
                               atol=1e-12)
    assert dq.multiply(rng.normal(size=(4, 1, 8)), rng.normal(size=(3, 8))).shape == (4, 3, 8)


def test_conjugate_product_rules(rng):
    # Gallo eqs. (349)-(351) on general (non-unit) dual quaternions
    a, b = rng.normal(size=(2, 10, 8))
    ab = dq.multiply(a, b)
    np.testing.assert_allclose(dq.conjugate_dual(ab), dq.multiply(dq.conjugate_dual(a), dq.conjugate_dual(b)), atol=1e-13)
    np.testing.assert_allclose(dq.conjugate_quaternion(ab),
                               dq.multiply(dq.conjugate_quaternion(b), dq.conjugate_quaternion(a)), atol=1e-13)
    np.testing.assert_allclose(dq.conjugate_both(ab),
                               dq.multiply(dq.conjugate_both(b), dq.conjugate_both(a)), atol=1e-13)
    np.testing.assert_allclose(dq.conjugate_both(a), dq.conjugate_dual(dq.conjugate_quaternion(a)))


def test_act_matches_se3(rng):
    T = se3.random(rng, (40,), translation_scale=2.0)
    p = rng.normal(size=(40, 3))
    np.testing.assert_allclose(dq.act(dq.from_matrix(T), p), se3.act(T, p), atol=1e-13)
    # one pose, many points
    np.testing.assert_allclose(dq.act(dq.from_matrix(T[0]), p), se3.act(T[0], p), atol=1e-13)


# -- norm ----------------------------------------------------------------------------------------
def test_norm(rng):
    Q = rand_dq(rng, (20,), 5.0)
    n = dq.norm(Q)
    assert isinstance(n, Dual)
    np.testing.assert_allclose(n.re, 1.0, atol=1e-15)
    np.testing.assert_allclose(n.du, 0.0, atol=1e-14)
    # general dq: |dq|^2 = dq dq* is a dual scalar (Yu eq. 4), and norm() is its square root
    a = rng.normal(size=(20, 8))
    p = dq.multiply(a, dq.conjugate_quaternion(a))
    np.testing.assert_allclose(p[:, [1, 2, 3, 5, 6, 7]], 0.0, atol=1e-13)
    n2 = dq.norm(a) * dq.norm(a)
    np.testing.assert_allclose(n2.re, p[:, 0], rtol=1e-13)
    np.testing.assert_allclose(n2.du, p[:, 4], rtol=1e-12, atol=1e-13)
    # Yu eq. (4): sum of squared dual coordinates
    s = sum(Dual(a[:, k], a[:, k + 4]) ** 2 for k in range(4))
    np.testing.assert_allclose(s.re, p[:, 0], rtol=1e-13)
    np.testing.assert_allclose(s.du, p[:, 4], rtol=1e-12, atol=1e-13)


def test_normalize(rng):
    Q = rand_dq(rng, (20,), 3.0)
    # scaling by a dual number a + eps b is undone exactly
    a, b = rng.uniform(0.2, 5, 20), rng.normal(size=20)
    scaled = np.concatenate([a[:, None] * Q[:, :4], a[:, None] * Q[:, 4:] + b[:, None] * Q[:, :4]], -1)
    np.testing.assert_allclose(dq.normalize(scaled), Q, atol=1e-14)
    # any 8-vector with qr != 0 becomes a unit dual quaternion
    N = dq.normalize(rng.normal(size=(50, 8)) * 3)
    np.testing.assert_allclose(np.linalg.norm(N[:, :4], axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.sum(N[:, :4] * N[:, 4:], -1), 0.0, atol=1e-15)
    np.testing.assert_allclose(dq.normalize(N), N, atol=1e-15)
    # perturbed unit dq -> a nearby unit one
    P = dq.normalize(Q + 1e-6 * rng.normal(size=Q.shape))
    assert np.abs(P - Q).max() < 1e-4
    dq.to_matrix(P, tol=1e-14)


# -- exp / log ---------------------------------------------------------------------------------
def test_exp_is_se3_exp_of_the_twist(rng):
    # The mapping: exp((0, phi/2) + eps (0, rho/2)) == from_matrix(se3.exp((rho, phi)))
    xi = twist(rng, 60)
    same_pose(dq.exp(half_twist(xi)), dq.from_matrix(se3.exp(xi)), atol=1e-13)
    # independent of lielib.se3: scipy's matrix exponential of hat(xi)
    for x in xi[:10]:
        X = np.zeros((4, 4))
        X[:3, :3] = so3.hat(x[3:])
        X[:3, 3] = x[:3]
        same_pose(dq.exp(half_twist(x)), dq.from_matrix(expm(X)), atol=1e-13)


def test_log_is_half_se3_log(rng):
    T = se3.random(rng, (60,), translation_scale=3.0)
    L = dq.log(dq.from_matrix(T))
    assert L.shape == (60, 8)
    np.testing.assert_array_equal(L[:, [0, 4]], 0.0)  # assigned, not computed: a pure quaternion
    np.testing.assert_allclose(L, half_twist(se3.log(T)), atol=1e-12)
    # and log(-dq) = log(dq): the sign is chosen with qr_w >= 0
    np.testing.assert_allclose(dq.log(-dq.from_matrix(T)), L, atol=1e-15)


# angle = 2 h: 2 -+ 2e-3 straddles h = 1, where the coefficients of exp and log switch series
@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-4, 1e-2, 0.0999, 0.1001, 0.5, 1.998, 2.0,
                                   2.002, np.pi - 1e-3, np.pi - 1e-6, np.pi - 1e-9])
def test_exp_log_round_trip(angle, rng):
    xi = twist(rng, 20, angle)
    v = half_twist(xi)
    Q = dq.exp(v)
    dq.to_matrix(Q, tol=1e-14)                 # unit to rounding
    np.testing.assert_allclose(dq.log(Q), v, atol=2e-15 * (1 + np.abs(v).max()))
    # accurate against the matrix exponential (a different code path), incl. the series region
    same_pose(Q, dq.from_matrix(se3.exp(xi)), atol=1e-14)
    same_pose(dq.exp(dq.log(Q)), Q, atol=1e-15)


def _exp_reference(v):
    # the closed form of dq.exp's docstring in 40-digit arithmetic, no series
    mp.mp.dps = 40
    w, u = [mp.mpf(x) for x in v[1:4]], [mp.mpf(x) for x in v[5:8]]
    h = mp.sqrt(sum(x * x for x in w))
    wu = sum(a * b for a, b in zip(w, u))
    s, c2 = (mp.sin(h) / h, (mp.cos(h) - mp.sin(h) / h) / h**2) if h else (mp.mpf(1), -mp.mpf(1) / 3)
    return np.array([float(x) for x in [mp.cos(h), *(s * x for x in w), -wu * s,
                                        *(s * b + wu * c2 * a for a, b in zip(w, u))]])


# h = 1 +- 1e-3: where so3.t_minus_sin_over_t3, of which exp's c is made, switches to its series
@pytest.mark.parametrize("h", [0.0, 1e-12, 1e-6, 1e-3, 0.0499, 0.0501, 0.7, 0.999, 1.001,
                               np.pi / 2 - 1e-9])
def test_exp_against_mpmath(h, rng):
    for _ in range(5):
        axis = rng.normal(size=3)
        v = np.r_[0.0, h * axis / np.linalg.norm(axis), 0.0, rng.normal(size=3)]
        np.testing.assert_allclose(dq.exp(v), _exp_reference(v), atol=1e-15, rtol=0)


def test_log_at_pi(rng):
    # rotation by exactly pi: qr_w = 0, either axis sign is a valid log; exp(log) gives dq back
    Q = dq.from_screw([0.0, 0.6, 0.8], [1.0, 0.0, 0.0], np.pi, 0.7)
    L = dq.log(Q)
    same_pose(dq.exp(L), Q, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(L[1:4]), np.pi / 2)


def test_exp_general_dual_quaternion(rng):
    # a nonzero dual scalar part s = a + eps b commutes and factors out: exp(s + v) = exp(s) exp(v)
    v = half_twist(twist(rng, 5))
    a, b = 0.3, -0.7
    g = v.copy()
    g[:, 0], g[:, 4] = a, b
    E = dq.exp(v)
    s = np.exp(a)
    np.testing.assert_allclose(dq.exp(g), np.concatenate([s * E[:, :4], s * E[:, 4:] + s * b * E[:, :4]], -1),
                               atol=1e-14)


def test_power(rng):
    Q = rand_dq(rng, (10,), 2.0)
    same_pose(dq.power(Q, 2.0), dq.multiply(Q, Q), atol=1e-13)
    same_pose(dq.power(Q, 0.5), dq.exp(0.5 * dq.log(Q)), atol=1e-15)
    same_pose(dq.power(Q, -1.0), dq.conjugate_quaternion(Q), atol=1e-13)


# -- screws --------------------------------------------------------------------------------------
def test_screw_round_trip(rng):
    Q = rand_dq(rng, (100,), 3.0)
    l, m, theta, d = dq.to_screw(Q)
    np.testing.assert_allclose(np.linalg.norm(l, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.sum(l * m, -1), 0.0, atol=1e-14)
    assert np.all((theta >= 0) & (theta <= np.pi))
    same_pose(dq.from_screw(l, m, theta, d), Q, atol=1e-13)


def test_screw_geometry(rng):
    # rotation theta about the line through p with direction l, then d along l
    l = np.array([2.0, -1.0, 2.0]) / 3.0
    p = np.array([0.5, 1.0, -2.0])
    theta, d = 1.2, 0.4
    Q = dq.from_screw(l, np.cross(p, l), theta, d)
    R = so3.exp(theta * l)
    np.testing.assert_allclose(dq.to_matrix(Q)[:3, 3], p - R @ p + d * l, atol=1e-14)
    np.testing.assert_allclose(dq.act(Q, p + 3 * l), p + (3 + d) * l, atol=1e-14)  # axis slides
    # Gallo eqs. (383), (384): m = 1/2 [T x n + cot(phi/2) (n x T) x n], d = T . n
    Ts = dq.to_matrix(Q)[:3, 3]
    l2, m2, th2, d2 = dq.to_screw(Q)
    np.testing.assert_allclose(m2, 0.5 * (np.cross(Ts, l) + np.cross(np.cross(l, Ts), l) / np.tan(theta / 2)), atol=1e-14)
    np.testing.assert_allclose(d2, Ts @ l, atol=1e-15)
    np.testing.assert_allclose([th2, d2], [theta, d], atol=1e-15)


def test_screw_pure_translation_and_identity():
    T = np.eye(4)
    T[:3, 3] = [1.0, -2.0, 2.0]
    l, m, theta, d = dq.to_screw(dq.from_matrix(T))
    np.testing.assert_allclose(l, [1 / 3, -2 / 3, 2 / 3], atol=1e-15)
    # no rotation: the moment and the angle vanish to rounding (angles to ~eps rad)
    np.testing.assert_allclose(m, 0.0, atol=1e-15)
    assert abs(theta) <= 1e-15 and d == pytest.approx(3.0)
    np.testing.assert_allclose(dq.to_matrix(dq.from_screw(l, m, theta, d)), T, atol=1e-15)
    l, m, theta, d = dq.to_screw(dq.identity())
    np.testing.assert_array_equal(l, [1.0, 0.0, 0.0])  # the documented default axis, assigned
    assert abs(theta) <= 1e-15 and abs(d) <= 1e-15
    # m is irrelevant when theta = 0 (only a Plücker-consistent one is accepted)
    np.testing.assert_allclose(dq.from_screw(l, [0.0, 4.0, 5.0], 0.0, 2.0),
                               dq.from_matrix(np.r_[np.c_[np.eye(3), [2.0, 0, 0]], [[0, 0, 0, 1]]]), atol=1e-15)


@pytest.mark.parametrize("theta", [1e-9, 1e-6, np.pi - 1e-9, np.pi])
def test_screw_near_singular_angles(theta, rng):
    l = rng.normal(size=(10, 3))
    l /= np.linalg.norm(l, axis=-1, keepdims=True)
    p = rng.normal(size=(10, 3))
    d = rng.normal(size=10)
    Q = dq.from_screw(l, np.cross(p, l), theta, d)
    l2, m2, th2, d2 = dq.to_screw(Q)
    same_pose(dq.from_screw(l2, m2, th2, d2), Q, atol=1e-14)
    if theta < np.pi:
        np.testing.assert_allclose(th2, theta, rtol=1e-9)
        np.testing.assert_allclose(d2, d, atol=1e-9)
        np.testing.assert_allclose(l2, l, atol=1e-9)


def test_screw_matches_pytransform3d(rng):
    # pytransform3d: (q point on axis, s_axis, pitch h, theta) -> l = s_axis, m = q x s, d = h theta;
    # pure translation: pytransform3d h = inf, theta = |t|; ours theta = 0, d = |t|.
    for Q in rand_dq(rng, (15,), 2.0):
        q, s, h, th = pt.screw_parameters_from_dual_quaternion(Q)
        l, m, theta, d = dq.to_screw(Q)
        np.testing.assert_allclose(l, s, atol=1e-12)
        np.testing.assert_allclose(m, np.cross(q, s), atol=1e-11)
        np.testing.assert_allclose([theta, d], [th, h * th], atol=1e-12)
    Q = dq.from_matrix(np.r_[np.c_[np.eye(3), [0.0, 3.0, 4.0]], [[0, 0, 0, 1]]])
    q, s, h, th = pt.screw_parameters_from_dual_quaternion(Q)
    l, m, theta, d = dq.to_screw(Q)
    assert h == np.inf and th == pytest.approx(d) and abs(theta) <= 1e-15  # inf: pytransform3d's flag
    np.testing.assert_allclose(l, s)


# -- ScLERP --------------------------------------------------------------------------------------
def test_sclerp(rng):
    T0 = se3.random(rng, (10,), translation_scale=2.0)
    T1 = se3.random(rng, (10,), translation_scale=2.0)
    A, B = dq.from_matrix(T0), dq.from_matrix(T1)
    np.testing.assert_allclose(dq.sclerp(A, B, 0.0), A, atol=1e-15)
    same_pose(dq.sclerp(A, B, 1.0), B, atol=1e-13)
    ts = np.linspace(0, 1, 7)[:, None]                      # (7, 1) against (10,) batch
    S = dq.sclerp(A, B, ts)
    assert S.shape == (7, 10, 8)
    same_pose(S, dq.from_matrix(se3.interpolate(T0, T1, ts)), atol=1e-12)
    # constant screw: equal steps between consecutive samples, same axis, linear angle and slide
    steps = dq.multiply(dq.conjugate_quaternion(S[:-1]), S[1:])
    same_pose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-12)
    l, m, theta, d = dq.to_screw(dq.multiply(dq.conjugate_quaternion(A), S[1:]))
    np.testing.assert_allclose(l, np.broadcast_to(l[-1], l.shape), atol=1e-10)
    np.testing.assert_allclose(m, np.broadcast_to(m[-1], m.shape), atol=1e-9)
    np.testing.assert_allclose(theta / ts[1:], np.broadcast_to(theta[-1], theta.shape), atol=1e-12)
    np.testing.assert_allclose(d / ts[1:], np.broadcast_to(d[-1], d.shape), atol=1e-12)


def test_sclerp_matches_pytransform3d(rng):
    A, B = rand_dq(rng, (2, 8), 2.0)
    for a, b in zip(A, B):
        for t in (0.25, 0.5, 0.9):
            same_pose(dq.sclerp(a, b, t), pt.dual_quaternion_sclerp(a, b, t), atol=1e-12)


def test_sclerp_takes_short_way():
    A = dq.identity()
    B = -dq.from_screw([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 0.4, 0.0)   # same pose, other sign
    l, m, theta, d = dq.to_screw(dq.sclerp(A, B, 0.5))
    assert theta == pytest.approx(0.2)


# -- dual Rodrigues parameters -------------------------------------------------------------------
def test_dual_rodrigues_round_trip_and_closed_form(rng):
    Q = rand_dq(rng, (50,), 2.0)
    r, r0 = dq.dual_rodrigues(Q)
    assert r.shape == r0.shape == (50, 3)
    same_pose(dq.from_dual_rodrigues(r, r0), Q, atol=1e-11)
    assert np.all(dq.from_dual_rodrigues(r, r0)[:, 0] > 0)
    # Yu eq. (7): r_hat = s_hat tan(theta_hat / 2) = tan(theta/2) l + eps (tan(theta/2) m + d/2 sec^2 l)
    l, m, theta, d = dq.to_screw(Q)
    tn = np.tan(theta / 2)[:, None]
    np.testing.assert_allclose(r, tn * l, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(r0, tn * m + (d / 2 / np.cos(theta / 2) ** 2)[:, None] * l,
                               rtol=1e-10, atol=1e-12)
    # unchanged by the sign and by any dual-number scale of dq
    for other in (-Q, dq.multiply(Q, 0 * Q + [2.0, 0, 0, 0, 0.3, 0, 0, 0])):
        r2, r02 = dq.dual_rodrigues(other)
        np.testing.assert_allclose(r2, r, rtol=1e-12)
        np.testing.assert_allclose(r02, r0, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gap", [1e-3, 1e-7])
def test_dual_rodrigues_near_pi(gap):
    # r0 ~ (d/2) sec^2(theta/2) l: rounding its components moves its part across l by
    # eps |r0|, which comes back as eps (d/2) sec(theta/2) in dq -- the problem's own condition.
    d = 0.5
    Q = dq.from_screw([0.0, 0.6, 0.8], [0.3, 0.0, 0.0], np.pi - gap, d)
    r, r0 = dq.dual_rodrigues(Q)
    assert np.linalg.norm(r) > 1 / gap
    same_pose(dq.from_dual_rodrigues(r, r0), Q, atol=1e-15 + 4e-16 * d / np.cos((np.pi - gap) / 2))

def test_dual_rodrigues_at_pi_raises():
    with pytest.raises(ValueError, match="rotation angle pi"):
        dq.dual_rodrigues([0.0, 0.0, 0.6, 0.8, -0.25, 0.3, 0.0, 0.0])


# -- Yu, Ge, Langer, Arbab (2023), Tables 1-4 ----------------------------------------------------
# Paper layout: scalar-last (Q1, Q2, Q3, Q4 | Q1^0 .. Q4^0), real parts printed x10.
TABLE1 = np.array([  # a, b, c (mm), alpha, beta, gamma (deg)
    [2.60, -5.20, 3.60, 0.80, -0.60, -1.20], [0.50, -0.30, 10.10, 3.60, -0.08, -0.20],
    [-0.90, 0.40, 3.00, 0.90, -0.30, 0.40], [-3.40, 3.60, 1.90, 0.50, -0.30, 1.60],
    [-5.30, 5.70, 0.40, 0.50, 0.40, 2.30], [2.90, -6.90, 3.60, 0.70, -0.30, -1.80],
    [2.60, -7.50, 1.00, -0.40, -0.40, -1.50]])
TABLE2 = np.array([
    [0.0693, -0.0531, -0.1051, 9.9991, 1.3368, -2.5736, 1.8109, -0.0039],
    [0.3141, -0.0075, -0.0177, 9.9950, 0.2539, 0.0091, 5.0520, 0.0010],
    [0.0786, -0.0259, 0.0347, 9.9996, -0.4454, 0.2133, 1.4995, -0.0011],
    [0.0440, -0.0256, 0.1395, 9.9989, -1.6723, 1.8277, 0.9463, -0.0012],
    [0.0429, 0.0358, 0.2008, 9.9978, -2.5929, 2.9035, 0.1782, -0.0028],
    [0.0607, -0.0271, -0.1572, 9.9985, 1.5089, -3.4158, 1.8167, 0.0101],
    [-0.0354, -0.0344, -0.1308, 9.9990, 1.3506, -3.7344, 0.4822, -0.0018]])
V_PRINTED = np.array([0.0820, -0.0197, -0.0051, 9.9996, -0.0053, -0.0974, 0.2406, 0.0000])
TABLE3 = np.array([
    [-0.0126, -0.0326, -0.1003, 9.9994, 1.3395, -2.4901, 1.5526, 0.0091],
    [0.2321, 0.0122, -0.0120, 9.9973, 0.2496, 0.0724, 4.8150, -0.0001],
    [-0.0035, -0.0065, 0.0397, 9.9999, -0.4426, 0.3005, 1.2606, -0.0050],
    [-0.0383, -0.0070, 0.1445, 9.9989, -1.6686, 1.9192, 0.7179, -0.0154],
    [-0.0395, 0.0538, 0.2063, 9.9976, -2.5892, 3.0017, -0.0432, -0.0255],
    [-0.0211, -0.0062, -0.1522, 9.9988, 1.5110, -3.3326, 1.5517, 0.0247],
    [-0.1172, -0.0137, -0.1260, 9.9985, 1.3552, -3.6425, 0.2134, 0.0136]])
TABLE4 = np.array([
    [-0.0126, -0.0326, -0.1003, 1.3396, -2.4902, 1.5527], [0.2322, 0.0122, -0.0120, 0.2497, 0.0724, 4.8163],
    [-0.0035, -0.0065, 0.0397, -0.4426, 0.3005, 1.2606], [-0.0383, -0.0070, 0.1445, -1.6688, 1.9194, 0.7182],
    [-0.0395, 0.0538, 0.2064, -2.5899, 3.0025, -0.0426], [-0.0211, -0.0062, -0.1522, 1.5112, -3.3330, 1.5523],
    [-0.1172, -0.0137, -0.1260, 1.3555, -3.6430, 0.2136]])
ROUND = 5e-5 + 1e-12     # half a unit in the last printed digit


def from_paper(tab):
    real, du = tab[..., :4] / 10, tab[..., 4:]
    return np.concatenate([real[..., [3, 0, 1, 2]], du[..., [3, 0, 1, 2]]], -1)


def to_paper(q):
    return np.concatenate([10 * q[..., [1, 2, 3, 0]], q[..., [5, 6, 7, 4]]], -1)


def test_yu_table2_from_table1():
    # The paper does not state its Euler convention; R = Rz(gamma) Rx(alpha) Ry(beta) (scipy 'yxz'
    # extrinsic on (beta, alpha, gamma)) with qd = 1/2 t qr reproduces every entry to rounding.
    R = Rotation.from_euler("yxz", TABLE1[:, [4, 3, 5]], degrees=True).as_matrix()
    Q = dq.from_rt(R, TABLE1[:, :3])
    assert np.abs(to_paper(Q) - TABLE2).max() <= ROUND


def test_yu_mean_eq8_and_the_printed_mean():
    Q = from_paper(TABLE2)
    V = dq.normalize(Q.sum(axis=0))                      # Yu eq. (8)
    got = to_paper(V)
    assert np.abs(got[:4] - V_PRINTED[:4]).max() <= ROUND
    # Erratum: the printed dual part of V is 1/7 = 1/n of eq. (8)'s; eq. (8) puts the mean's
    # translation at the data's mean translation (rotations are < 4 deg), the printed one does not.
    np.testing.assert_allclose(got[4:7] / 7, V_PRINTED[4:7], atol=ROUND)
    np.testing.assert_allclose(dq.to_rt(V)[1], TABLE1[:, :3].mean(0), atol=0.1)
    assert np.abs(dq.to_rt(from_paper(V_PRINTED), tol=1e-4)[1] - TABLE1[:, :3].mean(0)).max() > 2.5


def test_yu_table3_is_q_times_conjugate_v():
    # Erratum: Eq. (11) says W = V* Q, but Table 3 holds Q V* (both with the printed V).
    Q, V = from_paper(TABLE2), from_paper(V_PRINTED)
    Vc = dq.conjugate_quaternion(V)
    assert np.abs(to_paper(dq.multiply(Q, Vc)) - TABLE3).max() <= 3 * ROUND
    assert np.abs(to_paper(dq.multiply(Vc, Q)) - TABLE3).max() > 0.05


def test_yu_table4_from_table3():
    r, r0 = dq.dual_rodrigues(from_paper(TABLE3))        # Yu eq. (14)
    assert np.abs(np.c_[10 * r, r0] - TABLE4).max() <= 3 * ROUND


# -- bad input -----------------------------------------------------------------------------------
def test_bad_input(rng):
    Q = rand_dq(rng, (3,))
    with pytest.raises(ValueError, match=r"dq must have shape \(\.\.\., 8\), got shape \(3, 7\)"):
        dq.to_matrix(Q[:, :7])
    with pytest.raises(ValueError, match="NaN"):
        dq.multiply(np.full(8, np.nan), Q)
    with pytest.raises(ValueError, match=r"real part .* unit norm"):
        dq.log(2 * Q)
    bad = Q.copy()
    bad[:, 4:] += 0.1 * bad[:, :4]                       # breaks qr . qd = 0 only
    with pytest.raises(ValueError, match=r"not a unit dual quaternion: qr \. qd .*shape \(3, 8\)"):
        dq.act(bad, np.zeros(3))
    for f in (dq.to_rt, dq.to_screw, dq.log):
        with pytest.raises(ValueError, match="Study"):
            f(bad)
    with pytest.raises(ValueError, match="Study"):
        dq.sclerp(Q, bad, 0.5)
    with pytest.raises(ValueError, match="not a rotation"):
        dq.from_rt(2 * np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="bottom row"):
        dq.from_matrix(np.ones((4, 4)) * 0 + np.diag([1, 1, 1, 2.0]))
    with pytest.raises(ValueError, match="l must have unit norm"):
        dq.from_screw([1.0, 1.0, 0.0], [0.0, 0.0, 0.0], 1.0, 0.0)
    with pytest.raises(ValueError, match="Plücker"):
        dq.from_screw([1.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, 0.0)
    with pytest.raises(ValueError, match="zero real part"):
        dq.normalize(np.r_[np.zeros(4), 1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="t contains NaN"):
        dq.sclerp(Q, Q, np.nan)
    with pytest.raises(ValueError, match=r"p must have shape \(\.\.\., 3\)"):
        dq.act(Q, np.zeros(2))


@given(st.floats(0, np.pi - 1e-6), st.floats(-5, 5), st.floats(-3, 3))
def test_exp_log_property(angle, slide, offset):
    l = np.array([0.48, -0.6, 0.64])
    p = np.array([offset, 1.0, 0.5])
    Q = dq.from_screw(l, np.cross(p, l), angle, slide)
    v = dq.log(Q)
    same_pose(dq.exp(v), Q, atol=1e-13)
    np.testing.assert_allclose(2 * np.linalg.norm(v[1:4]), angle, atol=1e-12)
