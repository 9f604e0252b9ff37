//! The executor: computes the needed nodes of a plan stage by stage, per-item nodes
//! in parallel (rayon), reading what the cache holds, publishing what it computes,
//! then writes the report files and the manifest.
//!
//! Determinism: every value is a pure function of its inputs; dataset-level stages get
//! their per-item inputs in dataset order; report rows are in cell order. The thread
//! count therefore changes only the manifest's timings.

use super::cache::{Cache, CacheError, Lookup, Origin, Record};
use super::plan::{self, NodeInput, Plan, PlanError};
use super::schema::Experiment;
use super::stage::{Ctx, ExcludedItem, Input, InputError, Items, ReportCtx, Scope, Value};
use shapeprint_numerics::io_util::PathError;
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Thread-pool size (None: rayon's default, the number of cores).
    pub jobs: Option<usize>,
    pub fail_fast: bool,
    pub cache_dir: PathBuf,
    /// Report folder (None: nothing is written, e.g. for a shard).
    pub out_dir: Option<PathBuf>,
    /// `(i, n)`: compute only per-item nodes of items with index % n == i, then stop.
    pub shard: Option<(usize, usize)>,
    /// Draw progress bars / lines on stderr.
    pub progress: bool,
    /// Who this run is, recorded beside every entry it computes (`local`, `slurm 12_3`).
    pub origin: String,
    /// Compute no per-item node that needs only per-item inputs: each missing one fails
    /// with its item's excuse (a cluster run's final job, whose array tasks computed
    /// these nodes or failed to).
    pub excuses: Option<ItemExcuses>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: None,
            fail_fast: false,
            cache_dir: PathBuf::from("cache"),
            out_dir: None,
            shard: None,
            progress: false,
            origin: "local".to_string(),
            excuses: None,
        }
    }
}

/// Why per-item nodes are missing, by item file (see [`RunOptions::excuses`]).
#[derive(Debug, Clone, Default)]
pub struct ItemExcuses {
    pub reasons: HashMap<PathBuf, String>,
    /// For items without a reason of their own.
    pub default: String,
}

/// Errors that stop a run (as opposed to per-item failures).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Path(#[from] PathError),
    #[error("cannot start a pool of {0} threads: {1}")]
    Pool(usize, String),
    #[error("shard {0}/{1}: expected 0 <= I < N")]
    BadShard(usize, usize),
}

/// Counters of one stage in one run.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(default)]
pub struct StageStats {
    pub stage: String,
    /// Entries computed (and published) in this run.
    pub computed: usize,
    /// Entries the cache already held (read, or not needed because nothing downstream
    /// had to be computed).
    pub cached: usize,
    pub failed: usize,
    /// Not computed because an input failed.
    pub skipped: usize,
    pub total: usize,
    pub seconds: f64,
    /// Whether the stage's values were written to the cache (false: computed by the
    /// stages that read them, `[cache] persist`).
    #[serde(default = "stored_default")]
    pub stored: bool,
}

fn stored_default() -> bool {
    true
}

/// One failed node.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Failure {
    pub stage: String,
    /// The item's file (per-item stages).
    pub file: Option<PathBuf>,
    pub dataset: String,
    pub reason: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.file {
            Some(p) => write!(f, "{} [{}]: {}", p.display(), self.stage, self.reason),
            None => write!(
                f,
                "dataset {} [{}]: {}",
                self.dataset, self.stage, self.reason
            ),
        }
    }
}

/// The result of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOutcome {
    pub stats: Vec<StageStats>,
    pub failures: Vec<Failure>,
    /// Corrupt entries found (and recomputed).
    pub corrupt: Vec<String>,
    pub aborted: bool,
    /// Report files written.
    pub written: Vec<PathBuf>,
    /// Size of the run's thread pool (recorded in the manifest as `threads`).
    pub threads: usize,
    /// Shapes left out of a dataset (`[dataset] on_failure = "exclude"`) because one of
    /// their per-shape stages failed, by dataset name.
    pub excluded: Vec<(String, ExcludedItem)>,
    /// Why the dataset-level stages did not run: some per-shape stage failed and a
    /// dataset with failures is strict (the message names the option).
    pub stopped: Option<String>,
}

impl RunOutcome {
    pub fn stage(&self, name: &str) -> Option<&StageStats> {
        self.stats.iter().find(|s| s.stage == name)
    }
    pub fn computed_total(&self) -> usize {
        self.stats.iter().map(|s| s.computed).sum()
    }
}

enum Fail {
    Failed,
    Skipped,
    Aborted,
}

struct Counters {
    computed: AtomicUsize,
    cached: AtomicUsize,
    failed: AtomicUsize,
    skipped: AtomicUsize,
}

struct Runner<'a> {
    exp: &'a Experiment,
    plan: &'a Plan,
    cache: &'a Cache,
    memo: Mutex<HashMap<usize, Value>>,
    done_bad: Mutex<HashMap<usize, bool>>, // node -> true if failed (false if skipped)
    computing: Vec<bool>,
    counters: Vec<Counters>,
    failures: Mutex<Vec<(usize, Failure)>>,
    corrupt: Mutex<Vec<String>>,
    abort: AtomicBool,
    fail_fast: bool,
    origin: String,
    host: String,
    excuses: Option<ItemExcuses>,
    /// Per node: how many computing nodes still have to read its value.
    remaining: Vec<AtomicUsize>,
    /// Per node: its value is kept to the end (final stages, for the report).
    keep: Vec<bool>,
    /// Per node: computed and published by this run.
    published: Vec<AtomicBool>,
    /// Print each failure as it happens (above the current progress bar).
    progress: bool,
    bar: Mutex<Option<indicatif::ProgressBar>>,
}

/// This machine's host name (for provenance; empty if unknown).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default()
}

impl Runner<'_> {
    /// Node `id`'s value: remembered, read from the cache, or computed (after its inputs)
    /// and stored.
    fn obtain(&self, id: usize) -> Result<Value, Fail> {
        if let Some(known) = self.known(id) {
            return known;
        }
        if let Some(v) = self.cached(id) {
            return Ok(v);
        }
        if self.abort.load(Ordering::Relaxed) {
            return Err(Fail::Aborted);
        }
        let n = &self.plan.nodes[id];
        // Inputs: single ones now, per-item lists when the stage fetches them.
        let input_failed = AtomicBool::new(false);
        let fetch = |i: usize| self.fetch_item(i, &input_failed);
        let inputs = self.gather(id, &fetch)?;
        let ds = &self.plan.datasets[n.dataset];
        let item = n.item.map(|i| &ds.items[i]);
        let file = || item.map(|i| i.path.clone());
        if let Some(reason) = self.excused(id) {
            return Err(self.fail(id, file(), reason));
        }
        let ctx = Ctx {
            dataset: ds,
            item,
            seed: n.seed,
            precision: self.exp.cache.precision,
            inputs: &inputs,
        };
        let st = &self.exp.pipeline.stages[n.stage];
        let t0 = Instant::now();
        let computed = st.compute(&self.exp.cells[n.cell].params[n.stage].0, &ctx);
        if input_failed.load(Ordering::Relaxed) {
            return Err(if self.abort.load(Ordering::Relaxed) {
                Fail::Aborted
            } else {
                self.skip(id)
            });
        }
        let seconds = t0.elapsed().as_secs_f64();
        let result = match computed {
            Err(e) => Err(e.to_string()),
            Ok(v) if !self.exp.stores(n.stage) => {
                self.publish_derived(id, seconds);
                return Ok(v);
            }
            Ok(v) => self.store(id, &v, seconds).map(|()| v),
        };
        match result {
            Ok(v) => {
                self.counters[n.stage]
                    .computed
                    .fetch_add(1, Ordering::Relaxed);
                self.published[id].store(true, Ordering::Release);
                self.remember(id, &v);
                Ok(v)
            }
            Err(reason) => Err(self.fail(id, file(), reason)),
        }
    }

    /// What this run already knows of node `id`: its remembered value, or that it failed
    /// or was skipped.
    fn known(&self, id: usize) -> Option<Result<Value, Fail>> {
        if let Some(v) = self.memo.lock().map(|m| m.get(&id).cloned()).ok().flatten() {
            return Some(Ok(v));
        }
        let failed = self
            .done_bad
            .lock()
            .ok()
            .and_then(|m| m.get(&id).copied())?;
        Some(Err(if failed { Fail::Failed } else { Fail::Skipped }))
    }

    /// Node `id`'s cache entry, decoded; `None` for a derived node, a miss, or a corrupt
    /// entry (noted, then recomputed). A computing node skips the lookup until it is
    /// published (then it is read back: per-item values are not kept in memory).
    fn cached(&self, id: usize) -> Option<Value> {
        let n = &self.plan.nodes[id];
        let st = &self.exp.pipeline.stages[n.stage];
        if !self.exp.stores(n.stage)
            || (self.computing[id] && !self.published[id].load(Ordering::Acquire))
        {
            return None;
        }
        match self.cache.get(st.name(), st.version(), &n.key) {
            Lookup::Hit(bytes) => match st.decode(&bytes) {
                Ok(v) => {
                    self.counters[n.stage]
                        .cached
                        .fetch_add(1, Ordering::Relaxed);
                    self.remember(id, &v);
                    return Some(v);
                }
                Err(e) => self.note_corrupt(id, &format!("undecodable payload: {e}")),
            },
            Lookup::Corrupt(cr) => self.note_corrupt(id, &cr.to_string()),
            Lookup::Missing => {}
        }
        None
    }

    /// Node `id`'s inputs: each single input obtained (and released) now, each per-item
    /// list handed over as `fetch`. A failed single input skips the node.
    fn gather<'a>(
        &self,
        id: usize,
        fetch: &'a (dyn Fn(usize) -> Result<Value, InputError> + Sync),
    ) -> Result<Vec<Input<'a>>, Fail> {
        let n = &self.plan.nodes[id];
        let mut inputs = Vec::with_capacity(n.inputs.len());
        for inp in &n.inputs {
            match inp {
                NodeInput::One(i) => match self.obtain(*i) {
                    Ok(v) => {
                        self.release(*i);
                        inputs.push(Input::One(v));
                    }
                    Err(Fail::Aborted) => return Err(Fail::Aborted),
                    Err(_) => return Err(self.skip(id)),
                },
                NodeInput::All(v) => inputs.push(Input::All(Items {
                    nodes: v.clone(),
                    fetch,
                })),
            }
        }
        Ok(inputs)
    }

    /// The excuse of a cluster run's final job for an item-only stored node its array
    /// tasks did not compute; asked after the inputs, so an item fails once, at its first
    /// missing node.
    fn excused(&self, id: usize) -> Option<String> {
        let n = &self.plan.nodes[id];
        let ex = self.excuses.as_ref()?;
        let st = &self.exp.pipeline.stages[n.stage];
        if !(self.exp.stores(n.stage) && n.item_only && st.scope() == Scope::Item) {
            return None;
        }
        let item = n.item.map(|i| &self.plan.datasets[n.dataset].items[i]);
        let reason = item
            .and_then(|i| ex.reasons.get(&i.path))
            .unwrap_or(&ex.default);
        Some(reason.clone())
    }

    /// A derived node's value was computed: counted once, however many consumers
    /// recompute it; its provenance (who, how long) is kept like a stored entry's, for
    /// the manifest.
    fn publish_derived(&self, id: usize, seconds: f64) {
        if !self.published[id].swap(true, Ordering::AcqRel) {
            let n = &self.plan.nodes[id];
            let st = &self.exp.pipeline.stages[n.stage];
            self.counters[n.stage]
                .computed
                .fetch_add(1, Ordering::Relaxed);
            let origin = self.origin_now(seconds);
            let _ = self.cache.write_origin(st.name(), &n.key, &origin);
        }
    }

    /// Node `id`'s computed value into the cache, with its provenance and index record.
    fn store(&self, id: usize, v: &Value, seconds: f64) -> Result<(), String> {
        let n = &self.plan.nodes[id];
        let st = &self.exp.pipeline.stages[n.stage];
        let bytes = st.encode(v).map_err(|e| e.to_string())?;
        self.cache
            .put(st.name(), st.version(), &n.key, &bytes)
            .map_err(|e| format!("cannot write the cache entry: {e}"))?;
        let origin = self.origin_now(seconds);
        // Provenance only: failing to write it loses no result.
        let _ = self.cache.write_origin(st.name(), &n.key, &origin);
        let rec = Record {
            stage: st.name().to_string(),
            algorithm_version: st.version(),
            key: n.key.hex(),
            params: self.exp.cells[n.cell].params[n.stage].1.clone(),
            inputs: n.input_keys.clone(),
        };
        // The index only explains misses: failing to write it loses no result.
        let _ = self.cache.write_record(&n.identity, &rec);
        Ok(())
    }

    /// This run's provenance of a value computed in `seconds`.
    fn origin_now(&self, seconds: f64) -> Origin {
        Origin {
            by: self.origin.clone(),
            host: self.host.clone(),
            pid: std::process::id(),
            seconds,
            unix_time: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        }
    }

    /// One value of a per-item list input, for a stage's `compute`; a failed or skipped
    /// item marks the consumer's inputs as failed (it is then skipped, not failed).
    fn fetch_item(&self, id: usize, input_failed: &AtomicBool) -> Result<Value, InputError> {
        match self.obtain(id) {
            Ok(v) => {
                self.release(id);
                Ok(v)
            }
            Err(_) => {
                input_failed.store(true, Ordering::Relaxed);
                Err(InputError::Failed {
                    key: self.plan.nodes[id].key.hex(),
                })
            }
        }
    }

    /// The node is skipped because an input failed.
    fn skip(&self, id: usize) -> Fail {
        self.counters[self.plan.nodes[id].stage]
            .skipped
            .fetch_add(1, Ordering::Relaxed);
        if let Ok(mut m) = self.done_bad.lock() {
            m.insert(id, false);
        }
        Fail::Skipped
    }

    /// Keep a value for its later consumers. Per-item values are not kept (their
    /// consumers read them back from the cache): a dataset's descriptors would not fit
    /// in memory at SHREC'15 sizes. Final and dataset-level values are kept.
    fn remember(&self, id: usize, v: &Value) {
        let per_item = self.exp.pipeline.stages[self.plan.nodes[id].stage].scope() == Scope::Item;
        if (self.keep[id] || !per_item)
            && let Ok(mut m) = self.memo.lock()
        {
            m.insert(id, v.clone());
        }
    }

    /// One consumer of `id` has its value: forget it when it was the last one.
    fn release(&self, id: usize) {
        let last = self.remaining[id]
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |r| r.checked_sub(1))
            .is_ok_and(|before| before == 1);
        if last
            && !self.keep[id]
            && let Ok(mut m) = self.memo.lock()
        {
            m.remove(&id);
        }
    }

    /// Whether a per-shape node (one that needs only per-shape inputs) has failed.
    fn item_failed(&self) -> bool {
        self.failures.lock().is_ok_and(|f| {
            f.iter().any(|(id, _)| {
                self.plan.nodes[*id].item.is_some() && self.plan.nodes[*id].item_only
            })
        })
    }

    fn fail(&self, id: usize, file: Option<PathBuf>, reason: String) -> Fail {
        let n = &self.plan.nodes[id];
        let st = &self.exp.pipeline.stages[n.stage];
        self.counters[n.stage]
            .failed
            .fetch_add(1, Ordering::Relaxed);
        if self.fail_fast {
            self.abort.store(true, Ordering::Relaxed);
        }
        if let Ok(mut m) = self.done_bad.lock() {
            m.insert(id, true);
        }
        let failure = Failure {
            stage: st.name().to_string(),
            file,
            dataset: self.plan.datasets[n.dataset].name.clone(),
            reason,
        };
        if self.progress {
            let line = format!("failed: {failure}");
            match self.bar.lock().ok().and_then(|b| b.clone()) {
                Some(pb) => pb.suspend(|| eprintln!("{line}")),
                None => eprintln!("{line}"),
            }
        }
        if let Ok(mut f) = self.failures.lock() {
            f.push((id, failure));
        }
        Fail::Failed
    }

    fn note_corrupt(&self, id: usize, why: &str) {
        let n = &self.plan.nodes[id];
        let st = &self.exp.pipeline.stages[n.stage];
        let msg = format!(
            "{}: corrupt cache entry, recomputing: {why}",
            self.cache.entry_path(st.name(), &n.key).display()
        );
        if let Ok(mut c) = self.corrupt.lock() {
            c.push(msg);
        }
    }
}

/// A progress bar on stderr when `show` and stderr is a terminal, else a hidden one.
pub fn progress_bar(show: bool, total: usize, name: &str) -> indicatif::ProgressBar {
    if !show || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(total as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} {msg} ETA {eta}",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_prefix(name.to_string());
    pb
}

/// Run an experiment.
pub fn run(exp: &Experiment, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    if let Some((i, n)) = opts.shard
        && (n == 0 || i >= n)
    {
        return Err(RunError::BadShard(i, n));
    }
    let cache = Cache::open(&opts.cache_dir)?;
    if opts.progress {
        for d in &exp.datasets {
            if let Some(b) = &d.builtin
                && !shapeprint_numerics::dataset::builtin::is_materialized(b, &opts.cache_dir)
            {
                eprintln!(
                    "generating the built-in dataset `{b}` into {} (first use)",
                    opts.cache_dir.join("builtin").display()
                );
            }
        }
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = opts.jobs {
        pool = pool.num_threads(j.max(1));
    }
    let pool = pool
        .build()
        .map_err(|e| RunError::Pool(opts.jobs.unwrap_or(0), e.to_string()))?;

    let mut plan = plan::build(exp, &opts.cache_dir)?;
    let mut pass = execute(exp, &plan, &cache, &pool, opts);
    let mut excluded = Vec::new();
    let mut stopped = None;
    if pass.held_back {
        match exclusions(exp, &pass.failures) {
            Err(message) => stopped = Some(message),
            Ok(ex) => {
                plan = plan::build_excluding(exp, &opts.cache_dir, &ex)?;
                if opts.progress {
                    let n: usize = ex.iter().map(Vec::len).sum();
                    eprintln!(
                        "excluding {n} shape(s) whose per-shape stages failed (on_failure = \"exclude\")"
                    );
                }
                let second = execute(exp, &plan, &cache, &pool, opts);
                pass = merge_passes(pass, second);
                for (d, items) in ex.into_iter().enumerate() {
                    excluded.extend(items.into_iter().map(|i| (exp.datasets[d].name.clone(), i)));
                }
            }
        }
    }
    let mut outcome = RunOutcome {
        stats: pass.stats,
        failures: pass.failures,
        corrupt: pass.corrupt,
        aborted: pass.aborted,
        written: Vec::new(),
        threads: pool.current_num_threads(),
        excluded,
        stopped,
    };
    if opts.shard.is_none()
        && let Some(out) = &opts.out_dir
    {
        outcome.written = super::report::write(exp, &plan, &pass.memo, &outcome, opts, out)?;
    }
    Ok(outcome)
}

/// What one pass over a plan did.
struct Pass {
    stats: Vec<StageStats>,
    failures: Vec<Failure>,
    corrupt: Vec<String>,
    aborted: bool,
    memo: HashMap<usize, Value>,
    /// Stopped before the dataset-level stages because a per-shape stage failed.
    held_back: bool,
}

/// The shapes to exclude per dataset, if every dataset with a failed shape allows it;
/// else the message that names the option.
fn exclusions(exp: &Experiment, failures: &[Failure]) -> Result<Vec<Vec<ExcludedItem>>, String> {
    let mut out: Vec<Vec<ExcludedItem>> = vec![Vec::new(); exp.datasets.len()];
    let mut strict = 0;
    for f in failures {
        let (Some(path), Some(d)) = (
            &f.file,
            exp.datasets.iter().position(|d| d.name == f.dataset),
        ) else {
            continue;
        };
        if exp.datasets[d].on_failure != super::schema::OnFailure::Exclude {
            strict += 1;
            continue;
        }
        if !out[d].iter().any(|e| &e.path == path) {
            out[d].push(ExcludedItem {
                name: shapeprint_numerics::dataset::file_name(path),
                path: path.clone(),
                stage: f.stage.clone(),
                reason: f.reason.clone(),
            });
        }
    }
    if strict > 0 {
        return Err(format!(
            "{strict} per-shape failure(s), so the dataset-level stages (dictionaries, distances, scores) did not run: fix or remove the shapes named above, or set `on_failure = \"exclude\"` in the [dataset] section to leave them out of the training sets and the scored set (the report names them)"
        ));
    }
    Ok(out)
}

/// The counters of a first pass (which computed the per-shape stages and stopped) and
/// of the second (over the dataset without the excluded shapes), as one run's.
fn merge_passes(first: Pass, second: Pass) -> Pass {
    let mut stats = second.stats;
    for line in &mut stats {
        if let Some(f) = first.stats.iter().find(|f| f.stage == line.stage) {
            line.computed += f.computed;
            line.failed += f.failed;
            line.skipped += f.skipped;
            line.total = line.total.max(f.total);
            line.cached = line
                .total
                .saturating_sub(line.computed + line.failed + line.skipped);
            line.seconds += f.seconds;
        }
    }
    let mut corrupt = first.corrupt;
    corrupt.extend(second.corrupt);
    Pass {
        stats,
        failures: second.failures,
        corrupt,
        aborted: first.aborted || second.aborted,
        memo: second.memo,
        held_back: second.held_back,
    }
}

/// Compute the needed nodes of `plan` stage by stage. Stops before the first
/// dataset-level stage when a per-shape stage has failed (`Pass::held_back`).
fn execute(
    exp: &Experiment,
    plan: &Plan,
    cache: &Cache,
    pool: &rayon::ThreadPool,
    opts: &RunOptions,
) -> Pass {
    let needs = Needs::of(exp, plan, cache, opts);
    let runner = Runner::new(exp, plan, cache, opts, &needs);
    let finals = exp.pipeline.finals();
    let last_consumer = last_consumers(exp);
    let mut stats = Vec::new();
    let mut held_back = false;
    for (s, st) in exp.pipeline.stages.iter().enumerate() {
        // The dataset-level stages need every shape: none runs after a per-shape failure.
        if opts.shard.is_none() && st.scope() != Scope::Item && runner.item_failed() {
            held_back = true;
            break;
        }
        let Some(line) = run_stage(&runner, pool, opts, &needs.load, s) else {
            continue;
        };
        stats.push(line);
        // Free values no later stage reads (finals stay for the report).
        if let Ok(mut m) = runner.memo.lock() {
            m.retain(|id, _| {
                let t = plan.nodes[*id].stage;
                finals.contains(&t) || last_consumer[t] > s
            });
        }
        if runner.abort.load(Ordering::Relaxed) {
            break;
        }
    }
    runner.final_counters(&mut stats);
    runner.into_pass(stats, held_back)
}

/// Whether node `id` belongs to this run's shard (every node when unsharded): a shard
/// takes the per-item nodes of its items.
fn in_shard(exp: &Experiment, plan: &Plan, shard: Option<(usize, usize)>, id: usize) -> bool {
    let n = &plan.nodes[id];
    match shard {
        None => true,
        Some((i, k)) => {
            exp.pipeline.stages[n.stage].scope() == Scope::Item
                && n.item_only
                && n.item.is_some_and(|it| it % k == i)
        }
    }
}

/// Calls `f` on every node a node's inputs name.
fn for_each_input(inputs: &[NodeInput], mut f: impl FnMut(usize)) {
    for inp in inputs {
        match inp {
            NodeInput::One(i) => f(*i),
            NodeInput::All(v) => v.iter().for_each(|i| f(*i)),
        }
    }
}

/// What one pass computes and what it loads, per node.
struct Needs {
    /// The value is needed in memory (a final, or an input of a computation).
    load: Vec<bool>,
    /// The value is absent from the cache and needed: it is computed.
    computing: Vec<bool>,
    /// How many computing nodes read the value.
    consumers: Vec<usize>,
}

impl Needs {
    /// From what the run wants (the finals, or a shard's stored nodes) and what the
    /// cache holds: the computations, the values they read, and their reader counts.
    fn of(exp: &Experiment, plan: &Plan, cache: &Cache, opts: &RunOptions) -> Needs {
        let nn = plan.nodes.len();
        let stages = &exp.pipeline.stages;
        let finals = exp.pipeline.finals();
        let mut want = vec![false; nn];
        let mut load = vec![false; nn];
        for (id, n) in plan.nodes.iter().enumerate() {
            if opts.shard.is_some() {
                // A shard computes what it stores; derived values are its consumers' affair.
                want[id] = in_shard(exp, plan, opts.shard, id) && exp.stores(n.stage);
            } else if finals.contains(&n.stage) {
                want[id] = true;
                load[id] = true;
            }
        }
        // A derived node is never present: it is computed (by its consumers) when needed.
        let present: Vec<bool> = plan
            .nodes
            .iter()
            .map(|n| exp.stores(n.stage) && cache.contains(stages[n.stage].name(), &n.key))
            .collect();
        let mut computing = vec![false; nn];
        for id in (0..nn).rev() {
            if (want[id] || load[id]) && !present[id] {
                computing[id] = true;
                for_each_input(&plan.nodes[id].inputs, |i| load[i] = true);
            }
        }
        let mut consumers = vec![0usize; nn];
        for (id, n) in plan.nodes.iter().enumerate() {
            if computing[id] {
                for_each_input(&n.inputs, |i| consumers[i] += 1);
            }
        }
        Needs {
            load,
            computing,
            consumers,
        }
    }
}

/// The last stage reading each stage's values (after it, they can be freed).
fn last_consumers(exp: &Experiment) -> Vec<usize> {
    let stages = &exp.pipeline.stages;
    let mut last_consumer = vec![0usize; stages.len()];
    for (s, st) in stages.iter().enumerate() {
        for n in st.inputs() {
            if let Some(i) = exp.pipeline.stage_index(n) {
                last_consumer[i] = last_consumer[i].max(s);
            }
        }
    }
    last_consumer
}

/// Runs stage `s` over its nodes of this pass, in parallel, with a progress bar; its
/// counters. None when a shard holds no node of the stage.
fn run_stage(
    runner: &Runner<'_>,
    pool: &rayon::ThreadPool,
    opts: &RunOptions,
    load: &[bool],
    s: usize,
) -> Option<StageStats> {
    let (exp, plan) = (runner.exp, runner.plan);
    let st = &exp.pipeline.stages[s];
    let ids: Vec<usize> = plan.by_stage[s]
        .iter()
        .copied()
        .filter(|&id| in_shard(exp, plan, opts.shard, id))
        .collect();
    if opts.shard.is_some() && ids.is_empty() {
        return None;
    }
    let stored = exp.stores(s);
    let work: Vec<usize> = ids
        .iter()
        .copied()
        // Cached inputs are read by their consumers when needed, not ahead; derived
        // values are computed by their consumers.
        .filter(|&id| (runner.computing[id] && stored) || load[id] && runner.keep[id])
        .collect();
    let idle = ids.len() - work.len();
    let t0 = Instant::now();
    let pb = progress_bar(opts.progress, ids.len(), st.name());
    if let Ok(mut b) = runner.bar.lock() {
        *b = Some(pb.clone());
    }
    pb.set_position(idle as u64);
    let c = &runner.counters[s];
    let update = |pb: &indicatif::ProgressBar| {
        pb.set_message(format!(
            "cached {} computed {}",
            c.cached.load(Ordering::Relaxed) + idle,
            c.computed.load(Ordering::Relaxed)
        ));
    };
    update(&pb);
    pool.install(|| {
        use rayon::prelude::*;
        work.par_iter().for_each(|&id| {
            // Nodes already obtained as inputs of a recomputation are not recounted.
            let _ = runner.obtain(id);
            pb.inc(1);
            update(&pb);
        });
    });
    pb.finish_and_clear();
    if let Ok(mut b) = runner.bar.lock() {
        *b = None;
    }
    let secs = t0.elapsed().as_secs_f64();
    let computed = c.computed.load(Ordering::Relaxed);
    let failed = c.failed.load(Ordering::Relaxed);
    let skipped = c.skipped.load(Ordering::Relaxed);
    let cached = ids.len().saturating_sub(computed + failed + skipped);
    let line = StageStats {
        stage: st.name().to_string(),
        computed,
        cached,
        failed,
        skipped,
        total: ids.len(),
        seconds: secs,
        stored,
    };
    if opts.progress {
        print_stage_line(&line);
    }
    Some(line)
}

/// The stage's summary line on stderr.
fn print_stage_line(line: &StageStats) {
    if !line.stored {
        eprintln!(
            "{:>12}: {} total, not stored: computed by the stages that read it",
            line.stage, line.total
        );
    } else {
        let msg = format!(
            "{:>12}: {} total, {} cached, {} computed, {} failed, {} skipped, {:.2} s",
            line.stage,
            line.total,
            line.cached,
            line.computed,
            line.failed,
            line.skipped,
            line.seconds
        );
        eprintln!("{msg}");
    }
}

impl<'a> Runner<'a> {
    /// A runner for one pass: what it computes and how many readers each value has.
    fn new(
        exp: &'a Experiment,
        plan: &'a Plan,
        cache: &'a Cache,
        opts: &RunOptions,
        needs: &Needs,
    ) -> Runner<'a> {
        let finals = exp.pipeline.finals();
        let keep: Vec<bool> = plan
            .nodes
            .iter()
            .map(|n| finals.contains(&n.stage))
            .collect();
        Runner {
            exp,
            plan,
            cache,
            memo: Mutex::new(HashMap::new()),
            done_bad: Mutex::new(HashMap::new()),
            remaining: needs
                .consumers
                .iter()
                .map(|&c| AtomicUsize::new(c))
                .collect(),
            published: (0..plan.nodes.len())
                .map(|_| AtomicBool::new(false))
                .collect(),
            keep,
            computing: needs.computing.clone(),
            counters: (0..exp.pipeline.stages.len())
                .map(|_| Counters {
                    computed: AtomicUsize::new(0),
                    cached: AtomicUsize::new(0),
                    failed: AtomicUsize::new(0),
                    skipped: AtomicUsize::new(0),
                })
                .collect(),
            failures: Mutex::new(Vec::new()),
            corrupt: Mutex::new(Vec::new()),
            abort: AtomicBool::new(false),
            fail_fast: opts.fail_fast,
            origin: opts.origin.clone(),
            host: host_name(),
            excuses: opts.excuses.clone(),
            progress: opts.progress,
            bar: Mutex::new(None),
        }
    }

    /// A stage's entries can also be computed later, as inputs of a downstream node
    /// whose cached entry turned out corrupt: the counters at the end of the pass.
    fn final_counters(&self, stats: &mut [StageStats]) {
        for line in stats {
            if let Some(s) = self.exp.pipeline.stage_index(&line.stage) {
                let c = &self.counters[s];
                line.computed = c.computed.load(Ordering::Relaxed);
                line.failed = c.failed.load(Ordering::Relaxed);
                line.skipped = c.skipped.load(Ordering::Relaxed);
                line.cached = line
                    .total
                    .saturating_sub(line.computed + line.failed + line.skipped);
            }
        }
    }

    /// The pass's outcome: counters, failures in node order, corrupt entries, values.
    fn into_pass(self, stats: Vec<StageStats>, held_back: bool) -> Pass {
        let aborted = self.abort.load(Ordering::Relaxed);
        let mut failures = self
            .failures
            .into_inner()
            .unwrap_or_else(PoisonError::into_inner);
        failures.sort_by_key(|(id, _)| *id);
        let failures: Vec<Failure> = failures.into_iter().map(|(_, f)| f).collect();
        Pass {
            stats,
            failures,
            corrupt: self
                .corrupt
                .into_inner()
                .unwrap_or_else(PoisonError::into_inner),
            aborted,
            memo: self
                .memo
                .into_inner()
                .unwrap_or_else(PoisonError::into_inner),
            held_back,
        }
    }
}

/// Nodes' values outside a run (the report's viewer): read from the cache, or, for a
/// stage that is not stored, computed from its inputs read the same way. Keeps what it
/// read or computed, for a caller that asks for several values of one shape (its
/// descriptors share one spectrum).
pub struct CachedValues<'a> {
    exp: &'a Experiment,
    plan: &'a Plan,
    cache: &'a Cache,
    memo: Mutex<HashMap<usize, Value>>,
}

impl<'a> CachedValues<'a> {
    pub fn new(exp: &'a Experiment, plan: &'a Plan, cache: &'a Cache) -> Self {
        CachedValues {
            exp,
            plan,
            cache,
            memo: Mutex::new(HashMap::new()),
        }
    }

    /// The value of node `id`; None when an entry is missing or a computation fails
    /// (the viewer then leaves the field out).
    pub fn get(&self, id: usize) -> Option<Value> {
        if let Some(v) = self.memo.lock().ok().and_then(|m| m.get(&id).cloned()) {
            return Some(v);
        }
        let n = &self.plan.nodes[id];
        let st = &self.exp.pipeline.stages[n.stage];
        let value = match self.cache.get(st.name(), st.version(), &n.key) {
            Lookup::Hit(bytes) => st.decode(&bytes).ok()?,
            _ if self.exp.stores(n.stage) => return None,
            _ => self.derive(id)?,
        };
        if let Ok(mut m) = self.memo.lock() {
            m.insert(id, value.clone());
        }
        Some(value)
    }

    /// A derived node's value computed from its inputs.
    fn derive(&self, id: usize) -> Option<Value> {
        let (exp, plan) = (self.exp, self.plan);
        let n = &plan.nodes[id];
        let fetch = |i: usize| {
            self.get(i).ok_or_else(|| InputError::Failed {
                key: plan.nodes[i].key.hex(),
            })
        };
        let mut inputs = Vec::with_capacity(n.inputs.len());
        for inp in &n.inputs {
            inputs.push(match inp {
                NodeInput::One(i) => Input::One(self.get(*i)?),
                NodeInput::All(v) => Input::All(Items {
                    nodes: v.clone(),
                    fetch: &fetch,
                }),
            });
        }
        let ds = &plan.datasets[n.dataset];
        let ctx = Ctx {
            dataset: ds,
            item: n.item.map(|i| &ds.items[i]),
            seed: n.seed,
            precision: exp.cache.precision,
            inputs: &inputs,
        };
        let st = &exp.pipeline.stages[n.stage];
        st.compute(&exp.cells[n.cell].params[n.stage].0, &ctx).ok()
    }
}

/// Plan only: every node with its status, for `plan` / `plan --explain`.
pub fn explain(
    exp: &Experiment,
    cache_dir: &Path,
    verify: bool,
) -> Result<(Plan, Vec<plan::Status>), RunError> {
    let plan = plan::build(exp, cache_dir)?;
    let cache = Cache::existing(cache_dir);
    let st = (0..plan.nodes.len())
        .map(|id| plan::status(exp, &plan, &cache, id, verify))
        .collect();
    Ok((plan, st))
}

/// Every (stage, key) an experiment reaches (for `cache gc`).
pub fn reachable(
    exp: &Experiment,
    cache_dir: &Path,
) -> Result<Vec<(String, super::cache::Key)>, RunError> {
    let plan = plan::build(exp, cache_dir)?;
    Ok(plan
        .nodes
        .iter()
        .map(|n| (exp.pipeline.stages[n.stage].name().to_string(), n.key))
        .collect())
}

/// The values of a cell's final stages, with the report context.
pub fn final_values<'m>(
    exp: &Experiment,
    plan: &Plan,
    memo: &'m HashMap<usize, Value>,
    cell: usize,
) -> Option<Vec<(usize, &'m Value)>> {
    let mut out = Vec::new();
    for s in exp.pipeline.finals() {
        for id in &plan.cell_nodes[cell][s] {
            out.push((s, memo.get(id)?));
        }
    }
    Some(out)
}

pub fn report_ctx<'a>(plan: &'a Plan, exp: &Experiment, cell: usize) -> ReportCtx<'a> {
    ReportCtx {
        dataset: &plan.datasets[exp.cells[cell].dataset],
        cell,
    }
}
