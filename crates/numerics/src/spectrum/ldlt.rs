//! Shifted sparse LDLᵀ factorisations K(σ) = W − σM sharing one symbolic analysis.
//!
//! The sparsity pattern of W − σM does not depend on σ, so one AMD ordering and one
//! supernodal symbolic factorisation (faer, `SupernodalThreshold::FORCE_SUPERNODAL`) serve
//! every shift. Each shift then costs one numeric LDLᵀ (`factorize_numeric_ldlt`, no
//! pivoting). The inertia of K(σ), i.e. the number of eigenvalues of W φ = λ M φ below σ
//! (Sylvester's law), is the number of negative entries of D, read from the diagonal of
//! every supernode's top block. Solves with several right-hand sides at once are
//! hand-written over the supernodes (rows of the right-hand-side block contiguous), which
//! reads the factor once per block instead of once per vector.

use super::EigenError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::{LdltError, LdltRegularization};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_unit_lower_triangular_in_place, solve_unit_upper_triangular_in_place,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::supernodal::{
    SupernodalLdltRef, SupernodeRef, SymbolicSupernodalCholesky,
};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, MatMut, MatRef, Par, Side};

/// Pivots with |d| below this fraction of the largest |diagonal entry| of K(σ) count as
/// (numerically) zero: the shift then sits on an eigenvalue and is nudged.
pub(crate) const PIVOT_GUARD: f64 = 1e-13;

/// The pattern of the lower triangle of W plus the full diagonal, the positions of the
/// diagonal entries, and the shared symbolic factorisation.
pub(crate) struct ShiftedSystem<'a> {
    /// Lower triangle of W with every diagonal entry present (values of W).
    lower: SparseColMat<usize, f64>,
    /// Index into `lower`'s value array of entry (j, j), per column j.
    diag_pos: Vec<usize>,
    mass: &'a [f64],
    symbolic: SymbolicCholesky<usize>,
    /// perm_fwd\[i\] = original index of permuted row i.
    pub(crate) perm_fwd: Vec<usize>,
    /// Largest |W_jj|, for the pivot guard.
    w_diag_max: f64,
    m_max: f64,
}

/// One numeric factorisation K(σ) = P (L D Lᵀ) Pᵀ.
pub(crate) struct ShiftedFactor {
    /// The shift actually factorised (after any nudge).
    pub(crate) shift: f64,
    values: Vec<f64>,
    /// Number of negative pivots = number of eigenvalues < shift.
    pub(crate) inertia: usize,
    /// Smallest |pivot| relative to the largest |diagonal entry| of K(σ).
    pub(crate) min_pivot_ratio: f64,
    /// How many times the shift had to be nudged.
    pub(crate) nudges: usize,
}

impl<'a> ShiftedSystem<'a> {
    /// Build the lower-triangular pattern and run the symbolic analysis (AMD ordering,
    /// forced supernodal).
    pub(crate) fn new(
        stiffness: &SparseColMat<usize, f64>,
        mass: &'a [f64],
    ) -> Result<Self, EigenError> {
        let n = mass.len();
        let sym = stiffness.symbolic();
        let mut triplets = Vec::with_capacity(stiffness.compute_nnz() / 2 + 2 * n);
        for j in 0..n {
            triplets.push(Triplet::new(j, j, 0.0));
            for (&i, &v) in sym
                .row_idx_of_col_raw(j)
                .iter()
                .zip(stiffness.val_of_col(j))
            {
                if i >= j {
                    triplets.push(Triplet::new(i, j, v));
                }
            }
        }
        let lower = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| EigenError::Factorization(format!("assembling W − σM: {e:?}")))?;
        let mut diag_pos = vec![0usize; n];
        let mut w_diag_max = 0.0f64;
        {
            let ls = lower.symbolic();
            let col_ptr = ls.col_ptr();
            for (j, pos) in diag_pos.iter_mut().enumerate() {
                let rows = ls.row_idx_of_col_raw(j);
                let local = rows.iter().position(|&i| i == j).ok_or_else(|| {
                    EigenError::Factorization(format!("diagonal entry {j} missing"))
                })?;
                *pos = col_ptr[j] + local;
                w_diag_max = w_diag_max.max(lower.val()[*pos].abs());
            }
        }
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(
            lower.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            params,
        )
        .map_err(|e| EigenError::Factorization(format!("symbolic analysis: {e:?}")))?;
        let perm_fwd = match symbolic.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..n).collect(),
        };
        if !matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)) {
            return Err(EigenError::Factorization(
                "symbolic analysis did not produce a supernodal structure".into(),
            ));
        }
        let m_max = mass.iter().fold(0.0f64, |a, &b| a.max(b));
        Ok(Self {
            lower,
            diag_pos,
            mass,
            symbolic,
            perm_fwd,
            w_diag_max,
            m_max,
        })
    }

    pub(crate) fn n(&self) -> usize {
        self.mass.len()
    }

    /// Number of stored entries of L (including the dense supernode blocks).
    pub(crate) fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    fn supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            // `new` refuses any other structure.
            SymbolicCholeskyRaw::Simplicial(_) => unreachable!("checked in ShiftedSystem::new"),
        }
    }

    /// Factorise K(σ) once, without any guard. Returns the values, inertia and the
    /// smallest relative pivot, or the index of an exactly zero pivot.
    fn try_factor(&self, shift: f64) -> Result<(Vec<f64>, usize, f64), usize> {
        let mut k = self.lower.clone();
        let mut scale = 0.0f64;
        {
            let vals = k.val_mut();
            for (j, &pos) in self.diag_pos.iter().enumerate() {
                vals[pos] -= shift * self.mass[j];
                scale = scale.max(vals[pos].abs());
            }
        }
        let scale = scale.max(self.w_diag_max).max(shift.abs() * self.m_max);
        let req = self
            .symbolic
            .factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default());
        let mut mem = MemBuffer::new(req);
        let stack = MemStack::new(&mut mem);
        let mut values = vec![0.0f64; self.symbolic.len_val()];
        let res = self.symbolic.factorize_numeric_ldlt(
            &mut values,
            k.as_ref(),
            Side::Lower,
            LdltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        );
        if let Err(LdltError::ZeroPivot { index }) = res {
            return Err(index);
        }
        let sn = self.supernodal();
        let fact = SupernodalLdltRef::new(sn, &values);
        let mut negatives = 0usize;
        let mut min_ratio = f64::INFINITY;
        let mut worst = 0usize;
        // A pivot is only suspect if it is also tiny against its own row's scale: with a
        // mass spanning many orders of magnitude (a KLBO whose weight is ε on most of the
        // surface) the rows of the small masses have entries ~1e-10 of the largest, and
        // their pivots are small against the global scale without σ being near an
        // eigenvalue.
        let local_ratio = |p: usize, d: f64| -> f64 {
            let o = self.perm_fwd.get(p).copied().unwrap_or(p);
            let w = self.lower.val()[self.diag_pos[o]];
            let row = (w - shift * self.mass[o])
                .abs()
                .max(w.abs())
                .max((shift * self.mass[o]).abs());
            d.abs() / row
        };
        let mut suspect = false;
        for s in 0..sn.n_supernodes() {
            let node = fact.supernode(s);
            let val = node.val();
            for c in 0..val.ncols() {
                let d = val[(c, c)];
                if !d.is_finite() {
                    return Err(node.start() + c);
                }
                if d < 0.0 {
                    negatives += 1;
                }
                let r = d.abs() / scale;
                if r < PIVOT_GUARD && local_ratio(node.start() + c, d) < PIVOT_GUARD {
                    suspect = true;
                }
                if r < min_ratio {
                    min_ratio = r;
                    worst = node.start() + c;
                }
            }
        }
        if suspect {
            return Err(worst);
        }
        Ok((values, negatives, min_ratio))
    }

    /// Factorise K(σ). A zero or tiny pivot (σ on or next to an eigenvalue) nudges the
    /// shift by `nudge_step` · 2^attempt (alternating sides) up to 6 times.
    pub(crate) fn factor(&self, shift: f64, nudge_step: f64) -> Result<ShiftedFactor, EigenError> {
        let mut last_index = 0usize;
        for attempt in 0..7usize {
            let s = if attempt == 0 {
                shift
            } else {
                let mag = nudge_step * (1u64 << (attempt - 1)) as f64;
                if attempt % 2 == 1 {
                    shift + mag
                } else {
                    shift - mag
                }
            };
            match self.try_factor(s) {
                Ok((values, inertia, min_pivot_ratio)) => {
                    return Ok(ShiftedFactor {
                        shift: s,
                        values,
                        inertia,
                        min_pivot_ratio,
                        nudges: attempt,
                    });
                }
                Err(index) => last_index = index,
            }
        }
        Err(EigenError::ZeroPivot {
            shift,
            index: self.perm_fwd.get(last_index).copied().unwrap_or(last_index),
        })
    }

    /// Solve K(σ) X = B in permuted coordinates for `p` right-hand sides stored row-major
    /// in `x` (row i = x\[i·p .. (i+1)·p\]), in place.
    pub(crate) fn solve_rows(&self, factor: &ShiftedFactor, x: &mut [f64], p: usize) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
            // `solve_rows_avx2`'s target feature.
            unsafe { solve_rows_avx2(self.supernodal(), &factor.values, x, p) };
            return;
        }
        solve_rows_dispatch(self.supernodal(), &factor.values, x, p);
    }
}

/// The substitutions compiled for AVX2 (the crate's baseline target is x86-64 SSE2; the
/// row updates of length p are the inner loops of the solve). Same operations in the same
/// order as the baseline (no FMA contraction), so the result does not depend on the path.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn solve_rows_avx2(
    sn: &SymbolicSupernodalCholesky<usize>,
    values: &[f64],
    x: &mut [f64],
    p: usize,
) {
    solve_rows_dispatch(sn, values, x, p);
}

#[inline(always)]
fn solve_rows_dispatch(
    sn: &SymbolicSupernodalCholesky<usize>,
    values: &[f64],
    x: &mut [f64],
    p: usize,
) {
    // Specialise the common block size so the inner loops have a constant length.
    match p {
        8 => solve_rows_impl(sn, values, x, 8),
        4 => solve_rows_impl(sn, values, x, 4),
        _ => solve_rows_impl(sn, values, x, p),
    }
}

#[inline(always)]
fn axpy_row(dst: &mut [f64], a: f64, src: &[f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d -= a * s;
    }
}

/// Supernodes at least this wide are solved with dense kernels (faer's unit-triangular
/// solve on the supernode's diagonal block, one GEMM for its off-diagonal rows); narrower
/// ones with row updates, where a kernel call would cost more than it saves.
const DENSE_SUPERNODE: usize = 16;

#[inline(always)]
fn solve_rows_impl(
    sn: &SymbolicSupernodalCholesky<usize>,
    values: &[f64],
    x: &mut [f64],
    p: usize,
) {
    let fact = SupernodalLdltRef::new(sn, values);
    let ns = sn.n_supernodes();
    let max_rows = (0..ns)
        .map(|s| fact.supernode(s).pattern().len())
        .max()
        .unwrap_or(0);
    let mut tmp = vec![0.0f64; max_rows * p];
    // Forward: L y = b.
    for s in 0..ns {
        forward_supernode(fact.supernode(s), x, p, &mut tmp);
    }
    // Diagonal: z = D⁻¹ y.
    for s in 0..ns {
        let node = fact.supernode(s);
        let start = node.start();
        let val = node.val();
        for c in 0..val.ncols() {
            let inv = 1.0 / val[(c, c)];
            for v in &mut x[(start + c) * p..(start + c + 1) * p] {
                *v *= inv;
            }
        }
    }
    // Backward: Lᵀ x = z.
    let mut acc = vec![0.0f64; p];
    for s in (0..ns).rev() {
        backward_supernode(fact.supernode(s), x, p, &mut tmp, &mut acc);
    }
}

/// The rows of supernode `node` in the row-major `x` (its w × p block, as a matrix) and
/// every row after them.
#[inline(always)]
fn split_block<'x>(
    node: &SupernodeRef<'_, usize, f64>,
    x: &'x mut [f64],
    p: usize,
) -> (MatMut<'x, f64>, &'x mut [f64]) {
    let (start, w) = (node.start(), node.val().ncols());
    let (head, tail) = x.split_at_mut((start + w) * p);
    let block = MatMut::from_row_major_slice_mut(&mut head[start * p..], w, p);
    (block, tail)
}

/// Column `c` of a supernode's values: the diagonal block's column, then the
/// off-diagonal rows'.
#[inline(always)]
fn supernode_column<'a>(node: &SupernodeRef<'a, usize, f64>, c: usize) -> &'a [f64] {
    node.val()
        .col(c)
        .try_as_col_major()
        .expect("supernode columns are contiguous")
        .as_slice()
}

/// The forward substitution L y = b over one supernode's columns.
#[inline(always)]
fn forward_supernode(node: SupernodeRef<'_, usize, f64>, x: &mut [f64], p: usize, tmp: &mut [f64]) {
    let (start, pattern, val) = (node.start(), node.pattern(), node.val());
    let w = val.ncols();
    if w >= DENSE_SUPERNODE {
        let nr = pattern.len();
        let (mut xs, tail) = split_block(&node, x, p);
        solve_unit_lower_triangular_in_place(val.subrows(0, w), xs.rb_mut(), Par::Seq);
        if nr > 0 {
            let t = MatMut::from_row_major_slice_mut(&mut tmp[..nr * p], nr, p);
            let l21 = val.subrows(w, nr);
            matmul(t, Accum::Replace, l21, xs.rb(), 1.0, Par::Seq);
            for (idx, &r) in pattern.iter().enumerate() {
                let off = (r - start - w) * p;
                axpy_row(&mut tail[off..off + p], 1.0, &tmp[idx * p..(idx + 1) * p]);
            }
        }
        return;
    }
    for c in 0..w {
        let col = supernode_column(&node, c);
        let (head, tail) = x.split_at_mut((start + c + 1) * p);
        let xc = &head[(start + c) * p..];
        for i in c + 1..w {
            let l = col[i];
            axpy_row(&mut tail[(i - c - 1) * p..(i - c) * p], l, xc);
        }
        for (idx, &r) in pattern.iter().enumerate() {
            let l = col[w + idx];
            // r > start + c always (rows below the supernode).
            let off = (r - start - c - 1) * p;
            axpy_row(&mut tail[off..off + p], l, xc);
        }
    }
}

/// The backward substitution Lᵀ x = z over one supernode's columns, last first; `acc`
/// holds one row.
#[inline(always)]
fn backward_supernode(
    node: SupernodeRef<'_, usize, f64>,
    x: &mut [f64],
    p: usize,
    tmp: &mut [f64],
    acc: &mut [f64],
) {
    let (start, pattern, val) = (node.start(), node.pattern(), node.val());
    let w = val.ncols();
    if w >= DENSE_SUPERNODE {
        let nr = pattern.len();
        let (mut xs, tail) = split_block(&node, x, p);
        if nr > 0 {
            for (idx, &r) in pattern.iter().enumerate() {
                let off = (r - start - w) * p;
                tmp[idx * p..(idx + 1) * p].copy_from_slice(&tail[off..off + p]);
            }
            let g = MatRef::from_row_major_slice(&tmp[..nr * p], nr, p);
            let l21t = val.subrows(w, nr).transpose();
            matmul(xs.rb_mut(), Accum::Add, l21t, g, -1.0, Par::Seq);
        }
        let l11t = val.subrows(0, w).transpose();
        solve_unit_upper_triangular_in_place(l11t, xs.rb_mut(), Par::Seq);
        return;
    }
    for c in (0..w).rev() {
        let col = supernode_column(&node, c);
        acc.iter_mut().for_each(|a| *a = 0.0);
        for (idx, &r) in pattern.iter().enumerate() {
            let l = col[w + idx];
            let src = &x[r * p..(r + 1) * p];
            for (a, s) in acc.iter_mut().zip(src) {
                *a += l * s;
            }
        }
        for i in c + 1..w {
            let l = col[i];
            let src = &x[(start + i) * p..(start + i + 1) * p];
            for (a, s) in acc.iter_mut().zip(src) {
                *a += l * s;
            }
        }
        for (v, a) in x[(start + c) * p..(start + c + 1) * p]
            .iter_mut()
            .zip(&*acc)
        {
            *v -= a;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::test_support::path_laplacian as path;

    #[test]
    fn inertia_counts_eigenvalues_below_the_shift() {
        let n = 40;
        let w = path(n);
        let m = vec![1.0; n];
        let sys = ShiftedSystem::new(&w, &m).unwrap();
        let exact: Vec<f64> = (0..n)
            .map(|j| 2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos())
            .collect();
        for &s in &[-0.1, 0.05, 0.5, 1.3, 2.7, 3.99, 4.5] {
            let f = sys.factor(s, 1e-6).unwrap();
            let want = exact.iter().filter(|&&l| l < f.shift).count();
            assert_eq!(f.inertia, want, "shift {s}");
        }
    }

    /// A fixed n × p right-hand side b (original row order, row-major), and the solution
    /// of the factored system for it, permuted into the factor's order and back.
    fn solve_test_rows(
        sys: &ShiftedSystem<'_>,
        f: &ShiftedFactor,
        p: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let n = sys.perm_fwd.len();
        let b: Vec<f64> = (0..n * p).map(|t| ((t * 7919) % 13) as f64 - 6.0).collect();
        let mut x = vec![0.0; n * p];
        for i in 0..n {
            let o = sys.perm_fwd[i];
            x[i * p..(i + 1) * p].copy_from_slice(&b[o * p..(o + 1) * p]);
        }
        sys.solve_rows(f, &mut x, p);
        let mut sol = vec![0.0; n * p];
        for i in 0..n {
            let o = sys.perm_fwd[i];
            sol[o * p..(o + 1) * p].copy_from_slice(&x[i * p..(i + 1) * p]);
        }
        (b, sol)
    }

    #[test]
    fn multi_rhs_solve_matches_the_matrix() {
        let n = 30;
        let w = path(n);
        let m: Vec<f64> = (0..n).map(|i| 1.0 + 0.1 * i as f64).collect();
        let sys = ShiftedSystem::new(&w, &m).unwrap();
        let sigma = 0.37;
        let f = sys.factor(sigma, 1e-6).unwrap();
        let p = 3;
        // Right-hand sides in original coordinates, then permute: x_perm[i] = b[fwd[i]].
        let (b, sol) = solve_test_rows(&sys, &f, p);
        // Check (W − σM) sol = b.
        for c in 0..p {
            for i in 0..n {
                let mut r = -sigma * m[i] * sol[i * p + c];
                for j in 0..n {
                    let wij = if i == j {
                        if i == 0 || i == n - 1 { 1.0 } else { 2.0 }
                    } else if i.abs_diff(j) == 1 {
                        -1.0
                    } else {
                        0.0
                    };
                    r += wij * sol[j * p + c];
                }
                assert!((r - b[i * p + c]).abs() < 1e-10, "row {i} rhs {c}: {r}");
            }
        }
    }

    #[test]
    fn multi_rhs_solve_with_wide_supernodes() {
        // 2D grid Laplacian (32 × 32): its top separators give supernodes wider than
        // DENSE_SUPERNODE, so the dense-kernel path of the solve is exercised.
        let (nx, ny) = (32usize, 32usize);
        let n = nx * ny;
        let mut t = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let a = i * ny + j;
                let mut deg = 0.0;
                for (di, dj) in [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii >= 0 && jj >= 0 && (ii as usize) < nx && (jj as usize) < ny {
                        t.push(Triplet::new(a, ii as usize * ny + jj as usize, -1.0));
                        deg += 1.0;
                    }
                }
                t.push(Triplet::new(a, a, deg));
            }
        }
        let w = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        let m: Vec<f64> = (0..n).map(|i| 1.0 + 0.3 * ((i * 13) % 7) as f64).collect();
        let sys = ShiftedSystem::new(&w, &m).unwrap();
        let widest = {
            let sn = sys.supernodal();
            let fact_len = sys.factor_len();
            let vals = vec![0.0; fact_len];
            let f = SupernodalLdltRef::new(sn, &vals);
            (0..sn.n_supernodes())
                .map(|s| f.supernode(s).val().ncols())
                .max()
                .unwrap()
        };
        assert!(widest >= DENSE_SUPERNODE, "widest supernode {widest}");
        // An indefinite shift (about 40 eigenvalues below it).
        let sigma = 0.2;
        let f = sys.factor(sigma, 1e-6).unwrap();
        assert!(f.inertia > 10);
        for p in [8usize, 3] {
            let (b, sol) = solve_test_rows(&sys, &f, p);
            let sym = w.symbolic();
            let mut worst = 0.0f64;
            for c in 0..p {
                let mut r: Vec<f64> = (0..n).map(|i| -sigma * m[i] * sol[i * p + c]).collect();
                for j in 0..n {
                    for (&i, &v) in sym.row_idx_of_col_raw(j).iter().zip(w.val_of_col(j)) {
                        r[i] += v * sol[j * p + c];
                    }
                }
                for i in 0..n {
                    worst = worst.max((r[i] - b[i * p + c]).abs());
                }
            }
            assert!(worst < 1e-9, "p = {p}: max |K x − b| = {worst}");
        }
    }

    #[test]
    fn shift_on_an_eigenvalue_is_nudged() {
        // λ = 0 is an eigenvalue of the path Laplacian: K(0) is singular.
        let n = 10;
        let w = path(n);
        let m = vec![1.0; n];
        let sys = ShiftedSystem::new(&w, &m).unwrap();
        let f = sys.factor(0.0, 1e-4).unwrap();
        assert!(f.nudges >= 1);
        assert_ne!(f.shift, 0.0);
        assert_eq!(f.inertia, usize::from(f.shift > 0.0));
    }
}
