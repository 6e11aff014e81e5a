"""Quaternions: Hamilton product, scalar first ``q = (w, x, y, z)``.

A unit quaternion rotates a vector by the double product ``q v q*`` (Gallo 2022, Eq. 250),
so ``to_matrix(q) @ v == rotate(q, v)`` and ``multiply(p, q)`` is "first q, then p".
``q`` and ``-q`` are the same rotation; ``from_matrix`` returns the canonical one, ``w >= 0``.

The exponential here is the quaternion exponential of the pure quaternion ``(0, v)``:
``exp(v) = (cos|v|, sin|v| v/|v|)`` rotates by the angle ``2|v|`` about ``v/|v|`` (Gallo 2022,
Eqs. 260-264: the "half rotation vector" ``h = r/2``). The rotation vector ``r`` of
``lielib.so3`` is ``2 * log(q)``.

Batched: leading dimensions broadcast, the trailing ``(4,)`` is the quaternion.
"""

import numpy as np

from lielib import _check, _kernels

__all__ = [
    "multiply", "conjugate", "norm", "normalize", "inverse", "canonical",
    "to_matrix", "from_matrix", "exp", "log", "rotate", "left_matrix", "right_matrix",
    "from_scalar_last", "to_scalar_last", "from_axis_angle",
]

# Below this |v| (or |q_v|) the closed forms are replaced by their Taylor series: the series'
# first omitted term is below 1e-21 there, and it removes the 0/0 at the identity.
_SMALL = 1e-3


def _parts(q):
    return q[..., 0], q[..., 1], q[..., 2], q[..., 3]


def multiply(p, q):
    """Hamilton product ``p q`` (Gallo 2022, Eq. 245).

    ``(p q)_w = p_w q_w - p_v . q_v``, ``(p q)_v = p_w q_v + q_w p_v + p_v x q_v``;
    ``i j = k``, ``j k = i``, ``k i = j``, ``i^2 = j^2 = k^2 = ijk = -1``.
    """
    p = _check.array(p, "p", (4,))
    q = _check.array(q, "q", (4,))
    pw, px, py, pz = _parts(p)
    qw, qx, qy, qz = _parts(q)
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def conjugate(q):
    """Conjugate ``q* = (w, -x, -y, -z)``; ``(p q)* = q* p*`` (Gallo 2022, Sec. 5.4.2)."""
    q = _check.array(q, "q", (4,))
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def norm(q):
    """Norm ``|q| = sqrt(w^2 + x^2 + y^2 + z^2)``, i.e. ``q q* = |q|^2``; shape ``(...)``."""
    return np.linalg.norm(_check.array(q, "q", (4,)), axis=-1)


def normalize(q):
    """``q / |q|`` for nonzero ``q``."""
    q = _check.array(q, "q", (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError(f"q must be nonzero to be normalized (shape {q.shape})")
    return q / n


def inverse(q):
    """Inverse of any nonzero quaternion, ``q^-1 = q* / |q|^2`` (Gallo 2022, Sec. 5.4.2)."""
    q = _check.array(q, "q", (4,))
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    if np.any(n2 == 0.0):
        raise ValueError(f"q must be nonzero to have an inverse (shape {q.shape})")
    return conjugate(q) / n2


def canonical(q):
    """The sign of ``q`` with ``w > 0``; when ``w == 0``, the first nonzero of x, y, z is > 0.

    ``q`` and ``-q`` are the same rotation; this picks one, as scipy's ``as_quat(canonical=True)``.
    """
    q = _check.array(q, "q", (4,))
    nonzero = q != 0.0
    first = np.argmax(nonzero, axis=-1)[..., None]  # index of the first nonzero component
    lead = np.take_along_axis(q, first, axis=-1)
    return np.where(lead < 0.0, -q, q)


def _unit(q, name="q"):
    # Rescaling after the tolerance check keeps the output orthonormal to rounding even for a
    # quaternion that is unit only to 1e-6 (e.g. read from a file with few digits).
    q = _check.unit(q, name, 4)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def to_matrix(q):
    """Rotation matrix of a unit quaternion, ``R v = q v q*`` (Gallo 2022, Eq. 250).

    ``R = (w^2 - |u|^2) I + 2 u u^T + 2 w [u]_x`` with ``u = (x, y, z)``.
    """
    w, x, y, z = _parts(_unit(q))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def from_matrix(R):
    """Unit quaternion of a rotation matrix by Shepperd's method, canonical sign ``w >= 0``.

    From ``4 w^2 = 1 + tr R`` and ``4 x^2 = 1 + 2 R_00 - tr R`` (same for y, z) take the largest
    of the four, then the others from the off-diagonal sums and differences, e.g.
    ``4 w x = R_21 - R_12``, ``4 x y = R_01 + R_10`` (Shepperd 1978, J. Guid. Control 1(3)).
    Dividing by the largest component keeps the result accurate near angle pi, where w -> 0.
    """
    R = _check.rotation(R, "R")
    r = R.reshape(R.shape[:-2] + (9,))
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = (r[..., i] for i in range(9))
    tr = r00 + r11 + r22
    # Row k is 4 q_k q, the candidate obtained by dividing through by component k.
    cand = np.stack([
        np.stack([1 + tr, r21 - r12, r02 - r20, r10 - r01], axis=-1),
        np.stack([r21 - r12, 1 + 2 * r00 - tr, r01 + r10, r02 + r20], axis=-1),
        np.stack([r02 - r20, r01 + r10, 1 + 2 * r11 - tr, r12 + r21], axis=-1),
        np.stack([r10 - r01, r02 + r20, r12 + r21, 1 + 2 * r22 - tr], axis=-1),
    ], axis=-2)
    k = np.argmax(np.stack([tr, r00, r11, r22], axis=-1), axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    return canonical(q / np.linalg.norm(q, axis=-1, keepdims=True))


def exp(v):
    """Quaternion exponential of the pure quaternion ``(0, v)``: ``(cos|v|, sin|v| v/|v|)``.

    ``v`` has shape ``(..., 3)``; the result rotates by the angle ``2|v|`` about ``v/|v|``
    (Gallo 2022, Eqs. 249, 264). ``exp(r / 2)`` is the quaternion of the rotation vector ``r``.
    Below |v| = 1e-3, ``sin|v|/|v| = 1 - |v|^2/6 + |v|^4/120``.
    """
    v = _check.array(v, "v", (3,))
    t = np.linalg.norm(v, axis=-1)
    t2 = t * t
    small = t < _SMALL
    safe = np.where(small, 1.0, t)
    sinc = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(safe) / safe)
    return np.concatenate([np.cos(t)[..., None], sinc[..., None] * v], axis=-1)


def log(q):
    """Logarithm of a unit quaternion: ``v`` with ``exp(v) == q``, ``|v| = atan2(|q_v|, w)``.

    ``v = atan2(|q_v|, w) q_v / |q_v|``, so ``|v|`` lies in [0, pi] and ``2 v`` is the rotation
    vector (Gallo 2022, Eqs. 265-266, with atan2 so that w < 0 maps to ``|v| > pi/2``).
    Apply ``canonical`` first for a rotation angle ``2|v| <= pi``. For ``q = -1`` the direction is
    undefined; ``(pi, 0, 0)`` is returned. Near the identity,
    ``atan(s/w)/s = (1 - t^2/3 + t^4/5) / w`` with ``s = |q_v|``, ``t = s / w``.
    """
    q = _unit(q)
    w, u = q[..., 0], q[..., 1:]
    s = np.linalg.norm(u, axis=-1)
    near_id = (s < _SMALL) & (w > 0.0)
    near_minus_one = s == 0.0  # only w < 0 is left once near_id is taken
    safe_s = np.where(near_id | near_minus_one, 1.0, s)
    safe_w = np.where(near_id, w, 1.0)
    t2 = (s / safe_w) ** 2
    ratio = np.where(near_id, (1.0 - t2 / 3.0 + t2 * t2 / 5.0) / safe_w,
                     np.arctan2(s, w) / safe_s)
    v = ratio[..., None] * u
    return np.where((near_minus_one & ~near_id)[..., None], np.array([np.pi, 0.0, 0.0]), v)


def rotate(q, v):
    """Rotate ``v`` (..., 3) by the unit quaternion ``q``: the vector part of ``q (0, v) q*``.

    Expanded: ``v + 2 w (u x v) + 2 u x (u x v)`` with ``u = q_v`` (Gallo 2022, Eq. 250); the
    last two terms are divided by ``|q|^2``, which makes ``q`` unit to rounding.
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)

    def validate():
        _unit(q)
        _check.array(v, "v", (3,))

    return _kernels.blocked(_rotate_block, (q, v), ((4,), (3,)), (3,), validate, finite=(1,))


def _rotate_block(q, v, out, check, ws):
    Q = _kernels.soa(q, 1, ws, cyclic=1)        # rows w, x, y, z, x, y: u = Q[1:6] is cyclic
    V = _kernels.soa(v, 1, ws, cyclic=0)
    sq = np.multiply(Q[:4], Q[:4], out=ws(4))
    n2 = np.add(sq[0], sq[1], out=sq[0])
    n2 += sq[2]
    n2 += sq[3]                               # |q|^2
    if check:
        lo, hi = _check.unit_bounds()
        if not (n2.min() >= lo and n2.max() <= hi):    # not unit, or NaN, or inf
            return False
    uv = ws(5)                                # u x v, cyclic
    _kernels.cross(Q[1:6], V, ws, out=uv[:3])
    uv[3:] = uv[:2]
    res = _kernels.cross(Q[1:6], uv, ws)        # u x (u x v)
    res += np.multiply(Q[0], uv[:3], out=ws(3))
    res *= np.divide(2.0, n2, out=n2)
    np.add(V[:3], res, out=out.T)
    return True


def left_matrix(q):
    """4x4 ``[q]_L`` with ``multiply(q, p) == left_matrix(q) @ p`` (Gallo 2022, Eq. 246)."""
    q = _check.array(q, "q", (4,))
    w, x, y, z = _parts(q)
    return np.stack([
        np.stack([w, -x, -y, -z], axis=-1),
        np.stack([x, w, -z, y], axis=-1),
        np.stack([y, z, w, -x], axis=-1),
        np.stack([z, -y, x, w], axis=-1),
    ], axis=-2)


def right_matrix(q):
    """4x4 ``[q]_R`` with ``multiply(p, q) == right_matrix(q) @ p`` (Gallo 2022, Eq. 246)."""
    q = _check.array(q, "q", (4,))
    w, x, y, z = _parts(q)
    return np.stack([
        np.stack([w, -x, -y, -z], axis=-1),
        np.stack([x, w, z, -y], axis=-1),
        np.stack([y, -z, w, x], axis=-1),
        np.stack([z, y, -x, w], axis=-1),
    ], axis=-2)


def from_scalar_last(q):
    """``(x, y, z, w)`` -> ``(w, x, y, z)``, e.g. from scipy's default ``as_quat()``."""
    return np.roll(_check.array(q, "q", (4,)), 1, axis=-1)


def to_scalar_last(q):
    """``(w, x, y, z)`` -> ``(x, y, z, w)``, e.g. for scipy's default ``from_quat()``."""
    return np.roll(_check.array(q, "q", (4,)), -1, axis=-1)


def from_axis_angle(axis, angle):
    """Unit quaternion ``(cos(angle/2), sin(angle/2) axis)`` of a rotation about a unit axis."""
    return exp(0.5 * _check.array(angle, "angle", ())[..., None] * _check.unit(axis, "axis", 3))


# ---------------------------------------------------------------------------------------------
# Kinematics and interpolation (appended for Part I; plain numpy)

__all__ += ["derivative", "angular_velocity", "slerp"]
_FRAMES = ("body", "space")


def derivative(q, omega, frame="body"):
    """Time derivative of the unit quaternion ``q`` turning at the angular velocity ``omega``.

    ``frame="body"``: ``dq/dt = 1/2 q (0, omega_B)``; ``frame="space"``:
    ``dq/dt = 1/2 (0, omega_N) q`` (Gallo 2022, eq. (269)). (..., 4), (..., 3) -> (..., 4).
    """
    if frame not in _FRAMES:
        raise ValueError(f"frame must be 'body' or 'space', got {frame!r}")
    q = _unit(q)
    w = _check.array(omega, "omega", (3,))
    pure = np.concatenate([np.zeros(w.shape[:-1] + (1,)), w], axis=-1)
    return 0.5 * (multiply(q, pure) if frame == "body" else multiply(pure, q))


def angular_velocity(q, qdot, frame="body"):
    """The angular velocity of ``q`` moving at ``qdot``: ``omega_B = 2 q* qdot`` (body) or
    ``omega_N = 2 qdot q*`` (space), vector parts (Gallo 2022, eqs. (267)-(268)).

    ``qdot`` must be tangent to the unit sphere at ``q`` (``q . qdot = 0``), or the scalar
    part, which is dropped, would not be 0. (..., 4), (..., 4) -> (..., 3).
    """
    if frame not in _FRAMES:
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
    """Spherical linear interpolation ``q(t) = q0 (q0* q1)^t = q0 exp(t log(q0* q1))``.

    Gallo (2022) eqs. (277)-(278). ``q1`` and ``-q1`` are the same rotation; with ``shortest``
    (the default) ``-q1`` is used when ``q0 . q1 < 0``, so that the path turns by the smaller
    angle (at most pi); with ``shortest=False`` the given sign is kept and the path may turn the
    long way round (up to 2 pi). ``t`` broadcasts against the batch shape. -> (..., 4).
    """
    q0, q1 = _unit(q0, "q0"), _unit(q1, "q1")
    t = _check.array(t, "t", ())
    if shortest:
        q1 = np.where((np.sum(q0 * q1, axis=-1) < 0.0)[..., None], -q1, q1)
    v = log(multiply(conjugate(q0), q1))
    return multiply(q0, exp(t[..., None] * v))
