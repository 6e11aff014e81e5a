"""sympy counterparts of :mod:`lielib.quaternion`: Hamilton product, scalar first ``(w, x, y, z)``.

A quaternion is a ``(4, 1)`` sympy column. ``multiply(p, q)`` is "first q, then p", and
``to_matrix(q) v = vector part of q (0, v) q*``. Source: Gallo (2022) eqs. (245)-(250).
"""

import sympy as sp

from . import so3
from .base import as_vector

__all__ = ["quaternion", "multiply", "conjugate", "norm2", "pure", "rotate", "to_matrix",
           "from_axis_angle", "left_matrix", "right_matrix"]


def quaternion(name):
    """Column of real symbols ``name_w, name_x, name_y, name_z``."""
    return sp.Matrix([sp.Symbol(f"{name}_{s}", real=True) for s in "wxyz"])


def _q(q, name="q"):
    return as_vector(q, 4, name)


def multiply(p, q):
    """Hamilton product: ``(p q)_w = p_w q_w - p_v . q_v``, ``(p q)_v = p_w q_v + q_w p_v + p_v x q_v``."""
    p, q = _q(p, "p"), _q(q, "q")
    pw, pv, qw, qv = p[0], p[1:, :], q[0], q[1:, :]
    return sp.Matrix.vstack(sp.Matrix([pw * qw - pv.dot(qv)]), pw * qv + qw * pv + pv.cross(qv))


def conjugate(q):
    """``q* = (w, -x, -y, -z)``."""
    q = _q(q)
    return sp.Matrix([q[0], -q[1], -q[2], -q[3]])


def norm2(q):
    """Squared norm ``q . q``, the scalar of ``q q*``."""
    q = _q(q)
    return q.dot(q)


def pure(v):
    """Pure quaternion ``(0, v)``."""
    return sp.Matrix.vstack(sp.zeros(1, 1), as_vector(v, 3, "v"))


def rotate(q, v):
    """Vector part of the double product ``q (0, v) q*`` (Gallo eq. 250)."""
    return multiply(multiply(q, pure(v)), conjugate(q))[1:, :]


def to_matrix(q):
    """``R = (w^2 - u.u) I + 2 u u^T + 2 w hat(u)``, ``u = (x, y, z)``: ``R v = q v q*`` for unit q."""
    q = _q(q)
    w, u = q[0], q[1:, :]
    return (w**2 - u.dot(u)) * sp.eye(3) + 2 * u * u.T + 2 * w * so3.hat(u)


def from_axis_angle(axis, angle):
    """``(cos(t/2), sin(t/2) n)`` for a unit axis n (Gallo eq. 249 with the half angle)."""
    n = as_vector(axis, 3, "axis")
    return sp.Matrix.vstack(sp.Matrix([sp.cos(angle / 2)]), sp.sin(angle / 2) * n)


def left_matrix(q):
    """``[q]_L`` with ``q p = [q]_L p`` (Gallo eq. 246)."""
    w, x, y, z = _q(q)
    return sp.Matrix([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def right_matrix(q):
    """``[q]_R`` with ``p q = [q]_R p`` (Gallo eq. 246)."""
    w, x, y, z = _q(q)
    return sp.Matrix([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])
