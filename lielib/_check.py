"""Input validation shared by every lielib module.

Each validator returns a float64 array and raises ``ValueError`` naming the argument, what is
wrong with it and the shape it got, so that a user's mistake is reported where it was made.

Speed. On a large batch the checks would cost as much as the operations they guard, so each
has two parts: a fast test that can only *accept* (a few passes over the batch and one global
maximum; NaN and inf fail it) and the full test that decides and writes the message, run only
when the fast one did not accept. The fast rotation test is a sufficient condition for the full
one (see :func:`rotation_bound`), so the two never disagree on what they accept. The rotation
and pose checks run through :func:`lielib._kernels.blocked` (this module imports the blocked
evaluation engine from :mod:`lielib._kernels`, never the other way round).
"""

import numpy as np

from ._kernels import Fresh, _finite, blocked, soa


def _fits(a, trailing):
    return a.ndim >= len(trailing) and a.shape[a.ndim - len(trailing):] == tuple(trailing)


def array(x, name, trailing):
    """``x`` as a float64 array whose trailing dimensions are ``trailing`` and entries finite."""
    a = np.asarray(x, dtype=np.float64)
    trailing = tuple(trailing)
    if not _fits(a, trailing):
        want = "(..., " + ", ".join(map(str, trailing)) + ")"
        raise ValueError(f"{name} must have shape {want}, got shape {a.shape}")
    if not _finite(a):
        raise ValueError(f"{name} contains NaN or inf (shape {a.shape})")
    return a


# ---------------------------------------------------------------------------------------------
# Rotations and poses


def rotation_error(R):
    """``(max |R^T R - I|, det R)`` of each (..., 3, 3) matrix; NaN where entries are not finite.

    The determinant is the triple product ``c0 . (c1 x c2)`` of the columns.
    """
    G = np.swapaxes(R, -1, -2) @ R
    err = np.abs(G - np.eye(3)).max(axis=(-2, -1), initial=0.0)
    c0, c1, c2 = R[..., :, 0], R[..., :, 1], R[..., :, 2]
    det = np.sum(c0 * np.cross(c1, c2), axis=-1)
    return err, det


def rotation_exact(R, name="R", tol=1e-6):
    """The full test behind :func:`rotation`: raises unless every matrix has
    ``max |R^T R - I| <= tol`` and ``|det R - 1| <= tol``."""
    R = array(R, name, (3, 3))
    err, det = rotation_error(R)
    bad = (err > tol) | (np.abs(det - 1.0) > tol)
    if np.any(bad):
        raise ValueError(
            f"{name} is not a rotation matrix (max |R^T R - I| = {np.max(err):.3g}, "
            f"det = {np.ravel(det)[np.argmax(np.ravel(bad))]:.6g}, tol {tol:g}; shape {R.shape}); "
            "project it with lielib.so3.renormalize first"
        )
    return R


def pose_exact(T, name="T", tol=1e-6):
    """The full test behind :func:`pose`: finite, rotation block (:func:`rotation_exact`), bottom
    row (0, 0, 0, 1) within ``tol``."""
    T = array(T, name, (4, 4))
    rotation_exact(T[..., :3, :3], f"{name}[..., :3, :3]", tol)
    if np.any(np.abs(T[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])) > tol):
        raise ValueError(f"{name} must have bottom row (0, 0, 0, 1) (shape {T.shape})")
    return T


def rotation_bound(S, E, ws):
    """Fast test of rotations in structure-of-arrays form.

    ``S`` is (5, k, m) with ``S[i, j] = R_ij`` for i < 3 and rows 3, 4 repeating rows 0, 1
    (:func:`soa` with ``cyclic=0``), k >= 3. Writes into ``E`` (6, m) the residuals
    ``c0.c0 - 1``, ``c1.c1 - 1``, ``c0.c1`` and ``c0 x c1 - c2`` of the columns ``c_j``. Their
    largest magnitude ``e`` bounds the full test: c0, c1 are orthonormal to within e and
    ``c2 = c0 x c1 + d`` with ``|d_i| <= e``, so ``max |R^T R - I| <= 5.5 e + 7.5 e^2`` and
    ``|det R - 1| <= 3.8 e + 2.8 e^2``: ``e <= tol / 8`` implies the full test passes (tol <= 1).
    """
    sq = np.multiply(S[:3, :2], S[:3, :2], out=ws(3, 2))        # squares of c0 and c1
    np.add(sq[0], sq[1], out=E[:2])
    E[:2] += sq[2]
    E[:2] -= 1.0
    p = np.multiply(S[:3, 0], S[:3, 1], out=sq[:, 0])
    np.add(p[0], p[1], out=E[2])
    E[2] += p[2]
    # (c0 x c1)_i = c0_{i+1} c1_{i+2} - c0_{i+2} c1_{i+1}
    np.multiply(S[1:4, 0], S[2:5, 1], out=E[3:6])
    E[3:6] -= np.multiply(S[2:5, 0], S[1:4, 1], out=sq[:, 0])
    E[3:6] -= S[:3, 2]
    return E


def accepts(E, tol):
    """True when every entry of ``E`` lies within ``tol`` of 0 (False for NaN and inf)."""
    return E.size == 0 or (bool(E.max() <= tol) and bool(E.min() >= -tol))


def fast_tol(tol):
    """Threshold of the fast tests for a full-test tolerance ``tol`` (see :func:`rotation_bound`);
    0, i.e. the full test decides, where the bound does not apply."""
    return tol / 8.0 if 0.0 < tol <= 1.0 else 0.0


def rotation_accepts(S, tol, ws):
    """Fast test of the rotations in ``S`` (:func:`rotation_bound`) against ``tol``."""
    return accepts(rotation_bound(S, ws(6), ws), fast_tol(tol))


def pose_soa(T, ws):
    """Structure of arrays (5, 4, m) of the first three rows of poses ``T`` (m, 4, 4) or (4, 4),
    rows 3, 4 repeating rows 0, 1 (as :func:`rotation_bound` wants them)."""
    return soa(T[..., :3, :], 2, ws, cyclic=0)


def pose_accepts(T, S, tol, ws):
    """Fast test of poses ``T`` (m, 4, 4) or (4, 4) with ``S = pose_soa(T, ws)``: the rotation
    test of :func:`rotation_bound`, the bottom row minus (0, 0, 0, 1) and ``0 (t_x + t_y + t_z)``
    (NaN unless the translation is finite), all within ``fast_tol(tol)`` (stricter than the
    full test on the bottom row)."""
    if T.ndim == 2:
        ws = Fresh(1)
    E = ws(11)
    rotation_bound(S, E[:6], ws)
    np.subtract(T[:, 3, :].T if T.ndim == 3 else T[3, :, None], _E4, out=E[6:10])
    np.add(S[0, 3], S[1, 3], out=E[10])
    E[10] += S[2, 3]
    E[10] *= 0.0
    return accepts(E, fast_tol(tol))


_E4 = np.array([0.0, 0.0, 0.0, 1.0])[:, None]


def rotation(R, name="R", tol=1e-6):
    """``R`` as a (..., 3, 3) array of rotation matrices, within ``tol`` of orthonormal, det +1."""
    R = np.asarray(R, dtype=np.float64)

    def kernel(Rb, out, check, ws):
        return not check or rotation_accepts(soa(Rb, 2, ws, cyclic=0), tol, ws)

    blocked(kernel, (R,), ((3, 3),), (), lambda: rotation_exact(R, name, tol))
    return R


def pose(T, name="T", tol=1e-6):
    """``T`` as a (..., 4, 4) array of rigid transforms: rotation block, bottom row (0, 0, 0, 1)."""
    T = np.asarray(T, dtype=np.float64)

    def kernel(Tb, out, check, ws):
        return not check or pose_accepts(Tb, pose_soa(Tb, ws), tol, ws)

    blocked(kernel, (T,), ((4, 4),), (), lambda: pose_exact(T, name, tol))
    return T


# ---------------------------------------------------------------------------------------------
# Unit vectors and covariances


def unit(q, name, n, tol=1e-6):
    """``q`` as a (..., n) array of unit vectors (unit quaternions when n == 4)."""
    q = np.asarray(q, dtype=np.float64)
    if _fits(q, (n,)) and q.size:
        # Fast test on the squared norms (see unit_bounds); NaN and inf fail it.
        n2 = np.einsum("...i,...i->...", q, q)
        lo, hi = unit_bounds(tol)
        if bool(n2.min() >= lo) and bool(n2.max() <= hi):
            return q
    q = array(q, name, (n,))
    norm = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(norm - 1.0) > tol):
        raise ValueError(
            f"{name} must have unit norm (norms between {norm.min():.6g} and {norm.max():.6g}, "
            f"tol {tol:g}; shape {q.shape}); normalize it first"
        )
    return q


def unit_bounds(tol=1e-6):
    """``((1 - tol)^2, (1 + tol)^2)``: ``|norm - 1| <= tol`` iff the squared norm lies between."""
    return (1.0 - tol) ** 2, (1.0 + tol) ** 2


def covariance(S, name, n, tol=1e-9):
    """``S`` as a (..., n, n) symmetric positive semi-definite matrix."""
    S = array(S, name, (n, n))
    scale = max(1.0, float(np.abs(S).max(initial=0.0)))
    if np.any(np.abs(S - np.swapaxes(S, -1, -2)) > tol * scale):
        raise ValueError(f"{name} must be symmetric (shape {S.shape})")
    lo = np.linalg.eigvalsh(S).min(initial=0.0) if S.size else 0.0
    if lo < -tol * scale:
        raise ValueError(
            f"{name} must be positive semi-definite (smallest eigenvalue {lo:.3g}; shape {S.shape})"
        )
    return S
