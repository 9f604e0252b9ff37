//! The production solver: spectrum slicing with inertia counts, one shift-invert block
//! Lanczos per slice (rayon, sequential inside), cross-slice Rayleigh–Ritz, verification.
//!
//! 1. Symbolic analysis (AMD, supernodal) of the pattern of W − σM, shared by all shifts.
//! 2. Bracket λ_k: Weyl's law λ_k ≈ 4πk / Σm gives a first upper bound b; the inertia of
//!    K(b) counts the eigenvalues below it exactly, and b is moved (log–log secant on the
//!    counting function) until k ≤ ν(b) ≤ k + slack. σ₀ < 0 with ν(σ₀) = 0 is the lower end
//!    (W is only semi-definite: λ = 0 must be inside the first slice).
//! 3. Cut [σ₀, b) into S slices, count each exactly by the inertia at its ends, run
//!    [`super::lanczos::run_slice`] on each in parallel, shifted at its centre.
//! 4. Pairs of adjacent slices whose vectors overlap (|y_aᵀ y_b| > 1e-10: an eigenvalue
//!    close to the boundary found by both, or near-degenerate pairs on both sides) form
//!    clusters; each cluster is re-orthonormalised (rank-revealing, which drops duplicates)
//!    and re-extracted by Rayleigh–Ritz with the boundary's shift-invert operator.
//! 5. The number of distinct eigenvalues in [σ₀, b) must equal ν(b); the first k are
//!    returned, un-permuted and scaled back (φ = M^{-1/2} y), with their true residuals.

use super::dense::{rayleigh_ritz_pencil, smallest_eigenpairs_dense, validate};
use super::info::{EigenFallback, EigenInfo, EigenMethod, EigenOptions, PhaseTimings, SliceInfo};
use super::lanczos::{SliceTask, run_slice};
use super::ldlt::{ShiftedFactor, ShiftedSystem};
use super::{EigenError, Spectrum, spmm};
use faer::linalg::matmul::matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;
use std::time::Instant;

/// Overlap between vectors of adjacent slices above which they are re-extracted together.
const OVERLAP_TOL: f64 = 1e-10;
/// A cluster direction whose Gram eigenvalue (columns of unit M-norm) falls below this is a
/// duplicate of the others (norm 1e-3 after projection on them).
const DUPLICATE_TOL: f64 = 1e-6;

/// The k smallest pairs of a pencil whose W is diagonal (no off-diagonal entry stored, or
/// only zeros): λ_i = w_ii/m_i with the M-orthonormal e_i/√m_i, ties in index order. None
/// if W has an off-diagonal non-zero. (The symbolic analysis has no supernode to build for
/// a diagonal matrix, and none is needed.)
fn diagonal_pairs(w: &SparseColMat<usize, f64>, mass: &[f64], k: usize) -> Option<Spectrum> {
    let n = mass.len();
    let sym = w.symbolic();
    let mut diag = vec![0.0f64; n];
    for j in 0..n {
        for (&i, &v) in sym.row_idx_of_col_raw(j).iter().zip(w.val_of_col(j)) {
            if i == j {
                diag[j] += v;
            } else if v != 0.0 {
                return None;
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        (diag[a] / mass[a])
            .total_cmp(&(diag[b] / mass[b]))
            .then(a.cmp(&b))
    });
    order.truncate(k);
    let values = order.iter().map(|&i| diag[i] / mass[i]).collect();
    let mut vectors = Mat::zeros(n, k);
    for (c, &i) in order.iter().enumerate() {
        vectors[(i, c)] = 1.0 / mass[i].sqrt();
    }
    Some(Spectrum { values, vectors })
}

/// The `k` smallest eigenpairs of W φ = λ M φ (W symmetric positive semi-definite, both
/// triangles stored; M = diag(`mass`) positive). Eigenvalues ascending, eigenvectors
/// M-orthonormal. Deterministic for a given `options.seed`, whatever the thread count.
pub fn smallest_eigenpairs(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
) -> Result<(Spectrum, EigenInfo), EigenError> {
    let (s, info) = solve(stiffness, mass, k, options)?;
    if !options.allow_indefinite {
        check_semidefinite(stiffness, mass, &s.values)?;
    }
    Ok((s, info))
}

/// Relative depth (of max wᵢᵢ/mᵢ) below zero at which an eigenvalue shows that W is not
/// positive semi-definite rather than round-off.
const INDEFINITE_TOL: f64 = 1e-8;

/// Refuse eigenvalues below −`INDEFINITE_TOL`·max wᵢᵢ/mᵢ.
fn check_semidefinite(
    w: &SparseColMat<usize, f64>,
    mass: &[f64],
    values: &[f64],
) -> Result<(), EigenError> {
    let sym = w.symbolic();
    let mut scale = 0.0f64;
    for (j, m) in mass.iter().enumerate() {
        for (&i, &v) in sym.row_idx_of_col_raw(j).iter().zip(w.val_of_col(j)) {
            if i == j {
                scale = scale.max(v.abs() / m);
            }
        }
    }
    let limit = -INDEFINITE_TOL * scale;
    let count = values.iter().filter(|&&l| l < limit).count();
    if count > 0 {
        return Err(EigenError::NotSemiDefinite {
            shift: limit,
            count,
        });
    }
    Ok(())
}

/// [`smallest_eigenpairs`] without the semi-definiteness check.
fn solve(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
) -> Result<(Spectrum, EigenInfo), EigenError> {
    let t_total = Instant::now();
    let mut timings = PhaseTimings::default();
    let t = Instant::now();
    options.validate()?;
    validate(stiffness, mass, k)?;
    timings.validate = t.elapsed().as_secs_f64();
    let n = mass.len();
    let total_mass: f64 = mass.iter().sum();
    let weyl = 4.0 * std::f64::consts::PI * k.max(1) as f64 / total_mass;
    let mut info = EigenInfo {
        method: EigenMethod::SparseSlicing,
        n,
        k,
        lower_bound: 0.0,
        upper_bound: 0.0,
        count_below_upper: 0,
        weyl_estimate: weyl,
        bound_attempts: 0,
        slices: Vec::new(),
        factor_entries: 0,
        factorizations: 0,
        nudged_shifts: 0,
        cross_slice_pairs: 0,
        duplicates_removed: 0,
        cross_slice_overlap: 0.0,
        max_residual: 0.0,
        residual_floor: 0.0,
        orthogonality_error: None,
        timings: PhaseTimings::default(),
        fallback: None,
    };
    if k == 0 {
        info.timings = timings;
        return Ok((
            Spectrum {
                values: Vec::new(),
                vectors: Mat::zeros(n, 0),
            },
            info,
        ));
    }
    if let Some(pairs) = diagonal_pairs(stiffness, mass, k) {
        info.method = EigenMethod::Diagonal;
        info.timings = timings;
        info.timings.total = t_total.elapsed().as_secs_f64();
        return Ok((pairs, info));
    }
    if n < options.dense_below || 2 * k >= n {
        return dense_path(stiffness, mass, k, info, timings, t_total);
    }
    // The sparse path, then (where it gives up on a valid pencil) the same with slices cut
    // at decades of λ, then the dense solver for n ≤ `dense_fallback_below`.
    let validate_seconds = timings.validate;
    let first = match sparse_path(
        stiffness,
        mass,
        k,
        options,
        SlicePlan::Uniform,
        info.clone(),
    ) {
        Ok(mut r) => {
            r.1.timings.validate = validate_seconds;
            return Ok(r);
        }
        Err(e) if !recoverable(&e) => return Err(e),
        Err(e) => e,
    };
    let mut fallback = EigenFallback {
        reason: first.to_string(),
        also_failed: Vec::new(),
    };
    match sparse_path(
        stiffness,
        mass,
        k,
        options,
        SlicePlan::Decades,
        info.clone(),
    ) {
        Ok((spec, mut i)) => {
            check_semi_definite(&spec)?;
            i.method = EigenMethod::SparseDecadeSlicing;
            i.fallback = Some(fallback);
            i.timings.validate = validate_seconds;
            i.timings.total = t_total.elapsed().as_secs_f64();
            return Ok((spec, i));
        }
        Err(e) if !recoverable(&e) => return Err(e),
        Err(e) => fallback.also_failed.push(e.to_string()),
    }
    if n > options.dense_fallback_below {
        return Err(EigenError::SlicingFailed {
            n,
            first: fallback.reason,
            second: fallback.also_failed.join("; "),
            dense_fallback_below: options.dense_fallback_below,
        });
    }
    let (spec, mut i) = dense_path(stiffness, mass, k, info, timings, t_total)?;
    check_semi_definite(&spec)?;
    i.method = EigenMethod::DenseFallback;
    i.fallback = Some(fallback);
    if !(i.max_residual <= RESIDUAL_LIMIT)
        && too_inaccurate(stiffness, mass, &spec, i.residual_floor)
    {
        return Err(EigenError::Inaccurate {
            method: "the dense fallback's",
            max_residual: i.max_residual,
            limit: RESIDUAL_LIMIT,
        });
    }
    Ok((spec, i))
}

/// The fallback paths' check that the pencil is positive semi-definite (the uniform
/// slicing, which returns a λ₀ slightly below 0 by moving σ₀, failed on it): no
/// eigenvalue below −1e-8 of the largest one returned.
fn check_semi_definite(spec: &Spectrum) -> Result<(), EigenError> {
    let top = spec.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let count = spec.values.iter().filter(|&&v| v < -1e-8 * top).count();
    if count > 0 {
        return Err(EigenError::NotSemiDefinite { shift: 0.0, count });
    }
    Ok(())
}

/// A path whose output has a larger relative residual than this has failed (the
/// refined pairs of a well-posed pencil reach `tol`, ~1e-10).
const RESIDUAL_LIMIT: f64 = 1e-6;

/// Errors after which another path may still succeed (the pencil was valid, the slicing
/// could not resolve it); the others (invalid input, W not positive semi-definite) end
/// the solve.
fn recoverable(e: &EigenError) -> bool {
    matches!(
        e,
        EigenError::NoConvergence { .. }
            | EigenError::Inaccurate { .. }
            | EigenError::ZeroPivot { .. }
            | EigenError::BoundNotFound { .. }
            | EigenError::Factorization(_)
    )
}

/// How the bracket [σ₀, b) is cut into slices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SlicePlan {
    /// S slices of equal width (two split at 0.52–0.54), the default.
    Uniform,
    /// Boundaries at b·10⁻ʲ (empty stretches joined to the slice above), intervals with
    /// many eigenvalues cut further: for spectra spanning many orders of magnitude (a
    /// KLBO whose weight is ε on most of the surface), where one wide slice's shift-invert
    /// cannot separate the eigenvalues far below its centre.
    Decades,
}

/// The dense solver, with the report filled in.
fn dense_path(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    mut info: EigenInfo,
    mut timings: PhaseTimings,
    t_total: Instant,
) -> Result<(Spectrum, EigenInfo), EigenError> {
    info.method = EigenMethod::Dense;
    let spec = smallest_eigenpairs_dense(stiffness, mass, k)?;
    let t = Instant::now();
    let top = spec.values.last().copied().unwrap_or(0.0).abs();
    let floor = (1e-3 * top / k as f64).max(f64::MIN_POSITIVE);
    info.residual_floor = floor;
    info.max_residual = max_residual(stiffness, mass, &spec, floor);
    info.orthogonality_error = Some(orthogonality_error(mass, spec.vectors.as_ref()));
    info.lower_bound = spec.values.first().copied().unwrap_or(0.0);
    info.upper_bound = top;
    info.count_below_upper = k;
    timings.finish = t.elapsed().as_secs_f64();
    timings.total = t_total.elapsed().as_secs_f64();
    info.timings = timings;
    Ok((spec, info))
}

/// Factorise K(x), and where σ sits on an eigenvalue that nudging cannot leave (a dense
/// cluster), try shifts 0.1 %, 0.2 %, … 3.2 % away (alternating sides).
fn factor_near(sys: &ShiftedSystem<'_>, x: f64, step: f64) -> Result<ShiftedFactor, EigenError> {
    let mut err = match sys.factor(x, step) {
        Ok(f) => return Ok(f),
        Err(e @ EigenError::ZeroPivot { .. }) => e,
        Err(e) => return Err(e),
    };
    for i in 0..6 {
        let rel = 1e-3 * (1u64 << (i / 2)) as f64 * if i % 2 == 0 { 1.0 } else { -1.0 };
        let y = x + rel * x.abs();
        match sys.factor(y, step) {
            Ok(mut f) => {
                f.nudges += 7;
                return Ok(f);
            }
            Err(e @ EigenError::ZeroPivot { .. }) => err = e,
            Err(e) => return Err(e),
        }
    }
    Err(err)
}

/// The sparse path (module docs) with the given slice plan.
fn sparse_path(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    plan: SlicePlan,
    mut info: EigenInfo,
) -> Result<(Spectrum, EigenInfo), EigenError> {
    let t_total = Instant::now();
    let mut timings = PhaseTimings::default();
    let n = mass.len();
    let weyl = info.weyl_estimate;
    // 1. Symbolic analysis.
    let t = Instant::now();
    let sys = ShiftedSystem::new(stiffness, mass)?;
    info.factor_entries = sys.factor_len();
    timings.symbolic = t.elapsed().as_secs_f64();
    let dperm: Vec<f64> = sys.perm_fwd.iter().map(|&o| mass[o].sqrt()).collect();

    // 2. Bracket λ_k from above: a bound b with k ≤ ν(b) ≤ k + slack (ν: the count of
    //    eigenvalues below, read from the inertia of K(b)).
    let t = Instant::now();
    let p = options.block_size;
    let slack = (k / 8).max(p);
    let target = k + slack / 2;
    let b_weyl = weyl * target as f64 / k as f64;
    // The first round factorises two candidates on the two cores: Weyl's estimate and one
    // from the trace of M⁻¹W. Weyl's law needs the masses to be areas; with unit masses
    // (point-cloud graph operators) it can miss λ_k by any factor (4.2× above on the
    // benchmark's 3K MFLO cloud). The trace does not depend on the masses' scale: it is
    // the sum of all n eigenvalues, which Weyl's law λ_j ≈ 4πj/A puts at 2πn²/A, so
    // λ_k ≈ 2k·tr(M⁻¹W)/n²; discrete spectra fall below the law at high frequencies,
    // which makes that an underestimate (by 1.8× for the cotangent Laplacian of an
    // equilateral mesh, 2.8× on the MFLO clouds), so it is doubled. Either candidate
    // may be accepted; otherwise the two counts bracket λ_k or give the slope of ν for
    // the next candidate. Which of them is right affects only the number of rounds.
    let b_second = trace_candidate(stiffness, mass, target)
        .filter(|x| (x / b_weyl).ln().abs() > 0.05)
        .unwrap_or(0.8 * b_weyl);
    // σ₀ for a bound b: below every eigenvalue (W is semi-definite) by a small fraction of
    // the mean spacing, from Weyl's estimate; where the spectrum lies far below that
    // estimate (b ≪ it: a point cloud in large coordinates) such a σ₀ would leave the
    // first slice's shift-invert without separation (every 1/(λ − σ) ≈ 1/|σ₀|) and set a
    // residual floor above the eigenvalues themselves: then the same relative distance
    // from b.
    let sigma0_for = |b: f64| {
        let from_weyl = -0.05 * weyl / k as f64;
        let scaled = -0.05 * b / k as f64;
        if from_weyl < 10.0 * scaled {
            scaled
        } else {
            from_weyl
        }
    };
    // A point (x, ν(x)) of the counting function outside the acceptance window moves the
    // bracket's lower end (ν < k) or upper end (ν > k + slack). A point with the same count
    // as the current end but further in still replaces it: above, all n eigenvalues can
    // still lie below a smaller bound (the spectrum far below Weyl's estimate, e.g. a point
    // cloud in large coordinates); below, a wide gap can sit above a larger one (λ₀ = 0
    // and a far λ₁); without the move every retry would repeat the same step.
    let bracket_with =
        |x: f64, c: usize, lo_pt: &mut Option<(f64, usize)>, hi_pt: &mut Option<(f64, usize)>| {
            if c > k + slack {
                if hi_pt.is_none_or(|(xh, hc)| c < hc || (c == hc && x < xh)) {
                    *hi_pt = Some((x, c));
                }
            } else if c < k && lo_pt.is_none_or(|(xl, lc)| c > lc || (c == lc && x > xl)) {
                *lo_pt = Some((x, c));
            }
        };
    let mut b = b_weyl;
    let mut lo_pt: Option<(f64, usize)> = None; // (b, count) with count < k
    let mut hi_pt: Option<(f64, usize)> = None; // (b, count) with count > k + slack
    let mut accepted: Option<ShiftedFactor> = None;
    let mut fallback: Option<ShiftedFactor> = None;
    // Slice count if the bound is accepted with about `target` eigenvalues below it.
    let s_guess = options
        .slices
        .unwrap_or(default_slices(k))
        .min((target / (2 * p)).max(1))
        .max(1);
    // Interior slice boundaries factorised alongside an accepted candidate (shift, count,
    // nudges), for σ₀ = `spec_sigma0`.
    let mut spec_interior: Option<Vec<(f64, usize, usize)>> = None;
    let mut spec_sigma0 = f64::NAN;
    for attempt in 0..40 {
        info.bound_attempts = attempt + 1;
        // Once λ_k is bracketed the secant candidate is usually accepted: factorise the
        // interior boundaries it would need at the same time (the second core is idle
        // during a single factorisation). If the candidate is rejected they still serve as
        // points of the counting function. With two slices there is one interior boundary,
        // which costs no wall time beside the candidate on two cores, so it is factorised
        // with every candidate after the first round.
        let bracketed = lo_pt.is_some() && hi_pt.is_some();
        let speculate = attempt > 0 && s_guess > 1 && (bracketed || s_guess == 2);
        let mut inner: Option<Vec<(f64, usize, usize)>> = None;
        let candidates: Vec<ShiftedFactor> = if attempt == 0 {
            let (f1, f2) = rayon::join(
                || factor_near(&sys, b, 1e-6 * b.abs()),
                || factor_near(&sys, b_second, 1e-6 * b_second.abs()),
            );
            info.factorizations += 2;
            vec![f1?, f2?]
        } else if speculate {
            let s0 = sigma0_for(b);
            let w = (b - s0) / s_guess as f64;
            let xs = interior_boundaries(s0, b, s_guess, true);
            let (fb, fi) = rayon::join(
                || factor_near(&sys, b, 1e-6 * b.abs()),
                || {
                    xs.par_iter()
                        .map(|&x| {
                            factor_near(&sys, x, 1e-6 * w).map(|f| (f.shift, f.inertia, f.nudges))
                        })
                        .collect::<Result<Vec<_>, _>>()
                },
            );
            info.factorizations += 1 + xs.len();
            inner = Some(fi?);
            spec_sigma0 = s0;
            vec![fb?]
        } else {
            info.factorizations += 1;
            vec![factor_near(&sys, b, 1e-6 * b.abs())?]
        };
        let mut accepted_now = false;
        for fb in candidates {
            info.nudged_shifts += usize::from(fb.nudges > 0);
            let c = fb.inertia;
            let bb = fb.shift;
            if !accepted_now && c >= k && c <= k + slack {
                accepted = Some(fb);
                accepted_now = true;
                continue;
            }
            bracket_with(bb, c, &mut lo_pt, &mut hi_pt);
            if c > k + slack && fallback.as_ref().is_none_or(|f| c < f.inertia) {
                fallback = Some(fb);
            }
        }
        if accepted_now {
            spec_interior = inner;
            break;
        }
        for &(x, cx, _) in inner.iter().flatten() {
            bracket_with(x, cx, &mut lo_pt, &mut hi_pt);
        }
        // Next candidate: log–log secant between the bracketing points, else a step
        // assuming the 2-manifold counting law ν(b) ∝ b.
        let next = match (lo_pt, hi_pt) {
            (Some((bl, cl)), Some((bh, ch))) if cl > 0 => {
                let (x0, y0) = (bl.ln(), (cl as f64).ln());
                let (x1, y1) = (bh.ln(), (ch as f64).ln());
                let x = x0 + ((target as f64).ln() - y0) * (x1 - x0) / (y1 - y0);
                let cand = x.exp();
                // Stay strictly inside the bracket (bisect if the secant stalls).
                if cand > bl && cand < bh && attempt % 3 != 2 {
                    cand
                } else {
                    0.5 * (bl + bh)
                }
            }
            (Some((bl, _)), Some((bh, _))) => 0.5 * (bl + bh),
            (Some((bl, cl)), None) => {
                if cl == 0 {
                    bl * 4.0
                } else {
                    bl * (target as f64 / cl as f64).clamp(1.1, 4.0)
                }
            }
            (None, Some((bh, ch))) => bh * (target as f64 / ch as f64).clamp(0.25, 0.95),
            (None, None) => b * 2.0,
        };
        b = next;
    }
    let fb = match accepted.or(fallback) {
        Some(f) => f,
        None => {
            return Err(EigenError::BoundNotFound {
                k,
                upper: b,
                count: lo_pt.map_or(0, |x| x.1),
            });
        }
    };
    let b = fb.shift;
    let count_b = fb.inertia;
    // Only the shift and count of the bound are needed from here on.
    drop(fb);
    let mut sigma0 = sigma0_for(b);
    info.upper_bound = b;
    info.count_below_upper = count_b;
    timings.bounds = t.elapsed().as_secs_f64();

    // 3. Slices and their exact counts.
    let t = Instant::now();
    let s_count = options
        .slices
        .unwrap_or(default_slices(k))
        .min((count_b / (2 * p)).max(1))
        .max(1);
    let width = (b - sigma0) / s_count as f64;
    let reuse = spec_interior.filter(|v| {
        v.len() + 1 == s_count
            && spec_sigma0 == sigma0
            && v.first().is_some_and(|f| f.0 > sigma0)
            && v.last().is_some_and(|f| f.0 < b)
    });
    // σ₀ must have no eigenvalue below it (W semi-definite up to round-off). Its factor is
    // needed for that count and for the refinement of the first slice. Where the interior
    // boundaries were factorised beside the accepted bound, it is factorised at the start
    // of the first slice's task (on its core, in the time the other core factorises the
    // second slice's centre); otherwise beside the interior boundaries.
    let (interior_counts, mut f_sigma0): (Vec<(f64, usize, usize)>, Option<ShiftedFactor>) =
        match reuse {
            _ if plan == SlicePlan::Decades => {
                let cap = (count_b / default_slices(k)).max(4 * p);
                (
                    decade_boundaries(&sys, sigma0, (b, count_b), cap, &mut info)?,
                    None,
                )
            }
            Some(v) => (v, None),
            None => {
                let interior = interior_boundaries(sigma0, b, s_count, false);
                let (counts, fs) = rayon::join(
                    || {
                        interior
                            .par_iter()
                            .map(|&x| {
                                factor_near(&sys, x, 1e-6 * width)
                                    .map(|f| (f.shift, f.inertia, f.nudges))
                            })
                            .collect::<Result<Vec<_>, _>>()
                    },
                    || sys.factor(sigma0, 1e-3 * sigma0.abs()),
                );
                info.factorizations += interior.len() + 1;
                (counts?, Some(fs?))
            }
        };
    info.nudged_shifts += interior_counts.iter().filter(|f| f.2 > 0).count();
    let s_count = interior_counts.len() + 1;
    timings.boundaries = t.elapsed().as_secs_f64();

    // Each slice: factorisation at its centre, Lanczos, then the refinement in the original
    // coordinates (Rayleigh–Ritz of (W, M), after one inverse-iteration step with the
    // slice's factor wherever the pairs miss `tol` without it). The factor and the Lanczos
    // basis are freed inside the task. If the first slice's own factorisation of σ₀ finds
    // eigenvalues below it, σ₀ is moved down (below) and the slices are run again.
    let t = Instant::now();
    let results: Vec<SliceOut> = loop {
        if let Some(fs) = f_sigma0.take() {
            let fs = lower_sigma0(&sys, fs, &mut info)?;
            sigma0 = fs.shift;
            f_sigma0 = Some(fs);
        }
        let floor = sigma0.abs();
        info.lower_bound = sigma0;
        info.residual_floor = floor;
        match run_slices(
            &sys,
            stiffness,
            mass,
            &dperm,
            options,
            sigma0,
            f_sigma0.as_ref(),
            &interior_counts,
            (b, count_b),
        ) {
            Ok(r) => {
                info.factorizations += s_count + usize::from(f_sigma0.is_none());
                break r;
            }
            Err(SliceFailure::Eigen(e)) => return Err(e),
            Err(SliceFailure::Sigma0(fs)) => {
                // Counted: the factorisation inside the task and the wasted centres.
                info.factorizations += 1 + s_count;
                f_sigma0 = Some(fs);
            }
        }
    };
    // (A σ₀ factorised inside the first slice's task was not nudged: it would have been
    // sent back.)
    info.nudged_shifts += usize::from(f_sigma0.as_ref().is_some_and(|f| f.nudges > 0));
    drop(f_sigma0);
    let floor = sigma0.abs();
    info.duplicates_removed += results.iter().map(|r| r.dropped).sum::<usize>();
    info.slices = results.iter().map(|r| r.info.clone()).collect();
    timings.slices = t.elapsed().as_secs_f64();

    // 4. Cross-slice clusters.
    let t = Instant::now();
    let offsets: Vec<usize> = results
        .iter()
        .scan(0usize, |acc, r| {
            let o = *acc;
            *acc += r.values.len();
            Some(o)
        })
        .collect();
    let total: usize = results.iter().map(|r| r.values.len()).sum();
    let mut parent: Vec<usize> = (0..total).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let overlaps: Vec<Mat<f64>> = (0..results.len().saturating_sub(1))
        .into_par_iter()
        .map(|j| {
            let (ya, yb) = (&results[j].vectors, &results[j + 1].vectors);
            let mut c = Mat::<f64>::zeros(ya.ncols(), yb.ncols());
            if ya.ncols() == 0 || yb.ncols() == 0 {
                return c;
            }
            let myb = Mat::<f64>::from_fn(yb.nrows(), yb.ncols(), |i, c| mass[i] * yb[(i, c)]);
            matmul(
                c.as_mut(),
                Accum::Replace,
                ya.transpose(),
                myb.as_ref(),
                1.0,
                Par::Seq,
            );
            c
        })
        .collect();
    let mut max_overlap = 0.0f64;
    for (j, c) in overlaps.iter().enumerate() {
        for a in 0..c.nrows() {
            for bcol in 0..c.ncols() {
                let o = c[(a, bcol)].abs();
                if o > OVERLAP_TOL {
                    let (ra, rb) = (
                        find(&mut parent, offsets[j] + a),
                        find(&mut parent, offsets[j + 1] + bcol),
                    );
                    parent[ra.max(rb)] = ra.min(rb);
                }
                if o < 0.5 {
                    max_overlap = max_overlap.max(o);
                }
            }
        }
    }
    drop(overlaps);
    info.cross_slice_overlap = max_overlap;
    let mut clusters: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for g in 0..total {
        let r = find(&mut parent, g);
        clusters.entry(r).or_default().push(g);
    }
    let locate = |g: usize| -> (usize, usize) {
        let s = offsets.partition_point(|&o| o <= g) - 1;
        (s, g - offsets[s])
    };
    // (λ, source): source = (slice, column) for a single pair, (usize::MAX − cluster,
    // column) for a pair re-extracted from a cluster.
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(total);
    let mut multi: Vec<Vec<usize>> = Vec::new();
    for members in clusters.values() {
        if members.len() == 1 {
            let (s, c) = locate(members[0]);
            pairs.push((results[s].values[c], s, c));
        } else {
            multi.push(members.clone());
        }
    }
    let cluster_out: Vec<(Vec<f64>, Mat<f64>, usize)> = multi
        .par_iter()
        .map(|members| {
            let cols = Mat::<f64>::from_fn(n, members.len(), |i, c| {
                let (s, cc) = locate(members[c]);
                results[s].vectors[(i, cc)]
            });
            rayleigh_ritz_pencil(stiffness, mass, cols.as_ref(), DUPLICATE_TOL, Par::Seq)
        })
        .collect();
    for (ci, (vals, _, dropped)) in cluster_out.iter().enumerate() {
        info.cross_slice_pairs += multi[ci].len();
        info.duplicates_removed += dropped;
        for (c, &lam) in vals.iter().enumerate() {
            pairs.push((lam, usize::MAX - ci, c));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    timings.cross_slice = t.elapsed().as_secs_f64();

    // 5. Check the count and assemble.
    let t = Instant::now();
    let in_range = pairs.iter().filter(|p| p.0 < b && p.0 >= sigma0).count();
    if in_range != count_b || pairs.len() < k {
        let bad = results
            .iter()
            .position(|r| !r.complete)
            .unwrap_or(s_count - 1);
        return Err(EigenError::NoConvergence {
            slice: bad,
            found: in_range,
            expected: count_b,
        });
    }
    let mut vectors = Mat::<f64>::zeros(n, k);
    let mut values = Vec::with_capacity(k);
    for (c, &(lam, src, col)) in pairs.iter().take(k).enumerate() {
        values.push(lam);
        let from = if src < results.len() {
            results[src].vectors.col(col)
        } else {
            cluster_out[usize::MAX - src].1.col(col)
        };
        vectors.col_mut(c).copy_from(from);
    }
    drop(results);
    drop(cluster_out);
    let spec = Spectrum { values, vectors };
    info.max_residual = max_residual(stiffness, mass, &spec, floor);
    if !(info.max_residual <= RESIDUAL_LIMIT) && too_inaccurate(stiffness, mass, &spec, floor) {
        return Err(EigenError::Inaccurate {
            method: "the sparse slicing's",
            max_residual: info.max_residual,
            limit: RESIDUAL_LIMIT,
        });
    }
    if options.verify_orthogonality {
        info.orthogonality_error = Some(orthogonality_error(mass, spec.vectors.as_ref()));
    }
    timings.finish = t.elapsed().as_secs_f64();
    timings.total = t_total.elapsed().as_secs_f64();
    info.timings = timings;
    Ok((spec, info))
}

/// Number of spectrum slices when `EigenOptions::slices` is `None`: 2 up to k = 200, 4
/// above. Fewer, larger slices need fewer Lanczos steps in all (a slice's basis grows to
/// 2.7× its count with one slice, 3.6–4.2× with two, 5–6× with four, because the
/// eigenvalues at a slice's inner edges converge slowest), more slices run more of the
/// work in parallel and keep each basis small. Measured on 10K-point MFLO clouds on 2
/// cores: two slices fastest at k = 50, 100 and 200, two to four about equal at k = 300;
/// the meshes' k = 300 keeps the four slices of the eigen benchmark (docs/eigensolver.md).
/// Depends on k only, so results do not depend on the thread count.
pub(crate) fn default_slices(k: usize) -> usize {
    if k <= 200 { 2 } else { 4 }
}

/// Where the first of two slices ends, as a fraction of [σ₀, b). The upper slice
/// converges more slowly (unwanted eigenvalues crowd both its edges, while the lower slice
/// has the gap above λ₀ below it), so an even split leaves the upper slice's basis
/// ~20 % larger and the lower core idle at the end; measured on 3K–10K-point MFLO clouds
/// (k = 100), 0.52–0.56 balanced the bases ([192, 232] → [200, 216–224]).
const TWO_SLICE_SPLIT: f64 = 0.54;

/// The same where the first slice's task also factorises K(σ₀) (the interior boundary
/// was factorised beside the accepted bound): one factorisation more on its core. On the
/// same clouds 0.52 took the fewest block steps and extractions (50/50/51 and 8 at 3K/4K/10K,
/// against 51/52/52 and 9 at 0.54 and 51/51/52 and 9 at 0.50) and balanced the two cores'
/// busy times within 5–6 %.
const TWO_SLICE_SPLIT_WITH_SIGMA0: f64 = 0.52;

/// The s − 1 interior boundaries of s slices of [σ₀, b): equal widths, except for two
/// slices ([`TWO_SLICE_SPLIT`], or [`TWO_SLICE_SPLIT_WITH_SIGMA0`] if `first_factors_sigma0`).
fn interior_boundaries(sigma0: f64, b: f64, s: usize, first_factors_sigma0: bool) -> Vec<f64> {
    if s == 2 {
        let split = if first_factors_sigma0 {
            TWO_SLICE_SPLIT_WITH_SIGMA0
        } else {
            TWO_SLICE_SPLIT
        };
        return vec![sigma0 + split * (b - sigma0)];
    }
    let width = (b - sigma0) / s as f64;
    (1..s).map(|i| sigma0 + width * i as f64).collect()
}

/// A bound candidate from the trace of M⁻¹W (see the bracketing step of
/// [`smallest_eigenpairs`]): 4·target·tr(M⁻¹W)/n², or `None` if that is not a positive
/// finite number.
fn trace_candidate(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    target: usize,
) -> Option<f64> {
    let n = mass.len();
    let mut trace = 0.0;
    for (j, &mj) in mass.iter().enumerate() {
        let rows = stiffness.symbolic().row_idx_of_col_raw(j);
        let vals = stiffness.val_of_col(j);
        for (&r, &v) in rows.iter().zip(vals) {
            if r == j {
                trace += v / mj;
            }
        }
    }
    let b = 4.0 * target as f64 * trace / (n as f64 * n as f64);
    (b.is_finite() && b > 0.0).then_some(b)
}

/// Interior slice boundaries of [`SlicePlan::Decades`]: the points b·10⁻ʲ above 10·|σ₀|,
/// counted by their inertia; a point is dropped where the interval below it holds no
/// eigenvalue (so an empty stretch joins the slice above, whose shift then stays among its
/// eigenvalues); every interval holding more than `cap` eigenvalues is cut into equal
/// widths. Returns (shift, count, nudges), ascending.
fn decade_boundaries(
    sys: &ShiftedSystem<'_>,
    sigma0: f64,
    (b, count_b): (f64, usize),
    cap: usize,
    info: &mut EigenInfo,
) -> Result<Vec<(f64, usize, usize)>, EigenError> {
    let floor = 10.0 * sigma0.abs();
    let xs: Vec<f64> = (1..60)
        .map(|j| b / 10f64.powi(j))
        .take_while(|&x| x > floor)
        .collect();
    let count = |xs: &[f64], step: f64| -> Result<Vec<(f64, usize, usize)>, EigenError> {
        xs.par_iter()
            .map(|&x| factor_near(sys, x, step * x).map(|f| (f.shift, f.inertia, f.nudges)))
            .collect()
    };
    let mut pts = count(&xs, 1e-6)?;
    info.factorizations += pts.len();
    pts.reverse();
    let mut kept: Vec<(f64, usize, usize)> = Vec::new();
    for q in pts {
        let below = kept.last().map_or(0, |x| x.1);
        if q.1 > below && q.1 <= count_b && q.0 > sigma0 && q.0 < b {
            kept.push(q);
        }
    }
    // Cut crowded intervals.
    let mut out = Vec::new();
    let mut lo = (sigma0, 0usize);
    for hi in kept
        .iter()
        .map(|x| (x.0, x.1))
        .chain(std::iter::once((b, count_b)))
    {
        let c = hi.1 - lo.1;
        if c > cap {
            let pieces = c.div_ceil(cap);
            let w = (hi.0 - lo.0) / pieces as f64;
            let inner: Vec<f64> = (1..pieces).map(|i| lo.0 + w * i as f64).collect();
            let mut cut = count(&inner, 1e-6 * w / inner.last().map_or(1.0, |x| x.abs()))?;
            info.factorizations += cut.len();
            cut.retain(|q| q.1 >= lo.1 && q.1 <= hi.1);
            out.extend(cut);
        }
        if hi.0 < b {
            out.push(
                kept.iter()
                    .copied()
                    .find(|x| x.0 == hi.0)
                    .unwrap_or((hi.0, hi.1, 0)),
            );
        }
        lo = hi;
    }
    // Strictly increasing shifts, non-decreasing counts.
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.dedup_by(|a, b| a.0 == b.0);
    Ok(out)
}

/// Move σ₀ down (×10 each time) until no eigenvalue lies below it.
fn lower_sigma0(
    sys: &ShiftedSystem<'_>,
    mut fs: ShiftedFactor,
    info: &mut EigenInfo,
) -> Result<ShiftedFactor, EigenError> {
    let mut tries = 0;
    while fs.inertia > 0 {
        tries += 1;
        if tries > 30 {
            return Err(EigenError::NotSemiDefinite {
                shift: fs.shift,
                count: fs.inertia,
            });
        }
        let sigma0 = fs.shift * 10.0;
        fs = sys.factor(sigma0, 1e-3 * sigma0.abs())?;
        info.factorizations += 1;
    }
    Ok(fs)
}

/// Why the slice phase stopped: an error, or the first slice's factorisation of σ₀ (done
/// inside its task) found σ₀ unusable (eigenvalues below it, or nudged off the value the
/// slices were cut at): σ₀ is then moved and the phase rerun.
enum SliceFailure {
    Eigen(EigenError),
    Sigma0(ShiftedFactor),
}

impl From<EigenError> for SliceFailure {
    fn from(e: EigenError) -> Self {
        SliceFailure::Eigen(e)
    }
}

/// The slices [σ₀, x₁), [x₁, x₂), …, [x_{s−1}, b), each counted exactly by the inertia at
/// its ends, run in parallel; results in slice order. `f_sigma0`: the factor of K(σ₀) if
/// already computed, else the first slice's task computes it.
#[allow(clippy::too_many_arguments)]
fn run_slices(
    sys: &ShiftedSystem<'_>,
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    dperm: &[f64],
    options: &EigenOptions,
    sigma0: f64,
    f_sigma0: Option<&ShiftedFactor>,
    interior_counts: &[(f64, usize, usize)],
    (b, count_b): (f64, usize),
) -> Result<Vec<SliceOut>, SliceFailure> {
    let floor = sigma0.abs();
    let s_count = interior_counts.len() + 1;
    let mut bounds = vec![(sigma0, 0usize)];
    bounds.extend(interior_counts.iter().map(|f| (f.0, f.1)));
    bounds.push((b, count_b));
    for w in bounds.windows(2) {
        if w[1].1 < w[0].1 || w[1].0 <= w[0].0 {
            return Err(EigenError::Factorization(format!(
                "inconsistent inertia: {} eigenvalues below {} but {} below {}",
                w[0].1, w[0].0, w[1].1, w[1].0
            ))
            .into());
        }
    }
    let tasks: Vec<SliceTask> = (0..s_count)
        .map(|i| SliceTask {
            index: i,
            lower: bounds[i].0,
            upper: bounds[i + 1].0,
            expected: bounds[i + 1].1 - bounds[i].1,
            lambda_floor: floor,
        })
        .collect();
    // Run order: the higher slices hold more eigenvalues and take more blocks (the count
    // grows with λ), and rayon's halving hands each thread a contiguous half of the list,
    // so pair them as (0, S−1), (1, S−2), … to balance the two halves. The results are put
    // back in slice order, so nothing depends on the schedule.
    let order: Vec<usize> = (0..s_count)
        .map(|i| {
            if i % 2 == 0 {
                i / 2
            } else {
                s_count - 1 - i / 2
            }
        })
        .collect();
    let mut unordered: Vec<(usize, SliceOut)> = order
        .par_iter()
        .map(|&i| -> Result<(usize, SliceOut), SliceFailure> {
            let task = &tasks[i];
            if task.expected == 0 && task.index > 0 {
                return Ok((i, SliceOut::empty(stiffness.nrows(), task)));
            }
            let tf = Instant::now();
            // The first slice's refinement needs K(σ₀); factorised here if not yet.
            let own_sigma0 = if task.index == 0 && f_sigma0.is_none() {
                let fs = sys.factor(sigma0, 1e-3 * sigma0.abs())?;
                if fs.inertia > 0 || fs.shift != sigma0 {
                    return Err(SliceFailure::Sigma0(fs));
                }
                Some(fs)
            } else {
                None
            };
            let centre = 0.5 * (task.lower + task.upper);
            let f = sys.factor(centre, 1e-6 * (task.upper - task.lower))?;
            let factor_seconds = tf.elapsed().as_secs_f64();
            let r = run_slice(sys, &f, dperm, task, options);
            let mut slice_info = r.info;
            slice_info.factor_seconds = factor_seconds;
            let tr = Instant::now();
            // Slices above the first: the Rayleigh–Ritz of (W, M) on the Lanczos vectors
            // alone usually meets the tolerance already (measured: ≤ 8.4e-11 on the 3K–10K
            // MFLO clouds and FAUST's k = 300 LBO); that is checked with the exact residuals
            // and the inverse-iteration step below is only run where it is not.
            let mut accepted = None;
            if task.index > 0 {
                let phi = unscale(sys, dperm, r.vectors.as_ref());
                let (values, vectors, dropped) =
                    rayleigh_ritz_pencil(stiffness, mass, phi.as_ref(), 1e-12, Par::Seq);
                drop(phi);
                let spec = Spectrum { values, vectors };
                if residuals(stiffness, mass, &spec, floor)
                    .iter()
                    .all(|&x| x <= options.tol)
                {
                    accepted = Some((spec.values, spec.vectors, dropped));
                }
            }
            let (values, vectors, dropped) = match accepted {
                Some(x) => {
                    drop(f);
                    x
                }
                None => {
                    slice_info.refined = true;
                    // The residual left by one inverse-iteration step is ~ δ·|λ − σ| (δ:
                    // error of the Lanczos vector): relative to |λ| that is small except for
                    // λ ≈ 0 in the first slice, whose centre is far from 0. That slice is
                    // refined with K(σ₀) instead (|σ₀| is the residual floor; K(σ₀) is
                    // positive definite, so its LDLᵀ is also free of element growth).
                    let phi = if task.index == 0 {
                        drop(f);
                        let fs = own_sigma0
                            .as_ref()
                            .or(f_sigma0)
                            .ok_or_else(|| EigenError::Factorization("σ₀ not factorised".into()))?;
                        inverse_iteration(sys, fs, dperm, r.vectors)
                    } else {
                        let phi = inverse_iteration(sys, &f, dperm, r.vectors);
                        drop(f);
                        phi
                    };
                    rayleigh_ritz_pencil(stiffness, mass, phi.as_ref(), 1e-12, Par::Seq)
                }
            };
            slice_info.refine_seconds = tr.elapsed().as_secs_f64();
            Ok((
                i,
                SliceOut {
                    values,
                    vectors,
                    info: slice_info,
                    complete: r.complete,
                    dropped,
                },
            ))
        })
        .collect::<Result<_, _>>()?;
    unordered.sort_by_key(|x| x.0);
    Ok(unordered.into_iter().map(|x| x.1).collect())
}

/// Refined pairs of one slice, in the original coordinates.
struct SliceOut {
    values: Vec<f64>,
    /// M-orthonormal columns φ (original ordering).
    vectors: Mat<f64>,
    info: SliceInfo,
    complete: bool,
    /// Directions dropped by the slice's Rayleigh–Ritz as linearly dependent.
    dropped: usize,
}

impl SliceOut {
    /// A slice with no eigenvalue by inertia: nothing to compute.
    fn empty(n: usize, task: &SliceTask) -> SliceOut {
        SliceOut {
            values: Vec::new(),
            vectors: Mat::zeros(n, 0),
            info: SliceInfo {
                lower: task.lower,
                upper: task.upper,
                ..SliceInfo::default()
            },
            complete: true,
            dropped: 0,
        }
    }
}

/// φ = D⁻¹ y in the original ordering, for the columns y of `y` (permuted, M^{1/2}-scaled
/// coordinates of the Lanczos vectors).
fn unscale(sys: &ShiftedSystem<'_>, dperm: &[f64], y: MatRef<'_, f64>) -> Mat<f64> {
    let (n, r) = (y.nrows(), y.ncols());
    let fwd = &sys.perm_fwd;
    let mut phi = Mat::<f64>::zeros(n, r);
    for c in 0..r {
        let (src, mut dst) = (y.col(c), phi.col_mut(c));
        for i in 0..n {
            dst[fwd[i]] = src[i] / dperm[i];
        }
    }
    phi
}

/// One step of inverse iteration in the original coordinates: φ = K(σ)⁻¹ M φ_old with
/// φ_old = D⁻¹ y (permuted, D = M^{1/2}), i.e. φ = K(σ)⁻¹ D y; returned un-permuted.
fn inverse_iteration(
    sys: &ShiftedSystem<'_>,
    factor: &ShiftedFactor,
    dperm: &[f64],
    y: Mat<f64>,
) -> Mat<f64> {
    let (n, r) = (y.nrows(), y.ncols());
    let mut buf = vec![0.0f64; n * r];
    for c in 0..r {
        let col = y.col(c);
        for i in 0..n {
            buf[i * r + c] = dperm[i] * col[i];
        }
    }
    drop(y);
    if r > 0 {
        sys.solve_rows(factor, &mut buf, r);
    }
    let fwd = &sys.perm_fwd;
    let mut phi = Mat::<f64>::zeros(n, r);
    for c in 0..r {
        let mut col = phi.col_mut(c);
        for i in 0..n {
            col[fwd[i]] = buf[i * r + c];
        }
    }
    phi
}

/// Largest ‖Wφ − λMφ‖ / (max(|λ|, floor)·‖Mφ‖) over the pairs of `spec`.
pub fn max_residual(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    spec: &Spectrum,
    floor: f64,
) -> f64 {
    residuals(stiffness, mass, spec, floor)
        .into_iter()
        .fold(0.0, f64::max)
}

/// Relative residual ‖Wφ − λMφ‖ / (max(|λ|, floor)·‖Mφ‖) of every pair of `spec`.
/// W φ is formed [`spmm::BLOCK`] pairs at a time (one pass over W per block, blocks in
/// parallel).
pub fn residuals(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    spec: &Spectrum,
    floor: f64,
) -> Vec<f64> {
    residual_parts(stiffness, mass, spec)
        .into_iter()
        .zip(&spec.values)
        .map(|((rn, mn, _), lam)| rn / (lam.abs().max(floor) * mn))
        .collect()
}

/// (‖Wφ − λMφ‖, ‖Mφ‖, ‖φ‖) of every pair of `spec`, W φ formed [`spmm::BLOCK`] pairs at a
/// time (one pass over W per block, blocks in parallel).
fn residual_parts(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    spec: &Spectrum,
) -> Vec<(f64, f64, f64)> {
    const B: usize = spmm::BLOCK;
    let n = mass.len();
    let k = spec.values.len();
    let starts: Vec<usize> = (0..k).step_by(B).collect();
    let per_block: Vec<Vec<(f64, f64, f64)>> = starts
        .par_iter()
        .map(|&c0| {
            let w = B.min(k - c0);
            let wphi = spmm::block_product(stiffness, spec.vectors.as_ref(), c0, w);
            (0..w)
                .map(|c| {
                    let (lam, phi) = (spec.values[c0 + c], spec.vectors.col(c0 + c));
                    let (mut rn, mut mn, mut pn) = (0.0f64, 0.0f64, 0.0f64);
                    for i in 0..n {
                        let mphi = mass[i] * phi[i];
                        let r = wphi[i * B + c] - lam * mphi;
                        rn += r * r;
                        mn += mphi * mphi;
                        pn += phi[i] * phi[i];
                    }
                    (rn.sqrt(), mn.sqrt(), pn.sqrt())
                })
                .collect()
        })
        .collect();
    per_block.into_iter().flatten().collect()
}

/// Whether a path's output is too inaccurate to return: some pair has a relative residual
/// above [`RESIDUAL_LIMIT`] *and* a normwise backward error
/// ‖Wφ − λMφ‖ / (‖W‖_∞‖φ‖ + |λ|‖Mφ‖) above 1e-10. (The relative residual alone also
/// flags pairs that are exact to rounding: the null vector of a tiny connected component
/// has ‖Mφ‖ ~ its small masses, against which the rounding of W's row sums is large.)
fn too_inaccurate(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    spec: &Spectrum,
    floor: f64,
) -> bool {
    let w_norm = (0..stiffness.ncols())
        .map(|j| stiffness.val_of_col(j).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    residual_parts(stiffness, mass, spec)
        .into_iter()
        .zip(&spec.values)
        .any(|((rn, mn, pn), lam)| {
            let relative = rn / (lam.abs().max(floor) * mn);
            let backward = rn / (w_norm * pn + lam.abs() * mn);
            !(relative <= RESIDUAL_LIMIT) && !(backward <= 1e-10)
        })
}

/// ‖ΦᵀMΦ − I‖max.
pub fn orthogonality_error(mass: &[f64], vectors: MatRef<'_, f64>) -> f64 {
    let (n, k) = (vectors.nrows(), vectors.ncols());
    let scaled = Mat::<f64>::from_fn(n, k, |i, j| vectors[(i, j)] * mass[i].sqrt());
    let mut g = Mat::<f64>::zeros(k, k);
    matmul(
        g.as_mut(),
        Accum::Replace,
        scaled.transpose(),
        scaled.as_ref(),
        1.0,
        Par::rayon(0),
    );
    let mut e = 0.0f64;
    for a in 0..k {
        for b in 0..k {
            let want = if a == b { 1.0 } else { 0.0 };
            e = e.max((g[(a, b)] - want).abs());
        }
    }
    e
}

#[cfg(test)]
mod tests {

    /// The path graph Laplacian on n nodes times `scale` (eigenvalues
    /// scale · (2 − 2cos(πj/n))): with unit masses, far from Weyl's estimate for large or
    /// small scales.
    fn scaled_path_laplacian(n: usize, scale: f64) -> SparseColMat<usize, f64> {
        let t: Vec<faer::sparse::Triplet<usize, usize, f64>> =
            super::super::test_support::path_laplacian(n)
                .as_ref()
                .triplet_iter()
                .map(|e| faer::sparse::Triplet::new(e.row, e.col, scale * *e.val))
                .collect();
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    #[test]
    fn bound_search_crosses_a_wide_gap_with_unit_mass() {
        // λ₀ = 0 and λ₁ ≈ 20 far above Weyl's estimate for unit masses (≈ 0.2): the
        // count stays 1 over several growing bounds, which must still advance (a point
        // cloud's GL/MFLO operators look like this).
        let n = 700;
        let scale = 1e6;
        let w = scaled_path_laplacian(n, scale);
        let mass = vec![1.0; n];
        let (s, _) = smallest_eigenpairs(&w, &mass, 10, &EigenOptions::default()).unwrap();
        for (j, v) in s.values.iter().enumerate() {
            let exact = scale * (2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos());
            assert!(
                (v - exact).abs() <= 1e-8 * exact.max(1.0),
                "{j}: {v} vs {exact}"
            );
        }
    }

    #[test]
    fn bound_search_descends_when_every_eigenvalue_is_below_weyl() {
        // The mirror case: λ_max = 4e-6, far below Weyl's estimate for unit masses
        // (≈ 0.18 for k = 10), so the first bounds all count every eigenvalue. The upper
        // end must keep moving down to λ_k; if it stalls, the search falls back to the
        // whole spectrum as one slice (correct values, but n eigenpairs computed: a
        // 3,000-point MFLO cloud in large coordinates took 40 s instead of 0.2 s).
        let n = 700;
        let k = 10;
        let scale = 1e-6;
        let w = scaled_path_laplacian(n, scale);
        let mass = vec![1.0; n];
        let options = EigenOptions::default();
        let (s, info) = smallest_eigenpairs(&w, &mass, k, &options).unwrap();
        let slack = (k / 8).max(options.block_size);
        assert!(
            info.count_below_upper >= k && info.count_below_upper <= k + slack,
            "upper bound counts {} eigenvalues (k = {k}, slack {slack}) after {} attempts",
            info.count_below_upper,
            info.bound_attempts
        );
        for (j, v) in s.values.iter().enumerate() {
            let exact = scale * (2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos());
            assert!(
                (v - exact).abs() <= 1e-8 * exact.max(scale),
                "{j}: {v} vs {exact}"
            );
        }
    }

    use super::*;
    use crate::spectrum::test_support::planted_bad_mass;

    #[test]
    fn a_diagonal_pencil_has_its_closed_form_pairs() {
        // W = diag(w) with a stored explicit zero off the diagonal, M = diag(m): λ = w/m
        // ascending, φ = e_i/√m_i. n = 8000 is above every dense threshold.
        use faer::sparse::Triplet;
        let n = 8000;
        let w: Vec<f64> = (0..n).map(|i| ((i * 7919) % n) as f64 * 0.01).collect();
        let m: Vec<f64> = (0..n).map(|i| 0.5 + (i % 3) as f64).collect();
        let mut t: Vec<Triplet<usize, usize, f64>> =
            (0..n).map(|i| Triplet::new(i, i, w[i])).collect();
        t.push(Triplet::new(0, 1, 0.0));
        t.push(Triplet::new(1, 0, 0.0));
        let wm = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        let (s, info) = smallest_eigenpairs(&wm, &m, 12, &EigenOptions::default()).unwrap();
        assert_eq!(info.method, EigenMethod::Diagonal);
        let mut exact: Vec<(f64, usize)> = (0..n).map(|i| (w[i] / m[i], i)).collect();
        exact.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (c, &(l, i)) in exact.iter().take(12).enumerate() {
            assert_eq!(s.values[c], l);
            assert!((s.vectors[(i, c)] - 1.0 / m[i].sqrt()).abs() < 1e-15);
        }
        assert!(max_residual(&wm, &m, &s, 1e-2) < 1e-14);
        // One non-zero off the diagonal: not this path.
        let mut t2: Vec<Triplet<usize, usize, f64>> =
            (0..n).map(|i| Triplet::new(i, i, w[i] + 1.0)).collect();
        t2.push(Triplet::new(0, 1, -0.5));
        t2.push(Triplet::new(1, 0, -0.5));
        let w2 = SparseColMat::try_new_from_triplets(n, n, &t2).unwrap();
        assert!(diagonal_pairs(&w2, &m, 12).is_none());
    }

    #[test]
    fn residuals_match_the_definition_across_blocks() {
        // W = path Laplacian on 3 nodes, M = diag(1, 2, 3); pairs that are not eigenpairs,
        // 11 of them so the second block of `residuals` is partial. Expected: Wφ − λMφ
        // written out densely per column, and column 0 by hand below.
        let w = super::super::test_support::path_laplacian(3);
        let mass = vec![1.0, 2.0, 3.0];
        let dense = [[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]];
        let k = 11;
        let values: Vec<f64> = (0..k).map(|c| 0.5 * c as f64).collect();
        let vectors = Mat::<f64>::from_fn(3, k, |i, c| {
            if i == c % 3 {
                (c + 1) as f64
            } else {
                0.1 * i as f64
            }
        });
        let floor = 0.25;
        let spec = Spectrum {
            values: values.clone(),
            vectors: vectors.clone(),
        };
        let got = residuals(&w, &mass, &spec, floor);
        assert_eq!(got.len(), k);
        for c in 0..k {
            let phi: Vec<f64> = (0..3).map(|i| vectors[(i, c)]).collect();
            let r: Vec<f64> = (0..3)
                .map(|i| {
                    (0..3).map(|j| dense[i][j] * phi[j]).sum::<f64>() - values[c] * mass[i] * phi[i]
                })
                .collect();
            let rn = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mn = (0..3)
                .map(|i| (mass[i] * phi[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            let want = rn / (values[c].abs().max(floor) * mn);
            assert!(
                (got[c] - want).abs() <= 1e-14 * want.max(1.0),
                "{c}: {} vs {want}",
                got[c]
            );
        }
        // Column 0 by hand: φ = (1, 0.1, 0.2), λ = 0 (floor 0.25): Wφ = (0.9, −1, 0.1),
        // Mφ = (1, 0.2, 0.6) → √1.82 / (0.25 · √1.4).
        let hand = 1.82f64.sqrt() / (0.25 * 1.4f64.sqrt());
        assert!((got[0] - hand).abs() < 1e-12, "{} vs {hand}", got[0]);
        // An exact eigenpair has no residual: λ = 0 with the constant vector.
        let exact = Spectrum {
            values: vec![0.0],
            vectors: Mat::from_fn(3, 1, |_, _| 1.0),
        };
        assert!(residuals(&w, &mass, &exact, 1.0)[0] < 1e-15);
    }

    /// Graph Laplacian of an a × b grid (unit mass): eigenvalues μ_i + μ_j with
    /// μ_i = 2 − 2cos(πi/a), ν_j = 2 − 2cos(πj/b); for a = b every μ_i + μ_j with i ≠ j is
    /// double.
    fn grid(a: usize, b: usize) -> (SparseColMat<usize, f64>, Vec<f64>) {
        let idx = |i: usize, j: usize| i * b + j;
        let mut t = Vec::new();
        for i in 0..a {
            for j in 0..b {
                let mut deg = 0.0;
                for (di, dj) in [(1usize, 0usize), (0, 1)] {
                    let (ii, jj) = (i + di, j + dj);
                    if ii < a && jj < b {
                        t.push(faer::sparse::Triplet::new(idx(i, j), idx(ii, jj), -1.0));
                        t.push(faer::sparse::Triplet::new(idx(ii, jj), idx(i, j), -1.0));
                    }
                }
                for (ii, jj) in [
                    (i.wrapping_sub(1), j),
                    (i + 1, j),
                    (i, j.wrapping_sub(1)),
                    (i, j + 1),
                ] {
                    if ii < a && jj < b {
                        deg += 1.0;
                    }
                }
                t.push(faer::sparse::Triplet::new(idx(i, j), idx(i, j), deg));
            }
        }
        let mut exact = Vec::new();
        for i in 0..a {
            for j in 0..b {
                let mu = |x: usize, n: usize| {
                    2.0 - 2.0 * (std::f64::consts::PI * x as f64 / n as f64).cos()
                };
                exact.push(mu(i, a) + mu(j, b));
            }
        }
        exact.sort_by(|x, y| x.total_cmp(y));
        (
            SparseColMat::try_new_from_triplets(a * b, a * b, &t).unwrap(),
            exact,
        )
    }

    #[test]
    fn adaptive_extraction_schedule_misses_no_pair() {
        // A square grid (double eigenvalues, some on either side of a slice boundary) cut
        // into 4 slices: with the adaptive Rayleigh–Ritz schedule and with the fixed one,
        // every slice must find its inertia count and every eigenvalue must match the
        // closed form (a missed pair shifts every later one to the next eigenvalue).
        let (w, exact) = grid(34, 34);
        let mass = vec![1.0; w.nrows()];
        let k = 90;
        for adaptive in [true, false] {
            let opts = EigenOptions {
                slices: Some(4),
                rr_adaptive: adaptive,
                ..Default::default()
            };
            let (s, info) = smallest_eigenpairs(&w, &mass, k, &opts).unwrap();
            assert_eq!(info.method, EigenMethod::SparseSlicing);
            assert_eq!(info.slices.len(), 4);
            for sl in &info.slices {
                assert_eq!(sl.found, sl.expected, "adaptive {adaptive}: {sl:?}");
                // The checks before completion are the band ones (eigenvalues and the
                // last block rows only); the dense eigendecomposition runs once, at the
                // extraction that completes the slice.
                assert_eq!(sl.dense_extractions, 1, "adaptive {adaptive}: {sl:?}");
            }
            assert!(
                info.slices.iter().any(|sl| sl.rayleigh_ritz > 1),
                "adaptive {adaptive}: no slice needed a check before completion"
            );
            for i in 0..k {
                assert!(
                    (s.values[i] - exact[i]).abs() <= 1e-9 * exact[i].max(1e-3),
                    "adaptive {adaptive}: λ{i} = {}, exact {}",
                    s.values[i],
                    exact[i]
                );
            }
            assert!(info.max_residual <= 1e-8, "{}", info.max_residual);
        }
    }

    #[test]
    fn sigma0_above_a_negative_eigenvalue_is_moved_and_the_slices_rerun() {
        // W = 5·L − 0.025·I on a 30 × 30 grid: eigenvalues 5·μ − 0.025, one of them
        // negative (the constant vector). Weyl's candidate (unit masses) is far below λ_k,
        // so the bound is accepted after the first round with the interior boundary
        // factorised beside it, and σ₀ (−7e-4 from Weyl's estimate, above −0.025) is first
        // factorised inside the first slice's task: it must find the eigenvalue below σ₀,
        // hand the factor back, and the slices must be rerun from σ₀ moved below −0.025,
        // returning the negative eigenvalue with the others.
        let (l, exact) = grid(30, 30);
        let n = l.nrows();
        let mut t = Vec::new();
        for j in 0..n {
            for (&r, &v) in l
                .symbolic()
                .row_idx_of_col_raw(j)
                .iter()
                .zip(l.val_of_col(j))
            {
                let x = 5.0 * v - if r == j { 0.025 } else { 0.0 };
                t.push(faer::sparse::Triplet::new(r, j, x));
            }
        }
        let w = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        let mass = vec![1.0; n];
        let k = 40; // enough for two slices of 8-column blocks
        // By default the negative eigenvalue (−6e-4 of the scale 40) is refused.
        let e = smallest_eigenpairs(&w, &mass, k, &EigenOptions::default()).unwrap_err();
        assert!(
            matches!(e, EigenError::NotSemiDefinite { count: 1, .. }),
            "{e}"
        );
        let opts = EigenOptions {
            allow_indefinite: true,
            ..EigenOptions::default()
        };
        let (s, info) = smallest_eigenpairs(&w, &mass, k, &opts).unwrap();
        assert_eq!(info.method, EigenMethod::SparseSlicing);
        assert!(
            info.bound_attempts >= 2,
            "bound accepted in the first round"
        );
        assert!(info.lower_bound < -0.025, "σ₀ = {}", info.lower_bound);
        for i in 0..k {
            let want = 5.0 * exact[i] - 0.025;
            assert!(
                (s.values[i] - want).abs() <= 1e-9 * want.abs().max(1e-2),
                "λ{i} = {}, exact {want}",
                s.values[i]
            );
        }
        assert!(info.max_residual <= 1e-8, "{}", info.max_residual);
    }

    #[test]
    fn unrefined_slices_meet_the_tolerance() {
        // The refinement's inverse-iteration step is skipped for a slice above the first
        // only when the Rayleigh–Ritz pairs of its Lanczos vectors already meet `tol`: every
        // pair returned from such a slice must then have a residual ≤ tol, the first slice
        // is always refined, and the eigenvalues match the closed form either way.
        let (w, exact) = grid(34, 34);
        let mass = vec![1.0; w.nrows()];
        let k = 90;
        let opts = EigenOptions {
            slices: Some(4),
            ..Default::default()
        };
        let (s, info) = smallest_eigenpairs(&w, &mass, k, &opts).unwrap();
        assert!(info.slices[0].refined);
        let skipped: Vec<&SliceInfo> = info.slices.iter().filter(|sl| !sl.refined).collect();
        assert!(!skipped.is_empty(), "no slice took the unrefined path");
        let res = residuals(&w, &mass, &s, info.residual_floor);
        for (i, &lam) in s.values.iter().enumerate() {
            assert!((lam - exact[i]).abs() <= 1e-9 * exact[i].max(1e-3), "λ{i}");
            if skipped.iter().any(|sl| lam >= sl.lower && lam < sl.upper) {
                assert!(res[i] <= opts.tol, "λ{i} = {lam}: residual {}", res[i]);
            }
        }
    }

    #[test]
    fn sparse_path_on_a_badly_scaled_planted_spectrum() {
        // Mass spanning 1e-8 … 1e2 with ‖M^{-1/2} W M^{-1/2}‖ ~ 1e12 (KLBO-like): the
        // eigenvalues 0, 1, …, 23 are planted; every pair must meet 1e-8 in the original
        // coordinates.
        let (w, m, exact) = planted_bad_mass(200, 24, 5);
        let k = 20;
        let opts = EigenOptions {
            dense_below: 0,
            verify_orthogonality: true,
            ..Default::default()
        };
        let (s, info) = smallest_eigenpairs(&w, &m, k, &opts).unwrap();
        assert_eq!(info.method, EigenMethod::SparseSlicing);
        for i in 0..k {
            let err = (s.values[i] - exact[i]).abs() / exact[i].max(1.0);
            assert!(err <= 1e-9, "λ{i} = {}, planted {}", s.values[i], exact[i]);
        }
        assert!(
            info.max_residual <= 1e-8,
            "max residual {}",
            info.max_residual
        );
        let orth = info.orthogonality_error.unwrap();
        assert!(orth <= 1e-8, "‖ΦᵀMΦ − I‖max = {orth}");
    }
}
