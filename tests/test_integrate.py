"""Tests of lielib.integrate: measured orders, staying on the group, bad input, wrong variants.

Orders are measured, not assumed: the error at a fixed time against a tight reference
(scipy's DOP853 on the matrix ODE in the embedding, rtol 1e-13) for step sizes halving, and the
fitted log-log slope from :func:`lielib.integrate.observed_order`. A method passes for order p
when ``|slope - p| < 1/2 - drift``: the asymptotic order is an integer, it lies within ``drift``
of the fitted slope (a Richardson bound on how far the local slopes can still move), so the
slope must round to p even after that move. The same test fails on the wrong variants below
(RKMK4 without dexp^-1, dexp^-1 of the wrong side, Crouch-Grossman with the product reversed,
a left-multiplied update of a body velocity), which shows it can fail.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lielib import integrate as I
from lielib import se3, so3

EPS = np.finfo(float).eps
ORDERS = {"euler": 1, "heun": 2, "gallo_rk4": 2, "rkmk4": 4, "cg3": 3}
STEPS = (8, 16, 32, 64)
T_END = 1.5


def f_so3(t, R):
    """A body angular velocity that depends on time and on the attitude."""
    return np.array([np.sin(2 * t), 1.0 + 0.5 * np.cos(t), 0.4]) + 0.6 * R[2, :]


def f_se3(t, T):
    """A body twist (v, omega) that depends on time, attitude and position."""
    R, p = T[:3, :3], T[:3, 3]
    omega = np.array([0.8 * np.cos(t), 0.5, 1.0 + 0.3 * t]) + 0.5 * R[:, 0]
    v = np.array([1.0, 0.5 * np.sin(3 * t), 0.2]) + 0.4 * R.T @ p
    return np.concatenate([v, omega])


X0_SO3 = so3.exp(np.array([0.3, -0.2, 0.5]))
X0_SE3 = se3.exp(np.array([0.1, 0.4, -0.3, -0.5, 0.2, 0.7]))
PROBLEMS = {"SO3": (f_so3, X0_SO3, so3.hat), "SE3": (f_se3, X0_SE3, se3.hat)}


def reference(problem, t_end=T_END):
    f, X0, hat = PROBLEMS[problem]
    n = X0.shape[0]

    def rhs(t, y):
        X = y.reshape(n, n)
        return (X @ hat(f(t, X))).ravel()

    sol = solve_ivp(rhs, (0.0, t_end), X0.ravel(), method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1].reshape(n, n)


_REFS = {}


def error(problem, method, n):
    """|Log(X_ref^-1 X_n)| at T_END with n steps."""
    f, X0, _ = PROBLEMS[problem]
    if problem not in _REFS:
        _REFS[problem] = reference(problem)
    X = I.solve(f, X0, np.linspace(0.0, T_END, n + 1), method)[-1]
    ref = _REFS[problem]
    if problem == "SO3":
        return np.linalg.norm(so3.log(ref.T @ X, tol=1e-3))
    return np.linalg.norm(se3.log(np.linalg.inv(ref) @ X, tol=1e-3))


def study(problem, method, steps=STEPS):
    h = T_END / np.array(steps, dtype=float)
    e = np.array([error(problem, method, n) for n in steps])
    return I.observed_order(h, e)


def has_order(slope, drift, p):
    return abs(slope - p) < 0.5 - drift


# ---------------------------------------------------------------------------------------------
# Orders


@pytest.mark.parametrize("problem", ["SO3", "SE3"])
@pytest.mark.parametrize("method", sorted(ORDERS))
def test_order(problem, method):
    slope, drift = study(problem, method)
    p = ORDERS[method]
    assert has_order(slope, drift, p), (method, problem, slope, drift)
    # the neighbouring orders are rejected by the same criterion
    assert not has_order(slope, drift, p + 1) and not has_order(slope, drift, p - 1)


def test_reference_is_tighter_than_the_errors_measured():
    # DOP853 at rtol 1e-13 against itself at rtol 1e-12: the reference error is far below the
    # smallest error of the study (RKMK4 at 64 steps, ~1e-8)
    for problem, (f, X0, hat) in PROBLEMS.items():
        n = X0.shape[0]
        sol = solve_ivp(lambda t, y: (y.reshape(n, n) @ hat(f(t, y.reshape(n, n)))).ravel(),
                        (0.0, T_END), X0.ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
        diff = np.abs(sol.y[:, -1].reshape(n, n) - reference(problem)).max()
        assert diff < 1e-3 * error(problem, "rkmk4", STEPS[-1])


def test_gallo_rk4_reaches_order_4_when_the_velocities_commute():
    # A velocity along a fixed axis (rate depending on time and attitude): every stage velocity
    # is parallel, the brackets that (188) drops vanish, and it coincides with RKMK4.
    axis = np.array([1.0, 2.0, 2.0]) / 3.0

    def f(t, R):
        return (1.0 + 0.5 * np.sin(t) + 0.3 * R[0, 0]) * axis

    t = np.linspace(0.0, 2.0, 41)
    a = I.solve(f, np.eye(3), t, "gallo_rk4")
    b = I.solve(f, np.eye(3), t, "rkmk4")
    # J_r^-1(theta) v = v for theta parallel to v: the two differ by rounding only
    assert np.abs(a - b).max() < 100 * len(t) * EPS
    h = 2.0 / np.array([8, 16, 32, 64])
    angle = lambda n: so3.log(I.solve(f, np.eye(3), np.linspace(0, 2.0, n + 1), "rkmk4")[-1])
    ref = angle(1024)
    e = [np.linalg.norm(so3.log(so3.exp(ref).T @ I.solve(
        f, np.eye(3), np.linspace(0, 2.0, n + 1), "gallo_rk4")[-1])) for n in (8, 16, 32, 64)]
    slope, drift = I.observed_order(h, e)
    assert has_order(slope, drift, 4)


# ---------------------------------------------------------------------------------------------
# Wrong variants fail the order test


def _wrong(monkeypatch, step):
    monkeypatch.setitem(I.METHODS, "wrong", step)
    return "wrong"


def test_rkmk4_without_dexpinv_is_not_order_4(monkeypatch):
    def no_correction(f, G, t, X, h):
        k1 = f(t, X)
        k2 = f(t + h / 2, X @ G.exp(h / 2 * k1))
        k3 = f(t + h / 2, X @ G.exp(h / 2 * k2))
        k4 = f(t + h, X @ G.exp(h * k3))
        return X @ G.exp(h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))

    slope, drift = study("SO3", _wrong(monkeypatch, no_correction))
    assert not has_order(slope, drift, 4)
    assert has_order(slope, drift, 2)


def test_rkmk4_with_the_left_jacobian_is_not_order_4(monkeypatch):
    def left_side(f, G, t, X, h):
        def k(c, theta):
            return so3.jac_left_inv(theta) @ f(t + c * h, X @ G.exp(theta))

        k1 = f(t, X)
        k2 = k(0.5, h / 2 * k1)
        k3 = k(0.5, h / 2 * k2)
        k4 = k(1.0, h * k3)
        return X @ G.exp(h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))

    slope, drift = study("SO3", _wrong(monkeypatch, left_side))
    assert not has_order(slope, drift, 4)


def test_cg3_with_the_product_reversed_is_not_order_3(monkeypatch):
    (a21,), (a31, a32) = (map(float, row) for row in I.CG3_A[1:])
    b1, b2, b3 = map(float, I.CG3_B)
    _, c2, c3 = map(float, I.CG3_C)

    def reversed_product(f, G, t, X, h):
        F1 = f(t, X)
        F2 = f(t + c2 * h, X @ G.exp(h * a21 * F1))
        F3 = f(t + c3 * h, X @ G.exp(h * a32 * F2) @ G.exp(h * a31 * F1))
        return X @ G.exp(h * b3 * F3) @ G.exp(h * b2 * F2) @ G.exp(h * b1 * F1)

    slope, drift = study("SO3", _wrong(monkeypatch, reversed_product))
    assert not has_order(slope, drift, 3)


def test_left_multiplied_update_is_wrong_for_a_body_velocity(monkeypatch):
    def left_euler(f, G, t, X, h):
        return G.exp(h * f(t, X)) @ X

    e = [error("SO3", _wrong(monkeypatch, left_euler), n) for n in (64, 256)]
    # it converges, but to the solution of X' = hat(f) X: the error stays of order 1
    assert min(e) > 0.1
    assert error("SO3", "euler", 256) < 0.1 * min(e)


# ---------------------------------------------------------------------------------------------
# Staying on the group


@pytest.mark.parametrize("method", sorted(ORDERS))
def test_states_stay_on_the_group(method):
    n = 400
    t = np.linspace(0.0, 40.0, n + 1)
    R = I.solve(f_so3, X0_SO3, t, method)
    drift = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    # every step multiplies by a few exponentials, each orthogonal to a few ulp: the error
    # grows at most linearly in the number of products (8 per step is the most, CG3's)
    assert drift.max() < 8 * 4 * n * EPS
    T = I.solve(f_se3, X0_SE3, t[:101], method)
    assert np.abs(T[:, 3, :] - [0.0, 0.0, 0.0, 1.0]).max() < 4 * EPS
    Rt = T[:, :3, :3]
    assert np.abs(np.swapaxes(Rt, -1, -2) @ Rt - np.eye(3)).max() < 8 * 4 * 100 * EPS


def test_classical_rk4_in_the_embedding_leaves_so3():
    # the same step length in the embedding R^9: |R^T R - I| grows far beyond rounding
    h, n = 0.1, 400
    R = X0_SO3.copy()
    rhs = lambda t, R: R @ so3.hat(f_so3(t, R))
    for k in range(n):
        t = k * h
        k1 = rhs(t, R)
        k2 = rhs(t + h / 2, R + h / 2 * k1)
        k3 = rhs(t + h / 2, R + h / 2 * k2)
        k4 = rhs(t + h, R + h * k3)
        R = R + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.abs(R.T @ R - np.eye(3)).max() > 1e6 * 8 * 4 * n * EPS


# ---------------------------------------------------------------------------------------------
# Shapes, batching, bad input


def test_shapes_and_first_state():
    t = np.array([0.0, 0.1, 0.3, 0.35])
    X = I.solve(f_so3, X0_SO3, t, "heun")
    assert X.shape == (4, 3, 3)
    np.testing.assert_array_equal(X[0], X0_SO3)  # a copy of the input, not a computed value
    T = I.solve(f_se3, X0_SE3, t)
    assert T.shape == (4, 4, 4)
    assert I.solve(f_so3, X0_SO3, [0.5]).shape == (1, 3, 3)


def test_batched_initial_states_match_one_at_a_time(rng):
    X0 = so3.random(rng, size=(2, 3))

    def f(t, R):
        return np.stack([np.sin(t) + R[..., 0, 1], R[..., 2, 2], 0.5 + 0 * t + R[..., 1, 0]], -1)

    t = np.linspace(0.0, 1.0, 11)
    for method in ORDERS:
        Xb = I.solve(f, X0, t, method)
        assert Xb.shape == (11, 2, 3, 3, 3)
        one = I.solve(f, X0[1, 2], t, method)
        # the same arithmetic per element; batched BLAS kernels may round differently
        np.testing.assert_allclose(Xb[:, 1, 2], one, rtol=0, atol=64 * len(t) * EPS)


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown method 'rk4'"):
        I.solve(f_so3, X0_SO3, [0.0, 1.0], "rk4")


@pytest.mark.parametrize("t", [[0.0, 1.0, 1.0], [0.0, 1.0, 0.5], [[0.0, 1.0]], [],
                               [0.0, np.nan]])
def test_bad_times(t):
    with pytest.raises(ValueError, match="t "):
        I.solve(f_so3, X0_SO3, t)


def test_bad_initial_state():
    with pytest.raises(ValueError, match="not a rotation"):
        I.solve(f_so3, 1.01 * X0_SO3, [0.0, 1.0])
    bad = X0_SE3.copy()
    bad[3, 0] = 0.1
    with pytest.raises(ValueError, match="bottom row"):
        I.solve(f_se3, bad, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"X0 must be a rotation.*shape \(2, 2\)"):
        I.solve(f_so3, np.eye(2), [0.0, 1.0])


def test_f_of_the_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(3,\) on SO\(3\), got shape \(6,\)"):
        I.solve(lambda t, R: np.zeros(6), X0_SO3, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"shape \(6,\) on SE\(3\).*got shape \(3,\)"):
        I.solve(lambda t, T: np.zeros(3), X0_SE3, [0.0, 1.0])
    with pytest.raises(ValueError, match="NaN"):
        I.solve(lambda t, R: np.full(3, np.nan), X0_SO3, [0.0, 1.0])


def test_observed_order_on_a_known_error_law():
    h = 0.5 ** np.arange(3, 8)
    slope, drift = I.observed_order(h, 3.0 * h**2 * (1 + 2.0 * h))
    assert has_order(slope, drift, 2) and not has_order(slope, drift, 3)
    # the Richardson bound covers the distance to the true order
    assert abs(slope - 2) <= drift
    with pytest.raises(ValueError, match="positive"):
        I.observed_order(h, 0 * h)
    with pytest.raises(ValueError, match="length >= 3"):
        I.observed_order(h[:2], h[:2])


# ---------------------------------------------------------------------------------------------
# An independent implementation: pylie's RKMK4 and Lie-Euler


@pytest.mark.parametrize("ours, theirs", [("rkmk4", "RKMK4"), ("euler", "E1")])
def test_against_pylie(ours, theirs):
    # The free rigid body: the body momentum M = R^T m of X' = X hat(I^-1 R^T m) solves
    # M' = hat(-I^-1 M) M, pylie's left form on the sphere; with Y = R^T the two schemes are
    # the same arithmetic (pylie's u = -theta), so they agree to rounding.
    pylie = pytest.importorskip("pylie")
    inertia = np.array([1.0, 2.0, 3.0])
    m = np.array([0.05, 1.0, 0.1])
    m /= np.linalg.norm(m)
    h, n = 0.05, 200
    R = I.solve(lambda t, R: (R.T @ m) / inertia, np.eye(3), h * np.arange(n + 1), ours)
    M = np.einsum("kji,j->ki", R, m)
    flow = pylie.solve(lambda t, y: so3.hat(-y / inertia), m, 0.0, n * h, h, "hmnsphere", theirs)
    Y = flow.Y.T
    assert Y.shape == M.shape
    # rounding only: a few ulp per step, accumulated over n steps
    assert np.abs(Y - M).max() < 64 * n * EPS
