//! Scale-Invariant Heat Kernel Signature (Bronstein and Kokkinos 2010; thesis eq.
//! 2.10–2.14 and section 4.2.1).
//!
//! With hⱼ(x) = HKS(x, tⱼ) at `samples` log-spaced times (the HKS grid), the descriptor is
//! |DFT(Δ ln h)| at the first `frequencies` frequencies:
//!
//! dⱼ(x) = ln hⱼ₊₁(x) − ln hⱼ(x),   j = 0 … N−1, N = samples − 1,
//! SIHKS(x, ω) = |Σⱼ dⱼ(x) e^(−2πi ωj/N)|,   ω = 0 … frequencies − 1.
//!
//! Scaling the shape by β multiplies h by β⁻² (removed by the log and difference) and
//! shifts it in log-time (removed by the modulus of the DFT, up to what enters and leaves
//! the finite window). With the default adaptive grid the times move with the spectrum,
//! so the descriptor is invariant up to round-off.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use serde::{Deserialize, Serialize};

use super::hks::TimeGrid;
use super::spectral::{self, Prepared};
use super::{DEFAULT_ZERO_TOLERANCE, Descriptor, DescriptorContext, DescriptorError, invalid};

/// SI-HKS parameters. Defaults: thesis 4.2.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SiHksParams {
    /// Number of HKS time samples (thesis: 100, the HKS's).
    pub samples: usize,
    /// Time sampling (thesis: adaptive, as the HKS).
    pub times: TimeGrid,
    /// Number of DFT moduli kept, from frequency 0 (thesis: 15).
    pub frequencies: usize,
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode (not from the thesis).
    pub zero_tolerance: f64,
}

impl Default for SiHksParams {
    fn default() -> Self {
        SiHksParams {
            samples: 100,
            times: TimeGrid::Adaptive {},
            frequencies: 15,
            zero_tolerance: DEFAULT_ZERO_TOLERANCE,
        }
    }
}

impl Descriptor for SiHksParams {
    fn name(&self) -> &'static str {
        "sihks"
    }

    fn zero_tolerance(&self) -> f64 {
        self.zero_tolerance
    }

    fn check_options(&self) -> Result<(), DescriptorError> {
        if self.samples < 2 {
            return Err(invalid("sihks", "samples", self.samples, "≥ 2"));
        }
        if self.frequencies < 1 || self.frequencies > self.samples - 1 {
            return Err(invalid(
                "sihks",
                "frequencies",
                self.frequencies,
                "in 1 ..= samples − 1 (the DFT length)",
            ));
        }
        self.times.validate("sihks")
    }

    fn dims(&self, _eigenvalues: &[f64]) -> usize {
        self.frequencies
    }

    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        _ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        let (_, mut h) = self.times.heat(p, self.samples);
        let n = h.nrows();
        // ln h, in place; h must be > 0 (it is ≥ the zero modes' φ², and > 0 whenever the
        // spectrum has its constant mode, unless it underflows at huge fixed times).
        for j in 0..h.ncols() {
            for i in 0..n {
                let v = h[(i, j)];
                if !(v > 0.0 && v.is_finite()) {
                    return Err(DescriptorError::NonPositiveHeat {
                        descriptor: "sihks",
                        vertex: i,
                        sample: j,
                        value: v,
                    });
                }
                h[(i, j)] = v.ln();
            }
        }
        let len = self.samples - 1;
        let d = Mat::from_fn(n, len, |i, j| h[(i, j + 1)] - h[(i, j)]);
        // DFT as two GEMMs against the cosine and sine tables.
        let f = self.frequencies;
        let angle = |j: usize, w: usize| {
            // (ω·j mod N) keeps the argument small and exact in integers.
            let r = (w * j) % len;
            2.0 * std::f64::consts::PI * (r as f64) / (len as f64)
        };
        let cos_t = Mat::from_fn(len, f, |j, w| angle(j, w).cos());
        let sin_t = Mat::from_fn(len, f, |j, w| angle(j, w).sin());
        let mut re = Mat::<f64>::zeros(n, f);
        let mut im = Mat::<f64>::zeros(n, f);
        matmul(&mut re, Accum::Replace, &d, &cos_t, 1.0, Par::Seq);
        matmul(&mut im, Accum::Replace, &d, &sin_t, 1.0, Par::Seq);
        let out = Mat::from_fn(n, f, |i, w| re[(i, w)].hypot(im[(i, w)]));
        spectral::check_finite(&out)?;
        Ok(out)
    }
}
