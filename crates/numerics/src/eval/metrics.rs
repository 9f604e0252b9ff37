//! Retrieval scores of a dissimilarity matrix, as the Princeton Shape Benchmark's
//! `psbTable` and the SHREC evaluation code define them.
//!
//! Per query q (a row whose class is not the `-1` distractor class): the ranked list is
//! every other model sorted by increasing dissimilarity `d[q][j]`, ties broken by the
//! lower column index j; the query itself is excluded, so the list has L = N − 1 items.
//! R = |class(q)| − 1 models are relevant; r_1 < … < r_R are their 1-based ranks.
//!
//! - NN  = 1 if r_1 = 1 else 0.
//! - FT  = #{k : r_k ≤ R} / R.
//! - ST  = #{k : r_k ≤ min(2R, L)} / R.
//! - E   = 2PR/(P+R) with h = #{k : r_k ≤ K}, K = min(32, L), P = h/K, R = h/R (0 if h = 0).
//! - DCG = Σ_k g(r_k) / Σ_{i=1..R} g(i), with g(1) = 1 and g(i) = 1/log2(i) for i ≥ 2
//!   (psbTable: DCG_1 = G_1, DCG_i = DCG_{i−1} + G_i/log2 i, over the ideal DCG).
//! - AP  = (1/R) Σ_k k / r_k (non-interpolated); mAP is its mean.
//! - PR  = precision at the 20 recall levels 0.05, 0.10, …, 1.0. At recall k/R the
//!   precision is k/r_k; between consecutive relevant items it is interpolated linearly;
//!   below recall 1/R it equals the precision at the first relevant item, 1/r_1.
//!
//! A query of a one-model class (R = 0) scores 0 on NN…DCG and has no AP and no PR curve.
//! Distractor (`-1`) models are never queries and never relevant, but are ranked.

use crate::eval::matrix::Dissimilarity;
use crate::shape::classes::Assignment;
use rayon::prelude::*;

/// Score names, in table order.
pub const SCORE_NAMES: [&str; 6] = ["NN", "FT", "ST", "E", "DCG", "mAP"];
/// Number of recall levels of a PR curve.
pub const PR_LEVELS: usize = 20;
/// Index of mAP in [`SCORE_NAMES`].
pub const MAP: usize = 5;

/// The recall of PR level `l` (0-based): (l + 1) / 20.
pub fn recall_level(l: usize) -> f64 {
    (l + 1) as f64 / PR_LEVELS as f64
}

/// The scores of one query.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryScore {
    /// The query's matrix row.
    pub row: usize,
    pub nn: f64,
    pub ft: f64,
    pub st: f64,
    pub e: f64,
    pub dcg: f64,
    /// Average precision; `None` for a one-model class.
    pub ap: Option<f64>,
    /// Precision at the 20 recall levels; `None` for a one-model class.
    pub pr: Option<[f64; PR_LEVELS]>,
    /// Row of the first relevant item in the ranked list.
    pub first_hit: Option<usize>,
}

impl QueryScore {
    /// The six scores in [`SCORE_NAMES`] order; mAP is NaN where AP is undefined.
    pub fn values(&self) -> [f64; 6] {
        [
            self.nn,
            self.ft,
            self.st,
            self.e,
            self.dcg,
            self.ap.unwrap_or(f64::NAN),
        ]
    }
}

/// Scores of a query whose relevant items sit at the sorted 1-based ranks `ranks` of a
/// ranked list of `list_len` items. `first_hit` is passed through.
pub fn score_from_ranks(
    row: usize,
    ranks: &[usize],
    list_len: usize,
    first_hit: Option<usize>,
) -> QueryScore {
    let r = ranks.len();
    if r == 0 {
        return QueryScore {
            row,
            nn: 0.0,
            ft: 0.0,
            st: 0.0,
            e: 0.0,
            dcg: 0.0,
            ap: None,
            pr: None,
            first_hit,
        };
    }
    let rf = r as f64;
    let within = |k: usize| ranks.iter().take_while(|&&x| x <= k).count();
    let nn = if ranks[0] == 1 { 1.0 } else { 0.0 };
    let ft = within(r) as f64 / rf;
    let st = within((2 * r).min(list_len)) as f64 / rf;
    let kk = 32.min(list_len);
    let h = within(kk) as f64;
    let e = if h == 0.0 {
        0.0
    } else {
        let p = h / kk as f64;
        let rc = h / rf;
        2.0 * p * rc / (p + rc)
    };
    let gain = |i: usize| if i == 1 { 1.0 } else { 1.0 / (i as f64).log2() };
    let dcg_sum: f64 = ranks.iter().map(|&x| gain(x)).sum();
    let ideal: f64 = (1..=r).map(gain).sum();
    let dcg = dcg_sum / ideal;
    let prec: Vec<f64> = ranks
        .iter()
        .enumerate()
        .map(|(k, &x)| (k + 1) as f64 / x as f64)
        .collect();
    let ap = prec.iter().sum::<f64>() / rf;
    let mut pr = [0.0; PR_LEVELS];
    for (l, out) in pr.iter_mut().enumerate() {
        // x = recall · R = (l+1)·R/20 relevant items, split exactly into k + frac.
        let num = (l + 1) * r;
        let k = num / PR_LEVELS;
        let frac = (num % PR_LEVELS) as f64 / PR_LEVELS as f64;
        *out = if k == 0 {
            prec[0]
        } else if frac == 0.0 {
            prec[k - 1]
        } else {
            prec[k - 1] + frac * (prec[k] - prec[k - 1])
        };
    }
    QueryScore {
        row,
        nn,
        ft,
        st,
        e,
        dcg,
        ap: Some(ap),
        pr: Some(pr),
        first_hit,
    }
}

#[inline]
fn before(da: f64, ja: usize, db: f64, jb: usize) -> bool {
    da < db || (da == db && ja < jb)
}

/// Sorted 1-based ranks of the models of `class` (other than `q`) in query q's ranked
/// list, and the row of the first of them. O(N log R).
pub fn relevant_ranks(
    row: &[f64],
    q: usize,
    row_class: &[usize],
    class: usize,
) -> (Vec<usize>, Option<usize>) {
    let mut rel: Vec<(f64, usize)> = row
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != q && row_class[j] == class)
        .map(|(j, &d)| (d, j))
        .collect();
    rel.sort_unstable_by(|a, b| {
        if before(a.0, a.1, b.0, b.1) {
            std::cmp::Ordering::Less
        } else {
            std::cmp::Ordering::Greater
        }
    });
    // below[p]: non-relevant items ranked after exactly p relevant items.
    let mut below = vec![0usize; rel.len() + 1];
    for (j, &d) in row.iter().enumerate() {
        if j == q || row_class[j] == class {
            continue;
        }
        let p = rel.partition_point(|&(dr, jr)| before(dr, jr, d, j));
        below[p] += 1;
    }
    let mut ranks = Vec::with_capacity(rel.len());
    let mut others = 0;
    for (k, b) in below.iter().take(rel.len()).enumerate() {
        others += b;
        ranks.push(k + 1 + others);
    }
    (ranks, rel.first().map(|&(_, j)| j))
}

/// Scores of one query row.
pub fn score_query(d: &Dissimilarity, a: &Assignment, q: usize) -> QueryScore {
    let (ranks, first) = relevant_ranks(d.row(q), q, &a.row_class, a.row_class[q]);
    score_from_ranks(q, &ranks, d.n.saturating_sub(1), first)
}

/// The per-query scores of one matrix: one entry per query row (rows of distractor
/// classes are not queries), in row order.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodScores {
    pub queries: Vec<QueryScore>,
}

/// Score every query of a matrix (parallel over queries; the result does not depend on
/// the thread count). `d.n` must equal `a.len()`.
pub fn score_matrix(d: &Dissimilarity, a: &Assignment) -> MethodScores {
    assert_eq!(d.n, a.len(), "matrix and class assignment differ in size");
    let queries = (0..d.n)
        .into_par_iter()
        .filter(|&q| !a.distractor[a.row_class[q]])
        .map(|q| score_query(d, a, q))
        .collect();
    MethodScores { queries }
}

/// Which queries an average is over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Average {
    /// psbTable's default: queries of classes with more than 2 models.
    Psb,
    /// Every query (mAP over queries with an AP, i.e. not of one-model classes).
    AllQueries,
    /// Mean over classes of the per-class means.
    ClassMacro,
}

/// Indices into `ms.queries` of the queries an average is over (`Psb`, `AllQueries`).
pub fn query_set(ms: &MethodScores, a: &Assignment, avg: Average) -> Vec<usize> {
    let sizes = a.class_sizes();
    ms.queries
        .iter()
        .enumerate()
        .filter(|(_, s)| match avg {
            Average::Psb => sizes[a.row_class[s.row]] > 2,
            Average::AllQueries | Average::ClassMacro => true,
        })
        .map(|(i, _)| i)
        .collect()
}

/// Mean of each score over the given queries, skipping undefined (NaN) values;
/// NaN when no value is defined.
pub fn mean_scores(ms: &MethodScores, indices: &[usize]) -> [f64; 6] {
    let mut sum = [0.0; 6];
    let mut cnt = [0usize; 6];
    for &i in indices {
        for (s, v) in ms.queries[i].values().into_iter().enumerate() {
            if !v.is_nan() {
                sum[s] += v;
                cnt[s] += 1;
            }
        }
    }
    std::array::from_fn(|s| {
        if cnt[s] == 0 {
            f64::NAN
        } else {
            sum[s] / cnt[s] as f64
        }
    })
}

/// Mean PR curve over the given queries (those with a curve); None if none has one.
pub fn mean_pr(ms: &MethodScores, indices: &[usize]) -> Option<[f64; PR_LEVELS]> {
    let mut sum = [0.0; PR_LEVELS];
    let mut cnt = 0usize;
    for &i in indices {
        if let Some(pr) = &ms.queries[i].pr {
            for (s, v) in sum.iter_mut().zip(pr) {
                *s += v;
            }
            cnt += 1;
        }
    }
    (cnt > 0).then(|| sum.map(|s| s / cnt as f64))
}

/// Area under a 20-level PR curve: trapezoids between the levels, and the precision of
/// the first level held from recall 0 to 0.05.
pub fn pr_area(pr: &[f64; PR_LEVELS]) -> f64 {
    let w = 1.0 / PR_LEVELS as f64;
    let mut area = w * pr[0];
    for l in 1..PR_LEVELS {
        area += w * 0.5 * (pr[l - 1] + pr[l]);
    }
    area
}

/// The scores of one class.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassScore {
    pub class: usize,
    /// Number of models in the class.
    pub models: usize,
    /// Means over the class's queries (mAP NaN for a one-model class).
    pub scores: [f64; 6],
    /// Mean PR curve (None for a one-model class).
    pub pr: Option<[f64; PR_LEVELS]>,
    /// 1 − area under `pr` (None for a one-model class).
    pub error: Option<f64>,
}

/// Per-class scores of every non-distractor class, in class order.
pub fn per_class(ms: &MethodScores, a: &Assignment) -> Vec<ClassScore> {
    let sizes = a.class_sizes();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); a.class_names.len()];
    for (i, q) in ms.queries.iter().enumerate() {
        members[a.row_class[q.row]].push(i);
    }
    (0..a.class_names.len())
        .filter(|&c| !a.distractor[c] && sizes[c] > 0)
        .map(|c| {
            let pr = mean_pr(ms, &members[c]);
            ClassScore {
                class: c,
                models: sizes[c],
                scores: mean_scores(ms, &members[c]),
                pr,
                error: pr.map(|p| 1.0 - pr_area(&p)),
            }
        })
        .collect()
}

/// The average of each score under `avg`.
pub fn average(ms: &MethodScores, a: &Assignment, avg: Average) -> [f64; 6] {
    match avg {
        Average::Psb | Average::AllQueries => mean_scores(ms, &query_set(ms, a, avg)),
        Average::ClassMacro => {
            let classes = per_class(ms, a);
            std::array::from_fn(|s| {
                let vals: Vec<f64> = classes
                    .iter()
                    .map(|c| c.scores[s])
                    .filter(|v| !v.is_nan())
                    .collect();
                if vals.is_empty() {
                    f64::NAN
                } else {
                    vals.iter().sum::<f64>() / vals.len() as f64
                }
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assign(classes: &[usize], names: &[&str]) -> Assignment {
        Assignment::from_rows(
            names.iter().map(|s| s.to_string()).collect(),
            classes.to_vec(),
        )
        .unwrap()
    }

    /// A perfect matrix: 0 within a class, 1 across classes.
    fn perfect(classes: usize, per: usize) -> (Dissimilarity, Assignment) {
        let n = classes * per;
        let rc: Vec<usize> = (0..n).map(|i| i / per).collect();
        let v = (0..n * n)
            .map(|k| if rc[k / n] == rc[k % n] { 0.0 } else { 1.0 })
            .collect();
        let names: Vec<String> = (0..classes).map(|c| format!("c{c}")).collect();
        (
            Dissimilarity::new(n, v).unwrap(),
            Assignment::from_rows(names, rc).unwrap(),
        )
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn perfect_anchors() {
        // PRoNTo (thesis Table 6.1): 10 classes × 10 models, E = 18/41 = 0.4390.
        let (d, a) = perfect(10, 10);
        let s = average(&score_matrix(&d, &a), &a, Average::Psb);
        assert_eq!(format!("{:.4}", s[3]), "0.4390");
        assert!(close(s[3], 18.0 / 41.0));
        for k in [0, 1, 2, 4, 5] {
            assert!(close(s[k], 1.0), "{} = {}", SCORE_NAMES[k], s[k]);
        }
        // SHREC'11 (Table 5.6): 30 classes × 20 models, E = 38/51 = 0.7451.
        let (d, a) = perfect(30, 20);
        let s = average(&score_matrix(&d, &a), &a, Average::Psb);
        assert_eq!(format!("{:.4}", s[3]), "0.7451");
        assert!(close(s[3], 38.0 / 51.0));
    }

    #[test]
    fn hand_computed_query_with_ties() {
        // Query 0; classes: 0 = {0, 2, 4}, 1 = {1, 3, 5}. Row 0 distances:
        // j:  1    2    3    4    5
        //     0.5  0.5  0.1  0.9  0.5
        // Sorted with ties by lower index: 3 (0.1), 1 (0.5), 2 (0.5), 5 (0.5), 4 (0.9).
        // Relevant 2 and 4 at ranks 3 and 5; R = 2, L = 5.
        let a = assign(&[0, 1, 0, 1, 0, 1], &["a", "b"]);
        let mut v = vec![0.0; 36];
        v[..6].copy_from_slice(&[0.0, 0.5, 0.5, 0.1, 0.9, 0.5]);
        let d = Dissimilarity::new(6, v).unwrap();
        let s = score_query(&d, &a, 0);
        assert_eq!(s.first_hit, Some(2));
        assert_eq!(s.nn, 0.0);
        assert_eq!(s.ft, 0.0); // first 2: 3, 1
        assert_eq!(s.st, 0.5); // first 4: 3, 1, 2, 5
        // K = min(32, 5) = 5: h = 2, P = 2/5, R = 1, E = 2·0.4/1.4.
        assert!(close(s.e, 0.8 / 1.4));
        // DCG = (1/log2 3 + 1/log2 5) / (1 + 1/log2 2).
        assert!(close(s.dcg, (1.0 / 3f64.log2() + 1.0 / 5f64.log2()) / 2.0));
        // AP = (1/3 + 2/5)/2.
        assert!(close(s.ap.unwrap(), (1.0 / 3.0 + 0.4) / 2.0));
        let pr = s.pr.unwrap();
        // Recall 0.05..0.5 → 1/3 (flat up to 1/R = 0.5); 1.0 → 2/5;
        // 0.75 → halfway between 1/3 and 2/5.
        assert!(close(pr[0], 1.0 / 3.0) && close(pr[9], 1.0 / 3.0));
        assert!(close(pr[14], (1.0 / 3.0 + 0.4) / 2.0));
        assert!(close(pr[19], 0.4));
        // Swap the tie order: if ties were broken by higher index, 2 would come after 5.
        let (ranks, _) = relevant_ranks(d.row(0), 0, &a.row_class, 0);
        assert_eq!(ranks, vec![3, 5]);
    }

    #[test]
    fn asymmetric_matrix_uses_rows() {
        // d[0][1] small but d[1][0] large: query 0 finds 1 first, query 1 does not find 0.
        let a = assign(&[0, 0, 1], &["a", "b"]);
        let d = Dissimilarity::new(3, vec![0.0, 0.1, 0.5, 0.9, 0.0, 0.2, 0.3, 0.4, 0.0]).unwrap();
        let m = score_matrix(&d, &a);
        assert_eq!(m.queries[0].nn, 1.0);
        assert_eq!(m.queries[1].nn, 0.0);
        assert!(close(m.queries[1].ap.unwrap(), 0.5));
        // Class b is a singleton: zero scores, no AP.
        assert_eq!(m.queries[2].values()[..5], [0.0; 5]);
        assert!(m.queries[2].ap.is_none() && m.queries[2].pr.is_none());
    }

    #[test]
    fn distractors_and_averages() {
        // Classes: a = {0,1,2} (3 models), b = {3,4} (2 models), c = {5} (1), -1 = {6}.
        let a = assign(&[0, 0, 0, 1, 1, 2, 3], &["a", "b", "c", "-1"]);
        // Distractor 6 is closest to every query; otherwise within-class 0.1, else 1.
        let n = 7;
        let v = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                if i == j {
                    0.0
                } else if j == 6 {
                    0.01
                } else if a.row_class[i] == a.row_class[j] {
                    0.1
                } else {
                    1.0
                }
            })
            .collect();
        let d = Dissimilarity::new(n, v).unwrap();
        let m = score_matrix(&d, &a);
        assert_eq!(m.queries.len(), 6, "the -1 model is not a query");
        // Class a queries: relevant ranks 2, 3 (distractor first); R = 2, L = 6.
        let q0 = &m.queries[0];
        assert_eq!(q0.nn, 0.0);
        assert!(close(q0.ft, 0.5));
        assert!(close(q0.st, 1.0));
        assert!(close(q0.ap.unwrap(), (0.5 + 2.0 / 3.0) / 2.0));
        // Class b queries: relevant rank 2; R = 1: NN 0, FT 0, ST 1, AP 1/2.
        let q3 = &m.queries[3];
        assert_eq!((q3.nn, q3.ft, q3.st), (0.0, 0.0, 1.0));
        assert!(close(q3.ap.unwrap(), 0.5));
        // psbTable average: only class a (3 queries).
        let psb = average(&m, &a, Average::Psb);
        assert!(close(psb[1], 0.5) && close(psb[MAP], (0.5 + 2.0 / 3.0) / 2.0));
        // All queries: FT over 6 queries = (3·0.5 + 0 + 0 + 0)/6; mAP over 5.
        let all = average(&m, &a, Average::AllQueries);
        assert!(close(all[1], 1.5 / 6.0));
        let ap_a = (0.5 + 2.0 / 3.0) / 2.0;
        assert!(close(all[MAP], (3.0 * ap_a + 2.0 * 0.5) / 5.0));
        // Class macro: FT mean of (0.5, 0, 0); mAP mean of (ap_a, 0.5).
        let mac = average(&m, &a, Average::ClassMacro);
        assert!(close(mac[1], 0.5 / 3.0));
        assert!(close(mac[MAP], (ap_a + 0.5) / 2.0));
        let pc = per_class(&m, &a);
        assert_eq!(pc.len(), 3);
        assert_eq!(pc[2].models, 1);
        assert!(pc[2].error.is_none());
    }

    #[test]
    fn pr_area_of_perfect_is_one() {
        assert!(close(pr_area(&[1.0; PR_LEVELS]), 1.0));
        let (d, a) = perfect(3, 4);
        let m = score_matrix(&d, &a);
        assert!(
            per_class(&m, &a)
                .iter()
                .all(|c| close(c.error.unwrap(), 0.0))
        );
    }

    #[test]
    fn e_uses_min_32_and_n_minus_1() {
        // 2 classes × 3 models, perfect: K = min(32, 5) = 5, h = 2, P = 2/5, R = 1.
        let (d, a) = perfect(2, 3);
        let s = score_query(&d, &a, 0);
        assert!(close(s.e, 2.0 * 0.4 / 1.4));
    }
}
