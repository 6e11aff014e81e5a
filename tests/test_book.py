"""The book builds strictly, fails on a failing cell, and its pages work offline in a browser."""

import re
import shutil
import warnings
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from tests.pages import DOWNLOADS, NAVIGATION, Browser, evaluate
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
    """The page test itself fails where it should: no MathJax, TeX that Markdown cut out of its
    formula, and a remote script; TeX in code is no fault."""
    page = tmp_path / "bad.html"
    page.write_text('<html><body><span class="math">\\(x^2\\)</span>'
                    '<script src="https://cdn.example.invalid/x.js"></script></body></html>')
    report = chromium.open(page, settle_ms=300)
    assert report.raw_tex and report.network
    cut = tmp_path / "cut.html"
    cut.write_text('<html><body><p>held constant: $\\mathbf x_k = F</p><ul><li>G$</li></ul>'
                   '<pre>latex=r"\\frac{a}{b}"</pre></body></html>')
    assert chromium.open(cut, settle_ms=300).raw_tex == ["held constant: $\\mathbf x_k = F"]
    code = tmp_path / "code.html"
    code.write_text('<html><body><pre>latex=r"\\frac{a}{b}"</pre><code>\\mathbf</code></body>'
                    '</html>')
    assert chromium.open(code, settle_ms=300).raw_tex == []


# -- reading the book: the map, the navigation, the notebooks, the API reference --------------

def test_the_landing_page_maps_the_book(book_html):
    page = (book_html / "book" / "index.html").read_text()
    for heading in ("A map of the book", "Three ways through the book"):
        assert heading in page
    for reader in ("A course on kinematics", "A surgical-navigation engineer", "A SLAM engineer"):
        assert reader in page
    assert "<img" in page  # the figure


def test_the_navigation_does_not_repeat_a_caption(book_html, chromium):
    pairs = evaluate(chromium, book_html / "book" / "index.html", NAVIGATION)
    assert len(pairs) >= 4, pairs
    repeated = [cap for cap, first in pairs if first is not None and first == cap]
    assert not repeated, f"captions repeated as their first entry: {repeated}"


def notebook_pages(html: Path):
    """(page, its downloadable notebook) for every page the build offers as a notebook."""
    sources = html / "_sources"
    return [(html / nb.relative_to(sources).with_suffix(".html"), nb)
            for nb in sorted(sources.rglob("*.ipynb"))]


def test_every_chapter_is_offered_as_a_notebook(book_html, chromium):
    offered = notebook_pages(book_html)
    chapters = [p for p in pages(book_html) if "/book/part" in p.as_posix()
                and not p.name == "index.html"]
    assert chapters and {p for p, _ in offered} >= set(chapters)
    for page, nb in offered[:3] + [o for o in offered if o[0] in chapters[:2]]:
        links = dict(evaluate(chromium, page, DOWNLOADS))
        assert ".ipynb" in links, f"{page}: no .ipynb in the download menu ({links})"
        target = Path(links[".ipynb"].removeprefix("file://"))
        assert target.resolve() == nb.resolve()
        notebook = nbformat.read(target, as_version=4)  # opens as JSON, validates as a notebook
        nbformat.validate(notebook)
        assert any(c.cell_type == "code" for c in notebook.cells)


@pytest.mark.parametrize("name", ["book/index", "book/part1/rotations-about-an-axis"])
def test_a_downloaded_notebook_runs_next_to_lielib(book_html, tmp_path, name):
    """As a student would: the notebook alone in an empty folder, run from the top."""
    nb_path = book_html / "_sources" / f"{name}.ipynb"
    if not nb_path.exists():
        pytest.skip(f"{name} is not in this build")
    notebook = nbformat.read(shutil.copy(nb_path, tmp_path), as_version=4)
    NotebookClient(notebook, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs]
    assert outputs and not any(o.output_type == "error" for o in outputs)


def test_the_api_reference_links_functions_to_their_derivations(book_html):
    api = book_html / "book" / "appendices" / "api"
    modules = ("so3", "se3", "quaternion", "euler", "dual", "dualquat", "uncertainty",
               "confidence", "interop", "integrate", "frames", "registration", "posegraph", "screw", "estimation")
    for m in modules:
        page = (api / f"{m}.html").read_text()
        assert f'id="module-lielib.{m}"' in page and 'class="sig-name descname"' in page
    derived = re.findall(r'lielib-derived-in">.*?href="([^"]+)"', (api / "so3.html").read_text())
    if (book_html / "book" / "part1" / "rotations-about-an-axis.html").exists():
        assert derived
        for link in derived:  # each goes to a verdict that exists in its chapter
            page, anchor = link.split("#")
            assert f'id="{anchor}"' in (api / page).resolve().read_text(), link
        chapter = (book_html / "book" / "part1" / "rotations-about-an-axis.html").read_text()
        assert "lielib-api-link" in chapter
