"""Execute one chapter notebook (MyST Markdown) the way the book build does, without the book.

    python -m tools.run_chapter book/part3/small-transformations.md [--out executed.ipynb]

Fails with the cell's traceback when a cell raises, so an author can iterate on one chapter.
"""

import argparse
import sys
from pathlib import Path

import jupytext
import nbclient


def run(path, out=None, timeout=600):
    path = Path(path).resolve()
    nb = jupytext.read(path)
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    if out:
        jupytext.write(nb, out)
    return nb


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("chapter")
    parser.add_argument("--out")
    args = parser.parse_args()
    try:
        run(args.chapter, args.out)
    except nbclient.exceptions.CellExecutionError as err:
        print(err, file=sys.stderr)
        sys.exit(1)
    print(f"{args.chapter}: every cell ran")
