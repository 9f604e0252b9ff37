//! The run's report folder: `scores.csv`, `summary.md`, `scores-by-seed.csv`,
//! `compare-*.csv`, `failures.csv`, the final stages' own files, and `manifest.json`.
//! Everything except the manifest's timings is a function of the cached values only.

use super::exec::{MANIFEST_SCHEMA_VERSION, RunOptions, RunOutcome, final_values, report_ctx};
use super::plan::Plan;
use super::schema::Experiment;
use super::stage::{SummaryCell, Value};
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

fn git_info() -> serde_json::Value {
    let dir = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| -> Option<String> {
        let o = std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()?;
        o.status
            .success()
            .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(commit) => {
            let dirty =
                run(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty());
            serde_json::json!({ "commit": commit, "dirty": dirty })
        }
        None => serde_json::json!({ "commit": null, "dirty": null }),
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
                _ => r[i].clone(),
            })
            .collect();
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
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
            let others: Vec<&(String, String)> = p.iter().filter(|(k, _)| *k != c.axis).collect();
            let score = |r: usize| {
                rows[r]
                    .iter()
                    .find(|(k, _)| *k == c.score)
                    .and_then(|(_, v)| v.parse::<f64>().ok())
            };
            let base_row = params_only.iter().position(|q| {
                q.iter().any(|(k, v)| *k == c.axis && *v == base)
                    && q.iter().filter(|(k, _)| *k != c.axis).collect::<Vec<_>>() == others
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
    let manifest = serde_json::json!({
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "experiment": exp.name,
        "file": exp.file.display().to_string(),
        "pipeline": exp.pipeline.name,
        "crate_version": env!("CARGO_PKG_VERSION"),
        "git": git_info(),
        "cache": opts.cache_dir.display().to_string(),
        "jobs": opts.jobs,
        "axes": exp.axes,
        "datasets": plan.datasets.iter().map(|d| serde_json::json!({
            "name": d.name, "folder": d.root.display().to_string(), "items": d.items.len(),
            "key": d.key,
            "classes": d.classes.as_ref().map(|p| p.display().to_string()),
            "poses": d.poses.as_ref().map(|p| p.display().to_string()),
        })).collect::<Vec<_>>(),
        "cells": cell_json,
        "stages": outcome.stats,
        "failures": outcome.failures,
        "corrupt_entries_recomputed": outcome.corrupt,
        "origin": opts.origin,
        "entries": entries,
    });
    let bytes = serde_json::to_vec_pretty(&manifest).unwrap_or_default();
    put(Path::new("manifest.json"), &bytes)?;
    Ok(written)
}
