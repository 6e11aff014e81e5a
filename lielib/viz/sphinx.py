"""Sphinx extension: the book's meshcat scenes load the one viewer the book ships.

Listed in ``_config.yml`` (``sphinx: extra_extensions``). For the length of the build it sets
``LIELIB_SCENE_VIEWER`` in the environment, which the notebook kernels myst-nb starts inherit,
so that :class:`lielib.viz.Scene` emits frames that load ``_static/meshcat/main.min.js``
instead of inlining the viewer. While writing the pages it checks that every page with a scene
will find the viewer (``make assets`` copies it into ``book/_assets/meshcat/``) and that no
scene inlines it (an output cached from a run outside the book build).
"""

import os
from pathlib import Path

from sphinx.util import logging

from .scene import BOOK_VIEWER, VIEWER_ENV

logger = logging.getLogger(__name__)

# The first line of meshcat's main.min.js: present in a page only if a scene inlined it.
_INLINED = "For license information please see main.min.js.LICENSE.txt"


def _check_scenes(app, pagename, templatename, context, doctree):
    body = context.get("body") or ""
    if 'class="lielib-scene"' not in body:
        return
    viewer = Path(BOOK_VIEWER).relative_to("_static")
    if not any((Path(app.confdir) / d / viewer).is_file() for d in app.config.html_static_path):
        logger.warning(f"page {pagename} has 3-d scenes but the viewer {viewer} is in none of "
                       f"html_static_path {app.config.html_static_path}; run `make assets`",
                       location=pagename)
    if _INLINED in body:
        logger.warning(f"page {pagename}: a 3-d scene inlines the meshcat viewer (an output "
                       "from outside the book build?); rebuild with EXECUTE=force",
                       location=pagename)


def setup(app):
    previous = os.environ.get(VIEWER_ENV)
    os.environ[VIEWER_ENV] = BOOK_VIEWER

    def restore(app, exc):
        # A build run inside another process (the test suite) leaves its environment as it was.
        if previous is None:
            os.environ.pop(VIEWER_ENV, None)
        else:
            os.environ[VIEWER_ENV] = previous

    app.connect("html-page-context", _check_scenes)
    app.connect("build-finished", restore)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
