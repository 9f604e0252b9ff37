//! `shapeprint figure`: thesis figures that are analyses of one class or one shape rather
//! than retrieval scores. `eigen-scaling` (Figure 3.3) and `gmm-residuals` (Figures
//! 4.3/4.4 with the LBO, 5.2/5.3 with the KLBO, 7.8/7.9 with the MFLO). This file reads
//! the shapes, computes their spectra and writes the files; the numerics are in
//! `shapeprint::figure`, the files' contents in `shapeprint::report::figures`, see
//! docs/figures.md.

use anyhow::{Context, Result, bail};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Subcommand};
use rayon::prelude::*;
use shapeprint::dataset::model_id;
use shapeprint::descriptor::DescriptorName;
use shapeprint::experiment::retrieval::operator::{OperatorParams, OperatorValue};
use shapeprint::figure::{
    EigenScalingParams, FIGURE_DESCRIPTORS, GmmResidualParams, SignatureOptions, eigen_scaling,
    normal_sample_floor, signature_residuals,
};
use shapeprint::io_util::{create_dir_all, write_atomic};
use shapeprint::operator::OperatorKind;
use shapeprint::report::figures::{
    EigenScalingRun, FigureFile, GmmRun, eigen_scaling_files, gmm_residual_files,
};
use shapeprint::shape::classes::read_cla;
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::Spectrum;
use std::collections::BTreeMap;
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

/// Write `files` into `out` (created if missing).
fn write_all(out: &Path, files: &[FigureFile]) -> Result<()> {
    create_dir_all(out)?;
    for (name, bytes) in files {
        let p = out.join(name);
        write_atomic(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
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
    let run = EigenScalingRun {
        class: a.class.clone(),
        classes_file: a.classes.display().to_string(),
        k: a.k,
        unit_area: !a.no_unit_area,
        skip_first: a.skip_first,
        bins: a.bins,
    };
    write_all(&a.out, &eigen_scaling_files(&run, &ids, &spectra, &r))?;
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
        return Ok((op, spectrum, gmm_run(a, k, input, None, false)));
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
    let run = gmm_run(a, k, input, params.cloud_neighbours(), !a.no_log_normalize);
    Ok((op, spectrum, run))
}

/// What `gmm-residuals` computes on, for the titles and table.md (the sampling floor is
/// filled in once the descriptor's rows are known).
fn gmm_run(
    a: &GmmResidualsArgs,
    k: usize,
    input: String,
    neighbours: Option<usize>,
    log_normalized: bool,
) -> GmmRun {
    GmmRun {
        shape: a.shape.display().to_string(),
        operator: a.operator,
        k,
        input,
        neighbours,
        shift: !a.no_shift,
        log_normalized,
        bins: a.bins,
        seed: a.seed,
        curve_components: a.curve_components,
        sampling_floor: None,
    }
}

/// `--components`, `--feature-index` and the rest as the analysis's parameters.
fn gmm_params(a: &GmmResidualsArgs) -> Result<GmmResidualParams> {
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
        components,
        bins: a.bins,
        ..GmmResidualParams::default()
    };
    params.validate()?;
    Ok(params)
}

fn run_gmm_residuals(a: GmmResidualsArgs) -> Result<ExitCode> {
    let params = gmm_params(&a)?;
    let kinds: Vec<DescriptorName> = match a.descriptor {
        FigureDescriptor::All => FIGURE_DESCRIPTORS.to_vec(),
        FigureDescriptor::One(d) => vec![d],
    };
    let (op, spectrum, mut run) = figure_spectrum(&a)?;
    let options = SignatureOptions {
        shift: run.shift,
        log_normalize: run.log_normalized,
    };
    let pb = progress(kinds.len(), "gmm fits");
    let results = signature_residuals(
        &spectrum,
        &op.k1,
        &op.operator.mass,
        &kinds,
        options,
        &params,
        |_| pb.inc(1),
    )
    .with_context(|| format!("{}: {}", a.shape.display(), a.operator))?;
    pb.finish_and_clear();
    let v = results.first().map_or(0, |r| r.1.vertices);
    run.sampling_floor = normal_sample_floor(v, a.bins, 200, a.seed).ok();
    write_all(&a.out, &gmm_residual_files(&run, &results))?;
    for (name, r) in &results {
        let last = r.mean_residual.last().copied().unwrap_or(f64::NAN);
        eprintln!(
            "{}: {} {name}: {} vertices, columns {:?}, mean R {:.4} ({} components) … {:.4} ({} components)",
            a.shape.display(),
            a.operator.label(),
            r.vertices,
            r.features,
            r.mean_residual.first().copied().unwrap_or(f64::NAN),
            r.components.first().copied().unwrap_or(0),
            last,
            r.components.last().copied().unwrap_or(0)
        );
    }
    eprintln!("→ {}", a.out.display());
    Ok(ExitCode::SUCCESS)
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
}
