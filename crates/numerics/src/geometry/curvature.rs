//! Per-vertex curvature tensors of a triangle mesh (Rusinkiewicz 2004, "Estimating
//! curvatures and their derivatives on triangle meshes"; thesis §3.3).
//!
//! 1. Vertex normals: face normals with the weights of Max (1999), `(e1 × e2)/(|e1|²|e2|²)`
//!    for the two edges e1, e2 leaving the vertex (as in Rusinkiewicz's own
//!    implementation; exact when the vertices lie on a sphere).
//! 2. Per face: in an orthonormal face frame (u along the first edge, v = n × u),
//!    the symmetric second fundamental form `II = [[e, f], [f, g]]` is fitted by
//!    least squares to `II · (Δx·u, Δx·v) = (Δn·u, Δn·v)` over the three edges
//!    (Δx the edge vector, Δn the difference of the vertex normals along it).
//! 3. Per vertex: each incident face's tensor is re-expressed in the vertex's
//!    tangent frame after rotating that frame about `n_vertex × n_face` so it lies
//!    in the face's plane, and averaged with the vertex's mixed Voronoi area in the
//!    face (Meyer et al. 2003) as weight.
//! 4. The eigen-decomposition of the averaged 2×2 tensor gives the principal
//!    curvatures k1 ≥ k2 and directions.
//!
//! **Sign convention.** The shape operator is `dn/dx` with the normals given by the
//! winding: a face `(a, b, c)` has normal along `(b−a) × (c−a)`. With outward
//! normals (counter-clockwise seen from outside) curvatures are positive on convex
//! parts: a sphere of radius r gives k1 = k2 = +1/r, H = +1/r. An inward-wound mesh
//! gives all curvatures negated; use
//! [`crate::geometry::mesh_check::orient_outward`] first if the winding is not
//! known to be outward and consistent.
//!
//! **Boundary vertices** are estimated from their one-sided set of faces (the
//! normal there is one-sided too); they are flagged in `on_boundary` so consumers
//! can mask or down-weight them. Degenerate faces (repeated index or zero area, see
//! `mesh_check`) are skipped; a vertex with no usable face gets curvature 0 and is
//! flagged in `isolated`. No output is NaN or infinite for valid indices and finite
//! coordinates.

use crate::geometry::mesh_check::{MeshError, face_degeneracy, validate};
use crate::geometry::vec3::{add, cross, dot, norm, scale, sub, unit_or_zero};
use crate::shape::Mesh;
use rayon::prelude::*;
use std::collections::HashMap;

/// The curvature statistics of thesis Table 3.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurvatureKind {
    /// k1, maximum principal curvature.
    MaxPrincipal,
    /// k2, minimum principal curvature.
    MinPrincipal,
    /// K = k1·k2.
    Gaussian,
    /// H = (k1 + k2)/2.
    Mean,
    /// (k1² + k2²)^{1/2}, as in thesis Table 3.1 (Koenderink's curvedness has an
    /// extra factor 1/√2: see [`Curvatures::curvedness_koenderink`]).
    Curvedness,
}

/// Per-vertex curvatures (indexed like the mesh's vertices).
#[derive(Debug, Clone, PartialEq)]
pub struct Curvatures {
    /// Maximum principal curvature k1 (k1 ≥ k2).
    pub k1: Vec<f64>,
    /// Minimum principal curvature k2.
    pub k2: Vec<f64>,
    /// Unit principal direction of k1 (tangent to the vertex normal).
    pub dir1: Vec<[f64; 3]>,
    /// Unit principal direction of k2 (`normal × dir1`).
    pub dir2: Vec<[f64; 3]>,
    /// Unit vertex normals (Max 1999 weights); zero for isolated vertices.
    pub normals: Vec<[f64; 3]>,
    /// Vertex lies on a boundary edge (an edge of exactly one usable face).
    pub on_boundary: Vec<bool>,
    /// Vertex has no usable face (its curvatures are set to 0).
    pub isolated: Vec<bool>,
}

impl Curvatures {
    /// Mean curvature H = (k1 + k2)/2.
    pub fn mean(&self) -> Vec<f64> {
        self.k1
            .iter()
            .zip(&self.k2)
            .map(|(a, b)| 0.5 * (a + b))
            .collect()
    }
    /// Gaussian curvature K = k1·k2.
    pub fn gaussian(&self) -> Vec<f64> {
        self.k1.iter().zip(&self.k2).map(|(a, b)| a * b).collect()
    }
    /// Curvedness of thesis Table 3.1: (k1² + k2²)^{1/2}.
    pub fn curvedness(&self) -> Vec<f64> {
        self.k1
            .iter()
            .zip(&self.k2)
            .map(|(a, b)| a.hypot(*b))
            .collect()
    }
    /// Koenderink's curvedness ((k1² + k2²)/2)^{1/2} (the thesis's divided by √2).
    pub fn curvedness_koenderink(&self) -> Vec<f64> {
        self.k1
            .iter()
            .zip(&self.k2)
            .map(|(a, b)| a.hypot(*b) * std::f64::consts::FRAC_1_SQRT_2)
            .collect()
    }
    /// One statistic of Table 3.1 per vertex.
    pub fn values(&self, kind: CurvatureKind) -> Vec<f64> {
        match kind {
            CurvatureKind::MaxPrincipal => self.k1.clone(),
            CurvatureKind::MinPrincipal => self.k2.clone(),
            CurvatureKind::Gaussian => self.gaussian(),
            CurvatureKind::Mean => self.mean(),
            CurvatureKind::Curvedness => self.curvedness(),
        }
    }
}

/// Mixed Voronoi corner areas of a non-degenerate triangle (Meyer et al. 2003).
fn corner_areas(p: [[f64; 3]; 3]) -> [f64; 3] {
    let e = [sub(p[2], p[1]), sub(p[0], p[2]), sub(p[1], p[0])];
    let da = norm(cross(e[2], sub(p[2], p[0])));
    let d = [-dot(e[2], e[1]), -dot(e[0], e[2]), -dot(e[1], e[0])];
    let area = 0.5 * da;
    if let Some(k) = (0..3).find(|&k| d[k] < 0.0) {
        let mut m = [area / 4.0; 3];
        m[k] = area / 2.0;
        m
    } else {
        let l2 = [dot(e[0], e[0]), dot(e[1], e[1]), dot(e[2], e[2])];
        let cot = [d[0] / da, d[1] / da, d[2] / da];
        [
            (l2[2] * cot[2] + l2[1] * cot[1]) / 8.0,
            (l2[0] * cot[0] + l2[2] * cot[2]) / 8.0,
            (l2[1] * cot[1] + l2[0] * cot[0]) / 8.0,
        ]
    }
}

/// Solve the 3×3 symmetric system by Gaussian elimination with partial pivoting;
/// None if singular.
#[allow(clippy::needless_range_loop)]
fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> Option<[f64; 3]> {
    let scale_m = m.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    if scale_m.is_nan() || scale_m <= 0.0 {
        return None;
    }
    for col in 0..3 {
        let piv = (col..3).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[piv][col].abs() <= 1e-14 * scale_m {
            return None;
        }
        m.swap(col, piv);
        r.swap(col, piv);
        for row in col + 1..3 {
            let f = m[row][col] / m[col][col];
            for k in col..3 {
                m[row][k] -= f * m[col][k];
            }
            r[row] -= f * r[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let mut s = r[row];
        for k in row + 1..3 {
            s -= m[row][k] * x[k];
        }
        x[row] = s / m[row][row];
    }
    Some(x)
}

/// Rotate `x` by the rotation taking unit `a` to unit `b` about `a × b`.
fn rotate(x: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let c = dot(a, b);
    if c <= -1.0 + 1e-12 {
        return scale(x, -1.0);
    }
    let w = cross(a, b);
    add(
        add(scale(x, c), cross(w, x)),
        scale(w, dot(w, x) / (1.0 + c)),
    )
}

/// A tangent frame (u, v) with u × v = n.
fn tangent_frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let axis = if n[0].abs() <= n[1].abs() && n[0].abs() <= n[2].abs() {
        [1.0, 0.0, 0.0]
    } else if n[1].abs() <= n[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let u = unit_or_zero(cross(axis, n));
    let v = cross(n, u);
    (u, v)
}

struct FaceFit {
    /// Face frame and fitted tensor (e, f, g).
    u: [f64; 3],
    v: [f64; 3],
    n: [f64; 3],
    ii: [f64; 3],
    weights: [f64; 3],
}

/// Per-vertex curvatures by Rusinkiewicz 2004 (module docs for conventions).
#[allow(clippy::needless_range_loop)]
pub fn curvatures(mesh: &Mesh) -> Result<Curvatures, MeshError> {
    validate(mesh)?;
    let pos = &mesh.vertices;
    let nv = pos.len();
    let usable: Vec<usize> = (0..mesh.faces.len())
        .filter(|&f| face_degeneracy(pos, mesh.faces[f]).is_none())
        .collect();
    // Geometry per face (parallel map, order preserved).
    let geo: Vec<([f64; 3], [f64; 3])> = usable
        .par_iter()
        .with_min_len(4096)
        .map(|&fi| {
            let [a, b, c] = mesh.faces[fi];
            let p = [pos[a], pos[b], pos[c]];
            let n = unit_or_zero(cross(sub(p[1], p[0]), sub(p[2], p[0])));
            (n, corner_areas(p))
        })
        .collect();
    // Vertex normals (sequential, fixed order).
    let mut normal_acc = vec![[0.0; 3]; nv];
    let mut boundary_count: HashMap<(usize, usize), u32> = HashMap::with_capacity(usable.len() * 2);
    for &fi in &usable {
        let f = mesh.faces[fi];
        for c in 0..3 {
            // Max (1999) weights: (e1 × e2)/(|e1|²|e2|²) with e1, e2 the edges leaving the
            // corner; exact for vertices on a sphere.
            let p0 = pos[f[c]];
            let (e1, e2) = (sub(pos[f[(c + 1) % 3]], p0), sub(pos[f[(c + 2) % 3]], p0));
            let wmax = 1.0 / (dot(e1, e1) * dot(e2, e2));
            normal_acc[f[c]] = add(normal_acc[f[c]], scale(cross(e1, e2), wmax));
            let (a, b) = (f[c], f[(c + 1) % 3]);
            *boundary_count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let normals: Vec<[f64; 3]> = normal_acc.into_iter().map(unit_or_zero).collect();
    let mut on_boundary = vec![false; nv];
    for (&(a, b), &c) in &boundary_count {
        if c == 1 {
            on_boundary[a] = true;
            on_boundary[b] = true;
        }
    }
    // Per-face tensor fits.
    let fits: Vec<Option<FaceFit>> = usable
        .par_iter()
        .zip(geo.par_iter())
        .with_min_len(4096)
        .map(|(&fi, &(nf, areas))| {
            let f = mesh.faces[fi];
            let p = [pos[f[0]], pos[f[1]], pos[f[2]]];
            let uf = unit_or_zero(sub(p[2], p[1]));
            let vf = cross(nf, uf);
            let mut m = [[0.0; 3]; 3];
            let mut r = [0.0; 3];
            for k in 0..3 {
                let (s, t) = (f[(k + 1) % 3], f[(k + 2) % 3]);
                let e = sub(pos[t], pos[s]);
                let dn = sub(normals[t], normals[s]);
                let (u, w) = (dot(e, uf), dot(e, vf));
                let (du, dv) = (dot(dn, uf), dot(dn, vf));
                m[0][0] += u * u;
                m[0][1] += u * w;
                m[1][1] += u * u + w * w;
                m[1][2] += u * w;
                m[2][2] += w * w;
                r[0] += du * u;
                r[1] += du * w + dv * u;
                r[2] += dv * w;
            }
            m[1][0] = m[0][1];
            m[2][1] = m[1][2];
            solve3(m, r).map(|ii| FaceFit {
                u: uf,
                v: vf,
                n: nf,
                ii,
                weights: areas,
            })
        })
        .collect();
    // Accumulate into vertex frames (sequential, fixed order).
    let frames: Vec<([f64; 3], [f64; 3])> = normals.iter().map(|&n| tangent_frame(n)).collect();
    let mut acc = vec![[0.0f64; 3]; nv];
    let mut wsum = vec![0.0f64; nv];
    for (k, fit) in fits.iter().enumerate() {
        let Some(fit) = fit else { continue };
        let f = mesh.faces[usable[k]];
        for c in 0..3 {
            let vi = f[c];
            let (up, vp) = frames[vi];
            let np = normals[vi];
            let (ru, rv) = (rotate(up, np, fit.n), rotate(vp, np, fit.n));
            let (a1, b1) = (dot(ru, fit.u), dot(ru, fit.v));
            let (a2, b2) = (dot(rv, fit.u), dot(rv, fit.v));
            let [e, ff, g] = fit.ii;
            let iuu = a1 * a1 * e + 2.0 * a1 * b1 * ff + b1 * b1 * g;
            let iuv = a1 * a2 * e + (a1 * b2 + b1 * a2) * ff + b1 * b2 * g;
            let ivv = a2 * a2 * e + 2.0 * a2 * b2 * ff + b2 * b2 * g;
            let w = fit.weights[c];
            acc[vi][0] += w * iuu;
            acc[vi][1] += w * iuv;
            acc[vi][2] += w * ivv;
            wsum[vi] += w;
        }
    }
    let mut k1 = vec![0.0; nv];
    let mut k2 = vec![0.0; nv];
    let mut dir1 = vec![[0.0; 3]; nv];
    let mut dir2 = vec![[0.0; 3]; nv];
    let mut isolated = vec![false; nv];
    for i in 0..nv {
        if wsum[i].is_nan() || wsum[i] <= 0.0 || norm(normals[i]) == 0.0 {
            isolated[i] = true;
            continue;
        }
        let [a, b, c] = acc[i].map(|x| x / wsum[i]);
        let mid = 0.5 * (a + c);
        let rad = (0.5 * (a - c)).hypot(b);
        k1[i] = mid + rad;
        k2[i] = mid - rad;
        let theta = 0.5 * (2.0 * b).atan2(a - c);
        let (up, vp) = frames[i];
        let d1 = unit_or_zero(add(scale(up, theta.cos()), scale(vp, theta.sin())));
        dir1[i] = d1;
        dir2[i] = cross(normals[i], d1);
    }
    Ok(Curvatures {
        k1,
        k2,
        dir1,
        dir2,
        normals,
        on_boundary,
        isolated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::icosphere;

    #[test]
    fn unit_sphere_is_one_over_r() {
        let m = icosphere(3, 2.0).unwrap();
        let c = curvatures(&m).unwrap();
        for i in 0..m.vertices.len() {
            assert!(
                (c.k1[i] - 0.5).abs() < 1e-9 && (c.k2[i] - 0.5).abs() < 1e-9,
                "{} {}",
                c.k1[i],
                c.k2[i]
            );
        }
    }

    #[test]
    fn solve3_identity() {
        let x = solve3(
            [[2.0, 0.0, 0.0], [0.0, 3.0, 1.0], [0.0, 1.0, 1.0]],
            [2.0, 4.0, 2.0],
        )
        .unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15 && (x[2] - 1.0).abs() < 1e-15
        );
    }
}
