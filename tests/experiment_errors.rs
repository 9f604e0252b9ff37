//! Every bad-input case of the experiment schema has a message naming the file, the
//! key path, the line and what was expected.

use shapeprint::experiment::{self, ExperimentError, LoadOptions};

fn errors(body: &str) -> (tempfile::TempDir, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("items")).unwrap();
    std::fs::write(dir.path().join("items/a.txt"), "1").unwrap();
    let f = dir.path().join("bad.toml");
    std::fs::write(&f, body).unwrap();
    let errs = match experiment::load(&f, &LoadOptions::default()) {
        Ok(e) => panic!("accepted: {e:?}"),
        Err(errs) => errs.iter().map(|e| e.to_string()).collect(),
    };
    (dir, errs)
}

const HEAD: &str = "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\n";

fn one(body: &str) -> String {
    let (_d, e) = errors(&format!("{HEAD}{body}"));
    assert_eq!(e.len(), 1, "{e:?}");
    e[0].clone()
}

#[test]
fn unknown_key_names_file_key_line_and_expected() {
    let m = one("[square]\noffset = 1.0\nofset = 2.0\n");
    assert!(m.contains("bad.toml:7: square.ofset:"), "{m}");
    assert!(m.contains("unknown field `ofset`"), "{m}");
    assert!(m.contains("offset"), "expected keys listed: {m}");
}

#[test]
fn unknown_key_in_a_keys_claimed_section() {
    // [scale] is read by a stage claiming exactly `factor` and `noise`.
    let m = one("[scale]\nfactr = 2.0\n");
    assert!(m.contains("bad.toml:6: scale.factr:"), "{m}");
    assert!(m.contains("factor"), "{m}");
}

#[test]
fn wrong_type_names_key_and_expected_type() {
    let m = one("[scale]\nfactor = \"big\"\n");
    assert!(m.contains("bad.toml:6: scale.factor:"), "{m}");
    assert!(
        m.contains("invalid type: string \"big\", expected f64"),
        "{m}"
    );
}

#[test]
fn wrong_type_inside_an_axis_names_the_element() {
    let m = one("[sum]\npower = [1, \"two\"]\n");
    assert!(m.contains("bad.toml:6: sum.power:"), "{m}");
    assert!(m.contains("expected i32"), "{m}");
}

#[test]
fn wrong_type_in_a_list_valued_parameter() {
    let m = one("[sum]\nweights = [[1.0, \"x\"]]\n");
    assert!(m.contains("bad.toml:6: sum.weights[1]:"), "{m}");
    assert!(m.contains("expected f64"), "{m}");
}

#[test]
fn impossible_value_names_key_value_and_range() {
    let m = one("[scale]\nfactor = 0.0\n");
    assert!(m.contains("bad.toml:6: scale.factor:"), "{m}");
    assert!(
        m.contains("impossible value: got 0.0, expected a finite non-zero number"),
        "{m}"
    );
    let m = one("[sum]\npower = [1,\n 9]\n");
    assert!(m.contains("bad.toml:7: sum.power:"), "{m}");
    assert!(m.contains("got 9, expected an integer in 0..=8"), "{m}");
}

#[test]
fn missing_class_file_is_an_error_naming_key_and_path() {
    let (_d, e) = errors(
        "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\nclasses = \"test.cla\"\n",
    );
    assert_eq!(e.len(), 1, "{e:?}");
    assert!(
        e[0].contains("bad.toml:5: dataset.classes: file"),
        "{}",
        e[0]
    );
    assert!(e[0].contains("items/test.cla does not exist"), "{}", e[0]);
}

#[test]
fn missing_dataset_is_a_finding_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("e.toml");
    std::fs::write(
        &f,
        "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"shrec10\"\nclasses = \"test.cla\"\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    assert_eq!(e.missing.len(), 1);
    assert!(matches!(
        e.missing[0],
        ExperimentError::MissingDataset { .. }
    ));
    let m = e.missing[0].to_string();
    assert!(m.contains("e.toml:4: dataset.path: dataset folder"), "{m}");
    assert!(m.contains("shrec10 does not exist"), "{m}");
    assert!(m.contains("the experiment file's folder"), "{m}");
    // With a data root that has it, it is present.
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir(root.path().join("shrec10")).unwrap();
    std::fs::write(root.path().join("shrec10/test.cla"), "PSB 1\n").unwrap();
    let e = experiment::load(
        &f,
        &LoadOptions {
            data_root: Some(root.path().to_path_buf()),
        },
    )
    .unwrap();
    assert!(e.missing.is_empty());
    assert_eq!(
        e.datasets[0].folder.as_ref().unwrap(),
        &root.path().join("shrec10")
    );
}

#[test]
fn unknown_section_lists_the_sections() {
    let m = one("[descriptr]\nkind = \"hks\"\n");
    assert!(m.contains("bad.toml:5: descriptr: unknown section"), "{m}");
    assert!(m.contains("square"), "{m}");
}

#[test]
fn unknown_key_in_experiment_and_dataset() {
    let (_d, e) = errors(
        "[experiment]\npipeline = \"synthetic-test\"\nnmae = \"x\"\n[dataset]\npath = \"items\"\n",
    );
    assert!(
        e[0].contains("bad.toml:3: experiment.nmae: unknown field `nmae`"),
        "{e:?}"
    );
    let (_d, e) = errors(
        "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\nclases = \"a\"\n",
    );
    assert!(
        e[0].contains("bad.toml:5: dataset.clases: unknown field `clases`"),
        "{e:?}"
    );
}

#[test]
fn syntax_error_has_line_and_column() {
    let (_d, e) = errors("[experiment]\nname = \"x\n");
    assert!(e[0].contains("bad.toml:2:"), "{e:?}");
    assert!(e[0].contains("TOML syntax error"), "{e:?}");
}

#[test]
fn empty_axis_is_rejected_with_the_list_rule() {
    let m = one("[sum]\npower = []\n");
    assert!(m.contains("bad.toml:6: sum.power: empty list"), "{m}");
    assert!(m.contains("[[...]]"), "{m}");
}

#[test]
fn exclude_that_matches_nothing_is_an_error() {
    let m = one("[sum]\npower = [1, 2]\n[[exclude]]\nsum = { power = 3 }\n");
    assert!(
        m.contains("bad.toml:8: exclude[0].sum.power: matches no cell"),
        "{m}"
    );
}

#[test]
fn bad_seed_and_pipeline() {
    let (_d, e) = errors(
        "[experiment]\npipeline = \"synthetic-test\"\nseed = [1, -2]\n[dataset]\npath = \"items\"\n",
    );
    assert!(
        e[0].contains("bad.toml:3: experiment.seed: expected a non-negative integer"),
        "{e:?}"
    );
    let (_d, e) = errors("[experiment]\npipeline = \"nope\"\n[dataset]\npath = \"items\"\n");
    assert!(
        e[0].contains("bad.toml:2: experiment.pipeline: unknown pipeline `nope`"),
        "{e:?}"
    );
}

#[test]
fn dataset_needs_path_or_builtin_and_builtin_must_exist() {
    let (_d, e) = errors("[experiment]\npipeline = \"synthetic-test\"\n[dataset]\nname = \"x\"\n");
    assert!(
        e[0].contains("dataset: expected exactly one of `path`"),
        "{e:?}"
    );
    let (_d, e) =
        errors("[experiment]\npipeline = \"synthetic-test\"\n[dataset]\nbuiltin = \"zoo\"\n");
    assert!(
        e[0].contains("bad.toml:4: dataset.builtin: unknown built-in dataset `zoo`"),
        "{e:?}"
    );
    let (_d, e) = errors("[experiment]\npipeline = \"synthetic-test\"\n");
    assert!(e[0].contains("dataset: missing section"), "{e:?}");
}

#[test]
fn override_and_variant_with_unknown_sections() {
    let (_d, e) = errors(
        "[experiment]\npipeline = \"synthetic-test\"\n[dataset]\npath = \"items\"\n[dataset.override.sqare]\noffset = 1.0\n",
    );
    assert!(
        e[0].contains("dataset.override.sqare: unknown section"),
        "{e:?}"
    );
    let m = one("[[variant]]\ndataset = \"nope\"\n");
    assert!(
        m.contains("bad.toml:6: variant[0].dataset: no dataset is named `nope`"),
        "{m}"
    );
}

#[test]
fn report_compare_axis_must_be_an_axis() {
    let m = one("[report]\ncompare = [{ axis = \"sum.power\", base = 1, score = \"sum\" }]\n");
    assert!(
        m.contains("report.compare[0].axis: `sum.power` is not an axis"),
        "{m}"
    );
}

#[test]
fn errors_in_several_cells_are_reported_once() {
    let (_d, e) = errors(&format!(
        "{HEAD}[sum]\npower = [1, 2, 3]\n[scale]\nfactor = \"x\"\n"
    ));
    assert_eq!(e.len(), 1, "{e:?}");
}

#[test]
fn bad_table_labels_name_experiment_tables() {
    let body = |tables: &str| {
        format!(
            "[experiment]\npipeline = \"synthetic-test\"\ntables = {tables}\n[dataset]\npath = \"items\"\n"
        )
    };
    let (_d, e) = errors(&body("[\"4.1\", \"Table 4.2\", \"fig-3\"]"));
    assert_eq!(e.len(), 2, "{e:?}");
    assert!(
        e[0].contains(
            "bad.toml:3: experiment.tables[1]: got \"Table 4.2\", expected a thesis table number"
        ),
        "{e:?}"
    );
    assert!(
        e[1].contains("experiment.tables[2]: got \"fig-3\""),
        "{e:?}"
    );
    // Not a list of strings: the key is named too.
    let (_d, e) = errors(&body("\"4.1\""));
    assert!(e[0].contains("bad.toml:3: experiment.tables"), "{e:?}");
    assert!(e[0].contains("expected a sequence"), "{e:?}");
    let (_d, e) = errors(&body("[4.1]"));
    assert!(e[0].contains("experiment.tables"), "{e:?}");
    assert!(e[0].contains("expected a string"), "{e:?}");
}
