//! Locality-constrained linear coding (thesis eq. 2.27–2.28; Wang et al. 2010, the
//! approximated LLC of their section 3): for each descriptor x, B = the M nearest codewords,
//! C = (B − 1xᵀ)(B − 1xᵀ)ᵀ, C ← C + β tr(C) I, solve C c = 1, c ← c / Σc, and place c at
//! the codewords' indices (zeros elsewhere). The shape code is the max pooling over
//! descriptors (eq. 2.28, zeros included), then L2 normalisation as Wang et al. do.
//! Weights do not enter max pooling.

use super::{Checked, Encoding, EncodingError, Normalisation, codebook, invalid, pool_rows};
use faer::linalg::solvers::Solve;
use faer::{ColRef, Mat, MatRef, Side};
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
    fn validate(&self) -> Result<(), EncodingError> {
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
    fn normalisation(&self) -> Normalisation {
        self.normalise
    }
    /// Max pooling of the rows' codes, with the implicit zeros (`pool_rows` starts each
    /// chunk from zeros).
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        let cb = codebook(input.model);
        let x = input.x;
        let max_code = |pooled: &mut [f64], row: usize, d: ColRef<'_, f64>| {
            let point: Vec<f64> = x.row(row).iter().copied().collect();
            let dists: Vec<f64> = d.iter().copied().collect();
            let centres = cb.centres.as_ref();
            for (a, v) in llc_code(&point, centres, &dists, self.neighbours, self.beta) {
                pooled[a] = pooled[a].max(v);
            }
        };
        Ok(pool_rows(&cb, x, f64::max, max_code))
    }
}
