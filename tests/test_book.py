"""The book builds strictly, fails on a failing cell, and its pages work offline in a browser."""

import re
import shutil
import warnings
from pathlib import Path

import pytest

from tests.pages import Browser
from tools import browser
from tools.build_book import ROOT, build

# A tag that would make the reader's browser fetch something from the network.
REMOTE = re.compile(
    r"<(script|img|iframe|audio|video|source|embed)\b[^>]*\bsrc=[\"'](https?:)?//"
    r"|<link\b(?=[^>]*\brel=[\"']?(stylesheet|preload|icon|modulepreload))[^>]*\bhref=[\"'](https?:)?//",
    re.I,
)
REMOTE_CSS = re.compile(r"(@import\s+|url\()\s*[\"']?(https?:)?//", re.I)


def pages(html: Path):
    return sorted(p for p in html.rglob("*.html") if "_static" not in p.parts)


def test_book_builds_strictly(book_html):
    assert (book_html / "index.html").exists()
    assert (book_html / "book" / "preface" / "conventions.html").exists()


def test_no_page_or_stylesheet_points_at_the_network(book_html):
    offenders = [f"{p.relative_to(book_html)}: {m.group(0)[:100]}"
                 for p in pages(book_html) for m in REMOTE.finditer(p.read_text())]
    offenders += [f"{p.relative_to(book_html)}: {m.group(0)}"
                  for p in (book_html / "_static").rglob("*.css")
                  for m in REMOTE_CSS.finditer(p.read_text(errors="replace"))]
    assert not offenders, "pages that load from the network:\n" + "\n".join(offenders)


def test_mathjax_is_local(book_html):
    page = (book_html / "book" / "preface" / "conventions.html").read_text()
    assert "_static/mathjax/tex-chtml.js" in page
    assert (book_html / "_static" / "mathjax" / "tex-chtml.js").exists()
    assert (book_html / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").is_dir()


@pytest.mark.parametrize("cell, fails", [("raise RuntimeError('this formula is wrong')", True),
                                         ("1 + 1", False)])
def test_a_failing_cell_fails_the_build(tmp_path, cell, fails):
    """The default `jupyter-book build` exits 0 on a raising cell; ours must not."""
    for name in ("_config.yml",):
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "book").mkdir()
    shutil.copy(ROOT / "book" / "references.bib", tmp_path / "book" / "references.bib")
    shutil.copytree(ROOT / "book" / "_assets", tmp_path / "book" / "_assets",
                    ignore=shutil.ignore_patterns("mathjax", "meshcat"))
    shutil.copytree(ROOT / "book" / "_ext", tmp_path / "book" / "_ext")  # _config.yml loads it
    (tmp_path / "_toc.yml").write_text("format: jb-book\nroot: book/index\n")
    (tmp_path / "book" / "index.md").write_text(
        "---\njupytext:\n  text_representation:\n    format_name: myst\n"
        "kernelspec:\n  name: python3\n  display_name: Python 3\n---\n"
        f"# One cell\n\n```{{code-cell}} ipython3\n{cell}\n```\n")
    assert (build(execute="force", root=tmp_path) != 0) == fails


@pytest.fixture(scope="module")
def chromium():
    if browser.find() is None:
        msg = ("NO CHROMIUM: the page tests are skipped. Install Debian's `chromium` "
               "(make test does it when run as root).")
        warnings.warn(msg)
        pytest.skip(msg)
    with Browser() as b:
        yield b


def test_pages_render_in_a_real_browser(book_html, chromium, tmp_path):
    reports = [chromium.open(p) for p in pages(book_html)
               if p.name not in ("search.html", "genindex.html")]
    problems = [f"{r.page}: {msg}" for r in reports for msg in r.problems()]
    assert not problems, "\n".join(problems)
    # The conventions page is all formulas: MathJax must have typeset every one of them.
    conv = next(r for r in reports if r.page.endswith("conventions.html"))
    assert conv.math > 20


def test_the_page_test_catches_raw_tex_and_network(chromium, tmp_path):
    """The page test itself fails where it should: no MathJax, and a remote script."""
    page = tmp_path / "bad.html"
    page.write_text('<html><body><span class="math">\\(x^2\\)</span>'
                    '<script src="https://cdn.example.invalid/x.js"></script></body></html>')
    report = chromium.open(page, settle_ms=300)
    assert report.raw_tex and report.network
