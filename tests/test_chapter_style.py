"""The chapters read as a textbook: no code line wider than the page's column, and no
derivation behind the theme's toggle."""

import ast
import re
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
WIDTH = 88  # what the theme's column shows without scrolling sideways
# The exercises' pages (book/exercises/exNN_*.md) are written by tools.exercises from the
# masters in exercises/; they are pages of the book like the others, and a wide line in one is
# fixed in its master (tests/test_exercises.py keeps the pages up to date with the masters).
CHAPTERS = sorted(p for p in BOOK.rglob("*.md")
                  if not any(part.startswith("_") for part in p.parts))
EXERCISE_PAGES = sorted((BOOK / "exercises").glob("ex[0-9][0-9]_*.md"))


def code_lines(text):
    """(line number, line) of every line inside a ```{code-cell} block of a MyST page."""
    inside = False
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("```{code-cell}"):
            inside = True
        elif inside and line.startswith("```"):
            inside = False
        elif inside:
            yield number, line


def wide_lines(text, width=WIDTH):
    return [(n, len(line)) for n, line in code_lines(text) if len(line) > width]


def test_the_exercise_pages_are_checked_too():
    assert len(EXERCISE_PAGES) >= 30 and set(EXERCISE_PAGES) <= set(CHAPTERS)


def test_the_width_check_sees_a_wide_line_and_only_inside_code():
    page = ("# t\n\n" + "x" * 120 + "\n\n```{code-cell} ipython3\n:tags: [hide-input]\n"
            + "y = 1  # " + "z" * 80 + "\nok = 1\n```\n\n" + "w" * 120 + "\n")
    assert wide_lines(page) == [(7, 89)]
    assert wide_lines(page.replace("z" * 80, "z" * 79)) == []


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: str(p.relative_to(BOOK)))
def test_no_code_line_is_wider_than_the_column(chapter):
    wide = wide_lines(chapter.read_text())
    assert not wide, f"{len(wide)} code lines wider than {WIDTH} (line, width): {wide[:10]}"


# The toggle rule. A cell tagged hide-input shows its output but folds its code away, so it may
# hold only the checking plumbing (check.* calls, case dictionaries, Monte Carlo loops, errata);
# the derivation a reader follows and the result it displays stay in view. A hidden cell breaks
# the rule when it
#   1. typesets a formula: Math(...), sp.latex(...), or show(...)/equation(...) whose first
#      argument is LaTeX text (the chapters' show(latex, expr) displays a derived expression;
#      show(formula, verdict, ...) of Part III only displays records and is plumbing);
#   2. derives at its top level: an assignment whose value calls a sympy calculus operation
#      (sp.simplify, sp.diff, sp.series, sp.solve, ... or the methods .diff, .series, .limit,
#      .integrate, .doit, .jacobian);
#   3. states a formula and closes it symbolically: a top-level statement that calls
#      check.formula itself, in a cell that also calls check.identity, check.series or
#      check.first_order - the statement, its sympy derivation and the identity that proves it
#      were written as one block, the form the Part I and II chapters had. (A formula stated
#      inside a helper or a loop over a table of rows, with the rows derived in view above, and a
#      formula checked only numerically, by check.agree, check.jacobian or Monte Carlo, are
#      plumbing: their statement shows in the verdict the hidden cell prints.)
CALCULUS = {"simplify", "diff", "series", "limit", "summation", "integrate", "solve", "expand",
            "trigsimp", "factor", "cancel", "together", "collect", "doit", "linsolve",
            "ratsimp"}
CALCULUS_METHODS = {"diff", "series", "limit", "integrate", "doit", "jacobian"}
SYMBOLIC_CHECKS = {"identity", "series", "first_order"}
# Chapters not yet split this way (strict: the test fails once one of them passes, so the entry
# is removed then). Part IV is being reworked by another engineer this session.
NOT_YET: set[str] = set()


def code_cells(text):
    """(line of the fence, tags, source) of every ```{code-cell} block of a MyST page."""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("```{code-cell}"):
            j, body = i + 1, []
            while j < len(lines) and not lines[j].startswith("```"):
                body.append(lines[j])
                j += 1
            tags = []
            if body and body[0].startswith(":tags:"):
                tags = re.findall(r"[\w-]+", body[0].split(":", 2)[2])
                body = body[1:]
            yield i + 1, tags, "\n".join(body)
            i = j
        i += 1


def _calls(node):
    """(call, name of what it is called on or None, function name) of every call in node."""
    for n in ast.walk(node):
        if isinstance(n, ast.Call):
            f = n.func
            if isinstance(f, ast.Name):
                yield n, None, f.id
            elif isinstance(f, ast.Attribute):
                yield n, getattr(f.value, "id", ""), f.attr


def derivations_in(source):
    """Why the code of a hidden cell holds a derivation (rules 1-3 above); [] if it does not."""
    # IPython magics and shell escapes are not Python
    code = "\n".join(line for line in source.splitlines()
                     if not line.lstrip().startswith(("%", "!")))
    tree = ast.parse(code)
    found = []
    for call, owner, name in _calls(tree):
        latex_first = call.args and isinstance(call.args[0], (ast.Constant, ast.JoinedStr,
                                                              ast.BinOp))
        if ((name in ("show", "equation") and owner is None and latex_first)
                or name == "Math" or (owner == "sp" and name == "latex")):
            found.append(f"line {call.lineno}: typesets a formula with {name}()")
    for st in tree.body:
        if isinstance(st, (ast.Assign, ast.AnnAssign, ast.AugAssign)) and st.value is not None:
            for call, owner, name in _calls(st.value):
                if ((owner == "sp" and name in CALCULUS) or (
                        name in CALCULUS_METHODS and isinstance(call.func, ast.Attribute)
                        and owner not in ("np", "check"))):
                    found.append(f"line {st.lineno}: derives with {name}()")
                    break
    stated = [st.lineno for st in tree.body if isinstance(st, (ast.Expr, ast.Assign))
              and any(o == "check" and n == "formula" for _, o, n in _calls(st))]
    closed = [c.lineno for c, o, n in _calls(tree) if o == "check" and n in SYMBOLIC_CHECKS]
    if stated and closed:
        found.append(f"line {stated[0]}: states a formula and proves it symbolically "
                     f"(line {closed[0]})")
    return found


def hidden_derivations(text):
    """(line of the cell, reasons) of every hide-input cell of a page that holds a derivation."""
    return [(line, why) for line, tags, source in code_cells(text)
            if "hide-input" in tags and (why := derivations_in(source))]


SPLIT = """
```{code-cell} ipython3
R = S.rodrigues(n, theta)
f_rod = check.formula("so3.rodrigues", "Rodrigues", "taylor2023cartesian", "slide 35",
                      latex=r"e^{\\theta K} = I + \\sin\\theta K + (1-\\cos\\theta)K^2")
show(r"e^{\\theta K} = ", R)
```

```{code-cell} ipython3
:tags: [hide-input]
display(f_rod, check.identity(f_rod, R.diff(theta), K * R, what="dR/dθ = K R"))
```
"""


def test_the_toggle_rule_sees_a_hidden_derivation_and_passes_the_split_form():
    assert hidden_derivations(SPLIT) == []
    # the old form: the same code as one cell, all of it behind the toggle
    merged = SPLIT.replace("```\n\n```{code-cell} ipython3\n:tags: [hide-input]\n", "")
    merged = merged.replace("```{code-cell} ipython3\n", "```{code-cell} ipython3\n"
                            ":tags: [hide-input]\n", 1)
    (line, why), = hidden_derivations(merged)
    assert line == 2 and len(why) == 2, why
    assert "typesets" in why[0] and "states a formula" in why[1]
    # each rule alone
    hidden = "```{code-cell} ipython3\n:tags: [hide-input]\n%s\n```\n"
    assert "derives with diff()" in hidden_derivations(
        hidden % "dR = R.diff(theta)")[0][1][0]
    assert "derives with simplify()" in hidden_derivations(
        hidden % "c = sp.simplify(sp.sin(t) ** 2 + sp.cos(t) ** 2)")[0][1][0]
    assert "Math" in hidden_derivations(hidden % "display(Math(sp.latex(R)))")[0][1][0]
    # plumbing passes: numeric checks of a stated formula, verdicts shown, errata, MC loops
    for plumbing in (
            "check.agree(f_rod, R, [n, theta], so3.from_axis_angle, CASES, tol=1e-15)",
            "show(f_rod, check.identity(f_rod, R.T * R, I3))",
            "F = check.formula('x', 'y', 'z', 'w')\ncheck.covariance(F, fn, P, Q, seed=1)",
            "for key, lhs, rhs in rows:\n"
            "    F = check.formula(key, key, 'gallo2022lie', 'Table 8')\n"
            "    display(F, check.identity(F, lhs, rhs))",
            "printed = Rz.subs(t, 0)\nx = float(e.subs(values))",
    ):
        assert hidden_derivations(hidden % plumbing) == [], plumbing
    # a visible cell may derive and typeset as it likes
    assert hidden_derivations(hidden.replace(":tags: [hide-input]\n", "")
                              % "show(r'x = ', sp.simplify(R))") == []


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: str(p.relative_to(BOOK)))
def test_no_derivation_is_hidden_behind_the_toggle(chapter):
    name = str(chapter.relative_to(BOOK))
    if name in NOT_YET:
        pytest.xfail(f"{name} is not yet split into visible derivations and hidden checks")
    found = hidden_derivations(chapter.read_text())
    assert not found, (f"{len(found)} hide-input cells hold a derivation (cell line, why): "
                       f"{found[:5]}")


def test_the_chapters_not_yet_split_still_fail_the_toggle_rule():
    """NOT_YET is kept honest: a chapter that passes must leave the list."""
    for name in NOT_YET:
        assert hidden_derivations((BOOK / name).read_text()), f"{name} passes: remove it"


# The other half of the rule: a cell in view holds no checking plumbing. A visible cell that
# calls a verdict-producing check (check.identity, agree, jacobian, covariance, series,
# replicates, erratum, refute_identity, refute_value) shows the machinery the toggle is for.
# check.formula (the statement), check.unit (an assumption) and check.first_order (whose
# residual a derivation may display) may stay in view.
PLUMBING = {"identity", "agree", "jacobian", "covariance", "series", "replicates", "erratum",
            "refute_identity", "refute_value"}
# Chapters that still show plumbing in view (strict, as NOT_YET): the earlier split of the
# pilot and Part III moved derivations into view but left some checks there.
PLUMBING_IN_VIEW: set[str] = set()


def plumbing_in_view(text):
    """(line of the cell, check functions it calls) of every visible cell that checks."""
    found = []
    for line, tags, source in code_cells(text):
        if {"hide-input", "remove-input", "remove-cell"} & set(tags):
            continue
        code = "\n".join(x for x in source.splitlines()
                         if not x.lstrip().startswith(("%", "!")))
        called = sorted({name for _, owner, name in _calls(ast.parse(code))
                         if owner == "check" and name in PLUMBING})
        if called:
            found.append((line, called))
    return found


def test_the_plumbing_rule_sees_a_check_in_view():
    cell = "```{code-cell} ipython3\n%s\n```\n"
    assert plumbing_in_view(cell % "display(f, check.identity(f, R.T * R, I3))") == [
        (1, ["identity"])]
    assert plumbing_in_view(cell % "f = check.formula('a', 'b', 'c', 'd')\n"
                                   "v = check.first_order(f, lhs, rhs, [a])") == []
    hidden = cell % ":tags: [hide-input]\ncheck.agree(f, R, [n], fn, CASES)"
    assert plumbing_in_view(hidden) == []
    assert plumbing_in_view(SPLIT) == []


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: str(p.relative_to(BOOK)))
def test_no_checking_plumbing_is_in_view(chapter):
    name = str(chapter.relative_to(BOOK))
    found = plumbing_in_view(chapter.read_text())
    if name in PLUMBING_IN_VIEW:
        assert found, f"{name} has no check in view any more: remove it from PLUMBING_IN_VIEW"
        pytest.xfail(f"{name} still shows {len(found)} checking cells in view")
    assert not found, f"{len(found)} visible cells call checks (cell line, calls): {found[:5]}"
