"""Tests of the shapeprint Python package against SciPy / NumPy on the same input.

Run from the repository: ``pip install ./python pytest && pytest python/tests``.
"""

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as sla
from scipy.spatial.distance import cdist

import shapeprint as sp
from shapeprint.testing import bumpy_torus

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mesh():
    return bumpy_torus(40, 20)


@pytest.fixture(scope="module")
def pencil(mesh):
    return sp.laplacian(*mesh)


def test_bumpy_torus_is_a_closed_outward_torus():
    V, F = bumpy_torus(12, 7)
    assert V.shape == (84, 3) and F.shape == (168, 3)
    # Closed and oriented: every directed edge once, its reverse once (Euler: V − E + F = 0).
    directed = {(int(f[a]), int(f[(a + 1) % 3])) for f in F for a in range(3)}
    assert len(directed) == 3 * len(F)
    assert all((b, a) in directed for a, b in directed)
    assert len(V) - len(directed) // 2 + len(F) == 0
    # Outward: the divergence theorem gives a positive enclosed volume.
    volume = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6
    assert volume > 0


def scipy_pairs(W, M, k):
    vals, vecs = sla.eigsh(W.tocsc(), k=k, M=M.tocsc(), sigma=-1e-2, which="LM")
    order = np.argsort(vals)
    return vals[order], vecs[:, order]


def test_laplacian_is_a_symmetric_psd_pencil_at_unit_area(pencil):
    W, M = pencil
    assert sps.isspmatrix_csc(W) or isinstance(W, sps.csc_array)
    assert abs(W - W.T).max() < 1e-12
    assert np.allclose(W @ np.ones(W.shape[0]), 0, atol=1e-9)  # constants in the kernel
    assert M.diagonal().sum() == pytest.approx(1.0, rel=1e-12)  # unit area by default
    assert np.all(M.diagonal() > 0)


def test_eigsh_matches_scipy(pencil):
    W, M = pencil
    k = 40
    ours, vecs, info = sp.eigsh(W, M, k)
    theirs, tvecs = scipy_pairs(W, M, k)
    assert ours[0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(ours[1:], theirs[1:], rtol=1e-8)
    # Eigenvectors up to sign (and up to rotation within clusters of equal eigenvalues).
    m = M.diagonal()
    G = vecs.T @ (m[:, None] * vecs)
    assert np.abs(G - np.eye(k)).max() < 1e-8
    start = 0
    while start < k:
        end = start + 1
        while end < k and abs(ours[end] - ours[end - 1]) <= 1e-6 * max(abs(ours[end]), 1.0):
            end += 1
        C = vecs[:, start:end].T @ (m[:, None] * tvecs[:, start:end])
        sv = np.linalg.svd(C, compute_uv=False)
        assert sv.min() > 1 - 1e-6, (start, end, sv)
        start = end
    assert info["k"] == k and info["max_residual"] <= 1e-10


def test_intrinsic_delaunay_and_tufted_equal_the_lbo_on_a_delaunay_mesh(mesh):
    # The bumpy torus is (nearly) Delaunay: few flips, so the intrinsic variants' spectra
    # stay close to the cotangent LBO's with the same (barycentric) mass.
    e0 = sp.spectrum(*mesh, k=20, mass="barycentric")[0]
    e1 = sp.spectrum(*mesh, k=20, mass="barycentric", intrinsic_delaunay=True)[0]
    e2 = sp.spectrum(*mesh, k=20, kind="tufted")[0]
    np.testing.assert_allclose(e1[1:], e0[1:], rtol=1e-2)
    np.testing.assert_allclose(e2[1:], e1[1:], rtol=1e-6)


def test_spectrum_in_one_call_equals_laplacian_then_eigsh(mesh, pencil):
    W, M = pencil
    e1, v1, _ = sp.eigsh(W, M, 30)
    e2, v2, info = sp.spectrum(*mesh, k=30)
    np.testing.assert_allclose(e1, e2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(info["mass"], M.diagonal())
    assert info["curvature"].shape == (W.shape[0],)
    assert set(info["solver"]) >= {"method", "max_residual", "timings"}


def test_point_cloud_spectrum(mesh):
    V, _ = mesh
    evals, evecs, info = sp.spectrum(V, None, k=20, kind="mflo", neighbours=15)
    assert evals.shape == (20,) and evecs.shape == (V.shape[0], 20)
    assert np.all(np.diff(evals) >= -1e-12)
    W, M = sp.laplacian(V, kind="mflo", neighbours=15)
    np.testing.assert_allclose(sp.eigsh(W, M, 20)[0], evals, rtol=1e-9, atol=1e-9)


def test_hks_is_the_heat_kernel_formula(mesh):
    evals, evecs, info = sp.spectrum(*mesh, k=30)
    t = np.geomspace(0.01, 1.0, 7)
    H = sp.hks(evals, evecs, info["mass"], times={"kind": "log-spaced", "t_min": 0.01, "t_max": 1.0}, samples=7)
    expect = (evecs**2) @ np.exp(-np.outer(evals, t))
    np.testing.assert_allclose(H, expect, rtol=1e-10, atol=1e-14)
    # With the curvature: the shift S(x) is added to every column.
    Hs = sp.hks(evals, evecs, info["mass"], info["curvature"],
                times={"kind": "log-spaced", "t_min": 0.01, "t_max": 1.0}, samples=7)
    S = Hs - H
    np.testing.assert_allclose(S, S[:, :1].repeat(7, axis=1), atol=1e-12)
    assert np.ptp(S[:, 0]) > 0


def test_wks_iwks_sihks_gps_shapedna_shapes(mesh):
    evals, evecs, info = sp.spectrum(*mesh, k=30)
    n = evecs.shape[0]
    assert sp.wks(evals, evecs, info["mass"]).shape == (n, 100)
    assert sp.iwks(evals, evecs, info["mass"]).shape[0] == n
    assert sp.sihks(evals, evecs, info["mass"]).shape[0] == n
    assert sp.gps(evals, evecs, info["mass"]).shape[0] == n
    assert sp.shapedna(evals, evecs, info["mass"]).shape[0] == 1


def numpy_fisher_vector(X, g):
    """Fisher Vector with power + L2 normalisation, written from the formulas."""
    w, mu, var = g.weights, g.means, g.variances
    logp = -0.5 * (((X[:, None, :] - mu[None]) ** 2) / var[None] + np.log(2 * np.pi * var[None])).sum(-1)
    logp += np.log(w)[None]
    gamma = np.exp(logp - logp.max(1, keepdims=True))
    gamma /= gamma.sum(1, keepdims=True)
    T = X.shape[0]
    diff = (X[:, None, :] - mu[None]) / np.sqrt(var[None])
    u = (gamma[:, :, None] * diff).sum(0) / (T * np.sqrt(w)[:, None])
    v = (gamma[:, :, None] * (diff**2 - 1)).sum(0) / (T * np.sqrt(2 * w)[:, None])
    z = np.concatenate([u.ravel(), v.ravel()])
    z = np.sign(z) * np.sqrt(np.abs(z))
    return z / np.linalg.norm(z)


def test_gmm_and_fisher_vector_against_numpy():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(0, 1, (300, 3)), rng.normal(4, 0.5, (300, 3))])
    g = sp.fit_gmm(X, 2, seed=1)
    assert g.means.shape == (2, 3) and g.weights.sum() == pytest.approx(1.0)
    assert sorted(np.round(g.means[:, 0]).tolist()) == [0.0, 4.0]
    Y = rng.normal(2, 2, (50, 3))
    np.testing.assert_allclose(sp.fisher_vector(Y, g), numpy_fisher_vector(Y, g), rtol=1e-9, atol=1e-12)
    assert sp.super_vector(Y, g).shape == (2 * 4,)


def test_distances():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(30, 5))
    np.testing.assert_allclose(sp.distance(X), cdist(X, X), atol=1e-12)
    # EMR: d_ij = 1 - F_ij / max_k F_ik, so every row's best match is at distance 0.
    D = sp.emr(X, anchors=8)
    assert D.shape == (30, 30) and np.all(D >= -1e-12)
    np.testing.assert_allclose(D.min(axis=1), 0, atol=1e-12)


def cli():
    for p in (os.environ.get("SHAPEPRINT_BIN"), REPO / "target/release/shapeprint", REPO / "target/debug/shapeprint"):
        if p and Path(p).is_file():
            return str(p)
    return None


def test_scores_equal_the_cli_on_the_bundled_example(tmp_path):
    exe = cli()
    if exe is None:
        pytest.skip("no shapeprint binary (build it with cargo, or set SHAPEPRINT_BIN): the CLI comparison is skipped")
    ex = REPO / "examples/score"
    out = tmp_path / "cli"
    subprocess.run([exe, "score", "--classes", str(ex / "classes.cla"), "--order", "id",
                    "--resamples", "10", "--flips", "10", "--out", str(out),
                    str(ex / "method-a.txt"), str(ex / "method-c.npy")],
                   check=True, capture_output=True)
    import csv
    rows = {r["method"]: r for r in csv.DictReader(open(out / "scores.csv"))}
    for name, D in (("method-a", np.loadtxt(ex / "method-a.txt")), ("method-c", np.load(ex / "method-c.npy"))):
        got = sp.score(D, ex / "classes.cla", order="id")
        for key in ("NN", "FT", "ST", "E", "DCG", "mAP"):
            assert got["scores"][key] == pytest.approx(float(rows[name][key]), abs=1e-12), (name, key)


def test_score_with_labels_hand_computed():
    # Two classes of 3; a perfect matrix has NN = FT = ST = 1 and mAP = 1.
    labels = ["a", "a", "a", "b", "b", "b"]
    pos = np.array([0, 0.1, 0.2, 5, 5.1, 5.2])
    r = sp.score(np.abs(pos[:, None] - pos[None]), labels)
    assert r["scores"]["NN"] == 1.0 and r["scores"]["mAP"] == pytest.approx(1.0)
    assert [c["class"] for c in r["per_class"]] == ["a", "b"]
    assert len(r["precision"]) == len(r["recall"]) == 20


@pytest.mark.parametrize("call, message", [
    (lambda m: sp.laplacian(m[0].astype(complex), m[1]), "real numeric"),
    (lambda m: sp.laplacian(m[0], m[1].astype(float)), "integer"),
    (lambda m: sp.laplacian(m[0][:, :2], m[1]), "(n, 3)"),
    (lambda m: sp.laplacian(np.where(np.arange(m[0].size).reshape(m[0].shape) == 5, np.nan, m[0]), m[1]), "NaN"),
    (lambda m: sp.laplacian(m[0], m[1] + m[0].shape[0]), "vertex indices"),
    (lambda m: sp.laplacian(m[0], m[1], kind="nope"), "kind"),
    (lambda m: sp.laplacian(m[0], kind="klbo"), "needs a triangle mesh"),
    (lambda m: sp.laplacian(m[0], m[1], neighbourz=3), "unknown option"),
    (lambda m: sp.spectrum(m[0], m[1], k=m[0].shape[0]), "k <"),
    (lambda m: sp.eigsh(sps.random(5, 6, density=0.5), np.ones(5), 2), "square"),
    (lambda m: sp.eigsh(sps.eye(5), -np.ones(5), 2), "> 0"),
    (lambda m: sp.eigsh(sps.csc_matrix(np.triu(np.ones((5, 5)))), np.ones(5), 2), "symmetric"),
    (lambda m: sp.eigsh(sps.eye(5), np.ones(5), 0), "positive integer"),
    (lambda m: sp.score(np.ones((3, 4)), ["a"] * 3), "square"),
    (lambda m: sp.score(np.zeros((3, 3)), ["a"] * 2), "labels"),
])
def test_bad_inputs_raise_value_error(mesh, call, message):
    with pytest.raises(ValueError, match=None) as e:
        call(mesh)
    assert message in str(e.value), str(e.value)


def test_path_graph_closed_form():
    # Path graph Laplacian on n nodes: eigenvalues 2 - 2cos(pi j / n). Shifted by -0.5 the
    # pencil is indefinite: refused, unless asked for (then the closed form's, shifted).
    n = 3000
    main = np.r_[1.0, 2.0 * np.ones(n - 2), 1.0]
    L = sps.diags([main, -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1]).tocsc()
    j = np.arange(12)
    exact = 2 - 2 * np.cos(np.pi * j / n)
    got = sp.eigsh(L, np.ones(n), 12)[0]
    np.testing.assert_allclose(got[1:], exact[1:], rtol=1e-8)
    assert abs(got[0]) < 1e-12
    with pytest.raises(ValueError, match="not symmetric positive semi-definite"):
        sp.eigsh(L - 0.5 * sps.eye(n), np.ones(n), 12)
    shifted = sp.eigsh(L - 0.5 * sps.eye(n), np.ones(n), 12, allow_indefinite=True)[0]
    np.testing.assert_allclose(shifted, exact - 0.5, rtol=1e-8)


def test_a_diagonal_pencil_is_solved_in_closed_form():
    n = 8000
    w = np.arange(n, dtype=float)[::-1] / 100
    m = 1.0 + (np.arange(n) % 3)
    evals, evecs, info = sp.eigsh(sps.diags(w), m, 10)
    order = np.argsort(w / m, kind="stable")[:10]
    np.testing.assert_array_equal(evals, (w / m)[order])
    assert info["method"] == "Diagonal"


def test_the_gil_is_released_during_a_spectrum():
    V, F = bumpy_torus(160, 80)  # 12.8K vertices: a spectrum takes a while
    window = {}

    def work():
        window["start"] = time.perf_counter()
        sp.spectrum(V, F, k=100)
        window["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())  # Python bytecode: needs the GIL
        time.sleep(0.001)
    t.join()
    inside = [x for x in ticks if window["start"] + 0.01 < x < window["end"] - 0.01]
    span = window["end"] - window["start"]
    # Holding the GIL through the call would leave this thread no tick inside the window.
    assert span > 0.05, span
    assert len(inside) >= 0.3 * span / 0.0011, (len(inside), span)


def test_read_shape_and_cla():
    V, F = sp.read_off(REPO / "tests/fixtures/shapes/tetra.off")
    assert V.shape == (4, 3) and F.shape == (4, 3) and F.dtype == np.int64
    P, none = sp.read_shape(REPO / "tests/fixtures/shapes/points.off")
    assert none is None and P.shape[1] == 3
    c = sp.read_cla(REPO / "examples/score/classes.cla")
    assert c["n_models"] == sum(len(k["models"]) for k in c["classes"])
    with pytest.raises(ValueError, match="nope"):
        sp.read_shape(REPO / "nope.off")


def test_run_returns_the_scores_table(tmp_path):
    exp = tmp_path / "small.toml"
    exp.write_text(
        '[experiment]\nname = "py"\n[dataset]\nbuiltin = "creatures-small"\n'
        '[operator]\nk = 20\n[descriptor]\nkind = ["hks", "wks"]\n'
        '[dictionary]\nsize = 4\ntraining = { models = 12, max_points_per_model = 60 }\n'
        '[encoding]\nkind = "fisher"\n[distance]\nkind = "euclidean"\n')
    rows = sp.run(exp, cache=tmp_path / "cache", out=tmp_path / "out")
    assert [r["descriptor.kind"] for r in rows] == ["hks", "wks"]
    assert all(0 <= r["mAP"] <= 1 for r in rows)
    assert (tmp_path / "out/summary.md").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text("[experiment]\nname = 3\n")
    with pytest.raises(ValueError, match="bad.toml"):
        sp.run(bad, cache=tmp_path / "cache")
