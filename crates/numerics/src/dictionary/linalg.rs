//! Small dense helpers shared by the dictionary, encoding and distance modules.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

/// Rows per work unit. Fixed (never derived from the thread count) so that every
/// chunked reduction sums the same partial results in the same order on any machine.
pub(crate) const CHUNK: usize = 1024;

/// Row ranges `[start, end)` covering `0..n`: `CHUNK` rows each, or fewer (down to 64)
/// when n is small, so a few thousand wide rows (signatures) still make work for every
/// core. The size depends on n only, never on the thread count.
pub(crate) fn chunks(n: usize) -> Vec<(usize, usize)> {
    let size = (n / 16).clamp(64, CHUNK);
    (0..n.div_ceil(size))
        .map(|c| (c * size, ((c + 1) * size).min(n)))
        .collect()
}

/// What makes per-row weights unusable, checked in this order: not one per row, the
/// first weight that is not finite and non-negative, or a sum that is not finite and
/// positive (the fits and the encodings divide by it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum WeightFault {
    Length { len: usize, rows: usize },
    Bad { index: usize, value: f64 },
    Sum(f64),
}

/// The sum of weights `w` for `rows` rows, or their first fault.
pub(crate) fn checked_weight_sum(w: &[f64], rows: usize) -> Result<f64, WeightFault> {
    if w.len() != rows {
        return Err(WeightFault::Length { len: w.len(), rows });
    }
    if let Some((index, &value)) = w
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(WeightFault::Bad { index, value });
    }
    let total: f64 = w.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(WeightFault::Sum(total));
    }
    Ok(total)
}

/// The first non-finite entry, scanning rows then columns.
pub(crate) fn first_non_finite(x: MatRef<'_, f64>) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    for j in 0..x.ncols() {
        for i in 0..x.nrows() {
            if !x[(i, j)].is_finite() {
                if best.is_none_or(|(bi, bj)| (i, j) < (bi, bj)) {
                    best = Some((i, j));
                }
                break;
            }
        }
    }
    best
}

/// Squared Euclidean norms of the rows.
pub(crate) fn row_sq_norms(x: MatRef<'_, f64>) -> Vec<f64> {
    let mut out = vec![0.0; x.nrows()];
    for j in 0..x.ncols() {
        let col = x.col(j);
        for (i, o) in out.iter_mut().enumerate() {
            let v = col[i];
            *o += v * v;
        }
    }
    out
}

/// Squared distances between the rows of `c` (k × D) and the rows of `x` (b × D), as a
/// k × b matrix (one column per point of `x`): ‖c‖² − 2 c·x + ‖x‖², clamped at 0.
pub(crate) fn sq_dists_t(
    c: MatRef<'_, f64>,
    c_norms: &[f64],
    x: MatRef<'_, f64>,
    x_norms: &[f64],
) -> Mat<f64> {
    let (k, b) = (c.nrows(), x.nrows());
    let mut g = Mat::<f64>::zeros(k, b);
    matmul(g.as_mut(), Accum::Replace, c, x.transpose(), -2.0, Par::Seq);
    for i in 0..b {
        for j in 0..k {
            g[(j, i)] = (g[(j, i)] + c_norms[j] + x_norms[i]).max(0.0);
        }
    }
    g
}

/// Weighted column means and (population) variances.
pub(crate) fn weighted_mean_var(x: MatRef<'_, f64>, w: &[f64], total: f64) -> (Vec<f64>, Vec<f64>) {
    let d = x.ncols();
    let mut mean = vec![0.0; d];
    let mut var = vec![0.0; d];
    for j in 0..d {
        let col = x.col(j);
        let m: f64 = (0..x.nrows()).map(|i| w[i] * col[i]).sum::<f64>() / total;
        let v: f64 = (0..x.nrows())
            .map(|i| w[i] * (col[i] - m) * (col[i] - m))
            .sum::<f64>()
            / total;
        mean[j] = m;
        var[j] = v;
    }
    (mean, var)
}

/// Rows `s..s + b` of column `j` of `x` as a slice: borrowed when the column is
/// contiguous (every `Mat` and its row ranges), else copied into `tmp`.
pub(crate) fn col_rows<'a>(
    x: MatRef<'a, f64>,
    j: usize,
    s: usize,
    b: usize,
    tmp: &'a mut Vec<f64>,
) -> &'a [f64] {
    let c = x.col(j).subrows(s, b);
    match c.try_as_col_major() {
        Some(c) => c.as_slice(),
        None => {
            tmp.clear();
            tmp.extend((0..b).map(|i| c[i]));
            tmp
        }
    }
}

/// e^x by Cody–Waite range reduction and a degree-13 Taylor polynomial, branch-free so
/// that loops over it vectorise (the E-step's responsibilities).
///
/// x = n ln 2 + r with n = round(x / ln 2) (by the 1.5·2^52 shifter) and |r| ≤ ½ ln 2;
/// n ln 2 is subtracted in two parts (`LN2_HI` has 32 significant bits, so n·`LN2_HI` is
/// exact for |n| < 2^21); e^r = Σ_{m ≤ 13} r^m / m! by Horner (truncation error
/// (½ ln 2)^14 / 14! ≈ 4e−18, below ε/2); then 2^n goes into the exponent bits. Arguments
/// are clamped to [−700, 700] (the result is then e^±700, not ∞ or a subnormal): callers
/// use it on [−40, 0]. Max relative error vs libm's `exp` over [−700, 700]: ≤ 2 ulp
/// (`exp_kernel_matches_libm`). Only IEEE additions and multiplications (Rust never fuses
/// them), so scalar, AVX2 and AVX-512 code give the same bits.
#[inline(always)]
pub(crate) fn exp_kernel(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFTER: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    let x = x.clamp(-700.0, 700.0);
    let t = x * LOG2E + SHIFTER;
    let n = t - SHIFTER;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = INV_FACT[13];
    for m in (1..13).rev() {
        p = p * r + INV_FACT[m];
    }
    let er = p * r + 1.0;
    let ni = t.to_bits() as i64 - SHIFTER.to_bits() as i64;
    er * f64::from_bits(((ni + 1023) << 52) as u64)
}

/// 1/m! for m = 0..=13.
const INV_FACT: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_faults_in_order_and_the_sum_of_usable_weights() {
        use WeightFault::*;
        assert_eq!(checked_weight_sum(&[0.5, 1.5, 2.0], 3), Ok(4.0));
        assert_eq!(checked_weight_sum(&[0.0, 1.0], 2), Ok(1.0));
        assert_eq!(
            checked_weight_sum(&[1.0, f64::NAN], 3),
            Err(Length { len: 2, rows: 3 })
        );
        let bad = checked_weight_sum(&[1.0, 2.0, f64::NAN, -1.0], 4);
        assert!(matches!(bad, Err(Bad { index: 2, value }) if value.is_nan()));
        assert_eq!(
            checked_weight_sum(&[1.0, -0.5], 2),
            Err(Bad {
                index: 1,
                value: -0.5
            })
        );
        assert_eq!(checked_weight_sum(&[0.0, 0.0], 2), Err(Sum(0.0)));
        assert_eq!(
            checked_weight_sum(&[f64::MAX, f64::MAX], 2),
            Err(Sum(f64::INFINITY))
        );
    }

    /// Distance in units in the last place between two positive finite doubles.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// The vectorisable exponential against libm over the whole clamped range (a dense
    /// sweep plus the points where the reduction switches n, ±½ ln 2 around them, and the
    /// E-step's interval [−40, 0] densely): at most 2 ulp apart, exact at 0, and clamped
    /// outside [−700, 700].
    #[test]
    fn exp_kernel_matches_libm() {
        let mut worst = 0u64;
        let mut check = |x: f64| {
            let (a, b) = (exp_kernel(x), x.exp());
            let u = ulps(a, b);
            assert!(u <= 2, "exp({x:e}): {a:e} vs libm {b:e} ({u} ulp)");
            worst = worst.max(u);
        };
        let steps = 400_000;
        for i in 0..=steps {
            check(-700.0 + 1400.0 * i as f64 / steps as f64);
            check(-40.0 * i as f64 / steps as f64);
        }
        let ln2 = std::f64::consts::LN_2;
        for n in -1000..=1000 {
            let c = (n as f64 + 0.5) * ln2;
            if c.abs() < 700.0 {
                for dx in [-1e-12, 0.0, 1e-12] {
                    check(c + dx);
                }
            }
        }
        for x in [1e-300, -1e-300, 1e-17, -1e-17, 1e-9, -0.3465, 0.3466] {
            check(x);
        }
        assert_eq!(exp_kernel(0.0), 1.0);
        assert_eq!(exp_kernel(-0.0), 1.0);
        assert_eq!(exp_kernel(-800.0), exp_kernel(-700.0));
        assert_eq!(exp_kernel(800.0), exp_kernel(700.0));
        println!("exp_kernel: max {worst} ulp from libm");
    }
}
