//! Property tests of the class CSV and file-name pattern readers, like the other
//! parsers': random and mutated bytes give `Ok` or `Err`, never a panic; a generated
//! dataset written as a CSV (columns in any order, extra quoted columns, `./` prefixes,
//! rows in any order) or named `<class><n>.off` reads back as exactly its classes.
//!
//! A longer run: `PROPTEST_CASES=20000 cargo test --test dataset_parsers_prop`.

#[path = "common/mutate.rs"]
mod mutate;

use mutate::mutate;
use proptest::prelude::*;
use shapeprint::dataset::truth::{from_csv, from_pattern, parse_class_csv};
use std::path::Path;

/// A dataset: file names `<class><n>.off` (n counting per class) and their classes.
fn dataset() -> impl Strategy<Value = Vec<(String, String)>> {
    prop::collection::vec(0usize..4, 1..30).prop_map(|cls| {
        let names = ["cat", "centaur", "dog", "horse"];
        let mut count = [0usize; 4];
        cls.into_iter()
            .map(|c| {
                let f = format!("{}{}.off", names[c], count[c]);
                count[c] += 1;
                (f, names[c].to_string())
            })
            .collect()
    })
}

fn check_truth(rows: &[(String, String)], names: &[String], classes: &[String], item: &[usize]) {
    for (k, n) in names.iter().enumerate() {
        let want = &rows.iter().find(|(f, _)| f == n).unwrap().1;
        assert_eq!(&classes[item[k]], want);
    }
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(rows) = parse_class_csv(&text, Path::new("c.csv"), "class") {
            let names: Vec<String> = rows.iter().map(|r| r.file.clone()).collect();
            let t = from_csv(&rows, Path::new("c.csv"), &names, false).unwrap();
            prop_assert_eq!(t.item_class.len(), names.len());
        }
    }

    #[test]
    fn mutated_csv_never_panics(
        ds in dataset(),
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 0..6),
    ) {
        let mut csv = String::from("file,class,pose\n");
        for (f, c) in &ds {
            csv.push_str(&format!("{f},{c},p\n"));
        }
        let bytes = mutate(csv.into_bytes(), &edits);
        let text = String::from_utf8_lossy(&bytes);
        let names: Vec<String> = ds.iter().map(|(f, _)| f.clone()).collect();
        if let Ok(rows) = parse_class_csv(&text, Path::new("c.csv"), "class")
            && let Ok(t) = from_csv(&rows, Path::new("c.csv"), &names, true)
        {
            prop_assert_eq!(t.item_class.len(), names.len());
            prop_assert!(t.item_class.iter().all(|&c| c < t.class_names.len()));
        }
    }

    #[test]
    fn a_written_csv_reads_back(
        ds in dataset(),
        class_first in any::<bool>(),
        dot in any::<bool>(),
        order in any::<u64>(),
    ) {
        let mut rows: Vec<&(String, String)> = ds.iter().collect();
        // Any row order.
        rows.sort_by_key(|(f, _)| blake3::hash(format!("{order}{f}").as_bytes()).to_hex().to_string());
        let mut csv = if class_first { "class,\"notes\",file\n" } else { "File,Class,notes\n" }.to_string();
        for (f, c) in &rows {
            let f = if dot { format!("./{f}") } else { f.clone() };
            let note = "\"a, \"\"quoted\"\" note\"";
            csv.push_str(&if class_first { format!("{c},{note},{f}\n") } else { format!("{f},{c},{note}\n") });
        }
        let parsed = parse_class_csv(&csv, Path::new("c.csv"), "class").unwrap();
        let names: Vec<String> = ds.iter().map(|(f, _)| f.clone()).collect();
        let t = from_csv(&parsed, Path::new("c.csv"), &names, false).unwrap();
        check_truth(&ds, &names, &t.class_names, &t.item_class);
        prop_assert!(t.poses.is_none());
    }

    #[test]
    fn a_pattern_recovers_the_classes(ds in dataset()) {
        let re = regex::Regex::new("^([a-z]+)[0-9]+").unwrap();
        let names: Vec<String> = ds.iter().map(|(f, _)| f.clone()).collect();
        let t = from_pattern(&re, &names).unwrap();
        check_truth(&ds, &names, &t.class_names, &t.item_class);
        // Classes in order of their first file.
        let mut seen: Vec<&str> = Vec::new();
        for (_, c) in &ds {
            if !seen.contains(&c.as_str()) {
                seen.push(c);
            }
        }
        prop_assert_eq!(t.class_names.iter().map(String::as_str).collect::<Vec<_>>(), seen);
    }

    #[test]
    fn random_patterns_and_names_never_panic(
        pattern in "[a-z0-9()^$.*+?]{0,12}",
        names in prop::collection::vec("[a-z0-9_.]{0,10}", 1..8),
    ) {
        if let Ok(re) = regex::Regex::new(&pattern)
            && let Ok(t) = from_pattern(&re, &names)
        {
            prop_assert_eq!(t.item_class.len(), names.len());
            prop_assert!(t.class_names.iter().all(|c| !c.is_empty()));
        }
    }
}
