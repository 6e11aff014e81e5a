"""Trusted grading: student code runs sandboxed on inputs the grader chose; the grade is computed
here, in a process that never runs student code, against references that never leave it.

Three steps for each exercise and submission:

1. **Record** (trusted, once per exercise). The exercise's own tests (public and hidden, from the
   autograder that ``otter assign`` built) run here against the instructor's solution, with each
   function the tests take wrapped so that every call is recorded: the inputs the checks pass,
   in order, and the solution's answers. The public cases' inputs and answers become the
   release's ``public_cases.json`` (the student's formative ``grader.check``); all of them
   become the jobs of step 2.
2. **Run** (untrusted, sandboxed, once per question). The submission's code cells up to the
   end of the question (the cell of its ``grader.check``) run in a bubblewrap sandbox
   (:func:`sandbox_command`): read-only system, no network, a private /tmp and home, no view of
   other processes or of the grader's files, a time and a memory limit, every process ending with
   it. Then the recorded calls are made on the student's functions, and the answers (or what
   went wrong) come back as data (``checking.encode``: JSON, never code). One sandbox per
   question: a dead kernel or a timeout in a later question costs only that question.
3. **Replay** (trusted). The same tests run again here, each call of a student function now
   answered by the recorded answer of step 2 (``checking.decode``), so the comparisons, the
   diagnosis of typical mistakes and the feedback are the tests' own; the score of each
   question is clamped to the points of the manifest, hidden cases weigh three quarters.

Nothing here imports, unpickles or executes anything a submission produced.
"""

import contextlib
import copy
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import threading
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNNER = ROOT / "tools" / "sandbox_runner.py"
CHECKING = ROOT / "exercises" / "checking.py"
#: Share of a question's points carried by its public test cases; the hidden ones carry the rest.
PUBLIC_WEIGHT = 0.25
ANSWERS_LIMIT = 20_000_000  # bytes of answers a sandbox may return
_LOCK = threading.Lock()
MEMORY_LIMIT = 8 * 2**30  # address space of a sandboxed run (numba and OpenBLAS reserve a lot)


# ---------------------------------------------------------------------------------------------
# 1. Record: the tests against the solution, every call to a tested function written down


@dataclass
class Recorded:
    """The calls one test case made, in order: (function, check, budget group, args, answer)."""
    question: str
    test: str
    hidden: bool
    calls: list = field(default_factory=list)


@contextlib.contextmanager
def trusted_tests(autograder_zip, workdir):
    """The autograder's test files and its support files (the trusted kinecheck), importable."""
    from otter.test_files import ExceptionTestFile

    workdir = Path(workdir)
    with zipfile.ZipFile(autograder_zip) as z:
        z.extractall(workdir / "autograder")
    files = workdir / "autograder" / "files"
    for name in ("kinecheck", "checking"):
        sys.modules.pop(name, None)
    sys.path.insert(0, str(files))
    try:
        import kinecheck
        tests = [ExceptionTestFile.from_file(str(p))
                 for p in sorted((workdir / "autograder" / "tests").glob("*.py"))]
        yield kinecheck, tests
    finally:
        sys.path.remove(str(files))
        for name in ("kinecheck", "checking"):
            sys.modules.pop(name, None)


def solution_namespace(solution_notebook, workdir):
    """The names the instructor's solution defines (trusted code, executed here)."""
    import nbformat

    class NoGrader:  # the solution's own grader.check cells: the tests run here instead
        def check(self, *args, **kwargs):
            return None

    nb = nbformat.read(solution_notebook, as_version=4)
    env = {"__name__": "__main__", "grader": NoGrader()}
    cwd = os.getcwd()
    try:
        os.chdir(workdir)
        for cell in nb.cells:
            if cell.cell_type == "code" and "import otter" not in cell.source:
                exec(compile(cell.source, f"<{Path(solution_notebook).name}>", "exec"), env)
    finally:
        os.chdir(cwd)
    return env


def _parameters(test_case):
    import inspect
    return list(inspect.signature(test_case.body.test_func).parameters)


def record(solution_notebook, autograder_zip, workdir):
    """Run every test case against the solution; return {question: [Recorded, ...]}."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    with trusted_tests(autograder_zip, workdir) as (kinecheck, tests):
        env = solution_namespace(solution_notebook, workdir)
        state = {"check": None, "budget": 0}
        original = kinecheck.check

        def counting_check(name, fn, seeds, mistakes=None, edge=False):
            state["check"] = f"{name}|{list(seeds)}|{edge}"
            state["budget"] += 1
            q = kinecheck.QUESTIONS[name]
            state["forbidden"] = [f"{f.__module__}.{f.__name__}"
                                  for f in (q.forbidden() if q.forbidden else ())]
            state["name"] = name
            return original(name, fn, seeds, mistakes=mistakes, edge=edge)

        kinecheck.check = counting_check
        recorded = {}
        try:
            for tf in tests:
                for tc in tf.test_cases:
                    rec = Recorded(tf.name, tc.name, tc.hidden)

                    def recorder(fname, fn=None, rec=rec):
                        def wrapped(*args):
                            answer = fn(*copy.deepcopy(args))
                            rec.calls.append(dict(
                                fn=fname, check=state["check"], name=state["name"],
                                budget=state["budget"], args=copy.deepcopy(args),
                                answer=copy.deepcopy(answer), forbidden=state["forbidden"]))
                            return answer
                        return wrapped

                    local = {p: recorder(p, env[p]) for p in _parameters(tc)}
                    tc.body.call_func(local)  # the solution must pass: it raises otherwise
                    recorded.setdefault(tf.name, []).append(rec)
        finally:
            kinecheck.check = original
    return recorded


def public_cases(recorded, questions):
    """The public test cases as data for the student's release: for each check of a public
    test (key ``name|seeds|edge``), the inputs of its calls in order, and the solution's answer
    where the question has one right answer (``questions``: kinecheck.QUESTIONS). Questions
    checked statistically (``verify``) keep inputs only: their check needs the grader."""
    checking = _checking()
    checks = {}
    for recs in recorded.values():
        for rec in recs:
            if rec.hidden:
                continue
            for c in rec.calls:
                q = questions[c["name"]]
                entry = checks.setdefault(c["check"], {
                    "name": c["name"], "tol": q.tol, "parts": [p.name for p in q.parts],
                    "statistical": q.verify is not None, "calls": []})
                entry["calls"].append({
                    "fn": c["fn"], "args": checking.encode(c["args"]),
                    "want": None if entry["statistical"] else checking.encode(c["answer"]),
                    "forbidden": c["forbidden"]})
    return {"format": 1, "checks": checks}


# ---------------------------------------------------------------------------------------------
# 2. Run: the submission in a sandbox, one question at a time


def sandbox_command(work, python=sys.executable):
    """bubblewrap around the runner: the system read-only, the repository hidden but for the
    venv and lielib, a private /tmp and home, no network, its own PID namespace (its processes
    end with it), and ``work`` the only writable folder."""
    bwrap = shutil.which("bwrap")
    if bwrap is None:
        raise SystemExit("grading needs bubblewrap (Debian's `bubblewrap`): apt-get install "
                         "bubblewrap, or run `make grade`, which installs it")
    venv = Path(sys.prefix)
    hide = [p for p in (Path("/work"), Path("/tmp"), ROOT) if p.exists()]
    cmd = [bwrap, "--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc"]
    for p in hide:
        cmd += ["--tmpfs", str(p)]
    for keep in (venv, ROOT / "lielib"):
        cmd += ["--ro-bind", str(keep), str(keep)]
    cmd += ["--bind", str(work), str(work), "--chdir", str(work),
            "--unshare-all", "--die-with-parent", "--new-session",
            "--setenv", "HOME", str(work / "home"), "--setenv", "IPYTHONDIR", str(work / "ipy"),
            "--setenv", "MPLBACKEND", "Agg", "--setenv", "NUMBA_CACHE_DIR", str(work / "numba"),
            "--setenv", "TMPDIR", str(work / "tmp"), "--setenv", "OPENBLAS_NUM_THREADS", "1",
            "--", python, str(work / "sandbox_runner.py"), "job.json", "answers.json"]
    return cmd


def _limits():
    os.setsid()
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _checking():
    """exercises/checking.py under a private name, for encoding outside the tests' context."""
    import importlib.util

    name = "_grading_checking"
    with _LOCK:  # the sandboxes are started from threads
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, CHECKING)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[name] = module
    return sys.modules[name]


def calls_of(recorded_question):
    """[(id, call)] of one question's recorded test cases, ids ``test/k``."""
    return [(f"{rec.test}/{k}", c) for rec in recorded_question for k, c in enumerate(rec.calls)]


def _warm_numba_cache(target):
    """Copy the grader's compiled lielib formulas to where the sandbox's lielib looks for them.

    Inside the sandbox lielib's own folder is read-only, so lielib keeps its compiled formulas
    under ``$NUMBA_CACHE_DIR/lielib-<digest of its sources>`` (lielib._compiled); without a copy
    every sandbox would compile them again. The recording step (trusted) has compiled those the
    exercises use."""
    try:
        from lielib import _compiled
    except ImportError:  # a lielib without compiled formulas
        return
    source = Path(_compiled.CACHE_DIR)
    if source.is_dir():
        shutil.copytree(source, target / f"lielib-{_compiled.sources_digest()}",
                        dirs_exist_ok=True)


def run_question(notebook, cells, calls, work, cell_time_limit, timeout):
    """Run ``cells`` code cells of ``notebook`` and ``calls`` [(id, call)] in a fresh sandbox in
    ``work``. Returns (answers {id: {"ok"|"error": ...}}, cell log, problem or None)."""
    checking = _checking()

    work = Path(work)
    work.mkdir(parents=True)
    for sub in ("home", "ipy", "numba", "tmp"):
        (work / sub).mkdir()
    _warm_numba_cache(work / "numba")
    shutil.copy(RUNNER, work / "sandbox_runner.py")
    shutil.copy(CHECKING, work / "checking.py")
    shutil.copy(notebook, work / "submission.ipynb")
    job = {"notebook": "submission.ipynb", "cells": cells, "cell_time_limit": cell_time_limit,
           "calls": [dict(id=i, fn=c["fn"], budget=c["budget"],
                          args=checking.encode(c["args"]), forbidden=c["forbidden"])
                     for i, c in calls]}
    (work / "job.json").write_text(json.dumps(job))
    proc = subprocess.Popen(sandbox_command(work), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=open(work / "stderr.txt", "wb"),
                            preexec_fn=_limits)
    problem = None
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        problem = (f"the notebook did not finish this question within {timeout:g} s (an "
                   "endless loop that ignores the time limit?)")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    answers_path = work / "answers.json"
    answers, log = {}, []
    if problem is None:
        size = answers_path.stat().st_size if answers_path.exists() else 0
        if size == 0:
            problem = (f"the notebook ended its Python process before this question was "
                       f"answered (exit code {proc.returncode}: os._exit, a crash, or memory?)")
        elif size > ANSWERS_LIMIT:
            problem = "the answers are too large to read"
        else:
            try:
                data = json.loads(answers_path.read_text())
                answers, log = dict(data["answers"]), list(data["cells"])[:10000]
            except (ValueError, KeyError, TypeError):
                problem = "the answers could not be read (the notebook overwrote them?)"
    return answers, log, problem


# ---------------------------------------------------------------------------------------------
# 3. Replay: the tests again, each call answered by what the sandbox returned


def replay(autograder_zip, workdir, recorded, answers, problems, points):
    """Score each question from the sandbox's answers; {question: result}."""
    results = {}
    with trusted_tests(autograder_zip, workdir) as (_, tests):
        checking = sys.modules["checking"]  # the one the trusted kinecheck catches failures of
        for tf in tests:
            q = tf.name
            outcome = []
            by_test = {r.test: r for r in recorded[q]}
            for tc in tf.test_cases:
                rec = by_test[tc.name]
                state = {"k": 0}

                def replayer(fname, rec=rec, state=state):
                    def answered(*args):
                        k = state["k"]
                        state["k"] += 1
                        if k >= len(rec.calls) or rec.calls[k]["fn"] != fname:
                            raise RuntimeError(f"replay of {rec.test} left the recording "
                                               f"at call {k}")
                        got = answers[q].get(f"{rec.test}/{k}")
                        if got is None:
                            raise checking.RecordedFailure(
                                problems.get(q) or "this call did not return")
                        if "error" in got:
                            raise checking.RecordedFailure(str(got["error"]))
                        return checking.decode(got["ok"])
                    return answered

                local = {p: replayer(p) for p in _parameters(tc)}
                try:
                    tc.body.call_func(local)
                    outcome.append((tc.hidden, True, ""))
                except RuntimeError:
                    raise
                except Exception as e:  # noqa: BLE001 - a failed test's message is feedback
                    outcome.append((tc.hidden, False, f"{type(e).__name__}: {e}"))
            results[q] = score(outcome, points[q])
            if problems.get(q):
                results[q]["problem"] = problems[q]
    return results


def score(outcome, points):
    """Points for a question from [(hidden, passed, message)]: public cases carry
    PUBLIC_WEIGHT of the points, hidden ones the rest (all of it when a kind is missing)."""
    public = [passed for hidden, passed, _ in outcome if not hidden]
    hidden = [passed for h, passed, _ in outcome if h]
    if public and hidden:
        frac = PUBLIC_WEIGHT * sum(public) / len(public) + (1 - PUBLIC_WEIGHT) * (
            sum(hidden) / len(hidden))
    else:
        cases = public or hidden
        frac = sum(cases) / len(cases) if cases else 0.0
    value = min(max(points * frac, 0.0), points)
    feedback = "\n".join(("hidden test: " if h else "public test: ") + m
                         for h, p, m in outcome if not p)
    return {"score": round(value, 6), "maximum": points, "feedback": feedback,
            "cases": [{"hidden": h, "passed": p} for h, p, _ in outcome]}


# ---------------------------------------------------------------------------------------------


def ensure_bubblewrap():
    """Install Debian's bubblewrap when it is missing and we may (root, apt-get), as
    tools.browser installs chromium; return the path of bwrap or None."""
    from tools import browser

    if shutil.which("bwrap") is None:
        browser.apt_install("bubblewrap", "for the grader's sandbox")
    return shutil.which("bwrap")


if __name__ == "__main__":
    if sys.argv[1:] == ["ensure"]:
        path = ensure_bubblewrap()
        print(f"tools.grading: sandboxes will use {path}" if path else
              "tools.grading: NO bubblewrap: grading will stop with a message")
    else:
        raise SystemExit("usage: python -m tools.grading ensure")
