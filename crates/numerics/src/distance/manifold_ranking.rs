//! Manifold Ranking (Zhou et al. 2004; thesis 4.3): a symmetric k-nearest-neighbour graph
//! with heat-kernel weights W_ij = exp(−‖x_i − x_j‖² / 2σ²) (W_ii = 0; an edge exists if j
//! is among i's k nearest or i among j's), the normalised affinity S = D^{-1/2} W D^{-1/2}
//! (D = diag(W1)), and the closed-form ranking F = (I − αS)^{-1} (Zhou et al.'s F* up to
//! the factor 1 − α, which does not change rankings). Column/row i of F (F is symmetric)
//! ranks every shape for query i. Dissimilarities: `scores_to_dissimilarities`.

use super::euclidean::squared_distances;
use super::{
    Distance, DistanceError, check_ranking_graph, check_signatures, invalid,
    scores_to_dissimilarities,
};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use serde::{Deserialize, Serialize};

/// MR parameters, none from the thesis: `alpha = 0.99` (Zhou et al. 2004, also Xu et al.
/// 2011); `neighbours = 10` and `sigma = None` = the mean distance over all kNN edges are
/// ours (Zhou et al. tune the graph per data set).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MrParams {
    /// k of the kNN graph.
    pub neighbours: usize,
    /// α in (0, 1).
    pub alpha: f64,
    /// Heat-kernel width σ; `None` = mean kNN edge length.
    pub sigma: Option<f64>,
}

impl Default for MrParams {
    fn default() -> Self {
        MrParams {
            neighbours: 10,
            alpha: 0.99,
            sigma: None,
        }
    }
}

impl MrParams {
    pub fn validate(&self) -> Result<(), DistanceError> {
        check_ranking_graph(self.neighbours, self.alpha)?;
        if let Some(s) = self.sigma
            && !(s.is_finite() && s > 0.0)
        {
            return Err(invalid("sigma", format!("must be finite and > 0, got {s}")));
        }
        Ok(())
    }

    /// The kNN affinity matrix W of the rows of `x`.
    pub fn affinity(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let n = x.nrows();
        let d2 = squared_distances(x);
        let k = self.neighbours.min(n.saturating_sub(1));
        let mut nbrs: Vec<Vec<usize>> = Vec::with_capacity(n);
        let mut edge_sum = 0.0;
        for i in 0..n {
            let mut idx: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            idx.sort_by(|&a, &b| d2[(i, a)].total_cmp(&d2[(i, b)]).then(a.cmp(&b)));
            idx.truncate(k);
            edge_sum += idx.iter().map(|&j| d2[(i, j)].sqrt()).sum::<f64>();
            nbrs.push(idx);
        }
        let sigma = self.sigma.unwrap_or_else(|| {
            let m = edge_sum / (n * k).max(1) as f64;
            if m > 0.0 { m } else { 1.0 }
        });
        let mut w = Mat::<f64>::zeros(n, n);
        for (i, nb) in nbrs.iter().enumerate() {
            for &j in nb {
                let v = (-d2[(i, j)] / (2.0 * sigma * sigma)).exp();
                w[(i, j)] = v;
                w[(j, i)] = v;
            }
        }
        w
    }
}

/// F = (I − αS)^{-1} with S = D^{-1/2} W D^{-1/2} for a symmetric non-negative affinity
/// W (dense Cholesky). Nodes of zero degree get S row/column 0 (they rank only themselves).
pub fn ranking_from_affinity(w: MatRef<'_, f64>, alpha: f64) -> Result<Mat<f64>, DistanceError> {
    let n = w.nrows();
    let deg: Vec<f64> = (0..n).map(|i| (0..n).map(|j| w[(i, j)]).sum()).collect();
    let dinv: Vec<f64> = deg
        .iter()
        .map(|&v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 })
        .collect();
    let a = Mat::from_fn(n, n, |i, j| {
        let s = 0.5 * (w[(i, j)] + w[(j, i)]) * dinv[i] * dinv[j];
        if i == j { 1.0 - alpha * s } else { -alpha * s }
    });
    let llt = a
        .llt(Side::Lower)
        .map_err(|_| DistanceError::Numerical("Cholesky of I − αS"))?;
    let f = llt.solve(Mat::<f64>::identity(n, n));
    Ok(Mat::from_fn(n, n, |i, j| 0.5 * (f[(i, j)] + f[(j, i)])))
}

impl Distance for MrParams {
    fn dissimilarities(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        self.validate()?;
        check_signatures(x, 1, "manifold-ranking")?;
        let w = self.affinity(x);
        let f = ranking_from_affinity(w.as_ref(), self.alpha)?;
        Ok(scores_to_dissimilarities(f.as_ref()))
    }
}
