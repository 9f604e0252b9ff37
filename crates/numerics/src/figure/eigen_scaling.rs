//! Thesis Figure 3.3 (section 3.2): how well a normal distribution fits the differences
//! of the eigenvalues of same-class shapes, under no scaling, power scalings (among them
//! the thesis's cube root) and logarithms (WKS's natural log, and log10).
//!
//! Definitions (the thesis gives the figure, not a procedure; these are our reading):
//!
//! - Input: the ascending eigenvalues λ_1 ≤ … ≤ λ_k of each shape of one class (the
//!   pipeline's: unit-area meshes, LBO, k = 300).
//! - Indices: i = `skip_first` + 1 … k (1-based; by default λ_1 ≈ 0 is dropped); an index
//!   is used for a pair (a, b) only if λ_i^a > 0 and λ_i^b > 0, so that the logarithms
//!   are defined. The same (a, b, i) triples are used for every scaling, so the eight
//!   histograms describe the same sample.
//! - Differences: d = s(λ_i^a) − s(λ_i^b) over all *ordered* pairs a ≠ b (both signs).
//!   This is the a < b set symmetrised: the sample is symmetric, its mean is 0, and the
//!   result does not depend on the order in which the shapes are listed.
//! - Histogram: `bins` equal bins over [min d, max d] (not from the thesis: the thesis does
//!   not state its bin count). H = bin heights as a density (count / (N · width)).
//! - Fit: the maximum-likelihood normal, μ = mean(d), σ² = mean((d − μ)²); F = its density
//!   at the bin centres.
//! - E2 = ‖H − F‖₂ / ‖H‖₂ (eq. 3.2). Plotting counts with the normal scaled to
//!   N · width · pdf (Matlab's `histfit` convention) multiplies H and F by the same
//!   factor and gives the same E2. E2 is invariant under any affine map of the
//!   differences (the bins follow the data's range, H and F both scale by 1/c), so no
//!   per-scaling normalisation is needed to compare the scalings.

use super::{FigureError, Histogram, invalid, normal_pdf};
use rayon::prelude::*;

/// An eigenvalue scaling s(λ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scaling {
    /// s(λ) = λ.
    Identity,
    /// s(λ) = λ^p (p > 0).
    Power(f64),
    /// s(λ) = ln λ (as the WKS, eq. 3.1).
    Ln,
    /// s(λ) = log10 λ.
    Log10,
}

impl Scaling {
    /// The thesis's eight scalings (Figure 3.3): none; five power scalings including the
    /// cube root; ln; log10. The five exponents are our reading (the thesis shows the
    /// plots without listing them): 1/2, 1/3, 1/4, 1/5 and 2/3 (the cube root with two
    /// roots on either side and one exponent between the square root and the identity).
    pub fn thesis() -> Vec<Scaling> {
        vec![
            Scaling::Identity,
            Scaling::Power(1.0 / 2.0),
            Scaling::Power(1.0 / 3.0),
            Scaling::Power(1.0 / 4.0),
            Scaling::Power(1.0 / 5.0),
            Scaling::Power(2.0 / 3.0),
            Scaling::Ln,
            Scaling::Log10,
        ]
    }

    /// s(x).
    pub fn apply(&self, x: f64) -> f64 {
        match *self {
            Scaling::Identity => x,
            // cbrt / sqrt for the exact exponents (correctly rounded, unlike powf).
            Scaling::Power(p) => {
                if p == 1.0 / 3.0 {
                    x.cbrt()
                } else if p == 0.5 {
                    x.sqrt()
                } else {
                    x.powf(p)
                }
            }
            Scaling::Ln => x.ln(),
            Scaling::Log10 => x.log10(),
        }
    }

    /// A short name: `none`, `x^(1/3)`, `x^0.7`, `ln`, `log10`.
    pub fn name(&self) -> String {
        match *self {
            Scaling::Identity => "none".into(),
            Scaling::Power(p) => {
                for q in 2..=9u32 {
                    for n in 1..q {
                        if (p - n as f64 / q as f64).abs() < 1e-12 && gcd(n, q) == 1 {
                            return format!("x^({n}/{q})");
                        }
                    }
                }
                format!("x^{p}")
            }
            Scaling::Ln => "ln".into(),
            Scaling::Log10 => "log10".into(),
        }
    }

    /// The exponent of a power scaling (1 for the identity), `None` for the logarithms.
    pub fn exponent(&self) -> Option<f64> {
        match *self {
            Scaling::Identity => Some(1.0),
            Scaling::Power(p) => Some(p),
            _ => None,
        }
    }
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Parameters of [`eigen_scaling`].
#[derive(Debug, Clone, PartialEq)]
pub struct EigenScalingParams {
    /// The scalings to compare (default: [`Scaling::thesis`]).
    pub scalings: Vec<Scaling>,
    /// Histogram bins (default 50; not from the thesis, which does not state it).
    pub bins: usize,
    /// Leading eigenvalues dropped (default 1: λ_1 = 0 of a closed or open mesh's LBO;
    /// not stated in the thesis, but ln 0 is undefined).
    pub skip_first: usize,
}

impl Default for EigenScalingParams {
    fn default() -> Self {
        EigenScalingParams {
            scalings: Scaling::thesis(),
            bins: 50,
            skip_first: 1,
        }
    }
}

impl EigenScalingParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), FigureError> {
        if self.scalings.is_empty() {
            return Err(invalid("scalings", "at least one scaling is needed"));
        }
        for s in &self.scalings {
            if let Scaling::Power(p) = s
                && !(p.is_finite() && *p > 0.0)
            {
                return Err(invalid(
                    "scalings",
                    format!("power exponent must be finite and > 0, got {p}"),
                ));
            }
        }
        if self.bins < 2 {
            return Err(invalid(
                "bins",
                format!("must be at least 2, got {}", self.bins),
            ));
        }
        Ok(())
    }
}

/// One scaling's histogram and fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalingResult {
    pub scaling: Scaling,
    /// Number of differences N.
    pub count: usize,
    /// μ of the fitted normal (0 up to round-off: the sample is symmetric).
    pub mean: f64,
    /// σ of the fitted normal (maximum likelihood: divides by N).
    pub std: f64,
    /// E2 of eq. 3.2.
    pub e2: f64,
    /// The histogram of the differences (in the scaled units).
    pub histogram: Histogram,
    /// H: bin heights as a density.
    pub density: Vec<f64>,
    /// F: the fitted normal's density at the bin centres.
    pub fitted: Vec<f64>,
}

/// Result of [`eigen_scaling`]: one entry per scaling, in the parameters' order.
#[derive(Debug, Clone, PartialEq)]
pub struct EigenScalingResult {
    pub shapes: usize,
    /// Ordered pairs a ≠ b.
    pub ordered_pairs: usize,
    /// (a, b, i) triples dropped because λ_i^a ≤ 0 or λ_i^b ≤ 0 (beyond `skip_first`).
    pub non_positive_dropped: usize,
    pub scalings: Vec<ScalingResult>,
}

impl EigenScalingResult {
    /// The 1-based rank of each scaling's E2, ascending (ties: first listed first).
    pub fn ranks(&self) -> Vec<usize> {
        ranks(&self.scalings.iter().map(|s| s.e2).collect::<Vec<_>>())
    }

    /// Index (into `scalings`) of the smallest E2.
    pub fn best(&self) -> Option<usize> {
        (0..self.scalings.len())
            .min_by(|&a, &b| self.scalings[a].e2.total_cmp(&self.scalings[b].e2))
    }
}

/// 1-based ranks by ascending value (ties: first listed first).
pub fn ranks(v: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0; v.len()];
    for (k, &i) in idx.iter().enumerate() {
        r[i] = k + 1;
    }
    r
}

fn check_spectra(eigenvalues: &[Vec<f64>], skip_first: usize) -> Result<usize, FigureError> {
    if eigenvalues.len() < 2 {
        return Err(FigureError::TooFewShapes {
            shapes: eigenvalues.len(),
        });
    }
    let k = eigenvalues[0].len();
    for (s, ev) in eigenvalues.iter().enumerate() {
        if ev.len() != k || k <= skip_first {
            return Err(FigureError::SpectrumLength {
                shape: s,
                len: ev.len(),
                expected: k.max(skip_first + 1),
            });
        }
        if let Some((i, &v)) = ev.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(FigureError::NonFinite {
                what: "shape",
                index: s,
                col: i,
                value: v,
            });
        }
    }
    Ok(k)
}

/// The differences s(λ_i^a) − s(λ_i^b) over ordered pairs a ≠ b (a-major, then b, then i)
/// and indices i ≥ `skip_first` (0-based) with both eigenvalues > 0; also returns the
/// number of (a, b, i) dropped for a non-positive eigenvalue.
pub fn scaled_differences(
    eigenvalues: &[Vec<f64>],
    scaling: Scaling,
    skip_first: usize,
) -> Result<(Vec<f64>, usize), FigureError> {
    let k = check_spectra(eigenvalues, skip_first)?;
    let scaled: Vec<Vec<f64>> = eigenvalues
        .iter()
        .map(|ev| ev.iter().map(|&x| scaling.apply(x)).collect())
        .collect();
    let mut out = Vec::new();
    let mut dropped = 0;
    for a in 0..eigenvalues.len() {
        for b in 0..eigenvalues.len() {
            if a == b {
                continue;
            }
            for i in skip_first..k {
                if eigenvalues[a][i] > 0.0 && eigenvalues[b][i] > 0.0 {
                    out.push(scaled[a][i] - scaled[b][i]);
                } else {
                    dropped += 1;
                }
            }
        }
    }
    Ok((out, dropped))
}

/// Histogram and normal fit of the values; E2 = ‖H − F‖₂ / ‖H‖₂ with H the density
/// heights and F the ML normal's density at the bin centres.
pub fn normal_fit_error(
    values: &[f64],
    bins: usize,
    what: &str,
) -> Result<(f64, f64, f64, Histogram, Vec<f64>, Vec<f64>), FigureError> {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let hist = match Histogram::of(values, bins) {
        Some(h) if var > 0.0 => h,
        _ => {
            return Err(FigureError::Degenerate {
                what: what.to_string(),
                count: values.len(),
                value: values.first().copied().unwrap_or(f64::NAN),
            });
        }
    };
    let h = hist.density();
    let f: Vec<f64> = (0..hist.bins())
        .map(|j| normal_pdf(hist.centre(j), mean, var))
        .collect();
    let num = h
        .iter()
        .zip(&f)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let den = h.iter().map(|a| a * a).sum::<f64>().sqrt();
    Ok((num / den, mean, var.sqrt(), hist, h, f))
}

/// Figure 3.3 for one class: see the module documentation for every definition.
pub fn eigen_scaling(
    eigenvalues: &[Vec<f64>],
    params: &EigenScalingParams,
) -> Result<EigenScalingResult, FigureError> {
    params.validate()?;
    check_spectra(eigenvalues, params.skip_first)?;
    let per: Vec<Result<(ScalingResult, usize), FigureError>> = params
        .scalings
        .par_iter()
        .map(|&s| {
            let (d, dropped) = scaled_differences(eigenvalues, s, params.skip_first)?;
            if d.is_empty() {
                return Err(FigureError::NoUsableEigenvalues {
                    skip_first: params.skip_first,
                });
            }
            let what = format!("differences under scaling {}", s.name());
            let (e2, mean, std, histogram, density, fitted) =
                normal_fit_error(&d, params.bins, &what)?;
            Ok((
                ScalingResult {
                    scaling: s,
                    count: d.len(),
                    mean,
                    std,
                    e2,
                    histogram,
                    density,
                    fitted,
                },
                dropped,
            ))
        })
        .collect();
    let mut scalings = Vec::with_capacity(per.len());
    let mut dropped = 0;
    for r in per {
        let (s, d) = r?;
        dropped = d;
        scalings.push(s);
    }
    let n = eigenvalues.len();
    Ok(EigenScalingResult {
        shapes: n,
        ordered_pairs: n * (n - 1),
        non_positive_dropped: dropped,
        scalings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn ranks_ascending() {
        assert_eq!(ranks(&[0.3, 0.1, 0.2]), vec![3, 1, 2]);
        assert_eq!(ranks(&[1.0, 1.0]), vec![1, 2]);
    }

    /// erf by its Maclaurin series (converges quickly for |x| < 3).
    fn erf(x: f64) -> f64 {
        let mut term = x;
        let mut sum = x;
        for n in 1..200 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        2.0 / std::f64::consts::PI.sqrt() * sum
    }

    #[test]
    fn erf_series_matches_known_values() {
        assert!((erf(1.0) - 0.842_700_792_949_714_9).abs() < 1e-13);
        assert!((erf(2.0) - 0.995_322_265_018_952_7).abs() < 1e-13);
    }

    #[test]
    fn uniform_against_its_moment_matched_normal_has_the_analytic_e2() {
        // U[-1, 1] vs N(0, 1/3) over the bins of [-1, 1]: in the limit of many bins
        // E2² = ∫(h − f)² / ∫h² with h = 1/2, i.e.
        // E2² = 2 [1/2 − erf(√(3/2)) + √3/(2√π) · erf(√3)].
        let n = 400_000;
        let x: Vec<f64> = (0..n)
            .map(|j| -1.0 + 2.0 * (j as f64 + 0.5) / n as f64)
            .collect();
        let (e2, mean, std, ..) = normal_fit_error(&x, 400, "u").unwrap();
        let pi = std::f64::consts::PI;
        let truth = (2.0
            * (0.5 - erf(1.5f64.sqrt()) + 3f64.sqrt() / (2.0 * pi.sqrt()) * erf(3f64.sqrt())))
        .sqrt();
        assert!(mean.abs() < 1e-12);
        assert!((std - (1.0f64 / 3.0).sqrt()).abs() < 1e-6);
        assert!((e2 - truth).abs() < 1e-4, "E2 = {e2}, analytic {truth}");
        assert!(truth > 0.359 && truth < 0.361, "{truth}"); // ≈ 0.3603 by hand
    }

    #[test]
    fn normal_samples_have_small_e2_that_shrinks_with_the_sample() {
        let mut rng = Rng::seed_from(7);
        let big: Vec<f64> = (0..200_000).map(|_| 2.0 + 3.0 * rng.normal()).collect();
        let small = &big[..2_000];
        let (e_small, ..) = normal_fit_error(small, 30, "s").unwrap();
        let (e_big, _, std, ..) = normal_fit_error(&big, 30, "b").unwrap();
        assert!((std - 3.0).abs() < 0.03);
        assert!(e_big < 0.03, "{e_big}");
        assert!(e_big < e_small / 2.0, "{e_big} vs {e_small}");
    }

    #[test]
    fn bimodal_sample_has_a_large_e2() {
        let mut rng = Rng::seed_from(3);
        let x: Vec<f64> = (0..100_000)
            .map(|_| if rng.coin() { 4.0 } else { -4.0 } + rng.normal())
            .collect();
        let (e2, ..) = normal_fit_error(&x, 50, "b").unwrap();
        assert!(e2 > 0.5, "{e2}");
    }

    #[test]
    fn e2_is_invariant_under_affine_maps() {
        let mut rng = Rng::seed_from(11);
        let x: Vec<f64> = (0..5_000).map(|_| rng.uniform().powi(3)).collect();
        let y: Vec<f64> = x.iter().map(|v| -7.0 + 1e-4 * v).collect();
        let (a, ..) = normal_fit_error(&x, 40, "x").unwrap();
        let (b, ..) = normal_fit_error(&y, 40, "y").unwrap();
        assert!((a - b).abs() < 1e-6 * a, "{a} vs {b}");
    }

    #[test]
    fn scaled_differences_on_hand_built_spectra() {
        let ev = vec![vec![0.0, 1.0, 8.0, 27.0], vec![0.0, 8.0, 27.0, 64.0]];
        let (d, dropped) = scaled_differences(&ev, Scaling::Power(1.0 / 3.0), 1).unwrap();
        assert_eq!(dropped, 0);
        let want = [-1.0, -1.0, -1.0, 1.0, 1.0, 1.0];
        assert_eq!(d.len(), 6);
        for (a, b) in d.iter().zip(want) {
            assert!((a - b).abs() < 1e-14, "{d:?}");
        }
        let (d, _) = scaled_differences(&ev, Scaling::Identity, 1).unwrap();
        assert_eq!(d, vec![-7.0, -19.0, -37.0, 7.0, 19.0, 37.0]);
        let (d, _) = scaled_differences(&ev, Scaling::Log10, 1).unwrap();
        assert!((d[0] - (1f64.log10() - 8f64.log10())).abs() < 1e-15);
        let (d, _) = scaled_differences(&ev, Scaling::Ln, 1).unwrap();
        assert!((d[2] - (27f64.ln() - 64f64.ln())).abs() < 1e-15);
        let (d, _) = scaled_differences(&ev, Scaling::Power(0.5), 1).unwrap();
        assert!((d[1] - (8f64.sqrt() - 27f64.sqrt())).abs() < 1e-15);
        // skip_first = 0 keeps index 0, where λ = 0: dropped for every scaling.
        let (d, dropped) = scaled_differences(&ev, Scaling::Identity, 0).unwrap();
        assert_eq!((d.len(), dropped), (6, 2));
    }

    #[test]
    fn scaling_names() {
        let names: Vec<String> = Scaling::thesis().iter().map(|s| s.name()).collect();
        assert_eq!(
            names,
            [
                "none", "x^(1/2)", "x^(1/3)", "x^(1/4)", "x^(1/5)", "x^(2/3)", "ln", "log10"
            ]
        );
        assert_eq!(Scaling::Power(0.7).name(), "x^0.7");
    }

    #[test]
    fn identical_spectra_are_a_typed_degenerate_error() {
        let ev = vec![vec![0.0, 1.0, 2.0, 3.0]; 3];
        let e = eigen_scaling(&ev, &EigenScalingParams::default()).unwrap_err();
        assert!(
            matches!(e, FigureError::Degenerate { count: 18, .. }),
            "{e}"
        );
    }

    #[test]
    fn input_errors_name_the_shape() {
        let p = EigenScalingParams::default();
        assert!(matches!(
            eigen_scaling(&[vec![0.0, 1.0]], &p),
            Err(FigureError::TooFewShapes { shapes: 1 })
        ));
        assert!(matches!(
            eigen_scaling(&[vec![0.0, 1.0, 2.0], vec![0.0, 1.0]], &p),
            Err(FigureError::SpectrumLength {
                shape: 1,
                len: 2,
                ..
            })
        ));
        assert!(matches!(
            eigen_scaling(&[vec![0.0, 1.0, 2.0], vec![0.0, f64::NAN, 2.0]], &p),
            Err(FigureError::NonFinite {
                index: 1,
                col: 1,
                ..
            })
        ));
        assert!(matches!(
            eigen_scaling(&[vec![0.0, -1.0], vec![0.0, 0.0]], &p),
            Err(FigureError::NoUsableEigenvalues { .. })
        ));
        let bad = EigenScalingParams {
            bins: 1,
            ..EigenScalingParams::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(FigureError::InvalidParam { field: "bins", .. })
        ));
    }

    #[test]
    fn power_law_spectra_rank_the_cube_root_first() {
        // Spectra λ_i^a = (c_a · i)^3 · (1 + noise): cube-root differences are a normal-ish
        // sample scaled by i, the identity's are dominated by the largest i (heavy tails).
        let mut rng = Rng::seed_from(5);
        let ev: Vec<Vec<f64>> = (0..12)
            .map(|_| {
                (0..80)
                    .map(|i| {
                        let x = i as f64 + 0.05 * rng.normal();
                        if i == 0 { 0.0 } else { x * x * x }
                    })
                    .collect()
            })
            .collect();
        let r = eigen_scaling(&ev, &EigenScalingParams::default()).unwrap();
        let best = r.best().unwrap();
        assert_eq!(
            r.scalings[best].scaling.name(),
            "x^(1/3)",
            "{:?}",
            r.scalings
                .iter()
                .map(|s| (s.scaling.name(), s.e2))
                .collect::<Vec<_>>()
        );
        for s in &r.scalings {
            assert!(s.mean.abs() < 1e-9 * s.std.max(1.0));
            assert_eq!(s.count, 12 * 11 * 79);
        }
    }
}
