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
use super::{DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, invalid};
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

/// The options shared by the band-pass descriptors (WKS, IWKS).
#[derive(Debug, Clone, Copy)]
pub struct Band {
    /// Number of energies N.
    pub energies: usize,
    /// σ in units of the energy step.
    pub variance: f64,
    /// Divide each energy's column by Σᵢ wᵢ(e).
    pub normalize: bool,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode.
    pub zero_tolerance: f64,
}

/// The [`Band`] of a band-pass descriptor's parameter struct, which names the shared
/// options alike (`energies`, `variance`, `normalize`, `zero_tolerance`).
macro_rules! band_of {
    ($params:expr) => {
        Band::new(
            $params.energies,
            $params.variance,
            $params.normalize,
            $params.zero_tolerance,
        )
    };
}
pub(crate) use band_of;

impl Band {
    pub fn new(energies: usize, variance: f64, normalize: bool, zero_tolerance: f64) -> Band {
        Band {
            energies,
            variance,
            normalize,
            zero_tolerance,
        }
    }

    /// Check `energies` and `variance` (`zero_tolerance` is checked by
    /// [`Descriptor::validate`]).
    fn check(&self, descriptor: &'static str) -> Result<(), DescriptorError> {
        if self.energies < 2 {
            return Err(invalid(descriptor, "energies", self.energies, "≥ 2"));
        }
        if !(self.variance.is_finite() && self.variance > 0.0) {
            let v = self.variance;
            return Err(invalid(descriptor, "variance", v, "finite and > 0"));
        }
        Ok(())
    }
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

/// A band-pass descriptor (WKS, IWKS): its options, its energy axis and where each
/// eigenpair sits on it. Its [`Descriptor`] implementation is this module's.
pub trait BandPass {
    /// The descriptor's name, as [`Descriptor::name`].
    const NAME: &'static str;
    /// The shared options.
    fn band(&self) -> Band;
    /// The energy axis [e_min, e_max] for `p`'s spectrum.
    fn bounds(&self, p: &Prepared<'_>) -> (f64, f64);
    /// An eigenpair's position on the energy axis (`lambda` its eigenvalue, `is_zero`
    /// whether it is a zero mode); `None` gives it weight 0.
    fn position(&self, lambda: f64, is_zero: bool) -> Option<f64>;

    /// The energies eⱼ of the descriptor's columns for this spectrum.
    fn column_energies(
        &self,
        spectrum: &Spectrum,
        mass: &[f64],
    ) -> Result<Vec<f64>, DescriptorError>
    where
        Self: Sized,
    {
        self.validate()?;
        let p = spectral::prepare(spectrum, mass, self.band().zero_tolerance, Self::NAME)?;
        Ok(grid(self, &p).samples())
    }
}

/// The energy grid of `d` for `p`'s spectrum.
fn grid<D: BandPass>(d: &D, p: &Prepared<'_>) -> EnergyGrid {
    let Band {
        energies,
        variance,
        normalize,
        ..
    } = d.band();
    let (e_min, e_max) = d.bounds(p);
    EnergyGrid {
        e_min,
        e_max,
        energies,
        variance,
        normalize,
    }
}

impl<D: BandPass> Descriptor for D {
    fn name(&self) -> &'static str {
        D::NAME
    }

    fn zero_tolerance(&self) -> f64 {
        self.band().zero_tolerance
    }

    fn check_options(&self) -> Result<(), DescriptorError> {
        self.band().check(D::NAME)
    }

    fn dims(&self, _eigenvalues: &[f64]) -> usize {
        self.band().energies
    }

    /// [`band_pass`] on the descriptor's grid.
    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        _ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        let positions: Vec<Option<f64>> = p
            .values
            .iter()
            .zip(&p.is_zero)
            .map(|(&l, &z)| self.position(l, z))
            .collect();
        band_pass(D::NAME, p, &positions, grid(self, p))
    }
}

impl BandPass for WksParams {
    const NAME: &'static str = "wks";

    fn band(&self) -> Band {
        band_of!(self)
    }

    /// [`WksEnergyRange::bounds`] with these parameters.
    fn bounds(&self, p: &Prepared<'_>) -> (f64, f64) {
        self.energy_range.bounds(p.lambda_f, p.lambda_max)
    }

    /// ln λ. Zero modes: ln 0 = −∞, weight exactly 0 (eq. 2.17 in the limit; Aubry et
    /// al.'s code clamps λ to 1e-6, which gives them a weight below 1e-300 at these
    /// energies).
    fn position(&self, lambda: f64, is_zero: bool) -> Option<f64> {
        if is_zero { None } else { Some(lambda.ln()) }
    }
}
