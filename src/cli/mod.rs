//! Command-line glue: one file per subcommand, each parsing its arguments (clap) and
//! calling the library. Errors get `anyhow` context here and are printed once.

/// `println!` that ends the process quietly when stdout is a closed pipe (`| head`)
/// instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
        }
    }};
}

pub mod convergence;
pub mod describe;
pub mod figure;
pub mod kinds;
pub mod sample;
pub mod score;
pub mod spectrum;
pub mod view;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cache;
mod common;
mod dataset;
mod plan;
mod report;
mod run;
mod slurm;
mod validate;

/// Reproducible spectral non-rigid 3D shape retrieval.
///
/// shapeprint computes Laplace spectra, spectral descriptors, encodings and
/// dissimilarities of 3D shapes, and scores retrieval (NN, FT, ST, E, DCG, mAP).
#[derive(Debug, Parser)]
#[command(name = "shapeprint", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the version and the build's provenance.
    Version,
    /// Score dissimilarity matrices against a PSB class file (NN, FT, ST, E, DCG, mAP).
    Score(score::ScoreArgs),
    /// Smallest eigenpairs of one shape's Laplace operator (LBO, KLBO; GL, WGL, MFLO, PCDL, PB-MHT on point clouds).
    Spectrum(spectrum::SpectrumArgs),
    /// One shape's per-vertex spectral descriptor (HKS, SI-HKS, WKS, IWKS, ...) as CSV or .npy.
    Describe(describe::DescribeArgs),
    /// Check experiment files without computing (exit 0 valid, 1 invalid, 3 dataset absent).
    Validate(validate::ValidateArgs),
    /// Show an experiment's grid and what a run would compute (--explain: and why).
    Plan(plan::PlanArgs),
    /// Run an experiment: compute what the cache lacks, write the report.
    Run(run::RunArgs),
    /// Inspect and prune the stage cache: ls, du, verify, gc.
    Cache(cache::CacheArgs),
    /// Sample a mesh (or a dataset folder) to Poisson-disk point clouds (vertex-only OFF).
    Sample(sample::SampleArgs),
    /// Write a dataset to disk (e.g. the built-in creatures).
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Run an experiment on a Slurm cluster: submit, status, finish.
    #[command(subcommand)]
    Slurm(slurm::SlurmCommand),
    /// Eigenfunction errors of the point-cloud Laplacians (thesis Tables 7.1–7.3).
    Convergence(convergence::ConvergenceArgs),
    /// Write a self-contained HTML 3D viewer of one shape coloured by its eigenfunctions, descriptors, curvature.
    View(view::ViewArgs),
    /// Thesis figures that are analyses: eigen-scaling (Fig. 3.3), gmm-residuals (Figs. 4.3/4.4, 5.2/5.3, 7.8/7.9).
    #[command(subcommand)]
    Figure(figure::FigureCommand),
    /// Rebuild report files of an existing run from its manifest: timings (Tables 5.13 / 7.12).
    #[command(subcommand)]
    Report(report::ReportCommand),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: anyhow::Result<ExitCode> = match cli.command {
        Command::Version => {
            outln!("shapeprint {}", env!("CARGO_PKG_VERSION"));
            Ok(ExitCode::SUCCESS)
        }
        Command::Score(args) => score::run(args),
        Command::Spectrum(args) => spectrum::run(args),
        Command::Describe(args) => describe::run(args),
        Command::Validate(a) => validate::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Run(a) => run::run(a),
        Command::Cache(a) => cache::run(a),
        Command::Dataset(cmd) => dataset::run(cmd),
        Command::Sample(a) => sample::run(a),
        Command::Slurm(cmd) => slurm::run(cmd),
        Command::Convergence(a) => convergence::run(a),
        Command::View(a) => view::run(a),
        Command::Figure(cmd) => figure::run(cmd),
        Command::Report(cmd) => report::run(cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_message(&e));
            ExitCode::from(1)
        }
    }
}

/// The error and its causes joined by ": ", leaving out a cause whose text the message
/// already contains (many library errors print their source inside their own message).
fn error_message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::error_message;

    #[derive(Debug, thiserror::Error)]
    #[error("{path}: {source}")]
    struct WithSource {
        path: &'static str,
        source: std::io::Error,
    }

    #[test]
    fn causes_already_in_the_message_are_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(WithSource {
            path: "a.cla",
            source: io,
        });
        assert_eq!(error_message(&e), "a.cla: no such file");
        let e = anyhow::Error::new(std::io::Error::other("disk full")).context("writing x.csv");
        assert_eq!(error_message(&e), "writing x.csv: disk full");
    }
}
