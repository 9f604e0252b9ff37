//! `shapeprint describe`: one shape's per-vertex descriptor matrix, for checking or
//! plotting outside shapeprint.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use shapeprint::descriptor::{Descriptor, DescriptorKind, DescriptorParams, ShiftParams};
use shapeprint::eval::matrix::npy_f64;
use shapeprint::experiment::retrieval::operator::{OperatorKind, OperatorParams, build};
use shapeprint::experiment::retrieval::tagged;
use shapeprint::io_util::write_atomic;
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::{EigenOptions, smallest_eigenpairs};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OperatorArg {
    /// Cotangent LBO with the mixed Voronoi mass (thesis 2.1).
    Lbo,
    /// Kinetic LBO (thesis ch. 5).
    Klbo,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DescriptorArg {
    Shapedna,
    Gps,
    Hks,
    Sihks,
    Wks,
    Iwks,
}

/// Compute one shape's descriptor matrix (T×D: one row per vertex of the cleaned mesh,
/// one column per time / energy / frequency; ShapeDNA: one row).
///
/// The mesh is cleaned, oriented outward and, unless --no-unit-area, scaled to unit
/// surface area; then the smallest --k eigenpairs of its operator give the descriptor.
/// With --no-shift and no --set the values are the plain formulas (HKS(x,t) = Σᵢ
/// e^(−λᵢt) φᵢ(x)² with M-orthonormal φᵢ; WKS as Aubry et al.'s code defines it).
/// Output: CSV (`{:.9e}`, no header) or, for a `.npy` name, float64 NumPy.
#[derive(Debug, Args)]
pub struct DescribeArgs {
    /// Mesh file (OFF, OBJ or PLY).
    #[arg(value_name = "SHAPE")]
    pub shape: PathBuf,
    #[arg(long, value_enum, default_value_t = OperatorArg::Lbo)]
    pub operator: OperatorArg,
    #[arg(long, value_enum)]
    pub descriptor: DescriptorArg,
    /// Number of eigenpairs (the thesis uses 300 on meshes).
    #[arg(long, default_value_t = 300)]
    pub k: usize,
    /// Keep the file's scale (default: scale to unit surface area first).
    #[arg(long)]
    pub no_unit_area: bool,
    /// No curvature shift (default: S(x) = m·C(x)/mean C, m = --shift-m; eq. 4.1).
    #[arg(long)]
    pub no_shift: bool,
    /// m of the curvature shift.
    #[arg(long, default_value_t = 0.3)]
    pub shift_m: f64,
    /// Log-normalise the descriptor (thesis 7.3).
    #[arg(long)]
    pub log_normalize: bool,
    /// A descriptor option as KEY=VALUE (TOML value), e.g. `--set variance=2.5`,
    /// `--set samples=50`; see docs/descriptors.md for each descriptor's keys.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output file: `.csv` or `.npy`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// `mesh_operator`, then its `k` smallest eigenpairs (default solver options); errors
/// name the shape.
pub fn mesh_spectrum(
    shape: &std::path::Path,
    operator: OperatorArg,
    unit_area: bool,
    k: usize,
) -> Result<(
    shapeprint::shape::Mesh,
    shapeprint::experiment::retrieval::operator::OperatorValue,
    shapeprint::spectrum::Spectrum,
)> {
    let (mesh, op) = mesh_operator(shape, operator, unit_area, k)?;
    let (spectrum, _) = smallest_eigenpairs(
        &op.operator.stiffness,
        &op.operator.mass,
        k,
        &EigenOptions::default(),
    )
    .with_context(|| format!("{}: eigensolver", shape.display()))?;
    Ok((mesh, op, spectrum))
}

/// Read a mesh and build its LBO or KLBO (with the operator stage's defaults), checking
/// that `k` eigenpairs exist. Shared by `describe` and `view`.
pub fn mesh_operator(
    shape: &std::path::Path,
    operator: OperatorArg,
    unit_area: bool,
    k: usize,
) -> Result<(
    shapeprint::shape::Mesh,
    shapeprint::experiment::retrieval::operator::OperatorValue,
)> {
    let mesh = match read_shape(shape)? {
        Shape::Mesh(m) => m,
        Shape::Cloud(_) => bail!(
            "{}: is a point cloud (no faces); --operator {:?} needs a triangle mesh",
            shape.display(),
            operator
        ),
    };
    let op_params = OperatorParams {
        kind: match operator {
            OperatorArg::Lbo => OperatorKind::Lbo,
            OperatorArg::Klbo => OperatorKind::Klbo,
        },
        unit_area,
        klbo: match operator {
            OperatorArg::Lbo => None,
            OperatorArg::Klbo => Some(Default::default()),
        },
        ..OperatorParams::default()
    };
    let op = build(&mesh, &op_params)
        .map_err(|e| anyhow::anyhow!("{}: building the operator: {e}", shape.display()))?;
    let n = op.operator.mass.len();
    if k < 2 || k > n {
        bail!(
            "--k {k} is out of range: the operator of {} has {n} rows (expected 2..={n})",
            shape.display()
        );
    }
    Ok((mesh, op))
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
    let kind = match a.descriptor {
        DescriptorArg::Shapedna => "shapedna",
        DescriptorArg::Gps => "gps",
        DescriptorArg::Hks => "hks",
        DescriptorArg::Sihks => "sihks",
        DescriptorArg::Wks => "wks",
        DescriptorArg::Iwks => "iwks",
    };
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

    let (_, op, spectrum) = mesh_spectrum(&a.shape, a.operator, !a.no_unit_area, a.k)?;
    let d = params
        .compute(&spectrum, Some(&op.k1), &op.operator.mass)
        .with_context(|| format!("{}: {}", a.shape.display(), params.signature.name()))?;
    let (rows, cols) = (d.nrows(), d.ncols());
    let is_npy = a
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    let bytes = if is_npy {
        let mut row_major = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                row_major.push(d[(i, j)]);
            }
        }
        npy_f64(rows, cols, &row_major)
    } else {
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
    };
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
