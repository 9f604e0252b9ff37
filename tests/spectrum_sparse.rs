//! Accuracy tests of the sparse generalized eigensolver against operators with closed-form
//! spectra (finite-difference Neumann Laplacians with lumped mass, path/cycle graphs) and
//! against the dense reference solver.
//!
//! The k = 300 test on ~10K unknowns is `#[ignore]`d; run it with
//! `cargo test --test spectrum_sparse -- --ignored`.

use faer::sparse::{SparseColMat, Triplet};
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use shapeprint::spectrum::{
    EigenMethod, EigenOptions, Spectrum, orthogonality_error, residuals, smallest_eigenpairs,
};
use std::f64::consts::PI;

/// Neumann FD Laplacian of an nx × ny (× nz) cell-centred grid with spacings h:
/// W = Σ_axes (1/h_a²)·L_path ⊗ …, scaled by the cell volume; M = cell volume · I.
/// Eigenvalues of W φ = λ M φ: Σ_a (2 − 2cos(π i_a / n_a)) / h_a².
fn grid(dims: &[(usize, f64)]) -> (SparseColMat<usize, f64>, Vec<f64>) {
    let n: usize = dims.iter().map(|d| d.0).product();
    let vol: f64 = dims.iter().map(|d| d.1).product();
    let mut strides = vec![1usize; dims.len()];
    for a in 1..dims.len() {
        strides[a] = strides[a - 1] * dims[a - 1].0;
    }
    let mut t = Vec::new();
    for idx in 0..n {
        let mut diag = 0.0;
        for (a, &(na, ha)) in dims.iter().enumerate() {
            let coord = (idx / strides[a]) % na;
            let wgt = vol / (ha * ha);
            if coord + 1 < na {
                t.push(Triplet::new(idx, idx + strides[a], -wgt));
                t.push(Triplet::new(idx + strides[a], idx, -wgt));
                diag += wgt;
            }
            if coord > 0 {
                diag += wgt;
            }
        }
        t.push(Triplet::new(idx, idx, diag));
    }
    (
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap(),
        vec![vol; n],
    )
}

fn grid_eigenvalues(dims: &[(usize, f64)], k: usize) -> Vec<f64> {
    let mut all = vec![0.0f64];
    for &(na, ha) in dims {
        let axis: Vec<f64> = (0..na)
            .map(|i| (2.0 - 2.0 * (PI * i as f64 / na as f64).cos()) / (ha * ha))
            .collect();
        let mut next = Vec::with_capacity(all.len() * na);
        for &a in &all {
            for &b in &axis {
                next.push(a + b);
            }
        }
        all = next;
    }
    all.sort_by(|a, b| a.total_cmp(b));
    all.truncate(k);
    all
}

/// Block-diagonal union of two operators.
fn union(
    a: &(SparseColMat<usize, f64>, Vec<f64>),
    b: &(SparseColMat<usize, f64>, Vec<f64>),
) -> (SparseColMat<usize, f64>, Vec<f64>) {
    let na = a.1.len();
    let n = na + b.1.len();
    let mut t = Vec::new();
    for (off, m) in [(0usize, &a.0), (na, &b.0)] {
        let sym = m.symbolic();
        for j in 0..m.ncols() {
            for (&i, &v) in sym.row_idx_of_col_raw(j).iter().zip(m.val_of_col(j)) {
                t.push(Triplet::new(i + off, j + off, v));
            }
        }
    }
    let mut mass = a.1.clone();
    mass.extend_from_slice(&b.1);
    (SparseColMat::try_new_from_triplets(n, n, &t).unwrap(), mass)
}

fn sparse_opts() -> EigenOptions {
    EigenOptions {
        dense_below: 0,
        verify_orthogonality: true,
        ..Default::default()
    }
}

/// Residuals (relative, absolute below `floor`) and M-orthonormality of every pair.
fn check_pairs(w: &SparseColMat<usize, f64>, m: &[f64], s: &Spectrum, floor: f64) {
    let res = residuals(w, m, s, floor);
    for (i, r) in res.iter().enumerate() {
        assert!(*r <= 1e-8, "pair {i} (λ = {}): residual {r}", s.values[i]);
    }
    let orth = orthogonality_error(m, s.vectors.as_ref());
    assert!(orth <= 1e-8, "‖ΦᵀMΦ − I‖max = {orth}");
    for w2 in s.values.windows(2) {
        assert!(w2[0] <= w2[1], "not ascending");
    }
}

fn check_values(got: &[f64], want: &[f64], rtol: f64) {
    assert_eq!(got.len(), want.len());
    let scale = want.last().copied().unwrap_or(1.0).abs().max(1e-300);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let err = (g - w).abs() / w.abs().max(1e-3 * scale);
        assert!(err <= rtol, "λ{i} = {g}, exact {w} (rel err {err})");
    }
}

/// Multiplicities: group eigenvalues that agree to 1e-9 relative.
fn multiplicities(v: &[f64]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i + 1;
        while j < v.len() && (v[j] - v[i]).abs() <= 1e-9 * v[i].abs().max(1e-9) {
            j += 1;
        }
        out.push(j - i);
        i = j;
    }
    out
}

#[test]
fn rectangle_grid_matches_closed_form() {
    let dims = [(60, 2.0 / 60.0), (40, 1.0 / 40.0)];
    let (w, m) = grid(&dims);
    let k = 60;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    assert_eq!(info.method, EigenMethod::SparseSlicing);
    let exact = grid_eigenvalues(&dims, k);
    check_values(&s.values, &exact, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
    assert!(info.max_residual <= 1e-8);
    assert!(info.orthogonality_error.unwrap() <= 1e-8);
    assert!(
        info.slices.len() >= 2,
        "expected several slices, got {}",
        info.slices.len()
    );
    for sl in &info.slices {
        assert_eq!(sl.found, sl.expected, "slice {sl:?}");
    }
}

#[test]
fn square_grid_double_eigenvalues_are_all_found() {
    let dims = [(45, 1.0 / 45.0), (45, 1.0 / 45.0)];
    let (w, m) = grid(&dims);
    let k = 80;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let exact = grid_eigenvalues(&dims, k);
    check_values(&s.values, &exact, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
    // The last exact group may be cut by k: compare all full groups.
    let mg = multiplicities(&s.values);
    let me = multiplicities(&exact);
    assert_eq!(mg[..mg.len() - 1], me[..me.len() - 1]);
    assert!(me.contains(&2));
}

#[test]
fn cube_grid_triple_eigenvalues_are_all_found() {
    let dims = [(14, 1.0 / 14.0), (14, 1.0 / 14.0), (14, 1.0 / 14.0)];
    let (w, m) = grid(&dims);
    let k = 50;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let exact = grid_eigenvalues(&dims, k);
    check_values(&s.values, &exact, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
    let mg = multiplicities(&s.values);
    let me = multiplicities(&exact);
    assert_eq!(mg[..mg.len() - 1], me[..me.len() - 1]);
    assert!(me.contains(&3));
}

#[test]
fn path_and_cycle_graphs_match_closed_form() {
    // Path: 2 − 2cos(πj/n); cycle: 2 − 2cos(2πj/n) (each j ≠ 0 twice).
    let n = 1500;
    let mut tp = Vec::new();
    let mut tc = Vec::new();
    for i in 0..n {
        let deg = if i == 0 || i == n - 1 { 1.0 } else { 2.0 };
        tp.push(Triplet::new(i, i, deg));
        tc.push(Triplet::new(i, i, 2.0));
        let j = (i + 1) % n;
        if i + 1 < n {
            tp.push(Triplet::new(i, j, -1.0));
            tp.push(Triplet::new(j, i, -1.0));
        }
        tc.push(Triplet::new(i, j, -1.0));
        tc.push(Triplet::new(j, i, -1.0));
    }
    let m = vec![1.0; n];
    let k = 40;
    let path = SparseColMat::try_new_from_triplets(n, n, &tp).unwrap();
    let (s, info) = smallest_eigenpairs(&path, &m, k, &sparse_opts()).unwrap();
    let exact: Vec<f64> = (0..k)
        .map(|j| 2.0 - 2.0 * (PI * j as f64 / n as f64).cos())
        .collect();
    check_values(&s.values, &exact, 1e-8);
    check_pairs(&path, &m, &s, info.residual_floor);

    let cycle = SparseColMat::try_new_from_triplets(n, n, &tc).unwrap();
    let (s, info) = smallest_eigenpairs(&cycle, &m, k, &sparse_opts()).unwrap();
    let mut exact: Vec<f64> = (0..n)
        .map(|j| 2.0 - 2.0 * (2.0 * PI * j as f64 / n as f64).cos())
        .collect();
    exact.sort_by(|a, b| a.total_cmp(b));
    exact.truncate(k);
    check_values(&s.values, &exact, 1e-8);
    check_pairs(&cycle, &m, &s, info.residual_floor);
}

#[test]
fn disconnected_operator_has_a_double_zero_eigenvalue() {
    let a = grid(&[(30, 1.0 / 30.0), (20, 1.0 / 20.0)]);
    let b = grid(&[(25, 1.0 / 25.0), (25, 1.0 / 25.0)]);
    let (w, m) = union(&a, &b);
    let k = 40;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let mut exact = grid_eigenvalues(&[(30, 1.0 / 30.0), (20, 1.0 / 20.0)], k);
    exact.extend(grid_eigenvalues(&[(25, 1.0 / 25.0), (25, 1.0 / 25.0)], k));
    exact.sort_by(|a, b| a.total_cmp(b));
    exact.truncate(k);
    assert!(
        s.values[0].abs() < 1e-9 && s.values[1].abs() < 1e-9,
        "{:?}",
        &s.values[..3]
    );
    assert!(s.values[2] > 1.0);
    check_values(&s.values, &exact, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
}

#[test]
fn badly_scaled_mass_stays_accurate() {
    // W φ = λ M φ with M spanning 1e-8 … 1 (the KLBO case): compare with the dense
    // reference (an independent algorithm: one dense Cholesky, no slicing, no Lanczos).
    let (w, _) = grid(&[(30, 1.0 / 30.0), (25, 1.0 / 25.0)]);
    let n = w.nrows();
    let mut rng = shapeprint::rng::Rng::seed_from(7);
    let m: Vec<f64> = (0..n).map(|_| 10f64.powf(-8.0 * rng.uniform())).collect();
    let k = 60;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let d = smallest_eigenpairs_dense(&w, &m, k).unwrap();
    // The dense reference (shift-invert form, refined in the original coordinates) is
    // accurate on such masses too: both must agree to 1e-9 relative.
    check_values(&s.values, &d.values, 1e-9);
    // W·1 = 0 exactly: λ0 = 0, which the sparse solver finds to near machine precision.
    assert!(
        s.values[0].abs() <= 1e-10 * s.values[k - 1],
        "λ0 = {}",
        s.values[0]
    );
    check_pairs(&w, &m, &s, info.residual_floor);
    check_pairs(&w, &m, &d, info.residual_floor);
}

#[test]
fn agrees_with_dense_solver_near_half_the_spectrum() {
    // k just below n/2 stays on the sparse path (dense_below = 0).
    let dims = [(24, 1.0 / 24.0), (30, 1.0 / 30.0)];
    let (w, _) = grid(&dims);
    let n = w.nrows();
    let m: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.5 * ((i * 37) % 11) as f64 / 11.0)
        .collect();
    let k = n / 2 - 1;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    assert_eq!(info.method, EigenMethod::SparseSlicing);
    let d = smallest_eigenpairs_dense(&w, &m, k).unwrap();
    check_values(&s.values, &d.values, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
    // And the automatic dense fallback at k ≥ n/2 gives the dense answer.
    let (s2, info2) = smallest_eigenpairs(&w, &m, n / 2, &EigenOptions::default()).unwrap();
    assert_eq!(info2.method, EigenMethod::Dense);
    check_values(&s2.values[..k], &d.values, 1e-12);
}

#[test]
fn same_seed_gives_bitwise_identical_results() {
    let (w, m) = grid(&[(40, 1.0 / 40.0), (35, 1.0 / 35.0)]);
    let k = 50;
    let (a, _) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let (b, _) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    assert_eq!(
        a.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    for j in 0..k {
        for i in 0..w.nrows() {
            assert_eq!(a.vectors[(i, j)].to_bits(), b.vectors[(i, j)].to_bits());
        }
    }
    // A single-threaded pool gives the same bits as the default pool.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (c, _) = pool.install(|| smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap());
    assert_eq!(
        a.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        c.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn invalid_options_are_rejected() {
    let (w, m) = grid(&[(10, 0.1), (10, 0.1)]);
    let bad = EigenOptions {
        block_size: 0,
        ..Default::default()
    };
    assert!(smallest_eigenpairs(&w, &m, 5, &bad).is_err());
    let bad = EigenOptions {
        tol: 0.0,
        ..Default::default()
    };
    assert!(smallest_eigenpairs(&w, &m, 5, &bad).is_err());
}

#[test]
#[ignore = "k = 300 on 10K unknowns: a few seconds in release; run with --ignored"]
fn k300_on_10k_unknowns() {
    let dims = [(125, 2.0 / 125.0), (80, 1.3 / 80.0)];
    let (w, m) = grid(&dims);
    let k = 300;
    let (s, info) = smallest_eigenpairs(&w, &m, k, &sparse_opts()).unwrap();
    let exact = grid_eigenvalues(&dims, k);
    check_values(&s.values, &exact, 1e-9);
    check_pairs(&w, &m, &s, info.residual_floor);
    eprintln!("{info:#?}");
}
