//! The thesis experiments (`experiments/thesis/*.toml`, issue 9) are valid experiment
//! files, each declaring the thesis tables it regenerates; `[experiment] tables` is
//! carried into manifest.json and enters no cache key.

use shapeprint::experiment::{self, LoadOptions, RunOptions};
use std::path::{Path, PathBuf};

fn thesis_files() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/thesis");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn load(file: &Path, root: &Path) -> experiment::Experiment {
    let opts = LoadOptions {
        data_root: Some(root.to_path_buf()),
    };
    match experiment::load(file, &opts) {
        Ok(e) => e,
        Err(errs) => panic!(
            "{}: schema errors:\n{}",
            file.display(),
            errs.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("\n")
        ),
    }
}

#[test]
fn every_thesis_experiment_loads_and_declares_its_tables() {
    let files = thesis_files();
    assert!(files.len() >= 10, "only {} files: {files:?}", files.len());
    // An empty data root: every dataset folder is absent, which is a finding in
    // `missing`, not a schema error.
    let empty = tempfile::tempdir().unwrap();
    let mut names = Vec::new();
    for f in &files {
        let e = load(f, empty.path());
        assert!(
            !e.tables.is_empty(),
            "{}: no [experiment] tables",
            f.display()
        );
        assert!(!e.cells.is_empty(), "{}: no cells", f.display());
        let on_disk = e.datasets.iter().filter(|d| d.folder.is_some()).count();
        assert_eq!(e.missing.len(), on_disk, "{}", f.display());
        assert!(
            !names.contains(&e.name),
            "{}: report name {} used twice",
            f.display(),
            e.name
        );
        names.push(e.name.clone());
    }
}

#[test]
fn thesis_experiments_on_the_shared_data_find_their_class_files() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    if !root.is_dir() {
        println!("skipped: {} is absent", root.display());
        return;
    }
    for f in thesis_files() {
        // Class and pose files are checked for the datasets that are present.
        let e = load(&f, root);
        for d in e.datasets.iter().filter(|d| d.present) {
            assert!(
                d.classes.is_some(),
                "{}: dataset {} has no class file",
                f.display(),
                d.name
            );
        }
    }
}

#[test]
fn tables_reach_the_manifest_and_no_cache_key() {
    let dir = tempfile::tempdir().unwrap();
    let items = dir.path().join("items");
    std::fs::create_dir(&items).unwrap();
    for i in 1..=3 {
        std::fs::write(items.join(format!("item{i}.txt")), format!("{i}\n")).unwrap();
    }
    let run = |tables: &str, out: &str| {
        let f = dir.path().join("exp.toml");
        std::fs::write(
            &f,
            format!(
                "[experiment]\nname = \"t\"\npipeline = \"synthetic-test\"\ntables = {tables}\n[dataset]\npath = \"items\"\n[scale]\nfactor = 2.0\n"
            ),
        )
        .unwrap();
        let e = experiment::load(&f, &LoadOptions::default()).unwrap();
        let opts = RunOptions {
            jobs: Some(1),
            cache_dir: dir.path().join("cache"),
            out_dir: Some(dir.path().join(out)),
            progress: false,
            ..Default::default()
        };
        let o = experiment::run(&e, &opts).unwrap();
        let m: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.path().join(out).join("manifest.json")).unwrap(),
        )
        .unwrap();
        (o, m)
    };
    let (first, m) = run("[\"4.1\", \"fig-3.3\"]", "r1");
    assert!(first.computed_total() > 0);
    assert_eq!(m["tables"], serde_json::json!(["4.1", "fig-3.3"]));
    // Other tables, same parameters: every entry is found in the cache.
    let (second, m) = run("[\"5.2\"]", "r2");
    assert_eq!(second.computed_total(), 0, "{:?}", second.stats);
    assert_eq!(m["tables"], serde_json::json!(["5.2"]));
    assert_eq!(
        std::fs::read(dir.path().join("r1/scores.csv")).unwrap(),
        std::fs::read(dir.path().join("r2/scores.csv")).unwrap()
    );
}
