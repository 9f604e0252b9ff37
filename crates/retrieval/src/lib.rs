//! The stages of the `retrieval` pipeline (thesis chapters 2–5): one file per stage.
//!
//! ```text
//! load ─ operator ─ spectrum ─ descriptor ─┬─ dictionary (dataset) ─┐
//!            └──────────────────────────────┴────────── encoding ───┴─ distance (dataset) ─ score (dataset)
//! ```
//!
//! Sections and their keys are documented in `docs/experiments.md`. A section whose
//! method has a `kind` holds the options of each kind in a table named after it
//! (`[descriptor] kind = "iwks"` with `iwks = { variance = 5.0 }`); only the selected
//! kind's table enters the stage's canonical parameters (with every default written
//! out), so cells that differ only in another kind's options share their nodes.
//!
//! The stages do the I/O the pipeline needs at its edges (reading a shape file in `load`,
//! the class and pose files in `score`); everything between calls the pure numeric
//! modules.

pub mod codec;
pub mod control;
pub mod descriptor;
pub mod dictionary;
pub mod distance;
pub mod encoding;
pub mod load;
pub mod operator;
pub mod pipelines;
pub mod report;
pub mod score;
pub mod spectrum;
pub mod timings;

pub use pipelines::load;

use serde::Serialize;
use serde::de::DeserializeOwned;
use shapeprint_engine::stage::{CodecError, InputError, StageError};
use shapeprint_numerics::dictionary::DictionaryError;
use shapeprint_numerics::distance::DistanceError;
use shapeprint_numerics::encoding::EncodingError;
use shapeprint_numerics::geometry::knn::KnnError;
use shapeprint_numerics::geometry::mesh_check::{MeshError, OperatorMeshError};
use shapeprint_numerics::geometry::sampling::SamplingError;
use shapeprint_numerics::operator::cloud::CloudOperatorError;
use shapeprint_numerics::operator::lbo::OperatorError;
use shapeprint_numerics::shape::ShapeError;
use shapeprint_numerics::spectrum::EigenError;
use std::path::PathBuf;

/// Why a retrieval stage failed: the numeric layer's typed errors with the step they
/// come from, and the pipeline's own refusals. The message is the failure's `reason`.
#[derive(Debug, thiserror::Error)]
pub enum RetrievalError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Read(#[from] ShapeError),
    #[error("{}: dataset.sample needs a triangle mesh, this is a point cloud", .path.display())]
    SampleCloud { path: PathBuf },
    #[error("{}: sampling: {source}", .path.display())]
    Sampling {
        path: PathBuf,
        #[source]
        source: SamplingError,
    },
    #[error(transparent)]
    OperatorMesh(#[from] OperatorMeshError),
    #[error("curvature: {0}")]
    Curvature(#[source] MeshError),
    #[error("curvature: {0}")]
    CloudCurvature(#[source] KnnError),
    #[error(transparent)]
    Operator(#[from] OperatorError),
    #[error(
        "a point cloud ({points} points) and operator.kind = {kind}, which needs a triangle mesh: use tufted, gl, wgl, mflo, pcdl or pbmht"
    )]
    MeshOperatorOnCloud { points: usize, kind: String },
    #[error(transparent)]
    CloudOperator(#[from] CloudOperatorError),
    #[error("operator.k = {k} eigenpairs, but the mesh has only {vertices} vertices")]
    TooManyEigenpairs { k: usize, vertices: usize },
    #[error("eigensolver: {0}")]
    Eigensolver(#[source] EigenError),
    #[error(transparent)]
    Descriptor(#[from] shapeprint_numerics::descriptor::DescriptorError),
    #[error("dictionary training set ({shapes} shapes in the dataset): {source}")]
    TrainingSet {
        shapes: usize,
        #[source]
        source: DictionaryError,
    },
    #[error("dictionary training set ({folder} shapes in the folder): {source}")]
    TrainingModels {
        folder: usize,
        #[source]
        source: DictionaryError,
    },
    #[error("every one of the {models} training models was excluded after a failure")]
    AllTrainingExcluded { models: usize },
    #[error("dictionary.size = {size} but the training set has only {rows} descriptors")]
    SmallTrainingSet { size: usize, rows: usize },
    #[error("dictionary fit: {0}")]
    Fit(#[source] DictionaryError),
    #[error(transparent)]
    Encoding(#[from] EncodingError),
    #[error("encoding of shape {shape} has {len} entries, shape 0's has {first}")]
    EncodingLengths {
        shape: usize,
        len: usize,
        first: usize,
    },
    #[error(transparent)]
    Distance(#[from] DistanceError),
    #[error("dataset `{dataset}` has no ground truth (dataset.classes): retrieval scores need one")]
    NoTruth { dataset: String },
    #[error("{n}×{n} matrix for {shapes} shapes")]
    MatrixSize { n: usize, shapes: usize },
    /// A broken invariant of the pipeline (a bug, not bad input): what broke.
    #[error("internal: {0}")]
    Internal(String),
}

impl From<RetrievalError> for StageError {
    fn from(e: RetrievalError) -> Self {
        match e {
            RetrievalError::Input(e) => StageError::Input(e),
            other => StageError::Stage(Box::new(other)),
        }
    }
}

/// Why a kind and its options do not make a method ([`tagged`]).
#[derive(Debug, thiserror::Error)]
pub enum TaggedError {
    #[error("options of `{kind}`: expected a table, got {got}")]
    NotATable { kind: String, got: String },
    #[error("{kind}: {source}")]
    Options {
        kind: String,
        #[source]
        source: serde_json::Error,
    },
}

/// The library's internally tagged enum (`{ kind = "...", fields }`) from a kind and
/// the (serialised) options of that kind.
pub fn tagged<T: DeserializeOwned>(
    kind: &str,
    options: Option<serde_json::Value>,
) -> Result<T, TaggedError> {
    let mut obj = match options {
        None | Some(serde_json::Value::Null) => serde_json::Map::new(),
        Some(serde_json::Value::Object(m)) => m,
        Some(other) => {
            return Err(TaggedError::NotATable {
                kind: kind.to_string(),
                got: other.to_string(),
            });
        }
    };
    obj.insert("kind".into(), serde_json::Value::String(kind.to_string()));
    serde_json::from_value(serde_json::Value::Object(obj)).map_err(|source| TaggedError::Options {
        kind: kind.to_string(),
        source,
    })
}

/// The kind and the remaining fields of an internally tagged enum value.
pub(crate) fn untag<T: Serialize>(value: &T) -> (String, serde_json::Value) {
    let mut v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
    let kind = match &mut v {
        serde_json::Value::Object(m) => m
            .remove("kind")
            .and_then(|k| k.as_str().map(str::to_string))
            .unwrap_or_default(),
        _ => String::new(),
    };
    (kind, v)
}

/// The canonical form of a kind-tagged method: `{ kind, <kind>: { options } }`, the
/// shape of the TOML section (other fields may be added by the caller).
pub(crate) fn kind_table<T: Serialize>(value: &T) -> serde_json::Map<String, serde_json::Value> {
    let (kind, fields) = untag(value);
    let mut m = serde_json::Map::new();
    m.insert("kind".into(), serde_json::Value::String(kind.clone()));
    m.insert(kind, fields);
    m
}

/// Serialise an option table for [`tagged`].
pub(crate) fn options_json<T: Serialize>(t: &Option<T>) -> Option<serde_json::Value> {
    t.as_ref().and_then(|x| serde_json::to_value(x).ok())
}

/// postcard encoding of small structured values.
pub(crate) fn postcard_bytes<T: Serialize>(v: &T) -> Result<Vec<u8>, CodecError> {
    Ok(postcard::to_stdvec(v)?)
}

pub(crate) fn postcard_value<T: DeserializeOwned>(b: &[u8]) -> Result<T, CodecError> {
    Ok(postcard::from_bytes(b)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapeprint_numerics::descriptor::DescriptorKind;

    #[test]
    fn tagged_and_untag_are_inverse() {
        let d: DescriptorKind =
            tagged("iwks", Some(serde_json::json!({ "variance": 2.5 }))).unwrap();
        let (k, fields) = untag(&d);
        assert_eq!(k, "iwks");
        assert_eq!(fields["variance"], serde_json::json!(2.5));
        let again: DescriptorKind = tagged(&k, Some(fields)).unwrap();
        assert_eq!(again, d);
        assert!(tagged::<DescriptorKind>("nope", None).is_err());
    }
}
