//! `shapeprint spectrum`: the smallest eigenpairs of one shape's Laplace operator.

use anyhow::{Context, Result, bail};
use clap::Args;
use shapeprint::eval::matrix::npy_f64;
use shapeprint::experiment::retrieval::operator::{OperatorParams, cloud_laplacian};
use shapeprint::geometry::mesh_check::normalize_to_unit_area;
use shapeprint::io_util::write_atomic;
use shapeprint::operator::klbo::{KlboOptions, klbo};
use shapeprint::operator::lbo::{LboOptions, lbo};
use shapeprint::operator::tufted::tufted;
use shapeprint::operator::tufted_cloud::{TuftedCloudParams, tufted_cloud};
use shapeprint::operator::{LaplaceOperator, OperatorKind};
use shapeprint::shape::{Mesh, Shape, read_shape};
use shapeprint::spectrum::{EigenInfo, EigenOptions, Spectrum, smallest_eigenpairs};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Compute the smallest eigenpairs W φ = λ M φ of a shape's Laplace operator.
///
/// Writes one eigenvalue per line (`{:.17e}`, ascending) to --eigenvalues-out and,
/// if asked, the M-orthonormal eigenvectors as an n × k float64 `.npy` (row i =
/// vertex i of the cleaned mesh) to --vectors-out. A summary of the operator, the
/// solver's phases and their times goes to stderr.
#[derive(Debug, Args)]
pub struct SpectrumArgs {
    /// Mesh or point-cloud file (OFF, OBJ or PLY; a vertex-only OFF is a cloud).
    #[arg(value_name = "SHAPE")]
    pub shape: PathBuf,
    /// Laplace operator [default: lbo for a mesh, mflo for a point cloud]. On a mesh,
    /// the point-cloud operators (gl, wgl, mflo, pcdl, pbmht) use its vertices as the
    /// cloud; tufted on a point cloud is the point-cloud tufted Laplacian.
    #[arg(long, value_parser = super::kinds::any_operator())]
    pub operator: Option<OperatorKind>,
    /// Number of eigenpairs [default: 300 on meshes, 100 on point clouds, as in the thesis].
    #[arg(long)]
    pub k: Option<usize>,
    /// k of the symmetrised kNN graph of the point-cloud operators (thesis 7.2).
    #[arg(long, default_value_t = 15)]
    pub neighbours: usize,
    /// Neighbours of each point's local triangulation for `--operator tufted` on a point
    /// cloud (robust-laplacian's default).
    #[arg(long, default_value_t = 30)]
    pub tufted_neighbours: usize,
    /// Keep the file's scale. By default a mesh is scaled to unit surface area first
    /// (as the retrieval pipeline does): eigenvalues scale inversely with the area.
    /// A point cloud always keeps its scale (it has no area).
    #[arg(long)]
    pub no_unit_area: bool,
    /// Build the LBO / KLBO on the mesh's intrinsic Delaunay triangulation (edge flips
    /// until every cotangent weight is ≥ 0; robust on slivers and needles).
    #[arg(long)]
    pub intrinsic_delaunay: bool,
    /// Seed of the eigensolver's random starting blocks.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where to write the eigenvalues (one per line). Without it they are printed to
    /// stdout, one per line (the diagnostics always go to stderr).
    #[arg(long, value_name = "FILE")]
    pub eigenvalues_out: Option<PathBuf>,
    /// Where to write the eigenvectors (.npy, n × k, float64).
    #[arg(long, value_name = "FILE.npy")]
    pub vectors_out: Option<PathBuf>,
}

/// The shape as the operator takes it: the operator (default: lbo on a mesh, mflo on a
/// cloud), k, and the mesh (scaled to unit area unless --no-unit-area) or the cloud's
/// points.
struct Input {
    operator: OperatorKind,
    k: usize,
    mesh: Option<Mesh>,
    cloud: Vec<[f64; 3]>,
}

impl Input {
    fn points(&self) -> &[[f64; 3]] {
        match &self.mesh {
            Some(m) => &m.vertices,
            None => &self.cloud,
        }
    }
}

fn read_input(args: &SpectrumArgs) -> Result<Input> {
    let shape = read_shape(&args.shape)?;
    let is_cloud = matches!(shape, Shape::Cloud(_));
    let operator = args.operator.unwrap_or(if is_cloud {
        OperatorKind::Mflo
    } else {
        OperatorKind::Lbo
    });
    let k = args.k.unwrap_or(if is_cloud { 100 } else { 300 });
    let (mesh, cloud) = match shape {
        Shape::Mesh(m) if !args.no_unit_area => (
            Some(
                normalize_to_unit_area(&m)
                    .with_context(|| format!("{}: scaling to unit area", args.shape.display()))?
                    .0,
            ),
            Vec::new(),
        ),
        Shape::Mesh(m) => (Some(m), Vec::new()),
        Shape::Cloud(_) if !operator.accepts_clouds() => {
            bail!(
                "{}: is a point cloud (no faces); --operator {:?} needs a triangle mesh (use tufted, gl, wgl, mflo, pcdl or pbmht)",
                args.shape.display(),
                operator
            )
        }
        Shape::Cloud(c) => (None, c.points),
    };
    Ok(Input {
        operator,
        k,
        mesh,
        cloud,
    })
}

/// The operator of `input` and its one-line summary.
fn build_operator(args: &SpectrumArgs, input: &Input) -> Result<(LaplaceOperator, String)> {
    match &input.mesh {
        Some(mesh) if !input.operator.on_points() => mesh_operator(args, input.operator, mesh),
        _ if input.operator.accepts_clouds() => {
            cloud_operator(args, input.operator, input.points())
        }
        _ => bail!("{}: a mesh operator needs a mesh", args.shape.display()),
    }
}

/// A point-cloud operator (or the point-cloud tufted Laplacian) on `points`, with the
/// operator stage's defaults but `--neighbours`.
fn cloud_operator(
    args: &SpectrumArgs,
    operator: OperatorKind,
    points: &[[f64; 3]],
) -> Result<(LaplaceOperator, String)> {
    match operator {
        OperatorKind::Tufted => return tufted_cloud_operator(args, points),
        OperatorKind::Lbo | OperatorKind::Klbo => {
            bail!("{}: a mesh operator needs a mesh", args.shape.display())
        }
        OperatorKind::Gl
        | OperatorKind::Wgl
        | OperatorKind::Mflo
        | OperatorKind::Pcdl
        | OperatorKind::Pbmht => {}
    }
    let label = operator.label();
    let neighbours = args.neighbours;
    let params = OperatorParams::cloud(operator, neighbours)?;
    let op = cloud_laplacian(points, &params)
        .with_context(|| format!("{}: building the {label}", args.shape.display()))?;
    let s = format!(
        "{label}: {} points, k = {neighbours} neighbours, {} stored entries",
        op.mass.len(),
        op.stiffness.compute_nnz()
    );
    Ok((op, s))
}

/// The point-cloud tufted Laplacian on `points` and its summary.
fn tufted_cloud_operator(
    args: &SpectrumArgs,
    points: &[[f64; 3]],
) -> Result<(LaplaceOperator, String)> {
    let params = TuftedCloudParams {
        n_neighbors: args.tufted_neighbours,
        ..TuftedCloudParams::default()
    };
    let (op, r) = tufted_cloud(points, &params)
        .with_context(|| format!("{}: building the tufted Laplacian", args.shape.display()))?;
    let s = format!(
        "tufted Laplacian (point cloud): {} points ({} distinct), {} neighbours, {} soup triangles, {} point(s) in no triangle, {} flip(s), mollified by {:.2e}",
        r.points,
        r.distinct_points,
        r.neighbours,
        r.triangles,
        r.unreferenced.len(),
        r.intrinsic.flips,
        r.intrinsic.mollify_epsilon
    );
    Ok((op, s))
}

/// A mesh operator (LBO, tufted, KLBO) on `mesh`.
fn mesh_operator(
    args: &SpectrumArgs,
    operator: OperatorKind,
    mesh: &Mesh,
) -> Result<(LaplaceOperator, String)> {
    let lbo_options = LboOptions {
        intrinsic_delaunay: args.intrinsic_delaunay,
        ..LboOptions::default()
    };
    Ok(match operator {
        OperatorKind::Lbo => {
            let (op, r) = lbo(mesh, &lbo_options)
                .with_context(|| format!("{}: building the LBO", args.shape.display()))?;
            let mut s = format!(
                "LBO: {} vertices, {} faces, {} component(s), {} boundary edge(s), {} dropped face(s), {} limited cotangent(s)",
                r.vertices,
                r.faces,
                r.components,
                r.boundary_edges,
                r.dropped_faces,
                r.clamped_cotangents
            );
            if let Some(i) = &r.intrinsic {
                let _ = write!(
                    s,
                    ", intrinsic Delaunay: {} flip(s), mollified by {:.2e}",
                    i.flips, i.mollify_epsilon
                );
            }
            (op, s)
        }
        OperatorKind::Tufted => {
            let (op, r) = tufted(mesh, &lbo_options).with_context(|| {
                format!("{}: building the tufted Laplacian", args.shape.display())
            })?;
            let i = r.intrinsic.clone().unwrap_or_default();
            let s = format!(
                "tufted Laplacian: {} vertices, {} faces, {} non-manifold edge(s), {} flip(s), mollified by {:.2e}",
                r.vertices, r.faces, r.non_manifold_edges, i.flips, i.mollify_epsilon
            );
            (op, s)
        }
        OperatorKind::Klbo => {
            let k = klbo(
                mesh,
                &KlboOptions {
                    lbo: lbo_options.clone(),
                    ..KlboOptions::default()
                },
            )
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
        _ => bail!("internal: --operator {operator} is not a mesh operator"),
    })
}

/// The eigenvalues to --eigenvalues-out (or stdout), the vectors to --vectors-out.
fn write_spectrum(args: &SpectrumArgs, spectrum: &Spectrum) -> Result<()> {
    let k = spectrum.values.len();
    let mut text = String::with_capacity(k * 26);
    for v in &spectrum.values {
        let _ = writeln!(text, "{v:.17e}");
    }
    match &args.eigenvalues_out {
        Some(path) => write_atomic(path, text.as_bytes())?,
        None => {
            let mut out = std::io::stdout().lock();
            match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
                // A closed pipe (`| head`) is the reader's choice, not a failure.
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                    return Err(e).context("writing the eigenvalues to stdout");
                }
                _ => {}
            }
        }
    }
    if let Some(path) = &args.vectors_out {
        let n = spectrum.vectors.nrows();
        let mut row_major = Vec::with_capacity(n * k);
        for i in 0..n {
            for j in 0..k {
                row_major.push(spectrum.vectors[(i, j)]);
            }
        }
        write_atomic(path, &npy_f64(n, k, &row_major))?;
    }
    Ok(())
}

pub fn run(args: SpectrumArgs) -> Result<ExitCode> {
    let t0 = Instant::now();
    let input = read_input(&args)?;
    let k = input.k;
    let t_read = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (op, summary) = build_operator(&args, &input)?;
    let t_op = t1.elapsed().as_secs_f64();
    let n = op.mass.len();
    if k == 0 || k > n {
        bail!(
            "--k {} is out of range: the operator of {} has {} rows (expected 1..={})",
            k,
            args.shape.display(),
            n,
            n
        );
    }
    let options = EigenOptions {
        seed: args.seed,
        ..EigenOptions::default()
    };
    let (spectrum, info) = smallest_eigenpairs(&op.stiffness, &op.mass, k, &options)
        .with_context(|| format!("{}: eigensolver", args.shape.display()))?;
    write_spectrum(&args, &spectrum)?;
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
    if let Some(f) = &info.fallback {
        let _ = write!(s, "\nfallback: the uniform slicing gave up ({})", f.reason);
        for e in &f.also_failed {
            let _ = write!(s, "; then: {e}");
        }
    }
    let _ = write!(
        s,
        "\nphases: symbolic {:.3} s, bounds {:.3} s, slice boundaries {:.3} s, slices {:.3} s, cross-slice {:.3} s, finish {:.3} s, total {:.3} s",
        t.symbolic, t.bounds, t.boundaries, t.slices, t.cross_slice, t.finish, t.total
    );
    s
}
