//! PB-MHT: the point-based manifold harmonics operator of Liu, Prabhakaran & Guo
//! (2012), "Point-based manifold harmonics" (IEEE TVCG 18(10)), as the thesis lists
//! it among the point-cloud Laplacians (chapter 6).
//!
//! The operator is Belkin's heat-kernel Laplacian with the area weights A_p taken as
//! the area of p's **Voronoi cell in its tangent plane**: the plane by local PCA over
//! p and its k nearest neighbours, the cell of p among the projected neighbours
//! ([`crate::geometry::tangent::voronoi_cell`]). With those weights
//! L = A⁻¹W, W_pq = −A_p A_q e^{−‖p−q‖²/(4t)}/(4πt²), is symmetrisable (A^{1/2} L A^{−1/2}
//! is symmetric), and we hand the pair (W, M = diag(A)) to the shared eigensolver,
//! whose eigenvectors are then A-orthonormal (the paper's orthogonal bases).
//!
//! **Clipping.** The cell of a point on the boundary of the sampled surface (or with
//! neighbours on one side only) is unbounded in the plane. Not from the paper: every
//! cell is clipped to the disk of radius ½·(mean distance to the k projected
//! neighbours), approximated by a circumscribed regular 64-gon. For an interior point
//! of an even sampling of spacing h the cell's circumradius (≈ 0.58 h) is below that
//! radius (≈ 0.8 h for k = 15), so only boundary cells are cut.
//!
//! Support and default t are those of [`super::pcdl`] (symmetrised kNN graph,
//! 4t = mean squared edge length; not from the paper, whose full text we could not
//! consult: this module follows its abstract).

use super::cloud::{CloudOperatorError, HeatKernelParams};
use super::pcdl::heat_area_operator;
use crate::geometry::tangent::voronoi_cell;
use crate::operator::LaplaceOperator;

/// Sides of the polygon approximating the clip disk.
const CLIP_SIDES: usize = 64;

/// Parameters of [`pbmht`]: k of the neighbourhoods (local PCA, Voronoi cell, kernel
/// support; 15 as the thesis's other point-cloud operators), and the heat-kernel time t
/// (`None`: ρ²/4, ρ² the mean squared kNN edge length; not from the paper).
pub type PbmhtParams = HeatKernelParams;

/// Tangent-plane Voronoi cell area of the origin among `projected` (clipped as in
/// the module docs).
pub fn tangent_voronoi_area(projected: &[[f64; 2]]) -> f64 {
    if projected.is_empty() {
        return 0.0;
    }
    let mean = projected
        .iter()
        .map(|q| (q[0] * q[0] + q[1] * q[1]).sqrt())
        .sum::<f64>()
        / projected.len() as f64;
    voronoi_cell(projected, 0.5 * mean, CLIP_SIDES).area()
}

/// The PB-MHT pair (W, M = diag(A)) with tangent-plane Voronoi areas.
pub fn pbmht(
    points: &[[f64; 3]],
    params: &PbmhtParams,
) -> Result<LaplaceOperator, CloudOperatorError> {
    heat_area_operator(points, params, |_, _, projected| {
        tangent_voronoi_area(projected)
    })
    .map(|(op, _)| op)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::{
        assert_sphere_spectrum, eigenvalues, sphere_points,
    };

    #[test]
    fn hexagonal_lattice_cells() {
        // Triangular lattice of spacing h: every interior Voronoi cell is the regular
        // hexagon of area (√3/2) h².
        let h = 0.05;
        let mut pts = Vec::new();
        for r in 0..16 {
            for c in 0..16 {
                let x = c as f64 * h + if r % 2 == 1 { h / 2.0 } else { 0.0 };
                pts.push([x, r as f64 * h * 3f64.sqrt() / 2.0, 0.0]);
            }
        }
        let op = pbmht(&pts, &PbmhtParams::default()).unwrap();
        let want = 3f64.sqrt() / 2.0 * h * h;
        for r in 4..12 {
            for c in 4..12 {
                let a = op.mass[r * 16 + c];
                assert!((a / want - 1.0).abs() < 1e-9, "A = {a}, want {want}");
            }
        }
        // Boundary cells are clipped: positive and bounded (the clip disk's radius
        // is below 1.5 h here: half the mean distance to 15 neighbours).
        let corner = op.mass[0];
        assert!(
            corner > want && corner < 8.0 * h * h,
            "corner area {corner}"
        );
    }

    #[test]
    fn sphere_multiplicities_and_area() {
        let pts = sphere_points(1200, 7);
        let op = pbmht(&pts, &PbmhtParams::default()).unwrap();
        let total: f64 = op.mass.iter().sum();
        assert!(
            (total / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.03,
            "Σ A = {total}"
        );
        assert_sphere_spectrum(&eigenvalues(&op, 10), 0.05, 0.08);
    }

    #[test]
    fn rejects_bad_t() {
        let pts = sphere_points(50, 1);
        assert!(matches!(
            pbmht(
                &pts,
                &PbmhtParams {
                    neighbours: 8,
                    t: Some(-1.0)
                }
            ),
            Err(CloudOperatorError::InvalidParameter { name: "t", .. })
        ));
    }
}
