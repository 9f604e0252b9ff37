//! CSV tables of a score report (RFC 4180 quoting; numbers in shortest round-trip form;
//! an undefined value is an empty cell).

use super::{Exporter, OutputFile, ScoreReport, ScoreTable};
use shapeprint_numerics::eval::metrics::SCORE_NAMES;

/// Writes `scores.csv`, `scores-all-queries.csv`, `scores-class-macro.csv`,
/// `per-class.csv`, `per-query.csv`, `pr-curve.csv`, `pr-curve-per-class.csv`,
/// `significance.csv` and, with poses, `pose-ranks.csv` and `pose-confusion.csv`.
pub struct CsvExporter;

/// Quote a field if needed.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number cell: empty when undefined.
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// One CSV line: the cells quoted as needed, comma-separated, newline-terminated.
pub fn line(cells: &[String]) -> String {
    let mut s = cells.iter().map(|c| field(c)).collect::<Vec<_>>().join(",");
    s.push('\n');
    s
}

/// A score table as CSV: `method,<params…>,NN,…,mAP[,NN_lo,NN_hi,…,mAP_lo,mAP_hi]`
/// (the interval columns when `with_ci`).
pub fn score_table(t: &ScoreTable, with_ci: bool) -> String {
    let mut head: Vec<String> = vec!["method".into()];
    head.extend(t.param_names.iter().cloned());
    head.extend(SCORE_NAMES.iter().map(|s| s.to_string()));
    if with_ci {
        for s in SCORE_NAMES {
            head.push(format!("{s}_lo"));
            head.push(format!("{s}_hi"));
        }
    }
    let mut out = line(&head);
    for r in &t.rows {
        let mut cells = vec![r.method.clone()];
        cells.extend(r.params.iter().cloned());
        cells.extend(r.scores.iter().map(|e| num(e.value)));
        if with_ci {
            for e in &r.scores {
                let (lo, hi) = e.ci.unwrap_or((f64::NAN, f64::NAN));
                cells.push(num(lo));
                cells.push(num(hi));
            }
        }
        out.push_str(&line(&cells));
    }
    out
}

impl Exporter for CsvExporter {
    fn export(&self, r: &ScoreReport) -> Vec<OutputFile> {
        let mut files = Vec::new();
        let mut add = |name: &str, s: String| files.push(OutputFile::text(name, s));
        add("scores.csv", score_table(&r.psb, true));
        add("scores-all-queries.csv", score_table(&r.all, true));
        add("scores-class-macro.csv", score_table(&r.class_macro, false));

        let mut s = line(
            &[
                "method", "class", "models", "NN", "FT", "ST", "E", "DCG", "mAP", "error",
            ]
            .map(String::from),
        );
        for c in &r.per_class {
            let mut cells = vec![c.method.clone(), c.class.clone(), c.models.to_string()];
            cells.extend(c.scores.iter().map(|&v| num(v)));
            cells.push(c.error.map_or_else(String::new, num));
            s.push_str(&line(&cells));
        }
        add("per-class.csv", s);

        let named = !r.row_names.is_empty();
        let mut head: Vec<String> = ["method", "row", "model"].map(String::from).to_vec();
        if named {
            head.push("file".into());
        }
        head.extend(["class", "NN", "FT", "ST", "E", "DCG", "AP"].map(String::from));
        let mut s = line(&head);
        for q in &r.per_query {
            let mut cells = vec![q.method.clone(), q.row.to_string(), q.model.to_string()];
            if named {
                cells.push(r.row_names.get(q.row).cloned().unwrap_or_default());
            }
            cells.push(q.class.clone());
            cells.extend(q.scores.iter().map(|&v| num(v)));
            s.push_str(&line(&cells));
        }
        add("per-query.csv", s);

        let mut s = line(&["method", "recall", "precision"].map(String::from));
        for c in &r.pr {
            for (rec, p) in r.recall.iter().zip(&c.precision) {
                s.push_str(&line(&[c.label.clone(), num(*rec), num(*p)]));
            }
        }
        add("pr-curve.csv", s);

        let mut s = line(&["method", "class", "recall", "precision"].map(String::from));
        for c in &r.per_class {
            if let Some(pr) = &c.pr {
                for (rec, p) in r.recall.iter().zip(pr) {
                    s.push_str(&line(&[
                        c.method.clone(),
                        c.class.clone(),
                        num(*rec),
                        num(*p),
                    ]));
                }
            }
        }
        add("pr-curve-per-class.csv", s);

        let mut s = line(
            &[
                "score",
                "method_a",
                "method_b",
                "mean_diff",
                "p",
                "p_holm",
                "significant",
            ]
            .map(String::from),
        );
        for t in &r.tests {
            s.push_str(&line(&[
                t.score.clone(),
                t.a.clone(),
                t.b.clone(),
                num(t.mean_diff),
                num(t.p),
                num(t.p_holm),
                t.significant.to_string(),
            ]));
        }
        add("significance.csv", s);

        if let Some(p) = &r.poses {
            let mut s = line(&["method", "pose", "models", "rank_sum"].map(String::from));
            for (m, sums) in &p.rank_sums {
                for (k, pose) in p.poses.iter().enumerate() {
                    s.push_str(&line(&[
                        m.clone(),
                        pose.clone(),
                        p.models[k].to_string(),
                        sums[k].to_string(),
                    ]));
                }
            }
            for (k, pose) in p.poses.iter().enumerate() {
                let total: u64 = p.rank_sums.iter().map(|(_, v)| v[k]).sum();
                s.push_str(&line(&[
                    "(all methods)".into(),
                    pose.clone(),
                    p.models[k].to_string(),
                    total.to_string(),
                ]));
            }
            add("pose-ranks.csv", s);
            let mut s =
                line(&["method", "query_pose", "retrieved_pose", "count"].map(String::from));
            for (m, counts) in &p.confusion {
                for (i, qp) in p.poses.iter().enumerate() {
                    for (j, rp) in p.poses.iter().enumerate() {
                        s.push_str(&line(&[
                            m.clone(),
                            qp.clone(),
                            rp.clone(),
                            counts[i][j].to_string(),
                        ]));
                    }
                }
            }
            add("pose-confusion.csv", s);
        }
        files
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Estimate, ScoreRow};

    #[test]
    fn quoting_and_layout() {
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(field("plain"), "plain");
        let e = |v| Estimate {
            value: v,
            ci: Some((v / 2.0, v)),
        };
        let t = ScoreTable {
            average: "x".into(),
            param_names: vec!["kernel".into()],
            rows: vec![ScoreRow {
                method: "m,1".into(),
                params: vec!["hks".into()],
                scores: [
                    e(0.5),
                    e(0.25),
                    e(1.0),
                    e(0.5),
                    e(0.5),
                    Estimate {
                        value: f64::NAN,
                        ci: None,
                    },
                ],
                tied_with_best: [false; 6],
            }],
        };
        let s = score_table(&t, true);
        let mut lines = s.lines();
        assert_eq!(
            lines.next().unwrap(),
            "method,kernel,NN,FT,ST,E,DCG,mAP,NN_lo,NN_hi,FT_lo,FT_hi,ST_lo,ST_hi,E_lo,E_hi,DCG_lo,DCG_hi,mAP_lo,mAP_hi"
        );
        assert_eq!(
            lines.next().unwrap(),
            "\"m,1\",hks,0.5,0.25,1,0.5,0.5,,0.25,0.5,0.125,0.25,0.5,1,0.25,0.5,0.25,0.5,,"
        );
    }
}
