"""Sphinx settings of the book that _config.yml cannot express."""


def setup(app):
    # Titles with formulas appear in the sidebar of every page, so every page needs MathJax,
    # not only the pages whose body has math.
    app.set_html_assets_policy("always")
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
