//! Shared pieces of the point-cloud Laplace operators ([`super::gl`], [`super::wgl`],
//! [`super::mflo`]; the error type also for [`super::pcdl`], [`super::pbmht`] and
//! [`super::tufted_cloud`]): the error type and the assembly of L = D − W from symmetric
//! edge weights on a [`KnnGraph`].
//!
//! Every point-cloud operator here has the identity mass (M = I): the thesis defines
//! them as graph Laplacians L = D − W (eq. 7.1, 7.4) with the ordinary eigenproblem
//! L φ = λ φ.

use crate::geometry::knn::{DEFAULT_K, KnnError, KnnGraph};
use crate::operator::LaplaceOperator;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use serde::{Deserialize, Serialize};

/// Errors of the point-cloud operators.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudOperatorError {
    #[error("neighbour graph: {0}")]
    Knn(#[from] KnnError),
    #[error("invalid operator parameter {name} = {value} (expected {expected})")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error(
        "Sinkhorn–Knopp did not converge in {iterations} iterations (max |row sum − 1| = {residual:.3e})"
    )]
    SinkhornNotConverged { iterations: usize, residual: f64 },
    #[error(
        "point {index}: its {neighbours} nearest neighbours are collinear or coincide in the tangent plane ({reason}); the local tangent plane / area is undefined"
    )]
    DegenerateNeighbourhood {
        index: usize,
        neighbours: usize,
        reason: &'static str,
    },
    #[error("edge ({row}, {col}) got the non-finite or negative weight {weight}")]
    BadWeight { row: usize, col: usize, weight: f64 },
    #[error(
        "no local triangle in a cloud of {points} points ({distinct} distinct positions): it is collinear or too small, the tufted Laplacian needs a surface"
    )]
    NoTriangles { points: usize, distinct: usize },
    #[error(transparent)]
    Operator(#[from] crate::operator::lbo::OperatorError),
}

/// L = D − W with W_ij = `weight(i, j, l_ij)` on the edges of `graph` (evaluated for
/// i < j and mirrored, so L is exactly symmetric), D_ii = Σ_j W_ij; mass = 1.
pub(crate) fn assemble(
    graph: &KnnGraph,
    mut weight: impl FnMut(usize, usize, f64) -> f64,
) -> Result<LaplaceOperator, CloudOperatorError> {
    let n = graph.len();
    let not_symmetric = |i: usize| CloudOperatorError::InvalidParameter {
        name: "graph",
        value: i as f64,
        expected: "rows sorted by neighbour, without self-loops, and symmetric",
    };
    // Compressed columns written directly (L is symmetric: column j holds row j's
    // neighbours). Column j: its neighbours i < j, the diagonal, its neighbours i > j.
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    let mut diag_slot = Vec::with_capacity(n);
    for (i, row) in graph.neighbours.iter().enumerate() {
        if row.windows(2).any(|w| w[0].0 >= w[1].0) || row.iter().any(|e| e.0 == i || e.0 >= n) {
            return Err(not_symmetric(i));
        }
        let start = col_ptr[i];
        diag_slot.push(start + row.partition_point(|e| e.0 < i));
        col_ptr.push(start + row.len() + 1);
    }
    let nnz = col_ptr[n];
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0f64; nnz];
    // Next free slot below the diagonal of each column: the entries i < j of column j are
    // written while row i is visited, in increasing i.
    let mut lower_next: Vec<usize> = col_ptr[..n].to_vec();
    for (i, row) in graph.neighbours.iter().enumerate() {
        if lower_next[i] != diag_slot[i] {
            return Err(not_symmetric(i));
        }
        row_idx[diag_slot[i]] = i;
        for (slot, &(j, l)) in (diag_slot[i] + 1..).zip(row.iter().filter(|e| e.0 > i)) {
            let w = weight(i, j, l);
            if !(w >= 0.0) || !w.is_finite() {
                return Err(CloudOperatorError::BadWeight {
                    row: i,
                    col: j,
                    weight: w,
                });
            }
            row_idx[slot] = j;
            values[slot] = -w;
            let mirror = lower_next[j];
            if mirror >= diag_slot[j] {
                return Err(not_symmetric(j));
            }
            row_idx[mirror] = i;
            values[mirror] = -w;
            lower_next[j] += 1;
        }
    }
    // D_jj = Σ_i W_ij, summed in row order.
    for j in 0..n {
        let d: f64 = (col_ptr[j]..col_ptr[j + 1])
            .filter(|&s| s != diag_slot[j])
            .map(|s| -values[s])
            .sum();
        values[diag_slot[j]] = d;
    }
    // Every slot was written once, rows strictly increasing within each column (checked
    // above), so the invariants `new_checked` asserts hold.
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    Ok(LaplaceOperator {
        stiffness: SparseColMat::new(symbolic, values),
        mass: vec![1.0; n],
    })
}

/// The options of the heat-kernel point-cloud operators ([`super::wgl`],
/// [`super::pcdl`], [`super::pbmht`]): the neighbourhood size and the kernel time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeatKernelParams {
    /// k of the neighbourhoods (the kNN graph; for PCDLaplace and PB-MHT also the local
    /// PCA and the local Delaunay or Voronoi cell): 15, as in thesis §7.2 and §7.4.3.
    pub neighbours: usize,
    /// Heat-kernel time t; `None` (default) sets it from the mean squared kNN edge
    /// length, as each operator's docs say (not from the thesis).
    pub t: Option<f64>,
}

impl Default for HeatKernelParams {
    fn default() -> Self {
        Self {
            neighbours: DEFAULT_K,
            t: None,
        }
    }
}

impl HeatKernelParams {
    /// At least one neighbour, and t (when given) finite and > 0.
    pub fn validate(&self) -> Result<(), CloudOperatorError> {
        check_neighbours(self.neighbours)?;
        if let Some(t) = self.t
            && (!(t > 0.0) || !t.is_finite())
        {
            return Err(CloudOperatorError::InvalidParameter {
                name: "t",
                value: t,
                expected: "finite and > 0",
            });
        }
        Ok(())
    }
}

pub(crate) fn check_neighbours(k: usize) -> Result<(), CloudOperatorError> {
    if k == 0 {
        return Err(CloudOperatorError::InvalidParameter {
            name: "neighbours",
            value: 0.0,
            expected: ">= 1",
        });
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod test_support {
    use crate::geometry::primitives::icosphere;
    use crate::geometry::sampling::{SamplingParams, poisson_disk_sample};
    use crate::operator::LaplaceOperator;
    use crate::spectrum::dense::smallest_eigenpairs_dense;

    /// `n` Poisson-disk points on the unit sphere (sampled on an icosphere, then
    /// projected radially onto the sphere).
    pub(crate) fn sphere_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mesh = icosphere(3, 1.0).unwrap();
        let cloud = poisson_disk_sample(
            &mesh,
            &SamplingParams {
                points: n,
                seed,
                ..SamplingParams::default()
            },
        )
        .unwrap();
        cloud
            .points
            .iter()
            .map(|&p| crate::geometry::vec3::normalize(p))
            .collect()
    }

    /// The k smallest eigenvalues by the dense reference solver (the sparse solver's
    /// bracketing fails on MFLO operators at the time of writing: see the report).
    pub(crate) fn eigenvalues(op: &LaplaceOperator, k: usize) -> Vec<f64> {
        smallest_eigenpairs_dense(&op.stiffness, &op.mass, k)
            .unwrap()
            .values
    }

    /// The sphere's spectrum l(l+1) with multiplicities 1, 3, 5: checks λ0 ≈ 0, that
    /// λ1..3 and λ4..8 form clusters, and that mean(λ4..8)/mean(λ1..3) ≈ 6/2 = 3.
    pub(crate) fn assert_sphere_spectrum(values: &[f64], cluster_tol: f64, ratio_tol: f64) {
        assert!(values.len() >= 10);
        let l1: Vec<f64> = values[1..4].to_vec();
        let l2: Vec<f64> = values[4..9].to_vec();
        let m1 = l1.iter().sum::<f64>() / 3.0;
        let m2 = l2.iter().sum::<f64>() / 5.0;
        assert!(
            values[0].abs() < 1e-8 * m1,
            "λ0 = {} (λ1 ≈ {m1})",
            values[0]
        );
        for v in &l1 {
            assert!((v / m1 - 1.0).abs() < cluster_tol, "l = 1 cluster {l1:?}");
        }
        for v in &l2 {
            assert!((v / m2 - 1.0).abs() < cluster_tol, "l = 2 cluster {l2:?}");
        }
        let ratio = m2 / m1;
        assert!(
            (ratio / 3.0 - 1.0).abs() < ratio_tol,
            "λ(l=2)/λ(l=1) = {ratio}, expected 3"
        );
        // The next eigenvalue starts the l = 3 cluster (12/2 = 6 times λ(l=1)).
        assert!(values[9] / m1 > 4.5, "λ9/λ1 = {}", values[9] / m1);
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::eigenvalues;
    use crate::geometry::sampling::{SamplingParams, poisson_disk_sample};
    use crate::operator::gl::gl;
    use crate::operator::mflo::mflo;
    use crate::operator::wgl::wgl;

    #[test]
    fn assemble_writes_d_minus_w_exactly() {
        // Star 0–{1, 2, 3} plus the edge 2–3 and an isolated point 4; w = 10 i + j + l.
        use super::{CloudOperatorError, assemble};
        use crate::geometry::knn::KnnGraph;
        let edges = [(0, 1, 0.5), (0, 2, 1.0), (0, 3, 2.0), (2, 3, 0.25)];
        let mut neighbours = vec![Vec::new(); 5];
        for &(i, j, l) in &edges {
            neighbours[i].push((j, l));
            neighbours[j].push((i, l));
        }
        for row in &mut neighbours {
            row.sort_by_key(|e: &(usize, f64)| e.0);
        }
        let graph = KnnGraph { k: 1, neighbours };
        let op = assemble(&graph, |i, j, l| 10.0 * i as f64 + j as f64 + l).unwrap();
        // W_01 = 1.5, W_02 = 3, W_03 = 5, W_23 = 23.25; D = (9.5, 1.5, 26.25, 28.25, 0).
        let want = [
            [9.5, -1.5, -3.0, -5.0, 0.0],
            [-1.5, 1.5, 0.0, 0.0, 0.0],
            [-3.0, 0.0, 26.25, -23.25, 0.0],
            [-5.0, 0.0, -23.25, 28.25, 0.0],
            [0.0; 5],
        ];
        let l = op.stiffness.to_dense();
        for (i, row) in want.iter().enumerate() {
            for (j, &w) in row.iter().enumerate() {
                assert_eq!(l[(i, j)], w, "({i}, {j})");
            }
        }
        // Stored entries: the 8 off-diagonals and all 5 diagonals (also the isolated one).
        assert_eq!(op.stiffness.compute_nnz(), 13);
        assert_eq!(op.mass, vec![1.0; 5]);
        // A one-sided edge is not a graph `assemble` accepts.
        let mut bad = graph.clone();
        bad.neighbours[1].clear();
        assert!(matches!(
            assemble(&bad, |_, _, _| 1.0),
            Err(CloudOperatorError::InvalidParameter { name: "graph", .. })
        ));
        let mut bad = graph;
        bad.neighbours[3].retain(|e| e.0 != 0);
        assert!(matches!(
            assemble(&bad, |_, _, _| 1.0),
            Err(CloudOperatorError::InvalidParameter { name: "graph", .. })
        ));
    }

    #[test]
    fn unit_square_neumann_ratios() {
        // Neumann Laplacian of [0,1]²: λ = π²(m² + n²), so λ1..6 / λ1 = 1, 1, 2, 4, 4, 5.
        let square = crate::geometry::primitives::unit_square();
        let params = SamplingParams {
            points: 1200,
            seed: 1,
            ..SamplingParams::default()
        };
        let pts = poisson_disk_sample(&square, &params).unwrap().points;
        let want = [1.0, 1.0, 2.0, 4.0, 4.0, 5.0];
        let ops = [
            ("MFLO", mflo(&pts, &Default::default()).unwrap(), 0.05),
            ("WGL", wgl(&pts, &Default::default()).unwrap(), 0.05),
            ("GL", gl(&pts, &Default::default()).unwrap(), 0.1),
        ];
        for (name, op, tol) in ops {
            let v = eigenvalues(&op, 7);
            assert!(v[0].abs() < 1e-10 * v[1], "{name}: λ0 = {}", v[0]);
            for (m, w) in want.iter().enumerate() {
                let r = v[m + 1] / v[1];
                assert!(
                    (r / w - 1.0).abs() < tol,
                    "{name}: λ{}/λ1 = {r}, want {w}",
                    m + 1
                );
            }
            if name == "MFLO" {
                // MFLO approximates half the Laplace–Beltrami eigenvalues: π²/2.
                let half = std::f64::consts::PI.powi(2) / 2.0;
                assert!(
                    (v[1] / half - 1.0).abs() < 0.1,
                    "MFLO λ1 = {}, ≈ {half}",
                    v[1]
                );
            }
        }
    }
}
