"""Deciding whether a sympy expression is identically zero, and measuring it when sympy cannot.

The exact route (:func:`is_zero`) is a normal form that decides the identities of this book:
rational functions of symbols, of square roots (each ``sqrt(q)`` becomes a symbol ``r`` with
``r^2 = q``) and of sines, cosines and tangents of rational multiples of a symbol (written in the
half-angle tangent ``T = tan(u/2)``, which turns every such identity into one between rational
functions), on a set given by constraints such as ``|n| = 1`` (reduced away by eliminating the
square of one coordinate). When an expression falls outside that class, ``sympy.simplify`` gets
one try. :func:`deviation` evaluates expressions at random points with mpmath instead; it is
evidence, never a proof, and the checks say so when they rely on it.
"""

from dataclasses import dataclass
from math import lcm

import mpmath
import numpy as np
import sympy as sp

__all__ = ["Constraint", "Unit", "unit", "is_zero", "deviation"]

_TRIG = (sp.sin, sp.cos, sp.tan, sp.cot, sp.sec, sp.csc)


class Constraint:
    """A relation the symbols of an identity satisfy; see :class:`Unit`."""

    symbols = ()

    def presubs(self, expr):
        """Replace subexpressions that the constraint fixes (e.g. ``n.n -> 1``)."""
        return expr

    def relations(self):
        """Pairs ``(v, value)``: ``v**2`` may be replaced by ``value``."""
        return []

    def sample(self, rng):
        """Values (mpmath numbers, exact at the working precision) satisfying the constraint."""
        raise NotImplementedError

    def describe(self):
        raise NotImplementedError


@dataclass(frozen=True)
class Unit(Constraint):
    """``|v| = 1`` for a column ``v`` of symbols; eliminates ``v[-1]**2``."""

    vector: tuple

    @property
    def symbols(self):
        return self.vector

    def presubs(self, expr):
        sq = sp.Add(*[s**2 for s in self.vector])
        # |c v| = sqrt(c^2 v.v) appears with the factor inside the root: pull it out first.
        roots = {p: sp.factor_terms(p.base).subs(sq, 1) ** p.exp for p in expr.atoms(sp.Pow)
                 if p.exp.is_Rational and not p.exp.is_Integer and p.base.has(*self.vector)}
        return expr.xreplace(roots).subs(sq, 1)

    def relations(self):
        *rest, last = self.vector
        return [(last, 1 - sp.Add(*[s**2 for s in rest]))]

    def sample(self, rng):
        g = [mpmath.mpf(float(x)) for x in rng.standard_normal(len(self.vector))]
        r = mpmath.sqrt(mpmath.fsum(x * x for x in g))
        return {s: x / r for s, x in zip(self.vector, g)}

    def describe(self):
        return "|" + ", ".join(str(s) for s in self.vector) + "| = 1"


def unit(v):
    """The constraint ``|v| = 1`` for a sympy column of symbols."""
    syms = tuple(sp.Matrix(v))
    if not syms or not all(isinstance(s, sp.Symbol) for s in syms):
        raise ValueError(f"unit() needs a column of plain symbols, got {v!r}")
    return Unit(syms)


# ---------------------------------------------------------------------------------------------
# Exact normal form


def _reduce_square(expr, var, value):
    """Replace every ``var**k`` by ``value**(k // 2) * var**(k % 2)`` in a polynomial in var."""
    if not expr.has(var):
        return expr
    poly = sp.Poly(expr, var)
    out = sp.Add(*[c * value ** (k // 2) * var ** (k % 2) for (k,), c in poly.terms()])
    return sp.expand(out)


def _radicals(expr):
    """Replace each ``q**(k/2)`` by ``r**k`` with a positive symbol ``r``; return expr, relations."""
    roots = {}
    for p in expr.atoms(sp.Pow):
        base, e = p.as_base_exp()
        if e.is_Rational and e.q == 2 and base not in roots:
            roots[base] = sp.Dummy("r", positive=True)
    if not roots:
        return expr, []
    repl = {}
    for p in expr.atoms(sp.Pow):
        base, e = p.as_base_exp()
        if base in roots and e.is_Rational and e.q == 2:
            repl[p] = roots[base] ** e.p
    return expr.xreplace(repl), [(r, b) for b, r in roots.items()]


def _sin_cos(func, k, U):
    """``func(k U)`` as a rational function of ``sin U`` and ``cos U``."""
    s, c = sp.expand_trig(sp.sin(k * U)), sp.expand_trig(sp.cos(k * U))
    return {sp.sin: s, sp.cos: c, sp.tan: s / c, sp.cot: c / s, sp.sec: 1 / c, sp.csc: 1 / s}[func]


def _half_angle(expr):
    """Write trigonometric functions of rational multiples of symbols in T = tan(u/2); None if not."""
    funcs = [f for f in expr.atoms(sp.Function)]
    if not funcs:
        return expr, False
    by_symbol = {}
    for f in funcs:
        if not isinstance(f, _TRIG):
            return None, False
        c, x = f.args[0].as_coeff_Mul()
        if not (c.is_Rational and isinstance(x, sp.Symbol)):
            return None, False
        by_symbol.setdefault(x, []).append((f, c))
    repl = {}
    for x, items in by_symbol.items():
        # The base angle u = x / L makes every argument an integer multiple k u.
        L = lcm(*[int(c.q) for _, c in items])
        U, T = sp.Dummy("u"), sp.Dummy("T", real=True)
        half = {sp.sin(U): 2 * T / (1 + T**2), sp.cos(U): (1 - T**2) / (1 + T**2)}
        for f, c in items:
            g = _sin_cos(type(f), int(c * L), U).xreplace(half)
            if g.has(U):
                return None, False
            repl[f] = g
    return expr.xreplace(repl), True


def _normal_form(expr, constraints):
    """Numerator of the reduced rational normal form (0 iff identity), the steps used; or None."""
    steps = []
    e = sp.sympify(expr)
    for c in constraints:
        e = c.presubs(e)
    e, rels = _radicals(e)
    if rels:
        steps.append("square roots as symbols")
    e, used_trig = _half_angle(e)
    if e is None:
        return None, steps
    if used_trig:
        steps.append("half-angle tangent substitution")
    if e.atoms(sp.Function) or any(not p.exp.is_Integer for p in e.atoms(sp.Pow)):
        return None, steps
    num, _ = sp.fraction(sp.cancel(sp.together(e)))
    num = sp.expand(num)
    relations = rels + [r for c in constraints for r in c.relations()]
    for _ in range(2):  # a root's square may hold a constrained square, so reduce twice
        for var, value in relations:
            num = _reduce_square(num, var, value)
    if constraints:
        steps.append(", ".join(c.describe() for c in constraints))
    return num, steps


def is_zero(expr, constraints=()):
    """``(True, how)`` when ``expr`` is identically 0 on the constraints, else ``(False, why)``."""
    e = sp.sympify(expr)
    if e == 0 or sp.expand(e) == 0:
        return True, "expands to 0"
    num, steps = _normal_form(e, constraints)
    if num is not None and num == 0:
        return True, "rational normal form is 0 (" + "; ".join(steps or ["expand"]) + ")"
    for c in constraints:
        e = c.presubs(e)
    if sp.simplify(e) == 0:
        return True, "sympy.simplify gives 0"
    reason = "the normal form is not 0" if num is not None else "outside the normal-form class"
    return False, reason


def is_zero_matrix(M, constraints=()):
    """``is_zero`` on every entry; returns (ok, how) with the entries' methods combined."""
    hows = []
    for e in sp.Matrix(M):
        ok, how = is_zero(e, constraints)
        if not ok:
            return False, how
        hows.append(how)
    methods = sorted(set(hows), key=hows.index)
    return True, "; ".join(methods)


# ---------------------------------------------------------------------------------------------
# Numeric evaluation


def sample_point(symbols, constraints, domain, rng):
    """Random values for ``symbols``: constraints' samplers first, then ``domain`` ranges."""
    point = {}
    for c in constraints:
        point.update(c.sample(rng))
    for s in symbols:
        if s in point:
            continue
        if s in domain:
            lo, hi = domain[s]
        elif s.is_positive:
            lo, hi = 0.1, 3.0
        else:
            lo, hi = -2.0, 2.0
        point[s] = mpmath.mpf(float(rng.uniform(lo, hi)))
    return point


def deviation(lhs, rhs, constraints=(), domain=None, points=40, dps=50, seed=0):
    """Largest ``|lhs - rhs| / max(1, |lhs|, |rhs|)`` over random points, evaluated with mpmath.

    Returns ``(max_deviation, worst_point, deviations)``; points where either side cannot be
    evaluated (a pole, a complex value) are drawn again, up to ten times as many attempts.
    """
    L, R = sp.Matrix(lhs), sp.Matrix(rhs)
    domain = dict(domain or {})
    symbols = sorted((L.free_symbols | R.free_symbols)
                     | {s for c in constraints for s in c.symbols}, key=str)
    f = sp.lambdify(symbols, [list(L), list(R)], modules="mpmath")
    rng = np.random.default_rng(seed)
    devs, worst, best = [], None, -1.0
    with mpmath.workdps(dps):
        for _ in range(10 * points):
            if len(devs) == points:
                break
            point = sample_point(symbols, constraints, domain, rng)
            try:
                lv, rv = f(*[point[s] for s in symbols])
                if any(isinstance(v, mpmath.mpc) and abs(v.imag) > 0 for v in lv + rv):
                    continue
                scale = max([mpmath.mpf(1)] + [abs(v) for v in lv + rv])
                d = max(abs(a - b) for a, b in zip(lv, rv)) / scale
            except (ZeroDivisionError, ValueError):
                continue
            d = float(d)
            devs.append(d)
            if d > best:
                best, worst = d, point
    if len(devs) < points:
        raise ValueError(f"could evaluate the expressions at only {len(devs)} of {points} random "
                         "points; give a domain that avoids their poles")
    return best, {str(k): float(v) for k, v in (worst or {}).items()}, devs
