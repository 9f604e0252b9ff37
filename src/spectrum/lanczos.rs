//! Shift-invert block Lanczos on one spectrum slice.
//!
//! Works on the symmetric standard form A = M^{-1/2} W M^{-1/2} in the permuted ordering of
//! the shared factorisation: the operator is T = (A − σI)^{-1} = D K(σ)^{-1} D with
//! D = M^{1/2} (permuted), so Euclidean orthonormality of the basis is M-orthonormality of
//! φ = D^{-1} y. Eigenvalues ν of T give λ = σ + 1/ν.
//!
//! Each step applies T to the newest block (one multi-RHS solve), runs the block three-term
//! recurrence, one full block Gram–Schmidt pass against the whole basis (a second pass only
//! for blocks whose norm collapsed below 1/√2, the "twice is enough" test), and a
//! rank-revealing QR of the block (deficient columns, i.e. an invariant subspace reached,
//! are replaced by random vectors orthogonal to the basis). Rayleigh–Ritz on the block
//! tridiagonal matrix runs every `rr_every` blocks once the basis exceeds
//! `rr_start_factor` × the slice's count; the slice stops when the converged Ritz values
//! inside [lower, upper) number exactly its inertia count.
//!
//! Ritz vectors are returned purified: z = T x = ν x + Q_{j+1} B_j s_j, for which the
//! residual is exact and cheap, ‖(A − λI) z‖ = ‖B_j s_j‖ / |ν|, i.e. relative residual
//! ‖B_j s_j‖ / (ν² |λ| ‖ẑ‖) after normalisation (ẑ = z/|ν|, ‖ẑ‖ ≥ 1).

use super::info::{EigenOptions, SliceInfo};
use super::ldlt::{ShiftedFactor, ShiftedSystem};
use crate::rng::Rng;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use std::time::Instant;

/// Converged pairs of one slice, in the permuted, M^{1/2}-scaled coordinates.
pub(crate) struct SliceResult {
    /// Unit-norm columns y (φ = D^{-1} y in permuted order), Ritz values ascending.
    pub vectors: Mat<f64>,
    pub info: SliceInfo,
    /// Found exactly the inertia count inside the slice.
    pub complete: bool,
}

/// Parameters of one slice.
pub(crate) struct SliceTask {
    pub index: usize,
    pub lower: f64,
    pub upper: f64,
    pub expected: usize,
    /// Eigenvalue magnitude below which residuals are taken absolute (|λ| ≈ 0).
    pub lambda_floor: f64,
}

/// Dense symmetric eigendecomposition, sequential; eigenvalues ascending.
pub(crate) fn sym_eig(h: MatRef<'_, f64>) -> (Vec<f64>, Mat<f64>) {
    let m = h.nrows();
    let mut s = Mat::<f64>::zeros(m, 1);
    let mut u = Mat::<f64>::zeros(m, m);
    let req =
        self_adjoint_evd_scratch::<f64>(m, ComputeEigenvectors::Yes, Par::Seq, Default::default());
    let mut mem = MemBuffer::new(req);
    let stack = MemStack::new(&mut mem);
    let res = self_adjoint_evd(
        h,
        s.as_mut().col_mut(0).as_diagonal_mut(),
        Some(u.as_mut()),
        Par::Seq,
        stack,
        Default::default(),
    );
    if res.is_err() {
        // Jacobi-free fallback never needed in practice; return NaNs so the caller sees
        // non-convergence instead of a panic.
        return (vec![f64::NAN; m], u);
    }
    let vals: Vec<f64> = (0..m).map(|i| s[(i, 0)]).collect();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
    let sorted: Vec<f64> = order.iter().map(|&i| vals[i]).collect();
    let u_sorted = Mat::from_fn(m, m, |i, j| u[(i, order[j])]);
    (sorted, u_sorted)
}

fn mm(dst: MatMut<'_, f64>, accum: Accum, a: MatRef<'_, f64>, b: MatRef<'_, f64>, alpha: f64) {
    matmul(dst, accum, a, b, alpha, Par::Seq);
}

fn col_norm(m: MatRef<'_, f64>, c: usize) -> f64 {
    m.col(c).norm_l2()
}

/// Orthonormalise the columns of `w` in place (classical Gram–Schmidt twice, column by
/// column), writing the triangular factor into `r` (w_in = w_out · r). A column whose norm
/// falls below `1e-10 · ref_norms[c]` is replaced by a random vector orthogonal to `basis`
/// and to the previous columns, with r\[c, c\] = 0.
fn block_qr(
    w: &mut Mat<f64>,
    r: &mut Mat<f64>,
    ref_norms: &[f64],
    basis: MatRef<'_, f64>,
    rng: &mut Rng,
) {
    let p = w.ncols();
    let n = w.nrows();
    for a in 0..p {
        for b in 0..p {
            r[(a, b)] = 0.0;
        }
    }
    for c in 0..p {
        for _pass in 0..2 {
            for q in 0..c {
                let d = w.col(q).transpose() * w.col(c);
                r[(q, c)] += d;
                for i in 0..n {
                    let v = w[(i, q)];
                    w[(i, c)] -= d * v;
                }
            }
        }
        let nrm = col_norm(w.as_ref(), c);
        if nrm > 1e-10 * ref_norms[c].max(f64::MIN_POSITIVE) {
            r[(c, c)] = nrm;
            let inv = 1.0 / nrm;
            for i in 0..n {
                w[(i, c)] *= inv;
            }
        } else {
            // Invariant subspace: continue with a fresh random direction.
            r[(c, c)] = 0.0;
            for i in 0..n {
                w[(i, c)] = rng.normal();
            }
            for _pass in 0..2 {
                if basis.ncols() > 0 {
                    let coef = basis.transpose() * w.col(c);
                    let proj = basis * &coef;
                    for i in 0..n {
                        w[(i, c)] -= proj[i];
                    }
                }
                for q in 0..c {
                    let d = w.col(q).transpose() * w.col(c);
                    for i in 0..n {
                        let v = w[(i, q)];
                        w[(i, c)] -= d * v;
                    }
                }
            }
            let nrm = col_norm(w.as_ref(), c);
            let inv = if nrm > 0.0 { 1.0 / nrm } else { 0.0 };
            for i in 0..n {
                w[(i, c)] *= inv;
            }
        }
    }
}

/// Apply T = D K^{-1} D to the block `q` (n × p), writing into `out`.
fn apply_operator(
    sys: &ShiftedSystem<'_>,
    factor: &ShiftedFactor,
    dperm: &[f64],
    q: MatRef<'_, f64>,
    out: &mut Mat<f64>,
    buf: &mut [f64],
) {
    let (n, p) = (q.nrows(), q.ncols());
    for c in 0..p {
        let col = q.col(c);
        for i in 0..n {
            buf[i * p + c] = dperm[i] * col[i];
        }
    }
    sys.solve_rows(factor, buf, p);
    for c in 0..p {
        let mut col = out.col_mut(c);
        for i in 0..n {
            col[i] = dperm[i] * buf[i * p + c];
        }
    }
}

/// Run block Lanczos on one slice with the factorisation of K(σ) at its centre.
pub(crate) fn run_slice(
    sys: &ShiftedSystem<'_>,
    factor: &ShiftedFactor,
    dperm: &[f64],
    task: &SliceTask,
    options: &EigenOptions,
) -> SliceResult {
    let n = sys.n();
    let p = options.block_size.min(n);
    let sigma = factor.shift;
    let c_exp = task.expected;
    let mut info = SliceInfo {
        lower: task.lower,
        upper: task.upper,
        shift: sigma,
        expected: c_exp,
        ..Default::default()
    };
    if c_exp == 0 || p == 0 {
        return SliceResult {
            vectors: Mat::zeros(n, 0),
            info,
            complete: true,
        };
    }
    let mut rng = Rng::stream(options.seed, task.index as u64);
    let n_blocks_max = n / p;
    let max_basis =
        ((options.max_basis_factor * c_exp as f64) as usize + 12 * p).min(n_blocks_max * p);
    let rr_start = (options.rr_start_factor * c_exp as f64) as usize;
    let mut cap = (rr_start + 4 * p).min(max_basis + p).max(2 * p);
    let mut v = Mat::<f64>::zeros(n, cap);
    let mut buf = vec![0.0f64; n * p];
    let mut alphas: Vec<Mat<f64>> = Vec::new();
    let mut betas: Vec<Mat<f64>> = Vec::new();

    // Starting block: random normal, orthonormalised.
    let mut w = Mat::<f64>::from_fn(n, p, |_, _| rng.normal());
    let mut r = Mat::<f64>::zeros(p, p);
    let ones = vec![1.0; p];
    block_qr(&mut w, &mut r, &ones, v.as_ref().subcols(0, 0), &mut rng);
    v.as_mut().subcols_mut(0, p).copy_from(&w);

    let mut m = p; // columns in the basis, including the newest block Q_j
    let mut j = 0usize;
    let mut since_rr = 0usize;
    let best: Option<(Vec<f64>, Mat<f64>, Vec<f64>)>;
    let complete: bool;
    loop {
        // --- W = T Q_j − Q_{j−1} B_{j−1}ᵀ − Q_j A_j, then full reorthogonalisation.
        let t0 = Instant::now();
        apply_operator(
            sys,
            factor,
            dperm,
            v.as_ref().subcols(m - p, p),
            &mut w,
            &mut buf,
        );
        info.solve_seconds += t0.elapsed().as_secs_f64();
        info.steps += 1;
        let t0 = Instant::now();
        let ref_norms: Vec<f64> = (0..p).map(|c| col_norm(w.as_ref(), c)).collect();
        if j > 0 {
            let bprev = &betas[j - 1];
            mm(
                w.as_mut(),
                Accum::Add,
                v.as_ref().subcols(m - 2 * p, p),
                bprev.transpose(),
                -1.0,
            );
        }
        let mut a = Mat::<f64>::zeros(p, p);
        mm(
            a.as_mut(),
            Accum::Replace,
            v.as_ref().subcols(m - p, p).transpose(),
            w.as_ref(),
            1.0,
        );
        for x in 0..p {
            for y in 0..x {
                let s = 0.5 * (a[(x, y)] + a[(y, x)]);
                a[(x, y)] = s;
                a[(y, x)] = s;
            }
        }
        mm(
            w.as_mut(),
            Accum::Add,
            v.as_ref().subcols(m - p, p),
            a.as_ref(),
            -1.0,
        );
        let before: Vec<f64> = (0..p).map(|c| col_norm(w.as_ref(), c)).collect();
        let mut coef = Mat::<f64>::zeros(m, p);
        let basis = v.as_ref().subcols(0, m);
        mm(
            coef.as_mut(),
            Accum::Replace,
            basis.transpose(),
            w.as_ref(),
            1.0,
        );
        mm(w.as_mut(), Accum::Add, basis, coef.as_ref(), -1.0);
        let collapsed =
            (0..p).any(|c| col_norm(w.as_ref(), c) < std::f64::consts::FRAC_1_SQRT_2 * before[c]);
        if collapsed {
            info.second_passes += 1;
            mm(
                coef.as_mut(),
                Accum::Replace,
                basis.transpose(),
                w.as_ref(),
                1.0,
            );
            mm(w.as_mut(), Accum::Add, basis, coef.as_ref(), -1.0);
        }
        let can_extend = m + p <= n_blocks_max * p && m + p <= max_basis + p;
        block_qr(&mut w, &mut r, &ref_norms, basis, &mut rng);
        info.orthogonalization_seconds += t0.elapsed().as_secs_f64();
        alphas.push(a);
        betas.push(r.clone());
        // Store Q_{j+1}.
        if m + p > cap {
            let new_cap = (2 * cap).min(max_basis + p).max(m + p);
            let mut nv = Mat::<f64>::zeros(n, new_cap);
            nv.as_mut()
                .subcols_mut(0, m)
                .copy_from(v.as_ref().subcols(0, m));
            v = nv;
            cap = new_cap;
        }
        v.as_mut().subcols_mut(m, p).copy_from(&w);

        // --- Rayleigh–Ritz on the basis Q_0..Q_j (m columns).
        since_rr += 1;
        let last = !can_extend || m + p > max_basis;
        if (m >= rr_start && since_rr >= options.rr_every) || last {
            since_rr = 0;
            let t0 = Instant::now();
            info.rayleigh_ritz += 1;
            let nb = j + 1;
            let mut h = Mat::<f64>::zeros(m, m);
            for b in 0..nb {
                h.as_mut()
                    .submatrix_mut(b * p, b * p, p, p)
                    .copy_from(&alphas[b]);
                if b + 1 < nb {
                    h.as_mut()
                        .submatrix_mut((b + 1) * p, b * p, p, p)
                        .copy_from(&betas[b]);
                    h.as_mut()
                        .submatrix_mut(b * p, (b + 1) * p, p, p)
                        .copy_from(betas[b].transpose());
                }
            }
            let (theta, s) = sym_eig(h.as_ref());
            let bj = &betas[j];
            // Residual norms ‖B_j s_last‖ for every Ritz vector.
            let s_last = s.as_ref().subrows(m - p, p);
            let mut bs = Mat::<f64>::zeros(p, m);
            mm(bs.as_mut(), Accum::Replace, bj.as_ref(), s_last, 1.0);
            let mut inside = 0usize;
            let mut picked: Vec<(usize, f64, f64)> = Vec::new();
            for i in 0..m {
                let nu = theta[i];
                if !nu.is_finite() || nu == 0.0 {
                    continue;
                }
                let lambda = sigma + 1.0 / nu;
                let rn = col_norm(bs.as_ref(), i);
                let res = rn / (nu * nu * lambda.abs().max(task.lambda_floor));
                if res <= options.tol {
                    if lambda >= task.lower && lambda < task.upper {
                        inside += 1;
                        picked.push((i, lambda, res));
                    } else {
                        // Converged neighbours just outside: kept for the cross-slice
                        // step only if very close to a boundary (possible misplacement).
                        let width = task.upper - task.lower;
                        if (lambda - task.lower).abs() < 1e-8 * width.max(lambda.abs())
                            || (lambda - task.upper).abs() < 1e-8 * width.max(lambda.abs())
                        {
                            picked.push((i, lambda, res));
                        }
                    }
                }
            }
            info.found = inside;
            let done = inside == c_exp;
            if done || last {
                picked.sort_by(|a, b| a.1.total_cmp(&b.1));
                let r_cnt = picked.len();
                let mut sel = Mat::<f64>::zeros(m, r_cnt);
                let mut bsel = Mat::<f64>::zeros(p, r_cnt);
                for (t, &(i, _, _)) in picked.iter().enumerate() {
                    sel.col_mut(t).copy_from(s.col(i));
                    bsel.col_mut(t).copy_from(bs.col(i));
                }
                // z = ν x + Q_{j+1} (B_j s_last), then normalise.
                let mut z = Mat::<f64>::zeros(n, r_cnt);
                mm(
                    z.as_mut(),
                    Accum::Replace,
                    v.as_ref().subcols(0, m),
                    sel.as_ref(),
                    1.0,
                );
                for (t, &(i, _, _)) in picked.iter().enumerate() {
                    let nu = theta[i];
                    let mut col = z.col_mut(t);
                    for x in 0..n {
                        col[x] *= nu;
                    }
                }
                mm(
                    z.as_mut(),
                    Accum::Add,
                    v.as_ref().subcols(m, p),
                    bsel.as_ref(),
                    1.0,
                );
                for t in 0..r_cnt {
                    let nrm = col_norm(z.as_ref(), t);
                    let inv = if nrm > 0.0 { 1.0 / nrm } else { 0.0 };
                    let mut col = z.col_mut(t);
                    for x in 0..n {
                        col[x] *= inv;
                    }
                }
                let vals = picked.iter().map(|x| x.1).collect();
                let res = picked.iter().map(|x| x.2).collect();
                best = Some((vals, z, res));
                complete = done;
                info.rayleigh_ritz_seconds += t0.elapsed().as_secs_f64();
                info.basis_size = m;
                break;
            }
            info.rayleigh_ritz_seconds += t0.elapsed().as_secs_f64();
        }
        m += p;
        j += 1;
    }
    let (_values, vectors, residuals) =
        best.unwrap_or_else(|| (Vec::new(), Mat::zeros(n, 0), Vec::new()));
    info.max_residual_estimate = residuals.iter().copied().fold(0.0, f64::max);
    info.min_pivot_ratio = factor.min_pivot_ratio;
    SliceResult {
        vectors,
        info,
        complete,
    }
}
