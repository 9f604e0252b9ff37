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

use super::stage::{
    Claim, DynParams, DynStage, ParamError, ParseParamsError, Pipeline, Precision, Registry,
    Storage,
};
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

type Span = std::ops::Range<usize>;

/// A cell's stage sections before expansion: section name to (table, span of the section).
type SectionTables = BTreeMap<&'static str, (DeTable<'static>, Span)>;

/// Reads the whole experiment, phase by phase, reporting errors in file order.
fn parse_all(
    cx: &mut Ctx<'_>,
    doc: &DeTable<'static>,
    doc_span: Span,
    opts: &LoadOptions,
    registry: &Registry,
) -> Option<Experiment> {
    let header = parse_header(cx, doc, registry)?;
    let pipeline = header.pipeline;
    let sections = pipeline.sections();
    check_top_sections(cx, doc, &sections);
    let report: ReportSpec = deserialize_section(cx, "report", doc.get("report"))?;
    let cache: CacheSpec = deserialize_section(cx, "cache", doc.get("cache"))?;
    check_persist(cx, &pipeline, &cache, doc.get("cache"));
    let datasets = parse_datasets(cx, doc, &doc_span, opts, &pipeline)?;
    if !cx.errors.is_empty() {
        return None;
    }
    let base = base_sections(doc, &doc_span, &sections);
    let variants = array_of_tables(cx, doc, "variant");
    let excludes = array_of_tables(cx, doc, "exclude");
    let grid = GridInput {
        base: &base,
        datasets: &datasets,
        variants: &variants,
        sections: &sections,
        seeds: &header.seeds,
        seed_is_axis: header.seed_is_axis,
    };
    let (mut raw_cells, mut axes) = expand_grid(cx, &grid);
    if !cx.errors.is_empty() {
        return None;
    }
    apply_excludes(cx, &excludes, &sections, &datasets.specs, &mut raw_cells);
    let mut cells = typed_cells(cx, &pipeline, &datasets.specs, &raw_cells, &axes);
    remove_constant_axes(&mut axes, &mut cells);
    check_compare(cx, doc, &report, &axes);
    if !cx.errors.is_empty() {
        return None;
    }
    Some(Experiment {
        file: cx.file.to_path_buf(),
        text: cx.text,
        name: header.name,
        description: header.section.description,
        tables: header.section.tables,
        pipeline,
        datasets: datasets.specs,
        report,
        cache,
        cells,
        axes,
        missing: datasets.missing,
    })
}

/// The `[experiment]` header: its section, the pipeline it names, the name, the seeds.
struct Header {
    section: ExperimentSection,
    pipeline: Pipeline,
    name: String,
    seeds: Vec<u64>,
    seed_is_axis: bool,
}

/// Parses `[experiment]`: the pipeline from the registry, the name, the tables, the seeds.
fn parse_header(cx: &mut Ctx<'_>, doc: &DeTable<'static>, registry: &Registry) -> Option<Header> {
    // [experiment], without `seed` (handled raw: integer or list).
    let mut raw = doc.get("experiment").cloned();
    let mut seed_raw: Option<Raw> = None;
    if let Some(v) = &mut raw {
        if let DeValue::Table(t) = v.get_mut() {
            seed_raw = t.remove("seed");
        } else {
            cx.key_error(v.span(), "experiment", "expected a table");
            return None;
        }
    }
    let section: ExperimentSection = deserialize_section(cx, "experiment", raw.as_ref())?;
    let pipeline = header_pipeline(cx, raw.as_ref(), &section, registry)?;
    let name = experiment_name(cx, &section);
    check_table_labels(cx, raw.as_ref(), &section.tables);
    let (seeds, seed_is_axis) = parse_seeds(cx, seed_raw.as_ref());
    Some(Header {
        section,
        pipeline,
        name,
        seeds,
        seed_is_axis,
    })
}

/// The span of `key`'s value in the `[experiment]` table (0..0 when absent).
fn header_span(raw: Option<&Raw>, key: &str) -> Span {
    raw.and_then(as_table)
        .and_then(|t| t.get(key))
        .map(|v| v.span())
        .unwrap_or(0..0)
}

/// The pipeline `[experiment] pipeline` names (the registry's default when absent).
fn header_pipeline(
    cx: &mut Ctx<'_>,
    raw: Option<&Raw>,
    section: &ExperimentSection,
    registry: &Registry,
) -> Option<Pipeline> {
    let pipeline_name = section
        .pipeline
        .clone()
        .unwrap_or_else(|| registry.default.into());
    let pipeline = (registry.by_name)(&pipeline_name);
    if pipeline.is_none() {
        cx.key_error(
            header_span(raw, "pipeline"),
            "experiment.pipeline",
            format!(
                "unknown pipeline `{pipeline_name}`, expected one of: {}",
                registry.names.join(", ")
            ),
        );
    }
    pipeline
}

/// The experiment's name (the file's stem when absent), checked to name a folder.
fn experiment_name(cx: &mut Ctx<'_>, section: &ExperimentSection) -> String {
    let name = section.name.clone().unwrap_or_else(|| {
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
    name
}

/// Thesis table labels: `4.1` (a table) or `fig-3.3` (a figure).
fn check_table_labels(cx: &mut Ctx<'_>, raw: Option<&Raw>, tables: &[String]) {
    let tables_span = header_span(raw, "tables");
    for (i, label) in tables.iter().enumerate() {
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
}

/// `experiment.seed`: the seeds (0 when absent) and whether they are an axis (a list).
fn parse_seeds(cx: &mut Ctx<'_>, seed_raw: Option<&Raw>) -> (Vec<u64>, bool) {
    let Some(s) = seed_raw else {
        return (vec![0], false);
    };
    let (elems, seed_is_axis): (Vec<Raw>, bool) = match s.get_ref() {
        DeValue::Array(a) => (a.iter().cloned().collect(), true),
        _ => (vec![s.clone()], false),
    };
    let mut seeds = Vec::new();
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
    (seeds, seed_is_axis)
}

/// Every top-level section is known to the engine or the pipeline, and a table.
fn check_top_sections(cx: &mut Ctx<'_>, doc: &DeTable<'static>, sections: &[&'static str]) {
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
}

/// The keys the stages of `section` claim by name, leaving out stage `except`.
fn claimed_keys(pipeline: &Pipeline, section: &str, except: Option<&str>) -> Vec<&'static str> {
    pipeline
        .stages
        .iter()
        .filter(|st| st.section() == section && Some(st.name()) != except)
        .flat_map(|st| match st.claim() {
            Claim::Keys(k) => k.to_vec(),
            _ => vec![],
        })
        .collect()
}

/// A dataset's keys for the stages of the `dataset` section, its `[dataset.override]`
/// and the span of its table.
struct DatasetTables {
    stage: DeTable<'static>,
    overrides: Option<Raw>,
    span: Span,
}

/// The experiment's datasets, resolved, with their stage tables.
struct Datasets {
    specs: Vec<DatasetSpec>,
    tables: Vec<DatasetTables>,
    /// More than one dataset: `dataset` is the outermost axis.
    is_axis: bool,
    /// Absent dataset folders (not schema errors).
    missing: Vec<ExperimentError>,
}

/// What every dataset is checked against: the pipeline, its dataset keys, the data root.
struct DatasetEnv<'a> {
    pipeline: &'a Pipeline,
    claims: Vec<&'static str>,
    root: PathBuf,
    root_from: &'static str,
}

/// One dataset's table while it is checked: its key prefix and where its keys are.
struct DatasetKeys<'a> {
    prefix: String,
    table: &'a DeTable<'static>,
    span: Span,
}

impl DatasetKeys<'_> {
    /// The span of `key`'s value, else that of the whole dataset table.
    fn span_of(&self, key: &str) -> Span {
        self.table
            .get(key)
            .map(|v| v.span())
            .unwrap_or(self.span.clone())
    }

    /// The key path `prefix.key`.
    fn key(&self, key: &str) -> String {
        format!("{}.{key}", self.prefix)
    }
}

/// Parses `[dataset]` or every `[[dataset]]`; None when the section is absent or malformed.
fn parse_datasets(
    cx: &mut Ctx<'_>,
    doc: &DeTable<'static>,
    doc_span: &Span,
    opts: &LoadOptions,
    pipeline: &Pipeline,
) -> Option<Datasets> {
    let claims = claimed_keys(pipeline, "dataset", None);
    let raws = dataset_raws(cx, doc, doc_span)?;
    let (root, root_from) = data_root(cx.file, opts);
    let env = DatasetEnv {
        pipeline,
        claims,
        root,
        root_from,
    };
    let mut out = Datasets {
        specs: Vec::new(),
        tables: Vec::new(),
        is_axis: raws.len() > 1,
        missing: Vec::new(),
    };
    for (di, raw) in raws.iter().enumerate() {
        parse_dataset(cx, &env, &mut out, di, raw);
    }
    Some(out)
}

/// The `[dataset]` table or the `[[dataset]]` tables, raw.
fn dataset_raws(cx: &mut Ctx<'_>, doc: &DeTable<'static>, doc_span: &Span) -> Option<Vec<Raw>> {
    let Some(v) = doc.get("dataset") else {
        cx.key_error(
            doc_span.start..doc_span.start,
            "dataset",
            "missing section: every experiment names a dataset",
        );
        return None;
    };
    match v.get_ref() {
        DeValue::Table(_) => Some(vec![v.clone()]),
        DeValue::Array(a) if a.iter().all(|x| as_table(x).is_some()) && !a.is_empty() => {
            Some(a.iter().cloned().collect())
        }
        _ => {
            cx.key_error(
                v.span(),
                "dataset",
                "expected a table or an array of tables",
            );
            None
        }
    }
}

/// Parses and checks dataset `di`; appends it to `out` unless its location is invalid.
fn parse_dataset(cx: &mut Ctx<'_>, env: &DatasetEnv<'_>, out: &mut Datasets, di: usize, raw: &Raw) {
    let prefix = if out.is_axis {
        format!("dataset[{di}]")
    } else {
        "dataset".to_string()
    };
    let mut t = as_table(raw).cloned().unwrap_or_default();
    let overrides = t.remove("override");
    // The keys stages read (sampling, rotation) stay in the stage table.
    let mut spec_t = t.clone();
    for k in &env.claims {
        spec_t.remove(*k);
    }
    let mut stage = DeTable::new();
    for (k, v) in t.iter() {
        if env.claims.contains(&k.get_ref().as_ref()) {
            stage.insert(k.clone(), v.clone());
        }
    }
    let Some(spec) =
        deserialize_section::<DatasetSection>(cx, &prefix, Some(&make_table(spec_t, raw.span())))
    else {
        return;
    };
    let d = DatasetKeys {
        prefix,
        table: &t,
        span: raw.span(),
    };
    let name = dataset_name(&spec, di);
    let Some((folder, present)) = dataset_location(cx, env, &d, &spec, &mut out.missing) else {
        return;
    };
    let files = FileBase {
        folder: folder.as_deref(),
        root: &env.root,
        present,
    };
    let classes = class_source(cx, &d, &files, spec.classes.as_ref());
    let poses = pose_source(cx, &d, &files, spec.poses.as_ref());
    check_patterns(cx, &d, &spec);
    check_truth_and_limit(cx, &d, &spec, env.pipeline);
    if let Some(c) = &spec.control {
        check_control(cx, &d, c, env.pipeline);
    }
    if out.specs.iter().any(|x| x.name == name) {
        cx.key_error(
            raw.span(),
            &d.key("name"),
            format!("dataset name `{name}` is used twice"),
        );
    }
    out.specs.push(DatasetSpec {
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
    out.tables.push(DatasetTables {
        stage,
        overrides,
        span: raw.span(),
    });
}

/// The dataset's name: `name`, else the folder's name, else the built-in's, else `datasetN`.
fn dataset_name(spec: &DatasetSection, di: usize) -> String {
    spec.name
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
        .unwrap_or_else(|| format!("dataset{di}"))
}

/// `path` or `builtin` (exactly one): the resolved folder and whether it exists. An
/// absent folder goes to `missing`; None after a schema error.
fn dataset_location(
    cx: &mut Ctx<'_>,
    env: &DatasetEnv<'_>,
    d: &DatasetKeys<'_>,
    spec: &DatasetSection,
    missing: &mut Vec<ExperimentError>,
) -> Option<(Option<PathBuf>, bool)> {
    match (&spec.path, &spec.builtin) {
        (Some(_), Some(_)) | (None, None) => {
            cx.key_error(
                d.span.clone(),
                &d.prefix,
                "expected exactly one of `path` (a folder of shape files) or `builtin`",
            );
            None
        }
        (Some(p), None) => {
            let p = PathBuf::from(p);
            let f = if p.is_absolute() { p } else { env.root.join(p) };
            let present = f.is_dir();
            if !present {
                missing.push(ExperimentError::MissingDataset {
                    file: cx.file.to_path_buf(),
                    line: cx.line(&d.span_of("path")),
                    key: d.key("path"),
                    path: f.clone(),
                    root: env.root.clone(),
                    from: env.root_from,
                });
            }
            Some((Some(f), present))
        }
        (None, Some(b)) => {
            let names = shapeprint_numerics::dataset::builtin::NAMES;
            if names.contains(&b.as_str()) {
                return Some((None, true));
            }
            let avail = if names.is_empty() {
                "no built-in dataset is available in this build".to_string()
            } else {
                format!("expected one of: {}", names.join(", "))
            };
            cx.key_error(
                d.span_of("builtin"),
                &d.key("builtin"),
                format!("unknown built-in dataset `{b}`: {avail}"),
            );
            None
        }
    }
}

/// Where a dataset's class and pose files are resolved, and whether to check they exist.
struct FileBase<'a> {
    folder: Option<&'a Path>,
    root: &'a Path,
    present: bool,
}

/// A class or pose file: absolute, or relative to the dataset folder (else the data
/// root); an error when the dataset folder exists but the file does not.
fn resolve_file(
    cx: &mut Ctx<'_>,
    d: &DatasetKeys<'_>,
    files: &FileBase<'_>,
    key: &str,
    v: &str,
) -> PathBuf {
    let p = PathBuf::from(v);
    let p = if p.is_absolute() {
        p
    } else {
        files.folder.unwrap_or(files.root).join(p)
    };
    if files.present && !p.is_file() {
        let span = d.span_of(key);
        let e = ExperimentError::MissingFile {
            file: cx.file.to_path_buf(),
            line: cx.line(&span),
            key: d.key(key),
            path: p.clone(),
        };
        cx.errors.push(e);
    }
    p
}

/// `classes`: a file (PSB .cla or CSV), a CSV with a named column, or a stem pattern.
fn class_source(
    cx: &mut Ctx<'_>,
    d: &DatasetKeys<'_>,
    files: &FileBase<'_>,
    v: Option<&LabelsValue>,
) -> Option<ClassSource> {
    Some(match v? {
        LabelsValue::File(f) => ClassSource::from_file(resolve_file(cx, d, files, "classes", f)),
        LabelsValue::Pattern(t) => ClassSource::Pattern(t.pattern.clone()),
        LabelsValue::Csv(t) => ClassSource::Csv {
            path: resolve_file(cx, d, files, "classes", &t.csv),
            column: t.column.clone().unwrap_or_else(|| {
                shapeprint_numerics::dataset::truth::DEFAULT_CLASS_COLUMN.to_string()
            }),
        },
    })
}

/// `poses`: a pose file or a stem pattern (a class CSV's `pose` column is read with the classes).
fn pose_source(
    cx: &mut Ctx<'_>,
    d: &DatasetKeys<'_>,
    files: &FileBase<'_>,
    v: Option<&LabelsValue>,
) -> Option<PoseSource> {
    match v? {
        LabelsValue::File(f) => Some(PoseSource::File(resolve_file(cx, d, files, "poses", f))),
        LabelsValue::Pattern(t) => Some(PoseSource::Pattern(t.pattern.clone())),
        LabelsValue::Csv(_) => {
            cx.key_error(
                d.span_of("poses"),
                &d.key("poses"),
                "expected a pose file or { pattern = \"REGEX\" } (a class CSV's `pose` column is read with the classes)",
            );
            None
        }
    }
}

/// `classes`/`poses` patterns are valid regular expressions; a class pattern has a group.
fn check_patterns(cx: &mut Ctx<'_>, d: &DatasetKeys<'_>, spec: &DatasetSection) {
    for (key, v) in [("classes", &spec.classes), ("poses", &spec.poses)] {
        if let Some(LabelsValue::Pattern(t)) = v
            && let Err(e) = regex::Regex::new(&t.pattern)
        {
            cx.key_error(
                d.span_of(key),
                &d.key(&format!("{key}.pattern")),
                format!("invalid regular expression: {e}"),
            );
        } else if key == "classes"
            && let Some(LabelsValue::Pattern(t)) = v
            && regex::Regex::new(&t.pattern).is_ok_and(|r| r.captures_len() < 2)
        {
            cx.key_error(
                d.span_of(key),
                &d.key(&format!("{key}.pattern")),
                "expected a capture group: the first group of each file's stem is its class, e.g. '^([a-z]+)[0-9]+'",
            );
        }
    }
}

/// A pipeline scoring against truth needs classes; `limit` is positive.
fn check_truth_and_limit(
    cx: &mut Ctx<'_>,
    d: &DatasetKeys<'_>,
    spec: &DatasetSection,
    pipeline: &Pipeline,
) {
    if pipeline.scores_truth && spec.builtin.is_none() && spec.classes.is_none() {
        cx.key_error(
            d.span.clone(),
            &d.key("classes"),
            format!(
                "the `{}` pipeline scores retrieval against ground truth, but the dataset has none: expected `classes = \"classes.cla\"` (PSB, by model id), `classes = \"classes.csv\"` (columns file,class) or `classes = {{ pattern = \"REGEX\" }}` (first group of each file stem)",
                pipeline.name
            ),
        );
    }
    if spec.limit == Some(0) {
        cx.key_error(
            d.span_of("limit"),
            &d.key("limit"),
            "expected a positive number of items",
        );
    }
}

/// `control`: only for a pipeline with scores, distinct seeds, at least two permutations.
fn check_control(cx: &mut Ctx<'_>, d: &DatasetKeys<'_>, c: &ControlSpec, pipeline: &Pipeline) {
    let key = d.key("control");
    if !pipeline.scores_truth {
        cx.key_error(
            d.span_of("control"),
            &key,
            format!(
                "the `{}` pipeline computes no scores against ground truth, which a shuffled-label control re-scores",
                pipeline.name
            ),
        );
    } else if c.shuffled_labels.is_empty() {
        cx.key_error(
            d.span_of("control"),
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
            d.span_of("control"),
            &format!("{key}.shuffled_labels[{i}]"),
            format!("seed {x} is listed twice, expected distinct seeds"),
        );
    } else if c.permutations < 2 {
        cx.key_error(
            d.span_of("control"),
            &format!("{key}.permutations"),
            format!(
                "got {}, expected at least 2 (a standard deviation needs two)",
                c.permutations
            ),
        );
    }
}

/// The top-level stage sections (all but `dataset`), empty where absent.
fn base_sections(
    doc: &DeTable<'static>,
    doc_span: &Span,
    sections: &[&'static str],
) -> SectionTables {
    let mut base = SectionTables::new();
    for s in sections {
        if *s == "dataset" {
            continue;
        }
        let (t, span) = match doc.get(*s) {
            Some(v) => (as_table(v).cloned().unwrap_or_default(), v.span()),
            None => (DeTable::new(), doc_span.start..doc_span.start),
        };
        base.insert(*s, (t, span));
    }
    base
}

/// The `[[key]]` tables, raw (none, and an error, when `key` is not an array of tables).
fn array_of_tables(cx: &mut Ctx<'_>, doc: &DeTable<'static>, key: &str) -> Vec<Raw> {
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
}

/// One cell of the grid before its sections are deserialised.
struct RawCell {
    dataset: usize,
    seed: u64,
    sections: BTreeMap<&'static str, Raw>,
}

/// A grid axis inside one section set: section, key path in it, the values.
type Axis = (&'static str, String, Vec<Raw>);

/// What the grid is expanded from.
struct GridInput<'a> {
    base: &'a SectionTables,
    datasets: &'a Datasets,
    variants: &'a [Raw],
    sections: &'a [&'static str],
    seeds: &'a [u64],
    seed_is_axis: bool,
}

/// Appends `axis` unless it is already listed.
fn push_axis(axes: &mut Vec<String>, axis: String) {
    if !axes.contains(&axis) {
        axes.push(axis);
    }
}

/// Expands the grid: per dataset its overrides, its variant sets, each set's axes;
/// returns the raw cells and the axes in grid order.
fn expand_grid(cx: &mut Ctx<'_>, g: &GridInput<'_>) -> (Vec<RawCell>, Vec<String>) {
    let mut cells: Vec<RawCell> = Vec::new();
    let mut axes: Vec<String> = Vec::new();
    if g.datasets.is_axis {
        axes.push("dataset".into());
    }
    let mut variant_axes: Vec<String> = Vec::new();
    for (di, dt) in g.datasets.tables.iter().enumerate() {
        let with_ov = apply_overrides(cx, g.base, dt, g.sections);
        let mut sets = vec![with_ov.clone()];
        for (vi, v) in g.variants.iter().enumerate() {
            let Some(vt) = as_table(v) else { continue };
            let variant = Variant {
                index: vi,
                table: vt,
                dataset: &g.datasets.specs[di].name,
            };
            if let Some(set) = apply_variant(cx, g, &with_ov, &variant, &mut variant_axes) {
                sets.push(set);
            }
        }
        for set in &sets {
            let set_axes = section_axes(cx, set, g.sections, &mut axes);
            if set_axes.iter().any(|a| a.2.is_empty()) {
                continue;
            }
            grid_product(set, &set_axes, di, g.seeds, &mut cells);
        }
    }
    for a in variant_axes {
        push_axis(&mut axes, a);
    }
    if g.seed_is_axis {
        axes.push("experiment.seed".into());
    }
    (cells, axes)
}

/// The base sections with the dataset's stage keys and its `[dataset.override]` merged in.
fn apply_overrides(
    cx: &mut Ctx<'_>,
    base: &SectionTables,
    dt: &DatasetTables,
    sections: &[&'static str],
) -> SectionTables {
    let mut with_ov = base.clone();
    with_ov.insert("dataset", (dt.stage.clone(), dt.span.clone()));
    let Some(ov) = &dt.overrides else {
        return with_ov;
    };
    let Some(ot) = as_table(ov) else {
        cx.key_error(
            ov.span(),
            "dataset.override",
            "expected a table of sections",
        );
        return with_ov;
    };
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
    with_ov
}

/// One `[[variant]]` table as applied to one dataset.
struct Variant<'a> {
    index: usize,
    table: &'a DeTable<'static>,
    /// The name of the dataset the variant is applied to.
    dataset: &'a str,
}

/// The sections of `variant` merged over `with_ov`, or None when it is restricted to
/// other datasets. What it sets is recorded in `variant_axes`.
fn apply_variant(
    cx: &mut Ctx<'_>,
    g: &GridInput<'_>,
    with_ov: &SectionTables,
    variant: &Variant<'_>,
    variant_axes: &mut Vec<String>,
) -> Option<SectionTables> {
    let mut set = with_ov.clone();
    let mut applies = true;
    for (k, val) in variant.table.iter() {
        let key = format!("variant[{}].{}", variant.index, k.get_ref());
        if k.get_ref() == "dataset" {
            let names = variant_datasets(cx, &key, val, &g.datasets.specs);
            applies = names.iter().any(|n| n == variant.dataset);
            continue;
        }
        match (set.get_mut(k.get_ref().as_ref()), as_table(val)) {
            (Some((bt, _)), Some(t)) => {
                merge(bt, t);
                // What a variant sets distinguishes its cells: an axis.
                leaf_paths(t, k.get_ref(), variant_axes);
            }
            (Some(_), None) => cx.key_error(val.span(), &key, "expected a table"),
            (None, _) => cx.key_error(
                k.span(),
                &key,
                format!(
                    "unknown section, expected `dataset` or one of: {}",
                    g.sections.join(", ")
                ),
            ),
        }
    }
    applies.then_some(set)
}

/// A variant's `dataset = "name"` or list of names, each checked to name a dataset.
fn variant_datasets(
    cx: &mut Ctx<'_>,
    key: &str,
    val: &Raw,
    datasets: &[DatasetSpec],
) -> Vec<String> {
    let names: Vec<String> = match val.get_ref() {
        DeValue::String(s) => vec![s.to_string()],
        DeValue::Array(a) => a
            .iter()
            .filter_map(|x| x.get_ref().as_str().map(str::to_string))
            .collect(),
        _ => {
            cx.key_error(
                val.span(),
                key,
                "expected a dataset name or a list of names",
            );
            vec![]
        }
    };
    for n in &names {
        if !datasets.iter().any(|d| &d.name == n) {
            cx.key_error(val.span(), key, format!("no dataset is named `{n}`"));
        }
    }
    names
}

/// The axes of one section set in pipeline section order (recorded in `seen`); an
/// empty list is an error.
fn section_axes(
    cx: &mut Ctx<'_>,
    set: &SectionTables,
    sections: &[&'static str],
    seen: &mut Vec<String>,
) -> Vec<Axis> {
    let mut axes: Vec<Axis> = Vec::new();
    for s in sections {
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
        push_axis(seen, full);
    }
    axes
}

/// The product of a set's axes (first slowest), each point once per seed (innermost).
fn grid_product(
    set: &SectionTables,
    axes: &[Axis],
    di: usize,
    seeds: &[u64],
    out: &mut Vec<RawCell>,
) {
    let total: usize = axes.iter().map(|a| a.2.len()).product();
    for n in 0..total {
        let mut rem = n;
        let mut choice = vec![0usize; axes.len()];
        for (i, a) in axes.iter().enumerate().rev() {
            choice[i] = rem % a.2.len();
            rem /= a.2.len();
        }
        let mut secs = set.clone();
        for (i, (s, p, els)) in axes.iter().enumerate() {
            if let Some((t, _)) = secs.get_mut(s) {
                let path: Vec<&str> = p.split('.').collect();
                set_path(t, &path, els[choice[i]].clone());
            }
        }
        for &seed in seeds {
            out.push(RawCell {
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

/// One `[[exclude]]` condition: key path, value, span.
type ExcludePair = (String, serde_json::Value, Span);

/// Removes the cells every condition of some `[[exclude]]` matches; each condition must
/// match some cell, and some cell must remain.
fn apply_excludes(
    cx: &mut Ctx<'_>,
    excludes: &[Raw],
    sections: &[&'static str],
    datasets: &[DatasetSpec],
    cells: &mut Vec<RawCell>,
) {
    let ex_pairs = exclude_pairs(cx, excludes, sections);
    let matches = |c: &RawCell, p: &str, v: &serde_json::Value| {
        cell_value(c, datasets, p).is_some_and(|cv| same_value(&cv, v))
    };
    for (ei, pairs) in ex_pairs.iter().enumerate() {
        for (p, v, span) in pairs {
            if !cells.iter().any(|c| matches(c, p, v)) {
                cx.key_error(
                    span.clone(),
                    &format!("exclude[{ei}].{p}"),
                    format!("matches no cell of the grid (no cell has {p} = {v})"),
                );
            }
        }
    }
    cells.retain(|c| {
        !ex_pairs
            .iter()
            .any(|pairs| !pairs.is_empty() && pairs.iter().all(|(p, v, _)| matches(c, p, v)))
    });
    if cells.is_empty() && cx.errors.is_empty() {
        cx.key_error(0..0, "exclude", "every cell of the grid is excluded");
    }
}

/// Each `[[exclude]]` table as the key paths and values it matches: `operator = "klbo"`
/// is `operator.kind = "klbo"`.
fn exclude_pairs(
    cx: &mut Ctx<'_>,
    excludes: &[Raw],
    sections: &[&'static str],
) -> Vec<Vec<ExcludePair>> {
    let mut ex_pairs = Vec::new();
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
                        flat_pairs(inner, s, &mut pairs);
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
    ex_pairs
}

/// The leaves of a table as (dotted path, value, span).
fn flat_pairs(t: &DeTable<'static>, prefix: &str, out: &mut Vec<ExcludePair>) {
    for (k, v) in t.iter() {
        let p = join(prefix, k.get_ref());
        match v.get_ref() {
            DeValue::Table(i) => flat_pairs(i, &p, out),
            _ => out.push((p, raw_to_json(v), v.span())),
        }
    }
}

/// The value a raw cell takes at `path`: `dataset` (its name), `seed`, or `section.key`.
fn cell_value(c: &RawCell, datasets: &[DatasetSpec], path: &str) -> Option<serde_json::Value> {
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
}

/// Equal as numbers when both are numbers (`3` matches `3.0`), else equal as JSON.
fn same_value(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Each raw cell's typed parameters per stage, with its axis values; cells whose
/// parameters are identical are kept once, cells with errors dropped.
fn typed_cells(
    cx: &mut Ctx<'_>,
    pipeline: &Pipeline,
    datasets: &[DatasetSpec],
    raw_cells: &[RawCell],
    axes: &[String],
) -> Vec<Cell> {
    let mut cells: Vec<Cell> = Vec::new();
    for rc in raw_cells {
        let mut ok = check_unknown_keys(cx, pipeline, rc);
        let mut params = Vec::new();
        for st in &pipeline.stages {
            let (t, span) = stage_table(pipeline, st.as_ref(), rc);
            match parse_stage(cx, st.as_ref(), t, span) {
                Some(p) => params.push(p),
                None => ok = false,
            }
        }
        if !ok {
            continue;
        }
        let axis_values = axes
            .iter()
            .map(|a| {
                let v = match a.as_str() {
                    "dataset" => serde_json::Value::String(datasets[rc.dataset].name.clone()),
                    "experiment.seed" => serde_json::Value::from(rc.seed),
                    // The value the cell's stages actually use (canonical parameters):
                    // an axis of another kind's options is blank for this kind.
                    p => canonical_value(pipeline, &params, p).unwrap_or(serde_json::Value::Null),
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
    cells
}

/// In a section no stage takes whole (`Claim::Rest`), every key is claimed by a stage.
fn check_unknown_keys(cx: &mut Ctx<'_>, pipeline: &Pipeline, rc: &RawCell) -> bool {
    let mut ok = true;
    for s in &pipeline.sections() {
        // Keys claimed explicitly by some stage of this section.
        let claimed = claimed_keys(pipeline, s, None);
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
    ok
}

/// The keys of its section a stage claims, plus the keys of other sections it peeks
/// at, and the span of its section.
fn stage_table(pipeline: &Pipeline, st: &dyn DynStage, rc: &RawCell) -> (DeTable<'static>, Span) {
    let sec = rc
        .sections
        .get(st.section())
        .cloned()
        .unwrap_or_else(|| make_table(DeTable::new(), 0..0));
    let span = sec.span();
    let all = as_table(&sec).cloned().unwrap_or_default();
    let claimed_elsewhere = claimed_keys(pipeline, st.section(), Some(st.name()));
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
    (t, span)
}

/// A stage's typed parameters from its table; None, and the error, when rejected.
fn parse_stage(
    cx: &mut Ctx<'_>,
    st: &dyn DynStage,
    t: DeTable<'static>,
    span: Span,
) -> Option<(DynParams, serde_json::Value)> {
    let table = make_table(t.clone(), span.clone());
    match st.parse(table) {
        Ok(p) => Some(p),
        Err(ParseParamsError::Serde(e)) => {
            let espan = e.span().unwrap_or(span.clone());
            let key =
                path_of_span(&t, &espan, st.section()).unwrap_or_else(|| st.section().to_string());
            cx.key_error(espan, &key, e.message().to_string());
            None
        }
        Err(ParseParamsError::Check(pe)) => {
            check_error(cx, st.section(), &t, span, &pe);
            None
        }
    }
}

/// Reports a stage's `check` error at the key it names (the section when none).
fn check_error(cx: &mut Ctx<'_>, section: &str, t: &DeTable<'static>, span: Span, pe: &ParamError) {
    let path: Vec<&str> = pe.key.split('.').collect();
    let vspan = get_path(t, &path).map(|v| v.span()).unwrap_or(span);
    let key = if pe.key.is_empty() {
        section.to_string()
    } else {
        join(section, &pe.key)
    };
    let got = get_path(t, &path)
        .map(|v| format!("got {}, ", raw_to_json(v)))
        .unwrap_or_default();
    let message = if pe.complete {
        pe.expected.clone()
    } else {
        format!("impossible value: {got}expected {}", pe.expected)
    };
    cx.key_error(vspan, &key, message);
}

/// An axis along which every cell takes the same value (a list of one value, such as
/// one training list) is not an axis: it would only repeat that value in every row.
fn remove_constant_axes(axes: &mut Vec<String>, cells: &mut [Cell]) {
    let constant: Vec<usize> = (0..axes.len())
        .filter(|&a| {
            cells
                .windows(2)
                .all(|w| w[0].axis_values[a].1 == w[1].axis_values[a].1)
        })
        .collect();
    for &a in constant.iter().rev() {
        axes.remove(a);
        for c in cells.iter_mut() {
            c.axis_values.remove(a);
        }
    }
}

/// `[report] compare` axes must be axes of the grid.
fn check_compare(cx: &mut Ctx<'_>, doc: &DeTable<'static>, report: &ReportSpec, axes: &[String]) {
    for (i, c) in report.compare.iter().enumerate() {
        if !axes.contains(&c.axis) {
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
                    axes.join(", ")
                ),
            );
        }
    }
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
