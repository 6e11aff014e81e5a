"""Compiled formulas: how the numeric core of lielib runs at C speed and still reads as the book.

A formula is written once, for one element, in plain Python on scalars and small arrays
(``w[0]``, ``R[i, j] = ...``), and numba compiles it:

* :func:`formula` compiles a per-element function (numba ``njit``). It is callable from Python
  on scalars (the coefficients ``so3.sin_over_t(t)`` ...) and from other formulas, which
  inline it;
* :func:`batched` turns a per-element function ``f(*inputs, out)`` into a function of batches:
  a compiled loop over the leading dimensions (they broadcast, as a generalized ufunc's do)
  with ``f`` inlined, compiled on its first call, returning a new array ``batch + out_shape``.
  Arguments must already be float64 arrays of the right trailing shapes: validation happens
  in Python before (see :mod:`lielib._check`).

Cache. numba stores compiled code on disk (``cache=True``) and keys it on the mtime and size of
the function's own source file only: this file for the loops, which inline formulas of so3.py,
se3.py, ..., and se3.py for a formula of se3.py that inlines coefficients of so3.py. An edit of
so3.py alone would leave those stale. The cache therefore lives in a directory
named after a digest of the sources of every lielib module that uses this one
(:data:`CACHE_DIR`): any edit of them selects a fresh directory and everything recompiles. The
directory is ``lielib/__pycache__/numba-<digest>`` when the package directory is writable
(older digests there are removed), otherwise ``$NUMBA_CACHE_DIR/lielib-<digest>`` when that is
set, otherwise under the system's temporary directory.
"""

import hashlib
import os
import re
import shutil
import tempfile
import types
from pathlib import Path

import numba
import numpy as np
from numba.core import config

_PACKAGE = Path(__file__).resolve().parent
#: numba options of every compiled formula: IEEE division (no ZeroDivisionError checks).
OPTIONS = dict(error_model="numpy", cache=True)


def sources_digest():
    """Digest of the sources of the lielib modules that compile formulas (and of this one)."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.glob("*.py")):
        text = path.read_bytes()
        if path.name == "_compiled.py" or b"_compiled" in text:
            h.update(path.name.encode() + b"\0" + text)
    return h.hexdigest()[:16]


def _writable(directory):
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def _cache_dir():
    digest = sources_digest()
    local = _PACKAGE / "__pycache__"
    if _writable(local / f"numba-{digest}"):
        for old in local.glob("numba-*"):
            if old.name != f"numba-{digest}":
                shutil.rmtree(old, ignore_errors=True)
        return local / f"numba-{digest}"
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        tempfile.gettempdir(), f"lielib-numba-{os.getuid() if hasattr(os, 'getuid') else 0}")
    return Path(base) / f"lielib-{digest}"


#: Where the compiled formulas of this version of the sources are stored.
CACHE_DIR = _cache_dir()


class _CacheHere:
    # numba picks the cache directory of a function when it is decorated, from
    # config.CACHE_DIR (NUMBA_CACHE_DIR); point it at CACHE_DIR for lielib's functions only.
    def __enter__(self):
        self.saved = config.CACHE_DIR
        config.CACHE_DIR = str(CACHE_DIR)

    def __exit__(self, *exc):
        config.CACHE_DIR = self.saved


def formula(f):
    """``f`` compiled by numba (``njit``) for scalars and small arrays, cached in CACHE_DIR."""
    with _CacheHere():
        return numba.njit(**OPTIONS)(f)


def _layout(text):
    # "(3),(4, 4)->(3)" -> [(3,), (4, 4)], (3,)
    def cores(s):
        return [tuple(int(d) for d in c.split(",") if d) for c in re.findall(r"\(([^)]*)\)", s)]
    ins, outs = text.replace(" ", "").split("->")
    (out,) = cores(outs)
    return cores(ins), out


# The loop over a flat batch, one per number of inputs. Each batched formula gets its own copy
# (:func:`_loop`), in which ``KERNEL`` is that formula: numba then compiles the formula inline
# in the loop, with no per-element call of a generalized ufunc's wrapper (which costs as much
# as a Rodrigues formula itself).
def _loop1(a, out):
    for i in range(out.shape[0]):
        KERNEL(a[i], out[i])  # noqa: F821 (a global of each copy)


def _loop2(a, b, out):
    for i in range(out.shape[0]):
        KERNEL(a[i], b[i], out[i])  # noqa: F821


def _loop3(a, b, c, out):
    for i in range(out.shape[0]):
        KERNEL(a[i], b[i], c[i], out[i])  # noqa: F821


def _loop(kernel, nin, name):
    # numba's cache names its files after the qualname; a qualname of its own per formula keeps
    # the copies apart (their code objects are one and the same).
    code = (_loop1, _loop2, _loop3)[nin - 1].__code__
    loop = types.FunctionType(code, {"KERNEL": kernel, "range": range}, name)
    loop.__qualname__, loop.__module__ = f"loop.{name}", __name__
    with _CacheHere():
        return numba.njit(**OPTIONS)(loop)


def batched(layout):
    """Decorator: the per-element ``f(*inputs, out)`` as a function of batches (see module doc).

    ``layout`` gives the trailing shape of each input and of the output, e.g. ``"(3)->(3,3)"``
    or ``"(4,4),(3)->(3)"``; ``()`` is a scalar input. The output has at least one dimension.
    """
    return lambda f: Batched(f, layout)


class Batched:
    """A per-element function and the loop over a batch that calls it (see :func:`batched`).

    The leading dimensions of the inputs broadcast (``np.broadcast_to``) and are flattened to
    one, into C-contiguous arrays (a view when the input is one already, else a copy); numba
    compiles the loop on its first call, for float64 C arrays, and caches it.
    """

    def __init__(self, f, layout):
        self.cores, self.out = _layout(layout)
        # Inlined into its loop at numba's level: compiled once, there, and cached with it.
        with _CacheHere():
            self.kernel = numba.njit(inline="always", **OPTIONS)(f)
        self.loop = _loop(self.kernel, len(self.cores), f"{f.__module__}.{f.__name__}")
        self.__doc__, self.__name__ = f.__doc__, f.__name__

    def __call__(self, *arrays):
        arrays = [a if type(a) is np.ndarray else np.asarray(a) for a in arrays]
        shapes = [a.shape[:a.ndim - len(c)] for a, c in zip(arrays, self.cores)]
        # Most calls have one batch shape for all inputs: nothing to broadcast.
        same = all(s == shapes[0] for s in shapes)
        batch = shapes[0] if same else np.broadcast_shapes(*shapes)
        out = np.empty(batch + self.out)
        if out.size:
            # C-contiguous inputs only, so that each loop is compiled (and cached) for one
            # array layout: a view with other strides is copied, as numba would otherwise
            # compile the loop again for it.
            flat = [np.ascontiguousarray(
                        (a if same else np.broadcast_to(a, batch + c)).reshape((-1,) + c))
                    for a, c in zip(arrays, self.cores)]
            self.loop(*flat, out.reshape((-1,) + self.out))
        return out
