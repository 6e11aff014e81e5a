"""Inputs for numeric checks: random ones, and ones at and near the singular points.

Every function returns a dict ``label -> tuple of arrays`` with a leading batch dimension, the
shape :func:`lielib.symbolic.check.agree` takes. Seeded: the same call gives the same inputs.
"""

import numpy as np

__all__ = ["unit_vectors", "axis_angle_cases", "rotation_vector_cases", "vector_cases",
           "NEAR_SINGULAR_ANGLES"]

#: Angles where closed forms of SO(3) are 0/0 (near 0) or lose their axis (near pi).
NEAR_SINGULAR_ANGLES = (1e-9, 1e-5, 1e-3, np.pi - 1e-6)


def unit_vectors(rng, n):
    """``n`` uniformly distributed unit 3-vectors, shape (n, 3)."""
    rng = np.random.default_rng(rng)
    g = rng.standard_normal((n, 3))
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def _label(angle):
    if abs(angle - np.pi) < 1e-3:
        return f"θ = π − {np.pi - angle:.0e}"
    return f"θ = {angle:.0e}"


def axis_angle_cases(rng=0, n=24, angles=NEAR_SINGULAR_ANGLES, max_angle=np.pi):
    """``{label: (axes (n, 3), angles (n,))}``: random angles in (0, max_angle), then each fixed angle."""
    rng = np.random.default_rng(rng)
    cases = {f"random θ in (0, {'π' if max_angle == np.pi else f'{max_angle:g}'})":
             (unit_vectors(rng, n), rng.uniform(0.0, max_angle, n))}
    for a in angles:
        cases[_label(a)] = (unit_vectors(rng, n), np.full(n, float(a)))
    return cases


def rotation_vector_cases(rng=0, n=24, angles=NEAR_SINGULAR_ANGLES, max_angle=np.pi):
    """``{label: (w (n, 3),)}`` with ``w = theta n``, the same angles as :func:`axis_angle_cases`."""
    return {k: (axes * th[:, None],)
            for k, (axes, th) in axis_angle_cases(rng, n, angles, max_angle).items()}


def vector_cases(rng=0, n=24, norms=(1e-9, 1e-5, 1.0, 1e6)):
    """``{label: (v (n, 3),)}``: standard Gaussian vectors, then random directions of fixed norms."""
    rng = np.random.default_rng(rng)
    cases = {"random (Gaussian)": (rng.standard_normal((n, 3)),)}
    for r in norms:
        cases[f"|v| = {r:.0e}"] = (unit_vectors(rng, n) * r,)
    return cases
