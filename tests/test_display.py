"""The chapters' display helpers (lielib.symbolic.display)."""

import pytest
import sympy as sp

from lielib.symbolic import display as D


def test_tex_spells_out_the_short_names_and_nothing_longer():
    assert D.tex(r"\Exp(\xi) = \Ad_X \Log(Y)") == (
        r"\operatorname{Exp}(\xi) = \operatorname{Ad}_X \operatorname{Log}(Y)")
    # A longer command that starts like a short name is someone else's macro.
    assert D.tex(r"\Exponent \skew \sk") == r"\Exponent \skew \operatorname{skew}"
    assert D.tex(r"\Exp", short={}) == r"\Exp"


def test_tex_refuses_what_is_not_latex():
    with pytest.raises(ValueError, match="LaTeX string, got Symbol"):
        D.tex(sp.Symbol("x"))


@pytest.fixture
def shown(monkeypatch):
    """What the helpers display, in order."""
    out = []
    monkeypatch.setattr(D, "_display", out.append)
    return out


def test_show_typesets_latex_then_the_sympy_expression_then_the_tail(shown):
    x = sp.Symbol("x")
    # Nothing returned: a cell ending in show(...) must not display the formula twice.
    assert D.show(r"\Exp(x) = ", sp.exp(x) + 1, r"\quad (\Log)") is None
    assert [m.data for m in shown] == [
        r"\operatorname{Exp}(x) = e^{x} + 1\quad (\operatorname{Log})"]
    assert D.math(r"\sk(a)") == r"\operatorname{skew}(a)"


def test_show_all_displays_each_object_in_order(shown):
    f = D.formula_from("taylor2023cartesian")("display.test", "a test", "slide 1", r"\Exp")
    g = D.formula_from("taylor2023cartesian")("display.test2", "another", "slide 2")
    assert D.show_all(f, g) is None
    assert shown == [f, g]


def test_formula_from_fills_in_the_chapter_source_unless_told_otherwise():
    formula = D.formula_from("taylor2023cartesian")
    own = formula("display.own", "own source", "slide 2", r"\Log(X)").record()
    other = formula("display.other", "other source", "eq. 5", source="gallo2022lie").record()
    assert own["sources"] == [{"key": "taylor2023cartesian", "where": "slide 2"}]
    assert own["latex"] == r"\operatorname{Log}(X)"
    assert other["sources"] == [{"key": "gallo2022lie", "where": "eq. 5"}]


def test_equation_puts_the_equals_sign_between_the_sides(shown):
    D.equation(r"\Log(e^x)", sp.Symbol("x"))
    assert [m.data for m in shown] == [r"\operatorname{Log}(e^x) = x"]
