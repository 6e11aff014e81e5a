"""sympy counterparts of :mod:`lielib.se3`: twists ``xi = (rho, phi)``, translation first.

``hat(xi) = [[hat(phi), rho], [0, 0]]``, ``Exp(xi) = [[Exp(phi), J_l(phi) rho], [0, 1]]``,
``Ad_T = [[R, hat(t) R], [0, R]]``, ``J_l(xi) = [[J_l(phi), Q], [0, J_l(phi)]]`` and
``J_r(xi) = J_l(-xi)``. Sources: Gallo (2022) eqs. (328), (334)-(335), (434), (441), Table 16.
"""

import sympy as sp

from . import so3
from .base import as_square, as_vector, norm

__all__ = ["hat", "vee", "exp", "exp_gallo", "exp_series", "adjoint", "curly_hat", "q_matrix",
           "jac_left", "jac_right", "from_rt"]


def _split(xi):
    xi = as_vector(xi, 6, "xi")
    return xi[:3, :], xi[3:, :]


def _blocks(rows):
    return sp.Matrix.vstack(*[sp.Matrix.hstack(*row) for row in rows])


def from_rt(R, t):
    """Homogeneous matrix ``[[R, t], [0, 1]]``."""
    R, t = as_square(R, 3, "R"), as_vector(t, 3, "t")
    return _blocks([[R, t], [sp.zeros(1, 3), sp.ones(1, 1)]])


def hat(xi):
    """Twist matrix ``[[hat(phi), rho], [0, 0]]`` of ``xi = (rho, phi)`` (Gallo eq. 328)."""
    rho, phi = _split(xi)
    return _blocks([[so3.hat(phi), rho], [sp.zeros(1, 3), sp.zeros(1, 1)]])


def vee(X):
    """``(rho, phi)`` of a twist matrix."""
    X = as_square(X, 4, "X")
    return sp.Matrix.vstack(X[:3, 3], so3.vee(X[:3, :3]))


def exp(xi):
    """``Exp(rho, phi) = [[Exp(phi), J_l(phi) rho], [0, 1]]``."""
    rho, phi = _split(xi)
    return from_rt(so3.exp(phi), so3.jac_left(phi) * rho)


def exp_gallo(xi):
    """Gallo eq. (335): translation ``((I - Exp(r)) hat(r) s + r r^T s) / |r|^2``, ``xi = (s, r)``."""
    s, r = _split(xi)
    R = so3.exp(r)
    t = ((sp.eye(3) - R) * so3.hat(r) * s + r * r.T * s) / norm(r) ** 2
    return from_rt(R, t)


def exp_series(xi, order):
    """Partial sum of the matrix exponential of ``hat(xi)`` (Gallo eq. 333)."""
    return so3.exp_series(hat(xi), order)


def adjoint(T):
    """``Ad_T = [[R, hat(t) R], [0, R]]`` in (rho, phi) order (Gallo eq. 434)."""
    T = as_square(T, 4, "T")
    R, t = T[:3, :3], T[:3, 3]
    return _blocks([[R, so3.hat(t) * R], [sp.zeros(3, 3), R]])


def curly_hat(xi):
    """Adjoint of the algebra, ``ad_xi = [[hat(phi), hat(rho)], [0, hat(phi)]]``: ``[hat a, hat b] = hat(ad_a b)``."""
    rho, phi = _split(xi)
    F = so3.hat(phi)
    return _blocks([[F, so3.hat(rho)], [sp.zeros(3, 3), F]])


def q_matrix(xi):
    """Barfoot's ``Q(rho, phi)`` as Gallo eq. (441) prints it, ``t = |phi|``."""
    rho, phi = _split(xi)
    P, F = so3.hat(rho), so3.hat(phi)
    t = norm(phi)
    c1 = (t - sp.sin(t)) / t**3
    c2 = -(1 - t**2 / 2 - sp.cos(t)) / t**4
    c3 = -sp.Rational(1, 2) * ((1 - t**2 / 2 - sp.cos(t)) / t**4
                               - 3 * (t - sp.sin(t) - t**3 / 6) / t**5)
    return (P / 2 + c1 * (F * P + P * F + F * P * F) + c2 * (F * F * P + P * F * F - 3 * F * P * F)
            + c3 * (F * P * F * F + F * F * P * F))


def jac_left(xi):
    """``J_l(xi) = [[J_l(phi), Q(rho, phi)], [0, J_l(phi)]]`` (Gallo Table 16)."""
    _, phi = _split(xi)
    J = so3.jac_left(phi)
    return _blocks([[J, q_matrix(xi)], [sp.zeros(3, 3), J]])


def jac_right(xi):
    """``J_r(xi) = J_l(-xi)`` (Gallo Table 16)."""
    return jac_left(-as_vector(xi, 6, "xi"))
