//! `shapeprint run`: compute an experiment and write its report.

use anyhow::Context;
use clap::Args;
use shapeprint::experiment::report::{TABLE_VALUE_CHARS, abbreviate};
use std::path::PathBuf;
use std::process::ExitCode;

/// Compute every cell of an experiment's grid (reusing the cache) and write the report
/// to reports/<experiment>/ (or --out DIR): scores.csv, summary.md, manifest.json, ...
/// A failed shape does not stop the per-shape stages: the others are computed and
/// cached, each failure is printed as it happens and listed at the end (and in
/// failures.csv), and the exit status is 1. The dataset-level stages (dictionaries,
/// distances, scores) then do not run, unless the dataset sets `on_failure = "exclude"`:
/// the failed shapes are left out and the report names them.
/// Results do not depend on --jobs.
#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub at: super::common::ExperimentPlace,
    /// Worker threads (default: the number of cores).
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// Stop at the first failed item.
    #[arg(long)]
    pub fail_fast: bool,
    /// Compute only shard I of N (0 <= I < N) of the per-item stages that need no
    /// dataset-level input, then exit without a report: for job arrays sharing one
    /// cache. A later plain run finds the shards' entries cached.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// With --shard: when the shard ends, write its counters and failures as JSON to
    /// FILE (what `slurm finish` reads to explain the items a task did not publish).
    #[arg(long, value_name = "FILE", requires = "shard")]
    pub task_report: Option<PathBuf>,
    /// No progress output.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Who this process is, for the provenance beside each entry it computes: the Slurm
/// job (array task) it runs in, else `local`.
pub fn origin_label() -> String {
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    match (
        var("SLURM_ARRAY_JOB_ID"),
        var("SLURM_ARRAY_TASK_ID"),
        var("SLURM_JOB_ID"),
    ) {
        (Some(a), Some(t), _) => format!("slurm {a}_{t}"),
        (_, _, Some(j)) => format!("slurm {j}"),
        _ => "local".to_string(),
    }
}

/// Print a run's warnings and failures on stderr (shared with `slurm finish`).
pub fn print_outcome(outcome: &shapeprint::experiment::RunOutcome) {
    for c in &outcome.corrupt {
        eprintln!("warning: {c}");
    }
    if !outcome.excluded.is_empty() {
        eprintln!(
            "{} shape(s) excluded (on_failure = \"exclude\"):",
            outcome.excluded.len()
        );
        for (ds, e) in &outcome.excluded {
            eprintln!("  {ds}: {} [{}]: {}", e.path.display(), e.stage, e.reason);
        }
    }
    if !outcome.failures.is_empty() {
        eprintln!("{} failure(s):", outcome.failures.len());
        for f in &outcome.failures {
            eprintln!("  {f}");
        }
    }
    if let Some(why) = &outcome.stopped {
        eprintln!("error: {why}");
    }
    if outcome.aborted {
        eprintln!("stopped at the first failure (--fail-fast)");
    }
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s.split_once('/').ok_or("expected I/N, e.g. 0/4")?;
    let i: usize = i
        .trim()
        .parse()
        .map_err(|_| "I must be a non-negative integer")?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| "N must be a positive integer")?;
    if n == 0 || i >= n {
        return Err(format!("expected 0 <= I < N, got {i}/{n}"));
    }
    Ok((i, n))
}

pub fn run(a: RunArgs) -> anyhow::Result<ExitCode> {
    let exp = match a.at.load(a.at.data_root.clone()) {
        Ok(exp) => exp,
        Err(code) => return Ok(code),
    };
    let out = a.at.out_dir(&exp);
    let opts = shapeprint::experiment::RunOptions {
        jobs: a.jobs,
        fail_fast: a.fail_fast,
        cache_dir: a.at.cache_dir(),
        out_dir: a.shard.is_none().then_some(out.clone()),
        shard: a.shard,
        progress: !a.quiet,
        origin: origin_label(),
        excuses: None,
    };
    let t0 = std::time::Instant::now();
    let outcome = shapeprint::experiment::run(&exp, &opts)
        .with_context(|| format!("running {}", a.at.file.display()))?;
    print_outcome(&outcome);
    if let (Some(path), Some((shard, tasks))) = (&a.task_report, a.shard) {
        let report = shapeprint::slurm::TaskReport {
            shard,
            tasks,
            origin: opts.origin.clone(),
            host: shapeprint::experiment::exec::host_name(),
            seconds: t0.elapsed().as_secs_f64(),
            stats: outcome.stats.clone(),
            failures: outcome.failures.clone(),
        };
        let bytes = serde_json::to_vec_pretty(&report).context("encoding the task report")?;
        if let Some(d) = path.parent() {
            shapeprint::io_util::create_dir_all(d)?;
        }
        shapeprint::io_util::write_atomic(path, &bytes)?;
    }
    if a.shard.is_none() && !a.quiet {
        print_table(&exp, &out.join("scores.csv"));
        eprintln!("report: {}", out.display());
    }
    Ok(
        if outcome.failures.is_empty() && !outcome.aborted && outcome.stopped.is_none() {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        },
    )
}

/// The scores table on stdout: cell, the axes, and the result columns without their
/// interval bounds (all of them are in scores.csv).
fn print_table(exp: &shapeprint::experiment::Experiment, scores: &std::path::Path) {
    let Ok(mut r) = csv::Reader::from_path(scores) else {
        return;
    };
    let Ok(head) = r.headers().cloned() else {
        return;
    };
    let keep: Vec<usize> = head
        .iter()
        .enumerate()
        .filter(|(_, h)| {
            *h == "cell"
                || exp.axes.iter().any(|a| a == h)
                || (*h == "seed" && exp.axes.iter().any(|a| a == "experiment.seed"))
                || (*h == "dataset" && exp.axes.iter().any(|a| a == "dataset"))
                || !(h.contains('.')
                    || matches!(*h, "cell" | "dataset" | "seed")
                    || h.ends_with("_lo")
                    || h.ends_with("_hi"))
        })
        .map(|(i, _)| i)
        .collect();
    let mut rows: Vec<Vec<String>> = vec![keep.iter().map(|&i| head[i].to_string()).collect()];
    for rec in r.records().flatten() {
        rows.push(
            keep.iter()
                .map(|&i| abbreviate(rec.get(i).unwrap_or(""), TABLE_VALUE_CHARS))
                .collect(),
        );
    }
    let widths: Vec<usize> = (0..keep.len())
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    for r in &rows {
        let line: Vec<String> = r
            .iter()
            .zip(&widths)
            .map(|(v, w)| format!("{v:>w$}"))
            .collect();
        outln!("{}", line.join("  "));
    }
}
