//! The per-stage timing table of a run (thesis Tables 5.13 and 7.12): mean wall seconds
//! per shape of each step, from the times a run's `manifest.json` records.
//!
//! [`timing_table`] reads the run's [`Manifest`] (manifests of older runs load: every
//! field it reads is optional); it is a pure function of it; [`TimingTable::markdown`] and
//! [`TimingTable::csv`] render it (`timings.md`, `timings.csv` of every run report, and
//! `shapeprint report timings`). User documentation: `docs/experiments.md`, "timings.md".
//!
//! One row per (dataset, `operator.kind`); the columns follow the manifest's stage order:
//!
//! - per-shape stages (a list of keys per cell): the mean over the distinct entries of
//!   the row, split by `<stage>.kind` where the stage has one (descriptor, encoding);
//! - dataset stages (one key per cell): the mean over the distinct nodes of the row
//!   ("per fit" for the dictionary), and for `distance` that mean divided by the number
//!   of shapes N ("per query": the thesis's EMR column, "time to perform retrieval of
//!   one model");
//! - `operator+spectrum`: the thesis's KLBO/MFLO column (curvatures, matrices,
//!   eigenpairs: our operator stage computes the curvatures and the matrices, the
//!   spectrum stage the eigenpairs);
//! - `Total-<encoding>`: N × (operator + spectrum + Σ over the row's descriptor kinds of
//!   their mean + the encoding's mean + the per-query distance time of the cells with
//!   that encoding), one per (encoding kind, distance kind).
//!
//! `load` (reading the file) and `score` (evaluation) are not columns: the thesis
//! times neither.

use shapeprint_engine::manifest::{Manifest, ManifestCell, StageKeys};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// What a column holds.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnKind {
    /// Mean seconds per item of a per-item stage (of one `<stage>.kind`, if given).
    PerItem { stage: String, kind: Option<String> },
    /// Mean seconds per node of a dataset stage (dictionary: per fit).
    PerNode { stage: String, kind: Option<String> },
    /// Mean seconds of a distance node divided by the number of shapes.
    PerQuery { kind: Option<String> },
    /// Operator + spectrum (the thesis's KLBO / MFLO column).
    OperatorSpectrum,
    /// N × (operator + spectrum + Σ descriptors + encoding + per-query distance).
    Total {
        encoding: String,
        distance: Option<String>,
    },
}

/// One column: its CSV header, its Markdown header and what it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingColumn {
    pub id: String,
    pub label: String,
    pub kind: ColumnKind,
}

/// One row: a dataset and an operator kind.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingRow {
    pub dataset: String,
    /// `operator.kind` of the row's cells (empty for pipelines without an operator).
    pub operator: String,
    /// Shapes of the dataset (N).
    pub shapes: usize,
    /// Seconds per column (`None`: the row has no such entry, or none with a time).
    pub values: Vec<Option<f64>>,
    /// Distinct entries of the row without a recorded time (left out of the means).
    pub untimed: usize,
}

/// The timing table of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingTable {
    pub experiment: String,
    /// The timing tables of the thesis the experiment declares ("5.13", "7.12").
    pub thesis_tables: Vec<String>,
    pub jobs: Option<usize>,
    pub threads: Option<usize>,
    /// Hosts that computed the entries (sorted, distinct).
    pub hosts: Vec<String>,
    /// Whether the manifest records dataset-level times (`dataset_entries`).
    pub dataset_times: bool,
    /// Whether a descriptor of the run applies the curvature shift (eq. 4.1).
    pub shift: bool,
    pub columns: Vec<TimingColumn>,
    pub rows: Vec<TimingRow>,
}

/// The thesis's timing tables.
pub const THESIS_TIMING_TABLES: [&str; 2] = ["5.13", "7.12"];

/// Stages the table leaves out.
const SKIPPED: [&str; 2] = ["load", "score"];

/// The thesis's name of a method kind.
pub fn kind_label(kind: &str) -> String {
    match kind {
        "lbo" => "LBO",
        "klbo" => "KLBO",
        "tufted" => "tufted",
        "gl" => "GL",
        "wgl" => "WGL",
        "mflo" => "MFLO",
        "pcdl" => "PCDLaplace",
        "pbmht" => "PB-MHT",
        "shapedna" => "ShapeDNA",
        "gps" => "GPS",
        "hks" => "HKS",
        "sihks" => "SIHKS",
        "wks" => "WKS",
        "iwks" => "IWKS",
        "kmeans" => "k-means",
        "gmm" => "GMM",
        "vq" => "VQ",
        "bof" => "BoF",
        "llc" => "LLC",
        "fisher" => "FV",
        "super-vector" => "SV",
        "euclidean" => "Euclidean",
        "pca-euclidean" => "PCA-Euclidean",
        "manifold-ranking" => "MR",
        "emr" => "EMR",
        other => other,
    }
    .to_string()
}

fn param_kind(c: &ManifestCell, stage: &str) -> Option<String> {
    c.parameters
        .get(stage)?
        .get("kind")?
        .as_str()
        .map(str::to_string)
}

fn shift_enabled(c: &ManifestCell) -> bool {
    c.parameters
        .get("descriptor")
        .and_then(|d| d.get("shift"))
        .and_then(|s| s.get("enabled"))
        .and_then(|e| e.as_bool())
        .unwrap_or(false)
}

/// Mean of the recorded times of `keys` (sorted order: a fixed-order sum), and how
/// many keys have none.
fn mean_of<'a>(
    keys: &'a BTreeSet<String>,
    stage: &'a str,
    seconds: &HashMap<(&'a str, &'a str), Option<f64>>,
) -> (Option<f64>, usize) {
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut untimed = 0;
    for k in keys {
        match seconds.get(&(stage, k.as_str())).copied().flatten() {
            Some(s) => {
                sum += s;
                n += 1;
            }
            None => untimed += 1,
        }
    }
    ((n > 0).then(|| sum / n as f64), untimed)
}

/// A source column: stage, `<stage>.kind`, per item.
type ColKey = (String, Option<String>, bool);

/// Recorded seconds per (stage, key): the first time recorded for the entry.
type Seconds<'m> = HashMap<(&'m str, &'m str), Option<f64>>;

/// The timing table of a manifest.
pub fn timing_table(m: &Manifest) -> TimingTable {
    let order = stage_order(m);
    let (seconds, hosts) = entry_seconds(m);
    let mut g = Gathered::default();
    for c in &m.cells {
        g.add_cell(m, c);
    }
    // Stable: kinds keep their order of first appearance within a stage.
    g.cols
        .sort_by_key(|(s, _, _)| order.iter().position(|x| x == s).unwrap_or(usize::MAX));
    let (columns, col_src) = g.columns();
    let rows = (0..g.row_ids.len())
        .map(|r| g.row(r, &columns, &col_src, &seconds))
        .collect();
    TimingTable {
        experiment: m.experiment.clone(),
        thesis_tables: m
            .tables
            .iter()
            .filter(|t| THESIS_TIMING_TABLES.contains(&t.as_str()))
            .cloned()
            .collect(),
        jobs: m.jobs,
        threads: m.threads,
        hosts: hosts.into_iter().collect(),
        dataset_times: m.dataset_entries.is_some(),
        shift: g.shift,
        columns,
        rows,
    }
}

/// Stage order: the manifest's `stages`, then any other stage of the cells.
fn stage_order(m: &Manifest) -> Vec<String> {
    let mut order: Vec<String> = m.stages.iter().map(|s| s.stage.clone()).collect();
    for c in &m.cells {
        for s in c.keys.keys() {
            if !order.contains(s) {
                order.push(s.clone());
            }
        }
    }
    order
}

/// The recorded seconds of every entry (per-shape and dataset-level), and the hosts
/// that computed them.
fn entry_seconds(m: &Manifest) -> (Seconds<'_>, BTreeSet<String>) {
    let mut seconds: Seconds<'_> = HashMap::new();
    let mut hosts = BTreeSet::new();
    for e in m.entries.iter().chain(m.dataset_entries.iter().flatten()) {
        let slot = seconds
            .entry((e.stage.as_str(), e.key.as_str()))
            .or_insert(None);
        if slot.is_none() {
            *slot = e.seconds;
        }
        if let Some(h) = e.host.as_ref().filter(|h| !h.is_empty()) {
            hosts.insert(h.clone());
        }
    }
    (seconds, hosts)
}

/// The manifest's cells grouped by row: rows in order of first appearance; per row and
/// (stage, kind) the distinct keys; per row and (encoding kind, distance kind) the
/// distinct distance keys.
#[derive(Default)]
struct Gathered {
    row_ids: Vec<(String, String)>,
    row_keys: Vec<BTreeMap<ColKey, BTreeSet<String>>>,
    row_dist: Vec<BTreeMap<(String, Option<String>), BTreeSet<String>>>,
    row_shapes: Vec<usize>,
    /// Columns in order of first appearance (sorted by stage afterwards).
    cols: Vec<ColKey>,
    encodings: Vec<String>,
    distances: Vec<Option<String>>,
    shift: bool,
}

impl Gathered {
    /// The row of a cell (dataset, operator kind), added when new.
    fn row_of(&mut self, m: &Manifest, c: &ManifestCell) -> usize {
        let op = param_kind(c, "operator").unwrap_or_default();
        let id = (c.dataset.clone(), op);
        if let Some(r) = self.row_ids.iter().position(|x| *x == id) {
            return r;
        }
        self.row_ids.push(id);
        self.row_keys.push(BTreeMap::new());
        self.row_dist.push(BTreeMap::new());
        let n = m
            .datasets
            .iter()
            .find(|d| d.name == c.dataset)
            .map(|d| d.items)
            .filter(|&n| n > 0);
        self.row_shapes.push(n.unwrap_or(0));
        self.row_ids.len() - 1
    }

    /// Adds a cell's keys to its row, and its columns, encodings and distances.
    fn add_cell(&mut self, m: &Manifest, c: &ManifestCell) {
        let r = self.row_of(m, c);
        self.shift |= shift_enabled(c);
        for (stage, keys) in &c.keys {
            if SKIPPED.contains(&stage.as_str()) {
                if let (0, StageKeys::PerItem(v)) = (self.row_shapes[r], keys) {
                    self.row_shapes[r] = v.len();
                }
                continue;
            }
            // The operator's kind is the row.
            let kind = if stage == "operator" {
                None
            } else {
                param_kind(c, stage)
            };
            let (list, per_item) = match keys {
                StageKeys::One(k) => (std::slice::from_ref(k), false),
                StageKeys::PerItem(v) => (&v[..], true),
            };
            if per_item && self.row_shapes[r] == 0 {
                self.row_shapes[r] = list.len();
            }
            let ck: ColKey = (stage.clone(), kind.clone(), per_item);
            if !self.cols.contains(&ck) {
                self.cols.push(ck.clone());
            }
            self.row_keys[r]
                .entry(ck)
                .or_default()
                .extend(list.iter().cloned());
            if stage == "encoding"
                && let Some(k) = &kind
                && !self.encodings.contains(k)
            {
                self.encodings.push(k.clone());
            }
            if stage == "distance" && !per_item {
                if !self.distances.contains(&kind) {
                    self.distances.push(kind.clone());
                }
                if let Some(e) = param_kind(c, "encoding") {
                    self.row_dist[r]
                        .entry((e, kind.clone()))
                        .or_default()
                        .extend(list.iter().cloned());
                }
            }
        }
    }

    /// The table's columns with the source column of each (None: computed from others):
    /// the stages' columns, `operator+spectrum` after the spectrum, the totals last.
    fn columns(&self) -> (Vec<TimingColumn>, Vec<Option<ColKey>>) {
        let has = |s: &str| self.cols.iter().any(|(x, _, _)| x == s);
        let with_opspec = has("operator") && has("spectrum");
        let with_totals = with_opspec && has("descriptor") && has("encoding") && has("distance");
        let mut columns: Vec<TimingColumn> = Vec::new();
        let mut col_src: Vec<Option<ColKey>> = Vec::new();
        for ck in &self.cols {
            columns.push(stage_column(ck));
            col_src.push(Some(ck.clone()));
            if ck.0 == "spectrum" && with_opspec {
                columns.push(TimingColumn {
                    id: "operator+spectrum".into(),
                    label: "operator (matrices+curvature+eigenpairs)".into(),
                    kind: ColumnKind::OperatorSpectrum,
                });
                col_src.push(None);
            }
        }
        if with_totals {
            for column in total_columns(&self.encodings, &self.distances) {
                columns.push(column);
                col_src.push(None);
            }
        }
        (columns, col_src)
    }

    /// Row `r`: the value of every column, and the untimed entries of its sources.
    fn row(
        &self,
        r: usize,
        columns: &[TimingColumn],
        col_src: &[Option<ColKey>],
        seconds: &Seconds<'_>,
    ) -> TimingRow {
        let (dataset, operator) = &self.row_ids[r];
        let n = self.row_shapes[r];
        let mut untimed = 0;
        // Per source column: (present in the row, value).
        let mut got: HashMap<ColKey, Option<f64>> = HashMap::new();
        for src in col_src.iter().flatten() {
            if let Some(keys) = self.row_keys[r].get(src) {
                let (mean, u) = mean_of(keys, &src.0, seconds);
                untimed += u;
                got.insert(src.clone(), mean);
            }
        }
        let per_shape = |x: f64| (n > 0).then(|| x / n as f64);
        let values = columns
            .iter()
            .zip(col_src)
            .map(|(col, src)| match (&col.kind, src) {
                (ColumnKind::PerQuery { .. }, Some(src)) => {
                    got.get(src).copied().flatten().and_then(per_shape)
                }
                (_, Some(src)) => got.get(src).copied().flatten(),
                (ColumnKind::OperatorSpectrum, None) => operator_spectrum(&got),
                (ColumnKind::Total { encoding, distance }, None) => {
                    let query = self.row_dist[r]
                        .get(&(encoding.clone(), distance.clone()))
                        .and_then(|keys| mean_of(keys, "distance", seconds).0)
                        .and_then(per_shape);
                    total_value(&got, encoding, query, n)
                }
                _ => None,
            })
            .collect();
        TimingRow {
            dataset: dataset.clone(),
            operator: operator.clone(),
            shapes: n,
            values,
            untimed,
        }
    }
}

/// The column of a stage's source column: ids and labels per stage and kind.
fn stage_column(ck: &ColKey) -> TimingColumn {
    let (stage, kind, per_item) = ck;
    let kl = kind.as_deref().map(kind_label);
    let (id, label, kind) = match (stage.as_str(), per_item) {
        ("operator", true) => (
            "operator".to_string(),
            "matrices+curvature".to_string(),
            ColumnKind::PerItem {
                stage: stage.clone(),
                kind: None,
            },
        ),
        ("spectrum", true) => (
            "spectrum".to_string(),
            "eigenpairs".to_string(),
            ColumnKind::PerItem {
                stage: stage.clone(),
                kind: None,
            },
        ),
        ("distance", false) => (
            match kind {
                Some(k) => format!("distance:{k} per query"),
                None => "distance per query".to_string(),
            },
            format!("{} per query", kl.clone().unwrap_or("distance".into())),
            ColumnKind::PerQuery { kind: kind.clone() },
        ),
        (_, true) => (
            match kind {
                Some(k) => format!("{stage}:{k}"),
                None => stage.clone(),
            },
            kl.clone().unwrap_or(stage.clone()),
            ColumnKind::PerItem {
                stage: stage.clone(),
                kind: kind.clone(),
            },
        ),
        (_, false) => {
            // The dictionary's nodes are fits; other dataset stages' are runs.
            let per = if stage == "dictionary" { "fit" } else { "node" };
            (
                match kind {
                    Some(k) => format!("{stage}:{k} per {per}"),
                    None => format!("{stage} per {per}"),
                },
                match &kl {
                    Some(k) => format!("{stage} {k} (per {per})"),
                    None => format!("{stage} (per {per})"),
                },
                ColumnKind::PerNode {
                    stage: stage.clone(),
                    kind: kind.clone(),
                },
            )
        }
    };
    TimingColumn { id, label, kind }
}

/// One `Total-<encoding>` column per (encoding kind, distance kind); the distance is
/// named when there are several.
fn total_columns(encodings: &[String], distances: &[Option<String>]) -> Vec<TimingColumn> {
    let mut columns = Vec::new();
    for e in encodings {
        for d in distances {
            let suffix = if distances.len() > 1 {
                format!(
                    " ({})",
                    d.as_deref().map(kind_label).unwrap_or("distance".into())
                )
            } else {
                String::new()
            };
            columns.push(TimingColumn {
                id: match d {
                    Some(d) => format!("total:{e}+{d}"),
                    None => format!("total:{e}"),
                },
                label: format!("Total-{}{suffix}", kind_label(e)),
                kind: ColumnKind::Total {
                    encoding: e.clone(),
                    distance: d.clone(),
                },
            });
        }
    }
    columns
}

/// The mean of a per-item stage in a row (its first source column found).
fn stage_mean(got: &HashMap<ColKey, Option<f64>>, s: &str) -> Option<f64> {
    got.iter()
        .find(|((x, _, pi), _)| x == s && *pi)
        .and_then(|(_, v)| *v)
}

/// Operator + spectrum seconds per shape (both needed).
fn operator_spectrum(got: &HashMap<ColKey, Option<f64>>) -> Option<f64> {
    stage_mean(got, "operator")
        .zip(stage_mean(got, "spectrum"))
        .map(|(a, b)| a + b)
}

/// N × (operator + spectrum + Σ descriptor kinds + encoding + per-query distance), each
/// term needed.
fn total_value(
    got: &HashMap<ColKey, Option<f64>>,
    encoding: &str,
    query: Option<f64>,
    n: usize,
) -> Option<f64> {
    // Every descriptor kind of the row, each needing a time; summed in kind order.
    let mut descs: Vec<(&ColKey, Option<f64>)> = got
        .iter()
        .filter(|((s, _, pi), _)| s == "descriptor" && *pi)
        .map(|(k, v)| (k, *v))
        .collect();
    descs.sort_by(|a, b| a.0.cmp(b.0));
    let desc_sum: Option<f64> = if descs.is_empty() {
        None
    } else {
        descs.iter().map(|(_, v)| *v).sum()
    };
    let enc = got
        .get(&("encoding".to_string(), Some(encoding.to_string()), true))
        .copied()
        .flatten();
    match (operator_spectrum(got), desc_sum, enc, query) {
        (Some(a), Some(b), Some(c), Some(d)) => Some(n as f64 * (a + b + c + d)),
        _ => None,
    }
}

/// Seconds for a Markdown cell: 3 significant digits below 100, whole seconds above.
pub fn fmt_seconds(x: f64) -> String {
    if !x.is_finite() {
        return String::new();
    }
    let a = x.abs();
    if a >= 100.0 {
        format!("{x:.0}")
    } else if a == 0.0 {
        "0".to_string()
    } else {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    }
}

/// The line of a run's `summary.md` linking `timings.md` (named after the thesis tables
/// among `tables`: "Thesis Table 5.13 (per-stage timings): ...").
pub fn summary_link(tables: &[String]) -> String {
    let thesis: Vec<String> = tables
        .iter()
        .filter(|t| THESIS_TIMING_TABLES.contains(&t.as_str()))
        .map(|t| format!("Thesis Table {t}"))
        .collect();
    let name = if thesis.is_empty() {
        "Per-stage timings".to_string()
    } else {
        format!("{} (per-stage timings)", thesis.join(" / "))
    };
    format!("{name}: [timings.md](timings.md), [timings.csv](timings.csv).\n")
}

impl TimingTable {
    /// The table's name in headings: "Thesis Table 5.13" when the experiment declares it.
    pub fn title(&self) -> String {
        if self.thesis_tables.is_empty() {
            "Per-stage timings".to_string()
        } else {
            let t: Vec<String> = self
                .thesis_tables
                .iter()
                .map(|t| format!("Thesis Table {t}"))
                .collect();
            format!("{}: per-stage timings", t.join(" / "))
        }
    }

    /// `timings.csv`: `dataset,operator.kind,shapes,untimed`, then one column per
    /// [`TimingColumn::id`], in seconds (empty: no time).
    pub fn csv(&self) -> String {
        let mut head = vec![
            "dataset".to_string(),
            "operator.kind".to_string(),
            "shapes".to_string(),
            "untimed".to_string(),
        ];
        head.extend(self.columns.iter().map(|c| c.id.clone()));
        let line = |cells: &[String]| -> String {
            let mut s = cells
                .iter()
                .map(|c| shapeprint_render::report::csv::field(c))
                .collect::<Vec<_>>()
                .join(",");
            s.push('\n');
            s
        };
        let mut out = line(&head);
        for r in &self.rows {
            let mut cells = vec![
                r.dataset.clone(),
                r.operator.clone(),
                r.shapes.to_string(),
                r.untimed.to_string(),
            ];
            cells.extend(r.values.iter().map(|v| {
                v.map(shapeprint_render::report::csv::num)
                    .unwrap_or_default()
            }));
            out.push_str(&line(&cells));
        }
        out
    }

    /// `timings.md`: the table and what each column means.
    pub fn markdown(&self) -> String {
        let mut md = format!("# {} — {}\n\n", self.experiment, self.title());
        md.push_str(
            "Mean wall-clock seconds per shape of each step (the thesis's \"average computation time for one shape signature\"), over the distinct entries of the row's cells; totals over all N shapes. ",
        );
        let jobs = match self.jobs {
            Some(j) => format!("--jobs {j}"),
            None => "the default --jobs (one thread per core)".to_string(),
        };
        let threads = self
            .threads
            .map(|t| format!(", a pool of {t} thread(s)"))
            .unwrap_or_default();
        let hosts = if self.hosts.is_empty() {
            String::new()
        } else {
            format!(" on host {}", self.hosts.join(", "))
        };
        md.push_str(&format!(
            "Times are wall seconds measured on the machine that computed each entry{hosts}, with {jobs}{threads} in this run: an item is timed inside one worker while the others run, so on a shared or loaded machine it can take longer than alone. A cached item keeps the time of its first computation (which may have been another run with another thread count).\n\n"
        ));
        let mut head = vec![
            "dataset".to_string(),
            "operator".to_string(),
            "N".to_string(),
        ];
        head.extend(self.columns.iter().map(|c| c.label.clone()));
        md.push_str(&format!(
            "| {} |\n|{}|\n",
            head.join(" | "),
            head.iter().map(|_| "---").collect::<Vec<_>>().join("|")
        ));
        for r in &self.rows {
            let mut cells = vec![
                r.dataset.clone(),
                kind_label(&r.operator),
                r.shapes.to_string(),
            ];
            cells.extend(
                r.values
                    .iter()
                    .map(|v| v.map(fmt_seconds).unwrap_or_else(|| "–".into())),
            );
            md.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        md.push_str("\nColumns (seconds):\n\n");
        let mut notes: Vec<String> = Vec::new();
        let kinds = |pred: &dyn Fn(&ColumnKind) -> bool| -> bool {
            self.columns.iter().any(|c| pred(&c.kind))
        };
        if kinds(&|k| matches!(k, ColumnKind::PerItem { stage, .. } if stage == "operator")) {
            notes.push("matrices+curvature: the operator stage per shape: the curvatures (k₁ for the shift; for the KLBO also the mean curvature H) and the matrices W and M, one step in our pipeline.".into());
        }
        if kinds(&|k| matches!(k, ColumnKind::PerItem { stage, .. } if stage == "spectrum")) {
            notes.push("eigenpairs: the spectrum stage per shape (smallest k eigenpairs).".into());
        }
        if kinds(&|k| matches!(k, ColumnKind::OperatorSpectrum)) {
            notes.push("operator (matrices+curvature+eigenpairs): their sum, the thesis's KLBO (Table 5.13) / MFLO (Table 7.12) column.".into());
        }
        if kinds(&|k| matches!(k, ColumnKind::PerItem { stage, .. } if stage == "descriptor")) {
            let shift = if self.shift {
                " The curvature shift (eq. 4.1) is not a separate step in our pipeline: it is applied inside the descriptor stage, so each descriptor column includes it; the thesis's SHIFT column has no separate number here."
            } else {
                " No descriptor of this run applies the curvature shift (the thesis's SHIFT column)."
            };
            notes.push(format!(
                "HKS, SIHKS, WKS, IWKS, ...: the descriptor stage per shape, by descriptor kind.{shift}"
            ));
        }
        if kinds(&|k| matches!(k, ColumnKind::PerNode { stage, .. } if stage == "dictionary")) {
            notes.push("dictionary (per fit): mean seconds of one dictionary fit (one per descriptor and dictionary parameters, shared by the encodings using it); not per shape, and not in the thesis's tables or in the totals.".into());
        }
        if kinds(&|k| matches!(k, ColumnKind::PerItem { stage, .. } if stage == "encoding")) {
            notes.push("FV, SV, ...: the encoding stage per shape and descriptor (one encoding of one descriptor matrix), by encoding kind, averaged over the descriptor kinds.".into());
        }
        if kinds(&|k| matches!(k, ColumnKind::PerQuery { .. })) {
            notes.push("EMR per query, ...: the distance stage's seconds for the N × N matrix divided by N, by distance kind (the thesis's EMR column, \"time to perform retrieval of one model\"), averaged over the row's cells.".into());
            if !self.dataset_times {
                notes.push("This manifest records no dataset-level times (written before `dataset_entries` existed): the dictionary, distance and total columns are empty. `shapeprint report timings MANIFEST --cache DIR` fills them from the cache's provenance records.".into());
            }
        }
        if kinds(&|k| matches!(k, ColumnKind::Total { .. })) {
            notes.push("Total-FV, Total-SV: N × (operator + Σ of the row's descriptor columns + the encoding's column + the per-query distance time of the row's cells with that encoding): every descriptor of every shape, one encoding per shape, every shape retrieved. The thesis's Table 5.13 totals are N × (KLBO + HKS + SIHKS + WKS + IWKS + SHIFT + FV/4 + EMR) to rounding (SHREC'10: 200 × 31.9575 = 6,391.5 for its 6,390), i.e. its FV/SV columns time the four descriptors' encodings of a shape and the total counts one; Table 7.12's are within 0.4 % of N × (MFLO + the four descriptors + FV + EMR).".into());
        }
        for n in notes {
            md.push_str(&format!("- {n}\n"));
        }
        let untimed: usize = self.rows.iter().map(|r| r.untimed).sum();
        if untimed > 0 {
            md.push_str(&format!(
                "\n{untimed} entr{} without a recorded time (computed before provenance was recorded, or failed) are left out of the means (column `untimed` of timings.csv).\n",
                if untimed == 1 { "y" } else { "ies" }
            ));
        }
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// Per-item entries: (stage, key, seconds).
    fn items(list: &[(&str, &str, Option<f64>)]) -> Vec<serde_json::Value> {
        list.iter()
            .map(|(s, k, x)| json!({ "stage": s, "dataset": "d", "file": format!("/d/{k}.off"), "key": k, "seconds": x, "host": "h1" }))
            .collect()
    }

    fn cell(i: usize, op: &str, desc: &str, enc: &str) -> serde_json::Value {
        let o = |x: usize| format!("op-{op}-{x}");
        let s = |x: usize| format!("sp-{op}-{x}");
        let d = |x: usize| format!("de-{op}-{desc}-{x}");
        let e = |x: usize| format!("en-{op}-{desc}-{enc}-{x}");
        json!({
            "cell": i, "dataset": "d", "complete": true, "seed": 0,
            "parameters": {
                "operator": { "kind": op }, "spectrum": { "k": 10 },
                "descriptor": { "kind": desc, "shift": { "enabled": true } },
                "dictionary": { "kind": "gmm" }, "encoding": { "kind": enc },
                "distance": { "kind": "emr" }, "score": {}
            },
            "keys": {
                "load": ["l-0", "l-1"], "operator": [o(0), o(1)], "spectrum": [s(0), s(1)],
                "descriptor": [d(0), d(1)], "dictionary": format!("gm-{op}-{desc}"),
                "encoding": [e(0), e(1)], "distance": format!("di-{op}-{desc}-{enc}"),
                "score": format!("sc-{op}-{desc}-{enc}")
            }
        })
    }

    /// Two shapes, LBO and KLBO × HKS, WKS × FV, SV, EMR. Seconds chosen by hand.
    fn manifest(with_dataset_entries: bool) -> serde_json::Value {
        let mut cells = Vec::new();
        for op in ["lbo", "klbo"] {
            for desc in ["hks", "wks"] {
                for enc in ["fisher", "super-vector"] {
                    cells.push(cell(cells.len(), op, desc, enc));
                }
            }
        }
        let entries = items(&[
            ("load", "l-0", Some(0.01)),
            ("load", "l-1", Some(0.03)),
            ("operator", "op-lbo-0", Some(1.0)),
            ("operator", "op-lbo-1", Some(3.0)),
            ("spectrum", "sp-lbo-0", Some(10.0)),
            ("spectrum", "sp-lbo-1", Some(20.0)),
            ("descriptor", "de-lbo-hks-0", Some(0.5)),
            ("descriptor", "de-lbo-hks-1", Some(1.5)),
            ("descriptor", "de-lbo-wks-0", Some(0.2)),
            ("descriptor", "de-lbo-wks-1", Some(0.4)),
            ("encoding", "en-lbo-hks-fisher-0", Some(0.1)),
            ("encoding", "en-lbo-hks-fisher-1", Some(0.3)),
            ("encoding", "en-lbo-wks-fisher-0", Some(0.5)),
            ("encoding", "en-lbo-wks-fisher-1", Some(0.7)),
            ("encoding", "en-lbo-hks-super-vector-0", Some(1.0)),
            ("encoding", "en-lbo-hks-super-vector-1", Some(2.0)),
            ("encoding", "en-lbo-wks-super-vector-0", Some(3.0)),
            ("encoding", "en-lbo-wks-super-vector-1", Some(4.0)),
            // KLBO: one operator entry without a time.
            ("operator", "op-klbo-0", Some(2.0)),
            ("operator", "op-klbo-1", None),
            ("spectrum", "sp-klbo-0", Some(30.0)),
            ("spectrum", "sp-klbo-1", Some(40.0)),
            ("descriptor", "de-klbo-hks-0", Some(1.0)),
            ("descriptor", "de-klbo-hks-1", Some(1.0)),
            ("descriptor", "de-klbo-wks-0", Some(2.0)),
            ("descriptor", "de-klbo-wks-1", Some(2.0)),
            ("encoding", "en-klbo-hks-fisher-0", Some(1.0)),
            ("encoding", "en-klbo-hks-fisher-1", Some(1.0)),
            ("encoding", "en-klbo-wks-fisher-0", Some(1.0)),
            ("encoding", "en-klbo-wks-fisher-1", Some(1.0)),
            ("encoding", "en-klbo-hks-super-vector-0", Some(2.0)),
            ("encoding", "en-klbo-hks-super-vector-1", Some(2.0)),
            ("encoding", "en-klbo-wks-super-vector-0", Some(2.0)),
            ("encoding", "en-klbo-wks-super-vector-1", Some(2.0)),
        ]);
        let stages: Vec<serde_json::Value> = [
            "load",
            "operator",
            "spectrum",
            "descriptor",
            "dictionary",
            "encoding",
            "distance",
            "score",
        ]
        .iter()
        .map(|s| json!({ "stage": s, "seconds": 1.0 }))
        .collect();
        let mut m = json!({
            "schema_version": 1, "experiment": "hand", "tables": ["5.1", "5.13"],
            "jobs": 2, "datasets": [{ "name": "d", "items": 2 }],
            "stages": stages,
            "cells": cells, "entries": entries,
        });
        if with_dataset_entries {
            let ds = |s: &str, k: &str, x: f64| json!({ "stage": s, "dataset": "d", "key": k, "seconds": x, "host": "h1" });
            m["dataset_entries"] = json!([
                ds("dictionary", "gm-lbo-hks", 4.0),
                ds("dictionary", "gm-lbo-wks", 6.0),
                ds("distance", "di-lbo-hks-fisher", 0.2),
                ds("distance", "di-lbo-wks-fisher", 0.6),
                ds("distance", "di-lbo-hks-super-vector", 1.0),
                ds("distance", "di-lbo-wks-super-vector", 1.4),
                ds("dictionary", "gm-klbo-hks", 8.0),
                ds("dictionary", "gm-klbo-wks", 8.0),
                ds("distance", "di-klbo-hks-fisher", 2.0),
                ds("distance", "di-klbo-wks-fisher", 2.0),
                ds("distance", "di-klbo-hks-super-vector", 4.0),
                ds("distance", "di-klbo-wks-super-vector", 4.0),
                ds("score", "sc-lbo-hks-fisher", 9.0),
            ]);
        }
        m
    }

    fn table(m: &serde_json::Value) -> TimingTable {
        let tm = Manifest::from_json(&serde_json::to_vec(m).unwrap()).unwrap();
        timing_table(&tm)
    }

    fn value(t: &TimingTable, row: usize, id: &str) -> Option<f64> {
        let c = t
            .columns
            .iter()
            .position(|c| c.id == id)
            .unwrap_or_else(|| panic!("no column {id}: {:?}", t.columns));
        t.rows[row].values[c]
    }

    fn close(a: Option<f64>, b: f64) {
        let a = a.expect("a value");
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn columns_follow_the_stage_order_and_kinds() {
        let t = table(&manifest(true));
        let ids: Vec<&str> = t.columns.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "operator",
                "spectrum",
                "operator+spectrum",
                "descriptor:hks",
                "descriptor:wks",
                "dictionary:gmm per fit",
                "encoding:fisher",
                "encoding:super-vector",
                "distance:emr per query",
                "total:fisher+emr",
                "total:super-vector+emr",
            ]
        );
        let labels: Vec<&str> = t.columns.iter().map(|c| c.label.as_str()).collect();
        assert!(labels.contains(&"HKS") && labels.contains(&"SV"));
        assert!(labels.contains(&"EMR per query") && labels.contains(&"Total-FV"));
        assert_eq!(t.rows.len(), 2);
        assert_eq!(
            (t.rows[0].dataset.as_str(), t.rows[0].operator.as_str()),
            ("d", "lbo")
        );
        assert_eq!(t.rows[1].operator, "klbo");
        assert_eq!(t.rows[0].shapes, 2);
        assert_eq!(t.thesis_tables, ["5.13"]);
        assert_eq!(t.hosts, ["h1"]);
        assert!(t.shift && t.dataset_times);
    }

    #[test]
    fn means_match_hand_computation() {
        let t = table(&manifest(true));
        // LBO row.
        close(value(&t, 0, "operator"), 2.0); // (1 + 3) / 2
        close(value(&t, 0, "spectrum"), 15.0); // (10 + 20) / 2
        close(value(&t, 0, "operator+spectrum"), 17.0);
        close(value(&t, 0, "descriptor:hks"), 1.0); // (0.5 + 1.5) / 2
        close(value(&t, 0, "descriptor:wks"), 0.3); // (0.2 + 0.4) / 2
        close(value(&t, 0, "dictionary:gmm per fit"), 5.0); // (4 + 6) / 2
        close(value(&t, 0, "encoding:fisher"), 0.4); // (0.1 + 0.3 + 0.5 + 0.7) / 4
        close(value(&t, 0, "encoding:super-vector"), 2.5); // (1 + 2 + 3 + 4) / 4
        // (0.2 + 0.6 + 1.0 + 1.4) / 4 = 0.8 per matrix, / 2 shapes.
        close(value(&t, 0, "distance:emr per query"), 0.4);
        // 2 × (17 + 1.0 + 0.3 + 0.4 + (0.2 + 0.6)/2/2) = 2 × 18.9.
        close(value(&t, 0, "total:fisher+emr"), 37.8);
        // 2 × (17 + 1.3 + 2.5 + (1.0 + 1.4)/2/2) = 2 × 21.4.
        close(value(&t, 0, "total:super-vector+emr"), 42.8);
        assert_eq!(t.rows[0].untimed, 0);
        // KLBO row: the untimed operator entry is left out (mean of the one timed: 2).
        close(value(&t, 1, "operator"), 2.0);
        close(value(&t, 1, "spectrum"), 35.0);
        close(value(&t, 1, "operator+spectrum"), 37.0);
        close(value(&t, 1, "distance:emr per query"), 1.5); // (2+2+4+4)/4/2
        // 2 × (37 + 1 + 2 + 1 + 2/2) = 84; 2 × (37 + 3 + 2 + 4/2) = 88.
        close(value(&t, 1, "total:fisher+emr"), 84.0);
        close(value(&t, 1, "total:super-vector+emr"), 88.0);
        assert_eq!(t.rows[1].untimed, 1);
    }

    #[test]
    fn an_entry_shared_by_cells_counts_once() {
        // Descriptor variant A (1 s per shape) in two cells, B (4 s) in one: the mean
        // over distinct entries is 2.5; counting per cell would give 2.
        let mut m = manifest(true);
        let mut cells = Vec::new();
        for (i, variant, enc) in [
            (0, "A", "fisher"),
            (1, "A", "super-vector"),
            (2, "B", "fisher"),
        ] {
            let mut c = cell(i, "lbo", "hks", enc);
            c["keys"]["descriptor"] = json!([format!("{variant}0"), format!("{variant}1")]);
            cells.push(c);
        }
        m["cells"] = json!(cells);
        let mut entries = m["entries"].as_array().unwrap().clone();
        entries.extend(items(&[
            ("descriptor", "A0", Some(1.0)),
            ("descriptor", "A1", Some(1.0)),
            ("descriptor", "B0", Some(4.0)),
            ("descriptor", "B1", Some(4.0)),
        ]));
        m["entries"] = json!(entries);
        let t = table(&m);
        assert_eq!(t.rows.len(), 1);
        close(value(&t, 0, "descriptor:hks"), 2.5);
    }

    #[test]
    fn old_manifests_load_and_lack_only_the_dataset_times() {
        let mut m = manifest(false);
        // A manifest of schema 1 before `threads` and `dataset_entries`: also without
        // `stages` order, hosts or seconds keys of some entries.
        m.as_object_mut().unwrap().remove("stages");
        m["entries"][0].as_object_mut().unwrap().remove("seconds");
        let t = table(&m);
        assert!(!t.dataset_times);
        assert_eq!(t.threads, None);
        close(value(&t, 0, "operator"), 2.0);
        close(value(&t, 0, "descriptor:wks"), 0.3);
        assert_eq!(value(&t, 0, "distance:emr per query"), None);
        assert_eq!(value(&t, 0, "dictionary:gmm per fit"), None);
        assert_eq!(value(&t, 0, "total:fisher+emr"), None);
        assert!(t.markdown().contains("records no dataset-level times"));
        // Without `stages`, the order is the cells' (alphabetical) key order; the
        // operator still comes before the spectrum and their sum after the spectrum.
        let ids: Vec<&str> = t.columns.iter().map(|c| c.id.as_str()).collect();
        let at = |s: &str| ids.iter().position(|x| *x == s).unwrap();
        assert!(at("operator") < at("spectrum") && at("spectrum") < at("operator+spectrum"));
    }

    #[test]
    fn missing_times_are_filled_from_a_lookup() {
        let full = table(&manifest(true));
        let mut tm = Manifest::from_json(&serde_json::to_vec(&manifest(false)).unwrap()).unwrap();
        let ds = manifest(true)["dataset_entries"]
            .as_array()
            .unwrap()
            .clone();
        let lookup = |stage: &str, key: &str| -> Option<f64> {
            if stage == "operator" && key == "op-klbo-1" {
                return Some(4.0);
            }
            ds.iter()
                .find(|e| e["stage"] == stage && e["key"] == key)
                .and_then(|e| e["seconds"].as_f64())
        };
        // 12 dictionary/distance nodes, 1 score node, 1 untimed operator entry.
        assert_eq!(tm.fill_missing(lookup), 14);
        let t = timing_table(&tm);
        for id in [
            "dictionary:gmm per fit",
            "distance:emr per query",
            "total:fisher+emr",
        ] {
            assert_eq!(value(&t, 0, id), value(&full, 0, id), "{id}");
        }
        close(value(&t, 1, "operator"), 3.0); // (2 + 4) / 2 now
        assert_eq!(t.rows[1].untimed, 0);
        // Nothing left to fill.
        assert_eq!(tm.fill_missing(lookup), 0);
    }

    #[test]
    fn csv_and_markdown_carry_the_numbers_and_the_notes() {
        let t = table(&manifest(true));
        let csv = t.csv();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "dataset,operator.kind,shapes,untimed,operator,spectrum,operator+spectrum,descriptor:hks,descriptor:wks,dictionary:gmm per fit,encoding:fisher,encoding:super-vector,distance:emr per query,total:fisher+emr,total:super-vector+emr"
        );
        let lbo: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .skip(4)
            .map(|x| x.parse().unwrap())
            .collect();
        let want = [2.0, 15.0, 17.0, 1.0, 0.3, 5.0, 0.4, 2.5, 0.4, 37.8, 42.8];
        assert_eq!(lbo.len(), want.len());
        for (a, b) in lbo.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{csv}");
        }
        assert!(lines.next().unwrap().starts_with("d,klbo,2,1,2,35,37,"));
        let md = t.markdown();
        assert!(md.starts_with("# hand — Thesis Table 5.13: per-stage timings\n"));
        assert!(md.contains("with --jobs 2"), "{md}");
        assert!(md.contains("on host h1"));
        assert!(
            md.contains("| d | LBO | 2 | 2.00 | 15.0 | 17.0 | 1.00 | 0.300 |"),
            "{md}"
        );
        assert!(md.contains("keeps the time of its first computation"));
        assert!(md.contains("not a separate step in our pipeline"));
        assert!(md.contains("1 entry without a recorded time"));
    }

    #[test]
    fn summary_link_names_the_thesis_table() {
        let t = |v: &[&str]| summary_link(&v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(
            t(&["5.1", "5.13"]),
            "Thesis Table 5.13 (per-stage timings): [timings.md](timings.md), [timings.csv](timings.csv).\n"
        );
        assert!(t(&["7.7", "7.12"]).starts_with("Thesis Table 7.12 (per-stage timings)"));
        assert!(t(&["4.1"]).starts_with("Per-stage timings: [timings.md]"));
    }

    #[test]
    fn seconds_format() {
        assert_eq!(fmt_seconds(24.7412), "24.7");
        assert_eq!(fmt_seconds(0.004728), "0.00473");
        assert_eq!(fmt_seconds(6390.4), "6390");
        assert_eq!(fmt_seconds(1.0), "1.00");
        assert_eq!(fmt_seconds(0.0), "0");
    }

    #[test]
    fn pipelines_without_operator_get_plain_stage_columns() {
        let m = json!({
            "experiment": "syn", "datasets": [{ "name": "s", "items": 2 }],
            "stages": [{ "stage": "load" }, { "stage": "square" }, { "stage": "sum" }],
            "cells": [{ "cell": 0, "dataset": "s", "parameters": { "square": { "offset": 0 } },
                        "keys": { "load": ["a", "b"], "square": ["q0", "q1"], "sum": "s0" } }],
            "entries": [
                { "stage": "square", "dataset": "s", "key": "q0", "seconds": 0.25 },
                { "stage": "square", "dataset": "s", "key": "q1", "seconds": 0.75 }
            ],
            "dataset_entries": [{ "stage": "sum", "dataset": "s", "key": "s0", "seconds": 3.0 }]
        });
        let t = table(&m);
        let ids: Vec<&str> = t.columns.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["square", "sum per node"]);
        close(value(&t, 0, "square"), 0.5);
        close(value(&t, 0, "sum per node"), 3.0);
        assert_eq!(t.rows[0].operator, "");
        assert_eq!(t.title(), "Per-stage timings");
    }
}
