"""Symbols and shape checks shared by the sympy counterparts of lielib.

Vectors are sympy column matrices, ``(n, 1)``; a list or a row is accepted and turned into a
column. Every symbol made here is real, so that ``conjugate`` and ``Abs`` stay out of the way.
"""

import sympy as sp

__all__ = ["vector", "matrix", "scalar", "as_vector", "as_square", "norm", "inverse"]

_XYZ = ("x", "y", "z")


def scalar(name, **assumptions):
    """A real sympy symbol (``positive=True`` and the like may be added)."""
    return sp.Symbol(name, real=True, **assumptions)


def vector(name, n=3):
    """Column of ``n`` real symbols: ``name_x, name_y, name_z`` for n = 3, else ``name_1..n``."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"vector {name!r}: n must be a positive int, got {n!r}")
    labels = _XYZ if n == 3 else [str(i + 1) for i in range(n)]
    return sp.Matrix([sp.Symbol(f"{name}_{s}", real=True) for s in labels])


def matrix(name, rows=3, cols=None):
    """``rows x cols`` matrix of real symbols ``name_{ij}`` (indices from 1)."""
    cols = rows if cols is None else cols
    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{name}_{i + 1}{j + 1}", real=True))


def as_vector(v, n, name):
    """``v`` as an ``(n, 1)`` sympy column; ``ValueError`` naming ``name`` otherwise."""
    m = sp.Matrix(v) if not isinstance(v, sp.MatrixBase) else v
    if m.shape == (1, n):
        m = m.T
    if m.shape != (n, 1):
        raise ValueError(f"{name} must be a {n}-vector (shape ({n}, 1) or ({n},)), got shape {m.shape}")
    return sp.Matrix(m)


def as_square(M, n, name):
    """``M`` as an ``(n, n)`` sympy matrix; ``ValueError`` naming ``name`` otherwise."""
    m = sp.Matrix(M) if not isinstance(M, sp.MatrixBase) else M
    if m.shape != (n, n):
        raise ValueError(f"{name} must be a {n}x{n} matrix, got shape {m.shape}")
    return sp.Matrix(m)


def norm(v):
    """Euclidean norm ``sqrt(v . v)`` of a column."""
    v = sp.Matrix(v)
    return sp.sqrt((v.T * v)[0, 0])


def inverse(M):
    """``adj(M) / det(M)``: no pivoting, so no zero tests on symbolic entries (sympy's default
    Gaussian elimination can spend minutes deciding whether a trigonometric pivot is zero)."""
    M = sp.Matrix(M)
    if M.rows != M.cols:
        raise ValueError(f"M must be square, got shape {M.shape}")
    return M.adjugate(method="berkowitz") / M.det(method="berkowitz")
