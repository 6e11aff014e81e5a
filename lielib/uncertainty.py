"""Gaussian poses: a mean on SE(3) (or SO(3)) and a covariance on its tangent space.

Conventions (the book's conventions page states them all):

* a Gaussian pose is ``(T, S, side)``: a mean ``T`` and a covariance ``S`` of the tangent
  perturbation ``xi ~ N(0, S)``, placed on the right (local, body) by default,
  ``T_random = T Exp(xi)``, or on the left (global, space), ``T_random = Exp(xi) T``;
* poses are (4, 4) with covariances (6, 6) in the ``(rho, phi)`` order of :mod:`lielib.se3`
  (translation first); rotations are (3, 3) with covariances (3, 3). Every function accepts
  either group and tells them apart by the trailing shape of the mean (the SO(3) versions);
* the two sides are related exactly by the adjoint, ``S_left = Ad_T S_right Ad_T^T``
  (:func:`to_left`, :func:`to_right`), because ``T Exp(xi) = Exp(Ad_T xi) T``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.

Propagation is first order, ``S_out = J S_in J^T``, with the Jacobians of Gallo (2022), Table 1
and Table 16 (``jac_compose``, ``jac_inverse``, ``jac_act``, ``jac_act_inverse``, ``jac_plus``,
``jac_minus``, ``jac_chain``), except :func:`compose_fourth_order` and
:func:`fourth_order_chain`, the fourth-order compounding of Barfoot and Furgale (2014).
Sample statistics: :func:`sample`, :func:`chain_samples`, the group mean :func:`mean`, :func:`covariance`,
:func:`mahalanobis` and the chi-square :func:`coverage` test.

Sources: E. Gallo (2022), sections 4.3.5 (local and global covariance, eqs. 151-158), 4.4 and
Table 1 (Jacobians), 5.11 and 6.12 (covariance on SO(3) and SE(3)), Tables 8 and 16 --
``seeds/002_16dc2a4a14007e59.txt``; T. D. Barfoot and P. T. Furgale (2014), "Associating
uncertainty with three-dimensional poses for use in estimation problems", IEEE T-RO 30(3),
section III (compounding; they too order ``xi = (rho, phi)``).
"""

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np
from scipy import stats

from . import _check, se3, so3

__all__ = [
    "to_left", "to_right", "fourth_order_terms",
    "jac_compose", "jac_inverse", "jac_act", "jac_act_inverse", "jac_plus", "jac_minus",
    "jac_chain", "compose", "inverse", "act", "chain", "compose_fourth_order",
    "fourth_order_chain", "sample", "chain_samples", "mean", "covariance", "mahalanobis", "coverage",
    "GaussianPose", "CoverageResult", "ConvergenceError",
]

SIDES = ("right", "left")


class ConvergenceError(RuntimeError):
    """:func:`mean` did not settle within its iteration budget."""


class CoverageResult(NamedTuple):
    """Fraction of samples inside the ``level`` region and the two-sided binomial p-value."""

    fraction: float
    pvalue: float


# ---------------------------------------------------------------------------------------------
# The two groups, told apart by the trailing shape of the mean


@dataclass(frozen=True)
class _Group:
    name: str
    size: int                   # the matrix is size x size
    dim: int                    # tangent dimension
    check: Callable
    exp: Callable
    log: Callable
    adjoint: Callable
    jac_right: Callable
    jac_left: Callable
    jac_right_inv: Callable
    jac_left_inv: Callable

    def inverse(self, T):
        if self.size == 3:
            return np.swapaxes(T, -1, -2)
        return se3.inverse(T)


_SO3 = _Group("SO(3)", 3, 3, _check.rotation, so3.exp, so3.log, so3.adjoint,
              so3.jac_right, so3.jac_left, so3.jac_right_inv, so3.jac_left_inv)
_SE3 = _Group("SE(3)", 4, 6, _check.pose, se3.exp, se3.log, se3.adjoint,
              se3.jac_right, se3.jac_left, se3.jac_right_inv, se3.jac_left_inv)


def _group(T, name):
    shape = np.shape(T)
    if shape[-2:] == (4, 4):
        return _SE3
    if shape[-2:] == (3, 3):
        return _SO3
    raise ValueError(
        f"{name} must be a pose of shape (..., 4, 4) or a rotation of shape (..., 3, 3), "
        f"got shape {shape}")


def _mean_and_cov(T, S, name_T="T", name_S="S", group=None):
    """Validated mean and covariance of one group, with broadcastable batch shapes."""
    G = _group(T, name_T)
    if group is not None and G is not group:
        raise ValueError(f"{name_T} is in {G.name} but the other arguments are in {group.name}")
    T = G.check(T, name_T)
    S = _check.covariance(S, name_S, G.dim)
    _batch(T.shape[:-2], S.shape[:-2], names=(name_T, name_S))
    return G, T, S


def _batch(*shapes, names):
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        got = ", ".join(f"{n} {s}" for n, s in zip(names, shapes))
        raise ValueError(f"batch shapes do not broadcast: {got}") from None


def _side(side):
    if not isinstance(side, str) or side not in SIDES:
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return side


def _t(A):
    return np.swapaxes(A, -1, -2)


def _sym(S):
    # Products J S J^T are symmetric in exact arithmetic; rounding is removed so that results
    # pass the symmetry check of the next function they are fed to.
    return 0.5 * (S + _t(S))


def _congruence(J, S):
    return _sym(J @ S @ _t(J))


def _minus(G, T_mean, T, side):
    """``T`` seen from ``T_mean``: ``Log(T_mean^-1 T)`` (right) or ``Log(T T_mean^-1)`` (left)."""
    if side == "right":
        return G.log(G.inverse(T_mean) @ T, 2.0 * so3.ROTATION_TOL)
    return G.log(T @ G.inverse(T_mean), 2.0 * so3.ROTATION_TOL)


# ---------------------------------------------------------------------------------------------
# Sides


def to_left(T, S):
    """Right (local) covariance to left (global): ``S_left = Ad_T S Ad_T^T``.

    Exact, not a linearization: ``T Exp(xi) = Exp(Ad_T xi) T``. Gallo (2022) eq. (155); for
    SO(3) ``Ad_R = R``, eq. (305); for SE(3) eq. (438).
    """
    G, T, S = _mean_and_cov(T, S)
    return _congruence(G.adjoint(T), S)


def to_right(T, S):
    """Left (global) covariance to right (local): ``S_right = Ad_T^-1 S Ad_T^-T``.

    Exact, the inverse of :func:`to_left`. Gallo (2022) eq. (156).
    """
    G, T, S = _mean_and_cov(T, S)
    return _congruence(G.adjoint(G.inverse(T)), S)


# ---------------------------------------------------------------------------------------------
# Jacobians (Gallo 2022, Table 1; Tables 8 and 16 for SO(3) and SE(3))


def jac_compose(T1, T2, side="right"):
    """Jacobians ``(J1, J2)`` of ``T1 T2`` with respect to perturbations of ``T1`` and ``T2``.

    Right: ``T1 Exp(a) T2 Exp(b) ~ T1 T2 Exp(Ad_T2^-1 a + b)``, so ``J1 = Ad_T2^-1``, ``J2 = I``.
    Left: ``Exp(a) T1 Exp(b) T2 ~ Exp(a + Ad_T1 b) T1 T2``, so ``J1 = I``, ``J2 = Ad_T1``.
    Gallo (2022) Table 1, rows 3-6.
    """
    side = _side(side)
    G = _group(T1, "T1")
    if _group(T2, "T2") is not G:
        raise ValueError(f"T1 and T2 must be in the same group, got shapes {np.shape(T1)} "
                         f"and {np.shape(T2)}")
    T1, T2 = G.check(T1, "T1"), G.check(T2, "T2")
    shape = _batch(T1.shape[:-2], T2.shape[:-2], names=("T1", "T2")) + (G.dim, G.dim)
    eye = np.broadcast_to(np.eye(G.dim), shape)
    if side == "right":
        return np.broadcast_to(G.adjoint(G.inverse(T2)), shape), eye
    return eye, np.broadcast_to(G.adjoint(T1), shape)


def jac_inverse(T, side="right"):
    """Jacobian of ``T^-1``: ``-Ad_T`` (right) or ``-Ad_T^-1`` (left). Gallo (2022) Table 1.

    ``(T Exp(a))^-1 = T^-1 Exp(-Ad_T a)`` and ``(Exp(a) T)^-1 = Exp(-Ad_T^-1 a) T^-1`` hold
    exactly, so inversion maps a Gaussian pose to a Gaussian pose.
    """
    side = _side(side)
    G = _group(T, "T")
    T = G.check(T, "T")
    return -G.adjoint(T) if side == "right" else -G.adjoint(G.inverse(T))


def jac_act(T, p, side="right"):
    """Jacobians ``(J_T, J_p)`` of the point ``T . p`` (``R p + t``, or ``R p`` on SO(3)).

    SE(3), Gallo (2022) Table 16: right ``J_T = [R, -R hat(p)]``, left
    ``J_T = [I, -hat(R p + t)]``; SO(3), Table 8: right ``-R hat(p)``, left ``-hat(R p)``.
    ``J_p = R`` on both sides. Shapes (..., 3, d) and (..., 3, 3).
    """
    side = _side(side)
    G = _group(T, "T")
    T = G.check(T, "T")
    p = _check.array(p, "p", (3,))
    shape = _batch(T.shape[:-2], p.shape[:-1], names=("T", "p"))
    R = T[..., :3, :3]
    if side == "right":
        J_phi = -R @ so3.hat(p)
    else:
        y = (R @ p[..., None])[..., 0]
        if G is _SE3:
            y = y + T[..., :3, 3]
        J_phi = -so3.hat(y)
    J_p = np.broadcast_to(R, shape + (3, 3))
    if G is _SO3:
        return np.broadcast_to(J_phi, shape + (3, 3)), J_p
    J_T = np.zeros(shape + (3, 6))
    J_T[..., :3] = R if side == "right" else np.eye(3)
    J_T[..., 3:] = J_phi
    return J_T, J_p


def jac_act_inverse(T, p, side="right"):
    """Jacobians ``(J_T, J_p)`` of the point ``T^-1 . p`` (``R^T (p - t)``, or ``R^T p``).

    SE(3), Gallo (2022) Table 16: right ``J_T = [-I, hat(R^T (p - t))]``, left
    ``J_T = [-R^T, R^T hat(p)]``; SO(3), Table 8: right ``hat(R^T p)``, left ``R^T hat(p)``.
    ``J_p = R^T`` on both sides. Shapes (..., 3, d) and (..., 3, 3).
    """
    side = _side(side)
    G = _group(T, "T")
    T = G.check(T, "T")
    p = _check.array(p, "p", (3,))
    shape = _batch(T.shape[:-2], p.shape[:-1], names=("T", "p"))
    Rt = _t(T[..., :3, :3])
    if side == "right":
        q = p - T[..., :3, 3] if G is _SE3 else p
        J_phi = so3.hat((Rt @ q[..., None])[..., 0])
    else:
        J_phi = Rt @ so3.hat(p)
    J_p = np.broadcast_to(Rt, shape + (3, 3))
    if G is _SO3:
        return np.broadcast_to(J_phi, shape + (3, 3)), J_p
    J_T = np.zeros(shape + (3, 6))
    J_T[..., :3] = -np.eye(3) if side == "right" else -Rt
    J_T[..., 3:] = J_phi
    return J_T, J_p


def _element_and_tangent(X, tau):
    G = _group(X, "X")
    X = G.check(X, "X")
    tau = _check.array(tau, "tau", (G.dim,))
    _batch(X.shape[:-2], tau.shape[:-1], names=("X", "tau"))
    return G, X, tau


def jac_plus(X, tau, side="right"):
    """Jacobians ``(J_X, J_tau)`` of plus, with the output perturbed on the same ``side``.

    Right, ``X (+) tau = X Exp(tau)``: ``J_X = Ad_Exp(tau)^-1``, ``J_tau = J_r(tau)``.
    Left, ``tau [+] X = Exp(tau) X``: ``J_X = Ad_Exp(tau)``, ``J_tau = J_l(tau)``.
    Gallo (2022) Table 1, rows 13-16. Shapes (..., d, d).

    SE(3) tangent vectors are ``(rho, phi)``, translation first.
    """
    side = _side(side)
    G, X, tau = _element_and_tangent(X, tau)
    shape = _batch(X.shape[:-2], tau.shape[:-1], names=("X", "tau")) + (G.dim, G.dim)
    if side == "right":
        J_X, J_tau = G.adjoint(G.exp(-tau)), G.jac_right(tau)
    else:
        J_X, J_tau = G.adjoint(G.exp(tau)), G.jac_left(tau)
    return np.broadcast_to(J_X, shape), np.broadcast_to(J_tau, shape)


def jac_minus(X, Y, side="right"):
    """Jacobians ``(J_X, J_Y)`` of minus, each input perturbed on ``side``.

    Right, ``tau = Y (-) X = Log(X^-1 Y)``: ``J_X = -J_l^-1(tau)``, ``J_Y = J_r^-1(tau)``.
    Left, ``tau = Y [-] X = Log(Y X^-1)``: ``J_X = -J_r^-1(tau)``, ``J_Y = J_l^-1(tau)``.
    The argument order is that of ``so3.minus(X, Y)`` and ``se3.minus(X, Y)``.
    Gallo (2022) Table 1, rows 17-20. Shapes (..., d, d).
    """
    side = _side(side)
    G = _group(X, "X")
    X, Y = G.check(X, "X"), _group_check(G, Y, "Y")
    _batch(X.shape[:-2], Y.shape[:-2], names=("X", "Y"))
    tau = _minus(G, X, Y, side)
    if side == "right":
        return -G.jac_left_inv(tau), G.jac_right_inv(tau)
    return -G.jac_right_inv(tau), G.jac_left_inv(tau)


def jac_chain(Ts, side="right"):
    """Jacobian of ``T_1 T_2 ... T_n`` with respect to all the link perturbations, (..., d, n d).

    Right: ``T_1 Exp(a_1) ... T_n Exp(a_n) ~ T Exp(sum_k Ad_{(T_k+1 ... T_n)}^-1 a_k)``;
    left: ``Exp(a_1) T_1 ... Exp(a_n) T_n ~ Exp(sum_k Ad_{T_1 ... T_k-1} a_k) T``. Column block
    ``k`` is the Jacobian of link ``k``. Returns ``(T, J)`` with the mean ``T`` of the chain.
    """
    side = _side(side)
    G, Ts = _links(Ts)
    n = len(Ts)
    blocks = [None] * n
    if side == "right":
        tail = Ts[-1]
        blocks[-1] = np.broadcast_to(np.eye(G.dim), Ts[-1].shape[:-2] + (G.dim, G.dim))
        for k in range(n - 2, -1, -1):
            blocks[k] = G.adjoint(G.inverse(tail))
            tail = Ts[k] @ tail
        T = tail
    else:
        head = Ts[0]
        blocks[0] = np.broadcast_to(np.eye(G.dim), Ts[0].shape[:-2] + (G.dim, G.dim))
        for k in range(1, n):
            blocks[k] = G.adjoint(head)
            head = head @ Ts[k]
        T = head
    shape = T.shape[:-2] + (G.dim, G.dim)
    return T, np.concatenate([np.broadcast_to(b, shape) for b in blocks], axis=-1)


def _links(Ts):
    if isinstance(Ts, np.ndarray):
        Ts = list(Ts)
    Ts = list(Ts)
    if not Ts:
        raise ValueError("Ts must hold at least one link, got an empty sequence")
    G = _group(Ts[0], "Ts[0]")
    out = []
    for k, T in enumerate(Ts):
        if _group(T, f"Ts[{k}]") is not G:
            raise ValueError(f"Ts[{k}] has shape {np.shape(T)} but Ts[0] is in {G.name}")
        out.append(G.check(T, f"Ts[{k}]"))
    _batch(*(T.shape[:-2] for T in out), names=[f"Ts[{k}]" for k in range(len(out))])
    return G, out


# ---------------------------------------------------------------------------------------------
# First-order propagation


def compose(T1, S1, T2, S2, side="right", S12=None):
    """Mean and covariance of ``T1 T2`` for two Gaussian poses on the same ``side``, first order.

    ``S = J1 S1 J1^T + J2 S2 J2^T + J1 S12 J2^T + J2 S12^T J1^T`` with the Jacobians of
    :func:`jac_compose`; ``S12 = E[xi1 xi2^T]`` is the cross-covariance of the two perturbations
    (same side; ``None`` for independent poses). The joint covariance ``[[S1, S12], [S12^T, S2]]``
    must be positive semi-definite. Gallo (2022) eqs. (157)-(158).

    Covariances are of perturbations on ``side``: right ``T Exp(xi)`` (the default) or left
    ``Exp(xi) T``; on SE(3) in ``(rho, phi)`` order.
    """
    side = _side(side)
    G, T1, S1 = _mean_and_cov(T1, S1, "T1", "S1")
    _, T2, S2 = _mean_and_cov(T2, S2, "T2", "S2", group=G)
    _batch(T1.shape[:-2], S1.shape[:-2], T2.shape[:-2], S2.shape[:-2],
           names=("T1", "S1", "T2", "S2"))
    J1, J2 = jac_compose(T1, T2, side)
    S = J1 @ S1 @ _t(J1) + J2 @ S2 @ _t(J2)
    if S12 is not None:
        S12 = _check.array(S12, "S12", (G.dim, G.dim))
        _joint(S1, S2, S12)
        cross = J1 @ S12 @ _t(J2)
        S = S + cross + _t(cross)
    return T1 @ T2, _sym(S)


def _joint(S1, S2, S12):
    shape = _batch(S1.shape[:-2], S2.shape[:-2], S12.shape[:-2], names=("S1", "S2", "S12"))
    d = S1.shape[-1]
    S1, S2, S12 = (np.broadcast_to(A, shape + (d, d)) for A in (S1, S2, S12))
    top = np.concatenate([S1, S12], axis=-1)
    bottom = np.concatenate([_t(S12), S2], axis=-1)
    _check.covariance(np.concatenate([top, bottom], axis=-2), "[[S1, S12], [S12^T, S2]]", 2 * d)


def inverse(T, S, side="right"):
    """Mean and covariance of ``T^-1``, on the same side: right ``Ad_T S Ad_T^T``, left
    ``Ad_T^-1 S Ad_T^-T``. Exact (see :func:`jac_inverse`); the sign of the Jacobian cancels.
    """
    side = _side(side)
    G, T, S = _mean_and_cov(T, S)
    return G.inverse(T), _congruence(jac_inverse(T, side), S)


def act(T, S, p, Sp=None, side="right"):
    """Mean ``T . p`` and 3x3 covariance of the point ``T . p``, first order.

    ``S_y = J_T S J_T^T + R Sp R^T`` with :func:`jac_act`; ``Sp`` is the covariance of ``p``
    (``None`` for an exact point), independent of the pose. Gallo (2022) Tables 8 and 16.

    Covariances are of perturbations on ``side``: right ``T Exp(xi)`` (the default) or left
    ``Exp(xi) T``; on SE(3) in ``(rho, phi)`` order.
    """
    side = _side(side)
    G, T, S = _mean_and_cov(T, S)
    p = _check.array(p, "p", (3,))
    J_T, J_p = jac_act(T, p, side)
    Sy = J_T @ S @ _t(J_T)
    if Sp is not None:
        Sp = _check.covariance(Sp, "Sp", 3)
        Sy = Sy + J_p @ Sp @ _t(J_p)
    y = (T[..., :3, :3] @ p[..., None])[..., 0]
    if G is _SE3:
        y = y + T[..., :3, 3]
    return y, _sym(Sy)


def chain(Ts, Ss=None, side="right", S_joint=None):
    """Mean and covariance of ``T_1 T_2 ... T_n``, first order, with :func:`jac_chain`.

    Either ``Ss``, one covariance per link (independent links), or ``S_joint``, the joint
    covariance of all link perturbations stacked ``(xi_1, ..., xi_n)``, shape (..., n d, n d)
    (correlated links). All on the same ``side``.

    Covariances are of perturbations on ``side``: right ``T Exp(xi)`` (the default) or left
    ``Exp(xi) T``; on SE(3) in ``(rho, phi)`` order.
    """
    side = _side(side)
    if (Ss is None) == (S_joint is None):
        raise ValueError("give exactly one of Ss (one covariance per link) and S_joint")
    T, J = jac_chain(Ts, side)
    n, d = J.shape[-1] // J.shape[-2], J.shape[-2]
    if S_joint is not None:
        S_joint = _check.covariance(S_joint, "S_joint", n * d)
        _batch(T.shape[:-2], S_joint.shape[:-2], names=("Ts", "S_joint"))
        return T, _congruence(J, S_joint)
    Ss = list(Ss)
    if len(Ss) != n:
        raise ValueError(f"Ss must hold one covariance per link: {n} links, {len(Ss)} covariances")
    S = 0.0
    for k, Sk in enumerate(Ss):
        Sk = _check.covariance(Sk, f"Ss[{k}]", d)
        Jk = J[..., k * d:(k + 1) * d]
        S = S + Jk @ Sk @ _t(Jk)
    _batch(T.shape[:-2], np.shape(S)[:-2], names=("Ts", "Ss"))
    return T, _sym(S)


# ---------------------------------------------------------------------------------------------
# Fourth-order compounding (Barfoot and Furgale 2014)


def _covop1(A):
    """Barfoot and Furgale's ``<<A>> = -tr(A) I + A``."""
    return A - np.trace(A, axis1=-2, axis2=-1)[..., None, None] * np.eye(A.shape[-1])


def _covop2(A, B):
    """Barfoot and Furgale's ``<<A, B>> = <<A>> <<B>> + <<B A>>``."""
    return _covop1(A) @ _covop1(B) + _covop1(B @ A)


def fourth_order_terms(S1, S2):
    """Terms of order four in ``xi`` of the compounded left covariance, ``S1 + S2 + this``.

    Barfoot and Furgale (2014), section III-A: with ``S2`` already moved through the adjoint
    (``Ad_T1 S2 Ad_T1^T``), in (rho, phi) blocks,
    ``(A1 S2 + S2 A1^T + A2 S1 + S1 A2^T) / 12 + B / 4``,
    ``A = [[<<S_pp>>, <<S_rp + S_rp^T>>], [0, <<S_pp>>]]`` and ``B`` from ``<<., .>>`` of the
    blocks. On SO(3) (3x3 inputs) only the rotation blocks remain:
    ``(<<S1>> S2 + S2 <<S1>> + <<S2>> S1 + S1 <<S2>>) / 12 + <<S1, S2>> / 4``.
    """
    d = np.shape(S1)[-1] if np.ndim(S1) else 0
    if d not in (3, 6):
        raise ValueError(f"S1 must have shape (..., 6, 6) or (..., 3, 3), got shape {np.shape(S1)}")
    S1, S2 = _check.covariance(S1, "S1", d), _check.covariance(S2, "S2", d)
    if d == 3:
        A1, A2 = _covop1(S1), _covop1(S2)
        return _sym((A1 @ S2 + S2 @ _t(A1) + A2 @ S1 + S1 @ _t(A2)) / 12.0 + _covop2(S1, S2) / 4.0)

    def blocks(S):
        return S[..., :3, :3], S[..., :3, 3:], S[..., 3:, 3:]

    def a_matrix(S):
        _, rp, pp = blocks(S)
        A = np.zeros(S.shape)
        A[..., :3, :3] = A[..., 3:, 3:] = _covop1(pp)
        A[..., :3, 3:] = _covop1(rp + _t(rp))
        return A

    rr1, rp1, pp1 = blocks(S1)
    rr2, rp2, pp2 = blocks(S2)
    B = np.zeros(np.broadcast_shapes(S1.shape, S2.shape))
    B[..., :3, :3] = (_covop2(pp1, rr2) + _covop2(_t(rp1), rp2) + _covop2(rp1, _t(rp2))
                      + _covop2(rr1, pp2))
    B[..., :3, 3:] = _covop2(pp1, _t(rp2)) + _covop2(_t(rp1), pp2)
    B[..., 3:, :3] = _t(B[..., :3, 3:])
    B[..., 3:, 3:] = _covop2(pp1, pp2)
    A1, A2 = a_matrix(S1), a_matrix(S2)
    return _sym((A1 @ S2 + S2 @ _t(A1) + A2 @ S1 + S1 @ _t(A2)) / 12.0 + B / 4.0)


def compose_fourth_order(T1, S1, T2, S2, side="left"):
    """Mean ``T1 T2`` and its covariance to fourth order (Barfoot and Furgale 2014), independent
    poses.

    Left (global) noise as in the paper, ``T_i = Exp(xi_i) T_i``:
    ``S = S1 + S2' + fourth_order_terms(S1, S2')`` with ``S2' = Ad_T1 S2 Ad_T1^T``. The mean is
    not corrected. ``side="right"`` converts the inputs with :func:`to_left` and the result back
    with :func:`to_right` (both exact). Works on SO(3) too (the rotation blocks of the formula).
    """
    side = _side(side)
    G, T1, S1 = _mean_and_cov(T1, S1, "T1", "S1")
    _, T2, S2 = _mean_and_cov(T2, S2, "T2", "S2", group=G)
    if side == "right":
        S1, S2 = to_left(T1, S1), to_left(T2, S2)
    S2p = _congruence(G.adjoint(T1), S2)
    T = T1 @ T2
    S = _sym(S1 + S2p + fourth_order_terms(S1, S2p))
    return T, (to_right(T, S) if side == "right" else S)


def fourth_order_chain(Ts, Ss, side="right"):
    """Mean and covariance of ``T_1 T_2 ... T_n`` to fourth order, independent links.

    Compounds link by link, ``((T_1 T_2) T_3) ...``, with :func:`compose_fourth_order`; ``Ss``
    holds one covariance per link, all on ``side`` (right by default, like :func:`chain`; the
    result is on the same side). A chain of two links is :func:`compose_fourth_order`.
    """
    side = _side(side)
    G, Ts = _links(Ts)
    Ss = list(Ss)
    if len(Ss) != len(Ts):
        raise ValueError(f"Ss must hold one covariance per link: {len(Ts)} links, "
                         f"{len(Ss)} covariances")
    T, S = _mean_and_cov(Ts[0], Ss[0], "Ts[0]", "Ss[0]", group=G)[1:]
    for k in range(1, len(Ts)):
        T, S = compose_fourth_order(T, S, Ts[k], Ss[k], side)
    return T, S


# ---------------------------------------------------------------------------------------------
# Sampling and sample statistics


def sample(T, S, n, rng, side="right"):
    """``n`` samples ``T Exp(xi)`` (right) or ``Exp(xi) T`` (left) with ``xi ~ N(0, S)``.

    Shape (n, ..., k, k). ``rng`` is a ``numpy.random.Generator`` or a seed. A singular
    (semi-definite) ``S`` is allowed: the factor comes from its eigen-decomposition then.
    """
    side = _side(side)
    G, T, S = _mean_and_cov(T, S)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    rng = np.random.default_rng(rng)
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(S)
        L = V * np.sqrt(np.clip(w, 0.0, None))[..., None, :]
    batch = np.broadcast_shapes(T.shape[:-2], S.shape[:-2])
    z = rng.standard_normal((int(n),) + batch + (G.dim,))
    E = G.exp((L @ z[..., None])[..., 0])
    return T @ E if side == "right" else E @ T


def chain_samples(Ts, xi, side="right"):
    """The chain ``T_1 T_2 ... T_n`` with link errors ``xi``, stacked ``(xi_1, ..., xi_n)``.

    Right: ``T_1 Exp(xi_1) T_2 Exp(xi_2) ... T_n Exp(xi_n)``; left:
    ``Exp(xi_1) T_1 ... Exp(xi_n) T_n``. ``xi`` has shape (..., n d), e.g. (m, n d) for ``m``
    draws from the joint covariance of :func:`chain` (``S_joint``); returns (..., k, k).

    SE(3) tangent vectors are ``(rho, phi)``, translation first.
    """
    side = _side(side)
    G, Ts = _links(Ts)
    d = G.dim
    xi = _check.array(xi, "xi", (len(Ts) * d,))
    out = None
    for k, T in enumerate(Ts):
        E = G.exp(xi[..., k * d:(k + 1) * d])
        F = T @ E if side == "right" else E @ T
        out = F if out is None else out @ F
    return out


def mean(Ts, tol=1e-12, max_iter=100, T0=None):
    """Group mean of samples ``Ts`` (n, ..., k, k) on SE(3) or SO(3), by fixed-point iteration.

    ``M <- M Exp(mean_i Log(M^-1 T_i))`` from ``T0`` (default the first sample) until the step is
    at most ``tol`` (radians, and ``tol * (1 + max |t_i|)`` in translation). The fixed point,
    ``sum_i Log(M^-1 T_i) = 0``, is the same for right and left tangent vectors (they differ by
    ``Ad_M``), and ``mean(A Ts B) = A mean(Ts) B``. Raises :class:`ConvergenceError` if the
    step is still above ``tol`` after ``max_iter`` iterations.
    """
    Ts = np.asarray(Ts, dtype=np.float64)
    if Ts.ndim < 3:
        raise ValueError(f"Ts must be samples of shape (n, ..., 4, 4) or (n, ..., 3, 3), got "
                         f"shape {Ts.shape}")
    G = _group(Ts, "Ts")
    Ts = G.check(Ts, "Ts")
    if Ts.shape[0] == 0:
        raise ValueError(f"Ts must hold at least one sample, got shape {Ts.shape}")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be positive, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    M = Ts[0] if T0 is None else G.check(T0, "T0")
    M = np.broadcast_to(M, Ts.shape[1:]).copy()
    # The translation step is compared at the scale of the translations, where rounding lives.
    scale = np.full(G.dim, 1.0)
    if G is _SE3:
        scale[:3] += np.abs(Ts[..., :3, 3]).max()
    step = np.inf
    for _ in range(max_iter):
        d = G.log(G.inverse(M) @ Ts, 2.0 * so3.ROTATION_TOL).mean(axis=0)
        M = M @ G.exp(d)
        step = np.max(np.abs(d) / scale, initial=0.0)
        if step <= tol:
            return M
    raise ConvergenceError(
        f"mean did not converge in {max_iter} iterations: last step {step:.3g} > tol {tol:g}; "
        "the samples may be too spread out for a unique mean, or tol below rounding")


def covariance(Ts, T_mean, side="right", ddof=1):
    """Sample covariance ``sum_i xi_i xi_i^T / (n - ddof)`` of ``xi_i = T_i (-) T_mean``.

    Right: ``xi_i = Log(T_mean^-1 T_i)``; left: ``Log(T_i T_mean^-1)`` (Gallo 2022, eqs. 153-154,
    with the expectation replaced by the sample average). ``ddof=1`` when ``T_mean`` is the sample
    :func:`mean` of the same ``Ts``, ``ddof=0`` when it is the true mean. Ts: (n, ..., k, k).
    """
    side = _side(side)
    Ts = np.asarray(Ts, dtype=np.float64)
    G = _group(Ts, "Ts")
    Ts, T_mean = G.check(Ts, "Ts"), _group_check(G, T_mean, "T_mean")
    n = Ts.shape[0] if Ts.ndim >= 3 else 0
    if not isinstance(ddof, (int, np.integer)) or ddof < 0 or n <= ddof:
        raise ValueError(f"need more samples than ddof: got shape {Ts.shape} and ddof={ddof!r}")
    xi = _minus(G, T_mean, Ts, side)
    return _sym(np.einsum("n...i,n...j->...ij", xi, xi) / (n - ddof))


def _group_check(G, T, name):
    if _group(T, name) is not G:
        raise ValueError(f"{name} has shape {np.shape(T)}, not a {G.name} element")
    return G.check(T, name)


def mahalanobis(T, T_mean, S, side="right"):
    """Mahalanobis distance ``sqrt(xi^T S^-1 xi)`` of ``T`` from the Gaussian pose ``(T_mean, S)``.

    ``xi = Log(T_mean^-1 T)`` (right) or ``Log(T T_mean^-1)`` (left); ``S`` must be positive
    definite. ``T`` (..., k, k) broadcasts against ``T_mean``; returns shape (...).
    """
    side = _side(side)
    G, T_mean, S = _mean_and_cov(T_mean, S, "T_mean", "S")
    T = _group_check(G, T, "T")
    xi = _minus(G, T_mean, T, side)
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise ValueError(f"S must be positive definite for a Mahalanobis distance "
                         f"(smallest eigenvalue {np.linalg.eigvalsh(S).min():.3g})") from None
    shape = np.broadcast_shapes(xi.shape[:-1], L.shape[:-2])
    L = np.broadcast_to(L, shape + L.shape[-2:])
    xi = np.broadcast_to(xi, shape + xi.shape[-1:])
    z = np.linalg.solve(L, xi[..., None])[..., 0]
    return np.sqrt(np.sum(z * z, axis=-1))


def coverage(samples, T_mean, S, level=0.95, side="right"):
    """Chi-square coverage test of the Gaussian pose ``(T_mean, S)`` against ``samples``.

    A sample is inside when its squared :func:`mahalanobis` distance is at most
    ``chi2.ppf(level, d)`` (d = 6 on SE(3), 3 on SO(3)); if ``S`` is right, about ``level`` of
    the samples are inside. Returns :class:`CoverageResult` ``(fraction, pvalue)``, the p-value
    of the two-sided exact binomial test of "the probability of inside is ``level``"
    (``scipy.stats.binomtest``). Samples: (n, k, k).
    """
    if not (np.isscalar(level) and 0.0 < level < 1.0):
        raise ValueError(f"level must be a probability in (0, 1), got {level!r}")
    samples = np.asarray(samples, dtype=np.float64)
    if samples.ndim != 3 or samples.shape[0] == 0:
        raise ValueError(f"samples must have shape (n, 4, 4) or (n, 3, 3) with n >= 1, got "
                         f"shape {samples.shape}")
    d2 = mahalanobis(samples, T_mean, S, side) ** 2
    if d2.ndim != 1:
        raise ValueError(f"T_mean and S must be a single mean and covariance, got distances of "
                         f"shape {d2.shape}")
    dim = np.shape(S)[-1]
    inside = int(np.count_nonzero(d2 <= stats.chi2.ppf(level, dim)))
    n = d2.shape[0]
    return CoverageResult(inside / n, float(stats.binomtest(inside, n, level).pvalue))


# ---------------------------------------------------------------------------------------------
# A thin wrapper


@dataclass(frozen=True, eq=False)
class GaussianPose:
    """A Gaussian pose ``(mean, cov, side)`` on SE(3) or SO(3); a thin wrapper over the functions.

    ``side="right"``: ``mean Exp(xi)``; ``side="left"``: ``Exp(xi) mean``; ``xi ~ N(0, cov)``.
    """

    mean: np.ndarray
    cov: np.ndarray
    side: str = "right"

    def __post_init__(self):
        _side(self.side)
        _, T, S = _mean_and_cov(self.mean, self.cov, "mean", "cov")
        object.__setattr__(self, "mean", T)
        object.__setattr__(self, "cov", S)

    def to_left(self):
        """The same distribution with its covariance on the left."""
        if self.side == "left":
            return self
        return GaussianPose(self.mean, to_left(self.mean, self.cov), "left")

    def to_right(self):
        """The same distribution with its covariance on the right."""
        if self.side == "right":
            return self
        return GaussianPose(self.mean, to_right(self.mean, self.cov), "right")

    def on(self, side):
        """The same distribution with its covariance on ``side``."""
        return self.to_left() if _side(side) == "left" else self.to_right()

    def compose(self, other):
        """``self other`` for independent poses, first order, on this pose's side."""
        other = other.on(self.side)
        T, S = compose(self.mean, self.cov, other.mean, other.cov, self.side)
        return GaussianPose(T, S, self.side)

    def __matmul__(self, other):
        return self.compose(other)

    def inverse(self):
        """The inverse, exact, on this pose's side."""
        return GaussianPose(*inverse(self.mean, self.cov, self.side), self.side)

    def act(self, p, Sp=None):
        """Mean and 3x3 covariance of the transformed point."""
        return act(self.mean, self.cov, p, Sp, self.side)

    def sample(self, n, rng):
        """``n`` samples (n, ..., k, k)."""
        return sample(self.mean, self.cov, n, rng, self.side)

    def mahalanobis(self, T):
        """Mahalanobis distance of ``T`` from this Gaussian pose."""
        return mahalanobis(T, self.mean, self.cov, self.side)
