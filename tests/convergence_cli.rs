//! `shapeprint convergence` (thesis Tables 7.1–7.3, issue 6 §5).
//!
//! The fast tests run each experiment at its smallest thesis size; the full tables
//! (all sizes, the factor-2 check against every thesis value) are `#[ignore]`d:
//! `cargo test --release --test convergence_cli -- --ignored`.

use shapeprint::convergence::{Experiment, Method, errors_csv, run};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

/// Runs `experiment` at the thesis sizes `indices` and checks MFLO against the
/// thesis: never more than twice its value, and at least half of it except at the
/// `lower` indices, where ours is known to be lower than half the thesis's value
/// (docs/point-clouds.md: the sphere at 4000 points, whose thesis value is out of
/// line with its neighbours, and the icosahedron at 42 points). Returns MFLO's errors.
fn check(experiment: Experiment, indices: &[usize], lower: &[usize]) -> Vec<f64> {
    let all = experiment.sizes();
    let sizes: Vec<usize> = indices.iter().map(|&i| all[i]).collect();
    let rows = run(experiment, &Method::ALL, &sizes, 0, 15).unwrap();
    assert_eq!(rows.len(), Method::ALL.len() * sizes.len());
    let thesis = experiment.thesis(Method::Mflo).unwrap();
    let mut mflo = Vec::new();
    for (k, &i) in indices.iter().enumerate() {
        let r = rows
            .iter()
            .find(|r| r.method == Method::Mflo && r.n == sizes[k])
            .unwrap();
        let (ours, want) = (r.error, thesis[i]);
        let what = format!(
            "{}: MFLO at n = {}: {ours} vs thesis {want}",
            experiment.name(),
            sizes[k]
        );
        assert!(ours <= 2.0 * want, "{what}");
        if lower.contains(&i) {
            assert!(ours < want / 2.0, "known exception no longer one: {what}");
        } else {
            assert!(ours >= want / 2.0, "{what}");
        }
        mflo.push(ours);
    }
    for r in &rows {
        assert!(
            r.error.is_finite() && r.error >= 0.0 && r.error < 0.2,
            "{r:?}"
        );
    }
    mflo
}

#[test]
fn rectangle_smallest_size() {
    check(Experiment::Rectangle, &[0], &[]);
}

#[test]
fn sphere_smallest_size() {
    check(Experiment::Sphere, &[0], &[]);
}

#[test]
fn icosahedron_two_smallest_sizes() {
    check(Experiment::Icosahedron, &[0, 1], &[0]);
    // The projected variant (the icosphere) is much closer to the sphere.
    let rows = run(
        Experiment::ProjectedIcosahedron,
        &[Method::Mflo],
        &[162],
        0,
        15,
    )
    .unwrap();
    assert!(rows[0].error < 0.04, "{rows:?}");
}

#[test]
#[ignore = "full Table 7.1 (seconds in release, about a minute at opt-level 2)"]
fn rectangle_full_table() {
    let e = check(Experiment::Rectangle, &[0, 1, 2, 3, 4], &[]);
    assert!(e[4] < e[0], "{e:?}");
}

#[test]
#[ignore = "full Table 7.2 (seconds in release, about a minute at opt-level 2)"]
fn sphere_full_table() {
    let e = check(Experiment::Sphere, &[0, 1, 2, 3, 4], &[3]);
    assert!(e[4] < e[0], "{e:?}");
}

#[test]
#[ignore = "full Table 7.3"]
fn icosahedron_full_table() {
    let e = check(Experiment::Icosahedron, &[0, 1, 2, 3], &[0]);
    assert!(e[3] < e[0], "{e:?}");
}

#[test]
fn cli_writes_the_exact_csv_header_and_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ico");
    let o = Command::new(BIN)
        .args(["convergence", "icosahedron", "--sizes", "42"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("errors.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("method,n,error"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let names: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(names, ["MFLO", "WGL", "PCDL", "GL", "PBMHT"]);
    for r in &rows {
        assert_eq!(r[1], "42");
        let e: f64 = r[2].parse().unwrap();
        assert!(e.is_finite() && e >= 0.0);
    }
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(md.contains("Table 7.3"), "{md}");
    // The thesis's MFLO value at 42 points is printed beside ours.
    assert!(md.contains("(0.1108)"), "{md}");
    // Unknown experiment: clap error.
    let o = Command::new(BIN)
        .args(["convergence", "torus", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    // The library formats the same header for no rows.
    assert_eq!(errors_csv(&[]), "method,n,error\n");
}
