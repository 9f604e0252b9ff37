//! Mesh diagnostics and the clean-up every mesh operator runs first.
//!
//! [`check`] reports what is in a mesh without changing it: boundary edges and
//! loops, degenerate triangles (repeated vertex index, zero area), duplicated
//! triangles, non-manifold edges (more than two triangles) and vertices (more than
//! one fan of triangles around them), unreferenced vertices, connected components
//! and orientation consistency.
//!
//! [`clean`] applies the documented policy:
//! - vertex indices out of range and non-finite coordinates are errors;
//! - degenerate triangles are dropped (counted in the report). A triangle is
//!   degenerate if two of its indices are equal, or if twice its area is at most
//!   [`DEGENERATE_RELATIVE_AREA`] times the square of its longest edge (a relative
//!   test, so it is independent of the mesh's scale);
//! - a triangle with the same vertex set as an earlier one is dropped (counted);
//! - an edge shared by more than two remaining triangles (a non-manifold edge) is
//!   handled by [`NonManifoldPolicy`]: `Keep` (the default) keeps all its
//!   triangles and reports the edge (the cotangent stiffness is then the sum of
//!   every triangle's local, positive semi-definite stiffness, so W stays symmetric
//!   PSD with zero row sums: no NaN, a well-defined operator; real datasets such as
//!   SHREC'10 contain such edges); `Refuse` returns
//!   [`MeshError::NonManifoldEdge`], naming the edge and the triangles (in the
//!   input's numbering). Non-manifold *vertices* (bow-ties) are reported and kept:
//!   the cotangent operator is well defined there;
//! - vertices referenced by no remaining triangle would have zero mass: they are
//!   **dropped**, the remaining vertices renumbered in their original order, and
//!   `kept_vertices[new] = old` returned (an identity map if nothing was dropped).

use super::vec3::{cross, dot, norm, sub};
use crate::shape::Mesh;
use std::collections::HashMap;

/// Relative threshold of the zero-area test: a triangle is degenerate when
/// `|(b−a)×(c−a)| ≤ DEGENERATE_RELATIVE_AREA · (longest edge)²`, i.e. when its
/// height over the longest edge is below about 1e-14 of that edge (round-off level).
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-14;

/// Errors of mesh validation and clean-up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error(
        "face {face} corner {corner} refers to vertex {index}, but the mesh has {n_vertices} vertices"
    )]
    IndexOutOfRange {
        face: usize,
        corner: usize,
        index: usize,
        n_vertices: usize,
    },
    #[error("vertex {index} has a non-finite coordinate {value:?}")]
    NonFiniteVertex { index: usize, value: [f64; 3] },
    #[error("non-manifold edge ({a}, {b}) is shared by faces {faces:?} (more than two)")]
    NonManifoldEdge {
        a: usize,
        b: usize,
        faces: Vec<usize>,
    },
    #[error("the mesh has no non-degenerate triangle ({faces} faces in, {dropped} dropped)")]
    NoTriangles { faces: usize, dropped: usize },
    #[error("surface area is {area}, expected finite and > 0")]
    BadArea { area: f64 },
}

/// A non-manifold edge: its vertices (a < b) and the faces sharing it.
#[derive(Debug, Clone, PartialEq)]
pub struct NonManifoldEdge {
    pub a: usize,
    pub b: usize,
    pub faces: Vec<usize>,
}

/// What [`check`] found (face and vertex indices are the input's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshReport {
    pub n_vertices: usize,
    pub n_faces: usize,
    /// Faces with a repeated vertex index.
    pub repeated_index_faces: Vec<usize>,
    /// Faces with distinct indices but (relatively) zero area.
    pub zero_area_faces: Vec<usize>,
    /// Faces with the same vertex set as an earlier non-degenerate face.
    pub duplicate_faces: Vec<usize>,
    /// Number of edges with exactly one (non-degenerate, non-duplicate) face.
    pub boundary_edges: usize,
    /// Number of closed loops the boundary edges form (a boundary vertex used by
    /// more than two boundary edges makes this an approximation: loops are counted
    /// as connected components of the boundary-edge graph).
    pub boundary_loops: usize,
    pub non_manifold_edges: Vec<NonManifoldEdge>,
    /// Vertices whose incident faces form more than one edge-connected fan.
    pub non_manifold_vertices: Vec<usize>,
    /// Vertices used by no non-degenerate face.
    pub unreferenced_vertices: Vec<usize>,
    /// Edge-connected components of the non-degenerate faces.
    pub components: usize,
    /// Interior edges whose two faces traverse it in the same direction (the
    /// winding is inconsistent there).
    pub inconsistent_orientation_edges: usize,
    /// Sum of the areas of the non-degenerate, non-duplicate faces.
    pub area: f64,
    /// Signed volume Σ a·(b×c)/6 (positive for a closed, outward-wound mesh).
    pub signed_volume: f64,
}

impl MeshReport {
    /// Whether the mesh is a closed, consistently oriented 2-manifold without
    /// degenerate faces or unreferenced vertices.
    pub fn is_clean_closed_manifold(&self) -> bool {
        self.repeated_index_faces.is_empty()
            && self.zero_area_faces.is_empty()
            && self.duplicate_faces.is_empty()
            && self.boundary_edges == 0
            && self.non_manifold_edges.is_empty()
            && self.non_manifold_vertices.is_empty()
            && self.unreferenced_vertices.is_empty()
            && self.inconsistent_orientation_edges == 0
    }
}

/// What [`clean`] changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CleanReport {
    /// Faces dropped for a repeated vertex index (input numbering).
    pub dropped_repeated_index: Vec<usize>,
    /// Faces dropped for zero area (input numbering).
    pub dropped_zero_area: Vec<usize>,
    /// Faces dropped as duplicates of an earlier face (input numbering).
    pub dropped_duplicates: Vec<usize>,
    /// Vertices dropped because no remaining face uses them (input numbering).
    pub dropped_vertices: Vec<usize>,
    /// Diagnostics of the input mesh.
    pub input: MeshReport,
}

impl CleanReport {
    /// Total number of faces dropped.
    pub fn dropped_faces(&self) -> usize {
        self.dropped_repeated_index.len()
            + self.dropped_zero_area.len()
            + self.dropped_duplicates.len()
    }
}

/// A cleaned mesh with the map back to the input's vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct CleanMesh {
    pub mesh: Mesh,
    /// `kept_vertices[new] = old`: the input index of each remaining vertex.
    pub kept_vertices: Vec<usize>,
    pub report: CleanReport,
}

/// Twice the area of a triangle.
#[inline]
pub(crate) fn double_area(p: [f64; 3], q: [f64; 3], r: [f64; 3]) -> f64 {
    norm(cross(sub(q, p), sub(r, p)))
}

/// How a face is degenerate, if it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Degeneracy {
    RepeatedIndex,
    ZeroArea,
}

pub(crate) fn face_degeneracy(v: &[[f64; 3]], f: [usize; 3]) -> Option<Degeneracy> {
    let [a, b, c] = f;
    if a == b || b == c || a == c {
        return Some(Degeneracy::RepeatedIndex);
    }
    let (p, q, r) = (v[a], v[b], v[c]);
    let l2 = dot(sub(q, p), sub(q, p))
        .max(dot(sub(r, q), sub(r, q)))
        .max(dot(sub(p, r), sub(p, r)));
    let da = double_area(p, q, r);
    if da.is_nan() || da <= DEGENERATE_RELATIVE_AREA * l2 {
        return Some(Degeneracy::ZeroArea);
    }
    None
}

/// Check indices and coordinates (the errors no policy can repair).
pub fn validate(mesh: &Mesh) -> Result<(), MeshError> {
    let n = mesh.vertices.len();
    for (face, f) in mesh.faces.iter().enumerate() {
        for (corner, &index) in f.iter().enumerate() {
            if index >= n {
                return Err(MeshError::IndexOutOfRange {
                    face,
                    corner,
                    index,
                    n_vertices: n,
                });
            }
        }
    }
    for (index, p) in mesh.vertices.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(MeshError::NonFiniteVertex { index, value: *p });
        }
    }
    Ok(())
}

/// Union–find with path halving.
pub(crate) struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }
    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

type EdgeEntry<'a> = (&'a (usize, usize), &'a Vec<(usize, bool)>);

/// Diagnose a mesh (indices and coordinates must be valid: see [`validate`]).
pub fn check(mesh: &Mesh) -> Result<MeshReport, MeshError> {
    validate(mesh)?;
    let v = &mesh.vertices;
    let n = v.len();
    let mut report = MeshReport {
        n_vertices: n,
        n_faces: mesh.faces.len(),
        ..Default::default()
    };
    // Classify faces.
    let mut good: Vec<usize> = Vec::with_capacity(mesh.faces.len());
    let mut seen: HashMap<[usize; 3], usize> = HashMap::with_capacity(mesh.faces.len());
    for (fi, &f) in mesh.faces.iter().enumerate() {
        match face_degeneracy(v, f) {
            Some(Degeneracy::RepeatedIndex) => report.repeated_index_faces.push(fi),
            Some(Degeneracy::ZeroArea) => report.zero_area_faces.push(fi),
            None => {
                let mut key = f;
                key.sort_unstable();
                if seen.insert(key, fi).is_some() {
                    report.duplicate_faces.push(fi);
                } else {
                    good.push(fi);
                }
            }
        }
    }
    // Edges: (min, max) -> list of (face, direction a<b in the face's winding).
    let mut edges: HashMap<(usize, usize), Vec<(usize, bool)>> =
        HashMap::with_capacity(good.len() * 2);
    let mut referenced = vec![false; n];
    let mut uf = UnionFind::new(mesh.faces.len());
    for &fi in &good {
        let f = mesh.faces[fi];
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            referenced[a] = true;
            edges
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push((fi, a < b));
        }
        let p = v[f[0]];
        report.signed_volume += dot(p, cross(v[f[1]], v[f[2]])) / 6.0;
        report.area += 0.5 * double_area(v[f[0]], v[f[1]], v[f[2]]);
    }
    let mut boundary_adj: HashMap<usize, Vec<usize>> = HashMap::new();
    let mut sorted_edges: Vec<EdgeEntry<'_>> = edges.iter().collect();
    sorted_edges.sort_unstable_by_key(|(k, _)| **k);
    for (&(a, b), faces) in sorted_edges {
        match faces.len() {
            1 => {
                report.boundary_edges += 1;
                boundary_adj.entry(a).or_default().push(b);
                boundary_adj.entry(b).or_default().push(a);
            }
            2 => {
                uf.union(faces[0].0, faces[1].0);
                if faces[0].1 == faces[1].1 {
                    report.inconsistent_orientation_edges += 1;
                }
            }
            _ => {
                for w in faces.windows(2) {
                    uf.union(w[0].0, w[1].0);
                }
                report.non_manifold_edges.push(NonManifoldEdge {
                    a,
                    b,
                    faces: faces.iter().map(|x| x.0).collect(),
                })
            }
        }
    }
    // Boundary loops: components of the boundary-edge graph.
    {
        let mut keys: Vec<usize> = boundary_adj.keys().copied().collect();
        keys.sort_unstable();
        let index: HashMap<usize, usize> = keys.iter().enumerate().map(|(i, &k)| (k, i)).collect();
        let mut buf = UnionFind::new(keys.len());
        for (&a, nbrs) in &boundary_adj {
            for b in nbrs {
                buf.union(index[&a], index[b]);
            }
        }
        report.boundary_loops = (0..keys.len()).filter(|&i| buf.find(i) == i).count();
    }
    report.components = good.iter().filter(|&&fi| uf.find(fi) == fi).count();
    report.unreferenced_vertices = (0..n).filter(|&i| !referenced[i]).collect();
    // Non-manifold vertices: the faces around a vertex, connected through shared
    // edges incident to that vertex, must form a single fan.
    {
        let mut incident: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &fi in &good {
            for &x in &mesh.faces[fi] {
                incident[x].push(fi);
            }
        }
        for (x, faces) in incident.iter().enumerate() {
            if faces.len() < 2 {
                continue;
            }
            let mut local = UnionFind::new(faces.len());
            let mut by_other: HashMap<usize, usize> = HashMap::new();
            for (li, &fi) in faces.iter().enumerate() {
                for &y in &mesh.faces[fi] {
                    if y != x {
                        if let Some(&lj) = by_other.get(&y) {
                            local.union(li, lj);
                        } else {
                            by_other.insert(y, li);
                        }
                    }
                }
            }
            let fans = (0..faces.len()).filter(|&i| local.find(i) == i).count();
            if fans > 1 {
                report.non_manifold_vertices.push(x);
            }
        }
    }
    Ok(report)
}

/// What [`clean`] does with edges shared by more than two triangles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NonManifoldPolicy {
    /// Keep all triangles; the edges are listed in the report (module docs).
    #[default]
    Keep,
    /// Fail with [`MeshError::NonManifoldEdge`] on the first such edge.
    Refuse,
}

/// Clean a mesh by the policy in the module documentation.
pub fn clean(mesh: &Mesh, non_manifold: NonManifoldPolicy) -> Result<CleanMesh, MeshError> {
    let input = check(mesh)?;
    if let (NonManifoldPolicy::Refuse, Some(e)) = (non_manifold, input.non_manifold_edges.first()) {
        return Err(MeshError::NonManifoldEdge {
            a: e.a,
            b: e.b,
            faces: e.faces.clone(),
        });
    }
    let mut drop_face = vec![false; mesh.faces.len()];
    for &f in input
        .repeated_index_faces
        .iter()
        .chain(&input.zero_area_faces)
        .chain(&input.duplicate_faces)
    {
        drop_face[f] = true;
    }
    let dropped = input.repeated_index_faces.len()
        + input.zero_area_faces.len()
        + input.duplicate_faces.len();
    if dropped == mesh.faces.len() {
        return Err(MeshError::NoTriangles {
            faces: mesh.faces.len(),
            dropped,
        });
    }
    let mut new_index = vec![usize::MAX; mesh.vertices.len()];
    let mut kept_vertices = Vec::with_capacity(mesh.vertices.len());
    let mut is_dropped = vec![false; mesh.vertices.len()];
    for &u in &input.unreferenced_vertices {
        is_dropped[u] = true;
    }
    for (old, &d) in is_dropped.iter().enumerate() {
        if !d {
            new_index[old] = kept_vertices.len();
            kept_vertices.push(old);
        }
    }
    let vertices = kept_vertices.iter().map(|&o| mesh.vertices[o]).collect();
    let faces = mesh
        .faces
        .iter()
        .zip(&drop_face)
        .filter(|(_, d)| !**d)
        .map(|(f, _)| [new_index[f[0]], new_index[f[1]], new_index[f[2]]])
        .collect();
    Ok(CleanMesh {
        mesh: Mesh { vertices, faces },
        kept_vertices,
        report: CleanReport {
            dropped_repeated_index: input.repeated_index_faces.clone(),
            dropped_zero_area: input.zero_area_faces.clone(),
            dropped_duplicates: input.duplicate_faces.clone(),
            dropped_vertices: input.unreferenced_vertices.clone(),
            input,
        },
    })
}

/// Total area of the mesh's triangles as the operators see them: degenerate and
/// duplicate triangles excluded (equals the LBO's total mass).
pub fn surface_area(mesh: &Mesh) -> Result<f64, MeshError> {
    Ok(check(mesh)?.area)
}

/// Scale the mesh about the origin by `scale = 1/sqrt(area)` so its surface area
/// becomes 1; returns the scaled mesh and `scale`. Eigenvalues of the LBO scale by
/// `1/scale²` (they are multiplied by the original area). Faces are unchanged.
pub fn normalize_to_unit_area(mesh: &Mesh) -> Result<(Mesh, f64), MeshError> {
    let area = surface_area(mesh)?;
    if !(area.is_finite() && area > 0.0) {
        return Err(MeshError::BadArea { area });
    }
    let scale = 1.0 / area.sqrt();
    let vertices = mesh
        .vertices
        .iter()
        .map(|p| [p[0] * scale, p[1] * scale, p[2] * scale])
        .collect();
    Ok((
        Mesh {
            vertices,
            faces: mesh.faces.clone(),
        },
        scale,
    ))
}

/// Why [`operator_mesh`] failed: which of its three steps, and the mesh error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatorMeshError {
    #[error("{0}")]
    Clean(MeshError),
    #[error("{0}")]
    Orient(MeshError),
    #[error("scaling to unit area: {0}")]
    UnitArea(MeshError),
}

/// The mesh every mesh operator of the pipeline is built on, and the one to display
/// with its per-vertex fields: [`clean`] by `non_manifold`, [`orient_outward`], then
/// (if `unit_area`) [`normalize_to_unit_area`]. Its vertices are the operator's rows,
/// in order, and its winding is outward, so curvature signs computed on it agree with
/// the pipeline's.
pub fn operator_mesh(
    mesh: &Mesh,
    non_manifold: NonManifoldPolicy,
    unit_area: bool,
) -> Result<Mesh, OperatorMeshError> {
    let clean = clean(mesh, non_manifold).map_err(OperatorMeshError::Clean)?;
    let (oriented, _, _) = orient_outward(&clean.mesh).map_err(OperatorMeshError::Orient)?;
    if !unit_area {
        return Ok(oriented);
    }
    normalize_to_unit_area(&oriented)
        .map(|(m, _)| m)
        .map_err(OperatorMeshError::UnitArea)
}

/// Make the winding of each connected component consistent (by a breadth-first
/// walk over shared edges, flipping faces that disagree with the face they were
/// reached from), then flip every closed component whose signed volume is negative
/// so its normals point outward. Returns the re-oriented mesh, the number of faces
/// flipped, and the number of edges whose orientation could not be made
/// consistent (non-zero for non-orientable surfaces such as a Möbius strip).
/// Degenerate faces are kept and flipped along with their neighbours' choice only
/// if reached; vertex positions are unchanged.
pub fn orient_outward(mesh: &Mesh) -> Result<(Mesh, usize, usize), MeshError> {
    validate(mesh)?;
    let nf = mesh.faces.len();
    let v = &mesh.vertices;
    let usable: Vec<bool> = mesh
        .faces
        .iter()
        .map(|&f| face_degeneracy(v, f).is_none())
        .collect();
    let mut edges: HashMap<(usize, usize), Vec<usize>> = HashMap::with_capacity(nf * 2);
    for (fi, f) in mesh.faces.iter().enumerate() {
        if !usable[fi] {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push(fi);
        }
    }
    let dir = |f: &[usize; 3], a: usize, b: usize| -> bool {
        // true if the face traverses a -> b.
        (0..3).any(|k| f[k] == a && f[(k + 1) % 3] == b)
    };
    let mut faces = mesh.faces.clone();
    let mut visited = vec![false; nf];
    let mut flipped = 0usize;
    let mut component_of = vec![usize::MAX; nf];
    let mut n_components = 0usize;
    let mut queue = std::collections::VecDeque::new();
    for start in 0..nf {
        if visited[start] || !usable[start] {
            continue;
        }
        visited[start] = true;
        component_of[start] = n_components;
        queue.push_back(start);
        while let Some(fi) = queue.pop_front() {
            let f = faces[fi];
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let Some(nb) = edges.get(&(a.min(b), a.max(b))) else {
                    continue;
                };
                if nb.len() != 2 {
                    continue;
                }
                let g = if nb[0] == fi { nb[1] } else { nb[0] };
                if visited[g] {
                    continue;
                }
                visited[g] = true;
                component_of[g] = n_components;
                // g must traverse b -> a.
                if dir(&faces[g], a, b) {
                    faces[g].swap(1, 2);
                    flipped += 1;
                }
                queue.push_back(g);
            }
        }
        n_components += 1;
    }
    // Outward: per closed component, positive signed volume.
    let mut volume = vec![0.0; n_components];
    let mut boundary = vec![false; n_components];
    for (fi, f) in faces.iter().enumerate() {
        if component_of[fi] == usize::MAX {
            continue;
        }
        volume[component_of[fi]] += dot(v[f[0]], cross(v[f[1]], v[f[2]]));
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            if edges
                .get(&(a.min(b), a.max(b)))
                .is_some_and(|e| e.len() == 1)
            {
                boundary[component_of[fi]] = true;
            }
        }
    }
    for (fi, f) in faces.iter_mut().enumerate() {
        let c = component_of[fi];
        if c != usize::MAX && !boundary[c] && volume[c] < 0.0 {
            f.swap(1, 2);
            flipped += 1;
        }
    }
    let inconsistent = edges
        .iter()
        .filter(|(key, nb)| {
            let (a, b) = **key;
            nb.len() == 2 && dir(&faces[nb[0]], a, b) == dir(&faces[nb[1]], a, b)
        })
        .count();
    Ok((
        Mesh {
            vertices: mesh.vertices.clone(),
            faces,
        },
        flipped,
        inconsistent,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::{cylinder, icosphere, torus};

    #[test]
    fn closed_sphere_is_clean() {
        let m = icosphere(2, 1.0).unwrap();
        let r = check(&m).unwrap();
        assert!(r.is_clean_closed_manifold(), "{r:?}");
        assert_eq!(r.components, 1);
        assert!(r.signed_volume > 0.0);
    }

    #[test]
    fn open_cylinder_has_two_boundary_loops() {
        let m = cylinder(1.0, 2.0, 12, 3, false).unwrap();
        let r = check(&m).unwrap();
        assert_eq!(r.boundary_edges, 24);
        assert_eq!(r.boundary_loops, 2);
        assert_eq!(r.components, 1);
        assert_eq!(r.inconsistent_orientation_edges, 0);
        let t = check(&torus(2.0, 1.0, 10, 6).unwrap()).unwrap();
        assert!(t.is_clean_closed_manifold());
    }

    #[test]
    fn orient_outward_repairs_flipped_faces() {
        let mut m = icosphere(1, 1.0).unwrap();
        for f in m.faces.iter_mut().step_by(3) {
            f.swap(0, 1);
        }
        assert!(check(&m).unwrap().inconsistent_orientation_edges > 0);
        // Also invert everything else: the result must still be outward.
        let (o, flipped, bad) = orient_outward(&m).unwrap();
        assert!(flipped > 0);
        assert_eq!(bad, 0);
        let r = check(&o).unwrap();
        assert_eq!(r.inconsistent_orientation_edges, 0);
        assert!(r.signed_volume > 0.0);
        let inverted = Mesh {
            vertices: o.vertices.clone(),
            faces: o.faces.iter().map(|&[a, b, c]| [a, c, b]).collect(),
        };
        let (o2, _, _) = orient_outward(&inverted).unwrap();
        assert!(check(&o2).unwrap().signed_volume > 0.0);
    }

    #[test]
    fn bowtie_vertex_is_non_manifold() {
        let m = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, -1.0, 0.0],
            ],
            faces: vec![[0, 1, 2], [0, 3, 4]],
        };
        let r = check(&m).unwrap();
        assert_eq!(r.non_manifold_vertices, vec![0]);
        assert_eq!(r.components, 2);
        assert_eq!(r.boundary_loops, 1); // the two triangles' loops touch at vertex 0
    }
}
