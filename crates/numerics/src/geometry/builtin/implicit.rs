//! The implicit surface of a posed skeleton: a smooth union of tapered capsules.
//!
//! Each bone contributes `d_i(p) = |p - q_i(p)| - r_i(t)`, where `q_i(p)` is the closest
//! point of the bone's axis segment (parameter `t` clamped to [0, 1]) and `r_i` is the
//! radius interpolated linearly along the bone. The field folds the bones in order with
//! the quadratic smooth minimum `smin(a, b, k) = min(a, b) - k/4 · max(0, 1 - |a-b|/k)²`,
//! `k` proportional to the radius of the bone being added. The surface is `f = 0`,
//! negative inside. An implicit surface cannot self-intersect; the blend only fills the
//! creases where bones meet.

use super::skeleton::{Bone, capsule_distance};
use crate::geometry::vec3::dot;

/// The field of a posed skeleton.
#[derive(Debug, Clone)]
pub(crate) struct Field {
    bones: Vec<Bone>,
    /// Blend radius used when bone `i` is folded in.
    ks: Vec<f64>,
}

/// Quadratic smooth minimum (equals `min(a, b)` once `|a - b| >= k`).
pub(crate) fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

fn bone_distance(bone: &Bone, p: [f64; 3]) -> f64 {
    capsule_distance(bone, p).0
}

impl Field {
    /// `blend` is the blend radius relative to the smaller radius of each bone.
    pub(crate) fn new(bones: Vec<Bone>, blend: f64) -> Field {
        let ks = bones.iter().map(|b| blend * b.ra.min(b.rb)).collect();
        Field { bones, ks }
    }

    pub(crate) fn eval(&self, p: [f64; 3]) -> f64 {
        let mut acc = f64::INFINITY;
        for (bone, &k) in self.bones.iter().zip(&self.ks) {
            let d = bone_distance(bone, p);
            acc = if acc.is_infinite() {
                d
            } else {
                smin(acc, d, k)
            };
        }
        acc
    }

    /// Central-difference gradient with step `eps`.
    pub(crate) fn gradient(&self, p: [f64; 3], eps: f64) -> [f64; 3] {
        let mut g = [0.0; 3];
        for (i, gi) in g.iter_mut().enumerate() {
            let mut a = p;
            let mut b = p;
            a[i] += eps;
            b[i] -= eps;
            *gi = (self.eval(a) - self.eval(b)) / (2.0 * eps);
        }
        g
    }

    /// Newton steps along the gradient onto `f = 0`; the point is returned unchanged
    /// if the gradient vanishes.
    pub(crate) fn project(&self, mut p: [f64; 3], eps: f64, steps: usize) -> [f64; 3] {
        for _ in 0..steps {
            let f = self.eval(p);
            let g = self.gradient(p, eps);
            let g2 = dot(g, g);
            if g2 < 1e-12 {
                break;
            }
            for (pi, gi) in p.iter_mut().zip(g) {
                *pi -= f * gi / g2;
            }
            if f.abs() < 1e-9 {
                break;
            }
        }
        p
    }

    /// Axis-aligned box containing the surface: the bones' bounds grown by their radii.
    pub(crate) fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for b in &self.bones {
            for (p, r) in [(b.a, b.ra), (b.b, b.rb)] {
                for (i, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                    *l = l.min(p[i] - r);
                    *h = h.max(p[i] + r);
                }
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smin_matches_min_outside_the_blend_and_is_below_inside() {
        assert_eq!(smin(1.0, 3.0, 0.5), 1.0);
        assert_eq!(smin(3.0, 1.0, 0.5), 1.0);
        // Equal arguments: min - k/4.
        assert!((smin(2.0, 2.0, 0.4) - 1.9).abs() < 1e-15);
        assert!(smin(2.0, 2.1, 0.4) < 2.0);
        assert_eq!(smin(2.0, 2.1, 0.0), 2.0);
    }

    #[test]
    fn single_capsule_is_an_exact_distance() {
        let f = Field::new(
            vec![Bone {
                a: [0.0; 3],
                b: [1.0, 0.0, 0.0],
                ra: 0.25,
                rb: 0.25,
            }],
            0.4,
        );
        assert!((f.eval([0.5, 0.0, 0.0]) + 0.25).abs() < 1e-15);
        assert!((f.eval([0.5, 1.0, 0.0]) - 0.75).abs() < 1e-15);
        // Beyond an end cap: distance to the end point minus the radius.
        assert!((f.eval([3.0, 0.0, 0.0]) - 1.75).abs() < 1e-15);
        let p = f.project([0.5, 0.9, 0.3], 1e-5, 8);
        assert!(f.eval(p).abs() < 1e-9);
        let r = (p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!(
            (r - 0.25).abs() < 1e-8 && (p[0] - 0.5).abs() < 1e-6,
            "{p:?}"
        );
    }
}
