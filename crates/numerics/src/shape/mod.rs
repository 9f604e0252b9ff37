//! Shapes (triangle meshes and point clouds) and their readers, class files and poses.
//!
//! A `Mesh` stores vertex positions and triangles (0-based vertex indices). A
//! `PointCloud` stores positions only. Readers live in submodules and return typed
//! errors that name the file and the line or element at fault.
//!
//! Readers: [`read_shape`] (by extension), [`read_shape_from_bytes`], and per format
//! [`off::read_off_from_bytes`], [`obj::read_obj_from_bytes`], [`ply::read_ply_from_bytes`].
//! Writer: [`off::write_off`] (exact round trip of every `f64`). See `docs/shapes.md`.

pub mod error;
mod lex;
pub mod obj;
pub mod off;
pub mod ply;
pub mod read;

pub use error::{Location, ShapeError};
pub use read::{ShapeFormat, read_shape, read_shape_from_bytes};

pub mod classes;
pub mod poses;

/// A triangle mesh: vertex positions and triangles as 0-based vertex indices.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[usize; 3]>,
}

/// A point cloud: positions only.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud {
    pub points: Vec<[f64; 3]>,
}

/// A shape as read from a file: a mesh, or a point cloud (e.g. a vertex-only OFF).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Mesh(Mesh),
    Cloud(PointCloud),
}

impl Shape {
    /// Vertex (or point) positions.
    pub fn positions(&self) -> &[[f64; 3]] {
        match self {
            Shape::Mesh(m) => &m.vertices,
            Shape::Cloud(c) => &c.points,
        }
    }
}
