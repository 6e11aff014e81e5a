"""The free associative algebra in non-commuting letters, truncated at a degree: exact BCH terms.

An element is a dict ``word -> Fraction``, a word a tuple of letters (``("X", "Y")`` is XY); the
empty word is 1. Products concatenate words and drop those longer than ``degree``. With it the
Baker-Campbell-Hausdorff series ``log(e^X e^Y)`` is computed exactly, term by term, and compared
with nested commutators ``[X, Y] = XY - YX``: a proof in any Lie algebra, since only the
associative product is used (sympy's own non-commutative expansion is far slower here).
"""

from fractions import Fraction
from math import factorial

__all__ = ["letter", "add", "scale", "mul", "bracket", "exp", "log1p", "degree_part",
           "bch_series", "bch_commutators"]


def letter(name):
    """The element consisting of the one-letter word ``name``."""
    return {(name,): Fraction(1)}


def add(*xs):
    out = {}
    for x in xs:
        for w, c in x.items():
            out[w] = out.get(w, 0) + c
    return {w: c for w, c in out.items() if c != 0}


def scale(c, x):
    c = Fraction(c)
    return {w: c * v for w, v in x.items() if c * v != 0}


def mul(a, b, degree):
    out = {}
    for wa, ca in a.items():
        for wb, cb in b.items():
            w = wa + wb
            if len(w) <= degree:
                out[w] = out.get(w, 0) + ca * cb
    return {w: c for w, c in out.items() if c != 0}


def bracket(a, b, degree):
    """The commutator ``ab - ba``."""
    return add(mul(a, b, degree), scale(-1, mul(b, a, degree)))


def exp(x, degree):
    """``sum_k x^k / k!`` up to ``degree`` (x without constant term)."""
    out, power = {(): Fraction(1)}, {(): Fraction(1)}
    for k in range(1, degree + 1):
        power = mul(power, x, degree)
        out = add(out, scale(Fraction(1, factorial(k)), power))
    return out


def log1p(w, degree):
    """``log(1 + w) = sum_k (-1)^(k+1) w^k / k`` up to ``degree`` (w without constant term)."""
    out, power = {}, {(): Fraction(1)}
    for k in range(1, degree + 1):
        power = mul(power, w, degree)
        out = add(out, scale(Fraction((-1) ** (k + 1), k), power))
    return out


def degree_part(x, k):
    """The homogeneous part of degree ``k``."""
    return {w: c for w, c in x.items() if len(w) == k}


def bch_series(degree):
    """``log(e^X e^Y)`` up to ``degree``, exactly."""
    X, Y = letter("X"), letter("Y")
    W = add(mul(exp(X, degree), exp(Y, degree), degree), {(): Fraction(-1)})
    return log1p(W, degree)


def bch_commutators(degree=4):
    """The BCH terms as nested commutators, degree by degree (up to 4):
    X + Y, [X, Y]/2, ([X, [X, Y]] + [Y, [Y, X]])/12, -[Y, [X, [X, Y]]]/24."""
    if not 1 <= degree <= 4:
        raise ValueError(f"bch_commutators knows degrees 1 to 4, got {degree!r}")
    X, Y, d = letter("X"), letter("Y"), degree
    br = lambda a, b: bracket(a, b, d)
    terms = [add(X, Y), scale(Fraction(1, 2), br(X, Y)),
             scale(Fraction(1, 12), add(br(X, br(X, Y)), br(Y, br(Y, X)))),
             scale(Fraction(-1, 24), br(Y, br(X, br(X, Y))))]
    return terms[:degree]
