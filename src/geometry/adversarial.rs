//! Adversarial meshes for robustness tests: slivers, needles, near-duplicate vertices and
//! tiny components, built deterministically from the primitives and the crate's seeded RNG.

use crate::shape::Mesh;

/// Move corner `corner` of face `face` to `rel · |edge|` from the midpoint of its opposite
/// edge (towards where it was): the face becomes a sliver whose angle at that corner is
/// within ~`4·rel` of π, and the vertex's other faces are stretched. With `rel` = 1e-9 this
/// is the sliver that made clamped cotangents indefinite.
pub fn sliver_at_edge(mesh: &Mesh, face: usize, corner: usize, rel: f64) -> Mesh {
    let f = mesh.faces[face];
    let (a, b, c) = (f[corner], f[(corner + 1) % 3], f[(corner + 2) % 3]);
    let (pb, pc, pa) = (mesh.vertices[b], mesh.vertices[c], mesh.vertices[a]);
    let mid = [
        0.5 * (pb[0] + pc[0]),
        0.5 * (pb[1] + pc[1]),
        0.5 * (pb[2] + pc[2]),
    ];
    let len = dist(pb, pc);
    let to_a = [pa[0] - mid[0], pa[1] - mid[1], pa[2] - mid[2]];
    let d = dist(pa, mid);
    let mut out = mesh.clone();
    out.vertices[a] = [
        mid[0] + rel * len * to_a[0] / d,
        mid[1] + rel * len * to_a[1] / d,
        mid[2] + rel * len * to_a[2] / d,
    ];
    out
}

fn dist(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// An open height field over [−1, 1]² (`m` × `m` vertices, two triangles per cell): a bowl
/// z = (x² + y²)/2, wound so that its normals point up (into the bowl: mean curvature < 0
/// everywhere), with `peaks` narrow Gaussian bumps (height 0.2, width 0.1) at seeded
/// positions, the only places with H > 0. With the KLBO's C = max(ε, H), nearly all of its
/// mass is ε: fewer than ~100 vertices carry a weight above ε.
pub fn bowl_with_peaks(m: usize, peaks: usize, seed: u64) -> Mesh {
    let mut rng = crate::rng::Rng::seed_from(seed);
    let centres: Vec<(f64, f64)> = (0..peaks)
        .map(|_| (-0.7 + 1.4 * rng.uniform(), -0.7 + 1.4 * rng.uniform()))
        .collect();
    let g = |i: usize| -1.0 + 2.0 * i as f64 / (m - 1) as f64;
    let mut vertices = Vec::with_capacity(m * m);
    for i in 0..m {
        for j in 0..m {
            let (x, y) = (g(i), g(j));
            let mut z = 0.5 * (x * x + y * y);
            for &(cx, cy) in &centres {
                z += 0.2 * (-((x - cx).powi(2) + (y - cy).powi(2)) / 0.01).exp();
            }
            vertices.push([x, y, z]);
        }
    }
    let mut faces = Vec::with_capacity(2 * (m - 1) * (m - 1));
    for i in 0..m - 1 {
        for j in 0..m - 1 {
            let (a, b, c, d) = (
                i * m + j,
                (i + 1) * m + j,
                (i + 1) * m + j + 1,
                i * m + j + 1,
            );
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    Mesh { vertices, faces }
}
