//! `load` (per shape): read the shape file into a triangle mesh.

use super::codec::{Reader, Writer, read_mesh, write_mesh};
use crate::experiment::stage::{Claim, Ctx, SOURCE, Scope, Stage};
use crate::shape::{Mesh, Shape, read_shape};
use serde::{Deserialize, Serialize};

/// No parameters (the dataset's derivations will add some).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadParams {}

/// Reads OFF / OBJ / PLY by content.
pub struct Load;

impl Stage for Load {
    const NAME: &'static str = "load";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Item;
    const SECTION: &'static str = "dataset";
    const CLAIM: Claim = Claim::Nothing;
    const INPUTS: &'static [&'static str] = &[SOURCE];
    type Params = LoadParams;
    type Output = Mesh;

    fn compute(_: &LoadParams, ctx: &Ctx<'_>) -> Result<Mesh, String> {
        let item = ctx.item.ok_or("internal: load without an item")?;
        match read_shape(&item.path).map_err(|e| e.to_string())? {
            Shape::Mesh(m) => Ok(m),
            Shape::Cloud(c) => Err(format!(
                "{}: a point cloud ({} points, no faces); the mesh operators (lbo, klbo) need a triangle mesh",
                item.path.display(),
                c.points.len()
            )),
        }
    }

    fn encode(v: &Mesh) -> Vec<u8> {
        let mut w = Writer::default();
        write_mesh(&mut w, v);
        w.finish()
    }

    fn decode(b: &[u8]) -> Result<Mesh, String> {
        let mut r = Reader::new(b);
        let m = read_mesh(&mut r)?;
        r.end()?;
        Ok(m)
    }
}
