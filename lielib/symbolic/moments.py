"""Expectations of polynomials in independent standard normals, exactly (Isserlis' theorem).

A Gaussian vector is ``x = mu + M theta`` with ``theta_i ~ N(0, 1)`` independent, so every moment
of a polynomial in ``x`` is an expectation of a polynomial in the ``theta_i``. For one monomial,
independence factors it, ``E[prod_i theta_i^k_i] = prod_i E[theta_i^k_i]``, and a standard
normal has ``E[theta^k] = (k - 1)!!`` for even ``k`` and 0 for odd ``k`` (Isserlis 1918; e.g.
Gallo 2022, §2.2, eqs. (19)-(24), for the first two). This is a derivation from the definition,
not a restatement of the rule it is used to check: :func:`covariance_of` applied to
``A x + c`` gives ``A M M^T A^T`` by expanding products of the ``theta_i``.
"""

import sympy as sp

__all__ = ["expectation", "covariance_of"]


def _normal_moment(k):
    return sp.Integer(0) if k % 2 else sp.factorial2(k - 1)


def expectation(expr, normals):
    """``E[expr]`` for a polynomial ``expr`` (or matrix of them) in the standard normals ``normals``."""
    normals = list(normals)
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: expectation(e, normals))
    poly = sp.Poly(sp.expand(expr), *normals)
    out = sp.Integer(0)
    for powers, coeff in poly.terms():
        factor = sp.Integer(1)
        for k in powers:
            factor *= _normal_moment(k)
        out += coeff * factor
    return sp.expand(out)


def covariance_of(y, normals):
    """``E[(y - E y)(y - E y)^T]`` for a column ``y`` of polynomials in ``normals``."""
    y = sp.Matrix(y)
    d = y - expectation(y, normals)
    return expectation(d * d.T, normals)
