//! Display-resolution meshes by vertex clustering (Rossignac & Borrel 1993): vertices
//! are grouped by the cell of a uniform grid over the bounding box, each group becomes
//! one vertex at its members' mean, per-vertex fields are averaged over the group, and
//! triangles whose corners fall into fewer than three groups vanish. The grid is the
//! finest whose group count stays within the budget (bisection on the cells per side).
//! Meant for pictures, not for computing on: the result can be non-manifold.

use std::collections::HashMap;

/// A decimated mesh and the map from original to new vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimated {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[usize; 3]>,
    /// `map[i]`: the new vertex of original vertex i.
    pub map: Vec<usize>,
}

impl Decimated {
    /// A per-vertex field of the original mesh averaged onto the new vertices.
    pub fn field(&self, values: &[f64]) -> Vec<f64> {
        let mut sum = vec![0.0; self.vertices.len()];
        let mut cnt = vec![0usize; self.vertices.len()];
        for (i, &m) in self.map.iter().enumerate() {
            if let Some(&v) = values.get(i) {
                sum[m] += v;
                cnt[m] += 1;
            }
        }
        sum.iter()
            .zip(&cnt)
            .map(|(s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
            .collect()
    }
}

fn groups(points: &[[f64; 3]], lo: [f64; 3], cell: f64) -> (Vec<usize>, usize) {
    let mut ids: HashMap<[i64; 3], usize> = HashMap::new();
    let mut map = Vec::with_capacity(points.len());
    for p in points {
        let key = std::array::from_fn(|k| ((p[k] - lo[k]) / cell).floor() as i64);
        let next = ids.len();
        map.push(*ids.entry(key).or_insert(next));
    }
    (map, ids.len())
}

/// Reduce a mesh (or, with no faces, a point set) to at most `max_vertices` vertices.
/// Unchanged (identity map) when it already has no more. Faces with an out-of-range
/// index are dropped.
pub fn decimate(vertices: &[[f64; 3]], faces: &[[usize; 3]], max_vertices: usize) -> Decimated {
    let n = vertices.len();
    let max_vertices = max_vertices.max(1);
    let (map, count) = if n <= max_vertices {
        ((0..n).collect::<Vec<_>>(), n)
    } else {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in vertices {
            for k in 0..3 {
                if p[k].is_finite() {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        let extent = (0..3)
            .map(|k| hi[k] - lo[k])
            .fold(0.0f64, f64::max)
            .max(1e-300);
        // Bisection on the number of cells along the longest side.
        let (mut good, mut bad) = (1usize, 4096usize);
        let mut best = groups(vertices, lo, extent * (1.0 + 1e-9));
        while bad - good > 1 {
            let mid = (good + bad) / 2;
            let g = groups(vertices, lo, extent / mid as f64 * (1.0 + 1e-9));
            if g.1 <= max_vertices {
                good = mid;
                best = g;
            } else {
                bad = mid;
            }
        }
        best
    };
    let mut sum = vec![[0.0; 3]; count];
    let mut cnt = vec![0usize; count];
    for (i, &m) in map.iter().enumerate() {
        for k in 0..3 {
            sum[m][k] += vertices[i][k];
        }
        cnt[m] += 1;
    }
    let new_vertices: Vec<[f64; 3]> = sum
        .iter()
        .zip(&cnt)
        .map(|(s, &c)| s.map(|x| x / c.max(1) as f64))
        .collect();
    let mut seen = std::collections::HashSet::new();
    let mut new_faces = Vec::new();
    for f in faces {
        if f.iter().any(|&i| i >= n) {
            continue;
        }
        let g = f.map(|i| map[i]);
        if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
            continue;
        }
        let mut key = g;
        key.sort_unstable();
        if seen.insert(key) {
            new_faces.push(g);
        }
    }
    Decimated {
        vertices: new_vertices,
        faces: new_faces,
        map,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let mut v = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                v.push([i as f64 / n as f64, j as f64 / n as f64, 0.0]);
            }
        }
        let mut f = Vec::new();
        let id = |i: usize, j: usize| j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (v, f)
    }

    #[test]
    fn small_meshes_are_unchanged() {
        let (v, f) = grid(3);
        let d = decimate(&v, &f, 100);
        assert_eq!(d.vertices, v);
        assert_eq!(d.faces, f);
        assert_eq!(d.field(&[2.0; 16]), vec![2.0; 16]);
    }

    #[test]
    fn clustering_respects_the_budget_and_keeps_the_extent() {
        let (v, f) = grid(40); // 1681 vertices
        let d = decimate(&v, &f, 200);
        assert!(d.vertices.len() <= 200, "{}", d.vertices.len());
        assert!(
            d.vertices.len() > 50,
            "not needlessly coarse: {}",
            d.vertices.len()
        );
        assert!(!d.faces.is_empty());
        for t in &d.faces {
            assert!(t.iter().all(|&i| i < d.vertices.len()));
            assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
        }
        // Means of members: the centroid of all vertices is preserved when every group
        // has equal weight only approximately; the extent shrinks by less than a cell.
        let maxx = d.vertices.iter().map(|p| p[0]).fold(0.0, f64::max);
        assert!(maxx > 0.85);
        // A linear field averages to the linear field at the new vertex (mean of a
        // linear function = function of the mean).
        let vals: Vec<f64> = v.iter().map(|p| 3.0 * p[0] - p[1]).collect();
        let g = d.field(&vals);
        for (p, x) in d.vertices.iter().zip(&g) {
            assert!((3.0 * p[0] - p[1] - x).abs() < 1e-12);
        }
    }

    #[test]
    fn point_sets_decimate_without_faces() {
        let pts: Vec<[f64; 3]> = (0..1000)
            .map(|i| [(i % 10) as f64, (i / 10 % 10) as f64, (i / 100) as f64])
            .collect();
        let d = decimate(&pts, &[], 100);
        assert!(d.vertices.len() <= 100);
        assert!(d.faces.is_empty());
        assert_eq!(d.map.len(), 1000);
    }
}
