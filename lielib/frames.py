"""Points, free vectors, frames, chains of frames, and lines (Plücker coordinates).

Notation of Taylor's notes: ``F_AB = [R_AB, p_AB]`` is the pose of frame B in frame A, so a
point with coordinates ``b`` in B has coordinates ``F_AB b = R_AB b + p_AB`` in A, and
``F_AC = F_AB F_BC``. As 4x4 homogeneous matrices (``lielib.se3``) a point is ``[p; 1]`` and a
free vector ``[v; 0]``: a frame moves the first and only turns the second.

A line (Gallo 2022, Sec. 4.2) through the point ``p`` with unit direction ``n`` has Plücker
coordinates ``(n, m)``, six numbers with ``m = p x n`` (its moment), independent of which point
of the line is taken; ``n . m = 0``, ``|m|`` is the distance of the line from the origin and
``n x m`` its point closest to the origin. Lines are arrays (..., 6) laid out ``(n, m)``.

Batched: leading dimensions broadcast; trailing (3,) points and vectors, (4,) homogeneous
coordinates, (4, 4) poses, (6,) lines.
"""

from collections import deque

import numpy as np

from lielib import _check, se3

__all__ = [
    "homogeneous_point", "homogeneous_vector", "FrameGraph",
    "line_from_point_direction", "line_from_points", "line_closest_point", "line_distance",
    "line_transform", "is_line",
]

#: Tolerance on |n| - 1 and n . m when a 6-vector is taken as a line.
LINE_TOL = 1e-9


def homogeneous_point(p):
    """``[p; 1]``: a point, which a pose ``F = [R, t]`` moves to ``R p + t`` (Taylor, slide
    "Homogeneous Coordinates", with the scale kept at 1). (..., 3) -> (..., 4)."""
    p = _check.array(p, "p", (3,))
    return np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)


def homogeneous_vector(v):
    """``[v; 0]``: a free vector (a difference of two points), which a pose only rotates,
    ``F [v; 0] = [R v; 0]`` (Gallo 2022, Sec. 4.2 and eq. (223)). (..., 3) -> (..., 4)."""
    v = _check.array(v, "v", (3,))
    return np.concatenate([v, np.zeros(v.shape[:-1] + (1,))], axis=-1)


class FrameGraph:
    """Known poses between named frames, and the pose between any two connected frames.

    ``add("B", "G", F_BG)`` records the pose of G in B (Taylor's ``F_BG``); the graph then
    knows ``F_GB = F_BG^-1`` as well. ``solve("C", "A")`` walks the shortest chain of known
    poses from C to A and multiplies it out, inverting every pose it walks against its
    direction; ``chain("C", "A")`` gives that product as a formula, e.g.
    ``F_GC^-1 F_BG^-1 F_BD F_DU F_UA`` for Taylor's ``F_CA = (F_BG F_GC)^-1 F_BD F_DU F_UA``
    (slide "Use in surgical navigation"). Frame names are non-empty strings.
    """

    def __init__(self):
        self._poses = {}          # (a, b) -> F_ab as given
        self._neighbours = {}     # frame -> [(other frame, (a, b) edge key, inverted?)]

    @staticmethod
    def _name(x, what):
        if not isinstance(x, str) or not x:
            raise ValueError(f"{what} must be a non-empty string naming a frame, got {x!r}")
        return x

    def add(self, a, b, F):
        """Record the pose ``F_ab`` (4, 4) of frame ``b`` in frame ``a``; returns the graph."""
        a, b = self._name(a, "a"), self._name(b, "b")
        if a == b:
            raise ValueError(f"a pose relates two different frames, got {a!r} twice")
        if (a, b) in self._poses or (b, a) in self._poses:
            raise ValueError(f"the pose between {a!r} and {b!r} is already known")
        F = _check.pose(F, f"F_{a}{b}")
        if F.shape != (4, 4):
            raise ValueError(f"F_{a}{b} must be one pose of shape (4, 4), got shape {F.shape}")
        self._poses[(a, b)] = F
        self._neighbours.setdefault(a, []).append((b, (a, b), False))
        self._neighbours.setdefault(b, []).append((a, (a, b), True))
        return self

    @property
    def frames(self):
        """The frame names, in the order they were first used."""
        return list(self._neighbours)

    @property
    def edges(self):
        """The known poses as ``(a, b)`` pairs, as they were added."""
        return list(self._poses)

    def path(self, a, b):
        """The shortest chain of known poses from ``a`` to ``b``: ``[((x, y), inverted), ...]``.

        Each step is an added pose ``F_xy``, to be inverted when the walk goes from y to x.
        Raises ``ValueError`` for an unknown frame or when no chain joins the two.
        """
        a, b = self._name(a, "a"), self._name(b, "b")
        for f in (a, b):
            if f not in self._neighbours:
                raise ValueError(f"unknown frame {f!r}; known frames: {self.frames}")
        # Breadth-first search: the first time b is reached is along a shortest chain.
        came_from = {a: None}
        queue = deque([a])
        while queue:
            f = queue.popleft()
            if f == b:
                break
            for g, edge, inverted in self._neighbours[f]:
                if g not in came_from:
                    came_from[g] = (f, edge, inverted)
                    queue.append(g)
        if b not in came_from:
            raise ValueError(f"no chain of known poses joins frame {a!r} to frame {b!r}")
        steps, f = [], b
        while came_from[f] is not None:
            f_prev, edge, inverted = came_from[f]
            steps.append((edge, inverted))
            f = f_prev
        return steps[::-1]

    def chain(self, a, b):
        """``F_ab`` as the product of known poses that :meth:`solve` multiplies, as text."""
        steps = self.path(a, b)
        if not steps:
            return "I"
        return " ".join(f"F_{x}{y}" + ("^-1" if inv else "") for (x, y), inv in steps)

    def solve(self, a, b):
        """The pose ``F_ab`` (4, 4) of frame ``b`` in frame ``a``, from the chain of known poses."""
        F = np.eye(4)
        for edge, inverted in self.path(a, b):
            G = self._poses[edge]
            F = se3.compose(F, se3.inverse(G) if inverted else G)
        return F


# ---------------------------------------------------------------------------------------------
# Lines


def _line(L, name="L", tol=LINE_TOL):
    L = _check.array(L, name, (6,))
    n, m = L[..., :3], L[..., 3:]
    bad_n = np.abs(np.linalg.norm(n, axis=-1) - 1.0) > tol
    scale = np.maximum(1.0, np.linalg.norm(m, axis=-1))
    bad_m = np.abs(np.sum(n * m, axis=-1)) > tol * scale
    if np.any(bad_n) or np.any(bad_m):
        what = "its direction n is not a unit vector" if np.any(bad_n) else "n . m is not 0"
        raise ValueError(f"{name} is not a line in Plücker coordinates (n, m): {what} "
                         f"(tolerance {tol:g}, shape {L.shape})")
    return L


def is_line(L, tol=LINE_TOL):
    """Boolean array: ``|n| = 1`` and ``n . m = 0`` within ``tol`` (relative to max(1, |m|))."""
    L = _check.array(L, "L", (6,))
    n, m = L[..., :3], L[..., 3:]
    scale = np.maximum(1.0, np.linalg.norm(m, axis=-1))
    return ((np.abs(np.linalg.norm(n, axis=-1) - 1.0) <= tol)
            & (np.abs(np.sum(n * m, axis=-1)) <= tol * scale))


def line_from_point_direction(p, n):
    """Plücker coordinates ``(n/|n|, p x n/|n|)`` of the line through ``p`` along ``n``.

    Gallo (2022), Sec. 4.2: ``m = hat(p) n``, the moment of the line; any other point
    ``p + s n`` of the line gives the same ``m``. (..., 3), (..., 3) -> (..., 6).
    """
    p = _check.array(p, "p", (3,))
    n = _check.array(n, "n", (3,))
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise ValueError(f"n must be a non-zero direction (shape {n.shape})")
    u = n / norm
    p, u = np.broadcast_arrays(p, u)
    return np.concatenate([u, np.cross(p, u)], axis=-1)


def line_from_points(p, q):
    """The line through two different points, directed from ``p`` to ``q``: ``(n, p x n)``
    with ``n = (q - p)/|q - p|``. (..., 3), (..., 3) -> (..., 6)."""
    p = _check.array(p, "p", (3,))
    q = _check.array(q, "q", (3,))
    d = q - p
    if np.any(np.linalg.norm(d, axis=-1) == 0.0):
        raise ValueError(f"p and q must be different points to define a line (shape {d.shape})")
    return line_from_point_direction(p, d)


def line_closest_point(L):
    """The point of the line closest to the origin, ``p_perp = n x m`` (Gallo 2022, Sec. 4.2).
    (..., 6) -> (..., 3)."""
    L = _line(L)
    return np.cross(L[..., :3], L[..., 3:])


def line_distance(L, x=None):
    """Distance of the line from the point ``x`` (default the origin): ``|m - x x n|``.

    At the origin this is ``|m|`` (Gallo 2022, Sec. 4.2); moving the origin to ``x`` changes
    the moment to ``(p - x) x n = m - x x n``. (..., 6), (..., 3) -> (...).
    """
    L = _line(L)
    n, m = L[..., :3], L[..., 3:]
    if x is None:
        return np.linalg.norm(m, axis=-1)
    x = _check.array(x, "x", (3,))
    return np.linalg.norm(m - np.cross(x, n), axis=-1)


def line_transform(T, L):
    """The line ``L`` given in frame B, in frame A, for ``T = F_AB = [R, t]``:
    ``(R n, R m + t x (R n))``. (..., 4, 4), (..., 6) -> (..., 6).

    The point ``p`` becomes ``R p + t`` and the direction ``R n``, so the moment becomes
    ``(R p + t) x R n = R (p x n) + t x R n``.
    """
    T = _check.pose(T, "T")
    L = _line(L)
    R, t = T[..., :3, :3], T[..., :3, 3]
    n = np.einsum("...ij,...j->...i", R, L[..., :3])
    m = np.einsum("...ij,...j->...i", R, L[..., 3:])
    t, n = np.broadcast_arrays(t, n)
    return np.concatenate([n, m + np.cross(t, n)], axis=-1)
