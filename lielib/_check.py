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
the batch, and the temporaries of a block live in a :class:`Work` buffer that later blocks and
calls reuse (fresh memory costs a page fault per 4 kB on first touch, more than the arithmetic).
"""

import threading
from math import isfinite, prod

import numpy as np

#: Batch elements per block in :func:`blocked` (at most; fewer when the arguments of a block
#: would take more than ``BLOCK_BYTES``, so that the passes over a block stay in cache).
BLOCK = 16384
BLOCK_BYTES = 1 << 20


def _finite(a):
    # A sum is finite only if every term is (NaN and inf propagate); a finite sum can still
    # overflow, so the elementwise test decides when the sum is not finite.
    return isfinite(np.add.reduce(a, axis=None)) or bool(np.isfinite(a).all())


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


def soa(a, k, ws, cyclic=None):
    """Copy of ``a`` (m, *obj), or (*obj) for an argument without batch dimension, as a
    contiguous "structure of arrays" (*obj, m) (m = 1 for the latter) in ``ws`` (a
    :class:`Work`): object entries first, batch last, so that numpy loops run along the batch.

    ``k`` is the number of object dimensions. With ``cyclic = i`` the rows i, i + 1 of the first
    object axis are repeated after its last row, so that for a 3-vector (or rows of a matrix)
    starting at row i the cyclic shifts ``v[j + 1]``, ``v[j + 2]`` are slices (cross products).
    """
    obj = a.shape[a.ndim - k:]
    rows = (obj[0] + (0 if cyclic is None else 2),) + obj[1:]
    if a.ndim > k:
        out = ws(*rows)
        np.copyto(out[:obj[0]], a.transpose(_LAST[k]))
    else:
        out = np.empty(rows + (1,))
        np.copyto(out[:obj[0]], a[..., None])
    if cyclic is not None:
        out[obj[0]:] = out[cyclic:cyclic + 2]
    return out


_LAST = {k: tuple(range(1, k + 1)) + (0,) for k in (1, 2)}   # batch axis 0 moved last


def norm2(v, ws):
    """Squared norms of the columns of ``v`` (3, m) (structure of arrays), in ``ws``."""
    sq = np.multiply(v[:3], v[:3], out=ws(3))
    out = np.add(sq[0], sq[1], out=ws())
    out += sq[2]
    return out


def dot(u, v, ws):
    """Dot products of the columns of ``u`` and ``v`` (3, m), in ``ws``."""
    p = np.multiply(u[:3], v[:3], out=ws(3))
    out = np.add(p[0], p[1], out=ws())
    out += p[2]
    return out


def cyclic(v, ws):
    """``v`` (3, m) extended to (5, m) by its first two rows, so that the cyclic shifts
    ``v[i + 1]`` and ``v[i + 2]`` are the slices ``[1:4]`` and ``[2:5]`` (cross products)."""
    out = ws(5)
    np.copyto(out[:3], v[:3])
    out[3:] = out[:2]
    return out


def cross(a, b, ws, out=None):
    """``a x b`` of columns, ``a`` and ``b`` cyclic (5, m) (see :func:`cyclic`) -> (3, m)."""
    out = np.multiply(a[1:4], b[2:5], out=ws(3) if out is None else out)
    out -= np.multiply(a[2:5], b[1:4], out=ws(3))
    return out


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


# ---------------------------------------------------------------------------------------------
# Blocked evaluation


class _Arena(threading.local):
    def __init__(self):
        self.buf = np.empty(0)
        self.busy = False


_ARENA = _Arena()


class Work:
    """Temporaries of one block: ``ws(*rows)`` is a float64 array of shape ``rows + (m,)``
    (``ws()``: shape (m,)) carved from a buffer of this thread that later blocks and calls
    reuse, so that a large batch does not map fresh memory for its temporaries every call.

    Use as ``with Work(m) as ws: ...``; the arrays must not be used after the ``with`` block.
    The buffer grows to the largest need and is kept (about 10 MB at ``BLOCK`` elements); a
    ``Work`` opened while another is open gets a buffer of its own.
    """

    __slots__ = ("m", "rows", "used", "shared")

    def __init__(self, m):
        self.m = m

    def __enter__(self):
        self.shared = not _ARENA.busy
        buf = _ARENA.buf if self.shared else np.empty(0)
        _ARENA.busy = True
        self.rows = buf[:buf.size // self.m * self.m].reshape(-1, self.m)
        self.used = 0
        return self

    def __exit__(self, *exc):
        if self.shared:
            _ARENA.busy = False

    def __call__(self, *shape):
        k = 1
        for r in shape:
            k *= r
        u = self.used
        if u + k > len(self.rows):
            self._grow(k)
            u = 0
        self.used = u + k
        if not shape:
            return self.rows[u]
        v = self.rows[u:u + k]
        return v if len(shape) == 1 else v.reshape(shape + (self.m,))

    def _grow(self, k):
        # A new, larger buffer; the arrays handed out so far keep the old one alive.
        size = max(2 * self.rows.size, (k + 64) * self.m, 1 << 16)
        buf = np.empty(size)
        if self.shared:
            _ARENA.buf = buf
        self.rows = buf[:size // self.m * self.m].reshape(-1, self.m)


class Fresh:
    """The interface of :class:`Work` with newly allocated arrays: ``Fresh(shape)(*rows)`` is
    ``np.empty(rows + shape)`` (for the same formulas outside blocks)."""

    __slots__ = ("shape",)

    def __init__(self, shape):
        self.shape = shape if isinstance(shape, tuple) else (shape,)

    def __call__(self, *rows):
        return np.empty(rows + self.shape)


def blocked(kernel, arrays, trailing, out_trailing, validate, finite=()):
    """Evaluate ``kernel`` over the broadcast batch of ``arrays`` in blocks (see ``BLOCK``).

    ``arrays`` are float64 arrays with object shapes ``trailing``; the result has shape
    ``batch + out_trailing``. ``kernel(*blocks, out, check, ws)`` gets each argument either as a
    block (m, *obj) or, when the argument has no batch elements of its own, whole (*obj), and a
    :class:`Work` ``ws`` for its temporaries; it writes ``out`` (m, *out_trailing) and returns
    True, or, with ``check`` set, may return False when its fast test does not accept the
    block. Then ``validate()``, the full validation of all arguments in order, runs once: it
    raises on bad input, and otherwise the remaining blocks are computed with ``check`` unset.
    ``validate()`` also runs first when a shape is wrong or an argument listed in ``finite``
    (indices) has NaN or inf entries, and for an empty batch.
    """
    batches = []
    for a, t in zip(arrays, trailing):
        k = a.ndim - len(t)
        if k < 0 or a.shape[k:] != t:
            validate()
        batches.append(a.shape[:k])
    for i in finite:
        if not _finite(arrays[i]):
            validate()
    batch = batches[0] if len(batches) == 1 else np.broadcast_shapes(*batches)
    out = np.empty(batch + out_trailing)
    n = prod(batch)
    if n == 0:
        validate()
        return out
    flat, whole = [], []
    for a, b, t in zip(arrays, batches, trailing):
        w = b != batch and prod(b) == 1
        whole.append(w)
        if w:
            flat.append(a.reshape(t))
        elif b != batch:
            flat.append(np.broadcast_to(a, batch + t).reshape((n,) + t))
        else:
            flat.append(a.reshape((n,) + t) if len(b) != 1 else a)
    of = out.reshape((n,) + out_trailing) if len(batch) != 1 else out
    size = max(BLOCK // 4, min(BLOCK, BLOCK_BYTES // (8 * sum(prod(t) for t in trailing))))
    check = True
    for s in range(0, n, size):
        e = min(s + size, n)
        args = [a if w else a[s:e] for a, w in zip(flat, whole)] if n > size or any(whole) \
            else flat
        with Work(e - s) as ws:
            ok = kernel(*args, out=of[s:e] if n > size else of, check=check, ws=ws)
        if not ok:
            validate()
            check = False
            with Work(e - s) as ws:
                kernel(*args, out=of[s:e], check=False, ws=ws)
    return out
