"""lielib.frames: homogeneous points and vectors, frame graphs, Plücker lines."""

import numpy as np
import pytest
from pytransform3d.transform_manager import TransformManager

from lielib import frames as Fr
from lielib import se3, so3

RNG = np.random.default_rng(20261217)
# Compositions of a few 4x4 products: rounding of a handful of float64 operations.
TOL = 1e-12


def random_pose(rng, scale=1.0):
    return se3.from_rt(so3.random(rng), rng.normal(scale=scale, size=3))


def navigation_graph(rng):
    """Taylor's surgical navigation set-up: tracker B, reference body G, CT C, probe D,
    ultrasound image U, anatomy A, with the truth that makes every loop consistent."""
    truth = {f: random_pose(rng) for f in "GCDUA"}   # poses of each frame in B
    truth["B"] = np.eye(4)

    def rel(a, b):
        return se3.inverse(truth[a]) @ truth[b]

    g = Fr.FrameGraph()
    for a, b in [("B", "G"), ("G", "C"), ("B", "D"), ("D", "U"), ("U", "A")]:
        g.add(a, b, rel(a, b))
    return g, rel


def test_homogeneous_point_moves_vector_only_turns():
    T = random_pose(RNG)
    p, v = RNG.normal(size=(5, 3)), RNG.normal(size=(5, 3))
    hp, hv = Fr.homogeneous_point(p), Fr.homogeneous_vector(v)
    np.testing.assert_allclose((hp @ T.T)[:, :3], p @ T[:3, :3].T + T[:3, 3], atol=TOL)
    np.testing.assert_allclose((hv @ T.T)[:, :3], v @ T[:3, :3].T, atol=TOL)
    np.testing.assert_allclose((hv @ T.T)[:, 3], 0.0, atol=0.0)  # exact: 0 * anything
    # A wrong answer: treating the vector as a point adds the translation.
    assert np.abs((hp @ T.T)[:, :3] - v @ T[:3, :3].T).max() > 1e-3


def test_taylor_navigation_chain_and_formula():
    g, rel = navigation_graph(RNG)
    F_CA = g.solve("C", "A")
    np.testing.assert_allclose(F_CA, rel("C", "A"), atol=TOL)
    # Taylor's printed form (F_BG F_GC)^-1 F_BD F_DU F_UA, multiplied out directly.
    direct = se3.inverse(rel("B", "G") @ rel("G", "C")) @ rel("B", "D") @ rel("D", "U") @ rel("U", "A")
    np.testing.assert_allclose(F_CA, direct, atol=TOL)
    assert g.chain("C", "A") == "F_GC^-1 F_BG^-1 F_BD F_DU F_UA"
    # A plausible wrong answer: forgetting to invert the first product.
    wrong = rel("B", "G") @ rel("G", "C") @ rel("B", "D") @ rel("D", "U") @ rel("U", "A")
    assert np.abs(F_CA - wrong).max() > 1e-3
    np.testing.assert_allclose(g.solve("A", "C"), se3.inverse(F_CA), atol=TOL)
    np.testing.assert_allclose(g.solve("A", "A"), np.eye(4), atol=0.0)
    assert g.chain("A", "A") == "I"


def test_frame_graph_against_pytransform3d():
    g, rel = navigation_graph(RNG)
    tm = TransformManager()
    for a, b in g.edges:
        # F_ab maps coordinates in b to coordinates in a: pytransform3d's "b2a".
        tm.add_transform(b, a, g.solve(a, b))
    for a in g.frames:
        for b in g.frames:
            np.testing.assert_allclose(g.solve(a, b), tm.get_transform(b, a), atol=TOL)


def test_frame_graph_bad_input():
    g, _ = navigation_graph(RNG)
    with pytest.raises(ValueError, match="unknown frame 'X'"):
        g.solve("X", "A")
    with pytest.raises(ValueError, match="already known"):
        g.add("G", "B", np.eye(4))
    with pytest.raises(ValueError, match="two different frames"):
        g.add("Q", "Q", np.eye(4))
    with pytest.raises(ValueError, match="non-empty string"):
        g.add("", "Q", np.eye(4))
    with pytest.raises(ValueError, match=r"F_QR"):
        g.add("Q", "R", 2 * np.eye(4))
    with pytest.raises(ValueError, match=r"shape \(4, 4\)"):
        g.add("Q", "R", np.stack([np.eye(4)] * 2))
    g.add("P", "Q", np.eye(4))
    with pytest.raises(ValueError, match="no chain"):
        g.solve("A", "P")


def test_line_moment_independent_of_point_and_properties():
    p, n = RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3))
    L = Fr.line_from_point_direction(p, n)
    s = RNG.normal(size=(6, 1))
    L2 = Fr.line_from_point_direction(p + s * n, n)
    np.testing.assert_allclose(L, L2, atol=1e-12 * (1 + np.abs(s).max()))
    assert Fr.is_line(L).all()
    u = n / np.linalg.norm(n, axis=-1, keepdims=True)
    foot = p - np.sum(p * u, axis=-1, keepdims=True) * u   # the closest point, by projection
    np.testing.assert_allclose(Fr.line_closest_point(L), foot, atol=TOL)
    np.testing.assert_allclose(Fr.line_distance(L), np.linalg.norm(foot, axis=-1), atol=TOL)
    x = RNG.normal(size=3)
    d_ref = np.linalg.norm(np.cross(p - x, u), axis=-1)
    np.testing.assert_allclose(Fr.line_distance(L, x), d_ref, atol=TOL)
    # A plausible wrong moment (n x p) gives the mirrored closest point.
    wrong = np.concatenate([u, np.cross(u, p)], axis=-1)
    assert np.abs(Fr.line_closest_point(wrong) - foot).max() > 1e-3


def test_line_transform_is_transform_of_two_points():
    T = random_pose(RNG, scale=3.0)
    p, q = RNG.normal(size=(4, 3)), RNG.normal(size=(4, 3))
    L = Fr.line_from_points(p, q)
    moved = Fr.line_from_points(se3.act(T, p), se3.act(T, q))
    np.testing.assert_allclose(Fr.line_transform(T, L), moved, atol=TOL * 10)
    # Dropping the t x (R n) term is a wrong answer.
    R = T[:3, :3]
    wrong = np.concatenate([L[:, :3] @ R.T, L[:, 3:] @ R.T], axis=-1)
    assert np.abs(wrong - moved).max() > 1e-3


def test_line_bad_input():
    with pytest.raises(ValueError, match="non-zero direction"):
        Fr.line_from_point_direction(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="different points"):
        Fr.line_from_points(np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="not a unit vector"):
        Fr.line_closest_point(np.array([2.0, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"n \. m is not 0"):
        Fr.line_distance(np.array([1.0, 0, 0, 1.0, 0, 0]))
    with pytest.raises(ValueError, match="NaN"):
        Fr.homogeneous_point([np.nan, 0, 0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        Fr.homogeneous_vector(np.zeros(4))
