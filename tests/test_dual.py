"""Dual numbers: ring identities, eps^2 = 0, f(a + eps b) = f(a) + eps b f'(a), bad input."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lielib import dual
from lielib.dual import Dual

finite = st.floats(-10, 10, allow_nan=False)
positive = st.floats(0.1, 10)


def close(x, y, tol=1e-12):
    np.testing.assert_allclose(x.re, y.re, rtol=tol, atol=tol)
    np.testing.assert_allclose(x.du, y.du, rtol=tol, atol=tol)


EPS = Dual(0.0, 1.0)


def test_eps_squared_is_zero():
    close(EPS * EPS, Dual(0.0, 0.0))
    close(EPS**2, Dual(0.0, 0.0))


@given(finite, finite, finite, finite, finite, finite)
def test_ring_identities(a, b, c, d, e, f):
    x, y, z = Dual(a, b), Dual(c, d), Dual(e, f)
    close(x * y, y * x)
    close((x * y) * z, x * (y * z), 1e-9)
    close(x * (y + z), x * y + x * z, 1e-9)
    close(x - x, Dual(0.0, 0.0))
    close(-x + x, Dual(0.0, 0.0))
    close(x * y, Dual(a * c, a * d + b * c))            # Gallo (339)
    close(x + 2.0, Dual(a + 2.0, b))
    close(2.0 - x, Dual(2.0 - a, -b))
    close(3.0 * x, x * 3.0)


@given(finite, finite, positive, finite)
def test_division_inverts_multiplication(a, b, c, d):
    x, y = Dual(a, b), Dual(c, d)
    close((x / y) * y, x, 1e-9)
    close(1.0 / y, Dual(1 / c, -d / c**2))               # Gallo, inverse after (339)
    close(2.0 / y, 2.0 * (1.0 / y))


@given(positive, finite, st.sampled_from([-2.0, -0.5, 0.5, 1.0, 2.0, 3.0]))
def test_real_power(a, b, p):
    x = Dual(a, b)
    close(x**p, Dual(a**p, p * a ** (p - 1) * b), 1e-10)
    if p == 2.0:
        close(x**p, x * x)
    if p == 0.5:
        close(x**p, dual.sqrt(x))


def test_power_zero_and_integer_power_at_zero():
    close(Dual(0.0, 3.0) ** 0, Dual(1.0, 0.0))
    close(Dual(0.0, 3.0) ** 1, Dual(0.0, 3.0))


def _numeric_derivative(f, a, h=1e-6):
    return (f(a + h) - f(a - h)) / (2 * h)


@pytest.mark.parametrize("fd, f, lo, hi", [
    (dual.sin, np.sin, -4, 4),
    (dual.cos, np.cos, -4, 4),
    (dual.tan, np.tan, -1.4, 1.4),
    (dual.exp, np.exp, -3, 3),
    (dual.sqrt, np.sqrt, 0.05, 9),
    (dual.log, np.log, 0.05, 9),
])
def test_functions_match_numeric_derivative(fd, f, lo, hi, rng):
    a = rng.uniform(lo, hi, 200)
    b = rng.normal(size=200)
    y = fd(Dual(a, b))
    np.testing.assert_allclose(y.re, f(a), rtol=1e-14)
    np.testing.assert_allclose(y.du, b * _numeric_derivative(f, a), rtol=1e-6, atol=1e-7)


def test_apply_is_the_taylor_rule(rng):
    a, b = rng.normal(size=(2, 50))
    y = dual.apply(np.sinh, np.cosh, Dual(a, b))
    close(y, Dual(np.sinh(a), b * np.cosh(a)))


def test_half_dual_angle_sine_cosine():
    # Yu et al. eq. (3): sin((theta + eps h)/2) = sin(theta/2) + eps h/2 cos(theta/2), cos alike
    theta, h = 1.1, 0.7
    half = Dual(theta, h) / 2
    close(dual.sin(half), Dual(np.sin(theta / 2), h / 2 * np.cos(theta / 2)))
    close(dual.cos(half), Dual(np.cos(theta / 2), -h / 2 * np.sin(theta / 2)))
    # sin^2 + cos^2 = 1 for dual angles too
    close(dual.sin(half) ** 2 + dual.cos(half) ** 2, Dual(1.0, 0.0))


def test_arctan2_reads_dual_angle_back(rng):
    theta = rng.uniform(-3, 3, 100)
    h = rng.normal(size=100)
    x = Dual(theta, h)
    r = Dual(2.5, 0.3)                       # a dual radius: the angle does not depend on it
    close(dual.arctan2(r * dual.sin(x), r * dual.cos(x)), x, 1e-10)


def test_broadcasting_and_numpy_operands():
    x = Dual(np.arange(3.0) + 1, 1.0)
    assert x.shape == (3,) and x.du.shape == (3,)
    y = np.ones((2, 1)) * x                  # ndarray on the left gives a Dual, not an object array
    assert isinstance(y, Dual) and y.shape == (2, 3)
    z = x + np.array([[1.0], [2.0]])
    assert isinstance(z, Dual) and z.shape == (2, 3)
    assert isinstance(x[1], Dual) and float(x[1].re) == 2.0
    assert x.re.dtype == np.float64


def test_repr_is_readable():
    assert repr(Dual(1.5, 0.25)) == "Dual(1.5, 0.25)"
    assert str(Dual(1.5, -0.25)) == "1.5 - 0.25eps"
    assert "re=" in repr(Dual([1.0, 2.0], 0.0)) and "du=" in repr(Dual([1.0, 2.0], 0.0))
    assert Dual(1.0, 2.0).conjugate().du == -2.0


def test_bad_input():
    with pytest.raises(ValueError, match="divisor: real part is zero"):
        Dual(1.0, 1.0) / Dual(0.0, 1.0)
    with pytest.raises(ValueError, match="real part is zero"):
        1.0 / Dual([1.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="sqrt"):
        dual.sqrt(Dual(0.0, 1.0))
    with pytest.raises(ValueError, match="NaN"):
        Dual(np.nan, 0.0)
    with pytest.raises(ValueError, match="do not broadcast"):
        Dual(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="non-integer power"):
        Dual(-1.0, 1.0) ** 0.5
    with pytest.raises(ValueError, match="arctan2"):
        dual.arctan2(Dual(0.0, 1.0), Dual(0.0, 2.0))
