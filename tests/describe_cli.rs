//! `shapeprint describe` on a sphere: the HKS is the same at every point of a sphere
//! (the heat kernel is isotropic), and the file holds one row per vertex.

use shapeprint::geometry::primitives::icosphere;
use shapeprint::shape::off::write_mesh_off;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shapeprint"))
}

fn read_csv(p: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect()
}

#[test]
fn hks_on_a_sphere_is_constant_over_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(3, 2.0).unwrap();
    let shape = dir.path().join("sphere.off");
    std::fs::write(&shape, write_mesh_off(&mesh)).unwrap();
    let out = dir.path().join("hks.csv");
    // k = 16: the complete eigenspaces l = 0..3 (1 + 3 + 5 + 7).
    let st = bin()
        .args([
            "describe",
            "--descriptor",
            "hks",
            "--k",
            "16",
            "--no-shift",
            "--out",
        ])
        .arg(&out)
        .arg(&shape)
        .status()
        .unwrap();
    assert!(st.success());
    let d = read_csv(&out);
    assert_eq!(d.len(), mesh.vertices.len());
    assert!(d.iter().all(|r| r.len() == 100));
    for col in [0, 50, 99] {
        let xs: Vec<f64> = d.iter().map(|r| r[col]).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let spread = xs.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max) / mean;
        assert!(spread < 0.02, "column {col}: relative spread {spread}");
    }
    // At the largest time only the constant mode is left: φ₀² = 1/area = 1 (unit area);
    // the l = 1 modes add 3·e^(−λ₂ t_max) = 3·10⁻⁴ with t_max = 4 ln 10 / λ₂.
    let last: f64 = d.iter().map(|r| r[99]).sum::<f64>() / d.len() as f64;
    assert!((last - 1.0003).abs() < 2e-4, "{last}");
}

#[test]
fn describe_rejects_bad_options_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let shape = dir.path().join("s.off");
    std::fs::write(&shape, write_mesh_off(&icosphere(1, 1.0).unwrap())).unwrap();
    let out = dir.path().join("x.csv");
    for (args, needle) in [
        (
            vec!["--descriptor", "wks", "--set", "bogus=1"],
            "unknown field `bogus`",
        ),
        (
            vec!["--descriptor", "wks", "--set", "variance"],
            "expected KEY=VALUE",
        ),
        (vec!["--descriptor", "hks", "--k", "500"], "out of range"),
    ] {
        let o = bin()
            .arg("describe")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .arg(&shape)
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists());
    }
}

/// A point cloud (the vertices of an icosphere of radius 2 as a vertex-only OFF) through
/// the point-cloud path: the MFLO's HKS at unit mass is the same at every point and
/// tends to φ₀² = 1 at the largest time, the curvature behind the shift is 1/r = 0.5
/// at every point, and --log-normalize is ln(x + 1e-12) of the plain values.
#[test]
fn point_cloud_descriptor_curvature_and_log_normalisation() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(3, 2.0).unwrap();
    let mut text = format!("OFF\n{} 0 0\n", mesh.vertices.len());
    for p in &mesh.vertices {
        text.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    let cloud = dir.path().join("cloud.off");
    std::fs::write(&cloud, text).unwrap();
    let run = |extra: &[&str], out: &std::path::Path| {
        let o = bin()
            .args(["describe", "--operator", "mflo", "--descriptor", "hks"])
            .args(["--k", "16", "--no-shift"])
            .args(extra)
            .arg("--out")
            .arg(out)
            .arg(&cloud)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        read_csv(out)
    };
    let k1_path = dir.path().join("k1.npy");
    let plain = run(
        &["--curvature-out", k1_path.to_str().unwrap()],
        &dir.path().join("plain.csv"),
    );
    assert_eq!(plain.len(), mesh.vertices.len());
    for col in [0, 50, 99] {
        let xs: Vec<f64> = plain.iter().map(|r| r[col]).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let spread = xs.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max) / mean;
        assert!(spread < 0.05, "column {col}: relative spread {spread}");
    }
    let last: f64 = plain.iter().map(|r| r[99]).sum::<f64>() / plain.len() as f64;
    assert!((last - 1.0003).abs() < 1e-3, "{last}");
    // .npy: 128-byte header (v1.0, padded), then n float64 values.
    let bytes = std::fs::read(&k1_path).unwrap();
    let k1: Vec<f64> = bytes[128..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(k1.len(), mesh.vertices.len());
    assert!(k1.iter().all(|k| (k - 0.5).abs() < 0.02), "k1 ≠ 1/r");
    let logged = run(&["--log-normalize"], &dir.path().join("log.csv"));
    for (a, b) in plain.iter().zip(&logged) {
        for (x, y) in a.iter().zip(b) {
            // The CSV has 10 significant digits.
            assert!((y - (x + 1e-12).ln()).abs() < 1e-8, "{y} vs ln {x}");
        }
    }
}
