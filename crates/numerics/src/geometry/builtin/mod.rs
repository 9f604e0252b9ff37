//! A deterministic generator of articulated "creatures": a dataset for non-rigid
//! retrieval that needs no download (see `docs/builtin-dataset.md`).
//!
//! Each class is a skeleton (a tree of joints with radii, [`skeleton`]); an instance
//! perturbs the class's proportions (seeded); a pose rotates the joints (shared by the
//! instances of a class, plus a small per-instance perturbation), which moves the bones
//! rigidly, so the poses of one instance are near-isometric. The surface is the zero set
//! of a smooth union of tapered capsules along the posed bones ([`implicit`]),
//! polygonised by marching tetrahedra ([`polygonise`]) into a closed, outward-oriented
//! 2-manifold, then improved by edge collapses, Delaunay flips and tangential relaxation
//! ([`remesh`]). Every shape is checked to be closed, oriented and of genus 0.
//!
//! Pure: no I/O; the output depends only on the parameters (not on thread count).

pub(crate) mod implicit;
pub(crate) mod polygonise;
pub(crate) mod remesh;
pub(crate) mod skeleton;

use crate::geometry::mesh_check::{self, MeshError};
use crate::rng::Rng;
use crate::shape::Mesh;
use crate::shape::classes::{Class, ClassFile};
use crate::shape::poses::Poses;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Version of the generator: bumped whenever a change alters any generated mesh, so a
/// cache keyed on it and on the parameters stays valid. 3: wider biped shoulders and
/// the grid-placement retry.
pub const ALGORITHM_VERSION: u32 = 4;

/// Names of the built-in datasets, for [`BuiltinParams::by_name`]: `creatures` (the
/// default set) and `creatures-small` ([`BuiltinParams::small`]).
pub const DATASET_NAMES: &[&str] = &["creatures", "creatures-small"];

/// The creature classes. Names (kebab-case) are the class labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Creature {
    /// Four long legs, neck and head, tail.
    Quadruped,
    /// The same skeleton as `quadruped` with legs 0.75 times as long.
    QuadrupedShort,
    /// Upright: two legs, two arms, head.
    Biped,
    /// Eight legs around a cephalothorax, and an abdomen (not in the default set: some
    /// poses make a rear leg touch the abdomen, which the genus check rejects).
    Spider,
    /// Palm, four fingers of three phalanges and a thumb, forearm stub.
    Hand,
    /// A tapered tube of twelve segments.
    Snake,
    /// A round body on three legs, with a stalk.
    Tripod,
}

impl Creature {
    /// Every class, in a fixed order.
    pub const ALL: [Creature; 7] = [
        Creature::Quadruped,
        Creature::QuadrupedShort,
        Creature::Biped,
        Creature::Spider,
        Creature::Hand,
        Creature::Snake,
        Creature::Tripod,
    ];

    /// The class label.
    pub fn name(self) -> &'static str {
        match self {
            Creature::Quadruped => "quadruped",
            Creature::QuadrupedShort => "quadruped-short",
            Creature::Biped => "biped",
            Creature::Spider => "spider",
            Creature::Hand => "hand",
            Creature::Snake => "snake",
            Creature::Tripod => "tripod",
        }
    }

    /// A stable number used to derive random streams, independent of the order of the
    /// class list.
    fn stream_id(self) -> u64 {
        match self {
            Creature::Quadruped => 1,
            Creature::QuadrupedShort => 2,
            Creature::Biped => 3,
            Creature::Spider => 4,
            Creature::Hand => 5,
            Creature::Snake => 6,
            Creature::Tripod => 7,
        }
    }
}

/// Parameters of the built-in dataset. `Default` is the quickstart set (not from the
/// thesis: the thesis uses downloaded benchmarks; this set is this crate's own).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuiltinParams {
    /// The classes, in output order (no repeats).
    pub classes: Vec<Creature>,
    /// Instances (proportion variants) per class.
    pub instances_per_class: usize,
    /// Poses per instance; pose 0 is the rest pose.
    pub poses_per_instance: usize,
    /// Grid cells per unit length for polygonisation (a creature's body is about one
    /// unit long); the vertex count grows with its square.
    pub resolution: usize,
    /// Multiplier of every bone radius.
    pub thickness: f64,
    /// Blend radius of the smooth union, relative to the radius of each bone.
    pub blend: f64,
    /// Edges shorter than this many grid cells are collapsed after polygonisation
    /// (larger: fewer, larger triangles).
    pub min_edge: f64,
    /// Iterations of flips + tangential relaxation after polygonisation.
    pub smoothing_iterations: usize,
    /// Proportion draws tried per instance until its rest pose is clear (≥ 1).
    pub instance_attempts: usize,
    /// Seed of every random choice (proportions and poses).
    pub seed: u64,
}

impl Default for BuiltinParams {
    fn default() -> Self {
        BuiltinParams {
            classes: vec![
                Creature::Quadruped,
                Creature::QuadrupedShort,
                Creature::Biped,
                Creature::Hand,
                Creature::Snake,
                Creature::Tripod,
            ],
            instances_per_class: 4,
            poses_per_instance: 2,
            resolution: 24,
            thickness: 1.0,
            blend: 0.4,
            min_edge: 0.3,
            smoothing_iterations: 6,
            instance_attempts: 32,
            seed: 1,
        }
    }
}

impl BuiltinParams {
    /// The small set for fast tests: 12 shapes of several hundred vertices in 3 classes
    /// (thick limbs, so they stay resolved on the coarse grid; the long-legged quadruped
    /// is left out because its thick legs can touch at this thickness).
    pub fn small() -> Self {
        BuiltinParams {
            classes: vec![Creature::QuadrupedShort, Creature::Biped, Creature::Tripod],
            instances_per_class: 2,
            poses_per_instance: 2,
            resolution: 10,
            thickness: 1.7,
            min_edge: 0.7,
            ..BuiltinParams::default()
        }
    }

    /// The parameters of a named built-in dataset (see [`DATASET_NAMES`]).
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "creatures" => Some(BuiltinParams::default()),
            "creatures-small" => Some(BuiltinParams::small()),
            _ => None,
        }
    }

    /// Checks every parameter; the error names the key.
    pub fn validate(&self) -> Result<(), BuiltinError> {
        let bad =
            |key: &'static str, message: String| Err(BuiltinError::InvalidParam { key, message });
        if self.classes.is_empty() {
            return bad("classes", "at least one class is required".into());
        }
        if !(1..=256).contains(&self.instance_attempts) {
            return bad(
                "instance_attempts",
                format!("expected 1..=256, got {}", self.instance_attempts),
            );
        }
        for (i, c) in self.classes.iter().enumerate() {
            if self.classes[..i].contains(c) {
                return bad("classes", format!("class `{}` is listed twice", c.name()));
            }
        }
        if self.instances_per_class == 0 || self.instances_per_class > 1000 {
            return bad(
                "instances_per_class",
                format!("must be in 1..=1000, got {}", self.instances_per_class),
            );
        }
        if self.poses_per_instance == 0 || self.poses_per_instance > 1000 {
            return bad(
                "poses_per_instance",
                format!("must be in 1..=1000, got {}", self.poses_per_instance),
            );
        }
        if !(4..=200).contains(&self.resolution) {
            return bad(
                "resolution",
                format!(
                    "must be in 4..=200 grid cells per unit, got {}",
                    self.resolution
                ),
            );
        }
        if !(self.thickness.is_finite() && (0.5..=3.0).contains(&self.thickness)) {
            return bad(
                "thickness",
                format!("must be in [0.5, 3], got {}", self.thickness),
            );
        }
        if !(self.blend.is_finite() && (0.0..=1.0).contains(&self.blend)) {
            return bad("blend", format!("must be in [0, 1], got {}", self.blend));
        }
        if !(self.min_edge.is_finite() && (0.0..=1.0).contains(&self.min_edge)) {
            return bad(
                "min_edge",
                format!("must be in [0, 1] grid cells, got {}", self.min_edge),
            );
        }
        if self.smoothing_iterations > 100 {
            return bad(
                "smoothing_iterations",
                format!("must be at most 100, got {}", self.smoothing_iterations),
            );
        }
        Ok(())
    }

    /// Number of shapes: classes × instances × poses.
    pub fn len(&self) -> usize {
        self.classes.len() * self.instances_per_class * self.poses_per_instance
    }

    /// Whether the set is empty (never, for valid parameters).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What identifies one shape of the set, without its geometry. Shapes are ordered
/// class-major, then instance, then pose.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ShapeLabel {
    /// Position in the set: the model id in the class file, the row of a dissimilarity
    /// matrix, and the file [`off_file_name`] written by `shapeprint dataset builtin`.
    pub index: usize,
    /// `<class>-i<instance>-<pose>`, e.g. `biped-i1-pose2`.
    pub name: String,
    /// The class label (a [`Creature::name`]).
    pub class: String,
    /// Index of the class in [`BuiltinParams::classes`].
    pub class_index: usize,
    /// Instance (proportion variant) within the class, from 0.
    pub instance: usize,
    /// Pose index within the instance, from 0 (the rest pose).
    pub pose_index: usize,
    /// The pose label: `rest` for pose 0, else `pose<k>` (pose k of every instance of a
    /// class uses the same joint angles up to a small per-instance perturbation).
    pub pose: String,
}

/// One generated shape: its label and its closed, outward-oriented genus-0 mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltinShape {
    pub label: ShapeLabel,
    pub mesh: Mesh,
}

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum BuiltinError {
    #[error("builtin dataset parameter `{key}`: {message}")]
    InvalidParam { key: &'static str, message: String },
    #[error("builtin shape index {index} is out of range (the dataset has {count} shapes)")]
    IndexOutOfRange { index: usize, count: usize },
    #[error("builtin shape {name}: {detail} (try another resolution, thickness or seed)")]
    Topology { name: String, detail: String },
    #[error(
        "builtin shape {name}: {defect} (grid phase {phase}) (try another resolution, thickness or seed)"
    )]
    Polygonisation {
        name: String,
        /// The first grid placement tried that failed (every placement failed).
        phase: usize,
        defect: TopologyDefect,
    },
}

/// Why a polygonised creature is not a closed genus-0 surface with outward normals.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopologyDefect {
    #[error(transparent)]
    Mesh(#[from] MeshError),
    #[error(
        "not a clean closed manifold ({boundary_edges} boundary edges, {non_manifold_edges} \
         non-manifold edges, {non_manifold_vertices} non-manifold vertices, \
         {inconsistent_edges} inconsistently oriented edges, {degenerate_faces} degenerate \
         faces, {unreferenced_vertices} unreferenced vertices)"
    )]
    NotCleanManifold {
        boundary_edges: usize,
        non_manifold_edges: usize,
        non_manifold_vertices: usize,
        inconsistent_edges: usize,
        degenerate_faces: usize,
        unreferenced_vertices: usize,
    },
    #[error("{components} connected components")]
    Components { components: usize },
    #[error("Euler characteristic {chi}, not 2 (genus {})", (2 - .chi) / 2)]
    EulerCharacteristic { chi: i64 },
    #[error("signed volume {signed_volume} is not positive (normals point inward)")]
    InwardNormals { signed_volume: f64 },
}

/// Bit layout of the random stream index: class id (8 bits), pose attempt (8 bits),
/// instance (24 bits), pose (24 bits).
fn stream_index(kind: Creature, attempt: u64, instance: u64, pose: u64) -> u64 {
    (kind.stream_id() << 56)
        | ((attempt & 0xFF) << 48)
        | ((instance & 0xFF_FFFF) << 24)
        | (pose & 0xFF_FFFF)
}
const ALL_POSES: u64 = 0xFF_FFFF;
const ALL_INSTANCES: u64 = 0xFF_FFFF;

/// Per-instance perturbation of the joint angles (radians), not from the thesis.
const POSE_JITTER: f64 = 0.05;

/// Poses drawn for one class pose before giving up (each draw is checked for clearance
/// on every instance of the class).
const MAX_POSE_ATTEMPTS: u64 = 64;

/// Clearance required between bones that share no joint, in grid cells (on top of the
/// blend's reach): a tetrahedron's longest edge is √3 cells, so closer surfaces could
/// merge in the piecewise-linear polygonisation.
const CLEARANCE_CELLS: f64 = 1.75;

/// Longest slot (in grid cells along a bone) narrower than the clearance allowed where
/// two bones part from a joint region (see `skeleton::worst_contact`).
const SLOT_CELLS: f64 = 3.0;

/// Generates every shape (in parallel over shapes; the result does not depend on the
/// number of threads).
pub fn generate(params: &BuiltinParams) -> Result<Vec<BuiltinShape>, BuiltinError> {
    params.validate()?;
    (0..params.len())
        .into_par_iter()
        .map(|i| generate_one(params, i))
        .collect()
}

/// The skeleton of one instance of a class: the first proportion draw (attempt 0, 1,
/// ...) whose rest pose is clear of self-contact (the last draw if none is, which the
/// rest-pose check then reports).
fn instance_skeleton(
    params: &BuiltinParams,
    kind: Creature,
    instance: usize,
) -> skeleton::Skeleton {
    let draw = |attempt: u64| {
        let mut rng = Rng::stream(
            params.seed,
            stream_index(kind, attempt, instance as u64, ALL_POSES),
        );
        skeleton::build(kind, &mut rng, params.thickness)
    };
    let mut skel = draw(0);
    for attempt in 1..params.instance_attempts.clamp(1, 256) as u64 {
        let bones = skeleton::pose_bones(&skel, &skeleton::rest_pose(&skel));
        if contact(params, &skel, &bones).is_none() {
            break;
        }
        skel = draw(attempt);
    }
    skel
}

/// The clearance margin between two bones, `later` being the one folded into the field
/// after the other: the smooth union lowers the field by up to k/4 where two distances
/// are within k of each other (k of the bone being folded in), which joins two surfaces
/// closer than k/2; the grid adds [`CLEARANCE_CELLS`] cells.
fn clearance_margin(params: &BuiltinParams, later: &skeleton::Bone) -> f64 {
    let k = params.blend * later.ra.min(later.rb);
    0.5 * k + CLEARANCE_CELLS / params.resolution as f64
}

/// Clearance test of a posed skeleton at these parameters.
fn contact(
    params: &BuiltinParams,
    skel: &skeleton::Skeleton,
    bones: &[skeleton::Bone],
) -> Option<skeleton::Contact> {
    skeleton::worst_contact(
        skel,
        bones,
        |_, later| clearance_margin(params, later),
        SLOT_CELLS / params.resolution as f64,
    )
}

/// The joint angles of pose `pose` of `instance`: the rest pose, or the first class
/// pose drawn (attempt 0, 1, ...) that keeps every instance of the class clear of
/// self-contact.
fn pose_angles(
    params: &BuiltinParams,
    kind: Creature,
    instance: usize,
    pose: usize,
    name: &str,
) -> Result<skeleton::Angles, BuiltinError> {
    if pose == 0 {
        let skel = instance_skeleton(params, kind, instance);
        let angles = skeleton::rest_pose(&skel);
        let bones = skeleton::pose_bones(&skel, &angles);
        if let Some(c) = contact(params, &skel, &bones) {
            return Err(BuiltinError::Topology {
                name: name.to_string(),
                detail: format!(
                    "rest pose: bones {} and {} come within {:.4} of each other",
                    c.a, c.b, c.gap
                ),
            });
        }
        return Ok(angles);
    }
    let skeletons: Vec<skeleton::Skeleton> = (0..params.instances_per_class)
        .map(|i| instance_skeleton(params, kind, i))
        .collect();
    let p = pose as u64;
    let mut last = None;
    for attempt in 0..MAX_POSE_ATTEMPTS {
        let mut mine = None;
        let mut clear = true;
        for (i, skel) in skeletons.iter().enumerate() {
            let mut class_rng =
                Rng::stream(params.seed, stream_index(kind, attempt, ALL_INSTANCES, p));
            let mut jitter_rng = Rng::stream(params.seed, stream_index(kind, 0, i as u64, p));
            let angles =
                skeleton::sample_pose(kind, skel, &mut class_rng, &mut jitter_rng, POSE_JITTER);
            let bones = skeleton::pose_bones(skel, &angles);
            if let Some(c) = contact(params, skel, &bones) {
                last = Some((i, c));
                clear = false;
                break;
            }
            if i == instance {
                mine = Some(angles);
            }
        }
        if let (true, Some(a)) = (clear, mine) {
            return Ok(a);
        }
    }
    let detail = match last {
        Some((i, c)) => format!(
            "no clear pose in {MAX_POSE_ATTEMPTS} draws (last: instance {i}, bones {} and {} within {:.4})",
            c.a, c.b, c.gap
        ),
        None => format!("no clear pose in {MAX_POSE_ATTEMPTS} draws"),
    };
    Err(BuiltinError::Topology {
        name: name.to_string(),
        detail,
    })
}

/// The label of shape `index` (cheap: no geometry is generated).
pub fn label(params: &BuiltinParams, index: usize) -> Result<ShapeLabel, BuiltinError> {
    params.validate()?;
    let count = params.len();
    if index >= count {
        return Err(BuiltinError::IndexOutOfRange { index, count });
    }
    let pose_index = index % params.poses_per_instance;
    let instance = (index / params.poses_per_instance) % params.instances_per_class;
    let class_index = index / (params.poses_per_instance * params.instances_per_class);
    let class = params.classes[class_index].name().to_string();
    let pose = if pose_index == 0 {
        "rest".to_string()
    } else {
        format!("pose{pose_index}")
    };
    Ok(ShapeLabel {
        index,
        name: format!("{class}-i{instance}-{pose}"),
        class,
        class_index,
        instance,
        pose_index,
        pose,
    })
}

/// The labels of every shape, in order (cheap: no geometry is generated).
pub fn labels(params: &BuiltinParams) -> Result<Vec<ShapeLabel>, BuiltinError> {
    (0..params.len()).map(|i| label(params, i)).collect()
}

/// Generates shape `index` (class-major, then instance, then pose) on its own; the
/// same mesh as `generate(params)[index]`.
pub fn generate_one(params: &BuiltinParams, index: usize) -> Result<BuiltinShape, BuiltinError> {
    let label = label(params, index)?;
    let kind = params.classes[label.class_index];
    let angles = pose_angles(params, kind, label.instance, label.pose_index, &label.name)?;
    let skel = instance_skeleton(params, kind, label.instance);
    let bones = skeleton::pose_bones(&skel, &angles);
    let field = implicit::Field::new(bones, params.blend);
    let mesh = polygonise_checked(&field, params).map_err(|(phase, defect)| {
        BuiltinError::Polygonisation {
            name: label.name.clone(),
            phase,
            defect,
        }
    })?;
    Ok(BuiltinShape { label, mesh })
}

/// Grid placements tried by [`polygonise_checked`].
const GRID_PHASES: usize = 4;

/// Smallest triangle angle (degrees) below which another grid placement is tried.
const MIN_ANGLE_DEG: f64 = 3.0;

/// Polygonises on the grid placed at phase 0, 1, ... (shifted by a quarter cell per
/// phase along every axis) until the mesh passes [`check_closed_genus_zero`] and its
/// smallest angle is at least [`MIN_ANGLE_DEG`]. A narrow crease can alias into a
/// handle on one placement of the grid (rare: about 1 shape in 500) or leave a sliver
/// the clean-up cannot remove; another placement does not. Returns the first mesh that
/// passes both, else the first that passes the topology check, else the first error and
/// its grid phase.
fn polygonise_checked(
    field: &implicit::Field,
    params: &BuiltinParams,
) -> Result<Mesh, (usize, TopologyDefect)> {
    let mut first_ok: Option<Mesh> = None;
    let mut first_err: Option<(usize, TopologyDefect)> = None;
    for phase in 0..GRID_PHASES {
        let mesh = polygonise_field(field, params, phase as f64 / GRID_PHASES as f64);
        match check_closed_genus_zero(&mesh) {
            Ok(()) if smallest_angle_deg(&mesh) >= MIN_ANGLE_DEG => return Ok(mesh),
            Ok(()) => {
                first_ok.get_or_insert(mesh);
            }
            Err(e) => {
                first_err.get_or_insert((phase, e));
            }
        }
    }
    match (first_ok, first_err) {
        (Some(mesh), _) => Ok(mesh),
        (None, Some(e)) => Err(e),
        (None, None) => unreachable!("GRID_PHASES > 0: some placement is tried"),
    }
}

/// Smallest interior angle of any triangle, in degrees.
fn smallest_angle_deg(m: &Mesh) -> f64 {
    use crate::geometry::vec3::{cross, dot, norm, sub};
    let mut smallest = f64::INFINITY;
    for f in &m.faces {
        for s in 0..3 {
            let a = m.vertices[f[s]];
            let u = sub(m.vertices[f[(s + 1) % 3]], a);
            let v = sub(m.vertices[f[(s + 2) % 3]], a);
            smallest = smallest.min(norm(cross(u, v)).atan2(dot(u, v)).to_degrees());
        }
    }
    smallest
}

/// The PSB class file of the set (model id = [`ShapeLabel::index`], classes in the
/// order of [`BuiltinParams::classes`], parent class `0`).
pub fn class_file(labels: &[ShapeLabel]) -> ClassFile {
    let mut classes: Vec<Class> = Vec::new();
    for l in labels {
        match classes.iter_mut().find(|c| c.name == l.class) {
            Some(c) => c.models.push(l.index as u64),
            None => classes.push(Class {
                name: l.class.clone(),
                parent: "0".to_string(),
                models: vec![l.index as u64],
            }),
        }
    }
    ClassFile {
        classes,
        n_models: labels.len(),
    }
}

/// [`class_file`] as `.cla` text (PSB 1), as [`crate::shape::classes::parse_cla`] reads it.
pub fn cla_text(labels: &[ShapeLabel]) -> String {
    class_file(labels).to_text()
}

/// The pose labels of the set, one per shape in order.
pub fn poses(labels: &[ShapeLabel]) -> Poses {
    Poses::from_labels(&labels.iter().map(|l| l.pose.as_str()).collect::<Vec<_>>())
}

/// [`poses`] as a pose file (one label per line), as
/// [`crate::shape::poses::parse_pose_labels`] reads it.
pub fn poses_text(labels: &[ShapeLabel]) -> String {
    labels.iter().map(|l| format!("{}\n", l.pose)).collect()
}

/// The file name of shape `index` in a folder of `count` shapes: the index, zero-padded
/// so that sorting the names sorts the shapes (`07.off` of 48, `0007.off` of 1200).
pub fn off_file_name(index: usize, count: usize) -> String {
    let width = count.saturating_sub(1).max(1).to_string().len();
    format!("{index:0width$}.off")
}

/// The shape names, one per line in order.
pub fn names_text(labels: &[ShapeLabel]) -> String {
    labels.iter().map(|l| format!("{}\n", l.name)).collect()
}

/// Marching tetrahedra on a grid of `resolution` cells per unit, then remeshing.
/// `phase` in [0, 1) shifts the grid by that fraction of a cell along every axis.
fn polygonise_field(field: &implicit::Field, params: &BuiltinParams, phase: f64) -> Mesh {
    let h = 1.0 / params.resolution as f64;
    let (lo, hi) = field.bounds();
    let pad = 2.0 * h;
    let shift = phase * h;
    let origin = [
        lo[0] - pad - shift,
        lo[1] - pad - shift,
        lo[2] - pad - shift,
    ];
    let n = [0, 1, 2].map(|i| ((hi[i] - lo[i] + 2.0 * pad + shift) / h).ceil() as usize + 1);
    let grid = polygonise::Grid::sample(origin, h, n, |p| field.eval(p));
    let raw = polygonise::marching_tetrahedra(&grid);
    let eps = 1e-3 * h;
    let mut r = remesh::Remesher::new(raw, field, eps);
    r.collapse_short(params.min_edge * h, 4);
    for _ in 0..params.smoothing_iterations {
        r.flip_pass();
        r.smooth_pass(0.5);
    }
    for _ in 0..3 {
        r.collapse_slivers(8f64.to_radians());
        r.flip_pass();
    }
    r.finish()
}

/// Closed, consistently oriented 2-manifold (edges and vertices) without degenerate
/// faces, connected, of Euler characteristic 2 (genus 0), with positive signed volume
/// (normals outward): the checks of [`mesh_check::check`].
fn check_closed_genus_zero(m: &Mesh) -> Result<(), TopologyDefect> {
    let r = mesh_check::check(m)?;
    if !r.is_clean_closed_manifold() {
        return Err(TopologyDefect::NotCleanManifold {
            boundary_edges: r.boundary_edges,
            non_manifold_edges: r.non_manifold_edges.len(),
            non_manifold_vertices: r.non_manifold_vertices.len(),
            inconsistent_edges: r.inconsistent_orientation_edges,
            degenerate_faces: r.repeated_index_faces.len()
                + r.zero_area_faces.len()
                + r.duplicate_faces.len(),
            unreferenced_vertices: r.unreferenced_vertices.len(),
        });
    }
    if r.components != 1 {
        return Err(TopologyDefect::Components {
            components: r.components,
        });
    }
    // Closed 2-manifold: every edge in exactly two faces, so E = 3F/2.
    let chi = r.n_vertices as i64 - (3 * r.n_faces / 2) as i64 + r.n_faces as i64;
    if chi != 2 {
        return Err(TopologyDefect::EulerCharacteristic { chi });
    }
    if r.signed_volume <= 0.0 {
        return Err(TopologyDefect::InwardNormals {
            signed_volume: r.signed_volume,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_names_the_key() {
        let d = BuiltinParams::default;
        let p = BuiltinParams {
            resolution: 1,
            ..d()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("`resolution`"), "{e}");
        let p = BuiltinParams {
            classes: vec![Creature::Snake, Creature::Snake],
            ..d()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("listed twice")
        );
        let p = BuiltinParams {
            thickness: f64::NAN,
            ..d()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("`thickness`")
        );
        let p = BuiltinParams {
            poses_per_instance: 0,
            ..d()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("`poses_per_instance`")
        );
        let p = BuiltinParams {
            min_edge: 1.5,
            ..d()
        };
        assert!(p.validate().unwrap_err().to_string().contains("`min_edge`"));
        assert!(BuiltinParams::default().validate().is_ok());
        assert!(BuiltinParams::small().validate().is_ok());
    }

    #[test]
    fn index_out_of_range_is_an_error() {
        let p = BuiltinParams::small();
        let e = generate_one(&p, 12).unwrap_err();
        assert!(matches!(
            e,
            BuiltinError::IndexOutOfRange {
                index: 12,
                count: 12
            }
        ));
    }

    #[test]
    fn serde_rejects_unknown_keys_and_fills_defaults() {
        let p: BuiltinParams =
            toml::from_str("seed = 7\nclasses = [\"snake\", \"quadruped-short\"]").unwrap();
        assert_eq!(p.seed, 7);
        assert_eq!(p.classes, vec![Creature::Snake, Creature::QuadrupedShort]);
        assert_eq!(p.resolution, BuiltinParams::default().resolution);
        assert!(toml::from_str::<BuiltinParams>("sede = 7").is_err());
        assert!(toml::from_str::<BuiltinParams>("classes = [\"dragon\"]").is_err());
    }

    #[test]
    fn topology_check_rejects_open_and_two_component_meshes() {
        // A tetrahedron (outward) passes; without one face it is open; two copies are
        // two components.
        let tet = Mesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        assert!(check_closed_genus_zero(&tet).is_ok());
        let mut open = tet.clone();
        open.faces.pop();
        assert!(check_closed_genus_zero(&open).is_err());
        let mut two = tet.clone();
        two.vertices
            .extend(tet.vertices.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
        two.faces
            .extend(tet.faces.iter().map(|f| [f[0] + 4, f[1] + 4, f[2] + 4]));
        assert_eq!(
            check_closed_genus_zero(&two),
            Err(TopologyDefect::Components { components: 2 })
        );
        let mut flipped = tet.clone();
        flipped.faces[0] = [0, 1, 2];
        assert!(check_closed_genus_zero(&flipped).is_err());
        let mut inward = tet.clone();
        for f in &mut inward.faces {
            f.swap(1, 2);
        }
        let e = check_closed_genus_zero(&inward).unwrap_err();
        assert!(
            matches!(e, TopologyDefect::InwardNormals { signed_volume } if signed_volume < 0.0),
            "{e:?}"
        );
        assert!(e.to_string().contains("inward"), "{e}");
    }

    #[test]
    fn class_pose_and_name_texts() {
        let p = BuiltinParams {
            classes: vec![Creature::Snake, Creature::Tripod],
            instances_per_class: 1,
            poses_per_instance: 2,
            ..BuiltinParams::default()
        };
        let l = labels(&p).unwrap();
        assert_eq!(
            cla_text(&l),
            "PSB 1\n2 4\n\nsnake 0 2\n0\n1\n\ntripod 0 2\n2\n3\n"
        );
        assert_eq!(poses_text(&l), "rest\npose1\nrest\npose1\n");
        assert_eq!(
            names_text(&l),
            "snake-i0-rest\nsnake-i0-pose1\ntripod-i0-rest\ntripod-i0-pose1\n"
        );
        assert!(matches!(
            label(&p, 4),
            Err(BuiltinError::IndexOutOfRange { index: 4, count: 4 })
        ));
    }

    #[test]
    fn an_unclear_rest_pose_is_an_error_naming_the_shape() {
        // Thick fingers on a coarse grid touch each other at rest (in the first
        // proportion draw; with retries another draw is clear).
        let p = BuiltinParams {
            classes: vec![Creature::Hand],
            thickness: 3.0,
            resolution: 6,
            instance_attempts: 1,
            ..BuiltinParams::default()
        };
        let e = generate_one(&p, 0).unwrap_err().to_string();
        assert!(e.contains("hand-i0-rest") && e.contains("rest pose"), "{e}");
        let e = generate(&p).unwrap_err().to_string();
        assert!(e.contains("builtin shape hand-i"), "{e}");
        let retried = BuiltinParams {
            instance_attempts: 32,
            ..p
        };
        assert!(generate_one(&retried, 0).is_ok());
    }

    #[test]
    fn every_sampled_pose_is_clear_and_moves_the_joints() {
        // The class poses chosen for the default set clear every instance, and differ
        // from the rest pose.
        let p = BuiltinParams::default();
        for &kind in &p.classes {
            for inst in 0..p.instances_per_class {
                let skel = instance_skeleton(&p, kind, inst);
                let rest = skeleton::pose_bones(&skel, &skeleton::rest_pose(&skel));
                for pose in 1..p.poses_per_instance {
                    let a = pose_angles(&p, kind, inst, pose, "x").unwrap();
                    let bones = skeleton::pose_bones(&skel, &a);
                    assert_eq!(contact(&p, &skel, &bones), None);
                    let moved = rest
                        .iter()
                        .zip(&bones)
                        .map(|(r, b)| (0..3).map(|i| (r.b[i] - b.b[i]).abs()).sum::<f64>())
                        .fold(0.0, f64::max);
                    assert!(moved > 0.02, "{kind:?} {inst} {pose}: {moved}");
                }
            }
        }
    }

    #[test]
    fn a_contact_the_clearance_test_rejects_is_a_handle_in_the_mesh() {
        // A trunk and a tail curled back under it (the clearance unit test's skeleton):
        // touching, the polygonised surface has genus 1; curled less, genus 0.
        let params = BuiltinParams::default();
        let node = |parent, rest, radius| skeleton::Node {
            parent,
            rest,
            radius,
            dofs: Vec::new(),
        };
        for (end_z, genus_zero) in [(-0.25, false), (-0.9, true)] {
            let skel = skeleton::Skeleton {
                nodes: vec![
                    node(None, [0.0; 3], 0.2),
                    node(Some(0), [1.5, 0.0, 0.0], 0.2),
                    node(Some(0), [-0.6, 0.0, 0.0], 0.1),
                    node(Some(2), [-0.6, 0.0, -0.6], 0.1),
                    node(Some(3), [0.8, 0.0, end_z], 0.1),
                ],
            };
            let bones = skeleton::pose_bones(&skel, &skeleton::rest_pose(&skel));
            assert_eq!(contact(&params, &skel, &bones).is_none(), genus_zero);
            let mesh = polygonise_field(&implicit::Field::new(bones, params.blend), &params, 0.0);
            let r = check_closed_genus_zero(&mesh);
            if genus_zero {
                assert_eq!(r, Ok(()));
            } else {
                assert_eq!(r, Err(TopologyDefect::EulerCharacteristic { chi: 0 }));
            }
        }
    }

    #[test]
    fn topology_check_rejects_a_torus() {
        // An 8 x 6 quad grid on a torus (R = 2, r = 0.5), outward: genus 1.
        let (n, m) = (8usize, 6usize);
        let mut t = Mesh::default();
        for i in 0..n {
            for j in 0..m {
                let (u, v) = (
                    std::f64::consts::TAU * i as f64 / n as f64,
                    std::f64::consts::TAU * j as f64 / m as f64,
                );
                let rr = 2.0 + 0.5 * v.cos();
                t.vertices.push([rr * u.cos(), rr * u.sin(), 0.5 * v.sin()]);
            }
        }
        let id = |i: usize, j: usize| (i % n) * m + (j % m);
        for i in 0..n {
            for j in 0..m {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                t.faces.push([a, b, c]);
                t.faces.push([a, c, d]);
            }
        }
        let e = check_closed_genus_zero(&t).unwrap_err();
        assert_eq!(e, TopologyDefect::EulerCharacteristic { chi: 0 });
        assert!(
            e.to_string()
                .contains("Euler characteristic 0, not 2 (genus 1)"),
            "{e}"
        );
    }
}
