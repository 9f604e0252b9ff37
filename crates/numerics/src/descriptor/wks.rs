//! Wave Kernel Signature (Aubry, Schlickewei and Cremers 2011; thesis eq. 2.16–2.17 and
//! section 4.2.1), with the filter width and per-energy normalisation of Aubry et al.'s
//! published code:
//!
//! eⱼ = linspace(ln λ_f, ln λ_max, N)ⱼ,   σ = variance · (e_max − e_min)/(N − 1),
//! wᵢ(e) = exp(−(e − ln λᵢ)² / (2σ²))    (zero modes: ln 0 = −∞, wᵢ = 0),
//! WKS(x, e) = Σᵢ φᵢ(x)² wᵢ(e) / Σᵢ wᵢ(e)   (the division only when `normalize`).

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::spectral::{self, Prepared};
use super::{
    DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, check_zero_tolerance,
    invalid, validated_spectrum,
};
use crate::spectrum::Spectrum;

/// Upper end of the WKS energy range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WksEnergyRange {
    /// [ln λ_f, ln λ_max] (thesis 4.2.1 and eq. 2.17).
    Thesis,
    /// [ln λ_f, ln(λ_max)/1.02], as Aubry et al.'s code writes it (not from the thesis;
    /// note the divisor acts on the log, so it is not scale-invariant).
    AubryCode,
}

/// WKS parameters. Defaults: thesis 4.2.1 (100 energies, variance 6) and Aubry et al.'s
/// code (σ relative to the energy step, normalisation by the filter weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WksParams {
    /// Number of energies N (thesis: 100).
    pub energies: usize,
    /// σ in units of the energy step (thesis: wksvar = 6).
    pub variance: f64,
    /// Divide each energy's column by Σᵢ wᵢ(e) (Aubry et al.'s code: true).
    pub normalize: bool,
    /// Energy range (default: the thesis's).
    pub energy_range: WksEnergyRange,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl WksEnergyRange {
    /// The WKS energy axis [e_min, e_max] = [ln λ_f, ln λ_max] (or ln(λ_max)/1.02 for
    /// [`WksEnergyRange::AubryCode`]), λ_f the smallest non-zero eigenvalue.
    pub fn bounds(self, lambda_f: f64, lambda_max: f64) -> (f64, f64) {
        let e_max = match self {
            WksEnergyRange::Thesis => lambda_max.ln(),
            WksEnergyRange::AubryCode => lambda_max.ln() / 1.02,
        };
        (lambda_f.ln(), e_max)
    }
}

impl Default for WksParams {
    fn default() -> Self {
        WksParams {
            energies: 100,
            variance: 6.0,
            normalize: true,
            energy_range: WksEnergyRange::Thesis,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

/// Validate the parameters shared by the WKS and the IWKS.
pub(crate) fn validate_band_pass(
    descriptor: &'static str,
    energies: usize,
    variance: f64,
    zero_tolerance: f64,
) -> Result<(), DescriptorError> {
    if energies < 2 {
        return Err(invalid(descriptor, "energies", energies, "≥ 2"));
    }
    if !(variance.is_finite() && variance > 0.0) {
        return Err(invalid(descriptor, "variance", variance, "finite and > 0"));
    }
    check_zero_tolerance(descriptor, zero_tolerance)
}

/// Energy sampling and filter width of a band-pass descriptor.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EnergyGrid {
    pub e_min: f64,
    pub e_max: f64,
    pub energies: usize,
    pub variance: f64,
    pub normalize: bool,
}

impl EnergyGrid {
    /// The energies of the output columns, `linspace(e_min, e_max, energies)`.
    pub(crate) fn samples(&self) -> Vec<f64> {
        spectral::linspace(self.e_min, self.e_max, self.energies)
    }
}

/// The band-pass filter product shared by the WKS and IWKS.
///
/// `positions[i]` is eigenpair i's position on the energy axis (ln λ or ∛λ), `None` for an
/// eigenpair with zero weight. Energies are `linspace(e_min, e_max, energies)` and
/// σ = variance·(e_max − e_min)/(energies − 1).
pub(crate) fn band_pass(
    descriptor: &'static str,
    p: &Prepared<'_>,
    positions: &[Option<f64>],
    grid: EnergyGrid,
) -> Result<Mat<f64>, DescriptorError> {
    let EnergyGrid {
        e_min,
        e_max,
        energies,
        variance,
        normalize,
    } = grid;
    if e_max <= e_min || !e_max.is_finite() || !e_min.is_finite() {
        return Err(DescriptorError::DegenerateRange {
            descriptor,
            low: e_min,
            high: e_max,
        });
    }
    let e = grid.samples();
    let sigma = variance * (e_max - e_min) / ((energies - 1) as f64);
    let two_s2 = 2.0 * sigma * sigma;
    let k = p.k();
    let mut filters = Mat::<f64>::zeros(k, energies);
    for (j, &ej) in e.iter().enumerate() {
        // Exponents −(e − pᵢ)²/(2σ²). Normalised: shift by the largest exponent before
        // exponentiating (the shift cancels in the ratio, and no column can underflow to 0).
        let shift = if normalize {
            positions
                .iter()
                .flatten()
                .map(|&pi| -(ej - pi).powi(2) / two_s2)
                .fold(f64::NEG_INFINITY, f64::max)
        } else {
            0.0
        };
        let mut total = 0.0;
        for (i, pos) in positions.iter().enumerate() {
            if let Some(pi) = *pos {
                let w = (-(ej - pi).powi(2) / two_s2 - shift).exp();
                filters[(i, j)] = w;
                total += w;
            }
        }
        if normalize {
            // total ≥ 1 (the largest weight is exp(0)).
            let inv = 1.0 / total;
            for i in 0..k {
                filters[(i, j)] *= inv;
            }
        }
    }
    let out = spectral::filter_product(p.vectors, filters.as_ref());
    spectral::check_finite(&out)?;
    Ok(out)
}

/// A band-pass descriptor (WKS, IWKS): its energy grid and where each eigenpair sits on
/// the energy axis; [`band_compute`] and [`band_energies`] do the rest.
pub(crate) trait BandPass: Descriptor {
    fn zero_tolerance(&self) -> f64;
    /// The energy grid for `p`'s spectrum.
    fn grid(&self, p: &Prepared<'_>) -> EnergyGrid;
    /// An eigenpair's position on the energy axis (`lambda` its eigenvalue, `is_zero`
    /// whether it is a zero mode); `None` gives it weight 0.
    fn position(&self, lambda: f64, is_zero: bool) -> Option<f64>;
}

/// `Descriptor::compute` of a band-pass descriptor: [`band_pass`] on its grid.
pub(crate) fn band_compute<D: BandPass>(
    d: &D,
    spectrum: &Spectrum,
    ctx: &DescriptorContext,
) -> Result<Mat<f64>, DescriptorError> {
    let p = validated_spectrum(d, spectrum, ctx, d.zero_tolerance())?;
    let positions: Vec<Option<f64>> = p
        .values
        .iter()
        .zip(&p.is_zero)
        .map(|(&l, &z)| d.position(l, z))
        .collect();
    band_pass(d.name(), &p, &positions, d.grid(&p))
}

/// The energies of a band-pass descriptor's columns for this spectrum.
pub(crate) fn band_energies<D: BandPass>(
    d: &D,
    spectrum: &Spectrum,
    mass: &[f64],
) -> Result<Vec<f64>, DescriptorError> {
    let p = validated_spectrum(d, spectrum, &DescriptorContext { mass }, d.zero_tolerance())?;
    Ok(d.grid(&p).samples())
}

impl BandPass for WksParams {
    fn zero_tolerance(&self) -> f64 {
        self.zero_tolerance
    }

    /// [`WksEnergyRange::bounds`] with these parameters.
    fn grid(&self, p: &Prepared<'_>) -> EnergyGrid {
        let (e_min, e_max) = self.energy_range.bounds(p.lambda_f, p.lambda_max);
        EnergyGrid {
            e_min,
            e_max,
            energies: self.energies,
            variance: self.variance,
            normalize: self.normalize,
        }
    }

    /// ln λ. Zero modes: ln 0 = −∞, weight exactly 0 (eq. 2.17 in the limit; Aubry et
    /// al.'s code clamps λ to 1e-6, which gives them a weight below 1e-300 at these
    /// energies).
    fn position(&self, lambda: f64, is_zero: bool) -> Option<f64> {
        if is_zero { None } else { Some(lambda.ln()) }
    }
}

impl WksParams {
    /// The energies eⱼ (on the ln λ axis) of the descriptor's columns for this spectrum.
    pub fn energies(&self, spectrum: &Spectrum, mass: &[f64]) -> Result<Vec<f64>, DescriptorError> {
        band_energies(self, spectrum, mass)
    }
}

impl Descriptor for WksParams {
    fn name(&self) -> &'static str {
        "wks"
    }

    fn validate(&self) -> Result<(), DescriptorError> {
        validate_band_pass("wks", self.energies, self.variance, self.zero_tolerance)
    }

    fn dims(&self, _eigenvalues: &[f64]) -> usize {
        self.energies
    }

    fn compute(
        &self,
        spectrum: &Spectrum,
        ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        band_compute(self, spectrum, ctx)
    }
}
