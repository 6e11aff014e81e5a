"""The book as one PDF, printed from the built HTML pages by Chromium and assembled with pypdf.

    python -m tools.pdf [--html _build/html] [--out _build/pdf/book.pdf]

The pages are taken in the book's reading order (the "next" links from the landing page, which
follow the table of contents). Each is opened in headless Chromium as a reader opens it:
MathJax typesets the math (no raw TeX reaches the paper), each 3-D scene is replaced by a
picture of its first view with a line that says where the interactive scene is, the navigation
is hidden and code lines wrap instead of running off the margin; then Chromium prints it
(``page.pdf``). pypdf puts the pieces together behind a table of contents with page numbers and
links, numbers every page, and writes an outline with one entry per part and per chapter.

Why by hand: Jupyter Book 1's PDF routes are LaTeX (a TeX installation of gigabytes, and pages
whose scenes and outputs LaTeX cannot show) or pyppeteer (a Chromium download it cannot make
here); the same Chromium that the page tests drive prints exactly what a reader sees.
"""

import argparse
import base64
import html
import json
import tempfile
import time
import unicodedata
from pathlib import Path
from urllib.parse import urljoin, urlparse

from tools import browser
from tools.build_book import ROOT

HTML = ROOT / "_build" / "html"
OUT = ROOT / "_build" / "pdf" / "book.pdf"
MARGIN = {"top": "16mm", "bottom": "18mm", "left": "16mm", "right": "16mm"}
SCENE_WAIT_MS = 4000  # a scene's viewer loads its bundle and renders its first frame
# Software WebGL on a loaded 2-core machine took 61 s for the first of six scenes on one page.
SHOT_TIMEOUT_MS = 300_000

# What a printed page does not need, and code that must wrap rather than be cut at the margin.
# The theme prints the page's title as plain text ("F_{0,n}" as TeX) and a list of its sections
# above the article, and hides the article's own heading; the printed book opens each chapter
# with the article's heading, typeset by MathJax (the book's contents page lists the chapters).
PRINT_CSS = """
#jb-print-docs-body { display: none !important; }
.bd-main .bd-content .bd-article h1:first-of-type { display: block !important; }
.bd-header, .bd-sidebar-primary, .bd-sidebar-secondary, .bd-footer, .bd-footer-article,
.prev-next-area, .header-article, #pst-back-to-top, .bd-header-announcement,
.search-button-field, .theme-switch-button, .article-header-buttons { display: none !important; }
.bd-main .bd-content .bd-article-container { max-width: 100% !important; }
.bd-page-width { max-width: 100% !important; }
pre, .highlight pre, div.output pre, .cell_output pre {
  white-space: pre-wrap !important; word-break: break-word !important; overflow: visible !important;
}
div.cell_output, div.highlight { overflow: visible !important; max-height: none !important; }
.lielib-wide { overflow: visible !important; }
.lielib-scene-print { width: 100%; border: 1px solid #ccc; }
.lielib-scene-caption { font-size: 0.8em; color: #555; margin: 0.2em 0 1em; }
img { break-inside: avoid; }
"""

# Replace each scene frame by a picture of its first view (taken by the caller) and a line
# that says where the interactive scene lives.
SWAP_SCENE = """([index, data, where]) => {
  const frame = document.querySelectorAll('iframe.lielib-scene')[index];
  const img = document.createElement('img');
  img.src = data; img.className = 'lielib-scene-print';
  const cap = document.createElement('div');
  cap.className = 'lielib-scene-caption';
  cap.textContent = 'Interactive 3-D scene (first view shown): ' + where;
  frame.replaceWith(img);
  img.after(cap);
}"""

# A page's title, and its text outside the formulas.
TITLE = """() => {
  const h = document.querySelector('article h1') || document.querySelector('h1');
  if (!h) return ['', ''];
  const bare = h.cloneNode(true);
  bare.querySelectorAll('.math, mjx-container').forEach(e => e.remove());
  return [h.textContent, bare.textContent];
}"""



def reading_order(html_dir):
    """The pages in the order a reader turns them: the landing page, then "next" links."""
    from html.parser import HTMLParser

    class Next(HTMLParser):
        def __init__(self):
            super().__init__()
            self.href, self.title = None, None

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            if tag == "a" and "right-next" in (a.get("class") or "").split():
                self.href = a.get("href")

    html_dir = Path(html_dir)
    page = html_dir / "book" / "index.html"
    order, seen = [], set()
    while page is not None and page not in seen and page.exists():
        seen.add(page)
        order.append(page)
        parser = Next()
        parser.feed(page.read_text())
        if parser.href is None:
            break
        target = urlparse(urljoin(page.as_uri(), parser.href)).path
        page = Path(target)
    return order


def _part_of(page, html_dir):
    """The part a page belongs to: its caption in the navigation, read from the page."""
    import re
    text = page.read_text()
    # The active entry's caption: the nearest <p class="caption ..."> before the current link.
    current = text.find('class="toctree-l1 current active')
    if current < 0:
        current = text.find("current active")
    captions = list(re.finditer(r'<p aria-level="2" class="caption[^"]*"[^>]*>\s*<span '
                                r'class="caption-text">(.*?)</span>', text[:max(current, 0)]))
    return html.unescape(captions[-1].group(1)).strip() if captions else None


def print_pages(pages, html_dir, folder):
    """Print every page to its own PDF; return [(page, pdf path, title, figures, words)], words
    being the title's text outside its formulas (MathJax's glyphs print as no text)."""
    from playwright.sync_api import sync_playwright

    from tests.pages import ARGS, PROBE, RAW_TEX

    out = []
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=browser.find(), args=ARGS)
        context = b.new_context(viewport={"width": 1000, "height": 1400},
                                device_scale_factor=2)
        for k, page_path in enumerate(pages):
            page = context.new_page()
            page.goto(page_path.as_uri(), wait_until="load")
            raw = page.evaluate(PROBE, list(RAW_TEX))["raw"]
            if raw:
                raise RuntimeError(f"{page_path}: TeX that MathJax did not typeset: {raw[:3]}")
            frames = page.query_selector_all("iframe.lielib-scene")
            if frames:
                page.wait_for_timeout(SCENE_WAIT_MS)
            shots = []
            for frame in frames:
                frame.scroll_into_view_if_needed()
                png = frame.screenshot(type="png", timeout=SHOT_TIMEOUT_MS)
                shots.append("data:image/png;base64," + base64.b64encode(png).decode())
            rel = page_path.relative_to(html_dir).as_posix()
            for i, data in reversed(list(enumerate(shots))):
                page.evaluate(SWAP_SCENE, [i, data, f"{rel} in the HTML book"])
            page.add_style_tag(content=PRINT_CSS)
            page.emulate_media(media="print")
            title, words = page.evaluate(TITLE)
            title, words = title.replace("#", "").strip(), words.replace("#", "").strip()
            figures = page.evaluate("() => document.querySelectorAll('article img').length")
            target = Path(folder) / f"{k:03d}.pdf"
            page.pdf(path=str(target), format="A4", margin=MARGIN, print_background=True)
            page.close()
            out.append((page_path, target, title, figures, words))
        b.close()
    return out


def assemble(printed, parts, out):
    """One PDF: the table of contents, the pages, page numbers, links and the outline."""
    from pypdf import PdfReader, PdfWriter

    readers = [PdfReader(str(pdf)) for _, pdf, *_ in printed]
    counts = [len(r.pages) for r in readers]
    with tempfile.TemporaryDirectory() as tmp:
        toc_pages = 1
        for _ in range(3):  # the table's own length moves every page number after it
            starts, n = [], toc_pages
            for c in counts:
                starts.append(n)
                n += c
            toc_pdf = Path(tmp) / "toc.pdf"
            _print_html(_toc_document(printed, parts, starts), toc_pdf)
            length = len(PdfReader(str(toc_pdf)).pages)
            if length == toc_pages:
                break
            toc_pages = length
        total = toc_pages + sum(counts)
        numbers = Path(tmp) / "numbers.pdf"
        _print_html(_numbers_document(total), numbers)
        writer = PdfWriter()
        for r in [PdfReader(str(toc_pdf))] + readers:
            for pg in r.pages:
                writer.add_page(pg)
        stamps = PdfReader(str(numbers))
        for i, pg in enumerate(writer.pages):
            if i >= toc_pages:  # the table of contents is not numbered
                pg.merge_page(stamps.pages[i])
        _link_toc(writer, toc_pdf, printed, starts)
        parent, current = None, None
        for (page, _, title, *_), part, start in zip(printed, parts, starts):
            if part and part != current:
                parent = writer.add_outline_item(title=part, page_number=start)
                current = part
            writer.add_outline_item(title=title or page.stem, page_number=start,
                                   parent=parent if part else None)
        writer.add_metadata({"/Title": "Rigid-body kinematics under uncertainty"})
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        with open(out, "wb") as f:
            writer.write(f)
    return total


def _toc_document(printed, parts, starts):
    lines, current = [], None
    for (_, _, title, *_), part, start in zip(printed, parts, starts):
        if part and part != current:
            lines.append(f'<div class="part">{html.escape(part)}</div>')
            current = part
        lines.append(f'<div class="entry"><span class="t">{html.escape(title)}</span>'
                     f'<span class="n">{start + 1}</span></div>')
    return f"""<!doctype html><meta charset="utf-8"><style>
body {{ font-family: sans-serif; font-size: 10.5pt; }}
h1 {{ font-size: 18pt; margin-bottom: 0.2em; }}
.sub {{ color: #555; margin-bottom: 1.2em; }}
.part {{ font-weight: bold; margin: 0.8em 0 0.2em; }}
.entry {{ display: flex; justify-content: space-between; margin-left: 1.2em; line-height: 1.5; }}
</style>
<h1>Rigid-body kinematics under uncertainty</h1>
<div class="sub">Printed from the HTML book; 3-D scenes appear as pictures of their first view.
</div>
<h2 style="font-size: 13pt">Contents</h2>
{''.join(lines)}"""


def _numbers_document(total):
    pages = "".join(f'<div class="p"><span>{i + 1}</span></div>' for i in range(total))
    return f"""<!doctype html><meta charset="utf-8"><style>
@page {{ size: A4; margin: 0; }}
body {{ margin: 0; font-family: sans-serif; font-size: 9pt; color: #555; }}
.p {{ height: 297mm; position: relative; page-break-after: always; }}
.p span {{ position: absolute; bottom: 8mm; width: 100%; text-align: center; }}
</style>{pages}"""


def _print_html(document, target):
    from playwright.sync_api import sync_playwright

    from tests.pages import ARGS

    with tempfile.NamedTemporaryFile("w", suffix=".html", delete=False) as f:
        f.write(document)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=browser.find(), args=ARGS)
        page = b.new_page()
        page.goto(Path(f.name).as_uri())
        page.pdf(path=str(target), format="A4", margin=MARGIN, print_background=False)
        b.close()
    Path(f.name).unlink()


def _link_toc(writer, toc_pdf, printed, starts):
    """A link on each entry of the table of contents to the chapter's first page."""
    from pypdf import PdfReader
    from pypdf.annotations import Link

    reader = PdfReader(str(toc_pdf))
    targets = {title: start for (_, _, title, *_), start in zip(printed, starts)}
    for index, pg in enumerate(reader.pages):
        found = []

        def visit(text, cm, tm, font, size, found=found):
            if text.strip():
                found.append((text.strip(), tm[4], tm[5], cm))
        pg.extract_text(visitor_text=visit)
        width = float(pg.mediabox.width)
        for text, x, y, cm in found:
            if text in targets:
                # tm is in the content's user space; cm maps it to the page.
                ys = cm[3] * y + cm[5] if cm else y
                writer.add_annotation(index, Link(rect=(40, ys - 3, width - 40, ys + 11),
                                                  target_page_index=targets[text]))


def build(html_dir=HTML, out=OUT):
    """Print and assemble the book; write beside it ``book.json`` (each chapter's title, first
    page and figures, for :func:`problems`); return (pages, chapters, seconds)."""
    from pypdf import PdfReader

    start = time.monotonic()
    html_dir, out = Path(html_dir), Path(out)
    pages = reading_order(html_dir)
    if not pages:
        raise SystemExit(f"no book at {html_dir}: run `make book` first")
    parts = [_part_of(p, html_dir) for p in pages]
    with tempfile.TemporaryDirectory() as tmp:
        printed = print_pages(pages, html_dir, tmp)
        counts = [len(PdfReader(str(pdf)).pages) for _, pdf, *_ in printed]
        total = assemble(printed, parts, out)
    first = total - sum(counts)
    chapters = []
    for (page, _, title, figures, words), n in zip(printed, counts):
        chapters.append({"page": page.relative_to(html_dir).as_posix(), "title": title,
                         "words": words, "first": first, "pages": n, "figures": figures})
        first += n
    out.with_suffix(".json").write_text(json.dumps({"pages": total, "chapters": chapters},
                                                   indent=1) + "\n")
    return total, len(printed), time.monotonic() - start


#: Names that monospace (code) fonts carry: DejaVu Sans Mono, Liberation Mono, Courier.
MONOSPACE = ("Mono", "Courier")


def _read(pg):
    """A page's text, and its text outside code, from one pass over the page: code is printed
    in a monospace font and may well hold TeX (the source of a formula's LaTeX), prose never
    should. NFKC undoes the ligatures the fonts print ("fi" comes out as one glyph)."""
    runs = []

    def visit(text, cm, tm, font, size):
        name = str(font.get("/BaseFont", "")) if font is not None else ""
        if not any(mark in name for mark in MONOSPACE):
            runs.append(text)
    text = pg.extract_text(visitor_text=visit) or ""
    return (unicodedata.normalize("NFKC", text),
            unicodedata.normalize("NFKC", "".join(runs)))


def problems(pdf_path, chapters):
    """What is wrong with a printed book: chapters missing from the outline or the text, raw
    TeX, a chapter with fewer images than figures, pages without a number."""
    from pypdf import PdfReader

    from tests.pages import RAW_TEX

    reader = PdfReader(str(pdf_path))
    found = []
    titles = set()

    def walk(items):
        for item in items:
            if isinstance(item, list):
                walk(item)
            else:
                titles.add((item.title, reader.get_destination_page_number(item)))
    walk(reader.outline)
    texts, prose = zip(*[_read(pg) for pg in reader.pages]) if reader.pages else ((), ())
    for c in chapters:
        if (c["title"], c["first"]) not in titles:
            found.append(f"no outline entry for {c['title']!r} at page {c['first'] + 1}")
        # Without any white space: a long title breaks its line after a hyphen ("Gauss-").
        flat = "".join("".join(texts[c["first"]:c["first"] + c["pages"]]).split())
        if "".join(c.get("words", c["title"]).split()) not in flat:
            found.append(f"the title {c['title']!r} is not in the text of its pages")
        images = sum(len(pg.images) for pg in reader.pages[c["first"]:c["first"] + c["pages"]])
        if images < c["figures"]:
            found.append(f"{c['page']}: {c['figures']} figures but {images} images printed")
    for i, text in enumerate(prose):
        for mark in RAW_TEX:
            if mark in text:
                found.append(f"page {i + 1}: raw TeX {mark!r}")
    numbered = chapters[0]["first"] if chapters else 0
    for i, text in enumerate(texts[numbered:], start=numbered):
        if str(i + 1) not in text.split()[-3:]:
            found.append(f"page {i + 1} carries no page number")
    return found


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--html", type=Path, default=HTML)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    total, chapters, seconds = build(args.html, args.out)
    print(f"tools.pdf: {args.out}: {total} pages, {chapters} chapters, in {seconds:.0f} s")


if __name__ == "__main__":
    main()
