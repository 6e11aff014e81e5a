"""lielib.euler: all twelve sequences, both spellings, against scipy; gimbal lock."""

import itertools
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lielib import euler as E
from lielib import quaternion as Q

TOL = 1e-12
EXTRINSIC = ["".join(s) for s in itertools.product("xyz", repeat=3) if s[0] != s[1] != s[2]]
SEQS = EXTRINSIC + [s.upper() for s in EXTRINSIC]
assert len(EXTRINSIC) == 12


def proper(seq):
    return seq[0].lower() == seq[2].lower()


def random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return Q.to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def wrapped(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def random_angles(rng, seq, n):
    """Angles in from_matrix's ranges, the middle one kept 0.05 rad away from gimbal lock."""
    a = rng.uniform(-np.pi, np.pi, size=(n, 3))
    if proper(seq):
        a[:, 1] = rng.uniform(0.05, np.pi - 0.05, size=n)
    else:
        a[:, 1] = rng.uniform(-np.pi / 2 + 0.05, np.pi / 2 - 0.05, size=n)
    return a


@pytest.mark.parametrize("seq", SEQS)
def test_to_matrix_matches_scipy(rng, seq):
    a = rng.uniform(-4, 4, size=(200, 3))
    np.testing.assert_allclose(E.to_matrix(a, seq), Rotation.from_euler(seq, a).as_matrix(),
                               atol=TOL)


@pytest.mark.parametrize("seq", SEQS)
def test_from_matrix_matches_scipy(rng, seq):
    R = random_rotations(rng, 500)
    ours = E.from_matrix(R, seq)
    ref = Rotation.from_matrix(R).as_euler(seq)
    np.testing.assert_allclose(wrapped(ours - ref), 0.0, atol=1e-10)
    np.testing.assert_allclose(E.to_matrix(ours, seq), R, atol=TOL)


@pytest.mark.parametrize("seq", SEQS)
def test_round_trip_away_from_gimbal_lock(rng, seq):
    a = random_angles(rng, seq, 500)
    with warnings.catch_warnings():
        warnings.simplefilter("error", E.GimbalLockWarning)
        back = E.from_matrix(E.to_matrix(a, seq), seq)
    np.testing.assert_allclose(back, a, atol=1e-10)


def test_definition_of_extrinsic_and_intrinsic():
    a, b, c = 0.3, -0.7, 1.9
    Rx, Ry, Rz = (E.elementary_matrix(k, t) for k, t in [(0, a), (1, b), (2, c)])
    np.testing.assert_allclose(E.to_matrix([a, b, c], "xyz"), Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(E.to_matrix([a, b, c], "XYZ"), Rx @ Ry @ Rz, atol=1e-15)
    np.testing.assert_allclose(E.to_matrix([c, b, a], "zyx"), E.to_matrix([a, b, c], "XYZ"),
                               atol=1e-15)


def test_gallo_321_yaw_pitch_roll():
    # Gallo 2022, Eqs. 271-272, with entry (1, 3) as it should read: sr sy + cr sp cy
    y, p, r = 0.4, -0.3, 1.2
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    R = np.array([
        [cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
        [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
        [-sp, sr * cp, cr * cp],
    ])
    np.testing.assert_allclose(E.to_matrix([y, p, r], "ZYX"), R, atol=1e-15)
    np.testing.assert_allclose(E.from_matrix(R, "ZYX"),
                               [np.arctan2(R[1, 0], R[0, 0]), np.arcsin(-R[2, 0]),
                                np.arctan2(R[2, 1], R[2, 2])], atol=1e-15)


def test_degrees(rng):
    a = random_angles(rng, "ZYX", 50)
    np.testing.assert_allclose(E.to_matrix(np.rad2deg(a), "ZYX", degrees=True),
                               E.to_matrix(a, "ZYX"), atol=1e-15)
    np.testing.assert_allclose(E.from_matrix(E.to_matrix(a, "ZYX"), "ZYX", degrees=True),
                               np.rad2deg(a), atol=1e-9)


def test_batched_shapes(rng):
    a = rng.uniform(-1, 1, size=(2, 5, 3))
    R = E.to_matrix(a, "zxz")
    assert R.shape == (2, 5, 3, 3)
    angles, gimbal = E.from_matrix(R, "zxz", return_gimbal=True)
    assert angles.shape == (2, 5, 3) and gimbal.shape == (2, 5) and gimbal.dtype == bool
    assert E.from_matrix(np.eye(3)[None], "xyz", return_gimbal=True)[0].shape == (1, 3)


def gimbal_angles(seq, rng, n=40):
    a = rng.uniform(-np.pi, np.pi, size=(n, 3))
    singular = [0.0, np.pi] if proper(seq) else [np.pi / 2, -np.pi / 2]
    a[:, 1] = np.resize(singular, n)
    return a


@pytest.mark.parametrize("seq", SEQS)
def test_gimbal_lock_exact_reconstruction_warning_and_flag(rng, seq):
    a = gimbal_angles(seq, rng)
    R = E.to_matrix(a, seq)
    with pytest.warns(E.GimbalLockWarning, match="gimbal lock in 40 of 40"):
        angles = E.from_matrix(R, seq)
    np.testing.assert_array_equal(angles[:, 2], 0.0)  # the third angle, set to 0 as scipy does
    np.testing.assert_allclose(E.to_matrix(angles, seq), R, atol=TOL)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flagged, gimbal = E.from_matrix(R, seq, return_gimbal=True)
    assert gimbal.all()
    np.testing.assert_array_equal(flagged, angles)  # the same computation twice: deterministic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = Rotation.from_matrix(R).as_euler(seq)
    np.testing.assert_allclose(wrapped(angles - ref), 0.0, atol=1e-10)


def test_gimbal_flag_marks_only_locked_elements(rng):
    R = np.stack([E.to_matrix([0.2, np.pi / 2, 0.4], "XYZ"), random_rotations(rng, 1)[0]])
    with pytest.warns(E.GimbalLockWarning, match="1 of 2"):
        E.from_matrix(R, "XYZ")
    _, gimbal = E.from_matrix(R, "XYZ", return_gimbal=True)
    np.testing.assert_array_equal(gimbal, [True, False])


@pytest.mark.parametrize("delta", [1e-6, 1e-8, 1e-10])
def test_near_gimbal_lock_stays_accurate(delta):
    # scipy sets the third angle to 0 within 1e-7 of the lock and so moves R by about delta;
    # with the default gimbal_tol the angles here reproduce R to rounding.
    for seq, mid in [("xyz", np.pi / 2 - delta), ("ZXZ", delta), ("zyz", np.pi - delta)]:
        R = E.to_matrix([0.7, mid, 2.9], seq)
        angles, gimbal = E.from_matrix(R, seq, return_gimbal=True)
        assert not gimbal
        np.testing.assert_allclose(E.to_matrix(angles, seq), R, atol=TOL)
        coarse, gimbal = E.from_matrix(R, seq, return_gimbal=True, gimbal_tol=1e-7)
        assert gimbal == (delta <= 1e-7)


@pytest.mark.parametrize("seq", ["xy", "xyzx", "xxy", "xyy", "XyZ", "abc", "", 3, None])
def test_bad_sequence(seq):
    with pytest.raises(ValueError, match="seq"):
        E.to_matrix([0.0, 0.0, 0.0], seq)
    with pytest.raises(ValueError, match="seq"):
        E.from_matrix(np.eye(3), seq)


def test_proper_euler_with_repeated_outer_axis_is_valid():
    E.to_matrix([0.1, 0.2, 0.3], "XYX")


@pytest.mark.parametrize("call, name", [
    (lambda: E.to_matrix(np.zeros(2), "xyz"), "angles"),
    (lambda: E.to_matrix([np.inf, 0, 0], "xyz"), "angles"),
    (lambda: E.from_matrix(np.ones((3, 3)), "xyz"), "R"),
    (lambda: E.from_matrix(np.eye(3)[:, :2], "xyz"), "R"),
])
def test_bad_input_raises_naming_argument(call, name):
    with pytest.raises(ValueError, match=rf"^{name}\b.*shape"):
        call()
