//! Shared pieces of the point-cloud Laplace operators ([`super::gl`], [`super::wgl`],
//! [`super::mflo`]): the error type and the assembly of L = D − W from symmetric
//! edge weights on a [`KnnGraph`].
//!
//! Every point-cloud operator here has the identity mass (M = I): the thesis defines
//! them as graph Laplacians L = D − W (eq. 7.1, 7.4) with the ordinary eigenproblem
//! L φ = λ φ.

use crate::geometry::knn::{KnnError, KnnGraph};
use crate::operator::LaplaceOperator;
use faer::sparse::{SparseColMat, Triplet};

/// Errors of the point-cloud operators.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudOperatorError {
    #[error("neighbour graph: {0}")]
    Knn(#[from] KnnError),
    #[error("invalid operator parameter {name} = {value} (expected {expected})")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error(
        "Sinkhorn–Knopp did not converge in {iterations} iterations (max |row sum − 1| = {residual:.3e})"
    )]
    SinkhornNotConverged { iterations: usize, residual: f64 },
    #[error(
        "point {index}: its {neighbours} nearest neighbours are collinear or coincide in the tangent plane ({reason}); the local tangent plane / area is undefined"
    )]
    DegenerateNeighbourhood {
        index: usize,
        neighbours: usize,
        reason: &'static str,
    },
    #[error("edge ({row}, {col}) got the non-finite or negative weight {weight}")]
    BadWeight { row: usize, col: usize, weight: f64 },
}

/// L = D − W with W_ij = `weight(i, j, l_ij)` on the edges of `graph` (evaluated for
/// i < j and mirrored, so L is exactly symmetric), D_ii = Σ_j W_ij; mass = 1.
pub(crate) fn assemble(
    graph: &KnnGraph,
    mut weight: impl FnMut(usize, usize, f64) -> f64,
) -> Result<LaplaceOperator, CloudOperatorError> {
    let n = graph.len();
    let mut diag = vec![0.0; n];
    let mut triplets = Vec::with_capacity(2 * graph.edges() + n);
    for (i, row) in graph.neighbours.iter().enumerate() {
        for &(j, l) in row {
            if j <= i {
                continue;
            }
            let w = weight(i, j, l);
            if !(w >= 0.0) || !w.is_finite() {
                return Err(CloudOperatorError::BadWeight {
                    row: i,
                    col: j,
                    weight: w,
                });
            }
            triplets.push(Triplet::new(i, j, -w));
            triplets.push(Triplet::new(j, i, -w));
            diag[i] += w;
            diag[j] += w;
        }
    }
    for (i, d) in diag.into_iter().enumerate() {
        triplets.push(Triplet::new(i, i, d));
    }
    let stiffness = SparseColMat::try_new_from_triplets(n, n, &triplets).map_err(|_| {
        CloudOperatorError::InvalidParameter {
            name: "graph",
            value: n as f64,
            expected: "valid sparse indices",
        }
    })?;
    Ok(LaplaceOperator {
        stiffness,
        mass: vec![1.0; n],
    })
}

pub(crate) fn check_neighbours(k: usize) -> Result<(), CloudOperatorError> {
    if k == 0 {
        return Err(CloudOperatorError::InvalidParameter {
            name: "neighbours",
            value: 0.0,
            expected: ">= 1",
        });
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod test_support {
    use crate::geometry::primitives::icosphere;
    use crate::geometry::sampling::{SamplingParams, poisson_disk_sample};
    use crate::operator::LaplaceOperator;
    use crate::spectrum::dense::smallest_eigenpairs_dense;

    /// `n` Poisson-disk points on the unit sphere (sampled on an icosphere, then
    /// projected radially onto the sphere).
    pub(crate) fn sphere_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mesh = icosphere(3, 1.0).unwrap();
        let cloud = poisson_disk_sample(
            &mesh,
            &SamplingParams {
                points: n,
                seed,
                ..SamplingParams::default()
            },
        )
        .unwrap();
        cloud
            .points
            .iter()
            .map(|p| {
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                [p[0] / r, p[1] / r, p[2] / r]
            })
            .collect()
    }

    /// The k smallest eigenvalues by the dense reference solver (the sparse solver's
    /// bracketing fails on MFLO operators at the time of writing: see the report).
    pub(crate) fn eigenvalues(op: &LaplaceOperator, k: usize) -> Vec<f64> {
        smallest_eigenpairs_dense(&op.stiffness, &op.mass, k)
            .unwrap()
            .values
    }

    /// The sphere's spectrum l(l+1) with multiplicities 1, 3, 5: checks λ0 ≈ 0, that
    /// λ1..3 and λ4..8 form clusters, and that mean(λ4..8)/mean(λ1..3) ≈ 6/2 = 3.
    pub(crate) fn assert_sphere_spectrum(values: &[f64], cluster_tol: f64, ratio_tol: f64) {
        assert!(values.len() >= 10);
        let l1: Vec<f64> = values[1..4].to_vec();
        let l2: Vec<f64> = values[4..9].to_vec();
        let m1 = l1.iter().sum::<f64>() / 3.0;
        let m2 = l2.iter().sum::<f64>() / 5.0;
        assert!(
            values[0].abs() < 1e-8 * m1,
            "λ0 = {} (λ1 ≈ {m1})",
            values[0]
        );
        for v in &l1 {
            assert!((v / m1 - 1.0).abs() < cluster_tol, "l = 1 cluster {l1:?}");
        }
        for v in &l2 {
            assert!((v / m2 - 1.0).abs() < cluster_tol, "l = 2 cluster {l2:?}");
        }
        let ratio = m2 / m1;
        assert!(
            (ratio / 3.0 - 1.0).abs() < ratio_tol,
            "λ(l=2)/λ(l=1) = {ratio}, expected 3"
        );
        // The next eigenvalue starts the l = 3 cluster (12/2 = 6 times λ(l=1)).
        assert!(values[9] / m1 > 4.5, "λ9/λ1 = {}", values[9] / m1);
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::eigenvalues;
    use crate::geometry::sampling::{SamplingParams, poisson_disk_sample};
    use crate::operator::gl::gl;
    use crate::operator::mflo::mflo;
    use crate::operator::wgl::wgl;
    use crate::shape::Mesh;

    #[test]
    fn unit_square_neumann_ratios() {
        // Neumann Laplacian of [0,1]²: λ = π²(m² + n²), so λ1..6 / λ1 = 1, 1, 2, 4, 4, 5.
        let square = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        };
        let params = SamplingParams {
            points: 1200,
            seed: 1,
            ..SamplingParams::default()
        };
        let pts = poisson_disk_sample(&square, &params).unwrap().points;
        let want = [1.0, 1.0, 2.0, 4.0, 4.0, 5.0];
        let ops = [
            ("MFLO", mflo(&pts, &Default::default()).unwrap(), 0.05),
            ("WGL", wgl(&pts, &Default::default()).unwrap(), 0.05),
            ("GL", gl(&pts, &Default::default()).unwrap(), 0.1),
        ];
        for (name, op, tol) in ops {
            let v = eigenvalues(&op, 7);
            assert!(v[0].abs() < 1e-10 * v[1], "{name}: λ0 = {}", v[0]);
            for (m, w) in want.iter().enumerate() {
                let r = v[m + 1] / v[1];
                assert!(
                    (r / w - 1.0).abs() < tol,
                    "{name}: λ{}/λ1 = {r}, want {w}",
                    m + 1
                );
            }
            if name == "MFLO" {
                // MFLO approximates half the Laplace–Beltrami eigenvalues: π²/2.
                let half = std::f64::consts::PI.powi(2) / 2.0;
                assert!(
                    (v[1] / half - 1.0).abs() < 0.1,
                    "MFLO λ1 = {}, ≈ {half}",
                    v[1]
                );
            }
        }
    }
}
