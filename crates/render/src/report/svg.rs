//! Hand-written SVG figures (no plotting crate): line charts (PR curves), bar charts
//! (pose ranks, per-class error), and small multiples of either, with axis labels,
//! ticks and legends.

use super::{Exporter, OutputFile, ScoreReport, class_error_totals};

/// Writes `pr-curves.svg`, `pr-per-class.svg`, `class-error.svg` and, with poses,
/// `pose-ranks.svg` and `pose-ranks-accumulated.svg`.
pub struct SvgExporter;

/// Colour `i` of a 10-colour qualitative palette (Tableau 10).
pub fn colour(i: usize) -> &'static str {
    const P: [&str; 10] = [
        "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
        "#9c755f", "#bab0ac",
    ];
    P[i % P.len()]
}

/// Dash pattern for series `i` (solid for the first 10, then dashed, dotted, …).
pub fn dash(i: usize) -> &'static str {
    const D: [&str; 4] = ["", "6,3", "2,2", "8,3,2,3"];
    D[(i / 10) % D.len()]
}

/// Escape text for SVG.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A named series of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Axis ranges and labels of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(hi > lo) {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let mut out = Vec::new();
    for k in first.. {
        let t = k as f64 * step;
        if t > hi + step * 1e-9 || out.len() > 1000 {
            break;
        }
        out.push(t);
    }
    out
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Where a panel goes: its top-left corner (x, y) and size w × h, in pixels.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

/// Draw the frame, ticks, grid and labels of a panel in `at` (the plot area is inset,
/// `bottom` pixels below it); returns the mapping from data to pixels.
fn frame(
    out: &mut String,
    at: Rect,
    ax: &Axes,
    x_ticks: bool,
    bottom: f64,
) -> impl Fn(f64, f64) -> (f64, f64) + use<> {
    let Rect { x, y, w, h } = at;
    let (l, r, t, b) = (x + 52.0, x + w - 12.0, y + 26.0, y + h - bottom);
    let (x0, x1) = ax.x_range;
    let (y0, y1) = ax.y_range;
    let sx = (r - l) / (x1 - x0).max(f64::MIN_POSITIVE);
    let sy = (b - t) / (y1 - y0).max(f64::MIN_POSITIVE);
    out.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"13\" font-weight=\"bold\">{}</text>\n",
        (l + r) / 2.0, y + 16.0, esc(&ax.title)
    ));
    for v in nice_ticks(y0, y1, 5) {
        let py = b - (v - y0) * sy;
        out.push_str(&format!(
            "<line x1=\"{l:.1}\" y1=\"{py:.1}\" x2=\"{r:.1}\" y2=\"{py:.1}\" stroke=\"#e5e5e5\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"10\">{}</text>\n",
            l - 4.0, py + 3.5, fmt_tick(v)
        ));
    }
    if x_ticks {
        for v in nice_ticks(x0, x1, 5) {
            let px = l + (v - x0) * sx;
            out.push_str(&format!(
                "<line x1=\"{px:.1}\" y1=\"{t:.1}\" x2=\"{px:.1}\" y2=\"{b:.1}\" stroke=\"#e5e5e5\"/>\n<text x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"10\">{}</text>\n",
                b + 13.0, fmt_tick(v)
            ));
        }
    }
    out.push_str(&format!(
        "<rect x=\"{l:.1}\" y=\"{t:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"#333\"/>\n",
        r - l, b - t
    ));
    out.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"11\">{}</text>\n",
        (l + r) / 2.0,
        y + h - 6.0,
        esc(&ax.x_label)
    ));
    out.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"11\" transform=\"rotate(-90 {:.1} {:.1})\">{}</text>\n",
        x + 14.0, (t + b) / 2.0, x + 14.0, (t + b) / 2.0, esc(&ax.y_label)
    ));
    move |vx: f64, vy: f64| (l + (vx - x0) * sx, b - (vy - y0) * sy)
}

fn line_panel(out: &mut String, at: Rect, ax: &Axes, series: &[Series]) {
    let map = frame(out, at, ax, true, 40.0);
    for (i, s) in series.iter().enumerate() {
        let pts: Vec<String> = s
            .points
            .iter()
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|&(a, b)| {
                let (px, py) = map(a, b);
                format!("{px:.1},{py:.1}")
            })
            .collect();
        if pts.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"1.6\" stroke-dasharray=\"{}\" points=\"{}\"><title>{}</title></polyline>\n",
            colour(i), dash(i), pts.join(" "), esc(&s.label)
        ));
    }
}

fn legend(
    out: &mut String,
    x: f64,
    y: f64,
    labels: &[String],
    row_h: f64,
    col_w: f64,
    rows_per_col: usize,
) {
    for (i, l) in labels.iter().enumerate() {
        let (cx, cy) = (
            x + (i / rows_per_col) as f64 * col_w,
            y + (i % rows_per_col) as f64 * row_h,
        );
        out.push_str(&format!(
            "<line x1=\"{cx:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"2.5\" stroke-dasharray=\"{}\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"11\">{}</text>\n",
            cy, cx + 22.0, cy, colour(i), dash(i), cx + 27.0, cy + 4.0, esc(l)
        ));
    }
}

fn doc(w: f64, h: f64, body: &str) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"Helvetica, Arial, sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{body}</svg>\n"
    )
}

/// A line chart with a legend on the right.
pub fn line_chart(ax: &Axes, series: &[Series]) -> String {
    let rows_per_col = 28usize;
    let cols = series.len().div_ceil(rows_per_col).max(1);
    let (pw, ph) = (560.0, 440.0);
    let w = pw + 20.0 + cols as f64 * 190.0;
    let mut body = String::new();
    let at = Rect {
        x: 0.0,
        y: 0.0,
        w: pw,
        h: ph,
    };
    line_panel(&mut body, at, ax, series);
    let labels: Vec<String> = series.iter().map(|s| s.label.clone()).collect();
    legend(
        &mut body,
        pw + 10.0,
        36.0,
        &labels,
        14.0,
        190.0,
        rows_per_col,
    );
    let h = ph.max(36.0 + rows_per_col.min(series.len()) as f64 * 14.0 + 10.0);
    doc(w, h, &body)
}

/// The small-multiples layout: `n` panels in cells of `cell_w` × `cell_h`, up to four
/// a row.
struct Grid {
    cols: usize,
    rows: usize,
    cell_w: f64,
    cell_h: f64,
}

impl Grid {
    fn new(n: usize, cell_w: f64, cell_h: f64) -> Grid {
        let cols = n.clamp(1, 4);
        let rows = n.div_ceil(cols).max(1);
        Grid {
            cols,
            rows,
            cell_w,
            cell_h,
        }
    }

    /// Panel `k`: its cell's top-left corner, of size `w` × `h`.
    fn panel(&self, k: usize, w: f64, h: f64) -> Rect {
        let x = (k % self.cols) as f64 * self.cell_w;
        let y = (k / self.cols) as f64 * self.cell_h;
        Rect { x, y, w, h }
    }

    fn width(&self) -> f64 {
        self.cols as f64 * self.cell_w
    }

    fn height(&self) -> f64 {
        self.rows as f64 * self.cell_h
    }
}

/// Small multiples of line charts (one panel per entry) with one shared legend.
pub fn line_grid(panels: &[(Axes, Vec<Series>)], legend_labels: &[String]) -> String {
    let (pw, ph) = (300.0, 250.0);
    let grid = Grid::new(panels.len(), pw, ph);
    let mut body = String::new();
    for (k, (ax, s)) in panels.iter().enumerate() {
        line_panel(&mut body, grid.panel(k, pw, ph), ax, s);
    }
    let lcols = 4usize;
    let lrows = legend_labels.len().div_ceil(lcols).max(1);
    let ly = grid.height() + 16.0;
    let lw = (grid.width() - 20.0) / lcols as f64;
    legend(&mut body, 20.0, ly, legend_labels, 14.0, lw, lrows);
    doc(grid.width(), ly + lrows as f64 * 14.0 + 10.0, &body)
}

fn bar_panel(out: &mut String, at: Rect, ax: &Axes, cats: &[String], values: &[f64], col: &str) {
    let n = cats.len().max(1);
    let ax = Axes {
        x_range: (0.0, n as f64),
        ..ax.clone()
    };
    let map = frame(out, at, &ax, false, 85.0);
    for (i, (c, &v)) in cats.iter().zip(values).enumerate() {
        let (x0, y0) = map(i as f64 + 0.15, v.max(ax.y_range.0));
        let (x1, y1) = map(i as f64 + 0.85, ax.y_range.0);
        out.push_str(&format!(
            "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{col}\"><title>{}: {}</title></rect>\n",
            (x1 - x0).max(0.5), (y1 - y0).max(0.0), esc(c), fmt_tick(v)
        ));
        let (tx, ty) = map(i as f64 + 0.5, ax.y_range.0);
        out.push_str(&format!(
            "<text x=\"{tx:.1}\" y=\"{:.1}\" font-size=\"10\" text-anchor=\"end\" transform=\"rotate(-40 {tx:.1} {:.1})\">{}</text>\n",
            ty + 12.0, ty + 12.0, esc(c)
        ));
    }
}

/// A bar chart (categories along x).
pub fn bar_chart(ax: &Axes, cats: &[String], values: &[f64]) -> String {
    let w = (120.0 + 34.0 * cats.len() as f64).max(420.0);
    let h = 380.0;
    let mut body = String::new();
    let at = Rect {
        x: 0.0,
        y: 0.0,
        w,
        h: h - 40.0,
    };
    bar_panel(&mut body, at, ax, cats, values, colour(0));
    doc(w, h, &body)
}

/// Small multiples of bar charts.
pub fn bar_grid(panels: &[(Axes, Vec<f64>)], cats: &[String]) -> String {
    let pw = (110.0 + 30.0 * cats.len() as f64).max(280.0);
    let ph = 260.0;
    let grid = Grid::new(panels.len(), pw, ph + 40.0);
    let mut body = String::new();
    for (k, (ax, v)) in panels.iter().enumerate() {
        bar_panel(&mut body, grid.panel(k, pw, ph), ax, cats, v, colour(k));
    }
    doc(grid.width(), grid.height(), &body)
}

fn max_or(values: impl Iterator<Item = f64>, floor: f64) -> f64 {
    let m = values.filter(|v| v.is_finite()).fold(0.0f64, f64::max);
    if m > 0.0 { m * 1.05 } else { floor }
}

impl Exporter for SvgExporter {
    fn export(&self, r: &ScoreReport) -> Vec<OutputFile> {
        let mut files = Vec::new();
        let mut add = |name: &str, s: String| files.push(OutputFile::text(name, s));
        let pr_axes = |title: String| Axes {
            title,
            x_label: "Recall".into(),
            y_label: "Precision".into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
        };
        let series: Vec<Series> =
            r.pr.iter()
                .map(|c| Series {
                    label: c.label.clone(),
                    points: r
                        .recall
                        .iter()
                        .copied()
                        .zip(c.precision.iter().copied())
                        .collect(),
                })
                .collect();
        add(
            "pr-curves.svg",
            line_chart(&pr_axes("Precision-recall, all methods".into()), &series),
        );

        let methods: Vec<String> = r.pr.iter().map(|c| c.label.clone()).collect();
        let mut classes: Vec<String> = Vec::new();
        for c in &r.per_class {
            if c.pr.is_some() && !classes.contains(&c.class) {
                classes.push(c.class.clone());
            }
        }
        let panels: Vec<(Axes, Vec<Series>)> = classes
            .iter()
            .map(|class| {
                let s = methods
                    .iter()
                    .map(|m| Series {
                        label: m.clone(),
                        points: r
                            .per_class
                            .iter()
                            .find(|c| &c.class == class && &c.method == m)
                            .and_then(|c| c.pr.as_ref())
                            .map(|pr| r.recall.iter().copied().zip(pr.iter().copied()).collect())
                            .unwrap_or_default(),
                    })
                    .collect();
                (pr_axes(class.clone()), s)
            })
            .collect();
        add("pr-per-class.svg", line_grid(&panels, &methods));

        let mut totals = class_error_totals(r);
        totals.sort_by(|a, b| b.2.total_cmp(&a.2));
        let cats: Vec<String> = totals.iter().map(|t| t.0.clone()).collect();
        let vals: Vec<f64> = totals.iter().map(|t| t.2).collect();
        add(
            "class-error.svg",
            bar_chart(
                &Axes {
                    title: format!("Per-class error summed over {} methods", methods.len()),
                    x_label: "Class (hardest first)".into(),
                    y_label: "Σ (1 − area under PR)".into(),
                    x_range: (0.0, 1.0),
                    y_range: (0.0, max_or(vals.iter().copied(), 1.0)),
                },
                &cats,
                &vals,
            ),
        );

        if let Some(p) = &r.poses {
            let ymax = max_or(
                p.rank_sums
                    .iter()
                    .flat_map(|(_, v)| v.iter().map(|&x| x as f64)),
                1.0,
            );
            let panels: Vec<(Axes, Vec<f64>)> = p
                .rank_sums
                .iter()
                .map(|(m, v)| {
                    (
                        Axes {
                            title: m.clone(),
                            x_label: "Pose".into(),
                            y_label: "Accumulated rank".into(),
                            x_range: (0.0, 1.0),
                            y_range: (0.0, ymax),
                        },
                        v.iter().map(|&x| x as f64).collect(),
                    )
                })
                .collect();
            add("pose-ranks.svg", bar_grid(&panels, &p.poses));
            let acc: Vec<f64> = (0..p.poses.len())
                .map(|k| p.rank_sums.iter().map(|(_, v)| v[k] as f64).sum())
                .collect();
            add(
                "pose-ranks-accumulated.svg",
                bar_chart(
                    &Axes {
                        title: format!("Pose ranks accumulated over {} methods", p.rank_sums.len()),
                        x_label: "Pose".into(),
                        y_label: "Accumulated rank (higher = harder)".into(),
                        x_range: (0.0, 1.0),
                        y_range: (0.0, max_or(acc.iter().copied(), 1.0)),
                    },
                    &p.poses,
                    &acc,
                ),
            );
        }
        files
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        let t: Vec<String> = nice_ticks(0.0, 1.0, 5).into_iter().map(fmt_tick).collect();
        assert_eq!(t, vec!["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert_eq!(nice_ticks(0.0, 550.0, 5), vec![0.0, 200.0, 400.0]);
    }

    #[test]
    fn line_chart_has_series_labels_and_axes() {
        let ax = Axes {
            title: "T".into(),
            x_label: "Recall".into(),
            y_label: "Precision".into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
        };
        let s = line_chart(
            &ax,
            &[Series {
                label: "a<b".into(),
                points: vec![(0.0, 1.0), (1.0, 0.5)],
            }],
        );
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains(">Recall<") && s.contains(">Precision<") && s.contains("a&lt;b"));
        // (0,1) maps to the top-left corner of the plot area, (1, 0.5) to mid-height right.
        assert!(s.contains("points=\"52.0,26.0 548.0,213.0\""), "{s}");
    }
}
