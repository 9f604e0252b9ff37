//! `shapeprint dataset builtin [--small] [--seed S] [--resolution R] --out DIR`: writes the
//! built-in creatures as OFF meshes, a PSB class file and a pose file.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use shapeprint::geometry::builtin::{BuiltinParams, BuiltinShape, generate};
use shapeprint::io_util::{create_dir_all, write_atomic, write_atomic_with};
use shapeprint::shape::Mesh;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Generate the built-in articulated creatures (no download needed).
    ///
    /// Writes `<k>.off` for shape k (0-based, class-major, then instance, then pose),
    /// `classes.cla` (PSB class file: model id k is file `<k>.off`), `poses.txt` (one pose
    /// label per line, same order) and `names.txt` (one shape name per line).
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
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(cmd: DatasetCommand) -> Result<ExitCode> {
    match cmd {
        DatasetCommand::Builtin(args) => builtin(args),
    }
}

fn builtin(args: BuiltinArgs) -> Result<ExitCode> {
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
    let shapes = generate(&params).context("generating the built-in dataset")?;
    write_dataset(&args.out, &shapes)?;
    let nv: Vec<usize> = shapes.iter().map(|s| s.mesh.vertices.len()).collect();
    println!(
        "wrote {} shapes ({} classes, {}..{} vertices) to {}",
        shapes.len(),
        params.classes.len(),
        nv.iter().min().copied().unwrap_or(0),
        nv.iter().max().copied().unwrap_or(0),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn write_dataset(dir: &Path, shapes: &[BuiltinShape]) -> Result<()> {
    create_dir_all(dir)?;
    for (k, s) in shapes.iter().enumerate() {
        let path = dir.join(format!("{k}.off"));
        write_atomic_with(&path, |w| write_off(w, &s.mesh))?;
    }
    write_atomic(&dir.join("classes.cla"), cla_text(shapes).as_bytes())?;
    let mut poses = String::new();
    let mut names = String::new();
    for s in shapes {
        poses.push_str(&s.pose);
        poses.push('\n');
        names.push_str(&s.name);
        names.push('\n');
    }
    write_atomic(&dir.join("poses.txt"), poses.as_bytes())?;
    write_atomic(&dir.join("names.txt"), names.as_bytes())?;
    Ok(())
}

/// ASCII OFF. Coordinates use Rust's shortest round-trip formatting, so reading the file
/// back gives the same `f64` values.
fn write_off(w: &mut dyn Write, m: &Mesh) -> std::io::Result<()> {
    writeln!(w, "OFF")?;
    writeln!(w, "{} {} 0", m.vertices.len(), m.faces.len())?;
    for p in &m.vertices {
        writeln!(w, "{:?} {:?} {:?}", p[0], p[1], p[2])?;
    }
    for f in &m.faces {
        writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
    }
    Ok(())
}

/// PSB class file: `PSB 1`, `nclasses nmodels`, then per class (in order of first
/// appearance) a blank line, `name parent count` (parent 0) and the model ids.
fn cla_text(shapes: &[BuiltinShape]) -> String {
    let mut classes: Vec<(&str, Vec<usize>)> = Vec::new();
    for (k, s) in shapes.iter().enumerate() {
        match classes.iter_mut().find(|(c, _)| *c == s.class) {
            Some((_, ids)) => ids.push(k),
            None => classes.push((&s.class, vec![k])),
        }
    }
    let mut out = format!("PSB 1\n{} {}\n", classes.len(), shapes.len());
    for (name, ids) in classes {
        out.push_str(&format!("\n{name} 0 {}\n", ids.len()));
        for id in ids {
            out.push_str(&format!("{id}\n"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(name: &str, class: &str) -> BuiltinShape {
        BuiltinShape {
            name: name.into(),
            class: class.into(),
            pose: "rest".into(),
            mesh: Mesh {
                vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.5, 0.0]],
                faces: vec![[0, 1, 2]],
            },
        }
    }

    #[test]
    fn cla_lists_classes_in_order_with_model_ids() {
        let s = [shape("a0", "a"), shape("a1", "a"), shape("b0", "b")];
        assert_eq!(cla_text(&s), "PSB 1\n2 3\n\na 0 2\n0\n1\n\nb 0 1\n2\n");
    }

    #[test]
    fn off_round_trips_coordinates() {
        let mut m = shape("x", "x").mesh;
        m.vertices[1] = [0.1 + 0.2, -1e-17, 12345.678901234567];
        let mut buf = Vec::new();
        write_off(&mut buf, &m).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "OFF");
        assert_eq!(lines[1], "3 1 0");
        let xs: Vec<f64> = lines[3].split(' ').map(|t| t.parse().unwrap()).collect();
        assert_eq!(xs, m.vertices[1].to_vec());
        assert_eq!(lines[5], "3 0 1 2");
    }

    #[test]
    fn writes_every_file() {
        let d = tempfile::tempdir().unwrap();
        let s = [shape("a0", "a"), shape("b0", "b")];
        write_dataset(d.path(), &s).unwrap();
        for f in ["0.off", "1.off", "classes.cla", "poses.txt", "names.txt"] {
            assert!(d.path().join(f).exists(), "{f}");
        }
        assert_eq!(
            std::fs::read_to_string(d.path().join("names.txt")).unwrap(),
            "a0\nb0\n"
        );
    }
}
