#!/usr/bin/env python3
"""shapeprint.eigsh against scipy.sparse.linalg.eigsh on the same (W, M), from Python.

    python python/bench/eigsh_vs_scipy.py                 # 10K, 20K, 50K vertices, k = 300
    python python/bench/eigsh_vs_scipy.py --sizes 10000 --k 300 --repeat 3

For each size: the cotangent LBO (barycentric-free mixed Voronoi mass, file scale) of the
eigen bench's bumpy torus (benches/eigen/main.rs) built once by shapeprint.laplacian; then,
alternating, shapeprint.eigsh(W, M, k) and SciPy's shift-invert ARPACK
eigsh(W, k, M, sigma=-0.01, which="LM") (SuperLU; the time includes the factorisation),
each timed around the call alone, so the ratio includes every copy between Python and
Rust. SciPy runs both with its BLAS's default threads and limited to one thread
(threadpoolctl; ARPACK's many small BLAS calls can be slower on two threads), and its
faster mode is the one compared. Both solvers run at their default accuracy (ours: relative
residual 1e-10; ARPACK: machine precision). Prints per size the best and median times of
each, their ratios, and the largest relative eigenvalue difference (eigenvalues above 1e-8).
"""

import argparse
import json
import statistics
import time

import numpy as np
import scipy
import scipy.sparse.linalg as sla
import threadpoolctl

import shapeprint as sp
from shapeprint.testing import bumpy_torus


def torus_of_size(size):
    """The bumpy torus with about `size` vertices, twice as many around the axis as
    around the tube."""
    nv = int(round((size / 2) ** 0.5))
    nu = int(round(size / nv))
    return bumpy_torus(nu, nv)


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="10000,20000,50000")
    ap.add_argument("--k", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="one JSON line per size")
    ap.add_argument("--scipy-blas", choices=["both", "default", "1 thread"], default="both",
                    help="SciPy's BLAS modes to time (the faster is compared)")
    a = ap.parse_args()
    print(f"# shapeprint {sp.__version__}, SciPy {scipy.__version__}, NumPy {np.__version__}, "
          f"BLAS {[i['internal_api'] + ' ' + str(i['num_threads']) + ' threads' for i in threadpoolctl.threadpool_info()]}")
    print(f"{'n':>7} {'k':>4} {'ours best':>10} {'ours med':>9} {'scipy best':>11} {'scipy med':>10} "
          f"{'best/best':>9} {'med/med':>8} {'max rel diff':>13}")
    for size in [int(s) for s in a.sizes.split(",")]:
        V, F = torus_of_size(size)
        W, M = sp.laplacian(V, F, unit_area=False)
        names = ["default", "1 thread"] if a.scipy_blas == "both" else [a.scipy_blas]
        ours, modes = [], {m: [] for m in names}
        diff = 0.0
        for _ in range(a.repeat):
            t1, (e1, _, _) = timed(lambda: sp.eigsh(W, M, a.k))
            ours.append(t1)
            for mode, times in modes.items():
                with threadpoolctl.threadpool_limits(limits=1 if mode == "1 thread" else None):
                    t2, (e2, _) = timed(lambda: sla.eigsh(W, k=a.k, M=M, sigma=-1e-2, which="LM"))
                times.append(t2)
            e2 = np.sort(e2)
            big = e2 > 1e-8
            diff = max(diff, float(np.max(np.abs(e1[big] - e2[big]) / e2[big])))
        mode = min(modes, key=lambda m: statistics.median(modes[m]))
        theirs = modes[mode]
        row = {
            "n": W.shape[0], "k": a.k, "scipy_blas": mode,
            "ours_best": min(ours), "ours_median": statistics.median(ours),
            "scipy_best": min(theirs), "scipy_median": statistics.median(theirs),
            "max_rel_diff": diff,
        }
        row["best_ratio"] = row["scipy_best"] / row["ours_best"]
        row["median_ratio"] = row["scipy_median"] / row["ours_median"]
        if a.json:
            print(json.dumps(row))
        else:
            print(f"{row['n']:>7} {a.k:>4} {row['ours_best']:>9.2f}s {row['ours_median']:>8.2f}s "
                  f"{row['scipy_best']:>10.2f}s {row['scipy_median']:>9.2f}s {row['best_ratio']:>8.1f}x "
                  f"{row['median_ratio']:>7.1f}x {diff:>13.1e}  (SciPy BLAS: {mode})")


if __name__ == "__main__":
    main()
