//! `operator` (per shape): clean the mesh, orient it outward, scale it to unit surface
//! area (default; `unit_area = false` keeps the file's scale), compute the principal
//! curvature k₁ for the descriptors' curvature shift, and build W and M of the LBO
//! (thesis 2.1) or the KLBO (chapter 5).
//!
//! Keys of `[operator]` (besides `k` and `solver`, which the spectrum stage reads):
//! `kind` = `"lbo"` (default) | `"klbo"` | `"tufted"` | `"gl"` | `"wgl"` | `"mflo"` | `"pcdl"` |
//! `"pbmht"`, `unit_area` (default true), `mass` =
//! `"mixed-voronoi"` (default) | `"barycentric"`, `max_cotangent` (1e5), `non_manifold`
//! = `"keep"` (default) | `"refuse"`, `lbo = { intrinsic_delaunay = false,
//! mollify_factor = 1e-5 }` (LBO and KLBO; `tufted` uses `mollify_factor`), for `tufted` on
//! point clouds `tufted = { n_neighbors = 30, normal = "centroid" }` (a cloud, or a mesh sampled by
//! `[dataset] sample`, gets the point-cloud tufted Laplacian of
//! [`shapeprint_numerics::operator::tufted_cloud`]; a mesh gets the mesh one), for the KLBO
//! `klbo = { epsilon = 1e-8, normalize = true, min_weight = 1e-4 }`, and for each point-cloud operator a table of its name
//! (`mflo = { neighbours = 15 }`, `pcdl = { neighbours = 15, t = ... }`, `pbmht =
//! { ... }`). The point-cloud operators fill k₁ from the cloud's local quadric fit
//! ([`shapeprint_numerics::geometry::cloud_curvature`]), with `curvature = { orientation =
//! "tangency" }` (default; `"hoppe"`: Hoppe et al.'s propagation cost alone, which flips
//! the normals of thin parts; read only by the point-cloud kinds and by `tufted` on clouds).

use super::RetrievalError;
use super::codec::{Reader, Writer, read_sparse, write_sparse};
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_engine::stage::{Ctx, ParamError, Scope, Stage};
use shapeprint_numerics::geometry::cloud_curvature::{
    Orientation, Outward, cloud_curvatures_oriented,
};
use shapeprint_numerics::geometry::curvature::curvatures;
use shapeprint_numerics::geometry::mesh_check::{self, NonManifoldPolicy, OperatorMeshError};
use shapeprint_numerics::geometry::star_sweep::NormalRule;
use shapeprint_numerics::operator::LaplaceOperator;
use shapeprint_numerics::operator::gl::{GlParams, gl};
use shapeprint_numerics::operator::klbo::{KlboOptions, klbo};
use shapeprint_numerics::operator::lbo::{LboOptions, MassKind, lbo};
use shapeprint_numerics::operator::mflo::{MfloParams, mflo};
use shapeprint_numerics::operator::pbmht::{PbmhtParams, pbmht};
use shapeprint_numerics::operator::pcdl::{PcdlParams, pcdl};
use shapeprint_numerics::operator::tufted::tufted;
use shapeprint_numerics::operator::tufted_cloud::{
    TuftedCloudParams, merge_coincident, tufted_cloud,
};
use shapeprint_numerics::operator::wgl::{WglParams, wgl};
use shapeprint_numerics::shape::{Mesh, Shape};

pub use shapeprint_numerics::operator::OperatorKind;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MassName {
    #[default]
    MixedVoronoi,
    Barycentric,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum NonManifoldName {
    #[default]
    Keep,
    Refuse,
}

/// KLBO options (`[operator] klbo = { ... }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KlboSection {
    /// The floor ε of C = max(ε, H) (thesis eq. 5.17).
    pub epsilon: f64,
    /// Scale C to area-weighted mean 1 (ours; the thesis leaves the scaling open).
    pub normalize: bool,
    /// Floor of the normalised C (ours: keeps the pencil well conditioned).
    pub min_weight: f64,
}

impl Default for KlboSection {
    fn default() -> Self {
        let d = KlboOptions::default();
        KlboSection {
            epsilon: d.epsilon,
            normalize: d.normalize,
            min_weight: d.min_weight,
        }
    }
}

/// Options of the cotangent operator's triangulation (`[operator] lbo = { ... }`; they
/// apply to the LBO and to the KLBO's W and A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LboSection {
    /// Build the operator on the intrinsic Delaunay triangulation (not from the thesis).
    pub intrinsic_delaunay: bool,
    /// Mollification margin of the intrinsic triangulation, a fraction of the mean edge.
    pub mollify_factor: f64,
}

impl Default for LboSection {
    fn default() -> Self {
        let d = LboOptions::default();
        LboSection {
            intrinsic_delaunay: d.intrinsic_delaunay,
            mollify_factor: d.mollify_factor,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct OperatorSection {
    kind: OperatorKind,
    unit_area: bool,
    mass: MassName,
    max_cotangent: f64,
    non_manifold: NonManifoldName,
    lbo: Option<LboSection>,
    klbo: Option<KlboSection>,
    gl: Option<GlParams>,
    wgl: Option<WglParams>,
    mflo: Option<MfloParams>,
    pcdl: Option<PcdlParams>,
    pbmht: Option<PbmhtParams>,
    tufted: Option<TuftedSection>,
    curvature: Option<CloudCurvatureParams>,
}

/// Options of the tufted Laplacian on point clouds (`[operator] tufted = { ... }`; the
/// mollification is `lbo.mollify_factor`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuftedSection {
    /// Neighbours of each point's local triangulation (robust-laplacian's default 30).
    pub n_neighbors: usize,
    /// Centroid of the local normals: `"centroid"` (default, translation invariant) or
    /// `"robust-laplacian"` (that library's, which depends on the cloud's position).
    pub normal: NormalRule,
}

impl Default for TuftedSection {
    fn default() -> Self {
        let d = TuftedCloudParams::default();
        TuftedSection {
            n_neighbors: d.n_neighbors,
            normal: d.normal,
        }
    }
}

/// How the point-cloud operators' k₁ (for the descriptors' curvature shift) is computed.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloudCurvatureParams {
    /// Normal orientation before the curvatures get their sign (default `tangency`).
    pub orientation: Orientation,
    /// Which side of each component is outward (default `flux`, the divergence-theorem
    /// rule; `farthest-point`: the earlier rule). `farthest-point` is not written out, so
    /// its cache keys are those of the runs made before this option existed.
    #[serde(skip_serializing_if = "is_farthest_point")]
    pub outward: Outward,
}

fn is_farthest_point(o: &Outward) -> bool {
    *o == Outward::FarthestPoint
}

impl Default for OperatorSection {
    fn default() -> Self {
        OperatorSection {
            kind: OperatorKind::Lbo,
            unit_area: true,
            mass: MassName::MixedVoronoi,
            max_cotangent: LboOptions::default().max_cotangent,
            non_manifold: NonManifoldName::Keep,
            lbo: None,
            klbo: None,
            gl: None,
            wgl: None,
            mflo: None,
            pcdl: None,
            pbmht: None,
            tufted: None,
            curvature: None,
        }
    }
}

/// The operator stage's parameters (canonical form: the `klbo` table only for the KLBO,
/// with its defaults written out).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatorParams {
    pub kind: OperatorKind,
    pub unit_area: bool,
    pub mass: MassName,
    pub max_cotangent: f64,
    pub non_manifold: NonManifoldName,
    /// Present only where it differs from the defaults (so the cache keys of operators
    /// that do not use it are those of before it existed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lbo: Option<LboSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub klbo: Option<KlboSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gl: Option<GlParams>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wgl: Option<WglParams>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mflo: Option<MfloParams>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pcdl: Option<PcdlParams>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pbmht: Option<PbmhtParams>,
    /// The tufted Laplacian's cloud options: present (for `kind = "tufted"`) only where they
    /// differ from the defaults, so the mesh tufted Laplacian's cache keys are unchanged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tufted: Option<TuftedSection>,
    /// The cloud curvature's options: `Some` (written out) for the point-cloud kinds, and
    /// for `tufted` where they differ from the defaults.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curvature: Option<CloudCurvatureParams>,
}

impl Default for OperatorParams {
    fn default() -> Self {
        OperatorParams::from(OperatorSection::default())
    }
}

impl From<OperatorSection> for OperatorParams {
    fn from(s: OperatorSection) -> Self {
        OperatorParams {
            kind: s.kind,
            unit_area: s.unit_area,
            mass: s.mass,
            max_cotangent: s.max_cotangent,
            non_manifold: s.non_manifold,
            lbo: s.lbo.filter(|l| *l != LboSection::default()),
            klbo: (s.kind == OperatorKind::Klbo).then(|| s.klbo.unwrap_or_default()),
            gl: (s.kind == OperatorKind::Gl).then(|| s.gl.unwrap_or_default()),
            wgl: (s.kind == OperatorKind::Wgl).then(|| s.wgl.unwrap_or_default()),
            mflo: (s.kind == OperatorKind::Mflo).then(|| s.mflo.unwrap_or_default()),
            pcdl: (s.kind == OperatorKind::Pcdl).then(|| s.pcdl.unwrap_or_default()),
            pbmht: (s.kind == OperatorKind::Pbmht).then(|| s.pbmht.unwrap_or_default()),
            tufted: s
                .tufted
                .filter(|t| s.kind == OperatorKind::Tufted && *t != TuftedSection::default()),
            curvature: if s.kind.on_points() {
                Some(s.curvature.unwrap_or_default())
            } else if s.kind == OperatorKind::Tufted {
                s.curvature
                    .filter(|c| *c != CloudCurvatureParams::default())
            } else {
                None
            },
        }
    }
}

impl<'de> Deserialize<'de> for OperatorParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        OperatorSection::deserialize(d).map(OperatorParams::from)
    }
}

impl OperatorParams {
    /// A point-cloud operator of `kind` with `neighbours` neighbours and every other
    /// option at its default: what `kind = "<kind>"` with `<kind> = { neighbours = N }`
    /// reads in an experiment file.
    pub fn cloud(kind: OperatorKind, neighbours: usize) -> Result<Self, serde_json::Error> {
        let mut section = serde_json::json!({ "kind": kind.name() });
        if kind.on_points() {
            section[kind.name()] = serde_json::json!({ "neighbours": neighbours });
        }
        serde_json::from_value(section)
    }

    fn non_manifold_policy(&self) -> NonManifoldPolicy {
        match self.non_manifold {
            NonManifoldName::Keep => NonManifoldPolicy::Keep,
            NonManifoldName::Refuse => NonManifoldPolicy::Refuse,
        }
    }

    /// The mesh a mesh operator is built on (cleaned, oriented outward, scaled to unit
    /// area if asked): also the one the report's viewer shows.
    pub fn operator_mesh(&self, mesh: &Mesh) -> Result<Mesh, OperatorMeshError> {
        mesh_check::operator_mesh(mesh, self.non_manifold_policy(), self.unit_area)
    }

    fn lbo_options(&self) -> LboOptions {
        LboOptions {
            mass: match self.mass {
                MassName::MixedVoronoi => MassKind::MixedVoronoi,
                MassName::Barycentric => MassKind::Barycentric,
            },
            max_cotangent: self.max_cotangent,
            non_manifold: self.non_manifold_policy(),
            intrinsic_delaunay: self.lbo.as_ref().is_some_and(|l| l.intrinsic_delaunay),
            mollify_factor: self
                .lbo
                .as_ref()
                .map_or(LboOptions::default().mollify_factor, |l| l.mollify_factor),
        }
    }
}

/// A shape's operator and the per-vertex fields the descriptors and encodings read.
#[derive(Debug, Clone)]
pub struct OperatorValue {
    pub operator: LaplaceOperator,
    /// Vertex areas A (the LBO's mass; for the KLBO, M = A·C).
    pub area: Vec<f64>,
    /// Maximum principal curvature k₁ per vertex (outward normals): for meshes by
    /// Rusinkiewicz's estimator, for the point-cloud operators by the local quadric
    /// fit of [`cloud_curvatures_oriented`] over the operator's k neighbours.
    pub k1: Vec<f64>,
}

impl OperatorParams {
    /// The tufted Laplacian's options on point clouds.
    pub fn tufted_cloud_params(&self) -> TuftedCloudParams {
        let t = self.tufted.clone().unwrap_or_default();
        TuftedCloudParams {
            n_neighbors: t.n_neighbors,
            mollify_factor: self.lbo_options().mollify_factor,
            normal: t.normal,
        }
    }

    /// k of a point-cloud operator's neighbourhoods (None for the mesh operators; for
    /// `tufted`, its cloud variant's `n_neighbors`).
    pub fn cloud_neighbours(&self) -> Option<usize> {
        match self.kind {
            OperatorKind::Gl => Some(self.gl.clone().unwrap_or_default().neighbours),
            OperatorKind::Wgl => Some(self.wgl.clone().unwrap_or_default().neighbours),
            OperatorKind::Mflo => Some(self.mflo.clone().unwrap_or_default().neighbours),
            OperatorKind::Pcdl => Some(self.pcdl.clone().unwrap_or_default().neighbours),
            OperatorKind::Pbmht => Some(self.pbmht.clone().unwrap_or_default().neighbours),
            OperatorKind::Tufted => Some(self.tufted_cloud_params().n_neighbors),
            OperatorKind::Lbo | OperatorKind::Klbo => None,
        }
    }
}

/// The point-cloud operator `p.kind` (GL, WGL, MFLO, PCDLaplace, PB-MHT) on `points`
/// with `p`'s options, without k₁; any other kind is an internal error.
pub fn cloud_laplacian(
    points: &[[f64; 3]],
    p: &OperatorParams,
) -> Result<LaplaceOperator, RetrievalError> {
    let operator = match p.kind {
        OperatorKind::Gl => gl(points, &p.gl.clone().unwrap_or_default()),
        OperatorKind::Wgl => wgl(points, &p.wgl.clone().unwrap_or_default()),
        OperatorKind::Mflo => mflo(points, &p.mflo.clone().unwrap_or_default()),
        OperatorKind::Pcdl => pcdl(points, &p.pcdl.clone().unwrap_or_default()),
        OperatorKind::Pbmht => pbmht(points, &p.pbmht.clone().unwrap_or_default()),
        k => {
            let what = format!("{k:?} is not a point-cloud operator");
            return Err(RetrievalError::Internal(what));
        }
    }?;
    Ok(operator)
}

/// Build a point-cloud operator on `points` (pure), with k₁ from the cloud's local
/// quadric fit (same k as the operator). `area` is the operator's mass (1 for GL,
/// WGL, MFLO; the local areas for PCDLaplace, PB-MHT and the tufted Laplacian).
pub fn build_on_points(
    points: &[[f64; 3]],
    p: &OperatorParams,
) -> Result<OperatorValue, RetrievalError> {
    if p.kind == OperatorKind::Tufted {
        return build_tufted_on_points(points, p);
    }
    let operator = cloud_laplacian(points, p)?;
    let area = operator.mass.clone();
    let neighbours = p.cloud_neighbours().ok_or_else(|| {
        RetrievalError::Internal(format!("{:?} has no neighbourhood size", p.kind))
    })?;
    let curvature = p.curvature.clone().unwrap_or_default();
    let k1 =
        cloud_curvatures_oriented(points, neighbours, curvature.orientation, curvature.outward)
            .map_err(RetrievalError::CloudCurvature)?
            .k1;
    Ok(OperatorValue { operator, area, k1 })
}

/// The tufted Laplacian of a point cloud, with k₁ from the local quadric fit over the
/// distinct positions (`n_neighbors` of them, fewer on a small cloud; coincident points
/// share their position's k₁).
fn build_tufted_on_points(
    points: &[[f64; 3]],
    p: &OperatorParams,
) -> Result<OperatorValue, RetrievalError> {
    let params = p.tufted_cloud_params();
    let (operator, _) = tufted_cloud(points, &params)?;
    let merged = merge_coincident(points);
    let k = params
        .n_neighbors
        .min(merged.distinct.len().saturating_sub(1));
    let curvature = p.curvature.clone().unwrap_or_default();
    let k1_distinct = cloud_curvatures_oriented(
        &merged.distinct,
        k,
        curvature.orientation,
        curvature.outward,
    )
    .map_err(RetrievalError::CloudCurvature)?
    .k1;
    let k1 = merged.of_point.iter().map(|&u| k1_distinct[u]).collect();
    let area = operator.mass.clone();
    Ok(OperatorValue { operator, area, k1 })
}

/// Build the operator of one mesh (pure).
pub fn build(mesh: &Mesh, p: &OperatorParams) -> Result<OperatorValue, RetrievalError> {
    let lbo_opts = p.lbo_options();
    let mesh = p.operator_mesh(mesh)?;
    let k1 = curvatures(&mesh).map_err(RetrievalError::Curvature)?.k1;
    let (operator, area) = match p.kind {
        OperatorKind::Lbo => {
            let (op, report) = lbo(&mesh, &lbo_opts)?;
            if report.vertices != mesh.vertices.len() {
                return Err(RetrievalError::Internal(format!(
                    "the LBO dropped {} vertices of a cleaned mesh",
                    mesh.vertices.len() - report.vertices
                )));
            }
            let area = op.mass.clone();
            (op, area)
        }
        OperatorKind::Tufted => {
            let (op, _) = tufted(&mesh, &lbo_opts)?;
            if op.mass.len() != mesh.vertices.len() {
                return Err(RetrievalError::Internal(format!(
                    "the tufted Laplacian dropped {} vertices of a cleaned mesh",
                    mesh.vertices.len() - op.mass.len()
                )));
            }
            let area = op.mass.clone();
            (op, area)
        }
        OperatorKind::Klbo => {
            let ks = p.klbo.clone().unwrap_or_default();
            let k = klbo(
                &mesh,
                &KlboOptions {
                    epsilon: ks.epsilon,
                    normalize: ks.normalize,
                    orient: true,
                    min_weight: ks.min_weight,
                    lbo: lbo_opts,
                },
            )?;
            (k.operator, k.area_mass)
        }
        OperatorKind::Gl
        | OperatorKind::Wgl
        | OperatorKind::Mflo
        | OperatorKind::Pcdl
        | OperatorKind::Pbmht => {
            return build_on_points(&mesh.vertices, p);
        }
    };
    if k1.len() != operator.mass.len() {
        return Err(RetrievalError::Internal(format!(
            "{} curvature values for an operator of {} rows",
            k1.len(),
            operator.mass.len()
        )));
    }
    Ok(OperatorValue { operator, area, k1 })
}

pub struct Operator;

impl Stage for Operator {
    const NAME: &'static str = "operator";
    /// 2: a triangle with a cotangent beyond `max_cotangent` has its three cotangents
    /// scaled together (PSD) instead of each clamped (indefinite W on slivers).
    /// 3: the tufted cover glues the faces around an edge as geometry-central does (can
    /// change the tufted Laplacian where three or more faces share an edge).
    /// 4: the point clouds' k₁ comes from faer's LU solve of the 2-jet normal equations
    /// (the last bits of k₁ differ from the hand elimination's).
    const ALGORITHM_VERSION: u32 = 4;
    const SCOPE: Scope = Scope::Item;
    const INPUTS: &'static [&'static str] = &["load"];
    type Params = OperatorParams;
    type Output = OperatorValue;

    fn check(p: &OperatorParams) -> Result<(), ParamError> {
        if !(p.max_cotangent.is_finite() && p.max_cotangent > 0.0) {
            return Err(ParamError::new("max_cotangent", "a finite number > 0"));
        }
        if let Some(l) = &p.lbo
            && !(l.mollify_factor.is_finite() && l.mollify_factor >= 0.0)
        {
            return Err(ParamError::new(
                "lbo.mollify_factor",
                "a finite number >= 0",
            ));
        }
        if let Some(k) = &p.klbo
            && !(k.epsilon.is_finite() && k.epsilon > 0.0)
        {
            return Err(ParamError::new("klbo.epsilon", "a finite number > 0"));
        }
        if let Some(k) = &p.klbo
            && !(k.min_weight.is_finite() && (0.0..1.0).contains(&k.min_weight))
        {
            return Err(ParamError::new("klbo.min_weight", "a number in [0, 1)"));
        }
        if p.kind == OperatorKind::Tufted && p.tufted_cloud_params().n_neighbors < 2 {
            return Err(ParamError::new("tufted.n_neighbors", "an integer >= 2"));
        }
        if p.cloud_neighbours() == Some(0) {
            let key = match p.kind {
                OperatorKind::Gl => "gl.neighbours",
                OperatorKind::Wgl => "wgl.neighbours",
                OperatorKind::Mflo => "mflo.neighbours",
                OperatorKind::Pcdl => "pcdl.neighbours",
                _ => "pbmht.neighbours",
            };
            return Err(ParamError::new(key, "an integer >= 1"));
        }
        let bad_t = |t: Option<f64>| t.is_some_and(|t| !(t.is_finite() && t > 0.0));
        if p.pcdl.as_ref().is_some_and(|q| bad_t(q.t)) {
            return Err(ParamError::new("pcdl.t", "a finite number > 0"));
        }
        if p.pbmht.as_ref().is_some_and(|q| bad_t(q.t)) {
            return Err(ParamError::new("pbmht.t", "a finite number > 0"));
        }
        Ok(())
    }

    fn compute(p: &OperatorParams, ctx: &Ctx<'_>) -> Result<OperatorValue, StageError> {
        let built = match ctx.one::<Shape>(0)? {
            Shape::Mesh(m) if p.kind.on_points() => build_on_points(&m.vertices, p),
            Shape::Mesh(m) => build(m, p),
            Shape::Cloud(c) if p.kind.accepts_clouds() => build_on_points(&c.points, p),
            Shape::Cloud(c) => Err(RetrievalError::MeshOperatorOnCloud {
                points: c.points.len(),
                kind: format!("{:?}", p.kind),
            }),
        };
        Ok(built?)
    }

    fn encode(v: &OperatorValue) -> Result<Vec<u8>, CodecError> {
        let mut w = Writer::default();
        write_sparse(&mut w, &v.operator.stiffness);
        w.f64s(&v.operator.mass).f64s(&v.area).f64s(&v.k1);
        Ok(w.finish())
    }

    fn decode(b: &[u8]) -> Result<OperatorValue, CodecError> {
        let mut r = Reader::new(b);
        let stiffness = read_sparse(&mut r)?;
        let mass = r.f64s()?;
        let area = r.f64s()?;
        let k1 = r.f64s()?;
        r.end()?;
        if mass.len() != stiffness.nrows() || area.len() != mass.len() {
            return Err(CodecError::Invalid(
                "operator value with inconsistent lengths".into(),
            ));
        }
        // Point-cloud entries written before the cloud curvature existed have no k₁:
        // refuse them so the engine recomputes them (same key, now with k₁).
        if k1.len() != mass.len() {
            return Err(CodecError::Invalid(format!(
                "operator value with {} curvature values for {} rows (an entry from before point-cloud curvature)",
                k1.len(),
                mass.len()
            )));
        }
        Ok(OperatorValue {
            operator: LaplaceOperator { stiffness, mass },
            area,
            k1,
        })
    }
}
