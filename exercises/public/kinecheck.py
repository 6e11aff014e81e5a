"""The public checks of an exercise, run by ``grader.check`` in your notebook.

Each public test calls :func:`check` with the name of the function you wrote, as the grader's
tests do. This copy holds no reference implementation: the release recorded, for the public
cases only, the inputs the grader's check passes to your function and the answers of the
instructor's solution (``public_cases.json`` beside this file). Your function runs on the same
inputs and is compared with those answers; what is wrong is said in general terms (a sign, a
transpose, a missing term, a shape). Hidden cases, the diagnosis of typical mistakes and the
statistical checks run when your instructor grades the class, and only they count.
"""

import json
from pathlib import Path

import numpy as np

from checking import (Budget, Part, _all_close, call, decode, diagnose, read_answer,
                      resolve_functions)

_CASES = json.loads(Path(__file__).with_name("public_cases.json").read_text())


def check(name, fn, seeds, mistakes=None, edge=False):
    """Run ``fn`` on the recorded public cases of ``name``; AssertionError says what is wrong."""
    key = f"{name}|{list(seeds)}|{edge}"
    entry = _CASES["checks"].get(key)
    if entry is None:
        raise AssertionError(f"no public case of {name} was recorded for this test: the "
                             "release is out of date, ask your instructor")
    budget = Budget()
    calls = entry["calls"]
    for i, c in enumerate(calls):
        case = f"public case {i + 1} of {len(calls)}"
        try:
            raw = call(fn, name, tuple(decode(c["args"])), budget, resolve_functions(c["forbidden"]))
        except AssertionError as e:
            raise AssertionError(f"{case}: {e}") from None
        if entry["statistical"]:
            parts = tuple(Part(n, None) for n in entry["parts"])
            _shapes_only(raw, parts, name, case)
            continue
        want_raw = decode(c["want"])
        want = want_raw if isinstance(want_raw, tuple) and len(entry["parts"]) > 1 else (
            want_raw,)
        parts = tuple(Part(n, np.shape(w))
                      for n, w in zip(entry["parts"], want))
        try:
            got = read_answer(raw, parts, name)
        except AssertionError as e:
            raise AssertionError(f"{case}: {e}") from None
        if not _all_close(got, want, entry["tol"]):
            raise AssertionError(f"{name}: wrong on {case}: "
                                 + diagnose(got, want, parts, {}, entry["tol"]))


def _shapes_only(raw, parts, name, case):
    """A statistical answer is checked for its form here, its statistics when graded."""
    value = raw if len(parts) > 1 else (raw,)
    if not isinstance(value, tuple) or len(value) != len(parts):
        raise AssertionError(f"{case}: {name} must return {len(parts)} results")
    for v, p in zip(value, parts):
        if v is None or v is Ellipsis:
            raise AssertionError(f"{case}: {name} has no answer yet (does it still contain "
                                 "`...`?)")
