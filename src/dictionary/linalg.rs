//! Small dense helpers shared by the dictionary, encoding and distance modules.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

/// Rows per work unit. Fixed (never derived from the thread count) so that every
/// chunked reduction sums the same partial results in the same order on any machine.
pub(crate) const CHUNK: usize = 1024;

/// Row ranges `[start, end)` covering `0..n`: `CHUNK` rows each, or fewer (down to 64)
/// when n is small, so a few thousand wide rows (signatures) still make work for every
/// core. The size depends on n only, never on the thread count.
pub(crate) fn chunks(n: usize) -> Vec<(usize, usize)> {
    let size = (n / 16).clamp(64, CHUNK);
    (0..n.div_ceil(size))
        .map(|c| (c * size, ((c + 1) * size).min(n)))
        .collect()
}

/// The first non-finite entry, scanning rows then columns.
pub(crate) fn first_non_finite(x: MatRef<'_, f64>) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    for j in 0..x.ncols() {
        for i in 0..x.nrows() {
            if !x[(i, j)].is_finite() {
                if best.is_none_or(|(bi, bj)| (i, j) < (bi, bj)) {
                    best = Some((i, j));
                }
                break;
            }
        }
    }
    best
}

/// Squared Euclidean norms of the rows.
pub(crate) fn row_sq_norms(x: MatRef<'_, f64>) -> Vec<f64> {
    let mut out = vec![0.0; x.nrows()];
    for j in 0..x.ncols() {
        let col = x.col(j);
        for (i, o) in out.iter_mut().enumerate() {
            let v = col[i];
            *o += v * v;
        }
    }
    out
}

/// Squared distances between the rows of `c` (k × D) and the rows of `x` (b × D), as a
/// k × b matrix (one column per point of `x`): ‖c‖² − 2 c·x + ‖x‖², clamped at 0.
pub(crate) fn sq_dists_t(
    c: MatRef<'_, f64>,
    c_norms: &[f64],
    x: MatRef<'_, f64>,
    x_norms: &[f64],
) -> Mat<f64> {
    let (k, b) = (c.nrows(), x.nrows());
    let mut g = Mat::<f64>::zeros(k, b);
    matmul(g.as_mut(), Accum::Replace, c, x.transpose(), -2.0, Par::Seq);
    for i in 0..b {
        for j in 0..k {
            g[(j, i)] = (g[(j, i)] + c_norms[j] + x_norms[i]).max(0.0);
        }
    }
    g
}

/// Weighted column means and (population) variances.
pub(crate) fn weighted_mean_var(x: MatRef<'_, f64>, w: &[f64], total: f64) -> (Vec<f64>, Vec<f64>) {
    let d = x.ncols();
    let mut mean = vec![0.0; d];
    let mut var = vec![0.0; d];
    for j in 0..d {
        let col = x.col(j);
        let m: f64 = (0..x.nrows()).map(|i| w[i] * col[i]).sum::<f64>() / total;
        let v: f64 = (0..x.nrows())
            .map(|i| w[i] * (col[i] - m) * (col[i] - m))
            .sum::<f64>()
            / total;
        mean[j] = m;
        var[j] = v;
    }
    (mean, var)
}

/// Rows `s..s + b` of column `j` of `x` as a slice: borrowed when the column is
/// contiguous (every `Mat` and its row ranges), else copied into `tmp`.
pub(crate) fn col_rows<'a>(
    x: MatRef<'a, f64>,
    j: usize,
    s: usize,
    b: usize,
    tmp: &'a mut Vec<f64>,
) -> &'a [f64] {
    let c = x.col(j).subrows(s, b);
    match c.try_as_col_major() {
        Some(c) => c.as_slice(),
        None => {
            tmp.clear();
            tmp.extend((0..b).map(|i| c[i]));
            tmp
        }
    }
}
