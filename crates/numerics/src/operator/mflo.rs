//! Mesh-Free Laplace Operator (MFLO, thesis §7.2, eq. 7.8–7.12 and 7.17).
//!
//! 1. The symmetrised kNN graph (edge (i, j) if j is a k-NN of i or i of j), with
//!    0/1 adjacency A.
//! 2. Sinkhorn–Knopp: the symmetric scaling W′ = diag(d) A diag(d) with every row
//!    (and column) sum equal to 1 (doubly stochastic). For a symmetric A the two
//!    Sinkhorn–Knopp scalings coincide; we iterate d ← sqrt(d ⊘ (A d)) (the
//!    symmetric form of the iteration; Knight 2008) until max_i |Σ_j W′_ij − 1| ≤
//!    `tolerance`.
//! 3. W′ is scaled so that Σ_j W′_ij = 2 (eq. 7.17, the constant of eq. 7.11), and
//!    W_ij = W′_ij / l_ij² on the edges (eq. 7.12), so Σ_j W_ij l_ij² = 2 for
//!    every i.
//! 4. L = D − W (eq. 7.4, 7.7), mass M = I (the thesis uses the ordinary
//!    eigenproblem of the graph Laplacian).
//!
//! With eq. 7.15–7.17 and E[δu²] = E[δv²] = l²/2 for isotropic sampling in a
//! tangent plane, L f ≈ ½ Δf: the eigenvalues approximate half of those of the
//! Laplace–Beltrami operator (the thesis: "up to some multiplying constant").

use super::cloud::{CloudOperatorError, assemble, check_neighbours};
use crate::geometry::knn::{DEFAULT_K, KnnGraph, knn_graph};
use crate::operator::LaplaceOperator;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of [`mflo`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MfloParams {
    /// k of the symmetrised kNN graph (thesis §7.2: 15).
    pub neighbours: usize,
    /// Stop Sinkhorn–Knopp when every row sum is within this of 1 (not from the
    /// thesis).
    pub tolerance: f64,
    /// Give up after this many Sinkhorn–Knopp iterations (not from the thesis).
    pub max_iterations: usize,
}

impl Default for MfloParams {
    fn default() -> Self {
        Self {
            neighbours: DEFAULT_K,
            tolerance: 1e-10,
            max_iterations: 10_000,
        }
    }
}

/// The symmetric Sinkhorn–Knopp scaling d of the graph's 0/1 adjacency:
/// Σ_j d_i d_j A_ij = 1 for every i (within `tolerance`). Returns d and the
/// number of iterations.
pub fn sinkhorn_knopp(
    graph: &KnnGraph,
    tolerance: f64,
    max_iterations: usize,
) -> Result<(Vec<f64>, usize), CloudOperatorError> {
    let n = graph.len();
    let mut d: Vec<f64> = graph
        .neighbours
        .iter()
        .map(|row| 1.0 / (row.len().max(1) as f64).sqrt())
        .collect();
    // The adjacency as flat compressed rows (contiguous neighbour indices).
    let mut start = Vec::with_capacity(n + 1);
    start.push(0);
    let mut cols: Vec<usize> = Vec::with_capacity(2 * graph.edges());
    for row in &graph.neighbours {
        cols.extend(row.iter().map(|&(j, _)| j));
        start.push(cols.len());
    }
    let mut ad = vec![0.0; n];
    let mut residual = f64::INFINITY;
    for it in 0..=max_iterations {
        ad.par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, a)| *a = cols[start[i]..start[i + 1]].iter().map(|&j| d[j]).sum());
        residual = (0..n)
            .map(|i| (d[i] * ad[i] - 1.0).abs())
            .fold(0.0, f64::max);
        if residual <= tolerance {
            return Ok((d, it));
        }
        if it == max_iterations {
            break;
        }
        for i in 0..n {
            if ad[i] > 0.0 {
                d[i] = (d[i] / ad[i]).sqrt();
            }
        }
    }
    Err(CloudOperatorError::SinkhornNotConverged {
        iterations: max_iterations,
        residual,
    })
}

/// The MFLO (W = D − W_mflo, M = I).
pub fn mflo(
    points: &[[f64; 3]],
    params: &MfloParams,
) -> Result<LaplaceOperator, CloudOperatorError> {
    check_neighbours(params.neighbours)?;
    if !(params.tolerance > 0.0) || !params.tolerance.is_finite() {
        return Err(CloudOperatorError::InvalidParameter {
            name: "tolerance",
            value: params.tolerance,
            expected: "finite and > 0",
        });
    }
    let graph = knn_graph(points, params.neighbours)?;
    let (d, _) = sinkhorn_knopp(&graph, params.tolerance, params.max_iterations)?;
    assemble(&graph, |i, j, l| 2.0 * d[i] * d[j] / (l * l))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::{
        assert_sphere_spectrum, eigenvalues, sphere_points,
    };

    #[test]
    fn weights_satisfy_eq_7_17() {
        let pts = sphere_points(400, 3);
        let op = mflo(&pts, &MfloParams::default()).unwrap();
        let w = op.stiffness.to_dense();
        let n = pts.len();
        for i in 0..n {
            let mut row = 0.0;
            let mut moment = 0.0;
            for j in 0..n {
                assert_eq!(w[(i, j)], w[(j, i)]);
                row += w[(i, j)];
                if i != j && w[(i, j)] != 0.0 {
                    let l2: f64 = (0..3).map(|a| (pts[i][a] - pts[j][a]).powi(2)).sum();
                    moment += -w[(i, j)] * l2;
                }
            }
            assert!(row.abs() < 1e-9 * w[(i, i)], "row {i} sum {row}");
            assert!((moment - 2.0).abs() < 1e-8, "Σ W l² = {moment} at {i}");
        }
    }

    #[test]
    fn sinkhorn_on_irregular_graph() {
        // Random points with k = 3: the symmetrised graph has irregular degrees; the
        // scaled matrix must be doubly stochastic.
        let mut rng = crate::rng::Rng::seed_from(11);
        let pts: Vec<[f64; 3]> = (0..60)
            .map(|_| [rng.uniform(), rng.uniform(), 0.0])
            .collect();
        let g = knn_graph(&pts, 3).unwrap();
        let degrees: Vec<usize> = g.neighbours.iter().map(Vec::len).collect();
        assert!(
            degrees.iter().min() != degrees.iter().max(),
            "test needs irregular degrees"
        );
        let (d, _) = sinkhorn_knopp(&g, 1e-12, 100_000).unwrap();
        for (i, row) in g.neighbours.iter().enumerate() {
            let s: f64 = row.iter().map(|&(j, _)| d[i] * d[j]).sum();
            assert!((s - 1.0).abs() < 1e-12, "row {i}: {s}");
        }
    }

    #[test]
    fn duplicate_points_are_an_error() {
        let mut pts = sphere_points(50, 0);
        pts[7] = pts[3];
        assert!(matches!(
            mflo(&pts, &MfloParams::default()),
            Err(CloudOperatorError::Knn(
                crate::geometry::knn::KnnError::DuplicatePoint {
                    first: 3,
                    second: 7
                }
            ))
        ));
    }

    #[test]
    fn sphere_multiplicities_and_scale() {
        let values = eigenvalues(
            &mflo(&sphere_points(1200, 5), &MfloParams::default()).unwrap(),
            10,
        );
        assert_sphere_spectrum(&values, 0.05, 0.08);
        // λ(l=1) of the unit sphere is 2; MFLO approximates half of it (module docs).
        let m1 = (values[1] + values[2] + values[3]) / 3.0;
        assert!((m1 - 1.0).abs() < 0.25, "λ(l=1) = {m1}, expected ≈ 1");
    }
}
