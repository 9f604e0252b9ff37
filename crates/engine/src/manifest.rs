//! `manifest.json`: what a run computed, from which inputs, with which parameters and
//! keys, where and how long each entry took. The engine writes it ([`Manifest::of_run`]);
//! `report timings` and the timing table read it back ([`Manifest::from_json`]).
//!
//! Reading is lenient: every field but `cells` and `entries` (what makes a JSON file a
//! run manifest) has a default, so manifests of older runs still load.

use super::cache::Cache;
use super::exec::{Failure, RunOptions, RunOutcome, StageStats};
use super::plan::Plan;
use super::schema::{ControlSpec, Experiment};
use super::stage::{ExcludedItem, Scope};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// Version of `manifest.json`'s layout.
pub const MANIFEST_SCHEMA_VERSION: u32 = 1;

/// Errors reading a manifest.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("not a run manifest (manifest.json): {0}")]
    Json(#[from] serde_json::Error),
}

/// The run's manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    #[serde(default)]
    pub schema_version: u32,
    #[serde(default)]
    pub experiment: String,
    /// `[experiment] tables`.
    #[serde(default)]
    pub tables: Vec<String>,
    /// The experiment file.
    #[serde(default)]
    pub file: String,
    #[serde(default)]
    pub pipeline: String,
    #[serde(default)]
    pub crate_version: String,
    #[serde(default)]
    pub git: GitInfo,
    /// The cache folder.
    #[serde(default)]
    pub cache: String,
    /// `--jobs` of the run (`None`: rayon's default, one thread per core).
    #[serde(default)]
    pub jobs: Option<usize>,
    /// Size of the run's thread pool (manifests from before it was recorded: `None`).
    #[serde(default)]
    pub threads: Option<usize>,
    #[serde(default)]
    pub axes: Vec<String>,
    #[serde(default)]
    pub datasets: Vec<ManifestDataset>,
    /// Why the dataset-level stages did not run.
    #[serde(default)]
    pub stopped: Option<String>,
    pub cells: Vec<ManifestCell>,
    /// Per-stage counters, in pipeline order.
    #[serde(default)]
    pub stages: Vec<StageStats>,
    #[serde(default)]
    pub failures: Vec<Failure>,
    #[serde(default)]
    pub corrupt_entries_recomputed: Vec<String>,
    /// Who ran it (`local`, `slurm 12_3`).
    #[serde(default)]
    pub origin: String,
    /// Per-item entries.
    pub entries: Vec<TimedEntry>,
    /// Dataset-level entries (dictionary, distance, score): one per node, not per cell
    /// (cells share them); absent in older manifests.
    #[serde(default)]
    pub dataset_entries: Option<Vec<TimedEntry>>,
}

/// The source's commit and whether tracked files differed from it, as of the build;
/// both null when the build had no git repository.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GitInfo {
    pub commit: Option<String>,
    pub dirty: Option<bool>,
}

impl GitInfo {
    /// The binary's own (`build.rs`).
    pub fn of_build() -> GitInfo {
        let commit = env!("SHAPEPRINT_GIT_COMMIT");
        if commit.is_empty() {
            return GitInfo::default();
        }
        GitInfo {
            commit: Some(commit.to_string()),
            dirty: match env!("SHAPEPRINT_GIT_DIRTY") {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            },
        }
    }
}

/// A dataset of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestDataset {
    pub name: String,
    #[serde(default)]
    pub folder: String,
    /// Number of shapes.
    #[serde(default)]
    pub items: usize,
    #[serde(default)]
    pub key: String,
    #[serde(default)]
    pub classes: Option<String>,
    #[serde(default)]
    pub poses: Option<String>,
    #[serde(default)]
    pub control: Option<ControlSpec>,
    #[serde(default)]
    pub excluded: Vec<ExcludedItem>,
}

/// A cell's keys of one stage: one key (dataset stages) or one per item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StageKeys {
    One(String),
    PerItem(Vec<String>),
}

/// One grid cell: its dataset, parameters per stage and keys per stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestCell {
    #[serde(default)]
    pub cell: usize,
    #[serde(default)]
    pub dataset: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub parameters: BTreeMap<String, serde_json::Value>,
    #[serde(default)]
    pub keys: BTreeMap<String, StageKeys>,
    /// Whether all its final values exist (it has a row in `scores.csv`).
    #[serde(default)]
    pub complete: bool,
}

/// One entry with its provenance (`entries[]`, `dataset_entries[]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedEntry {
    pub stage: String,
    #[serde(default)]
    pub dataset: String,
    /// The item's file (per-item entries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    pub key: String,
    /// The run that computed it (`local`, `slurm 12_3`).
    #[serde(default)]
    pub computed_by: Option<String>,
    #[serde(default)]
    pub host: Option<String>,
    /// Seconds of its (first) computation; `None` when no provenance was recorded.
    #[serde(default)]
    pub seconds: Option<f64>,
}

impl Manifest {
    /// Parse `manifest.json`'s bytes.
    pub fn from_json(bytes: &[u8]) -> Result<Manifest, ManifestError> {
        Ok(serde_json::from_slice(bytes)?)
    }

    /// The manifest of a finished run (provenance read from the run's cache).
    pub fn of_run(
        exp: &Experiment,
        plan: &Plan,
        complete: &[bool],
        outcome: &RunOutcome,
        opts: &RunOptions,
    ) -> Manifest {
        let cache = Cache::existing(&opts.cache_dir);
        Manifest {
            schema_version: MANIFEST_SCHEMA_VERSION,
            experiment: exp.name.clone(),
            tables: exp.tables.clone(),
            file: exp.file.display().to_string(),
            pipeline: exp.pipeline.name.to_string(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git: GitInfo::of_build(),
            cache: opts.cache_dir.display().to_string(),
            jobs: opts.jobs,
            threads: Some(outcome.threads),
            axes: exp.axes.clone(),
            datasets: datasets(exp, plan),
            stopped: outcome.stopped.clone(),
            cells: (0..exp.cells.len())
                .map(|ci| cell(exp, plan, ci, complete.get(ci).copied().unwrap_or(false)))
                .collect(),
            stages: outcome.stats.clone(),
            failures: outcome.failures.clone(),
            corrupt_entries_recomputed: outcome.corrupt.clone(),
            origin: opts.origin.clone(),
            entries: entries(exp, plan, &cache, Scope::Item),
            dataset_entries: Some(entries(exp, plan, &cache, Scope::Dataset)),
        }
    }

    /// The manifest as written (pretty JSON).
    pub fn to_json(&self) -> Result<Vec<u8>, ManifestError> {
        Ok(serde_json::to_vec_pretty(self)?)
    }

    /// Fill the times the manifest lacks from `lookup(stage, key)` (e.g. the cache's
    /// provenance records): every key of a cell whose entry is absent or has no seconds.
    /// Dataset-level keys become `dataset_entries`. Returns how many times were filled.
    pub fn fill_missing(&mut self, lookup: impl Fn(&str, &str) -> Option<f64>) -> usize {
        let mut have: HashMap<(String, String), Option<f64>> = HashMap::new();
        for e in self
            .entries
            .iter()
            .chain(self.dataset_entries.iter().flatten())
        {
            let slot = have.entry((e.stage.clone(), e.key.clone())).or_insert(None);
            if slot.is_none() {
                *slot = e.seconds;
            }
        }
        let mut filled = 0;
        let mut new_items = Vec::new();
        let mut new_dataset = Vec::new();
        for c in &self.cells {
            for (stage, keys) in &c.keys {
                let (list, per_item) = match keys {
                    StageKeys::One(k) => (std::slice::from_ref(k), false),
                    StageKeys::PerItem(v) => (&v[..], true),
                };
                for k in list {
                    let id = (stage.clone(), k.clone());
                    if matches!(have.get(&id), Some(Some(_))) {
                        continue;
                    }
                    let Some(s) = lookup(stage, k) else { continue };
                    let known = have.contains_key(&id);
                    have.insert(id, Some(s));
                    filled += 1;
                    if known {
                        // An entry with a null time: set it in place below.
                        continue;
                    }
                    let e = TimedEntry {
                        stage: stage.clone(),
                        dataset: c.dataset.clone(),
                        file: None,
                        key: k.clone(),
                        computed_by: None,
                        host: None,
                        seconds: Some(s),
                    };
                    if per_item {
                        new_items.push(e);
                    } else {
                        new_dataset.push(e);
                    }
                }
            }
        }
        for e in self
            .entries
            .iter_mut()
            .chain(self.dataset_entries.iter_mut().flatten())
        {
            if e.seconds.is_none()
                && let Some(Some(s)) = have.get(&(e.stage.clone(), e.key.clone()))
            {
                e.seconds = Some(*s);
            }
        }
        self.entries.extend(new_items);
        if !new_dataset.is_empty() {
            self.dataset_entries
                .get_or_insert_with(Vec::new)
                .extend(new_dataset);
        }
        filled
    }
}

fn datasets(exp: &Experiment, plan: &Plan) -> Vec<ManifestDataset> {
    plan.datasets
        .iter()
        .enumerate()
        .map(|(i, d)| ManifestDataset {
            name: d.name.clone(),
            folder: d.root.display().to_string(),
            items: d.items.len(),
            key: d.key.clone(),
            classes: d.classes.as_ref().map(|c| c.describe()),
            poses: d.poses.as_ref().map(|p| p.describe()),
            control: exp.datasets.get(i).and_then(|s| s.control.clone()),
            excluded: d.excluded.clone(),
        })
        .collect()
}

fn cell(exp: &Experiment, plan: &Plan, ci: usize, complete: bool) -> ManifestCell {
    let stages = &exp.pipeline.stages;
    let keys = stages
        .iter()
        .enumerate()
        .map(|(s, st)| {
            let ks: Vec<String> = plan.cell_nodes[ci][s]
                .iter()
                .map(|id| plan.nodes[*id].key.hex())
                .collect();
            let v = match ks.as_slice() {
                [one] if st.scope() == Scope::Dataset => StageKeys::One(one.clone()),
                _ => StageKeys::PerItem(ks),
            };
            (st.name().to_string(), v)
        })
        .collect();
    let parameters = stages
        .iter()
        .enumerate()
        .map(|(s, st)| (st.name().to_string(), exp.cells[ci].params[s].1.clone()))
        .collect();
    ManifestCell {
        cell: ci,
        dataset: exp.datasets[exp.cells[ci].dataset].name.clone(),
        seed: exp.cells[ci].seed,
        parameters,
        keys,
        complete,
    }
}

/// Every node of one scope with the provenance recorded beside its entry.
fn entries(exp: &Experiment, plan: &Plan, cache: &Cache, scope: Scope) -> Vec<TimedEntry> {
    plan.nodes
        .iter()
        .filter(|n| exp.pipeline.stages[n.stage].scope() == scope)
        .map(|n| {
            let st = &exp.pipeline.stages[n.stage];
            let ds = &plan.datasets[n.dataset];
            let origin = cache.read_origin(st.name(), &n.key);
            TimedEntry {
                stage: st.name().to_string(),
                dataset: ds.name.clone(),
                file: n.item.map(|i| ds.items[i].path.display().to_string()),
                key: n.key.hex(),
                computed_by: origin.as_ref().map(|o| o.by.clone()),
                host: origin.as_ref().map(|o| o.host.clone()),
                seconds: origin.as_ref().map(|o| o.seconds),
            }
        })
        .collect()
}
