//! Descriptor tests against independent truth: hand-built spectra with closed-form
//! descriptors, the sphere's analytic spectrum (real spherical harmonics on an exact
//! quadrature, addition theorem), the scale invariance of the SI-HKS, the shift and log
//! normalisation formulas, parameter validation and the zero-eigenvalue edge cases.

use faer::Mat;
use shapeprint::descriptor::{
    Descriptor, DescriptorContext, DescriptorError, DescriptorKind, DescriptorParams, GpsParams,
    HksParams, HksScaling, IwksParams, LogNormMethod, LogNormParams, LogNormScope,
    ShapeDnaNormalization, ShapeDnaParams, ShiftMean, ShiftParams, SiHksParams, TimeGrid,
    WksEnergyRange, WksParams, curvature_shift, log_normalize, rescale_to_unit_area,
};
use shapeprint::rng::Rng;
use shapeprint::spectrum::Spectrum;
use std::f64::consts::{LN_10, PI};

// ---------------------------------------------------------------- helpers

fn mat_from_cols(n: usize, cols: &[Vec<f64>]) -> Mat<f64> {
    Mat::from_fn(n, cols.len(), |i, j| cols[j][i])
}

/// Three vertices with masses (1, 2, 1) and an M-orthonormal basis built by hand:
/// φ₁ = (½, ½, ½) (constant, λ = 0), φ₂ = (1, 0, −1)/√2, φ₃ = (½, −½, ½).
fn three() -> (Spectrum, Vec<f64>) {
    let s = 0.5f64.sqrt();
    let vectors = mat_from_cols(
        3,
        &[vec![0.5, 0.5, 0.5], vec![s, 0.0, -s], vec![0.5, -0.5, 0.5]],
    );
    (
        Spectrum {
            values: vec![0.0, 2.0, 5.0],
            vectors,
        },
        vec![1.0, 2.0, 1.0],
    )
}

fn ctx(mass: &[f64]) -> DescriptorContext<'_> {
    DescriptorContext { mass }
}

fn logspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| (a.ln() + (b.ln() - a.ln()) * j as f64 / (n - 1) as f64).exp())
        .collect()
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| a + (b - a) * j as f64 / (n - 1) as f64)
        .collect()
}

fn assert_close(got: f64, want: f64, rel: f64, what: &str) {
    let tol = rel * want.abs().max(1e-300);
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:e}, want {want:e} (rel tol {rel:e})"
    );
}

/// Max |ΦᵀMΦ − I|.
fn orthonormality_error(s: &Spectrum, mass: &[f64]) -> f64 {
    let v = &s.vectors;
    let mut worst = 0.0f64;
    for a in 0..v.ncols() {
        for b in 0..=a {
            let dot: f64 = (0..v.nrows())
                .map(|i| v[(i, a)] * mass[i] * v[(i, b)])
                .sum();
            let target = if a == b { 1.0 } else { 0.0 };
            worst = worst.max((dot - target).abs());
        }
    }
    worst
}

/// A random M-orthonormal basis whose first vector is the constant 1/√A, with the given
/// eigenvalues: modified Gram-Schmidt in the M inner product, twice.
fn random_spectrum(n: usize, values: Vec<f64>, seed: u64) -> (Spectrum, Vec<f64>) {
    let k = values.len();
    let mut rng = Rng::seed_from(seed);
    let mass: Vec<f64> = (0..n).map(|_| 0.5 + rng.uniform()).collect();
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(k);
    for j in 0..k {
        let mut v: Vec<f64> = if j == 0 {
            vec![1.0; n]
        } else {
            (0..n).map(|_| rng.normal()).collect()
        };
        for _ in 0..2 {
            for c in &cols {
                let d: f64 = (0..n).map(|i| v[i] * mass[i] * c[i]).sum();
                for i in 0..n {
                    v[i] -= d * c[i];
                }
            }
        }
        let norm = (0..n).map(|i| v[i] * mass[i] * v[i]).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= norm);
        cols.push(v);
    }
    let s = Spectrum {
        values,
        vectors: mat_from_cols(n, &cols),
    };
    assert!(orthonormality_error(&s, &mass) < 1e-12);
    (s, mass)
}

/// The shape scaled by β: λ/β², φ/β, M·β².
fn scaled(s: &Spectrum, mass: &[f64], beta: f64) -> (Spectrum, Vec<f64>) {
    let v = &s.vectors;
    (
        Spectrum {
            values: s.values.iter().map(|l| l / (beta * beta)).collect(),
            vectors: Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[(i, j)] / beta),
        },
        mass.iter().map(|m| m * beta * beta).collect(),
    )
}

// ------------------------------------------------ sphere: real spherical harmonics

/// Gauss-Legendre nodes and weights on [−1, 1] by Newton's method on P_n.
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for l in 2..=n {
                let p2 = ((2 * l - 1) as f64 * z * p1 - (l - 1) as f64 * p0) / l as f64;
                p0 = p1;
                p1 = p2;
            }
            // p1 = P_n(z), p0 = P_{n−1}(z)
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Fully normalised associated Legendre functions Q_l^m(x) (∫ over the sphere of
/// (Q_l^m cos mφ)² · 2 = 1 for m > 0), for 0 ≤ m ≤ l ≤ lmax; `q[l][m]`.
fn normalized_legendre(lmax: usize, x: f64) -> Vec<Vec<f64>> {
    let mut q = vec![vec![0.0; lmax + 1]; lmax + 1];
    let s = (1.0 - x * x).max(0.0).sqrt();
    q[0][0] = (1.0 / (4.0 * PI)).sqrt();
    for m in 1..=lmax {
        q[m][m] = -((2 * m + 1) as f64 / (2 * m) as f64).sqrt() * s * q[m - 1][m - 1];
    }
    for m in 0..lmax {
        q[m + 1][m] = ((2 * m + 3) as f64).sqrt() * x * q[m][m];
    }
    for m in 0..=lmax {
        for l in (m + 2)..=lmax {
            let (lf, mf) = (l as f64, m as f64);
            let a = ((4.0 * lf * lf - 1.0) / (lf * lf - mf * mf)).sqrt();
            let b = (((lf - 1.0).powi(2) - mf * mf) / (4.0 * (lf - 1.0).powi(2) - 1.0)).sqrt();
            q[l][m] = a * (x * q[l - 1][m] - b * q[l - 2][m]);
        }
    }
    q
}

/// Sphere of radius r sampled on a Gauss-Legendre × uniform grid (exact for the products
/// of harmonics of degree ≤ lmax), with the real harmonics Y_lm/r as eigenvectors,
/// λ = l(l+1)/r², and the quadrature weights ·r² as mass.
fn sphere(lmax: usize, r: f64) -> (Spectrum, Vec<f64>, Vec<usize>) {
    let n_theta = lmax + 2;
    let n_phi = 2 * lmax + 2;
    let (xs, ws) = gauss_legendre(n_theta);
    let mut mass = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (&x, &w) in xs.iter().zip(&ws) {
        let q = normalized_legendre(lmax, x);
        for p in 0..n_phi {
            let phi = 2.0 * PI * p as f64 / n_phi as f64;
            mass.push(w * 2.0 * PI / n_phi as f64 * r * r);
            let mut row = Vec::new();
            for l in 0..=lmax {
                row.push(q[l][0] / r);
                for m in 1..=l {
                    let c = 2f64.sqrt() * q[l][m] / r;
                    row.push(c * (m as f64 * phi).cos());
                    row.push(c * (m as f64 * phi).sin());
                }
            }
            rows.push(row);
        }
    }
    let mut values = Vec::new();
    let mut degree = Vec::new();
    for l in 0..=lmax {
        for _ in 0..(2 * l + 1) {
            values.push((l * (l + 1)) as f64 / (r * r));
            degree.push(l);
        }
    }
    let n = rows.len();
    let k = values.len();
    let vectors = Mat::from_fn(n, k, |i, j| rows[i][j]);
    let s = Spectrum { values, vectors };
    (s, mass, degree)
}

// ------------------------------------------------ hand-built 3-eigenpair spectrum

#[test]
fn three_eigenpairs_basis_is_m_orthonormal() {
    let (s, mass) = three();
    assert!(orthonormality_error(&s, &mass) < 1e-15);
}

#[test]
fn hks_three_eigenpairs_closed_form() {
    let (s, mass) = three();
    let d = HksParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!((d.nrows(), d.ncols()), (3, 100));
    // Times: 100 log-spaced in [4 ln10/5, 4 ln10/2].
    let t = logspace(4.0 * LN_10 / 5.0, 4.0 * LN_10 / 2.0, 100);
    let phi2 = [[0.25, 0.5, 0.25], [0.25, 0.0, 0.25], [0.25, 0.5, 0.25]];
    for x in 0..3 {
        for (j, &tj) in t.iter().enumerate() {
            let want = phi2[x][0] + phi2[x][1] * (-2.0 * tj).exp() + phi2[x][2] * (-5.0 * tj).exp();
            assert_close(d[(x, j)], want, 1e-13, "hks");
        }
    }
    // Literal end points: e^(−5·4ln10/5) = 1e-4, e^(−2·4ln10/2) = 1e-4, e^(−5·2 ln10) = 1e-10.
    assert_close(d[(1, 0)], 0.25 + 0.25e-4, 1e-13, "hks middle t_min");
    assert_close(d[(1, 99)], 0.25 + 0.25e-10, 1e-13, "hks middle t_max");
    assert_close(d[(0, 99)], 0.25 + 0.5e-4 + 0.25e-10, 1e-13, "hks end t_max");
}

#[test]
fn hks_heat_trace_scaling_is_named_option() {
    let (s, mass) = three();
    let p = HksParams {
        scaling: HksScaling::HeatTrace,
        ..HksParams::default()
    };
    let d = p.compute(&s, &ctx(&mass)).unwrap();
    let t = logspace(4.0 * LN_10 / 5.0, 4.0 * LN_10 / 2.0, 100);
    for (j, &tj) in t.iter().enumerate() {
        let z = 1.0 + (-2.0 * tj).exp() + (-5.0 * tj).exp();
        let want = (0.25 + 0.25 * (-5.0 * tj).exp()) / z;
        assert_close(d[(1, j)], want, 1e-13, "hks/heat trace");
        // ∫ HKS/Z dA = 1.
        let integral: f64 = (0..3).map(|x| mass[x] * d[(x, j)]).sum();
        assert_close(integral, 1.0, 1e-13, "area integral of scaled hks");
    }
}

#[test]
fn wks_three_eigenpairs_closed_form() {
    let (s, mass) = three();
    let d = WksParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!((d.nrows(), d.ncols()), (3, 100));
    let e = linspace(2f64.ln(), 5f64.ln(), 100);
    let sigma = 6.0 * (5f64.ln() - 2f64.ln()) / 99.0;
    let phi2 = [[0.5, 0.25], [0.0, 0.25], [0.5, 0.25]];
    for x in 0..3 {
        for (j, &ej) in e.iter().enumerate() {
            let w2 = (-(ej - 2f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
            let w3 = (-(ej - 5f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
            let want = (phi2[x][0] * w2 + phi2[x][1] * w3) / (w2 + w3);
            assert!(
                (d[(x, j)] - want).abs() <= 1e-13 * want.abs() + 1e-300,
                "wks ({x},{j})"
            );
        }
    }
    // At e = ln 2 the filter is all on λ₂ (w₃ = e^(−99²/72) ≈ 4e-60): WKS = φ₂², and at
    // e = ln 5 it is all on λ₃.
    assert_close(d[(0, 0)], 0.5, 1e-12, "wks e_min");
    assert_close(d[(0, 99)], 0.25, 1e-12, "wks e_max");
    assert_close(d[(1, 99)], 0.25, 1e-12, "wks e_max middle");
    assert!(d[(1, 0)] < 1e-55);
}

#[test]
fn wks_unnormalised_and_aubry_range() {
    let (s, mass) = three();
    let p = WksParams {
        normalize: false,
        energy_range: WksEnergyRange::AubryCode,
        ..WksParams::default()
    };
    let d = p.compute(&s, &ctx(&mass)).unwrap();
    let (lo, hi) = (2f64.ln(), 5f64.ln() / 1.02);
    let e = linspace(lo, hi, 100);
    let sigma = 6.0 * (hi - lo) / 99.0;
    for (j, &ej) in e.iter().enumerate() {
        let w2 = (-(ej - 2f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
        let w3 = (-(ej - 5f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
        let want = 0.5 * w2 + 0.25 * w3;
        assert!((d[(0, j)] - want).abs() <= 1e-13 * want, "wks raw ({j})");
    }
}

#[test]
fn iwks_three_eigenpairs_closed_form() {
    let (s, mass) = three();
    let d = IwksParams::default().compute(&s, &ctx(&mass)).unwrap();
    let (lo, hi) = (2f64.cbrt(), 5f64.cbrt());
    let e = linspace(lo, hi, 100);
    let sigma = 5.0 * (hi - lo) / 99.0;
    let phi2 = [[0.25, 0.5, 0.25], [0.25, 0.0, 0.25], [0.25, 0.5, 0.25]];
    let lam = [0.0f64, 2.0, 5.0];
    for x in 0..3 {
        for (j, &ej) in e.iter().enumerate() {
            let w: Vec<f64> = lam
                .iter()
                .map(|l| (-(ej - l.cbrt()).powi(2) / (2.0 * sigma * sigma)).exp())
                .collect();
            let num: f64 = (0..3).map(|i| phi2[x][i] * w[i]).sum();
            let want = num / w.iter().sum::<f64>();
            assert!(
                (d[(x, j)] - want).abs() <= 1e-13 * want.abs() + 1e-300,
                "iwks ({x},{j})"
            );
        }
    }
    assert_close(d[(0, 0)], 0.5, 1e-12, "iwks e_min");
    assert_close(d[(2, 99)], 0.25, 1e-12, "iwks e_max");
    // Unnormalised: eq. 3.4 as printed.
    let raw = IwksParams {
        normalize: false,
        ..IwksParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    assert_close(
        raw[(0, 0)],
        0.5 + 0.25 * (-(lo - 5f64.cbrt()).powi(2) / (2.0 * sigma * sigma)).exp(),
        1e-12,
        "iwks raw",
    );
}

#[test]
fn gps_and_shapedna_three_eigenpairs() {
    let (s, mass) = three();
    let g = GpsParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!((g.nrows(), g.ncols()), (3, 2));
    let h = 0.5f64.sqrt();
    let want = [
        [h / 2f64.sqrt(), 0.5 / 5f64.sqrt()],
        [0.0, -0.5 / 5f64.sqrt()],
        [-h / 2f64.sqrt(), 0.5 / 5f64.sqrt()],
    ];
    for x in 0..3 {
        for j in 0..2 {
            assert_close(g[(x, j)], want[x][j], 1e-14, "gps");
        }
    }
    assert_eq!(GpsParams::default().dims(&s.values), 2);
    let one = GpsParams {
        count: Some(1),
        ..GpsParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    assert_eq!(one.ncols(), 1);
    let err = GpsParams {
        count: Some(3),
        ..GpsParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap_err();
    assert!(matches!(
        err,
        DescriptorError::TooFewEigenpairs {
            needed: 3,
            available: 2,
            ..
        }
    ));

    // ShapeDNA: λ·A with A = 4.
    let dna = ShapeDnaParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!((dna.nrows(), dna.ncols()), (1, 3));
    assert_eq!([dna[(0, 0)], dna[(0, 1)], dna[(0, 2)]], [0.0, 8.0, 20.0]);
    let first = ShapeDnaParams {
        normalization: ShapeDnaNormalization::FirstNonZero,
        count: Some(2),
        ..ShapeDnaParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    assert_eq!((first.ncols(), first[(0, 1)]), (2, 1.0));
}

// ------------------------------------------------ sphere closed forms

#[test]
fn sphere_spectrum_is_m_orthonormal() {
    let (s, mass, _) = sphere(16, 1.3);
    assert_eq!(s.values.len(), 289);
    assert!(orthonormality_error(&s, &mass) < 1e-12);
    let area: f64 = mass.iter().sum();
    assert_close(area, 4.0 * PI * 1.3 * 1.3, 1e-13, "sphere area");
}

#[test]
fn hks_sphere_addition_theorem() {
    let r = 1.3;
    let lmax = 16;
    let (s, mass, _) = sphere(lmax, r);
    let d = HksParams::default().compute(&s, &ctx(&mass)).unwrap();
    let lam = |l: usize| (l * (l + 1)) as f64 / (r * r);
    let t = logspace(4.0 * LN_10 / lam(lmax), 4.0 * LN_10 / lam(1), 100);
    for (j, &tj) in t.iter().enumerate() {
        let want: f64 = (0..=lmax)
            .map(|l| (2 * l + 1) as f64 / (4.0 * PI * r * r) * (-lam(l) * tj).exp())
            .sum();
        for x in 0..d.nrows() {
            assert_close(d[(x, j)], want, 1e-11, "hks sphere");
        }
    }
}

#[test]
fn wks_and_iwks_sphere_closed_form() {
    let r = 0.8;
    let lmax = 12;
    let (s, mass, _) = sphere(lmax, r);
    let lam = |l: usize| (l * (l + 1)) as f64 / (r * r);
    let a = 4.0 * PI * r * r;
    // WKS, unnormalised: Σ_{l≥1} (2l+1)/A · w_l(e); normalised: exactly 1/A.
    let raw = WksParams {
        normalize: false,
        ..WksParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    let norm = WksParams::default().compute(&s, &ctx(&mass)).unwrap();
    let e = linspace(lam(1).ln(), lam(lmax).ln(), 100);
    let sigma = 6.0 * (e[99] - e[0]) / 99.0;
    for (j, &ej) in e.iter().enumerate() {
        let want: f64 = (1..=lmax)
            .map(|l| {
                (2 * l + 1) as f64 / a * (-(ej - lam(l).ln()).powi(2) / (2.0 * sigma * sigma)).exp()
            })
            .sum();
        for x in 0..raw.nrows() {
            assert_close(raw[(x, j)], want, 1e-11, "wks sphere raw");
            assert_close(norm[(x, j)], 1.0 / a, 1e-11, "wks sphere normalised");
        }
    }
    // IWKS, unnormalised, zero mode included (∛0 = 0).
    let raw = IwksParams {
        normalize: false,
        ..IwksParams::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    let e = linspace(lam(1).cbrt(), lam(lmax).cbrt(), 100);
    let sigma = 5.0 * (e[99] - e[0]) / 99.0;
    for (j, &ej) in e.iter().enumerate() {
        let want: f64 = (0..=lmax)
            .map(|l| {
                (2 * l + 1) as f64 / a
                    * (-(ej - lam(l).cbrt()).powi(2) / (2.0 * sigma * sigma)).exp()
            })
            .sum();
        for x in 0..raw.nrows() {
            assert_close(raw[(x, j)], want, 1e-11, "iwks sphere raw");
        }
    }
}

// ------------------------------------------------ SI-HKS scale invariance

#[test]
fn sihks_adaptive_grid_is_scale_invariant_to_round_off() {
    let mut values = vec![0.0];
    values.extend((1..30).map(|i| 0.7 * i as f64 + 0.05 * (i * i) as f64));
    let (s, mass) = random_spectrum(60, values, 7);
    let a = SiHksParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!((a.nrows(), a.ncols()), (60, 15));
    for beta in [0.01, 0.5, 3.0, 250.0] {
        let (s2, m2) = scaled(&s, &mass, beta);
        let b = SiHksParams::default().compute(&s2, &ctx(&m2)).unwrap();
        for x in 0..a.nrows() {
            for w in 0..a.ncols() {
                // Exact in exact arithmetic (the times scale with the spectrum); round-off
                // in ln h of order 1e-16 relative, amplified by the DFT sum over 99 terms.
                assert!(
                    (a[(x, w)] - b[(x, w)]).abs() <= 1e-10 * a[(x, 0)].max(1e-3),
                    "beta {beta}"
                );
            }
        }
    }
}

#[test]
fn sihks_fixed_grid_is_nearly_scale_invariant() {
    // Bronstein-Kokkinos style fixed grid t = 2^τ, τ = −24, −24 + 1/16, …, 12 (577 times).
    // Scaling by β = 2 shifts ln h by s = 2 log₂β = 2 units of τ (32 samples): the log
    // removes the β⁻² factor, the DFT modulus removes the shift, exactly only if the
    // derivative vanished outside the window. At the window's ends |Δ ln h| ≲ 1e-6 per
    // sample (t·λ_max ≈ 1e-5 at τ = −24; e^(−λ_f t) = 0 at τ = 12): tolerance 1e-4 of the
    // largest modulus.
    let mut values = vec![0.0];
    values.extend((1..30).map(|i| 0.7 * i as f64 + 0.05 * (i * i) as f64));
    let (s, mass) = random_spectrum(40, values, 11);
    let times = TimeGrid::LogSpaced {
        t_min: 2f64.powi(-24),
        t_max: 2f64.powi(12),
    };
    let p = SiHksParams {
        samples: 577,
        times,
        ..SiHksParams::default()
    };
    let (s2, m2) = scaled(&s, &mass, 2.0);
    let a = p.compute(&s, &ctx(&mass)).unwrap();
    let b = p.compute(&s2, &ctx(&m2)).unwrap();
    let mut worst = 0.0f64;
    for x in 0..a.nrows() {
        let peak = (0..a.ncols()).map(|w| a[(x, w)]).fold(0.0, f64::max);
        for w in 0..a.ncols() {
            worst = worst.max((a[(x, w)] - b[(x, w)]).abs() / peak);
        }
    }
    assert!(worst < 1e-4, "relative deviation {worst:e}");
    // The HKS itself on the same fixed grid is far from invariant (control).
    let hp = HksParams {
        samples: 577,
        times,
        ..HksParams::default()
    };
    let ha = hp.compute(&s, &ctx(&mass)).unwrap();
    let hb = hp.compute(&s2, &ctx(&m2)).unwrap();
    assert!((ha[(0, 300)] - hb[(0, 300)]).abs() > 0.5 * ha[(0, 300)]);
}

// ------------------------------------------------ shift and log normalisation

#[test]
fn shift_is_m_times_c_over_mean() {
    let k1 = [1.0, -2.0, 3.0];
    let mass = [1.0, 2.0, 1.0];
    // C = (1, 0, 3), plain mean 4/3.
    let s = curvature_shift(&k1, &mass, &ShiftParams::default()).unwrap();
    for (got, want) in s.iter().zip([0.225, 0.0, 0.675]) {
        assert_close(*got, want, 1e-15, "plain shift");
    }
    // Area-weighted mean (1·1 + 2·0 + 1·3)/4 = 1.
    let aw = ShiftParams {
        mean: ShiftMean::AreaWeighted,
        m: 0.5,
        ..ShiftParams::default()
    };
    let s = curvature_shift(&k1, &mass, &aw).unwrap();
    for (got, want) in s.iter().zip([0.5, 0.0, 1.5]) {
        assert_close(*got, want, 1e-15, "area shift");
    }
    // No positive curvature: no shift.
    let s = curvature_shift(&[-1.0, 0.0, -3.0], &mass, &ShiftParams::default()).unwrap();
    assert_eq!(s, vec![0.0; 3]);
    assert!(matches!(
        curvature_shift(&[1.0, f64::NAN, 0.0], &mass, &ShiftParams::default()),
        Err(DescriptorError::NonFiniteCurvature { index: 1, .. })
    ));
}

#[test]
fn descriptor_params_add_shift_to_every_column() {
    let (s, mass) = three();
    let k1 = [1.0, -2.0, 3.0];
    let shift = [0.225, 0.0, 0.675];
    for kind in [
        DescriptorKind::Hks(HksParams::default()),
        DescriptorKind::SiHks(SiHksParams {
            frequencies: 5,
            ..SiHksParams::default()
        }),
        DescriptorKind::Wks(WksParams::default()),
        DescriptorKind::Iwks(IwksParams::default()),
        DescriptorKind::Gps(GpsParams::default()),
    ] {
        let plain = kind.compute(&s, &ctx(&mass)).unwrap();
        // The shift on the spectrum as given (total mass 4; unit_mass has its own test).
        let shifted = DescriptorParams {
            unit_mass: false,
            ..DescriptorParams::new(kind.clone())
        }
        .compute(&s, Some(&k1), &mass)
        .unwrap();
        assert_eq!(shifted.ncols(), kind.dims(&s.values));
        for x in 0..3 {
            for j in 0..plain.ncols() {
                assert_close(
                    shifted[(x, j)],
                    plain[(x, j)] + shift[x],
                    1e-14,
                    kind.name(),
                );
            }
        }
        let err = DescriptorParams::new(kind.clone())
            .compute(&s, None, &mass)
            .unwrap_err();
        assert_eq!(err, DescriptorError::MissingCurvature);
        let err = DescriptorParams::new(kind)
            .compute(&s, Some(&k1[..2]), &mass)
            .unwrap_err();
        assert!(matches!(
            err,
            DescriptorError::CurvatureLength {
                curvature: 2,
                vertices: 3
            }
        ));
    }
    // ShapeDNA is shape-level: never shifted, so no curvature is needed.
    let dna = DescriptorParams::new(DescriptorKind::ShapeDna(ShapeDnaParams::default()))
        .compute(&s, None, &mass)
        .unwrap();
    assert_eq!(dna[(0, 2)], 20.0);
}

#[test]
fn unit_mass_is_the_spectrum_of_the_shape_scaled_to_unit_area() {
    // three(): masses (1, 2, 1), total 4; unit total mass is the shape scaled by β = 1/2.
    let (s, mass) = three();
    let (s_unit, m_unit) = scaled(&s, &mass, 0.5);
    assert_close(m_unit.iter().sum(), 1.0, 1e-15, "scaled mass");
    for kind in [
        DescriptorKind::Hks(HksParams::default()),
        DescriptorKind::Wks(WksParams::default()),
        DescriptorKind::Iwks(IwksParams::default()),
        DescriptorKind::Gps(GpsParams::default()),
    ] {
        let mut p = DescriptorParams::new(kind.clone());
        assert!(p.unit_mass, "on by default");
        p.shift.enabled = false;
        let got = p.compute(&s, None, &mass).unwrap();
        let want = kind.compute(&s_unit, &ctx(&m_unit)).unwrap();
        let raw = kind.compute(&s, &ctx(&mass)).unwrap();
        let mut differs = false;
        for x in 0..3 {
            for j in 0..got.ncols() {
                assert_close(got[(x, j)], want[(x, j)], 1e-12, kind.name());
                differs |= (raw[(x, j)] - want[(x, j)]).abs() > 1e-6 * want[(x, j)].abs();
            }
        }
        // GPS, φ/√λ, is invariant to the rescaling (√S/√S); the others change.
        let invariant = matches!(kind, DescriptorKind::Gps(_));
        assert_eq!(
            differs,
            !invariant,
            "{}: does the rescaling change it",
            kind.name()
        );
        p.unit_mass = false;
        let off = p.compute(&s, None, &mass).unwrap();
        assert_eq!(
            off,
            raw,
            "{}: unit_mass = false is the plain formula",
            kind.name()
        );
        // A spectrum of unit total mass is left bit for bit as it is.
        p.unit_mass = true;
        let unit = p.compute(&s_unit, None, &m_unit).unwrap();
        assert_eq!(unit, want, "{}: no-op on unit total mass", kind.name());
    }
    // HKS with times adapted to λ₂, λ_k: λ·4 and t/4 cancel, φ² gains the factor 4.
    let h = DescriptorKind::Hks(HksParams::default());
    let mut p = DescriptorParams::new(h.clone());
    p.shift.enabled = false;
    let got = p.compute(&s, None, &mass).unwrap();
    let raw = h.compute(&s, &ctx(&mass)).unwrap();
    for x in 0..3 {
        for j in 0..got.ncols() {
            assert_close(got[(x, j)], 4.0 * raw[(x, j)], 1e-12, "HKS times 4");
        }
    }
}

#[test]
fn range_log_normalisation_preserves_min_and_max_and_linearises_logs() {
    // Column 0: log-uniform in [0.01, 10] → uniform in [0.01, 10].
    // Column 1: contains 0 and negatives (offset branch). Column 2: constant.
    let u = [0.0, 0.1, 0.35, 0.5, 0.9, 1.0];
    let (a, b) = (0.01f64, 10.0f64);
    let col0: Vec<f64> = u.iter().map(|u| a * (b / a).powf(*u)).collect();
    let col1 = [-2.0, 0.0, 0.5, 3.0, -1.0, 7.0];
    let mut d = Mat::from_fn(6, 3, |i, j| match j {
        0 => col0[i],
        1 => col1[i],
        _ => 4.2,
    });
    let orig = d.clone();
    let range = LogNormParams {
        method: LogNormMethod::Range,
        ..LogNormParams::thesis_mflo()
    };
    log_normalize(&mut d, &range).unwrap();
    for (i, u) in u.iter().enumerate() {
        assert_close(d[(i, 0)], a + (b - a) * u, 1e-13, "log-uniform → uniform");
    }
    // Min and max of every column preserved exactly; order preserved.
    for j in 0..3 {
        let col: Vec<f64> = (0..6).map(|i| d[(i, j)]).collect();
        let ocol: Vec<f64> = (0..6).map(|i| orig[(i, j)]).collect();
        let mn = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let mx = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(mn(&col), mn(&ocol));
        assert_eq!(mx(&col), mx(&ocol));
        for p in 0..6 {
            for q in 0..6 {
                if ocol[p] < ocol[q] {
                    assert!(col[p] < col[q], "order in column {j}");
                }
            }
        }
    }
    // Offset branch formula: δ = 1e-6·(7 − (−2)) = 9e-6.
    let delta: f64 = 9e-6;
    let want = -2.0 + 9.0 * (1.0 + 2.0 / delta).ln() / (1.0 + 9.0 / delta).ln();
    assert_close(d[(1, 1)], want, 1e-13, "offset branch");
    assert_eq!(d[(3, 2)], 4.2);
    // Whole-matrix scope keeps the global min and max.
    let mut w = orig.clone();
    log_normalize(
        &mut w,
        &LogNormParams {
            scope: LogNormScope::Whole,
            ..range
        },
    )
    .unwrap();
    assert_eq!(w[(0, 1)], -2.0);
    assert_eq!(w[(5, 0)], 10.0);
}

#[test]
fn log_normalisation_default_is_the_same_log_for_every_shape() {
    // Hand-computed: ln(x + 1e-12) entry by entry.
    let vals = [[1.0, 0.5], [std::f64::consts::E, 1e-3], [10.0, 2.0]];
    let mut d = Mat::from_fn(3, 2, |i, j| vals[i][j]);
    log_normalize(&mut d, &LogNormParams::thesis_mflo()).unwrap();
    assert!((d[(0, 0)] - 1e-12).abs() < 1e-15, "ln(1 + 1e-12)");
    assert_close(d[(1, 0)], 1.0, 1e-10, "ln e");
    assert_close(d[(2, 0)], LN_10, 1e-10, "ln 10");
    assert_close(d[(0, 1)], -std::f64::consts::LN_2, 1e-10, "ln 0.5");
    assert_close(d[(1, 1)], -3.0 * LN_10, 1e-9, "ln 1e-3");
    // Shape-independent: a second shape whose values are 10× the first's gets the first's
    // logs plus ln 10 (the per-shape `range` map would give both the same output).
    let mut big = Mat::from_fn(3, 2, |i, j| 10.0 * vals[i][j]);
    let p0 = LogNormParams {
        epsilon: 0.0,
        ..LogNormParams::thesis_mflo()
    };
    log_normalize(&mut big, &p0).unwrap();
    let mut small = Mat::from_fn(3, 2, |i, j| vals[i][j]);
    log_normalize(&mut small, &p0).unwrap();
    for i in 0..3 {
        for j in 0..2 {
            assert_close(big[(i, j)] - small[(i, j)], LN_10, 1e-12, "shift");
        }
    }
    let mut r_big = Mat::from_fn(3, 2, |i, j| 10.0 * vals[i][j]);
    let mut r_small = Mat::from_fn(3, 2, |i, j| vals[i][j]);
    let range = LogNormParams {
        method: LogNormMethod::Range,
        ..LogNormParams::thesis_mflo()
    };
    log_normalize(&mut r_big, &range).unwrap();
    log_normalize(&mut r_small, &range).unwrap();
    for i in 0..3 {
        for j in 0..2 {
            // y = a + (b − a)·ln(x/a)/ln(b/a) maps 10·x onto 10·[a, b]: only the scale
            // survives, and the log of 10 is lost.
            assert_close(r_big[(i, j)], 10.0 * r_small[(i, j)], 1e-12, "range");
        }
    }
    // A value with x + ε ≤ 0 is refused, naming the entry; nothing is changed.
    let mut bad = Mat::from_fn(2, 2, |i, j| if (i, j) == (1, 0) { -0.5 } else { 1.0 });
    let before = bad.clone();
    assert_eq!(
        log_normalize(&mut bad, &LogNormParams::thesis_mflo()).unwrap_err(),
        DescriptorError::NonPositiveLogArgument {
            row: 1,
            col: 0,
            value: -0.5,
            epsilon: 1e-12
        }
    );
    assert_eq!(bad, before);
}

#[test]
fn log_normalisation_skips_sihks_unless_asked() {
    let mut values = vec![0.0];
    values.extend((1..12).map(|i| 1.5 * i as f64));
    let (s, mass) = random_spectrum(20, values, 3);
    let sih = DescriptorKind::SiHks(SiHksParams {
        frequencies: 5,
        ..SiHksParams::default()
    });
    let mut p = DescriptorParams::new(sih.clone());
    p.shift = ShiftParams::disabled();
    let plain = p.compute(&s, None, &mass).unwrap();
    p.log_normalization = LogNormParams::thesis_mflo();
    assert_eq!(p.compute(&s, None, &mass).unwrap(), plain);
    p.log_normalization.include_sihks = true;
    assert_ne!(p.compute(&s, None, &mass).unwrap(), plain);
    // HKS is log-normalised.
    let mut h = DescriptorParams::new(DescriptorKind::Hks(HksParams::default()));
    h.shift = ShiftParams::disabled();
    let raw = h.compute(&s, None, &mass).unwrap();
    h.log_normalization = LogNormParams::thesis_mflo();
    let ln = h.compute(&s, None, &mass).unwrap();
    let mut want = raw.clone();
    log_normalize(&mut want, &LogNormParams::thesis_mflo()).unwrap();
    assert_eq!(ln, want);
    assert_ne!(ln, raw);
}

// ------------------------------------------------ parameters

#[test]
fn invalid_parameters_name_their_field() {
    fn field(e: DescriptorError) -> (&'static str, &'static str) {
        match e {
            DescriptorError::InvalidParameter {
                descriptor, field, ..
            } => (descriptor, field),
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }
    let f = |k: DescriptorKind| field(k.validate().unwrap_err());
    assert_eq!(
        f(DescriptorKind::Hks(HksParams {
            samples: 0,
            ..Default::default()
        })),
        ("hks", "samples")
    );
    assert_eq!(
        f(DescriptorKind::Hks(HksParams {
            times: TimeGrid::LogSpaced {
                t_min: 0.0,
                t_max: 1.0
            },
            ..Default::default()
        })),
        ("hks", "times.t_min")
    );
    assert_eq!(
        f(DescriptorKind::Hks(HksParams {
            times: TimeGrid::LogSpaced {
                t_min: 2.0,
                t_max: 1.0
            },
            ..Default::default()
        })),
        ("hks", "times.t_max")
    );
    assert_eq!(
        f(DescriptorKind::SiHks(SiHksParams {
            frequencies: 100,
            ..Default::default()
        })),
        ("sihks", "frequencies")
    );
    assert_eq!(
        f(DescriptorKind::SiHks(SiHksParams {
            samples: 1,
            ..Default::default()
        })),
        ("sihks", "samples")
    );
    assert_eq!(
        f(DescriptorKind::Wks(WksParams {
            energies: 1,
            ..Default::default()
        })),
        ("wks", "energies")
    );
    assert_eq!(
        f(DescriptorKind::Wks(WksParams {
            variance: -6.0,
            ..Default::default()
        })),
        ("wks", "variance")
    );
    assert_eq!(
        f(DescriptorKind::Iwks(IwksParams {
            variance: f64::NAN,
            ..Default::default()
        })),
        ("iwks", "variance")
    );
    assert_eq!(
        f(DescriptorKind::Iwks(IwksParams {
            zero_tolerance: 2.0,
            ..Default::default()
        })),
        ("iwks", "zero_tolerance")
    );
    assert_eq!(
        f(DescriptorKind::Gps(GpsParams {
            count: Some(0),
            ..Default::default()
        })),
        ("gps", "count")
    );
    assert_eq!(
        f(DescriptorKind::ShapeDna(ShapeDnaParams {
            count: Some(0),
            ..Default::default()
        })),
        ("shapedna", "count")
    );
    let mut p = DescriptorParams::new(DescriptorKind::Hks(HksParams::default()));
    p.shift.m = f64::INFINITY;
    assert_eq!(field(p.validate().unwrap_err()), ("shift", "m"));
    p.shift.m = 0.5;
    p.log_normalization.offset = 0.0;
    assert_eq!(
        field(p.validate().unwrap_err()),
        ("log_normalization", "offset")
    );
    p.log_normalization.offset = 1e-6;
    p.log_normalization.epsilon = -1e-12;
    assert_eq!(
        field(p.validate().unwrap_err()),
        ("log_normalization", "epsilon")
    );
    // The compute path validates too.
    let (s, mass) = three();
    assert!(
        WksParams {
            energies: 1,
            ..Default::default()
        }
        .compute(&s, &ctx(&mass))
        .is_err()
    );
}

#[test]
fn defaults_are_the_thesis_values() {
    let h = HksParams::default();
    assert_eq!(
        (h.samples, h.times, h.scaling),
        (100, TimeGrid::Adaptive {}, HksScaling::None)
    );
    let si = SiHksParams::default();
    assert_eq!((si.samples, si.frequencies), (100, 15));
    let w = WksParams::default();
    assert_eq!((w.energies, w.variance, w.normalize), (100, 6.0, true));
    let i = IwksParams::default();
    assert_eq!((i.energies, i.variance), (100, 5.0));
    assert_eq!(IwksParams::thesis_variance(2011), Some(2.5));
    assert_eq!(IwksParams::thesis_variance(2015), Some(3.75));
    let sh = ShiftParams::default();
    assert_eq!((sh.enabled, sh.m, sh.mean), (true, 0.3, ShiftMean::Plain));
    assert_eq!(ShiftParams::thesis_m(2011), Some(0.5));
    let ln = LogNormParams::default();
    assert!(!ln.enabled);
    assert_eq!((ln.method, ln.epsilon), (LogNormMethod::Log, 1e-12));
}

#[test]
fn toml_round_trip_defaults_and_unknown_keys() {
    let p: DescriptorParams = toml::from_str(
        r#"
        signature = { kind = "iwks", variance = 2.5 }
        shift = { m = 0.5 }
        "#,
    )
    .unwrap();
    assert_eq!(
        p.signature,
        DescriptorKind::Iwks(IwksParams {
            variance: 2.5,
            ..IwksParams::default()
        })
    );
    assert_eq!(
        p.shift,
        ShiftParams {
            m: 0.5,
            ..ShiftParams::default()
        }
    );
    assert_eq!(p.log_normalization, LogNormParams::default());
    let text = toml::to_string(&p).unwrap();
    let back: DescriptorParams = toml::from_str(&text).unwrap();
    assert_eq!(back, p);

    let p: DescriptorParams = toml::from_str(
        r#"
        signature = { kind = "sihks", times = { kind = "log-spaced", t_min = 2.0, t_max = 33554432.0 }, samples = 385 }
        log_normalization = { enabled = true, scope = "whole" }
        "#,
    )
    .unwrap();
    match &p.signature {
        DescriptorKind::SiHks(s) => {
            assert_eq!(s.samples, 385);
            assert_eq!(
                s.times,
                TimeGrid::LogSpaced {
                    t_min: 2.0,
                    t_max: 33554432.0
                }
            );
        }
        other => panic!("{other:?}"),
    }
    let back: DescriptorParams = toml::from_str(&toml::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);

    for bad in [
        r#"signature = { kind = "wks", varaince = 6.0 }"#,
        r#"signature = { kind = "hks" }
           shift = { m = 0.3, mu = 1.0 }"#,
        r#"signature = { kind = "heat" }"#,
        r#"signature = { kind = "hks", times = { kind = "adaptive", t_min = 1.0 } }"#,
        r#"shift = { m = 0.3 }"#,
        r#"signature = { kind = "hks" }
           extra = 1"#,
    ] {
        assert!(
            toml::from_str::<DescriptorParams>(bad).is_err(),
            "accepted: {bad}"
        );
    }
}

// ------------------------------------------------ edge cases of the spectrum

#[test]
fn two_components_zero_modes_are_skipped_in_ranges() {
    // Vertices {0,1} and {2,3}, unit masses: two zero modes (one with round-off 1e-14).
    let h = 0.5f64.sqrt();
    let vectors = mat_from_cols(
        4,
        &[
            vec![h, h, 0.0, 0.0],
            vec![0.0, 0.0, h, h],
            vec![h, -h, 0.0, 0.0],
            vec![0.0, 0.0, h, -h],
        ],
    );
    let s = Spectrum {
        values: vec![0.0, 1e-14, 2.0, 5.0],
        vectors,
    };
    let mass = vec![1.0; 4];
    let d = HksParams::default().compute(&s, &ctx(&mass)).unwrap();
    // λ_f = 2 (not 1e-14): t ∈ [4 ln10/5, 4 ln10/2].
    let t = logspace(4.0 * LN_10 / 5.0, 4.0 * LN_10 / 2.0, 100);
    for (j, &tj) in t.iter().enumerate() {
        assert_close(
            d[(0, j)],
            0.5 + 0.5 * (-2.0 * tj).exp(),
            1e-13,
            "hks comp A",
        );
        assert_close(
            d[(3, j)],
            0.5 + 0.5 * (-5.0 * tj).exp(),
            1e-13,
            "hks comp B",
        );
    }
    let g = GpsParams::default().compute(&s, &ctx(&mass)).unwrap();
    assert_eq!(g.ncols(), 2);
    assert_close(g[(1, 0)], -h / 2f64.sqrt(), 1e-14, "gps");
    // WKS: zero modes carry no weight; vertex 0 sees only λ = 2.
    let w = WksParams::default().compute(&s, &ctx(&mass)).unwrap();
    let e = linspace(2f64.ln(), 5f64.ln(), 100);
    let sigma = 6.0 * (e[99] - e[0]) / 99.0;
    for (j, &ej) in e.iter().enumerate() {
        let w3 = (-(ej - 2f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
        let w4 = (-(ej - 5f64.ln()).powi(2) / (2.0 * sigma * sigma)).exp();
        let want = 0.5 * w3 / (w3 + w4);
        assert!((w[(0, j)] - want).abs() <= 1e-13 * want + 1e-300);
    }
    // IWKS: both zero modes at ∛0 = 0 share vertex 0's φ² = 0.5 of component A.
    assert!(IwksParams::default().compute(&s, &ctx(&mass)).is_ok());
    // ShapeDNA reports the round-off zero as exactly 0.
    let dna = ShapeDnaParams {
        normalization: ShapeDnaNormalization::None,
        ..Default::default()
    }
    .compute(&s, &ctx(&mass))
    .unwrap();
    assert_eq!(dna[(0, 1)], 0.0);
}

#[test]
fn negative_round_off_is_zero_but_real_negatives_are_errors() {
    let (s, mass) = three();
    let mut neg = s.clone();
    neg.values[0] = -1e-12;
    for kind in [
        DescriptorKind::Hks(HksParams::default()),
        DescriptorKind::SiHks(SiHksParams::default()),
        DescriptorKind::Wks(WksParams::default()),
        DescriptorKind::Iwks(IwksParams::default()),
        DescriptorKind::Gps(GpsParams::default()),
        DescriptorKind::ShapeDna(ShapeDnaParams::default()),
    ] {
        assert_eq!(
            kind.compute(&neg, &ctx(&mass)).unwrap(),
            kind.compute(&s, &ctx(&mass)).unwrap(),
            "{}",
            kind.name()
        );
    }
    let mut bad = s.clone();
    bad.values[0] = -0.1;
    assert!(matches!(
        HksParams::default().compute(&bad, &ctx(&mass)),
        Err(DescriptorError::NegativeEigenvalue { index: 0, .. })
    ));
}

#[test]
fn two_eigenpairs_and_degenerate_spectra() {
    let (s, mass) = three();
    let k2 = Spectrum {
        values: s.values[..2].to_vec(),
        vectors: Mat::from_fn(3, 2, |i, j| s.vectors[(i, j)]),
    };
    // HKS: the range collapses to t = 4 ln10/2 for every sample.
    let d = HksParams::default().compute(&k2, &ctx(&mass)).unwrap();
    for j in 0..100 {
        assert_close(d[(0, j)], 0.25 + 0.5e-4, 1e-13, "hks k=2");
        assert_close(d[(1, j)], 0.25, 1e-13, "hks k=2 middle");
    }
    // SI-HKS: constant ln h, zero derivative, zero spectrum.
    let si = SiHksParams::default().compute(&k2, &ctx(&mass)).unwrap();
    assert!((0..3).all(|x| (0..15).all(|w| si[(x, w)].abs() < 1e-14)));
    // WKS / IWKS: no filter width.
    assert!(matches!(
        WksParams::default().compute(&k2, &ctx(&mass)),
        Err(DescriptorError::DegenerateRange {
            descriptor: "wks",
            ..
        })
    ));
    assert!(matches!(
        IwksParams::default().compute(&k2, &ctx(&mass)),
        Err(DescriptorError::DegenerateRange {
            descriptor: "iwks",
            ..
        })
    ));
    // Every eigenvalue zero.
    let zero = Spectrum {
        values: vec![0.0, 0.0],
        vectors: k2.vectors.clone(),
    };
    assert!(matches!(
        HksParams::default().compute(&zero, &ctx(&mass)),
        Err(DescriptorError::NoNonZeroEigenvalue { .. })
    ));
    // Shape and value checks.
    assert!(matches!(
        HksParams::default().compute(&s, &ctx(&mass[..2])),
        Err(DescriptorError::MassLength { rows: 3, mass: 2 })
    ));
    let mut nan = s.clone();
    nan.vectors[(1, 2)] = f64::NAN;
    assert!(matches!(
        WksParams::default().compute(&nan, &ctx(&mass)),
        Err(DescriptorError::NonFiniteEigenvector { row: 1, col: 2 })
    ));
    let short = Spectrum {
        values: vec![0.0, 2.0],
        vectors: s.vectors.clone(),
    };
    assert!(matches!(
        HksParams::default().compute(&short, &ctx(&mass)),
        Err(DescriptorError::SpectrumShape {
            values: 2,
            vectors: 3
        })
    ));
}

#[test]
fn unit_area_rescaling_matches_scaled_shape() {
    let (s, mass) = three();
    let (u, um) = rescale_to_unit_area(&s, &mass);
    assert_close(um.iter().sum::<f64>(), 1.0, 1e-15, "unit area");
    assert!(orthonormality_error(&u, &um) < 1e-14);
    assert_eq!(u.values, vec![0.0, 8.0, 20.0]);
    // Same as the β = 1/√A scaling helper.
    let (v, _) = scaled(&s, &mass, 0.5);
    for j in 0..3 {
        assert_close(u.values[j] + 1.0, v.values[j] + 1.0, 1e-15, "λ");
    }
}

// ------------------------------------------------ speed (not in CI)

/// 10 000 vertices × 300 eigenpairs × 100 samples. Run with
/// `cargo test --release --test descriptors -- --ignored --nocapture speed`.
#[test]
#[ignore]
fn speed_10k_vertices_300_eigenpairs() {
    let (n, k) = (10_000, 300);
    let mut rng = Rng::seed_from(1);
    let mass = vec![1.0 / n as f64; n];
    let vectors = Mat::from_fn(n, k, |_, _| rng.normal());
    let values: Vec<f64> = (0..k)
        .map(|i| 4.0 * PI * i as f64 + 1e-3 * i as f64)
        .collect();
    let s = Spectrum { values, vectors };
    for kind in [
        DescriptorKind::Hks(HksParams::default()),
        DescriptorKind::SiHks(SiHksParams::default()),
        DescriptorKind::Wks(WksParams::default()),
        DescriptorKind::Iwks(IwksParams::default()),
    ] {
        let _ = kind.compute(&s, &ctx(&mass)).unwrap();
        let reps = 5;
        let start = std::time::Instant::now();
        for _ in 0..reps {
            std::hint::black_box(kind.compute(&s, &ctx(&mass)).unwrap());
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / reps as f64;
        println!(
            "{:>6}: {ms:.1} ms per shape (10000 x 300 -> {})",
            kind.name(),
            kind.dims(&s.values)
        );
    }
}
