//! ShapeDNA (Reuter, Wolter and Peinecke 2006; thesis eq. 2.6): the ascending eigenvalues
//! 0 ≤ λ₁ ≤ λ₂ ≤ … as one vector per shape, normalised for scale.
//!
//! The thesis prints the raw eigenvalues (eq. 2.6) and calls them scale-dependent only
//! implicitly; Reuter et al. normalise them. The default here is Reuter et al.'s surface
//! area normalisation λᵢ·A, A = Σ M (the eigenvalues of the same shape scaled to unit
//! area; by Weyl's law λₙ·A ≈ 4πn). Zero modes are reported as exactly 0.
//!
//! Shape-level: the output is a single row (1 × D), not one row per vertex.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::spectral::Prepared;
use super::{
    DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, check_count, take_count,
};

/// How ShapeDNA removes scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeDnaNormalization {
    /// λᵢ · A, A = Σ mass (Reuter et al. 2006; default).
    Area,
    /// λᵢ / λ_f, λ_f the first non-zero eigenvalue (also in Reuter et al. 2006).
    FirstNonZero,
    /// The raw eigenvalues of eq. 2.6.
    None,
}

/// ShapeDNA parameters (the thesis gives none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeDnaParams {
    /// Number of eigenvalues, from λ₁ (zero modes included, as in eq. 2.6); `None`
    /// (default): all k.
    pub count: Option<usize>,
    /// Scale normalisation (default: area).
    pub normalization: ShapeDnaNormalization,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl Default for ShapeDnaParams {
    fn default() -> Self {
        ShapeDnaParams {
            count: None,
            normalization: ShapeDnaNormalization::Area,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

impl Descriptor for ShapeDnaParams {
    fn name(&self) -> &'static str {
        "shapedna"
    }

    fn zero_tolerance(&self) -> f64 {
        self.zero_tolerance
    }

    fn check_options(&self) -> Result<(), DescriptorError> {
        check_count("shapedna", self.count)
    }

    fn per_vertex(&self) -> bool {
        false
    }

    fn dims(&self, eigenvalues: &[f64]) -> usize {
        self.count.unwrap_or(eigenvalues.len())
    }

    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        let count = take_count("shapedna", "eigenvalues", self.count, p.k())?;
        let mut values = p.values.clone();
        values.sort_by(f64::total_cmp);
        let factor = match self.normalization {
            ShapeDnaNormalization::Area => ctx.mass.iter().sum::<f64>(),
            ShapeDnaNormalization::FirstNonZero => 1.0 / p.lambda_f,
            ShapeDnaNormalization::None => 1.0,
        };
        Ok(Mat::from_fn(1, count, |_, j| values[j] * factor))
    }
}
