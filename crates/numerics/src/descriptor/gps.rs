//! Global Point Signature (Rustamov 2007; thesis eq. 2.7):
//! GPS(x) = (φᵢ(x)/√λᵢ)ᵢ over the non-zero eigenpairs in the spectrum's (ascending) order.
//!
//! Eq. 2.7 starts at λ₁; on a closed shape λ₁ = 0 and 1/√λ₁ is infinite, so, as Rustamov
//! does, the zero modes (the constant function of each connected component) are left out.
//! The GPS inherits the arbitrary sign (and, for repeated eigenvalues, rotation) of the
//! eigenvectors: it is not comparable across shapes without sign correction.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::spectral::{self, Prepared};
use super::{
    DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, check_count, take_count,
};

/// GPS parameters (the thesis gives none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpsParams {
    /// Number of non-zero eigenpairs used; `None` (default): all of them.
    pub count: Option<usize>,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl Default for GpsParams {
    fn default() -> Self {
        GpsParams {
            count: None,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

impl Descriptor for GpsParams {
    fn name(&self) -> &'static str {
        "gps"
    }

    fn zero_tolerance(&self) -> f64 {
        self.zero_tolerance
    }

    fn check_options(&self) -> Result<(), DescriptorError> {
        check_count("gps", self.count)
    }

    fn dims(&self, eigenvalues: &[f64]) -> usize {
        self.count
            .unwrap_or_else(|| spectral::nonzero_count(eigenvalues, self.zero_tolerance))
    }

    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        _ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        let nonzero: Vec<usize> = (0..p.k()).filter(|&i| !p.is_zero[i]).collect();
        let count = take_count("gps", "non-zero eigenpairs", self.count, nonzero.len())?;
        let scale: Vec<f64> = nonzero[..count]
            .iter()
            .map(|&i| 1.0 / p.values[i].sqrt())
            .collect();
        Ok(Mat::from_fn(p.n(), count, |x, j| {
            p.vectors[(x, nonzero[j])] * scale[j]
        }))
    }
}
