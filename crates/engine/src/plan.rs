//! The stage graph of an experiment: one node per (stage, item) or (stage, cell),
//! deduplicated by cache key so shared prefixes of the grid are computed once. Keys are
//! computed from parameters and source-file bytes only, without computing anything.

use super::cache::{Cache, Corruption, Key, KeyBuilder, Lookup};
use super::schema::{Cell, DatasetSpec, Experiment};
use super::stage::{
    DATASET, DatasetInfo, ExcludedItem, ItemSource, PRECISION, Precision, SOURCE, Scope,
};
use shapeprint_numerics::dataset::{ClassSource, GroundTruth, PoseSource, TruthSpec};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Errors building the plan (reading the dataset).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Io(#[from] shapeprint_numerics::io_util::PathError),
    #[error("dataset `{dataset}`: folder {folder} does not exist")]
    MissingDataset { dataset: String, folder: PathBuf },
    #[error("dataset `{dataset}`: folder {folder} holds no item with extension {extensions}")]
    EmptyDataset {
        dataset: String,
        folder: PathBuf,
        extensions: String,
    },
    #[error("dataset `{dataset}`: {source}")]
    Truth {
        dataset: String,
        #[source]
        source: shapeprint_numerics::dataset::TruthError,
    },
    #[error("dataset `{dataset}`: built-in dataset `{builtin}` is not available in this build")]
    NoBuiltin { dataset: String, builtin: String },
    #[error("dataset `{dataset}`: generating built-in dataset `{builtin}`: {reason}")]
    Builtin {
        dataset: String,
        builtin: String,
        #[source]
        reason: Box<shapeprint_numerics::dataset::builtin::MaterializeError>,
    },
}

/// A node's inputs (stage inputs only; pseudo-inputs are in the key).
#[derive(Debug, Clone)]
pub enum NodeInput {
    One(usize),
    All(Vec<usize>),
}

/// One unit of work.
#[derive(Debug, Clone)]
pub struct Node {
    pub stage: usize,
    pub key: Key,
    pub dataset: usize,
    pub item: Option<usize>,
    /// The first cell that reached this node (its parameters are this node's).
    pub cell: usize,
    pub seed: u64,
    pub inputs: Vec<NodeInput>,
    /// (input name, key) for the index record.
    pub input_keys: Vec<(String, String)>,
    /// Stable name of the node across edits of non-axis parameters.
    pub identity: String,
    /// Whether every transitive input is per-item (sharding computes only these).
    pub item_only: bool,
}

/// The graph of an experiment.
pub struct Plan {
    pub datasets: Vec<DatasetInfo>,
    pub nodes: Vec<Node>,
    /// Node ids per stage, in creation order (cells, then items).
    pub by_stage: Vec<Vec<usize>>,
    /// Per cell, per stage: the node ids it uses.
    pub cell_nodes: Vec<Vec<Vec<usize>>>,
}

fn hash_file(p: &std::path::Path) -> Result<String, shapeprint_numerics::io_util::PathError> {
    let bytes = std::fs::read(p).map_err(|e| shapeprint_numerics::io_util::PathError::new(p, e))?;
    Ok(blake3::hash(&bytes).to_hex().to_string())
}

/// A dataset's files in natural order, after `limit` (no hashing), with the folder
/// they are in; built-in datasets are generated into the cache first.
pub fn dataset_files(
    exp: &Experiment,
    index: usize,
    cache_dir: &Path,
) -> Result<(DatasetSpec, Vec<PathBuf>), PlanError> {
    let mut spec = exp.datasets[index].clone();
    if let Some(b) = &spec.builtin {
        let m =
            shapeprint_numerics::dataset::builtin::materialize(b, cache_dir).map_err(|reason| {
                PlanError::Builtin {
                    dataset: spec.name.clone(),
                    builtin: b.clone(),
                    reason: Box::new(reason),
                }
            })?;
        spec.folder = Some(m.folder);
        spec.classes = Some(ClassSource::Cla(m.classes));
        spec.poses = m.poses.map(PoseSource::File);
    }
    let Some(folder) = spec.folder.clone() else {
        return Err(PlanError::NoBuiltin {
            dataset: spec.name.clone(),
            builtin: spec.builtin.clone().unwrap_or_default(),
        });
    };
    if !folder.is_dir() {
        return Err(PlanError::MissingDataset {
            dataset: spec.name.clone(),
            folder,
        });
    }
    let exts = exp.pipeline.item_extensions;
    let mut paths = shapeprint_numerics::dataset::list_files(&folder, exts)?;
    if let Some(l) = spec.limit {
        paths.truncate(l);
    }
    if paths.is_empty() {
        return Err(PlanError::EmptyDataset {
            dataset: spec.name.clone(),
            folder,
            extensions: exts.join(", "),
        });
    }
    Ok((spec, paths))
}

/// The ground truth of a dataset's files, when it has a class source (`limit` makes the
/// files a subset of the listed models).
pub fn dataset_truth(
    spec: &DatasetSpec,
    names: &[String],
) -> Result<Option<GroundTruth>, PlanError> {
    let folder = spec.folder.clone().unwrap_or_default();
    let Some(classes) = &spec.classes else {
        return Ok(None);
    };
    let truth_spec = TruthSpec {
        classes: classes.clone(),
        poses: spec.poses.clone(),
        subset: spec.subset || spec.limit.is_some(),
    };
    shapeprint_numerics::dataset::truth::resolve(&truth_spec, &folder, names)
        .map(Some)
        .map_err(|source| PlanError::Truth {
            dataset: spec.name.clone(),
            source,
        })
}

/// Check the files and ground truth of every dataset whose folder is present, without
/// hashing or computing anything (`shapeprint validate`). Built-in datasets are skipped:
/// their ground truth is generated with them.
pub fn check_datasets(exp: &Experiment) -> Vec<PlanError> {
    let mut errors = Vec::new();
    for (i, spec) in exp.datasets.iter().enumerate() {
        if spec.builtin.is_some() || !spec.present {
            continue;
        }
        let r = dataset_files(exp, i, Path::new(".")).and_then(|(spec, paths)| {
            let names: Vec<String> = paths
                .iter()
                .map(|p| shapeprint_numerics::dataset::file_name(p))
                .collect();
            dataset_truth(&spec, &names)
        });
        if let Err(e) = r {
            errors.push(e);
        }
    }
    errors
}

/// List and hash a dataset's items (without the `excluded` shapes) and resolve their
/// ground truth (checked over every file of the folder, then restricted to the items).
pub fn dataset_info(
    exp: &Experiment,
    index: usize,
    cache_dir: &Path,
    excluded: &[ExcludedItem],
) -> Result<DatasetInfo, PlanError> {
    let (spec, paths) = dataset_files(exp, index, cache_dir)?;
    let names: Vec<String> = paths
        .iter()
        .map(|p| shapeprint_numerics::dataset::file_name(p))
        .collect();
    let mut truth = dataset_truth(&spec, &names)?;
    let ids = match &truth {
        Some(t) => t.item_id.clone(),
        None => shapeprint_numerics::dataset::truth::item_ids(&names).0,
    };
    let keep: Vec<bool> = paths
        .iter()
        .map(|p| !excluded.iter().any(|e| &e.path == p))
        .collect();
    if let Some(t) = &mut truth {
        t.retain(&keep);
    }
    let mut items = Vec::with_capacity(paths.len());
    let mut kb = KeyBuilder::new("dataset");
    for (folder_index, (p, name)) in paths.into_iter().zip(names).enumerate() {
        if !keep[folder_index] {
            continue;
        }
        let content_key = hash_file(&p)?;
        kb.bytes(content_key.as_bytes());
        items.push(ItemSource {
            index: items.len(),
            name,
            model: ids[folder_index],
            folder_index,
            path: p,
            content_key,
        });
    }
    key_truth_sources(&mut kb, &spec)?;
    Ok(DatasetInfo {
        name: spec.name.clone(),
        root: spec.folder.clone().unwrap_or_default(),
        items,
        classes: spec.classes.clone(),
        poses: spec.poses.clone(),
        truth,
        excluded: excluded.to_vec(),
        key: kb.finish().hex(),
    })
}

/// Key the class and pose sources: a file by its bytes (as before patterns existed),
/// a pattern by its text.
fn key_truth_sources(kb: &mut KeyBuilder, spec: &DatasetSpec) -> Result<(), PlanError> {
    let sources = [
        spec.classes.as_ref().map(|c| (c.file(), c.describe())),
        spec.poses.as_ref().map(|p| (p.file(), p.describe())),
    ];
    for s in sources {
        match s {
            Some((Some(f), _)) => kb.bytes(hash_file(f)?.as_bytes()),
            Some((None, text)) => kb.bytes(format!("pattern\u{0}{text}").as_bytes()),
            None => kb.bytes(b"-"),
        };
    }
    Ok(())
}

/// Build the graph.
pub fn build(exp: &Experiment, cache_dir: &Path) -> Result<Plan, PlanError> {
    build_excluding(exp, cache_dir, &[])
}

/// Build the graph over the datasets without the shapes `excluded[d]` of dataset `d`
/// (missing entries: none).
pub fn build_excluding(
    exp: &Experiment,
    cache_dir: &Path,
    excluded: &[Vec<ExcludedItem>],
) -> Result<Plan, PlanError> {
    let datasets: Vec<DatasetInfo> = (0..exp.datasets.len())
        .map(|i| dataset_info(exp, i, cache_dir, excluded.get(i).map_or(&[], |v| v)))
        .collect::<Result<_, _>>()?;
    let traits = StageTraits::of(exp);
    let mut graph = Graph {
        nodes: Vec::new(),
        by_key: HashMap::new(),
        by_stage: vec![Vec::new(); exp.pipeline.stages.len()],
    };
    let mut cell_nodes = Vec::with_capacity(exp.cells.len());
    for (ci, cell) in exp.cells.iter().enumerate() {
        let c = CellCtx {
            exp,
            traits: &traits,
            ds: &datasets[cell.dataset],
            cell,
            index: ci,
        };
        cell_nodes.push(graph.add_cell(&c));
    }
    Ok(Plan {
        datasets,
        nodes: graph.nodes,
        by_stage: graph.by_stage,
        cell_nodes,
    })
}

/// Per stage: its input stages and what reaches it through them.
struct StageTraits {
    /// Per input name: its stage index (None for `SOURCE` and `DATASET`).
    input_idx: Vec<Vec<Option<usize>>>,
    /// The sections whose values reach the stage: its own, those it peeks at, its inputs'.
    sections: Vec<Vec<&'static str>>,
    /// Whether a seed reaches the stage.
    seeded: Vec<bool>,
    /// Whether the stage and every transitive input are per item.
    item_only: Vec<bool>,
}

impl StageTraits {
    /// Input stage indices per stage, and the transitive properties, in pipeline order.
    fn of(exp: &Experiment) -> StageTraits {
        let stages = &exp.pipeline.stages;
        let ns = stages.len();
        let input_idx: Vec<Vec<Option<usize>>> = stages
            .iter()
            .map(|s| {
                s.inputs()
                    .iter()
                    .map(|n| exp.pipeline.stage_index(n))
                    .collect()
            })
            .collect();
        let mut sections: Vec<Vec<&'static str>> = vec![Vec::new(); ns];
        let mut seeded = vec![false; ns];
        let mut item_only = vec![false; ns];
        for s in 0..ns {
            let mut secs = vec![stages[s].section()];
            for peek in stages[s].peeks() {
                if let Some(sec) = peek.split('.').next()
                    && !secs.contains(&sec)
                {
                    secs.push(sec);
                }
            }
            let mut seed = stages[s].uses_seed();
            let mut only = stages[s].scope() == Scope::Item;
            for i in input_idx[s].iter().flatten() {
                for x in &sections[*i] {
                    if !secs.contains(x) {
                        secs.push(*x);
                    }
                }
                seed |= seeded[*i];
                only &= item_only[*i];
            }
            sections[s] = secs;
            seeded[s] = seed;
            item_only[s] = only;
        }
        StageTraits {
            input_idx,
            sections,
            seeded,
            item_only,
        }
    }
}

/// The graph being built: its nodes, deduplicated by key.
struct Graph {
    nodes: Vec<Node>,
    by_key: HashMap<Key, usize>,
    by_stage: Vec<Vec<usize>>,
}

/// One cell while its nodes are added.
struct CellCtx<'a> {
    exp: &'a Experiment,
    traits: &'a StageTraits,
    ds: &'a DatasetInfo,
    cell: &'a Cell,
    index: usize,
}

/// A node's key with its inputs, before it is known to be new.
struct Draft {
    key: Key,
    inputs: Vec<NodeInput>,
    input_keys: Vec<(String, String)>,
}

impl Graph {
    /// Adds the nodes of one cell; per stage, its node ids (one per item, or one).
    fn add_cell(&mut self, c: &CellCtx<'_>) -> Vec<Vec<usize>> {
        let stages = &c.exp.pipeline.stages;
        let mut ids: Vec<Vec<usize>> = vec![Vec::new(); stages.len()];
        for s in 0..stages.len() {
            let params_bytes = serde_json::to_vec(&c.cell.params[s].1).unwrap_or_default();
            let axis_part = axis_part(c, s);
            let count = if stages[s].scope() == Scope::Item {
                c.ds.items.len()
            } else {
                1
            };
            for it in 0..count {
                let draft = self.draft(c, s, &params_bytes, &ids, it);
                let id = match self.by_key.get(&draft.key) {
                    Some(&id) => id,
                    None => self.insert(c, s, it, draft, &axis_part),
                };
                ids[s].push(id);
            }
        }
        ids
    }

    /// The key of stage `s`'s node for item `it`: stage, version, parameters, seed,
    /// precision and every input's key; with the input nodes.
    fn draft(
        &self,
        c: &CellCtx<'_>,
        s: usize,
        params_bytes: &[u8],
        ids: &[Vec<usize>],
        it: usize,
    ) -> Draft {
        let (exp, ds) = (c.exp, c.ds);
        let st = &exp.pipeline.stages[s];
        let per_item = st.scope() == Scope::Item;
        let mut kb = KeyBuilder::new("node");
        kb.bytes(st.name().as_bytes())
            .u64(st.version() as u64)
            .bytes(params_bytes);
        if st.uses_seed() {
            kb.u64(c.cell.seed);
        }
        let mut inputs = Vec::new();
        let mut input_keys = Vec::new();
        // Only single precision enters the key: f64 values keep the keys they
        // had before storage precision was a setting.
        if st.uses_precision() && exp.cache.precision != Precision::F64 {
            let p = exp.cache.precision.name();
            kb.bytes(PRECISION.as_bytes()).bytes(p.as_bytes());
            input_keys.push((PRECISION.to_string(), p.to_string()));
        }
        for (n, idx) in st.inputs().iter().zip(&c.traits.input_idx[s]) {
            match (*n, idx) {
                (SOURCE, _) => {
                    let k = if per_item {
                        ds.items[it].content_key.clone()
                    } else {
                        ds.key.clone()
                    };
                    kb.bytes(k.as_bytes());
                    input_keys.push((n.to_string(), k));
                }
                (DATASET, _) => {
                    kb.bytes(ds.key.as_bytes());
                    input_keys.push((n.to_string(), ds.key.clone()));
                }
                (_, Some(i)) => {
                    let from_items = exp.pipeline.stages[*i].scope() == Scope::Item;
                    let (inp, k) = self.input(&ids[*i], from_items, per_item, it);
                    kb.bytes(&k.0);
                    input_keys.push((n.to_string(), k.hex()));
                    inputs.push(inp);
                }
                (_, None) => {}
            }
        }
        Draft {
            key: kb.finish(),
            inputs,
            input_keys,
        }
    }

    /// The input a node reads from a stage's nodes `src` (the item's own, all items',
    /// or the single one) and its key.
    fn input(
        &self,
        src: &[usize],
        from_items: bool,
        per_item: bool,
        it: usize,
    ) -> (NodeInput, Key) {
        let inp = if from_items && per_item {
            NodeInput::One(src[it])
        } else if from_items {
            NodeInput::All(src.to_vec())
        } else {
            NodeInput::One(src[0])
        };
        let k = match &inp {
            NodeInput::One(id) => self.nodes[*id].key,
            NodeInput::All(v) => {
                let mut h = KeyBuilder::new("all");
                for id in v {
                    h.bytes(&self.nodes[*id].key.0);
                }
                h.finish()
            }
        };
        (inp, k)
    }

    /// Adds a new node of stage `s` (item `it`) and returns its id.
    fn insert(
        &mut self,
        c: &CellCtx<'_>,
        s: usize,
        it: usize,
        draft: Draft,
        axis_part: &str,
    ) -> usize {
        let st = &c.exp.pipeline.stages[s];
        let per_item = st.scope() == Scope::Item;
        let item_name = if per_item {
            c.ds.items[it].name.as_str()
        } else {
            "*"
        };
        let id = self.nodes.len();
        self.nodes.push(Node {
            stage: s,
            key: draft.key,
            dataset: c.cell.dataset,
            item: per_item.then_some(it),
            cell: c.index,
            seed: c.cell.seed,
            inputs: draft.inputs,
            input_keys: draft.input_keys,
            identity: format!(
                "{}\u{0}{}\u{0}{}\u{0}{}\u{0}{}",
                c.exp.name,
                c.ds.name,
                st.name(),
                item_name,
                axis_part
            ),
            item_only: c.traits.item_only[s],
        });
        self.by_key.insert(draft.key, id);
        self.by_stage[s].push(id);
        id
    }
}

/// The cell's values on the axes that reach stage `s` (its sections, the seed if
/// seeded): the part of a node's identity that names its place in the grid.
fn axis_part(c: &CellCtx<'_>, s: usize) -> String {
    let t = c.traits;
    c.cell
        .axis_values
        .iter()
        .filter(|(a, _)| {
            (a == "experiment.seed" && t.seeded[s])
                || a.split('.')
                    .next()
                    .is_some_and(|sec| t.sections[s].contains(&sec))
        })
        .map(|(a, v)| format!("{a}={v};"))
        .collect()
}

/// Why a node must be computed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum MissReason {
    /// Never computed (for this node identity), or evicted.
    NotCached,
    /// A parameter differs from the last computation (key path, e.g. `descriptor.samples`).
    ParamsChanged { key: String },
    /// An input's key differs (an upstream change or a changed source file).
    InputChanged { input: String },
    /// The stage's algorithm version changed.
    AlgorithmVersion { from: u32, to: u32 },
    /// The entry exists but failed verification.
    CorruptEntry { reason: String },
}

impl std::fmt::Display for MissReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MissReason::NotCached => write!(f, "not cached"),
            MissReason::ParamsChanged { key } => write!(f, "parameter {key} changed"),
            MissReason::InputChanged { input } if input == PRECISION => {
                write!(f, "storage precision ([cache] precision) changed")
            }
            MissReason::InputChanged { input } => write!(f, "input {input} changed"),
            MissReason::AlgorithmVersion { from, to } => {
                write!(f, "algorithm version changed from {from} to {to}")
            }
            MissReason::CorruptEntry { reason } => write!(f, "corrupt entry ({reason})"),
        }
    }
}

/// A node's cache status.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Cached,
    /// Not stored (`Storage::Derived`): computed by the stages that read it; `ready`
    /// when every input it needs is cached.
    Derived {
        ready: bool,
    },
    Miss(MissReason),
}

/// Per node: whether its value is there without computing any stored node: a stored
/// node when the cache holds its entry, a derived one when all its inputs are there.
pub fn available(exp: &Experiment, plan: &Plan, cache: &Cache) -> Vec<bool> {
    let mut out: Vec<bool> = Vec::with_capacity(plan.nodes.len());
    for n in &plan.nodes {
        let st = &exp.pipeline.stages[n.stage];
        let here = if exp.stores(n.stage) {
            cache.contains(st.name(), &n.key)
        } else {
            // Inputs come first in the plan.
            n.inputs.iter().all(|inp| match inp {
                NodeInput::One(i) => out.get(*i).copied().unwrap_or(false),
                NodeInput::All(v) => v.iter().all(|i| out.get(*i).copied().unwrap_or(false)),
            })
        };
        out.push(here);
    }
    out
}

/// The first differing key path between two JSON parameter objects.
fn first_difference(prefix: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = format!("{prefix}.{k}");
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => {
                        if let Some(d) = first_difference(&p, u, v) {
                            return Some(d);
                        }
                    }
                    _ => return Some(p),
                }
            }
            None
        }
        _ if a == b => None,
        _ => Some(prefix.to_string()),
    }
}

/// The cache status of a node; with `verify`, cached entries are read and checked.
pub fn status(exp: &Experiment, plan: &Plan, cache: &Cache, id: usize, verify: bool) -> Status {
    let n = &plan.nodes[id];
    let st = &exp.pipeline.stages[n.stage];
    if !exp.stores(n.stage) {
        let ready = |i: &usize| match status(exp, plan, cache, *i, verify) {
            Status::Cached => true,
            Status::Derived { ready } => ready,
            Status::Miss(_) => false,
        };
        let ready = n.inputs.iter().all(|inp| match inp {
            NodeInput::One(i) => ready(i),
            NodeInput::All(v) => v.iter().all(ready),
        });
        return Status::Derived { ready };
    }
    if verify {
        match cache.get(st.name(), st.version(), &n.key) {
            Lookup::Hit(_) => return Status::Cached,
            Lookup::Corrupt(c) => {
                return Status::Miss(MissReason::CorruptEntry {
                    reason: c.to_string(),
                });
            }
            Lookup::Missing => {}
        }
    } else if cache.contains(st.name(), &n.key) {
        return Status::Cached;
    }
    Status::Miss(miss_reason(exp, plan, cache, id))
}

/// Compare a missing node with the index record of its identity.
pub fn miss_reason(exp: &Experiment, plan: &Plan, cache: &Cache, id: usize) -> MissReason {
    let n = &plan.nodes[id];
    let st = &exp.pipeline.stages[n.stage];
    let Some(rec) = cache.read_record(st.name(), &n.identity) else {
        return MissReason::NotCached;
    };
    if rec.algorithm_version != st.version() {
        return MissReason::AlgorithmVersion {
            from: rec.algorithm_version,
            to: st.version(),
        };
    }
    let params = &exp.cells[n.cell].params[n.stage].1;
    if let Some(k) = first_difference(st.section(), &rec.params, params) {
        return MissReason::ParamsChanged { key: k };
    }
    for (name, key) in &n.input_keys {
        match rec.inputs.iter().find(|(m, _)| m == name) {
            Some((_, k)) if k == key => {}
            _ => {
                return MissReason::InputChanged {
                    input: name.clone(),
                };
            }
        }
    }
    MissReason::NotCached
}

/// Corruption as a miss reason (for the executor).
pub fn corrupt(c: &Corruption) -> MissReason {
    MissReason::CorruptEntry {
        reason: c.to_string(),
    }
}
