//! PCDLaplace: the point-cloud Laplace operator of Belkin, Sun & Wang (2009),
//! "Constructing Laplace operator from point clouds in R^d" (SODA 2009), §4 (the
//! algorithm for surfaces in R³), as compared in thesis §7.4.1 (Tables 7.1–7.3).
//!
//! For every point p:
//! 1. the tangent plane by local PCA over p and its k nearest neighbours
//!    ([`crate::geometry::tangent::pca_frame`]);
//! 2. the Delaunay triangulation of the neighbours projected onto that plane; the
//!    area weight A_p is a third of the area of the triangles incident to p
//!    ([`crate::geometry::tangent::delaunay_star_area`]);
//! 3. the operator L f(p) = 1/(4πt²) Σ_q A_q e^{−‖p−q‖²/(4t)} (f(p) − f(q)).
//!
//! **Symmetric form.** Multiplying row p by A_p gives the symmetric pair
//! W_pq = −A_p A_q e^{−‖p−q‖²/(4t)}/(4πt²) (q ≠ p), W_pp = −Σ_{q≠p} W_pq, M = diag(A):
//! M⁻¹W is exactly the operator above, so W φ = λ M φ has the same eigenpairs (no
//! approximation is made by symmetrising; the paper's L is self-adjoint in the
//! A-weighted inner product).
//!
//! **Support and t.** The paper sums over all points; we sum over the edges of the
//! symmetrised kNN graph (thesis §7.2, k = 15 as for all the thesis's point-cloud
//! operators, thesis §7.4.3), which keeps W sparse and symmetric. Not from the thesis
//! or the paper (which takes t from the sampling density without fixing a constant):
//! by default 4t = ρ², ρ² the mean squared kNN edge length, i.e. the same kernel
//! e^{−l²/ρ²} as the WGL's default ([`super::wgl`]). With this truncation the
//! eigenvalues are those of Δ times a constant below 1 (the kernel mass outside the
//! kNN ball is missing); the eigenfunctions are what the convergence experiments
//! compare.
//!
//! **Degenerate input**: the kNN errors ([`crate::geometry::knn::KnnError`]: empty,
//! NaN, duplicates, fewer than k + 1 points), and
//! [`CloudOperatorError::DegenerateNeighbourhood`] naming the point whose
//! neighbourhood is collinear (no tangent plane) or has no incident triangle.

use super::cloud::{CloudOperatorError, HeatKernelParams, assemble};
use crate::geometry::knn::{k_nearest, symmetrise};
use crate::geometry::tangent::{LocalFrame, delaunay_star_area, pca_frame};
use crate::operator::LaplaceOperator;
use rayon::prelude::*;

/// Parameters of [`pcdl`]: k of the neighbourhoods (local PCA, local Delaunay, kernel
/// support; thesis §7.4.3), and the heat-kernel time t (`None`: ρ²/4, ρ² the mean
/// squared kNN edge length; see the module docs).
pub type PcdlParams = HeatKernelParams;

/// The heat-kernel operator with per-point area weights shared by PCDLaplace and
/// PB-MHT: `area(index, frame, projected neighbours)` gives A_p (must be finite and
/// > 0). W_pq = A_p A_q e^{−l²/(4t)}/(4πt²) on the symmetrised kNN graph, M = A.
pub(crate) fn heat_area_operator(
    points: &[[f64; 3]],
    params: &HeatKernelParams,
    area: impl Fn(usize, &LocalFrame, &[[f64; 2]]) -> f64 + Sync,
) -> Result<(LaplaceOperator, Vec<f64>), CloudOperatorError> {
    params.validate()?;
    let (neighbours, t) = (params.neighbours, params.t);
    let directed = k_nearest(points, neighbours)?;
    let areas: Vec<Result<f64, CloudOperatorError>> = directed
        .par_iter()
        .enumerate()
        .map(|(i, row)| {
            let nb: Vec<[f64; 3]> = row.iter().map(|&(j, _)| points[j]).collect();
            let frame = pca_frame(&points[i], &nb);
            let degenerate = |reason| CloudOperatorError::DegenerateNeighbourhood {
                index: i,
                neighbours: row.len(),
                reason,
            };
            if frame.is_degenerate() {
                return Err(degenerate("rank < 2 covariance"));
            }
            let projected: Vec<[f64; 2]> = nb.iter().map(|q| frame.project(q)).collect();
            let a = area(i, &frame, &projected);
            if !(a > 0.0) || !a.is_finite() {
                return Err(degenerate("zero local area"));
            }
            Ok(a)
        })
        .collect();
    let areas: Vec<f64> = areas.into_iter().collect::<Result<_, _>>()?;
    let graph = symmetrise(&directed, neighbours);
    let t = t.unwrap_or_else(|| graph.mean_squared_length() / 4.0);
    let c = 1.0 / (4.0 * std::f64::consts::PI * t * t);
    let mut op = assemble(&graph, |i, j, l| {
        c * areas[i] * areas[j] * (-l * l / (4.0 * t)).exp()
    })?;
    op.mass = areas.clone();
    Ok((op, areas))
}

/// PCDLaplace (W, M = diag(A)) with the local-Delaunay area weights.
pub fn pcdl(
    points: &[[f64; 3]],
    params: &PcdlParams,
) -> Result<LaplaceOperator, CloudOperatorError> {
    heat_area_operator(points, params, |_, _, projected| {
        delaunay_star_area(projected) / 3.0
    })
    .map(|(op, _)| op)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::{
        assert_sphere_spectrum, eigenvalues, sphere_points,
    };

    fn grid(m: usize, h: f64) -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        for a in 0..m {
            for b in 0..m {
                // A slight shear keeps the grid off co-circular ties.
                pts.push([a as f64 * h + 0.01 * b as f64 * h, b as f64 * h, 0.0]);
            }
        }
        pts
    }

    #[test]
    fn areas_on_a_planar_grid() {
        // On a (sheared) grid of spacing h every interior point's Delaunay star is
        // six triangles of area h²/2: A_p = h², so Σ A = area of the hull minus the
        // boundary deficit; interior areas are exactly h².
        let h = 0.1;
        let pts = grid(12, h);
        let (op, areas) = heat_area_operator(&pts, &HeatKernelParams::default(), |_, _, pr| {
            delaunay_star_area(pr) / 3.0
        })
        .unwrap();
        for a in 3..9 {
            for b in 3..9 {
                let i = a * 12 + b;
                assert!(
                    (areas[i] / (h * h) - 1.0).abs() < 1e-9,
                    "A[{i}] = {}",
                    areas[i]
                );
            }
        }
        assert_eq!(op.mass, areas);
        // Symmetric, zero row sums.
        let w = op.stiffness.to_dense();
        for i in 0..pts.len() {
            let s: f64 = (0..pts.len()).map(|j| w[(i, j)]).sum();
            assert!(s.abs() < 1e-9 * w[(i, i)]);
            for j in 0..pts.len() {
                assert_eq!(w[(i, j)], w[(j, i)]);
            }
        }
    }

    #[test]
    fn hand_computed_weight() {
        // W_pq = A_p A_q e^{−l²/4t}/(4πt²) with explicit t.
        let h = 0.1;
        let pts = grid(12, h);
        let t = 0.003;
        let op = pcdl(
            &pts,
            &PcdlParams {
                neighbours: 15,
                t: Some(t),
            },
        )
        .unwrap();
        let (i, j) = (5 * 12 + 5, 5 * 12 + 6);
        let l2: f64 = (0..3).map(|a| (pts[i][a] - pts[j][a]).powi(2)).sum();
        let want = h.powi(4) * (-l2 / (4.0 * t)).exp() / (4.0 * std::f64::consts::PI * t * t);
        let got = -op.stiffness.to_dense()[(i, j)];
        assert!((got / want - 1.0).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn sphere_multiplicities_and_area() {
        let pts = sphere_points(1200, 6);
        let op = pcdl(&pts, &PcdlParams::default()).unwrap();
        // Σ A ≈ 4π (the Delaunay stars tile the sphere three times).
        let total: f64 = op.mass.iter().sum();
        assert!(
            (total / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.02,
            "Σ A = {total}"
        );
        assert_sphere_spectrum(&eigenvalues(&op, 10), 0.05, 0.08);
    }

    #[test]
    fn collinear_neighbourhood_names_the_point() {
        let pts: Vec<[f64; 3]> = (0..20).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
        match pcdl(
            &pts,
            &PcdlParams {
                neighbours: 4,
                t: None,
            },
        ) {
            Err(CloudOperatorError::DegenerateNeighbourhood { index: 0, .. }) => {}
            other => panic!("{other:?}"),
        }
    }
}
