//! Options shared by the experiment subcommands.

use std::path::PathBuf;

/// The cache directory: `--cache`, else `SHAPEPRINT_CACHE`, else `./cache`.
pub fn cache_dir(flag: Option<PathBuf>) -> PathBuf {
    flag.or_else(|| {
        std::env::var_os("SHAPEPRINT_CACHE")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    })
    .unwrap_or_else(|| PathBuf::from("cache"))
}

/// Print an experiment's schema errors, one per line.
pub fn print_errors(errors: &[shapeprint::experiment::ExperimentError]) {
    for e in errors {
        eprintln!("error: {e}");
    }
}

/// Load an experiment, printing its errors; `None` if it is invalid.
pub fn load(
    file: &std::path::Path,
    data_root: Option<PathBuf>,
) -> Option<shapeprint::experiment::Experiment> {
    let opts = shapeprint::experiment::LoadOptions { data_root };
    match shapeprint::experiment::load(file, &opts) {
        Ok(e) => Some(e),
        Err(errs) => {
            print_errors(&errs);
            None
        }
    }
}
