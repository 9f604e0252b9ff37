//! Marching tetrahedra on the Kuhn (Freudenthal) decomposition of a regular grid.
//!
//! Every grid cube is split into the six tetrahedra `0 → e_π0 → e_π0+e_π1 → (1,1,1)` for
//! the six permutations π of the axes. This decomposition is the same in every cube, so
//! neighbouring cubes split their shared faces along the same diagonal: the tetrahedra
//! form a triangulation of the box. The zero set of the piecewise-linear interpolant of
//! the field over a triangulation, when no grid value is exactly zero and the field is
//! positive on the box boundary, is a closed 2-manifold (no ambiguous cases, unlike
//! marching cubes). Vertices on shared edges are shared (one vertex per grid edge), so
//! the mesh is watertight. Triangles are oriented combinatorially from the sign of each
//! tetrahedron's volume, which is exact in integer grid coordinates, so every normal
//! points from the negative (inside) to the positive (outside) side.

use crate::shape::Mesh;

/// A regular grid of field samples.
pub(crate) struct Grid {
    pub origin: [f64; 3],
    pub h: f64,
    /// Number of samples along each axis (at least 2).
    pub n: [usize; 3],
    /// `values[i + n0 * (j + n1 * k)]`, none exactly zero.
    pub values: Vec<f64>,
}

impl Grid {
    /// Samples `f` on the grid; values with |f| below a tiny threshold are nudged to it
    /// (positive), so no sample lies exactly on the surface.
    pub(crate) fn sample(
        origin: [f64; 3],
        h: f64,
        n: [usize; 3],
        f: impl Fn([f64; 3]) -> f64,
    ) -> Grid {
        let tiny = 1e-9 * h;
        let mut values = Vec::with_capacity(n[0] * n[1] * n[2]);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let p = [
                        origin[0] + i as f64 * h,
                        origin[1] + j as f64 * h,
                        origin[2] + k as f64 * h,
                    ];
                    let v = f(p);
                    values.push(if v.abs() < tiny { tiny } else { v });
                }
            }
        }
        Grid {
            origin,
            h,
            n,
            values,
        }
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    fn position(&self, g: usize) -> [f64; 3] {
        let i = g % self.n[0];
        let j = (g / self.n[0]) % self.n[1];
        let k = g / (self.n[0] * self.n[1]);
        [
            self.origin[0] + i as f64 * self.h,
            self.origin[1] + j as f64 * self.h,
            self.origin[2] + k as f64 * self.h,
        ]
    }
}

/// Sign (+1/-1) of the permutation taking (0, 1, 2, 3) to `p`.
fn parity4(p: [usize; 4]) -> i32 {
    let mut s = 1;
    for a in 0..4 {
        for b in a + 1..4 {
            if p[a] > p[b] {
                s = -s;
            }
        }
    }
    s
}

/// The triangles of the zero set of the grid's piecewise-linear interpolant.
pub(crate) fn marching_tetrahedra(grid: &Grid) -> Mesh {
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let [n0, n1, n2] = grid.n;
    // Edge vertices: every tetrahedron edge goes from a grid point g to g + d with d a
    // non-zero 0/1 vector; slot g * 7 + (code(d) - 1), code = dx + 2 dy + 4 dz.
    let mut edge_vertex = vec![u32::MAX; grid.values.len() * 7];
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[usize; 3]> = Vec::new();

    let mut vertex_on =
        |ga: (usize, [usize; 3]), gb: (usize, [usize; 3]), vertices: &mut Vec<[f64; 3]>| -> usize {
            // Order the endpoints so the slot is keyed by the lower corner.
            let (lo, hi) = if ga.0 < gb.0 { (ga, gb) } else { (gb, ga) };
            let code = (hi.1[0] - lo.1[0]) + 2 * (hi.1[1] - lo.1[1]) + 4 * (hi.1[2] - lo.1[2]);
            let slot = lo.0 * 7 + code - 1;
            if edge_vertex[slot] != u32::MAX {
                return edge_vertex[slot] as usize;
            }
            let (fa, fb) = (grid.values[lo.0], grid.values[hi.0]);
            let t = fa / (fa - fb);
            let pa = grid.position(lo.0);
            let pb = grid.position(hi.0);
            let v = vertices.len();
            vertices.push([
                pa[0] + t * (pb[0] - pa[0]),
                pa[1] + t * (pb[1] - pa[1]),
                pa[2] + t * (pb[2] - pa[2]),
            ]);
            edge_vertex[slot] = v as u32;
            v
        };

    for k in 0..n2 - 1 {
        for j in 0..n1 - 1 {
            for i in 0..n0 - 1 {
                let corner = |b: [usize; 3]| {
                    let c = [i + b[0], j + b[1], k + b[2]];
                    (grid.index(c[0], c[1], c[2]), c)
                };
                let mut any_in = false;
                let mut any_out = false;
                for b in 0..8 {
                    let g = corner([b & 1, (b >> 1) & 1, (b >> 2) & 1]).0;
                    if grid.values[g] < 0.0 {
                        any_in = true;
                    } else {
                        any_out = true;
                    }
                }
                if !(any_in && any_out) {
                    continue;
                }
                for perm in PERMS {
                    let mut offs = [[0usize; 3]; 4];
                    for s in 1..4 {
                        offs[s] = offs[s - 1];
                        offs[s][perm[s - 1]] += 1;
                    }
                    let tet: [(usize, [usize; 3]); 4] = [
                        corner(offs[0]),
                        corner(offs[1]),
                        corner(offs[2]),
                        corner(offs[3]),
                    ];
                    // Orientation of (v0, v1, v2, v3): det(e_π0, e_π1, e_π2) = sign(π).
                    let orient = parity4([perm[0], perm[1], perm[2], 3]);
                    let vol = |p: [usize; 4]| orient * parity4(p);
                    let inside: Vec<usize> =
                        (0..4).filter(|&a| grid.values[tet[a].0] < 0.0).collect();
                    let outside: Vec<usize> =
                        (0..4).filter(|&a| grid.values[tet[a].0] >= 0.0).collect();
                    let mut e =
                        |a: usize, b: usize, vs: &mut Vec<[f64; 3]>| vertex_on(tet[a], tet[b], vs);
                    match inside.len() {
                        1 => {
                            let i0 = inside[0];
                            let (a, mut b, mut c) = (outside[0], outside[1], outside[2]);
                            if vol([i0, a, b, c]) < 0 {
                                std::mem::swap(&mut b, &mut c);
                            }
                            let t = [
                                e(i0, a, &mut vertices),
                                e(i0, b, &mut vertices),
                                e(i0, c, &mut vertices),
                            ];
                            faces.push(t);
                        }
                        3 => {
                            let o = outside[0];
                            let (a, mut b, mut c) = (inside[0], inside[1], inside[2]);
                            if vol([o, a, b, c]) > 0 {
                                std::mem::swap(&mut b, &mut c);
                            }
                            let t = [
                                e(o, a, &mut vertices),
                                e(o, b, &mut vertices),
                                e(o, c, &mut vertices),
                            ];
                            faces.push(t);
                        }
                        2 => {
                            let (i1, i2) = (inside[0], inside[1]);
                            let (mut o1, mut o2) = (outside[0], outside[1]);
                            if vol([i1, o1, o2, i2]) < 0 {
                                std::mem::swap(&mut o1, &mut o2);
                            }
                            // Quad cycle e11 → e12 → e22 → e21, normal away from i1.
                            let e11 = e(i1, o1, &mut vertices);
                            let e12 = e(i1, o2, &mut vertices);
                            let e22 = e(i2, o2, &mut vertices);
                            let e21 = e(i2, o1, &mut vertices);
                            let d2 = |a: usize, b: usize| {
                                let (p, q) = (vertices[a], vertices[b]);
                                (p[0] - q[0]).powi(2)
                                    + (p[1] - q[1]).powi(2)
                                    + (p[2] - q[2]).powi(2)
                            };
                            // Split along the shorter diagonal.
                            if d2(e11, e22) <= d2(e12, e21) {
                                faces.push([e11, e12, e22]);
                                faces.push([e11, e22, e21]);
                            } else {
                                faces.push([e11, e12, e21]);
                                faces.push([e12, e22, e21]);
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    Mesh { vertices, faces }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vec3::{cross, dot};

    fn signed_volume(m: &Mesh) -> f64 {
        m.faces
            .iter()
            .map(|f| {
                let [a, b, c] = [m.vertices[f[0]], m.vertices[f[1]], m.vertices[f[2]]];
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn sphere_is_closed_oriented_genus_zero_with_the_right_volume() {
        let h = 0.1;
        let n = [25, 25, 25];
        let o = [-1.2, -1.2, -1.2];
        let grid = Grid::sample(o, h, n, |p| {
            (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.9
        });
        let m = marching_tetrahedra(&grid);
        // Every directed edge exactly once, its reverse exactly once.
        let mut directed = std::collections::HashMap::new();
        for f in &m.faces {
            for s in 0..3 {
                *directed.entry((f[s], f[(s + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &c) in &directed {
            assert_eq!(c, 1);
            assert_eq!(directed.get(&(b, a)), Some(&1));
        }
        let e = directed.len() / 2;
        let chi = m.vertices.len() as i64 - e as i64 + m.faces.len() as i64;
        assert_eq!(chi, 2);
        let v = signed_volume(&m);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.9f64.powi(3);
        // Inscribed polyhedron: slightly smaller, positive (outward normals).
        assert!(
            v > 0.0 && (v - exact).abs() / exact < 0.03,
            "{v} vs {exact}"
        );
        // Vertices lie on the surface up to the linear interpolation error.
        for p in &m.vertices {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((r - 0.9).abs() < 0.02, "{r}");
        }
    }

    #[test]
    fn two_separate_balls_give_two_spheres() {
        let grid = Grid::sample([-2.0, -1.0, -1.0], 0.1, [41, 21, 21], |p| {
            let a = ((p[0] + 1.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.6;
            let b = ((p[0] - 1.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.6;
            a.min(b)
        });
        let m = marching_tetrahedra(&grid);
        let mut edges = std::collections::HashSet::new();
        for f in &m.faces {
            for s in 0..3 {
                let (a, b) = (f[s], f[(s + 1) % 3]);
                edges.insert((a.min(b), a.max(b)));
            }
        }
        let chi = m.vertices.len() as i64 - edges.len() as i64 + m.faces.len() as i64;
        assert_eq!(chi, 4);
        assert!(signed_volume(&m) > 0.0);
    }
}
