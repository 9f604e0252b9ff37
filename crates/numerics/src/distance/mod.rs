//! Distances between shape signatures (thesis 4.3): N × D signatures in, an N × N
//! dissimilarity matrix out in the score format (row i = query i; smaller = more similar;
//! asymmetric allowed). Euclidean, PCA-d + Euclidean, Manifold Ranking (Zhou et al. 2004),
//! Efficient Manifold Ranking (Xu et al. 2011).
//!
//! Ranking scores to dissimilarities: MR and EMR give a ranking matrix F ≥ 0 (symmetric)
//! whose row i holds the scores of every shape for query i. We report
//! d_ij = 1 − F_ij / max_k F_ik, in [0, 1]: a positive per-row affine map, so every query's
//! ranking is exactly the ranking by F (ties kept). d_ii = 0 only if the query ranks
//! itself first, which MR/EMR do not guarantee: with α close to 1, F is dominated by
//! √(deg_i deg_j), so a high-degree neighbour can outscore the query itself.

pub mod emr;
pub mod euclidean;
pub mod manifold_ranking;
pub mod pca;

pub use emr::EmrParams;
pub use euclidean::EuclideanParams;
pub use manifold_ranking::MrParams;
pub use pca::{Pca, PcaParams, pca};

use crate::dictionary::DictionaryError;
use crate::dictionary::linalg::first_non_finite;
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

/// Errors of the distances.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistanceError {
    /// A parameter is out of range; `field` names it.
    #[error("invalid distance parameter `{field}`: {reason}")]
    InvalidParam { field: &'static str, reason: String },
    /// Not enough signatures for the method.
    #[error("{n} signatures; {method} needs at least {need}")]
    TooFewSignatures {
        n: usize,
        need: usize,
        method: &'static str,
    },
    /// Signatures with no columns.
    #[error("signatures have no columns")]
    EmptySignatures,
    /// NaN or ±∞ in a signature.
    #[error("non-finite value in signature {row}, column {col}")]
    NonFinite { row: usize, col: usize },
    /// A factorisation failed (should not happen for valid inputs).
    #[error("numerical failure in {0}")]
    Numerical(&'static str),
    /// The anchors' k-means failed.
    #[error("EMR anchors: {0}")]
    Anchors(#[from] DictionaryError),
}

/// A distance: N × D signatures → N × N dissimilarities (row = query).
pub trait Distance {
    fn dissimilarities(&self, signatures: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError>;
}

/// Which distance, with its parameters; deserialises from `{ kind = "emr", ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum DistanceParams {
    #[serde(rename = "euclidean")]
    Euclidean(EuclideanParams),
    #[serde(rename = "pca-euclidean")]
    PcaEuclidean(PcaParams),
    #[serde(rename = "manifold-ranking")]
    ManifoldRanking(MrParams),
    #[serde(rename = "emr")]
    Emr(EmrParams),
}

impl Default for DistanceParams {
    /// The thesis's best: EMR (Tables 4.2, 4.4, 4.6).
    fn default() -> Self {
        DistanceParams::Emr(EmrParams::default())
    }
}

impl DistanceParams {
    /// Check every parameter; the error names the field.
    pub fn validate(&self) -> Result<(), DistanceError> {
        match self {
            DistanceParams::Euclidean(_) => Ok(()),
            DistanceParams::PcaEuclidean(p) => p.validate(),
            DistanceParams::ManifoldRanking(p) => p.validate(),
            DistanceParams::Emr(p) => p.validate(),
        }
    }
}

impl Distance for DistanceParams {
    fn dissimilarities(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        match self {
            DistanceParams::Euclidean(p) => p.dissimilarities(x),
            DistanceParams::PcaEuclidean(p) => p.dissimilarities(x),
            DistanceParams::ManifoldRanking(p) => p.dissimilarities(x),
            DistanceParams::Emr(p) => p.dissimilarities(x),
        }
    }
}

/// d_ij = 1 − F_ij / max_k F_ik (see the module docs). Rows with max ≤ 0 (impossible for
/// MR/EMR) become 1 − F_ij.
pub fn scores_to_dissimilarities(f: MatRef<'_, f64>) -> Mat<f64> {
    let n = f.nrows();
    let mx: Vec<f64> = (0..n)
        .map(|i| {
            (0..f.ncols())
                .map(|j| f[(i, j)])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    Mat::from_fn(n, f.ncols(), |i, j| {
        let m = if mx[i] > 0.0 { mx[i] } else { 1.0 };
        1.0 - f[(i, j)] / m
    })
}

pub(crate) fn check_signatures(
    x: MatRef<'_, f64>,
    need: usize,
    method: &'static str,
) -> Result<(), DistanceError> {
    if x.nrows() < need {
        return Err(DistanceError::TooFewSignatures {
            n: x.nrows(),
            need,
            method,
        });
    }
    if x.ncols() == 0 {
        return Err(DistanceError::EmptySignatures);
    }
    if let Some((row, col)) = first_non_finite(x) {
        return Err(DistanceError::NonFinite { row, col });
    }
    Ok(())
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> DistanceError {
    DistanceError::InvalidParam {
        field,
        reason: reason.into(),
    }
}

/// The ranking-graph parameters EMR and manifold ranking share: at least one neighbour,
/// α in (0, 1).
pub(crate) fn check_ranking_graph(neighbours: usize, alpha: f64) -> Result<(), DistanceError> {
    if neighbours == 0 {
        return Err(invalid("neighbours", "must be at least 1"));
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(invalid("alpha", format!("must be in (0, 1), got {alpha}")));
    }
    Ok(())
}
