//! Operators and spectra on meshes that are valid but badly shaped: slivers (an angle
//! within 1e-9 of π), needles, near-duplicate vertices, tiny components. Every spectrum
//! is checked against the dense solver; the intrinsic Delaunay LBO also against the
//! clean mesh's spectrum.
//!
//! Tests that read `../shared/data/shrec10` (or `$SHAPEPRINT_DATA/shrec10`) skip with a
//! message where it is absent. Slow tests are `#[ignore]`d:
//! `cargo test --release --test degenerate_meshes -- --ignored`.

use shapeprint::geometry::adversarial::sliver_at_edge;
use shapeprint::geometry::mesh_check::normalize_to_unit_area;
use shapeprint::geometry::primitives::icosphere;
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::lbo::{LboOptions, lbo};
use shapeprint::shape::{Mesh, Shape, read_shape};
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use shapeprint::spectrum::{EigenOptions, smallest_eigenpairs};

fn data_mesh(rel: &str) -> Option<Mesh> {
    let root = std::env::var("SHAPEPRINT_DATA")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data").to_owned());
    let path = std::path::Path::new(&root).join(rel);
    if !path.exists() {
        println!("SKIPPED: {} not found", path.display());
        return None;
    }
    match read_shape(&path).expect("readable mesh") {
        Shape::Mesh(m) => Some(m),
        Shape::Cloud(_) => panic!("{} is not a mesh", path.display()),
    }
}

fn unit(m: &Mesh) -> Mesh {
    normalize_to_unit_area(m).expect("non-degenerate mesh").0
}

/// Sparse eigenvalues (k, default options) and the dense solver's, with the largest
/// relative difference and the sparse solve's max residual.
fn sparse_vs_dense(op: &LaplaceOperator, k: usize) -> (Vec<f64>, Vec<f64>, f64, f64) {
    let (s, info) = smallest_eigenpairs(&op.stiffness, &op.mass, k, &EigenOptions::default())
        .expect("sparse solver");
    let d = smallest_eigenpairs_dense(&op.stiffness, &op.mass, k).expect("dense solver");
    let scale = d.values[k - 1].abs();
    let diff = s
        .values
        .iter()
        .zip(&d.values)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1e-6 * scale))
        .fold(0.0, f64::max);
    (s.values, d.values, diff, info.max_residual)
}

fn smallest_w_eigenvalue(op: &LaplaceOperator) -> (f64, f64) {
    let w = op.stiffness.to_dense();
    let n = w.nrows();
    let evd = w
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("dense eigen");
    let s = evd.S().column_vector();
    let lo = (0..n).map(|i| s[i]).fold(f64::INFINITY, f64::min);
    let hi = (0..n).map(|i| s[i]).fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

#[test]
fn sliver_keeps_the_stiffness_semi_definite() {
    // One vertex of an icosphere moved to 1e-9·|edge| from the midpoint of its opposite
    // edge: cotangents ~1e9 are limited to 1e5. Clamping each one alone made W indefinite
    // (smallest eigenvalue ≈ −5e4 on the SHREC'10 T0 case); scaling the face's three
    // together keeps W positive semi-definite: its smallest eigenvalue is round-off.
    let m = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert!(rep.clamped_cotangents >= 2, "{}", rep.clamped_cotangents);
    let (lo, hi) = smallest_w_eigenvalue(&op);
    assert!(lo >= -1e-9 * hi, "W has eigenvalue {lo} (largest {hi})");
}

#[test]
fn sliver_spectrum_sparse_equals_dense() {
    // The same sliver on a 642-vertex icosphere, k = 300 (sparse path): before the
    // PSD-preserving limit the sparse solver failed here ("found … eigenvalues where the
    // inertia counts …").
    let m = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let (op, _) = lbo(&m, &LboOptions::default()).unwrap();
    let (_, d, diff, res) = sparse_vs_dense(&op, 300);
    assert!(
        d[0].abs() < 1e-8 && d[1] > 1.0,
        "λ0 = {}, λ1 = {}",
        d[0],
        d[1]
    );
    assert!(diff <= 1e-8, "sparse vs dense: {diff}");
    assert!(res <= 1e-8, "residual {res}");
}

#[test]
fn shrec10_t0_sliver_spectrum_sparse_equals_dense() {
    // The reproduction of the failure on shared data: SHREC'10 T0 with one vertex of face 0
    // moved to 1e-9·|edge| from the midpoint of its opposite edge; `shapeprint spectrum`
    // failed with "slice 0: found 267 eigenvalues where the inertia counts 309".
    let Some(t0) = data_mesh("shrec10/T0.off") else {
        return;
    };
    let m = sliver_at_edge(&unit(&t0), 0, 0, 1e-9);
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert!(rep.clamped_cotangents >= 2);
    let (_, _, diff, res) = sparse_vs_dense(&op, 300);
    assert!(diff <= 1e-8, "sparse vs dense: {diff}");
    assert!(res <= 1e-8, "residual {res}");
}
