//! The files of the `figure` analyses (thesis Figures 3.3, 4.3/4.4, 5.2/5.3, 7.8/7.9):
//! CSV tables, a Markdown summary against the thesis and SVG figures, from the results
//! of [`shapeprint_numerics::figure`]. Pure: results in, (file name, bytes) out; writing them is the
//! caller's job.

use crate::report::csv::{line, num};
use crate::report::svg::{Axes, Series, line_grid};
use shapeprint_numerics::descriptor::DescriptorName;
use shapeprint_numerics::figure::{
    EigenScalingResult, GmmResidualResult, Histogram, Plateau, Scaling, thesis_gmm_figures,
    thesis_plateau,
};
use shapeprint_numerics::operator::OperatorKind;
use std::fmt::Write as _;

/// A file to write: its name in the output folder and its bytes.
pub type FigureFile = (&'static str, Vec<u8>);

/// What `eigen-scaling` computed on, for table.md.
#[derive(Debug, Clone, PartialEq)]
pub struct EigenScalingRun {
    /// The class and the class file it comes from, as shown.
    pub class: String,
    pub classes_file: String,
    /// Eigenvalues per shape.
    pub k: usize,
    /// Whether the meshes were scaled to unit area.
    pub unit_area: bool,
    pub skip_first: usize,
    pub bins: usize,
}

/// The files of Figure 3.3: eigenvalues.csv, eigen-scaling.csv,
/// eigen-scaling-histograms.csv, table.md, eigen-scaling.svg.
pub fn eigen_scaling_files(
    a: &EigenScalingRun,
    ids: &[u64],
    spectra: &[Vec<f64>],
    r: &EigenScalingResult,
) -> Vec<FigureFile> {
    let mut files = Vec::new();
    let mut rows = Vec::new();
    for (id, s) in ids.iter().zip(spectra) {
        for (i, v) in s.iter().enumerate() {
            rows.push(vec![id.to_string(), (i + 1).to_string(), num(*v)]);
        }
    }
    files.push((
        "eigenvalues.csv",
        lines_csv(&["model", "index", "eigenvalue"], &rows),
    ));

    let rank = r.ranks();
    let rows: Vec<Vec<String>> = r
        .scalings
        .iter()
        .zip(&rank)
        .map(|(s, rk)| {
            vec![
                s.scaling.name(),
                s.scaling.exponent().map(num).unwrap_or_default(),
                s.count.to_string(),
                num(s.mean),
                num(s.std),
                num(s.e2),
                rk.to_string(),
            ]
        })
        .collect();
    files.push((
        "eigen-scaling.csv",
        lines_csv(
            &[
                "scaling",
                "exponent",
                "differences",
                "mean",
                "std",
                "e2",
                "rank",
            ],
            &rows,
        ),
    ));
    let mut rows = Vec::new();
    for s in &r.scalings {
        let h = &s.histogram;
        for j in 0..h.bins() {
            let mut row = vec![s.scaling.name()];
            row.extend(bin_cells(h, j));
            row.extend([num(s.density[j]), num(s.fitted[j])]);
            rows.push(row);
        }
    }
    files.push((
        "eigen-scaling-histograms.csv",
        lines_csv(
            &[
                "scaling",
                "bin",
                "lo",
                "hi",
                "centre",
                "count",
                "density",
                "normal_density",
            ],
            &rows,
        ),
    ));
    files.push(("table.md", eigen_table(a, r, &rank).into_bytes()));
    files.push(("eigen-scaling.svg", eigen_svg(r).into_bytes()));
    files
}

fn lines_csv(header: &[&str], rows: &[Vec<String>]) -> Vec<u8> {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&line(r));
    }
    s.into_bytes()
}

/// The cells bin, lo, hi, centre and count of histogram bin `j`.
fn bin_cells(h: &Histogram, j: usize) -> [String; 5] {
    [
        j.to_string(),
        num(h.lo + j as f64 * h.width()),
        num(h.lo + (j + 1) as f64 * h.width()),
        num(h.centre(j)),
        h.counts[j].to_string(),
    ]
}

/// A histogram as a step polyline (x, height) with heights `h`, x mapped by `fx`.
fn steps(hist: &Histogram, h: &[f64], fx: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let w = hist.width();
    let mut pts = vec![(fx(hist.lo), 0.0)];
    for (j, &y) in h.iter().enumerate() {
        let a = hist.lo + j as f64 * w;
        pts.push((fx(a), y));
        pts.push((fx(a + w), y));
    }
    pts.push((fx(hist.hi), 0.0));
    pts
}

fn eigen_table(a: &EigenScalingRun, r: &EigenScalingResult, rank: &[usize]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Thesis Figure 3.3: same-class eigenvalue differences\n\n\
         Class `{}` of `{}` ({} shapes, {} ordered pairs), LBO, k = {}, {}; indices {}..{} \
         (λ₁ dropped: {}); {} bins; {} (a, b, i) dropped for a non-positive eigenvalue.\n",
        a.class,
        a.classes_file,
        r.shapes,
        r.ordered_pairs,
        a.k,
        if a.unit_area {
            "unit area"
        } else {
            "file scale"
        },
        a.skip_first + 1,
        a.k,
        a.skip_first,
        a.bins,
        r.non_positive_dropped
    );
    let _ = writeln!(s, "| scaling | differences | σ | E2 (eq. 3.2) | rank |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    for (x, rk) in r.scalings.iter().zip(rank) {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4e} | {:.4} | {} |",
            x.scaling.name(),
            x.count,
            x.std,
            x.e2,
            rk
        );
    }
    let name = |i: usize| r.scalings[i].scaling.name();
    let best = r.best().map(name).unwrap_or_default();
    let cube = r
        .scalings
        .iter()
        .position(|x| x.scaling.name() == "x^(1/3)");
    let _ = writeln!(s, "\n## Against the thesis\n");
    let _ = writeln!(s, "| thesis (Figure 3.3, section 3.2) | ours | agrees |");
    let _ = writeln!(s, "|---|---|---|");
    let _ = writeln!(
        s,
        "| the cube root has the smallest E2 of the eight scalings | smallest: {best}{} | {} |",
        cube.map(|c| format!(" (cube root ranks {} of {})", rank[c], r.scalings.len()))
            .unwrap_or_default(),
        if best == "x^(1/3)" { "yes" } else { "no" }
    );
    let power_max = r
        .scalings
        .iter()
        .filter(|x| matches!(x.scaling, Scaling::Power(_)))
        .map(|x| x.e2)
        .fold(f64::NEG_INFINITY, f64::max);
    let log_min = r
        .scalings
        .iter()
        .filter(|x| matches!(x.scaling, Scaling::Ln | Scaling::Log10))
        .map(|x| x.e2)
        .fold(f64::INFINITY, f64::min);
    if power_max.is_finite() && log_min.is_finite() {
        let _ = writeln!(
            s,
            "| the power scalings have a smaller error than the logarithms | largest power E2 {power_max:.4}, smallest log E2 {log_min:.4} | {} |",
            if power_max < log_min { "yes" } else { "no" }
        );
    }
    s
}

fn eigen_svg(r: &EigenScalingResult) -> String {
    // Standardised units z = (d − μ)/σ, heights × σ: every panel's normal is N(0, 1).
    let panels: Vec<(Axes, Vec<Series>)> = r
        .scalings
        .iter()
        .map(|x| {
            let (mu, sd) = (x.mean, x.std);
            let h: Vec<f64> = x.density.iter().map(|d| d * sd).collect();
            let hist = steps(&x.histogram, &h, |v| (v - mu) / sd);
            let (z0, z1) = ((x.histogram.lo - mu) / sd, (x.histogram.hi - mu) / sd);
            let curve: Vec<(f64, f64)> = (0..=200)
                .map(|t| {
                    let z = z0 + (z1 - z0) * t as f64 / 200.0;
                    (
                        z,
                        (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt(),
                    )
                })
                .collect();
            let ymax = h.iter().copied().fold(0.4, f64::max) * 1.05;
            (
                Axes {
                    title: format!("{}: E2 = {:.4}", x.scaling.name(), x.e2),
                    x_label: "(difference − μ) / σ".into(),
                    y_label: "density × σ".into(),
                    x_range: (z0, z1),
                    y_range: (0.0, ymax),
                },
                vec![
                    Series {
                        label: "histogram".into(),
                        points: hist,
                    },
                    Series {
                        label: "normal fit".into(),
                        points: curve,
                    },
                ],
            )
        })
        .collect();
    line_grid(
        &panels,
        &["histogram (density)".into(), "fitted normal".into()],
    )
}

/// What `gmm-residuals` computed on, for the titles and table.md.
#[derive(Debug, Clone, PartialEq)]
pub struct GmmRun {
    /// The shape file, as shown.
    pub shape: String,
    pub operator: OperatorKind,
    pub k: usize,
    /// The input as used, e.g. "mesh, 1002 vertices, unit area".
    pub input: String,
    /// k of the point-cloud operator's neighbourhoods.
    pub neighbours: Option<usize>,
    /// Whether the curvature shift was applied.
    pub shift: bool,
    pub log_normalized: bool,
    pub bins: usize,
    pub seed: u64,
    /// The component count whose fitted curves are drawn.
    pub curve_components: usize,
    /// R of standard-normal samples against their own fit (mean, sd), if computed.
    pub sampling_floor: Option<(f64, f64)>,
}

/// The files of Figures 4.3/4.4 (5.2/5.3, 7.8/7.9): residuals.csv, residuals-mean.csv,
/// gmm-curves.csv, table.md, gmm-histograms.svg, gmm-residuals.svg.
pub fn gmm_residual_files(
    run: &GmmRun,
    results: &[(DescriptorName, GmmResidualResult)],
) -> Vec<FigureFile> {
    let op_flag = run.operator.name();
    let mut files = Vec::new();
    let mut rows = Vec::new();
    let mut curves = Vec::new();
    let mut means = Vec::new();
    for (name, r) in results {
        for (fi, fits) in r.fits.iter().enumerate() {
            let h = &r.histograms[fi];
            for f in fits {
                rows.push(vec![
                    op_flag.to_string(),
                    name.to_string(),
                    f.feature.to_string(),
                    f.components.to_string(),
                    num(f.residual),
                    num(f.residual_prob),
                    num(f.log_likelihood),
                    f.iterations.to_string(),
                    f.converged.to_string(),
                ]);
                for j in 0..h.bins() {
                    let mut row = vec![
                        op_flag.to_string(),
                        name.to_string(),
                        f.feature.to_string(),
                        f.components.to_string(),
                    ];
                    row.extend(bin_cells(h, j));
                    row.push(num(f.expected[j]));
                    curves.push(row);
                }
            }
        }
        for (c, k) in r.components.iter().enumerate() {
            means.push(vec![
                op_flag.to_string(),
                name.to_string(),
                k.to_string(),
                num(r.mean_residual[c]),
                num(r.mean_residual_prob[c]),
            ]);
        }
    }
    files.push((
        "residuals.csv",
        lines_csv(
            &[
                "operator",
                "descriptor",
                "feature",
                "components",
                "r",
                "r_prob",
                "log_likelihood",
                "iterations",
                "converged",
            ],
            &rows,
        ),
    ));
    files.push((
        "residuals-mean.csv",
        lines_csv(
            &[
                "operator",
                "descriptor",
                "components",
                "mean_r",
                "mean_r_prob",
            ],
            &means,
        ),
    ));
    files.push((
        "gmm-curves.csv",
        lines_csv(
            &[
                "operator",
                "descriptor",
                "feature",
                "components",
                "bin",
                "lo",
                "hi",
                "centre",
                "count",
                "expected",
            ],
            &curves,
        ),
    ));
    files.push(("table.md", gmm_table(run, results).into_bytes()));
    let label = run.operator.label();
    files.push((
        "gmm-histograms.svg",
        gmm_hist_svg(label, results, run.curve_components).into_bytes(),
    ));
    files.push((
        "gmm-residuals.svg",
        gmm_residual_svg(label, results).into_bytes(),
    ));
    files
}

fn gmm_table(run: &GmmRun, results: &[(DescriptorName, GmmResidualResult)]) -> String {
    let mut s = String::new();
    let v = results.first().map_or(0, |r| r.1.vertices);
    let (flag, label) = (run.operator.name(), run.operator.label());
    let thesis = thesis_gmm_figures(run.operator);
    match thesis {
        Some(t) => {
            let (h, r) = (t.histograms, t.residuals);
            let _ = writeln!(s, "# Thesis Figures {h}/{r}: GMM fit residuals, {label}\n");
        }
        None => {
            let _ = writeln!(
                s,
                "# GMM fit residuals, {label}\n\nNo thesis figure for the {label}: the thesis \
                 shows the LBO (Figures 4.3/4.4), the KLBO (5.2/5.3) and the MFLO (7.8/7.9).\n"
            );
        }
    }
    let _ = writeln!(
        s,
        "Shape `{}` ({}), operator {label} (`--operator {flag}`{}), k = {}, curvature shift \
         {}, log normalisation {}; {} bins; seed {}.\n\
         R = Σ|δᵢ|/v with the histogram in counts (eq. 4.13); R/v is the same with the \
         histogram first normalised to probabilities (see docs/figures.md).\n",
        run.shape,
        run.input,
        run.neighbours
            .map(|n| format!(", {n} neighbours"))
            .unwrap_or_default(),
        run.k,
        if run.shift { "m = 0.3" } else { "off" },
        if run.log_normalized {
            "on, every signature but the SI-HKS (thesis 7.3)"
        } else {
            "off"
        },
        run.bins,
        run.seed
    );
    let comps = results.first().map_or(&[][..], |r| &r.1.components[..]);
    let _ = write!(s, "| descriptor (columns) | quantity |");
    for c in comps {
        let _ = write!(s, " K={c} |");
    }
    let _ = write!(s, "\n|---|---|");
    for _ in comps {
        let _ = write!(s, "---:|");
    }
    s.push('\n');
    for (name, r) in results {
        let cols: Vec<String> = r.features.iter().map(|f| f.to_string()).collect();
        let _ = write!(s, "| {name} ({}) | mean R |", cols.join(", "));
        for m in &r.mean_residual {
            let _ = write!(s, " {m:.4} |");
        }
        let _ = write!(s, "\n| {name} | mean R/v |");
        for m in &r.mean_residual_prob {
            let _ = write!(s, " {m:.2e} |");
        }
        s.push('\n');
    }
    if let Some((floor, sd)) = run.sampling_floor {
        let _ = writeln!(
            s,
            "\nSampling floor: R of {v} standard-normal values against their own fitted \
             normal (a correctly specified model), {} bins, 200 trials: {floor:.4} ± {sd:.4}. \
             A fit at this level is as good as {v} samples allow.",
            run.bins
        );
    }
    s.push_str(&against_the_thesis(run, results));
    s
}

/// table.md's comparison with the thesis: each signature's [`Plateau`] against the
/// operator's figure, if the thesis has one.
fn against_the_thesis(run: &GmmRun, results: &[(DescriptorName, GmmResidualResult)]) -> String {
    let mut s = String::new();
    let label = run.operator.label();
    let _ = writeln!(s, "\n## Against the thesis\n");
    let claim = thesis_gmm_figures(run.operator).map(|t| t.claim);
    match claim {
        Some(c) => {
            let _ = writeln!(
                s,
                "{c} \"Stabilises\" is read here as: mean R at K ≥ 5 never exceeds 1.5 × its \
                 minimum over K ≥ 5; \"≈ x\" as within a factor 2 (x/2–2x).\n"
            );
            let _ = writeln!(
                s,
                "| descriptor | mean R, first K | mean R at K=5 | min mean R (K) | stable from K=5 | thesis R | R ≈ thesis | R/v ≈ thesis |"
            );
            let _ = writeln!(s, "|---|---:|---:|---:|---|---:|---|---|");
        }
        None => {
            let _ = writeln!(
                s,
                "No thesis figure for the {label}; \"stable\" is read as for Figures 4.4, 5.3 \
                 and 7.9: mean R at K ≥ 5 never exceeds 1.5 × its minimum over K ≥ 5.\n"
            );
            let _ = writeln!(
                s,
                "| descriptor | mean R, first K | mean R at K=5 | min mean R (K) | stable from K=5 |"
            );
            let _ = writeln!(s, "|---|---:|---:|---:|---|");
        }
    }
    for (name, r) in results {
        let plateau = claim.and_then(|_| thesis_plateau(run.operator, *name));
        let p = Plateau::of(r, plateau);
        let stable = p.stable.map_or("n/a (no K ≥ 5)", yes_no);
        let _ = write!(
            s,
            "| {name} | {:.4} | {} | {:.4} (K={}) | {stable} |",
            p.first,
            p.at_plateau_start
                .map(|x| format!("{x:.4}"))
                .unwrap_or("n/a".into()),
            p.min,
            p.min_components
        );
        if let Some(plateau) = plateau {
            let (r_ok, rp_ok) = p
                .near
                .map_or(("n/a", "n/a"), |(a, b)| (yes_no(a), yes_no(b)));
            let _ = write!(s, " {plateau} | {r_ok} | {rp_ok} |");
        }
        s.push('\n');
    }
    s
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn gmm_hist_svg(
    operator: &str,
    results: &[(DescriptorName, GmmResidualResult)],
    curve_k: usize,
) -> String {
    let mut panels = Vec::new();
    for (name, r) in results {
        let ci = r.components.iter().position(|&c| c == curve_k).unwrap_or(0);
        for (fi, h) in r.histograms.iter().enumerate() {
            let counts: Vec<f64> = h.counts.iter().map(|&c| c as f64).collect();
            let fit = &r.fits[fi][ci];
            let curve: Vec<(f64, f64)> = (0..h.bins())
                .map(|j| (h.centre(j), fit.expected[j]))
                .collect();
            let ymax = counts
                .iter()
                .chain(&fit.expected)
                .copied()
                .fold(1.0, f64::max)
                * 1.05;
            panels.push((
                Axes {
                    title: format!(
                        "{operator} {name} column {}: R = {:.3}",
                        fit.feature, fit.residual
                    ),
                    x_label: "descriptor value".into(),
                    y_label: "vertices per bin".into(),
                    x_range: (h.lo, h.hi),
                    y_range: (0.0, ymax),
                },
                vec![
                    Series {
                        label: "histogram".into(),
                        points: steps(h, &counts, |x| x),
                    },
                    Series {
                        label: format!("GMM, {curve_k} components"),
                        points: curve,
                    },
                ],
            ));
        }
    }
    line_grid(
        &panels,
        &[
            "histogram (counts)".into(),
            format!("GMM with {curve_k} components, v·width·p(midpoint)"),
        ],
    )
}

fn gmm_residual_svg(operator: &str, results: &[(DescriptorName, GmmResidualResult)]) -> String {
    let nf = results.first().map_or(0, |r| r.1.features.len());
    let panels: Vec<(Axes, Vec<Series>)> = results
        .iter()
        .map(|(name, r)| {
            let mut series: Vec<Series> = r
                .fits
                .iter()
                .map(|fits| Series {
                    label: format!("column {}", fits[0].feature),
                    points: fits
                        .iter()
                        .map(|f| (f.components as f64, f.residual))
                        .collect(),
                })
                .collect();
            series.push(Series {
                label: "mean".into(),
                points: r
                    .components
                    .iter()
                    .zip(&r.mean_residual)
                    .map(|(&c, &m)| (c as f64, m))
                    .collect(),
            });
            let ymax = r
                .fits
                .iter()
                .flatten()
                .map(|f| f.residual)
                .fold(0.0, f64::max)
                .max(1e-9)
                * 1.05;
            let (c0, c1) = (
                *r.components.iter().min().unwrap_or(&1) as f64,
                *r.components.iter().max().unwrap_or(&1) as f64,
            );
            (
                Axes {
                    title: format!("{operator} {name}: R (eq. 4.13)"),
                    x_label: "GMM components".into(),
                    y_label: "R".into(),
                    x_range: (c0, c1.max(c0 + 1.0)),
                    y_range: (0.0, ymax),
                },
                series,
            )
        })
        .collect();
    let mut labels: Vec<String> = (1..=nf).map(|i| format!("random column {i}")).collect();
    labels.push("mean over the columns (thesis: black line)".into());
    line_grid(&panels, &labels)
}
