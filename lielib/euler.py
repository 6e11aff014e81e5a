"""Euler angles for all twelve axis sequences, spelled as scipy spells them.

``seq`` is three axes: lower case ``'xyz'`` is extrinsic (rotations about the fixed axes, first
x, then y, then z), upper case ``'XYZ'`` is intrinsic (about the moving axes). So

    to_matrix((a, b, c), 'xyz') = R_z(c) R_y(b) R_x(a),
    to_matrix((a, b, c), 'XYZ') = R_x(a) R_y(b) R_z(c),

and an intrinsic sequence equals the reversed extrinsic one with the angles reversed. Taylor's
``R_xyz(a, b, c) = R(x, a) R(y, b) R(z, c)`` is ``'XYZ'`` here; Gallo's 3-2-1 (yaw, pitch, roll),
``R_3(y) R_2(p) R_1(r)`` (Gallo 2022, Eq. 271), is ``'ZYX'`` with angles ``(y, p, r)``.

Radians unless ``degrees=True``. Angles from ``from_matrix``: first and third in [-pi, pi), the
middle one in [-pi/2, pi/2] (Tait-Bryan, three different axes) or [0, pi] (proper Euler,
first axis == third axis).
"""

import warnings

import numpy as np

from lielib import _check, quaternion

__all__ = ["GimbalLockWarning", "elementary_matrix", "to_matrix", "from_matrix", "rate_jacobian"]


class GimbalLockWarning(UserWarning):
    """The middle Euler angle is at a singular value: the outer two are not unique."""


_AXIS = {"x": 0, "y": 1, "z": 2}


def _parse(seq):
    """Axis indices of ``seq`` and whether it is intrinsic; ValueError if it is not valid."""
    if not (isinstance(seq, str) and len(seq) == 3
            and (set(seq) <= set("xyz") or set(seq) <= set("XYZ"))):
        raise ValueError(f"seq must be 3 axes, all from 'xyz' (extrinsic) or all from 'XYZ' "
                         f"(intrinsic), got {seq!r}")
    if seq[0] == seq[1] or seq[1] == seq[2]:
        raise ValueError(f"seq must not repeat an axis in consecutive places, got {seq!r}")
    return tuple(_AXIS[c] for c in seq.lower()), seq.isupper()


def elementary_matrix(axis, angle):
    """Rotation by ``angle`` about coordinate axis 0, 1 or 2 (x, y, z), right handed:
    ``R_x = [[1, 0, 0], [0, c, -s], [0, s, c]]``, ``R_y = [[c, 0, s], [0, 1, 0], [-s, 0, c]]``,
    ``R_z = [[c, -s, 0], [s, c, 0], [0, 0, 1]]`` (Taylor, "Canonical 3D Rotation Matrices";
    Gallo 2022, Eq. 270)."""
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2 (x, y, z), got {axis!r}")
    angle = _check.array(angle, "angle", ())
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    j, k = (axis + 1) % 3, (axis + 2) % 3  # the cyclic successors keep every case right handed
    R[..., axis, axis], R[..., j, j], R[..., k, k] = 1.0, c, c
    R[..., k, j], R[..., j, k] = s, -s
    return R


def to_matrix(angles, seq, degrees=False):
    """Rotation matrix of Euler ``angles`` (..., 3) about the axes of ``seq``: extrinsic
    ``'abc'``: ``R = R_c(t3) R_b(t2) R_a(t1)``; intrinsic ``'ABC'``:
    ``R = R_A(t1) R_B(t2) R_C(t3)`` (Gallo 2022, Sec. 5.6)."""
    axes, intrinsic = _parse(seq)
    t = _check.array(angles, "angles", (3,))
    if degrees:
        t = np.deg2rad(t)
    R1, R2, R3 = (elementary_matrix(ax, t[..., n]) for n, ax in enumerate(axes))
    return R1 @ R2 @ R3 if intrinsic else R3 @ R2 @ R1


def from_matrix(R, seq, degrees=False, *, return_gimbal=False, gimbal_tol=1e-12):
    """Euler angles (..., 3) of the rotation matrices ``R`` for the axis sequence ``seq``.

    Through the unit quaternion ``(w, x, y, z)`` (Shepperd's method), then the direct method of
    Bernardes and Viollet (2022, PLoS ONE 17(11) e0276302), the one scipy's ``as_euler`` uses:
    the middle angle is ``2 atan2(|(c, d)|, |(a, b)|)``, the outer ones
    ``atan2(b, a) -+ atan2(d, c)``, with ``a, b, c, d`` a signed permutation of the quaternion.
    Every step is an atan2 of well conditioned arguments, so ``to_matrix(from_matrix(R))``
    reproduces ``R`` to rounding.

    Gimbal lock: when the middle angle is within ``gimbal_tol`` (radians) of 0 or pi (proper
    Euler) or of -+pi/2 (Tait-Bryan), only the sum or difference of the outer angles is defined.
    The third angle is then set to 0, as scipy does, and a ``GimbalLockWarning`` is issued; with
    ``return_gimbal=True`` no warning is issued and a bool array marking those elements is
    returned as well, ``(angles, gimbal)``. scipy's tolerance is 1e-7; zeroing the third angle
    moves the rotation by up to about ``2 * gimbal_tol``, so the default keeps it at ~1e-12.
    """
    axes, intrinsic = _parse(seq)
    q = quaternion.from_matrix(R)
    # The computation is for extrinsic order; 'ABC' with angles (t1, t2, t3) is 'cba' with
    # angles (t3, t2, t1).
    i, j, k = axes[::-1] if intrinsic else axes
    proper = i == k
    if proper:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2  # +1 when (i, j, k) is cyclic, -1 otherwise
    w, qi, qj, qk = q[..., 0], q[..., 1 + i], q[..., 1 + j], sign * q[..., 1 + k]
    if proper:
        a, b, c, d = w, qi, qj, qk
    else:
        # Rotating by pi/2 about axis j turns a Tait-Bryan sequence into a proper one.
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    middle = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    first, third, gimbal = _outer_angles(middle, np.arctan2(b, a), np.arctan2(d, c),
                                         intrinsic, gimbal_tol)
    if not proper:
        third = sign * third
        middle = middle - np.pi / 2

    outer = np.remainder(np.stack([first, third], axis=-1) + np.pi, 2.0 * np.pi) - np.pi
    first, third = outer[..., 0], outer[..., 1]
    angles = np.stack([third, middle, first] if intrinsic else [first, middle, third], axis=-1)
    if degrees:
        angles = np.rad2deg(angles)
    if return_gimbal:
        return angles, gimbal
    if np.any(gimbal):
        warnings.warn(
            f"gimbal lock in {int(np.count_nonzero(gimbal))} of {gimbal.size} rotations "
            f"(seq {seq!r}): the third angle was set to 0; the angles still give R",
            GimbalLockWarning, stacklevel=2)
    return angles


def _outer_angles(middle, half_sum, half_diff, intrinsic, gimbal_tol):
    # first, third = half_sum -+ half_diff, except in gimbal lock: at middle 0 only
    # first + third = 2 half_sum is defined, at pi only third - first = 2 half_diff. The
    # angle returned last (extrinsic third, or intrinsic third = extrinsic first) is then 0
    # and the other one takes the whole sum or difference.
    first, third = half_sum - half_diff, half_sum + half_diff
    at_zero = middle <= gimbal_tol
    gimbal = at_zero | (middle >= np.pi - gimbal_tol)
    if intrinsic:
        third = np.where(gimbal, np.where(at_zero, 2.0 * half_sum, 2.0 * half_diff), third)
        first = np.where(gimbal, 0.0, first)
    else:
        first = np.where(gimbal, np.where(at_zero, 2.0 * half_sum, -2.0 * half_diff), first)
        third = np.where(gimbal, 0.0, third)
    return first, third, gimbal


def rate_jacobian(angles, seq, frame="body"):
    """Euler-rate Jacobian ``E(angles)``: the angular velocity is ``omega = E d(angles)/dt``.

    With the factors of :func:`to_matrix` in multiplication order, ``R = P1 P2 P3``
    (``P_k`` the rotation about axis ``a_k`` by its angle ``s_k``), differentiating gives

    * ``frame="space"``: ``omega_N = vee(dR/dt R^T) = a_1 ds_1 + P1 a_2 ds_2 + P1 P2 a_3 ds_3``;
    * ``frame="body"``: ``omega_B = vee(R^T dR/dt) = (P2 P3)^T a_1 ds_1 + P3^T a_2 ds_2
      + a_3 ds_3`` (= ``R^T omega_N``, Gallo 2022 eqs. (229)-(231));

    then the columns are put in the order of ``angles`` (extrinsic ``'abc'`` multiplies
    ``R_c R_b R_a``, so its first angle belongs to the last factor). ``|det E|`` is
    ``|cos(middle angle)|`` for the six Tait-Bryan sequences and ``|sin(middle angle)|`` for the six
    proper Euler ones: at gimbal lock E loses rank and no angle rates give some angular
    velocities. (..., 3) -> (..., 3, 3), radians.
    """
    axes, intrinsic = _parse(seq)
    if frame not in ("body", "space"):
        raise ValueError(f"frame must be 'body' or 'space', got {frame!r}")
    t = _check.array(angles, "angles", (3,))
    order = (0, 1, 2) if intrinsic else (2, 1, 0)      # the angle of the k-th factor
    P1, P2, P3 = (elementary_matrix(axes[i], t[..., i]) for i in order)
    a1, a2, a3 = (np.eye(3)[axes[i]] for i in order)
    if frame == "space":
        cols = [np.broadcast_to(a1, t.shape), P1 @ a2, (P1 @ P2) @ a3]
    else:
        cols = [a1 @ (P2 @ P3), a2 @ P3, np.broadcast_to(a3, t.shape)]  # a^T P = (P^T a)^T
    return np.stack(cols if intrinsic else cols[::-1], axis=-1)    # in the order of angles
