//! Diagonal-covariance Gaussian mixture (thesis eq. 2.23–2.24, 4.3–4.4) fitted by EM,
//! initialised by k-means (thesis 4.2.2: "we first initialize it with k-means clustering,
//! giving a label to each data point", then means, variances and weights of the clusters).
//!
//! E-step through matrix products: for x ∈ ℝ^D and component k with precisions
//! p_kj = 1/σ²_kj,
//!
//! log w_k N(x | μ_k, σ²_k) = c_k − ½ Σ_j p_kj x_j² + Σ_j p_kj μ_kj x_j,
//! c_k = log w_k − ½ Σ_j (log 2π σ²_kj + p_kj μ_kj²),
//!
//! so the n × K log-densities are one GEMM of [x, x²] (n × 2D) with [μ∘P, −½P]ᵀ. The data are shifted
//! by their weighted mean first (then the means are shifted back) to keep the expansion
//! well conditioned. Responsibilities by log-sum-exp. M-step: weighted moments Rᵀ[x, x²], one GEMM;
//! variances floored at `variance_floor × var_j(data)` per dimension (and at 1e-300).
//! Stop when the mean per-sample log-likelihood changes by less than `tol`, or after
//! `max_iter` iterations.

use super::kmeans::{self, KMeansParams};
use super::linalg::{chunks, col_rows, exp_kernel, weighted_mean_var};
use super::{Dictionary, DictionaryError, check_data, check_size_and_stopping, invalid, mat_serde};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Exponents below this (relative to a row's largest log-density) give a responsibility of
/// exactly 0: e^−40 ≈ 4.2e−18, so even K = 38 such terms change a row's sum by less than ε.
const EXP_CUTOFF: f64 = -40.0;

/// Which posterior q_tk an encoding uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Posterior {
    /// The GMM posterior q_tk ∝ w_k N(x_t | μ_k, Σ_k) (Perronnin & Dance 2007, Sánchez et
    /// al. 2013); includes the weights and the determinants. Default.
    #[default]
    Standard,
    /// The thesis's eq. 4.5 / 2.33 literally: q_tk ∝ exp(−½ (x_t − μ_k)ᵀ Σ_k⁻¹ (x_t − μ_k)),
    /// without w_k and |Σ_k|^{-1/2}.
    ThesisLiteral,
}

/// EM parameters. `components = 38` is the thesis's K (4.2.2); the rest is not from the
/// thesis: `max_iter = 100`, `tol = 1e-3` (scikit-learn's `GaussianMixture` defaults),
/// `variance_floor = 1e-4` relative to each dimension's data variance (VLFeat's `vl_gmm`
/// uses 1e-4 × the largest data variance; the per-dimension form is ours), and the
/// k-means initialisation with `KMeansParams`' defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmmParams {
    /// Number of mixture components K.
    pub components: usize,
    /// Cap on EM iterations.
    pub max_iter: usize,
    /// Convergence threshold on the change of the mean per-sample log-likelihood.
    pub tol: f64,
    /// Lower bound of σ²_kj as a fraction of the data variance of dimension j.
    pub variance_floor: f64,
    /// Cap on the initialising k-means' Lloyd iterations.
    pub kmeans_max_iter: usize,
    /// The initialising k-means' tolerance (see `KMeansParams::tol`).
    pub kmeans_tol: f64,
}

impl Default for GmmParams {
    fn default() -> Self {
        GmmParams {
            components: 38,
            max_iter: 100,
            tol: 1e-3,
            variance_floor: 1e-4,
            kmeans_max_iter: 300,
            kmeans_tol: 1e-4,
        }
    }
}

/// Diagnostics of an EM fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmInfo {
    /// Mean per-sample (weighted) log-likelihood of the parameters entering each EM
    /// iteration: entry 0 is the k-means initialisation. Non-decreasing up to round-off.
    pub log_likelihood: Vec<f64>,
    /// EM iterations run.
    pub iterations: usize,
    /// Whether `tol` was reached before `max_iter`.
    pub converged: bool,
    /// The initialising k-means' diagnostics.
    pub kmeans: kmeans::KMeansInfo,
}

/// A fitted diagonal GMM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmModel {
    /// Mixture weights w_k (sum 1).
    pub weights: Vec<f64>,
    /// K × D means.
    #[serde(with = "mat_serde")]
    pub means: Mat<f64>,
    /// K × D diagonal variances σ²_kj.
    #[serde(with = "mat_serde")]
    pub variances: Mat<f64>,
    pub info: GmmInfo,
}

impl GmmParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), DictionaryError> {
        check_size_and_stopping("components", self.components, self.max_iter, self.tol)?;
        if !(self.variance_floor.is_finite() && self.variance_floor >= 0.0) {
            return Err(invalid(
                "variance_floor",
                format!("must be finite and >= 0, got {}", self.variance_floor),
            ));
        }
        if self.kmeans_max_iter == 0 {
            return Err(invalid("kmeans_max_iter", "must be at least 1"));
        }
        if !(self.kmeans_tol.is_finite() && self.kmeans_tol >= 0.0) {
            return Err(invalid("kmeans_tol", "must be finite and >= 0"));
        }
        Ok(())
    }
}

impl Dictionary for GmmParams {
    type Model = GmmModel;
    fn fit(
        &self,
        data: MatRef<'_, f64>,
        weights: Option<&[f64]>,
        seed: u64,
    ) -> Result<GmmModel, DictionaryError> {
        fit(data, weights, self, seed)
    }
}

/// Sufficient statistics of (weighted) data under a GMM, in coordinates shifted by `shift`.
#[derive(Debug, Clone)]
pub struct GmmStats {
    /// Σ_t w_t.
    pub mass: f64,
    /// Σ_t w_t log Σ_k exp(ℓ_tk), ℓ the unnormalised log-posterior (with `Standard`, the
    /// log-likelihood).
    pub log_likelihood: f64,
    /// S0_k = Σ_t w_t q_tk.
    pub s0: Vec<f64>,
    /// S1_kj = Σ_t w_t q_tk (x_tj − shift_j), K × D.
    pub s1: Mat<f64>,
    /// S2_kj = Σ_t w_t q_tk (x_tj − shift_j)², K × D.
    pub s2: Mat<f64>,
}

/// Posterior-weighted moments of the rows of `x` under (weights, means, variances),
/// all in coordinates shifted by `shift` (means are given unshifted). Rows are processed
/// in fixed chunks in parallel and reduced in chunk order.
pub fn sufficient_statistics(
    weights: &[f64],
    means: MatRef<'_, f64>,
    variances: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
    w: Option<&[f64]>,
    shift: &[f64],
    posterior: Posterior,
) -> GmmStats {
    let (k, d) = (means.nrows(), means.ncols());
    let prec = Mat::from_fn(k, d, |a, j| 1.0 / variances[(a, j)]);
    // Coefficients of [x − shift, (x − shift)²] in the log-density: [μ∘P, −½P] (K × 2D).
    let coef = Mat::from_fn(k, 2 * d, |a, j| {
        if j < d {
            (means[(a, j)] - shift[j]) * prec[(a, j)]
        } else {
            -0.5 * prec[(a, j - d)]
        }
    });
    let ln2pi = (2.0 * std::f64::consts::PI).ln();
    let c: Vec<f64> = (0..k)
        .map(|a| {
            let mut quad = 0.0;
            let mut logdet = 0.0;
            for j in 0..d {
                let m = means[(a, j)] - shift[j];
                quad += prec[(a, j)] * m * m;
                logdet += ln2pi + variances[(a, j)].ln();
            }
            match posterior {
                Posterior::Standard => weights[a].ln() - 0.5 * (logdet + quad),
                Posterior::ThesisLiteral => -0.5 * quad,
            }
        })
        .collect();
    let bounds = chunks(x.nrows());
    let rows = bounds.iter().map(|&(s, e)| e - s).max().unwrap_or(0);
    // Per-task scratch for [x − shift | (x − shift)²] (rows × 2D) and the K × rows
    // log-densities, reused across the chunks a task processes: allocating them per
    // chunk (megabytes each) cost a page fault per 4 KiB every EM iteration.
    let parts: Vec<GmmStats> = bounds
        .into_par_iter()
        .map_init(
            || (vec![0.0; rows * 2 * d], vec![0.0; k * rows]),
            |(xx_buf, l_buf), (s, e)| {
                let b = e - s;
                let xx_buf = &mut xx_buf[..b * 2 * d];
                let (lin, sq) = xx_buf.split_at_mut(b * d);
                for j in 0..d {
                    let sh = shift[j];
                    let dst = &mut lin[j * b..(j + 1) * b];
                    let src = x.col(j).subrows(s, b);
                    match src.try_as_col_major() {
                        Some(c) => {
                            for (o, &v) in dst.iter_mut().zip(c.as_slice()) {
                                *o = v - sh;
                            }
                        }
                        None => {
                            for (i, o) in dst.iter_mut().enumerate() {
                                *o = src[i] - sh;
                            }
                        }
                    }
                    for (o, &t) in sq[j * b..(j + 1) * b].iter_mut().zip(dst.iter()) {
                        *o = t * t;
                    }
                }
                let xx = MatRef::from_column_major_slice(&xx_buf[..], b, 2 * d);
                let l_buf = &mut l_buf[..k * b];
                matmul(
                    MatMut::from_column_major_slice_mut(&mut l_buf[..], k, b),
                    Accum::Replace,
                    coef.as_ref(),
                    xx.transpose(),
                    1.0,
                    Par::Seq,
                );
                let mut s0 = vec![0.0; k];
                let (ll, mass) = responsibilities(l_buf, &c, w.map(|w| &w[s..e]), &mut s0);
                let mut s12 = Mat::<f64>::zeros(k, 2 * d);
                matmul(
                    s12.as_mut(),
                    Accum::Replace,
                    MatRef::from_column_major_slice(&l_buf[..], k, b),
                    xx,
                    1.0,
                    Par::Seq,
                );
                let s1 = s12.subcols(0, d).to_owned();
                let s2 = s12.subcols(d, d).to_owned();
                GmmStats {
                    mass,
                    log_likelihood: ll,
                    s0,
                    s1,
                    s2,
                }
            },
        )
        .collect();
    let mut out = GmmStats {
        mass: 0.0,
        log_likelihood: 0.0,
        s0: vec![0.0; k],
        s1: Mat::zeros(k, d),
        s2: Mat::zeros(k, d),
    };
    for p in parts {
        out.mass += p.mass;
        out.log_likelihood += p.log_likelihood;
        for (a, b) in out.s0.iter_mut().zip(&p.s0) {
            *a += b;
        }
        out.s1 += p.s1;
        out.s2 += p.s2;
    }
    out
}

/// Turn the K × b log-densities `l` (column-major, one column per row of the chunk, the
/// constants `c` not yet added) into weighted responsibilities w_t q_tk in place by
/// log-sum-exp, adding Σ_t w_t q_tk to `s0`; returns (Σ_t w_t log Σ_k exp ℓ_tk, Σ_t w_t).
/// Compiled for AVX-512 or AVX2 when the CPU has it: the exponentials (`exp_kernel`)
/// vectorise, and every sum runs in the same order in each variant, so all give the
/// same bits.
fn responsibilities(l: &mut [f64], c: &[f64], w: Option<&[f64]>, s0: &mut [f64]) -> (f64, f64) {
    let chunk = Chunk { l, c, w, s0 };
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked above).
            return unsafe { responsibilities_avx512(chunk) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked above).
            return unsafe { responsibilities_avx2(chunk) };
        }
    }
    responsibilities_generic(chunk)
}

/// The arguments of [`responsibilities`].
struct Chunk<'a> {
    l: &'a mut [f64],
    c: &'a [f64],
    w: Option<&'a [f64]>,
    s0: &'a mut [f64],
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn responsibilities_avx512(chunk: Chunk<'_>) -> (f64, f64) {
    responsibilities_generic(chunk)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn responsibilities_avx2(chunk: Chunk<'_>) -> (f64, f64) {
    responsibilities_generic(chunk)
}

#[inline(always)]
fn responsibilities_generic(Chunk { l, c, w, s0 }: Chunk<'_>) -> (f64, f64) {
    let k = c.len();
    let mut ll = 0.0;
    let mut mass = 0.0;
    for (i, col) in l.chunks_exact_mut(k).enumerate() {
        let wi = w.map_or(1.0, |w| w[i]);
        for (v, &ca) in col.iter_mut().zip(c) {
            *v += ca;
        }
        let mx = col.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
        // A term below e^−40 ≈ 4e−18 of the largest (which is 1) cannot change the sum
        // of at most a few hundred terms beyond round-off (K·e^−40 < ε): taken as 0.
        for v in col.iter_mut() {
            let t = *v - mx;
            let q = exp_kernel(t);
            *v = if t < EXP_CUTOFF { 0.0 } else { q };
        }
        let sum: f64 = col.iter().sum();
        ll += wi * (mx + sum.ln());
        mass += wi;
        let scale = wi / sum;
        for (v, s0a) in col.iter_mut().zip(s0.iter_mut()) {
            *v *= scale;
            *s0a += *v;
        }
    }
    (ll, mass)
}

impl GmmModel {
    /// A model from its parameters (fitted elsewhere): K weights (≥ 0, sum 1 to 1e-9),
    /// K × D means, K × D variances (> 0), all finite. `info` is empty (no fit ran).
    pub fn from_parts(
        weights: Vec<f64>,
        means: Mat<f64>,
        variances: Mat<f64>,
    ) -> Result<GmmModel, DictionaryError> {
        let k = weights.len();
        if k == 0
            || means.nrows() != k
            || variances.nrows() != k
            || means.ncols() != variances.ncols()
        {
            return Err(invalid(
                "model",
                format!(
                    "{k} weights, {}×{} means and {}×{} variances: expected K, K×D and K×D with K ≥ 1",
                    means.nrows(),
                    means.ncols(),
                    variances.nrows(),
                    variances.ncols()
                ),
            ));
        }
        if let Some(w) = weights.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(invalid(
                "weights",
                format!("must be finite and >= 0, got {w}"),
            ));
        }
        let sum: f64 = weights.iter().sum();
        if (sum - 1.0).abs() > 1e-9 {
            return Err(invalid("weights", format!("must sum to 1, sum to {sum}")));
        }
        for a in 0..k {
            for j in 0..means.ncols() {
                let (m, v) = (means[(a, j)], variances[(a, j)]);
                if !(m.is_finite() && v.is_finite() && v > 0.0) {
                    return Err(invalid(
                        "model",
                        format!(
                            "component {a}, dimension {j}: mean {m}, variance {v} (expected finite, variance > 0)"
                        ),
                    ));
                }
            }
        }
        Ok(GmmModel {
            weights,
            means,
            variances,
            info: GmmInfo {
                log_likelihood: Vec::new(),
                iterations: 0,
                converged: false,
                kmeans: kmeans::KMeansInfo {
                    iterations: 0,
                    converged: false,
                    inertia: Vec::new(),
                    reseeded: 0,
                },
            },
        })
    }

    /// Mean per-sample log-likelihood of the (weighted) rows of `x`.
    pub fn mean_log_likelihood(&self, x: MatRef<'_, f64>, w: Option<&[f64]>) -> f64 {
        let shift = vec![0.0; x.ncols()];
        let st = self.statistics(x, w, &shift, Posterior::Standard);
        st.log_likelihood / st.mass
    }

    /// `sufficient_statistics` with this model's parameters.
    pub fn statistics(
        &self,
        x: MatRef<'_, f64>,
        w: Option<&[f64]>,
        shift: &[f64],
        posterior: Posterior,
    ) -> GmmStats {
        sufficient_statistics(
            &self.weights,
            self.means.as_ref(),
            self.variances.as_ref(),
            x,
            w,
            shift,
            posterior,
        )
    }

    /// Σ_k w_k μ_k, the mixture mean.
    pub fn mixture_mean(&self) -> Vec<f64> {
        (0..self.means.ncols())
            .map(|j| {
                (0..self.means.nrows())
                    .map(|a| self.weights[a] * self.means[(a, j)])
                    .sum()
            })
            .collect()
    }
}

/// Fit a diagonal GMM to the rows of `data` by EM, initialised by k-means (same seed).
pub fn fit(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &GmmParams,
    seed: u64,
) -> Result<GmmModel, DictionaryError> {
    params.validate()?;
    let (w, total) = check_data(data, weights)?;
    let k = params.components;
    let d = data.ncols();
    let (shift, var) = weighted_mean_var(data, &w, total);
    let floor: Vec<f64> = var
        .iter()
        .map(|v| (params.variance_floor * v).max(1e-300))
        .collect();

    let km_params = KMeansParams {
        k,
        max_iter: params.kmeans_max_iter,
        tol: params.kmeans_tol,
        local_trials: None,
    };
    let km = kmeans::fit(data, Some(&w), &km_params, seed)?;
    // Initial parameters from the hard k-means labels.
    let norms = super::linalg::row_sq_norms(data);
    let a = kmeans::assign(data, &norms, &w, km.centres.as_ref());
    let mut wk = vec![0.0; k];
    let mut means = Mat::<f64>::zeros(k, d); // shifted coordinates
    let mut vars = Mat::<f64>::zeros(k, d);
    // Column by column (the data are column-major).
    for (i, &l) in a.labels.iter().enumerate() {
        wk[l] += w[i];
    }
    let mut tmp = Vec::new();
    for j in 0..d {
        let xs = col_rows(data, j, 0, data.nrows(), &mut tmp);
        let mut acc = vec![0.0; k];
        for ((&l, &wi), &v) in a.labels.iter().zip(&w).zip(xs) {
            acc[l] += wi * (v - shift[j]);
        }
        for l in 0..k {
            means[(l, j)] = if wk[l] > 0.0 {
                acc[l] / wk[l]
            } else {
                km.centres[(l, j)] - shift[j]
            };
        }
        let mut acc = vec![0.0; k];
        for ((&l, &wi), &v) in a.labels.iter().zip(&w).zip(xs) {
            let t = v - shift[j] - means[(l, j)];
            acc[l] += wi * t * t;
        }
        for l in 0..k {
            vars[(l, j)] = acc[l];
        }
    }
    for l in 0..k {
        for j in 0..d {
            vars[(l, j)] = if wk[l] > 0.0 {
                vars[(l, j)] / wk[l]
            } else {
                var[j]
            }
            .max(floor[j]);
        }
        wk[l] /= total;
    }

    let mut info = GmmInfo {
        log_likelihood: vec![],
        iterations: 0,
        converged: false,
        kmeans: km.info,
    };
    // EM in shifted coordinates: statistics of (x − shift) under means already shifted.
    let shifted_means_as_unshifted = |m: &Mat<f64>| Mat::from_fn(k, d, |a, j| m[(a, j)] + shift[j]);
    for _ in 0..params.max_iter {
        let st = sufficient_statistics(
            &wk,
            shifted_means_as_unshifted(&means).as_ref(),
            vars.as_ref(),
            data,
            Some(&w),
            &shift,
            Posterior::Standard,
        );
        let ll = st.log_likelihood / st.mass;
        let prev = info.log_likelihood.last().copied();
        info.log_likelihood.push(ll);
        info.iterations += 1;
        // M-step.
        for a in 0..k {
            let n = st.s0[a];
            if n > 1e-12 * st.mass {
                for j in 0..d {
                    let m = st.s1[(a, j)] / n;
                    means[(a, j)] = m;
                    vars[(a, j)] = (st.s2[(a, j)] / n - m * m).max(floor[j]);
                }
            }
            wk[a] = n / st.mass;
        }
        if let Some(p) = prev
            && (ll - p).abs() < params.tol
        {
            info.converged = true;
            break;
        }
    }
    let means = shifted_means_as_unshifted(&means);
    Ok(GmmModel {
        weights: wk,
        means,
        variances: vars,
        info,
    })
}
