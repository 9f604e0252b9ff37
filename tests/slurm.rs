//! `shapeprint slurm` against a real single-node Slurm (tests/slurm/start.sh starts one;
//! `.ci/run` does). Where no Slurm answers, the cluster tests print why and pass; the
//! dry-run tests need no Slurm.
//!
//! The experiment is the small built-in dataset (12 shapes), 4 array tasks.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

const EXPERIMENT: &str = "[experiment]\nname = \"small\"\n[dataset]\nbuiltin = \"creatures-small\"\n\
[operator]\nk = 20\n[descriptor]\nkind = [\"hks\", \"wks\"]\n[dictionary]\nsize = 4\n\
training = { models = 12, max_points_per_model = 100 }\n[distance]\nkind = \"euclidean\"\n\
[evaluation]\nresamples = 20\nflips = 20\n";

/// Whether a Slurm controller answers and a node is up; prints why not.
fn slurm_up() -> bool {
    let ok = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).to_string())
        .is_some_and(|s| s.contains("idle") || s.contains("mix") || s.contains("alloc"));
    if !ok {
        eprintln!(
            "SKIPPED: no Slurm answers here (sinfo absent or no node up); \
             start one with tests/slurm/start.sh (root, Debian) to run the Slurm tests"
        );
    }
    ok
}

struct Fx {
    dir: tempfile::TempDir,
}

impl Fx {
    fn new() -> Fx {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("small.toml"), EXPERIMENT).unwrap();
        Fx { dir }
    }
    fn p(&self, s: &str) -> PathBuf {
        self.dir.path().join(s)
    }
    fn run(&self, args: &[&str]) -> Output {
        Command::new(BIN)
            .args(args)
            .current_dir(self.dir.path())
            .env_remove("SHAPEPRINT_CACHE")
            .output()
            .unwrap()
    }
    fn submit(&self, extra: &[&str]) -> Output {
        let mut a = vec![
            "slurm",
            "submit",
            "small.toml",
            "--tasks",
            "4",
            "--cache",
            "cache",
            "--out",
            "out",
        ];
        a.extend_from_slice(extra);
        let o = self.run(&a);
        assert!(o.status.success(), "{}", text(&o));
        o
    }
    fn submissions(&self) -> Vec<serde_json::Value> {
        let mut v: Vec<serde_json::Value> = std::fs::read_dir(self.p("out/slurm/submissions"))
            .map(|rd| {
                rd.flatten()
                    .map(|e| serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap())
                    .collect()
            })
            .unwrap_or_default();
        v.sort_by_key(|s| s["unix_time"].as_u64());
        v
    }
    /// The scores of a plain local run on its own cache.
    fn local_scores(&self) -> String {
        let o = self.run(&[
            "run",
            "small.toml",
            "--cache",
            "local-cache",
            "--out",
            "local",
            "-q",
        ]);
        assert!(o.status.success(), "{}", text(&o));
        std::fs::read_to_string(self.p("local/scores.csv")).unwrap()
    }
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn job_ids(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .filter(|l| l.starts_with("submitted "))
        .filter_map(|l| l.split_whitespace().nth(3).map(str::to_string))
        .collect()
}

/// Poll squeue until none of the jobs is queued or running.
fn wait(ids: &[String]) {
    let t0 = Instant::now();
    loop {
        let o = Command::new("squeue")
            .args(["-h", "-o", "%i", "-j", &ids.join(",")])
            .output()
            .unwrap();
        let s = String::from_utf8_lossy(&o.stdout);
        if !o.status.success() || s.trim().is_empty() {
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "jobs {ids:?} still queued after 10 minutes:\n{s}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// `manifest.json`'s per-item entries: ((stage, file name), computed_by).
fn origins(manifest: &Path) -> Vec<((String, String), String)> {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    m["entries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let file = Path::new(e["file"].as_str().unwrap())
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            (
                (e["stage"].as_str().unwrap().to_string(), file),
                e["computed_by"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect()
}

/// Creatures-small files are 00.off .. 11.off: the item index is the number.
fn shard_of_file(file: &str) -> usize {
    let n: usize = file.trim_end_matches(".off").parse().unwrap();
    n % 4
}

const ARRAY_STAGES: [&str; 3] = ["load", "operator", "spectrum"];

#[test]
fn submit_equals_a_local_run_and_the_array_computed_every_shape() {
    if !slurm_up() {
        return;
    }
    let fx = Fx::new();
    let o = fx.submit(&[]);
    let ids = job_ids(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(ids.len(), 2, "{}", text(&o));
    wait(&ids);
    let scores = std::fs::read_to_string(fx.p("out/scores.csv")).unwrap_or_else(|e| {
        panic!(
            "no scores.csv ({e}); final log: {:?}",
            fx.p("out/slurm/logs")
        )
    });
    assert_eq!(scores, fx.local_scores(), "cluster and local scores differ");

    let arr = &ids[0];
    let by = origins(&fx.p("out/manifest.json"));
    let mut n = 0;
    for ((stage, file), who) in &by {
        if ARRAY_STAGES.contains(&stage.as_str()) {
            assert_eq!(
                who,
                &format!("slurm {arr}_{}", shard_of_file(file)),
                "{stage} of {file}"
            );
            n += 1;
        } else {
            assert_eq!(who, &format!("slurm {}", ids[1]), "{stage} of {file}");
        }
    }
    // 12 shapes × (load, operator, spectrum). The descriptors are not stored: the final
    // job computed them from the array's spectra.
    assert_eq!(n, 12 * 3);

    // Resubmitting a finished experiment submits nothing.
    let before = fx.submissions().len();
    let o = fx.submit(&[]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("nothing to submit"), "{}", text(&o));
    assert!(job_ids(&out).is_empty());
    assert_eq!(fx.submissions().len(), before);
}

#[test]
fn a_killed_task_costs_only_its_own_shapes() {
    if !slurm_up() {
        return;
    }
    let fx = Fx::new();
    // Held, so that one task can be cancelled before it runs.
    let o = fx.submit(&["--", "--hold"]);
    let ids = job_ids(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(ids.len(), 2, "{}", text(&o));
    let (arr, fin) = (&ids[0], &ids[1]);

    // While the run is in flight, plan and status read the cache and the queue.
    let p = fx.run(&["plan", "small.toml", "--cache", "cache"]);
    assert!(p.status.success(), "{}", text(&p));
    let s = fx.run(&[
        "slurm",
        "status",
        "small.toml",
        "--cache",
        "cache",
        "--out",
        "out",
    ]);
    let st = String::from_utf8_lossy(&s.stdout).to_string();
    assert!(s.status.success(), "{}", text(&s));
    let row = |stage: &str, st: &str| -> Vec<usize> {
        st.lines()
            .find(|l| l.split_whitespace().next() == Some(stage))
            .unwrap_or_else(|| panic!("no {stage} row in\n{st}"))
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect()
    };
    // total, done, running, queued, failed, missing
    assert_eq!(row("spectrum", &st), vec![12, 0, 0, 12, 0, 0], "{st}");

    let c = Command::new("scancel")
        .arg(format!("{arr}_2"))
        .status()
        .unwrap();
    assert!(c.success());
    let r = Command::new("scontrol")
        .args(["release", arr, fin])
        .status()
        .unwrap();
    assert!(r.success());
    wait(&ids);

    // The final job reports the cancelled task's shapes as failed, like a local run.
    let log = std::fs::read_to_string(fx.p(&format!("out/slurm/logs/final-{fin}.out"))).unwrap();
    let failures = std::fs::read_to_string(fx.p("out/failures.csv")).unwrap();
    let failed: Vec<&str> = failures.lines().skip(1).collect();
    assert_eq!(failed.len(), 3, "{failures}\n{log}");
    for f in &failed {
        assert!(f.starts_with("load,"), "{f}");
        assert!(f.contains(&format!("array task {arr}_2")), "{f}");
    }
    for name in ["02.off", "06.off", "10.off"] {
        assert!(failures.contains(name), "{failures}");
    }
    let s = fx.run(&[
        "slurm",
        "status",
        "small.toml",
        "--cache",
        "cache",
        "--out",
        "out",
    ]);
    let st = String::from_utf8_lossy(&s.stdout).to_string();
    assert_eq!(row("spectrum", &st), vec![12, 9, 0, 0, 3, 0], "{st}");

    // Resubmitting computes exactly the cancelled task's shapes.
    let o = fx.submit(&[]);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        out.contains("3 shape(s) to compute in 1 of 4 shard(s)"),
        "{out}"
    );
    let ids2 = job_ids(&out);
    assert_eq!(ids2.len(), 2, "{out}");
    wait(&ids2);
    assert_eq!(
        std::fs::read_to_string(fx.p("out/scores.csv")).unwrap(),
        fx.local_scores()
    );
    // The complete run's report has no failures (the earlier list is gone).
    assert!(!fx.p("out/failures.csv").exists());
    for ((stage, file), who) in origins(&fx.p("out/manifest.json")) {
        if !ARRAY_STAGES.contains(&stage.as_str()) {
            continue;
        }
        let shard = shard_of_file(&file);
        let want = if shard == 2 {
            format!("slurm {}_2", ids2[0])
        } else {
            format!("slurm {arr}_{shard}")
        };
        assert_eq!(who, want, "{stage} of {file}");
    }
}

#[test]
fn dry_run_writes_readable_scripts_and_submits_nothing() {
    let fx = Fx::new();
    let o = fx.submit(&[
        "--dry-run",
        "--partition",
        "short",
        "--time",
        "00:30:00",
        "--mem",
        "2G",
        "--cpus-per-task",
        "2",
        "--array-parallelism",
        "3",
        "--",
        "--account=lab",
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("dry run: nothing submitted"), "{out}");
    assert!(fx.submissions().is_empty());
    let items = std::fs::read_to_string(fx.p("out/slurm/items.sbatch")).unwrap();
    let fin = std::fs::read_to_string(fx.p("out/slurm/final.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-3%3",
        "#SBATCH --partition=short",
        "#SBATCH --time=00:30:00",
        "#SBATCH --mem=2G",
        "#SBATCH --cpus-per-task=2",
        "--shard \"$SLURM_ARRAY_TASK_ID/4\"",
        "RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"",
        BIN,
    ] {
        assert!(
            items.contains(want),
            "items.sbatch lacks {want:?}:\n{items}"
        );
    }
    assert!(fin.contains("slurm finish"), "{fin}");
    assert!(
        fin.contains("--array-job \"${SHAPEPRINT_SLURM_ARRAY:-}\""),
        "{fin}"
    );
    assert!(out.contains("--account=lab"), "{out}");
    // Both are valid shell.
    for s in ["out/slurm/items.sbatch", "out/slurm/final.sbatch"] {
        let st = Command::new("bash")
            .arg("-n")
            .arg(fx.p(s))
            .status()
            .unwrap();
        assert!(st.success(), "{s} is not valid bash");
    }
    // Cached shapes leave their shards out: cache one shard, plan again.
    let o = fx.run(&[
        "run",
        "small.toml",
        "--cache",
        "cache",
        "--shard",
        "1/4",
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = fx.submit(&["--dry-run"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("9 shape(s) to compute in 3 of 4 shard(s)"),
        "{out}"
    );
    let items = std::fs::read_to_string(fx.p("out/slurm/items.sbatch")).unwrap();
    assert!(items.contains("#SBATCH --array=0,2-3\n"), "{items}");
}

#[test]
fn bad_options_are_named() {
    let fx = Fx::new();
    let o = fx.run(&["slurm", "submit", "small.toml", "--tasks", "0", "--dry-run"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--tasks"),
        "{}",
        text(&o)
    );
    let o = fx.run(&["slurm", "submit", "missing.toml", "--dry-run"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("missing.toml"),
        "{}",
        text(&o)
    );
}

#[test]
fn two_submissions_at_once_share_the_cache_and_agree() {
    if !slurm_up() {
        return;
    }
    let fx = Fx::new();
    // Two submissions of one experiment before either runs: both arrays compute the
    // same entries into one cache, publishing by rename.
    let a = fx.submit(&["--", "--hold"]);
    let b = fx.submit(&["--", "--hold"]);
    let mut ids = job_ids(&String::from_utf8_lossy(&a.stdout));
    ids.extend(job_ids(&String::from_utf8_lossy(&b.stdout)));
    assert_eq!(ids.len(), 4, "{}\n{}", text(&a), text(&b));
    let r = Command::new("scontrol")
        .arg("release")
        .args(&ids)
        .status()
        .unwrap();
    assert!(r.success());
    wait(&ids);
    for fin in [&ids[1], &ids[3]] {
        let log =
            std::fs::read_to_string(fx.p(&format!("out/slurm/logs/final-{fin}.out"))).unwrap();
        assert!(!log.contains("failure"), "{log}");
    }
    assert_eq!(
        std::fs::read_to_string(fx.p("out/scores.csv")).unwrap(),
        fx.local_scores()
    );
    // No entry is corrupt.
    let v = fx.run(&["cache", "verify", "--cache", "cache"]);
    assert!(v.status.success(), "{}", text(&v));
}
