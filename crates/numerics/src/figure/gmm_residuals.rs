//! Thesis Figures 4.3/4.4 (section 4.4.1): can one descriptor column ("descriptor
//! frequency") of one shape be described by a 1-D Gaussian mixture? Histogram the column,
//! fit GMMs with 1, 2, … components by EM and measure the residual (eq. 4.13)
//!
//! R = Σ_{i=1}^{h} |δ_i| / v,
//!
//! δ_i = (count of bin i) − (GMM sampled at bin i's midpoint, in counts), v = the number of
//! vertices (values in the column). Definitions (our reading where the thesis is silent):
//!
//! - Histogram: `bins` equal bins over the column's [min, max], counts (not from the
//!   thesis: it does not state the bin count; default 50).
//! - "The GMM sampled at the midpoint" in the histogram's units: expected count
//!   v · width · p(m_i), p the mixture density. So R = Σ |c_i/v − width·p(m_i)|: the L1
//!   distance between the empirical bin probabilities and the model's midpoint-rule ones
//!   (0 ≤ R ≲ 2).
//! - Also reported: `residual_prob` = R / v, i.e. eq. 4.13 applied to a histogram that
//!   was first normalised to probabilities (c_i / v), then divided by v once more — the
//!   alternative reading of "normalizing by the signal size". Which one the thesis's
//!   ≈ 0.002 refers to cannot be told from the text.
//! - Fit: [`crate::dictionary::GmmParams`] (k-means-initialised EM, diagonal = 1-D here)
//!   on the column as an n × 1 matrix, unweighted; the EM settings are `gmm` with
//!   `components` replaced.
//! - Features: explicit indices, or `random_features` distinct columns drawn with the
//!   seeded [`crate::rng::Rng`] (the thesis's "five randomly-selected descriptor
//!   frequencies").

use super::{FigureError, Histogram, invalid, normal_pdf};
use crate::dictionary::{Dictionary, GmmModel, GmmParams};
use crate::rng::Rng;
use faer::{Mat, MatRef};
use rayon::prelude::*;

/// Parameters of [`gmm_residuals`].
#[derive(Debug, Clone, PartialEq)]
pub struct GmmResidualParams {
    /// Columns to analyse; `None`: `random_features` columns drawn with `seed`.
    pub features: Option<Vec<usize>>,
    /// Number of random columns (default 5, thesis 4.4.1).
    pub random_features: usize,
    /// Seed of the column draw and of the GMM fits (default 0; not from the thesis).
    pub seed: u64,
    /// Component counts to fit (default 1..=10; the thesis's Figure 4.4 x-axis).
    pub components: Vec<usize>,
    /// Histogram bins (default 50; not from the thesis).
    pub bins: usize,
    /// EM settings (`components` is overwritten). Default: `GmmParams::default()` with
    /// `max_iter = 500`, `tol = 1e-6` (not from the thesis: a tighter EM than the
    /// dictionary stage's, since a 1-D fit is cheap and R should reflect the model, not
    /// an early stop).
    pub gmm: GmmParams,
}

impl Default for GmmResidualParams {
    fn default() -> Self {
        GmmResidualParams {
            features: None,
            random_features: 5,
            seed: 0,
            components: (1..=10).collect(),
            bins: 50,
            gmm: GmmParams {
                max_iter: 500,
                tol: 1e-6,
                ..GmmParams::default()
            },
        }
    }
}

impl GmmResidualParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), FigureError> {
        if self.components.is_empty() || self.components.contains(&0) {
            return Err(invalid(
                "components",
                "needs at least one component count, each >= 1",
            ));
        }
        if self.bins < 2 {
            return Err(invalid(
                "bins",
                format!("must be at least 2, got {}", self.bins),
            ));
        }
        match &self.features {
            Some(f) if f.is_empty() => {
                return Err(invalid("features", "the explicit list is empty"));
            }
            None if self.random_features == 0 => {
                return Err(invalid("random_features", "must be at least 1"));
            }
            _ => {}
        }
        let probe = GmmParams {
            components: 1,
            ..self.gmm.clone()
        };
        probe.validate().map_err(|e| invalid("gmm", e.to_string()))
    }

    /// The analysed columns for a descriptor with `columns` columns.
    pub fn select_features(&self, columns: usize) -> Result<Vec<usize>, FigureError> {
        match &self.features {
            Some(f) => {
                if let Some(&index) = f.iter().find(|&&i| i >= columns) {
                    return Err(FigureError::FeatureIndex { index, columns });
                }
                Ok(f.clone())
            }
            None => {
                if self.random_features > columns {
                    return Err(invalid(
                        "random_features",
                        format!(
                            "{} random columns asked of a descriptor with {columns}",
                            self.random_features
                        ),
                    ));
                }
                // Partial Fisher–Yates: the first `random_features` of a uniform permutation.
                let mut idx: Vec<usize> = (0..columns).collect();
                let mut rng = Rng::stream(self.seed, 0x6d6d);
                for i in 0..self.random_features {
                    let j = i + rng.below(columns - i);
                    idx.swap(i, j);
                }
                idx.truncate(self.random_features);
                Ok(idx)
            }
        }
    }
}

/// The density of a fitted 1-D mixture (column 0 of the model) at x.
pub fn normal_mixture_density(model: &GmmModel, x: f64) -> f64 {
    (0..model.weights.len())
        .map(|k| model.weights[k] * normal_pdf(x, model.means[(k, 0)], model.variances[(k, 0)]))
        .sum()
}

/// Eq. 4.13 for a histogram of `v` values and expected counts per bin:
/// (Σ_i |c_i − e_i|) / v.
pub fn residual(hist: &Histogram, expected: &[f64]) -> f64 {
    let v = hist.total() as f64;
    hist.counts
        .iter()
        .zip(expected)
        .map(|(&c, e)| (c as f64 - e).abs())
        .sum::<f64>()
        / v
}

/// The sampling floor of R: the mean and standard deviation of R over `trials` samples
/// of `v` standard-normal values, each histogrammed in `bins` bins over its range and
/// compared with its own maximum-likelihood normal (a correctly specified one-component
/// model). A fit whose R is at this level is as good as `v` samples allow; with v ≈ 1000
/// and 50 bins it is ≈ 0.15, shrinking like 1/√v.
pub fn normal_sample_floor(
    v: usize,
    bins: usize,
    trials: usize,
    seed: u64,
) -> Result<(f64, f64), FigureError> {
    if v < 2 || bins < 2 || trials == 0 {
        return Err(invalid(
            "floor",
            format!("needs v >= 2, bins >= 2, trials >= 1 (got {v}, {bins}, {trials})"),
        ));
    }
    let rs: Vec<f64> = (0..trials)
        .into_par_iter()
        .map(|t| {
            let mut rng = Rng::stream(seed, t as u64);
            let x: Vec<f64> = (0..v).map(|_| rng.normal()).collect();
            let n = v as f64;
            let mu = x.iter().sum::<f64>() / n;
            let var = x.iter().map(|a| (a - mu) * (a - mu)).sum::<f64>() / n;
            match Histogram::of(&x, bins) {
                Some(h) => {
                    let e: Vec<f64> = (0..bins)
                        .map(|j| n * h.width() * normal_pdf(h.centre(j), mu, var))
                        .collect();
                    residual(&h, &e)
                }
                None => f64::NAN,
            }
        })
        .collect();
    let m = rs.iter().sum::<f64>() / trials as f64;
    let sd = (rs.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / trials as f64).sqrt();
    Ok((m, sd))
}

/// One GMM fit of one column.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureFit {
    pub feature: usize,
    pub components: usize,
    /// R of eq. 4.13 (histogram in counts).
    pub residual: f64,
    /// R / v (see the module documentation).
    pub residual_prob: f64,
    /// Expected count per bin: v · width · p(midpoint).
    pub expected: Vec<f64>,
    /// Final mean per-sample log-likelihood of the fit.
    pub log_likelihood: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Result of [`gmm_residuals`].
#[derive(Debug, Clone, PartialEq)]
pub struct GmmResidualResult {
    /// v: rows of the descriptor.
    pub vertices: usize,
    /// The analysed columns.
    pub features: Vec<usize>,
    /// The component counts, in the parameters' order.
    pub components: Vec<usize>,
    /// One histogram per analysed column.
    pub histograms: Vec<Histogram>,
    /// `fits[f][c]`: column `features[f]` with `components[c]` components.
    pub fits: Vec<Vec<FeatureFit>>,
    /// Mean R over the columns, per component count (Figure 4.4's black line).
    pub mean_residual: Vec<f64>,
    /// Mean R / v over the columns, per component count.
    pub mean_residual_prob: Vec<f64>,
}

fn column_histogram(
    d: MatRef<'_, f64>,
    feature: usize,
    bins: usize,
) -> Result<(Vec<f64>, Histogram), FigureError> {
    let col: Vec<f64> = (0..d.nrows()).map(|i| d[(i, feature)]).collect();
    if let Some((i, &v)) = col.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FigureError::NonFinite {
            what: "row",
            index: i,
            col: feature,
            value: v,
        });
    }
    let h = Histogram::of(&col, bins).ok_or_else(|| FigureError::Degenerate {
        what: format!("descriptor column {feature}"),
        count: col.len(),
        value: col.first().copied().unwrap_or(f64::NAN),
    })?;
    Ok((col, h))
}

/// Figures 4.3/4.4 for one shape's descriptor (n vertices × T columns).
pub fn gmm_residuals(
    descriptor: MatRef<'_, f64>,
    params: &GmmResidualParams,
) -> Result<GmmResidualResult, FigureError> {
    params.validate()?;
    let v = descriptor.nrows();
    let features = params.select_features(descriptor.ncols())?;
    let mut columns = Vec::with_capacity(features.len());
    let mut histograms = Vec::with_capacity(features.len());
    for &f in &features {
        let (c, h) = column_histogram(descriptor, f, params.bins)?;
        columns.push(c);
        histograms.push(h);
    }
    let jobs: Vec<(usize, usize)> = (0..features.len())
        .flat_map(|f| (0..params.components.len()).map(move |c| (f, c)))
        .collect();
    let fitted: Vec<Result<FeatureFit, FigureError>> = jobs
        .par_iter()
        .map(|&(fi, ci)| {
            let feature = features[fi];
            let components = params.components[ci];
            let gp = GmmParams {
                components,
                ..params.gmm.clone()
            };
            let x = Mat::from_fn(v, 1, |i, _| columns[fi][i]);
            let model =
                gp.fit(x.as_ref(), None, params.seed)
                    .map_err(|source| FigureError::Gmm {
                        feature,
                        components,
                        source,
                    })?;
            let h = &histograms[fi];
            let scale = v as f64 * h.width();
            let expected: Vec<f64> = (0..h.bins())
                .map(|j| scale * normal_mixture_density(&model, h.centre(j)))
                .collect();
            let r = residual(h, &expected);
            Ok(FeatureFit {
                feature,
                components,
                residual: r,
                residual_prob: r / v as f64,
                expected,
                log_likelihood: model
                    .info
                    .log_likelihood
                    .last()
                    .copied()
                    .unwrap_or(f64::NAN),
                iterations: model.info.iterations,
                converged: model.info.converged,
            })
        })
        .collect();
    let mut fits: Vec<Vec<FeatureFit>> = vec![Vec::new(); features.len()];
    for (r, &(fi, _)) in fitted.into_iter().zip(&jobs) {
        fits[fi].push(r?);
    }
    let nf = features.len() as f64;
    let mean_residual = (0..params.components.len())
        .map(|c| fits.iter().map(|f| f[c].residual).sum::<f64>() / nf)
        .collect();
    let mean_residual_prob = (0..params.components.len())
        .map(|c| fits.iter().map(|f| f[c].residual_prob).sum::<f64>() / nf)
        .collect();
    Ok(GmmResidualResult {
        vertices: v,
        features,
        components: params.components.clone(),
        histograms,
        fits,
        mean_residual,
        mean_residual_prob,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(x: &[f64]) -> Mat<f64> {
        Mat::from_fn(x.len(), 1, |i, _| x[i])
    }

    #[test]
    fn residual_by_hand_on_a_tiny_histogram() {
        // Data 0, 0, 1, 1: one component is N(0.5, 0.25) exactly (ML mean and variance).
        // Two bins of width 0.5, midpoints 0.25 and 0.75, counts 2 and 2;
        // p(0.25) = exp(−0.125) / √(2π · 0.25); expected count 4 · 0.5 · p.
        let d = column(&[0.0, 0.0, 1.0, 1.0]);
        let p = GmmResidualParams {
            features: Some(vec![0]),
            components: vec![1],
            bins: 2,
            ..GmmResidualParams::default()
        };
        let r = gmm_residuals(d.as_ref(), &p).unwrap();
        let dens = (-0.125f64).exp() / (2.0 * std::f64::consts::PI * 0.25).sqrt();
        let e = 4.0 * 0.5 * dens;
        let want = 2.0 * (2.0 - e).abs() / 4.0;
        assert!(
            (r.fits[0][0].residual - want).abs() < 1e-9,
            "{} vs {want}",
            r.fits[0][0].residual
        );
        assert!((want - 0.295_873).abs() < 1e-5);
        assert!((r.fits[0][0].residual_prob - want / 4.0).abs() < 1e-9);
        assert_eq!(r.histograms[0].counts, vec![2, 2]);
    }

    #[test]
    fn residual_function_by_hand() {
        let h = Histogram {
            lo: 0.0,
            hi: 3.0,
            counts: vec![1, 5, 4],
        };
        assert!((residual(&h, &[2.0, 4.5, 3.5]) - 2.0 / 10.0).abs() < 1e-15);
    }

    #[test]
    fn two_component_data_drop_sharply_from_one_to_two_components() {
        let mut rng = Rng::seed_from(42);
        let n = 4000;
        let x: Vec<f64> = (0..n)
            .map(|_| {
                if rng.uniform() < 0.3 {
                    -3.0 + 0.5 * rng.normal()
                } else {
                    2.0 + rng.normal()
                }
            })
            .collect();
        let d = Mat::from_fn(n, 2, |i, j| if j == 0 { x[i] } else { -x[i] });
        let p = GmmResidualParams {
            features: Some(vec![0, 1]),
            components: vec![1, 2, 3, 4, 6],
            bins: 40,
            ..GmmResidualParams::default()
        };
        let r = gmm_residuals(d.as_ref(), &p).unwrap();
        for f in &r.fits {
            let rs: Vec<f64> = f.iter().map(|x| x.residual).collect();
            assert!(rs[0] > 0.25, "{rs:?}");
            assert!(rs[1] < 0.12, "{rs:?}");
            assert!(rs[0] > 3.0 * rs[1], "{rs:?}");
            for &later in &rs[2..] {
                assert!(later < 0.14, "{rs:?}");
            }
        }
        assert_eq!(r.mean_residual.len(), 5);
        let m0 = (r.fits[0][0].residual + r.fits[1][0].residual) / 2.0;
        assert!((r.mean_residual[0] - m0).abs() < 1e-15);
    }

    #[test]
    fn expected_counts_integrate_to_about_v() {
        let mut rng = Rng::seed_from(1);
        let x: Vec<f64> = (0..3000).map(|_| rng.normal()).collect();
        let p = GmmResidualParams {
            features: Some(vec![0]),
            components: vec![1],
            bins: 60,
            ..GmmResidualParams::default()
        };
        let r = gmm_residuals(column(&x).as_ref(), &p).unwrap();
        let s: f64 = r.fits[0][0].expected.iter().sum();
        // The normal's mass inside the data's range, ≈ 1 − 2·P(Z > max|z|).
        assert!((s / 3000.0 - 1.0).abs() < 0.01, "{s}");
        assert!(r.fits[0][0].residual < 0.15);
    }

    #[test]
    fn random_features_are_distinct_seeded_and_in_range() {
        let p = GmmResidualParams {
            seed: 9,
            ..GmmResidualParams::default()
        };
        let a = p.select_features(100).unwrap();
        let b = p.select_features(100).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 5);
        let mut s = a.clone();
        s.sort();
        s.dedup();
        assert_eq!(s.len(), 5);
        assert!(a.iter().all(|&i| i < 100));
        let q = GmmResidualParams {
            seed: 10,
            ..GmmResidualParams::default()
        };
        assert_ne!(q.select_features(100).unwrap(), a);
        assert_eq!(p.select_features(5).unwrap().len(), 5);
        assert!(p.select_features(4).is_err());
    }

    #[test]
    fn sampling_floor_shrinks_like_one_over_root_v() {
        // For large expected counts E_i, E|c_i − E_i| ≈ √(2 E_i / π), so R ∝ 1/√v:
        // quadrupling v halves the floor (up to the bins' changing occupancy).
        let (a, sa) = normal_sample_floor(1000, 50, 64, 1).unwrap();
        let (b, _) = normal_sample_floor(4000, 50, 64, 1).unwrap();
        assert!(a > 0.1 && a < 0.2, "{a}");
        assert!(sa < 0.05, "{sa}");
        assert!((a / b - 2.0).abs() < 0.3, "{a} / {b}");
        assert!(normal_sample_floor(1, 50, 1, 0).is_err());
    }

    #[test]
    fn errors_name_the_feature() {
        let d = Mat::from_fn(10, 3, |i, j| if j == 1 { 2.0 } else { i as f64 });
        let p = GmmResidualParams {
            features: Some(vec![0, 1]),
            ..GmmResidualParams::default()
        };
        let e = gmm_residuals(d.as_ref(), &p).unwrap_err();
        assert!(e.to_string().contains("column 1"), "{e}");
        let p = GmmResidualParams {
            features: Some(vec![3]),
            ..GmmResidualParams::default()
        };
        assert!(matches!(
            gmm_residuals(d.as_ref(), &p),
            Err(FigureError::FeatureIndex {
                index: 3,
                columns: 3
            })
        ));
        let p = GmmResidualParams {
            components: vec![0, 1],
            ..GmmResidualParams::default()
        };
        assert!(matches!(
            p.validate(),
            Err(FigureError::InvalidParam {
                field: "components",
                ..
            })
        ));
    }
}
