#!/usr/bin/env python3
"""Development check (not in CI): Lloyd iteration counts of shapeprint's k-means against
scikit-learn's from the same initial centres.

    python3 benches/encoding/kmeans_iters.py seeds NPYDIR DUMPDIR [RS ...]
    cargo bench --bench encoding -- --real-kmeans-dump NPYDIR DUMPDIR
    python3 benches/encoding/kmeans_iters.py compare NPYDIR DUMPDIR

`seeds` writes scikit-learn's k-means++ centres for random_state RS (default 0 1 2) as
DUMPDIR/init_sklearn_rsRS.npy. The bench writes shapeprint's k-means++ centres as
DUMPDIR/init_ours_sS.npy, then runs shapeprint's Lloyd iterations (Hamerly path and a plain
full-assignment path) from every DUMPDIR/init_*.npy and writes the per-iteration inertia and
total squared centre shift as DUMPDIR/ours_{hamerly,plain}_NAME_{inertia,shift}.npy.
`compare` runs scikit-learn's KMeans(38, init=C0, n_init=1, algorithm="lloyd") and a plain
NumPy Lloyd (the same iteration, written out) from every init_*.npy and prints the
iteration counts and where the inertia sequences part.

NPYDIR: every .npy in it, sorted by name, concatenated (as `--real` in the bench).
"""
import contextlib
import glob
import io
import os
import re
import sys

import numpy as np
from sklearn.cluster import KMeans, kmeans_plusplus


def load(npydir):
    fs = sorted(glob.glob(os.path.join(npydir, "*.npy")))
    return np.concatenate([np.load(f) for f in fs])


def tol_abs(x, tol=1e-4):
    return tol * np.var(x, axis=0).mean()


def sklearn_run(x, c0, max_iter=300):
    """scikit-learn's Lloyd from c0: (n_iter, per-iteration inertia, final inertia)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        km = KMeans(c0.shape[0], init=c0, n_init=1, algorithm="lloyd", max_iter=max_iter,
                    tol=1e-4, verbose=1).fit(x)
    inert = [float(m) for m in re.findall(r"Iteration \d+, inertia ([-+0-9.eE]+)\.", buf.getvalue())]
    return km.n_iter_, np.array(inert), km.inertia_


def numpy_lloyd(x, c0, max_iter=300):
    """Plain Lloyd, the same iteration as scikit-learn's and shapeprint's: assign to the
    nearest centre (exact distances, data centred as scikit-learn does), inertia to the
    old centres, new centres = cluster means; stop when the labels repeat or the total
    squared shift <= tol. Returns (n_iter, inertia per iteration, shift per iteration)."""
    mu = x.mean(0)
    xc = x - mu
    c = c0 - mu
    xn = (xc * xc).sum(1)
    tol = tol_abs(x)
    labels_old = np.full(len(x), -1)
    inert, shifts = [], []
    k = c.shape[0]
    for it in range(max_iter):
        d = xn[:, None] - 2 * xc @ c.T + (c * c).sum(1)[None, :]
        lab = d.argmin(1)
        diff = xc - c[lab]
        inert.append(float((diff * diff).sum()))
        cnt = np.bincount(lab, minlength=k)
        assert cnt.min() > 0, "empty cluster (not handled by this reference)"
        new = np.zeros_like(c)
        np.add.at(new, lab, xc)
        new /= cnt[:, None]
        s = float(((new - c) ** 2).sum())
        shifts.append(s)
        c = new
        if np.array_equal(lab, labels_old) or s <= tol:
            return it + 1, np.array(inert), np.array(shifts)
        labels_old = lab
    return max_iter, np.array(inert), np.array(shifts)


def first_part(a, b, rel=1e-9):
    n = min(len(a), len(b))
    for i in range(n):
        if abs(a[i] - b[i]) > rel * abs(b[i]):
            return i
    return None


def main():
    mode, npydir, dump = sys.argv[1], sys.argv[2], sys.argv[3]
    x = load(npydir)
    print(f"data {x.shape}, tol_abs {tol_abs(x):.6g}")
    if mode == "seeds":
        os.makedirs(dump, exist_ok=True)
        for rs in [int(a) for a in sys.argv[4:]] or [0, 1, 2]:
            c0, idx = kmeans_plusplus(x, 38, random_state=rs)
            np.save(os.path.join(dump, f"init_sklearn_rs{rs}.npy"), c0)
            # scikit-learn's own KMeans(random_state=rs) for reference.
            km = KMeans(38, n_init=1, random_state=rs).fit(x)
            print(f"rs={rs}: KMeans(random_state) n_iter {km.n_iter_} inertia {km.inertia_:.10g}")
        return
    for f in sorted(glob.glob(os.path.join(dump, "init_*.npy"))):
        name = os.path.basename(f)[5:-4]
        c0 = np.load(f)
        n_sk, in_sk, fin_sk = sklearn_run(x, c0)
        n_np, in_np, sh_np = numpy_lloyd(x, c0)
        line = f"{name:20s} sklearn {n_sk:3d} (final inertia {fin_sk:.10g})  numpy {n_np:3d}"
        for path in ["hamerly", "plain"]:
            p = os.path.join(dump, f"ours_{path}_{name}_inertia.npy")
            if not os.path.exists(p):
                continue
            ours = np.load(p).ravel()
            sh = np.load(os.path.join(dump, f"ours_{path}_{name}_shift.npy")).ravel()
            n_ours = len(sh)
            part = first_part(ours[:n_ours], in_sk)
            line += f"  ours-{path} {n_ours:3d} (final {ours[-1]:.10g}, inertia parts from sklearn at it {part})"
            m = min(len(sh), len(sh_np))
            rel = np.abs(sh[:m] - sh_np[:m]) / np.maximum(sh_np[:m], 1e-300)
            line += f" shift max rel diff over first {m}: {rel.max():.2e}"
        print(line, flush=True)
        part = first_part(in_np, in_sk)
        print(f"    numpy vs sklearn inertia parts at it {part}; last shifts numpy {sh_np[-3:]}")


if __name__ == "__main__":
    main()
