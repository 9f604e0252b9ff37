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

    // Only the encoding changes (and with it the dictionary kind): no operator or
    // spectrum is recomputed; the descriptors, which are not stored, are computed again
    // from the cached spectra by the new dictionary and encodings.
    let e3 = fx.exp(&BASE.replace("ENC", "vq"));
    let o3 = fx.run(&e3, "c");
    for stage in ["load", "operator", "spectrum"] {
        assert_eq!(computed(&o3, stage), 0, "{stage}");
    }
    assert_eq!(computed(&o3, "descriptor"), 12);
    assert!(!fx.path("cache/descriptor").exists());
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

/// The spectra of a run, decoded from its cache, in item order.
fn cached_spectra(
    e: &experiment::Experiment,
    cache: &Path,
) -> Vec<(Vec<f64>, faer::Mat<f64>, u64)> {
    use shapeprint::experiment::cache::{Cache, Lookup};
    let plan = experiment::plan::build(e, cache).unwrap();
    let c = Cache::existing(cache);
    let s = e.pipeline.stage_index("spectrum").unwrap();
    let st = &e.pipeline.stages[s];
    plan.by_stage[s]
        .iter()
        .map(|&id| {
            let key = &plan.nodes[id].key;
            let Lookup::Hit(bytes) = c.get(st.name(), st.version(), key) else {
                panic!("spectrum {id} not cached");
            };
            let size = std::fs::metadata(c.entry_path(st.name(), key))
                .unwrap()
                .len();
            let v = st.decode(&bytes).unwrap();
            let sp = v.downcast_ref::<shapeprint::spectrum::Spectrum>().unwrap();
            (sp.values.clone(), sp.vectors.clone(), size)
        })
        .collect()
}

#[test]
fn descriptors_are_not_stored_unless_persisted_and_the_scores_do_not_depend_on_it() {
    use shapeprint::experiment::plan::Status;
    let fx = Fx::new();
    let body = BASE.replace("ENC", "fisher");
    let e = fx.exp(&body);
    let o = fx.run(&e, "a");
    assert_eq!(computed(&o, "descriptor"), 12);
    assert!(!o.stage("descriptor").unwrap().stored);
    assert!(!fx.path("cache/descriptor").exists());
    let (plan, status) = experiment::exec::explain(&e, &fx.path("cache"), true).unwrap();
    let s = e.pipeline.stage_index("descriptor").unwrap();
    for &id in &plan.by_stage[s] {
        assert_eq!(status[id], Status::Derived { ready: true });
    }
    // The manifest says the stage is not stored.
    let manifest = std::fs::read_to_string(fx.path("a/manifest.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    let stages = m["stages"].as_array().unwrap();
    let d = stages.iter().find(|x| x["stage"] == "descriptor").unwrap();
    assert_eq!(d["stored"], false, "{d}");

    // Kept on request, in another cache: the same scores, and a warm rerun computes
    // nothing (the descriptors are read back, not recomputed).
    let p = fx.exp(&format!("[cache]\npersist = [\"descriptor\"]\n{body}"));
    let opts = RunOptions {
        jobs: Some(2),
        cache_dir: fx.path("cache-kept"),
        out_dir: Some(fx.path("b")),
        ..Default::default()
    };
    let o = experiment::run(&p, &opts).unwrap();
    assert_eq!(computed(&o, "descriptor"), 12);
    let entries = walk_files(&fx.path("cache-kept/descriptor"));
    assert_eq!(entries, 12, "one stored descriptor per shape");
    assert_eq!(
        std::fs::read(fx.path("a/scores.csv")).unwrap(),
        std::fs::read(fx.path("b/scores.csv")).unwrap()
    );
    let o = experiment::run(&p, &opts).unwrap();
    assert_eq!(o.computed_total(), 0);

    // A stage that is always stored, or none at all, cannot be listed.
    for (name, why) in [("spectrum", "always stored"), ("hks", "not a stage")] {
        let f = fx.path("bad.toml");
        std::fs::write(
            &f,
            format!(
                "[experiment]\nname = \"x\"\n[dataset]\npath = \"shapes\"\nclasses = \"classes.cla\"\n[cache]\npersist = [\"{name}\"]\n{body}"
            ),
        )
        .unwrap();
        let errs = experiment::load(&f, &LoadOptions::default()).unwrap_err();
        let msg: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
        let msg = msg.join("\n");
        assert!(
            msg.contains("cache.persist[0]") && msg.contains(why),
            "{msg}"
        );
    }
}

fn walk_files(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        n += if p.is_dir() { walk_files(&p) } else { 1 };
    }
    n
}

#[test]
fn single_precision_stores_eigenvectors_rounded_and_f64_keeps_them_whole() {
    let fx = Fx::new();
    let body = BASE.replace("ENC", "fisher");
    let single = fx.exp(&body);
    fx.run(&single, "a");
    let double = fx.exp(&format!("[cache]\nprecision = \"f64\"\n{body}"));
    fx.run(&double, "b");
    // The storage precision is part of the spectra's keys: two entries per shape.
    let s = single.pipeline.stage_index("spectrum").unwrap();
    let ps = experiment::plan::build(&single, &fx.path("cache")).unwrap();
    let pd = experiment::plan::build(&double, &fx.path("cache")).unwrap();
    let (ks, kd) = (ps.by_stage[s][0], pd.by_stage[s][0]);
    assert_ne!(ps.nodes[ks].key, pd.nodes[kd].key);

    let f32s = cached_spectra(&single, &fx.path("cache"));
    let f64s = cached_spectra(&double, &fx.path("cache"));
    assert_eq!(f32s.len(), 12);
    let mut some_rounded = false;
    for ((v1, x1, b1), (v2, x2, b2)) in f32s.iter().zip(&f64s) {
        // Eigenvalues in f64 either way; eigenvectors the f64 ones rounded to f32.
        assert_eq!(v1, v2);
        for j in 0..x2.ncols() {
            for i in 0..x2.nrows() {
                assert_eq!(x1[(i, j)], (x2[(i, j)] as f32) as f64);
                some_rounded |= x1[(i, j)] != x2[(i, j)];
            }
        }
        // 4 bytes per value instead of 8 (and an 8-byte tag saying so); the header and
        // the eigenvalues are the same.
        let values = (x2.nrows() * x2.ncols()) as u64;
        assert_eq!(b2 - b1 + 8, 4 * values, "{b1} {b2}");
    }
    assert!(some_rounded, "the f64 eigenvectors are not all f32 numbers");
    // The scores of this test set agree to the printed four decimals.
    let a = std::fs::read_to_string(fx.path("a/scores.csv")).unwrap();
    let b = std::fs::read_to_string(fx.path("b/scores.csv")).unwrap();
    for name in shapeprint::eval::metrics::SCORE_NAMES {
        assert_eq!(column(&a, name), column(&b, name), "{name}");
    }
}

fn dir_bytes(dir: &Path) -> u64 {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let m = e.metadata().unwrap();
        n += if m.is_dir() {
            dir_bytes(&e.path())
        } else {
            m.len()
        };
    }
    n
}

/// The storage target on the built-in creatures at resolution 38 (48 shapes of 3K–12K
/// vertices): LBO k = 300, four descriptors, Fisher Vectors, EMR, at most 1.5 KB of cache
/// per vertex, and a warm rerun computes nothing. About a minute in release on 2 cores:
/// `cargo test --release --test retrieval_pipeline -- --ignored cache_bytes`.
#[test]
#[ignore]
fn cache_bytes_per_vertex_on_the_creatures_at_resolution_38() {
    use shapeprint::geometry::builtin::{BuiltinParams, generate};
    let dir = tempfile::tempdir().unwrap();
    let params = BuiltinParams {
        resolution: 38,
        ..BuiltinParams::default()
    };
    let shapes = generate(&params).unwrap();
    let data = dir.path().join("b38");
    std::fs::create_dir_all(&data).unwrap();
    let mut vertices = 0;
    let mut csv = String::from("file,class\n");
    for (i, s) in shapes.iter().enumerate() {
        let name = format!("{i:02}.off");
        std::fs::write(
            data.join(&name),
            shapeprint::shape::off::write_mesh_off(&s.mesh),
        )
        .unwrap();
        csv.push_str(&format!("{name},{}\n", s.label.class));
        vertices += s.mesh.vertices.len();
    }
    std::fs::write(data.join("classes.csv"), csv).unwrap();
    let f = dir.path().join("b38.toml");
    std::fs::write(
        &f,
        "[experiment]\nname = \"b38\"\n[dataset]\npath = \"b38\"\nclasses = \"classes.csv\"\n\
         [operator]\nkind = \"lbo\"\nk = 300\n\
         [descriptor]\nkind = [\"hks\", \"wks\", \"iwks\", \"sihks\"]\n\
         [dictionary]\nsize = 16\ntraining = { models = 48, max_points_per_model = 400 }\n\
         [encoding]\nkind = \"fisher\"\n[distance]\nkind = \"emr\"\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let opts = RunOptions {
        cache_dir: dir.path().join("cache"),
        out_dir: Some(dir.path().join("out")),
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    let bytes = dir_bytes(&dir.path().join("cache"));
    let per_vertex = bytes as f64 / vertices as f64;
    eprintln!("{bytes} bytes for {vertices} vertices: {per_vertex:.0} B per vertex");
    assert!(per_vertex <= 1500.0, "{per_vertex:.0} B per vertex");
    let o = experiment::run(&e, &opts).unwrap();
    assert_eq!(o.computed_total(), 0);
}
