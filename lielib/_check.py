"""Input validation shared by every lielib module, and the blocked evaluation of large batches.

Each validator returns a float64 array and raises ``ValueError`` naming the argument, what is
wrong with it and the shape it got, so that a user's mistake is reported where it was made.

Speed. On a large batch the checks would cost as much as the operations they guard, so each
has two parts: a fast test that can only *accept* (a few passes over the batch and one global
maximum; NaN and inf fail it) and the full test that decides and writes the message, run only
when the fast one did not accept. The fast rotation test is a sufficient condition for the full
one (see :func:`rotation_bound`), so the two never disagree on what they accept.

The hot functions of so3, se3 and quaternion run through :func:`blocked`: the batch is cut into
blocks of ``BLOCK`` elements, each block is copied into a "structure of arrays" (object entries
first, batch last, contiguous: see :func:`soa`) so that every numpy call is one long loop over
the batch, and the temporaries of a block stay in cache.
"""

from math import prod

import numpy as np

#: Batch elements per block in :func:`blocked` (the temporaries of one block fit in cache).
BLOCK = 8192


def _finite(a):
    # A sum is finite only if every term is (NaN and inf propagate); a finite sum can still
    # overflow, so the elementwise test decides when the sum is not finite.
    return bool(np.isfinite(np.sum(a))) or bool(np.isfinite(a).all())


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


def soa(a, k, cyclic=None):
    """Copy of ``a`` (m, *obj), or (*obj) for an argument without batch dimension, as a
    contiguous "structure of arrays" (*obj, m) (m = 1 for the latter): object entries first,
    batch last, so that numpy loops run along the batch.

    ``k`` is the number of object dimensions. With ``cyclic = i`` the rows i, i + 1 of the first
    object axis are repeated after its last row, so that for a 3-vector (or rows of a matrix)
    starting at row i the cyclic shifts ``v[j + 1]``, ``v[j + 2]`` are slices (cross products).
    """
    batch = a.ndim > k
    obj = a.shape[a.ndim - k:]
    extra = 0 if cyclic is None else 2
    out = np.empty((obj[0] + extra,) + obj[1:] + (a.shape[0] if batch else 1,))
    np.copyto(out[:obj[0]], np.moveaxis(a, 0, -1) if batch else a[..., None])
    if extra:
        out[obj[0]:] = out[cyclic:cyclic + 2]
    return out


def rotation_bound(S, E):
    """Fast test of rotations in structure-of-arrays form.

    ``S`` is (5, k, m) with ``S[i, j] = R_ij`` for i < 3 and rows 3, 4 repeating rows 0, 1
    (:func:`soa` with ``cyclic=0``), k >= 3. Writes into ``E`` (6, m) the residuals
    ``c0.c0 - 1``, ``c1.c1 - 1``, ``c0.c1`` and ``c0 x c1 - c2`` of the columns ``c_j``. Their
    largest magnitude ``e`` bounds the full test: c0, c1 are orthonormal to within e and
    ``c2 = c0 x c1 + d`` with ``|d_i| <= e``, so ``max |R^T R - I| <= 5.5 e + 7.5 e^2`` and
    ``|det R - 1| <= 3.8 e + 2.8 e^2``: ``e <= tol / 8`` implies the full test passes (tol <= 1).
    """
    sq = np.square(S[:3, :2])                        # (3, 2, m): squares of c0 and c1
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


def rotation_accepts(S, tol):
    """Fast test of the rotations in ``S`` (:func:`rotation_bound`) against ``tol``."""
    return accepts(rotation_bound(S, np.empty((6,) + S.shape[2:])), fast_tol(tol))


def pose_soa(T):
    """Structure of arrays (5, 4, m) of the first three rows of poses ``T`` (m, 4, 4) or (4, 4),
    rows 3, 4 repeating rows 0, 1 (as :func:`rotation_bound` wants them)."""
    return soa(T[..., :3, :], 2, cyclic=0)


def pose_accepts(T, S, tol):
    """Fast test of poses ``T`` (m, 4, 4) or (4, 4) with ``S = pose_soa(T)``: the rotation test
    of :func:`rotation_bound`, the bottom row minus (0, 0, 0, 1) and ``0 (t_x + t_y + t_z)``
    (NaN unless the translation is finite), all within ``fast_tol(tol)`` (stricter than the
    full test on the bottom row)."""
    E = np.empty((11,) + S.shape[2:])
    rotation_bound(S, E[:6])
    np.subtract(np.moveaxis(T[..., 3, :], -1, 0) if T.ndim == 3 else T[3, :, None], _E4,
                out=E[6:10])
    np.add(S[0, 3], S[1, 3], out=E[10])
    E[10] += S[2, 3]
    E[10] *= 0.0
    return accepts(E, fast_tol(tol))


_E4 = np.array([0.0, 0.0, 0.0, 1.0])[:, None]


def rotation(R, name="R", tol=1e-6):
    """``R`` as a (..., 3, 3) array of rotation matrices, within ``tol`` of orthonormal, det +1."""
    R = np.asarray(R, dtype=np.float64)
    if _fits(R, (3, 3)) and _all_blocks(lambda Rb: rotation_accepts(soa(Rb, 2, cyclic=0), tol),
                                        R, (3, 3)):
        return R
    return rotation_exact(R, name, tol)


def pose(T, name="T", tol=1e-6):
    """``T`` as a (..., 4, 4) array of rigid transforms: rotation block, bottom row (0, 0, 0, 1)."""
    T = np.asarray(T, dtype=np.float64)
    if _fits(T, (4, 4)) and _all_blocks(lambda Tb: pose_accepts(Tb, pose_soa(Tb), tol), T, (4, 4)):
        return T
    return pose_exact(T, name, tol)


def _all_blocks(test, a, trailing):
    # True when `test` accepts every block of BLOCK batch elements of `a` (and `a` is not empty).
    n = prod(a.shape[:a.ndim - len(trailing)])
    if n == 0:
        return False
    flat = a.reshape((n,) + tuple(trailing))
    return all(test(flat[s:s + BLOCK]) for s in range(0, n, BLOCK))


# ---------------------------------------------------------------------------------------------
# Unit vectors and covariances


def unit(q, name, n, tol=1e-6):
    """``q`` as a (..., n) array of unit vectors (unit quaternions when n == 4)."""
    q = np.asarray(q, dtype=np.float64)
    if _fits(q, (n,)) and q.size:
        # Fast test on the squared norms: |norm - 1| <= tol iff (1 - tol)^2 <= norm^2 <= (1 + tol)^2.
        n2 = np.einsum("...i,...i->...", q, q)
        if bool(n2.min() >= (1.0 - tol) ** 2) and bool(n2.max() <= (1.0 + tol) ** 2):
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
    """``((1 - tol)^2, (1 + tol)^2)``: the squared norms :func:`unit` accepts."""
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


# ---------------------------------------------------------------------------------------------
# Blocked evaluation


def blocked(kernel, arrays, trailing, out_trailing, validate, finite=(), zeros=False):
    """Evaluate ``kernel`` over the broadcast batch of ``arrays`` in blocks of ``BLOCK``.

    ``arrays`` are float64 arrays with object shapes ``trailing``; the result has shape
    ``batch + out_trailing``. ``kernel(*blocks, out, check)`` gets each argument either as a
    block (m, *obj) or, when the argument has no batch elements of its own, whole (*obj),
    writes ``out`` (m, *out_trailing) and returns True; with ``check`` set it may instead
    return False when its fast test does not accept the block. Then ``validate()``, the full
    validation of all arguments in order, runs once: it raises on bad input, and otherwise the
    remaining blocks are computed with ``check`` unset. ``validate()`` also runs first when a
    shape is wrong or an argument listed in ``finite`` (indices) has NaN or inf entries.
    ``zeros``: start from a zero-filled result instead of an uninitialized one.
    """
    if not all(_fits(a, t) for a, t in zip(arrays, trailing)) or not all(
            _finite(arrays[i]) for i in finite):
        validate()
    batches = [a.shape[:a.ndim - len(t)] for a, t in zip(arrays, trailing)]
    batch = np.broadcast_shapes(*batches)
    out = (np.zeros if zeros else np.empty)(batch + tuple(out_trailing))
    n = prod(batch)
    if n == 0:
        validate()
        return out
    flat = []
    for a, b, t in zip(arrays, batches, trailing):
        if b == batch:
            flat.append(a.reshape((n,) + tuple(t)))
        elif prod(b) == 1:
            flat.append(a.reshape(t))
        else:
            flat.append(np.broadcast_to(a, batch + tuple(t)).reshape((n,) + tuple(t)))
    whole = [a.ndim == len(t) for a, t in zip(flat, trailing)]
    of = out.reshape((n,) + tuple(out_trailing))
    check = True
    for s in range(0, n, BLOCK):
        block = slice(s, s + BLOCK)
        args = [a if w else a[block] for a, w in zip(flat, whole)]
        if not kernel(*args, out=of[block], check=check):
            validate()
            check = False
            kernel(*args, out=of[block], check=False)
    return out
