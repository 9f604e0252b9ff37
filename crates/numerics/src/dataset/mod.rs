//! Datasets as folders of shape files: which files a dataset holds and in what order
//! (natural order of the file names), their ground truth (`truth`: classes and poses
//! from a PSB class file, a CSV or a file-name pattern, checked before anything is
//! computed), and an overview of what a run will meet (`info`).

pub mod builtin;
pub mod info;
pub mod truth;

use crate::io_util::PathError;
use std::path::{Path, PathBuf};

pub use truth::{ClassSource, GroundTruth, IdSource, PoseSource, TruthError, TruthSpec, model_id};

/// The file extensions shape readers accept (lower case).
pub const SHAPE_EXTENSIONS: &[&str] = &["off", "obj", "ply"];

/// One piece of a file name for natural ordering: text, or a number compared by value.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum NamePart {
    Text(String),
    /// (value, digit count): `T01` and `T1` stay distinct and ordered.
    Number(u128, usize),
}

/// Natural ordering key of a file name: runs of digits compare by value.
pub fn natural_key(name: &str) -> Vec<NamePart> {
    let mut out = Vec::new();
    let mut text = String::new();
    let mut digits = String::new();
    for ch in name.chars() {
        if ch.is_ascii_digit() {
            if !text.is_empty() {
                out.push(NamePart::Text(std::mem::take(&mut text)));
            }
            digits.push(ch);
        } else {
            if !digits.is_empty() {
                out.push(number_part(&std::mem::take(&mut digits)));
            }
            text.push(ch);
        }
    }
    if !digits.is_empty() {
        out.push(number_part(&digits));
    }
    if !text.is_empty() {
        out.push(NamePart::Text(text));
    }
    out
}

fn number_part(digits: &str) -> NamePart {
    // More than 38 digits: compare such runs as text (still a total order).
    match digits.parse::<u128>() {
        Ok(v) => NamePart::Number(v, digits.len()),
        Err(_) => NamePart::Text(digits.to_string()),
    }
}

/// The files of `folder` (not its subfolders) whose extension is one of `extensions`
/// (lower case, compared case-insensitively), in natural order of their names (`T2`
/// before `T10`), so numbered files come in model-id order.
pub fn list_files(folder: &Path, extensions: &[&str]) -> Result<Vec<PathBuf>, PathError> {
    let rd = std::fs::read_dir(folder).map_err(|e| PathError::new(folder, e))?;
    let mut paths: Vec<PathBuf> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|x| {
                    extensions.contains(&x.to_string_lossy().to_lowercase().as_str())
                })
        })
        .collect();
    paths.sort_by_cached_key(|p| natural_key(&file_name(p)));
    Ok(paths)
}

/// A path's file name as text (empty for a path without one).
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_puts_numbers_in_value_order() {
        let mut names = vec!["T10.off", "T2.off", "T1.off", "T100.off", "T0.off", "a.off"];
        names.sort_by_key(|n| natural_key(n));
        assert_eq!(
            names,
            ["T0.off", "T1.off", "T2.off", "T10.off", "T100.off", "a.off"]
        );
        let mut padded = vec!["item10.txt", "item02.txt", "item01.txt"];
        padded.sort_by_key(|n| natural_key(n));
        assert_eq!(padded, ["item01.txt", "item02.txt", "item10.txt"]);
    }
}
