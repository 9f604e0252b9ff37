//! The experiment commands through the binary: exit codes, SIGKILL safety, concurrent
//! runs on one cache, cache verify / ls / du / gc, plan --explain.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

struct Fx {
    dir: tempfile::TempDir,
}

impl Fx {
    fn new(n: usize, sleep_ms: u64) -> Fx {
        let dir = tempfile::tempdir().unwrap();
        let items = dir.path().join("data/items");
        std::fs::create_dir_all(&items).unwrap();
        for i in 1..=n {
            std::fs::write(items.join(format!("i{i:03}.txt")), format!("{i}\n")).unwrap();
        }
        std::fs::write(
            dir.path().join("exp.toml"),
            format!(
                "[experiment]\nname = \"k\"\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\n\
                 [square]\nsleep_ms = {sleep_ms}\n[scale]\nfactor = [0.5, 2.0]\n[sum]\npower = 2\n"
            ),
        )
        .unwrap();
        Fx { dir }
    }
    fn p(&self, s: &str) -> PathBuf {
        self.dir.path().join(s)
    }
    fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(BIN);
        c.args(args)
            .current_dir(self.dir.path())
            .env("SHAPEPRINT_DATA", self.p("data"))
            .env_remove("SHAPEPRINT_CACHE");
        c
    }
    fn run(&self, cache: &str, out: &str) -> std::process::Output {
        self.cmd(&[
            "run", "exp.toml", "-q", "--jobs", "2", "--cache", cache, "--out", out,
        ])
        .output()
        .unwrap()
    }
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout {}\nstderr {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn validate_exit_codes() {
    let fx = Fx::new(2, 0);
    ok(&fx.cmd(&["validate", "exp.toml"]).output().unwrap());
    // Absent dataset: exit 3.
    let o = fx
        .cmd(&[
            "validate",
            "exp.toml",
            "--data-root",
            "/nonexistent-shapeprint",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing dataset"));
    // Schema error: exit 1, message on stderr.
    std::fs::write(
        fx.p("bad.toml"),
        "[experiment]\npipeline = \"synthetic-test\"\nx = 1\n[dataset]\npath = \"items\"\n",
    )
    .unwrap();
    let o = fx
        .cmd(&["validate", "exp.toml", "bad.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.toml:3: experiment.x: unknown field"));
}

#[test]
fn run_plan_and_cache_commands() {
    let fx = Fx::new(3, 0);
    let o = fx
        .cmd(&["plan", "exp.toml", "--explain", "--cache", "c"])
        .output()
        .unwrap();
    ok(&o);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("2 cell(s)"), "{s}");
    assert!(s.contains("cell 0: scale.factor=0.5"), "{s}");
    assert!(
        s.contains("stage square       v1: 3 entries, 0 cached, 3 to compute"),
        "{s}"
    );
    assert!(s.contains(": not cached"), "{s}");
    ok(&fx.run("c", "r"));
    let o = fx
        .cmd(&["plan", "exp.toml", "--cache", "c"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("stage sum          v1: 2 entries, 2 cached, 0 to compute")
    );
    let o = fx.cmd(&["cache", "ls", "--cache", "c"]).output().unwrap();
    ok(&o);
    // 3 load + 3 square + 6 scale + 2 sum.
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 14);
    let o = fx.cmd(&["cache", "du", "--cache", "c"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("total"));
    ok(&fx
        .cmd(&["cache", "verify", "--cache", "c"])
        .output()
        .unwrap());
    // gc keeping this experiment deletes nothing; another experiment's entries go.
    std::fs::write(
        fx.p("other.toml"),
        "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\n[sum]\npower = 3\n",
    )
    .unwrap();
    ok(&fx
        .cmd(&["run", "other.toml", "-q", "--cache", "c", "--out", "r2"])
        .output()
        .unwrap());
    let o = fx
        .cmd(&["cache", "gc", "exp.toml", "--cache", "c"])
        .output()
        .unwrap();
    ok(&o);
    // other.toml's own: scale factor 1 (3 entries) and its sum (1).
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("deleted 4 entries"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let o = fx
        .cmd(&["run", "exp.toml", "--cache", "c", "--out", "r3"])
        .output()
        .unwrap();
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sum: 2 total, 2 cached, 0 computed"), "{err}");
    // Flip a byte: verify fails, run recomputes, verify passes.
    let entry = std::fs::read_dir(fx.p("c/square"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let f = std::fs::read_dir(&entry)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let mut b = std::fs::read(&f).unwrap();
    let n = b.len();
    b[n - 2] ^= 0xff;
    std::fs::write(&f, &b).unwrap();
    let o = fx
        .cmd(&["cache", "verify", "--cache", "c"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("checksum mismatch"));
    let o = fx
        .cmd(&["plan", "exp.toml", "--explain", "--cache", "c"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("corrupt entry"));
    // Plain run needs no square value (everything downstream is cached), so force it.
    std::fs::remove_dir_all(fx.p("c/sum")).unwrap();
    std::fs::remove_dir_all(fx.p("c/scale")).unwrap();
    let o = fx.run("c", "r4");
    ok(&o);
    ok(&fx
        .cmd(&["cache", "verify", "--cache", "c"])
        .output()
        .unwrap());
    assert_eq!(
        std::fs::read(fx.p("r/scores.csv")).unwrap(),
        std::fs::read(fx.p("r4/scores.csv")).unwrap()
    );
}

#[test]
fn failed_item_gives_nonzero_exit_and_lists_it() {
    let fx = Fx::new(3, 0);
    std::fs::write(fx.p("data/items/i002.txt"), "two").unwrap();
    let o = fx.run("c", "r");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 failure(s):"), "{err}");
    assert!(err.contains("i002.txt [load]: "), "{err}");
}

fn random_delay_ms(lo: u64, hi: u64, salt: u64) -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    let mut r = shapeprint::rng::Rng::seed_from(nanos ^ salt);
    lo + r.below((hi - lo) as usize) as u64
}

#[test]
fn sigkill_then_rerun_is_byte_identical_and_cache_verifies() {
    let fx = Fx::new(24, 25);
    // Reference, uninterrupted, on its own cache.
    ok(&fx.run("ref-cache", "ref"));
    let reference = std::fs::read(fx.p("ref/scores.csv")).unwrap();
    for round in 0..3u64 {
        let mut child = fx
            .cmd(&[
                "run", "exp.toml", "-q", "--jobs", "2", "--cache", "c", "--out", "r",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let delay = random_delay_ms(20, 300, round);
        std::thread::sleep(std::time::Duration::from_millis(delay));
        child.kill().unwrap(); // SIGKILL on Unix
        let _ = child.wait();
        let v = fx
            .cmd(&["cache", "verify", "--cache", "c"])
            .output()
            .unwrap();
        assert!(
            v.status.success(),
            "after kill at {delay} ms: {}",
            String::from_utf8_lossy(&v.stdout)
        );
    }
    ok(&fx.run("c", "r"));
    assert_eq!(std::fs::read(fx.p("r/scores.csv")).unwrap(), reference);
    ok(&fx
        .cmd(&["cache", "verify", "--cache", "c"])
        .output()
        .unwrap());
}

#[test]
fn two_concurrent_runs_on_one_cache_both_succeed() {
    let fx = Fx::new(16, 5);
    let spawn = |out: &str| {
        fx.cmd(&[
            "run", "exp.toml", "-q", "--jobs", "2", "--cache", "shared", "--out", out,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
    };
    let a = spawn("a");
    let b = spawn("b");
    ok(&a.wait_with_output().unwrap());
    ok(&b.wait_with_output().unwrap());
    let sa = std::fs::read(fx.p("a/scores.csv")).unwrap();
    assert_eq!(sa, std::fs::read(fx.p("b/scores.csv")).unwrap());
    ok(&fx.run("solo", "s"));
    assert_eq!(sa, std::fs::read(fx.p("s/scores.csv")).unwrap());
    ok(&fx
        .cmd(&["cache", "verify", "--cache", "shared"])
        .output()
        .unwrap());
}

#[test]
fn shard_runs_then_plain_run_finds_them() {
    let fx = Fx::new(6, 0);
    for i in 0..2 {
        let s = format!("{i}/2");
        ok(&fx
            .cmd(&["run", "exp.toml", "-q", "--cache", "c", "--shard", &s])
            .output()
            .unwrap());
    }
    let o = fx
        .cmd(&["run", "exp.toml", "--cache", "c", "--out", "r"])
        .output()
        .unwrap();
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("square: 6 total, 6 cached, 0 computed"),
        "{err}"
    );
    assert!(err.contains("sum: 2 total, 0 cached, 2 computed"), "{err}");
    let o = fx
        .cmd(&["run", "exp.toml", "--shard", "2/2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "clap rejects a bad shard");
}

#[test]
fn help_explains_the_commands() {
    let o = Command::new(BIN).args(["run", "--help"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--jobs",
        "--fail-fast",
        "--cache",
        "--out",
        "--data-root",
        "--shard",
    ] {
        assert!(s.contains(flag), "{flag} missing from: {s}");
    }
    let o = Command::new(BIN)
        .args(["cache", "--help"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for c in ["ls", "du", "verify", "gc"] {
        assert!(s.contains(c), "{s}");
    }
}

#[allow(dead_code)]
fn _p(_: &Path) {}
