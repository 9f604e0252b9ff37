//! Chance levels of the retrieval scores, and the shuffled-label control.
//!
//! The chance level of a score is its expected value when every query's ranked list is a
//! uniformly random ordering of the other N − 1 models (the query itself is excluded, as
//! in `metrics`). For a query of a class of n models, R = n − 1 of the L = N − 1 listed
//! models are relevant, and their ranks are a uniformly random R-subset of {1, …, L}:
//! every rank holds a relevant model with probability R/L, and any two distinct ranks
//! both do with probability R(R − 1)/(L(L − 1)). With K = min(32, L) and
//! g(1) = 1, g(i) = 1/log2 i (the definitions of `metrics`), the exact expectations are
//!
//! - NN  = R/L (rank 1 is relevant);
//! - FT  = R/L (E[hits in the first R] / R = (R · R/L) / R);
//! - ST  = min(2R, L)/L (the same with the first min(2R, L) ranks);
//! - E   = 2KR / (L(K + R)): with h hits in the first K, P = h/K and Rc = h/R give
//!   2·P·Rc/(P + Rc) = 2h/(K + R), linear in h, and E[h] = KR/L;
//! - DCG = (R/L) Σ_{i=1..L} g(i) / Σ_{i=1..R} g(i) (linearity over the ranks);
//! - AP  = a + (1 − a)·H_L/L with a = (R − 1)/(L − 1) (a = 0 when L = 1) and H_L the
//!   L-th harmonic number: AP = (1/R) Σ_i rel(i)·(1 + Σ_{j<i} rel(j))/i, whose
//!   expectation is (1/R) Σ_i (R/L + (i − 1)·R(R − 1)/(L(L − 1)))/i.
//!
//! A query of a one-model class (R = 0) scores 0 and has no AP. Averages follow
//! `metrics::average`: the mean of the per-query expectations over the query set is the
//! expectation of the mean (linearity), so these are exact too.
//!
//! The same values are the expectations of the scores of **any fixed** dissimilarity
//! matrix under a uniformly random permutation of the class labels over the models
//! ([`shuffle_labels`]): given a query's shuffled class of n models, the other n − 1
//! members are a uniformly random subset of the other N − 1 models, whatever the
//! ranking. That is the shuffled-label control of the experiment reports.
//!
//! [`chance_levels_monte_carlo`] estimates the same values by scoring random rankings
//! with `metrics::score_from_ranks` and averaging with `metrics::average`; the tests
//! check the closed forms against it and against a brute-force enumeration of every
//! ranking of a tiny dataset.

use crate::eval::metrics::{Average, MethodScores, average, score_from_ranks};
use crate::rng::Rng;
use crate::shape::classes::Assignment;
use rayon::prelude::*;

/// Inconsistent class sizes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChanceError {
    #[error("the classes hold {classes} models but the dataset has only {items}")]
    ItemsBelowClasses { items: usize, classes: usize },
}

/// The expected scores (NN, FT, ST, E, DCG, AP in `SCORE_NAMES` order) of one query of a
/// class of `class_size` models among `n_items` models, under a uniformly random
/// ranking. AP is NaN for a one-model class (it has none).
pub fn query_chance(class_size: usize, n_items: usize) -> [f64; 6] {
    let l = n_items.saturating_sub(1);
    let r = class_size.saturating_sub(1).min(l);
    if r == 0 {
        return [0.0, 0.0, 0.0, 0.0, 0.0, f64::NAN];
    }
    let (lf, rf) = (l as f64, r as f64);
    let nn = rf / lf;
    let ft = rf / lf;
    let st = (2 * r).min(l) as f64 / lf;
    let k = 32.min(l) as f64;
    let e = 2.0 * k * rf / (lf * (k + rf));
    let gain = |i: usize| if i == 1 { 1.0 } else { 1.0 / (i as f64).log2() };
    let all_gain: f64 = (1..=l).map(gain).sum();
    let ideal: f64 = (1..=r).map(gain).sum();
    let dcg = rf / lf * all_gain / ideal;
    let harmonic: f64 = (1..=l).map(|i| 1.0 / i as f64).sum();
    let a = if l > 1 { (rf - 1.0) / (lf - 1.0) } else { 0.0 };
    let ap = a + (1.0 - a) * harmonic / lf;
    [nn, ft, st, e, dcg, ap]
}

fn total(class_sizes: &[usize], n_items: usize) -> Result<(), ChanceError> {
    let classes: usize = class_sizes.iter().sum();
    if classes > n_items {
        return Err(ChanceError::ItemsBelowClasses {
            items: n_items,
            classes,
        });
    }
    Ok(())
}

/// Exact chance levels (NN, FT, ST, E, DCG, mAP) of the average `avg` for a dataset of
/// `n_items` models whose query classes have `class_sizes` models (distractor models,
/// ranked but never queries, make up the rest of `n_items`). NaN where the average is
/// over no query.
pub fn chance_levels(
    class_sizes: &[usize],
    n_items: usize,
    avg: Average,
) -> Result<[f64; 6], ChanceError> {
    total(class_sizes, n_items)?;
    let classes: Vec<(usize, [f64; 6])> = class_sizes
        .iter()
        .filter(|&&n| n > 0)
        .map(|&n| (n, query_chance(n, n_items)))
        .collect();
    let mut sum = [0.0; 6];
    let mut cnt = [0.0; 6];
    for (n, v) in &classes {
        let include = match avg {
            Average::Psb => *n > 2,
            Average::AllQueries | Average::ClassMacro => true,
        };
        if !include {
            continue;
        }
        // Per query (weight n) or per class (weight 1).
        let w = match avg {
            Average::ClassMacro => 1.0,
            _ => *n as f64,
        };
        for s in 0..6 {
            if !v[s].is_nan() {
                sum[s] += w * v[s];
                cnt[s] += w;
            }
        }
    }
    Ok(std::array::from_fn(|s| {
        if cnt[s] == 0.0 {
            f64::NAN
        } else {
            sum[s] / cnt[s]
        }
    }))
}

/// [`chance_levels`] of a class assignment (its non-distractor classes are the query
/// classes; every row counts as a ranked model).
pub fn chance_levels_of(a: &Assignment, avg: Average) -> [f64; 6] {
    let sizes: Vec<usize> = a
        .class_sizes()
        .into_iter()
        .zip(&a.distractor)
        .map(|(n, &d)| if d { 0 } else { n })
        .collect();
    // The class sizes count the assignment's own rows: never more than its length.
    chance_levels(&sizes, a.len(), avg).unwrap_or([f64::NAN; 6])
}

/// A Monte-Carlo estimate: the mean over draws and its standard error (sample standard
/// deviation of the per-draw averages / √draws).
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    pub draws: usize,
    pub mean: [f64; 6],
    pub standard_error: [f64; 6],
}

/// Sorted 1-based ranks of a uniformly random `r`-subset of {1, …, l} (selection
/// sampling: rank i is taken with probability (still needed)/(still available)).
fn random_ranks(rng: &mut Rng, r: usize, l: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(r);
    for i in 0..l {
        let need = r - out.len();
        if need == 0 {
            break;
        }
        if rng.below(l - i) < need {
            out.push(i + 1);
        }
    }
    out
}

/// The chance levels estimated from `draws` random rankings of every query (seeded
/// `Rng::stream(seed, draw)`; parallel over draws, summed in draw order), each scored
/// by `metrics::score_from_ranks` and averaged by `metrics::average`.
pub fn chance_levels_monte_carlo(
    class_sizes: &[usize],
    n_items: usize,
    avg: Average,
    draws: usize,
    seed: u64,
) -> Result<MonteCarlo, ChanceError> {
    total(class_sizes, n_items)?;
    let classes: Vec<usize> = class_sizes.iter().copied().filter(|&n| n > 0).collect();
    let mut names: Vec<String> = (0..classes.len()).map(|c| format!("c{c}")).collect();
    let mut row_class: Vec<usize> = classes
        .iter()
        .enumerate()
        .flat_map(|(c, &n)| std::iter::repeat_n(c, n))
        .collect();
    let queries = row_class.len();
    if queries < n_items {
        names.push(crate::shape::classes::DISTRACTOR.to_string());
        row_class.resize(n_items, classes.len());
    }
    let sizes: Vec<usize> = row_class
        .iter()
        .map(|&c| classes.get(c).map_or(0, |&n| n))
        .collect();
    let a = Assignment::from_rows(names, row_class)
        .expect("class indices are below the number of names");
    let l = n_items.saturating_sub(1);
    let per_draw: Vec<[f64; 6]> = (0..draws)
        .into_par_iter()
        .map(|d| {
            let mut rng = Rng::stream(seed, d as u64);
            let qs = (0..queries)
                .map(|q| {
                    let ranks = random_ranks(&mut rng, sizes[q] - 1, l);
                    score_from_ranks(q, &ranks, l, None)
                })
                .collect();
            average(&MethodScores { queries: qs }, &a, avg)
        })
        .collect();
    let n = draws as f64;
    let mean: [f64; 6] = std::array::from_fn(|s| per_draw.iter().map(|v| v[s]).sum::<f64>() / n);
    let standard_error = std::array::from_fn(|s| {
        if draws < 2 {
            return f64::NAN;
        }
        let ss: f64 = per_draw.iter().map(|v| (v[s] - mean[s]).powi(2)).sum();
        (ss / (n - 1.0)).sqrt() / n.sqrt()
    });
    Ok(MonteCarlo {
        draws,
        mean,
        standard_error,
    })
}

/// The assignment with its class labels permuted uniformly at random over the rows
/// (Fisher–Yates, `Rng::seed_from(seed)`): every class keeps its size, names and
/// distractor flag; only which rows hold which label changes.
pub fn shuffle_labels(a: &Assignment, seed: u64) -> Assignment {
    let mut rng = Rng::seed_from(seed);
    let mut rows = a.row_class.clone();
    for i in (1..rows.len()).rev() {
        let j = rng.below(i + 1);
        rows.swap(i, j);
    }
    Assignment {
        row_class: rows,
        ..a.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::matrix::Dissimilarity;
    use crate::eval::metrics::{SCORE_NAMES, score_query};

    fn permutations(items: &[usize]) -> Vec<Vec<usize>> {
        if items.len() <= 1 {
            return vec![items.to_vec()];
        }
        let mut out = Vec::new();
        for i in 0..items.len() {
            let mut rest = items.to_vec();
            let x = rest.remove(i);
            for mut p in permutations(&rest) {
                p.insert(0, x);
                out.push(p);
            }
        }
        out
    }

    /// Expected per-query scores by enumerating every ordering of the other models, each
    /// scored by `metrics::score_query` on a matrix whose row q ranks them in that order.
    fn brute_force(a: &Assignment, avg: Average) -> [f64; 6] {
        let n = a.len();
        let mut queries = Vec::new();
        for q in (0..n).filter(|&q| !a.distractor[a.row_class[q]]) {
            let others: Vec<usize> = (0..n).filter(|&j| j != q).collect();
            let perms = permutations(&others);
            let mut sum = [0.0; 6];
            for p in &perms {
                let mut v = vec![0.0; n * n];
                for (rank, &j) in p.iter().enumerate() {
                    v[q * n + j] = 1.0 + rank as f64;
                }
                let d = Dissimilarity::new(n, v).unwrap();
                let s = score_query(&d, a, q).values();
                for k in 0..6 {
                    sum[k] += s[k];
                }
            }
            let mut expected = score_query(&Dissimilarity::new(n, vec![0.0; n * n]).unwrap(), a, q);
            let m = perms.len() as f64;
            expected.nn = sum[0] / m;
            expected.ft = sum[1] / m;
            expected.st = sum[2] / m;
            expected.e = sum[3] / m;
            expected.dcg = sum[4] / m;
            expected.ap = expected.ap.map(|_| sum[5] / m);
            queries.push(expected);
        }
        average(&MethodScores { queries }, a, avg)
    }

    fn assignment(sizes: &[usize], distractors: usize) -> Assignment {
        let mut names: Vec<String> = (0..sizes.len()).map(|c| format!("c{c}")).collect();
        let mut rows: Vec<usize> = sizes
            .iter()
            .enumerate()
            .flat_map(|(c, &n)| std::iter::repeat_n(c, n))
            .collect();
        if distractors > 0 {
            names.push("-1".into());
            rows.extend(std::iter::repeat_n(sizes.len(), distractors));
        }
        Assignment::from_rows(names, rows).unwrap()
    }

    fn assert_close(got: [f64; 6], want: [f64; 6], tol: f64, what: &str) {
        for s in 0..6 {
            let ok = (got[s].is_nan() && want[s].is_nan()) || (got[s] - want[s]).abs() <= tol;
            assert!(ok, "{what} {}: {} vs {}", SCORE_NAMES[s], got[s], want[s]);
        }
    }

    #[test]
    fn closed_forms_match_every_ranking_of_a_tiny_dataset() {
        // 2 classes of 2 and 3 shapes (N = 5, L = 4: 24 orderings per query), then with
        // a distractor model (N = 6, 120 orderings) and with a singleton class.
        for (sizes, distractors) in [(vec![2, 3], 0), (vec![2, 3], 1), (vec![1, 2, 3], 0)] {
            let a = assignment(&sizes, distractors);
            for avg in [Average::Psb, Average::AllQueries, Average::ClassMacro] {
                let exact = chance_levels(&sizes, a.len(), avg).unwrap();
                assert_close(
                    exact,
                    brute_force(&a, avg),
                    1e-12,
                    &format!("{sizes:?}+{distractors} {avg:?}"),
                );
                assert_close(chance_levels_of(&a, avg), exact, 0.0, "of assignment");
            }
        }
    }

    #[test]
    fn hand_computed_values() {
        // One class of 3 among 5 models: R = 2, L = 4, K = 4.
        let v = query_chance(3, 5);
        assert!((v[0] - 0.5).abs() < 1e-15 && (v[1] - 0.5).abs() < 1e-15);
        assert!((v[2] - 1.0).abs() < 1e-15, "ST: min(4, 4)/4");
        assert!((v[3] - 2.0 * 4.0 * 2.0 / (4.0 * 6.0)).abs() < 1e-15);
        let all = 1.0 + 1.0 + 1.0 / 3f64.log2() + 0.5;
        assert!((v[4] - 0.5 * all / 2.0).abs() < 1e-15);
        // a = 1/3, H_4 = 25/12: AP = 1/3 + (2/3)(25/48).
        assert!((v[5] - (1.0 / 3.0 + 2.0 / 3.0 * 25.0 / 48.0)).abs() < 1e-15);
        // Every other model relevant: every score is 1 except E (K = R = L: E = 1 too).
        assert_close(query_chance(6, 6), [1.0; 6], 1e-15, "all relevant");
        // Singleton: 0 and no AP.
        assert_close(
            query_chance(1, 9),
            [0.0, 0.0, 0.0, 0.0, 0.0, f64::NAN],
            0.0,
            "singleton",
        );
        assert!(chance_levels(&[3, 4], 6, Average::Psb).is_err());
        // psbTable's set is empty when every class has at most 2 models.
        assert!(chance_levels(&[2, 2], 4, Average::Psb).unwrap()[0].is_nan());
    }

    #[test]
    fn monte_carlo_agrees_within_its_standard_error() {
        // L = 47 > 32 exercises K = min(32, L); a singleton and distractors as well.
        let sizes = [12, 8, 20, 3, 1];
        let n = 48;
        for avg in [Average::Psb, Average::AllQueries, Average::ClassMacro] {
            let exact = chance_levels(&sizes, n, avg).unwrap();
            let mc = chance_levels_monte_carlo(&sizes, n, avg, 4000, 7).unwrap();
            assert_eq!(mc.draws, 4000);
            for s in 0..6 {
                let se = mc.standard_error[s];
                assert!(se > 0.0 && se < 0.01, "{avg:?} {} se {se}", SCORE_NAMES[s]);
                let z = (mc.mean[s] - exact[s]) / se;
                assert!(
                    z.abs() < 4.0,
                    "{avg:?} {}: MC {} ± {se} vs exact {} (z = {z:.2})",
                    SCORE_NAMES[s],
                    mc.mean[s],
                    exact[s]
                );
            }
        }
        // Seeded: the same draws give the same estimate.
        let a = chance_levels_monte_carlo(&sizes, n, Average::Psb, 50, 3).unwrap();
        let b = chance_levels_monte_carlo(&sizes, n, Average::Psb, 50, 3).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn shuffled_labels_keep_class_sizes_and_depend_on_the_seed() {
        let a = assignment(&[5, 7, 3], 2);
        let s0 = shuffle_labels(&a, 0);
        assert_eq!(s0.class_sizes(), a.class_sizes());
        assert_eq!(s0.class_names, a.class_names);
        assert_eq!(s0.distractor, a.distractor);
        assert_eq!(s0.row_model, a.row_model);
        assert_ne!(s0.row_class, a.row_class);
        assert_eq!(shuffle_labels(&a, 0), s0);
        assert_ne!(shuffle_labels(&a, 1).row_class, s0.row_class);
    }

    #[test]
    fn shuffled_scores_average_to_chance() {
        // Any fixed matrix: the mean over many shuffles approaches the chance level.
        let a = assignment(&[4, 4, 4], 0);
        let n = a.len();
        let v: Vec<f64> = (0..n * n)
            .map(|k| {
                if k / n == k % n {
                    0.0
                } else {
                    ((k * 7919) % 101) as f64
                }
            })
            .collect();
        let d = Dissimilarity::new(n, v).unwrap();
        let exact = chance_levels_of(&a, Average::Psb);
        let draws = 3000;
        let per: Vec<[f64; 6]> = (0..draws)
            .map(|s| {
                let b = shuffle_labels(&a, s as u64);
                average(
                    &crate::eval::metrics::score_matrix(&d, &b),
                    &b,
                    Average::Psb,
                )
            })
            .collect();
        for s in 0..6 {
            let m = per.iter().map(|x| x[s]).sum::<f64>() / draws as f64;
            let sd =
                (per.iter().map(|x| (x[s] - m).powi(2)).sum::<f64>() / (draws as f64 - 1.0)).sqrt();
            let se = sd / (draws as f64).sqrt();
            assert!(
                // E is constant when L ≤ 32 (every relevant model is within K = L).
                (m - exact[s]).abs() < 4.0 * se + 1e-12,
                "{}: {m} ± {se} vs {}",
                SCORE_NAMES[s],
                exact[s]
            );
        }
    }
}
