//! Encodings (thesis 2.5.3–2.5.7, 4.2.2): one vector per shape from its T × D local
//! descriptors and a fitted dictionary. An encoding is a transform:
//! `encode(model, descriptors, weights) -> Vec<f64>`.
//!
//! Weights convention: `None` gives every descriptor weight 1/T (the thesis's 1/T sums);
//! `Some(w)` uses the given per-vertex weights (e.g. vertex areas, the area measure dΩ of
//! eq. 2.26). VQ and BoF integrate with the weights as given (their output sums to Σw);
//! FV and SV normalise by Σw (so they equal the thesis's formulas when w is uniform);
//! LLC's max pooling ignores weights.

pub mod bof;
pub mod fisher;
pub mod llc;
pub mod normalise;
pub mod super_vector;
pub mod vq;

pub use bof::BofParams;
pub use fisher::FisherParams;
pub use llc::LlcParams;
pub use normalise::{Normalisation, l2_normalise, power_normalise};
pub use super_vector::{SuperVectorParams, SvScaling};
pub use vq::VqParams;

use crate::dictionary::linalg::{chunks, first_non_finite, row_sq_norms, sq_dists_t};
use crate::dictionary::{DictionaryModel, GmmModel, KMeansModel};
use faer::{Mat, MatRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Errors of the encodings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodingError {
    /// A parameter is out of range; `field` names it.
    #[error("invalid encoding parameter `{field}`: {reason}")]
    InvalidParam { field: &'static str, reason: String },
    /// The encoding needs another kind of dictionary.
    #[error("the {encoding} encoding needs a {expected} dictionary, got {found}")]
    WrongDictionary {
        encoding: &'static str,
        expected: &'static str,
        found: &'static str,
    },
    /// Descriptor dimension differs from the dictionary's.
    #[error("descriptors have {found} columns, the dictionary has dimension {expected}")]
    DimensionMismatch { expected: usize, found: usize },
    /// No descriptors.
    #[error("no descriptors to encode")]
    Empty,
    /// NaN or ±∞ in the descriptors.
    #[error("non-finite descriptor value at row {row}, column {col}")]
    NonFinite { row: usize, col: usize },
    /// Weight vector of the wrong length.
    #[error("{len} weights for {rows} descriptors")]
    WeightLength { len: usize, rows: usize },
    /// A negative or non-finite weight, or all weights zero.
    #[error("weight at index {index} is {value}: weights must be finite, >= 0, not all zero")]
    BadWeight { index: usize, value: f64 },
}

/// An encoding: a transform of a shape's descriptors through a dictionary.
pub trait Encoding {
    /// Length of the output vector for `model`.
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError>;
    /// Encode the T × D `descriptors` (one row per vertex/point).
    fn encode(
        &self,
        model: &DictionaryModel,
        descriptors: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError>;
}

/// Which encoding, with its parameters; deserialises from `{ kind = "fisher", ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum EncodingParams {
    #[serde(rename = "vq")]
    Vq(VqParams),
    #[serde(rename = "bof")]
    Bof(BofParams),
    #[serde(rename = "llc")]
    Llc(LlcParams),
    #[serde(rename = "fisher")]
    Fisher(FisherParams),
    #[serde(rename = "super-vector")]
    SuperVector(SuperVectorParams),
}

impl Default for EncodingParams {
    /// The thesis's best encoding: the Fisher Vector (chapter 4).
    fn default() -> Self {
        EncodingParams::Fisher(FisherParams::default())
    }
}

impl EncodingParams {
    /// Check every parameter; the error names the field.
    pub fn validate(&self) -> Result<(), EncodingError> {
        match self {
            EncodingParams::Vq(p) => p.validate(),
            EncodingParams::Bof(p) => p.validate(),
            EncodingParams::Llc(p) => p.validate(),
            EncodingParams::Fisher(p) => p.validate(),
            EncodingParams::SuperVector(p) => p.validate(),
        }
    }

    /// The dictionary kind this encoding needs: "kmeans" or "gmm".
    pub fn dictionary_kind(&self) -> &'static str {
        match self {
            EncodingParams::Vq(_) | EncodingParams::Bof(_) | EncodingParams::Llc(_) => "kmeans",
            EncodingParams::Fisher(_) | EncodingParams::SuperVector(_) => "gmm",
        }
    }

    fn inner(&self) -> &dyn Encoding {
        match self {
            EncodingParams::Vq(p) => p,
            EncodingParams::Bof(p) => p,
            EncodingParams::Llc(p) => p,
            EncodingParams::Fisher(p) => p,
            EncodingParams::SuperVector(p) => p,
        }
    }
}

impl Encoding for EncodingParams {
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        self.inner().output_len(model)
    }
    fn encode(
        &self,
        model: &DictionaryModel,
        descriptors: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError> {
        self.inner().encode(model, descriptors, weights)
    }
}

/// A codebook view of a dictionary: centres and per-centre radii (RMS distance of the
/// cluster's points; for a GMM √Σ_j σ²_kj).
pub(crate) struct Codebook {
    pub centres: Mat<f64>,
    pub radii: Vec<f64>,
}

/// The chunked pooling loop of the codeword-histogram codes (BoF, VQ, LLC): the rows of
/// `x` in chunks, in parallel; `per_chunk(start, d)` gets the k × rows squared distances
/// `d` of rows `start..` to the rows of `centres` and returns its k-vector; the chunks'
/// vectors are then folded entry-wise by `combine`, in chunk order, from zeros (the
/// result does not depend on the number of threads).
pub(crate) fn pool_chunks(
    centres: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    per_chunk: impl Fn(usize, MatRef<'_, f64>) -> Vec<f64> + Sync,
    combine: fn(f64, f64) -> f64,
) -> Vec<f64> {
    let cn = row_sq_norms(centres);
    let xn = row_sq_norms(x);
    let parts: Vec<Vec<f64>> = chunks(x.nrows())
        .into_par_iter()
        .map(|(s, e)| {
            let d = sq_dists_t(centres, &cn, x.subrows(s, e - s), &xn[s..e]);
            per_chunk(s, d.as_ref())
        })
        .collect();
    let mut out = vec![0.0f64; centres.nrows()];
    for p in parts {
        for (a, b) in out.iter_mut().zip(p) {
            *a = combine(*a, b);
        }
    }
    out
}

pub(crate) fn codebook(model: &DictionaryModel) -> Codebook {
    match model {
        DictionaryModel::KMeans(KMeansModel { centres, radii, .. }) => Codebook {
            centres: centres.clone(),
            radii: radii.clone(),
        },
        DictionaryModel::Gmm(m) => Codebook {
            centres: m.means.clone(),
            radii: (0..m.means.nrows())
                .map(|a| {
                    (0..m.means.ncols())
                        .map(|j| m.variances[(a, j)])
                        .sum::<f64>()
                        .sqrt()
                })
                .collect(),
        },
    }
}

pub(crate) fn need_gmm<'a>(
    model: &'a DictionaryModel,
    encoding: &'static str,
) -> Result<&'a GmmModel, EncodingError> {
    match model {
        DictionaryModel::Gmm(g) => Ok(g),
        other => Err(EncodingError::WrongDictionary {
            encoding,
            expected: "gmm",
            found: other.kind(),
        }),
    }
}

/// Validate descriptors and weights; returns the weights (1/T each when `None`) and Σw.
pub(crate) fn check_input(
    model: &DictionaryModel,
    x: MatRef<'_, f64>,
    weights: Option<&[f64]>,
) -> Result<(Vec<f64>, f64), EncodingError> {
    if x.nrows() == 0 {
        return Err(EncodingError::Empty);
    }
    if x.ncols() != model.dim() {
        return Err(EncodingError::DimensionMismatch {
            expected: model.dim(),
            found: x.ncols(),
        });
    }
    if let Some((row, col)) = first_non_finite(x) {
        return Err(EncodingError::NonFinite { row, col });
    }
    let t = x.nrows();
    let w = match weights {
        None => vec![1.0 / t as f64; t],
        Some(w) => {
            if w.len() != t {
                return Err(EncodingError::WeightLength {
                    len: w.len(),
                    rows: t,
                });
            }
            if let Some((index, &value)) = w
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
            {
                return Err(EncodingError::BadWeight { index, value });
            }
            w.to_vec()
        }
    };
    let total: f64 = w.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(EncodingError::BadWeight {
            index: 0,
            value: total,
        });
    }
    Ok((w, total))
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> EncodingError {
    EncodingError::InvalidParam {
        field,
        reason: reason.into(),
    }
}
