"""Input validation shared by every lielib module.

Each helper returns a float64 array and raises ``ValueError`` naming the argument, what is
wrong with it and the shape it got, so that a user's mistake is reported where it was made.
"""

import numpy as np


def array(x, name, trailing):
    """``x`` as a float64 array whose trailing dimensions are ``trailing`` and entries finite."""
    a = np.asarray(x, dtype=np.float64)
    trailing = tuple(trailing)
    if a.ndim < len(trailing) or a.shape[a.ndim - len(trailing):] != trailing:
        want = "(..., " + ", ".join(map(str, trailing)) + ")"
        raise ValueError(f"{name} must have shape {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf (shape {a.shape})")
    return a


def rotation(R, name="R", tol=1e-6):
    """``R`` as a (..., 3, 3) array of rotation matrices, within ``tol`` of orthonormal, det +1."""
    R = array(R, name, (3, 3))
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1), initial=0.0)
    det = np.linalg.det(R) if R.size else np.ones(R.shape[:-2])
    bad = (err > tol) | (np.abs(det - 1.0) > tol)
    if np.any(bad):
        raise ValueError(
            f"{name} is not a rotation matrix (max |R^T R - I| = {np.max(err):.3g}, "
            f"det = {np.ravel(det)[np.argmax(np.ravel(bad))]:.6g}, tol {tol:g}; shape {R.shape}); "
            "project it with lielib.so3.renormalize first"
        )
    return R


def pose(T, name="T", tol=1e-6):
    """``T`` as a (..., 4, 4) array of rigid transforms: rotation block, bottom row (0, 0, 0, 1)."""
    T = array(T, name, (4, 4))
    rotation(T[..., :3, :3], f"{name}[..., :3, :3]", tol)
    if np.any(np.abs(T[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])) > tol):
        raise ValueError(f"{name} must have bottom row (0, 0, 0, 1) (shape {T.shape})")
    return T


def unit(q, name, n, tol=1e-6):
    """``q`` as a (..., n) array of unit vectors (unit quaternions when n == 4)."""
    q = array(q, name, (n,))
    norm = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(norm - 1.0) > tol):
        raise ValueError(
            f"{name} must have unit norm (norms between {norm.min():.6g} and {norm.max():.6g}, "
            f"tol {tol:g}; shape {q.shape}); normalize it first"
        )
    return q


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
