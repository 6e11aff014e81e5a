"""Means and confidence regions of uncertain spatial displacements.

The kinematic confidence ellipsoids of Yu, Ge, Langer and Arbab (2023) and the rotation and
translation confidence limits (RTCL) they compare against; plus the paper's clinical data (its
Table 1) and the reproduction of its Tables 2-5. The iterative mean on SE(3) to compare the
dual-quaternion mean with is :func:`lielib.uncertainty.mean`.

Conventions
-----------
* Displacements are unit dual quaternions of :mod:`lielib.dualquat`: (..., 8) arrays, real part
  first, each part scalar first (w, x, y, z), ``qd = 1/2 t qr``. The paper writes them scalar
  LAST (its Q4 = cos(theta/2)); the comparison with its tables converts explicitly with
  :func:`lielib.quaternion.to_scalar_last`.
* A *set* of displacements has shape (..., n, 8): the axis -2 runs over the n displacements.
* Relative displacements (see :func:`relative_displacements`): ``side="right"`` is
  ``W = V* Q`` (the paper's eq. (11)-(13); the body-frame difference, the book's default),
  ``side="left"`` is ``W = Q V*`` (the world-frame difference, which the paper's Table 3 prints).
* Dual Rodrigues parameters are those of :func:`lielib.dualquat.dual_rodrigues` (eq. (14)).
* Eigenvalues come in ascending order, as the paper's Table 5 lists them (lambda_1 smallest).
* Lengths are in the unit of the data (the paper's are millimetres); angles in radians except
  where the paper's degrees arrive (Table 1).

Reproducing the paper's Tables 2-5 (:func:`reproduce_tables`, :func:`search_conventions`)
-------------------------------------------------------------------------------------------
From Table 1 alone, in full precision, every printed entry of Tables 2-5 is reproduced to half
a unit of its last printed digit under :data:`YU2023_CONVENTIONS`, and under no other
combination tried: Table 1's angles in degrees with R = R_z(gamma) R_x(alpha) R_y(beta), the
dual part 1/2 t qr with t in mm; but also a mean whose dual part is 1/n of eq. (8)'s, relative
displacements W_i = Q_i V* where eq. (11) writes V* Q_i, and Sigma_R^0 in m^2 where Tables 2-4
are in mm. :data:`PAPER_CONVENTIONS` gives the numbers the paper's own equations give.

Sources: Yu et al. (2023), ``seeds/000_84c861579eec850e.txt``, eqs. (4)-(16) and Tables 1-5;
"""

import csv
import dataclasses
import itertools
import math
from importlib import resources

import numpy as np
from scipy import stats

from . import _check, dualquat, euler, quaternion, uncertainty

__all__ = [
    "dual_quaternion_mean", "relative_displacements", "kinematic_covariances",
    "principal_axes", "confidence_scale", "ellipsoid_radii", "ellipsoid_volume",
    "ellipsoid_surface", "mahalanobis2", "displacements_from_dual_rodrigues",
    "KinematicConfidence", "kinematic_confidence",
    "rtcl_parameters", "rtcl_covariance", "RTCL", "rtcl", "region_coverage", "REGIONS",
    "predictive_coverage", "fitted_coverage_sd", "coverage_spread", "coverage_band",
    "coverage_sample_size",
    "load_yu2023_table1", "yu2023_dual_quaternions", "yu2023_poses", "yu2023_parameters",
    "PrintedTable", "load_yu2023_tables",
    "Conventions", "YU2023_CONVENTIONS", "PAPER_CONVENTIONS", "CONVENTION_OPTIONS",
    "TableComparison", "reproduce_tables", "search_conventions",
]

#: Tolerance on |qr| - 1 and on qr . qd for arguments that must be unit dual quaternions.
UNIT_TOL = 1e-6
#: An eigenvalue at or below this fraction of the largest one counts as zero (a flat region).
DEGENERATE_RTOL = 1e-12


# -- validation ----------------------------------------------------------------------------------
def _unit_dual(dq, name, tol=UNIT_TOL):
    """``dq`` as (..., 8) unit dual quaternions: dual-number norm 1 + 0 eps (eqs. (4)-(6))."""
    dq = _check.array(dq, name, (8,))
    if dq.size == 0:
        return dq
    n = dualquat.norm(dq)
    scale = np.maximum(1.0, np.linalg.norm(dq[..., 4:], axis=-1))
    bad_re = np.abs(n.re - 1.0) > tol
    bad_du = np.abs(n.du) > tol * scale
    if np.any(bad_re | bad_du):
        raise ValueError(
            f"{name} must be unit dual quaternions, dual-number norm 1 + 0 eps (Yu et al. eqs. "
            f"(5)-(6)): |qr| in [{n.re.min():.6g}, {n.re.max():.6g}], max |qr . qd| = "
            f"{np.max(np.abs(n.du * n.re)):.3g}, tol {tol:g} (shape {dq.shape}); "
            "normalize them with lielib.dualquat.normalize first"
        )
    return dq


def _vectors(x, name):
    """``x`` as a float64 array of vectors (..., k), any k >= 1."""
    if np.ndim(x) < 1:
        raise ValueError(f"{name} must be an array of vectors (..., k), got shape {np.shape(x)}")
    return _check.array(x, name, np.shape(x)[-1:])


def _set_of(x, name, trailing, at_least):
    """``x`` as a set (..., n, *trailing) with n >= at_least."""
    x = _check.array(x, name, trailing)
    if x.ndim < len(trailing) + 1:
        raise ValueError(f"{name} must be a set of shape (..., n, {', '.join(map(str, trailing))}), "
                         f"got shape {x.shape}")
    n = x.shape[-len(trailing) - 1]
    if n < at_least:
        raise ValueError(f"{name} holds {n} displacement(s); this needs at least {at_least} "
                         f"(shape {x.shape})")
    return x


def _side(side):
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' (W = V* Q, eq. 11) or 'left' (W = Q V*), got {side!r}")
    return side


# -- means ---------------------------------------------------------------------------------------
def _hemisphere(dq):
    """Turn every Q_i into one hemisphere, chosen from all the data at once.

    Q and -Q are the same displacement, but the sum of eq. (8) would cancel them. The hemisphere
    is that of u, the dominant eigenvector of sum_i qr_i qr_i^T (the axis the real parts cluster
    about, whatever their signs: Markley et al. 2007): Q_i becomes -Q_i when qr_i . u < 0. The
    rule does not depend on the order of the data, and it is equivariant: a unit A, B map the
    qr_i by an orthogonal 4 x 4 matrix, which carries u along. u's own sign only decides the
    sign of the result, and is taken on Q_1's side so that one displacement stays itself.
    """
    qr = dq[..., :4]
    u = np.linalg.eigh(np.einsum("...ni,...nj->...ij", qr, qr))[1][..., :, -1]
    u = np.where(np.sum(qr[..., 0, :] * u, axis=-1, keepdims=True) < 0.0, -u, u)
    dots = np.sum(qr * u[..., None, :], axis=-1, keepdims=True)
    return np.where(dots < 0.0, -dq, dq)


def dual_quaternion_mean(dq, tol=UNIT_TOL):
    """Mean displacement V = sum_i Q_i / S, S = |sum_i Q_i| (dual-number norm); Yu et al. eq. (8).

    ``dq`` (..., n, 8) unit dual quaternions; returns (..., 8), a unit dual quaternion. The
    division by the dual number S = |qr_s| + eps (qr_s . qd_s)/|qr_s| of the sum s scales the real
    part to unit length and removes the dual part's component along it (Study condition).
    Signs are first aligned to one hemisphere chosen from all the data (see :func:`_hemisphere`),
    so the mean does not depend on the order of the Q_i nor on their signs; the result is
    equivariant, mean(A Q_i B) = A mean(Q_i) B for unit A, B, like the iterative mean on SE(3),
    :func:`lielib.uncertainty.mean`, with which it agrees to second order in the spread. The
    formula is meant for data spread well within a hemisphere; for wider spreads it still
    returns a unit dual quaternion, a biased mean.
    """
    dq = _set_of(_unit_dual(dq, "dq", tol), "dq", (8,), 1)
    # After the alignment every qr_i . u >= 0, so |sum qr_i| >= sum |qr_i . u| >= sqrt(lambda_max)
    # >= sqrt(n / 4) (the trace of sum qr qr^T is n): the dual division never meets a zero.
    return dualquat.normalize(np.sum(_hemisphere(dq), axis=-2))


# -- relative displacements, kinematic covariances -----------------------------------------------
def relative_displacements(dq, mean, side="right", tol=UNIT_TOL):
    """Relative displacements W_i of Q_i with respect to the mean V; Yu et al. eq. (11).

    ``side="right"``: W_i = V* Q_i, so Q_i = V W_i: eq. (11) and its matrix form (12)-(13)
    (which is exactly the Hamilton product V* Q in the paper's scalar-last layout).
    ``side="left"``: W_i = Q_i V*, so Q_i = W_i V: what the paper's Table 3 prints.
    ``dq`` (..., n, 8) and ``mean`` (..., 8) unit; returns (..., n, 8).
    """
    _side(side)
    dq = _unit_dual(dq, "dq", tol)
    mean = _unit_dual(mean, "mean", tol)[..., None, :]
    vc = dualquat.conjugate_quaternion(mean)
    return dualquat.multiply(vc, dq) if side == "right" else dualquat.multiply(dq, vc)


def kinematic_covariances(r, r0):
    """[Sigma_R] = 1/n sum_i R_i R_i^T and [Sigma_R^0] = 1/n sum_i R0_i R0_i^T; Yu et al. eq. (15).

    ``r``, ``r0``: real and dual parts (..., n, 3) of the dual Rodrigues parameters of the relative
    displacements. Second moments about zero (the mean displacement), normalised by n, as the
    paper writes them. Returns the two (..., 3, 3) matrices; needs n >= 2.
    """
    r = _set_of(r, "r", (3,), 2)
    r0 = _set_of(r0, "r0", (3,), 2)
    if r.shape != r0.shape:
        raise ValueError(f"r and r0 must have the same shape, got {r.shape} and {r0.shape}")
    n = r.shape[-2]
    second = lambda x: np.einsum("...ni,...nj->...ij", x, x) / n  # noqa: E731
    return second(r), second(r0)


def principal_axes(cov):
    """Eigen-decomposition of a symmetric PSD matrix: eigenvalues ascending, vectors as columns.

    The paper's lambda_1 <= lambda_2 <= lambda_3 (Table 5); each eigenvector's largest component
    is made positive so the result is deterministic. Returns (values (..., d), vectors (..., d, d)).
    """
    shape = np.shape(cov)
    if len(shape) < 2 or shape[-1] != shape[-2]:
        raise ValueError(f"cov must be a square matrix (..., d, d), got shape {shape}")
    cov = _check.covariance(cov, "cov", shape[-1])
    values, vectors = np.linalg.eigh(cov)
    big = np.take_along_axis(vectors, np.argmax(np.abs(vectors), axis=-2)[..., None, :], axis=-2)
    return values, vectors * np.where(big < 0.0, -1.0, 1.0)


# -- ellipsoids ----------------------------------------------------------------------------------
def confidence_scale(level=0.95, dof=3):
    """alpha with alpha^2 = chi2.ppf(level, dof): the scale of eq. (16).

    A Gaussian in ``dof`` dimensions lies in x^T Sigma^-1 x <= alpha^2 with probability ``level``;
    the paper's alpha^2 = 7.815 is chi2.ppf(0.95, 3) = 7.8147 rounded.
    """
    level = float(level)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie strictly between 0 and 1, got {level!r}")
    if int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a positive whole number, got {dof!r}")
    return float(np.sqrt(stats.chi2.ppf(level, int(dof))))


def _eigenvalues(values, name="eigenvalues"):
    values = _vectors(values, name)
    top = np.max(values, axis=-1, keepdims=True, initial=0.0)
    if np.any(values < -1e-9 * np.maximum(top, np.finfo(float).tiny)):
        raise ValueError(f"{name} must be >= 0 (got {np.min(values):.3g}; shape {values.shape})")
    return np.clip(values, 0.0, None)


def ellipsoid_radii(eigenvalues, alpha):
    """Semi-axes alpha sqrt(lambda_k) of the ellipsoid sum_k r_k^2 / lambda_k <= alpha^2 (eq. (16)).

    A zero eigenvalue gives a zero semi-axis: the region is flat in that direction (data on a
    subgroup), which :func:`mahalanobis2` refuses to invert.
    """
    return float(alpha) * np.sqrt(_eigenvalues(eigenvalues))


def ellipsoid_volume(eigenvalues, alpha):
    """Volume pi^(d/2) / Gamma(d/2 + 1) prod_k alpha sqrt(lambda_k) of a d-dimensional ellipsoid."""
    radii = ellipsoid_radii(eigenvalues, alpha)
    d = radii.shape[-1]
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1) * np.prod(radii, axis=-1)


def ellipsoid_surface(cov, alpha, n=24):
    """Points x = E diag(radii) u on the surface x^T cov^-1 x = alpha^2 of a 3x3 ``cov``.

    ``u`` runs over a latitude-longitude grid of the unit sphere (n latitudes, 2n longitudes),
    so the result has shape (n, 2n, 3) and draws with ``plot_surface`` or as three orthographic
    views (the paper's Figs. 1 and 2 plot the principal coordinates E^T x).
    """
    values, vectors = principal_axes(cov)
    if values.shape != (3,):
        raise ValueError(f"cov must be one 3x3 matrix, got shape {np.shape(cov)}")
    if int(n) < 2:
        raise ValueError(f"n must be at least 2, got {n!r}")
    lat = np.linspace(0.0, np.pi, int(n))
    lon = np.linspace(0.0, 2.0 * np.pi, 2 * int(n))
    u = np.stack([np.outer(np.sin(lat), np.cos(lon)), np.outer(np.sin(lat), np.sin(lon)),
                  np.outer(np.cos(lat), np.ones_like(lon))], axis=-1)
    return (u * ellipsoid_radii(values, alpha)) @ vectors.T


def _correlation(cov):
    """(scales, correlation matrices, degenerate) of covariances (..., d, d).

    The degeneracy test is on the correlation matrix, so it does not depend on units: a 6-D
    covariance of translations in mm and rotations in rad is not flat just because its
    eigenvalues span many decades. Degenerate: a zero variance, or a correlation eigenvalue at
    or below ``DEGENERATE_RTOL`` of the largest.
    """
    scale = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None))
    flat = np.any(scale <= 0.0, axis=-1)
    s = np.where(scale > 0.0, scale, 1.0)
    corr = cov / (s[..., :, None] * s[..., None, :])
    values = np.linalg.eigvalsh(corr)
    flat |= values[..., 0] <= DEGENERATE_RTOL * np.max(values, axis=-1, initial=0.0)
    return s, corr, flat


def mahalanobis2(x, cov, mean=None):
    """Squared Mahalanobis distance (x - mean)^T cov^-1 (x - mean); ``x`` (..., d), ``cov``
    (..., d, d), broadcasting.

    Computed in standardised coordinates x_k / sqrt(cov_kk) with the correlation matrix, which
    keeps full accuracy when the coordinates have different units. ValueError when ``cov`` is
    degenerate (see :func:`_correlation`): the region is then flat and membership is not a
    matter of a finite distance.
    """
    cov = np.asarray(cov, dtype=np.float64)
    principal_axes(cov)  # shape, symmetry and PSD checks
    scale, corr, flat = _correlation(cov)
    if np.any(flat):
        values = np.linalg.eigvalsh(cov)
        raise ValueError(f"cov is degenerate (eigenvalues {np.array2string(values, precision=3)}): "
                         "the region has zero thickness along the first principal axis")
    d = cov.shape[-1]
    x = _check.array(x, "x", (d,))
    if mean is not None:
        x = x - _check.array(mean, "mean", (d,))
    values, vectors = np.linalg.eigh(corr)
    y = np.einsum("...ij,...i->...j", vectors, x / scale)
    return np.sum(y * y / values, axis=-1)


def displacements_from_dual_rodrigues(mean, r, r0, side="right"):
    """The displacements whose relative displacements to ``mean`` have the parameters r + eps r0.

    Reverses eq. (14): W = (1 + r_hat) / |1 + r_hat| (:func:`lielib.dualquat.from_dual_rodrigues`),
    then Q = V W for ``side="right"`` (W = V* Q) or Q = W V for ``side="left"``. ``mean`` (..., 8),
    ``r`` and ``r0`` (..., 3), broadcasting; returns (..., 8).
    """
    _side(side)
    mean = _unit_dual(mean, "mean")
    w = dualquat.from_dual_rodrigues(r, r0)
    return dualquat.multiply(mean, w) if side == "right" else dualquat.multiply(w, mean)


@dataclasses.dataclass(frozen=True)
class KinematicConfidence:
    """The kinematic confidence ellipsoids of one set of displacements (Yu et al., secs. 3-5).

    ``mean`` (8,), ``relative`` (n, 8), ``r``, ``r0`` (n, 3), ``cov_r``, ``cov_r0`` (3, 3),
    ``eigenvalues_r``, ``eigenvalues_r0`` (3,) ascending, ``eigenvectors_r``, ``eigenvectors_r0``
    (3, 3) as columns, ``alpha``, ``radii_r``, ``radii_r0`` (3,), ``level``, ``dof``, ``side``.
    """

    mean: np.ndarray
    relative: np.ndarray
    r: np.ndarray
    r0: np.ndarray
    cov_r: np.ndarray
    cov_r0: np.ndarray
    eigenvalues_r: np.ndarray
    eigenvectors_r: np.ndarray
    eigenvalues_r0: np.ndarray
    eigenvectors_r0: np.ndarray
    alpha: float
    radii_r: np.ndarray
    radii_r0: np.ndarray
    level: float
    dof: int
    side: str

    def dual_rodrigues(self, dq):
        """(r, r0) of the displacements ``dq`` (..., 8) relative to this mean."""
        w = relative_displacements(np.asarray(dq)[..., None, :], self.mean, self.side)[..., 0, :]
        return dualquat.dual_rodrigues(w)

    def contains(self, dq):
        """(in_r, in_r0): whether each displacement lies in each of the two ellipsoids (eq. (16)).

        A displacement is in the kinematic region when both hold. ValueError if a covariance is
        degenerate (see :func:`mahalanobis2`).
        """
        r, r0 = self.dual_rodrigues(dq)
        a2 = self.alpha ** 2
        return mahalanobis2(r, self.cov_r) <= a2, mahalanobis2(r0, self.cov_r0) <= a2

    def surfaces(self, n=24):
        """Surface points (n, 2n, 3) of the two ellipsoids in dual Rodrigues coordinates."""
        return (ellipsoid_surface(self.cov_r, self.alpha, n),
                ellipsoid_surface(self.cov_r0, self.alpha, n))

    def displacements(self, r, r0):
        """Displacements with the given dual Rodrigues parameters (eq. (14) reversed)."""
        return displacements_from_dual_rodrigues(self.mean, r, r0, self.side)


def kinematic_confidence(dq, level=0.95, dof=3, side="right", tol=UNIT_TOL):
    """Kinematic confidence ellipsoids of the displacements ``dq`` (n, 8); Yu et al. secs. 3-5.

    Mean V (eq. (8)), relative displacements W_i (eq. (11), ``side``), dual Rodrigues parameters
    (eq. (14)), the covariances of eq. (15), their eigen-decompositions and the semi-axes
    alpha sqrt(lambda) with alpha^2 = chi2.ppf(level, dof) (eq. (16)). Deviations from a mean
    span at most n - 1 directions to first order, so a 3-D region needs n >= 4.
    Degenerate covariances (data on a subgroup) give zero semi-axes; see :func:`mahalanobis2`.

    Dual quaternions are ``(..., 8)``: the real part first, each part scalar first ``(w, x,
    y, z)``.
    """
    _side(side)
    dq = _set_of(_unit_dual(dq, "dq", tol), "dq", (8,), 4)
    if dq.ndim != 2:
        raise ValueError(f"dq must be one set of shape (n, 8), got shape {dq.shape}")
    mean = dual_quaternion_mean(dq, tol)
    w = relative_displacements(dq, mean, side, tol)
    r, r0 = dualquat.dual_rodrigues(w)
    cov_r, cov_r0 = kinematic_covariances(r, r0)
    lam, vec = principal_axes(cov_r)
    lam0, vec0 = principal_axes(cov_r0)
    alpha = confidence_scale(level, dof)
    return KinematicConfidence(mean, w, r, r0, cov_r, cov_r0, lam, vec, lam0, vec0, alpha,
                               ellipsoid_radii(lam, alpha), ellipsoid_radii(lam0, alpha),
                               float(level), int(dof), side)


# -- RTCL ------------------------------------------------------------------------------------------
def rtcl_parameters(d, angles):
    """The six RTCL parameters (a, b, c, alpha, beta, gamma): translation then Euler angles.

    The paper's sec. 1 and 3, after Remeijer et al. (2002): the numbers of Table 1 side by side,
    treated as one Euclidean 6-vector. ``d``, ``angles`` (..., 3) -> (..., 6).
    """
    d = _check.array(d, "d", (3,))
    angles = _check.array(angles, "angles", (3,))
    d, angles = np.broadcast_arrays(d, angles)
    return np.concatenate([d, angles], axis=-1)


def rtcl_covariance(params, mean=None):
    """1/n sum_i (x_i - m)(x_i - m)^T of Euclidean parameter vectors ``params`` (..., n, k).

    Normalised by n like the paper's eq. (15); ``mean`` defaults to the arithmetic mean. n >= 2.
    """
    params = _set_of(_vectors(params, "params"), "params", np.shape(params)[-1:], 2)
    m = np.mean(params, axis=-2) if mean is None else _check.array(mean, "mean", params.shape[-1:])
    x = params - m[..., None, :]
    return np.einsum("...ni,...nj->...ij", x, x) / params.shape[-2]


@dataclasses.dataclass(frozen=True)
class RTCL:
    """Rotation and translation confidence limits: a k-D ellipsoid in parameter space.

    ``mean`` (k,), ``cov`` (k, k), ``eigenvalues`` (k,) ascending, ``eigenvectors`` (k, k)
    columns, ``alpha`` with alpha^2 = chi2.ppf(level, k), ``radii`` (k,), ``level``.
    """

    mean: np.ndarray
    cov: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    alpha: float
    radii: np.ndarray
    level: float

    def mahalanobis2(self, params):
        return mahalanobis2(params, self.cov, self.mean)

    def contains(self, params):
        """Whether parameter vectors (..., k) lie in the region."""
        return self.mahalanobis2(params) <= self.alpha ** 2

    def volume(self):
        return float(ellipsoid_volume(self.eigenvalues, self.alpha))


def rtcl(params, level=0.95):
    """RTCL region of parameter vectors ``params`` (n, k), e.g. :func:`rtcl_parameters` (k = 6).

    Arithmetic mean, covariance of :func:`rtcl_covariance`, alpha^2 = chi2.ppf(level, k). Yu et
    al. describe RTCL only in words; Remeijer et al. (2002), its origin, is not among the book's
    sources, so the normalisation by n (as eq. (15)) is this module's choice. n points about
    their own mean span at most n - 1 directions, so it needs n >= k + 1; a
    covariance that is still degenerate raises ValueError.
    """
    params = _vectors(params, "params")
    if params.ndim != 2:
        raise ValueError(f"params must be one set of shape (n, k), got shape {params.shape}")
    k = params.shape[-1]
    _set_of(params, "params", (k,), k + 1)
    cov = rtcl_covariance(params)
    values, vectors = principal_axes(cov)
    if _correlation(cov)[2]:
        raise ValueError(f"the RTCL covariance is degenerate (eigenvalues "
                         f"{np.array2string(values, precision=3)}): the parameters lie in a "
                         "lower-dimensional subspace")
    alpha = confidence_scale(level, k)
    return RTCL(np.mean(params, axis=0), cov, values, vectors, alpha,
                ellipsoid_radii(values, alpha), float(level))


# -- the three regions side by side ----------------------------------------------------------------
#: The regions :func:`region_coverage` tests, in its order.
REGIONS = ("kinematic", "kinematic_r", "kinematic_r0", "dual_rodrigues_6d", "rtcl", "se3")


def _inside(x, cov, alpha):
    """x (..., m, d) against one covariance (..., d, d) per set: x^T cov^-1 x <= alpha^2."""
    return mahalanobis2(x, cov[..., None, :, :]) <= alpha ** 2


def region_coverage(fit, test, level=0.95, side="right", conventions=None):
    """Fraction of the displacements ``test`` that lie in each ``level`` region fitted to ``fit``.

    ``fit`` (..., n, 8) and ``test`` (..., m, 8) unit dual quaternions; the leading dimensions
    are independent experiments. The regions (keys of the result, each an array (...)):

    * ``"kinematic"``: inside both kinematic ellipsoids of Yu et al. (eqs. (8), (11), (14)-(16),
      relative displacements on ``side``), each at ``level`` with 3 degrees of freedom;
      ``"kinematic_r"``, ``"kinematic_r0"``: inside the one or the other;
    * ``"dual_rodrigues_6d"``: the 6-D ellipsoid of (r, r0) jointly, second moments about the
      mean as eq. (15), alpha^2 = chi2.ppf(level, 6) (the two ellipsoids' joint version);
    * ``"rtcl"``: the RTCL ellipsoid of the parameters (d, Euler angles) read with
      ``conventions`` (:func:`yu2023_parameters`; default :data:`YU2023_CONVENTIONS`), as
      :func:`rtcl`;
    * ``"se3"``: the tangent-space Gaussian on SE(3): :func:`lielib.uncertainty.mean`,
      :func:`lielib.uncertainty.covariance` (right, ddof=1), chi-square with 6 degrees.

    Needs n >= 7 (a 6-D covariance from n points about their mean has rank <= n - 1);
    ValueError when a covariance is degenerate.

    Dual quaternions are ``(..., 8)``: the real part first, each part scalar first ``(w, x,
    y, z)``.
    SE(3) tangent vectors are ``(rho, phi)``, translation first.
    """
    _side(side)
    fit = _set_of(_unit_dual(fit, "fit"), "fit", (8,), 7)
    test = _set_of(_unit_dual(test, "test"), "test", (8,), 1)
    lead = np.broadcast_shapes(fit.shape[:-2], test.shape[:-2])
    fit = np.broadcast_to(fit, lead + fit.shape[-2:])
    test = np.broadcast_to(test, lead + test.shape[-2:])
    a3, a6 = confidence_scale(level, 3), confidence_scale(level, 6)
    out = {}

    mean = dual_quaternion_mean(fit)
    r, r0 = dualquat.dual_rodrigues(relative_displacements(fit, mean, side))
    cov_r, cov_r0 = kinematic_covariances(r, r0)
    t, t0 = dualquat.dual_rodrigues(relative_displacements(test, mean, side))
    out["kinematic_r"] = _inside(t, cov_r, a3)
    out["kinematic_r0"] = _inside(t0, cov_r0, a3)
    out["kinematic"] = out["kinematic_r"] & out["kinematic_r0"]
    joint = np.concatenate([r, r0], axis=-1)
    out["dual_rodrigues_6d"] = _inside(np.concatenate([t, t0], axis=-1),
                                       rtcl_covariance(joint, np.zeros(6)), a6)

    conventions = YU2023_CONVENTIONS if conventions is None else conventions
    p_fit = rtcl_parameters(*yu2023_parameters(fit, conventions))
    p_test = rtcl_parameters(*yu2023_parameters(test, conventions))
    m = np.mean(p_fit, axis=-2)
    out["rtcl"] = _inside(p_test - m[..., None, :], rtcl_covariance(p_fit), a6)

    # lielib.uncertainty puts the samples first: (n, ..., 4, 4).
    T_fit = np.moveaxis(dualquat.to_matrix(fit), -3, 0)
    T_test = dualquat.to_matrix(test)
    M = uncertainty.mean(T_fit)
    S = uncertainty.covariance(T_fit, M, side="right", ddof=1)
    d = uncertainty.mahalanobis(T_test, M[..., None, :, :], S[..., None, :, :])
    out["se3"] = d ** 2 <= a6 ** 2
    return {k: np.mean(out[k], axis=-1) for k in REGIONS}


# -- how far a fitted region's coverage strays ---------------------------------------------------
def _fit_size(level, dof, n_fit, ddof):
    confidence_scale(level, dof)                       # validates level and dof
    n_fit, ddof = int(n_fit), int(ddof)
    if ddof not in (0, 1):
        raise ValueError(f"ddof must be 0 (second moments / n) or 1 (/ (n - 1)), got {ddof!r}")
    if n_fit <= dof:
        raise ValueError(f"n_fit must exceed dof = {dof} for a regular covariance, got {n_fit}")
    return level, int(dof), n_fit, n_fit - ddof


def predictive_coverage(level, dof, n_fit, ddof=1):
    """Probability that a new draw lies in the ``level`` region fitted to ``n_fit`` Gaussian draws.

    The region ``(x - xbar)^T S^-1 (x - xbar) <= chi2_dof(level)`` with the sample mean ``xbar``
    and ``S = sum_i (x_i - xbar)(x_i - xbar)^T / m``, ``m = n_fit - ddof``. For a new draw ``x``,
    ``x - xbar ~ N(0, (1 + 1/n) Sigma)`` independently of ``S``, so its squared distance is
    Hotelling's ``T^2 = m (n + 1) d / (n (n - d)) F_{d, n-d}`` and the coverage (averaged over
    the fits) is ``P(F_{d,n-d} <= alpha^2 n (n - d) / (m (n + 1) d))``.
    """
    level, d, n, m = _fit_size(level, dof, n_fit, ddof)
    a2 = stats.chi2.ppf(level, d)
    return float(stats.f.cdf(a2 * n * (n - d) / (m * (n + 1) * d), d, n - d))


def fitted_coverage_sd(level, dof, n_fit, ddof=1):
    """Standard deviation, from fit to fit, of the true coverage of a region fitted to ``n_fit`` draws.

    Whitened by the true covariance, the fitted one is ``W = I + E``; to first order a new draw
    lies in the region when ``|y|^2 <= alpha^2 (1 + u^T E u)`` (``u`` its direction, uniform), so
    the coverage is ``F_d(alpha^2) + alpha^2 f_d(alpha^2) tr(E) / d`` (the mean's error enters
    at second order only, the region being symmetric). ``m W`` is Wishart(I, n - 1), so
    ``m tr W ~ chi2_{d (n-1)}`` and ``Var tr E = 2 d (n - 1) / m^2``: the standard deviation is
    ``alpha^2 f_d(alpha^2) sqrt(2 (n - 1) / d) / m``, ``f_d`` the chi-square density.
    """
    level, d, n, m = _fit_size(level, dof, n_fit, ddof)
    a2 = stats.chi2.ppf(level, d)
    return float(a2 * stats.chi2.pdf(a2, d) * math.sqrt(2.0 * (n - 1) / d) / m)


def coverage_spread(level, dof, n_fit, n_test, ddof=1):
    """Standard deviation of the share of ``n_test`` new draws inside a region fitted to ``n_fit``.

    Given the region, the count is binomial (variance ``C (1 - C) / n_test``, ``C`` near
    :func:`predictive_coverage`); the region's own coverage varies from fit to fit by
    :func:`fitted_coverage_sd`; the two add as variances (total variance, the test draws being
    independent of the fit).
    """
    p = predictive_coverage(level, dof, n_fit, ddof)
    n_test = int(n_test)
    if n_test < 1:
        raise ValueError(f"n_test must be a positive count, got {n_test}")
    return float(math.sqrt(p * (1 - p) / n_test + fitted_coverage_sd(level, dof, n_fit, ddof) ** 2))


def coverage_band(level, dof, n_fit, n_test, ddof=1, alpha=1e-6):
    """``(lo, hi)``: the share of ``n_test`` new draws a right fitted region stays within.

    :func:`predictive_coverage` plus or minus ``z`` times :func:`coverage_spread`, ``z`` the
    normal quantile at two-sided ``alpha`` (the share is a sum of many small independent terms;
    divide ``alpha`` by the number of comparisons made, Bonferroni). A share outside says the
    region is not the right Gaussian region in its own coordinates, or the draws not Gaussian.
    """
    z = stats.norm.isf(float(alpha) / 2)
    p = predictive_coverage(level, dof, n_fit, ddof)
    s = coverage_spread(level, dof, n_fit, n_test, ddof)
    return p - z * s, p + z * s



def coverage_sample_size(level, dof, resolution, ddof=1, alpha=1e-6):
    """The fewest ``n`` such that a region fitted to ``n`` draws and tested on ``n`` more has a
    :func:`coverage_band` of half-width at most ``resolution``.

    A share further than ``resolution`` from the predictive coverage then lies outside the band
    of a right region. The variance falls as ``1/n``, so ``n`` is found by bisection.
    """
    resolution = float(resolution)
    if not 0.0 < resolution < 1.0:
        raise ValueError(f"resolution must lie in (0, 1), got {resolution!r}")

    def half_width(n):
        lo, hi = coverage_band(level, dof, n, n, ddof, alpha)
        return (hi - lo) / 2

    lo, hi = int(dof) + 1, 2 * (int(dof) + 1)
    while half_width(hi) > resolution:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if half_width(mid) <= resolution else (mid, hi)
    return hi


# -- the paper's data ----------------------------------------------------------------------------
def _data_rows(filename):
    text = resources.files("lielib").joinpath("data", filename).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    return list(csv.DictReader(lines))


def load_yu2023_table1():
    """Table 1 of Yu et al. (2023): translations d_i (7, 3) in mm, Euler angles (7, 3) in degrees.

    Columns as printed: d = (a, b, c), angles = (alpha, beta, gamma). The rotation they stand for
    is R = R_z(gamma) R_x(alpha) R_y(beta) (see :data:`YU2023_CONVENTIONS`): use
    :func:`yu2023_dual_quaternions` or :func:`yu2023_poses` to convert.

    Dual quaternions are ``(..., 8)``: the real part first, each part scalar first ``(w, x,
    y, z)``.
    """
    rows = _data_rows("yu2023_table1.csv")
    d = np.array([[float(r[k]) for k in ("a_mm", "b_mm", "c_mm")] for r in rows])
    angles = np.array([[float(r[k]) for k in ("alpha_deg", "beta_deg", "gamma_deg")] for r in rows])
    return d, angles


@dataclasses.dataclass(frozen=True)
class Conventions:
    """The choices that turn the paper's Table 1 into its Tables 2-5 (none is stated in the paper).

    euler_seq, euler_order: the rotation is ``euler.to_matrix(angles[..., euler_order], euler_seq)``
      with ``angles = (alpha, beta, gamma)`` of Table 1, i.e. euler_order picks which printed
      angle goes with the first, second, third axis of the scipy-spelt sequence;
    angle_unit: "deg" or "rad", how Table 1's angles are read;
    passive: True reads the rotation as R^T (a rotation of the frame instead of the body);
    dual_part: "tq" for qd = 1/2 t qr (translation after rotation, the book's), "qt" for 1/2 qr t;
    mean: "eq8" (the paper's eq. (8)), "eq8_dual_over_n" (eq. (8) with the dual part divided by n
      once more, what Table 2 prints), "real_norm" (sum divided by the real number |qr_sum|);
    relative: "V*Q" (eq. (11)), "QV*" (Table 3), "Q*V", "VQ*";
    covariance: "eq15" (1/n sum R R^T) or "sample" (1/(n-1) sum (R - Rbar)(R - Rbar)^T);
    sigma0_unit: the unit in which Table 5's printed Sigma_R^0 times 1e-6 is read, "m^2" or "mm^2".
    """

    euler_seq: str = "yxz"
    euler_order: tuple = (1, 0, 2)
    angle_unit: str = "deg"
    passive: bool = False
    dual_part: str = "tq"
    mean: str = "eq8_dual_over_n"
    relative: str = "QV*"
    covariance: str = "eq15"
    sigma0_unit: str = "m^2"


_SEQUENCES = tuple(s for s in ("".join(p) for p in itertools.product("xyz", repeat=3))
                   if s[0] != s[1] and s[1] != s[2])
#: Every option of every field of :class:`Conventions` (24 sequences: 12 extrinsic, 12 intrinsic).
CONVENTION_OPTIONS = {
    "euler_seq": _SEQUENCES + tuple(s.upper() for s in _SEQUENCES),
    "euler_order": tuple(itertools.permutations(range(3))),
    "angle_unit": ("deg", "rad"),
    "passive": (False, True),
    "dual_part": ("tq", "qt"),
    "mean": ("eq8", "eq8_dual_over_n", "real_norm"),
    "relative": ("V*Q", "QV*", "Q*V", "VQ*"),
    "covariance": ("eq15", "sample"),
    "sigma0_unit": ("m^2", "mm^2"),
}

#: The conventions under which every printed entry of Tables 2-5 is reproduced to its rounding.
YU2023_CONVENTIONS = Conventions()
#: The paper's own equations (8), (11) and (15), with the Table-1 reading found for Table 2.
PAPER_CONVENTIONS = dataclasses.replace(YU2023_CONVENTIONS, mean="eq8", relative="V*Q")


def _check_conventions(c):
    for field in dataclasses.fields(Conventions):
        value = getattr(c, field.name)
        if field.name == "euler_order":
            value = tuple(value)
        if value not in CONVENTION_OPTIONS[field.name]:
            raise ValueError(f"conventions.{field.name} must be one of "
                             f"{CONVENTION_OPTIONS[field.name]}, got {value!r}")


def yu2023_dual_quaternions(d, angles, conventions=YU2023_CONVENTIONS):
    """Unit dual quaternions (..., 8) of displacements given as in Table 1 (d in mm, angles).

    Under the default conventions: qr = quat(R_z(gamma) R_x(alpha) R_y(beta)), angles in degrees
    (scipy's extrinsic 'yxz' with the angles (beta, alpha, gamma), equivalently intrinsic 'ZXY'
    with (gamma, alpha, beta)), and qd = 1/2 t qr with t = d in mm: this reproduces Table 2.
    """
    _check_conventions(conventions)
    d = _check.array(d, "d", (3,))
    angles = _check.array(angles, "angles", (3,))[..., list(conventions.euler_order)]
    R = euler.to_matrix(angles, conventions.euler_seq, degrees=conventions.angle_unit == "deg")
    if conventions.passive:
        R = np.swapaxes(R, -1, -2)
    if conventions.dual_part == "tq":
        return dualquat.from_rt(R, d)
    qr = quaternion.from_matrix(R)
    qd = 0.5 * quaternion.multiply(qr, np.concatenate([np.zeros(d.shape[:-1] + (1,)), d], -1))
    return np.concatenate(np.broadcast_arrays(qr, qd), axis=-1)


def yu2023_poses(d, angles, conventions=YU2023_CONVENTIONS, length_scale=1e-3):
    """(..., 4, 4) poses of displacements given as in Table 1; translations times ``length_scale``
    (mm to m by default), rotations as in :func:`yu2023_dual_quaternions`.

    Dual quaternions are ``(..., 8)``: the real part first, each part scalar first ``(w, x,
    y, z)``.
    """
    dq = yu2023_dual_quaternions(np.asarray(d, dtype=np.float64) * length_scale, angles, conventions)
    return dualquat.to_matrix(dq)


def yu2023_parameters(dq, conventions=YU2023_CONVENTIONS):
    """The Table-1 parameters (d, angles) of unit dual quaternions (..., 8): the inverse of
    :func:`yu2023_dual_quaternions` (d in the unit of the dual part, angles as ``conventions``
    read them, in (alpha, beta, gamma) order). Angles come from
    :func:`lielib.euler.from_matrix`, so they are in (-180, 180] degrees (or radians) and a
    gimbal-locked rotation gets the third angle 0.
    """
    _check_conventions(conventions)
    dq = _unit_dual(dq, "dq")
    R, t = dualquat.to_rt(dq)
    if conventions.dual_part == "qt":
        # qd = 1/2 qr t: the translation is expressed before the rotation, d = R^T t.
        t = np.einsum("...ji,...j->...i", R, t)
    if conventions.passive:
        R = np.swapaxes(R, -1, -2)
    a = euler.from_matrix(R, conventions.euler_seq, degrees=conventions.angle_unit == "deg")
    angles = np.empty_like(a)
    angles[..., list(conventions.euler_order)] = a
    return t, angles


# -- the printed tables --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PrintedTable:
    """One printed table of Yu et al. (2023): ``printed`` numbers as on the page (rows x columns),
    ``scale`` (value = printed * scale), ``decimals`` printed, labels, and where it is."""

    name: str
    printed: np.ndarray
    scale: np.ndarray
    decimals: np.ndarray
    rows: tuple
    columns: tuple
    source: str

    @property
    def value(self):
        return self.printed * self.scale


_TABLE_PARTS = {
    "table2": ("2", None), "table3": ("3", None), "table4": ("4", None),
    "table5_sigma_r": ("5", "Sigma_R"), "table5_sigma_r0": ("5", "Sigma_R0"),
    "table5_lambda_r": ("5", "lambda"), "table5_lambda_r0": ("5", "lambda0"),
}


def load_yu2023_tables():
    """The printed Tables 2-5 of Yu et al. (2023) as a dict of :class:`PrintedTable`.

    Keys: "table2" (rows 1-7 and V, 8 columns Q1..Q4, Q1_0..Q4_0, scalar LAST), "table3" (W),
    "table4" (R, 6 columns), "table5_sigma_r", "table5_sigma_r0" (3 x 3), "table5_lambda_r",
    "table5_lambda_r0" (1 x 3). Transcribed from the seed by script (``lielib/data/yu2023_tables.csv``).
    """
    rows = _data_rows("yu2023_tables.csv")
    out = {}
    for key, (table, part) in _TABLE_PARTS.items():
        sel = [r for r in rows if r["table"] == table and (part is None or r["row"] == part)]
        if part is None:
            row_labels = tuple(dict.fromkeys(r["row"] for r in sel))
            col_labels = tuple(dict.fromkeys(r["column"] for r in sel if r["row"] == row_labels[0]))
            # columns in file order (the row V of Table 2 names them V1 ... V4_0)
            grid = [[r for r in sel if r["row"] == i] for i in row_labels]
        elif part.startswith("Sigma"):
            row_labels, col_labels = ("1", "2", "3"), ("1", "2", "3")
            cell = {r["column"]: r for r in sel}
            grid = [[cell[i + j] for j in col_labels] for i in row_labels]
        else:
            row_labels, col_labels = (part,), tuple(r["column"] for r in sel)
            grid = [sel]
        printed = np.array([[float(c["printed"]) for c in g] for g in grid])
        scale = np.array([[float(c["scale"]) for c in g] for g in grid])
        decimals = np.array([[len(c["printed"].partition(".")[2]) for c in g] for g in grid])
        source = (f"Yu et al. (2023), Table {table}" + (f", {part}" if part else "")
                  + "; seeds/000_84c861579eec850e.txt")
        out[key] = PrintedTable(key, printed, scale, decimals, row_labels, col_labels, source)
    return out


# -- reproduction of Tables 2-5 ------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TableComparison:
    """Printed against computed, both in the printed units (value / scale).

    ``deviation`` = computed - printed; ``half_unit`` = half a unit in the last printed digit,
    the largest deviation rounding alone explains; ``ratio`` = max |deviation| / half_unit
    (<= 1: every entry reproduced to its rounding).
    """

    name: str
    printed: np.ndarray
    computed: np.ndarray
    half_unit: np.ndarray
    rows: tuple
    columns: tuple

    @property
    def deviation(self):
        return self.computed - self.printed

    @property
    def max_deviation(self):
        return float(np.max(np.abs(self.deviation)))

    @property
    def ratio(self):
        return float(np.max(np.abs(self.deviation) / self.half_unit))

    def within_rounding(self, slack=1e-9):
        return np.abs(self.deviation) <= self.half_unit * (1.0 + slack) + 1e-12


def _scalar_last(dq):
    """(..., 8) book layout -> the paper's (Q1, Q2, Q3, Q4, Q1_0, ..., Q4_0), scalar last."""
    return np.concatenate([quaternion.to_scalar_last(dq[..., :4]),
                           quaternion.to_scalar_last(dq[..., 4:])], axis=-1)


def _scalar_first(q):
    return np.concatenate([quaternion.from_scalar_last(q[..., :4]),
                           quaternion.from_scalar_last(q[..., 4:])], axis=-1)


def _mean(dq, how):
    # No unit check here: the variants are hypotheses about the authors' arithmetic, and the
    # printed Q_i they are applied to (source="printed") are unit only to 4 decimals.
    s = np.sum(_hemisphere(dq), axis=-2)
    if how == "real_norm":
        return s / np.linalg.norm(s[..., :4], axis=-1, keepdims=True)
    v = dualquat.normalize(s)
    if how == "eq8_dual_over_n":
        v = np.concatenate([v[..., :4], v[..., 4:] / dq.shape[-2]], axis=-1)
    return v


def _relative(dq, v, how):
    vc = dualquat.conjugate_quaternion(v)[..., None, :]
    qc = dualquat.conjugate_quaternion(dq)
    v = v[..., None, :]
    return {"V*Q": lambda: dualquat.multiply(vc, dq), "QV*": lambda: dualquat.multiply(dq, vc),
            "Q*V": lambda: dualquat.multiply(qc, v), "VQ*": lambda: dualquat.multiply(v, qc)}[how]()


def _covariances(r, r0, how):
    if how == "eq15":
        return kinematic_covariances(r, r0)
    n = r.shape[-2]
    return tuple(rtcl_covariance(x) * n / (n - 1) for x in (r, r0))


_ORDER = ("table2", "table3", "table4", "table5_sigma_r", "table5_sigma_r0",
          "table5_lambda_r", "table5_lambda_r0")


def reproduce_tables(conventions=YU2023_CONVENTIONS, source="table1", tables=None, upto=None):
    """Compute Tables 2-5 of Yu et al. (2023) from its Table 1 and compare with the printed ones.

    ``source="table1"``: every table from Table 1 alone, in full precision (a chain);
    ``source="printed"``: each table from the *printed* previous one (Table 3 from the printed
    Q_i and V, Table 4 from the printed W_i, Table 5 from the printed R_i), which isolates each
    step. ``tables``: the printed tables (default :func:`load_yu2023_tables`); ``upto``: stop after
    this key of the result. Returns a dict name -> :class:`TableComparison`, in the printed units
    and the paper's scalar-last order.
    """
    _check_conventions(conventions)
    if source not in ("table1", "printed"):
        raise ValueError(f"source must be 'table1' or 'printed', got {source!r}")
    if upto is not None and upto not in _ORDER:
        raise ValueError(f"upto must be one of {_ORDER}, got {upto!r}")
    c = conventions
    tables = load_yu2023_tables() if tables is None else tables
    out = {}

    def compare(name, value):
        t = tables[name]
        out[name] = TableComparison(name, t.printed, np.reshape(value, t.printed.shape) / t.scale,
                                    0.5 * 10.0 ** (-t.decimals.astype(float)), t.rows, t.columns)
        return upto == name

    d, angles = load_yu2023_table1()
    dq = yu2023_dual_quaternions(d, angles, c)
    v = _mean(dq, c.mean)
    if compare("table2", _scalar_last(np.concatenate([dq, v[None]], axis=0))):
        return out
    if source == "printed":
        q = _scalar_first(tables["table2"].value)
        dq, v = q[:-1], q[-1]
    w = _relative(dq, v, c.relative)
    if compare("table3", _scalar_last(w)):
        return out
    if source == "printed":
        w = _scalar_first(tables["table3"].value)
    r, r0 = dualquat.dual_rodrigues(w)
    if compare("table4", np.concatenate([r, r0], axis=-1)):
        return out
    if source == "printed":
        rr = tables["table4"].value
        r, r0 = rr[:, :3], rr[:, 3:]
    cov_r, cov_r0 = _covariances(r, r0, c.covariance)
    if c.sigma0_unit == "m^2":
        cov_r0 = cov_r0 * 1e-6  # Table 1 is in mm; the printed Sigma_R^0 x 1e-6 is then m^2
    if compare("table5_sigma_r", cov_r) or compare("table5_sigma_r0", cov_r0):
        return out
    if source == "printed":
        cov_r, cov_r0 = tables["table5_sigma_r"].value, tables["table5_sigma_r0"].value
    if compare("table5_lambda_r", np.linalg.eigvalsh(cov_r)):
        return out
    compare("table5_lambda_r0", np.linalg.eigvalsh(cov_r0))
    return out


#: The fields :func:`search_conventions` varies by default for each table: every field the table
#: depends on, except that Table 5 keeps the reading of Table 1 that Table 2 fixes (the grid
#: would otherwise hold 55 296 combinations).
_SEARCH_FIELDS = {
    "table2": ("euler_seq", "euler_order", "angle_unit", "passive", "dual_part", "mean"),
    "table3": ("euler_seq", "euler_order", "angle_unit", "passive", "dual_part", "mean", "relative"),
    "table4": ("euler_seq", "euler_order", "angle_unit", "passive", "dual_part", "mean", "relative"),
    "table5_sigma_r": ("mean", "relative", "covariance"),
    "table5_sigma_r0": ("mean", "relative", "covariance", "sigma0_unit"),
    "table5_lambda_r": ("mean", "relative", "covariance"),
    "table5_lambda_r0": ("mean", "relative", "covariance", "sigma0_unit"),
}


def search_conventions(table, grid=None, base=YU2023_CONVENTIONS, source="table1"):
    """Reproduce ``table`` under every combination of conventions and rank them by ``ratio``.

    ``grid``: dict field -> options to try (default: every option, from
    :data:`CONVENTION_OPTIONS`, of the fields in ``_SEARCH_FIELDS[table]``); the other fields
    are taken from ``base``.
    Returns a list of (ratio, max_deviation, Conventions), best first; ratio <= 1 means every
    printed entry is reproduced to its rounding.
    """
    if table not in _SEARCH_FIELDS:
        raise ValueError(f"table must be one of {tuple(_SEARCH_FIELDS)}, got {table!r}")
    if grid is None:
        grid = {f: CONVENTION_OPTIONS[f] for f in _SEARCH_FIELDS[table]}
    unknown = set(grid) - set(CONVENTION_OPTIONS)
    if unknown:
        raise ValueError(f"unknown convention field(s) {sorted(unknown)}")
    tables = load_yu2023_tables()
    results = []
    for values in itertools.product(*grid.values()):
        conv = dataclasses.replace(base, **dict(zip(grid, values)))
        cmp = reproduce_tables(conv, source, tables, upto=table)[table]
        results.append((cmp.ratio, cmp.max_deviation, conv))
    results.sort(key=lambda item: item[0])
    return results
