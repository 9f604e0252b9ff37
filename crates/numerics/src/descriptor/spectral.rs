//! Shared machinery: spectrum validation, zero-mode classification, and the filter
//! product D = (Φ∘Φ)·F that every kernel descriptor is (HKS, WKS, IWKS).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};

use super::DescriptorError;
use crate::spectrum::Spectrum;

/// A validated spectrum with its zero modes identified.
#[derive(Debug, Clone)]
pub struct Prepared<'a> {
    /// Eigenvalues with zero modes (|λ| ≤ tol·λ_max, including slightly negative
    /// round-off) set to exactly 0.0; in the spectrum's order.
    pub values: Vec<f64>,
    /// `is_zero[i]`: eigenpair i is a zero mode.
    pub is_zero: Vec<bool>,
    /// Smallest non-zero eigenvalue (λ_f; λ₂ on a connected shape).
    pub lambda_f: f64,
    /// Largest eigenvalue (λ_k).
    pub lambda_max: f64,
    /// The eigenvectors, n × k, M-orthonormal.
    pub vectors: MatRef<'a, f64>,
}

impl Prepared<'_> {
    /// Number of vertices.
    pub fn n(&self) -> usize {
        self.vectors.nrows()
    }
    /// Number of eigenpairs.
    pub fn k(&self) -> usize {
        self.values.len()
    }
}

/// Zero-mode classification from the eigenvalues alone, without validation: the count of
/// eigenvalues that are not zero modes (used by `dims`). Non-finite values count as
/// non-zero; `prepare` rejects them.
pub fn nonzero_count(values: &[f64], zero_tolerance: f64) -> usize {
    let lambda_max = values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if lambda_max <= 0.0 {
        return 0;
    }
    values
        .iter()
        .filter(|v| v.is_nan() || v.abs() > zero_tolerance * lambda_max)
        .count()
}

/// Validate a spectrum against the mass and classify its zero modes.
pub fn prepare<'a>(
    spectrum: &'a Spectrum,
    mass: &[f64],
    zero_tolerance: f64,
    descriptor: &'static str,
) -> Result<Prepared<'a>, DescriptorError> {
    let k = spectrum.values.len();
    let vectors = spectrum.vectors.as_ref();
    if vectors.ncols() != k {
        return Err(DescriptorError::SpectrumShape {
            values: k,
            vectors: vectors.ncols(),
        });
    }
    if k == 0 {
        return Err(DescriptorError::EmptySpectrum);
    }
    if vectors.nrows() != mass.len() {
        return Err(DescriptorError::MassLength {
            rows: vectors.nrows(),
            mass: mass.len(),
        });
    }
    if let Some((index, &value)) = mass
        .iter()
        .enumerate()
        .find(|(_, m)| !(m.is_finite() && **m > 0.0))
    {
        return Err(DescriptorError::NonPositiveMass { index, value });
    }
    if let Some((index, &value)) = spectrum
        .values
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(DescriptorError::NonFiniteEigenvalue { index, value });
    }
    for j in 0..k {
        let col = vectors.col(j);
        for i in 0..vectors.nrows() {
            if !col[i].is_finite() {
                return Err(DescriptorError::NonFiniteEigenvector { row: i, col: j });
            }
        }
    }
    let lambda_max = spectrum
        .values
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    if lambda_max <= 0.0 {
        return Err(DescriptorError::NoNonZeroEigenvalue { descriptor });
    }
    let threshold = zero_tolerance * lambda_max;
    let mut values = Vec::with_capacity(k);
    let mut is_zero = Vec::with_capacity(k);
    let mut lambda_f = f64::INFINITY;
    for (index, &v) in spectrum.values.iter().enumerate() {
        if v < -threshold {
            return Err(DescriptorError::NegativeEigenvalue {
                index,
                value: v,
                tolerance: zero_tolerance,
            });
        }
        if v.abs() <= threshold {
            values.push(0.0);
            is_zero.push(true);
        } else {
            values.push(v);
            is_zero.push(false);
            lambda_f = lambda_f.min(v);
        }
    }
    if !lambda_f.is_finite() {
        return Err(DescriptorError::NoNonZeroEigenvalue { descriptor });
    }
    Ok(Prepared {
        values,
        is_zero,
        lambda_f,
        lambda_max,
        vectors,
    })
}

/// Φ∘Φ: the element-wise squares of the eigenvectors (n × k).
pub fn squared(vectors: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(vectors.nrows(), vectors.ncols(), |i, j| {
        let v = vectors[(i, j)];
        v * v
    })
}

/// D = (Φ∘Φ)·F with F the k × T filter matrix: D(x, t) = Σᵢ φᵢ(x)² F(i, t).
/// One GEMM, sequential (parallelism is over shapes, and the result is then independent
/// of the thread count).
pub fn filter_product(vectors: MatRef<'_, f64>, filters: MatRef<'_, f64>) -> Mat<f64> {
    let phi2 = squared(vectors);
    let mut out = Mat::<f64>::zeros(phi2.nrows(), filters.ncols());
    matmul(&mut out, Accum::Replace, &phi2, filters, 1.0, Par::Seq);
    out
}

/// `n` points evenly spaced from `a` to `b` inclusive (`n ≥ 2`; `n = 1` gives `[a]`).
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![a],
        _ => (0..n)
            .map(|j| {
                if j == n - 1 {
                    b
                } else {
                    a + (b - a) * (j as f64) / ((n - 1) as f64)
                }
            })
            .collect(),
    }
}

/// `n` points log-spaced from `a > 0` to `b > 0` inclusive: exp(linspace(ln a, ln b, n)).
pub fn logspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    let mut t: Vec<f64> = linspace(a.ln(), b.ln(), n)
        .into_iter()
        .map(f64::exp)
        .collect();
    // Make the end points exact, not exp(ln(·)) round trips.
    if let Some(first) = t.first_mut() {
        *first = a;
    }
    if n >= 2
        && let Some(last) = t.last_mut()
    {
        *last = b;
    }
    t
}

/// Error on the first non-finite entry of a descriptor matrix.
pub fn check_finite(m: &Mat<f64>) -> Result<(), DescriptorError> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let value = m[(i, j)];
            if !value.is_finite() {
                return Err(DescriptorError::NonFiniteValue {
                    row: i,
                    col: j,
                    value,
                });
            }
        }
    }
    Ok(())
}
