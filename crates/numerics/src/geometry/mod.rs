//! See ARCHITECTURE.md for what this module holds.

pub mod adversarial;
pub mod builtin;
pub mod cloud_curvature;
pub mod curvature;
pub mod knn;
pub mod mesh_check;
pub mod primitives;
pub mod sampling;
pub mod star_sweep;
pub mod tangent;
pub mod vec3;
