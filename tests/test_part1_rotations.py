"""Part I additions to the core modules: Euler-rate Jacobian, Cayley composition,
quaternion kinematics and SLERP."""

import itertools

import numpy as np
import pytest
from pytransform3d import rotations as pr
from scipy.spatial.transform import Rotation, Slerp

from lielib import euler as E
from lielib import quaternion as Q
from lielib import so3
from tests.numeric import central_difference

RNG = np.random.default_rng(1317)
EXTRINSIC = ["".join(s) for s in itertools.product("xyz", repeat=3) if s[0] != s[1] != s[2]]
SEQS = EXTRINSIC + [s.upper() for s in EXTRINSIC]


def proper(seq):
    return seq[0].lower() == seq[2].lower()


@pytest.mark.parametrize("seq", SEQS)
def test_rate_jacobian_is_derivative_of_right_minus(seq):
    a = RNG.uniform(-1.2, 1.2, size=3)
    R = E.to_matrix(a, seq)
    num = central_difference(lambda x: so3.log(R.T @ E.to_matrix(x, seq)), a)
    J = E.rate_jacobian(a, seq)
    # Central differences with h = 1e-6: truncation ~h^2, rounding ~eps/h ~ 1e-10.
    np.testing.assert_allclose(J, num, atol=1e-8)
    np.testing.assert_allclose(E.rate_jacobian(a, seq, "space"), R @ J, atol=1e-14)
    det = np.linalg.det(J)
    expect = abs(np.sin(a[1])) if proper(seq) else abs(np.cos(a[1]))
    np.testing.assert_allclose(abs(det), expect, atol=1e-14)
    # A plausible wrong answer: the columns in the factors' order for extrinsic sequences.
    if seq.islower():
        assert np.abs(J[:, ::-1] - num).max() > 1e-3


def test_rate_jacobian_batched_and_rank_drop_at_gimbal_lock():
    a = RNG.uniform(-1, 1, size=(4, 2, 3))
    J = E.rate_jacobian(a, "ZYX")
    assert J.shape == (4, 2, 3, 3)
    np.testing.assert_allclose(J[1, 0], E.rate_jacobian(a[1, 0], "ZYX"), atol=0.0)
    s = np.linalg.svd(E.rate_jacobian([0.3, np.pi / 2, -0.7], "ZYX"), compute_uv=False)
    assert s[-1] < 1e-15 and s[1] > 0.5      # rank 2: cos(pi/2) = 6e-17
    s = np.linalg.svd(E.rate_jacobian([0.3, 0.0, -0.7], "ZYZ"), compute_uv=False)
    assert s[-1] < 1e-15


def test_rate_jacobian_bad_input():
    with pytest.raises(ValueError, match="frame must be"):
        E.rate_jacobian([0, 0, 0], "ZYX", frame="world")
    with pytest.raises(ValueError, match="seq must"):
        E.rate_jacobian([0, 0, 0], "ZYQ")
    with pytest.raises(ValueError, match="consecutive"):
        E.rate_jacobian([0, 0, 0], "ZZX")
    with pytest.raises(ValueError, match="NaN"):
        E.rate_jacobian([0, np.nan, 0], "ZYX")
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        E.rate_jacobian([0, 0], "ZYX")


def test_compose_cayley():
    c1, c2 = RNG.normal(size=(2, 50, 3))
    keep = np.abs(1 - np.sum(c1 * c2, axis=-1)) > 0.1
    c1, c2 = c1[keep], c2[keep]
    c = so3.compose_cayley(c1, c2)
    R = so3.from_cayley(c1) @ so3.from_cayley(c2)
    np.testing.assert_allclose(so3.from_cayley(c), R, atol=1e-12)
    # The other order (c1 - ... or c2 x c1) is the product in the other order: wrong here.
    wrong = (c1 + c2 - np.cross(c1, c2)) / (1 - np.sum(c1 * c2, axis=-1))[:, None]
    assert np.abs(so3.from_cayley(wrong) - R).max() > 1e-3
    with pytest.raises(ValueError, match="half turn"):
        so3.compose_cayley([1.0, 0, 0], [1.0, 0, 0])
    with pytest.raises(ValueError, match="c2"):
        so3.compose_cayley([1.0, 0, 0], [1.0, 0])


def test_quaternion_derivative_and_angular_velocity():
    q = Q.normalize(RNG.normal(size=(10, 4)))
    w = RNG.normal(size=(10, 3))
    h = 1e-6
    for frame, step in (("body", lambda s: Q.multiply(q, Q.exp(0.5 * s * w))),
                        ("space", lambda s: Q.multiply(Q.exp(0.5 * s * w), q))):
        num = (step(h) - step(-h)) / (2 * h)
        np.testing.assert_allclose(Q.derivative(q, w, frame), num, atol=1e-9)
        np.testing.assert_allclose(Q.angular_velocity(q, Q.derivative(q, w, frame), frame), w,
                                   atol=1e-14 * (1 + np.abs(w).max()))
    # body and space rates differ unless omega is along the rotation axis: the side matters.
    assert np.abs(Q.derivative(q, w, "body") - Q.derivative(q, w, "space")).max() > 1e-3
    with pytest.raises(ValueError, match="tangent"):
        Q.angular_velocity(q[0], q[0])
    with pytest.raises(ValueError, match="unit"):
        Q.derivative(2 * q[0], w[0])
    with pytest.raises(ValueError, match="frame"):
        Q.derivative(q[0], w[0], "world")


def test_slerp_against_scipy_and_pytransform3d():
    q0, q1 = Q.normalize(RNG.normal(size=(2, 20, 4)))
    t = np.linspace(0, 1, 7)
    for i in range(20):
        ours = Q.slerp(q0[i], q1[i], t[:, None][:, 0])
        key = Rotation.from_quat(np.stack([q0[i], q1[i]]), scalar_first=True)
        ref = Slerp([0, 1], key)(t).as_quat(scalar_first=True)
        # Same rotation: compare up to the sign of the quaternion.
        dots = np.abs(np.sum(ours * ref, axis=-1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)
        q1s = q1[i] if q0[i] @ q1[i] >= 0 else -q1[i]
        ref3 = np.stack([pr.quaternion_slerp(q0[i], q1s, s) for s in t])
        np.testing.assert_allclose(ours, ref3, atol=1e-12)
    np.testing.assert_allclose(Q.slerp(q0, q1, 0.0), q0, atol=1e-15)


def test_slerp_long_way_and_sign():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = -Q.from_axis_angle([0, 0, 1.0], 1.0)          # same rotation as 1 rad about z
    mid_short = Q.slerp(q0, q1, 0.5)
    mid_long = Q.slerp(q0, q1, 0.5, shortest=False)
    angle = lambda q: 2 * np.linalg.norm(Q.log(Q.canonical(q)))
    np.testing.assert_allclose(angle(mid_short), 0.5, atol=1e-14)
    np.testing.assert_allclose(angle(mid_long), np.pi - 0.5, atol=1e-14)
    with pytest.raises(ValueError, match="q1"):
        Q.slerp(q0, 3 * q0, 0.5)
