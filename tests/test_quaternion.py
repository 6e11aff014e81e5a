"""lielib.quaternion: Hamilton algebra, conversions, exp/log, against scipy and mpmath."""

import mpmath
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from lielib import quaternion as Q

TOL = 1e-12
ONE, I, J, K = np.eye(4)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, (4,), elements=finite)


def unit_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_about(axis, angle):
    """Reference quaternion of a rotation by ``angle`` about a unit ``axis``, built directly."""
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(axis)])


# ---- the algebra -------------------------------------------------------------------------

@pytest.mark.parametrize("a, b, c", [(I, J, K), (J, K, I), (K, I, J)])
def test_hamilton_table_cyclic(a, b, c):
    np.testing.assert_array_equal(Q.multiply(a, b), c)
    np.testing.assert_array_equal(Q.multiply(b, a), -c)


@pytest.mark.parametrize("a", [I, J, K])
def test_hamilton_squares_and_unit(a):
    np.testing.assert_array_equal(Q.multiply(a, a), -ONE)
    np.testing.assert_array_equal(Q.multiply(ONE, a), a)
    np.testing.assert_array_equal(Q.multiply(a, ONE), a)


def test_ijk_is_minus_one():
    np.testing.assert_array_equal(Q.multiply(Q.multiply(I, J), K), -ONE)


@given(quats, quats, quats)
def test_associative(p, q, r):
    lhs = Q.multiply(Q.multiply(p, q), r)
    rhs = Q.multiply(p, Q.multiply(q, r))
    scale = 1 + np.linalg.norm(p) * np.linalg.norm(q) * np.linalg.norm(r)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-14 * scale)


@given(quats, quats)
def test_norm_multiplicative_and_conjugate_reverses(p, q):
    np.testing.assert_allclose(Q.norm(Q.multiply(p, q)), Q.norm(p) * Q.norm(q),
                               rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(Q.conjugate(Q.multiply(p, q)),
                               Q.multiply(Q.conjugate(q), Q.conjugate(p)), rtol=0, atol=1e-12)


def test_multiply_matches_scipy_composition(rng):
    p, q = unit_quats(rng, 200), unit_quats(rng, 200)
    ref = (Rotation.from_quat(p, scalar_first=True) * Rotation.from_quat(q, scalar_first=True))
    np.testing.assert_allclose(Q.to_matrix(Q.multiply(p, q)), ref.as_matrix(), atol=TOL)


def test_multiply_broadcasts(rng):
    p = unit_quats(rng, 5)[:, None, :]
    q = unit_quats(rng, 7)[None, :, :]
    out = Q.multiply(p, q)
    assert out.shape == (5, 7, 4)
    np.testing.assert_allclose(out[2, 3], Q.multiply(p[2, 0], q[0, 3]), atol=0)


def test_inverse_of_nonunit(rng):
    q = rng.normal(size=(50, 4)) * rng.uniform(0.01, 100, size=(50, 1))
    np.testing.assert_allclose(Q.multiply(q, Q.inverse(q)), np.tile(ONE, (50, 1)), atol=TOL)
    np.testing.assert_allclose(Q.multiply(Q.inverse(q), q), np.tile(ONE, (50, 1)), atol=TOL)


def test_left_right_matrices(rng):
    p, q = rng.normal(size=(30, 4)), rng.normal(size=(30, 4))
    pq = Q.multiply(p, q)
    np.testing.assert_allclose((Q.left_matrix(p) @ q[..., None])[..., 0], pq, atol=TOL)
    np.testing.assert_allclose((Q.right_matrix(q) @ p[..., None])[..., 0], pq, atol=TOL)
    # [q]_L and [q]_R commute (left and right multiplication commute by associativity)
    L, Rm = Q.left_matrix(p), Q.right_matrix(q)
    np.testing.assert_allclose(L @ Rm, Rm @ L, atol=TOL)


def test_left_matrix_printed_form():
    # Gallo 2022, Eq. 246, row by row
    w, x, y, z = 1.0, 2.0, 3.0, 4.0
    np.testing.assert_array_equal(Q.left_matrix([w, x, y, z]), [
        [w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])
    np.testing.assert_array_equal(Q.right_matrix([w, x, y, z]), [
        [w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


# ---- matrices and rotation ---------------------------------------------------------------

def test_to_matrix_matches_scipy(rng):
    q = unit_quats(rng, 500)
    np.testing.assert_allclose(Q.to_matrix(q),
                               Rotation.from_quat(q, scalar_first=True).as_matrix(), atol=TOL)


def test_rotate_equals_matrix_and_double_product(rng):
    q, v = unit_quats(rng, 200), rng.normal(size=(200, 3))
    Rv = (Q.to_matrix(q) @ v[..., None])[..., 0]
    np.testing.assert_allclose(Q.rotate(q, v), Rv, atol=TOL)
    pure = np.concatenate([np.zeros((200, 1)), v], axis=-1)
    qvq = Q.multiply(Q.multiply(q, pure), Q.conjugate(q))
    np.testing.assert_allclose(qvq[..., 0], 0.0, atol=TOL)
    np.testing.assert_allclose(qvq[..., 1:], Rv, atol=TOL)


def test_rotate_about_z_by_quarter_turn():
    q = quat_about([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(Q.rotate(q, [1.0, 0, 0]), [0, 1, 0], atol=1e-15)


def test_composition_order(rng):
    p, q, v = unit_quats(rng, 1)[0], unit_quats(rng, 1)[0], rng.normal(size=3)
    np.testing.assert_allclose(Q.rotate(Q.multiply(p, q), v), Q.rotate(p, Q.rotate(q, v)),
                               atol=TOL)


def test_matrix_round_trip_random(rng):
    q = unit_quats(rng, 1000)
    back = Q.from_matrix(Q.to_matrix(q))
    np.testing.assert_allclose(back, Q.canonical(q), atol=TOL)
    assert np.all(back[:, 0] >= 0)


SPECIAL = [0.0, 1e-9, 1e-5, np.pi / 2, np.pi - 1e-5, np.pi - 1e-9, np.pi]


@pytest.mark.parametrize("angle", SPECIAL)
def test_matrix_round_trip_near_0_and_pi(rng, angle):
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    axes = np.concatenate([axes, np.eye(3), -np.eye(3)])
    q = np.array([quat_about(a, angle) for a in axes])
    R = Q.to_matrix(q)
    back = Q.from_matrix(R)
    np.testing.assert_allclose(Q.to_matrix(back), R, atol=TOL)
    np.testing.assert_allclose(back, Q.canonical(q), atol=TOL)
    ref = Rotation.from_matrix(R).as_quat(canonical=True, scalar_first=True)
    np.testing.assert_allclose(back, ref, atol=TOL)


def test_from_matrix_exact_half_turns():
    # w = 0 exactly: the sign rule is the first nonzero component > 0
    for R, q in [(np.diag([1.0, -1, -1]), I), (np.diag([-1.0, 1, -1]), J),
                 (np.diag([-1.0, -1, 1]), K)]:
        np.testing.assert_array_equal(Q.from_matrix(R), q)


def test_from_matrix_batched_shape(rng):
    R = Q.to_matrix(unit_quats(rng, 24).reshape(2, 3, 4, 4))
    assert Q.from_matrix(R).shape == (2, 3, 4, 4)


def test_scalar_first_last_against_scipy(rng):
    q = unit_quats(rng, 100)
    rot = Rotation.from_quat(q, scalar_first=True)
    np.testing.assert_allclose(Q.to_scalar_last(q), rot.as_quat(), atol=0)
    np.testing.assert_allclose(Q.from_scalar_last(rot.as_quat()), q, atol=0)
    np.testing.assert_allclose(Rotation.from_quat(Q.to_scalar_last(q)).as_matrix(),
                               Q.to_matrix(q), atol=TOL)
    np.testing.assert_array_equal(Q.from_scalar_last(Q.to_scalar_last(q)), q)


# ---- exp and log -------------------------------------------------------------------------

def mp_exp(v):
    """mpmath reference of exp of the pure quaternion (0, v), 50 digits."""
    with mpmath.workdps(50):
        vm = [mpmath.mpf(float(c)) for c in v]
        t = mpmath.sqrt(sum(c * c for c in vm))
        s = mpmath.sin(t) / t if t != 0 else mpmath.mpf(1)
        return np.array([float(mpmath.cos(t))] + [float(s * c) for c in vm])


def mp_log(q):
    with mpmath.workdps(50):
        qm = [mpmath.mpf(float(c)) for c in q]
        n = mpmath.sqrt(sum(c * c for c in qm))
        qm = [c / n for c in qm]
        s = mpmath.sqrt(sum(c * c for c in qm[1:]))
        r = mpmath.atan2(s, qm[0]) / s if s != 0 else 1 / qm[0]
        return np.array([float(r * c) for c in qm[1:]])


NORMS = [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 0.999e-3, 1.001e-3, 0.1, 1.0, np.pi / 2,
         np.pi - 1e-6, np.pi - 1e-9, np.pi]


@pytest.mark.parametrize("t", NORMS)
def test_exp_against_mpmath(rng, t):
    d = rng.normal(size=(20, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # Purely relative, component by component (every component of a random direction is
    # nonzero): near 0 the vector part is of size t, and an absolute 1e-15 there would pass a
    # coefficient wrong at 1e-12 relative (a t^4/24 for t^4/120 in sin(t)/t).
    # Both parts also carry the rounding of |v| itself, dt <= 4 eps t: an absolute error
    # |sin t| dt in cos t (which vanishes at pi/2), a relative one |cot t| dt in sin t (which
    # vanishes at pi); near 0 that adds only 4 eps.
    dt = 4 * np.finfo(float).eps * t
    cond = dt * abs(np.cos(t) / np.sin(t)) if t > 0 else 0.0
    for v in t * d:
        q, ref = Q.exp(v), mp_exp(v)
        np.testing.assert_allclose(q[1:], ref[1:], rtol=5e-15 + cond, atol=0)
        np.testing.assert_allclose(q[0], ref[0], rtol=5e-15, atol=dt)


@pytest.mark.parametrize("t", NORMS[1:-1])
def test_log_against_mpmath_and_round_trip(rng, t):
    d = rng.normal(size=(20, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    for v in t * d:
        q = mp_exp(v)
        np.testing.assert_allclose(Q.log(q), mp_log(q), rtol=5e-15, atol=0)
        # away from |v| = pi the log is well conditioned and recovers v itself
        np.testing.assert_allclose(Q.log(Q.exp(v)), v, rtol=0, atol=1e-12 if t < 3 else 1e-6)
        np.testing.assert_allclose(Q.exp(Q.log(q)), q, rtol=0, atol=1e-15)


def test_log_identity_and_minus_one():
    np.testing.assert_array_equal(Q.log(ONE), [0.0, 0.0, 0.0])
    v = Q.log(-ONE)
    assert np.linalg.norm(v) == pytest.approx(np.pi)
    np.testing.assert_allclose(Q.exp(v), -ONE, atol=1e-15)


def test_exp_rotation_angle_is_twice_norm(rng):
    r = rng.normal(size=(100, 3))  # rotation vectors, angles up to ~4 rad
    q = Q.exp(r / 2)
    np.testing.assert_allclose(Q.to_matrix(q), Rotation.from_rotvec(r).as_matrix(), atol=TOL)
    np.testing.assert_allclose(2 * Q.log(Q.canonical(q)),
                               Rotation.from_rotvec(r).as_rotvec(), atol=1e-11)


def test_log_of_negative_w_is_principal(rng):
    q = unit_quats(rng, 200)
    q[:, 0] = -np.abs(q[:, 0])
    v = Q.log(q)
    assert np.all(np.linalg.norm(v, axis=-1) >= np.pi / 2 - 1e-15)
    np.testing.assert_allclose(Q.exp(v), q, atol=TOL)


def test_from_axis_angle(rng):
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(-4, 4, size=50)
    np.testing.assert_allclose(
        Q.to_matrix(Q.from_axis_angle(axis, angle)),
        Rotation.from_rotvec(axis * angle[:, None]).as_matrix(), atol=TOL)


def test_to_matrix_output_orthonormal_for_slightly_nonunit():
    q = np.array([1.0, 2.0, 3.0, 4.0])
    q = q / np.linalg.norm(q) * (1 + 5e-7)
    R = Q.to_matrix(q)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)


# ---- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("call, name", [
    (lambda: Q.multiply(np.ones(3), np.ones(4)), "p"),
    (lambda: Q.multiply(np.ones(4), np.ones((2, 3))), "q"),
    (lambda: Q.to_matrix(np.ones(4)), "q"),
    (lambda: Q.rotate(ONE, np.ones(4)), "v"),
    (lambda: Q.rotate(2 * ONE, np.ones(3)), "q"),
    (lambda: Q.log([1.0, 0, 0, 0.1]), "q"),
    (lambda: Q.exp(np.ones((3, 2))), "v"),
    (lambda: Q.from_matrix(np.eye(3) * 2), "R"),
    (lambda: Q.from_matrix(np.diag([1.0, 1, -1])), "R"),
    (lambda: Q.from_matrix(np.eye(4)), "R"),
    (lambda: Q.inverse(np.zeros(4)), "q"),
    (lambda: Q.normalize(np.zeros((2, 4))), "q"),
    (lambda: Q.conjugate([np.nan, 0, 0, 0]), "q"),
    (lambda: Q.from_axis_angle([1.0, 1, 0], 0.3), "axis"),
    (lambda: Q.from_scalar_last(np.ones(5)), "q"),
])
def test_bad_input_raises_naming_argument(call, name):
    with pytest.raises(ValueError, match=rf"^{name}\b.*shape"):
        call()
