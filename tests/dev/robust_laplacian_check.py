"""Development check: compare shapeprint's intrinsic Delaunay (or tufted) Laplacian with
robust-laplacian's on the same mesh (pip install robust-laplacian scipy numpy).

Usage: python3 robust_laplacian_check.py MESH.off W.txt MASS.txt MOLLIFY [point-cloud]

W.txt holds "row col value" lines (both triangles), MASS.txt one entry per line, both from
shapeprint with barycentric ("lumped") mass. Prints the largest entry differences relative
to the largest |entry| and exits 1 if either exceeds 1e-9 (robust-laplacian returns the
cover's matrices halved, i.e. in the mesh's own area, as shapeprint does).
"""
import sys

import numpy as np
import robust_laplacian
import scipy.sparse as sp


def read_off(path):
    tok = open(path).read().split()
    assert tok[0] == "OFF"
    nv, nf = int(tok[1]), int(tok[2])
    i = 4
    v = np.array(tok[i:i + 3 * nv], float).reshape(nv, 3)
    i += 3 * nv
    f = []
    for _ in range(nf):
        c = int(tok[i])
        f.append([int(x) for x in tok[i + 1:i + 1 + c]])
        i += 1 + c
    return v, np.array(f, dtype=np.int64).reshape(-1, 3)


def main():
    mesh, wpath, mpath, mollify = sys.argv[1:5]
    v, f = read_off(mesh)
    L, M = robust_laplacian.mesh_laplacian(v, f, mollify_factor=float(mollify))
    t = np.loadtxt(wpath).reshape(-1, 3)
    n = len(v)
    W = sp.csr_matrix((t[:, 2], (t[:, 0].astype(int), t[:, 1].astype(int))), shape=(n, n))
    m = np.loadtxt(mpath)
    dw = abs(W - L).max() / abs(L).max()
    dm = np.abs(m - M.diagonal()).max() / M.diagonal().max()
    print(f"n = {n}: max |W - L| / max |L| = {dw:.3e}, max |m - M| / max M = {dm:.3e}")
    sys.exit(0 if dw <= 1e-9 and dm <= 1e-9 else 1)


main()
