//! Uncertainty of the scores: bootstrap confidence intervals and paired randomisation
//! tests with Holm's correction. Not from the thesis (no SHREC report has them);
//! standard procedures (Efron & Tibshirani 1993 percentile bootstrap; Smucker, Allan &
//! Carterette 2007 for randomisation tests in retrieval evaluation; Holm 1979).
//!
//! Input per method: one row of six scores per query (NaN where a score is undefined,
//! e.g. the AP of a one-model class), the same queries in the same order for every
//! method.
//!
//! - **Bootstrap**: resample b (b = 0..B) draws n query indices with replacement from
//!   `Rng::stream(seed, b)` (kept as per-query multiplicities); every method is evaluated on the same resamples. The
//!   interval is the (α/2, 1 − α/2) percentile of the B resampled means (linear
//!   interpolation between order statistics, "type 7").
//! - **Randomisation test** for methods a, b and score s: with d_q = x_aq − x_bq, the
//!   statistic is |Σ_q d_q|; flip f multiplies each d_q by an independent random sign
//!   (drawn from `Rng::stream(seed, f)`); p = (1 + #{f : |Σ s_fq d_q| ≥ |Σ d_q|}) / (F + 1).
//!   A NaN score counts as 0 (left out), which is exact when the undefined entries are the
//!   same queries for every method, as they are for scores over the same classes.
//! - **Holm**: per score, the p-values of all pairs are adjusted step-down,
//!   p_(i) ← max_{j ≤ i} min(1, (m − j + 1) p_(j)); a pair differs significantly when the
//!   adjusted p is below α.
//!
//! Both are parallel (rayon) over resamples/flips with fixed streams and fixed-order
//! sums, so results do not depend on the thread count.

use crate::rng::Rng;
use rayon::prelude::*;

/// Parameters of the uncertainty analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignificanceConfig {
    /// Bootstrap resamples (default 1,000).
    pub resamples: usize,
    /// Sign flips per randomisation test (default 10,000).
    pub flips: usize,
    /// Seed of every random stream (default 0x5eed).
    pub seed: u64,
    /// Confidence level of the intervals (default 0.95).
    pub level: f64,
    /// Family-wise significance level of the Holm-corrected tests (default 0.05).
    pub alpha: f64,
}

impl Default for SignificanceConfig {
    /// Not from the thesis (it has no significance analysis): conventional choices,
    /// 1,000 bootstrap resamples for 95% intervals, 10,000 sign flips, α = 0.05.
    fn default() -> Self {
        SignificanceConfig {
            resamples: 1000,
            flips: 10_000,
            seed: 0x5eed,
            level: 0.95,
            alpha: 0.05,
        }
    }
}

/// Invalid significance parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("resamples must be at least 1")]
    Resamples,
    #[error("flips must be at least 1")]
    Flips,
    #[error("level must be in (0, 1), got {0}")]
    Level(f64),
    #[error("alpha must be in (0, 1), got {0}")]
    Alpha(f64),
}

impl SignificanceConfig {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.resamples == 0 {
            return Err(ConfigError::Resamples);
        }
        if self.flips == 0 {
            return Err(ConfigError::Flips);
        }
        if !(self.level > 0.0 && self.level < 1.0) {
            return Err(ConfigError::Level(self.level));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(ConfigError::Alpha(self.alpha));
        }
        Ok(())
    }
}

fn nan_mean(vals: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0, 0usize);
    for v in vals {
        if !v.is_nan() {
            s += v;
            c += 1;
        }
    }
    if c == 0 { f64::NAN } else { s / c as f64 }
}

/// Type-7 quantile of sorted data.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Bootstrap percentile intervals `[method][score] = (lo, hi)` of the mean of each
/// score. `methods[m][q]` are method m's six scores of query q.
pub fn bootstrap_ci(methods: &[Vec<[f64; 6]>], cfg: &SignificanceConfig) -> Vec<[(f64, f64); 6]> {
    let nq = methods.first().map_or(0, Vec::len);
    if nq == 0 {
        return vec![[(f64::NAN, f64::NAN); 6]; methods.len()];
    }
    // means[b][m][s]: resample b as multiplicities w_q (how often query q was drawn), so
    // each mean is a sequential weighted sum over the queries.
    let means: Vec<Vec<[f64; 6]>> = (0..cfg.resamples)
        .into_par_iter()
        .map(|b| {
            let mut rng = Rng::stream(cfg.seed, b as u64);
            let mut w = vec![0u32; nq];
            for _ in 0..nq {
                w[rng.below(nq)] += 1;
            }
            methods
                .iter()
                .map(|x| {
                    let mut sum = [0.0f64; 6];
                    let mut cnt = [0u64; 6];
                    for (row, &wq) in x.iter().zip(&w) {
                        if wq == 0 {
                            continue;
                        }
                        for s in 0..6 {
                            if !row[s].is_nan() {
                                sum[s] += wq as f64 * row[s];
                                cnt[s] += wq as u64;
                            }
                        }
                    }
                    std::array::from_fn(|s| {
                        if cnt[s] == 0 {
                            f64::NAN
                        } else {
                            sum[s] / cnt[s] as f64
                        }
                    })
                })
                .collect()
        })
        .collect();
    let tail = (1.0 - cfg.level) / 2.0;
    (0..methods.len())
        .map(|m| {
            std::array::from_fn(|s| {
                let mut v: Vec<f64> = means
                    .iter()
                    .map(|b| b[m][s])
                    .filter(|v| !v.is_nan())
                    .collect();
                v.sort_by(f64::total_cmp);
                (quantile(&v, tail), quantile(&v, 1.0 - tail))
            })
        })
        .collect()
}

/// One paired randomisation test.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTest {
    pub a: usize,
    pub b: usize,
    /// Score index (see `metrics::SCORE_NAMES`).
    pub score: usize,
    /// Mean over queries of score(a) − score(b).
    pub mean_diff: f64,
    /// Unadjusted two-sided p-value.
    pub p: f64,
    /// Holm-adjusted p-value (over all pairs, per score).
    pub p_holm: f64,
    /// p_holm < alpha.
    pub significant: bool,
}

/// Paired randomisation tests of every pair a < b and every score, Holm-corrected per
/// score. `methods[m][q]` as in [`bootstrap_ci`].
pub fn paired_tests(methods: &[Vec<[f64; 6]>], cfg: &SignificanceConfig) -> Vec<PairTest> {
    let nm = methods.len();
    let nq = methods.first().map_or(0, Vec::len);
    if nm < 2 {
        return Vec::new();
    }
    let pairs: Vec<(usize, usize)> = (0..nm)
        .flat_map(|a| (a + 1..nm).map(move |b| (a, b)))
        .collect();
    // Flip sums are linear in the methods: Σ_q s_q (x_aq − x_bq) = Σ s_q x_aq − Σ s_q x_bq,
    // so each flip accumulates one signed sum per (method, score) (nq × 6·nm work) and
    // every pair is a difference of two of them. NaN counts as 0 (exact when, as for
    // scores of the same classes, the undefined entries are the same for every method).
    let width = nm * 6;
    let mut x = vec![0.0f64; nq * width];
    for q in 0..nq {
        for m in 0..nm {
            for s in 0..6 {
                let v = methods[m][q][s];
                x[q * width + m * 6 + s] = if v.is_nan() { 0.0 } else { v };
            }
        }
    }
    let xr = &x;
    let column = |k: usize| (0..nq).map(move |q| xr[q * width + k]);
    let totals: Vec<f64> = (0..width).map(|k| column(k).sum::<f64>()).collect();
    // thresh[p·6 + s]: |observed statistic| minus a rounding tolerance.
    let thresh: Vec<f64> = pairs
        .iter()
        .flat_map(|&(a, b)| {
            let (totals, column) = (&totals, &column);
            (0..6).map(move |s| {
                let (ka, kb) = (a * 6 + s, b * 6 + s);
                let scale: f64 = column(ka).zip(column(kb)).map(|(u, v)| (u - v).abs()).sum();
                (totals[ka] - totals[kb]).abs() - 1e-9 * (1.0 + scale)
            })
        })
        .collect();
    // Count, per (pair, score), flips at least as extreme. Flips come in fixed chunks of
    // 256 (flip f always uses `Rng::stream(seed, f)`); each chunk's sums are one matrix
    // product S·X (S: chunk × nq of ±1, X: nq × 6·nm), computed sequentially within the
    // chunk; chunks run in parallel and integer counts add exactly, so the result does not
    // depend on the thread count.
    let chunk = 256usize;
    let n_chunks = cfg.flips.div_ceil(chunk);
    let xm = faer::Mat::<f64>::from_fn(nq, width, |q, k| x[q * width + k]);
    let counts: Vec<u64> = (0..n_chunks)
        .into_par_iter()
        .map(|c| {
            let flips: Vec<usize> = (c * chunk..((c + 1) * chunk).min(cfg.flips)).collect();
            let mut signs = faer::Mat::<f64>::zeros(flips.len(), nq);
            for (i, &f) in flips.iter().enumerate() {
                let mut rng = Rng::stream(cfg.seed, f as u64);
                let mut bits = 0u64;
                for q in 0..nq {
                    if q % 64 == 0 {
                        bits = rng.next_u64();
                    }
                    signs[(i, q)] = if bits & 1 == 1 { 1.0 } else { -1.0 };
                    bits >>= 1;
                }
            }
            let mut acc = faer::Mat::<f64>::zeros(flips.len(), width);
            faer::linalg::matmul::matmul(
                acc.as_mut(),
                faer::Accum::Replace,
                signs.as_ref(),
                xm.as_ref(),
                1.0,
                faer::Par::Seq,
            );
            let mut counts = vec![0u64; pairs.len() * 6];
            for i in 0..flips.len() {
                for (p, &(a, b)) in pairs.iter().enumerate() {
                    for s in 0..6 {
                        if (acc[(i, a * 6 + s)] - acc[(i, b * 6 + s)]).abs() >= thresh[p * 6 + s] {
                            counts[p * 6 + s] += 1;
                        }
                    }
                }
            }
            counts
        })
        .reduce(
            || vec![0u64; pairs.len() * 6],
            |mut x, y| {
                x.iter_mut().zip(y).for_each(|(a, b)| *a += b);
                x
            },
        );
    let mut tests: Vec<PairTest> = Vec::with_capacity(pairs.len() * 6);
    for (p, &(a, b)) in pairs.iter().enumerate() {
        for s in 0..6 {
            let k = p * 6 + s;
            let mean_diff = nan_mean((0..nq).map(|q| methods[a][q][s] - methods[b][q][s]));
            tests.push(PairTest {
                a,
                b,
                score: s,
                mean_diff,
                p: (1 + counts[k]) as f64 / (cfg.flips + 1) as f64,
                p_holm: f64::NAN,
                significant: false,
            });
        }
    }
    for s in 0..6 {
        let idx: Vec<usize> = (0..tests.len()).filter(|&i| tests[i].score == s).collect();
        let ps: Vec<f64> = idx.iter().map(|&i| tests[i].p).collect();
        for (i, adj) in idx.iter().zip(holm(&ps)) {
            tests[*i].p_holm = adj;
            tests[*i].significant = adj < cfg.alpha;
        }
    }
    tests
}

/// Holm's step-down adjustment of p-values (returned in input order).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]).then(i.cmp(&j)));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        let adj = ((m - rank) as f64 * p[i]).min(1.0);
        running = running.max(adj);
        out[i] = running;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_hand_computed() {
        // p = 0.01, 0.04, 0.03, m = 3: sorted 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 → max 0.06.
        let a = holm(&[0.01, 0.04, 0.03]);
        assert!((a[0] - 0.03).abs() < 1e-15);
        assert!((a[2] - 0.06).abs() < 1e-15);
        assert!((a[1] - 0.06).abs() < 1e-15);
        assert_eq!(holm(&[0.9, 0.8]), vec![1.0, 1.0]);
    }

    #[test]
    fn bootstrap_of_constant_is_degenerate_and_brackets_mean() {
        let cfg = SignificanceConfig {
            resamples: 200,
            ..Default::default()
        };
        let constant = vec![[0.5; 6]; 30];
        let ci = bootstrap_ci(&[constant], &cfg);
        assert_eq!(ci[0][0], (0.5, 0.5));
        let varied: Vec<[f64; 6]> = (0..50).map(|q| [(q % 2) as f64; 6]).collect();
        let ci = bootstrap_ci(&[varied], &cfg);
        let (lo, hi) = ci[0][1];
        assert!(lo < 0.5 && hi > 0.5 && lo > 0.2 && hi < 0.8, "{lo} {hi}");
    }

    #[test]
    fn randomisation_test_exact_small_case() {
        // 3 queries, differences d = (1, 1, 1) on every score: of the 8 sign patterns only
        // all-plus and all-minus reach |Σ| = 3, so with many flips p → 1/4.
        let a = vec![[1.0; 6]; 3];
        let b = vec![[0.0; 6]; 3];
        let cfg = SignificanceConfig {
            flips: 20_000,
            ..Default::default()
        };
        let t = paired_tests(&[a.clone(), b], &cfg);
        assert_eq!(t.len(), 6);
        for x in &t {
            assert!((x.p - 0.25).abs() < 0.015, "{}", x.p);
            assert_eq!(x.mean_diff, 1.0);
        }
        // Identical methods: every flip is as extreme, p = 1.
        let t = paired_tests(&[a.clone(), a], &cfg);
        assert!(t.iter().all(|x| x.p == 1.0 && !x.significant));
    }

    #[test]
    fn clear_difference_is_significant_and_deterministic() {
        let mut rng = Rng::seed_from(3);
        let a: Vec<[f64; 6]> = (0..100).map(|_| [0.6 + 0.1 * rng.uniform(); 6]).collect();
        let b: Vec<[f64; 6]> = (0..100).map(|_| [0.5 + 0.1 * rng.uniform(); 6]).collect();
        let c: Vec<[f64; 6]> = a.iter().map(|x| x.map(|v| v + 1e-4)).collect();
        let cfg = SignificanceConfig {
            flips: 2000,
            ..Default::default()
        };
        let t1 = paired_tests(&[a.clone(), b.clone(), c.clone()], &cfg);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let t2 = pool.install(|| paired_tests(&[a, b, c], &cfg));
        assert_eq!(t1, t2, "results must not depend on the thread count");
        let ab = t1.iter().find(|t| t.a == 0 && t.b == 1).unwrap();
        assert!(ab.significant && ab.p < 0.001);
    }
}
