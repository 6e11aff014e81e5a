"""Tests of lielib's blocked evaluation (lielib._kernels) and fast argument checks
(lielib._check).

The hot functions cut a batch into blocks and accept arguments by a fast sufficient test,
falling back to the full test; these tests make the blocks tiny so that every path runs.
"""

import numpy as np
import pytest

from lielib import _check, _kernels, quaternion, se3, so3


@pytest.fixture
def tiny_blocks(monkeypatch):
    monkeypatch.setattr(_kernels, "BLOCK", 4)
    monkeypatch.setattr(_kernels, "BLOCK_BYTES", 0)   # blocks of BLOCK // 4 = 1 element


def rotate_ref(q, v):
    return np.einsum("...ij,...j->...i", quaternion.to_matrix(q), v)


def act_ref(T, p):
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


@pytest.mark.parametrize("shape", [(), (0,), (1,), (7,), (2, 3), (3, 1, 2)])
def test_blocks_equal_one_block(shape, rng, monkeypatch):
    w = rng.normal(size=shape + (3,))
    xi = rng.normal(size=shape + (6,))
    q = rng.normal(size=shape + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    v = rng.normal(size=shape + (3,))
    T = se3.exp(xi)
    calls = [lambda: so3.exp(w), lambda: so3.log(so3.exp(w)), lambda: se3.exp(xi),
             lambda: se3.log(T), lambda: se3.compose(T, T), lambda: se3.act(T, v),
             lambda: quaternion.rotate(q, v)]
    whole = [f() for f in calls]
    monkeypatch.setattr(_kernels, "BLOCK", 4)
    monkeypatch.setattr(_kernels, "BLOCK_BYTES", 0)
    for f, ref in zip(calls, whole):
        out = f()
        assert out.shape == ref.shape
        np.testing.assert_array_equal(out, ref)


def test_broadcasting(rng, tiny_blocks):
    T = se3.random(rng, 5)
    p = rng.normal(size=(7, 1, 3))
    np.testing.assert_allclose(se3.act(T, p), act_ref(T, p), atol=1e-14)
    np.testing.assert_allclose(se3.act(T[0], p), act_ref(T[0], p), atol=1e-14)
    np.testing.assert_allclose(se3.act(T, p[0, 0]), act_ref(T, p[0, 0]), atol=1e-14)
    np.testing.assert_allclose(se3.compose(T[None], T[:, None]), T[None] @ T[:, None], atol=1e-14)
    np.testing.assert_allclose(se3.compose(T[0], T), T[0] @ T, atol=1e-14)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    np.testing.assert_allclose(quaternion.rotate(q, p), rotate_ref(q, p), atol=1e-14)
    np.testing.assert_allclose(quaternion.rotate(q[0], p), rotate_ref(q[0], p), atol=1e-14)


def test_non_contiguous_and_integer_input():
    T = se3.random(3, (6, 2))[:, 1]
    np.testing.assert_array_equal(se3.log(T), se3.log(T.copy()))
    w = np.random.default_rng(4).normal(size=(3, 6)).T
    np.testing.assert_array_equal(so3.exp(w), so3.exp(w.copy()))
    np.testing.assert_array_equal(so3.log(np.eye(3, dtype=int)), np.zeros(3))
    np.testing.assert_array_equal(se3.act(np.eye(4).tolist(), [1, 2, 3]), [1.0, 2.0, 3.0])


def test_borderline_tolerance_goes_to_the_full_test(rng, tiny_blocks):
    R = so3.random(rng, 9)
    R[4] *= 1 + 2e-7                  # |R^T R - I| = 4e-7: above the fast threshold, within tol
    T = se3.from_rt(R, rng.normal(size=(9, 3)))
    so3.log(R)
    se3.log(T)
    se3.act(T, np.zeros(3))
    R[6] *= 1 + 1e-5                  # beyond tol, in a later block than the borderline one
    with pytest.raises(ValueError, match=r"R is not a rotation matrix .*shape \(9, 3, 3\)"):
        so3.log(R)
    T[6, :3, :3] = R[6]
    with pytest.raises(ValueError, match=r"T\[\.\.\., :3, :3\] is not a rotation"):
        se3.act(T, np.zeros(3))
    T[6, :3, :3] = so3.random(rng)
    T[8, 3, 0] = 1e-3
    with pytest.raises(ValueError, match="bottom row"):
        se3.compose(T, T)


@pytest.mark.parametrize("func, args, match", [
    (lambda T, p: se3.act(T, p), ("nan_T", "p"), r"T contains NaN"),
    (lambda T, p: se3.act(T, p), ("T", "nan_p"), r"p contains NaN"),
    (lambda T, p: se3.log(T), ("nan_T", "p"), r"T contains NaN"),
    (lambda T, p: se3.compose(T, T), ("nan_T", "p"), r"T1 contains NaN"),
    (lambda T, p: so3.log(T[..., :3, :3]), ("nan_T", "p"), r"R contains NaN"),
    (lambda T, p: so3.exp(p), ("T", "nan_p"), r"w contains NaN"),
    (lambda T, p: quaternion.rotate([1.0, 0, 0, 0], p), ("T", "nan_p"), r"v contains NaN"),
])
def test_nan_in_a_later_block_is_reported(func, args, match, rng, tiny_blocks):
    arrays = {"T": se3.random(rng, 9), "p": rng.normal(size=(9, 3))}
    arrays["nan_T"], arrays["nan_p"] = arrays["T"].copy(), arrays["p"].copy()
    arrays["nan_T"][7, 1, 2] = np.nan
    arrays["nan_p"][7, 0] = np.inf
    with pytest.raises(ValueError, match=match):
        func(*(arrays[a] for a in args))


def test_fast_rotation_test_implies_the_full_one(rng):
    # Perturbations of all sizes around the fast threshold tol/8: whatever the fast test accepts,
    # the full test (max |R^T R - I| <= tol, |det R - 1| <= tol) accepts too.
    tol = 1e-6
    R = so3.random(rng, 20000)
    R = R + rng.normal(size=R.shape) * np.logspace(-9, -5, 20000)[:, None, None]
    S = np.moveaxis(R, 0, -1)
    S = np.concatenate([S, S[:2]])
    E = _check.rotation_bound(S, np.empty((6, len(R))), _kernels.Fresh(len(R)))
    fast = np.abs(E).max(axis=0) <= _check.fast_tol(tol)
    err, det = _check.rotation_error(R)
    assert fast.sum() > 1000 and (~fast).sum() > 1000
    assert ((err <= tol) & (np.abs(det - 1) <= tol))[fast].all()


def test_work_buffers_are_reused_and_nest():
    with _kernels.Work(5) as ws:
        a = ws(3)
        with _kernels.Work(5) as inner:       # a nested Work gets a buffer of its own
            b = inner(3)
            b[...] = 2.0
        a[...] = 1.0
        assert (b == 2.0).all()
        big = ws(10_000)                     # grows; earlier arrays keep their memory
        big[...] = 3.0
        assert (a == 1.0).all() and big.shape == (10_000, 5)
