//! Pose and class analysis (thesis section 6.5, Figures 6.7–6.10).
//!
//! - **Pose ranks**: within each class (not `-1`), for each model m, the sum of its
//!   dissimilarities to the other models of its class, s_m = Σ_{j ∈ class, j ≠ m} d[m][j]
//!   (row m: m as the query). The class's models are ranked 1 (smallest s_m) … P
//!   (largest), ties by lower row. Each pose accumulates the ranks of its models over all
//!   classes: a high total means the pose is hard to retrieve.
//! - **Pose confusion**: for each query, the pose of the first relevant (same-class)
//!   model in its ranked list: counts[query pose][retrieved pose].
//! - **Per-class error**: 1 − area under the class's mean PR curve
//!   ([`crate::eval::metrics::ClassScore::error`]).

use crate::eval::matrix::Dissimilarity;
use crate::eval::metrics::MethodScores;
use crate::shape::classes::Assignment;
use crate::shape::poses::Poses;

/// Per-pose accumulated ranks of one matrix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PoseRanks {
    /// `rank_sum[p]`: sum over classes of the within-class rank of pose p's models.
    pub rank_sum: Vec<u64>,
    /// `models[p]`: how many ranked models have pose p.
    pub models: Vec<u64>,
}

/// Accumulated within-class pose ranks (see the module docs).
pub fn pose_ranks(d: &Dissimilarity, a: &Assignment, poses: &Poses) -> PoseRanks {
    let np = poses.names.len();
    let mut rank_sum = vec![0u64; np];
    let mut models = vec![0u64; np];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); a.class_names.len()];
    for (r, &c) in a.row_class.iter().enumerate() {
        members[c].push(r);
    }
    for (c, rows) in members.iter().enumerate() {
        if a.distractor[c] || rows.is_empty() {
            continue;
        }
        let mut sums: Vec<(f64, usize)> = rows
            .iter()
            .map(|&m| {
                let s: f64 = rows.iter().filter(|&&j| j != m).map(|&j| d.get(m, j)).sum();
                (s, m)
            })
            .collect();
        sums.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        for (rank, &(_, m)) in sums.iter().enumerate() {
            let p = poses.row_pose[m];
            rank_sum[p] += rank as u64 + 1;
            models[p] += 1;
        }
    }
    PoseRanks { rank_sum, models }
}

/// `counts[qp][rp]`: queries of pose qp whose first same-class result has pose rp.
pub fn pose_confusion(ms: &MethodScores, poses: &Poses) -> Vec<Vec<u64>> {
    let np = poses.names.len();
    let mut counts = vec![vec![0u64; np]; np];
    for q in &ms.queries {
        if let Some(h) = q.first_hit {
            counts[poses.row_pose[q.row]][poses.row_pose[h]] += 1;
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::metrics::score_matrix;

    #[test]
    fn pose_ranks_hand_computed() {
        // One class of 3 models with poses A, B, C and one of 3 with poses A, B, C.
        // Class 0 rows 0,1,2: s_0 = 1+2 = 3, s_1 = 1+5 = 6, s_2 = 4+2 = 6 (tie → row 1 first).
        // Ranks: row0 → 1, row1 → 2, row2 → 3.
        // Class 1 rows 3,4,5: s_3 = 9, s_4 = 2, s_5 = 5 → ranks 3, 1, 2.
        let n = 6;
        let mut v = vec![10.0; n * n];
        let mut set = |i: usize, j: usize, x: f64| v[i * n + j] = x;
        set(0, 1, 1.0);
        set(0, 2, 2.0);
        set(1, 0, 1.0);
        set(1, 2, 5.0);
        set(2, 0, 4.0);
        set(2, 1, 2.0);
        set(3, 4, 4.0);
        set(3, 5, 5.0);
        set(4, 3, 1.0);
        set(4, 5, 1.0);
        set(5, 3, 2.0);
        set(5, 4, 3.0);
        for i in 0..n {
            set(i, i, 0.0);
        }
        let d = Dissimilarity::new(n, v).unwrap();
        let a =
            Assignment::from_rows(vec!["x".into(), "y".into()], vec![0, 0, 0, 1, 1, 1]).unwrap();
        let poses = Poses::from_labels(&["A", "B", "C", "A", "B", "C"]);
        let r = pose_ranks(&d, &a, &poses);
        assert_eq!(r.rank_sum, vec![1 + 3, 2 + 1, 3 + 2]);
        assert_eq!(r.models, vec![2, 2, 2]);
        // First hits: 0→1 (A→B), 1→0 (B→A), 2→1 (C→B), 3→4 (A→B), 4→3 (B→A) (tie with 5
        // at 1.0: lower row), 5→3 (C→A).
        let c = pose_confusion(&score_matrix(&d, &a), &poses);
        assert_eq!(c, vec![vec![0, 2, 0], vec![2, 0, 0], vec![1, 1, 0]]);
    }
}
