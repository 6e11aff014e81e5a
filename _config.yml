# Jupyter Book 1 configuration; tools/build_book.py builds with warnings as errors.
title: Rigid-body kinematics under uncertainty
author: The book's developers
copyright: "2026"
only_build_toc_files: true
exclude_patterns: [_build, .venv, .cache, .pytest_cache, .hypothesis, exercises, "**.ipynb_checkpoints", README.md]

execute:
  # `make book` reuses the cache; CI (and `EXECUTE=force`) runs every notebook again.
  execute_notebooks: cache
  timeout: 600
  allow_errors: false
  stderr_output: show

parse:
  myst_enable_extensions: [colon_fence, dollarmath, amsmath, substitution, deflist]

bibtex_bibfiles:
  - book/references.bib

html:
  use_multitoc_numbering: true
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: jupyterlab
  thebe: false

sphinx:
  # Book builds make the 3-d scenes load the viewer shipped in _static (lielib/viz/sphinx.py).
  # autodoc writes the lielib API reference (book/appendices/api/) from the docstrings.
  extra_extensions: [lielib.viz.sphinx, tools.sphinx_book, sphinx.ext.autodoc]
  # Builds the verified-formulas and errata appendices from the chapters' check records.
  local_extensions:
    lielib_records: book/_ext
    # The API reference's docstrings, its "Derived in" lines and the chapters' links to it.
    lielib_api: book/_ext
  config:
    # MathJax comes from a local copy (`make assets`), never from a CDN.
    mathjax_path: mathjax/tex-chtml.js
    html_static_path: [book/_assets]
    html_css_files: [book.css]
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    nb_execution_raise_on_error: true
    nb_merge_streams: true
    # The API reference: members in source order, signatures without type hints (the
    # docstrings state shapes), only what a module's __all__ exports.
    autodoc_member_order: bysource
    autodoc_typehints: none
    autodoc_default_options: {members: true}
    add_module_names: false
    html_theme_options:
      search_bar_text: Search the book
      use_download_button: true
      use_fullscreen_button: false
