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


def test_show_typesets_latex_then_the_sympy_expression_then_the_tail():
    x = sp.Symbol("x")
    shown = D.show(r"\Exp(x) = ", sp.exp(x) + 1, r"\quad (\Log)")
    assert shown.data == r"\operatorname{Exp}(x) = e^{x} + 1\quad (\operatorname{Log})"
    assert D.math(r"\sk(a)") == r"\operatorname{skew}(a)"


def test_show_all_returns_what_it_displayed():
    f = D.formula_from("taylor2023cartesian")("display.test", "a test", "slide 1", r"\Exp")
    assert D.show_all(f, f) == (f, f)


def test_formula_from_fills_in_the_chapter_source_unless_told_otherwise():
    formula = D.formula_from("taylor2023cartesian")
    own = formula("display.own", "own source", "slide 2", r"\Log(X)").record()
    other = formula("display.other", "other source", "eq. 5", source="gallo2022lie").record()
    assert own["sources"] == [{"key": "taylor2023cartesian", "where": "slide 2"}]
    assert own["latex"] == r"\operatorname{Log}(X)"
    assert other["sources"] == [{"key": "gallo2022lie", "where": "eq. 5"}]
