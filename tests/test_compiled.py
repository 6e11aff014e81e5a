"""Tests of the compiled numeric core (lielib._compiled): batching, validation of large batches,
and the on-disk cache of compiled formulas (fresh copy, reuse, never stale after an edit)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lielib
from lielib import _compiled, dualquat, quaternion, se3, so3

from tests.numeric import assert_close

EPS = np.finfo(float).eps


def rotate_ref(q, v):
    return np.einsum("...ij,...j->...i", quaternion.to_matrix(q), v)


def act_ref(T, p):
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


def test_broadcasting(rng):
    T = se3.random(rng, 5)
    p = rng.normal(size=(7, 1, 3))
    assert_close(se3.act(T, p), act_ref(T, p), atol=1e-14)
    assert_close(se3.act(T[0], p), act_ref(T[0], p), atol=1e-14)
    assert_close(se3.act(T, p[0, 0]), act_ref(T, p[0, 0]), atol=1e-14)
    assert se3.compose(T[None], T[:, None]).shape == (5, 5, 4, 4)
    assert_close(se3.compose(T[None], T[:, None]), T[None] @ T[:, None], atol=1e-14)
    assert_close(se3.compose(T[0], T), T[0] @ T, atol=1e-14)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    assert_close(quaternion.rotate(q, p), rotate_ref(q, p), atol=1e-14)
    assert_close(quaternion.rotate(q[0], p), rotate_ref(q[0], p), atol=1e-14)
    assert quaternion.multiply(q[:, None], q[None]).shape == (5, 5, 4)
    dq = dualquat.from_matrix(T)
    assert dualquat.multiply(dq[0], dq).shape == (5, 8)
    # a scalar core (the side of a Jacobian) broadcasts like any other argument
    assert so3.jac_left(rng.normal(size=(2, 3, 3))).shape == (2, 3, 3, 3)


@pytest.mark.parametrize("shape", [(), (0,), (1,), (7,), (2, 3), (3, 1, 2)])
def test_batched_equals_elementwise(shape, rng):
    w = rng.normal(size=shape + (3,))
    xi = rng.normal(size=shape + (6,))
    T = se3.exp(xi)
    for f, x in [(so3.exp, w), (so3.log, so3.exp(w)), (se3.exp, xi), (se3.log, T)]:
        out = f(x)
        flat = x.reshape((-1,) + x.shape[len(shape):])
        ref = np.array([f(e) for e in flat]).reshape(out.shape)
        # the same compiled formula, element by element: equal to the rounding of the
        # vectorized loop (a few units in the last place at most)
        assert_close(out, ref, rtol=4 * EPS, atol=4 * EPS)


def test_non_contiguous_and_integer_input():
    T = se3.random(3, (6, 2))[:, 1]
    assert_close(se3.log(T), se3.log(T.copy()), rtol=4 * EPS, atol=4 * EPS)
    w = np.random.default_rng(4).normal(size=(3, 6)).T
    assert_close(so3.exp(w), so3.exp(w.copy()), rtol=4 * EPS, atol=4 * EPS)
    assert_close(so3.log(np.eye(3, dtype=int)), np.zeros(3), rtol=0, atol=4 * EPS)
    assert_close(se3.act(np.eye(4).tolist(), [1, 2, 3]), [1.0, 2.0, 3.0], rtol=4 * EPS, atol=0)


def test_a_loop_is_compiled_for_one_array_layout(rng):
    # views with other strides and broadcast (stride 0) inputs reach the loop as C arrays, so
    # it never compiles (nor caches) a second version of itself for them
    a = rng.normal(size=(4, 6))
    views = [(a[:, :3], a[:, 3:]), (a[:, ::2], a[0, :3]), (a.T[:3].T, np.ones(3))]
    adder = _compiled.Batched(_add, "(3),(3)->(3)")
    for x, y in views:
        assert_close(adder(x, y), x + y, rtol=EPS, atol=0)
    assert len(adder.loop.signatures) == 1, adder.loop.signatures


def _add(x, y, out):
    for i in range(3):
        out[i] = x[i] + y[i]


def test_empty_batches():
    assert se3.compose(np.zeros((0, 4, 4)), np.eye(4)).shape == (0, 4, 4)
    assert se3.act(np.zeros((0, 4, 4)), np.zeros(3)).shape == (0, 3)
    assert quaternion.rotate(np.zeros((0, 4)), np.zeros((0, 3))).shape == (0, 3)
    assert dualquat.multiply(np.zeros((0, 8)), np.zeros(8)).shape == (0, 8)


def test_tolerance_is_decided_for_every_element(rng):
    R = so3.random(rng, 9)
    R[4] *= 1 + 2e-7                  # |R^T R - I| = 4e-7: within the tolerance 1e-6
    T = se3.from_rt(R, rng.normal(size=(9, 3)))
    so3.log(R)
    se3.log(T)
    se3.act(T, np.zeros(3))
    R[6] *= 1 + 1e-5                  # beyond it, after the borderline one
    with pytest.raises(ValueError, match=r"R is not a rotation matrix .*shape \(9, 3, 3\)"):
        so3.log(R)
    T[6, :3, :3] = R[6]
    with pytest.raises(ValueError, match=r"T\[\.\.\., :3, :3\] is not a rotation"):
        se3.act(T, np.zeros(3))
    T[6, :3, :3] = so3.random(rng)
    T[8, 3, 0] = 1e-3
    with pytest.raises(ValueError, match="bottom row"):
        se3.compose(T, T)
    with pytest.raises(ValueError, match="det = -1"):
        so3.log(np.diag([1.0, 1.0, -1.0]) @ R[:3])


@pytest.mark.parametrize("func, args, match", [
    (lambda T, p: se3.act(T, p), ("nan_T", "p"), r"T contains NaN"),
    (lambda T, p: se3.act(T, p), ("T", "nan_p"), r"p contains NaN"),
    (lambda T, p: se3.log(T), ("nan_T", "p"), r"T contains NaN"),
    (lambda T, p: se3.compose(T, T), ("nan_T", "p"), r"T1 contains NaN"),
    (lambda T, p: so3.log(T[..., :3, :3]), ("nan_T", "p"), r"R contains NaN"),
    (lambda T, p: so3.exp(p), ("T", "nan_p"), r"w contains NaN"),
    (lambda T, p: quaternion.rotate([1.0, 0, 0, 0], p), ("T", "nan_p"), r"v contains NaN"),
])
def test_nan_anywhere_in_a_batch_is_reported(func, args, match, rng):
    arrays = {"T": se3.random(rng, 9), "p": rng.normal(size=(9, 3))}
    arrays["nan_T"], arrays["nan_p"] = arrays["T"].copy(), arrays["p"].copy()
    arrays["nan_T"][7, 1, 2] = np.nan
    arrays["nan_p"][7, 0] = np.inf
    with pytest.raises(ValueError, match=match):
        func(*(arrays[a] for a in args))


def test_layouts_parse():
    assert _compiled._layout("(3),()->(3,3)") == ([(3,), ()], (3, 3))
    assert _compiled._layout("(4, 4),(3)->(3)") == ([(4, 4), (3,)], (3,))


# ---------------------------------------------------------------------------------------------
# The cache of compiled formulas


def test_cache_directory_choice(tmp_path, monkeypatch):
    # The package directory when writable; else NUMBA_CACHE_DIR; else the temporary directory.
    assert _compiled.CACHE_DIR.name == f"numba-{_compiled.sources_digest()}"
    monkeypatch.setattr(_compiled, "_writable", lambda d: False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert _compiled._cache_dir() == tmp_path / f"lielib-{_compiled.sources_digest()}"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert _compiled._cache_dir().parent.parent == Path(__import__("tempfile").gettempdir())


# se3.exp, so3.exp and quaternion.exp: three formulas whose loops share one code object (one
# input each) and are told apart in numba's cache by their qualnames only.
XI = [0.3, -0.2, 0.1, 0.4, 0.5, -0.6]
RUN = f"""
import numpy as np
from lielib import _compiled, quaternion, se3, so3
xi = np.array({XI})
print(repr(float(se3.exp(xi)[0, 3])), repr(float(so3.exp(xi[3:])[0, 1])),
      repr(float(quaternion.exp(xi[3:])[1])))
print(_compiled.CACHE_DIR)
"""


def _values():
    xi = np.array(XI)
    return (float(se3.exp(xi)[0, 3]), float(so3.exp(xi[3:])[0, 1]),
            float(quaternion.exp(xi[3:])[1]))


def _run(copy):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(copy)
    out = subprocess.run([sys.executable, "-c", RUN], env=env, cwd=copy, capture_output=True,
                         text=True, timeout=600, check=True).stdout.split()
    return tuple(float(v) for v in out[:3]), Path(out[3])


def _cached_files(directory):
    return {p: p.stat().st_mtime_ns for p in directory.rglob("*.nb[ic]")}


@pytest.mark.slow
def test_cache_in_a_fresh_copy_is_reused_and_never_stale(tmp_path):
    # A fresh copy of the package (as a fresh clone has it) compiles into its own __pycache__;
    # a second process loads the kernels without writing them again.
    copy = tmp_path / "clone"
    shutil.copytree(Path(lielib.__file__).parent, copy / "lielib",
                    ignore=shutil.ignore_patterns("__pycache__"))
    first, cache = _run(copy)
    assert cache.parent == copy / "lielib" / "__pycache__"
    files = _cached_files(cache)
    assert any(p.name.startswith("_compiled.loop.lielib.se3._exp") for p in files)
    again, cache2 = _run(copy)
    assert again == first and cache2 == cache and _cached_files(cache) == files
    assert first == _values()         # each formula's loop loaded, not another's
    # se3's exp inlines so3's Rodrigues coefficients; numba alone keys se3's kernel on se3.py.
    # Edit so3.py only (the translation gets the coefficient b = (1 - cos t)/t^2 doubled):
    # the next process must compile afresh and see the edit, and the old directory is removed.
    so3_py = copy / "lielib" / "so3.py"
    text = so3_py.read_text()
    edited = text.replace("    return s * math.cos(0.5 * t), 0.5 * s * s\n",
                          "    return s * math.cos(0.5 * t), s * s\n")
    assert edited != text
    so3_py.write_text(edited)
    changed, cache3 = _run(copy)
    assert cache3 != cache and not cache.exists()
    assert abs(changed[0] - first[0]) > 1e-3
