//! `shapeprint view`: the 3D viewer page for one shape (eigenfunctions, descriptors,
//! curvature, curvature shift, KLBO weight), for a quick look at a descriptor.

use anyhow::{Context, Result, bail};
use clap::Args;
use shapeprint::descriptor::shift::curvature_shift;
use shapeprint::descriptor::{DescriptorKind, DescriptorName, DescriptorParams, ShiftParams};
use shapeprint::experiment::retrieval::tagged;
use shapeprint::geometry::mesh_check::{self, NonManifoldPolicy};
use shapeprint::html::shapes::{DisplayShape, ShapeFields, fields_of, sample_labels, thumbnail};
use shapeprint::html::{Page, ShapeEntry, build as build_page};
use shapeprint::io_util::write_atomic;
use shapeprint::operator::OperatorKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// Write a self-contained HTML page (WebGL viewer, 2-D canvas fallback) showing one mesh
/// coloured by a per-vertex field: eigenfunctions φ₁.., descriptor samples, curvature
/// k₁ and H, the curvature shift S(x), and for the KLBO its weight C(x). Opens offline.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Mesh file (OFF, OBJ or PLY).
    #[arg(value_name = "SHAPE")]
    pub shape: PathBuf,
    #[arg(long, value_parser = super::kinds::mesh_operator(), default_value_t = OperatorKind::Lbo)]
    pub operator: OperatorKind,
    /// Descriptors to show (repeatable).
    #[arg(long, value_parser = super::kinds::descriptor(), default_values_t = [DescriptorName::Hks, DescriptorName::Wks])]
    pub descriptor: Vec<DescriptorName>,
    /// Number of eigenpairs (not the thesis's 300: a quick look; pass --k 300 for that).
    #[arg(long, default_value_t = 100)]
    pub k: usize,
    /// Eigenfunctions to show (φ₁ …).
    #[arg(long, default_value_t = 12)]
    pub eigenfunctions: usize,
    /// Descriptor samples (columns) to show per descriptor, evenly spaced.
    #[arg(long, default_value_t = 12)]
    pub samples: usize,
    /// Field the page opens with: a group (`eigenfunction`, `hks`, `wks`, `curvature`,
    /// `curvature shift`, `KLBO weight`), optionally `:INDEX` (0-based), e.g. `hks:5`.
    #[arg(long, value_name = "GROUP[:INDEX]")]
    pub field: Option<String>,
    /// Decimate to at most this many vertices for display.
    #[arg(long, default_value_t = 4000)]
    pub max_vertices: usize,
    /// Keep the file's scale (default: scale to unit surface area first).
    #[arg(long)]
    pub no_unit_area: bool,
    /// m of the curvature shift (thesis: 0.3 for SHREC'10).
    #[arg(long, default_value_t = 0.3)]
    pub shift_m: f64,
    /// Output file (.html).
    #[arg(long, value_name = "FILE.html")]
    pub out: PathBuf,
}

pub fn run(a: ViewArgs) -> Result<ExitCode> {
    let (mesh, op, spectrum) =
        super::describe::mesh_spectrum(&a.shape, a.operator, !a.no_unit_area, a.k)?;
    let n = op.operator.mass.len();
    // The operator's own mesh (cleaned, oriented outward, scaled like it), with the
    // operator stage's default non-manifold policy, as `mesh_operator` builds it.
    let shown = mesh_check::operator_mesh(&mesh, NonManifoldPolicy::default(), !a.no_unit_area)
        .with_context(|| format!("{}: the operator's mesh", a.shape.display()))?;
    if shown.vertices.len() != n {
        bail!(
            "internal: {} display vertices for an operator of {n} rows",
            shown.vertices.len()
        );
    }
    let shift = ShiftParams {
        m: a.shift_m,
        ..ShiftParams::default()
    };
    let mut descs = Vec::new();
    for d in &a.descriptor {
        let signature: DescriptorKind =
            tagged(d.name(), None).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut p = DescriptorParams::new(signature);
        p.shift = ShiftParams::disabled();
        let m = p
            .compute(&spectrum, Some(&op.k1), &op.operator.mass)
            .with_context(|| format!("{}: {}", a.shape.display(), d.name()))?;
        let labels = sample_labels(&p.signature, &spectrum, &op.operator.mass);
        descs.push((d.name().to_string(), m, labels));
    }
    let s = curvature_shift(&op.k1, &op.operator.mass, &shift)?;
    let h = shapeprint::geometry::curvature::curvatures(&shown)
        .ok()
        .map(|c| c.mean());
    let klbo_weight = (a.operator == OperatorKind::Klbo).then(|| {
        op.operator
            .mass
            .iter()
            .zip(&op.area)
            .map(|(m, a)| m / a)
            .collect()
    });
    let fields = fields_of(
        n,
        &ShapeFields {
            spectrum: Some((&spectrum.vectors, &spectrum.values)),
            eigenfunctions: a.eigenfunctions,
            descriptors: descs
                .iter()
                .map(|(k, m, l)| (k.clone(), m, l.clone()))
                .collect(),
            descriptor_columns: a.samples,
            k1: Some(&op.k1),
            mean_curvature: h,
            shift: Some(s),
            klbo_weight,
        },
    );
    let name = a
        .shape
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let display = DisplayShape::new(&name, &shown.vertices, &shown.faces, fields, a.max_vertices);
    let initial_field = match &a.field {
        None => None,
        Some(f) => {
            let (g, i) = match f.rsplit_once(':') {
                Some((g, i)) => (
                    g.to_string(),
                    i.parse::<usize>()
                        .with_context(|| format!("--field {f}: INDEX must be a number"))?,
                ),
                None => (f.clone(), 0),
            };
            if !display.fields.iter().any(|x| x.group == g) {
                let mut groups: Vec<&str> =
                    display.fields.iter().map(|x| x.group.as_str()).collect();
                groups.dedup();
                bail!("--field {f}: no field group {g:?}; this page has {groups:?}");
            }
            Some((g, i))
        }
    };
    let vertices = display.vertices.len();
    let page = Page {
        title: format!("{name} ({:?}, k = {})", a.operator, a.k),
        description: Some(format!(
            "{} vertices, {} triangles; shown with {} vertices. Descriptors without the curvature shift; the shift S(x) (m = {}) is its own field.",
            mesh.vertices.len(),
            mesh.faces.len(),
            vertices,
            a.shift_m
        )),
        shapes: vec![ShapeEntry {
            name: name.clone(),
            class: 0,
            thumbnail: thumbnail(&shown.vertices, &shown.faces, 96),
            mesh: Some(0),
        }],
        meshes: vec![display],
        initial_field,
        ..Page::default()
    };
    write_atomic(&a.out, build_page(&page).as_bytes())?;
    eprintln!(
        "{}: {n} vertices, {} eigenpairs → {}",
        a.shape.display(),
        spectrum.values.len(),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
