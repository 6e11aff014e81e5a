"""Dual quaternions, screws and ScLERP.

Conventions
-----------
* A dual quaternion is a (..., 8) float64 array ``(qr_w, qr_x, qr_y, qr_z, qd_w, qd_x, qd_y, qd_z)``:
  real part ``qr`` first, dual part ``qd`` second, each a Hamilton quaternion, scalar first.
  scipy's ``RigidTransform.as_dual_quat(scalar_first=True)`` and pytransform3d's
  ``dual_quaternion_from_transform`` use this same layout.
* The pose (R, t), acting as p -> R p + t, is ``qr + eps qd`` with ``qr`` the unit quaternion of R
  and ``qd = 1/2 t qr`` (Gallo 2022, eq. (354)); Yu et al. (2023), Table 2, is computed this way.
* A *unit* dual quaternion has |qr| = 1 and qr . qd = 0 (Yu et al. eqs. (5)-(6); Gallo (352)-(353)).
  dq and -dq are the same pose. Functions that read a pose off a dual quaternion require it unit
  within ``tol`` and raise ``ValueError`` otherwise.
* Tangent space (see :func:`log`): the pure dual quaternion ``(0, phi/2, 0, rho/2)``, half the
  twist xi = (rho, phi) of :mod:`lielib.se3` (translation first), Gallo eqs. (375)-(377).
* Screws (see :func:`to_screw`): unit axis direction ``l``, moment ``m = p x l`` for any point p
  on the axis (Plücker coordinates), rotation angle ``theta`` about and translation ``d`` along
  the axis; dual angle theta + eps d, dual axis l + eps m (Yu et al. eqs. (1)-(3)).
"""

import numpy as np

from . import _check
from . import quaternion as _quat
from ._compiled import batched
from .quaternion import hamilton
from .dual import Dual
from . import dual as _dual

__all__ = [
    "from_rt", "to_rt", "from_matrix", "to_matrix", "multiply",
    "conjugate_quaternion", "conjugate_dual", "conjugate_both", "norm", "normalize",
    "act", "exp", "log", "power", "sclerp", "to_screw", "from_screw",
    "dual_rodrigues", "from_dual_rodrigues", "identity",
]

# Below this half angle the dual-quaternion exp/log use Taylor series (see _c2).
_SERIES = 0.05


# -- helpers -----------------------------------------------------------------------------------
def _parts(dq):
    return dq[..., :4], dq[..., 4:]


def _join(qr, qd):
    qr, qd = np.broadcast_arrays(qr, qd)
    return np.concatenate([qr, qd], axis=-1)


def _pure(v):
    """(..., 3) vector -> (..., 4) pure quaternion (0, v)."""
    return np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)


def _dq(dq, name):
    return _check.array(dq, name, (8,))


def _unit(dq, name="dq", tol=1e-6):
    """``dq`` as a (..., 8) unit dual quaternion: |qr| = 1 and qr . qd = 0 within ``tol``."""
    dq = _dq(dq, name)
    qr, qd = _parts(dq)
    _check.unit(qr, f"{name} real part {name}[..., :4]", 4, tol)
    study = np.abs(np.sum(qr * qd, axis=-1))
    scale = np.maximum(1.0, np.linalg.norm(qd, axis=-1))
    if np.any(study > tol * scale):
        raise ValueError(
            f"{name} is not a unit dual quaternion: qr . qd = {np.max(study):.3g}, must be 0 "
            f"(Study quadric) within tol {tol:g} (shape {dq.shape}); normalize it first"
        )
    return dq


def _c2(h):
    """(cos h - sin h / h) / h^2, Taylor series below _SERIES: -1/3 + h^2/30 - h^4/840 + h^6/45360."""
    h = np.asarray(h, dtype=np.float64)
    small = h < _SERIES
    hs = np.where(small, 1.0, h)
    direct = (np.cos(hs) - np.sin(hs) / hs) / hs**2
    h2 = h * h
    series = -1.0 / 3.0 + h2 * (1.0 / 30.0 + h2 * (-1.0 / 840.0 + h2 / 45360.0))
    return np.where(small, series, direct)


def _sinc(h):
    """sin(h)/h, exact at 0."""
    return np.sinc(np.asarray(h) / np.pi)


def _canonical(dq):
    """Choose the sign of dq (same pose) so that qr_w >= 0: rotation angle in [0, pi]."""
    return np.where(dq[..., :1] < 0, -dq, dq)


def identity(shape=()):
    """Identity dual quaternion (1, 0, 0, 0, 0, 0, 0, 0), of shape ``shape + (8,)``."""
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    e = np.zeros(shape + (8,))
    e[..., 0] = 1.0
    return e


# -- poses -------------------------------------------------------------------------------------
def from_rt(R, t):
    """Unit dual quaternion of the pose (R, t): qr = quat(R), qd = 1/2 t qr; Gallo eq. (354).

    ``R`` (..., 3, 3) rotation, ``t`` (..., 3); leading dimensions broadcast. qr_w >= 0.
    """
    R = _check.rotation(R, "R")
    t = _check.array(t, "t", (3,))
    qr = _quat.from_matrix(R)
    lead = np.broadcast_shapes(qr.shape[:-1], t.shape[:-1])
    qr = np.broadcast_to(qr, lead + (4,))
    qd = 0.5 * _quat.multiply(_pure(np.broadcast_to(t, lead + (3,))), qr)
    return _join(qr, qd)


def to_rt(dq, tol=1e-6):
    """(R, t) of a unit dual quaternion: R = R(qr), t = vec(2 qd qr*); Gallo eqs. (355)-(356)."""
    dq = _unit(dq, "dq", tol)
    qr, qd = _parts(dq)
    t = 2.0 * _quat.multiply(qd, _quat.conjugate(qr))[..., 1:]
    # qr is unit within tol; rescale it so R is orthonormal to rounding whatever tol was
    return _quat.to_matrix(qr / np.linalg.norm(qr, axis=-1, keepdims=True)), t


def from_matrix(T):
    """Unit dual quaternion of a (..., 4, 4) homogeneous transform (see :func:`from_rt`)."""
    T = _check.pose(T, "T")
    return from_rt(T[..., :3, :3], T[..., :3, 3])


def to_matrix(dq, tol=1e-6):
    """(..., 4, 4) homogeneous transform of a unit dual quaternion (see :func:`to_rt`)."""
    R, t = to_rt(dq, tol)
    T = np.zeros(t.shape[:-1] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


# -- algebra -----------------------------------------------------------------------------------
def multiply(a, b):
    """Dual quaternion product (ar + eps ad)(br + eps bd) = ar br + eps (ar bd + ad br).

    Gallo eq. (347); for poses it is composition, ``multiply(from_matrix(A), from_matrix(B)) =
    from_matrix(A @ B)`` up to sign (Gallo eq. (366)). Any dual quaternions, not only unit ones.
    """
    return _multiply(_dq(a, "a"), _dq(b, "b"))


@batched("(8),(8)->(8)")
def _multiply(a, b, ab):
    ar, ad, br, bd = a[:4], a[4:], b[:4], b[4:]
    ab[0], ab[1], ab[2], ab[3] = hamilton(ar, br)
    w1, x1, y1, z1 = hamilton(ar, bd)
    w2, x2, y2, z2 = hamilton(ad, br)
    ab[4], ab[5], ab[6], ab[7] = w1 + w2, x1 + x2, y1 + y2, z1 + z2


def conjugate_quaternion(dq):
    """Quaternion conjugate on both parts, qr* + eps qd*; Gallo eq. (350). Inverse of a unit dq."""
    dq = _dq(dq, "dq")
    qr, qd = _parts(dq)
    return _join(_quat.conjugate(qr), _quat.conjugate(qd))


def conjugate_dual(dq):
    """Dual-number conjugate, qr - eps qd; Gallo eq. (349)."""
    dq = _dq(dq, "dq")
    return _join(dq[..., :4], -dq[..., 4:])


def conjugate_both(dq):
    """Both conjugates combined, qr* - eps qd*; Gallo eq. (351). Used to act on points."""
    dq = _dq(dq, "dq")
    qr, qd = _parts(dq)
    return _join(_quat.conjugate(qr), -_quat.conjugate(qd))


def norm(dq):
    """Dual-number norm |dq| = sqrt(dq dq*) = |qr| + eps (qr . qd)/|qr|, a :class:`Dual`.

    Yu et al. eq. (4): |Q|^2 = sum of the squared dual coordinates = |qr|^2 + 2 eps qr . qd;
    Gallo (sec. 6.5.3). A unit dual quaternion has norm 1 + 0 eps. Needs qr != 0.
    """
    dq = _dq(dq, "dq")
    qr, qd = _parts(dq)
    n = np.linalg.norm(qr, axis=-1)
    if np.any(n == 0):
        raise ValueError(f"dq has a zero real part; its dual-number norm is undefined (shape {dq.shape})")
    return Dual(n, np.sum(qr * qd, axis=-1) / n)


def normalize(dq):
    """dq / |dq| by dual-number division by the dual norm (Yu et al. eq. (8)).

    qr' = qr/|qr|, qd' = qd/|qr| - qr (qr . qd)/|qr|^3: the real part scaled to unit length and the
    dual part's component along qr removed, so the Study condition qr' . qd' = 0 holds.
    """
    dq = _dq(dq, "dq")
    n = norm(dq)
    q = Dual(dq[..., :4], dq[..., 4:]) / Dual(n.re[..., None], n.du[..., None])
    return _join(q.re, q.du)


def act(dq, p, tol=1e-6):
    """Move points: dq (1 + eps p) dq^bullet = 1 + eps (R p + t); Gallo eqs. (357)-(358), Table 14.

    ``dq`` (..., 8) unit, ``p`` (..., 3); leading dimensions broadcast; returns (..., 3).
    """
    dq = _unit(dq, "dq", tol)
    p = _check.array(p, "p", (3,))
    lead = np.broadcast_shapes(dq.shape[:-1], p.shape[:-1])
    zp = _join(identity(lead)[..., :4], _pure(np.broadcast_to(p, lead + (3,))))
    out = multiply(multiply(dq, zp), conjugate_both(dq))
    return out[..., 5:]


# -- exponential and logarithm -------------------------------------------------------------------
# Mapping to lielib.se3 (translation-first twist xi = (rho, phi)), Gallo eqs. (375)-(377):
#     from_matrix(se3.exp(xi)) == exp([0, phi/2, 0, rho/2])            (up to sign)
#     log(from_matrix(T))      == [0, phi/2, 0, rho/2] with (rho, phi) = se3.log(T)
# i.e. the dual-quaternion tangent vector is the "half twist": real part phi/2, dual part rho/2,
# both as pure quaternions. It holds because from_matrix is a group homomorphism whose derivative
# at the identity maps the twist (rho, phi) to (1/2)(phi + eps rho).
def exp(v):
    """Exponential of a dual quaternion; for the pure one (0, w) + eps (0, u) it is a unit one:

        exp(w_hat) = cos(theta_hat) + sinc(theta_hat) w_hat,  w_hat = w + eps u,
        theta_hat = |w_hat| = h + eps (w . u)/h,  h = |w|,

    so qr = (cos h, sinc(h) w), qd = (-(w . u) sinc h, sinc(h) u + (w . u) c2(h) w),
    c2(h) = (cos h - sinc h)/h^2 (series below h = 0.05). This is Gallo eq. (399) with the screw
    written as a dual vector (half twist, eqs. (374)-(377)); (0, phi/2) + eps (0, rho/2) maps to
    se3.exp((rho, phi)). A nonzero dual scalar part s = (v_0, v_4) multiplies the result by
    exp(s) = e^{v_0} (1 + eps v_4) (it commutes with everything).
    """
    v = _dq(v, "v")
    w, u = v[..., 1:4], v[..., 5:8]
    h = np.linalg.norm(w, axis=-1)
    wu = np.sum(w * u, axis=-1)
    s, c2 = _sinc(h), _c2(h)
    qr = np.concatenate([np.cos(h)[..., None], s[..., None] * w], axis=-1)
    qd = np.concatenate([(-wu * s)[..., None], s[..., None] * u + (wu * c2)[..., None] * w], axis=-1)
    a = np.exp(v[..., 0])[..., None]
    b = (a[..., 0] * v[..., 4])[..., None]
    return _join(a * qr, a * qd + b * qr)


def log(dq, tol=1e-6):
    """Logarithm of a unit dual quaternion: the pure dual quaternion (0, w) + eps (0, u), (..., 8).

    The sign of dq is chosen with qr_w >= 0 (dq and -dq are one pose), so the half angle
    h = atan2(|qr_v|, qr_w) lies in [0, pi/2] and sinc(h) >= 2/pi: no division by a small number
    near angle 0 or pi. Inverting :func:`exp`:
        w = qr_v / sinc h,  w . u = -qd_w / sinc h,  u = (qd_v - (w . u) c2(h) w) / sinc h.
    Result = (0, phi/2, 0, rho/2) with (rho, phi) = se3.log of the same pose (|phi| <= pi);
    Gallo (2022), sec. 6.6 ("half transform vector", eq. (377)).
    """
    dq = _canonical(_unit(dq, "dq", tol))
    qr, qd = _parts(dq)
    vn = np.linalg.norm(qr[..., 1:], axis=-1)
    h = np.arctan2(vn, qr[..., 0])
    s = _sinc(h)[..., None]
    w = qr[..., 1:] / s
    wu = -qd[..., :1] / s
    u = (qd[..., 1:] - wu * _c2(h)[..., None] * w) / s
    z = np.zeros(w.shape[:-1] + (1,))
    return np.concatenate([z, w, z, u], axis=-1)


def power(dq, t, tol=1e-6):
    """dq^t = exp(t log dq): the screw motion of dq with angle and translation scaled by t.

    Gallo eqs. (405)-(407). ``t`` (...) broadcasts against dq's leading dimensions.
    """
    t = _check.array(t, "t", ())
    return exp(t[..., None] * log(dq, tol))


def sclerp(dq0, dq1, t, tol=1e-6):
    """Screw linear interpolation dq0 (dq0* dq1)^t; Gallo eq. (408).

    Moves at constant screw velocity from dq0 (t = 0) to dq1 (t = 1, returned up to sign),
    the short way (log picks the relative rotation angle in [0, pi]).
    """
    dq0, dq1 = _unit(dq0, "dq0", tol), _unit(dq1, "dq1", tol)
    return multiply(dq0, power(multiply(conjugate_quaternion(dq0), dq1), t, tol))


# -- screws --------------------------------------------------------------------------------------
def to_screw(dq, tol=1e-6, eps=1e-12):
    """Screw (l, m, theta, d) of a unit dual quaternion; Gallo eqs. (400)-(403).

    With the sign of dq chosen so qr_w >= 0 and s = |qr_v| = sin(theta/2):
        theta = 2 atan2(s, qr_w) in [0, pi],  l = qr_v / s,  d = -2 qd_w / s,
        m = (qd_v - (d/2) qr_w l) / s   (projected onto l's orthogonal complement).
    ``l`` (..., 3) unit, ``m`` (..., 3) = p x l, ``theta`` and ``d`` (...). m grows like 1/theta
    as the rotation vanishes (the axis recedes to infinity). Pure translation (s <= ``eps``):
    theta = 0, l = t/|t|, m = 0, d = |t| (l = (1, 0, 0), d = 0 for the identity, as pytransform3d). Gallo instead
    writes this case with infinite pitch and magnitude |t| (eqs. (386)-(390)).
    """
    dq = _canonical(_unit(dq, "dq", tol))
    qr, qd = _parts(dq)
    s = np.linalg.norm(qr[..., 1:], axis=-1)
    rot = s > eps
    ss = np.where(rot, s, 1.0)[..., None]
    theta = np.where(rot, 2.0 * np.arctan2(s, qr[..., 0]), 0.0)
    l = qr[..., 1:] / ss
    d = -2.0 * qd[..., 0] / ss[..., 0]
    m = (qd[..., 1:] - (0.5 * d * qr[..., 0])[..., None] * l) / ss
    m = m - np.sum(m * l, axis=-1, keepdims=True) * l
    # pure translation: t = 2 vec(qd qr*)
    t = 2.0 * _quat.multiply(qd, _quat.conjugate(qr))[..., 1:]
    tn = np.linalg.norm(t, axis=-1)
    lt = np.where((tn > 0)[..., None], t / np.where(tn > 0, tn, 1.0)[..., None], [1.0, 0.0, 0.0])
    l = np.where(rot[..., None], l, lt)
    m = np.where(rot[..., None], m, 0.0)
    d = np.where(rot, d, tn)
    return l, m, theta, d


def from_screw(l, m, theta, d, tol=1e-6):
    """Unit dual quaternion cos(theta_hat/2) + (l + eps m) sin(theta_hat/2), theta_hat = theta + eps d.

    Yu et al. eqs. (1)-(3), Gallo eqs. (395)-(399):
        qr = (cos(theta/2), sin(theta/2) l),
        qd = (-(d/2) sin(theta/2), sin(theta/2) m + (d/2) cos(theta/2) l).
    ``l`` (..., 3) unit, ``m`` (..., 3) with l . m = 0 (Plücker), ``theta``, ``d`` (...).
    theta = 0 is a pure translation by d l (m plays no part), so no special case is needed.
    """
    l = _check.unit(l, "l", 3, tol)
    m = _check.array(m, "m", (3,))
    theta = _check.array(theta, "theta", ())
    d = _check.array(d, "d", ())
    lead = np.broadcast_shapes(l.shape[:-1], m.shape[:-1], theta.shape, d.shape)
    lm = np.abs(np.sum(l * m, axis=-1))
    if np.any(lm > tol * np.maximum(1.0, np.linalg.norm(m, axis=-1))):
        raise ValueError(f"m must be perpendicular to l (Plücker condition l . m = 0; "
                         f"max |l . m| = {np.max(lm):.3g}, tol {tol:g}; shape {m.shape})")
    half = Dual(theta, d) * 0.5
    sn, cs = _dual.sin(half), _dual.cos(half)
    qr = np.concatenate([cs.re[..., None], sn.re[..., None] * l], axis=-1)
    qd = np.concatenate([cs.du[..., None], sn.re[..., None] * m + sn.du[..., None] * l], axis=-1)
    return _join(np.broadcast_to(qr, lead + (4,)), qd)


# -- dual Rodrigues parameters -------------------------------------------------------------------
def dual_rodrigues(dq):
    """Dual Rodrigues parameters r + eps r0 = (dual vector part) / (dual scalar part).

    Yu et al. eq. (14): R_hat_k = Q_hat_k / Q_hat_4 (their scalar-last Q_hat_4 is our scalar),
    equal to l_hat tan(theta_hat/2) (their eq. (7)), i.e.
        r  = qr_v / qr_w = tan(theta/2) l,
        r0 = (qd_v qr_w - qr_v qd_w) / qr_w^2 = tan(theta/2) m + (d/2) sec^2(theta/2) l.
    Returns (r, r0), each (..., 3). Unchanged by scaling dq with any dual number (so the same
    for dq and -dq, and for normalize(dq)); infinite at rotation angle pi (qr_w = 0: ValueError).
    """
    dq = _dq(dq, "dq")
    if np.any(dq[..., 0] == 0):
        raise ValueError(f"dq has qr_w = 0 (rotation angle pi): its dual Rodrigues parameters "
                         f"are infinite (shape {dq.shape})")
    q = Dual(dq[..., 1:4], dq[..., 5:8]) / Dual(dq[..., :1], dq[..., 4:5])
    return q.re, q.du


def from_dual_rodrigues(r, r0):
    """Unit dual quaternion (1 + r_hat) / |1 + r_hat| of dual Rodrigues parameters r + eps r0.

    Inverse of :func:`dual_rodrigues` (Yu et al. eq. (14) reversed, as their sec. 5 asks):
    the dual 4-vector (1, r_hat) divided by its dual norm sqrt(1 + r_hat . r_hat); qr_w > 0.
    """
    r = _check.array(r, "r", (3,))
    r0 = _check.array(r0, "r0", (3,))
    r, r0 = np.broadcast_arrays(r, r0)
    one = np.ones(r.shape[:-1] + (1,))
    return normalize(_join(np.concatenate([one, r], -1), np.concatenate([0 * one, r0], -1)))


# -- lines, blending (Part II, chapter "Dual numbers and dual quaternions") ---------------------
def act_line(dq, l, m, tol=1e-6):
    """Move the line with Plücker coordinates (l, m), m = p x l: dq (l + eps m) dq*.

    The line as the pure dual quaternion (0, l) + eps (0, m) is moved by the quaternion
    conjugate (not the one used for points): l' = R l, m' = R m + t x (R l). Returns (l', m').
    ``dq`` (..., 8) unit, ``l``, ``m`` (..., 3).
    """
    dq = _unit(dq, "dq", tol)
    l = _check.array(l, "l", (3,))
    m = _check.array(m, "m", (3,))
    lead = np.broadcast_shapes(dq.shape[:-1], l.shape[:-1], m.shape[:-1])
    L = _join(_pure(np.broadcast_to(l, lead + (3,))), _pure(np.broadcast_to(m, lead + (3,))))
    out = multiply(multiply(dq, L), conjugate_quaternion(dq))
    return out[..., 1:4], out[..., 5:8]


def dlb(dqs, weights, tol=1e-6):
    """Dual-quaternion linear blending: the weighted sum of unit dual quaternions, normalized.

    Kavan et al. (2008): DLB(w; q_1..q_n) = sum_i w_i q_i / |sum_i w_i q_i| with the dual-number
    norm (:func:`normalize`). Each q_i is first given the sign of q_1 (q and -q are one pose), so
    that the sum takes the short way. ``dqs`` (n, ..., 8) unit, ``weights`` (n, ...) broadcast
    against the rest; the sum of the real parts must not vanish. Unlike ScLERP, DLB of two poses
    is not a constant-speed screw motion, but it is a unit dual quaternion for any weights and
    commutes with rigid changes of frame.
    """
    dqs = _unit(dqs, "dqs", tol)
    if dqs.ndim < 2:
        raise ValueError(f"dlb: dqs must be a stack (n, ..., 8) of dual quaternions, got shape {dqs.shape}")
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
