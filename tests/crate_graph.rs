//! The crate graph: `cargo metadata` must show exactly the edges ARCHITECTURE.md draws
//! (its "Crate graph" block), and every edge must point down that block's order (each
//! crate is listed after every crate it depends on). An upward import then fails twice:
//! it cannot compile without a new edge, and a new edge fails here.

use std::collections::BTreeSet;
use std::process::Command;

/// The block of ARCHITECTURE.md between these lines: `crate -> dep, dep` per line,
/// bottom layer first.
const BEGIN: &str = "<!-- crate graph: begin -->";
const END: &str = "<!-- crate graph: end -->";

fn documented() -> Vec<(String, Vec<String>)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/ARCHITECTURE.md");
    let text = std::fs::read_to_string(path).unwrap();
    let start = text
        .find(BEGIN)
        .expect("ARCHITECTURE.md has the crate graph block");
    let end = text.find(END).expect("the crate graph block ends");
    text[start + BEGIN.len()..end]
        .lines()
        .filter_map(|l| l.split_once("->"))
        .map(|(krate, deps)| {
            let deps = deps
                .split(',')
                .map(str::trim)
                .filter(|d| !d.is_empty())
                .map(String::from)
                .collect();
            (krate.trim().to_string(), deps)
        })
        .collect()
}

/// Every workspace package's dependencies on workspace packages (all kinds: normal,
/// build and dev), from `cargo metadata`.
fn actual() -> Graph {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let members: BTreeSet<String> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d["name"].as_str().unwrap().to_string())
                .filter(|d| members.contains(d))
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

type Graph = Vec<(String, BTreeSet<String>)>;

fn as_graph(doc: &[(String, Vec<String>)]) -> Graph {
    doc.iter()
        .map(|(k, v)| (k.clone(), v.iter().cloned().collect()))
        .collect()
}

/// What disagrees: an edge of the block that points up its order, a crate missing from
/// either side, an edge of `cargo metadata` the block lacks or the reverse.
fn violations(doc: &Graph, actual: &Graph) -> Vec<String> {
    let order: Vec<&str> = doc.iter().map(|(k, _)| k.as_str()).collect();
    let mut out = Vec::new();
    for (rank, (k, deps)) in doc.iter().enumerate() {
        for d in deps {
            if !order[..rank].contains(&d.as_str()) {
                out.push(format!(
                    "ARCHITECTURE.md: {k} -> {d} points up (or to an unlisted crate)"
                ));
            }
        }
    }
    for (k, deps) in actual {
        match doc.iter().find(|(d, _)| d == k) {
            None => out.push(format!("{k} is a workspace member the block does not list")),
            Some((_, want)) if want != deps => out.push(format!(
                "{k}: cargo metadata has {deps:?}, ARCHITECTURE.md has {want:?}"
            )),
            Some(_) => {}
        }
    }
    for (k, _) in doc {
        if !actual.iter().any(|(a, _)| a == k) {
            out.push(format!("{k} is listed but is not a workspace member"));
        }
    }
    out
}

#[test]
fn cargo_metadata_shows_the_documented_crate_graph() {
    let doc = as_graph(&documented());
    assert!(doc.len() >= 5, "the block lists the layer crates: {doc:?}");
    let found = violations(&doc, &actual());
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn an_upward_edge_is_caught() {
    let doc = as_graph(&documented());
    let (bottom, top) = (doc[0].0.clone(), doc[doc.len() - 1].0.clone());
    // An import of the top crate from the bottom one, as cargo metadata would show it.
    let mut actual = doc.clone();
    actual[0].1.insert(top.clone());
    let found = violations(&doc, &actual);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains(&bottom), "{found:?}");
    // The same edge drawn in the block: it points up.
    let found = violations(&actual, &actual);
    assert!(found.iter().any(|v| v.contains("points up")), "{found:?}");
}
