//! Options shared by the experiment subcommands.

use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Where an experiment is and where its results go: the options `run` and every `slurm`
/// subcommand share.
#[derive(Debug, Args)]
pub struct ExperimentPlace {
    /// Experiment file (TOML).
    pub file: PathBuf,
    /// Cache directory (default: SHAPEPRINT_CACHE, else ./cache). May be shared by
    /// concurrent runs and by hosts on a shared file system (for `slurm`: one every node
    /// sees).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Report folder (default: reports/<experiment>/). `slurm` writes its batch scripts,
    /// task logs and reports to its slurm/ subfolder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Folder relative dataset paths resolve against (default: SHAPEPRINT_DATA, else the
    /// experiment file's folder).
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
}

impl ExperimentPlace {
    /// The experiment with relative dataset paths resolved against `data_root`, or the
    /// exit status after its errors (invalid: 1; a dataset missing:
    /// `validate::EXIT_MISSING_DATASET`) have been printed.
    pub fn load(
        &self,
        data_root: Option<PathBuf>,
    ) -> Result<shapeprint::experiment::Experiment, ExitCode> {
        let Some(exp) = load(&self.file, data_root) else {
            return Err(ExitCode::from(1));
        };
        if !exp.missing.is_empty() {
            for m in &exp.missing {
                eprintln!("error: {m}");
            }
            return Err(ExitCode::from(super::validate::EXIT_MISSING_DATASET));
        }
        Ok(exp)
    }

    /// The report folder: --out, else reports/<experiment name>/.
    pub fn out_dir(&self, exp: &shapeprint::experiment::Experiment) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from("reports").join(&exp.name))
    }

    /// The cache directory of [`cache_dir`].
    pub fn cache_dir(&self) -> PathBuf {
        cache_dir(self.cache.clone())
    }
}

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
pub fn load(file: &Path, data_root: Option<PathBuf>) -> Option<shapeprint::experiment::Experiment> {
    let opts = shapeprint::experiment::LoadOptions { data_root };
    match shapeprint::experiment::load(file, &opts) {
        Ok(e) => Some(e),
        Err(errs) => {
            print_errors(&errs);
            None
        }
    }
}
