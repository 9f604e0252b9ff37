//! Local tangent-plane geometry of a point cloud: the PCA frame of a neighbourhood,
//! the Voronoi cell of a point among its projected neighbours, and the Delaunay
//! triangles incident to it (for the point-cloud operators PCDLaplace and PB-MHT and
//! the point-cloud curvature).
//!
//! **Local Delaunay by its dual.** The operators only need the Delaunay triangles
//! *incident to the centre point* p of a small planar point set (p at the origin and
//! its projected neighbours q_j). These are dual to the vertices of p's Voronoi cell:
//! the cell is the intersection of the half-planes {x : x·q_j ≤ |q_j|²/2}, and a cell
//! vertex where the bisectors of q_a and q_b meet is the circumcentre of the Delaunay
//! triangle (p, q_a, q_b). We clip a large square (half-size 10⁸·R, R the largest
//! neighbour distance, standing in for the unbounded plane) by each half-plane with
//! Sutherland–Hodgman, labelling every polygon edge with the neighbour whose
//! bisector carries it; consecutive neighbour-labelled edges give the incident
//! triangles. The clip is exact up to rounding and needs no predicates beyond one
//! sign test per vertex, so it is robust to the degenerate input of real clouds:
//! * duplicate projected neighbours give the same half-plane twice (the second clip
//!   changes nothing);
//! * a neighbour whose projection falls on p (distance ≤ 10⁻¹²·R) has no bisector and
//!   is skipped;
//! * co-circular neighbours (regular grids, icosahedra) meet at one Voronoi vertex;
//!   the edges of length zero between them still carry their labels, or vanish in
//!   rounding: either way the incident triangles are those of *a* valid Delaunay
//!   triangulation (a fan from p over the co-circular polygon);
//! * collinear neighbourhoods have no incident triangle (the callers detect them
//!   earlier by the PCA frame's rank and report the point index).
//!
//! A boundary point of the cloud (p on the convex hull of its neighbours) has an
//! unbounded cell; its incident triangles are those whose circumcentres lie in the
//! 10⁸·R square (a hull triangle with a farther circumcentre has a relative area
//! below ~10⁻⁸ and is missed).

use super::vec3::{cross, dot, sub};

/// A local orthonormal frame at a point: `u`, `v` span the tangent plane, `normal`
/// is the direction of least variance of the neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    pub origin: [f64; 3],
    pub u: [f64; 3],
    pub v: [f64; 3],
    pub normal: [f64; 3],
    /// Eigenvalues of the neighbourhood's covariance along u, v, normal
    /// (descending).
    pub variances: [f64; 3],
}

impl LocalFrame {
    /// Coordinates of `q` in the frame: (u, v, height along the normal).
    pub fn local(&self, q: &[f64; 3]) -> [f64; 3] {
        let d = sub(*q, self.origin);
        [dot(d, self.u), dot(d, self.v), dot(d, self.normal)]
    }

    /// The projection of `q` onto the tangent plane, in (u, v) coordinates.
    pub fn project(&self, q: &[f64; 3]) -> [f64; 2] {
        let l = self.local(q);
        [l[0], l[1]]
    }

    /// True if the neighbourhood is (numerically) collinear or a single point: the
    /// second variance is at most `1e-10` times the first.
    pub fn is_degenerate(&self) -> bool {
        !(self.variances[1] > 1e-10 * self.variances[0]) || !(self.variances[0] > 0.0)
    }
}

/// Eigen-decomposition of a symmetric 3 × 3 matrix by cyclic Jacobi rotations:
/// eigenvalues descending and the eigenvectors as the columns' rows (`vecs[i]` is the
/// unit eigenvector of `vals[i]`).
pub fn symmetric_eigen3(m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..64 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2) + off;
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J with J the rotation in the (p, q) plane.
            for k in 0..3 {
                let akp = a[k][p];
                let akq = a[k][q];
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let apk = a[p][k];
                let aqk = a[q][k];
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let vals = [
        a[order[0]][order[0]],
        a[order[1]][order[1]],
        a[order[2]][order[2]],
    ];
    let vecs = [
        [v[0][order[0]], v[1][order[0]], v[2][order[0]]],
        [v[0][order[1]], v[1][order[1]], v[2][order[1]]],
        [v[0][order[2]], v[1][order[2]], v[2][order[2]]],
    ];
    (vals, vecs)
}

/// The PCA frame of `centre` and its `neighbours` (local PCA, Belkin et al. 2009
/// §4): the covariance of the k + 1 points about their centroid; u, v along the two
/// largest variances, `normal = u × v` (right-handed; its sign is arbitrary, see
/// [`crate::geometry::cloud_curvature`] for orientation). The frame's origin is
/// `centre` itself.
pub fn pca_frame(centre: &[f64; 3], neighbours: &[[f64; 3]]) -> LocalFrame {
    let n = (neighbours.len() + 1) as f64;
    let mut c = *centre;
    for q in neighbours {
        for a in 0..3 {
            c[a] += q[a];
        }
    }
    for x in &mut c {
        *x /= n;
    }
    let mut cov = [[0.0; 3]; 3];
    for q in std::iter::once(centre).chain(neighbours.iter()) {
        let d = [q[0] - c[0], q[1] - c[1], q[2] - c[2]];
        for a in 0..3 {
            for b in 0..3 {
                cov[a][b] += d[a] * d[b];
            }
        }
    }
    for row in &mut cov {
        for x in row.iter_mut() {
            *x /= n;
        }
    }
    let (vals, vecs) = symmetric_eigen3(cov);
    let u = vecs[0];
    let v = vecs[1];
    let normal = cross(u, v);
    LocalFrame {
        origin: *centre,
        u,
        v,
        normal,
        variances: vals,
    }
}

/// Edge label of a clipped cell: the neighbour whose bisector carries it, or the
/// initial clip polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellEdge {
    Neighbour(usize),
    Clip,
}

/// A convex polygon, counter-clockwise; `vertices[i]` starts the edge labelled
/// `edges[i]` (to `vertices[i + 1]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub vertices: Vec<[f64; 2]>,
    pub edges: Vec<CellEdge>,
}

impl Cell {
    /// Area by the shoelace formula.
    pub fn area(&self) -> f64 {
        let m = self.vertices.len();
        let mut s = 0.0;
        for i in 0..m {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % m];
            s += a[0] * b[1] - a[1] * b[0];
        }
        0.5 * s
    }
}

/// Clip a convex polygon by {x : a·x ≤ b}, the new edge labelled `label`.
fn clip(cell: &Cell, a: [f64; 2], b: f64, label: CellEdge) -> Cell {
    let m = cell.vertices.len();
    let mut out = Cell {
        vertices: Vec::with_capacity(m + 1),
        edges: Vec::with_capacity(m + 1),
    };
    if m == 0 {
        return out;
    }
    let s: Vec<f64> = cell
        .vertices
        .iter()
        .map(|x| a[0] * x[0] + a[1] * x[1] - b)
        .collect();
    for i in 0..m {
        let j = (i + 1) % m;
        let (x, y) = (cell.vertices[i], cell.vertices[j]);
        let (si, sj) = (s[i], s[j]);
        if si <= 0.0 {
            out.vertices.push(x);
            out.edges.push(cell.edges[i]);
            if sj > 0.0 {
                let t = si / (si - sj);
                out.vertices
                    .push([x[0] + t * (y[0] - x[0]), x[1] + t * (y[1] - x[1])]);
                out.edges.push(label);
            }
        } else if sj <= 0.0 {
            let t = si / (si - sj);
            out.vertices
                .push([x[0] + t * (y[0] - x[0]), x[1] + t * (y[1] - x[1])]);
            out.edges.push(cell.edges[i]);
        }
    }
    out
}

/// Largest distance from the origin among `points`.
fn radius(points: &[[f64; 2]]) -> f64 {
    points
        .iter()
        .map(|q| (q[0] * q[0] + q[1] * q[1]).sqrt())
        .fold(0.0, f64::max)
}

/// The Voronoi cell of the origin among `neighbours` (planar), intersected with
/// `initial` (a convex counter-clockwise polygon containing the origin).
fn voronoi_cell_in(neighbours: &[[f64; 2]], initial: Cell) -> Cell {
    let r = radius(neighbours);
    let mut cell = initial;
    for (j, q) in neighbours.iter().enumerate() {
        let l2 = q[0] * q[0] + q[1] * q[1];
        if !(l2.sqrt() > 1e-12 * r) {
            continue;
        }
        cell = clip(&cell, *q, 0.5 * l2, CellEdge::Neighbour(j));
    }
    cell
}

/// The Voronoi cell of the origin among `neighbours`, clipped to the regular
/// `sides`-gon circumscribing the disk of `clip_radius` (for the PB-MHT cell areas).
pub fn voronoi_cell(neighbours: &[[f64; 2]], clip_radius: f64, sides: usize) -> Cell {
    let sides = sides.max(3);
    // Circumscribed polygon: vertex radius clip_radius / cos(π/sides).
    let rv = clip_radius / (std::f64::consts::PI / sides as f64).cos();
    let vertices: Vec<[f64; 2]> = (0..sides)
        .map(|i| {
            let a = std::f64::consts::TAU * (i as f64 + 0.5) / sides as f64;
            [rv * a.cos(), rv * a.sin()]
        })
        .collect();
    let initial = Cell {
        edges: vec![CellEdge::Clip; vertices.len()],
        vertices,
    };
    voronoi_cell_in(neighbours, initial)
}

/// The Delaunay triangles incident to the origin in the Delaunay triangulation of
/// the origin and `neighbours` (see the module docs), as pairs (a, b) of neighbour
/// indices, counter-clockwise around the origin.
pub fn delaunay_star(neighbours: &[[f64; 2]]) -> Vec<(usize, usize)> {
    let h = 1e8 * radius(neighbours).max(f64::MIN_POSITIVE);
    let initial = Cell {
        vertices: vec![[-h, -h], [h, -h], [h, h], [-h, h]],
        edges: vec![CellEdge::Clip; 4],
    };
    let cell = voronoi_cell_in(neighbours, initial);
    let m = cell.edges.len();
    let mut out = Vec::new();
    for i in 0..m {
        // Vertex i is where edge i−1 (incoming) meets edge i (outgoing).
        let incoming = cell.edges[(i + m - 1) % m];
        let outgoing = cell.edges[i];
        if let (CellEdge::Neighbour(a), CellEdge::Neighbour(b)) = (incoming, outgoing)
            && a != b
        {
            out.push((a, b));
        }
    }
    out
}

/// Total area of the Delaunay triangles incident to the origin (see
/// [`delaunay_star`]).
pub fn delaunay_star_area(neighbours: &[[f64; 2]]) -> f64 {
    delaunay_star(neighbours)
        .iter()
        .map(|&(a, b)| {
            let (p, q) = (neighbours[a], neighbours[b]);
            0.5 * (p[0] * q[1] - p[1] * q[0]).abs()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(points: &[[f64; 2]], i: usize) -> Vec<[f64; 2]> {
        points
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, q)| [q[0] - points[i][0], q[1] - points[i][1]])
            .collect()
    }

    /// Convex hull area by Andrew's monotone chain.
    fn hull_area(points: &[[f64; 2]]) -> f64 {
        let mut p = points.to_vec();
        p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let cr = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        };
        let mut hull: Vec<[f64; 2]> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &q in iter {
                while hull.len() >= start + 2
                    && cr(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        let m = hull.len();
        (0..m)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % m]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn stars_tile_the_hull_three_times() {
        // Every triangle of a triangulation is in the stars of its three corners, so
        // Σ_i star area_i = 3 · area(convex hull) for random points.
        let mut rng = crate::rng::Rng::seed_from(5);
        let pts: Vec<[f64; 2]> = (0..40).map(|_| [rng.uniform(), rng.uniform()]).collect();
        let total: f64 = (0..pts.len())
            .map(|i| delaunay_star_area(&rel(&pts, i)))
            .sum();
        let want = 3.0 * hull_area(&pts);
        assert!((total / want - 1.0).abs() < 1e-9, "{total} vs {want}");
    }

    #[test]
    fn star_triangles_have_empty_circumcircles() {
        let mut rng = crate::rng::Rng::seed_from(8);
        let pts: Vec<[f64; 2]> = (0..30).map(|_| [rng.uniform(), rng.uniform()]).collect();
        let nb = rel(&pts, 0);
        let star = delaunay_star(&nb);
        assert!(!star.is_empty());
        for &(a, b) in &star {
            // Circumcentre of (0, qa, qb).
            let (p, q) = (nb[a], nb[b]);
            let d = 2.0 * (p[0] * q[1] - p[1] * q[0]);
            let (pp, qq) = (p[0] * p[0] + p[1] * p[1], q[0] * q[0] + q[1] * q[1]);
            let c = [(q[1] * pp - p[1] * qq) / d, (p[0] * qq - q[0] * pp) / d];
            let r2 = c[0] * c[0] + c[1] * c[1];
            for x in &nb {
                let d2 = (x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2);
                assert!(d2 >= r2 * (1.0 - 1e-9), "point inside circumcircle");
            }
        }
    }

    #[test]
    fn regular_grid_and_duplicates() {
        // Interior point of the unit grid: its star covers the 4 unit squares around
        // it in any Delaunay triangulation of the (co-circular) grid... except that
        // the diagonals may go either way; the star area is 2 (four right
        // triangles of area 1/2) or up to 4 with fans. Check the exact Voronoi cell
        // instead (the unit square) and that the star area lies in [2, 4].
        let mut nb = Vec::new();
        for x in -2i32..=2 {
            for y in -2i32..=2 {
                if (x, y) != (0, 0) {
                    nb.push([x as f64, y as f64]);
                }
            }
        }
        nb.push([1.0, 0.0]); // duplicate
        nb.push([0.0, 0.0]); // on the centre itself: skipped
        let cell = voronoi_cell(&nb, 10.0, 32);
        assert!((cell.area() - 1.0).abs() < 1e-12, "{}", cell.area());
        let a = delaunay_star_area(&nb);
        assert!((2.0 - 1e-9..=4.0 + 1e-9).contains(&a), "{a}");
    }

    #[test]
    fn boundary_cell_is_clipped() {
        // Neighbours only on one side: the cell is the half-plane x ≤ 0.5 clipped to
        // the (32-gon around the) disk of radius 1.
        let nb = vec![[1.0, 0.0]];
        let cell = voronoi_cell(&nb, 1.0, 4096);
        // Disk of radius 1 minus the segment beyond x = 0.5.
        let seg = (1.0f64 / 3.0) * std::f64::consts::PI - 0.5 * (3.0f64).sqrt() / 2.0;
        let want = std::f64::consts::PI - seg;
        assert!(
            (cell.area() - want).abs() < 1e-5,
            "{} vs {want}",
            cell.area()
        );
    }

    #[test]
    fn pca_frame_of_a_plane() {
        let c = [1.0, 2.0, 3.0];
        let nb: Vec<[f64; 3]> = (0..10)
            .map(|i| {
                let a = i as f64;
                [1.0 + a.cos(), 2.0 + 0.5 * a.sin(), 3.0]
            })
            .collect();
        let f = pca_frame(&c, &nb);
        assert!((f.normal[2].abs() - 1.0).abs() < 1e-12);
        assert!(!f.is_degenerate());
        let line: Vec<[f64; 3]> = (1..6).map(|i| [i as f64, 0.0, 0.0]).collect();
        assert!(pca_frame(&[0.0; 3], &line).is_degenerate());
    }

    #[test]
    fn jacobi_eigen() {
        let m = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let (vals, vecs) = symmetric_eigen3(m);
        assert!((vals[0] - 5.0).abs() < 1e-14);
        assert!((vals[1] - 3.0).abs() < 1e-14);
        assert!((vals[2] - 1.0).abs() < 1e-14);
        for (l, v) in vals.iter().zip(vecs.iter()) {
            for r in 0..3 {
                let mv: f64 = (0..3).map(|c| m[r][c] * v[c]).sum();
                assert!((mv - l * v[r]).abs() < 1e-13);
            }
        }
    }
}
