//! `shapeprint figure`: thesis figures that are analyses of one class or one shape rather
//! than retrieval scores. `eigen-scaling` (Figure 3.3) and `gmm-residuals` (Figures
//! 4.3/4.4 with the LBO, 5.2/5.3 with the KLBO, 7.8/7.9 with the MFLO); the numerics are
//! in `shapeprint::figure`, see docs/figures.md.

use anyhow::{Context, Result, bail};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Subcommand};
use rayon::prelude::*;
use shapeprint::dataset::model_id;
use shapeprint::descriptor::{
    DescriptorKind, DescriptorName, DescriptorParams, LogNormParams, ShiftParams,
};
use shapeprint::experiment::retrieval::operator::{OperatorKind, OperatorParams, OperatorValue};
use shapeprint::experiment::retrieval::tagged;
use shapeprint::figure::{
    EigenScalingParams, EigenScalingResult, GmmResidualParams, GmmResidualResult, Histogram,
    eigen_scaling, gmm_residuals, normal_sample_floor,
};
use shapeprint::io_util::{create_dir_all, write_atomic};
use shapeprint::report::csv::{field, num};
use shapeprint::report::svg::{Axes, Series, line_grid};
use shapeprint::shape::classes::read_cla;
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::Spectrum;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::describe::{cloud_spectrum, mesh_spectrum};

#[derive(Debug, Subcommand)]
pub enum FigureCommand {
    /// Figure 3.3: same-class eigenvalue differences under none / five power / ln / log10
    /// scalings, each fitted by a normal distribution, with E2 (eq. 3.2).
    ///
    /// Writes OUT/eigen-scaling.csv, OUT/eigen-scaling-histograms.csv,
    /// OUT/eigenvalues.csv, OUT/table.md and OUT/eigen-scaling.svg.
    EigenScaling(EigenScalingArgs),
    /// Figures 4.3/4.4 (LBO), 5.2/5.3 (KLBO), 7.8/7.9 (MFLO): histograms of randomly
    /// chosen descriptor columns of one shape fitted by 1-D GMMs with 1..10 components,
    /// and the residual R (eq. 4.13).
    ///
    /// Writes OUT/residuals.csv, OUT/residuals-mean.csv, OUT/gmm-curves.csv,
    /// OUT/table.md, OUT/gmm-histograms.svg and OUT/gmm-residuals.svg.
    GmmResiduals(GmmResidualsArgs),
}

#[derive(Debug, Args)]
pub struct EigenScalingArgs {
    /// Dataset folder (shape files named by model id, e.g. SHREC's T12.off).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// PSB class file (.cla) naming the models by id.
    #[arg(long, value_name = "FILE.cla")]
    pub classes: PathBuf,
    /// The class whose shapes are compared (the thesis uses SHREC'10's ants).
    #[arg(long, default_value = "ants")]
    pub class: String,
    /// Number of LBO eigenvalues per shape (thesis: 300).
    #[arg(long, default_value_t = 300)]
    pub k: usize,
    /// Histogram bins (not from the thesis).
    #[arg(long, default_value_t = 50)]
    pub bins: usize,
    /// Leading eigenvalues left out (λ₁ ≈ 0).
    #[arg(long, default_value_t = 1)]
    pub skip_first: usize,
    /// Keep the files' scale (default: unit surface area, as the pipeline).
    #[arg(long)]
    pub no_unit_area: bool,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `--descriptor` of `gmm-residuals`: one of the four signatures of Figure 4.3, or all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FigureDescriptor {
    One(DescriptorName),
    /// HKS, SI-HKS, WKS and IWKS (the four rows of Figure 4.3).
    All,
}

/// The signatures of Figure 4.3's rows, in its order.
const FIGURE_DESCRIPTORS: [DescriptorName; 4] = [
    DescriptorName::Hks,
    DescriptorName::Sihks,
    DescriptorName::Wks,
    DescriptorName::Iwks,
];

/// Parses `--descriptor`: the library's names of [`FIGURE_DESCRIPTORS`], or `all`.
fn figure_descriptor() -> impl TypedValueParser<Value = FigureDescriptor> {
    let values = FIGURE_DESCRIPTORS
        .iter()
        .map(|d| PossibleValue::new(d.name()).help(d.help()))
        .chain([PossibleValue::new("all")
            .help("HKS, SI-HKS, WKS and IWKS (the four rows of Figure 4.3)")]);
    PossibleValuesParser::new(values).try_map(|s| match s.as_str() {
        "all" => Ok(FigureDescriptor::All),
        name => name.parse().map(FigureDescriptor::One),
    })
}

#[derive(Debug, Args)]
pub struct GmmResidualsArgs {
    /// Mesh or point-cloud file (OFF, OBJ or PLY; a vertex-only OFF, as `shapeprint
    /// sample` writes, is a point cloud). The thesis uses "the first model of the
    /// database": SHREC'10's T0 for Figures 4.3/4.4 and 5.2/5.3, T0 Poisson-disk sampled
    /// to ~3K points (`shapeprint sample T0.off --points 3000`) for Figures 7.8/7.9.
    #[arg(long, value_name = "FILE")]
    pub shape: PathBuf,
    /// Laplace operator, built as the retrieval pipeline's operator stage builds it
    /// (defaults of each operator). lbo (Figures 4.3/4.4) and klbo (5.2/5.3) need a
    /// triangle mesh; gl, wgl, mflo (7.8/7.9), pcdl and pbmht take a point cloud, or a
    /// mesh whose vertices (as in the file: no cleaning, no rescaling) are used as the
    /// cloud.
    #[arg(long, value_parser = super::kinds::any_operator(), default_value_t = OperatorKind::Lbo)]
    pub operator: OperatorKind,
    #[arg(long, value_parser = figure_descriptor(), default_value = "all")]
    pub descriptor: FigureDescriptor,
    /// Component counts: a range `1..10` (inclusive) or a list `1,2,5,10`.
    #[arg(long, default_value = "1..10")]
    pub components: String,
    /// Number of randomly chosen descriptor columns.
    #[arg(long, default_value_t = 5)]
    pub features: usize,
    /// Explicit 0-based column indices instead of random ones (comma-separated).
    #[arg(long, value_name = "I,J,...")]
    pub feature_index: Option<String>,
    /// Seed of the column draw and the GMM fits (HKS uses it, SI-HKS seed+1, WKS
    /// seed+2, IWKS seed+3).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Histogram bins (not from the thesis).
    #[arg(long, default_value_t = 50)]
    pub bins: usize,
    /// The component count whose fitted curves are drawn (Figure 4.3: 5); must be one of
    /// --components.
    #[arg(long, default_value_t = 5)]
    pub curve_components: usize,
    /// Number of eigenpairs [default: 300 for lbo and klbo, 100 for the point-cloud
    /// operators, as in the thesis and the pipeline's thesis experiments].
    #[arg(long)]
    pub k: Option<usize>,
    /// No curvature shift (default: the pipeline's shift, m = 0.3, eq. 4.1; on a point
    /// cloud k₁ comes from the local quadric fit).
    #[arg(long)]
    pub no_shift: bool,
    /// No log normalisation. By default the point-cloud operators' descriptors are
    /// log-normalised, all but the SI-HKS (thesis 7.3), as in the pipeline's thesis
    /// experiments; the mesh operators' never are.
    #[arg(long)]
    pub no_log_normalize: bool,
    /// Keep the file's scale (default: unit surface area, as the pipeline; lbo and klbo
    /// only: the point-cloud operators always keep the input's scale, as the pipeline).
    #[arg(long)]
    pub no_unit_area: bool,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn run(cmd: FigureCommand) -> Result<ExitCode> {
    match cmd {
        FigureCommand::EigenScaling(a) => run_eigen_scaling(a),
        FigureCommand::GmmResiduals(a) => run_gmm_residuals(a),
    }
}

fn progress(total: usize, name: &str) -> indicatif::ProgressBar {
    shapeprint::experiment::exec::progress_bar(true, total, name)
}

/// The shape files of a folder by model id (OFF / OBJ / PLY).
fn files_by_id(dir: &Path) -> Result<BTreeMap<u64, PathBuf>> {
    let rd =
        std::fs::read_dir(dir).with_context(|| format!("{}: reading the folder", dir.display()))?;
    let mut out: BTreeMap<u64, PathBuf> = BTreeMap::new();
    for e in rd {
        let p = e
            .with_context(|| format!("{}: reading the folder", dir.display()))?
            .path();
        let ext = p
            .extension()
            .map(|x| x.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        if !p.is_file() || !["off", "obj", "ply"].contains(&ext.as_str()) {
            continue;
        }
        if let Some(id) = model_id(&p)
            && let Some(prev) = out.insert(id, p.clone())
        {
            bail!(
                "{} and {} both have model id {id}",
                prev.display(),
                p.display()
            );
        }
    }
    Ok(out)
}

fn lines_csv(header: &[&str], rows: &[Vec<String>]) -> Vec<u8> {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.iter().map(|c| field(c)).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    s.into_bytes()
}

fn write(out: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    let p = out.join(name);
    write_atomic(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
    Ok(())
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

fn eigen_class_spectra(a: &EigenScalingArgs) -> Result<(Vec<u64>, Vec<Vec<f64>>)> {
    let cla = read_cla(&a.classes)?;
    let Some(class) = cla.classes.iter().find(|c| c.name == a.class) else {
        let names: Vec<&str> = cla.classes.iter().map(|c| c.name.as_str()).collect();
        bail!(
            "{}: no class `{}` (classes: {})",
            a.classes.display(),
            a.class,
            names.join(", ")
        );
    };
    let files = files_by_id(&a.data)?;
    let mut paths = Vec::with_capacity(class.models.len());
    for &id in &class.models {
        let p = files.get(&id).with_context(|| {
            format!(
                "{}: class `{}` lists model {id}, which has no shape file in {}",
                a.classes.display(),
                a.class,
                a.data.display()
            )
        })?;
        paths.push((id, p.clone()));
    }
    let pb = progress(paths.len(), "eigenpairs");
    let spectra: Vec<Result<Vec<f64>>> = paths
        .par_iter()
        .map(|(_, p)| {
            let (_, _, s) = mesh_spectrum(p, OperatorKind::Lbo, !a.no_unit_area, a.k)?;
            pb.inc(1);
            Ok(s.values)
        })
        .collect();
    pb.finish_and_clear();
    let spectra = spectra.into_iter().collect::<Result<Vec<_>>>()?;
    Ok((paths.iter().map(|(id, _)| *id).collect(), spectra))
}

fn run_eigen_scaling(a: EigenScalingArgs) -> Result<ExitCode> {
    let params = EigenScalingParams {
        bins: a.bins,
        skip_first: a.skip_first,
        ..EigenScalingParams::default()
    };
    params.validate().context("--bins")?;
    let (ids, spectra) = eigen_class_spectra(&a)?;
    let r = eigen_scaling(&spectra, &params)
        .with_context(|| format!("class `{}` of {}", a.class, a.classes.display()))?;
    create_dir_all(&a.out)?;

    let mut rows = Vec::new();
    for (id, s) in ids.iter().zip(&spectra) {
        for (i, v) in s.iter().enumerate() {
            rows.push(vec![id.to_string(), (i + 1).to_string(), num(*v)]);
        }
    }
    write(
        &a.out,
        "eigenvalues.csv",
        &lines_csv(&["model", "index", "eigenvalue"], &rows),
    )?;

    let rank = ranks(&r.scalings.iter().map(|s| s.e2).collect::<Vec<_>>());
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
    write(
        &a.out,
        "eigen-scaling.csv",
        &lines_csv(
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
    )?;
    let mut rows = Vec::new();
    for s in &r.scalings {
        let h = &s.histogram;
        for j in 0..h.bins() {
            rows.push(vec![
                s.scaling.name(),
                j.to_string(),
                num(h.lo + j as f64 * h.width()),
                num(h.lo + (j + 1) as f64 * h.width()),
                num(h.centre(j)),
                h.counts[j].to_string(),
                num(s.density[j]),
                num(s.fitted[j]),
            ]);
        }
    }
    write(
        &a.out,
        "eigen-scaling-histograms.csv",
        &lines_csv(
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
    )?;
    write(&a.out, "table.md", eigen_table(&a, &r, &rank).as_bytes())?;
    write(&a.out, "eigen-scaling.svg", eigen_svg(&r).as_bytes())?;
    let best = r
        .best()
        .map(|b| r.scalings[b].scaling.name())
        .unwrap_or_default();
    eprintln!(
        "class `{}`: {} shapes, {} differences per scaling; smallest E2: {best} → {}",
        a.class,
        r.shapes,
        r.scalings.first().map_or(0, |s| s.count),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// 1-based ranks by ascending value (ties: first listed first).
fn ranks(v: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0; v.len()];
    for (k, &i) in idx.iter().enumerate() {
        r[i] = k + 1;
    }
    r
}

fn eigen_table(a: &EigenScalingArgs, r: &EigenScalingResult, rank: &[usize]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Thesis Figure 3.3: same-class eigenvalue differences\n\n\
         Class `{}` of `{}` ({} shapes, {} ordered pairs), LBO, k = {}, {}; indices {}..{} \
         (λ₁ dropped: {}); {} bins; {} (a, b, i) dropped for a non-positive eigenvalue.\n",
        a.class,
        a.classes.display(),
        r.shapes,
        r.ordered_pairs,
        a.k,
        if a.no_unit_area {
            "file scale"
        } else {
            "unit area"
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
        .filter(|x| matches!(x.scaling, shapeprint::figure::Scaling::Power(_)))
        .map(|x| x.e2)
        .fold(f64::NEG_INFINITY, f64::max);
    let log_min = r
        .scalings
        .iter()
        .filter(|x| {
            matches!(
                x.scaling,
                shapeprint::figure::Scaling::Ln | shapeprint::figure::Scaling::Log10
            )
        })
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

fn parse_components(s: &str) -> Result<Vec<usize>> {
    let s = s.trim();
    let bad = || format!("--components {s}: expected `A..B` (inclusive) or `A,B,...`");
    let v: Vec<usize> = if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.trim().parse().with_context(bad)?;
        let b: usize = b.trim().trim_start_matches('=').parse().with_context(bad)?;
        if a == 0 || b < a {
            bail!("{}", bad());
        }
        (a..=b).collect()
    } else {
        s.split(',')
            .map(|x| x.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .with_context(bad)?
    };
    if v.is_empty() || v.contains(&0) {
        bail!("{}: component counts must be >= 1", bad());
    }
    Ok(v)
}

/// The offset of a signature's seed (HKS 0, SI-HKS 1, WKS 2, IWKS 3: its row of Figure
/// 4.3), the same whether run alone or with `all`.
fn descriptor_offset(d: DescriptorName) -> u64 {
    match d {
        DescriptorName::Sihks => 1,
        DescriptorName::Wks => 2,
        DescriptorName::Iwks => 3,
        _ => 0,
    }
}

/// The thesis's (histogram figure, residual figure) for an operator, if it has one.
fn thesis_figures(o: OperatorKind) -> Option<(&'static str, &'static str)> {
    match o {
        OperatorKind::Lbo => Some(("4.3", "4.4")),
        OperatorKind::Klbo => Some(("5.2", "5.3")),
        OperatorKind::Mflo => Some(("7.8", "7.9")),
        _ => None,
    }
}

/// The thesis's plateau of R for an operator and a signature (Figures 4.4, 5.3: ≈ 0.002
/// for every signature; Figure 7.9: ≈ 0.006 for SI-HKS, WKS, IWKS and ≈ 0.008 for HKS).
fn thesis_plateau(o: OperatorKind, descriptor: &str) -> Option<f64> {
    match o {
        OperatorKind::Lbo | OperatorKind::Klbo => Some(0.002),
        OperatorKind::Mflo if descriptor == "hks" => Some(0.008),
        OperatorKind::Mflo => Some(0.006),
        _ => None,
    }
}

/// What `gmm-residuals` computed on, for the titles and table.md.
struct GmmRun {
    operator: OperatorKind,
    k: usize,
    /// The input as used, e.g. "mesh, 1002 vertices, unit area".
    input: String,
    /// k of the point-cloud operator's neighbourhoods.
    neighbours: Option<usize>,
    log_normalized: bool,
}

/// The operator of `--shape` and its `k` smallest eigenpairs, built as the retrieval
/// pipeline's operator and spectrum stages build them: lbo / klbo by
/// [`mesh_spectrum`] (cleaned, oriented, unit area unless --no-unit-area), the
/// point-cloud operators by `build_on_points` on the cloud or the mesh's vertices as in
/// the file (the operator stage's `Shape::Mesh` + point-cloud kind), with each
/// operator's defaults and the default eigensolver options.
fn figure_spectrum(a: &GmmResidualsArgs) -> Result<(OperatorValue, Spectrum, GmmRun)> {
    let kind = a.operator;
    let (flag, label) = (kind.name(), kind.label());
    let k = a.k.unwrap_or(if kind.on_points() { 100 } else { 300 });
    let shape = read_shape(&a.shape)?;
    if !kind.on_points() {
        match (kind, &shape) {
            (_, Shape::Cloud(c)) => bail!(
                "{}: is a point cloud ({} points, no faces); --operator {flag} needs a triangle \
                 mesh (for a point cloud use --operator gl, wgl, mflo, pcdl or pbmht)",
                a.shape.display(),
                c.points.len()
            ),
            (OperatorKind::Tufted, _) => {
                bail!("--operator tufted is not available in gmm-residuals (use lbo or klbo)")
            }
            _ => {}
        }
        drop(shape);
        let (_, op, spectrum) = mesh_spectrum(&a.shape, kind, !a.no_unit_area, k)?;
        let input = format!(
            "mesh, {} vertices after cleaning, {}",
            op.operator.mass.len(),
            if a.no_unit_area {
                "file scale"
            } else {
                "unit area"
            }
        );
        let run = GmmRun {
            operator: a.operator,
            k,
            input,
            neighbours: None,
            log_normalized: false,
        };
        return Ok((op, spectrum, run));
    }
    let (points, input) = match &shape {
        Shape::Mesh(m) => (
            &m.vertices[..],
            format!(
                "mesh used as a point cloud: its {} vertices, file scale",
                m.vertices.len()
            ),
        ),
        Shape::Cloud(c) => (
            &c.points[..],
            format!("point cloud, {} points, file scale", c.points.len()),
        ),
    };
    let params = OperatorParams {
        kind,
        ..OperatorParams::default()
    };
    let (op, spectrum) = cloud_spectrum(&a.shape, points, &params, label, k)?;
    let run = GmmRun {
        operator: a.operator,
        k,
        input,
        neighbours: params.cloud_neighbours(),
        log_normalized: !a.no_log_normalize,
    };
    Ok((op, spectrum, run))
}

fn run_gmm_residuals(a: GmmResidualsArgs) -> Result<ExitCode> {
    let components = parse_components(&a.components)?;
    if !components.contains(&a.curve_components) {
        bail!(
            "--curve-components {} is not one of --components {}",
            a.curve_components,
            a.components
        );
    }
    let features = match &a.feature_index {
        None => None,
        Some(s) => Some(
            s.split(',')
                .map(|x| x.trim().parse::<usize>())
                .collect::<Result<Vec<_>, _>>()
                .with_context(|| format!("--feature-index {s}: expected I,J,... (0-based)"))?,
        ),
    };
    let params = GmmResidualParams {
        features,
        random_features: a.features,
        seed: a.seed,
        components: components.clone(),
        bins: a.bins,
        ..GmmResidualParams::default()
    };
    params.validate()?;
    let kinds: Vec<DescriptorName> = match a.descriptor {
        FigureDescriptor::All => FIGURE_DESCRIPTORS.to_vec(),
        FigureDescriptor::One(d) => vec![d],
    };
    let (op, spectrum, run) = figure_spectrum(&a)?;
    let op_flag = a.operator.name();
    let pb = progress(kinds.len(), "gmm fits");
    let mut results: Vec<(&'static str, GmmResidualResult)> = Vec::new();
    for &kind in &kinds {
        let name = kind.name();
        pb.set_message(name);
        let signature: DescriptorKind = tagged(name, None).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut dp = DescriptorParams::new(signature);
        if a.no_shift {
            dp.shift = ShiftParams::disabled();
        }
        if run.log_normalized {
            // The pipeline's setting for point-cloud descriptors (thesis 7.3):
            // `DescriptorParams::compute` leaves the SI-HKS out.
            dp.log_normalization = LogNormParams::thesis_mflo();
        }
        let d = dp
            .compute(&spectrum, Some(&op.k1), &op.operator.mass)
            .with_context(|| format!("{}: {op_flag} {name}", a.shape.display()))?;
        // Each signature draws its own columns (seed + 0, 1, 2, 3 for HKS, SI-HKS, WKS,
        // IWKS), the same whether run alone or with `all`.
        let p = GmmResidualParams {
            seed: a.seed.wrapping_add(descriptor_offset(kind)),
            ..params.clone()
        };
        let r = gmm_residuals(d.as_ref(), &p)
            .with_context(|| format!("{}: {op_flag} {name}", a.shape.display()))?;
        results.push((name, r));
        pb.inc(1);
    }
    pb.finish_and_clear();
    create_dir_all(&a.out)?;

    let mut rows = Vec::new();
    let mut curves = Vec::new();
    let mut means = Vec::new();
    for (name, r) in &results {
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
                    curves.push(vec![
                        op_flag.to_string(),
                        name.to_string(),
                        f.feature.to_string(),
                        f.components.to_string(),
                        j.to_string(),
                        num(h.lo + j as f64 * h.width()),
                        num(h.lo + (j + 1) as f64 * h.width()),
                        num(h.centre(j)),
                        h.counts[j].to_string(),
                        num(f.expected[j]),
                    ]);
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
    write(
        &a.out,
        "residuals.csv",
        &lines_csv(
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
    )?;
    write(
        &a.out,
        "residuals-mean.csv",
        &lines_csv(
            &[
                "operator",
                "descriptor",
                "components",
                "mean_r",
                "mean_r_prob",
            ],
            &means,
        ),
    )?;
    write(
        &a.out,
        "gmm-curves.csv",
        &lines_csv(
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
    )?;
    write(&a.out, "table.md", gmm_table(&a, &run, &results).as_bytes())?;
    let label = a.operator.label();
    write(
        &a.out,
        "gmm-histograms.svg",
        gmm_hist_svg(label, &results, a.curve_components).as_bytes(),
    )?;
    write(
        &a.out,
        "gmm-residuals.svg",
        gmm_residual_svg(label, &results).as_bytes(),
    )?;
    for (name, r) in &results {
        let last = r.mean_residual.last().copied().unwrap_or(f64::NAN);
        eprintln!(
            "{}: {} {name}: {} vertices, columns {:?}, mean R {:.4} ({} components) … {:.4} ({} components)",
            a.shape.display(),
            a.operator.label(),
            r.vertices,
            r.features,
            r.mean_residual[0],
            r.components[0],
            last,
            r.components.last().copied().unwrap_or(0)
        );
    }
    eprintln!("→ {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

fn gmm_table(
    a: &GmmResidualsArgs,
    run: &GmmRun,
    results: &[(&'static str, GmmResidualResult)],
) -> String {
    let mut s = String::new();
    let v = results.first().map_or(0, |r| r.1.vertices);
    let (flag, label) = (run.operator.name(), run.operator.label());
    let figures = thesis_figures(run.operator);
    match figures {
        Some((h, r)) => {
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
        a.shape.display(),
        run.input,
        run.neighbours
            .map(|n| format!(", {n} neighbours"))
            .unwrap_or_default(),
        run.k,
        if a.no_shift { "off" } else { "m = 0.3" },
        if run.log_normalized {
            "on, every signature but the SI-HKS (thesis 7.3)"
        } else {
            "off"
        },
        a.bins,
        a.seed
    );
    let comps = &results[0].1.components;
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
    if let Ok((floor, sd)) = normal_sample_floor(v, a.bins, 200, a.seed) {
        let _ = writeln!(
            s,
            "\nSampling floor: R of {v} standard-normal values against their own fitted \
             normal (a correctly specified model), {} bins, 200 trials: {floor:.4} ± {sd:.4}. \
             A fit at this level is as good as {v} samples allow.",
            a.bins
        );
    }
    let _ = writeln!(s, "\n## Against the thesis\n");
    let claim = match run.operator {
        OperatorKind::Lbo => Some(
            "Thesis (Figure 4.4, section 4.4.1): the error decreases with the number of \
             components and stabilises at ≈ 0.002 from about 5 components.",
        ),
        OperatorKind::Klbo => Some(
            "Thesis (Figure 5.3, section 5.2): the errors stabilise around 0.002 for all \
             signatures (HKS, SI-HKS, WKS, IWKS), in most cases from about 5 components.",
        ),
        OperatorKind::Mflo => Some(
            "Thesis (Figure 7.9, section 7.4.2): the errors stabilise around 0.006 for \
             SI-HKS, WKS and IWKS and around 0.008 for the HKS, from about 5 components.",
        ),
        _ => None,
    };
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
        let at = |k: usize| r.components.iter().position(|&c| c == k);
        let (imin, min) =
            r.mean_residual
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, x)| if x < acc.1 { (i, x) } else { acc },
                );
        let tail: Vec<(f64, f64)> = r
            .components
            .iter()
            .zip(r.mean_residual.iter().zip(&r.mean_residual_prob))
            .filter(|(c, _)| **c >= 5)
            .map(|(_, (a, b))| (*a, *b))
            .collect();
        let stable = if tail.is_empty() {
            "n/a (no K ≥ 5)".to_string()
        } else {
            let tmin = tail.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
            let tmax = tail.iter().map(|t| t.0).fold(0.0, f64::max);
            yes_no(tmax <= 1.5 * tmin).into()
        };
        let _ = write!(
            s,
            "| {name} | {:.4} | {} | {min:.4} (K={}) | {stable} |",
            r.mean_residual[0],
            at(5)
                .map(|i| format!("{:.4}", r.mean_residual[i]))
                .unwrap_or("n/a".into()),
            r.components[imin]
        );
        if claim.is_some()
            && let Some(plateau) = thesis_plateau(run.operator, name)
        {
            let near = |x: f64| (plateau / 2.0..=plateau * 2.0).contains(&x);
            let (r_ok, rp_ok) = if tail.is_empty() {
                ("n/a", "n/a")
            } else {
                (
                    yes_no(tail.iter().all(|t| near(t.0))),
                    yes_no(tail.iter().all(|t| near(t.1))),
                )
            };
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
    results: &[(&'static str, GmmResidualResult)],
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

fn gmm_residual_svg(operator: &str, results: &[(&'static str, GmmResidualResult)]) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn component_lists_parse() {
        assert_eq!(parse_components("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_components("2..=3").unwrap(), vec![2, 3]);
        assert_eq!(parse_components("1, 5,10").unwrap(), vec![1, 5, 10]);
        assert!(parse_components("0..3").is_err());
        assert!(parse_components("4..2").is_err());
        assert!(parse_components("a").is_err());
    }

    #[test]
    fn ranks_ascending() {
        assert_eq!(ranks(&[0.3, 0.1, 0.2]), vec![3, 1, 2]);
    }
}
