//! `shapeprint report`: rebuild report files of an existing run folder from its
//! manifest, without computing anything.

use anyhow::Context;
use clap::{Args, Subcommand};
use shapeprint::experiment::cache::{Cache, Key};
use shapeprint::experiment::manifest::Manifest;
use shapeprint::report::timings::timing_table;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Subcommand)]
pub enum ReportCommand {
    /// Rebuild timings.md and timings.csv (thesis Tables 5.13 / 7.12) from a run's manifest.json.
    Timings(TimingsArgs),
}

/// Mean seconds per shape of each stage, from the times recorded in manifest.json
/// (docs/experiments.md, "timings.md"). Nothing is computed.
#[derive(Debug, Args)]
pub struct TimingsArgs {
    /// A run's manifest.json, or the run folder holding it.
    pub manifest: PathBuf,
    /// Write timings.md and timings.csv into DIR (default: the manifest's folder).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Fill the times the manifest lacks (dictionary and distance times of manifests
    /// written before `dataset_entries`, entries without seconds) from the provenance
    /// records of the cache in DIR (the run's cache; keys are by content, so another
    /// cache can only lack them, never give a wrong time).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
}

pub fn run(cmd: ReportCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        ReportCommand::Timings(a) => timings(a),
    }
}

fn timings(a: TimingsArgs) -> anyhow::Result<ExitCode> {
    let path = if a.manifest.is_dir() {
        a.manifest.join("manifest.json")
    } else {
        a.manifest.clone()
    };
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut m = Manifest::from_json(&bytes).with_context(|| path.display().to_string())?;
    if let Some(dir) = &a.cache {
        anyhow::ensure!(dir.is_dir(), "--cache {}: not a directory", dir.display());
        let cache = Cache::existing(dir);
        let filled = m.fill_missing(|stage, key| {
            let k = Key::from_hex(key)?;
            cache.read_origin(stage, &k).map(|o| o.seconds)
        });
        eprintln!(
            "{filled} time(s) the manifest lacks filled from {}",
            dir.display()
        );
    }
    let t = timing_table(&m);
    let out = match a.out {
        Some(d) => d,
        None => path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    shapeprint::io_util::create_dir_all(&out)?;
    for (name, text) in [("timings.md", t.markdown()), ("timings.csv", t.csv())] {
        let p = out.join(name);
        shapeprint::io_util::write_atomic(&p, text.as_bytes())?;
        outln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
