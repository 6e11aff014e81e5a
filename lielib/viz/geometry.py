"""The geometry behind the pictures: confidence ellipsoids, projections, frame segments.

Pure numpy (and scipy's chi-square quantile), no drawing, so that every number a figure or a
scene shows is tested on its own.

Conventions:

* a confidence ellipsoid of a Gaussian ``N(mean, cov)`` in ``n`` dimensions at level ``p`` is
  ``{x : (x - mean)^T cov^-1 (x - mean) <= r^2}`` with ``r^2 = chi2.ppf(p, n)``, the quantile of
  the squared Mahalanobis distance (for ``n = 3`` and ``p = 0.95``, ``r^2 = 7.815``, the
  ``alpha^2`` of Yu et al. 2023, eq. 16);
* its semi-axes are ``r sqrt(lambda_i)`` along the unit eigenvectors ``v_i`` of ``cov``
  (largest first); for ``n = 3`` the eigenvectors form a rotation (determinant +1);
* an orthographic view onto a coordinate plane keeps two coordinates: the shadow of the
  ellipsoid is the ellipse of the 2 x 2 sub-covariance with the same ``r`` (the 3-dof radius),
  which is larger than the 95 % ellipse of the 2-d marginal (the 2-dof radius).
"""

import numpy as np
from scipy.stats import chi2

from .. import _check, se3
from .style import LEVEL

__all__ = [
    "confidence_radius", "ellipsoid_axes", "ellipsoid_points", "ellipse_points",
    "plane_indices", "project", "mahalanobis2", "inside",
    "frame_segments", "chain_segments", "arc_points",
]

_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2), "yx": (1, 0), "zx": (2, 0), "zy": (2, 1)}


def _level(level):
    level = float(level)
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be a probability strictly between 0 and 1, got {level}")
    return level


def confidence_radius(level=LEVEL, dim=3):
    """Mahalanobis radius ``r = sqrt(chi2.ppf(level, dim))`` of the ``level`` confidence region.

    A ``dim``-dimensional Gaussian falls inside the ellipsoid of radius ``r`` with probability
    ``level``: 2.448 for (0.95, 2), 2.796 for (0.95, 3), 3.548 for (0.95, 6).
    """
    level = _level(level)
    if int(dim) != dim or dim < 1:
        raise ValueError(f"dim must be a positive integer, got {dim!r}")
    return float(np.sqrt(chi2.ppf(level, int(dim))))


def _cov_and_mean(mean, cov, n=None):
    cov = np.asarray(cov, dtype=np.float64)
    if n is None:
        if cov.ndim < 2 or cov.shape[-1] != cov.shape[-2]:
            raise ValueError(f"cov must have shape (..., n, n), got shape {cov.shape}")
        n = cov.shape[-1]
    cov = _check.covariance(cov, "cov", n)
    mean = None if mean is None else _check.array(mean, "mean", (n,))
    return mean, cov, n


def ellipsoid_axes(cov, level=LEVEL, dim=None):
    """Semi-axes of the confidence ellipsoid of ``cov``: ``(radii, axes)``.

    ``radii[..., i] = r sqrt(lambda_i)`` in decreasing order and ``axes[..., :, i]`` the unit
    eigenvector along it; ``r = confidence_radius(level, dim)`` with ``dim`` the size of ``cov``
    unless given (pass ``dim=3`` to draw a 2 x 2 block of a 3-d ellipsoid). For a 3 x 3 ``cov``
    ``axes`` is a rotation matrix. (..., n, n) -> (..., n), (..., n, n).
    """
    _, cov, n = _cov_and_mean(None, cov)
    r = confidence_radius(level, n if dim is None else dim)
    lam, vec = np.linalg.eigh(cov)
    lam, vec = lam[..., ::-1], vec[..., ::-1]
    # eigh of a PSD matrix may return -1e-17 for a zero eigenvalue.
    radii = r * np.sqrt(np.clip(lam, 0.0, None))
    if n == 3:
        # A reflection would mirror a frame drawn on the axes; flip the last axis instead.
        flip = np.linalg.det(vec) < 0
        vec = vec.copy()
        vec[..., :, 2] = np.where(flip[..., None], -vec[..., :, 2], vec[..., :, 2])
    return radii, vec


def ellipsoid_points(mean, cov, level=LEVEL, n_lat=25, n_lon=49):
    """Grid of points on the confidence ellipsoid of ``N(mean, cov)`` in 3-d, for a surface plot.

    ``mean + axes diag(radii) u`` over a latitude-longitude grid ``u`` of the unit sphere (poles
    included, the seam repeated so that the surface closes). -> (n_lat, n_lon, 3).
    """
    mean, cov, _ = _cov_and_mean(mean, cov, 3)
    if mean.ndim != 1 or cov.ndim != 2:
        raise ValueError(f"one ellipsoid at a time: mean (3,) and cov (3, 3), got {mean.shape}, "
                         f"{cov.shape}")
    radii, axes = ellipsoid_axes(cov, level)
    lat = np.linspace(0.0, np.pi, n_lat)[:, None]
    lon = np.linspace(0.0, 2.0 * np.pi, n_lon)[None, :]
    u = np.stack(np.broadcast_arrays(np.sin(lat) * np.cos(lon), np.sin(lat) * np.sin(lon),
                                     np.cos(lat)), axis=-1)
    return mean + (u * radii) @ axes.T


def ellipse_points(mean, cov, level=LEVEL, dim=2, n=181):
    """Closed polygon of ``n`` points on the confidence ellipse of a 2-d ``N(mean, cov)``.

    The radius is ``confidence_radius(level, dim)``: ``dim=2`` for the ellipse of a 2-d
    Gaussian, ``dim=3`` for the shadow of a 3-d ellipsoid on a plane (see :func:`project`).
    -> (n, 2), first point repeated last.
    """
    mean, cov, _ = _cov_and_mean(mean, cov, 2)
    if mean.ndim != 1 or cov.ndim != 2:
        raise ValueError(f"one ellipse at a time: mean (2,) and cov (2, 2), got {mean.shape}, "
                         f"{cov.shape}")
    radii, axes = ellipsoid_axes(cov, level, dim)
    t = np.linspace(0.0, 2.0 * np.pi, n)
    u = np.stack([np.cos(t), np.sin(t)], axis=-1)
    return mean + (u * radii) @ axes.T


def plane_indices(plane):
    """The two coordinates an orthographic view keeps: ``'xz'`` -> (0, 2); a pair of ints passes."""
    if isinstance(plane, str):
        if plane.lower() not in _PLANES:
            raise ValueError(f"plane must be one of {sorted(_PLANES)} or a pair of indices, "
                             f"got {plane!r}")
        return _PLANES[plane.lower()]
    i, j = (int(k) for k in plane)
    if i == j or not {i, j} <= {0, 1, 2}:
        raise ValueError(f"plane indices must be two different axes among 0, 1, 2, got {plane!r}")
    return i, j


def project(mean, cov, plane):
    """Orthographic projection of ``N(mean, cov)`` onto a coordinate plane: ``(mean2, cov2)``.

    The projection ``P x`` keeps the coordinates ``plane_indices(plane)``; a Gaussian projects to
    ``N(P mean, P cov P^T)``, its marginal, and the shadow of the ellipsoid of radius ``r`` is the
    ellipse of ``cov2`` with the same ``r``. (..., 3), (..., 3, 3) -> (..., 2), (..., 2, 2).
    """
    mean, cov, _ = _cov_and_mean(mean, cov, 3)
    idx = list(plane_indices(plane))
    return mean[..., idx], cov[..., idx, :][..., :, idx]


def mahalanobis2(x, mean, cov):
    """Squared Mahalanobis distance ``(x - mean)^T cov^-1 (x - mean)``; ``cov`` must be definite.

    (..., n), (n,), (n, n) -> (...).
    """
    mean, cov, n = _cov_and_mean(mean, cov)
    x = _check.array(x, "x", (n,))
    lam, vec = np.linalg.eigh(cov)
    if lam.min() <= 1e-12 * max(lam.max(), np.finfo(float).tiny):
        raise ValueError(f"cov is singular (eigenvalues {lam}); a Mahalanobis distance needs a "
                         "positive definite covariance")
    z = ((x - mean) @ vec) / np.sqrt(lam)
    return np.sum(z * z, axis=-1)


def inside(x, mean, cov, level=LEVEL):
    """Whether each point ``x`` is inside the ``level`` confidence ellipsoid of ``N(mean, cov)``."""
    n = np.shape(cov)[-1]
    return mahalanobis2(x, mean, cov) <= confidence_radius(level, n) ** 2


def frame_segments(T, scale=1.0):
    """Axis segments of frames: ``[t, t + scale R[:, k]]`` for k = x, y, z.

    (..., 4, 4) -> (..., 3, 2, 3): axis, segment end (origin, tip), coordinates.
    """
    R, t = se3.to_rt(T)
    tips = t[..., None, :] + scale * np.swapaxes(R, -1, -2)
    origin = np.broadcast_to(t[..., None, :], tips.shape)
    return np.stack([origin, tips], axis=-2)


def chain_segments(T):
    """Links of a chain of frames, the segments between consecutive origins.

    (n, 4, 4) -> (n - 1, 2, 3).
    """
    _, t = se3.to_rt(T)
    if t.ndim != 2 or len(t) < 2:
        raise ValueError(f"a chain needs a sequence (n, 4, 4) of at least two frames, got shape "
                         f"{np.shape(T)}")
    return np.stack([t[:-1], t[1:]], axis=1)


def arc_points(axis, angle, center=(0.0, 0.0, 0.0), radius=1.0, n=61):
    """Points on the arc that turns by ``angle`` about ``axis`` (right-hand rule), for drawing
    a rotation. The arc starts on the direction most perpendicular to ``axis``. -> (n, 3).
    """
    axis = _check.array(axis, "axis", (3,))
    norm = np.linalg.norm(axis)
    if axis.ndim != 1 or norm < 1e-12:
        raise ValueError(f"axis must be one non-zero vector (3,), got {axis!r}")
    a = axis / norm
    helper = np.eye(3)[np.argmin(np.abs(a))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    s = np.linspace(0.0, float(angle), n)[:, None]
    center = _check.array(center, "center", (3,))
    return center + radius * (np.cos(s) * e1 + np.sin(s) * e2)
