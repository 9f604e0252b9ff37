//! `shapeprint describe`: one shape's per-vertex descriptor matrix, for checking or
//! plotting outside shapeprint.

use anyhow::{Context, Result, bail};
use clap::Args;
use shapeprint::descriptor::{
    Descriptor, DescriptorKind, DescriptorName, DescriptorParams, ShiftParams,
};
use shapeprint::eval::matrix::npy_f64;
use shapeprint::experiment::retrieval::operator::{
    OperatorKind, OperatorParams, OperatorValue, build, build_on_points,
};
use shapeprint::experiment::retrieval::tagged;
use shapeprint::io_util::write_atomic;
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::{EigenOptions, Spectrum, smallest_eigenpairs};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Compute one shape's descriptor matrix (T×D: one row per vertex of the cleaned mesh or
/// per point of the cloud, one column per time / energy / frequency; ShapeDNA: one row).
///
/// A mesh (lbo, klbo) is cleaned, oriented outward and, unless --no-unit-area, scaled to
/// unit surface area; a point-cloud operator (gl, wgl, mflo, pcdl, pbmht; on a mesh: its
/// vertices) is built on the points as in the file, with k₁ from the cloud's local
/// quadric fit, exactly as the retrieval pipeline's operator stage builds it. Then the
/// smallest --k eigenpairs give the descriptor, through the pipeline's descriptor stage
/// (unit total mass, signature, curvature shift, log normalisation).
/// With --no-shift and no --set the values are the plain formulas (HKS(x,t) = Σᵢ
/// e^(−λᵢt) φᵢ(x)² with M-orthonormal φᵢ; WKS as Aubry et al.'s code defines it).
/// Output: CSV (`{:.9e}`, no header) or, for a `.npy` name, float64 NumPy.
#[derive(Debug, Args)]
pub struct DescribeArgs {
    /// Mesh or point-cloud file (OFF, OBJ or PLY; a vertex-only OFF is a cloud).
    #[arg(value_name = "SHAPE")]
    pub shape: PathBuf,
    /// Laplace operator [default: lbo for a mesh, mflo for a point cloud].
    #[arg(long, value_parser = super::kinds::any_operator())]
    pub operator: Option<OperatorKind>,
    #[arg(long, value_parser = super::kinds::descriptor())]
    pub descriptor: DescriptorName,
    /// Number of eigenpairs [default: 300 on meshes, 100 with a point-cloud operator, as
    /// in the thesis].
    #[arg(long)]
    pub k: Option<usize>,
    /// k of the symmetrised kNN graph of the point-cloud operators and of their
    /// curvature fit (thesis 7.2).
    #[arg(long, default_value_t = 15)]
    pub neighbours: usize,
    /// Keep the file's scale (default: scale to unit surface area first).
    #[arg(long)]
    pub no_unit_area: bool,
    /// No curvature shift (default: S(x) = m·C(x)/mean C, m = --shift-m; eq. 4.1).
    #[arg(long)]
    pub no_shift: bool,
    /// m of the curvature shift.
    #[arg(long, default_value_t = 0.3)]
    pub shift_m: f64,
    /// Log-normalise the descriptor (thesis 7.3; the descriptor stage's default method).
    #[arg(long)]
    pub log_normalize: bool,
    /// Also write the per-vertex maximum principal curvature k₁ behind the shift
    /// (n × 1 float64 `.npy`).
    #[arg(long, value_name = "FILE.npy")]
    pub curvature_out: Option<PathBuf>,
    /// A descriptor option as KEY=VALUE (TOML value), e.g. `--set variance=2.5`,
    /// `--set samples=50`; see docs/descriptors.md for each descriptor's keys.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output file: `.csv` or `.npy`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// A mesh read from `shape`, its LBO or KLBO (with the operator stage's defaults) and
/// its `k` smallest eigenpairs (default solver options); errors name the shape. Shared
/// by `describe`, `figure` and `view`.
pub fn mesh_spectrum(
    shape: &std::path::Path,
    operator: OperatorKind,
    unit_area: bool,
    k: usize,
) -> Result<(
    shapeprint::shape::Mesh,
    shapeprint::experiment::retrieval::operator::OperatorValue,
    shapeprint::spectrum::Spectrum,
)> {
    let mesh = read_mesh(shape, operator)?;
    let op = mesh_operator(shape, &mesh, operator, unit_area, k)?;
    let (spectrum, _) = smallest_eigenpairs(
        &op.operator.stiffness,
        &op.operator.mass,
        k,
        &EigenOptions::default(),
    )
    .with_context(|| format!("{}: eigensolver", shape.display()))?;
    Ok((mesh, op, spectrum))
}

/// The triangle mesh in `shape`; a point cloud is refused for the mesh `operator`.
fn read_mesh(shape: &std::path::Path, operator: OperatorKind) -> Result<shapeprint::shape::Mesh> {
    match read_shape(shape)? {
        Shape::Mesh(m) => Ok(m),
        Shape::Cloud(_) => bail!(
            "{}: is a point cloud (no faces); --operator {:?} needs a triangle mesh",
            shape.display(),
            operator
        ),
    }
}

/// The mesh `operator` on `mesh` (read from `shape`), checking that `k` eigenpairs exist.
fn mesh_operator(
    shape: &std::path::Path,
    mesh: &shapeprint::shape::Mesh,
    operator: OperatorKind,
    unit_area: bool,
    k: usize,
) -> Result<shapeprint::experiment::retrieval::operator::OperatorValue> {
    if operator.on_points() {
        bail!("internal: --operator {operator} is not a mesh operator");
    }
    let op_params = OperatorParams {
        kind: operator,
        unit_area,
        klbo: (operator == OperatorKind::Klbo).then(Default::default),
        ..OperatorParams::default()
    };
    let op = build(mesh, &op_params)
        .map_err(|e| anyhow::anyhow!("{}: building the operator: {e}", shape.display()))?;
    let n = op.operator.mass.len();
    if k < 2 || k > n {
        bail!(
            "--k {k} is out of range: the operator of {} has {n} rows (expected 2..={n})",
            shape.display()
        );
    }
    Ok(op)
}

/// A point-cloud operator built on `points` as the pipeline's operator stage builds it
/// (k₁ from the local quadric fit), and its `k` smallest eigenpairs (default solver
/// options); errors name `shape` and `label`.
pub fn cloud_spectrum(
    shape: &std::path::Path,
    points: &[[f64; 3]],
    params: &OperatorParams,
    label: &str,
    k: usize,
) -> Result<(OperatorValue, Spectrum)> {
    let op = build_on_points(points, params)
        .map_err(|e| anyhow::anyhow!("{}: building the {label}: {e}", shape.display()))?;
    let n = op.operator.mass.len();
    if k < 2 || k > n {
        bail!(
            "--k {k} is out of range: the {label} of {} has {n} rows (expected 2..={n})",
            shape.display()
        );
    }
    let (spectrum, _) = smallest_eigenpairs(
        &op.operator.stiffness,
        &op.operator.mass,
        k,
        &EigenOptions::default(),
    )
    .with_context(|| format!("{}: eigensolver", shape.display()))?;
    Ok((op, spectrum))
}

/// The operator and spectrum `describe` uses: a mesh operator by [`mesh_spectrum`], a
/// point-cloud operator by [`cloud_spectrum`] on the cloud (or the mesh's vertices).
fn describe_spectrum(a: &DescribeArgs) -> Result<(OperatorValue, Spectrum)> {
    let shape = read_shape(&a.shape)?;
    let is_cloud = matches!(shape, Shape::Cloud(_));
    let kind = a.operator.unwrap_or(if is_cloud {
        OperatorKind::Mflo
    } else {
        OperatorKind::Lbo
    });
    if !kind.on_points() {
        drop(shape);
        let k = a.k.unwrap_or(300);
        let (_, op, spectrum) = mesh_spectrum(&a.shape, kind, !a.no_unit_area, k)?;
        return Ok((op, spectrum));
    }
    let points = match &shape {
        Shape::Mesh(m) => &m.vertices[..],
        Shape::Cloud(c) => &c.points[..],
    };
    let params = OperatorParams::cloud(kind, a.neighbours)?;
    cloud_spectrum(
        &a.shape,
        points,
        &params,
        &format!("{kind:?}"),
        a.k.unwrap_or(100),
    )
}

/// A float64 `.npy` of `d` (row-major) or its CSV (`{:.9e}`, no header).
fn matrix_bytes(d: &faer::Mat<f64>, npy: bool) -> Vec<u8> {
    let (rows, cols) = (d.nrows(), d.ncols());
    if npy {
        let mut row_major = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                row_major.push(d[(i, j)]);
            }
        }
        return npy_f64(rows, cols, &row_major);
    }
    let mut s = String::with_capacity(rows * cols * 17);
    for i in 0..rows {
        for j in 0..cols {
            if j > 0 {
                s.push(',');
            }
            let _ = write!(s, "{:.9e}", d[(i, j)]);
        }
        s.push('\n');
    }
    s.into_bytes()
}

fn options(set: &[String]) -> Result<serde_json::Value> {
    let mut m = serde_json::Map::new();
    for s in set {
        let Some((k, v)) = s.split_once('=') else {
            bail!("--set {s}: expected KEY=VALUE");
        };
        let k = k.trim();
        let parsed: toml::Table = toml::from_str(&format!("v = {}", v.trim()))
            .with_context(|| format!("--set {s}: the value is not a TOML value"))?;
        let value = parsed
            .get("v")
            .cloned()
            .context("internal: parsed value missing")?;
        m.insert(k.to_string(), serde_json::to_value(value)?);
    }
    Ok(serde_json::Value::Object(m))
}

pub fn run(a: DescribeArgs) -> Result<ExitCode> {
    let kind = a.descriptor.name();
    let signature: DescriptorKind =
        tagged(kind, Some(options(&a.set)?)).map_err(|e| anyhow::anyhow!("--set: {e}"))?;
    let mut params = DescriptorParams::new(signature);
    params.shift = if a.no_shift {
        ShiftParams::disabled()
    } else {
        ShiftParams {
            m: a.shift_m,
            ..ShiftParams::default()
        }
    };
    params.log_normalization.enabled = a.log_normalize;
    params.validate()?;

    let (op, spectrum) = describe_spectrum(&a)?;
    let d = params
        .compute(&spectrum, Some(&op.k1), &op.operator.mass)
        .with_context(|| format!("{}: {}", a.shape.display(), params.signature.name()))?;
    let (rows, cols) = (d.nrows(), d.ncols());
    let is_npy = a
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    let bytes = matrix_bytes(&d, is_npy);
    if let Some(path) = &a.curvature_out {
        write_atomic(path, &npy_f64(op.k1.len(), 1, &op.k1))?;
    }
    write_atomic(&a.out, &bytes)?;
    eprintln!(
        "{}: {} {rows}×{cols} from {} eigenpairs (λ₂ = {:.6e}, λ_k = {:.6e}) → {}",
        a.shape.display(),
        params.signature.name(),
        spectrum.values.len(),
        spectrum.values.get(1).copied().unwrap_or(f64::NAN),
        spectrum.values.last().copied().unwrap_or(f64::NAN),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
