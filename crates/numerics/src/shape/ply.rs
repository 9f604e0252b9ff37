//! PLY reader (ASCII, binary little endian, binary big endian) built on `ply-rs-bw`.
//!
//! The header is parsed by `ply-rs-bw`; the payload is read element by element so that
//! errors name the element and its index (and, in ASCII files, the line). Required: an
//! element `vertex` with scalar properties `x`, `y`, `z` (any numeric type, usually float
//! or double). Optional: an element `face` with a list property `vertex_indices` or
//! `vertex_index` of any integer type; polygons are fan-triangulated. Other elements and
//! properties are skipped. No faces (no `face` element, or 0 of them) gives a point cloud.

use std::io::ErrorKind;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Property, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};

use super::error::{Location, ShapeError};
use super::{Mesh, PointCloud, Shape};

/// A vertex: x, y, z (other properties ignored).
#[derive(Default)]
struct PlyVertex {
    p: [f64; 3],
    seen: u8,
}

fn scalar_f64(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => f64::from(v),
        Property::UChar(v) => f64::from(v),
        Property::Short(v) => f64::from(v),
        Property::UShort(v) => f64::from(v),
        Property::Int(v) => f64::from(v),
        Property::UInt(v) => f64::from(v),
        Property::Float(v) => f64::from(v),
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        let c = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        match scalar_f64(&p) {
            Some(v) => {
                self.p[c] = v;
                self.seen |= 1 << c;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

/// A face: its vertex index list (other properties ignored).
#[derive(Default)]
struct PlyFace {
    idx: Vec<i64>,
}

fn is_index_name(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        if !is_index_name(name) {
            return PropertyAccessResult::Ignored;
        }
        self.idx = match p {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// Any other element: everything ignored.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn is_int(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

fn strip_line_prefix(msg: String) -> String {
    // ply-rs-bw prefixes messages with "Line N: "; the location is reported separately.
    if let Some(rest) = msg.strip_prefix("Line ")
        && let Some(i) = rest.find(": ")
        && rest[..i].bytes().all(|c| c.is_ascii_digit())
    {
        return rest[i + 2..].to_string();
    }
    msg
}

fn one_line(msg: &str) -> String {
    msg.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The payload cursor: remaining bytes and (for ASCII) the current 1-based line.
struct Payload<'a> {
    rest: &'a [u8],
    line: usize,
    encoding: Encoding,
}

impl Payload<'_> {
    /// Read element `index` of `def` into an `E`.
    fn element<E: PropertyAccess>(
        &mut self,
        parser: &Parser<E>,
        def: &ElementDef,
        index: usize,
    ) -> Result<E, ShapeError> {
        let ascii = self.encoding == Encoding::Ascii;
        let at = Location::Element {
            element: def.name.clone(),
            index,
            line: ascii.then_some(self.line),
        };
        let truncated = |at: Location| ShapeError::Truncated {
            at,
            expected: format!(
                "{} {} elements as the header says, the file ends after {index}",
                def.count, def.name
            ),
        };
        let result = match self.encoding {
            Encoding::Ascii => {
                if self.rest.is_empty() {
                    return Err(truncated(at));
                }
                let end = self
                    .rest
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(self.rest.len(), |i| i + 1);
                let (line, rest) = self.rest.split_at(end);
                self.rest = rest;
                self.line += 1;
                let line = std::str::from_utf8(line).map_err(|_| ShapeError::Syntax {
                    at: at.clone(),
                    expected: "an ASCII data line".into(),
                    found: "bytes that are not UTF-8".into(),
                })?;
                parser.read_ascii_element(line, def)
            }
            Encoding::BinaryLittleEndian => parser.read_little_endian_element(&mut self.rest, def),
            Encoding::BinaryBigEndian => parser.read_big_endian_element(&mut self.rest, def),
        };
        result.map_err(|e| {
            if e.kind() == ErrorKind::UnexpectedEof {
                truncated(at)
            } else {
                ShapeError::Invalid {
                    at,
                    message: one_line(&strip_line_prefix(e.to_string())),
                }
            }
        })
    }
}

/// Read a PLY file held in memory.
pub fn read_ply_from_bytes(bytes: &[u8]) -> Result<Shape, ShapeError> {
    let mut reader = Reader::new(bytes);
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| ShapeError::Header {
            at: Location::Header { line: e.line() },
            message: one_line(&strip_line_prefix(e.to_string())),
        })?;
    let first_data_line = reader.line().max(1);
    let mut payload = Payload {
        rest: reader.into_inner(),
        line: first_data_line,
        encoding: header.encoding,
    };
    let header_err = |message: String| ShapeError::Header {
        at: Location::Header { line: None },
        message,
    };

    let vdef = header
        .elements
        .get("vertex")
        .ok_or_else(|| header_err("no element 'vertex'".into()))?;
    for c in ["x", "y", "z"] {
        match vdef.properties.get(c).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(header_err(format!(
                    "vertex property '{c}' is a list, expected a number"
                )));
            }
            None => {
                return Err(header_err(format!(
                    "element 'vertex' has no property '{c}'"
                )));
            }
        }
    }
    let nv = vdef.count;
    if nv == 0 {
        return Err(ShapeError::NoVertices {
            at: Location::Header { line: None },
        });
    }
    if let Some(fdef) = header.elements.get("face").filter(|d| d.count > 0) {
        let ok = fdef.properties.iter().any(|(name, p)| {
            is_index_name(name) && matches!(&p.data_type, PropertyType::List(_, t) if is_int(t))
        });
        if !ok {
            return Err(header_err(
                "element 'face' has no integer list property 'vertex_indices' or 'vertex_index'"
                    .into(),
            ));
        }
    }
    for (name, def) in &header.elements {
        if def.count > 0 && def.properties.is_empty() {
            return Err(header_err(format!(
                "element '{name}' has {} items but no properties",
                def.count
            )));
        }
    }

    // Preallocate no more than the payload can hold (a vertex takes at least 3 bytes, a
    // triangle at least 2).
    let room = payload.rest.len();
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[usize; 3]> = Vec::new();
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                let parser = Parser::<PlyVertex>::new();
                vertices.reserve(def.count.min(room / 3 + 1));
                for i in 0..def.count {
                    let line = payload.line;
                    let v = payload.element(&parser, def, i)?;
                    if let Some(&x) = v.p.iter().find(|x| !x.is_finite()) {
                        return Err(ShapeError::NonFinite {
                            at: Location::Element {
                                element: name.clone(),
                                index: i,
                                line: (payload.encoding == Encoding::Ascii).then_some(line),
                            },
                            vertex: i,
                            value: x,
                        });
                    }
                    vertices.push(v.p);
                }
            }
            "face" => {
                let parser = Parser::<PlyFace>::new();
                faces.reserve(def.count.min(room / 2 + 1));
                for i in 0..def.count {
                    let line = payload.line;
                    let f = payload.element(&parser, def, i)?;
                    let at = || Location::Element {
                        element: name.clone(),
                        index: i,
                        line: (payload.encoding == Encoding::Ascii).then_some(line),
                    };
                    if f.idx.len() < 3 {
                        return Err(ShapeError::FaceTooSmall {
                            at: at(),
                            face: i,
                            count: f.idx.len() as u64,
                        });
                    }
                    let mut tri = [0usize; 3];
                    for (j, &ix) in f.idx.iter().enumerate() {
                        let u = match usize::try_from(ix) {
                            Ok(u) if u < nv => u,
                            _ => {
                                return Err(ShapeError::FaceIndexOutOfRange {
                                    at: at(),
                                    face: i,
                                    position: j,
                                    index: ix,
                                    vertex_count: nv,
                                    first_index: 0,
                                });
                            }
                        };
                        match j {
                            0 => tri[0] = u,
                            1 => tri[1] = u,
                            _ => {
                                tri[2] = u;
                                faces.push(tri);
                                tri[1] = u;
                            }
                        }
                    }
                }
            }
            _ => {
                let parser = Parser::<Skip>::new();
                for i in 0..def.count {
                    payload.element(&parser, def, i)?;
                }
            }
        }
    }
    if faces.is_empty() {
        Ok(Shape::Cloud(PointCloud { points: vertices }))
    } else {
        Ok(Shape::Mesh(Mesh { vertices, faces }))
    }
}
