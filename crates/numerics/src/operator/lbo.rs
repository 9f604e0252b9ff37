//! The cotangent Laplace–Beltrami operator of a triangle mesh (thesis §2.1,
//! eq. 2.2–2.5; Meyer et al. 2003).
//!
//! **Sign convention.** The thesis's W (eq. 2.3) has `+(cot α + cot β)/2` off the
//! diagonal and the negated row sum on it, i.e. it is negative semi-definite. We
//! store its negation, `W(i,j) = −(cot α_ij + cot β_ij)/2` for an edge (i, j) and
//! `W(i,i) = Σ_j (cot α_ij + cot β_ij)/2`, which is symmetric positive
//! semi-definite with rows summing to zero; the eigenproblem `W φ = λ A φ` then
//! has eigenvalues λ ≥ 0 (the same λ as the thesis's `−W φ = λ A φ`... with its sign
//! convention for Δ, eq. 2.1). On a boundary edge only one cotangent exists: this is
//! the natural (Neumann) boundary condition.
//!
//! **Mass.** `A(i,i)` is the mixed Voronoi area of Meyer et al. 2003 (Fig. 4): for a
//! non-obtuse triangle, the Voronoi region of each corner
//! `(|PR|² cot Q + |PQ|² cot R)/8`; for an obtuse triangle, half its area to the
//! obtuse corner and a quarter to each other corner. [`MassKind::Barycentric`]
//! gives a third of each triangle's area to each corner instead.
//!
//! **Degenerate input** (see [`crate::geometry::mesh_check::clean`]): zero-area and
//! repeated-index triangles and duplicate triangles are dropped, unreferenced
//! vertices are dropped (the operator is indexed by the remaining vertices,
//! `report.kept_vertices[new] = old`), non-manifold edges are kept (each
//! triangle adds its own PSD cotangent stiffness) and counted, or refused with an
//! error under `NonManifoldPolicy::Refuse`. A nearly degenerate triangle with a cotangent
//! beyond `±max_cotangent` has its three cotangents scaled down by a common factor in W,
//! so that its stiffness stays positive semi-definite (counted in the report; clamping
//! each cotangent alone would make a sliver's stiffness indefinite); the mass uses exact values,
//! which stay bounded because each cotangent is multiplied by the squared length
//! of the short edge opposite the small angle. Every entry of W is finite and every
//! mass entry is > 0. Several connected components give a block-diagonal W: the
//! multiplicity of λ = 0 equals `report.components`.

use crate::geometry::mesh_check::{self, CleanMesh, CleanReport, MeshError, NonManifoldPolicy};
use crate::geometry::vec3::{cross, dot, norm, sub};
use crate::operator::LaplaceOperator;
use crate::operator::intrinsic::{IntrinsicMesh, IntrinsicReport};
use crate::shape::Mesh;
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;

/// The lumped mass matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassKind {
    /// Mixed Voronoi area of Meyer et al. 2003 (the thesis's choice, §2.1).
    #[default]
    MixedVoronoi,
    /// One third of each incident triangle's area.
    Barycentric,
}

/// Options of the cotangent LBO.
#[derive(Debug, Clone, PartialEq)]
pub struct LboOptions {
    pub mass: MassKind,
    /// Cotangents in W are limited to `[-max_cotangent, max_cotangent]` (an angle
    /// below ~1/max_cotangent radians, or within that of π): a triangle with a larger
    /// one has all three cotangents scaled by `max_cotangent / max|cot|`, which keeps its
    /// stiffness positive semi-definite (see [`limit_cotangents`]). Not from the thesis:
    /// a safeguard of ours; the default 1e5 only touches angles below 1e-5 rad.
    pub max_cotangent: f64,
    /// Edges shared by more than two triangles: keep (default; reported in
    /// `report.non_manifold_edges`) or refuse with an error. See
    /// [`mesh_check`](crate::geometry::mesh_check). Not from the thesis.
    pub non_manifold: NonManifoldPolicy,
    /// Build W and the mass on the intrinsic Delaunay triangulation of the mesh (edge
    /// flips until every edge weight is ≥ 0; [`crate::operator::intrinsic`]) instead of
    /// on its own triangles. Not from the thesis; default false.
    pub intrinsic_delaunay: bool,
    /// With `intrinsic_delaunay`: the mollification margin, a fraction of the mean edge
    /// length ([`crate::operator::intrinsic::IntrinsicMesh::mollify`]; robust-laplacian's
    /// default 1e-5). 0 disables it.
    pub mollify_factor: f64,
}

impl Default for LboOptions {
    fn default() -> Self {
        LboOptions {
            mass: MassKind::MixedVoronoi,
            max_cotangent: 1e5,
            non_manifold: NonManifoldPolicy::Keep,
            intrinsic_delaunay: false,
            mollify_factor: 1e-5,
        }
    }
}

/// Errors of the mesh operators.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatorError {
    #[error(transparent)]
    Mesh(#[from] MeshError),
    #[error("option `{name}` is {value}, expected {expected}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("sparse matrix assembly failed: {0}")]
    Assembly(String),
}

/// What was found and done while building the operator.
#[derive(Debug, Clone, PartialEq)]
pub struct LboReport {
    /// Vertices and faces of the operator (after clean-up).
    pub vertices: usize,
    pub faces: usize,
    /// Connected components (the multiplicity of the eigenvalue 0).
    pub components: usize,
    pub boundary_edges: usize,
    pub boundary_loops: usize,
    /// Edges shared by more than two faces (kept under `NonManifoldPolicy::Keep`).
    pub non_manifold_edges: usize,
    /// Faces dropped by the clean-up (degenerate or duplicate).
    pub dropped_faces: usize,
    /// `kept_vertices[new] = old`: input index of each operator row.
    pub kept_vertices: Vec<usize>,
    /// Cotangents beyond ±max_cotangent (their triangles' cotangents were scaled down
    /// together, [`LboOptions::max_cotangent`]).
    pub clamped_cotangents: usize,
    /// Triangles with an obtuse angle (where the mixed area departs from Voronoi).
    pub obtuse_faces: usize,
    /// Edges with a negative weight in W's off-diagonal sense (cot α + cot β < 0:
    /// W is then not an M-matrix, but still positive semi-definite).
    pub negative_weight_edges: usize,
    /// Total mass Σ A(i,i) (= surface area for both mass kinds).
    pub total_mass: f64,
    /// The intrinsic triangulation's flips and mollification (with `intrinsic_delaunay`,
    /// and for the tufted Laplacian).
    pub intrinsic: Option<IntrinsicReport>,
    /// The clean-up's full report (input diagnostics, dropped faces and vertices).
    pub clean: CleanReport,
}

pub(crate) struct Assembly {
    pub operator: LaplaceOperator,
    pub clamped_cotangents: usize,
    pub obtuse_faces: usize,
    pub negative_weight_edges: usize,
    pub intrinsic: Option<IntrinsicReport>,
}

struct FaceTerms {
    /// Cotangent at each corner (limited by [`limit_cotangents`]).
    cot: [f64; 3],
    clamped: u8,
    /// Mass contribution of each corner.
    mass: [f64; 3],
    obtuse: bool,
}

/// Limit a triangle's cotangents to `±max_cot` while keeping its stiffness positive
/// semi-definite: all three are scaled by the same factor `max_cot / max|cot|`.
///
/// The triangle's 3 × 3 cotangent stiffness is PSD iff `cot₀cot₁ + cot₁cot₂ + cot₂cot₀ ≥ 0`
/// (and their sum is ≥ 0); for a real triangle that pairwise sum is exactly 1. Clamping
/// each cotangent on its own breaks it on a sliver (an angle near π beside two near 0:
/// (+L, +L, −L) gives −L²), which made W indefinite. A common factor s keeps the pairwise
/// sum at s² > 0: the element keeps its null space (constants) and the direction of its one
/// stiff mode, only its stiffness is capped. Returns the cotangents and how many exceeded
/// the limit.
fn limit_cotangents(raw: [f64; 3], max_cot: f64) -> ([f64; 3], u8) {
    let over = raw.iter().filter(|c| c.abs() > max_cot).count() as u8;
    if over == 0 {
        return (raw, 0);
    }
    let largest = raw.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let s = max_cot / largest;
    ([raw[0] * s, raw[1] * s, raw[2] * s], over)
}

fn face_terms(p: [[f64; 3]; 3], kind: MassKind, max_cot: f64) -> FaceTerms {
    let e = [sub(p[2], p[1]), sub(p[0], p[2]), sub(p[1], p[0])];
    let da = norm(cross(e[2], sub(p[2], p[0])));
    // cot at corner k = <u, v>/|u × v| with u, v the edges leaving corner k.
    let d = [
        -dot(e[2], e[1]), // corner 0: (p1-p0)·(p2-p0)
        -dot(e[0], e[2]), // corner 1: (p2-p1)·(p0-p1)
        -dot(e[1], e[0]), // corner 2: (p0-p2)·(p1-p2)
    ];
    let raw = [d[0] / da, d[1] / da, d[2] / da];
    let l2 = [dot(e[0], e[0]), dot(e[1], e[1]), dot(e[2], e[2])];
    terms_from(raw, l2, 0.5 * da, kind, max_cot)
}

/// A face's terms from its exact cotangents `raw` (> 0 area, so their signs are those of
/// the angles' cosines), squared side lengths (opposite each corner) and area.
fn terms_from(raw: [f64; 3], l2: [f64; 3], area: f64, kind: MassKind, max_cot: f64) -> FaceTerms {
    let (cot, clamped) = limit_cotangents(raw, max_cot);
    let obtuse = raw.iter().any(|&x| x < 0.0);
    let mass = match kind {
        MassKind::Barycentric => [area / 3.0; 3],
        MassKind::MixedVoronoi => {
            if let Some(k) = (0..3).find(|&k| raw[k] < 0.0) {
                let mut m = [area / 4.0; 3];
                m[k] = area / 2.0;
                m
            } else {
                // corner 0: edges p0p1 (l2, opposite 2) and p0p2 (l1, opposite 1).
                [
                    (l2[2] * raw[2] + l2[1] * raw[1]) / 8.0,
                    (l2[0] * raw[0] + l2[2] * raw[2]) / 8.0,
                    (l2[1] * raw[1] + l2[0] * raw[0]) / 8.0,
                ]
            }
        }
    };
    FaceTerms {
        cot,
        clamped,
        mass,
        obtuse,
    }
}

/// Assemble W and A of a mesh that has passed [`mesh_check::clean`]: the cotangents of
/// its own triangles, or with `options.intrinsic_delaunay` those of its intrinsic
/// Delaunay triangulation.
pub(crate) fn assemble(mesh: &Mesh, options: &LboOptions) -> Result<Assembly, OperatorError> {
    if options.intrinsic_delaunay {
        let tri = IntrinsicMesh::from_mesh(&mesh.vertices, &mesh.faces);
        return assemble_intrinsic(mesh.vertices.len(), tri, options);
    }
    let v = &mesh.vertices;
    let kind = options.mass;
    let max_cot = options.max_cotangent;
    // Per-face work in parallel; the collected order is the face order, and every
    // reduction below runs sequentially in that order, so the result does not
    // depend on the number of threads.
    let terms: Vec<FaceTerms> = mesh
        .faces
        .par_iter()
        .with_min_len(4096)
        .map(|&[a, b, c]| face_terms([v[a], v[b], v[c]], kind, max_cot))
        .collect();
    assemble_terms(v.len(), &mesh.faces, &terms, None)
}

/// Mollify and flip `tri` to intrinsic Delaunay, then assemble its cotangent operator
/// (faces weighted as the triangulation says: ½ on a tufted cover).
pub(crate) fn assemble_intrinsic(
    n: usize,
    mut tri: IntrinsicMesh,
    options: &LboOptions,
) -> Result<Assembly, OperatorError> {
    let eps = tri.mollify(options.mollify_factor);
    let mut report = tri.flip_to_delaunay();
    report.mollify_epsilon = eps;
    let faces = tri.cotangent_terms();
    let corners: Vec<[usize; 3]> = faces.iter().map(|f| f.corners).collect();
    let terms: Vec<FaceTerms> = faces
        .iter()
        .map(|f| {
            let full_area = f.area / f.weight;
            let mut t = terms_from(f.cot, f.l2, full_area, options.mass, options.max_cotangent);
            if f.weight != 1.0 {
                t.cot.iter_mut().for_each(|c| *c *= f.weight);
                t.mass.iter_mut().for_each(|m| *m *= f.weight);
            }
            t
        })
        .collect();
    assemble_terms(n, &corners, &terms, Some(report))
}

/// Sum the faces' stiffness and mass terms into W and A (sequentially, in face order).
/// Sides joining a vertex to itself (possible in an intrinsic triangulation) add nothing.
fn assemble_terms(
    n: usize,
    faces: &[[usize; 3]],
    terms: &[FaceTerms],
    intrinsic: Option<IntrinsicReport>,
) -> Result<Assembly, OperatorError> {
    let mut diag = vec![0.0; n];
    let mut mass = vec![0.0; n];
    let mut triplets: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(6 * faces.len() + n);
    let mut clamped_cotangents = 0usize;
    let mut obtuse_faces = 0usize;
    for (f, t) in faces.iter().zip(terms) {
        clamped_cotangents += t.clamped as usize;
        obtuse_faces += t.obtuse as usize;
        for k in 0..3 {
            mass[f[k]] += t.mass[k];
            let (i, j) = (f[(k + 1) % 3], f[(k + 2) % 3]);
            if i == j {
                continue;
            }
            let w = 0.5 * t.cot[k];
            triplets.push(Triplet::new(i, j, -w));
            triplets.push(Triplet::new(j, i, -w));
            diag[i] += w;
            diag[j] += w;
        }
    }
    for (i, &d) in diag.iter().enumerate() {
        triplets.push(Triplet::new(i, i, d));
    }
    let stiffness = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| OperatorError::Assembly(format!("{e:?}")))?;
    // Count edges whose summed weight is negative (off-diagonal entry > 0).
    let mut negative_weight_edges = 0usize;
    let sym = stiffness.symbolic();
    for j in 0..n {
        for (&i, &x) in sym
            .row_idx_of_col_raw(j)
            .iter()
            .zip(stiffness.val_of_col(j))
        {
            if i < j && x > 0.0 {
                negative_weight_edges += 1;
            }
        }
    }
    Ok(Assembly {
        operator: LaplaceOperator { stiffness, mass },
        clamped_cotangents,
        obtuse_faces,
        negative_weight_edges,
        intrinsic,
    })
}

pub(crate) fn check_options(options: &LboOptions) -> Result<(), OperatorError> {
    if !(options.max_cotangent.is_finite() && options.max_cotangent > 0.0) {
        return Err(OperatorError::InvalidOption {
            name: "max_cotangent",
            value: options.max_cotangent,
            expected: "finite and > 0",
        });
    }
    if !(options.mollify_factor.is_finite() && options.mollify_factor >= 0.0) {
        return Err(OperatorError::InvalidOption {
            name: "mollify_factor",
            value: options.mollify_factor,
            expected: "finite and >= 0",
        });
    }
    Ok(())
}

pub(crate) fn report_of(clean: &CleanMesh, asm: &Assembly) -> LboReport {
    let input = &clean.report.input;
    LboReport {
        vertices: clean.mesh.vertices.len(),
        faces: clean.mesh.faces.len(),
        components: input.components,
        boundary_edges: input.boundary_edges,
        boundary_loops: input.boundary_loops,
        non_manifold_edges: input.non_manifold_edges.len(),
        dropped_faces: clean.report.dropped_faces(),
        kept_vertices: clean.kept_vertices.clone(),
        clamped_cotangents: asm.clamped_cotangents,
        obtuse_faces: asm.obtuse_faces,
        negative_weight_edges: asm.negative_weight_edges,
        total_mass: asm.operator.mass.iter().sum(),
        intrinsic: asm.intrinsic.clone(),
        clean: clean.report.clone(),
    }
}

/// Check an operator's entries (guards against a bug, never expected to fire).
pub(crate) fn assert_finite(op: &LaplaceOperator) -> Result<(), OperatorError> {
    if let Some((i, m)) = op
        .mass
        .iter()
        .enumerate()
        .find(|(_, m)| !(m.is_finite() && **m > 0.0))
    {
        return Err(OperatorError::Assembly(format!("mass entry {i} is {m}")));
    }
    if let Some(x) = op.stiffness.val().iter().find(|x| !x.is_finite()) {
        return Err(OperatorError::Assembly(format!(
            "non-finite stiffness entry {x}"
        )));
    }
    Ok(())
}

/// Build the cotangent LBO of `mesh`: clean it (module docs), then assemble the
/// stiffness W and lumped mass A. Rows of the operator are the mesh's vertices
/// that survive the clean-up (`report.kept_vertices`).
pub fn lbo(
    mesh: &Mesh,
    options: &LboOptions,
) -> Result<(LaplaceOperator, LboReport), OperatorError> {
    check_options(options)?;
    let clean = mesh_check::clean(mesh, options.non_manifold)?;
    let asm = assemble(&clean.mesh, options)?;
    assert_finite(&asm.operator)?;
    let report = report_of(&clean, &asm);
    Ok((asm.operator, report))
}

/// As [`lbo`], also returning the cleaned mesh the operator is defined on (the
/// vertex order of its rows), for stages that need per-vertex geometry.
pub fn lbo_with_mesh(
    mesh: &Mesh,
    options: &LboOptions,
) -> Result<(LaplaceOperator, LboReport, Mesh), OperatorError> {
    check_options(options)?;
    let clean = mesh_check::clean(mesh, options.non_manifold)?;
    let asm = assemble(&clean.mesh, options)?;
    assert_finite(&asm.operator)?;
    let report = report_of(&clean, &asm);
    Ok((asm.operator, report, clean.mesh))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Smallest over largest non-zero eigenvalue of a triangle's cotangent stiffness: with
    /// edge weights w = cot/2 the two are Σw ∓ √((Σw)² − 3(w₀w₁ + w₁w₂ + w₂w₀)).
    fn element_eigen_ratio(c: [f64; 3]) -> f64 {
        let w = c.map(|x| 0.5 * x);
        let sum = w[0] + w[1] + w[2];
        let pair = w[0] * w[1] + w[1] * w[2] + w[2] * w[0];
        let root = (sum * sum - 3.0 * pair).sqrt();
        (sum - root) / (sum + root)
    }

    #[test]
    fn limited_sliver_cotangents_keep_the_element_semi_definite() {
        // Angles 1e-9, 2e-9 and π − 3e-9: cotangents ≈ (1e9, 5e8, −3.3e8).
        let raw = [
            1.0 / 1e-9f64.tan(),
            1.0 / 2e-9f64.tan(),
            -1.0 / 3e-9f64.tan(),
        ];
        let (c, over) = limit_cotangents(raw, 1e5);
        assert_eq!(over, 3);
        assert!((c[0] - 1e5).abs() < 1e-9);
        assert!((c[1] / c[0] - raw[1] / raw[0]).abs() < 1e-15);
        // The element stays PSD up to round-off (its exact pairwise sum is 1 > 0) ...
        let r = element_eigen_ratio(c);
        assert!(r >= -1e-12, "{r}");
        // ... while clamping each one alone, (1e5, 1e5, −1e5), is indefinite.
        let naive = raw.map(|x: f64| x.clamp(-1e5, 1e5));
        let r = element_eigen_ratio(naive);
        assert!(r < -0.1, "{r}");
        // Below the limit nothing changes (bit for bit).
        let ok = [0.5, 0.25, 1.0];
        assert_eq!(limit_cotangents(ok, 1e5), (ok, 0));
    }

    #[test]
    fn right_triangle_mixed_area_and_weights() {
        // Right angle at vertex 0: cot0 = 0, cot1 = cot2 = 1 (isosceles).
        let m = Mesh {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            faces: vec![[0, 1, 2]],
        };
        let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
        let w = op.stiffness.to_dense();
        assert!((w[(1, 2)] - 0.0).abs() < 1e-15);
        assert!((w[(0, 1)] + 0.5).abs() < 1e-15);
        assert!((w[(0, 0)] - 1.0).abs() < 1e-15);
        // Non-obtuse: Voronoi areas 1/4 (right corner), 1/8, 1/8.
        assert!((op.mass[0] - 0.25).abs() < 1e-15);
        assert!((op.mass[1] - 0.125).abs() < 1e-15);
        assert_eq!(rep.boundary_edges, 3);
        assert_eq!(rep.components, 1);
    }
}
