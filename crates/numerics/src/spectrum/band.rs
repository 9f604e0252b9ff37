//! Eigenvalues of a symmetric band matrix and the last rows of its eigenvectors, without
//! the eigenvectors themselves.
//!
//! The block Lanczos iteration checks for convergence with Rayleigh–Ritz extractions of
//! its block tridiagonal matrix H (m × m, half-bandwidth p = the block size). A check
//! needs only the Ritz values θ and the last p components of each eigenvector of H (the
//! residual of a Ritz pair is ‖B_j s_last‖), yet a dense eigendecomposition costs O(m³)
//! whether or not the vectors are wanted (it first reduces H to tridiagonal form with
//! dense Householder reflections). Here H is reduced with Givens rotations that keep it
//! banded (Schwarz's band reduction, O(m² p)), the last p rows of the accumulated
//! rotation are carried along (O(p) per rotation), and the tridiagonal matrix is
//! diagonalised by the implicit QL iteration applied to those p rows only. At m ≈ 200 and
//! p = 8 this is several times cheaper than the dense eigendecomposition; a slice's final
//! extraction, which needs the Ritz vectors, still uses the dense one.

use faer::Mat;

/// Lower band of a symmetric m × m matrix with room for one bulge diagonal, flat by
/// columns: `s[c · w + d]` = a(c + d, c) for d < w = p + 2. (Flat so that the rotations'
/// inner loops run over contiguous memory without bounds checks on every access.)
struct LowerBand {
    m: usize,
    p: usize,
    w: usize,
    s: Vec<f64>,
}

/// Apply the rotation [c s; −s c] to the pairs (x_t, y_t).
#[inline(always)]
fn rot_slices(x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
    for (a, b) in x.iter_mut().zip(y.iter_mut()) {
        let (xa, yb) = (*a, *b);
        *a = c * xa + s * yb;
        *b = -s * xa + c * yb;
    }
}

/// The last rows of the accumulated rotations, flat by columns: column t (its `rows`
/// entries) at `q[t · rows ..]`.
struct Bottom {
    rows: usize,
    q: Vec<f64>,
}

impl Bottom {
    /// Columns (u, u + 1) ← (c·col_u + s·col_{u+1}, −s·col_u + c·col_{u+1}).
    #[inline(always)]
    fn rotate(&mut self, u: usize, c: f64, s: f64) {
        let r = self.rows;
        let (left, right) = self.q[u * r..(u + 2) * r].split_at_mut(r);
        rot_slices(left, right, c, s);
    }
}

impl LowerBand {
    /// Similarity with the rotation of indices (u, u+1) that zeroes a(u+1, col) against
    /// a(u, col) (col < u); the same rotation is applied to the columns u, u+1 of `q`.
    fn rotate(&mut self, u: usize, col: usize, q: &mut Bottom) {
        let (w, p) = (self.w, self.p);
        let v = u + 1;
        let x = self.s[col * w + (u - col)];
        let y = self.s[col * w + (v - col)];
        if y == 0.0 {
            return;
        }
        // Entries are of the matrix's scale (no overflow in x² + y²; y ≠ 0, so r > 0).
        let r = (x * x + y * y).sqrt();
        let inv = 1.0 / r;
        let (c, s) = (x * inv, y * inv);
        // Rows u and v left of the 2 × 2 block: a(u, j), a(v, j) for u − p ≤ j < u (a(v, j)
        // lies in the band or, for j = u − p, is the entry being zeroed; a(u, j) for
        // j < u − p is zero: at most one bulge exists, the one being zeroed). They are
        // adjacent in column j.
        for j in u.saturating_sub(p)..u {
            let o = j * w + (u - j);
            let (a_uj, a_vj) = (self.s[o], self.s[o + 1]);
            self.s[o] = c * a_uj + s * a_vj;
            self.s[o + 1] = -s * a_uj + c * a_vj;
        }
        self.s[col * w + (u - col)] = r;
        self.s[col * w + (v - col)] = 0.0;
        // The 2 × 2 block [a_uu a_vu; a_vu a_vv] ← R · block · Rᵀ.
        let (auu, avu, avv) = (self.s[u * w], self.s[u * w + 1], self.s[v * w]);
        let cc = c * c;
        let ss = s * s;
        let cs = c * s;
        self.s[u * w] = cc * auu + 2.0 * cs * avu + ss * avv;
        self.s[v * w] = ss * auu - 2.0 * cs * avu + cc * avv;
        self.s[u * w + 1] = (cc - ss) * avu + cs * (avv - auu);
        // Columns u and v below the block: a(i, u) = s[u·w + i − u] and a(i, v) =
        // s[v·w + i − v] for v < i ≤ v + p, two contiguous runs; a(v + p, u) (p + 1 below
        // the diagonal) becomes the next bulge.
        let len = (v + p).min(self.m - 1) - v;
        if len > 0 {
            let (cu, cv) = self.s[u * w..(v + 1) * w].split_at_mut(w);
            rot_slices(&mut cu[2..2 + len], &mut cv[1..1 + len], c, s);
        }
        q.rotate(u, c, s);
    }
}

/// Eigenvalues (ascending) of the symmetric m × m matrix with half-bandwidth `p` whose
/// entry (i, j) is `entry(i, j)` (read for |i − j| ≤ p, i ≥ j), and the last `rows` rows of
/// its orthonormal eigenvectors (column t belongs to value t). `None` if the QL iteration
/// does not converge (the caller falls back to the dense eigendecomposition).
pub(crate) fn band_eig_bottom(
    m: usize,
    p: usize,
    rows: usize,
    entry: impl Fn(usize, usize) -> f64,
) -> Option<(Vec<f64>, Mat<f64>)> {
    let rows = rows.min(m);
    let w = p + 2;
    let mut s = vec![0.0; m * w];
    for c in 0..m {
        for d in 0..=p.min(m - 1 - c) {
            s[c * w + d] = entry(c + d, c);
        }
    }
    let mut band = LowerBand { m, p, w, s };
    // Last `rows` rows of the accumulated rotations, starting from the identity.
    let mut q = Bottom {
        rows,
        q: vec![0.0; rows * m],
    };
    for k in 0..rows {
        q.q[(m - rows + k) * rows + k] = 1.0;
    }

    // 1. Band → tridiagonal: for each column, zero its entries below the subdiagonal from
    //    the outermost in; each rotation leaves a bulge p + 1 below the diagonal, chased
    //    off the end in steps of p.
    if p > 1 {
        for j in 0..m.saturating_sub(2) {
            for k in (j + 2..=(j + p).min(m - 1)).rev() {
                band.rotate(k - 1, j, &mut q);
                let (mut r, mut col) = (k + p, k - 1);
                while r < m {
                    band.rotate(r - 1, col, &mut q);
                    col = r - 1;
                    r += p;
                }
            }
        }
    }
    let mut d: Vec<f64> = (0..m).map(|i| band.s[i * w]).collect();
    let mut e: Vec<f64> = (0..m)
        .map(|i| if i + 1 < m { band.s[i * w + 1] } else { 0.0 })
        .collect();
    drop(band);

    // 2. Implicit QL with Wilkinson-type shifts on (d, e), e[i] coupling i and i + 1; the
    //    rotations are applied to the columns of `q`.
    for l in 0..m {
        let mut iter = 0;
        loop {
            let mut mm = l;
            while mm + 1 < m {
                let dd = d[mm].abs() + d[mm + 1].abs();
                if e[mm].abs() <= f64::EPSILON * dd {
                    break;
                }
                mm += 1;
            }
            if mm == l {
                break;
            }
            iter += 1;
            if iter > 60 {
                return None;
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[mm] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut pp) = (1.0f64, 1.0f64, 0.0f64);
            let mut underflow = false;
            let mut i = mm;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                // |f|, |g| are of the scale of the matrix entries: no overflow in f² + g².
                r = (f * f + g * g).sqrt();
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= pp;
                    e[mm] = 0.0;
                    underflow = true;
                    break;
                }
                let inv = 1.0 / r;
                s = f * inv;
                c = g * inv;
                g = d[i + 1] - pp;
                r = (d[i] - g) * s + 2.0 * c * b;
                pp = s * r;
                d[i + 1] = g + pp;
                g = c * r - b;
                // Columns (i, i + 1) ← (c·col_i − s·col_{i+1}, s·col_i + c·col_{i+1}).
                q.rotate(i, c, -s);
            }
            if underflow {
                continue;
            }
            d[l] -= pp;
            e[l] = g;
            e[mm] = 0.0;
        }
    }
    if d.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
    let values = order.iter().map(|&i| d[i]).collect();
    let bottom = Mat::from_fn(rows, m, |k, t| q.q[order[t] * rows + k]);
    Some((values, bottom))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::lanczos::sym_eig;

    /// Deterministic symmetric band matrix with distinct eigenvalues.
    fn band_matrix(m: usize, p: usize, seed: u64) -> Mat<f64> {
        let mut state = seed;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut h = Mat::<f64>::zeros(m, m);
        for j in 0..m {
            for i in j..(j + p + 1).min(m) {
                let x = if i == j {
                    4.0 * next() + j as f64 * 0.1
                } else {
                    next()
                };
                h[(i, j)] = x;
                h[(j, i)] = x;
            }
        }
        h
    }

    /// Values against the dense eigendecomposition, and the bottom rows up to the sign of
    /// each eigenvector (the eigenvalues are distinct, so each vector is unique up to ±).
    #[test]
    fn matches_the_dense_eigendecomposition() {
        for &(m, p, rows) in &[
            (40usize, 3usize, 3usize),
            (96, 8, 8),
            (57, 8, 8),
            (30, 1, 1),
        ] {
            let h = band_matrix(m, p, m as u64 * 31 + p as u64);
            let (vals, bottom) = band_eig_bottom(m, p, rows, |i, j| h[(i, j)]).expect("QL");
            let (dv, du) = sym_eig(h.as_ref());
            let scale = dv.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for t in 0..m {
                assert!(
                    (vals[t] - dv[t]).abs() <= 1e-12 * scale,
                    "m {m} p {p}: value {t} {} vs dense {}",
                    vals[t],
                    dv[t]
                );
                // Sign of the dense vector's largest bottom component.
                let (kmax, _) = (0..rows)
                    .map(|k| (k, du[(m - rows + k, t)].abs()))
                    .fold((0, -1.0), |a, b| if b.1 > a.1 { b } else { a });
                let sign = (bottom[(kmax, t)] * du[(m - rows + kmax, t)]).signum();
                for k in 0..rows {
                    let diff = (bottom[(k, t)] - sign * du[(m - rows + k, t)]).abs();
                    assert!(diff <= 1e-9, "m {m} p {p}: bottom ({k}, {t}) off by {diff}");
                }
            }
        }
    }

    /// The bottom rows come from an orthogonal matrix: every row has unit norm, and on a
    /// diagonal matrix (nothing to reduce) they are the identity's rows.
    #[test]
    fn bottom_rows_are_orthonormal_rows() {
        let h = band_matrix(64, 8, 7);
        let (_, bottom) = band_eig_bottom(64, 8, 8, |i, j| h[(i, j)]).expect("QL");
        for k in 0..8 {
            for l in 0..8 {
                let dot: f64 = (0..64).map(|t| bottom[(k, t)] * bottom[(l, t)]).sum();
                let want = if k == l { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12, "rows {k}, {l}: {dot}");
            }
        }
        let (vals, bottom) = band_eig_bottom(5, 2, 2, |i, j| {
            if i == j {
                [3.0, 1.0, 4.0, 1.5, 9.0][i]
            } else {
                0.0
            }
        })
        .expect("QL");
        assert_eq!(vals, vec![1.0, 1.5, 3.0, 4.0, 9.0]);
        // Rows 3 and 4 of the identity, columns in ascending order of value: 1.5 ↔ 3, 9 ↔ 4.
        for t in 0..5 {
            assert_eq!(bottom[(0, t)], if t == 1 { 1.0 } else { 0.0 });
            assert_eq!(bottom[(1, t)], if t == 4 { 1.0 } else { 0.0 });
        }
    }
}
