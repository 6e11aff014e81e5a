"""Small numeric helpers shared by the group tests."""

import numpy as np


def to_np(M):
    """An mpmath matrix as a float64 array."""
    return np.array(M.tolist(), dtype=np.float64)


def assert_close(actual, ref, rtol=1e-12, atol=1e-15):
    np.testing.assert_allclose(actual, ref, rtol=rtol, atol=atol)


def central_difference(f, x, h=1e-6):
    """The Jacobian of f at x by central differences, one column per coordinate of x."""
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.stack(cols, axis=-1)
