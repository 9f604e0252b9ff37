//! Built-in datasets (`[dataset] builtin = "creatures"`): generated on first use into the
//! cache directory, `<cache>/builtin/<name>-v<version>-<params hash>/`, as ordinary shape
//! files plus `classes.cla` and `poses.txt`, then read like any dataset folder (so their
//! items are keyed by content like downloaded ones).
//!
//! The folder is written under a temporary name and renamed into place when complete, so
//! concurrent runs (or hosts sharing the cache) either find a complete folder or build
//! their own; a run killed mid-way leaves only a temporary folder that is never read.

use crate::geometry::builtin::{
    self, ALGORITHM_VERSION, BuiltinParams, cla_text, generate, off_file_name, poses_text,
};
use crate::io_util::{PathError, create_dir_all, write_atomic};
use crate::shape::off::write_mesh_off;
use std::path::{Path, PathBuf};

/// Why a built-in dataset could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum MaterializeError {
    #[error("unknown built-in dataset `{0}`")]
    Unknown(String),
    #[error(transparent)]
    Generate(#[from] builtin::BuiltinError),
    #[error(transparent)]
    Io(#[from] PathError),
}

/// Names accepted by `[dataset] builtin`.
pub const NAMES: &[&str] = builtin::DATASET_NAMES;

/// Where a built-in dataset's files are.
#[derive(Debug, Clone)]
pub struct Materialized {
    pub folder: PathBuf,
    pub classes: PathBuf,
    pub poses: Option<PathBuf>,
}

/// Whether the named dataset is already generated in this cache.
pub fn is_materialized(name: &str, cache_dir: &Path) -> bool {
    folder_of(name, cache_dir).is_some_and(|f| f.join(".complete").is_file())
}

fn folder_of(name: &str, cache_dir: &Path) -> Option<PathBuf> {
    let params = BuiltinParams::by_name(name)?;
    let fingerprint = blake3::hash(format!("{params:?}").as_bytes()).to_hex();
    Some(cache_dir.join("builtin").join(format!(
        "{name}-v{ALGORITHM_VERSION}-{}",
        &fingerprint[..16]
    )))
}

/// Generate the named dataset into the cache unless it is there already.
pub fn materialize(name: &str, cache_dir: &Path) -> Result<Materialized, MaterializeError> {
    let unknown = || MaterializeError::Unknown(name.to_string());
    let params = BuiltinParams::by_name(name).ok_or_else(unknown)?;
    let folder = folder_of(name, cache_dir).ok_or_else(unknown)?;
    let done = Materialized {
        classes: folder.join("classes.cla"),
        poses: Some(folder.join("poses.txt")),
        folder: folder.clone(),
    };
    if folder.join(".complete").is_file() {
        return Ok(done);
    }
    // `folder_of` puts it in `<cache>/builtin/`.
    let parent = folder.parent().unwrap_or(cache_dir);
    create_dir_all(parent)?;
    let tmp = parent.join(format!(
        ".tmp-{name}-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ));
    create_dir_all(&tmp)?;
    let result = (|| -> Result<(), MaterializeError> {
        let shapes = generate(&params)?;
        let labels: Vec<_> = shapes.iter().map(|s| s.label.clone()).collect();
        for (i, s) in shapes.iter().enumerate() {
            write_atomic(
                &tmp.join(off_file_name(i, shapes.len())),
                write_mesh_off(&s.mesh).as_bytes(),
            )?;
        }
        write_atomic(&tmp.join("classes.cla"), cla_text(&labels).as_bytes())?;
        write_atomic(&tmp.join("poses.txt"), poses_text(&labels).as_bytes())?;
        write_atomic(&tmp.join(".complete"), b"")?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    match std::fs::rename(&tmp, &folder) {
        Ok(()) => Ok(done),
        // Another run published it first: use theirs (the same bytes).
        Err(_) if folder.join(".complete").is_file() => {
            let _ = std::fs::remove_dir_all(&tmp);
            Ok(done)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(PathError::new(folder, e).into())
        }
    }
}
