//! Datasets named as users name them (`biped0.off`, `tripod0.off`, ...), through the
//! built binary: a PSB class file keyed by those repeated numbers is refused before
//! anything is computed, naming two files that share an id; the same folder with a
//! `file,class` CSV or a file-name pattern runs and its per-class.csv lists the true
//! classes and sizes; an experiment without ground truth fails in `validate`;
//! `dataset info` and `dataset classes` report and write what the folder holds.

use shapeprint::shape::classes::read_cla;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

fn sp(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The built-in small set (3 classes × 4 shapes) renamed `<class><n>.off` (numbers repeat
/// across classes), beside the original class file, whose ids 0–11 now match
/// nothing but the numbers 0–3. Returns (folder, true class of each file name).
fn tosca_like(root: &Path) -> (PathBuf, Vec<(String, String)>) {
    let src = root.join("src");
    let o = sp(&[
        "dataset",
        "builtin",
        "--small",
        "--out",
        src.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let names = std::fs::read_to_string(src.join("names.txt")).unwrap();
    let dir = root.join("tosca");
    std::fs::create_dir_all(&dir).unwrap();
    let mut count = std::collections::HashMap::new();
    let mut truth = Vec::new();
    for (k, line) in names.lines().enumerate() {
        let class: String = line.split("-i").next().unwrap().replace('-', "");
        let n = count.entry(class.clone()).or_insert(0);
        let file = format!("{class}{n}.off");
        *n += 1;
        std::fs::copy(src.join(format!("{k:02}.off")), dir.join(&file)).unwrap();
        truth.push((file, class));
    }
    std::fs::copy(src.join("classes.cla"), dir.join("classes.cla")).unwrap();
    (dir, truth)
}

fn experiment(dir: &Path, classes_line: &str) -> PathBuf {
    let body = format!(
        "[experiment]\nname = \"tosca-like\"\n[dataset]\npath = {dir:?}\n{classes_line}\n\
         [operator]\nkind = \"lbo\"\nk = 20\n[descriptor]\nkind = \"hks\"\n\
         [dictionary]\nsize = 4\ntraining = {{ models = 12, max_points_per_model = 60 }}\n\
         [encoding]\nkind = \"fisher\"\n[distance]\nkind = \"euclidean\"\n"
    );
    let name = format!(
        "exp-{}.toml",
        blake3::hash(classes_line.as_bytes()).to_hex()
    );
    let p = dir.parent().unwrap().join(&name[..20]);
    std::fs::write(&p, body).unwrap();
    p
}

fn run_exp(exp: &Path, root: &Path) -> (Output, PathBuf, PathBuf) {
    let out = root.join(format!(
        "out-{}",
        exp.file_stem().unwrap().to_string_lossy()
    ));
    let cache = root.join("cache");
    let o = sp(&[
        "run",
        exp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
    ]);
    (o, out, cache)
}

fn entries(dir: &Path) -> usize {
    walk(dir).len()
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    rd.flatten()
        .flat_map(|e| {
            let p = e.path();
            if p.is_dir() { walk(&p) } else { vec![p] }
        })
        .collect()
}

/// per-class.csv's (class, models) rows.
fn class_rows(out: &Path) -> Vec<(String, usize)> {
    let t = std::fs::read_to_string(out.join("per-class.csv")).unwrap();
    let mut v: Vec<(String, usize)> = t
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].to_string(), f[2].parse().unwrap())
        })
        .collect();
    v.sort();
    v
}

#[test]
fn repeated_model_ids_are_refused_before_any_compute() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, _) = tosca_like(tmp.path());
    let exp = experiment(&dir, "classes = \"classes.cla\"");
    let v = sp(&["validate", exp.to_str().unwrap()]);
    let err = text(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "{err}");
    assert!(
        err.contains("biped0.off") && err.contains("quadrupedshort0.off"),
        "{err}"
    );
    assert!(err.contains("both have model id 0"), "{err}");
    let (o, out, cache) = run_exp(&exp, tmp.path());
    let err = text(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("both have model id 0"), "{err}");
    assert!(!out.join("scores.csv").exists());
    // Nothing was computed: the cache holds no stage entry.
    let stage_entries = walk(&cache)
        .into_iter()
        .filter(|p| !p.starts_with(cache.join("builtin")))
        .count();
    assert_eq!(stage_entries, 0, "{err}");
}

#[test]
fn a_csv_or_a_pattern_gives_the_true_classes() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, truth) = tosca_like(tmp.path());
    let mut csv = String::from("class,file,notes\n");
    for (f, c) in truth.iter().rev() {
        csv.push_str(&format!("{c},{f},\"any, text\"\n"));
    }
    std::fs::write(dir.join("labels.csv"), csv).unwrap();
    let mut expected: Vec<(String, usize)> = Vec::new();
    for (_, c) in &truth {
        match expected.iter_mut().find(|(n, _)| n == c) {
            Some(e) => e.1 += 1,
            None => expected.push((c.clone(), 1)),
        }
    }
    expected.sort();
    assert_eq!(expected.len(), 3);
    // The same as a CSV beside the folder, paths relative to it, classes in `label`.
    let mut csv = String::from("file,label\n");
    for (f, c) in &truth {
        csv.push_str(&format!("tosca/{f},{c}\n"));
    }
    std::fs::write(dir.parent().unwrap().join("outside.csv"), csv).unwrap();
    for line in [
        "classes = \"labels.csv\"",
        "classes = { pattern = '^([a-z]+)[0-9]+' }",
        "classes = { csv = \"../outside.csv\", column = \"label\" }",
    ] {
        let exp = experiment(&dir, line);
        let v = sp(&["validate", exp.to_str().unwrap()]);
        assert!(v.status.success(), "{line}: {}", text(&v.stderr));
        let (o, out, _) = run_exp(&exp, tmp.path());
        assert!(o.status.success(), "{line}: {}", text(&o.stderr));
        assert_eq!(class_rows(&out), expected, "{line}");
        // Reports name the files, not only their numbers.
        let q = std::fs::read_to_string(out.join("per-query.csv")).unwrap();
        assert!(q.lines().next().unwrap().contains(",file,"), "{q}");
        assert!(q.contains(",tripod3.off,tripod,"), "{q}");
    }
}

#[test]
fn an_experiment_without_ground_truth_fails_in_validate() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, _) = tosca_like(tmp.path());
    let exp = experiment(&dir, "");
    let v = sp(&["validate", exp.to_str().unwrap()]);
    let err = text(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "{err}");
    assert!(
        err.contains("dataset.classes") && err.contains("none"),
        "{err}"
    );
    let (o, _, cache) = run_exp(&exp, tmp.path());
    assert!(!o.status.success());
    assert_eq!(entries(&cache), 0);
}

#[test]
fn class_file_ids_without_files_are_named_unless_the_dataset_is_a_subset() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    let o = sp(&[
        "dataset",
        "builtin",
        "--small",
        "--out",
        src.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    for f in ["10.off", "11.off"] {
        std::fs::remove_file(src.join(f)).unwrap();
    }
    let exp = experiment(&src, "classes = \"classes.cla\"");
    let v = sp(&["validate", exp.to_str().unwrap()]);
    let err = text(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "{err}");
    assert!(err.contains("2 listed model id(s) match no file") && err.contains("10, 11"));
    assert!(err.contains("subset = true"), "{err}");
    let exp = experiment(&src, "classes = \"classes.cla\"\nsubset = true");
    let v = sp(&["validate", exp.to_str().unwrap()]);
    assert!(v.status.success(), "{}", text(&v.stderr));
    // A file whose id the class file lacks is always refused.
    std::fs::copy(src.join("00.off"), src.join("12.off")).unwrap();
    let v = sp(&["validate", exp.to_str().unwrap()]);
    let err = text(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "{err}");
    assert!(err.contains("12.off (id 12)"), "{err}");
}

#[test]
fn dataset_info_and_classes_report_and_write_the_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, truth) = tosca_like(tmp.path());
    // A duplicate file by content and a shape with two components.
    std::fs::copy(dir.join("biped0.off"), dir.join("extra0.off")).unwrap();
    let d = dir.to_str().unwrap();
    let o = sp(&["dataset", "info", d, "--pattern", "^([a-z]+)[0-9]+"]);
    let out = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        out.contains("13 shapes (13 meshes, 0 point clouds)"),
        "{out}"
    );
    assert!(
        out.contains("classes (pattern \"^([a-z]+)[0-9]+\"): 4"),
        "{out}"
    );
    assert!(
        out.contains("same content: biped0.off, extra0.off"),
        "{out}"
    );
    let o = sp(&["dataset", "info", d, "--classes", "classes.cla"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("both have model id 0"));
    std::fs::remove_file(dir.join("extra0.off")).unwrap();
    let cla = tmp.path().join("written.cla");
    let o = sp(&[
        "dataset",
        "classes",
        d,
        "--pattern",
        "^([a-z]+)[0-9]+",
        "--out",
        cla.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("model id k is the k-th file"));
    let f = read_cla(&cla).unwrap();
    assert_eq!(f.n_models, 12);
    // Model id k is the k-th file in natural order.
    let mut files: Vec<&(String, String)> = truth.iter().collect();
    files.sort_by_key(|(f, _)| shapeprint::dataset::natural_key(f));
    for (k, (_, class)) in files.iter().enumerate() {
        let c = f
            .classes
            .iter()
            .find(|c| c.models.contains(&(k as u64)))
            .unwrap();
        assert_eq!(&c.name, class);
    }
}

#[test]
fn one_broken_training_shape_stops_a_strict_run_and_is_named_when_excluded() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    let o = sp(&[
        "dataset",
        "builtin",
        "--small",
        "--out",
        src.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    // A truncated OFF file among the training models (all 12 train).
    std::fs::write(src.join("03.off"), "OFF\n3 1 0\n0 0 0\n").unwrap();
    let strict = experiment(&src, "classes = \"classes.cla\"");
    let (o, out, _) = run_exp(&strict, tmp.path());
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("failed: ") && err.contains("03.off [load]"),
        "{err}"
    );
    assert!(err.contains("on_failure = \"exclude\""), "{err}");
    assert!(
        !err.contains("dictionary:"),
        "a dataset-level stage ran: {err}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("No scores") && md.contains("on_failure"),
        "{md}"
    );

    let exclude = experiment(&src, "classes = \"classes.cla\"\non_failure = \"exclude\"");
    let (o, out, _) = run_exp(&exclude, tmp.path());
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("1 shape(s) excluded") && err.contains("03.off"),
        "{err}"
    );
    let scores = std::fs::read_to_string(out.join("scores.csv")).unwrap();
    assert_eq!(scores.lines().count(), 2, "{scores}");
    let rows = class_rows(&out);
    assert_eq!(rows.iter().map(|r| r.1).sum::<usize>(), 11, "{rows:?}");
    assert_eq!(rows.iter().filter(|r| r.1 == 3).count(), 1, "{rows:?}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let top: String = md.lines().take(6).collect::<Vec<_>>().join("\n");
    assert!(
        top.contains("1 shape(s) of `src` excluded") && top.contains("03.off (load:"),
        "{md}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["datasets"][0]["excluded"][0]["name"], "03.off");
    assert_eq!(m["datasets"][0]["items"], 11);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Excluded 03.off (load:"));
}

#[test]
fn score_checks_the_shape_folder_ids_as_a_run_does() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, _) = tosca_like(tmp.path());
    let n = 12;
    let mut m = String::new();
    for i in 0..n {
        let row: Vec<String> = (0..n)
            .map(|j| format!("{}", (i as i64 - j as i64).abs()))
            .collect();
        m.push_str(&row.join(" "));
        m.push('\n');
    }
    let mat = tmp.path().join("m.txt");
    std::fs::write(&mat, m).unwrap();
    let score = |shapes: &Path| {
        sp(&[
            "score",
            "--resamples",
            "10",
            "--flips",
            "10",
            "--classes",
            dir.join("classes.cla").to_str().unwrap(),
            "--shapes",
            shapes.to_str().unwrap(),
            "--out",
            tmp.path().join("score-out").to_str().unwrap(),
            mat.to_str().unwrap(),
        ])
    };
    let o = score(&dir);
    let err = text(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("both have model id 0"), "{err}");
    assert!(!tmp.path().join("score-out").exists());
    // The original numbered files match the class file exactly.
    let o = score(&tmp.path().join("src"));
    assert!(o.status.success(), "{}", text(&o.stderr));
}
