//! OFF (Object File Format) reader and writer.
//!
//! Reads ASCII `OFF`, `COFF`, `NOFF`, `CNOFF` (also with the `ST` texture prefix; the
//! colour, normal and texture columns are ignored) and the binary `OFF BINARY` variant of
//! plain OFF. Counts may follow the magic word on the same line; `#` comments and blank
//! lines may appear anywhere. The values of a vertex (x y z and extra columns) must be on
//! one line, as must a face (`k i1 … ik` and optional colour columns). Polygons with more
//! than 3 vertices are fan-triangulated: `(i1, ij, ij+1)` for j = 2..k−1. A file with 0
//! faces is read as a point cloud ([`Shape::Cloud`]).
//!
//! The reader never allocates more than the input can hold, whatever the header says.

use std::io::{self, Write};

use super::error::{Location, ShapeError};
use super::lex::{Lexer, Tok, coordinate, parse_u64, syntax};
use super::{Mesh, PointCloud, Shape};

/// Read an OFF file held in memory.
pub fn read_off_from_bytes(bytes: &[u8]) -> Result<Shape, ShapeError> {
    let mut lx = Lexer::new(bytes);
    let magic = lx.next_tok().ok_or(ShapeError::Header {
        at: Location::EndOfFile,
        message: "empty file: expected the magic word OFF".into(),
    })?;
    let prefix = magic
        .text
        .strip_suffix(b"OFF")
        .ok_or_else(|| ShapeError::Header {
            at: magic.at(),
            message: format!(
                "expected the magic word OFF (or COFF, NOFF, CNOFF), found {:?}",
                magic.shown()
            ),
        })?;
    let p = prefix.strip_prefix(b"ST").unwrap_or(prefix);
    let p = p.strip_prefix(b"C").unwrap_or(p);
    let p = p.strip_prefix(b"N").unwrap_or(p);
    if !p.is_empty() {
        return Err(ShapeError::Header {
            at: magic.at(),
            message: format!(
                "unsupported OFF variant {:?} (supported: OFF, COFF, NOFF, CNOFF, with optional ST prefix; 4OFF and nOFF are not)",
                magic.shown()
            ),
        });
    }
    let mut peek = lx;
    if let Some(t) = peek.next_on_line(magic.line)
        && t.text == b"BINARY"
    {
        if !prefix.is_empty() {
            return Err(ShapeError::Header {
                at: t.at(),
                message: format!(
                    "binary {:?} is not supported (only plain binary OFF)",
                    magic.shown()
                ),
            });
        }
        peek.skip_rest_of_line();
        return read_binary_off(&bytes[peek.pos()..], peek.pos());
    }
    let (nv, tv) = header_count(&mut lx, "vertex")?;
    let (nf, tf) = header_count(&mut lx, "face")?;
    // The edge count is optional (and ignored) when the line ends after the face count.
    if let Some(t) = lx.next_on_line(tf.line)
        && parse_u64(t.text).is_none()
    {
        return Err(syntax(&t, "the edge count (a non-negative integer)"));
    }
    if nv == 0 {
        return Err(ShapeError::NoVertices { at: tv.at() });
    }

    // Preallocate no more than the rest of the input can hold: a vertex takes at least
    // 6 bytes ("0 0 0\n"), a triangle at least 4 bytes of a face line.
    let cap_v = (nv as usize).min(lx.remaining() / 6 + 1);
    let mut vertices: Vec<[f64; 3]> = Vec::with_capacity(cap_v);
    for v in 0..nv as usize {
        let Some(first) = lx.next_tok() else {
            return Err(ShapeError::CountMismatch {
                at: Location::Line(lx.last_line()),
                what: "vertices",
                header: nv,
                found: v as u64,
            });
        };
        let mut p = [0.0; 3];
        for (c, slot) in p.iter_mut().enumerate() {
            let t = if c == 0 {
                first
            } else {
                lx.next_on_line(first.line)
                    .ok_or_else(|| ShapeError::Syntax {
                        at: Location::Line(first.line),
                        expected: format!("3 coordinates for vertex {v} on one line"),
                        found: format!("{c} value(s)"),
                    })?
            };
            *slot = coordinate(&t, c, v)?;
        }
        vertices.push(p);
        lx.skip_rest_of_line();
    }

    if nf == 0 {
        expect_end(&mut lx, "vertices", nv)?;
        return Ok(Shape::Cloud(PointCloud { points: vertices }));
    }

    let n = vertices.len();
    let cap_f = (nf as usize).min(lx.remaining() / 4 + 1);
    let mut faces: Vec<[usize; 3]> = Vec::with_capacity(cap_f);
    for f in 0..nf as usize {
        let Some(kt) = lx.next_tok() else {
            return Err(ShapeError::CountMismatch {
                at: Location::Line(lx.last_line()),
                what: "faces",
                header: nf,
                found: f as u64,
            });
        };
        let k = parse_u64(kt.text).ok_or_else(|| {
            syntax(
                &kt,
                format!("the vertex count of face {f} (a non-negative integer)"),
            )
        })?;
        if k < 3 {
            return Err(ShapeError::FaceTooSmall {
                at: kt.at(),
                face: f,
                count: k,
            });
        }
        let mut first = 0usize;
        let mut prev = 0usize;
        for j in 0..k {
            let t = lx.next_on_line(kt.line).ok_or_else(|| ShapeError::Syntax {
                at: Location::Line(kt.line),
                expected: format!("{k} vertex indices for face {f} on one line"),
                found: format!("{j} index(es)"),
            })?;
            let idx = parse_u64(t.text).ok_or_else(|| {
                syntax(
                    &t,
                    format!("a vertex index of face {f} (a non-negative integer)"),
                )
            })?;
            if idx >= n as u64 {
                return Err(ShapeError::FaceIndexOutOfRange {
                    at: t.at(),
                    face: f,
                    position: j as usize,
                    index: i64::try_from(idx).unwrap_or(i64::MAX),
                    vertex_count: n,
                    first_index: 0,
                });
            }
            let idx = idx as usize;
            match j {
                0 => first = idx,
                1 => {}
                _ => faces.push([first, prev, idx]),
            }
            prev = idx;
        }
        lx.skip_rest_of_line();
    }
    expect_end(&mut lx, "faces", nf)?;
    Ok(Shape::Mesh(Mesh { vertices, faces }))
}

/// Read an OFF file held in a string.
pub fn read_off_from_str(s: &str) -> Result<Shape, ShapeError> {
    read_off_from_bytes(s.as_bytes())
}

fn header_count<'a>(lx: &mut Lexer<'a>, what: &str) -> Result<(u64, Tok<'a>), ShapeError> {
    let t = lx.next_tok().ok_or_else(|| ShapeError::Truncated {
        at: Location::Line(lx.line()),
        expected: format!("the {what} count in the OFF header"),
    })?;
    let v = parse_u64(t.text)
        .ok_or_else(|| syntax(&t, format!("the {what} count (a non-negative integer)")))?;
    Ok((v, t))
}

fn expect_end(lx: &mut Lexer<'_>, what: &'static str, header: u64) -> Result<(), ShapeError> {
    match lx.next_tok() {
        None => Ok(()),
        Some(t) => Err(ShapeError::Syntax {
            at: t.at(),
            expected: format!(
                "end of file after the {header} {what} the header announces (wrong counts?)"
            ),
            found: t.shown(),
        }),
    }
}

/// Binary OFF (Princeton spec): big-endian int32 counts nv nf ne, nv × 3 float32, then per
/// face int32 k, k int32 indices, int32 ncolour, ncolour float32.
fn read_binary_off(b: &[u8], base: usize) -> Result<Shape, ShapeError> {
    let mut pos = 0usize;
    let i32_at = |pos: &mut usize, what: &dyn Fn() -> String| -> Result<i32, ShapeError> {
        match b.get(*pos..*pos + 4) {
            Some(s) => {
                *pos += 4;
                Ok(i32::from_be_bytes([s[0], s[1], s[2], s[3]]))
            }
            None => Err(ShapeError::Truncated {
                at: Location::Byte(base + *pos),
                expected: what(),
            }),
        }
    };
    let count = |v: i32, what: &str, at: usize| -> Result<usize, ShapeError> {
        usize::try_from(v).map_err(|_| ShapeError::Header {
            at: Location::Byte(base + at),
            message: format!("negative {what} count {v}"),
        })
    };
    let nv = i32_at(&mut pos, &|| "the vertex count (int32)".into())?;
    let nv = count(nv, "vertex", 0)?;
    let nf = i32_at(&mut pos, &|| "the face count (int32)".into())?;
    let nf = count(nf, "face", 4)?;
    i32_at(&mut pos, &|| "the edge count (int32)".into())?;
    if nv == 0 {
        return Err(ShapeError::NoVertices {
            at: Location::Byte(base),
        });
    }
    let mut vertices = Vec::with_capacity(nv.min(b.len() / 12 + 1));
    for v in 0..nv {
        let mut p = [0.0; 3];
        for (c, slot) in p.iter_mut().enumerate() {
            let at = pos;
            let bits = i32_at(&mut pos, &|| {
                format!("coordinate {c} of vertex {v} (header says {nv} vertices)")
            })?;
            let x = f64::from(f32::from_bits(bits as u32));
            if !x.is_finite() {
                return Err(ShapeError::NonFinite {
                    at: Location::Byte(base + at),
                    vertex: v,
                    value: x,
                });
            }
            *slot = x;
        }
        vertices.push(p);
    }
    if nf == 0 {
        return Ok(Shape::Cloud(PointCloud { points: vertices }));
    }
    let mut faces = Vec::with_capacity(nf.min(b.len() / 16 + 1));
    for f in 0..nf {
        let at = pos;
        let k = i32_at(&mut pos, &|| {
            format!("the vertex count of face {f} (header says {nf} faces)")
        })?;
        if k < 3 {
            return Err(ShapeError::FaceTooSmall {
                at: Location::Byte(base + at),
                face: f,
                count: u64::try_from(k).unwrap_or(0),
            });
        }
        let (mut first, mut prev) = (0usize, 0usize);
        for j in 0..k as usize {
            let at = pos;
            let idx = i32_at(&mut pos, &|| format!("vertex index {j} of face {f}"))?;
            let i = match usize::try_from(idx) {
                Ok(i) if i < nv => i,
                _ => {
                    return Err(ShapeError::FaceIndexOutOfRange {
                        at: Location::Byte(base + at),
                        face: f,
                        position: j,
                        index: i64::from(idx),
                        vertex_count: nv,
                        first_index: 0,
                    });
                }
            };
            match j {
                0 => first = i,
                1 => {}
                _ => faces.push([first, prev, i]),
            }
            prev = i;
        }
        let at = pos;
        let nc = i32_at(&mut pos, &|| format!("the colour count of face {f}"))?;
        let nc = usize::try_from(nc)
            .ok()
            .filter(|&c| c <= 4)
            .ok_or_else(|| ShapeError::Syntax {
                at: Location::Byte(base + at),
                expected: format!("a colour count 0..=4 for face {f}"),
                found: nc.to_string(),
            })?;
        for c in 0..nc {
            i32_at(&mut pos, &|| format!("colour component {c} of face {f}"))?;
        }
    }
    Ok(Shape::Mesh(Mesh { vertices, faces }))
}

/// Format a coordinate so that parsing it gives back the same `f64` (shortest
/// round-trip representation; exponent form for very large or small magnitudes).
pub fn format_coord(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Write positions and triangles as ASCII OFF (`faces` empty: a vertex-only OFF, which
/// reads back as a point cloud). Coordinates round-trip exactly.
pub fn write_off_to<W: Write>(
    w: &mut W,
    positions: &[[f64; 3]],
    faces: &[[usize; 3]],
) -> io::Result<()> {
    writeln!(w, "OFF")?;
    writeln!(w, "{} {} 0", positions.len(), faces.len())?;
    for p in positions {
        writeln!(
            w,
            "{} {} {}",
            format_coord(p[0]),
            format_coord(p[1]),
            format_coord(p[2])
        )?;
    }
    for f in faces {
        writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
    }
    Ok(())
}

/// A shape as ASCII OFF text (see [`write_off_to`]).
pub fn write_off(shape: &Shape) -> String {
    match shape {
        Shape::Mesh(m) => write_mesh_off(m),
        Shape::Cloud(c) => write_cloud_off(c),
    }
}

/// A mesh as ASCII OFF text.
pub fn write_mesh_off(mesh: &Mesh) -> String {
    let mut out = Vec::with_capacity(mesh.vertices.len() * 40 + mesh.faces.len() * 16 + 16);
    // Writing to a Vec<u8> cannot fail.
    let _ = write_off_to(&mut out, &mesh.vertices, &mesh.faces);
    String::from_utf8_lossy(&out).into_owned()
}

/// A point cloud as vertex-only ASCII OFF text.
pub fn write_cloud_off(cloud: &PointCloud) -> String {
    let mut out = Vec::with_capacity(cloud.points.len() * 40 + 16);
    let _ = write_off_to(&mut out, &cloud.points, &[]);
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_on_magic_line_and_comments() {
        let s = "OFF 3 1 0 # counts here\n# c\n\n0 0 0\n1 0 0 # x\n0 1 0\n3 0 1 2\n";
        let Shape::Mesh(m) = read_off_from_str(s).unwrap() else {
            panic!("mesh expected")
        };
        assert_eq!(
            m.vertices,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn edge_count_optional() {
        let s = "OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert!(matches!(read_off_from_str(s), Ok(Shape::Mesh(_))));
    }

    #[test]
    fn format_coord_round_trips_extremes() {
        for x in [
            0.1,
            -0.0,
            1e-300,
            5e-324,
            1.7976931348623157e308,
            123_456_789.123_456_79,
            1e16,
            9_999_999_999_999_998.0,
        ] {
            let s = format_coord(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }
}
