"""Release the exercises to students and grade a class's submissions, with otter-grader, offline.

    python -m tools.exercises release [--out DIR] [--pages DIR]
    python -m tools.exercises grade SUBMISSIONS [--out DIR] [--release DIR] [--workers N]

``release`` turns each master notebook ``exercises/exNN_*.md`` (MyST Markdown, in otter's assign
format: raw cells ``# ASSIGNMENT CONFIG``, ``# BEGIN QUESTION``, ``# BEGIN SOLUTION``,
``# BEGIN TESTS``) into, under ``DIR`` (default ``_build/exercises``):

    student/<name>/<name>.ipynb    the student notebook (public tests only) and kinecheck.py
    autograder/<name>.zip          otter's autograder: every test, public and hidden
    solutions/<name>.ipynb         the notebook with the solutions, for instructors
    manifest.json                  exercises, their questions and points

and rewrites the book's pages ``book/exercises/<name>.md`` from the student notebooks. It then
scans every student file for the lines of the solutions and of the hidden tests, and stops with
an error if one leaked.

``grade`` grades every file under SUBMISSIONS: ``SUBMISSIONS/<student>/<name>.ipynb`` (or
``SUBMISSIONS/<student>__<name>.ipynb``), the exercise found from the notebook's otter metadata or
from ``exNN`` in the file name. Each submission runs through ``otter run`` in its own process,
with a time limit per cell (the kernel is interrupted and the next cells still run), a time limit
per question inside the tests (kinecheck), and one for the whole submission. It writes one
results file per submission, ``DIR/<student>/<name>.json`` (score, maximum and feedback per
question), and ``DIR/summary.csv`` (student, exercise, score, maximum), and prints progress.
Nothing a submission does stops the grading of the others.
"""

import argparse
import csv
import json
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MASTERS = ROOT / "exercises"
SUPPORT = ["kinecheck.py"]
RELEASE = ROOT / "_build" / "exercises"
PAGES = ROOT / "book" / "exercises"
GRADES = ROOT / "_build" / "grades"
FEEDBACK_LIMIT = 6000  # characters of feedback kept per question


def masters():
    return sorted(MASTERS.glob("ex[0-9][0-9]_*.md"))


# ---------------------------------------------------------------------------------------------
# Release


def _master_notebook(path):
    import jupytext
    nb = jupytext.read(path)
    nb.metadata.pop("jupytext", None)
    return nb


def release(out=RELEASE, pages=PAGES, quiet=False):
    """Build the student release from the masters; return the manifest."""
    import nbformat
    import otter.assign

    out, pages = Path(out), Path(pages)
    for sub in ("student", "autograder", "solutions"):
        shutil.rmtree(out / sub, ignore_errors=True)
        (out / sub).mkdir(parents=True)
    pages.mkdir(parents=True, exist_ok=True)
    manifest = {}
    with tempfile.TemporaryDirectory() as tmp:
        for master in masters():
            name = master.stem
            start = time.monotonic()
            stage = Path(tmp) / name
            stage.mkdir()
            nbformat.write(_master_notebook(master), stage / f"{name}.ipynb")
            for f in SUPPORT:
                shutil.copy(MASTERS / f, stage / f)
            log = stage / "assign.log"
            with open(log, "w") as f, redirect_stdout(f), redirect_stderr(f):
                # The tests run against the solutions in CI (tests/test_exercises.py), through
                # `otter run` itself; assign need not run them a second time.
                otter.assign.main(str(stage / f"{name}.ipynb"), str(stage / "dist"),
                                  no_pdfs=True, no_run_tests=True)
            dist = stage / "dist"
            shutil.copytree(dist / "student", out / "student" / name)
            (zip_path,) = (dist / "autograder").glob("*.zip")
            shutil.copy(zip_path, out / "autograder" / f"{name}.zip")
            shutil.copy(dist / "autograder" / f"{name}.ipynb", out / "solutions" / f"{name}.ipynb")
            manifest[name] = _describe(master, out / "autograder" / f"{name}.zip")
            _write_page(out / "student" / name / f"{name}.ipynb", pages / f"{name}.md", name)
            if not quiet:
                print(f"released {name}: {len(manifest[name]['questions'])} questions, "
                      f"{manifest[name]['maximum']:g} points ({time.monotonic() - start:.1f} s)",
                      flush=True)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    leaks = find_leaks(out, pages)
    if leaks:
        raise SystemExit("solutions or hidden tests leaked into student files:\n  "
                         + "\n  ".join(leaks))
    if not quiet:
        print(f"student release in {out / 'student'}; autograders in {out / 'autograder'}; "
              f"book pages in {pages}; no solution line in any student file")
    return manifest


def _describe(master, zip_path):
    """Title, questions (points, function names) of a released exercise."""
    from otter.test_files import ExceptionTestFile

    text = master.read_text()
    title = re.search(r"^# (.+)$", text, re.M).group(1)
    questions = {}
    with zipfile.ZipFile(zip_path) as z:
        for info in sorted(z.namelist()):
            if info.startswith("tests/") and info.endswith(".py"):
                tf = ExceptionTestFile.from_string(z.read(info).decode(), info)
                questions[tf.name] = {
                    "points": tf.possible,
                    "hidden_cases": sum(tc.hidden for tc in tf.test_cases),
                    "public_cases": sum(not tc.hidden for tc in tf.test_cases)}
    return {"title": title, "questions": questions,
            "maximum": sum(q["points"] for q in questions.values())}


PAGE_NOTE = """\
:::{{note}}
This is the student version of the exercise, as a page to read. To do it, open your copy of
`{name}.ipynb` in Jupyter (see {{doc}}`index` for where it comes from), write the functions where
the cells say `...`, and run each `grader.check` cell: it runs the public tests and says what looks
wrong. Further tests run when your instructor grades the class.
:::
"""


def _write_page(student_nb, page, name):
    """The book's page of an exercise: its student notebook as an unexecuted MyST notebook."""
    import jupytext
    import nbformat

    nb = nbformat.read(student_nb, as_version=4)
    nb.metadata = nbformat.from_dict({
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        # The student version cannot run (its functions are `...`): the page shows it as it is.
        "mystnb": {"execution_mode": "off"}})
    for cell in nb.cells:
        cell.metadata = {}
        cell.pop("outputs", None) if cell.cell_type != "code" else cell.update(outputs=[])
        if cell.cell_type == "code":
            cell.execution_count = None
    # The title and introduction first, then the note and otter's set-up cell.
    first_md = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown")
    init = [c for c in nb.cells[:first_md] if c.cell_type == "code"]
    rest = nb.cells[first_md + 1:]
    nb.cells = ([nb.cells[first_md], nbformat.v4.new_markdown_cell(PAGE_NOTE.format(name=name))]
                + init + rest)
    text = jupytext.writes(nb, fmt="md:myst")
    # The jupytext header the book's other pages have, without version stamps, and the
    # execution switch (jupytext drops metadata keys it does not know).
    text = re.sub(r"\n    (format_version|jupytext_version): [^\n]*", "", text, count=2)
    text = text.replace("\n---\n", "\nmystnb:\n  execution_mode: 'off'\n---\n", 1)
    # A target for chapters to link to: {ref}`ex04_three_link_chain`.
    text = text.replace("\n# ", f"\n({name})=\n# ", 1)
    page.write_text(text)


SOLUTION_BLOCK = re.compile(r"# BEGIN SOLUTION[^\n]*\n(.*?)# END SOLUTION", re.S)


def _split_master(master):
    """(secret lines, public lines) of a master: solutions and hidden tests against the rest."""
    nb = _master_notebook(master)
    secret, public = set(), set()
    for cell in nb.cells:
        src = cell.source
        if cell.cell_type != "code":
            public.update(src.splitlines())
        elif re.match(r'\s*"""\s*# BEGIN TEST CONFIG', src) and re.search(
                r"^\s*hidden:\s*true", src, re.M):
            secret.update(src.split("# END TEST CONFIG", 1)[1].splitlines())
        else:
            secret.update(ln for block in SOLUTION_BLOCK.findall(src) for ln in block.splitlines())
            public.update(SOLUTION_BLOCK.sub("", src).splitlines())
    return secret, public


def secret_lines():
    """{line: master} of the lines that must never reach a student.

    A line of a solution or of a hidden test is secret unless it also appears in the public part
    of some master or in a support file (an import, a loop header): the student files are made of
    those public parts only, so a secret line found in one is a leak.
    """
    secret, public = {}, set()
    for master in masters():
        s, p = _split_master(master)
        public |= {ln.strip() for ln in p}
        for ln in s:
            secret.setdefault(ln.strip(), master.stem)
    for f in SUPPORT:
        public |= {ln.strip() for ln in (MASTERS / f).read_text().splitlines()}
    # Very short lines (`return x`, a bracket) prove nothing either way.
    return {ln: m for ln, m in secret.items()
            if len(ln) >= 12 and not ln.startswith("#") and ln not in public}


def student_files(out, pages=None):
    files = [p for p in (Path(out) / "student").rglob("*") if p.is_file()]
    if pages is not None:
        files += sorted(Path(pages).glob("ex[0-9][0-9]_*.md"))
    return files


def find_leaks(out, pages=None):
    """``file: line`` for every secret line of any master found in a student file."""
    secrets = secret_lines()
    leaks = []
    markers = ("# BEGIN SOLUTION", "# END SOLUTION", "BEGIN TEST CONFIG", "hidden: true")
    for path in student_files(out, pages):
        text = path.read_text(errors="replace")
        texts = [text]
        if path.suffix == ".ipynb":
            # Notebooks hold their cells and public tests as JSON strings: read them decoded.
            nb = json.loads(text)
            texts += ["".join(c["source"]) if isinstance(c["source"], list) else c["source"]
                      for c in nb.get("cells", [])]
            texts += list(nb.get("metadata", {}).get("otter", {}).get("tests", {}).values())
        found = {ln.strip() for t in texts for ln in t.splitlines()}
        leaks += [f"{path}: {ln}  (from {secrets[ln]})" for ln in sorted(found & set(secrets))]
        leaks += [f"{path}: contains the marker {m!r}" for m in markers
                  if any(m in t for t in texts)]
    return leaks


# ---------------------------------------------------------------------------------------------
# Grading one notebook in this process (the masters and blank copies, in tests)


def grade_in_process(notebook, autograder_zip, workdir):
    """Execute a notebook's code cells here and run the autograder's tests on what it defines.

    For trusted notebooks only (the masters, the blank student copies): no isolation, no time
    limit beyond kinecheck's. Returns {question: (score, maximum, feedback)}.
    """
    import nbformat
    from otter.test_files import ExceptionTestFile

    workdir = Path(workdir)
    with zipfile.ZipFile(autograder_zip) as z:
        z.extractall(workdir / "autograder")
    for f in (workdir / "autograder" / "files").glob("*"):
        shutil.copy(f, workdir / f.name)
    nb = nbformat.read(notebook, as_version=4)
    env = {"__name__": "__main__"}
    sys.modules.pop("kinecheck", None)  # each notebook gets a fresh kinecheck, as in a kernel
    cwd = os.getcwd()
    sys.path.insert(0, str(workdir))
    try:
        os.chdir(workdir)
        for cell in nb.cells:
            if cell.cell_type != "code" or "otter" in cell.source:
                continue
            try:
                exec(compile(cell.source, f"<{Path(notebook).name} cell>", "exec"), env)
            except Exception:  # a failing cell fails its questions through their tests
                pass
        results = {}
        for path in sorted((workdir / "autograder" / "tests").glob("*.py")):
            tf = ExceptionTestFile.from_file(str(path))
            tf.run(env)
            results[tf.name] = (tf.score, tf.possible, tf.summary())
        return results
    finally:
        os.chdir(cwd)
        sys.path.remove(str(workdir))


# ---------------------------------------------------------------------------------------------
# Grading a folder of submissions


def _discover(submissions, manifest):
    """[(student, exercise or None, path)] for every file under ``submissions``."""
    submissions = Path(submissions)
    found = []
    for path in sorted(submissions.rglob("*")):
        rel = path.relative_to(submissions)
        if not path.is_file() or any(p.startswith(".") for p in rel.parts):
            continue
        if len(rel.parts) >= 2:
            student = rel.parts[0]
        else:
            student = path.stem.split("__")[0] if "__" in path.stem else path.stem
        found.append((student, _exercise_of(path, manifest), path))
    return found


def _exercise_of(path, manifest):
    """The exercise of a submission: the notebook's otter metadata, else exNN in its name."""
    try:
        meta = json.loads(path.read_text())["metadata"]["otter"]["assignment_name"]
        if meta in manifest:
            return meta
    except Exception:  # not a notebook, or no otter metadata: the file name decides
        pass
    m = re.search(r"(ex\d\d)", path.name)
    if m:
        for name in manifest:
            if name.startswith(m.group(1)):
                return name
    return None


def _patch_execution(cell_timeout, check_timeout):
    """Make otter's notebook execution time-limit each cell and carry on after a timeout."""
    import nbconvert.preprocessors as pre

    base = pre.ExecutePreprocessor

    class TimeLimitedExecutePreprocessor(base):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.interrupt_on_timeout = True
            # Otter's cells (its set-up imports otter, slow on a busy machine) and the cells that
            # run tests (grader.check) get the tests' time limit; the student's cells the other.
            self.timeout_func = lambda cell: (
                check_timeout if "otter" in cell.source or ".check(" in cell.source
                or "Checker." in cell.source else cell_timeout)
            self.iopub_timeout = 30

    pre.ExecutePreprocessor = TimeLimitedExecutePreprocessor


def _run_otter(notebook, autograder_zip, workdir, cell_timeout, check_timeout):
    """The body of a grading process: ``otter run`` on one notebook, output into workdir."""
    os.setpgrp()
    _patch_execution(cell_timeout, check_timeout)
    import otter.run
    with open(Path(workdir) / "otter.log", "w") as log, redirect_stdout(log), \
            redirect_stderr(log):
        # The kernel writes to the file descriptors it inherits: into the log, off the terminal.
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            otter.run.main(str(notebook), autograder=str(autograder_zip),
                           output_dir=str(workdir), no_logo=True)
        except BaseException:  # a dead kernel and the like: the log says what, the parent tells
            traceback.print_exc(file=log)
            log.flush()
            os._exit(1)


def _zero(questions, message):
    return {q: {"score": 0.0, "maximum": info["points"], "feedback": message}
            for q, info in questions.items()}


def _prepare(path, exercise, workdir):
    """Copy a submission for grading, as ``<exercise>.ipynb``; None and a message if it is not a
    notebook."""
    import nbformat
    try:
        nb = nbformat.read(path, as_version=4)
        nbformat.validate(nb)
    except Exception as e:  # noqa: BLE001 - any unreadable file is "not a notebook"
        return None, (f"{path.name} is not a Jupyter notebook that can be read "
                      f"({type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}); "
                      "submit the .ipynb file saved by Jupyter")
    # Saved outputs play no part in grading (the notebook runs again), and can be huge.
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    nb.metadata.setdefault("otter", {})["assignment_name"] = exercise
    target = Path(workdir) / f"{exercise}.ipynb"
    nbformat.write(nb, target)
    return target, None


def _read_results(workdir, questions):
    data = json.loads((Path(workdir) / "results.json").read_text())
    per = {}
    for t in data.get("tests", []):
        if "score" in t and t.get("name") in questions:
            text = t.get("output") or ""
            if len(text) > FEEDBACK_LIMIT:
                text = text[:FEEDBACK_LIMIT] + "\n[feedback cut here]"
            per[t["name"]] = {"score": float(t["score"]), "maximum": float(t["max_score"]),
                              "feedback": text}
    missing = set(questions) - set(per)
    per.update(_zero({q: questions[q] for q in missing},
                     "no result for this question (its tests did not run)"))
    return per


def grade(submissions, out=GRADES, release_dir=RELEASE, workers=2, cell_timeout=60.0,
          check_timeout=None, submission_timeout=None, quiet=False):
    """Grade every file under ``submissions``; write results and summary; return the rows."""
    manifest_path = Path(release_dir) / "manifest.json"
    if not manifest_path.exists():
        raise SystemExit(f"no release at {release_dir}: run `make exercises` first")
    manifest = json.loads(manifest_path.read_text())
    limit = float(os.environ.get("LIELIB_EXERCISE_TIME_LIMIT", "30"))
    check_timeout = check_timeout or 3 * limit + 60
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = _discover(submissions, manifest)
    if not jobs:
        raise SystemExit(f"no submissions under {submissions}")
    import otter.run  # noqa: F401 - imported once here, shared by every forked grading process
    import nbconvert.preprocessors  # noqa: F401

    context = multiprocessing.get_context("fork")
    tmp = Path(tempfile.mkdtemp(prefix="grading-"))
    rows, pending, running, done = [], list(enumerate(jobs)), {}, 0
    used_names = set()

    def finish(i, result):
        nonlocal done
        done += 1
        student, exercise, path = jobs[i]
        key = (student, exercise or "unknown")
        stem, k = key[1], 1
        while (student, stem) in used_names:
            k += 1
            stem = f"{key[1]}-{k}"
        used_names.add((student, stem))
        result.update(student=student, exercise=exercise or "unknown",
                      file=str(path.relative_to(submissions)))
        result["score"] = sum(q["score"] for q in result["questions"].values())
        result["maximum"] = (manifest[exercise]["maximum"] if exercise else 0.0)
        (out / student).mkdir(parents=True, exist_ok=True)
        (out / student / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
        rows.append((student, result["exercise"], result["score"], result["maximum"]))
        if not quiet:
            note = f"  ({result['error']})" if result.get("error") else ""
            print(f"[{done:>{len(str(len(jobs)))}}/{len(jobs)}] {result['file']}: "
                  f"{result['score']:g}/{result['maximum']:g} in {result['seconds']:.1f} s"
                  f"{note}", flush=True)

    try:
        while pending or running:
            while pending and len(running) < workers:
                i, (student, exercise, path) = pending.pop(0)
                start = time.monotonic()
                if exercise is None:
                    finish(i, {"questions": {}, "seconds": 0.0, "error":
                               "no exercise recognised: name the file after its exercise "
                               "(for example ex04_three_link_chain.ipynb)"})
                    continue
                questions = manifest[exercise]["questions"]
                workdir = tmp / f"job{i}"
                workdir.mkdir()
                notebook, problem = _prepare(path, exercise, workdir)
                if problem:
                    finish(i, {"questions": _zero(questions, problem), "seconds": 0.0,
                               "error": "not a notebook"})
                    continue
                budget = submission_timeout or (
                    cell_timeout * 4 + check_timeout * len(questions) + 120)
                proc = context.Process(
                    target=_run_otter, args=(notebook, Path(release_dir) / "autograder" /
                                             f"{exercise}.zip", workdir, cell_timeout,
                                             check_timeout))
                proc.start()
                running[i] = (proc, start, budget, workdir, questions)
            time.sleep(0.05)
            for i, (proc, start, budget, workdir, questions) in list(running.items()):
                elapsed = time.monotonic() - start
                if proc.is_alive() and elapsed < budget:
                    continue
                result = {"seconds": elapsed}
                if proc.is_alive():
                    _kill(proc)
                    result["error"] = f"stopped after {budget:g} s"
                    result["questions"] = _zero(
                        questions, f"grading stopped after {budget:g} s: the notebook did not "
                        "finish (an endless loop that ignores interrupts?)")
                elif (workdir / "results.json").exists():
                    result["questions"] = _read_results(workdir, questions)
                else:
                    tail = ""
                    if (workdir / "otter.log").exists():
                        lines = (workdir / "otter.log").read_text(errors="replace").splitlines()
                        tail = "\n".join(ln for ln in lines if "WARNING | Kernel" not in ln)[-600:]
                    result["error"] = f"otter run failed (exit code {proc.exitcode})"
                    result["questions"] = _zero(
                        questions, "grading failed: the notebook could not be run to the end "
                        f"(did it end the kernel, e.g. with os._exit?). Log tail:\n{tail}")
                del running[i]
                finish(i, result)
    finally:
        for proc, *_ in running.values():
            _kill(proc)
        shutil.rmtree(tmp, ignore_errors=True)
    rows.sort()
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["student", "exercise", "score", "maximum"])
        w.writerows((s, e, f"{sc:g}", f"{mx:g}") for s, e, sc, mx in rows)
    if not quiet:
        print(f"graded {len(rows)} submissions: results in {out}, class summary in "
              f"{out / 'summary.csv'}")
    return rows


def _kill(proc):
    """End a grading process and everything it started in its process group.

    Its kernel runs in a session of its own and exits by itself when its parent is gone
    (ipykernel's parent poller)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):  # killed before it made its own group
        proc.kill()
    proc.join(5)


# ---------------------------------------------------------------------------------------------


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m tools.exercises", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("release", help="build the student release from the masters")
    r.add_argument("--out", default=RELEASE, type=Path)
    r.add_argument("--pages", default=PAGES, type=Path)
    g = sub.add_parser("grade", help="grade a folder of submissions")
    g.add_argument("submissions", type=Path)
    g.add_argument("--out", default=GRADES, type=Path)
    g.add_argument("--release", default=RELEASE, type=Path)
    g.add_argument("--workers", default=max(1, min(4, os.cpu_count() or 1)), type=int)
    g.add_argument("--cell-timeout", default=60.0, type=float,
                   help="seconds a cell of a submission may run (default 60)")
    g.add_argument("--submission-timeout", default=None, type=float,
                   help="seconds for a whole submission (default from the cell limits)")
    args = p.parse_args(argv)
    if args.command == "release":
        release(args.out, args.pages)
    else:
        grade(args.submissions, args.out, args.release, args.workers, args.cell_timeout,
              submission_timeout=args.submission_timeout)


if __name__ == "__main__":
    main()
