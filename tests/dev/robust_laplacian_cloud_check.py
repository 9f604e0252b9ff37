"""Development check: compare shapeprint's point-cloud tufted Laplacian with
robust-laplacian's `point_cloud_laplacian` on the same cloud (pip install
robust-laplacian scipy numpy).

Usage: python3 robust_laplacian_cloud_check.py POINTS.txt W.txt MASS.txt MOLLIFY NEIGHBOURS [K]

POINTS.txt holds one "x y z" line per point (17 significant digits), W.txt "row col value"
lines (both triangles) and MASS.txt one entry per line, both from shapeprint. Prints the
largest entry differences relative to the largest |entry|, and the largest relative
difference of the K (default 50) smallest eigenvalues after the first (shift-invert
Lanczos on both pencils). Exits 1 if an entry difference exceeds 1e-9.
"""
import sys

import numpy as np
import robust_laplacian
import scipy.sparse as sp
import scipy.sparse.linalg as sla


def smallest(L, M, k):
    # Shift just below 0: L is PSD with a null space, so L - sigma M is positive definite.
    scale = abs(L).max() / M.diagonal().max()
    vals = sla.eigsh(L.tocsc(), k=k, M=M.tocsc(), sigma=-1e-6 * scale, which="LM")[0]
    return np.sort(vals)


def main():
    pts, wpath, mpath, mollify, neigh = sys.argv[1:6]
    k = int(sys.argv[6]) if len(sys.argv) > 6 else 50
    p = np.loadtxt(pts).reshape(-1, 3)
    L, M = robust_laplacian.point_cloud_laplacian(
        p, mollify_factor=float(mollify), n_neighbors=int(neigh)
    )
    n = len(p)
    t = np.loadtxt(wpath).reshape(-1, 3)
    W = sp.csr_matrix((t[:, 2], (t[:, 0].astype(int), t[:, 1].astype(int))), shape=(n, n))
    m = np.loadtxt(mpath)
    dw = abs(W - L).max() / abs(L).max()
    dm = np.abs(m - M.diagonal()).max() / M.diagonal().max()
    rows = int((abs(W - L).max(axis=1).toarray().ravel() > 1e-9 * abs(L).max()).sum())
    ours = smallest(W, sp.diags(m), k)
    theirs = smallest(L, M, k)
    de = np.max(np.abs(ours[1:] - theirs[1:]) / theirs[1:])
    print(
        f"n = {n}: max |W - L| / max |L| = {dw:.3e} ({rows} rows differ by > 1e-9), "
        f"max |m - M| / max M = {dm:.3e}, "
        f"eigenvalues 1..{k - 1}: max rel diff {de:.3e} (lambda_1 = {theirs[1]:.6g}, "
        f"lambda_{k - 1} = {theirs[-1]:.6g}; ours lambda_0 = {ours[0]:.2e})"
    )
    sys.exit(0 if dw <= 1e-9 and dm <= 1e-9 else 1)


main()
