//! The sparse generalized symmetric eigensolver: the smallest k eigenpairs of
//! W φ = λ M φ with W symmetric positive semi-definite and M diagonal positive.

use faer::Mat;

/// The smallest eigenpairs of a Laplace operator.
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Eigenvalues, ascending.
    pub values: Vec<f64>,
    /// Eigenvectors as columns (n × k), M-orthonormal: Φᵀ M Φ = I.
    pub vectors: Mat<f64>,
}

mod band;
pub mod dense;
pub mod info;
mod lanczos;
mod ldlt;
pub mod slicing;
mod spmm;

pub use info::{EigenFallback, EigenInfo, EigenMethod, EigenOptions, PhaseTimings, SliceInfo};
pub use slicing::{max_residual, orthogonality_error, residuals, smallest_eigenpairs};

/// Errors of the eigensolvers.
#[derive(Debug, thiserror::Error)]
pub enum EigenError {
    #[error("stiffness is {rows}×{cols} but the mass has {mass} entries")]
    DimensionMismatch {
        rows: usize,
        cols: usize,
        mass: usize,
    },
    #[error("asked for {k} eigenpairs of a {n}×{n} problem")]
    TooManyEigenpairs { k: usize, n: usize },
    #[error("mass entry {index} is {value}, expected finite and > 0")]
    NonPositiveMass { index: usize, value: f64 },
    #[error("stiffness entry ({row}, {col}) is not finite")]
    NonFiniteStiffness { row: usize, col: usize },
    #[error("dense eigendecomposition did not converge")]
    DenseNoConvergence,
    #[error("invalid eigensolver option {field} = {value}")]
    InvalidOption { field: &'static str, value: String },
    #[error("sparse factorisation failed: {0}")]
    Factorization(String),
    #[error(
        "zero pivot at row {index} factorising W − σM with σ = {shift} (σ on an eigenvalue; nudging did not help)"
    )]
    ZeroPivot { shift: f64, index: usize },
    #[error("slice {slice}: found {found} eigenvalues where the inertia counts {expected}")]
    NoConvergence {
        slice: usize,
        found: usize,
        expected: usize,
    },
    #[error("could not bracket λ_k for k = {k}: {count} eigenvalues below {upper}")]
    BoundNotFound { k: usize, upper: f64, count: usize },
    #[error(
        "the pencil is not symmetric positive semi-definite: {count} eigenvalues below σ = {shift} (W must be PSD, M positive)"
    )]
    NotSemiDefinite { shift: f64, count: usize },
    #[error(
        "{method} eigenpairs have a relative residual of {max_residual:.1e} (> {limit:.0e}): the pencil is too ill-conditioned for this solver (a mass spanning many orders of magnitude?)"
    )]
    Inaccurate {
        method: &'static str,
        max_residual: f64,
        limit: f64,
    },
    #[error("the pencil is not symmetric: W({row}, {col}) = {upper} but W({col}, {row}) = {lower}")]
    NotSymmetric {
        row: usize,
        col: usize,
        upper: f64,
        lower: f64,
    },
    #[error(
        "the sparse solver gave up on this {n}×{n} pencil (uniform slices: {first}; slices at decades of λ: {second}) and n is above dense_fallback_below = {dense_fallback_below}"
    )]
    SlicingFailed {
        n: usize,
        first: String,
        second: String,
        dense_fallback_below: usize,
    },
}

/// Small operators with closed-form spectra, shared by the unit tests of the solvers.
#[cfg(test)]
pub(crate) mod test_support {
    use faer::sparse::{SparseColMat, Triplet};

    /// Path graph Laplacian on n nodes: eigenvalues 2 − 2cos(πj/n), j = 0..n−1.
    pub(crate) fn path_laplacian(n: usize) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        for i in 0..n {
            let deg = if i == 0 || i == n - 1 { 1.0 } else { 2.0 };
            t.push(Triplet::new(i, i, deg));
            if i + 1 < n {
                t.push(Triplet::new(i, i + 1, -1.0));
                t.push(Triplet::new(i + 1, i, -1.0));
            }
        }
        SparseColMat::try_new_from_triplets(n, n, &t).expect("valid triplets")
    }

    /// A pencil (W, M) with a planted spectrum and a badly scaled mass (entries spanning
    /// 1e-8 … 1e2, log-uniform), shaped like the KLBO: the `r` lowest eigenvectors are
    /// smooth (M-orthonormalised cosines, eigenvalues 0, 1, …, r − 1) and the others are
    /// localised at single vertices, with eigenvalues r + 1 + 1e4/m_i (up to ~1e12, so
    /// ‖M^{-1/2} W M^{-1/2}‖ ~ 1e12). W = M^{1/2} Q Λ Qᵀ M^{1/2} with Q orthogonal (Gram–Schmidt
    /// of M^{1/2}·cosines, then of the unit vectors in ascending mass order). Returns W
    /// (dense, stored as sparse), the mass and all n eigenvalues ascending.
    pub(crate) fn planted_bad_mass(
        n: usize,
        r: usize,
        seed: u64,
    ) -> (SparseColMat<usize, f64>, Vec<f64>, Vec<f64>) {
        let mut rng = crate::rng::Rng::seed_from(seed);
        let mass: Vec<f64> = (0..n)
            .map(|_| 10f64.powf(-8.0 + 10.0 * rng.uniform()))
            .collect();
        let mut q: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut lambda: Vec<f64> = Vec::with_capacity(n);
        let push = |v: &mut Vec<f64>, q: &mut Vec<Vec<f64>>| -> bool {
            let n0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            for _ in 0..2 {
                for u in q.iter() {
                    let d: f64 = u.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(u).for_each(|(x, y)| *x -= d * y);
                }
            }
            let nrm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if nrm <= 1e-8 * n0 {
                return false;
            }
            v.iter_mut().for_each(|x| *x /= nrm);
            q.push(v.clone());
            true
        };
        for j in 0..r {
            let mut v: Vec<f64> = (0..n)
                .map(|i| {
                    mass[i].sqrt()
                        * (std::f64::consts::PI * j as f64 * (i as f64 + 0.5) / n as f64).cos()
                })
                .collect();
            assert!(push(&mut v, &mut q), "smooth vectors independent");
            lambda.push(j as f64);
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| mass[a].total_cmp(&mass[b]));
        for &i in &order {
            if q.len() == n {
                break;
            }
            let mut v = vec![0.0; n];
            v[i] = 1.0;
            if push(&mut v, &mut q) {
                lambda.push(r as f64 + 1.0 + 1e4 / mass[i]);
            }
        }
        assert_eq!(q.len(), n, "completed the orthonormal basis");
        let mut t = Vec::with_capacity(n * n);
        for a in 0..n {
            for b in 0..n {
                let x: f64 = (0..n).map(|c| q[c][a] * lambda[c] * q[c][b]).sum();
                t.push(Triplet::new(a, b, (mass[a] * mass[b]).sqrt() * x));
            }
        }
        // Exactly symmetric.
        for a in 0..n {
            for b in 0..a {
                let s = 0.5 * (t[a * n + b].val + t[b * n + a].val);
                t[a * n + b].val = s;
                t[b * n + a].val = s;
            }
        }
        lambda.sort_by(|a, b| a.total_cmp(b));
        (
            SparseColMat::try_new_from_triplets(n, n, &t).expect("valid triplets"),
            mass,
            lambda,
        )
    }
}
