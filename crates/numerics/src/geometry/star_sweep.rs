//! Local triangulations of a point cloud in the way of robust-laplacian's
//! `point_cloud_laplacian` (Sharp & Crane 2020, §5.7): for each point, its neighbours'
//! least-squares normal, their projection onto the tangent plane, and the triangles of a
//! Delaunay-like triangulation incident to the centre, found by an angular sweep. The
//! union of these stars is the triangle soup of the point-cloud tufted Laplacian
//! ([`crate::operator::tufted_cloud`]).
//!
//! **Normal** ([`NormalRule`]). The least-squares normal of the neighbours q₁…q_k: the
//! direction of least spread of the vectors qⱼ − c, with c the centroid of the point p
//! and its neighbours, `(p + Σ qⱼ)/(k + 1)` ([`NormalRule::Centroid`], the default). robust-
//! laplacian divides the neighbours' sum alone by k + 1, `c = Σ qⱼ/(k + 1)`
//! ([`NormalRule::RobustLaplacian`]): the vectors then carry an offset of 1/(k + 1) of the
//! neighbourhood's position, so its normals (and its operator) depend on where the cloud
//! is: a unit sphere translated by (10, 10, 10) had its first eigenvalues moved by up to 8%
//! in robust-laplacian 1.1.0. Either way the sign is that of the singular vector computed
//! as below.
//!
//! **Tangent basis.** x = normalize(t × n) with t = (1, 0, 0), or (0, 1, 0) where
//! |t · n| > 0.9; y = normalize(n × x). Neighbour j projects to (x · dⱼ, y · dⱼ),
//! dⱼ = (qⱼ − p) with its normal component removed.
//!
//! **Sweep** ([`star_sweep`]; not an exact Delaunay triangulation, and not meant to be: any
//! sane triangulation of the neighbourhood serves, Delaunay being preferred because in the
//! limit the stars cover the surface three times). With R the projected distance of the
//! farthest (last) neighbour:
//! 1. a neighbour projected within 1e-7·R of the centre is moved out to distance
//!    (1 + j/k)·1e-6·R (j its rank) along its own direction, or the direction of angle
//!    2πj/k if it has none (it coincides with the centre in the plane);
//! 2. neighbours are sorted by angle about the centre (ties by rank);
//! 3. if two consecutive neighbours in that order are more than π − 1e-5 apart, the
//!    centre is on the boundary of its neighbourhood and the sweep starts after that gap
//!    and does not close; otherwise it starts at the nearest neighbour and closes back on
//!    it. (The gap test, as robust-laplacian's, does not look at the gap between the last
//!    and the first angle, across ±π: a boundary point whose open side straddles that
//!    direction is swept as an interior point.)
//! 4. from the current start neighbour s, the following neighbours e in angular order are
//!    tried in turn: e is skipped where the directions of s and e are within 1e-5 of
//!    parallel (sine of the angle between them); otherwise the triangle (centre, s, e) is
//!    accepted if no other neighbour is inside its circumcircle by more than 1e-4·R, and the
//!    sweep continues from e. A start neighbour for which no triangle is found is passed.
//!    *Exact ties* are ours: a neighbour within 1e-12·R of the circle (co-circular points,
//!    as on a regular grid) is decided by a symbolic perturbation, as if every point were
//!    lifted off the paraboloid by an amount decreasing with its global index (simulation
//!    of simplicity): of four co-circular points, the diagonal chosen is the one not
//!    incident to the lowest index. robust-laplacian accepts such triangles (the 1e-4·R
//!    slack), so each point fans over its co-circular neighbours and a grid square is
//!    covered four times instead of three (masses 4/3 too large on a unit grid); the
//!    perturbation depends only on the points, so all stars see the same triangulation
//!    of a planar grid and cover it three times. Up to these exact ties the sweep is
//!    robust-laplacian's.
//!
//! The result is deterministic (no random jitter): ties in angle, co-circular neighbours
//! (regular grids) and near-collinear neighbours are resolved by the order above. A
//! neighbourhood whose projection is collinear through the centre (a line of points), or
//! whose farthest neighbour projects onto the centre, gives no triangle.

use super::tangent::symmetric_eigen3;
use super::vec3::{cross, dot, normalize, sub};

const PERTURB_THRESH: f64 = 1e-7;
const ANGLE_COLLINEAR_THRESH: f64 = 1e-5;
const OUTSIDE_EPS: f64 = 1e-4;
const TIE_EPS: f64 = 1e-12;

/// Which centroid the normal is fitted about (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalRule {
    /// The centroid of the point and its neighbours (translation invariant).
    #[default]
    Centroid,
    /// robust-laplacian's: the neighbours' sum divided by k + 1 (depends on the origin).
    RobustLaplacian,
}

/// The least-squares normal of `neighbours` of `centre` (module docs), unit length; NaN
/// components if the neighbourhood has no spread at all.
pub fn neighbour_normal(centre: &[f64; 3], neighbours: &[[f64; 3]], rule: NormalRule) -> [f64; 3] {
    let mut c = match rule {
        NormalRule::Centroid => *centre,
        NormalRule::RobustLaplacian => [0.0; 3],
    };
    for q in neighbours {
        for a in 0..3 {
            c[a] += q[a];
        }
    }
    let div = (neighbours.len() + 1) as f64;
    for x in &mut c {
        *x /= div;
    }
    let rows: Vec<[f64; 3]> = neighbours.iter().map(|q| sub(*q, c)).collect();
    normalize(least_singular_vector(rows))
}

/// The left singular vector of the smallest singular value of the 3 × k matrix whose
/// columns are `rows`, with the sign a one-sided-Jacobi SVD preconditioned by a
/// column-pivoted Householder QR gives it (the algorithm of Eigen's `JacobiSVD`, which
/// robust-laplacian uses: the sign decides the sweep's direction, which matters in
/// near-ties). Numeric kernel.
fn least_singular_vector(mut b: Vec<[f64; 3]>) -> [f64; 3] {
    let m = b.len();
    if m < 3 {
        // Fewer neighbours than dimensions: the null direction of their span.
        let (_, vecs) = symmetric_eigen3(scatter(&b));
        return vecs[2];
    }
    let scale = b.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    let scale = if scale == 0.0 { 1.0 } else { scale };
    b.iter_mut().flatten().for_each(|x| *x /= scale);
    let perm = pivoted_householder_r(&mut b);
    // W = Rᵀ (lower triangular), U = the column permutation.
    let mut w = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            w[j][i] = b[i][j];
        }
    }
    let mut u = [[0.0; 3]; 3];
    for (i, &p) in perm.iter().enumerate() {
        u[p][i] = 1.0;
    }
    two_sided_jacobi(&mut w, &mut u);
    let mut sv = [0.0; 3];
    for i in 0..3 {
        sv[i] = w[i][i].abs();
        if w[i][i] < 0.0 {
            (0..3).for_each(|r| u[r][i] = -u[r][i]);
        }
    }
    for i in 0..3 {
        let pos = (i..3).fold(i, |best, j| if sv[j] > sv[best] { j } else { best });
        if pos != i {
            sv.swap(i, pos);
            (0..3).for_each(|r| u[r].swap(i, pos));
        }
    }
    [u[0][2], u[1][2], u[2][2]]
}

fn scatter(rows: &[[f64; 3]]) -> [[f64; 3]; 3] {
    let mut s = [[0.0; 3]; 3];
    for d in rows {
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] += d[a] * d[b];
            }
        }
    }
    s
}

/// Householder QR with column pivoting of the m × 3 matrix `b` (rows), in place: R in
/// the upper triangle. Returns the column permutation (`perm[i]`: original column of
/// column i). Numeric kernel.
fn pivoted_householder_r(b: &mut [[f64; 3]]) -> [usize; 3] {
    let m = b.len();
    let col_norm = |b: &[[f64; 3]], j: usize, from: usize| {
        b[from..].iter().map(|r| r[j] * r[j]).sum::<f64>().sqrt()
    };
    let mut direct = [col_norm(b, 0, 0), col_norm(b, 1, 0), col_norm(b, 2, 0)];
    let mut updated = direct;
    let mut perm = [0usize, 1, 2];
    let downdate_threshold = f64::EPSILON.sqrt();
    for k in 0..3 {
        let big = (k..3).fold(
            k,
            |best, j| if updated[j] > updated[best] { j } else { best },
        );
        if big != k {
            b.iter_mut().for_each(|r| r.swap(k, big));
            updated.swap(k, big);
            direct.swap(k, big);
            perm.swap(k, big);
        }
        let c0 = b[k][k];
        let tail_sq: f64 = b[k + 1..].iter().map(|r| r[k] * r[k]).sum();
        let (tau, beta) = if tail_sq <= f64::MIN_POSITIVE {
            (0.0, c0)
        } else {
            let mut beta = (c0 * c0 + tail_sq).sqrt();
            if c0 >= 0.0 {
                beta = -beta;
            }
            b[k + 1..].iter_mut().for_each(|r| r[k] /= c0 - beta);
            ((beta - c0) / beta, beta)
        };
        b[k][k] = beta;
        if tau != 0.0 {
            for j in k + 1..3 {
                let t = b[k][j] + b[k + 1..].iter().map(|r| r[k] * r[j]).sum::<f64>();
                b[k][j] -= tau * t;
                for i in k + 1..m {
                    b[i][j] -= tau * b[i][k] * t;
                }
            }
        }
        for j in k + 1..3 {
            if updated[j] == 0.0 {
                continue;
            }
            let t = b[k][j].abs() / updated[j];
            let t = ((1.0 + t) * (1.0 - t)).max(0.0);
            let t2 = t * (updated[j] / direct[j]).powi(2);
            if t2 <= downdate_threshold {
                direct[j] = col_norm(b, j, k + 1);
                updated[j] = direct[j];
            } else {
                updated[j] *= t.sqrt();
            }
        }
    }
    perm
}

/// A plane rotation (c, s).
#[derive(Clone, Copy)]
struct Rot {
    c: f64,
    s: f64,
}

impl Rot {
    fn transpose(self) -> Rot {
        Rot {
            c: self.c,
            s: -self.s,
        }
    }
    fn then(self, o: Rot) -> Rot {
        Rot {
            c: self.c * o.c - self.s * o.s,
            s: self.c * o.s + self.s * o.c,
        }
    }
}

fn rotate_rows(w: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rot) {
    for col in 0..3 {
        let (x, y) = (w[p][col], w[q][col]);
        w[p][col] = j.c * x + j.s * y;
        w[q][col] = -j.s * x + j.c * y;
    }
}

fn rotate_cols(w: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rot) {
    for row in w.iter_mut() {
        let (x, y) = (row[p], row[q]);
        row[p] = j.c * x - j.s * y;
        row[q] = j.s * x + j.c * y;
    }
}

/// The symmetric Jacobi rotation diagonalising [[x, y], [y, z]].
fn symmetric_rotation(x: f64, y: f64, z: f64) -> Rot {
    let deno = 2.0 * y.abs();
    if deno < f64::MIN_POSITIVE {
        return Rot { c: 1.0, s: 0.0 };
    }
    let tau = (x - z) / deno;
    let w = (tau * tau + 1.0).sqrt();
    let t = if tau > 0.0 {
        1.0 / (tau + w)
    } else {
        1.0 / (tau - w)
    };
    let sign_t = if t > 0.0 { 1.0 } else { -1.0 };
    let n = 1.0 / (t * t + 1.0).sqrt();
    Rot {
        c: n,
        s: -sign_t * (y / y.abs()) * t.abs() * n,
    }
}

/// Two-sided Jacobi SVD sweeps of the 3 × 3 `w`, accumulating the left rotations in `u`.
/// Numeric kernel.
fn two_sided_jacobi(w: &mut [[f64; 3]; 3], u: &mut [[f64; 3]; 3]) {
    let precision = 2.0 * f64::EPSILON;
    let mut max_diag = (0..3).fold(0.0f64, |m, i| m.max(w[i][i].abs()));
    for _sweep in 0..100 {
        let mut finished = true;
        for p in 1..3 {
            for q in 0..p {
                let threshold = f64::MIN_POSITIVE.max(precision * max_diag);
                if !(w[p][q].abs() > threshold || w[q][p].abs() > threshold) {
                    continue;
                }
                finished = false;
                // 2 × 2 SVD: symmetrise by a first rotation, then diagonalise.
                let (a, b, c, d) = (w[p][p], w[p][q], w[q][p], w[q][q]);
                let (t, dd) = (a + d, c - b);
                let rot1 = if dd.abs() < f64::MIN_POSITIVE {
                    Rot { c: 1.0, s: 0.0 }
                } else {
                    let r = t / dd;
                    let tmp = (1.0 + r * r).sqrt();
                    Rot {
                        c: r / tmp,
                        s: 1.0 / tmp,
                    }
                };
                let m00 = rot1.c * a + rot1.s * c;
                let m01 = rot1.c * b + rot1.s * d;
                let m11 = -rot1.s * b + rot1.c * d;
                let right = symmetric_rotation(m00, m01, m11);
                let left = rot1.then(right.transpose());
                rotate_rows(w, p, q, left);
                rotate_cols(u, p, q, left.transpose());
                rotate_cols(w, p, q, right);
                max_diag = max_diag.max(w[p][p].abs().max(w[q][q].abs()));
            }
        }
        if finished {
            break;
        }
    }
}

/// Orthonormal tangent basis (x, y) of a unit normal (module docs).
pub fn tangent_basis(normal: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
    let n = normalize(*normal);
    let t = if dot([1.0, 0.0, 0.0], n).abs() > 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let x = normalize(cross(t, n));
    let y = normalize(cross(n, x));
    (x, y)
}

/// Coordinates of `neighbours` in the tangent plane at `centre` (module docs).
pub fn project_neighbours(
    centre: &[f64; 3],
    neighbours: &[[f64; 3]],
    rule: NormalRule,
) -> Vec<[f64; 2]> {
    let normal = neighbour_normal(centre, neighbours, rule);
    let (x, y) = tangent_basis(&normal);
    neighbours
        .iter()
        .map(|q| {
            let d = sub(*q, *centre);
            let h = dot(normal, d);
            let t = [
                d[0] - normal[0] * h,
                d[1] - normal[1] * h,
                d[2] - normal[2] * h,
            ];
            [dot(x, t), dot(y, t)]
        })
        .collect()
}

fn norm2d(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn unit2d(v: [f64; 2]) -> [f64; 2] {
    let r = 1.0 / (v[0] * v[0] + v[1] * v[1]).sqrt();
    [v[0] * r, v[1] * r]
}

fn cross2d(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Step 1 of the sweep: neighbours within `PERTURB_THRESH · scale` of the centre moved out.
fn push_off_centre(coords: &[[f64; 2]], scale: f64) -> Vec<[f64; 2]> {
    let k = coords.len() as f64;
    coords
        .iter()
        .enumerate()
        .map(|(j, &q)| {
            if !(norm2d(q) < scale * PERTURB_THRESH) {
                return q;
            }
            let mut dir = unit2d(q);
            if !(dir[0].is_finite() && dir[1].is_finite()) {
                let theta = (2.0 * std::f64::consts::PI * j as f64) / k;
                dir = [theta.cos(), theta.sin()];
            }
            let len = (1.0 + j as f64 / k) * scale * PERTURB_THRESH * 10.0;
            [len * dir[0], len * dir[1]]
        })
        .collect()
}

/// Steps 2–3 of the sweep: the neighbours in sweep order and whether the centre is on the
/// boundary.
fn sweep_order(pts: &[[f64; 2]]) -> (Vec<usize>, bool) {
    let k = pts.len();
    let angle: Vec<f64> = pts.iter().map(|q| q[1].atan2(q[0])).collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| angle[a].total_cmp(&angle[b]).then(a.cmp(&b)));
    let (mut largest, mut largest_end) = (-1.0f64, 0usize);
    for i in 0..k {
        let j = (i + 1) % k;
        let (ai, aj) = (angle[order[i]], angle[order[j]]);
        // The wrap-around gap is measured as robust-laplacian does (module docs, step 3).
        let gap = if i + 1 == k {
            aj - (ai + 2.0 * std::f64::consts::PI)
        } else {
            aj - ai
        };
        if gap > largest {
            largest = gap;
            largest_end = j;
        }
    }
    let boundary = largest > std::f64::consts::PI - ANGLE_COLLINEAR_THRESH;
    let first = if boundary {
        largest_end
    } else {
        let nearest = (0..k).fold(0, |best, j| {
            if norm2d(pts[j]) < norm2d(pts[best]) {
                j
            } else {
                best
            }
        });
        order.iter().position(|&j| j == nearest).unwrap_or(0)
    };
    order.rotate_left(first);
    (order, boundary)
}

/// Signed area (×2) of (a, b, c).
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether `t`, exactly on the circumcircle of `tri` (the centre and two neighbours), is
/// inside it once every point is lifted by a symbolic perturbation that decreases with
/// its global index (module docs, step 4): the lowest-index point p of the four is
/// lifted; if p is t, t is outside; otherwise t is inside iff it lies on p's side of the
/// line through the triangle's other two corners.
fn tie_inside(tri: [([f64; 2], usize); 3], t: ([f64; 2], usize)) -> bool {
    let lowest = (0..3).min_by_key(|&i| tri[i].1).unwrap_or(0);
    if t.1 < tri[lowest].1 {
        return false;
    }
    let (a, b) = (tri[(lowest + 1) % 3].0, tri[(lowest + 2) % 3].0);
    orient(a, b, tri[lowest].0) * orient(a, b, t.0) > 0.0
}

/// Whether the circumcircle of (origin, `pts[s]`, `pts[e]`) is empty of the other points
/// up to `tol`, points within `tie` of it counting by [`tie_inside`] (step 4), or `None`
/// where s and e are nearly parallel. `ids`: global indices of the centre and the points.
fn nearly_empty_circumcircle(
    pts: &[[f64; 2]],
    ids: (usize, &[usize]),
    (s, e): (usize, usize),
    (tol, tie): (f64, f64),
) -> Option<bool> {
    let (ps, pe) = (pts[s], pts[e]);
    let (ds, de) = (unit2d(ps), unit2d(pe));
    if !(cross2d(ds, de).abs() >= ANGLE_COLLINEAR_THRESH) {
        return None;
    }
    // The perpendicular bisectors of the two legs meet at the circumcentre.
    let (ms, me) = ([0.5 * ps[0], 0.5 * ps[1]], [0.5 * pe[0], 0.5 * pe[1]]);
    let rs = [-ds[1], ds[0]];
    let re = [de[1], -de[0]];
    let v1 = [ms[0] - me[0], ms[1] - me[1]];
    let v3 = [-rs[1], rs[0]];
    let t = cross2d(re, v1) / (re[0] * v3[0] + re[1] * v3[1]);
    let centre = [ms[0] + t * rs[0], ms[1] + t * rs[1]];
    let radius = norm2d(centre);
    let tri = [([0.0, 0.0], ids.0), (ps, ids.1[s]), (pe, ids.1[e])];
    for (j, q) in pts.iter().enumerate() {
        if j == s || j == e {
            continue;
        }
        let d = ((centre[0] - q[0]).powi(2) + (centre[1] - q[1]).powi(2)).sqrt();
        if !(d + tol > radius) || ((d - radius).abs() <= tie && tie_inside(tri, (*q, ids.1[j]))) {
            return Some(false);
        }
    }
    Some(true)
}

/// The triangles incident to the centre (the origin) of its projected `neighbours`, as
/// pairs (s, e) of neighbour indices: the triangle (centre, s, e). `neighbours` must be in
/// increasing distance from the centre in space (their ranks matter in step 1); `ids` are
/// the global indices of the centre and of the neighbours (for exact ties). See the module
/// docs.
pub fn star_sweep(neighbours: &[[f64; 2]], ids: (usize, &[usize])) -> Vec<(usize, usize)> {
    let k = neighbours.len();
    let Some(&last) = neighbours.last() else {
        return Vec::new();
    };
    let scale = norm2d(last);
    if !(scale.is_finite() && scale > 0.0) {
        return Vec::new();
    }
    let pts = push_off_centre(neighbours, scale);
    let (order, boundary) = sweep_order(&pts);
    let end = k + usize::from(!boundary);
    let tols = (scale * OUTSIDE_EPS, scale * TIE_EPS);
    let mut out = Vec::new();
    let mut start = 0usize;
    while start < k {
        let s = order[start];
        let found = (start + 1..end).find(|&pos| {
            nearly_empty_circumcircle(&pts, ids, (s, order[pos % k]), tols) == Some(true)
        });
        match found {
            Some(pos) => {
                out.push((s, order[pos % k]));
                start = pos;
            }
            None => start += 1,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hexagon_star_is_six_triangles() {
        // A regular hexagon around the centre (co-circular neighbours) gives the six fan
        // triangles, in angular order.
        let nb: Vec<[f64; 2]> = (0..6)
            .map(|j| {
                let a = std::f64::consts::PI / 3.0 * j as f64 + 0.1;
                [a.cos(), a.sin()]
            })
            .collect();
        let ids: Vec<usize> = (1..7).collect();
        let star = star_sweep(&nb, (0, &ids));
        assert_eq!(star.len(), 6, "{star:?}");
        for w in star.windows(2) {
            assert_eq!(w[0].1, w[1].0);
        }
        assert_eq!(star[5].1, star[0].0);
    }

    #[test]
    fn collinear_and_coincident_neighbourhoods_give_no_triangle() {
        let line: Vec<[f64; 2]> = (1..8)
            .map(|j| [if j % 2 == 0 { j as f64 } else { -(j as f64) }, 0.0])
            .collect();
        let ids: Vec<usize> = (1..9).collect();
        assert!(star_sweep(&line, (0, &ids)).is_empty());
        assert!(star_sweep(&[[0.0, 0.0]; 5], (0, &ids)).is_empty());
        assert!(star_sweep(&[], (0, &ids)).is_empty());
    }

    #[test]
    fn boundary_point_sweep_does_not_close() {
        // Neighbours on a half-disk above the centre: a boundary point, no triangle spans
        // the empty half.
        let nb: Vec<[f64; 2]> = (0..7)
            .map(|j| {
                let a = 0.3 + 0.4 * j as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        let ids: Vec<usize> = (1..8).collect();
        let star = star_sweep(&nb, (0, &ids));
        assert_eq!(star.len(), 6, "{star:?}");
        assert!(star.iter().all(|&(s, e)| cross2d(nb[s], nb[e]) > 0.0));
    }

    #[test]
    fn plane_normal_and_projection_are_isometric() {
        let centre = [0.5, -1.0, 2.0];
        let nb: Vec<[f64; 3]> = (0..12)
            .map(|j| {
                let a = j as f64;
                [0.5 + a.cos(), -1.0 + a.sin(), 2.0]
            })
            .collect();
        let n = neighbour_normal(&centre, &nb, NormalRule::Centroid);
        assert!((n[2].abs() - 1.0).abs() < 1e-14, "{n:?}");
        let uv = project_neighbours(&centre, &nb, NormalRule::Centroid);
        for (q, p) in nb.iter().zip(&uv) {
            let d = sub(*q, centre);
            assert!((norm2d(*p) - dot(d, d).sqrt()).abs() < 1e-14);
        }
        // robust-laplacian's centroid leaves an offset of the neighbourhood's mean / 13 in
        // the vectors, which tilts the normal of this plane at z = 2 (numpy's SVD: 0.9996).
        let r = neighbour_normal(&centre, &nb, NormalRule::RobustLaplacian);
        assert!(
            (r[2].abs() - 0.999_619_478_837_670_9).abs() < 1e-12,
            "{r:?}"
        );
    }
}
