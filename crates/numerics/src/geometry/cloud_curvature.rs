//! Principal curvatures of a point cloud by a local quadric (2-jet) fit (thesis §3.3
//! defines them on meshes; for clouds the thesis's descriptor shift needs the same k₁).
//!
//! For every point p with its k nearest neighbours:
//! 1. the PCA frame (u, v, n) of the neighbourhood ([`super::tangent::pca_frame`]);
//! 2. the least-squares height function z = a x² + b xy + c y² + d x + e y through p
//!    (the osculating 2-jet; coordinates scaled by the neighbourhood's RMS radius for
//!    conditioning);
//! 3. the principal curvatures of that graph at p from its first and second
//!    fundamental forms (I = [[1+d², de], [de, 1+e²]], II = [[2a, b], [b, 2c]]/√(1+d²+e²)),
//!    the roots of det(II − κ I) = 0.
//!
//! **Orientation.** The PCA normal's sign is arbitrary. Normals are oriented
//! consistently by propagation along a minimum spanning tree of the symmetrised kNN
//! graph (Hoppe et al. 1992, "Surface reconstruction from unorganized points"), flipping
//! a child whose normal points against its parent's. The edge cost is Hoppe's
//! 1 − |n_i·n_j| plus |n_i·ê_ij| + |n_j·ê_ij| (ê_ij the unit edge direction), which
//! keeps the tree from crossing thin parts, where opposite sides have antiparallel
//! normals and Hoppe's cost alone is ≈ 0 ([`orientation_cost`]).
//! Each connected component is seeded at its point farthest from the cloud's centroid,
//! whose normal is turned to point away from the centroid; after the propagation the
//! whole component is flipped if Σᵢ nᵢ·(pᵢ − c) < 0 (c its centroid; for a closed surface
//! the sum is ≈ 3·volume per unit of area per point, > 0 with outward normals:
//! [`Outward::Flux`]), since the seed's own normal can be nearly perpendicular to the
//! direction from the centroid (a fingertip). Curvatures then follow the mesh convention of
//! [`super::curvature`]: positive on convex parts with outward normals (a sphere of
//! radius r gives k₁ = k₂ = +1/r).
//!
//! **Degenerate neighbourhoods** (collinear, or a singular fit) get k₁ = k₂ = 0 and are
//! listed in [`CloudCurvatures::degenerate`]; the kNN errors (NaN, duplicates, fewer
//! than k + 1 points) are returned as errors. No output is NaN.

use super::knn::{DEFAULT_K, KnnError, k_nearest, symmetrise};
use super::tangent::pca_frame;
use super::vec3::{dot, norm, sub};
use faer::Mat;
use faer::linalg::solvers::Solve;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Per-point curvatures of a cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudCurvatures {
    /// Maximum principal curvature k₁ (k₁ ≥ k₂), outward normals.
    pub k1: Vec<f64>,
    /// Minimum principal curvature k₂.
    pub k2: Vec<f64>,
    /// Oriented unit normals (PCA normals after propagation).
    pub normals: Vec<[f64; 3]>,
    /// Points whose neighbourhood was degenerate (curvatures set to 0), ascending.
    pub degenerate: Vec<usize>,
}

/// Solve the small square system `a x = b` by faer's partial-pivot LU; `None` if
/// (numerically) singular: a pivot (a diagonal entry of U) of at most 1e-12 times the
/// largest |entry| of `a`, or a non-finite solution.
fn solve(a: &Mat<f64>, b: &[f64]) -> Option<Vec<f64>> {
    let n = a.nrows();
    let scale = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .fold(0.0f64, |m, (i, j)| m.max(a[(i, j)].abs()));
    if !(scale > 0.0) {
        return None;
    }
    let lu = a.partial_piv_lu();
    let u = lu.U();
    if !(0..n).all(|i| u[(i, i)].abs() > 1e-12 * scale) {
        return None;
    }
    let x = lu.solve(Mat::from_fn(n, 1, |i, _| b[i]));
    let x: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Principal curvatures (κ₁ ≥ κ₂) of the quadric fit at p, with respect to the PCA
/// normal `frame.normal`, or `None` if degenerate.
fn jet_curvatures(local: &[[f64; 3]]) -> Option<(f64, f64)> {
    if local.len() < 5 {
        return None;
    }
    let s =
        (local.iter().map(|q| q[0] * q[0] + q[1] * q[1]).sum::<f64>() / local.len() as f64).sqrt();
    if !(s > 0.0) {
        return None;
    }
    // Normal equations of z/s = a' x'² + b' x'y' + c' y'² + d x' + e y' (x' = x/s).
    let mut ata = Mat::<f64>::zeros(5, 5);
    let mut atb = vec![0.0; 5];
    for q in local {
        let (x, y, z) = (q[0] / s, q[1] / s, q[2] / s);
        let row = [x * x, x * y, y * y, x, y];
        for i in 0..5 {
            for j in 0..5 {
                ata[(i, j)] += row[i] * row[j];
            }
            atb[i] += row[i] * z;
        }
    }
    let c = solve(&ata, &atb)?;
    let (a, b, cc) = (c[0] / s, c[1] / s, c[2] / s);
    let (d, e) = (c[3], c[4]);
    let w = (1.0 + d * d + e * e).sqrt();
    let (ee, ff, gg) = (1.0 + d * d, d * e, 1.0 + e * e);
    let (l, m, n) = (2.0 * a / w, b / w, 2.0 * cc / w);
    let det_i = ee * gg - ff * ff;
    let h = (ee * n + gg * l - 2.0 * ff * m) / (2.0 * det_i);
    let k = (l * n - m * m) / det_i;
    let disc = (h * h - k).max(0.0).sqrt();
    let (k1, k2) = (h + disc, h - disc);
    (k1.is_finite() && k2.is_finite()).then_some((k1, k2))
}

/// How the PCA normals are oriented before the curvatures get their sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Orientation {
    /// MST propagation with Hoppe's cost plus the tangency term ([`orientation_cost`];
    /// default).
    #[default]
    Tangency,
    /// MST propagation with Hoppe et al.'s cost 1 − |nᵢ·nⱼ| alone (flips the far side of
    /// thin parts; kept to reproduce earlier results).
    Hoppe,
}

/// Which side of each connected component is "outward" after the propagation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outward {
    /// The side with Σᵢ nᵢ·(pᵢ − c) > 0 over the component's points (c their centroid):
    /// for a closed surface sampled evenly this is ≈ 3·volume/area-per-point > 0 with
    /// outward normals (divergence theorem), whatever the shape (default).
    #[default]
    Flux,
    /// The side of the seed, the component's point farthest from the cloud's centroid,
    /// whose normal is turned away from it (the earlier rule; fails where that point's
    /// normal is nearly perpendicular to the direction from the centroid, e.g. at a
    /// fingertip: it turned every normal of FAUST's tr_reg_000 inward,
    /// docs/point-clouds.md).
    FarthestPoint,
}

/// Curvatures of the cloud with `neighbours` nearest neighbours per fit (default
/// [`DEFAULT_K`] = 15), normals oriented by [`Orientation::Tangency`] and
/// [`Outward::Flux`].
pub fn cloud_curvatures(
    points: &[[f64; 3]],
    neighbours: usize,
) -> Result<CloudCurvatures, KnnError> {
    cloud_curvatures_oriented(
        points,
        neighbours,
        Orientation::default(),
        Outward::default(),
    )
}

/// [`cloud_curvatures`] with the normals oriented by `orientation` and `outward`.
pub fn cloud_curvatures_oriented(
    points: &[[f64; 3]],
    neighbours: usize,
    orientation: Orientation,
    outward: Outward,
) -> Result<CloudCurvatures, KnnError> {
    let directed = k_nearest(points, neighbours)?;
    let n = points.len();
    // Per point: the PCA normal and the curvatures w.r.t. it (unoriented).
    let fits: Vec<([f64; 3], Option<(f64, f64)>)> = directed
        .par_iter()
        .enumerate()
        .map(|(i, row)| {
            let nb: Vec<[f64; 3]> = row.iter().map(|&(j, _)| points[j]).collect();
            let frame = pca_frame(&points[i], &nb);
            if frame.is_degenerate() {
                return (frame.normal, None);
            }
            let local: Vec<[f64; 3]> = nb.iter().map(|q| frame.local(q)).collect();
            (frame.normal, jet_curvatures(&local))
        })
        .collect();
    let mut normals: Vec<[f64; 3]> = fits.iter().map(|f| f.0).collect();
    let graph = symmetrise(&directed, neighbours);
    orient(
        points,
        &graph.neighbours,
        &mut normals,
        orientation,
        outward,
    );
    let mut k1 = vec![0.0; n];
    let mut k2 = vec![0.0; n];
    let mut degenerate = Vec::new();
    for i in 0..n {
        match fits[i].1 {
            Some((a, b)) => {
                // κ is w.r.t. the PCA normal; the surface bends away from an outward
                // normal on convex parts, which must come out positive.
                let sign = if dot(fits[i].0, normals[i]) >= 0.0 {
                    -1.0
                } else {
                    1.0
                };
                let (x, y) = (sign * a, sign * b);
                k1[i] = x.max(y);
                k2[i] = x.min(y);
            }
            None => degenerate.push(i),
        }
    }
    Ok(CloudCurvatures {
        k1,
        k2,
        normals,
        degenerate,
    })
}

/// Default neighbourhood size of [`cloud_curvatures`].
pub const DEFAULT_CURVATURE_K: usize = DEFAULT_K;

/// Cost of propagating an orientation along the edge (i, j): Hoppe et al.'s
/// 1 − |nᵢ·nⱼ| plus the tangency term |nᵢ·ê| + |nⱼ·ê| (ê the unit edge direction), which
/// is ≈ 0 between neighbours on one sheet of the surface and ≈ 2 across a thin part (an
/// edge from one side of a leg or a finger to the other runs along both normals, which
/// are antiparallel, so Hoppe's term alone is ≈ 0 there and the propagation flips the
/// orientation of the far side). Never negative.
pub(crate) fn orientation_cost(pi: &[f64; 3], pj: &[f64; 3], ni: &[f64; 3], nj: &[f64; 3]) -> f64 {
    let e = sub(*pj, *pi);
    let len = norm(e);
    let tangency = if len > 0.0 {
        (dot(*ni, e).abs() + dot(*nj, e).abs()) / len
    } else {
        0.0
    };
    (1.0 - dot(*ni, *nj).abs()).max(0.0) + tangency
}

/// Orient `normals` by MST propagation (module docs).
fn orient(
    points: &[[f64; 3]],
    graph: &[Vec<(usize, f64)>],
    normals: &mut [[f64; 3]],
    orientation: Orientation,
    outward: Outward,
) {
    let n = points.len();
    let mut centroid = [0.0; 3];
    for p in points {
        for a in 0..3 {
            centroid[a] += p[a] / n as f64;
        }
    }
    let dist2 = |i: usize| -> f64 { (0..3).map(|a| (points[i][a] - centroid[a]).powi(2)).sum() };
    // Seeds: by decreasing distance from the centroid, so each component's first
    // visited point is its farthest.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| dist2(b).total_cmp(&dist2(a)).then(a.cmp(&b)));
    let mut visited = vec![false; n];
    for &seed in &order {
        if visited[seed] {
            continue;
        }
        let out: Vec<f64> = (0..3).map(|a| points[seed][a] - centroid[a]).collect();
        let s: f64 = (0..3).map(|a| out[a] * normals[seed][a]).sum();
        if s < 0.0 {
            normals[seed] = [-normals[seed][0], -normals[seed][1], -normals[seed][2]];
        }
        // Prim's algorithm from the seed; ties by (cost bits, child, parent).
        let mut heap: BinaryHeap<Reverse<(u64, usize, usize)>> = BinaryHeap::new();
        let push = |heap: &mut BinaryHeap<_>, i: usize, normals: &[[f64; 3]], visited: &[bool]| {
            for &(j, _) in &graph[i] {
                if !visited[j] {
                    let c = match orientation {
                        Orientation::Tangency => {
                            orientation_cost(&points[i], &points[j], &normals[i], &normals[j])
                        }
                        Orientation::Hoppe => (1.0 - dot(normals[i], normals[j]).abs()).max(0.0),
                    };
                    heap.push(Reverse((c.to_bits(), j, i)));
                }
            }
        };
        visited[seed] = true;
        let mut members = vec![seed];
        push(&mut heap, seed, normals, &visited);
        while let Some(Reverse((_, j, parent))) = heap.pop() {
            if visited[j] {
                continue;
            }
            visited[j] = true;
            members.push(j);
            if dot(normals[j], normals[parent]) < 0.0 {
                normals[j] = [-normals[j][0], -normals[j][1], -normals[j][2]];
            }
            push(&mut heap, j, normals, &visited);
        }
        if outward == Outward::Flux {
            flip_to_positive_flux(points, &members, normals);
        }
    }
}

/// Flip every normal of `members` if Σᵢ nᵢ·(pᵢ − c) < 0, c the members' centroid
/// ([`Outward::Flux`]).
fn flip_to_positive_flux(points: &[[f64; 3]], members: &[usize], normals: &mut [[f64; 3]]) {
    let mut c = [0.0; 3];
    for &i in members {
        for a in 0..3 {
            c[a] += points[i][a] / members.len() as f64;
        }
    }
    let flux: f64 = members
        .iter()
        .map(|&i| {
            (0..3)
                .map(|a| normals[i][a] * (points[i][a] - c[a]))
                .sum::<f64>()
        })
        .sum();
    if flux < 0.0 {
        for &i in members {
            normals[i] = [-normals[i][0], -normals[i][1], -normals[i][2]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::cloud::test_support::sphere_points;

    #[test]
    fn sphere_of_radius_r() {
        let r = 2.5;
        let pts: Vec<[f64; 3]> = sphere_points(2000, 3)
            .iter()
            .map(|p| [r * p[0] + 1.0, r * p[1] - 2.0, r * p[2] + 0.5])
            .collect();
        let c = cloud_curvatures(&pts, 15).unwrap();
        assert!(c.degenerate.is_empty());
        for i in 0..pts.len() {
            assert!((c.k1[i] * r - 1.0).abs() < 0.03, "k1[{i}] = {}", c.k1[i]);
            assert!((c.k2[i] * r - 1.0).abs() < 0.03, "k2[{i}] = {}", c.k2[i]);
            // Outward normals.
            let d = [pts[i][0] - 1.0, pts[i][1] + 2.0, pts[i][2] - 0.5];
            assert!(dot(d, c.normals[i]) / r > 0.99);
        }
    }

    #[test]
    fn cylinder_of_radius_r() {
        // Jittered grid on the cylinder x² + y² = r², z ∈ [0, 4]; away from the rims
        // k1 = 1/r, k2 = 0.
        let r = 0.8;
        let mut rng = crate::rng::Rng::seed_from(2);
        let (na, nz) = (90, 80);
        let mut pts = Vec::new();
        for iz in 0..nz {
            for ia in 0..na {
                let th = std::f64::consts::TAU * (ia as f64 + 0.3 * rng.uniform()) / na as f64;
                let z = 4.0 * (iz as f64 + 0.3 * rng.uniform()) / nz as f64;
                pts.push([r * th.cos(), r * th.sin(), z]);
            }
        }
        let c = cloud_curvatures(&pts, 15).unwrap();
        for (i, p) in pts.iter().enumerate() {
            if p[2] < 0.5 || p[2] > 3.5 {
                continue;
            }
            assert!((c.k1[i] * r - 1.0).abs() < 0.03, "k1[{i}] = {}", c.k1[i]);
            assert!((c.k2[i] * r).abs() < 0.03, "k2[{i}] = {}", c.k2[i]);
        }
    }

    /// A thin torus (tube radius r ≈ 1.3× the point spacing): the kNN graph has edges
    /// across the tube, between antiparallel normals, where Hoppe's cost alone is ≈ 0 and
    /// propagation flips about half the normals (measured: 50 % with k = 15 on the first
    /// torus, 49 % with k = 30 on the second). With the tangency term every normal points
    /// out of the tube on the first and all but 5 of 1,072 on the second (where 30
    /// neighbours span most of the tube and the PCA normals themselves are rough), and
    /// k₁ > 0 (k₁ = 1/r) at ≥ 99 % of the points.
    #[test]
    fn thin_tube_orientation() {
        for (r, around, along, k, allowed) in [(0.05, 6, 130, 15, 0), (0.06, 8, 134, 30, 10)] {
            let mut rng = crate::rng::Rng::seed_from(3);
            let mut pts = Vec::new();
            let mut outward = Vec::new();
            for iu in 0..along {
                for iv in 0..around {
                    let u =
                        std::f64::consts::TAU * (iu as f64 + 0.3 * rng.uniform()) / along as f64;
                    let stagger = 0.5 * (iu % 2) as f64;
                    let v = std::f64::consts::TAU * (iv as f64 + 0.3 * rng.uniform() + stagger)
                        / around as f64;
                    let o = [v.cos() * u.cos(), v.cos() * u.sin(), v.sin()];
                    pts.push([u.cos() + r * o[0], u.sin() + r * o[1], r * o[2]]);
                    outward.push(o);
                }
            }
            let hoppe =
                cloud_curvatures_oriented(&pts, k, Orientation::Hoppe, Outward::FarthestPoint)
                    .unwrap();
            let flipped = (0..pts.len())
                .filter(|&i| dot(hoppe.normals[i], outward[i]) < 0.0)
                .count();
            assert!(
                flipped > pts.len() / 3,
                "r = {r}, k = {k}: Hoppe's cost flipped only {flipped}"
            );
            let c = cloud_curvatures(&pts, k).unwrap();
            let wrong = (0..pts.len())
                .filter(|&i| dot(c.normals[i], outward[i]) < 0.0)
                .count();
            assert!(wrong <= allowed, "r = {r}, k = {k}: {wrong} inward normals");
            let convex = c.k1.iter().filter(|&&k1| k1 > 0.0).count();
            assert!(
                convex as f64 >= 0.99 * pts.len() as f64,
                "r = {r}, k = {k}: k1 > 0 at {convex} of {}",
                pts.len()
            );
        }
    }

    /// The flux rule turns a consistently oriented closed surface outward whichever side
    /// it was on, and leaves an outward one alone (a sphere of radius 2 off the origin).
    #[test]
    fn flux_rule_turns_components_outward() {
        let pts: Vec<[f64; 3]> = sphere_points(500, 1)
            .iter()
            .map(|p| [2.0 * p[0] + 3.0, 2.0 * p[1], 2.0 * p[2] - 1.0])
            .collect();
        let outward: Vec<[f64; 3]> = sphere_points(500, 1);
        let members: Vec<usize> = (0..pts.len()).collect();
        let mut normals: Vec<[f64; 3]> = outward.iter().map(|n| [-n[0], -n[1], -n[2]]).collect();
        flip_to_positive_flux(&pts, &members, &mut normals);
        assert_eq!(normals, outward);
        flip_to_positive_flux(&pts, &members, &mut normals);
        assert_eq!(normals, outward);
    }

    #[test]
    fn planar_and_degenerate() {
        // A plane has zero curvature; a collinear cloud is degenerate everywhere
        // (zero curvature, listed), never NaN.
        let mut rng = crate::rng::Rng::seed_from(4);
        let pts: Vec<[f64; 3]> = (0..200)
            .map(|_| [rng.uniform(), rng.uniform(), 0.0])
            .collect();
        let c = cloud_curvatures(&pts, 10).unwrap();
        assert!(c.k1.iter().chain(&c.k2).all(|k| k.abs() < 1e-9));
        let line: Vec<[f64; 3]> = (0..30).map(|i| [i as f64, 0.0, 0.0]).collect();
        let c = cloud_curvatures(&line, 5).unwrap();
        assert_eq!(c.degenerate, (0..30).collect::<Vec<_>>());
        assert!(c.k1.iter().all(|k| *k == 0.0));
    }
}
