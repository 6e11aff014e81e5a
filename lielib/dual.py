"""Dual numbers a + eps b with eps^2 = 0, batched over numpy arrays.

Convention: ``Dual(re, du)`` holds two float64 arrays that broadcast against each other; every
operation works element by element, so a ``Dual`` of shape (..., 4) is four dual numbers (a dual
quaternion's coordinates), not one object. The rule behind every function here is the dual-number
Taylor expansion ``f(a + eps b) = f(a) + eps b f'(a)``, Gallo (2022) eq. (341), exposed as
:func:`apply`; Yu et al. (2023) eq. (3) and Gallo eqs. (397)-(398) are its instances for the
sine and cosine of a dual angle theta + eps h.
"""

import numpy as np

from . import _check

__all__ = ["Dual", "apply", "sqrt", "sin", "cos", "tan", "arctan2", "exp", "log", "derivative",
           "dot", "cross"]


def _as_dual(x, name="x"):
    return x if isinstance(x, Dual) else Dual(x, 0.0, name=name)


def _positive(x, what):
    x = _as_dual(x)
    if np.any(x.re <= 0):
        raise ValueError(f"{what}: real part must be > 0 (shape {x.shape})")
    return x


def _vectors(what, a, b):
    a, b = _as_dual(a, "a"), _as_dual(b, "b")
    for name, v in (("a", a), ("b", b)):
        if v.ndim < 1 or v.shape[-1] != 3:
            raise ValueError(f"{what}: {name} must be a dual 3-vector (..., 3), "
                             f"got shape {v.shape}")
    return a, b


class Dual:
    """Dual number (array) ``re + eps du`` with ``eps**2 == 0``; Gallo (2022) sec. 6.5.1. ``re``
    and ``du`` are float64 arrays broadcast to one shape. Supports ``+ - * /``, unary
    ``-``, ``** p`` for real p, indexing and ``numpy`` operands on either side. Division by a
    dual number whose real part is zero raises ``ValueError`` (Gallo eq. after (339):
    (x + y eps)^-1 = 1/x - eps y/x^2)."""

    __array_ufunc__ = None  # numpy defers to our reflected operators: ndarray * Dual -> Dual

    def __init__(self, re, du=0.0, *, name="Dual"):
        re = _check.array(re, f"{name}.re", ())
        du = _check.array(du, f"{name}.du", ())
        try:
            re, du = np.broadcast_arrays(re, du)
        except ValueError:
            raise ValueError(f"{name}: real part shape {re.shape} and dual part shape "
                             f"{du.shape} do not broadcast") from None
        self.re = np.array(re)
        self.du = np.array(du)

    # -- container protocol ------------------------------------------------------------------
    @property
    def shape(self):
        return self.re.shape

    @property
    def ndim(self):
        return self.re.ndim

    def __getitem__(self, index):
        return Dual(self.re[index], self.du[index])

    def __len__(self):
        return len(self.re)

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def __repr__(self):
        if self.re.ndim == 0:
            return f"Dual({float(self.re)!r}, {float(self.du)!r})"
        fmt = dict(separator=", ", prefix="        ")
        return (f"Dual(re={np.array2string(self.re, **fmt)},\n"
                f"     du={np.array2string(self.du, **fmt)})")

    def __str__(self):
        if self.re.ndim == 0:
            sign = "-" if self.du < 0 else "+"
            return f"{float(self.re):g} {sign} {abs(float(self.du)):g}eps"
        return repr(self)

    # -- ring operations, Gallo eqs. (338)-(339) ---------------------------------------------
    def __neg__(self):
        return Dual(-self.re, -self.du)

    def __pos__(self):
        return self

    def __add__(self, other):
        o = _as_dual(other, "other")
        return Dual(self.re + o.re, self.du + o.du)

    __radd__ = __add__

    def __sub__(self, other):
        o = _as_dual(other, "other")
        return Dual(self.re - o.re, self.du - o.du)

    def __rsub__(self, other):
        return _as_dual(other, "other") - self

    def __mul__(self, other):
        o = _as_dual(other, "other")
        return Dual(self.re * o.re, self.re * o.du + self.du * o.re)

    __rmul__ = __mul__

    def __truediv__(self, other):
        o = _as_dual(other, "divisor")
        if np.any(o.re == 0.0):
            raise ValueError(f"divisor: real part is zero (no inverse in the dual numbers; "
                             f"shape {o.shape})")
        return Dual(self.re / o.re, (self.du * o.re - self.re * o.du) / o.re**2)

    def __rtruediv__(self, other):
        return _as_dual(other, "dividend") / self

    def __pow__(self, p):
        """(a + eps b)**p = a**p + eps p a**(p-1) b, p real; a > 0 unless p is a whole number."""
        if isinstance(p, Dual):
            raise TypeError("Dual ** Dual is not supported; use exp(p * log(x))")
        p = float(p)
        a = self.re
        if p != int(p) and np.any(a <= 0):
            raise ValueError(f"Dual ** {p}: real part must be > 0 for a non-integer power "
                             f"(shape {a.shape})")
        if p == 0:
            return Dual(np.ones_like(a), np.zeros_like(a))
        if p < 1 and np.any(a == 0):
            raise ValueError(f"Dual ** {p}: real part is zero (shape {a.shape})")
        return Dual(a**p, p * a ** (p - 1) * self.du)

    def conjugate(self):
        """Dual-number conjugate a - eps b (Gallo, sec. 6.5.1)."""
        return Dual(self.re, -self.du)


def apply(f, df, x):
    """f(a + eps b) = f(a) + eps f'(a) b: the dual-number Taylor rule, Gallo (2022) eq. (341);
    ``f`` and ``df`` are numpy functions of the real part; ``x`` a Dual (or a real array)."""
    x = _as_dual(x)
    return Dual(f(x.re), df(x.re) * x.du)


def sqrt(x):
    """sqrt(a + eps b) = sqrt(a) + eps b / (2 sqrt(a)), a > 0 (a = 0 has no derivative)."""
    return apply(np.sqrt, lambda a: 0.5 / np.sqrt(a), _positive(x, "sqrt"))


def sin(x):
    """sin(a + eps b) = sin a + eps b cos a; Gallo eq. (398), Yu et al. eq. (3)."""
    return apply(np.sin, np.cos, x)


def cos(x):
    """cos(a + eps b) = cos a - eps b sin a; Gallo eq. (397), Yu et al. eq. (3)."""
    return apply(np.cos, lambda a: -np.sin(a), x)


def tan(x):
    """tan(a + eps b) = tan a + eps b / cos^2 a (the dual Rodrigues factor, Yu et al. eq. (7))."""
    return apply(np.tan, lambda a: 1.0 / np.cos(a) ** 2, x)


def exp(x):
    """exp(a + eps b) = e^a (1 + eps b)."""
    return apply(np.exp, np.exp, x)


def log(x):
    """log(a + eps b) = log a + eps b / a, a > 0."""
    return apply(np.log, np.reciprocal, _positive(x, "log"))


def arctan2(y, x):
    """Dual angle of the point (x, y),
    atan2(y.re, x.re) + eps (x.re y.du - y.re x.du) / (x.re^2 + y.re^2), used to read the dual
    angle theta + eps d off cos and sin of a dual angle; undefined when x.re = y.re = 0."""
    y, x = _as_dual(y, "y"), _as_dual(x, "x")
    r2 = x.re**2 + y.re**2
    if np.any(r2 == 0):
        raise ValueError(f"arctan2: x and y both have zero real part (shape {np.shape(r2)})")
    return Dual(np.arctan2(y.re, x.re), (x.re * y.du - y.re * x.du) / r2)


# -- forward-mode differentiation, dual vectors (Part II, chapter "Dual numbers") -----------------
def derivative(f, x):
    """``f'(x)`` by forward-mode differentiation, the dual part of ``f(x + eps)``: by eq. (341),
    f(x + 1 eps) = f(x) + eps f'(x), exactly (no step size, no truncation). ``f`` must be
    written with the operations of :class:`Dual` and the functions of this module. ``x`` a real
    array; returns ``(f(x), f'(x))``, element by element."""
    x = _check.array(x, "x", ())
    y = f(Dual(x, np.ones_like(x)))
    if not isinstance(y, Dual):
        raise ValueError(f"derivative: f must return a Dual (got {type(y).__name__}); write it "
                         "with Dual operations and lielib.dual functions")
    return y.re, y.du


def dot(a, b):
    """Dual inner product of dual 3-vectors (Dual of shape (..., 3)): a sum of dual products,

        <a, b> = a.re . b.re + eps (a.re . b.du + a.du . b.re),

    a dual *number* (Dual of shape (...)); Gallo (2022) eq. (343) prints the list of the three
    products instead of their sum. For unit lines it is the cosine of the dual angle between
    them, cos(theta + eps d) = cos theta - eps d sin theta.
    """
    a, b = _vectors("dot", a, b)
    return Dual(np.sum(a.re * b.re, axis=-1),
                np.sum(a.re * b.du + a.du * b.re, axis=-1))


def cross(a, b):
    """Dual cross product a x b = a.re x b.re + eps (a.re x b.du + a.du x b.re); Gallo
    eq. (344)."""
    a, b = _vectors("cross", a, b)
    return Dual(np.cross(a.re, b.re), np.cross(a.re, b.du) + np.cross(a.du, b.re))
