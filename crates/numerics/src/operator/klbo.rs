//! The Kinetic Laplace–Beltrami operator (thesis ch. 5, eq. 5.12 and 5.17):
//! `W φ = λ A K φ` with W and A the cotangent LBO's ([`super::lbo`]) and
//! `K = diag(C)`, `C(x) = max(ε, H(x))`, H the Rusinkiewicz mean curvature
//! ([`crate::geometry::curvature`]).
//!
//! **Normalisation (our choice).** The thesis leaves the normalisation term k of
//! eq. 5.10 open ("a scaling normalization is performed after this stage"). We
//! scale C so that its area-weighted mean is 1, `Σ A_i C_i = Σ A_i`, i.e.
//! `C_i = max(ε, H_i) / (Σ_j A_j max(ε, H_j) / Σ_j A_j)`. The clamp is applied
//! before the scaling (so the smallest weight is ε divided by that mean). With this
//! choice the total mass equals the LBO's and a shape of constant H (a sphere) has
//! exactly the LBO's spectrum. `normalize = false` keeps the raw `max(ε, H)`.
//!
//! **Orientation.** H > 0 on convex parts needs outward normals: by default
//! (`orient = true`) the cleaned mesh is re-oriented by
//! [`crate::geometry::mesh_check::orient_outward`] (consistent winding, positive
//! signed volume for closed components) before the curvature is computed; the
//! number of flipped faces is reported. W and A do not depend on the winding.
//!
//! The operator's mass is `A_i · C_i` (> 0, possibly spanning many orders of
//! magnitude where the surface is concave: C = ε there); its rows are the cleaned
//! mesh's vertices (`report.lbo.kept_vertices`).

use super::lbo::{
    LboOptions, LboReport, OperatorError, assemble, assert_finite, check_options, report_of,
};
use crate::geometry::curvature::curvatures;
use crate::geometry::mesh_check::{self, CleanMesh};
use crate::operator::LaplaceOperator;
use crate::shape::Mesh;

/// Default [`KlboOptions::min_weight`].
pub const DEFAULT_MIN_WEIGHT: f64 = 1e-4;

/// Options of the KLBO.
#[derive(Debug, Clone, PartialEq)]
pub struct KlboOptions {
    /// The floor ε of C = max(ε, H) (thesis eq. 5.17: "e.g. 10⁻⁸").
    pub epsilon: f64,
    /// Scale C to area-weighted mean 1 (module docs; not from the thesis, which
    /// leaves the normalisation open).
    pub normalize: bool,
    /// Make the winding consistent and outward before computing H.
    pub orient: bool,
    /// Floor of the normalised weight C (whose area-weighted mean is 1), applied after
    /// the normalisation: keeps the mass within `1/min_weight` of the area (module docs).
    /// Not from the thesis; 0 keeps the thesis's C = max(ε, H)/mean alone.
    pub min_weight: f64,
    /// Options of the underlying LBO (W and A).
    pub lbo: LboOptions,
}

impl Default for KlboOptions {
    fn default() -> Self {
        KlboOptions {
            epsilon: 1e-8,
            normalize: true,
            orient: true,
            min_weight: DEFAULT_MIN_WEIGHT,
            lbo: LboOptions::default(),
        }
    }
}

/// What the KLBO found, beside the LBO's report.
#[derive(Debug, Clone, PartialEq)]
pub struct KlboReport {
    pub lbo: LboReport,
    /// Faces whose winding was flipped by the orientation step.
    pub flipped_faces: usize,
    /// Interior edges still inconsistently oriented (non-orientable input).
    pub inconsistent_edges: usize,
    /// Vertices where H < ε, so C was clamped to ε.
    pub clamped_vertices: usize,
    /// The divisor applied to max(ε, H) (1 if `normalize` is false).
    pub normalization: f64,
    /// Vertices whose normalised weight was raised to `min_weight`.
    pub floored_vertices: usize,
    /// Smallest and largest C.
    pub weight_range: (f64, f64),
}

/// The KLBO operator with its per-vertex weights.
#[derive(Debug, Clone)]
pub struct Klbo {
    /// W (the LBO's stiffness) and mass A·C.
    pub operator: LaplaceOperator,
    /// The weight C per vertex (normalised as configured).
    pub weight: Vec<f64>,
    /// The mean curvature H per vertex (outward convention).
    pub mean_curvature: Vec<f64>,
    /// The LBO's mass A (before weighting).
    pub area_mass: Vec<f64>,
    pub report: KlboReport,
}

/// Build the KLBO of `mesh` (module docs).
pub fn klbo(mesh: &Mesh, options: &KlboOptions) -> Result<Klbo, OperatorError> {
    if !(options.min_weight.is_finite() && (0.0..1.0).contains(&options.min_weight)) {
        return Err(OperatorError::InvalidOption {
            name: "min_weight",
            value: options.min_weight,
            expected: "finite, >= 0 and < 1",
        });
    }
    if !(options.epsilon.is_finite() && options.epsilon > 0.0) {
        return Err(OperatorError::InvalidOption {
            name: "epsilon",
            value: options.epsilon,
            expected: "finite and > 0",
        });
    }
    check_options(&options.lbo)?;
    let clean: CleanMesh = mesh_check::clean(mesh, options.lbo.non_manifold)?;
    let asm = assemble(&clean.mesh, &options.lbo)?;
    assert_finite(&asm.operator)?;
    let lbo_report = report_of(&clean, &asm);
    let (oriented, flipped_faces, inconsistent_edges) = if options.orient {
        mesh_check::orient_outward(&clean.mesh)?
    } else {
        (clean.mesh.clone(), 0, 0)
    };
    let curv = curvatures(&oriented)?;
    let h = curv.mean();
    let area = asm.operator.mass.clone();
    let eps = options.epsilon;
    let mut clamped_vertices = 0usize;
    let mut c: Vec<f64> = h
        .iter()
        .map(|&x| {
            if x >= eps {
                x
            } else {
                clamped_vertices += 1;
                eps
            }
        })
        .collect();
    let normalization = if options.normalize {
        let total: f64 = area.iter().sum();
        let weighted: f64 = area.iter().zip(&c).map(|(a, c)| a * c).sum();
        weighted / total
    } else {
        1.0
    };
    if !(normalization.is_finite() && normalization > 0.0) {
        return Err(OperatorError::Assembly(format!(
            "curvature normalisation is {normalization}"
        )));
    }
    let mut floored_vertices = 0usize;
    for x in &mut c {
        *x /= normalization;
        if *x < options.min_weight {
            *x = options.min_weight;
            floored_vertices += 1;
        }
    }
    let mass: Vec<f64> = area.iter().zip(&c).map(|(a, c)| a * c).collect();
    let weight_range = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let operator = LaplaceOperator {
        stiffness: asm.operator.stiffness,
        mass,
    };
    assert_finite(&operator)?;
    Ok(Klbo {
        operator,
        weight: c,
        mean_curvature: h,
        area_mass: area,
        report: KlboReport {
            lbo: lbo_report,
            flipped_faces,
            inconsistent_edges,
            clamped_vertices,
            normalization,
            floored_vertices,
            weight_range,
        },
    })
}
