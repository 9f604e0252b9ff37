//! k-means (thesis eq. 2.22): greedy k-means++ seeding (Arthur & Vassilvitskii 2007, with
//! `2 + ⌊ln k⌋` candidates per step as in scikit-learn), then Lloyd iterations until the
//! total squared centre shift drops below `tol × mean feature variance` or the labels stop
//! changing, capped at `max_iter`. Weighted: every point counts with its weight in the
//! seeding probabilities, the centres and the inertia.
//!
//! Empty clusters (possible after a Lloyd step) are re-seeded at the point farthest from
//! its current centre (largest weighted squared distance; ties to the lowest index), one
//! distinct point per empty cluster.

use super::linalg::{CHUNK, chunks, col_rows, row_sq_norms, sq_dists_t, weighted_mean_var};
use super::{Dictionary, DictionaryError, check_data, check_size_and_stopping, invalid, mat_serde};
use crate::rng::Rng;
use faer::{Mat, MatRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// k-means parameters. Defaults: `k = 38` (the thesis's dictionary size, 4.2.2); the
/// rest is not from the thesis (scikit-learn's defaults: `max_iter = 300`, `tol = 1e-4`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KMeansParams {
    /// Number of clusters (codewords).
    pub k: usize,
    /// Cap on Lloyd iterations.
    pub max_iter: usize,
    /// Convergence threshold on Σ_k ‖c_k^new − c_k^old‖², relative to the mean per-feature
    /// variance of the data.
    pub tol: f64,
    /// Candidates tried per k-means++ step; `None` = `2 + ⌊ln k⌋`.
    pub local_trials: Option<usize>,
}

impl Default for KMeansParams {
    fn default() -> Self {
        KMeansParams {
            k: 38,
            max_iter: 300,
            tol: 1e-4,
            local_trials: None,
        }
    }
}

/// Diagnostics of a k-means fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KMeansInfo {
    /// Lloyd iterations run.
    pub iterations: usize,
    /// Whether the tolerance (or stable labels) was reached before the cap.
    pub converged: bool,
    /// Weighted inertia Σ w_i ‖x_i − c_{l(i)}‖² before each Lloyd update, then the final one.
    pub inertia: Vec<f64>,
    /// How many times an empty cluster was re-seeded.
    pub reseeded: usize,
}

/// A fitted k-means codebook.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KMeansModel {
    /// k × D centres, one per row.
    #[serde(with = "mat_serde")]
    pub centres: Mat<f64>,
    /// Weighted RMS distance of each cluster's points to its centre (0 for a cluster that
    /// ended empty or a single point).
    pub radii: Vec<f64>,
    /// Total weight of each cluster's points.
    pub masses: Vec<f64>,
    pub info: KMeansInfo,
}

impl KMeansParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), DictionaryError> {
        check_size_and_stopping("k", self.k, self.max_iter, self.tol)?;
        if self.local_trials == Some(0) {
            return Err(invalid("local_trials", "must be at least 1"));
        }
        Ok(())
    }
}

impl Dictionary for KMeansParams {
    type Model = KMeansModel;
    fn fit(
        &self,
        data: MatRef<'_, f64>,
        weights: Option<&[f64]>,
        seed: u64,
    ) -> Result<KMeansModel, DictionaryError> {
        fit(data, weights, self, seed)
    }
}

/// Fit k-means to the rows of `data`.
pub fn fit(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &KMeansParams,
    seed: u64,
) -> Result<KMeansModel, DictionaryError> {
    fit_impl(data, weights, params, seed, true)
}

/// `fit`; `allow_gram = false` forces the explicit path (the tests compare the two).
fn fit_impl(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &KMeansParams,
    seed: u64,
    allow_gram: bool,
) -> Result<KMeansModel, DictionaryError> {
    let (w, total) = prepare(data, weights, params)?;
    let norms = row_sq_norms(data);
    let mut rng = Rng::seed_from(seed);
    let (n, d) = (data.nrows(), data.ncols());
    // Few wide rows (signatures for EMR's anchors): the n × n distance matrix once by
    // one GEMM; seeding and Lloyd then work on it (see `lloyd_gram`). Explicit
    // distances would re-read all the data by skinny GEMMs at every seeding step and
    // every iteration.
    let gram =
        (allow_gram && d >= WIDE_ROWS && n <= GRAM_MAX_ROWS && n <= 2 * trials(params) * params.k)
            .then(|| gram_dist_matrix(data, &norms, &chunks(n)));
    let tol_abs = tol_abs(data, &w, total, params);
    if let Some(g) = &gram {
        let seeds = plus_plus(data, &norms, &w, params, &mut rng, Some(g));
        return Ok(lloyd_gram(data, &w, g, &seeds, params, tol_abs));
    }
    let centres = plus_plus(data, &norms, &w, params, &mut rng, None).1;
    Ok(lloyd_explicit(
        data, &norms, &w, centres, params, tol_abs, true, None,
    ))
}

/// `params.tol` in absolute terms: times the mean per-feature (weighted) variance.
fn tol_abs(data: MatRef<'_, f64>, w: &[f64], total: f64, params: &KMeansParams) -> f64 {
    let (_, var) = weighted_mean_var(data, w, total);
    params.tol * var.iter().sum::<f64>() / var.len() as f64
}

/// The checks of `fit`: (weights, their total).
fn prepare(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &KMeansParams,
) -> Result<(Vec<f64>, f64), DictionaryError> {
    params.validate()?;
    let (w, total) = check_data(data, weights)?;
    let positive = w.iter().filter(|&&v| v > 0.0).count();
    if positive < params.k {
        return Err(DictionaryError::TooFewPoints {
            points: positive,
            k: params.k,
        });
    }
    Ok((w, total))
}

/// The k-means++ seeding of [`fit`] alone: the k × D centres its Lloyd iterations start
/// from for `seed`, with distances computed explicitly (for few wide rows `fit` takes them
/// from a Gram matrix instead, which can differ in the last bits). With [`lloyd_from`],
/// this splits `fit` in two, e.g. to compare either half with another implementation.
pub fn kmeans_plus_plus(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &KMeansParams,
    seed: u64,
) -> Result<Mat<f64>, DictionaryError> {
    let (w, _) = prepare(data, weights, params)?;
    let norms = row_sq_norms(data);
    Ok(plus_plus(data, &norms, &w, params, &mut Rng::seed_from(seed), None).1)
}

/// How [`lloyd_from`] runs its Lloyd iterations (both give the same fit up to rounding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LloydMethod {
    /// Hamerly's bounds with incrementally updated cluster statistics (what [`fit`] runs).
    Hamerly,
    /// A full assignment and the statistics from scratch at every iteration (the
    /// reference the Hamerly path is tested against).
    Full,
}

/// Lloyd iterations of [`fit`] (explicit distances) from the given k × D centres `init`
/// instead of the k-means++ seeding: the fitted model and every iteration's total squared
/// centre shift Σ_k ‖c_k^new − c_k^old‖² (the quantity the tolerance is tested on).
/// An error if `init` is not `params.k` × D.
pub fn lloyd_from(
    data: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    params: &KMeansParams,
    init: MatRef<'_, f64>,
    method: LloydMethod,
) -> Result<(KMeansModel, Vec<f64>), DictionaryError> {
    let (w, total) = prepare(data, weights, params)?;
    if init.nrows() != params.k || init.ncols() != data.ncols() {
        return Err(invalid(
            "init",
            format!(
                "must be {} x {}, got {} x {}",
                params.k,
                data.ncols(),
                init.nrows(),
                init.ncols()
            ),
        ));
    }
    let norms = row_sq_norms(data);
    let tol = tol_abs(data, &w, total, params);
    let mut shifts = vec![];
    let m = lloyd_explicit(
        data,
        &norms,
        &w,
        init.to_owned(),
        params,
        tol,
        method == LloydMethod::Hamerly,
        Some(&mut shifts),
    );
    Ok((m, shifts))
}

/// Lloyd iterations from `centres` on the explicit data: with `hamerly`, by
/// `assign_hamerly` and incrementally updated statistics; else by a full `assign` and
/// statistics from scratch (the reference). With `shifts`, every iteration's total squared
/// centre shift is pushed to it.
#[allow(clippy::too_many_arguments)]
fn lloyd_explicit(
    data: MatRef<'_, f64>,
    norms: &[f64],
    w: &[f64],
    mut centres: Mat<f64>,
    params: &KMeansParams,
    tol_abs: f64,
    hamerly: bool,
    mut shifts: Option<&mut Vec<f64>>,
) -> KMeansModel {
    let (n, d) = (data.nrows(), data.ncols());
    let mut info = KMeansInfo {
        iterations: 0,
        converged: false,
        inertia: vec![],
        reseeded: 0,
    };
    let mut st = Hamerly {
        labels: vec![usize::MAX; n],
        upper: vec![0.0; n],
        lower: vec![0.0; n],
    };
    // The clusters' Σ w x, Σ w, Σ w ‖x‖² and positive-weight point counts, kept up to
    // date from the points that change cluster (after the first pass, a small fraction).
    let mut stats = Moves::zeros(params.k, d);
    for _ in 0..params.max_iter {
        if hamerly {
            let mv = assign_hamerly(data, norms, w, centres.as_ref(), &mut st);
            stats.add(&mv);
            stats.changed = mv.changed;
        } else {
            stats = full_stats(data, norms, w, centres.as_ref(), &mut st.labels);
        }
        let same = stats.changed == 0;
        for c in 0..params.k {
            if stats.counts[c] == 0 {
                // Nothing left but round-off of the added and removed contributions.
                stats.masses[c] = 0.0;
                stats.sqn[c] = 0.0;
                for j in 0..d {
                    stats.sums[(c, j)] = 0.0;
                }
            }
        }
        info.inertia.push(stats.inertia(centres.as_ref()));
        info.iterations += 1;
        let mut new = stats.sums.clone();
        let mut empty = vec![];
        for k in 0..params.k {
            if stats.counts[k] > 0 {
                for j in 0..d {
                    new[(k, j)] /= stats.masses[k];
                }
            } else {
                empty.push(k);
            }
        }
        if !empty.is_empty() {
            // Farthest points (weighted), distinct, in decreasing order.
            let dists = dists_to_labels(data, centres.as_ref(), &st.labels);
            let mut order: Vec<usize> = (0..n).filter(|&i| w[i] > 0.0).collect();
            order.sort_by(|&p, &q| {
                (w[q] * dists[q])
                    .total_cmp(&(w[p] * dists[p]))
                    .then(p.cmp(&q))
            });
            for (slot, &k) in empty.iter().enumerate() {
                let p = order[slot.min(order.len() - 1)];
                for j in 0..d {
                    new[(k, j)] = data[(p, j)];
                }
                info.reseeded += 1;
            }
        }
        let mut shift = 0.0;
        let mut moved = vec![0.0; params.k];
        for (k, m) in moved.iter_mut().enumerate() {
            let mut s2 = 0.0;
            for j in 0..d {
                let d = new[(k, j)] - centres[(k, j)];
                s2 += d * d;
            }
            shift += s2;
            *m = s2.sqrt();
        }
        if let Some(v) = shifts.as_deref_mut() {
            v.push(shift);
        }
        st.centres_moved(&moved);
        centres = new;
        if empty.is_empty() && (same || shift <= tol_abs) {
            info.converged = true;
            break;
        }
    }
    let a = assign(data, norms, w, centres.as_ref());
    info.inertia.push(a.inertia);
    let mut radii = vec![0.0; params.k];
    for (i, &l) in a.labels.iter().enumerate() {
        radii[l] += w[i] * a.dists[i];
    }
    for k in 0..params.k {
        radii[k] = if a.masses[k] > 0.0 {
            (radii[k] / a.masses[k]).sqrt()
        } else {
            0.0
        };
    }
    KMeansModel {
        centres,
        radii,
        masses: a.masses,
        info,
    }
}

/// The cluster statistics of a full assignment to `centres`, computed from scratch;
/// `changed` counts the points whose label differs from `labels`, which become the new
/// labels.
fn full_stats(
    data: MatRef<'_, f64>,
    norms: &[f64],
    w: &[f64],
    centres: MatRef<'_, f64>,
    labels: &mut [usize],
) -> Moves {
    let (k, d) = (centres.nrows(), data.ncols());
    let a = assign(data, norms, w, centres);
    let mut out = Moves::zeros(k, d);
    out.sums = a.sums;
    out.masses = a.masses;
    for (i, (&l, old)) in a.labels.iter().zip(labels.iter_mut()).enumerate() {
        out.sqn[l] += w[i] * norms[i];
        out.counts[l] += i64::from(w[i] > 0.0);
        out.changed += usize::from(*old != l);
        *old = l;
    }
    out
}

/// Result of one assignment pass.
pub(crate) struct Assignment {
    pub labels: Vec<usize>,
    /// Squared distance of each point to its centre.
    pub dists: Vec<f64>,
    /// Σ w_i x_i per cluster (k × D).
    pub sums: Mat<f64>,
    pub masses: Vec<f64>,
    pub inertia: f64,
}

/// Nearest centre of every row (ties to the lowest index), with per-cluster weighted sums.
pub(crate) fn assign(
    data: MatRef<'_, f64>,
    norms: &[f64],
    w: &[f64],
    centres: MatRef<'_, f64>,
) -> Assignment {
    let k = centres.nrows();
    let d = data.ncols();
    let c_norms = row_sq_norms(centres);
    let parts: Vec<Part> = chunks(data.nrows())
        .into_par_iter()
        .map(|(s, e)| {
            let x = data.subrows(s, e - s);
            let dist = sq_dists_t(centres, &c_norms, x, &norms[s..e]);
            let mut labels = Vec::with_capacity(e - s);
            let mut dmin = Vec::with_capacity(e - s);
            let mut masses = vec![0.0; k];
            let mut inertia = 0.0;
            for i in 0..e - s {
                let col = dist.col(i);
                let mut best = 0;
                for j in 1..k {
                    if col[j] < col[best] {
                        best = j;
                    }
                }
                labels.push(best);
                dmin.push(col[best]);
                masses[best] += w[s + i];
                inertia += w[s + i] * col[best];
            }
            let sums = cluster_sums(data, s, &labels, &w[s..e], k, &mut Vec::new());
            (labels, dmin, sums, masses, inertia)
        })
        .collect();
    merge(parts, data.nrows(), k, d)
}

/// Σ w_i x_i per cluster (k × D) over the rows `s..s + labels.len()`, column by column
/// (a one-hot GEMM would cost as much as the distances).
fn cluster_sums(
    data: MatRef<'_, f64>,
    s: usize,
    labels: &[usize],
    ws: &[f64],
    k: usize,
    tmp: &mut Vec<f64>,
) -> Mat<f64> {
    let d = data.ncols();
    let mut sums = vec![0.0; k * d];
    for (j, sc) in sums.chunks_exact_mut(k).enumerate() {
        let xs = col_rows(data, j, s, labels.len(), tmp);
        for ((&l, &wi), &v) in labels.iter().zip(ws).zip(xs) {
            sc[l] += wi * v;
        }
    }
    MatRef::from_column_major_slice(&sums, k, d).to_owned()
}

/// One chunk's (labels, distances, sums, masses, inertia).
type Part = (Vec<usize>, Vec<f64>, Mat<f64>, Vec<f64>, f64);

/// Join the chunks' assignments in chunk order (thread-count independent sums).
fn merge(parts: Vec<Part>, n: usize, k: usize, d: usize) -> Assignment {
    let mut out = Assignment {
        labels: Vec::with_capacity(n),
        dists: Vec::with_capacity(n),
        sums: Mat::zeros(k, d),
        masses: vec![0.0; k],
        inertia: 0.0,
    };
    for (l, dm, s, m, i) in parts {
        out.labels.extend(l);
        out.dists.extend(dm);
        out.sums += s;
        for (a, b) in out.masses.iter_mut().zip(m) {
            *a += b;
        }
        out.inertia += i;
    }
    out
}

/// Hamerly's per-point state across Lloyd iterations.
struct Hamerly {
    /// Current cluster of each point (`usize::MAX` before the first pass).
    labels: Vec<usize>,
    /// An upper bound on each point's distance to its centre.
    upper: Vec<f64>,
    /// A lower bound on each point's distance to its second-closest centre (0: unknown).
    lower: Vec<f64>,
}

impl Hamerly {
    /// Loosen the bounds after centre c moved by `moved[c]`: a point's distance to its
    /// own centre rises by at most that centre's move, the distance to its second-closest
    /// centre falls by at most the largest move among the other centres.
    fn centres_moved(&mut self, moved: &[f64]) {
        let (mut big, mut big_at, mut second) = (0.0, usize::MAX, 0.0);
        for (k, &m) in moved.iter().enumerate() {
            if m > big {
                second = big;
                big = m;
                big_at = k;
            } else if m > second {
                second = m;
            }
        }
        self.lower
            .par_iter_mut()
            .zip(self.upper.par_iter_mut())
            .zip(&self.labels)
            .for_each(|((l, u), &a)| {
                let by = if a == big_at { second } else { big };
                *l = (*l - by).max(0.0);
                if a < moved.len() {
                    *u += moved[a];
                }
            });
    }
}

/// Per-cluster statistics, or their change by one assignment pass (the contributions of
/// the points that joined a cluster minus those of the points that left it).
#[derive(Debug, Clone, PartialEq)]
struct Moves {
    /// Σ w_i x_i (k × D).
    sums: Mat<f64>,
    /// Σ w_i.
    masses: Vec<f64>,
    /// Σ w_i ‖x_i‖².
    sqn: Vec<f64>,
    /// Number of points with positive weight.
    counts: Vec<i64>,
    /// Points that changed cluster.
    changed: usize,
}

impl Moves {
    fn zeros(k: usize, d: usize) -> Moves {
        Moves {
            sums: Mat::zeros(k, d),
            masses: vec![0.0; k],
            sqn: vec![0.0; k],
            counts: vec![0; k],
            changed: 0,
        }
    }

    fn add(&mut self, o: &Moves) {
        self.sums += o.sums.as_ref();
        for c in 0..self.masses.len() {
            self.masses[c] += o.masses[c];
            self.sqn[c] += o.sqn[c];
            self.counts[c] += o.counts[c];
        }
        self.changed += o.changed;
    }

    /// Σ_i w_i ‖x_i − c_{l(i)}‖² = Σ_c (Σ w‖x‖² − 2 c·Σ w x + ‖c‖² Σ w), each cluster's
    /// term clamped at 0 (its rounding is ε of Σ w‖x‖², not of the inertia).
    fn inertia(&self, centres: MatRef<'_, f64>) -> f64 {
        (0..self.masses.len())
            .map(|c| {
                let (mut dot, mut cn) = (0.0, 0.0);
                for j in 0..centres.ncols() {
                    let v = centres[(c, j)];
                    dot += v * self.sums[(c, j)];
                    cn += v * v;
                }
                (self.sqn[c] - 2.0 * dot + cn * self.masses[c]).max(0.0)
            })
            .sum()
    }
}

/// Split `v` into the row ranges `bounds` (consecutive, covering `v`).
fn split_chunks<'a, T>(v: &'a mut [T], bounds: &[(usize, usize)]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len());
    let mut rest = v;
    for &(s, e) in bounds {
        let (head, tail) = rest.split_at_mut(e - s);
        out.push(head);
        rest = tail;
    }
    out
}

/// Exact squared distance of every row to the centre `labels[i]`, column by column.
fn dists_to_labels(data: MatRef<'_, f64>, centres: MatRef<'_, f64>, labels: &[usize]) -> Vec<f64> {
    let bounds = chunks(data.nrows());
    let mut out = vec![0.0; data.nrows()];
    split_chunks(&mut out, &bounds)
        .into_par_iter()
        .zip(&bounds)
        .for_each(|(o, &(s, e))| {
            let mut tmp = Vec::new();
            for j in 0..data.ncols() {
                let xs = col_rows(data, j, s, e - s, &mut tmp);
                let cj = centres.col(j);
                for ((o, &l), &v) in o.iter_mut().zip(&labels[s..e]).zip(xs) {
                    let t = v - cj[l];
                    *o += t * t;
                }
            }
        });
    out
}

/// Relative slack on Hamerly's test: a point is re-examined unless its bound on the
/// distance to its centre is clearly below both bounds (the distances by GEMM carry a
/// rounding error of ~1e-16 of the squared norms).
const BOUND_SLACK: f64 = 1e-9;

/// One assignment pass with Hamerly's bounds (Hamerly 2010, "Making k-means even
/// faster"). A point keeps its centre without any distance computed when its upper bound
/// is below max(half the distance from that centre to the nearest other centre, its lower
/// bound), since then no other centre is closer; else the upper bound is tightened to the
/// exact distance and the test repeated; the points that still fail get all their
/// distances (by GEMM, gathered), a fresh lower bound, and their exact distance to the
/// new centre as the upper bound. Updates `st` in place and returns the change of the
/// cluster statistics by the points that changed cluster (for the first pass, from
/// `usize::MAX`: the full statistics), reduced over fixed chunks in chunk order. The
/// labels are those of a full assignment (up to ties within rounding).
fn assign_hamerly(
    data: MatRef<'_, f64>,
    norms: &[f64],
    w: &[f64],
    centres: MatRef<'_, f64>,
    st: &mut Hamerly,
) -> Moves {
    let k = centres.nrows();
    let d = data.ncols();
    let c_norms = row_sq_norms(centres);
    // Half the distance from each centre to its nearest other centre.
    let cc = sq_dists_t(centres, &c_norms, centres, &c_norms);
    let half: Vec<f64> = (0..k)
        .map(|a| {
            (0..k)
                .filter(|&b| b != a)
                .map(|b| cc[(b, a)])
                .fold(f64::INFINITY, f64::min)
                .sqrt()
                * 0.5
        })
        .collect();
    // The centres transposed (D × k, column j's k values contiguous).
    let ct: Vec<f64> = (0..d)
        .flat_map(|j| (0..k).map(move |a| centres[(a, j)]))
        .collect();
    let bounds: Vec<(usize, usize)> = chunks(data.nrows());
    let work: Vec<_> = split_chunks(&mut st.labels, &bounds)
        .into_iter()
        .zip(split_chunks(&mut st.upper, &bounds))
        .zip(split_chunks(&mut st.lower, &bounds))
        .zip(&bounds)
        .collect();
    let parts: Vec<Moves> = work
        .into_par_iter()
        .map(|(((lab, up), low), &(s, e))| {
            let b = e - s;
            let mut tmp = Vec::new();
            let fails = |i: usize, u: f64| u * (1.0 + BOUND_SLACK) >= half[lab[i]].max(low[i]);
            let mut full: Vec<usize> = vec![];
            let mut tight: Vec<usize> = vec![];
            for i in 0..b {
                if lab[i] >= k {
                    full.push(i);
                } else if fails(i, up[i]) {
                    tight.push(i);
                }
            }
            if !tight.is_empty() {
                let mut acc = vec![0.0; tight.len()];
                for j in 0..d {
                    let xs = col_rows(data, j, s, b, &mut tmp);
                    let cj = &ct[j * k..(j + 1) * k];
                    for (o, &i) in acc.iter_mut().zip(&tight) {
                        let t = xs[i] - cj[lab[i]];
                        *o += t * t;
                    }
                }
                for (&dd, &i) in acc.iter().zip(&tight) {
                    up[i] = dd.sqrt();
                    if fails(i, up[i]) {
                        full.push(i);
                    }
                }
                full.sort_unstable();
            }
            let mut mv = Moves::zeros(k, d);
            if full.is_empty() {
                return mv;
            }
            // The rows to assign in full, gathered column by column.
            let r = full.len();
            let mut g_buf = vec![0.0; r * d];
            for (j, gc) in g_buf.chunks_exact_mut(r).enumerate() {
                let xs = col_rows(data, j, s, b, &mut tmp);
                for (o, &i) in gc.iter_mut().zip(&full) {
                    *o = xs[i];
                }
            }
            let g = MatRef::from_column_major_slice(&g_buf, r, d);
            let gn: Vec<f64> = full.iter().map(|&i| norms[s + i]).collect();
            let dd = sq_dists_t(centres, &c_norms, g, &gn);
            let mut best_of = Vec::with_capacity(r);
            for (t, &i) in full.iter().enumerate() {
                let col = dd.col(t);
                let mut best = 0;
                for j in 1..k {
                    if col[j] < col[best] {
                        best = j;
                    }
                }
                let second = (0..k)
                    .filter(|&j| j != best)
                    .map(|j| col[j])
                    .fold(f64::INFINITY, f64::min);
                low[i] = if second.is_finite() {
                    second.sqrt() * (1.0 - BOUND_SLACK)
                } else {
                    0.0
                };
                best_of.push(best);
            }
            // Exact distances to the new centres as upper bounds.
            let mut exact = vec![0.0; r];
            for (j, gc) in g_buf.chunks_exact(r).enumerate() {
                let cj = &ct[j * k..(j + 1) * k];
                for ((o, &v), &l) in exact.iter_mut().zip(gc).zip(&best_of) {
                    let t = v - cj[l];
                    *o += t * t;
                }
            }
            // (row in the gather, old label, new label) of the points that moved.
            let mut moved: Vec<(usize, usize, usize)> = vec![];
            for (t, &i) in full.iter().enumerate() {
                up[i] = exact[t].sqrt();
                let (old, new) = (lab[i], best_of[t]);
                if old != new {
                    moved.push((t, old, new));
                    let (wi, ni) = (w[s + i], norms[s + i]);
                    mv.masses[new] += wi;
                    mv.sqn[new] += wi * ni;
                    mv.counts[new] += i64::from(wi > 0.0);
                    if old < k {
                        mv.masses[old] -= wi;
                        mv.sqn[old] -= wi * ni;
                        mv.counts[old] -= i64::from(wi > 0.0);
                    }
                    lab[i] = new;
                }
            }
            mv.changed = moved.len();
            for (j, gc) in g_buf.chunks_exact(r).enumerate() {
                for &(t, old, new) in &moved {
                    let v = w[s + full[t]] * gc[t];
                    mv.sums[(new, j)] += v;
                    if old < k {
                        mv.sums[(old, j)] -= v;
                    }
                }
            }
            mv
        })
        .collect();
    let mut out = Moves::zeros(k, d);
    for p in &parts {
        out.add(p);
    }
    out
}

/// Index `i` with cumulative weight first exceeding `target` among `p` (p ≥ 0, Σp > 0).
fn sample_index(p: &[f64], target: f64) -> usize {
    let mut acc = 0.0;
    let mut last_pos = 0;
    for (i, &v) in p.iter().enumerate() {
        if v > 0.0 {
            acc += v;
            last_pos = i;
            if acc > target {
                return i;
            }
        }
    }
    last_pos
}

/// Row width from which k-means++ computes candidate distances by GEMM.
const WIDE_ROWS: usize = 512;

/// Squared distances of every row to each of `t` candidates, chunk-major: the rows
/// `s..e` of chunk `(s, e)` (from `chunks(n)`) occupy `out[s·t .. e·t]`, as `t` runs of
/// `e − s` distances, one run per candidate. Consumers reduce chunk by chunk, so this
/// layout needs no transposition and the buffer is reused across k-means++ steps.
struct CandidateDists {
    t: usize,
    out: Vec<f64>,
}

impl CandidateDists {
    /// Distances of chunk `(s, e)` to candidate `c`.
    fn run(&self, (s, e): (usize, usize), c: usize) -> &[f64] {
        let b = e - s;
        &self.out[s * self.t + c * b..s * self.t + (c + 1) * b]
    }
}

/// The chunk blocks of a chunk-major buffer of `t` values per row, as mutable slices.
fn chunk_blocks<'a>(out: &'a mut [f64], bounds: &[(usize, usize)], t: usize) -> Vec<&'a mut [f64]> {
    let mut blocks = Vec::with_capacity(bounds.len());
    let mut rest = out;
    for &(s, e) in bounds {
        let (head, tail) = rest.split_at_mut((e - s) * t);
        blocks.push(head);
        rest = tail;
    }
    blocks
}

/// Squared distances of every row of the data to each candidate (rows of `c`) by GEMM
/// (‖x‖² + ‖c‖² − 2 x·c), into `dists` (chunk-major).
fn candidate_dists(
    c: MatRef<'_, f64>,
    c_norms: &[f64],
    data: MatRef<'_, f64>,
    norms: &[f64],
    bounds: &[(usize, usize)],
    dists: &mut CandidateDists,
) {
    let t = c.nrows();
    dists.t = t;
    dists.out.resize(data.nrows() * t, 0.0);
    chunk_blocks(&mut dists.out, bounds, t)
        .into_par_iter()
        .zip(bounds)
        .for_each(|(blk, &(s, e))| {
            let b = e - s;
            let g = sq_dists_t(c, c_norms, data.subrows(s, b), &norms[s..e]);
            for (ci, run) in blk.chunks_exact_mut(b).enumerate() {
                for (i, o) in run.iter_mut().enumerate() {
                    *o = g[(ci, i)];
                }
            }
        });
}

/// Largest row count for which k-means++ seeds from the n × n Gram matrix.
const GRAM_MAX_ROWS: usize = 8192;

/// The n × n squared distances ‖x_i‖² + ‖x_j‖² − 2 x_i·x_j (clamped at 0, exactly 0 on
/// the diagonal, symmetric): for each row chunk `s..e`, its distances to the rows `0..e`
/// by one sequential GEMM (half the products of the full matrix), the chunks in parallel,
/// so the result does not depend on the thread count.
fn gram_dist_matrix(data: MatRef<'_, f64>, norms: &[f64], bounds: &[(usize, usize)]) -> Mat<f64> {
    let n = data.nrows();
    let blocks: Vec<Mat<f64>> = bounds
        .par_iter()
        .map(|&(s, e)| {
            sq_dists_t(
                data.subrows(0, e),
                &norms[..e],
                data.subrows(s, e - s),
                &norms[s..e],
            )
        })
        .collect();
    let mut g = Mat::<f64>::zeros(n, n);
    for (&(s, _), blk) in bounds.iter().zip(&blocks) {
        for c in 0..blk.ncols() {
            let col = s + c;
            for r in 0..col {
                let v = blk[(r, c)];
                g[(r, col)] = v;
                g[(col, r)] = v;
            }
        }
    }
    g
}

/// The candidates' distances (columns of the symmetric distance matrix `g`) into `dists`.
fn gram_dists(
    g: &Mat<f64>,
    cands: &[usize],
    bounds: &[(usize, usize)],
    dists: &mut CandidateDists,
) {
    let t = cands.len();
    dists.t = t;
    dists.out.resize(g.nrows() * t, 0.0);
    for (blk, &(s, e)) in chunk_blocks(&mut dists.out, bounds, t)
        .into_iter()
        .zip(bounds)
    {
        for (run, &c) in blk.chunks_exact_mut(e - s).zip(cands) {
            for (o, &v) in run.iter_mut().zip(g.col(c).subrows(s, e - s).iter()) {
                *o = v;
            }
        }
    }
}

/// Squared distance of every row to `point`.
fn dists_to(data: MatRef<'_, f64>, point: &[f64]) -> Vec<f64> {
    let bounds = chunks(data.nrows());
    let mut dists = CandidateDists { t: 1, out: vec![] };
    dists_to_many(
        data,
        std::slice::from_ref(&point.to_vec()),
        &bounds,
        &mut dists,
    );
    // One candidate: the chunk-major layout is the row order.
    dists.out
}

/// Squared distances of every row to each of `points` into `dists` (chunk-major), in one
/// pass over the data: each row chunk's columns are read once for all points (a pass per
/// point made k-means++ memory-bound). Per entry the sum runs over the columns in
/// order, as a loop per point would, so the vectorised kernels (no fused multiply-add)
/// give the same bits as the scalar one.
fn dists_to_many(
    data: MatRef<'_, f64>,
    points: &[Vec<f64>],
    bounds: &[(usize, usize)],
    dists: &mut CandidateDists,
) {
    let t = points.len();
    dists.t = t;
    dists.out.clear();
    dists.out.resize(data.nrows() * t, 0.0);
    chunk_blocks(&mut dists.out, bounds, t)
        .into_par_iter()
        .zip(bounds)
        .for_each(|(acc, &(s, e))| {
            let b = e - s;
            let mut tmp = Vec::new();
            for j in 0..data.ncols() {
                let col = col_rows(data, j, s, b, &mut tmp);
                accumulate_sq_diffs(acc, col, points, j);
            }
        });
}

/// acc[c·b + i] += (col[i] − points[c][j])² for every candidate c: the inner loop of
/// `dists_to_many`, compiled for AVX-512 or AVX2 when the CPU has it (4–8 lanes instead
/// of SSE2's 2; the operations and their order per entry are the same).
fn accumulate_sq_diffs(acc: &mut [f64], col: &[f64], points: &[Vec<f64>], j: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked above).
            unsafe { accumulate_avx512(acc, col, points, j) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked above).
            unsafe { accumulate_avx2(acc, col, points, j) };
            return;
        }
    }
    accumulate_generic(acc, col, points, j);
}

#[inline(always)]
fn accumulate_generic(acc: &mut [f64], col: &[f64], points: &[Vec<f64>], j: usize) {
    for (p, a) in points.iter().zip(acc.chunks_exact_mut(col.len())) {
        let pj = p[j];
        for (o, &x) in a.iter_mut().zip(col) {
            let d = x - pj;
            *o += d * d;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn accumulate_avx512(acc: &mut [f64], col: &[f64], points: &[Vec<f64>], j: usize) {
    accumulate_generic(acc, col, points, j)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn accumulate_avx2(acc: &mut [f64], col: &[f64], points: &[Vec<f64>], j: usize) {
    accumulate_generic(acc, col, points, j)
}

/// Greedy weighted k-means++ seeding.
fn plus_plus(
    data: MatRef<'_, f64>,
    norms: &[f64],
    w: &[f64],
    params: &KMeansParams,
    rng: &mut Rng,
    gram: Option<&Mat<f64>>,
) -> (Vec<usize>, Mat<f64>) {
    let (n, d, k) = (data.nrows(), data.ncols(), params.k);
    let trials = trials(params);
    let row = |i: usize| -> Vec<f64> { (0..d).map(|j| data[(i, j)]).collect() };
    let total_w: f64 = w.iter().sum();
    let first = sample_index(w, rng.uniform() * total_w);
    let mut centres = Mat::<f64>::zeros(k, d);
    let mut chosen = vec![first];
    for j in 0..d {
        centres[(0, j)] = data[(first, j)];
    }
    let bounds = chunks(n);
    // With the distance matrix every candidate's distances are a column of it.
    let mut closest = match gram {
        Some(g) => g.col(first).iter().copied().collect(),
        None => dists_to(data, &row(first)),
    };
    let mut dists = CandidateDists { t: 0, out: vec![] };
    let mut pot = vec![0.0; n];
    for c in 1..k {
        for ((p, &wi), &cl) in pot.iter_mut().zip(w).zip(&closest) {
            *p = wi * cl;
        }
        let total = chunked_sum(&pot);
        let mut best: Option<(f64, usize, usize)> = None;
        if total > 0.0 {
            // The candidates are drawn from the same potential, so all at once.
            let cands: Vec<usize> = (0..trials)
                .map(|_| sample_index(&pot, rng.uniform() * total))
                .collect();
            // Wide rows (signatures): one GEMM for all candidates. Narrow rows
            // (descriptors): GEMMs of a few candidates × ~100 columns are all overhead,
            // and the direct loop over columns is faster.
            if let Some(g) = gram {
                gram_dists(g, &cands, &bounds, &mut dists);
            } else if d >= WIDE_ROWS {
                let cmat = Mat::from_fn(cands.len(), d, |t, j| data[(cands[t], j)]);
                let cn: Vec<f64> = cands.iter().map(|&i| norms[i]).collect();
                candidate_dists(cmat.as_ref(), &cn, data, norms, &bounds, &mut dists);
            } else {
                let pts: Vec<Vec<f64>> = cands.iter().map(|&i| row(i)).collect();
                dists_to_many(data, &pts, &bounds, &mut dists);
            }
            // Each candidate's potential Σ w_i min(closest_i, d_i), per chunk in
            // parallel, then over the chunks in order.
            let parts: Vec<Vec<f64>> = bounds
                .par_iter()
                .map(|&(s, e)| {
                    (0..cands.len())
                        .map(|t| {
                            dists
                                .run((s, e), t)
                                .iter()
                                .zip(&closest[s..e])
                                .zip(&w[s..e])
                                .map(|((&dc, &cl), &wi)| wi * cl.min(dc))
                                .sum::<f64>()
                        })
                        .collect()
                })
                .collect();
            for (t, &cand) in cands.iter().enumerate() {
                let pot_c: f64 = parts.iter().map(|p| p[t]).sum();
                if best.as_ref().is_none_or(|(bp, _, _)| pot_c < *bp) {
                    best = Some((pot_c, t, cand));
                }
            }
        }
        let cand = match best {
            Some((_, t, cand)) => {
                for &(s, e) in &bounds {
                    for (cl, &dc) in closest[s..e].iter_mut().zip(dists.run((s, e), t)) {
                        *cl = cl.min(dc);
                    }
                }
                cand
            }
            None => {
                // Every positive-weight point coincides with a centre: take the next
                // not-yet-chosen positive-weight point (duplicates of a centre).
                (0..n)
                    .find(|i| w[*i] > 0.0 && !chosen.contains(i))
                    .unwrap_or(first)
            }
        };
        chosen.push(cand);
        for j in 0..d {
            centres[(c, j)] = data[(cand, j)];
        }
    }
    (chosen, centres)
}

/// k-means++'s candidates per step: `local_trials`, else 2 + ⌊ln k⌋ as in scikit-learn.
fn trials(params: &KMeansParams) -> usize {
    params
        .local_trials
        .unwrap_or(2 + (params.k as f64).ln().floor() as usize)
}

/// A centre as a convex combination Σ_j a_j x_j of data rows (j, a_j), Σ a_j = 1.
type Combination = Vec<(usize, f64)>;

/// Lloyd iterations on the n × n squared-distance matrix `g` (kernel k-means with the
/// Euclidean kernel), from seeds that are data rows. A centre c = Σ_j a_j x_j (Σ a = 1)
/// is kept as its coefficients, and for every point
///
/// ‖x_i − c‖² = Σ_j a_j ‖x_i − x_j‖² − s,  s = ½ Σ_{j,l} a_j a_l ‖x_j − x_l‖²,
///
/// so an assignment costs n² instead of n·k·D, and the move of a centre is
/// ‖c′ − c‖² = Σ_j a′_j ‖x_j − c‖² − s′. The same iteration as the explicit loop in `fit`
/// (labels, reseeding of empty clusters with the farthest points, the convergence test),
/// so the two agree up to round-off (tested); the explicit centres Σ_j a_j x_j are formed
/// once at the end.
fn lloyd_gram(
    data: MatRef<'_, f64>,
    w: &[f64],
    g: &Mat<f64>,
    seeds: &(Vec<usize>, Mat<f64>),
    params: &KMeansParams,
    tol_abs: f64,
) -> KMeansModel {
    let (n, d, k) = (data.nrows(), data.ncols(), params.k);
    let bounds = chunks(n);
    // q[i·k + c] = Σ_j a_cj ‖x_i − x_j‖²; s[c] = ½ Σ_j a_cj q[j·k + c].
    let distances = |centres: &[Combination]| -> (Vec<f64>, Vec<f64>) {
        let mut q = vec![0.0; n * k];
        let mut blocks = Vec::with_capacity(bounds.len());
        let mut rest = &mut q[..];
        for &(s, e) in &bounds {
            let (head, tail) = rest.split_at_mut((e - s) * k);
            blocks.push(head);
            rest = tail;
        }
        blocks
            .into_par_iter()
            .zip(&bounds)
            .for_each(|(blk, &(s, _))| {
                for (r, row) in blk.chunks_exact_mut(k).enumerate() {
                    let gi = g.col(s + r);
                    for (c, comb) in centres.iter().enumerate() {
                        row[c] = comb.iter().map(|&(j, a)| a * gi[j]).sum();
                    }
                }
            });
        let half: Vec<f64> = centres
            .iter()
            .enumerate()
            .map(|(c, comb)| 0.5 * comb.iter().map(|&(j, a)| a * q[j * k + c]).sum::<f64>())
            .collect();
        (q, half)
    };
    let dist = |q: &[f64], half: &[f64], i: usize, c: usize| (q[i * k + c] - half[c]).max(0.0);
    let mut centres: Vec<Combination> = seeds.0.iter().map(|&p| vec![(p, 1.0)]).collect();
    let (mut q, mut half) = distances(&centres);
    let mut info = KMeansInfo {
        iterations: 0,
        converged: false,
        inertia: vec![],
        reseeded: 0,
    };
    let mut labels: Vec<usize> = vec![usize::MAX; n];
    let assign = |q: &[f64], half: &[f64]| -> (Vec<usize>, Vec<f64>, Vec<f64>, f64) {
        let mut lab = Vec::with_capacity(n);
        let mut dmin = Vec::with_capacity(n);
        let mut masses = vec![0.0; k];
        let mut inertia = 0.0;
        for i in 0..n {
            let mut best = 0;
            let mut bd = dist(q, half, i, 0);
            for c in 1..k {
                let v = dist(q, half, i, c);
                if v < bd {
                    best = c;
                    bd = v;
                }
            }
            lab.push(best);
            dmin.push(bd);
            masses[best] += w[i];
            inertia += w[i] * bd;
        }
        (lab, dmin, masses, inertia)
    };
    for _ in 0..params.max_iter {
        let (lab, dmin, masses, inertia) = assign(&q, &half);
        info.inertia.push(inertia);
        info.iterations += 1;
        let same = lab == labels;
        labels = lab;
        let mut new: Vec<Combination> = vec![vec![]; k];
        for (i, &l) in labels.iter().enumerate() {
            if w[i] > 0.0 {
                new[l].push((i, w[i] / masses[l]));
            }
        }
        let empty: Vec<usize> = (0..k).filter(|&c| masses[c] <= 0.0).collect();
        if !empty.is_empty() {
            let mut order: Vec<usize> = (0..n).filter(|&i| w[i] > 0.0).collect();
            order.sort_by(|&p, &r| {
                (w[r] * dmin[r])
                    .total_cmp(&(w[p] * dmin[p]))
                    .then(p.cmp(&r))
            });
            for (slot, &c) in empty.iter().enumerate() {
                let p = order[slot.min(order.len() - 1)];
                new[c] = vec![(p, 1.0)];
                info.reseeded += 1;
            }
        }
        let (q_new, half_new) = distances(&new);
        let shift: f64 = (0..k)
            .map(|c| {
                let moved: f64 = new[c].iter().map(|&(j, a)| a * dist(&q, &half, j, c)).sum();
                (moved - half_new[c]).max(0.0)
            })
            .sum();
        centres = new;
        q = q_new;
        half = half_new;
        if empty.is_empty() && (same || shift <= tol_abs) {
            info.converged = true;
            break;
        }
    }
    // The final assignment to the final centres, as the explicit path's last `assign`.
    let (lab, dmin, masses, inertia) = assign(&q, &half);
    info.inertia.push(inertia);
    let mut explicit = Mat::<f64>::zeros(k, d);
    let mut tmp = Vec::new();
    for j in 0..d {
        let xs = col_rows(data, j, 0, n, &mut tmp);
        for (c, comb) in centres.iter().enumerate() {
            explicit[(c, j)] = comb.iter().map(|&(i, a)| a * xs[i]).sum();
        }
    }
    let mut radii = vec![0.0; k];
    for (i, &l) in lab.iter().enumerate() {
        radii[l] += w[i] * dmin[i];
    }
    for c in 0..k {
        radii[c] = if masses[c] > 0.0 {
            (radii[c] / masses[c]).sqrt()
        } else {
            0.0
        };
    }
    KMeansModel {
        centres: explicit,
        radii,
        masses,
        info,
    }
}

/// Sum in fixed chunks, then in chunk order (thread-count independent).
pub(crate) fn chunked_sum(v: &[f64]) -> f64 {
    v.par_chunks(CHUNK)
        .map(|c| c.iter().sum::<f64>())
        .collect::<Vec<_>>()
        .iter()
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wide rows in three loose groups (signature-like: D ≥ `WIDE_ROWS`, few rows).
    fn wide(n: usize, d: usize, seed: u64) -> Mat<f64> {
        let mut r = Rng::seed_from(seed);
        Mat::from_fn(n, d, |i, j| {
            ((i % 3) as f64) * ((j % 7) as f64) * 0.3 + r.normal()
        })
    }

    /// The Gram-matrix path (seeding and Lloyd on the n × n distances) against the
    /// explicit path on the same data and seed: same labels and iterations, centres and
    /// inertia equal to round-off. Weighted, with zero weights, and with more centres than
    /// natural groups (so clusters empty out and are reseeded).
    #[test]
    fn gram_path_agrees_with_the_explicit_path() {
        for (n, k, weighted) in [(60, 12, false), (90, 20, true)] {
            let x = wide(n, WIDE_ROWS + 88, 7);
            let w: Vec<f64> = (0..n)
                .map(|i| {
                    if i % 11 == 0 {
                        0.0
                    } else {
                        0.5 + (i % 5) as f64
                    }
                })
                .collect();
            let weights = weighted.then_some(&w[..]);
            let p = KMeansParams {
                k,
                max_iter: 50,
                tol: 1e-4,
                local_trials: None,
            };
            assert!(n <= 2 * trials(&p) * k, "the test must take the Gram path");
            let g = fit_impl(x.as_ref(), weights, &p, 3, true).unwrap();
            let e = fit_impl(x.as_ref(), weights, &p, 3, false).unwrap();
            assert_eq!(g.info.iterations, e.info.iterations);
            assert_eq!(g.info.converged, e.info.converged);
            assert_eq!(g.info.reseeded, e.info.reseeded);
            assert_eq!(g.masses, e.masses);
            for (a, b) in g.info.inertia.iter().zip(&e.info.inertia) {
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                    "inertia {a} vs {b}"
                );
            }
            let scale = e.centres.norm_max();
            for c in 0..k {
                for j in 0..x.ncols() {
                    let (a, b) = (g.centres[(c, j)], e.centres[(c, j)]);
                    assert!(
                        (a - b).abs() <= 1e-9 * scale,
                        "centre ({c}, {j}): {a} vs {b}"
                    );
                }
            }
            // Squared radii to the rounding of ‖x‖² + ‖c‖² − 2x·c, which the explicit path
            // carries (a singleton cluster's radius is exactly 0 on the Gram path only).
            let big = row_sq_norms(x.as_ref()).into_iter().fold(0.0, f64::max);
            for (a, b) in g.radii.iter().zip(&e.radii) {
                assert!((a * a - b * b).abs() <= 1e-12 * big, "radius {a} vs {b}");
            }
        }
    }

    /// Lloyd iterations by `assign_hamerly` with incrementally updated cluster statistics
    /// against a full assignment and statistics recomputed from scratch at every
    /// iteration: same labels, sums/masses/Σw‖x‖² equal to round-off, counts exact, and the
    /// inertia from the statistics equal to the direct Σ w‖x − c‖². Weighted (with zero
    /// weights), overlapping clusters so that points keep changing cluster.
    #[test]
    fn hamerly_pass_and_incremental_statistics_match_a_full_assignment() {
        let (n, d, k) = (3000, 6, 9);
        let mut r = Rng::seed_from(5);
        let x = Mat::from_fn(n, d, |i, j| {
            ((i % 4) as f64) * 0.6 * ((j % 3) as f64) + r.normal()
        });
        let w: Vec<f64> = (0..n)
            .map(|i| {
                if i % 13 == 0 {
                    0.0
                } else {
                    0.5 + (i % 4) as f64
                }
            })
            .collect();
        let norms = row_sq_norms(x.as_ref());
        let mut centres = Mat::from_fn(k, d, |c, j| x[(37 * c + 1, j)]);
        let mut st = Hamerly {
            labels: vec![usize::MAX; n],
            upper: vec![0.0; n],
            lower: vec![0.0; n],
        };
        let mut stats = Moves::zeros(k, d);
        let mut changed_later = 0;
        for it in 0..25 {
            let mv = assign_hamerly(x.as_ref(), &norms, &w, centres.as_ref(), &mut st);
            stats.add(&mv);
            if it > 0 {
                changed_later += mv.changed;
            }
            let full = assign(x.as_ref(), &norms, &w, centres.as_ref());
            assert_eq!(st.labels, full.labels, "iteration {it}");
            let scale = full.sums.norm_max();
            for c in 0..k {
                let cnt = (0..n)
                    .filter(|&i| full.labels[i] == c && w[i] > 0.0)
                    .count();
                assert_eq!(stats.counts[c], cnt as i64);
                assert!((stats.masses[c] - full.masses[c]).abs() <= 1e-12 * n as f64);
                let sqn: f64 = (0..n)
                    .filter(|&i| full.labels[i] == c)
                    .map(|i| w[i] * norms[i])
                    .sum();
                assert!((stats.sqn[c] - sqn).abs() <= 1e-12 * sqn.max(1.0));
                for j in 0..d {
                    assert!((stats.sums[(c, j)] - full.sums[(c, j)]).abs() <= 1e-12 * scale);
                }
            }
            let direct: f64 = dists_to_labels(x.as_ref(), centres.as_ref(), &st.labels)
                .iter()
                .zip(&w)
                .map(|(a, b)| a * b)
                .sum();
            let via = stats.inertia(centres.as_ref());
            assert!((via - direct).abs() <= 1e-10 * direct, "{via} vs {direct}");
            assert!((full.inertia - direct).abs() <= 1e-10 * direct);
            let new = Mat::from_fn(k, d, |c, j| stats.sums[(c, j)] / stats.masses[c]);
            let moved: Vec<f64> = (0..k)
                .map(|c| {
                    (0..d)
                        .map(|j| (new[(c, j)] - centres[(c, j)]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            st.centres_moved(&moved);
            centres = new;
        }
        assert!(
            changed_later > 100,
            "the test must move points: {changed_later}"
        );
    }

    /// `fit`'s Lloyd loop (Hamerly bounds, incremental statistics) and its plain variant
    /// against a Lloyd iteration written out here from its definition (scikit-learn's:
    /// nearest centre, cluster means, stop when the labels repeat or the total squared
    /// centre shift ≤ tol × mean feature variance): the same iteration count and centres.
    /// From the same initial centres this is what makes our iteration counts equal to
    /// scikit-learn's (68 / 83 / 60 on 290K FAUST HKS rows from its random_state 0 / 1 / 2).
    #[test]
    fn lloyd_loop_matches_the_textbook_iteration() {
        let (n, d, k) = (2500, 5, 7);
        let mut r = Rng::seed_from(11);
        let x = Mat::from_fn(n, d, |i, j| {
            ((i % 5) as f64) * ((j + 1) as f64) * 0.4 + r.normal()
        });
        let init = Mat::from_fn(k, d, |c, j| x[(101 * c + 3, j)]);
        let p = KMeansParams {
            k,
            ..Default::default()
        };
        // The reference.
        let mean: Vec<f64> = (0..d)
            .map(|j| (0..n).map(|i| x[(i, j)]).sum::<f64>() / n as f64)
            .collect();
        let var: f64 = (0..d)
            .map(|j| (0..n).map(|i| (x[(i, j)] - mean[j]).powi(2)).sum::<f64>() / n as f64)
            .sum::<f64>()
            / d as f64;
        let tol = p.tol * var;
        let mut c = init.clone();
        let mut labels = vec![usize::MAX; n];
        let mut iterations = 0;
        for _ in 0..p.max_iter {
            iterations += 1;
            let new_labels: Vec<usize> = (0..n)
                .map(|i| {
                    (0..k)
                        .map(|q| (0..d).map(|j| (x[(i, j)] - c[(q, j)]).powi(2)).sum::<f64>())
                        .enumerate()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(q, _)| q)
                        .unwrap()
                })
                .collect();
            let mut new = Mat::<f64>::zeros(k, d);
            let mut cnt = vec![0.0; k];
            for i in 0..n {
                cnt[new_labels[i]] += 1.0;
                for j in 0..d {
                    new[(new_labels[i], j)] += x[(i, j)];
                }
            }
            assert!(
                cnt.iter().all(|&v| v > 0.0),
                "the test has no empty cluster"
            );
            let mut shift = 0.0;
            for q in 0..k {
                for j in 0..d {
                    new[(q, j)] /= cnt[q];
                    shift += (new[(q, j)] - c[(q, j)]).powi(2);
                }
            }
            let same = new_labels == labels;
            labels = new_labels;
            c = new;
            if same || shift <= tol {
                break;
            }
        }
        assert!(iterations > 3, "the test must iterate: {iterations}");
        for method in [LloydMethod::Hamerly, LloydMethod::Full] {
            let (m, shifts) = lloyd_from(x.as_ref(), None, &p, init.as_ref(), method).unwrap();
            assert_eq!(m.info.iterations, iterations, "{method:?}");
            assert_eq!(shifts.len(), iterations);
            for q in 0..k {
                for j in 0..d {
                    assert!(
                        (m.centres[(q, j)] - c[(q, j)]).abs() <= 1e-10,
                        "{method:?}: centre {q}, {j}"
                    );
                }
            }
        }
    }

    /// The distance matrix against direct sums of squared differences.
    #[test]
    fn gram_distances_are_the_squared_distances() {
        let x = wide(70, 600, 1);
        let norms = row_sq_norms(x.as_ref());
        let g = gram_dist_matrix(x.as_ref(), &norms, &chunks(70));
        for i in 0..70 {
            for j in 0..70 {
                let direct: f64 = (0..600).map(|c| (x[(i, c)] - x[(j, c)]).powi(2)).sum();
                assert!((g[(i, j)] - direct).abs() <= 1e-9 * direct.max(1.0));
                assert_eq!(g[(i, j)], g[(j, i)]);
            }
            assert_eq!(g[(i, i)], 0.0);
        }
    }
}
