//! Adversarial meshes for robustness tests: slivers, needles, near-duplicate vertices and
//! tiny components, built deterministically from the primitives and the crate's seeded RNG;
//! and adversarial point clouds (duplicate and coincident points, co-circular grids,
//! collinear parts, few distinct positions).

use crate::geometry::vec3::distance as dist;
use crate::shape::Mesh;

/// Move corner `corner` of face `face` to `rel · |edge|` from the midpoint of its opposite
/// edge (towards where it was): the face becomes a sliver whose angle at that corner is
/// within ~`4·rel` of π, and the vertex's other faces are stretched. With `rel` = 1e-9 this
/// is the sliver that made clamped cotangents indefinite. Panics if `face` or `corner`
/// is out of range (a test generator).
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

/// An open height field over [−1, 1]² (`m` × `m` vertices, m ≥ 2, two triangles per cell): a bowl
/// z = (x² + y²)/2, wound so that its normals point up (into the bowl: mean curvature < 0
/// everywhere), with `peaks` narrow Gaussian bumps (height 0.2, width 0.1) at seeded
/// positions, the only places with H > 0. With the KLBO's C = max(ε, H), nearly all of its
/// mass is ε: fewer than ~100 vertices carry a weight above ε.
pub fn bowl_with_peaks(m: usize, peaks: usize, seed: u64) -> Mesh {
    let m = m.max(2);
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

/// Move corner `corner` of face `face` to `rel · |edge|` from the next corner along their
/// edge: a needle (one very short edge) for `rel` ≈ 1e-3…1e-6, a near-duplicate vertex
/// for `rel` ≈ 1e-9 and below. Panics if `face` or `corner` is out of range.
pub fn needle_at_edge(mesh: &Mesh, face: usize, corner: usize, rel: f64) -> Mesh {
    let f = mesh.faces[face];
    let (a, b) = (f[corner], f[(corner + 1) % 3]);
    let (pa, pb) = (mesh.vertices[a], mesh.vertices[b]);
    let mut out = mesh.clone();
    out.vertices[a] = [
        pb[0] + rel * (pa[0] - pb[0]),
        pb[1] + rel * (pa[1] - pb[1]),
        pb[2] + rel * (pa[2] - pb[2]),
    ];
    out
}

/// The kinds of [`adversarial_mesh`], cycled by index.
pub const ADVERSARIAL_KINDS: [&str; 6] = [
    "slivers",
    "needles",
    "near-duplicates",
    "tiny-components",
    "concave-bowl",
    "mixed",
];

/// A jittered torus with about `n` vertices (aspect 3:1 around:along the tube), vertices
/// moved by up to 0.2 of a cell in random directions.
fn jittered_torus(n: usize, rng: &mut crate::rng::Rng) -> Mesh {
    let cap = crate::geometry::primitives::MAX_RESOLUTION;
    let minor = ((n as f64 / 3.0).sqrt().round() as usize).clamp(8, cap);
    let major = (n / minor).clamp(8, cap);
    let mut m =
        crate::geometry::primitives::torus(1.0, 0.4, major, minor).expect("valid torus parameters");
    let cell = 2.0 * std::f64::consts::PI * 0.4 / minor as f64;
    for p in &mut m.vertices {
        for x in p.iter_mut() {
            *x += 0.2 * cell * (rng.uniform() - 0.5);
        }
    }
    m
}

/// Adversarial mesh number `index` of the set with `seed` (deterministic): about `n`
/// vertices, of kind `ADVERSARIAL_KINDS[index % 6]`:
/// - slivers: 1 + n/1000 faces made slivers ([`sliver_at_edge`], rel 1e-6…1e-12);
/// - needles: as many needles ([`needle_at_edge`], rel 1e-3…1e-6);
/// - near-duplicates: as many vertices moved to 1e-9…1e-13 of a neighbour;
/// - tiny-components: 1 + n/2000 small icospheres (radius 1e-2…1e-4 of the torus) beside it;
/// - concave-bowl: [`bowl_with_peaks`] with 2 peaks (mean curvature < 0 almost everywhere);
/// - mixed: slivers, needles, near-duplicates and two tiny components together.
pub fn adversarial_mesh(index: usize, n: usize, seed: u64) -> (String, Mesh) {
    let kind = ADVERSARIAL_KINDS[index % ADVERSARIAL_KINDS.len()];
    let mut rng = crate::rng::Rng::stream(seed, index as u64);
    let count = 1 + n / 1000;
    let log_uniform =
        |rng: &mut crate::rng::Rng, lo: f64, hi: f64| 10f64.powf(lo + (hi - lo) * rng.uniform());
    let perturb = |m: Mesh, rng: &mut crate::rng::Rng, what: &str| -> Mesh {
        let mut m = m;
        for _ in 0..count {
            let (f, c) = (rng.below(m.faces.len()), rng.below(3));
            m = match what {
                "slivers" => sliver_at_edge(&m, f, c, log_uniform(rng, -12.0, -6.0)),
                "needles" => needle_at_edge(&m, f, c, log_uniform(rng, -6.0, -3.0)),
                _ => needle_at_edge(&m, f, c, log_uniform(rng, -13.0, -9.0)),
            };
        }
        m
    };
    let mesh = match kind {
        "slivers" | "needles" | "near-duplicates" => {
            let base = jittered_torus(n, &mut rng);
            perturb(base, &mut rng, kind)
        }
        "tiny-components" => {
            let base = jittered_torus(n, &mut rng);
            with_tiny_components(base, 1 + n / 2000, &mut rng)
        }
        "concave-bowl" => {
            let m = ((n as f64).sqrt().round() as usize).max(4);
            bowl_with_peaks(m, 2, rng.next_u64())
        }
        _ => {
            let mut m = jittered_torus(n, &mut rng);
            for what in ["slivers", "needles", "near-duplicates"] {
                m = perturb(m, &mut rng, what);
            }
            with_tiny_components(m, 2, &mut rng)
        }
    };
    (format!("{index:02}-{kind}-{}", mesh.vertices.len()), mesh)
}

/// `mesh` plus `count` small icospheres (42 vertices, radius 1e-2…1e-4 of the mesh's
/// extent) at random places near it: extra connected components, each with its own λ = 0
/// and eigenvalues ~1/r² above the mesh's.
fn with_tiny_components(mut mesh: Mesh, count: usize, rng: &mut crate::rng::Rng) -> Mesh {
    let ball = crate::geometry::primitives::icosphere(1, 1.0).expect("valid icosphere");
    for _ in 0..count {
        let r = 10f64.powf(-2.0 - 2.0 * rng.uniform());
        let c = [
            3.0 * (rng.uniform() - 0.5),
            3.0 * (rng.uniform() - 0.5),
            1.0 + rng.uniform(),
        ];
        let off = mesh.vertices.len();
        mesh.vertices.extend(
            ball.vertices
                .iter()
                .map(|p| [c[0] + r * p[0], c[1] + r * p[1], c[2] + r * p[2]]),
        );
        mesh.faces.extend(
            ball.faces
                .iter()
                .map(|f| [f[0] + off, f[1] + off, f[2] + off]),
        );
    }
    mesh
}

/// The adversarial set: `count` meshes of [`adversarial_mesh`] with sizes log-uniform in
/// [`min_n`, `max_n`] (drawn from `seed`), kinds cycled.
pub fn adversarial_set(count: usize, min_n: usize, max_n: usize, seed: u64) -> Vec<(String, Mesh)> {
    let mut rng = crate::rng::Rng::stream(seed, u64::MAX);
    (0..count)
        .map(|i| {
            let t = rng.uniform();
            let n = (min_n as f64 * (max_n as f64 / min_n as f64).powf(t)).round() as usize;
            adversarial_mesh(i, n, seed)
        })
        .collect()
}

/// Kinds of [`adversarial_cloud`], in index order.
pub const ADVERSARIAL_CLOUD_KINDS: [&str; 6] = [
    "duplicates",
    "near-duplicates",
    "grid",
    "line-segment",
    "few-distinct",
    "coincident-cluster",
];

/// The vertices of a jittered torus of about `n` vertices.
fn torus_points(n: usize, rng: &mut crate::rng::Rng) -> Vec<[f64; 3]> {
    jittered_torus(n, rng).vertices
}

/// A point cloud with degenerate neighbourhoods for the point-cloud operators (about `n`
/// points, deterministic for `seed`), of kind `ADVERSARIAL_CLOUD_KINDS[index % 6]`:
/// - duplicates: a jittered torus with a fifth of its points repeated exactly (some
///   three times);
/// - near-duplicates: as many copies moved by 1e-12…1e-9 of the torus's size;
/// - grid: a regular planar √n × √n grid (every neighbourhood co-circular);
/// - line-segment: a planar grid with a line segment of √n + 40 points leaving one side (the
///   segment's far points have collinear neighbourhoods);
/// - few-distinct: 4 distinct positions (a tetrahedron), each repeated n/4 times;
/// - coincident-cluster: a torus plus 50 points at one position and 2 points beside it.
pub fn adversarial_cloud(index: usize, n: usize, seed: u64) -> (String, Vec<[f64; 3]>) {
    let kind = ADVERSARIAL_CLOUD_KINDS[index % ADVERSARIAL_CLOUD_KINDS.len()];
    let mut rng = crate::rng::Rng::stream(seed, 1000 + index as u64);
    let side = ((n as f64).sqrt().round() as usize).max(4);
    let grid = |m: usize| -> Vec<[f64; 3]> {
        (0..m * m)
            .map(|i| [(i / m) as f64, (i % m) as f64, 0.0])
            .collect()
    };
    let points = match kind {
        "duplicates" | "near-duplicates" => {
            let mut p = torus_points(n, &mut rng);
            let copies = p.len() / 5;
            for c in 0..copies {
                let q = p[rng.below(p.len())];
                let rel = if kind == "duplicates" {
                    0.0
                } else {
                    10f64.powf(-12.0 + 3.0 * rng.uniform())
                };
                p.push([q[0] + rel, q[1] - rel, q[2] + rel]);
                if kind == "duplicates" && c % 10 == 0 {
                    p.push(q);
                }
            }
            p
        }
        "grid" => grid(side),
        "line-segment" => {
            let mut p = grid(side);
            let mid = (side / 2) as f64;
            p.extend((1..=side + 40).map(|i| [(side - 1) as f64 + 0.5 * i as f64, mid, 0.0]));
            p
        }
        "few-distinct" => {
            let tet = [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ];
            (0..n.max(16)).map(|i| tet[i % 4]).collect()
        }
        _ => {
            let mut p = torus_points(n, &mut rng);
            let q = p[0];
            p.extend(std::iter::repeat_n([q[0], q[1], q[2] + 0.5], 50));
            p.push([q[0] + 1e-3, q[1], q[2] + 0.5]);
            p.push([q[0], q[1] + 1e-3, q[2] + 0.5]);
            p
        }
    };
    (format!("{index:02}-{kind}-{}", points.len()), points)
}
