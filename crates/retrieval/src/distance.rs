//! `distance` (per dataset): the N × N dissimilarity matrix of the shapes' encodings
//! (thesis 4.2.3): `distance::DistanceParams`.
//!
//! `[distance]`: `kind` = `"emr"` (default) | `"euclidean"` | `"pca-euclidean"` |
//! `"manifold-ranking"`, and the options of each kind in a table of its name (`emr = {
//! anchors = 100, neighbours = 5, alpha = 0.99 }`, `pca-euclidean = { dims = 50 }`).

use super::RetrievalError;
use super::{kind_table, options_json, tagged, untag};
use faer::Mat;
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_engine::stage::{Ctx, ParamError, Scope, Stage, codec};
use shapeprint_numerics::distance::{
    Distance, DistanceParams, EmrParams, EuclideanParams, MrParams, PcaParams,
};
use shapeprint_numerics::eval::matrix::Dissimilarity;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
enum DistanceName {
    #[default]
    Emr,
    Euclidean,
    PcaEuclidean,
    ManifoldRanking,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DistanceSection {
    kind: DistanceName,
    emr: Option<EmrParams>,
    euclidean: Option<EuclideanParams>,
    #[serde(rename = "pca-euclidean")]
    pca_euclidean: Option<PcaParams>,
    #[serde(rename = "manifold-ranking")]
    manifold_ranking: Option<MrParams>,
}

/// The distance stage's parameters: the library's [`DistanceParams`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DistanceStageParams(pub DistanceParams);

impl<'de> Deserialize<'de> for DistanceStageParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = DistanceSection::deserialize(d)?;
        let (name, options) = match s.kind {
            DistanceName::Emr => ("emr", options_json(&s.emr)),
            DistanceName::Euclidean => ("euclidean", options_json(&s.euclidean)),
            DistanceName::PcaEuclidean => ("pca-euclidean", options_json(&s.pca_euclidean)),
            DistanceName::ManifoldRanking => {
                ("manifold-ranking", options_json(&s.manifold_ranking))
            }
        };
        tagged(name, options)
            .map(DistanceStageParams)
            .map_err(serde::de::Error::custom)
    }
}

impl Serialize for DistanceStageParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serde_json::Value::Object(kind_table(&self.0)).serialize(s)
    }
}

pub struct DistanceStage;

impl Stage for DistanceStage {
    const NAME: &'static str = "distance";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Dataset;
    const INPUTS: &'static [&'static str] = &["encoding"];
    type Params = DistanceStageParams;
    type Output = Dissimilarity;

    fn check(p: &DistanceStageParams) -> Result<(), ParamError> {
        p.0.validate()
            .map_err(|e| ParamError::message(untag(&p.0).0, e.to_string()))
    }

    fn compute(p: &DistanceStageParams, ctx: &Ctx<'_>) -> Result<Dissimilarity, StageError> {
        let enc = ctx.all::<Vec<f64>>(0)?;
        let n = enc.len();
        let len = enc.first().map_or(0, |e| e.len());
        if let Some((i, e)) = enc.iter().enumerate().find(|(_, e)| e.len() != len) {
            return Err(RetrievalError::EncodingLengths {
                shape: i,
                len: e.len(),
                first: len,
            }
            .into());
        }
        let x = Mat::from_fn(n, len, |i, j| enc[i][j]);
        let d =
            p.0.dissimilarities(x.as_ref())
                .map_err(RetrievalError::Distance)?;
        let mut values = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                values.push(d[(i, j)]);
            }
        }
        Dissimilarity::new(n, values)
            .ok_or_else(|| RetrievalError::Internal("non-square matrix".into()).into())
    }

    fn encode(v: &Dissimilarity) -> Result<Vec<u8>, CodecError> {
        Ok(codec::matrix_to_le(v.n, v.n, &v.values))
    }

    fn decode(b: &[u8]) -> Result<Dissimilarity, CodecError> {
        let (r, c, data) = codec::matrix_from_le(b)?;
        if r != c {
            return Err(CodecError::Invalid(format!(
                "{r}×{c} dissimilarity matrix is not square"
            )));
        }
        Dissimilarity::new(r, data).ok_or(CodecError::Invalid("bad matrix".into()))
    }
}
