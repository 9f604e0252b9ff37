//! Thesis figures that are analyses rather than retrieval scores:
//!
//! - [`eigen_scaling`]: Figure 3.3, the same-class eigenvalue differences under several
//!   scalings with the normalised fitting error E2 of a normal distribution (eq. 3.2).
//! - [`gmm_residuals`]: Figures 4.3/4.4, histograms of single descriptor columns fitted by
//!   1-D Gaussian mixtures, and the residual R (eq. 4.13) against the number of components.
//! - [`signatures`]: one shape's HKS, SI-HKS, WKS and IWKS from one spectrum, each through
//!   [`gmm_residuals`] ([`signature_residuals`]), the thesis's figures and plateaus per
//!   operator, and how R levels off ([`Plateau`]).
//!
//! Pure numerics: slices and faer matrices in, plain result structs out; no I/O.

pub mod eigen_scaling;
pub mod gmm_residuals;
pub mod signatures;

pub use eigen_scaling::{
    EigenScalingParams, EigenScalingResult, Scaling, ScalingResult, eigen_scaling,
    scaled_differences,
};
pub use gmm_residuals::{
    FeatureFit, GmmResidualParams, GmmResidualResult, gmm_residuals, normal_mixture_density,
    normal_sample_floor, residual,
};
pub use signatures::{
    FIGURE_DESCRIPTORS, PLATEAU_FROM, Plateau, SignatureOptions, ThesisGmmFigures, seed_offset,
    signature_params, signature_residuals, thesis_gmm_figures, thesis_plateau,
};

use crate::descriptor::DescriptorError;
use crate::dictionary::DictionaryError;

/// Errors of the figure analyses; each names the shape / feature / parameter at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FigureError {
    /// A parameter is out of range.
    #[error("invalid figure parameter `{field}`: {reason}")]
    InvalidParam { field: &'static str, reason: String },
    /// Fewer than two shapes: there is no same-class pair.
    #[error("{shapes} shape(s) given: same-class differences need at least 2")]
    TooFewShapes { shapes: usize },
    /// A shape's eigenvalue vector is shorter than `skip_first + 1`.
    #[error("shape {shape} has {len} eigenvalues, expected {expected}")]
    SpectrumLength {
        shape: usize,
        len: usize,
        expected: usize,
    },
    /// NaN or ±∞ in an input.
    #[error("non-finite value {value} at {what} {index} (row/shape), column/eigenvalue {col}")]
    NonFinite {
        what: &'static str,
        index: usize,
        col: usize,
        value: f64,
    },
    /// No eigenvalue index left after dropping the skipped and non-positive ones.
    #[error(
        "no usable eigenvalues: every index from {skip_first} on has a non-positive value in some shape"
    )]
    NoUsableEigenvalues { skip_first: usize },
    /// All values to histogram are equal (e.g. identical spectra): no spread, no normal
    /// fit, no histogram range.
    #[error("{what}: all {count} values equal {value}, the histogram and the fit are undefined")]
    Degenerate {
        what: String,
        count: usize,
        value: f64,
    },
    /// A feature index beyond the descriptor's columns.
    #[error("feature index {index} out of range: the descriptor has {columns} columns")]
    FeatureIndex { index: usize, columns: usize },
    /// A signature's descriptor could not be computed.
    #[error("{descriptor}: {source}")]
    Descriptor {
        descriptor: &'static str,
        source: DescriptorError,
    },
    /// The analysis of a signature's descriptor failed.
    #[error("{descriptor}: {source}")]
    Signature {
        descriptor: &'static str,
        source: Box<FigureError>,
    },
    /// The GMM fit of a feature failed.
    #[error("GMM fit of feature {feature} with {components} components: {source}")]
    Gmm {
        feature: usize,
        components: usize,
        source: DictionaryError,
    },
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> FigureError {
    FigureError::InvalidParam {
        field,
        reason: reason.into(),
    }
}

/// An equal-width histogram over `[lo, hi]` (the data's range); bin j is
/// `[lo + j·w, lo + (j+1)·w)`, the last bin also holds `hi`.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    pub lo: f64,
    pub hi: f64,
    /// Number of values in each bin.
    pub counts: Vec<u64>,
}

impl Histogram {
    /// Bin the values over their own range. `None` when there are none or they are all
    /// equal (no range) or `bins == 0`.
    pub fn of(values: &[f64], bins: usize) -> Option<Histogram> {
        if bins == 0 || values.is_empty() {
            return None;
        }
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !(hi > lo) {
            return None;
        }
        let mut counts = vec![0u64; bins];
        let scale = bins as f64 / (hi - lo);
        for &v in values {
            let j = (((v - lo) * scale) as usize).min(bins - 1);
            counts[j] += 1;
        }
        Some(Histogram { lo, hi, counts })
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.counts.len()
    }

    /// Bin width.
    pub fn width(&self) -> f64 {
        (self.hi - self.lo) / self.counts.len() as f64
    }

    /// Midpoint of bin j.
    pub fn centre(&self, j: usize) -> f64 {
        self.lo + (j as f64 + 0.5) * self.width()
    }

    /// Total count.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Bin heights as a density (count / (total · width)): integrates to 1.
    pub fn density(&self) -> Vec<f64> {
        let norm = self.total() as f64 * self.width();
        self.counts.iter().map(|&c| c as f64 / norm).collect()
    }
}

/// Density of N(mean, var) at x.
pub(crate) fn normal_pdf(x: f64, mean: f64, var: f64) -> f64 {
    let z = x - mean;
    (-0.5 * z * z / var).exp() / (2.0 * std::f64::consts::PI * var).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_by_hand() {
        let h = Histogram::of(&[0.0, 0.1, 0.5, 0.99, 1.0], 2).unwrap();
        assert_eq!(h.counts, vec![2, 3]);
        assert_eq!(h.width(), 0.5);
        assert_eq!(h.centre(0), 0.25);
        let d = h.density();
        assert!((d[0] - 2.0 / 2.5).abs() < 1e-15 && (d[1] - 3.0 / 2.5).abs() < 1e-15);
        assert!(Histogram::of(&[3.0, 3.0], 4).is_none());
        assert!(Histogram::of(&[], 4).is_none());
    }

    #[test]
    fn normal_pdf_at_zero() {
        assert!((normal_pdf(0.0, 0.0, 1.0) - 0.398_942_280_401_432_7).abs() < 1e-15);
        assert!(
            (normal_pdf(3.0, 1.0, 4.0) - 0.398_942_280_401_432_7 / 2.0 * (-0.5f64).exp()).abs()
                < 1e-15
        );
    }
}
