//! Engine guarantees on the `synthetic-test` fixture pipeline (load → square → scale →
//! sum), asserted by counters and bytes.

use shapeprint::experiment::plan::{MissReason, Status};
use shapeprint::experiment::{self, LoadOptions, RunOptions, RunOutcome};
use std::path::{Path, PathBuf};

struct Fx {
    dir: tempfile::TempDir,
}

impl Fx {
    /// A dataset folder `items/` with files holding 1..=n.
    fn new(n: usize) -> Fx {
        let dir = tempfile::tempdir().unwrap();
        let items = dir.path().join("items");
        std::fs::create_dir(&items).unwrap();
        for i in 1..=n {
            std::fs::write(items.join(format!("item{i:02}.txt")), format!("{i}\n")).unwrap();
        }
        Fx { dir }
    }
    fn path(&self, p: &str) -> PathBuf {
        self.dir.path().join(p)
    }
    fn exp(&self, body: &str) -> experiment::Experiment {
        let text = format!(
            "[experiment]\nname = \"t\"\npipeline = \"synthetic-test\"\n\n[dataset]\npath = \"items\"\n\n{body}"
        );
        let f = self.path("exp.toml");
        std::fs::write(&f, text).unwrap();
        match experiment::load(&f, &LoadOptions::default()) {
            Ok(e) => e,
            Err(errs) => panic!("{errs:?}"),
        }
    }
    fn run(&self, e: &experiment::Experiment, jobs: usize, out: &str) -> RunOutcome {
        self.run_with(e, jobs, out, None)
    }
    fn run_with(
        &self,
        e: &experiment::Experiment,
        jobs: usize,
        out: &str,
        shard: Option<(usize, usize)>,
    ) -> RunOutcome {
        let opts = RunOptions {
            jobs: Some(jobs),
            fail_fast: false,
            cache_dir: self.path("cache"),
            out_dir: Some(self.path(out)),
            shard,
            progress: false,
            ..Default::default()
        };
        experiment::run(e, &opts).unwrap()
    }
    fn read(&self, p: &str) -> Vec<u8> {
        std::fs::read(self.path(p)).unwrap()
    }
}

fn counts(o: &RunOutcome, stage: &str) -> (usize, usize) {
    let s = o.stage(stage).unwrap();
    (s.computed, s.cached)
}

fn scores(fx: &Fx, out: &str) -> String {
    String::from_utf8(fx.read(&format!("{out}/scores.csv"))).unwrap()
}

#[test]
fn values_are_the_hand_computed_ones() {
    let fx = Fx::new(3);
    let e = fx.exp("[square]\noffset = 1.0\n[scale]\nfactor = 0.5\n[sum]\npower = 2\n");
    let o = fx.run(&e, 1, "r");
    assert!(o.failures.is_empty());
    // items 1,2,3 → (x+1)² = 4, 9, 16 → ·0.5 = 2, 4.5, 8 → squares 4 + 20.25 + 64.
    let s = scores(&fx, "r");
    let header: Vec<&str> = s.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = s.lines().nth(1).unwrap().split(',').collect();
    let col = |n: &str| row[header.iter().position(|h| *h == n).unwrap()];
    assert_eq!(col("sum"), "88.25");
    assert_eq!(col("count"), "3");
    assert_eq!(col("square.offset"), "1.0");
    assert_eq!(col("scale.factor"), "0.5");
    assert_eq!(col("sum.power"), "2");
    assert_eq!(fx.read("r/values/cell-0.txt"), b"88.25\n");
}

#[test]
fn second_run_computes_nothing() {
    let fx = Fx::new(5);
    let e = fx.exp("[scale]\nfactor = [1.0, 2.0]\n");
    let a = fx.run(&e, 2, "r1");
    assert_eq!(counts(&a, "load"), (5, 0));
    assert_eq!(counts(&a, "square"), (5, 0));
    assert_eq!(counts(&a, "scale"), (10, 0));
    assert_eq!(counts(&a, "sum"), (2, 0));
    let b = fx.run(&e, 2, "r2");
    assert_eq!(b.computed_total(), 0, "{:?}", b.stats);
    assert_eq!(counts(&b, "sum"), (0, 2));
    assert_eq!(counts(&b, "load"), (0, 5));
    assert_eq!(fx.read("r1/scores.csv"), fx.read("r2/scores.csv"));
}

#[test]
fn changing_a_downstream_parameter_recomputes_nothing_upstream() {
    let fx = Fx::new(4);
    fx.run(&fx.exp("[sum]\npower = 1\n"), 2, "r");
    let o = fx.run(&fx.exp("[sum]\npower = 2\n"), 2, "r");
    assert_eq!(counts(&o, "load").0, 0);
    assert_eq!(counts(&o, "square").0, 0);
    assert_eq!(counts(&o, "scale").0, 0);
    assert_eq!(counts(&o, "sum").0, 1);
    let o = fx.run(&fx.exp("[scale]\nfactor = 3.0\n"), 2, "r");
    assert_eq!(counts(&o, "load").0, 0);
    assert_eq!(counts(&o, "square").0, 0);
    assert_eq!(counts(&o, "scale").0, 4);
    assert_eq!(counts(&o, "sum").0, 1);
}

#[test]
fn shared_prefixes_are_computed_once() {
    let fx = Fx::new(3);
    let e = fx.exp("[scale]\nfactor = [1.0, 2.0]\n[sum]\npower = [1, 2, 3]\n");
    assert_eq!(e.cells.len(), 6);
    let o = fx.run(&e, 2, "r");
    assert_eq!(counts(&o, "square").0, 3);
    assert_eq!(counts(&o, "scale").0, 6);
    assert_eq!(counts(&o, "sum").0, 6);
    assert_eq!(scores(&fx, "r").lines().count(), 7);
}

#[test]
fn thread_count_does_not_change_outputs() {
    let fx = Fx::new(9);
    let e = fx.exp("[scale]\nfactor = [0.1, 0.7]\nnoise = true\n[sum]\npower = [1, 3]\n");
    fx.run(&e, 1, "j1");
    std::fs::remove_dir_all(fx.path("cache")).unwrap();
    fx.run(&e, 2, "j2");
    assert_eq!(fx.read("j1/scores.csv"), fx.read("j2/scores.csv"));
    assert_eq!(fx.read("j1/summary.md"), fx.read("j2/summary.md"));
    for c in 0..4 {
        let p = format!("values/cell-{c}.txt");
        assert_eq!(fx.read(&format!("j1/{p}")), fx.read(&format!("j2/{p}")));
    }
}

fn entries(fx: &Fx, stage: &str) -> Vec<PathBuf> {
    let c = shapeprint::experiment::cache::Cache::existing(&fx.path("cache"));
    c.list()
        .unwrap()
        .into_iter()
        .filter(|e| e.stage == stage)
        .map(|e| e.path)
        .collect()
}

#[test]
fn corrupt_entries_are_detected_and_recomputed() {
    let fx = Fx::new(4);
    let e = fx.exp("[sum]\npower = 2\n");
    fx.run(&e, 2, "a");
    // Flip one payload byte of a `scale` entry, truncate the `sum` entry.
    let sc = entries(&fx, "scale");
    let mut b = std::fs::read(&sc[0]).unwrap();
    let last = b.len() - 1;
    b[last] ^= 0x20;
    std::fs::write(&sc[0], &b).unwrap();
    let su = entries(&fx, "sum");
    let b = std::fs::read(&su[0]).unwrap();
    std::fs::write(&su[0], &b[..b.len() - 3]).unwrap();
    let o = fx.run(&e, 2, "b");
    assert_eq!(o.corrupt.len(), 2, "{:?}", o.corrupt);
    assert!(o.corrupt.iter().any(|m| m.contains("checksum")));
    assert!(o.corrupt.iter().any(|m| m.contains("truncated")));
    assert_eq!(counts(&o, "sum").0, 1);
    assert_eq!(counts(&o, "scale").0, 1);
    assert_eq!(counts(&o, "square").0, 0);
    assert_eq!(fx.read("a/scores.csv"), fx.read("b/scores.csv"));
    let c = shapeprint::experiment::cache::Cache::existing(&fx.path("cache"));
    for en in c.list().unwrap() {
        assert!(c.verify(&en).is_ok(), "{:?}", en.path);
    }
}

#[test]
fn failed_item_is_listed_others_are_cached() {
    let fx = Fx::new(4);
    std::fs::write(fx.path("items/item03.txt"), "three\n").unwrap();
    let e = fx.exp("");
    let o = fx.run(&e, 2, "r");
    assert_eq!(o.failures.len(), 1);
    let f = &o.failures[0];
    assert_eq!(f.stage, "load");
    assert!(f.file.as_ref().unwrap().ends_with("items/item03.txt"));
    assert!(f.reason.contains("expected a number"), "{}", f.reason);
    assert_eq!(counts(&o, "load").0, 3);
    assert_eq!(counts(&o, "square").0, 3);
    assert_eq!(o.stage("square").unwrap().skipped, 1);
    // The dataset-level stage needs every item: it does not run, and the run says why.
    assert!(o.stage("sum").is_none());
    let why = o.stopped.as_deref().unwrap_or_default();
    assert!(why.contains("on_failure = \"exclude\""), "{why}");
    assert!(
        fx.read("r/failures.csv")
            .starts_with(b"stage,dataset,file,reason")
    );
    // Fixed: only that item (and what depends on it) is computed.
    std::fs::write(fx.path("items/item03.txt"), "3\n").unwrap();
    let e = fx.exp("");
    let o = fx.run(&e, 2, "r");
    assert!(o.failures.is_empty());
    assert_eq!(counts(&o, "load").0, 1);
    assert_eq!(counts(&o, "square").0, 1);
    assert_eq!(counts(&o, "sum").0, 1);
}

#[test]
fn fail_fast_stops() {
    let fx = Fx::new(4);
    std::fs::write(fx.path("items/item01.txt"), "x\n").unwrap();
    let e = fx.exp("");
    let opts = RunOptions {
        jobs: Some(1),
        fail_fast: true,
        cache_dir: fx.path("cache"),
        out_dir: Some(fx.path("r")),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.aborted);
    assert_eq!(o.failures.len(), 1);
    // Nothing after the first stage ran.
    assert_eq!(o.stats.len(), 1);
}

#[test]
fn shards_fill_the_cache_for_a_plain_run() {
    let fx = Fx::new(7);
    let e = fx.exp("[scale]\nfactor = [1.0, 2.0]\n");
    let a = fx.run_with(&e, 1, "x", Some((0, 3)));
    // Items 0, 3, 6.
    assert_eq!(counts(&a, "load").0, 3);
    assert_eq!(counts(&a, "scale").0, 6);
    assert!(a.stage("sum").is_none());
    assert!(!fx.path("x").exists(), "a shard writes no report");
    fx.run_with(&e, 1, "x", Some((1, 3)));
    fx.run_with(&e, 1, "x", Some((2, 3)));
    let o = fx.run(&e, 2, "r");
    assert_eq!(counts(&o, "load").0, 0);
    assert_eq!(counts(&o, "square").0, 0);
    assert_eq!(counts(&o, "scale").0, 0);
    assert_eq!(counts(&o, "sum").0, 2);
}

#[test]
fn explain_gives_the_miss_reasons() {
    let fx = Fx::new(3);
    let status = |e: &experiment::Experiment| {
        let (plan, st) = experiment::exec::explain(e, &fx.path("cache"), true).unwrap();
        let by = |name: &str| -> Vec<Status> {
            let s = e.pipeline.stage_index(name).unwrap();
            plan.by_stage[s].iter().map(|&id| st[id].clone()).collect()
        };
        (by("load"), by("square"), by("scale"), by("sum"))
    };
    let e = fx.exp("[square]\noffset = 1.0\n");
    let (l, _, _, su) = status(&e);
    assert!(l.iter().all(|s| *s == Status::Miss(MissReason::NotCached)));
    assert_eq!(su, vec![Status::Miss(MissReason::NotCached)]);
    fx.run(&e, 2, "r");
    let (l, sq, _, _) = status(&e);
    assert!(l.iter().chain(&sq).all(|s| *s == Status::Cached));
    let e2 = fx.exp("[square]\noffset = 2.0\n");
    let (l, sq, sc, _) = status(&e2);
    assert!(l.iter().all(|s| *s == Status::Cached));
    assert!(sq.iter().all(|s| *s
        == Status::Miss(MissReason::ParamsChanged {
            key: "square.offset".into()
        })));
    assert!(sc.iter().all(|s| *s
        == Status::Miss(MissReason::InputChanged {
            input: "square".into()
        })));
    // A changed source file.
    std::fs::write(fx.path("items/item02.txt"), "20\n").unwrap();
    let e3 = fx.exp("[square]\noffset = 1.0\n");
    let (l, _, _, _) = status(&e3);
    assert_eq!(l[0], Status::Cached);
    assert_eq!(
        l[1],
        Status::Miss(MissReason::InputChanged {
            input: "@source".into()
        })
    );
    // Corrupt entry.
    let p = entries(&fx, "sum");
    std::fs::write(&p[0], b"garbage").unwrap();
    std::fs::write(fx.path("items/item02.txt"), "2\n").unwrap();
    let e4 = fx.exp("[square]\noffset = 1.0\n");
    let (_, _, _, su) = status(&e4);
    assert!(
        matches!(&su[0], Status::Miss(MissReason::CorruptEntry { .. })),
        "{su:?}"
    );
    // Algorithm version: a record left by version 0 of the stage.
    let c = shapeprint::experiment::cache::Cache::existing(&fx.path("cache"));
    let (plan, _) = experiment::exec::explain(&e4, &fx.path("cache"), false).unwrap();
    let s = e4.pipeline.stage_index("sum").unwrap();
    let n = &plan.nodes[plan.by_stage[s][0]];
    let mut rec = c.read_record("sum", &n.identity).unwrap();
    rec.algorithm_version = 0;
    c.write_record(&n.identity, &rec).unwrap();
    std::fs::remove_file(&p[0]).unwrap();
    let (_, _, _, su) = status(&e4);
    assert_eq!(
        su[0],
        Status::Miss(MissReason::AlgorithmVersion { from: 0, to: 1 })
    );
}

#[test]
fn seeds_are_an_axis_and_aggregate() {
    let fx = Fx::new(3);
    let text = "[scale]\nnoise = true\n";
    let f = fx.path("exp.toml");
    std::fs::write(
        &f,
        format!(
            "[experiment]\nname = \"t\"\npipeline = \"synthetic-test\"\nseed = [1, 2, 3]\n[dataset]\npath = \"items\"\n{text}"
        ),
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    assert_eq!(e.cells.len(), 3);
    assert_eq!(e.axes, vec!["experiment.seed".to_string()]);
    let o = fx.run(&e, 2, "r");
    // Seed-independent stages are shared by the seeds.
    assert_eq!(counts(&o, "square").0, 3);
    assert_eq!(counts(&o, "scale").0, 9);
    let agg = String::from_utf8(fx.read("r/scores-by-seed.csv")).unwrap();
    assert_eq!(agg.lines().count(), 2, "{agg}");
    assert!(agg.lines().next().unwrap().contains("sum mean,sum sd"));
    assert!(agg.lines().nth(1).unwrap().contains(",3,"), "{agg}");
}

#[test]
fn exclude_variant_and_overrides_shape_the_grid() {
    let fx = Fx::new(2);
    std::fs::create_dir(fx.path("more")).unwrap();
    std::fs::write(fx.path("more/a.txt"), "10").unwrap();
    let f = fx.path("g.toml");
    std::fs::write(
        &f,
        r#"
[experiment]
pipeline = "synthetic-test"

[[dataset]]
name = "small"
path = "items"

[[dataset]]
name = "more"
path = "more"
[dataset.override.square]
offset = 5.0

[scale]
factor = [1.0, 2.0]

[sum]
power = [1, 2]

[[exclude]]
scale = { factor = 2.0 }
sum = { power = 2 }

[[variant]]
dataset = "small"
scale = { factor = 10.0 }
sum = { power = 3, weights = [[0.5, 2.0]] }
"#,
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    // Per dataset 4 - 1 excluded = 3 cells; plus one variant cell for `small`.
    assert_eq!(e.cells.len(), 7);
    assert_eq!(e.name, "g");
    assert_eq!(e.axes[0], "dataset");
    let fx2 = &fx;
    let o = fx2.run(&e, 2, "r");
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    let s = scores(&fx, "r");
    // Variant: weights 0.5, 2.0 on 10·(1)², 10·(2)²  → 0.5·1000 + 2·64000.
    assert!(s.contains(",128500,"), "{s}");
    // Override: `more` has offset 5: (10+5)² = 225.
    let more_rows: Vec<&str> = s.lines().filter(|l| l.contains(",more,")).collect();
    assert_eq!(more_rows.len(), 3);
    assert!(more_rows.iter().all(|r| r.contains(",5.0,")));
    assert!(more_rows[0].contains(",225,"), "{s}");
}

#[test]
fn compare_table_gives_relative_change() {
    let fx = Fx::new(2);
    let e = fx.exp(
        "[scale]\nfactor = [1.0, 3.0]\n[report]\ncompare = [{ axis = \"scale.factor\", base = 1.0, score = \"sum\" }]\n",
    );
    fx.run(&e, 1, "r");
    let t = String::from_utf8(fx.read("r/compare-scale_factor-sum.csv")).unwrap();
    // sum = 1 + 4 = 5 at factor 1, 15 at factor 3: +200 %.
    assert!(t.lines().nth(1).unwrap().ends_with(",3.0,5,15,200"), "{t}");
}

#[test]
fn manifest_has_the_documented_fields() {
    let fx = Fx::new(2);
    let e = fx.exp("");
    fx.run(&e, 1, "r");
    let m: serde_json::Value = serde_json::from_slice(&fx.read("r/manifest.json")).unwrap();
    assert_eq!(m["schema_version"], 1);
    assert_eq!(m["crate_version"], env!("CARGO_PKG_VERSION"));
    assert!(m["git"].get("commit").is_some());
    let stages = m["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 4);
    for s in stages {
        assert!(s["stage"].is_string());
        assert!(s["computed"].is_u64() && s["cached"].is_u64() && s["seconds"].is_f64());
    }
    assert_eq!(m["cells"][0]["keys"]["sum"].as_str().unwrap().len(), 64);
    assert_eq!(m["cells"][0]["keys"]["load"].as_array().unwrap().len(), 2);
    assert_eq!(m["cells"][0]["parameters"]["sum"]["power"], 1);
}

#[allow(dead_code)]
fn _unused(_: &Path) {}
