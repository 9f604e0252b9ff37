//! `shapeprint slurm submit | status | finish`: run an experiment on a Slurm cluster,
//! with the shared cache as the only state (see `shapeprint::slurm` for the design).

// The options every slurm subcommand shares: those of `run`.
use super::common::ExperimentPlace as Where;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use shapeprint::experiment::cache::Cache;
use shapeprint::slurm::{self, ScriptOptions, Submission, TaskReport};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

/// Run an experiment on Slurm: a job array computes the per-shape stages (operator,
/// spectrum, descriptor) into a cache on a shared file system, then one job computes
/// the dataset-level stages (dictionary, encodings, distances, scores) and writes the
/// report. Resubmitting computes only what is missing.
#[derive(Debug, Subcommand)]
pub enum SlurmCommand {
    /// Plan, skip what is cached, write the batch scripts and submit them.
    Submit(SubmitArgs),
    /// How many entries of each stage are done, running, queued, failed.
    Status(StatusArgs),
    /// The final job's command: dataset-level stages and the report, after the array.
    Finish(FinishArgs),
}

/// Submit an experiment to Slurm.
///
/// Writes <out>/slurm/items.sbatch (a job array; task I runs `shapeprint run FILE
/// --shard I/N`) and <out>/slurm/final.sbatch (runs `shapeprint slurm finish` once every
/// array task has ended), submits them with sbatch and prints the job ids. Only the
/// shards that miss something are submitted; when every entry is cached, nothing is.
/// Arguments after `--` go to every sbatch call (e.g. `-- --account=lab --qos=short`).
#[derive(Debug, Args)]
pub struct SubmitArgs {
    #[command(flatten)]
    pub at: Where,
    /// Partition (sbatch --partition).
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// At most N array tasks run at once (sbatch --array=...%N).
    #[arg(long, value_name = "N")]
    pub array_parallelism: Option<usize>,
    /// Split the per-shape work into N array tasks (shard I takes the shapes whose index
    /// in the dataset is I mod N). Resubmit with the same N to rerun exactly the shards
    /// that failed.
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub tasks: usize,
    /// Time limit per job (sbatch --time), e.g. 01:00:00.
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// Memory per job (sbatch --mem), e.g. 4G.
    #[arg(long, value_name = "SIZE")]
    pub mem: Option<String>,
    /// CPUs per job (sbatch --cpus-per-task); each job runs that many worker threads.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub cpus_per_task: usize,
    /// The shapeprint binary the jobs run (default: this one).
    #[arg(long, value_name = "PATH")]
    pub binary: Option<PathBuf>,
    /// Write the scripts, print the sbatch commands, submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Extra sbatch arguments, after `--`.
    #[arg(last = true, value_name = "SBATCH_ARGS")]
    pub sbatch_args: Vec<String>,
}

/// Show a cluster run's progress from the cache and the queue.
#[derive(Debug, Args)]
pub struct StatusArgs {
    #[command(flatten)]
    pub at: Where,
}

/// The final job of a submission (what final.sbatch runs).
///
/// Computes the dataset-level stages and writes the report like `run`, but computes no
/// per-shape stage itself: a shape an array task did not publish is listed as failed,
/// with the reason from the task's report or log. Exit status 1 if anything failed.
#[derive(Debug, Args)]
pub struct FinishArgs {
    #[command(flatten)]
    pub at: Where,
    /// The array job this submission ran (empty: none).
    #[arg(long, value_name = "ID", default_value = "")]
    pub array_job: String,
    /// Worker threads.
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
}

pub fn run(cmd: SlurmCommand) -> Result<ExitCode> {
    match cmd {
        SlurmCommand::Submit(a) => submit(a),
        SlurmCommand::Status(a) => status(a),
        SlurmCommand::Finish(a) => finish(a),
    }
}

struct Loaded {
    exp: shapeprint::experiment::Experiment,
    cache_dir: PathBuf,
    out: PathBuf,
    data_root: Option<PathBuf>,
    file: PathBuf,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

fn load(w: &Where) -> Result<std::result::Result<Loaded, ExitCode>> {
    let data_root = w.data_root.as_deref().map(absolute).transpose()?;
    let exp = match w.load(data_root.clone()) {
        Ok(exp) => exp,
        Err(code) => return Ok(Err(code)),
    };
    let cache_dir = absolute(&w.cache_dir())?;
    let out = absolute(&w.out_dir(&exp))?;
    let file = absolute(&w.file)?;
    Ok(Ok(Loaded {
        exp,
        cache_dir,
        out,
        data_root,
        file,
    }))
}

fn now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

fn write(path: &Path, text: &str) -> Result<()> {
    if let Some(d) = path.parent() {
        shapeprint::io_util::create_dir_all(d)?;
    }
    shapeprint::io_util::write_atomic(path, text.as_bytes())?;
    Ok(())
}

fn write_submission(dir: &Path, id: &str, s: &Submission) -> Result<()> {
    let text = serde_json::to_string_pretty(s).context("encoding the submission record")?;
    write(&slurm::submission_path(dir, id), &text)
}

/// `sbatch --parsable ARGS SCRIPT` → the job id.
fn sbatch(args: &[String], script: &Path) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .context(
            "running sbatch (is this a Slurm submit host? --dry-run only writes the scripts)",
        )?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    // `--parsable` prints `id` or `id;cluster`.
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: {:?}", text.trim());
    }
    Ok(id)
}

fn print_counts(p: &slurm::Pending) {
    outln!(
        "{:>12}  {:>6}  {:>6}  {:>7}  runs in",
        "stage",
        "total",
        "cached",
        "missing"
    );
    for s in &p.stages {
        outln!(
            "{:>12}  {:>6}  {:>6}  {:>7}  {}",
            s.stage,
            s.total,
            s.done,
            s.total - s.done,
            if s.per_item { "array" } else { "final job" }
        );
    }
}

fn submit(a: SubmitArgs) -> Result<ExitCode> {
    let l = match load(&a.at)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    if a.tasks == 0 {
        bail!("--tasks: expected a positive number of array tasks, got 0");
    }
    if a.array_parallelism == Some(0) {
        bail!("--array-parallelism: expected a positive number, got 0");
    }
    let plan = shapeprint::experiment::plan::build(&l.exp, &l.cache_dir)
        .with_context(|| format!("planning {}", l.file.display()))?;
    let cache = Cache::existing(&l.cache_dir);
    let p = slurm::pending(&l.exp, &plan, &cache, a.tasks);
    print_counts(&p);
    if p.is_complete() {
        outln!(
            "nothing to submit: every entry of {} is in the cache {}",
            l.file.display(),
            l.cache_dir.display()
        );
        outln!(
            "(`shapeprint run {}` writes the report from the cache)",
            a.at.file.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let binary = match &a.binary {
        Some(b) => absolute(b)?,
        None => std::env::current_exe().context("locating the shapeprint binary (use --binary)")?,
    };
    let o = ScriptOptions {
        job_name: format!("sp-{}", l.exp.name),
        binary,
        file: l.file.clone(),
        cache: l.cache_dir.clone(),
        out: l.out.clone(),
        data_root: l.data_root.clone(),
        workdir: absolute(Path::new("."))?,
        partition: a.partition.clone(),
        time: a.time.clone(),
        mem: a.mem.clone(),
        cpus_per_task: a.cpus_per_task.max(1),
        array_parallelism: a.array_parallelism,
        tasks: a.tasks,
    };
    let dir = o.slurm_dir();
    for sub in ["logs", "tasks", "submissions"] {
        shapeprint::io_util::create_dir_all(&dir.join(sub))?;
    }
    let items = dir.join("items.sbatch");
    let fin = dir.join("final.sbatch");
    if !p.shards.is_empty() {
        write(&items, &slurm::items_script(&o, &p.shards))?;
    }
    write(&fin, &slurm::final_script(&o))?;
    outln!(
        "{} shape(s) to compute in {} of {} shard(s); scripts in {}",
        p.items.len(),
        p.shards.len(),
        a.tasks,
        dir.display()
    );
    let extra = a.sbatch_args.join(" ");
    if a.dry_run {
        if !p.shards.is_empty() {
            outln!("would run: sbatch --parsable {extra} {}", items.display());
        }
        outln!(
            "would run: sbatch --parsable{} --export=ALL,SHAPEPRINT_SLURM_ARRAY=<array job> {extra} {}",
            if p.shards.is_empty() {
                ""
            } else {
                " --dependency=afterany:<array job>"
            },
            fin.display()
        );
        outln!("dry run: nothing submitted");
        return Ok(ExitCode::SUCCESS);
    }
    let mut record = Submission {
        experiment: l.exp.name.clone(),
        file: l.file.clone(),
        tasks: a.tasks,
        shards: p.shards.clone(),
        array_job: None,
        final_job: None,
        unix_time: now(),
        items: p.items.len(),
    };
    let mut final_args = Vec::new();
    if !p.shards.is_empty() {
        let id = sbatch(&a.sbatch_args, &items)?;
        outln!(
            "submitted array job {id} (tasks {})",
            slurm::array_spec(&p.shards, a.array_parallelism)
        );
        record.array_job = Some(id.clone());
        write_submission(&dir, &id, &record)?;
        final_args.push(format!("--dependency=afterany:{id}"));
        final_args.push(format!("--export=ALL,SHAPEPRINT_SLURM_ARRAY={id}"));
    } else {
        final_args.push("--export=ALL,SHAPEPRINT_SLURM_ARRAY=".to_string());
    }
    final_args.extend(a.sbatch_args.iter().cloned());
    let fid = match sbatch(&final_args, &fin) {
        Ok(id) => id,
        Err(e) => {
            if let Some(arr) = &record.array_job {
                eprintln!(
                    "error: the array job {arr} is submitted but the final job is not; \
                     when it ends, resubmit the same command (it submits only what is missing)"
                );
            }
            return Err(e);
        }
    };
    outln!("submitted final job {fid} (report: {})", l.out.display());
    record.final_job = Some(fid.clone());
    write_submission(&dir, record.array_job.as_deref().unwrap_or(&fid), &record)?;
    outln!("watch: shapeprint slurm status {}", a.at.file.display());
    Ok(ExitCode::SUCCESS)
}

/// Every submission record of a report folder, oldest first.
fn submissions(dir: &Path) -> Vec<Submission> {
    let mut out: Vec<Submission> = std::fs::read_dir(dir.join("submissions"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read(e.path()).ok())
        .filter_map(|b| serde_json::from_slice(&b).ok())
        .collect();
    out.sort_by_key(|s: &Submission| s.unix_time);
    out
}

/// The queue's jobs of this user, by id (`None` if squeue is unavailable).
fn queue() -> Option<HashMap<String, slurm::JobState>> {
    let out = Command::new("squeue")
        .args(["-h", "-r", "--me", "-o", "%i|%T"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| slurm::parse_squeue(&String::from_utf8_lossy(&out.stdout)))
}

/// sacct's state of ended jobs, where accounting is enabled.
fn sacct(job: &str) -> Option<Vec<(String, String)>> {
    let out = Command::new("sacct")
        .args(["-n", "-X", "-P", "-o", "JobID,State", "-j", job])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_once('|'))
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect(),
    )
}

fn status(a: StatusArgs) -> Result<ExitCode> {
    let l = match load(&a.at)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let plan = shapeprint::experiment::plan::build(&l.exp, &l.cache_dir)
        .with_context(|| format!("planning {}", l.file.display()))?;
    let cache = Cache::existing(&l.cache_dir);
    let dir = slurm::slurm_dir(&l.out);
    let subs = submissions(&dir);
    let last = subs.last();
    let q = queue();
    if q.is_none() {
        eprintln!("note: squeue is not available here: running/queued come from the cache only");
    }
    let q = q.unwrap_or_default();
    let rows = slurm::status(&l.exp, &plan, &cache, last, &q);
    outln!(
        "{:>12}  {:>6}  {:>6}  {:>7}  {:>6}  {:>6}  {:>7}",
        "stage",
        "total",
        "done",
        "running",
        "queued",
        "failed",
        "missing"
    );
    for r in &rows {
        outln!(
            "{:>12}  {:>6}  {:>6}  {:>7}  {:>6}  {:>6}  {:>7}",
            r.stage,
            r.total,
            r.done,
            r.running,
            r.queued,
            r.failed,
            r.missing
        );
    }
    match last {
        None => outln!("no submission recorded in {}", dir.display()),
        Some(s) => {
            if let Some(arr) = &s.array_job {
                let mut by = [0usize; 3];
                for sh in &s.shards {
                    match q.get(&format!("{arr}_{sh}")) {
                        Some(slurm::JobState::Queued) => by[0] += 1,
                        Some(slurm::JobState::Running) => by[1] += 1,
                        _ => by[2] += 1,
                    }
                }
                outln!(
                    "array job {arr}: {} task(s) queued, {} running, {} ended (shards {} of {})",
                    by[0],
                    by[1],
                    by[2],
                    slurm::array_spec(&s.shards, None),
                    s.tasks
                );
                if let Some(states) = sacct(arr) {
                    let bad: Vec<String> = states
                        .iter()
                        .filter(|(_, st)| {
                            !st.starts_with("COMPLETED")
                                && !st.starts_with("RUNNING")
                                && !st.starts_with("PENDING")
                        })
                        .map(|(j, st)| format!("{j} {st}"))
                        .collect();
                    if !bad.is_empty() {
                        outln!("  ended badly (sacct): {}", bad.join(", "));
                    }
                }
            }
            if let Some(f) = &s.final_job {
                let st = match q.get(f) {
                    Some(slurm::JobState::Queued) => "queued",
                    Some(slurm::JobState::Running) => "running",
                    _ => "ended",
                };
                outln!(
                    "final job {f}: {st} (log: {})",
                    dir.join("logs").join(format!("final-{f}.out")).display()
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn finish(a: FinishArgs) -> Result<ExitCode> {
    let l = match load(&a.at)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let dir = slurm::slurm_dir(&l.out);
    let job = a.array_job.trim();
    let sub: Option<Submission> = if job.is_empty() {
        None
    } else {
        let p = slurm::submission_path(&dir, job);
        match std::fs::read(&p)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
        {
            Some(s) => Some(s),
            None => {
                eprintln!("warning: {}: no readable submission record", p.display());
                None
            }
        }
    };
    let mut reports: HashMap<usize, TaskReport> = HashMap::new();
    let mut logs: HashMap<usize, String> = HashMap::new();
    if let Some(s) = &sub {
        for &sh in &s.shards {
            if let Some(r) = std::fs::read(slurm::task_report_path(&dir, job, sh))
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok())
            {
                reports.insert(sh, r);
            }
            if let Ok(t) = std::fs::read_to_string(slurm::task_log_path(&dir, job, sh)) {
                logs.insert(sh, t);
            }
        }
    }
    let plan = shapeprint::experiment::plan::build(&l.exp, &l.cache_dir)
        .with_context(|| format!("planning {}", l.file.display()))?;
    let excuses = slurm::excuses(&l.exp, &plan, sub.as_ref(), &reports, &logs);
    let opts = shapeprint::experiment::RunOptions {
        jobs: a.jobs,
        cache_dir: l.cache_dir.clone(),
        out_dir: Some(l.out.clone()),
        progress: true,
        origin: super::run::origin_label(),
        excuses: Some(excuses),
        ..Default::default()
    };
    let outcome = shapeprint::experiment::run(&l.exp, &opts)
        .with_context(|| format!("running {}", l.file.display()))?;
    super::run::print_outcome(&outcome);
    if !reports.is_empty() {
        let secs: f64 = reports.values().map(|r| r.seconds).sum();
        eprintln!(
            "{} array task report(s): {:.1} s of task time in all",
            reports.len(),
            secs
        );
    }
    eprintln!("report: {}", l.out.display());
    Ok(if outcome.failures.is_empty() && !outcome.aborted {
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "resubmit `shapeprint slurm submit {}` to compute what is missing",
            a.at.file.display()
        );
        ExitCode::from(1)
    })
}
