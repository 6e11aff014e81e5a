"""Blocked evaluation of large batches: the performance engine of so3, se3 and quaternion.

The hot functions of so3, se3 and quaternion (and the rotation and pose checks of
:mod:`lielib._check`) run through :func:`blocked`: the batch is cut into blocks of ``BLOCK``
elements, each block is copied into a "structure of arrays" (object entries first, batch last,
contiguous: see :func:`soa`) so that every numpy call is one long loop over the batch, and the
temporaries of a block live in a :class:`Work` buffer that later blocks and calls reuse (fresh
memory costs a page fault per 4 kB on first touch, more than the arithmetic).

This module does not import :mod:`lielib._check`: the dependency is one-way, ``_check``
imports :func:`blocked`, :func:`soa`, :class:`Fresh` and ``_finite`` from here.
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
