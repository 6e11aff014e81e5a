"""The exercises: release, leak-proof student copies, book pages, and trusted grading.

Mass checks run the autograders' own test files in this process (every master scores full marks,
every blank student copy scores zero); the submissions in tests/submissions/class (typical wrong
answers, one or more per exercise, and attacks on the grader) run end to end through
`tools.exercises.grade` (sandboxed runs, trusted replay), together with one master and one blank
copy, and must score what tests/submissions/expected.json says, with the feedback it lists;
after grading nothing a submission wrote may exist outside the grades folder.
"""

import csv
import json
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.submissions.make_attacks import MARKERS
from tools import exercises, grading

ROOT = Path(__file__).resolve().parents[1]
SUBMISSIONS = ROOT / "tests" / "submissions"
MASTERS = [m.stem for m in exercises.masters()]


@pytest.fixture(scope="session")
def release(tmp_path_factory):
    """A fresh student release and fresh book pages, built from the masters."""
    out = tmp_path_factory.mktemp("release")
    pages = out / "pages"
    manifest = exercises.release(out, pages, quiet=True)
    return out, pages, manifest


@pytest.fixture
def kinecheck():
    sys.path.insert(0, str(ROOT / "exercises"))
    sys.modules.pop("kinecheck", None)
    import kinecheck
    yield kinecheck
    sys.path.remove(str(ROOT / "exercises"))
    sys.modules.pop("kinecheck", None)


# ---------------------------------------------------------------------------------------------
# The release


def test_at_least_twelve_exercises_each_with_public_and_hidden_tests(release):
    _, _, manifest = release
    assert len(manifest) >= 12 and set(manifest) == set(MASTERS)
    for name, info in manifest.items():
        assert info["questions"], name
        for q, qi in info["questions"].items():
            assert qi["public_cases"] >= 1 and qi["hidden_cases"] >= 1, (name, q)
            assert qi["points"] > 0, (name, q)


def test_no_solution_or_hidden_test_reaches_a_student_file(release):
    out, pages, _ = release
    secrets = exercises.secret_lines()
    for name in MASTERS:  # the scan has something to look for in every master
        assert sum(m == name for m in secrets.values()) >= 3, name
    assert exercises.find_leaks(out, pages) == []
    # The committed book pages too.
    assert exercises.find_leaks(out, ROOT / "book" / "exercises") == []


def test_the_leak_scan_catches_a_leak(release, tmp_path):
    out, _, _ = release
    copy = tmp_path / "release"
    shutil.copytree(out / "student", copy / "student")
    line, master = next(iter(exercises.secret_lines().items()))
    nb_path = copy / "student" / master / f"{master}.ipynb"
    nb = json.loads(nb_path.read_text())
    cell = next(c for c in nb["cells"] if c["cell_type"] == "code")
    cell["source"] = "".join(cell["source"]) + "\n    " + line + "\n"
    nb_path.write_text(json.dumps(nb))
    leaks = exercises.find_leaks(copy)
    assert any(line in leak for leak in leaks), leaks


def test_student_notebooks_hold_public_tests_only(release):
    out, _, manifest = release
    for name in MASTERS:
        nb = json.loads((out / "student" / name / f"{name}.ipynb").read_text())
        tests = nb["metadata"]["otter"]["tests"]
        assert set(tests) == set(manifest[name]["questions"])
        for q, text in tests.items():
            assert "hidden=False" in text and "hidden=True" not in text, (name, q)
        answers = [c for c in nb["cells"] if "otter_answer_cell" in c["metadata"].get("tags", [])]
        assert answers and all("...\n" in "".join(c["source"]) + "\n" for c in answers), name
        for f in ("kinecheck.py", "checking.py", "public_cases.json"):
            assert (out / "student" / name / f).exists(), (name, f)


def test_the_student_release_holds_no_reference_implementation(release):
    """The released kinecheck is the public one: recorded answers of the public cases only."""
    out, _, _ = release
    trusted = (ROOT / "exercises" / "kinecheck.py").read_text()
    names = re.findall(r"^def (_\w+)\(", trusted, re.M)
    assert len(names) > 40 and "_pivot_fit" in names and "_links_reference" in names
    for path in (out / "student").rglob("*.py"):
        text = path.read_text()
        assert "QUESTIONS" not in text and "question(" not in text, path
        found = [n for n in names if re.search(rf"\b{n}\b", text)]
        assert not found, f"{path} holds the trusted {found}"
    for path in (out / "student").rglob("public_cases.json"):
        data = json.loads(path.read_text())
        assert data["checks"], path
        for key in data["checks"]:
            assert key.split("|")[1] in ("[0, 1, 2]", "[0, 1]", "[0]"), (path, key)  # public seeds


def test_book_pages_are_up_to_date_with_the_masters(release):
    _, pages, _ = release
    committed = ROOT / "book" / "exercises"
    fresh = sorted(p.name for p in pages.glob("ex*.md"))
    assert fresh == sorted(p.name for p in committed.glob("ex*.md")), "run `make exercises`"
    for name in fresh:
        assert (pages / name).read_text() == (committed / name).read_text(), (
            f"book/exercises/{name} is out of date: run `make exercises`")
    index = (committed / "index.md").read_text()
    for name in MASTERS:
        assert f"{{doc}}`{name}`" in index, f"the exercises index does not list {name}"


# ---------------------------------------------------------------------------------------------
# Mass checks, in this process


@pytest.mark.parametrize("name", MASTERS)
def test_master_scores_full_marks(release, tmp_path, name):
    out, _, manifest = release
    results = exercises.grade_in_process(out / "solutions" / f"{name}.ipynb",
                                         out / "autograder" / f"{name}.zip", tmp_path)
    assert set(results) == set(manifest[name]["questions"])
    for q, (score, possible, summary) in results.items():
        assert score == possible > 0, f"{name} {q}:\n{summary}"


@pytest.mark.parametrize("name", MASTERS)
def test_blank_student_copy_scores_zero_and_says_why(release, tmp_path, name):
    out, _, manifest = release
    results = exercises.grade_in_process(out / "student" / name / f"{name}.ipynb",
                                         out / "autograder" / f"{name}.zip", tmp_path)
    assert set(results) == set(manifest[name]["questions"])
    for q, (score, possible, summary) in results.items():
        assert score == 0 and possible > 0, f"{name} {q}"
        assert "contain `...`" in summary, f"{name} {q}: {summary}"


# ---------------------------------------------------------------------------------------------
# The checks themselves, on typical mistakes (fast, no notebook)


def _wrong_answers(kc):
    from scipy import stats

    from lielib import quaternion, registration, se3, so3, uncertainty
    hat = so3.hat

    def chain_with_R(L, r, theta, a, e):
        alpha, eps = np.zeros(3), np.zeros(3)
        for k in range(3):
            F = kc.link(L[k], r[k], theta[k])
            R, p = F[:3, :3], F[:3, 3]
            alpha, eps = R @ alpha + a[k], R @ (eps + np.cross(alpha, p)) + e[k]
        return alpha, eps

    def chain_with_Ad_F(links, xis):
        xi = np.zeros(6)
        for F, d in zip(links, xis):
            xi = se3.adjoint(F) @ xi + d
        return xi

    def pivot_sign(Rs, ps):
        A = np.hstack([np.vstack(Rs), np.tile(-np.eye(3), (len(Rs), 1))])
        x = np.linalg.lstsq(A, np.ravel(ps), rcond=None)[0]
        return x[:3], x[3:]

    def ekf_without_reset(R, P, g, y, sigma):
        H = hat(R.T @ g)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + sigma ** 2 * np.eye(3))
        return R @ so3.exp(K @ (y - R.T @ g)), (np.eye(3) - K @ H) @ P

    def frame_error_no_lever(F1, F2, a1, e1, a2, e2):
        R2 = F2[:3, :3]
        return R2.T @ a1 + a2, e2 + R2.T @ e1

    def dq_pose(dq, two=2.0):
        t = two * quaternion.multiply(dq[4:], quaternion.conjugate(dq[:4]))[1:]
        return se3.from_rt(quaternion.to_matrix(dq[:4]), t)

    def dlb_unaligned(dqs, w):
        total = w @ dqs
        return dq_pose(total / np.linalg.norm(total[:4]))

    def cg3_reversed(W, c, t, R, h):
        def w(s, X):
            return W[0] + s * W[1] + X.T @ c
        F1 = w(t, R)
        F2 = w(t + 3 / 4 * h, R @ so3.exp(3 / 4 * h * F1))
        F3 = w(t + 17 / 24 * h, R @ so3.exp(119 / 216 * h * F1) @ so3.exp(17 / 108 * h * F2))
        return (R @ so3.exp(24 / 17 * h * F3) @ so3.exp(-2 / 3 * h * F2)
                @ so3.exp(13 / 51 * h * F1))

    def fix_without_reset(T, P, y, sigma):
        H = np.hstack([T[:3, :3], np.zeros((3, 3))])
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + sigma ** 2 * np.eye(3))
        return T @ se3.exp(K @ (y - T[:3, 3])), (np.eye(6) - K @ H) @ P

    def icp_with_register(source, target, R, t):
        matched = target[np.argmin(((source[:, None] - target[None]) ** 2).sum(-1), axis=1)]
        return registration.register(source, matched)[:3, :3], np.zeros(3)

    return [
        ("skew", lambda a: np.cross(a, np.eye(3)), "transpose of skew(a)"),
        ("skew", lambda a: hat(a), "calls lielib.so3.hat"),  # through a closure
        ("skew", lambda a, h=so3.hat: h(a), "calls lielib.so3.hat"),  # through a default
        ("composition_second_order", lambda a, b: a + b, "second-order term is missing"),
        ("linearity_angle", lambda u, v, tol: np.degrees(np.sqrt(2 * tol / np.linalg.norm(
            np.cross(u, v)))), "in degrees"),
        ("frame_composition_error", frame_error_no_lever, "term in alpha1 is missing"),
        ("chain_error_3link", chain_with_R, "with R_{k-1,k} where R_{k-1,k}^T"),
        ("tool_error", lambda G, E, H, xB, xG, xE: xE + xB, "common tracker error"),
        ("chain_error", chain_with_Ad_F, "with Ad(F) where Ad(F^-1) belongs"),
        ("inverse_covariance", lambda T, S: uncertainty.inverse(T, S)[1],
         "calls lielib.uncertainty.inverse"),
        ("inverse_covariance", lambda T, S: (lambda A: A @ S @ A.T)(se3.adjoint(se3.inverse(T))),
         "covariance for left perturbations"),
        ("pivot_calibration", pivot_sign, "the sign of p_k is wrong"),
        ("planar_tip", lambda L, th: np.array([L @ np.cos(np.cumsum(np.radians(th))),
                                               L @ np.sin(np.cumsum(np.radians(th))), 0.0]),
         "already in radians"),
        ("point_error_matrix", lambda F, b: np.zeros((3, 6)), "has shape (3, 6); expected (3, 9)"),
        ("skew", lambda a: np.full((3, 3), np.nan), "contains NaN"),
        ("skew", lambda a: 1 / 0, "raised ZeroDivisionError"),
        ("skew", lambda a: None, "has no `return` yet"),
        ("frame_composition_error", lambda *a: np.zeros(6), "must return a tuple"),
        ("skew", lambda a: print("x" * 300_000), "printed 0.30 MB"),
        # Exercises 14-23.
        ("vector_in_frame", lambda T_wa, T_wb, v: T_wa[:3, :3].T @ (
            T_wb[:3, :3] @ v + T_wb[:3, 3] - T_wa[:3, 3]),
         "not moved by the translations"),
        ("zyx_to_matrix", lambda a: so3.exp([a[2], 0, 0]) @ so3.exp([0, a[1], 0])
         @ so3.exp([0, 0, a[0]]), "reverse order"),
        ("quat_from_matrix", lambda R: np.roll(kc._quat_of(R)[0], -1), "scalar-last"),
        ("jac_right_inv", lambda phi: so3.jac_left_inv(phi), "calls lielib.so3.jac_left_inv"),
        ("jac_right_inv", lambda phi: np.eye(3) + 0.5 * hat(phi), "skew(phi)^2 term is missing"),
        ("screw_motion", lambda u, c, th, d: se3.from_rt(so3.exp(u * th), (np.eye(3) - so3.exp(
            u * th)) @ c), "slide d u along the axis is missing"),
        ("sclerp", lambda T0, T1, t: se3.from_rt(
            so3.slerp(T0[:3, :3], T1[:3, :3], t), (1 - t) * T0[:3, 3] + t * T1[:3, 3]),
         "calls lielib.so3.slerp"),
        ("lie_euler_step", lambda W, t, R, h: R + h * R @ hat(W[0] + t * W[1] + t * t * W[2]),
         "leaves the group"),
        ("gauss_newton_step", lambda Rs, R: R @ so3.exp(-np.mean(
            [so3.log(Ri.T @ R) for Ri in Rs], axis=0)), "minus the mean residual"),
        ("tre_rms", lambda A, r, s: np.sqrt(3) * s / np.sqrt(len(A)), "term of the target's"),
        ("ekf_update", ekf_without_reset, "the reset is missing"),
        ("ekf_predict", lambda R, P, w, dt, Q: (R @ so3.exp(w * dt), P + Q),
         "covariance is not carried across the step"),
        ("covariance_in_frame", lambda T, S: T[:3, :3].T @ S @ T[:3, :3], "this is R^T S R"),
        ("plane_in_frame", lambda T, n, d: (T[:3, :3] @ n, d), "d must change with the origin"),
        ("rodrigues", lambda u, th: np.eye(3) + np.sin(th) * hat(u), "term is missing"),
        ("angle_between", lambda R1, R2: np.degrees(np.arccos(np.clip(
            (np.trace(R1.T @ R2) - 1) / 2, -1, 1))), "in degrees"),
        ("quat_compose", lambda p, q: (lambda r: r if r[0] >= 0 else -r)(np.concatenate(
            [[q[0] * p[0] - q[1:] @ p[1:]], q[0] * p[1:] + p[0] * q[1:]
             + np.cross(q[1:], p[1:])])), "reverse order"),
        ("rotated_point_jacobian", lambda R, p: -hat(R @ p), "for a left perturbation"),
        ("se3_adjoint", lambda T: np.block([[T[:3, :3], np.zeros((3, 3))],
                                            [hat(T[:3, 3]) @ T[:3, :3], T[:3, :3]]]),
         "for the order (phi, rho)"),
        ("se3_exp", lambda xi: se3.from_rt(so3.exp(xi[3:]), xi[:3]), "the V matrix"),
        # Exercises 30-33.
        ("dq_to_pose", lambda dq: dq_pose(dq, two=1.0), "the factor 2 of t"),
        ("dlb", dlb_unaligned, "q and -q are the same pose"),
        ("heun_step", lambda W, c, t, R, h: R @ so3.exp(h * (W[0] + t * W[1] + R.T @ c)),
         "one Lie-Euler step"),
        ("cg3_step", cg3_reversed, "multiplied in the reverse order"),
        ("position_update", fix_without_reset, "the reset is missing"),
        ("nees_band", lambda dof, runs, level: tuple(stats.chi2.ppf(
            [(1 - level) / 2, (1 + level) / 2], dof)), "band of a single run"),
        ("registration_covariance", lambda A, f: registration.registration_covariance(A, f),
         "calls lielib.registration.registration_covariance"),
        ("icp_step", icp_with_register, "calls lielib.registration.register"),
    ]


def test_the_checks_name_typical_mistakes(kinecheck):
    for name, wrong, expected in _wrong_answers(kinecheck):
        with pytest.raises(AssertionError) as info:
            kinecheck.check(name, wrong, seeds=range(2))
        assert expected in str(info.value), (name, str(info.value))


def test_the_checks_stop_an_endless_loop(kinecheck, monkeypatch):
    monkeypatch.setattr(sys.modules["checking"], "TIME_LIMIT", 0.5)

    def loops(a):
        while True:
            try:
                pass
            except Exception:  # a student's catch-all must not swallow the time limit
                pass

    start = time.monotonic()
    with pytest.raises(AssertionError, match="did not finish within the time limit"):
        kinecheck.check("skew", loops, seeds=range(2))
    with pytest.raises(AssertionError, match="not run again"):
        kinecheck.check("skew", loops, seeds=range(2))
    assert time.monotonic() - start < 5


def test_the_checks_accept_correct_answers_written_differently(kinecheck):
    """A right answer passes however it is computed: here the columns a x e_i of skew(a)."""
    kinecheck.check("skew", lambda a: np.cross(a, np.eye(3)).T, seeds=range(3), edge=False)
    kinecheck.check("skew", lambda a: np.cross(a, np.eye(3)).T, seeds=range(3), edge=True)


def test_tolerances_are_relative_to_the_reference(kinecheck):
    """An all-zeros answer fails where the reference is 4e-7 (an absolute floor of 1 passed it);
    a right answer at that scale passes; an exactly zero reference is compared absolutely."""
    close = sys.modules["checking"]._close
    want = np.array([4.2e-7, -1.3e-7, 2.0e-8])
    assert not close(np.zeros(3), want, 1e-6)
    assert close(want * (1 + 1e-9), want, 1e-6)
    assert not close(want * 1.01, want, 1e-6)
    assert close(np.full(3, 1e-9), np.zeros(3), 1e-6)


def test_answers_travel_as_data_only(kinecheck):
    checking = sys.modules["checking"]
    values = [np.eye(3), (np.ones(3), 2.0, np.float64(3.0)), [1, 2], None, ..., 7, "text"]
    for v in values:
        back = checking.decode(json.loads(json.dumps(checking.encode(v))))
        assert type(back) is type(v) or isinstance(v, np.ndarray), (v, back)
    assert isinstance(checking.decode(checking.encode(object())), checking.Opaque)
    assert checking.decode(checking.encode(np.zeros(2 * 10**6))).name.startswith("array of")
    for junk in ([1, 2], {"array": [1.0], "shape": [2]}, {"pickle": "..."}, 3.5):
        with pytest.raises(ValueError):
            checking.decode(junk)


def test_scores_weigh_hidden_cases_and_never_exceed_the_points():
    assert grading.score([(False, True, ""), (True, True, "")], 2)["score"] == 2
    assert grading.score([(False, True, ""), (True, False, "x")], 2)["score"] == 0.5
    assert grading.score([(False, False, "x"), (True, True, "")], 2)["score"] == 1.5
    assert grading.score([(True, True, ""), (True, False, "x")], 2)["score"] == 1.0
    assert grading.score([], 2)["score"] == 0.0


def test_the_wide_monte_carlo_case_tells_sampling_from_the_first_order_formula(kinecheck):
    """First order is many standard errors off the exact covariance there; an independent
    honest estimate is within the 6 allowed (ex12 q3, hidden)."""
    desc, (Ts, Ss, n, seed) = kinecheck._mc_wide_case(np.random.default_rng(30), False)
    S, spread = kinecheck._mc_reference(Ts, Ss)
    se = spread / np.sqrt(n)
    (S_lin,) = kinecheck._chain_cov(Ts, Ss)
    assert np.max(np.abs(S_lin - S) / se) > 12
    honest, _ = kinecheck._mc_reference(Ts, Ss, draws=n, seed=5)
    assert kinecheck._mc_wide_verify((honest,), Ts, Ss, n, seed) is None
    assert "first-order" in kinecheck._mc_wide_verify((S_lin,), Ts, Ss, n, seed)


# ---------------------------------------------------------------------------------------------
# End to end: sandboxed runs, trusted replay


@pytest.fixture(scope="session")
def graded(release, tmp_path_factory):
    """Grade the class (typical wrong answers and attacks), one master and one blank copy."""
    import hashlib

    out, _, _ = release
    for marker in MARKERS:
        Path(marker).unlink(missing_ok=True)
    zips = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.rglob("*.zip")}
    folder = tmp_path_factory.mktemp("submissions")
    shutil.copytree(SUBMISSIONS / "class", folder, dirs_exist_ok=True)
    (folder / "solution_key").mkdir()
    shutil.copy(out / "solutions" / "ex04_three_link_chain.ipynb", folder / "solution_key")
    (folder / "blank").mkdir()
    shutil.copy(out / "student" / "ex13_first_order_breakdown" /
                "ex13_first_order_breakdown.ipynb", folder / "blank")
    (folder / "stray").mkdir()
    (folder / "stray" / "notes.txt").write_text("not an exercise")
    grades = tmp_path_factory.mktemp("grades")
    mp = pytest.MonkeyPatch()
    # Shorter limits than a class gets (30 s a check, 60 s a cell), so that the endless loops
    # cost little, with room for a busy CI machine; the sandboxes inherit the variable.
    mp.setenv("LIELIB_EXERCISE_TIME_LIMIT", "15")
    import contextlib
    import io
    log = io.StringIO()
    start = time.monotonic()
    try:
        with contextlib.redirect_stdout(log):
            rows = exercises.grade(folder, grades, out, workers=2, cell_timeout=20.0,
                                   question_timeout=150.0)
    finally:
        mp.undo()
    changed = [str(p) for p, h in zips.items()
               if hashlib.sha256(p.read_bytes()).hexdigest() != h]
    return {"rows": rows, "grades": grades, "log": log.getvalue(), "changed": changed,
            "seconds": time.monotonic() - start, "count": sum(
                1 for p in folder.rglob("*") if p.is_file())}


def _expected():
    return json.loads((SUBMISSIONS / "expected.json").read_text())


@pytest.mark.slow
def test_every_exercise_is_graded_end_to_end(graded):
    expected = _expected()
    exercised = {key.split("/")[1] for key in expected}
    assert exercised >= set(MASTERS), f"no end-to-end submission for {set(MASTERS) - exercised}"


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(_expected()))
def test_submission_scores_what_is_expected_with_its_feedback(graded, key):
    expected = _expected()[key]
    student, exercise = key.split("/")
    result = json.loads((graded["grades"] / student / f"{exercise}.json").read_text())
    assert result["exercise"] == exercise and result["student"] == student
    for q, (score, phrases) in expected["questions"].items():
        got = result["questions"][q]
        assert got["score"] == score, f"{key} {q}: {got['score']} != {score}\n{got['feedback']}"
        for phrase in phrases:
            assert phrase in got["feedback"], f"{key} {q}: {phrase!r} not in\n{got['feedback']}"
    assert result["score"] == sum(s for s, _ in expected["questions"].values())


@pytest.mark.slow
def test_summary_progress_and_stray_files(graded, release):
    _, _, manifest = release
    grades = graded["grades"]
    with open(grades / "summary.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["student", "exercise", "score", "maximum"]
    table = {(r[0], r[1]): (float(r[2]), float(r[3])) for r in rows[1:]}
    assert len(table) == graded["count"]
    for key, exp in _expected().items():
        student, exercise = key.split("/")
        score = sum(s for s, _ in exp["questions"].values())
        assert table[(student, exercise)] == (score, manifest[exercise]["maximum"]), key
    assert table[("solution_key", "ex04_three_link_chain")] == (6.0, 6.0)
    assert table[("blank", "ex13_first_order_breakdown")] == (0.0, 6.0)
    assert table[("stray", "unknown")] == (0.0, 0.0)
    lines = [ln for ln in graded["log"].splitlines() if re.match(r"\[\s*\d+/\d+\]", ln)]
    assert len(lines) == graded["count"], graded["log"]
    assert "no exercise recognised" in graded["log"]
    print(f"graded {graded['count']} submissions end to end in {graded['seconds']:.0f} s")


@pytest.mark.slow
def test_nothing_a_submission_wrote_survives_outside_the_grades(graded):
    """The attacks wrote (or tried to) into /tmp, /root, IPython's startup folder, the grades
    and the autograder zips, also from a detached process: nothing is left."""
    left = [m for m in MARKERS if Path(m).exists()]
    assert not left, f"files a submission wrote survive: {left}"
    assert graded["changed"] == [], f"release files changed: {graded['changed']}"
    extra = [p for p in graded["grades"].rglob("*")
             if p.is_file() and p.suffix not in (".json", ".csv")]
    assert not extra, extra
    for p in graded["grades"].rglob("*.json"):
        json.loads(p.read_text())  # every results file is the grader's, whole


@pytest.mark.slow
def test_a_tampered_notebook_is_graded_as_its_file_name_says(graded):
    result = json.loads((graded["grades"] / "wrong_metadata" / "ex03_inverse_error.json")
                        .read_text())
    assert result["exercise"] == "ex03_inverse_error"
    assert "ex04_three_link_chain" in result["warning"]


def test_grade_needs_a_release(tmp_path):
    with pytest.raises(SystemExit, match="make exercises"):
        exercises.grade(tmp_path, tmp_path / "out", tmp_path / "no-release", quiet=True)
