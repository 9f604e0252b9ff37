//! `shapeprint dataset builtin` through the built binary: the folder it writes reads
//! back, through the crate's own readers, as exactly the shapes, classes and poses the
//! library generates; bad arguments fail with a message naming what is wrong.

use shapeprint::geometry::builtin::{self, BuiltinParams};
use shapeprint::shape::classes::read_cla;
use shapeprint::shape::poses::parse_pose_labels;
use shapeprint::shape::{Shape, read_shape};
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(["dataset", "builtin"])
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn writes_a_folder_that_reads_back_as_the_generated_set() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("creatures-small");
    let o = run(&["--small", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("wrote 12 shapes (3 classes"), "{stdout}");

    let p = BuiltinParams::small();
    let shapes = builtin::generate(&p).unwrap();
    let labels: Vec<_> = shapes.iter().map(|s| s.label.clone()).collect();
    let mut expect: Vec<String> = (0..12).map(|k| format!("{k:02}.off")).collect();
    expect.extend(["classes.cla", "names.txt", "params.toml", "poses.txt"].map(String::from));
    expect.sort();
    assert_eq!(listing(&out), expect);

    for s in &shapes {
        let path = out.join(builtin::off_file_name(s.label.index, 12));
        match read_shape(&path).unwrap() {
            // Exact: the OFF writer round-trips every f64.
            Shape::Mesh(m) => assert_eq!(m, s.mesh, "{}", path.display()),
            Shape::Cloud(_) => panic!("{}: read as a point cloud", path.display()),
        }
    }
    let cla = read_cla(&out.join("classes.cla")).unwrap();
    assert_eq!(cla, builtin::class_file(&labels));
    let poses_path = out.join("poses.txt");
    let poses = parse_pose_labels(
        &std::fs::read_to_string(&poses_path).unwrap(),
        &poses_path,
        cla.n_models,
    )
    .unwrap();
    assert_eq!(poses, builtin::poses(&labels));
    let names = std::fs::read_to_string(out.join("names.txt")).unwrap();
    assert_eq!(names, builtin::names_text(&labels));
    let params: BuiltinParams =
        toml::from_str(&std::fs::read_to_string(out.join("params.toml")).unwrap()).unwrap();
    assert_eq!(params, p);

    // A second run into the same folder replaces the files with identical bytes.
    let before: Vec<Vec<u8>> = expect
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let o = run(&["--small", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(listing(&out), expect);
    for (f, b) in expect.iter().zip(&before) {
        assert_eq!(&std::fs::read(out.join(f)).unwrap(), b, "{f}");
    }

    // Another seed: the same names, other meshes.
    let other = tmp.path().join("seed2");
    let o = run(&["--small", "--seed", "2", "--out", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(listing(&other), expect);
    assert_eq!(
        std::fs::read(other.join("classes.cla")).unwrap(),
        std::fs::read(out.join("classes.cla")).unwrap()
    );
    assert_ne!(
        std::fs::read(other.join("00.off")).unwrap(),
        std::fs::read(out.join("00.off")).unwrap()
    );
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("x");
    let d = dir.to_str().unwrap();

    // Missing --out: a usage error (clap exits with 2).
    let o = run(&["--small"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--out"), "{}", stderr(&o));

    // Unknown flag, non-numeric value.
    let o = run(&["--small", "--bogus", "--out", d]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--bogus"), "{}", stderr(&o));
    let o = run(&["--seed", "one", "--out", d]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--seed"), "{}", stderr(&o));

    // Out-of-range parameter: the library's validation names the key; nothing written.
    let o = run(&["--small", "--resolution", "1", "--out", d]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("`resolution`") && e.contains("got 1"), "{e}");
    assert!(!dir.exists());

    // --out names an existing file.
    let file = tmp.path().join("file");
    std::fs::write(&file, "not a folder").unwrap();
    let o = run(&["--small", "--out", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("not a directory") && e.contains("file"), "{e}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");

    // Unknown dataset subcommand.
    let o = Command::new(BIN)
        .args(["dataset", "shrec", "--out", d])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
