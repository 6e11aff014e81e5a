"""Converters between lielib's conventions and those of the libraries its readers use.

lielib orders an SE(3) tangent vector ``xi = (rho, phi)`` (translation first), perturbs on the
right by default (``T Exp(xi)``), and writes quaternions scalar first ``(w, x, y, z)``. The
libraries below differ in one or more of these, and a mismatch fails silently: a reordered
unit quaternion is still a unit quaternion, a reordered covariance is still positive definite.
Every converter here is tested against the other library's own operations (tests/test_interop.py).

* scipy: ``Rotation`` (matrices and quaternions; ``as_quat()`` scalar last by default) and
  ``RigidTransform`` (its exponential coordinates are ordered ``(phi, rho)``).
* GTSAM: ``Rot3`` and ``Pose3``; tangent vectors ``(omega, v)``, rotation first; a pose's local
  coordinates are ``Logmap(T^-1 T')``, a right perturbation, and ``Marginals`` returns
  covariances in those coordinates.
* pytransform3d: its uncertainty functions perturb on the left (global),
  ``T = Exp(xi) T_mean``, with ``xi = (omega, v)``.

The adjoint that moves a covariance between the two sides is lielib's, in ``(rho, phi)`` order:
``S_left = Ad_T S_right Ad_T^T`` (:func:`lielib.uncertainty.to_left`), exact because
``T Exp(xi) = Exp(Ad_T xi) T``.
"""

import numpy as np

from . import _check, quaternion, uncertainty

__all__ = [
    "to_scipy", "from_scipy", "to_gtsam", "from_gtsam",
    "tangent_to_gtsam", "tangent_from_gtsam",
    "covariance_to_gtsam", "covariance_from_gtsam",
    "covariance_to_pytransform3d", "covariance_from_pytransform3d",
    "quaternion_to_xyzw", "quaternion_from_xyzw", "SIDES",
]

#: Perturbation sides a lielib covariance can be given on.
SIDES = ("right", "left")

#: ``P @ (rho, phi) = (phi, rho)``; P is its own inverse, so it maps both ways.
SWAP_HALVES = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])


def _element(X, name="X"):
    """A rotation (..., 3, 3) or a pose (..., 4, 4), validated; anything else is a ValueError."""
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] == (3, 3):
        return _check.rotation(X, name)
    if X.shape[-2:] == (4, 4):
        return _check.pose(X, name)
    raise ValueError(f"{name} must be a rotation (..., 3, 3) or a pose (..., 4, 4), "
                     f"got shape {X.shape}")


def _side(side):
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return side


def _pose_covariance(S, T, name):
    """The 6x6 covariance ``S`` (symmetric PSD) and, when given, its mean pose ``T``."""
    S = _check.covariance(S, name, 6)
    return S, (None if T is None else _check.pose(T, "T"))


def _swap(S):
    """``P S P^T``: a covariance in (rho, phi) order to (omega, v) order, or back."""
    return SWAP_HALVES @ S @ SWAP_HALVES.T


# ---------------------------------------------------------------------------------------------
# scipy


def to_scipy(X):
    """A rotation (..., 3, 3) to ``scipy.spatial.transform.Rotation``, a pose (..., 4, 4) to
    ``RigidTransform``; a batch becomes one batched object (leading dimensions flattened)."""
    from scipy.spatial.transform import RigidTransform, Rotation

    X = _element(X)
    flat = X.reshape((-1,) + X.shape[-2:]) if X.ndim > 3 else X
    if X.shape[-1] == 3:
        return Rotation.from_matrix(flat)
    return RigidTransform.from_matrix(flat)


def from_scipy(obj):
    """``Rotation`` -> (..., 3, 3) rotation matrices, ``RigidTransform`` -> (..., 4, 4) poses."""
    from scipy.spatial.transform import RigidTransform, Rotation

    if isinstance(obj, (Rotation, RigidTransform)):
        return obj.as_matrix()
    raise ValueError(f"expected a scipy Rotation or RigidTransform, got {type(obj).__name__}")


# ---------------------------------------------------------------------------------------------
# GTSAM


def to_gtsam(X):
    """A rotation (3, 3) to ``gtsam.Rot3``, a pose (4, 4) to ``gtsam.Pose3``; a batch
    (n, 3, 3) or (n, 4, 4) to a list of them."""
    import gtsam

    X = _element(X)
    make = gtsam.Rot3 if X.shape[-1] == 3 else gtsam.Pose3
    if X.ndim == 2:
        return make(X)
    return [make(x) for x in X.reshape((-1,) + X.shape[-2:])]


def from_gtsam(obj):
    """``gtsam.Rot3`` / ``gtsam.Pose3`` (or a list of one kind) to matrices (..., 3, 3) / (..., 4, 4)."""
    import gtsam

    items = obj if isinstance(obj, (list, tuple)) else [obj]
    if not items or not all(isinstance(o, (gtsam.Rot3, gtsam.Pose3)) for o in items):
        raise ValueError("expected a gtsam.Rot3, a gtsam.Pose3 or a non-empty list of them, "
                         f"got {type(obj).__name__}")
    if len({type(o) for o in items}) > 1:
        raise ValueError("a list mixes gtsam.Rot3 and gtsam.Pose3")
    matrices = np.stack([np.asarray(o.matrix(), dtype=float) for o in items])
    return matrices if isinstance(obj, (list, tuple)) else matrices[0]


def tangent_to_gtsam(xi):
    """lielib's SE(3) tangent ``(rho, phi)`` to GTSAM's ``(omega, v)`` (..., 6): the halves swap.

    The vectors themselves agree: ``gtsam.Pose3.Expmap(tangent_to_gtsam(xi))`` is
    ``lielib.se3.exp(xi)``, both the exponential of the same twist."""
    xi = _check.array(xi, "xi", (6,))
    return np.concatenate([xi[..., 3:], xi[..., :3]], axis=-1)


def tangent_from_gtsam(xi):
    """GTSAM's ``(omega, v)`` to lielib's ``(rho, phi)`` (..., 6): the inverse of
    :func:`tangent_to_gtsam`."""
    xi = _check.array(xi, "xi", (6,))
    return np.concatenate([xi[..., 3:], xi[..., :3]], axis=-1)


def covariance_to_gtsam(S, T=None, side="right"):
    """A 6x6 covariance of lielib's perturbation on ``side`` of the pose ``T`` to GTSAM's.

    GTSAM perturbs on the right in ``(omega, v)`` order (what ``gtsam.Marginals`` returns for a
    Pose3), so a right covariance only swaps its blocks, ``P S P^T``; a left one first moves to
    the right, ``S_right = Ad_T^-1 S Ad_T^-T``, which needs ``T``."""
    S, T = _pose_covariance(S, T, "S")
    if _side(side) == "left":
        if T is None:
            raise ValueError("a left covariance needs its mean pose T to be moved to GTSAM's "
                             "right perturbation")
        S = uncertainty.to_right(T, S)
    return _swap(S)


def covariance_from_gtsam(S, T=None, side="right"):
    """GTSAM's Pose3 covariance (right perturbation, ``(omega, v)``) to lielib's on ``side``
    of ``T`` (``(rho, phi)`` order): the inverse of :func:`covariance_to_gtsam`."""
    S, T = _pose_covariance(S, T, "S")
    S = _swap(S)
    if _side(side) == "left":
        if T is None:
            raise ValueError("a left covariance needs its mean pose T")
        S = uncertainty.to_left(T, S)
    return S


# ---------------------------------------------------------------------------------------------
# pytransform3d


def covariance_to_pytransform3d(S, T, side="right"):
    """lielib's covariance on ``side`` of ``T`` to pytransform3d's: the left (global)
    perturbation ``T' = Exp(xi) T`` with ``xi = (omega, v)``, as
    ``pytransform3d.uncertainty.concat_globally_uncertain_transforms`` takes it.

    A right covariance moves left with ``Ad_T S Ad_T^T``; then the blocks swap."""
    S, T = _pose_covariance(S, T, "S")
    if T is None:
        raise ValueError("the mean pose T is needed")
    if _side(side) == "right":
        S = uncertainty.to_left(T, S)
    return _swap(S)


def covariance_from_pytransform3d(S, T, side="right"):
    """pytransform3d's left (global), ``(omega, v)`` covariance of ``T`` to lielib's on
    ``side`` (``(rho, phi)`` order): the inverse of :func:`covariance_to_pytransform3d`."""
    S, T = _pose_covariance(S, T, "S")
    if T is None:
        raise ValueError("the mean pose T is needed")
    S = _swap(S)
    if _side(side) == "right":
        S = uncertainty.to_right(T, S)
    return S


# ---------------------------------------------------------------------------------------------
# Quaternion storage order


def quaternion_to_xyzw(q):
    """lielib's scalar-first ``(w, x, y, z)`` to the scalar-last ``(x, y, z, w)`` of scipy's
    default ``as_quat()``, ROS ``geometry_msgs/Quaternion``, Eigen's coefficient storage and
    Sophus's ``unit_quaternion().coeffs()``. (..., 4) -> (..., 4)."""
    return quaternion.to_scalar_last(q)


def quaternion_from_xyzw(q):
    """Scalar-last ``(x, y, z, w)`` to lielib's scalar-first ``(w, x, y, z)``. (..., 4) -> (..., 4)."""
    return quaternion.from_scalar_last(q)
