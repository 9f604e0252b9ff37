//! Efficient Manifold Ranking (Xu et al. 2011; thesis 4.3). Anchors u_1..u_d are k-means
//! centres of the signatures (seeded: the same seed gives the same anchors). Each signature
//! x_i is linked to its s nearest anchors with Nadaraya–Watson weights
//! z_ik = K(‖x_i − u_k‖/λ_i) / Σ_l K(‖x_i − u_l‖/λ_i), K the Epanechnikov kernel
//! K(t) = ¾(1 − t²) on |t| ≤ 1, λ_i the distance to the s-th nearest anchor (so the s-th
//! anchor itself gets weight 0, as in Xu et al.). If every kernel weight vanishes (x_i
//! equidistant from its anchors, or on them), the nearest anchors (ties) share the weight
//! equally. With Z the N × d matrix of z_ik, the graph is W = Z Zᵀ, D = diag(W1), and with
//! H = D^{-1/2} Z the Woodbury identity gives
//!
//! F = (I − α H Hᵀ)^{-1} = I + α H (I_d − α HᵀH)^{-1} Hᵀ,
//!
//! a d × d Cholesky instead of an N × N inverse. Row i of F ranks every shape for query i;
//! dissimilarities by `scores_to_dissimilarities`. EMR is exactly MR on the affinity
//! W = Z Zᵀ (self-loops included), which is what the tests compare.

use super::{
    Distance, DistanceError, check_ranking_graph, check_signatures, invalid,
    scores_to_dissimilarities,
};
use crate::dictionary::kmeans::{self, KMeansParams};
use crate::dictionary::linalg::{row_sq_norms, sq_dists_t};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Par, Side};
use serde::{Deserialize, Serialize};

/// EMR parameters, none from the thesis. `neighbours = 5` (s) and `alpha = 0.99` are Xu et
/// al. 2011's; the anchor count is ours: `anchors = None` takes min(100, ⌈N/2⌉). Xu et al.
/// use 1000 anchors for 10⁴–10⁶ images, which is more anchors than shapes for every
/// retrieval benchmark here; on SHREC'10 (N = 200) an independent run found mAP collapsing
/// with 10–20 anchors, tying Euclidean at 50 and beating it at 100, so the default is 100
/// where N allows, and never more than half the shapes (anchors are cluster summaries; with
/// d close to N most anchors sit on single shapes and EMR loses its smoothing). A sweep over
/// data sets is still to be done.
/// `seed` fixes the anchors' k-means; `anchor_max_iter` caps its Lloyd iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmrParams {
    /// Number of anchors d; `None` = min(100, ⌈N/2⌉).
    pub anchors: Option<usize>,
    /// s, the anchors linked to each signature.
    pub neighbours: usize,
    /// α in (0, 1).
    pub alpha: f64,
    /// Seed of the anchors' k-means.
    pub seed: u64,
    /// Cap on the anchors' k-means iterations.
    pub anchor_max_iter: usize,
}

impl Default for EmrParams {
    fn default() -> Self {
        EmrParams {
            anchors: None,
            neighbours: 5,
            alpha: 0.99,
            seed: 0,
            anchor_max_iter: 300,
        }
    }
}

impl EmrParams {
    pub fn validate(&self) -> Result<(), DistanceError> {
        if self.anchors == Some(0) {
            return Err(invalid("anchors", "must be at least 1"));
        }
        check_ranking_graph(self.neighbours, self.alpha)?;
        if self.anchor_max_iter == 0 {
            return Err(invalid("anchor_max_iter", "must be at least 1"));
        }
        Ok(())
    }

    /// The anchor count used for `n` signatures.
    pub fn anchor_count(&self, n: usize) -> usize {
        self.anchors.unwrap_or(100.min(n.div_ceil(2))).max(1)
    }

    /// The anchors (d × D k-means centres) of the rows of `x`.
    pub fn anchors_of(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        let d = self.anchor_count(x.nrows());
        if d > x.nrows() {
            return Err(invalid(
                "anchors",
                format!("{d} anchors for {} signatures", x.nrows()),
            ));
        }
        let km = kmeans::fit(
            x,
            None,
            &KMeansParams {
                k: d,
                max_iter: self.anchor_max_iter,
                tol: 1e-4,
                local_trials: None,
            },
            self.seed,
        )?;
        Ok(km.centres)
    }

    /// The EMR ranking matrix F (N × N) of the rows of `x` with the given anchors.
    pub fn ranking(
        &self,
        x: MatRef<'_, f64>,
        anchors: MatRef<'_, f64>,
    ) -> Result<Mat<f64>, DistanceError> {
        let z = anchor_graph(x, anchors, self.neighbours);
        ranking_from_anchor_graph(z.as_ref(), self.alpha)
    }
}

/// The N × d anchor-graph matrix Z (rows sum to 1, at most s non-zeros each).
pub fn anchor_graph(x: MatRef<'_, f64>, anchors: MatRef<'_, f64>, s: usize) -> Mat<f64> {
    let (n, d) = (x.nrows(), anchors.nrows());
    let s = s.min(d);
    let an = row_sq_norms(anchors);
    let xn = row_sq_norms(x);
    let dist = sq_dists_t(anchors, &an, x, &xn); // d × n
    let mut z = Mat::<f64>::zeros(n, d);
    for i in 0..n {
        let mut idx: Vec<usize> = (0..d).collect();
        idx.sort_by(|&a, &b| dist[(a, i)].total_cmp(&dist[(b, i)]).then(a.cmp(&b)));
        idx.truncate(s);
        let delta: Vec<f64> = idx.iter().map(|&a| dist[(a, i)].sqrt()).collect();
        let lambda = delta[s - 1];
        let mut k: Vec<f64> = if lambda > 0.0 {
            delta
                .iter()
                .map(|&t| {
                    let u = t / lambda;
                    if u < 1.0 { 0.75 * (1.0 - u * u) } else { 0.0 }
                })
                .collect()
        } else {
            vec![0.0; s]
        };
        let mut sum: f64 = k.iter().sum();
        if sum <= 0.0 {
            k = delta
                .iter()
                .map(|&t| if t <= delta[0] { 1.0 } else { 0.0 })
                .collect();
            sum = k.iter().sum();
        }
        for (p, &a) in idx.iter().enumerate() {
            z[(i, a)] = k[p] / sum;
        }
    }
    z
}

/// F = (I − α H Hᵀ)^{-1} by the Woodbury identity, H = D^{-1/2} Z, D = diag(Z Zᵀ 1).
pub fn ranking_from_anchor_graph(
    z: MatRef<'_, f64>,
    alpha: f64,
) -> Result<Mat<f64>, DistanceError> {
    let (n, d) = (z.nrows(), z.ncols());
    let colsum: Vec<f64> = (0..d).map(|a| z.col(a).iter().sum()).collect();
    let deg: Vec<f64> = (0..n)
        .map(|i| (0..d).map(|a| z[(i, a)] * colsum[a]).sum())
        .collect();
    let h = Mat::from_fn(n, d, |i, a| {
        if deg[i] > 0.0 {
            z[(i, a)] / deg[i].sqrt()
        } else {
            0.0
        }
    });
    let mut m = Mat::<f64>::identity(d, d);
    matmul(
        m.as_mut(),
        Accum::Add,
        h.transpose(),
        h.as_ref(),
        -alpha,
        Par::Seq,
    );
    let m = Mat::from_fn(d, d, |i, j| 0.5 * (m[(i, j)] + m[(j, i)]));
    let llt = m
        .llt(Side::Lower)
        .map_err(|_| DistanceError::Numerical("Cholesky of I − αHᵀH"))?;
    let sol = llt.solve(h.transpose().to_owned()); // d × n
    let mut f = Mat::<f64>::identity(n, n);
    matmul(
        f.as_mut(),
        Accum::Add,
        h.as_ref(),
        sol.as_ref(),
        alpha,
        Par::rayon(0),
    );
    Ok(Mat::from_fn(n, n, |i, j| 0.5 * (f[(i, j)] + f[(j, i)])))
}

impl Distance for EmrParams {
    fn dissimilarities(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>, DistanceError> {
        self.validate()?;
        check_signatures(x, 1, "emr")?;
        let anchors = self.anchors_of(x)?;
        let f = self.ranking(x, anchors.as_ref())?;
        Ok(scores_to_dissimilarities(f.as_ref()))
    }
}
