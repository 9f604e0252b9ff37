//! Convergence of the point-cloud Laplacians to the Laplace–Beltrami operator (thesis
//! §7.4.1, Tables 7.1–7.3): eigenfunctions 2, 3, 4 of each operator against the
//! analytic ones, on
//! * the unit square [0, 1]², Poisson-disk sampled (Neumann eigenfunctions
//!   cos(mπx)·cos(nπy), eq. 7.18), at 500, 1000, 2000, 4000, 5000 points;
//! * the unit sphere, Poisson-disk sampled (spherical harmonics, eq. 7.20), same
//!   counts;
//! * the vertices of the subdivided icosahedron (42, 162, 642, 2562): by default the
//!   midpoint subdivision of the regular icosahedron inscribed in the unit sphere
//!   **without** projecting the new vertices onto the sphere (points on the flat
//!   faces; [`Experiment::Icosahedron`]), or the icosphere whose vertices are all on
//!   the sphere ([`Experiment::ProjectedIcosahedron`]).
//!
//! **Which icosahedron.** The thesis shows "regular icosahedron point clouds"
//! "approximating a sphere" (Figure 7.7) and does not say whether the subdivision
//! points were projected. Its Table 7.3 errors level off at ≈ 0.062 for both MFLO and
//! WGL from 162 to 2562 points, a floor that sampling cannot explain on the sphere
//! itself (on the projected icosphere our MFLO error falls to 0.015 at 2562 points),
//! but the flat faces do: on the unprojected subdivision the error is limited by
//! the geometry (≈ 0.043 at 2562, MFLO ≈ WGL as in the thesis). We therefore make the
//! unprojected one the default reading and keep the projected one as a variant; both
//! are compared with the l = 1 harmonics as the linear functions x, y, z of the
//! points (the harmonic polynomials r·Y₁ᵐ).
//!
//! **Error (eq. 7.19) and its reading.** The thesis defines E₂ = ‖Φ_t − Φ̃_t‖₂/‖Φ_t‖₂
//! for the t-th eigenfunction and averages t = 2, 3, 4, noting (Figure 7.6) that a
//! computed eigenfunction may be any combination within a degenerate eigenspace. We
//! read it as follows (the thesis does not say how Φ_t is normalised or aligned):
//! Φ̃_t is the t-th computed eigenvector (ascending eigenvalues, t = 1 the constant),
//! sampled at the points; S_t is the analytic eigenspace of the t-th analytic
//! eigenvalue (the square: S₂ = S₃ = span{cos πx, cos πy}, S₄ = span{cos πx cos πy};
//! the sphere: S₂ = S₃ = S₄ = span{x, y, z}, the l = 1 harmonics), sampled at the same
//! points; Φ_t is the orthogonal projection of Φ̃_t onto S_t in the Euclidean inner
//! product over the points (the best analytic eigenfunction for Φ̃_t, which fixes
//! sign, scale and the rotation inside S_t). Then E₂ = ‖Φ_t − Φ̃_t‖/‖Φ_t‖ (= tan of
//! the angle between Φ̃_t and S_t), and the table reports the mean over t = 2, 3, 4.
//!
//! Every operator uses k = 15 neighbours (thesis §7.4.3) and its default parameters;
//! the spectra come from the shared sparse eigensolver (5 eigenpairs).

use crate::geometry::primitives::{PrimitiveError, icosphere, unit_square};
use crate::geometry::sampling::{SamplingError, SamplingParams, poisson_disk_sample};
use crate::geometry::vec3::normalize;
use crate::operator::LaplaceOperator;
use crate::operator::cloud::CloudOperatorError;
use crate::operator::gl::{GlParams, gl};
use crate::operator::mflo::{MfloParams, mflo};
use crate::operator::pbmht::{PbmhtParams, pbmht};
use crate::operator::pcdl::{PcdlParams, pcdl};
use crate::operator::wgl::{WglParams, wgl};
use crate::shape::Mesh;
use crate::spectrum::{EigenError, EigenOptions, smallest_eigenpairs};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::fmt::Write as _;

/// The three experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// Table 7.1: the unit square.
    Rectangle,
    /// Table 7.2: the unit sphere.
    Sphere,
    /// Table 7.3: vertices of the midpoint-subdivided icosahedron (not projected).
    Icosahedron,
    /// Table 7.3 on the icosphere (subdivision vertices projected onto the sphere).
    ProjectedIcosahedron,
}

/// The operators compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Mflo,
    Wgl,
    Pcdl,
    Gl,
    Pbmht,
}

impl Method {
    /// All methods, in table order.
    pub const ALL: [Method; 5] = [
        Method::Mflo,
        Method::Wgl,
        Method::Pcdl,
        Method::Gl,
        Method::Pbmht,
    ];

    /// Name in `errors.csv` and the tables.
    pub fn name(self) -> &'static str {
        match self {
            Method::Mflo => "MFLO",
            Method::Wgl => "WGL",
            Method::Pcdl => "PCDL",
            Method::Gl => "GL",
            Method::Pbmht => "PBMHT",
        }
    }

    /// The operator on `points` with k = `neighbours`.
    pub fn build(
        self,
        points: &[[f64; 3]],
        neighbours: usize,
    ) -> Result<LaplaceOperator, CloudOperatorError> {
        match self {
            Method::Mflo => mflo(
                points,
                &MfloParams {
                    neighbours,
                    ..MfloParams::default()
                },
            ),
            Method::Wgl => wgl(
                points,
                &WglParams {
                    neighbours,
                    ..WglParams::default()
                },
            ),
            Method::Pcdl => pcdl(
                points,
                &PcdlParams {
                    neighbours,
                    ..PcdlParams::default()
                },
            ),
            Method::Gl => gl(points, &GlParams { neighbours }),
            Method::Pbmht => pbmht(
                points,
                &PbmhtParams {
                    neighbours,
                    ..PbmhtParams::default()
                },
            ),
        }
    }
}

impl Experiment {
    /// Name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Rectangle => "rectangle",
            Experiment::Sphere => "sphere",
            Experiment::Icosahedron => "icosahedron",
            Experiment::ProjectedIcosahedron => "icosahedron-projected",
        }
    }

    /// The thesis's table number.
    pub fn table(self) -> &'static str {
        match self {
            Experiment::Rectangle => "7.1",
            Experiment::Sphere => "7.2",
            Experiment::Icosahedron | Experiment::ProjectedIcosahedron => "7.3",
        }
    }

    /// Point counts of the thesis's table.
    pub fn sizes(self) -> &'static [usize] {
        match self {
            Experiment::Rectangle | Experiment::Sphere => &[500, 1000, 2000, 4000, 5000],
            Experiment::Icosahedron | Experiment::ProjectedIcosahedron => &[42, 162, 642, 2562],
        }
    }

    /// The thesis's errors for `method` (same order as [`Experiment::sizes`]); the
    /// thesis has no GL or PB-MHT rows.
    pub fn thesis(self, method: Method) -> Option<&'static [f64]> {
        use Experiment::*;
        use Method::*;
        match (self, method) {
            (Rectangle, Mflo) => Some(&[0.0500, 0.0566, 0.0342, 0.0214, 0.0182]),
            (Rectangle, Wgl) => Some(&[0.0691, 0.0628, 0.0417, 0.0284, 0.0235]),
            (Rectangle, Pcdl) => Some(&[0.3495, 0.3450, 0.3495, 0.3486, 0.3448]),
            (Sphere, Mflo) => Some(&[0.0559, 0.0424, 0.0294, 0.0378, 0.0198]),
            (Sphere, Wgl) => Some(&[0.0594, 0.0414, 0.0278, 0.0278, 0.0214]),
            (Sphere, Pcdl) => Some(&[0.5139, 0.0143, 0.0060, 0.0203, 0.0178]),
            (Icosahedron | ProjectedIcosahedron, Mflo) => Some(&[0.1108, 0.0667, 0.0663, 0.0617]),
            (Icosahedron | ProjectedIcosahedron, Wgl) => Some(&[0.1468, 0.0798, 0.0739, 0.0621]),
            (Icosahedron | ProjectedIcosahedron, Pcdl) => Some(&[0.1112, 0.5068, 0.0068, 0.0315]),
            _ => None,
        }
    }

    /// The point cloud with `n` points (`seed` drives the Poisson-disk sampling; the
    /// icosahedron is deterministic and `n` must be one of its vertex counts).
    pub fn points(self, n: usize, seed: u64) -> Result<Vec<[f64; 3]>, ConvergenceError> {
        match self {
            Experiment::Rectangle => Ok(sample(&unit_square(), n, seed)?),
            Experiment::Sphere => {
                // Sample a fine icosphere, then project radially onto the sphere.
                let mesh = icosphere(5, 1.0)?;
                Ok(sample(&mesh, n, seed)?.into_iter().map(normalize).collect())
            }
            Experiment::Icosahedron | Experiment::ProjectedIcosahedron => {
                let s = (0..=6)
                    .find(|&s| 10 * 4usize.pow(s as u32) + 2 == n)
                    .ok_or(ConvergenceError::IcosahedronSize { n })?;
                if self == Experiment::ProjectedIcosahedron {
                    Ok(icosphere(s, 1.0)?.vertices)
                } else {
                    Ok(midpoint_subdivision(&icosphere(0, 1.0)?, s).vertices)
                }
            }
        }
    }

    /// The analytic eigenspaces S₂, S₃, S₄ (module docs) sampled at `points`: for
    /// each t a list of basis functions.
    pub fn analytic_spaces(self, points: &[[f64; 3]]) -> [Vec<Vec<f64>>; 3] {
        let f = |g: &dyn Fn(&[f64; 3]) -> f64| points.iter().map(g).collect::<Vec<f64>>();
        match self {
            Experiment::Rectangle => {
                let pair = vec![f(&|p| (PI * p[0]).cos()), f(&|p| (PI * p[1]).cos())];
                let mixed = vec![f(&|p| (PI * p[0]).cos() * (PI * p[1]).cos())];
                [pair.clone(), pair, mixed]
            }
            Experiment::Sphere | Experiment::Icosahedron | Experiment::ProjectedIcosahedron => {
                let l1 = vec![f(&|p| p[0]), f(&|p| p[1]), f(&|p| p[2])];
                [l1.clone(), l1.clone(), l1]
            }
        }
    }
}

/// Errors of the convergence experiments.
#[derive(Debug, thiserror::Error)]
pub enum ConvergenceError {
    #[error("sampling: {0}")]
    Sampling(#[from] SamplingError),
    #[error("mesh: {0}")]
    Primitive(#[from] PrimitiveError),
    #[error("no subdivided icosahedron has {n} vertices (10·4^s + 2)")]
    IcosahedronSize { n: usize },
    #[error("{method} at n = {n}: {source}")]
    Operator {
        method: &'static str,
        n: usize,
        source: CloudOperatorError,
    },
    #[error("{method} at n = {n}: eigensolver: {source}")]
    Eigen {
        method: &'static str,
        n: usize,
        source: EigenError,
    },
    #[error("{method} at n = {n}: eigenfunction {t} is orthogonal to its analytic eigenspace")]
    Orthogonal {
        method: &'static str,
        n: usize,
        t: usize,
    },
}

/// `levels` rounds of midpoint subdivision (each triangle into four), new vertices
/// at the edge midpoints (not projected). Vertex order: the input's, then each
/// level's midpoints in the order their edges are first met (faces in order, edges
/// ab, bc, ca).
pub fn midpoint_subdivision(mesh: &Mesh, levels: usize) -> Mesh {
    let mut vertices = mesh.vertices.clone();
    let mut faces = mesh.faces.clone();
    for _ in 0..levels {
        let mut mid: std::collections::HashMap<(usize, usize), usize> =
            std::collections::HashMap::new();
        let mut next = Vec::with_capacity(4 * faces.len());
        let mut get = |a: usize, b: usize, v: &mut Vec<[f64; 3]>| -> usize {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push([
                    0.5 * (v[a][0] + v[b][0]),
                    0.5 * (v[a][1] + v[b][1]),
                    0.5 * (v[a][2] + v[b][2]),
                ]);
                v.len() - 1
            })
        };
        for t in &faces {
            let ab = get(t[0], t[1], &mut vertices);
            let bc = get(t[1], t[2], &mut vertices);
            let ca = get(t[2], t[0], &mut vertices);
            next.push([t[0], ab, ca]);
            next.push([t[1], bc, ab]);
            next.push([t[2], ca, bc]);
            next.push([ab, bc, ca]);
        }
        faces = next;
    }
    Mesh { vertices, faces }
}

fn sample(mesh: &Mesh, n: usize, seed: u64) -> Result<Vec<[f64; 3]>, SamplingError> {
    Ok(poisson_disk_sample(
        mesh,
        &SamplingParams {
            points: n,
            seed,
            ..SamplingParams::default()
        },
    )?
    .points)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// E₂ of one computed eigenfunction against an analytic eigenspace (module docs):
/// ‖Pφ − φ‖/‖Pφ‖ with P the orthogonal projection onto span(`basis`). `None` if φ
/// is orthogonal to the space.
pub fn subspace_error(phi: &[f64], basis: &[Vec<f64>]) -> Option<f64> {
    // Modified Gram–Schmidt (twice) of the basis.
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(basis.len());
    for b in basis {
        let mut v = b.clone();
        for _ in 0..2 {
            for u in &q {
                let d = dot(u, &v);
                v.iter_mut().zip(u).for_each(|(x, y)| *x -= d * y);
            }
        }
        let nrm = dot(&v, &v).sqrt();
        if nrm > 0.0 {
            v.iter_mut().for_each(|x| *x /= nrm);
            q.push(v);
        }
    }
    let mut proj = vec![0.0; phi.len()];
    for u in &q {
        let d = dot(u, phi);
        proj.iter_mut().zip(u).for_each(|(x, y)| *x += d * y);
    }
    let np = dot(&proj, &proj).sqrt();
    if !(np > 0.0) {
        return None;
    }
    let diff: f64 = proj
        .iter()
        .zip(phi)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    Some(diff / np)
}

/// One cell of a table.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorRow {
    pub method: Method,
    pub n: usize,
    /// Mean E₂ over eigenfunctions 2, 3, 4.
    pub error: f64,
}

/// Mean E₂ of `method` on `points` (k = `neighbours`).
pub fn method_error(
    experiment: Experiment,
    method: Method,
    points: &[[f64; 3]],
    neighbours: usize,
) -> Result<f64, ConvergenceError> {
    let n = points.len();
    let op = method
        .build(points, neighbours)
        .map_err(|source| ConvergenceError::Operator {
            method: method.name(),
            n,
            source,
        })?;
    let (s, _) = smallest_eigenpairs(&op.stiffness, &op.mass, 5, &EigenOptions::default())
        .map_err(|source| ConvergenceError::Eigen {
            method: method.name(),
            n,
            source,
        })?;
    let spaces = experiment.analytic_spaces(points);
    let mut sum = 0.0;
    for (i, space) in spaces.iter().enumerate() {
        let t = i + 2;
        let phi: Vec<f64> = s.vectors.col(t - 1).iter().copied().collect();
        sum += subspace_error(&phi, space).ok_or(ConvergenceError::Orthogonal {
            method: method.name(),
            n,
            t,
        })?;
    }
    Ok(sum / 3.0)
}

/// Run `experiment` for `methods` at `sizes` (each (method, n) independent; the
/// clouds depend only on `seed` and n). Rows in (method, size) order.
pub fn run(
    experiment: Experiment,
    methods: &[Method],
    sizes: &[usize],
    seed: u64,
    neighbours: usize,
) -> Result<Vec<ErrorRow>, ConvergenceError> {
    let clouds: Vec<Vec<[f64; 3]>> = sizes
        .par_iter()
        .map(|&n| experiment.points(n, seed))
        .collect::<Result<_, _>>()?;
    let jobs: Vec<(Method, usize)> = methods
        .iter()
        .flat_map(|&m| (0..sizes.len()).map(move |i| (m, i)))
        .collect();
    jobs.par_iter()
        .map(|&(method, i)| {
            let error = method_error(experiment, method, &clouds[i], neighbours)?;
            Ok(ErrorRow {
                method,
                n: clouds[i].len(),
                error,
            })
        })
        .collect()
}

/// `errors.csv`: header `method,n,error`, one row per cell.
pub fn errors_csv(rows: &[ErrorRow]) -> String {
    let mut s = String::from("method,n,error\n");
    for r in rows {
        let _ = writeln!(s, "{},{},{:.6}", r.method.name(), r.n, r.error);
    }
    s
}

/// `table.md`: ours beside the thesis's value in every cell.
pub fn table_markdown(experiment: Experiment, rows: &[ErrorRow], seed: u64) -> String {
    let sizes: Vec<usize> = {
        let mut v: Vec<usize> = rows.iter().map(|r| r.n).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let mut s = format!(
        "# Laplacian errors, {} (thesis Table {})\n\nMean E₂ over eigenfunctions 2, 3, 4 \
         (eq. 7.19, projected onto the analytic eigenspaces); k = 15 neighbours; \
         sampling seed {seed}. Each cell: ours (thesis).\n\n| Method |",
        experiment.name(),
        experiment.table()
    );
    for n in &sizes {
        let _ = write!(s, " {n} |");
    }
    s.push_str("\n|---|");
    for _ in &sizes {
        s.push_str("---|");
    }
    s.push('\n');
    let mut methods: Vec<Method> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method) {
            methods.push(r.method);
        }
    }
    for m in methods {
        let _ = write!(s, "| {} |", m.name());
        for n in &sizes {
            let ours = rows.iter().find(|r| r.method == m && r.n == *n);
            let thesis = experiment
                .thesis(m)
                .and_then(|t| experiment.sizes().iter().position(|x| x == n).map(|i| t[i]));
            let cell = match (ours, thesis) {
                (Some(o), Some(t)) => format!(" {:.4} ({t:.4}) |", o.error),
                (Some(o), None) => format!(" {:.4} (—) |", o.error),
                (None, _) => " — |".to_string(),
            };
            s.push_str(&cell);
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subspace_error_is_tan_of_the_angle() {
        // φ = cos θ·e1 + sin θ·e3 against span{e1, e2}: tan θ.
        let th: f64 = 0.3;
        let phi = vec![th.cos(), 0.0, th.sin()];
        let basis = vec![vec![1.0, 1.0, 0.0], vec![1.0, -1.0, 0.0]];
        let e = subspace_error(&phi, &basis).unwrap();
        assert!((e - th.tan()).abs() < 1e-15);
        // Scale and rotation within the space do not matter.
        let phi = vec![-2.0, 3.0, 0.0];
        assert!(subspace_error(&phi, &basis).unwrap() < 1e-15);
        assert!(subspace_error(&[0.0, 0.0, 1.0], &basis).is_none());
    }

    #[test]
    fn analytic_spaces_are_exact_for_exact_eigenvectors() {
        // The analytic functions themselves have error 0.
        let pts = Experiment::Sphere.points(300, 1).unwrap();
        let sp = Experiment::Sphere.analytic_spaces(&pts);
        let z: Vec<f64> = pts.iter().map(|p| 0.3 * p[0] - 2.0 * p[2]).collect();
        assert!(subspace_error(&z, &sp[0]).unwrap() < 1e-14);
        let pts = Experiment::Rectangle.points(300, 1).unwrap();
        let sp = Experiment::Rectangle.analytic_spaces(&pts);
        let f: Vec<f64> = pts
            .iter()
            .map(|p| (PI * p[0]).cos() * (PI * p[1]).cos())
            .collect();
        assert!(subspace_error(&f, &sp[2]).unwrap() < 1e-14);
        // cos πx is far from the (1, 1) space.
        let g: Vec<f64> = pts.iter().map(|p| (PI * p[0]).cos()).collect();
        assert!(subspace_error(&g, &sp[2]).is_none_or(|e| e > 1.0));
    }

    #[test]
    fn icosahedron_sizes() {
        for e in [Experiment::Icosahedron, Experiment::ProjectedIcosahedron] {
            for &n in e.sizes() {
                let pts = e.points(n, 0).unwrap();
                assert_eq!(pts.len(), n);
                let r: Vec<f64> = pts
                    .iter()
                    .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
                    .collect();
                let rmax = r.iter().fold(0.0f64, |a, &b| a.max(b));
                let rmin = r.iter().fold(2.0f64, |a, &b| a.min(b));
                assert!((rmax - 1.0).abs() < 1e-12);
                if e == Experiment::ProjectedIcosahedron || n == 12 {
                    assert!((rmin - 1.0).abs() < 1e-12);
                } else {
                    // Edge midpoints of the inscribed icosahedron are at radius
                    // ≈ 0.8507; later levels' face points are lower still.
                    assert!(rmin < 0.86, "{rmin}");
                }
            }
        }
        // First level: |midpoint| = cos(half the central angle of an edge), where
        // adjacent vertices of the unit icosahedron have cos(angle) = 1/√5.
        let pts = Experiment::Icosahedron.points(42, 0).unwrap();
        let want = (0.5 * (1.0f64 / 5f64.sqrt()).acos()).cos();
        for p in &pts[12..] {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((r - want).abs() < 1e-12, "{r} vs {want}");
        }
        assert!(matches!(
            Experiment::Icosahedron.points(100, 0),
            Err(ConvergenceError::IcosahedronSize { n: 100 })
        ));
    }
}
