"""The verified-formulas and errata appendices: built from the chapters' check records.

On the real book: the pilot chapter's formulas are listed with links to anchors that exist in the
chapter page, and every erratum has evidence. On tiny books built for the test: an unchecked
formula shows as NOT checked, an erratum without evidence and a wrong formula fail the build.
"""

import importlib.util
import re
import shutil
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from bs4 import BeautifulSoup

from tools.build_book import ROOT, build
from lielib.symbolic import check

PILOT = "book/part1/rotations-about-an-axis.html"
PILOT_FORMULAS = ["so3.hat", "so3.hat_powers", "so3.rodrigues", "so3.exp", "so3.cayley",
                  "so3.cayley_inverse", "so3.cayley_singular", "so3.cayley_angle",
                  "so3.small_angle", "so3.small_angle_error", "so3.small_rotations_compose"]


def table_rows(page, cls):
    soup = BeautifulSoup(page.read_text(), "html.parser")
    table = soup.find("table", class_=cls)
    assert table is not None, f"no table.{cls} in {page}"
    return [tr for tr in table.find("tbody").find_all("tr")]


def resolve(page, href):
    """(file, fragment) that a relative link of ``page`` points at."""
    parts = urlsplit(href)
    target = (page.parent / parts.path).resolve() if parts.path else page
    return target, parts.fragment


def assert_anchor_exists(page, href):
    target, frag = resolve(page, href)
    assert target.exists(), f"{href} from {page.name}: no file {target}"
    assert frag and f'id="{frag}"' in target.read_text(), f"{href}: no anchor {frag!r} in {target}"


# ---------------------------------------------------------------------------------------------
# The real book


def verified_rows(page):
    """{formula id: cells}: formula, derived in, source, status, then the checks (the row below)."""
    rows = table_rows(page, "lielib-verified")
    out = {}
    for first, second in zip(rows[::2], rows[1::2]):
        assert "lielib-formula-row" in first["class"] and "lielib-checks-row" in second["class"]
        out[first.find("code").get_text()] = first.find_all("td") + second.find_all("td")
    return out


def errata_entries(page):
    return BeautifulSoup(page.read_text(), "html.parser").find_all(
        "div", class_="lielib-erratum-entry")


def test_pilot_formulas_are_listed_with_resolving_links(book_html):
    page = book_html / "book" / "appendices" / "verified-formulas.html"
    rows = verified_rows(page)
    missing = [f for f in PILOT_FORMULAS if f not in rows]
    assert not missing, f"formulas of the pilot chapter missing from the appendix: {missing}"
    for fid in PILOT_FORMULAS:
        cells = rows[fid]
        derived = cells[1].find("a")
        assert derived["href"].split("#")[0].endswith("part1/rotations-about-an-axis.html")
        assert_anchor_exists(page, derived["href"])
        checks = cells[4].find_all("a")
        assert checks, f"{fid}: no check listed"
        for a in checks:
            assert_anchor_exists(page, a["href"])
        assert "bibliography.html#" in str(cells[2]), f"{fid}: the source is not a citation link"
    status = {fid: rows[fid][3].get_text(strip=True) for fid in PILOT_FORMULAS}
    assert status["so3.rodrigues"] == "proved"
    # sympy cannot close 2 arctan(tan(θ/2)) = θ: numeric evidence only, and the table says so
    assert status["so3.cayley_angle"] == "checked numerically"
    assert "NOT checked" not in status.values()


def test_every_listed_link_resolves(book_html):
    page = book_html / "book" / "appendices" / "verified-formulas.html"
    links = [a["href"] for tr in table_rows(page, "lielib-verified") for a in tr.find_all("a")]
    assert any("bibliography.html#" in h for h in links)  # citations resolve too
    for href in links:
        assert_anchor_exists(page, href)


def test_every_erratum_has_evidence(book_html):
    page = book_html / "book" / "appendices" / "errata.html"
    entries = errata_entries(page)
    assert entries, "the errata appendix is empty"
    for entry in entries:
        evidence = entry.find_all("li")
        assert any("refutes the printed version" in li.get_text() for li in evidence), entry.get_text()
        for a in entry.find_all("a"):
            assert_anchor_exists(page, a["href"])
        head = entry.find("p", class_="lielib-erratum-head")
        assert head.find("em", class_="lielib-kind").get_text() in check._KINDS
        assert len(entry.find_all("span", class_="math")) >= 2  # what it prints, what is right
    gallo = [e for e in entries if "§5.3, the sentence before eq. (237)" in e.get_text()]
    assert gallo, "the pilot chapter's erratum of Gallo §5.3 is missing"


# ---------------------------------------------------------------------------------------------
# Tiny books

HEADER = ("---\njupytext:\n  text_representation:\n    format_name: myst\n"
          "kernelspec:\n  name: python3\n  display_name: Python 3\n---\n")
SETUP = ("from IPython.display import HTML, display\n"
         "from lielib.symbolic import check, vector, so3 as S\n"
         "a, v, r = vector('a'), vector('v'), vector('r')\n")
GOOD = SETUP + (
    "f = check.formula('tiny.hat', 'the cross-product matrix', 'taylor2023cartesian', 'slide x')\n"
    "g = check.formula('tiny.unchecked', 'a formula nobody checks', 'gallo2022lie', '§1')\n"
    "display(f, check.identity(f, S.hat(a) * v, a.cross(v)), g)\n"
    "display(check.erratum('gallo2022lie', '§5.3', r'\\hat r^3 = -\\hat r', r'\\hat r^3 = -|r|^2 \\hat r',\n"
    "        check.refute_identity(S.hat(r) ** 3, -S.hat(r)), 'mathematical'))\n")
NO_EVIDENCE = SETUP + (
    "HTML('<script type=\"application/json\" class=\"lielib-record\">{\"schema\": 1, "
    "\"type\": \"erratum\", \"anchor\": \"lielib-erratum-forged\", \"source\": \"gallo2022lie\", "
    "\"where\": \"§1\", \"printed\": \"a\", \"right\": \"b\", \"kind\": \"mathematical\", "
    "\"evidence\": []}</script>')\n")
WRONG_FORMULA = SETUP + (
    "f = check.formula('tiny.wrong', 'a cross product with a sign flip', 'taylor2023cartesian', 'x')\n"
    "check.identity(f, S.hat(a) * v, v.cross(a))\n")


def tiny_book(root, cell):
    shutil.copy(ROOT / "_config.yml", root / "_config.yml")
    (root / "book").mkdir()
    shutil.copy(ROOT / "book" / "references.bib", root / "book" / "references.bib")
    shutil.copytree(ROOT / "book" / "_assets", root / "book" / "_assets",
                    ignore=shutil.ignore_patterns("mathjax", "meshcat"))
    shutil.copytree(ROOT / "book" / "_ext", root / "book" / "_ext")
    (root / "_toc.yml").write_text(
        "format: jb-book\nroot: book/index\nchapters:\n  - file: book/chapter\n"
        "  - file: book/verified\n  - file: book/errata\n  - file: book/bibliography\n")
    (root / "book" / "index.md").write_text("# A tiny book\n")
    (root / "book" / "chapter.md").write_text(
        HEADER + f"# A chapter\n\n```{{code-cell}} ipython3\n{cell}```\n")
    (root / "book" / "verified.md").write_text("# Verified\n\n```{verified-formulas}\n```\n")
    (root / "book" / "errata.md").write_text("# Errata\n\n```{errata}\n```\n")
    (root / "book" / "bibliography.md").write_text("# Bibliography\n\n```{bibliography}\n:all:\n```\n")
    return root


def test_tiny_book_lists_checked_and_unchecked_formulas(tmp_path):
    root = tiny_book(tmp_path, GOOD)
    assert build(execute="force", root=root) == 0
    html = root / "_build" / "html" / "book"
    rows = verified_rows(html / "verified.html")
    assert set(rows) == {"tiny.hat", "tiny.unchecked"}
    assert rows["tiny.hat"][3].get_text(strip=True) == "proved"
    assert rows["tiny.unchecked"][3].get_text(strip=True) == "NOT checked"
    assert rows["tiny.unchecked"][4].get_text(strip=True) == "—"
    for cells in rows.values():
        assert_anchor_exists(html / "verified.html", cells[1].find("a")["href"])
    # the citations in the tables resolve to the bibliography
    assert "bibliography.html#" in str(rows["tiny.hat"][2])
    (erratum,) = errata_entries(html / "errata.html")
    assert "refutes the printed version" in erratum.get_text()
    for a in erratum.find_all("a"):
        assert_anchor_exists(html / "errata.html", a["href"])


@pytest.mark.parametrize("cell, message", [(NO_EVIDENCE, "has no evidence"),
                                           (WRONG_FORMULA, "CheckFailed")])
def test_tiny_book_fails_on_missing_evidence_and_wrong_formulas(tmp_path, capfd, cell, message):
    root = tiny_book(tmp_path, cell)
    assert build(execute="force", root=root) != 0
    out, err = capfd.readouterr()
    # A failing cell stops Sphinx; its traceback goes to the log file Sphinx names.
    logs = [Path(p).read_text() for p in re.findall(r"saved in (\S+\.log)", out + err)]
    assert any(message in text for text in [out + err] + logs)


# ---------------------------------------------------------------------------------------------
# The extension's record validation, without a build


def load_extension():
    spec = importlib.util.spec_from_file_location("lielib_records_test",
                                                  ROOT / "book" / "_ext" / "lielib_records.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("record, ok", [
    ({"schema": 1, "type": "check", "anchor": "a", "passed": True}, True),
    ({"schema": 1, "type": "check", "anchor": "a", "passed": False, "how": "x"}, False),
    ({"schema": 2, "type": "check", "anchor": "a", "passed": True}, False),
    ({"schema": 1, "type": "formula"}, False),
    ({"schema": 1, "type": "erratum", "anchor": "e", "evidence": []}, False),
    ({"schema": 1, "type": "erratum", "anchor": "e",
      "evidence": [{"method": "identity", "status": "proved", "passed": True}]}, False),
    ({"schema": 1, "type": "erratum", "anchor": "e", "kind": "mathematical",
      "evidence": [{"method": "refutation", "status": "refuted", "passed": True}]}, True),
    ({"schema": 1, "type": "erratum", "anchor": "e", "kind": "cannot tell",
      "evidence": [{"method": "refutation", "status": "refuted", "passed": True}]}, True),
    ({"schema": 1, "type": "erratum", "anchor": "e", "kind": "a guess",
      "evidence": [{"method": "refutation", "status": "refuted", "passed": True}]}, False),
    ({"schema": 1, "type": "erratum", "anchor": "e",
      "evidence": [{"method": "refutation", "status": "refuted", "passed": True}]}, False),
])
def test_record_validation(monkeypatch, record, ok):
    mod = load_extension()
    warnings = []
    monkeypatch.setattr(mod, "_warn", lambda msg, doc, sub: warnings.append(msg))
    assert mod._valid(record, "doc") is ok
    assert bool(warnings) is not ok


def test_the_extension_and_check_know_the_same_erratum_kinds():
    assert load_extension().ERRATUM_KINDS == check._KINDS


@pytest.mark.parametrize("kind", ["typographical", "notational", "cannot tell"])
def test_erratum_takes_the_new_kinds_and_refuses_others(kind):
    ref = check.refute_value(1.0, 2.0, tol=0.01)
    e = check.erratum("gallo2022lie", "§1", "a", "b", ref, kind)
    assert e.record()["kind"] == kind and f"({kind})" in e._repr_html_()
    with pytest.raises(ValueError, match="kind must be one of"):
        check.erratum("gallo2022lie", "§1", "a", "b", ref, "probably a typo")
