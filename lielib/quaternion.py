"""Quaternions: Hamilton product, scalar first ``q = (w, x, y, z)``.

A unit quaternion rotates a vector by the double product ``q v q*`` (Gallo 2022, Eq. 250),
so ``to_matrix(q) @ v == rotate(q, v)`` and ``multiply(p, q)`` is "first q, then p".
``q`` and ``-q`` are the same rotation; ``from_matrix`` returns the canonical one, ``w >= 0``.

``exp`` and ``log`` are those of the pure quaternion ``(0, v)``, with ``v`` the "half rotation
vector" ``h = r/2`` of Gallo (2022), Eqs. 260-264: the rotation vector ``r`` of ``lielib.so3`` is
``2 * log(q)``.

Batched: leading dimensions broadcast, the trailing ``(4,)`` is the quaternion.
"""

import math

import numpy as np

from . import _check, so3
from ._compiled import batched, formula
from .so3 import dot

__all__ = [
    "multiply", "conjugate", "norm", "normalize", "inverse", "canonical",
    "to_matrix", "from_matrix", "exp", "log", "rotate", "left_matrix", "right_matrix",
    "from_scalar_last", "to_scalar_last", "from_axis_angle", "hamilton",
    "derivative", "angular_velocity", "slerp",
]


def _unit(q, name="q"):
    # Rescaling after the tolerance check keeps a product orthonormal to rounding even for a
    # quaternion that is unit only to 1e-6 (e.g. read from a file with few digits).
    q = _check.unit(q, name, 4)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@formula
def hamilton(p, q):
    """The Hamilton product ``p q`` of two (w, x, y, z) quaternions, as a tuple of 4 numbers."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def multiply(p, q):
    """Hamilton product ``p q`` of (w, x, y, z) quaternions (Gallo 2022, Eq. 245):
    ``(p q)_w = p_w q_w - p_v . q_v``, ``(p q)_v = p_w q_v + q_w p_v + p_v x q_v``;
    ``i j = k``, ``j k = i``, ``k i = j``, ``i^2 = j^2 = k^2 = ijk = -1``."""
    return _multiply(_check.array(p, "p", (4,)), _check.array(q, "q", (4,)))


@batched("(4),(4)->(4)")
def _multiply(p, q, pq):
    pq[0], pq[1], pq[2], pq[3] = hamilton(p, q)


def conjugate(q):
    """Conjugate ``q* = (w, -x, -y, -z)`` of ``q = (w, x, y, z)``; ``(p q)* = q* p*`` (Gallo
    2022, Sec. 5.4.2)."""
    return _check.array(q, "q", (4,)) * np.array([1.0, -1.0, -1.0, -1.0])


def norm(q):
    """Norm ``|q| = sqrt(w^2 + x^2 + y^2 + z^2)`` of ``q = (w, x, y, z)``, i.e. ``q q* = |q|^2``;
    shape ``(...)``."""
    return np.linalg.norm(_check.array(q, "q", (4,)), axis=-1)


def normalize(q):
    """``q / |q|`` for nonzero ``q = (w, x, y, z)``."""
    q = _check.array(q, "q", (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError(f"q must be nonzero to be normalized (shape {q.shape})")
    return q / n


def inverse(q):
    """Inverse of any nonzero quaternion ``q = (w, x, y, z)``, ``q^-1 = q* / |q|^2`` (Gallo
    2022, Sec. 5.4.2)."""
    q = _check.array(q, "q", (4,))
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    if np.any(n2 == 0.0):
        raise ValueError(f"q must be nonzero to have an inverse (shape {q.shape})")
    return conjugate(q) / n2


def canonical(q):
    """The sign of ``q = (w, x, y, z)`` with ``w > 0``; when ``w == 0``, the first nonzero of
    x, y, z is > 0. ``q`` and ``-q`` are the same rotation; this picks one, as scipy's
    ``as_quat(canonical=True)``."""
    q = _check.array(q, "q", (4,))
    first = np.argmax(q != 0.0, axis=-1)[..., None]  # index of the first nonzero component
    lead = np.take_along_axis(q, first, axis=-1)
    return np.where(lead < 0.0, -q, q)


def to_matrix(q):
    """Rotation matrix of a unit quaternion ``q = (w, x, y, z)``, ``R v = q v q*`` (Gallo 2022,
    Eq. 250): ``R = (w^2 - |u|^2) I + 2 u u^T + 2 w [u]_x`` with ``u = (x, y, z)``, written with
    ``w^2 + |u|^2 = |q|^2`` as ``I + (2 / |q|^2) (w [u]_x + [u]_x^2)``, which keeps the matrix
    orthonormal to rounding for a quaternion that is unit only to 1e-6 (read from a file)."""
    return _to_matrix(_check.unit(q, "q", 4))


@batched("(4)->(3,3)")
def _to_matrix(q, R):
    s = 2.0 / (q[0] * q[0] + dot(q[1:], q[1:]))
    so3.i_plus_hat(s * q[0], s, q[1:], R)


def from_matrix(R):
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix by Shepperd's method, canonical
    sign (see :func:`canonical`). From ``4 w^2 = 1 + tr R`` and ``4 x^2 = 1 + 2 R_00 - tr R``
    (same for y, z) take the largest of the four, then the others from the off-diagonal sums
    and differences, e.g. ``4 w x = R_21 - R_12``, ``4 x y = R_01 + R_10`` (Shepperd 1978,
    J. Guid. Control 1(3)). Dividing by the largest component keeps the result accurate near
    angle pi, where w -> 0."""
    return _from_matrix(_check.rotation(R, "R"))


@batched("(3,3)->(4)")
def _from_matrix(R, q):
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    k = 0                                   # 4 q_k q: the candidate of the largest component
    for i in range(3):
        if R[i, i] > (tr if k == 0 else R[k - 1, k - 1]):
            k = i + 1
    if k == 0:
        q[0], q[1], q[2], q[3] = 1 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    elif k == 1:
        q[0], q[1], q[2], q[3] = R[2, 1] - R[1, 2], 1 + 2 * R[0, 0] - tr, R[0, 1] + R[1, 0], \
            R[0, 2] + R[2, 0]
    elif k == 2:
        q[0], q[1], q[2], q[3] = R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1 + 2 * R[1, 1] - tr, \
            R[1, 2] + R[2, 1]
    else:
        q[0], q[1], q[2], q[3] = R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], \
            1 + 2 * R[2, 2] - tr
    n = math.sqrt(q[0] * q[0] + dot(q[1:], q[1:]))
    lead = 0
    while lead < 3 and q[lead] == 0.0:
        lead += 1
    if q[lead] < 0.0:
        n = -n
    for i in range(4):
        q[i] /= n


def exp(v):
    """Quaternion exponential of the pure quaternion ``(0, v)``: ``(cos|v|, (sin|v|/|v|) v)``,
    scalar first. ``v`` has shape ``(..., 3)``; the result rotates by the angle ``2|v|`` about
    ``v/|v|`` (Gallo 2022, Eqs. 249, 264). ``exp(r / 2)`` is the quaternion of the rotation
    vector ``r``. ``sin|v|/|v|`` is :func:`lielib.so3.sin_over_t`, accurate at and near 0."""
    return _exp(_check.array(v, "v", (3,)))


@batched("(3)->(4)")
def _exp(v, q):
    t = math.sqrt(dot(v, v))
    k = so3.sin_over_t(t)
    q[0], q[1], q[2], q[3] = math.cos(t), k * v[0], k * v[1], k * v[2]


def log(q):
    """Logarithm of a unit quaternion ``q = (w, x, y, z)``: ``v`` with ``exp(v) == q``,
    ``v = (atan2(|q_v|, w) / |q_v|) q_v``, so ``|v|`` lies in [0, pi] and ``2 v`` is the rotation
    vector (Gallo 2022, Eqs. 265-266, with atan2 so that w < 0 maps to ``|v| > pi/2``). atan2 is
    accurate to rounding for small ``|q_v|``, so the ratio needs no series; at ``q_v = 0`` it is
    its limit ``1 / w``. Apply ``canonical`` first for a rotation angle ``2|v| <= pi``. For
    ``q = -1`` the direction is undefined; ``(pi, 0, 0)`` is returned. ``q`` is divided by its
    norm first (it must be unit within 1e-6)."""
    return _log(_check.unit(q, "q", 4))


@batched("(4)->(3)")
def _log(q, v):
    n = math.sqrt(q[0] * q[0] + dot(q[1:], q[1:]))
    w, s = q[0] / n, math.sqrt(dot(q[1:], q[1:])) / n
    if s > 0.0:
        k = math.atan2(s, w) / (s * n)
    elif w > 0.0:
        k = 1.0 / (w * n)
    else:
        v[0], v[1], v[2] = math.pi, 0.0, 0.0
        return
    v[0], v[1], v[2] = k * q[1], k * q[2], k * q[3]


def rotate(q, v):
    """Rotate ``v`` (..., 3) by the unit quaternion ``q = (w, x, y, z)``: the vector part of
    ``q (0, v) q*``. Expanded: ``v + 2 w (u x v) + 2 u x (u x v)`` with ``u = q_v`` (Gallo 2022,
    Eq. 250), i.e. ``(I + 2 w [u]_x + 2 [u]_x^2) v``; the factor 2 is ``2 / |q|^2``, which
    makes ``q`` unit to rounding."""
    return _rotate(_check.unit(q, "q", 4), _check.array(v, "v", (3,)))


@batched("(4),(3)->(3)")
def _rotate(q, v, out):
    s = 2.0 / (q[0] * q[0] + dot(q[1:], q[1:]))
    so3.i_plus_hat_times(s * q[0], s, q[1:], v, out)


def left_matrix(q):
    """4x4 ``[q]_L`` with ``multiply(q, p) == left_matrix(q) @ p`` for (w, x, y, z) quaternions
    (Gallo 2022, Eq. 246): its column j is ``q e_j``, the product with the j-th unit quaternion.
    (..., 4) -> (..., 4, 4)."""
    q = _check.array(q, "q", (4,))
    return np.swapaxes(multiply(q[..., None, :], np.eye(4)), -1, -2)


def right_matrix(q):
    """4x4 ``[q]_R`` with ``multiply(p, q) == right_matrix(q) @ p`` for (w, x, y, z) quaternions
    (Gallo 2022, Eq. 246): its column j is ``e_j q``. (..., 4) -> (..., 4, 4)."""
    q = _check.array(q, "q", (4,))
    return np.swapaxes(multiply(np.eye(4), q[..., None, :]), -1, -2)


def from_scalar_last(q):
    """``(x, y, z, w)`` -> ``(w, x, y, z)``, e.g. from scipy's default ``as_quat()``."""
    return np.roll(_check.array(q, "q", (4,)), 1, axis=-1)


def to_scalar_last(q):
    """``(w, x, y, z)`` -> ``(x, y, z, w)``, e.g. for scipy's default ``from_quat()``."""
    return np.roll(_check.array(q, "q", (4,)), -1, axis=-1)


def from_axis_angle(axis, angle):
    """Unit quaternion ``(cos(angle/2), sin(angle/2) axis)`` (scalar first) of a rotation about a
    unit axis."""
    return exp(0.5 * _check.array(angle, "angle", ())[..., None] * _check.unit(axis, "axis", 3))


# -- kinematics and interpolation --------------------------------------------------------------
def derivative(q, omega, frame="body"):
    """Time derivative of the unit quaternion ``q = (w, x, y, z)`` turning at the angular
    velocity ``omega``: ``dq/dt = 1/2 q (0, omega_B)`` (``frame="body"``) or
    ``dq/dt = 1/2 (0, omega_N) q`` (``frame="space"``); Gallo (2022), eq. (269).
    (..., 4), (..., 3) -> (..., 4)."""
    if frame not in ("body", "space"):
        raise ValueError(f"frame must be 'body' or 'space', got {frame!r}")
    q = _unit(q)
    w = _check.array(omega, "omega", (3,))
    pure = np.concatenate([np.zeros(w.shape[:-1] + (1,)), w], axis=-1)
    return 0.5 * (multiply(q, pure) if frame == "body" else multiply(pure, q))


def angular_velocity(q, qdot, frame="body"):
    """The angular velocity of ``q = (w, x, y, z)`` moving at ``qdot``: ``omega_B = 2 q* qdot``
    (body) or ``omega_N = 2 qdot q*`` (space), vector parts (Gallo 2022, eqs. (267)-(268)).
    ``qdot`` must be tangent to the unit sphere at ``q`` (``q . qdot = 0``), or the scalar
    part, which is dropped, would not be 0. (..., 4), (..., 4) -> (..., 3)."""
    if frame not in ("body", "space"):
        raise ValueError(f"frame must be 'body' or 'space', got {frame!r}")
    q = _unit(q)
    qdot = _check.array(qdot, "qdot", (4,))
    radial = np.abs(np.sum(q * qdot, axis=-1))
    if np.any(radial > 1e-6 * np.maximum(1.0, np.linalg.norm(qdot, axis=-1))):
        raise ValueError(f"qdot is not tangent to the unit sphere at q: q . qdot = "
                         f"{np.max(radial):.3g} (shape {qdot.shape})")
    prod = multiply(conjugate(q), qdot) if frame == "body" else multiply(qdot, conjugate(q))
    return 2.0 * prod[..., 1:]


def slerp(q0, q1, t, shortest=True):
    """Spherical linear interpolation ``q(t) = q0 (q0* q1)^t = q0 exp(t log(q0* q1))`` of
    (w, x, y, z) quaternions; Gallo (2022) eqs. (277)-(278). ``q1`` and ``-q1`` are the same
    rotation; with ``shortest`` (the default) ``-q1`` is used when ``q0 . q1 < 0``, so that the
    path turns by the smaller angle (at most pi); with ``shortest=False`` the given sign is kept
    and the path may turn the long way round (up to 2 pi). ``t`` broadcasts against the batch
    shape. -> (..., 4)."""
    q0, q1 = _unit(q0, "q0"), _unit(q1, "q1")
    t = _check.array(t, "t", ())
    if shortest:
        q1 = np.where((np.sum(q0 * q1, axis=-1) < 0.0)[..., None], -q1, q1)
    return multiply(q0, exp(t[..., None] * log(multiply(conjugate(q0), q1))))
