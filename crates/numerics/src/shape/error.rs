//! Errors of the shape readers.
//!
//! Every error says where in the input the problem is ([`Location`]: a line and column
//! for text formats, an element index for PLY, a byte offset for binary data) and what
//! was expected. [`crate::shape::read_shape`] wraps errors in [`ShapeError::WithPath`] so
//! that the message starts with the file name, e.g.
//! `data/T3.off: line 1007: face 4 (vertex list position 2) has vertex index 1002, but the
//! file has 1002 vertices (valid indices 0..=1001)`.

use std::fmt;
use std::path::PathBuf;

/// Where in a shape file an error occurred.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// 1-based line of a text file.
    Line(usize),
    /// 1-based line and column (in bytes) of a text file.
    LineColumn { line: usize, column: usize },
    /// 0-based index of a PLY element (e.g. `vertex` number 3); `line` is its 1-based
    /// line in an ASCII PLY file.
    Element {
        element: String,
        index: usize,
        line: Option<usize>,
    },
    /// Byte offset in a binary file.
    Byte(usize),
    /// The PLY header (line if known).
    Header { line: Option<usize> },
    /// End of the input.
    EndOfFile,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(l) => write!(f, "line {l}"),
            Location::LineColumn { line, column } => write!(f, "line {line}, column {column}"),
            Location::Element {
                element,
                index,
                line,
            } => {
                write!(f, "element {element} {index}")?;
                if let Some(l) = line {
                    write!(f, " (line {l})")?;
                }
                Ok(())
            }
            Location::Byte(b) => write!(f, "byte offset {b}"),
            Location::Header { line: Some(l) } => write!(f, "header line {l}"),
            Location::Header { line: None } => write!(f, "header"),
            Location::EndOfFile => write!(f, "end of file"),
        }
    }
}

/// An error reading a shape file.
#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    /// Any other error, together with the file it concerns.
    /// (The inner error is part of the message, not a `source()`, so that a printed
    /// error chain does not repeat it.)
    #[error("{}: {inner}", path.display())]
    WithPath {
        path: PathBuf,
        inner: Box<ShapeError>,
    },

    /// The file could not be read (the I/O error is part of the message).
    #[error("cannot read file: {0}")]
    Io(std::io::Error),

    /// The file name has no extension of a supported format.
    #[error("unknown shape file extension {ext:?} (supported: .off, .obj, .ply)")]
    UnknownExtension { ext: String },

    /// The header (magic word, counts) is malformed or unsupported.
    #[error("{at}: bad header: {message}")]
    Header { at: Location, message: String },

    /// A token is not what was expected (e.g. not a number).
    #[error("{at}: expected {expected}, found {found:?}")]
    Syntax {
        at: Location,
        expected: String,
        found: String,
    },

    /// The input ends before everything the header announced was read.
    #[error("{at}: unexpected end of file: expected {expected}")]
    Truncated { at: Location, expected: String },

    /// The file ends before the number of items the header announces.
    #[error("{at}: header says {header} {what}, but the file ends after {found}")]
    CountMismatch {
        at: Location,
        what: &'static str,
        header: u64,
        found: u64,
    },

    /// A coordinate is NaN or infinite.
    #[error("{at}: vertex {vertex} has a non-finite coordinate ({value})")]
    NonFinite {
        at: Location,
        vertex: usize,
        value: f64,
    },

    /// A face refers to a vertex that does not exist.
    #[error(
        "{at}: face {face} (vertex list position {position}) has vertex index {index}, but the file has {vertex_count} vertices{}",
        valid_range(*.vertex_count, *.first_index)
    )]
    FaceIndexOutOfRange {
        at: Location,
        face: usize,
        position: usize,
        index: i64,
        vertex_count: usize,
        /// The smallest valid index in this format (0; 1 for OBJ).
        first_index: usize,
    },

    /// A face with fewer than 3 vertices.
    #[error("{at}: face {face} has {count} vertices, a face needs at least 3")]
    FaceTooSmall {
        at: Location,
        face: usize,
        count: u64,
    },

    /// The file has no vertices at all.
    #[error("{at}: the file has no vertices")]
    NoVertices { at: Location },

    /// A PLY file that lacks something required (e.g. a `vertex` element with x, y, z).
    #[error("{at}: {message}")]
    Invalid { at: Location, message: String },
}

fn valid_range(n: usize, first: usize) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" (valid indices {first}..={})", n - 1 + first)
    }
}

impl ShapeError {
    /// Attach a path (the message then starts with it).
    pub fn with_path(self, path: impl Into<PathBuf>) -> ShapeError {
        match self {
            e @ ShapeError::WithPath { .. } => e,
            e => ShapeError::WithPath {
                path: path.into(),
                inner: Box::new(e),
            },
        }
    }

    /// The error without its path wrapper.
    pub fn inner(&self) -> &ShapeError {
        match self {
            ShapeError::WithPath { inner, .. } => inner.inner(),
            e => e,
        }
    }
}

impl From<std::io::Error> for ShapeError {
    fn from(e: std::io::Error) -> Self {
        ShapeError::Io(e)
    }
}
