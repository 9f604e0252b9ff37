//! `encoding` (per shape): one vector per shape from its descriptors and the dataset's
//! dictionary (thesis 2.3, 4.2): `encoding::EncodingParams`.
//!
//! `[encoding]`: `kind` = `"fisher"` (default) | `"super-vector"` | `"vq"` | `"bof"` |
//! `"llc"`, and the options of each kind in a table of its name (`fisher = { normalise
//! = { power = true, l2 = true } }`, `docs/encodings.md`). The kernel-codebook BoF is
//! area-weighted (eq. 2.25–2.26: the vertex areas A weight each descriptor); the other
//! encodings average over vertices as the thesis defines them.

use super::RetrievalError;
use super::operator::OperatorValue;
use super::{kind_table, options_json, tagged, untag};
use faer::Mat;
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_engine::stage::{Ctx, ParamError, Scope, Stage, codec};
use shapeprint_numerics::dictionary::DictionaryModel;
use shapeprint_numerics::encoding::{
    BofParams, Encoding, EncodingParams, FisherParams, LlcParams, SuperVectorParams, VqParams,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
enum EncodingName {
    #[default]
    Fisher,
    SuperVector,
    Vq,
    Bof,
    Llc,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct EncodingSection {
    kind: EncodingName,
    fisher: Option<FisherParams>,
    #[serde(rename = "super-vector")]
    super_vector: Option<SuperVectorParams>,
    vq: Option<VqParams>,
    bof: Option<BofParams>,
    llc: Option<LlcParams>,
}

/// The encoding stage's parameters: the library's [`EncodingParams`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EncodingStageParams(pub EncodingParams);

impl<'de> Deserialize<'de> for EncodingStageParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = EncodingSection::deserialize(d)?;
        let (name, options) = match s.kind {
            EncodingName::Fisher => ("fisher", options_json(&s.fisher)),
            EncodingName::SuperVector => ("super-vector", options_json(&s.super_vector)),
            EncodingName::Vq => ("vq", options_json(&s.vq)),
            EncodingName::Bof => ("bof", options_json(&s.bof)),
            EncodingName::Llc => ("llc", options_json(&s.llc)),
        };
        tagged(name, options)
            .map(EncodingStageParams)
            .map_err(serde::de::Error::custom)
    }
}

impl Serialize for EncodingStageParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serde_json::Value::Object(kind_table(&self.0)).serialize(s)
    }
}

pub struct EncodingStage;

impl Stage for EncodingStage {
    const NAME: &'static str = "encoding";
    /// 2: LLC's regularised system is solved by faer's Cholesky (the last bits of its
    /// codes differ from the hand elimination's).
    const ALGORITHM_VERSION: u32 = 2;
    const SCOPE: Scope = Scope::Item;
    const INPUTS: &'static [&'static str] = &["descriptor", "dictionary", "operator"];
    type Params = EncodingStageParams;
    type Output = Vec<f64>;

    fn check(p: &EncodingStageParams) -> Result<(), ParamError> {
        p.0.validate()
            .map_err(|e| ParamError::message(untag(&p.0).0, e.to_string()))
    }

    fn compute(p: &EncodingStageParams, ctx: &Ctx<'_>) -> Result<Vec<f64>, StageError> {
        let descriptors = ctx.one::<Mat<f64>>(0)?;
        let model = ctx.one::<DictionaryModel>(1)?;
        let op = ctx.one::<OperatorValue>(2)?;
        if model.kind() != p.0.dictionary_kind() {
            return Err(RetrievalError::Internal(format!(
                "a {} dictionary for an encoding that needs {}",
                model.kind(),
                p.0.dictionary_kind()
            ))
            .into());
        }
        let weights = match &p.0 {
            EncodingParams::Bof(_) if op.area.len() == descriptors.nrows() => Some(&op.area[..]),
            _ => None,
        };
        let e = p.0.encode(model, descriptors.as_ref(), weights);
        Ok(e.map_err(RetrievalError::Encoding)?)
    }

    fn encode(v: &Vec<f64>) -> Result<Vec<u8>, CodecError> {
        Ok(codec::f64s_to_le(v))
    }

    fn decode(b: &[u8]) -> Result<Vec<f64>, CodecError> {
        codec::f64s_from_le(b)
    }
}
