//! Wavefront OBJ reader (geometry only).
//!
//! Reads `v x y z [w | r g b]` vertex lines and `f` polygon lines whose references are
//! `i`, `i/t`, `i//n` or `i/t/n` (1-based; negative = relative to the vertices defined so
//! far). Polygons are fan-triangulated as tobj does: `(v1, vj, vj+1)`. Every other
//! statement (`vt`, `vn`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, `p`, ...) is ignored; in
//! particular no material file is ever opened. All objects and groups of the file form one
//! mesh, with the vertices in file order (unreferenced vertices are kept). A file without
//! faces is read as a point cloud.
//!
//! Why not `tobj` itself: with its default features it stores coordinates as `f32`, it
//! renumbers vertices per object in order of first use (dropping unreferenced ones), it
//! turns 1- and 2-vertex faces into degenerate triangles when triangulating, and its errors
//! carry no line number. The test suite uses tobj as an independent oracle on the same
//! files (tests/shape_io.rs, `obj_agrees_with_tobj`).

use super::error::{Location, ShapeError};
use super::lex::{Lexer, coordinate, parse_i64, syntax};
use super::{Mesh, PointCloud, Shape};

/// A positive index referring to a vertex not yet defined when its face was read, checked
/// once all vertices are known.
struct Pending {
    line: usize,
    col: usize,
    face: usize,
    position: usize,
    index: i64,
}

/// Read an OBJ file held in memory.
pub fn read_obj_from_bytes(bytes: &[u8]) -> Result<Shape, ShapeError> {
    let mut lx = Lexer::new(bytes);
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[usize; 3]> = Vec::new();
    let mut pending: Vec<Pending> = Vec::new();
    let mut nface = 0usize;
    while let Some(kw) = lx.next_tok() {
        let line = kw.line;
        match kw.text {
            b"v" => {
                let v = vertices.len();
                let mut p = [0.0; 3];
                for (c, slot) in p.iter_mut().enumerate() {
                    let t = lx.next_on_line(line).ok_or_else(|| ShapeError::Syntax {
                        at: Location::Line(line),
                        expected: format!("3 coordinates for vertex {v}"),
                        found: format!("{c} value(s)"),
                    })?;
                    *slot = coordinate(&t, c, v)?;
                }
                vertices.push(p);
            }
            b"f" => {
                let f = nface;
                nface += 1;
                let n = vertices.len();
                let (mut first, mut prev, mut k) = (0usize, 0usize, 0usize);
                while let Some(t) = lx.next_on_line(line) {
                    let vref = t.text.split(|&c| c == b'/').next().unwrap_or(t.text);
                    let i = parse_i64(vref).filter(|&i| i != 0).ok_or_else(|| {
                        syntax(
                            &t,
                            format!(
                                "a vertex reference of face {f} (non-zero integer, optionally followed by /texture/normal)"
                            ),
                        )
                    })?;
                    let idx = if i < 0 {
                        // Relative: -1 is the last vertex defined so far.
                        match usize::try_from(i.unsigned_abs()) {
                            Ok(back) if back <= n => n - back,
                            _ => {
                                return Err(ShapeError::FaceIndexOutOfRange {
                                    at: t.at(),
                                    face: f,
                                    position: k,
                                    index: i,
                                    vertex_count: n,
                                    first_index: 1,
                                });
                            }
                        }
                    } else {
                        let idx = usize::try_from(i - 1).unwrap_or(usize::MAX);
                        if idx >= n {
                            pending.push(Pending {
                                line: t.line,
                                col: t.col,
                                face: f,
                                position: k,
                                index: i,
                            });
                        }
                        idx
                    };
                    match k {
                        0 => first = idx,
                        1 => {}
                        _ => faces.push([first, prev, idx]),
                    }
                    prev = idx;
                    k += 1;
                }
                if k < 3 {
                    return Err(ShapeError::FaceTooSmall {
                        at: kw.at(),
                        face: f,
                        count: k as u64,
                    });
                }
            }
            _ => {}
        }
        lx.skip_rest_of_line();
    }
    let n = vertices.len();
    if n == 0 {
        return Err(ShapeError::NoVertices {
            at: Location::EndOfFile,
        });
    }
    if let Some(p) = pending.into_iter().find(|p| p.index > n as i64) {
        return Err(ShapeError::FaceIndexOutOfRange {
            at: Location::LineColumn {
                line: p.line,
                column: p.col,
            },
            face: p.face,
            position: p.position,
            index: p.index,
            vertex_count: n,
            first_index: 1,
        });
    }
    if faces.is_empty() {
        return Ok(Shape::Cloud(PointCloud { points: vertices }));
    }
    Ok(Shape::Mesh(Mesh { vertices, faces }))
}

/// Read an OBJ file held in a string.
pub fn read_obj_from_str(s: &str) -> Result<Shape, ShapeError> {
    read_obj_from_bytes(s.as_bytes())
}
