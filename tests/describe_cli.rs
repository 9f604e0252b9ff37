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
