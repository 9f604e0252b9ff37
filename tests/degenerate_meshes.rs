//! Operators and spectra on meshes that are valid but badly shaped: slivers (an angle
//! within 1e-9 of π), needles, near-duplicate vertices, tiny components. Every spectrum
//! is checked against the dense solver; the intrinsic Delaunay LBO also against the
//! clean mesh's spectrum.
//!
//! Tests that read `../shared/data/shrec10` (or `$SHAPEPRINT_DATA/shrec10`) skip with a
//! message where it is absent. Slow tests are `#[ignore]`d:
//! `cargo test --release --test degenerate_meshes -- --ignored`.

use shapeprint::geometry::adversarial::{adversarial_set, bowl_with_peaks, sliver_at_edge};
use shapeprint::geometry::mesh_check::normalize_to_unit_area;
use shapeprint::geometry::primitives::icosphere;
use shapeprint::geometry::vec3::{cross, distance, norm, sub};
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::klbo::{KlboOptions, klbo};
use shapeprint::operator::lbo::{LboOptions, MassKind, lbo};
use shapeprint::operator::tufted::tufted;
use shapeprint::shape::{Mesh, Shape, read_shape};
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use shapeprint::spectrum::{EigenOptions, max_residual, smallest_eigenpairs};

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
    println!(
        "n = {}, k = {k}: {:?}, fallback {:?}",
        op.mass.len(),
        info.method,
        info.fallback
    );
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

fn intrinsic(mass: MassKind) -> LboOptions {
    LboOptions {
        intrinsic_delaunay: true,
        mass,
        ..LboOptions::default()
    }
}

/// Largest relative difference of eigenvalues 1..k (λ₀ = 0 skipped).
fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .skip(1)
        .map(|(x, y)| (x - y).abs() / y.abs())
        .fold(0.0, f64::max)
}

#[test]
fn intrinsic_delaunay_weights_are_non_negative_on_a_sliver() {
    // After the flips every edge weight (cot α + cot β)/2 is ≥ 0: W's off-diagonal
    // entries are ≤ 0 (to round-off), while the mesh's own cotangent W has positive ones.
    let m = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let (ext, ext_rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert!(ext_rep.negative_weight_edges >= 1);
    let (op, rep) = lbo(&m, &intrinsic(MassKind::MixedVoronoi)).unwrap();
    let ir = rep.intrinsic.clone().expect("intrinsic report");
    assert!(ir.flips >= 1, "{ir:?}");
    assert_eq!(ir.non_delaunay_edges, 0, "{ir:?}");
    assert!(
        ir.mollify_epsilon > 0.0,
        "the sliver needs mollification: {ir:?}"
    );
    let w = op.stiffness.to_dense();
    let scale = (0..w.nrows()).map(|i| w[(i, i)]).fold(0.0, f64::max);
    for j in 0..w.ncols() {
        for i in 0..w.nrows() {
            assert!(
                i == j || w[(i, j)] <= 1e-12 * scale,
                "W({i},{j}) = {}",
                w[(i, j)]
            );
        }
    }
    // Same surface area (the mass sums to it) up to the mollification.
    let total: f64 = op.mass.iter().sum();
    assert!((total - 1.0).abs() < 1e-3, "{total}");
    let _ = ext;
}

#[test]
fn intrinsic_delaunay_on_a_delaunay_mesh_is_the_cotangent_lbo() {
    // An icosphere is already Delaunay: no flip, no mollification, the same W and mass.
    let m = unit(&icosphere(3, 1.0).unwrap());
    let (a, _) = lbo(&m, &LboOptions::default()).unwrap();
    let (b, rep) = lbo(&m, &intrinsic(MassKind::MixedVoronoi)).unwrap();
    let ir = rep.intrinsic.unwrap();
    assert_eq!((ir.flips, ir.mollify_epsilon), (0, 0.0));
    let (wa, wb) = (a.stiffness.to_dense(), b.stiffness.to_dense());
    let mut d = 0.0f64;
    for j in 0..wa.ncols() {
        for i in 0..wa.nrows() {
            d = d.max((wa[(i, j)] - wb[(i, j)]).abs());
        }
    }
    assert!(d < 1e-11, "max |ΔW| = {d}");
    let dm = a
        .mass
        .iter()
        .zip(&b.mass)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(dm < 1e-15, "max |ΔM| = {dm}");
}

#[test]
fn shrec10_t0_intrinsic_sliver_within_one_percent_of_clean() {
    // T0 with the sliver: the intrinsic Delaunay LBO's 300 eigenvalues are within 1 % of the
    // clean mesh's (robust-laplacian's intrinsic Laplacian: 0.7 %), and the sparse solver
    // agrees with the dense one.
    let Some(t0) = data_mesh("shrec10/T0.off") else {
        return;
    };
    let clean = unit(&t0);
    let m = sliver_at_edge(&clean, 0, 0, 1e-9);
    let k = 300;
    for mass in [MassKind::MixedVoronoi, MassKind::Barycentric] {
        let (op, _) = lbo(&m, &intrinsic(mass)).unwrap();
        let (s, d, diff, res) = sparse_vs_dense(&op, k);
        assert!(diff <= 1e-8, "{mass:?}: sparse vs dense {diff}");
        assert!(res <= 1e-8, "{mass:?}: residual {res}");
        let (clean_id, _) = lbo(&clean, &intrinsic(mass)).unwrap();
        let c = smallest_eigenpairs_dense(&clean_id.stiffness, &clean_id.mass, k).unwrap();
        let rel = max_rel(&s, &c.values);
        println!("{mass:?}: intrinsic sliver vs intrinsic clean: max rel {rel:.3e}");
        assert!(rel <= 0.01, "{mass:?}: {rel}");
        let _ = d;
    }
}

/// Run `tests/dev/robust_laplacian_check.py` on `mesh` and our operator `op` (barycentric
/// mass). Returns false (with a message) where python3 or robust-laplacian is missing.
fn robust_laplacian_agrees(mesh: &Mesh, op: &LaplaceOperator, mollify: f64, tag: &str) -> bool {
    let dir = tempfile::tempdir().unwrap();
    let off = dir.path().join(format!("{tag}.off"));
    std::fs::write(&off, shapeprint::shape::off::write_mesh_off(mesh)).unwrap();
    let mut w = String::new();
    for e in op.stiffness.as_ref().triplet_iter() {
        w.push_str(&format!("{} {} {:.17e}\n", e.row, e.col, e.val));
    }
    let wp = dir.path().join("W.txt");
    std::fs::write(&wp, w).unwrap();
    let mp = dir.path().join("mass.txt");
    let m: String = op.mass.iter().map(|x| format!("{x:.17e}\n")).collect();
    std::fs::write(&mp, m).unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/dev/robust_laplacian_check.py"
    );
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(&off)
        .arg(&wp)
        .arg(&mp)
        .arg(mollify.to_string())
        .output();
    let Ok(out) = out else {
        println!("SKIPPED: python3 not found");
        return true;
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("No module named") {
        println!("SKIPPED: {stderr}");
        return true;
    }
    println!("{tag}: {}{stderr}", String::from_utf8_lossy(&out.stdout));
    out.status.success()
}

#[test]
#[ignore = "development check against robust-laplacian (pip install robust-laplacian)"]
fn intrinsic_delaunay_matches_robust_laplacian() {
    let opts = intrinsic(MassKind::Barycentric);
    let sphere = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let mut cases = vec![("icosphere-sliver", sphere)];
    if let Some(t0) = data_mesh("shrec10/T0.off") {
        let clean = unit(&t0);
        cases.push(("t0-sliver", sliver_at_edge(&clean, 0, 0, 1e-9)));
        cases.push(("t0", clean));
    }
    for (tag, m) in &cases {
        let (op, _) = lbo(m, &opts).unwrap();
        assert!(
            robust_laplacian_agrees(m, &op, opts.mollify_factor, tag),
            "{tag}"
        );
    }
}

#[test]
fn klbo_with_most_weights_at_epsilon_matches_the_dense_solver() {
    // A 1,600-vertex open bowl whose mean curvature is negative except on three narrow
    // peaks: C = max(ε, H) is ε on all but a few dozen vertices, so λ_300 lies among the
    // eigenvalues of the ε-weighted vertices, ~1e8 above the others. The uniform slicing
    // used to stop here ("found … eigenvalues where the inertia counts …"; on benchmark
    // meshes a zero pivot at σ ≈ 1e13); the solver must still return the 300 pairs the
    // dense solver finds.
    let m = unit(&bowl_with_peaks(40, 3, 1));
    let kl = klbo(&m, &KlboOptions::default()).unwrap();
    let op = &kl.operator;
    let floor = KlboOptions::default().min_weight;
    let weighted = kl.weight.iter().filter(|&&c| c > 2.0 * floor).count();
    assert!(weighted < 300, "{weighted} vertices with C above the floor");
    assert!(kl.report.floored_vertices > 1000, "{:?}", kl.report);
    let k = 300;
    let (s, info) =
        smallest_eigenpairs(&op.stiffness, &op.mass, k, &EigenOptions::default()).unwrap();
    let d = smallest_eigenpairs_dense(&op.stiffness, &op.mass, k).unwrap();
    let diff = s
        .values
        .iter()
        .zip(&d.values)
        .map(|(a, b)| (a - b).abs() / b.abs().max(d.values[1]))
        .fold(0.0, f64::max);
    println!(
        "KLBO bowl: {weighted} weighted vertices, λ_300 = {:.3e}, method {:?}, fallback {:?}, sparse vs dense {diff:.2e}",
        d.values[k - 1],
        info.method,
        info.fallback
    );
    let first_bad = s
        .values
        .iter()
        .zip(&d.values)
        .position(|(a, b)| (a - b).abs() > 1e-8 * b.abs().max(d.values[1]));
    if let Some(i) = first_bad {
        let lo = i.saturating_sub(3);
        println!(
            "first difference at {i}: sparse {:?} dense {:?}",
            &s.values[lo..(i + 4).min(k)],
            &d.values[lo..(i + 4).min(k)]
        );
        let dr = shapeprint::spectrum::residuals(&op.stiffness, &op.mass, &d, 1e-3);
        println!(
            "dense residual max {:e}, sparse info max {:e}",
            dr.iter().fold(0.0f64, |a, &b| a.max(b)),
            info.max_residual
        );
        println!(
            "slices {:?}",
            info.slices
                .iter()
                .map(|x| (x.lower, x.upper, x.expected, x.found))
                .collect::<Vec<_>>()
        );
    }
    assert!(diff <= 1e-8, "sparse vs dense {diff}");
}

#[test]
fn klbo_without_the_weight_floor_is_refused_not_returned_inaccurate() {
    // The thesis's C = max(ε, H) alone (min_weight = 0) on the same bowl: masses span
    // ~1e10 and no path reaches a residual of 1e-6 (the dense solver's was 10, the decade
    // slicing's 1.5e-2): the solver must say so instead of returning those pairs.
    let m = unit(&bowl_with_peaks(40, 3, 1));
    let opts = KlboOptions {
        min_weight: 0.0,
        ..KlboOptions::default()
    };
    let op = klbo(&m, &opts).unwrap().operator;
    match smallest_eigenpairs(&op.stiffness, &op.mass, 300, &EigenOptions::default()) {
        Err(e) => {
            let msg = e.to_string();
            println!("{msg}");
            assert!(msg.contains("ill-conditioned"), "{msg}");
        }
        Ok((_, info)) => assert!(info.max_residual <= 1e-6, "{info:?}"),
    }
}

/// `mesh` with a fin: an extra triangle on the edge of face 0 opposite its corner 0,
/// sticking out along the face normal (that edge becomes non-manifold, three faces).
fn with_fin(mesh: &Mesh) -> Mesh {
    let f = mesh.faces[0];
    let (p, q, r) = (
        mesh.vertices[f[0]],
        mesh.vertices[f[1]],
        mesh.vertices[f[2]],
    );
    let nrm = cross(sub(q, p), sub(r, p));
    let len = norm(nrm);
    let edge = distance(r, q);
    let tip = [
        0.5 * (q[0] + r[0]) + edge * nrm[0] / len,
        0.5 * (q[1] + r[1]) + edge * nrm[1] / len,
        0.5 * (q[2] + r[2]) + edge * nrm[2] / len,
    ];
    let mut out = mesh.clone();
    out.vertices.push(tip);
    out.faces.push([f[1], f[2], out.vertices.len() - 1]);
    out
}

#[test]
fn tufted_laplacian_on_closed_and_non_manifold_meshes() {
    // Closed manifold: the tufted Laplacian is the intrinsic Delaunay LBO with the
    // barycentric mass (the cover is two copies of the surface).
    let m = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let (t, trep) = tufted(&m, &LboOptions::default()).unwrap();
    let (i, _) = lbo(&m, &intrinsic(MassKind::Barycentric)).unwrap();
    let (wt, wi) = (t.stiffness.to_dense(), i.stiffness.to_dense());
    let mut d = 0.0f64;
    for c in 0..wt.ncols() {
        for r in 0..wt.nrows() {
            d = d.max((wt[(r, c)] - wi[(r, c)]).abs());
        }
    }
    assert!(d < 1e-9, "max |ΔW| = {d}");
    assert!(trep.intrinsic.unwrap().flips >= 2);
    // A fin makes an edge non-manifold: W stays symmetric with zero row sums and
    // non-negative weights, the mass sums to the area, and the spectrum matches the
    // dense solver's.
    let fin = with_fin(&m);
    let (op, rep) = tufted(&fin, &LboOptions::default()).unwrap();
    assert_eq!(rep.non_manifold_edges, 1);
    let w = op.stiffness.to_dense();
    let n = w.nrows();
    for r in 0..n {
        let s: f64 = (0..n).map(|c| w[(r, c)]).sum();
        assert!(s.abs() <= 1e-9 * w[(r, r)], "row {r} sums to {s}");
        for c in 0..n {
            assert!(
                r == c || w[(r, c)] <= 1e-12 * w[(r, r)],
                "W({r},{c}) = {}",
                w[(r, c)]
            );
            assert!((w[(r, c)] - w[(c, r)]).abs() <= 1e-14 * w[(r, r)]);
        }
    }
    let area = shapeprint::geometry::mesh_check::surface_area(&fin).unwrap();
    let total: f64 = op.mass.iter().sum();
    assert!((total - area).abs() < 1e-3 * area, "{total} vs {area}");
    let (_, _, diff, res) = sparse_vs_dense(&op, 200);
    assert!(diff <= 1e-8 && res <= 1e-8, "{diff} {res}");
}

#[test]
#[ignore = "development check against robust-laplacian (pip install robust-laplacian)"]
fn tufted_laplacian_matches_robust_laplacian() {
    let opts = LboOptions::default();
    let sphere = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let mut cases = vec![
        ("bowl", unit(&bowl_with_peaks(30, 3, 1))),
        ("icosphere-fin", with_fin(&sphere)),
    ];
    if let Some(t0) = data_mesh("shrec10/T0.off") {
        cases.push(("t0-fin", with_fin(&unit(&t0))));
    }
    for (tag, m) in &cases {
        let (op, _) = tufted(m, &opts).unwrap();
        assert!(
            robust_laplacian_agrees(m, &op, opts.mollify_factor, tag),
            "{tag}"
        );
    }
}

/// One spectrum of the adversarial runs: Ok((method, max residual, (agreement with the
/// dense solver, the dense solver's own max residual) if checked)) or the error.
type Outcome = Result<(String, f64, Option<(f64, f64)>), String>;

/// LBO, KLBO and tufted spectra (k pairs) of each mesh (scaled to unit area, as the
/// pipeline does); where n ≤ `dense_up_to` also compared with the dense solver. Prints one
/// line per spectrum and returns the failures: an error (the solver also refuses its own
/// results where a pair's relative residual exceeds 1e-6 and its backward error 1e-10),
/// or a relative eigenvalue difference above 1e-5 from a dense solution whose residuals
/// are ≤ 1e-8 (the dense solver is less accurate than the sparse one on badly scaled
/// masses).
fn adversarial_run(meshes: &[(String, Mesh)], k: usize, dense_up_to: usize) -> Vec<String> {
    let mut failures = Vec::new();
    for (name, mesh) in meshes {
        let m = unit(mesh);
        let ops: Vec<(&str, Result<LaplaceOperator, String>)> = vec![
            (
                "lbo",
                lbo(&m, &LboOptions::default())
                    .map(|x| x.0)
                    .map_err(|e| e.to_string()),
            ),
            (
                "klbo",
                klbo(&m, &KlboOptions::default())
                    .map(|x| x.operator)
                    .map_err(|e| e.to_string()),
            ),
            (
                "tufted",
                tufted(&m, &LboOptions::default())
                    .map(|x| x.0)
                    .map_err(|e| e.to_string()),
            ),
        ];
        for (op_name, op) in ops {
            let t = std::time::Instant::now();
            let outcome: Outcome = op.and_then(|op| {
                let (s, info) =
                    smallest_eigenpairs(&op.stiffness, &op.mass, k, &EigenOptions::default())
                        .map_err(|e| e.to_string())?;
                let agree = (op.mass.len() <= dense_up_to)
                    .then(|| smallest_eigenpairs_dense(&op.stiffness, &op.mass, k))
                    .transpose()
                    .map_err(|e| format!("dense: {e}"))?
                    .map(|d| {
                        let floor = d.values[k - 1].abs() * 1e-6;
                        let diff = s
                            .values
                            .iter()
                            .zip(&d.values)
                            .map(|(a, b)| (a - b).abs() / b.abs().max(floor))
                            .fold(0.0, f64::max);
                        (
                            diff,
                            max_residual(&op.stiffness, &op.mass, &d, info.residual_floor),
                        )
                    });
                Ok((format!("{:?}", info.method), info.max_residual, agree))
            });
            let secs = t.elapsed().as_secs_f64();
            let line = format!("{name} {op_name}: {outcome:?} in {secs:.2} s");
            println!("{line}");
            match outcome {
                Ok((_, _, agree)) if agree.is_none_or(|(a, dres)| a <= 1e-5 || dres > 1e-8) => {}
                _ => failures.push(line),
            }
        }
    }
    failures
}

#[test]
fn adversarial_meshes_small_set() {
    // One mesh of each kind at 1,000–1,500 vertices, k = 300, every spectrum compared
    // with the dense solver.
    let meshes = adversarial_set(6, 1000, 1500, 7);
    let failures = adversarial_run(&meshes, 300, 1600);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
#[ignore = "50 meshes of 1K–30K vertices, minutes in release: cargo test --release --test degenerate_meshes -- --ignored adversarial_meshes_full_set --nocapture"]
fn adversarial_meshes_full_set() {
    let meshes = adversarial_set(50, 1000, 30000, 2026);
    let failures = adversarial_run(&meshes, 300, 2500);
    assert!(
        failures.is_empty(),
        "{} failed: {failures:#?}",
        failures.len()
    );
}

#[test]
fn asymmetric_pencil_is_refused_saying_so() {
    use faer::sparse::{SparseColMat, Triplet};
    // W(0,1) = −1 but W(1,0) = −2: not symmetric.
    let n = 700;
    let mut t = Vec::new();
    for i in 0..n {
        t.push(Triplet::new(i, i, 2.0));
        if i + 1 < n {
            t.push(Triplet::new(i, i + 1, if i == 0 { -1.0 } else { -0.5 }));
            t.push(Triplet::new(i + 1, i, if i == 0 { -2.0 } else { -0.5 }));
        }
    }
    let w = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t).unwrap();
    let mass = vec![1.0; n];
    let e = smallest_eigenpairs(&w, &mass, 10, &EigenOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            shapeprint::spectrum::EigenError::NotSymmetric { row: 0, col: 1, .. }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("not symmetric"), "{e}");
}

#[test]
fn cluster_of_more_than_half_k_near_equal_eigenvalues() {
    // 200 regular tetrahedra, copy i scaled by 1 + 1e-7·i: λ = 0 two hundred times, then
    // 600 eigenvalues within 4e-5 of each other (each tetrahedron's triple one, shifted by
    // its scale). At k = 300 the solver must return the 200 zeros and 100 of the cluster,
    // as the dense solver does.
    let tet = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    let mut m = Mesh::default();
    for i in 0..200 {
        let s = 1.0 + 1e-7 * i as f64;
        let o = m.vertices.len();
        let c = [3.0 * i as f64, 0.0, 0.0];
        m.vertices.extend(
            tet.iter()
                .map(|p| [c[0] + s * p[0], c[1] + s * p[1], c[2] + s * p[2]]),
        );
        m.faces.extend(
            [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
                .iter()
                .map(|f| [f[0] + o, f[1] + o, f[2] + o]),
        );
    }
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.components, 200);
    let k = 300;
    let (s, d, diff, res) = sparse_vs_dense(&op, k);
    assert!(
        d[199].abs() < 1e-9 * d[200] && d[200] > 0.0,
        "{} {}",
        d[199],
        d[200]
    );
    assert!((d[299] - d[200]) / d[200] < 1e-4, "{} {}", d[200], d[299]);
    assert!(s[199].abs() < 1e-9 * d[200], "sparse λ199 = {}", s[199]);
    assert!(diff <= 1e-8, "sparse vs dense {diff}");
    assert!(res <= 1e-8, "residual {res}");
}

#[test]
fn klbo_on_the_intrinsic_delaunay_triangulation() {
    // The KLBO's W and A follow `lbo.intrinsic_delaunay`: on the sliver icosphere its W has
    // no positive off-diagonal entry, and the spectrum matches the dense solver's.
    let m = sliver_at_edge(&unit(&icosphere(3, 1.0).unwrap()), 0, 0, 1e-9);
    let opts = KlboOptions {
        lbo: intrinsic(MassKind::MixedVoronoi),
        ..KlboOptions::default()
    };
    let kl = klbo(&m, &opts).unwrap();
    assert!(
        kl.report
            .lbo
            .intrinsic
            .as_ref()
            .is_some_and(|i| i.flips >= 1)
    );
    assert_eq!(kl.report.lbo.negative_weight_edges, 0);
    let (_, _, diff, res) = sparse_vs_dense(&kl.operator, 300);
    assert!(diff <= 1e-8 && res <= 1e-8, "{diff} {res}");
}
