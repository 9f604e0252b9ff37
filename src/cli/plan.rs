//! `shapeprint plan`: the expanded grid and what a run would compute.

use anyhow::Context;
use clap::Args;
use shapeprint::experiment::plan::Status;
use std::path::PathBuf;
use std::process::ExitCode;

/// Print the expanded grid (one line per cell with its axis values), then per stage how
/// many entries are cached and how many a run would compute. With --explain, every
/// entry to compute with its key and the reason: not cached, parameter changed (which
/// key), input changed (which input), algorithm version changed, corrupt entry
/// (--explain reads and verifies every cached entry it reports as cached).
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Experiment file (TOML).
    pub file: PathBuf,
    /// List every entry to compute and why.
    #[arg(long)]
    pub explain: bool,
    /// Cache directory (default: SHAPEPRINT_CACHE, else ./cache).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Folder relative dataset paths resolve against.
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
}

pub fn run(a: PlanArgs) -> anyhow::Result<ExitCode> {
    let Some(exp) = super::common::load(&a.file, a.data_root.clone()) else {
        return Ok(ExitCode::from(1));
    };
    let cache = super::common::cache_dir(a.cache);
    let (plan, status) = shapeprint::experiment::exec::explain(&exp, &cache, a.explain)
        .with_context(|| format!("planning {}", a.file.display()))?;
    outln!(
        "experiment `{}` ({} pipeline): {} cell(s)",
        exp.name,
        exp.pipeline.name,
        exp.cells.len()
    );
    for (i, c) in exp.cells.iter().enumerate() {
        let vals: Vec<String> = c
            .axis_values
            .iter()
            .map(|(k, v)| {
                format!(
                    "{k}={}",
                    v.as_str().map(str::to_string).unwrap_or(v.to_string())
                )
            })
            .collect();
        outln!(
            "  cell {i}: {}",
            if vals.is_empty() {
                "(no axis)".into()
            } else {
                vals.join(" ")
            }
        );
    }
    for (s, st) in exp.pipeline.stages.iter().enumerate() {
        let ids = &plan.by_stage[s];
        if !exp.stores(s) {
            outln!(
                "stage {:<12} v{}: {} entr{}, not stored: computed by the stages that read {} ([cache] persist keeps {})",
                st.name(),
                st.version(),
                ids.len(),
                if ids.len() == 1 { "y" } else { "ies" },
                if ids.len() == 1 { "it" } else { "them" },
                if ids.len() == 1 { "it" } else { "them" },
            );
        }
        let cached = ids
            .iter()
            .filter(|&&id| status[id] == Status::Cached)
            .count();
        if exp.stores(s) {
            outln!(
                "stage {:<12} v{}: {} entr{}, {} cached, {} to compute",
                st.name(),
                st.version(),
                ids.len(),
                if ids.len() == 1 { "y" } else { "ies" },
                cached,
                ids.len() - cached
            );
        }
        if a.explain {
            for &id in ids {
                let n = &plan.nodes[id];
                let what = match n.item {
                    Some(i) => plan.datasets[n.dataset].items[i].name.clone(),
                    None => format!("cell {}", n.cell),
                };
                match &status[id] {
                    Status::Cached => outln!("    cached   {} {what}", n.key),
                    Status::Derived { ready: true } => {
                        outln!("    derived  {} {what}: from cached inputs", n.key)
                    }
                    Status::Derived { ready: false } => {
                        outln!("    derived  {} {what}: after its inputs", n.key)
                    }
                    Status::Miss(r) => outln!("    compute  {} {what}: {r}", n.key),
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
