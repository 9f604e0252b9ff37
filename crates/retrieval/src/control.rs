//! The shuffled-class-label control of a retrieval report (`[dataset] control =
//! { shuffled_labels = [seeds] }`): every cell's dissimilarity matrix of the dataset is
//! re-scored against the class labels permuted uniformly at random over the shapes
//! (`eval::chance::shuffle_labels`, class sizes kept), once per seed, and printed beside
//! the exact chance levels (`eval::chance::chance_levels_of`) of the same class sizes.
//!
//! Whether one shuffled score "sits at chance" is judged against the spread of the
//! shuffled score itself: its standard deviation over `permutations` further random
//! label permutations of the same matrix (the permutations are one assignment for every
//! query, so the per-query bootstrap, which treats queries as independent, understates
//! that spread; its intervals are still reported). The control sits at chance when
//! every |score − chance| is within Φ⁻¹((1 + level)/2) of those standard deviations.
//!
//! Nothing here is cached or enters a key: the matrices are the score stage's values,
//! which the run holds anyway, so a control costs a re-scoring only. Its rows go to
//! `control.csv` / `control.md` (and a section of `summary.md`), never to `scores.csv`
//! or a compare table.

use rayon::prelude::*;
use shapeprint_numerics::eval::chance::{chance_levels_of, shuffle_labels};
use shapeprint_numerics::eval::matrix::Dissimilarity;
use shapeprint_numerics::eval::metrics::{Average, SCORE_NAMES, average, query_set, score_matrix};
use shapeprint_numerics::eval::significance::{SignificanceConfig, bootstrap_ci};
use shapeprint_numerics::rng::Rng;
use shapeprint_numerics::shape::classes::Assignment;

/// Label of the chance row in the `labels` column.
pub const CHANCE: &str = "chance";

/// Seed of the streams whose draws seed the reference permutations (one stream each).
const REFERENCE_SEED: u64 = 0x5eed_c0de;

/// The `labels` value of the rows of one seed.
pub fn shuffled_label(seed: u64) -> String {
    format!("shuffled(seed {seed})")
}

/// Φ(x), the standard normal distribution function, by composite Simpson integration
/// of the density over [0, |x|] (4000 panels: error far below 1e-12 for |x| ≤ 10).
fn normal_cdf(x: f64) -> f64 {
    let b = x.abs().min(10.0);
    let n = 4000;
    let h = b / n as f64;
    let f = |t: f64| (-0.5 * t * t).exp();
    let mut sum = f(0.0) + f(b);
    for i in 1..n {
        sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    let half = sum * h / 3.0 / (2.0 * std::f64::consts::PI).sqrt();
    if x >= 0.0 { 0.5 + half } else { 0.5 - half }
}

/// The two-sided normal critical value of a confidence level: Φ⁻¹((1 + level)/2), by
/// bisection on [`normal_cdf`].
pub fn normal_critical(level: f64) -> f64 {
    let p = (1.0 + level) / 2.0;
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if normal_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Mean and sample standard deviation of each score over the draws (NaN values
/// skipped).
fn mean_sd(draws: &[[f64; 6]]) -> ([f64; 6], [f64; 6]) {
    let mut mean = [f64::NAN; 6];
    let mut sd = [f64::NAN; 6];
    for s in 0..6 {
        let xs: Vec<f64> = draws.iter().map(|v| v[s]).filter(|x| !x.is_nan()).collect();
        if xs.is_empty() {
            continue;
        }
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        mean[s] = m;
        if xs.len() > 1 {
            sd[s] = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        }
    }
    (mean, sd)
}

/// One cell's scores against one permutation of the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlRow {
    pub cell: usize,
    pub seed: u64,
    /// NN, FT, ST, E, DCG, mAP over the psbTable query set of the shuffled labels.
    pub scores: [f64; 6],
    /// Bootstrap percentile intervals over those queries (the run's `[evaluation]`).
    /// They measure query sampling only, not the spread over permutations.
    pub ci: [(f64, f64); 6],
    /// Mean and standard deviation of the cell's scores over the reference
    /// permutations: the standard error of one shuffled score.
    pub reference_mean: [f64; 6],
    pub reference_sd: [f64; 6],
}

impl ControlRow {
    /// (score − chance) / reference sd; 0 for a difference below 1e-9 (e.g. E when
    /// every relevant model is within the first 32, a constant), ±∞ for a larger one at
    /// sd 0.
    pub fn z(&self, chance: &[f64; 6], s: usize) -> f64 {
        let d = self.scores[s] - chance[s];
        if d.abs() < 1e-9 {
            0.0
        } else {
            d / self.reference_sd[s]
        }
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
    /// Reference permutations per cell.
    pub permutations: usize,
    pub level: f64,
}

/// Score every `(cell, matrix)` against each seed's permutation of `a`'s labels, and
/// against `permutations` further reference permutations (seeded by streams of a fixed
/// seed, the same for every cell) for the spread of a shuffled score.
pub fn run_control(
    cells: &[(usize, &Dissimilarity)],
    a: &Assignment,
    seeds: &[u64],
    permutations: usize,
    cfg: &SignificanceConfig,
) -> Control {
    let chance = chance_levels_of(a, Average::Psb);
    let reference: Vec<Assignment> = (0..permutations)
        .map(|k| shuffle_labels(a, Rng::stream(REFERENCE_SEED, k as u64).next_u64()))
        .collect();
    let spread: Vec<([f64; 6], [f64; 6])> = cells
        .iter()
        .map(|(_, d)| {
            let draws: Vec<[f64; 6]> = reference
                .par_iter()
                .map(|b| average(&score_matrix(d, b), b, Average::Psb))
                .collect();
            mean_sd(&draws)
        })
        .collect();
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
            rows.push(ControlRow {
                cell: *cell,
                seed,
                scores: scores[k],
                ci: cis[k],
                reference_mean: spread[k].0,
                reference_sd: spread[k].1,
            });
        }
    }
    Control {
        chance,
        rows,
        items: a.len(),
        queries,
        permutations,
        level: cfg.level,
    }
}

impl Control {
    /// (row, score) pairs more than the critical value of `level` reference standard
    /// deviations from the chance level.
    pub fn misses(&self) -> Vec<(usize, usize)> {
        let zc = normal_critical(self.level);
        let mut out = Vec::new();
        for (r, row) in self.rows.iter().enumerate() {
            for s in 0..6 {
                let z = row.z(&self.chance, s);
                if z.is_nan() || z.abs() > zc {
                    out.push((r, s));
                }
            }
        }
        out
    }

    /// The largest |reference mean − chance| in standard errors of that mean
    /// (reference sd / √permutations) over every row and score: a check that the
    /// reference permutations average to the exact chance level.
    pub fn reference_check(&self) -> f64 {
        let mut worst: f64 = 0.0;
        let root = (self.permutations as f64).sqrt();
        for row in &self.rows {
            for s in 0..6 {
                let d = row.reference_mean[s] - self.chance[s];
                if d.abs() < 1e-9 {
                    continue;
                }
                worst = worst.max(d.abs() / (row.reference_sd[s] / root));
            }
        }
        worst
    }

    /// The sentence saying whether the control sits at chance.
    pub fn verdict(&self) -> String {
        let total = self.rows.len() * 6;
        let pct = format!("{:.0}%", 100.0 * self.level);
        let zc = normal_critical(self.level);
        let misses = self.misses();
        let how = format!(
            "its {pct} interval: the shuffled score ± {zc:.2} standard deviations of the scores under {} further random label permutations of the same matrix",
            self.permutations
        );
        if misses.is_empty() {
            return format!(
                "The control sits at chance: the chance level lies within {how}, for all {total} shuffled-label scores ({} row(s) × 6 scores).",
                self.rows.len()
            );
        }
        let list: Vec<String> = misses
            .iter()
            .map(|&(r, s)| {
                let row = &self.rows[r];
                format!(
                    "cell {} {} {} ({:+.1} sd)",
                    row.cell,
                    shuffled_label(row.seed),
                    SCORE_NAMES[s],
                    row.z(&self.chance, s)
                )
            })
            .collect();
        format!(
            "The control does not sit at chance on every score: the chance level lies outside {how}, for {} of {total} shuffled-label scores ({}); about {:.1} are expected outside by chance alone if the scores were independent.",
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
                r.push((format!("{name}_perm_mean"), f(row.reference_mean[s])));
                r.push((format!("{name}_perm_sd"), f(row.reference_sd[s])));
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
    /// rows: score ± permutation sd (difference from chance in those sd)), the verdict.
    pub fn markdown(
        &self,
        dataset: &str,
        seeds: &[u64],
        axis_names: &[String],
        axes: &dyn Fn(usize) -> Vec<String>,
    ) -> String {
        let seeds: Vec<String> = seeds.iter().map(u64::to_string).collect();
        let mut md = format!(
            "## Control: shuffled class labels ({dataset})\n\n\
             Every cell's dissimilarity matrix re-scored against the class labels permuted \
             uniformly at random over the {} shapes (class sizes kept; seed(s) {}), over the \
             psbTable query set ({} queries). `chance` is the exact expected score under a \
             uniformly random ranking for these class sizes, which is also the expected \
             shuffled score of any matrix (docs/experiments.md). Each entry: shuffled score ± \
             the standard deviation of the cell's scores over {} further random label \
             permutations (score − chance in those standard deviations). Per-query bootstrap \
             intervals are in control.csv (`*_lo`, `*_hi`); they measure query sampling only. \
             These rows are not in scores.csv.\n\n",
            self.items,
            seeds.join(", "),
            self.queries,
            self.permutations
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
                    "{:.4} ± {:.4} ({:+.1})",
                    row.scores[s],
                    row.reference_sd[s],
                    row.z(&self.chance, s)
                ));
            }
            md.push_str(&format!("| {} |\n", r.join(" | ")));
        }
        md.push_str(&format!(
            "\n{} The mean over the {} reference permutations is within {:.1} of its standard errors of the chance level on every score.\n",
            self.verdict(),
            self.permutations,
            self.reference_check()
        ));
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_critical_values() {
        // Published two-sided critical values.
        for (level, z) in [
            (0.90, 1.644_853_6),
            (0.95, 1.959_964_0),
            (0.99, 2.575_829_3),
        ] {
            assert!((normal_critical(level) - z).abs() < 1e-6, "{level}");
        }
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-15);
        assert!((normal_cdf(-1.0) - 0.158_655_253_9).abs() < 1e-9);
    }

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
        let c = run_control(&[(0, &d), (3, &d)], &a, &[0, 1], 400, &cfg);
        assert_eq!(c.rows.len(), 4);
        assert_eq!((c.items, c.queries, c.permutations), (40, 40, 400));
        assert_eq!(c.chance, chance_levels_of(&a, Average::Psb));
        assert_eq!(
            c.rows.iter().map(|r| (r.seed, r.cell)).collect::<Vec<_>>(),
            vec![(0, 0), (0, 3), (1, 0), (1, 3)]
        );
        // The same matrix twice under one seed: identical rows.
        assert_eq!(c.rows[0].scores, c.rows[1].scores);
        assert_ne!(c.rows[0].scores, c.rows[2].scores);
        for r in &c.rows {
            // The real NN is 1; the shuffled one is near 9/39.
            assert!(r.scores[0] < 0.6, "{:?}", r.scores);
            for s in 0..6 {
                assert!(r.z(&c.chance, s).abs() < 5.0, "{s}: {}", r.z(&c.chance, s));
                // The spread of a mean over 40 queries is well above 0 and below 0.2.
                if s != 3 {
                    assert!(r.reference_sd[s] > 0.005 && r.reference_sd[s] < 0.2);
                }
            }
        }
        // 400 permutations average to the exact chance level (within ~4 se).
        assert!(c.reference_check() < 4.0, "{}", c.reference_check());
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
    fn verdict_names_the_scores_outside_the_interval() {
        let row = ControlRow {
            cell: 2,
            seed: 5,
            scores: [0.5; 6],
            ci: [(0.4, 0.6); 6],
            reference_mean: [0.45; 6],
            reference_sd: [0.05; 6],
        };
        let mut c = Control {
            chance: [0.45; 6],
            rows: vec![row],
            items: 10,
            queries: 10,
            permutations: 100,
            level: 0.95,
        };
        assert!(c.misses().is_empty());
        assert!(c.verdict().starts_with("The control sits at chance"));
        // 0.5 − 0.35 = 3 sd > 1.96.
        c.chance[1] = 0.35;
        assert_eq!(c.misses(), vec![(0, 1)]);
        let v = c.verdict();
        assert!(
            v.contains("for 1 of 6") && v.contains("cell 2 shuffled(seed 5) FT (+3.0 sd)"),
            "{v}"
        );
    }
}
