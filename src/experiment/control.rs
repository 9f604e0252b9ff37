//! The shuffled-class-label control of a retrieval report (`[dataset] control =
//! { shuffled_labels = [seeds] }`): every cell's dissimilarity matrix of the dataset is
//! re-scored against the class labels permuted uniformly at random over the shapes
//! (`eval::chance::shuffle_labels`, class sizes kept), once per seed, and printed beside
//! the exact chance levels (`eval::chance::chance_levels_of`) of the same class sizes.
//!
//! Nothing here is cached or enters a key: the matrices are the score stage's values,
//! which the run holds anyway, so a control costs a re-scoring only. Its rows go to
//! `control.csv` / `control.md` (and a section of `summary.md`), never to `scores.csv`
//! or a compare table.

use crate::eval::chance::{chance_levels_of, shuffle_labels};
use crate::eval::matrix::Dissimilarity;
use crate::eval::metrics::{Average, SCORE_NAMES, average, query_set, score_matrix};
use crate::eval::significance::{SignificanceConfig, bootstrap_ci};
use crate::shape::classes::Assignment;

/// Label of the chance row in the `labels` column.
pub const CHANCE: &str = "chance";

/// The `labels` value of the rows of one seed.
pub fn shuffled_label(seed: u64) -> String {
    format!("shuffled(seed {seed})")
}

/// One cell's scores against one permutation of the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlRow {
    pub cell: usize,
    pub seed: u64,
    /// NN, FT, ST, E, DCG, mAP over the psbTable query set of the shuffled labels.
    pub scores: [f64; 6],
    /// Bootstrap percentile intervals over those queries (the run's `[evaluation]`).
    pub ci: [(f64, f64); 6],
    /// Standard error of each mean: sample standard deviation of the per-query scores
    /// over √(number of queries).
    pub se: [f64; 6],
}

impl ControlRow {
    /// (score − chance) / se; 0 for a difference below 1e-9 (e.g. E when every
    /// relevant model is within the first 32, a constant), ±∞ for a larger one at se 0.
    pub fn z(&self, chance: &[f64; 6], s: usize) -> f64 {
        let d = self.scores[s] - chance[s];
        if d.abs() < 1e-9 { 0.0 } else { d / self.se[s] }
    }

    /// Whether the chance level lies within the interval of score `s` (1e-9 slack).
    pub fn covers(&self, chance: &[f64; 6], s: usize) -> bool {
        let (lo, hi) = self.ci[s];
        chance[s] >= lo - 1e-9 && chance[s] <= hi + 1e-9
    }
}

/// The control of one dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Control {
    /// Exact chance levels (psbTable query set) of the dataset's class sizes.
    pub chance: [f64; 6],
    /// Rows in seed order, then cell order.
    pub rows: Vec<ControlRow>,
    /// Shapes, and queries of the psbTable set.
    pub items: usize,
    pub queries: usize,
    pub level: f64,
}

/// Score every `(cell, matrix)` against each seed's permutation of `a`'s labels.
pub fn run_control(
    cells: &[(usize, &Dissimilarity)],
    a: &Assignment,
    seeds: &[u64],
    cfg: &SignificanceConfig,
) -> Control {
    let chance = chance_levels_of(a, Average::Psb);
    let mut rows = Vec::new();
    let mut queries = 0;
    for &seed in seeds {
        let b = shuffle_labels(a, seed);
        let mut per_query = Vec::new();
        let mut scores = Vec::new();
        for (_, d) in cells {
            let ms = score_matrix(d, &b);
            scores.push(average(&ms, &b, Average::Psb));
            let idx = query_set(&ms, &b, Average::Psb);
            per_query.push(
                idx.iter()
                    .map(|&i| ms.queries[i].values())
                    .collect::<Vec<[f64; 6]>>(),
            );
        }
        queries = per_query.first().map_or(0, Vec::len);
        // Same query count for every cell (one assignment): one bootstrap for all.
        let cis = bootstrap_ci(&per_query, cfg);
        for (k, (cell, _)) in cells.iter().enumerate() {
            let se = std::array::from_fn(|s| {
                let xs: Vec<f64> = per_query[k]
                    .iter()
                    .map(|v| v[s])
                    .filter(|x| !x.is_nan())
                    .collect();
                let n = xs.len() as f64;
                if xs.len() < 2 {
                    return f64::NAN;
                }
                let m = xs.iter().sum::<f64>() / n;
                (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt()
            });
            rows.push(ControlRow {
                cell: *cell,
                seed,
                scores: scores[k],
                ci: cis[k],
                se,
            });
        }
    }
    Control {
        chance,
        rows,
        items: a.len(),
        queries,
        level: cfg.level,
    }
}

impl Control {
    /// (row, score) pairs whose interval misses the chance level.
    pub fn misses(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (r, row) in self.rows.iter().enumerate() {
            for s in 0..6 {
                if !row.covers(&self.chance, s) {
                    out.push((r, s));
                }
            }
        }
        out
    }

    /// The sentence saying whether the control sits at chance.
    pub fn verdict(&self) -> String {
        let total = self.rows.len() * 6;
        let pct = format!("{:.0}%", 100.0 * self.level);
        let misses = self.misses();
        if misses.is_empty() {
            return format!(
                "The control sits at chance: the chance level lies within the {pct} bootstrap interval of all {total} shuffled-label scores ({} row(s) × 6 scores).",
                self.rows.len()
            );
        }
        let list: Vec<String> = misses
            .iter()
            .map(|&(r, s)| {
                let row = &self.rows[r];
                format!(
                    "cell {} {} {} ({:+.1} se)",
                    row.cell,
                    shuffled_label(row.seed),
                    SCORE_NAMES[s],
                    row.z(&self.chance, s)
                )
            })
            .collect();
        format!(
            "The control does not sit at chance on every score: the chance level lies outside the {pct} bootstrap interval of {} of {total} shuffled-label scores ({}); about {:.1} are expected outside by chance alone if the scores were independent.",
            misses.len(),
            list.join(", "),
            total as f64 * (1.0 - self.level)
        )
    }

    /// `control.csv` rows: the chance row, then one per (seed, cell). `axes(cell)` gives
    /// the cell's axis columns.
    pub fn csv_rows(
        &self,
        dataset: &str,
        axes: &dyn Fn(usize) -> Vec<(String, String)>,
    ) -> Vec<Vec<(String, String)>> {
        let f = |x: f64| format!("{x:.4}");
        let mut out = Vec::new();
        let mut chance = vec![
            ("cell".to_string(), String::new()),
            ("dataset".to_string(), dataset.to_string()),
            ("labels".to_string(), CHANCE.to_string()),
        ];
        for (s, name) in SCORE_NAMES.iter().enumerate() {
            chance.push((name.to_string(), f(self.chance[s])));
        }
        out.push(chance);
        for row in &self.rows {
            let mut r = vec![
                ("cell".to_string(), row.cell.to_string()),
                ("dataset".to_string(), dataset.to_string()),
            ];
            r.extend(axes(row.cell));
            r.push(("labels".to_string(), shuffled_label(row.seed)));
            for (s, name) in SCORE_NAMES.iter().enumerate() {
                r.push((name.to_string(), f(row.scores[s])));
            }
            for (s, name) in SCORE_NAMES.iter().enumerate() {
                r.push((format!("{name}_lo"), f(row.ci[s].0)));
                r.push((format!("{name}_hi"), f(row.ci[s].1)));
            }
            for (s, name) in SCORE_NAMES.iter().enumerate() {
                r.push((format!("{name}_se"), f(row.se[s])));
                r.push((
                    format!("{name}_z"),
                    format!("{:.2}", row.z(&self.chance, s)),
                ));
            }
            out.push(r);
        }
        out
    }

    /// The Markdown section: what was done, the table (chance row, then the shuffled
    /// rows: score [interval] (difference from chance in standard errors)), the verdict.
    pub fn markdown(
        &self,
        dataset: &str,
        seeds: &[u64],
        axis_names: &[String],
        axes: &dyn Fn(usize) -> Vec<String>,
    ) -> String {
        let pct = format!("{:.0}%", 100.0 * self.level);
        let seeds: Vec<String> = seeds.iter().map(u64::to_string).collect();
        let mut md = format!(
            "## Control: shuffled class labels ({dataset})\n\n\
             Every cell's dissimilarity matrix re-scored against the class labels permuted \
             uniformly at random over the {} shapes (class sizes kept; seed(s) {}), over the \
             psbTable query set ({} queries). `chance` is the exact expected score under a \
             uniformly random ranking for these class sizes (docs/experiments.md). Each entry: \
             shuffled score [{pct} bootstrap interval] (score − chance in standard errors). \
             These rows are not in scores.csv; they are in control.csv.\n\n",
            self.items,
            seeds.join(", "),
            self.queries
        );
        let mut header = vec!["cell".to_string()];
        header.extend(axis_names.iter().cloned());
        header.push("labels".into());
        header.extend(SCORE_NAMES.iter().map(|s| s.to_string()));
        md.push_str(&format!(
            "| {} |\n|{}|\n",
            header.join(" | "),
            vec!["---"; header.len()].join("|")
        ));
        let mut chance = vec!["—".to_string()];
        chance.extend(axis_names.iter().map(|_| String::new()));
        chance.push(CHANCE.into());
        chance.extend(self.chance.iter().map(|x| format!("{x:.4}")));
        md.push_str(&format!("| {} |\n", chance.join(" | ")));
        for row in &self.rows {
            let mut r = vec![row.cell.to_string()];
            r.extend(axes(row.cell));
            r.push(shuffled_label(row.seed));
            for s in 0..6 {
                r.push(format!(
                    "{:.4} [{:.4}, {:.4}] ({:+.1})",
                    row.scores[s],
                    row.ci[s].0,
                    row.ci[s].1,
                    row.z(&self.chance, s)
                ));
            }
            md.push_str(&format!("| {} |\n", r.join(" | ")));
        }
        md.push_str(&format!("\n{}\n", self.verdict()));
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_of_a_perfect_matrix_is_near_chance_and_says_so() {
        // 4 classes × 10: a perfect matrix scores 1 on NN; its shuffled rows must not.
        let per = 10;
        let n = 4 * per;
        let rc: Vec<usize> = (0..n).map(|i| i / per).collect();
        let v = (0..n * n)
            .map(|k| if rc[k / n] == rc[k % n] { 0.0 } else { 1.0 })
            .collect();
        let d = Dissimilarity::new(n, v).unwrap();
        let a = Assignment::from_rows((0..4).map(|c| format!("c{c}")).collect(), rc).unwrap();
        let cfg = SignificanceConfig {
            resamples: 200,
            ..Default::default()
        };
        let c = run_control(&[(0, &d), (3, &d)], &a, &[0, 1], &cfg);
        assert_eq!(c.rows.len(), 4);
        assert_eq!((c.items, c.queries), (40, 40));
        assert_eq!(c.chance, chance_levels_of(&a, Average::Psb));
        assert_eq!(
            c.rows.iter().map(|r| (r.seed, r.cell)).collect::<Vec<_>>(),
            vec![(0, 0), (0, 3), (1, 0), (1, 3)]
        );
        // The same matrix twice under one seed: identical rows.
        assert_eq!(c.rows[0].scores, c.rows[1].scores);
        assert_ne!(c.rows[0].scores, c.rows[2].scores);
        for r in &c.rows {
            // The real NN is 1; the shuffled one is within a few se of 9/39.
            assert!(r.scores[0] < 0.6, "{:?}", r.scores);
            for s in 0..6 {
                assert!(r.z(&c.chance, s).abs() < 5.0, "{s}: {}", r.z(&c.chance, s));
            }
        }
        let md = c.markdown("toy", &[0, 1], &[], &|_| Vec::new());
        assert!(md.contains("| — | chance | 0.2308 |"), "{md}");
        assert!(md.contains("shuffled(seed 1)"));
        assert!(md.contains(&c.verdict()));
        let rows = c.csv_rows("toy", &|_| Vec::new());
        assert_eq!(rows.len(), 5);
        assert_eq!(rows[0][2].1, CHANCE);
        assert_eq!(rows[1][2].1, "shuffled(seed 0)");
    }

    #[test]
    fn verdict_names_the_scores_whose_interval_misses_chance() {
        let row = ControlRow {
            cell: 2,
            seed: 5,
            scores: [0.5; 6],
            ci: [(0.4, 0.6); 6],
            se: [0.05; 6],
        };
        let mut c = Control {
            chance: [0.45; 6],
            rows: vec![row],
            items: 10,
            queries: 10,
            level: 0.95,
        };
        assert!(c.misses().is_empty());
        assert!(c.verdict().starts_with("The control sits at chance"));
        c.chance[1] = 0.3;
        assert_eq!(c.misses(), vec![(0, 1)]);
        let v = c.verdict();
        assert!(
            v.contains("1 of 6") && v.contains("cell 2 shuffled(seed 5) FT (+4.0 se)"),
            "{v}"
        );
    }
}
