//! The timing table of a run (thesis Tables 5.13 / 7.12): a tiny retrieval run writes
//! timings.md / timings.csv and records the dataset-level times in its manifest; the
//! table's means agree with a recomputation from the manifest written here; and
//! `shapeprint report timings` rebuilds the same table from the run folder, also from a
//! manifest in the older layout (no `dataset_entries`, no `threads`) with `--cache`.

#[path = "common/primitives.rs"]
mod primitives;

use shapeprint::experiment::{self, LoadOptions, RunOptions};
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

/// 9 shapes, model ids 0..8: 3 ellipsoids, 3 tori, 3 cylinders.
fn dataset(dir: &Path) {
    primitives::dataset(
        dir,
        3,
        primitives::Resolution {
            torus: (16, 8),
            cylinder: (10, 8),
        },
    );
}

const EXPERIMENT: &str = r#"[experiment]
name = "tiny-timings"
tables = ["5.1", "5.13"]

[dataset]
path = "shapes"
classes = "classes.cla"

[operator]
kind = ["lbo", "klbo"]
k = 12

[descriptor]
kind = ["hks", "wks"]

[dictionary]
size = 3
training = { models = [[0, 1, 3, 4, 6, 7]] }

[encoding]
kind = ["fisher", "super-vector"]

[distance]
kind = "emr"

[evaluation]
resamples = 20
flips = 20
"#;

fn csv_table(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let head = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
        .collect();
    (head, rows)
}

fn cell_value(head: &[String], row: &[String], col: &str) -> f64 {
    let i = head
        .iter()
        .position(|h| h == col)
        .unwrap_or_else(|| panic!("no column {col} in {head:?}"));
    row[i]
        .parse()
        .unwrap_or_else(|_| panic!("{col}: {:?}", row[i]))
}

/// Mean seconds of the distinct `stage` keys of the cells matching `filter`, straight
/// from the manifest's JSON (independent of the library's table code).
fn manifest_mean(
    m: &serde_json::Value,
    stage: &str,
    filter: &dyn Fn(&serde_json::Value) -> bool,
) -> f64 {
    let mut keys = BTreeSet::new();
    for c in m["cells"].as_array().unwrap() {
        if !filter(&c["parameters"]) {
            continue;
        }
        match &c["keys"][stage] {
            serde_json::Value::String(k) => {
                keys.insert(k.clone());
            }
            serde_json::Value::Array(v) => {
                keys.extend(v.iter().map(|k| k.as_str().unwrap().to_string()));
            }
            other => panic!("{stage}: {other}"),
        }
    }
    let all: Vec<&serde_json::Value> = m["entries"]
        .as_array()
        .unwrap()
        .iter()
        .chain(m["dataset_entries"].as_array().unwrap())
        .collect();
    let secs: Vec<f64> = keys
        .iter()
        .map(|k| {
            all.iter()
                .find(|e| e["stage"] == stage && e["key"].as_str() == Some(k))
                .and_then(|e| e["seconds"].as_f64())
                .unwrap_or_else(|| panic!("no time for {stage} {k}"))
        })
        .collect();
    secs.iter().sum::<f64>() / secs.len() as f64
}

#[test]
fn a_run_writes_its_timing_table_and_report_timings_rebuilds_it() {
    let dir = tempfile::tempdir().unwrap();
    dataset(dir.path());
    let f = dir.path().join("exp.toml");
    std::fs::write(&f, EXPERIMENT).unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap_or_else(|errs| {
        panic!(
            "{}",
            errs.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("\n")
        )
    });
    let out = dir.path().join("run");
    let cache = dir.path().join("cache");
    let o = experiment::run(
        &e,
        &RunOptions {
            jobs: Some(2),
            cache_dir: cache.clone(),
            out_dir: Some(out.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    assert_eq!(o.threads, 2);

    // The manifest records the pool and every dataset-level node's time.
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["threads"], 2);
    let ds = m["dataset_entries"].as_array().unwrap();
    let count = |s: &str| ds.iter().filter(|x| x["stage"] == s).count();
    // 2 operators × 2 descriptors fits; 8 cells' distances and scores.
    assert_eq!(
        (count("dictionary"), count("distance"), count("score")),
        (4, 8, 8)
    );
    assert!(
        ds.iter()
            .all(|x| x["seconds"].as_f64().is_some_and(|s| s >= 0.0))
    );

    // summary.md names the thesis table and links the files.
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("Thesis Table 5.13 (per-stage timings): [timings.md](timings.md)"),
        "{summary}"
    );
    let md = std::fs::read_to_string(out.join("timings.md")).unwrap();
    assert!(md.starts_with("# tiny-timings — Thesis Table 5.13: per-stage timings"));
    assert!(md.contains("with --jobs 2, a pool of 2 thread(s)"), "{md}");

    // The table's means are the manifest's, recomputed here.
    let csv_text = std::fs::read_to_string(out.join("timings.csv")).unwrap();
    let (head, rows) = csv_table(&csv_text);
    assert_eq!(rows.len(), 2, "{csv_text}");
    let n = 9.0;
    for (row, op) in rows.iter().zip(["lbo", "klbo"]) {
        assert_eq!(
            (row[0].as_str(), row[1].as_str(), row[2].as_str()),
            ("shapes", op, "9")
        );
        assert_eq!(row[3], "0", "untimed");
        let is_op = |p: &serde_json::Value| p["operator"]["kind"] == op;
        let close = |col: &str, want: f64| {
            let got = cell_value(&head, row, col);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{op} {col}: {got} vs {want}"
            );
        };
        let opm = manifest_mean(&m, "operator", &is_op);
        let spm = manifest_mean(&m, "spectrum", &is_op);
        close("operator", opm);
        close("spectrum", spm);
        close("operator+spectrum", opm + spm);
        let mut desc_sum = 0.0;
        for d in ["hks", "wks"] {
            let x = manifest_mean(&m, "descriptor", &|p| {
                is_op(p) && p["descriptor"]["kind"] == d
            });
            close(&format!("descriptor:{d}"), x);
            desc_sum += x;
        }
        close(
            "dictionary:gmm per fit",
            manifest_mean(&m, "dictionary", &is_op),
        );
        close(
            "distance:emr per query",
            manifest_mean(&m, "distance", &is_op) / n,
        );
        for enc in ["fisher", "super-vector"] {
            let with_enc = |p: &serde_json::Value| is_op(p) && p["encoding"]["kind"] == enc;
            let em = manifest_mean(&m, "encoding", &with_enc);
            close(&format!("encoding:{enc}"), em);
            let q = manifest_mean(&m, "distance", &with_enc) / n;
            close(
                &format!("total:{enc}+emr"),
                n * (opm + spm + desc_sum + em + q),
            );
        }
    }

    // `report timings RUN_DIR --out DIR`: the same table from the run folder.
    let again = dir.path().join("again");
    let st = Command::new(BIN)
        .args(["report", "timings"])
        .arg(&out)
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert_eq!(
        std::fs::read(again.join("timings.csv")).unwrap(),
        csv_text.as_bytes()
    );
    assert_eq!(
        std::fs::read_to_string(again.join("timings.md")).unwrap(),
        md
    );

    // A manifest in the older layout: no dataset-level times, no thread count.
    let mut old = m.clone();
    old.as_object_mut().unwrap().remove("dataset_entries");
    old.as_object_mut().unwrap().remove("threads");
    let old_dir = dir.path().join("old");
    std::fs::create_dir_all(&old_dir).unwrap();
    let old_manifest = old_dir.join("manifest.json");
    std::fs::write(&old_manifest, serde_json::to_vec_pretty(&old).unwrap()).unwrap();
    let st = Command::new(BIN)
        .args(["report", "timings"])
        .arg(&old_manifest)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let old_csv = std::fs::read_to_string(old_dir.join("timings.csv")).unwrap();
    let (h2, r2) = csv_table(&old_csv);
    assert_eq!(h2, head);
    let i = head
        .iter()
        .position(|h| h == "distance:emr per query")
        .unwrap();
    assert_eq!(r2[0][i], "", "no distance time without dataset_entries");
    let j = head.iter().position(|h| h == "descriptor:hks").unwrap();
    assert_eq!(r2[0][j], rows[0][j]);
    let old_md = std::fs::read_to_string(old_dir.join("timings.md")).unwrap();
    assert!(
        old_md.contains("records no dataset-level times"),
        "{old_md}"
    );
    // ... and with --cache, the cache's provenance gives back every time.
    let st = Command::new(BIN)
        .args(["report", "timings"])
        .arg(&old_manifest)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert!(
        String::from_utf8_lossy(&st.stderr).contains("20 time(s) the manifest lacks filled"),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(old_dir.join("timings.csv")).unwrap(),
        csv_text
    );

    // Errors name the file.
    let st = Command::new(BIN)
        .args(["report", "timings"])
        .arg(dir.path().join("nope.json"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("nope.json"));
    std::fs::write(dir.path().join("bad.json"), "[1, 2]").unwrap();
    let st = Command::new(BIN)
        .args(["report", "timings"])
        .arg(dir.path().join("bad.json"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("bad.json") && err.contains("not a run manifest"),
        "{err}"
    );
}
