//! Command-line glue: one file per subcommand, each parsing its arguments (clap) and
//! calling the library. Errors get `anyhow` context here and are printed once.

pub mod score;
pub mod spectrum;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod dataset;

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
    /// Smallest eigenpairs of one shape's Laplace operator (LBO or KLBO).
    Spectrum(spectrum::SpectrumArgs),
    /// Write a dataset to disk (e.g. the built-in creatures).
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: anyhow::Result<ExitCode> = match cli.command {
        Command::Version => {
            println!("shapeprint {}", env!("CARGO_PKG_VERSION"));
            Ok(ExitCode::SUCCESS)
        }
        Command::Score(args) => score::run(args),
        Command::Spectrum(args) => spectrum::run(args),
        Command::Dataset(cmd) => dataset::run(cmd),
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
