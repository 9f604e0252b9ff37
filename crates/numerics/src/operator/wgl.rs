//! Weighted graph Laplacian with heat-kernel weights (thesis §7.1, eq. 7.4–7.7;
//! Belkin & Niyogi 2008, Coifman & Lafon 2006): L = D − W on the symmetrised kNN
//! graph, W_ij = exp(−l_ij²/t), D_ii = Σ_j W_ij; mass M = I.
//!
//! **t.** The thesis only says t "depends on point density". Not from the thesis:
//! by default t is the mean squared edge length of the kNN graph (the neighbourhood
//! scale), so the kernel is scale-invariant; `t` sets it explicitly.

use super::cloud::{CloudOperatorError, HeatKernelParams, assemble};
use crate::geometry::knn::knn_graph;
use crate::operator::LaplaceOperator;

/// Parameters of [`wgl`]: k of the symmetrised kNN graph, and the heat-kernel width t of
/// eq. 7.6 (`None`: the mean squared kNN edge length).
pub type WglParams = HeatKernelParams;

/// The weighted graph Laplacian (W = D − W_heat, M = I).
pub fn wgl(points: &[[f64; 3]], params: &WglParams) -> Result<LaplaceOperator, CloudOperatorError> {
    params.validate()?;
    let graph = knn_graph(points, params.neighbours)?;
    let t = params.t.unwrap_or_else(|| graph.mean_squared_length());
    assemble(&graph, |_, _, l| (-l * l / t).exp())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::{
        assert_sphere_spectrum, eigenvalues, sphere_points,
    };

    #[test]
    fn hand_computed_triangle() {
        // Three points with edges 3, 4, 5 and k = 2: complete graph.
        let pts = vec![[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        let op = wgl(
            &pts,
            &WglParams {
                neighbours: 2,
                t: Some(10.0),
            },
        )
        .unwrap();
        let w = op.stiffness.to_dense();
        let (a, b, c) = ((-0.9f64).exp(), (-1.6f64).exp(), (-2.5f64).exp());
        assert!((w[(0, 1)] + a).abs() < 1e-15);
        assert!((w[(0, 2)] + b).abs() < 1e-15);
        assert!((w[(1, 2)] + c).abs() < 1e-15);
        assert!((w[(0, 0)] - (a + b)).abs() < 1e-15);
        assert!((w[(2, 2)] - (b + c)).abs() < 1e-15);
        // Default t: mean squared edge length (9 + 16 + 25)/3.
        let op = wgl(
            &pts,
            &WglParams {
                neighbours: 2,
                t: None,
            },
        )
        .unwrap();
        let t: f64 = 50.0 / 3.0;
        assert!((op.stiffness.to_dense()[(0, 1)] + (-9.0 / t).exp()).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_t() {
        let pts = vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let p = WglParams {
            neighbours: 1,
            t: Some(f64::NAN),
        };
        assert!(matches!(
            wgl(&pts, &p),
            Err(CloudOperatorError::InvalidParameter { name: "t", .. })
        ));
    }

    #[test]
    fn sphere_multiplicities() {
        let op = wgl(&sphere_points(1200, 2), &WglParams::default()).unwrap();
        assert_sphere_spectrum(&eigenvalues(&op, 10), 0.05, 0.08);
    }
}
