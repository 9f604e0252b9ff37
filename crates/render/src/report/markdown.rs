//! The Markdown summary (`summary.md`): a table like thesis Table 6.1 (best per column in
//! bold, 95% intervals, † where a method is not significantly worse than the best), the
//! other averages, per-class errors, pose ranks, and links to the figures.

use super::{Exporter, OutputFile, ScoreReport, ScoreTable, best_row, class_error_totals};
use shapeprint_numerics::eval::metrics::SCORE_NAMES;

/// Writes `summary.md`.
pub struct MarkdownExporter;

fn f4(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "–".to_string()
    }
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// A score table in Markdown. `with_ci` adds `[lo, hi]` under each value; the best value
/// of each column is bold; † marks rows whose `tied_with_best` is set.
pub fn score_table(t: &ScoreTable, with_ci: bool) -> String {
    let mut s = String::new();
    s.push_str("| Method |");
    for p in &t.param_names {
        s.push_str(&format!(" {} |", cell(p)));
    }
    for n in SCORE_NAMES {
        s.push_str(&format!(" {n} |"));
    }
    s.push_str("\n|:--|");
    for _ in &t.param_names {
        s.push_str(":--|");
    }
    for _ in SCORE_NAMES {
        s.push_str("--:|");
    }
    s.push('\n');
    let best: Vec<Option<f64>> = (0..6)
        .map(|k| best_row(t, k).map(|b| t.rows[b].scores[k].value))
        .collect();
    for r in &t.rows {
        s.push_str(&format!("| {} |", cell(&r.method)));
        for p in &r.params {
            s.push_str(&format!(" {} |", cell(p)));
        }
        for k in 0..6 {
            let e = r.scores[k];
            let mut v = f4(e.value);
            if best[k] == Some(e.value) {
                v = format!("**{v}**");
            }
            if r.tied_with_best[k] {
                v.push('†');
            }
            if with_ci && let Some((lo, hi)) = e.ci {
                v.push_str(&format!(" <sub>[{}, {}]</sub>", f4(lo), f4(hi)));
            }
            s.push_str(&format!(" {v} |"));
        }
        s.push('\n');
    }
    s
}

impl Exporter for MarkdownExporter {
    fn export(&self, r: &ScoreReport) -> Vec<OutputFile> {
        vec![OutputFile::text("summary.md", summary(r))]
    }
}

/// The whole summary document.
pub fn summary(r: &ScoreReport) -> String {
    let c = &r.config;
    let mut s = format!("# {}\n\n", r.title);
    s.push_str(&format!(
        "{} methods; {} models in {} classes{}; {} queries in the psbTable average \
         (classes with more than 2 models), {} queries in all.\n\n",
        r.psb.rows.len(),
        r.models,
        r.classes,
        if r.distractors > 0 {
            format!(
                ", plus {} distractor models (class `-1`, ranked but never queried)",
                r.distractors
            )
        } else {
            String::new()
        },
        r.psb_queries,
        r.all_queries,
    ));
    for n in &r.notes {
        s.push_str(&format!("> **Note.** {n}\n\n"));
    }
    s.push_str("## Scores (psbTable average)\n\n");
    s.push_str(&score_table(&r.psb, true));
    s.push_str(&format!(
        "\nBold: best in the column. Brackets: {:.0}% bootstrap interval ({} resamples of the \
         queries, seed {}). †: not the best, but not significantly different from it \
         (paired randomisation test on per-query scores, {} sign flips, Holm-corrected over \
         all pairs of methods, α = {}). All pairwise tests: `significance.csv`.\n\n",
        c.level * 100.0,
        c.resamples,
        c.seed,
        c.flips,
        c.alpha
    ));
    s.push_str("![Precision-recall curves of all methods](pr-curves.svg)\n\n");
    s.push_str("## Scores over all queries\n\n");
    s.push_str("Every model that is not in the `-1` class is a query; one-model classes score 0 and have no AP (mAP is over the others).\n\n");
    s.push_str(&score_table(&r.all, true));
    s.push_str("\n## Per-class (macro) mean\n\nThe mean over classes of each class's mean score, so every class weighs the same.\n\n");
    s.push_str(&score_table(&r.class_macro, false));
    let totals = class_error_totals(r);
    if !totals.is_empty() {
        s.push_str("\n## Per-class error\n\nError = 1 − area under the class's precision-recall curve; the hardest classes first. Per method: `per-class.csv`.\n\n");
        s.push_str(
            "| Class | Models | Error summed over methods | Mean error |\n|:--|--:|--:|--:|\n",
        );
        let mut sorted = totals.clone();
        sorted.sort_by(|a, b| b.2.total_cmp(&a.2));
        let nm = r.psb.rows.len().max(1) as f64;
        for (class, models, e) in sorted {
            s.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                cell(&class),
                models,
                f4(e),
                f4(e / nm)
            ));
        }
        s.push_str("\n![Per-class error summed over methods](class-error.svg)\n\n![Per-class precision-recall curves](pr-per-class.svg)\n");
    }
    if let Some(p) = &r.poses {
        s.push_str("\n## Pose ranks\n\nWithin each class, the models are ranked by the sum of their dissimilarities to the other models of the class (1 = closest); each pose accumulates its models' ranks over all classes. Higher = harder to retrieve. Per method: `pose-ranks.csv`; which pose is retrieved first for each query pose: `pose-confusion.csv`.\n\n");
        s.push_str("| Method |");
        for pose in &p.poses {
            s.push_str(&format!(" {} |", cell(pose)));
        }
        s.push_str("\n|:--|");
        for _ in &p.poses {
            s.push_str("--:|");
        }
        s.push('\n');
        for (m, sums) in &p.rank_sums {
            s.push_str(&format!("| {} |", cell(m)));
            for v in sums {
                s.push_str(&format!(" {v} |"));
            }
            s.push('\n');
        }
        s.push_str("| **all methods** |");
        for k in 0..p.poses.len() {
            let t: u64 = p.rank_sums.iter().map(|(_, v)| v[k]).sum();
            s.push_str(&format!(" **{t}** |"));
        }
        s.push_str("\n\n![Pose ranks per method](pose-ranks.svg)\n\n![Pose ranks accumulated over methods](pose-ranks-accumulated.svg)\n");
    }
    s.push_str("\nScore definitions and file formats: `docs/score.md` of shapeprint.\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Estimate, ScoreRow};

    #[test]
    fn best_is_bold_and_ties_marked() {
        let row = |m: &str, v: f64, tied: bool| ScoreRow {
            method: m.into(),
            params: vec![],
            scores: [Estimate {
                value: v,
                ci: Some((v - 0.5, v)),
            }; 6],
            tied_with_best: [tied; 6],
        };
        let t = ScoreTable {
            average: "x".into(),
            param_names: vec![],
            rows: vec![row("a", 0.75, false), row("b|c", 0.5, true)],
        };
        let s = score_table(&t, true);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "| Method | NN | FT | ST | E | DCG | mAP |");
        assert!(
            lines[2].starts_with("| a | **0.7500** <sub>[0.2500, 0.7500]</sub> |"),
            "{}",
            lines[2]
        );
        assert!(
            lines[3].starts_with("| b\\|c | 0.5000† <sub>[0.0000, 0.5000]</sub> |"),
            "{}",
            lines[3]
        );
    }
}
