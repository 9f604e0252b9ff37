//! The shuffled-class-label control (`[dataset] control = { shuffled_labels = [...] }`)
//! on the built-in `creatures-small` set: adding it changes none of the real results,
//! computes no pipeline stage (it re-scores the cached matrices), and its rows are the
//! independent re-scoring of each cell's matrix against the seeded label permutation,
//! beside the exact chance levels of the dataset's class sizes.

use shapeprint::eval::chance::{chance_levels, shuffle_labels};
use shapeprint::eval::matrix::{Format, read_matrix};
use shapeprint::eval::metrics::{Average, SCORE_NAMES, average, score_matrix};
use shapeprint::experiment::{self, LoadOptions, RunOptions, RunOutcome};
use shapeprint::shape::classes::{Order, read_cla};
use std::path::{Path, PathBuf};

const BODY: &str = "[operator]\nk = 20\n[descriptor]\nkind = [\"hks\", \"wks\"]\n\
    [dictionary]\nsize = 4\ntraining = { models = 12, max_points_per_model = 100 }\n\
    [distance]\nkind = \"euclidean\"\n[evaluation]\nresamples = 50\nflips = 20\n\
    [report]\ncompare = [{ axis = \"descriptor.kind\", base = \"hks\", score = \"DCG\" }]\n";

fn write_exp(dir: &Path, file: &str, dataset_extra: &str) -> PathBuf {
    let f = dir.join(file);
    std::fs::write(
        &f,
        format!(
            "[experiment]\nname = \"small\"\n[dataset]\nbuiltin = \"creatures-small\"\n{dataset_extra}{BODY}"
        ),
    )
    .unwrap();
    f
}

fn run(f: &Path, dir: &Path, out: &str) -> RunOutcome {
    let e = experiment::load(f, &LoadOptions::default()).unwrap();
    let opts = RunOptions {
        jobs: Some(2),
        fail_fast: false,
        cache_dir: dir.join("cache"),
        out_dir: Some(dir.join(out)),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    o
}

fn records(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(str::to_string).collect())
        .collect();
    (h, rows)
}

/// The part of summary.md before its first `## ` section: the real score table.
fn main_table(md: &str) -> &str {
    md.split("\n## ").next().unwrap()
}

#[test]
fn control_rescores_cached_matrices_and_sits_beside_chance() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let plain = write_exp(dir, "plain.toml", "");
    let o1 = run(&plain, dir, "plain");
    assert!(o1.computed_total() > 0);
    let with = write_exp(
        dir,
        "control.toml",
        "control = { shuffled_labels = [0, 1] }\n",
    );
    let o2 = run(&with, dir, "control");
    // (b) Every stage's entries came from the cache: the control computed none.
    assert_eq!(o2.computed_total(), 0, "{:?}", o2.stats);
    for s in &o2.stats {
        assert_eq!(s.cached, s.total, "{s:?}");
    }
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("control/manifest.json")).unwrap()).unwrap();
    for s in manifest["stages"].as_array().unwrap() {
        assert_eq!(s["computed"], 0, "{s}");
    }
    assert_eq!(
        manifest["datasets"][0]["control"],
        serde_json::json!({ "shuffled_labels": [0, 1], "permutations": 200 })
    );

    // (a) The real rows are byte-identical.
    let p = |run: &str, f: &str| dir.join(run).join(f);
    for f in [
        "scores.csv",
        "compare-descriptor_kind-DCG.csv",
        "per-class.csv",
        "matrices/cell-0.txt",
        "matrices/cell-1.txt",
    ] {
        assert_eq!(
            std::fs::read(p("plain", f)).unwrap(),
            std::fs::read(p("control", f)).unwrap(),
            "{f}"
        );
    }
    assert!(!p("plain", "control.csv").exists());
    let md_plain = std::fs::read_to_string(p("plain", "summary.md")).unwrap();
    let md = std::fs::read_to_string(p("control", "summary.md")).unwrap();
    assert_eq!(main_table(&md_plain), main_table(&md));
    assert!(!md_plain.contains("shuffled"));
    assert!(
        md.contains("## Control: shuffled class labels (creatures-small)"),
        "{md}"
    );
    assert!(
        !std::fs::read_to_string(p("control", "scores.csv"))
            .unwrap()
            .contains("shuffled")
    );

    // (c) The shuffled rows, labelled, one per (seed, cell); (d) the chance row.
    let (h, rows) = records(&p("control", "control.csv"));
    let col = |name: &str| h.iter().position(|x| x == name).unwrap();
    let labels: Vec<&str> = rows.iter().map(|r| r[col("labels")].as_str()).collect();
    assert_eq!(
        labels,
        [
            "chance",
            "shuffled(seed 0)",
            "shuffled(seed 0)",
            "shuffled(seed 1)",
            "shuffled(seed 1)"
        ]
    );
    let cells: Vec<&str> = rows.iter().map(|r| r[col("cell")].as_str()).collect();
    assert_eq!(cells, ["", "0", "1", "0", "1"]);
    let kinds: Vec<&str> = rows
        .iter()
        .map(|r| r[col("descriptor.kind")].as_str())
        .collect();
    assert_eq!(kinds, ["", "hks", "wks", "hks", "wks"]);

    // The ground truth, independently: the materialised class file.
    let cla_path = PathBuf::from(manifest["datasets"][0]["classes"].as_str().unwrap());
    let cla = read_cla(&cla_path).unwrap();
    let a = cla.assign(Some(Order::Id), "test").unwrap();
    let n = a.len();
    assert_eq!(n, 12);
    let sizes = a.class_sizes();
    let chance = chance_levels(&sizes, n, Average::Psb).unwrap();
    for (s, name) in SCORE_NAMES.iter().enumerate() {
        assert_eq!(rows[0][col(name)], format!("{:.4}", chance[s]), "{name}");
    }
    // The shuffled scores are the cell's matrix scored against the seeded permutation.
    for r in &rows[1..] {
        let seed: u64 = r[col("labels")]
            .trim_start_matches("shuffled(seed ")
            .trim_end_matches(')')
            .parse()
            .unwrap();
        let m = read_matrix(
            &p("control", &format!("matrices/cell-{}.txt", r[col("cell")])),
            Format::Text,
            n,
        )
        .unwrap();
        let b = shuffle_labels(&a, seed);
        assert_eq!(b.class_sizes(), sizes);
        let want = average(&score_matrix(&m, &b), &b, Average::Psb);
        for (s, name) in SCORE_NAMES.iter().enumerate() {
            assert_eq!(r[col(name)], format!("{:.4}", want[s]), "{name} {r:?}");
            let lo: f64 = r[col(&format!("{name}_lo"))].parse().unwrap();
            let hi: f64 = r[col(&format!("{name}_hi"))].parse().unwrap();
            assert!(lo <= want[s] + 1e-4 && want[s] <= hi + 1e-4, "{name} {r:?}");
            // z = (score − chance) / sd over the reference permutations.
            let sd: f64 = r[col(&format!("{name}_perm_sd"))].parse().unwrap();
            let z: f64 = r[col(&format!("{name}_z"))].parse().unwrap();
            if (want[s] - chance[s]).abs() > 1e-9 {
                assert!(sd > 0.0, "{name} {r:?}");
                assert!(
                    (z - (want[s] - chance[s]) / sd).abs() < 0.01 + 1e-3 / sd,
                    "{name} {r:?}"
                );
            }
        }
    }
    let control_md = std::fs::read_to_string(p("control", "control.md")).unwrap();
    assert!(
        control_md.contains(&format!("| — |  | chance | {:.4} |", chance[0])),
        "{control_md}"
    );
    assert!(
        control_md.contains("The control sits at chance")
            || control_md.contains("The control does not sit at chance"),
        "{control_md}"
    );
    let html = std::fs::read_to_string(p("control", "index.html")).unwrap();
    assert!(html.contains("Control with shuffled class labels"));
    assert!(html.contains("control.csv"));
}

fn errors(dir: &Path, text: &str) -> String {
    let f = dir.join("bad.toml");
    std::fs::write(&f, text).unwrap();
    match experiment::load(&f, &LoadOptions::default()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(errs) => errs
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n"),
    }
}

#[test]
fn control_errors_name_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let exp = |control: &str| {
        format!(
            "[experiment]\nname = \"x\"\n[dataset]\nbuiltin = \"creatures-small\"\ncontrol = {control}\n[descriptor]\nkind = \"hks\"\n"
        )
    };
    let e = errors(dir, &exp("{ shuffled_labels = [] }"));
    assert!(
        e.contains("bad.toml:5: dataset.control.shuffled_labels: expected at least one seed"),
        "{e}"
    );
    let e = errors(dir, &exp("{ shuffled_labels = [3, 1, 3] }"));
    assert!(
        e.contains("dataset.control.shuffled_labels[2]: seed 3 is listed twice"),
        "{e}"
    );
    let e = errors(dir, &exp("{ shuffled = [0] }"));
    assert!(
        e.contains("dataset.control") && e.contains("unknown field `shuffled`"),
        "{e}"
    );
    let e = errors(dir, &exp("{ shuffled_labels = [-1] }"));
    assert!(e.contains("dataset.control"), "{e}");
    let e = errors(dir, &exp("{ shuffled_labels = [0], permutations = 1 }"));
    assert!(
        e.contains("dataset.control.permutations: got 1, expected at least 2"),
        "{e}"
    );
    let e = errors(dir, &exp("true"));
    assert!(e.contains("dataset.control"), "{e}");
    // A folder dataset without a class file: refused whether or not a control is asked for.
    std::fs::create_dir_all(dir.join("shapes")).unwrap();
    let e = errors(
        dir,
        "[experiment]\nname = \"x\"\n[dataset]\npath = \"shapes\"\ncontrol = { shuffled_labels = [0] }\n[descriptor]\nkind = \"hks\"\n",
    );
    assert!(
        e.contains("dataset.classes: the `retrieval` pipeline scores retrieval against ground truth, but the dataset has none"),
        "{e}"
    );
    // A pipeline without retrieval scores.
    let e = errors(
        dir,
        "[experiment]\nname = \"x\"\npipeline = \"synthetic-test\"\n[dataset]\npath = \"shapes\"\ncontrol = { shuffled_labels = [0] }\n",
    );
    assert!(
        e.contains(
            "dataset.control: the `synthetic-test` pipeline computes no scores against ground truth"
        ),
        "{e}"
    );
}

#[test]
fn multi_dataset_control_goes_to_its_dataset_folder_only() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let f = dir.join("multi.toml");
    std::fs::write(
        &f,
        format!(
            "[experiment]\nname = \"multi\"\n\
             [[dataset]]\nname = \"a\"\nbuiltin = \"creatures-small\"\ncontrol = {{ shuffled_labels = [4], permutations = 20 }}\n\
             [[dataset]]\nname = \"b\"\nbuiltin = \"creatures-small\"\n{BODY}"
        ),
    )
    .unwrap();
    run(&f, dir, "out");
    let out = dir.join("out");
    let (h, rows) = records(&out.join("a/control.csv"));
    let labels = h.iter().position(|x| x == "labels").unwrap();
    let ds = h.iter().position(|x| x == "dataset").unwrap();
    assert_eq!(rows.len(), 3, "chance + 2 cells");
    assert_eq!(rows[1][labels], "shuffled(seed 4)");
    assert!(rows.iter().all(|r| r[ds] == "a"));
    assert!(!out.join("b/control.csv").exists());
    assert!(!out.join("control.csv").exists());
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Control: shuffled class labels (a)"), "{md}");
    assert!(!md.contains("## Control: shuffled class labels (b)"));
    assert!(
        std::fs::read_to_string(out.join("a/control.md"))
            .unwrap()
            .contains("over 20 further random label permutations")
    );
    let html = std::fs::read_to_string(out.join("a/index.html")).unwrap();
    assert!(html.contains("Control with shuffled class labels"));
    let html_b = std::fs::read_to_string(out.join("b/index.html")).unwrap();
    assert!(!html_b.contains("Control with shuffled class labels"));
}
