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
