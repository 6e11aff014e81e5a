"""The rotation group SO(3): rotation matrices and rotation vectors.

Conventions (the book's conventions page states them all):

* a rotation is a (3, 3) matrix ``R`` acting on column vectors, ``p' = R p``;
* the tangent vector is the rotation vector ``w = theta n`` (angle ``theta``, unit axis ``n``),
  ``Exp(w) = expm(hat(w))``, ``Log`` returns the angle in ``[0, pi]``;
* perturbations are right (local) by default: ``plus(R, w) = R Exp(w)``,
  ``minus(X, Y) = Log(X^T Y)``; the left (global) ones carry ``_left``;
* Jacobians follow ``Exp(w + dw) ~ Exp(w) Exp(J_r(w) dw) ~ Exp(J_l(w) dw) Exp(w)``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.

Sources: E. Gallo (2022), sections 5.3 (exp, log), 5.7 (powers, slerp, plus/minus), 5.10 (adjoint),
5.12 and Table 8 (Jacobians) -- ``seeds/002_16dc2a4a14007e59.txt``; R. H. Taylor, lecture notes,
slides on Rodrigues' formula, the exponential and Cayley representations and on renormalizing
a rotation matrix -- ``seeds/001_8e0ee2c104014584.txt``.

Numerics. The Rodrigues coefficients sin(t)/t and (1 - cos t)/t^2 come from the half-angle
tangent ``tan(t/2)`` (no cancellation at any angle, one vectorized transcendental call); below
``TINY_ANGLE`` they equal their limits at 0 to double precision. Every coefficient whose closed
form cancels near ``theta = 0`` is evaluated from its Taylor series below a threshold
(``SERIES_BELOW`` or ``SERIES_BELOW_Q`` in :mod:`lielib.se3`), on the small angles only, and from
the closed form above it; the thresholds are chosen so that both sides are accurate to a few ulp.
``log`` takes the angle from ``atan2(|antisymmetric part|, symmetric part)`` and, when
``cos(theta) < 0`` (``LOG_AXIS_FROM_SYMMETRIC_BELOW_COS``), the axis from the symmetric part
``R + R^T``, so that it stays accurate up to and at ``theta = pi``.

Speed. ``exp``, ``log`` and the rotation checks run block by block on a "structure of arrays"
copy of the batch (:func:`lielib._kernels.blocked`); the ``_*_soa`` functions below are the
same formulas on arrays whose batch axis is last, and :mod:`lielib.se3` builds on them.
"""

from fractions import Fraction
from math import factorial, isfinite

import numpy as np

from . import _check, _kernels

__all__ = [
    "hat", "vee", "exp", "log", "adjoint",
    "jac_right", "jac_left", "jac_right_inv", "jac_left_inv",
    "plus", "minus", "plus_left", "minus_left", "slerp",
    "random", "is_rotation", "renormalize",
    "to_axis_angle", "from_axis_angle", "to_cayley", "from_cayley",
]

#: Tolerance on ``|R^T R - I|`` and ``|det R - 1|`` for arguments that must be rotations.
ROTATION_TOL = 1e-6
#: Below this angle the coefficients (theta-sin)/theta^3 and 1/theta^2 - cot(theta/2)/(2 theta),
#: whose closed forms cancel, come from their Taylor series (tan(theta/2)/theta in ``to_cayley``,
#: whose series converges only for theta < pi: below 0.1).
SERIES_BELOW = 1.0
#: ``log`` takes the axis from the symmetric part of R when cos(theta) is below this.
LOG_AXIS_FROM_SYMMETRIC_BELOW_COS = 0.0
#: ``to_cayley`` refuses angles within this distance of pi (|c| = tan(theta/2) > ~2e9).
CAYLEY_PI_TOL = 1e-9
#: Below this angle sin(t)/t = 1, (1 - cos t)/t^2 = 1/2 and tan(t/2)/t = 1/2 in double precision
#: (the next terms, t^2/6, t^2/24 and t^2/24, are below half an ulp), so the half-angle forms are
#: evaluated at TINY_ANGLE instead of at t, which also removes the 0/0 at t = 0.
TINY_ANGLE = 1e-8

_I3 = np.eye(3)

# Even Bernoulli numbers B_2, B_4, ..., B_24 (exact), for the cot and tan series.
_B2N = [Fraction(1, 6), Fraction(-1, 30), Fraction(1, 42), Fraction(-1, 30), Fraction(5, 66),
        Fraction(-691, 2730), Fraction(7, 6), Fraction(-3617, 510), Fraction(43867, 798),
        Fraction(-174611, 330), Fraction(854513, 138), Fraction(-236364091, 2730)]


def _coefficients(term, n):
    return tuple(float(term(k)) for k in range(n))


# Taylor coefficients in powers of theta^2; 12-14 terms leave a truncation error below 1e-18
# at the thresholds (the cot series converges for theta < 2 pi, the others everywhere).
# (t - sin t) / t^3:
_T_MINUS_SIN = _coefficients(lambda k: Fraction((-1) ** k, factorial(2 * k + 3)), 12)
# 1/t^2 - cot(t/2)/(2t) = sum_{n>=1} (-1)^(n+1) B_2n t^(2n-2) / (2n)!
_INV_COT = _coefficients(lambda k: (-1) ** k * _B2N[k] / factorial(2 * k + 2), 12)
# tan(t/2)/t = sum_{n>=1} (-1)^(n-1) 2 (2^2n - 1) B_2n t^(2n-2) / (2n)!  (converges for t < pi)
_TAN_HALF_OVER = _coefficients(
    lambda k: (-1) ** k * 2 * (2 ** (2 * k + 2) - 1) * _B2N[k] / factorial(2 * k + 2), 12)


def _series(theta2, coeffs, out=None):
    """Horner evaluation of sum_k coeffs[k] theta2^k (into ``out`` when given)."""
    if out is None:
        out = np.empty_like(theta2)
    out.fill(coeffs[-1])
    for c in coeffs[-2::-1]:
        out *= theta2
        out += c
    return out


def _work(ws, x):
    # The Work of a block kernel, or fresh arrays shaped like x outside blocks.
    return _kernels.Fresh(np.shape(x)) if ws is None else ws


def _flags(ws, like):
    # A boolean work array shaped like `like` (the batch shape of ws).
    return ws().view(bool).reshape(-1)[:like.size].reshape(like.shape)


def _coefficient(theta, coeffs, closed_form, ws=None, below=SERIES_BELOW):
    """A coefficient from ``closed_form(t, out)`` (which writes into ``out`` and may overwrite
    ``t``) for ``theta >= below`` and from its Taylor series ``coeffs`` in ``theta^2`` below.

    The closed form runs on all angles (at ``below`` for the small ones: no 0/0) and the series
    on the small ones only, so that a batch without small angles pays one comparison for it.
    """
    if np.ndim(theta) == 0:
        return _coefficient(np.reshape(theta, 1), coeffs, closed_form, None, below)[0]
    ws = _work(ws, theta)
    t = np.maximum(theta, below, out=ws())
    out = closed_form(t, ws())
    small = np.less(theta, below, out=_flags(ws, theta))
    k = np.count_nonzero(small)
    if k:
        t2 = np.compress(small.reshape(-1), theta.reshape(-1), out=t.reshape(-1)[:k])
        t2 *= t2
        out[small] = _series(t2, coeffs, out=ws().reshape(-1)[:k])
    return out


def _rodrigues_coefficients(theta2, ws=None):
    """``(sin t / t, (1 - cos t) / t^2)`` at ``t = sqrt(theta2)``, from ``tau = tan(t/2)``:
    ``sin t / t = 2 tau / (t (1 + tau^2))`` and ``(1 - cos t) / t^2 = (tau / t) (sin t / t)``.
    """
    if np.ndim(theta2) == 0:
        a, b = _rodrigues_coefficients(np.reshape(theta2, 1))
        return a[0], b[0]
    ws = _work(ws, theta2)
    t = np.sqrt(theta2, out=ws())
    np.maximum(t, TINY_ANGLE, out=t)
    tau = np.multiply(t, 0.5, out=ws())
    np.tan(tau, out=tau)
    k = np.divide(tau, t, out=t)                  # tan(t/2) / t
    a = np.multiply(tau, tau, out=tau)
    a += 1.0
    np.divide(2.0, a, out=a)                      # 2 cos^2(t/2)
    a *= k                                        # sin t / t
    return a, np.multiply(k, a, out=k)


def _t_minus_sin_over(theta, sin_over, ws=None):
    # (t - sin t)/t^3 = (1 - sin(t)/t)/t^2, with sin(t)/t at theta (from _rodrigues_coefficients).
    def closed(t, out):
        np.subtract(1.0, sin_over, out=out)
        out /= np.square(t, out=t)
        return out
    return _coefficient(theta, _T_MINUS_SIN, closed, ws)


def _inv_cot_coefficient(theta, ws=None):
    # (1 - (t/2) cot(t/2))/t^2 with cot(t/2) = 1/tan(t/2): accurate up to and at pi, unlike
    # (1 + cos t)/sin t.
    def closed(t, out):
        np.multiply(t, 0.5, out=out)
        np.tan(out, out=out)
        np.divide(t, out, out=out)                # t / tan(t/2)
        np.multiply(out, -0.5, out=out)
        out += 1.0
        out /= np.square(t, out=t)
        return out
    return _coefficient(theta, _INV_COT, closed, ws)


# ---------------------------------------------------------------------------------------------
# Lie algebra


def hat(w):
    """Skew-symmetric matrix of ``w``: ``hat(w) v = w x v``. (..., 3) -> (..., 3, 3).

    Gallo (2022), section 5.3, the hat operator; Taylor, "Matrix representation of cross
    product operator".
    """
    w = _check.array(w, "w", (3,))
    W = np.zeros(w.shape[:-1] + (3, 3))
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    W[..., 0, 1], W[..., 0, 2] = -z, y
    W[..., 1, 0], W[..., 1, 2] = z, -x
    W[..., 2, 0], W[..., 2, 1] = -y, x
    return W


def vee(W, tol=None):
    """Vector of the skew-symmetric part of ``W``: inverse of :func:`hat`. (..., 3, 3) -> (..., 3).

    Returns ``vee((W - W^T) / 2)``, which reads the entries of a skew-symmetric matrix and is the
    least-squares inverse of ``hat`` for any other. With ``tol`` given, raises ``ValueError`` when
    ``max |W + W^T| > tol``; by default the symmetric part is ignored without a check.
    """
    W = _check.array(W, "W", (3, 3))
    if tol is not None:
        sym = np.abs(W + np.swapaxes(W, -1, -2)).max(initial=0.0)
        if sym > tol:
            raise ValueError(f"W is not skew-symmetric (max |W + W^T| = {sym:.3g}, "
                             f"tol {tol:g}; shape {W.shape})")
    return 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2],
                           W[..., 0, 2] - W[..., 2, 0],
                           W[..., 1, 0] - W[..., 0, 1]], axis=-1)


# ---------------------------------------------------------------------------------------------
# Exponential and logarithm


def exp(w):
    """Rodrigues' formula ``Exp(w) = I + (sin t/t) hat(w) + ((1 - cos t)/t^2) hat(w)^2``, t = |w|.

    Gallo (2022) eq. (237); Taylor, "Exponential representation". (..., 3) -> (..., 3, 3).
    """
    w = np.asarray(w, dtype=np.float64)

    def block(wb, out, check, ws):
        W = _kernels.soa(wb, 1, ws)
        theta2 = _kernels.norm2(W, ws)
        if check and not isfinite(np.add.reduce(theta2)):  # NaN or inf in w (or an overflow)
            return False
        np.copyto(out.reshape(-1, 9), _exp_soa(W, theta2, ws).T)
        return True

    return _kernels.blocked(block, (w,), ((3,),), (3, 3), lambda: _check.array(w, "w", (3,)))


def _exp_soa(w, theta2, ws, coefficients=None):
    """Rodrigues' formula on columns: ``w`` (>= 3, m) rotation vectors (rows 0-2), ``theta2``
    their squared norms -> (9, m) with row ``3 i + j`` holding ``R_ij``.

    Written as ``cos(t) I + ((1 - cos t)/t^2) w w^T + (sin t/t) hat(w)`` (``hat(w)^2 =
    w w^T - t^2 I``). ``coefficients``: ``_rodrigues_coefficients(theta2)`` when already known.
    """
    a, b = _rodrigues_coefficients(theta2, ws) if coefficients is None else coefficients
    w = w[:3]
    R = ws(9)
    bw = np.multiply(b, w, out=ws(3))
    np.multiply(bw[:, None], w[None, :], out=R.reshape((3, 3) + R.shape[1:]))   # b w_i w_j
    cos = np.multiply(b, theta2, out=bw[0])
    np.subtract(1.0, cos, out=cos)
    R[0::4] += cos
    aw = np.multiply(a, w, out=bw)                                        # a (x, y, z)
    R[1:6:4] -= aw[2::-2]                                                 # R01 -= a z, R12 -= a x
    R[3:8:4] += aw[2::-2]                                                 # R10 += a z, R21 += a x
    R[2] += aw[1]
    R[6] -= aw[1]
    return R


def log(R, tol=ROTATION_TOL):
    """Rotation vector ``w = theta n`` with ``Exp(w) = R`` and ``theta`` in ``[0, pi]``.

    Gallo (2022) eq. (238) prints ``theta = arccos((tr R - 1) / 2)``,
    ``w = theta / (2 sin theta) vee(R - R^T)``; both lose accuracy (near 0 and near pi), so
    here ``theta = atan2(|a|, (tr R - 1) / 2)`` with ``a = vee(R - R^T) / 2 = sin(theta) n``, and

    * for ``cos(theta) >= 0``: ``w = (theta / |a|) a``, i.e. ``theta / sin(theta)`` with the sine
      that ``theta`` was computed from (both are accurate to a few ulp down to 0; w = 0 at a = 0);
    * for ``cos(theta) < 0``: ``n`` from the symmetric part, ``(R + R^T)/2 - cos(theta) I =
      (1 - cos theta) n n^T`` (its column of largest diagonal entry, normalized), signed so that
      ``n . a >= 0``. At ``theta = pi`` exactly (``n . a == 0``) both signs are logarithms; the
      one returned has a positive component along the axis of largest ``|n_i|``.

    ``R`` must be a rotation within ``tol``. (..., 3, 3) -> (..., 3).
    """
    R = np.asarray(R, dtype=np.float64)

    def block(Rb, out, check, ws):
        S = _kernels.soa(Rb, 2, ws, cyclic=0)
        if check and not _check.rotation_accepts(S, tol, ws):
            return False
        _log_soa(S, ws, out=out.T)
        return True

    return _kernels.blocked(block, (R,), ((3, 3),), (3,),
                          lambda: _check.rotation_exact(R, "R", tol))


def _log_soa(S, ws, out=None):
    """:func:`log` on columns: ``S`` (>= 3, >= 3, m) with ``S[i, j] = R_ij`` -> ``(w, theta)``,
    ``w`` (3, m) (written into ``out`` when given) and the angles ``theta`` (m,)."""
    a = ws(3)
    np.subtract(S[2, 1], S[1, 2], out=a[0])
    np.subtract(S[0, 2], S[2, 0], out=a[1])
    np.subtract(S[1, 0], S[0, 1], out=a[2])
    a *= 0.5                                                 # sin(theta) n
    s = _kernels.norm2(a, ws)
    np.sqrt(s, out=s)
    c = np.add(S[0, 0], S[1, 1], out=ws())
    c += S[2, 2]
    c -= 1.0
    c *= 0.5                                                 # cos(theta)
    theta = np.arctan2(s, c, out=ws())

    # Symmetric part minus cos(theta) I: (1 - cos theta) n n^T; its column j with the largest
    # diagonal entry (the first such, as argmax) is (1 - cos theta) n_j n with n_j^2 >= 1/3.
    sym = np.add(S[:3, :3], S[:3, :3].swapaxes(0, 1), out=ws(3, 3))
    sym *= 0.5
    d = sym.reshape((9,) + sym.shape[2:])[0::4]
    d -= c
    first = np.greater_equal(d[0], d[1], out=_flags(ws, c))
    first &= np.greater_equal(d[0], d[2], out=_flags(ws, c))
    col = ws(3)
    np.copyto(col, sym[:, 2])
    np.copyto(col, sym[:, 1], where=np.greater_equal(d[1], d[2], out=_flags(ws, c)))
    np.copyto(col, sym[:, 0], where=first)
    # In the cos < 0 branch |col| >= (1 - cos) / sqrt(3) > 0.57; elsewhere only guard 0/0.
    scale = _kernels.norm2(col, ws)
    np.sqrt(scale, out=scale)
    np.maximum(scale, 1e-300, out=scale)
    np.divide(theta, scale, out=scale)
    np.negative(scale, out=scale, where=np.less(_kernels.dot(col, a, ws), 0.0, out=_flags(ws, c)))
    # theta / sin(theta) = theta / |a| for cos >= 0 (no 0/0: theta = 0 where |a| = 0 there).
    np.maximum(s, 1e-300, out=s)
    ratio = np.divide(theta, s, out=s)
    far = np.less(c, LOG_AXIS_FROM_SYMMETRIC_BELOW_COS, out=_flags(ws, c))
    np.copyto(ratio, scale, where=far)
    np.copyto(a, col, where=far)
    return np.multiply(a, ratio, out=ws(3) if out is None else out), theta


def adjoint(R, tol=ROTATION_TOL):
    """Adjoint matrix of SO(3): ``Ad_R = R``, since ``R hat(w) R^T = hat(R w)``.

    Gallo (2022) eqs. (300)-(301). ``R`` is validated and returned as a new array.
    """
    return np.array(_check.rotation(R, "R", tol))


# ---------------------------------------------------------------------------------------------
# Jacobians of Exp


def jac_right(w):
    """Right Jacobian ``J_r(w) = I - ((1 - cos t)/t^2) hat(w) + ((t - sin t)/t^3) hat(w)^2``.

    ``Exp(w + dw) ~ Exp(w) Exp(J_r(w) dw)``; ``J_r(w) = J_l(-w) = J_l(w)^T``.
    Gallo (2022) Table 8. (..., 3) -> (..., 3, 3).
    """
    return _jac(w, -1.0)


def jac_left(w):
    """Left Jacobian ``J_l(w) = I + ((1 - cos t)/t^2) hat(w) + ((t - sin t)/t^3) hat(w)^2``.

    ``Exp(w + dw) ~ Exp(J_l(w) dw) Exp(w)``; also the ``V`` of the SE(3) exponential.
    Gallo (2022) Table 8. (..., 3) -> (..., 3, 3).
    """
    return _jac(w, 1.0)


def jac_right_inv(w):
    """Inverse right Jacobian ``J_r^-1(w) = I + hat(w)/2 + (1/t^2 - cot(t/2)/(2t)) hat(w)^2``.

    Gallo (2022) Table 8 prints the coefficient as ``1/t^2 - (1 + cos t)/(2 t sin t)``, equal
    but 0/0 at pi; ``cot(t/2)`` is finite there. Singular at t = 2 pi. (..., 3) -> (..., 3, 3).
    """
    return _jac_inv(w, 1.0)


def jac_left_inv(w):
    """Inverse left Jacobian ``J_l^-1(w) = I - hat(w)/2 + (1/t^2 - cot(t/2)/(2t)) hat(w)^2``.

    Gallo (2022) Table 8 (coefficient rewritten with cot, see :func:`jac_right_inv`).
    """
    return _jac_inv(w, -1.0)


def _jac(w, side):
    w = _check.array(w, "w", (3,))
    theta2 = np.einsum("...i,...i->...", w, w)
    W = hat(w)
    a, b = _rodrigues_coefficients(theta2)
    c = _t_minus_sin_over(np.sqrt(theta2), a)[..., None, None]
    return _I3 + side * b[..., None, None] * W + c * (W @ W)


def _jac_inv(w, side):
    w = _check.array(w, "w", (3,))
    theta = np.linalg.norm(w, axis=-1)
    W = hat(w)
    d = _inv_cot_coefficient(theta)[..., None, None]
    return _I3 + side * 0.5 * W + d * (W @ W)


# ---------------------------------------------------------------------------------------------
# Plus, minus, interpolation


def plus(R, w, tol=ROTATION_TOL):
    """Right (local) plus ``R (+) w = R Exp(w)``. Gallo (2022) eq. (280)."""
    R = _check.rotation(R, "R", tol)
    return R @ exp(w)


def minus(X, Y, tol=ROTATION_TOL):
    """Right (local) minus ``Y (-) X = Log(X^T Y)``, the step at ``X`` that reaches ``Y``.

    ``plus(X, minus(X, Y)) == Y``. Gallo (2022) eq. (284) (there written ``R~ (-) R``).
    """
    X = _check.rotation(X, "X", tol)
    Y = _check.rotation(Y, "Y", tol)
    return log(np.swapaxes(X, -1, -2) @ Y, tol=2.0 * tol)


def plus_left(R, w, tol=ROTATION_TOL):
    """Left (global) plus ``w [+] R = Exp(w) R``. Gallo (2022) eq. (282)."""
    R = _check.rotation(R, "R", tol)
    return exp(w) @ R


def minus_left(X, Y, tol=ROTATION_TOL):
    """Left (global) minus ``Y [-] X = Log(Y X^T)``; ``plus_left(X, minus_left(X, Y)) == Y``.

    Gallo (2022) eq. (286).
    """
    X = _check.rotation(X, "X", tol)
    Y = _check.rotation(Y, "Y", tol)
    return log(Y @ np.swapaxes(X, -1, -2), tol=2.0 * tol)


def slerp(R0, R1, t, tol=ROTATION_TOL):
    """Spherical linear interpolation ``R(t) = R0 Exp(t Log(R0^T R1))``.

    Constant angular velocity about a fixed axis, ``R(0) = R0``, ``R(1) = R1``; through the
    shorter arc (``Log`` angle <= pi). ``t`` is a scalar or an array broadcasting against the
    batch shape of ``R0`` and ``R1``. Gallo (2022) eq. (279).
    """
    R0, R1 = _check.rotation(R0, "R0", tol), _check.rotation(R1, "R1", tol)
    t = _check.array(t, "t", ())
    w = minus(R0, R1, tol)
    return R0 @ exp(t[..., None] * w)


# ---------------------------------------------------------------------------------------------
# Sampling, checking, projecting


def random(rng=None, size=()):
    """Haar-uniform random rotations of batch shape ``size`` (an int or a tuple).

    ``rng`` is a ``numpy.random.Generator``, an int seed or None (``np.random.default_rng(rng)``).
    A normalized standard Gaussian 4-vector is a uniform unit quaternion, whose rotation matrix
    is Haar distributed.
    """
    rng = np.random.default_rng(rng)
    size = (size,) if np.isscalar(size) else tuple(size)
    q = rng.standard_normal(size + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return _matrix_from_unit_quaternion(q)


def _matrix_from_unit_quaternion(q):
    # Scalar first (w, x, y, z), Hamilton; private so that this module imports nothing else.
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def is_rotation(R, tol=1e-9):
    """Boolean array: ``max |R^T R - I| <= tol`` and ``|det R - 1| <= tol``, entries finite.

    Never raises on a matrix that is not a rotation (NaN gives False); raises ``ValueError``
    only when the trailing shape is not (3, 3).
    """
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
        b = np.cross(rz, a)
        cols = [a, b, rz]
        norms = [np.linalg.norm(v, axis=-1, keepdims=True) for v in cols]
        if any(np.any(nv <= 1e-12 * np.maximum(1.0, np.abs(R).max())) for nv in norms):
            raise ValueError(
                f"R cannot be renormalized by the cross-product method: its columns y and z "
                f"are (nearly) parallel or zero (shape {R.shape})")
        return np.stack([v / nv for v, nv in zip(cols, norms)], axis=-1)
    raise ValueError(f"method must be 'svd' or 'cross', got {method!r}")


# ---------------------------------------------------------------------------------------------
# Other parameterizations


def to_axis_angle(R, tol=ROTATION_TOL):
    """Unit axis (..., 3) and angle (...) in ``[0, pi]`` with ``R = Rot(axis, angle)``.

    From :func:`log`. At angle 0 the axis is undefined; ``(1, 0, 0)`` is returned. At angle pi
    the sign of the axis follows :func:`log`.
    """
    w = log(R, tol)
    angle = np.linalg.norm(w, axis=-1)
    zero = angle == 0.0
    axis = np.where(zero[..., None], np.array([1.0, 0.0, 0.0]),
                    w / np.where(zero, 1.0, angle)[..., None])
    return axis, angle


def from_axis_angle(axis, angle, tol=1e-6):
    """``Rot(axis, angle) = cos(a) I + sin(a) hat(n) + (1 - cos a) n n^T``.

    Taylor's notes, "Rodrigues' Formula (1840)" (seed lines 373-385); ``axis`` (..., 3) must be
    unit within ``tol``, ``angle`` (...) broadcasts against it.
    """
    axis = _check.unit(axis, "axis", 3, tol)
    angle = _check.array(angle, "angle", ())
    return exp(axis * angle[..., None])


def to_cayley(R, tol=ROTATION_TOL, pi_tol=CAYLEY_PI_TOL):
    """Cayley / Rodrigues (Gibbs) vector ``c = tan(theta/2) n``.

    Taylor's notes, "Cayley Transform Representation" (seed lines 415-435), use this form:
    ``a = tan(theta/2) n``, ``skew(a) = (R - I)(I + R)^-1``, equivalently
    ``c = vee(R - R^T) / (1 + tr R)``. Computed here from the robust :func:`log`,
    ``c = (tan(theta/2)/theta) w``. Raises ``ValueError`` when ``theta > pi - pi_tol``, where c
    is infinite. (..., 3, 3) -> (..., 3).
    """
    w = log(R, tol)
    theta = np.linalg.norm(w, axis=-1)
    if np.any(theta > np.pi - pi_tol):
        raise ValueError(
            f"R has a rotation angle within {pi_tol:g} of pi (max angle {np.max(theta):.17g}; "
            f"shape {np.shape(R)}): its Cayley vector tan(theta/2) n is infinite")
    k = _coefficient(theta, _TAN_HALF_OVER, lambda t, out: np.divide(np.tan(0.5 * t), t, out=out),
                     below=0.1)
    return k[..., None] * w


def from_cayley(c):
    """Rotation of the Cayley vector c: ``R = (I + hat c)(I - hat c)^-1``
    ``= ((1 - c.c) I + 2 c c^T + 2 hat(c)) / (1 + c.c)``.

    Taylor's notes, "Cayley Transform Representation" (seed lines 415-435). (..., 3) -> (..., 3, 3).
    """
    c = _check.array(c, "c", (3,))
    cc = np.sum(c * c, axis=-1)[..., None, None]
    outer = c[..., :, None] * c[..., None, :]
    return ((1.0 - cc) * _I3 + 2.0 * outer + 2.0 * hat(c)) / (1.0 + cc)


# ---------------------------------------------------------------------------------------------
# Composition in Cayley (Gibbs / Rodrigues) parameters (appended for Part I; plain numpy)


__all__ += ["compose_cayley"]


def compose_cayley(c1, c2):
    """Cayley vector of ``from_cayley(c1) @ from_cayley(c2)``:
    ``c = (c1 + c2 + c1 x c2) / (1 - c1 . c2)``.

    With ``c = tan(theta/2) n`` this is the quaternion product divided by its scalar part
    (Rodrigues' composition of rotations). The product is a half turn, and ``c`` infinite,
    when ``c1 . c2 = 1``: raises ``ValueError`` there. (..., 3), (..., 3) -> (..., 3).
    """
    c1 = _check.array(c1, "c1", (3,))
    c2 = _check.array(c2, "c2", (3,))
    den = 1.0 - np.sum(c1 * c2, axis=-1)
    scale = (1.0 + np.sum(c1 * c1, axis=-1)) * (1.0 + np.sum(c2 * c2, axis=-1))
    # 1 - c1.c2 is the scalar part of the (unnormalized) product (1, c1)(1, c2); relative to
    # its norm sqrt(scale) it is cos(theta/2) of the product.
    if np.any(np.abs(den) <= CAYLEY_PI_TOL * np.sqrt(scale)):
        raise ValueError(
            f"c1 . c2 = 1 (within {CAYLEY_PI_TOL:g}): the product is a half turn, whose Cayley "
            f"vector is infinite (shapes {c1.shape}, {c2.shape})")
    return (c1 + c2 + np.cross(c1, c2)) / den[..., None]
