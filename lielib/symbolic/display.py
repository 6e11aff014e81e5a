"""What the chapters display: formulas typeset from LaTeX and sympy, and the check records.

One place for the helpers every chapter used to define for itself:

* :func:`tex` spells out the book's short operator names (``\\Exp``, ``\\Log``, ``\\Ad``,
  ``\\sk``) so that a chapter writes its LaTeX as compactly as its text;
* :func:`show` displays ``latex`` followed by a sympy expression typeset by sympy, and a tail:
  ``show(r"\\Exp(\\hat w) = ", R)`` shows the equation the cell derived, and
  :func:`equation` is the same with the ``=`` written for it;
* :func:`show_all` displays formulas, verdicts and errata of :mod:`lielib.symbolic.check` one
  after another (each carries the record the verified-formulas and errata appendices read);
* :func:`formula_from` gives a chapter its ``formula(id, name, where, latex)`` with the
  chapter's main source filled in.

They return nothing: a cell that ends with ``show(...)`` shows the formula once, not once more
as the cell's value. :func:`math` gives the LaTeX that :func:`show` displays.
"""

import sympy as sp

from . import check

__all__ = ["SHORT", "tex", "math", "show", "equation", "show_all", "formula_from"]

#: Short operator names the chapters write, and what MathJax is given.
SHORT = {
    r"\sk": r"\operatorname{skew}",
    r"\Exp": r"\operatorname{Exp}",
    r"\Log": r"\operatorname{Log}",
    r"\Ad": r"\operatorname{Ad}",
}


def tex(latex, short=None):
    """``latex`` with the short operator names of ``short`` (default :data:`SHORT`) spelt out.

    A name is replaced only where it is not the start of a longer command (``\\Exp`` in
    ``\\Exponent`` stays), so a chapter's own macros survive.
    """
    if not isinstance(latex, str):
        raise ValueError(f"tex expects a LaTeX string, got {type(latex).__name__}")
    out = latex
    for name, full in (SHORT if short is None else short).items():
        pieces = out.split(name)
        out = pieces[0]
        for piece in pieces[1:]:
            out += (name if piece[:1].isalpha() else full) + piece
    return out


def math(latex, expr=None, tail="", short=None):
    """The LaTeX of ``latex``, then ``expr`` typeset by sympy (if given), then ``tail``."""
    body = "" if expr is None else sp.latex(expr)
    return tex(latex, short) + body + tex(tail, short)


def _display(obj):
    try:
        from IPython.display import display
    except ImportError:  # pragma: no cover - IPython comes with the book's kernel
        return
    display(obj)


def show(latex, expr=None, tail="", short=None):
    """Display ``latex``, then the sympy expression ``expr``, then ``tail`` as one formula."""
    from IPython.display import Math

    _display(Math(math(latex, expr, tail, short)))


def equation(lhs, rhs, short=None):
    """Display the equation ``lhs = rhs``: ``lhs`` LaTeX, ``rhs`` a sympy expression."""
    show(lhs + " = ", rhs, short=short)


def show_all(*objects):
    """Display formulas, verdicts and errata one after another."""
    for obj in objects:
        _display(obj)


def formula_from(source, short=None):
    """A chapter's ``formula(id, name, where, latex, source=source, also=())``.

    It declares a formula with :func:`lielib.symbolic.check.formula`, its source ``source``
    unless the call names another, and its LaTeX passed through :func:`tex`.
    """
    def formula(fid, name, where, latex="", source=source, also=()):
        return check.formula(fid, name, source, where, also=also, latex=tex(latex, short))

    formula.__doc__ = f"Declare a formula; its source is {source!r} unless said otherwise."
    return formula
