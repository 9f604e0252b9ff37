//! Sparse × dense products W·X for the solver's Rayleigh–Ritz steps and residuals.
//!
//! X is taken [`BLOCK`] columns at a time and copied row-major, so one pass over W's
//! stored entries updates all the block's columns with contiguous loads and stores.
//! Column by column (as faer's general `sparse_dense_matmul` does it for a CSC matrix),
//! every entry of W is read once per column and each update is a scattered scalar; in
//! the refinement of a slice (W times ~50 vectors) that product was 8 % of the whole solve
//! on 3,000-point clouds.

use faer::reborrow::ReborrowMut;
use faer::sparse::SparseColMat;
use faer::{MatMut, MatRef};
use rayon::prelude::*;

/// Columns per pass over W.
pub(crate) const BLOCK: usize = 8;

/// W · X for the columns `c0 .. c0 + w` of `x` (w ≤ [`BLOCK`]), row-major: entry
/// (i, c) at `i * BLOCK + c` (columns c ≥ w are zero).
pub(crate) fn block_product(
    stiffness: &SparseColMat<usize, f64>,
    x: MatRef<'_, f64>,
    c0: usize,
    w: usize,
) -> Vec<f64> {
    const B: usize = BLOCK;
    let n = x.nrows();
    let mut xr = vec![0.0f64; n * B];
    for c in 0..w {
        let col = x.col(c0 + c);
        for i in 0..n {
            xr[i * B + c] = col[i];
        }
    }
    let mut r = vec![0.0f64; n * B];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
        // `accumulate_avx2`'s target feature.
        unsafe { accumulate_avx2(stiffness, &xr, &mut r) };
        return r;
    }
    accumulate(stiffness, &xr, &mut r);
    r
}

/// `accumulate` compiled for AVX2 (the crate's baseline is x86-64 SSE2). Same operations
/// in the same order (no FMA contraction), so the result does not depend on the path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn accumulate_avx2(stiffness: &SparseColMat<usize, f64>, xr: &[f64], r: &mut [f64]) {
    accumulate(stiffness, xr, r);
}

/// r += W x for row-major blocks of [`BLOCK`] columns.
#[inline(always)]
fn accumulate(stiffness: &SparseColMat<usize, f64>, xr: &[f64], r: &mut [f64]) {
    const B: usize = BLOCK;
    let sym = stiffness.symbolic();
    for (j, xj) in xr.chunks_exact(B).enumerate() {
        for (&i, &wij) in sym
            .row_idx_of_col_raw(j)
            .iter()
            .zip(stiffness.val_of_col(j))
        {
            for (d, s) in r[i * B..(i + 1) * B].iter_mut().zip(xj) {
                *d += wij * s;
            }
        }
    }
}

/// out = W · X (W square, both triangles stored or not: the product is that of the stored
/// matrix). Blocks of columns in parallel when `parallel`.
pub(crate) fn sparse_times_dense(
    stiffness: &SparseColMat<usize, f64>,
    x: MatRef<'_, f64>,
    out: MatMut<'_, f64>,
    parallel: bool,
) {
    let (n, k) = (x.nrows(), x.ncols());
    let starts: Vec<usize> = (0..k).step_by(BLOCK).collect();
    let run = |&c0: &usize| block_product(stiffness, x, c0, BLOCK.min(k - c0));
    let blocks: Vec<Vec<f64>> = if parallel {
        starts.par_iter().map(run).collect()
    } else {
        starts.iter().map(run).collect()
    };
    let mut out = out;
    for (&c0, r) in starts.iter().zip(&blocks) {
        for c in 0..BLOCK.min(k - c0) {
            let mut col = out.rb_mut().col_mut(c0 + c);
            for i in 0..n {
                col[i] = r[i * BLOCK + c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use faer::sparse::Triplet;

    /// W · X as a new matrix.
    pub(crate) fn product(
        stiffness: &SparseColMat<usize, f64>,
        x: MatRef<'_, f64>,
        parallel: bool,
    ) -> Mat<f64> {
        let mut out = Mat::<f64>::zeros(x.nrows(), x.ncols());
        sparse_times_dense(stiffness, x, out.as_mut(), parallel);
        out
    }

    #[test]
    fn matches_the_dense_product_for_every_column_count() {
        // A non-symmetric 5 × 5 pattern (so a transposed traversal would be caught) and
        // 1 to 19 columns: partial and whole blocks.
        let t = [
            (0, 0, 2.0),
            (1, 0, -1.0),
            (4, 0, 0.5),
            (1, 1, 3.0),
            (2, 1, 1.5),
            (0, 2, -2.0),
            (2, 2, 1.0),
            (3, 3, 4.0),
            (4, 3, -0.25),
            (1, 4, 0.75),
            (4, 4, 1.0),
        ];
        let trip: Vec<Triplet<usize, usize, f64>> =
            t.iter().map(|&(i, j, v)| Triplet::new(i, j, v)).collect();
        let w = SparseColMat::<usize, f64>::try_new_from_triplets(5, 5, &trip).unwrap();
        let mut dense = [[0.0f64; 5]; 5];
        for &(i, j, v) in &t {
            dense[i][j] = v;
        }
        for k in 1..20 {
            let x = Mat::<f64>::from_fn(5, k, |i, c| (i as f64 + 1.0) * 0.3 - c as f64);
            for parallel in [false, true] {
                let y = product(&w, x.as_ref(), parallel);
                for c in 0..k {
                    for i in 0..5 {
                        let want: f64 = (0..5).map(|j| dense[i][j] * x[(j, c)]).sum();
                        assert!((y[(i, c)] - want).abs() < 1e-13, "k {k} ({i}, {c})");
                    }
                }
            }
        }
    }
}
