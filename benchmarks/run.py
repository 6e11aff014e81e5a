"""Timings of batched lielib against scipy and pytransform3d: ``python -m benchmarks.run``.

For each operation and batch size n the table gives lielib's time per element and ratios,
other time / lielib time (so > 1 means lielib is faster):

* scipy, arrays: scipy on the same numpy arrays lielib gets, returning numpy arrays, i.e. with
  the ``Rotation`` / ``RigidTransform`` built from the arrays (``from_matrix``, ``from_quat``,
  which check and orthogonalize or normalize) and read back (``as_matrix``, ``as_quat``) inside
  the timed region. lielib's functions take plain arrays and check them (shape, finiteness,
  rotation blocks within tolerance, unit norms) on every call, so this is the like-for-like
  comparison;
* scipy, objects: only the operation on scipy objects built outside the timed region (scipy
  checked them once, when they were built; lielib still checks its arrays). Shown where it
  differs from the first column;
* pytransform3d: its per-element function in a Python loop over min(n, 1000) elements (the
  10^4 and 10^6 rows would take minutes otherwise), scaled to a per-element time.

scipy's dual-quaternion row times ``from_dual_quat``, compose and ``as_dual_quat`` in both
columns, as scipy has no dual-quaternion product. lielib and the scipy variants of a row are
timed in turns (one run of each per turn, ``--repeats`` turns) and each time is the best of its
runs, each run long enough (>= 20 ms, by repeating the call) to be above the clock's
resolution, so that a change of machine load affects all of them alike. Nothing is asserted;
``--quick`` uses small n for a smoke run.
"""

import argparse
import os
import platform
import time
import warnings

import numpy as np
import scipy
from scipy.spatial.transform import RigidTransform, Rotation

import lielib
from lielib import dualquat, quaternion, se3, so3

try:
    import pytransform3d
    import pytransform3d.rotations as pr
    import pytransform3d.transformations as pt
except ImportError:
    pytransform3d = pr = pt = None

PT3D_MAX = 1000  # elements in pytransform3d's Python loop


def calls_per_run(fn, min_run=0.02):
    """How many calls of ``fn`` make a run of at least ``min_run`` seconds (after a warm-up)."""
    fn()  # warm up (imports, caches, first-touch of memory)
    calls = 1
    while True:
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        t = time.perf_counter() - start
        if t >= min_run:
            return calls
        calls *= 2 if t == 0 else max(2, int(np.ceil(min_run / t)))


def best_times(fns, repeats):
    """Best-of-``repeats`` seconds per call of each function in ``fns``, the functions timed in
    turns (one run of each per turn) so that all of them see the same machine load."""
    calls = [calls_per_run(fn) for fn in fns]
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for i, (fn, c) in enumerate(zip(fns, calls)):
            start = time.perf_counter()
            for _ in range(c):
                fn()
            best[i] = min(best[i], (time.perf_counter() - start) / c)
    return best


def loop(fn, *arrays):
    """A per-element Python loop over the leading dimension of ``arrays``."""
    def run():
        for args in zip(*arrays):
            fn(*args)
    return run


def unit_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def cases(rng, n):
    """(operation, lielib fn, scipy fn on arrays, scipy fn on prebuilt objects or None when the
    same, pytransform3d loop or None)."""
    m = min(n, PT3D_MAX)
    rotvec = rng.normal(size=(n, 3))
    rho = rng.normal(size=(n, 3))
    xi = np.concatenate([rho, rotvec], axis=-1)             # lielib: (rho, phi)
    exp_coords = np.concatenate([rotvec, rho], axis=-1)     # scipy and pytransform3d: (phi, rho)
    points = rng.normal(size=(n, 3))
    q1, q2 = unit_quaternions(rng, n), unit_quaternions(rng, n)
    R1 = quaternion.to_matrix(q1)
    R2 = quaternion.to_matrix(q2)
    rot1, rot2 = Rotation.from_quat(q1, scalar_first=True), Rotation.from_quat(q2, scalar_first=True)
    T1 = np.zeros((n, 4, 4))
    T1[:, :3, :3], T1[:, :3, 3], T1[:, 3, 3] = R1, rho, 1.0
    T2 = np.zeros((n, 4, 4))
    T2[:, :3, :3], T2[:, :3, 3], T2[:, 3, 3] = R2, points, 1.0
    tf1, tf2 = RigidTransform.from_matrix(T1), RigidTransform.from_matrix(T2)
    dq1, dq2 = tf1.as_dual_quat(scalar_first=True), tf2.as_dual_quat(scalar_first=True)
    hom = np.concatenate([points, np.ones((n, 1))], axis=-1)
    rot = lambda q: Rotation.from_quat(q, scalar_first=True)
    tf = RigidTransform.from_matrix

    return [
        ("so3.exp", lambda: so3.exp(rotvec), lambda: Rotation.from_rotvec(rotvec).as_matrix(),
         None, pr and loop(pr.matrix_from_compact_axis_angle, rotvec[:m])),
        ("so3.log", lambda: so3.log(R1), lambda: Rotation.from_matrix(R1).as_rotvec(),
         lambda: rot1.as_rotvec(), pr and loop(pr.compact_axis_angle_from_matrix, R1[:m])),
        ("so3 compose (R1 @ R2)", lambda: R1 @ R2,
         lambda: (Rotation.from_matrix(R1) * Rotation.from_matrix(R2)).as_matrix(),
         lambda: rot1 * rot2, None),
        ("quaternion.multiply", lambda: quaternion.multiply(q1, q2),
         lambda: (rot(q1) * rot(q2)).as_quat(scalar_first=True), lambda: rot1 * rot2,
         pr and loop(pr.concatenate_quaternions, q1[:m], q2[:m])),
        ("quaternion.rotate", lambda: quaternion.rotate(q1, points), lambda: rot(q1).apply(points),
         lambda: rot1.apply(points), pr and loop(pr.q_prod_vector, q1[:m], points[:m])),
        ("se3.exp", lambda: se3.exp(xi),
         lambda: RigidTransform.from_exp_coords(exp_coords).as_matrix(),
         lambda: RigidTransform.from_exp_coords(exp_coords),
         pt and loop(pt.transform_from_exponential_coordinates, exp_coords[:m])),
        ("se3.log", lambda: se3.log(T1), lambda: tf(T1).as_exp_coords(),
         lambda: tf1.as_exp_coords(),
         pt and loop(pt.exponential_coordinates_from_transform, T1[:m])),
        ("se3.compose", lambda: se3.compose(T1, T2), lambda: (tf(T1) * tf(T2)).as_matrix(),
         lambda: tf1 * tf2, pt and loop(lambda a, b: pt.concat(b, a), T1[:m], T2[:m])),
        ("se3.act", lambda: se3.act(T1, points), lambda: tf(T1).apply(points),
         lambda: tf1.apply(points), pt and loop(pt.transform, T1[:m], hom[:m])),
        ("dualquat.multiply", lambda: dualquat.multiply(dq1, dq2),
         lambda: (RigidTransform.from_dual_quat(dq1, scalar_first=True)
                  * RigidTransform.from_dual_quat(dq2, scalar_first=True)
                  ).as_dual_quat(scalar_first=True),
         None, pt and loop(pt.concatenate_dual_quaternions, dq1[:m], dq2[:m])),
    ], m


def print_environment():
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"pytransform3d {getattr(pytransform3d, '__version__', 'not installed')}, "
          f"lielib {lielib.__version__}; {os.cpu_count()} CPUs")
    try:
        from threadpoolctl import threadpool_info
        for pool in threadpool_info():
            print(f"threadpool: {pool.get('internal_api')} {pool.get('version')} "
                  f"num_threads={pool.get('num_threads')} ({pool.get('filepath')})")
    except ImportError:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        print(f"threadpoolctl not installed; numpy BLAS: {blas.get('name')} {blas.get('version')}")
    env = {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
           if k in os.environ}
    print(f"thread environment: {env or 'none set'}")


#: The rows that time a lielib function (the others time numpy or are shown for reference).
LIELIB_ROWS = ("so3.", "se3.", "quaternion.", "dualquat.")


def _fmt(ratio, width):
    return f"{ratio:>{width}.2f}" if ratio is not None else f"{'-':>{width}}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n = 10, 100, 1000 only")
    ap.add_argument("--repeats", type=int, default=5, help="best of this many runs (default 5)")
    args = ap.parse_args(argv)
    sizes = [10, 100, 1000] if args.quick else [10**2, 10**4, 10**6]

    print_environment()
    print(f"pytransform3d: Python loop over min(n, {PT3D_MAX}) elements, scaled per element. "
          "Ratios: other time / lielib time (> 1: lielib faster); scipy arrays: built from and "
          "returning arrays, as lielib; scipy objects: operation on prebuilt scipy objects.")
    header = (f"{'operation':<24}{'n':>9}{'lielib s/elem':>15}{'scipy arrays':>14}"
              f"{'scipy objects':>15}{'pt3d':>8}")
    print(header)
    print("-" * len(header))
    rng = np.random.default_rng(0)
    slow, pt3d_ratios = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pytransform3d's checks may warn on rounding
        for n in sizes:
            rows, m = cases(rng, n)
            for name, ours, arrays, objects, pt3d in rows:
                fns = [ours, arrays] + ([objects] if objects else [])
                times = best_times(fns, args.repeats)
                t = times[0] / n
                s = times[1] / n / t
                o = times[2] / n / t if objects else None
                p = best_times([pt3d], max(1, args.repeats // 2))[0] / m / t if pt3d else None
                print(f"{name:<24}{n:>9}{t:>15.3e}{_fmt(s, 14)}{_fmt(o, 15)}{_fmt(p, 8)}",
                      flush=True)
                if name.startswith(LIELIB_ROWS):
                    slow += [f"{name} at n = {n}: {s:.2f}"] if n >= 10**4 and s < 1 else []
                    pt3d_ratios += [(p, name, n)] if p else []
            print()
    # The bars (issue 12): read, not asserted.
    print(f"scipy (arrays) / lielib below 1 at n >= 1e4: {'; '.join(slow) or 'none'}")
    if pt3d_ratios:
        p, name, n = min(pt3d_ratios)
        print(f"smallest pytransform3d / lielib per element: {p:.0f} ({name}, n = {n})")


if __name__ == "__main__":
    main()
