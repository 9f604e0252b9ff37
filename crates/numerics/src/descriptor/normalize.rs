//! Log normalisation (thesis section 7.3) and unit-area rescaling of a spectrum.
//!
//! The thesis says only that log normalisation "rescales values" of log-normally
//! distributed descriptors and that "maximums and minimums are maintained". Two
//! readings are implemented:
//!
//! - `method = "log"` (default): y = ln(x + ε), element-wise, with one fixed ε
//!   (default 1e-12) for every shape. Strictly increasing, so the largest and smallest
//!   entries stay the largest and smallest (our reading of "maintained"); the map does
//!   not depend on the shape, so two shapes' descriptors keep their relative magnitudes.
//!   Any fixed affine map of the logarithm would give the same retrieval (the GMM, Fisher
//!   and super vectors are equivariant to a per-dimension affine change), so none is
//!   applied. An entry with x + ε ≤ 0 is an error naming it.
//! - `method = "range"`: for each column (or the whole matrix) of one shape, with
//!   minimum a and maximum b > a,
//!
//!   y = a + (b − a) · ln(1 + (x − a)/δ) / ln(1 + (b − a)/δ),
//!   δ = a if a > 0, else δ = offset·(b − a).
//!
//!   For positive data (δ = a) this is y = a + (b − a)·ln(x/a)/ln(b/a): the log of x
//!   mapped linearly back onto [a, b], so log-uniform data become uniform. y(a) = a and
//!   y(b) = b exactly; the map is strictly increasing; a constant column is left
//!   unchanged. The map depends on the shape's own a and b, so it discards how large one
//!   shape's values are against another's (docs/point-clouds.md measures what that costs
//!   in retrieval).

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::{DescriptorError, invalid};
use crate::spectrum::Spectrum;

/// Which map (module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogNormMethod {
    /// y = ln(x + ε), the same map for every shape (default).
    Log,
    /// The per-shape minimum- and maximum-preserving map, per `scope`.
    Range,
}

/// Over what the minimum and maximum of `method = "range"` are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogNormScope {
    /// Each descriptor dimension (column) separately (default).
    PerColumn,
    /// The whole T×D matrix at once.
    Whole,
}

/// Log-normalisation parameters. Off by default; the thesis enables it for MFLO
/// descriptors, on every descriptor but the SI-HKS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogNormParams {
    /// Apply it (thesis: for MFLO descriptors only).
    pub enabled: bool,
    /// Also apply it to the SI-HKS (thesis: no).
    pub include_sihks: bool,
    /// `log` (default) or `range` (not from the thesis: its text fixes neither).
    pub method: LogNormMethod,
    /// ε of `method = "log"` (not from the thesis).
    pub epsilon: f64,
    /// `method = "range"`: per column or whole matrix (not from the thesis).
    pub scope: LogNormScope,
    /// `method = "range"`: δ as a fraction of the range when the minimum is ≤ 0 (not from
    /// the thesis).
    pub offset: f64,
}

impl Default for LogNormParams {
    fn default() -> Self {
        LogNormParams {
            enabled: false,
            include_sihks: false,
            method: LogNormMethod::Log,
            epsilon: 1e-12,
            scope: LogNormScope::PerColumn,
            offset: 1e-6,
        }
    }
}

impl LogNormParams {
    /// Enabled, otherwise the defaults (the thesis's MFLO setting).
    pub fn thesis_mflo() -> Self {
        LogNormParams {
            enabled: true,
            ..LogNormParams::default()
        }
    }

    /// Check `epsilon` and `offset`.
    pub fn validate(&self) -> Result<(), DescriptorError> {
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(invalid(
                "log_normalization",
                "epsilon",
                self.epsilon,
                "finite and ≥ 0",
            ));
        }
        if !(self.offset.is_finite() && self.offset > 0.0) {
            return Err(invalid(
                "log_normalization",
                "offset",
                self.offset,
                "finite and > 0",
            ));
        }
        Ok(())
    }
}

/// The `range` map of one block with minimum `a` and maximum `b`.
fn log_map(a: f64, b: f64, offset: f64) -> impl Fn(f64) -> f64 {
    let range = b - a;
    let delta = if a > 0.0 { a } else { offset * range };
    let denom = (range / delta).ln_1p();
    move |x: f64| {
        if range > 0.0 {
            // Clamp the ratio to [0, 1] so round-off cannot leave [a, b].
            let r = ((x - a) / delta).ln_1p() / denom;
            a + range * r.clamp(0.0, 1.0)
        } else {
            x
        }
    }
}

/// Log-normalise `d` in place (see the module documentation for the formulas).
/// Entries must be finite; with `method = "log"`, x + ε must be > 0.
pub fn log_normalize(d: &mut Mat<f64>, params: &LogNormParams) -> Result<(), DescriptorError> {
    params.validate()?;
    super::spectral::check_finite(d)?;
    match params.method {
        LogNormMethod::Log => log_elementwise(d, params.epsilon),
        LogNormMethod::Range => {
            range_normalize(d, params);
            Ok(())
        }
    }
}

/// y = ln(x + ε) for every entry; refuses (before changing anything) an entry with
/// x + ε ≤ 0.
fn log_elementwise(d: &mut Mat<f64>, epsilon: f64) -> Result<(), DescriptorError> {
    for j in 0..d.ncols() {
        for i in 0..d.nrows() {
            let value = d[(i, j)];
            if !(value + epsilon > 0.0) {
                return Err(DescriptorError::NonPositiveLogArgument {
                    row: i,
                    col: j,
                    value,
                    epsilon,
                });
            }
        }
    }
    for j in 0..d.ncols() {
        for i in 0..d.nrows() {
            d[(i, j)] = (d[(i, j)] + epsilon).ln();
        }
    }
    Ok(())
}

/// The per-shape map of `method = "range"`.
fn range_normalize(d: &mut Mat<f64>, params: &LogNormParams) {
    let min_max = |m: &Mat<f64>, cols: std::ops::Range<usize>| {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for j in cols {
            for i in 0..m.nrows() {
                lo = lo.min(m[(i, j)]);
                hi = hi.max(m[(i, j)]);
            }
        }
        (lo, hi)
    };
    match params.scope {
        LogNormScope::PerColumn => {
            for j in 0..d.ncols() {
                let (a, b) = min_max(d, j..j + 1);
                let f = log_map(a, b, params.offset);
                for i in 0..d.nrows() {
                    d[(i, j)] = f(d[(i, j)]);
                }
            }
        }
        LogNormScope::Whole => {
            let (a, b) = min_max(d, 0..d.ncols());
            let f = log_map(a, b, params.offset);
            for j in 0..d.ncols() {
                for i in 0..d.nrows() {
                    d[(i, j)] = f(d[(i, j)]);
                }
            }
        }
    }
}

/// The spectrum and mass of the same shape uniformly scaled to unit surface area
/// A = Σ mass: λ' = λ·A, φ' = φ·√A, M' = M/A (so Φ'ᵀM'Φ' = ΦᵀMΦ). Equivalent to
/// rescaling the vertices by 1/√A before building the operator, for any operator whose
/// W is scale-free and M scales with area (cotangent LBO); the operator stage's default
/// (`operator.unit_area`) normalises every mesh this way before its spectrum.
pub fn rescale_to_unit_area(spectrum: &Spectrum, mass: &[f64]) -> (Spectrum, Vec<f64>) {
    let area: f64 = mass.iter().sum();
    let root = area.sqrt();
    let values = spectrum.values.iter().map(|l| l * area).collect();
    let v = &spectrum.vectors;
    let vectors = Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[(i, j)] * root);
    let mass = mass.iter().map(|m| m / area).collect();
    (Spectrum { values, vectors }, mass)
}
