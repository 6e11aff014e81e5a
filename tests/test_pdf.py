"""`make pdf`: the book printed from its HTML pages, checked as a reader of the paper would."""

import json
import time

import pytest
from pypdf import PdfReader, PdfWriter

from tools import browser, pdf
from tools.build_book import ROOT

PDF = ROOT / "_build" / "pdf" / "book.pdf"


@pytest.fixture(scope="module")
def printed(book_html):
    if browser.find() is None:
        pytest.skip("NO CHROMIUM: the PDF is printed by Debian's chromium")
    start = time.monotonic()
    total, chapters, _ = pdf.build(book_html, PDF)
    seconds = time.monotonic() - start
    print(f"make pdf: {total} pages, {chapters} chapters in {seconds:.0f} s")
    return json.loads(PDF.with_suffix(".json").read_text())


def test_every_page_of_the_book_is_printed_in_order(printed, book_html):
    chapters = printed["chapters"]
    order = [p.relative_to(book_html).as_posix() for p in pdf.reading_order(book_html)]
    assert [c["page"] for c in chapters] == order
    assert len(order) >= 8 and order[0] == "book/index.html"
    assert any("verified-formulas" in p for p in order) and any("errata" in p for p in order)
    assert len(PdfReader(str(PDF)).pages) == printed["pages"] > len(chapters)


def test_the_printed_book_has_no_problem(printed):
    assert pdf.problems(PDF, printed["chapters"]) == []


def test_the_table_of_contents_links_to_each_chapter(printed):
    reader = PdfReader(str(PDF))
    targets = set()
    for pg in reader.pages[:printed["chapters"][0]["first"]]:
        for annot in pg.get("/Annots", []):
            a = annot.get_object()
            if a.get("/Subtype") == "/Link" and "/Dest" in a:
                targets.add(reader.get_page_number(a["/Dest"][0].get_object()))
    assert targets >= {c["first"] for c in printed["chapters"]}


def test_the_checks_of_the_pdf_can_fail(printed, tmp_path):
    """A chapter missing from the outline, raw TeX, a figure that did not print: each is named."""
    chapters = printed["chapters"]
    bad = [dict(c) for c in chapters]
    bad[1]["title"] = "A chapter that is not there"
    bad[2]["figures"] += 1
    found = pdf.problems(PDF, bad)
    assert any("no outline entry for 'A chapter that is not there'" in f for f in found)
    assert any("figures but" in f for f in found)
    writer = PdfWriter(clone_from=str(PDF))
    writer.add_blank_page()
    blank = tmp_path / "blank.pdf"
    writer.write(blank)
    assert any("carries no page number" in f for f in pdf.problems(blank, chapters))


def test_raw_tex_in_prose_is_named_and_tex_in_code_is_not(tmp_path):
    """TeX on paper is a fault in prose (a formula that was not typeset) and none in code (a
    formula's LaTeX source in a cell)."""
    if browser.find() is None:
        pytest.skip("NO CHROMIUM: the PDF is printed by Debian's chromium")
    found = {}
    for name, body in [("prose", "<p>the sums are $\\frac{1}{2}$ and</p>"),
                       ("code", '<pre style="font-family: monospace">latex=r"\\frac{1}{2}"</pre>')]:
        target = tmp_path / f"{name}.pdf"
        pdf._print_html(f'<!doctype html><meta charset="utf-8">{body}', target)
        found[name] = [f for f in pdf.problems(target, []) if "raw TeX" in f]
    assert found == {"prose": ["page 1: raw TeX '\\\\frac'"], "code": []}
