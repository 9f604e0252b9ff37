//! `spectrum` (per shape): the smallest `k` eigenpairs of W φ = λ M φ (thesis: k = 300
//! on meshes). Keys of `[operator]`: `k`, and `solver = { seed, tol, block_size,
//! dense_below, slices }` (the eigensolver's options, `docs/eigensolver.md`). The
//! eigenvectors are stored in the experiment's precision (`[cache] precision`, f32 by
//! default: 1.2 KB per vertex at k = 300), the eigenvalues in f64.

use super::RetrievalError;
use super::codec::{Reader, Writer, round_to_f32};
use super::operator::OperatorValue;
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{Claim, Ctx, ParamError, Precision, Scope, Stage};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_numerics::spectrum::{EigenOptions, Spectrum, smallest_eigenpairs};

/// Eigensolver options (`[operator] solver = { ... }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSection {
    /// Seed of the random starting blocks (not the cell's seed: spectra are shared
    /// across a seed axis).
    pub seed: u64,
    pub tol: f64,
    pub block_size: usize,
    pub dense_below: usize,
    pub slices: Option<usize>,
}

impl Default for SolverSection {
    fn default() -> Self {
        let d = EigenOptions::default();
        SolverSection {
            seed: d.seed,
            tol: d.tol,
            block_size: d.block_size,
            dense_below: d.dense_below,
            slices: d.slices,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpectrumParams {
    /// Number of eigenpairs.
    pub k: usize,
    pub solver: SolverSection,
}

impl Default for SpectrumParams {
    fn default() -> Self {
        SpectrumParams {
            k: 300,
            solver: SolverSection::default(),
        }
    }
}

pub struct SpectrumStage;

impl Stage for SpectrumStage {
    const NAME: &'static str = "spectrum";
    // 2 (20 Dec): blocked W·X products (another summation order: every spectrum differs
    // from version 1 at round-off level) and, for k ≤ 200, two slices split at 0.54.
    // 3 (20 Dec): the bound search's first round also tries a candidate from tr(M⁻¹W), and
    // σ₀ is factorised later (often inside the first slice, split then at 0.52): where the
    // first candidate is not accepted the bound and the slices differ, and so does every
    // eigenpair at round-off level (meshes at k = 300 are bit-identical).
    // 4 (24 Dec): the pivot guard also measures a pivot against its own row (a shift is
    // no longer nudged off a pivot that is only small against the largest row: badly
    // scaled KLBO masses), and where the uniform slicing gives up the solver re-slices at
    // decades of λ, then falls back to the dense solver; results with residual > 1e-6 are
    // errors. Spectra whose shifts were never nudged are bit-identical.
    const ALGORITHM_VERSION: u32 = 4;
    const SCOPE: Scope = Scope::Item;
    // The eigenvectors are rounded to the storage precision; the eigenvalues stay f64.
    const USES_PRECISION: bool = true;
    const SECTION: &'static str = "operator";
    const CLAIM: Claim = Claim::Keys(&["k", "solver"]);
    const INPUTS: &'static [&'static str] = &["operator"];
    type Params = SpectrumParams;
    type Output = Spectrum;

    fn check(p: &SpectrumParams) -> Result<(), ParamError> {
        if p.k < 2 {
            return Err(ParamError::new(
                "k",
                "at least 2 eigenpairs (descriptors need λ₂)",
            ));
        }
        if !(p.solver.tol.is_finite() && p.solver.tol > 0.0 && p.solver.tol < 1e-2) {
            return Err(ParamError::new("solver.tol", "a number in (0, 0.01)"));
        }
        if p.solver.block_size == 0 {
            return Err(ParamError::new("solver.block_size", "at least 1"));
        }
        if p.solver.slices == Some(0) {
            return Err(ParamError::new("solver.slices", "at least 1"));
        }
        Ok(())
    }

    fn compute(p: &SpectrumParams, ctx: &Ctx<'_>) -> Result<Spectrum, StageError> {
        let op = &ctx.one::<OperatorValue>(0)?.operator;
        let n = op.mass.len();
        if p.k > n {
            return Err(RetrievalError::TooManyEigenpairs {
                k: p.k,
                vertices: n,
            }
            .into());
        }
        let options = EigenOptions {
            seed: p.solver.seed,
            tol: p.solver.tol,
            block_size: p.solver.block_size,
            dense_below: p.solver.dense_below,
            slices: p.solver.slices,
            ..EigenOptions::default()
        };
        let (mut spectrum, _) = smallest_eigenpairs(&op.stiffness, &op.mass, p.k, &options)
            .map_err(RetrievalError::Eigensolver)?;
        if ctx.precision == Precision::F32 {
            round_to_f32(&mut spectrum.vectors);
        }
        Ok(spectrum)
    }

    fn encode(v: &Spectrum) -> Result<Vec<u8>, CodecError> {
        let mut w = Writer::default();
        w.f64s(&v.values).mat(&v.vectors);
        Ok(w.finish())
    }

    fn decode(b: &[u8]) -> Result<Spectrum, CodecError> {
        let mut r = Reader::new(b);
        let values = r.f64s()?;
        let vectors = r.mat()?;
        r.end()?;
        if vectors.ncols() != values.len() {
            return Err(CodecError::Invalid(
                "spectrum with inconsistent sizes".into(),
            ));
        }
        Ok(Spectrum { values, vectors })
    }
}
