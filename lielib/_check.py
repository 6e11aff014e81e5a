"""Input validation shared by every lielib module.

Each validator returns a float64 array and raises ``ValueError`` naming the argument, what is
wrong with it and the shape it got, so that a user's mistake is reported where it was made.

Cheap first: a validator decides from a few passes over the batch (a sum that is finite only if
every entry is, one compiled pass that measures how far each matrix is from a rotation, a
maximum), and only when that fails does it spend time on locating the fault for the message.
"""

from math import isfinite

import numpy as np

from ._compiled import batched, formula


def _fits(a, trailing):
    return a.ndim >= len(trailing) and a.shape[a.ndim - len(trailing):] == tuple(trailing)


def _finite(a):
    # A sum is finite only if every term is (NaN and inf propagate); a finite sum can still
    # overflow, so the elementwise test decides when the sum is not finite.
    return isfinite(np.add.reduce(a, axis=None)) or bool(np.isfinite(a).all())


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


# -- rotations and poses -----------------------------------------------------------------------
@formula
def rotation_defects(R, out):
    """``out[0] = max |R^T R - I|``, ``out[1] = det R = c0 . (c1 x c2)`` (columns c_i)."""
    err = 0.0
    for i in range(3):
        for j in range(3):
            g = R[0, i] * R[0, j] + R[1, i] * R[1, j] + R[2, i] * R[2, j]
            err = max(err, abs(g - 1.0 if i == j else g))
    out[0] = err
    out[1] = (R[0, 0] * (R[1, 1] * R[2, 2] - R[2, 1] * R[1, 2])
              + R[1, 0] * (R[2, 1] * R[0, 2] - R[0, 1] * R[2, 2])
              + R[2, 0] * (R[0, 1] * R[1, 2] - R[1, 1] * R[0, 2]))


@batched("(3,3)->(2)")
def _rotation_defects(R, out):
    rotation_defects(R, out)


@batched("(4,4)->(3)")
def _pose_defects(T, out):
    rotation_defects(T[:3, :3], out)
    out[2] = max(abs(T[3, 0]), abs(T[3, 1]), abs(T[3, 2]), abs(T[3, 3] - 1.0))


def rotation_error(R):
    """``(max |R^T R - I|, det R)`` of each (..., 3, 3) matrix of finite float64 entries."""
    E = _rotation_defects(R)
    return E[..., 0], E[..., 1]


def _require_rotation(err, det, name, shape, tol):
    bad = np.abs(det - 1.0) > tol
    if err.max(initial=0.0) > tol or bad.any():
        bad |= err > tol
        raise ValueError(
            f"{name} is not a rotation matrix (max |R^T R - I| = {np.max(err):.3g}, "
            f"det = {np.ravel(det)[np.argmax(np.ravel(bad))]:.6g}, tol {tol:g}; shape {shape}); "
            "project it with lielib.so3.renormalize first")


def rotation(R, name="R", tol=1e-6):
    """``R`` as a (..., 3, 3) array of rotation matrices: ``max |R^T R - I| <= tol`` and
    ``|det R - 1| <= tol``."""
    R = array(R, name, (3, 3))
    _require_rotation(*rotation_error(R), name, R.shape, tol)
    return R


def pose(T, name="T", tol=1e-6):
    """``T`` as a (..., 4, 4) array of rigid transforms: rotation block (as :func:`rotation`)
    and bottom row (0, 0, 0, 1) within ``tol``, measured in one compiled pass."""
    T = array(T, name, (4, 4))
    E = _pose_defects(T)
    _require_rotation(E[..., 0], E[..., 1], f"{name}[..., :3, :3]", T[..., :3, :3].shape, tol)
    if E[..., 2].max(initial=0.0) > tol:
        raise ValueError(f"{name} must have bottom row (0, 0, 0, 1) (shape {T.shape})")
    return T


# -- unit vectors and covariances --------------------------------------------------------------
def unit(q, name, n, tol=1e-6):
    """``q`` as a (..., n) array of unit vectors (unit quaternions when n == 4)."""
    q = np.asarray(q, dtype=np.float64)
    if _fits(q, (n,)) and q.size:
        # Fast test on the squared norms: |norm - 1| <= tol iff (1 - tol)^2 <= norm^2 <=
        # (1 + tol)^2; NaN and inf fail it.
        n2 = np.einsum("...i,...i->...", q, q)
        lo, hi = (1.0 - tol) ** 2, (1.0 + tol) ** 2
        if bool(n2.min() >= lo) and bool(n2.max() <= hi):
            return q
    q = array(q, name, (n,))
    norm = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(norm - 1.0) > tol):
        raise ValueError(
            f"{name} must have unit norm (norms between {norm.min():.6g} and {norm.max():.6g}, "
            f"tol {tol:g}; shape {q.shape}); normalize it first")
    return q


def covariance(S, name, n, tol=1e-9):
    """``S`` as a (..., n, n) symmetric positive semi-definite matrix."""
    S = array(S, name, (n, n))
    scale = max(1.0, float(np.abs(S).max(initial=0.0)))
    if np.any(np.abs(S - np.swapaxes(S, -1, -2)) > tol * scale):
        raise ValueError(f"{name} must be symmetric (shape {S.shape})")
    lo = np.linalg.eigvalsh(S).min(initial=0.0) if S.size else 0.0
    if lo < -tol * scale:
        raise ValueError(f"{name} must be positive semi-definite (smallest eigenvalue {lo:.3g}; "
                         f"shape {S.shape})")
    return S
