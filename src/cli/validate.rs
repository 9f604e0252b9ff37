//! `shapeprint validate`: check experiment files without computing anything.

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit code when every file is valid but a dataset folder is absent.
pub const EXIT_MISSING_DATASET: u8 = 3;

/// Check experiment files: TOML syntax, unknown keys, types, impossible values, grid
/// constructs, referenced files. Exit status: 0 valid; 1 invalid; 3 valid but a dataset
/// folder is absent (download it, or point --data-root / SHAPEPRINT_DATA at it).
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Experiment files (TOML).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Folder relative dataset paths resolve against (default: SHAPEPRINT_DATA, else
    /// each experiment file's folder).
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
}

pub fn run(a: ValidateArgs) -> anyhow::Result<ExitCode> {
    let mut invalid = false;
    let mut missing = false;
    for f in &a.files {
        let opts = shapeprint::experiment::LoadOptions {
            data_root: a.data_root.clone(),
        };
        match shapeprint::experiment::load(f, &opts) {
            Err(errs) => {
                super::common::print_errors(&errs);
                eprintln!("{}: invalid ({} error(s))", f.display(), errs.len());
                invalid = true;
            }
            Ok(e) => {
                let problems = shapeprint::experiment::plan::check_datasets(&e);
                if !problems.is_empty() {
                    for p in &problems {
                        eprintln!("error: {}: {p}", f.display());
                    }
                    eprintln!("{}: invalid ({} error(s))", f.display(), problems.len());
                    invalid = true;
                    continue;
                }
                for m in &e.missing {
                    eprintln!("missing dataset: {m}");
                    missing = true;
                }
                outln!(
                    "{}: ok: experiment `{}`, {} cell(s), axes: {}{}",
                    f.display(),
                    e.name,
                    e.cells.len(),
                    if e.axes.is_empty() {
                        "none".to_string()
                    } else {
                        e.axes.join(", ")
                    },
                    if e.missing.is_empty() {
                        ""
                    } else {
                        " (dataset absent)"
                    }
                );
            }
        }
    }
    Ok(if invalid {
        ExitCode::from(1)
    } else if missing {
        ExitCode::from(EXIT_MISSING_DATASET)
    } else {
        ExitCode::SUCCESS
    })
}
