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


# ---------------------------------------------------------------------------------------------
# The passport: each library's conventions, probed from the library itself where it installs


_PROBE_ANGLE = 0.4  # a rotation about z by 0.4 rad: cos(0.2) = 0.980..., sin(0.2) = 0.198...


def probe_quaternion_order(quat_of_rz):
    """Where the scalar ``cos(a/2)`` of a rotation by ``a`` about z lands in a library's
    quaternion (``quat_of_rz(a)`` returns its 4 numbers): "scalar first" or "scalar last"."""
    q = np.asarray(quat_of_rz(_PROBE_ANGLE), dtype=float)
    scalar = np.cos(_PROBE_ANGLE / 2)
    if abs(abs(q[0]) - scalar) < 1e-12:
        return "scalar first (w, x, y, z)"
    if abs(abs(q[3]) - scalar) < 1e-12:
        return "scalar last (x, y, z, w)"
    raise ValueError(f"the probe quaternion {q} is neither scalar first nor scalar last")


def probe_tangent_order(exp_of_tangent):
    """Which half of a library's SE(3) tangent is the rotation: compares its exponential of a
    6-vector with lielib's ``se3.exp`` of the vector and of its halves swapped."""
    from . import se3

    xi = np.array([0.3, -0.2, 0.5, 0.1, 0.7, -0.4])
    T = np.asarray(exp_of_tangent(xi), dtype=float)
    if np.allclose(T, se3.exp(xi), atol=1e-12):
        return "(rho, phi): translation first"
    if np.allclose(T, se3.exp(np.r_[xi[3:], xi[:3]]), atol=1e-12):
        return "(phi, rho): rotation first"
    raise ValueError("the probe exponential matches neither tangent order")


def probe_perturbation_side(perturb, exp_of_tangent):
    """Whether a library's ``perturb(T, xi)`` is ``T Exp(xi)`` (right) or ``Exp(xi) T`` (left),
    with the library's own exponential ``exp_of_tangent``."""
    from . import se3

    T = se3.exp(np.array([0.5, 1.0, -0.3, 0.6, -0.2, 0.9]))
    xi = np.array([0.1, -0.3, 0.2, 0.05, 0.1, -0.2])
    got, E = np.asarray(perturb(T, xi), dtype=float), np.asarray(exp_of_tangent(xi), dtype=float)
    if np.allclose(got, T @ E, atol=1e-12):
        return "right (local): T Exp(xi)"
    if np.allclose(got, E @ T, atol=1e-12):
        return "left (global): Exp(xi) T"
    raise ValueError("the probe perturbation is neither right nor left")


def passport():
    """One row per library: quaternion order, tangent order, perturbation side of covariances
    and Jacobians, active or passive, Euler sequence naming, and whether the row was probed
    here or is taken from the library's documentation.

    Tested rows are computed by the probes above from the installed libraries, so a library
    that changes a convention changes the table (and fails tests/test_interop.py)."""
    import gtsam
    from pytransform3d import rotations as pr
    from pytransform3d import transformations as pt
    from pytransform3d import uncertainty as pu
    from scipy.spatial.transform import RigidTransform, Rotation

    from . import quaternion, se3

    def rz_scipy(a):
        return Rotation.from_rotvec([0.0, 0.0, a]).as_quat()

    def rz_gtsam_storage(a):
        return gtsam.Rot3.Rz(a).toQuaternion().coeffs()

    def rz_pt3d(a):
        return pr.quaternion_from_matrix(Rotation.from_rotvec([0, 0, a]).as_matrix())

    def rz_lielib(a):
        return quaternion.from_axis_angle(np.array([0.0, 0.0, 1.0]), a)

    def pt3d_side():
        # All of the uncertainty on the first pose A2B, none on B2C: a global (left) noise is
        # moved by Ad of B2C, a local (right) one would come through unchanged.
        T1, T2 = se3.exp(np.array([[0.5, 1.0, -0.3, 0.6, -0.2, 0.9],
                                   [-0.4, 0.2, 0.8, -0.7, 0.3, 0.1]]))
        S = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        _, got = pu.concat_globally_uncertain_transforms(T1, S, T2, np.zeros((6, 6)))
        ad = SWAP_HALVES @ se3.adjoint(T2) @ SWAP_HALVES.T  # Ad in (omega, v) order
        if np.allclose(got, ad @ S @ ad.T, rtol=1e-12):
            return "left (global): Exp(xi) T"
        if np.allclose(got, S, rtol=1e-12):
            return "right (local): T Exp(xi)"
        raise ValueError("pytransform3d's concatenation is neither left nor right")

    rows = [
        dict(library="lielib", quaternion=probe_quaternion_order(rz_lielib),
             tangent=probe_tangent_order(se3.exp),
             side=probe_perturbation_side(lambda T, x: se3.compose(T, se3.exp(x)), se3.exp)
             + "; the _left variants are left", action="active", euler="scipy's: 'xyz' extrinsic, "
             "'XYZ' intrinsic", status="tested"),
        dict(library="scipy", quaternion=probe_quaternion_order(rz_scipy)
             + " by default; scalar_first=True gives (w, x, y, z)",
             tangent=probe_tangent_order(
                 lambda x: RigidTransform.from_exp_coords(x).as_matrix()),
             side="no covariances or Jacobians", action="active (Rotation.apply)",
             euler="'xyz' extrinsic, 'XYZ' intrinsic", status="tested"),
        dict(library="GTSAM", quaternion="Rot3.Quaternion(w, x, y, z); toQuaternion()"
             ".coeffs() " + probe_quaternion_order(rz_gtsam_storage) + " (Eigen storage)",
             tangent=probe_tangent_order(lambda x: gtsam.Pose3.Expmap(x).matrix()),
             side=probe_perturbation_side(
                 lambda T, x: gtsam.Pose3(T).retract(x).matrix(),
                 lambda x: gtsam.Pose3.Expmap(x).matrix()) + "; Marginals in the same",
             action="active", euler="Rot3.RzRyRx(x, y, z) = Rz Ry Rx, Rot3.Ypr(y, p, r)",
             status="tested"),
        dict(library="pytransform3d", quaternion=probe_quaternion_order(rz_pt3d),
             tangent=probe_tangent_order(pt.transform_from_exponential_coordinates),
             side=pt3d_side() + " in concat_globally_uncertain_transforms",
             action="active", euler="matrix_from_euler(e, i, j, k, extrinsic)",
             status="tested"),
    ]
    rows += DOCUMENTED
    return rows


#: Libraries that do not install here: what their documentation states (not tested).
DOCUMENTED = [
    dict(library="Sophus", quaternion="Eigen storage (x, y, z, w); constructor (w, x, y, z)",
         tangent="(upsilon, omega): translation first (SE3::exp)",
         side="no covariances; Dx_this_mul_exp_x_at_0: right", action="active",
         euler="none", status="documented, not tested (strasdat/Sophus, se3.hpp)"),
    dict(library="manif", quaternion="Eigen storage (x, y, z, w)",
         tangent="(lin, ang): translation first (SE3Tangent)",
         side="right by default (rplus, rjac); lplus/ljac for left", action="active",
         euler="none", status="documented, not tested (artivis/manif, Sola et al. 2018)"),
    dict(library="Eigen", quaternion="Quaternion(w, x, y, z) constructor; coeffs() "
         "(x, y, z, w)", tangent="none", side="none", action="active",
         euler="eulerAngles(a0, a1, a2): intrinsic", status="documented, not tested"),
    dict(library="ROS messages", quaternion="geometry_msgs/Quaternion (x, y, z, w)",
         tangent="PoseWithCovariance: (x, y, z, rot X, rot Y, rot Z): translation first",
         side="not stated by the message (fixed-axis rotation parameters)",
         action="active (tf2)", euler="tf2 setRPY: fixed axes x, y, z",
         status="documented, not tested (geometry_msgs)"),
]
