"""Point-set registration, its predicted errors, pivot calibration and point-to-point ICP.

Conventions (the book's conventions page states them all):

* a registration ``T`` (4, 4) maps the points of the first set onto the second,
  ``B_i ~ T A_i = R A_i + t``; point sets are (..., n, 3), leading dimensions broadcast;
* errors of a registration are right (local) perturbations in ``(rho, phi)`` order,
  ``T_estimated = T Exp(xi)`` (see :func:`registration_covariance`), as in
  :mod:`lielib.uncertainty`, so that a registration's covariance goes straight into a chain;
* FLE, FRE and TRE are 3-D RMS distances (Fitzpatrick, West and Maurer 1998): a fiducial
  localization error of RMS ``fle_rms`` is isotropic with variance ``fle_rms**2 / 3`` per axis.

Sources: K. S. Arun, T. S. Huang and S. D. Blostein (1987), "Least-squares fitting of two 3-D
point sets", IEEE PAMI 9(5); S. Umeyama (1991), "Least-squares estimation of transformation
parameters between two point patterns", IEEE PAMI 13(4) (the determinant fix);
J. M. Fitzpatrick, J. B. West and C. R. Maurer (1998), "Predicting error in rigid-body point-based
registration", IEEE TMI 17(5); P. J. Besl and N. D. McKay (1992), "A method for registration of
3-D shapes", IEEE PAMI 14(2) (ICP); R. H. Taylor's notes, slides 52-58 (frames from point pairs,
"rotation from multiple vector pairs", pointer calibration) -- ``seeds/001_8e0ee2c104014584.txt``.
"""

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from . import _check, se3, so3

__all__ = [
    "register", "cross_covariance", "fre", "tre_expected", "registration_covariance",
    "rotation_from_vector_pairs", "pivot_calibration", "pivot_covariance", "icp", "ICPResult",
]

#: A point set whose second singular value (of the centred, weighted coordinates) is below this
#: fraction of the first is collinear: the rotation about its line is not determined.
COLLINEAR_TOL = 1e-9
#: Pivot poses whose least-squares matrix has a singular value below this fraction of the
#: largest leave a direction of (tip, pivot) unobservable.
PIVOT_RANK_TOL = 1e-9


def _point_set(P, name, at_least=3):
    P = _check.array(P, name, (3,))
    if P.ndim < 2:
        raise ValueError(f"{name} must have shape (..., n, 3), got shape {P.shape}")
    if P.shape[-2] < at_least:
        raise ValueError(f"{name} must hold at least {at_least} points, got shape {P.shape}")
    return P


def _pair_of_sets(A, B):
    A, B = _point_set(A, "A"), _point_set(B, "B")
    if A.shape[-2] != B.shape[-2]:
        raise ValueError(f"A and B must hold the same number of points, got shapes "
                         f"{A.shape} and {B.shape}")
    try:
        np.broadcast_shapes(A.shape, B.shape)
    except ValueError:
        raise ValueError(f"A and B have batch shapes that do not broadcast: {A.shape} "
                         f"and {B.shape}") from None
    return A, B


def _weights(weights, n, name="weights"):
    """Weights normalized to sum 1, shape (..., n); uniform when ``None``."""
    if weights is None:
        return np.full((n,), 1.0 / n)
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim < 1 or w.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"{name} contains NaN or inf (shape {w.shape})")
    if np.any(w < 0):
        raise ValueError(f"{name} must be non-negative (shape {w.shape})")
    if np.any(np.count_nonzero(w > 0, axis=-1) < 3):
        raise ValueError(f"{name} must give at least 3 points a positive weight "
                         f"(shape {w.shape})")
    return w / w.sum(axis=-1, keepdims=True)


def _not_collinear(X, w, name):
    """Raise unless the centred points ``X`` (weights ``w``) span at least a plane."""
    s = np.linalg.svd(np.sqrt(w)[..., None] * X, compute_uv=False)
    bad = s[..., 1] <= COLLINEAR_TOL * s[..., 0]
    if np.any(bad):
        raise ValueError(f"{name} is collinear (or all points coincide): the rotation about "
                         f"its line is undetermined (second/first singular value "
                         f"{np.min(s[..., 1] / np.maximum(s[..., 0], 1e-300)):.3g}; "
                         f"shape {X.shape})")


def _centroid(P, w):
    return np.einsum("...n,...ni->...i", w, P)


def cross_covariance(A, B, weights=None):
    """``H = sum_i w_i (A_i - a) (B_i - b)^T`` with the weighted centroids ``a``, ``b``.

    Arun, Huang and Blostein (1987): the 3x3 matrix whose SVD gives the rotation.
    Shape (..., 3, 3).
    """
    A, B = _pair_of_sets(A, B)
    w = _weights(weights, A.shape[-2])
    X = A - _centroid(A, w)[..., None, :]
    Y = B - _centroid(B, w)[..., None, :]
    return np.einsum("...n,...ni,...nj->...ij", w, X, Y)


def register(A, B, weights=None):
    """Least-squares rigid transform ``T`` (..., 4, 4) with ``B_i ~ T A_i``.

    Minimizes ``sum_i w_i |R A_i + t - B_i|^2`` over rotations ``R`` (det +1) and ``t``:
    with the weighted centroids ``a``, ``b`` and ``H = sum_i w_i (A_i - a)(B_i - b)^T = U S V^T``,

        R = V diag(1, 1, det(V U^T)) U^T,    t = b - R a

    (Arun, Huang and Blostein 1987; the ``det`` factor is Umeyama's 1991 correction, which keeps
    ``R`` a proper rotation when ``V U^T`` is a reflection). ``A``, ``B``: (..., n, 3), n >= 3,
    not collinear; ``weights`` (..., n) non-negative, at least three positive (``None``: equal).
    Raises ``ValueError`` for fewer than three points, collinear sets, NaN/inf, shapes that differ.
    """
    A, B = _pair_of_sets(A, B)
    w = _weights(weights, A.shape[-2])
    return _register(A, B, w, check=True)


def _register(A, B, w, check):
    """:func:`register` on validated sets with normalized weights ``w``; ``check`` tests
    collinearity (ICP tests its sets once, not at every iteration)."""
    a, b = _centroid(A, w), _centroid(B, w)
    X, Y = A - a[..., None, :], B - b[..., None, :]
    if check:
        _not_collinear(X, w, "A")
        _not_collinear(Y, w, "B")
    H = np.einsum("...n,...ni,...nj->...ij", w, X, Y)
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    d = np.linalg.det(V @ np.swapaxes(U, -1, -2))
    D = np.broadcast_to(np.eye(3), d.shape + (3, 3)).copy()
    D[..., 2, 2] = np.sign(d)
    R = V @ D @ np.swapaxes(U, -1, -2)
    T = np.broadcast_to(np.eye(4), R.shape[:-2] + (4, 4)).copy()
    T[..., :3, :3] = R
    T[..., :3, 3] = b - np.einsum("...ij,...j->...i", R, a)
    return T


def _apply(T, P):
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], P) + T[..., None, :3, 3]


def fre(A, B, T):
    """Fiducial registration error: ``sqrt(mean_i |T A_i - B_i|^2)``, shape (...,).

    The RMS over the ``n`` fiducials of the 3-D residual distance (Fitzpatrick, West and
    Maurer 1998, with equal weights).
    """
    A, B = _pair_of_sets(A, B)
    T = _check.pose(T, "T")
    r = _apply(T, A) - B
    return np.sqrt(np.mean(np.sum(r * r, axis=-1), axis=-1))


def _principal(fiducials):
    """Centroid, principal axes (columns) and ``f_k^2``, the mean squared distance of the
    fiducials from principal axis k; raises when the fiducials are collinear."""
    F = _point_set(fiducials, "fiducials")
    c = F.mean(axis=-2)
    X = F - c[..., None, :]
    _not_collinear(X, np.full(F.shape[-2], 1.0 / F.shape[-2]), "fiducials")
    _, V = np.linalg.eigh(np.swapaxes(X, -1, -2) @ X)
    proj = X @ V                                    # coordinates along the principal axes
    r2 = np.sum(X * X, axis=-1)[..., None]
    f2 = np.mean(r2 - proj**2, axis=-2)
    return c, V, f2


def tre_expected(fiducials, targets, fle_rms):
    """Expected RMS target registration error at each target, first order (m,) or (..., m).

    Fitzpatrick, West and Maurer (1998):

        <TRE^2(r)> = (<FLE^2> / N) (1 + (1/3) sum_k d_k^2 / f_k^2)

    for ``N`` fiducials with an isotropic, homogeneous localization error of 3-D RMS
    ``fle_rms``; ``d_k`` is the distance of the target from principal axis ``k`` of the fiducial
    configuration (axes through the fiducials' centroid) and ``f_k`` the RMS distance of the
    fiducials from that axis. ``fiducials`` (..., N, 3), ``targets`` (..., m, 3).
    """
    c, V, f2 = _principal(fiducials)
    targets = _check.array(targets, "targets", (3,))
    if targets.ndim < 2:
        raise ValueError(f"targets must have shape (..., m, 3), got shape {targets.shape}")
    fle = _nonnegative(fle_rms, "fle_rms")
    N = np.shape(fiducials)[-2]
    r = targets - c[..., None, :]
    proj = r @ V
    d2 = np.sum(r * r, axis=-1)[..., None] - proj**2
    ratio = np.sum(d2 / f2[..., None, :], axis=-1)
    return np.sqrt(fle**2 / N * (1.0 + ratio / 3.0))


def _nonnegative(x, name):
    a = np.asarray(x, dtype=np.float64)
    if a.ndim or not np.isfinite(a) or a < 0:
        raise ValueError(f"{name} must be a finite non-negative number, got {x!r}")
    return float(a)


def registration_covariance(fiducials, fle_rms):
    """First-order covariance (..., 6, 6) of the registration error, right perturbation.

    For ``B_i = T A_i + e_i`` with ``e_i ~ N(0, s^2 I)``, ``s^2 = fle_rms^2 / 3``, the
    estimate is ``T Exp(xi)`` with ``xi = (rho, phi)`` and, with the fiducials' centroid ``a``
    and inertia ``L = sum_i (|x_i|^2 I - x_i x_i^T)`` of ``x_i = A_i - a``,

        Cov(phi) = s^2 L^-1,    rho = delta + a x phi,   Cov(delta) = s^2 / N I,

    ``delta`` independent of ``phi`` (the linearized normal equations decouple at the centroid).
    It does not depend on ``T``: the residuals seen in frame A are isotropic too. The trace of
    its image at a target, ``[I, -sk(r)] S [I, -sk(r)]^T``, is :func:`tre_expected` squared.
    """
    F = _point_set(fiducials, "fiducials")
    s2 = _nonnegative(fle_rms, "fle_rms") ** 2 / 3.0
    N = F.shape[-2]
    a = F.mean(axis=-2)
    X = F - a[..., None, :]
    _not_collinear(X, np.full(N, 1.0 / N), "fiducials")
    L = np.sum(X * X, axis=(-2, -1))[..., None, None] * np.eye(3) - np.swapaxes(X, -1, -2) @ X
    S_phi = s2 * np.linalg.inv(L)
    K = so3.hat(a)                                   # rho = delta + K phi
    S = np.zeros(a.shape[:-1] + (6, 6))
    S[..., :3, :3] = s2 / N * np.eye(3) + K @ S_phi @ np.swapaxes(K, -1, -2)
    S[..., :3, 3:] = K @ S_phi
    S[..., 3:, :3] = S_phi @ np.swapaxes(K, -1, -2)
    S[..., 3:, 3:] = S_phi
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def rotation_from_vector_pairs(a, u, renormalize="cross"):
    """Taylor's "not-so-good" rotation from vector pairs ``R a_k = u_k`` (slide 53).

    Step 1: ``A = [a_1 ... a_n]``, ``U = [u_1 ... u_n]`` (3 x n); step 2: solve ``R A = U``,
    ``R = U A^+`` (the least-squares solution, ``U A^-1`` when n = 3); step 3: renormalize,
    by default with Taylor's cross-product recipe (slide 54, :func:`lielib.so3.renormalize`).
    ``a``, ``u``: (..., n, 3). Raises when ``A`` has rank < 3 (e.g. the centred vectors of only
    three points, which sum to zero): ``R A = U`` then does not determine ``R``.
    """
    a, u = _point_set(a, "a"), _point_set(u, "u")
    if a.shape[-2] != u.shape[-2]:
        raise ValueError(f"a and u must hold the same number of vectors, got {a.shape}, {u.shape}")
    A, U = np.swapaxes(a, -1, -2), np.swapaxes(u, -1, -2)
    s = np.linalg.svd(A, compute_uv=False)
    if np.any(s[..., 2] <= COLLINEAR_TOL * s[..., 0]):
        raise ValueError(f"the vectors a span less than 3 dimensions (smallest/largest singular "
                         f"value {np.min(s[..., 2] / s[..., 0]):.3g}; shape {a.shape}): "
                         "R A = U does not determine R")
    R = U @ np.linalg.pinv(A)
    return so3.renormalize(R, method=renormalize)


# ---------------------------------------------------------------------------------------------
# Pivot calibration


def _pivot_system(poses):
    T = _check.pose(poses, "poses")
    if T.ndim < 3:
        raise ValueError(f"poses must have shape (..., n, 4, 4), got shape {T.shape}")
    n = T.shape[-3]
    if n < 3:
        raise ValueError(f"pivot calibration needs at least 3 poses (two differ by a rotation "
                         f"about one axis, along which the tip is unobservable); got shape "
                         f"{T.shape}")
    R, p = T[..., :3, :3], T[..., :3, 3]
    minus_I = np.broadcast_to(-np.eye(3), R.shape)
    M = np.concatenate([R, minus_I], axis=-1).reshape(T.shape[:-3] + (3 * n, 6))
    return M, -p.reshape(T.shape[:-3] + (3 * n,)), n


def _solve_pivot(M, c):
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    if np.any(s[..., -1] <= PIVOT_RANK_TOL * s[..., 0]):
        raise ValueError(
            "the poses do not determine the tip and the pivot: they rotate about a single axis "
            f"(or not at all), along which the tip is unobservable (smallest/largest singular "
            f"value {np.min(s[..., -1] / s[..., 0]):.3g})")
    x = np.einsum("...ji,...j->...i", Vt, np.einsum("...ji,...j->...i", U, c) / s)
    return x, s, Vt


def pivot_calibration(poses):
    """Tip in the tool frame, pivot in the tracker frame, and the RMS residual distance.

    Taylor's notes, slide 57: every pose ``F_k = [R_k, p_k]`` (tool to tracker) of a tool
    pivoting about a fixed point satisfies ``b_post = R_k b_tip + p_k``, i.e.

        [R_k, -I] [b_tip; b_post] = -p_k,

    stacked over k and solved by least squares. ``poses`` (..., n, 4, 4), n >= 3, rotating
    about more than one axis; returns ``(p_tip (..., 3), p_pivot (..., 3), rms (...))`` with
    ``rms = sqrt(mean_k |R_k b_tip + p_k - b_post|^2)``.
    """
    M, c, n = _pivot_system(poses)
    x, _, _ = _solve_pivot(M, c)
    r = (np.einsum("...ij,...j->...i", M, x) - c).reshape(x.shape[:-1] + (n, 3))
    rms = np.sqrt(np.mean(np.sum(r * r, axis=-1), axis=-1))
    return x[..., :3], x[..., 3:], rms


def pivot_covariance(poses, sigma=None):
    """Covariance (..., 6, 6) of ``(b_tip, b_post)`` from :func:`pivot_calibration`.

    For tracker positions with independent errors ``N(0, sigma^2 I)`` and exact rotations the
    least-squares estimate has covariance ``sigma^2 (M^T M)^-1``, ``M`` the stacked
    ``[R_k, -I]``. With ``sigma=None`` it is estimated from the residuals,
    ``sigma^2 = |M x - c|^2 / (3 n - 6)`` (3 n equations, 6 unknowns).
    """
    M, c, n = _pivot_system(poses)
    x, s, Vt = _solve_pivot(M, c)
    if sigma is None:
        r = np.einsum("...ij,...j->...i", M, x) - c
        s2 = np.sum(r * r, axis=-1) / (3 * n - 6)
    else:
        s2 = np.asarray(_nonnegative(sigma, "sigma")) ** 2
    inv = np.einsum("...ki,...k,...kj->...ij", Vt, 1.0 / s**2, Vt)
    return np.asarray(s2)[..., None, None] * inv


# ---------------------------------------------------------------------------------------------
# Iterative closest point


class ICPResult(NamedTuple):
    """Outcome of :func:`icp`: the transform, RMS distance of the matched pairs, iterations run,
    whether the RMS settled within ``tol``, and the RMS after every iteration."""

    T: np.ndarray
    rms: float
    iterations: int
    converged: bool
    history: np.ndarray


def icp(source, target, T0=None, max_iter=50, tol=1e-6, trim=1.0, tree=None):
    """Point-to-point ICP (Besl and McKay 1992): ``T`` with ``target ~ T source``.

    From ``T0`` (identity when ``None``), repeat: match every moved source point to its nearest
    target point (``scipy.spatial.cKDTree``), keep the fraction ``trim`` of the pairs with the
    smallest distances (trimmed ICP, Chetverikov et al. 2002; 1 keeps all), and replace ``T``
    by :func:`register` of the source points onto their matches. Stops when the RMS distance of
    the kept pairs changes by less than ``tol`` (relative to the first iteration's RMS) or after
    ``max_iter`` iterations. ``tree`` lets repeated calls reuse a tree built on ``target``.
    ``source`` (n, 3), ``target`` (m, 3).
    """
    source = _point_set(source, "source")
    target = _point_set(target, "target")
    if source.ndim != 2 or target.ndim != 2:
        raise ValueError(f"icp takes single point sets (n, 3) and (m, 3), got shapes "
                         f"{source.shape} and {target.shape}")
    if not 0.0 < trim <= 1.0:
        raise ValueError(f"trim must lie in (0, 1], got {trim!r}")
    keep = max(3, int(round(trim * len(source))))
    _not_collinear(source - source.mean(axis=0), np.full(len(source), 1 / len(source)), "source")
    T = np.eye(4) if T0 is None else _check.pose(T0, "T0").copy()
    tree = cKDTree(target) if tree is None else tree
    w = np.full(keep, 1.0 / keep)
    history, converged = [], False
    for _ in range(int(max_iter)):
        moved = _apply(T, source)
        dist, idx = tree.query(moved)
        order = np.argsort(dist, kind="stable")[:keep]
        history.append(float(np.sqrt(np.mean(dist[order] ** 2))))
        T = _register(source[order], target[idx[order]], w, check=False)
        if len(history) > 1 and abs(history[-2] - history[-1]) <= tol * max(history[0], 1e-300):
            converged = True
            break
    moved = _apply(T, source)
    dist = np.sort(tree.query(moved)[0])[:keep]
    rms = float(np.sqrt(np.mean(dist**2)))
    return ICPResult(T, rms, len(history), converged, np.asarray(history))
