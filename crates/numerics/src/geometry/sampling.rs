//! Mesh → point cloud: Poisson-disk sampling by weighted sample elimination
//! (Yuksel 2015, "Sample Elimination for Generating Poisson Disk Sample Sets"), and
//! a uniformly random rigid rotation (the PRoNTo protocol of the thesis, ch. 6–7).
//!
//! **Algorithm.** (1) `oversampling × points` candidates are drawn uniformly on the
//! surface (a triangle chosen with probability proportional to its area, then a
//! uniform point in it). (2) With `r_max = sqrt(A / (2√3 · N))` (the maximal
//! Poisson-disk radius of N samples on a surface of area A, Yuksel eq. 5), each
//! candidate gets the weight `w_i = Σ_j (1 − d̂_ij / (2 r_max))^α` over the
//! candidates j within 2 r_max, with `d̂_ij = max(d_ij, r_min)` and
//! `r_min = r_max · β · (1 − (N/M)^γ)` (Yuksel's weight limiting; β = 0.65,
//! γ = 1.5, α = 8 are the paper's defaults). (3) The candidate of largest weight is
//! removed and its neighbours' weights are reduced, until N remain. Distances are
//! Euclidean in R³. Ties are broken by the candidate index, so the result depends
//! only on the mesh and the parameters (including the seed).
//!
//! Not from the thesis: the thesis samples with Corsini et al. 2012 (Meshlab); this
//! is Yuksel's method (sample elimination), with the paper's default parameters.

use crate::geometry::mesh_check::double_area;
use crate::rng::Rng;
use crate::shape::{Mesh, PointCloud};
use kiddo::SquaredEuclidean;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Parameters of [`poisson_disk_sample`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingParams {
    /// Number of output points N (not from the thesis: 3000 is the size of the
    /// point clouds of the thesis's chapter 7).
    pub points: usize,
    /// Candidates per output point M/N (Yuksel 2015 uses 5).
    pub oversampling: usize,
    /// Weight exponent α (Yuksel 2015: 8).
    pub alpha: f64,
    /// Weight-limiting β (Yuksel 2015: 0.65); 0 disables weight limiting.
    pub beta: f64,
    /// Weight-limiting γ (Yuksel 2015: 1.5).
    pub gamma: f64,
    /// Seed of the candidate sampling.
    pub seed: u64,
}

impl Default for SamplingParams {
    fn default() -> Self {
        Self {
            points: 3000,
            oversampling: 5,
            alpha: 8.0,
            beta: 0.65,
            gamma: 1.5,
            seed: 0,
        }
    }
}

/// Errors of the sampling tools.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SamplingError {
    #[error("invalid sampling parameter {name} = {value} (expected {expected})")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("face {face} refers to vertex {vertex} but the mesh has {vertices} vertices")]
    BadIndex {
        face: usize,
        vertex: usize,
        vertices: usize,
    },
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("the mesh has zero surface area (nothing to sample)")]
    ZeroArea,
    #[error("kd-tree construction failed: {0}")]
    Tree(String),
}

impl SamplingParams {
    /// Check the ranges of every field.
    pub fn validate(&self) -> Result<(), SamplingError> {
        let bad = |name, value: f64, expected| {
            Err(SamplingError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.points == 0 {
            return bad("points", 0.0, ">= 1");
        }
        if self.oversampling < 1 || self.points.checked_mul(self.oversampling).is_none() {
            return bad("oversampling", self.oversampling as f64, ">= 1");
        }
        if !(self.alpha > 0.0) || !self.alpha.is_finite() {
            return bad("alpha", self.alpha, "finite and > 0");
        }
        if !(self.beta >= 0.0 && self.beta < 1.0) {
            return bad("beta", self.beta, "in [0, 1)");
        }
        if !(self.gamma > 0.0) || !self.gamma.is_finite() {
            return bad("gamma", self.gamma, "finite and > 0");
        }
        Ok(())
    }
}

fn triangle_area(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    0.5 * double_area(a, b, c)
}

/// `count` points uniformly distributed on the surface (area-weighted), in order.
pub fn uniform_surface_samples(
    mesh: &Mesh,
    count: usize,
    seed: u64,
) -> Result<Vec<[f64; 3]>, SamplingError> {
    for (index, v) in mesh.vertices.iter().enumerate() {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(SamplingError::NonFinite { index });
        }
    }
    let nv = mesh.vertices.len();
    let mut cumulative = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for (face, f) in mesh.faces.iter().enumerate() {
        for &vertex in f {
            if vertex >= nv {
                return Err(SamplingError::BadIndex {
                    face,
                    vertex,
                    vertices: nv,
                });
            }
        }
        total += triangle_area(
            mesh.vertices[f[0]],
            mesh.vertices[f[1]],
            mesh.vertices[f[2]],
        );
        cumulative.push(total);
    }
    if !(total > 0.0) || !total.is_finite() {
        return Err(SamplingError::ZeroArea);
    }
    let mut rng = Rng::seed_from(seed);
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let t = rng.uniform() * total;
        // First face whose cumulative area exceeds t (zero-area faces are never hit).
        let mut face = cumulative.partition_point(|&c| c <= t);
        if face >= cumulative.len() {
            face = cumulative.len() - 1;
        }
        let f = mesh.faces[face];
        let (a, b, c) = (
            mesh.vertices[f[0]],
            mesh.vertices[f[1]],
            mesh.vertices[f[2]],
        );
        let s = rng.uniform().sqrt();
        let r = rng.uniform();
        let (wa, wb, wc) = (1.0 - s, s * (1.0 - r), s * r);
        out.push([
            wa * a[0] + wb * b[0] + wc * c[0],
            wa * a[1] + wb * b[1] + wc * c[1],
            wa * a[2] + wb * b[2] + wc * c[2],
        ]);
    }
    Ok(out)
}

/// Total surface area of a mesh (indices must be valid).
fn area(mesh: &Mesh) -> f64 {
    mesh.faces
        .iter()
        .map(|f| {
            triangle_area(
                mesh.vertices[f[0]],
                mesh.vertices[f[1]],
                mesh.vertices[f[2]],
            )
        })
        .sum()
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    weight: f64,
    index: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Largest weight first; among equal weights the smallest index first.
        self.weight
            .total_cmp(&other.weight)
            .then(other.index.cmp(&self.index))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Weighted sample elimination (Yuksel 2015) of `candidates` down to `target` points
/// on a surface of area `area`. Returns the kept candidates' indices, ascending.
pub fn eliminate(
    candidates: &[[f64; 3]],
    target: usize,
    area: f64,
    params: &SamplingParams,
) -> Result<Vec<usize>, SamplingError> {
    let m = candidates.len();
    if target >= m {
        return Ok((0..m).collect());
    }
    let r_max = (area / (2.0 * 3f64.sqrt() * target as f64)).sqrt();
    let r_min = r_max * params.beta * (1.0 - (target as f64 / m as f64).powf(params.gamma));
    let two_r = 2.0 * r_max;
    let tree = kiddo::ImmutableKdTree::<f64, 3>::new_from_slice(candidates)
        .map_err(|e| SamplingError::Tree(format!("{e:?}")))?;
    let pair_weight = |d: f64| (1.0 - d.max(r_min) / two_r).powf(params.alpha);
    // Neighbour lists with their pair weights (symmetric: d_ij = d_ji).
    let mut neighbours: Vec<Vec<(usize, f64)>> = Vec::with_capacity(m);
    let mut weight = vec![0.0; m];
    for (i, p) in candidates.iter().enumerate() {
        let found = tree
            .query(p)
            .within::<SquaredEuclidean<f64>>(two_r * two_r)
            .execute();
        let mut row = Vec::with_capacity(found.len());
        for r in found {
            let j = r.item as usize;
            let d = r.distance.sqrt();
            if j == i || d >= two_r {
                continue;
            }
            row.push((j, pair_weight(d)));
        }
        row.sort_by_key(|e| e.0);
        // Fixed-order sum (by neighbour index).
        weight[i] = row.iter().map(|e| e.1).sum();
        neighbours.push(row);
    }
    let mut alive = vec![true; m];
    let mut heap: BinaryHeap<Entry> = (0..m)
        .map(|index| Entry {
            weight: weight[index],
            index,
        })
        .collect();
    let mut remaining = m;
    while remaining > target {
        let Some(top) = heap.pop() else { break };
        let i = top.index;
        // Weights only decrease, so an entry is stale iff it differs from the current one.
        if !alive[i] || top.weight.to_bits() != weight[i].to_bits() {
            continue;
        }
        alive[i] = false;
        remaining -= 1;
        for &(j, w) in &neighbours[i] {
            if alive[j] {
                weight[j] -= w;
                heap.push(Entry {
                    weight: weight[j],
                    index: j,
                });
            }
        }
    }
    Ok((0..m).filter(|&i| alive[i]).collect())
}

/// Poisson-disk sample of a mesh surface to exactly `params.points` points
/// (fewer only if the candidates are fewer, which validation rules out).
pub fn poisson_disk_sample(
    mesh: &Mesh,
    params: &SamplingParams,
) -> Result<PointCloud, SamplingError> {
    params.validate()?;
    let m = params.points * params.oversampling;
    let candidates = uniform_surface_samples(mesh, m, params.seed)?;
    let kept = eliminate(&candidates, params.points, area(mesh), params)?;
    Ok(PointCloud {
        points: kept.into_iter().map(|i| candidates[i]).collect(),
    })
}

/// A rotation matrix uniformly distributed on SO(3) (Haar measure), from a unit
/// quaternion uniform on S³ (four independent normals, normalised).
pub fn random_rotation(seed: u64) -> [[f64; 3]; 3] {
    let mut rng = Rng::seed_from(seed);
    let (w, x, y, z) = loop {
        let q = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if n > 1e-12 {
            break (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
        }
    };
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Apply a rotation matrix R to every point (p ↦ R p).
pub fn rotate_points(points: &[[f64; 3]], r: &[[f64; 3]; 3]) -> Vec<[f64; 3]> {
    points
        .iter()
        .map(|p| {
            let mut q = [0.0; 3];
            for a in 0..3 {
                q[a] = r[a][0] * p[0] + r[a][1] * p[1] + r[a][2] * p[2];
            }
            q
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::icosphere;

    use crate::geometry::primitives::unit_square as square;

    fn min_distance(p: &[[f64; 3]]) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d: f64 = (0..3).map(|a| (p[i][a] - p[j][a]).powi(2)).sum();
                best = best.min(d.sqrt());
            }
        }
        best
    }

    fn params(points: usize, seed: u64) -> SamplingParams {
        SamplingParams {
            points,
            seed,
            ..SamplingParams::default()
        }
    }

    #[test]
    fn exact_count_on_surface_and_well_spaced() {
        let n = 500;
        let cloud = poisson_disk_sample(&square(), &params(n, 7)).unwrap();
        assert_eq!(cloud.points.len(), n);
        for p in &cloud.points {
            assert!(p[2] == 0.0 && (0.0..=1.0).contains(&p[0]) && (0.0..=1.0).contains(&p[1]));
        }
        let random = uniform_surface_samples(&square(), n, 7).unwrap();
        let (d_pd, d_rand) = (min_distance(&cloud.points), min_distance(&random));
        // Hexagonal packing of 500 points in the unit square: spacing ≈ 0.048;
        // r_max = 0.0236 is the maximal disk radius (spacing 2 r_max). Yuksel reports
        // ≈ 0.75–0.85 · 2 r_max with weight limiting; uniform random points have a
        // minimum distance of order 1/n (≈ 0.002 here).
        let r_max = (1.0 / (2.0 * 3f64.sqrt() * n as f64)).sqrt();
        assert!(
            d_pd > 1.2 * r_max,
            "poisson-disk min distance {d_pd}, r_max {r_max}"
        );
        assert!(
            d_pd > 5.0 * d_rand,
            "poisson-disk {d_pd} vs random {d_rand}"
        );
    }

    #[test]
    fn points_lie_on_a_sphere_mesh() {
        let mesh = icosphere(2, 1.0).unwrap();
        let cloud = poisson_disk_sample(&mesh, &params(300, 1)).unwrap();
        assert_eq!(cloud.points.len(), 300);
        // Every point lies in one of the faces: inside the unit ball and outside the
        // inscribed sphere of the flat faces (radius > 0.98 for 2 subdivisions).
        for p in &cloud.points {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!(r <= 1.0 + 1e-12 && r > 0.98, "radius {r}");
        }
    }

    #[test]
    fn deterministic_per_seed() {
        let a = poisson_disk_sample(&square(), &params(200, 5)).unwrap();
        let b = poisson_disk_sample(&square(), &params(200, 5)).unwrap();
        let c = poisson_disk_sample(&square(), &params(200, 6)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn rotation_is_rigid_and_not_identity() {
        let cloud = poisson_disk_sample(&square(), &params(100, 2)).unwrap();
        let r = random_rotation(9);
        // Orthonormal with determinant +1.
        for a in 0..3 {
            for b in 0..3 {
                let dot: f64 = (0..3).map(|c| r[c][a] * r[c][b]).sum();
                assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert!((det - 1.0).abs() < 1e-12);
        let q = rotate_points(&cloud.points, &r);
        let p = &cloud.points;
        for i in 0..p.len() {
            for j in 0..p.len() {
                let d0: f64 = (0..3).map(|a| (p[i][a] - p[j][a]).powi(2)).sum();
                let d1: f64 = (0..3).map(|a| (q[i][a] - q[j][a]).powi(2)).sum();
                assert!((d0.sqrt() - d1.sqrt()).abs() < 1e-12);
            }
        }
        let moved = p
            .iter()
            .zip(&q)
            .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(moved > 0.1, "rotation moved points by at most {moved}");
        assert_eq!(random_rotation(9), r);
        assert_ne!(random_rotation(10), r);
    }

    #[test]
    fn rotation_is_uniform_in_the_mean() {
        // For Haar-uniform R, E[R] = 0 and E[tr R] = 0; E[R_00²] = 1/3.
        let n = 4000;
        let mut mean = [[0.0; 3]; 3];
        let mut sq = 0.0;
        for s in 0..n {
            let r = random_rotation(s);
            for a in 0..3 {
                for b in 0..3 {
                    mean[a][b] += r[a][b] / n as f64;
                }
            }
            sq += r[0][0] * r[0][0] / n as f64;
        }
        for row in mean {
            for v in row {
                assert!(v.abs() < 0.05, "mean entry {v}");
            }
        }
        assert!((sq - 1.0 / 3.0).abs() < 0.03, "E[R00²] = {sq}");
    }

    #[test]
    fn invalid_inputs_are_errors() {
        assert!(matches!(
            poisson_disk_sample(&square(), &params(0, 0)),
            Err(SamplingError::InvalidParameter { name: "points", .. })
        ));
        let flat = Mesh {
            vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            faces: vec![[0, 1, 2]],
        };
        assert_eq!(
            poisson_disk_sample(&flat, &params(10, 0)),
            Err(SamplingError::ZeroArea)
        );
        let bad = Mesh {
            vertices: vec![[0.0; 3]],
            faces: vec![[0, 1, 2]],
        };
        assert!(matches!(
            poisson_disk_sample(&bad, &params(10, 0)),
            Err(SamplingError::BadIndex {
                face: 0,
                vertex: 1,
                ..
            })
        ));
    }
}
