//! Euclidean distances between signatures: d_ij = ‖x_i − x_j‖, via a Gram matrix of the
//! mean-centred signatures (one GEMM), clamped at 0, with an exact zero diagonal and exact
//! symmetry.

use super::{Distance, DistanceError, check_signatures};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

/// Euclidean distance (no parameters).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct EuclideanParams {}

/// Squared Euclidean distances between the rows of `x` (N × N).
pub fn squared_distances(x: MatRef<'_, f64>) -> Mat<f64> {
    let n = x.nrows();
    let (_, xc) = centre_rows(x);
    let g = product(xc.as_ref(), xc.transpose());
    let diag: Vec<f64> = (0..n).map(|i| g[(i, i)]).collect();
    let mut out = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..j {
            let v = (diag[i] + diag[j] - 2.0 * g[(i, j)]).max(0.0);
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// The mean row of `x` and the rows of `x` minus it.
pub(crate) fn centre_rows(x: MatRef<'_, f64>) -> (Vec<f64>, Mat<f64>) {
    let (n, d) = (x.nrows(), x.ncols());
    let mean: Vec<f64> = (0..d)
        .map(|j| x.col(j).iter().sum::<f64>() / n as f64)
        .collect();
    let xc = Mat::from_fn(n, d, |i, j| x[(i, j)] - mean[j]);
    (mean, xc)
}

/// The product a·b (faer's GEMM, in parallel).
pub(crate) fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(out.as_mut(), Accum::Replace, a, b, 1.0, Par::rayon(0));
    out
}

/// Euclidean distances between the rows of `x` (N × N).
pub fn distances(x: MatRef<'_, f64>) -> Mat<f64> {
    let mut d = squared_distances(x);
    for j in 0..d.ncols() {
        for i in 0..d.nrows() {
            d[(i, j)] = d[(i, j)].sqrt();
        }
    }
    d
}

impl Distance for EuclideanParams {
    fn dissimilarities(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        check_signatures(x, 1, "euclidean")?;
        Ok(distances(x))
    }
}
