"""Error-state extended Kalman filter on SO(3) and SE(3): predict, update with reset, consistency.

Conventions (the book's conventions page states them all):

* the estimate is an element ``X`` of SO(3) (3, 3) or SE(3) (4, 4) and ``P`` the covariance of
  the RIGHT (local, body) perturbation of it: the true state is ``X Exp(delta)``,
  ``delta ~ N(0, P)``; SE(3) tangent vectors are ``(rho, phi)``, translation first;
* the motion over one step is ``X' = X Exp(tau + w)``, ``tau`` the body increment, ``w ~ N(0, Q)``;
* a measurement ``z`` with prediction ``h`` and Jacobian ``H`` with respect to the right
  perturbation of ``X`` (``h(X Exp(delta)) ~ h(X) + H delta``), noise covariance ``R``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.

The filter, derived in the chapter "Kalman filtering on Lie groups":

* :func:`predict`: ``X' = X Exp(tau)``,
  ``P' = Ad_Exp(tau)^-1 P Ad_Exp(tau)^-T + J_r(tau) Q J_r(tau)^T``
  (the two Jacobians of ``X (+) tau``, Gallo (2022) Table 1, rows 13 and 15);
* :func:`update`: the Kalman gain :func:`gain`, the correction ``dx = K (z - h)`` applied on the
  right, ``X+ = X Exp(dx)``, the Joseph form :func:`joseph` (Gallo eq. 114) and the
  :func:`reset` of the covariance to the new estimate with ``J_r(dx)`` (Gallo's eq. 216 prints
  the Jacobian with respect to ``X``, ``Ad_Exp(dx)^-1``, instead: see the chapter's erratum).

Consistency: :func:`nees` and :func:`nis` (normalized estimation error and innovation squared)
and :func:`average_band`, the chi-square band of their average over Monte Carlo runs.

Sources: E. Gallo (2022), section 3.3 (eqs. 63-125, the EKF in R^n) and section 4.7
(eqs. 195-222, the error-state EKF on a Lie group), ``seeds/002_16dc2a4a14007e59.txt``;
Y. Bar-Shalom, X. R. Li, T. Kirubarajan (2001), *Estimation with Applications to Tracking and
Navigation*, section 5.4 (NEES, NIS and their chi-square tests).
"""

import numpy as np
from scipy import stats

from . import _check, so3
from .uncertainty import _batch, _congruence, _group, _minus, _t, jac_plus

__all__ = [
    "predict", "update", "innovation_covariance", "gain", "joseph", "reset_jacobian", "reset",
    "nees", "nis", "average_band", "vector_measurement", "position_measurement",
]


def _state(X, P):
    G = _group(X, "X")
    X = G.check(X, "X")
    P = _check.covariance(P, "P", G.dim)
    return G, X, P


def predict(X, P, tau, Q):
    """Time update of the error-state EKF for the motion ``X' = X Exp(tau + w)``, ``w ~ N(0, Q)``.

    ``X' = X Exp(tau)`` and ``P' = F P F^T + G Q G^T`` with ``F = Ad_Exp(tau)^-1`` and
    ``G = J_r(tau)``: the error ``delta' = Log(Exp(tau)^-1 Exp(delta) Exp(tau + w))`` is
    ``F delta + G w`` to first order. ``X`` (..., k, k), ``P`` and ``Q`` (..., d, d) right
    (local) covariances, ``tau`` (..., d) in ``(rho, phi)`` order on SE(3).
    Gallo (2022) Table 1 rows 13 and 15; the time update (121), (209).
    """
    G, X, P = _state(X, P)
    tau = _check.array(tau, "tau", (G.dim,))
    Q = _check.covariance(Q, "Q", G.dim)
    _batch(X.shape[:-2], P.shape[:-2], tau.shape[:-1], Q.shape[:-2],
           names=("X", "P", "tau", "Q"))
    F, J = jac_plus(X, tau)
    return X @ G.exp(tau), _congruence(F, P) + _congruence(J, Q)


def innovation_covariance(P, H, R):
    """``S = H P H^T + R``, the covariance of the innovation ``z - h`` (Gallo eq. 112)."""
    return _congruence(H, P) + R


def gain(P, H, S):
    """Kalman gain ``K = P H^T S^-1`` (Gallo eqs. 105, 112), computed by a solve with ``S``."""
    try:
        return _t(np.linalg.solve(S, H @ P))          # S and P symmetric: (S^-1 H P)^T
    except np.linalg.LinAlgError:
        raise ValueError(f"the innovation covariance H P H^T + R is singular (shape "
                         f"{np.shape(S)}); R must be positive definite") from None


def joseph(P, K, H, R):
    """Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` (Gallo eqs. 102, 114).

    The covariance of ``(I - K H) delta - K v`` for any gain ``K``; it stays symmetric
    positive semi-definite in floating point, where ``P - K H P`` need not.
    """
    A = np.eye(P.shape[-1]) - K @ H
    return _congruence(A, P) + _congruence(K, R)


def reset_jacobian(X, dx):
    """Reset Jacobian ``J_r(dx)``: ``Log(Exp(dx)^-1 Exp(dx + e)) = J_r(dx) e`` to first order.

    The derivative of ``X (+) dx`` with respect to ``dx`` (Gallo Table 1 row 15), which carries
    an error ``e`` of the perturbation at ``X`` to the perturbation at ``X Exp(dx)``. The
    derivative with respect to ``X`` (row 13, ``Ad_Exp(dx)^-1``) is the one Gallo's eq. (216)
    prints, and it is not this. ``X`` only selects the group. Shape (..., d, d).
    """
    return jac_plus(X, dx)[1]


def reset(X, P, dx):
    """``(X Exp(dx), J_r(dx) P J_r(dx)^T)``: the estimate moved by ``dx`` and its covariance.

    ``P`` is the covariance of the error ``delta - dx`` of a perturbation at ``X``; the result
    is the covariance of the perturbation at the new estimate. Gallo's reset step (215)-(218),
    with the Jacobian of :func:`reset_jacobian`.
    """
    G, X, P = _state(X, P)
    dx = _check.array(dx, "dx", (G.dim,))
    return X @ G.exp(dx), _congruence(reset_jacobian(X, dx), P)


def update(X, P, z, h, H, R):
    """Measurement update of the error-state EKF, with the correction applied on the right.

    ``S = H P H^T + R``, ``K = P H^T S^-1``, ``dx = K (z - h)``, ``X+ = X Exp(dx)`` and
    ``P+ = J_r(dx) [(I - K H) P (I - K H)^T + K R K^T] J_r(dx)^T`` (Joseph form, then the
    reset to the new estimate). ``z``, ``h`` (..., q), ``H`` (..., q, d) the Jacobian of the
    measurement with respect to the right perturbation of ``X``, ``R`` (..., q, q).
    Gallo (2022) eqs. (211)-(218), with the reset Jacobian corrected.
    """
    G, X, P = _state(X, P)
    z = _check.array(z, "z", (np.shape(z)[-1] if np.ndim(z) else 1,))
    q = z.shape[-1]
    h = _check.array(h, "h", (q,))
    H = _check.array(H, "H", (q, G.dim))
    R = _check.covariance(R, "R", q)
    _batch(X.shape[:-2], P.shape[:-2], z.shape[:-1], h.shape[:-1], H.shape[:-2], R.shape[:-2],
           names=("X", "P", "z", "h", "H", "R"))
    K = gain(P, H, innovation_covariance(P, H, R))
    dx = (K @ (z - h)[..., None])[..., 0]
    P_joseph = joseph(P, K, H, R)
    return X @ G.exp(dx), _congruence(reset_jacobian(X, dx), P_joseph)


# ---------------------------------------------------------------------------------------------
# Consistency


def _quadratic(e, C, name_e, name_C):
    e = _check.array(e, name_e, (np.shape(e)[-1] if np.ndim(e) else 1,))
    C = _check.covariance(C, name_C, e.shape[-1])
    try:
        L = np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name_C} must be positive definite (shape {C.shape})") from None
    shape = _batch(e.shape[:-1], C.shape[:-2], names=(name_e, name_C))
    L = np.broadcast_to(L, shape + L.shape[-2:])
    e = np.broadcast_to(e, shape + e.shape[-1:])
    y = np.linalg.solve(L, e[..., None])[..., 0]
    return np.sum(y * y, axis=-1)


def nees(X_true, X, P):
    """Normalized estimation error squared ``e^T P^-1 e``, ``e = Log(X^-1 X_true)`` (right).

    For a consistent filter it is chi-square with ``d`` degrees of freedom (d = 3 on SO(3),
    6 on SE(3)); Bar-Shalom et al. (2001) §5.4.2. Returns shape (...).
    """
    G, X, P = _state(X, P)
    X_true = G.check(X_true, "X_true")
    return _quadratic(_minus(G, X, X_true, "right"), P, "e", "P")


def nis(r, S):
    """Normalized innovation squared ``r^T S^-1 r`` of an innovation ``r = z - h`` with
    covariance ``S = H P H^T + R``; chi-square with ``q`` degrees of freedom when the filter is
    consistent (Bar-Shalom et al. 2001, §5.4.2). Returns shape (...)."""
    return _quadratic(r, S, "r", "S")


def average_band(dof, runs, level=0.95):
    """Two-sided ``level`` band of the average of ``runs`` independent chi-square(``dof``) values.

    ``runs`` times the average is chi-square with ``runs * dof`` degrees of freedom, so the band
    is ``chi2.ppf((1 -+ level) / 2, runs dof) / runs`` (Bar-Shalom et al. 2001, §5.4.2).
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    if not (np.ndim(dof) == 0 and dof > 0):
        raise ValueError(f"dof must be a positive number, got {dof!r}")
    if not (np.isscalar(level) and 0.0 < level < 1.0):
        raise ValueError(f"level must be a probability in (0, 1), got {level!r}")
    k = runs * dof
    lo, hi = stats.chi2.ppf([(1 - level) / 2, (1 + level) / 2], k)
    return float(lo / runs), float(hi / runs)


# ---------------------------------------------------------------------------------------------
# Measurement models


def vector_measurement(X, u):
    """Prediction and Jacobian of a body-frame reading of the world vector ``u``.

    ``h(R) = R^T u`` (an accelerometer at rest reads the upward gravity direction, a
    magnetometer the Earth's field) and ``H = hat(R^T u)``, since
    ``(R Exp(d))^T u = Exp(-d) R^T u = R^T u + hat(R^T u) d + O(d^2)``. ``X`` a rotation
    (..., 3, 3) or a pose (..., 4, 4) (its rotation block; ``H`` then has zero translation
    columns), ``u`` (..., 3). Returns ``(h, H)``, shapes (..., 3) and (..., 3, d).
    """
    G = _group(X, "X")
    X = G.check(X, "X")
    u = _check.array(u, "u", (3,))
    R = X[..., :3, :3]
    h = np.einsum("...ji,...j->...i", R, u)
    W = so3.hat(h)
    if G.dim == 3:
        return h, W
    return h, np.concatenate([np.zeros(W.shape), W], axis=-1)


def position_measurement(T):
    """Prediction and Jacobian of a position fix of the pose ``T = (R, t)``: ``h = t`` and
    ``H = [R, 0]`` in ``(rho, phi)`` order, since the translation of ``T Exp(d)`` is
    ``t + R rho + O(d^2)``. ``T`` (..., 4, 4); returns (..., 3) and (..., 3, 6)."""
    T = _check.pose(T, "T")
    R = T[..., :3, :3]
    return np.array(T[..., :3, 3]), np.concatenate([R, np.zeros(R.shape)], axis=-1)
