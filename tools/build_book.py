"""Build the HTML book strictly: warnings are errors and a failing cell fails the build.

``jupyter-book build`` exits 0 when a cell raises (see STACK.md); calling its Sphinx entry point
with ``warningiserror`` and ``keep_going`` reports every problem and then exits non-zero.
EXECUTE=force runs every notebook again (CI); the default ``cache`` reuses unchanged outputs.
BOOK_JOBS=n executes and reads n notebooks at once (default: one per core; every extension of
the book declares itself safe for parallel reading). BOOK_TOC=file builds only the pages a
smaller table of contents names (an author checking one chapter strictly without executing the
whole book); BOOK_OUT=dir builds into a private folder.

The build always runs in a process of its own (:func:`build` starts one): sphinx-external-toc
walks every object of the process (gc.get_objects) when it starts, and a process that has
compiled lielib's formulas holds llvmlite's weak proxies to objects already gone, on which that
walk raises ReferenceError (as in the test session, which imports lielib first).
"""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def build(execute=None, output=None, root=ROOT, toc=None, jobs=None):
    """Build the book at ``root`` into ``output`` (default ``root/_build/html``) in a new
    process; return its exit code.

    ``toc`` (default ``root/_toc.yml``) is the table of contents whose pages are built;
    ``jobs`` (default BOOK_JOBS, else the number of cores) notebooks run at once.
    """
    execute = execute or os.environ.get("EXECUTE", "cache")
    if execute not in ("cache", "force", "off"):
        raise ValueError(f"EXECUTE must be cache, force or off, got {execute!r}")
    root = Path(root)
    env = dict(os.environ, EXECUTE=execute, BOOK_ROOT=str(root),
               BOOK_OUT=str(Path(output or root / "_build" / "html")))
    env.pop("BOOK_TOC", None)
    if toc:
        env["BOOK_TOC"] = str(Path(toc).resolve())
    if jobs:
        env["BOOK_JOBS"] = str(jobs)
    # Output goes through Python's streams, so that a caller capturing them (pytest) sees it.
    proc = subprocess.run([sys.executable, "-m", "tools.build_book"], cwd=ROOT, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sys.stdout.write(proc.stdout)
    return proc.returncode


def _build_here(execute, output, root, toc, jobs):
    """The build itself, in this process: jupyter-book's Sphinx entry point, strictly."""
    from jupyter_book.sphinx import build_sphinx

    overrides = {
        "nb_execution_mode": execute,
        "nitpicky": True,
        # What `jupyter-book build` sets itself before calling the same entry point.
        "external_toc_path": str(Path(toc).resolve() if toc else root / "_toc.yml"),
        "latex_individualpages": False,
        # Beside the output, so two builds into two folders never share a cache.
        "nb_execution_cache_path": str(output.parent / ".jupyter_cache"),
    }
    return build_sphinx(
        str(root), str(output), noconfig=True, path_config=str(root / "_config.yml"),
        confoverrides=overrides, warningiserror=True, keep_going=True, jobs=jobs,
    )


def main():
    execute = os.environ.get("EXECUTE", "cache")
    if execute not in ("cache", "force", "off"):
        raise SystemExit(f"EXECUTE must be cache, force or off, got {execute!r}")
    root = Path(os.environ.get("BOOK_ROOT") or ROOT)
    output = Path(os.environ.get("BOOK_OUT") or root / "_build" / "html")
    jobs = int(os.environ.get("BOOK_JOBS") or os.cpu_count() or 1)
    code = _build_here(execute, output, root, os.environ.get("BOOK_TOC"), jobs)
    return code if isinstance(code, int) else 1


if __name__ == "__main__":
    sys.exit(main())
