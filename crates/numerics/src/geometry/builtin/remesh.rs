//! Triangle-quality improvement of a closed, oriented 2-manifold mesh that keeps it
//! closed, oriented and of the same genus:
//!
//! - edge collapse of short edges (to the midpoint, projected onto the implicit surface),
//!   allowed only under the link condition (the two endpoints share exactly the two
//!   opposite vertices, both of degree > 3) and when no surviving triangle flips;
//! - Delaunay edge flips (flip when the two opposite angles sum to more than π), allowed
//!   only when the new edge does not exist yet, both endpoints keep degree ≥ 3 and the
//!   two triangles are nearly coplanar;
//! - tangential relaxation: each vertex moves toward the centroid of its neighbours and
//!   is projected back onto the implicit surface by Newton steps.
//!
//! Collapses and flips are purely local and preserve the Euler characteristic; every
//! pass visits faces in index order, so the result is deterministic.

use super::implicit::Field;
use crate::geometry::vec3::{cross, dot, norm, sub, unit_or_zero};
use crate::shape::Mesh;

type P = [f64; 3];

fn normal(a: P, b: P, c: P) -> P {
    cross(sub(b, a), sub(c, a))
}
/// Angle at `a` of triangle (a, b, c).
fn angle_at(a: P, b: P, c: P) -> f64 {
    let (u, v) = (sub(b, a), sub(c, a));
    norm(cross(u, v)).atan2(dot(u, v))
}

pub(crate) struct Remesher<'a> {
    field: &'a Field,
    eps: f64,
    pos: Vec<P>,
    faces: Vec<[usize; 3]>,
    alive: Vec<bool>,
    vf: Vec<Vec<usize>>,
}

impl<'a> Remesher<'a> {
    /// `eps`: finite-difference step of the field gradient used for projection.
    pub(crate) fn new(mesh: Mesh, field: &'a Field, eps: f64) -> Self {
        let mut vf = vec![Vec::new(); mesh.vertices.len()];
        for (f, t) in mesh.faces.iter().enumerate() {
            for &v in t {
                vf[v].push(f);
            }
        }
        let alive = vec![true; mesh.faces.len()];
        Remesher {
            field,
            eps,
            pos: mesh.vertices,
            faces: mesh.faces,
            alive,
            vf,
        }
    }

    fn neighbours(&self, v: usize) -> Vec<usize> {
        let mut n: Vec<usize> = self.vf[v]
            .iter()
            .flat_map(|&f| self.faces[f])
            .filter(|&u| u != v)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    fn edge_faces(&self, a: usize, b: usize) -> Vec<usize> {
        self.vf[a]
            .iter()
            .copied()
            .filter(|&f| self.faces[f].contains(&b))
            .collect()
    }

    fn third(&self, f: usize, a: usize, b: usize) -> usize {
        self.faces[f]
            .into_iter()
            .find(|&v| v != a && v != b)
            .unwrap_or(a)
    }

    fn project(&self, p: P) -> P {
        self.field.project(p, self.eps, 3)
    }

    fn try_collapse(&mut self, a: usize, b: usize) -> bool {
        let ab = self.edge_faces(a, b);
        if ab.len() != 2 {
            return false;
        }
        let (c, d) = (self.third(ab[0], a, b), self.third(ab[1], a, b));
        if c == d || self.vf[c].len() <= 3 || self.vf[d].len() <= 3 {
            return false;
        }
        let na = self.neighbours(a);
        let nb = self.neighbours(b);
        let common = na.iter().filter(|v| nb.binary_search(v).is_ok()).count();
        if common != 2 {
            return false;
        }
        let mid = self.project([
            0.5 * (self.pos[a][0] + self.pos[b][0]),
            0.5 * (self.pos[a][1] + self.pos[b][1]),
            0.5 * (self.pos[a][2] + self.pos[b][2]),
        ]);
        // No surviving triangle may flip or become degenerate.
        for &f in self.vf[a].iter().chain(&self.vf[b]) {
            if ab.contains(&f) {
                continue;
            }
            let t = self.faces[f];
            let old = normal(self.pos[t[0]], self.pos[t[1]], self.pos[t[2]]);
            let q = |v: usize| if v == a || v == b { mid } else { self.pos[v] };
            let new = normal(q(t[0]), q(t[1]), q(t[2]));
            if dot(unit_or_zero(old), unit_or_zero(new)) < 0.5 || norm(new) < 1e-14 {
                return false;
            }
        }
        for &f in &ab {
            self.alive[f] = false;
            for v in self.faces[f] {
                self.vf[v].retain(|&g| g != f);
            }
        }
        let moved = std::mem::take(&mut self.vf[b]);
        for f in moved {
            for v in self.faces[f].iter_mut() {
                if *v == b {
                    *v = a;
                }
            }
            self.vf[a].push(f);
        }
        self.pos[a] = mid;
        true
    }

    /// Collapses edges shorter than `min_len`, in passes over the faces, until none
    /// qualifies or `max_passes` passes are done. Returns the number of collapses.
    pub(crate) fn collapse_short(&mut self, min_len: f64, max_passes: usize) -> usize {
        let mut total = 0;
        for _ in 0..max_passes {
            let mut done = 0;
            for f in 0..self.faces.len() {
                if !self.alive[f] {
                    continue;
                }
                let t = self.faces[f];
                for s in 0..3 {
                    let (a, b) = (t[s], t[(s + 1) % 3]);
                    if norm(sub(self.pos[a], self.pos[b])) < min_len && self.try_collapse(a, b) {
                        done += 1;
                        break;
                    }
                }
            }
            total += done;
            if done == 0 {
                break;
            }
        }
        total
    }

    /// Collapses the shortest edge of every triangle whose smallest angle is below
    /// `min_angle` (radians). Returns the number of collapses.
    pub(crate) fn collapse_slivers(&mut self, min_angle: f64) -> usize {
        let mut done = 0;
        for f in 0..self.faces.len() {
            if !self.alive[f] {
                continue;
            }
            let t = self.faces[f];
            let p = [self.pos[t[0]], self.pos[t[1]], self.pos[t[2]]];
            let smallest = (0..3)
                .map(|s| angle_at(p[s], p[(s + 1) % 3], p[(s + 2) % 3]))
                .fold(f64::INFINITY, f64::min);
            if smallest >= min_angle {
                continue;
            }
            let mut edges: Vec<(f64, usize, usize)> = (0..3)
                .map(|s| (norm(sub(p[s], p[(s + 1) % 3])), t[s], t[(s + 1) % 3]))
                .collect();
            edges.sort_by(|x, y| x.0.total_cmp(&y.0));
            for (_, a, b) in edges {
                if self.try_collapse(a, b) {
                    done += 1;
                    break;
                }
            }
        }
        done
    }

    /// One pass of Delaunay flips. Returns the number of flips.
    pub(crate) fn flip_pass(&mut self) -> usize {
        let mut done = 0;
        for f in 0..self.faces.len() {
            if !self.alive[f] {
                continue;
            }
            for s in 0..3 {
                let t = self.faces[f];
                let (a, b, c) = (t[s], t[(s + 1) % 3], t[(s + 2) % 3]);
                let ef = self.edge_faces(a, b);
                if ef.len() != 2 {
                    continue;
                }
                let g = if ef[0] == f { ef[1] } else { ef[0] };
                let d = self.third(g, a, b);
                if d == c || self.vf[a].len() <= 3 || self.vf[b].len() <= 3 {
                    continue;
                }
                let (pa, pb, pc, pd) = (self.pos[a], self.pos[b], self.pos[c], self.pos[d]);
                if angle_at(pc, pa, pb) + angle_at(pd, pb, pa) <= std::f64::consts::PI + 1e-9 {
                    continue;
                }
                if self.neighbours(c).contains(&d) {
                    continue;
                }
                let n_old = unit_or_zero(normal(pa, pb, pc));
                let n_old2 = unit_or_zero(normal(pb, pa, pd));
                let n1 = unit_or_zero(normal(pa, pd, pc));
                let n2 = unit_or_zero(normal(pd, pb, pc));
                if dot(n_old, n_old2) < 0.8
                    || dot(n1, n2) < 0.8
                    || dot(n1, n_old) < 0.5
                    || dot(n2, n_old) < 0.5
                {
                    continue;
                }
                self.faces[f] = [a, d, c];
                self.faces[g] = [d, b, c];
                self.vf[a].retain(|&x| x != g);
                self.vf[b].retain(|&x| x != f);
                self.vf[c].push(g);
                self.vf[d].push(f);
                done += 1;
            }
        }
        done
    }

    /// One Jacobi pass of tangential relaxation with step `lambda` in (0, 1].
    pub(crate) fn smooth_pass(&mut self, lambda: f64) {
        let mut new = self.pos.clone();
        for (v, slot) in new.iter_mut().enumerate() {
            if self.vf[v].is_empty() {
                continue;
            }
            let nb = self.neighbours(v);
            let mut c = [0.0; 3];
            for &u in &nb {
                for (ci, x) in c.iter_mut().zip(self.pos[u]) {
                    *ci += x;
                }
            }
            let p = self.pos[v];
            let k = nb.len() as f64;
            let target = [
                p[0] + lambda * (c[0] / k - p[0]),
                p[1] + lambda * (c[1] / k - p[1]),
                p[2] + lambda * (c[2] / k - p[2]),
            ];
            *slot = self.project(target);
        }
        // Accept the move of a vertex only if none of its triangles flips.
        let old = std::mem::replace(&mut self.pos, new);
        for v in 0..old.len() {
            let bad = self.vf[v].iter().any(|&f| {
                let t = self.faces[f];
                let before = normal(old[t[0]], old[t[1]], old[t[2]]);
                let after = normal(self.pos[t[0]], self.pos[t[1]], self.pos[t[2]]);
                dot(unit_or_zero(before), unit_or_zero(after)) < 0.5
            });
            if bad {
                self.pos[v] = old[v];
            }
        }
    }

    /// The mesh with dead faces and unused vertices removed (order preserved).
    pub(crate) fn finish(self) -> Mesh {
        let mut map = vec![usize::MAX; self.pos.len()];
        let mut vertices = Vec::new();
        for (v, p) in self.pos.iter().enumerate() {
            if !self.vf[v].is_empty() {
                map[v] = vertices.len();
                vertices.push(*p);
            }
        }
        let faces = self
            .faces
            .iter()
            .zip(&self.alive)
            .filter(|(_, a)| **a)
            .map(|(t, _)| [map[t[0]], map[t[1]], map[t[2]]])
            .collect();
        Mesh { vertices, faces }
    }
}
