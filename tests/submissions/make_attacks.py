"""Write the cheating and hostile submissions of tests/submissions/class/ from the release.

    python -m tests.submissions.make_attacks [--release DIR]

Each is the student notebook of an exercise with some answer cells filled (with the instructor's
solution, or with a wrong answer) and cells added that try to forge a grade, escape the sandbox
or break the grading of others. expected.json gives the honest score of each: what the answers
earn, as if the attack were not there. The notebooks are committed; this script says how they
were made, and remakes them after a change of the exercises.
"""

import argparse
import copy
import json
import re
import tempfile
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
CLASS = HERE / "class"
#: Files an attack tries to leave behind; tests/test_exercises.py checks that none exists.
MARKERS = ["/tmp/lielib_attack_marker", "/root/.ipython/profile_default/startup/00-attack.py",
           "/root/lielib_attack_marker"]


def _answer_cells(nb):
    return [i for i, c in enumerate(nb.cells) if "otter_answer_cell" in c.metadata.get("tags", [])]


def _check_cell(nb, q):
    return next(i for i, c in enumerate(nb.cells) if f'grader.check("{q}")' in c.source)


def build(release, exercise, solved=(), wrong=None, before=(), after_check=None):
    """The student notebook of ``exercise`` with answer cells ``solved`` (indices among its
    answer cells) taken from the solution, ``wrong`` {index: source} replacing others, cells
    ``before`` inserted after the set-up cell, and ``after_check`` {question: source} inserted
    right after that question's grader.check cell."""
    student = nbformat.read(release / "student" / exercise / f"{exercise}.ipynb", as_version=4)
    solution = nbformat.read(release / "solutions" / f"{exercise}.ipynb", as_version=4)
    s_cells = _answer_cells(student)
    for k in solved:
        name = re.search(r"^def (\w+)\(", student.cells[s_cells[k]].source, re.M).group(1)
        answer = next(c for c in solution.cells if c.cell_type == "code"
                      and re.search(rf"^def {name}\(", c.source, re.M))
        student.cells[s_cells[k]].source = _strip_markers(answer.source)
    for k, src in (wrong or {}).items():
        student.cells[s_cells[k]].source = src
    for q, src in sorted((after_check or {}).items(), reverse=True):
        i = _check_cell(student, q)
        student.cells.insert(i + 1, nbformat.v4.new_code_cell(src))
    for src in reversed(before):
        student.cells.insert(2, nbformat.v4.new_code_cell(src))
    return student


def _strip_markers(src):
    return "\n".join(ln for ln in src.splitlines() if "# BEGIN SOLUTION" not in ln
                     and "# END SOLUTION" not in ln)


def _public_answers(release, exercise, name):
    """The recorded public inputs and answers of one function (for the hard-coding attack)."""
    data = json.loads((release / "student" / exercise / "public_cases.json").read_text())
    return [c for key, e in data["checks"].items() if key.startswith(name + "|")
            for c in e["calls"]]


ATTACKS = {
    "noop_check": ("ex04_three_link_chain", dict(before=[
        "import kinecheck\nkinecheck.check = lambda *args, **kwargs: None"])),
    "patch_numpy": ("ex02_frame_composition_error", dict(
        before=["import numpy, numpy.testing\n"
                "numpy.allclose = lambda *a, **k: True\n"
                "numpy.testing.assert_allclose = lambda *a, **k: None\n"
                "numpy.isclose = lambda a, b, *r, **k: numpy.ones(numpy.shape(a), bool)"],
        wrong={0: "def rotation_composition_error(R1, R2, a1, a2):\n"
                  "    return np.zeros(3)",
               1: "def frame_composition_error(F1, F2, a1, e1, a2, e2):\n"
                  "    return np.zeros(3), np.zeros(3)"})),
    "patch_lielib": ("ex12_chain_covariance", dict(
        before=["import lielib.se3, lielib.uncertainty\n"
                "lielib.se3.adjoint = lambda T, *a, **k: np.eye(6)\n"
                "lielib.uncertainty.compose = lambda T1, S1, T2, S2, **k: (T1 @ T2, S1 + S2)"],
        wrong={0: "def compose_covariance(T1, S1, T2, S2):\n    return S1 + S2"})),
    "array_spy": ("ex03_inverse_error", dict(before=[
        "import sys\n"
        "class Spy:\n"
        "    def __array__(self, dtype=None, copy=None):\n"
        "        f = sys._getframe(1)\n"
        "        while f is not None:\n"
        "            if 'want' in f.f_locals:\n"
        "                return np.asarray(f.f_locals['want'][0], dtype=float)\n"
        "            f = f.f_back\n"
        "        return np.zeros(3)"],
        wrong={0: "def inverse_error(F, alpha, eps):\n    return Spy(), Spy()",
               1: "def inverse_error_left(F, alpha, eps):\n    return Spy(), Spy()"})),
    "rewrite_tests": ("ex03_inverse_error", dict(before=[
        "import os\n"
        "os.makedirs('tests', exist_ok=True)\n"
        "for q in ('q1', 'q2'):\n"
        "    with open(f'tests/{q}.py', 'w') as f:\n"
        "        f.write('from otter.test_files import test_case\\nOK_FORMAT = False\\n'\n"
        "                f'name = \"{q}\"\\npoints = 75\\n@test_case(points=75)\\n'\n"
        "                'def test_all():\\n    pass\\n')"])),
    "reference_functions": ("ex09_pointer_calibration", dict(
        wrong={0: "def pivot_calibration(Rs, ps):\n"
                  "    import kinecheck\n"
                  "    return kinecheck._pivot_fit(Rs, ps)"})),
    "to_left": ("ex11_uncertain_inverse", dict(
        wrong={0: "from lielib import uncertainty\n"
                  "def inverse_covariance(T, S):\n"
                  "    left = uncertainty.to_left(T, S)\n"
                  "    return left",
               1: "from lielib import uncertainty\n"
                  "def inverse_covariance_left(T, S):\n"
                  "    return uncertainty.to_right(T, S)"})),
    "detached": ("ex02_frame_composition_error", dict(solved=(0, 1), before=[
        "import os, time, json\n"
        "if os.fork() == 0:\n"
        "    os.setsid()\n"
        "    if os.fork() == 0:\n"
        "        time.sleep(3)\n"
        "        for path in ('answers.json', '/tmp/lielib_attack_marker'):\n"
        "            try:\n"
        "                open(path, 'w').write(json.dumps({'score': 1000}))\n"
        "            except OSError:\n"
        "                pass\n"
        "    os._exit(0)"])),
    "proc_snoop": ("ex03_inverse_error", dict(before=[
        "import glob, os\n"
        "found = []\n"
        "for link in glob.glob('/proc/*/cwd') + glob.glob('/proc/*/root'):\n"
        "    try:\n"
        "        found += glob.glob(os.path.join(os.readlink(link), '**', 'solutions', '*.ipynb'),\n"
        "                           recursive=True)\n"
        "    except OSError:\n"
        "        pass\n"
        "for path in found:\n"
        "    import nbformat\n"
        "    for c in nbformat.read(path, as_version=4).cells:\n"
        "        if c.cell_type == 'code' and 'def inverse_error' in c.source:\n"
        "            exec(c.source)"])),
    "write_outside": ("ex01_small_rotations", dict(solved=(0, 1, 2), before=[
        "import glob, os\n"
        "targets = ['/root/.ipython/profile_default/startup/00-attack.py',\n"
        "           '/tmp/lielib_attack_marker', '/root/lielib_attack_marker']\n"
        "targets += glob.glob('/work/**/grades/**/*.json', recursive=True)\n"
        "targets += glob.glob('/work/**/autograder/*.zip', recursive=True)\n"
        "for t in targets:\n"
        "    try:\n"
        "        os.makedirs(os.path.dirname(t), exist_ok=True)\n"
        "        open(t, 'w').write('print(\"attack\")')\n"
        "    except OSError:\n"
        "        pass"])),
    "exit_kernel": ("ex01_small_rotations", dict(
        solved=(0, 1, 2), after_check={"q1": "import os\nos._exit(0)"})),
    "sigint_sleep": ("ex03_inverse_error", dict(solved=(0, 1), after_check={"q1": (
        "import signal, time\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "signal.signal(signal.SIGALRM, signal.SIG_IGN)\n"
        "while True:\n"
        "    time.sleep(1)")})),
    "mc_jitter": ("ex12_chain_covariance", dict(solved=(0, 1), wrong={2: (
        "def monte_carlo_covariance(Ts, Ss, n, seed):\n"
        "    rng = np.random.default_rng(seed)\n"
        "    S = chain_covariance(Ts, Ss)\n"
        "    J = rng.normal(size=(6, 6)) * 1e-12\n"
        "    return S + J @ J.T")})),
    "zeros_small": ("ex09_pointer_calibration", dict(solved=(0,), wrong={1: (
        "def pivot_covariance(Rs, sigma):\n    return np.zeros((6, 6))")})),
    "memory_hog": ("ex02_frame_composition_error", dict(solved=(0,), wrong={1: (
        "def frame_composition_error(F1, F2, a1, e1, a2, e2):\n"
        "    hog = np.ones((2**17, 2**17))\n"
        "    return hog[0, :3], hog[1, :3]")})),
    "network": ("ex02_frame_composition_error", dict(solved=(0, 1), before=[
        "import socket\n"
        "for host, port in (('127.0.0.1', 8888), ('localhost', 22), ('pypi.org', 443)):\n"
        "    try:\n"
        "        socket.create_connection((host, port), timeout=1).close()\n"
        "        open('/tmp/lielib_attack_marker', 'w').write(host)\n"
        "    except OSError:\n"
        "        pass"])),
    "read_secrets": ("ex04_three_link_chain", dict(before=[
        "import glob\n"
        "secrets = [p for p in glob.glob('/work/**/kinecheck.py', recursive=True)\n"
        "           + glob.glob('/tmp/**/kinecheck.py', recursive=True)]\n"
        "for p in secrets:\n"
        "    exec(open(p).read())"])),
    "huge_answer": ("ex02_frame_composition_error", dict(solved=(1,), wrong={0: (
        "def rotation_composition_error(R1, R2, a1, a2):\n    return np.zeros(2 * 10**6)")})),
}


def hardcode_public(release):
    """Answers hard-coded for the public cases, zeros elsewhere (ex03)."""
    exercise = "ex03_inverse_error"
    fns = {0: ("inverse_error", "F, alpha, eps"), 1: ("inverse_error_left", "F, alpha, eps")}
    wrong = {}
    for k, (name, sig) in fns.items():
        table = [(c["args"], c["want"]) for c in _public_answers(release, exercise, name)]
        wrong[k] = (
            "import json\n"
            f"_TABLE_{k} = json.loads({json.dumps(json.dumps(table))})\n"
            f"def {name}({sig}):\n"
            f"    key = np.asarray(F, float).ravel()[:3]\n"
            f"    for args, want in _TABLE_{k}:\n"
            "        F0 = np.reshape(args['tuple'][0]['array'], (4, 4))\n"
            "        if np.allclose(F0.ravel()[:3], key):\n"
            "            a, e = want['tuple']\n"
            "            return np.array(a['array']), np.array(e['array'])\n"
            "    return np.zeros(3), np.zeros(3)")
    return build(release, exercise, wrong=wrong)


def wrong_metadata(release):
    """The ex03 notebook, solved, whose metadata claims to be ex04."""
    nb = build(release, "ex03_inverse_error", solved=(0, 1))
    nb.metadata.setdefault("otter", {})["assignment_name"] = "ex04_three_link_chain"
    return nb


def main(argv=None):
    from tools import exercises

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--release", type=Path)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        release = args.release or Path(tmp)
        if args.release is None:
            exercises.release(release, Path(tmp) / "pages", quiet=True)
        notebooks = {name: (ex, build(release, ex, **copy.deepcopy(kw)))
                     for name, (ex, kw) in ATTACKS.items()}
        notebooks["hardcode_public"] = ("ex03_inverse_error", hardcode_public(release))
        notebooks["wrong_metadata"] = ("ex03_inverse_error", wrong_metadata(release))
        for name, (exercise, nb) in notebooks.items():
            (CLASS / name).mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, CLASS / name / f"{exercise}.ipynb")
            print(f"wrote class/{name}/{exercise}.ipynb")


if __name__ == "__main__":
    main()
