//! The tufted Laplacian of a point cloud (Sharp & Crane 2020, "A Laplacian for
//! Nonmanifold Triangle Meshes", §5.7), as robust-laplacian's `point_cloud_laplacian`
//! builds it:
//!
//! 1. for every point, its `n_neighbors` nearest neighbours (ties by index), their
//!    least-squares normal (about the centroid of the point and its neighbours by default;
//!    `normal = NormalRule::RobustLaplacian` uses robust-laplacian's origin-dependent
//!    centroid and then reproduces its operator to rounding), their tangent-plane
//!    projection and the triangles incident to the point of a local
//!    Delaunay-like triangulation ([`crate::geometry::star_sweep`]);
//! 2. the union of these stars, a triangle soup in which a triangle appears up to three
//!    times (once per corner whose star holds it);
//! 3. the tufted Laplacian of that soup ([`crate::operator::intrinsic`]: tufted cover,
//!    mollified by `mollify_factor` × the soup's mean edge length, flipped to intrinsic
//!    Delaunay, cotangent stiffness and lumped mass halved back), with W and M divided by
//!    3 for the threefold count.
//!
//! Every edge weight is ≥ 0 (W is an M-matrix), so W is symmetric positive semi-definite;
//! M is diagonal and positive. There is one row per input point, in input order.
//!
//! **Degenerate input** is handled deterministically, without jitter:
//! * *Coincident points* (equal coordinates) are merged before anything else: the operator
//!   is built on the distinct positions, and the m copies of a position share its row
//!   (each gets 1/m of its mass, and W's entries are spread as `Aᵀ W A`, A the averaging
//!   of the copies) plus a coupling between the copies (a complete graph) whose modes, the
//!   differences between copies, have the eigenvalue `spectrum_cap`. The functions equal
//!   on all copies of each position carry exactly the spectrum of the distinct cloud.
//! * *Nearly coincident points* are pushed off the centre in the local triangulation
//!   (star_sweep step 1); their nearly degenerate triangles in space are made valid by the
//!   mollification.
//! * *Co-circular projected neighbours* (exact ties of the local Delaunay test, e.g. a
//!   regular grid) are decided by a symbolic perturbation by global index, the same in every
//!   star, so that the stars of a planar grid agree and cover it three times
//!   ([`crate::geometry::star_sweep`], step 4; robust-laplacian covers it four times).
//!   *Collinear projected neighbours* and ties in angle are resolved by the sweep's order
//!   (angle, then rank).
//! * *Points in no triangle* (a neighbourhood projected onto a line, e.g. a line segment
//!   of points, or one whose farthest neighbour projects onto the point) get an isolated
//!   row: mass = the smallest mass of the other points, W_ii = `spectrum_cap` × that
//!   mass, so their eigenvalue is `spectrum_cap`. robust-laplacian gives such rows
//!   W_ii = 1 and 1e-3 of the smallest mass instead, and fails ("unreferenced vertex")
//!   where no point has a triangle.
//! * `spectrum_cap` = 2 · max_i W_ii / M_ii over the points with triangles, Gershgorin's
//!   bound on the distinct cloud's eigenvalues: the extra modes sit at (or above) the top
//!   of the spectrum, so the smallest eigenpairs are those of the distinct, triangulated
//!   points.
//! * Fewer distinct points than `n_neighbors + 1`: the neighbourhoods are all the other
//!   points (robust-laplacian refuses such clouds). A cloud with no triangle at all (all
//!   points collinear, or fewer than 3 distinct) is refused with
//!   [`CloudOperatorError::NoTriangles`].
//!
//! Stars are computed in parallel and collected in point order; everything after is
//! sequential, so the result does not depend on the number of threads.

use super::cloud::CloudOperatorError;
use super::intrinsic::{IntrinsicMesh, IntrinsicReport};
use super::lbo::{LboOptions, MassKind, assemble_intrinsic, assert_finite};
use crate::geometry::knn::{KnnError, check_finite, k_nearest};
use crate::geometry::star_sweep::{NormalRule, project_neighbours, star_sweep};
use crate::operator::LaplaceOperator;
use faer::sparse::{SparseColMat, Triplet};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// robust-laplacian's default neighbourhood size.
pub const DEFAULT_NEIGHBOURS: usize = 30;

/// Parameters of [`tufted_cloud`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuftedCloudParams {
    /// Neighbours of each point's local triangulation (robust-laplacian's default 30).
    pub n_neighbors: usize,
    /// Mollification margin, a fraction of the soup's mean edge length (1e-5, as
    /// robust-laplacian's default); 0 disables it.
    pub mollify_factor: f64,
    /// The local normals' centroid ([`NormalRule`]; default the translation-invariant one,
    /// `robust-laplacian` reproduces that library's operator).
    pub normal: NormalRule,
}

impl Default for TuftedCloudParams {
    fn default() -> Self {
        TuftedCloudParams {
            n_neighbors: DEFAULT_NEIGHBOURS,
            mollify_factor: LboOptions::default().mollify_factor,
            normal: NormalRule::default(),
        }
    }
}

/// What [`tufted_cloud`] found and did.
#[derive(Debug, Clone, PartialEq)]
pub struct TuftedCloudReport {
    /// Input points (rows of the operator).
    pub points: usize,
    /// Distinct positions among them (the operator is built on these).
    pub distinct_points: usize,
    /// Neighbours per point actually used (`n_neighbors`, or fewer on a small cloud).
    pub neighbours: usize,
    /// Triangles of the soup (with their repetitions).
    pub triangles: usize,
    /// Input points in no triangle (isolated rows at `spectrum_cap`), ascending.
    pub unreferenced: Vec<usize>,
    /// The eigenvalue given to the isolated rows and to the differences between coincident
    /// points (module docs).
    pub spectrum_cap: f64,
    /// Flips and mollification of the tufted cover.
    pub intrinsic: IntrinsicReport,
}

/// The distinct positions of a cloud and, for every input point, its position's index.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedCloud {
    /// Distinct positions, in the order of their first occurrence.
    pub distinct: Vec<[f64; 3]>,
    /// `of_point[i]`: index in `distinct` of input point i.
    pub of_point: Vec<usize>,
    /// Number of input points at each distinct position.
    pub copies: Vec<usize>,
}

/// Merge points with equal coordinates (−0.0 equals 0.0). Deterministic: the distinct
/// positions keep the order of their first occurrence.
pub fn merge_coincident(points: &[[f64; 3]]) -> MergedCloud {
    let key = |i: usize| points[i].map(|x| x + 0.0);
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        let (p, q) = (key(a), key(b));
        (p[0].total_cmp(&q[0]))
            .then(p[1].total_cmp(&q[1]))
            .then(p[2].total_cmp(&q[2]))
            .then(a.cmp(&b))
    });
    // The first input index of each point's group.
    let mut first = vec![0usize; points.len()];
    for (pos, &i) in order.iter().enumerate() {
        let same = pos > 0 && key(order[pos - 1]) == key(i);
        first[i] = if same { first[order[pos - 1]] } else { i };
    }
    let mut index = vec![usize::MAX; points.len()];
    let mut merged = MergedCloud {
        distinct: Vec::new(),
        of_point: Vec::with_capacity(points.len()),
        copies: Vec::new(),
    };
    for i in 0..points.len() {
        let f = first[i];
        if index[f] == usize::MAX {
            index[f] = merged.distinct.len();
            merged.distinct.push(points[f]);
            merged.copies.push(0);
        }
        merged.of_point.push(index[f]);
        merged.copies[index[f]] += 1;
    }
    merged
}

fn check_params(params: &TuftedCloudParams) -> Result<(), CloudOperatorError> {
    if params.n_neighbors < 2 {
        return Err(CloudOperatorError::InvalidParameter {
            name: "n_neighbors",
            value: params.n_neighbors as f64,
            expected: ">= 2",
        });
    }
    let m = params.mollify_factor;
    if !(m.is_finite() && m >= 0.0) {
        return Err(CloudOperatorError::InvalidParameter {
            name: "mollify_factor",
            value: m,
            expected: "finite and >= 0",
        });
    }
    Ok(())
}

/// The triangle soup of the points' local stars (`points` distinct, k ≥ 1 neighbours).
pub fn star_soup(
    points: &[[f64; 3]],
    k: usize,
    rule: NormalRule,
) -> Result<Vec<[usize; 3]>, KnnError> {
    let directed = k_nearest(points, k)?;
    let stars: Vec<Vec<[usize; 3]>> = directed
        .par_iter()
        .enumerate()
        .map(|(i, row)| {
            let nb: Vec<[f64; 3]> = row.iter().map(|&(j, _)| points[j]).collect();
            let coords = project_neighbours(&points[i], &nb, rule);
            let ids: Vec<usize> = row.iter().map(|&(j, _)| j).collect();
            star_sweep(&coords, (i, &ids))
                .into_iter()
                .map(|(s, e)| [i, row[s].0, row[e].0])
                .collect()
        })
        .collect();
    Ok(stars.concat())
}

/// The tufted Laplacian of a soup on `points`, divided by 3 (module docs, step 3).
fn soup_operator(
    points: &[[f64; 3]],
    soup: &[[usize; 3]],
    mollify_factor: f64,
) -> Result<(LaplaceOperator, IntrinsicReport), CloudOperatorError> {
    let eps = IntrinsicMesh::from_mesh(points, soup).mollify(mollify_factor);
    let mut cover = IntrinsicMesh::tufted_cover(points, soup);
    cover.lengthen(eps);
    let opts = LboOptions {
        mass: MassKind::Barycentric,
        mollify_factor: 0.0,
        ..LboOptions::default()
    };
    let asm = assemble_intrinsic(points.len(), cover, &opts)?;
    let mut report = asm.intrinsic.unwrap_or_default();
    report.mollify_epsilon = eps;
    let mut op = asm.operator;
    op.mass.iter_mut().for_each(|m| *m /= 3.0);
    op.stiffness.val_mut().iter_mut().for_each(|x| *x /= 3.0);
    Ok((op, report))
}

/// Gershgorin's bound 2 · max W_ii / M_ii over the rows with mass, and the smallest such
/// mass; `None` if no row has mass.
fn spectrum_cap(op: &LaplaceOperator) -> Option<(f64, f64)> {
    let w = op.stiffness.as_ref();
    let mut cap = 0.0f64;
    let mut floor = f64::INFINITY;
    for (j, &m) in op.mass.iter().enumerate() {
        if !(m > 0.0) {
            continue;
        }
        let rows = w.symbolic().row_idx_of_col_raw(j);
        let d = rows
            .iter()
            .zip(w.val_of_col(j))
            .find(|(i, _)| **i == j)
            .map_or(0.0, |(_, x)| *x);
        cap = cap.max(2.0 * d / m);
        floor = floor.min(m);
    }
    (floor.is_finite() && cap > 0.0).then_some((cap, floor))
}

/// The operator on the input points from the one on the distinct positions (module docs:
/// isolated rows and coincident copies).
fn expand(
    op: &LaplaceOperator,
    merged: &MergedCloud,
    cap: f64,
    floor: f64,
) -> Result<LaplaceOperator, CloudOperatorError> {
    let n = merged.of_point.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); merged.distinct.len()];
    for (i, &u) in merged.of_point.iter().enumerate() {
        members[u].push(i);
    }
    let isolated = |u: usize| !(op.mass[u] > 0.0);
    let mass_of = |u: usize| if isolated(u) { floor } else { op.mass[u] };
    let mut triplets: Vec<Triplet<usize, usize, f64>> = Vec::new();
    let w = op.stiffness.as_ref();
    for v in 0..merged.distinct.len() {
        let rows = w.symbolic().row_idx_of_col_raw(v);
        for (&u, &x) in rows.iter().zip(w.val_of_col(v)) {
            let share = x / (members[u].len() * members[v].len()) as f64;
            for &i in &members[u] {
                triplets.extend(members[v].iter().map(|&j| Triplet::new(i, j, share)));
            }
        }
    }
    let mut mass = vec![0.0; n];
    for (u, group) in members.iter().enumerate() {
        let g = group.len() as f64;
        let m = mass_of(u);
        group.iter().for_each(|&i| mass[i] = m / g);
        if isolated(u) {
            let d = cap * m / g;
            triplets.extend(group.iter().map(|&i| Triplet::new(i, i, d)));
        }
        if group.len() > 1 {
            let c = cap * m / (g * g);
            for &i in group {
                triplets.push(Triplet::new(i, i, c * (g - 1.0)));
                triplets.extend(
                    group
                        .iter()
                        .filter(|&&j| j != i)
                        .map(|&j| Triplet::new(i, j, -c)),
                );
            }
        }
    }
    let stiffness = SparseColMat::try_new_from_triplets(n, n, &triplets).map_err(|e| {
        CloudOperatorError::Operator(super::lbo::OperatorError::Assembly(format!("{e:?}")))
    })?;
    Ok(LaplaceOperator { stiffness, mass })
}

/// The tufted Laplacian of a point cloud (module docs): W, M with one row per point.
pub fn tufted_cloud(
    points: &[[f64; 3]],
    params: &TuftedCloudParams,
) -> Result<(LaplaceOperator, TuftedCloudReport), CloudOperatorError> {
    check_params(params)?;
    if points.is_empty() {
        return Err(KnnError::Empty.into());
    }
    check_finite(points)?;
    let merged = merge_coincident(points);
    let distinct = merged.distinct.len();
    let no_triangles = CloudOperatorError::NoTriangles {
        points: points.len(),
        distinct,
    };
    let k = params.n_neighbors.min(distinct.saturating_sub(1));
    if k < 2 {
        return Err(no_triangles);
    }
    let soup = star_soup(&merged.distinct, k, params.normal)?;
    if soup.is_empty() {
        return Err(no_triangles);
    }
    let (op, intrinsic) = soup_operator(&merged.distinct, &soup, params.mollify_factor)?;
    let (cap, floor) = spectrum_cap(&op).ok_or(no_triangles)?;
    let unreferenced: Vec<usize> = (0..points.len())
        .filter(|&i| !(op.mass[merged.of_point[i]] > 0.0))
        .collect();
    let simple = unreferenced.is_empty() && distinct == points.len();
    let op = if simple {
        op
    } else {
        expand(&op, &merged, cap, floor)?
    };
    assert_finite(&op)?;
    let report = TuftedCloudReport {
        points: points.len(),
        distinct_points: distinct,
        neighbours: k,
        triangles: soup.len(),
        unreferenced,
        spectrum_cap: cap,
        intrinsic,
    };
    Ok((op, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_keeps_first_occurrence_order() {
        let p = [
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [-0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
        ];
        let m = merge_coincident(&p);
        assert_eq!(
            m.distinct,
            vec![[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
        );
        assert_eq!(m.of_point, vec![0, 1, 0, 1, 2]);
        assert_eq!(m.copies, vec![2, 2, 1]);
    }

    #[test]
    fn collinear_cloud_is_refused() {
        let line: Vec<[f64; 3]> = (0..50).map(|i| [i as f64, 0.0, 0.0]).collect();
        assert!(matches!(
            tufted_cloud(&line, &TuftedCloudParams::default()),
            Err(CloudOperatorError::NoTriangles { points: 50, .. })
        ));
        assert!(matches!(
            tufted_cloud(&[[0.0; 3]; 3], &TuftedCloudParams::default()),
            Err(CloudOperatorError::NoTriangles { distinct: 1, .. })
        ));
    }
}
