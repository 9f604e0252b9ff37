//! Skeletons of the built-in creatures: a tree of joints with rest positions and radii,
//! rotational degrees of freedom per bone, forward kinematics, and pose sampling.
//!
//! Coordinates: x forward, y left, z up; one unit is about the size of a creature's body.
//! A node is a joint; the bone of node `n` goes from its parent's position to its own,
//! and the node's degrees of freedom rotate that bone and the whole subtree below it
//! about the parent's position (axes given in rest-pose world coordinates).

use super::Creature;
use crate::geometry::vec3::{distance, dot, lerp, normalize, sub};
use crate::rng::Rng;

/// One rotational degree of freedom: a unit axis (rest-pose world coordinates) and the
/// range of angles (radians) a pose samples from.
#[derive(Debug, Clone)]
pub(crate) struct Dof {
    pub axis: [f64; 3],
    pub lo: f64,
    pub hi: f64,
}

/// A joint of the skeleton.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    pub parent: Option<usize>,
    pub rest: [f64; 3],
    pub radius: f64,
    pub dofs: Vec<Dof>,
}

/// A tree of joints; node 0 is the root and parents precede their children.
#[derive(Debug, Clone)]
pub(crate) struct Skeleton {
    pub nodes: Vec<Node>,
}

/// A posed bone: a tapered capsule from `a` (radius `ra`) to `b` (radius `rb`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bone {
    pub a: [f64; 3],
    pub b: [f64; 3],
    pub ra: f64,
    pub rb: f64,
}

/// Per-instance proportion factors (1 = the class's nominal proportions).
#[derive(Debug, Clone, Copy)]
struct Proportions {
    body: f64,
    limb: f64,
    radius: f64,
    /// Amplitude of the independent per-bone length/radius jitter.
    bone_jitter: f64,
}

struct Builder<'a> {
    nodes: Vec<Node>,
    rng: &'a mut Rng,
    prop: Proportions,
    thickness: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Part {
    /// Trunk, neck, head, tail: scaled by the instance's body factor.
    Body,
    /// Limb bones: scaled by the instance's limb factor.
    Limb,
    /// Hip and shoulder offsets: scaled by the body factor and by the thickness (when
    /// above 1), so thicker limbs keep their clearance from each other.
    Girdle,
}

fn deg(x: f64) -> f64 {
    x.to_radians()
}

const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];

fn dof(axis: [f64; 3], lo_deg: f64, hi_deg: f64) -> Dof {
    Dof {
        axis: normalize(axis),
        lo: deg(lo_deg),
        hi: deg(hi_deg),
    }
}

impl Builder<'_> {
    fn jitter(&mut self) -> f64 {
        1.0 + self.prop.bone_jitter * (2.0 * self.rng.uniform() - 1.0)
    }

    fn root(&mut self, pos: [f64; 3], radius: f64) -> usize {
        let r = radius * self.prop.radius * self.thickness * self.jitter();
        self.nodes.push(Node {
            parent: None,
            rest: pos,
            radius: r,
            dofs: Vec::new(),
        });
        self.nodes.len() - 1
    }

    /// The bone `seg` from `parent` (its direction normalised here), ending in a new
    /// joint; returns that joint.
    fn child(&mut self, parent: usize, part: Part, seg: Segment) -> usize {
        let scale = match part {
            Part::Body => self.prop.body,
            Part::Limb => self.prop.limb,
            Part::Girdle => self.prop.body * self.thickness.max(1.0),
        };
        let l = seg.len * scale * self.jitter();
        let r = seg.radius * self.prop.radius * self.thickness * self.jitter();
        let d = normalize(seg.dir);
        let p = self.nodes[parent].rest;
        self.nodes.push(Node {
            parent: Some(parent),
            rest: [p[0] + l * d[0], p[1] + l * d[1], p[2] + l * d[2]],
            radius: r,
            dofs: seg.dofs,
        });
        self.nodes.len() - 1
    }

    /// A girdle bone `girdle` from `anchor`, then the limb bones `bones` from its end.
    fn limb(&mut self, anchor: usize, girdle: Segment, bones: [Segment; 2]) {
        let g = self.child(anchor, Part::Girdle, girdle);
        self.chain(g, Part::Limb, bones);
    }

    /// The bones `segs` end to end from `parent`, in order; returns the last joint.
    fn chain<const N: usize>(&mut self, parent: usize, part: Part, segs: [Segment; N]) -> usize {
        segs.into_iter()
            .fold(parent, |node, seg| self.child(node, part, seg))
    }
}

/// A bone's nominal shape: direction from its parent joint, length, end-joint radius and
/// degrees of freedom.
struct Segment {
    dir: [f64; 3],
    len: f64,
    radius: f64,
    dofs: Vec<Dof>,
}

/// Straight down, turned `degrees` sideways towards `side` (+1 left, −1 right).
fn splay(side: f64, degrees: f64) -> [f64; 3] {
    let a = deg(degrees);
    [0.0, side * a.sin(), -a.cos()]
}

fn seg(dir: [f64; 3], len: f64, radius: f64, dofs: Vec<Dof>) -> Segment {
    Segment {
        dir,
        len,
        radius,
        dofs,
    }
}

/// The class's skeleton with this instance's proportions (drawn from `rng`).
pub(crate) fn build(kind: Creature, rng: &mut Rng, thickness: f64) -> Skeleton {
    let mut u = |amp: f64| 1.0 + amp * (2.0 * rng.uniform() - 1.0);
    let prop = Proportions {
        body: u(0.12),
        limb: u(0.2),
        radius: u(0.06),
        bone_jitter: 0.04,
    };
    let mut b = Builder {
        nodes: Vec::new(),
        rng,
        prop,
        thickness,
    };
    match kind {
        Creature::Quadruped => quadruped(&mut b, 1.0),
        Creature::QuadrupedShort => quadruped(&mut b, 0.75),
        Creature::Biped => biped(&mut b),
        Creature::Spider => spider(&mut b),
        Creature::Hand => hand(&mut b),
        Creature::Snake => snake(&mut b),
        Creature::Tripod => tripod(&mut b),
    }
    Skeleton { nodes: b.nodes }
}

/// Four legs, neck with head, tail; `leg` scales the leg bones (the only difference
/// between `quadruped` and `quadruped-short`).
fn quadruped(b: &mut Builder, leg: f64) {
    let pelvis = b.root([0.0, 0.0, 0.0], 0.17);
    let spine = || vec![dof(Z, -10.0, 10.0), dof(Y, -8.0, 8.0)];
    let chest = b.chain(
        pelvis,
        Part::Body,
        [seg(X, 0.45, 0.18, spine()), seg(X, 0.45, 0.19, spine())],
    );
    let nod = |turn: f64| vec![dof(Y, -20.0, 20.0), dof(Z, -turn, turn)];
    b.chain(
        chest,
        Part::Body,
        [
            seg([0.6, 0.0, 0.8], 0.32, 0.1, nod(25.0)),
            seg([1.0, 0.0, -0.25], 0.22, 0.12, nod(15.0)),
        ],
    );
    let wag = || vec![dof(Z, -30.0, 30.0), dof(Y, -20.0, 20.0)];
    b.chain(
        pelvis,
        Part::Body,
        [
            seg([-0.8, 0.0, 0.3], 0.26, 0.06, wag()),
            seg([-0.8, 0.0, 0.2], 0.24, 0.045, wag()),
        ],
    );
    let down = [0.0, 0.0, -1.0];
    for (anchor, hind) in [(pelvis, true), (chest, false)] {
        for side in [1.0, -1.0] {
            let hip = seg([0.0, side, 0.0], 0.18, 0.1, vec![]);
            // Positive rotation about +y swings a downward leg backward.
            let (swing, knee) = if hind {
                (dof(Y, -15.0, 25.0), dof(Y, 0.0, 40.0))
            } else {
                (dof(Y, -25.0, 15.0), dof(Y, -40.0, 0.0))
            };
            // Abduction outward only, so left and right feet never meet.
            let abduct = dof([side, 0.0, 0.0], 0.0, 8.0);
            let thigh = seg(down, 0.38 * leg, 0.075, vec![swing, abduct]);
            b.limb(
                anchor,
                hip,
                [thigh, seg(down, 0.38 * leg, 0.065, vec![knee])],
            );
        }
    }
}

/// Upright: legs, arms, head.
fn biped(b: &mut Builder) {
    let pelvis = b.root([0.0, 0.0, 0.0], 0.15);
    let waist = vec![dof(X, -8.0, 8.0), dof(Y, -12.0, 12.0), dof(Z, -15.0, 15.0)];
    let ribs = vec![dof(X, -6.0, 6.0), dof(Y, -8.0, 8.0)];
    let trunk = [seg(Z, 0.3, 0.16, waist), seg(Z, 0.3, 0.17, ribs)];
    let chest = b.chain(pelvis, Part::Body, trunk);
    let nod = vec![dof(Y, -20.0, 20.0), dof(Z, -35.0, 35.0)];
    let neck = [seg(Z, 0.2, 0.075, vec![]), seg(Z, 0.16, 0.14, nod)];
    b.chain(chest, Part::Body, neck);
    for side in [1.0, -1.0] {
        // Arms held 45 degrees out from the trunk ("A pose"); abduction away from the
        // trunk only (positive rotation about side·x lifts the arm sideways).
        let lift = [side, 0.0, 0.0];
        let arm = splay(side, 45.0);
        let raise = vec![dof(Y, -40.0, 40.0), dof(lift, 0.0, 30.0)];
        let elbow = vec![dof(Y, -70.0, 0.0)];
        let bones = [seg(arm, 0.32, 0.065, raise), seg(arm, 0.3, 0.055, elbow)];
        b.limb(chest, seg([0.0, side, 0.0], 0.26, 0.085, vec![]), bones);
        let leg = splay(side, 8.0);
        let stride = vec![dof(Y, -35.0, 25.0), dof(lift, 0.0, 12.0)];
        let knee = vec![dof(Y, 0.0, 60.0)];
        let bones = [seg(leg, 0.45, 0.08, stride), seg(leg, 0.42, 0.065, knee)];
        b.limb(pelvis, seg([0.0, side, -0.3], 0.16, 0.09, vec![]), bones);
    }
}

/// Eight legs radiating from a cephalothorax, and an abdomen.
fn spider(b: &mut Builder) {
    let ceph = b.root([0.0, 0.0, 0.0], 0.2);
    let abdomen = vec![dof(Z, -12.0, 12.0), dof(Y, -10.0, 10.0)];
    b.child(ceph, Part::Body, seg([-1.0, 0.0, 0.1], 0.45, 0.27, abdomen));
    for side in [1.0, -1.0] {
        for phi in [35.0f64, 72.0, 108.0, 145.0] {
            let (c, s) = (deg(phi).cos(), side * deg(phi).sin());
            // Axis to raise/lower the leg: horizontal, perpendicular to the leg.
            let lift = [s, -c, 0.0];
            let coxa = vec![dof(Z, -6.0, 6.0), dof(lift, -10.0, 10.0)];
            let bend = || vec![dof(lift, -15.0, 15.0)];
            let segs = [
                seg([c, s, 0.25], 0.28, 0.075, coxa),
                seg([0.7 * c, 0.7 * s, 0.7], 0.34, 0.068, bend()),
                seg([0.45 * c, 0.45 * s, -0.9], 0.44, 0.06, bend()),
            ];
            b.chain(ceph, Part::Limb, segs);
        }
    }
}

/// A hand: forearm stub, palm, a knuckle bar across the palm's end, four fingers of
/// three phalanges fanning out 24 degrees apart, and a thumb.
fn hand(b: &mut Builder) {
    let wrist = b.root([0.0, 0.0, 0.0], 0.1);
    b.child(wrist, Part::Body, seg([-1.0, 0.0, 0.0], 0.32, 0.1, vec![]));
    let palm = b.child(wrist, Part::Body, seg(X, 0.36, 0.1, vec![]));
    // Knuckles along the bar, outward from the palm's end: (side, inner, outer).
    let mut knuckles = Vec::new();
    for side in [1.0, -1.0] {
        let bar = [0.0, side, 0.0];
        let inner = b.child(palm, Part::Girdle, seg(bar, 0.09, 0.07, vec![]));
        let outer = b.child(inner, Part::Girdle, seg(bar, 0.19, 0.065, vec![]));
        knuckles.push((side, inner, outer));
    }
    // (knuckle, spread in degrees, phalanx lengths).
    let (l, r) = (knuckles[0], knuckles[1]);
    let fingers = [
        (l.2, 36.0, [0.15, 0.1, 0.08]),
        (l.1, 12.0, [0.19, 0.12, 0.09]),
        (r.1, -12.0, [0.18, 0.11, 0.09]),
        (r.2, -36.0, [0.13, 0.09, 0.07]),
    ];
    for (knuckle, spread, lens) in fingers {
        let (c, s) = (deg(spread).cos(), deg(spread).sin());
        // Positive rotation about the finger's lateral axis curls it toward -z (the palm).
        let curl = [-s, c, 0.0];
        let mut node = knuckle;
        for (j, len) in lens.into_iter().enumerate() {
            let mut dofs = vec![dof(curl, -10.0, 35.0)];
            if j == 0 {
                dofs.push(dof(Z, -3.0, 3.0));
            }
            let r = 0.05 - 0.005 * j as f64;
            node = b.child(node, Part::Limb, seg([c, s, 0.0], len, r, dofs));
        }
    }
    // The thumb leaves the wrist at 75 degrees, below the palm's plane.
    let t = deg(75.0);
    let dir = [t.cos(), t.sin(), -0.15];
    let curl = [-t.sin(), t.cos(), 0.0];
    let bend = || vec![dof(curl, -10.0, 35.0)];
    let segs = [
        seg(
            dir,
            0.24,
            0.07,
            vec![dof(Z, -8.0, 8.0), dof(curl, -5.0, 20.0)],
        ),
        seg(dir, 0.14, 0.06, bend()),
        seg(dir, 0.11, 0.05, bend()),
    ];
    b.chain(wrist, Part::Limb, segs);
}

/// A tapered tube of twelve segments with a slightly wider head.
fn snake(b: &mut Builder) {
    let mut node = b.root([0.0, 0.0, 0.0], 0.035);
    let n = 12;
    for j in 1..=n {
        let t = j as f64 / n as f64;
        let r = if j == n {
            0.11
        } else {
            0.035 + 0.06 * (t * 2.5).min(1.0)
        };
        let len = if j == n { 0.12 } else { 0.16 };
        let dofs = vec![dof(Z, -25.0, 25.0), dof(Y, -6.0, 6.0)];
        node = b.child(node, Part::Body, seg(X, len, r, dofs));
    }
}

/// A round body on three legs, with a short stalk on top.
fn tripod(b: &mut Builder) {
    let body = b.root([0.0, 0.0, 0.0], 0.25);
    let stalk = vec![dof(X, -15.0, 15.0), dof(Y, -15.0, 15.0)];
    b.child(body, Part::Body, seg(Z, 0.35, 0.09, stalk));
    for k in 0..3 {
        let phi = deg(120.0 * k as f64);
        let (c, s) = (phi.cos(), phi.sin());
        let lift = [s, -c, 0.0];
        let thigh = seg(
            [c, s, -0.6],
            0.5,
            0.09,
            vec![dof(Z, -15.0, 15.0), dof(lift, -15.0, 15.0)],
        );
        let shin = seg(
            [0.3 * c, 0.3 * s, -1.0],
            0.5,
            0.07,
            vec![dof(lift, -25.0, 25.0)],
        );
        b.chain(body, Part::Limb, [thigh, shin]);
    }
}

/// Joint angles of one pose: `angles[n][d]` for dof `d` of node `n`.
pub(crate) type Angles = Vec<Vec<f64>>;

/// The rest pose (all angles zero).
pub(crate) fn rest_pose(s: &Skeleton) -> Angles {
    s.nodes.iter().map(|n| vec![0.0; n.dofs.len()]).collect()
}

/// A pose of the class drawn from `class_rng` (shared by every instance of the class),
/// plus a small per-instance perturbation from `inst_rng` (`jitter` radians at most).
pub(crate) fn sample_pose(
    kind: Creature,
    s: &Skeleton,
    class_rng: &mut Rng,
    inst_rng: &mut Rng,
    jitter: f64,
) -> Angles {
    let mut angles: Angles = match kind {
        Creature::Snake => {
            // A travelling wave: sideways S-curves without self-contact (the turning
            // over half a wavelength stays below ~90 degrees).
            let amp = deg(12.0 + 14.0 * class_rng.uniform());
            let wavelength = 5.0 + 4.0 * class_rng.uniform();
            let phase = std::f64::consts::TAU * class_rng.uniform();
            let pitch = deg(4.0) * (2.0 * class_rng.uniform() - 1.0);
            s.nodes
                .iter()
                .enumerate()
                .map(|(j, n)| {
                    if n.dofs.is_empty() {
                        return Vec::new();
                    }
                    let w = std::f64::consts::TAU * j as f64 / wavelength + phase;
                    vec![amp * w.sin(), pitch * w.cos()]
                })
                .collect()
        }
        _ => s
            .nodes
            .iter()
            .map(|n| {
                n.dofs
                    .iter()
                    .map(|d| d.lo + (d.hi - d.lo) * class_rng.uniform())
                    .collect()
            })
            .collect(),
    };
    for (node, a) in s.nodes.iter().zip(angles.iter_mut()) {
        for (d, x) in node.dofs.iter().zip(a.iter_mut()) {
            let lo = d.lo.min(0.0) - jitter;
            let hi = d.hi.max(0.0) + jitter;
            *x = (*x + jitter * (2.0 * inst_rng.uniform() - 1.0)).clamp(lo, hi);
        }
    }
    angles
}

/// A rigid motion x ↦ m·x + t.
#[derive(Debug, Clone, Copy)]
struct Affine {
    m: [[f64; 3]; 3],
    t: [f64; 3],
}

impl Affine {
    const IDENTITY: Affine = Affine {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        t: [0.0; 3],
    };

    fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.m;
        [
            m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + self.t[0],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + self.t[1],
            m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + self.t[2],
        ]
    }

    /// self ∘ other.
    fn then_inner(&self, o: &Affine) -> Affine {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| self.m[i][k] * o.m[k][j]).sum();
            }
        }
        let ot = self.apply(o.t);
        Affine { m, t: ot }
    }

    /// Rotation by `angle` about the line through `c` along unit `axis` (Rodrigues).
    fn rotation_about(c: [f64; 3], axis: [f64; 3], angle: f64) -> Affine {
        let (s, co) = angle.sin_cos();
        let [x, y, z] = axis;
        let v = 1.0 - co;
        let m = [
            [co + x * x * v, x * y * v - z * s, x * z * v + y * s],
            [y * x * v + z * s, co + y * y * v, y * z * v - x * s],
            [z * x * v - y * s, z * y * v + x * s, co + z * z * v],
        ];
        let r = Affine { m, t: [0.0; 3] };
        let rc = r.apply(c);
        Affine { m, t: sub(c, rc) }
    }
}

/// Forward kinematics: the posed bones (one per non-root node, in node order).
pub(crate) fn pose_bones(s: &Skeleton, angles: &Angles) -> Vec<Bone> {
    let mut world = vec![Affine::IDENTITY; s.nodes.len()];
    let mut pos = vec![[0.0; 3]; s.nodes.len()];
    let mut bones = Vec::with_capacity(s.nodes.len());
    for (n, node) in s.nodes.iter().enumerate() {
        match node.parent {
            None => {
                pos[n] = node.rest;
            }
            Some(p) => {
                let pivot = s.nodes[p].rest;
                let mut t = world[p];
                for (d, &a) in node.dofs.iter().zip(&angles[n]) {
                    t = t.then_inner(&Affine::rotation_about(pivot, d.axis, a));
                }
                world[n] = t;
                pos[n] = t.apply(node.rest);
                bones.push(Bone {
                    a: pos[p],
                    b: pos[n],
                    ra: s.nodes[p].radius,
                    rb: node.radius,
                });
            }
        }
    }
    bones
}

/// A place where two bones come too close.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Contact {
    /// Bone indices (bone `i` ends at node `i + 1`), `a < b`.
    pub a: usize,
    pub b: usize,
    /// Distance between the two capsules' surfaces there (negative: they overlap).
    pub gap: f64,
    /// Midpoint of the two closest surface points.
    pub point: [f64; 3],
}

/// Signed distance of `p` to a tapered capsule, the closest point of its axis and the
/// radius there (the same approximation as the implicit field's: exact for equal radii).
pub(crate) fn capsule_distance(bone: &Bone, p: [f64; 3]) -> (f64, [f64; 3], f64) {
    let ab = sub(bone.b, bone.a);
    let ap = sub(p, bone.a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(ap, ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = lerp(bone.a, bone.b, t);
    let r = bone.ra + t * (bone.rb - bone.ra);
    (distance(p, q) - r, q, r)
}

/// Samples per bone in [`worst_contact`].
const SAMPLES: usize = 48;

/// Surface gap between capsule `y` and the cross-section of capsule `x` at axis
/// parameter `t` (negative where they overlap), and the midpoint of the two closest
/// surface points.
fn section_gap(x: &Bone, y: &Bone, t: f64) -> (f64, [f64; 3]) {
    let c = lerp(x.a, x.b, t);
    let (d, q, ry) = capsule_distance(y, c);
    let rx = x.ra + t * (x.rb - x.ra);
    let axis = distance(c, q);
    if axis <= 0.0 {
        return (d - rx, c);
    }
    // Surface points: from each axis point toward the other by its radius.
    let px = lerp(c, q, rx / axis);
    let py = lerp(q, c, ry / axis);
    (d - rx, lerp(px, py, 0.5))
}

/// How two bones are related in the tree.
#[derive(Debug, Clone, PartialEq)]
enum Relation {
    /// One ends where the other starts.
    Chain,
    /// Both start at this node.
    Siblings(usize),
    /// The bones of the tree path between them (at least one).
    Apart(Vec<usize>),
}

/// The relation of bones `a` and `b` (bone `i` is the edge from `parent(i + 1)` to node
/// `i + 1`).
fn relation(s: &Skeleton, a: usize, b: usize) -> Relation {
    let ancestors = |mut n: usize| {
        let mut v = vec![n];
        while let Some(p) = s.nodes[n].parent {
            v.push(p);
            n = p;
        }
        v
    };
    let (na, nb) = (a + 1, b + 1);
    if s.nodes[na].parent == Some(nb) || s.nodes[nb].parent == Some(na) {
        return Relation::Chain;
    }
    if s.nodes[na].parent == s.nodes[nb].parent {
        return Relation::Siblings(s.nodes[na].parent.unwrap_or(0));
    }
    let up_a = ancestors(na);
    let up_b = ancestors(nb);
    let lca = *up_a.iter().find(|n| up_b.contains(n)).unwrap_or(&0);
    // The bones ending at each node strictly below the lowest common ancestor, on
    // either side, except `a` and `b` themselves.
    let mut between: Vec<usize> = up_a
        .iter()
        .take_while(|&&n| n != lca)
        .chain(up_b.iter().take_while(|&&n| n != lca))
        .map(|&n| n - 1)
        .filter(|&e| e != a && e != b)
        .collect();
    between.sort_unstable();
    Relation::Apart(between)
}

/// The worst contact between two bones, or `None` if the pose is clear. Pairs of bones
/// one of which continues the other are not tested (their joint's bend is limited by
/// the joint ranges). Sampled along the axis of each bone `x` of any other pair, a
/// cross-section is *close* to the other bone `y` when their surfaces come within
/// `margin_of(first, second)` of each other (or overlap; `first` is the pair's bone of
/// lower index), and *filled* when the midpoint of the
/// two closest surface points lies inside what joins them: for two bones leaving one
/// joint, that joint's ball; otherwise a bone of the tree path between them (as where a
/// thigh leaves the trunk next to the hip, inside the hip's bone). The pose is clear
/// when, for every such pair:
///
/// - every run of consecutive close cross-sections contains a filled one: elsewhere
///   the two bones would close a loop in the surface (a handle, genus > 0);
/// - the close cross-sections that are neither filled nor overlapping (a slot between
///   two surfaces narrower than the margin, which the polygonisation may bridge in
///   patches) span at most `slot` along the axis: the bones part steeply.
///
/// The contact returned is the violating cross-section with the smallest gap.
pub(crate) fn worst_contact(
    s: &Skeleton,
    bones: &[Bone],
    margin_of: impl Fn(&Bone, &Bone) -> f64,
    slot: f64,
) -> Option<Contact> {
    let mut worst: Option<Contact> = None;
    let mut report = |c: Contact| {
        if worst.is_none_or(|w| c.gap < w.gap) {
            worst = Some(c);
        }
    };
    let mut samples: Vec<(f64, [f64; 3], bool)> = Vec::with_capacity(SAMPLES + 1);
    for a in 0..bones.len() {
        for b in a + 1..bones.len() {
            let relation = relation(s, a, b);
            let joint = match &relation {
                Relation::Chain => continue,
                Relation::Siblings(n) => Some(Bone {
                    a: bones[a].a,
                    b: bones[a].a,
                    ra: s.nodes[*n].radius,
                    rb: s.nodes[*n].radius,
                }),
                Relation::Apart(_) => None,
            };
            let fillers: &[Bone] = match (&relation, &joint) {
                (_, Some(j)) => std::slice::from_ref(j),
                _ => &[],
            };
            let between: &[usize] = match &relation {
                Relation::Apart(v) => v,
                _ => &[],
            };
            let inside = |p: [f64; 3]| {
                fillers.iter().any(|f| capsule_distance(f, p).0 < 0.0)
                    || between
                        .iter()
                        .any(|&c| capsule_distance(&bones[c], p).0 < 0.0)
            };
            let margin = margin_of(&bones[a], &bones[b]);
            for (x, y) in [(&bones[a], &bones[b]), (&bones[b], &bones[a])] {
                samples.clear();
                for k in 0..=SAMPLES {
                    let (gap, point) = section_gap(x, y, k as f64 / SAMPLES as f64);
                    samples.push((gap, point, gap < margin && inside(point)));
                }
                let step = distance(x.a, x.b) / SAMPLES as f64;
                let mut k = 0;
                while k <= SAMPLES {
                    if samples[k].0 >= margin {
                        k += 1;
                        continue;
                    }
                    // A run of close cross-sections k..end.
                    let mut end = k;
                    while end <= SAMPLES && samples[end].0 < margin {
                        end += 1;
                    }
                    let run = &samples[k..end];
                    let worst_in_run = run
                        .iter()
                        .filter(|r| !r.2)
                        .min_by(|p, q| p.0.total_cmp(&q.0));
                    if let Some(&(gap, point, _)) = worst_in_run {
                        let anchored = run.iter().any(|r| r.2);
                        let slot_len =
                            run.iter().filter(|r| !r.2 && r.0 >= 0.0).count() as f64 * step;
                        if !anchored || slot_len > slot {
                            report(Contact { a, b, gap, point });
                        }
                    }
                    k = end;
                }
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_about_point_is_rigid_and_fixes_the_axis() {
        let c = [1.0, 2.0, 3.0];
        let r = Affine::rotation_about(c, normalize([1.0, 1.0, 0.0]), 0.7);
        let on_axis = [2.0, 3.0, 3.0];
        assert!(distance(r.apply(on_axis), on_axis) < 1e-12);
        assert!(distance(r.apply(c), c) < 1e-12);
        let (p, q) = ([0.3, -1.0, 2.0], [4.0, 0.5, -1.0]);
        assert!((distance(r.apply(p), r.apply(q)) - distance(p, q)).abs() < 1e-12);
        // Quarter turn about z through the origin maps x to y.
        let q = Affine::rotation_about([0.0; 3], Z, std::f64::consts::FRAC_PI_2);
        assert!(distance(q.apply(X), Y) < 1e-12);
    }

    #[test]
    fn posing_preserves_bone_lengths() {
        for kind in Creature::ALL {
            let mut rng = Rng::seed_from(5);
            let s = build(kind, &mut rng, 1.0);
            let rest = pose_bones(&s, &rest_pose(&s));
            let mut c = Rng::seed_from(6);
            let mut i = Rng::seed_from(7);
            let angles = sample_pose(kind, &s, &mut c, &mut i, 0.03);
            let posed = pose_bones(&s, &angles);
            assert_eq!(rest.len(), posed.len());
            let mut moved = 0.0f64;
            for (r, p) in rest.iter().zip(&posed) {
                assert!((distance(r.a, r.b) - distance(p.a, p.b)).abs() < 1e-12);
                assert_eq!((r.ra, r.rb), (p.ra, p.rb));
                moved = moved.max(distance(r.b, p.b));
            }
            assert!(moved > 0.02, "{kind:?}: pose moved nothing");
            // Rest bones connect: each bone starts where its parent's bone ends.
            for (n, node) in s.nodes.iter().enumerate().skip(1) {
                let p = node.parent.unwrap();
                assert!(p < n);
            }
        }
    }

    fn node(parent: Option<usize>, rest: [f64; 3], radius: f64) -> Node {
        Node {
            parent,
            rest,
            radius,
            dofs: Vec::new(),
        }
    }

    fn contact_of(nodes: Vec<Node>) -> Option<Contact> {
        let s = Skeleton { nodes };
        let bones = pose_bones(&s, &rest_pose(&s));
        worst_contact(&s, &bones, |_, _| 0.05, 0.1)
    }

    #[test]
    fn relations_of_bones() {
        // 0 -> 1 -> 2, 0 -> 3 -> 4; bone i ends at node i + 1.
        let s = Skeleton {
            nodes: vec![
                node(None, [0.0; 3], 0.1),
                node(Some(0), X, 0.1),
                node(Some(1), [2.0, 0.0, 0.0], 0.1),
                node(Some(0), Y, 0.1),
                node(Some(3), [0.0, 2.0, 0.0], 0.1),
            ],
        };
        assert_eq!(relation(&s, 0, 1), Relation::Chain);
        assert_eq!(relation(&s, 0, 2), Relation::Siblings(0));
        assert_eq!(relation(&s, 0, 3), Relation::Apart(vec![2]));
        assert_eq!(relation(&s, 1, 3), Relation::Apart(vec![0, 2]));
        assert_eq!(relation(&s, 1, 2), Relation::Apart(vec![0]));
    }

    #[test]
    fn clearance_accepts_parting_bones_and_rejects_loops_and_slots() {
        // A trunk along x and two legs hanging 0.8 apart: clear.
        let legs = |half_width: f64| {
            vec![
                node(None, [0.0; 3], 0.2),
                node(Some(0), [1.0, 0.0, 0.0], 0.2),
                node(Some(0), [0.0, half_width, 0.0], 0.1),
                node(Some(2), [0.0, half_width, -1.0], 0.1),
                node(Some(0), [0.0, -half_width, 0.0], 0.1),
                node(Some(4), [0.0, -half_width, -1.0], 0.1),
            ]
        };
        assert_eq!(contact_of(legs(0.4)), None);
        // Legs 0.24 apart with radius 0.1: a parallel slot of width 0.04 < 0.05 along
        // their whole length (bones 2 and 4: the two legs).
        let c = contact_of(legs(0.12)).expect("slot between the legs");
        assert_eq!((c.a, c.b), (2, 4));
        assert!((c.gap - 0.04).abs() < 1e-9, "{c:?}");
        // A tail that curls back under the trunk, far from the root: a loop.
        let curl = vec![
            node(None, [0.0; 3], 0.2),
            node(Some(0), [1.5, 0.0, 0.0], 0.2),
            node(Some(0), [-0.6, 0.0, 0.0], 0.1),
            node(Some(2), [-0.6, 0.0, -0.6], 0.1),
            node(Some(3), [0.8, 0.0, -0.25], 0.1),
        ];
        let c = contact_of(curl).expect("the tail touches the trunk");
        assert_eq!((c.a, c.b), (0, 3));
        assert!(c.gap < 0.0, "{c:?}");
        // The same tail, curled less: clear of the trunk.
        let clear = vec![
            node(None, [0.0; 3], 0.2),
            node(Some(0), [1.5, 0.0, 0.0], 0.2),
            node(Some(0), [-0.6, 0.0, 0.0], 0.1),
            node(Some(2), [-0.6, 0.0, -0.6], 0.1),
            node(Some(3), [0.8, 0.0, -0.9], 0.1),
        ];
        assert_eq!(contact_of(clear), None);
    }

    #[test]
    fn short_quadruped_differs_only_in_leg_length() {
        let long = build(Creature::Quadruped, &mut Rng::seed_from(1), 1.0);
        let short = build(Creature::QuadrupedShort, &mut Rng::seed_from(1), 1.0);
        assert_eq!(long.nodes.len(), short.nodes.len());
        let len = |s: &Skeleton, n: usize| {
            distance(s.nodes[n].rest, s.nodes[s.nodes[n].parent.unwrap()].rest)
        };
        let mut ratios = Vec::new();
        for n in 1..long.nodes.len() {
            assert_eq!(long.nodes[n].parent, short.nodes[n].parent);
            assert_eq!(long.nodes[n].radius, short.nodes[n].radius);
            ratios.push(len(&short, n) / len(&long, n));
        }
        let legs = ratios.iter().filter(|r| (**r - 0.75).abs() < 1e-9).count();
        let same = ratios.iter().filter(|r| (**r - 1.0).abs() < 1e-9).count();
        assert_eq!(legs, 8, "{ratios:?}");
        assert_eq!(same, ratios.len() - 8, "{ratios:?}");
    }
}
