//! A small byte tokenizer shared by the text readers (OFF, OBJ): whitespace-separated
//! tokens, `#` comments to the end of the line, 1-based line and column tracking.

use super::error::{Location, ShapeError};

/// A token with its 1-based line and column.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tok<'a> {
    pub text: &'a [u8],
    pub line: usize,
    pub col: usize,
}

impl Tok<'_> {
    pub fn at(&self) -> Location {
        Location::LineColumn {
            line: self.line,
            column: self.col,
        }
    }

    /// The token as text for messages (lossy, shortened).
    pub fn shown(&self) -> String {
        let t = &self.text[..self.text.len().min(40)];
        let mut s = String::from_utf8_lossy(t).into_owned();
        if self.text.len() > 40 {
            s.push('…');
        }
        s
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Lexer<'a> {
    b: &'a [u8],
    pos: usize,
    line: usize,
    line_start: usize,
    last_line: usize,
}

#[inline]
fn is_space(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c)
}

impl<'a> Lexer<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Lexer {
            b,
            pos: 0,
            line: 1,
            line_start: 0,
            last_line: 1,
        }
    }

    /// Current 1-based line.
    pub fn line(&self) -> usize {
        self.line
    }

    /// Line of the last token returned (1 before any).
    pub fn last_line(&self) -> usize {
        self.last_line
    }

    /// Byte offset of the next unread byte.
    pub fn pos(&self) -> usize {
        self.pos
    }

    /// Bytes not yet consumed.
    pub fn remaining(&self) -> usize {
        self.b.len() - self.pos
    }

    /// The next token, skipping whitespace and comments; `None` at the end of input.
    #[inline]
    pub fn next_tok(&mut self) -> Option<Tok<'a>> {
        let b = self.b;
        loop {
            let c = *b.get(self.pos)?;
            if c == b'\n' {
                self.pos += 1;
                self.line += 1;
                self.line_start = self.pos;
            } else if is_space(c) {
                self.pos += 1;
            } else if c == b'#' {
                while let Some(&c) = b.get(self.pos) {
                    if c == b'\n' {
                        break;
                    }
                    self.pos += 1;
                }
            } else {
                break;
            }
        }
        let start = self.pos;
        while let Some(&c) = b.get(self.pos) {
            if is_space(c) || c == b'#' {
                break;
            }
            self.pos += 1;
        }
        self.last_line = self.line;
        Some(Tok {
            text: &b[start..self.pos],
            line: self.line,
            col: start - self.line_start + 1,
        })
    }

    /// The next token if it is on line `line`, else `None` (nothing consumed then).
    #[inline]
    pub fn next_on_line(&mut self, line: usize) -> Option<Tok<'a>> {
        let save = *self;
        match self.next_tok() {
            Some(t) if t.line == line => Some(t),
            _ => {
                *self = save;
                None
            }
        }
    }

    /// Skip everything up to and including the next newline.
    pub fn skip_rest_of_line(&mut self) {
        match self.b[self.pos..].iter().position(|&c| c == b'\n') {
            Some(i) => {
                self.pos += i + 1;
                self.line += 1;
                self.line_start = self.pos;
            }
            None => self.pos = self.b.len(),
        }
    }
}

/// Parse a non-negative decimal integer (optional leading `+`), `None` if not one or
/// larger than `u64::MAX`.
#[inline]
pub(crate) fn parse_u64(t: &[u8]) -> Option<u64> {
    let t = t.strip_prefix(b"+").unwrap_or(t);
    if t.is_empty() {
        return None;
    }
    let mut v: u64 = 0;
    for &c in t {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
    }
    Some(v)
}

/// Parse a decimal integer with optional sign.
#[inline]
pub(crate) fn parse_i64(t: &[u8]) -> Option<i64> {
    if let Some(rest) = t.strip_prefix(b"-") {
        let v = parse_u64(rest)?;
        if v <= i64::MAX as u64 + 1 {
            Some((v as i128).wrapping_neg() as i64)
        } else {
            None
        }
    } else {
        parse_u64(t).and_then(|v| i64::try_from(v).ok())
    }
}

/// Parse a floating-point number (any form Rust's `f64::from_str` accepts, which includes
/// `nan` and `inf`: callers check finiteness to report the vertex).
#[inline]
pub(crate) fn parse_f64(t: &[u8]) -> Option<f64> {
    std::str::from_utf8(t).ok()?.parse().ok()
}

/// Coordinate `c` of vertex `v` from token `t`: a syntax error if it is not a number,
/// [`ShapeError::NonFinite`] (at the token) if it is NaN or infinite.
pub(crate) fn coordinate(t: &Tok<'_>, c: usize, v: usize) -> Result<f64, ShapeError> {
    let x = parse_f64(t.text)
        .ok_or_else(|| syntax(t, format!("a number (coordinate {c} of vertex {v})")))?;
    if !x.is_finite() {
        return Err(ShapeError::NonFinite {
            at: t.at(),
            vertex: v,
            value: x,
        });
    }
    Ok(x)
}

/// A syntax error at token `t`.
pub(crate) fn syntax(t: &Tok<'_>, expected: impl Into<String>) -> ShapeError {
    ShapeError::Syntax {
        at: t.at(),
        expected: expected.into(),
        found: t.shown(),
    }
}
