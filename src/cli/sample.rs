//! `shapeprint sample MESH|DIR --points N --seed S [--rotate] --out FILE.off|DIR2`:
//! mesh → point cloud by Poisson-disk sampling (weighted sample elimination, Yuksel
//! 2015), optionally followed by a uniformly random rotation (the PRoNTo protocol).

use anyhow::{Context, Result, bail};
use clap::Args;
use rayon::prelude::*;
use shapeprint::geometry::sampling::{
    SamplingParams, poisson_disk_sample, random_rotation, rotate_points,
};
use shapeprint::io_util::{create_dir_all, write_atomic};
use shapeprint::shape::off::write_cloud_off;
use shapeprint::shape::{PointCloud, Shape, read_shape};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Sample a mesh (or every mesh of a dataset folder) to a Poisson-disk point cloud.
///
/// One file: writes a vertex-only OFF (a point cloud) to --out, sampled with --seed.
/// A folder: samples every .off/.obj/.ply file in it (not recursive) to
/// `--out/<stem>.off` and copies its .cla class files; each shape's seed is derived
/// from --seed and its file name, so a shape's cloud does not depend on the others.
/// --rotate applies a rotation drawn uniformly from SO(3) (its seed is derived from
/// the shape's sampling seed).
#[derive(Debug, Args)]
pub struct SampleArgs {
    /// A mesh file (OFF, OBJ, PLY) or a folder of them.
    #[arg(value_name = "MESH|DIR")]
    pub input: PathBuf,
    /// Points per cloud.
    #[arg(long, default_value_t = 3000)]
    pub points: usize,
    /// Seed of the sampling (and rotation).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Rotate each cloud by a random rigid rotation.
    #[arg(long)]
    pub rotate: bool,
    /// Output file (.off) for one mesh, output folder for a folder.
    #[arg(long, value_name = "FILE.off|DIR")]
    pub out: PathBuf,
}

/// A seed derived from a parent seed and a label (BLAKE3, first 8 bytes).
fn derive_seed(seed: u64, label: &str) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(b"shapeprint sample v1\0");
    h.update(&seed.to_le_bytes());
    h.update(label.as_bytes());
    let bytes = h.finalize();
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes.as_bytes()[..8]);
    u64::from_le_bytes(b)
}

fn sample_one(path: &Path, points: usize, seed: u64, rotate: bool) -> Result<PointCloud> {
    let mesh = match read_shape(path)? {
        Shape::Mesh(m) => m,
        Shape::Cloud(_) => bail!(
            "{}: is a point cloud (no faces); sampling needs a triangle mesh",
            path.display()
        ),
    };
    let params = SamplingParams {
        points,
        seed,
        ..SamplingParams::default()
    };
    let mut cloud = poisson_disk_sample(&mesh, &params)
        .with_context(|| format!("{}: Poisson-disk sampling", path.display()))?;
    if rotate {
        let r = random_rotation(derive_seed(seed, "rotation"));
        cloud.points = rotate_points(&cloud.points, &r);
    }
    Ok(cloud)
}

fn is_mesh_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("off" | "obj" | "ply")
    )
}

pub fn run(args: SampleArgs) -> Result<ExitCode> {
    if args.points == 0 {
        bail!("--points must be at least 1");
    }
    if !args.input.is_dir() {
        let cloud = sample_one(&args.input, args.points, args.seed, args.rotate)?;
        write_atomic(&args.out, write_cloud_off(&cloud).as_bytes())?;
        eprintln!(
            "{}: {} points → {}",
            args.input.display(),
            cloud.points.len(),
            args.out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let mut meshes = Vec::new();
    let mut class_files = Vec::new();
    for entry in std::fs::read_dir(&args.input)
        .with_context(|| format!("{}: reading the folder", args.input.display()))?
    {
        let path = entry
            .with_context(|| format!("{}: reading the folder", args.input.display()))?
            .path();
        if !path.is_file() {
            continue;
        }
        if is_mesh_file(&path) {
            meshes.push(path);
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("cla"))
        {
            class_files.push(path);
        }
    }
    meshes.sort();
    class_files.sort();
    if meshes.is_empty() {
        bail!(
            "{}: no .off/.obj/.ply file in the folder",
            args.input.display()
        );
    }
    let mut stems = std::collections::BTreeMap::new();
    for p in &meshes {
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_owned();
        if let Some(prev) = stems.insert(stem.clone(), p.clone()) {
            bail!(
                "{} and {} would both be written to {stem}.off",
                prev.display(),
                p.display()
            );
        }
    }
    create_dir_all(&args.out)?;
    let results: Vec<Result<usize>> = meshes
        .par_iter()
        .map(|path| {
            let name = path
                .file_name()
                .and_then(|s| s.to_str())
                .unwrap_or_default();
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default();
            let cloud = sample_one(path, args.points, derive_seed(args.seed, name), args.rotate)?;
            write_atomic(
                &args.out.join(format!("{stem}.off")),
                write_cloud_off(&cloud).as_bytes(),
            )?;
            Ok(cloud.points.len())
        })
        .collect();
    let mut total = 0;
    for r in results {
        total += r?;
    }
    for cla in &class_files {
        let bytes = std::fs::read(cla).with_context(|| format!("{}: reading", cla.display()))?;
        let name = cla.file_name().map(PathBuf::from).unwrap_or_default();
        write_atomic(&args.out.join(name), &bytes)?;
    }
    eprintln!(
        "{}: {} shapes, {} points, {} class file(s) → {}",
        args.input.display(),
        meshes.len(),
        total,
        class_files.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_differ_and_are_stable() {
        assert_eq!(derive_seed(1, "a.off"), derive_seed(1, "a.off"));
        assert_ne!(derive_seed(1, "a.off"), derive_seed(1, "b.off"));
        assert_ne!(derive_seed(1, "a.off"), derive_seed(2, "a.off"));
    }
}
