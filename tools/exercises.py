"""Release the exercises to students and grade a class's submissions, with otter-grader, offline.

    python -m tools.exercises release [--out DIR] [--pages DIR]
    python -m tools.exercises grade SUBMISSIONS [--out DIR] [--release DIR] [--workers N]

``release`` turns each master notebook ``exercises/exNN_*.md`` (MyST Markdown, in otter's assign
format: raw cells ``# ASSIGNMENT CONFIG``, ``# BEGIN QUESTION``, ``# BEGIN SOLUTION``,
``# BEGIN TESTS``) into, under ``DIR`` (default ``_build/exercises``):

    student/<name>/<name>.ipynb    the student notebook (public tests only), kinecheck.py (the
                                   public checks: no reference inside), checking.py and
                                   public_cases.json (inputs and answers of the public cases)
    autograder/<name>.zip          otter's autograder: every test, public and hidden, and the
                                   trusted kinecheck (references, typical mistakes)
    solutions/<name>.ipynb         the notebook with the solutions, for instructors
    manifest.json                  exercises, their questions and points

and rewrites the book's pages ``book/exercises/<name>.md`` from the student notebooks. It then
scans every student file for the lines of the solutions, of the hidden tests and of the trusted
kinecheck, and stops with an error if one leaked.

``grade`` grades every file under SUBMISSIONS: ``SUBMISSIONS/<student>/<name>.ipynb`` (or
``SUBMISSIONS/<student>__<name>.ipynb``), the exercise found from ``exNN`` in the file name (the
notebook's metadata is compared with it and a mismatch reported). The grade is computed by
:mod:`tools.grading`: the submission's code runs in a bubblewrap sandbox, one question at a time,
on inputs the grader recorded from its own tests; the answers come back as data and the tests
are replayed on them in this process, which never runs student code. It writes one results file
per submission, ``DIR/<student>/<name>.json`` (score, maximum, feedback and the fate of each test
case per question), and ``DIR/summary.csv`` (student, exercise, score, maximum).
"""

import argparse
import csv
import json
import os
import re
import shutil
import sys
import tempfile
import time
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MASTERS = ROOT / "exercises"
SUPPORT = ["kinecheck.py", "checking.py"]  # beside each master for otter assign (trusted)
PUBLIC_KINECHECK = MASTERS / "public" / "kinecheck.py"  # what students get as kinecheck.py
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
            _publish_checks(out, name, stage)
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


def _publish_checks(out, name, stage):
    """The student's checks: the public kinecheck (no reference inside) and the public cases,
    recorded from the solution by the grader's own tests (tools.grading.record)."""
    from tools import grading

    recorded = grading.record(out / "solutions" / f"{name}.ipynb",
                              out / "autograder" / f"{name}.zip", stage / "record")
    with grading.trusted_tests(out / "autograder" / f"{name}.zip", stage / "questions") as (
            kinecheck, _):
        cases = grading.public_cases(recorded, kinecheck.QUESTIONS)
    student = out / "student" / name
    shutil.copy(PUBLIC_KINECHECK, student / "kinecheck.py")
    (student / "public_cases.json").write_text(json.dumps(cases) + "\n")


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
    for f in (MASTERS / "checking.py", PUBLIC_KINECHECK):
        public |= {ln.strip() for ln in f.read_text().splitlines()}
    for ln in (MASTERS / "kinecheck.py").read_text().splitlines():
        secret.setdefault(ln.strip(), "kinecheck.py")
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
    """The exercise of a submission, from ``exNN`` in its file name (its metadata is only
    compared with it: a notebook cannot choose to be graded as another exercise)."""
    m = re.search(r"(ex\d\d)", path.name)
    if m:
        for name in manifest:
            if name.startswith(m.group(1)):
                return name
    return None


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
    target = Path(workdir) / f"{exercise}.ipynb"
    nbformat.write(nb, target)
    return target, None


def _metadata_exercise(path):
    try:
        return json.loads(path.read_text())["metadata"]["otter"]["assignment_name"]
    except Exception:  # noqa: BLE001 - not a notebook, or no otter metadata
        return None


def _cells_for(notebook, question):
    """How many code cells run for ``question``: up to its ``grader.check`` cell (a later cell's
    loop or crash cannot cost it), or all of them when the student removed that cell."""
    import nbformat

    code = [c.source for c in nbformat.read(notebook, as_version=4).cells
            if c.cell_type == "code"]
    marks = (f'grader.check("{question}")', f"grader.check('{question}')")
    for k, src in enumerate(code):
        if any(m in src for m in marks):
            return k + 1
    return len(code)


def _zero(questions, message):
    return {q: {"score": 0.0, "maximum": info["points"], "feedback": message}
            for q, info in questions.items()}


def grade(submissions, out=GRADES, release_dir=RELEASE, workers=2, cell_timeout=60.0,
          question_timeout=None, quiet=False):
    """Grade every file under ``submissions`` (tools.grading: sandboxed runs, trusted replay);
    write one results file per submission and ``summary.csv``; return the summary rows."""
    from concurrent.futures import ThreadPoolExecutor

    from tools import grading

    manifest_path = Path(release_dir) / "manifest.json"
    if not manifest_path.exists():
        raise SystemExit(f"no release at {release_dir}: run `make exercises` first")
    manifest = json.loads(manifest_path.read_text())
    limit = float(os.environ.get("LIELIB_EXERCISE_TIME_LIMIT", "30"))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = _discover(submissions, manifest)
    if not jobs:
        raise SystemExit(f"no submissions under {submissions}")
    tmp = Path(tempfile.mkdtemp(prefix="grading-"))
    release_dir = Path(release_dir)
    recordings = {}
    rows, used = [], set()
    try:
        # Step 1, trusted: each exercise's tests against its solution, every call recorded.
        for exercise in sorted({e for _, e, _ in jobs if e}):
            recordings[exercise] = grading.record(
                release_dir / "solutions" / f"{exercise}.ipynb",
                release_dir / "autograder" / f"{exercise}.zip", tmp / "record" / exercise)
        # Step 2, untrusted: one sandbox per submission and question.
        runs, results = [], {}
        for i, (student, exercise, path) in enumerate(jobs):
            if exercise is None:
                results[i] = {"questions": {}, "error": "no exercise recognised: name the file "
                              "after its exercise (for example ex04_three_link_chain.ipynb)"}
                continue
            questions = manifest[exercise]["questions"]
            (tmp / f"job{i}").mkdir(parents=True)
            notebook, problem = _prepare(path, exercise, tmp / f"job{i}")
            if problem:
                results[i] = {"questions": _zero(questions, problem), "error": "not a notebook"}
                continue
            for q in questions:
                calls = grading.calls_of(recordings[exercise][q])
                budget = question_timeout or (cell_timeout * 3 + limit * 2 * len(
                    {c["budget"] for _, c in calls}) + 60)
                runs.append((i, q, notebook, _cells_for(notebook, q), calls, budget))

        def run(job):
            i, q, notebook, cells, calls, budget = job
            return grading.run_question(notebook, cells, calls, tmp / f"job{i}" / q,
                                        cell_timeout, budget)

        with ThreadPoolExecutor(max(1, workers)) as pool:
            done = list(pool.map(run, runs))
        answers, problems, logs = {}, {}, {}
        for (i, q, *_), (a, log, problem) in zip(runs, done):
            answers.setdefault(i, {})[q] = a
            logs.setdefault(i, {})[q] = log
            if problem:
                problems.setdefault(i, {})[q] = problem
        # Step 3, trusted: the tests again, on the recorded answers; nothing of the sandbox runs.
        for i, (student, exercise, path) in enumerate(jobs):
            if i not in results:
                info = manifest[exercise]["questions"]
                per = grading.replay(release_dir / "autograder" / f"{exercise}.zip",
                                     tmp / "replay" / str(i), recordings[exercise], answers[i],
                                     problems.get(i, {}), {q: v["points"] for q, v in info.items()})
                for q, r in per.items():
                    r["cells"] = [c for c in logs[i][q] if c["status"] != "ok"][:20]
                results[i] = {"questions": per}
                meta = _metadata_exercise(path)
                if meta and meta != exercise:
                    results[i]["warning"] = (f"the notebook's metadata names {meta}, its file "
                                             f"name {exercise}: graded as {exercise}")
            rows.append(_write_result(out, submissions, used, manifest, jobs[i], results[i],
                                      quiet, i, len(jobs)))
    finally:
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


def _write_result(out, submissions, used, manifest, job, result, quiet, i, n):
    student, exercise, path = job
    stem, k = exercise or "unknown", 1
    while (student, stem) in used:
        k += 1
        stem = f"{exercise or 'unknown'}-{k}"
    used.add((student, stem))
    result.update(student=student, exercise=exercise or "unknown",
                  file=str(path.relative_to(submissions)))
    maximum = manifest[exercise]["maximum"] if exercise else 0.0
    result["score"] = min(sum(q["score"] for q in result["questions"].values()), maximum)
    result["maximum"] = maximum
    (out / student).mkdir(parents=True, exist_ok=True)
    (out / student / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
    if not quiet:
        note = f"  ({result.get('error') or result.get('warning')})" if (
            result.get("error") or result.get("warning")) else ""
        print(f"[{i + 1}/{n}] {result['file']}: {result['score']:g}/{maximum:g}{note}",
              flush=True)
    return student, result["exercise"], result["score"], maximum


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
    g.add_argument("--question-timeout", default=None, type=float,
                   help="seconds for one question's sandboxed run (default from the limits)")
    args = p.parse_args(argv)
    if args.command == "release":
        release(args.out, args.pages)
    else:
        grade(args.submissions, args.out, args.release, args.workers, args.cell_timeout,
              question_timeout=args.question_timeout)


if __name__ == "__main__":
    main()
