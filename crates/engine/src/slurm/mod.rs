//! Slurm scale-out: what a cluster submission has to compute, the batch scripts that
//! compute it, and how to read what the array tasks left behind.
//!
//! A submission is one job array plus one final job. Array task `i` of `N` runs
//! `shapeprint run FILE --shard i/N`: the per-item nodes that need only per-item inputs
//! (load, operator, spectrum, descriptor) of the items with `index % N == i`, published
//! to the shared cache. The final job (`shapeprint slurm finish`), started after every
//! task has ended (`afterany`), computes the dataset-level stages (dictionary,
//! encodings, distances, scores) and writes the report. It computes no per-item node of
//! the array's kind itself: one a task did not publish is a failure whose reason comes
//! from the task's report, or from its log when the task died.
//!
//! The cache is the only state. A resubmission plans again and submits only the shards
//! that still miss something, so a killed task costs its own items and nothing else.
//!
//! This module spawns no process and reads no file: plain data in, text and plain
//! data out. `src/cli/slurm.rs` runs `sbatch` / `squeue` and does the file work.

use crate::cache::Cache;
use crate::exec::{Failure, ItemExcuses, StageStats};
use crate::plan::Plan;
use crate::schema::Experiment;
use crate::stage::Scope;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Counts of one stage's nodes.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StageCount {
    pub stage: String,
    pub total: usize,
    /// Entries present in the cache.
    pub done: usize,
    /// Whether array tasks compute this stage (per-item, per-item inputs only).
    pub per_item: bool,
}

/// What a submission has to compute.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pending {
    pub stages: Vec<StageCount>,
    /// Shards (of `tasks`) with at least one missing per-item node, ascending.
    pub shards: Vec<usize>,
    /// (dataset, item) pairs with a missing per-item node.
    pub items: BTreeSet<(usize, usize)>,
    /// Nodes missing in all.
    pub missing: usize,
    pub tasks: usize,
}

impl Pending {
    /// Nothing to compute.
    pub fn is_complete(&self) -> bool {
        self.missing == 0
    }
}

/// Whether a node is array work: per-item, with per-item inputs only.
pub fn is_array_node(exp: &Experiment, plan: &Plan, id: usize) -> bool {
    let n = &plan.nodes[id];
    n.item_only && n.item.is_some() && exp.pipeline.stages[n.stage].scope() == Scope::Item
}

/// The shard of an item among `tasks` (as `run --shard` assigns them).
pub fn shard_of(item: usize, tasks: usize) -> usize {
    item % tasks.max(1)
}

/// One row per stage of the pipeline, in stage order, made by `row` from the stage's name.
fn stage_rows<R>(exp: &Experiment, row: impl Fn(String) -> R) -> Vec<R> {
    let stages = &exp.pipeline.stages;
    stages.iter().map(|s| row(s.name().to_string())).collect()
}

/// Compare a plan with the cache: what is done, which shards have work.
pub fn pending(exp: &Experiment, plan: &Plan, cache: &Cache, tasks: usize) -> Pending {
    let tasks = tasks.max(1);
    let mut p = Pending {
        tasks,
        stages: stage_rows(exp, |stage| StageCount {
            stage,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut shards = BTreeSet::new();
    // Derived values are never stored: they count as done once their inputs are.
    let available = crate::plan::available(exp, plan, cache);
    for (id, n) in plan.nodes.iter().enumerate() {
        let array = is_array_node(exp, plan, id);
        let c = &mut p.stages[n.stage];
        c.total += 1;
        c.per_item |= array;
        if available[id] {
            c.done += 1;
            continue;
        }
        p.missing += 1;
        if let (true, Some(item)) = (array, n.item) {
            shards.insert(shard_of(item, tasks));
            p.items.insert((n.dataset, item));
        }
    }
    p.shards = shards.into_iter().collect();
    p
}

/// `0-3,5,7-9` (with `%P` when at most P tasks may run at once).
pub fn array_spec(shards: &[usize], parallelism: Option<usize>) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < shards.len() {
        let mut j = i;
        while j + 1 < shards.len() && shards[j + 1] == shards[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            shards[i].to_string()
        } else {
            format!("{}-{}", shards[i], shards[j])
        });
        i = j + 1;
    }
    let mut s = parts.join(",");
    if let Some(p) = parallelism {
        s.push_str(&format!("%{p}"));
    }
    s
}

/// Quote a word for a POSIX shell (single quotes; `'` as `'\''`).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn q(p: &Path) -> String {
    shell_quote(&p.display().to_string())
}

/// Everything the batch scripts need. Paths should be absolute: the jobs may start
/// on another host, in another directory.
#[derive(Debug, Clone)]
pub struct ScriptOptions {
    pub job_name: String,
    /// The `shapeprint` binary the jobs run.
    pub binary: PathBuf,
    pub file: PathBuf,
    pub cache: PathBuf,
    pub out: PathBuf,
    pub data_root: Option<PathBuf>,
    /// The jobs' working directory.
    pub workdir: PathBuf,
    pub partition: Option<String>,
    pub time: Option<String>,
    pub mem: Option<String>,
    pub cpus_per_task: usize,
    pub array_parallelism: Option<usize>,
    pub tasks: usize,
}

impl ScriptOptions {
    /// `<out>/slurm`: scripts, `logs/`, `tasks/`, `submissions/`.
    pub fn slurm_dir(&self) -> PathBuf {
        slurm_dir(&self.out)
    }
}

/// The folder of a report's Slurm files.
pub fn slurm_dir(out: &Path) -> PathBuf {
    out.join("slurm")
}

/// A task's report file.
pub fn task_report_path(slurm_dir: &Path, array_job: &str, shard: usize) -> PathBuf {
    slurm_dir
        .join("tasks")
        .join(format!("{array_job}_{shard}.json"))
}

/// A task's log file (as the items script names it).
pub fn task_log_path(slurm_dir: &Path, array_job: &str, shard: usize) -> PathBuf {
    slurm_dir
        .join("logs")
        .join(format!("items-{array_job}_{shard}.out"))
}

/// A submission's record.
pub fn submission_path(slurm_dir: &Path, id: &str) -> PathBuf {
    slurm_dir.join("submissions").join(format!("{id}.json"))
}

fn header(o: &ScriptOptions, name: &str, log: &str) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={}\n", shell_quote(name)));
    s.push_str(&format!(
        "#SBATCH --output={}\n",
        q(&o.slurm_dir().join("logs").join(log))
    ));
    s.push_str(&format!("#SBATCH --chdir={}\n", q(&o.workdir)));
    s.push_str(&format!(
        "#SBATCH --cpus-per-task={}\n",
        o.cpus_per_task.max(1)
    ));
    s.push_str("#SBATCH --ntasks=1\n");
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={}\n", shell_quote(p)));
    }
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={}\n", shell_quote(t)));
    }
    if let Some(m) = &o.mem {
        s.push_str(&format!("#SBATCH --mem={}\n", shell_quote(m)));
    }
    s
}

fn common_args(o: &ScriptOptions) -> String {
    let mut s = format!("--cache {}", q(&o.cache));
    if let Some(d) = &o.data_root {
        s.push_str(&format!(" --data-root {}", q(d)));
    }
    s
}

/// The start of every job's commands: unset variables are errors, and one worker
/// thread per allocated CPU.
const PREAMBLE: &str = "set -u\n\
# One worker thread per allocated CPU.\n\
export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n";

/// A job script: `head` (its `#SBATCH` lines), the comment `about`, the preamble, then
/// `exec <binary> <command>`.
fn job_script(o: &ScriptOptions, head: String, about: &str, command: &str) -> String {
    let mut s = head;
    s.push_str(about);
    s.push_str(PREAMBLE);
    s.push_str(&format!("exec {} {command}", q(&o.binary)));
    s
}

/// The job array: task `i` computes shard `i` of `tasks`.
pub fn items_script(o: &ScriptOptions, shards: &[usize]) -> String {
    let mut head = header(o, &format!("{}-items", o.job_name), "items-%A_%a.out");
    let array = array_spec(shards, o.array_parallelism);
    head.push_str(&format!("#SBATCH --array={array}\n"));
    let about = format!(
        "#\n# shapeprint: per-item stages of {} (shard $SLURM_ARRAY_TASK_ID of {}).\n\
         # Each task publishes its entries to the shared cache; resubmitting computes only\n\
         # what is missing. Generated by `shapeprint slurm submit`.\n",
        o.file.display(),
        o.tasks
    );
    let command = format!(
        "run {} --shard \"$SLURM_ARRAY_TASK_ID/{}\" {} --jobs \"$RAYON_NUM_THREADS\" --quiet \\\n    --task-report {}\"/${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}.json\"\n",
        q(&o.file),
        o.tasks,
        common_args(o),
        q(&o.slurm_dir().join("tasks")),
    );
    job_script(o, head, &about, &command)
}

/// The final job: dataset-level stages and the report. `SHAPEPRINT_SLURM_ARRAY` names
/// the array job it follows (empty when the submission had no array).
pub fn final_script(o: &ScriptOptions) -> String {
    let head = header(o, &format!("{}-final", o.job_name), "final-%j.out");
    let about = format!(
        "#\n# shapeprint: dataset-level stages and the report of {}.\n\
         # Submitted with --dependency=afterany:<array job> and\n\
         # --export=ALL,SHAPEPRINT_SLURM_ARRAY=<array job>. Generated by `shapeprint slurm submit`.\n",
        o.file.display()
    );
    let command = format!(
        "slurm finish {} {} --out {} --jobs \"$RAYON_NUM_THREADS\" \\\n    --array-job \"${{SHAPEPRINT_SLURM_ARRAY:-}}\"\n",
        q(&o.file),
        common_args(o),
        q(&o.out),
    );
    job_script(o, head, &about, &command)
}

/// What an array task writes when it ends (its own failures included).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TaskReport {
    pub shard: usize,
    pub tasks: usize,
    /// e.g. `slurm 1234_2`.
    pub origin: String,
    pub host: String,
    pub seconds: f64,
    pub stats: Vec<StageStats>,
    pub failures: Vec<Failure>,
}

/// One submission, as recorded in `<out>/slurm/submissions/<id>.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Submission {
    pub experiment: String,
    pub file: PathBuf,
    pub tasks: usize,
    /// The shards the array computes.
    pub shards: Vec<usize>,
    pub array_job: Option<String>,
    pub final_job: Option<String>,
    pub unix_time: u64,
    /// Items with missing per-item work at submission.
    pub items: usize,
}

/// Why a task's log says it ended early, if it says so (slurmstepd's own lines).
pub fn log_reason(log: &str) -> Option<String> {
    let lines: Vec<&str> = log.lines().collect();
    let find = |pat: &[&str]| {
        lines
            .iter()
            .rev()
            .find(|l| {
                let u = l.to_ascii_uppercase();
                pat.iter().any(|p| u.contains(p))
            })
            .map(|l| l.trim().to_string())
    };
    if let Some(l) = find(&["DUE TO TIME LIMIT"]) {
        return Some(format!("time limit reached ({l})"));
    }
    if let Some(l) = find(&["OOM-KILL", "OUT OF MEMORY", "OUT-OF-MEMORY"]) {
        return Some(format!("out of memory ({l})"));
    }
    if let Some(l) = find(&["NODE FAIL", "DUE TO NODE"]) {
        return Some(format!("node failure ({l})"));
    }
    if let Some(l) = find(&["CANCELLED AT", "CANCELLED"]) {
        return Some(format!("cancelled ({l})"));
    }
    find(&["ERROR"])
}

/// The excuses of a final job: for each item whose array work is missing, why.
/// `reports[shard]` is the task's report if it wrote one, `logs[shard]` its log.
pub fn excuses(
    exp: &Experiment,
    plan: &Plan,
    sub: Option<&Submission>,
    reports: &HashMap<usize, TaskReport>,
    logs: &HashMap<usize, String>,
) -> ItemExcuses {
    let mut reasons = HashMap::new();
    let tasks = sub.map(|s| s.tasks).unwrap_or(1).max(1);
    let job = sub.and_then(|s| s.array_job.clone()).unwrap_or_default();
    let submitted: BTreeSet<usize> = sub
        .map(|s| s.shards.iter().copied().collect())
        .unwrap_or_default();
    for (id, n) in plan.nodes.iter().enumerate() {
        if !is_array_node(exp, plan, id) {
            continue;
        }
        let Some(item) = n.item else { continue };
        let ds = &plan.datasets[n.dataset];
        let path = ds.items[item].path.clone();
        if reasons.contains_key(&path) {
            continue;
        }
        let shard = shard_of(item, tasks);
        let task = format!("array task {job}_{shard}");
        let reason = if !submitted.contains(&shard) {
            format!(
                "no array task of this submission computes shard {shard} of {tasks} (it was cached when submitted; evicted since?)"
            )
        } else if let Some(r) = reports.get(&shard) {
            match r.failures.iter().find(|f| f.file.as_ref() == Some(&path)) {
                Some(f) => format!("{task} [{}]: {}", f.stage, f.reason),
                None => format!("{task} finished without publishing it"),
            }
        } else {
            match logs.get(&shard) {
                None => format!("{task} did not run (no log: cancelled before it started?)"),
                Some(l) => match log_reason(l) {
                    Some(why) => format!("{task} did not finish: {why}"),
                    None => format!("{task} did not finish (no report; see its log)"),
                },
            }
        };
        reasons.insert(path, reason);
    }
    ItemExcuses {
        reasons,
        default: "not computed by the array tasks".to_string(),
    }
}

/// A job's (or array task's) state as `squeue` prints it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobState {
    Queued,
    Running,
    /// No longer in the queue (finished, failed or cancelled).
    Gone,
}

impl JobState {
    /// From squeue's `%T` (long state names).
    pub fn from_squeue(s: &str) -> JobState {
        match s.trim() {
            "PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_HOLD" | "RESV_DEL_HOLD"
            | "SUSPENDED" | "STOPPED" => JobState::Queued,
            "RUNNING" | "COMPLETING" | "SIGNALING" | "STAGE_OUT" | "RESIZING" => JobState::Running,
            _ => JobState::Gone,
        }
    }
}

/// Parse `squeue -h -r -o '%i|%T'` lines: `1234_2|RUNNING` (array task), `1235|PENDING`.
/// A pending array's unexpanded line (`1234_[3-5]|PENDING`) gives each listed task.
pub fn parse_squeue(text: &str) -> HashMap<String, JobState> {
    let mut out = HashMap::new();
    for line in text.lines() {
        let Some((id, st)) = line.trim().split_once('|') else {
            continue;
        };
        let state = JobState::from_squeue(st);
        if let Some((job, rest)) = id.split_once("_[") {
            let list = rest.trim_end_matches(']');
            let list = list.split('%').next().unwrap_or("");
            for part in list.split(',') {
                let (a, b) = part.split_once('-').unwrap_or((part, part));
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    for t in a..=b {
                        out.insert(format!("{job}_{t}"), state);
                    }
                }
            }
        } else {
            out.insert(id.to_string(), state);
        }
    }
    out
}

/// One stage's line of `slurm status`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StatusRow {
    pub stage: String,
    pub total: usize,
    pub done: usize,
    pub running: usize,
    pub queued: usize,
    pub failed: usize,
    /// Missing and no job in the queue will compute it.
    pub missing: usize,
}

/// Per stage: done from the cache; missing nodes split by the state of the job that
/// computes them (the array task of their shard, or the final job).
pub fn status(
    exp: &Experiment,
    plan: &Plan,
    cache: &Cache,
    sub: Option<&Submission>,
    queue: &HashMap<String, JobState>,
) -> Vec<StatusRow> {
    let mut rows = stage_rows(exp, |stage| StatusRow {
        stage,
        ..Default::default()
    });
    let state_of = |id: &Option<String>| -> JobState {
        id.as_ref()
            .and_then(|j| queue.get(j).copied())
            .unwrap_or(JobState::Gone)
    };
    let final_state = sub
        .map(|s| state_of(&s.final_job))
        .unwrap_or(JobState::Gone);
    let available = crate::plan::available(exp, plan, cache);
    for (id, n) in plan.nodes.iter().enumerate() {
        let r = &mut rows[n.stage];
        r.total += 1;
        if available[id] {
            r.done += 1;
            continue;
        }
        let array = is_array_node(exp, plan, id);
        let state = match (sub, array, n.item) {
            (Some(s), true, Some(item)) => {
                let shard = shard_of(item, s.tasks);
                if !s.shards.contains(&shard) {
                    JobState::Gone
                } else {
                    let task = s.array_job.as_ref().map(|j| format!("{j}_{shard}"));
                    match state_of(&task) {
                        JobState::Gone => {
                            // Its task ended: it failed, or died without publishing.
                            r.failed += 1;
                            continue;
                        }
                        other => other,
                    }
                }
            }
            (Some(_), _, _) => final_state,
            (None, _, _) => JobState::Gone,
        };
        match state {
            JobState::Running => r.running += 1,
            JobState::Queued => r.queued += 1,
            JobState::Gone => r.missing += 1,
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_runs() {
        assert_eq!(array_spec(&[0, 1, 2, 3], None), "0-3");
        assert_eq!(array_spec(&[0, 2, 3, 4, 7], Some(2)), "0,2-4,7%2");
        assert_eq!(array_spec(&[5], None), "5");
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(shell_quote("/a/b.toml"), "/a/b.toml");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(shell_quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn log_reasons_name_what_killed_the_task() {
        let cancelled =
            "loading\nslurmstepd: error: *** JOB 12 ON vm CANCELLED AT 2026-12-13T09:00:00 ***\n";
        assert!(log_reason(cancelled).is_some_and(|r| r.starts_with("cancelled")));
        let time = "slurmstepd: error: *** JOB 12 ON vm CANCELLED AT 2026-12-13T09:00:00 DUE TO TIME LIMIT ***";
        assert!(log_reason(time).is_some_and(|r| r.starts_with("time limit")));
        let oom = "slurmstepd: error: Detected 1 oom-kill event(s) in StepId=12.batch.";
        assert!(log_reason(oom).is_some_and(|r| r.starts_with("out of memory")));
        assert_eq!(log_reason("all fine\n"), None);
        assert_eq!(
            log_reason("x\nerror: disk full\n").as_deref(),
            Some("error: disk full")
        );
    }

    #[test]
    fn squeue_lines() {
        let q = parse_squeue("12_0|RUNNING\n12_[2-3,5%2]|PENDING\n13|PENDING\n");
        assert_eq!(q.get("12_0"), Some(&JobState::Running));
        assert_eq!(q.get("12_2"), Some(&JobState::Queued));
        assert_eq!(q.get("12_3"), Some(&JobState::Queued));
        assert_eq!(q.get("12_4"), None);
        assert_eq!(q.get("12_5"), Some(&JobState::Queued));
        assert_eq!(q.get("13"), Some(&JobState::Queued));
    }

    #[test]
    fn shards_match_run_shard() {
        // `run --shard i/N` computes items with index % N == i.
        assert_eq!(shard_of(0, 4), 0);
        assert_eq!(shard_of(6, 4), 2);
        assert_eq!(shard_of(3, 1), 0);
        assert_eq!(shard_of(3, 0), 0);
    }
}
