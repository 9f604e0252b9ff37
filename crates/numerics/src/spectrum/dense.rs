//! Dense reference solver for small problems: W φ = λ M φ through the eigenvalues of
//! L⁻¹ M L⁻ᵀ (W + cM = L Lᵀ), refined in the original coordinates.
//!
//! O(n³): meant for n up to a few thousand, as the fallback of the sparse solver
//! (small n, or k close to n) and as the reference in tests.

use super::lanczos::sym_eig;
use super::{EigenError, Spectrum};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, MatRef, Par, Side};

/// Check the shapes and values of a (W, M) pair.
pub fn validate(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
) -> Result<(), EigenError> {
    let (rows, cols) = (stiffness.nrows(), stiffness.ncols());
    if rows != cols || rows != mass.len() {
        return Err(EigenError::DimensionMismatch {
            rows,
            cols,
            mass: mass.len(),
        });
    }
    if k > rows {
        return Err(EigenError::TooManyEigenpairs { k, n: rows });
    }
    if let Some((index, &value)) = mass
        .iter()
        .enumerate()
        .find(|(_, m)| !(m.is_finite() && **m > 0.0))
    {
        return Err(EigenError::NonPositiveMass { index, value });
    }
    let sym = stiffness.symbolic();
    let mut diag_max = 0.0f64;
    for j in 0..cols {
        let rows_j = sym.row_idx_of_col_raw(j);
        let vals = stiffness.val_of_col(j);
        for (&i, v) in rows_j.iter().zip(vals) {
            if !v.is_finite() {
                return Err(EigenError::NonFiniteStiffness { row: i, col: j });
            }
            if i == j {
                diag_max = diag_max.max(v.abs());
            }
        }
    }
    check_symmetric(stiffness, 1e-14 * diag_max)
}

/// W must equal Wᵀ up to round-off (relative 1e-10, or `abs_tol`): the solvers read one
/// triangle only, so an asymmetric input would be solved as another matrix.
fn check_symmetric(stiffness: &SparseColMat<usize, f64>, abs_tol: f64) -> Result<(), EigenError> {
    let a = stiffness.as_ref();
    let sym = stiffness.symbolic();
    let entry = |r: usize, c: usize| -> f64 {
        let rows = sym.row_idx_of_col_raw(c);
        let vals = stiffness.val_of_col(c);
        // Sum duplicates, if any (rows are not required to be sorted here).
        rows.iter()
            .zip(vals)
            .filter(|(i, _)| **i == r)
            .map(|(_, v)| *v)
            .sum()
    };
    for j in 0..a.ncols() {
        for (&i, _) in sym
            .row_idx_of_col_raw(j)
            .iter()
            .zip(stiffness.val_of_col(j))
        {
            if i <= j {
                continue;
            }
            let (lower, upper) = (entry(i, j), entry(j, i));
            if (lower - upper).abs() > 1e-10 * lower.abs().max(upper.abs()) + abs_tol {
                return Err(EigenError::NotSymmetric {
                    row: j,
                    col: i,
                    upper,
                    lower,
                });
            }
        }
    }
    Ok(())
}

/// The `k` smallest eigenpairs of W φ = λ M φ (M diagonal), by a dense symmetric
/// eigendecomposition. Eigenvalues ascending; eigenvectors M-orthonormal.
///
/// Robust to badly scaled masses (entries spanning many orders of magnitude): the naive
/// standard form M^{-1/2} W M^{-1/2} has a norm ~ max W_ii / m_i, and a dense eigensolver's
/// absolute error ε·‖A‖ then swamps the small eigenvalues (λ₀ ≈ −1e4 was seen on KLBO
/// masses). Instead, with K = W + cM (c > 0, so K is positive definite) = L Lᵀ, the
/// eigenvalues ν = 1/(λ + c) of B = L⁻¹ M L⁻ᵀ are computed (‖B‖ = 1/(λ₀ + c): the smallest
/// λ are the largest ν, resolved to ε relative), φ = L⁻ᵀ u; then one step of inverse
/// iteration in the original coordinates (φ ← K⁻¹ M φ, which damps the error components
/// along the large-λ eigenvectors by (λ + c)/(λ_h + c)) and a Rayleigh–Ritz of (W, M) on the
/// k vectors give the returned pairs.
pub fn smallest_eigenpairs_dense(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
) -> Result<Spectrum, EigenError> {
    validate(stiffness, mass, k)?;
    let n = mass.len();
    if k == 0 {
        return Ok(Spectrum {
            values: Vec::new(),
            vectors: Mat::zeros(n, 0),
        });
    }
    let mut w = Mat::<f64>::zeros(n, n);
    let sym = stiffness.symbolic();
    let mut trace_w = 0.0f64;
    for j in 0..n {
        for (&i, &v) in sym
            .row_idx_of_col_raw(j)
            .iter()
            .zip(stiffness.val_of_col(j))
        {
            w[(i, j)] += v;
            if i == j {
                trace_w += v.abs();
            }
        }
    }
    // Symmetrise exactly so round-off in W cannot make the problem non-symmetric.
    for j in 0..n {
        for i in 0..j {
            let s = 0.5 * (w[(i, j)] + w[(j, i)]);
            w[(i, j)] = s;
            w[(j, i)] = s;
        }
    }
    // c ~ 1% of the mean eigenvalue tr(W)/tr(M): large enough for K to be safely definite,
    // small enough to resolve the low end of the spectrum.
    let trace_m: f64 = mass.iter().sum();
    let mut c = 1e-2 * trace_w / trace_m;
    if !(c.is_finite() && c > 0.0) {
        c = 1.0;
    }
    let mut factor = None;
    for _ in 0..30 {
        let mut kmat = w.clone();
        for i in 0..n {
            kmat[(i, i)] += c * mass[i];
        }
        if let Ok(llt) = kmat.llt(Side::Lower) {
            factor = Some(llt);
            break;
        }
        // W is semi-definite only up to round-off: move the shift further from it.
        c *= 10.0;
    }
    let llt = factor.ok_or(EigenError::DenseNoConvergence)?;
    let l = llt.L();
    // B = Y Yᵀ with Y = L⁻¹ M^{1/2}.
    let mut y = Mat::<f64>::from_fn(n, n, |i, j| if i == j { mass[i].sqrt() } else { 0.0 });
    solve_lower_triangular_in_place(l, y.as_mut(), Par::Seq);
    let mut b = Mat::<f64>::zeros(n, n);
    matmul(
        b.as_mut(),
        Accum::Replace,
        y.as_ref(),
        y.transpose(),
        1.0,
        Par::Seq,
    );
    drop(y);
    let evd = b
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| EigenError::DenseNoConvergence)?;
    let s = evd.S().column_vector();
    let u = evd.U();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &bb| s[bb].total_cmp(&s[a]));
    // φ = L⁻ᵀ u for the k largest ν, then one inverse-iteration step φ ← K⁻¹ M φ.
    let mut phi = Mat::<f64>::from_fn(n, k, |i, j| u[(i, order[j])]);
    solve_upper_triangular_in_place(l.transpose(), phi.as_mut(), Par::Seq);
    for j in 0..k {
        for i in 0..n {
            phi[(i, j)] *= mass[i];
        }
    }
    solve_lower_triangular_in_place(l, phi.as_mut(), Par::Seq);
    solve_upper_triangular_in_place(l.transpose(), phi.as_mut(), Par::Seq);
    let (values, vectors, dropped) =
        rayleigh_ritz_pencil(stiffness, mass, phi.as_ref(), 1e-14, Par::Seq);
    if dropped > 0 || values.len() != k || values.iter().any(|v| !v.is_finite()) {
        return Err(EigenError::DenseNoConvergence);
    }
    Ok(Spectrum { values, vectors })
}

/// Rayleigh–Ritz of the pencil (W, M) on the span of the columns of `phi` (original
/// coordinates, any scaling). The Gram matrix G = ΦᵀMΦ is diagonally normalised and
/// eigendecomposed; directions with a Gram eigenvalue below `drop_tol` (linearly dependent
/// columns, e.g. one eigenvector found twice) are dropped. Returns the Ritz values
/// ascending, the M-orthonormal Ritz vectors and the number of dropped directions.
pub(crate) fn rayleigh_ritz_pencil(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    phi: MatRef<'_, f64>,
    drop_tol: f64,
    par: Par,
) -> (Vec<f64>, Mat<f64>, usize) {
    let (n, r) = (phi.nrows(), phi.ncols());
    if r == 0 {
        return (Vec::new(), Mat::zeros(n, 0), 0);
    }
    let mut tmp = Mat::<f64>::from_fn(n, r, |i, j| mass[i] * phi[(i, j)]);
    let mut g = Mat::<f64>::zeros(r, r);
    matmul(
        g.as_mut(),
        Accum::Replace,
        phi.transpose(),
        tmp.as_ref(),
        1.0,
        par,
    );
    super::spmm::sparse_times_dense(stiffness, phi, tmp.as_mut(), par != Par::Seq);
    let mut h = Mat::<f64>::zeros(r, r);
    matmul(
        h.as_mut(),
        Accum::Replace,
        phi.transpose(),
        tmp.as_ref(),
        1.0,
        par,
    );
    drop(tmp);
    // Diagonal normalisation: columns of unit M-norm.
    let d: Vec<f64> = (0..r)
        .map(|j| {
            let x = g[(j, j)];
            if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 }
        })
        .collect();
    for a in 0..r {
        for b in 0..=a {
            let gs = 0.5 * (g[(a, b)] + g[(b, a)]) * d[a] * d[b];
            let hs = 0.5 * (h[(a, b)] + h[(b, a)]) * d[a] * d[b];
            g[(a, b)] = gs;
            g[(b, a)] = gs;
            h[(a, b)] = hs;
            h[(b, a)] = hs;
        }
    }
    let (mu, v) = sym_eig(g.as_ref());
    let kept: Vec<usize> = (0..r).filter(|&i| mu[i] > drop_tol).collect();
    let dropped = r - kept.len();
    // S0 = D V_kept Λ^{-1/2}: ΦS0 is M-orthonormal; then the Ritz problem S0ᵀ H S0.
    let s0 = Mat::<f64>::from_fn(r, kept.len(), |i, j| v[(i, kept[j])] / mu[kept[j]].sqrt());
    let mut hs0 = Mat::<f64>::zeros(r, kept.len());
    matmul(
        hs0.as_mut(),
        Accum::Replace,
        h.as_ref(),
        s0.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut c = Mat::<f64>::zeros(kept.len(), kept.len());
    matmul(
        c.as_mut(),
        Accum::Replace,
        s0.transpose(),
        hs0.as_ref(),
        1.0,
        Par::Seq,
    );
    for a in 0..kept.len() {
        for b in 0..a {
            let x = 0.5 * (c[(a, b)] + c[(b, a)]);
            c[(a, b)] = x;
            c[(b, a)] = x;
        }
    }
    let (theta, uu) = sym_eig(c.as_ref());
    let mut s = Mat::<f64>::zeros(r, kept.len());
    matmul(
        s.as_mut(),
        Accum::Replace,
        s0.as_ref(),
        uu.as_ref(),
        1.0,
        Par::Seq,
    );
    for i in 0..r {
        for j in 0..kept.len() {
            s[(i, j)] *= d[i];
        }
    }
    let mut out = Mat::<f64>::zeros(n, kept.len());
    matmul(out.as_mut(), Accum::Replace, phi, s.as_ref(), 1.0, par);
    (theta, out, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::test_support::path_laplacian;

    #[test]
    fn path_graph_eigenvalues_match_closed_form() {
        let n = 30;
        let w = path_laplacian(n);
        let m = vec![1.0; n];
        let s = smallest_eigenpairs_dense(&w, &m, 10).unwrap();
        for (j, &l) in s.values.iter().enumerate() {
            let exact = 2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos();
            assert!((l - exact).abs() < 1e-12, "λ{j} = {l}, exact {exact}");
        }
    }

    #[test]
    fn mass_scaling_divides_eigenvalues_and_vectors_are_m_orthonormal() {
        let n = 20;
        let w = path_laplacian(n);
        let m = vec![4.0; n];
        let s = smallest_eigenpairs_dense(&w, &m, 5).unwrap();
        for (j, &l) in s.values.iter().enumerate() {
            let exact = (2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos()) / 4.0;
            assert!((l - exact).abs() < 1e-12);
        }
        for a in 0..5 {
            for b in 0..5 {
                let dot: f64 = (0..n)
                    .map(|i| s.vectors[(i, a)] * m[i] * s.vectors[(i, b)])
                    .sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn badly_scaled_mass_planted_spectrum() {
        // Mass spanning 1e-8 … 1e2, ‖M^{-1/2} W M^{-1/2}‖ ~ 1e12: the naive standard form
        // loses ~1e-4 absolute on every eigenvalue (and produced spurious negative λ₀).
        let (n, r) = (150, 10);
        let (w, m, exact) = crate::spectrum::test_support::planted_bad_mass(n, r, 11);
        let k = r + 3;
        let s = smallest_eigenpairs_dense(&w, &m, k).unwrap();
        for i in 0..k {
            let err = (s.values[i] - exact[i]).abs() / exact[i].max(1.0);
            assert!(err <= 1e-9, "λ{i} = {}, planted {}", s.values[i], exact[i]);
        }
        let res = crate::spectrum::residuals(&w, &m, &s, 1.0);
        for (i, r) in res.iter().enumerate() {
            assert!(*r <= 1e-8, "pair {i}: residual {r}");
        }
        let orth = crate::spectrum::orthogonality_error(&m, s.vectors.as_ref());
        assert!(orth <= 1e-8, "‖ΦᵀMΦ − I‖max = {orth}");
        // The test discriminates: the naive standard form M^{-1/2} W M^{-1/2} misses the
        // planted eigenvalues by far more than the tolerance above.
        let mut a = Mat::<f64>::zeros(n, n);
        for j in 0..n {
            for (&i, &v) in w
                .symbolic()
                .row_idx_of_col_raw(j)
                .iter()
                .zip(w.val_of_col(j))
            {
                a[(i, j)] = v / (m[i] * m[j]).sqrt();
            }
        }
        let naive = a.self_adjoint_eigen(Side::Lower).unwrap();
        let sv = naive.S().column_vector();
        let worst = (0..r)
            .map(|i| (sv[i] - exact[i]).abs() / exact[i].max(1.0))
            .fold(0.0f64, f64::max);
        assert!(worst > 1e-7, "naive error only {worst}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let w = path_laplacian(4);
        assert!(matches!(
            smallest_eigenpairs_dense(&w, &[1.0; 3], 2),
            Err(EigenError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            smallest_eigenpairs_dense(&w, &[1.0, 0.0, 1.0, 1.0], 2),
            Err(EigenError::NonPositiveMass { index: 1, .. })
        ));
        assert!(matches!(
            smallest_eigenpairs_dense(&w, &[1.0; 4], 5),
            Err(EigenError::TooManyEigenpairs { k: 5, n: 4 })
        ));
    }
}
