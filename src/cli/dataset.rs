//! `shapeprint dataset builtin --out DIR [--small] [--seed S] [--resolution R]`: writes
//! the built-in creatures as OFF meshes, a PSB class file, a pose file and the names.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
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
    /// Output directory (created if missing; existing files of the same names are
    /// replaced).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(cmd: DatasetCommand) -> Result<ExitCode> {
    match cmd {
        DatasetCommand::Builtin(args) => builtin_cmd(args),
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
