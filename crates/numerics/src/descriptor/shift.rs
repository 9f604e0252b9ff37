//! Curvature shift (thesis eq. 4.1, section 4.2.1):
//!
//! C(x) = max(k₁(x), 0),   S(x) = m · C(x) / mean(C),
//!
//! added to every column of a per-vertex descriptor: D'(x, j) = D(x, j) + S(x) (the
//! "+ αC(x)" of eq. 3.4 with the normalised S of eq. 4.1; the thesis shifts HKS, SI-HKS,
//! WKS and IWKS alike). k₁ is the maximum principal curvature, computed elsewhere
//! (`geometry`), convex positive.
//!
//! mean(C) is the plain mean over vertices by default, as the thesis writes
//! `mean(C(x))`; `mean = "area-weighted"` uses Σ aₓC(x)/Σ aₓ with the vertex areas. If
//! C ≡ 0 (no positive curvature anywhere) the shift is 0.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::{DescriptorError, invalid};

/// Which mean normalises C.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShiftMean {
    /// (1/n) Σ C(x) (the thesis's `mean`; default).
    Plain,
    /// Σ aₓ C(x) / Σ aₓ with aₓ the mass (vertex area); not from the thesis.
    AreaWeighted,
}

/// Curvature-shift parameters. Defaults: thesis 4.2.1 for SHREC'10 (m = 0.3; the thesis
/// uses 0.5 for SHREC'11 and SHREC'15).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShiftParams {
    /// Apply the shift (thesis: yes, to every descriptor).
    pub enabled: bool,
    /// The mean of S after scaling (thesis: 0.3 / 0.5 / 0.5 for SHREC'10 / '11 / '15).
    pub m: f64,
    /// Plain or area-weighted mean of C (thesis: plain).
    pub mean: ShiftMean,
}

impl Default for ShiftParams {
    fn default() -> Self {
        ShiftParams {
            enabled: true,
            m: 0.3,
            mean: ShiftMean::Plain,
        }
    }
}

impl ShiftParams {
    /// No shift: the plain descriptor.
    pub fn disabled() -> Self {
        ShiftParams {
            enabled: false,
            ..ShiftParams::default()
        }
    }

    /// The thesis's m for a dataset: SHREC'10 → 0.3, SHREC'11 → 0.5, SHREC'15 → 0.5.
    pub fn thesis_m(dataset_year: u32) -> Option<f64> {
        match dataset_year {
            2010 => Some(0.3),
            2011 | 2015 => Some(0.5),
            _ => None,
        }
    }

    /// Check `m`.
    pub fn validate(&self) -> Result<(), DescriptorError> {
        if !(self.m.is_finite() && self.m >= 0.0) {
            return Err(invalid("shift", "m", self.m, "finite and ≥ 0"));
        }
        Ok(())
    }
}

/// S(x) = m·C(x)/mean(C), C = max(k₁, 0), for per-vertex maximum principal curvatures
/// `k1` and vertex areas `mass` (used by the area-weighted mean; its length is checked).
pub fn curvature_shift(
    k1: &[f64],
    mass: &[f64],
    params: &ShiftParams,
) -> Result<Vec<f64>, DescriptorError> {
    params.validate()?;
    if k1.len() != mass.len() {
        return Err(DescriptorError::CurvatureLength {
            curvature: k1.len(),
            vertices: mass.len(),
        });
    }
    if let Some((index, &value)) = k1.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(DescriptorError::NonFiniteCurvature { index, value });
    }
    if let Some((index, &value)) = mass
        .iter()
        .enumerate()
        .find(|(_, m)| !(m.is_finite() && **m > 0.0))
    {
        return Err(DescriptorError::NonPositiveMass { index, value });
    }
    let c: Vec<f64> = k1.iter().map(|&k| k.max(0.0)).collect();
    let mean = match params.mean {
        ShiftMean::Plain => c.iter().sum::<f64>() / (c.len().max(1) as f64),
        ShiftMean::AreaWeighted => {
            let area: f64 = mass.iter().sum();
            c.iter().zip(mass).map(|(c, a)| c * a).sum::<f64>() / area
        }
    };
    if mean <= 0.0 || !mean.is_finite() {
        return Ok(vec![0.0; c.len()]);
    }
    let scale = params.m / mean;
    Ok(c.into_iter().map(|c| c * scale).collect())
}

/// D(x, j) += s(x) for every column j.
pub fn add_to_columns(d: &mut Mat<f64>, s: &[f64]) {
    debug_assert_eq!(d.nrows(), s.len());
    for j in 0..d.ncols() {
        let mut col = d.col_mut(j);
        for (i, &si) in s.iter().enumerate() {
            col[i] += si;
        }
    }
}
