//! The tufted Laplacian (Sharp & Crane 2020, "A Laplacian for Nonmanifold Triangle
//! Meshes"): the cotangent Laplacian of the intrinsic Delaunay triangulation of the
//! mesh's tufted cover ([`crate::operator::intrinsic`]), with the lumped (barycentric)
//! mass, both halved back to the mesh's own area.
//!
//! Defined on any triangle soup: non-manifold edges and vertices, boundaries and
//! inconsistent winding need no special case (the cover is a closed, oriented manifold);
//! on a closed manifold mesh it equals the intrinsic Delaunay LBO with barycentric mass.
//! Every edge weight is ≥ 0, so W is an M-matrix. The mesh is cleaned first
//! ([`crate::geometry::mesh_check::clean`], non-manifold edges kept); its rows are the
//! cleaned mesh's vertices (`report.kept_vertices`). Not from the thesis.

use super::intrinsic::IntrinsicMesh;
use super::lbo::{
    LboOptions, LboReport, MassKind, OperatorError, assemble_intrinsic, assert_finite,
    check_options, report_of,
};
use crate::geometry::mesh_check::{self, NonManifoldPolicy};
use crate::operator::LaplaceOperator;
use crate::shape::Mesh;

/// Build the tufted Laplacian of `mesh`. Of `options`, `max_cotangent` and
/// `mollify_factor` are used; the mass is always barycentric and non-manifold edges are
/// always kept (the operator's purpose).
pub fn tufted(
    mesh: &Mesh,
    options: &LboOptions,
) -> Result<(LaplaceOperator, LboReport), OperatorError> {
    check_options(options)?;
    let clean = mesh_check::clean(mesh, NonManifoldPolicy::Keep)?;
    // The mollification of the input mesh (mean over its own edges), applied to the cover.
    let eps = IntrinsicMesh::from_mesh(&clean.mesh.vertices, &clean.mesh.faces)
        .mollify(options.mollify_factor);
    let mut cover = IntrinsicMesh::tufted_cover(&clean.mesh.vertices, &clean.mesh.faces);
    cover.lengthen(eps);
    let opts = LboOptions {
        mass: MassKind::Barycentric,
        non_manifold: NonManifoldPolicy::Keep,
        mollify_factor: 0.0,
        ..options.clone()
    };
    let mut asm = assemble_intrinsic(clean.mesh.vertices.len(), cover, &opts)?;
    if let Some(r) = asm.intrinsic.as_mut() {
        r.mollify_epsilon = eps;
    }
    assert_finite(&asm.operator)?;
    let report = report_of(&clean, &asm);
    Ok((asm.operator, report))
}
