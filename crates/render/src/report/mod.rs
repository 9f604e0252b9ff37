//! Reports: plain data describing scored methods ([`ScoreReport`]) and exporters that
//! turn it into files (CSV tables, a Markdown summary, SVG figures), one exporter per
//! format behind the [`Exporter`] trait. Exporters return bytes; writing them (atomically,
//! after everything has been validated) is the caller's job.
//!
//! [`score_report`] computes a report from matrices and ground truth; the experiment
//! executor can instead fill a [`ScoreReport`] itself, with one parameter column per grid
//! axis (`ScoreTable::param_names`, inserted after `method` in `scores.csv`).

pub mod csv;
pub mod figures;
pub mod markdown;
pub mod svg;

use rayon::prelude::*;
use shapeprint_numerics::eval::analysis::{pose_confusion, pose_ranks};
use shapeprint_numerics::eval::matrix::Dissimilarity;
use shapeprint_numerics::eval::metrics::{
    self, Average, MethodScores, PR_LEVELS, SCORE_NAMES, per_class, query_set, score_matrix,
};
use shapeprint_numerics::eval::significance::{SignificanceConfig, bootstrap_ci, paired_tests};
use shapeprint_numerics::shape::classes::Assignment;
use shapeprint_numerics::shape::poses::Poses;

/// A score with an optional confidence interval. NaN value: undefined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub ci: Option<(f64, f64)>,
}

/// One method's averaged scores.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreRow {
    pub method: String,
    /// Values of the table's `param_names`, in order.
    pub params: Vec<String>,
    /// NN, FT, ST, E, DCG, mAP.
    pub scores: [Estimate; 6],
    /// `tied_with_best[s]`: not the best on score s, but not significantly different from
    /// it (Holm-corrected randomisation test).
    pub tied_with_best: [bool; 6],
}

/// A table of averaged scores (one average kind).
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreTable {
    /// What the rows average over (shown in headings).
    pub average: String,
    /// Grid parameter names (empty for `shapeprint score`).
    pub param_names: Vec<String>,
    pub rows: Vec<ScoreRow>,
}

/// Per-class scores of one method.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassRow {
    pub method: String,
    pub class: String,
    pub models: usize,
    pub scores: [f64; 6],
    /// 1 − area under the class's PR curve.
    pub error: Option<f64>,
    /// Precision at the recall levels.
    pub pr: Option<Vec<f64>>,
}

/// Per-query scores of one method.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryRow {
    pub method: String,
    pub row: usize,
    pub model: u64,
    pub class: String,
    pub scores: [f64; 6],
}

/// A method's PR curve (precision at `ScoreReport::recall`).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub label: String,
    pub precision: Vec<f64>,
}

/// Pose analysis of all methods.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSummary {
    pub poses: Vec<String>,
    /// Models per pose.
    pub models: Vec<u64>,
    /// (method, accumulated rank per pose).
    pub rank_sums: Vec<(String, Vec<u64>)>,
    /// (method, counts[query pose][first retrieved same-class pose]).
    pub confusion: Vec<(String, Vec<Vec<u64>>)>,
}

/// One pairwise test, by method names.
#[derive(Debug, Clone, PartialEq)]
pub struct PairRow {
    pub score: String,
    pub a: String,
    pub b: String,
    pub mean_diff: f64,
    pub p: f64,
    pub p_holm: f64,
    pub significant: bool,
}

/// Everything a score report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreReport {
    pub title: String,
    pub models: usize,
    pub classes: usize,
    /// Queries in the psbTable average (classes with more than 2 models).
    pub psb_queries: usize,
    /// All queries (every model not in the `-1` class).
    pub all_queries: usize,
    pub distractors: usize,
    pub psb: ScoreTable,
    pub all: ScoreTable,
    pub class_macro: ScoreTable,
    /// Recall levels of every PR curve.
    pub recall: Vec<f64>,
    /// Mean PR curve of each method (psbTable query set).
    pub pr: Vec<Curve>,
    pub per_class: Vec<ClassRow>,
    pub per_query: Vec<QueryRow>,
    /// The file name of each matrix row, when known (`per-query.csv` then has a `file`
    /// column); empty otherwise.
    pub row_names: Vec<String>,
    pub poses: Option<PoseSummary>,
    pub tests: Vec<PairRow>,
    pub config: SignificanceConfig,
    /// Remarks shown in the summary (e.g. undefined averages).
    pub notes: Vec<String>,
}

/// A named output file's contents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputFile {
    pub name: String,
    pub bytes: Vec<u8>,
}

impl OutputFile {
    /// A text file.
    pub fn text(name: &str, text: String) -> OutputFile {
        OutputFile {
            name: name.to_string(),
            bytes: text.into_bytes(),
        }
    }
}

/// Turns a report into files of one format.
pub trait Exporter {
    fn export(&self, report: &ScoreReport) -> Vec<OutputFile>;
}

/// All exporters of `shapeprint score`: CSV, Markdown, SVG.
pub fn all_exporters() -> Vec<Box<dyn Exporter>> {
    vec![
        Box::new(csv::CsvExporter),
        Box::new(markdown::MarkdownExporter),
        Box::new(svg::SvgExporter),
    ]
}

/// Score named matrices against the ground truth and collect a full report
/// (parallel over matrices and queries; deterministic).
pub fn score_report(
    title: &str,
    methods: &[(String, Dissimilarity)],
    a: &Assignment,
    poses: Option<&Poses>,
    cfg: &SignificanceConfig,
) -> ScoreReport {
    let scored: Vec<MethodScores> = methods
        .par_iter()
        .map(|(_, d)| score_matrix(d, a))
        .collect();
    let names: Vec<&str> = methods.iter().map(|(n, _)| n.as_str()).collect();
    let mut notes = Vec::new();
    let template = scored.first();
    let psb_idx = template.map_or_else(Vec::new, |m| query_set(m, a, Average::Psb));
    let all_idx = template.map_or_else(Vec::new, |m| query_set(m, a, Average::AllQueries));
    if psb_idx.is_empty() {
        notes.push(
            "No class has more than 2 models: the psbTable averages (scores.csv) are undefined."
                .to_string(),
        );
    }
    let per_query_values = |idx: &[usize]| -> Vec<Vec<[f64; 6]>> {
        scored
            .iter()
            .map(|m| idx.iter().map(|&i| m.queries[i].values()).collect())
            .collect()
    };
    let psb_vals = per_query_values(&psb_idx);
    let all_vals = per_query_values(&all_idx);
    let psb_ci = bootstrap_ci(&psb_vals, cfg);
    let all_ci = bootstrap_ci(&all_vals, cfg);
    let tests = paired_tests(&psb_vals, cfg);

    let table = |avg: Average, label: &str, ci: Option<&Vec<[(f64, f64); 6]>>| -> ScoreTable {
        let rows = scored
            .iter()
            .enumerate()
            .map(|(m, s)| {
                let v = metrics::average(s, a, avg);
                ScoreRow {
                    method: names[m].to_string(),
                    params: Vec::new(),
                    scores: std::array::from_fn(|k| Estimate {
                        value: v[k],
                        ci: ci.map(|c| c[m][k]),
                    }),
                    tied_with_best: [false; 6],
                }
            })
            .collect();
        ScoreTable {
            average: label.to_string(),
            param_names: Vec::new(),
            rows,
        }
    };
    let mut psb = table(
        Average::Psb,
        "queries of classes with more than 2 models (psbTable)",
        Some(&psb_ci),
    );
    for s in 0..6 {
        let Some(best) = best_row(&psb, s) else {
            continue;
        };
        for m in 0..psb.rows.len() {
            if m == best || psb.rows[m].scores[s].value == psb.rows[best].scores[s].value {
                continue;
            }
            let (x, y) = (m.min(best), m.max(best));
            if let Some(t) = tests.iter().find(|t| t.a == x && t.b == y && t.score == s) {
                psb.rows[m].tied_with_best[s] = !t.significant;
            }
        }
    }
    let all = table(Average::AllQueries, "all queries", Some(&all_ci));
    let class_macro = table(Average::ClassMacro, "mean over classes", None);

    let pr = scored
        .iter()
        .zip(&names)
        .map(|(s, n)| Curve {
            label: n.to_string(),
            precision: metrics::mean_pr(s, &psb_idx)
                .map_or_else(|| vec![f64::NAN; PR_LEVELS], |p| p.to_vec()),
        })
        .collect();
    let mut per_class_rows = Vec::new();
    let mut per_query = Vec::new();
    for (s, n) in scored.iter().zip(&names) {
        for c in per_class(s, a) {
            per_class_rows.push(ClassRow {
                method: n.to_string(),
                class: a.class_names[c.class].clone(),
                models: c.models,
                scores: c.scores,
                error: c.error,
                pr: c.pr.map(|p| p.to_vec()),
            });
        }
        for q in &s.queries {
            per_query.push(QueryRow {
                method: n.to_string(),
                row: q.row,
                model: a.row_model[q.row],
                class: a.class_names[a.row_class[q.row]].clone(),
                scores: q.values(),
            });
        }
    }
    let poses = poses.map(|p| {
        let ranks: Vec<_> = methods
            .par_iter()
            .map(|(_, d)| pose_ranks(d, a, p))
            .collect();
        PoseSummary {
            poses: p.names.clone(),
            models: ranks
                .first()
                .map_or_else(|| vec![0; p.names.len()], |r| r.models.clone()),
            rank_sums: names
                .iter()
                .zip(&ranks)
                .map(|(n, r)| (n.to_string(), r.rank_sum.clone()))
                .collect(),
            confusion: names
                .iter()
                .zip(&scored)
                .map(|(n, s)| (n.to_string(), pose_confusion(s, p)))
                .collect(),
        }
    });
    let tests = tests
        .iter()
        .map(|t| PairRow {
            score: SCORE_NAMES[t.score].to_string(),
            a: names[t.a].to_string(),
            b: names[t.b].to_string(),
            mean_diff: t.mean_diff,
            p: t.p,
            p_holm: t.p_holm,
            significant: t.significant,
        })
        .collect();
    let sizes = a.class_sizes();
    ScoreReport {
        title: title.to_string(),
        models: a.len(),
        classes: (0..sizes.len()).filter(|&c| !a.distractor[c]).count(),
        psb_queries: psb_idx.len(),
        all_queries: all_idx.len(),
        distractors: (0..a.len())
            .filter(|&r| a.distractor[a.row_class[r]])
            .count(),
        psb,
        all,
        class_macro,
        recall: (0..PR_LEVELS).map(metrics::recall_level).collect(),
        pr,
        per_class: per_class_rows,
        per_query,
        row_names: Vec::new(),
        poses,
        tests,
        config: *cfg,
        notes,
    }
}

/// Index of the row with the highest defined value of score `s` (first on ties).
pub fn best_row(t: &ScoreTable, s: usize) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, r) in t.rows.iter().enumerate() {
        let v = r.scores[s].value;
        if v.is_nan() {
            continue;
        }
        if best.is_none_or(|b| v > t.rows[b].scores[s].value) {
            best = Some(i);
        }
    }
    best
}

/// Summed per-class error over methods: (class, models, total error), in class order.
pub fn class_error_totals(r: &ScoreReport) -> Vec<(String, usize, f64)> {
    let mut out: Vec<(String, usize, f64)> = Vec::new();
    for row in &r.per_class {
        let Some(e) = row.error else { continue };
        match out.iter_mut().find(|(c, _, _)| *c == row.class) {
            Some(x) => x.2 += e,
            None => out.push((row.class.clone(), row.models, e)),
        }
    }
    out
}
