//! Properties of the built-in dataset: every mesh is a closed, consistently and
//! outward-oriented, vertex-manifold triangle mesh of genus 0 without slivers; the set
//! has the advertised classes, poses and names; generation is deterministic; poses of
//! one instance are near-isometric.
//!
//! The checks here are written independently of the generator's own topology check.
//! The full default set is checked by the `#[ignore]`d tests (run them with
//! `cargo test --release --test builtin -- --ignored --nocapture`).

use shapeprint::geometry::builtin::{
    self, BuiltinParams, BuiltinShape, Creature, generate, generate_one,
};
use shapeprint::geometry::mesh_check;
use shapeprint::geometry::vec3::{cross, dot, norm, sub};
use shapeprint::shape::Mesh;
use shapeprint::shape::classes::{Order, parse_cla};
use shapeprint::shape::poses::parse_pose_labels;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

fn area(m: &Mesh) -> f64 {
    m.faces
        .iter()
        .map(|f| {
            0.5 * norm(cross(
                sub(m.vertices[f[1]], m.vertices[f[0]]),
                sub(m.vertices[f[2]], m.vertices[f[0]]),
            ))
        })
        .sum()
}

/// Signed volume by the divergence theorem (positive iff normals point outward).
fn volume(m: &Mesh) -> f64 {
    m.faces
        .iter()
        .map(|f| dot(m.vertices[f[0]], cross(m.vertices[f[1]], m.vertices[f[2]])) / 6.0)
        .sum()
}

/// Smallest angle of each triangle, degrees.
fn min_angles_deg(m: &Mesh) -> Vec<f64> {
    m.faces
        .iter()
        .map(|f| {
            (0..3)
                .map(|s| {
                    let a = m.vertices[f[s]];
                    let u = sub(m.vertices[f[(s + 1) % 3]], a);
                    let v = sub(m.vertices[f[(s + 2) % 3]], a);
                    norm(cross(u, v)).atan2(dot(u, v)).to_degrees()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Asserts closed, oriented, vertex-manifold, connected, genus 0, outward; returns nothing.
fn assert_closed_manifold_sphere(name: &str, m: &Mesh) {
    let nv = m.vertices.len();
    assert!(m.faces.len() >= 4, "{name}: too few faces");
    for f in &m.faces {
        assert!(f.iter().all(|&v| v < nv), "{name}: index out of range");
        assert!(
            f[0] != f[1] && f[1] != f[2] && f[0] != f[2],
            "{name}: repeated vertex in face {f:?}"
        );
    }
    // Each directed edge exactly once, its reverse exactly once => each undirected edge
    // in exactly two faces, used once in each direction.
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for f in &m.faces {
        for s in 0..3 {
            *directed.entry((f[s], f[(s + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &c) in &directed {
        assert_eq!(c, 1, "{name}: directed edge ({a},{b}) used {c} times");
        assert_eq!(
            directed.get(&(b, a)),
            Some(&1),
            "{name}: edge ({a},{b}) is a boundary or misoriented"
        );
    }
    let edges = directed.len() / 2;
    // Vertex manifold: the faces around each vertex form one cycle (one fan). Around v,
    // each face (v, a, b) maps a -> b; following the map from any start must visit every
    // face of v.
    let mut next: Vec<HashMap<usize, usize>> = vec![HashMap::new(); nv];
    for f in &m.faces {
        for s in 0..3 {
            let (v, a, b) = (f[s], f[(s + 1) % 3], f[(s + 2) % 3]);
            assert!(
                next[v].insert(a, b).is_none(),
                "{name}: vertex {v} is not manifold"
            );
        }
    }
    for (v, map) in next.iter().enumerate() {
        assert!(!map.is_empty(), "{name}: vertex {v} is unused");
        let start = *map.keys().min().unwrap();
        let mut cur = start;
        let mut steps = 0;
        loop {
            cur = *map
                .get(&cur)
                .unwrap_or_else(|| panic!("{name}: fan of vertex {v} is open"));
            steps += 1;
            if cur == start {
                break;
            }
            assert!(
                steps <= map.len(),
                "{name}: fan of vertex {v} does not close"
            );
        }
        assert_eq!(steps, map.len(), "{name}: vertex {v} has more than one fan");
    }
    // Connected.
    let mut seen = vec![false; nv];
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nv];
    for &(a, b) in directed.keys() {
        adj[a].push(b);
    }
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(v) = stack.pop() {
        for &u in &adj[v] {
            if !seen[u] {
                seen[u] = true;
                stack.push(u);
            }
        }
    }
    assert!(seen.iter().all(|&s| s), "{name}: not connected");
    let chi = nv as i64 - edges as i64 + m.faces.len() as i64;
    assert_eq!(chi, 2, "{name}: Euler characteristic {chi}");
    assert!(
        volume(m) > 0.0,
        "{name}: inward orientation (volume {})",
        volume(m)
    );
}

/// The same properties by the crate's mesh diagnostics (`geometry::mesh_check`).
fn assert_mesh_check_agrees(name: &str, m: &Mesh) {
    let r = mesh_check::check(m).unwrap();
    assert!(r.is_clean_closed_manifold(), "{name}: {r:?}");
    assert_eq!(r.components, 1, "{name}");
    assert_eq!(r.boundary_loops, 0, "{name}");
    assert!(r.signed_volume > 0.0, "{name}");
    assert!((r.area - area(m)).abs() <= 1e-12 * r.area, "{name}");
    // Already outward: orienting changes nothing.
    let (o, flipped, bad) = mesh_check::orient_outward(m).unwrap();
    assert_eq!((flipped, bad), (0, 0), "{name}");
    assert_eq!(&o, m, "{name}");
}

fn check_set(shapes: &[BuiltinShape], min_angle_bound: f64) -> Vec<f64> {
    let mut all = Vec::new();
    for s in shapes {
        let name = &s.label.name;
        assert_closed_manifold_sphere(name, &s.mesh);
        assert_mesh_check_agrees(name, &s.mesh);
        let angles = min_angles_deg(&s.mesh);
        let worst = angles.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            worst > min_angle_bound,
            "{name}: smallest angle {worst:.2}°"
        );
        all.extend(angles);
    }
    all.sort_by(f64::total_cmp);
    all
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn print_stats(label: &str, shapes: &[BuiltinShape], angles: &[f64]) {
    let nv: Vec<usize> = shapes.iter().map(|s| s.mesh.vertices.len()).collect();
    println!(
        "{label}: {} shapes, vertices min {} median {} max {}",
        shapes.len(),
        nv.iter().min().unwrap(),
        {
            let mut v = nv.clone();
            v.sort();
            v[v.len() / 2]
        },
        nv.iter().max().unwrap()
    );
    println!(
        "{label}: triangle min angle (deg): min {:.2} 1% {:.2} 5% {:.2} median {:.2}; share < 10°: {:.4}, < 20°: {:.4}",
        angles[0],
        quantile(angles, 0.01),
        quantile(angles, 0.05),
        quantile(angles, 0.5),
        angles.iter().filter(|&&a| a < 10.0).count() as f64 / angles.len() as f64,
        angles.iter().filter(|&&a| a < 20.0).count() as f64 / angles.len() as f64,
    );
    let mut per_class: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for s in shapes {
        per_class
            .entry(&s.label.class)
            .or_default()
            .push(s.mesh.vertices.len());
    }
    for (c, v) in per_class {
        println!("{label}:   {c}: vertices {v:?}");
    }
}

/// Relative spread (max/min - 1) of the surface area over the poses of each instance.
fn max_area_spread(shapes: &[BuiltinShape]) -> f64 {
    let mut by_instance: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for s in shapes {
        let inst = s.label.name.rsplit_once('-').unwrap().0.to_string();
        by_instance.entry(inst).or_default().push(area(&s.mesh));
    }
    by_instance
        .values()
        .map(|a| {
            let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = a.iter().copied().fold(0.0, f64::max);
            hi / lo - 1.0
        })
        .fold(0.0, f64::max)
}

#[test]
fn small_set_is_closed_oriented_genus_zero_and_well_shaped() {
    let p = BuiltinParams::small();
    let t = std::time::Instant::now();
    let shapes = generate(&p).unwrap();
    println!(
        "small: generated in {:.3} s with {} threads",
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    assert_eq!(shapes.len(), 12);
    let angles = check_set(&shapes, 3.0);
    print_stats("small", &shapes, &angles);
    for s in &shapes {
        let n = s.mesh.vertices.len();
        assert!((150..=800).contains(&n), "{}: {n} vertices", s.label.name);
    }
    let spread = max_area_spread(&shapes);
    println!(
        "small: max area spread across poses of an instance {:.4}",
        spread
    );
    // Coarse grid and thick limbs: the blend at bent joints weighs more than in the
    // default set (bounded there by 5 %).
    assert!(spread < 0.10, "area spread {spread}");
}

#[test]
fn names_classes_and_poses_are_as_documented() {
    let p = BuiltinParams::small();
    let shapes = generate(&p).unwrap();
    let names: Vec<&str> = shapes.iter().map(|s| s.label.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "quadruped-short-i0-rest",
            "quadruped-short-i0-pose1",
            "quadruped-short-i1-rest",
            "quadruped-short-i1-pose1",
            "biped-i0-rest",
            "biped-i0-pose1",
            "biped-i1-rest",
            "biped-i1-pose1",
            "tripod-i0-rest",
            "tripod-i0-pose1",
            "tripod-i1-rest",
            "tripod-i1-pose1",
        ]
    );
    for (k, s) in shapes.iter().enumerate() {
        let l = &s.label;
        assert_eq!(l.index, k);
        assert_eq!(l.class_index, k / 4);
        assert_eq!(l.class, p.classes[k / 4].name());
        assert_eq!(l.instance, (k / 2) % 2);
        assert_eq!(l.pose_index, k % 2);
        assert_eq!(l.pose, if k % 2 == 0 { "rest" } else { "pose1" });
    }
    // The cheap labels are the generated shapes' labels.
    let labels = builtin::labels(&p).unwrap();
    assert_eq!(
        labels,
        shapes.iter().map(|s| s.label.clone()).collect::<Vec<_>>()
    );
    let distinct: HashSet<&str> = names.iter().copied().collect();
    assert_eq!(distinct.len(), 12);
    // Named sets.
    assert_eq!(BuiltinParams::by_name("creatures-small"), Some(p));
    assert_eq!(
        BuiltinParams::by_name("creatures"),
        Some(BuiltinParams::default())
    );
    assert_eq!(BuiltinParams::by_name("dragons"), None);
    for n in builtin::DATASET_NAMES {
        assert!(BuiltinParams::by_name(n).is_some(), "{n}");
    }
}

#[test]
fn class_and_pose_files_round_trip_through_the_readers() {
    let p = BuiltinParams {
        instances_per_class: 3,
        poses_per_instance: 4,
        ..BuiltinParams::default()
    };
    let labels = builtin::labels(&p).unwrap();
    assert_eq!(labels.len(), 6 * 12);
    let text = builtin::cla_text(&labels);
    let parsed = parse_cla(&text, Path::new("classes.cla")).unwrap();
    assert_eq!(parsed, builtin::class_file(&labels));
    assert_eq!(parsed.n_models, 72);
    assert_eq!(parsed.classes.len(), 6);
    for (c, class) in parsed.classes.iter().enumerate() {
        assert_eq!(class.name, p.classes[c].name());
        assert_eq!(class.parent, "0");
        let expect: Vec<u64> = (c as u64 * 12..(c as u64 + 1) * 12).collect();
        assert_eq!(class.models, expect);
    }
    // Listing order is id order, so both row conventions agree and nothing is ambiguous.
    for order in [None, Some(Order::Cla), Some(Order::Id)] {
        let a = parsed.assign(order, "classes.cla").unwrap();
        assert_eq!(a.len(), 72);
        for (row, l) in labels.iter().enumerate() {
            assert_eq!(a.class_names[a.row_class[row]], l.class);
            assert_eq!(a.row_model[row], row as u64);
        }
    }
    let poses = parse_pose_labels(
        &builtin::poses_text(&labels),
        Path::new("poses.txt"),
        labels.len(),
    )
    .unwrap();
    assert_eq!(poses, builtin::poses(&labels));
    assert_eq!(poses.names, ["rest", "pose1", "pose2", "pose3"]);
    for (row, l) in labels.iter().enumerate() {
        assert_eq!(poses.row_pose[row], l.pose_index);
    }
    let names = builtin::names_text(&labels);
    assert_eq!(names.lines().count(), 72);
    assert_eq!(names.lines().nth(13), Some("quadruped-short-i0-pose1"));
    // File names sort like the indices.
    let files: Vec<String> = (0..72).map(|i| builtin::off_file_name(i, 72)).collect();
    assert_eq!(files[7], "07.off");
    let mut sorted = files.clone();
    sorted.sort();
    assert_eq!(sorted, files);
    assert_eq!(builtin::off_file_name(7, 1200), "0007.off");
    assert_eq!(builtin::off_file_name(0, 1), "0.off");
}

fn bytes(m: &Mesh) -> Vec<u8> {
    let mut b = Vec::new();
    for p in &m.vertices {
        for x in p {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for f in &m.faces {
        for &v in f {
            b.extend_from_slice(&(v as u64).to_le_bytes());
        }
    }
    b
}

#[test]
fn deterministic_and_independent_of_threads_and_of_class_order() {
    let p = BuiltinParams::small();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generate(&p).unwrap())
    };
    let a = run(1);
    for threads in [2, 3] {
        let b = run(threads);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.label, y.label);
            assert_eq!(bytes(&x.mesh), bytes(&y.mesh), "{}", x.label.name);
        }
    }
    // generate_one agrees with generate.
    for k in [0, 5, 11] {
        let one = generate_one(&p, k).unwrap();
        assert_eq!(one.label, a[k].label);
        assert_eq!(bytes(&one.mesh), bytes(&a[k].mesh));
    }
    // A class's shapes do not depend on which other classes are listed, or in what order.
    let mut q = p.clone();
    q.classes = vec![Creature::Biped];
    let c = generate(&q).unwrap();
    for (x, y) in c.iter().zip(&a[4..8]) {
        assert_eq!(x.label.name, y.label.name);
        assert_eq!(bytes(&x.mesh), bytes(&y.mesh));
    }
}

#[test]
fn other_seed_other_instances_and_poses_differ() {
    let p = BuiltinParams::small();
    let mut q = p.clone();
    q.seed = p.seed + 1;
    let a = generate(&p).unwrap();
    let b = generate(&q).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.label, y.label);
        assert_ne!(bytes(&x.mesh), bytes(&y.mesh), "{}", x.label.name);
    }
    // Two instances of one class differ in their rest pose (proportions), and two poses
    // of one instance differ.
    assert_ne!(bytes(&a[0].mesh), bytes(&a[2].mesh));
    assert_ne!(bytes(&a[0].mesh), bytes(&a[1].mesh));
    // Different instances have different areas (proportions), beyond the pose spread.
    let (a0, a2) = (area(&a[0].mesh), area(&a[2].mesh));
    assert!((a0 / a2 - 1.0).abs() > 1e-3, "{a0} {a2}");
}

#[test]
fn every_class_at_a_coarse_resolution_is_a_sphere() {
    // The default classes, a few poses, a fast resolution.
    let p = BuiltinParams {
        instances_per_class: 1,
        poses_per_instance: 3,
        resolution: 20,
        ..BuiltinParams::default()
    };
    let shapes = generate(&p).unwrap();
    assert_eq!(shapes.len(), 18);
    let angles = check_set(&shapes, 3.0);
    print_stats("coarse", &shapes, &angles);
}

#[test]
#[ignore = "full default set; run with --release -- --ignored --nocapture"]
fn default_set_is_closed_oriented_genus_zero_and_well_shaped() {
    let p = BuiltinParams::default();
    let t = std::time::Instant::now();
    let shapes = generate(&p).unwrap();
    println!(
        "default: generated in {:.2} s with {} threads",
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    assert_eq!(shapes.len(), 48);
    let angles = check_set(&shapes, 3.0);
    print_stats("default", &shapes, &angles);
    let spread = max_area_spread(&shapes);
    println!(
        "default: max area spread across poses of an instance {:.4}",
        spread
    );
    assert!(spread < 0.05, "area spread {spread}");
}

#[test]
#[ignore = "many seeds; run with --release -- --ignored --nocapture"]
fn many_seeds_stay_genus_zero() {
    for seed in 0..20 {
        let p = BuiltinParams {
            seed,
            instances_per_class: 1,
            poses_per_instance: 4,
            ..BuiltinParams::default()
        };
        let shapes = generate(&p).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        check_set(&shapes, 3.0);
    }
}
