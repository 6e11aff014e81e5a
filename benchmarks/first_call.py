"""What the compiler costs: ``python -m benchmarks.first_call [--runs N]``.

Copies lielib to a temporary directory (as a fresh clone has it: no ``__pycache__``, so no
compiled formulas) and runs, in new processes, ``import lielib`` and the first call of every
compiled formula: once cold (the copy's cache is empty, everything compiles) and ``--runs``
times warm (the formulas load from the cache the cold run wrote). Nothing is asserted.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import lielib

RUN = r'''
import time
t0 = time.perf_counter()
import numpy as np
from lielib import dualquat, euler, quaternion, se3, so3
t1 = time.perf_counter()
w, xi = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.2, 0.3, 0.3, -0.2, 0.5])
R, T = so3.exp(w), se3.exp(xi)
q, D = quaternion.from_matrix(R), dualquat.from_matrix(T)
t2 = time.perf_counter()
for f in [lambda: so3.log(R), lambda: so3.jac_left(w), lambda: so3.jac_left_inv(w),
          lambda: so3.to_cayley(R), lambda: se3.log(T), lambda: se3.q_matrix(xi),
          lambda: se3.compose(T, T), lambda: se3.act(T, w), lambda: quaternion.multiply(q, q),
          lambda: quaternion.to_matrix(q), lambda: quaternion.exp(w), lambda: quaternion.log(q),
          lambda: quaternion.rotate(q, w), lambda: dualquat.multiply(D, D),
          lambda: dualquat.exp(D), lambda: dualquat.log(D), lambda: dualquat.to_screw(D),
          lambda: euler.from_matrix(R, "xyz")]:
    f()
t3 = time.perf_counter()
print(f"import lielib {t1 - t0:.2f} s, first calls {t3 - t1:.2f} s "
      f"(so3.exp, se3.exp, quaternion.from_matrix, dualquat.from_matrix {t2 - t1:.2f} s; "
      f"the 18 others {t3 - t2:.2f} s), total {t3 - t0:.2f} s")
'''


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="warm runs (default 2)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(Path(lielib.__file__).parent, Path(tmp) / "lielib",
                        ignore=shutil.ignore_patterns("__pycache__"))
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["PYTHONPATH"] = tmp
        for label in ["cold"] + ["warm"] * args.runs:
            out = subprocess.run([sys.executable, "-c", RUN], env=env, cwd=tmp, check=True,
                                 capture_output=True, text=True).stdout.strip()
            print(f"{label}: {out}", flush=True)


if __name__ == "__main__":
    main()
