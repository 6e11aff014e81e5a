"""Pose graphs on SE(3): reading g2o and TORO files, the cost, sparse Gauss-Newton and LM.

A pose graph has vertices, poses ``X_k`` (4, 4) in a world frame, and edges ``(i, j, T_ij,
Omega_ij)``: a measured relative pose ``T_ij`` of vertex ``j`` seen from vertex ``i`` with its
information matrix ``Omega_ij`` (6, 6). Conventions (the book's conventions page):

* the residual of an edge is ``e_ij = Log(T_ij^-1 X_i^-1 X_j)``, the SE(3) logarithm in
  ``(rho, phi)`` order, translation FIRST; ``Omega_ij`` is in the same order;
* the cost is ``1/2 sum e_ij^T Omega_ij e_ij`` (GTSAM's ``NonlinearFactorGraph.error``);
* perturbations are right (local), ``X_k <- X_k Exp(dx_k)``, as in Gallo (2022) eq. (193);
* the first pose (index 0 of ``graph.poses``) is held fixed: it removes the six-dimensional
  gauge freedom of a graph whose edges are all relative.

Jacobians of an edge (Gallo 2022, Table 1 and Table 16): with ``D = X_i^-1 X_j`` and
``E = T_ij^-1 D``,

* ``X_j Exp(d)``: ``E Exp(d)``, so ``de/dd_j = J_r^-1(e)``;
* ``X_i Exp(d)``: ``(X_i Exp(d))^-1 X_j = Exp(-d) D = D Exp(-Ad_{D^-1} d)``, so
  ``de/dd_i = -J_r^-1(e) Ad_{D^-1}``.

The normal equations ``H dx = -g`` with ``H = sum A^T Omega A`` and ``g = sum A^T Omega e`` are
assembled blockwise into a scipy.sparse matrix and solved with SuperLU (a fill-reducing
ordering for symmetric matrices).

File formats:

* g2o: ``VERTEX_SE3:QUAT id x y z qx qy qz qw`` and ``EDGE_SE3:QUAT i j x y z qx qy qz qw``
  followed by the 21 entries of the upper triangle of the information, row by row, in
  (translation, rotation) order -- the order of lielib, read as it stands;
* TORO / the files shipped with GTSAM (``sphere2500.txt``): ``VERTEX3 id x y z roll pitch yaw``
  and ``EDGE3 i j x y z roll pitch yaw`` followed by the 21 upper-triangle entries, with
  ``R = R_z(yaw) R_y(pitch) R_x(roll)``. GTSAM's reader (``gtsam/slam/dataset.cpp``) takes this
  matrix in its own tangent order (omega, v): the FIRST 3x3 block weighs the rotation. ``read``
  does the same by default (``edge3_rotation_first=True``), so that a cost computed here and one
  computed by GTSAM on the same file are the same number; ``False`` reads the translation block
  first, as the pose fields are written.

Sources: E. Gallo (2022), sections 3.2 and 4.6, eqs. (58)-(62) and (189)-(194)
(``seeds/002_16dc2a4a14007e59.txt``); the g2o and TORO formats as GTSAM reads them.
"""

import time

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as splinalg

from . import _check, euler, quaternion, se3

__all__ = ["PoseGraph", "read", "edge_error", "edge_jacobians", "errors", "cost",
           "normal_equations", "retract", "optimize"]

#: Largest deviation from unit norm accepted for a quaternion read from a file (six printed
#: digits leave about 1e-6); the quaternion is then normalised, as GTSAM's reader does.
QUATERNION_TOL = 1e-3

# number of fields after the tag
_FIELDS = {"VERTEX_SE3:QUAT": 8, "EDGE_SE3:QUAT": 30, "VERTEX3": 7, "EDGE3": 29}
_SWAP = np.r_[3:6, 0:3]  # (omega, v) <-> (rho, phi): the same permutation both ways


class PoseGraph:
    """Vertices and edges of a pose graph on SE(3).

    ``poses`` (N, 4, 4): the vertex poses (the start of an optimisation); ``ids`` (N,): the
    vertex ids of the file, in the order of ``poses``; ``edges``: a list of ``(i, j, T_ij,
    Omega_ij)`` with ``i, j`` INDICES into ``poses`` (``ids[i]`` is the file's id), ``T_ij``
    (4, 4) and ``Omega_ij`` (6, 6) symmetric positive definite in ``(rho, phi)`` order. The
    edges are also kept stacked, as ``i``, ``j`` (M,), ``T`` (M, 4, 4) and ``Omega``
    (M, 6, 6), which is what the solver uses.
    """

    def __init__(self, poses, ids, edges):
        poses = _check.pose(_check.array(poses, "poses", (4, 4)), "poses")
        if poses.ndim != 3 or len(poses) == 0:
            raise ValueError(f"poses must have shape (N, 4, 4) with N >= 1, got {poses.shape}")
        ids = np.asarray(ids)
        if ids.shape != (len(poses),):
            raise ValueError(f"ids must have shape ({len(poses)},), got {ids.shape}")
        edges = list(edges)
        if not edges:
            raise ValueError("a pose graph needs at least one edge, got none")
        if any(len(e) != 4 for e in edges):
            raise ValueError("each edge must be a tuple (i, j, T_ij, Omega_ij)")
        i = np.array([e[0] for e in edges], dtype=np.int64)
        j = np.array([e[1] for e in edges], dtype=np.int64)
        n = len(poses)
        if i.min() < 0 or j.min() < 0 or i.max() >= n or j.max() >= n:
            raise ValueError(f"edge indices must lie in [0, {n}), got i in [{i.min()}, "
                             f"{i.max()}] and j in [{j.min()}, {j.max()}]")
        if np.any(i == j):
            raise ValueError(f"an edge joins vertex {int(i[i == j][0])} to itself")
        T = _check.pose(np.stack([np.asarray(e[2], dtype=np.float64) for e in edges]), "T_ij")
        Omega = np.stack([np.asarray(e[3], dtype=np.float64) for e in edges])
        if T.shape != (len(edges), 4, 4) or Omega.shape != (len(edges), 6, 6):
            raise ValueError(f"edges need T_ij (4, 4) and Omega_ij (6, 6), got {T.shape[1:]} "
                             f"and {Omega.shape[1:]}")
        bad = _not_positive_definite(Omega)
        if bad.any():
            raise ValueError(f"Omega_ij of edge {int(np.flatnonzero(bad)[0])} is not "
                             "symmetric positive definite")
        self.poses, self.ids = poses, ids
        self.i, self.j, self.T, self.Omega = i, j, T, Omega

    @property
    def edges(self):
        return [(int(a), int(b), T, O) for a, b, T, O in zip(self.i, self.j, self.T, self.Omega)]

    def __len__(self):
        return len(self.poses)

    def __repr__(self):
        return f"PoseGraph({len(self.poses)} poses, {len(self.i)} edges)"


def _not_positive_definite(Omega):
    sym = np.abs(Omega - np.swapaxes(Omega, -1, -2)).max(axis=(-2, -1))
    scale = np.abs(Omega).max(axis=(-2, -1))
    lo = np.linalg.eigvalsh(0.5 * (Omega + np.swapaxes(Omega, -1, -2)))[..., 0]
    # eigenvalues below rounding of the largest entry count as zero: not definite
    return ~np.isfinite(scale) | (sym > 1e-12 * scale) | (lo <= 64 * np.finfo(float).eps * scale)


# ---------------------------------------------------------------------------------------------
# Reading


def _poses_quat(v, lines, path):
    """Poses from rows ``x y z qx qy qz qw`` (quaternion scalar last, as g2o writes it)."""
    q = v[:, [6, 3, 4, 5]]
    n = np.linalg.norm(q, axis=-1)
    bad = ~(np.abs(n - 1.0) <= QUATERNION_TOL)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}, line {lines[k]}: quaternion (qx, qy, qz, qw) = "
                         f"{tuple(v[k, 3:7])} has norm {n[k]:.6g}, not 1 within "
                         f"{QUATERNION_TOL:g}")
    return se3.from_rt(quaternion.to_matrix(q / n[:, None]), v[:, :3])


def _poses_rpy(v):
    """Poses from rows ``x y z roll pitch yaw``, ``R = R_z(yaw) R_y(pitch) R_x(roll)``
    (extrinsic 'xyz', as GTSAM's ``Rot3::Ypr(yaw, pitch, roll)``)."""
    return se3.from_rt(euler.to_matrix(v[:, 3:6], "xyz"), v[:, :3])


def _edge3_information(M, rotation_first):
    """EDGE3's matrices in (rho, phi) order: swap the blocks when the file's first block is
    the rotation (as GTSAM reads it)."""
    return M[..., _SWAP[:, None], _SWAP] if rotation_first else M


def read(path, *, edge3_rotation_first=True):
    """Read a pose graph from a g2o (``VERTEX_SE3:QUAT``/``EDGE_SE3:QUAT``) or TORO
    (``VERTEX3``/``EDGE3``) file; the two may be mixed.

    Blank lines and lines starting with ``#`` are skipped. Raises ``ValueError`` naming the line
    number for an unknown record, a wrong number of fields (a truncated line), a field that is
    not a number, a repeated vertex, a quaternion that is not unit, an edge from a vertex to
    itself, an edge to a vertex the file does not have (when it has vertices), and an
    information matrix that is not positive definite. A file without vertices starts from the
    odometry chain: ``X = I`` for the smallest id and ``X_b = X_a T_ab`` (or ``X_a T_ba^-1``)
    for consecutive ids ``a < b``, which needs an edge between every two consecutive ids. See
    the module docstring for the information order of ``EDGE3`` (``edge3_rotation_first``).
    """
    rows = {tag: ([], [], []) for tag in _FIELDS}     # keys, numbers, line numbers
    with open(path) as fh:
        for number, line in enumerate(fh, start=1):
            tokens = line.split()
            if not tokens or tokens[0].startswith("#"):
                continue
            tag, fields = tokens[0], tokens[1:]
            if tag not in _FIELDS:
                raise ValueError(f"{path}, line {number}: unknown record {tag!r} "
                                 f"(known: {', '.join(_FIELDS)})")
            if len(fields) != _FIELDS[tag]:
                raise ValueError(f"{path}, line {number}: {tag} needs {_FIELDS[tag]} fields "
                                 f"after the tag, got {len(fields)} (truncated or malformed)")
            nid = 1 if tag.startswith("VERTEX") else 2
            try:
                keys = [int(f) for f in fields[:nid]]
                values = [float(f) for f in fields[nid:]]
            except ValueError:
                raise ValueError(f"{path}, line {number}: {tag} has a field that is not a "
                                 f"number: {line.strip()!r}") from None
            if not np.all(np.isfinite(values)):
                raise ValueError(f"{path}, line {number}: {tag} has a NaN or infinite field")
            for store, item in zip(rows[tag], (keys, values, number)):
                store.append(item)

    def stacked(tag):
        keys, values, lines = rows[tag]
        nid = 1 if tag.startswith("VERTEX") else 2
        return (np.array(keys, dtype=np.int64).reshape(-1, nid),
                np.array(values).reshape(len(lines), _FIELDS[tag] - nid),
                np.array(lines, dtype=np.int64))

    # vertices
    vk, vv, vl, vp = [], [], [], []
    for tag, convert in (("VERTEX_SE3:QUAT", lambda v, l: _poses_quat(v, l, path)),
                         ("VERTEX3", lambda v, l: _poses_rpy(v))):
        k, v, l = stacked(tag)
        if len(l):
            vk.append(k[:, 0]), vl.append(l), vp.append(convert(v, l))
    # edges
    ek, et, eo, el = [], [], [], []
    for tag in ("EDGE_SE3:QUAT", "EDGE3"):
        k, v, l = stacked(tag)
        if not len(l):
            continue
        T = _poses_quat(v, l, path) if tag == "EDGE_SE3:QUAT" else _poses_rpy(v)
        M = np.zeros((len(l), 6, 6))
        M[:, *np.triu_indices(6)] = v[:, -21:]
        M = M + np.triu(M, 1).swapaxes(-1, -2)
        if tag == "EDGE3":
            M = _edge3_information(M, edge3_rotation_first)
        ek.append(k), et.append(T), eo.append(M), el.append(l)
    if not el:
        raise ValueError(f"{path}: no edges")
    order = np.argsort(np.concatenate(el), kind="stable")   # edges in the file's order
    keys, lines = np.concatenate(ek)[order], np.concatenate(el)[order]
    T, Omega = np.concatenate(et)[order], np.concatenate(eo)[order]
    loops = keys[:, 0] == keys[:, 1]
    if loops.any():
        k = int(np.flatnonzero(loops)[0])
        raise ValueError(f"{path}, line {lines[k]}: edge from vertex {keys[k, 0]} to itself")
    bad = _not_positive_definite(Omega)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        eig = np.round(np.linalg.eigvalsh(0.5 * (Omega[k] + Omega[k].T)), 6).tolist()
        raise ValueError(f"{path}, line {lines[k]}: the information matrix is not positive "
                         f"definite (eigenvalues {eig})")
    if vl:
        order = np.argsort(np.concatenate(vl), kind="stable")
        ids, vlines = np.concatenate(vk)[order], np.concatenate(vl)[order]
        poses = np.concatenate(vp)[order]
        uniq, first, count = np.unique(ids, return_index=True, return_counts=True)
        if (count > 1).any():
            k = int(uniq[count > 1][0])
            where = vlines[ids == k]
            raise ValueError(f"{path}, line {where[1]}: vertex {k} appears twice (first on "
                             f"line {where[0]})")
        missing = ~np.isin(keys, ids)
        if missing.any():
            m = int(np.flatnonzero(missing.any(axis=1))[0])
            k = int(keys[m][missing[m]][0])
            raise ValueError(f"{path}, line {lines[m]}: edge {keys[m, 0]} -> {keys[m, 1]} "
                             f"refers to vertex {k}, which the file does not have")
    else:
        ids = np.unique(keys)
        poses = _odometry(ids, keys, T, path)
    by_id = np.argsort(ids, kind="stable")
    i, j = by_id[np.searchsorted(ids[by_id], keys)].T          # positions in .poses
    return PoseGraph(poses, ids, list(zip(i, j, T, Omega)))


def _odometry(ids, keys, T, path):
    """Compose the edges between consecutive ids: ``X_b = X_a T_ab`` (or ``X_a T_ba^-1``)."""
    between = {}
    for (a, b), T_ab in zip(keys.tolist(), T):
        between.setdefault((a, b), T_ab)
    poses = [np.eye(4)]
    for a, b in zip(ids[:-1].tolist(), ids[1:].tolist()):
        if (a, b) in between:
            step = between[(a, b)]
        elif (b, a) in between:
            step = se3.inverse(between[(b, a)])
        else:
            raise ValueError(f"{path}: the file has no vertices and no edge between the "
                             f"consecutive ids {a} and {b}, so there is no odometry chain")
        poses.append(poses[-1] @ step)
    return np.stack(poses)


# ---------------------------------------------------------------------------------------------
# Residuals and Jacobians


def edge_error(T_ij, X_i, X_j):
    """``e = Log(T_ij^-1 X_i^-1 X_j)``, (rho, phi); batched. (..., 4, 4) x 3 -> (..., 6)."""
    return se3.log(se3.inverse(T_ij) @ se3.inverse(X_i) @ X_j)


def edge_jacobians(T_ij, X_i, X_j):
    """``(e, A_i, A_j)``: the edge error and its Jacobians for right perturbations
    ``X_i Exp(d_i)``, ``X_j Exp(d_j)``::

        A_i = -J_r^-1(e) Ad_{D^-1},   A_j = J_r^-1(e),   D = X_i^-1 X_j

    (module docstring; Gallo 2022, Table 1 rows 3-6 and 17-20). Batched: (..., 6), (..., 6, 6)
    and (..., 6, 6).
    """
    D = se3.inverse(X_i) @ X_j
    e = se3.log(se3.inverse(T_ij) @ D)
    A_j = se3.jac_right_inv(e)
    A_i = -A_j @ se3.adjoint(se3.inverse(D))
    return e, A_i, A_j


def errors(graph, poses=None):
    """The edge errors ``e_ij`` (M, 6) at ``poses`` (default ``graph.poses``)."""
    X = graph.poses if poses is None else _poses(graph, poses)
    return edge_error(graph.T, X[graph.i], X[graph.j])


def cost(graph, poses=None):
    """``1/2 sum_ij e_ij^T Omega_ij e_ij`` at ``poses`` (default ``graph.poses``)."""
    e = errors(graph, poses)
    return 0.5 * float(np.einsum("mi,mij,mj->", e, graph.Omega, e))


def _poses(graph, poses):
    X = _check.pose(_check.array(poses, "poses", (4, 4)), "poses")
    if X.shape != graph.poses.shape:
        raise ValueError(f"poses must have shape {graph.poses.shape}, got {X.shape}")
    return X


# ---------------------------------------------------------------------------------------------
# Sparse normal equations


class _Pattern:
    """Where each entry of the edge blocks lands in the CSC matrix of ``H`` (pose 0 removed).

    Computed once per graph: each iteration then sums the block entries into the CSC data with
    one ``bincount`` instead of building and sorting a COO matrix.
    """

    def __init__(self, graph):
        n = 6 * (len(graph) - 1)
        bi, bj = graph.i - 1, graph.j - 1               # variable block of each vertex
        rows_b = np.stack([bi, bi, bj, bj], axis=1)     # blocks ii, ij, ji, jj
        cols_b = np.stack([bi, bj, bi, bj], axis=1)
        r = 6 * rows_b[:, :, None, None] + np.arange(6)[:, None]
        c = 6 * cols_b[:, :, None, None] + np.arange(6)[None, :]
        r, c = np.broadcast_arrays(r, c)
        keep = (r >= 0) & (c >= 0)                      # entries of the fixed pose 0 drop out
        self.keep = keep.reshape(-1)
        r, c = r.reshape(-1)[self.keep], c.reshape(-1)[self.keep]
        keys = np.unique(c * n + r)                     # column-major order: CSC order
        self.position = np.searchsorted(keys, c * n + r)
        self.indices = (keys % n).astype(np.int32)
        cols = keys // n
        self.indptr = np.searchsorted(cols, np.arange(n + 1)).astype(np.int32)
        self.n, self.nnz = n, len(keys)
        g = np.stack([bi, bj], axis=1)[:, :, None] * 6 + np.arange(6)
        self.grad_keep = (g >= 0).reshape(-1)
        self.grad_index = g.reshape(-1)[self.grad_keep]

    def matrix(self, blocks):
        data = np.bincount(self.position, weights=blocks.reshape(-1)[self.keep],
                           minlength=self.nnz)
        return sparse.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def vector(self, parts):
        return np.bincount(self.grad_index, weights=parts.reshape(-1)[self.grad_keep],
                           minlength=self.n)


def _pattern(graph):
    p = getattr(graph, "_pattern", None)
    if p is None:
        p = graph._pattern = _Pattern(graph)
    return p


def normal_equations(graph, poses=None):
    """``(H, g, c)`` of the Gauss-Newton step at ``poses``, pose 0 held fixed::

        H = sum_ij A^T Omega_ij A,   g = sum_ij A^T Omega_ij e_ij,   c = 1/2 sum e^T Omega e

    with ``A = [.. A_i .. A_j ..]`` the Jacobian of ``e_ij`` (:func:`edge_jacobians`). ``H`` is
    a scipy.sparse CSC matrix of size 6(N-1), ``g`` its right-hand side: the step solves
    ``H dx = -g`` (Gallo 2022, eq. (194) with the weights ``Omega``). Block ``k - 1`` of ``dx``
    belongs to pose ``k``.
    """
    X = graph.poses if poses is None else _poses(graph, poses)
    if len(graph) < 2:
        raise ValueError("a pose graph with one pose has nothing to optimise")
    e, A_i, A_j = edge_jacobians(graph.T, X[graph.i], X[graph.j])
    We = np.einsum("mab,mb->ma", graph.Omega, e)
    OA_i, OA_j = graph.Omega @ A_i, graph.Omega @ A_j
    At_i, At_j = np.swapaxes(A_i, -1, -2), np.swapaxes(A_j, -1, -2)
    H_ij = At_i @ OA_j
    blocks = np.stack([At_i @ OA_i, H_ij, np.swapaxes(H_ij, -1, -2), At_j @ OA_j], axis=1)
    parts = np.stack([np.einsum("mab,mb->ma", At_i, We),
                      np.einsum("mab,mb->ma", At_j, We)], axis=1)
    p = _pattern(graph)
    c = 0.5 * float(np.einsum("ma,ma->", e, We))
    return p.matrix(blocks), p.vector(parts), c


def _solve(H, rhs):
    """SuperLU with a minimum-degree ordering of ``H + H^T`` and diagonal pivots: the
    factorisation of a symmetric positive definite matrix, without the column ordering for
    unsymmetric ones."""
    lu = splinalg.splu(H, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    return lu.solve(rhs)


def retract(poses, dx):
    """``X_k <- X_k Exp(dx_k)`` for the poses ``k >= 1`` (pose 0 fixed); ``dx`` (6(N-1),)."""
    X = np.array(poses, dtype=np.float64)
    X[1:] = X[1:] @ se3.exp(np.asarray(dx, dtype=np.float64).reshape(-1, 6))
    return X


def optimize(graph, method="lm", *, poses=None, max_iterations=100, rtol=1e-7,
             lambda0=1e-5, update="nielsen", damping="identity", max_lambda=1e10,
             history=None):
    """Minimise :func:`cost` from ``poses`` (default ``graph.poses``), pose 0 fixed.

    ``method="gn"``: Gauss-Newton, ``H dx = -g`` and ``X <- X Exp(dx)`` (Gallo 2022, eqs.
    (193)-(194) with the weights ``Omega``); it stops when the cost rises (as GTSAM's
    ``GaussNewtonOptimizer`` does) and returns that last iterate.

    ``method="lm"``: Levenberg-Marquardt, ``(H + lambda D) dx = -g`` with ``D = diag(H)``
    (``damping="marquardt"``, Marquardt's scaling) or ``D = I`` (``damping="identity"``, the
    default, Levenberg's and GTSAM's). A step that lowers the cost is taken, one that does not
    is refused and tried again with a larger ``lambda``: towards Gauss-Newton while the cost
    falls, towards the scaled gradient (the "diagonal approximation" of Gallo 2022, end of
    section 3.2) while it rises. ``update="nielsen"``: after a taken step
    ``lambda *= max(1/3, 1 - (2 rho - 1)^3)`` with ``rho`` the ratio of the actual to the
    predicted decrease, after a refused one ``lambda *= nu, nu *= 2`` (Madsen, Nielsen and
    Tingleff 2004, eq. 3.16); ``update="tenfold"``: divide or multiply by 10.

    Stops when an iteration lowers the cost by less than ``rtol`` of it, after
    ``max_iterations``, or when LM's ``lambda`` passes ``max_lambda``. ``history``, if a list,
    receives one dict for the start (iteration 0) and one per iteration: ``iteration``,
    ``cost``, ``lambda`` (None for GN), ``tries`` (factorisations), ``step`` (max |dx|) and
    ``seconds`` since the start. Returns the poses (N, 4, 4).
    """
    if method not in ("gn", "lm"):
        raise ValueError(f"method must be 'gn' or 'lm', got {method!r}")
    if damping not in ("marquardt", "identity"):
        raise ValueError(f"damping must be 'marquardt' or 'identity', got {damping!r}")
    if update not in ("nielsen", "tenfold"):
        raise ValueError(f"update must be 'nielsen' or 'tenfold', got {update!r}")
    X = graph.poses.copy() if poses is None else _poses(graph, poses).copy()
    start = time.perf_counter()
    lam, nu = (float(lambda0), 2.0) if method == "lm" else (None, None)
    log = history if history is not None else []
    c = cost(graph, X)
    log.append({"iteration": 0, "cost": c, "lambda": lam, "tries": 0, "step": 0.0,
                "seconds": time.perf_counter() - start})
    for k in range(1, max_iterations + 1):
        H, g, c = normal_equations(graph, X)
        tries, stop = 0, False
        if method == "gn":
            dx = _solve(H, -g)
            X_new = retract(X, dx)
            c_new, tries = cost(graph, X_new), 1
            X, stop = X_new, not c_new < c
        else:
            d = H.diagonal() if damping == "marquardt" else np.ones(H.shape[0])
            while True:
                tries += 1
                dx = _solve(H + sparse.diags(lam * d, format="csc"), -g)
                X_try = retract(X, dx)
                c_new = cost(graph, X_try)
                if c_new < c:
                    X = X_try
                    if update == "tenfold":
                        lam = lam / 10.0
                    else:
                        predicted = 0.5 * float(dx @ (lam * d * dx - g))
                        rho = (c - c_new) / predicted
                        lam, nu = lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 2.0
                    break
                if update == "tenfold":
                    lam = lam * 10.0
                else:
                    lam, nu = lam * nu, 2.0 * nu
                if lam > max_lambda:
                    c_new, stop = c, True
                    break
        log.append({"iteration": k, "cost": c_new, "lambda": lam, "tries": tries,
                    "step": float(np.abs(dx).max()), "seconds": time.perf_counter() - start})
        if stop or not (c - c_new > rtol * c):
            break
    return X
