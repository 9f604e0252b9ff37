//! Symmetrised k-nearest-neighbour graph of a point cloud (thesis §7.2): edge (i, j)
//! if j is among the k nearest neighbours of i or i among those of j.
//!
//! Neighbour queries use a kd-tree ([`kiddo`]); ties in distance are broken by the
//! smaller point index, so the graph depends only on the points and k.
//!
//! **Degenerate input** gives typed errors instead of NaN downstream: an empty cloud,
//! a non-finite coordinate ([`KnnError::NonFinite`]), k = 0, fewer than k + 1 points
//! ([`KnnError::TooFewPoints`]), and two points at the same position
//! ([`KnnError::DuplicatePoint`]: operators that divide by edge lengths, such as
//! MFLO, are undefined there; remove duplicates first).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::num::NonZeroUsize;

/// Default neighbourhood size k (thesis §7.2).
pub const DEFAULT_K: usize = 15;

/// Errors building a kNN graph.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KnnError {
    #[error("the point cloud is empty")]
    Empty,
    #[error("point {index} has a non-finite coordinate {value} (axis {axis})")]
    NonFinite {
        index: usize,
        axis: usize,
        value: f64,
    },
    #[error("k must be at least 1")]
    ZeroK,
    #[error("a {k}-nearest-neighbour graph needs at least {} points, the cloud has {n}", k + 1)]
    TooFewPoints { n: usize, k: usize },
    #[error("points {first} and {second} coincide; remove duplicate points first")]
    DuplicatePoint { first: usize, second: usize },
    #[error("kd-tree construction failed: {0}")]
    Tree(String),
}

/// A symmetric graph on the points: `neighbours[i]` lists `(j, l_ij)` with j ≠ i,
/// sorted by j, l_ij = ‖x_i − x_j‖ > 0; j ∈ neighbours\[i\] ⇔ i ∈ neighbours\[j\].
#[derive(Debug, Clone, PartialEq)]
pub struct KnnGraph {
    pub k: usize,
    pub neighbours: Vec<Vec<(usize, f64)>>,
}

impl KnnGraph {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.neighbours.len()
    }

    /// True if the graph has no points.
    pub fn is_empty(&self) -> bool {
        self.neighbours.is_empty()
    }

    /// Number of undirected edges.
    pub fn edges(&self) -> usize {
        self.neighbours.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// Mean squared edge length over the undirected edges.
    pub fn mean_squared_length(&self) -> f64 {
        let mut sum = 0.0;
        let mut count = 0usize;
        for (i, row) in self.neighbours.iter().enumerate() {
            for &(j, l) in row {
                if j > i {
                    sum += l * l;
                    count += 1;
                }
            }
        }
        if count == 0 { 0.0 } else { sum / count as f64 }
    }
}

/// Check that every coordinate is finite.
pub fn check_finite(points: &[[f64; 3]]) -> Result<(), KnnError> {
    for (index, p) in points.iter().enumerate() {
        for (axis, &value) in p.iter().enumerate() {
            if !value.is_finite() {
                return Err(KnnError::NonFinite { index, axis, value });
            }
        }
    }
    Ok(())
}

/// A kd-tree over finite points (items are the point indices).
pub(crate) fn build_tree(points: &[[f64; 3]]) -> Result<ImmutableKdTree<f64, 3>, KnnError> {
    ImmutableKdTree::new_from_slice(points).map_err(|e| KnnError::Tree(format!("{e:?}")))
}

/// The directed k nearest neighbours of every point (excluding itself), each list
/// sorted by (distance, index). Errors on coincident points.
pub fn k_nearest(points: &[[f64; 3]], k: usize) -> Result<Vec<Vec<(usize, f64)>>, KnnError> {
    let n = points.len();
    if n == 0 {
        return Err(KnnError::Empty);
    }
    check_finite(points)?;
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    if n < k + 1 {
        return Err(KnnError::TooFewPoints { n, k });
    }
    let tree = build_tree(points)?;
    // Ask for a few extra to break distance ties deterministically by index.
    let want = (k + 1).min(n);
    let qty = NonZeroUsize::new(want).ok_or(KnnError::ZeroK)?;
    // Points in parallel; the first error in point order is reported, so the result does
    // not depend on the schedule.
    let rows: Vec<Result<Vec<(usize, f64)>, KnnError>> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let found = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f64>>(qty)
                .execute();
            let mut row: Vec<(usize, f64)> = Vec::with_capacity(want);
            for r in found {
                let j = r.item as usize;
                if j == i {
                    continue;
                }
                if r.distance == 0.0 {
                    return Err(KnnError::DuplicatePoint {
                        first: i.min(j),
                        second: i.max(j),
                    });
                }
                row.push((j, r.distance));
            }
            row.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            row.truncate(k);
            for e in &mut row {
                e.1 = e.1.sqrt();
            }
            Ok(row)
        })
        .collect();
    rows.into_iter().collect()
}

/// The symmetrised kNN graph (thesis §7.2).
pub fn knn_graph(points: &[[f64; 3]], k: usize) -> Result<KnnGraph, KnnError> {
    let directed = k_nearest(points, k)?;
    Ok(symmetrise(&directed, k))
}

/// The symmetrised graph of directed neighbour lists (as returned by [`k_nearest`]).
pub fn symmetrise(directed: &[Vec<(usize, f64)>], k: usize) -> KnnGraph {
    let n = directed.len();
    // Sized up front: every directed edge lands in two rows.
    let mut size = vec![0usize; n];
    for (i, row) in directed.iter().enumerate() {
        size[i] += row.len();
        for &(j, _) in row {
            size[j] += 1;
        }
    }
    let mut neighbours: Vec<Vec<(usize, f64)>> =
        size.iter().map(|&s| Vec::with_capacity(s)).collect();
    for (i, row) in directed.iter().enumerate() {
        for &(j, l) in row {
            neighbours[i].push((j, l));
            neighbours[j].push((i, l));
        }
    }
    neighbours.par_iter_mut().for_each(|row| {
        row.sort_by_key(|e| e.0);
        row.dedup_by_key(|e| e.0);
    });
    KnnGraph { k, neighbours }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize) -> Vec<[f64; 3]> {
        (0..n).map(|i| [i as f64, 0.0, 0.0]).collect()
    }

    #[test]
    fn line_k1_is_path_graph() {
        // On equally spaced points with k = 1 ties go to the smaller index:
        // 0→1, 1→0, 2→1, 3→2, 4→3; symmetrised: the path 0-1-2-3-4.
        let g = knn_graph(&line(5), 1).unwrap();
        let adj: Vec<Vec<usize>> = g
            .neighbours
            .iter()
            .map(|r| r.iter().map(|e| e.0).collect())
            .collect();
        assert_eq!(
            adj,
            vec![vec![1], vec![0, 2], vec![1, 3], vec![2, 4], vec![3]]
        );
        assert_eq!(g.edges(), 4);
        assert!(
            g.neighbours
                .iter()
                .flatten()
                .all(|e| (e.1 - 1.0).abs() < 1e-15)
        );
    }

    #[test]
    fn symmetrisation_adds_reverse_edges() {
        // Points 0,1 close, 2 far: k = 1 gives 0-1 and 2→1 so 1 gets two neighbours.
        let pts = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 0.0, 0.0]];
        let g = knn_graph(&pts, 1).unwrap();
        assert_eq!(g.neighbours[1], vec![(0, 1.0), (2, 4.0)]);
        assert_eq!(g.neighbours[2], vec![(1, 4.0)]);
        for (i, row) in g.neighbours.iter().enumerate() {
            for &(j, l) in row {
                assert!(g.neighbours[j].iter().any(|&(m, l2)| m == i && l2 == l));
            }
        }
    }

    #[test]
    fn knn_matches_brute_force() {
        let mut rng = crate::rng::Rng::seed_from(3);
        let pts: Vec<[f64; 3]> = (0..300)
            .map(|_| [rng.uniform(), rng.uniform(), rng.uniform()])
            .collect();
        let k = 7;
        let got = k_nearest(&pts, k).unwrap();
        for (i, p) in pts.iter().enumerate() {
            let mut d: Vec<(usize, f64)> = pts
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(j, q)| {
                    let s: f64 = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum();
                    (j, s.sqrt())
                })
                .collect();
            d.sort_by(|a, b| a.1.total_cmp(&b.1));
            let want: Vec<usize> = d[..k].iter().map(|e| e.0).collect();
            let have: Vec<usize> = got[i].iter().map(|e| e.0).collect();
            assert_eq!(have, want, "point {i}");
        }
    }

    #[test]
    fn degenerate_inputs_are_typed_errors() {
        assert_eq!(knn_graph(&[], 3), Err(KnnError::Empty));
        assert_eq!(knn_graph(&line(3), 0), Err(KnnError::ZeroK));
        assert_eq!(
            knn_graph(&line(3), 3),
            Err(KnnError::TooFewPoints { n: 3, k: 3 })
        );
        let mut p = line(5);
        p[2][1] = f64::NAN;
        assert!(matches!(
            knn_graph(&p, 2),
            Err(KnnError::NonFinite {
                index: 2,
                axis: 1,
                ..
            })
        ));
        let mut p = line(5);
        p[4] = p[1];
        assert_eq!(
            knn_graph(&p, 2),
            Err(KnnError::DuplicatePoint {
                first: 1,
                second: 4
            })
        );
    }
}
