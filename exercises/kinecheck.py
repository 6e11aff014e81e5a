"""The checks behind the exercises' tests.

Every exercise's tests call :func:`check` with the name of the function a student wrote. It runs
the function on seeded random cases, safely (a time limit per question, printed output capped,
exceptions caught, forbidden library calls caught), compares each answer with a reference and,
when the answer is wrong, names the likely mistake: a sign, R against R^T, a left against a right
perturbation, a dropped term, degrees against radians.

The references come from the exact, nonlinear models of each exercise (products of frames,
Exp and Log from :mod:`lielib`), differentiated numerically, or from :mod:`lielib.uncertainty`
for covariances; never from the closed forms the exercises ask for. The mistakes named here are
found the same way, by changing the model (a left perturbation in place of a right one, angles
read as degrees, a term switched off) or the answer (its sign, its transpose, its parts swapped).
Mistakes that can only be spotted by writing a wrong closed form live in the hidden tests.

Environment variable ``LIELIB_EXERCISE_TIME_LIMIT``: seconds a student's functions may run in
one test case, all calls together (default 30).
"""

import copy
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import stats

from checking import (  # noqa: F401  (re-exported: the tests and the grader use them)
    Budget, Part, _all_close, _close, call, diagnose, read_answer)
from lielib import se3, so3

X_AXIS = np.array([1.0, 0.0, 0.0])


def _uncertainty():
    # Imported when first needed: it pulls in scipy.stats, and every graded kernel pays imports.
    from lielib import uncertainty
    return uncertainty


# ---------------------------------------------------------------------------------------------
# ---------------------------------------------------------------------------------------------
# Questions: cases, references, typical mistakes


@dataclass
class Question:
    parts: tuple
    case: Callable            # case(rng, edge) -> (description, args tuple)
    reference: Callable       # reference(*args) -> tuple of arrays
    variants: Callable = None  # variants(*args) -> {label: tuple of arrays}
    tol: float = 1e-6
    forbidden: Callable = None  # () -> list of library functions the student may not call
    extra: Callable = None    # extra(run, rng): further checks, run(*args) calls the student
    extra_first: bool = False  # run the extra checks before the cases
    verify: Callable = None   # verify(got, *args) -> None or a message; replaces the reference


QUESTIONS = {}


def question(name, **kwargs):
    QUESTIONS[name] = Question(**kwargs)


def check(name, fn, seeds, mistakes=None, edge=False):
    """Check the student's function ``fn`` for question ``name`` on the cases of ``seeds``.

    ``mistakes``: {label: function with the student's signature} computing typical wrong
    answers, from the hidden tests. ``edge``: the near-singular cases instead of random ones.
    Raises AssertionError with a message that names the case and the likely mistake.
    """
    q = QUESTIONS[name]
    budget = Budget()
    forbidden = q.forbidden() if q.forbidden else ()
    seeds = list(seeds)

    def run(*args):
        return read_answer(call(fn, name, args, budget, forbidden), q.parts, name)

    def extra():
        if q.extra is not None:
            q.extra(run, np.random.default_rng(seeds[0] + 7919 if seeds else 7919))

    if q.extra_first:
        extra()
    for i, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        desc, args = q.case(rng, edge)
        case = f"test case {i + 1} of {len(seeds)} ({desc}, seed {seed})"
        where = f"{name}: wrong on {case}: "

        def run_case(*args, case=case):
            try:
                return read_answer(call(fn, name, args, budget, forbidden), q.parts, name)
            except AssertionError as e:
                raise AssertionError(f"{case}: {e}") from None

        if q.verify is not None:
            got = run_case(*args)
            problem = q.verify(got, *args)
            if problem:
                found = _match(got, mistakes, args, q, name)
                raise AssertionError(where + (found or problem))
            continue
        want = tuple(np.asarray(w, float) for w in q.reference(*args))
        # Sizes that depend on the case (None in the question) come from the reference.
        parts = tuple(Part(p.name, w.shape, p.blocks, p.allow_inf) for p, w in zip(q.parts, want))
        try:
            got = read_answer(call(fn, name, args, budget, forbidden), parts, name)
        except AssertionError as e:
            raise AssertionError(f"{case}: {e}") from None
        if _all_close(got, want, q.tol):
            continue
        variants = dict(q.variants(*args)) if q.variants else {}
        found = _match(got, mistakes, args, q, name)
        raise AssertionError(where + (found or diagnose(got, want, parts, variants, q.tol)))
    if not q.extra_first:
        extra()


def _match(got, mistakes, args, q, name):
    """The label of the first explicit wrong answer ``got`` equals, if any."""
    for label, wrong in (mistakes or {}).items():
        try:
            value = wrong(*copy.deepcopy(args))
            value = value if isinstance(value, tuple) and len(q.parts) > 1 else (value,)
            value = tuple(np.asarray(v, float) for v in value)
        except Exception as e:  # a broken mistake model must not hide the student's result
            raise RuntimeError(f"the mistake model {label!r} of {name} fails: {e}") from e
        if _all_close(got, value, q.tol):
            return label
    return None


# ---------------------------------------------------------------------------------------------
# Numerical tools: small frames, errors of frames, derivatives


def rot(axis, angle):
    """Rotation by ``angle`` (radians) about the unit ``axis``."""
    return so3.exp(np.asarray(axis, float) * angle)


def frame(R, p):
    return se3.from_rt(R, p)


def small_frame(alpha, eps):
    """Taylor's small frame [Delta R(alpha), eps], with Delta R(alpha) = Rot(alpha) exactly."""
    return se3.from_rt(so3.exp(alpha), eps)


def small_frame_xi(xi):
    """The small frame of a book-order error xi = (eps, alpha)."""
    xi = np.asarray(xi, float)
    return small_frame(xi[3:], xi[:3])


def right_error(F, F_star):
    """(alpha, eps) of Delta F = F^-1 F* (the error on the right, in the frame of F)."""
    D = se3.inverse(F) @ F_star
    return so3.log(D[:3, :3]), D[:3, 3].copy()


def left_error(F, F_star):
    """(alpha, eps) of Delta F = F* F^-1 (the error on the left, in the outer frame)."""
    D = F_star @ se3.inverse(F)
    return so3.log(D[:3, :3]), D[:3, 3].copy()


def derivative(f, h=1e-5):
    """d/ds f(s) at s = 0 by central differences; f returns an array or a tuple of arrays."""
    plus, minus = f(h), f(-h)
    if isinstance(plus, tuple):
        return tuple((np.asarray(a) - np.asarray(b)) / (2 * h) for a, b in zip(plus, minus))
    return (np.asarray(plus) - np.asarray(minus)) / (2 * h)


def jacobian(f, x, h=1e-6):
    """Jacobian of the vector function f at x (central differences), shape (len f, len x)."""
    x = np.asarray(x, float)
    cols = []
    for j in range(x.size):
        d = np.zeros_like(x)
        d.flat[j] = h
        cols.append((np.asarray(f(x + d)) - np.asarray(f(x - d))).ravel() / (2 * h))
    return np.stack(cols, axis=-1)


def random_unit(rng, n=None):
    v = rng.standard_normal((3,) if n is None else (n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_pose(rng, scale=1.0):
    return se3.random(rng, translation_scale=scale)


def random_covariance(rng, n, scale):
    """A random, well-conditioned n x n covariance of typical standard deviation ``scale``."""
    A = rng.standard_normal((n, n))
    S = A @ A.T / n + 0.3 * np.eye(n)
    return scale ** 2 * S / np.trace(S) * n


EXACT = ("this is the exact error, not its first-order formula: the exercise asks for the "
         "terms linear in the errors (the tests use errors that are not small)")


# ---------------------------------------------------------------------------------------------
# Exercise 1: small rotations and their linearity (Taylor, "Small rotations")


def _skew_case(rng, edge):
    a = np.zeros(3) if edge and rng.random() < 0.3 else rng.normal(size=3) * rng.uniform(0.1, 3)
    return ("a = 0" if not a.any() else "random a"), (a,)


def _skew_extra(run, rng):
    for _ in range(3):
        a, v = rng.normal(size=3), rng.normal(size=3)
        (S,) = run(a)
        if not _close(S @ v, np.cross(a, v), 1e-9):
            raise AssertionError("skew(a) @ v must equal the cross product a x v")


question(
    "skew", parts=(Part("", (3, 3)),), case=_skew_case,
    reference=lambda a: (so3.hat(a),),
    variants=lambda a: {"this is the transpose of skew(a): it computes v x a = -(a x v)":
                        (so3.hat(a).T,)},
    tol=1e-12, forbidden=lambda: [so3.hat, se3.hat], extra=_skew_extra)


def _bch_pieces(a, b, h=1e-3):
    """First- and second-order terms of Log(Exp(s a) Exp(s b)) in s, numerically.

    The odd part of c(s) gives s (a + b) + O(s^3); the even part gives s^2 c2 + O(s^4)."""
    def c(s):
        return so3.log(so3.exp(s * a) @ so3.exp(s * b))
    c1 = (c(h) - c(-h)) / (2 * h)
    c2 = (c(h) + c(-h)) / (2 * h * h)
    return c1, c2


def _bch_case(rng, edge):
    if edge:
        a = rng.normal(size=3)
        return "parallel a and b", (a * 0.3, a * -0.7)
    return "random a and b", (rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5)


def _bch_reference(a, b):
    c1, c2 = _bch_pieces(a, b)
    return (c1 + c2,)


def _bch_variants(a, b):
    c1, c2 = _bch_pieces(a, b)
    return {
        "it is the first-order term a + b alone: the second-order term is missing":
            (c1,),
        "the second-order term has the wrong sign: Exp(a) Exp(b) and Exp(b) Exp(a) differ in "
        "the sign of the commutator term (a x b versus b x a)": (c1 - c2,),
        "the second-order term is twice too large (a factor 1/2 is missing)": (c1 + 2 * c2,),
    }


question("composition_second_order", parts=(Part("", (3,)),), case=_bch_case,
         reference=_bch_reference, variants=_bch_variants, tol=1e-5)


def _linearity_angle_case(rng, edge):
    u = random_unit(rng)
    if edge:
        return "parallel axes", (u, u.copy(), 1e-3)
    return "random axes", (u, random_unit(rng), 10 ** rng.uniform(-4, -2))


def _linearity_angle_reference(u, v, tol):
    _, c2 = _bch_pieces(u, v)
    size = np.linalg.norm(c2)
    # c2 scales with the square of the angle; for parallel axes it vanishes (exact linearity).
    return (np.array(np.inf if size < 1e-7 else math.sqrt(tol / size)),)


def _linearity_angle_variants(u, v, tol):
    (theta,) = _linearity_angle_reference(u, v, tol)
    return {"the angle is in degrees; work in radians": (np.degrees(theta),),
            "the factor 1/2 of the second-order term is missing": (theta / math.sqrt(2),)}


question("linearity_angle", parts=(Part("", (), allow_inf=True),), case=_linearity_angle_case,
         reference=_linearity_angle_reference, variants=_linearity_angle_variants, tol=1e-4)


# ---------------------------------------------------------------------------------------------
# Exercise 2: error from frame composition (Taylor, "Error from frame composition")


def _composition_case(rng, edge):
    F1, F2 = random_pose(rng, 2.0), random_pose(rng, 2.0)
    if edge:
        F2[:3, :3] = np.eye(3)
    a1, e1, a2, e2 = (rng.normal(size=3) for _ in range(4))
    return ("R2 = I" if edge else "random frames"), (F1, F2, a1, e1, a2, e2)


def _composed(F1, F2, a1, e1, a2, e2, side="right"):
    if side == "right":
        return F1 @ small_frame(a1, e1) @ F2 @ small_frame(a2, e2)
    return small_frame(a1, e1) @ F1 @ small_frame(a2, e2) @ F2


def _composition_reference(F1, F2, a1, e1, a2, e2):
    F3 = F1 @ F2
    return derivative(lambda s: right_error(F3, _composed(F1, F2, s * a1, s * e1, s * a2, s * e2)))


def _composition_variants(F1, F2, a1, e1, a2, e2):
    F3 = F1 @ F2
    z = np.zeros(3)
    alpha3, eps3 = _composition_reference(F1, F2, a1, e1, a2, e2)
    _, eps_no_lever = _composition_reference(F1, F2, z, e1, a2, e2)
    return {
        EXACT: right_error(F3, _composed(F1, F2, a1, e1, a2, e2)),
        "this is the error on the left, Delta F3 = F3* F3^-1; the exercise wants it on the "
        "right, F3* = F3 Delta F3": derivative(
            lambda s: left_error(F3, _composed(F1, F2, s * a1, s * e1, s * a2, s * e2))),
        "you treated the errors as left errors (F* = Delta F F); here they are on the right, "
        "F* = F Delta F": derivative(
            lambda s: right_error(F3, _composed(F1, F2, s * a1, s * e1, s * a2, s * e2, "left"))),
        "the rotation error alpha1 must also move the origin of F2 (the lever arm p2): the term "
        "in alpha1 is missing from eps3": (alpha3, eps_no_lever),
        "the lever-arm term (alpha1 x p2, carried by R2^T) has the wrong sign": (
            alpha3, 2 * eps_no_lever - eps3),
        "you composed the frames in the order F2 F1": _composition_reference(
            F2, F1, a2, e2, a1, e1),
        "alpha1 is carried across F2 with R2 where R2^T = R2^-1 belongs": (
            _composition_reference(F1, _transposed(F2), a1, e1, a2, e2)[0], None),
    }


def _transposed(F):
    G = F.copy()
    G[:3, :3] = F[:3, :3].T
    return G


def _rotation_case(rng, edge):
    desc, (F1, F2, a1, _, a2, _) = _composition_case(rng, edge)
    return desc, (F1[:3, :3], F2[:3, :3], a1, a2)


def _as_frames(R1, R2, a1, a2):
    z = np.zeros(3)
    return frame(R1, z), frame(R2, z), a1, z, a2, z


def _rotation_variants(R1, R2, a1, a2):
    found = {k: v[:1] for k, v in _composition_variants(*_as_frames(R1, R2, a1, a2)).items()
             if "lever" not in k}
    found["alpha1 is carried across F2 with R2 where R2^T = R2^-1 belongs"] = (
        _composition_reference(*_as_frames(R1, R2.T, a1, a2))[:1])
    return found


question("rotation_composition_error", parts=(Part("alpha3", (3,)),), case=_rotation_case,
         reference=lambda *args: _composition_reference(*_as_frames(*args))[:1],
         variants=_rotation_variants)

question("frame_composition_error", parts=(Part("alpha3", (3,)), Part("eps3", (3,))),
         case=_composition_case, reference=_composition_reference,
         variants=_composition_variants)


# ---------------------------------------------------------------------------------------------
# Exercise 3: inverse of a frame with errors (Taylor, "Inverse of frame transformation with
# errors")


def _inverse_case(rng, edge):
    F = random_pose(rng, 2.0)
    if edge:
        F[:3, 3] = 0.0
    return ("p = 0" if edge else "random frame"), (F, rng.normal(size=3), rng.normal(size=3))


def _inverse_error(F, alpha, eps, side):
    Fi = se3.inverse(F)
    if side == "right":
        return derivative(lambda s: right_error(
            Fi, se3.inverse(F @ small_frame(s * alpha, s * eps))))
    return derivative(lambda s: left_error(Fi, se3.inverse(small_frame(s * alpha, s * eps) @ F)))


def _inverse_variants(F, alpha, eps, side):
    other = "left" if side == "right" else "right"
    Fi = se3.inverse(F)
    alpha_i, eps_i = _inverse_error(F, alpha, eps, side)
    _, eps_no_lever = _inverse_error(F, 0 * alpha, eps, side)
    exact = (right_error(Fi, se3.inverse(F @ small_frame(alpha, eps))) if side == "right" else
             left_error(Fi, se3.inverse(small_frame(alpha, eps) @ F)))
    return {
        EXACT: exact,
        f"this is the answer for {other} errors; here F* = "
        + ("F Delta F" if side == "right" else "Delta F F")
        + f" and the error of F^-1 is on the {side} too": _inverse_error(F, alpha, eps, other),
        "the error of the inverse is not the error itself: (F Delta F)^-1 = Delta F^-1 F^-1 "
        "puts Delta F^-1 on the other side of F^-1": (alpha, eps),
        "this is -alpha, -eps, the inverse of Delta F alone: it still has to be carried "
        "across F^-1": (-alpha, -eps),
        "the term of alpha in eps_i (the rotation error swinging the origin) is missing": (
            alpha_i, eps_no_lever),
        "the term of alpha in eps_i (the rotation error swinging the origin) has the wrong sign":
            (alpha_i, 2 * eps_no_lever - eps_i),
    }


for _side in ("right", "left"):
    question(
        "inverse_error" if _side == "right" else "inverse_error_left",
        parts=(Part("alpha_i", (3,)), Part("eps_i", (3,))), case=_inverse_case,
        reference=lambda F, a, e, side=_side: _inverse_error(F, a, e, side),
        variants=lambda F, a, e, side=_side: _inverse_variants(F, a, e, side))


# ---------------------------------------------------------------------------------------------
# Exercise 4: the three-link chain (Taylor, "Kinematic chains" and the exercise after "Error
# propagation in chains")


def link(L, r, theta):
    """Taylor's F_{k-1,k} = [Rot(r, theta), 0] . [I, L x]."""
    return frame(rot(r, theta), np.zeros(3)) @ frame(np.eye(3), L * X_AXIS)


def _chain_case(rng, edge):
    L = rng.uniform(0.5, 2.0, 3)
    r = random_unit(rng, 3)
    theta = rng.uniform(-np.pi, np.pi, 3)
    desc = "random chain"
    if edge:
        theta = np.array([0.0, np.pi, 0.0]) + rng.normal(size=3) * 1e-9
        desc = "joint angles 0, pi, 0"
    return desc, (L, r, theta, rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))


def _chain_actual(L, r, theta, a, e, side="right"):
    F = np.eye(4)
    for k in range(3):
        F_link, err = link(L[k], r[k], theta[k]), small_frame(a[k], e[k])
        F = F @ (F_link @ err if side == "right" else err @ F_link)
    return F


def _chain_nominal(L, r, theta):
    return _chain_actual(L, r, theta, np.zeros((3, 3)), np.zeros((3, 3)))


def _chain_reference(L, r, theta, a, e):
    F3 = _chain_nominal(L, r, theta)
    return derivative(lambda s: right_error(F3, _chain_actual(L, r, theta, s * a, s * e)))


def _chain_variants(L, r, theta, a, e):
    F3 = _chain_nominal(L, r, theta)
    alpha3, eps3 = _chain_reference(L, r, theta, a, e)
    _, eps_no_lever = _chain_reference(L, r, theta, np.zeros((3, 3)), e)
    return {
        EXACT: right_error(F3, _chain_actual(L, r, theta, a, e)),
        "theta was converted from degrees, but it is already in radians": _chain_reference(
            L, r, np.radians(theta), a, e),
        "this is the error on the left (in base coordinates), Delta F3 = F3* F3^-1; the "
        "exercise wants F3* = F3 Delta F3": derivative(
            lambda s: left_error(F3, _chain_actual(L, r, theta, s * a, s * e))),
        "you applied the link errors on the left of each link; Taylor's model is "
        "F*_{k-1,k} = F_{k-1,k} Delta F_{k-1,k}": derivative(
            lambda s: right_error(F3, _chain_actual(L, r, theta, s * a, s * e, "left"))),
        "the rotation errors a_k must also swing the links after them (lever arms): their "
        "term is missing from Delta p_3": (alpha3, eps_no_lever),
        "the lever-arm terms (alpha x p of each link) have the wrong sign": (
            alpha3, 2 * eps_no_lever - eps3),
        "alpha3: the accumulated rotation error is carried across each link with R_{k-1,k} "
        "where R_{k-1,k}^T = R_{k-1,k}^-1 belongs": (
            _chain_reference(L, r, -theta, a, e)[0], None),
    }


question("link_frame", parts=(Part("", (4, 4)),),
         case=lambda rng, edge: ("random link", (rng.uniform(0.5, 2), random_unit(rng),
                                                 0.0 if edge else rng.uniform(-3, 3))),
         reference=lambda L, r, theta: (link(L, r, theta),),
         variants=lambda L, r, theta: {
             "the translation must be rotated too: [Rot, 0] . [I, L x] = [Rot, L Rot x]":
                 (frame(rot(r, theta), L * X_AXIS),),
             "theta was converted from degrees, but it is already in radians":
                 (link(L, r, np.radians(theta)),),
             "the rotation turns the wrong way (R^T in place of R)":
                 (link(L, r, -theta),)},
         tol=1e-10)

question("chain_error_3link", parts=(Part("alpha3", (3,)), Part("eps3", (3,))),
         case=_chain_case, reference=_chain_reference, variants=_chain_variants)


def _tip_reference(L, r, theta, a, e):
    return (derivative(lambda s: _chain_actual(L, r, theta, s * a, s * e)[:3, 3]),)


question("tip_displacement", parts=(Part("", (3,)),), case=_chain_case,
         reference=_tip_reference,
         variants=lambda L, r, theta, a, e: {
             "this is Delta p_3 in the coordinates of link 3; the tip moves by R_3 Delta p_3 "
             "in base coordinates": _chain_reference(L, r, theta, a, e)[1:],
             "theta was converted from degrees, but it is already in radians":
                 _tip_reference(L, r, np.radians(theta), a, e)})


# ---------------------------------------------------------------------------------------------
# Exercise 5: error of F_{0,n} along a chain of links (Taylor, "Error propagation in chains")


def _links_case(rng, edge):
    n = int(rng.integers(2, 6))
    links = np.stack([random_pose(rng, 1.0) for _ in range(n)])
    if edge:
        links = np.stack([np.eye(4)] * n)
        links[:, :3, 3] = rng.normal(size=(n, 3))
    return (f"{n} pure translations" if edge else f"{n} random links"), (
        links, rng.normal(size=(n, 6)))


def _links_actual(links, xis, side="right"):
    F = np.eye(4)
    for F_link, xi in zip(links, xis):
        F = F @ (F_link @ small_frame_xi(xi) if side == "right" else small_frame_xi(xi) @ F_link)
    return F


def _xi(alpha_eps):
    alpha, eps = alpha_eps
    return np.concatenate([eps, alpha])


def _links_reference(links, xis):
    F = _links_actual(links, np.zeros_like(xis))
    return (derivative(lambda s: _xi(right_error(F, _links_actual(links, s * xis)))),)


def _links_variants(links, xis):
    F = _links_actual(links, np.zeros_like(xis))
    (xi,) = _links_reference(links, xis)
    swapped = xis[:, [3, 4, 5, 0, 1, 2]]
    return {
        EXACT: (_xi(right_error(F, _links_actual(links, xis))),),
        "the result is in the order (alpha, eps); the book orders xi = (eps, alpha), "
        "translation first": (np.concatenate([xi[3:], xi[:3]]),),
        "the link errors were read as (alpha, eps); they are (eps, alpha), translation "
        "first": _links_reference(links, swapped),
        "this is the error on the left, F* F^-1 (in base coordinates); the exercise wants it "
        "on the right": (derivative(lambda s: _xi(left_error(F, _links_actual(links, s * xis)))),),
        "you applied the link errors on the left of each link": (derivative(
            lambda s: _xi(right_error(F, _links_actual(links, s * xis, "left")))),),
        "the error is carried across each link with Ad(F) where Ad(F^-1) belongs "
        "(F^-1 Delta F F, not F Delta F F^-1)": _links_reference(
            np.stack([se3.inverse(F_link) for F_link in links]), xis),
    }


question("chain_error", parts=(Part("", (6,)),), case=_links_case,
         reference=_links_reference, variants=_links_variants,
         forbidden=lambda: [_uncertainty().chain, _uncertainty().jac_chain])


def _links_matrix(links):
    n = len(links)
    cols = []
    for j in range(6 * n):
        unit = np.zeros((n, 6))
        unit.flat[j] = 1.0
        cols.append(_links_reference(links, unit)[0])
    return np.stack(cols, axis=1)


def _links_matrix_variants(links):
    J = _links_matrix(links)
    n = len(links)
    blocks = np.split(J, n, axis=1)
    F = _links_actual(links, np.zeros((n, 6)))
    left = np.concatenate([se3.adjoint(F) @ B for B in blocks], axis=1)
    return {"the blocks are in the reverse order of the links": (
                np.concatenate(blocks[::-1], axis=1),),
            "this matrix gives the error on the left (in base coordinates); the exercise "
            "wants it on the right": (left,)}


question("chain_error_matrix",
         parts=(Part("", (6, None)),),  # columns fixed per case below
         case=lambda rng, edge: (lambda d, a: (d, (a[0],)))(*_links_case(rng, edge)),
         reference=lambda links: (_links_matrix(links),),
         variants=_links_matrix_variants,
         forbidden=lambda: [_uncertainty().chain, _uncertainty().jac_chain,
                            _uncertainty().jac_compose])


# ---------------------------------------------------------------------------------------------
# Exercise 6: surgical navigation (Taylor, "Small errors" with F_BG, F_BE, F_EH)


def _navigation_case(rng, edge):
    F_BG, F_BE, F_EH = (random_pose(rng, 0.5) for _ in range(3))
    if edge:
        F_BE = F_BG.copy()  # tool body and patient body coincide
    xis = [rng.normal(size=6) for _ in range(3)]
    return ("tool body at the patient body" if edge else "random poses"), (
        F_BG, F_BE, F_EH, *xis)


def _navigation_verify(got, F_BG, F_BE, F_EH):
    (F_GH,) = got
    if not np.allclose(F_GH[3], [0, 0, 0, 1], atol=1e-9) or not so3.is_rotation(F_GH[:3, :3],
                                                                                    1e-6):
        return "the result is not a pose (rotation block and bottom row 0 0 0 1)"
    if np.allclose(F_BG @ F_GH, F_BE @ F_EH, atol=1e-9):
        return None
    if np.allclose(F_BG @ se3.inverse(F_GH), F_BE @ F_EH, atol=1e-9):
        return "this is F_HG, the inverse: F_GH maps tool coordinates to patient coordinates"
    return ("F_GH is wrong: the tool tip seen from the tracker, F_BE F_EH, must equal "
            "F_BG F_GH")


question("tool_in_patient", parts=(Part("", (4, 4)),),
         case=lambda rng, edge: (lambda d, a: (d, a[:3]))(*_navigation_case(rng, edge)),
         reference=None, verify=_navigation_verify)


def _navigation_actual(F_BG, F_BE, F_EH, xi_B, xi_G, xi_E, common="left"):
    dB = small_frame_xi(xi_B)
    if common == "left":
        G, E = dB @ F_BG @ small_frame_xi(xi_G), dB @ F_BE @ small_frame_xi(xi_E)
    else:
        G, E = F_BG @ dB @ small_frame_xi(xi_G), F_BE @ dB @ small_frame_xi(xi_E)
    return se3.inverse(G) @ E @ F_EH


def _navigation_reference(F_BG, F_BE, F_EH, xi_B, xi_G, xi_E, common="left"):
    F_GH = se3.inverse(F_BG) @ F_BE @ F_EH
    return (derivative(lambda s: _xi(right_error(F_GH, _navigation_actual(
        F_BG, F_BE, F_EH, s * xi_B, s * xi_G, s * xi_E, common)))),)


def _navigation_variants(F_BG, F_BE, F_EH, xi_B, xi_G, xi_E):
    (xi,) = _navigation_reference(F_BG, F_BE, F_EH, xi_B, xi_G, xi_E)
    return {
        "the result is in the order (alpha, eps); the book orders xi = (eps, alpha)":
            (np.concatenate([xi[3:], xi[:3]]),),
        "the common tracker error was put on the right of each body; it is on the left, "
        "Delta F_B F_Bx, and there it cancels": _navigation_reference(
            F_BG, F_BE, F_EH, xi_B, xi_G, xi_E, common="right"),
    }


def _navigation_extra(run, rng):
    _, (F_BG, F_BE, F_EH, xi_B, xi_G, xi_E) = _navigation_case(rng, False)
    (a,) = run(F_BG, F_BE, F_EH, xi_B, xi_G, xi_E)
    (b,) = run(F_BG, F_BE, F_EH, 3.0 * xi_B + 1.0, xi_G, xi_E)
    if not _close(a, b, 1e-6):
        raise AssertionError(
            "tool_error changes when only the common tracker error xi_B changes; a common "
            "error Delta F_B on the left of every tracked body cancels in F_BG^-1 F_BE")


question("tool_error", parts=(Part("", (6,)),), case=_navigation_case,
         reference=_navigation_reference, variants=_navigation_variants,
         extra=_navigation_extra, extra_first=True)


# ---------------------------------------------------------------------------------------------
# Exercise 7: ultrasound calibration (Taylor, "Another example": p_Tf = F_B F_BU p_Uf)


def _ultrasound_case(rng, edge):
    F_B, F_BU = random_pose(rng, 1.0), random_pose(rng, 0.2)
    p_Uf = rng.normal(size=3) * 0.1
    if edge:
        p_Uf = np.zeros(3)
    return ("feature at the image origin" if edge else "random poses"), (F_B, F_BU, p_Uf)


def _ultrasound_actual(F_B, F_BU, p_Uf, x):
    a_BU, e_BU, a_B, e_B = np.split(x, 4)
    return se3.act(F_B @ small_frame(a_B, e_B) @ F_BU @ small_frame(a_BU, e_BU), p_Uf)


ULTRASOUND_BLOCKS = tuple((label, slice(0, 3), slice(3 * k, 3 * k + 3)) for k, label in
                          enumerate(["of alpha_BU", "of Delta p_BU", "of alpha_B",
                                     "of Delta p_B"]))

question("feature_in_tracker", parts=(Part("", (3,)),), case=_ultrasound_case,
         reference=lambda F_B, F_BU, p: (se3.act(F_B @ F_BU, p),),
         variants=lambda F_B, F_BU, p: {
             "the frames are composed in the wrong order (F_BU F_B)": (
                 se3.act(F_BU @ F_B, p),),
             "the point was mapped with the inverse of F_B F_BU": (
                 se3.act(se3.inverse(F_B @ F_BU), p),)},
         tol=1e-10)

question("feature_error_matrix", parts=(Part("", (3, 12), blocks=ULTRASOUND_BLOCKS),),
         case=_ultrasound_case,
         reference=lambda F_B, F_BU, p: (jacobian(
             lambda x: _ultrasound_actual(F_B, F_BU, p, x), np.zeros(12)),),
         variants=lambda F_B, F_BU, p: {
             "the errors were put on the left of the frames (Delta F F); here they are on the "
             "right, F* = F Delta F": (jacobian(lambda x: se3.act(
                 small_frame(x[6:9], x[9:]) @ F_B @ small_frame(x[:3], x[3:6]) @ F_BU, p),
                 np.zeros(12)),)})


# ---------------------------------------------------------------------------------------------
# Exercise 8: a box of point errors as linear constraints on Delta F (Taylor, "Errors &
# sensitivity")


def _box_case(rng, edge):
    F = random_pose(rng, 1.0)
    n = 3 if edge else int(rng.integers(3, 6))
    bs = rng.normal(size=(n, 3))
    return f"{n} points", (F, bs, rng.uniform(0.01, 0.1), rng.uniform(0.001, 0.05))


def _point_actual(F, b, x):
    db, dp, alpha = np.split(x, 3)
    return se3.act(F @ small_frame(alpha, dp), b + db)


POINT_BLOCKS = (("of Delta b", slice(0, 3), slice(0, 3)),
                ("of Delta p", slice(0, 3), slice(3, 6)),
                ("of alpha", slice(0, 3), slice(6, 9)))

question("point_error_matrix", parts=(Part("", (3, 9), blocks=POINT_BLOCKS),),
         case=lambda rng, edge: ("random frame", (random_pose(rng), rng.normal(size=3))),
         reference=lambda F, b: (jacobian(lambda x: _point_actual(F, b, x), np.zeros(9)),),
         variants=lambda F, b: {
             "the error was put on the left of F (Delta F F); Taylor's model is "
             "F* = F Delta F": (jacobian(lambda x: se3.act(
                 small_frame(x[6:], x[3:6]) @ F, b + x[:3]), np.zeros(9)),)})


def _box_rows(F, bs):
    """Rows of [Delta v_1..Delta v_n; Delta b_1..Delta b_n] in x = [Delta p, alpha, Delta b_k]."""
    n = len(bs)

    def f(x):
        dp, alpha, dbs = x[:3], x[3:6], x[6:].reshape(n, 3)
        G = F @ small_frame(alpha, dp)
        return np.concatenate([se3.act(G, bs + dbs).ravel(), dbs.ravel()])
    return jacobian(f, np.zeros(6 + 3 * n))


def _box_reference(F, bs, eps, beta):
    n = len(bs)
    lo = np.concatenate([np.full(3 * n, -eps), np.full(3 * n, -beta)])
    return _box_rows(F, bs), lo, -lo


question("box_constraints",
         parts=(Part("A", (None, None)), Part("lo", (None,)), Part("hi", (None,))),
         case=_box_case, reference=_box_reference,
         variants=lambda F, bs, eps, beta: {
             "eps and beta are swapped": _box_reference(F, bs, beta, eps)})


def _max_rotation(F, bs, eps, beta):
    from scipy import optimize
    A, lo, hi = _box_reference(F, bs, eps, beta)
    best = []
    for j in range(3):
        c = np.zeros(A.shape[1])
        c[3 + j] = -1.0
        res = optimize.linprog(c, A_ub=np.vstack([A, -A]), b_ub=np.concatenate([hi, -lo]),
                               bounds=[(None, None)] * A.shape[1], method="highs")
        best.append(-res.fun if res.status == 0 else np.inf)
    return (np.array(best),)


question("max_rotation_error", parts=(Part("", (3,)),), case=_box_case,
         reference=_max_rotation,
         variants=lambda F, bs, eps, beta: {
             "the bound ignores the errors Delta b of the points (beta)": _max_rotation(
                 F, bs, eps, 0.0),
             "the bound is in degrees; work in radians": (np.degrees(
                 _max_rotation(F, bs, eps, beta)[0]),)},
         tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 9: pointer (pivot) calibration as least squares (Taylor, "Calibrating a pointer")


def _pivot_case(rng, edge):
    n = 4 if edge else int(rng.integers(6, 20))
    Rs = np.stack([so3.exp(rng.normal(size=3) * 0.5) for _ in range(n)])
    b_tip, b_post = rng.normal(size=3) * 0.1, rng.normal(size=3)
    noise = 0.0 if edge else 1e-3
    ps = b_post - (Rs @ b_tip) + noise * rng.normal(size=(n, 3))
    return (f"{n} exact poses" if edge else f"{n} noisy poses"), (Rs, ps)


def _pivot_fit(Rs, ps):
    from scipy import optimize

    def residuals(x):
        return ((Rs @ x[:3]) + ps - x[3:]).ravel()
    sol = optimize.least_squares(residuals, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol.x[:3], sol.x[3:]


question("pivot_calibration", parts=(Part("b_tip", (3,)), Part("b_post", (3,))),
         case=_pivot_case, reference=_pivot_fit,
         variants=lambda Rs, ps: {
             "the sign of p_k is wrong: the system is R_k b_tip - b_post = -p_k": _pivot_fit(
                 Rs, -ps),
             "R_k^T was used in place of R_k": _pivot_fit(np.swapaxes(Rs, 1, 2), ps)},
         tol=1e-7)


def _pivot_cov_case(rng, edge):
    desc, (Rs, ps) = _pivot_case(rng, edge)
    return desc, (Rs, rng.uniform(1e-3, 1e-2))


def _pivot_covariance(Rs, sigma):
    def residuals(x):
        return ((Rs @ x[:3]) - x[3:]).ravel()
    J = jacobian(residuals, np.zeros(6))
    return (sigma ** 2 * np.linalg.inv(J.T @ J),)


question("pivot_covariance", parts=(Part("", (6, 6)),), case=_pivot_cov_case,
         reference=_pivot_covariance,
         variants=lambda Rs, sigma: {
             "the noise variance sigma^2 is missing": _pivot_covariance(Rs, 1.0),
             "sigma must be squared: the covariance scales with sigma^2": (
                 _pivot_covariance(Rs, 1.0)[0] * sigma,),
             "this is the information matrix, the inverse of the covariance": (
                 np.linalg.inv(_pivot_covariance(Rs, sigma)[0]),)},
         tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 10: parametric sensitivity of a planar arm (Taylor, "Parametric sensitivity")


def _planar_case(rng, edge):
    L = rng.uniform(0.3, 1.5, 3)
    theta = np.zeros(3) if edge else rng.uniform(-np.pi, np.pi, 3)
    return ("stretched arm, theta = 0" if edge else "random arm"), (L, theta)


def _planar_tip(L, theta):
    z = np.array([0.0, 0.0, 1.0])
    links = np.stack([link(L[k], z, theta[k]) for k in range(3)])
    return (links[0] @ links[1] @ links[2])[:3, 3]


def _planar_sensitivity(L, theta):
    return (jacobian(lambda q: _planar_tip(q[:3], q[3:]), np.concatenate([L, theta])),)


PLANAR_BLOCKS = (("d p / d L", slice(0, 3), slice(0, 3)),
                 ("d p / d theta", slice(0, 3), slice(3, 6)))

question("planar_tip", parts=(Part("", (3,)),), case=_planar_case,
         reference=lambda L, theta: (_planar_tip(L, theta),),
         variants=lambda L, theta: {
             "theta was converted from degrees, but it is already in radians":
                 (_planar_tip(L, np.radians(theta)),),
             "each link turns by its own theta_k only; the angles add up along the chain "
             "(theta_1 + theta_2 + ...)": (sum(
                 L[k] * np.array([np.cos(theta[k]), np.sin(theta[k]), 0.0]) for k in range(3)),)},
         tol=1e-10)

question("planar_sensitivity", parts=(Part("", (3, 6), blocks=PLANAR_BLOCKS),),
         case=_planar_case, reference=_planar_sensitivity,
         variants=lambda L, theta: {
             "the columns are in the order [d p / d theta, d p / d L]; the exercise orders "
             "[d p / d L, d p / d theta]": (np.roll(_planar_sensitivity(L, theta)[0], 3, 1),),
             "theta was converted from degrees, but it is already in radians":
                 _planar_sensitivity(L, np.radians(theta)),
             "theta was converted from degrees (with the factor pi/180 of the chain rule), but "
             "it is already in radians": (
                 jacobian(lambda q: _planar_tip(q[:3], np.radians(q[3:])),
                          np.concatenate([L, theta])),)},
         tol=1e-7)


def _planar_cov_case(rng, edge):
    desc, (L, theta) = _planar_case(rng, edge)
    return desc, (L, theta, rng.uniform(1e-4, 1e-3, 3), rng.uniform(1e-4, 1e-2, 3))


def _planar_covariance(L, theta, sigma_L, sigma_theta):
    (J,) = _planar_sensitivity(L, theta)
    return (J @ np.diag(np.concatenate([sigma_L, sigma_theta]) ** 2) @ J.T,)


question("tip_covariance", parts=(Part("", (3, 3)),), case=_planar_cov_case,
         reference=_planar_covariance,
         variants=lambda L, theta, sL, sT: {
             "the standard deviations must be squared (variances on the diagonal)": (
                 _planar_sensitivity(L, theta)[0] @ np.diag(np.concatenate([sL, sT]))
                 @ _planar_sensitivity(L, theta)[0].T,),
             "sigma_L and sigma_theta are swapped": _planar_covariance(L, theta, sT, sL)},
         tol=1e-7)


# ---------------------------------------------------------------------------------------------
# Exercise 11: the inverse of an uncertain pose


def _uncertain_case(rng, edge):
    T = random_pose(rng, 2.0)
    if edge:
        T[:3, :3] = np.eye(3)
    return ("pure translation" if edge else "random pose"), (T, random_covariance(rng, 6, 0.1))


def _inverse_cov(T, S, side):
    return (_uncertainty().inverse(T, S, side=side)[1],)


def _inverse_cov_variants(T, S, side):
    other = "left" if side == "right" else "right"
    return {f"this is the covariance for {other} perturbations; here they are on the {side}":
                _inverse_cov(T, S, other),
            "the covariance of the inverse is not the covariance itself: the perturbation is "
            "carried across T^-1": (S,)}


for _side in ("right", "left"):
    question("inverse_covariance" if _side == "right" else "inverse_covariance_left",
             parts=(Part("", (6, 6)),), case=_uncertain_case,
             reference=lambda T, S, side=_side: _inverse_cov(T, S, side),
             variants=lambda T, S, side=_side: _inverse_cov_variants(T, S, side),
             forbidden=lambda: [_uncertainty().inverse, _uncertainty().jac_inverse,
                                 _uncertainty().to_left, _uncertainty().to_right],
             tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Exercise 12: covariance along a chain, against Monte Carlo


def _pair_case(rng, edge):
    T1, T2 = random_pose(rng, 1.0), random_pose(rng, 1.0)
    if edge:
        T2 = np.eye(4)
    return ("T2 = I" if edge else "random poses"), (
        T1, random_covariance(rng, 6, 0.05), T2, random_covariance(rng, 6, 0.05))


def _compose_cov(T1, S1, T2, S2, side="right"):
    return (_uncertainty().compose(T1, S1, T2, S2, side=side)[1],)


def UNCERTAINTY_FORBIDDEN():
    u = _uncertainty()
    return [u.compose, u.chain, u.jac_compose, u.jac_chain]

question("compose_covariance", parts=(Part("", (6, 6)),), case=_pair_case,
         reference=_compose_cov,
         variants=lambda T1, S1, T2, S2: {
             "this is the covariance for left perturbations; here they are on the right":
                 _compose_cov(T1, S1, T2, S2, "left"),
             "S1 must be carried across T2 (with the adjoint of T2^-1) before it adds to S2":
                 (S1 + S2,),
             "the adjoint is the wrong one: S1 is carried by Ad(T2^-1), not Ad(T2)": (
                 se3.adjoint(T2) @ S1 @ se3.adjoint(T2).T + S2,)},
         forbidden=UNCERTAINTY_FORBIDDEN, tol=1e-9)


def _chain_cov_case(rng, edge):
    n = int(rng.integers(2, 6))
    Ts = np.stack([random_pose(rng, 1.0) for _ in range(n)])
    Ss = np.stack([random_covariance(rng, 6, 0.05) for _ in range(n)])
    if edge:
        Ss[1:] = 0.0  # only the first link is uncertain
    return (f"{n} links, only the first uncertain" if edge else f"{n} random links"), (Ts, Ss)


def _chain_cov(Ts, Ss, side="right"):
    return (_uncertainty().chain(list(Ts), list(Ss), side=side)[1],)


question("chain_covariance", parts=(Part("", (6, 6)),), case=_chain_cov_case,
         reference=_chain_cov,
         variants=lambda Ts, Ss: {
             "this is the covariance for left perturbations; here they are on the right":
                 _chain_cov(Ts, Ss, "left"),
             "the covariances were added without carrying them to the end of the chain":
                 (Ss.sum(axis=0),),
             "the links were composed in the reverse order": _chain_cov(Ts[::-1], Ss[::-1])},
         forbidden=UNCERTAINTY_FORBIDDEN, tol=1e-9)


MC_SAMPLES = 20000


def _mc_case(rng, edge):
    desc, (Ts, Ss) = _chain_cov_case(rng, edge)
    return desc, (Ts, Ss * 0.1, MC_SAMPLES, int(rng.integers(2 ** 31)))


def _mc_verify(got, Ts, Ss, n, seed):
    (S_mc,) = got
    (S_lin,) = _chain_cov(Ts, Ss)
    T = np.linalg.multi_dot(list(Ts)) if len(Ts) > 1 else Ts[0]
    S_left = se3.adjoint(T) @ S_lin @ se3.adjoint(T).T
    # Standard error of a sample covariance entry: sqrt((S_ii S_jj + S_ij^2) / n).
    d = np.sqrt(np.diag(S_lin))
    se = np.sqrt((np.outer(d, d) ** 2 + S_lin ** 2) / n)
    z = np.abs(S_mc - S_lin) / (se + 1e-12 * d.max() ** 2)
    if np.all(z < 6.0):
        return None
    d_left = np.sqrt(np.diag(S_left))
    z_left = np.abs(S_mc - S_left) / (np.sqrt((np.outer(d_left, d_left) ** 2 + S_left ** 2) / n)
                                      + 1e-12)
    if np.all(z_left < 6.0):
        return ("these are the statistics of left errors Log(T* T^-1); the exercise measures "
                "right errors Log(T^-1 T*)")
    # zero relative to the link covariances (allclose's absolute 1e-8 would call small ones zero)
    if np.abs(S_mc).max() <= 1e-9 * np.abs(Ss).max():
        return "the Monte Carlo covariance is zero: are the samples perturbed at all?"
    if np.allclose(S_mc, Ss.sum(axis=0), rtol=0.2):
        return ("this looks like the sum of the link covariances: the perturbations must be "
                "composed through the chain, T_1 Exp(xi_1) T_2 Exp(xi_2) ...")
    worst = np.unravel_index(np.argmax(z), z.shape)
    return (f"the Monte Carlo covariance is {z.max():.0f} standard errors away from the "
            f"first-order covariance at entry {tuple(int(i) for i in worst)}; with these small "
            "covariances the two must agree")


#: Lower bound for the mean of the squared standardized differences between two estimates from
#: different seeds. For sampled covariances it averages 1 over the 21 distinct entries; they
#: are correlated, so the bound takes only 6 independent ones: chi2(6).ppf(1e-9) / 6, a false
#: alarm once in 1e9. An answer that is a formula plus jitter sits many orders below.
MC_SPREAD_FLOOR = stats.chi2.ppf(1e-9, 6) / 6


def _mc_extra(run, rng):
    _, (Ts, Ss, n, seed) = _mc_case(rng, False)
    (a,) = run(Ts, Ss, 2000, seed)
    (b,) = run(Ts, Ss, 2000, seed)
    (c,) = run(Ts, Ss, 2000, seed + 1)
    if not _close(a, b, 1e-12):
        raise AssertionError("monte_carlo_covariance must draw its samples from "
                             "np.random.default_rng(seed), so that a seed repeats its result")
    S = (a + c) / 2
    d = np.sqrt(np.clip(np.diag(S), 0.0, None))
    # Two independent estimates from 2000 draws: each entry differs with variance
    # 2 (S_ii S_jj + S_ij^2) / 2000.
    se = np.sqrt(2 * (np.outer(d, d) ** 2 + S ** 2) / 2000)
    iu = np.triu_indices(6)
    z2 = float(np.mean((np.abs(a - c)[iu] / np.maximum(se[iu], 1e-300)) ** 2))
    if z2 < MC_SPREAD_FLOOR:
        raise AssertionError(
            "monte_carlo_covariance gives almost the same result for different seeds (the two "
            f"differ by {np.sqrt(z2):.2g} standard errors on average, where sampling gives "
            "about 1): the answer is not a sample covariance of random draws")


def _mc_reference(Ts, Ss, draws=200_000, seed=123):
    """The second moment (1/n) sum xi xi^T of the chain's right error, as the exercise defines
    it, from far more draws, and the standard deviation of each product xi_i xi_j (trusted)."""
    rng = np.random.default_rng(seed)
    xi = np.concatenate([rng.multivariate_normal(np.zeros(6), S, size=draws) for S in Ss], 1)
    T = _uncertainty().chain_samples(list(Ts), xi)
    nominal = np.linalg.multi_dot(list(Ts)) if len(Ts) > 1 else Ts[0]
    e = se3.log(se3.inverse(nominal) @ T)
    products = e[:, :, None] * e[:, None, :]
    return products.mean(axis=0), products.std(axis=0)


def _mc_wide_case(rng, edge):
    Ts = np.stack([random_pose(rng, 1.0) for _ in range(3)])
    Ss = np.stack([random_covariance(rng, 6, 0.6) for _ in range(3)])
    return "3 links with wide errors", (Ts, Ss, MC_SAMPLES, int(rng.integers(2 ** 31)))


def _mc_wide_verify(got, Ts, Ss, n, seed):
    """Against a 200000-draw reference: 6 standard errors of a mean of the student's n draws
    (std(xi_i xi_j) / sqrt(n)); the reference's own error is sqrt(10) times smaller."""
    (S_mc,) = got
    S, spread = _mc_reference(Ts, Ss)
    se = spread / np.sqrt(n)
    z = np.abs(S_mc - S) / se
    if np.all(z < 6):
        return None
    (S_lin,) = _chain_cov(Ts, Ss)
    if np.all(np.abs(S_mc - S_lin) < 1e-6 * np.abs(S_lin).max()):
        return ("this is the first-order covariance, not a Monte Carlo estimate: with errors "
                "this wide the two differ by many standard errors")
    worst = np.unravel_index(np.argmax(z), S.shape)
    return (f"the Monte Carlo covariance is {z.max():.0f} standard errors from the exact one at "
            f"entry {tuple(int(i) for i in worst)}")


question("monte_carlo_covariance_wide", parts=(Part("", (6, 6)),), case=_mc_wide_case,
         reference=None, verify=_mc_wide_verify,
         forbidden=lambda: UNCERTAINTY_FORBIDDEN() + [_uncertainty().sample,
                                                      _uncertainty().covariance])


question("monte_carlo_covariance", parts=(Part("", (6, 6)),), case=_mc_case, reference=None,
         verify=_mc_verify, extra=_mc_extra,
         forbidden=lambda: UNCERTAINTY_FORBIDDEN() + [_uncertainty().sample,
                                                      _uncertainty().covariance])


# ---------------------------------------------------------------------------------------------
# Exercise 13: where first order breaks down (a point seen through an uncertain pose)


def _point_case(rng, edge):
    T = random_pose(rng, 1.0)
    b = np.zeros(3) if edge else rng.normal(size=3)
    return ("point at the origin of the frame" if edge else "random pose and point"), (
        T, random_covariance(rng, 6, 0.1), b)


def _point_cov(T, S, b, side="right"):
    return (_uncertainty().act(T, S, b, side=side)[1],)


question("point_covariance", parts=(Part("", (3, 3)),), case=_point_case, reference=_point_cov,
         variants=lambda T, S, b: {
             "this is the covariance for a left perturbation, Exp(xi) T; here it is on the "
             "right, T Exp(xi)": _point_cov(T, S, b, "left"),
             "the rotation part is missing: only the translation errors move the point here":
                 _point_cov(T, np.pad(S[:3, :3], ((0, 3), (0, 3))), b)},
         forbidden=lambda: [_uncertainty().act, _uncertainty().jac_act], tol=1e-9)


def _block_diagonal(S):
    D = np.zeros_like(S)
    D[:3, :3], D[3:, 3:] = S[:3, :3], S[3:, 3:]
    return D


def _point_mean(T, S, b, h=1e-4):
    """T b + 1/2 sum_k lambda_k D^2_{u_k} f, f(xi) = T Exp(xi) b, S = sum_k lambda_k u_k u_k^T."""
    def f(xi):
        return se3.act(T @ se3.exp(xi), b)
    lam, U = np.linalg.eigh(S)
    shift = sum(l * (f(h * u) - 2 * f(0 * u) + f(-h * u)) / h ** 2 for l, u in zip(lam, U.T))
    return (f(np.zeros(6)) + 0.5 * shift,)


question("point_mean", parts=(Part("", (3,)),), case=_point_case, reference=_point_mean,
         variants=lambda T, S, b: {
             "this is the first-order mean T b: the second-order term is missing": (
                 se3.act(T, b),),
             "the term from the correlation of rho and phi (E[phi x rho]) is missing": (
                 _point_mean(T, _block_diagonal(S), b)),
             "the second-order term has the wrong sign: a rotated point is pulled towards the "
             "axis, not pushed out": (2 * se3.act(T, b) - _point_mean(T, S, b)[0],)},
         forbidden=lambda: [_uncertainty().act, _uncertainty().jac_act], tol=1e-6)


def _shift_ratio(T, S, b):
    (m,) = _point_mean(T, S, b)
    (C,) = _point_cov(T, S, b)
    return (np.array(np.linalg.norm(m - se3.act(T, b)) / math.sqrt(np.linalg.eigvalsh(C)[-1])),)


def _shift_and_sigma(T, S, b):
    (m,) = _point_mean(T, S, b)
    (C,) = _point_cov(T, S, b)
    return np.linalg.norm(m - se3.act(T, b)), np.linalg.eigvalsh(C)[-1]


question("mean_shift_in_sigmas", parts=(Part("", ()),), case=_point_case,
         reference=lambda T, S, b: (lambda d, v: (np.array(d / math.sqrt(v)),))(
             *_shift_and_sigma(T, S, b)),
         variants=lambda T, S, b: {
             "the shift must be divided by the standard deviation, the square root of the "
             "largest eigenvalue, not by the eigenvalue itself": (lambda d, v: (
                 np.array(d / v),))(*_shift_and_sigma(T, S, b))},
         forbidden=lambda: [_uncertainty().act, _uncertainty().jac_act], tol=1e-5)


# =============================================================================================
# Exercises for Parts I, II and IV (issue 20). References come from products of exact
# rotations and frames, from numerical derivatives of exact models, or from lielib's modules
# other than the formula a question asks for.

Z_AXIS, Y_AXIS = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])


# ---------------------------------------------------------------------------------------------
# Exercise 14: points and frames


def _frames_case(rng, edge):
    T_wa, T_wb = random_pose(rng, 2.0), random_pose(rng, 2.0)
    if edge:
        T_wa = np.eye(4)
    return ("frame A is the world frame" if edge else "random frames"), (
        T_wa, T_wb, rng.normal(size=3))


def _point_in_frame(T_wa, T_wb, p_b):
    return (se3.act(se3.inverse(T_wa) @ T_wb, p_b),)


def _naive_inverse(T):
    """[R^T, -p]: the inverse with the translation not rotated back (a wrong answer)."""
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = T[:3, :3].T, -T[:3, 3]
    return G


question("point_in_frame", parts=(Part("", (3,)),), case=_frames_case,
         reference=_point_in_frame,
         variants=lambda T_wa, T_wb, p: {
             "the frames are composed the other way round: p_a = T_aw T_wb p_b with "
             "T_aw = T_wa^-1, not T_wb^-1 T_wa": _point_in_frame(T_wb, T_wa, p),
             "T_wa is used where its inverse belongs (T_wa T_wb p_b)": (
                 se3.act(T_wa @ T_wb, p),),
             "the inverse of [R, p] is [R^T, -R^T p]; here the translation -p was not rotated "
             "back": (se3.act(_naive_inverse(T_wa) @ T_wb, p),)},
         forbidden=lambda: [se3.inverse], tol=1e-10)


def _vector_in_frame(T_wa, T_wb, v_b):
    # A direction is the difference of two points: its image under a frame loses the origin.
    return (_point_in_frame(T_wa, T_wb, v_b)[0] - _point_in_frame(T_wa, T_wb, 0 * v_b)[0],)


question("vector_in_frame", parts=(Part("", (3,)),), case=_frames_case,
         reference=_vector_in_frame,
         variants=lambda T_wa, T_wb, v: {
             "a direction (a free vector) is not moved by the translations of the frames: "
             "only the rotations act on it": _point_in_frame(T_wa, T_wb, v),
             "R_wa is used where R_wa^T belongs": (T_wa[:3, :3] @ T_wb[:3, :3] @ v,)},
         forbidden=lambda: [se3.inverse], tol=1e-10)


# ---------------------------------------------------------------------------------------------
# Exercise 15: Euler angles


def _zyx_case(rng, edge):
    a = rng.uniform(-np.pi, np.pi, 3)
    a[1] = rng.uniform(-1.4, 1.4)
    if edge:
        a[1] = np.pi / 2 * rng.choice([-1, 1])  # gimbal lock: the matrix is still defined
    return ("pitch = +-pi/2" if edge else "random angles"), (a,)


def _Rz_Ry_Rx(a):
    return so3.exp(Z_AXIS * a[0]) @ so3.exp(Y_AXIS * a[1]) @ so3.exp(X_AXIS * a[2])


question("zyx_to_matrix", parts=(Part("", (3, 3)),), case=_zyx_case,
         reference=lambda a: (_Rz_Ry_Rx(a),),
         variants=lambda a: {
             "the elementary rotations are multiplied in the reverse order, Rx Ry Rz (the "
             "extrinsic z, y, x sequence): intrinsic Z-Y'-X'' is Rz(yaw) Ry(pitch) Rx(roll)":
                 (so3.exp(X_AXIS * a[2]) @ so3.exp(Y_AXIS * a[1]) @ so3.exp(Z_AXIS * a[0]),),
             "the angles were converted from degrees, but they are already in radians":
                 (_Rz_Ry_Rx(np.radians(a)),),
             "the angles are taken in the order (roll, pitch, yaw); the input is (yaw, pitch, "
             "roll)": (_Rz_Ry_Rx(a[::-1]),)},
         forbidden=lambda: [_euler().to_matrix, _euler().from_matrix], tol=1e-10)


def _library(module, *names):
    """The functions ``names`` of ``lielib.<module>`` that exist (a question forbids them)."""
    import importlib
    try:
        found = importlib.import_module(f"lielib.{module}")
    except ImportError:
        return []
    return [getattr(found, n) for n in names if hasattr(found, n)]


def _euler():
    from lielib import euler
    return euler


def _device_case(rng, edge):
    a = rng.uniform(-np.pi, np.pi, 3)
    a[1] = rng.uniform(-1.4, 1.4)
    if edge:
        a[1] = (np.pi / 2 - 10 ** rng.uniform(-7, -5)) * rng.choice([-1, 1])
    R = so3.exp(X_AXIS * a[0]) @ so3.exp(Y_AXIS * a[1]) @ so3.exp(Z_AXIS * a[2])
    return ("second angle within 1e-5 of +-pi/2" if edge else "random angles"), (R,)


def _device_angles(R):
    """The angles the device reports: R = Rx(a) Ry(b) Rz(c), |b| < pi/2 (the case is built so).

    Recovered from R by minimising the misfit of the exact product, started from lielib's
    decomposition (which is not the student's formula but must agree with it)."""
    from scipy.optimize import least_squares

    def misfit(a):
        return (so3.exp(X_AXIS * a[0]) @ so3.exp(Y_AXIS * a[1]) @ so3.exp(Z_AXIS * a[2])
                - R).ravel()
    start = _euler().from_matrix(R, "XYZ")
    return (least_squares(misfit, start, xtol=1e-15, ftol=1e-15, gtol=1e-15).x,)


question("device_angles", parts=(Part("", (3,)),), case=_device_case,
         reference=_device_angles,
         variants=lambda R: {
             "these are the Z-Y'-X'' (yaw, pitch, roll) angles of R: the device's sequence is "
             "another one (look at which angle moves which column of the data)":
                 (_euler().from_matrix(R, "ZYX"),),
             "these are the device's angles in reverse order": (_device_angles(R)[0][::-1],),
             "these are the angles of R^T, the inverse rotation": (
                 _euler().from_matrix(R.T, "XYZ"),),
             "the angles are in degrees; the device reports radians": (
                 np.degrees(_device_angles(R)[0]),)},
         forbidden=lambda: [_euler().to_matrix, _euler().from_matrix], tol=1e-7)


# ---------------------------------------------------------------------------------------------
# Exercise 16: quaternions


def _quat():
    from lielib import quaternion
    return quaternion


def _rotation_case_q(rng, edge):
    u = random_unit(rng)
    if edge:
        gap = 10 ** rng.uniform(-11, -9)
        return f"angle pi - {gap:.1e}", (so3.exp(u * (np.pi - gap)),)
    return "random rotation", (so3.exp(u * rng.uniform(0.1, 3.0)),)


def _quat_of(R):
    """(cos(theta/2), sin(theta/2) u) from the axis and angle, found as the eigenvector of R
    for the eigenvalue 1 and the angle of R about it (not a quaternion formula), w >= 0."""
    vals, vecs = np.linalg.eig(R)
    u = np.real(vecs[:, np.argmin(np.abs(vals - 1))])
    u /= np.linalg.norm(u)
    # The angle about u: R v for a v perpendicular to u.
    v = np.cross(u, X_AXIS if abs(u[0]) < 0.9 else Y_AXIS)
    v /= np.linalg.norm(v)
    theta = math.atan2(np.cross(v, R @ v) @ u, v @ R @ v)
    if theta < 0:
        u, theta = -u, -theta
    return (np.concatenate([[math.cos(theta / 2)], math.sin(theta / 2) * u]),)


def _quat_variants(R):
    (q,) = _quat_of(R)
    return {"the quaternion is scalar-last (x, y, z, w); the book's is scalar-first (w, x, y, z)":
                (np.roll(q, -1),),
            "this is the quaternion of R^T (the vector part has the wrong sign)":
                (q * np.array([1.0, -1, -1, -1]),),
            "the sign is not canonical: return the quaternion with w >= 0": (-q,)}


question("quat_from_matrix", parts=(Part("", (4,)),), case=_rotation_case_q,
         reference=_quat_of, variants=_quat_variants,
         forbidden=lambda: [_quat().from_matrix, so3.log, so3.to_axis_angle, so3.minus,
                            so3.minus_left], tol=1e-7)


def _rotate_case(rng, edge):
    u = random_unit(rng)
    theta = np.pi if edge else rng.uniform(0.1, 3.0)
    q = np.concatenate([[math.cos(theta / 2)], math.sin(theta / 2) * u])
    return ("half turn, w = 0" if edge else "random quaternion"), (q, rng.normal(size=3))


def _rotate(q, v):
    return (so3.exp(q[1:] / max(np.linalg.norm(q[1:]), 1e-300)
                    * 2 * math.atan2(np.linalg.norm(q[1:]), q[0])) @ v,)


question("quat_rotate", parts=(Part("", (3,)),), case=_rotate_case, reference=_rotate,
         variants=lambda q, v: {
             "this is q* v q, the inverse rotation: a unit quaternion rotates v as q v q*":
                 (_rotate(q * np.array([1.0, -1, -1, -1]), v)[0],),
             "q was read scalar-last: the book's quaternions are (w, x, y, z)": (
                 _rotate(np.roll(q, 1), v)[0],)},
         forbidden=lambda: [_quat().rotate, _quat().to_matrix], tol=1e-10)


# ---------------------------------------------------------------------------------------------
# Exercise 17: the right Jacobian of SO(3) and its inverse


def _jac_case(rng, edge):
    u = random_unit(rng)
    if edge:
        theta = 10 ** rng.uniform(-9, -5) if rng.random() < 0.5 else 0.0
        return (f"|phi| = {theta:.1e}"), (u * theta,)
    return "random phi", (u * rng.uniform(0.2, 2.8),)


def _jr_inv_numeric(phi):
    """d/d delta Log(Exp(phi) Exp(delta)) at delta = 0 (the definition of J_r^-1)."""
    return jacobian(lambda d: so3.log(so3.exp(phi) @ so3.exp(d)), np.zeros(3))


def _jr_numeric(phi):
    """d/d delta Log(Exp(phi)^-1 Exp(phi + delta)) at 0 (the definition of J_r)."""
    return jacobian(lambda d: so3.log(so3.exp(phi).T @ so3.exp(phi + d)), np.zeros(3))


JACOBIAN_FORBIDDEN = lambda: [so3.jac_right, so3.jac_left, so3.jac_right_inv,  # noqa: E731
                              so3.jac_left_inv, se3.jac_right, se3.jac_left,
                              se3.jac_right_inv, se3.jac_left_inv]

question("jac_right_inv", parts=(Part("", (3, 3)),), case=_jac_case,
         reference=lambda phi: (_jr_inv_numeric(phi),),
         variants=lambda phi: {
             "this is the LEFT Jacobian's inverse J_l^-1 (the sign of the 1/2 skew(phi) term "
             "tells them apart)": (_jr_inv_numeric(-phi),),
             "this is J_r itself, not its inverse": (_jr_numeric(phi),),
             "only the first-order part I + 1/2 skew(phi) is there: the skew(phi)^2 term is "
             "missing": (np.eye(3) + 0.5 * so3.hat(phi),)},
         forbidden=JACOBIAN_FORBIDDEN, tol=1e-6)

question("jac_right", parts=(Part("", (3, 3)),), case=_jac_case,
         reference=lambda phi: (_jr_numeric(phi),),
         variants=lambda phi: {
             "this is the LEFT Jacobian J_l (the sign of the skew(phi) term tells them apart)":
                 (_jr_numeric(-phi),),
             "this is J_r^-1, not J_r": (_jr_inv_numeric(phi),),
             "only the first-order part I - 1/2 skew(phi) is there: the skew(phi)^2 term is "
             "missing": (np.eye(3) - 0.5 * so3.hat(phi),)},
         forbidden=JACOBIAN_FORBIDDEN, tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 18: the screw of a rigid motion


def _screw_case(rng, edge):
    u = random_unit(rng)
    theta = np.pi - 1e-9 if edge else rng.uniform(0.3, 2.8)
    c = rng.normal(size=3)
    c -= (c @ u) * u
    return ("a turn by nearly pi" if edge else "random screw"), (u, c, theta, rng.normal())


def _screw_motion(u, c, theta, d):
    """Translate the axis to the origin, rotate about it and slide along it, translate back."""
    def shift(v):
        return frame(np.eye(3), v)
    return (shift(c) @ frame(rot(u, theta), d * u) @ shift(-c),)


def _screw_of(T):
    """(u, c, theta, d) of T: the rotation's axis and angle from its eigenvector, d = u . t,
    c the point of the axis nearest the origin, by least squares on (I - R) c = t - d u."""
    R, t = T[:3, :3], T[:3, 3]
    (q,) = _quat_of(R)
    s = np.linalg.norm(q[1:])
    u, theta = q[1:] / s, 2 * math.atan2(s, q[0])
    d = float(u @ t)
    A = np.vstack([np.eye(3) - R, u[None, :]])
    c = np.linalg.lstsq(A, np.concatenate([t - d * u, [0.0]]), rcond=None)[0]
    return u, c, np.array(theta), np.array(d)


def _screw_of_case(rng, edge):
    desc, args = _screw_case(rng, edge)
    return desc, (_screw_motion(*args)[0],)


SCREW_PARTS = (Part("u", (3,)), Part("c", (3,)), Part("theta", ()), Part("d", ()))

question("screw_of", parts=SCREW_PARTS, case=_screw_of_case, reference=_screw_of,
         variants=lambda T: (lambda u, c, th, d: {
             "theta is in degrees; work in radians": (u, c, np.degrees(th), d),
             "c is on the wrong side of the origin: solve (I - R) c = t - d u": (u, -c, th, d),
             "d is the length of the whole translation |t|; it is the part along the axis, "
             "u . t": (u, c, th, np.array(np.linalg.norm(T[:3, 3]))),
             "u and theta belong to R^T (the opposite turn): the axis is the eigenvector of R "
             "and theta is measured by the right-hand rule about it": (-u, c, th, -d)})(
                 *_screw_of(T)),
         forbidden=lambda: [so3.log, so3.to_axis_angle, se3.log, _dualquat().to_screw,
                            _dualquat().log]
         + _library("screw", "from_pose", "from_twist", "axis_point"), tol=1e-7)

question("screw_motion", parts=(Part("", (4, 4)),), case=_screw_case, reference=_screw_motion,
         variants=lambda u, c, theta, d: {
             "the translation of the axis is (R - I) c; it is (I - R) c + d u": (
                 frame(rot(u, theta), (rot(u, theta) - np.eye(3)) @ c + d * u),),
             "the slide d u along the axis is missing": _screw_motion(u, c, theta, 0.0),
             "theta was converted from degrees, but it is already in radians":
                 _screw_motion(u, c, np.radians(theta), d)},
         forbidden=lambda: [se3.exp, _dualquat().from_screw, _dualquat().exp]
         + _library("screw", "to_pose", "to_twist"), tol=1e-10)


# ---------------------------------------------------------------------------------------------
# Exercise 19: dual quaternions and ScLERP


def _dualquat():
    from lielib import dualquat
    return dualquat


def _dq_case(rng, edge):
    T = random_pose(rng, 2.0)
    if edge:
        T[:3, :3] = so3.exp(random_unit(rng) * (np.pi - 1e-10))
    return ("rotation by nearly pi" if edge else "random pose"), (T,)


def _dq_of(T):
    """(q_r, q_d) with q_d = 1/2 t q_r: q_r from the axis and angle, the product written out."""
    (qr,) = _quat_of(T[:3, :3])
    t = T[:3, 3]
    w, v = qr[0], qr[1:]
    # (0, t) (w, v) = (-t . v, w t + t x v)
    qd = 0.5 * np.concatenate([[-(t @ v)], w * t + np.cross(t, v)])
    return (np.concatenate([qr, qd]),)


def _dq_variants(T):
    (dq,) = _dq_of(T)
    t = T[:3, 3]
    qr = dq[:4]
    w, v = qr[0], qr[1:]
    qd_right = 0.5 * np.concatenate([[-(t @ v)], w * t + np.cross(v, t)])
    return {"the dual part is 1/2 q_r t; it is 1/2 t q_r (translation applied after the "
            "rotation)": (np.concatenate([qr, qd_right]),),
            "the factor 1/2 of the dual part is missing": (
                np.concatenate([qr, 2 * dq[4:]]),),
            "the quaternions are scalar-last; the book's are (w, x, y, z)": (
                np.concatenate([np.roll(qr, -1), np.roll(dq[4:], -1)]),)}


question("dq_from_pose", parts=(Part("", (8,)),), case=_dq_case, reference=_dq_of,
         variants=_dq_variants,
         forbidden=lambda: [_dualquat().from_matrix, _dualquat().from_rt, _quat().from_matrix,
                            so3.log, so3.to_axis_angle], tol=1e-7)


def _sclerp_case(rng, edge):
    T0 = random_pose(rng, 2.0)
    if edge:
        T1 = T0 @ frame(np.eye(3), rng.normal(size=3))
        return "pure translation between the poses", (T0, T1, rng.uniform(0.1, 0.9))
    xi = np.concatenate([rng.normal(size=3), random_unit(rng) * rng.uniform(0.3, 2.5)])
    return "random poses", (T0, T0 @ se3.exp(xi), rng.uniform(0.1, 0.9))


def _geodesic(T0, T1, t):
    return (T0 @ se3.exp(t * se3.log(se3.inverse(T0) @ T1)),)


def _decoupled(T0, T1, t):
    R = so3.slerp(T0[:3, :3], T1[:3, :3], t)
    return (frame(R, (1 - t) * T0[:3, 3] + t * T1[:3, 3]),)


question("sclerp", parts=(Part("", (4, 4)),), case=_sclerp_case, reference=_geodesic,
         variants=lambda T0, T1, t: {
             "this interpolates the rotation (SLERP) and the translation (linearly) apart; "
             "ScLERP moves along the screw from T0 to T1, which couples them":
                 _decoupled(T0, T1, t),
             "t and 1 - t are swapped: at t = 0 the result must be T0": _geodesic(T0, T1, 1 - t),
             "the relative motion is taken as T1 T0^-1 but applied on the right of T0":
                 (T0 @ se3.exp(t * se3.log(T1 @ se3.inverse(T0))),)},
         forbidden=lambda: [_dualquat().sclerp, _dualquat().power, se3.interpolate,
                            so3.slerp] + _library("se3", "power") + _library("so3", "power"),
         tol=1e-8)


# ---------------------------------------------------------------------------------------------
# Exercise 20: integration on SO(3)


def _integ():
    from lielib import integrate
    return integrate


def _ode_case(rng, edge):
    W = rng.normal(size=(3, 3)) * np.array([[1.0], [0.5], [0.3]])
    h = 0.5 if edge else rng.uniform(0.05, 0.3)
    return ("a long step, h = 0.5" if edge else "random rates"), (
        W, rng.uniform(0, 1), so3.random(rng), h)


def _body_rate(W):
    """omega(t) = W[0] + t W[1] + t^2 W[2], the body angular velocity: R' = R skew(omega)."""
    return lambda t, R: W[0] + t * W[1] + t * t * W[2]


def _rkmk4(W, t, R, h):
    return (_integ().rkmk4_step(_body_rate(W), so3, t, R, h),)


def _plain_rk4(W, t, R, h):
    """RK4 in the algebra without the dexp^-1 correction (a wrong answer)."""
    w = _body_rate(W)
    k1, k2, k3 = w(t, R), w(t + h / 2, R), w(t + h / 2, R)
    k4 = w(t + h, R)
    return (R @ so3.exp(h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)),)


def _left_rkmk4(W, t, R, h):
    """The rates read as spatial, R' = skew(omega) R (a wrong answer): that is
    (R^T)' = R^T skew(-omega), so integrate R^T with the rates -omega and transpose back."""
    return (_integ().rkmk4_step(_body_rate(-W), so3, t, R.T, h).T,)


question("rkmk4_step", parts=(Part("", (3, 3)),), case=_ode_case, reference=_rkmk4,
         variants=lambda W, t, R, h: {
             "the stages must be carried back by J_r^-1 (dexp^-1): this is classical RK4 on "
             "the rates with the stage corrections left out": _plain_rk4(W, t, R, h),
             "the rates were applied on the left, R Exp(.) is right: R' = R skew(omega)":
                 _left_rkmk4(W, t, R, h),
             "this is one Lie-Euler step, R Exp(h omega(t)), not RKMK4": (
                 R @ so3.exp(h * _body_rate(W)(t, R)),)},
         forbidden=lambda: [_integ().rkmk4_step, _integ().gallo_rk4_step, _integ().solve,
                            _integ().cg3_step, _integ().heun_step], tol=1e-9)


def _lie_euler(W, t, R, h):
    return (_integ().euler_step(_body_rate(W), so3, t, R, h),)


question("lie_euler_step", parts=(Part("", (3, 3)),), case=_ode_case, reference=_lie_euler,
         variants=lambda W, t, R, h: {
             "R + h R skew(omega) leaves the group (its columns are no longer orthonormal): "
             "step with R Exp(h omega)": (R + h * R @ so3.hat(_body_rate(W)(t, R)),),
             "the rates were applied on the left, Exp(h omega) R; here R' = R skew(omega)": (
                 so3.exp(h * _body_rate(W)(t, R)) @ R,),
             "omega was taken at t + h; explicit Euler takes it at the start of the step": (
                 R @ so3.exp(h * _body_rate(W)(t + h, R)),)},
         forbidden=lambda: [_integ().euler_step, _integ().solve], tol=1e-10)


# ---------------------------------------------------------------------------------------------
# Exercise 21: one Gauss-Newton step


def _averaging_case(rng, edge):
    n = int(rng.integers(3, 7))
    centre = so3.random(rng)
    spread = 0.05 if edge else 0.6
    Rs = np.stack([centre @ so3.exp(rng.normal(size=3) * spread) for _ in range(n)])
    R = centre @ so3.exp(rng.normal(size=3) * 0.3)
    return (f"{n} rotations close together" if edge else f"{n} spread rotations"), (Rs, R)


def _averaging_residuals(Rs, R):
    return lambda d: np.concatenate([so3.log(Ri.T @ R @ so3.exp(d)) for Ri in Rs])


def _gn_delta(Rs, R):
    r = _averaging_residuals(Rs, R)
    J = jacobian(r, np.zeros(3))
    return -np.linalg.solve(J.T @ J, J.T @ r(np.zeros(3)))


def _gn_step(Rs, R):
    return (R @ so3.exp(_gn_delta(Rs, R)),)


def _mean_residual_step(Rs, R):
    r = _averaging_residuals(Rs, R)(np.zeros(3)).reshape(-1, 3)
    return (R @ so3.exp(-r.mean(axis=0)),)


question("gauss_newton_step", parts=(Part("", (3, 3)),), case=_averaging_case,
         reference=_gn_step,
         variants=lambda Rs, R: {
             "the Jacobian of each residual is J_r^-1(r_i), not the identity: this step is "
             "minus the mean residual": _mean_residual_step(Rs, R),
             "the step has the wrong sign: Gauss-Newton solves J^T J delta = -J^T r": (
                 R @ so3.exp(-_gn_delta(Rs, R)),),
             "the update is applied on the left, Exp(delta) R; the residuals were linearised "
             "for R Exp(delta)": (so3.exp(_gn_delta(Rs, R)) @ R,)},
         forbidden=lambda: JACOBIAN_FORBIDDEN()[:2] + [so3.jac_left_inv], tol=1e-6)


def _gn_cost_case(rng, edge):
    return _averaging_case(rng, edge)


question("averaging_cost", parts=(Part("", ()),), case=_gn_cost_case,
         reference=lambda Rs, R: (np.array(0.5 * np.sum(_averaging_residuals(Rs, R)(
             np.zeros(3)) ** 2)),),
         variants=lambda Rs, R: {
             "the factor 1/2 of the cost is missing": (np.array(np.sum(_averaging_residuals(
                 Rs, R)(np.zeros(3)) ** 2)),),
             "this sums the Frobenius distances ||R_i - R||^2 / 2, not the squared angles": (
                 np.array(0.5 * sum(np.sum((Ri - R) ** 2) for Ri in Rs)),)},
         tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Exercise 22: point registration and target registration error


def _registration_case(rng, edge):
    n = int(rng.integers(4, 8))
    A = rng.normal(size=(n, 3)) * 50.0
    if edge:
        A[:, 2] = 0.0  # coplanar fiducials: the SVD alone may return a reflection
    T = random_pose(rng, 100.0)
    B = se3.act(T, A) + rng.normal(size=(n, 3)) * 0.5
    return (f"{n} coplanar fiducials" if edge else f"{n} fiducials"), (A, B)


def _registration_fit(A, B):
    """argmin over (R, t) of sum |R a_k + t - b_k|^2, by least squares on SO(3) x R^3 started
    from the pose that maps the first three points (no closed-form registration)."""
    from scipy.optimize import least_squares
    R0 = _three_point_rotation(A, B)
    t0 = B.mean(0) - R0 @ A.mean(0)

    def misfit(x):
        return ((R0 @ so3.exp(x[:3]) @ A.T).T + t0 + x[3:] - B).ravel()
    x = least_squares(misfit, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    return R0 @ so3.exp(x[:3]), t0 + x[3:]


def _three_point_rotation(A, B):
    """The rotation taking the triad built from three spread points of A to that of B (a
    start): point 0, the point of B farthest from it, and the point farthest from their line
    (B may repeat points, as the matches of an ICP step do)."""
    i = int(np.argmax(np.sum((B - B[0]) ** 2, axis=1)))
    u = (B[i] - B[0]) / np.linalg.norm(B[i] - B[0])
    j = int(np.argmax(np.sum(np.cross(B - B[0], u) ** 2, axis=1)))

    def triad(P):
        e1 = P[i] - P[0]
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(e1, P[j] - P[0])
        e2 /= np.linalg.norm(e2)
        return np.stack([e1, e2, np.cross(e1, e2)], axis=1)
    return triad(B) @ triad(A).T


def _naive_svd(A, B, centre=True):
    a, b = (A - A.mean(0), B - B.mean(0)) if centre else (A, B)
    U, _, Vt = np.linalg.svd(a.T @ b)
    R = Vt.T @ U.T
    return R, B.mean(0) - R @ A.mean(0)


question("register", parts=(Part("R", (3, 3)), Part("t", (3,))), case=_registration_case,
         reference=_registration_fit,
         variants=lambda A, B: {
             "this maps B onto A; the exercise asks for b = R a + t": (
                 lambda R, t: (R.T, -R.T @ t))(*_registration_fit(A, B)),
             "the rotation is R^T: with H = sum a_k b_k^T = U S V^T, R = V U^T": (
                 _registration_fit(A, B)[0].T, None),
             "the centroids must be removed before the SVD": _naive_svd(A, B, centre=False),
             "the SVD returned a reflection (det R = -1): flip the sign of the last column of "
             "V": _naive_svd(A, B)},
         forbidden=lambda: _library("registration", "register", "cross_covariance", "icp"),
         tol=1e-7)


def _tre_case(rng, edge):
    n = int(rng.integers(4, 8))
    A = rng.normal(size=(n, 3)) * rng.uniform(20, 60, 3)
    target = A.mean(0) + (np.zeros(3) if edge else rng.normal(size=3) * 80.0)
    return ("target at the centroid" if edge else f"{n} fiducials, random target"), (
        A, target, rng.uniform(0.1, 1.0))


def _target_jacobian(A, target):
    """d (R^ target + t^) / d (noise on the measured fiducials), by central differences of the
    registration (points registered onto themselves: the TRE does not depend on the pose)."""
    def mapped(e):
        R, t = _naive_svd_proper(A, A + e.reshape(A.shape))
        return R @ target + t
    return jacobian(mapped, np.zeros(A.size), h=1e-5)


def _naive_svd_proper(A, B):
    a, b = A - A.mean(0), B - B.mean(0)
    U, _, Vt = np.linalg.svd(a.T @ b)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, B.mean(0) - R @ A.mean(0)


def _tre(A, target, sigma):
    J = _target_jacobian(A, target)
    return (np.array(sigma * math.sqrt(np.sum(J ** 2))),)


question("tre_rms", parts=(Part("", ()),), case=_tre_case, reference=_tre,
         variants=lambda A, target, sigma: {
             "FLE is the RMS length of the 3-D localisation error, sqrt(3) sigma, not sigma "
             "(one axis)": (_tre(A, target, sigma)[0] / math.sqrt(3),),
             "the first term alone, FLE / sqrt(N): the term of the target's distance from the "
             "principal axes is missing": (np.array(math.sqrt(3) * sigma / math.sqrt(len(A))),),
             "this is TRE squared; the question asks for the RMS TRE": (
                 _tre(A, target, sigma)[0] ** 2,)},
         forbidden=lambda: _library("registration", "tre_expected", "registration_covariance"),
         tol=1e-5)


# ---------------------------------------------------------------------------------------------
# Exercise 23: an EKF update on SO(3), with the reset


GRAVITY = np.array([0.0, 0.0, -9.81])


def _ekf_case(rng, edge):
    R_true = so3.random(rng)
    P = random_covariance(rng, 3, 0.2)
    R = R_true @ so3.exp(rng.multivariate_normal(np.zeros(3), P))
    sigma = rng.uniform(0.2, 1.0)
    y = R_true.T @ GRAVITY + rng.normal(size=3) * sigma
    if edge:
        y = R.T @ GRAVITY  # no innovation: the update leaves the mean where it is
    return ("zero innovation" if edge else "random state and measurement"), (
        R, P, GRAVITY.copy(), y, np.array(sigma))


def _ekf_pieces(R, P, g, y, sigma, sign=1.0):
    H = sign * jacobian(lambda d: (R @ so3.exp(d)).T @ g, np.zeros(3))
    S = H @ P @ H.T + sigma ** 2 * np.eye(3)
    K = P @ H.T @ np.linalg.inv(S)
    delta = K @ (y - R.T @ g)
    P_post = (np.eye(3) - K @ H) @ P
    return delta, P_post


def _reset_jacobian(delta):
    """d/d e Log(Exp(delta)^-1 Exp(delta + e)) at 0: the error about the new mean."""
    return jacobian(lambda e: so3.log(so3.exp(delta).T @ so3.exp(delta + e)), np.zeros(3))


def _ekf_update(R, P, g, y, sigma, sign=1.0):
    delta, P_post = _ekf_pieces(R, P, g, y, sigma, sign)
    G = _reset_jacobian(delta)
    return R @ so3.exp(delta), G @ P_post @ G.T


def _ekf_variants(R, P, g, y, sigma):
    delta, P_post = _ekf_pieces(R, P, g, y, sigma)
    G = _reset_jacobian(delta)
    return {
        "the reset is missing: after moving the mean to R Exp(delta) the covariance must be "
        "carried to the new mean, P <- J_r(delta) P J_r(delta)^T": (R @ so3.exp(delta), P_post),
        "the reset uses J_r(delta)^T (or J_l) where J_r(delta) belongs": (
            R @ so3.exp(delta), G.T @ P_post @ G),
        "H has the wrong sign: d/d delta (R Exp(delta))^T g = +skew(R^T g)": _ekf_update(
            R, P, g, y, sigma, -1.0),
        "the correction is applied on the left, Exp(delta) R; the error is on the right": (
            so3.exp(delta) @ R, None)}


question("ekf_update", parts=(Part("R", (3, 3)), Part("P", (3, 3))), case=_ekf_case,
         reference=_ekf_update, variants=_ekf_variants,
         forbidden=lambda: _library("estimation", "update", "reset", "reset_jacobian", "gain",
                                    "joseph", "innovation_covariance"), tol=1e-6)


def _predict_case(rng, edge):
    R, P = so3.random(rng), random_covariance(rng, 3, 0.1)
    w = np.zeros(3) if edge else rng.normal(size=3)
    return ("the body at rest" if edge else "random rates"), (
        R, P, w, np.array(rng.uniform(0.05, 0.5)), random_covariance(rng, 3, 0.02))


def _predict_jacobians(w, dt):
    """d/d(eps, n) of Log(Exp(w dt)^-1 Exp(eps) Exp(w dt + n)) at 0: the error after the step."""
    step = so3.exp(w * dt)

    def after(x):
        return so3.log(step.T @ so3.exp(x[:3]) @ so3.exp(w * dt + x[3:]))
    J = jacobian(after, np.zeros(6))
    return J[:, :3], J[:, 3:]


def _ekf_predict(R, P, w, dt, Q):
    E, G = _predict_jacobians(w, dt)
    return R @ so3.exp(w * dt), E @ P @ E.T + G @ Q @ G.T


question("ekf_predict", parts=(Part("R", (3, 3)), Part("P", (3, 3))), case=_predict_case,
         reference=_ekf_predict,
         variants=lambda R, P, w, dt, Q: (lambda E, G, Rn: {
             "the error is carried by Exp(omega dt) where Exp(omega dt)^T belongs": (
                 Rn, E.T @ P @ E + G @ Q @ G.T),
             "the increment noise must be carried by J_r(omega dt); here Q is added as it is": (
                 Rn, E @ P @ E.T + Q),
             "the covariance is not carried across the step: P + Q is the covariance of a "
             "left error": (Rn, P + Q),
             "the increment is applied on the left, Exp(omega dt) R; the rates are in the "
             "body frame": (so3.exp(w * dt) @ R, None)})(
                 *_predict_jacobians(w, dt), R @ so3.exp(w * dt)),
         forbidden=lambda: _library("estimation", "predict"), tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 24: covariances and planes in another frame


def _cov_frame_case(rng, edge):
    T = random_pose(rng, 2.0)
    S = random_covariance(rng, 3, 0.5)
    if edge:
        S = np.diag([1.0, 1e-6, 1e-6])  # a needle-shaped uncertainty: its axis must turn
    return ("a needle-shaped covariance" if edge else "random frame and covariance"), (T, S)


def _cov_in_frame(T_ab, S_b):
    """The covariance in A of points p_a = T_ab p_b: the sample covariance of mapped samples
    would do; exactly, the second moment of the linear map's image, from its Jacobian."""
    J = jacobian(lambda p: se3.act(T_ab, p), np.zeros(3))
    return (J @ S_b @ J.T,)


question("covariance_in_frame", parts=(Part("", (3, 3)),), case=_cov_frame_case,
         reference=_cov_in_frame,
         variants=lambda T, S: {
             "this is R^T S R: the covariance turns with R_ab, S_a = R_ab S_b R_ab^T": (
                 T[:3, :3].T @ S @ T[:3, :3],),
             "only one side is rotated (R S): a covariance is carried by R on both sides": (
                 T[:3, :3] @ S,),
             "the covariance was left as it is: it must turn with the frame": (S,)},
         tol=1e-8)


def _plane_case(rng, edge):
    T = random_pose(rng, 2.0)
    if edge:
        T[:3, 3] = 0.0
    n = random_unit(rng)
    return ("the frames share their origin" if edge else "random frame and plane"), (
        T, n, np.array(rng.normal() * 2.0))


def _plane_in_frame(T_ab, n_b, d_b):
    """The plane {x : n . x = d} mapped by T_ab, found from three of its points."""
    u = np.cross(n_b, X_AXIS if abs(n_b[0]) < 0.9 else Y_AXIS)
    v = np.cross(n_b, u)
    pts = se3.act(T_ab, np.stack([d_b * n_b, d_b * n_b + u, d_b * n_b + v]))
    n = np.cross(pts[1] - pts[0], pts[2] - pts[0])
    n /= np.linalg.norm(n)
    if n @ (T_ab[:3, :3] @ n_b) < 0:  # keep the side the normal points to
        n = -n
    return n, np.array(n @ pts[0])


question("plane_in_frame", parts=(Part("n_a", (3,)), Part("d_a", ())), case=_plane_case,
         reference=_plane_in_frame,
         variants=lambda T, n, d: (lambda na, da: {
             "d must change with the origin: d_a = d_b + n_a . p_ab": (na, np.array(d)),
             "the term n_a . p_ab has the wrong sign": (na, np.array(2 * d - da)),
             "the normal was turned with R_ab^T; it turns with R_ab like any direction": (
                 T[:3, :3].T @ n, None)})(*_plane_in_frame(T, n, d)),
         tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Exercise 25: axis-angle, and the angle between two rotations


def _rodrigues_case(rng, edge):
    u = random_unit(rng)
    theta = (np.pi if rng.random() < 0.5 else 1e-9) if edge else rng.uniform(0.1, 3.0)
    return (f"theta = {theta:.3g}" if edge else "random axis and angle"), (u, np.array(theta))


question("rodrigues", parts=(Part("", (3, 3)),), case=_rodrigues_case,
         reference=lambda u, theta: (so3.exp(u * theta),),
         variants=lambda u, theta: {
             "this is R^T, the turn the other way (the sine term has the wrong sign)": (
                 so3.exp(-u * theta),),
             "theta was converted from degrees, but it is already in radians": (
                 so3.exp(u * np.radians(theta)),),
             "the (1 - cos theta) skew(u)^2 term is missing": (
                 np.eye(3) + math.sin(theta) * so3.hat(u),)},
         forbidden=lambda: [so3.exp, so3.from_axis_angle, se3.exp, _quat().to_matrix,
                            _quat().exp], tol=1e-10)


def _angle_case(rng, edge):
    R1 = so3.random(rng)
    theta = 10 ** rng.uniform(-9, -6) if edge else rng.uniform(0.1, 3.0)
    return (f"rotations {theta:.1e} apart" if edge else "random rotations"), (
        R1, R1 @ rot(random_unit(rng), theta))


question("angle_between", parts=(Part("", ()),),
         case=_angle_case,
         reference=lambda R1, R2: (np.array(np.linalg.norm(so3.log(R1.T @ R2))),),
         variants=lambda R1, R2: (lambda th: {
             "the angle is in degrees; work in radians": (np.degrees(th),),
             "this is the chordal distance ||R1 - R2||_F, not the angle": (
                 np.array(np.linalg.norm(R1 - R2)),),
             "arccos((tr - 1) / 2) loses its digits for small angles: use atan2 of the sine "
             "(from the antisymmetric part) and the cosine": (
                 np.array(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1))),)})(
             np.linalg.norm(so3.log(R1.T @ R2))),
         forbidden=lambda: [so3.log, so3.minus, so3.minus_left, so3.to_axis_angle, se3.log,
                            _quat().from_matrix, _quat().log], tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 26: composing and interpolating quaternions


def _quat_of_axis(u, theta):
    return np.concatenate([[math.cos(theta / 2)], math.sin(theta / 2) * u])


def _compose_q_case(rng, edge):
    qs = [_quat_of_axis(random_unit(rng), rng.uniform(0.1, 3.0)) for _ in range(2)]
    if edge:
        qs[1] = qs[0] * np.array([1.0, -1, -1, -1])  # q_bc undoes q_ab
    return ("q_bc = q_ab^-1" if edge else "random quaternions"), tuple(qs)


def _matrix_of(q):
    """The matrix whose columns are the basis vectors turned by q."""
    return np.stack([_rotate(q, e)[0] for e in np.eye(3)], axis=1)


def _compose_q(q_ab, q_bc):
    """The quaternion of R_ab R_bc, w >= 0, from the matrices (not a quaternion product)."""
    return _quat_of(_matrix_of(q_ab) @ _matrix_of(q_bc))


question("quat_compose", parts=(Part("", (4,)),), case=_compose_q_case, reference=_compose_q,
         variants=lambda q1, q2: {
             "the product is in the reverse order, q_bc q_ab: R_ac = R_ab R_bc": _compose_q(
                 q2, q1),
             "the sign is not canonical: return the quaternion with w >= 0": (
                 -_compose_q(q1, q2)[0],)},
         forbidden=lambda: [_quat().multiply, _quat().left_matrix, _quat().right_matrix,
                            _quat().to_matrix, _quat().from_matrix], tol=1e-9)


def _slerp_case(rng, edge):
    q0 = _quat_of_axis(random_unit(rng), rng.uniform(0.1, 3.0))
    if edge:
        q1 = _quat_of(_matrix_of(q0) @ rot(random_unit(rng), 1e-9))[0]
        desc = "quaternions 1e-9 apart"
    else:
        q1 = _quat_of_axis(random_unit(rng), rng.uniform(0.1, 3.0))
        desc = "random quaternions"
    if rng.random() < 0.5:
        q1 = -q1  # the same rotation: the interpolation must take the shorter way
    return desc, (q0, q1, np.array(rng.uniform(0.1, 0.9)))


def _slerp_q(q0, q1, t):
    """The quaternion, w >= 0, of R0 Exp(t Log(R0^T R1)): the geodesic of the rotations."""
    R0, R1 = _matrix_of(q0), _matrix_of(q1)
    return _quat_of(R0 @ so3.exp(t * so3.log(R0.T @ R1)))


def _long_slerp(q0, q1, t):
    omega = math.acos(np.clip(q0 @ q1, -1, 1))
    if omega < 1e-6:
        return None
    q = (math.sin((1 - t) * omega) * q0 + math.sin(t * omega) * q1) / math.sin(omega)
    return (q if q[0] >= 0 else -q,)


question("quat_slerp", parts=(Part("", (4,)),), case=_slerp_case, reference=_slerp_q,
         variants=lambda q0, q1, t: {
             "q1 and -q1 are the same rotation: when q0 . q1 < 0 flip q1, or the interpolation "
             "goes the long way round": _long_slerp(q0, q1, t),
             "t and 1 - t are swapped: at t = 0 the result must be q0": _slerp_q(q0, q1, 1 - t)},
         forbidden=lambda: [so3.slerp, so3.exp, so3.log, _quat().exp, _quat().log,
                            _quat().to_matrix, _quat().from_matrix]
         + _library("quaternion", "slerp", "multiply") + _library("so3", "power"), tol=1e-8)


# ---------------------------------------------------------------------------------------------
# Exercise 27: derivatives on SO(3)


def _rot_point_case(rng, edge):
    R = np.eye(3) if edge else so3.random(rng)
    return ("R = I" if edge else "random rotation and point"), (R, rng.normal(size=3))


def _rot_point_jac(R, p, side="right"):
    if side == "right":
        return (jacobian(lambda d: R @ so3.exp(d) @ p, np.zeros(3)),)
    return (jacobian(lambda d: so3.exp(d) @ R @ p, np.zeros(3)),)


question("rotated_point_jacobian", parts=(Part("", (3, 3)),), case=_rot_point_case,
         reference=_rot_point_jac,
         variants=lambda R, p: {
             "this is the Jacobian for a left perturbation, Exp(delta) R p; here it is on the "
             "right, R Exp(delta) p": _rot_point_jac(R, p, "left"),
             "the sign is wrong: d/d delta skew(delta) p = -skew(p)": (
                 -_rot_point_jac(R, p)[0],)},
         tol=1e-7)


def _relative_case(rng, edge):
    R1 = so3.random(rng)
    angle = 1e-8 if edge else rng.uniform(0.2, 2.5)
    return ("R1 and R2 almost equal" if edge else "random rotations"), (
        R1, R1 @ rot(random_unit(rng), angle))


def _relative_jacs(R1, R2):
    J1 = jacobian(lambda d: so3.log((R1 @ so3.exp(d)).T @ R2), np.zeros(3))
    J2 = jacobian(lambda d: so3.log(R1.T @ R2 @ so3.exp(d)), np.zeros(3))
    return J1, J2


question("relative_rotation_jacobians", parts=(Part("J1", (3, 3)), Part("J2", (3, 3))),
         case=_relative_case, reference=_relative_jacs,
         variants=lambda R1, R2: (lambda J1, J2, r: {
             "J1 must carry the perturbation of R1 across R1^T R2: -J_r^-1(r) Exp(r)^T, not "
             "-J_r^-1(r)": (-J2, J2),
             "J_r^-1(r) is missing: these are the Jacobians of first order at r = 0": (
                 -so3.exp(r).T, np.eye(3)),
             "J1 and J2 are swapped": (J2, J1)})(
                 *_relative_jacs(R1, R2), so3.log(R1.T @ R2)),
         forbidden=lambda: [so3.jac_left_inv, so3.jac_left], tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 28: the adjoint and the exponential of SE(3)


def _pose_case(rng, edge):
    T = random_pose(rng, 2.0)
    if edge:
        T[:3, :3] = np.eye(3)
    return ("pure translation" if edge else "random pose"), (T,)


def _adjoint_numeric(T):
    """d/d xi Log(T Exp(xi) T^-1) at 0: the matrix that moves a twist across T."""
    return jacobian(lambda x: se3.log(T @ se3.exp(x) @ se3.inverse(T)), np.zeros(6))


def _swap_halves(A):
    P = np.roll(np.eye(6), 3, axis=0)
    return P @ A @ P.T


ADJ_BLOCKS = (("rho-rho", slice(0, 3), slice(0, 3)), ("rho-phi", slice(0, 3), slice(3, 6)),
              ("phi-rho", slice(3, 6), slice(0, 3)), ("phi-phi", slice(3, 6), slice(3, 6)))

question("se3_adjoint", parts=(Part("", (6, 6), blocks=ADJ_BLOCKS),), case=_pose_case,
         reference=lambda T: (_adjoint_numeric(T),),
         variants=lambda T: (lambda A, R, p: {
             "this adjoint is for the order (phi, rho); the book's twists are (rho, phi)": (
                 _swap_halves(A),),
             "the block skew(p) R has the wrong sign": (A - 2 * np.block(
                 [[np.zeros((3, 3)), so3.hat(p) @ R], [np.zeros((3, 6))]]),),
             "the upper-right block is R skew(p); it is skew(p) R": (np.block(
                 [[R, R @ so3.hat(p)], [np.zeros((3, 3)), R]]),),
             "this is the adjoint of T^-1": (_adjoint_numeric(se3.inverse(T)),)})(
                 _adjoint_numeric(T), T[:3, :3], T[:3, 3]),
         forbidden=lambda: [se3.adjoint], tol=1e-7)


def _twist_case(rng, edge):
    phi = np.zeros(3) if edge else random_unit(rng) * rng.uniform(0.2, 2.8)
    if edge and rng.random() < 0.5:
        phi = random_unit(rng) * 1e-9
    return ("|phi| <= 1e-9" if edge else "random twist"), (
        np.concatenate([rng.normal(size=3), phi]),)


question("se3_exp", parts=(Part("", (4, 4)),), case=_twist_case,
         reference=lambda xi: (se3.exp(xi),),
         variants=lambda xi: {
             "the translation is rho itself: it is J_l(phi) rho (the V matrix)": (
                 frame(so3.exp(xi[3:]), xi[:3]),),
             "the twist was read as (phi, rho); the book's is (rho, phi)": (
                 se3.exp(np.roll(xi, 3)),),
             "the translation is J_r(phi) rho; it is J_l(phi) rho": (
                 frame(so3.exp(xi[3:]), so3.jac_right(xi[3:]) @ xi[:3]),)},
         forbidden=lambda: [se3.exp, se3.plus, se3.plus_left, se3.q_matrix, se3.jac_left,
                            se3.jac_right, _dualquat().exp], tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Exercise 29: one Gauss-Newton step of a small pose graph


def _posegraph():
    from lielib import posegraph
    return posegraph


def _graph_case(rng, edge):
    X1, X2 = random_pose(rng, 1.0), random_pose(rng, 1.0)
    noise = 0.0 if edge else 0.1
    T01 = X1 @ se3.exp(rng.normal(size=6) * noise)
    T12 = se3.inverse(X1) @ X2 @ se3.exp(rng.normal(size=6) * noise)
    T02 = X2 @ se3.exp(rng.normal(size=6) * noise)
    # The start is off the measurements, so the step has work to do.
    X1s, X2s = X1 @ se3.exp(rng.normal(size=6) * 0.2), X2 @ se3.exp(rng.normal(size=6) * 0.2)
    return ("consistent measurements" if edge else "noisy measurements"), (
        T01, T12, T02, X1s, X2s)


def _graph_residual(T01, T12, T02, X1, X2):
    e = _posegraph().edge_error
    I = np.eye(4)
    return lambda d: np.concatenate([
        e(T01, I, X1 @ se3.exp(d[:6])), e(T12, X1 @ se3.exp(d[:6]), X2 @ se3.exp(d[6:])),
        e(T02, I, X2 @ se3.exp(d[6:]))])


def _graph_delta(T01, T12, T02, X1, X2):
    r = _graph_residual(T01, T12, T02, X1, X2)
    J = jacobian(r, np.zeros(12))
    return -np.linalg.solve(J.T @ J, J.T @ r(np.zeros(12)))


def _graph_step(T01, T12, T02, X1, X2, side="right", sign=1.0):
    d = sign * _graph_delta(T01, T12, T02, X1, X2)
    if side == "right":
        return X1 @ se3.exp(d[:6]), X2 @ se3.exp(d[6:])
    return se3.exp(d[:6]) @ X1, se3.exp(d[6:]) @ X2


def _graph_first_order(T01, T12, T02, X1, X2):
    """The step with J_r^-1(e) taken as I (a wrong answer)."""
    pg = _posegraph()
    I = np.eye(4)
    e = [pg.edge_error(T01, I, X1), pg.edge_error(T12, X1, X2), pg.edge_error(T02, I, X2)]
    D = se3.inverse(X1) @ X2
    J = np.zeros((18, 12))
    J[0:6, 0:6] = np.eye(6)
    J[6:12, 0:6], J[6:12, 6:12] = -se3.adjoint(se3.inverse(D)), np.eye(6)
    J[12:18, 6:12] = np.eye(6)
    d = -np.linalg.solve(J.T @ J, J.T @ np.concatenate(e))
    return X1 @ se3.exp(d[:6]), X2 @ se3.exp(d[6:])


question("pose_graph_step", parts=(Part("X1", (4, 4)), Part("X2", (4, 4))), case=_graph_case,
         reference=_graph_step,
         variants=lambda *a: {
             "the update is applied on the left, Exp(d) X; the Jacobians are for X Exp(d)":
                 _graph_step(*a, side="left"),
             "the step has the wrong sign: solve J^T J d = -J^T e": _graph_step(*a, sign=-1.0),
             "J_r^-1(e) of each edge is missing (taken as the identity)":
                 _graph_first_order(*a)},
         forbidden=lambda: [_posegraph().edge_jacobians, _posegraph().normal_equations,
                            _posegraph().optimize, _posegraph().retract], tol=1e-6)


# ---------------------------------------------------------------------------------------------
# Exercise 30: the pose of a dual quaternion, and dual-quaternion linear blending


def _dq_random_sign(rng, dq):
    return dq if rng.random() < 0.5 else -dq


def _dq_pose_case(rng, edge):
    desc, (T,) = _dq_case(rng, edge)
    return desc, (_dq_random_sign(rng, _dualquat().from_matrix(T)),)


def _dq_pose(dq):
    """The pose of dq by the definition q_d = 1/2 t q_r solved for t, not the closed form:
    R from the real part, t by least squares on the linear map t -> 1/2 t q_r (its range is
    orthogonal to q_r, so a dual part with a component along q_r keeps only the rest)."""
    qr, qd = dq[:4], dq[4:]
    M = np.stack([0.5 * _quat().multiply(np.concatenate([[0.0], e]), qr) for e in np.eye(3)],
                 axis=1)
    return (frame(_matrix_of(qr), np.linalg.lstsq(M, qd, rcond=None)[0]),)


def _dq_translation_variant(dq, side):
    """The pose with t read as vec(2 q_d q_r*) or, wrongly, vec(2 q_r* q_d)."""
    q = _quat()
    qr, qd = dq[:4], dq[4:]
    t = 2 * (q.multiply(qd, q.conjugate(qr)) if side == "right"
             else q.multiply(q.conjugate(qr), qd))
    return frame(_matrix_of(qr), t[1:])


def _scalar_last_pose(dq):
    """dq read as two scalar-last quaternions (a wrong answer)."""
    qr, qd = np.roll(dq[:4], 1), np.roll(dq[4:], 1)
    qr = qr / np.linalg.norm(qr)
    t = 2 * _quat().multiply(qd, _quat().conjugate(qr))
    return frame(_matrix_of(qr), t[1:])


question("dq_to_pose", parts=(Part("", (4, 4)),), case=_dq_pose_case, reference=_dq_pose,
         variants=lambda dq: (lambda T: {
             "t is the vector part of 2 q_d q_r*; 2 q_r* q_d is R^T t": (
                 _dq_translation_variant(dq, "left"),),
             "the factor 2 of t = 2 q_d q_r* is missing": (frame(T[:3, :3], T[:3, 3] / 2),),
             "the rotation is R^T: the quaternion's matrix was transposed (or q_r* used)": (
                 frame(T[:3, :3].T, T[:3, 3]),),
             "the quaternions are read scalar-last; the book's are (w, x, y, z)": (
                 _scalar_last_pose(dq),)})(_dq_pose(dq)[0]),
         forbidden=lambda: [_dualquat().to_matrix, _dualquat().to_rt, _dualquat().act,
                            _dualquat().log, _dualquat().to_screw], tol=1e-9)


def _dlb_case(rng, edge):
    n = int(rng.integers(2, 5))
    if edge:
        # One pose given twice with opposite signs: the sum vanishes unless signs are aligned.
        dq = _dualquat().from_matrix(random_pose(rng, 2.0))
        return "one pose twice, with opposite signs", (np.stack([dq, -dq]),
                                                       np.array([0.5, 0.5]))
    centre = random_pose(rng, 2.0)
    dqs = np.stack([_dualquat().from_matrix(centre @ se3.exp(rng.normal(size=6) * 0.6))
                    for _ in range(n)])
    signs = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    signs[1] = -signs[0]  # at least one quaternion on the other side of the sphere
    w = rng.uniform(0.2, 1.0, n)
    return f"{n} poses, mixed signs", (dqs * signs[:, None], w / w.sum())


def _dlb(dqs, w):
    """The pose of the weighted sum of the dual quaternions, each with the sign of the first:
    scaled by 1/|q_r|, whose pose :func:`_dq_pose` reads (normalising only removes the part of
    q_d along q_r, which its least squares ignores)."""
    signs = np.where(dqs[:, :4] @ dqs[0, :4] < 0, -1.0, 1.0)
    total = (w * signs) @ dqs
    return _dq_pose(total / np.linalg.norm(total[:4]))


def _blend_pose(total, dual_scale):
    """The pose of a weighted sum (qr, qd): R of qr / |qr|, t = vec(2 qd qr*) / dual_scale."""
    qr, qd = total[:4], total[4:]
    t = 2 * _quat().multiply(qd, _quat().conjugate(qr))[1:] / dual_scale
    return frame(_matrix_of(qr / np.linalg.norm(qr)), t)


def _dlb_variants(dqs, w):
    total = np.sum(w[:, None] * dqs, axis=0)
    signs = np.where(dqs[:, :4] @ dqs[0, :4] < 0, -1.0, 1.0)
    aligned = np.sum((w * signs)[:, None] * dqs, axis=0)
    (T,) = _dlb(dqs, w)
    poses = [_dualquat().to_matrix(d) for d in dqs]
    out = {
        "the dual quaternion was divided by its Euclidean norm over all 8 entries; a unit "
        "dual quaternion needs the dual-number norm, |q_r| + eps (q_r . q_d) / |q_r|": (
            _blend_pose(aligned, aligned[:4] @ aligned[:4] + aligned[4:] @ aligned[4:]),),
        "this blends the rotations and averages the translations apart; DLB blends the whole "
        "dual quaternions, which couples them": (frame(T[:3, :3], sum(
            wi * P[:3, 3] for wi, P in zip(w, poses))),)}
    if np.linalg.norm(total[:4]) > 1e-9:
        out["q and -q are the same pose: give every dual quaternion the sign of the first "
            "(q_1 . q_i >= 0 for the real parts) before the sum"] = (
                _blend_pose(total, total[:4] @ total[:4]),)
    return out


question("dlb", parts=(Part("", (4, 4)),), case=_dlb_case, reference=_dlb,
         variants=_dlb_variants,
         forbidden=lambda: [_dualquat().dlb, _dualquat().normalize, _dualquat().to_matrix,
                            _dualquat().to_rt, _dualquat().sclerp, _dualquat().power,
                            _dualquat().norm], tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Exercise 31: Heun and Crouch-Grossman on SO(3), a rate that depends on the orientation


def _state_rate(W, c):
    """omega(t, R) = W[0] + t W[1] + R^T c: a body rate that turns with the body."""
    return lambda t, R: W[0] + t * W[1] + R.T @ c


def _rate_case(rng, edge):
    W = rng.normal(size=(2, 3))
    h = 0.5 if edge else rng.uniform(0.05, 0.3)
    return ("a long step, h = 0.5" if edge else "random rates"), (
        W, rng.normal(size=3), rng.uniform(0, 1), so3.random(rng), h)


def _lielib_step(method):
    """The reference of a one-step question: lielib.integrate's own step for omega(t, R)."""
    return lambda W, c, t, R, h: (
        getattr(_integ(), method)(_state_rate(W, c), so3, t, R, h),)


def STEP_FORBIDDEN():
    return [_integ().heun_step, _integ().cg3_step, _integ().rkmk4_step, _integ().euler_step,
            _integ().solve]


def _heun(W, c, t, R, h, stage="predicted", side="right"):
    f = _state_rate(W, c)
    v1 = f(t, R)
    X = {"predicted": R @ so3.exp(h * v1), "start": R,
         "left": so3.exp(h * v1) @ R}[stage]
    v2 = f(t + h, X)
    step = so3.exp(h / 2 * (v1 + v2))
    return (R @ step if side == "right" else step @ R,)


question("heun_step", parts=(Part("", (3, 3)),), case=_rate_case,
         reference=_lielib_step("heun_step"),
         variants=lambda W, c, t, R, h: {
             "the second rate must be taken at the predicted point R Exp(h v1); here it is "
             "taken at R": _heun(W, c, t, R, h, stage="start"),
             "the predictor is applied on the left, Exp(h v1) R; the rates are body rates, "
             "R Exp(.)": _heun(W, c, t, R, h, stage="left"),
             "the update is applied on the left, Exp(h/2 (v1 + v2)) R; it is R Exp(.)":
                 _heun(W, c, t, R, h, side="left"),
             "this is one Lie-Euler step R Exp(h v1), not Heun": (
                 R @ so3.exp(h * _state_rate(W, c)(t, R)),)},
         forbidden=STEP_FORBIDDEN, tol=1e-10)


CG3_A21, CG3_A31, CG3_A32 = 3 / 4, 119 / 216, 17 / 108
CG3_B, CG3_C = (13 / 51, -2 / 3, 24 / 17), (0.0, 3 / 4, 17 / 24)


def _cg3(W, c, t, R, h, order="stages", stage3="product", times=True):
    """One Crouch-Grossman 3 step written out, and its typical mistakes."""
    f = _state_rate(W, c)
    cs = CG3_C if times else (0.0, 0.0, 0.0)
    F1 = f(t, R)
    F2 = f(t + cs[1] * h, R @ so3.exp(h * CG3_A21 * F1))
    X3 = (R @ so3.exp(h * CG3_A31 * F1) @ so3.exp(h * CG3_A32 * F2) if stage3 == "product"
          else R @ so3.exp(h * (CG3_A31 * F1 + CG3_A32 * F2)))
    F3 = f(t + cs[2] * h, X3)
    E = [so3.exp(h * b * F) for b, F in zip(CG3_B, (F1, F2, F3))]
    if order == "reversed":
        E = E[::-1]
    return (R @ E[0] @ E[1] @ E[2],)


question("cg3_step", parts=(Part("", (3, 3)),), case=_rate_case,
         reference=_lielib_step("cg3_step"),
         variants=lambda W, c, t, R, h: {
             "the exponentials are multiplied in the reverse order: for body rates the first "
             "stage's factor is the one next to R": _cg3(W, c, t, R, h, order="reversed"),
             "the third stage point is R Exp(h a31 F1) Exp(h a32 F2), a product of two "
             "exponentials, not R Exp(h (a31 F1 + a32 F2))": _cg3(W, c, t, R, h,
                                                                  stage3="sum"),
             "the stages are evaluated at time t; they belong at t + c_i h": _cg3(
                 W, c, t, R, h, times=False),
             "this is RKMK4, not Crouch-Grossman": _lielib_step("rkmk4_step")(W, c, t, R, h)},
         forbidden=STEP_FORBIDDEN, tol=1e-10)


# ---------------------------------------------------------------------------------------------
# Exercise 32: a position fix on SE(3), and the consistency band of the average NEES


def _fix_case(rng, edge):
    T_true = random_pose(rng, 2.0)
    P = random_covariance(rng, 6, 0.1)
    T = T_true @ se3.exp(rng.multivariate_normal(np.zeros(6), P))
    sigma = rng.uniform(0.05, 0.5)
    y = T_true[:3, 3] + rng.normal(size=3) * sigma
    if edge:
        y = T[:3, 3].copy()  # no innovation: the mean stays, the covariance shrinks
    return ("zero innovation" if edge else "random pose and fix"), (T, P, y, np.array(sigma))


def _fix_pieces(T, P, y, sigma, H=None):
    if H is None:
        H = jacobian(lambda d: (T @ se3.exp(d))[:3, 3], np.zeros(6))
    S = H @ P @ H.T + sigma ** 2 * np.eye(3)
    K = P @ H.T @ np.linalg.inv(S)
    return K @ (y - T[:3, 3]), (np.eye(6) - K @ H) @ P


def _se3_reset_jacobian(delta):
    """d/d e Log(Exp(delta)^-1 Exp(delta + e)) at 0 on SE(3), (rho, phi)."""
    return jacobian(lambda e: se3.log(se3.inverse(se3.exp(delta)) @ se3.exp(delta + e)),
                    np.zeros(6))


def _position_update(T, P, y, sigma, H=None, reset="J"):
    delta, P_post = _fix_pieces(T, P, y, sigma, H)
    G = _se3_reset_jacobian(delta)
    G = {"J": G, "JT": G.T, "none": np.eye(6)}[reset]
    return T @ se3.exp(delta), G @ P_post @ G.T


def _position_variants(T, P, y, sigma):
    R, p = T[:3, :3], T[:3, 3]
    Z = np.zeros((3, 3))
    return {
        "the reset is missing: after moving the mean to T Exp(delta) the covariance must be "
        "carried to it, P <- J_r(delta) P J_r(delta)^T": _position_update(
            T, P, y, sigma, reset="none"),
        "H = [0, R] belongs to the order (phi, rho); the book's perturbation is (rho, phi), "
        "H = [R, 0]": _position_update(T, P, y, sigma, H=np.hstack([Z, R])),
        "H = [I, 0] leaves out R: the right perturbation moves the position by R rho":
            _position_update(T, P, y, sigma, H=np.hstack([np.eye(3), Z])),
        "H = [I, -skew(p)] is the Jacobian of a left perturbation Exp(xi) T; here the error "
        "is on the right": _position_update(T, P, y, sigma, H=np.hstack(
            [np.eye(3), -so3.hat(p)])),
        "the reset uses J_r(delta)^T where J_r(delta) belongs": _position_update(
            T, P, y, sigma, reset="JT")}


question("position_update", parts=(Part("T", (4, 4)), Part("P", (6, 6))), case=_fix_case,
         reference=_position_update, variants=_position_variants,
         forbidden=lambda: _library("estimation", "update", "reset", "reset_jacobian", "gain",
                                    "joseph", "innovation_covariance", "position_measurement",
                                    "predict"), tol=1e-6)


def _band_case(rng, edge):
    if edge:
        return "a single run", (int(rng.integers(1, 7)), 1, 0.999)
    return "several runs", (int(rng.integers(1, 7)), int(rng.integers(5, 60)),
                            float(rng.choice([0.9, 0.95, 0.99])))


def _chi2_quantile(p, k):
    """The p-quantile of chi-square(k), as 2 P^-1(k/2, p) of the regularised incomplete gamma
    function (another route than scipy.stats.chi2.ppf)."""
    from scipy.special import gammaincinv
    return 2 * gammaincinv(k / 2, p)


def _nees_band(dof, runs, level):
    k = dof * runs
    return (np.array(_chi2_quantile((1 - level) / 2, k) / runs),
            np.array(_chi2_quantile((1 + level) / 2, k) / runs))


question("nees_band", parts=(Part("lo", ()), Part("hi", ())), case=_band_case,
         reference=_nees_band,
         variants=lambda dof, runs, level: {
             "this is the band of a single run, chi2(dof): the average of the runs' NEES has "
             "runs chi2(runs dof) / runs, a narrower band": (
                 np.array(_chi2_quantile((1 - level) / 2, dof)),
                 np.array(_chi2_quantile((1 + level) / 2, dof))),
             "this is the band of the sum of the runs' NEES; the average divides it by runs": (
                 np.array(_chi2_quantile((1 - level) / 2, dof * runs)),
                 np.array(_chi2_quantile((1 + level) / 2, dof * runs))),
             "the band is two-sided: its ends are the (1 - level)/2 and (1 + level)/2 "
             "quantiles, not 1 - level and level": (
                 np.array(_chi2_quantile(1 - level, dof * runs) / runs),
                 np.array(_chi2_quantile(level, dof * runs) / runs)),
             "this is the normal approximation dof +- z sqrt(2 dof / runs); the band is "
             "exactly chi-square": tuple(np.array(dof + s * stats.norm.ppf((1 + level) / 2)
                                                  * math.sqrt(2 * dof / runs))
                                         for s in (-1, 1))},
         forbidden=lambda: _library("estimation", "average_band"), tol=1e-7)


# ---------------------------------------------------------------------------------------------
# Exercise 33: the covariance of a registration, and one ICP step


def _reg_cov_case(rng, edge):
    n = int(rng.integers(4, 8))
    A = rng.normal(size=(n, 3)) * rng.uniform(20, 60, 3) + rng.normal(size=3) * 100.0
    if edge:
        A[:, 2] = A[0, 2]  # coplanar fiducials, away from the origin
    return (f"{n} coplanar fiducials" if edge else f"{n} fiducials"), (
        A, np.array(rng.uniform(0.2, 1.0)))


def _registration_jacobian(A):
    """d xi / d (noise on the measured fiducials) with T Exp(xi) the registration of B = A + e
    onto A (the true pose the identity: the covariance does not depend on it), by central
    differences of the closed-form SVD registration."""
    def xi(e):
        R, t = _naive_svd_proper(A, A + e.reshape(A.shape))
        return se3.log(frame(R, t))
    return jacobian(xi, np.zeros(A.size), h=1e-5)


def _registration_cov(A, fle_rms, s2=None):
    J = _registration_jacobian(A)
    return (fle_rms ** 2 / 3 * J @ J.T if s2 is None else s2 * J @ J.T,)


def _reg_cov_variants(A, fle_rms):
    (S,) = _registration_cov(A, fle_rms)
    s2, n = fle_rms ** 2 / 3, len(A)
    x = A - A.mean(0)
    L = np.sum(x * x) * np.eye(3) - x.T @ x
    out = {
        "this covariance is for the order (phi, rho); the book's twists are (rho, phi)": (
            _swap_halves(S),),
        "s^2 is the variance of one coordinate, FLE^2 / 3; here FLE^2 is used": (3 * S,),
        "this is the covariance about the fiducials' centroid: rho = delta + a x phi, so the "
        "rho blocks carry the centroid's lever arm": (np.block(
            [[s2 / n * np.eye(3), np.zeros((3, 3))],
             [np.zeros((3, 3)), s2 * np.linalg.inv(L)]]),)}
    if np.linalg.matrix_rank(x.T @ x) == 3:  # coplanar fiducials: sum x x^T is singular
        K, Sp = so3.hat(A.mean(0)), s2 * np.linalg.inv(x.T @ x)
        out["Cov(phi) is s^2 L^-1 with the inertia L = sum (|x|^2 I - x x^T); here "
            "(sum x x^T)^-1 was used"] = (np.block([[s2 / n * np.eye(3) + K @ Sp @ K.T, K @ Sp],
                                                    [Sp @ K.T, Sp]]),)
    return out


question("registration_covariance", parts=(Part("", (6, 6), blocks=ADJ_BLOCKS),),
         case=_reg_cov_case, reference=_registration_cov, variants=_reg_cov_variants,
         forbidden=lambda: _library("registration", "registration_covariance", "tre_expected",
                                    "register", "cross_covariance"), tol=1e-5)


def _icp_case(rng, edge):
    target = rng.normal(size=(40, 3)) * np.array([30.0, 20.0, 10.0])
    idx = rng.choice(40, 15, replace=False)
    truth = frame(so3.exp(rng.normal(size=3) * 0.1), random_unit(rng) * 40.0)
    # source = truth^-1 applied to target points, with noise: truth maps source onto target
    noise = 0.0 if edge else 0.3
    source = se3.act(se3.inverse(truth), target[idx]) + rng.normal(size=(15, 3)) * noise
    start = truth.copy()
    if not edge:
        start = truth @ se3.exp(np.concatenate([rng.normal(size=3), rng.normal(size=3) * 0.05]))
    return ("started at the exact pose" if edge else "started near the truth"), (
        source, target, start[:3, :3].copy(), start[:3, 3].copy())


def _nearest(P, Q):
    """For each point of P the nearest point of Q (brute force)."""
    d = np.sum((P[:, None, :] - Q[None, :, :]) ** 2, axis=-1)
    return Q[np.argmin(d, axis=1)]


def _icp_step(source, target, R, t, moved=True):
    matched = _nearest(source @ R.T + t if moved else source, target)
    return _registration_fit(source, matched)


def _icp_variants(source, target, R, t):
    moved = source @ R.T + t
    dR, dt = _registration_fit(moved, _nearest(moved, target))
    return {
        "the correspondences must be found for the source moved by the current (R, t); here "
        "the unmoved source was matched": _icp_step(source, target, R, t, moved=False),
        "this is the increment that registers the moved source; the new pose composes it "
        "with (R, t): (dR R, dR t + dt)": (dR, dt)}


question("icp_step", parts=(Part("R", (3, 3)), Part("t", (3,))), case=_icp_case,
         reference=_icp_step, variants=_icp_variants,
         forbidden=lambda: _library("registration", "icp", "register", "cross_covariance"),
         tol=1e-7)
