//! Improved Wave Kernel Signature (Limberger and Wilson 2015; thesis eq. 3.4 and
//! section 4.2.1): the WKS with cube-root instead of logarithmic eigenvalue scaling.
//!
//! eⱼ = linspace(∛λ_f, ∛λ_max, N)ⱼ,   σ = variance · (e_max − e_min)/(N − 1),
//! wᵢ(e) = exp(−(e − ∛λᵢ)² / (2σ²))   (zero modes: ∛0 = 0, kept as eq. 3.4's sum runs
//! over every k, unless `include_zero_modes = false`),
//! IWKS(x, e) = Σᵢ φᵢ(x)² wᵢ(e) / Σᵢ wᵢ(e)   (the division only when `normalize`).
//!
//! The curvature term αC(x) of eq. 3.4 is the shift of eq. 4.1, applied by
//! [`super::DescriptorParams`] to every descriptor; it is not part of this function.

use serde::{Deserialize, Serialize};

use super::DEFAULT_ZERO_TOLERANCE;
use super::spectral::Prepared;
use super::wks::{Band, BandPass, band_of};

/// IWKS parameters. Defaults: thesis 4.2.1 for SHREC'10 (variance 5; the thesis uses 2.5
/// for SHREC'11 and 3.75 for SHREC'15).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IwksParams {
    /// Number of energies N (thesis: 100).
    pub energies: usize,
    /// σ in units of the energy step (thesis: iwksvar = 5 / 2.5 / 3.75 for SHREC'10/'11/'15).
    pub variance: f64,
    /// Divide each energy's column by Σᵢ wᵢ(e), as the WKS code does (eq. 3.4 as printed
    /// has no division; see docs/descriptors.md for why the default is true).
    pub normalize: bool,
    /// Keep the zero modes (∛0 = 0) in the sum, as eq. 3.4 does (default true).
    pub include_zero_modes: bool,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl Default for IwksParams {
    fn default() -> Self {
        IwksParams {
            energies: 100,
            variance: 5.0,
            normalize: true,
            include_zero_modes: true,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

impl IwksParams {
    /// The thesis's IWKS variance for a dataset: SHREC'10 → 5, SHREC'11 → 2.5,
    /// SHREC'15 → 3.75 (section 4.2.1).
    pub fn thesis_variance(dataset_year: u32) -> Option<f64> {
        match dataset_year {
            2010 => Some(5.0),
            2011 => Some(2.5),
            2015 => Some(3.75),
            _ => None,
        }
    }
}

impl BandPass for IwksParams {
    const NAME: &'static str = "iwks";

    fn band(&self) -> Band {
        band_of!(self)
    }

    /// [∛λ_f, ∛λ_max].
    fn bounds(&self, p: &Prepared<'_>) -> (f64, f64) {
        (p.lambda_f.cbrt(), p.lambda_max.cbrt())
    }

    /// ∛λ (∛0 = 0 for zero modes, dropped only if `include_zero_modes` is false).
    fn position(&self, lambda: f64, is_zero: bool) -> Option<f64> {
        if is_zero && !self.include_zero_modes {
            None
        } else {
            Some(lambda.cbrt())
        }
    }
}
