#!/usr/bin/env python3
"""SciPy peer of shapeprint's eigensolver benchmark (benches/eigen/main.rs).

Usage: scipy_peer.py DIR K [SIGMA]

Reads DIR/W.mtx (Matrix Market, symmetric) and DIR/mass.txt (diagonal of M) written by
the Rust bench, times eigsh(W, k=K, M=M, sigma=SIGMA, which='LM') (shift-invert ARPACK
with SuperLU; the time includes the factorisation), writes DIR/scipy_values.txt and prints
one JSON line with the time, the process's peak resident memory right after the solve
(ru_maxrss, KiB) and the accuracy of SciPy's pairs.
"""

import json
import resource
import sys
import time

import numpy as np
import scipy
import scipy.io
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh


def main():
    d = sys.argv[1]
    k = int(sys.argv[2])
    sigma = float(sys.argv[3]) if len(sys.argv) > 3 else -1e-2
    W = scipy.io.mmread(f"{d}/W.mtx").tocsc()
    m = np.loadtxt(f"{d}/mass.txt")
    M = sp.diags(m).tocsc()
    t = time.perf_counter()
    vals, vecs = eigsh(W, k=k, M=M, sigma=sigma, which="LM")
    secs = time.perf_counter() - t
    # Peak memory of the solve, read before the accuracy check below (which holds two more
    # n × k arrays); shapeprint's child reads its VmHWM right after its solve likewise.
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    order = np.argsort(vals)
    vals = vals[order]
    vecs = vecs[:, order]
    # Accuracy of SciPy's pairs, measured like shapeprint's.
    R = W @ vecs - (M @ vecs) * vals
    MV = M @ vecs
    floor = abs(sigma)
    res = np.linalg.norm(R, axis=0) / (np.maximum(np.abs(vals), floor) * np.linalg.norm(MV, axis=0))
    G = vecs.T @ MV
    orth = np.abs(G - np.eye(k)).max()
    np.savetxt(f"{d}/scipy_values.txt", vals, fmt="%.17e")
    print(json.dumps({
        "seconds": secs,
        "maxrss_kib": maxrss,
        "max_residual": float(res.max()),
        "orthogonality": float(orth),
        "scipy": scipy.__version__,
        "n": int(W.shape[0]),
    }))


if __name__ == "__main__":
    main()
