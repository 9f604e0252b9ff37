//! `score` (per dataset, final): retrieval scores of the distance matrix against the
//! dataset's class file (NN, FT, ST, E, DCG, mAP over the psbTable query set, with
//! bootstrap confidence intervals), and, over all cells of a dataset, the full score
//! report of `shapeprint score` (per-class, per-query, PR curves, significance, pose
//! analysis when the dataset has a pose file).
//!
//! Rows of the matrix are the dataset's shapes in item order; their classes and poses are
//! the dataset's ground truth (`dataset::truth`: a PSB class file by model id, a CSV or a
//! file-name pattern), resolved and checked before anything is computed.
//!
//! `[evaluation]`: `resamples` (bootstrap, default 1000), `flips` (randomisation test,
//! 10000), `level` (0.95), `alpha` (0.05), `seed`.

use super::RetrievalError;
use super::codec::{Reader, Writer};
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{
    CellReport, Ctx, DATASET, DatasetInfo, ParamError, ReportCtx, Scope, Stage, SummaryCell,
};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_numerics::eval::matrix::{Dissimilarity, to_text};
use shapeprint_numerics::eval::metrics::{self, Average, SCORE_NAMES};
use shapeprint_numerics::eval::significance::{SignificanceConfig, bootstrap_ci};
use shapeprint_numerics::shape::classes::Assignment;
use shapeprint_numerics::shape::poses::Poses;
use shapeprint_render::report::{all_exporters, score_report};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluationParams {
    pub resamples: usize,
    pub flips: usize,
    pub level: f64,
    pub alpha: f64,
    pub seed: u64,
}

impl Default for EvaluationParams {
    fn default() -> Self {
        let d = SignificanceConfig::default();
        EvaluationParams {
            resamples: d.resamples,
            flips: d.flips,
            level: d.level,
            alpha: d.alpha,
            seed: d.seed,
        }
    }
}

impl EvaluationParams {
    fn config(&self) -> SignificanceConfig {
        SignificanceConfig {
            resamples: self.resamples,
            flips: self.flips,
            seed: self.seed,
            level: self.level,
            alpha: self.alpha,
        }
    }
}

/// A cell's evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreValue {
    pub matrix: Dissimilarity,
    /// NN, FT, ST, E, DCG, mAP (psbTable query set).
    pub scores: [f64; 6],
    /// Bootstrap intervals of the scores.
    pub ci: [(f64, f64); 6],
    /// The significance configuration (for the cross-cell summary).
    pub config: [f64; 5],
}

impl ScoreValue {
    /// The significance configuration `config` encodes.
    pub fn significance_config(&self) -> SignificanceConfig {
        let c = self.config;
        SignificanceConfig {
            resamples: c[0] as usize,
            flips: c[1] as usize,
            seed: c[2] as u64,
            level: c[3],
            alpha: c[4],
        }
    }
}

/// The ground truth of a dataset's items (resolved and checked when the plan was built).
pub fn ground_truth(ds: &DatasetInfo) -> Result<(Assignment, Option<Poses>), RetrievalError> {
    let Some(t) = &ds.truth else {
        return Err(RetrievalError::NoTruth {
            dataset: ds.name.clone(),
        });
    };
    Ok((t.assignment(), t.poses.clone()))
}

pub struct ScoreStage;

impl Stage for ScoreStage {
    const NAME: &'static str = "score";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Dataset;
    const SECTION: &'static str = "evaluation";
    const INPUTS: &'static [&'static str] = &["distance", DATASET];
    type Params = EvaluationParams;
    type Output = ScoreValue;

    fn check(p: &EvaluationParams) -> Result<(), ParamError> {
        p.config()
            .validate()
            .map_err(|e| ParamError::message("", e.to_string()))
    }

    fn compute(p: &EvaluationParams, ctx: &Ctx<'_>) -> Result<ScoreValue, StageError> {
        let d = ctx.one::<Dissimilarity>(0)?;
        let (a, _) = ground_truth(ctx.dataset)?;
        if a.len() != d.n {
            return Err(RetrievalError::MatrixSize {
                n: d.n,
                shapes: a.len(),
            }
            .into());
        }
        let ms = metrics::score_matrix(d, &a);
        let scores = metrics::average(&ms, &a, Average::Psb);
        let idx = metrics::query_set(&ms, &a, Average::Psb);
        let per_query: Vec<[f64; 6]> = idx.iter().map(|&i| ms.queries[i].values()).collect();
        let ci = if per_query.is_empty() {
            [(f64::NAN, f64::NAN); 6]
        } else {
            bootstrap_ci(&[per_query], &p.config())[0]
        };
        Ok(ScoreValue {
            matrix: d.clone(),
            scores,
            ci,
            config: [
                p.resamples as f64,
                p.flips as f64,
                p.seed as f64,
                p.level,
                p.alpha,
            ],
        })
    }

    fn encode(v: &ScoreValue) -> Result<Vec<u8>, CodecError> {
        let mut w = Writer::default();
        w.u64(v.matrix.n as u64)
            .f64s(&v.matrix.values)
            .f64s(&v.scores);
        let ci: Vec<f64> = v.ci.iter().flat_map(|&(a, b)| [a, b]).collect();
        w.f64s(&ci).f64s(&v.config);
        Ok(w.finish())
    }

    fn decode(b: &[u8]) -> Result<ScoreValue, CodecError> {
        let mut r = Reader::new(b);
        let n = r.usize()?;
        let invalid = |what: &str| CodecError::Invalid(what.to_string());
        let matrix =
            Dissimilarity::new(n, r.f64s()?).ok_or_else(|| invalid("matrix of the wrong size"))?;
        let scores: [f64; 6] = r
            .f64s()?
            .try_into()
            .map_err(|_| invalid("expected 6 scores"))?;
        let ci = r.f64s()?;
        let config: [f64; 5] = r
            .f64s()?
            .try_into()
            .map_err(|_| invalid("expected 5 settings"))?;
        r.end()?;
        if ci.len() != 12 {
            return Err(invalid("expected 12 interval bounds"));
        }
        Ok(ScoreValue {
            matrix,
            scores,
            ci: std::array::from_fn(|k| (ci[2 * k], ci[2 * k + 1])),
            config,
        })
    }

    fn report(v: &ScoreValue, ctx: &ReportCtx<'_>) -> CellReport {
        let mut columns = Vec::new();
        for (k, name) in SCORE_NAMES.iter().enumerate() {
            columns.push((name.to_string(), format!("{:.4}", v.scores[k])));
        }
        for (k, name) in SCORE_NAMES.iter().enumerate() {
            columns.push((format!("{name}_lo"), format!("{:.4}", v.ci[k].0)));
            columns.push((format!("{name}_hi"), format!("{:.4}", v.ci[k].1)));
        }
        CellReport {
            columns,
            files: vec![(
                format!("matrices/cell-{}.txt", ctx.cell),
                to_text(&v.matrix).into_bytes(),
            )],
        }
    }

    fn summarize(cells: &[SummaryCell<'_, ScoreValue>]) -> Vec<(String, Vec<u8>)> {
        let Some(first) = cells.first() else {
            return Vec::new();
        };
        let Ok((a, poses)) = ground_truth(first.dataset) else {
            return Vec::new();
        };
        let cfg = first.value.significance_config();
        let methods: Vec<(String, Dissimilarity)> = cells
            .iter()
            .map(|c| (format!("cell-{}", c.cell), c.value.matrix.clone()))
            .collect();
        let mut report = score_report(&first.dataset.name, &methods, &a, poses.as_ref(), &cfg);
        report.row_names = first.dataset.items.iter().map(|i| i.name.clone()).collect();
        let names: Vec<String> = first.axis_values.iter().map(|(k, _)| k.clone()).collect();
        for table in [&mut report.psb, &mut report.all, &mut report.class_macro] {
            table.param_names = names.clone();
            for (row, cell) in table.rows.iter_mut().zip(cells) {
                row.params = cell
                    .axis_values
                    .iter()
                    .map(|(_, v)| match v {
                        serde_json::Value::String(s) => s.clone(),
                        other => other.to_string(),
                    })
                    .collect();
            }
        }
        let mut out = Vec::new();
        for ex in all_exporters() {
            for f in ex.export(&report) {
                // The experiment writes its own scores.csv and summary.md.
                if f.name == "scores.csv" || f.name == "summary.md" {
                    continue;
                }
                out.push((f.name, f.bytes));
            }
        }
        out
    }
}
