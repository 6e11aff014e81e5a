"""Sphinx extension: the verified-formulas and errata appendices, built from the chapters' checks.

Every verdict, formula and erratum that ``lielib.symbolic.check`` displays in a notebook carries
a JSON record in its HTML output (``<script type="application/json" class="lielib-record">``).
myst-nb turns ``text/html`` outputs into raw nodes when it reads a notebook, so on
``doctree-read`` this extension collects the records of each document into the environment
(purged and merged with the document, so cached notebook outputs still count). The
``{verified-formulas}`` and ``{errata}`` directives leave placeholders; a post-transform that
runs before references are resolved (so that the citations it creates resolve) replaces them:
the verified formulas with a table (formula id and name, a link to the chapter anchor where it
is derived, its source as a citation and the location in it, its status, and one line per check
with its largest error, linking to the verdict), the errata with one entry each (source and
location, kind, where it was found, what the source prints, what is right, and the evidence).
Pages with placeholders are re-read on every build, so both appendices always reflect the
current chapters.

Records that make no sense -- an erratum without refuting evidence, a failed check, a formula id
used with two meanings -- are reported as warnings, which the strict build turns into errors.
"""

import json
import re

from docutils import nodes
from sphinx import addnodes
from sphinx.transforms.post_transforms import SphinxPostTransform
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

__version__ = "1.0"

logger = logging.getLogger(__name__)

RECORD = re.compile(
    r'<script type="application/json" class="lielib-record">(.*?)</script>', re.S)
SCHEMA = 1
NB_OUTPUT = ("cell_code_output", "mime_bundle")
STATUS_TEXT = {"proved": "proved", "numeric": "checked numerically", None: "NOT checked"}


class lielib_placeholder(nodes.General, nodes.Element):
    """Where a table goes; ``kind`` is "verified-formulas" or "errata"."""


def _in_notebook_output(node):
    parent = node.parent
    while parent is not None:
        if isinstance(parent, nodes.container) and parent.get("nb_element") in NB_OUTPUT:
            return True
        parent = parent.parent
    return False


def _warn(message, docname, subtype):
    logger.warning(message, location=docname, type="lielib", subtype=subtype)


#: The kinds an erratum may have; lielib.symbolic.check._KINDS holds the same (a test compares).
ERRATUM_KINDS = ("mathematical", "transcription", "typographical", "notational", "cannot tell")


def _valid(record, docname):
    """Check one record's shape and meaning; warn and return False when it cannot be used."""
    kind = record.get("type")
    if record.get("schema") != SCHEMA or kind not in ("formula", "check", "erratum"):
        _warn(f"lielib record with unknown schema or type: {record!r:.200}", docname, "record")
        return False
    if not record.get("anchor"):
        _warn(f"lielib record without an anchor: {record!r:.200}", docname, "record")
        return False
    if kind == "check" and not record.get("passed"):
        _warn(f"check {record.get('anchor')} of {record.get('formula')} FAILED: "
              f"{record.get('how')}", docname, "failed")
        return False
    if kind == "erratum":
        evidence = record.get("evidence") or []
        where = f"{record.get('source')}, {record.get('where')}"
        if record.get("kind") not in ERRATUM_KINDS:
            _warn(f"erratum in {where} has the unknown kind {record.get('kind')!r} (one of "
                  f"{', '.join(ERRATUM_KINDS)})", docname, "erratum")
            return False
        if not evidence:
            _warn(f"erratum in {where} has no evidence", docname, "erratum")
            return False
        for ev in evidence:
            if not (ev.get("method") == "refutation" and ev.get("status") == "refuted"
                    and ev.get("passed")):
                _warn(f"erratum in {where}: evidence {ev.get('anchor')} does not refute the "
                      "printed version", docname, "erratum")
                return False
    return True


def collect_records(app, doctree):
    env = app.env
    docname = env.docname
    records, seen = [], set()
    for raw in doctree.findall(nodes.raw):
        if "html" not in raw.get("format", "").split() or not _in_notebook_output(raw):
            continue
        for match in RECORD.finditer(raw.astext()):
            try:
                record = json.loads(match.group(1))
            except json.JSONDecodeError as err:
                _warn(f"unreadable lielib record ({err})", docname, "record")
                continue
            if record.get("anchor") in seen:
                continue  # the same output displayed twice
            if _valid(record, docname):
                seen.add(record["anchor"])
                records.append(record)
    if not hasattr(env, "lielib_records"):
        env.lielib_records = {}
    if records:
        env.lielib_records[docname] = records
    else:
        env.lielib_records.pop(docname, None)


def purge_doc(app, env, docname):
    getattr(env, "lielib_records", {}).pop(docname, None)
    getattr(env, "lielib_appendix_docs", set()).discard(docname)


def merge_info(app, env, docnames, other):
    if not hasattr(env, "lielib_records"):
        env.lielib_records = {}
    if not hasattr(env, "lielib_appendix_docs"):
        env.lielib_appendix_docs = set()
    for docname in docnames:
        if docname in getattr(other, "lielib_records", {}):
            env.lielib_records[docname] = other.lielib_records[docname]
        if docname in getattr(other, "lielib_appendix_docs", set()):
            env.lielib_appendix_docs.add(docname)


def outdated(app, env, added, changed, removed):
    """Re-read the appendix pages on every build: their tables depend on every chapter."""
    return sorted(d for d in getattr(env, "lielib_appendix_docs", set())
                  if d in env.found_docs and d not in added | changed)


class _Placeholder(SphinxDirective):
    has_content = False
    kind = ""

    def run(self):
        if not hasattr(self.env, "lielib_appendix_docs"):
            self.env.lielib_appendix_docs = set()
        self.env.lielib_appendix_docs.add(self.env.docname)
        node = lielib_placeholder(kind=self.kind)
        # A math node makes Sphinx load MathJax on this page; the tables hold formulas.
        node += nodes.math("", "")
        return [node]


class VerifiedFormulas(_Placeholder):
    kind = "verified-formulas"


class Errata(_Placeholder):
    kind = "errata"


# ---------------------------------------------------------------------------------------------
# Tables


def _doc_order(env):
    """Documents in reading order (the toctree's next links from the root), then the rest."""
    rel = env.collect_relations()
    order, doc = [], env.config.root_doc
    while doc is not None and doc not in order:
        order.append(doc)
        doc = rel.get(doc, (None, None, None))[2]
    return order + sorted(set(env.found_docs) - set(order))


def _para(*children, text=None):
    p = nodes.paragraph()
    if text is not None:
        p += nodes.Text(text)
    for c in children:
        p += c
    return p


def _table(headers, widths, rows, classes):
    """A docutils table; ``rows`` are ``(ids, classes, cells)``, a cell a list of nodes or a
    ``(span, nodes)`` pair for a cell that spans ``span`` columns."""
    table = nodes.table(classes=["lielib-table", "colwidths-given", *classes])
    tgroup = nodes.tgroup(cols=len(headers))
    table += tgroup
    for width in widths:
        tgroup += nodes.colspec(colwidth=width)
    head = nodes.thead()
    row = nodes.row()
    for h in headers:
        entry = nodes.entry()
        entry += _para(text=h)
        row += entry
    head += row
    tgroup += head
    body = nodes.tbody()
    for ids, row_classes, cells in rows:
        row = nodes.row(ids=ids, classes=row_classes)
        for cell in cells:
            span, content = cell if isinstance(cell, tuple) else (1, cell)
            entry = nodes.entry(morecols=span - 1) if span > 1 else nodes.entry()
            entry.extend(content)
            row += entry
        body += row
    tgroup += body
    return table


def _error_text(r):
    if r.get("max_error") is None:
        return "exact" if r["status"] == "proved" else ""
    word = "deviation" if r["status"] == "refuted" else "max error"
    tol = "" if r.get("tolerance") is None else f" (tolerance {r['tolerance']:.2g})"
    return f"{word} {r['max_error']:.2g}{tol}"


class FillAppendices(SphinxPostTransform):
    """Replace the placeholders with tables (before ReferencesResolver: citations resolve)."""

    default_priority = 5

    def run(self, **kwargs):
        for node in list(self.document.findall(lielib_placeholder)):
            build = self.formulas_table if node["kind"] == "verified-formulas" else self.errata_table
            node.replace_self(build())

    # -- helpers --------------------------------------------------------------------------
    def link(self, docname, anchor, text):
        uri = self.app.builder.get_relative_uri(self.env.docname, docname) + "#" + anchor
        return nodes.reference("", text, internal=True, refuri=uri)

    def title(self, docname):
        t = self.env.titles.get(docname)
        return t.astext() if t is not None else docname

    def cite(self, key):
        return addnodes.pending_xref("", nodes.inline(key, key), refdomain="cite", reftype="t",
                                     reftarget=key, refdoc=self.env.docname, refwarn=True)

    def sources(self, sources):
        out = []
        for i, s in enumerate(sources):
            p = _para(self.cite(s["key"]), nodes.Text(", " + s["where"]))
            out.append(p)
        return out

    def records(self):
        store = getattr(self.env, "lielib_records", {})
        for doc in _doc_order(self.env):
            for record in store.get(doc, []):
                yield doc, record

    # -- verified formulas -------------------------------------------------------------------
    def formulas_table(self):
        formulas = {}
        for doc, r in self.records():
            if r["type"] not in ("formula", "check") or not r.get("formula"):
                continue
            f = formulas.setdefault(r["formula"], {"name": r["name"], "sources": r["sources"],
                                                   "declared": None, "first": None, "checks": []})
            if (f["name"], f["sources"]) != (r["name"], r["sources"]):
                _warn(f"formula {r['formula']} is registered with two meanings: "
                      f"{f['name']!r} and {r['name']!r}", doc, "formula")
            if r["type"] == "formula":
                f["declared"] = f["declared"] or (doc, r["anchor"])
            else:
                f["first"] = f["first"] or (doc, r["anchor"])
                f["checks"].append((doc, r))
        if not formulas:
            return [_para(text="No chapter has registered a formula yet.")]
        rows = []
        for fid, f in formulas.items():
            doc, anchor = f["declared"] or f["first"]
            statuses = {r["status"] for _, r in f["checks"]}
            status = "proved" if "proved" in statuses else ("numeric" if statuses else None)
            checks = nodes.bullet_list()
            for cdoc, r in f["checks"]:
                # One short line per check; the verdict it links to says everything, and so
                # does the link's tooltip.
                link = self.link(cdoc, r["anchor"], r["method"])
                link["reftitle"] = f"{r['what']}. {r['how']}."
                err = _error_text(r)
                item = nodes.list_item()
                item += _para(link, nodes.Text(f": {r['what']}" + (f"; {err}" if err else "")))
                checks += item
            how = [checks] if f["checks"] else [_para(text="—")]
            status_node = nodes.inline(text=STATUS_TEXT[status],
                                       classes=["lielib-status", (status or "unchecked")])
            # Two rows a formula: what and where, then its checks across the whole width.
            rows.append(([f"verified-{re.sub(r'[^a-z0-9]+', '-', fid)}"], ["lielib-formula-row"], [
                [_para(nodes.literal(text=fid)), _para(text=f["name"])],
                [_para(self.link(doc, anchor, self.title(doc)))],
                self.sources(f["sources"]),
                [_para(status_node)],
            ]))
            rows.append(([], ["lielib-checks-row"], [(4, how)]))
        return [_table(["Formula", "Derived in", "Source", "Status"], [34, 20, 31, 15], rows,
                       ["lielib-verified"])]

    # -- errata ------------------------------------------------------------------------------
    def errata_table(self):
        entries = []
        for doc, r in self.records():
            if r["type"] != "erratum":
                continue
            entry = nodes.container(classes=["lielib-erratum-entry"], ids=[f"erratum-{r['anchor']}"])
            head = _para(self.cite(r["source"]), nodes.Text(f", {r['where']} — "),
                         nodes.emphasis(text=r["kind"], classes=["lielib-kind"]), nodes.Text(" — found in "),
                         self.link(doc, r["anchor"], self.title(doc)))
            head["classes"].append("lielib-erratum-head")
            entry += head
            fields = nodes.field_list()
            evidence = nodes.bullet_list()
            for ev in r["evidence"] + r.get("support", []):
                label = ("refutes the printed version" if ev["status"] == "refuted"
                         else f"checks the right version ({ev.get('formula')})")
                err = _error_text(ev) if ev.get("max_error") is not None else ""
                item = nodes.list_item()
                # The erratum shows its evidence; records from before entry anchors existed
                # (a stale cache) link to the erratum itself.
                item += _para(self.link(doc, ev.get("entry_anchor") or r["anchor"], label),
                              nodes.Text(f": {ev['what']}. {ev['how']}." + (f" {err.capitalize()}."
                                                                            if err else "")))
                evidence += item
            right = [_para(nodes.math(r["right"], r["right"]))]
            if r.get("note"):
                right.append(_para(text=r["note"]))
            for name, body in (("Prints", [_para(nodes.math(r["printed"], r["printed"]))]),
                               ("Right", right), ("Evidence", [evidence])):
                field = nodes.field()
                field += nodes.field_name(text=name)
                fbody = nodes.field_body()
                fbody.extend(body)
                field += fbody
                fields += field
            entry += fields
            entries.append(entry)
        if not entries:
            return [_para(text="No chapter has found an error in the sources yet.")]
        return entries


def setup(app):
    app.add_node(lielib_placeholder)
    app.add_directive("verified-formulas", VerifiedFormulas)
    app.add_directive("errata", Errata)
    app.connect("doctree-read", collect_records)
    app.connect("env-purge-doc", purge_doc)
    app.connect("env-merge-info", merge_info)
    app.connect("env-get-outdated", outdated)
    app.add_post_transform(FillAppendices)
    return {"version": __version__, "env_version": SCHEMA, "parallel_read_safe": True,
            "parallel_write_safe": True}
