//! The ground truth of a dataset folder: the class (and pose) of every shape file, from
//! one of three sources, checked before anything is computed.
//!
//! - **PSB class file** (`classes = "classes.cla"`): models are named by number, and a
//!   file's model id is the last run of digits in its stem (`T12.off` → 12). Every file
//!   needs an id, no two files may share one, every file's id must be listed, and every
//!   listed id must have a file (unless the dataset is declared a subset, or `limit`
//!   keeps only part of the folder).
//! - **CSV** (`classes = "classes.csv"`): a header row naming the columns `file` and
//!   `class` (any order; a `pose` column gives pose labels; other columns are ignored),
//!   then one row per shape file, named relative to the dataset folder. Every file must
//!   have exactly one row; a row naming no file of the folder is an error unless the
//!   dataset is a subset.
//! - **Pattern** (`classes = { pattern = "REGEX" }`): the first capture group of the
//!   regular expression matched against each file's stem is its class.
//!
//! Model ids of the CSV and pattern forms are the files' numbers when every file has one
//! and no two share it, else the files' positions in natural order (`IdSource`). Classes
//! appear in the order of their first file in natural order (the CSV form and the
//! pattern form alike), so the result does not depend on the CSV's row order.
//!
//! Poses: a text file (`poses = "poses.txt"`, line `id + 1` labels model `id`), a pattern
//! (`poses = { pattern = "REGEX" }`: the named group `pose`, else the first group, else
//! the whole match, of each stem), or the CSV's `pose` column.
//!
//! The parsers take text and return typed errors naming the file, line or key; only
//! [`resolve`] reads files.

use crate::io_util::PathError;
use crate::shape::classes::{
    Assignment, ClaError, Class, ClassFile, DISTRACTOR, Order, ReadClaError, read_cla,
};
use crate::shape::poses::{PoseError, Poses, as_text, parse_pose_labels};
use regex::Regex;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where the classes come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClassSource {
    /// A PSB `.cla` file (by model id).
    Cla(PathBuf),
    /// A CSV with a `file` column and a class column (`class` unless another is named;
    /// optionally `pose`).
    Csv { path: PathBuf, column: String },
    /// A regular expression whose first capture group of a file's stem is its class.
    Pattern(String),
}

impl ClassSource {
    /// The source a `classes = "FILE"` value names: `.csv` files are CSV, anything else a
    /// PSB class file.
    pub fn from_file(path: PathBuf) -> Self {
        let csv = path
            .extension()
            .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("csv"));
        if csv {
            ClassSource::Csv {
                path,
                column: DEFAULT_CLASS_COLUMN.to_string(),
            }
        } else {
            ClassSource::Cla(path)
        }
    }

    /// The file it reads, if any.
    pub fn file(&self) -> Option<&Path> {
        match self {
            ClassSource::Cla(p) | ClassSource::Csv { path: p, .. } => Some(p),
            ClassSource::Pattern(_) => None,
        }
    }

    /// How it is shown to a user (`classes.cla`, `f.csv column subject`, `pattern '^([a-z]+)'`).
    pub fn describe(&self) -> String {
        match self {
            ClassSource::Cla(p) => p.display().to_string(),
            ClassSource::Csv { path, column } if column == DEFAULT_CLASS_COLUMN => {
                path.display().to_string()
            }
            ClassSource::Csv { path, column } => format!("{} column {column}", path.display()),
            ClassSource::Pattern(r) => format!("pattern {r:?}"),
        }
    }
}

/// The class column of a class CSV unless another is named.
pub const DEFAULT_CLASS_COLUMN: &str = "class";

/// Where the pose labels come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PoseSource {
    /// One label per line, line `id + 1` for model `id`.
    File(PathBuf),
    /// The named group `pose`, else the first group, else the whole match of each stem.
    Pattern(String),
}

impl PoseSource {
    /// The file it reads, if any.
    pub fn file(&self) -> Option<&Path> {
        match self {
            PoseSource::File(p) => Some(p),
            PoseSource::Pattern(_) => None,
        }
    }

    /// How it is shown to a user.
    pub fn describe(&self) -> String {
        match self {
            PoseSource::File(p) => p.display().to_string(),
            PoseSource::Pattern(r) => format!("pattern {r:?}"),
        }
    }
}

/// How the model ids of a dataset's files were assigned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdSource {
    /// The last number of each file's stem.
    FileNames,
    /// The position of each file in natural order (some file has no number, or two share one).
    FileOrder,
}

/// The ground truth of a dataset's files, in the files' (natural) order.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// The classes (a class named `-1` is a distractor).
    pub class_names: Vec<String>,
    /// Class index of each file.
    pub item_class: Vec<usize>,
    /// Model id of each file.
    pub item_id: Vec<u64>,
    pub ids: IdSource,
    /// Pose labels of the files, if a pose source was given (or the CSV has a `pose` column).
    pub poses: Option<Poses>,
}

impl GroundTruth {
    /// The assignment of matrix rows (the files, in order) to classes.
    pub fn assignment(&self) -> Assignment {
        Assignment {
            class_names: self.class_names.clone(),
            distractor: self.class_names.iter().map(|n| n == DISTRACTOR).collect(),
            row_class: self.item_class.clone(),
            row_model: self.item_id.clone(),
            order: Order::Id,
        }
    }

    /// Keep only the files with `keep[i]` (classes stay, possibly empty).
    pub fn retain(&mut self, keep: &[bool]) {
        let kept = |v: &[usize]| -> Vec<usize> {
            v.iter()
                .zip(keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        };
        self.item_class = kept(&self.item_class);
        self.item_id = self
            .item_id
            .iter()
            .zip(keep)
            .filter(|(_, k)| **k)
            .map(|(x, _)| *x)
            .collect();
        if let Some(p) = &self.poses {
            let labels: Vec<&str> = kept(&p.row_pose)
                .into_iter()
                .map(|k| p.names[k].as_str())
                .collect();
            self.poses = Some(Poses::from_labels(&labels));
        }
    }

    /// Number of files in each class.
    pub fn class_sizes(&self) -> Vec<usize> {
        let mut sizes = vec![0; self.class_names.len()];
        for &c in &self.item_class {
            sizes[c] += 1;
        }
        sizes
    }

    /// The classes as a PSB class file (models by id, classes in order, ids in file
    /// order), for contest use. Class names must be one non-empty word each.
    pub fn class_file(&self) -> Result<ClassFile, TruthError> {
        if let Some(name) = self
            .class_names
            .iter()
            .find(|n| n.is_empty() || n.chars().any(char::is_whitespace))
        {
            return Err(TruthError::ClassNameNotWord { name: name.clone() });
        }
        let mut classes: Vec<Class> = self
            .class_names
            .iter()
            .map(|n| Class {
                name: n.clone(),
                parent: "0".into(),
                models: Vec::new(),
            })
            .collect();
        for (&c, &id) in self.item_class.iter().zip(&self.item_id) {
            classes[c].models.push(id);
        }
        Ok(ClassFile {
            classes,
            n_models: self.item_id.len(),
        })
    }
}

/// A ground-truth problem, naming the file, line or files at fault and what to do.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error(transparent)]
    Io(#[from] PathError),
    #[error(transparent)]
    Cla(#[from] ClaError),
    #[error(transparent)]
    Pose(#[from] PoseError),
    #[error("{}: not valid UTF-8 text", .path.display())]
    NotText { path: PathBuf },
    #[error("{key}: invalid regular expression {regex:?}: {reason}")]
    BadRegex {
        key: &'static str,
        regex: String,
        reason: String,
    },
    #[error(
        "{key}: the regular expression {regex:?} has no capture group; the first group's text is the class, e.g. '^([a-z]+)[0-9]+'"
    )]
    NoGroup { key: &'static str, regex: String },
    #[error("{file}: the stem does not match {key} {regex:?}")]
    NoMatch {
        key: &'static str,
        regex: String,
        file: String,
    },
    #[error("{file}: {key} {regex:?} captures an empty label")]
    EmptyLabel {
        key: &'static str,
        regex: String,
        file: String,
    },
    #[error(
        "{file}: no model id in the file name, but the class file {} names models by number; use a CSV (file,class) or a pattern as dataset.classes",
        .classes.display()
    )]
    NoModelId { file: String, classes: PathBuf },
    #[error(
        "{first} and {second} both have model id {id} (the last number of the file name), so the class file {} cannot tell them apart; name the classes with a CSV (file,class) or a pattern (classes = {{ pattern = '^([a-z]+)[0-9]+' }}) instead",
        .classes.display()
    )]
    DuplicateId {
        id: u64,
        first: String,
        second: String,
        classes: PathBuf,
    },
    #[error(
        "{}: {count} file(s) whose model id the class file does not list: {}",
        .classes.display(), .files.join(", ")
    )]
    NotListed {
        classes: PathBuf,
        count: usize,
        /// The first few, as `name (id N)`.
        files: Vec<String>,
    },
    #[error(
        "{}: {count} listed model id(s) match no file of the dataset: {}; set `subset = true` in the dataset section if the folder holds only part of the class file's models",
        .classes.display(), .ids.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
    )]
    UnmatchedIds {
        classes: PathBuf,
        count: usize,
        /// The first few.
        ids: Vec<u64>,
    },
    #[error("{}:{line}: {kind}", .path.display())]
    Csv {
        path: PathBuf,
        /// 1-based line (the header is line 1).
        line: usize,
        kind: CsvErrorKind,
    },
    #[error(
        "{}: {count} row(s) name files that are not in the dataset folder: {}; set `subset = true` in the dataset section if the folder holds only part of them",
        .path.display(), .files.join(", ")
    )]
    CsvUnmatched {
        path: PathBuf,
        count: usize,
        /// The first few, as `name (line N)`.
        files: Vec<String>,
    },
    #[error(
        "{}: {count} file(s) of the dataset have no row: {}",
        .path.display(), .files.join(", ")
    )]
    CsvMissing {
        path: PathBuf,
        count: usize,
        files: Vec<String>,
    },
    #[error(
        "{}: some rows have a pose and some do not (first without: line {line})",
        .path.display()
    )]
    CsvPartialPoses { path: PathBuf, line: usize },
    #[error(
        "{}: no pose label for model id {id} (the file has {lines} lines, line id + 1 labels model id)",
        .path.display()
    )]
    NoPoseLabel {
        path: PathBuf,
        id: u64,
        lines: usize,
    },
    #[error("class name {name:?} is not one word, which a PSB class file needs")]
    ClassNameNotWord { name: String },
}

/// What is wrong in a line of a class CSV.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CsvErrorKind {
    #[error("empty file: expected a header row naming the columns file and class")]
    Empty,
    #[error(
        "the header has no `{column}` column (its columns: {found}); name the class column with classes = {{ csv = \"...\", column = \"...\" }}"
    )]
    MissingColumn { column: String, found: String },
    #[error("{0}")]
    Malformed(String),
    #[error("empty `{0}` field")]
    EmptyField(String),
    #[error("{file} is listed twice (first on line {first})")]
    Duplicate { file: String, first: usize },
}

/// How many names an error lists before it says "…".
const SHOWN: usize = 8;

fn first_few<T: Clone>(v: &[T]) -> Vec<T> {
    v.iter().take(SHOWN).cloned().collect()
}

/// The model id of a shape file: the last run of digits in its stem (`T12.off` → 12,
/// `tr_reg_007.ply` → 7), as PSB class files name models.
pub fn model_id(path: &Path) -> Option<u64> {
    let stem = path.file_stem()?.to_string_lossy();
    let bytes = stem.as_bytes();
    let end = bytes.iter().rposition(|b| b.is_ascii_digit())? + 1;
    let start = bytes[..end]
        .iter()
        .rposition(|b| !b.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

/// The stem of a file name (`cat0.off` → `cat0`).
pub fn stem(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string())
}

/// Model ids of files (names in natural order): their numbers if every file has a
/// distinct one, else their positions.
pub fn item_ids(names: &[String]) -> (Vec<u64>, IdSource) {
    let ids: Option<Vec<u64>> = names.iter().map(|n| model_id(Path::new(n))).collect();
    if let Some(ids) = ids {
        let mut seen = std::collections::HashSet::new();
        if ids.iter().all(|id| seen.insert(*id)) {
            return (ids, IdSource::FileNames);
        }
    }
    ((0..names.len() as u64).collect(), IdSource::FileOrder)
}

/// Classes in order of first appearance, and each item's index.
fn index_labels(labels: &[String]) -> (Vec<String>, Vec<usize>) {
    let mut names: Vec<String> = Vec::new();
    let mut index: HashMap<&str, usize> = HashMap::new();
    let rows = labels
        .iter()
        .map(|l| {
            *index.entry(l.as_str()).or_insert_with(|| {
                names.push(l.clone());
                names.len() - 1
            })
        })
        .collect();
    (names, rows)
}

/// Ground truth from a parsed PSB class file. `names` are the dataset's file names in
/// order; `subset`: the files may be only part of the listed models.
pub fn from_cla(
    cla: &ClassFile,
    cla_path: &Path,
    names: &[String],
    subset: bool,
) -> Result<GroundTruth, TruthError> {
    let mut class_of: HashMap<u64, usize> = HashMap::new();
    for (c, class) in cla.classes.iter().enumerate() {
        for &id in &class.models {
            class_of.insert(id, c);
        }
    }
    let mut by_id: HashMap<u64, &str> = HashMap::new();
    let mut ids = Vec::with_capacity(names.len());
    for name in names {
        let id = model_id(Path::new(name)).ok_or_else(|| TruthError::NoModelId {
            file: name.clone(),
            classes: cla_path.to_path_buf(),
        })?;
        if let Some(first) = by_id.insert(id, name) {
            return Err(TruthError::DuplicateId {
                id,
                first: first.to_string(),
                second: name.clone(),
                classes: cla_path.to_path_buf(),
            });
        }
        ids.push(id);
    }
    let unlisted: Vec<String> = names
        .iter()
        .zip(&ids)
        .filter(|(_, id)| !class_of.contains_key(id))
        .map(|(n, id)| format!("{n} (id {id})"))
        .collect();
    if !unlisted.is_empty() {
        return Err(TruthError::NotListed {
            classes: cla_path.to_path_buf(),
            count: unlisted.len(),
            files: first_few(&unlisted),
        });
    }
    let unmatched: Vec<u64> = cla
        .listed_ids()
        .filter(|id| !by_id.contains_key(id))
        .collect();
    if !subset && !unmatched.is_empty() {
        return Err(TruthError::UnmatchedIds {
            classes: cla_path.to_path_buf(),
            count: unmatched.len(),
            ids: first_few(&unmatched),
        });
    }
    Ok(GroundTruth {
        class_names: cla.classes.iter().map(|c| c.name.clone()).collect(),
        item_class: ids.iter().map(|id| class_of[id]).collect(),
        item_id: ids,
        ids: IdSource::FileNames,
        poses: None,
    })
}

/// One row of a class CSV.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CsvRow {
    /// 1-based line.
    pub line: usize,
    /// The file name, relative to the dataset folder (a leading `./` removed).
    pub file: String,
    pub class: String,
    pub pose: Option<String>,
}

/// Parse a class CSV's text (see the module documentation) with the classes in `column`;
/// `path` names it in errors.
pub fn parse_class_csv(text: &str, path: &Path, column: &str) -> Result<Vec<CsvRow>, TruthError> {
    let err = |line: usize, kind| TruthError::Csv {
        path: path.to_path_buf(),
        line,
        kind,
    };
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut records = rd.records();
    let header = match records.next() {
        None => return Err(err(1, CsvErrorKind::Empty)),
        Some(r) => r.map_err(|e| err(csv_line(&e), CsvErrorKind::Malformed(e.to_string())))?,
    };
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.trim_start_matches('\u{feff}').eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                let found: Vec<&str> = header.iter().collect();
                err(
                    1,
                    CsvErrorKind::MissingColumn {
                        column: name.to_string(),
                        found: found.join(", "),
                    },
                )
            })
    };
    let file_col = col("file")?;
    let class_col = col(column)?;
    let pose_col = col("pose").ok();
    let mut rows: Vec<CsvRow> = Vec::new();
    let mut first_line: HashMap<String, usize> = HashMap::new();
    for r in records {
        let r = r.map_err(|e| err(csv_line(&e), CsvErrorKind::Malformed(e.to_string())))?;
        let line = r.position().map_or(0, |p| p.line() as usize);
        if r.iter().all(str::is_empty) {
            continue;
        }
        let field = |c: usize, name: &str| -> Result<String, TruthError> {
            match r.get(c) {
                Some(v) if !v.is_empty() => Ok(v.to_string()),
                _ => Err(err(line, CsvErrorKind::EmptyField(name.to_string()))),
            }
        };
        let file = field(file_col, "file")?;
        let file = file.strip_prefix("./").unwrap_or(&file).to_string();
        let class = field(class_col, column)?;
        let pose = pose_col
            .and_then(|c| r.get(c))
            .filter(|v| !v.is_empty())
            .map(str::to_string);
        if let Some(&first) = first_line.get(&file) {
            return Err(err(line, CsvErrorKind::Duplicate { file, first }));
        }
        first_line.insert(file.clone(), line);
        rows.push(CsvRow {
            line,
            file,
            class,
            pose,
        });
    }
    Ok(rows)
}

fn csv_line(e: &csv::Error) -> usize {
    e.position().map_or(0, |p| p.line() as usize)
}

/// Ground truth from a class CSV's rows.
pub fn from_csv(
    rows: &[CsvRow],
    csv_path: &Path,
    names: &[String],
    subset: bool,
) -> Result<GroundTruth, TruthError> {
    let by_file: HashMap<&str, &CsvRow> = rows.iter().map(|r| (r.file.as_str(), r)).collect();
    let missing: Vec<String> = names
        .iter()
        .filter(|n| !by_file.contains_key(n.as_str()))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(TruthError::CsvMissing {
            path: csv_path.to_path_buf(),
            count: missing.len(),
            files: first_few(&missing),
        });
    }
    let present: std::collections::HashSet<&str> = names.iter().map(String::as_str).collect();
    let unmatched: Vec<String> = rows
        .iter()
        .filter(|r| !present.contains(r.file.as_str()))
        .map(|r| format!("{} (line {})", r.file, r.line))
        .collect();
    if !subset && !unmatched.is_empty() {
        return Err(TruthError::CsvUnmatched {
            path: csv_path.to_path_buf(),
            count: unmatched.len(),
            files: first_few(&unmatched),
        });
    }
    let items: Vec<&CsvRow> = names.iter().map(|n| by_file[n.as_str()]).collect();
    let labels: Vec<String> = items.iter().map(|r| r.class.clone()).collect();
    let (class_names, item_class) = index_labels(&labels);
    let labels: Option<Vec<&str>> = items.iter().map(|r| r.pose.as_deref()).collect();
    let poses = match labels {
        Some(l) => Some(Poses::from_labels(&l)),
        None if items.iter().all(|r| r.pose.is_none()) => None,
        None => {
            let line = items
                .iter()
                .find(|r| r.pose.is_none())
                .map_or(0, |r| r.line);
            return Err(TruthError::CsvPartialPoses {
                path: csv_path.to_path_buf(),
                line,
            });
        }
    };
    let (item_id, ids) = item_ids(names);
    Ok(GroundTruth {
        class_names,
        item_class,
        item_id,
        ids,
        poses,
    })
}

/// Compile a pattern of `key` (`dataset.classes.pattern`, ...).
pub fn compile(key: &'static str, regex: &str) -> Result<Regex, TruthError> {
    Regex::new(regex).map_err(|e| TruthError::BadRegex {
        key,
        regex: regex.to_string(),
        reason: e.to_string(),
    })
}

/// The label a pattern gives each file's stem: the named group `label` (if `named` and
/// present), else the first group; `need_group`: a pattern without a group is an error
/// (else the whole match is the label).
fn pattern_labels(
    key: &'static str,
    re: &Regex,
    names: &[String],
    named: Option<&str>,
    need_group: bool,
) -> Result<Vec<String>, TruthError> {
    if need_group && re.captures_len() < 2 {
        return Err(TruthError::NoGroup {
            key,
            regex: re.as_str().to_string(),
        });
    }
    let has_named = named.is_some_and(|n| re.capture_names().any(|c| c == Some(n)));
    names
        .iter()
        .map(|name| {
            let s = stem(name);
            let caps = re.captures(&s).ok_or_else(|| TruthError::NoMatch {
                key,
                regex: re.as_str().to_string(),
                file: name.clone(),
            })?;
            let m = match named {
                Some(n) if has_named => caps.name(n),
                _ => caps.get(1).or_else(|| caps.get(0)),
            };
            match m.map(|m| m.as_str()) {
                Some(l) if !l.is_empty() => Ok(l.to_string()),
                _ => Err(TruthError::EmptyLabel {
                    key,
                    regex: re.as_str().to_string(),
                    file: name.clone(),
                }),
            }
        })
        .collect()
}

/// Ground truth from a class pattern: the first capture group of each file's stem.
pub fn from_pattern(re: &Regex, names: &[String]) -> Result<GroundTruth, TruthError> {
    let labels = pattern_labels("dataset.classes.pattern", re, names, None, true)?;
    let (class_names, item_class) = index_labels(&labels);
    let (item_id, ids) = item_ids(names);
    Ok(GroundTruth {
        class_names,
        item_class,
        item_id,
        ids,
        poses: None,
    })
}

/// Pose labels from a pattern over the files' stems.
pub fn poses_from_pattern(re: &Regex, names: &[String]) -> Result<Poses, TruthError> {
    let labels = pattern_labels("dataset.poses.pattern", re, names, Some("pose"), false)?;
    Ok(Poses::from_labels(&labels))
}

/// Pose labels from a pose file's text: line `id + 1` labels model `id`; the file has one
/// line per model (`models` of them).
pub fn poses_from_text(
    text: &str,
    path: &Path,
    ids: &[u64],
    models: usize,
) -> Result<Poses, TruthError> {
    let all = parse_pose_labels(text, path, models)?;
    let labels = ids
        .iter()
        .map(|&id| match all.row_pose.get(id as usize) {
            Some(&k) => Ok(all.names[k].clone()),
            None => Err(TruthError::NoPoseLabel {
                path: path.to_path_buf(),
                id,
                lines: all.row_pose.len(),
            }),
        })
        .collect::<Result<Vec<String>, _>>()?;
    Ok(Poses::from_labels(&labels))
}

/// What the ground truth of a dataset is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TruthSpec {
    pub classes: ClassSource,
    pub poses: Option<PoseSource>,
    /// The files may be only part of the models the class source lists.
    pub subset: bool,
}

fn read_text(path: &Path) -> Result<String, TruthError> {
    let bytes = std::fs::read(path).map_err(|e| PathError::new(path, e))?;
    String::from_utf8(bytes).map_err(|_| TruthError::NotText {
        path: path.to_path_buf(),
    })
}

/// Lexically normalised path (`a/./b/../c` → `a/c`).
fn normalise(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir if out.file_name().is_some() => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// File names of a CSV that is not in the dataset folder are relative to the CSV's own
/// folder: rewrite them relative to the dataset folder (rows outside it stay as given).
fn rebase_rows(rows: &mut [CsvRow], csv: &Path, folder: &Path) {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| normalise(p));
    let csv_dir = canon(csv.parent().unwrap_or(Path::new(".")));
    let folder = canon(folder);
    if csv_dir == folder {
        return;
    }
    for r in rows {
        if let Ok(rel) = normalise(&csv_dir.join(&r.file)).strip_prefix(&folder) {
            r.file = rel.to_string_lossy().into_owned();
        }
    }
}

/// Read the sources and resolve the ground truth of the files `names` (natural order) of
/// the dataset folder `folder`.
pub fn resolve(
    spec: &TruthSpec,
    folder: &Path,
    names: &[String],
) -> Result<GroundTruth, TruthError> {
    let (mut truth, models) = match &spec.classes {
        ClassSource::Cla(p) => {
            let cla = read_cla(p).map_err(|e| match e {
                ReadClaError::Io(e) => TruthError::Io(e),
                ReadClaError::Parse(e) => TruthError::Cla(e),
            })?;
            (from_cla(&cla, p, names, spec.subset)?, cla.n_models)
        }
        ClassSource::Csv { path, column } => {
            let mut rows = parse_class_csv(&read_text(path)?, path, column)?;
            rebase_rows(&mut rows, path, folder);
            (from_csv(&rows, path, names, spec.subset)?, 0)
        }
        ClassSource::Pattern(r) => {
            let re = compile("dataset.classes.pattern", r)?;
            (from_pattern(&re, names)?, 0)
        }
    };
    let models = if models > 0 {
        models
    } else {
        truth.item_id.iter().max().map_or(0, |m| *m as usize + 1)
    };
    match &spec.poses {
        None => {}
        Some(PoseSource::File(p)) => {
            let bytes = std::fs::read(p).map_err(|e| PathError::new(p, e))?;
            let text = as_text(&bytes, p)?;
            truth.poses = Some(poses_from_text(text, p, &truth.item_id, models)?);
        }
        Some(PoseSource::Pattern(r)) => {
            let re = compile("dataset.poses.pattern", r)?;
            truth.poses = Some(poses_from_pattern(&re, names)?);
        }
    }
    Ok(truth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::classes::parse_cla;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn model_ids_are_the_last_digit_run_of_the_stem() {
        assert_eq!(model_id(Path::new("/d/T12.off")), Some(12));
        assert_eq!(model_id(Path::new("tr_reg_007.ply")), Some(7));
        assert_eq!(model_id(Path::new("b3x.off")), Some(3));
        assert_eq!(model_id(Path::new("dog.off")), None);
    }

    #[test]
    fn repeated_numbers_are_refused_with_both_files() {
        let cla = parse_cla("PSB 1\n1 2\n\na 0 2\n0\n1\n", Path::new("c.cla")).unwrap();
        let n = names(&["cat0.off", "cat1.off", "dog0.off"]);
        let e = from_cla(&cla, Path::new("c.cla"), &n, false).unwrap_err();
        let s = e.to_string();
        assert!(matches!(e, TruthError::DuplicateId { id: 0, .. }), "{s}");
        assert!(s.contains("cat0.off") && s.contains("dog0.off"), "{s}");
    }

    #[test]
    fn class_file_ids_without_files_and_files_without_ids_are_named() {
        let cla = parse_cla(
            "PSB 1\n2 4\n\na 0 2\n0\n1\n\nb 0 2\n2\n3\n",
            Path::new("c.cla"),
        )
        .unwrap();
        let e = from_cla(
            &cla,
            Path::new("c.cla"),
            &names(&["T0.off", "T2.off"]),
            false,
        )
        .unwrap_err();
        assert!(matches!(&e, TruthError::UnmatchedIds { count: 2, ids, .. } if ids == &[1, 3]));
        let t = from_cla(
            &cla,
            Path::new("c.cla"),
            &names(&["T0.off", "T2.off"]),
            true,
        )
        .unwrap();
        assert_eq!(t.item_class, vec![0, 1]);
        assert_eq!(t.item_id, vec![0, 2]);
        let e = from_cla(
            &cla,
            Path::new("c.cla"),
            &names(&["T0.off", "T9.off"]),
            true,
        )
        .unwrap_err();
        assert!(e.to_string().contains("T9.off (id 9)"), "{e}");
        let e = from_cla(&cla, Path::new("c.cla"), &names(&["dog.off"]), true).unwrap_err();
        assert!(matches!(e, TruthError::NoModelId { .. }));
    }

    #[test]
    fn csv_rows_give_classes_in_file_order_and_poses() {
        let text = "class,file,pose\ncat,cat1.off,b\ncat,./cat0.off,a\ndog,dog0.off,a\n";
        let rows = parse_class_csv(text, Path::new("c.csv"), "class").unwrap();
        assert_eq!(rows[1].file, "cat0.off");
        assert_eq!(rows[1].line, 3);
        let n = names(&["cat0.off", "cat1.off", "dog0.off"]);
        let t = from_csv(&rows, Path::new("c.csv"), &n, false).unwrap();
        assert_eq!(t.class_names, vec!["cat", "dog"]);
        assert_eq!(t.item_class, vec![0, 0, 1]);
        // cat0 and dog0 share the number 0: ids are positions.
        assert_eq!(t.ids, IdSource::FileOrder);
        assert_eq!(t.item_id, vec![0, 1, 2]);
        let p = t.poses.unwrap();
        assert_eq!(p.names, vec!["a", "b"]);
        assert_eq!(p.row_pose, vec![0, 1, 0]);
    }

    #[test]
    fn csv_errors_name_line_and_files() {
        let p = Path::new("c.csv");
        let e = parse_class_csv("file,label\n", p, "class").unwrap_err();
        assert!(e.to_string().starts_with("c.csv:1:") && e.to_string().contains("`class`"));
        assert!(e.to_string().contains("its columns: file, label"), "{e}");
        let rows = parse_class_csv("file,label\na.off,x\n", p, "label").unwrap();
        assert_eq!(rows[0].class, "x");
        let e = parse_class_csv("file,class\na.off,x\nb.off,\n", p, "class").unwrap_err();
        assert!(e.to_string().starts_with("c.csv:3:"), "{e}");
        let e = parse_class_csv("file,class\na.off,x\na.off,y\n", p, "class").unwrap_err();
        assert!(e.to_string().contains("first on line 2"), "{e}");
        let rows = parse_class_csv("file,class\na.off,x\nz.off,y\n", p, "class").unwrap();
        let e = from_csv(&rows, p, &names(&["a.off", "b.off"]), false).unwrap_err();
        assert!(matches!(&e, TruthError::CsvMissing { files, .. } if files == &["b.off"]));
        let e = from_csv(&rows, p, &names(&["a.off"]), false).unwrap_err();
        assert!(e.to_string().contains("z.off (line 3)"), "{e}");
        assert!(from_csv(&rows, p, &names(&["a.off"]), true).is_ok());
        let rows = parse_class_csv("file,class,pose\na.off,x,up\nb.off,y,\n", p, "class").unwrap();
        let e = from_csv(&rows, p, &names(&["a.off", "b.off"]), false).unwrap_err();
        assert!(
            matches!(e, TruthError::CsvPartialPoses { line: 3, .. }),
            "{e}"
        );
    }

    #[test]
    fn pattern_takes_the_first_group_of_the_stem() {
        let re = Regex::new("^([a-z]+)[0-9]+").unwrap();
        let n = names(&[
            "biped0.off",
            "biped1.off",
            "tripod0.off",
            "quadrupedshort0.off",
        ]);
        let t = from_pattern(&re, &n).unwrap();
        assert_eq!(t.class_names, vec!["biped", "tripod", "quadrupedshort"]);
        assert_eq!(t.item_class, vec![0, 0, 1, 2]);
        assert_eq!(t.class_sizes(), vec![2, 1, 1]);
        let e = from_pattern(&re, &names(&["Z.off"])).unwrap_err();
        assert!(e.to_string().contains("Z.off"), "{e}");
        let e = from_pattern(&Regex::new("^[a-z]+").unwrap(), &n).unwrap_err();
        assert!(matches!(e, TruthError::NoGroup { .. }));
    }

    #[test]
    fn unique_numbers_are_kept_as_ids_and_a_class_file_round_trips() {
        let re = Regex::new("^([a-z]+)_").unwrap();
        let n = names(&["a_3.off", "b_1.off", "a_7.off"]);
        let t = from_pattern(&re, &n).unwrap();
        assert_eq!(t.ids, IdSource::FileNames);
        assert_eq!(t.item_id, vec![3, 1, 7]);
        let cf = t.class_file().unwrap();
        let back = parse_cla(&cf.to_text(), Path::new("x")).unwrap();
        assert_eq!(back, cf);
        let t2 = from_cla(&back, Path::new("x"), &n, false).unwrap();
        assert_eq!(t2.item_class, t.item_class);
    }

    #[test]
    fn pose_file_lines_follow_model_ids() {
        let p = poses_from_text("x\ny\nz\n", Path::new("p"), &[2, 0], 3).unwrap();
        assert_eq!(p.names, vec!["z", "x"]);
        let re = Regex::new("_(?P<pose>[a-z]+)$").unwrap();
        let p = poses_from_pattern(&re, &names(&["a_up.off", "b_down.off"])).unwrap();
        assert_eq!(p.names, vec!["up", "down"]);
    }
}
