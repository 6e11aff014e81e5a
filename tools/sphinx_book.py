"""Sphinx settings of the book that _config.yml cannot express."""


def setup(app):
    # Titles with formulas appear in the sidebar of every page, so every page needs MathJax,
    # not only the pages whose body has math.
    app.set_html_assets_policy("always")
    return {"parallel_read_safe": True, "parallel_write_safe": True}
