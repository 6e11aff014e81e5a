"""Dual numbers ``a + eps b`` with ``eps^2 = 0`` over sympy expressions.

Two equivalent views, both exact:

* :class:`Dual` keeps the real and dual parts apart and multiplies them by the rule
  ``(a + eps b)(c + eps d) = ac + eps (ad + bc)``;
* :func:`from_expr` reads an ordinary sympy expression in a symbol ``eps`` as a dual number by
  dropping ``eps^2`` and higher, i.e. keeping the first-order Taylor expansion in ``eps``.

Both rest on the dual-number Taylor rule ``f(a + eps b) = f(a) + eps b f'(a)`` (Gallo 2022,
eq. 341), which :func:`apply` implements for any sympy-differentiable function.
"""

import sympy as sp

__all__ = ["EPS", "Dual", "from_expr", "apply", "sin", "cos", "tan", "sqrt", "exp", "log", "atan"]

#: The dual unit as a sympy symbol, for :func:`from_expr` and :meth:`Dual.expr`.
EPS = sp.Symbol("varepsilon")


def _part(x):
    return sp.sympify(x)


class Dual:
    """``re + eps du`` with sympy parts; ``+ - * /``, integer ``**`` and :meth:`conjugate`."""

    __slots__ = ("re", "du")

    def __init__(self, re, du=0):
        if isinstance(re, Dual) or isinstance(du, Dual):
            raise ValueError("Dual parts must be sympy expressions or numbers, not Dual")
        self.re, self.du = _part(re), _part(du)

    @staticmethod
    def _lift(x):
        return x if isinstance(x, Dual) else Dual(x, 0)

    def __add__(self, other):
        o = self._lift(other)
        return Dual(self.re + o.re, self.du + o.du)

    __radd__ = __add__

    def __neg__(self):
        return Dual(-self.re, -self.du)

    def __sub__(self, other):
        return self + (-self._lift(other))

    def __rsub__(self, other):
        return self._lift(other) - self

    def __mul__(self, other):
        o = self._lift(other)
        return Dual(self.re * o.re, self.re * o.du + self.du * o.re)

    __rmul__ = __mul__

    def __truediv__(self, other):
        o = self._lift(other)
        if o.re == 0:
            raise ValueError("division by a dual number whose real part is zero (no inverse)")
        return Dual(self.re / o.re, (self.du * o.re - self.re * o.du) / o.re**2)

    def __rtruediv__(self, other):
        return self._lift(other) / self

    def __pow__(self, p):
        if not isinstance(p, int):
            return apply(lambda s: s**p, self)
        if p < 0:
            return 1 / (self ** (-p))
        out = Dual(1, 0)
        for _ in range(p):
            out = out * self
        return out

    def __eq__(self, other):
        o = self._lift(other)
        return sp.simplify(self.re - o.re) == 0 and sp.simplify(self.du - o.du) == 0

    __hash__ = None

    def conjugate(self):
        """Dual conjugate ``re - eps du``."""
        return Dual(self.re, -self.du)

    def expr(self, eps=EPS):
        """The ordinary expression ``re + eps du``."""
        return self.re + eps * self.du

    def simplify(self):
        return Dual(sp.simplify(self.re), sp.simplify(self.du))

    def subs(self, *args, **kwargs):
        return Dual(self.re.subs(*args, **kwargs), self.du.subs(*args, **kwargs))

    def __repr__(self):
        return f"Dual({self.re}, {self.du})"

    def _repr_latex_(self):
        return f"$\\displaystyle {sp.latex(self.re)} + \\varepsilon \\left({sp.latex(self.du)}\\right)$"


def from_expr(expr, eps=EPS):
    """Read ``expr`` (analytic in ``eps``) as a dual number: its value and first derivative at eps = 0."""
    expr = sp.sympify(expr)
    return Dual(expr.subs(eps, 0), sp.diff(expr, eps).subs(eps, 0))


def apply(f, x):
    """``f(a + eps b) = f(a) + eps b f'(a)`` for a sympy-differentiable ``f`` (Gallo eq. 341)."""
    x = Dual._lift(x)
    s = sp.Dummy("s")
    fs = f(s)
    return Dual(fs.subs(s, x.re), x.du * sp.diff(fs, s).subs(s, x.re))


def sin(x):
    return apply(sp.sin, x)


def cos(x):
    return apply(sp.cos, x)


def tan(x):
    return apply(sp.tan, x)


def sqrt(x):
    return apply(sp.sqrt, x)


def exp(x):
    return apply(sp.exp, x)


def log(x):
    return apply(sp.log, x)


def atan(x):
    return apply(sp.atan, x)
