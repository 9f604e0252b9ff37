//! The run's report folder: `scores.csv`, `summary.md`, `scores-by-seed.csv`,
//! `compare-*.csv`, `failures.csv`, the final stages' own files, `manifest.json` and
//! the timing table built from it (`timings.md`, `timings.csv`).
//! Everything except the manifest's timings is a function of the cached values only.

use super::cache::Cache;
use super::exec::{MANIFEST_SCHEMA_VERSION, RunOptions, RunOutcome, final_values, report_ctx};
use super::plan::Plan;
use super::schema::Experiment;
use super::stage::{SummaryCell, Value};
use crate::html::{DisplayShape, Page};
use crate::io_util::{self, PathError};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

fn scalar(v: &serde_json::Value) -> String {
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

struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn table_of(rows: &[Vec<(String, String)>]) -> Table {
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

fn csv_bytes(t: &Table) -> Result<Vec<u8>, std::io::Error> {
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

/// The source's commit and whether tracked files differed from it, as of the build
/// (`build.rs`); both null when the build had no git repository.
fn git_info() -> serde_json::Value {
    let commit = env!("SHAPEPRINT_GIT_COMMIT");
    let dirty = match env!("SHAPEPRINT_GIT_DIRTY") {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    };
    if commit.is_empty() {
        serde_json::json!({ "commit": null, "dirty": null })
    } else {
        serde_json::json!({ "commit": commit, "dirty": dirty })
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

/// Write the report folder; returns the files written.
pub fn write(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    outcome: &RunOutcome,
    opts: &RunOptions,
    out: &Path,
) -> Result<Vec<PathBuf>, PathError> {
    io_util::create_dir_all(out)?;
    let mut written = Vec::new();
    let mut put = |name: &Path, bytes: &[u8]| -> Result<(), PathError> {
        let p = out.join(name);
        if let Some(d) = p.parent() {
            io_util::create_dir_all(d)?;
        }
        io_util::write_atomic(&p, bytes)?;
        written.push(p);
        Ok(())
    };

    // One row per cell whose results exist.
    let mut rows: Vec<Vec<(String, String)>> = Vec::new();
    let mut params_only: Vec<Vec<(String, String)>> = Vec::new();
    let mut result_names: Vec<String> = Vec::new();
    let mut cell_json = Vec::new();
    for ci in 0..exp.cells.len() {
        let keys: serde_json::Map<String, serde_json::Value> = exp
            .pipeline
            .stages
            .iter()
            .enumerate()
            .map(|(s, st)| {
                let ks: Vec<String> = plan.cell_nodes[ci][s]
                    .iter()
                    .map(|id| plan.nodes[*id].key.hex())
                    .collect();
                let v = if st.scope() == super::stage::Scope::Dataset && ks.len() == 1 {
                    serde_json::Value::String(ks[0].clone())
                } else {
                    serde_json::json!(ks)
                };
                (st.name().to_string(), v)
            })
            .collect();
        let params: serde_json::Map<String, serde_json::Value> = exp
            .pipeline
            .stages
            .iter()
            .enumerate()
            .map(|(s, st)| (st.name().to_string(), exp.cells[ci].params[s].1.clone()))
            .collect();
        let Some(vals) = final_values(exp, plan, memo, ci) else {
            cell_json.push(serde_json::json!({
                "cell": ci, "dataset": exp.datasets[exp.cells[ci].dataset].name,
                "seed": exp.cells[ci].seed, "parameters": params, "keys": keys,
                "complete": false,
            }));
            continue;
        };
        let pcols = parameter_columns(exp, ci);
        let mut row = vec![("cell".to_string(), ci.to_string())];
        row.extend(pcols.iter().cloned());
        let ctx = report_ctx(plan, exp, ci);
        for (s, v) in vals {
            let rep = exp.pipeline.stages[s].report(v, &ctx);
            for (k, val) in rep.columns {
                if !result_names.contains(&k) {
                    result_names.push(k.clone());
                }
                row.push((k, val));
            }
            for (name, bytes) in rep.files {
                if let Some(rel) = safe_relative(&name) {
                    put(&rel, &bytes)?;
                }
            }
        }
        cell_json.push(serde_json::json!({
            "cell": ci, "dataset": exp.datasets[exp.cells[ci].dataset].name,
            "seed": exp.cells[ci].seed, "parameters": params, "keys": keys,
            "complete": true,
        }));
        params_only.push(pcols);
        rows.push(row);
    }
    // Summaries over all cells of a dataset (per final stage), in a folder named after
    // the dataset when the experiment has several.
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
                if let Some(rel) = safe_relative(&name) {
                    put(&rel, &bytes)?;
                }
            }
        }
    }

    // The shuffled-label control (`[dataset] control`): its own files and a section of
    // summary.md, never rows of scores.csv or of a compare table.
    let mut control_md = String::new();
    let mut control_notes: Vec<Option<String>> = vec![None; plan.datasets.len()];
    for (di, ds) in plan.datasets.iter().enumerate() {
        let Some(spec) = exp.datasets.get(di).and_then(|d| d.control.as_ref()) else {
            continue;
        };
        let Some(c) = control_of(exp, plan, memo, di, spec) else {
            continue;
        };
        let axis_names: Vec<String> = exp
            .axes
            .iter()
            .filter(|a| a.as_str() != "dataset")
            .cloned()
            .collect();
        let axes = |ci: usize| -> Vec<(String, String)> {
            axis_names
                .iter()
                .map(|k| {
                    let v = exp.cells[ci]
                        .axis_values
                        .iter()
                        .find(|(n, _)| n == k)
                        .map(|(_, v)| scalar(v))
                        .unwrap_or_default();
                    (k.clone(), v)
                })
                .collect()
        };
        let section = c.markdown(&ds.name, &spec.shuffled_labels, &axis_names, &|ci| {
            axes(ci).into_iter().map(|(_, v)| v).collect()
        });
        let folder = if plan.datasets.len() > 1 {
            format!("{}/", ds.name)
        } else {
            String::new()
        };
        let csv_name = format!("{folder}control.csv");
        let t = table_of(&c.csv_rows(&ds.name, &axes));
        put(
            Path::new(&csv_name),
            &csv_bytes(&t).map_err(|e| PathError::new(out.join(&csv_name), e))?,
        )?;
        put(
            Path::new(&format!("{folder}control.md")),
            format!("# {} — control\n\n{section}", exp.name).as_bytes(),
        )?;
        control_md.push('\n');
        control_md.push_str(&section);
        control_notes[di] = Some(format!(
            "Control with shuffled class labels (control.md, control.csv; not in the table above): {}",
            c.verdict()
        ));
    }

    let scores = table_with_last(&rows, &result_names);
    put(
        Path::new("scores.csv"),
        &csv_bytes(&scores).map_err(|e| PathError::new(out.join("scores.csv"), e))?,
    )?;

    // summary.md: axis columns + results, best (largest) per result column in bold.
    let mut md = format!("# {}\n\n", exp.name);
    if let Some(d) = &exp.description {
        md.push_str(&format!("{d}\n\n"));
    }
    md.push_str(&run_state_md(plan, outcome));
    let axis_cols: Vec<usize> = scores
        .header
        .iter()
        .enumerate()
        .filter(|(_, h)| {
            h.as_str() == "cell"
                || exp
                    .axes
                    .iter()
                    .any(|a| a == *h || (a == "experiment.seed" && h.as_str() == "seed"))
        })
        .map(|(i, _)| i)
        .collect();
    let res_cols: Vec<usize> = scores
        .header
        .iter()
        .enumerate()
        .filter(|(_, h)| result_names.contains(h))
        .map(|(i, _)| i)
        .collect();
    let cols: Vec<usize> = axis_cols.iter().chain(&res_cols).copied().collect();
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
                _ => crate::report::abbreviate(&r[i], crate::report::TABLE_VALUE_CHARS),
            })
            .collect();
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    // The timing link belongs to the main table, before any section (so the summary's
    // first part is the same with and without the shuffled-label control).
    md.push('\n');
    md.push_str(&crate::report::timings::summary_link(&exp.tables));
    md.push_str(&control_md);
    if !outcome.failures.is_empty() {
        md.push_str(&format!(
            "\n{} failure(s); see failures.csv. Cells with a failed input have no row.\n",
            outcome.failures.len()
        ));
    }
    put(Path::new("summary.md"), md.as_bytes())?;

    // Aggregation over seeds.
    if exp.axes.iter().any(|a| a == "experiment.seed") {
        let mut groups: Vec<(Vec<(String, String)>, Vec<usize>)> = Vec::new();
        for (ri, p) in params_only.iter().enumerate() {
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
            for name in &result_names {
                let xs: Vec<f64> = members
                    .iter()
                    .filter_map(|&ri| {
                        rows[ri]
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
        let t = table_of(&agg);
        put(
            Path::new("scores-by-seed.csv"),
            &csv_bytes(&t).map_err(|e| PathError::new(out.join("scores-by-seed.csv"), e))?,
        )?;
    }

    // Relative-change tables.
    for c in &exp.report.compare {
        let base = scalar(&serde_json::to_value(&c.base).unwrap_or_default());
        let mut out_rows = Vec::new();
        for (ri, p) in params_only.iter().enumerate() {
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
                            [v.as_str(), base.as_str()].iter().any(|kind| {
                                rest.strip_prefix(kind).is_some_and(|r| r.starts_with('.'))
                            })
                        })
                    })
            };
            let others: Vec<&(String, String)> = p.iter().filter(|(k, _)| !compared(k)).collect();
            let score = |r: usize| {
                rows[r]
                    .iter()
                    .find(|(k, _)| *k == c.score)
                    .and_then(|(_, v)| v.parse::<f64>().ok())
            };
            let base_row = params_only.iter().position(|q| {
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
        let name = format!(
            "compare-{}-{}.csv",
            c.axis.replace(['.', '/', ' '], "_"),
            c.score.replace(['.', '/', ' '], "_")
        );
        let t = table_of(&out_rows);
        put(
            Path::new(&name),
            &csv_bytes(&t).map_err(|e| PathError::new(out.join("compare.csv"), e))?,
        )?;
    }

    // Failures (a stale list from an earlier run of this report folder goes).
    if outcome.failures.is_empty() {
        let stale = out.join("failures.csv");
        if stale.is_file() {
            std::fs::remove_file(&stale).map_err(|e| PathError::new(&stale, e))?;
        }
    } else {
        let rows: Vec<Vec<(String, String)>> = outcome
            .failures
            .iter()
            .map(|f| {
                vec![
                    ("stage".into(), f.stage.clone()),
                    ("dataset".into(), f.dataset.clone()),
                    (
                        "file".into(),
                        f.file
                            .as_ref()
                            .map(|p| p.display().to_string())
                            .unwrap_or_default(),
                    ),
                    ("reason".into(), f.reason.clone()),
                ]
            })
            .collect();
        put(
            Path::new("failures.csv"),
            &csv_bytes(&table_of(&rows))
                .map_err(|e| PathError::new(out.join("failures.csv"), e))?,
        )?;
    }

    // Provenance of every per-item entry: which run (a local run, an array task)
    // computed it, where, and how long it took.
    let cache = super::cache::Cache::existing(&opts.cache_dir);
    let entries: Vec<serde_json::Value> = plan
        .nodes
        .iter()
        .filter(|n| exp.pipeline.stages[n.stage].scope() == super::stage::Scope::Item)
        .map(|n| {
            let st = &exp.pipeline.stages[n.stage];
            let ds = &plan.datasets[n.dataset];
            let origin = cache.read_origin(st.name(), &n.key);
            serde_json::json!({
                "stage": st.name(),
                "dataset": ds.name,
                "file": n.item.map(|i| ds.items[i].path.display().to_string()),
                "key": n.key.hex(),
                "computed_by": origin.as_ref().map(|o| o.by.clone()),
                "host": origin.as_ref().map(|o| o.host.clone()),
                "seconds": origin.as_ref().map(|o| o.seconds),
            })
        })
        .collect();
    // The same for the dataset-level nodes (dictionary, distance, score): one entry
    // per node, not per cell (cells share them).
    let dataset_entries: Vec<serde_json::Value> = plan
        .nodes
        .iter()
        .filter(|n| exp.pipeline.stages[n.stage].scope() == super::stage::Scope::Dataset)
        .map(|n| {
            let st = &exp.pipeline.stages[n.stage];
            let origin = cache.read_origin(st.name(), &n.key);
            serde_json::json!({
                "stage": st.name(),
                "dataset": plan.datasets[n.dataset].name,
                "key": n.key.hex(),
                "computed_by": origin.as_ref().map(|o| o.by.clone()),
                "host": origin.as_ref().map(|o| o.host.clone()),
                "seconds": origin.as_ref().map(|o| o.seconds),
            })
        })
        .collect();
    let manifest = serde_json::json!({
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "experiment": exp.name,
        "tables": exp.tables,
        "file": exp.file.display().to_string(),
        "pipeline": exp.pipeline.name,
        "crate_version": env!("CARGO_PKG_VERSION"),
        "git": git_info(),
        "cache": opts.cache_dir.display().to_string(),
        "jobs": opts.jobs,
        "threads": outcome.threads,
        "axes": exp.axes,
        "datasets": plan.datasets.iter().enumerate().map(|(i, d)| serde_json::json!({
            "name": d.name, "folder": d.root.display().to_string(), "items": d.items.len(),
            "key": d.key,
            "classes": d.classes.as_ref().map(|c| c.describe()),
            "poses": d.poses.as_ref().map(|p| p.describe()),
            "control": exp.datasets.get(i).and_then(|s| s.control.as_ref()),
            "excluded": d.excluded,
        })).collect::<Vec<_>>(),
        "stopped": outcome.stopped,
        "cells": cell_json,
        "stages": outcome.stats,
        "failures": outcome.failures,
        "corrupt_entries_recomputed": outcome.corrupt,
        "origin": opts.origin,
        "entries": entries,
        "dataset_entries": dataset_entries,
    });
    let bytes = serde_json::to_vec_pretty(&manifest).unwrap_or_default();
    put(Path::new("manifest.json"), &bytes)?;
    // The timing table, from the manifest just written (as `report timings` rebuilds it).
    let timing_manifest = crate::report::timings::TimingManifest::from_json(&bytes)
        .map_err(|e| PathError::new(out.join("manifest.json"), std::io::Error::other(e)))?;
    let timings = crate::report::timings::timing_table(&timing_manifest);
    put(Path::new("timings.md"), timings.markdown().as_bytes())?;
    put(Path::new("timings.csv"), timings.csv().as_bytes())?;
    // The HTML pages last: they link every other file.
    let (pages, extra_md) = write_html(
        exp,
        plan,
        memo,
        opts,
        &scores,
        out,
        &written,
        &control_notes,
    );
    if !extra_md.is_empty() {
        md.push_str(&extra_md);
        io_util::write_atomic(&out.join("summary.md"), md.as_bytes())?;
    }
    for (name, bytes) in pages {
        let p = out.join(name);
        if let Some(d) = p.parent() {
            io_util::create_dir_all(d)?;
        }
        io_util::write_atomic(&p, &bytes)?;
        written.push(p);
    }
    Ok(written)
}

/// The score stage's values of the cells of dataset `di`, with their cell indices.
fn dataset_score_cells<'a>(
    exp: &Experiment,
    plan: &Plan,
    memo: &'a HashMap<usize, Value>,
    di: usize,
    score_s: usize,
) -> Vec<(usize, &'a super::retrieval::score::ScoreValue)> {
    (0..exp.cells.len())
        .filter(|&ci| exp.cells[ci].dataset == di)
        .filter_map(|ci| {
            let id = plan.cell_nodes[ci][score_s].first()?;
            Some((ci, memo.get(id)?.downcast_ref()?))
        })
        .collect()
}

/// The shuffled-label control of dataset `di`: every cell's matrix (the score stage's
/// values) against each seed's permutation of the labels.
fn control_of(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    di: usize,
    spec: &super::schema::ControlSpec,
) -> Option<super::control::Control> {
    use super::retrieval::score::ground_truth;
    let score_s = exp.pipeline.stage_index("score")?;
    let cells = dataset_score_cells(exp, plan, memo, di, score_s);
    let (_, first) = cells.first()?;
    let (a, _) = ground_truth(&plan.datasets[di]).ok()?;
    let cfg = first.significance_config();
    let matrices: Vec<(usize, &crate::eval::matrix::Dissimilarity)> =
        cells.iter().map(|(ci, v)| (*ci, &v.matrix)).collect();
    Some(super::control::run_control(
        &matrices,
        &a,
        &spec.shuffled_labels,
        spec.permutations,
        &cfg,
    ))
}

// ---- index.html ------------------------------------------------------------------------

/// Thumbnail size in pixels (square).
const THUMB_PX: usize = 96;
/// Embedded mesh data budget for a whole page (bytes before base64).
const MESH_BYTES: usize = 10_000_000;
/// Eigenfunctions and descriptor columns shown per shape, and descriptors per shape.
const EIGENFUNCTIONS: usize = 6;
const DESCRIPTOR_COLUMNS: usize = 6;
const MAX_DESCRIPTORS: usize = 3;

/// One item's thumbnail and display mesh, from the cached values of the viewer cell.
fn item_display(
    exp: &Experiment,
    plan: &Plan,
    cache: &Cache,
    cells: &[usize],
    item: usize,
    budget: usize,
) -> (Option<Vec<u8>>, Option<DisplayShape>) {
    use super::retrieval::operator::OperatorValue;
    use crate::descriptor::shift::curvature_shift;
    use crate::geometry::mesh_check::{self, NonManifoldPolicy};
    use crate::html::shapes::{ShapeFields, fields_of, thumbnail};
    use crate::shape::Shape;
    let st = |name: &str| exp.pipeline.stage_index(name);
    let (Some(load_s), Some(op_s), Some(sp_s), Some(de_s)) =
        (st("load"), st("operator"), st("spectrum"), st("descriptor"))
    else {
        return (None, None);
    };
    let Some(&c0) = cells.first() else {
        return (None, None);
    };
    let node = |ci: usize, s: usize| plan.cell_nodes[ci][s].get(item).copied();
    // This shape's values, read or computed once (its descriptors share one spectrum).
    let memo = std::sync::Mutex::new(std::collections::HashMap::new());
    let cached_value = |id: usize| super::exec::value_of(exp, plan, cache, id, &memo);
    let value = |ci: usize, s: usize| node(ci, s).and_then(cached_value);
    let Some(shape_v) = value(c0, load_s) else {
        return (None, None);
    };
    let Some(shape) = shape_v.downcast_ref::<Shape>() else {
        return (None, None);
    };
    let name = plan.datasets[exp.cells[c0].dataset].items[item]
        .name
        .clone();
    let (verts, faces): (&[[f64; 3]], &[[usize; 3]]) = match shape {
        Shape::Mesh(m) => (&m.vertices, &m.faces),
        Shape::Cloud(c) => (&c.points, &[]),
    };
    let thumb = thumbnail(verts, faces, THUMB_PX);
    // The operator's vertices: the cleaned (and scaled) mesh for the mesh operators.
    let op_params = exp.cells[c0].params[op_s]
        .0
        .downcast_ref::<super::retrieval::operator::OperatorParams>();
    let op_v = value(c0, op_s);
    let op = op_v
        .as_ref()
        .and_then(|v| v.downcast_ref::<OperatorValue>());
    let (dv, df): (Vec<[f64; 3]>, Vec<[usize; 3]>) = match (shape, op_params) {
        (Shape::Mesh(m), Some(p)) if !p.kind.on_points() => {
            let policy = match p.non_manifold {
                super::retrieval::operator::NonManifoldName::Keep => NonManifoldPolicy::Keep,
                super::retrieval::operator::NonManifoldName::Refuse => NonManifoldPolicy::Refuse,
            };
            match mesh_check::clean(m, policy) {
                Ok(c) => {
                    let mesh = if p.unit_area {
                        mesh_check::normalize_to_unit_area(&c.mesh)
                            .map(|x| x.0)
                            .unwrap_or(c.mesh)
                    } else {
                        c.mesh
                    };
                    (mesh.vertices, mesh.faces)
                }
                Err(_) => (m.vertices.clone(), m.faces.clone()),
            }
        }
        _ => (verts.to_vec(), faces.to_vec()),
    };
    let n = dv.len();
    let sp_v = value(c0, sp_s);
    let spectrum = sp_v
        .as_ref()
        .and_then(|v| v.downcast_ref::<crate::spectrum::Spectrum>());
    // Descriptors of the cells on the same operator node, distinct nodes, in cell order.
    let mut desc_vals: Vec<(String, Value, Vec<String>)> = Vec::new();
    let mut seen = Vec::new();
    for &ci in cells {
        if desc_vals.len() >= MAX_DESCRIPTORS {
            break;
        }
        if node(ci, op_s) != node(c0, op_s) {
            continue;
        }
        let Some(id) = node(ci, de_s) else { continue };
        if seen.contains(&id) {
            continue;
        }
        seen.push(id);
        let Some(v) = cached_value(id) else {
            continue;
        };
        let kind = exp.cells[ci].params[de_s]
            .1
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("descriptor")
            .to_string();
        let label = if desc_vals.iter().any(|(k, _, _)| *k == kind) {
            format!("{kind} (cell {ci})")
        } else {
            kind
        };
        let own_sp = if node(ci, sp_s) == node(c0, sp_s) {
            None
        } else {
            value(ci, sp_s)
        };
        let sp_for = match &own_sp {
            Some(v) => v.downcast_ref::<crate::spectrum::Spectrum>(),
            None => spectrum,
        };
        let samples = match (
            sp_for,
            op,
            exp.cells[ci].params[de_s]
                .0
                .downcast_ref::<super::retrieval::descriptor::DescriptorStageParams>(),
        ) {
            (Some(sp), Some(o), Some(d)) => {
                crate::html::shapes::sample_labels(&d.0.signature, sp, &o.operator.mass)
            }
            _ => Vec::new(),
        };
        desc_vals.push((label, v, samples));
    }
    let descriptors: Vec<(String, &faer::Mat<f64>, Vec<String>)> = desc_vals
        .iter()
        .filter_map(|(k, v, labels)| {
            v.downcast_ref::<faer::Mat<f64>>()
                .map(|m| (k.clone(), m, labels.clone()))
        })
        .collect();
    let k1 = op.filter(|o| o.k1.len() == n).map(|o| &o.k1[..]);
    let shift = exp.cells[c0].params[de_s]
        .0
        .downcast_ref::<super::retrieval::descriptor::DescriptorStageParams>()
        .filter(|d| d.0.shift.enabled)
        .and_then(|d| {
            let o = op?;
            curvature_shift(&o.k1, &o.operator.mass, &d.0.shift).ok()
        });
    let klbo_weight = match (op, op_params) {
        (Some(o), Some(p)) if p.kind == super::retrieval::operator::OperatorKind::Klbo => Some(
            o.operator
                .mass
                .iter()
                .zip(&o.area)
                .map(|(m, a)| m / a)
                .collect(),
        ),
        _ => None,
    };
    let mean_curvature = if df.is_empty() || k1.is_none() {
        None
    } else {
        crate::geometry::curvature::curvatures(&crate::shape::Mesh {
            vertices: dv.clone(),
            faces: df.clone(),
        })
        .ok()
        .map(|c| c.mean())
    };
    let fields = fields_of(
        n,
        &ShapeFields {
            spectrum: spectrum.map(|s| (&s.vectors, &s.values[..])),
            eigenfunctions: EIGENFUNCTIONS,
            descriptors,
            descriptor_columns: DESCRIPTOR_COLUMNS,
            k1,
            mean_curvature,
            shift,
            klbo_weight,
        },
    );
    let display = DisplayShape::new(&name, &dv, &df, fields, budget);
    (thumb, Some(display))
}

/// The page of one dataset: the experiment's score table (rows of this dataset), the
/// figures the score stage wrote, links, and, for the retrieval pipeline, the query
/// browser and the viewer.
#[allow(clippy::too_many_arguments)]
fn dataset_page(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    opts: &RunOptions,
    scores: &Table,
    di: usize,
    files: &[String],
    out: &Path,
) -> Page {
    use super::retrieval::score::ground_truth;
    use crate::html::{Method, ShapeEntry, Table as HtmlTable, methods_of};
    let ds = &plan.datasets[di];
    let prefix = if plan.datasets.len() > 1 {
        format!("{}/", ds.name)
    } else {
        String::new()
    };
    let multi = plan.datasets.len() > 1;
    let col = |name: &str| scores.header.iter().position(|h| h == name);
    let ds_col = col("dataset");
    let cell_col = col("cell");
    let rows: Vec<Vec<String>> = scores
        .rows
        .iter()
        .filter(|r| !multi || ds_col.is_none_or(|c| r[c] == ds.name))
        .cloned()
        .collect();
    let shown: Vec<bool> = scores
        .header
        .iter()
        .map(|h| {
            h == "cell"
                || (multi && h == "dataset")
                || crate::eval::metrics::SCORE_NAMES.contains(&h.as_str())
                || exp
                    .axes
                    .iter()
                    .any(|a| a == h || (a == "experiment.seed" && h == "seed"))
        })
        .collect();
    let row_of_cell = |ci: usize| -> Option<usize> {
        let c = cell_col?;
        rows.iter().position(|r| r[c] == ci.to_string())
    };
    let back = if prefix.is_empty() { "" } else { "../" };
    let mut table = HtmlTable {
        file: format!("{back}scores.csv"),
        header: scores.header.clone(),
        rows: rows.clone(),
        shown,
        tied: vec![vec![false; scores.header.len()]; rows.len()],
    };
    let figures: Vec<(String, String)> = files
        .iter()
        .filter(|f| f.ends_with(".svg") && f.starts_with(&prefix))
        .filter_map(|f| {
            let text = std::fs::read_to_string(out.join(f)).ok()?;
            Some((f[prefix.len()..].to_string(), text))
        })
        .collect();
    let mut links: Vec<String> = files
        .iter()
        .filter(|f| {
            !f.ends_with(".svg") && !f.starts_with("matrices/") && !f.contains("/matrices/")
        })
        .filter(|f| !f.ends_with(".html"))
        .map(|f| {
            if f.starts_with(&prefix) && !prefix.is_empty() {
                f[prefix.len()..].to_string()
            } else {
                format!("{back}{f}")
            }
        })
        .collect();
    if files.iter().any(|f| f.contains("matrices/")) {
        links.push(format!("{back}matrices/"));
    }
    let mut page = Page {
        title: if multi {
            format!("{} — {}", exp.name, ds.name)
        } else {
            exp.name.clone()
        },
        description: exp.description.clone(),
        table: Some(table.clone()),
        figures,
        links,
        ..Page::default()
    };
    let Some(score_s) = exp.pipeline.stage_index("score") else {
        return page;
    };
    let cells = dataset_score_cells(exp, plan, memo, di, score_s);
    let Some((_, first)) = cells.first() else {
        return page;
    };
    let Ok((a, poses)) = ground_truth(ds) else {
        return page;
    };
    let cfg = first.significance_config();
    let methods: Vec<(String, crate::eval::matrix::Dissimilarity)> = cells
        .iter()
        .map(|(ci, v)| (format!("cell-{ci}"), v.matrix.clone()))
        .collect();
    let report = crate::report::score_report(&ds.name, &methods, &a, poses.as_ref(), &cfg);
    // Ties with the best, by cell, onto the table's score columns.
    for (m, (ci, _)) in cells.iter().enumerate() {
        let (Some(r), Some(row)) = (row_of_cell(*ci), report.psb.rows.get(m)) else {
            continue;
        };
        for (s, name) in crate::eval::metrics::SCORE_NAMES.iter().enumerate() {
            if let Some(c) = col(name) {
                table.tied[r][c] = row.tied_with_best[s];
            }
        }
    }
    page.table = Some(table);
    let labels: Vec<String> = cells
        .iter()
        .map(|(ci, _)| {
            exp.cells[*ci]
                .axis_values
                .iter()
                .map(|(k, v)| format!("{k} = {}", scalar(v)))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect();
    let table_rows: Vec<Option<usize>> = cells.iter().map(|(ci, _)| row_of_cell(*ci)).collect();
    let refs: Vec<(String, &crate::eval::matrix::Dissimilarity)> =
        methods.iter().map(|(n, d)| (n.clone(), d)).collect();
    let ms: Vec<Method> = methods_of(&report, &refs, &a, &labels, &table_rows);
    page.methods = ms;
    page.classes = a.class_names.clone();
    // Shapes: thumbnails and display meshes, in parallel over items.
    let cache = Cache::existing(&opts.cache_dir);
    let cell_ids: Vec<usize> = cells.iter().map(|(ci, _)| *ci).collect();
    let fields_guess = EIGENFUNCTIONS + DESCRIPTOR_COLUMNS * MAX_DESCRIPTORS.min(cells.len()) + 4;
    let budget = crate::html::shapes::vertex_budget(ds.items.len(), fields_guess, MESH_BYTES);
    use rayon::prelude::*;
    let shown: Vec<(Option<Vec<u8>>, Option<DisplayShape>)> = (0..ds.items.len())
        .into_par_iter()
        .map(|i| item_display(exp, plan, &cache, &cell_ids, i, budget))
        .collect();
    for (i, (thumb, mesh)) in shown.into_iter().enumerate() {
        let mesh_idx = mesh.map(|m| {
            page.meshes.push(m);
            page.meshes.len() - 1
        });
        page.shapes.push(ShapeEntry {
            name: ds.items[i].name.clone(),
            class: a.row_class.get(i).copied().unwrap_or(0),
            thumbnail: thumb,
            mesh: mesh_idx,
        });
    }
    if page.meshes.is_empty() {
        page.notes
            .push("No shape data in the cache: the 3D viewer and thumbnails are left out.".into());
    }
    page
}

/// One line per shape left out of a dataset, for the top of summary.md and index.html.
fn excluded_lines(ds: &super::stage::DatasetInfo) -> Vec<String> {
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

/// The pages: `index.html` (one per dataset, in the dataset's folder, when there are
/// several) and, with several datasets, a top-level `index.html` linking to them; the
/// thumbnails as `thumbnails/<stem>.png`. Also the "worst queries" section for
/// summary.md (with those thumbnails).
#[allow(clippy::too_many_arguments)]
fn write_html(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    opts: &RunOptions,
    scores: &Table,
    out: &Path,
    written: &[PathBuf],
    control_notes: &[Option<String>],
) -> (Vec<(PathBuf, Vec<u8>)>, String) {
    let files: Vec<String> = written
        .iter()
        .filter_map(|p| p.strip_prefix(out).ok())
        .map(|p| p.to_string_lossy().replace('\\', "/"))
        .collect();
    let mut pages = Vec::new();
    let mut md = String::new();
    for di in 0..plan.datasets.len() {
        let mut page = dataset_page(exp, plan, memo, opts, scores, di, &files, out);
        page.notes.splice(0..0, excluded_lines(&plan.datasets[di]));
        if let Some(Some(note)) = control_notes.get(di) {
            page.notes.push(note.clone());
        }
        let folder = if plan.datasets.len() > 1 {
            PathBuf::from(&plan.datasets[di].name)
        } else {
            PathBuf::new()
        };
        // Thumbnails as files too, and the worst queries in summary.md.
        let thumb_name = |i: usize| -> String {
            let stem = Path::new(&page.shapes[i].name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| i.to_string());
            format!("thumbnails/{stem}.png")
        };
        for (i, s) in page.shapes.iter().enumerate() {
            if let Some(png) = &s.thumbnail {
                pages.push((folder.join(thumb_name(i)), png.clone()));
            }
        }
        if !page.methods.is_empty() && page.shapes.iter().any(|s| s.thumbnail.is_some()) {
            let rel = |f: String| -> String {
                if folder.as_os_str().is_empty() {
                    f
                } else {
                    format!("{}/{f}", folder.display())
                }
            };
            md.push_str(&format!(
                "\n## Worst queries{}\n\nPer cell, the three queries of lowest AP and their first 2R retrieved shapes in rank order (✓ hit, ✗ miss); see index.html to browse all.\n",
                if plan.datasets.len() > 1 {
                    format!(" ({})", plan.datasets[di].name)
                } else {
                    String::new()
                }
            ));
            for m in &page.methods {
                let mut order: Vec<usize> = (0..page.shapes.len())
                    .filter(|&q| m.ap.get(q).is_some_and(|x| x.is_finite()))
                    .collect();
                order.sort_by(|&a, &b| m.ap[a].total_cmp(&m.ap[b]).then(a.cmp(&b)));
                md.push_str(&format!("\n### {} ({})\n\n", m.id, m.label));
                for &q in order.iter().take(3) {
                    let cls = page.shapes[q].class;
                    let imgs: Vec<String> = m.ranking[q]
                        .iter()
                        .map(|&j| {
                            let mark = if page.shapes[j].class == cls {
                                "✓"
                            } else {
                                "✗"
                            };
                            format!("{mark}![{}]({})", page.shapes[j].name, rel(thumb_name(j)))
                        })
                        .collect();
                    md.push_str(&format!(
                        "- ![{}]({}) **{}** ({}), AP {:.4}: {}\n",
                        page.shapes[q].name,
                        rel(thumb_name(q)),
                        page.shapes[q].name,
                        page.classes.get(cls).map_or("", |c| c.as_str()),
                        m.ap[q],
                        imgs.join(" ")
                    ));
                }
            }
        }
        pages.push((
            folder.join("index.html"),
            crate::html::build(&page).into_bytes(),
        ));
    }
    if plan.datasets.len() > 1 {
        let page = Page {
            title: exp.name.clone(),
            description: exp.description.clone(),
            table: Some(crate::html::Table {
                file: "scores.csv".into(),
                header: scores.header.clone(),
                rows: scores.rows.clone(),
                shown: vec![true; scores.header.len()],
                tied: vec![vec![false; scores.header.len()]; scores.rows.len()],
            }),
            links: plan
                .datasets
                .iter()
                .map(|d| format!("{}/index.html", d.name))
                .chain(files.iter().filter(|f| !f.contains('/')).cloned())
                .collect(),
            ..Page::default()
        };
        pages.push((
            PathBuf::from("index.html"),
            crate::html::build(&page).into_bytes(),
        ));
    }
    (pages, md)
}
