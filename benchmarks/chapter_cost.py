"""What the compiler costs each chapter: ``python -m benchmarks.chapter_cost [pages...]``.

Runs every page of the book that has code (or the pages given) the way the build does
(:func:`tools.run_chapter.run`) and measures, inside its kernel, what numba adds to it:
``import numba`` (lielib imports it) and the time spent in numba's dispatchers before a
compiled formula first runs (loading it from the on-disk cache, or compiling it on a miss).
Run it twice, or after ``python -m benchmarks.first_call``, for the warm figures: the first run
after an edit of lielib compiles (``misses`` counts those formulas). Nothing is asserted.
"""

import argparse
import json
import time
from pathlib import Path

from tools.run_chapter import run

BOOK = Path(__file__).resolve().parent.parent / "book"

# Run in the chapter's kernel before its first cell: numba's import, timed, and every first
# call of a compiled function (numba's _compile_for_args: a cache load or a compilation).
# numpy and scipy.stats are imported first, untimed: every page imports them (lielib's
# checks do) with or without numba, and numba's import and first load would otherwise be
# charged with them.
PROLOGUE = """
import time as _time
import numpy as _numpy
import scipy.stats as _stats
_t = _time.perf_counter()
import numba as _numba
from numba.core.dispatcher import Dispatcher as _Dispatcher
_cost = {"import_numba": _time.perf_counter() - _t, "first_calls": 0, "seconds": 0.0,
         "misses": 0, "depth": 0}
_compile = _Dispatcher._compile_for_args


def _timed(self, *args, **kws):
    _cost["depth"] += 1
    start, misses = _time.perf_counter(), sum(self.stats.cache_misses.values())
    try:
        return _compile(self, *args, **kws)
    finally:
        _cost["depth"] -= 1
        if _cost["depth"] == 0:  # a nested first call is part of its caller's
            _cost["first_calls"] += 1
            _cost["seconds"] += _time.perf_counter() - start
        _cost["misses"] += sum(self.stats.cache_misses.values()) - misses


_Dispatcher._compile_for_args = _timed
"""
EPILOGUE = "import json as _json\nprint(_json.dumps(_cost))"


def pages():
    """The pages of the book that execute code (exercise pages excepted)."""
    return sorted(p for p in BOOK.rglob("*.md")
                  if "exercises" not in p.parts and "_build" not in p.parts
                  and "```{code-cell}" in p.read_text())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", nargs="*", type=Path, help="default: every page with code")
    args = ap.parse_args(argv)
    print(f"{'page':<36}{'kernel CPU':>11}{'import numba':>13}{'first calls':>12}"
          f"{'their time':>11}{'misses':>7}{'numba share':>12}")
    total = {"cpu": 0.0, "numba": 0.0}
    for page in args.pages or pages():
        start = time.perf_counter()
        nb = run(page, prologue=PROLOGUE, epilogue=EPILOGUE)
        cost = json.loads(nb.metadata["epilogue"].splitlines()[-1])
        cpu = nb.metadata["kernel_time"]["cpu"]
        numba_s = cost["import_numba"] + cost["seconds"]
        total["cpu"] += cpu
        total["numba"] += numba_s
        name = str(page.resolve().relative_to(BOOK)) if page.resolve().is_relative_to(
            BOOK) else str(page)
        print(f"{name:<36}{cpu:>10.1f}s{cost['import_numba']:>12.2f}s"
              f"{cost['first_calls']:>12d}{cost['seconds']:>10.2f}s{cost['misses']:>7d}"
              f"{numba_s / cpu:>11.1%}   ({time.perf_counter() - start:.0f} s wall)",
              flush=True)
    print(f"all pages: kernel CPU {total['cpu']:.1f} s, of which numba (import and first "
          f"calls, wall) {total['numba']:.1f} s")


if __name__ == "__main__":
    main()
