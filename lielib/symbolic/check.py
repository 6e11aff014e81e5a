"""The checks a chapter runs on its formulas, and the records the book's appendices are built from.

A chapter declares a formula with :func:`formula` (an id such as ``"so3.rodrigues"``, a one-line
name, the source and where in it the formula stands) and then checks it:

* :func:`identity` -- exact: sympy reduces ``lhs - rhs`` to 0 (see :mod:`.zero`). When it cannot,
  the identity is evaluated with mpmath at random points and the verdict says "checked
  numerically", never "proved"; with ``strict=True`` that is a failure;
* :func:`first_order` -- agreement of the terms up to a given order in small quantities, with
  the leading term of the difference reported (Taylor's small-error algebra);
* :func:`series` -- the Taylor coefficients a numeric code uses near a singular point;
* :func:`agree` -- a lielib function against the sympy expression evaluated with mpmath, on
  random and near-singular inputs;
* :func:`jacobian` -- a Jacobian against central finite differences, with the tolerance taken
  from a Richardson estimate of the finite-difference error;
* :func:`covariance` -- a propagated covariance against Monte Carlo: the eigenvalues of the
  whitened sample covariance against their sampling distribution (and, on request, the coverage
  of a confidence region), at a sample size at which a variance wrong in any one direction fails;
* :func:`replicates` -- independent repetitions of a Monte Carlo experiment against the values
  they should average to, with Student's t on their own spread.

Each returns a :class:`Verdict`, which shows in a notebook as a short line (what was checked,
how, the largest error) and carries a machine-readable record; a failing check raises
:class:`CheckFailed`, so a wrong formula fails the build. Where a source prints something else,
:func:`refute_identity` or :func:`refute_value` produce the evidence and :func:`erratum` records
the slip; an erratum without evidence that refutes the printed version raises.
"""

import html
import json
import math
import re
from dataclasses import dataclass, field
from fractions import Fraction
from statistics import NormalDist

import mpmath
import numpy as np
import sympy as sp
from scipy import stats

from . import zero
from .zero import unit  # noqa: F401  (re-exported: chapters write check.unit(n))

__all__ = [
    "CheckFailed", "Formula", "Verdict", "Erratum", "formula", "unit",
    "identity", "first_order", "series", "agree", "jacobian", "covariance",
    "covariance_sample_size", "covariance_standard_error", "covariance_statistic",
    "covariance_critical", "covariance_power", "whitened_eigenvalues", "eigenvalue_interval",
    "coverage_interval", "replicates",
    "refute_identity", "refute_value", "erratum", "RECORD_CLASS", "SCHEMA",
]

#: ``class`` of the ``<script type="application/json">`` element that holds a record.
RECORD_CLASS = "lielib-record"
#: Version of the record layout, read by the book's Sphinx extension.
SCHEMA = 1
#: Below this relative deviation at every random point, an identity that sympy could not
#: reduce is reported as "checked numerically" (evidence, not proof).
NUMERIC_IDENTITY_TOL = 1e-30

_ID = re.compile(r"^[a-z0-9_]+(\.[a-z0-9_]+)+$")
#: Whose slip an erratum is, as far as the book can tell (the errata appendix explains each).
_KINDS = ("mathematical", "transcription", "typographical", "notational", "cannot tell")
_FORMULAS = {}
_ANCHORS = {}


class CheckFailed(Exception):
    """A check found the formula wrong (or an erratum without evidence); carries the verdict."""

    def __init__(self, message, verdict=None):
        super().__init__(message)
        self.verdict = verdict


def _slug(text):
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _anchor(prefix, key):
    """A page-unique HTML id: the n-th anchor for the same key gets ``-n``."""
    base = f"lielib-{prefix}-{_slug(key)}"
    n = _ANCHORS.get(base, 0) + 1
    _ANCHORS[base] = n
    return base if n == 1 else f"{base}-{n}"


def _script(record):
    # "</" inside a <script> element would end it early; JSON allows the escaped "<\/".
    text = json.dumps(record, ensure_ascii=False, sort_keys=True).replace("</", "<\\/")
    return f'<script type="application/json" class="{RECORD_CLASS}">{text}</script>'


def _math(latex):
    return f'<span class="math notranslate nohighlight">\\({html.escape(latex)}\\)</span>'


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _fmt(x):
    return "0" if x == 0 else f"{x:.2g}"


# ---------------------------------------------------------------------------------------------
# Formulas


@dataclass(eq=False)
class Formula:
    """A formula of the book: id, one-line name, sources ``[(bib key, location), ...]``."""

    id: str
    name: str
    sources: list
    latex: str = ""

    def __post_init__(self):
        self.anchor = f"lielib-formula-{_slug(self.id)}"

    def record(self):
        return {"schema": SCHEMA, "type": "formula", "formula": self.id, "name": self.name,
                "sources": [{"key": k, "where": w} for k, w in self.sources],
                "latex": self.latex, "anchor": self.anchor}

    def _sources_text(self):
        return "; ".join(f"{k}, {w}" for k, w in self.sources)

    def _repr_html_(self):
        formula = f" {_math(self.latex)}" if self.latex else ""
        return (f'<div class="lielib-formula" id="{self.anchor}"><code>{html.escape(self.id)}</code> '
                f"{html.escape(self.name)}{formula} "
                f'<span class="lielib-source">[{html.escape(self._sources_text())}]</span>'
                f"{_script(self.record())}</div>")

    def _repr_markdown_(self):
        return f"`{self.id}` {self.name} [{self._sources_text()}]"

    def __repr__(self):
        return f"Formula({self.id!r}: {self.name} [{self._sources_text()}])"


def formula(id, name, source, where, *, also=(), latex=""):
    """Declare (or look up, when declared identically before) the formula ``id``.

    ``source`` is a key of ``book/references.bib`` and ``where`` the place in it ("slide 35",
    "§5.3, eq. (237)"); ``also`` lists further ``(key, where)`` pairs. A formula that is
    displayed but never checked appears in the appendix as NOT checked.
    """
    if not isinstance(id, str) or not _ID.match(id):
        raise ValueError(f"formula id must look like 'group.name' (lower case, dots), got {id!r}")
    for label, value in (("name", name), ("source", source), ("where", where)):
        if not isinstance(value, str) or not value.strip():
            raise ValueError(f"formula {id}: {label} must be a non-empty string, got {value!r}")
    sources = [(source, where)] + [tuple(p) for p in also]
    if any(len(p) != 2 for p in sources):
        raise ValueError(f"formula {id}: also must hold (key, where) pairs, got {also!r}")
    f = Formula(id, name, sources, latex)
    old = _FORMULAS.get(id)
    if old is not None:
        if (old.name, old.sources, old.latex) != (f.name, f.sources, f.latex):
            raise ValueError(f"formula {id} is already declared differently: {old!r}")
        return old
    _FORMULAS[id] = f
    return f


def _formula(f):
    if isinstance(f, Formula):
        return f
    if isinstance(f, str) and f in _FORMULAS:
        return _FORMULAS[f]
    raise ValueError(f"expected a Formula from check.formula(...) or a declared id, got {f!r}")


# ---------------------------------------------------------------------------------------------
# Verdicts


@dataclass(eq=False)
class Verdict:
    """The outcome of one check: what was checked, how, the largest error, and whether it passed.

    ``status`` is ``"proved"`` (exact, symbolic), ``"numeric"`` (numeric evidence) or
    ``"refuted"`` (evidence that a printed formula is wrong). ``details`` holds the numbers
    behind ``how`` (per-case errors, sample sizes, ...).
    """

    formula: Formula | None
    method: str
    status: str
    what: str
    how: str
    max_error: float | None = None
    tolerance: float | None = None
    passed: bool = True
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        key = self.formula.id if self.formula is not None else f"evidence-{self.method}"
        self.anchor = _anchor("check", key)

    def record(self):
        f = self.formula
        return {
            "schema": SCHEMA, "type": "check", "anchor": self.anchor,
            "formula": f.id if f else None, "name": f.name if f else None,
            "sources": [{"key": k, "where": w} for k, w in f.sources] if f else [],
            "formula_anchor": f.anchor if f else None,
            "method": self.method, "status": self.status, "what": self.what, "how": self.how,
            "max_error": _finite(self.max_error), "tolerance": _finite(self.tolerance),
            "passed": bool(self.passed),
        }

    @property
    def label(self):
        if not self.passed:
            return "✘ FAILED"
        return {"proved": "✔ proved", "numeric": "✔ checked numerically",
                "refuted": "✔ refuted"}[self.status]

    def _error_text(self):
        if self.max_error is None:
            return ""
        word = "deviation" if self.status == "refuted" else "largest error"
        tol = f" (tolerance {_fmt(self.tolerance)})" if self.tolerance is not None else ""
        return f" {word.capitalize()}: {_fmt(self.max_error)}{tol}."

    def text(self):
        fid = f"{self.formula.id}: " if self.formula else ""
        return f"{self.label} [{self.method}] {fid}{self.what}. {self.how}.{self._error_text()}"

    def _repr_html_(self):
        cls = "lielib-verdict" + ("" if self.passed else " failed") + f" {self.status}"
        fid = f"<code>{html.escape(self.formula.id)}</code> " if self.formula else ""
        return (f'<div class="{cls}" id="{self.anchor}"><strong>{html.escape(self.label)}</strong> '
                f"<em>{html.escape(self.method)}</em> {fid}{html.escape(self.what)}. "
                f"{html.escape(self.how)}.{html.escape(self._error_text())}"
                f"{_script(self.record())}</div>")

    def _repr_markdown_(self):
        return self.text()

    def __repr__(self):
        return self.text()


def _finish(verdict):
    """Return a passing verdict; raise :class:`CheckFailed` with its text otherwise."""
    if not verdict.passed:
        raise CheckFailed(verdict.text(), verdict)
    return verdict


def _matrix(x, name):
    if isinstance(x, sp.MatrixBase):
        return sp.Matrix(x)
    if isinstance(x, (list, tuple)):
        return sp.Matrix(x)
    return sp.Matrix([sp.sympify(x)])


def _pair(lhs, rhs):
    L, R = _matrix(lhs, "lhs"), _matrix(rhs, "rhs")
    if L.shape != R.shape:
        raise ValueError(f"lhs has shape {L.shape} but rhs has shape {R.shape}")
    return L, R


# ---------------------------------------------------------------------------------------------
# Symbolic checks


def identity(f, lhs, rhs, *, assume=(), what=None, strict=False, points=40, domain=None,
             dps=50, seed=0):
    """Check ``lhs == rhs`` exactly (matrices entry by entry), under the constraints ``assume``.

    Proved when sympy reduces the difference to 0. Otherwise both sides are evaluated at
    ``points`` random points with mpmath (``dps`` digits): if they agree to
    ``NUMERIC_IDENTITY_TOL`` the verdict is "checked numerically" (a failure when ``strict``),
    and if they differ the check fails and reports where.
    """
    F = _formula(f)
    L, R = _pair(lhs, rhs)
    what = what or F.name
    ok, how = zero.is_zero_matrix(L - R, assume)
    if ok:
        return _finish(Verdict(F, "identity", "proved", what,
                               f"sympy reduced lhs − rhs to 0 exactly ({how})"))
    dev, point, _ = zero.deviation(L, R, assume, domain, points, dps, seed)
    if dev <= NUMERIC_IDENTITY_TOL:
        how = (f"sympy could not reduce lhs − rhs to 0 ({how}); checked numerically to "
               f"{NUMERIC_IDENTITY_TOL:g} at {points} random points with mpmath ({dps} digits)")
        return _finish(Verdict(F, "identity", "numeric", what, how, dev,
                               NUMERIC_IDENTITY_TOL, passed=not strict,
                               details={"strict": strict}))
    how = (f"lhs − rhs is not 0: at {_point_text(point)} the sides differ by "
           f"{dev:.3g} (relative, mpmath {dps} digits)")
    return _finish(Verdict(F, "identity", "numeric", what, how, dev, NUMERIC_IDENTITY_TOL,
                           passed=False, details={"point": point}))


def _point_text(point, limit=6):
    items = list(point.items())[:limit]
    return ", ".join(f"{k} = {v:.6g}" for k, v in items) + (" …" if len(point) > limit else "")


def _symbols(small):
    out = []
    for s in small if isinstance(small, (list, tuple)) else [small]:
        out += list(sp.Matrix(s)) if isinstance(s, sp.MatrixBase) else [s]
    if not out or not all(isinstance(s, sp.Symbol) for s in out):
        raise ValueError(f"small must be symbols or columns of symbols, got {small!r}")
    return out


def first_order(f, lhs, rhs, small, *, order=1, assume=(), what=None, look_ahead=3):
    """Check that ``lhs`` and ``rhs`` agree up to ``order`` in the small quantities ``small``.

    Every small symbol ``s`` becomes ``eps * s``; the Taylor coefficients of ``lhs - rhs`` in
    eps must vanish up to eps**order. The verdict reports the order and the leading term of the
    difference (``verdict.residual``, ``verdict.residual_order``), looked for up to
    ``order + look_ahead``.
    """
    F = _formula(f)
    L, R = _pair(lhs, rhs)
    eps = sp.Dummy("epsilon", positive=True)
    D = (L - R).xreplace({s: eps * s for s in _symbols(small)})
    top = order + look_ahead
    cache = {}
    expanded = D.applyfunc(lambda e: _taylor(e, eps, top, cache))
    what = what or F.name
    for j in range(order + 1):
        C = expanded.applyfunc(lambda e: e.coeff(eps, j))
        ok, how = zero.is_zero_matrix(C, assume)
        if not ok:
            dev, point, _ = zero.deviation(C, sp.zeros(*C.shape), assume)
            how = (f"the order-{j} terms of lhs − rhs do not cancel ({how}); at "
                   f"{_point_text(point)} they are {dev:.3g}")
            return _finish(Verdict(F, "first-order", "proved", what, how, dev, passed=False))
    residual, residual_order = None, None
    for j in range(order + 1, top + 1):
        C = expanded.applyfunc(lambda e: e.coeff(eps, j))
        ok, _ = zero.is_zero_matrix(C, assume)
        if not ok and zero.deviation(C, sp.zeros(*C.shape), assume, points=8)[0] > 1e-40:
            residual = C.applyfunc(lambda e: sp.factor(_presub(e, assume)))
            residual_order = j
            break
    if residual is None:
        tail = f"no difference up to order {top}"
    else:
        tail = f"the difference starts at order {residual_order}"
    how = (f"the terms of lhs − rhs up to order {order} in the small quantities vanish exactly; "
           f"{tail}")
    v = Verdict(F, "first-order", "proved", what, how,
                details={"order": order, "residual_order": residual_order,
                         "residual": sp.latex(residual) if residual is not None else None})
    v.residual, v.residual_order = residual, residual_order
    return _finish(v)


def _taylor(e, eps, order, cache):
    """Taylor polynomial of ``e`` in ``eps`` up to ``eps**order``, term by term.

    Expanding first and expanding each eps-dependent factor once (``cache``) is much faster
    than ``sympy.series`` on a whole matrix entry, whose terms repeat across entries.
    """
    total = []
    for term in sp.Add.make_args(sp.expand(e)):
        coeff, dep = term.as_independent(eps, as_Add=False)
        if dep == 1:
            total.append(term)
            continue
        if dep not in cache:
            base, k = dep.as_base_exp()
            if base == eps and k.is_Integer:
                cache[dep] = dep if k <= order else sp.Integer(0)
            else:
                cache[dep] = sp.series(dep, eps, 0, order + 1).removeO()
        total.append(coeff * cache[dep])
    return sp.expand(sp.Add(*total))


def _presub(e, constraints):
    for c in constraints:
        e = c.presubs(e)
    return e


def series(f, expr, var, coefficients, *, step=2, what=None, rtol=2.0**-52, threshold=None,
           truncation_tol=2.0**-53):
    """Check Taylor coefficients about ``var = 0``: ``expr = sum_k coefficients[k] var**(step k) + ...``.

    Exact coefficients (int, ``Fraction``, sympy rationals) must match exactly, floats to
    ``rtol`` relative; terms of other powers below ``step * len(coefficients)`` must vanish.
    With ``threshold``, the first omitted term at ``var = threshold`` relative to ``expr``
    there must stay below ``truncation_tol``: the series is not cut too early for the range
    where the numeric code uses it.
    """
    F = _formula(f)
    expr = sp.sympify(expr)
    K = len(coefficients)
    if K == 0 or step < 1:
        raise ValueError("series needs at least one coefficient and step >= 1")
    N = step * K
    s = sp.series(expr, var, 0, N + step).removeO()
    what = what or F.name
    if any(t.as_coeff_exponent(var)[1] < 0 for t in sp.Add.make_args(sp.expand(s))):
        how = f"{expr} has a pole at {var} = 0"
        return _finish(Verdict(F, "series", "proved", what, how, passed=False))
    stray = [j for j in range(N) if j % step and s.coeff(var, j) != 0]
    errors = []
    for k, c in enumerate(coefficients):
        exact = s.coeff(var, step * k)
        if isinstance(c, (float, np.floating)):
            ref = float(exact)
            errors.append(abs(c - ref) / abs(ref) if ref else abs(c))
        elif isinstance(c, (int, Fraction, sp.Rational)):
            errors.append(0.0 if sp.Rational(c) == exact else math.inf)
        else:
            raise ValueError(f"coefficient {k} must be a float or an exact rational, got {c!r}")
    worst = max(errors)
    passed = not stray and worst <= rtol
    how = (f"{K} coefficient{'s' if K > 1 else ''} of {var}^({step}k) against sympy's series"
           if step > 1 else f"{K} coefficient{'s' if K > 1 else ''} against sympy's series")
    if stray:
        how += f"; but the powers {stray} have nonzero coefficients"
    details = {"coefficient_errors": errors}
    if threshold is not None:
        x0 = sp.Float(threshold, 30)
        nxt = abs(s.coeff(var, N)) * x0**N
        at = abs(sp.N(expr.subs(var, x0), 30))
        omitted = float(sp.N(nxt / at if at else nxt, 30))
        details["first_omitted_term"] = omitted
        how += (f"; first omitted term at {var} = {threshold:g} is {omitted:.2g} of the value "
                f"(limit {truncation_tol:.2g})")
        passed = passed and omitted <= truncation_tol
    return _finish(Verdict(F, "series", "proved", what, how, worst, rtol, passed, details))


# ---------------------------------------------------------------------------------------------
# Numeric checks


def _flat_args(args):
    flat, shapes = [], []
    for a in args:
        if isinstance(a, sp.MatrixBase):
            flat += list(a)
            shapes.append(a.shape)
        elif isinstance(a, sp.Symbol):
            flat.append(a)
            shapes.append(())
        else:
            raise ValueError(f"args must be symbols or matrices of symbols, got {a!r}")
    return flat, shapes


def _input_values(arrays, shapes, label):
    if len(arrays) != len(shapes):
        raise ValueError(f"case {label!r}: {len(arrays)} arrays for {len(shapes)} arguments")
    columns, n = [], None
    for a, shape in zip(arrays, shapes):
        a = np.asarray(a, dtype=np.float64)
        want = shape if shape == () else ((shape[0],) if shape[1] == 1 else shape)
        if a.shape[1:] != want:
            raise ValueError(f"case {label!r}: an argument has shape {a.shape}, expected (N, *{want})")
        n = a.shape[0] if n is None else n
        if a.shape[0] != n:
            raise ValueError(f"case {label!r}: arguments have different batch sizes")
        columns.append(a.reshape(n, -1))
    return np.concatenate(columns, axis=1), n


def agree(f, expr, args, fn, cases, *, tol=1e-12, dps=40, what=None, name=None):
    """Check the numeric ``fn`` against the sympy ``expr`` on every input of ``cases``.

    ``args`` are the symbols (or matrices of symbols) of ``expr``, in the order ``fn`` takes
    its arguments; ``cases`` maps a label to a tuple of arrays, one per argument, with a leading
    batch dimension (see :mod:`lielib.symbolic.cases`). The reference is ``expr`` evaluated with
    mpmath at ``dps`` digits at the same float64 inputs, so it is exact where float64 closed
    forms cancel. Error per input: ``max |fn - ref| / max(1, max |ref|)``. ``tol`` is a float, a
    dict label -> float, or a callable taking a case's arrays and returning one tolerance per
    input (for a tolerance that follows the condition number). ``name`` says what ``fn`` is.
    """
    F = _formula(f)
    E = _matrix(expr, "expr")
    flat, shapes = _flat_args(args)
    ref_fn = sp.lambdify(flat, list(E), modules="mpmath")
    per_case, passed, total = {}, True, 0
    worst = (-1.0, 0.0, None)  # (error / tolerance, error, tolerance)
    for label, arrays in cases.items():
        values, n = _input_values(arrays, shapes, label)
        arrays = [np.asarray(a, dtype=np.float64) for a in arrays]
        out = np.asarray(fn(*arrays), dtype=np.float64)
        if out.size != n * len(E):
            raise ValueError(f"case {label!r}: fn returned shape {out.shape}, expected {n} x {E.shape}")
        out = out.reshape(n, len(E))
        errs = np.empty(n)
        with mpmath.workdps(dps):
            for i in range(n):
                ref = ref_fn(*[mpmath.mpf(float(v)) for v in values[i]])
                scale = max([mpmath.mpf(1)] + [abs(r) for r in ref])
                errs[i] = float(max(abs(mpmath.mpf(float(o)) - r) for o, r in zip(out[i], ref)) / scale)
        if callable(tol):
            tols = np.broadcast_to(np.asarray(tol(*arrays), dtype=np.float64), (n,))
        else:
            tols = np.full(n, float(tol[label] if isinstance(tol, dict) else tol))
        # error / tolerance, with a zero tolerance demanding an exact result
        ratio = np.where(tols > 0, errs / np.where(tols > 0, tols, 1.0), np.inf)
        ratio = np.where(errs == 0, 0.0, ratio)
        ratio = np.where(np.isfinite(errs), ratio, np.inf)
        i = int(np.argmax(ratio))
        per_case[label] = {"max_error": float(errs.max()), "tolerance": float(tols[i]), "n": n,
                           "worst_ratio": float(ratio[i])}
        passed = passed and bool(ratio.max() <= 1.0) and bool(np.all(np.isfinite(out)))
        total += n
        if ratio[i] > worst[0]:
            worst = (float(ratio[i]), float(errs[i]), float(tols[i]))
    if name is None:
        name = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', 'fn')}".lstrip(".")
    parts = "; ".join(f"{k}: {_fmt(v['max_error'])}" for k, v in per_case.items())
    how = (f"{name} against the formula evaluated with mpmath ({dps} digits) at {total} inputs "
           f"in {len(per_case)} groups, errors relative to max(1, |ref|) — {parts}")
    what = what or f"{name} against the formula, {total} random and near-singular inputs"
    return _finish(Verdict(F, "agreement", "numeric", what, how, worst[1], worst[2],
                           passed, {"cases": per_case}))


def jacobian(f, func, J, points, *, h=1e-3, safety=10.0, what=None):
    """Check ``J(x)`` against central finite differences of ``d -> func(x, d)`` at ``d = 0``.

    ``func(x, d)`` is the output (a vector) at the base point ``x`` perturbed by the tangent step
    ``d`` (for an ordinary function, ``g(x + d)``; on a group, e.g. ``Log(Exp(w)^T Exp(w + d))``).
    Differences with steps h, h/2, h/4 are Richardson-extrapolated; the tolerance at each point
    is ``safety`` times the estimated error of the extrapolation (its change between the two
    finest levels) plus the rounding error ``64 eps max|func| / h``: derived, not guessed.
    """
    F = _formula(f)
    worst, worst_tol, passed, per_point = 0.0, None, True, []
    eps = np.finfo(float).eps
    for x in points:
        Jx = np.atleast_2d(np.asarray(J(x), dtype=np.float64))
        m, n = Jx.shape
        y0 = np.asarray(func(x, np.zeros(n)), dtype=np.float64).reshape(-1)
        if y0.size != m:
            raise ValueError(f"func returns {y0.size} values but J has {m} rows")

        def central(step):
            cols = []
            for i in range(n):
                d = np.zeros(n)
                d[i] = step
                cols.append((np.asarray(func(x, d)).reshape(-1) - np.asarray(func(x, -d)).reshape(-1))
                            / (2 * step))
            return np.stack(cols, axis=1)

        D1, D2, D3 = central(h), central(h / 2), central(h / 4)
        R1, R2 = (4 * D2 - D1) / 3, (4 * D3 - D2) / 3
        scale = max(1.0, float(np.abs(y0).max()))
        tol = safety * (float(np.abs(R1 - R2).max()) + 64 * eps * scale / (h / 4))
        err = float(np.abs(Jx - R2).max())
        per_point.append({"error": err, "tolerance": tol})
        passed = passed and err <= tol
        if worst_tol is None or err / tol > worst / worst_tol:
            worst, worst_tol = err, tol
    how = (f"central differences with h = {h:g}, {h / 2:g}, {h / 4:g}, Richardson-extrapolated, at "
           f"{len(per_point)} points; tolerance = {safety:g} × (estimated extrapolation error "
           f"+ rounding)")
    return _finish(Verdict(F, "jacobian", "numeric", what or F.name, how, worst, worst_tol,
                           passed, {"points": per_point}))


def covariance_standard_error(P, n):
    """Standard deviation of each entry of a sample covariance of ``n`` Gaussian draws of cov ``P``.

    ``Var(S_ij) = (P_ij^2 + P_ii P_jj) / (n - 1)`` (the Wishart distribution of ``(n-1) S``).
    """
    P = np.asarray(P, dtype=np.float64)
    d = np.diag(P)
    return np.sqrt((P * P + np.outer(d, d)) / (n - 1))


def whitened_eigenvalues(S, P):
    """Eigenvalues of ``P^-1/2 S P^-1/2``, ascending: how ``S`` differs from ``P`` direction by direction.

    All equal to 1 when ``S = P``; an eigenvalue ``1 + r`` means that along one direction the
    variance of ``S`` is ``1 + r`` times the variance ``P`` predicts, whatever the scale and the
    orientation of ``P``.
    """
    w, V = np.linalg.eigh(np.asarray(P, dtype=np.float64))
    if w[0] <= 1e-12 * w[-1] or w[-1] <= 0:
        raise ValueError(f"predicted covariance must be positive definite to whiten against, got "
                         f"eigenvalues {w[0]:.3g} ... {w[-1]:.3g} (shape {P.shape}); check the "
                         "covariance on the range of P instead")
    root = V / np.sqrt(w)                                      # P^-1/2 = V diag(w^-1/2) V^T
    W = (root.T @ np.asarray(S, dtype=np.float64) @ root)
    return np.linalg.eigvalsh((W + W.T) / 2)


def _bartlett(m, dof):
    """Bartlett's factor, which makes the likelihood-ratio statistic chi-square to O(dof^-2)."""
    return 1.0 - (2 * m * m + 3 * m - 1) / (6.0 * dof * (m + 1))


def covariance_statistic(lam, n):
    """Likelihood-ratio statistic of ``S = P`` from the whitened eigenvalues ``lam`` of ``n`` draws.

    ``(n - 1) rho sum_i (lam_i - log lam_i - 1)`` with Bartlett's ``rho``: under ``S ~ Wishart(P,
    n - 1) / (n - 1)`` it is chi-square with ``m (m + 1) / 2`` degrees of freedom (Anderson 2003,
    §10.8; Muirhead 1982, Thm 8.4.7). Each term is 0 at ``lam_i = 1`` and grows on both sides.
    """
    lam = np.asarray(lam, dtype=np.float64)
    m, dof = lam.size, n - 1
    return float(dof * _bartlett(m, dof) * np.sum(lam - np.log(lam) - 1.0))


def covariance_critical(m, n, alpha=1e-6):
    """The value of :func:`covariance_statistic` a right ``m x m`` covariance exceeds with probability ``alpha``."""
    return float(stats.chi2.isf(alpha, m * (m + 1) // 2))


def _g_inverse(c):
    """The two roots ``lo < 1 < hi`` of ``lam - log(lam) - 1 = c`` (c > 0)."""
    from scipy.optimize import brentq
    g = lambda x: x - math.log(x) - 1.0 - c
    hi_end = 2.0
    while g(hi_end) < 0:
        hi_end *= 2
    return brentq(g, math.exp(-1.0 - c) / 2, 1.0), brentq(g, 1.0, hi_end)


def eigenvalue_interval(m, n, alpha=1e-6):
    """``(lo, hi)``: a check of ``n`` draws passes only when every whitened eigenvalue lies in it.

    One eigenvalue's own term of :func:`covariance_statistic` must stay below the critical value.
    """
    dof = n - 1
    return _g_inverse(covariance_critical(m, n, alpha) / (dof * _bartlett(m, dof)))


def covariance_power(m, n, resolution, alpha=1e-6):
    """A lower bound on the probability that a variance wrong by ``1 ± resolution`` in one direction fails.

    If the true covariance is ``P^1/2 D P^1/2`` with ``D = diag(1 + r, 1, ...)``, the whitened
    sample variance along that direction is ``(1 + r) chi2_{n-1} / (n - 1)`` exactly, the largest
    whitened eigenvalue is at least that (Rayleigh), and the statistic is at least that
    eigenvalue's own term: the check fails whenever it passes ``hi`` of :func:`eigenvalue_interval`.
    The same holds below for ``1 - r`` and ``lo``; the smaller of the two probabilities is returned.
    """
    dof = n - 1
    lo, hi = eigenvalue_interval(m, n, alpha)
    r = float(resolution)
    up = stats.chi2.sf(hi * dof / (1 + r), dof)
    down = stats.chi2.cdf(lo * dof / (1 - r), dof) if r < 1 else 1.0
    return float(min(up, down))


def covariance_sample_size(m, resolution=0.05, alpha=1e-6, power=0.999):
    """The fewest draws at which a variance wrong by ``1 ± resolution`` in any one direction fails.

    Smallest ``n`` with :func:`covariance_power` ``>= power`` (a bound, so the true power is
    higher: other eigenvalues add to the statistic too). Returns ``(n, critical value)``.
    """
    if not 0 < resolution < 1:
        raise ValueError(f"resolution must lie in (0, 1), got {resolution!r}")
    lo, hi = m + 2, m + 2
    while covariance_power(m, hi, resolution, alpha) < power:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if covariance_power(m, mid, resolution, alpha) >= power else (mid, hi)
    return hi, covariance_critical(m, hi, alpha)


def coverage_interval(n, level, alpha):
    """The counts of ``n`` draws inside a ``level`` region a right Gaussian stays within (two-sided ``alpha``)."""
    return (int(stats.binom.ppf(alpha / 2, n, level)), int(stats.binom.isf(alpha / 2, n, level)))


def covariance(f, func, cov, predicted, *, mean=None, seed=0, resolution=0.05, alpha=1e-6,
               power=0.999, n=None, coverage=None, center=None, what=None):
    """Check a propagated covariance ``predicted`` against Monte Carlo through ``func``.

    Draws ``x ~ N(mean, cov)`` (``n`` from :func:`covariance_sample_size` unless given, seeded),
    computes ``y = func(x)`` batched ((n, k) -> (n, m)) and the sample covariance ``S`` of ``y``.
    The test is on the shape, not entry by entry: the eigenvalues of ``P^-1/2 S P^-1/2``
    (:func:`whitened_eigenvalues`) must all be near 1, judged by the likelihood-ratio statistic
    (:func:`covariance_statistic`, chi-square under a right ``P``) at level ``alpha``; ``n`` is
    chosen so that a variance wrong by ``1 ± resolution`` along any single direction fails with
    probability at least ``power``, however thin that direction is.

    ``coverage`` (a level such as 0.95) adds the test a confidence region makes: the fraction of
    ``y`` inside the ellipsoid ``(y - c)^T P^-1 (y - c) <= chi2_m(level)`` around ``center``
    (default ``func(mean)``) must be a binomial count at that level. It sees a biased mean and
    non-Gaussian tails, which a covariance cannot. The two tests then share ``alpha``.
    The comparison includes the linearization error of ``predicted``: at large noise a
    first-order covariance fails, as it should. The chi-square law of the statistic assumes
    Gaussian ``y``; heavy tails make the sample covariance noisier than that law says, so keep
    the noise small enough for ``y`` to be near Gaussian, and ask for ``coverage`` to see it.
    """
    F = _formula(f)
    cov = np.asarray(cov, dtype=np.float64)
    P = np.asarray(predicted, dtype=np.float64)
    k, m = cov.shape[0], P.shape[0]
    mean = np.zeros(k) if mean is None else np.asarray(mean, dtype=np.float64)
    a_cov = alpha if coverage is None else alpha / 2
    n_needed, _ = covariance_sample_size(m, resolution, a_cov, power)
    n = n_needed if n is None else int(n)
    rng = np.random.default_rng(seed)
    w, V = np.linalg.eigh(cov)
    if w.min() < -1e-12 * max(1.0, w.max()):
        raise ValueError(f"cov is not positive semi-definite (smallest eigenvalue {w.min():.3g})")
    x = mean + (rng.standard_normal((n, k)) * np.sqrt(np.clip(w, 0, None))) @ V.T
    y = np.asarray(func(x), dtype=np.float64)
    if y.shape != (n, m):
        raise ValueError(f"func returned shape {y.shape}, expected {(n, m)}")
    S = np.cov(y, rowvar=False).reshape(m, m)
    lam = whitened_eigenvalues(S, P)
    stat = covariance_statistic(lam, n)
    crit = covariance_critical(m, n, a_cov)
    lo, hi = eigenvalue_interval(m, n, a_cov)
    passed = stat <= crit
    K = m * (m + 1) // 2
    how = (f"{n} seeded Gaussian draws (seed {seed}, Monte Carlo); eigenvalues of P^-1/2 S P^-1/2 "
           f"{' '.join(f'{v:.3f}' for v in lam)} (one alone must lie in [{lo:.3f}, {hi:.3f}]); "
           f"likelihood-ratio statistic {stat:.1f} against {crit:.1f} (chi-square, {K} dof, "
           f"α = {a_cov:g}); a variance wrong by {resolution:g} in one direction fails with "
           f"probability ≥ {covariance_power(m, n, resolution, a_cov):.3g}")
    details = {"n": n, "seed": seed, "eigenvalues": [float(v) for v in lam], "statistic": stat,
               "critical": crit, "interval": [lo, hi], "alpha": a_cov,
               "sample_covariance": S.tolist()}
    if coverage is not None:
        c = np.asarray(func(mean[None, :]), dtype=np.float64).reshape(m) if center is None \
            else np.asarray(center, dtype=np.float64).reshape(m)
        d = y - c
        r2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(P), d)
        inside = int(np.count_nonzero(r2 <= stats.chi2.ppf(coverage, m)))
        k_lo, k_hi = coverage_interval(n, coverage, alpha / 2)
        ok = k_lo <= inside <= k_hi
        passed = passed and ok
        how += (f"; the {100 * coverage:g} % region holds {100 * inside / n:.2f} % of the draws "
                f"(a right Gaussian: {100 * k_lo / n:.2f}-{100 * k_hi / n:.2f} %, binomial, "
                f"α = {alpha / 2:g})")
        details.update(coverage=coverage, inside=inside / n, coverage_interval=[k_lo / n, k_hi / n])
    return _finish(Verdict(F, "covariance", "numeric", what or F.name, how, stat, crit,
                           passed, details))


def replicates(f, values, expected, *, alpha=1e-6, what=None, how=""):
    """Check that independent Monte Carlo replicates ``values`` (R, k) average to ``expected`` (k,).

    Each column is one quantity (say a coverage at one level), each row one independent repetition
    of the whole experiment (a new fit and new test draws), so the rows carry every source of
    noise, including the ones without a closed-form standard error. Column ``j`` passes when
    ``|mean_j - expected_j| <= t * s_j / sqrt(R)``, ``s_j`` the sample standard deviation and
    ``t`` Student's quantile with ``R - 1`` degrees of freedom at ``alpha / (2 k)`` (two-sided,
    Bonferroni over the columns). ``how`` says what one replicate is.
    """
    F = _formula(f)
    v = np.atleast_2d(np.asarray(values, dtype=np.float64))
    e = np.broadcast_to(np.asarray(expected, dtype=np.float64), v.shape[1:])
    R, k = v.shape
    if R < 3:
        raise ValueError(f"replicates needs at least 3 rows (repetitions), got shape {v.shape}")
    t_crit = float(stats.t.isf(alpha / (2 * k), R - 1))
    se = v.std(axis=0, ddof=1) / math.sqrt(R)
    z = np.abs(v.mean(axis=0) - e) / np.maximum(se, 1e-300)
    worst = int(np.argmax(z))
    text = (f"{R} independent Monte Carlo replicates{' of ' + how if how else ''}; means "
            f"{' '.join(f'{x:.4g}' for x in v.mean(axis=0))} against "
            f"{' '.join(f'{x:.4g}' for x in e)}, at most {float(z[worst]):.2f} standard errors of the "
            f"mean against {t_crit:.2f} allowed (Student t, {R - 1} dof, α = {alpha:g} over {k})")
    return _finish(Verdict(F, "Monte Carlo", "numeric", what or F.name, text, float(z[worst]),
                           t_crit, bool(np.all(z <= t_crit)),
                           {"means": v.mean(axis=0).tolist(), "standard_errors": se.tolist(),
                            "t_critical": t_crit}))


# ---------------------------------------------------------------------------------------------
# Errata


def refute_identity(printed, right, *, assume=(), what="the printed formula", points=20,
                    domain=None, dps=50, seed=0, min_deviation=1e-12):
    """Evidence that ``printed`` is wrong: it differs from ``right`` at random points.

    Passes (status "refuted") when the two sides differ by more than ``min_deviation``
    (relative, mpmath ``dps`` digits) at some point, reporting the largest deviation and where;
    raises :class:`CheckFailed` when sympy proves them equal or no point tells them apart.
    """
    P, R = _pair(printed, right)
    ok, how = zero.is_zero_matrix(P - R, assume)
    if ok:
        v = Verdict(None, "refutation", "refuted", what,
                    f"the printed version equals the right one ({how})", 0.0, passed=False)
        return _finish(v)
    dev, point, devs = zero.deviation(P, R, assume, domain, points, dps, seed)
    hits = sum(d > min_deviation for d in devs)
    how = (f"printed − right is not 0 at {hits} of {points} random points (mpmath, {dps} digits); "
           f"largest relative difference {dev:.3g}, at {_point_text(point)}")
    return _finish(Verdict(None, "refutation", "refuted", what, how, dev, min_deviation,
                           dev > min_deviation, {"point": point, "hits": hits}))


def refute_value(printed, computed, *, tol, what="the printed value"):
    """Evidence that printed numbers are wrong: they differ from ``computed`` by more than ``tol``.

    ``tol`` is what printing can explain (e.g. half a unit of the last printed digit).
    """
    p = np.asarray(printed, dtype=np.float64)
    c = np.asarray(computed, dtype=np.float64)
    if p.shape != c.shape:
        raise ValueError(f"printed has shape {p.shape}, computed {c.shape}")
    dev = float(np.abs(p - c).max())
    how = (f"largest |printed − computed| = {dev:.3g} over {p.size} numbers, against {tol:g} "
           "that printing can explain")
    return _finish(Verdict(None, "refutation", "refuted", what, how, dev, tol, dev > tol))


@dataclass(eq=False)
class Erratum:
    """A place where a source prints something the checks refute."""

    source: str
    where: str
    printed: str
    right: str
    kind: str
    evidence: list
    note: str = ""
    support: list = field(default_factory=list)

    def __post_init__(self):
        self.anchor = _anchor("erratum", f"{self.source}-{self.where}")

    def _item_anchors(self):
        # The erratum shows its evidence itself; these ids are page-unique even when the same
        # verdicts are also displayed on their own elsewhere in the chapter.
        return [f"{self.anchor}-evidence-{i + 1}" for i in range(len(self.evidence + self.support))]

    def record(self):
        items = self._item_anchors()
        k = len(self.evidence)
        return {"schema": SCHEMA, "type": "erratum", "anchor": self.anchor,
                "source": self.source, "where": self.where, "printed": self.printed,
                "right": self.right, "kind": self.kind, "note": self.note,
                "evidence": [dict(v.record(), entry_anchor=a) for v, a in zip(self.evidence, items)],
                "support": [dict(v.record(), entry_anchor=a)
                            for v, a in zip(self.support, items[k:])]}

    def _repr_html_(self):
        ev = "".join(f'<li id="{a}">{html.escape(v.text())}</li>'
                     for v, a in zip(self.evidence + self.support, self._item_anchors()))
        note = f" {html.escape(self.note)}" if self.note else ""
        return (f'<div class="lielib-erratum" id="{self.anchor}"><strong>Erratum</strong> '
                f"({html.escape(self.kind)}) in <code>{html.escape(self.source)}</code>, "
                f"{html.escape(self.where)}: prints {_math(self.printed)}; right: "
                f"{_math(self.right)}.{note}<ul>{ev}</ul>{_script(self.record())}</div>")

    def _repr_markdown_(self):
        return (f"**Erratum** ({self.kind}) in {self.source}, {self.where}: prints "
                f"${self.printed}$; right: ${self.right}$. " + " ".join(v.text() for v in self.evidence))

    def __repr__(self):
        return f"Erratum({self.source}, {self.where}: {self.printed!r} -> {self.right!r})"


def erratum(source, where, printed, right, evidence, kind, *, note="", support=()):
    """Record that ``source`` at ``where`` prints ``printed`` (LaTeX) where ``right`` is right.

    ``evidence``: one or more passing verdicts of :func:`refute_identity` or :func:`refute_value`;
    ``kind``: ``"mathematical"`` (wrong as the source states it), ``"typographical"`` (a
    misprint whose intent is clear: a misplaced parenthesis, a wrong operator symbol),
    ``"notational"`` (an ambiguous notation, right under one reading), ``"transcription"``
    (shown to come from the transcribed copy) or ``"cannot tell"`` (wrong in the copy the book
    works from, and the book cannot tell whether the source or the transcription slipped);
    ``support``: verdicts that check the right version. Raises
    :class:`CheckFailed` when evidence is missing or does not refute, ``ValueError`` on a bad kind.
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
    for label, value in (("source", source), ("where", where), ("printed", printed),
                         ("right", right)):
        if not isinstance(value, str) or not value.strip():
            raise ValueError(f"erratum: {label} must be a non-empty string, got {value!r}")
    evidence = [evidence] if isinstance(evidence, Verdict) else list(evidence or [])
    support = [support] if isinstance(support, Verdict) else list(support)
    if not evidence:
        raise CheckFailed(f"erratum in {source}, {where}: no evidence (give a refute_* verdict)")
    for v in evidence:
        if not (isinstance(v, Verdict) and v.status == "refuted" and v.passed):
            raise CheckFailed(f"erratum in {source}, {where}: {v!r} does not refute the printed version")
    for v in support:
        if not (isinstance(v, Verdict) and v.passed and v.status in ("proved", "numeric")):
            raise CheckFailed(f"erratum in {source}, {where}: support {v!r} is not a passing check")
    return Erratum(source, where, printed, right, kind, evidence, note, support)
