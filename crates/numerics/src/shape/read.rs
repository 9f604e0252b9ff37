//! Reading a shape file of any supported format, chosen by its extension.

use std::path::Path;

use super::error::ShapeError;
use super::{Shape, obj, off, ply};

/// A supported shape file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeFormat {
    Off,
    Obj,
    Ply,
}

impl ShapeFormat {
    /// The format of a file, from its extension (case-insensitive: `.off`, `.obj`, `.ply`).
    pub fn from_path(path: &Path) -> Result<ShapeFormat, ShapeError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        match ext.to_ascii_lowercase().as_str() {
            "off" => Ok(ShapeFormat::Off),
            "obj" => Ok(ShapeFormat::Obj),
            "ply" => Ok(ShapeFormat::Ply),
            _ => Err(ShapeError::UnknownExtension { ext }),
        }
    }
}

/// Parse a shape held in memory in the given format (errors carry no path).
pub fn read_shape_from_bytes(bytes: &[u8], format: ShapeFormat) -> Result<Shape, ShapeError> {
    match format {
        ShapeFormat::Off => off::read_off_from_bytes(bytes),
        ShapeFormat::Obj => obj::read_obj_from_bytes(bytes),
        ShapeFormat::Ply => ply::read_ply_from_bytes(bytes),
    }
}

/// Read a shape file (OFF, OBJ or PLY by extension). Every error is a
/// [`ShapeError::WithPath`] naming `path`.
pub fn read_shape(path: &Path) -> Result<Shape, ShapeError> {
    let run = || -> Result<Shape, ShapeError> {
        let format = ShapeFormat::from_path(path)?;
        let bytes = std::fs::read(path)?;
        read_shape_from_bytes(&bytes, format)
    };
    run().map_err(|e| e.with_path(path))
}
