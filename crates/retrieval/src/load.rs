//! `load` (per shape): read the shape file, then the dataset's optional derivations
//! (thesis chapter 7's PC-SHREC and PRoNTo protocols): Poisson-disk sampling of a mesh
//! to a point cloud (`[dataset] sample = { points = 3000 }`, `geometry::sampling`) and a
//! random rigid rotation (`[dataset] rotate = true`). Both are seeded per shape by the
//! given seed (sampling: `sample.seed`, rotation: `rotate_seed`) and the shape file's
//! content, so a shape gets the same cloud in every experiment.

use super::RetrievalError;
use super::codec::{Reader, Writer, read_mesh, write_mesh};
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{Claim, Ctx, ParamError, SOURCE, Scope, Stage};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_numerics::geometry::sampling::{
    SamplingParams, poisson_disk_sample, random_rotation, rotate_points,
};
use shapeprint_numerics::shape::{Mesh, PointCloud, Shape, read_shape};

/// The dataset's derivations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadParams {
    /// Sample each mesh to a point cloud (absent: keep the shape as read).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample: Option<SamplingParams>,
    /// Rotate each shape by a random rotation (uniform on SO(3)).
    pub rotate: bool,
    /// Seed of the rotations.
    pub rotate_seed: u64,
}

/// A per-shape seed from a seed and the shape file's content key.
fn shape_seed(seed: u64, content_key: &str) -> u64 {
    let h = blake3::hash(format!("{seed}\u{0}{content_key}").as_bytes());
    let mut b = [0u8; 8];
    b.copy_from_slice(&h.as_bytes()[..8]);
    u64::from_le_bytes(b)
}

/// Reads OFF / OBJ / PLY by content, then samples and rotates as asked.
pub struct Load;

impl Stage for Load {
    const NAME: &'static str = "load";
    const ALGORITHM_VERSION: u32 = 2;
    const SCOPE: Scope = Scope::Item;
    const SECTION: &'static str = "dataset";
    const CLAIM: Claim = Claim::Keys(&["sample", "rotate", "rotate_seed"]);
    const INPUTS: &'static [&'static str] = &[SOURCE];
    type Params = LoadParams;
    type Output = Shape;

    fn check(p: &LoadParams) -> Result<(), ParamError> {
        if let Some(s) = &p.sample {
            s.validate()
                .map_err(|e| ParamError::message("sample", e.to_string()))?;
        }
        Ok(())
    }

    fn compute(p: &LoadParams, ctx: &Ctx<'_>) -> Result<Shape, StageError> {
        let item = ctx.item(Self::NAME)?;
        let mut shape = read_shape(&item.path).map_err(RetrievalError::Read)?;
        if let Some(sp) = &p.sample {
            let Shape::Mesh(m) = &shape else {
                let path = item.path.clone();
                return Err(RetrievalError::SampleCloud { path }.into());
            };
            let params = SamplingParams {
                seed: shape_seed(sp.seed, &item.content_key),
                ..sp.clone()
            };
            let cloud =
                poisson_disk_sample(m, &params).map_err(|source| RetrievalError::Sampling {
                    path: item.path.clone(),
                    source,
                })?;
            shape = Shape::Cloud(cloud);
        }
        if p.rotate {
            let r = random_rotation(shape_seed(p.rotate_seed, &item.content_key));
            shape = match shape {
                Shape::Mesh(m) => Shape::Mesh(Mesh {
                    vertices: rotate_points(&m.vertices, &r),
                    faces: m.faces,
                }),
                Shape::Cloud(c) => Shape::Cloud(PointCloud {
                    points: rotate_points(&c.points, &r),
                }),
            };
        }
        Ok(shape)
    }

    fn encode(v: &Shape) -> Result<Vec<u8>, CodecError> {
        let mut w = Writer::default();
        match v {
            Shape::Mesh(m) => {
                w.u64(0);
                write_mesh(&mut w, m);
            }
            Shape::Cloud(c) => {
                w.u64(1);
                let flat: Vec<f64> = c.points.iter().flatten().copied().collect();
                w.f64s(&flat);
            }
        }
        Ok(w.finish())
    }

    fn decode(b: &[u8]) -> Result<Shape, CodecError> {
        let mut r = Reader::new(b);
        let shape = match r.u64()? {
            0 => Shape::Mesh(read_mesh(&mut r)?),
            1 => {
                let flat = r.f64s()?;
                if flat.len() % 3 != 0 {
                    return Err(CodecError::Invalid(
                        "point coordinates not a multiple of 3".into(),
                    ));
                }
                Shape::Cloud(PointCloud {
                    points: flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
                })
            }
            t => return Err(CodecError::Invalid(format!("unknown shape tag {t}"))),
        };
        r.end()?;
        Ok(shape)
    }
}
