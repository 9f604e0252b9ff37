//! The run's report folder: `scores.csv`, `summary.md`, `scores-by-seed.csv`,
//! `compare-*.csv`, `failures.csv`, the final stages' own files and `manifest.json`;
//! then whatever the pipeline's [`ReportExtension`] adds (the retrieval pipeline: the
//! shuffled-label control, the timing table, the HTML pages).
//! Everything except the manifest's timings is a function of the cached values only.

use super::exec::{RunOptions, RunOutcome, final_values, report_ctx};
use super::manifest::Manifest;
use super::plan::Plan;
use super::schema::Experiment;
use super::stage::{SummaryCell, Value};
use shapeprint_numerics::io_util::{self, PathError};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

/// A JSON scalar as a table cell (strings unquoted, null empty).
pub fn scalar(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    }
}

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(&format!("{prefix}.{k}"), x, out);
            }
        }
        other => out.push((prefix.to_string(), scalar(other))),
    }
}

/// One cell's parameter columns: `dataset`, `seed`, then every stage's parameters as
/// `section.key` (stage order, keys sorted).
pub fn parameter_columns(exp: &Experiment, cell: usize) -> Vec<(String, String)> {
    let c = &exp.cells[cell];
    let mut out = vec![
        ("dataset".to_string(), exp.datasets[c.dataset].name.clone()),
        ("seed".to_string(), c.seed.to_string()),
    ];
    for (s, st) in exp.pipeline.stages.iter().enumerate() {
        let mut cols = Vec::new();
        flatten(st.section(), &c.params[s].1, &mut cols);
        for col in cols {
            if !out.iter().any(|(k, _)| *k == col.0) {
                out.push(col);
            }
        }
    }
    out
}

/// A table of strings (`scores.csv` and the other CSV files).
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// The table of rows given as (column, value) lists: columns in order of appearance.
pub fn table_of(rows: &[Vec<(String, String)>]) -> Table {
    table_with_last(rows, &[])
}

/// As [`table_of`], with the columns named in `last` after all others (result columns
/// after every parameter column, whichever cell introduced a parameter).
fn table_with_last(rows: &[Vec<(String, String)>], last: &[String]) -> Table {
    let mut header: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in r {
            if !header.contains(k) && !last.contains(k) {
                header.push(k.clone());
            }
        }
    }
    header.extend(last.iter().cloned());
    let rows = rows
        .iter()
        .map(|r| {
            header
                .iter()
                .map(|h| {
                    r.iter()
                        .find(|(k, _)| k == h)
                        .map(|(_, v)| v.clone())
                        .unwrap_or_default()
                })
                .collect()
        })
        .collect();
    Table { header, rows }
}

/// The table as CSV.
pub fn csv_bytes(t: &Table) -> Result<Vec<u8>, std::io::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&t.header)?;
    for r in &t.rows {
        w.write_record(r)?;
    }
    w.into_inner()
        .map_err(|e| std::io::Error::other(e.to_string()))
}

fn safe_relative(p: &str) -> Option<PathBuf> {
    let p = Path::new(p);
    if p.components().all(|c| matches!(c, Component::Normal(_))) && !p.as_os_str().is_empty() {
        Some(p.to_path_buf())
    } else {
        None
    }
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = if xs.len() > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, sd)
}

/// Longest value a table cell shows before it is abbreviated (`abbreviate`).
pub const TABLE_VALUE_CHARS: usize = 32;

/// A value as a table cell shows it: values longer than `max` characters are cut to their
/// first `max − 1` characters and `…` (full values stay in the CSV files).
pub fn abbreviate(value: &str, max: usize) -> String {
    if value.chars().count() <= max {
        return value.to_string();
    }
    let mut out: String = value.chars().take(max.saturating_sub(1)).collect();
    out.push('…');
    out
}

/// The report folder being written: every file is published atomically and listed.
pub struct ReportFolder {
    out: PathBuf,
    written: Vec<PathBuf>,
}

impl ReportFolder {
    fn create(out: &Path) -> Result<ReportFolder, PathError> {
        io_util::create_dir_all(out)?;
        Ok(ReportFolder {
            out: out.to_path_buf(),
            written: Vec::new(),
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.out
    }

    /// Write `name` (relative to the folder; parent folders are created).
    pub fn put(&mut self, name: &Path, bytes: &[u8]) -> Result<(), PathError> {
        let p = self.out.join(name);
        if let Some(d) = p.parent() {
            io_util::create_dir_all(d)?;
        }
        io_util::write_atomic(&p, bytes)?;
        if !self.written.contains(&p) {
            self.written.push(p);
        }
        Ok(())
    }

    /// Write `name` if it is a plain relative path (a stage's own file names).
    fn put_relative(&mut self, name: &str, bytes: &[u8]) -> Result<(), PathError> {
        match safe_relative(name) {
            Some(rel) => self.put(&rel, bytes),
            None => Ok(()),
        }
    }

    /// Write a table as CSV.
    pub fn put_csv(&mut self, name: &str, t: &Table) -> Result<(), PathError> {
        let bytes = csv_bytes(t).map_err(|e| PathError::new(self.out.join(name), e))?;
        self.put(Path::new(name), &bytes)
    }

    /// The files written so far, in order.
    pub fn written(&self) -> &[PathBuf] {
        &self.written
    }
}

/// What a finished run gives a [`ReportExtension`].
pub struct ReportRun<'a> {
    pub exp: &'a Experiment,
    pub plan: &'a Plan,
    /// The final stages' values by plan node.
    pub memo: &'a HashMap<usize, Value>,
    pub outcome: &'a RunOutcome,
    pub opts: &'a RunOptions,
    /// `scores.csv` as written.
    pub scores: &'a Table,
    /// `manifest.json` as written.
    pub manifest: &'a Manifest,
}

/// Text a [`ReportExtension`] adds to `summary.md`.
#[derive(Debug, Clone, Default)]
pub struct SummaryText {
    /// Right after the score table.
    pub after_table: String,
    /// At the end.
    pub tail: String,
}

/// A pipeline's own report files, written after the engine's (which they may read or
/// link: [`ReportFolder::written`]).
pub trait ReportExtension: Send + Sync {
    fn extend(
        &self,
        run: &ReportRun<'_>,
        folder: &mut ReportFolder,
    ) -> Result<SummaryText, PathError>;
}

/// The rows of `scores.csv`: one per cell whose results exist.
struct Rows {
    rows: Vec<Vec<(String, String)>>,
    /// The parameter columns of each row.
    params: Vec<Vec<(String, String)>>,
    /// Result columns, in order of appearance.
    result_names: Vec<String>,
    /// Per cell: whether it has a row.
    complete: Vec<bool>,
}

/// Write the report folder; returns the files written.
pub fn write(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    outcome: &RunOutcome,
    opts: &RunOptions,
    out: &Path,
) -> Result<Vec<PathBuf>, PathError> {
    let mut folder = ReportFolder::create(out)?;
    let rows = cell_rows(exp, plan, memo, &mut folder)?;
    write_summaries(exp, plan, memo, &mut folder)?;
    let scores = table_with_last(&rows.rows, &rows.result_names);
    folder.put_csv("scores.csv", &scores)?;
    let table_md = summary_md(exp, plan, outcome, &scores, &rows.result_names);
    let failures_md = if outcome.failures.is_empty() {
        String::new()
    } else {
        format!(
            "\n{} failure(s); see failures.csv. Cells with a failed input have no row.\n",
            outcome.failures.len()
        )
    };
    // Written now so the extension's pages can link it, and again below with the
    // extension's sections.
    folder.put(
        Path::new("summary.md"),
        format!("{table_md}\n{failures_md}").as_bytes(),
    )?;
    if exp.axes.iter().any(|a| a == "experiment.seed") {
        folder.put_csv("scores-by-seed.csv", &seed_table(&rows))?;
    }
    for c in &exp.report.compare {
        let name = format!(
            "compare-{}-{}.csv",
            c.axis.replace(['.', '/', ' '], "_"),
            c.score.replace(['.', '/', ' '], "_")
        );
        folder.put_csv(&name, &compare_table(c, &rows))?;
    }
    write_failures(outcome, &mut folder)?;
    let manifest = Manifest::of_run(exp, plan, &rows.complete, outcome, opts);
    let bytes = manifest
        .to_json()
        .map_err(|e| PathError::new(out.join("manifest.json"), std::io::Error::other(e)))?;
    folder.put(Path::new("manifest.json"), &bytes)?;
    if let Some(ext) = exp.pipeline.report {
        let run = ReportRun {
            exp,
            plan,
            memo,
            outcome,
            opts,
            scores: &scores,
            manifest: &manifest,
        };
        let text = ext.extend(&run, &mut folder)?;
        let md = format!("{table_md}\n{}{failures_md}{}", text.after_table, text.tail);
        folder.put(Path::new("summary.md"), md.as_bytes())?;
    }
    Ok(folder.written)
}

/// The cells' rows (parameter columns, then what each final stage reports) and the
/// final stages' own files of each cell.
fn cell_rows(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    folder: &mut ReportFolder,
) -> Result<Rows, PathError> {
    let mut r = Rows {
        rows: Vec::new(),
        params: Vec::new(),
        result_names: Vec::new(),
        complete: vec![false; exp.cells.len()],
    };
    for ci in 0..exp.cells.len() {
        let Some(vals) = final_values(exp, plan, memo, ci) else {
            continue;
        };
        r.complete[ci] = true;
        let pcols = parameter_columns(exp, ci);
        let mut row = vec![("cell".to_string(), ci.to_string())];
        row.extend(pcols.iter().cloned());
        let ctx = report_ctx(plan, exp, ci);
        for (s, v) in vals {
            let rep = exp.pipeline.stages[s].report(v, &ctx);
            for (k, val) in rep.columns {
                if !r.result_names.contains(&k) {
                    r.result_names.push(k.clone());
                }
                row.push((k, val));
            }
            for (name, bytes) in rep.files {
                folder.put_relative(&name, &bytes)?;
            }
        }
        r.params.push(pcols);
        r.rows.push(row);
    }
    Ok(r)
}

/// Summaries over all cells of a dataset (per final stage), in a folder named after the
/// dataset when the experiment has several.
fn write_summaries(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    folder: &mut ReportFolder,
) -> Result<(), PathError> {
    for s in exp.pipeline.finals() {
        let st = &exp.pipeline.stages[s];
        for (di, ds) in plan.datasets.iter().enumerate() {
            let cells: Vec<SummaryCell<'_, Value>> = (0..exp.cells.len())
                .filter(|&ci| exp.cells[ci].dataset == di)
                .filter_map(|ci| {
                    let id = plan.cell_nodes[ci][s].first()?;
                    Some(SummaryCell {
                        cell: ci,
                        dataset: ds,
                        axis_values: &exp.cells[ci].axis_values,
                        value: memo.get(id)?,
                    })
                })
                .collect();
            if cells.is_empty() {
                continue;
            }
            for (name, bytes) in st.summarize(&cells) {
                let name = if plan.datasets.len() > 1 {
                    format!("{}/{name}", ds.name)
                } else {
                    name
                };
                folder.put_relative(&name, &bytes)?;
            }
        }
    }
    Ok(())
}

/// summary.md up to its score table: title, description, run state, then the axis
/// columns and results, best (largest) per result column in bold.
fn summary_md(
    exp: &Experiment,
    plan: &Plan,
    outcome: &RunOutcome,
    scores: &Table,
    result_names: &[String],
) -> String {
    let mut md = format!("# {}\n\n", exp.name);
    if let Some(d) = &exp.description {
        md.push_str(&format!("{d}\n\n"));
    }
    md.push_str(&run_state_md(plan, outcome));
    let axis_cols = scores.header.iter().enumerate().filter(|(_, h)| {
        h.as_str() == "cell"
            || exp
                .axes
                .iter()
                .any(|a| a == *h || (a == "experiment.seed" && h.as_str() == "seed"))
    });
    let res_cols: Vec<usize> = scores
        .header
        .iter()
        .enumerate()
        .filter(|(_, h)| result_names.contains(h))
        .map(|(i, _)| i)
        .collect();
    let cols: Vec<usize> = axis_cols.map(|(i, _)| i).chain(res_cols.clone()).collect();
    md.push_str(&format!(
        "| {} |\n|{}|\n",
        cols.iter()
            .map(|&i| scores.header[i].clone())
            .collect::<Vec<_>>()
            .join(" | "),
        cols.iter().map(|_| "---").collect::<Vec<_>>().join("|")
    ));
    let best: HashMap<usize, f64> = res_cols
        .iter()
        .filter(|&&i| {
            let h = scores.header[i].to_lowercase();
            !(h.contains("ci") || h.ends_with("_lo") || h.ends_with("_hi"))
        })
        .filter_map(|&i| {
            scores
                .rows
                .iter()
                .filter_map(|r| r[i].parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .reduce(f64::max)
                .map(|m| (i, m))
        })
        .collect();
    for r in &scores.rows {
        let cells: Vec<String> = cols
            .iter()
            .map(|&i| match (best.get(&i), r[i].parse::<f64>()) {
                (Some(b), Ok(x)) if x == *b => format!("**{}**", r[i]),
                _ => abbreviate(&r[i], TABLE_VALUE_CHARS),
            })
            .collect();
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    md
}

/// Aggregation over seeds: mean and standard deviation of each result per group of
/// rows that differ only in the seed.
fn seed_table(r: &Rows) -> Table {
    let mut groups: Vec<(Vec<(String, String)>, Vec<usize>)> = Vec::new();
    for (ri, p) in r.params.iter().enumerate() {
        let g: Vec<(String, String)> = p.iter().filter(|(k, _)| k != "seed").cloned().collect();
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push(ri),
            None => groups.push((g, vec![ri])),
        }
    }
    let mut agg = Vec::new();
    for (g, members) in groups {
        let mut row = g.clone();
        row.push(("seeds".into(), members.len().to_string()));
        for name in &r.result_names {
            let xs: Vec<f64> = members
                .iter()
                .filter_map(|&ri| {
                    r.rows[ri]
                        .iter()
                        .find(|(k, _)| k == name)
                        .and_then(|(_, v)| v.parse::<f64>().ok())
                })
                .collect();
            if xs.len() == members.len() && !xs.is_empty() {
                let (m, sd) = mean_sd(&xs);
                row.push((format!("{name} mean"), format!("{m}")));
                row.push((format!("{name} sd"), format!("{sd}")));
            }
        }
        agg.push(row);
    }
    table_of(&agg)
}

/// A relative-change table (`[[report.compare]]`): each row's score against the row that
/// differs only in taking the base value on the axis.
fn compare_table(c: &super::schema::Compare, r: &Rows) -> Table {
    let base = scalar(&serde_json::to_value(&c.base).unwrap_or_default());
    let mut out_rows = Vec::new();
    for (ri, p) in r.params.iter().enumerate() {
        let Some((_, v)) = p.iter().find(|(k, _)| *k == c.axis) else {
            continue;
        };
        if *v == base {
            continue;
        }
        // On a `<section>.kind` axis, the options of the two kinds compared
        // (`distance.emr.*` against `distance.pca-euclidean.*`) exist in one row
        // each: they are not "other parameters".
        let kind_prefix = c.axis.strip_suffix("kind");
        let compared = |k: &str| {
            k == c.axis
                || kind_prefix.is_some_and(|pre| {
                    k.strip_prefix(pre).is_some_and(|rest| {
                        [v.as_str(), base.as_str()]
                            .iter()
                            .any(|kind| rest.strip_prefix(kind).is_some_and(|r| r.starts_with('.')))
                    })
                })
        };
        let others: Vec<&(String, String)> = p.iter().filter(|(k, _)| !compared(k)).collect();
        let score = |row: usize| {
            r.rows[row]
                .iter()
                .find(|(k, _)| *k == c.score)
                .and_then(|(_, v)| v.parse::<f64>().ok())
        };
        let base_row = r.params.iter().position(|q| {
            q.iter().any(|(k, v)| *k == c.axis && *v == base)
                && q.iter().filter(|(k, _)| !compared(k)).collect::<Vec<_>>() == others
        });
        let (Some(b), Some(x)) = (base_row.and_then(score), score(ri)) else {
            continue;
        };
        let mut row: Vec<(String, String)> = others.into_iter().cloned().collect();
        row.push((c.axis.clone(), v.clone()));
        row.push((format!("{} ({base})", c.score), format!("{b}")));
        row.push((c.score.clone(), format!("{x}")));
        row.push((
            "relative change %".into(),
            format!("{}", 100.0 * (x - b) / b),
        ));
        out_rows.push(row);
    }
    table_of(&out_rows)
}

/// failures.csv (a stale list from an earlier run of this report folder goes).
fn write_failures(outcome: &RunOutcome, folder: &mut ReportFolder) -> Result<(), PathError> {
    if outcome.failures.is_empty() {
        let stale = folder.path().join("failures.csv");
        if stale.is_file() {
            std::fs::remove_file(&stale).map_err(|e| PathError::new(&stale, e))?;
        }
        return Ok(());
    }
    let rows: Vec<Vec<(String, String)>> = outcome
        .failures
        .iter()
        .map(|f| {
            let file = f.file.as_ref().map(|p| p.display().to_string());
            vec![
                ("stage".into(), f.stage.clone()),
                ("dataset".into(), f.dataset.clone()),
                ("file".into(), file.unwrap_or_default()),
                ("reason".into(), f.reason.clone()),
            ]
        })
        .collect();
    folder.put_csv("failures.csv", &table_of(&rows))
}

/// One line per shape left out of a dataset, for the top of summary.md and index.html.
pub fn excluded_lines(ds: &super::stage::DatasetInfo) -> Vec<String> {
    if ds.excluded.is_empty() {
        return Vec::new();
    }
    let mut v = vec![format!(
        "{} shape(s) of `{}` excluded (on_failure = \"exclude\"): a per-shape stage failed, so they are in no dictionary's training set and not scored; {} shapes remain.",
        ds.excluded.len(),
        ds.name,
        ds.items.len()
    )];
    v.extend(
        ds.excluded
            .iter()
            .map(|e| format!("Excluded {} ({}: {})", e.name, e.stage, e.reason)),
    );
    v
}

/// The top of summary.md: excluded shapes, and why no score was computed.
fn run_state_md(plan: &Plan, outcome: &RunOutcome) -> String {
    let mut md = String::new();
    for ds in &plan.datasets {
        let lines = excluded_lines(ds);
        if let Some((head, rest)) = lines.split_first() {
            md.push_str(&format!("**{head}**\n\n"));
            for l in rest {
                md.push_str(&format!("- {}\n", l.trim_start_matches("Excluded ")));
            }
            md.push('\n');
        }
    }
    if let Some(why) = &outcome.stopped {
        md.push_str(&format!("**No scores: {why}.**\n\n"));
    }
    md
}
