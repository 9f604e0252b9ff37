//! A software renderer for thumbnails: a fixed view from the principal axes of the
//! shape (largest spread horizontal, second vertical, looking along the smallest), a
//! z-buffered triangle rasteriser with Gouraud shading (two-sided Lambert under a
//! headlight), point splats for clouds, 2× supersampling, a colour map, and a PNG
//! encoder ([`png`]). Pure: plain slices in, an [`Image`] out; no I/O.
//!
//! [`decimate`] reduces a mesh to display resolution (vertex clustering) for the HTML
//! viewer.

pub mod decimate;
pub mod png;

/// An RGB image, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn filled(width: usize, height: usize, c: [u8; 3]) -> Image {
        let mut rgb = Vec::with_capacity(3 * width * height);
        for _ in 0..width * height {
            rgb.extend_from_slice(&c);
        }
        Image { width, height, rgb }
    }
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
    /// PNG bytes (`None` only for an empty image).
    pub fn png(&self) -> Option<Vec<u8>> {
        png::encode_rgb(self.width, self.height, &self.rgb)
    }
}

/// Stops of the colour map (viridis, sampled at 9 points; linear in between). The
/// viewer's JavaScript uses the same table (`src/html/viewer.js`).
pub const COLORMAP: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// The colour map at t ∈ [0, 1] (clamped; NaN maps to the lowest colour).
pub fn colormap(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (COLORMAP.len() - 1) as f64;
    let i = (x.floor() as usize).min(COLORMAP.len() - 2);
    let f = x - i as f64;
    let (a, b) = (COLORMAP[i], COLORMAP[i + 1]);
    std::array::from_fn(|k| (a[k] as f64 + f * (b[k] as f64 - a[k] as f64)).round() as u8)
}

/// Eigen-decomposition of a symmetric 3×3 matrix (eigenvalues descending, eigenvectors
/// as rows): the geometry layer's Jacobi solver, shared with the tangent-plane frames.
pub use shapeprint_numerics::geometry::tangent::symmetric_eigen3;

use shapeprint_numerics::geometry::vec3::{cross, dot, sub};

/// The fixed thumbnail view: centroid and an orthonormal right-handed frame whose rows
/// are (screen x, screen y, depth towards the viewer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub center: [f64; 3],
    pub axes: [[f64; 3]; 3],
}

/// The principal-axes view of a point set. Each axis's sign is chosen so that the
/// third moment along it is non-negative (the heavier tail points right / up / towards
/// the viewer), so that the same shape in another pose or orientation tends to get the
/// same picture; the depth axis is x × y.
pub fn principal_view(points: &[[f64; 3]]) -> View {
    let n = points.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for p in points {
        let d = sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += d[i] * d[j] / n;
            }
        }
    }
    let (_, mut axes) = symmetric_eigen3(cov);
    for ax in axes.iter_mut().take(2) {
        let m3: f64 = points.iter().map(|p| dot(sub(*p, c), *ax).powi(3)).sum();
        if m3 < 0.0 {
            *ax = ax.map(|x| -x);
        }
    }
    axes[2] = cross(axes[0], axes[1]);
    View { center: c, axes }
}

/// Rendering options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    pub width: usize,
    pub height: usize,
    pub background: [u8; 3],
    /// Colour where no per-vertex colours are given.
    pub base: [u8; 3],
    /// Fraction of the image left free on each side.
    pub margin: f64,
    /// Supersampling factor per axis (1 = none).
    pub supersample: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 96,
            height: 96,
            background: [255, 255, 255],
            base: [196, 178, 150],
            margin: 0.06,
            supersample: 2,
        }
    }
}

/// Render a triangle mesh (faces with an out-of-range index are skipped) or, with no
/// faces, its vertices as a point cloud. `colors`: optional per-vertex RGB.
pub fn render(
    vertices: &[[f64; 3]],
    faces: &[[usize; 3]],
    colors: Option<&[[u8; 3]]>,
    opts: &RenderOptions,
) -> Image {
    let view = principal_view(vertices);
    render_view(vertices, faces, colors, &view, opts)
}

/// As [`render`], from a given view.
pub fn render_view(
    vertices: &[[f64; 3]],
    faces: &[[usize; 3]],
    colors: Option<&[[u8; 3]]>,
    view: &View,
    opts: &RenderOptions,
) -> Image {
    let ss = opts.supersample.max(1);
    let (w, h) = (opts.width.max(1) * ss, opts.height.max(1) * ss);
    let n = vertices.len();
    let colors = colors.filter(|c| c.len() == n);
    // View coordinates.
    let q: Vec<[f64; 3]> = vertices
        .iter()
        .map(|p| {
            let d = sub(*p, view.center);
            [
                dot(d, view.axes[0]),
                dot(d, view.axes[1]),
                dot(d, view.axes[2]),
            ]
        })
        .collect();
    let mut big = vec![opts.background; w * h];
    let finite: Vec<&[f64; 3]> = q
        .iter()
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    if !finite.is_empty() {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &finite {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-300);
        let avail = (1.0 - 2.0 * opts.margin) * w.min(h) as f64;
        let s = avail / span;
        let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        let screen: Vec<[f64; 3]> = q
            .iter()
            .map(|p| {
                [
                    w as f64 / 2.0 + (p[0] - cx) * s,
                    h as f64 / 2.0 - (p[1] - cy) * s,
                    p[2] * s,
                ]
            })
            .collect();
        let base = |i: usize| -> [f64; 3] {
            let c = colors.map_or(opts.base, |c| c[i]);
            c.map(|x| x as f64)
        };
        let mut depth = vec![f64::NEG_INFINITY; w * h];
        let light = [-0.3, 0.4, 1.0];
        let ll = dot(light, light).sqrt();
        let light = light.map(|x| x / ll);
        let shade = |nrm: [f64; 3]| -> f64 {
            let l = dot(nrm, nrm).sqrt();
            if l == 0.0 {
                return 0.75;
            }
            0.35 + 0.65 * (dot(nrm, light) / l).abs()
        };
        let valid: Vec<&[usize; 3]> = faces.iter().filter(|f| f.iter().all(|&i| i < n)).collect();
        if valid.is_empty() {
            // Point splats, shaded by depth.
            let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &screen {
                if p[2].is_finite() {
                    zlo = zlo.min(p[2]);
                    zhi = zhi.max(p[2]);
                }
            }
            let r =
                ((w.min(h) as f64) / (n as f64).sqrt().max(1.0) * 0.35).clamp(1.0, 4.0 * ss as f64);
            for (i, p) in screen.iter().enumerate() {
                if !p.iter().all(|x| x.is_finite()) {
                    continue;
                }
                let t = if zhi > zlo {
                    (p[2] - zlo) / (zhi - zlo)
                } else {
                    1.0
                };
                let c = base(i).map(|x| x * (0.45 + 0.55 * t));
                let ri = r.ceil() as i64;
                for dy in -ri..=ri {
                    for dx in -ri..=ri {
                        if ((dx * dx + dy * dy) as f64) > r * r {
                            continue;
                        }
                        let (x, y) = (p[0] as i64 + dx, p[1] as i64 + dy);
                        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                            continue;
                        }
                        let k = y as usize * w + x as usize;
                        if p[2] > depth[k] {
                            depth[k] = p[2];
                            big[k] = c.map(|v| v.round().clamp(0.0, 255.0) as u8);
                        }
                    }
                }
            }
        } else {
            // Area-weighted vertex normals in view space.
            let mut nrm = vec![[0.0; 3]; n];
            for f in &valid {
                let fnm = cross(sub(q[f[1]], q[f[0]]), sub(q[f[2]], q[f[0]]));
                for &i in f.iter() {
                    for k in 0..3 {
                        nrm[i][k] += fnm[k];
                    }
                }
            }
            let lit: Vec<[f64; 3]> = (0..n).map(|i| base(i).map(|x| x * shade(nrm[i]))).collect();
            for f in &valid {
                let [a, b, c] = [screen[f[0]], screen[f[1]], screen[f[2]]];
                if ![a, b, c].iter().all(|p| p.iter().all(|x| x.is_finite())) {
                    continue;
                }
                let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
                if area.abs() < 1e-12 {
                    continue;
                }
                let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
                let x1 = (a[0].max(b[0]).max(c[0]).ceil() as i64).min(w as i64 - 1);
                let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
                let y1 = (a[1].max(b[1]).max(c[1]).ceil() as i64).min(h as i64 - 1);
                if x1 < 0 || y1 < 0 {
                    continue;
                }
                let (ca, cb, cc) = (lit[f[0]], lit[f[1]], lit[f[2]]);
                for y in y0..=y1 as usize {
                    for x in x0..=x1 as usize {
                        let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                        let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
                        let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
                        let w2 = 1.0 - w0 - w1;
                        if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                            continue;
                        }
                        let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                        let k = y * w + x;
                        if z > depth[k] {
                            depth[k] = z;
                            big[k] = std::array::from_fn(|j| {
                                (w0 * ca[j] + w1 * cb[j] + w2 * cc[j])
                                    .round()
                                    .clamp(0.0, 255.0) as u8
                            });
                        }
                    }
                }
            }
        }
    }
    // Box-filter down to the output size.
    let (ow, oh) = (opts.width.max(1), opts.height.max(1));
    let mut rgb = Vec::with_capacity(3 * ow * oh);
    for y in 0..oh {
        for x in 0..ow {
            let mut acc = [0u32; 3];
            for dy in 0..ss {
                for dx in 0..ss {
                    let p = big[(y * ss + dy) * w + x * ss + dx];
                    for k in 0..3 {
                        acc[k] += p[k] as u32;
                    }
                }
            }
            let d = (ss * ss) as u32;
            rgb.extend(acc.map(|a| ((a + d / 2) / d) as u8));
        }
    }
    Image {
        width: ow,
        height: oh,
        rgb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colormap_hits_its_stops_and_clamps() {
        assert_eq!(colormap(0.0), COLORMAP[0]);
        assert_eq!(colormap(1.0), COLORMAP[8]);
        assert_eq!(colormap(0.5), COLORMAP[4]);
        assert_eq!(colormap(-3.0), COLORMAP[0]);
        assert_eq!(colormap(f64::NAN), COLORMAP[0]);
        // Halfway between stops 0 and 1: the rounded mean.
        assert_eq!(colormap(0.0625), [70, 23, 103]);
    }

    #[test]
    fn jacobi_recovers_a_known_eigenbasis() {
        // Diagonal diag(1, 4, 9) in a rotated frame.
        let (c, s) = (0.6f64, 0.8f64);
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let d = [1.0, 4.0, 9.0];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    m[i][j] += r[i][k] * d[k] * r[j][k];
                }
            }
        }
        let (vals, vecs) = symmetric_eigen3(m);
        assert!((vals[0] - 9.0).abs() < 1e-12);
        assert!((vals[1] - 4.0).abs() < 1e-12);
        assert!((vals[2] - 1.0).abs() < 1e-12);
        // Largest: the z axis; second: column 1 of r.
        assert!((vecs[0][2].abs() - 1.0).abs() < 1e-12);
        assert!((dot(vecs[1], [-s, c, 0.0]).abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn principal_view_puts_the_long_axis_horizontal() {
        // A box 10 long in z, 4 in x, 1 in y: screen x = ±z, screen y = ±x, depth = ±y.
        let mut pts = Vec::new();
        for i in 0..=10 {
            for j in 0..=4 {
                for k in 0..=1 {
                    pts.push([
                        j as f64,
                        k as f64,
                        i as f64 + if i == 10 { 5.0 } else { 0.0 },
                    ]);
                }
            }
        }
        let v = principal_view(&pts);
        assert!((v.axes[0][2].abs() - 1.0).abs() < 1e-9);
        // Heavier tail (the outlier slab at z = 15) to the right.
        assert!(v.axes[0][2] > 0.0);
        assert!((v.axes[1][0].abs() - 1.0).abs() < 1e-9);
        assert!((v.axes[2][1].abs() - 1.0).abs() < 1e-9);
        let d = cross(v.axes[0], v.axes[1]);
        assert!((dot(d, v.axes[2]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_square_fills_the_expected_pixels_and_z_buffer_keeps_the_nearest() {
        // Two squares in the plane of the view: the near one (red) covers the centre.
        let opts = RenderOptions {
            width: 40,
            height: 40,
            margin: 0.0,
            supersample: 1,
            background: [0, 0, 0],
            ..RenderOptions::default()
        };
        let view = View {
            center: [0.0, 0.0, 0.0],
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        };
        let v = vec![
            [-1.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 1.0, 0.0],
            [-0.5, -0.5, 1.0],
            [0.5, -0.5, 1.0],
            [0.5, 0.5, 1.0],
            [-0.5, 0.5, 1.0],
        ];
        let f = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let mut col = vec![[0, 0, 255]; 4];
        col.extend(vec![[255, 0, 0]; 4]);
        // Far square drawn last: the z-buffer must still show the near one.
        let f_rev: Vec<[usize; 3]> = f.iter().rev().copied().collect();
        let img = render_view(&v, &f_rev, Some(&col), &view, &opts);
        // Facing the light's z component: shade = 0.35 + 0.65·(1/|l|).
        let s = 0.35 + 0.65 * (1.0 / (0.09f64 + 0.16 + 1.0).sqrt());
        let red = (255.0 * s).round() as u8;
        assert_eq!(img.pixel(20, 20), [red, 0, 0]);
        assert_eq!(img.pixel(2, 2), [0, 0, red]);
        let lit = img.rgb.chunks(3).filter(|p| p != &[0, 0, 0]).count();
        assert_eq!(lit, 40 * 40, "the big square spans the whole image");
        let reds = img.rgb.chunks(3).filter(|p| p[0] > 0).count();
        // The near square is half the side: 20×20 pixels.
        assert_eq!(reds, 400);
    }

    #[test]
    fn point_clouds_are_splatted_and_empty_input_gives_background() {
        let pts: Vec<[f64; 3]> = (0..50).map(|i| [i as f64, (i % 7) as f64, 0.0]).collect();
        let img = render(&pts, &[], None, &RenderOptions::default());
        let bg = [255, 255, 255];
        assert!(img.rgb.chunks(3).any(|p| p != bg));
        let empty = render(&[], &[], None, &RenderOptions::default());
        assert!(empty.rgb.chunks(3).all(|p| p == bg));
        assert!(empty.png().is_some());
    }
}
