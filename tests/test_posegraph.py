"""Tests of lielib.posegraph: reading g2o and TORO files, errors, Jacobians, cost, solvers.

References: finite differences, scipy's Rotation, and GTSAM (``BetweenFactorPose3`` and
``NonlinearFactorGraph.error`` on the pose3example files shipped in its wheel). GTSAM's tangent
order is (omega, v); lielib's is (rho, phi): the permutation ``SWAP`` converts both ways.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.numeric import central_difference

from lielib import posegraph as pg, se3

gtsam = pytest.importorskip("gtsam")

SWAP = np.r_[3:6, 0:3]
EPS = np.finfo(float).eps
RNG_SEED = 20261217

UPPER = " ".join(["1000 1 2 3 4 5", "900 6 7 8 9", "800 10 11 12", "70 13 14", "60 15", "50"])


def info_from_upper(text):
    M = np.zeros((6, 6))
    M[np.triu_indices(6)] = [float(v) for v in text.split()]
    return M + np.triu(M, 1).T


def write(tmp_path, text, name="graph.g2o"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def g2o_text():
    return "\n".join([
        "# a comment line, and a blank line next",
        "",
        "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1",
        "VERTEX_SE3:QUAT 7 1.0 0.5 -0.2 0.1 0.2 0.3 0.927361849549570",
        "VERTEX_SE3:QUAT 3 2.0 -1.0 0.3 -0.3 0.1 0.0 0.948683298050514",
        f"EDGE_SE3:QUAT 0 7 1.1 0.4 -0.1 0.12 0.18 0.31 0.924986486387 {UPPER}",
        f"EDGE_SE3:QUAT 7 3 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.860232526704 {UPPER}",
        f"EDGE_SE3:QUAT 3 0 -2.0 1.0 0.0 0.3 -0.1 0.0 0.948683298050514 {UPPER}",
    ]) + "\n"


def quat_pose(x, y, z, qx, qy, qz, qw):
    q = np.array([qx, qy, qz, qw])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()   # scalar last
    T[:3, 3] = x, y, z
    return T


# ---------------------------------------------------------------------------------------------
# Reading


def test_read_g2o(tmp_path):
    G = pg.read(write(tmp_path, g2o_text()))
    np.testing.assert_array_equal(G.ids, [0, 7, 3])          # the file's order, its ids
    assert [(i, j) for i, j, _, _ in G.edges] == [(0, 1), (1, 2), (2, 0)]   # indices
    # rotations from the file's six-digit quaternions: a few ulps of conversion
    np.testing.assert_allclose(G.poses[1], quat_pose(1.0, 0.5, -0.2, 0.1, 0.2, 0.3,
                                                     0.927361849549570), atol=1e-14)
    np.testing.assert_allclose(G.edges[0][2], quat_pose(1.1, 0.4, -0.1, 0.12, 0.18, 0.31,
                                                        0.924986486387), atol=1e-14)
    # g2o writes the information translation first: lielib's order, read as it stands
    np.testing.assert_array_equal(G.edges[0][3], info_from_upper(UPPER))
    assert G.T.shape == (3, 4, 4) and G.Omega.shape == (3, 6, 6) and G.poses.shape == (3, 4, 4)


def test_read_edge3_odometry_and_information_order(tmp_path):
    e01 = "0.3 -0.1 0.05 0.1 -0.2 0.4"
    e12 = "0.2 0.3 -0.1 -0.05 0.1 -0.3"
    e20 = "-0.4 0.1 0.2 0.2 0.1 0.0"
    text = (f"EDGE3 0 1 {e01} {UPPER}\nEDGE3 2 1 {e12} {UPPER}\nEDGE3 2 0 {e20} {UPPER}\n")
    path = write(tmp_path, text, "graph.txt")
    G = pg.read(path)

    def pose(fields):
        x, y, z, roll, pitch, yaw = map(float, fields.split())
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        T[:3, 3] = x, y, z
        return T

    T01, T21 = pose(e01), pose(e12)
    np.testing.assert_allclose(G.edges[0][2], T01, atol=1e-15)
    # GTSAM reads the same rotation: Rot3.Ypr(yaw, pitch, roll)
    R_gtsam = gtsam.Rot3.Ypr(0.4, -0.2, 0.1).matrix()
    np.testing.assert_allclose(G.edges[0][2][:3, :3], R_gtsam, atol=1e-15)
    # no vertices: the odometry chain X0 = I, X1 = T01, X2 = X1 T21^-1 (the edge 2 -> 1)
    np.testing.assert_allclose(G.poses[0], np.eye(4), atol=0)
    np.testing.assert_allclose(G.poses[1], T01, atol=1e-15)
    np.testing.assert_allclose(G.poses[2], T01 @ np.linalg.inv(T21), atol=1e-14)
    # default: the first block weighs the rotation (GTSAM's reading) -> lielib's second block
    M = info_from_upper(UPPER)
    np.testing.assert_array_equal(G.Omega[0], M[np.ix_(SWAP, SWAP)])
    G2 = pg.read(path, edge3_rotation_first=False)
    np.testing.assert_array_equal(G2.Omega[0], M)


def test_read_vertex3(tmp_path):
    text = ("VERTEX3 0 0 0 0 0 0 0\nVERTEX3 1 1 2 3 0.1 0.2 0.3\n"
            f"EDGE3 0 1 1 2 3 0.1 0.2 0.3 {UPPER}\n")
    G = pg.read(write(tmp_path, text, "v.txt"))
    R = Rotation.from_euler("ZYX", [0.3, 0.2, 0.1]).as_matrix()
    np.testing.assert_allclose(G.poses[1][:3, :3], R, atol=1e-15)
    assert pg.cost(G) < 1e-25   # the edge is the relative pose: e is rounding only


ERRORS = {
    "truncated": ("EDGE_SE3:QUAT 7 3 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.86 1000 1 2",
                  r"line 9: EDGE_SE3:QUAT needs 30 fields"),
    "not a number": (f"EDGE_SE3:QUAT 7 3 0.9 -1.6 x -0.4 -0.1 -0.3 0.86 {UPPER}",
                     r"line 9: .*not a number"),
    "unknown record": ("VERTEX_SE2 9 0 0 0", r"line 9: unknown record 'VERTEX_SE2'"),
    "missing vertex": (f"EDGE_SE3:QUAT 7 11 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.86 {UPPER}",
                       r"line 9: edge 7 -> 11 refers to vertex 11"),
    "not positive definite": (
        "EDGE_SE3:QUAT 7 3 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.86 "
        + UPPER.replace("60 15", "-60 15"), r"line 9: the information matrix is not positive"),
    "singular information": (
        "EDGE_SE3:QUAT 7 3 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.86 " + " ".join(["1"] * 21),
        r"line 9: the information matrix is not positive"),
    "self loop": (f"EDGE_SE3:QUAT 3 3 0.9 -1.6 0.5 -0.4 -0.1 -0.3 0.86 {UPPER}",
                  r"line 9: edge from vertex 3 to itself"),
    "repeated vertex": ("VERTEX_SE3:QUAT 7 0 0 0 0 0 0 1", r"line 9: vertex 7 appears twice"),
    "not a unit quaternion": ("VERTEX_SE3:QUAT 9 0 0 0 0 0 0 2", r"line 9: quaternion"),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_read_errors_name_the_line(tmp_path, case):
    bad, message = ERRORS[case]
    with pytest.raises(ValueError, match=message):
        pg.read(write(tmp_path, g2o_text() + bad + "\n"))


def test_read_error_no_odometry(tmp_path):
    text = f"EDGE3 0 1 0 0 0 0 0 0 {UPPER}\nEDGE3 2 3 0 0 0 0 0 0 {UPPER}\n"
    with pytest.raises(ValueError, match="no edge between the consecutive ids 1 and 2"):
        pg.read(write(tmp_path, text, "gap.txt"))


def test_read_error_empty(tmp_path):
    with pytest.raises(ValueError, match="no edges"):
        pg.read(write(tmp_path, "# nothing\n"))


def test_posegraph_validates():
    with pytest.raises(ValueError, match="edge indices"):
        pg.PoseGraph(np.eye(4)[None], [0], [(0, 1, np.eye(4), np.eye(6))])
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        pg.PoseGraph(np.stack([np.eye(4)] * 2), [0, 1], [(0, 1, np.eye(4), -np.eye(6))])


# ---------------------------------------------------------------------------------------------
# Jacobians: finite differences, GTSAM, and the wrong variants that must fail


def random_edge(rng, scale=1.0):
    X_i, X_j = se3.random(rng, 2, translation_scale=2.0)
    T = (se3.inverse(X_i) @ X_j) @ se3.exp(scale * rng.standard_normal(6))
    return T, X_i, X_j


def numeric_jacobians(T, X_i, X_j, h=1e-6):
    Ji = central_difference(lambda d: pg.edge_error(T, X_i @ se3.exp(d), X_j), np.zeros(6), h)
    Jj = central_difference(lambda d: pg.edge_error(T, X_i, X_j @ se3.exp(d)), np.zeros(6), h)
    return Ji, Jj


# Central differences with h = 1e-6: truncation ~ h^2 |e'''| ~ 1e-12, rounding ~ eps/h ~ 2e-10
# times the size of the entries (the translations of a few units): 1e-7 leaves a wide margin
# and is still 1e4 below the size of the dropped terms of the wrong variants.
FD_TOL = 1e-7


@pytest.mark.parametrize("scale", [1e-3, 0.5, 1.5])
def test_jacobians_against_finite_differences(scale):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        T, X_i, X_j = random_edge(rng, scale)
        e, A_i, A_j = pg.edge_jacobians(T, X_i, X_j)
        Ji, Jj = numeric_jacobians(T, X_i, X_j)
        np.testing.assert_allclose(A_i, Ji, atol=FD_TOL)
        np.testing.assert_allclose(A_j, Jj, atol=FD_TOL)
        np.testing.assert_allclose(e, pg.edge_error(T, X_i, X_j), atol=1e-15)


def test_wrong_jacobians_fail():
    """The left Jacobian inverse instead of the right one, and a missing adjoint, are caught."""
    rng = np.random.default_rng(RNG_SEED + 1)
    T, X_i, X_j = random_edge(rng, 0.8)
    e, A_i, A_j = pg.edge_jacobians(T, X_i, X_j)
    Ji, Jj = numeric_jacobians(T, X_i, X_j)
    D = se3.inverse(X_i) @ X_j
    left = se3.jac_left_inv(e)
    wrong = {"J_l^-1 for d_j": (left, Jj), "J_l^-1 for d_i": (-left @ se3.adjoint(se3.inverse(D)), Ji),
             "no adjoint": (-A_j, Ji)}
    for name, (A, J) in wrong.items():
        assert np.abs(A - J).max() > 1e3 * FD_TOL, name


def gtsam_factor(T, Omega=None):
    """BetweenFactorPose3 with the information converted to GTSAM's (omega, v) order."""
    Omega = np.eye(6) if Omega is None else Omega
    model = gtsam.noiseModel.Gaussian.Information(Omega[np.ix_(SWAP, SWAP)])
    return gtsam.BetweenFactorPose3(1, 2, gtsam.Pose3(T), model)


def test_error_and_jacobians_against_gtsam():
    rng = np.random.default_rng(RNG_SEED + 2)
    for scale in (1e-4, 0.3, 1.2):
        T, X_i, X_j = random_edge(rng, scale)
        e, A_i, A_j = pg.edge_jacobians(T, X_i, X_j)
        f = gtsam_factor(T)
        values = gtsam.Values()
        values.insert(1, gtsam.Pose3(X_i))
        values.insert(2, gtsam.Pose3(X_j))
        e_gtsam = f.unwhitenedError(values)
        np.testing.assert_allclose(e, e_gtsam[SWAP], atol=1e-12)
        A, b = f.linearize(values).jacobian()     # unit noise: A = [H1 H2], b = -error
        np.testing.assert_allclose(-b, e_gtsam, atol=1e-12)
        H1, H2 = A[:, :6], A[:, 6:]
        np.testing.assert_allclose(A_i, H1[np.ix_(SWAP, SWAP)], atol=1e-10)
        np.testing.assert_allclose(A_j, H2[np.ix_(SWAP, SWAP)], atol=1e-10)
        # GTSAM's retract is the same right perturbation X Exp(d), in its order
        d = rng.standard_normal(6)
        np.testing.assert_allclose(gtsam.Pose3(X_i).retract(d[SWAP]).matrix(),
                                   X_i @ se3.exp(d), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Cost against GTSAM on the files in its wheel


def gtsam_values(G, poses):
    values = gtsam.Values()
    for k, X in zip(G.ids, poses):
        values.insert(int(k), gtsam.Pose3(X))
    return values


@pytest.mark.parametrize("name", ["pose3example.txt", "pose3example-grid.txt",
                                  "pose3example-offdiagonal.txt",
                                  "pose3example-offdiagonal-rewritten.txt"])
def test_cost_equals_gtsam_error(name):
    path = gtsam.findExampleDataFile(name)
    G = pg.read(path)
    graph, _ = gtsam.readG2o(path, True)
    rng = np.random.default_rng(RNG_SEED + 3)
    X = G.poses @ se3.exp(0.1 * rng.standard_normal((len(G), 6)))
    ours, theirs = pg.cost(G, X), graph.error(gtsam_values(G, X))
    # the two sums differ by rounding only: a few eps per term of size ~cost
    assert abs(ours - theirs) <= 1e-10 * theirs
    # the plausible wrong reading: the file's information taken rotation first (it can only
    # show where the two blocks differ: pose3example and -grid weigh all six alike)
    if all(np.array_equal(O, O[np.ix_(SWAP, SWAP)]) for O in G.Omega):
        assert name in ("pose3example.txt", "pose3example-grid.txt")
        return
    swapped = pg.PoseGraph(G.poses, G.ids, [(i, j, T, O[np.ix_(SWAP, SWAP)])
                                            for i, j, T, O in G.edges])
    # the off-diagonal entries are 1e-4 of the diagonal: a small change, but 1e4 x rounding
    assert abs(pg.cost(swapped, X) - theirs) > 1e-6 * theirs


def test_sphere2500_information_order():
    """On sphere2500 (EDGE3 lines) the cost equals GTSAM's only with GTSAM's block order."""
    path = gtsam.findExampleDataFile("sphere2500.txt")
    graph, _ = gtsam.readG2o(path, True)
    G = pg.read(path)
    theirs = graph.error(gtsam_values(G, G.poses))
    assert abs(pg.cost(G) - theirs) <= 1e-10 * theirs
    other = pg.read(path, edge3_rotation_first=False)
    assert abs(pg.cost(other) - theirs) > 1e-2 * theirs


# ---------------------------------------------------------------------------------------------
# Normal equations and solvers


def test_gradient_and_hessian_against_finite_differences():
    path = gtsam.findExampleDataFile("pose3example.txt")
    G = pg.read(path)
    rng = np.random.default_rng(RNG_SEED + 4)
    X = G.poses @ se3.exp(0.05 * rng.standard_normal((len(G), 6)))
    H, g, c = pg.normal_equations(G, X)
    assert abs(c - pg.cost(G, X)) <= 1e-12 * c
    n = 6 * (len(G) - 1)
    grad = central_difference(lambda d: np.array([pg.cost(G, pg.retract(X, d))]),
                              np.zeros(n), 1e-6)[0]
    # cost ~ 6e4 with information 1e4: rounding of the difference ~ eps c / h ~ 1e-5
    np.testing.assert_allclose(g, grad, atol=1e-4 * max(1.0, np.abs(grad).max()) + 1e-5)
    # H equals J^T Omega J with J stacked from the edge Jacobians (dense check)
    J = np.zeros((6 * len(G.i), 6 * len(G)))
    e, A_i, A_j = pg.edge_jacobians(G.T, X[G.i], X[G.j])
    for m, (i, j) in enumerate(zip(G.i, G.j)):
        J[6 * m:6 * m + 6, 6 * i:6 * i + 6] = A_i[m]
        J[6 * m:6 * m + 6, 6 * j:6 * j + 6] = A_j[m]
    W = np.zeros((6 * len(G.i),) * 2)
    for m in range(len(G.i)):
        W[6 * m:6 * m + 6, 6 * m:6 * m + 6] = G.Omega[m]
    H_dense = (J.T @ W @ J)[6:, 6:]
    np.testing.assert_allclose(H.toarray(), H_dense, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(g, (J.T @ W @ e.reshape(-1))[6:], rtol=1e-12, atol=1e-9)


def gtsam_lm(G):
    graph = gtsam.NonlinearFactorGraph()
    for i, j, T, O in G.edges:
        graph.add(gtsam.BetweenFactorPose3(int(G.ids[i]), int(G.ids[j]), gtsam.Pose3(T),
                                           gtsam.noiseModel.Gaussian.Information(
                                               O[np.ix_(SWAP, SWAP)])))
    between = gtsam.NonlinearFactorGraph(graph)
    graph.add(gtsam.NonlinearEqualityPose3(int(G.ids[0]), gtsam.Pose3(G.poses[0])))
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    result = gtsam.LevenbergMarquardtOptimizer(graph, gtsam_values(G, G.poses), params).optimize()
    return between, np.stack([result.atPose3(int(k)).matrix() for k in G.ids])


def disturbed_grid(seed, scale):
    """GTSAM's pose3example-grid started from its poses moved by Exp(scale N(0, I)), pose 0 kept."""
    G = pg.read(gtsam.findExampleDataFile("pose3example-grid.txt"))
    rng = np.random.default_rng(seed)
    start = G.poses @ se3.exp(scale * rng.standard_normal((len(G), 6)))
    start[0] = G.poses[0]
    return pg.PoseGraph(start, G.ids, G.edges)


@pytest.mark.parametrize("method, jacobian, seed, scale", [
    ("lm", "J_r^-1", RNG_SEED + 5, 0.05),
    ("gn", "J_r^-1", RNG_SEED + 5, 0.05),
    # J_l^-1 in place of J_r^-1: the steps are wrong and GN stalls above the minimum
    ("gn", "J_l^-1 (wrong)", RNG_SEED + 6, 0.3),
], ids=["lm", "gn", "gn-wrong-jacobian"])
def test_optimize_reaches_the_gtsam_minimum_only_with_the_right_jacobian(
        method, jacobian, seed, scale, monkeypatch):
    G = disturbed_grid(seed, scale)
    between, X_gtsam = gtsam_lm(G)
    right = jacobian == "J_r^-1"
    if not right:
        monkeypatch.setattr(pg.se3, "jac_right_inv", se3.jac_left_inv)
    history = []
    X = pg.optimize(G, method, history=history, rtol=1e-12)
    c, c_gtsam = pg.cost(G, X), between.error(gtsam_values(G, X_gtsam))
    assert abs(c - between.error(gtsam_values(G, X))) <= 1e-10 * c
    # both at the same minimum: costs to 1e-9 relative (the wrong Jacobian must miss it)
    assert (abs(c - c_gtsam) <= 1e-9 * c_gtsam) == right, (c, c_gtsam)
    if not right:
        return
    # pose 0 is never touched: copied, not computed
    np.testing.assert_array_equal(X[0], G.poses[0])
    # poses to 1e-6 (the minimum's conditioning with information 1e4 turns 1e-12 in cost
    # into ~1e-7 in the poses)
    np.testing.assert_allclose(X, X_gtsam, atol=1e-6)
    costs = [h["cost"] for h in history]
    assert costs[0] == pytest.approx(pg.cost(G)) and costs[-1] == pytest.approx(c)
    assert len(history) >= 3 and all(h["tries"] >= 1 for h in history[1:])
    if method == "lm":
        # LM never goes up. It accepts a step on the cost that normal_equations sums, the
        # history holds cost()'s sum of the same 44 nonnegative terms: two roundings of one
        # sum, apart by the order of (edges) x eps relative, allowed twice over (seen:
        # a rise of 1.8e-15 under OPENBLAS_CORETYPE=Prescott).
        rounding = 2 * len(G.edges) * EPS
        assert all(b <= a * (1 + rounding) for a, b in zip(costs, costs[1:]))


def test_optimize_rejects_bad_arguments():
    G = pg.read(gtsam.findExampleDataFile("pose3example.txt"))
    with pytest.raises(ValueError, match="method"):
        pg.optimize(G, "newton")
    with pytest.raises(ValueError, match="poses must have shape"):
        pg.optimize(G, poses=np.stack([np.eye(4)] * 3))
