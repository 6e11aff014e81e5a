"""Running a student's function safely, reading its answer, and saying what is wrong with it.

Shared by the public checks a student runs (``kinecheck.py`` of the release, which compares with
recorded answers for the public cases) and by the trusted grader (which keeps the references
and the typical mistakes, and never ships them). Nothing here knows an answer.

Environment variable ``LIELIB_EXERCISE_TIME_LIMIT``: seconds a student's functions may run in
one test case, all calls together (default 30).
"""

import contextlib
import copy
import io
import math
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np

TIME_LIMIT = float(os.environ.get("LIELIB_EXERCISE_TIME_LIMIT", "30"))
OUTPUT_LIMIT = 100_000  # characters a function may print in one test case


# ---------------------------------------------------------------------------------------------
# Running a student's function safely


class _OutOfTime(BaseException):
    """Raised inside a student's function when its time is up.

    A BaseException, so that ``except Exception`` in the student's code cannot swallow it."""


class RecordedFailure(Exception):
    """A failure of a student's function recorded where it ran (the grader's sandbox), replayed
    by the trusted grader: :func:`call` turns it into the same message."""


class _ForbiddenCall(BaseException):
    """Raised when a student's function calls the library function it is asked to write."""


class _Capped(io.TextIOBase):
    """A text stream that counts what is written and keeps only the beginning."""

    def __init__(self, limit):
        self.limit, self.size, self.head = limit, 0, []

    def writable(self):
        return True

    def write(self, s):
        if self.size < self.limit:
            self.head.append(s[: self.limit - self.size])
        self.size += len(s)
        return len(s)


@contextlib.contextmanager
def _time_limit(seconds):
    # SIGALRM only works in the main thread; elsewhere (never in a kernel or pytest) no limit.
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def alarm(signum, frame):
        raise _OutOfTime

    previous = signal.signal(signal.SIGALRM, alarm)
    # The timer repeats, so a bare `except:` in a loop cannot outlast it.
    signal.setitimer(signal.ITIMER_REAL, max(seconds, 1e-3), 0.2)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def _forbidding(fn, forbidden):
    """Replace each forbidden function, in its module and in ``fn``'s globals, by a trap."""
    patches = []

    def trap(f):
        def forbidden_call(*args, **kwargs):
            raise _ForbiddenCall(f"{f.__module__}.{f.__name__}")
        return forbidden_call

    traps = {id(f): trap(f) for f in forbidden}
    for f in forbidden:
        module = sys.modules[f.__module__]
        patches.append((module.__dict__, f.__name__, f))
    scope = getattr(fn, "__globals__", {})
    patches += [(scope, name, value) for name, value in list(scope.items())
                if callable(value) and id(value) in traps]
    # Aliases held by the function itself: closure cells and default arguments.
    cells = [c for c in (getattr(fn, "__closure__", None) or ())
             if _cell_value(c) is not None and id(_cell_value(c)) in traps]
    defaults = getattr(fn, "__defaults__", None)
    for where, name, value in patches:
        where[name] = traps[id(value)]
    originals = [c.cell_contents for c in cells]
    for c in cells:
        c.cell_contents = traps[id(c.cell_contents)]
    if defaults:
        fn.__defaults__ = tuple(traps.get(id(d), d) for d in defaults)
    try:
        yield
    finally:
        for where, name, value in reversed(patches):
            where[name] = value
        for c, value in zip(cells, originals):
            c.cell_contents = value
        if defaults:
            fn.__defaults__ = defaults


def _cell_value(cell):
    try:
        return cell.cell_contents
    except ValueError:  # an empty cell
        return None


_TIMED_OUT = {}  # code object -> limit, for functions that ran out of time in this process


class Budget:
    """The time a question's function may use, over all its calls in one test case."""

    def __init__(self, seconds=None):
        self.seconds = TIME_LIMIT if seconds is None else seconds
        self.used = 0.0

    def left(self):
        return self.seconds - self.used


def call(fn, name, args, budget, forbidden=()):
    """``fn(*args)`` with a time limit, capped output and forbidden calls trapped.

    Any failure becomes an AssertionError whose message says what happened, in terms a student
    can act on; a passing result is returned unchanged.
    """
    if fn is None:
        raise AssertionError(
            f"`{name}` is not defined: run the cell that defines it (if that cell raised an "
            "error, fix the error first)")
    if not callable(fn):
        raise AssertionError(f"`{name}` must be a function, but it is a {type(fn).__name__}")
    if budget.left() <= 0:
        raise AssertionError(f"{name} used up its time limit of {budget.seconds:g} s")
    # The same code that ran out of time is not waited for again; a redefined function is.
    key = getattr(fn, "__code__", fn)
    if key in _TIMED_OUT:
        raise AssertionError(f"{name} did not finish within its time limit in an earlier test "
                             f"({_TIMED_OUT[key]:g} s); it is not run again")
    args = copy.deepcopy(args)  # a function that modifies its inputs must not spoil the check
    out = _Capped(OUTPUT_LIMIT)
    start = time.monotonic()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            with _forbidding(fn, forbidden), _time_limit(budget.left()):
                result = fn(*args)
    except _OutOfTime:
        _TIMED_OUT[key] = budget.seconds
        raise AssertionError(
            f"{name} did not finish within the time limit of {budget.seconds:g} s for this "
            "test (an endless loop, or a loop over far too many samples?)") from None
    except _ForbiddenCall as e:
        raise AssertionError(
            f"{name} calls {e}, the very function this exercise asks you to write: write it "
            "from the formula instead (numpy and lielib's groups are fine)") from None
    except RecordedFailure as e:
        raise AssertionError(str(e)) from None
    except KeyboardInterrupt:
        raise AssertionError(f"{name} was interrupted") from None
    except BaseException as e:  # noqa: BLE001 - a student's error of any kind is feedback
        where = _student_line(e)
        raise AssertionError(
            f"{name} raised {type(e).__name__}: {_short(str(e))}{where}") from None
    finally:
        budget.used += time.monotonic() - start
    if out.size > OUTPUT_LIMIT:
        raise AssertionError(
            f"{name} printed {out.size / 1e6:.2f} MB while being checked (the limit is "
            f"{OUTPUT_LIMIT // 1000} kB): remove the print calls from your function")
    return result


def _short(text, limit=300):
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit] + " ..."


def _student_line(e):
    frames = [f for f in traceback.extract_tb(e.__traceback__)
              if os.path.basename(f.filename) != "kinecheck.py"]
    if not frames:
        return ""
    f = frames[-1]
    return f" (in {f.name}, line {f.lineno}: {_short(f.line or '', 120)})"


# ---------------------------------------------------------------------------------------------
# Reading an answer


@dataclass
class Part:
    """One returned array: its name in messages, its shape, and named blocks to diagnose."""
    name: str
    shape: tuple  # None for a size that depends on the case: it is taken from the reference
    blocks: tuple = ()  # (label, row slice, column slice)
    allow_inf: bool = False


def as_array(value, part, fname):
    """``value`` as a float array of ``part.shape``; an AssertionError naming what is wrong."""
    what = f"{fname}'s {part.name}" if part.name else fname
    if value is None:
        raise AssertionError(
            f"{what} is None: the function has no `return` yet (does it still contain `...`?)")
    if value is Ellipsis:
        raise AssertionError(f"{what} is `...`: replace the `...` by your code")
    if np.iscomplexobj(value):
        raise AssertionError(f"{what} is complex; a real array is expected")
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        kind = value.name if isinstance(value, Opaque) else type(value).__name__
        raise AssertionError(f"{what} is a {kind}, not an array of numbers") from None
    if a.shape != tuple(part.shape):
        hint = ""
        if a.shape == tuple(part.shape)[::-1] and a.ndim == 2:
            hint = " (transposed?)"
        elif a.size == math.prod(part.shape):
            hint = " (the right number of entries in the wrong layout)"
        raise AssertionError(f"{what} has shape {a.shape}; expected {tuple(part.shape)}{hint}")
    bad = np.isnan(a) if part.allow_inf else ~np.isfinite(a)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise AssertionError(f"{what} contains NaN or inf (first at index {where})")
    return a


def read_answer(value, parts, fname):
    """Split a returned value into the arrays of ``parts`` (a tuple when there are several)."""
    if len(parts) == 1:
        return (as_array(value, parts[0], fname),)
    names = ", ".join(p.name for p in parts)
    if value is None:
        raise AssertionError(
            f"{fname} returned None: the function has no `return` yet (does it still "
            "contain `...`?)")
    if not isinstance(value, (tuple, list)) or len(value) != len(parts):
        raise AssertionError(f"{fname} must return a tuple ({names}); it returned "
                             f"{type(value).__name__}" + (
                                 f" of length {len(value)}" if isinstance(value, (tuple, list))
                                 else ""))
    return tuple(as_array(v, p, fname) for v, p in zip(value, parts))


# ---------------------------------------------------------------------------------------------
# Comparing an answer with the reference and naming the mistake


def _close(a, b, tol):
    """``a`` within ``tol`` of ``b``, relative to the largest entry of ``b``.

    The reference sets the scale: an answer of zeros does not pass for a reference of 4e-7. Only
    a reference that is exactly zero is compared absolutely (within ``tol``)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        return False
    fin = np.isfinite(b)
    if not np.array_equal(fin, np.isfinite(a)) or not np.array_equal(a[~fin], b[~fin]):
        return False
    scale = float(np.abs(b[fin]).max(initial=0.0)) or 1.0
    return bool(np.all(np.abs(a[fin] - b[fin]) <= tol * scale))


def _all_close(got, want, tol):
    """Every part close; a part given as None (a mistake that predicts only some) is skipped."""
    return all(w is None or _close(g, w, tol) for g, w in zip(got, want))


def _block_diagnosis(g, w, part, tol):
    """Name the first wrong block of a matrix answer and what is wrong with it."""
    for label, rows, cols in part.blocks:
        gb, wb = g[rows, cols], w[rows, cols]
        if _close(gb, wb, tol):
            continue
        if _close(gb, -wb, tol):
            return f"the block {label} has the opposite sign"
        if _close(gb, 0 * wb, tol):
            return f"the block {label} is zero: that term is missing"
        if gb.shape[0] == gb.shape[1] and _close(gb, wb.T, tol):
            return f"the block {label} is transposed (R^T in place of R, or the reverse?)"
        return f"the block {label} is wrong"
    return None


def diagnose(got, want, parts, variants, tol):
    """The sentence that says what is wrong with ``got`` (a tuple of arrays)."""
    wrong = [p.name for g, w, p in zip(got, want, parts) if not _close(g, w, tol)]
    right = [p.name for g, w, p in zip(got, want, parts) if _close(g, w, tol)]
    head = ""
    if len(parts) > 1:
        head = f"{', '.join(wrong)} {'is' if len(wrong) == 1 else 'are'} wrong" + (
            f" ({', '.join(right)} {'is' if len(right) == 1 else 'are'} right)" if right else "")
        head += ": "
    for label, value in variants.items():
        if value is not None and any(v is not None for v in value) and _all_close(
                got, value, tol):
            return head + label
    hints = []
    for g, w, p in zip(got, want, parts):
        if _close(g, w, tol):
            continue
        name = p.name or "the result"
        if np.any(w) and _close(g, -w, tol):
            hints.append(f"{name} has the opposite sign")
        elif np.any(w) and not np.any(g):
            hints.append(f"{name} is zero: a term is missing")
        elif g.ndim == 2 and g.shape[0] == g.shape[1] and _close(g, w.T, tol):
            hints.append(f"{name} is transposed")
        else:
            block = _block_diagnosis(g, w, p, tol) if p.blocks else None
            err = np.abs(g - w).max()
            hints.append((f"in {name}, {block}" if block else f"{name} is off")
                         + f" (largest error {err:.3g})")
    if len(parts) == 2 and parts[0].shape == parts[1].shape and _all_close(got, want[::-1], tol):
        return head + f"the two results are swapped: return ({parts[0].name}, {parts[1].name})"
    return head + "; ".join(hints)


def resolve_functions(names):
    """The library functions named ``module.name`` (those a question forbids), importable ones."""
    import importlib

    found = []
    for qualified in names:
        module, _, name = qualified.rpartition(".")
        try:
            found.append(getattr(importlib.import_module(module), name))
        except (ImportError, AttributeError):
            pass
    return found


# ---------------------------------------------------------------------------------------------
# Moving inputs and answers between the sandbox and the grader as data (JSON), never as code

ARRAY_LIMIT = 1_000_000  # entries of one encoded array
DEPTH_LIMIT = 4  # nesting of tuples and lists in one answer


def encode(value, depth=0):
    """A JSON-able description of ``value``: arrays, numbers, tuples, lists, None and Ellipsis
    keep what :func:`read_answer` needs; anything else is only named by its type."""
    if value is None or isinstance(value, (bool, str)):
        return value if not isinstance(value, str) else {"str": value[:200]}
    if value is Ellipsis:
        return {"ellipsis": True}
    # Python's numbers stay Python's: 1.0 / 0.0 raises where numpy's float64 gives inf.
    if type(value) is float:
        return {"float": value}
    if type(value) is int:
        return {"int": value} if abs(value) < 2**63 else {"float": float(value)}
    if isinstance(value, (tuple, list)) and depth < DEPTH_LIMIT:
        kind = "tuple" if isinstance(value, tuple) else "list"
        return {kind: [encode(v, depth + 1) for v in value[:1000]]}
    if isinstance(value, (int, float, complex, np.ndarray, np.generic)) or hasattr(
            value, "__array__"):
        try:
            a = np.asarray(value)
        except Exception:  # noqa: BLE001 - an object that will not become an array is named
            return {"object": type(value).__name__}
        if a.size > ARRAY_LIMIT:
            return {"object": f"array of {a.size} entries (more than {ARRAY_LIMIT} cannot be "
                              "graded)"}
        if a.dtype.kind in "biuf":
            kind = "int" if a.dtype.kind in "biu" else "float"
            return {"array": a.astype(float).ravel().tolist(), "shape": list(a.shape),
                    "kind": kind}
        if a.dtype.kind == "c":
            return {"complex": True, "shape": list(a.shape)}
    return {"object": type(value).__name__}


class Opaque:
    """What an answer of another type decodes to: it names the type and is not an array."""

    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return f"<a {self.name}>"


def decode(data, depth=0):
    """The value :func:`encode` described; raises ValueError on anything it did not write."""
    if data is None or isinstance(data, bool):
        return data
    if not isinstance(data, dict) or len(data) > 3 or depth > DEPTH_LIMIT + 1:
        raise ValueError("not an encoded value")
    if "str" in data:
        return str(data["str"])[:200]
    if "ellipsis" in data:
        return Ellipsis
    if "float" in data:
        return float(data["float"])
    if "int" in data:
        return int(data["int"])
    for kind, make in (("tuple", tuple), ("list", list)):
        if kind in data:
            return make(decode(v, depth + 1) for v in data[kind][:1000])
    if "array" in data:
        shape = tuple(int(n) for n in data["shape"])
        flat = np.array(data["array"], dtype=float)
        if flat.size != math.prod(shape) or flat.size > ARRAY_LIMIT:
            raise ValueError("an encoded array with the wrong number of entries")
        a = flat.reshape(shape)
        if data.get("kind") == "int" and np.all(np.isfinite(a)):
            a = a.astype(np.int64)
        return a[()] if a.ndim == 0 else a  # numpy's scalars stay numpy's
    if "complex" in data:
        return np.zeros(tuple(int(n) for n in data["shape"]), dtype=complex)
    if "object" in data:
        return Opaque(str(data["object"])[:80])
    raise ValueError("not an encoded value")
