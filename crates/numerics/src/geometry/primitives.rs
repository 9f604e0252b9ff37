//! Analytic test meshes: icosphere, flat rectangle grid, cylinder and torus.
//!
//! Every vertex lies exactly (to round-off) on the analytic surface, and every
//! triangle is wound counter-clockwise seen from outside, so face normals
//! `(b − a) × (c − a)` point outward (for the flat grid: along +z). These meshes
//! are the independent truth of the operator and curvature tests and the inputs of
//! benchmarks.

use super::vec3::norm;
use crate::rng::Rng;
use crate::shape::Mesh;
use std::collections::HashMap;
use std::f64::consts::PI;

/// Invalid parameters of a primitive.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrimitiveError {
    #[error("parameter `{name}` is {value}, expected {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}

fn check_positive(name: &'static str, value: f64) -> Result<(), PrimitiveError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PrimitiveError::InvalidParameter {
            name,
            value,
            expected: "finite and > 0",
        })
    }
}

fn check_count(
    name: &'static str,
    value: usize,
    min: usize,
    max: usize,
) -> Result<(), PrimitiveError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(PrimitiveError::InvalidParameter {
            name,
            value: value as f64,
            expected: if min == 1 {
                "an integer in 1..=max"
            } else {
                "an integer >= 3 (<= max)"
            },
        })
    }
}

/// Largest subdivision level accepted by [`icosphere`] (10·4⁹+2 ≈ 2.6M vertices).
pub const MAX_ICOSPHERE_SUBDIVISIONS: usize = 9;
/// Largest per-axis resolution accepted by the grid, cylinder and torus builders.
pub const MAX_RESOLUTION: usize = 1 << 14;

fn scale_to(p: [f64; 3], radius: f64) -> [f64; 3] {
    let n = norm(p);
    [p[0] * radius / n, p[1] * radius / n, p[2] * radius / n]
}

/// The unit square [0, 1]² in the z = 0 plane as two triangles (0, 1, 2), (0, 2, 3),
/// normals along +z.
pub fn unit_square() -> Mesh {
    Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ],
        faces: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// Icosphere: the regular icosahedron, each triangle split into four
/// `subdivisions` times, every vertex projected onto the sphere of `radius`
/// centred at the origin. `10·4^s + 2` vertices, `20·4^s` faces, closed, outward
/// winding.
pub fn icosphere(subdivisions: usize, radius: f64) -> Result<Mesh, PrimitiveError> {
    check_positive("radius", radius)?;
    if subdivisions > MAX_ICOSPHERE_SUBDIVISIONS {
        return Err(PrimitiveError::InvalidParameter {
            name: "subdivisions",
            value: subdivisions as f64,
            expected: "<= 9",
        });
    }
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let base = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut vertices: Vec<[f64; 3]> = base.iter().map(|&p| scale_to(p, radius)).collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(usize, usize), usize> =
            HashMap::with_capacity(faces.len() * 3 / 2);
        let mut next = Vec::with_capacity(faces.len() * 4);
        let mut mid = |a: usize, b: usize, vertices: &mut Vec<[f64; 3]>| -> usize {
            let key = (a.min(b), a.max(b));
            *midpoint.entry(key).or_insert_with(|| {
                let (p, q) = (vertices[a], vertices[b]);
                let m = [
                    (p[0] + q[0]) / 2.0,
                    (p[1] + q[1]) / 2.0,
                    (p[2] + q[2]) / 2.0,
                ];
                vertices.push(scale_to(m, radius));
                vertices.len() - 1
            })
        };
        for &[a, b, c] in &faces {
            let ab = mid(a, b, &mut vertices);
            let bc = mid(b, c, &mut vertices);
            let ca = mid(c, a, &mut vertices);
            next.push([a, ab, ca]);
            next.push([b, bc, ab]);
            next.push([c, ca, bc]);
            next.push([ab, bc, ca]);
        }
        faces = next;
    }
    Ok(Mesh { vertices, faces })
}

/// Options of [`rectangle_grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct GridOptions {
    /// Displacement of each interior vertex, as a fraction of the cell size, drawn
    /// uniformly in `[-jitter, jitter]` per axis. Must be in `[0, 0.45]` so no
    /// triangle flips. 0 gives the regular grid.
    pub jitter: f64,
    /// Seed of the jitter (`Rng::seed_from`).
    pub seed: u64,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            jitter: 0.0,
            seed: 0,
        }
    }
}

/// Flat rectangle `[0,a] × [0,b]` in the plane z = 0, split into `nx × ny` cells
/// (`(nx+1)(ny+1)` vertices), each cell cut into two triangles along a diagonal
/// that alternates in a checkerboard pattern (so the mesh has no preferred
/// diagonal direction). Vertex `i + j·(nx+1)` sits at `(i·a/nx, j·b/ny, 0)` before
/// jitter; boundary vertices are never jittered. Winding: normals along +z.
pub fn rectangle_grid(
    a: f64,
    b: f64,
    nx: usize,
    ny: usize,
    options: &GridOptions,
) -> Result<Mesh, PrimitiveError> {
    check_positive("a", a)?;
    check_positive("b", b)?;
    check_count("nx", nx, 1, MAX_RESOLUTION)?;
    check_count("ny", ny, 1, MAX_RESOLUTION)?;
    if !(options.jitter.is_finite() && (0.0..=0.45).contains(&options.jitter)) {
        return Err(PrimitiveError::InvalidParameter {
            name: "jitter",
            value: options.jitter,
            expected: "in [0, 0.45]",
        });
    }
    let (hx, hy) = (a / nx as f64, b / ny as f64);
    let mut rng = Rng::seed_from(options.seed);
    let mut vertices = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            let (mut x, mut y) = (i as f64 * hx, j as f64 * hy);
            if options.jitter > 0.0 && i > 0 && i < nx && j > 0 && j < ny {
                x += (2.0 * rng.uniform() - 1.0) * options.jitter * hx;
                y += (2.0 * rng.uniform() - 1.0) * options.jitter * hy;
            }
            if i == nx {
                x = a;
            }
            if j == ny {
                y = b;
            }
            vertices.push([x, y, 0.0]);
        }
    }
    let id = |i: usize, j: usize| i + j * (nx + 1);
    let mut faces = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (p00, p10, p01, p11) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            if (i + j) % 2 == 0 {
                faces.push([p00, p10, p11]);
                faces.push([p00, p11, p01]);
            } else {
                faces.push([p00, p10, p01]);
                faces.push([p10, p11, p01]);
            }
        }
    }
    Ok(Mesh { vertices, faces })
}

/// Cylinder of `radius` around the z axis, z ∈ [0, height], with `n_around`
/// vertices per ring (≥ 3) and `n_along` segments along the axis (≥ 1). Ring
/// vertices are exactly on the cylinder. Open (`capped = false`: two boundary
/// loops) or closed by two caps; each cap is a fan around a centre vertex on the
/// axis (so capped meshes have 2 extra vertices and sharp rims). Outward winding.
pub fn cylinder(
    radius: f64,
    height: f64,
    n_around: usize,
    n_along: usize,
    capped: bool,
) -> Result<Mesh, PrimitiveError> {
    check_positive("radius", radius)?;
    check_positive("height", height)?;
    check_count("n_around", n_around, 3, MAX_RESOLUTION)?;
    check_count("n_along", n_along, 1, MAX_RESOLUTION)?;
    let mut vertices = Vec::with_capacity(n_around * (n_along + 1) + 2);
    for j in 0..=n_along {
        let z = height * j as f64 / n_along as f64;
        for i in 0..n_around {
            let u = 2.0 * PI * i as f64 / n_around as f64;
            vertices.push([radius * u.cos(), radius * u.sin(), z]);
        }
    }
    let id = |i: usize, j: usize| (i % n_around) + j * n_around;
    let mut faces = Vec::with_capacity(2 * n_around * n_along + 2 * n_around);
    for j in 0..n_along {
        for i in 0..n_around {
            faces.extend(quad(id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)));
        }
    }
    if capped {
        let bottom = vertices.len();
        vertices.push([0.0, 0.0, 0.0]);
        let top = vertices.len();
        vertices.push([0.0, 0.0, height]);
        for i in 0..n_around {
            faces.push([bottom, id(i + 1, 0), id(i, 0)]);
            faces.push([top, id(i, n_along), id(i + 1, n_along)]);
        }
    }
    Ok(Mesh { vertices, faces })
}

/// The two triangles [p00, p10, p11], [p00, p11, p01] of the grid quad with corners
/// p00, p10 (next in the first index), p01 (next in the second) and p11.
fn quad(p00: usize, p10: usize, p01: usize, p11: usize) -> [[usize; 3]; 2] {
    [[p00, p10, p11], [p00, p11, p01]]
}

/// Torus around the z axis with centre-circle radius `major` (R) and tube radius
/// `minor` (r < R): vertex (i, j) at angles u = 2πi/n_major around the axis and
/// v = 2πj/n_minor around the tube, position
/// `((R + r cos v) cos u, (R + r cos v) sin u, r sin v)`, index `i·n_minor + j`.
/// Closed, outward winding.
pub fn torus(
    major: f64,
    minor: f64,
    n_major: usize,
    n_minor: usize,
) -> Result<Mesh, PrimitiveError> {
    check_positive("major", major)?;
    check_positive("minor", minor)?;
    if minor >= major {
        return Err(PrimitiveError::InvalidParameter {
            name: "minor",
            value: minor,
            expected: "< major",
        });
    }
    check_count("n_major", n_major, 3, MAX_RESOLUTION)?;
    check_count("n_minor", n_minor, 3, MAX_RESOLUTION)?;
    let mut vertices = Vec::with_capacity(n_major * n_minor);
    for i in 0..n_major {
        let u = 2.0 * PI * i as f64 / n_major as f64;
        for j in 0..n_minor {
            let v = 2.0 * PI * j as f64 / n_minor as f64;
            let rho = major + minor * v.cos();
            vertices.push([rho * u.cos(), rho * u.sin(), minor * v.sin()]);
        }
    }
    let id = |i: usize, j: usize| (i % n_major) * n_minor + (j % n_minor);
    let mut faces = Vec::with_capacity(2 * n_major * n_minor);
    for i in 0..n_major {
        for j in 0..n_minor {
            faces.extend(quad(id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)));
        }
    }
    Ok(Mesh { vertices, faces })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vec3::{cross, dot};

    fn signed_volume(m: &Mesh) -> f64 {
        m.faces
            .iter()
            .map(|&[a, b, c]| {
                let (p, q, r) = (m.vertices[a], m.vertices[b], m.vertices[c]);
                dot(p, cross(q, r)) / 6.0
            })
            .sum()
    }

    #[test]
    fn icosphere_counts_radius_and_outward_winding() {
        for s in 0..4 {
            let m = icosphere(s, 2.0).unwrap();
            assert_eq!(m.vertices.len(), 10 * 4usize.pow(s as u32) + 2);
            assert_eq!(m.faces.len(), 20 * 4usize.pow(s as u32));
            for p in &m.vertices {
                assert!((norm(*p) - 2.0).abs() < 1e-14);
            }
            let v = signed_volume(&m);
            assert!(v > 0.0 && v < 4.0 / 3.0 * PI * 8.0, "volume {v}");
        }
        assert!(icosphere(1, 0.0).is_err());
        assert!(icosphere(10, 1.0).is_err());
    }

    #[test]
    fn torus_and_cylinder_are_outward_and_exact() {
        let t = torus(3.0, 1.0, 40, 20).unwrap();
        assert!(signed_volume(&t) > 0.0);
        for p in &t.vertices {
            let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!(((rho - 3.0).powi(2) + p[2] * p[2] - 1.0).abs() < 1e-12);
        }
        let c = cylinder(1.0, 2.0, 16, 4, true).unwrap();
        assert!(signed_volume(&c) > 0.0);
        assert!(torus(1.0, 1.0, 8, 8).is_err());
    }

    #[test]
    fn grid_winding_and_jitter_bounds() {
        let g = rectangle_grid(
            2.0,
            1.0,
            4,
            3,
            &GridOptions {
                jitter: 0.3,
                seed: 7,
            },
        )
        .unwrap();
        assert_eq!(g.vertices.len(), 20);
        for &[a, b, c] in &g.faces {
            let (p, q, r) = (g.vertices[a], g.vertices[b], g.vertices[c]);
            let z = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
            assert!(z > 0.0);
        }
        assert!(
            rectangle_grid(
                1.0,
                1.0,
                2,
                2,
                &GridOptions {
                    jitter: 0.5,
                    seed: 0
                }
            )
            .is_err()
        );
    }
}
