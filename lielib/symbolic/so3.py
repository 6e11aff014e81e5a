"""sympy counterparts of :mod:`lielib.so3`: the same names, exact expressions.

Conventions are those of the numeric module: ``hat(w) v = w x v``; ``Exp(w) = expm(hat(w))``
with the rotation vector ``w = theta n``; right Jacobian ``Exp(w + dw) ~ Exp(w) Exp(J_r dw)``.
Closed forms are written as the sources print them (no series): they are what a chapter derives
and checks, and the numeric module is checked against them.

Sources: Taylor's lecture notes (``taylor2023cartesian``), slides "Matrix representation of cross
product operator", "Rodrigues' Formula (1840)", "Exponential representation" and "Cayley
Transform Representation"; Gallo (2022) (``gallo2022lie``) section 5.3 eqs. (235)-(238) and
Table 8.
"""

import sympy as sp

from .base import as_square, as_vector, inverse, norm

__all__ = [
    "hat", "skew", "vee", "exp_series", "exp_axis_angle", "rodrigues", "rodrigues_vector",
    "exp", "log", "small_angle", "from_cayley", "from_cayley_closed", "to_cayley",
    "to_cayley_closed", "jac_left", "jac_right", "jac_left_inv", "jac_right_inv", "adjoint",
]

_I3 = sp.eye(3)


def hat(w):
    """Skew-symmetric matrix with ``hat(w) v = w x v`` (Taylor's ``skew``; Gallo's ``^``)."""
    x, y, z = as_vector(w, 3, "w")
    return sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])


#: Taylor's name for :func:`hat`.
skew = hat


def vee(W):
    """Vector of the skew part of ``W``: ``vee(hat(w)) = w``."""
    W = as_square(W, 3, "W")
    return sp.Matrix([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2


def exp_series(A, order):
    """Partial sum ``sum_{k=0}^{order} A^k / k!`` of the matrix exponential (Gallo eq. 235)."""
    A = sp.Matrix(A)
    if A.rows != A.cols:
        raise ValueError(f"A must be square, got shape {A.shape}")
    if not isinstance(order, int) or order < 0:
        raise ValueError(f"order must be a non-negative int, got {order!r}")
    term, total = sp.eye(A.rows), sp.eye(A.rows)
    for k in range(1, order + 1):
        term = term * A / k
        total = total + term
    return total


def exp_axis_angle(axis, angle):
    """``I + sin(t) K + (1 - cos t) K^2`` with ``K = skew(n)``; n a unit axis.

    Taylor, slide "Exponential representation", second line of the derivation.
    """
    K = hat(axis)
    return _I3 + sp.sin(angle) * K + (1 - sp.cos(angle)) * K * K


def rodrigues(axis, angle):
    """Rodrigues' formula ``cos(t) I + sin(t) skew(n) + (1 - cos t) n n^T``; n a unit axis.

    Taylor, slide "Rodrigues' Formula (1840)".
    """
    n = as_vector(axis, 3, "axis")
    return sp.cos(angle) * _I3 + sp.sin(angle) * hat(n) + (1 - sp.cos(angle)) * n * n.T


def rodrigues_vector(axis, angle, b):
    """The rotated vector ``b cos t + (n x b) sin t + n (n . b)(1 - cos t)``; n a unit axis.

    Taylor, slide "Rodrigues' Formula (1840)", vector form.
    """
    n, b = as_vector(axis, 3, "axis"), as_vector(b, 3, "b")
    return b * sp.cos(angle) + n.cross(b) * sp.sin(angle) + n * n.dot(b) * (1 - sp.cos(angle))


def exp(w):
    """``Exp(w) = I + sin|w|/|w| hat(w) + (1 - cos|w|)/|w|^2 hat(w)^2`` (Gallo eq. 237).

    0/0 at ``w = 0``; the numeric module switches to the series there.
    """
    W = hat(w)
    t = norm(as_vector(w, 3, "w"))
    return _I3 + sp.sin(t) / t * W + (1 - sp.cos(t)) / t**2 * W * W


def log(R):
    """Gallo eq. (238): ``t = acos((tr R - 1)/2)``, ``w = t/(2 sin t) (R32 - R23, R13 - R31, R21 - R12)``.

    The column is ``vee(R - R^T)``. Valid for 0 < t < pi only (0/0 at both ends).
    """
    R = as_square(R, 3, "R")
    t = sp.acos((R.trace() - 1) / 2)
    return t / (2 * sp.sin(t)) * vee(R - R.T)


def small_angle(a):
    """First-order rotation ``I + skew(a)`` (Taylor, "Approximations to Small Frames")."""
    return _I3 + hat(a)


def from_cayley(c):
    """Cayley transform ``R = (I + C)(I - C)^-1`` with ``C = skew(c)`` (Taylor, Cayley slide)."""
    C = hat(c)
    return (_I3 + C) * inverse(_I3 - C)


def from_cayley_closed(c):
    """Cayley transform without the inverse: ``((1 - c.c) I + 2 c c^T + 2 skew(c)) / (1 + c.c)``."""
    c = as_vector(c, 3, "c")
    cc = c.dot(c)
    return ((1 - cc) * _I3 + 2 * c * c.T + 2 * hat(c)) / (1 + cc)


def to_cayley(R):
    """Inverse Cayley transform ``vee((R - I)(I + R)^-1)`` (Taylor, Cayley slide)."""
    R = as_square(R, 3, "R")
    return vee((R - _I3) * inverse(_I3 + R))


def to_cayley_closed(R):
    """Inverse Cayley transform without the inverse: ``vee(R - R^T) / (1 + tr R)``."""
    R = as_square(R, 3, "R")
    return vee(R - R.T) / (1 + R.trace())


def _jac(w, side):
    W = hat(w)
    t = norm(as_vector(w, 3, "w"))
    return _I3 + side * (1 - sp.cos(t)) / t**2 * W + (t - sp.sin(t)) / t**3 * W * W


def jac_right(w):
    """``J_r(w) = I - (1 - cos t)/t^2 hat(w) + (t - sin t)/t^3 hat(w)^2``, t = |w| (Gallo Table 8)."""
    return _jac(w, -1)


def jac_left(w):
    """``J_l(w) = I + (1 - cos t)/t^2 hat(w) + (t - sin t)/t^3 hat(w)^2``, t = |w| (Gallo Table 8)."""
    return _jac(w, 1)


def _jac_inv(w, side):
    W = hat(w)
    t = norm(as_vector(w, 3, "w"))
    return _I3 + side * W / 2 + (1 / t**2 - (1 + sp.cos(t)) / (2 * t * sp.sin(t))) * W * W


def jac_right_inv(w):
    """``J_r^-1(w) = I + hat(w)/2 + (1/t^2 - (1 + cos t)/(2 t sin t)) hat(w)^2`` (Gallo Table 8)."""
    return _jac_inv(w, 1)


def jac_left_inv(w):
    """``J_l^-1(w) = I - hat(w)/2 + (1/t^2 - (1 + cos t)/(2 t sin t)) hat(w)^2`` (Gallo Table 8)."""
    return _jac_inv(w, -1)


def adjoint(R):
    """Adjoint of SO(3), ``Ad_R = R``, from ``R hat(w) R^T = hat(R w)`` (Gallo eqs. 300-301)."""
    return as_square(R, 3, "R")
