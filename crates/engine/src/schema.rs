//! The experiment file: TOML parsed with spans, grid expansion on raw values, then
//! each cell's sections deserialised into the stages' typed parameter structs.
//!
//! Grid rules (also in `docs/experiments.md`):
//! - In a stage section (and in `[dataset]`, for the keys stages read), every array is
//!   an axis over its elements, also inside inline tables (`iwks = { variance = [5,6] }`
//!   is the axis `descriptor.iwks.variance`). The grid is the product of all axes,
//!   first section (in pipeline order) and first key (sorted) varying slowest.
//! - A parameter that is itself a list is written as an axis of one value:
//!   `models = [[0, 1, 2]]`.
//! - `experiment.seed` may be an integer or a list of integers (an axis, innermost).
//! - `[[dataset]]` may be repeated (an axis, outermost); `[dataset.override.<section>]`
//!   replaces keys of that section for that dataset only.
//! - `[[variant]]` tables add cells: each is merged over the top-level sections (its own
//!   lists are axes too) and may be restricted with `dataset = "name"`.
//! - `[[exclude]]` removes every cell matching all its keys: `operator = "klbo"` is
//!   short for `operator = { kind = "klbo" }`; `dataset = "name"`, `seed = 3` also work.
//! - Cells whose parameters are identical after deserialisation are kept once.

use super::stage::{Claim, DynParams, ParseParamsError, Pipeline, Precision, Registry, Storage};
use serde::Deserialize;
use shapeprint_numerics::dataset::{ClassSource, PoseSource};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A raw TOML value with its span in the experiment file.
pub type Raw = Spanned<DeValue<'static>>;
type Key = Spanned<std::borrow::Cow<'static, str>>;

/// An error in an experiment file, naming the file, the line and the key path.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: TOML syntax error: {message}")]
    Syntax {
        file: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// Unknown key, wrong type, impossible value, bad grid construct.
    #[error("{file}:{line}: {key}: {message}")]
    Key {
        file: PathBuf,
        line: usize,
        key: String,
        message: String,
    },
    /// A file named by the experiment (class file, pose file) is absent.
    #[error("{file}:{line}: {key}: file {path} does not exist")]
    MissingFile {
        file: PathBuf,
        line: usize,
        key: String,
        path: PathBuf,
    },
    /// The dataset folder is absent: a finding of its own (the experiment is valid, its
    /// data has not been downloaded or the data root is wrong).
    #[error(
        "{file}:{line}: {key}: dataset folder {path} does not exist (data root {root}, taken from {from})"
    )]
    MissingDataset {
        file: PathBuf,
        line: usize,
        key: String,
        path: PathBuf,
        root: PathBuf,
        from: &'static str,
    },
}

/// Where relative dataset paths are resolved.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// `--data-root`; else `SHAPEPRINT_DATA`; else the experiment file's folder.
    pub data_root: Option<PathBuf>,
}

/// One dataset of the experiment, resolved.
#[derive(Debug, Clone)]
pub struct DatasetSpec {
    pub name: String,
    /// Absolute or data-root-relative folder, resolved (None for built-in datasets).
    pub folder: Option<PathBuf>,
    pub builtin: Option<String>,
    pub classes: Option<ClassSource>,
    pub poses: Option<PoseSource>,
    /// Use only the first `limit` items (sorted by name).
    pub limit: Option<usize>,
    /// `subset = true`: the folder may hold only part of the models the class source lists.
    pub subset: bool,
    /// What a failed per-shape stage does to the dataset-level stages.
    pub on_failure: OnFailure,
    /// Whether the folder exists.
    pub present: bool,
    /// `control`: the shuffled-class-label control of the report (none when absent).
    pub control: Option<ControlSpec>,
}

/// `[dataset] control = { shuffled_labels = [0, 1] }`: besides the real scores, the
/// report re-scores every cell's dissimilarity matrix of this dataset against the class
/// labels permuted uniformly at random over the shapes (class sizes kept), once per
/// seed, beside the exact chance levels (`eval::chance`). It enters no cache key: the
/// control only re-scores matrices the run has anyway.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Seeds of the label permutations (`Rng::seed_from(seed)`): one row set each.
    pub shuffled_labels: Vec<u64>,
    /// Further random permutations per cell whose scores give the standard deviation of
    /// a shuffled score (ours, not from the thesis: 200).
    #[serde(default = "default_permutations")]
    pub permutations: usize,
}

fn default_permutations() -> usize {
    200
}

/// One cell of the expanded grid.
#[derive(Clone)]
pub struct Cell {
    pub dataset: usize,
    pub seed: u64,
    /// Per pipeline stage: typed parameters and their canonical JSON.
    pub params: Vec<(DynParams, serde_json::Value)>,
    /// The values this cell takes on the experiment's axes (key path, value).
    pub axis_values: Vec<(String, serde_json::Value)>,
}

/// A `[report] compare` entry: relative change of `score` from `base` to each other
/// value of `axis`, other parameters equal (thesis Tables 4.7, 5.4).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Compare {
    pub axis: String,
    pub base: toml::Value,
    pub score: String,
}

/// The `[report]` section.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportSpec {
    pub compare: Vec<Compare>,
}

/// The `[cache]` section: which values are kept on disk, in which precision.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CacheSpec {
    /// Stages computed where they are consumed (`Storage::Derived`, e.g. `descriptor`)
    /// whose values are stored anyway.
    pub persist: Vec<String>,
    /// Precision of the stored per-vertex arrays (eigenvectors, descriptors): `"f32"`
    /// (default) or `"f64"`. It enters those stages' keys.
    pub precision: Precision,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ExperimentSection {
    name: Option<String>,
    description: Option<String>,
    tables: Vec<String>,
    pipeline: Option<String>,
    #[serde(skip)]
    _seed: (),
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DatasetSection {
    name: Option<String>,
    path: Option<String>,
    builtin: Option<String>,
    classes: Option<LabelsValue>,
    poses: Option<LabelsValue>,
    limit: Option<usize>,
    subset: bool,
    on_failure: OnFailure,
    control: Option<ControlSpec>,
}

/// `[dataset] on_failure`: what a shape whose per-shape stage (load, operator,
/// spectrum, descriptor) failed does to the dataset-level stages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OnFailure {
    /// No dataset-level stage runs (default): the run stops after the per-shape stages
    /// and names the failed shapes and this option.
    #[default]
    Strict,
    /// The failed shapes are left out of the dictionaries' training sets and the scored
    /// set; the report names them.
    Exclude,
}

/// `classes` / `poses`: a file name, or `{ pattern = "REGEX" }` over the files' stems.
#[derive(Debug, Clone, Deserialize)]
#[serde(
    untagged,
    expecting = "a file name (a PSB .cla, a file,class .csv, or for poses a text file), a table { pattern = \"REGEX\" }, or for classes { csv = \"FILE.csv\", column = \"NAME\" }"
)]
enum LabelsValue {
    File(String),
    Pattern(PatternTable),
    Csv(CsvTable),
}

/// `classes = { csv = "labels.csv", column = "subject" }`: a CSV whose class column has
/// another name than `class`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CsvTable {
    csv: String,
    column: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternTable {
    pattern: String,
}

/// A validated experiment.
pub struct Experiment {
    pub file: PathBuf,
    pub text: &'static str,
    pub name: String,
    pub description: Option<String>,
    pub tables: Vec<String>,
    pub pipeline: Pipeline,
    pub datasets: Vec<DatasetSpec>,
    pub report: ReportSpec,
    pub cache: CacheSpec,
    pub cells: Vec<Cell>,
    /// Key paths that are axes, in grid order (`dataset`, ..., `experiment.seed`).
    pub axes: Vec<String>,
    /// Absent dataset folders (not schema errors).
    pub missing: Vec<ExperimentError>,
}

impl std::fmt::Debug for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Experiment")
            .field("file", &self.file)
            .field("name", &self.name)
            .field("cells", &self.cells.len())
            .field("axes", &self.axes)
            .finish()
    }
}

struct Ctx<'a> {
    file: &'a Path,
    text: &'static str,
    errors: Vec<ExperimentError>,
}

impl Ctx<'_> {
    fn line(&self, span: &std::ops::Range<usize>) -> usize {
        let end = span.start.min(self.text.len());
        self.text[..end].bytes().filter(|&b| b == b'\n').count() + 1
    }

    fn key_error(&mut self, span: std::ops::Range<usize>, key: &str, message: impl Into<String>) {
        let e = ExperimentError::Key {
            file: self.file.to_path_buf(),
            line: self.line(&span),
            key: key.to_string(),
            message: message.into(),
        };
        // The same error shows in every cell: report it once.
        if !self.errors.iter().any(|x| x.to_string() == e.to_string()) {
            self.errors.push(e);
        }
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

fn as_table(v: &Raw) -> Option<&DeTable<'static>> {
    match v.get_ref() {
        DeValue::Table(t) => Some(t),
        _ => None,
    }
}

fn make_table(t: DeTable<'static>, span: std::ops::Range<usize>) -> Raw {
    Spanned::new(span, DeValue::Table(t))
}

/// A raw value as JSON (integers stay integers).
pub fn raw_to_json(v: &Raw) -> serde_json::Value {
    serde_json::Value::deserialize(toml::de::ValueDeserializer::from(v.clone()))
        .unwrap_or(serde_json::Value::Null)
}

/// Deep merge: keys of `over` replace those of `base`; tables merge recursively.
fn merge(base: &mut DeTable<'static>, over: &DeTable<'static>) {
    for (k, v) in over.iter() {
        let merged = match (base.get_mut(k.get_ref().as_ref()), v.get_ref()) {
            (Some(b), DeValue::Table(ot)) => {
                if let DeValue::Table(bt) = b.get_mut() {
                    merge(bt, ot);
                    true
                } else {
                    false
                }
            }
            _ => false,
        };
        if !merged {
            base.remove(k.get_ref().as_ref());
            base.insert(k.clone(), v.clone());
        }
    }
}

/// The axes of a table: (key path relative to the table, the array's elements).
/// Dotted paths of the non-table values in `t`, prefixed.
fn leaf_paths(t: &DeTable<'static>, prefix: &str, out: &mut Vec<String>) {
    let mut keys: Vec<&Key> = t.keys().collect();
    keys.sort_by(|a, b| a.get_ref().cmp(b.get_ref()));
    for k in keys {
        let path = join(prefix, k.get_ref());
        match t.get(k.get_ref().as_ref()).map(|v| v.get_ref()) {
            Some(DeValue::Table(inner)) => leaf_paths(inner, &path, out),
            Some(_) if !out.contains(&path) => out.push(path),
            _ => {}
        }
    }
}

/// The value at `section.path` in the canonical parameters of the stages of that section.
fn canonical_value(
    pipeline: &Pipeline,
    params: &[(DynParams, serde_json::Value)],
    axis: &str,
) -> Option<serde_json::Value> {
    let (sec, rest) = axis.split_once('.')?;
    for (st, (_, json)) in pipeline.stages.iter().zip(params) {
        if st.section() != sec {
            continue;
        }
        let mut v = json;
        let mut found = true;
        for part in rest.split('.') {
            match v.get(part) {
                Some(x) => v = x,
                None => {
                    found = false;
                    break;
                }
            }
        }
        if found {
            return Some(v.clone());
        }
    }
    None
}

fn collect_axes(t: &DeTable<'static>, prefix: &str, out: &mut Vec<(String, Vec<Raw>)>) {
    let mut keys: Vec<&Key> = t.keys().collect();
    keys.sort_by(|a, b| a.get_ref().cmp(b.get_ref()));
    for k in keys {
        let Some(v) = t.get(k.get_ref().as_ref()) else {
            continue;
        };
        let path = join(prefix, k.get_ref());
        match v.get_ref() {
            DeValue::Array(a) => out.push((path, a.iter().cloned().collect())),
            DeValue::Table(inner) => collect_axes(inner, &path, out),
            _ => {}
        }
    }
}

/// Replace the value at `path` (dot-separated, relative to `t`).
fn set_path(t: &mut DeTable<'static>, path: &[&str], value: Raw) {
    let Some((first, rest)) = path.split_first() else {
        return;
    };
    if rest.is_empty() {
        if let Some(slot) = t.get_mut(*first) {
            *slot = value;
        }
    } else if let Some(slot) = t.get_mut(*first)
        && let DeValue::Table(inner) = slot.get_mut()
    {
        set_path(inner, rest, value);
    }
}

fn get_path<'t>(t: &'t DeTable<'static>, path: &[&str]) -> Option<&'t Raw> {
    let (first, rest) = path.split_first()?;
    let v = t.get(*first)?;
    if rest.is_empty() {
        Some(v)
    } else {
        get_path(as_table(v)?, rest)
    }
}

/// The key path (relative to `t`) whose key or value has exactly `span`.
fn path_of_span(
    t: &DeTable<'static>,
    span: &std::ops::Range<usize>,
    prefix: &str,
) -> Option<String> {
    for (k, v) in t.iter() {
        let path = join(prefix, k.get_ref());
        if let DeValue::Table(inner) = v.get_ref()
            && let Some(p) = path_of_span(inner, span, &path)
        {
            return Some(p);
        }
        if let DeValue::Array(a) = v.get_ref() {
            for (i, el) in a.iter().enumerate() {
                if el.span() == *span {
                    return Some(format!("{path}[{i}]"));
                }
                if let DeValue::Table(inner) = el.get_ref()
                    && let Some(p) = path_of_span(inner, span, &format!("{path}[{i}]"))
                {
                    return Some(p);
                }
            }
        }
        if k.span() == *span || v.span() == *span {
            return Some(path);
        }
    }
    None
}

/// `N.M` (a thesis table) or `fig-N.M` (a figure), N and M decimal numbers.
fn is_table_label(label: &str) -> bool {
    let number = label.strip_prefix("fig-").unwrap_or(label);
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    number
        .split_once('.')
        .is_some_and(|(chapter, n)| digits(chapter) && digits(n))
}

fn data_root(file: &Path, opts: &LoadOptions) -> (PathBuf, &'static str) {
    if let Some(r) = &opts.data_root {
        return (r.clone(), "--data-root");
    }
    if let Some(r) = std::env::var_os("SHAPEPRINT_DATA")
        && !r.is_empty()
    {
        return (PathBuf::from(r), "SHAPEPRINT_DATA");
    }
    let dir = file
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    (dir, "the experiment file's folder")
}

/// Read, parse, expand and validate an experiment file.
///
/// Schema errors come back as `Err` (all found, each once); absent dataset folders
/// are in `Experiment::missing`.
pub fn load(
    file: &Path,
    opts: &LoadOptions,
    registry: &Registry,
) -> Result<Experiment, Vec<ExperimentError>> {
    let text = std::fs::read_to_string(file).map_err(|source| {
        vec![ExperimentError::Io {
            file: file.to_path_buf(),
            source,
        }]
    })?;
    load_str(file, text, opts, registry)
}

/// As [`load`], on text already read (`file` is used for messages and relative paths).
pub fn load_str(
    file: &Path,
    text: String,
    opts: &LoadOptions,
    registry: &Registry,
) -> Result<Experiment, Vec<ExperimentError>> {
    // The raw tree borrows the text for the life of the process; experiment files are
    // small and read once per command.
    let text: &'static str = Box::leak(text.into_boxed_str());
    let mut cx = Ctx {
        file,
        text,
        errors: Vec::new(),
    };
    let doc = match DeTable::parse(text) {
        Ok(d) => d,
        Err(e) => {
            let span = e.span().unwrap_or(0..0);
            let line = cx.line(&span);
            let col_start = text[..span.start.min(text.len())]
                .rfind('\n')
                .map(|i| i + 1)
                .unwrap_or(0);
            return Err(vec![ExperimentError::Syntax {
                file: file.to_path_buf(),
                line,
                column: span.start.saturating_sub(col_start) + 1,
                message: e.message().to_string(),
            }]);
        }
    };
    let doc_span = doc.span();
    let doc: DeTable<'static> = doc.into_inner();
    let exp = parse_all(&mut cx, &doc, doc_span, opts, registry);
    match exp {
        Some(e) if cx.errors.is_empty() => Ok(e),
        _ => Err(cx.errors),
    }
}

fn deserialize_section<T: serde::de::DeserializeOwned + Default>(
    cx: &mut Ctx<'_>,
    name: &str,
    v: Option<&Raw>,
) -> Option<T> {
    let Some(v) = v else {
        return Some(T::default());
    };
    match T::deserialize(toml::de::ValueDeserializer::from(v.clone())) {
        Ok(t) => Some(t),
        Err(e) => {
            let span = e.span().unwrap_or(v.span());
            let key = as_table(v)
                .and_then(|t| path_of_span(t, &span, name))
                .unwrap_or_else(|| name.to_string());
            cx.key_error(span, &key, e.message().to_string());
            None
        }
    }
}

fn parse_all(
    cx: &mut Ctx<'_>,
    doc: &DeTable<'static>,
    doc_span: std::ops::Range<usize>,
    opts: &LoadOptions,
    registry: &Registry,
) -> Option<Experiment> {
    // [experiment], without `seed` (handled raw: integer or list).
    let mut exp_raw = doc.get("experiment").cloned();
    let mut seed_raw: Option<Raw> = None;
    if let Some(v) = &mut exp_raw {
        if let DeValue::Table(t) = v.get_mut() {
            seed_raw = t.remove("seed");
        } else {
            cx.key_error(v.span(), "experiment", "expected a table");
            return None;
        }
    }
    let exp: ExperimentSection = deserialize_section(cx, "experiment", exp_raw.as_ref())?;
    let pipeline_name = exp
        .pipeline
        .clone()
        .unwrap_or_else(|| registry.default.into());
    let Some(pipeline) = (registry.by_name)(&pipeline_name) else {
        let span = exp_raw
            .as_ref()
            .and_then(as_table)
            .and_then(|t| t.get("pipeline"))
            .map(|v| v.span())
            .unwrap_or(0..0);
        cx.key_error(
            span,
            "experiment.pipeline",
            format!(
                "unknown pipeline `{pipeline_name}`, expected one of: {}",
                registry.names.join(", ")
            ),
        );
        return None;
    };
    let name = exp.name.clone().unwrap_or_else(|| {
        cx.file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "experiment".into())
    });
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        cx.key_error(
            0..0,
            "experiment.name",
            "expected a non-empty name without slashes (it names the report folder)",
        );
    }

    // Thesis table labels: `4.1` (a table) or `fig-3.3` (a figure).
    let tables_span = exp_raw
        .as_ref()
        .and_then(as_table)
        .and_then(|t| t.get("tables"))
        .map(|v| v.span())
        .unwrap_or(0..0);
    for (i, label) in exp.tables.iter().enumerate() {
        if !is_table_label(label) {
            cx.key_error(
                tables_span.clone(),
                &format!("experiment.tables[{i}]"),
                format!(
                    "got \"{label}\", expected a thesis table number such as \"4.1\" or a figure such as \"fig-3.3\""
                ),
            );
        }
    }

    // Seeds.
    let mut seeds: Vec<u64> = vec![0];
    let mut seed_is_axis = false;
    if let Some(s) = &seed_raw {
        let elems: Vec<Raw> = match s.get_ref() {
            DeValue::Array(a) => {
                seed_is_axis = true;
                a.iter().cloned().collect()
            }
            _ => vec![s.clone()],
        };
        seeds.clear();
        for el in elems {
            match u64::deserialize(toml::de::ValueDeserializer::from(el.clone())) {
                Ok(x) => seeds.push(x),
                Err(_) => cx.key_error(
                    el.span(),
                    "experiment.seed",
                    "expected a non-negative integer or a list of them",
                ),
            }
        }
        if seeds.is_empty() {
            cx.key_error(s.span(), "experiment.seed", "expected at least one seed");
        }
    }

    let sections = pipeline.sections();
    let mut known: Vec<&str> = vec![
        "experiment",
        "dataset",
        "report",
        "cache",
        "exclude",
        "variant",
    ];
    known.extend(sections.iter().filter(|s| **s != "dataset"));
    for (k, v) in doc.iter() {
        if !known.contains(&k.get_ref().as_ref()) {
            cx.key_error(
                k.span(),
                k.get_ref(),
                format!("unknown section, expected one of: {}", known.join(", ")),
            );
        } else if !matches!(k.get_ref().as_ref(), "exclude" | "variant" | "dataset")
            && as_table(v).is_none()
        {
            cx.key_error(v.span(), k.get_ref(), "expected a table");
        }
    }

    let report: ReportSpec = deserialize_section(cx, "report", doc.get("report"))?;
    let cache: CacheSpec = deserialize_section(cx, "cache", doc.get("cache"))?;
    check_persist(cx, &pipeline, &cache, doc.get("cache"));

    // Datasets.
    let dataset_claims: Vec<&'static str> = pipeline
        .stages
        .iter()
        .filter(|s| s.section() == "dataset")
        .flat_map(|s| match s.claim() {
            Claim::Keys(k) => k.to_vec(),
            _ => vec![],
        })
        .collect();
    let ds_raws: Vec<Raw> = match doc.get("dataset") {
        None => {
            cx.key_error(
                doc_span.start..doc_span.start,
                "dataset",
                "missing section: every experiment names a dataset",
            );
            return None;
        }
        Some(v) => match v.get_ref() {
            DeValue::Table(_) => vec![v.clone()],
            DeValue::Array(a) if a.iter().all(|x| as_table(x).is_some()) && !a.is_empty() => {
                a.iter().cloned().collect()
            }
            _ => {
                cx.key_error(
                    v.span(),
                    "dataset",
                    "expected a table or an array of tables",
                );
                return None;
            }
        },
    };
    let dataset_is_axis = ds_raws.len() > 1;
    let (root, root_from) = data_root(cx.file, opts);
    let mut datasets = Vec::new();
    let mut ds_tables: Vec<(DeTable<'static>, Option<Raw>, std::ops::Range<usize>)> = Vec::new();
    let mut missing = Vec::new();
    for (di, raw) in ds_raws.iter().enumerate() {
        let prefix = if dataset_is_axis {
            format!("dataset[{di}]")
        } else {
            "dataset".to_string()
        };
        let mut t = as_table(raw).cloned().unwrap_or_default();
        let ov = t.remove("override");
        // The keys stages read (sampling, rotation) stay in the stage table.
        let mut spec_t = t.clone();
        for k in &dataset_claims {
            spec_t.remove(*k);
        }
        let mut stage_t = DeTable::new();
        for (k, v) in t.iter() {
            if dataset_claims.contains(&k.get_ref().as_ref()) {
                stage_t.insert(k.clone(), v.clone());
            }
        }
        let spec: DatasetSection =
            match deserialize_section(cx, &prefix, Some(&make_table(spec_t, raw.span()))) {
                Some(s) => s,
                None => continue,
            };
        let line = cx.line(&raw.span());
        let span_of = |key: &str| t.get(key).map(|v| v.span()).unwrap_or(raw.span());
        let name = spec
            .name
            .clone()
            .or_else(|| {
                spec.path.as_ref().map(|p| {
                    Path::new(p)
                        .file_name()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| p.clone())
                })
            })
            .or_else(|| spec.builtin.clone())
            .unwrap_or_else(|| format!("dataset{di}"));
        let mut folder = None;
        let mut present = true;
        match (&spec.path, &spec.builtin) {
            (Some(_), Some(_)) | (None, None) => {
                cx.key_error(
                    raw.span(),
                    &prefix,
                    "expected exactly one of `path` (a folder of shape files) or `builtin`",
                );
                continue;
            }
            (Some(p), None) => {
                let p = PathBuf::from(p);
                let f = if p.is_absolute() { p } else { root.join(p) };
                if !f.is_dir() {
                    present = false;
                    missing.push(ExperimentError::MissingDataset {
                        file: cx.file.to_path_buf(),
                        line: cx.line(&span_of("path")),
                        key: format!("{prefix}.path"),
                        path: f.clone(),
                        root: root.clone(),
                        from: root_from,
                    });
                }
                folder = Some(f);
            }
            (None, Some(b)) => {
                if !shapeprint_numerics::dataset::builtin::NAMES.contains(&b.as_str()) {
                    let avail = if shapeprint_numerics::dataset::builtin::NAMES.is_empty() {
                        "no built-in dataset is available in this build".to_string()
                    } else {
                        format!(
                            "expected one of: {}",
                            shapeprint_numerics::dataset::builtin::NAMES.join(", ")
                        )
                    };
                    cx.key_error(
                        span_of("builtin"),
                        &format!("{prefix}.builtin"),
                        format!("unknown built-in dataset `{b}`: {avail}"),
                    );
                    continue;
                }
            }
        }
        let mut resolve_file = |key: &str, v: &str| -> PathBuf {
            let p = PathBuf::from(v);
            let p = if p.is_absolute() {
                p
            } else {
                folder.clone().unwrap_or_else(|| root.clone()).join(p)
            };
            if present && !p.is_file() {
                let span = span_of(key);
                let e = ExperimentError::MissingFile {
                    file: cx.file.to_path_buf(),
                    line: cx.line(&span),
                    key: format!("{prefix}.{key}"),
                    path: p.clone(),
                };
                cx.errors.push(e);
            }
            p
        };
        let classes = spec.classes.as_ref().map(|v| match v {
            LabelsValue::File(f) => ClassSource::from_file(resolve_file("classes", f)),
            LabelsValue::Pattern(t) => ClassSource::Pattern(t.pattern.clone()),
            LabelsValue::Csv(t) => ClassSource::Csv {
                path: resolve_file("classes", &t.csv),
                column: t.column.clone().unwrap_or_else(|| {
                    shapeprint_numerics::dataset::truth::DEFAULT_CLASS_COLUMN.to_string()
                }),
            },
        });
        let poses = match &spec.poses {
            None => None,
            Some(LabelsValue::File(f)) => Some(PoseSource::File(resolve_file("poses", f))),
            Some(LabelsValue::Pattern(t)) => Some(PoseSource::Pattern(t.pattern.clone())),
            Some(LabelsValue::Csv(_)) => {
                cx.key_error(
                    span_of("poses"),
                    &format!("{prefix}.poses"),
                    "expected a pose file or { pattern = \"REGEX\" } (a class CSV's `pose` column is read with the classes)",
                );
                None
            }
        };
        for (key, v) in [("classes", &spec.classes), ("poses", &spec.poses)] {
            if let Some(LabelsValue::Pattern(t)) = v
                && let Err(e) = regex::Regex::new(&t.pattern)
            {
                cx.key_error(
                    span_of(key),
                    &format!("{prefix}.{key}.pattern"),
                    format!("invalid regular expression: {e}"),
                );
            } else if key == "classes"
                && let Some(LabelsValue::Pattern(t)) = v
                && regex::Regex::new(&t.pattern).is_ok_and(|r| r.captures_len() < 2)
            {
                cx.key_error(
                    span_of(key),
                    &format!("{prefix}.{key}.pattern"),
                    "expected a capture group: the first group of each file's stem is its class, e.g. '^([a-z]+)[0-9]+'",
                );
            }
        }
        if pipeline.scores_truth && spec.builtin.is_none() && spec.classes.is_none() {
            cx.key_error(
                raw.span(),
                &format!("{prefix}.classes"),
                format!(
                    "the `{}` pipeline scores retrieval against ground truth, but the dataset has none: expected `classes = \"classes.cla\"` (PSB, by model id), `classes = \"classes.csv\"` (columns file,class) or `classes = {{ pattern = \"REGEX\" }}` (first group of each file stem)",
                    pipeline.name
                ),
            );
        }
        if spec.limit == Some(0) {
            cx.key_error(
                span_of("limit"),
                &format!("{prefix}.limit"),
                "expected a positive number of items",
            );
        }
        if let Some(c) = &spec.control {
            let key = format!("{prefix}.control");
            if !pipeline.scores_truth {
                cx.key_error(
                    span_of("control"),
                    &key,
                    format!(
                        "the `{}` pipeline computes no retrieval scores: a shuffled-label control needs the `retrieval` pipeline",
                        pipeline.name
                    ),
                );
            } else if c.shuffled_labels.is_empty() {
                cx.key_error(
                    span_of("control"),
                    &format!("{key}.shuffled_labels"),
                    "expected at least one seed (a list of non-negative integers)",
                );
            } else if let Some((i, x)) = c
                .shuffled_labels
                .iter()
                .enumerate()
                .find(|(i, x)| c.shuffled_labels[..*i].contains(x))
            {
                cx.key_error(
                    span_of("control"),
                    &format!("{key}.shuffled_labels[{i}]"),
                    format!("seed {x} is listed twice, expected distinct seeds"),
                );
            } else if c.permutations < 2 {
                cx.key_error(
                    span_of("control"),
                    &format!("{key}.permutations"),
                    format!(
                        "got {}, expected at least 2 (a standard deviation needs two)",
                        c.permutations
                    ),
                );
            }
        }
        if datasets.iter().any(|d: &DatasetSpec| d.name == name) {
            cx.key_error(
                raw.span(),
                &format!("{prefix}.name"),
                format!("dataset name `{name}` is used twice"),
            );
        }
        let _ = line;
        datasets.push(DatasetSpec {
            name,
            folder,
            builtin: spec.builtin.clone(),
            classes,
            poses,
            limit: spec.limit,
            subset: spec.subset,
            on_failure: spec.on_failure,
            present,
            control: spec.control.clone(),
        });
        ds_tables.push((stage_t, ov, raw.span()));
    }
    if !cx.errors.is_empty() {
        return None;
    }

    // Base sections.
    let mut base: BTreeMap<&'static str, (DeTable<'static>, std::ops::Range<usize>)> =
        BTreeMap::new();
    for s in &sections {
        if *s == "dataset" {
            continue;
        }
        let (t, span) = match doc.get(*s) {
            Some(v) => (as_table(v).cloned().unwrap_or_default(), v.span()),
            None => (DeTable::new(), doc_span.start..doc_span.start),
        };
        base.insert(*s, (t, span));
    }

    // Variants and excludes (raw).
    let array_of_tables = |key: &str, cx: &mut Ctx<'_>| -> Vec<Raw> {
        match doc.get(key) {
            None => vec![],
            Some(v) => match v.get_ref() {
                DeValue::Array(a) if a.iter().all(|x| as_table(x).is_some()) => {
                    a.iter().cloned().collect()
                }
                _ => {
                    cx.key_error(
                        v.span(),
                        key,
                        format!("expected an array of tables: [[{key}]]"),
                    );
                    vec![]
                }
            },
        }
    };
    let variants = array_of_tables("variant", cx);
    let excludes = array_of_tables("exclude", cx);

    // Expand.
    struct RawCell {
        dataset: usize,
        seed: u64,
        sections: BTreeMap<&'static str, Raw>,
    }
    let mut raw_cells: Vec<RawCell> = Vec::new();
    let mut axes_seen: Vec<String> = Vec::new();
    if dataset_is_axis {
        axes_seen.push("dataset".into());
    }
    let mut variant_axes: Vec<String> = Vec::new();
    for (di, (ds_stage, ov, ds_span)) in ds_tables.iter().enumerate() {
        let mut with_ov = base.clone();
        with_ov.insert("dataset", (ds_stage.clone(), ds_span.clone()));
        if let Some(ov) = ov {
            match as_table(ov) {
                None => cx.key_error(
                    ov.span(),
                    "dataset.override",
                    "expected a table of sections",
                ),
                Some(ot) => {
                    for (k, v) in ot.iter() {
                        let key = format!("dataset.override.{}", k.get_ref());
                        match (with_ov.get_mut(k.get_ref().as_ref()), as_table(v)) {
                            (Some((bt, _)), Some(vt)) if k.get_ref() != "dataset" => merge(bt, vt),
                            (Some(_), None) => cx.key_error(v.span(), &key, "expected a table"),
                            _ => cx.key_error(
                                k.span(),
                                &key,
                                format!(
                                    "unknown section, expected one of: {}",
                                    sections
                                        .iter()
                                        .filter(|s| **s != "dataset")
                                        .cloned()
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                ),
                            ),
                        }
                    }
                }
            }
        }
        let mut sets = vec![with_ov.clone()];
        for (vi, v) in variants.iter().enumerate() {
            let Some(vt) = as_table(v) else { continue };
            let mut set = with_ov.clone();
            let mut applies = true;
            for (k, val) in vt.iter() {
                let key = format!("variant[{vi}].{}", k.get_ref());
                if k.get_ref() == "dataset" {
                    let names: Vec<String> = match val.get_ref() {
                        DeValue::String(s) => vec![s.to_string()],
                        DeValue::Array(a) => a
                            .iter()
                            .filter_map(|x| x.get_ref().as_str().map(str::to_string))
                            .collect(),
                        _ => {
                            cx.key_error(
                                val.span(),
                                &key,
                                "expected a dataset name or a list of names",
                            );
                            vec![]
                        }
                    };
                    for n in &names {
                        if !datasets.iter().any(|d| &d.name == n) {
                            cx.key_error(val.span(), &key, format!("no dataset is named `{n}`"));
                        }
                    }
                    applies = names.contains(&datasets[di].name);
                    continue;
                }
                match (set.get_mut(k.get_ref().as_ref()), as_table(val)) {
                    (Some((bt, _)), Some(t)) => {
                        merge(bt, t);
                        // What a variant sets distinguishes its cells: an axis.
                        leaf_paths(t, k.get_ref(), &mut variant_axes);
                    }
                    (Some(_), None) => cx.key_error(val.span(), &key, "expected a table"),
                    (None, _) => cx.key_error(
                        k.span(),
                        &key,
                        format!(
                            "unknown section, expected `dataset` or one of: {}",
                            sections.join(", ")
                        ),
                    ),
                }
            }
            if applies {
                sets.push(set);
            }
        }
        for set in sets {
            // Axes in pipeline section order.
            let mut axes: Vec<(&'static str, String, Vec<Raw>)> = Vec::new();
            for s in &sections {
                if let Some((t, _)) = set.get(s) {
                    let mut a = Vec::new();
                    collect_axes(t, "", &mut a);
                    for (p, els) in a {
                        axes.push((*s, p, els));
                    }
                }
            }
            for (s, p, els) in &axes {
                let full = join(s, p);
                if els.is_empty() {
                    let span = set
                        .get(s)
                        .and_then(|(t, _)| get_path(t, &p.split('.').collect::<Vec<_>>()))
                        .map(|v| v.span())
                        .unwrap_or(0..0);
                    cx.key_error(
                        span,
                        &full,
                        "empty list: a list is a grid axis and needs at least one value (write a list-valued parameter as [[...]])",
                    );
                }
                if !axes_seen.contains(&full) {
                    axes_seen.push(full);
                }
            }
            if axes.iter().any(|a| a.2.is_empty()) {
                continue;
            }
            let total: usize = axes.iter().map(|a| a.2.len()).product();
            for n in 0..total {
                let mut rem = n;
                let mut choice = vec![0usize; axes.len()];
                for (i, a) in axes.iter().enumerate().rev() {
                    choice[i] = rem % a.2.len();
                    rem /= a.2.len();
                }
                let mut secs: BTreeMap<&'static str, (DeTable<'static>, std::ops::Range<usize>)> =
                    set.clone();
                for (i, (s, p, els)) in axes.iter().enumerate() {
                    if let Some((t, _)) = secs.get_mut(s) {
                        let path: Vec<&str> = p.split('.').collect();
                        set_path(t, &path, els[choice[i]].clone());
                    }
                }
                for &seed in &seeds {
                    raw_cells.push(RawCell {
                        dataset: di,
                        seed,
                        sections: secs
                            .iter()
                            .map(|(k, (t, span))| (*k, make_table(t.clone(), span.clone())))
                            .collect(),
                    });
                }
            }
        }
    }
    for a in variant_axes {
        if !axes_seen.contains(&a) {
            axes_seen.push(a);
        }
    }
    if seed_is_axis {
        axes_seen.push("experiment.seed".into());
    }
    if !cx.errors.is_empty() {
        return None;
    }

    // Excludes.
    let mut ex_pairs: Vec<Vec<(String, serde_json::Value, std::ops::Range<usize>)>> = Vec::new();
    for (ei, e) in excludes.iter().enumerate() {
        let mut pairs = Vec::new();
        if let Some(t) = as_table(e) {
            for (k, v) in t.iter() {
                let key = k.get_ref().to_string();
                match (key.as_str(), v.get_ref()) {
                    ("dataset", _) | ("seed", _) => {
                        pairs.push((key.clone(), raw_to_json(v), v.span()));
                    }
                    (s, DeValue::String(_)) if sections.contains(&s) => {
                        pairs.push((format!("{s}.kind"), raw_to_json(v), v.span()));
                    }
                    (s, DeValue::Table(inner)) if sections.contains(&s) => {
                        fn flat(
                            t: &DeTable<'static>,
                            prefix: &str,
                            out: &mut Vec<(String, serde_json::Value, std::ops::Range<usize>)>,
                        ) {
                            for (k, v) in t.iter() {
                                let p = join(prefix, k.get_ref());
                                match v.get_ref() {
                                    DeValue::Table(i) => flat(i, &p, out),
                                    _ => out.push((p, raw_to_json(v), v.span())),
                                }
                            }
                        }
                        flat(inner, s, &mut pairs);
                    }
                    _ => cx.key_error(
                        k.span(),
                        &format!("exclude[{ei}].{key}"),
                        format!(
                            "expected `dataset`, `seed` or a section ({}) given as a kind string or a table",
                            sections.join(", ")
                        ),
                    ),
                }
            }
        }
        ex_pairs.push(pairs);
    }
    let cell_value = |c: &RawCell, path: &str| -> Option<serde_json::Value> {
        if path == "dataset" {
            return Some(serde_json::Value::String(datasets[c.dataset].name.clone()));
        }
        if path == "seed" {
            return Some(serde_json::Value::from(c.seed));
        }
        let mut it = path.splitn(2, '.');
        let s = it.next()?;
        let rest: Vec<&str> = it.next()?.split('.').collect();
        let (_, t) = c.sections.iter().find(|(k, _)| **k == s)?;
        get_path(as_table(t)?, &rest).map(raw_to_json)
    };
    let same = |a: &serde_json::Value, b: &serde_json::Value| match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    };
    for (ei, pairs) in ex_pairs.iter().enumerate() {
        for (p, v, span) in pairs {
            if !raw_cells
                .iter()
                .any(|c| cell_value(c, p).is_some_and(|cv| same(&cv, v)))
            {
                cx.key_error(
                    span.clone(),
                    &format!("exclude[{ei}].{p}"),
                    format!("matches no cell of the grid (no cell has {p} = {v})"),
                );
            }
        }
    }
    raw_cells.retain(|c| {
        !ex_pairs.iter().any(|pairs| {
            !pairs.is_empty()
                && pairs
                    .iter()
                    .all(|(p, v, _)| cell_value(c, p).is_some_and(|cv| same(&cv, v)))
        })
    });
    if raw_cells.is_empty() && cx.errors.is_empty() {
        cx.key_error(0..0, "exclude", "every cell of the grid is excluded");
    }

    // Typed parameters per stage.
    let mut cells: Vec<Cell> = Vec::new();
    for rc in &raw_cells {
        let mut params = Vec::new();
        let mut ok = true;
        for s in &sections {
            // Keys claimed explicitly by some stage of this section.
            let claimed: Vec<&str> = pipeline
                .stages
                .iter()
                .filter(|st| st.section() == *s)
                .flat_map(|st| match st.claim() {
                    Claim::Keys(k) => k.to_vec(),
                    _ => vec![],
                })
                .collect();
            let has_rest = pipeline
                .stages
                .iter()
                .any(|st| st.section() == *s && matches!(st.claim(), Claim::Rest));
            let Some(sec) = rc.sections.get(s) else {
                continue;
            };
            if !has_rest && let Some(t) = as_table(sec) {
                for (k, _) in t.iter() {
                    if !claimed.contains(&k.get_ref().as_ref()) && *s != "dataset" {
                        cx.key_error(
                            k.span(),
                            &join(s, k.get_ref()),
                            format!("unknown key, expected one of: {}", claimed.join(", ")),
                        );
                        ok = false;
                    }
                }
            }
        }
        for st in &pipeline.stages {
            let sec = rc
                .sections
                .get(st.section())
                .cloned()
                .unwrap_or_else(|| make_table(DeTable::new(), 0..0));
            let span = sec.span();
            let all = as_table(&sec).cloned().unwrap_or_default();
            let claimed_elsewhere: Vec<&str> = pipeline
                .stages
                .iter()
                .filter(|o| o.section() == st.section() && o.name() != st.name())
                .flat_map(|o| match o.claim() {
                    Claim::Keys(k) => k.to_vec(),
                    _ => vec![],
                })
                .collect();
            let mut t = DeTable::new();
            for (k, v) in all.iter() {
                let take = match st.claim() {
                    Claim::Keys(keys) => keys.contains(&k.get_ref().as_ref()),
                    Claim::Rest => !claimed_elsewhere.contains(&k.get_ref().as_ref()),
                    Claim::Nothing => false,
                };
                if take {
                    t.insert(k.clone(), v.clone());
                }
            }
            for peek in st.peeks() {
                let mut parts = peek.splitn(2, '.');
                let (Some(sec), Some(key)) = (parts.next(), parts.next()) else {
                    continue;
                };
                let value = rc
                    .sections
                    .get(sec)
                    .and_then(as_table)
                    .and_then(|other| get_path(other, &key.split('.').collect::<Vec<_>>()))
                    .cloned();
                if let Some(v) = value {
                    t.insert(
                        Spanned::new(v.span(), std::borrow::Cow::Owned(peek.to_string())),
                        v,
                    );
                }
            }
            let table = make_table(t.clone(), span.clone());
            match st.parse(table) {
                Ok(p) => params.push(p),
                Err(ParseParamsError::Serde(e)) => {
                    let espan = e.span().unwrap_or(span.clone());
                    let key = path_of_span(&t, &espan, st.section())
                        .unwrap_or_else(|| st.section().to_string());
                    cx.key_error(espan, &key, e.message().to_string());
                    ok = false;
                }
                Err(ParseParamsError::Check(pe)) => {
                    let path: Vec<&str> = pe.key.split('.').collect();
                    let vspan = get_path(&t, &path)
                        .map(|v| v.span())
                        .unwrap_or(span.clone());
                    let key = if pe.key.is_empty() {
                        st.section().to_string()
                    } else {
                        join(st.section(), &pe.key)
                    };
                    let got = get_path(&t, &path)
                        .map(|v| format!("got {}, ", raw_to_json(v)))
                        .unwrap_or_default();
                    let message = if pe.complete {
                        pe.expected.clone()
                    } else {
                        format!("impossible value: {got}expected {}", pe.expected)
                    };
                    cx.key_error(vspan, &key, message);
                    ok = false;
                }
            }
        }
        if !ok {
            continue;
        }
        let axis_values = axes_seen
            .iter()
            .map(|a| {
                let v = match a.as_str() {
                    "dataset" => serde_json::Value::String(datasets[rc.dataset].name.clone()),
                    "experiment.seed" => serde_json::Value::from(rc.seed),
                    // The value the cell's stages actually use (canonical parameters):
                    // an axis of another kind's options is blank for this kind.
                    p => canonical_value(&pipeline, &params, p).unwrap_or(serde_json::Value::Null),
                };
                (a.clone(), v)
            })
            .collect();
        let cell = Cell {
            dataset: rc.dataset,
            seed: rc.seed,
            params,
            axis_values,
        };
        let dup = cells.iter().any(|c| {
            c.dataset == cell.dataset
                && c.seed == cell.seed
                && c.params.iter().zip(&cell.params).all(|(a, b)| a.1 == b.1)
        });
        if !dup {
            cells.push(cell);
        }
    }

    // An axis along which every cell takes the same value (a list of one value, such as
    // one training list) is not an axis: it would only repeat that value in every row.
    let constant: Vec<usize> = (0..axes_seen.len())
        .filter(|&a| {
            cells
                .windows(2)
                .all(|w| w[0].axis_values[a].1 == w[1].axis_values[a].1)
        })
        .collect();
    for &a in constant.iter().rev() {
        axes_seen.remove(a);
        for c in &mut cells {
            c.axis_values.remove(a);
        }
    }

    // [report] compare axes must be axes.
    for (i, c) in report.compare.iter().enumerate() {
        if !axes_seen.contains(&c.axis) {
            let span = doc
                .get("report")
                .and_then(as_table)
                .and_then(|t| t.get("compare"))
                .map(|v| v.span())
                .unwrap_or(0..0);
            cx.key_error(
                span,
                &format!("report.compare[{i}].axis"),
                format!(
                    "`{}` is not an axis of the grid, expected one of: {}",
                    c.axis,
                    axes_seen.join(", ")
                ),
            );
        }
    }

    if !cx.errors.is_empty() {
        return None;
    }
    Some(Experiment {
        file: cx.file.to_path_buf(),
        text: cx.text,
        name,
        description: exp.description,
        tables: exp.tables,
        pipeline,
        datasets,
        report,
        cache,
        cells,
        axes: axes_seen,
        missing,
    })
}

/// Every `[cache] persist` entry names a stage computed where it is consumed.
fn check_persist(cx: &mut Ctx<'_>, pipeline: &Pipeline, cache: &CacheSpec, raw: Option<&Raw>) {
    let derived: Vec<&str> = pipeline
        .stages
        .iter()
        .filter(|s| s.storage() == Storage::Derived)
        .map(|s| s.name())
        .collect();
    for (i, name) in cache.persist.iter().enumerate() {
        let problem = match pipeline.stage_index(name) {
            None => "is not a stage of this pipeline",
            Some(s) if pipeline.stages[s].storage() == Storage::Stored => "is always stored",
            Some(_) => continue,
        };
        let span = raw
            .and_then(as_table)
            .and_then(|t| t.get("persist"))
            .map(|v| v.span())
            .unwrap_or(0..0);
        cx.key_error(
            span,
            &format!("cache.persist[{i}]"),
            format!(
                "`{name}` {problem}; the stages computed where they are consumed, which `persist` can keep, are: {}",
                derived.join(", ")
            ),
        );
    }
}

impl Experiment {
    /// Whether stage `s`'s values are written to the cache in this experiment.
    pub fn stores(&self, s: usize) -> bool {
        let st = &self.pipeline.stages[s];
        st.storage() == Storage::Stored || self.cache.persist.iter().any(|p| p == st.name())
    }
}
