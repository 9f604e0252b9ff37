//! What a run will meet in a dataset: per shape its size and the mesh problems that make
//! spectra ill-posed or fail (non-manifold edges, several components, zero-area and
//! needle or sliver faces, unreferenced vertices), and files with the same content.
//! Pure: the caller reads the shapes.
//!
//! A face's shape quality is q = 4√3·A / (ℓ₀² + ℓ₁² + ℓ₂²): 1 for an equilateral
//! triangle, 0 for a degenerate one. A face with 0 < q < [`THIN_QUALITY`] is *thin*: a
//! needle (one very short edge) or a sliver (a vertex almost on the opposite edge). Their
//! cotangent weights reach 1/q in magnitude, so the cotangent LBO's pencil becomes
//! ill-conditioned there.

use crate::geometry::mesh_check::{self, MeshReport};
use crate::geometry::vec3::{cross, dot, norm, sub};
use crate::shape::{Mesh, Shape};

/// Faces with shape quality below this (and above 0) are counted as thin.
pub const THIN_QUALITY: f64 = 1e-3;

/// One problem of a shape.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// The mesh could not be checked at all (an index out of range, a non-finite coordinate).
    Invalid(String),
    NonManifoldEdges(usize),
    NonManifoldVertices(usize),
    Components(usize),
    ZeroAreaFaces(usize),
    ThinFaces {
        count: usize,
        min_quality: f64,
    },
    RepeatedIndexFaces(usize),
    DuplicateFaces(usize),
    UnreferencedVertices(usize),
    InconsistentOrientation(usize),
    /// Coincident points of a point cloud (same coordinates).
    CoincidentPoints(usize),
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Problem::Invalid(r) => write!(f, "invalid mesh: {r}"),
            Problem::NonManifoldEdges(n) => write!(f, "{n} non-manifold edge(s)"),
            Problem::NonManifoldVertices(n) => write!(f, "{n} non-manifold vertex(es)"),
            Problem::Components(n) => write!(f, "{n} connected components"),
            Problem::ZeroAreaFaces(n) => write!(f, "{n} zero-area face(s)"),
            Problem::ThinFaces { count, min_quality } => write!(
                f,
                "{count} thin face(s) (needles or slivers, shape quality down to {min_quality:.1e})"
            ),
            Problem::RepeatedIndexFaces(n) => write!(f, "{n} face(s) repeating a vertex"),
            Problem::DuplicateFaces(n) => write!(f, "{n} duplicate face(s)"),
            Problem::UnreferencedVertices(n) => write!(f, "{n} unreferenced vertex(es)"),
            Problem::InconsistentOrientation(n) => {
                write!(f, "{n} edge(s) with inconsistent face orientation")
            }
            Problem::CoincidentPoints(n) => write!(f, "{n} coincident point(s)"),
        }
    }
}

/// What one shape is.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeSummary {
    pub is_mesh: bool,
    pub vertices: usize,
    pub faces: usize,
    pub problems: Vec<Problem>,
}

/// Shape quality 4√3·A/Σℓ² of a triangle (0 for a degenerate one).
pub fn face_quality(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let (u, v, w) = (sub(b, a), sub(c, a), sub(c, b));
    let area = 0.5 * norm(cross(u, v));
    let sum = dot(u, u) + dot(v, v) + dot(w, w);
    if sum > 0.0 {
        4.0 * 3f64.sqrt() * area / sum
    } else {
        0.0
    }
}

fn thin_faces(mesh: &Mesh) -> Option<Problem> {
    let mut count = 0;
    let mut min_quality = f64::INFINITY;
    for f in &mesh.faces {
        let q = face_quality(
            mesh.vertices[f[0]],
            mesh.vertices[f[1]],
            mesh.vertices[f[2]],
        );
        if q > 0.0 && q < THIN_QUALITY {
            count += 1;
            min_quality = min_quality.min(q);
        }
    }
    (count > 0).then_some(Problem::ThinFaces { count, min_quality })
}

fn report_problems(r: &MeshReport) -> Vec<Problem> {
    let counts = [
        (
            r.non_manifold_edges.len(),
            Problem::NonManifoldEdges as fn(usize) -> Problem,
        ),
        (r.non_manifold_vertices.len(), Problem::NonManifoldVertices),
        (r.zero_area_faces.len(), Problem::ZeroAreaFaces),
        (r.repeated_index_faces.len(), Problem::RepeatedIndexFaces),
        (r.duplicate_faces.len(), Problem::DuplicateFaces),
        (r.unreferenced_vertices.len(), Problem::UnreferencedVertices),
        (
            r.inconsistent_orientation_edges,
            Problem::InconsistentOrientation,
        ),
    ];
    let mut out: Vec<Problem> = counts
        .into_iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, p)| p(n))
        .collect();
    if r.components > 1 {
        out.insert(0, Problem::Components(r.components));
    }
    out
}

fn coincident_points(points: &[[f64; 3]]) -> usize {
    let mut keys: Vec<[u64; 3]> = points
        .iter()
        .map(|p| p.map(|x| (x + 0.0).to_bits()))
        .collect();
    keys.sort_unstable();
    keys.windows(2).filter(|w| w[0] == w[1]).count()
}

/// Summarise one shape.
pub fn summarize(shape: &Shape) -> ShapeSummary {
    match shape {
        Shape::Cloud(c) => {
            let n = coincident_points(&c.points);
            ShapeSummary {
                is_mesh: false,
                vertices: c.points.len(),
                faces: 0,
                problems: if n > 0 {
                    vec![Problem::CoincidentPoints(n)]
                } else {
                    Vec::new()
                },
            }
        }
        Shape::Mesh(m) => {
            let problems = match mesh_check::check(m) {
                Err(e) => vec![Problem::Invalid(e.to_string())],
                Ok(r) => {
                    let mut p = report_problems(&r);
                    p.extend(thin_faces(m));
                    p
                }
            };
            ShapeSummary {
                is_mesh: true,
                vertices: m.vertices.len(),
                faces: m.faces.len(),
                problems,
            }
        }
    }
}

/// Minimum, median and maximum (None for no values).
pub fn min_median_max(values: &[usize]) -> Option<(usize, usize, usize)> {
    let mut v = values.to_vec();
    v.sort_unstable();
    Some((*v.first()?, v[v.len() / 2], *v.last()?))
}

/// Groups of positions whose content keys are equal (each group in order, ≥ 2 members).
pub fn duplicate_groups(keys: &[String]) -> Vec<Vec<usize>> {
    let mut by_key: std::collections::BTreeMap<&str, Vec<usize>> = Default::default();
    for (i, k) in keys.iter().enumerate() {
        by_key.entry(k.as_str()).or_default().push(i);
    }
    let mut groups: Vec<Vec<usize>> = by_key.into_values().filter(|g| g.len() > 1).collect();
    groups.sort();
    groups
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives;
    use crate::shape::PointCloud;

    #[test]
    fn quality_is_one_for_equilateral_and_small_for_a_sliver() {
        let h = 3f64.sqrt() / 2.0;
        let q = face_quality([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, h, 0.0]);
        assert!((q - 1.0).abs() < 1e-12, "{q}");
        // Apex at height e over the base midpoint: A = e/2, Σℓ² = 1 + 2(1/4 + e²).
        let e = 1e-6;
        let q = face_quality([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, e, 0.0]);
        let expect = 4.0 * 3f64.sqrt() * (e / 2.0) / (1.0 + 2.0 * (0.25 + e * e));
        assert!((q - expect).abs() < 1e-15, "{q} vs {expect}");
        assert_eq!(
            face_quality([0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]),
            0.0
        );
    }

    #[test]
    fn a_clean_sphere_has_no_problem_and_a_sliver_and_a_second_component_are_found() {
        let s = primitives::icosphere(2, 1.0).unwrap();
        assert_eq!(summarize(&Shape::Mesh(s.clone())).problems, vec![]);
        let mut m = s.clone();
        // Move vertex 0 of face 0 onto the midpoint of its opposite edge, up to 1e-9.
        let f = m.faces[0];
        let (b, c) = (m.vertices[f[1]], m.vertices[f[2]]);
        m.vertices[f[0]] = [0, 1, 2].map(|k| 0.5 * (b[k] + c[k]) + 1e-9);
        let p = summarize(&Shape::Mesh(m)).problems;
        assert!(
            p.iter().any(|x| matches!(x, Problem::ThinFaces { .. })),
            "{p:?}"
        );
        let mut two = s.clone();
        let n = two.vertices.len();
        two.vertices
            .extend(s.vertices.iter().map(|v| [v[0] + 5.0, v[1], v[2]]));
        two.faces
            .extend(s.faces.iter().map(|f| [f[0] + n, f[1] + n, f[2] + n]));
        let p = summarize(&Shape::Mesh(two)).problems;
        assert_eq!(p, vec![Problem::Components(2)]);
    }

    #[test]
    fn coincident_cloud_points_and_duplicate_files_are_counted() {
        let c = PointCloud {
            points: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [-0.0, 0.0, 0.0],
            ],
        };
        assert_eq!(
            summarize(&Shape::Cloud(c)).problems,
            vec![Problem::CoincidentPoints(2)]
        );
        let keys: Vec<String> = ["a", "b", "a", "c", "b", "a"].map(String::from).to_vec();
        assert_eq!(duplicate_groups(&keys), vec![vec![0, 2, 5], vec![1, 4]]);
        assert_eq!(min_median_max(&[5, 1, 3, 9]), Some((1, 5, 9)));
    }
}
