"""The rigid-motion group SE(3): homogeneous matrices and twists.

Conventions (the book's conventions page states them all):

* a pose is a (4, 4) matrix ``T = [[R, t], [0, 1]]`` acting on points, ``p' = R p + t``;
* the tangent vector is ``xi = (rho, phi)``, translation part FIRST, as in Gallo (2022)
  eq. (334) (``tau = [s, r]``) and Barfoot; ``Exp(xi) = expm(hat(xi)) = [[Exp(phi), V(phi) rho],
  [0, 1]]`` with ``V = J_l`` of SO(3). Libraries that order twists (omega, v) -- scipy's
  ``RigidTransform.from_exp_coords``, pytransform3d, Modern Robotics -- are the swapped order;
* perturbations are right (local) by default: ``plus(T, xi) = T Exp(xi)``,
  ``minus(X, Y) = Log(X^-1 Y)``; the left (global) ones carry ``_left``;
* Jacobians follow ``Exp(xi + d) ~ Exp(xi) Exp(J_r(xi) d) ~ Exp(J_l(xi) d) Exp(xi)``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.

Sources: E. Gallo (2022), sections 6.3-6.4 (homogeneous matrix, exp, log), 6.8 (plus/minus),
6.11 (adjoint) and 6.13 with eq. (441) and Table 16 (Jacobians, Barfoot's Q matrix) --
``seeds/002_16dc2a4a14007e59.txt``.

Speed. ``exp``, ``log``, ``compose`` and ``act`` are per-element formulas compiled by numba
(:mod:`lielib._compiled`) on those of :mod:`lielib.so3`; the translation parts are
``J v = v + b phi x v + c hat(phi)^2 v`` (:func:`lielib.so3.i_plus_hat_times`), no matrix formed.
"""

import math
from fractions import Fraction
from math import factorial

import numpy as np

from . import _check, so3
from ._compiled import batched, formula
from .so3 import dot, i_plus_hat, i_plus_hat_times, series

__all__ = [
    "hat", "vee", "exp", "log", "adjoint",
    "jac_right", "jac_left", "jac_right_inv", "jac_left_inv", "q_matrix",
    "compose", "inverse", "act", "from_rt", "to_rt",
    "plus", "minus", "plus_left", "minus_left", "interpolate", "random", "q_coefficients",
    "power", "space_twist", "body_twist", "curly_hat", "bch",
]

#: Tolerance for arguments that must be poses (rotation block and bottom row).
POSE_TOL = so3.ROTATION_TOL
#: Below this angle the last two coefficients of Q (eq. 441) are their Taylor series; their
#: closed forms cancel like t^4 and need a larger threshold than the SO(3) ones.
SERIES_BELOW_Q = 2.0

# Taylor coefficients in powers of t^2 (entire functions; 14 terms truncate below 1e-18 at t = 2).
#: (t^2 + 2 cos t - 2) / (2 t^4) = sum_k (-1)^k t^(2k) / (2k + 4)!
Q2_SERIES = tuple(float(Fraction((-1) ** k, factorial(2 * k + 4))) for k in range(14))
#: (2 t - 3 sin t + t cos t) / (2 t^5) = sum_k (-1)^k (k + 1) t^(2k) / (2k + 5)!
Q3_SERIES = tuple(float(Fraction((-1) ** k * (k + 1), factorial(2 * k + 5))) for k in range(14))


@formula
def q_coefficients(t):
    """The coefficients of Barfoot's Q (see :func:`q_matrix`) at the angle ``t``:
    ``((t - sin t)/t^3, (t^2 + 2 cos t - 2)/(2 t^4), (2 t - 3 sin t + t cos t)/(2 t^5))``, the
    last two from Q2_SERIES and Q3_SERIES below SERIES_BELOW_Q."""
    c1 = so3.t_minus_sin_over_t3(t)
    if t < SERIES_BELOW_Q:
        return c1, series(Q2_SERIES, t * t), series(Q3_SERIES, t * t)
    s, c = math.sin(t), math.cos(t)
    return (c1, (t * t + 2.0 * c - 2.0) / (2.0 * t ** 4),
            (2.0 * t - 3.0 * s + t * c) / (2.0 * t ** 5))


@batched("(3)->(3)")
def _q_coefficients(phi, out):
    out[0], out[1], out[2] = q_coefficients(math.sqrt(dot(phi, phi)))


def _split(xi, name="xi"):
    xi = _check.array(xi, name, (6,))
    return xi, xi[..., :3], xi[..., 3:]


def _blocks(A, B, C):
    """The 6x6 block matrices ``[[A, B], [0, C]]`` of (..., 3, 3) blocks (they broadcast)."""
    A, B, C = np.broadcast_arrays(A, B, C)
    return np.concatenate([np.concatenate([A, B], -1),
                           np.concatenate([np.zeros_like(A), C], -1)], -2)


# -- Lie algebra -------------------------------------------------------------------------------
def hat(xi):
    """Twist matrix ``hat(xi) = [[hat(phi), rho], [0, 0]]`` of ``xi = (rho, phi)``; Gallo (2022)
    eq. (328). (..., 6) -> (..., 4, 4)."""
    xi, rho, phi = _split(xi)
    X = np.zeros(xi.shape[:-1] + (4, 4))
    X[..., :3, :3], X[..., :3, 3] = so3.hat(phi), rho
    return X


def vee(X):
    """``(rho, phi)`` of a twist matrix: ``rho = X[:3, 3]``, ``phi = so3.vee(X[:3, :3])`` (the
    skew part of the rotation block, see :func:`lielib.so3.vee`); the bottom row is ignored.
    (..., 4, 4) -> (..., 6)."""
    X = _check.array(X, "X", (4, 4))
    return np.concatenate([X[..., :3, 3], so3.vee(X[..., :3, :3])], axis=-1)


# -- exponential and logarithm -----------------------------------------------------------------
def exp(xi):
    """``Exp(rho, phi) = [[Exp(phi), J_l(phi) rho], [0, 1]]``. (..., 6) -> (..., 4, 4). Gallo
    (2022) eq. (335) writes the translation as ``((I - Exp(r)) hat(r) s + r r^T s)/|r|^2``,
    which equals ``J_l(r) s`` and is 0/0 at r = 0 (his eq. 336); ``J_l`` has a series there."""
    return _exp(_check.array(xi, "xi", (6,)))


@batched("(6)->(4,4)")
def _exp(xi, T):
    rho, phi = xi[:3], xi[3:]
    t = math.sqrt(dot(phi, phi))
    a, b = so3.rodrigues_coefficients(t)
    i_plus_hat(a, b, phi, T[:3, :3])                                    # Exp(phi)
    i_plus_hat_times(b, so3.t_minus_sin_over_t3(t), phi, rho, T[:3, 3])  # J_l(phi) rho
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


def log(T, tol=POSE_TOL):
    """``Log(T) = (J_l^-1(phi) t, phi)`` with ``phi = so3.log(R)``, angle in ``[0, pi]``. Gallo
    (2022) eq. (337) solves the linear system of eq. (335); ``J_l^-1 = I - hat(phi)/2 +
    (1/t^2 - cot(t/2)/(2t)) hat(phi)^2`` is its closed-form solution and stays regular at pi.
    At angle pi the sign of ``phi`` follows :func:`lielib.so3.log` and ``rho`` is consistent
    with it. (..., 4, 4) -> (..., 6)."""
    return _log(_check.pose(T, "T", tol))


@batched("(4,4)->(6)")
def _log(T, xi):
    theta = so3.log_into(T[:3, :3], xi[3:])
    i_plus_hat_times(-0.5, so3.inv_t2_minus_cot_half_over_2t(theta), xi[3:], T[:3, 3], xi[:3])


def adjoint(T, tol=POSE_TOL):
    """Adjoint in (rho, phi) order, ``Ad_T = [[R, hat(t) R], [0, R]]``; Gallo (2022) eq. (434).
    ``Ad_T xi = vee(T hat(xi) T^-1)``, so ``T Exp(xi) T^-1 = Exp(Ad_T xi)``. (..., 4, 4) ->
    (..., 6, 6)."""
    T = _check.pose(T, "T", tol)
    R, t = T[..., :3, :3], T[..., :3, 3]
    return _blocks(R, so3.hat(t) @ R, R)


# -- Jacobians of Exp (tangent vectors (rho, phi), translation first) ---------------------------
def q_matrix(xi):
    """Barfoot's ``Q(rho, phi)``, the upper-right block of ``J_l(xi)`` (Gallo 2022, eq. 441)::

        Q = 1/2 P + (t - sin t)/t^3 (F P + P F + F P F)
              + (t^2 + 2 cos t - 2)/(2 t^4) (F^2 P + P F^2 - 3 F P F)
              + (2 t - 3 sin t + t cos t)/(2 t^5) (F P F^2 + F^2 P F)

    with ``P = hat(rho)``, ``F = hat(phi)``, ``t = |phi|``; Gallo prints the last two
    coefficients as ``-(1 - t^2/2 - cos t)/t^4`` and
    ``-1/2 [(1 - t^2/2 - cos t)/t^4 - 3 (t - sin t - t^3/6)/t^5]``, the same functions.
    Coefficients: :func:`q_coefficients`. (..., 6) -> (..., 3, 3).
    """
    xi, rho, phi = _split(xi)
    P, F = so3.hat(rho), so3.hat(phi)
    c1, c2, c3 = np.moveaxis(_q_coefficients(phi), -1, 0)[..., None, None]
    FP, PF, FPF = F @ P, P @ F, F @ P @ F
    return (0.5 * P + c1 * (FP + PF + FPF) + c2 * (F @ FP + PF @ F - 3.0 * FPF)
            + c3 * (FPF @ F + F @ FPF))


def jac_left(xi):
    """Left Jacobian ``J_l(xi) = [[J_l(phi), Q(rho, phi)], [0, J_l(phi)]]``:
    ``Exp(xi + d) ~ Exp(J_l(xi) d) Exp(xi)``. Gallo (2022) Table 16. (..., 6) -> (..., 6, 6)."""
    xi, rho, phi = _split(xi)
    Jl = so3.jac_left(phi)
    return _blocks(Jl, q_matrix(xi), Jl)


def jac_right(xi):
    """Right Jacobian ``J_r(xi) = J_l(-xi)``, ``xi = (rho, phi)``:
    ``Exp(xi + d) ~ Exp(xi) Exp(J_r(xi) d)``. Gallo (2022) Table 16. (..., 6) -> (..., 6, 6)."""
    return jac_left(-_check.array(xi, "xi", (6,)))


def jac_left_inv(xi):
    """Inverse left Jacobian ``J_l^-1(xi) = [[Ji, -Ji Q Ji], [0, Ji]]``, ``Ji = J_l^-1(phi)``,
    ``xi = (rho, phi)``: ``Log(Exp(d) Exp(xi)) ~ xi + J_l^-1(xi) d``. Gallo (2022) Table 16;
    regular up to and at angle pi. (..., 6) -> (..., 6, 6)."""
    xi, rho, phi = _split(xi)
    Ji = so3.jac_left_inv(phi)
    return _blocks(Ji, -Ji @ q_matrix(xi) @ Ji, Ji)


def jac_right_inv(xi):
    """Inverse right Jacobian ``J_r^-1(xi) = J_l^-1(-xi)``, ``xi = (rho, phi)``:
    ``Log(Exp(xi) Exp(d)) ~ xi + J_r^-1(xi) d``. Gallo (2022) Table 16. (..., 6) -> (..., 6, 6)."""
    return jac_left_inv(-_check.array(xi, "xi", (6,)))


# -- group operations --------------------------------------------------------------------------
def compose(T1, T2, tol=POSE_TOL):
    """``T1 T2 = [[R1 R2, R1 t2 + t1], [0, 1]]`` (leading dimensions broadcast)."""
    return _compose(_check.pose(T1, "T1", tol), _check.pose(T2, "T2", tol))


@batched("(4,4),(4,4)->(4,4)")
def _compose(A, B, T):
    for i in range(3):
        for j in range(4):
            T[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
        T[i, 3] += A[i, 3]
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


def inverse(T, tol=POSE_TOL):
    """``T^-1 = [[R^T, -R^T t], [0, 1]]`` (closed form, exact for any pose)."""
    T = _check.pose(T, "T", tol)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return _pose(Rt, -(Rt @ T[..., :3, 3:4])[..., 0])


def act(T, p, tol=POSE_TOL):
    """Transform points: ``T . p = R p + t``; ``T`` (..., 4, 4) and ``p`` (..., 3) broadcast."""
    return _act(_check.pose(T, "T", tol), _check.array(p, "p", (3,)))


@batched("(4,4),(3)->(3)")
def _act(T, p, out):
    for i in range(3):
        out[i] = T[i, 0] * p[0] + T[i, 1] * p[1] + T[i, 2] * p[2] + T[i, 3]


def from_rt(R, t, tol=POSE_TOL):
    """Pose ``[[R, t], [0, 1]]`` from a rotation (..., 3, 3) and a translation (..., 3)."""
    return _pose(_check.rotation(R, "R", tol), _check.array(t, "t", (3,)))


def _pose(R, t):
    T = np.zeros(np.broadcast_shapes(R.shape[:-2], t.shape[:-1]) + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, t, 1.0
    return T


def to_rt(T, tol=POSE_TOL):
    """``(R, t)`` of a pose: rotation (..., 3, 3) and translation (..., 3), as copies."""
    T = _check.pose(T, "T", tol)
    return T[..., :3, :3].copy(), T[..., :3, 3].copy()


# -- plus, minus, interpolation (tangent vectors (rho, phi), translation first) ----------------
def plus(T, xi, tol=POSE_TOL):
    """Right (local) plus ``T (+) xi = T Exp(xi)``, ``xi = (rho, phi)``; Gallo (2022) eq. (409)."""
    return _check.pose(T, "T", tol) @ exp(xi)


def minus(X, Y, tol=POSE_TOL):
    """Right (local) minus ``Y (-) X = Log(X^-1 Y)``; ``plus(X, minus(X, Y)) == Y``. Gallo
    (2022) eq. (413)."""
    X, Y = _check.pose(X, "X", tol), _check.pose(Y, "Y", tol)
    return log(inverse(X, tol) @ Y, 2.0 * tol)


def plus_left(T, xi, tol=POSE_TOL):
    """Left (global) plus ``xi [+] T = Exp(xi) T``, ``xi = (rho, phi)``; Gallo (2022) eq. (411)."""
    return exp(xi) @ _check.pose(T, "T", tol)


def minus_left(X, Y, tol=POSE_TOL):
    """Left (global) minus ``Y [-] X = Log(Y X^-1)``; ``plus_left(X, minus_left(X, Y)) == Y``.
    Gallo (2022) eq. (415)."""
    X, Y = _check.pose(X, "X", tol), _check.pose(Y, "Y", tol)
    return log(Y @ inverse(X, tol), 2.0 * tol)


def interpolate(T0, T1, t, tol=POSE_TOL):
    """Geodesic interpolation ``T(t) = T0 Exp(t xi)``, ``xi = Log(T0^-1 T1) = (rho, phi)``:
    constant body twist (a screw motion), ``T(0) = T0``, ``T(1) = T1``; the same path as the
    ScLERP of :func:`lielib.dualquat.sclerp` (Gallo 2022, eq. 408). ``t`` is a scalar or an
    array broadcasting against the batch shape of ``T0`` and ``T1``."""
    T0, T1 = _check.pose(T0, "T0", tol), _check.pose(T1, "T1", tol)
    t = _check.array(t, "t", ())
    return T0 @ exp(t[..., None] * minus(T0, T1, tol))


def random(rng=None, size=(), translation_scale=1.0):
    """Random poses of batch shape ``size``: Haar-uniform rotation, translation
    ``translation_scale * N(0, I_3)``. ``rng`` as in :func:`lielib.so3.random`."""
    rng = np.random.default_rng(rng)
    R = so3.random(rng, size)
    return from_rt(R, translation_scale * rng.standard_normal(R.shape[:-2] + (3,)))


# -- powers, twists of a motion, the adjoint of the algebra, BCH (Part II, "Rigid motions") ----
def power(T, t, tol=POSE_TOL):
    """``T^t = Exp(t Log(T))`` for any real ``t``: the screw motion of ``T`` scaled by ``t``
    (angle and translation along the screw axis both times t; Gallo 2022 eq. (130)).
    (..., 4, 4), (...) -> (..., 4, 4)."""
    xi = log(T, tol)                                 # validates T
    t = _check.array(t, "t", ())
    return exp(t[..., None] * xi)


def space_twist(T, T_dot, tol=POSE_TOL):
    """Space twist ``xi^E = vee(T_dot T^-1) = (t_dot - omega^N x t, omega^N)``, (rho, phi) order;
    Gallo (2022) eqs. (326), (425). -> (..., 6)."""
    T = _check.pose(T, "T", tol)
    return vee(_check.array(T_dot, "T_dot", (4, 4)) @ inverse(T, tol))


def body_twist(T, T_dot, tol=POSE_TOL):
    """Body twist ``xi^B = vee(T^-1 T_dot) = (R^T t_dot, omega^B)``, (rho, phi) order; Gallo
    (2022) eqs. (327), (424). ``xi^E = Ad_T xi^B`` (eq. 434). -> (..., 6)."""
    T = _check.pose(T, "T", tol)
    return vee(inverse(T, tol) @ _check.array(T_dot, "T_dot", (4, 4)))


def curly_hat(xi):
    """Adjoint of the algebra in (rho, phi) order, ``ad_xi = [[F, hat(rho)], [0, F]]`` with
    ``F = hat(phi)``: ``[hat(a), hat(b)] = hat(ad_a b)`` and ``Ad_Exp(xi) = expm(ad_xi)``.
    Barfoot and Furgale (2014) eq. (12) (their curly wedge). (..., 6) -> (..., 6, 6)."""
    xi, rho, phi = _split(xi)
    F = so3.hat(phi)
    return _blocks(F, so3.hat(rho), F)


def bch(a, b, order=3):
    """Baker-Campbell-Hausdorff series ``Log(Exp(a) Exp(b))`` on se(3), truncated after ``order``:
    ``a + b + 1/2 ad_a b + 1/12 (ad_a ad_a b + ad_b ad_b a)`` (each bracket ``[x, y] = ad_x y``).
    The dropped terms are of fourth order. ``a``, ``b`` (..., 6), (rho, phi) order."""
    a, b = _check.array(a, "a", (6,)), _check.array(b, "b", (6,))
    return so3.bch_series(a, b, order, lambda x, y: (curly_hat(x) @ y[..., None])[..., 0])
