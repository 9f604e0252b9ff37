//! TEST FIXTURE, not a user feature: the `synthetic-test` pipeline
//! (`[experiment] pipeline = "synthetic-test"`), whose stages are trivially cheap
//! arithmetic on text files holding one number each. It exists so the engine's
//! guarantees (caching, sharing, sharding, crash safety, determinism) are tested on the
//! engine itself, through the real binary, in milliseconds.
//!
//! Stages: `load` (per item: parse the file's number) → `square` (per item:
//! `(x + offset)²`, optionally sleeping `sleep_ms` to make kill tests hit mid-run) →
//! `scale` (per item: `y · factor`, plus a seeded uniform if `noise`) → `sum`
//! (dataset: `Σ wᵢ yᵢ^power` in item order).

use super::stage::{
    CellReport, Claim, CodecError, Ctx, DATASET, ParamError, ReportCtx, SOURCE, Scope, Stage,
    StageError, codec,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The fixture's own failures.
#[derive(Debug, thiserror::Error)]
pub enum SyntheticError {
    #[error("{}: {source}", .path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: expected a number, found {found:?}", .path.display())]
    NotANumber { path: PathBuf, found: String },
    #[error("{weights} weights for {items} items")]
    Weights { weights: usize, items: usize },
}

impl From<SyntheticError> for StageError {
    fn from(e: SyntheticError) -> Self {
        StageError::Stage(Box::new(e))
    }
}

/// A stage's `encode` and `decode` for a value that is one f64 (little-endian).
macro_rules! one_f64_codec {
    () => {
        fn encode(v: &f64) -> Result<Vec<u8>, CodecError> {
            Ok(codec::f64s_to_le(&[*v]))
        }
        fn decode(b: &[u8]) -> Result<f64, CodecError> {
            one_f64(b)
        }
    };
}

fn one_f64(bytes: &[u8]) -> Result<f64, CodecError> {
    match codec::f64s_from_le(bytes)?.as_slice() {
        [x] => Ok(*x),
        other => Err(CodecError::Invalid(format!(
            "expected one f64, found {}",
            other.len()
        ))),
    }
}

/// No parameters.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

/// Per item: the number in the text file.
pub struct Load;
impl Stage for Load {
    const NAME: &'static str = "load";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Item;
    const SECTION: &'static str = "dataset";
    const CLAIM: Claim = Claim::Nothing;
    const INPUTS: &'static [&'static str] = &[SOURCE];
    type Params = NoParams;
    type Output = f64;
    fn compute(_: &NoParams, ctx: &Ctx<'_>) -> Result<f64, StageError> {
        let path = &ctx.item(Self::NAME)?.path;
        let text = std::fs::read_to_string(path).map_err(|source| SyntheticError::Read {
            path: path.clone(),
            source,
        })?;
        let x = text
            .trim()
            .parse::<f64>()
            .map_err(|_| SyntheticError::NotANumber {
                path: path.clone(),
                found: text.trim().to_string(),
            })?;
        Ok(x)
    }
    one_f64_codec!();
}

/// `[square]` parameters.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SquareParams {
    pub offset: f64,
    /// Milliseconds to sleep per item (kill tests).
    pub sleep_ms: u64,
}

/// Per item: `(x + offset)²`.
pub struct Square;
impl Stage for Square {
    const NAME: &'static str = "square";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Item;
    const INPUTS: &'static [&'static str] = &["load"];
    type Params = SquareParams;
    type Output = f64;
    fn check(p: &SquareParams) -> Result<(), ParamError> {
        if !p.offset.is_finite() {
            return Err(ParamError::new("offset", "a finite number"));
        }
        if p.sleep_ms > 60_000 {
            return Err(ParamError::new("sleep_ms", "at most 60000"));
        }
        Ok(())
    }
    fn compute(p: &SquareParams, ctx: &Ctx<'_>) -> Result<f64, StageError> {
        let x = *ctx.one::<f64>(0)?;
        if p.sleep_ms > 0 {
            std::thread::sleep(std::time::Duration::from_millis(p.sleep_ms));
        }
        Ok((x + p.offset) * (x + p.offset))
    }
    one_f64_codec!();
}

/// `[scale]` parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleParams {
    pub factor: f64,
    pub noise: bool,
}
impl Default for ScaleParams {
    fn default() -> Self {
        ScaleParams {
            factor: 1.0,
            noise: false,
        }
    }
}

/// Per item: `y · factor (+ U[0,1) from the cell's seed, stream = item index)`.
pub struct Scale;
impl Stage for Scale {
    const NAME: &'static str = "scale";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Item;
    const CLAIM: Claim = Claim::Keys(&["factor", "noise"]);
    const INPUTS: &'static [&'static str] = &["square"];
    const USES_SEED: bool = true;
    type Params = ScaleParams;
    type Output = f64;
    fn check(p: &ScaleParams) -> Result<(), ParamError> {
        if !p.factor.is_finite() || p.factor == 0.0 {
            return Err(ParamError::new("factor", "a finite non-zero number"));
        }
        Ok(())
    }
    fn compute(p: &ScaleParams, ctx: &Ctx<'_>) -> Result<f64, StageError> {
        let y = *ctx.one::<f64>(0)?;
        let mut v = y * p.factor;
        if p.noise {
            let idx = ctx.item.map(|i| i.index as u64).unwrap_or(0);
            v += shapeprint_numerics::rng::Rng::stream(ctx.seed, idx).uniform();
        }
        Ok(v)
    }
    one_f64_codec!();
}

/// `[sum]` parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SumParams {
    pub power: i32,
    /// Per-item weights (a list-valued parameter: written `weights = [[1, 2, 3]]`).
    pub weights: Option<Vec<f64>>,
}
impl Default for SumParams {
    fn default() -> Self {
        SumParams {
            power: 1,
            weights: None,
        }
    }
}

/// The `sum` stage's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Total {
    pub sum: f64,
    pub count: usize,
}

/// Dataset: `Σ wᵢ yᵢ^power`, in item order.
pub struct Sum;
impl Stage for Sum {
    const NAME: &'static str = "sum";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Dataset;
    const INPUTS: &'static [&'static str] = &["scale", DATASET];
    type Params = SumParams;
    type Output = Total;
    fn check(p: &SumParams) -> Result<(), ParamError> {
        if !(0..=8).contains(&p.power) {
            return Err(ParamError::new("power", "an integer in 0..=8"));
        }
        Ok(())
    }
    fn compute(p: &SumParams, ctx: &Ctx<'_>) -> Result<Total, StageError> {
        let ys = ctx.all::<f64>(0)?;
        if let Some(w) = &p.weights
            && w.len() != ys.len()
        {
            return Err(SyntheticError::Weights {
                weights: w.len(),
                items: ys.len(),
            }
            .into());
        }
        let mut sum = 0.0;
        for (i, y) in ys.iter().enumerate() {
            let w = p.weights.as_ref().map(|w| w[i]).unwrap_or(1.0);
            sum += w * y.powi(p.power);
        }
        Ok(Total {
            sum,
            count: ys.len(),
        })
    }
    fn encode(v: &Total) -> Result<Vec<u8>, CodecError> {
        Ok(postcard::to_stdvec(v)?)
    }
    fn decode(b: &[u8]) -> Result<Total, CodecError> {
        Ok(postcard::from_bytes(b)?)
    }
    fn report(v: &Total, ctx: &ReportCtx<'_>) -> CellReport {
        CellReport {
            columns: vec![
                ("sum".into(), format!("{}", v.sum)),
                ("count".into(), v.count.to_string()),
            ],
            files: vec![(
                format!("values/cell-{}.txt", ctx.cell),
                format!("{}\n", v.sum).into_bytes(),
            )],
        }
    }
}
