#!/usr/bin/env python3
"""Stage-by-stage check of shapeprint's point-cloud pipeline against the mesh it was
sampled from and against an independent point-cloud Laplacian (robust-laplacian).

For each shape (a triangle mesh):
  1. `shapeprint sample` → a Poisson-disk cloud (file scale, as the pipeline samples);
  2. (a) eigenvalues at unit total mass: λ·S (S = Σ mass, read from the constant
     eigenvector: φ₀² = 1/S) of each cloud operator, and of robust-laplacian's
     point-cloud Laplacian, over the mesh LBO's at unit area (`shapeprint spectrum`);
  3. (b) descriptors: `shapeprint describe` on the mesh (LBO, k = 100) and on the cloud
     (each operator, k = 100), plain (no shift, no log) and with the curvature shift;
     the mesh's values at each cloud point's nearest mesh vertex against the cloud's,
     per-column Pearson correlation (of the values and of their logs); also the
     curvature k₁ behind the shift, cloud against mesh at the nearest vertex;
  4. an independent HKS/WKS/IWKS (written here from docs/descriptors.md) of the
     robust-laplacian spectrum, correlated with the mesh's the same way, and of
     shapeprint's mesh spectrum against `shapeprint describe` (the descriptor code
     itself: should agree to round-off).

Needs numpy, scipy, robust-laplacian (`pip install robust-laplacian scipy numpy`); dev
check only, not a dependency of shapeprint.

  python3 tests/dev/cloud_stage_check.py --bin target/release/shapeprint \
      --data ../shared/data/shrec10 --shapes T0,T25,T50 --points 3000 --out /tmp/check
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np
import scipy.sparse.linalg as sla
from scipy.spatial import cKDTree

OPERATORS = ["mflo", "gl", "wgl", "pcdl", "pbmht"]
DESCRIPTORS = ["hks", "wks", "iwks"]


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def read_off(path):
    with open(path) as f:
        toks = f.read().split()
    assert toks[0] == "OFF", path
    nv, nf = int(toks[1]), int(toks[2])
    v = np.array(toks[4:4 + 3 * nv], float).reshape(nv, 3)
    f = np.array(toks[4 + 3 * nv:4 + 3 * nv + 4 * nf], int).reshape(nf, 4)[:, 1:] if nf else None
    return v, f


def area(v, f):
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()


def spectrum(binary, shape, op, k, out):
    vals, vecs = out + ".vals", out + ".npy"
    cmd = [binary, "spectrum", shape, "--k", str(k), "--eigenvalues-out", vals, "--vectors-out", vecs]
    if op:
        cmd += ["--operator", op]
    run(cmd)
    return np.loadtxt(vals), np.load(vecs)


def describe(binary, shape, op, desc, k, out, shift):
    cmd = [binary, "describe", shape, "--descriptor", desc, "--k", str(k), "--out", out + ".npy",
           "--curvature-out", out + ".k1.npy"]
    if op:
        cmd += ["--operator", op]
    if not shift:
        cmd.append("--no-shift")
    run(cmd)
    return np.load(out + ".npy"), np.load(out + ".k1.npy")[:, 0]


def unit_mass(vals, vecs):
    """λ·S, φ·√S with S read from the constant eigenvector (φ₀² = 1/S)."""
    s = 1.0 / np.median(vecs[:, 0] ** 2)
    return vals * s, vecs * np.sqrt(s), s


# ---- independent descriptors (docs/descriptors.md) from a unit-mass spectrum
def prepared(vals):
    lmax = vals.max()
    zero = np.abs(vals) <= 1e-8 * lmax
    lam = np.where(zero, 0.0, vals)
    return lam, zero, lam[~zero].min(), lmax


def hks(vals, vecs, n=100):
    lam, _, lf, lmax = prepared(vals)
    t = np.geomspace(4 * np.log(10) / lmax, 4 * np.log(10) / lf, n)
    return (vecs ** 2) @ np.exp(-np.outer(lam, t))


def band(vecs, pos, keep, emin, emax, var, n=100):
    e = np.linspace(emin, emax, n)
    sigma = var * (emax - emin) / (n - 1)
    w = np.exp(-(e[None, :] - pos[:, None]) ** 2 / (2 * sigma ** 2)) * keep[:, None]
    w /= w.sum(axis=0, keepdims=True)
    return (vecs ** 2) @ w


def wks(vals, vecs):
    lam, zero, lf, lmax = prepared(vals)
    pos = np.log(np.where(zero, 1.0, lam))
    return band(vecs, pos, ~zero, np.log(lf), np.log(lmax), 6.0)


def iwks(vals, vecs):
    lam, _, lf, lmax = prepared(vals)
    return band(vecs, np.cbrt(lam), np.ones_like(lam, bool), np.cbrt(lf), np.cbrt(lmax), 5.0)


INDEPENDENT = {"hks": hks, "wks": wks, "iwks": iwks}


def column_corr(a, b):
    """Pearson correlation of each column of a with the same column of b."""
    a = a - a.mean(0)
    b = b - b.mean(0)
    den = np.sqrt((a ** 2).sum(0) * (b ** 2).sum(0))
    return np.where(den > 0, (a * b).sum(0) / np.where(den > 0, den, 1), np.nan)


def summary(c):
    return {"median": float(np.nanmedian(c)), "min": float(np.nanmin(c)), "mean": float(np.nanmean(c))}


def check_shape(a, name):
    mesh = os.path.join(a.data, name + ".off")
    w = os.path.join(a.out, name)
    os.makedirs(w, exist_ok=True)
    cloud = os.path.join(w, "cloud.off")
    run([a.bin, "sample", mesh, "--points", str(a.points), "--seed", str(a.seed), "--out", cloud])
    mv, mf = read_off(mesh)
    cv, _ = read_off(cloud)
    nearest = cKDTree(mv).query(cv)[1]  # for each cloud point, its nearest mesh vertex
    res = {"shape": name, "mesh_area": float(area(mv, mf)), "points": len(cv)}

    # (a) eigenvalues. The mesh LBO at unit area (shapeprint's; robust-laplacian's as a check).
    mvals, mvecs = spectrum(a.bin, mesh, None, a.k, os.path.join(w, "mesh"))
    import robust_laplacian as rl
    L, M = rl.mesh_laplacian(mv / np.sqrt(area(mv, mf)), mf)
    rvals = np.sort(sla.eigsh(L, a.k, M, sigma=-1e-8, which="LM")[0])
    ratios = {"robust-mesh": rvals[1:] / mvals[1:]}
    cloud_spec = {}
    for op in a.operators:
        vals, vecs = spectrum(a.bin, cloud, op, a.k, os.path.join(w, op))
        uv, _, s = unit_mass(vals, vecs)
        cloud_spec[op] = s
        ratios[op] = uv[1:] / mvals[1:]
    L, M = rl.point_cloud_laplacian(cv, n_neighbors=a.neighbours)
    pvals, pvecs = sla.eigsh(L, a.k, M, sigma=-1e-8, which="LM")
    order = np.argsort(pvals)
    pvals, pvecs = pvals[order], pvecs[:, order]
    s_rl = M.diagonal().sum()
    pvals, pvecs = pvals * s_rl, pvecs * np.sqrt(s_rl)
    ratios["robust-cloud"] = pvals[1:] / mvals[1:]
    res["eigenvalue_ratio"] = {
        k: {"median": float(np.median(r)), "p10": float(np.percentile(r, 10)),
            "p90": float(np.percentile(r, 90)), "first10": [round(float(x), 3) for x in r[:10]]}
        for k, r in ratios.items()}
    res["total_mass"] = cloud_spec

    # (b) descriptors against the mesh's at the nearest vertex.
    res["descriptor_corr"] = {}
    for d in DESCRIPTORS:
        md, mk1 = describe(a.bin, mesh, None, d, a.k, os.path.join(w, f"mesh-{d}"), False)
        mds, _ = describe(a.bin, mesh, None, d, a.k, os.path.join(w, f"mesh-{d}-shift"), True)
        # the descriptor code against this file's formulas on shapeprint's mesh spectrum
        ind = INDEPENDENT[d](mvals, mvecs)
        res.setdefault("descriptor_code_max_rel_err", {})[d] = float(np.max(np.abs(ind - md) / np.abs(md).max()))
        row = {}
        for op in a.operators:
            cd, ck1 = describe(a.bin, cloud, op, d, a.k, os.path.join(w, f"{op}-{d}"), False)
            cds, _ = describe(a.bin, cloud, op, d, a.k, os.path.join(w, f"{op}-{d}-shift"), True)
            row[op] = {
                "plain": summary(column_corr(md[nearest], cd)),
                "log": summary(column_corr(np.log(md[nearest] + 1e-12), np.log(cd + 1e-12))),
                "shifted_log": summary(column_corr(np.log(mds[nearest]), np.log(cds))),
                "magnitude_ratio": float(np.median(cd.mean(0) / md[nearest].mean(0))),
            }
            if d == "hks":
                res.setdefault("k1_corr", {})[op] = float(np.corrcoef(mk1[nearest], ck1)[0, 1])
                res.setdefault("k1_mean", {})[op] = [float(np.maximum(mk1, 0).mean()), float(np.maximum(ck1, 0).mean())]
        pd = INDEPENDENT[d](pvals, pvecs)
        row["robust-cloud (independent)"] = {
            "plain": summary(column_corr(md[nearest], pd)),
            "log": summary(column_corr(np.log(md[nearest] + 1e-12), np.log(pd + 1e-12))),
            "magnitude_ratio": float(np.median(pd.mean(0) / md[nearest].mean(0))),
        }
        res["descriptor_corr"][d] = row
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/shapeprint")
    ap.add_argument("--data", default="../shared/data/shrec10")
    ap.add_argument("--shapes", default="T0,T25,T50")
    ap.add_argument("--points", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--neighbours", type=int, default=15)
    ap.add_argument("--out", default="/tmp/cloud-stage-check")
    ap.add_argument("--operators", default=",".join(OPERATORS))
    a = ap.parse_args()
    a.operators = a.operators.split(",")
    out = [check_shape(a, s) for s in a.shapes.split(",")]
    text = json.dumps(out, indent=1)
    with open(os.path.join(a.out, "check.json"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
