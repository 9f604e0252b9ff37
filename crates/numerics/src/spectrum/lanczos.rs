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

use super::band::band_eig_bottom;
use super::info::{EigenOptions, SliceInfo};
use super::ldlt::{ShiftedFactor, ShiftedSystem};
use crate::rng::Rng;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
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

/// Euclidean norm of column `c`: a plain sum of squares (four accumulators, so it
/// vectorises). faer's `norm_l2` rescales against overflow and was a quarter of the whole
/// solve here; the Lanczos vectors are of unit scale, so no overflow can occur.
fn col_norm(m: MatRef<'_, f64>, c: usize) -> f64 {
    let col = m.col(c);
    match col.try_as_col_major() {
        Some(x) => {
            let x = x.as_slice();
            let mut acc = [0.0f64; 4];
            let mut chunks = x.chunks_exact(4);
            for ch in &mut chunks {
                for l in 0..4 {
                    acc[l] += ch[l] * ch[l];
                }
            }
            let tail: f64 = chunks.remainder().iter().map(|v| v * v).sum();
            ((acc[0] + acc[1]) + (acc[2] + acc[3]) + tail).sqrt()
        }
        None => col.norm_l2(),
    }
}

/// The Lanczos basis, stored in chunks of whole blocks so it grows without reallocating
/// and copying (a doubling `Mat` held up to 3× the needed columns at its peak).
struct Basis {
    n: usize,
    /// Columns per chunk (a multiple of the block size).
    chunk: usize,
    chunks: Vec<Mat<f64>>,
    cols: usize,
}

impl Basis {
    fn new(n: usize, p: usize) -> Self {
        Self {
            n,
            chunk: 8 * p,
            chunks: Vec::new(),
            cols: 0,
        }
    }

    fn ncols(&self) -> usize {
        self.cols
    }

    /// Columns [c, c + width) — inside one chunk (blocks never straddle chunks).
    fn cols_ref(&self, c: usize, width: usize) -> MatRef<'_, f64> {
        let (k, off) = (c / self.chunk, c % self.chunk);
        self.chunks[k].as_ref().subcols(off, width)
    }

    fn push(&mut self, block: MatRef<'_, f64>) {
        let (k, off) = (self.cols / self.chunk, self.cols % self.chunk);
        if k == self.chunks.len() {
            self.chunks.push(Mat::zeros(self.n, self.chunk));
        }
        self.chunks[k]
            .as_mut()
            .subcols_mut(off, block.ncols())
            .copy_from(block);
        self.cols += block.ncols();
    }

    /// The used part of each chunk with its first column index.
    fn parts(&self) -> impl Iterator<Item = (usize, MatRef<'_, f64>)> {
        let chunk = self.chunk;
        let cols = self.cols;
        self.chunks.iter().enumerate().filter_map(move |(k, c)| {
            let start = k * chunk;
            (start < cols).then(|| (start, c.as_ref().subcols(0, chunk.min(cols - start))))
        })
    }

    /// coef = Vᵀ w (coef: cols × w.ncols()).
    fn project(&self, coef: MatMut<'_, f64>, w: MatRef<'_, f64>) {
        let mut coef = coef;
        for (start, part) in self.parts() {
            mm(
                coef.rb_mut().subrows_mut(start, part.ncols()),
                Accum::Replace,
                part.transpose(),
                w,
                1.0,
            );
        }
    }

    /// dst (+)= alpha · V coef.
    fn combine(&self, dst: MatMut<'_, f64>, accum: Accum, coef: MatRef<'_, f64>, alpha: f64) {
        let mut dst = dst;
        let mut acc = accum;
        for (start, part) in self.parts() {
            mm(
                dst.rb_mut(),
                acc,
                part,
                coef.subrows(start, part.ncols()),
                alpha,
            );
            acc = Accum::Add;
        }
    }
}

/// Orthonormalise the columns of `w` in place (classical Gram–Schmidt twice, column by
/// column, as GEMVs), writing the triangular factor into `r` (w_in = w_out · r). A column
/// whose norm falls below `1e-10 · ref_norms[c]` is replaced by a random vector orthogonal
/// to `basis` and to the previous columns, with r\[c, c\] = 0.
fn block_qr(w: &mut Mat<f64>, r: &mut Mat<f64>, ref_norms: &[f64], basis: &Basis, rng: &mut Rng) {
    let p = w.ncols();
    let n = w.nrows();
    r.fill(0.0);
    let mut d = Mat::<f64>::zeros(p, 1);
    for c in 0..p {
        let (left, right) = w.as_mut().split_at_col_mut(c);
        let left = left.rb();
        let mut col = right.subcols_mut(0, 1);
        for _pass in 0..2 {
            if c == 0 {
                break;
            }
            let mut dc = d.as_mut().subrows_mut(0, c);
            mm(dc.rb_mut(), Accum::Replace, left.transpose(), col.rb(), 1.0);
            mm(col.rb_mut(), Accum::Add, left, dc.rb(), -1.0);
            for q in 0..c {
                r[(q, c)] += dc[(q, 0)];
            }
        }
        let nrm = col_norm(col.rb(), 0);
        if nrm > 1e-10 * ref_norms[c].max(f64::MIN_POSITIVE) {
            r[(c, c)] = nrm;
            col *= faer::Scale(1.0 / nrm);
        } else {
            // Invariant subspace: continue with a fresh random direction.
            r[(c, c)] = 0.0;
            for i in 0..n {
                col[(i, 0)] = rng.normal();
            }
            let mut bc = Mat::<f64>::zeros(basis.ncols(), 1);
            for _pass in 0..2 {
                if basis.ncols() > 0 {
                    basis.project(bc.as_mut(), col.rb());
                    basis.combine(col.rb_mut(), Accum::Add, bc.as_ref(), -1.0);
                }
                if c > 0 {
                    let mut dc = d.as_mut().subrows_mut(0, c);
                    mm(dc.rb_mut(), Accum::Replace, left.transpose(), col.rb(), 1.0);
                    mm(col.rb_mut(), Accum::Add, left, dc.rb(), -1.0);
                }
            }
            let nrm = col_norm(col.rb(), 0);
            let inv = if nrm > 0.0 { 1.0 / nrm } else { 0.0 };
            col *= faer::Scale(inv);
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

/// Blocks to wait after a Rayleigh–Ritz extraction that did not finish the slice.
///
/// `prev` and `now` are (block index, residual of the slowest Ritz value the slice needs,
/// i.e. the `expected`-th smallest residual among the Ritz values inside it). The
/// residuals of Lanczos Ritz pairs fall about geometrically with the block index, faster
/// as the basis grows (superlinear convergence), so the rate between the last two
/// extractions extrapolated to `tol` overestimates the blocks still needed: waiting its
/// floor rarely overshoots the block where the slice completes, and skips the
/// extractions in between (each an eigendecomposition of the whole block tridiagonal
/// matrix, which costs as much as a block step once the basis holds ~150 vectors). The
/// wait is at least one block and at most twice `rr_every`; without two points with a
/// falling residual it is `rr_every`. This only schedules the extractions: a slice still
/// completes only when an extraction finds its count of converged pairs.
fn next_rr_wait(
    prev: Option<(usize, f64)>,
    now: Option<(usize, f64)>,
    options: &EigenOptions,
) -> usize {
    let cap = 2 * options.rr_every;
    let (Some((j0, r0)), Some((j1, r1))) = (prev, now) else {
        return options.rr_every;
    };
    if j1 <= j0 || r1 <= 0.0 || r0 <= 0.0 || r1 >= r0 {
        return options.rr_every;
    }
    if r1 <= options.tol {
        return 1;
    }
    let rate = (r1 / r0).ln() / (j1 - j0) as f64; // < 0
    let blocks = (options.tol / r1).ln() / rate; // > 0
    if !blocks.is_finite() {
        return options.rr_every;
    }
    (blocks.floor() as usize).clamp(1, cap)
}

/// What one Rayleigh–Ritz extraction found, from the Ritz values θ of the shifted and
/// inverted operator and the residual norms ‖B_j s_last‖ (columns of `bs`).
struct RitzCheck {
    /// Converged Ritz values inside the slice.
    inside: usize,
    /// (index into θ, λ, relative residual) of the converged pairs inside the slice and of
    /// converged neighbours within 1e-8 of a boundary.
    picked: Vec<(usize, f64, f64)>,
    /// Residuals of every Ritz value inside the slice, converged or not.
    inside_res: Vec<f64>,
}

fn classify_ritz(
    theta: &[f64],
    bs: MatRef<'_, f64>,
    sigma: f64,
    task: &SliceTask,
    tol: f64,
) -> RitzCheck {
    let mut inside = 0usize;
    let mut picked: Vec<(usize, f64, f64)> = Vec::new();
    let mut inside_res: Vec<f64> = Vec::new();
    for (i, &nu) in theta.iter().enumerate() {
        if !nu.is_finite() || nu == 0.0 {
            continue;
        }
        let lambda = sigma + 1.0 / nu;
        let rn = col_norm(bs, i);
        let res = rn / (nu * nu * lambda.abs().max(task.lambda_floor));
        let within = lambda >= task.lower && lambda < task.upper;
        if within {
            inside_res.push(res);
        }
        if res <= tol {
            if within {
                inside += 1;
                picked.push((i, lambda, res));
            } else {
                // Converged neighbours just outside: kept for the cross-slice step only if
                // very close to a boundary (possible misplacement).
                let width = task.upper - task.lower;
                if (lambda - task.lower).abs() < 1e-8 * width.max(lambda.abs())
                    || (lambda - task.upper).abs() < 1e-8 * width.max(lambda.abs())
                {
                    picked.push((i, lambda, res));
                }
            }
        }
    }
    RitzCheck {
        inside,
        picked,
        inside_res,
    }
}

/// Blocks until the next extraction, from the slowest residual the slice needs (the
/// `c_exp`-th smallest inside it) at block `j` and at the previous extraction.
fn schedule_next(
    inside_res: &mut [f64],
    c_exp: usize,
    j: usize,
    prev_rr: &mut Option<(usize, f64)>,
    options: &EigenOptions,
) -> usize {
    inside_res.sort_by(|a, b| a.total_cmp(b));
    let slowest = inside_res
        .get(c_exp.saturating_sub(1))
        .copied()
        .filter(|r| r.is_finite());
    let wait = if options.rr_adaptive {
        next_rr_wait(*prev_rr, slowest.map(|r| (j, r)), options)
    } else {
        options.rr_every
    };
    *prev_rr = slowest.map(|r| (j, r));
    wait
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
    let mut v = Basis::new(n, p);
    let mut buf = vec![0.0f64; n * p];
    let mut alphas: Vec<Mat<f64>> = Vec::new();
    let mut betas: Vec<Mat<f64>> = Vec::new();

    // Starting block: random normal, orthonormalised.
    let mut w = Mat::<f64>::from_fn(n, p, |_, _| rng.normal());
    let mut r = Mat::<f64>::zeros(p, p);
    let ones = vec![1.0; p];
    block_qr(&mut w, &mut r, &ones, &v, &mut rng);
    v.push(w.as_ref());

    let mut m = p; // columns in the basis, including the newest block Q_j
    let mut j = 0usize;
    let mut since_rr = 0usize;
    // Blocks to wait before the next Rayleigh–Ritz (see `next_rr_wait`), and the slowest
    // needed residual at the previous one.
    let mut wait = options.rr_every;
    let mut prev_rr: Option<(usize, f64)> = None;
    let best: Option<(Vec<f64>, Mat<f64>, Vec<f64>)>;
    let complete: bool;
    loop {
        // --- W = T Q_j − Q_{j−1} B_{j−1}ᵀ − Q_j A_j, then full reorthogonalisation.
        let t0 = Instant::now();
        apply_operator(sys, factor, dperm, v.cols_ref(m - p, p), &mut w, &mut buf);
        info.solve_seconds += t0.elapsed().as_secs_f64();
        info.steps += 1;
        let t0 = Instant::now();
        let ref_norms: Vec<f64> = (0..p).map(|c| col_norm(w.as_ref(), c)).collect();
        if j > 0 {
            let bprev = &betas[j - 1];
            mm(
                w.as_mut(),
                Accum::Add,
                v.cols_ref(m - 2 * p, p),
                bprev.transpose(),
                -1.0,
            );
        }
        let mut a = Mat::<f64>::zeros(p, p);
        mm(
            a.as_mut(),
            Accum::Replace,
            v.cols_ref(m - p, p).transpose(),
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
            v.cols_ref(m - p, p),
            a.as_ref(),
            -1.0,
        );
        let before: Vec<f64> = (0..p).map(|c| col_norm(w.as_ref(), c)).collect();
        let mut coef = Mat::<f64>::zeros(m, p);
        v.project(coef.as_mut(), w.as_ref());
        v.combine(w.as_mut(), Accum::Add, coef.as_ref(), -1.0);
        let collapsed =
            (0..p).any(|c| col_norm(w.as_ref(), c) < std::f64::consts::FRAC_1_SQRT_2 * before[c]);
        if collapsed {
            info.second_passes += 1;
            v.project(coef.as_mut(), w.as_ref());
            v.combine(w.as_mut(), Accum::Add, coef.as_ref(), -1.0);
        }
        let can_extend = m + p <= n_blocks_max * p && m + p <= max_basis + p;
        block_qr(&mut w, &mut r, &ref_norms, &v, &mut rng);
        info.orthogonalization_seconds += t0.elapsed().as_secs_f64();
        alphas.push(a);
        betas.push(r.clone());
        // Store Q_{j+1}.
        v.push(w.as_ref());

        // --- Rayleigh–Ritz on the basis Q_0..Q_j (m columns).
        since_rr += 1;
        let last = !can_extend || m + p > max_basis;
        if (m >= rr_start && since_rr >= wait) || last {
            since_rr = 0;
            let t0 = Instant::now();
            info.rayleigh_ritz += 1;
            let bj = &betas[j];
            // Entry (r, c), r ≥ c, of H: the diagonal blocks A_b and the subdiagonal B_b.
            let entry = |r: usize, c: usize| -> f64 {
                let (br, bc) = (r / p, c / p);
                if br == bc {
                    alphas[br][(r % p, c % p)]
                } else if br == bc + 1 {
                    betas[bc][(r % p, c % p)]
                } else {
                    0.0
                }
            };
            // Before the last block, check first with the Ritz values and the last block
            // rows of H's eigenvectors alone (`band_eig_bottom`, O(m² p)): most checks find
            // the slice incomplete and need nothing more. Only when that check counts all
            // the slice's pairs converged is the dense eigendecomposition (with the Ritz
            // vectors) computed, and completion decided from it, as at the last block.
            if !last && let Some((theta, bottom)) = band_eig_bottom(m, p, p, entry) {
                let mut bs = Mat::<f64>::zeros(p, m);
                mm(
                    bs.as_mut(),
                    Accum::Replace,
                    bj.as_ref(),
                    bottom.as_ref(),
                    1.0,
                );
                let mut check = classify_ritz(&theta, bs.as_ref(), sigma, task, options.tol);
                if check.inside < c_exp {
                    info.found = check.inside;
                    wait = schedule_next(&mut check.inside_res, c_exp, j, &mut prev_rr, options);
                    info.rayleigh_ritz_seconds += t0.elapsed().as_secs_f64();
                    m += p;
                    j += 1;
                    continue;
                }
            }
            info.dense_extractions += 1;
            let h =
                Mat::<f64>::from_fn(m, m, |r, c| if r >= c { entry(r, c) } else { entry(c, r) });
            let (theta, s) = sym_eig(h.as_ref());
            // Residual norms ‖B_j s_last‖ for every Ritz vector.
            let s_last = s.as_ref().subrows(m - p, p);
            let mut bs = Mat::<f64>::zeros(p, m);
            mm(bs.as_mut(), Accum::Replace, bj.as_ref(), s_last, 1.0);
            let RitzCheck {
                inside,
                mut picked,
                mut inside_res,
            } = classify_ritz(&theta, bs.as_ref(), sigma, task, options.tol);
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
                // Q_0..Q_j only (the basis also holds Q_{j+1} at this point).
                let mut sel_full = Mat::<f64>::zeros(m + p, r_cnt);
                sel_full.as_mut().subrows_mut(0, m).copy_from(&sel);
                v.combine(z.as_mut(), Accum::Replace, sel_full.as_ref(), 1.0);
                for (t, &(i, _, _)) in picked.iter().enumerate() {
                    let nu = theta[i];
                    let mut col = z.col_mut(t);
                    for x in 0..n {
                        col[x] *= nu;
                    }
                }
                mm(z.as_mut(), Accum::Add, v.cols_ref(m, p), bsel.as_ref(), 1.0);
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
            // Not done: schedule the next extraction.
            wait = schedule_next(&mut inside_res, c_exp, j, &mut prev_rr, options);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rr_wait_extrapolates_the_residual_rate() {
        let o = EigenOptions::default(); // tol 1e-10, rr_every 2
        // 1e-6 → 1e-8 over 2 blocks: 1e-10 is 2 blocks further.
        assert_eq!(next_rr_wait(Some((10, 1e-6)), Some((12, 1e-8)), &o), 2);
        // 1e-3 → 1e-5 over 2 blocks: 1e-10 is 5 blocks away, capped at 2·rr_every.
        assert_eq!(next_rr_wait(Some((10, 1e-3)), Some((12, 1e-5)), &o), 4);
        // 1e-9 → 2e-10 over 1 block: 0.43 blocks, at least 1.
        assert_eq!(next_rr_wait(Some((10, 1e-9)), Some((11, 2e-10)), &o), 1);
        // No rate (first extraction, stalled or growing residual): rr_every.
        assert_eq!(next_rr_wait(None, Some((12, 1e-5)), &o), 2);
        assert_eq!(next_rr_wait(Some((10, 1e-5)), None, &o), 2);
        assert_eq!(next_rr_wait(Some((10, 1e-5)), Some((12, 1e-4)), &o), 2);
        let o1 = EigenOptions {
            rr_every: 1,
            ..Default::default()
        };
        assert_eq!(next_rr_wait(Some((10, 1e-3)), Some((12, 1e-5)), &o1), 2);
    }
}
