//! Graph Laplacian of a point cloud (thesis §7.1, eq. 7.1–7.3): L = D − A on the
//! symmetrised kNN graph (§7.2), A_ij = 1 on an edge, D = diag(deg); mass M = I.

use super::cloud::{CloudOperatorError, assemble, check_neighbours};
use crate::geometry::knn::{DEFAULT_K, knn_graph};
use crate::operator::LaplaceOperator;
use serde::{Deserialize, Serialize};

/// Parameters of [`gl`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlParams {
    /// k of the symmetrised kNN graph (thesis §7.2: 15).
    pub neighbours: usize,
}

impl Default for GlParams {
    fn default() -> Self {
        Self {
            neighbours: DEFAULT_K,
        }
    }
}

/// The graph Laplacian L = D − A (W = L, M = I).
pub fn gl(points: &[[f64; 3]], params: &GlParams) -> Result<LaplaceOperator, CloudOperatorError> {
    check_neighbours(params.neighbours)?;
    let graph = knn_graph(points, params.neighbours)?;
    assemble(&graph, |_, _, _| 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::{
        assert_sphere_spectrum, eigenvalues, sphere_points,
    };
    use crate::spectrum::dense::smallest_eigenpairs_dense;

    #[test]
    fn path_graph_spectrum() {
        // Equally spaced points (exactly representable spacing) on a line with k = 1 give the path graph (ties to the
        // smaller index), whose Laplacian has eigenvalues 2 − 2cos(πj/n).
        let n = 12;
        let pts: Vec<[f64; 3]> = (0..n).map(|i| [i as f64 * 0.25, 0.0, 0.0]).collect();
        let op = gl(&pts, &GlParams { neighbours: 1 }).unwrap();
        let s = smallest_eigenpairs_dense(&op.stiffness, &op.mass, n).unwrap();
        for (j, v) in s.values.iter().enumerate() {
            let want = 2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos();
            assert!((v - want).abs() < 1e-12, "λ{j} = {v}, want {want}");
        }
    }

    #[test]
    fn symmetric_zero_row_sums_psd() {
        let pts = sphere_points(300, 4);
        let op = gl(&pts, &GlParams::default()).unwrap();
        let w = op.stiffness.to_dense();
        let n = pts.len();
        for i in 0..n {
            let mut row = 0.0;
            for j in 0..n {
                assert_eq!(w[(i, j)], w[(j, i)]);
                if i != j {
                    assert!(w[(i, j)] == 0.0 || w[(i, j)] == -1.0);
                }
                row += w[(i, j)];
            }
            assert!(row.abs() < 1e-12);
            assert!(w[(i, i)] >= 15.0, "degree {} < k", w[(i, i)]);
        }
        assert!(op.mass.iter().all(|&m| m == 1.0));
        let s = smallest_eigenpairs_dense(&op.stiffness, &op.mass, n).unwrap();
        assert!(s.values[0] > -1e-10 && s.values[0].abs() < 1e-10);
        assert!(s.values[1] > 1e-6, "connected graph: one zero eigenvalue");
    }

    #[test]
    fn sphere_multiplicities() {
        let op = gl(&sphere_points(1200, 1), &GlParams::default()).unwrap();
        assert_sphere_spectrum(&eigenvalues(&op, 10), 0.05, 0.08);
    }
}
