"""Sphinx settings of the book that _config.yml cannot express, and its notebook downloads.

Every page written as a MyST Markdown notebook is also offered as a Jupyter notebook: at build
time jupytext converts the page's source (not the executed copy: a reader runs it afresh next to
an installed lielib) to ``_sources/<page>.ipynb``, and the theme's download menu lists it
(sphinx-book-theme shows an ".ipynb" entry when the page context names ``ipynb_source``).
"""

from pathlib import Path

import jupytext

# The page's notebook metadata that says it is a notebook at all.
NOTEBOOK_KEYS = ("kernelspec", "jupytext")


def notebook_of(source: Path):
    """The notebook jupytext reads from a MyST Markdown page, or None for a plain page."""
    if source.suffix != ".md" or not source.read_text().startswith("---"):
        return None
    nb = jupytext.read(source, fmt="md:myst")
    if not all(key in nb.metadata for key in NOTEBOOK_KEYS) or not any(
            cell.cell_type == "code" for cell in nb.cells):
        return None
    # The text-representation metadata only matters to jupytext's pairing, not to a reader.
    nb.metadata.pop("jupytext", None)
    return nb


def write_notebook(app, pagename, templatename, context, doctree):
    """Before the theme builds its download menu: write the page's .ipynb and name it."""
    if doctree is None or not context.get("page_source_suffix"):
        return
    source = Path(app.env.doc2path(pagename))
    nb = notebook_of(source)
    if nb is None:
        return
    target = Path(app.outdir) / "_sources" / f"{pagename}.ipynb"
    target.parent.mkdir(parents=True, exist_ok=True)
    jupytext.write(nb, target, fmt="ipynb")
    context["ipynb_source"] = f"{pagename}.ipynb"


def setup(app):
    # Titles with formulas appear in the sidebar of every page, so every page needs MathJax,
    # not only the pages whose body has math.
    app.set_html_assets_policy("always")
    # sphinx-book-theme builds its header buttons at priority 501.
    app.connect("html-page-context", write_notebook, priority=500)
    app.connect("builder-inited", _declare_parallel_safe)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


#: Extensions Jupyter Book always loads that do not declare themselves safe for parallel
#: reading (Sphinx would then read, and execute, the notebooks one at a time), with why they are:
#: sphinx_multitoc_numbering only renumbers sections from the merged environment after every
#: document is read (TocTreeCollector.assign_section_numbers), in the main process either way;
#: sphinx_jupyterbook_latex acts in LaTeX builds only (its transforms check the builder).
PARALLEL_SAFE = ("sphinx_multitoc_numbering", "sphinx_jupyterbook_latex")


def _declare_parallel_safe(app):
    for name in PARALLEL_SAFE:
        ext = app.extensions.get(name)
        if ext is not None and ext.parallel_read_safe is None:
            ext.parallel_read_safe = True
