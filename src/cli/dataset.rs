//! `shapeprint dataset builtin --out DIR [--small] [--seed S] [--resolution R]`: writes
//! the built-in creatures as OFF meshes, a PSB class file, a pose file and the names.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use shapeprint::dataset::info::{ShapeSummary, duplicate_groups, min_median_max, summarize};
use shapeprint::dataset::{
    ClassSource, GroundTruth, IdSource, PoseSource, SHAPE_EXTENSIONS, TruthSpec, file_name,
    list_files,
};
use shapeprint::geometry::builtin::{
    self, ALGORITHM_VERSION, BuiltinParams, BuiltinShape, ShapeLabel, generate,
};
use shapeprint::io_util::{create_dir_all, write_atomic, write_atomic_with};
use shapeprint::shape::off::write_off_to;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Generate the built-in articulated creatures (no download needed).
    ///
    /// Writes one ASCII OFF per shape, named by its index zero-padded (`00.off`,
    /// `01.off`, ...: class-major, then instance, then pose), `classes.cla` (PSB class
    /// file; model id k is the k-th file), `poses.txt` (one pose label per line, same
    /// order), `names.txt` (one shape name per line) and `params.toml` (the generator's
    /// parameters and version).
    Builtin(BuiltinArgs),
    /// Overview of a dataset folder before a long run: how many shapes (meshes, point
    /// clouds), their sizes, the classes and their sizes, and the problems a run will
    /// meet (non-manifold edges, several components, zero-area and thin faces, coincident
    /// points, files with the same content). With a class source, the ground truth is
    /// checked as `run` checks it (exit status 1 if it is refused).
    Info(InfoArgs),
    /// Write a PSB class file (`.cla`) from a CSV or a file-name pattern, for contest use:
    /// model id k is the number in the k-th file's name when every file has a distinct
    /// one, else the file's position in natural order (printed).
    Classes(ClassesArgs),
}

/// Where the classes and poses of a folder come from (at most one class source).
#[derive(Debug, Args)]
pub struct TruthArgs {
    /// Class file: a PSB `.cla` (models by the number in the file name) or a CSV with
    /// columns `file,class` (and optionally `pose`), file names relative to DIR.
    #[arg(long, value_name = "FILE", conflicts_with = "pattern")]
    pub classes: Option<PathBuf>,
    /// With a CSV --classes: the column holding the classes (default `class`).
    #[arg(long, value_name = "NAME", requires = "classes")]
    pub class_column: Option<String>,
    /// Regular expression over each file's stem whose first capture group is its class,
    /// e.g. '^([a-z]+)[0-9]+'.
    #[arg(long, value_name = "REGEX")]
    pub pattern: Option<String>,
    /// Pose file: one label per line, line id + 1 for model id.
    #[arg(long, value_name = "FILE", conflicts_with = "pose_pattern")]
    pub poses: Option<PathBuf>,
    /// Regular expression over each file's stem giving its pose: the group named `pose`,
    /// else the first group, else the whole match.
    #[arg(long, value_name = "REGEX")]
    pub pose_pattern: Option<String>,
    /// The folder may hold only part of the models the class source lists.
    #[arg(long)]
    pub subset: bool,
}

impl TruthArgs {
    fn spec(&self) -> Option<TruthSpec> {
        let classes = match (&self.classes, &self.pattern) {
            (Some(f), _) => match (ClassSource::from_file(f.clone()), &self.class_column) {
                (ClassSource::Csv { path, .. }, Some(c)) => ClassSource::Csv {
                    path,
                    column: c.clone(),
                },
                (source, _) => source,
            },
            (None, Some(p)) => ClassSource::Pattern(p.clone()),
            (None, None) => return None,
        };
        let poses = match (&self.poses, &self.pose_pattern) {
            (Some(f), _) => Some(PoseSource::File(f.clone())),
            (None, Some(p)) => Some(PoseSource::Pattern(p.clone())),
            (None, None) => None,
        };
        Some(TruthSpec {
            classes,
            poses,
            subset: self.subset,
        })
    }
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The dataset folder (its .off, .obj and .ply files; subfolders are not read).
    pub dir: PathBuf,
    #[command(flatten)]
    pub truth: TruthArgs,
    /// List every shape with a problem (default: the first 20).
    #[arg(long)]
    pub all: bool,
}

#[derive(Debug, Args)]
pub struct ClassesArgs {
    /// The dataset folder.
    pub dir: PathBuf,
    #[command(flatten)]
    pub truth: TruthArgs,
    /// The class file to write (PSB 1).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also write the pose labels, one per model id (needs --poses, --pose-pattern or a
    /// CSV `pose` column).
    #[arg(long, value_name = "FILE")]
    pub poses_out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct BuiltinArgs {
    /// The small variant (12 shapes of a few hundred vertices, for tests).
    #[arg(long)]
    pub small: bool,
    /// Seed of the proportions and poses.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Grid cells per unit length (vertex count grows with its square).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Instances (proportion variants) per class (default 4: 48 shapes in all).
    #[arg(long, value_name = "N")]
    pub instances: Option<usize>,
    /// Poses per instance, the rest pose included (default 2).
    #[arg(long, value_name = "N")]
    pub poses: Option<usize>,
    /// Edges shorter than this many grid cells are collapsed after polygonisation
    /// (default 0.3; smaller keeps more vertices at the same resolution).
    #[arg(long, value_name = "CELLS")]
    pub min_edge: Option<f64>,
    /// Output directory (created if missing; existing files of the same names are
    /// replaced).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(cmd: DatasetCommand) -> Result<ExitCode> {
    match cmd {
        DatasetCommand::Builtin(args) => builtin_cmd(args),
        DatasetCommand::Info(args) => info_cmd(args),
        DatasetCommand::Classes(args) => classes_cmd(args),
    }
}

fn builtin_cmd(args: BuiltinArgs) -> Result<ExitCode> {
    let mut params = if args.small {
        BuiltinParams::small()
    } else {
        BuiltinParams::default()
    };
    if let Some(s) = args.seed {
        params.seed = s;
    }
    if let Some(r) = args.resolution {
        params.resolution = r;
    }
    if let Some(n) = args.instances {
        params.instances_per_class = n;
    }
    if let Some(n) = args.poses {
        params.poses_per_instance = n;
    }
    if let Some(x) = args.min_edge {
        params.min_edge = x;
    }
    params.validate()?;
    if args.out.exists() && !args.out.is_dir() {
        bail!("--out {} exists and is not a directory", args.out.display());
    }
    let shapes = generate(&params).context("generating the built-in dataset")?;
    write_dataset(&args.out, &params, &shapes)?;
    let nv: Vec<usize> = shapes.iter().map(|s| s.mesh.vertices.len()).collect();
    outln!(
        "wrote {} shapes ({} classes, {}..{} vertices) to {}",
        shapes.len(),
        params.classes.len(),
        nv.iter().min().copied().unwrap_or(0),
        nv.iter().max().copied().unwrap_or(0),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn write_dataset(dir: &Path, params: &BuiltinParams, shapes: &[BuiltinShape]) -> Result<()> {
    create_dir_all(dir)?;
    let labels: Vec<ShapeLabel> = shapes.iter().map(|s| s.label.clone()).collect();
    for s in shapes {
        let path = dir.join(builtin::off_file_name(s.label.index, shapes.len()));
        write_atomic_with(&path, |mut w| {
            write_off_to(&mut w, &s.mesh.vertices, &s.mesh.faces)
        })?;
    }
    write_atomic(
        &dir.join("classes.cla"),
        builtin::cla_text(&labels).as_bytes(),
    )?;
    write_atomic(
        &dir.join("poses.txt"),
        builtin::poses_text(&labels).as_bytes(),
    )?;
    write_atomic(
        &dir.join("names.txt"),
        builtin::names_text(&labels).as_bytes(),
    )?;
    let toml = toml::to_string(params).context("serialising the parameters")?;
    let header = format!(
        "# shapeprint {} built-in dataset, generator version {ALGORITHM_VERSION}\n",
        env!("CARGO_PKG_VERSION")
    );
    write_atomic(&dir.join("params.toml"), (header + &toml).as_bytes())?;
    Ok(())
}

/// The folder's shape files and their names, refusing an empty folder.
fn folder_files(dir: &Path) -> Result<(Vec<PathBuf>, Vec<String>)> {
    if !dir.is_dir() {
        bail!("{}: not a directory", dir.display());
    }
    let paths = list_files(dir, SHAPE_EXTENSIONS)?;
    if paths.is_empty() {
        bail!(
            "{}: no shape file (extensions {})",
            dir.display(),
            SHAPE_EXTENSIONS.join(", ")
        );
    }
    let names = paths.iter().map(|p| file_name(p)).collect();
    Ok((paths, names))
}

/// Resolve a class source given relative to the folder (a relative class or pose file is
/// looked up in the current directory first, then in the folder).
fn resolve_truth(dir: &Path, spec: &TruthSpec, names: &[String]) -> Result<GroundTruth> {
    let near = |p: &Path| -> PathBuf {
        if p.is_relative() && !p.exists() && dir.join(p).exists() {
            dir.join(p)
        } else {
            p.to_path_buf()
        }
    };
    let mut spec = spec.clone();
    spec.classes = match spec.classes {
        ClassSource::Cla(p) => ClassSource::Cla(near(&p)),
        ClassSource::Csv { path, column } => ClassSource::Csv {
            path: near(&path),
            column,
        },
        other => other,
    };
    spec.poses = spec.poses.map(|p| match p {
        PoseSource::File(f) => PoseSource::File(near(&f)),
        other => other,
    });
    Ok(shapeprint::dataset::truth::resolve(&spec, dir, names)?)
}

fn info_cmd(a: InfoArgs) -> Result<ExitCode> {
    use rayon::prelude::*;
    let (paths, names) = folder_files(&a.dir)?;
    let truth = match a.truth.spec() {
        Some(spec) => Some(resolve_truth(&a.dir, &spec, &names)?),
        None => None,
    };
    eprintln!("reading {} files…", paths.len());
    let read: Vec<Result<(ShapeSummary, String)>> = paths
        .par_iter()
        .map(|p| {
            let bytes =
                std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
            let key = blake3::hash(&bytes).to_hex().to_string();
            let shape = shapeprint::shape::read_shape(p)?;
            Ok((summarize(&shape), key))
        })
        .collect();
    let mut summaries = Vec::with_capacity(read.len());
    let mut keys = Vec::with_capacity(read.len());
    for r in read {
        let (s, k) = r?;
        summaries.push(s);
        keys.push(k);
    }
    print_overview(&a.dir, &names, &summaries);
    if let Some(t) = &truth {
        print_truth(&a.truth, t);
    }
    print_problems(&names, &summaries, &duplicate_groups(&keys), a.all);
    Ok(ExitCode::SUCCESS)
}

fn print_overview(dir: &Path, names: &[String], s: &[ShapeSummary]) {
    let meshes = s.iter().filter(|x| x.is_mesh).count();
    outln!(
        "{}: {} shapes ({meshes} meshes, {} point clouds)",
        dir.display(),
        names.len(),
        names.len() - meshes
    );
    let stat = |label: &str, v: Vec<usize>| {
        if let Some((lo, med, hi)) = min_median_max(&v) {
            outln!("  {label}: min {lo}, median {med}, max {hi}");
        }
    };
    stat("vertices", s.iter().map(|x| x.vertices).collect());
    stat(
        "faces (meshes)",
        s.iter().filter(|x| x.is_mesh).map(|x| x.faces).collect(),
    );
}

fn print_truth(a: &TruthArgs, t: &GroundTruth) {
    let source = a.spec().map(|s| s.classes.describe()).unwrap_or_default();
    let sizes = t.class_sizes();
    outln!("classes ({source}): {}", t.class_names.len());
    let width = t
        .class_names
        .iter()
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0);
    for (name, n) in t.class_names.iter().zip(&sizes) {
        outln!("  {name:<width$}  {n}");
    }
    if let Some(p) = &t.poses {
        outln!("poses: {} labels ({})", p.names.len(), p.names.join(", "));
    }
    outln!(
        "model ids: {}",
        match t.ids {
            IdSource::FileNames => "the number in each file name",
            IdSource::FileOrder =>
                "the files' positions in natural order (not every file has a distinct number)",
        }
    );
}

fn print_problems(names: &[String], s: &[ShapeSummary], dups: &[Vec<usize>], all: bool) {
    let with: Vec<usize> = (0..s.len())
        .filter(|&i| !s[i].problems.is_empty())
        .collect();
    if with.is_empty() && dups.is_empty() {
        outln!("problems: none found");
        return;
    }
    outln!("problems: {} shape(s)", with.len());
    let shown = if all { with.len() } else { with.len().min(20) };
    for &i in &with[..shown] {
        let p: Vec<String> = s[i].problems.iter().map(|p| p.to_string()).collect();
        outln!("  {}: {}", names[i], p.join("; "));
    }
    if shown < with.len() {
        outln!("  … and {} more (--all lists them)", with.len() - shown);
    }
    for g in dups {
        let n: Vec<&str> = g.iter().map(|&i| names[i].as_str()).collect();
        outln!("  same content: {}", n.join(", "));
    }
}

fn classes_cmd(a: ClassesArgs) -> Result<ExitCode> {
    let (_, names) = folder_files(&a.dir)?;
    let Some(spec) = a.truth.spec() else {
        bail!("give the classes with --pattern REGEX or --classes FILE.csv");
    };
    let truth = resolve_truth(&a.dir, &spec, &names)?;
    let text = truth.class_file()?.to_text();
    let poses = match (&a.poses_out, &truth.poses) {
        (None, _) => None,
        (Some(_), None) => {
            bail!("--poses-out needs pose labels: --poses, --pose-pattern or a CSV pose column")
        }
        (Some(out), Some(p)) => Some((out, pose_lines(&truth, p)?)),
    };
    write_atomic(&a.out, text.as_bytes())?;
    if let Some((out, lines)) = poses {
        write_atomic(out, lines.as_bytes())?;
    }
    outln!(
        "wrote {} ({} classes, {} models)",
        a.out.display(),
        truth.class_names.len(),
        names.len()
    );
    if truth.ids == IdSource::FileOrder {
        eprintln!(
            "note: model id k is the k-th file of {} in natural order (file names do not all carry a distinct number): {} = 0, {} = {}",
            a.dir.display(),
            names[0],
            names[names.len() - 1],
            names.len() - 1
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// One pose label per model id 0..=max id (a pose file's layout); ids without a file are
/// refused (the file would need a label for them).
fn pose_lines(t: &GroundTruth, p: &shapeprint::shape::poses::Poses) -> Result<String> {
    let max = t.item_id.iter().copied().max().unwrap_or(0) as usize;
    let mut lines = vec![None; max + 1];
    for (row, &id) in t.item_id.iter().enumerate() {
        lines[id as usize] = Some(p.names[p.row_pose[row]].as_str());
    }
    let mut out = String::new();
    for (id, l) in lines.iter().enumerate() {
        let Some(l) = l else {
            bail!(
                "--poses-out: model id {id} has no file, so a pose file (line id + 1) cannot be written"
            );
        };
        out.push_str(l);
        out.push('\n');
    }
    Ok(out)
}
