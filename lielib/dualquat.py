"""Dual quaternions, screws and ScLERP.

Conventions:

* a dual quaternion is a (..., 8) float64 array ``(qr_w, qr_x, qr_y, qr_z, qd_w, qd_x, qd_y,
  qd_z)``: real part ``qr`` first, dual part ``qd`` second, each a Hamilton quaternion, scalar
  first (the layout of scipy's ``as_dual_quat(scalar_first=True)`` and of pytransform3d);
* the pose (R, t), acting as p -> R p + t, is ``qr + eps qd`` with ``qr`` the unit quaternion
  of R and ``qd = 1/2 t qr`` (Gallo 2022, eq. (354)); Yu et al. (2023), Table 2, is computed so;
* a *unit* dual quaternion has |qr| = 1 and qr . qd = 0 (Yu et al. eqs. (5)-(6); Gallo
  (352)-(353)); dq and -dq are the same pose. Functions that read a pose off a dual quaternion
  require it unit within ``tol`` and raise ``ValueError`` otherwise;
* tangent space (:func:`log`): the pure dual quaternion ``(0, phi/2, 0, rho/2)``, half the twist
  xi = (rho, phi) of :mod:`lielib.se3` (translation first), Gallo eqs. (375)-(377), since
  ``from_matrix`` is a homomorphism whose derivative at the identity maps (rho, phi) to
  (phi + eps rho) / 2: ``from_matrix(se3.exp(xi)) == exp((0, phi/2, 0, rho/2))`` up to sign;
* screws (:func:`to_screw`): unit axis direction ``l``, moment ``m = p x l`` for any point p on
  the axis (Plücker coordinates), angle ``theta`` about and translation ``d`` along the axis;
  dual angle theta + eps d, dual axis l + eps m (Yu et al. eqs. (1)-(3)).

Written with the dual numbers of :mod:`lielib.dual` where the formula is one of dual numbers;
the product, exp, log and the screw are per-element formulas compiled by numba.
"""

import math

import numpy as np

from . import _check, se3, so3
from . import dual as _dual
from . import quaternion as _quat
from ._compiled import batched
from .dual import Dual
from .quaternion import hamilton
from .so3 import dot

__all__ = [
    "from_rt", "to_rt", "from_matrix", "to_matrix", "multiply",
    "conjugate_quaternion", "conjugate_dual", "conjugate_both", "norm", "normalize",
    "act", "exp", "log", "power", "sclerp", "to_screw", "from_screw",
    "dual_rodrigues", "from_dual_rodrigues", "identity", "act_line", "dlb",
]

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _join(qr, qd):
    return np.concatenate(np.broadcast_arrays(qr, qd), axis=-1)


def _pure(v):
    return np.concatenate([np.zeros(np.shape(v)[:-1] + (1,)), v], axis=-1)


def _from_dual(scalar, vector):
    """The dual quaternion of a dual scalar part (...) and a dual vector part (..., 3)."""
    lead = np.broadcast_shapes(scalar.shape, vector.shape[:-1])
    part = lambda a, v: np.concatenate([np.broadcast_to(a[..., None], lead + (1,)),
                                        np.broadcast_to(v, lead + (3,))], axis=-1)
    return np.concatenate([part(scalar.re, vector.re), part(scalar.du, vector.du)], axis=-1)


def _unit(dq, name="dq", tol=1e-6):
    """``dq`` as a (..., 8) unit dual quaternion: |qr| = 1 and qr . qd = 0 within ``tol``."""
    dq = _check.array(dq, name, (8,))
    qr, qd = dq[..., :4], dq[..., 4:]
    _check.unit(qr, f"{name} real part {name}[..., :4]", 4, tol)
    study = np.abs(np.sum(qr * qd, axis=-1))
    if np.any(study > tol * np.maximum(1.0, np.linalg.norm(qd, axis=-1))):
        raise ValueError(
            f"{name} is not a unit dual quaternion: qr . qd = {np.max(study):.3g}, must be 0 "
            f"(Study quadric) within tol {tol:g} (shape {dq.shape}); normalize it first")
    return dq


def identity(shape=()):
    """The identity (1, 0, 0, 0, 0, 0, 0, 0), of shape ``shape + (8,)`` (real part first)."""
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    return np.broadcast_to(np.eye(1, 8)[0], shape + (8,)).copy()


# -- poses -------------------------------------------------------------------------------------
def from_rt(R, t):
    """Unit dual quaternion of the pose (R, t): ``qr = quat(R)``, ``qd = 1/2 (0, t) qr``;
    Gallo eq. (354). ``R`` (..., 3, 3), ``t`` (..., 3) broadcast; qr_w >= 0. -> (..., 8)."""
    qr = _quat.from_matrix(_check.rotation(R, "R"))
    qd = 0.5 * _quat.multiply(_pure(_check.array(t, "t", (3,))), qr)
    return _join(qr, qd)


def to_rt(dq, tol=1e-6):
    """(R, t) of a unit dual quaternion (..., 8): ``R = R(qr)``, ``t = vec(2 qd qr*)``;
    Gallo eqs. (355)-(356); qr rescaled to unit first, so R is orthonormal whatever tol was."""
    dq = _unit(dq, "dq", tol)
    qr, qd = dq[..., :4], dq[..., 4:]
    t = 2.0 * _quat.multiply(qd, qr * _CONJ)[..., 1:]
    return _quat.to_matrix(qr / np.linalg.norm(qr, axis=-1, keepdims=True)), t


def from_matrix(T):
    """Unit dual quaternion (..., 8) of a (..., 4, 4) pose (see :func:`from_rt`)."""
    T = _check.pose(T, "T")
    return from_rt(T[..., :3, :3], T[..., :3, 3])


def to_matrix(dq, tol=1e-6):
    """(..., 4, 4) pose of a unit dual quaternion (..., 8) (see :func:`to_rt`)."""
    return se3.from_rt(*to_rt(dq, tol))


# -- algebra -----------------------------------------------------------------------------------
def multiply(a, b):
    """Product ``(ar + eps ad)(br + eps bd) = ar br + eps (ar bd + ad br)``; Gallo eq. (347).
    For poses it is composition, ``multiply(from_matrix(A), from_matrix(B)) = from_matrix(A @ B)``
    up to sign (Gallo eq. (366)). Any dual quaternions, unit or not. (..., 8) -> (..., 8)."""
    return _multiply(_check.array(a, "a", (8,)), _check.array(b, "b", (8,)))


@batched("(8),(8)->(8)")
def _multiply(a, b, ab):
    ar, ad, br, bd = a[:4], a[4:], b[:4], b[4:]
    ab[0], ab[1], ab[2], ab[3] = hamilton(ar, br)
    w1, x1, y1, z1 = hamilton(ar, bd)
    w2, x2, y2, z2 = hamilton(ad, br)
    ab[4], ab[5], ab[6], ab[7] = w1 + w2, x1 + x2, y1 + y2, z1 + z2


def conjugate_quaternion(dq):
    """Quaternion conjugate of both parts, qr* + eps qd*; Gallo eq. (350); the inverse of a
    unit dual quaternion. (..., 8) -> (..., 8)."""
    return _check.array(dq, "dq", (8,)) * np.tile(_CONJ, 2)


def conjugate_dual(dq):
    """Dual-number conjugate, qr - eps qd; Gallo eq. (349). (..., 8) -> (..., 8)."""
    return _check.array(dq, "dq", (8,)) * np.repeat([1.0, -1.0], 4)


def conjugate_both(dq):
    """Both conjugates, qr* - eps qd*; Gallo eq. (351), the one that acts on points.
    (..., 8) -> (..., 8)."""
    return _check.array(dq, "dq", (8,)) * np.concatenate([_CONJ, -_CONJ])


def norm(dq):
    """Dual-number norm ``|dq| = sqrt(dq dq*) = |qr| + eps (qr . qd)/|qr|``, a :class:`Dual`;
    Yu et al. eq. (4): ``|Q|^2 = |qr|^2 + 2 eps qr . qd``; Gallo sec. 6.5.3. A unit dual
    quaternion has norm 1 + 0 eps. Needs qr != 0. (..., 8) -> Dual (...)."""
    dq = _check.array(dq, "dq", (8,))
    qr, qd = dq[..., :4], dq[..., 4:]
    n = np.linalg.norm(qr, axis=-1)
    if np.any(n == 0):
        raise ValueError(f"dq has a zero real part; its dual-number norm is undefined "
                         f"(shape {dq.shape})")
    return Dual(n, np.sum(qr * qd, axis=-1) / n)


def normalize(dq):
    """``dq / |dq|``, division by the dual norm (Yu et al. eq. (8)): ``qr' = qr/|qr|``,
    ``qd' = qd/|qr| - qr (qr . qd)/|qr|^3``, so that ``qr' . qd' = 0``. (..., 8) -> (..., 8)."""
    dq = _check.array(dq, "dq", (8,))
    q = Dual(dq[..., :4], dq[..., 4:]) / norm(dq)[..., None]
    return _join(q.re, q.du)


def act(dq, p, tol=1e-6):
    """Move points: ``dq (1 + eps p) dq^bullet = 1 + eps (R p + t)``; Gallo eqs. (357)-(358).
    ``dq`` (..., 8) unit (real part first), ``p`` (..., 3); leading dimensions broadcast."""
    dq = _unit(dq, "dq", tol)
    point = _join(np.eye(1, 4)[0], _pure(_check.array(p, "p", (3,))))
    return multiply(multiply(dq, point), conjugate_both(dq))[..., 5:]


# -- exponential and logarithm -------------------------------------------------------------------
def exp(v):
    """Exponential; of a pure dual quaternion ``w_hat = (0, w) + eps (0, u)`` it is unit:

        exp(w_hat) = cos(theta_hat) + (sin(theta_hat) / theta_hat) w_hat,
        theta_hat = |w_hat| = h + eps (w . u)/h,  h = |w|,

    i.e. ``qr = (cos h, s w)``, ``qd = (-(w . u) s, s u + (w . u) c w)`` with ``s = sin(h)/h``
    and ``c = s'(h)/h = (cos h - s)/h^2 = (h - sin h)/h^3 - (1 - cos h)/h^2`` (the so3
    coefficients, accurate at 0). Gallo eq. (399) with the screw as a dual vector (eqs.
    (374)-(377)). A dual scalar part ``v_0 + eps v_4`` multiplies the result by
    ``e^{v_0} (1 + eps v_4)`` (it commutes). (..., 8) -> (..., 8), real part first.
    """
    return _exp(_check.array(v, "v", (8,)))


@batched("(8)->(8)")
def _exp(v, q):
    w, u = v[1:4], v[5:8]
    h, wu = math.sqrt(dot(w, w)), dot(w, u)
    s = so3.sin_over_t(h)
    c = so3.t_minus_sin_over_t3(h) - so3.one_minus_cos_over_t2(h)
    a = math.exp(v[0])
    b = a * v[4]
    q[0], q[4] = a * math.cos(h), -a * wu * s + b * math.cos(h)
    for i in range(3):
        q[1 + i] = a * s * w[i]
        q[5 + i] = a * (s * u[i] + wu * c * w[i]) + b * s * w[i]


def log(dq, tol=1e-6):
    """Logarithm of a unit dual quaternion: the pure ``(0, w) + eps (0, u)``, (..., 8). The sign
    of dq is taken with qr_w >= 0 (one pose), so the half angle ``h = atan2(|qr_v|,
    qr_w)`` lies in [0, pi/2] and ``s = sin(h)/h >= 2/pi``; inverting :func:`exp`,
    ``w = qr_v / s``, ``w . u = -qd_w / s``, ``u = (qd_v - (w . u) c w) / s``. The result is
    ``(0, phi/2, 0, rho/2)`` with ``(rho, phi) = se3.log`` of the same pose (|phi| <= pi);
    Gallo (2022) sec. 6.6 ("half transform vector", eq. (377)). Real part first."""
    return _log(_unit(dq, "dq", tol))


@batched("(8)->(8)")
def _log(dq, v):
    sign = -1.0 if dq[0] < 0.0 else 1.0
    h = math.atan2(math.sqrt(dot(dq[1:4], dq[1:4])), sign * dq[0])
    s = so3.sin_over_t(h)
    c = so3.t_minus_sin_over_t3(h) - so3.one_minus_cos_over_t2(h)
    wu = -sign * dq[4] / s
    v[0], v[4] = 0.0, 0.0
    for i in range(3):
        v[1 + i] = sign * dq[1 + i] / s
        v[5 + i] = (sign * dq[5 + i] - wu * c * v[1 + i]) / s


def power(dq, t, tol=1e-6):
    """``dq^t = exp(t log dq)``: the screw motion of dq, angle and translation times t;
    Gallo eqs. (405)-(407). ``t`` (...) broadcasts. (..., 8) -> (..., 8), real part first."""
    t = _check.array(t, "t", ())
    return exp(t[..., None] * log(dq, tol))


def sclerp(dq0, dq1, t, tol=1e-6):
    """Screw linear interpolation ``dq0 (dq0* dq1)^t``; Gallo eq. (408). Constant screw
    velocity from dq0 (t = 0) to dq1 (t = 1, up to sign), the short way (log takes the relative
    angle in [0, pi]). (..., 8), real part first."""
    dq0, dq1 = _unit(dq0, "dq0", tol), _unit(dq1, "dq1", tol)
    return multiply(dq0, power(multiply(conjugate_quaternion(dq0), dq1), t, tol))


# -- screws --------------------------------------------------------------------------------------
def to_screw(dq, tol=1e-6, eps=1e-12):
    """Screw (l, m, theta, d) of a unit dual quaternion; Gallo eqs. (400)-(403). With the sign
    of dq taken so that qr_w >= 0 and ``s = |qr_v| = sin(theta/2)``: ``theta = 2 atan2(s, qr_w)``
    in [0, pi], ``l = qr_v / s``, ``d = -2 qd_w / s``, ``m = (qd_v - (d/2) qr_w l) / s``,
    projected onto the plane normal to l. ``l``, ``m`` (..., 3), ``theta``, ``d`` (...). m grows
    like 1/theta as the rotation vanishes (the axis recedes). Pure translation (s <= ``eps``):
    theta = 0, l = t/|t|, m = 0, d = |t| (l = (1, 0, 0), d = 0 at the identity, as
    pytransform3d); Gallo writes this case with infinite pitch (eqs. (386)-(390)). (..., 8),
    real part first."""
    out = _to_screw(_unit(dq, "dq", tol), eps)
    return out[..., 0:3], out[..., 3:6], out[..., 6], out[..., 7]


@batched("(8),()->(8)")
def _to_screw(dq, eps, screw):
    sign = -1.0 if dq[0] < 0.0 else 1.0                       # qr_w >= 0
    w, l, m = sign * dq[0], screw[0:3], screw[3:6]
    s = math.sqrt(dot(dq[1:4], dq[1:4]))
    if s > eps:
        d = -2.0 * sign * dq[4] / s
        for i in range(3):
            l[i] = sign * dq[1 + i] / s
            m[i] = (sign * dq[5 + i] - 0.5 * d * w * l[i]) / s
        ml = dot(m, l)
        for i in range(3):
            m[i] -= ml * l[i]
        screw[6], screw[7] = 2.0 * math.atan2(s, w), d
        return
    _, tx, ty, tz = hamilton(dq[4:], (dq[0], -dq[1], -dq[2], -dq[3]))   # t/2 = vec(qd qr*)
    d = 2.0 * math.sqrt(tx * tx + ty * ty + tz * tz)
    if d > 0.0:
        l[0], l[1], l[2] = 2.0 * tx / d, 2.0 * ty / d, 2.0 * tz / d
    else:
        l[0], l[1], l[2] = 1.0, 0.0, 0.0
    m[0], m[1], m[2] = 0.0, 0.0, 0.0
    screw[6], screw[7] = 0.0, d


def from_screw(l, m, theta, d, tol=1e-6):
    """``cos(theta_hat/2) + (l + eps m) sin(theta_hat/2)``, ``theta_hat = theta + eps d``: Yu
    et al. eqs. (1)-(3), Gallo eqs. (395)-(399), with the dual sine and cosine of
    :mod:`lielib.dual`, ``qr = (cos(theta/2), sin(theta/2) l)``,
    ``qd = (-(d/2) sin(theta/2), sin(theta/2) m + (d/2) cos(theta/2) l)``. ``l`` (..., 3) unit,
    ``m`` (..., 3) with l . m = 0 (Plücker), ``theta``, ``d`` (...); theta = 0 is the
    translation d l. -> (..., 8), real part first."""
    l = _check.unit(l, "l", 3, tol)
    m = _check.array(m, "m", (3,))
    lm = np.abs(np.sum(l * m, axis=-1))
    if np.any(lm > tol * np.maximum(1.0, np.linalg.norm(m, axis=-1))):
        raise ValueError(f"m must be perpendicular to l (Plücker condition l . m = 0; "
                         f"max |l . m| = {np.max(lm):.3g}, tol {tol:g}; shape {m.shape})")
    half = Dual(_check.array(theta, "theta", ()), _check.array(d, "d", ())) * 0.5
    return _from_dual(_dual.cos(half), _dual.sin(half)[..., None] * Dual(l, m))


# -- dual Rodrigues parameters -------------------------------------------------------------------
def dual_rodrigues(dq):
    """Dual Rodrigues parameters ``r + eps r0 = (dual vector part) / (dual scalar part)``: Yu
    et al. eq. (14) (their scalar-last Q_hat_4 is our scalar), ``= l_hat tan(theta_hat/2)``
    (their eq. (7)), so ``r = qr_v / qr_w = tan(theta/2) l`` and
    ``r0 = (qd_v qr_w - qr_v qd_w) / qr_w^2 = tan(theta/2) m + (d/2) sec^2(theta/2) l``. Returns
    (r, r0), each (..., 3); the same for every dual-number multiple of dq (real part first,
    (..., 8)); infinite at angle pi (qr_w = 0: ValueError)."""
    dq = _check.array(dq, "dq", (8,))
    if np.any(dq[..., 0] == 0):
        raise ValueError(f"dq has qr_w = 0 (rotation angle pi): its dual Rodrigues parameters "
                         f"are infinite (shape {dq.shape})")
    r = Dual(dq[..., 1:4], dq[..., 5:8]) / Dual(dq[..., :1], dq[..., 4:5])
    return r.re, r.du


def from_dual_rodrigues(r, r0):
    """Unit dual quaternion ``(1 + r_hat) / |1 + r_hat|`` of ``r_hat = r + eps r0``: the
    inverse of :func:`dual_rodrigues` (Yu et al. eq. (14) reversed); qr_w > 0. -> (..., 8)."""
    r_hat = Dual(_check.array(r, "r", (3,)), _check.array(r0, "r0", (3,)))
    return normalize(_from_dual(Dual(np.ones(r_hat.shape[:-1])), r_hat))


# -- lines, blending (Part II, chapter "Dual numbers and dual quaternions") ---------------------
def act_line(dq, l, m, tol=1e-6):
    """Move the line of Plücker coordinates (l, m), m = p x l: ``dq (l + eps m) dq*``. The line
    as the pure dual quaternion (0, l) + eps (0, m) is moved by the quaternion conjugate (not the
    one for points): ``l' = R l``, ``m' = R m + t x (R l)``. Returns (l', m'). ``dq`` (..., 8)
    unit, real part first; ``l``, ``m`` (..., 3)."""
    dq = _unit(dq, "dq", tol)
    line = _join(_pure(_check.array(l, "l", (3,))), _pure(_check.array(m, "m", (3,))))
    out = multiply(multiply(dq, line), conjugate_quaternion(dq))
    return out[..., 1:4], out[..., 5:8]


def dlb(dqs, weights, tol=1e-6):
    """Dual-quaternion linear blending ``sum_i w_i q_i / |sum_i w_i q_i|`` (Kavan et al. 2008)
    with the dual-number norm (:func:`normalize`). Each q_i first takes the sign of q_1 (q
    and -q are one pose), so the sum takes the short way. ``dqs`` (n, ..., 8) unit, real part
    first, each part (w, x, y, z); ``weights`` (n, ...) broadcast against the rest; the sum of
    the real parts must not vanish. Unlike ScLERP, DLB of two poses is not a constant-speed screw motion, but it is unit
    for any weights and commutes with rigid changes of frame."""
    dqs = _unit(dqs, "dqs", tol)
    if dqs.ndim < 2:
        raise ValueError(f"dlb: dqs must be a stack (n, ..., 8) of dual quaternions, "
                         f"got shape {dqs.shape}")
    w = _check.array(weights, "weights", ())
    if w.ndim < 1 or w.shape[0] != dqs.shape[0]:
        raise ValueError(f"dlb: weights must have shape (n, ...) with n = {dqs.shape[0]}, "
                         f"got shape {w.shape}")
    sign = np.where(np.sum(dqs[..., :4] * dqs[:1, ..., :4], axis=-1) < 0, -1.0, 1.0)
    total = np.sum((w * sign)[..., None] * dqs, axis=0)
    if np.any(np.linalg.norm(total[..., :4], axis=-1) <= tol):
        raise ValueError("dlb: the weighted sum has a vanishing real part (weights cancel); "
                         f"no pose to normalize to (shape {dqs.shape})")
    return normalize(total)
