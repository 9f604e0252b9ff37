//! Display data of one shape for the viewer: decimated to a vertex budget
//! ([`crate::render::decimate`]), positions quantised to 16 bits within the bounding
//! box, per-vertex fields quantised to 8 bits within each field's range, faces as 16-
//! or 32-bit indices; all little-endian, base64 in the page's JSON. Also the thumbnail
//! (rendered from the full-resolution shape).

use crate::render::decimate::decimate;
use crate::render::png::base64;
use crate::render::{RenderOptions, principal_view, render};
use serde_json::json;
use shapeprint_numerics::geometry::vec3::{dot, sub};

/// A per-vertex scalar field on the original shape's vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayField {
    /// Group shown in the field selector (`eigenfunction`, `hks`, `curvature`, ...);
    /// the slider runs over the fields of a group.
    pub group: String,
    /// Label of this member (`φ3`, `column 12 of 100`, `k1`, ...).
    pub label: String,
    pub values: Vec<f64>,
}

/// A shape at display resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayShape {
    pub name: String,
    /// Vertices (or points), decimated.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (empty: a point cloud).
    pub faces: Vec<[usize; 3]>,
    /// Fields on the decimated vertices (cluster means).
    pub fields: Vec<DisplayField>,
    /// Vertex count before decimation.
    pub original_vertices: usize,
}

impl DisplayShape {
    /// Decimate `vertices`/`faces` to at most `max_vertices` and carry the fields along
    /// (a field whose length differs from the vertex count is dropped). Vertices are
    /// expressed in the principal-axes frame of the thumbnails
    /// ([`crate::render::principal_view`]), so the viewer opens on the same view.
    pub fn new(
        name: &str,
        vertices: &[[f64; 3]],
        faces: &[[usize; 3]],
        fields: Vec<DisplayField>,
        max_vertices: usize,
    ) -> DisplayShape {
        let view = principal_view(vertices);
        let local: Vec<[f64; 3]> = vertices
            .iter()
            .map(|p| {
                let d = sub(*p, view.center);
                view.axes.map(|a| dot(a, d))
            })
            .collect();
        let d = decimate(&local, faces, max_vertices);
        let fields = fields
            .into_iter()
            .filter(|f| f.values.len() == vertices.len())
            .map(|f| DisplayField {
                values: d.field(&f.values),
                ..f
            })
            .collect();
        DisplayShape {
            name: name.to_string(),
            vertices: d.vertices,
            faces: d.faces,
            fields,
            original_vertices: vertices.len(),
        }
    }
}

/// Quantise `x` in [lo, hi] to 0..=levels (NaN and an empty range give 0).
pub fn quantise(x: f64, lo: f64, hi: f64, levels: u32) -> u32 {
    if !(hi > lo) || !x.is_finite() {
        return 0;
    }
    (((x - lo) / (hi - lo)).clamp(0.0, 1.0) * levels as f64).round() as u32
}

/// The finite range of a field (0, 0 when it has no finite value).
pub fn range(values: &[f64]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi { (0.0, 0.0) } else { (lo, hi) }
}

/// The page's JSON for one display shape.
pub fn to_json(s: &DisplayShape) -> serde_json::Value {
    let n = s.vertices.len();
    let mut lo = [0.0f64; 3];
    let mut hi = [0.0f64; 3];
    for k in 0..3 {
        let (a, b) = range(&s.vertices.iter().map(|p| p[k]).collect::<Vec<_>>());
        lo[k] = a;
        hi[k] = b;
    }
    let mut pos = Vec::with_capacity(6 * n);
    for p in &s.vertices {
        for k in 0..3 {
            pos.extend((quantise(p[k], lo[k], hi[k], 65535) as u16).to_le_bytes());
        }
    }
    let wide = n > 65535;
    let mut idx = Vec::with_capacity(s.faces.len() * if wide { 12 } else { 6 });
    for f in &s.faces {
        for &i in f {
            if wide {
                idx.extend((i as u32).to_le_bytes());
            } else {
                idx.extend((i as u16).to_le_bytes());
            }
        }
    }
    let fields: Vec<serde_json::Value> = s
        .fields
        .iter()
        .map(|f| {
            let (a, b) = range(&f.values);
            let q: Vec<u8> = f
                .values
                .iter()
                .map(|&x| quantise(x, a, b, 255) as u8)
                .collect();
            json!({ "group": f.group, "label": f.label, "min": a, "max": b, "q": base64(&q) })
        })
        .collect();
    json!({
        "name": s.name,
        "n": n,
        "original": s.original_vertices,
        "lo": lo,
        "hi": hi,
        "pos": base64(&pos),
        "faces": s.faces.len(),
        "wide": wide,
        "idx": base64(&idx),
        "fields": fields,
    })
}

/// A thumbnail PNG of a mesh (or, with no faces, a point set), `size`×`size` pixels,
/// from the principal-axes view.
pub fn thumbnail(vertices: &[[f64; 3]], faces: &[[usize; 3]], size: usize) -> Option<Vec<u8>> {
    let opts = RenderOptions {
        width: size,
        height: size,
        ..RenderOptions::default()
    };
    render(vertices, faces, None, &opts).png()
}

/// Vertex budget per shape so that `shapes` shapes with `fields` fields each stay near
/// `bytes` of embedded data in total: per vertex 6 bytes of position, about 12 of face
/// indices (two triangles per vertex) and one per field; clamped to [500, 4000].
pub fn vertex_budget(shapes: usize, fields: usize, bytes: usize) -> usize {
    let per_vertex = 18 + fields;
    (bytes / shapes.max(1) / per_vertex).clamp(500, 4000)
}

/// What the viewer can show of one shape, on the operator's vertices (plain values of
/// the pipeline's stages; any part may be absent).
#[derive(Debug, Clone, Default)]
pub struct ShapeFields<'a> {
    /// Eigenvectors (n × k, columns in ascending eigenvalue order) and eigenvalues.
    pub spectrum: Option<(&'a faer::Mat<f64>, &'a [f64])>,
    /// How many non-constant eigenfunctions to show (φ₁, φ₂, ...).
    pub eigenfunctions: usize,
    /// Descriptors by name (`hks`, `wks`, ...): T×D matrices with one row per vertex,
    /// and a label per column (e.g. the HKS times; empty: "sample j of D").
    pub descriptors: Vec<(String, &'a faer::Mat<f64>, Vec<String>)>,
    /// Columns of each descriptor to show (evenly spaced, first and last included).
    pub descriptor_columns: usize,
    /// Maximum principal curvature k₁.
    pub k1: Option<&'a [f64]>,
    /// Mean curvature H.
    pub mean_curvature: Option<Vec<f64>>,
    /// Curvature shift S(x) (thesis eq. 4.1).
    pub shift: Option<Vec<f64>>,
    /// KLBO weight C(x) (M = A·C).
    pub klbo_weight: Option<Vec<f64>>,
}

/// `count` column indices spread evenly over `0..d` (all when d ≤ count).
pub fn spread(d: usize, count: usize) -> Vec<usize> {
    if d <= count {
        return (0..d).collect();
    }
    if count < 2 {
        return (0..count).collect();
    }
    (0..count)
        .map(|i| ((i as f64) * (d - 1) as f64 / (count - 1) as f64).round() as usize)
        .collect()
}

/// Labels of a descriptor's columns where the sample grid is known: the HKS times
/// t (log-spaced in [4 ln10/λ_max, 4 ln10/λ_f], thesis 4.2.1), the WKS energies
/// e = ln λ (linear in [ln λ_f, ln λ_max]) and the IWKS energies e = ∛λ (linear in
/// [∛λ_f, ∛λ_max]), computed from the same prepared spectrum as the descriptors; empty
/// for the others.
pub fn sample_labels(
    kind: &shapeprint_numerics::descriptor::DescriptorKind,
    spectrum: &shapeprint_numerics::spectrum::Spectrum,
    mass: &[f64],
) -> Vec<String> {
    use shapeprint_numerics::descriptor::{BandPass, DescriptorKind};
    match kind {
        DescriptorKind::Hks(p) => {
            match shapeprint_numerics::descriptor::spectral::prepare(
                spectrum,
                mass,
                p.zero_tolerance,
                "hks",
            ) {
                Ok(prep) => p
                    .times
                    .times(&prep, p.samples)
                    .iter()
                    .map(|t| format!("t = {t:.4e}"))
                    .collect(),
                Err(_) => Vec::new(),
            }
        }
        DescriptorKind::Wks(p) => match p.column_energies(spectrum, mass) {
            Ok(e) => e.iter().map(|e| format!("e = ln λ = {e:.4}")).collect(),
            Err(_) => Vec::new(),
        },
        DescriptorKind::Iwks(p) => match p.column_energies(spectrum, mass) {
            Ok(e) => e.iter().map(|e| format!("e = ∛λ = {e:.4}")).collect(),
            Err(_) => Vec::new(),
        },
        _ => Vec::new(),
    }
}

/// The display fields of one shape with `n` vertices (parts of the wrong length are
/// left out).
pub fn fields_of(n: usize, f: &ShapeFields<'_>) -> Vec<DisplayField> {
    let mut out = Vec::new();
    if let Some((vecs, vals)) = f.spectrum
        && vecs.nrows() == n
    {
        for i in 1..=f.eigenfunctions.min(vecs.ncols().saturating_sub(1)) {
            out.push(DisplayField {
                group: "eigenfunction".into(),
                label: format!("φ{i} (λ = {:.4})", vals.get(i).copied().unwrap_or(f64::NAN)),
                values: (0..n).map(|r| vecs[(r, i)]).collect(),
            });
        }
    }
    for (name, d, labels) in &f.descriptors {
        if d.nrows() != n {
            continue;
        }
        for j in spread(d.ncols(), f.descriptor_columns) {
            let label = match labels.get(j) {
                Some(l) if labels.len() == d.ncols() => {
                    format!("{name} {l} (sample {} of {})", j + 1, d.ncols())
                }
                _ => format!("{name} sample {} of {}", j + 1, d.ncols()),
            };
            out.push(DisplayField {
                group: name.clone(),
                label,
                values: (0..n).map(|r| d[(r, j)]).collect(),
            });
        }
    }
    let mut single = |group: &str, label: &str, v: Option<Vec<f64>>| {
        if let Some(v) = v
            && v.len() == n
        {
            out.push(DisplayField {
                group: group.into(),
                label: label.into(),
                values: v,
            });
        }
    };
    single(
        "curvature",
        "k1 (maximum principal curvature)",
        f.k1.map(|k| k.to_vec()),
    );
    single("curvature", "H (mean curvature)", f.mean_curvature.clone());
    single("curvature shift", "S(x) = m·C(x)/mean(C)", f.shift.clone());
    single("KLBO weight", "C(x) = max(ε, H)", f.klbo_weight.clone());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_maps_the_range_onto_the_levels() {
        assert_eq!(quantise(0.0, 0.0, 1.0, 255), 0);
        assert_eq!(quantise(1.0, 0.0, 1.0, 255), 255);
        assert_eq!(quantise(0.5, 0.0, 1.0, 255), 128);
        assert_eq!(quantise(2.0, 0.0, 1.0, 255), 255);
        assert_eq!(quantise(f64::NAN, 0.0, 1.0, 255), 0);
        assert_eq!(quantise(3.0, 1.0, 1.0, 255), 0);
        assert_eq!(range(&[f64::NAN, 2.0, -1.0]), (-1.0, 2.0));
    }

    #[test]
    fn json_encodes_positions_faces_and_fields() {
        let v = vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 4.0, 1.0]];
        let f = vec![[0, 1, 2]];
        let kept = DisplayShape::new(
            "t",
            &v,
            &f,
            vec![
                DisplayField {
                    group: "g".into(),
                    label: "x".into(),
                    values: vec![1.0, 2.0, 3.0],
                },
                DisplayField {
                    group: "g".into(),
                    label: "wrong length".into(),
                    values: vec![1.0],
                },
            ],
            1000,
        );
        assert_eq!(kept.fields.len(), 1);
        // Expressed in the principal frame: distances between vertices are kept.
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        assert!((dist(kept.vertices[1], kept.vertices[2]) - dist(v[1], v[2])).abs() < 1e-12);
        let s = DisplayShape {
            vertices: v.clone(),
            ..kept
        };
        assert_eq!(s.fields.len(), 1);
        let j = to_json(&s);
        assert_eq!(j["n"], 3);
        assert_eq!(j["hi"], json!([2.0, 4.0, 1.0]));
        // Vertex 1 = (2, 0, 0) → (65535, 0, 0): bytes ff ff 00 00 00 00.
        assert_eq!(
            j["pos"],
            base64(&[
                0, 0, 0, 0, 0, 0, 255, 255, 0, 0, 0, 0, 0, 0, 255, 255, 255, 255
            ])
        );
        assert_eq!(j["idx"], base64(&[0, 0, 1, 0, 2, 0]));
        assert_eq!(j["fields"][0]["q"], base64(&[0, 128, 255]));
        assert_eq!(j["fields"][0]["min"], 1.0);
        assert_eq!(vertex_budget(200, 28, 12_000_000), 1304);
        assert_eq!(vertex_budget(1, 28, 12_000_000), 4000);
    }

    #[test]
    fn hks_labels_are_the_adaptive_times_of_the_descriptor() {
        use shapeprint_numerics::descriptor::{DescriptorKind, HksParams};
        let mesh = shapeprint_numerics::geometry::primitives::icosphere(1, 1.0).unwrap();
        let (op, _) = shapeprint_numerics::operator::lbo::lbo(
            &mesh,
            &shapeprint_numerics::operator::lbo::LboOptions::default(),
        )
        .unwrap();
        let sp = shapeprint_numerics::spectrum::dense::smallest_eigenpairs_dense(
            &op.stiffness,
            &op.mass,
            10,
        )
        .unwrap();
        let hks = HksParams {
            samples: 5,
            ..HksParams::default()
        };
        let labels = sample_labels(&DescriptorKind::Hks(hks), &sp, &op.mass);
        assert_eq!(labels.len(), 5);
        // Thesis 4.2.1: t from 4 ln10/λ_max to 4 ln10/λ₂ (λ₁ = 0 is the zero mode).
        let t0 = 4.0 * std::f64::consts::LN_10 / sp.values[9];
        let t4 = 4.0 * std::f64::consts::LN_10 / sp.values[1];
        assert_eq!(labels[0], format!("t = {t0:.4e}"));
        assert_eq!(labels[4], format!("t = {t4:.4e}"));
        // WKS: e from ln λ₂ to ln λ_max; IWKS: from ∛λ₂ to ∛λ_max (thesis 2.3, 4.2.1).
        let wks = DescriptorKind::Wks(shapeprint_numerics::descriptor::WksParams {
            energies: 3,
            ..Default::default()
        });
        let w = sample_labels(&wks, &sp, &op.mass);
        assert_eq!(w[0], format!("e = ln λ = {:.4}", sp.values[1].ln()));
        assert_eq!(w[2], format!("e = ln λ = {:.4}", sp.values[9].ln()));
        let iwks = DescriptorKind::Iwks(shapeprint_numerics::descriptor::IwksParams {
            energies: 3,
            ..Default::default()
        });
        let w = sample_labels(&iwks, &sp, &op.mass);
        assert_eq!(
            w[1],
            format!(
                "e = ∛λ = {:.4}",
                (sp.values[1].cbrt() + sp.values[9].cbrt()) / 2.0
            )
        );
        let gps = DescriptorKind::Gps(Default::default());
        assert!(sample_labels(&gps, &sp, &op.mass).is_empty());
    }

    #[test]
    fn fields_pick_eigenfunctions_and_spread_descriptor_columns() {
        assert_eq!(spread(100, 6), vec![0, 20, 40, 59, 79, 99]);
        assert_eq!(spread(3, 6), vec![0, 1, 2]);
        let vecs = faer::Mat::from_fn(4, 3, |i, j| (i * 10 + j) as f64);
        let vals = [0.0, 1.0, 2.0];
        let desc = faer::Mat::from_fn(4, 10, |i, j| (i + 100 * j) as f64);
        let f = ShapeFields {
            spectrum: Some((&vecs, &vals)),
            eigenfunctions: 5,
            descriptors: vec![("hks".into(), &desc, Vec::new())],
            descriptor_columns: 2,
            k1: Some(&[1.0, 2.0, 3.0, 4.0]),
            shift: Some(vec![1.0]), // wrong length: left out
            ..ShapeFields::default()
        };
        let out = fields_of(4, &f);
        let labels: Vec<&str> = out.iter().map(|x| x.label.as_str()).collect();
        assert_eq!(labels[0], "φ1 (λ = 1.0000)");
        assert_eq!(out[1].values, vec![2.0, 12.0, 22.0, 32.0]);
        assert_eq!(out[2].label, "hks sample 1 of 10");
        assert_eq!(out[3].values, vec![900.0, 901.0, 902.0, 903.0]);
        assert_eq!(out.len(), 5);
        assert_eq!(out[4].group, "curvature");
    }
}
