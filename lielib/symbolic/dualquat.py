"""sympy counterparts of :mod:`lielib.dualquat`: ``(8, 1)`` columns, real part first.

A pose (R, t) is ``qr + eps qd`` with ``qr`` the unit quaternion of R and ``qd = 1/2 t qr``
(Gallo 2022 eq. 354); the product is ``(ar + eps ad)(br + eps bd) = ar br + eps (ar bd + ad br)``
(Gallo eq. 347). :func:`as_duals` views the eight numbers as four :class:`~.dual.Dual`
coordinates, so the same algebra can also be done with dual-number arithmetic.
"""

import sympy as sp

from . import quaternion as quat
from .base import as_vector
from .dual import Dual

__all__ = ["dual_quaternion", "multiply", "conjugate_quaternion", "conjugate_dual",
           "conjugate_both", "from_qt", "translation", "act", "as_duals", "from_duals"]


def dual_quaternion(name):
    """Column of real symbols ``name_rw .. name_rz, name_dw .. name_dz``."""
    return sp.Matrix([sp.Symbol(f"{name}_{p}{s}", real=True) for p in "rd" for s in "wxyz"])


def _parts(dq, name="dq"):
    dq = as_vector(dq, 8, name)
    return dq[:4, :], dq[4:, :]


def multiply(a, b):
    """``(ar br, ar bd + ad br)`` (Gallo eq. 347)."""
    ar, ad = _parts(a, "a")
    br, bd = _parts(b, "b")
    return sp.Matrix.vstack(quat.multiply(ar, br), quat.multiply(ar, bd) + quat.multiply(ad, br))


def conjugate_quaternion(dq):
    """``qr* + eps qd*`` (Gallo eq. 350); the inverse of a unit dual quaternion."""
    qr, qd = _parts(dq)
    return sp.Matrix.vstack(quat.conjugate(qr), quat.conjugate(qd))


def conjugate_dual(dq):
    """``qr - eps qd`` (Gallo eq. 349)."""
    qr, qd = _parts(dq)
    return sp.Matrix.vstack(qr, -qd)


def conjugate_both(dq):
    """``qr* - eps qd*`` (Gallo eq. 351)."""
    qr, qd = _parts(dq)
    return sp.Matrix.vstack(quat.conjugate(qr), -quat.conjugate(qd))


def from_qt(q, t):
    """Dual quaternion of the pose with rotation quaternion ``q`` and translation ``t``: ``(q, 1/2 t q)``."""
    q = as_vector(q, 4, "q")
    return sp.Matrix.vstack(q, quat.multiply(quat.pure(t), q) / 2)


def translation(dq):
    """``t = vec(2 qd qr*)`` of a unit dual quaternion (Gallo eq. 356)."""
    qr, qd = _parts(dq)
    return (2 * quat.multiply(qd, quat.conjugate(qr)))[1:, :]


def act(dq, p):
    """Point action ``R p + t`` of a unit dual quaternion, ``R`` from ``qr``."""
    qr, _ = _parts(dq)
    return quat.rotate(qr, as_vector(p, 3, "p")) + translation(dq)


def as_duals(dq):
    """The four dual coordinates ``(qr_i + eps qd_i)``, i = w, x, y, z."""
    qr, qd = _parts(dq)
    return [Dual(qr[i], qd[i]) for i in range(4)]


def from_duals(duals):
    """Inverse of :func:`as_duals`."""
    if len(duals) != 4:
        raise ValueError(f"expected four Dual coordinates, got {len(duals)}")
    duals = [Dual._lift(d) for d in duals]
    return sp.Matrix([d.re for d in duals] + [d.du for d in duals])
