"""shapeprint for Python: spectral non-rigid 3D shape retrieval on NumPy arrays.

The functions take and return NumPy arrays (float64; C or Fortran order) and SciPy
sparse matrices. Their options and defaults are those of the shapeprint CLI and of the
experiment files (docs/experiments.md, docs/descriptors.md): an option ``name=value``
here is the key ``name = value`` of the corresponding TOML table. Bad input raises
``ValueError`` saying what was expected; the computation runs without the GIL, so
threads calling these functions run in parallel.

Pipeline, as in the thesis and ``shapeprint run``::

    V, F = shapeprint.read_shape("T0.off")
    evals, evecs, info = shapeprint.spectrum(V, F, k=300)          # LBO at unit area
    D = shapeprint.wks(evals, evecs, info["mass"], info["curvature"])
    gmm = shapeprint.fit_gmm(np.vstack(training_descriptors), 38)
    X = np.stack([shapeprint.fisher_vector(d, gmm) for d in descriptors])
    scores = shapeprint.score(shapeprint.emr(X), classes)
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Union

import numpy as np
import scipy.sparse as sp

from . import _shapeprint as _sp

__version__ = _sp.__version__

__all__ = [
    "laplacian",
    "eigsh",
    "spectrum",
    "descriptor",
    "hks",
    "sihks",
    "wks",
    "iwks",
    "gps",
    "shapedna",
    "Gmm",
    "fit_gmm",
    "fisher_vector",
    "super_vector",
    "distance",
    "emr",
    "score",
    "read_shape",
    "read_off",
    "read_obj",
    "read_ply",
    "read_cla",
    "run",
]

MESH_KINDS = ("lbo", "klbo", "tufted")
CLOUD_KINDS = ("gl", "wgl", "mflo", "pcdl", "pbmht")


# ---------------------------------------------------------------- argument checks


def _real(name: str, a: Any, ndim: int, dtype=np.float64) -> np.ndarray:
    """``a`` as a ``dtype`` array of ``ndim`` dimensions, or ``ValueError``."""
    arr = np.asarray(a)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise ValueError(f"{name}: expected a real numeric array, got dtype {arr.dtype}")
    if np.issubdtype(dtype, np.integer) and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name}: expected an integer array of indices, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=dtype)
    if np.issubdtype(dtype, np.floating) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def _points(V: Any) -> np.ndarray:
    V = _real("V", V, 2)
    if V.shape[1] != 3 or V.shape[0] == 0:
        raise ValueError(f"V: expected an (n, 3) array of vertex coordinates, got shape {V.shape}")
    return V


def _faces(F: Any, n: int) -> Optional[np.ndarray]:
    if F is None:
        return None
    F = _real("F", F, 2, np.int64)
    if F.shape[1] != 3 or F.shape[0] == 0:
        raise ValueError(f"F: expected an (m, 3) array of triangle vertex indices, got shape {F.shape}")
    if F.min() < 0 or F.max() >= n:
        raise ValueError(f"F: vertex indices must be in 0..{n - 1}, found {F.min()}..{F.max()}")
    return F


def _operator_json(kind: Optional[str], has_faces: bool, opts: dict) -> str:
    kind = kind or ("lbo" if has_faces else "mflo")
    if kind not in MESH_KINDS + CLOUD_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(MESH_KINDS + CLOUD_KINDS)}, got {kind!r}")
    if kind in MESH_KINDS and not has_faces:
        raise ValueError(f"kind={kind!r} needs a triangle mesh: give F, or a point-cloud kind ({', '.join(CLOUD_KINDS)})")
    table: dict = {"kind": kind}
    for key in ("unit_area", "mass", "max_cotangent", "non_manifold", "curvature"):
        if key in opts:
            table[key] = opts.pop(key)
    lbo = {k: opts.pop(k) for k in list(opts) if k in ("intrinsic_delaunay", "mollify_factor")}
    if lbo:
        table["lbo"] = lbo
    if kind == "klbo":
        table["klbo"] = {k: opts.pop(k) for k in list(opts) if k in ("epsilon", "normalize", "min_weight")}
    elif kind in CLOUD_KINDS:
        table[kind] = dict(opts)
        opts.clear()
    if opts:
        raise ValueError(f"unknown option(s) for kind={kind!r}: {', '.join(sorted(opts))}")
    return json.dumps(table)


def _solver_json(seed: int, tol: Optional[float], opts: dict) -> str:
    table = dict(opts, seed=int(seed))
    if tol is not None:
        table["tol"] = float(tol)
    return json.dumps(table)


def _csc(W: Any, name: str = "W") -> sp.csc_matrix:
    if not sp.issparse(W):
        W = np.asarray(W)
        if W.ndim != 2:
            raise ValueError(f"{name}: expected a square matrix, got shape {W.shape}")
    W = sp.csc_matrix(W)
    if W.shape[0] != W.shape[1]:
        raise ValueError(f"{name}: expected a square matrix, got shape {W.shape}")
    if not (np.issubdtype(W.dtype, np.floating) or np.issubdtype(W.dtype, np.integer)):
        raise ValueError(f"{name}: expected a real matrix, got dtype {W.dtype}")
    W = W.astype(np.float64)
    W.sum_duplicates()
    W.sort_indices()
    if not np.all(np.isfinite(W.data)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return W


def _mass(M: Any, n: int) -> np.ndarray:
    if sp.issparse(M):
        if M.shape != (n, n):
            raise ValueError(f"M: expected an ({n}, {n}) diagonal matrix, got shape {M.shape}")
        off = sp.coo_matrix(M)
        if np.any((off.row != off.col) & (off.data != 0)):
            raise ValueError("M: expected a diagonal (lumped) mass matrix; it has off-diagonal entries")
        m = np.asarray(M.diagonal(), dtype=np.float64)
    else:
        m = np.asarray(M, dtype=np.float64)
        if m.ndim == 2:
            if m.shape != (n, n) or np.any(m - np.diag(np.diag(m))):
                raise ValueError(f"M: expected a diagonal ({n}, {n}) matrix or its {n} diagonal entries")
            m = np.diag(m).copy()
    if m.shape != (n,):
        raise ValueError(f"M: expected {n} diagonal entries, got shape {m.shape}")
    if not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise ValueError("M: every diagonal entry must be finite and > 0")
    return np.ascontiguousarray(m)


def _k(k: Any, n: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k: expected a positive integer, got {k!r}")
    if k >= n:
        raise ValueError(f"k = {k}: expected k < n = {n} (the number of rows)")
    return int(k)


# ---------------------------------------------------------------- operators and spectra


def laplacian(V, F=None, kind: Optional[str] = None, **opts):
    """Stiffness W and diagonal mass M of a Laplace operator, as SciPy CSC matrices.

    ``kind``: ``"lbo"`` (cotangent LBO, mixed Voronoi mass; default with ``F``),
    ``"klbo"`` (kinetic LBO), ``"tufted"`` (tufted Laplacian, for non-manifold meshes),
    or a point-cloud operator ``"gl"``, ``"wgl"``, ``"mflo"``
    (default without ``F``), ``"pcdl"``, ``"pbmht"``. Options are the ``[operator]``
    keys: ``unit_area`` (default True: a mesh is scaled to unit surface area first),
    ``mass``, ``max_cotangent``, ``non_manifold``, ``intrinsic_delaunay`` and
    ``mollify_factor`` (the ``lbo`` table); ``epsilon``/``normalize``/``min_weight`` for
    the KLBO; ``curvature`` (the cloud curvature's options); ``neighbours`` and the other keys of each point-cloud operator's table.
    The eigenproblem is W φ = λ M φ.
    """
    V = _points(V)
    F = _faces(F, V.shape[0])
    params = _operator_json(kind, F is not None, dict(opts))
    n, ptr, idx, val, mass, _area, _k1 = _sp._laplacian(V, F, params)
    W = sp.csc_matrix((val, idx, ptr), shape=(n, n))
    return W, sp.diags(mass, format="csc")


def _info(info_json: str) -> dict:
    return json.loads(info_json)


def eigsh(W, M, k: int, *, tol: Optional[float] = None, seed: int = 0, **opts):
    """The ``k`` smallest eigenpairs of W φ = λ M φ by spectrum slicing.

    ``W``: symmetric positive semi-definite (any SciPy sparse format or a dense array);
    ``M``: diagonal positive (a sparse diagonal matrix or its diagonal). Returns
    ``(evals, evecs, info)``: eigenvalues ascending, M-orthonormal eigenvectors as the
    columns of an (n, k) array, and the solver's report as a dict. ``tol`` is the relative
    residual every pair reaches (default 1e-10); other options are those of the solver
    (``slices``, ``block_size``, ...; docs/eigensolver.md). A pencil with an eigenvalue
    clearly below zero (W not positive semi-definite) raises ``ValueError`` unless
    ``allow_indefinite=True``.
    """
    W = _csc(W)
    n = W.shape[0]
    m = _mass(M, n)
    k = _k(k, n)
    asym = abs(W - W.T)
    scale = abs(W).max() if W.nnz else 0.0
    if asym.nnz and asym.max() > 1e-12 * max(scale, 1e-300):
        raise ValueError(f"W: expected a symmetric matrix (largest |W - W.T| is {asym.max():.3g})")
    evals, evecs, info = _sp._eigsh(
        n,
        W.indptr.astype(np.int64),
        W.indices.astype(np.int64),
        W.data,
        m,
        k,
        _solver_json(seed, tol, opts),
    )
    return evals, evecs, _info(info)


def spectrum(V, F=None, k: Optional[int] = None, kind: Optional[str] = None, *,
             tol: Optional[float] = None, seed: int = 0, **opts):
    """Operator and its ``k`` smallest eigenpairs in one call (no matrices in Python).

    ``k`` defaults to 300 on meshes and 100 on point clouds (the thesis's). Options as
    in :func:`laplacian`. Returns ``(evals, evecs, info)`` where ``info`` holds the
    solver's report (``info["solver"]``), the diagonal mass (``info["mass"]``) and the
    maximum principal curvature per vertex (``info["curvature"]``, for the curvature
    shift of the descriptors).
    """
    V = _points(V)
    F = _faces(F, V.shape[0])
    if k is None:
        k = 300 if F is not None else 100
    k = _k(k, V.shape[0])
    params = _operator_json(kind, F is not None, dict(opts))
    evals, evecs, info, mass, k1 = _sp._spectrum(V, F, params, k, _solver_json(seed, tol, {}))
    return evals, evecs, {"solver": _info(info), "mass": mass, "curvature": k1}


# ---------------------------------------------------------------- descriptors

_SIGNATURES = ("hks", "sihks", "wks", "iwks", "gps", "shapedna")


def descriptor(kind: str, evals, evecs, mass=None, curvature=None, *, shift=None,
               log_normalization=None, unit_mass: bool = True, **opts) -> np.ndarray:
    """A spectral descriptor: (n, D) per vertex, or (1, D) for ShapeDNA.

    ``mass``: the diagonal of M (default: ones). ``curvature``: the per-vertex maximum
    principal curvature k1 for the curvature shift S(x) (thesis eq. 4.1), added to every
    column as the CLI does; ``shift`` is a dict of the shift's options (``m``, ``mean``)
    or False, and the shift is applied exactly when ``curvature`` is given (giving
    ``shift`` without ``curvature`` is an error). ``log_normalization``: a dict of its
    options (docs/descriptors.md) or True. ``unit_mass``: rescale the spectrum to unit
    total mass first (default, as the pipeline). Other options are the descriptor's own
    (``samples``, ``variance``, ``energies``, ``times``, ...).
    """
    if kind not in _SIGNATURES:
        raise ValueError(f"kind: expected one of {', '.join(_SIGNATURES)}, got {kind!r}")
    evals = _real("evals", evals, 1)
    evecs = _real("evecs", evecs, 2)
    if evecs.shape[1] != evals.shape[0]:
        raise ValueError(f"evecs: expected {evals.shape[0]} columns (one per eigenvalue), got shape {evecs.shape}")
    n = evecs.shape[0]
    mass = np.ones(n) if mass is None else _real("mass", mass, 1)
    if mass.shape != (n,):
        raise ValueError(f"mass: expected {n} entries (one per row of evecs), got {mass.shape}")
    if curvature is not None:
        curvature = _real("curvature", curvature, 1)
        if curvature.shape != (n,):
            raise ValueError(f"curvature: expected {n} entries, got {curvature.shape}")
    if shift is not None and shift is not False and curvature is None:
        raise ValueError("shift: the curvature shift needs curvature= (k1 per vertex)")
    shift_table = dict(shift) if isinstance(shift, dict) else {}
    shift_table["enabled"] = curvature is not None and shift is not False
    table = {"signature": dict(opts, kind=kind), "shift": shift_table, "unit_mass": bool(unit_mass)}
    if log_normalization:
        ln = dict(log_normalization) if isinstance(log_normalization, dict) else {}
        table["log_normalization"] = dict(ln, enabled=True)
    return _sp._descriptor(evals, evecs, mass, curvature, json.dumps(table))


def hks(evals, evecs, mass=None, curvature=None, **opts) -> np.ndarray:
    """Heat Kernel Signature (thesis 4.2.1); see :func:`descriptor`."""
    return descriptor("hks", evals, evecs, mass, curvature, **opts)


def sihks(evals, evecs, mass=None, curvature=None, **opts) -> np.ndarray:
    """Scale-invariant HKS; see :func:`descriptor`."""
    return descriptor("sihks", evals, evecs, mass, curvature, **opts)


def wks(evals, evecs, mass=None, curvature=None, **opts) -> np.ndarray:
    """Wave Kernel Signature; see :func:`descriptor`."""
    return descriptor("wks", evals, evecs, mass, curvature, **opts)


def iwks(evals, evecs, mass=None, curvature=None, **opts) -> np.ndarray:
    """Improved WKS (thesis ch. 4); see :func:`descriptor`."""
    return descriptor("iwks", evals, evecs, mass, curvature, **opts)


def gps(evals, evecs, mass=None, curvature=None, **opts) -> np.ndarray:
    """Global Point Signature; see :func:`descriptor`."""
    return descriptor("gps", evals, evecs, mass, curvature, **opts)


def shapedna(evals, evecs, mass=None, **opts) -> np.ndarray:
    """ShapeDNA (normalised eigenvalues, one row); see :func:`descriptor`."""
    return descriptor("shapedna", evals, evecs, mass, None, **opts)


# ---------------------------------------------------------------- dictionaries, encodings, distances


@dataclass
class Gmm:
    """A diagonal Gaussian mixture: K weights, K × D means and variances."""

    weights: np.ndarray
    means: np.ndarray
    variances: np.ndarray
    info: dict = field(default_factory=dict)


def _weights(name: str, w, n: int) -> Optional[np.ndarray]:
    if w is None:
        return None
    w = _real(name, w, 1)
    if w.shape != (n,):
        raise ValueError(f"{name}: expected {n} entries (one per row), got {w.shape}")
    return w


def fit_gmm(X, components: int = 38, *, weights=None, seed: int = 0, **opts) -> Gmm:
    """Fit a diagonal GMM to the rows of ``X`` by EM from a k-means start (thesis
    4.2.2: K = 38). Options: ``max_iter``, ``tol``, ``variance_floor``,
    ``kmeans_max_iter``, ``kmeans_tol``; ``weights`` per row."""
    X = _real("X", X, 2)
    w = _weights("weights", weights, X.shape[0])
    table = dict(opts, components=int(components))
    wk, means, variances, info = _sp._fit_gmm(X, w, json.dumps(table), int(seed))
    return Gmm(wk, means, variances, json.loads(info))


def _encode(kind: str, X, gmm: Gmm, weights, opts: dict) -> np.ndarray:
    if not isinstance(gmm, Gmm):
        raise ValueError("gmm: expected a shapeprint.Gmm (from fit_gmm, or built from weights, means, variances)")
    X = _real("X", X, 2)
    w = _weights("weights", weights, X.shape[0])
    means = _real("gmm.means", gmm.means, 2)
    if X.shape[1] != means.shape[1]:
        raise ValueError(f"X: expected {means.shape[1]} columns (the GMM's dimension), got {X.shape[1]}")
    return _sp._encode(X, _real("gmm.weights", gmm.weights, 1), means,
                       _real("gmm.variances", gmm.variances, 2), w, json.dumps(dict(opts, kind=kind)))


def fisher_vector(X, gmm: Gmm, *, weights=None, **opts) -> np.ndarray:
    """Fisher Vector of the rows of ``X`` (2·K·D), with power + L2 normalisation by
    default (``normalise = {"power": .., "l2": ..}``, ``posterior``)."""
    return _encode("fisher", X, gmm, weights, opts)


def super_vector(X, gmm: Gmm, *, weights=None, **opts) -> np.ndarray:
    """Super Vector of the rows of ``X`` (K·(D+1)); options ``s``, ``scaling``,
    ``posterior``, ``normalise``."""
    return _encode("super-vector", X, gmm, weights, opts)


def distance(X, kind: str = "euclidean", **opts) -> np.ndarray:
    """N × N dissimilarities of the rows of ``X``: ``"euclidean"``, ``"pca-euclidean"``,
    ``"manifold-ranking"`` or ``"emr"``, with their ``[distance]`` options."""
    X = _real("X", X, 2)
    return _sp._dissimilarities(X, json.dumps(dict(opts, kind=kind)))


def emr(X, **opts) -> np.ndarray:
    """Efficient Manifold Ranking dissimilarities of the rows of ``X`` (options
    ``anchors``, ``neighbours``, ``alpha``, ``seed``)."""
    return distance(X, "emr", **opts)


# ---------------------------------------------------------------- retrieval scores


def read_cla(path) -> dict:
    """A PSB class file: ``{"n_models": N, "classes": [{"name", "parent", "models"}]}``."""
    return json.loads(_sp._read_cla(os.fspath(path)))


def _assignment(classes, n: int, order: str):
    """(row_class, class_names, row_model) of n matrix rows."""
    if isinstance(classes, (str, os.PathLike)):
        classes = read_cla(classes)
    if isinstance(classes, dict):
        if order not in ("id", "cla"):
            raise ValueError(f"order: expected 'id' or 'cla', got {order!r}")
        names = [c["name"] for c in classes["classes"]]
        listed = [(ci, m) for ci, c in enumerate(classes["classes"]) for m in c["models"]]
        if len(listed) != n:
            raise ValueError(f"classes: the class file lists {len(listed)} models, D has {n} rows")
        if order == "cla":
            return [ci for ci, _ in listed], names, [m for _, m in listed]
        row_class = [None] * n
        for ci, m in listed:
            if m >= n:
                raise ValueError(f"classes: model id {m} is not a row of D (order='id' puts model r in row r, 0 <= r < {n})")
            row_class[m] = ci
        return row_class, names, list(range(n))
    labels = [str(c) for c in classes]
    if len(labels) != n:
        raise ValueError(f"classes: expected {n} labels (one per row of D), got {len(labels)}")
    names = list(dict.fromkeys(labels))
    index = {c: i for i, c in enumerate(names)}
    return [index[c] for c in labels], names, list(range(n))


def score(D, classes, order: str = "id") -> dict:
    """Retrieval scores of an N × N dissimilarity matrix (psbTable's definitions).

    ``classes``: one label per row, a PSB ``.cla`` path, or :func:`read_cla`'s dict
    (``order="id"``: row r is model id r, the SHREC convention; ``"cla"``: row k is the
    k-th listed model, psbTable's). Returns a dict: ``scores`` (NN, FT, ST, E, DCG, mAP
    over the psbTable query set: classes of more than 2 models), ``all_queries``,
    ``recall`` and ``precision`` (mean PR curve), ``per_class`` and ``per_query`` (lists
    of dicts: ``pandas.DataFrame(result["per_class"])``).
    """
    D = _real("D", D, 2)
    if D.shape[0] != D.shape[1]:
        raise ValueError(f"D: expected a square matrix, got shape {D.shape}")
    row_class, names, row_model = _assignment(classes, D.shape[0], order)
    return json.loads(_sp._score(D, row_class, names, row_model))


# ---------------------------------------------------------------- files and experiments


def read_shape(path):
    """Read an OFF, OBJ or PLY file: ``(V, F)`` for a triangle mesh, ``(V, None)`` for a
    point cloud (a vertex-only file)."""
    return _sp._read_shape(os.fspath(path))


read_off = read_shape
read_obj = read_shape
read_ply = read_shape


def run(experiment, *, data_root=None, cache=None, out=None, jobs: Optional[int] = None) -> list:
    """Run a TOML experiment (as ``shapeprint run``) and return its ``scores.csv`` rows as
    dicts (numbers as floats). ``cache`` defaults to ``SHAPEPRINT_CACHE`` or ``./cache``;
    ``out`` (the report folder) to a temporary folder that is removed afterwards.
    Raises ``ValueError`` for an invalid experiment or a failed shape."""
    cache = cache or os.environ.get("SHAPEPRINT_CACHE", "cache")
    with tempfile.TemporaryDirectory() as tmp:
        folder = out or tmp
        failures = json.loads(_sp._run(os.fspath(experiment),
                                       None if data_root is None else os.fspath(data_root),
                                       os.fspath(cache), os.fspath(folder), jobs))
        if failures:
            raise ValueError("; ".join(failures))
        with open(os.path.join(folder, "scores.csv"), newline="") as f:
            return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _number(v: str):
    try:
        return float(v)
    except ValueError:
        return v
