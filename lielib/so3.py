"""The rotation group SO(3): rotation matrices and rotation vectors.

Conventions (the book's conventions page states them all):

* a rotation is a (3, 3) matrix ``R`` acting on column vectors, ``p' = R p``;
* the tangent vector is the rotation vector ``w = theta n`` (angle ``theta``, unit axis ``n``),
  ``Exp(w) = expm(hat(w))``, ``Log`` returns the angle in ``[0, pi]``;
* perturbations are right (local) by default: ``plus(R, w) = R Exp(w)``,
  ``minus(X, Y) = Log(X^T Y)``; the left (global) ones carry ``_left``;
* Jacobians follow ``Exp(w + dw) ~ Exp(w) Exp(J_r(w) dw) ~ Exp(J_l(w) dw) Exp(w)``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.

Sources: E. Gallo (2022), sections 5.3 (exp, log), 5.7 (powers, slerp, plus/minus), 5.10
(adjoint), 5.12 and Table 8 (Jacobians) -- ``seeds/002_16dc2a4a14007e59.txt``; R. H. Taylor,
lecture notes, slides on Rodrigues' formula, the exponential and Cayley representations and on
renormalizing a rotation matrix -- ``seeds/001_8e0ee2c104014584.txt``.

Numerics. Every formula is ``I + alpha hat(w) + beta hat(w)^2`` (:func:`i_plus_hat`) with
coefficients of the angle ``t = |w|``, each a public function named after its closed form. The
Rodrigues coefficients ``sin(t)/t`` and ``(1 - cos t)/t^2`` come from the sine and cosine of the
half angle ``t/2`` (no cancellation at any angle) and equal their limits below ``TINY_ANGLE``; a
coefficient whose closed form cancels near 0 is its Taylor series below ``SERIES_BELOW`` (its
coefficients are public too: ``*_SERIES``, in powers of ``t^2``). ``log`` stays accurate up to
and at ``theta = pi`` (see :func:`log`). numba compiles the per-element formulas
(:mod:`lielib._compiled`); the public functions validate in Python and call them on the batch.
"""

import math
from fractions import Fraction
from math import factorial

import numpy as np

from . import _check
from ._compiled import batched, formula

__all__ = [
    "hat", "vee", "exp", "log", "adjoint",
    "jac_right", "jac_left", "jac_right_inv", "jac_left_inv",
    "plus", "minus", "plus_left", "minus_left", "slerp",
    "random", "is_rotation", "renormalize",
    "to_axis_angle", "from_axis_angle", "to_cayley", "from_cayley",
    "sin_over_t", "one_minus_cos_over_t2", "t_minus_sin_over_t3",
    "inv_t2_minus_cot_half_over_2t", "tan_half_over_t", "rodrigues_coefficients", "i_plus_hat",
    "compose_cayley", "power", "space_angular_velocity", "body_angular_velocity", "bch",
    "bch_series",
]

#: Tolerance on ``|R^T R - I|`` and ``|det R - 1|`` for arguments that must be rotations.
ROTATION_TOL = 1e-6
#: Below this angle (t - sin t)/t^3 and 1/t^2 - cot(t/2)/(2t), whose closed forms cancel,
#: are their Taylor series (T_MINUS_SIN_OVER_T3_SERIES, INV_T2_MINUS_COT_HALF_OVER_2T_SERIES).
SERIES_BELOW = 1.0
#: Below this angle tan(t/2)/t is its series TAN_HALF_OVER_T_SERIES (which converges for t < pi).
TAN_HALF_SERIES_BELOW = 0.1
#: ``log`` takes the axis from the symmetric part of R when cos(theta) is below this.
LOG_AXIS_FROM_SYMMETRIC_BELOW_COS = 0.0
#: ``to_cayley`` refuses angles within this distance of pi (|c| = tan(theta/2) > ~2e9).
CAYLEY_PI_TOL = 1e-9
#: Below this angle sin(t)/t = 1, (1 - cos t)/t^2 = 1/2 and tan(t/2)/t = 1/2 in double precision
#: (the next terms, t^2/6, t^2/24 and t^2/24, are below half an ulp), so the Rodrigues
#: coefficients are evaluated at TINY_ANGLE instead of at t, which also removes the 0/0 at t = 0.
TINY_ANGLE = 1e-8

# Even Bernoulli numbers B_2, B_4, ..., B_24 (exact), for the cot and tan series.
_B2N = [Fraction(1, 6), Fraction(-1, 30), Fraction(1, 42), Fraction(-1, 30), Fraction(5, 66),
        Fraction(-691, 2730), Fraction(7, 6), Fraction(-3617, 510), Fraction(43867, 798),
        Fraction(-174611, 330), Fraction(854513, 138), Fraction(-236364091, 2730)]

# Taylor coefficients in powers of t^2; 12 terms leave a truncation error below 1e-18 at the
# thresholds (the cot series converges for t < 2 pi, the tan series for t < pi).
#: (t - sin t)/t^3 = sum_k (-1)^k t^(2k) / (2k + 3)!
T_MINUS_SIN_OVER_T3_SERIES = tuple(float(Fraction((-1) ** k, factorial(2 * k + 3)))
                                   for k in range(12))
#: 1/t^2 - cot(t/2)/(2t) = sum_{n>=1} (-1)^(n+1) B_2n t^(2n-2) / (2n)!
INV_T2_MINUS_COT_HALF_OVER_2T_SERIES = tuple(float((-1) ** k * _B2N[k] / factorial(2 * k + 2))
                                             for k in range(12))
#: tan(t/2)/t = sum_{n>=1} (-1)^(n-1) 2 (2^2n - 1) B_2n t^(2n-2) / (2n)!
TAN_HALF_OVER_T_SERIES = tuple(
    float((-1) ** k * 2 * (2 ** (2 * k + 2) - 1) * _B2N[k] / factorial(2 * k + 2))
    for k in range(12))


# -- the coefficients: scalar functions of the angle t >= 0, called by the batched formulas ----
@formula
def series(coefficients, t2):
    """``sum_k coefficients[k] t2^k`` by Horner's rule."""
    s = 0.0
    for k in range(len(coefficients) - 1, -1, -1):
        s = s * t2 + coefficients[k]
    return s


@formula
def rodrigues_coefficients(t):
    """``(sin t / t, (1 - cos t) / t^2)`` from the half angle, which cancels nowhere: with
    ``s = sin(t/2) / (t/2)``, ``sin t / t = s cos(t/2)`` and ``(1 - cos t) / t^2 = s^2 / 2``;
    evaluated at ``max(t, TINY_ANGLE)``, below which both equal their limits 1 and 1/2."""
    t = max(t, TINY_ANGLE)
    s = math.sin(0.5 * t) / (0.5 * t)
    return s * math.cos(0.5 * t), 0.5 * s * s


@formula
def sin_over_t(t):
    """``sin(t) / t`` (see :func:`rodrigues_coefficients`)."""
    return rodrigues_coefficients(t)[0]


@formula
def one_minus_cos_over_t2(t):
    """``(1 - cos t) / t^2`` (see :func:`rodrigues_coefficients`)."""
    return rodrigues_coefficients(t)[1]


@formula
def t_minus_sin_over_t3(t):
    """``(t - sin t) / t^3 = (1 - sin(t)/t) / t^2``; T_MINUS_SIN_OVER_T3_SERIES below
    SERIES_BELOW."""
    if t < SERIES_BELOW:
        return series(T_MINUS_SIN_OVER_T3_SERIES, t * t)
    return (1.0 - sin_over_t(t)) / (t * t)


@formula
def inv_t2_minus_cot_half_over_2t(t):
    """``1/t^2 - cot(t/2)/(2t) = (1 - (t/2) / tan(t/2)) / t^2``, finite up to and at pi (where
    Gallo's ``(1 + cos t)/(2 t sin t)`` is 0/0); its series below SERIES_BELOW."""
    if t < SERIES_BELOW:
        return series(INV_T2_MINUS_COT_HALF_OVER_2T_SERIES, t * t)
    return (1.0 - 0.5 * t / math.tan(0.5 * t)) / (t * t)


@formula
def tan_half_over_t(t):
    """``tan(t/2) / t``; TAN_HALF_OVER_T_SERIES below TAN_HALF_SERIES_BELOW (infinite at pi)."""
    if t < TAN_HALF_SERIES_BELOW:
        return series(TAN_HALF_OVER_T_SERIES, t * t)
    return math.tan(0.5 * t) / t


@formula
def dot(u, v):
    """``u . v`` of 3-vectors."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@formula
def i_plus_hat(alpha, beta, w, M):
    """``M = I + alpha hat(w) + beta hat(w)^2``, written out with
    ``hat(w)^2 = w w^T - |w|^2 I``."""
    x, y, z = w[0], w[1], w[2]
    M[0, 0] = 1.0 - beta * (y * y + z * z)
    M[0, 1] = beta * x * y - alpha * z
    M[0, 2] = beta * x * z + alpha * y
    M[1, 0] = beta * x * y + alpha * z
    M[1, 1] = 1.0 - beta * (x * x + z * z)
    M[1, 2] = beta * y * z - alpha * x
    M[2, 0] = beta * x * z - alpha * y
    M[2, 1] = beta * y * z + alpha * x
    M[2, 2] = 1.0 - beta * (x * x + y * y)


@formula
def i_plus_hat_times(alpha, beta, w, v, out):
    """``out = (I + alpha hat(w) + beta hat(w)^2) v
    = v + alpha w x v + beta (w (w . v) - |w|^2 v)``."""
    wv, ww = dot(w, v), dot(w, w)
    out[0] = v[0] + alpha * (w[1] * v[2] - w[2] * v[1]) + beta * (w[0] * wv - ww * v[0])
    out[1] = v[1] + alpha * (w[2] * v[0] - w[0] * v[2]) + beta * (w[1] * wv - ww * v[1])
    out[2] = v[2] + alpha * (w[0] * v[1] - w[1] * v[0]) + beta * (w[2] * wv - ww * v[2])


# -- Lie algebra -------------------------------------------------------------------------------
def hat(w):
    """Skew-symmetric matrix of ``w``: ``hat(w) v = w x v``. (..., 3) -> (..., 3, 3). Gallo
    (2022) sec. 5.3, the hat operator; Taylor, "Matrix representation of cross product operator".
    """
    w = _check.array(w, "w", (3,))
    W = np.zeros(w.shape[:-1] + (3, 3))
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    W[..., 0, 1], W[..., 0, 2] = -z, y
    W[..., 1, 0], W[..., 1, 2] = z, -x
    W[..., 2, 0], W[..., 2, 1] = -y, x
    return W


def vee(W, tol=None):
    """Vector of the skew-symmetric part ``(W - W^T) / 2`` of ``W``: it reads the entries of a
    skew-symmetric matrix and is the least-squares inverse of :func:`hat` for any other. With
    ``tol`` given, raises ``ValueError`` when ``max |W + W^T| > tol``; by default the symmetric
    part is ignored without a check. (..., 3, 3) -> (..., 3)."""
    W = _check.array(W, "W", (3, 3))
    if tol is not None:
        sym = np.abs(W + np.swapaxes(W, -1, -2)).max(initial=0.0)
        if sym > tol:
            raise ValueError(f"W is not skew-symmetric (max |W + W^T| = {sym:.3g}, "
                             f"tol {tol:g}; shape {W.shape})")
    return 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2],
                           W[..., 0, 2] - W[..., 2, 0],
                           W[..., 1, 0] - W[..., 0, 1]], axis=-1)


# -- exponential and logarithm -----------------------------------------------------------------
def exp(w):
    """Rodrigues' formula ``Exp(w) = I + (sin t/t) hat(w) + ((1 - cos t)/t^2) hat(w)^2``, t = |w|;
    Gallo (2022) eq. (237), Taylor, "Exponential representation". (..., 3) -> (..., 3, 3)."""
    w = _check.array(w, "w", (3,))
    return _i_plus_hat(_rodrigues(w), w)


@batched("(3)->(2)")
def _rodrigues(w, ab):
    ab[0], ab[1] = rodrigues_coefficients(math.sqrt(dot(w, w)))


@batched("(2),(3)->(3,3)")
def _i_plus_hat(ab, w, M):
    i_plus_hat(ab[0], ab[1], w, M)


def log(R, tol=ROTATION_TOL):
    """Rotation vector ``w = theta n`` with ``Exp(w) = R`` and ``theta`` in ``[0, pi]``; ``R``
    must be a rotation within ``tol``. (..., 3, 3) -> (..., 3).

    Gallo (2022) eq. (238) prints ``theta = arccos((tr R - 1) / 2)``,
    ``w = theta / (2 sin theta) vee(R - R^T)``; both lose accuracy (near 0 and near pi), so
    here ``theta = atan2(|a|, (tr R - 1) / 2)`` with ``a = vee(R - R^T) / 2 = sin(theta) n``, and

    * for ``cos(theta) >= 0``: ``w = (theta / |a|) a``, i.e. ``theta / sin(theta)`` with the sine
      that ``theta`` was computed from (both are accurate to a few ulp down to 0; w = 0 at a = 0);
    * for ``cos(theta) < 0``: ``n`` from the symmetric part, ``(R + R^T)/2 - cos(theta) I =
      (1 - cos theta) n n^T`` (its column of largest diagonal entry, normalized), signed so that
      ``n . a >= 0``. At ``theta = pi`` exactly (``n . a == 0``) both signs are logarithms; the
      one returned has a positive component along the axis of largest ``|n_i|``.
    """
    return _log(_check.rotation(R, "R", tol))


@batched("(3,3)->(3)")
def _log(R, w):
    log_into(R, w)


@formula
def log_into(R, w):
    """Writes ``w = Log(R)`` (see :func:`log`) and returns the angle ``theta``."""
    a0, a1, a2 = 0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]), 0.5 * (R[1, 0] - R[0, 1])
    s = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)                # sin(theta)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)             # cos(theta)
    theta = math.atan2(s, c)
    if c >= LOG_AXIS_FROM_SYMMETRIC_BELOW_COS:
        k = theta / max(s, 1e-300)                             # theta = 0 where s = 0 here
        w[0], w[1], w[2] = k * a0, k * a1, k * a2
        return theta
    # Column j of (R + R^T)/2 - cos(theta) I = (1 - cos theta) n n^T with the largest diagonal
    # entry (the first such) is (1 - cos theta) n_j n, n_j^2 >= 1/3: far from 0.
    j = 0
    if R[1, 1] > R[j, j]:
        j = 1
    if R[2, 2] > R[j, j]:
        j = 2
    for i in range(3):
        w[i] = 0.5 * (R[i, j] + R[j, i]) - (c if i == j else 0.0)
    k = theta / math.sqrt(dot(w, w))
    if w[0] * a0 + w[1] * a1 + w[2] * a2 < 0.0:
        k = -k
    w[0], w[1], w[2] = k * w[0], k * w[1], k * w[2]
    return theta


def adjoint(R, tol=ROTATION_TOL):
    """Adjoint matrix of SO(3): ``Ad_R = R``, since ``R hat(w) R^T = hat(R w)``; Gallo (2022)
    eqs. (300)-(301). ``R`` is validated and returned as a new array."""
    return np.array(_check.rotation(R, "R", tol))


# -- Jacobians of Exp --------------------------------------------------------------------------
def jac_right(w):
    """Right Jacobian ``J_r(w) = I - ((1 - cos t)/t^2) hat(w) + ((t - sin t)/t^3) hat(w)^2``:
    ``Exp(w + dw) ~ Exp(w) Exp(J_r(w) dw)``; ``J_r(w) = J_l(-w) = J_l(w)^T``. Gallo (2022)
    Table 8. (..., 3) -> (..., 3, 3)."""
    return _jac(_check.array(w, "w", (3,)), -1.0)


def jac_left(w):
    """Left Jacobian ``J_l(w) = I + ((1 - cos t)/t^2) hat(w) + ((t - sin t)/t^3) hat(w)^2``:
    ``Exp(w + dw) ~ Exp(J_l(w) dw) Exp(w)``; also the ``V`` of the SE(3) exponential. Gallo
    (2022) Table 8. (..., 3) -> (..., 3, 3)."""
    return _jac(_check.array(w, "w", (3,)), 1.0)


@batched("(3),()->(3,3)")
def _jac(w, side, J):
    t = math.sqrt(dot(w, w))
    i_plus_hat(side * one_minus_cos_over_t2(t), t_minus_sin_over_t3(t), w, J)


def jac_right_inv(w):
    """Inverse right Jacobian ``J_r^-1(w) = I + hat(w)/2 + (1/t^2 - cot(t/2)/(2t)) hat(w)^2``;
    Gallo (2022) Table 8 prints the coefficient as ``1/t^2 - (1 + cos t)/(2 t sin t)``, equal
    but 0/0 at pi; ``cot(t/2)`` is finite there. Singular at t = 2 pi. (..., 3) -> (..., 3, 3)."""
    return _jac_inv(_check.array(w, "w", (3,)), 1.0)


def jac_left_inv(w):
    """Inverse left Jacobian ``J_l^-1(w) = I - hat(w)/2 + (1/t^2 - cot(t/2)/(2t)) hat(w)^2``;
    Gallo (2022) Table 8 (coefficient rewritten with cot, see :func:`jac_right_inv`)."""
    return _jac_inv(_check.array(w, "w", (3,)), -1.0)


@batched("(3),()->(3,3)")
def _jac_inv(w, side, J):
    i_plus_hat(0.5 * side, inv_t2_minus_cot_half_over_2t(math.sqrt(dot(w, w))), w, J)


# -- plus, minus, interpolation ----------------------------------------------------------------
def plus(R, w, tol=ROTATION_TOL):
    """Right (local) plus ``R (+) w = R Exp(w)``. Gallo (2022) eq. (280)."""
    return _check.rotation(R, "R", tol) @ exp(w)


def minus(X, Y, tol=ROTATION_TOL):
    """Right (local) minus ``Y (-) X = Log(X^T Y)``, the step at ``X`` that reaches ``Y``:
    ``plus(X, minus(X, Y)) == Y``. Gallo (2022) eq. (284) (there written ``R~ (-) R``)."""
    X, Y = _check.rotation(X, "X", tol), _check.rotation(Y, "Y", tol)
    return log(np.swapaxes(X, -1, -2) @ Y, tol=2.0 * tol)


def plus_left(R, w, tol=ROTATION_TOL):
    """Left (global) plus ``w [+] R = Exp(w) R``. Gallo (2022) eq. (282)."""
    R = _check.rotation(R, "R", tol)
    return exp(w) @ R


def minus_left(X, Y, tol=ROTATION_TOL):
    """Left (global) minus ``Y [-] X = Log(Y X^T)``; ``plus_left(X, minus_left(X, Y)) == Y``.
    Gallo (2022) eq. (286)."""
    X, Y = _check.rotation(X, "X", tol), _check.rotation(Y, "Y", tol)
    return log(Y @ np.swapaxes(X, -1, -2), tol=2.0 * tol)


def slerp(R0, R1, t, tol=ROTATION_TOL):
    """Spherical linear interpolation ``R(t) = R0 Exp(t Log(R0^T R1))``; Gallo (2022) eq. (279).
    Constant angular velocity about a fixed axis, ``R(0) = R0``, ``R(1) = R1``, through the
    shorter arc (``Log`` angle <= pi). ``t`` is a scalar or an array broadcasting against the
    batch shape of ``R0`` and ``R1``."""
    R0, R1 = _check.rotation(R0, "R0", tol), _check.rotation(R1, "R1", tol)
    t = _check.array(t, "t", ())
    return R0 @ exp(t[..., None] * minus(R0, R1, tol))


# -- sampling, checking, projecting ------------------------------------------------------------
def random(rng=None, size=()):
    """Haar-uniform random rotations of batch shape ``size`` (an int or a tuple); ``rng`` is a
    ``numpy.random.Generator``, an int seed or None (``np.random.default_rng(rng)``). A
    normalized standard Gaussian 4-vector is a uniform unit quaternion (scalar first,
    ``(w, x, y, z)``), whose rotation matrix is Haar distributed."""
    rng = np.random.default_rng(rng)
    size = (size,) if np.isscalar(size) else tuple(size)
    q = rng.standard_normal(size + (4,))
    from .quaternion import to_matrix      # quaternion imports so3: import here, not above
    return to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def is_rotation(R, tol=1e-9):
    """Boolean array: ``max |R^T R - I| <= tol`` and ``|det R - 1| <= tol``, entries finite.
    Never raises on a matrix that is not a rotation (NaN gives False); raises ``ValueError``
    only when the trailing shape is not (3, 3)."""
    a = np.asarray(R, dtype=np.float64)
    finite = np.isfinite(a)
    # Non-finite entries are zeroed only so that _check validates the shape alone.
    a = _check.array(np.where(finite, a, 0.0), "R", (3, 3))
    finite = finite.all(axis=(-2, -1))
    err, det = _check.rotation_error(a)
    return finite & (err <= tol) & (np.abs(det - 1.0) <= tol)


def renormalize(R, method="svd"):
    """Project an almost-rotation matrix onto SO(3).

    * ``"svd"``: the nearest rotation in the Frobenius norm, ``U diag(1, 1, det(U V^T)) V^T``
      for ``R = U S V^T`` (the det factor enforces det +1).
    * ``"cross"``: Taylor's notes, slide "Renormalizing Rotation Matrix" (seed lines 615-626):
      with columns ``R = [r_x | r_y | r_z]``, ``a = r_y x r_z``, ``b = r_z x a``, result
      ``[a/|a| | b/|b| | r_z/|r_z|]``. It keeps the direction of ``r_z`` exactly and is not the
      nearest rotation; it agrees with ``"svd"`` to first order only when ``R`` deviates from a
      rotation by a tangent (skew) perturbation. Raises when ``r_y`` and ``r_z`` are parallel.
    """
    R = _check.array(R, "R", (3, 3))
    if method == "svd":
        U, _, Vt = np.linalg.svd(R)
        d = np.sign(np.linalg.det(U @ Vt))
        d = np.where(d == 0, 1.0, d)
        return (U * np.stack([np.ones_like(d), np.ones_like(d), d], -1)[..., None, :]) @ Vt
    if method == "cross":
        ry, rz = R[..., :, 1], R[..., :, 2]
        a = np.cross(ry, rz)
        cols = [a, np.cross(rz, a), rz]
        norms = [np.linalg.norm(v, axis=-1, keepdims=True) for v in cols]
        if any(np.any(nv <= 1e-12 * np.maximum(1.0, np.abs(R).max())) for nv in norms):
            raise ValueError(
                f"R cannot be renormalized by the cross-product method: its columns y and z "
                f"are (nearly) parallel or zero (shape {R.shape})")
        return np.stack([v / nv for v, nv in zip(cols, norms)], axis=-1)
    raise ValueError(f"method must be 'svd' or 'cross', got {method!r}")


# -- other parameterizations -------------------------------------------------------------------
def to_axis_angle(R, tol=ROTATION_TOL):
    """Unit axis (..., 3) and angle (...) in ``[0, pi]`` with ``R = Rot(axis, angle)``, from
    :func:`log`. At angle 0 the axis is undefined; ``(1, 0, 0)`` is returned. At angle pi the
    sign of the axis follows :func:`log`."""
    w = log(R, tol)
    angle = np.linalg.norm(w, axis=-1)
    zero = angle == 0.0
    axis = np.where(zero[..., None], np.array([1.0, 0.0, 0.0]),
                    w / np.where(zero, 1.0, angle)[..., None])
    return axis, angle


def from_axis_angle(axis, angle, tol=1e-6):
    """``Rot(axis, angle) = cos(a) I + sin(a) hat(n) + (1 - cos a) n n^T``; Taylor's notes,
    "Rodrigues' Formula (1840)" (seed lines 373-385). ``axis`` (..., 3) must be unit within
    ``tol``, ``angle`` (...) broadcasts against it."""
    axis, angle = _check.unit(axis, "axis", 3, tol), _check.array(angle, "angle", ())
    return exp(axis * angle[..., None])


def to_cayley(R, tol=ROTATION_TOL, pi_tol=CAYLEY_PI_TOL):
    """Cayley / Rodrigues (Gibbs) vector ``c = tan(theta/2) n``, Taylor's ``a`` ("Cayley
    Transform Representation", seed lines 415-435): ``skew(a) = (R - I)(I + R)^-1``, equivalently
    ``c = vee(R - R^T) / (1 + tr R)``. Computed here from the robust :func:`log`,
    ``c = (tan(theta/2)/theta) w``. Raises ``ValueError`` when ``theta > pi - pi_tol``, where c
    is infinite. (..., 3, 3) -> (..., 3)."""
    w = log(R, tol)
    theta = np.linalg.norm(w, axis=-1)
    if np.any(theta > np.pi - pi_tol):
        raise ValueError(
            f"R has a rotation angle within {pi_tol:g} of pi (max angle {np.max(theta):.17g}; "
            f"shape {np.shape(R)}): its Cayley vector tan(theta/2) n is infinite")
    return _cayley(w)


@batched("(3)->(3)")
def _cayley(w, c):
    k = tan_half_over_t(math.sqrt(dot(w, w)))
    c[0], c[1], c[2] = k * w[0], k * w[1], k * w[2]


def from_cayley(c):
    """Rotation of the Cayley vector c: ``R = (I + hat c)(I - hat c)^-1``
    ``= ((1 - c.c) I + 2 c c^T + 2 hat(c)) / (1 + c.c)``; Taylor's notes, "Cayley Transform
    Representation" (seed lines 415-435). (..., 3) -> (..., 3, 3)."""
    c = _check.array(c, "c", (3,))
    cc = np.sum(c * c, axis=-1)[..., None, None]
    outer = c[..., :, None] * c[..., None, :]
    return ((1.0 - cc) * np.eye(3) + 2.0 * outer + 2.0 * hat(c)) / (1.0 + cc)


def compose_cayley(c1, c2):
    """Cayley vector of ``from_cayley(c1) @ from_cayley(c2)``,
    ``c = (c1 + c2 + c1 x c2) / (1 - c1 . c2)``: with ``c = tan(theta/2) n``, the product of
    the quaternions ``(1, c1)``, ``(1, c2)`` (scalar first) divided by its scalar part
    (Rodrigues' composition of rotations). The product is a half turn, and ``c`` infinite, when
    ``c1 . c2 = 1``: raises ``ValueError`` there. (..., 3), (..., 3) -> (..., 3)."""
    c1, c2 = _check.array(c1, "c1", (3,)), _check.array(c2, "c2", (3,))
    den = 1.0 - np.sum(c1 * c2, axis=-1)
    scale = (1.0 + np.sum(c1 * c1, axis=-1)) * (1.0 + np.sum(c2 * c2, axis=-1))
    # 1 - c1.c2 is the scalar part of the (unnormalized) product (1, c1)(1, c2); relative to
    # its norm sqrt(scale) it is cos(theta/2) of the product.
    if np.any(np.abs(den) <= CAYLEY_PI_TOL * np.sqrt(scale)):
        raise ValueError(
            f"c1 . c2 = 1 (within {CAYLEY_PI_TOL:g}): the product is a half turn, whose Cayley "
            f"vector is infinite (shapes {c1.shape}, {c2.shape})")
    return (c1 + c2 + np.cross(c1, c2)) / den[..., None]


# -- powers, angular velocity, Baker-Campbell-Hausdorff (Part II, "The rotation group") --------
def power(R, t, tol=ROTATION_TOL):
    """``R^t = Exp(t Log(R))`` for any real ``t`` (negative too): the rotation about the axis of
    ``R`` by ``t`` times its angle in ``[0, pi]``.

    Gallo (2022) eq. (273) (printed with ``sin |t r|``, right only for ``t >= 0``: the sine is
    odd, ``Exp(t r) = I + sin(t |r|) n^ + (1 - cos(t |r|)) n^2``). ``t`` broadcasts against the
    batch shape of ``R``. (..., 3, 3), (...) -> (..., 3, 3).
    """
    w = log(R, tol)                                  # validates R
    t = _check.array(t, "t", ())
    return exp(t[..., None] * w)


def space_angular_velocity(R, R_dot, tol=ROTATION_TOL):
    """Space (global) angular velocity ``omega^N = vee(R_dot R^T)``; Gallo (2022) eq. (229).
    ``R`` (..., 3, 3) a rotation, ``R_dot`` (..., 3, 3) its time derivative; the product is
    skew-symmetric for a true derivative, and ``vee`` reads its skew part. -> (..., 3)."""
    R = _check.rotation(R, "R", tol)
    return vee(_check.array(R_dot, "R_dot", (3, 3)) @ np.swapaxes(R, -1, -2))


def body_angular_velocity(R, R_dot, tol=ROTATION_TOL):
    """Body (local) angular velocity ``omega^B = vee(R^T R_dot)``; Gallo (2022) eq. (230).
    ``omega^N = R omega^B`` (eq. 301: the adjoint of SO(3) is R). -> (..., 3)."""
    R = _check.rotation(R, "R", tol)
    return vee(np.swapaxes(R, -1, -2) @ _check.array(R_dot, "R_dot", (3, 3)))


def bch(a, b, order=3):
    """Baker-Campbell-Hausdorff series ``Log(Exp(a) Exp(b))`` truncated after ``order``:

        order 1: a + b
        order 2: + 1/2 [a, b]
        order 3: + 1/12 ([a, [a, b]] + [b, [b, a]])

    with the Lie bracket of so(3) the cross product, ``[a, b] = a x b`` (``[a^, b^] = (a x b)^``).
    The dropped terms are of fourth order, ``O(|a| + |b|)^4``. ``a``, ``b`` (..., 3) broadcast.
    Sources: Barfoot and Furgale (2014), Sola et al. (2018); Gallo (2022) uses it implicitly in
    the Jacobians of §5.12.
    """
    return bch_series(_check.array(a, "a", (3,)), _check.array(b, "b", (3,)), order, np.cross)


def bch_series(a, b, order, bracket):
    """The BCH series of :func:`bch` in the Lie algebra whose bracket is ``bracket(x, y)``."""
    if order not in (1, 2, 3):
        raise ValueError(f"bch: order must be 1, 2 or 3, got {order!r}")
    z = a + b
    if order >= 2:
        z = z + 0.5 * bracket(a, b)
    if order >= 3:
        z = z + (bracket(a, bracket(a, b)) + bracket(b, bracket(b, a))) / 12.0
    return z
