//! The `retrieval` pipeline end to end on a generated dataset: three classes of
//! primitive shapes (ellipsoids, tori, capped cylinders) of varying proportions.

#[path = "common/primitives.rs"]
mod primitives;

use shapeprint::eval::matrix::{Format, read_matrix};
use shapeprint::eval::metrics::{self, Average};
use shapeprint::experiment::{self, LoadOptions, RunOptions, RunOutcome};
use shapeprint::shape::classes::{Order, read_cla};
use std::path::{Path, PathBuf};

/// 12 shapes, model ids 0..11: 4 ellipsoids, 4 tori, 4 cylinders.
fn dataset(dir: &Path) {
    primitives::dataset(
        dir,
        4,
        primitives::Resolution {
            torus: (20, 10),
            cylinder: (12, 10),
        },
    );
}

struct Fx {
    dir: tempfile::TempDir,
}

impl Fx {
    fn new() -> Fx {
        let dir = tempfile::tempdir().unwrap();
        dataset(dir.path());
        Fx { dir }
    }
    fn path(&self, p: &str) -> PathBuf {
        self.dir.path().join(p)
    }
    fn exp(&self, body: &str) -> experiment::Experiment {
        let text = format!(
            "[experiment]\nname = \"prim\"\n\n[dataset]\npath = \"shapes\"\nclasses = \"classes.cla\"\n\n{body}"
        );
        let f = self.path("exp.toml");
        std::fs::write(&f, text).unwrap();
        match experiment::load(&f, &LoadOptions::default()) {
            Ok(e) => e,
            Err(errs) => panic!(
                "{}",
                errs.iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("\n")
            ),
        }
    }
    fn run(&self, e: &experiment::Experiment, out: &str) -> RunOutcome {
        let opts = RunOptions {
            jobs: Some(2),
            fail_fast: false,
            cache_dir: self.path("cache"),
            out_dir: Some(self.path(out)),
            shard: None,
            progress: false,
            ..Default::default()
        };
        let o = experiment::run(e, &opts).unwrap();
        assert!(o.failures.is_empty(), "{:?}", o.failures);
        o
    }
}

const BASE: &str = r#"
[operator]
k = 20

[descriptor]
kind = "hks"

[dictionary]
size = 4
training = { models = [[0, 1, 4, 5, 8, 9]] }

[encoding]
kind = "ENC"

[distance]
kind = "euclidean"

[evaluation]
resamples = 50
flips = 100
"#;

fn computed(o: &RunOutcome, stage: &str) -> usize {
    o.stage(stage).map_or(0, |s| s.computed)
}

fn column(csv: &str, name: &str) -> Vec<String> {
    let mut r = csv::Reader::from_reader(csv.as_bytes());
    let i = r.headers().unwrap().iter().position(|h| h == name).unwrap();
    r.records().map(|rec| rec.unwrap()[i].to_string()).collect()
}

#[test]
fn retrieval_runs_caches_and_agrees_with_the_scorer() {
    let fx = Fx::new();
    let e = fx.exp(&BASE.replace("ENC", "fisher"));
    let o = fx.run(&e, "a");
    for (stage, n) in [
        ("load", 12),
        ("operator", 12),
        ("spectrum", 12),
        ("descriptor", 12),
        ("dictionary", 1),
        ("encoding", 12),
        ("distance", 1),
        ("score", 1),
    ] {
        assert_eq!(computed(&o, stage), n, "{stage}");
    }
    // The classes differ in topology and proportions far more than within: every
    // nearest neighbour is of the query's class.
    let csv = std::fs::read_to_string(fx.path("a/scores.csv")).unwrap();
    let nn: f64 = column(&csv, "NN")[0].parse().unwrap();
    assert_eq!(nn, 1.0, "{csv}");

    // The matrix written beside the report, scored independently, gives the row's values.
    let m = read_matrix(&fx.path("a/matrices/cell-0.txt"), Format::Auto, 12).unwrap();
    let cla = read_cla(&fx.path("shapes/classes.cla")).unwrap();
    let a = cla.assign(Some(Order::Id), "classes.cla").unwrap();
    let ms = metrics::score_matrix(&m, &a);
    let v = metrics::average(&ms, &a, Average::Psb);
    for (k, name) in metrics::SCORE_NAMES.iter().enumerate() {
        let got: f64 = column(&csv, name)[0].parse().unwrap();
        assert!((got - v[k]).abs() < 1e-4, "{name}: {got} vs {}", v[k]);
    }
    for f in [
        "per-class.csv",
        "pr-curve.csv",
        "pr-curves.svg",
        "manifest.json",
        "summary.md",
    ] {
        assert!(fx.path("a").join(f).is_file(), "{f}");
    }

    // Unchanged: nothing computed, same bytes.
    let o2 = fx.run(&e, "b");
    assert_eq!(o2.computed_total(), 0);
    assert_eq!(
        std::fs::read(fx.path("a/scores.csv")).unwrap(),
        std::fs::read(fx.path("b/scores.csv")).unwrap()
    );

    // Only the encoding changes (and with it the dictionary kind): no operator, spectrum
    // or descriptor is recomputed.
    let e3 = fx.exp(&BASE.replace("ENC", "vq"));
    let o3 = fx.run(&e3, "c");
    for stage in ["load", "operator", "spectrum", "descriptor"] {
        assert_eq!(computed(&o3, stage), 0, "{stage}");
    }
    assert_eq!(computed(&o3, "dictionary"), 1);
    assert_eq!(computed(&o3, "encoding"), 12);
}

#[test]
fn retrieval_errors_name_the_key() {
    let fx = Fx::new();
    let f = fx.path("bad.toml");
    let cases = [
        ("[descriptor]\nkind = \"hkz\"\n", "descriptor.kind"),
        (
            "[descriptor]\nkind = \"iwks\"\niwks = { variance = \"5\" }\n",
            "descriptor.iwks.variance",
        ),
        (
            "[descriptor]\nkind = \"hks\"\n[operator]\nk = 1\n",
            "operator.k",
        ),
        (
            "[descriptor]\nkind = \"hks\"\n[encoding]\nkind = \"fisher\"\nfisher = { bogus = 1 }\n",
            "encoding.fisher",
        ),
        (
            "[descriptor]\nkind = \"hks\"\n[distance]\nkind = \"emr\"\nemr = { alpha = 2.0 }\n",
            "distance",
        ),
        (
            "[descriptor]\nkind = \"hks\"\n[dictionary]\nsize = 0\n",
            "dictionary.size",
        ),
    ];
    for (body, key) in cases {
        let text = format!(
            "[experiment]\nname = \"x\"\n[dataset]\npath = \"shapes\"\nclasses = \"classes.cla\"\n{body}"
        );
        std::fs::write(&f, text).unwrap();
        let errs = experiment::load(&f, &LoadOptions::default()).unwrap_err();
        let msg = errs
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n");
        assert!(msg.contains("bad.toml:"), "{msg}");
        assert!(msg.contains(key), "expected {key} in: {msg}");
    }
}

#[test]
fn variants_add_axes_and_other_kinds_options_do_not_split_cells() {
    let fx = Fx::new();
    let e = fx.exp(
        "[descriptor]\nkind = [\"hks\", \"iwks\"]\niwks = { variance = [2.5, 5.0] }\n\
         [[variant]]\ndistance = { kind = \"euclidean\" }\n",
    );
    // hks, iwks×2 with the default EMR, and the same three with Euclidean: hks does not
    // read iwks.variance, so its two cells are one.
    assert_eq!(e.cells.len(), 6, "{:?}", e.axes);
    assert_eq!(
        e.axes,
        [
            "descriptor.iwks.variance",
            "descriptor.kind",
            "distance.kind"
        ]
    );
    let hks: Vec<_> = e
        .cells
        .iter()
        .filter(|c| c.axis_values[1].1 == "hks")
        .collect();
    assert_eq!(hks.len(), 2);
    for c in hks {
        assert_eq!(c.axis_values[0].1, serde_json::Value::Null);
    }
    let kinds: Vec<String> = e
        .cells
        .iter()
        .map(|c| c.axis_values[2].1.as_str().unwrap().to_string())
        .collect();
    assert_eq!(kinds.iter().filter(|k| *k == "euclidean").count(), 3);
}

#[test]
fn builtin_small_dataset_runs_and_is_generated_once() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("small.toml");
    std::fs::write(
        &f,
        "[experiment]\nname = \"small\"\n[dataset]\nbuiltin = \"creatures-small\"\n\
         [operator]\nk = 20\n[descriptor]\nkind = \"hks\"\n[dictionary]\nsize = 4\n\
         training = { models = 12, max_points_per_model = 100 }\n\
         [distance]\nkind = \"euclidean\"\n[evaluation]\nresamples = 20\nflips = 20\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let opts = RunOptions {
        jobs: Some(2),
        fail_fast: false,
        cache_dir: dir.path().join("cache"),
        out_dir: Some(dir.path().join("out")),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    assert_eq!(computed(&o, "spectrum"), 12);
    let folders: Vec<_> = std::fs::read_dir(dir.path().join("cache/builtin"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(folders.len(), 1, "{folders:?}");
    assert!(folders[0].starts_with("creatures-small-v"), "{folders:?}");
    let csv = std::fs::read_to_string(dir.path().join("out/scores.csv")).unwrap();
    let map: f64 = column(&csv, "mAP")[0].parse().unwrap();
    assert!((0.0..=1.0).contains(&map), "{map}");
    let o2 = experiment::run(&e, &opts).unwrap();
    assert_eq!(o2.computed_total(), 0);
}

#[test]
fn sampled_rotated_clouds_through_mflo_with_and_without_the_shift() {
    let fx = Fx::new();
    let body = |shift: &str| {
        format!(
            "[operator]\nkind = \"mflo\"\nk = 20\nmflo = {{ neighbours = 10 }}\n\
             [descriptor]\nkind = \"hks\"\n{shift}\n[dictionary]\nsize = 4\n\
             training = {{ models = 12, max_points_per_model = 100 }}\n\
             [distance]\nkind = \"euclidean\"\n[evaluation]\nresamples = 20\nflips = 20\n"
        )
    };
    let text = |b: &str| {
        format!(
            "[experiment]\nname = \"pc\"\n\n[dataset]\npath = \"shapes\"\nclasses = \"classes.cla\"\n\
             sample = {{ points = 300 }}\nrotate = true\n\n{b}"
        )
    };
    let f = fx.path("pc.toml");
    std::fs::write(&f, text(&body("shift = { enabled = false }"))).unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let o = fx.run(&e, "pc");
    assert_eq!(computed(&o, "spectrum"), 12);
    let csv = std::fs::read_to_string(fx.path("pc/scores.csv")).unwrap();
    assert_eq!(column(&csv, "dataset.sample.points")[0], "300");
    let nn: f64 = column(&csv, "NN")[0].parse().unwrap();
    assert!(nn >= 0.5, "{csv}");

    std::fs::write(&f, text(&body(""))).unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let opts = RunOptions {
        jobs: Some(2),
        fail_fast: false,
        cache_dir: fx.path("cache"),
        out_dir: Some(fx.path("pc2")),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    // The curvature shift works on clouds (k₁ from the local quadric fit).
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    let csv = std::fs::read_to_string(fx.path("pc2/scores.csv")).unwrap();
    let nn: f64 = column(&csv, "NN")[0].parse().unwrap();
    assert!((0.0..=1.0).contains(&nn), "{csv}");
    // The clouds and their spectra were reused.
    assert_eq!(computed(&o, "spectrum"), 0);
}
