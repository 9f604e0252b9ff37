//! A small generated dataset of three primitive classes, shared by the integration tests
//! that run whole experiments (`#[path = "common/primitives.rs"] mod primitives;`).

use shapeprint::geometry::primitives::{cylinder, icosphere, torus};
use shapeprint::shape::Mesh;
use shapeprint::shape::off::write_mesh_off;
use std::path::Path;

fn stretch(m: &Mesh, s: [f64; 3]) -> Mesh {
    Mesh {
        vertices: m
            .vertices
            .iter()
            .map(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]])
            .collect(),
        faces: m.faces.clone(),
    }
}

/// Resolution of the torus and the cylinder: (segments around, segments along).
pub struct Resolution {
    pub torus: (usize, usize),
    pub cylinder: (usize, usize),
}

/// `dir/shapes/s<id>.off` and `dir/shapes/classes.cla`: `per_class` shapes of each of
/// three classes, model ids class-major: ellipsoids, then tori, then cylinders, each a
/// little different from the one before.
pub fn dataset(dir: &Path, per_class: usize, res: Resolution) {
    let shapes = dir.join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    let sphere = icosphere(2, 1.0).unwrap();
    for i in 0..per_class {
        let f = i as f64;
        let meshes = [
            stretch(&sphere, [1.0, 1.0 + 0.08 * f, 1.0 - 0.05 * f]),
            torus(1.0, 0.3 + 0.03 * f, res.torus.0, res.torus.1).unwrap(),
            cylinder(0.4, 2.0 + 0.25 * f, res.cylinder.0, res.cylinder.1, true).unwrap(),
        ];
        for (c, m) in meshes.iter().enumerate() {
            let id = c * per_class + i;
            std::fs::write(shapes.join(format!("s{id}.off")), write_mesh_off(m)).unwrap();
        }
    }
    let mut cla = format!("PSB 1\n3 {}\n\n", 3 * per_class);
    for (c, name) in ["ellipsoid", "torus", "cylinder"].iter().enumerate() {
        cla.push_str(&format!("{name} 0 {per_class}\n"));
        for i in 0..per_class {
            cla.push_str(&format!("{}\n", c * per_class + i));
        }
        cla.push('\n');
    }
    std::fs::write(shapes.join("classes.cla"), cla).unwrap();
}
