"""Ordinary differential equations on SO(3) and SE(3): ``X' = X hat(f(t, X))``.

The state ``X`` is a rotation (3, 3) or a pose (4, 4) (leading batch dimensions allowed) and
``f(t, X)`` returns its body (right, local) velocity: the angular velocity ``omega`` (3,) on
SO(3), the twist ``(v, omega)`` (6,) on SE(3), translation part first as everywhere in lielib
(the ``(rho, phi)`` order). Every method below moves ``X`` by right-multiplying it with
exponentials, ``X_{k+1} = X_k Exp(...)``, so the states stay on the group to rounding; none of
them projects.

Methods (``solve(..., method=name)``), one function each:

* ``"euler"``: Lie-Euler, Gallo (2022) eq. (168) -- order 1;
* ``"heun"``: Heun's method with the group update of Gallo eqs. (171)-(177) -- order 2;
* ``"gallo_rk4"``: the Lie-group RK4 of Gallo eqs. (178)-(188) exactly as printed (classical
  RK4 weights on the stage velocities, no dexp^-1 correction) -- order 2 on a non-abelian
  group, 4 only when the stage velocities commute;
* ``"rkmk4"``: Runge-Kutta-Munthe-Kaas of order 4 (Munthe-Kaas 1998; Iserles et al. 2000):
  classical RK4 on the local coordinate ``theta`` of ``X = X_k Exp(theta)``, whose
  ODE is ``theta' = J_r^-1(theta) f`` (the inverse right Jacobian is dexp^-1 in the body form);
* ``"cg3"``: the three-stage Crouch-Grossman method of order 3 (Crouch and Grossman 1993;
  Hairer, Lubich and Wanner 2006, section IV.8.1): products of exponentials, no dexp^-1.

In the sources the velocity is a state of its own with its own ODE (Gallo's composite state
(162)); here it is a given function of time and attitude, and Gallo's stage velocities
``v_k + c Delta t v_dot`` become ``f`` evaluated at the stage points.
"""

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from . import _check, se3, so3

__all__ = [
    "solve", "METHODS", "CG3_A", "CG3_B", "CG3_C",
    "euler_step", "heun_step", "gallo_rk4_step", "rkmk4_step", "cg3_step", "observed_order",
]

#: Crouch-Grossman order 3 (Crouch and Grossman 1993; Hairer, Lubich, Wanner 2006, IV.8.1):
#: stage i starts from X_k Exp(h a_i1 F_1) ... Exp(h a_i,i-1 F_i-1), exact rationals.
CG3_A = ((), (Fraction(3, 4),), (Fraction(119, 216), Fraction(17, 108)))
CG3_B = (Fraction(13, 51), Fraction(-2, 3), Fraction(24, 17))
CG3_C = (Fraction(0), Fraction(3, 4), Fraction(17, 24))


@dataclass(frozen=True)
class _Group:
    name: str
    exp: object
    jac_right_inv: object
    dim: int


_SO3 = _Group("SO(3)", so3.exp, so3.jac_right_inv, 3)
_SE3 = _Group("SE(3)", se3.exp, se3.jac_right_inv, 6)


def _dexpinv(G, theta, v):
    """``J_r^-1(theta) v``: dexp^-1 in the body form (``dexp^-1_{-theta}`` in Iserles et al.'s
    left-trivialised convention), batched."""
    return np.einsum("...ij,...j->...i", G.jac_right_inv(theta), v)


# ---------------------------------------------------------------------------------------------
# One step of each method: (f, G, t_k, X_k, h) -> X_{k+1}


def euler_step(f, G, t, X, h):
    """Lie-Euler, ``X_{k+1} = X_k Exp(h f(t_k, X_k))``. Gallo (2022) eq. (168)."""
    return X @ G.exp(h * f(t, X))


def heun_step(f, G, t, X, h):
    """Heun on the group, Gallo (2022) eqs. (171)-(177)::

        v_1 = f(t_k, X_k),  v_2 = f(t_k + h, X_k Exp(h v_1)),
        X_{k+1} = X_k Exp(h/2 (v_1 + v_2)).
    """
    v1 = f(t, X)
    v2 = f(t + h, X @ G.exp(h * v1))
    return X @ G.exp(h / 2 * (v1 + v2))


def gallo_rk4_step(f, G, t, X, h):
    """The Lie-group RK4 of Gallo (2022) eqs. (178)-(188), first line of (188), as printed::

        v_1 = f(t_k, X_k),                    v_2 = f(t_k + h/2, X_k Exp(h/2 v_1)),
        v_3 = f(t_k + h/2, X_k Exp(h/2 v_2)), v_4 = f(t_k + h, X_k Exp(h v_3)),
        X_{k+1} = X_k Exp(h (v_1/6 + v_2/3 + v_3/3 + v_4/6)).

    The stage points and the update add tangent vectors taken at different points without the
    dexp^-1 correction of :func:`rkmk4_step`: order 2 unless the ``v_i`` commute.
    """
    v1 = f(t, X)
    v2 = f(t + h / 2, X @ G.exp(h / 2 * v1))
    v3 = f(t + h / 2, X @ G.exp(h / 2 * v2))
    v4 = f(t + h, X @ G.exp(h * v3))
    return X @ G.exp(h * (v1 / 6 + v2 / 3 + v3 / 3 + v4 / 6))


def rkmk4_step(f, G, t, X, h):
    """Runge-Kutta-Munthe-Kaas of order 4 (Munthe-Kaas 1998; Iserles et al. 2000).

    Near ``X_k`` write ``X(t_k + s) = X_k Exp(theta(s))``; then ``theta(0) = 0`` and
    ``theta' = J_r^-1(theta) f(t_k + s, X_k Exp(theta))``, an ODE in R^m solved by classical
    RK4 (Gallo eqs. 53-57 with their stage arguments written out)::

        k_1 = f(t_k, X_k)
        k_2 = J_r^-1(h/2 k_1) f(t_k + h/2, X_k Exp(h/2 k_1))
        k_3 = J_r^-1(h/2 k_2) f(t_k + h/2, X_k Exp(h/2 k_2))
        k_4 = J_r^-1(h k_3)   f(t_k + h,   X_k Exp(h k_3))
        X_{k+1} = X_k Exp(h (k_1 + 2 k_2 + 2 k_3 + k_4) / 6)

    with lielib's inverse right Jacobians (:func:`lielib.so3.jac_right_inv`,
    :func:`lielib.se3.jac_right_inv`), the exact dexp^-1 rather than a truncated series.
    """
    def k(c, theta):
        return _dexpinv(G, theta, f(t + c * h, X @ G.exp(theta)))

    k1 = f(t, X)
    k2 = k(0.5, h / 2 * k1)
    k3 = k(0.5, h / 2 * k2)
    k4 = k(1.0, h * k3)
    return X @ G.exp(h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))


def cg3_step(f, G, t, X, h):
    """Crouch-Grossman of order 3 (Crouch and Grossman 1993; Hairer et al. 2006, IV.8.1)::

        F_1 = f(t_k, X_k)
        F_2 = f(t_k + c_2 h, X_k Exp(h a_21 F_1))
        F_3 = f(t_k + c_3 h, X_k Exp(h a_31 F_1) Exp(h a_32 F_2))
        X_{k+1} = X_k Exp(h b_1 F_1) Exp(h b_2 F_2) Exp(h b_3 F_3)

    with a_21 = 3/4, a_31 = 119/216, a_32 = 17/108, b = (13/51, -2/3, 24/17),
    c = (0, 3/4, 17/24) (:data:`CG3_A`, :data:`CG3_B`, :data:`CG3_C`). The first factor is the
    one next to ``X_k``: for a body velocity the exponentials multiply on the right in stage order.
    """
    (a21,), (a31, a32) = (map(float, row) for row in CG3_A[1:])
    b1, b2, b3 = map(float, CG3_B)
    _, c2, c3 = map(float, CG3_C)
    F1 = f(t, X)
    F2 = f(t + c2 * h, X @ G.exp(h * a21 * F1))
    F3 = f(t + c3 * h, X @ G.exp(h * a31 * F1) @ G.exp(h * a32 * F2))
    return X @ G.exp(h * b1 * F1) @ G.exp(h * b2 * F2) @ G.exp(h * b3 * F3)


#: The methods :func:`solve` knows, by name. Each is ``step(f, G, t_k, X_k, h) -> X_{k+1}``
#: with ``G`` the group's record (``G.exp``, ``G.jac_right_inv``, ``G.dim``, ``G.name``); a
#: caller may register a variant of its own under a new name (the chapter and tests do).
METHODS = {
    "euler": euler_step,
    "heun": heun_step,
    "gallo_rk4": gallo_rk4_step,
    "rkmk4": rkmk4_step,
    "cg3": cg3_step,
}


# ---------------------------------------------------------------------------------------------
# Validation and the driver


def _group(X0):
    X0 = np.asarray(X0, dtype=np.float64)
    if X0.ndim >= 2 and X0.shape[-2:] == (3, 3):
        return _SO3, _check.rotation(X0, "X0")
    if X0.ndim >= 2 and X0.shape[-2:] == (4, 4):
        return _SE3, _check.pose(X0, "X0")
    raise ValueError(f"X0 must be a rotation (..., 3, 3) or a pose (..., 4, 4), got shape "
                     f"{X0.shape}")


def _times(t):
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-d array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"t contains NaN or inf (shape {t.shape})")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise ValueError(f"t must increase strictly: t[{k + 1}] = {t[k + 1]!r} does not exceed "
                         f"t[{k}] = {t[k]!r} (shape {t.shape})")
    return t


def _checked(f, G, batch):
    want = batch + (G.dim,)

    def velocity(t, X):
        v = np.asarray(f(t, X), dtype=np.float64)
        if v.shape != want:
            raise ValueError(f"f must return the body velocity of shape {want} on {G.name}"
                             f"{' (v, omega)' if G.dim == 6 else ''}, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"f returned NaN or inf at t = {t!r} (shape {v.shape})")
        return v

    return velocity


def solve(f, X0, t, method="rkmk4"):
    """Integrate ``X' = X hat(f(t, X))`` from ``X(t[0]) = X0``, one step between consecutive times.

    ``X0``: a rotation (..., 3, 3) or a pose (..., 4, 4); ``f(t, X)``: the body (right)
    velocity, shape (..., 3) on SO(3) and (..., 6) = (v, omega) on SE(3); ``t``: strictly
    increasing times (steps may differ); ``method``: a key of :data:`METHODS`. Returns the
    states at ``t``, shape ``(len(t),) + X0.shape``, ``[0]`` being ``X0``. Raises ValueError for
    an unknown method, times that do not increase, an X0 that is not a rotation or pose, or an
    ``f`` that returns the wrong shape.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {sorted(METHODS)}")
    step = METHODS[method]
    G, X0 = _group(X0)
    t = _times(t)
    velocity = _checked(f, G, X0.shape[:-2])
    X = np.empty((len(t),) + X0.shape)
    X[0] = X0
    for k in range(len(t) - 1):
        X[k + 1] = step(velocity, G, t[k], X[k], t[k + 1] - t[k])
    return X


# ---------------------------------------------------------------------------------------------
# Measuring the order


def observed_order(h, errors):
    """The order seen in a convergence study: ``(slope, drift)`` of ``log e`` against ``log h``.

    ``slope`` is the least-squares slope over all points; ``drift`` bounds how far the
    asymptotic order can lie from it. For a smooth problem ``e(h) = C h^p (1 + D h^q + ...)``
    with ``q >= 1``, the local slopes ``s_i`` between neighbouring step sizes approach ``p`` as
    ``s_i - p ~ K (h_i)^q``: when the step halves, each change is about ``2^-q <= 1/2`` of the
    previous one. Allowing a ratio up to 2/3 (the higher-order terms at the coarse end), the
    remaining distance ``|s_last - p|`` is at most twice the last change, so
    ``drift = |slope - s_last| + 2 |s_prev - s_last|``. The integer order is then unambiguous
    when ``|slope - p| < 1/2 - drift``. Needs at least three step sizes.
    """
    h = np.asarray(h, dtype=np.float64)
    e = np.asarray(errors, dtype=np.float64)
    if h.ndim != 1 or h.shape != e.shape or h.size < 3:
        raise ValueError(f"h and errors must be 1-d of the same length >= 3, got shapes "
                         f"{h.shape} and {e.shape}")
    if not (np.all(h > 0) and np.all(e > 0) and np.all(np.isfinite(e))):
        raise ValueError("h and errors must be positive and finite (an error of 0 has no order)")
    x, y = np.log(h), np.log(e)
    slope = np.polyfit(x, y, 1)[0]
    order = np.argsort(h)[::-1]
    local = np.diff(y[order]) / np.diff(x[order])
    drift = abs(slope - local[-1]) + 2.0 * abs(local[-2] - local[-1])
    return float(slope), float(drift)
