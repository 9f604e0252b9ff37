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

use crate::dictionary::linalg::{
    WeightFault, checked_weight_sum, chunks, first_non_finite, row_sq_norms, sq_dists_t,
};
use crate::dictionary::{DictionaryModel, GmmModel, KMeansModel};
use faer::{ColRef, Mat, MatRef};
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

/// An encoding: a transform of a shape's descriptors through a dictionary. An
/// implementation gives its parameter check, its output length, its post-normalisation
/// and its raw code of checked input; `encode` runs them in that order.
pub trait Encoding {
    /// Check every parameter; the error names the field.
    fn validate(&self) -> Result<(), EncodingError> {
        Ok(())
    }
    /// Length of the output vector for `model`; by default one entry per codeword.
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        Ok(model.size())
    }
    /// The post-normalisation applied to the raw code.
    fn normalisation(&self) -> Normalisation;
    /// The raw (un-normalised) code of input that passed [`Checked::new`].
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError>;
    /// Encode the T × D `descriptors` (one row per vertex/point): check the parameters
    /// and the input, code, normalise.
    fn encode(
        &self,
        model: &DictionaryModel,
        descriptors: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError> {
        self.validate()?;
        let input = Checked::new(model, descriptors, weights)?;
        let mut z = self.code(&input)?;
        self.normalisation().apply(&mut z);
        Ok(z)
    }
}

/// Descriptors and weights that passed the encodings' input checks: at least one row,
/// the dictionary's dimension, finite values, and finite non-negative weights that do
/// not sum to zero. Made only by [`Checked::new`].
pub struct Checked<'a> {
    pub(crate) model: &'a DictionaryModel,
    pub(crate) x: MatRef<'a, f64>,
    pub(crate) weights: Vec<f64>,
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
    fn validate(&self) -> Result<(), EncodingError> {
        self.inner().validate()
    }
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        self.inner().output_len(model)
    }
    fn normalisation(&self) -> Normalisation {
        self.inner().normalisation()
    }
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        self.inner().code(input)
    }
}

/// A codebook view of a dictionary: centres and per-centre radii (RMS distance of the
/// cluster's points; for a GMM √Σ_j σ²_kj).
pub(crate) struct Codebook {
    pub centres: Mat<f64>,
    pub radii: Vec<f64>,
}

/// The chunked pooling loop of the codeword-histogram codes (BoF, VQ, LLC): the rows of
/// `x` in chunks, in parallel. Each chunk starts from a zero k-vector `h` and calls
/// `add_row(h, row, d)` for each of its rows, with `d` the squared distances of that row
/// to the k codewords; the chunks' vectors are then folded entry-wise by `combine`, in
/// chunk order, from zeros (the result does not depend on the number of threads).
pub(crate) fn pool_rows(
    codebook: &Codebook,
    x: MatRef<'_, f64>,
    combine: fn(f64, f64) -> f64,
    add_row: impl Fn(&mut [f64], usize, ColRef<'_, f64>) + Sync,
) -> Vec<f64> {
    let centres = codebook.centres.as_ref();
    let k = centres.nrows();
    let cn = row_sq_norms(centres);
    let xn = row_sq_norms(x);
    let parts: Vec<Vec<f64>> = chunks(x.nrows())
        .into_par_iter()
        .map(|(s, e)| {
            let d = sq_dists_t(centres, &cn, x.subrows(s, e - s), &xn[s..e]);
            let mut h = vec![0.0f64; k];
            for i in 0..d.ncols() {
                add_row(&mut h, s + i, d.col(i));
            }
            h
        })
        .collect();
    let mut out = vec![0.0f64; k];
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

impl<'a> Checked<'a> {
    /// Check `descriptors` against `model` and the weights against the descriptors.
    pub fn new(
        model: &'a DictionaryModel,
        x: MatRef<'a, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Checked<'a>, EncodingError> {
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
        let weights = checked_weights(weights, x.nrows())?;
        Ok(Checked { model, x, weights })
    }

    /// The dictionary.
    pub fn model(&self) -> &'a DictionaryModel {
        self.model
    }

    /// The T × D descriptors.
    pub fn descriptors(&self) -> MatRef<'a, f64> {
        self.x
    }

    /// One weight per row: as given, or 1/T each for `None`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
}

/// The weights of `rows` descriptors: 1/T each for `None`; else `w` if it has one finite,
/// non-negative weight per row and a finite, positive sum.
fn checked_weights(weights: Option<&[f64]>, rows: usize) -> Result<Vec<f64>, EncodingError> {
    let Some(w) = weights else {
        return Ok(vec![1.0 / rows as f64; rows]);
    };
    match checked_weight_sum(w, rows) {
        Ok(_) => Ok(w.to_vec()),
        Err(WeightFault::Length { len, rows }) => Err(EncodingError::WeightLength { len, rows }),
        Err(WeightFault::Bad { index, value }) => Err(EncodingError::BadWeight { index, value }),
        Err(WeightFault::Sum(value)) => Err(EncodingError::BadWeight { index: 0, value }),
    }
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> EncodingError {
    EncodingError::InvalidParam {
        field,
        reason: reason.into(),
    }
}
