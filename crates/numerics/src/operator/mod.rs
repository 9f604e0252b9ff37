//! Laplace operators: each builds a pair (W, M) for the generalized eigenproblem
//! W φ = λ M φ, W symmetric positive semi-definite, M diagonal positive.

use faer::sparse::SparseColMat;

/// A discretised Laplace operator as the pair the eigensolver takes.
#[derive(Debug, Clone)]
pub struct LaplaceOperator {
    /// Stiffness W (n × n, symmetric positive semi-definite, both triangles stored).
    pub stiffness: SparseColMat<usize, f64>,
    /// Diagonal of the mass matrix M (n entries, all > 0).
    pub mass: Vec<f64>,
}

pub mod cloud;
pub mod gl;
pub mod intrinsic;
pub mod klbo;
pub mod lbo;
pub mod mflo;
pub mod pbmht;
pub mod pcdl;
pub mod tufted;
pub mod tufted_cloud;
pub mod wgl;
