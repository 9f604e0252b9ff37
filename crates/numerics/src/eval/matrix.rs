//! Dissimilarity matrices: readers for the SHREC text format, the PSB binary format and
//! NumPy `.npy`, with validation that names the row, column or line at fault.
//!
//! - **text**: N lines of N whitespace-separated numbers (blank lines are skipped).
//! - **binary**: N² little-endian float32 values, row-major (psbTable's format); the file
//!   must be exactly 4N² bytes for the class file's N.
//! - **npy**: NumPy format 1.0/2.0/3.0, dtype float32 or float64 (either byte order),
//!   2-D, C or Fortran order.
//! - **auto**: `.npy` if the file starts with NumPy's magic bytes; text if every byte is
//!   printable ASCII or whitespace; binary if the size is exactly 4N²; otherwise an error
//!   asking for `--format`.
//!
//! Every entry must be finite; the matrix must be square with N equal to the class
//! file's model count. Asymmetric matrices are valid. Memory is bounded by the file's
//! size: no header count is trusted for an allocation before the data is checked.

use std::path::{Path, PathBuf};

/// A square dissimilarity matrix, row-major: `values[i * n + j]` is the dissimilarity
/// of model j to query i.
#[derive(Debug, Clone, PartialEq)]
pub struct Dissimilarity {
    pub n: usize,
    pub values: Vec<f64>,
}

impl Dissimilarity {
    /// From row-major values; `values.len()` must be `n * n`.
    pub fn new(n: usize, values: Vec<f64>) -> Option<Self> {
        (n.checked_mul(n) == Some(values.len())).then_some(Dissimilarity { n, values })
    }

    /// Row `i` (dissimilarities from query i to every model).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.n..(i + 1) * self.n]
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[i * self.n + j]
    }
}

/// The on-disk format of a matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Text,
    Binary,
    Npy,
    Auto,
}

/// A matrix format name that is none of `text`, `binary`, `npy`, `auto`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown format {given:?}: expected text, binary, npy or auto")]
pub struct UnknownFormat {
    /// The name given.
    pub given: String,
}

impl std::str::FromStr for Format {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, UnknownFormat> {
        match s {
            "text" => Ok(Format::Text),
            "binary" => Ok(Format::Binary),
            "npy" => Ok(Format::Npy),
            "auto" => Ok(Format::Auto),
            _ => Err(UnknownFormat {
                given: s.to_string(),
            }),
        }
    }
}

/// A matrix file that cannot be used, with the position at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {kind}", .path.display())]
pub struct MatrixError {
    pub path: PathBuf,
    pub kind: MatrixErrorKind,
}

/// What is wrong with a matrix file. Rows, columns and lines are 1-based.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatrixErrorKind {
    #[error("line {line}, column {column}: {token:?} is not a number")]
    NotANumber {
        line: usize,
        column: usize,
        token: String,
    },
    #[error("row {row}, column {column}: entry is {value} (every entry must be finite)")]
    NonFinite {
        row: usize,
        column: usize,
        value: f64,
    },
    #[error("line {line} (row {row}) has {found} values, but row 1 has {expected}")]
    RowLength {
        line: usize,
        row: usize,
        found: usize,
        expected: usize,
    },
    #[error("the matrix is not square: {rows} rows × {columns} columns")]
    NotSquare { rows: usize, columns: usize },
    #[error("the matrix is {n}×{n}, but the class file has {expected} models")]
    WrongSize { n: usize, expected: usize },
    #[error(
        "a binary float32 matrix for {expected} models must be exactly 4·{expected}² = {want} \
         bytes, but the file has {bytes} bytes{hint}"
    )]
    BinarySize {
        bytes: u64,
        expected: usize,
        want: u128,
        hint: String,
    },
    #[error("the file is empty")]
    Empty,
    #[error("invalid .npy file: {0}")]
    Npy(String),
    #[error(
        "cannot tell the format: not .npy (no NumPy magic), not text (byte 0x{byte:02x} at \
         offset {offset}), and not binary float32 ({bytes} bytes, but 4·{expected}² = {want}); \
         pass --format text|binary|npy"
    )]
    Undecidable {
        byte: u8,
        offset: usize,
        bytes: usize,
        expected: usize,
        want: u128,
    },
}

const NPY_MAGIC: &[u8] = b"\x93NUMPY";

/// Parse a matrix from bytes in `format`, for a class file with `expected_n` models.
pub fn parse_matrix(
    bytes: &[u8],
    path: &Path,
    format: Format,
    expected_n: usize,
) -> Result<Dissimilarity, MatrixError> {
    let err = |kind| MatrixError {
        path: path.to_path_buf(),
        kind,
    };
    let want = 4u128
        .saturating_mul(expected_n as u128)
        .saturating_mul(expected_n as u128);
    let format = match format {
        Format::Auto => {
            if bytes.starts_with(NPY_MAGIC) {
                Format::Npy
            } else if let Some(offset) = bytes.iter().position(|&b| !is_text_byte(b)) {
                if bytes.len() as u128 == want {
                    Format::Binary
                } else {
                    return Err(err(MatrixErrorKind::Undecidable {
                        byte: bytes[offset],
                        offset,
                        bytes: bytes.len(),
                        expected: expected_n,
                        want,
                    }));
                }
            } else {
                Format::Text
            }
        }
        f => f,
    };
    let m = match format {
        Format::Text => parse_text(bytes).map_err(err)?,
        Format::Binary => parse_binary(bytes, expected_n).map_err(err)?,
        Format::Npy | Format::Auto => parse_npy(bytes).map_err(err)?,
    };
    if m.n != expected_n {
        return Err(err(MatrixErrorKind::WrongSize {
            n: m.n,
            expected: expected_n,
        }));
    }
    if let Some(k) = m.values.iter().position(|v| !v.is_finite()) {
        return Err(err(MatrixErrorKind::NonFinite {
            row: k / m.n + 1,
            column: k % m.n + 1,
            value: m.values[k],
        }));
    }
    Ok(m)
}

/// Read and parse a matrix file.
pub fn read_matrix(
    path: &Path,
    format: Format,
    expected_n: usize,
) -> Result<Dissimilarity, ReadMatrixError> {
    let bytes = std::fs::read(path).map_err(|e| crate::io_util::PathError::new(path, e))?;
    Ok(parse_matrix(&bytes, path, format, expected_n)?)
}

/// Reading a matrix file failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadMatrixError {
    #[error(transparent)]
    Io(#[from] crate::io_util::PathError),
    #[error(transparent)]
    Parse(#[from] MatrixError),
}

fn is_text_byte(b: u8) -> bool {
    matches!(b, b'\t' | b'\n' | b'\r' | 0x0b | 0x0c | b' '..=b'~')
}

fn parse_text(bytes: &[u8]) -> Result<Dissimilarity, MatrixErrorKind> {
    let mut values = Vec::new();
    let mut columns = 0usize;
    let mut rows = 0usize;
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let mut count = 0usize;
        let mut pos = 0usize;
        while pos < line.len() {
            while pos < line.len() && line[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos == line.len() {
                break;
            }
            let start = pos;
            while pos < line.len() && !line[pos].is_ascii_whitespace() {
                pos += 1;
            }
            let tok = &line[start..pos];
            let parsed = std::str::from_utf8(tok)
                .ok()
                .and_then(|s| s.parse::<f64>().ok());
            match parsed {
                Some(v) => values.push(v),
                None => {
                    return Err(MatrixErrorKind::NotANumber {
                        line: i + 1,
                        column: start + 1,
                        token: String::from_utf8_lossy(&tok[..tok.len().min(40)]).into_owned(),
                    });
                }
            }
            count += 1;
        }
        if count == 0 {
            continue;
        }
        rows += 1;
        if rows == 1 {
            columns = count;
        } else if count != columns {
            return Err(MatrixErrorKind::RowLength {
                line: i + 1,
                row: rows,
                found: count,
                expected: columns,
            });
        }
    }
    if rows == 0 {
        return Err(MatrixErrorKind::Empty);
    }
    if rows != columns {
        return Err(MatrixErrorKind::NotSquare { rows, columns });
    }
    Ok(Dissimilarity { n: rows, values })
}

fn parse_binary(bytes: &[u8], expected_n: usize) -> Result<Dissimilarity, MatrixErrorKind> {
    let want = 4u128
        .saturating_mul(expected_n as u128)
        .saturating_mul(expected_n as u128);
    if bytes.len() as u128 != want {
        let floats = bytes.len() / 4;
        let side = (floats as f64).sqrt().round() as usize;
        let hint = if bytes.len().is_multiple_of(4)
            && side.checked_mul(side) == Some(floats)
            && side > 0
        {
            format!(" (that is a {side}×{side} float32 matrix)")
        } else {
            String::new()
        };
        return Err(MatrixErrorKind::BinarySize {
            bytes: bytes.len() as u64,
            expected: expected_n,
            want,
            hint,
        });
    }
    if bytes.is_empty() {
        return Err(MatrixErrorKind::Empty);
    }
    let values = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
        .collect();
    Ok(Dissimilarity {
        n: expected_n,
        values,
    })
}

/// The fields of a `.npy` header this reader needs.
#[derive(Debug, Clone, PartialEq, Eq)]
struct NpyHeader {
    descr: String,
    fortran: bool,
    shape: Vec<u64>,
}

fn npy_err(msg: impl Into<String>) -> MatrixErrorKind {
    MatrixErrorKind::Npy(msg.into())
}

fn parse_npy(bytes: &[u8]) -> Result<Dissimilarity, MatrixErrorKind> {
    if !bytes.starts_with(NPY_MAGIC) {
        return Err(npy_err("missing the magic bytes \\x93NUMPY"));
    }
    let major = *bytes
        .get(6)
        .ok_or_else(|| npy_err("truncated before the version"))?;
    let (len, start) = match major {
        1 => {
            let b = bytes
                .get(8..10)
                .ok_or_else(|| npy_err("truncated before the header length"))?;
            (u16::from_le_bytes([b[0], b[1]]) as usize, 10usize)
        }
        2 | 3 => {
            let b = bytes
                .get(8..12)
                .ok_or_else(|| npy_err("truncated before the header length"))?;
            (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize, 12)
        }
        v => return Err(npy_err(format!("unsupported format version {v}"))),
    };
    let end = start
        .checked_add(len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| npy_err(format!("header length {len} runs past the end of the file")))?;
    let header =
        std::str::from_utf8(&bytes[start..end]).map_err(|_| npy_err("header is not text"))?;
    let h = parse_npy_header(header)?;
    let (size, big_endian) = match h.descr.as_str() {
        "<f4" | "=f4" => (4, false),
        ">f4" => (4, true),
        "<f8" | "=f8" => (8, false),
        ">f8" => (8, true),
        d => {
            return Err(npy_err(format!(
                "dtype {d:?} is not supported: save the matrix as float32 or float64"
            )));
        }
    };
    if h.shape.len() != 2 {
        return Err(npy_err(format!(
            "the array has {} dimensions ({:?}); a dissimilarity matrix is 2-D",
            h.shape.len(),
            h.shape
        )));
    }
    let (rows, cols) = (h.shape[0], h.shape[1]);
    let data = &bytes[end..];
    let want = (rows as u128)
        .saturating_mul(cols as u128)
        .saturating_mul(size as u128);
    if data.len() as u128 != want {
        return Err(npy_err(format!(
            "shape ({rows}, {cols}) of {size}-byte floats needs {want} data bytes, the file has {}",
            data.len()
        )));
    }
    if rows != cols {
        return Err(MatrixErrorKind::NotSquare {
            rows: rows as usize,
            columns: cols as usize,
        });
    }
    if rows == 0 {
        return Err(MatrixErrorKind::Empty);
    }
    let n = rows as usize;
    let mut values: Vec<f64> = if size == 4 {
        data.chunks_exact(4)
            .map(|c| {
                let b = [c[0], c[1], c[2], c[3]];
                (if big_endian {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                }) as f64
            })
            .collect()
    } else {
        data.chunks_exact(8)
            .map(|c| {
                let b = [c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]];
                if big_endian {
                    f64::from_be_bytes(b)
                } else {
                    f64::from_le_bytes(b)
                }
            })
            .collect()
    };
    if h.fortran {
        let mut t = vec![0.0; values.len()];
        for j in 0..n {
            for i in 0..n {
                t[i * n + j] = values[j * n + i];
            }
        }
        values = t;
    }
    Ok(Dissimilarity { n, values })
}

/// Parse the Python-literal header dict, e.g.
/// `{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }`.
fn parse_npy_header(h: &str) -> Result<NpyHeader, MatrixErrorKind> {
    let value_after = |key: &str| -> Result<&str, MatrixErrorKind> {
        let k1 = format!("'{key}'");
        let k2 = format!("\"{key}\"");
        let at = h
            .find(&k1)
            .map(|p| p + k1.len())
            .or_else(|| h.find(&k2).map(|p| p + k2.len()))
            .ok_or_else(|| npy_err(format!("header has no {key:?} entry")))?;
        let rest = h[at..].trim_start();
        rest.strip_prefix(':')
            .map(str::trim_start)
            .ok_or_else(|| npy_err(format!("header entry {key:?} has no ':'")))
    };
    let d = value_after("descr")?;
    let q = d
        .chars()
        .next()
        .filter(|c| *c == '\'' || *c == '"')
        .ok_or_else(|| npy_err("descr is not a string"))?;
    let descr = d[1..]
        .split(q)
        .next()
        .filter(|_| d[1..].contains(q))
        .ok_or_else(|| npy_err("unterminated descr string"))?
        .to_string();
    let f = value_after("fortran_order")?;
    let fortran = if f.starts_with("True") {
        true
    } else if f.starts_with("False") {
        false
    } else {
        return Err(npy_err("fortran_order is neither True nor False"));
    };
    let s = value_after("shape")?;
    let inner = s
        .strip_prefix('(')
        .and_then(|r| r.split(')').next().filter(|_| r.contains(')')))
        .ok_or_else(|| npy_err("shape is not a tuple"))?;
    let mut shape = Vec::new();
    for part in inner.split(',') {
        let p = part.trim().trim_end_matches('L');
        if p.is_empty() {
            continue;
        }
        shape
            .push(p.parse::<u64>().map_err(|_| {
                npy_err(format!("shape entry {p:?} is not a non-negative integer"))
            })?);
        if shape.len() > 32 {
            return Err(npy_err("shape has more than 32 dimensions"));
        }
    }
    Ok(NpyHeader {
        descr,
        fortran,
        shape,
    })
}

/// Encode a matrix as `.npy` (float64, C order): for writing examples and tests.
pub fn to_npy_f64(m: &Dissimilarity) -> Vec<u8> {
    npy_bytes(m, "<f8", |v, out| out.extend_from_slice(&v.to_le_bytes()))
}

/// Encode a matrix as `.npy` (float32, C order).
pub fn to_npy_f32(m: &Dissimilarity) -> Vec<u8> {
    npy_bytes(m, "<f4", |v, out| {
        out.extend_from_slice(&(v as f32).to_le_bytes())
    })
}

fn npy_bytes(m: &Dissimilarity, descr: &str, put: impl Fn(f64, &mut Vec<u8>)) -> Vec<u8> {
    npy_encode(m.n, m.n, &m.values, descr, put)
}

/// Encode a row-major `rows × cols` matrix as `.npy` float64 (C order), e.g.
/// eigenvectors or descriptors for NumPy.
pub fn npy_f64(rows: usize, cols: usize, row_major: &[f64]) -> Vec<u8> {
    npy_encode(rows, cols, row_major, "<f8", |v, out| {
        out.extend_from_slice(&v.to_le_bytes())
    })
}

fn npy_encode(
    rows: usize,
    cols: usize,
    values: &[f64],
    descr: &str,
    put: impl Fn(f64, &mut Vec<u8>),
) -> Vec<u8> {
    debug_assert_eq!(values.len(), rows * cols);
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // Pad so that magic + version + length + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + values.len() * 8);
    out.extend_from_slice(NPY_MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for &v in values {
        put(v, &mut out);
    }
    out
}

/// Encode a matrix as PSB binary (float32 little-endian, row-major).
pub fn to_binary_f32(m: &Dissimilarity) -> Vec<u8> {
    m.values
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect()
}

/// Encode a matrix in the SHREC text format (shortest round-trip decimal).
pub fn to_text(m: &Dissimilarity) -> String {
    let mut s = String::new();
    for i in 0..m.n {
        let row: Vec<String> = m.row(i).iter().map(|v| format!("{v}")).collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_names_parse_and_an_unknown_one_is_named() {
        assert_eq!("npy".parse::<Format>(), Ok(Format::Npy));
        assert_eq!("auto".parse::<Format>(), Ok(Format::Auto));
        let e = "csv".parse::<Format>().unwrap_err();
        assert_eq!(e.given, "csv");
        assert!(e.to_string().contains("\"csv\""), "{e}");
    }

    fn p() -> &'static Path {
        Path::new("m.txt")
    }

    fn m3() -> Dissimilarity {
        Dissimilarity::new(3, vec![0.0, 1.5, 2.0, 1.0, 0.0, 3.0, 2.25, 3.0, 0.0]).unwrap()
    }

    #[test]
    fn text_roundtrip_and_blank_lines() {
        let m = m3();
        let t = format!("\n{}\n\n", to_text(&m));
        assert_eq!(parse_matrix(t.as_bytes(), p(), Format::Text, 3).unwrap(), m);
        assert_eq!(parse_matrix(t.as_bytes(), p(), Format::Auto, 3).unwrap(), m);
    }

    #[test]
    fn binary_and_npy_roundtrip() {
        let m = m3();
        for (bytes, f) in [
            (to_binary_f32(&m), Format::Binary),
            (to_binary_f32(&m), Format::Auto),
            (to_npy_f32(&m), Format::Npy),
            (to_npy_f64(&m), Format::Auto),
        ] {
            assert_eq!(parse_matrix(&bytes, p(), f, 3).unwrap(), m, "{f:?}");
        }
    }

    #[test]
    fn npy_fortran_order_and_big_endian() {
        // Column-major 2x2 [[1,2],[3,4]] stored as 1,3,2,4 big-endian float64.
        let mut b = NPY_MAGIC.to_vec();
        b.extend_from_slice(&[1, 0]);
        let h = "{'descr': '>f8', 'fortran_order': True, 'shape': (2, 2), }\n";
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        for v in [1.0f64, 3.0, 2.0, 4.0] {
            b.extend_from_slice(&v.to_be_bytes());
        }
        let m = parse_matrix(&b, p(), Format::Auto, 2).unwrap();
        assert_eq!(m.values, vec![1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn text_errors_name_positions() {
        let e = parse_matrix(b"0 1\n1 x2\n", p(), Format::Text, 2).unwrap_err();
        assert_eq!(
            e.kind,
            MatrixErrorKind::NotANumber {
                line: 2,
                column: 3,
                token: "x2".into()
            }
        );
        assert!(e.to_string().starts_with("m.txt: line 2, column 3"), "{e}");
        let e = parse_matrix(b"0 1\n1 nan\n", p(), Format::Text, 2).unwrap_err();
        assert!(matches!(
            e.kind,
            MatrixErrorKind::NonFinite {
                row: 2,
                column: 2,
                ..
            }
        ));
        let e = parse_matrix(b"0 1\n\n1 2 3\n", p(), Format::Text, 2).unwrap_err();
        assert!(matches!(
            e.kind,
            MatrixErrorKind::RowLength {
                line: 3,
                row: 2,
                found: 3,
                expected: 2
            }
        ));
        let e = parse_matrix(b"0 1 2\n1 2 3\n", p(), Format::Text, 2).unwrap_err();
        assert_eq!(
            e.kind,
            MatrixErrorKind::NotSquare {
                rows: 2,
                columns: 3
            }
        );
        let e = parse_matrix(b"0 1\n1 0\n", p(), Format::Text, 3).unwrap_err();
        assert_eq!(e.kind, MatrixErrorKind::WrongSize { n: 2, expected: 3 });
        let e = parse_matrix(b"\n \n", p(), Format::Text, 3).unwrap_err();
        assert_eq!(e.kind, MatrixErrorKind::Empty);
    }

    #[test]
    fn binary_errors() {
        let mut m = m3();
        m.values[5] = f64::INFINITY;
        let e = parse_matrix(&to_binary_f32(&m), p(), Format::Binary, 3).unwrap_err();
        assert!(
            matches!(
                e.kind,
                MatrixErrorKind::NonFinite {
                    row: 2,
                    column: 3,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_matrix(&to_binary_f32(&m3()), p(), Format::Binary, 4).unwrap_err();
        assert!(e.to_string().contains("3×3 float32"), "{e}");
        let e = parse_matrix(&[0xff, 0, 0], p(), Format::Auto, 4).unwrap_err();
        assert!(
            matches!(
                e.kind,
                MatrixErrorKind::Undecidable {
                    byte: 0xff,
                    offset: 0,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn npy_errors() {
        let good = to_npy_f64(&m3());
        let e = parse_matrix(&good[..good.len() - 1], p(), Format::Npy, 3).unwrap_err();
        assert!(e.to_string().contains("data bytes"), "{e}");
        let h = String::from_utf8_lossy(&good[10..]).replace("<f8", "<i8");
        let mut b = good[..10].to_vec();
        b.extend_from_slice(h.as_bytes());
        let e = parse_matrix(&b, p(), Format::Npy, 3).unwrap_err();
        assert!(e.to_string().contains("float32 or float64"), "{e}");
        // A header claiming 10^12 × 10^12 must fail without allocating.
        let mut b = NPY_MAGIC.to_vec();
        b.extend_from_slice(&[1, 0]);
        let h =
            "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 1000000000000), }\n";
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        let e = parse_matrix(&b, p(), Format::Npy, 3).unwrap_err();
        assert!(e.to_string().contains("data bytes"), "{e}");
        let e = parse_matrix(
            &to_npy_f64(&Dissimilarity::new(1, vec![0.0]).unwrap())[..],
            p(),
            Format::Npy,
            2,
        )
        .unwrap_err();
        assert_eq!(e.kind, MatrixErrorKind::WrongSize { n: 1, expected: 2 });
    }
}
