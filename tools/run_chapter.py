"""Execute one chapter notebook (MyST Markdown) the way the book build does, without the book.

    python -m tools.run_chapter book/part3/small-transformations.md [--out executed.ipynb]

Fails with the cell's traceback when a cell raises, so an author can iterate on one chapter.
It then reports the kernel time: the CPU seconds the kernel process used (user + system, from
its own getrusage, asked for after the last cell) and the wall seconds its cells took. On a
shared machine the wall time grows with the load and the CPU time much less, so both are given.
"""

import argparse
import sys
from datetime import datetime
from pathlib import Path

import jupytext
import nbclient
import nbformat

# Run in the kernel after the chapter's last cell; not part of the chapter.
_CPU_PROBE = ("import resource as _resource\n"
              "_usage = _resource.getrusage(_resource.RUSAGE_SELF)\n"
              "print(_usage.ru_utime + _usage.ru_stime)")


def _time(stamp):
    return datetime.fromisoformat(stamp.replace("Z", "+00:00"))


def _seconds(start, end):
    return (_time(end) - _time(start)).total_seconds()


def _printed(cell):
    return "".join(o.get("text", "") for o in cell.outputs)


def run(path, out=None, timeout=600, prologue=None, epilogue=None):
    """The executed notebook of the chapter at ``path``, with ``nb.metadata["kernel_time"]``
    = {"cpu": CPU seconds of the kernel process, "cells": wall seconds of its cells}.

    ``prologue`` and ``epilogue`` are code run before the first and after the last cell (to
    measure something in the chapter's kernel); they are not part of the returned notebook,
    and what the epilogue prints is ``nb.metadata["epilogue"]``."""
    path = Path(path).resolve()
    nb = jupytext.read(path)
    if prologue:
        nb.cells.insert(0, nbformat.v4.new_code_cell(prologue))
    nb.cells.append(nbformat.v4.new_code_cell((epilogue or "") + "\n" + _CPU_PROBE))
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                     record_timing=True,
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    epilogue_out, _, cpu = _printed(nb.cells.pop()).rstrip("\n").rpartition("\n")
    if prologue:
        nb.cells.pop(0)
    nb.metadata["epilogue"] = epilogue_out
    cells = sum(_seconds(c.metadata.execution["iopub.execute_input"],
                         c.metadata.execution["shell.execute_reply"])
                for c in nb.cells if "iopub.execute_input" in c.metadata.get("execution", {}))
    nb.metadata["kernel_time"] = {"cpu": float(cpu), "cells": cells}
    if out:
        jupytext.write(nb, out)
    return nb


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("chapter")
    parser.add_argument("--out")
    args = parser.parse_args()
    try:
        executed = run(args.chapter, args.out)
    except nbclient.exceptions.CellExecutionError as err:
        print(err, file=sys.stderr)
        sys.exit(1)
    took = executed.metadata["kernel_time"]
    print(f"{args.chapter}: every cell ran; kernel CPU {took['cpu']:.1f} s, "
          f"cells {took['cells']:.1f} s of wall time")
