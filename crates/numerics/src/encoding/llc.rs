//! Locality-constrained linear coding (thesis eq. 2.27–2.28; Wang et al. 2010, the
//! approximated LLC of their section 3): for each descriptor x, B = the M nearest codewords,
//! C = (B − 1xᵀ)(B − 1xᵀ)ᵀ, C ← C + β tr(C) I, solve C c = 1, c ← c / Σc, and place c at
//! the codewords' indices (zeros elsewhere). The shape code is the max pooling over
//! descriptors (eq. 2.28, zeros included), then L2 normalisation as Wang et al. do.
//! Weights do not enter max pooling.

use super::{Encoding, EncodingError, Normalisation, check_input, codebook, invalid, pool_chunks};
use crate::dictionary::DictionaryModel;
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use serde::{Deserialize, Serialize};

/// LLC parameters; not from the thesis: `neighbours = 5` (Wang et al. 2010's M),
/// `beta = 1e-4` (the regulariser of Wang et al.'s released code), L2 normalisation only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LlcParams {
    /// M, the number of nearest codewords per descriptor.
    pub neighbours: usize,
    /// Conditioning regulariser β (relative to tr C).
    pub beta: f64,
    pub normalise: Normalisation,
}

impl Default for LlcParams {
    fn default() -> Self {
        LlcParams {
            neighbours: 5,
            beta: 1e-4,
            normalise: Normalisation {
                power: false,
                l2: true,
            },
        }
    }
}

impl LlcParams {
    pub fn validate(&self) -> Result<(), EncodingError> {
        if self.neighbours == 0 {
            return Err(invalid("neighbours", "must be at least 1"));
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return Err(invalid(
                "beta",
                format!("must be finite and > 0, got {}", self.beta),
            ));
        }
        Ok(())
    }
}

/// Solve `c w = 1` for the regularised local covariance (symmetric positive definite
/// once β tr(C) is on its diagonal) by faer's Cholesky factorisation; `None` when the
/// factorisation fails (C not positive definite, which only NaN input can cause).
fn solve_ones_spd(c: &Mat<f64>) -> Option<Vec<f64>> {
    let llt = c.llt(Side::Lower).ok()?;
    let w = llt.solve(Mat::<f64>::ones(c.nrows(), 1));
    Some((0..c.nrows()).map(|i| w[(i, 0)]).collect())
}

/// The LLC code of one descriptor: (codeword index, coefficient) for its M neighbours.
pub fn llc_code(
    x: &[f64],
    centres: MatRef<'_, f64>,
    sq_dists: &[f64],
    m: usize,
    beta: f64,
) -> Vec<(usize, f64)> {
    let k = centres.nrows();
    let m = m.min(k);
    let mut idx: Vec<usize> = (0..k).collect();
    idx.sort_by(|&a, &b| sq_dists[a].total_cmp(&sq_dists[b]).then(a.cmp(&b)));
    idx.truncate(m);
    let d = x.len();
    let mut c = Mat::<f64>::zeros(m, m);
    for (p, &a) in idx.iter().enumerate() {
        for (q, &b) in idx.iter().enumerate().skip(p) {
            let mut s = 0.0;
            for j in 0..d {
                s += (centres[(a, j)] - x[j]) * (centres[(b, j)] - x[j]);
            }
            c[(p, q)] = s;
            c[(q, p)] = s;
        }
    }
    let tr: f64 = (0..m).map(|p| c[(p, p)]).sum();
    let reg = if tr > 0.0 { beta * tr } else { beta };
    for p in 0..m {
        c[(p, p)] += reg;
    }
    let coef = solve_ones_spd(&c).unwrap_or_else(|| vec![1.0 / m as f64; m]);
    let sum: f64 = coef.iter().sum();
    let coef: Vec<f64> = if sum != 0.0 && sum.is_finite() {
        coef.iter().map(|v| v / sum).collect()
    } else {
        vec![1.0 / m as f64; m]
    };
    idx.into_iter().zip(coef).collect()
}

impl Encoding for LlcParams {
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        Ok(model.size())
    }
    fn encode(
        &self,
        model: &DictionaryModel,
        x: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError> {
        self.validate()?;
        check_input(model, x, weights)?;
        let cb = codebook(model);
        let k = cb.centres.nrows();
        let per_chunk = |s: usize, dist: MatRef<'_, f64>| {
            let mut pooled = vec![0.0f64; k]; // max with the implicit zeros
            for i in 0..dist.ncols() {
                let row: Vec<f64> = (0..x.ncols()).map(|j| x[(s + i, j)]).collect();
                let dcol: Vec<f64> = (0..k).map(|a| dist[(a, i)]).collect();
                for (a, v) in llc_code(&row, cb.centres.as_ref(), &dcol, self.neighbours, self.beta)
                {
                    pooled[a] = pooled[a].max(v);
                }
            }
            pooled
        };
        let mut out = pool_chunks(cb.centres.as_ref(), x, per_chunk, f64::max);
        self.normalise.apply(&mut out);
        Ok(out)
    }
}
