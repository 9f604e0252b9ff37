//! Dataset-level dictionaries (thesis 2.5.1–2.5.2, 4.2.2): k-means and diagonal-covariance
//! Gaussian mixtures fitted by EM, and the selection of their training descriptors.
//!
//! A dictionary is a *fit*: `fit(data, weights, seed) -> model`, data an `n × D` matrix with
//! one descriptor per row, weights optional per-row masses (e.g. vertex areas). Fits are
//! deterministic for a given seed and independent of the number of rayon threads (all
//! reductions run over fixed-size chunks in a fixed order).

pub mod gmm;
pub mod kmeans;
pub(crate) mod linalg;
pub mod training;

pub use gmm::{GmmInfo, GmmModel, GmmParams, Posterior};
pub use kmeans::{KMeansInfo, KMeansModel, KMeansParams};
pub use training::{TrainingModels, TrainingParams, TrainingSet, select_training};

use faer::MatRef;
use serde::{Deserialize, Serialize};

/// Errors of the dictionary fits and training-set selection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DictionaryError {
    /// A parameter is out of range; `field` names it.
    #[error("invalid dictionary parameter `{field}`: {reason}")]
    InvalidParam { field: &'static str, reason: String },
    /// The data matrix has no rows or no columns.
    #[error("empty training data ({rows} rows × {cols} columns)")]
    EmptyData { rows: usize, cols: usize },
    /// Fewer (weighted) points than clusters.
    #[error("{points} training points with positive weight for {k} clusters")]
    TooFewPoints { points: usize, k: usize },
    /// NaN or ±∞ in the data.
    #[error("non-finite descriptor value at row {row}, column {col}")]
    NonFinite { row: usize, col: usize },
    /// Weight vector of the wrong length.
    #[error("{len} weights for {rows} data rows")]
    WeightLength { len: usize, rows: usize },
    /// A weight that is negative or not finite, or all weights zero.
    #[error("weight at index {index} is {value}: weights must be finite, >= 0, not all zero")]
    BadWeight { index: usize, value: f64 },
    /// Training models with different descriptor dimensions.
    #[error("model {model} has {cols} descriptor columns, model 0 has {expected}")]
    DimensionMismatch {
        model: usize,
        cols: usize,
        expected: usize,
    },
    /// An explicit training list names a model that does not exist.
    #[error("training model index {index} out of range: {count} models available")]
    ModelIndex { index: usize, count: usize },
}

/// Which dictionary to fit, with its parameters; deserialises from
/// `{ kind = "gmm", components = 38, ... }` or `{ kind = "kmeans", k = 38, ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum DictionaryParams {
    /// k-means codebook (for VQ, kernel-codebook BoF, LLC).
    #[serde(rename = "kmeans")]
    KMeans(KMeansParams),
    /// Diagonal GMM (for Fisher and Super Vectors).
    #[serde(rename = "gmm")]
    Gmm(GmmParams),
}

impl Default for DictionaryParams {
    /// The thesis's dictionary: a 38-component diagonal GMM (4.2.2).
    fn default() -> Self {
        DictionaryParams::Gmm(GmmParams::default())
    }
}

/// A fitted dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DictionaryModel {
    KMeans(KMeansModel),
    Gmm(GmmModel),
}

impl DictionaryModel {
    /// Number of codewords / components.
    pub fn size(&self) -> usize {
        match self {
            DictionaryModel::KMeans(m) => m.centres.nrows(),
            DictionaryModel::Gmm(m) => m.means.nrows(),
        }
    }
    /// Descriptor dimension D.
    pub fn dim(&self) -> usize {
        match self {
            DictionaryModel::KMeans(m) => m.centres.ncols(),
            DictionaryModel::Gmm(m) => m.means.ncols(),
        }
    }
    /// Short name of the kind ("kmeans" or "gmm").
    pub fn kind(&self) -> &'static str {
        match self {
            DictionaryModel::KMeans(_) => "kmeans",
            DictionaryModel::Gmm(_) => "gmm",
        }
    }
}

/// A dictionary is a fit of its parameters to (weighted) training descriptors.
pub trait Dictionary {
    type Model;
    /// Fit to `data` (n × D, one descriptor per row) with optional per-row weights.
    fn fit(
        &self,
        data: MatRef<'_, f64>,
        weights: Option<&[f64]>,
        seed: u64,
    ) -> Result<Self::Model, DictionaryError>;
}

impl DictionaryParams {
    /// Check every parameter; the error names the field.
    pub fn validate(&self) -> Result<(), DictionaryError> {
        match self {
            DictionaryParams::KMeans(p) => p.validate(),
            DictionaryParams::Gmm(p) => p.validate(),
        }
    }

    /// Fit the selected dictionary.
    pub fn fit(
        &self,
        data: MatRef<'_, f64>,
        weights: Option<&[f64]>,
        seed: u64,
    ) -> Result<DictionaryModel, DictionaryError> {
        Ok(match self {
            DictionaryParams::KMeans(p) => DictionaryModel::KMeans(p.fit(data, weights, seed)?),
            DictionaryParams::Gmm(p) => DictionaryModel::Gmm(p.fit(data, weights, seed)?),
        })
    }
}

/// Validate the data matrix and weights shared by every fit; returns the per-row weights
/// (all ones when `weights` is `None`) and their sum.
pub(crate) fn check_data(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
) -> Result<(Vec<f64>, f64), DictionaryError> {
    let (rows, cols) = (data.nrows(), data.ncols());
    if rows == 0 || cols == 0 {
        return Err(DictionaryError::EmptyData { rows, cols });
    }
    if let Some((row, col)) = linalg::first_non_finite(data) {
        return Err(DictionaryError::NonFinite { row, col });
    }
    let Some(w) = weights else {
        return Ok((vec![1.0; rows], rows as f64));
    };
    match linalg::checked_weight_sum(w, rows) {
        Ok(total) => Ok((w.to_vec(), total)),
        Err(linalg::WeightFault::Length { len, rows }) => {
            Err(DictionaryError::WeightLength { len, rows })
        }
        Err(linalg::WeightFault::Bad { index, value }) => {
            Err(DictionaryError::BadWeight { index, value })
        }
        Err(linalg::WeightFault::Sum(value)) => Err(DictionaryError::BadWeight { index: 0, value }),
    }
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> DictionaryError {
    DictionaryError::InvalidParam {
        field,
        reason: reason.into(),
    }
}

/// Validate a fit's model size (`field` names it: `k`, `components`) and the stopping
/// rule shared by k-means and EM: at least one iteration, a finite tolerance ≥ 0.
pub(crate) fn check_size_and_stopping(
    field: &'static str,
    size: usize,
    max_iter: usize,
    tol: f64,
) -> Result<(), DictionaryError> {
    if size == 0 {
        return Err(invalid(field, "must be at least 1"));
    }
    if max_iter == 0 {
        return Err(invalid("max_iter", "must be at least 1"));
    }
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(invalid(
            "tol",
            format!("must be finite and >= 0, got {tol}"),
        ));
    }
    Ok(())
}

/// serde for `faer::Mat<f64>` as `{ rows, cols, data }` with `data` row-major.
pub(crate) mod mat_serde {
    use faer::Mat;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct RowMajor {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    }

    pub fn serialize<S: Serializer>(m: &Mat<f64>, s: S) -> Result<S::Ok, S::Error> {
        let mut data = Vec::with_capacity(m.nrows() * m.ncols());
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                data.push(m[(i, j)]);
            }
        }
        RowMajor {
            rows: m.nrows(),
            cols: m.ncols(),
            data,
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Mat<f64>, D::Error> {
        let r = RowMajor::deserialize(d)?;
        if r.data.len() != r.rows * r.cols {
            return Err(serde::de::Error::custom(format!(
                "matrix data has {} values for {} × {}",
                r.data.len(),
                r.rows,
                r.cols
            )));
        }
        Ok(Mat::from_fn(r.rows, r.cols, |i, j| r.data[i * r.cols + j]))
    }
}
