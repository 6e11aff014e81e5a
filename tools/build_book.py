"""Build the HTML book strictly: warnings are errors and a failing cell fails the build.

``jupyter-book build`` exits 0 when a cell raises (see STACK.md); calling its Sphinx entry point
with ``warningiserror`` and ``keep_going`` reports every problem and then exits non-zero.
EXECUTE=force runs every notebook again (CI); the default ``cache`` reuses unchanged outputs.
BOOK_JOBS=n executes and reads n notebooks at once (default: one per core; every extension
of the book declares itself safe for parallel reading). BOOK_TOC=file builds only the pages a smaller table of contents names (an author checking one
chapter strictly without executing the whole book); BOOK_OUT=dir builds into a private folder.
"""

import os
import sys
from pathlib import Path

from jupyter_book.sphinx import build_sphinx

ROOT = Path(__file__).resolve().parents[1]


def build(execute=None, output=None, root=ROOT, toc=None, jobs=None):
    """Build the book at ``root`` into ``output`` (default ``root/_build/html``); return the exit code.

    ``toc`` (default ``root/_toc.yml``) is the table of contents whose pages are built;
    ``jobs`` (default BOOK_JOBS, else the number of cores) notebooks run at once.
    """
    execute = execute or os.environ.get("EXECUTE", "cache")
    if execute not in ("cache", "force", "off"):
        raise ValueError(f"EXECUTE must be cache, force or off, got {execute!r}")
    root = Path(root)
    output = Path(output or root / "_build" / "html")
    overrides = {
        "nb_execution_mode": execute,
        "nitpicky": True,
        # What `jupyter-book build` sets itself before calling the same entry point.
        "external_toc_path": str(Path(toc).resolve() if toc else root / "_toc.yml"),
        "latex_individualpages": False,
        # Beside the output, so two builds into two folders never share a cache.
        "nb_execution_cache_path": str(output.parent / ".jupyter_cache"),
    }
    jobs = int(jobs or os.environ.get("BOOK_JOBS") or os.cpu_count() or 1)
    return build_sphinx(
        str(root), str(output), noconfig=True, path_config=str(root / "_config.yml"),
        confoverrides=overrides, warningiserror=True, keep_going=True, jobs=jobs,
    )


if __name__ == "__main__":
    sys.exit(build(output=os.environ.get("BOOK_OUT"), toc=os.environ.get("BOOK_TOC")))
