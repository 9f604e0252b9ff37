//! `shapeprint score`: rank participants' dissimilarity matrices against a class file.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use shapeprint::eval::matrix::{Dissimilarity, Format, read_matrix};
use shapeprint::eval::significance::SignificanceConfig;
use shapeprint::html::shapes::{DisplayField, DisplayShape, thumbnail, vertex_budget};
use shapeprint::html::{HtmlExporter, ShapeEntry};
use shapeprint::io_util::{create_dir_all, write_atomic};
use shapeprint::report::{Exporter, all_exporters, markdown, score_report};
use shapeprint::shape::classes::{Order, read_cla};
use shapeprint::shape::poses::{self, Poses};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Row order of the matrices relative to the class file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderArg {
    /// Row k is the k-th model listed in the class file (psbTable).
    Cla,
    /// Row r is model id r (SHREC).
    Id,
}

/// File format of the matrices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Decide by content: .npy magic, else text, else binary of exactly 4N² bytes.
    Auto,
    /// N lines of N whitespace-separated numbers (SHREC).
    Text,
    /// N² little-endian float32, row-major (PSB).
    Binary,
    /// NumPy .npy, float32 or float64, 2-D.
    Npy,
}

/// Score dissimilarity matrices (one per method) against a PSB class file.
///
/// Writes DIR/scores.csv (psbTable averages with 95% bootstrap intervals),
/// scores-all-queries.csv, scores-class-macro.csv, per-class.csv, per-query.csv,
/// pr-curve.csv, pr-curve-per-class.csv, significance.csv, pose-ranks.csv and
/// pose-confusion.csv (with poses), summary.md and SVG figures; prints the table.
/// Every input is validated before anything is written; files are written atomically.
#[derive(Debug, Args)]
pub struct ScoreArgs {
    /// PSB class file (.cla).
    #[arg(long, value_name = "FILE.cla")]
    pub classes: PathBuf,
    /// Pose labels: one per line, line k for matrix row k.
    #[arg(long, value_name = "FILE", conflicts_with = "pose_names")]
    pub poses: Option<PathBuf>,
    /// File names, one per line in matrix row order, to take poses from with --pose-regex.
    #[arg(long, value_name = "FILE", requires = "pose_regex")]
    pub pose_names: Option<PathBuf>,
    /// Regex extracting the pose from a file name: group `pose`, else group 1, else the match.
    #[arg(long, value_name = "REGEX", requires = "pose_names")]
    pub pose_regex: Option<String>,
    /// Matrix row order: `cla` = k-th listed model in row k; `id` = model id r in row r.
    /// Required when the ids are a permutation other than the listing order.
    #[arg(long, value_enum)]
    pub order: Option<OrderArg>,
    /// Matrix file format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    pub format: FormatArg,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Bootstrap resamples for the confidence intervals.
    #[arg(long, default_value_t = 1000)]
    pub resamples: usize,
    /// Sign flips per paired randomisation test.
    #[arg(long, default_value_t = 10_000)]
    pub flips: usize,
    /// Seed of the bootstrap and randomisation streams.
    #[arg(long, default_value_t = 0x5eed)]
    pub seed: u64,
    /// Folder of the shapes (OFF/OBJ/PLY), matched to matrix rows by model id (the last
    /// number in the file name, as the class file names models): adds thumbnails and the
    /// 3D viewer (coloured by curvature) to index.html. Every file needs a distinct id
    /// that the class file lists, and every listed id a file.
    #[arg(long, value_name = "DIR")]
    pub shapes: Option<PathBuf>,
    /// Title of summary.md.
    #[arg(long, default_value = "Retrieval scores")]
    pub title: String,
    /// Matrices, one per method: PATH (named by its file stem) or NAME=PATH.
    #[arg(required = true, value_name = "MATRIX")]
    pub matrices: Vec<String>,
}

/// Split `NAME=PATH` (or a bare path named by its stem).
pub fn method_name(arg: &str) -> Result<(String, PathBuf)> {
    if !Path::new(arg).exists()
        && let Some((name, path)) = arg.split_once('=')
        && !name.is_empty()
    {
        return Ok((name.to_string(), PathBuf::from(path)));
    }
    let p = PathBuf::from(arg);
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .with_context(|| format!("{arg}: cannot name a method after this path; use NAME=PATH"))?;
    Ok((stem, p))
}

pub fn run(a: ScoreArgs) -> Result<ExitCode> {
    let cfg = SignificanceConfig {
        resamples: a.resamples,
        flips: a.flips,
        seed: a.seed,
        ..SignificanceConfig::default()
    };
    cfg.validate().context("invalid --resamples/--flips")?;
    if a.out.exists() && !a.out.is_dir() {
        bail!("{}: --out exists and is not a directory", a.out.display());
    }
    let classes = read_cla(&a.classes)?;
    let order = a.order.map(|o| match o {
        OrderArg::Cla => Order::Cla,
        OrderArg::Id => Order::Id,
    });
    let assignment = classes.assign(order, &a.classes.display().to_string())?;
    let n = assignment.len();
    let shape_files = match &a.shapes {
        Some(dir) => shape_files(dir, &classes, &a.classes)?,
        None => Default::default(),
    };
    let poses: Option<Poses> = if let Some(p) = &a.poses {
        let bytes = std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
        Some(poses::parse_pose_labels(poses::as_text(&bytes, p)?, p, n)?)
    } else if let (Some(p), Some(re)) = (&a.pose_names, &a.pose_regex) {
        let re = regex::Regex::new(re).with_context(|| format!("--pose-regex {re:?}"))?;
        let bytes = std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
        Some(poses::parse_pose_names(
            poses::as_text(&bytes, p)?,
            p,
            &re,
            n,
        )?)
    } else {
        None
    };
    let format = match a.format {
        FormatArg::Auto => Format::Auto,
        FormatArg::Text => Format::Text,
        FormatArg::Binary => Format::Binary,
        FormatArg::Npy => Format::Npy,
    };
    let mut methods: Vec<(String, Dissimilarity)> = Vec::new();
    for arg in &a.matrices {
        let (name, path) = method_name(arg)?;
        if methods.iter().any(|(m, _)| *m == name) {
            bail!("{arg}: two matrices are named {name:?}; name them with NAME=PATH");
        }
        let d = read_matrix(&path, format, n)?;
        methods.push((name, d));
    }
    let report = score_report(&a.title, &methods, &assignment, poses.as_ref(), &cfg);
    let mut files = Vec::new();
    for e in all_exporters() {
        files.extend(e.export(&report));
    }
    let (shapes, meshes, notes) = match &a.shapes {
        Some(dir) => load_shapes(
            dir,
            &shape_files,
            &assignment.row_model,
            &assignment.row_class,
        )?,
        None => (Vec::new(), Vec::new(), Vec::new()),
    };
    let html = HtmlExporter {
        matrices: methods.iter().map(|(n, d)| (n.clone(), d)).collect(),
        assignment: &assignment,
        names: assignment
            .row_model
            .iter()
            .map(|m| format!("model {m}"))
            .collect(),
        shapes,
        meshes,
        notes,
    };
    files.extend(html.export(&report));
    // Everything is validated and rendered: only now touch the output directory.
    create_dir_all(&a.out)?;
    for f in &files {
        write_atomic(&a.out.join(&f.name), &f.bytes)?;
    }
    outln!("{}", markdown::score_table(&report.psb, false));
    for note in &report.notes {
        eprintln!("note: {note}");
    }
    outln!(
        "{} methods scored; {} files written to {}",
        methods.len(),
        files.len(),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The shape file of every model id of the class file, checked as an experiment's
/// dataset is: every file has a distinct id that the class file lists, and every listed
/// id has a file.
fn shape_files(
    dir: &Path,
    classes: &shapeprint::shape::classes::ClassFile,
    cla_path: &Path,
) -> Result<std::collections::HashMap<u64, PathBuf>> {
    use shapeprint::dataset::{SHAPE_EXTENSIONS, file_name, list_files, truth};
    let paths = list_files(dir, SHAPE_EXTENSIONS).with_context(|| "--shapes")?;
    let names: Vec<String> = paths.iter().map(|p| file_name(p)).collect();
    let t = truth::from_cla(classes, cla_path, &names, false)
        .with_context(|| format!("--shapes {}", dir.display()))?;
    Ok(t.item_id.into_iter().zip(paths).collect())
}

/// Thumbnails and display meshes of the shapes in `dir` for the rows with these model
/// ids (rows without a file get neither; a note says how many).
fn load_shapes(
    dir: &Path,
    by_id: &std::collections::HashMap<u64, PathBuf>,
    row_model: &[u64],
    row_class: &[usize],
) -> Result<(Vec<ShapeEntry>, Vec<DisplayShape>, Vec<String>)> {
    use rayon::prelude::*;
    use shapeprint::shape::Shape;
    let budget = vertex_budget(row_model.len(), 2, 12_000_000);
    let loaded: Vec<Result<Option<(String, Option<Vec<u8>>, DisplayShape)>>> = row_model
        .par_iter()
        .map(|id| {
            let Some(p) = by_id.get(id) else {
                return Ok(None);
            };
            let shape = shapeprint::shape::read_shape(p)?;
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let (v, f): (&[[f64; 3]], &[[usize; 3]]) = match &shape {
                Shape::Mesh(m) => (&m.vertices, &m.faces),
                Shape::Cloud(c) => (&c.points, &[]),
            };
            let mut fields = Vec::new();
            if let Shape::Mesh(m) = &shape
                && let Ok(c) = shapeprint::geometry::curvature::curvatures(m)
            {
                fields.push(DisplayField {
                    group: "curvature".into(),
                    label: "k1 (maximum principal curvature)".into(),
                    values: c.k1.clone(),
                });
                fields.push(DisplayField {
                    group: "curvature".into(),
                    label: "H (mean curvature)".into(),
                    values: c.mean(),
                });
            }
            Ok(Some((
                name.clone(),
                thumbnail(v, f, 96),
                DisplayShape::new(&name, v, f, fields, budget),
            )))
        })
        .collect();
    let mut shapes = Vec::new();
    let mut meshes = Vec::new();
    let mut missing = 0;
    for (r, l) in loaded.into_iter().enumerate() {
        match l? {
            Some((name, thumb, mesh)) => {
                meshes.push(mesh);
                shapes.push(ShapeEntry {
                    name,
                    class: row_class[r],
                    thumbnail: thumb,
                    mesh: Some(meshes.len() - 1),
                });
            }
            None => {
                missing += 1;
                shapes.push(ShapeEntry {
                    name: format!("model {}", row_model[r]),
                    class: row_class[r],
                    thumbnail: None,
                    mesh: None,
                });
            }
        }
    }
    let notes = if missing > 0 {
        vec![format!(
            "{missing} of {} models have no shape file in {}",
            row_model.len(),
            dir.display()
        )]
    } else {
        Vec::new()
    };
    Ok((shapes, meshes, notes))
}
