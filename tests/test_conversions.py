"""Round trips between every pair of rotation representations, and poses <-> dual quaternions.

Each representation has a map from and to the rotation matrix, an equality that knows its
ambiguities (q ~ -q, r ~ -r at angle pi, any axis at angle 0) and a domain where it is defined
and well conditioned. For every ordered pair (A, B): a = A(R), b = B(a), a' = A(b), and both
B(a) must give R back and a' must equal a. Direct lielib conversions are used where they
exist (quaternion <-> rotation vector by exp/log, axis-angle -> quaternion, dual quaternion ->
quaternion by its real part); the other pairs go through the matrix.
"""

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import RigidTransform, Rotation

from lielib import dualquat, euler, so3
from lielib import quaternion as Q

TOL = 1e-12


# ---- sample rotations: random, and near the singular angles 0 and pi --------------------

def _sample_rotations():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(200, 4))
    R = [Q.to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))]
    axes = rng.normal(size=(12, 3))
    axes = np.concatenate([axes / np.linalg.norm(axes, axis=-1, keepdims=True), np.eye(3)])
    for angle in [0.0, 1e-9, 1e-5, np.pi / 2, np.pi - 1e-6, np.pi - 1e-9, np.pi]:
        R.append(so3.exp(angle * axes))
    return np.concatenate(R)


ROTATIONS = _sample_rotations()
ANGLES = np.linalg.norm(so3.log(ROTATIONS), axis=-1)


def _quat_equal(a, b):
    # q and -q are the same rotation
    d = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    return d <= TOL


def _rotvec_equal(a, b):
    d = np.abs(a - b).max(axis=-1)
    at_pi = np.linalg.norm(a, axis=-1) > np.pi - 1e-6  # Exp(r) == Exp(-r) at |r| = pi
    d = np.where(at_pi, np.minimum(d, np.abs(a + b).max(axis=-1)), d)
    return d <= 1e-10


def _wrapped(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _euler(seq):
    def domain(R):
        # away from gimbal lock the angles are unique and well conditioned
        return ~euler.from_matrix(R, seq, return_gimbal=True, gimbal_tol=1e-3)[1]
    return dict(
        from_R=lambda R: euler.from_matrix(R, seq),
        to_R=lambda a: euler.to_matrix(a, seq),
        equal=lambda a, b: np.abs(_wrapped(a - b)).max(axis=-1) <= 1e-10,
        domain=domain,
    )


def _axis_angle(axis, angle):
    """Axis and angle stacked as one (..., 4) array, so every representation is one array."""
    return np.concatenate([axis, angle[..., None]], axis=-1)


def _pose(R):
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., 3, 3] = 1.0
    return T


REPS = {
    "matrix": dict(
        from_R=lambda R: R, to_R=lambda R: R,
        equal=lambda a, b: np.abs(a - b).max(axis=(-2, -1)) <= TOL,
    ),
    "quaternion": dict(from_R=Q.from_matrix, to_R=Q.to_matrix, equal=_quat_equal),
    "rotvec": dict(from_R=so3.log, to_R=so3.exp, equal=_rotvec_equal),
    "axis_angle": dict(
        from_R=lambda R: _axis_angle(*so3.to_axis_angle(R)),
        to_R=lambda aa: so3.from_axis_angle(aa[..., :3], aa[..., 3]),
        # compare axis * angle: the axis is arbitrary at angle 0 and signed at pi
        equal=lambda a, b: _rotvec_equal(a[..., :3] * a[..., 3:], b[..., :3] * b[..., 3:]),
    ),
    "cayley": dict(
        from_R=so3.to_cayley, to_R=so3.from_cayley,
        equal=lambda a, b: np.abs(a - b).max(axis=-1) <= 1e-12 * (1 + np.abs(a).max(axis=-1)),
        # |c| = tan(theta/2) is infinite at pi
        domain=lambda R: np.linalg.norm(so3.log(R), axis=-1) < np.pi - 1e-3,
    ),
    "euler_xyz": _euler("xyz"),
    "euler_ZYX": _euler("ZYX"),
    "euler_zxz": _euler("zxz"),
    "euler_YXY": _euler("YXY"),
    "dualquat": dict(
        from_R=lambda R: dualquat.from_matrix(_pose(R)),
        to_R=lambda dq: dualquat.to_matrix(dq)[..., :3, :3],
        equal=_quat_equal,  # dq ~ -dq, both parts flip together
    ),
}

DIRECT = {
    ("quaternion", "rotvec"): lambda q: 2.0 * Q.log(Q.canonical(q)),
    ("rotvec", "quaternion"): lambda r: Q.exp(0.5 * r),
    ("axis_angle", "quaternion"): lambda aa: Q.from_axis_angle(aa[..., :3], aa[..., 3]),
    ("dualquat", "quaternion"): lambda dq: dq[..., :4],
}


def convert(a, src, dst):
    if (src, dst) in DIRECT:
        return DIRECT[(src, dst)](a)
    return REPS[dst]["from_R"](REPS[src]["to_R"](a))


def domain(name, R):
    return REPS[name].get("domain", lambda R: np.ones(R.shape[:-2], bool))(R)


PAIRS = [p for p in itertools.permutations(REPS, 2)]


@pytest.mark.parametrize("src, dst", PAIRS, ids=[f"{a}->{b}" for a, b in PAIRS])
def test_round_trip(src, dst):
    R = ROTATIONS[domain(src, ROTATIONS) & domain(dst, ROTATIONS)]
    assert len(R) > 100
    a = REPS[src]["from_R"](R)
    b = convert(a, src, dst)
    np.testing.assert_allclose(REPS[dst]["to_R"](b), R, atol=TOL, err_msg=f"{src}->{dst}")
    back = convert(b, dst, src)
    ok = REPS[src]["equal"](a, back)
    assert ok.all(), (f"{src}->{dst}->{src} differs at rotation angles "
                      f"{np.unique(np.round(np.linalg.norm(so3.log(R[~ok]), axis=-1), 12))}")


@pytest.mark.parametrize("name", REPS)
def test_representation_reproduces_matrix(name):
    R = ROTATIONS[domain(name, ROTATIONS)]
    np.testing.assert_allclose(REPS[name]["to_R"](REPS[name]["from_R"](R)), R, atol=TOL)


def test_rotation_vector_against_scipy():
    np.testing.assert_allclose(so3.exp(so3.log(ROTATIONS)),
                               Rotation.from_rotvec(so3.log(ROTATIONS)).as_matrix(), atol=TOL)
    r_q = 2.0 * Q.log(Q.from_matrix(ROTATIONS))
    assert _rotvec_equal(r_q, Rotation.from_matrix(ROTATIONS).as_rotvec()).all()


# ---- poses and dual quaternions -----------------------------------------------------------

def _sample_poses():
    rng = np.random.default_rng(11)
    T = _pose(ROTATIONS)
    T[..., :3, 3] = rng.normal(scale=5.0, size=ROTATIONS.shape[:-2] + (3,))
    return T


POSES = _sample_poses()


def test_pose_dualquat_round_trips():
    dq = dualquat.from_matrix(POSES)
    np.testing.assert_allclose(dualquat.to_matrix(dq), POSES, atol=1e-11)
    again = dualquat.from_matrix(dualquat.to_matrix(dq))
    assert (_quat_equal(dq[..., :4], again[..., :4])).all()
    sign = np.where(np.sum(dq[..., :4] * again[..., :4], axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(sign * again, dq, atol=1e-11)


def test_dualquat_parts_match_quaternion_and_translation():
    dq = dualquat.from_matrix(POSES)
    qr, qd = dq[..., :4], dq[..., 4:]
    assert _quat_equal(qr, Q.from_matrix(POSES[..., :3, :3])).all()
    # t = 2 qd qr* (its scalar part is 0 for a unit dual quaternion)
    t = 2.0 * Q.multiply(qd, Q.conjugate(qr))
    np.testing.assert_allclose(t[..., 0], 0.0, atol=1e-11)
    np.testing.assert_allclose(t[..., 1:], POSES[..., :3, 3], atol=1e-11)


def test_dualquat_against_scipy():
    dq = dualquat.from_matrix(POSES)
    ref = RigidTransform.from_matrix(POSES).as_dual_quat(scalar_first=True)
    sign = np.where(np.sum(dq[..., :4] * ref[..., :4], axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(sign * ref, dq, atol=1e-11)


def test_dualquat_product_is_pose_composition():
    A, B = POSES[:150], POSES[-150:]
    prod = dualquat.multiply(dualquat.from_matrix(A), dualquat.from_matrix(B))
    np.testing.assert_allclose(dualquat.to_matrix(prod), A @ B, atol=1e-10)
