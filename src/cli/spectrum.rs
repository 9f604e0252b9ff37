//! `shapeprint spectrum`: the smallest eigenpairs of one shape's Laplace operator.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use shapeprint::eval::matrix::npy_f64;
use shapeprint::geometry::mesh_check::normalize_to_unit_area;
use shapeprint::io_util::write_atomic;
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::klbo::{KlboOptions, klbo};
use shapeprint::operator::lbo::{LboOptions, lbo};
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::{EigenInfo, EigenOptions, smallest_eigenpairs};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Laplace operators on triangle meshes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OperatorArg {
    /// Cotangent Laplace–Beltrami operator with the mixed Voronoi mass (thesis 2.1).
    Lbo,
    /// Kinetic LBO: W φ = λ A K φ, K = diag(max(ε, H)) (thesis ch. 5).
    Klbo,
}

/// Compute the smallest eigenpairs W φ = λ M φ of a shape's Laplace operator.
///
/// Writes one eigenvalue per line (`{:.17e}`, ascending) to --eigenvalues-out and,
/// if asked, the M-orthonormal eigenvectors as an n × k float64 `.npy` (row i =
/// vertex i of the cleaned mesh) to --vectors-out. A summary of the operator, the
/// solver's phases and their times goes to stderr.
#[derive(Debug, Args)]
pub struct SpectrumArgs {
    /// Mesh file (OFF, OBJ or PLY).
    #[arg(value_name = "SHAPE")]
    pub shape: PathBuf,
    /// Laplace operator.
    #[arg(long, value_enum, default_value_t = OperatorArg::Lbo)]
    pub operator: OperatorArg,
    /// Number of eigenpairs (the thesis uses 300 on meshes).
    #[arg(long, default_value_t = 300)]
    pub k: usize,
    /// Keep the file's scale. By default the mesh is scaled to unit surface area first
    /// (as the retrieval pipeline does): eigenvalues scale inversely with the area.
    #[arg(long)]
    pub no_unit_area: bool,
    /// Seed of the eigensolver's random starting blocks.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where to write the eigenvalues (one per line).
    #[arg(long, value_name = "FILE")]
    pub eigenvalues_out: PathBuf,
    /// Where to write the eigenvectors (.npy, n × k, float64).
    #[arg(long, value_name = "FILE.npy")]
    pub vectors_out: Option<PathBuf>,
}

pub fn run(args: SpectrumArgs) -> Result<ExitCode> {
    let t0 = Instant::now();
    let shape = read_shape(&args.shape)?;
    let mesh = match shape {
        Shape::Mesh(m) => m,
        Shape::Cloud(_) => bail!(
            "{}: is a point cloud (no faces); --operator {:?} needs a triangle mesh",
            args.shape.display(),
            args.operator
        ),
    };
    let mesh = if !args.no_unit_area {
        normalize_to_unit_area(&mesh)
            .with_context(|| format!("{}: scaling to unit area", args.shape.display()))?
            .0
    } else {
        mesh
    };
    let t_read = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (op, summary): (LaplaceOperator, String) = match args.operator {
        OperatorArg::Lbo => {
            let (op, r) = lbo(&mesh, &LboOptions::default())
                .with_context(|| format!("{}: building the LBO", args.shape.display()))?;
            let s = format!(
                "LBO: {} vertices, {} faces, {} component(s), {} boundary edge(s), {} dropped face(s), {} clamped cotangent(s)",
                r.vertices,
                r.faces,
                r.components,
                r.boundary_edges,
                r.dropped_faces,
                r.clamped_cotangents
            );
            (op, s)
        }
        OperatorArg::Klbo => {
            let k = klbo(&mesh, &KlboOptions::default())
                .with_context(|| format!("{}: building the KLBO", args.shape.display()))?;
            let r = &k.report;
            let s = format!(
                "KLBO: {} vertices, {} faces, {} component(s), C clamped to ε at {} vertices, C range [{:.3e}, {:.3e}]",
                r.lbo.vertices,
                r.lbo.faces,
                r.lbo.components,
                r.clamped_vertices,
                r.weight_range.0,
                r.weight_range.1
            );
            (k.operator, s)
        }
    };
    let t_op = t1.elapsed().as_secs_f64();
    let n = op.mass.len();
    if args.k == 0 || args.k > n {
        bail!(
            "--k {} is out of range: the operator of {} has {} rows (expected 1..={})",
            args.k,
            args.shape.display(),
            n,
            n
        );
    }
    let options = EigenOptions {
        seed: args.seed,
        ..EigenOptions::default()
    };
    let (spectrum, info) = smallest_eigenpairs(&op.stiffness, &op.mass, args.k, &options)
        .with_context(|| format!("{}: eigensolver", args.shape.display()))?;

    let mut text = String::with_capacity(args.k * 26);
    for v in &spectrum.values {
        let _ = writeln!(text, "{v:.17e}");
    }
    write_atomic(&args.eigenvalues_out, text.as_bytes())?;
    if let Some(path) = &args.vectors_out {
        let k = spectrum.values.len();
        let mut row_major = Vec::with_capacity(n * k);
        for i in 0..n {
            for j in 0..k {
                row_major.push(spectrum.vectors[(i, j)]);
            }
        }
        write_atomic(path, &npy_f64(n, k, &row_major))?;
    }
    eprintln!("{summary}");
    eprintln!("{}", solver_summary(&info));
    eprintln!(
        "times: read {t_read:.3} s, operator {t_op:.3} s, total {:.3} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn solver_summary(info: &EigenInfo) -> String {
    let t = &info.timings;
    let mut s = format!(
        "eigensolver: {:?}, n = {}, k = {}, {} slice(s), {} factorisation(s), max residual {:.2e}",
        info.method,
        info.n,
        info.k,
        info.slices.len(),
        info.factorizations,
        info.max_residual
    );
    if let Some(o) = info.orthogonality_error {
        let _ = write!(s, ", ‖ΦᵀMΦ − I‖max {o:.2e}");
    }
    let _ = write!(
        s,
        "\nphases: symbolic {:.3} s, bounds {:.3} s, slice boundaries {:.3} s, slices {:.3} s, cross-slice {:.3} s, finish {:.3} s, total {:.3} s",
        t.symbolic, t.bounds, t.boundaries, t.slices, t.cross_slice, t.finish, t.total
    );
    s
}
