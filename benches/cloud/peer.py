#!/usr/bin/env python3
"""Peer of shapeprint's point-cloud benchmark (benches/cloud/main.rs).

Usage: peer.py DIR K REPEATS

Reads DIR/points.txt (n x 3), times robust_laplacian.point_cloud_laplacian(points)
(default n_neighbors = 30) and eigsh(L, k=K, M=M, sigma=1e-8, which='LM')
(shift-invert ARPACK with SuperLU, as in robust_laplacian's README), REPEATS times
each, and prints one JSON line with the medians.
"""

import json
import sys
import time

import numpy as np
import robust_laplacian
import scipy
from scipy.sparse.linalg import eigsh


def main():
    d = sys.argv[1]
    k = int(sys.argv[2])
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    pts = np.loadtxt(f"{d}/points.txt")
    builds, solves = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        L, M = robust_laplacian.point_cloud_laplacian(pts)
        builds.append(time.perf_counter() - t)
        t = time.perf_counter()
        vals, _ = eigsh(L, k=k, M=M, sigma=1e-8, which="LM")
        solves.append(time.perf_counter() - t)
    print(json.dumps({
        "build_seconds": float(np.median(builds)),
        "eigsh_seconds": float(np.median(solves)),
        "n": int(pts.shape[0]),
        "k": k,
        "lambda_max": float(np.max(vals)),
        "scipy": scipy.__version__,
    }))


if __name__ == "__main__":
    main()
