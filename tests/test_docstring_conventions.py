"""Every public function of lielib that takes or returns a tangent vector, a quaternion or a
covariance says, in its docstring, the order and the side it uses: the mistakes that fail silently
are the ones of convention (issue: a conventions passport)."""

import importlib
import inspect
import re

import pytest

MODULES = ["so3", "se3", "quaternion", "euler", "dual", "dualquat", "uncertainty",
           "confidence", "registration", "integrate", "posegraph", "estimation", "interop",
           "frames"]

QUATERNION_ORDER = re.compile(r"\(w, x, y, z\)|scalar[- ]first|scalar[- ]last|\(x, y, z, w\)"
                              r"|real part first|\(q_?r, q_?d\)|\(\.\.\., 8\)", re.I)
TANGENT_ORDER = re.compile(r"\(rho, ?phi\)|\(omega, ?v\)|\(v, ?omega\)|\(phi, ?rho\)"
                           r"|translation first|rotation first|\(\.\.\., 3\)|\(3,\)"
                           r"|so\(3\)|rotation vector", re.I)
SIDE = re.compile(r"\bright\b|\bleft\b|\blocal\b|\bglobal\b", re.I)

QUATERNION_ARGS = {"q", "q1", "q2", "qr", "qd", "quat", "dq"}
TANGENT_ARGS = {"xi", "tau", "twist", "xis", "delta"}
COVARIANCE_ARGS = {"S", "S1", "S2", "Ss", "Sigma", "cov", "P", "S12", "S_joint"}
#: Modules whose covariances are covariances of a pose or rotation perturbation.
POSE_MODULES = {"uncertainty", "confidence", "estimation", "interop", "registration",
                "posegraph"}


#: Functions the rule would ask, that carry no convention to state, and why.
EXEMPT = {
    "confidence.principal_axes": "a generic symmetric matrix, no perturbation",
    "confidence.ellipsoid_surface": "a generic 3x3 covariance of points",
    "confidence.mahalanobis2": "a generic covariance of vectors",
    "estimation.nis": "S is the innovation covariance, in measurement space",
    "frames.line_from_points": "p and q are points, not quaternions",
}


def public_functions():
    for name in MODULES:
        try:
            module = importlib.import_module(f"lielib.{name}")
        except ImportError:
            continue
        names = getattr(module, "__all__", [n for n in vars(module) if not n.startswith("_")])
        for fname in names:
            f = getattr(module, fname, None)
            if callable(f) and not inspect.isclass(f) and getattr(
                    f, "__module__", "").startswith("lielib"):
                yield f"{name}.{fname}", name, f


def _params(f):
    try:
        return set(inspect.signature(f).parameters)
    except (TypeError, ValueError):
        return set()


def requirements(module, name, f):
    """The statements ``f``'s docstring owes: [(what, pattern)]."""
    doc = inspect.getdoc(f) or ""
    params = _params(f)
    short = name.split(".")[-1]
    need = []
    if module in ("quaternion", "dualquat") or params & QUATERNION_ARGS or re.search(
            r"quaternion", doc, re.I):
        need.append(("quaternion order", QUATERNION_ORDER))
    if module in ("se3", "uncertainty", "posegraph", "estimation", "confidence", "interop") and (
            params & TANGENT_ARGS or re.search(r"tangent|twist", doc, re.I)):
        need.append(("tangent order", TANGENT_ORDER))
    pose_covariance = module in POSE_MODULES and params & COVARIANCE_ARGS
    jacobian = short.startswith("jac") or short in ("plus", "minus", "plus_left", "minus_left")
    if pose_covariance or (jacobian and module in ("so3", "se3", "uncertainty")):
        need.append(("perturbation side", SIDE))
    return doc, need


ALL = list(public_functions())
CASES = [c for c in ALL if c[0] not in EXEMPT]


def test_every_exemption_names_a_public_function():
    assert set(EXEMPT) <= {name for name, _, _ in ALL}


def test_the_rule_is_not_vacuous():
    assert len(CASES) > 100
    assert sum(bool(requirements(m, n, f)[1]) for n, m, f in CASES) > 50


@pytest.mark.parametrize("name, module, f", CASES, ids=[c[0] for c in CASES])
def test_docstring_states_order_and_side(name, module, f):
    doc, need = requirements(module, name, f)
    missing = [what for what, pattern in need if not pattern.search(doc)]
    assert not missing, f"{name}: the docstring does not state its {', '.join(missing)}"


def test_the_rule_catches_a_silent_docstring():
    def compose(T1, S1, T2, S2):
        """Compose two uncertain poses."""
    _, need = requirements("uncertainty", "uncertainty.compose", compose)
    assert [w for w, p in need if not p.search(inspect.getdoc(compose))] == [
        "perturbation side"]
