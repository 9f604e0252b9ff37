//! Heat Kernel Signature (Sun et al. 2009; thesis eq. 2.9 and section 4.2.1):
//! HKS(x, t) = Σᵢ e^(−λᵢ t) φᵢ(x)², with M-orthonormal φ, sampled at `samples` times
//! log-spaced in [4 ln10 / λ_max, 4 ln10 / λ_f].

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::spectral::{self, Prepared};
use super::{DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, invalid};

/// The constant of Sun et al.'s time range, 4 ln 10: at t = 4 ln10/λ the factor e^(−λt)
/// is 10⁻⁴.
pub const SUN_TIME_CONSTANT: f64 = 4.0 * std::f64::consts::LN_10;

/// Where the heat times are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TimeGrid {
    /// Log-spaced in [4 ln10/λ_max, 4 ln10/λ_f] (thesis 4.2.1, after Sun et al.'s code);
    /// it moves with the spectrum, so a uniformly scaled shape gets scaled times.
    Adaptive {},
    /// Log-spaced in the fixed interval [t_min, t_max] (not from the thesis; e.g.
    /// Bronstein and Kokkinos's t = 2^τ, τ = 1, 1+1/16, …, 25 is `t_min = 2`,
    /// `t_max = 2^25`, 385 samples).
    LogSpaced { t_min: f64, t_max: f64 },
}

impl TimeGrid {
    pub(crate) fn validate(&self, descriptor: &'static str) -> Result<(), DescriptorError> {
        if let TimeGrid::LogSpaced { t_min, t_max } = *self {
            if !(t_min.is_finite() && t_min > 0.0) {
                return Err(invalid(descriptor, "times.t_min", t_min, "finite and > 0"));
            }
            if !(t_max.is_finite() && t_max >= t_min) {
                return Err(invalid(
                    descriptor,
                    "times.t_max",
                    t_max,
                    "finite and ≥ t_min",
                ));
            }
        }
        Ok(())
    }

    /// The `samples` times for this spectrum, ascending.
    pub fn times(&self, p: &Prepared<'_>, samples: usize) -> Vec<f64> {
        match *self {
            TimeGrid::Adaptive {} => spectral::logspace(
                SUN_TIME_CONSTANT / p.lambda_max,
                SUN_TIME_CONSTANT / p.lambda_f,
                samples,
            ),
            TimeGrid::LogSpaced { t_min, t_max } => spectral::logspace(t_min, t_max, samples),
        }
    }

    /// The `samples` times tⱼ for this spectrum and the heat values
    /// H(x, j) = Σᵢ e^(−λᵢ tⱼ) φᵢ(x)² (zero modes contribute φᵢ(x)²).
    pub(crate) fn heat(&self, p: &Prepared<'_>, samples: usize) -> (Vec<f64>, Mat<f64>) {
        let times = self.times(p, samples);
        let filters = Mat::from_fn(p.k(), times.len(), |i, j| (-p.values[i] * times[j]).exp());
        let h = spectral::filter_product(p.vectors, filters.as_ref());
        (times, h)
    }
}

/// Optional rescaling of the HKS columns. The default is the plain formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HksScaling {
    /// HKS(x, t) = Σᵢ e^(−λᵢt) φᵢ(x)² (eq. 2.9).
    None,
    /// HKS(x, t) / Z(t) with the heat trace Z(t) = Σᵢ e^(−λᵢt) = ∫ HKS(x, t) dA (the
    /// column normalisation of Sun et al.'s code); not from the thesis.
    HeatTrace,
}

/// Heat Kernel Signature parameters. Defaults: thesis 4.2.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HksParams {
    /// Number of time samples (thesis: 100).
    pub samples: usize,
    /// Time sampling (thesis: adaptive, [4 ln10/λ_max, 4 ln10/λ_f]).
    pub times: TimeGrid,
    /// Column rescaling (default none: the plain formula).
    pub scaling: HksScaling,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl Default for HksParams {
    fn default() -> Self {
        HksParams {
            samples: 100,
            times: TimeGrid::Adaptive {},
            scaling: HksScaling::None,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

impl Descriptor for HksParams {
    fn name(&self) -> &'static str {
        "hks"
    }

    fn zero_tolerance(&self) -> f64 {
        self.zero_tolerance
    }

    fn check_options(&self) -> Result<(), DescriptorError> {
        if self.samples < 1 {
            return Err(invalid("hks", "samples", self.samples, "≥ 1"));
        }
        self.times.validate("hks")
    }

    fn dims(&self, _eigenvalues: &[f64]) -> usize {
        self.samples
    }

    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        _ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        let (times, mut h) = self.times.heat(p, self.samples);
        if self.scaling == HksScaling::HeatTrace {
            for (j, &t) in times.iter().enumerate() {
                // Fixed-order sum; every term is > 0 and the zero modes give ≥ 1 when present.
                let z: f64 = p.values.iter().map(|&l| (-l * t).exp()).sum();
                let inv = 1.0 / z;
                let mut col = h.col_mut(j);
                for i in 0..col.nrows() {
                    col[i] *= inv;
                }
            }
        }
        spectral::check_finite(&h)?;
        Ok(h)
    }
}
