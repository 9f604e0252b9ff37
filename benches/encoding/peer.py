#!/usr/bin/env python3
"""Peer timings for `cargo bench --bench encoding` on the same arrays (scikit-learn/NumPy).

Usage: python3 benches/encoding/peer.py DIR   (DIR = the bench's --out, default
target/encoding-bench), or peer.py --real NPYDIR (the GMM fit on the concatenated .npy
descriptors in NPYDIR, beside `cargo bench --bench encoding -- --real NPYDIR`). Development only; never a runtime dependency of shapeprint.

- GMM: sklearn GaussianMixture(38, covariance_type='diag', random_state=0) on
  gmm_train.npy: full fit (k-means init, default tol 1e-3, max_iter 100), and one EM
  iteration (_e_step + _m_step, median of 3).
- Fisher / Super Vector of shape.npy under the GMM the Rust bench fitted (loaded into a
  GaussianMixture; posteriors by predict_proba, moments by NumPy matrix products), with the
  same formulas (docs/encodings.md), PN + L2; checked against fv.npy / sv.npy.
- EMR of signatures.npy: anchors by sklearn KMeans(100, n_init=1), Epanechnikov anchor
  graph with s = 5, Woodbury ranking, in NumPy.
"""
import sys
import time

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.mixture import GaussianMixture


def timed(f, reps=1):
    ts, out = [], None
    for _ in range(reps):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return out, float(np.median(ts)), ts


def pn_l2(z):
    z = np.sign(z) * np.sqrt(np.abs(z))
    n = np.linalg.norm(z)
    return z / n if n > 0 else z


def fisher(gm, x):
    q = gm.predict_proba(x)
    t = x.shape[0]
    w, mu, var = gm.weights_, gm.means_, gm.covariances_
    s0 = q.sum(0)
    s1 = q.T @ x
    s2 = q.T @ (x * x)
    sd = np.sqrt(var)
    u = (s1 - mu * s0[:, None]) / (t * np.sqrt(w)[:, None] * sd)
    v = (s2 - 2 * mu * s1 + mu * mu * s0[:, None] - var * s0[:, None]) / (
        t * np.sqrt(2 * w)[:, None] * var)
    return pn_l2(np.concatenate([u.ravel(), v.ravel()]))


def super_vector(gm, x, s=1.0):
    q = gm.predict_proba(x)
    t = x.shape[0]
    p = q.sum(0) / t
    u = (q.T @ x - gm.means_ * q.sum(0)[:, None]) / (t * np.sqrt(p)[:, None])
    out = np.concatenate([s * np.sqrt(p)[:, None], u], axis=1)
    return pn_l2(out.ravel())


def emr(x, anchors=100, s=5, alpha=0.99):
    km = KMeans(anchors, n_init=1, random_state=0).fit(x)
    a = km.cluster_centers_
    dist = euclidean_distances(x, a)
    idx = np.argsort(dist, axis=1, kind="stable")[:, :s]
    delta = np.take_along_axis(dist, idx, 1)
    lam = delta[:, -1:]
    k = 0.75 * (1 - (delta / lam) ** 2)
    k[delta >= lam] = 0
    k /= k.sum(1, keepdims=True)
    z = np.zeros((x.shape[0], anchors))
    np.put_along_axis(z, idx, k, 1)
    deg = z @ z.sum(0)
    h = z / np.sqrt(deg)[:, None]
    m = np.eye(anchors) - alpha * h.T @ h
    f = np.eye(x.shape[0]) + alpha * h @ np.linalg.solve(m, h.T)
    return 1 - f / f.max(1, keepdims=True)


def early_iteration(x, label):
    """One EM iteration at the model after one EM step from the k-means initialisation."""
    import warnings
    gm = GaussianMixture(38, covariance_type="diag", random_state=0, max_iter=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm.fit(x)

    def one_iter():
        _, log_resp = gm._e_step(x)
        gm._m_step(x, log_resp)
    # _m_step overwrites the parameters: time from copies of the same start each time.
    ts = []
    start = (gm.weights_.copy(), gm.means_.copy(), gm.covariances_.copy(),
             gm.precisions_cholesky_.copy())
    for _ in range(3):
        gm.weights_, gm.means_, gm.covariances_, gm.precisions_cholesky_ = (
            a.copy() for a in start)
        t = time.perf_counter()
        one_iter()
        ts.append(time.perf_counter() - t)
    print(f"{label}GMM one EM iteration after the first: median {np.median(ts):.3f} s {ts}")


def load_real(d):
    """The stacked descriptors of the `.npy` files in `d`."""
    import glob
    x = np.concatenate([np.load(f) for f in sorted(glob.glob(f"{d}/*.npy"))])
    print(f"real descriptors: {x.shape}")
    return x


def gmm_fit_and_iteration(x, label):
    """Fit sklearn's diagonal GMM (K = 38, random_state 0) to `x`, then time one EM
    iteration; prints both after `label`."""
    gm = GaussianMixture(38, covariance_type="diag", random_state=0)
    _, t_fit, _ = timed(lambda: gm.fit(x))
    print(f"{label}GMM fit K=38 on {x.shape}: {t_fit:.3f} s, {gm.n_iter_} EM iterations, "
          f"converged {gm.converged_}, mean log-lik {gm.score(x):.6f}")

    def one_iter():
        _, log_resp = gm._e_step(x)
        gm._m_step(x, log_resp)
    _, t_it, ts = timed(one_iter, 3)
    print(f"{label}GMM one EM iteration: median {t_it:.3f} s {ts}")


def real(d):
    x = load_real(d)
    _, t_km, _ = timed(lambda: KMeans(38, n_init=1, random_state=0).fit(x))
    print(f"sklearn real: KMeans(38, n_init=1): {t_km:.3f} s")
    early_iteration(x, "sklearn real: ")
    gmm_fit_and_iteration(x, "sklearn real: ")


def real_seeds(d, n):
    """The whole GMM fit (its KMeans init, then EM) for random_state 0..n, with the
    iteration counts and the medians (beside `--real-seeds` of the Rust bench)."""
    x = load_real(d)
    fits, kms, its = [], [], []
    for rs in range(n):
        km = KMeans(38, n_init=1, random_state=rs)
        _, t_km, _ = timed(lambda: km.fit(x))
        gm = GaussianMixture(38, covariance_type="diag", random_state=rs)
        _, t_fit, _ = timed(lambda: gm.fit(x))
        print(f"sklearn real seed {rs}: KMeans {t_km:.3f} s ({km.n_iter_} Lloyd iterations, inertia "
              f"{km.inertia_:.10e}); GMM fit {t_fit:.3f} s ({gm.n_iter_} EM iterations, converged "
              f"{gm.converged_}, mean log-lik {gm.score(x):.6f})", flush=True)
        fits.append(t_fit); kms.append(t_km); its.append(km.n_iter_)
    print(f"sklearn real seeds 0..{n}: median GMM fit {np.median(fits):.3f} s, median KMeans "
          f"{np.median(kms):.3f} s, median Lloyd iterations {np.median(its)}")


def main():
    if len(sys.argv) > 3 and sys.argv[1] == "--real-seeds":
        real_seeds(sys.argv[2], int(sys.argv[3]))
        return
    if len(sys.argv) > 2 and sys.argv[1] == "--real":
        real(sys.argv[2])
        return
    d = sys.argv[1] if len(sys.argv) > 1 else "target/encoding-bench"
    x = np.load(f"{d}/gmm_train.npy")
    early_iteration(x, "sklearn ")
    gmm_fit_and_iteration(x, "sklearn ")

    shape = np.load(f"{d}/shape.npy")
    g = GaussianMixture(38, covariance_type="diag")
    g.weights_ = np.load(f"{d}/gmm_weights.npy").ravel()
    g.means_ = np.load(f"{d}/gmm_means.npy")
    g.covariances_ = np.load(f"{d}/gmm_variances.npy")
    g.precisions_cholesky_ = 1 / np.sqrt(g.covariances_)
    fv, t_fv, _ = timed(lambda: fisher(g, shape), 20)
    sv, t_sv, _ = timed(lambda: super_vector(g, shape), 20)
    print(f"NumPy/sklearn Fisher Vector 10,000 x 100, K=38: median {t_fv:.4f} s; "
          f"max |diff| vs Rust {np.abs(fv - np.load(f'{d}/fv.npy').ravel()).max():.2e}")
    print(f"NumPy/sklearn Super Vector 10,000 x 100, K=38: median {t_sv:.4f} s; "
          f"max |diff| vs Rust {np.abs(sv - np.load(f'{d}/sv.npy').ravel()).max():.2e}")

    sig = np.load(f"{d}/signatures.npy")
    dis, t_emr, ts = timed(lambda: emr(sig), 3)
    dd = dis + np.eye(len(sig)) * 10
    nn = (dd.argmin(1) // 20 == np.arange(len(sig)) // 20).sum()
    print(f"NumPy/sklearn EMR {sig.shape}: median {t_emr:.3f} s {ts}; nearest neighbour in class {nn}/{len(sig)}")


if __name__ == "__main__":
    main()
