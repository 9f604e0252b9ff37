//! The compiled half of the `shapeprint` Python package: thin wrappers over the library
//! that take and return NumPy arrays. Arguments arrive already checked and converted by
//! the Python half (`shapeprint/__init__.py`: dtypes, shapes, SciPy sparse matrices);
//! what only the library can check (a mesh's indices, a solver's options) comes back
//! as `ValueError` with the library's message. Options travel as JSON text and are read
//! by the same serde definitions as the experiment files, so every option and default is
//! the CLI's. Each function copies its inputs into Rust values, then releases the GIL
//! for the computation.

use faer::Mat;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use shapeprint::dictionary::DictionaryModel;
use shapeprint::distance::{Distance, DistanceParams};
use shapeprint::encoding::{Encoding, EncodingParams};
use shapeprint::eval::matrix::Dissimilarity;
use shapeprint::eval::metrics::{self, Average};
use shapeprint::experiment::retrieval::operator::{
    OperatorParams, OperatorValue, build, build_on_points,
};
use shapeprint::shape::classes::Assignment;
use shapeprint::shape::{Mesh, Shape};
use shapeprint::spectrum::{EigenOptions, Spectrum, smallest_eigenpairs};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn from_json<T: serde::de::DeserializeOwned>(what: &str, json: &str) -> PyResult<T> {
    serde_json::from_str(json).map_err(|e| value_err(format!("{what}: {e}")))
}

fn to_json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(value_err)
}

/// An n × d float64 array as row tuples of 3 (points) or a faer matrix.
fn points_of(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 3]>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(value_err(format!(
            "expected an (n, 3) array, got {:?}",
            a.shape()
        )));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

fn faces_of(a: &PyReadonlyArray2<'_, i64>, n: usize) -> PyResult<Vec<[usize; 3]>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(value_err(format!(
            "F: expected an (m, 3) array, got {:?}",
            a.shape()
        )));
    }
    v.rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            let mut f = [0usize; 3];
            for (k, x) in r.iter().enumerate() {
                if *x < 0 || *x as usize >= n {
                    return Err(value_err(format!(
                        "F[{i}, {k}] = {x} is not a vertex index (0 <= index < {n})"
                    )));
                }
                f[k] = *x as usize;
            }
            Ok(f)
        })
        .collect()
}

fn mat_of(a: &PyReadonlyArray2<'_, f64>) -> Mat<f64> {
    let v = a.as_array();
    Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

fn array2<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (r, c) = (m.nrows(), m.ncols());
    let flat: Vec<f64> = (0..r * c).map(|k| m[(k / c, k % c)]).collect();
    flat.into_pyarray(py).reshape([r, c])
}

/// A CSC matrix as (indptr, indices, data).
type Csc = (Vec<i64>, Vec<i64>, Vec<f64>);

fn csc_parts(w: &SparseColMat<usize, f64>) -> Csc {
    let s = w.symbolic();
    let ptr = s.col_ptr().iter().map(|&p| p as i64).collect();
    let idx = s.row_idx().iter().map(|&r| r as i64).collect();
    (ptr, idx, w.val().to_vec())
}

fn csc_matrix(
    n: usize,
    ptr: &[i64],
    idx: &[i64],
    val: &[f64],
) -> PyResult<SparseColMat<usize, f64>> {
    let to_usize = |v: &[i64], what: &str| -> PyResult<Vec<usize>> {
        v.iter()
            .map(|&x| usize::try_from(x).map_err(|_| value_err(format!("W: negative {what} {x}"))))
            .collect()
    };
    let sym = SymbolicSparseColMat::new_checked(
        n,
        n,
        to_usize(ptr, "indptr")?,
        None,
        to_usize(idx, "index")?,
    );
    Ok(SparseColMat::new(sym, val.to_vec()))
}

/// Build the operator of a mesh (faces given) or a point cloud; what the library refuses
/// comes back as `ValueError` with its message.
fn operator_of(
    points: Vec<[f64; 3]>,
    faces: Option<Vec<[usize; 3]>>,
    params: &OperatorParams,
) -> PyResult<OperatorValue> {
    match faces {
        Some(faces) => {
            let n = points.len();
            let v = build(
                &Mesh {
                    vertices: points,
                    faces,
                },
                params,
            )
            .map_err(value_err)?;
            if v.operator.mass.len() != n {
                return Err(value_err(format!(
                    "the mesh has {} vertices that no face uses (or that its clean-up removed): the operator has {} rows, not {n}; remove them first",
                    n - v.operator.mass.len(),
                    v.operator.mass.len()
                )));
            }
            Ok(v)
        }
        None if params.kind.on_points() => build_on_points(&points, params).map_err(value_err),
        None => Err(value_err(format!(
            "kind {:?} needs a triangle mesh: give F, or use a point-cloud operator (gl, wgl, mflo, pcdl, pbmht)",
            params.kind
        ))),
    }
}

type LaplacianOut<'py> = (
    usize,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// (n, indptr, indices, data, mass, area, k1) of the operator `params_json` names.
#[pyfunction]
#[pyo3(signature = (points, faces, params_json))]
fn _laplacian<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    faces: Option<PyReadonlyArray2<'py, i64>>,
    params_json: &str,
) -> PyResult<LaplacianOut<'py>> {
    let params: OperatorParams = from_json("operator options", params_json)?;
    let pts = points_of(&points)?;
    let f = faces.map(|f| faces_of(&f, pts.len())).transpose()?;
    let v = py.detach(|| operator_of(pts, f, &params))?;
    let (ptr, idx, val) = csc_parts(&v.operator.stiffness);
    Ok((
        v.operator.mass.len(),
        ptr.into_pyarray(py),
        idx.into_pyarray(py),
        val.into_pyarray(py),
        v.operator.mass.into_pyarray(py),
        v.area.into_pyarray(py),
        v.k1.into_pyarray(py),
    ))
}

type EigshOut<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, String);

fn spectrum_out<'py>(py: Python<'py>, s: Spectrum, info: String) -> PyResult<EigshOut<'py>> {
    Ok((s.values.into_pyarray(py), array2(py, &s.vectors)?, info))
}

/// The k smallest eigenpairs of W φ = λ M φ, W given as CSC parts.
#[pyfunction]
#[pyo3(signature = (n, indptr, indices, data, mass, k, options_json))]
#[allow(clippy::too_many_arguments)]
fn _eigsh<'py>(
    py: Python<'py>,
    n: usize,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    data: PyReadonlyArray1<'py, f64>,
    mass: PyReadonlyArray1<'py, f64>,
    k: usize,
    options_json: &str,
) -> PyResult<EigshOut<'py>> {
    let options: EigenOptions = from_json("solver options", options_json)?;
    let w = csc_matrix(
        n,
        indptr.as_slice().map_err(value_err)?,
        indices.as_slice().map_err(value_err)?,
        data.as_slice().map_err(value_err)?,
    )?;
    let m = mass.as_slice().map_err(value_err)?.to_vec();
    let (s, info) = py
        .detach(|| smallest_eigenpairs(&w, &m, k, &options))
        .map_err(value_err)?;
    spectrum_out(py, s, to_json(&info)?)
}

type SpectrumOut<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    String,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// Operator and eigenpairs in one call: (evals, evecs, info, mass, k1).
#[pyfunction]
#[pyo3(signature = (points, faces, params_json, k, options_json))]
fn _spectrum<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    faces: Option<PyReadonlyArray2<'py, i64>>,
    params_json: &str,
    k: usize,
    options_json: &str,
) -> PyResult<SpectrumOut<'py>> {
    let params: OperatorParams = from_json("operator options", params_json)?;
    let options: EigenOptions = from_json("solver options", options_json)?;
    let pts = points_of(&points)?;
    let f = faces.map(|f| faces_of(&f, pts.len())).transpose()?;
    let (v, s, info) = py.detach(|| -> PyResult<_> {
        let v = operator_of(pts, f, &params)?;
        let (s, info) = smallest_eigenpairs(&v.operator.stiffness, &v.operator.mass, k, &options)
            .map_err(value_err)?;
        Ok((v, s, info))
    })?;
    let (vals, vecs, info) = spectrum_out(py, s, to_json(&info)?)?;
    Ok((
        vals,
        vecs,
        info,
        v.operator.mass.into_pyarray(py),
        v.k1.into_pyarray(py),
    ))
}

/// A per-vertex (or per-shape) descriptor matrix from a spectrum.
#[pyfunction]
#[pyo3(signature = (evals, evecs, mass, curvature, params_json))]
fn _descriptor<'py>(
    py: Python<'py>,
    evals: PyReadonlyArray1<'py, f64>,
    evecs: PyReadonlyArray2<'py, f64>,
    mass: PyReadonlyArray1<'py, f64>,
    curvature: Option<PyReadonlyArray1<'py, f64>>,
    params_json: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let params: shapeprint::descriptor::DescriptorParams =
        from_json("descriptor options", params_json)?;
    let spectrum = Spectrum {
        values: evals.as_slice().map_err(value_err)?.to_vec(),
        vectors: mat_of(&evecs),
    };
    let m = mass.as_slice().map_err(value_err)?.to_vec();
    let k1 = curvature
        .map(|c| c.as_slice().map(<[f64]>::to_vec))
        .transpose()
        .map_err(value_err)?;
    let out = py
        .detach(|| params.compute(&spectrum, k1.as_deref(), &m))
        .map_err(value_err)?;
    array2(py, &out)
}

type GmmOut<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    String,
);

/// A diagonal GMM fitted to the rows of `x` (EM from k-means, seeded).
#[pyfunction]
#[pyo3(signature = (x, weights, params_json, seed))]
fn _fit_gmm<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    weights: Option<PyReadonlyArray1<'py, f64>>,
    params_json: &str,
    seed: u64,
) -> PyResult<GmmOut<'py>> {
    let params: shapeprint::dictionary::GmmParams = from_json("GMM options", params_json)?;
    let data = mat_of(&x);
    let w = weights
        .map(|w| w.as_slice().map(<[f64]>::to_vec))
        .transpose()
        .map_err(value_err)?;
    let model = py
        .detach(|| shapeprint::dictionary::gmm::fit(data.as_ref(), w.as_deref(), &params, seed))
        .map_err(value_err)?;
    let info = to_json(&model.info)?;
    Ok((
        model.weights.clone().into_pyarray(py),
        array2(py, &model.means)?,
        array2(py, &model.variances)?,
        info,
    ))
}

/// Encode the rows of `x` against a GMM given by its parts (`params_json`: an encoding
/// table with its `kind`, `fisher` or `super-vector`).
#[pyfunction]
#[pyo3(signature = (x, weights, means, variances, point_weights, params_json))]
fn _encode<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    weights: PyReadonlyArray1<'py, f64>,
    means: PyReadonlyArray2<'py, f64>,
    variances: PyReadonlyArray2<'py, f64>,
    point_weights: Option<PyReadonlyArray1<'py, f64>>,
    params_json: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let params: EncodingParams = from_json("encoding options", params_json)?;
    params.validate().map_err(value_err)?;
    let model = DictionaryModel::Gmm(
        shapeprint::dictionary::gmm::GmmModel::from_parts(
            weights.as_slice().map_err(value_err)?.to_vec(),
            mat_of(&means),
            mat_of(&variances),
        )
        .map_err(value_err)?,
    );
    let data = mat_of(&x);
    let pw = point_weights
        .map(|w| w.as_slice().map(<[f64]>::to_vec))
        .transpose()
        .map_err(value_err)?;
    let v = py
        .detach(|| params.encode(&model, data.as_ref(), pw.as_deref()))
        .map_err(value_err)?;
    Ok(v.into_pyarray(py))
}

/// The N × N dissimilarities of the rows of `x` (`params_json`: a distance table with its `kind`).
#[pyfunction]
#[pyo3(signature = (x, params_json))]
fn _dissimilarities<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    params_json: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let params: DistanceParams = from_json("distance options", params_json)?;
    params.validate().map_err(value_err)?;
    let data = mat_of(&x);
    let d = py
        .detach(|| params.dissimilarities(data.as_ref()))
        .map_err(value_err)?;
    array2(py, &d)
}

/// Retrieval scores of a dissimilarity matrix: JSON with the psbTable means (NN, FT, ST,
/// E, DCG, mAP), the mean PR curve, and the per-class table.
#[pyfunction]
#[pyo3(signature = (d, row_class, class_names, row_model))]
fn _score(
    py: Python<'_>,
    d: PyReadonlyArray2<'_, f64>,
    row_class: Vec<usize>,
    class_names: Vec<String>,
    row_model: Vec<u64>,
) -> PyResult<String> {
    let v = d.as_array();
    let n = v.nrows();
    let flat: Vec<f64> = v.iter().copied().collect();
    let dis = Dissimilarity::new(n, flat)
        .ok_or_else(|| value_err("D: expected a square matrix of finite values"))?;
    let mut a = Assignment::from_rows(class_names, row_class).map_err(value_err)?;
    a.row_model = row_model;
    let json = py.detach(|| score_json(&dis, &a));
    to_json(&json)
}

fn score_json(d: &Dissimilarity, a: &Assignment) -> serde_json::Value {
    let ms = metrics::score_matrix(d, a);
    let psb = metrics::query_set(&ms, a, Average::Psb);
    let names = metrics::SCORE_NAMES;
    let table = |s: [f64; 6]| -> serde_json::Map<String, serde_json::Value> {
        names
            .iter()
            .zip(s)
            .map(|(n, v)| (n.to_string(), v.into()))
            .collect()
    };
    let classes: Vec<serde_json::Value> = metrics::per_class(&ms, a)
        .into_iter()
        .map(|c| {
            let mut row = table(c.scores);
            row.insert("class".into(), a.class_names[c.class].clone().into());
            row.insert("models".into(), c.models.into());
            row.insert("error".into(), c.error.into());
            serde_json::Value::Object(row)
        })
        .collect();
    let queries: Vec<serde_json::Value> = ms
        .queries
        .iter()
        .map(|q| {
            let mut row = table(q.values());
            row.insert("row".into(), q.row.into());
            row.insert("model".into(), a.row_model[q.row].into());
            row.insert(
                "class".into(),
                a.class_names[a.row_class[q.row]].clone().into(),
            );
            serde_json::Value::Object(row)
        })
        .collect();
    serde_json::json!({
        "scores": table(metrics::mean_scores(&ms, &psb)),
        "all_queries": table(metrics::average(&ms, a, Average::AllQueries)),
        "recall": (0..metrics::PR_LEVELS).map(metrics::recall_level).collect::<Vec<_>>(),
        "precision": metrics::mean_pr(&ms, &psb).map(|p| p.to_vec()),
        "per_class": classes,
        "per_query": queries,
    })
}

type ShapeOut<'py> = (Bound<'py, PyArray2<f64>>, Option<Bound<'py, PyArray2<i64>>>);

/// Read an OFF / OBJ / PLY file: (V, F) for a mesh, (V, None) for a point cloud.
#[pyfunction]
fn _read_shape<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<ShapeOut<'py>> {
    let shape = py
        .detach(|| shapeprint::shape::read_shape(&path))
        .map_err(value_err)?;
    let (v, f) = match shape {
        Shape::Mesh(m) => (m.vertices, Some(m.faces)),
        Shape::Cloud(c) => (c.points, None),
    };
    let n = v.len();
    let va = v
        .into_iter()
        .flatten()
        .collect::<Vec<f64>>()
        .into_pyarray(py)
        .reshape([n, 3])?;
    let fa = match f {
        None => None,
        Some(f) => {
            let m = f.len();
            let flat: Vec<i64> = f.into_iter().flatten().map(|i| i as i64).collect();
            Some(flat.into_pyarray(py).reshape([m, 3])?)
        }
    };
    Ok((va, fa))
}

/// A PSB class file as JSON: `{"n_models": N, "classes": [{"name", "parent", "models"}]}`.
#[pyfunction]
fn _read_cla(py: Python<'_>, path: std::path::PathBuf) -> PyResult<String> {
    let cf = py
        .detach(|| shapeprint::shape::classes::read_cla(&path))
        .map_err(value_err)?;
    let classes: Vec<serde_json::Value> = cf
        .classes
        .iter()
        .map(|c| serde_json::json!({"name": c.name, "parent": c.parent, "models": c.models}))
        .collect();
    to_json(&serde_json::json!({"n_models": cf.n_models, "classes": classes}))
}

/// Run a TOML experiment, writing its report to `out`; returns the failures as JSON.
#[pyfunction]
#[pyo3(signature = (path, data_root, cache, out, jobs))]
fn _run(
    py: Python<'_>,
    path: std::path::PathBuf,
    data_root: Option<std::path::PathBuf>,
    cache: std::path::PathBuf,
    out: std::path::PathBuf,
    jobs: Option<usize>,
) -> PyResult<String> {
    let opts = shapeprint::experiment::LoadOptions { data_root };
    let exp = shapeprint::experiment::load(&path, &opts).map_err(|errs| {
        value_err(
            errs.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("\n"),
        )
    })?;
    if let Some(m) = exp.missing.first() {
        return Err(value_err(m));
    }
    let run_opts = shapeprint::experiment::RunOptions {
        jobs,
        cache_dir: cache,
        out_dir: Some(out),
        ..Default::default()
    };
    let outcome = py
        .detach(|| shapeprint::experiment::run(&exp, &run_opts))
        .map_err(value_err)?;
    if let Some(why) = &outcome.stopped {
        return Err(value_err(why));
    }
    let failures: Vec<String> = outcome.failures.iter().map(|f| f.to_string()).collect();
    to_json(&failures)
}

#[pymodule]
fn _shapeprint(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_laplacian, m)?)?;
    m.add_function(wrap_pyfunction!(_eigsh, m)?)?;
    m.add_function(wrap_pyfunction!(_spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(_descriptor, m)?)?;
    m.add_function(wrap_pyfunction!(_fit_gmm, m)?)?;
    m.add_function(wrap_pyfunction!(_encode, m)?)?;
    m.add_function(wrap_pyfunction!(_dissimilarities, m)?)?;
    m.add_function(wrap_pyfunction!(_score, m)?)?;
    m.add_function(wrap_pyfunction!(_read_shape, m)?)?;
    m.add_function(wrap_pyfunction!(_read_cla, m)?)?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
