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

/// The files whose data is in `../shared/data` (SHREC'10, McGill, FAUST-5k) carry the
/// shuffled-label control on every dataset (issue 9); this list is exactly those files.
const WITH_CONTROL: [&str; 10] = [
    "table-4.1-4.2-shrec10.toml",
    "table-4.3-4.4-mcgill.toml",
    "table-5.1-5.4-shrec10.toml",
    "table-5.2-5.4-mcgill.toml",
    "table-5.8-5.9-faust.toml",
    "table-7.12-pc-mcgill-timing.toml",
    "table-7.12-pc-shrec10-timing.toml",
    "table-7.4-7.6-faust.toml",
    "table-7.7-7.10-pc-shrec10.toml",
    "table-7.8-7.10-pc-mcgill.toml",
];

#[test]
fn experiments_on_the_data_here_carry_the_shuffled_label_control() {
    let empty = tempfile::tempdir().unwrap();
    let mut on_data_here = Vec::new();
    for f in thesis_files() {
        let e = load(&f, empty.path());
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let here = e.datasets.iter().all(|d| {
            d.folder.as_ref().is_some_and(|p| {
                p.strip_prefix(empty.path())
                    .ok()
                    .and_then(|r| r.components().next())
                    .is_some_and(|c| {
                        ["shrec10", "mcgill", "faust-5k"]
                            .contains(&c.as_os_str().to_string_lossy().as_ref())
                    })
            })
        });
        if here {
            on_data_here.push(name.clone());
        }
        if WITH_CONTROL.contains(&name.as_str()) {
            for d in &e.datasets {
                let c = d
                    .control
                    .as_ref()
                    .unwrap_or_else(|| panic!("{name}: dataset {} has no control", d.name));
                assert_eq!(c.shuffled_labels, vec![0], "{name}: {}", d.name);
                assert!(c.permutations >= 2);
            }
        }
    }
    assert_eq!(on_data_here, WITH_CONTROL, "files on the data here");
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

/// Tables 4.7 and 5.4 are `[report] compare` over a kind axis, whose rows carry the
/// options of their own kind only (`distance.pca-euclidean.dims` in one row,
/// `distance.emr.*` in the other): those must not stop the rows from pairing.
#[test]
fn compare_over_a_kind_axis_pairs_the_rows() {
    use shapeprint::geometry::primitives::{cylinder, icosphere, torus};
    use shapeprint::shape::off::write_mesh_off;
    let dir = tempfile::tempdir().unwrap();
    let shapes = dir.path().join("shapes");
    std::fs::create_dir(&shapes).unwrap();
    let mut cla = String::from("PSB 1\n3 9\n\n");
    for (c, name) in ["sphere", "torus", "cylinder"].iter().enumerate() {
        cla.push_str(&format!("{name} 0 3\n"));
        for i in 0..3 {
            let f = i as f64;
            let m = match c {
                0 => icosphere(2, 1.0 + 0.1 * f).unwrap(),
                1 => torus(1.0, 0.3 + 0.04 * f, 16, 8).unwrap(),
                _ => cylinder(0.4, 2.0 + 0.3 * f, 10, 8, true).unwrap(),
            };
            let id = c * 3 + i;
            std::fs::write(shapes.join(format!("s{id}.off")), write_mesh_off(&m)).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
        cla.push('\n');
    }
    std::fs::write(shapes.join("classes.cla"), cla).unwrap();
    let f = dir.path().join("exp.toml");
    std::fs::write(
        &f,
        "[experiment]\nname = \"cmp\"\ntables = [\"4.7\", \"5.4\"]\n\
         [dataset]\npath = \"shapes\"\nclasses = \"classes.cla\"\n\
         [operator]\nkind = [\"lbo\", \"klbo\"]\nk = 12\n\
         [descriptor]\nkind = \"hks\"\nhks = { samples = 8 }\n\
         [dictionary]\nsize = 2\ntraining = { models = [[0, 3, 6]] }\n\
         [distance]\nkind = [\"pca-euclidean\", \"euclidean\"]\npca-euclidean = { dims = 3 }\n\
         [evaluation]\nresamples = 10\nflips = 10\n\
         [report]\ncompare = [{ axis = \"distance.kind\", base = \"pca-euclidean\", score = \"DCG\" }, \
                              { axis = \"operator.kind\", base = \"lbo\", score = \"NN\" }]\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    assert_eq!(e.cells.len(), 4);
    let opts = RunOptions {
        jobs: Some(1),
        cache_dir: dir.path().join("cache"),
        out_dir: Some(dir.path().join("r")),
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    let read = |name: &str| -> Vec<std::collections::HashMap<String, String>> {
        let mut r = csv::Reader::from_path(dir.path().join("r").join(name)).unwrap();
        let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        r.records()
            .map(|rec| {
                h.iter()
                    .cloned()
                    .zip(rec.unwrap().iter().map(String::from))
                    .collect()
            })
            .collect()
    };
    let scores = read("scores.csv");
    let score = |op: &str, dist: &str, s: &str| -> f64 {
        let row = scores
            .iter()
            .find(|r| r["operator.kind"] == op && r["distance.kind"] == dist)
            .unwrap();
        row[s].parse().unwrap()
    };
    // One row per non-base value and per setting of the other parameters.
    let by_distance = read("compare-distance_kind-DCG.csv");
    assert_eq!(by_distance.len(), 2, "{by_distance:?}");
    for r in &by_distance {
        let op = &r["operator.kind"];
        assert_eq!(r["distance.kind"], "euclidean");
        let (b, x) = (
            score(op, "pca-euclidean", "DCG"),
            score(op, "euclidean", "DCG"),
        );
        let got: f64 = r["relative change %"].parse().unwrap();
        assert!((got - 100.0 * (x - b) / b).abs() < 1e-9, "{r:?}");
    }
    let by_operator = read("compare-operator_kind-NN.csv");
    assert_eq!(by_operator.len(), 2, "{by_operator:?}");
    for r in &by_operator {
        assert_eq!(r["operator.kind"], "klbo");
        let d = &r["distance.kind"];
        let (b, x) = (score("lbo", d, "NN"), score("klbo", d, "NN"));
        let got: f64 = r["relative change %"].parse().unwrap();
        assert!((got - 100.0 * (x - b) / b).abs() < 1e-9, "{r:?}");
    }
}
