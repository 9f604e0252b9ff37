//! Options of the sparse eigensolver and the report it returns beside the spectrum.

use super::EigenError;
use serde::{Deserialize, Serialize};

/// Parameters of [`super::smallest_eigenpairs`]. None of these come from the thesis (which
/// uses Matlab's `eigs`); the defaults are those of shapeprint's feasibility study of the
/// solver (docs/eigensolver.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EigenOptions {
    /// Seed of the random starting blocks (slice `i` uses stream `i` of this seed).
    pub seed: u64,
    /// Number of spectrum slices; `None` = 2 for k ≤ 200 and 4 above (measured best on 2
    /// cores), reduced for small k so a slice holds at least ~2 blocks of eigenvalues.
    pub slices: Option<usize>,
    /// Block size of the block Lanczos iteration (6–8 best).
    pub block_size: usize,
    /// Relative residual a Ritz pair must reach: ‖Wφ − λMφ‖ ≤ tol·|λ|·‖Mφ‖ (measured on the
    /// purified Ritz vector in the M^{-1/2}-scaled problem).
    pub tol: f64,
    /// Problems with n below this use the dense solver.
    pub dense_below: usize,
    /// Where both slicings give up on a pencil, problems with n up to this are solved by
    /// the dense solver (O(n³): 5,000 takes about a minute on 2 cores).
    pub dense_fallback_below: usize,
    /// Rayleigh–Ritz starts once the basis exceeds this multiple of the slice's count.
    pub rr_start_factor: f64,
    /// Rayleigh–Ritz every this many blocks after it started (with `rr_adaptive`: until
    /// two extractions give a convergence rate).
    pub rr_every: usize,
    /// Schedule the Rayleigh–Ritz extractions from the convergence rate of the slowest
    /// needed Ritz residual between the last two (1 to 2·`rr_every` blocks apart) instead of
    /// every `rr_every` blocks. Changes only when a slice checks for completion, not what
    /// completion requires.
    pub rr_adaptive: bool,
    /// A slice gives up when its basis exceeds this multiple of its count plus 12 blocks.
    pub max_basis_factor: f64,
    /// Compute ‖ΦᵀMΦ − I‖max over all k vectors at the end (an n·k² product: costs about
    /// as much as one slice's orthogonalisation, so off by default).
    pub verify_orthogonality: bool,
    /// Return the smallest pairs of an indefinite pencil too. By default a result whose
    /// smallest eigenvalue is below −1e-8 of the pencil's scale (max wᵢᵢ/mᵢ) is refused:
    /// W is then not positive semi-definite, which every Laplacian is.
    pub allow_indefinite: bool,
}

impl Default for EigenOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            slices: None,
            block_size: 8,
            tol: 1e-10,
            dense_below: 600,
            dense_fallback_below: 5000,
            rr_start_factor: 2.5,
            rr_every: 2,
            rr_adaptive: true,
            max_basis_factor: 8.0,
            verify_orthogonality: false,
            allow_indefinite: false,
        }
    }
}

impl EigenOptions {
    /// Reject values that cannot work.
    pub fn validate(&self) -> Result<(), EigenError> {
        let bad = |field: &'static str, value: String| EigenError::InvalidOption { field, value };
        if self.block_size == 0 || self.block_size > 64 {
            return Err(bad("block_size", self.block_size.to_string()));
        }
        if !(self.tol > 0.0 && self.tol < 1e-2) {
            return Err(bad("tol", self.tol.to_string()));
        }
        if self.slices == Some(0) || self.slices.is_some_and(|s| s > 256) {
            return Err(bad("slices", format!("{:?}", self.slices)));
        }
        if !(self.rr_start_factor.is_finite() && self.rr_start_factor >= 1.0) {
            return Err(bad("rr_start_factor", self.rr_start_factor.to_string()));
        }
        if self.rr_every == 0 {
            return Err(bad("rr_every", "0".into()));
        }
        if !(self.max_basis_factor.is_finite() && self.max_basis_factor >= self.rr_start_factor) {
            return Err(bad("max_basis_factor", self.max_basis_factor.to_string()));
        }
        Ok(())
    }
}

/// Which path produced the spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EigenMethod {
    /// Dense symmetric eigendecomposition (small n or k ≥ n/2).
    Dense,
    /// Spectrum slicing with shift-invert block Lanczos.
    SparseSlicing,
    /// Spectrum slicing with boundaries at decades of λ, after the uniform slicing gave up
    /// (`EigenInfo::fallback` says why).
    SparseDecadeSlicing,
    /// The dense solver after both slicings gave up (n ≤ `dense_fallback_below`).
    DenseFallback,
    /// W is diagonal: the pairs are w_ii/m_i and e_i/√m_i, in closed form.
    Diagonal,
}

/// Why the solver left its first path (see [`EigenMethod`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EigenFallback {
    /// The first path's error.
    pub reason: String,
    /// Errors of the further paths that also gave up, in order.
    pub also_failed: Vec<String>,
}

/// What one slice did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SliceInfo {
    /// Interval [lower, upper) of the slice (shifts actually factorised).
    pub lower: f64,
    pub upper: f64,
    /// Shift of the Lanczos iteration (after any nudge).
    pub shift: f64,
    /// Eigenvalues in the interval by inertia.
    pub expected: usize,
    /// Converged Ritz values found in the interval.
    pub found: usize,
    /// Final basis size (columns).
    pub basis_size: usize,
    /// Number of block steps (= sparse multi-RHS solves).
    pub steps: usize,
    /// Number of Rayleigh–Ritz extractions (convergence checks).
    pub rayleigh_ritz: usize,
    /// Of those, the ones with a dense eigendecomposition of the block tridiagonal matrix
    /// (the others computed only its eigenvalues and the last block rows of its
    /// eigenvectors, and found the slice incomplete).
    #[serde(default)]
    pub dense_extractions: usize,
    /// Largest estimated relative residual of the returned pairs (purified Ritz vectors,
    /// scaled problem).
    pub max_residual_estimate: f64,
    /// Smallest |pivot| / max|K_ii| of the slice's factorisation.
    pub min_pivot_ratio: f64,
    /// Blocks that needed a second Gram–Schmidt pass.
    pub second_passes: usize,
    /// Seconds (this slice's thread) in: numeric factorisation(s: the first slice may also
    /// factorise K(σ₀)), solves, orthogonalisation,
    /// Rayleigh–Ritz + Ritz vectors.
    pub factor_seconds: f64,
    pub solve_seconds: f64,
    pub orthogonalization_seconds: f64,
    pub rayleigh_ritz_seconds: f64,
    /// The slice's pairs got the inverse-iteration step of the refinement (always for the
    /// first slice; for the others only if the Rayleigh–Ritz of (W, M) on the Lanczos
    /// vectors missed `tol`).
    #[serde(default)]
    pub refined: bool,
    /// Seconds of the refinement in the original coordinates (Rayleigh–Ritz of (W, M) on the
    /// Lanczos vectors and its residual check; where needed one inverse-iteration step
    /// with the slice's factor and another Rayleigh–Ritz).
    pub refine_seconds: f64,
}

/// Wall-clock seconds of each phase.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimings {
    pub validate: f64,
    pub symbolic: f64,
    /// Bounding λ_k: factorisations at σ₀ and at the upper bound candidates.
    pub bounds: f64,
    /// Inertia at the interior slice boundaries.
    pub boundaries: f64,
    /// All slices (parallel), wall time.
    pub slices: f64,
    /// Cross-slice orthonormalisation and Rayleigh–Ritz.
    pub cross_slice: f64,
    /// Residual (and optional orthogonality) check and assembly of the output.
    pub finish: f64,
    pub total: f64,
}

/// Report of one solve, returned beside the spectrum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EigenInfo {
    pub method: EigenMethod,
    pub n: usize,
    pub k: usize,
    /// Lowest shift σ₀ (< 0, no eigenvalue below it) and the upper bound b with
    /// `count_below_upper` eigenvalues below it (≥ k).
    pub lower_bound: f64,
    pub upper_bound: f64,
    pub count_below_upper: usize,
    /// Weyl's-law estimate of λ_k (4πk / total mass) and how many inertia checks it took
    /// to bracket λ_k.
    pub weyl_estimate: f64,
    pub bound_attempts: usize,
    /// Per-slice reports (empty for the dense path).
    pub slices: Vec<SliceInfo>,
    /// Stored entries of the LDLᵀ factor (per shift).
    pub factor_entries: usize,
    /// Number of numeric factorisations.
    pub factorizations: usize,
    /// Shifts that had to be nudged off a (near) zero pivot.
    pub nudged_shifts: usize,
    /// Eigenpairs that sat in clusters across slice boundaries and were re-extracted by
    /// the cross-slice Rayleigh–Ritz, and how many duplicates it removed.
    pub cross_slice_pairs: usize,
    pub duplicates_removed: usize,
    /// Largest |φ_iᵀ M φ_j| between vectors of adjacent slices before the cross-slice step.
    pub cross_slice_overlap: f64,
    /// Largest relative residual ‖Wφ − λMφ‖ / (max(|λ|, λ_floor)·‖Mφ‖) of the output.
    pub max_residual: f64,
    /// The floor used for λ ≈ 0 in the residual (|σ₀|).
    pub residual_floor: f64,
    /// ‖ΦᵀMΦ − I‖max (when `verify_orthogonality`, always on the dense path).
    pub orthogonality_error: Option<f64>,
    pub timings: PhaseTimings,
    /// Set where the uniform slicing gave up on the pencil and another path produced the
    /// spectrum (`method` says which).
    #[serde(default)]
    pub fallback: Option<EigenFallback>,
}
