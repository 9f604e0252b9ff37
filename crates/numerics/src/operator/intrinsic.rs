//! Intrinsic Delaunay triangulations (Bobenko & Springborn 2007; Fisher et al. 2006) and
//! the tufted cover of a triangle soup (Sharp & Crane 2020, "A Laplacian for Nonmanifold
//! Triangle Meshes"), as edge lengths on a combinatorial triangulation.
//!
//! A triangulation here is a list of faces (three vertex indices each) whose sides are
//! edges identified by number, not by their end points: after edge flips two edges may
//! join the same two vertices, and an edge may join a vertex to itself. Each edge carries
//! a length; the geometry of every face is determined by its three side lengths.
//!
//! **Flips.** An edge shared by exactly two faces that traverse it in opposite directions
//! can be flipped: the two triangles form a quadrilateral, laid out in the plane from
//! their lengths, and the edge is replaced by the other diagonal (its length measured in
//! that layout). [`IntrinsicMesh::flip_to_delaunay`] flips every edge whose cotangent
//! weight `(cot α + cot β)/2` is negative until none is: the intrinsic Delaunay
//! triangulation, whose cotangent Laplacian has only non-negative edge weights (an
//! M-matrix, satisfying the maximum principle) and the same surface. Boundary edges,
//! non-manifold edges (more than two faces) and edges whose two faces disagree on the
//! orientation are never flipped.
//!
//! **Mollification** (Sharp & Crane 2020, §4.5): before flipping, every edge is lengthened
//! by the smallest `ε ≥ 0` such that every face satisfies the triangle inequality with a
//! margin of `δ = factor · mean edge length` (`ε = max(0, max_face(l_c − l_a − l_b + δ))`).
//! Faces that are already that far from degenerate leave ε = 0 and every length unchanged.
//!
//! **Tufted cover.** Every face gets two copies, one per side (the second with the reverse
//! winding). Around each input edge its faces are sorted by the angle of their third
//! vertex about the edge, and consecutive faces are glued side to side, so that the result
//! is a closed, oriented, edge-manifold triangulation of the same vertices, whatever the
//! input (non-manifold edges and vertices, boundaries, inconsistent winding). Its area is
//! twice the input's; [`IntrinsicMesh::cotangent_terms`] halves it back. It is mollified
//! by the ε of its input mesh (mean edge length over the input's edges, as
//! robust-laplacian does).

use crate::geometry::vec3::{cross, dot, norm, sub};

/// A triangulation by edge lengths (module docs).
#[derive(Debug, Clone)]
pub struct IntrinsicMesh {
    /// Corner vertices of each face.
    faces: Vec<[usize; 3]>,
    /// `face_edges[f][k]`: the edge on side k of face f (opposite corner k, from corner
    /// k + 1 to corner k + 2).
    face_edges: Vec<[usize; 3]>,
    /// Length of each edge.
    lengths: Vec<f64>,
    /// The two (face, side) incidences of each flippable edge; `None` for an edge that is
    /// never flipped (boundary, non-manifold, or inconsistently oriented).
    edge_sides: Vec<Option<[(usize, usize); 2]>>,
    /// 2 for a tufted cover (every face counted twice), else 1.
    multiplicity: f64,
}

/// What [`IntrinsicMesh::flip_to_delaunay`] and the construction did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IntrinsicReport {
    /// Edge flips performed.
    pub flips: usize,
    /// The length ε added to every edge by the mollification (0 if none was needed).
    pub mollify_epsilon: f64,
    /// Edges that cannot be flipped (boundary, non-manifold or inconsistently oriented).
    pub fixed_edges: usize,
    /// Edges left with a negative cotangent weight: fixed edges, or flips stopped by the
    /// flip budget (never seen; reported rather than hidden).
    pub non_delaunay_edges: usize,
}

/// Side lengths of corner k's opposite side and the two others, as (a, b, c) with a
/// opposite corner k.
fn sides(l: [f64; 3], k: usize) -> (f64, f64, f64) {
    (l[k], l[(k + 1) % 3], l[(k + 2) % 3])
}

/// Area of a triangle from its side lengths (Kahan's ordering of Heron's formula, stable
/// for needles and slivers); 0 where the lengths violate the triangle inequality.
pub fn triangle_area(a: f64, b: f64, c: f64) -> f64 {
    let mut s = [a, b, c];
    s.sort_by(|x, y| y.total_cmp(x));
    let [a, b, c] = s;
    let q = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    if q > 0.0 { 0.25 * q.sqrt() } else { 0.0 }
}

/// Cotangent of the angle opposite side `a`, from the side lengths and the area.
fn cot_opposite(a: f64, b: f64, c: f64, area: f64) -> f64 {
    (b * b + c * c - a * a) / (4.0 * area)
}

/// Per-face terms of the cotangent operator on an intrinsic triangulation.
#[derive(Debug, Clone, Copy)]
pub struct IntrinsicFace {
    /// Corner vertices.
    pub corners: [usize; 3],
    /// Cotangent at each corner.
    pub cot: [f64; 3],
    /// Squared length of the side opposite each corner.
    pub l2: [f64; 3],
    /// Area (already divided by the cover's multiplicity).
    pub area: f64,
    /// Weight of this face in the operator (1, or ½ on a tufted cover).
    pub weight: f64,
}

impl IntrinsicMesh {
    /// The triangulation of an embedded mesh: edges are the vertex pairs of its faces,
    /// with their Euclidean lengths. `faces` must have distinct corners and non-zero area
    /// (as [`crate::geometry::mesh_check::clean`] leaves them).
    pub fn from_mesh(vertices: &[[f64; 3]], faces: &[[usize; 3]]) -> IntrinsicMesh {
        let mut index: std::collections::HashMap<(usize, usize), usize> = Default::default();
        let mut incid: Vec<Vec<(usize, usize)>> = Vec::new();
        let mut lengths = Vec::new();
        let mut face_edges = Vec::with_capacity(faces.len());
        for (f, c) in faces.iter().enumerate() {
            let mut fe = [0usize; 3];
            for k in 0..3 {
                let (i, j) = (c[(k + 1) % 3], c[(k + 2) % 3]);
                let key = (i.min(j), i.max(j));
                let e = *index.entry(key).or_insert_with(|| {
                    lengths.push(norm(sub(vertices[j], vertices[i])));
                    incid.push(Vec::new());
                    lengths.len() - 1
                });
                incid[e].push((f, k));
                fe[k] = e;
            }
            face_edges.push(fe);
        }
        let mut mesh = IntrinsicMesh {
            faces: faces.to_vec(),
            face_edges,
            lengths,
            edge_sides: Vec::new(),
            multiplicity: 1.0,
        };
        mesh.edge_sides = incid
            .iter()
            .map(|s| {
                (s.len() == 2 && s[0].0 != s[1].0 && mesh.opposite_directions(s[0], s[1]))
                    .then(|| [s[0], s[1]])
            })
            .collect();
        mesh
    }

    /// The tufted cover of a triangle soup (module docs). Face `2f` is face f, face
    /// `2f + 1` its copy with the reverse winding.
    pub fn tufted_cover(vertices: &[[f64; 3]], faces: &[[usize; 3]]) -> IntrinsicMesh {
        let mut cover = Vec::with_capacity(2 * faces.len());
        for c in faces {
            cover.push(*c);
            cover.push([c[0], c[2], c[1]]);
        }
        // Side k of the front copy (opposite corner k) is side BACK_SIDE[k] of the back one.
        const BACK_SIDE: [usize; 3] = [0, 2, 1];
        let other = |(f, k): (usize, usize)| -> (usize, usize) {
            if f % 2 == 0 {
                (f + 1, BACK_SIDE[k])
            } else {
                (f - 1, BACK_SIDE[k])
            }
        };
        let mut by_edge: std::collections::BTreeMap<(usize, usize), Vec<(usize, usize)>> =
            Default::default();
        for (f, c) in faces.iter().enumerate() {
            for k in 0..3 {
                let (i, j) = (c[(k + 1) % 3], c[(k + 2) % 3]);
                by_edge
                    .entry((i.min(j), i.max(j)))
                    .or_default()
                    .push((2 * f, k));
            }
        }
        let mut mesh = IntrinsicMesh {
            faces: cover,
            face_edges: vec![[usize::MAX; 3]; 2 * faces.len()],
            lengths: Vec::new(),
            edge_sides: Vec::new(),
            multiplicity: 2.0,
        };
        for (&(u, v), incid) in &by_edge {
            let len = norm(sub(vertices[v], vertices[u]));
            // The edge's direction in its first face (in face order).
            let (tail, head) = mesh.side_vertices(incid[0]);
            let mut sorted = incid.clone();
            sort_about_edge(vertices, &mesh.faces, tail, head, &mut sorted);
            // Glue consecutive faces, alternating sheets so that each glued pair traverses
            // the edge in opposite directions. The gluing starts on the sheet that runs
            // against the edge's first face (in face order), as geometry-central's does:
            // which sheet starts changes the cover where more than two faces meet.
            let forward = |m: &IntrinsicMesh, h: (usize, usize)| m.side_vertices(h).0 == u;
            let mut curr = sorted[0];
            if mesh.side_vertices(curr).0 == tail {
                curr = other(curr);
            }
            for i in 0..sorted.len() {
                let mut next = sorted[(i + 1) % sorted.len()];
                if forward(&mesh, curr) == forward(&mesh, next) {
                    next = other(next);
                }
                let e = mesh.lengths.len();
                mesh.lengths.push(len);
                mesh.face_edges[curr.0][curr.1] = e;
                mesh.face_edges[next.0][next.1] = e;
                mesh.edge_sides.push(Some([curr, next]));
                curr = other(next);
            }
        }
        mesh
    }

    /// Number of faces (of the cover, for a tufted cover).
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The end points of side k of face f, in the face's winding.
    fn side_vertices(&self, (f, k): (usize, usize)) -> (usize, usize) {
        let c = self.faces[f];
        (c[(k + 1) % 3], c[(k + 2) % 3])
    }

    fn opposite_directions(&self, a: (usize, usize), b: (usize, usize)) -> bool {
        let (i, j) = self.side_vertices(a);
        let (p, q) = self.side_vertices(b);
        i == q && j == p
    }

    fn face_lengths(&self, f: usize) -> [f64; 3] {
        let e = self.face_edges[f];
        [self.lengths[e[0]], self.lengths[e[1]], self.lengths[e[2]]]
    }

    /// Lengthen every edge so that every face satisfies the triangle inequality with a
    /// margin of `factor` × the mean edge length (module docs). Returns the ε added.
    pub fn mollify(&mut self, factor: f64) -> f64 {
        if self.lengths.is_empty() || factor <= 0.0 {
            return 0.0;
        }
        let mean = self.lengths.iter().sum::<f64>() / self.lengths.len() as f64;
        let delta = factor * mean;
        let mut eps = 0.0f64;
        for f in 0..self.faces.len() {
            let l = self.face_lengths(f);
            for k in 0..3 {
                let (a, b, c) = sides(l, k);
                eps = eps.max(a - b - c + delta);
            }
        }
        if eps > 0.0 {
            self.lengths.iter_mut().for_each(|x| *x += eps);
        }
        eps
    }

    /// Add `eps` to every edge length (the mollification of another triangulation of the
    /// same surface: the tufted cover is mollified as its input mesh is).
    pub fn lengthen(&mut self, eps: f64) {
        if eps > 0.0 {
            self.lengths.iter_mut().for_each(|x| *x += eps);
        }
    }

    /// Cotangent weight (cot α + cot β)/2 of a flippable edge.
    fn edge_weight(&self, e: usize) -> Option<f64> {
        let [(fa, ka), (fb, kb)] = self.edge_sides[e]?;
        let half_cot = |f: usize, k: usize| {
            let (a, b, c) = sides(self.face_lengths(f), k);
            0.5 * cot_opposite(a, b, c, triangle_area(a, b, c))
        };
        Some(half_cot(fa, ka) + half_cot(fb, kb))
    }

    /// Flip edge `e` (flippable). Returns false, changing nothing, if the new diagonal's
    /// length is not a finite positive number or a new triangle would be degenerate.
    fn flip(&mut self, e: usize) -> bool {
        let Some([(fa, ka), (fb, kb)]) = self.edge_sides[e] else {
            return false;
        };
        // Face A = (k, i, j) with the edge i → j on side ka; face B = (l, j, i).
        let (ca, cb) = (self.faces[fa], self.faces[fb]);
        let (k, i, j) = (ca[ka], ca[(ka + 1) % 3], ca[(ka + 2) % 3]);
        let l = cb[kb];
        // Edges of the quadrilateral k → i → l → j.
        let e_ki = self.face_edges[fa][(ka + 2) % 3]; // side opposite j: k–i
        let e_jk = self.face_edges[fa][(ka + 1) % 3]; // side opposite i: j–k
        let e_il = self.face_edges[fb][(kb + 1) % 3]; // B = (l, j, i): opposite j is i–l
        let e_lj = self.face_edges[fb][(kb + 2) % 3]; // opposite i is l–j
        let lij = self.lengths[e];
        let (lki, ljk, lil, llj) = (
            self.lengths[e_ki],
            self.lengths[e_jk],
            self.lengths[e_il],
            self.lengths[e_lj],
        );
        // Layout: i at the origin, j on the positive x axis, k above, l below.
        let xk = (lki * lki - ljk * ljk + lij * lij) / (2.0 * lij);
        let yk = 2.0 * triangle_area(lij, lki, ljk) / lij;
        let xl = (lil * lil - llj * llj + lij * lij) / (2.0 * lij);
        let yl = -2.0 * triangle_area(lij, lil, llj) / lij;
        let new_len = ((xk - xl).powi(2) + (yk - yl).powi(2)).sqrt();
        // Both new triangles must be non-degenerate (in exact arithmetic they are; a flip
        // that rounding would make degenerate is skipped).
        if !(new_len.is_finite()
            && new_len > 0.0
            && triangle_area(lki, lil, new_len) > 0.0
            && triangle_area(ljk, llj, new_len) > 0.0)
        {
            return false;
        }
        // New faces A' = (k, i, l), B' = (l, j, k); the new edge k–l is side 1 of A'
        // (opposite i) and side 1 of B' (opposite j).
        self.faces[fa] = [k, i, l];
        self.face_edges[fa] = [e_il, e, e_ki];
        self.faces[fb] = [l, j, k];
        self.face_edges[fb] = [e_jk, e, e_lj];
        self.lengths[e] = new_len;
        self.edge_sides[e] = Some([(fa, 1), (fb, 1)]);
        // The outer edges moved: e_il from B to A' (side 0), e_jk from A to B' (side 0);
        // e_ki stays in A (now side 2), e_lj stays in B (now side 2).
        // (The moves are applied to the incidences as they were before the flip, so an
        // edge that appears twice around the quadrilateral is relinked correctly.)
        let moves = [
            (e_il, (fb, (kb + 1) % 3), (fa, 0)),
            (e_jk, (fa, (ka + 1) % 3), (fb, 0)),
            (e_ki, (fa, (ka + 2) % 3), (fa, 2)),
            (e_lj, (fb, (kb + 2) % 3), (fb, 2)),
        ];
        let before: Vec<Option<[(usize, usize); 2]>> =
            moves.iter().map(|m| self.edge_sides[m.0]).collect();
        for (&(edge, _, _), old) in moves.iter().zip(&before) {
            if let Some(old) = old {
                let map = |x: (usize, usize)| {
                    moves
                        .iter()
                        .find(|m| m.0 == edge && m.1 == x)
                        .map_or(x, |m| m.2)
                };
                self.edge_sides[edge] = Some([map(old[0]), map(old[1])]);
            }
        }
        true
    }

    /// Flip to the intrinsic Delaunay triangulation: every flippable edge with a weight
    /// below `−1e-12` (cotangents are scale free) is flipped, until none is or after
    /// `100 × edges` flips. Deterministic (FIFO queue in edge order).
    pub fn flip_to_delaunay(&mut self) -> IntrinsicReport {
        const TOL: f64 = -1e-12;
        let m = self.lengths.len();
        let mut queue: std::collections::VecDeque<usize> = (0..m).collect();
        let mut queued = vec![true; m];
        let mut flips = 0usize;
        let budget = 100 * m.max(1);
        while let Some(e) = queue.pop_front() {
            queued[e] = false;
            if flips >= budget {
                break;
            }
            if !self.edge_weight(e).is_some_and(|w| w < TOL) || !self.flip(e) {
                continue;
            }
            flips += 1;
            let [(fa, _), (fb, _)] = self.edge_sides[e].expect("a flipped edge is flippable");
            for f in [fa, fb] {
                for &x in &self.face_edges[f] {
                    if x != e && !queued[x] {
                        queued[x] = true;
                        queue.push_back(x);
                    }
                }
            }
        }
        let fixed_edges = self.edge_sides.iter().filter(|s| s.is_none()).count();
        let non_delaunay_edges = self.edge_weights().iter().filter(|&&w| w < TOL).count();
        IntrinsicReport {
            flips,
            mollify_epsilon: 0.0,
            fixed_edges,
            non_delaunay_edges,
        }
    }

    /// Cotangent weight of every edge: the sum of (cot)/2 over its incident sides.
    fn edge_weights(&self) -> Vec<f64> {
        let mut w = vec![0.0; self.lengths.len()];
        for (f, fe) in self.face_edges.iter().enumerate() {
            let l = self.face_lengths(f);
            for k in 0..3 {
                let (a, b, c) = sides(l, k);
                w[fe[k]] += 0.5 * cot_opposite(a, b, c, triangle_area(a, b, c));
            }
        }
        w
    }

    /// Cotangents, squared side lengths and areas of every face, for the assembly of W
    /// and the mass (a tufted cover's faces weigh ½).
    pub fn cotangent_terms(&self) -> Vec<IntrinsicFace> {
        (0..self.faces.len())
            .map(|f| {
                let l = self.face_lengths(f);
                let area = triangle_area(l[0], l[1], l[2]);
                let mut cot = [0.0; 3];
                for (k, c) in cot.iter_mut().enumerate() {
                    let (a, b, cc) = sides(l, k);
                    *c = cot_opposite(a, b, cc, area);
                }
                IntrinsicFace {
                    corners: self.faces[f],
                    cot,
                    l2: [l[0] * l[0], l[1] * l[1], l[2] * l[2]],
                    area: area / self.multiplicity,
                    weight: 1.0 / self.multiplicity,
                }
            })
            .collect()
    }
}

/// Sort the (front face, side) incidences of edge u → v (u → v: the edge's direction in
/// its first face) by the angle of each face's third vertex about the edge (descending),
/// the radial order of the tufted cover. The angle is measured as geometry-central's
/// `buildIntrinsicTuftedCover` measures it (about the edge's direction in its first face,
/// in the basis of `Vector3::buildTangentBasis` of the edge vector, to the unit direction
/// of the third vertex from u), and ties keep its order of the edge's faces: the first face, then the others
/// from the last to the second (`incid` comes in face order). Matching both matters where
/// faces coincide (a triangle soup with repeated triangles), whose gluing order then
/// decides the cover.
fn sort_about_edge(
    vertices: &[[f64; 3]],
    faces: &[[usize; 3]],
    u: usize,
    v: usize,
    incid: &mut [(usize, usize)],
) {
    let (pu, pv) = (vertices[u], vertices[v]);
    let unit = |a: [f64; 3]| {
        let n = norm(a);
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let axis = unit(sub(pv, pu));
    let pick = if axis[0].abs() > 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    // NaN where the edge has length 0: the order is then the tie order alone.
    let b1 = unit(cross(pick, axis));
    let b2 = unit(cross(axis, b1));
    let angle = |&(f, k): &(usize, usize)| {
        let r = unit(sub(vertices[faces[f][k]], pu));
        dot(b2, r).atan2(dot(b1, r))
    };
    if incid.len() > 2 {
        incid[1..].reverse();
    }
    let key: Vec<f64> = incid.iter().map(angle).collect();
    let mut order: Vec<usize> = (0..incid.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (key[a], key[b]);
        y.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Equal)
    });
    let sorted: Vec<(usize, usize)> = order.iter().map(|&i| incid[i]).collect();
    incid.copy_from_slice(&sorted);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flip_of_a_non_delaunay_quad_gives_the_other_diagonal() {
        // A rhombus with the long diagonal: (0,0), (2,0) and (1, ±0.25). The edge (0)-(1)
        // has opposite angles near π each (weight < 0); after the flip the diagonal is the
        // short one, of length 0.5.
        let v = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 0.25, 0.0],
            [1.0, -0.25, 0.0],
        ];
        let faces = [[0, 1, 2], [1, 0, 3]];
        let mut m = IntrinsicMesh::from_mesh(&v, &faces);
        let rep = m.flip_to_delaunay();
        assert_eq!(rep.flips, 1);
        assert_eq!(rep.non_delaunay_edges, 0);
        let diag: Vec<f64> = m
            .faces
            .iter()
            .enumerate()
            .map(|(f, _)| m.face_lengths(f)[1])
            .collect();
        assert!((diag[0] - 0.5).abs() < 1e-14 && (diag[1] - 0.5).abs() < 1e-14);
        // Area is preserved: 2 · ½ · 2 · 0.25 = 0.5.
        let area: f64 = m.cotangent_terms().iter().map(|t| t.area).sum();
        assert!((area - 0.5).abs() < 1e-14, "{area}");
    }

    #[test]
    fn tufted_cover_of_a_non_manifold_fan_is_closed_and_oriented() {
        // Three triangles on the edge 0–1 (a "book" of three pages).
        let v = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -0.5, 0.8],
            [0.5, -0.5, -0.8],
        ];
        let faces = [[0, 1, 2], [0, 1, 3], [1, 0, 4]];
        let m = IntrinsicMesh::tufted_cover(&v, &faces);
        assert_eq!(m.face_count(), 6);
        // Every edge has exactly two sides, traversed in opposite directions.
        for s in &m.edge_sides {
            let [a, b] = s.expect("every cover edge is manifold");
            assert!(m.opposite_directions(a, b));
        }
        // Every face side is assigned one edge.
        let mut seen = vec![0usize; m.lengths.len()];
        for fe in &m.face_edges {
            for &e in fe {
                seen[e] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 2), "{seen:?}");
        // 3 faces, 7 input edges (0–1 shared by three faces): 3 glued edges for 0–1, one per
        // other edge; Euler: V − E + F = 5 − 9 + 6 = 2 (a sphere).
        assert_eq!(m.lengths.len(), 9);
    }

    #[test]
    fn kahan_area_of_a_sliver_and_a_violated_inequality() {
        assert!((triangle_area(3.0, 4.0, 5.0) - 6.0).abs() < 1e-14);
        assert_eq!(triangle_area(1.0, 1.0, 3.0), 0.0);
        // Height 1e-6 over a base of 1: area 5e-7 (the naive Heron formula loses about
        // half the digits here).
        let b = (0.25f64 + 1e-12).sqrt();
        let area = triangle_area(1.0, b, b);
        assert!((area - 5e-7).abs() < 1e-4 * 5e-7, "{area}");
    }
}
