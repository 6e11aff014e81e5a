"""Chasles' theorem: every rigid motion is a screw -- and its twist and dual quaternion.

A screw is an axis, a line with unit direction ``l`` and moment ``m = p x l`` (Plücker
coordinates, ``l . m = 0``, for any point ``p`` on it), a rotation ``theta`` about the axis and a
translation ``d = h theta`` along it (``h`` the pitch). The same four ``(l, m, theta, d)`` as in
:func:`lielib.dualquat.to_screw` / :func:`lielib.dualquat.from_screw` (Yu et al. 2023,
eqs. (1)-(3)); Gallo (2022) §6.7 writes the screw ``S = [n, m, h, phi]``.

Twists are ``xi = (rho, phi)``, translation first, as in :mod:`lielib.se3`:

* ``phi = theta l``, ``rho = theta m + d l`` (:func:`to_twist`), i.e. rho = -phi x p + h phi,
  the velocity of the point at the origin of a body turning about the axis through p;
* back (:func:`from_twist`): ``theta = |phi|``, ``l = phi/theta``, ``d = l . rho``,
  ``m = (rho - d l)/theta``; the point of the axis nearest the origin is ``p = l x m``.

A pure translation (``theta = 0``) has no axis position: ``l = rho/|rho|``, ``m = 0``,
``d = |rho|`` (Gallo's infinite pitch, eqs. (386)-(390)), ``l = (1, 0, 0)`` for the identity.
"""

import numpy as np

from . import _check, se3, so3

__all__ = ["to_twist", "from_twist", "from_pose", "to_pose", "axis_point", "pitch"]

#: Below this angle a twist is read as a pure translation (its axis is at infinity).
TRANSLATION_BELOW = 1e-12


def _screw_args(l, m, theta, d, tol):
    l = _check.unit(l, "l", 3, tol)
    m = _check.array(m, "m", (3,))
    theta = _check.array(theta, "theta", ())
    d = _check.array(d, "d", ())
    lm = np.abs(np.sum(l * m, axis=-1))
    if np.any(lm > tol * np.maximum(1.0, np.linalg.norm(m, axis=-1))):
        raise ValueError(f"m must be perpendicular to l (Plücker condition l . m = 0; max |l . m| "
                         f"= {np.max(lm):.3g}, tol {tol:g}; shape {m.shape})")
    return l, m, theta, d


def to_twist(l, m, theta, d, tol=1e-6):
    """Twist ``(rho, phi) = (theta m + d l, theta l)`` of the screw (l, m, theta, d).

    ``se3.exp(to_twist(...))`` is the screw motion: turn by theta about the axis, slide d along
    it. Lynch and Park (2017) §3.3.2 (their S theta with v = -omega x q + h omega); Gallo (2022)
    §6.7. (..., 3), (..., 3), (...), (...) -> (..., 6).
    """
    l, m, theta, d = _screw_args(l, m, theta, d, tol)
    return np.concatenate(np.broadcast_arrays(theta[..., None] * m + d[..., None] * l,
                                              theta[..., None] * l), axis=-1)


def from_twist(xi, eps=TRANSLATION_BELOW):
    """Screw ``(l, m, theta, d)`` of the twist ``xi = (rho, phi)``; inverse of :func:`to_twist`.

    ``theta = |phi|``, ``l = phi/theta``, ``d = l . rho``, ``m = (rho - d l)/theta`` (the part of
    rho across the axis, over theta). Pure translations (theta <= ``eps``): ``l = rho/|rho|``,
    ``m = 0``, ``d = |rho|``. -> (l (..., 3), m (..., 3), theta (...), d (...)).
    """
    xi = _check.array(xi, "xi", (6,))
    rho, phi = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(phi, axis=-1)
    rot = theta > eps
    ts = np.where(rot, theta, 1.0)[..., None]
    l_rot = phi / ts
    d_rot = np.sum(l_rot * rho, axis=-1)
    m_rot = (rho - d_rot[..., None] * l_rot) / ts
    r = np.linalg.norm(rho, axis=-1)
    l_tr = np.where((r > 0)[..., None], rho / np.where(r > 0, r, 1.0)[..., None], [1.0, 0.0, 0.0])
    l = np.where(rot[..., None], l_rot, l_tr)
    m = np.where(rot[..., None], m_rot, 0.0)
    d = np.where(rot, d_rot, r)
    return l, m, np.where(rot, theta, 0.0), d


def from_pose(T, tol=se3.POSE_TOL, eps=TRANSLATION_BELOW):
    """Screw ``(l, m, theta, d)`` of the pose ``T = (R, t)``; Gallo (2022) eqs. (381)-(385):

        theta = |r|,  l = r/theta  (r = so3.log(R), theta in [0, pi]),
        m = 1/2 [t x l + cot(theta/2) (l x t) x l],   d = t . l.

    (m is the moment of the axis, ``p x l`` with p its point nearest the origin, eq. (383).)
    Pure translations as in :func:`from_twist`. At theta = pi, cot(theta/2) = 0 and the axis is
    still defined; l then has the sign that :func:`lielib.so3.log` picks.
    """
    T = _check.pose(T, "T", tol)
    r = so3.log(T[..., :3, :3], tol)
    t = T[..., :3, 3]
    theta = np.linalg.norm(r, axis=-1)
    rot = theta > eps
    ts = np.where(rot, theta, 1.0)
    l = r / ts[..., None]
    cot_half = 1.0 / np.tan(0.5 * ts)
    m = 0.5 * (np.cross(t, l) + cot_half[..., None] * np.cross(np.cross(l, t), l))
    d = np.sum(t * l, axis=-1)
    tn = np.linalg.norm(t, axis=-1)
    l_tr = np.where((tn > 0)[..., None], t / np.where(tn > 0, tn, 1.0)[..., None], [1.0, 0.0, 0.0])
    return (np.where(rot[..., None], l, l_tr), np.where(rot[..., None], m, 0.0),
            np.where(rot, theta, 0.0), np.where(rot, d, tn))


def to_pose(l, m, theta, d, tol=1e-6):
    """Pose of the screw (l, m, theta, d); Gallo (2022) eqs. (391)-(392):

        R = Exp(theta l),  t = p - sin(theta) l x p - cos(theta) p + d l,  p = l x m

    (``t = (I - R) p + d l``: turn about the axis through p, then slide d along it). Evaluated
    as ``t = 2 sin^2(theta/2) p + sin(theta) m + d l`` (``l x p = -m``, ``1 - cos = 2 sin^2``):
    the same numbers without the cancellation of ``p - cos(theta) p`` when theta is small and
    p (of order 1/theta for a twist with a small rotation) is large.
    """
    l, m, theta, d = _screw_args(l, m, theta, d, tol)
    p = axis_point(l, m)
    R = so3.exp(theta[..., None] * l)
    s, h = np.sin(theta)[..., None], np.sin(0.5 * theta)[..., None]
    t = 2.0 * h * h * p + s * m + d[..., None] * l
    return se3.from_rt(R, t)


def axis_point(l, m):
    """The point of the line (l, m) nearest the origin, ``p = l x m`` (|l| = 1, l . m = 0)."""
    l = _check.array(l, "l", (3,))
    m = _check.array(m, "m", (3,))
    return np.cross(l, m)


def pitch(theta, d):
    """Pitch ``h = d / theta`` (translation per radian); infinite for a pure translation
    (theta = 0, Gallo eq. (386)) unless d = 0 too, where it is taken as 0 (the identity)."""
    theta = _check.array(theta, "theta", ())
    d = _check.array(d, "d", ())
    with np.errstate(divide="ignore", invalid="ignore"):
        h = d / theta
    return np.where(theta == 0, np.where(d == 0, 0.0, np.inf), h)
