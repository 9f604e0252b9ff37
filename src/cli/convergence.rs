//! `shapeprint convergence rectangle|sphere|icosahedron [--seed S] --out DIR`: the
//! thesis's convergence experiments (Tables 7.1–7.3) for MFLO, WGL, PCDL, GL, PB-MHT.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use shapeprint::convergence::{
    Experiment, Method, errors_csv, run as run_experiment, table_markdown,
};
use shapeprint::io_util::{create_dir_all, write_atomic};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExperimentArg {
    /// Unit square, Poisson-disk sampled, Neumann cosines (Table 7.1).
    Rectangle,
    /// Unit sphere, Poisson-disk sampled, spherical harmonics (Table 7.2).
    Sphere,
    /// Vertices of the midpoint-subdivided icosahedron, not projected (Table 7.3).
    Icosahedron,
    /// Table 7.3 on the icosphere (subdivision vertices projected onto the sphere).
    IcosahedronProjected,
}

/// Eigenfunction errors of the point-cloud Laplacians against the analytic ones.
///
/// Writes DIR/errors.csv (`method,n,error`: mean E₂ of eigenfunctions 2, 3, 4, eq.
/// 7.19, for MFLO, WGL, PCDL, GL, PBMHT at the thesis's point counts) and
/// DIR/table.md (ours beside the thesis's values). See docs/point-clouds.md.
#[derive(Debug, Args)]
pub struct ConvergenceArgs {
    /// The experiment.
    #[arg(value_enum)]
    pub experiment: ExperimentArg,
    /// Seed of the Poisson-disk sampling (the icosahedron does not use it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// k of the neighbourhoods (thesis: 15).
    #[arg(long, default_value_t = 15)]
    pub neighbours: usize,
    /// Point counts [default: the thesis's].
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn run(args: ConvergenceArgs) -> Result<ExitCode> {
    let t0 = Instant::now();
    let experiment = match args.experiment {
        ExperimentArg::Rectangle => Experiment::Rectangle,
        ExperimentArg::Sphere => Experiment::Sphere,
        ExperimentArg::Icosahedron => Experiment::Icosahedron,
        ExperimentArg::IcosahedronProjected => Experiment::ProjectedIcosahedron,
    };
    let sizes = args
        .sizes
        .clone()
        .unwrap_or_else(|| experiment.sizes().to_vec());
    let rows = run_experiment(experiment, &Method::ALL, &sizes, args.seed, args.neighbours)
        .with_context(|| format!("convergence experiment {}", experiment.name()))?;
    create_dir_all(&args.out)?;
    write_atomic(&args.out.join("errors.csv"), errors_csv(&rows).as_bytes())?;
    let table = table_markdown(experiment, &rows, args.seed);
    write_atomic(&args.out.join("table.md"), table.as_bytes())?;
    outln!("{table}");
    eprintln!(
        "wrote {} and {} in {:.1} s",
        args.out.join("errors.csv").display(),
        args.out.join("table.md").display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
