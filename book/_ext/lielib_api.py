"""Sphinx extension: the lielib API reference, linked both ways to the chapters.

* lielib's docstrings are plain text written to be read in a terminal (``|x|`` for a norm,
  ``a * b``, formulas set off by indentation), with ``literals`` and ``:func:`` roles. On
  ``autodoc-process-docstring`` they become reStructuredText that says the same thing: the
  characters reStructuredText would read as markup are escaped (outside literals and roles), and
  a paragraph whose lines are indented unevenly becomes a line block, which keeps its line breaks
  and indentation. The docstrings themselves (and so ``help()``) stay as they are.
* Under each documented function or class, "Derived in" lists the formula ids whose checks in a
  chapter called it (the check records that ``lielib_records`` collects name the function, e.g.
  "lielib.so3.exp against the formula ..."), each linking to the check in its chapter.
* In every page, an inline literal that names a documented object (```lielib.so3.exp```,
  ```lielib.uncertainty```) becomes a link to its entry in the reference.
"""

import re

from docutils import nodes
from sphinx import addnodes
from sphinx.transforms.post_transforms import SphinxPostTransform

__version__ = "1.0"

# Spans that are already markup: ``literal``, :role:`target`, `interpreted`.
MARKUP = re.compile(r"(``.+?``|:[a-z:]+:`[^`]+`|`[^`]+`)")
# Characters reStructuredText reads as inline markup in plain text: |substitution|, *emphasis*,
# **strong**, and a trailing underscore (word_ is a reference).
SPECIAL = re.compile(r"([|*])|(?<=\w)_(?=\W|$)")
BULLET = re.compile(r"^(\s*)([*\-]|\d+\.) ")
API_DOCS = "book/appendices/api/"
NAME = re.compile(r"\blielib(?:\.[A-Za-z_][A-Za-z0-9_]*)+")


def escape(text):
    """``text`` with reStructuredText's inline markup characters escaped outside markup spans."""
    parts = MARKUP.split(text)
    return "".join(p if i % 2 else SPECIAL.sub(lambda m: "\\" + m.group(0), p)
                   for i, p in enumerate(parts))


def _indent(line):
    return len(line) - len(line.lstrip())


def plain_to_rst(lines):
    """The lines of a plain-text docstring as reStructuredText with the same meaning."""
    out, para = [], []

    def flush():
        if not para:
            return
        before = next((l for l in reversed(out) if l.strip()), "")
        if before.endswith("::"):
            # A literal block the docstring asked for; after the summary line, which
            # autodoc strips of its indentation, it may sit no deeper than that line.
            extra = " " * max(0, _indent(before) + 4 - min(_indent(l) for l in para))
            out.extend(extra + l for l in para)
            para.clear()
            return
        base = min(_indent(l) for l in para)
        first = para[0]
        uneven = any(_indent(l) != _indent(first) for l in para[1:])
        if BULLET.match(first):
            # A list: its items keep their markers, the rest of each line is escaped.
            for l in para:
                m = BULLET.match(l)
                head = m.group(0) if m else l[:_indent(l)]
                out.append(head + escape(l[len(head):]))
        elif uneven or _indent(first) > base:
            out.extend("| " + " " * (_indent(l) - base) + escape(l.strip()) for l in para)
        else:
            out.extend(escape(l) for l in para)
        para.clear()

    for line in lines:
        if line.strip():
            para.append(line)
        else:
            flush()
            out.append(line)
    flush()
    return out


def process_docstring(app, what, name, obj, options, lines):
    lines[:] = plain_to_rst(lines)


def plain_reference(app, env, node, contnode):
    """A docstring's role naming a private or unexported object: the same object if the
    reference documents it under its module (``Dual`` in lielib.dualquat is lielib.dual.Dual),
    else plain literal text (a reader of the reference cannot follow it anyway)."""
    if node.get("refdomain") != "py" or not node.get("refdoc", "").startswith(API_DOCS):
        return None
    target = node["reftarget"]
    objects = env.get_domain("py").objects
    same = [k for k in objects if k.startswith("lielib.") and k.endswith("." + target)]
    if len(same) == 1:
        entry = objects[same[0]]
        ref = nodes.reference("", "", internal=True, refuri=app.builder.get_relative_uri(
            node["refdoc"], entry.docname) + "#" + entry.node_id)
        ref += contnode
        return ref
    return contnode


def derived_in(env):
    """Fully qualified lielib name -> [(formula id, docname, check anchor), ...]."""
    found = {}
    for doc, records in getattr(env, "lielib_records", {}).items():
        for r in records:
            if r.get("type") != "check" or not r.get("formula"):
                continue
            for name in set(NAME.findall(f"{r.get('how', '')} {r.get('what', '')}")):
                entry = (r["formula"], doc, r["anchor"])
                if entry not in found.setdefault(name, []):
                    found[name].append(entry)
    return found


def _is_inside(node, kinds):
    parent = node.parent
    while parent is not None:
        if isinstance(parent, kinds):
            return True
        parent = parent.parent
    return False


class LinkReference(SphinxPostTransform):
    """Add "Derived in" to the reference's entries and link chapters' literals to them."""

    default_priority = 6

    def uri(self, docname, anchor):
        return self.app.builder.get_relative_uri(self.env.docname, docname) + "#" + anchor

    def run(self, **kwargs):
        domain = self.env.get_domain("py")
        derived = None
        for desc in list(self.document.findall(addnodes.desc)):
            if desc.get("domain") != "py":
                continue
            derived = derived_in(self.env) if derived is None else derived
            sig = next(iter(desc.findall(addnodes.desc_signature)), None)
            entries = derived.get(sig.get("fullname") and
                                  f"{sig.get('module')}.{sig.get('fullname')}") if sig else None
            if not entries:
                continue
            para = nodes.paragraph(classes=["lielib-derived-in"])
            para += nodes.strong(text="Derived in: ")
            for i, (fid, doc, anchor) in enumerate(entries):
                if i:
                    para += nodes.Text("; ")
                ref = nodes.reference("", "", internal=True, refuri=self.uri(doc, anchor))
                ref += nodes.literal(text=fid)
                para += ref
                title = self.env.titles.get(doc)
                para += nodes.Text(f" ({title.astext() if title is not None else doc})")
            content = next(iter(desc.findall(addnodes.desc_content)))
            content.insert(0, para)
        objects, modules = domain.objects, domain.modules
        for lit in list(self.document.findall(nodes.literal)):
            text = lit.astext()
            if not NAME.fullmatch(text) or _is_inside(
                    lit, (nodes.reference, addnodes.pending_xref, addnodes.desc_signature)):
                continue
            target = objects.get(text) or modules.get(text)
            if target is None or target.docname == self.env.docname:
                continue
            ref = nodes.reference("", "", internal=True, classes=["lielib-api-link"],
                                  refuri=self.uri(target.docname, target.node_id))
            lit.replace_self(ref)
            ref += lit


def setup(app):
    app.setup_extension("sphinx.ext.autodoc")
    app.connect("autodoc-process-docstring", process_docstring)
    app.connect("missing-reference", plain_reference)
    app.add_post_transform(LinkReference)
    return {"version": __version__, "parallel_read_safe": True, "parallel_write_safe": True}
