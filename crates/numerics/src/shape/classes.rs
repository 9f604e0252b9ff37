//! Princeton Shape Benchmark class files (`.cla`) and the row-order rule that maps the
//! models they list onto the rows of a dissimilarity matrix.
//!
//! Format (PSB 1):
//!
//! ```text
//! PSB 1
//! <nclasses> <nmodels>
//!
//! <class name> <parent name> <count>
//! <model id>
//! ...            (count ids; whitespace-separated, usually one per line)
//! ```
//!
//! Two row conventions exist. psbTable puts the k-th model *listed* in row k
//! ([`Order::Cla`]); SHREC matrices are usually in model-id order while the `.cla` lists
//! ids grouped by class ([`Order::Id`]: row r is model id r). [`ClassFile::assign`] never
//! guesses: when the ids are a permutation of 0..N−1 other than the listing order and no
//! order is given, it returns [`OrderError::Ambiguous`], whose message explains both.
//!
//! A class named `-1` is a *distractor* class: its models are never queries and never
//! relevant to any query, but stay in every ranked list.

use std::path::{Path, PathBuf};

/// One class of a `.cla` file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Class {
    pub name: String,
    pub parent: String,
    /// Model ids in listing order.
    pub models: Vec<u64>,
}

impl Class {
    /// Whether this is the `-1` distractor class.
    pub fn is_distractor(&self) -> bool {
        self.name == DISTRACTOR
    }
}

/// The name of the distractor class.
pub const DISTRACTOR: &str = "-1";

/// A parsed `.cla` file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClassFile {
    pub classes: Vec<Class>,
    /// Number of models (the header's count, checked against the classes).
    pub n_models: usize,
}

/// How matrix rows map to the models of a class file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Row k is the k-th model listed in the `.cla` file (psbTable).
    Cla,
    /// Row r is model id r (SHREC); the ids must be a permutation of 0..N−1.
    Id,
}

/// The ground truth of a matrix: the class of every row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Assignment {
    /// Class names, in `.cla` order.
    pub class_names: Vec<String>,
    /// `distractor[c]`: class c is named `-1`.
    pub distractor: Vec<bool>,
    /// Class index of each row.
    pub row_class: Vec<usize>,
    /// Model id of each row.
    pub row_model: Vec<u64>,
    /// The order that was applied.
    pub order: Order,
}

impl Assignment {
    /// Number of rows (models).
    pub fn len(&self) -> usize {
        self.row_class.len()
    }

    /// Whether there are no models.
    pub fn is_empty(&self) -> bool {
        self.row_class.is_empty()
    }

    /// Number of rows in each class.
    pub fn class_sizes(&self) -> Vec<usize> {
        let mut sizes = vec![0; self.class_names.len()];
        for &c in &self.row_class {
            sizes[c] += 1;
        }
        sizes
    }

    /// Build an assignment directly from per-row class indices (for generated data and
    /// tests); `names[c]` names class c, and a class named `-1` is a distractor.
    pub fn from_rows(names: Vec<String>, row_class: Vec<usize>) -> Result<Self, OrderError> {
        if let Some((row, &c)) = row_class
            .iter()
            .enumerate()
            .find(|(_, c)| **c >= names.len())
        {
            return Err(OrderError::ClassOutOfRange {
                row,
                class: c,
                classes: names.len(),
            });
        }
        let distractor = names.iter().map(|n| n == DISTRACTOR).collect();
        let row_model = (0..row_class.len() as u64).collect();
        Ok(Assignment {
            class_names: names,
            distractor,
            row_class,
            row_model,
            order: Order::Id,
        })
    }
}

/// A syntax or consistency error in a `.cla` file, with the line at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}:{line}: {kind}", .path.display())]
pub struct ClaError {
    pub path: PathBuf,
    /// 1-based line number (0 when the error concerns the whole file).
    pub line: usize,
    pub kind: ClaErrorKind,
}

/// What is wrong in a `.cla` file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClaErrorKind {
    #[error("not a PSB class file: expected first line \"PSB 1\", found {0:?}")]
    BadMagic(String),
    #[error("unexpected end of file: expected {0}")]
    Truncated(&'static str),
    #[error("expected {what}, found {found:?}")]
    BadNumber { what: &'static str, found: String },
    #[error("model id {id} is listed twice (first in class {first:?})")]
    DuplicateId { id: u64, first: String },
    #[error("header says {header} models but the classes list {listed}")]
    ModelCount { header: usize, listed: usize },
    #[error("header says {header} classes but the file has more class blocks")]
    TooManyClasses { header: usize },
    #[error("unexpected text after the last class: {0:?}")]
    Trailing(String),
    #[error("file is not valid UTF-8 text")]
    NotText,
}

/// A row-order problem between a class file and the matrices.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OrderError {
    #[error(
        "{path}: the model ids are a permutation of 0..{last} other than the listing order \
         (the first listed id is {first_id}, not 0); pass --order cla or --order id: \
         `--order cla` puts the k-th model listed in the class file in matrix row k \
         (psbTable's convention), `--order id` puts model id r in matrix row r (the usual \
         SHREC convention)",
        last = .n.saturating_sub(1)
    )]
    Ambiguous {
        path: String,
        n: usize,
        first_id: u64,
    },
    #[error(
        "{path}: --order id needs the model ids to be exactly 0..{last} (row r = model id r), \
         but id {id} is {why}; use --order cla (row k = k-th listed model)",
        last = .n.saturating_sub(1)
    )]
    NotPermutation {
        path: String,
        n: usize,
        id: u64,
        why: &'static str,
    },
    #[error("row {row} has class {class}, but there are only {classes} classes")]
    ClassOutOfRange {
        row: usize,
        class: usize,
        classes: usize,
    },
}

struct Tokens<'a> {
    lines: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
    current: Option<(usize, std::str::SplitWhitespace<'a>)>,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines().enumerate().peekable(),
            current: None,
            last_line: 0,
        }
    }

    /// Next token with its 1-based line number.
    fn next_token(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some((line, it)) = &mut self.current
                && let Some(tok) = it.next()
            {
                return Some((*line, tok));
            }
            let (i, l) = self.lines.next()?;
            self.last_line = i + 1;
            self.current = Some((i + 1, l.split_whitespace()));
        }
    }
}

/// Parse a `.cla` file's text; `path` is only used in error messages.
pub fn parse_cla(text: &str, path: &Path) -> Result<ClassFile, ClaError> {
    let err = |line: usize, kind| ClaError {
        path: path.to_path_buf(),
        line,
        kind,
    };
    let mut toks = Tokens::new(text);
    match (toks.next_token(), toks.next_token()) {
        (Some((l1, "PSB")), Some((l2, _))) if l1 == l2 => {}
        (None, _) => return Err(err(0, ClaErrorKind::Truncated("the header \"PSB 1\""))),
        (Some((l1, t)), _) => {
            let line = text.lines().nth(l1 - 1).unwrap_or(t);
            return Err(err(l1, ClaErrorKind::BadMagic(shorten(line.trim()))));
        }
    }
    let number = |toks: &mut Tokens, what: &'static str| -> Result<(usize, u64), ClaError> {
        match toks.next_token() {
            None => Err(err(toks.last_line, ClaErrorKind::Truncated(what))),
            Some((line, tok)) => tok.parse::<u64>().map(|v| (line, v)).map_err(|_| {
                err(
                    line,
                    ClaErrorKind::BadNumber {
                        what,
                        found: shorten(tok),
                    },
                )
            }),
        }
    };
    let (_, n_classes) = number(&mut toks, "the number of classes")?;
    let (header_line, n_models) = number(&mut toks, "the number of models")?;
    let n_models = usize::try_from(n_models).unwrap_or(usize::MAX);
    let mut classes: Vec<Class> = Vec::new();
    let mut seen: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    let mut listed = 0usize;
    for _ in 0..n_classes {
        let (name_line, name) = match toks.next_token() {
            Some((l, t)) => (l, t),
            None => {
                return Err(err(
                    toks.last_line,
                    ClaErrorKind::Truncated("a class line \"name parent count\""),
                ));
            }
        };
        let parent = match toks.next_token() {
            Some((_, t)) => t,
            None => {
                return Err(err(
                    name_line,
                    ClaErrorKind::Truncated("the parent class name"),
                ));
            }
        };
        let (_, count) = number(&mut toks, "the class's model count")?;
        // Never trust a count for allocation: ids are pushed as they are read.
        let mut models = Vec::new();
        for _ in 0..count {
            let (line, id) = number(&mut toks, "a model id")?;
            if let Some(&first) = seen.get(&id) {
                return Err(err(
                    line,
                    ClaErrorKind::DuplicateId {
                        id,
                        first: classes
                            .get(first)
                            .map(|c: &Class| c.name.clone())
                            .unwrap_or_else(|| name.to_string()),
                    },
                ));
            }
            seen.insert(id, classes.len());
            models.push(id);
        }
        listed += models.len();
        classes.push(Class {
            name: name.to_string(),
            parent: parent.to_string(),
            models,
        });
    }
    if let Some((line, tok)) = toks.next_token() {
        // A further "name parent count" block means the header undercounts classes.
        let kind = if tok.parse::<u64>().is_err() {
            ClaErrorKind::TooManyClasses {
                header: n_classes as usize,
            }
        } else {
            ClaErrorKind::Trailing(shorten(tok))
        };
        return Err(err(line, kind));
    }
    if listed != n_models {
        return Err(err(
            header_line,
            ClaErrorKind::ModelCount {
                header: n_models,
                listed,
            },
        ));
    }
    Ok(ClassFile { classes, n_models })
}

/// Read and parse a `.cla` file.
pub fn read_cla(path: &Path) -> Result<ClassFile, ReadClaError> {
    let bytes = std::fs::read(path).map_err(|e| crate::io_util::PathError::new(path, e))?;
    let text = std::str::from_utf8(&bytes).map_err(|_| ClaError {
        path: path.to_path_buf(),
        line: 0,
        kind: ClaErrorKind::NotText,
    })?;
    Ok(parse_cla(text, path)?)
}

/// Reading a `.cla` file failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadClaError {
    #[error(transparent)]
    Io(#[from] crate::io_util::PathError),
    #[error(transparent)]
    Parse(#[from] ClaError),
}

fn shorten(s: &str) -> String {
    let mut out: String = s.chars().take(40).collect();
    if s.chars().count() > 40 {
        out.push('…');
    }
    out
}

impl ClassFile {
    /// The file as `.cla` text (PSB 1), as [`parse_cla`] reads it.
    pub fn to_text(&self) -> String {
        let mut out = format!("PSB 1\n{} {}\n", self.classes.len(), self.n_models);
        for c in &self.classes {
            out.push_str(&format!("\n{} {} {}\n", c.name, c.parent, c.models.len()));
            for id in &c.models {
                out.push_str(&format!("{id}\n"));
            }
        }
        out
    }

    /// Model ids in listing order.
    pub fn listed_ids(&self) -> impl Iterator<Item = u64> + '_ {
        self.classes.iter().flat_map(|c| c.models.iter().copied())
    }

    /// Map matrix rows to classes under `order` (None: decide only when unambiguous).
    ///
    /// With `None`: if the listed ids are 0, 1, …, N−1 in listing order, both
    /// conventions agree; if they are not a permutation of 0..N−1, only the listing
    /// order is meaningful and `Cla` is used; otherwise (a permutation other than the
    /// listing order) this is [`OrderError::Ambiguous`]. `path` names the file in errors.
    pub fn assign(&self, order: Option<Order>, path: &str) -> Result<Assignment, OrderError> {
        let n = self.n_models;
        let ids: Vec<u64> = self.listed_ids().collect();
        let identity = ids.iter().enumerate().all(|(k, &id)| id == k as u64);
        // The ids are distinct (checked by the parser), so they are a permutation of
        // 0..N−1 exactly when all are < N.
        let out_of_range = ids.iter().copied().find(|&id| id >= n as u64);
        let order = match order {
            Some(o) => o,
            None if identity || out_of_range.is_some() => Order::Cla,
            None => {
                return Err(OrderError::Ambiguous {
                    path: path.to_string(),
                    n,
                    first_id: ids.first().copied().unwrap_or(0),
                });
            }
        };
        let class_names: Vec<String> = self.classes.iter().map(|c| c.name.clone()).collect();
        let distractor = self.classes.iter().map(Class::is_distractor).collect();
        let mut row_class = vec![0usize; n];
        let mut row_model = vec![0u64; n];
        match order {
            Order::Cla => {
                let mut k = 0;
                for (c, class) in self.classes.iter().enumerate() {
                    for &id in &class.models {
                        row_class[k] = c;
                        row_model[k] = id;
                        k += 1;
                    }
                }
            }
            Order::Id => {
                if let Some(id) = out_of_range {
                    return Err(OrderError::NotPermutation {
                        path: path.to_string(),
                        n,
                        id,
                        why: "not below the model count",
                    });
                }
                for (c, class) in self.classes.iter().enumerate() {
                    for &id in &class.models {
                        row_class[id as usize] = c;
                        row_model[id as usize] = id;
                    }
                }
            }
        }
        Ok(Assignment {
            class_names,
            distractor,
            row_class,
            row_model,
            order,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("t.cla")
    }

    const GROUPED: &str = "PSB 1\n2 5\n\ncat 0 3\n0\n3\n4\n\ndog 0 2\n1\n2\n";

    #[test]
    fn parses_classes_and_ids() {
        let f = parse_cla(GROUPED, p()).unwrap();
        assert_eq!(f.n_models, 5);
        assert_eq!(f.classes.len(), 2);
        assert_eq!(f.classes[0].name, "cat");
        assert_eq!(f.classes[0].models, vec![0, 3, 4]);
        assert_eq!(f.classes[1].models, vec![1, 2]);
    }

    #[test]
    fn order_rule() {
        let f = parse_cla(GROUPED, p()).unwrap();
        let e = f.assign(None, "t.cla").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("--order cla") && msg.contains("--order id"),
            "{msg}"
        );
        let cla = f.assign(Some(Order::Cla), "t.cla").unwrap();
        assert_eq!(cla.row_class, vec![0, 0, 0, 1, 1]);
        assert_eq!(cla.row_model, vec![0, 3, 4, 1, 2]);
        let id = f.assign(Some(Order::Id), "t.cla").unwrap();
        assert_eq!(id.row_class, vec![0, 1, 1, 0, 0]);
        assert_eq!(id.row_model, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn identity_listing_needs_no_order() {
        let f = parse_cla("PSB 1\n2 3\na 0 2\n0 1\nb 0 1\n2\n", p()).unwrap();
        let a = f.assign(None, "t").unwrap();
        assert_eq!(a.row_class, vec![0, 0, 1]);
    }

    #[test]
    fn non_permutation_ids_use_listing_order_and_reject_id_order() {
        let f = parse_cla("PSB 1\n2 3\na 0 2\n10\n7\nb 0 1\n3\n", p()).unwrap();
        let a = f.assign(None, "t").unwrap();
        assert_eq!(a.order, Order::Cla);
        assert_eq!(a.row_model, vec![10, 7, 3]);
        let e = f.assign(Some(Order::Id), "t").unwrap_err();
        assert!(e.to_string().contains("id 10"), "{e}");
    }

    #[test]
    fn distractor_class() {
        let f = parse_cla("PSB 1\n2 3\na 0 2\n0 1\n-1 0 1\n2\n", p()).unwrap();
        let a = f.assign(None, "t").unwrap();
        assert_eq!(a.distractor, vec![false, true]);
    }

    #[test]
    fn errors_name_the_line() {
        let cases: &[(&str, usize, &str)] = &[
            ("PSB\n1\n", 1, "PSB 1"),
            ("", 0, "end of file"),
            ("PSB 1\n1 2\na 0 2\n0\nx\n", 5, "model id"),
            ("PSB 1\n1 2\na 0 2\n0\n", 4, "end of file"),
            ("PSB 1\n1 3\na 0 2\n0\n1\n", 2, "3 models"),
            ("PSB 1\n2 3\na 0 2\n0\n1\nb 0 1\n1\n", 7, "listed twice"),
            ("PSB 1\n1 2\na 0 2\n0\n1\nb 0 1\n", 6, "more class blocks"),
            ("PSB 1\n1 2\na 0 2\n0\n1\n7\n", 6, "after the last class"),
            ("PSB 1\n1 -2\n", 2, "number of models"),
        ];
        for (text, line, needle) in cases {
            let e = parse_cla(text, p()).unwrap_err();
            assert_eq!(e.line, *line, "{text:?}: {e}");
            assert!(e.to_string().contains(needle), "{text:?}: {e}");
            assert!(e.to_string().starts_with("t.cla:"), "{e}");
        }
    }

    #[test]
    fn huge_header_counts_do_not_allocate() {
        let e = parse_cla(
            "PSB 1\n1000000000000 1000000000000\na 0 1000000000000\n1\n",
            p(),
        )
        .unwrap_err();
        assert!(matches!(e.kind, ClaErrorKind::Truncated(_)), "{e}");
    }

    #[test]
    fn shrec10_test_cla_is_ambiguous() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/data/shrec10/test.cla"
        );
        let Ok(text) = std::fs::read_to_string(path) else {
            println!("skipping: {path} not found");
            return;
        };
        let f = parse_cla(&text, Path::new(path)).unwrap();
        assert_eq!(f.n_models, 200);
        let e = f.assign(None, path).unwrap_err();
        assert!(matches!(e, OrderError::Ambiguous { .. }));
        assert!(e.to_string().contains("pass --order cla or --order id"));
        let a = f.assign(Some(Order::Id), path).unwrap();
        assert_eq!(a.class_sizes(), vec![20; 10]);
    }
}
