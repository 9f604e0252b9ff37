//! `shapeprint sample` and `shapeprint spectrum --operator gl|wgl|mflo` end to end (to a
//! file and to stdout).

use shapeprint::geometry::primitives::icosphere;
use shapeprint::shape::off::write_mesh_off;
use shapeprint::shape::{Shape, read_shape};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

#[test]
fn sample_then_cloud_spectrum() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("sphere.off");
    std::fs::write(&mesh, write_mesh_off(&icosphere(3, 1.0).unwrap())).unwrap();
    let cloud = dir.path().join("cloud.off");
    let out = Command::new(BIN)
        .args([
            "sample",
            mesh.to_str().unwrap(),
            "--points",
            "600",
            "--seed",
            "3",
        ])
        .arg("--rotate")
        .arg("--out")
        .arg(&cloud)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let Shape::Cloud(c) = read_shape(&cloud).unwrap() else {
        panic!("sample must write a point cloud")
    };
    assert_eq!(c.points.len(), 600);
    for p in &c.points {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!(
            r > 0.98 && r <= 1.0 + 1e-9,
            "rotation keeps points on the sphere: {r}"
        );
    }
    // `shapeprint spectrum CLOUD --operator OP --k 9 [--eigenvalues-out FILE]`.
    let spectrum = |op: &str, vals: Option<&std::path::Path>| {
        let mut cmd = Command::new(BIN);
        cmd.args([
            "spectrum",
            cloud.to_str().unwrap(),
            "--operator",
            op,
            "--k",
            "9",
        ]);
        if let Some(v) = vals {
            cmd.arg("--eigenvalues-out").arg(v);
        }
        cmd.output().unwrap()
    };
    for op in ["gl", "wgl", "mflo"] {
        let vals = dir.path().join(format!("{op}.txt"));
        let out = spectrum(op, Some(&vals));
        assert!(
            out.status.success(),
            "{op}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Vec<f64> = std::fs::read_to_string(&vals)
            .unwrap()
            .lines()
            .map(|l| l.parse().unwrap())
            .collect();
        assert_eq!(v.len(), 9);
        // Sphere: multiplicities 1, 3, 5 and λ(l=2)/λ(l=1) = 3.
        let m1 = (v[1] + v[2] + v[3]) / 3.0;
        let m2 = v[4..9].iter().sum::<f64>() / 5.0;
        assert!(v[0].abs() < 1e-6 * m1, "{op}: λ0 = {}", v[0]);
        assert!(
            (m2 / m1 / 3.0 - 1.0).abs() < 0.12,
            "{op}: ratio {}",
            m2 / m1
        );
    }
    // Without --eigenvalues-out the eigenvalues go to stdout (the bare command),
    // the same text as the file; the diagnostics stay on stderr.
    let out = spectrum("mflo", None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8(out.stdout).unwrap(),
        std::fs::read_to_string(dir.path().join("mflo.txt")).unwrap()
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("MFLO: 600 points"));
    // A mesh operator on a cloud is a clear error.
    let out = Command::new(BIN)
        .args(["spectrum", cloud.to_str().unwrap(), "--operator", "lbo"])
        .arg("--eigenvalues-out")
        .arg(dir.path().join("x.txt"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("point cloud"));
}

#[test]
fn sample_dataset_folder_copies_class_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("in");
    std::fs::create_dir(&src).unwrap();
    for (name, s) in [("a.off", 1), ("b.off", 2)] {
        std::fs::write(src.join(name), write_mesh_off(&icosphere(s, 1.0).unwrap())).unwrap();
    }
    let cla = "PSB 1\n1 2\n\nsphere 0 2\n0\n1\n";
    std::fs::write(src.join("classes.cla"), cla).unwrap();
    let dst = dir.path().join("out");
    let run = || {
        Command::new(BIN)
            .args([
                "sample",
                src.to_str().unwrap(),
                "--points",
                "50",
                "--seed",
                "9",
            ])
            .arg("--out")
            .arg(&dst)
            .output()
            .unwrap()
    };
    let out = run();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(dst.join("classes.cla")).unwrap(),
        cla
    );
    let a1 = std::fs::read(dst.join("a.off")).unwrap();
    let b1 = std::fs::read(dst.join("b.off")).unwrap();
    assert!(a1.starts_with(b"OFF\n50 0 0\n"));
    assert_ne!(a1, b1);
    // Deterministic.
    assert!(run().status.success());
    assert_eq!(std::fs::read(dst.join("a.off")).unwrap(), a1);
}
