"""Inside the grader's sandbox: run a submission's cells, then call its functions on given inputs.

    python sandbox_runner.py job.json answers.json

Runs in a bubblewrap sandbox that holds this file, ``checking.py``, the submission and the job
(the inputs the trusted grader chose), and nothing of the grader's: no reference, no test, no
other submission. It writes the answers (or what went wrong with each call) to ``answers.json``
as data (:func:`checking.encode`); the trusted grader compares them with its references in a
process that never runs student code. Whatever a submission does here, at worst it changes its
own answers.

The job: ``{"notebook": path, "cells": n, "cell_time_limit": s, "calls": [{"id", "fn",
"budget", "args", "forbidden": ["module.name", ...]}]}``: the first ``n`` code cells run, each
with a time limit; then each call, with the time budget shared by the calls of one ``budget``
group, printed output capped and forbidden library functions trapped (checking.call).
"""

import contextlib
import json
import signal
import sys
import time
import types


class CellTimeout(BaseException):
    """The time of a cell is up (a BaseException: ``except Exception`` cannot catch it)."""


def stub_otter():
    """``import otter`` and ``grader.check(...)`` work and do nothing: the grade is not here."""
    otter = types.ModuleType("otter")

    class Notebook:
        def __init__(self, *args, **kwargs):
            pass

        def __getattr__(self, name):
            return lambda *args, **kwargs: None

    otter.Notebook = Notebook
    sys.modules["otter"] = otter


def run_cells(sources, limit, log):
    """Run code cells in an IPython shell (magics work), each within ``limit`` seconds."""
    from IPython.core.interactiveshell import InteractiveShell

    import checking

    shell = InteractiveShell.instance()

    stopped = []

    def alarm(signum, frame):
        stopped.append(True)
        raise CellTimeout

    for k, src in enumerate(sources):
        stopped.clear()
        signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, limit, 0.5)  # repeats: a bare except cannot outlast it
        out = checking._Capped(checking.OUTPUT_LIMIT)
        start = time.monotonic()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                result = shell.run_cell(src, store_history=False, silent=True)
            status = "ok" if result.success else "raised"
            if stopped:  # IPython reports the interrupted cell as one that raised
                status = f"stopped after {limit:g} s"
        except CellTimeout:
            status = f"stopped after {limit:g} s"
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        log.append({"cell": k, "status": status, "seconds": round(time.monotonic() - start, 3)})
    return shell.user_ns


def main(job_path, answers_path):
    # Opened before any student code runs: the answers go where the grader looks for them.
    answers_file = open(answers_path, "w")
    with open(job_path) as f:
        job = json.load(f)
    sys.path.insert(0, ".")
    import checking

    stub_otter()
    with open(job["notebook"]) as f:  # the grader wrote it (nbformat 4): plain JSON
        cells = json.load(f)["cells"]
    sources = ["".join(c["source"]) if isinstance(c["source"], list) else c["source"]
               for c in cells if c["cell_type"] == "code"][: job["cells"]]
    log = []
    ns = run_cells(sources, float(job["cell_time_limit"]), log)
    budgets, answers = {}, {}
    for c in job["calls"]:
        budget = budgets.setdefault(c["budget"], checking.Budget())
        fn = ns.get(c["fn"])
        try:
            args = checking.decode(c["args"])
            result = checking.call(fn, c["fn"], tuple(args), budget, checking.resolve_functions(c["forbidden"]))
            answers[c["id"]] = {"ok": checking.encode(result)}
        except AssertionError as e:
            answers[c["id"]] = {"error": str(e)[:2000]}
    json.dump({"cells": log, "answers": answers}, answers_file)
    answers_file.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
