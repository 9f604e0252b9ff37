//! Pose labels: one label per model (per matrix row), from a text file or from file
//! names by a regular expression.
//!
//! Text file: one label per line, line k labelling matrix row k (rows as fixed by the
//! class file and `--order`); surrounding whitespace is trimmed, trailing empty lines are
//! ignored, an empty line before the last label is an error.
//!
//! File names: one file name per line in the same row order; the label is the regex's
//! named group `pose` if it has one, else its first group, else the whole match.

use regex::Regex;
use std::path::{Path, PathBuf};

/// Pose labels of the rows of a matrix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Poses {
    /// Distinct labels in order of first appearance.
    pub names: Vec<String>,
    /// Index into `names` of each row.
    pub row_pose: Vec<usize>,
}

impl Poses {
    /// Build from one label per row.
    pub fn from_labels<S: AsRef<str>>(labels: &[S]) -> Self {
        let mut names: Vec<String> = Vec::new();
        let mut index = std::collections::HashMap::new();
        let row_pose = labels
            .iter()
            .map(|l| {
                let l = l.as_ref();
                *index.entry(l.to_string()).or_insert_with(|| {
                    names.push(l.to_string());
                    names.len() - 1
                })
            })
            .collect();
        Poses { names, row_pose }
    }

    /// Number of rows labelled.
    pub fn len(&self) -> usize {
        self.row_pose.len()
    }

    /// Whether no row is labelled.
    pub fn is_empty(&self) -> bool {
        self.row_pose.is_empty()
    }
}

/// A pose file or pose regex problem, naming the file and line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{}: {kind}", .path.display(), .line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct PoseError {
    pub path: PathBuf,
    /// 1-based line, when one line is at fault.
    pub line: Option<usize>,
    pub kind: PoseErrorKind,
}

/// What is wrong with the pose labels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PoseErrorKind {
    #[error("empty pose label")]
    EmptyLabel,
    #[error(
        "{found} pose labels, but the class file has {expected} models (one label per model, in matrix row order)"
    )]
    Count { found: usize, expected: usize },
    #[error("file name {name:?} does not match the pose regex {regex:?}")]
    NoMatch { name: String, regex: String },
    #[error("file is not valid UTF-8 text")]
    NotText,
}

fn lines_trimmed(text: &str) -> Vec<&str> {
    let mut lines: Vec<&str> = text.lines().map(str::trim).collect();
    while lines.last().is_some_and(|l| l.is_empty()) {
        lines.pop();
    }
    lines
}

/// Parse a pose file (one label per line) for `n` models.
pub fn parse_pose_labels(text: &str, path: &Path, n: usize) -> Result<Poses, PoseError> {
    let err = |line, kind| PoseError {
        path: path.to_path_buf(),
        line,
        kind,
    };
    let lines = lines_trimmed(text);
    if let Some(i) = lines.iter().position(|l| l.is_empty()) {
        return Err(err(Some(i + 1), PoseErrorKind::EmptyLabel));
    }
    if lines.len() != n {
        return Err(err(
            None,
            PoseErrorKind::Count {
                found: lines.len(),
                expected: n,
            },
        ));
    }
    Ok(Poses::from_labels(&lines))
}

/// Pose labels from a list of file names (one per line) and a regex.
pub fn parse_pose_names(
    text: &str,
    path: &Path,
    regex: &Regex,
    n: usize,
) -> Result<Poses, PoseError> {
    let err = |line, kind| PoseError {
        path: path.to_path_buf(),
        line,
        kind,
    };
    let lines = lines_trimmed(text);
    let has_named = regex.capture_names().any(|c| c == Some("pose"));
    let mut labels = Vec::new();
    for (i, name) in lines.iter().enumerate() {
        let caps = regex.captures(name).ok_or_else(|| {
            err(
                Some(i + 1),
                PoseErrorKind::NoMatch {
                    name: name.to_string(),
                    regex: regex.as_str().to_string(),
                },
            )
        })?;
        let m = if has_named {
            caps.name("pose")
        } else {
            caps.get(1).or_else(|| caps.get(0))
        };
        let label = m.map(|m| m.as_str()).unwrap_or("");
        if label.is_empty() {
            return Err(err(Some(i + 1), PoseErrorKind::EmptyLabel));
        }
        labels.push(label.to_string());
    }
    if labels.len() != n {
        return Err(err(
            None,
            PoseErrorKind::Count {
                found: labels.len(),
                expected: n,
            },
        ));
    }
    Ok(Poses::from_labels(&labels))
}

/// Decode a pose file's bytes as text.
pub fn as_text<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a str, PoseError> {
    std::str::from_utf8(bytes).map_err(|_| PoseError {
        path: path.to_path_buf(),
        line: None,
        kind: PoseErrorKind::NotText,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_from_text() {
        let p = parse_pose_labels("a\n b \na\nc\n\n", Path::new("p.txt"), 4).unwrap();
        assert_eq!(p.names, vec!["a", "b", "c"]);
        assert_eq!(p.row_pose, vec![0, 1, 0, 2]);
    }

    #[test]
    fn text_errors() {
        let e = parse_pose_labels("a\n\nb\n", Path::new("p.txt"), 3).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.to_string().starts_with("p.txt:2:"), "{e}");
        let e = parse_pose_labels("a\nb\n", Path::new("p.txt"), 3).unwrap_err();
        assert!(e.to_string().contains("2 pose labels") && e.to_string().contains("3 models"));
    }

    #[test]
    fn labels_from_names() {
        let names = "m/dog_seated.off\nm/dog_default.off\nm/cat_seated.off\n";
        let re = Regex::new(r"_(?P<pose>[a-z]+)\.off$").unwrap();
        let p = parse_pose_names(names, Path::new("l"), &re, 3).unwrap();
        assert_eq!(p.names, vec!["seated", "default"]);
        assert_eq!(p.row_pose, vec![0, 1, 0]);
        let re1 = Regex::new(r"_([a-z]+)\.").unwrap();
        assert_eq!(parse_pose_names(names, Path::new("l"), &re1, 3).unwrap(), p);
        let bad = Regex::new(r"_x\.off$").unwrap();
        let e = parse_pose_names(names, Path::new("l"), &bad, 3).unwrap_err();
        assert_eq!(e.line, Some(1));
        assert!(e.to_string().contains("m/dog_seated.off"));
    }
}
