//! Integration tests of the mesh operators (cotangent LBO, mixed area, KLBO), the
//! mesh diagnostics and the curvature tensors, against analytic spectra and
//! curvatures and hand-computed small cases.
//!
//! Slow tests are `#[ignore]`: run them with
//! `cargo test --test operators -- --ignored`.

#![allow(clippy::needless_range_loop)]

use faer::Mat;
use shapeprint::geometry::curvature::{CurvatureKind, curvatures};
use shapeprint::geometry::mesh_check::{
    self, MeshError, NonManifoldPolicy, check, clean, normalize_to_unit_area, surface_area,
};
use shapeprint::geometry::primitives::{GridOptions, cylinder, icosphere, rectangle_grid, torus};
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::klbo::{KlboOptions, klbo};
use shapeprint::operator::lbo::{LboOptions, MassKind, OperatorError, lbo};
use shapeprint::shape::Mesh;
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use std::f64::consts::PI;

fn dense(op: &LaplaceOperator) -> Mat<f64> {
    op.stiffness.to_dense()
}

fn eigenvalues(op: &LaplaceOperator, k: usize) -> Vec<f64> {
    smallest_eigenpairs_dense(&op.stiffness, &op.mass, k)
        .unwrap()
        .values
}

fn assert_finite_operator(op: &LaplaceOperator) {
    assert!(
        op.stiffness.val().iter().all(|x| x.is_finite()),
        "non-finite W"
    );
    assert!(
        op.mass.iter().all(|m| m.is_finite() && *m > 0.0),
        "bad mass"
    );
}

/// Max |row sum| / max |diagonal| and max |W - Wᵀ|.
fn row_sum_and_asymmetry(op: &LaplaceOperator) -> (f64, f64) {
    let w = dense(op);
    let n = w.nrows();
    let mut worst_row = 0.0f64;
    let mut worst_sym = 0.0f64;
    let mut max_diag = 0.0f64;
    for i in 0..n {
        let mut s = 0.0;
        for j in 0..n {
            s += w[(i, j)];
            worst_sym = worst_sym.max((w[(i, j)] - w[(j, i)]).abs());
        }
        worst_row = worst_row.max(s.abs());
        max_diag = max_diag.max(w[(i, i)].abs());
    }
    (worst_row / max_diag, worst_sym)
}

fn disjoint_union(a: &Mesh, b: &Mesh, shift: [f64; 3]) -> Mesh {
    let n = a.vertices.len();
    let mut m = a.clone();
    m.vertices.extend(
        b.vertices
            .iter()
            .map(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]),
    );
    m.faces
        .extend(b.faces.iter().map(|f| [f[0] + n, f[1] + n, f[2] + n]));
    m
}

// ---------------------------------------------------------------- spectra

/// Max relative error of the first 25 eigenvalues (l = 1..4; multiplicity 2l+1)
/// against l(l+1)/r², after checking λ₀ ≈ 0 and the cluster structure.
fn sphere_error(subdivisions: usize, radius: f64) -> f64 {
    let m = icosphere(subdivisions, radius).unwrap();
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.components, 1);
    assert_eq!(rep.boundary_edges, 0);
    let vals = eigenvalues(&op, 25);
    assert!(vals[0].abs() < 1e-10, "λ0 = {}", vals[0]);
    let mut worst = 0.0f64;
    for (i, &v) in vals.iter().enumerate().skip(1) {
        let l = (i as f64).sqrt().floor();
        let exact = l * (l + 1.0) / (radius * radius);
        let next = (l + 1.0) * (l + 2.0) / (radius * radius);
        let prev = (l - 1.0) * l / (radius * radius);
        // Multiplicity 2l+1: every eigenvalue of the cluster is nearer its own
        // l(l+1) than the neighbouring levels.
        assert!(
            (v - exact).abs() < 0.5 * (next - exact).min(exact - prev),
            "s={subdivisions} i={i} λ={v} exact={exact}"
        );
        worst = worst.max((v - exact).abs() / exact);
    }
    worst
}

#[test]
fn icosphere_spectrum_approaches_spherical_harmonics() {
    let e2 = sphere_error(2, 2.0);
    let e3 = sphere_error(3, 2.0);
    println!("icosphere max rel. error l<=4: s=2 {e2:.3e}, s=3 {e3:.3e}");
    assert!(e3 < e2, "error must fall with refinement: {e2} -> {e3}");
    assert!(e3 < 0.03, "s=3 error {e3}");
    // Second-order convergence: the error falls by about 4 per subdivision.
    assert!(e2 / e3 > 3.0, "ratio {}", e2 / e3);
}

#[test]
#[ignore = "dense 2562-vertex eigenproblem: a few seconds"]
fn icosphere_spectrum_converges_through_subdivision_4() {
    let errs: Vec<f64> = (2..=4).map(|s| sphere_error(s, 1.0)).collect();
    println!("icosphere errors s=2..4: {errs:?}");
    assert!(errs.windows(2).all(|w| w[1] < w[0]), "{errs:?}");
    assert!(errs[2] < 0.008);
}

fn rectangle_exact(a: f64, b: f64, k: usize) -> Vec<f64> {
    let mut v = Vec::new();
    for m in 0..20 {
        for n in 0..20 {
            v.push((m as f64 * PI / a).powi(2) + (n as f64 * PI / b).powi(2));
        }
    }
    v.sort_by(f64::total_cmp);
    v.truncate(k);
    v
}

#[test]
fn flat_rectangle_neumann_spectrum() {
    let (a, b) = (2.0, 1.0);
    let exact = rectangle_exact(a, b, 12);
    let mut prev_err = f64::INFINITY;
    for (nx, ny) in [(16, 8), (32, 16)] {
        let m = rectangle_grid(a, b, nx, ny, &GridOptions::default()).unwrap();
        let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
        assert_eq!(rep.boundary_loops, 1);
        assert_eq!(rep.boundary_edges, 2 * (nx + ny));
        let vals = eigenvalues(&op, 12);
        assert!(vals[0].abs() < 1e-10);
        let err = vals
            .iter()
            .zip(&exact)
            .skip(1)
            .map(|(v, e)| (v - e).abs() / e)
            .fold(0.0f64, f64::max);
        println!("rectangle {nx}x{ny}: max rel. error {err:.3e}");
        assert!(err < prev_err);
        prev_err = err;
    }
    assert!(prev_err < 0.02, "{prev_err}");
    // Jittered interior vertices (irregular triangles, some obtuse).
    let m = rectangle_grid(
        a,
        b,
        40,
        20,
        &GridOptions {
            jitter: 0.3,
            seed: 11,
        },
    )
    .unwrap();
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert!(rep.obtuse_faces > 0);
    let vals = eigenvalues(&op, 12);
    for (v, e) in vals.iter().zip(&exact).skip(1) {
        assert!((v - e).abs() / e < 0.03, "jittered λ={v} exact={e}");
    }
}

// ---------------------------------------------------------- matrix structure

#[test]
fn stiffness_symmetric_rows_zero_mass_is_area() {
    let meshes = vec![
        icosphere(2, 1.5).unwrap(),
        torus(2.0, 0.7, 24, 12).unwrap(),
        rectangle_grid(
            1.0,
            3.0,
            7,
            9,
            &GridOptions {
                jitter: 0.4,
                seed: 3,
            },
        )
        .unwrap(),
        cylinder(1.0, 2.0, 16, 5, true).unwrap(),
    ];
    for m in &meshes {
        let area = surface_area(m).unwrap();
        for kind in [MassKind::MixedVoronoi, MassKind::Barycentric] {
            let (op, rep) = lbo(
                m,
                &LboOptions {
                    mass: kind,
                    ..Default::default()
                },
            )
            .unwrap();
            let (rows, asym) = row_sum_and_asymmetry(&op);
            assert!(rows < 1e-13, "row sums {rows}");
            assert!(asym == 0.0, "asymmetry {asym}");
            let total: f64 = op.mass.iter().sum();
            assert!((total - area).abs() < 1e-12 * area, "{total} vs {area}");
            assert!((rep.total_mass - area).abs() < 1e-12 * area);
            // PSD: smallest eigenvalue ≈ 0 and none negative.
            let vals = eigenvalues(&op, 3);
            assert!(vals[0] > -1e-10 && vals[0].abs() < 1e-10, "{vals:?}");
        }
    }
}

#[test]
fn two_triangles_by_hand() {
    // Face A = (0,1,2): angles 45°, 45°, 90° (cot 1, 1, 0), area 1.
    // Face B = (0,3,1): angles at p0, p3, p1 with cot 0.5, 0.75, 0.5, area 2.
    let m = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, -2.0, 0.0],
        ],
        faces: vec![[0, 1, 2], [0, 3, 1]],
    };
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    let w = dense(&op);
    let expect = [
        [1.125, -0.375, -0.5, -0.25],
        [-0.375, 1.125, -0.5, -0.25],
        [-0.5, -0.5, 1.0, 0.0],
        [-0.25, -0.25, 0.0, 0.5],
    ];
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (w[(i, j)] - expect[i][j]).abs() < 1e-14,
                "W({i},{j}) = {}",
                w[(i, j)]
            );
        }
    }
    let mixed = [0.9375, 0.9375, 0.5, 0.625];
    for i in 0..4 {
        assert!(
            (op.mass[i] - mixed[i]).abs() < 1e-14,
            "A({i}) = {}",
            op.mass[i]
        );
    }
    assert_eq!(rep.obtuse_faces, 0);
    assert_eq!(rep.boundary_edges, 4);
    assert_eq!(rep.components, 1);
    let (op_b, _) = lbo(
        &m,
        &LboOptions {
            mass: MassKind::Barycentric,
            ..Default::default()
        },
    )
    .unwrap();
    let bary = [1.0, 1.0, 1.0 / 3.0, 2.0 / 3.0];
    for i in 0..4 {
        assert!((op_b.mass[i] - bary[i]).abs() < 1e-14);
    }
}

#[test]
fn obtuse_triangle_by_hand() {
    // Angle at p2 is obtuse (cot −0.5); cot at p0 = 1, at p1 = 3; area 2.
    let m = Mesh {
        vertices: vec![[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    let w = dense(&op);
    let expect = [[1.25, 0.25, -1.5], [0.25, 0.25, -0.5], [-1.5, -0.5, 2.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (w[(i, j)] - expect[i][j]).abs() < 1e-14,
                "W({i},{j}) = {}",
                w[(i, j)]
            );
        }
    }
    // Mixed area: half the area to the obtuse corner, a quarter to the others.
    assert!((op.mass[2] - 1.0).abs() < 1e-15);
    assert!((op.mass[0] - 0.5).abs() < 1e-15);
    assert!((op.mass[1] - 0.5).abs() < 1e-15);
    assert_eq!(rep.obtuse_faces, 1);
    assert_eq!(rep.negative_weight_edges, 1);
}

// ------------------------------------------------------- degenerate input

#[test]
fn zero_area_and_repeated_index_faces_are_dropped() {
    let mut m = icosphere(2, 1.0).unwrap();
    let n = m.vertices.len();
    let [a, b, _] = m.faces[0];
    let (pa, pb) = (m.vertices[a], m.vertices[b]);
    // A collinear vertex (midpoint of an edge) used only by a zero-area face.
    m.vertices.push([
        (pa[0] + pb[0]) / 2.0,
        (pa[1] + pb[1]) / 2.0,
        (pa[2] + pb[2]) / 2.0,
    ]);
    m.faces.push([a, b, n]);
    m.faces.push([a, a, b]); // repeated index
    m.faces.push(m.faces[5]); // duplicate
    let r = check(&m).unwrap();
    assert_eq!(r.zero_area_faces, vec![m.faces.len() - 3]);
    assert_eq!(r.repeated_index_faces, vec![m.faces.len() - 2]);
    assert_eq!(r.duplicate_faces, vec![m.faces.len() - 1]);
    assert_eq!(r.unreferenced_vertices, vec![n]);
    assert!(r.non_manifold_edges.is_empty());
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.dropped_faces, 3);
    assert_eq!(rep.vertices, n);
    assert_eq!(rep.kept_vertices, (0..n).collect::<Vec<_>>());
    assert_finite_operator(&op);
    let (clean_op, _) = lbo(&icosphere(2, 1.0).unwrap(), &LboOptions::default()).unwrap();
    assert_eq!(op.mass, clean_op.mass);
}

#[test]
fn unreferenced_vertex_is_dropped_with_index_map() {
    let mut m = icosphere(1, 1.0).unwrap();
    m.vertices.insert(3, [5.0, 5.0, 5.0]);
    for f in &mut m.faces {
        for x in f.iter_mut() {
            if *x >= 3 {
                *x += 1;
            }
        }
    }
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(op.mass.len(), m.vertices.len() - 1);
    assert_eq!(rep.clean.dropped_vertices, vec![3]);
    assert_eq!(rep.kept_vertices[2], 2);
    assert_eq!(rep.kept_vertices[3], 4);
    assert_finite_operator(&op);
    let vals = eigenvalues(&op, 2);
    assert!(vals[0].abs() < 1e-10 && vals[1] > 0.5, "{vals:?}");
}

#[test]
fn open_cylinder_has_neumann_spectrum() {
    // Open cylinder of radius r, height h: Neumann eigenvalues (m/r)² + (nπ/h)².
    let (r, h) = (1.0, 3.0);
    let m = cylinder(r, h, 32, 24, false).unwrap();
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.boundary_loops, 2);
    assert_eq!(rep.boundary_edges, 64);
    assert_finite_operator(&op);
    let vals = eigenvalues(&op, 6);
    let mut exact = Vec::new();
    for mm in 0..5 {
        for n in 0..5 {
            let v = (mm as f64 / r).powi(2) + (n as f64 * PI / h).powi(2);
            exact.push(v);
            if mm > 0 {
                exact.push(v); // cos and sin modes
            }
        }
    }
    exact.sort_by(f64::total_cmp);
    assert!(vals[0].abs() < 1e-10);
    for (v, e) in vals.iter().zip(&exact).skip(1) {
        assert!((v - e).abs() / e < 0.01, "λ={v} exact={e}");
    }
}

#[test]
fn two_disjoint_spheres_have_double_zero() {
    let s = icosphere(2, 1.0).unwrap();
    let m = disjoint_union(&s, &s, [5.0, 0.0, 0.0]);
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.components, 2);
    assert_eq!(check(&m).unwrap().components, 2);
    let vals = eigenvalues(&op, 4);
    assert!(vals[0].abs() < 1e-10 && vals[1].abs() < 1e-10, "{vals:?}");
    assert!(vals[2] > 1.5, "{vals:?}");
}

#[test]
fn non_manifold_edge_is_refused_with_its_faces() {
    let m = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
        ],
        faces: vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]],
    };
    let r = check(&m).unwrap();
    assert_eq!(r.non_manifold_edges.len(), 1);
    let refuse = LboOptions {
        non_manifold: NonManifoldPolicy::Refuse,
        ..Default::default()
    };
    match lbo(&m, &refuse) {
        Err(OperatorError::Mesh(MeshError::NonManifoldEdge { a, b, faces })) => {
            assert_eq!((a, b), (0, 1));
            assert_eq!(faces, vec![0, 1, 2]);
        }
        other => panic!("expected a non-manifold error, got {other:?}"),
    }
    // Default: kept and reported; W is the sum of the three triangles' stiffness.
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.non_manifold_edges, 1);
    assert_finite_operator(&op);
    let (rows, asym) = row_sum_and_asymmetry(&op);
    assert!(rows < 1e-14 && asym == 0.0);
    let w = dense(&op);
    // Edge (0,1): the opposite angles at p2, p3 and p4 all have cot = 0.75/1.
    assert!(
        (w[(0, 1)] + 0.5 * 3.0 * 0.75).abs() < 1e-14,
        "{}",
        w[(0, 1)]
    );
    let vals = eigenvalues(&op, 5);
    assert!(vals[0].abs() < 1e-12 && vals[1] > 0.0);
}

#[test]
fn sliver_triangle_is_clamped_not_nan() {
    // A valid but nearly flat triangle (height 1e-9 of its base) glued to a square.
    let m = Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, -1e-9, 0.0],
        ],
        faces: vec![[0, 1, 2], [0, 2, 3], [1, 0, 4]],
    };
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    assert_eq!(rep.dropped_faces, 0);
    assert!(rep.clamped_cotangents >= 1, "{rep:?}");
    assert_finite_operator(&op);
    let vals = eigenvalues(&op, 5);
    assert!(vals.iter().all(|v| v.is_finite()));
    // Index and coordinate errors.
    let bad = Mesh {
        vertices: vec![[0.0; 3], [1.0, 0.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    assert!(matches!(
        lbo(&bad, &LboOptions::default()),
        Err(OperatorError::Mesh(MeshError::IndexOutOfRange {
            face: 0,
            corner: 2,
            index: 2,
            ..
        }))
    ));
    let nan = Mesh {
        vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    assert!(matches!(
        lbo(&nan, &LboOptions::default()),
        Err(OperatorError::Mesh(MeshError::NonFiniteVertex {
            index: 2,
            ..
        }))
    ));
    let flat = Mesh {
        vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
        faces: vec![[0, 1, 2]],
    };
    assert!(matches!(
        lbo(&flat, &LboOptions::default()),
        Err(OperatorError::Mesh(MeshError::NoTriangles {
            faces: 1,
            dropped: 1
        }))
    ));
}

#[test]
fn unit_area_normalisation_scales_the_spectrum() {
    let m = icosphere(2, 3.0).unwrap();
    let area = surface_area(&m).unwrap();
    let (u, scale) = normalize_to_unit_area(&m).unwrap();
    assert!((surface_area(&u).unwrap() - 1.0).abs() < 1e-13);
    assert!((scale - 1.0 / area.sqrt()).abs() < 1e-15);
    let (op, _) = lbo(&m, &LboOptions::default()).unwrap();
    let (opu, _) = lbo(&u, &LboOptions::default()).unwrap();
    let (a, b) = (eigenvalues(&op, 10), eigenvalues(&opu, 10));
    for (x, y) in a.iter().zip(&b).skip(1) {
        assert!((x * area - y).abs() < 1e-9 * y, "{x}·{area} vs {y}");
    }
    assert!(
        clean(&m, NonManifoldPolicy::Keep)
            .unwrap()
            .report
            .dropped_faces()
            == 0
    );
}

// ----------------------------------------------------------------- curvature

#[test]
fn sphere_curvature_is_one_over_r_and_h_positive() {
    let r = 2.0;
    let m = icosphere(4, r).unwrap();
    let c = curvatures(&m).unwrap();
    for i in 0..m.vertices.len() {
        assert!((c.k1[i] * r - 1.0).abs() < 0.01, "k1 {}", c.k1[i]);
        assert!((c.k2[i] * r - 1.0).abs() < 0.01, "k2 {}", c.k2[i]);
        assert!(c.k1[i] >= c.k2[i]);
    }
    let h = c.values(CurvatureKind::Mean);
    assert!(h.iter().all(|&x| x > 0.0));
    let g = c.values(CurvatureKind::Gaussian);
    assert!(g.iter().all(|&x| (x * r * r - 1.0).abs() < 0.02));
    let cv = c.values(CurvatureKind::Curvedness);
    assert!(cv.iter().all(|&x| (x * r - 2f64.sqrt()).abs() < 0.02));
    // Inward winding flips the sign (documented convention).
    let inward = Mesh {
        vertices: m.vertices.clone(),
        faces: m.faces.iter().map(|&[a, b, c]| [a, c, b]).collect(),
    };
    let ci = curvatures(&inward).unwrap();
    assert!(ci.mean().iter().all(|&x| x < 0.0));
}

#[test]
fn cylinder_curvature_and_directions() {
    let r = 1.5;
    let m = cylinder(r, 4.0, 96, 40, false).unwrap();
    let c = curvatures(&m).unwrap();
    let mut interior = 0;
    for i in 0..m.vertices.len() {
        assert!(c.k1[i].is_finite() && c.k2[i].is_finite());
        if c.on_boundary[i] {
            continue;
        }
        interior += 1;
        assert!((c.k1[i] * r - 1.0).abs() < 0.02, "k1 {}", c.k1[i]);
        assert!((c.k2[i] * r).abs() < 0.02, "k2 {}", c.k2[i]);
        // k1 direction goes around the axis, k2 along it.
        assert!(c.dir1[i][2].abs() < 0.05, "{:?}", c.dir1[i]);
        assert!(c.dir2[i][2].abs() > 0.99);
    }
    assert_eq!(interior, 96 * 39);
    assert_eq!(c.on_boundary.iter().filter(|b| **b).count(), 2 * 96);
}

#[test]
fn torus_curvature_matches_analytic() {
    let (big, small) = (3.0, 1.0);
    let m = torus(big, small, 240, 80).unwrap();
    let c = curvatures(&m).unwrap();
    let mut worst = 0.0f64;
    for (i, p) in m.vertices.iter().enumerate() {
        let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
        let cos_v = (rho - big) / small;
        let k_tube = 1.0 / small;
        let k_ring = cos_v / (big + small * cos_v);
        let (e1, e2) = (k_tube.max(k_ring), k_tube.min(k_ring));
        worst = worst.max((c.k1[i] - e1).abs().max((c.k2[i] - e2).abs()));
        let hm = 0.5 * (c.k1[i] + c.k2[i]);
        assert!((hm - 0.5 * (e1 + e2)).abs() < 0.02);
    }
    println!("torus: max |k - exact| = {worst:.3e} (curvature scale 1/r = 1)");
    assert!(worst < 0.005, "{worst}");
}

#[test]
fn boundary_and_degenerate_curvature_is_finite() {
    let mut m = rectangle_grid(
        1.0,
        1.0,
        6,
        6,
        &GridOptions {
            jitter: 0.2,
            seed: 1,
        },
    )
    .unwrap();
    m.vertices.push([9.0, 9.0, 9.0]); // isolated vertex
    m.faces.push([0, 0, 1]); // repeated index
    let c = curvatures(&m).unwrap();
    assert!(c.k1.iter().chain(&c.k2).all(|x| x.is_finite()));
    assert!(
        c.k1.iter().all(|x| x.abs() < 1e-9),
        "a plane has no curvature"
    );
    assert!(c.isolated[m.vertices.len() - 1]);
    assert_eq!(c.on_boundary.iter().filter(|b| **b).count(), 24);
}

// ---------------------------------------------------------------------- KLBO

#[test]
fn klbo_on_icosahedron_equals_lbo_to_round_off() {
    // All 12 vertices of the icosahedron are equivalent: H is constant to round-off.
    let m = icosphere(0, 1.0).unwrap();
    let k = klbo(&m, &KlboOptions::default()).unwrap();
    let (op, _) = lbo(&m, &LboOptions::default()).unwrap();
    assert!(
        k.weight.iter().all(|c| (c - 1.0).abs() < 1e-13),
        "{:?}",
        k.weight
    );
    let (a, b) = (eigenvalues(&op, 12), eigenvalues(&k.operator, 12));
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{x} vs {y}");
    }
}

#[test]
fn klbo_on_icosphere_is_bounded_by_weight_range() {
    // Courant–Fischer: with C ∈ [c_lo, c_hi], λ_KLBO ∈ [λ_LBO / c_hi, λ_LBO / c_lo].
    let m = icosphere(3, 1.0).unwrap();
    let k = klbo(&m, &KlboOptions::default()).unwrap();
    let (op, _) = lbo(&m, &LboOptions::default()).unwrap();
    let (lo, hi) = k.report.weight_range;
    assert!(lo > 0.99 && hi < 1.01, "({lo}, {hi})");
    assert_eq!(k.report.clamped_vertices, 0);
    let (a, b) = (eigenvalues(&op, 25), eigenvalues(&k.operator, 25));
    for (x, y) in a.iter().zip(&b).skip(1) {
        assert!(
            *y >= x / hi * (1.0 - 1e-12) && *y <= x / lo * (1.0 + 1e-12),
            "{x} {y} ({lo}, {hi})"
        );
    }
}

#[test]
fn klbo_weight_normalisation_and_concave_regions() {
    // Torus with R < 2r: H < 0 on the inner side (cos v < −R/2r). The thesis's weight
    // alone (no floor on the normalised C).
    let m = torus(1.5, 1.0, 32, 16).unwrap();
    let thesis = KlboOptions {
        min_weight: 0.0,
        ..KlboOptions::default()
    };
    let k = klbo(&m, &thesis).unwrap();
    let total: f64 = k.area_mass.iter().sum();
    let weighted: f64 = k.area_mass.iter().zip(&k.weight).map(|(a, c)| a * c).sum();
    assert!(
        (weighted - total).abs() < 1e-12 * total,
        "{weighted} vs {total}"
    );
    assert!(k.report.clamped_vertices > 0);
    for (i, (&c, &h)) in k.weight.iter().zip(&k.mean_curvature).enumerate() {
        if h < 1e-8 {
            assert!(
                (c - 1e-8 / k.report.normalization).abs() < 1e-20,
                "vertex {i}"
            );
        } else {
            assert!((c - h / k.report.normalization).abs() < 1e-12);
        }
    }
    let (lo, hi) = mass_range(&k.operator);
    assert!(hi / lo > 1e6, "mass spans {lo}..{hi}");
    assert_finite_operator(&k.operator);
    // The constant vector is an exact null vector of W whatever the mass.
    let w = dense(&k.operator);
    for i in 0..w.nrows() {
        let s: f64 = (0..w.ncols()).map(|j| w[(i, j)]).sum();
        assert!(s.abs() < 1e-12 * w[(i, i)].abs());
    }
    // The dense reference solver (M^{-1/2} W M^{-1/2}, norm ~1e8 larger here) loses
    // all accuracy on such a mass: we only ask it for finite numbers; accuracy on
    // badly scaled masses is the sparse solver's job (issue 3, item 4).
    let vals = eigenvalues(&k.operator, 6);
    assert!(vals.iter().all(|v| v.is_finite()), "{vals:?}");
    // An inward-wound copy gives the same operator (orientation step).
    let inward = Mesh {
        vertices: m.vertices.clone(),
        faces: m.faces.iter().map(|&[a, b, c]| [a, c, b]).collect(),
    };
    let ki = klbo(&inward, &thesis).unwrap();
    assert_eq!(ki.report.flipped_faces, m.faces.len());
    for (x, y) in ki.weight.iter().zip(&k.weight) {
        assert!((x - y).abs() <= 1e-12 * y.abs().max(1e-8));
    }
    // The default floor raises exactly the weights below it to it, the others unchanged.
    let floored = klbo(&m, &KlboOptions::default()).unwrap();
    let floor = KlboOptions::default().min_weight;
    let mut raised = 0;
    for (x, y) in floored.weight.iter().zip(&k.weight) {
        if *y < floor {
            assert_eq!(*x, floor);
            raised += 1;
        } else {
            assert_eq!(x, y);
        }
    }
    assert_eq!(raised, floored.report.floored_vertices);
    assert!(raised >= k.report.clamped_vertices);
}

fn mass_range(op: &LaplaceOperator) -> (f64, f64) {
    op.mass
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &m| {
            (lo.min(m), hi.max(m))
        })
}

// ----------------------------------------------------------------- real data

/// Minimal OFF reader for this test only (triangulates polygons as fans).
fn read_off(path: &std::path::Path) -> Mesh {
    let text = std::fs::read_to_string(path).unwrap();
    let mut tokens = text
        .lines()
        .map(|l| l.split('#').next().unwrap())
        .flat_map(|l| l.split_whitespace())
        .map(str::to_owned);
    let head = tokens.next().unwrap();
    let nv: usize = if head == "OFF" {
        tokens.next().unwrap().parse().unwrap()
    } else {
        head.trim_start_matches("OFF").parse().unwrap()
    };
    let nf: usize = tokens.next().unwrap().parse().unwrap();
    let _ne = tokens.next();
    let mut vertices = Vec::with_capacity(nv);
    for _ in 0..nv {
        let mut p = [0.0; 3];
        for x in &mut p {
            *x = tokens.next().unwrap().parse().unwrap();
        }
        vertices.push(p);
    }
    let mut faces = Vec::with_capacity(nf);
    for _ in 0..nf {
        let k: usize = tokens.next().unwrap().parse().unwrap();
        let idx: Vec<usize> = (0..k)
            .map(|_| tokens.next().unwrap().parse().unwrap())
            .collect();
        for t in 1..k.saturating_sub(1) {
            faces.push([idx[0], idx[t], idx[t + 1]]);
        }
    }
    Mesh { vertices, faces }
}

#[test]
fn shrec10_meshes_give_finite_operators() {
    // The data root is `../shared/data` relative to the crate; SHAPEPRINT_DATA overrides
    // it (for worktrees that live elsewhere).
    let root = std::env::var("SHAPEPRINT_DATA")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data").to_owned());
    let dir = std::path::Path::new(&root).join("shrec10");
    let dir = dir.as_path();
    let Ok(entries) = std::fs::read_dir(dir) else {
        println!("SKIPPED: {} not found", dir.display());
        return;
    };
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "off"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        println!("SKIPPED: no OFF files in {}", dir.display());
        return;
    }
    let (mut dropped, mut components, mut clamped, mut non_manifold) =
        (0usize, 0usize, 0usize, 0usize);
    for p in &paths {
        let m = read_off(p);
        let (op, rep) = match lbo(&m, &LboOptions::default()) {
            Ok(x) => x,
            Err(e) => panic!("{}: {e}", p.display()),
        };
        assert_finite_operator(&op);
        let area = mesh_check::surface_area(&m).unwrap();
        assert!(
            (rep.total_mass - area).abs() < 1e-9 * area,
            "{}",
            p.display()
        );
        dropped += rep.dropped_faces;
        components += rep.components;
        clamped += rep.clamped_cotangents;
        non_manifold += rep.non_manifold_edges;
        let k = klbo(&m, &KlboOptions::default()).unwrap();
        assert_finite_operator(&k.operator);
    }
    println!(
        "shrec10: {} meshes, {dropped} faces dropped, {components} components in total, \
         {clamped} cotangents clamped, {non_manifold} non-manifold edges kept",
        paths.len()
    );
}

#[test]
#[ignore = "timing of a 50K-vertex assembly; run with --ignored --nocapture"]
fn lbo_assembly_time_50k() {
    let m = torus(3.0, 1.0, 250, 200).unwrap(); // 50 000 vertices, 100 000 faces
    let t = std::time::Instant::now();
    let (op, rep) = lbo(&m, &LboOptions::default()).unwrap();
    let lbo_time = t.elapsed();
    let t = std::time::Instant::now();
    let k = klbo(&m, &KlboOptions::default()).unwrap();
    let klbo_time = t.elapsed();
    println!(
        "50K vertices: lbo {lbo_time:?} (nnz {}), klbo {klbo_time:?}",
        op.stiffness.val().len()
    );
    assert_eq!(rep.vertices, 50_000);
    assert_finite_operator(&k.operator);
}

/// The display mesh (`mesh_check::operator_mesh`) of a badly wound sphere is the
/// pipeline operator's own mesh: every face outward (signed volume > 0, no inconsistent
/// edge), the operator's rows in order, and the curvature on it equal to the operator
/// stage's k₁ bit for bit, positive ≈ 1/r as on a sphere (r = 1/√(4π) at unit area).
/// The old display path (clean and scale, no orientation) gives the opposite sign on
/// the inward-wound sphere: the disagreement this function removes.
#[test]
fn display_mesh_of_badly_wound_input_is_the_pipelines_oriented_mesh() {
    use shapeprint::experiment::retrieval::operator::{OperatorParams, build};
    let sphere = icosphere(3, 1.0).unwrap();
    let inward = Mesh {
        vertices: sphere.vertices.clone(),
        faces: sphere.faces.iter().map(|&[a, b, c]| [a, c, b]).collect(),
    };
    let mut half_flipped = sphere.clone();
    for f in half_flipped.faces.iter_mut().step_by(2) {
        f.swap(1, 2);
    }
    assert!(check(&half_flipped).unwrap().inconsistent_orientation_edges > 0);
    assert!(check(&inward).unwrap().signed_volume < 0.0);
    let r = 1.0 / (4.0 * PI).sqrt();
    for bad in [&inward, &half_flipped] {
        let shown = mesh_check::operator_mesh(bad, NonManifoldPolicy::Keep, true).unwrap();
        let report = check(&shown).unwrap();
        assert_eq!(report.inconsistent_orientation_edges, 0);
        assert!(report.signed_volume > 0.0, "{}", report.signed_volume);
        assert!((surface_area(&shown).unwrap() - 1.0).abs() < 1e-12);
        let op = build(bad, &OperatorParams::default()).unwrap();
        assert_eq!(shown.vertices.len(), op.operator.mass.len());
        let k1 = curvatures(&shown).unwrap().k1;
        assert_eq!(k1, op.k1, "the displayed curvature is the pipeline's");
        for &k in &k1 {
            assert!((k * r - 1.0).abs() < 0.03, "k1 {k}, expected ≈ {}", 1.0 / r);
        }
    }
    // Without the orientation step the inward sphere shows k₁ ≈ −1/r.
    let old = normalize_to_unit_area(&clean(&inward, NonManifoldPolicy::Keep).unwrap().mesh)
        .unwrap()
        .0;
    assert!(curvatures(&old).unwrap().k1.iter().all(|&k| k < 0.0));
    // File scale: the same mesh, unscaled.
    let kept = mesh_check::operator_mesh(&inward, NonManifoldPolicy::Keep, false).unwrap();
    assert_eq!(kept.vertices, sphere.vertices);
    assert!(check(&kept).unwrap().signed_volume > 0.0);
}
