//! PCA to d dimensions, then Euclidean distances (thesis 4.4.2: "Euclidean distance after
//! reducing the dimensionality of the feature vector to 50 using Principal Component
//! Analysis"). The signatures are centred (no scaling, no whitening, as scikit-learn's
//! `PCA` defaults), the principal axes are the leading eigenvectors of the covariance,
//! computed from the N × N Gram matrix when N ≤ D and from the D × D scatter matrix
//! otherwise. If d exceeds the rank r of the centred data, only the r components with
//! non-negligible variance are kept (eigenvalue > 1e-12 × the largest): the remaining
//! directions carry no variance, so the distances equal those of a d-dimensional
//! projection padded with zeros.

use super::euclidean::{centre_rows, distances, product};
use super::{Distance, DistanceError, check_signatures, invalid};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par, Side};
use serde::{Deserialize, Serialize};

/// PCA parameters. `dims = 50` is the thesis's (4.4.2).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PcaParams {
    pub dims: usize,
}

impl Default for PcaParams {
    fn default() -> Self {
        PcaParams { dims: 50 }
    }
}

impl PcaParams {
    pub fn validate(&self) -> Result<(), DistanceError> {
        if self.dims == 0 {
            return Err(invalid("dims", "must be at least 1"));
        }
        Ok(())
    }
}

/// A PCA of N signatures.
#[derive(Debug, Clone)]
pub struct Pca {
    /// Column means (D).
    pub mean: Vec<f64>,
    /// d' × D principal axes (unit rows, orthogonal), by decreasing variance.
    pub components: Mat<f64>,
    /// Their variances (eigenvalues of the covariance with divisor N − 1).
    pub variances: Vec<f64>,
    /// N × d' projected signatures.
    pub scores: Mat<f64>,
}

/// PCA of the rows of `x`, keeping at most `dims` components (see the module docs).
pub fn pca(x: MatRef<'_, f64>, dims: usize) -> Result<Pca, DistanceError> {
    let (n, d) = (x.nrows(), x.ncols());
    let (mean, xc) = centre_rows(x);
    let denom = (n.max(2) - 1) as f64;
    let (evals, axes): (Vec<f64>, Mat<f64>) = if n <= d {
        let evd = product(xc.as_ref(), xc.transpose())
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| DistanceError::Numerical("PCA eigendecomposition"))?;
        let s: Vec<f64> = evd.S().column_vector().iter().copied().collect();
        let u = evd.U();
        // axes v = Xcᵀ u / ‖Xcᵀ u‖ (= Xcᵀ u / √λ)
        (s, product(xc.transpose(), u))
    } else {
        let evd = product(xc.transpose(), xc.as_ref())
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| DistanceError::Numerical("PCA eigendecomposition"))?;
        let s: Vec<f64> = evd.S().column_vector().iter().copied().collect();
        (s, evd.U().to_owned())
    };
    // Descending order, drop negligible ones.
    let lmax = evals.iter().copied().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..evals.len())
        .filter(|&i| evals[i] > 1e-12 * lmax && lmax > 0.0)
        .collect();
    order.sort_by(|&a, &b| evals[b].total_cmp(&evals[a]).then(a.cmp(&b)));
    order.truncate(dims);
    let m = order.len();
    let mut components = Mat::<f64>::zeros(m, d);
    for (r, &i) in order.iter().enumerate() {
        let norm = (0..d)
            .map(|j| axes[(j, i)] * axes[(j, i)])
            .sum::<f64>()
            .sqrt();
        // Deterministic sign: largest-magnitude entry positive.
        let mut big = 0;
        for j in 0..d {
            if axes[(j, i)].abs() > axes[(big, i)].abs() {
                big = j;
            }
        }
        let sign = if axes[(big, i)] < 0.0 { -1.0 } else { 1.0 };
        for j in 0..d {
            components[(r, j)] = sign * axes[(j, i)] / norm;
        }
    }
    let mut scores = Mat::<f64>::zeros(n, m);
    matmul(
        scores.as_mut(),
        Accum::Replace,
        xc.as_ref(),
        components.transpose(),
        1.0,
        Par::Seq,
    );
    let variances = order.iter().map(|&i| evals[i] / denom).collect();
    Ok(Pca {
        mean,
        components,
        variances,
        scores,
    })
}

impl Distance for PcaParams {
    fn dissimilarities(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        self.validate()?;
        check_signatures(x, 1, "pca-euclidean")?;
        let p = pca(x, self.dims)?;
        if p.scores.ncols() == 0 {
            return Ok(Mat::zeros(x.nrows(), x.nrows()));
        }
        Ok(distances(p.scores.as_ref()))
    }
}
