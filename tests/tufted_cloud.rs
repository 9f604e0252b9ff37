//! The point-cloud tufted Laplacian (`operator::tufted_cloud`): closed-form checks on a
//! planar grid and a sampled sphere, determinism, degenerate clouds, and (ignored) the
//! development check against robust-laplacian's `point_cloud_laplacian`:
//! `cargo test --release --test tufted_cloud -- --ignored --nocapture`.

use shapeprint::geometry::adversarial::{ADVERSARIAL_CLOUD_KINDS, adversarial_cloud};
use shapeprint::geometry::primitives::{icosphere, torus};
use shapeprint::geometry::sampling::{SamplingParams, poisson_disk_sample};
use shapeprint::geometry::star_sweep::NormalRule;
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::tufted_cloud::{TuftedCloudParams, tufted_cloud};
use shapeprint::shape::{Mesh, Shape, read_shape};
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use shapeprint::spectrum::{EigenOptions, smallest_eigenpairs};

fn sample(mesh: &Mesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let params = SamplingParams {
        points: n,
        seed,
        ..SamplingParams::default()
    };
    poisson_disk_sample(mesh, &params).unwrap().points
}

/// `n` Poisson-disk points on the unit sphere.
fn sphere(n: usize, seed: u64) -> Vec<[f64; 3]> {
    sample(&icosphere(4, 1.0).unwrap(), n, seed)
        .iter()
        .map(|p| {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            [p[0] / r, p[1] / r, p[2] / r]
        })
        .collect()
}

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
        Shape::Cloud(_) => None,
    }
}

/// Run `tests/dev/robust_laplacian_cloud_check.py` on `points` and our operator. Returns
/// false (with a message) where python3 or robust-laplacian is missing.
fn robust_laplacian_agrees(points: &[[f64; 3]], op: &LaplaceOperator, tag: &str) -> bool {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let pts: String = points
        .iter()
        .map(|p| format!("{:.17e} {:.17e} {:.17e}\n", p[0], p[1], p[2]))
        .collect();
    let pp = write("points.txt", pts);
    let w: String = op
        .stiffness
        .as_ref()
        .triplet_iter()
        .map(|e| format!("{} {} {:.17e}\n", e.row, e.col, e.val))
        .collect();
    let wp = write("W.txt", w);
    let mp = write(
        "mass.txt",
        op.mass.iter().map(|x| format!("{x:.17e}\n")).collect(),
    );
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/dev/robust_laplacian_cloud_check.py"
    );
    let p = TuftedCloudParams::default();
    let out = std::process::Command::new("python3")
        .arg(script)
        .args([&pp, &wp, &mp])
        .arg(p.mollify_factor.to_string())
        .arg(p.n_neighbors.to_string())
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
#[ignore = "development check against robust-laplacian (pip install robust-laplacian scipy)"]
fn tufted_cloud_matches_robust_laplacian() {
    let mut clouds = vec![
        ("sphere 1000".to_owned(), sphere(1000, 1)),
        ("sphere 5000".to_owned(), sphere(5000, 2)),
        (
            "torus 3000".to_owned(),
            sample(&torus(1.0, 0.3, 120, 40).unwrap(), 3000, 3),
        ),
    ];
    if let Some(m) = data_mesh("shrec10/T0.off") {
        clouds.push(("SHREC'10 T0, 3000 samples".to_owned(), sample(&m, 3000, 4)));
    }
    if let Some(m) = data_mesh("faust-5k/vtx_5k/tr_reg_000.off") {
        clouds.push(("FAUST tr_reg_000 vertices".to_owned(), m.vertices.clone()));
    }
    // With robust-laplacian's normals the operators must agree to rounding; with the
    // default (translation-invariant) normals the differences are printed only.
    let exact = TuftedCloudParams {
        normal: NormalRule::RobustLaplacian,
        ..TuftedCloudParams::default()
    };
    let mut ok = true;
    for (tag, pts) in &clouds {
        let (op, rep) = tufted_cloud(pts, &exact).unwrap();
        println!(
            "{tag}: {} triangles, {} flips, {} unreferenced",
            rep.triangles,
            rep.intrinsic.flips,
            rep.unreferenced.len()
        );
        ok &= robust_laplacian_agrees(pts, &op, &format!("{tag} (normal = robust-laplacian)"));
        let (op, _) = tufted_cloud(pts, &TuftedCloudParams::default()).unwrap();
        robust_laplacian_agrees(pts, &op, &format!("{tag} (normal = centroid)"));
    }
    assert!(ok, "see the differences above");
}

/// Dense W (test sizes only).
fn dense(op: &LaplaceOperator) -> Vec<Vec<f64>> {
    let n = op.mass.len();
    let mut w = vec![vec![0.0; n]; n];
    for e in op.stiffness.as_ref().triplet_iter() {
        w[e.row][e.col] += *e.val;
    }
    w
}

/// Symmetric, zero row sums (but for the `isolated` rows, diagonal alone), non-positive
/// off-diagonal (a diagonally dominant M-matrix, hence PSD), positive mass, one row per
/// point (all up to rounding: the two triangles of W are summed separately, and an edge
/// of a co-circular quadrilateral has weight 0 ± rounding).
fn assert_valid(op: &LaplaceOperator, n: usize, isolated: &[usize]) {
    assert_eq!(op.mass.len(), n);
    assert_eq!(op.stiffness.nrows(), n);
    assert!(op.mass.iter().all(|m| m.is_finite() && *m > 0.0));
    let w = dense(op);
    let scale = w.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..n {
        for j in 0..n {
            let d = (w[i][j] - w[j][i]).abs();
            assert!(d <= 1e-14 * scale, "W not symmetric at ({i}, {j}): {d}");
            let x = w[i][j];
            assert!(
                i == j || x <= 1e-12 * scale,
                "off-diagonal ({i}, {j}) = {x}"
            );
        }
        let sum: f64 = w[i].iter().sum();
        if isolated.contains(&i) {
            assert!(sum > 0.0 && sum == w[i][i], "isolated row {i}");
        } else {
            assert!(sum.abs() <= 1e-12 * scale, "row {i} sums to {sum}");
        }
    }
}

fn grid(m: usize, jitter: f64) -> Vec<[f64; 3]> {
    let mut rng = shapeprint::rng::Rng::seed_from(11);
    let mut pts = Vec::new();
    for a in 0..m {
        for b in 0..m {
            let (dx, dy) = (
                jitter * (rng.uniform() - 0.5),
                jitter * (rng.uniform() - 0.5),
            );
            pts.push([a as f64 + dx, b as f64 + dy, 0.0]);
        }
    }
    pts
}

/// max over points at least `margin` from the grid's edge of |(W f)_i| / (max |W| · max |f|).
fn interior_residual(
    pts: &[[f64; 3]],
    op: &LaplaceOperator,
    f: &[f64],
    m: usize,
    margin: f64,
) -> f64 {
    let w = dense(op);
    let scale = w.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
    let fmax = f.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let hi = (m - 1) as f64 - margin;
    (0..pts.len())
        .filter(|&i| pts[i][..2].iter().all(|&c| c >= margin && c <= hi))
        .map(|i| (0..pts.len()).map(|j| w[i][j] * f[j]).sum::<f64>().abs())
        .fold(0.0, f64::max)
        / (scale * fmax)
}

/// On a regular planar grid (co-circular everywhere: the symbolic tie-break makes the
/// stars agree) W annihilates constants everywhere and linear functions at interior
/// points to rounding. On a jittered grid linear precision holds only approximately: the
/// tufted cover stacks the three copies of each triangle, and where a triangle is obtuse
/// the fold between two copies is flipped, which breaks the planar layout (measured 3e-3
/// of max|W|·max|f|).
#[test]
fn planar_grid_annihilates_constants_and_linear_functions_inside() {
    for (jitter, linear_tol) in [(0.0, 1e-13), (0.3, 1e-2)] {
        let m = 16;
        let pts = grid(m, jitter);
        let (op, rep) = tufted_cloud(&pts, &TuftedCloudParams::default()).unwrap();
        assert!(rep.unreferenced.is_empty());
        assert_valid(&op, pts.len(), &[]);
        let ones = vec![1.0; pts.len()];
        assert!(interior_residual(&pts, &op, &ones, m, 0.0) < 1e-14);
        for axis in 0..2 {
            let f: Vec<f64> = pts.iter().map(|p| p[axis] + 0.5).collect();
            let r = interior_residual(&pts, &op, &f, m, 4.0);
            println!("jitter {jitter}, axis {axis}: interior residual {r:.2e}");
            assert!(r < linear_tol, "jitter {jitter}: linear residual {r}");
        }
        // The total mass is the plane's area (about the convex hull's: three stars cover
        // every triangle; robust-laplacian's fans over co-circular points give 4/3 of it).
        let area: f64 = op.mass.iter().sum();
        let hull = ((m - 1) * (m - 1)) as f64;
        println!("jitter {jitter}: total mass {area} (hull about {hull})");
        assert!((area / hull - 1.0).abs() < 0.02, "{area} vs {hull}");
    }
}

#[test]
fn unit_sphere_eigenvalues_approach_l_times_l_plus_one() {
    let pts = sphere(2000, 7);
    let (op, _) = tufted_cloud(&pts, &TuftedCloudParams::default()).unwrap();
    assert_valid(&op, pts.len(), &[]);
    let d = smallest_eigenpairs_dense(&op.stiffness, &op.mass, 16).unwrap();
    let want = [
        0.0, 2.0, 2.0, 2.0, 6.0, 6.0, 6.0, 6.0, 6.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0,
    ];
    println!("{:?}", d.values);
    assert!(d.values[0].abs() < 1e-10);
    for (l, w) in d.values.iter().zip(want).skip(1) {
        // Within 3%: a missing or doubled 1/3 (factor 3) or the cover's ½ (factor 2) fails.
        assert!((l / w - 1.0).abs() < 0.03, "{:?}", d.values);
    }
    // The total mass is the sphere's area 4π.
    let area: f64 = op.mass.iter().sum();
    assert!(
        (area / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01,
        "{area}"
    );
}

/// Bit patterns of W (column-major values with their row indices) and of the mass.
fn bits(op: &LaplaceOperator) -> (Vec<(usize, usize, u64)>, Vec<u64>) {
    let w = op
        .stiffness
        .as_ref()
        .triplet_iter()
        .map(|e| (e.row, e.col, e.val.to_bits()))
        .collect();
    (w, op.mass.iter().map(|m| m.to_bits()).collect())
}

/// Every adversarial cloud: a valid operator with one row per point, a sparse spectrum
/// (k = 10) without error, the same bits twice and on one thread as on all of them.
#[test]
fn degenerate_clouds_give_deterministic_spectra() {
    let p = TuftedCloudParams::default();
    for index in 0..ADVERSARIAL_CLOUD_KINDS.len() {
        let (name, pts) = adversarial_cloud(index, 600, 2026);
        let (op, rep) = tufted_cloud(&pts, &p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_valid(&op, pts.len(), &rep.unreferenced);
        let (again, _) = tufted_cloud(&pts, &p).unwrap();
        assert_eq!(bits(&op), bits(&again), "{name}: not deterministic");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (one, _) = pool.install(|| tufted_cloud(&pts, &p)).unwrap();
        assert_eq!(bits(&op), bits(&one), "{name}: depends on the thread count");
        let k = 10;
        let (s, info) = smallest_eigenpairs(&op.stiffness, &op.mass, k, &EigenOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        println!(
            "{name}: {} distinct, {} unreferenced, cap {:.3e}, λ = {:.4e}…{:.4e}, residual {:.1e}",
            rep.distinct_points,
            rep.unreferenced.len(),
            rep.spectrum_cap,
            s.values[0],
            s.values[k - 1],
            info.max_residual
        );
        assert!(
            s.values[0].abs() <= 1e-8 * s.values[k - 1].abs().max(1.0),
            "{name}"
        );
        assert!(
            s.values.iter().all(|v| v.is_finite() && *v >= -1e-8),
            "{name}"
        );
    }
}

/// Exact duplicates leave the spectrum of the distinct points (the copies' differences sit
/// at the top, at `spectrum_cap`), and a segment of collinear points gets isolated rows.
#[test]
fn duplicates_keep_the_distinct_spectrum_and_collinear_points_are_isolated() {
    let pts = sphere(600, 3);
    let mut dup = pts.clone();
    dup.extend_from_slice(&pts[..100]);
    dup.extend_from_slice(&pts[..10]);
    let p = TuftedCloudParams::default();
    let (a, _) = tufted_cloud(&pts, &p).unwrap();
    let (b, rep) = tufted_cloud(&dup, &p).unwrap();
    assert_eq!((rep.points, rep.distinct_points), (710, 600));
    let k = 20;
    let ea = smallest_eigenpairs_dense(&a.stiffness, &a.mass, k)
        .unwrap()
        .values;
    let eb = smallest_eigenpairs_dense(&b.stiffness, &b.mass, k)
        .unwrap()
        .values;
    for (x, y) in ea.iter().zip(&eb).skip(1) {
        assert!((x / y - 1.0).abs() < 1e-9, "{ea:?} vs {eb:?}");
    }
    let total = |op: &LaplaceOperator| op.mass.iter().sum::<f64>();
    assert!((total(&a) / total(&b) - 1.0).abs() < 1e-12);

    let (name, seg) = adversarial_cloud(3, 400, 1);
    let (op, rep) = tufted_cloud(&seg, &p).unwrap();
    assert!(!rep.unreferenced.is_empty(), "{name}");
    for &i in &rep.unreferenced {
        // An isolated row: only the diagonal, at the cap.
        let w = dense(&op);
        assert!(w[i].iter().enumerate().all(|(j, x)| j == i || *x == 0.0));
        assert!((w[i][i] / op.mass[i] / rep.spectrum_cap - 1.0).abs() < 1e-12);
    }
}

#[test]
fn operator_stage_and_cli_build_the_tufted_laplacian_of_a_cloud() {
    use shapeprint::experiment::retrieval::operator::{
        Operator, OperatorKind, OperatorParams, build_on_points,
    };
    use shapeprint::experiment::stage::Stage;
    let params = |t: &str| toml::from_str::<OperatorParams>(t).unwrap();
    // Defaults write no new key (the mesh tufted Laplacian's cache key is unchanged).
    let p = params("kind = \"tufted\"\n");
    assert!(p.kind.accepts_clouds() && !p.kind.on_points());
    let json = serde_json::to_value(&p).unwrap();
    assert!(json.get("tufted").is_none() && json.get("curvature").is_none());
    assert_eq!(p.tufted_cloud_params(), TuftedCloudParams::default());
    let p = params(
        "kind = \"tufted\"\ntufted = { n_neighbors = 20, normal = \"robust-laplacian\" }\nlbo = { mollify_factor = 1e-6 }\n",
    );
    assert_eq!(p.tufted_cloud_params().normal, NormalRule::RobustLaplacian);
    assert_eq!(p.tufted_cloud_params().n_neighbors, 20);
    assert_eq!(p.tufted_cloud_params().mollify_factor, 1e-6);
    assert_eq!(p.cloud_neighbours(), Some(20));
    assert!(Operator::check(&params("kind = \"tufted\"\ntufted = { n_neighbors = 1 }\n")).is_err());
    assert!(toml::from_str::<OperatorParams>("kind = \"tufted\"\ntufted = { k = 3 }\n").is_err());
    assert_eq!(p.kind, OperatorKind::Tufted);

    // k₁ of a sphere of radius 2 is 1/2; duplicates share their position's k₁.
    let mut pts: Vec<[f64; 3]> = sphere(1200, 5).iter().map(|q| q.map(|x| 2.0 * x)).collect();
    pts.push(pts[0]);
    let v = build_on_points(&pts, &params("kind = \"tufted\"\n")).unwrap();
    assert_eq!((v.k1.len(), v.operator.mass.len()), (pts.len(), pts.len()));
    assert!(v.k1.iter().all(|k| (k * 2.0 - 1.0).abs() < 0.04));
    assert_eq!(v.k1[0], v.k1[pts.len() - 1]);

    // `shapeprint spectrum --operator tufted` on a vertex-only OFF.
    let dir = tempfile::tempdir().unwrap();
    let off = dir.path().join("sphere.off");
    let cloud = shapeprint::shape::PointCloud {
        points: sphere(1500, 6),
    };
    std::fs::write(&off, shapeprint::shape::off::write_cloud_off(&cloud)).unwrap();
    let vals = dir.path().join("vals.txt");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shapeprint"))
        .args(["spectrum", "--operator", "tufted", "--k", "9"])
        .arg(&off)
        .arg("--eigenvalues-out")
        .arg(&vals)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("tufted Laplacian (point cloud)"),
        "{stderr}"
    );
    let v: Vec<f64> = std::fs::read_to_string(&vals)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    for (l, w) in v
        .iter()
        .zip([0.0, 2.0, 2.0, 2.0, 6.0, 6.0, 6.0, 6.0, 6.0])
        .skip(1)
    {
        assert!((l / w - 1.0).abs() < 0.03, "{v:?}");
    }
}

/// The default normals make the operator independent of the cloud's position (up to the
/// rounding of the translated coordinates); robust-laplacian's do not.
#[test]
fn default_normals_are_translation_invariant() {
    let pts = sphere(1500, 9);
    let moved: Vec<[f64; 3]> = pts
        .iter()
        .map(|p| [p[0] + 10.0, p[1] - 5.0, p[2] + 10.0])
        .collect();
    let k = 10;
    let spectrum = |pts: &[[f64; 3]], normal| {
        let p = TuftedCloudParams {
            normal,
            ..TuftedCloudParams::default()
        };
        let (op, _) = tufted_cloud(pts, &p).unwrap();
        smallest_eigenpairs_dense(&op.stiffness, &op.mass, k)
            .unwrap()
            .values
    };
    let max_rel = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .skip(1)
            .map(|(x, y)| (x / y - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let d = max_rel(
        &spectrum(&pts, NormalRule::Centroid),
        &spectrum(&moved, NormalRule::Centroid),
    );
    let r = max_rel(
        &spectrum(&pts, NormalRule::RobustLaplacian),
        &spectrum(&moved, NormalRule::RobustLaplacian),
    );
    println!("translated: centroid normals {d:.2e}, robust-laplacian normals {r:.2e}");
    assert!(d < 1e-9, "{d}");
    assert!(r > 1e-3, "{r}");
}
