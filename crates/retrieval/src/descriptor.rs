//! `descriptor` (per shape): a spectral signature per vertex (T × D), then the curvature
//! shift (eq. 4.1) and optionally the log normalisation (7.3): `descriptor::DescriptorParams`.
//!
//! `[descriptor]`: `kind` (required) = `"shapedna"` | `"gps"` | `"hks"` | `"sihks"` |
//! `"wks"` | `"iwks"`; the options of each kind in a table of its name (`iwks = {
//! variance = 5.0 }`, `docs/descriptors.md`); `shift = { enabled, m, mean }` (default on,
//! m = 0.3); `log_normalization = { enabled, method, ... }` (default off; `method =
//! "log"`: ln(x + ε), or `"range"`, `descriptor::normalize`); `unit_mass` (default
//! true: the spectrum rescaled to unit total mass first, `DescriptorParams::unit_mass`).
//!
//! Not stored by default: the dictionary, the encodings and the report's viewer compute
//! it from the stored spectrum (`[cache] persist = ["descriptor"]` keeps it, in the
//! storage precision).

use super::RetrievalError;
use super::codec::{Reader, Writer, round_to_f32};
use super::operator::OperatorValue;
use super::{kind_table, options_json, tagged, untag};
use faer::Mat;
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_engine::stage::{Ctx, ParamError, Precision, Scope, Stage, Storage};
use shapeprint_numerics::descriptor::Descriptor;
use shapeprint_numerics::descriptor::{
    DescriptorKind, DescriptorName, DescriptorParams, GpsParams, HksParams, IwksParams,
    LogNormParams, ShapeDnaParams, ShiftParams, SiHksParams, WksParams,
};
use shapeprint_numerics::spectrum::Spectrum;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DescriptorSection {
    kind: DescriptorName,
    #[serde(default)]
    shapedna: Option<ShapeDnaParams>,
    #[serde(default)]
    gps: Option<GpsParams>,
    #[serde(default)]
    hks: Option<HksParams>,
    #[serde(default)]
    sihks: Option<SiHksParams>,
    #[serde(default)]
    wks: Option<WksParams>,
    #[serde(default)]
    iwks: Option<IwksParams>,
    #[serde(default)]
    shift: ShiftParams,
    #[serde(default)]
    log_normalization: LogNormParams,
    #[serde(default = "yes")]
    unit_mass: bool,
}

fn yes() -> bool {
    true
}

/// The descriptor stage's parameters: the library's [`DescriptorParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorStageParams(pub DescriptorParams);

impl Default for DescriptorStageParams {
    fn default() -> Self {
        DescriptorStageParams(DescriptorParams::new(DescriptorKind::Hks(
            HksParams::default(),
        )))
    }
}

impl<'de> Deserialize<'de> for DescriptorStageParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = DescriptorSection::deserialize(d)?;
        let options = match s.kind {
            DescriptorName::Shapedna => options_json(&s.shapedna),
            DescriptorName::Gps => options_json(&s.gps),
            DescriptorName::Hks => options_json(&s.hks),
            DescriptorName::Sihks => options_json(&s.sihks),
            DescriptorName::Wks => options_json(&s.wks),
            DescriptorName::Iwks => options_json(&s.iwks),
        };
        let signature: DescriptorKind =
            tagged(s.kind.name(), options).map_err(serde::de::Error::custom)?;
        Ok(DescriptorStageParams(DescriptorParams {
            signature,
            shift: s.shift,
            log_normalization: s.log_normalization,
            unit_mass: s.unit_mass,
        }))
    }
}

impl Serialize for DescriptorStageParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = kind_table(&self.0.signature);
        m.insert(
            "shift".into(),
            serde_json::to_value(&self.0.shift).map_err(serde::ser::Error::custom)?,
        );
        m.insert(
            "log_normalization".into(),
            serde_json::to_value(&self.0.log_normalization).map_err(serde::ser::Error::custom)?,
        );
        m.insert("unit_mass".into(), self.0.unit_mass.into());
        serde_json::Value::Object(m).serialize(s)
    }
}

pub struct DescriptorStage;

impl Stage for DescriptorStage {
    const NAME: &'static str = "descriptor";
    // 2: log normalisation's default became ln(x + ε) (`method = "log"`).
    const ALGORITHM_VERSION: u32 = 2;
    const SCOPE: Scope = Scope::Item;
    // An n×k by k×T product and a few passes over the result: about 1 % of reading the
    // spectrum back and a fraction of a per cent of computing it, so the stages that
    // read a descriptor compute it (`[cache] persist = ["descriptor"]` stores it).
    const STORAGE: Storage = Storage::Derived;
    const USES_PRECISION: bool = true;
    const INPUTS: &'static [&'static str] = &["spectrum", "operator"];
    type Params = DescriptorStageParams;
    type Output = Mat<f64>;

    fn check(p: &DescriptorStageParams) -> Result<(), ParamError> {
        p.0.signature
            .validate()
            .map_err(|e| ParamError::message(untag(&p.0.signature).0, e.to_string()))?;
        p.0.shift
            .validate()
            .map_err(|e| ParamError::message("shift", e.to_string()))?;
        p.0.log_normalization
            .validate()
            .map_err(|e| ParamError::message("log_normalization", e.to_string()))
    }

    fn compute(p: &DescriptorStageParams, ctx: &Ctx<'_>) -> Result<Mat<f64>, StageError> {
        let spectrum = ctx.one::<Spectrum>(0)?;
        let op = ctx.one::<OperatorValue>(1)?;
        // k₁ is filled for meshes and (by the local quadric fit) for point clouds.
        let k1 = (!op.k1.is_empty()).then_some(&op.k1[..]);
        let d = p.0.compute(spectrum, k1, &op.operator.mass);
        let mut d = d.map_err(RetrievalError::Descriptor)?;
        if ctx.precision == Precision::F32 {
            round_to_f32(&mut d);
        }
        Ok(d)
    }

    fn encode(v: &Mat<f64>) -> Result<Vec<u8>, CodecError> {
        let mut w = Writer::default();
        w.mat(v);
        Ok(w.finish())
    }

    fn decode(b: &[u8]) -> Result<Mat<f64>, CodecError> {
        let mut r = Reader::new(b);
        let m = r.mat()?;
        r.end()?;
        Ok(m)
    }
}
