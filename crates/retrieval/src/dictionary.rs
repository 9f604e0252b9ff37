//! `dictionary` (per dataset and seed): a k-means codebook or a diagonal GMM fitted to
//! the descriptors of the training models (thesis 4.2.2: K = 38 on the first 29 models).
//!
//! The kind follows the encoding (`vq`, `bof`, `llc` need k-means; `fisher`,
//! `super-vector` a GMM): the stage reads `encoding.kind`. `[dictionary]`: `size` (K,
//! default 38), `training = { models = 29 | [ids...], max_points_per_model }`, and the
//! options of each kind: `gmm = { max_iter, tol, variance_floor, ... }`, `kmeans = {
//! max_iter, tol, local_trials }`. The cell's seed drives the k-means++ initialisation
//! and the subsampling.

use super::RetrievalError;
use super::{postcard_bytes, postcard_value};
use faer::Mat;
use serde::{Deserialize, Serialize};
use shapeprint_engine::stage::{CodecError, StageError};
use shapeprint_engine::stage::{Ctx, ParamError, Scope, Stage};
use shapeprint_numerics::dictionary::{
    DictionaryModel, DictionaryParams, GmmParams, KMeansParams, TrainingModels, TrainingParams,
    TrainingSet,
};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DictionarySection {
    size: usize,
    training: TrainingParams,
    gmm: Option<GmmParams>,
    kmeans: Option<KMeansParams>,
    /// Copied from `[encoding] kind` (see `Stage::PEEKS`).
    #[serde(rename = "encoding.kind")]
    encoding_kind: Option<toml::Value>,
}

impl Default for DictionarySection {
    fn default() -> Self {
        DictionarySection {
            size: 38,
            training: TrainingParams::default(),
            gmm: None,
            kmeans: None,
            encoding_kind: None,
        }
    }
}

/// The dictionary stage's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct DictionaryStageParams {
    pub size: usize,
    pub model: DictionaryParams,
    pub training: TrainingParams,
}

impl Default for DictionaryStageParams {
    fn default() -> Self {
        DictionaryStageParams {
            size: 38,
            model: DictionaryParams::default(),
            training: TrainingParams::default(),
        }
    }
}

/// The dictionary kind an encoding needs.
pub fn kind_for_encoding(encoding: Option<&str>) -> &'static str {
    match encoding {
        Some("vq" | "bof" | "llc") => "kmeans",
        _ => "gmm",
    }
}

impl<'de> Deserialize<'de> for DictionaryStageParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let s = DictionarySection::deserialize(d)?;
        let enc = s.encoding_kind.as_ref().and_then(|v| v.as_str());
        let model = match kind_for_encoding(enc) {
            "kmeans" => {
                let mut p = s.kmeans.unwrap_or_default();
                if p.k != KMeansParams::default().k && p.k != s.size {
                    return Err(D::Error::custom(format!(
                        "kmeans.k = {} conflicts with size = {}: set the number of codewords with `size`",
                        p.k, s.size
                    )));
                }
                p.k = s.size;
                DictionaryParams::KMeans(p)
            }
            _ => {
                let mut p = s.gmm.unwrap_or_default();
                if p.components != GmmParams::default().components && p.components != s.size {
                    return Err(D::Error::custom(format!(
                        "gmm.components = {} conflicts with size = {}: set the number of components with `size`",
                        p.components, s.size
                    )));
                }
                p.components = s.size;
                DictionaryParams::Gmm(p)
            }
        };
        Ok(DictionaryStageParams {
            size: s.size,
            model,
            training: s.training,
        })
    }
}

impl Serialize for DictionaryStageParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = super::kind_table(&self.model);
        m.insert("size".into(), serde_json::Value::from(self.size));
        m.insert(
            "training".into(),
            serde_json::to_value(&self.training).map_err(serde::ser::Error::custom)?,
        );
        serde_json::Value::Object(m).serialize(s)
    }
}

pub struct DictionaryStage;

/// The training models of a dataset some of whose shapes were excluded: the models the
/// parameters select among all the folder's files, less the excluded ones, as positions
/// among the remaining items (the same selection as without exclusion, minus those).
fn without_excluded(
    training: &TrainingParams,
    ds: &shapeprint_engine::stage::DatasetInfo,
) -> Result<TrainingParams, RetrievalError> {
    if ds.excluded.is_empty() {
        return Ok(training.clone());
    }
    let folder = ds.items.len() + ds.excluded.len();
    let wanted = training
        .indices(folder)
        .map_err(|source| RetrievalError::TrainingModels { folder, source })?;
    let position: std::collections::HashMap<usize, usize> =
        ds.items.iter().map(|i| (i.folder_index, i.index)).collect();
    let kept: Vec<usize> = wanted
        .iter()
        .filter_map(|f| position.get(f).copied())
        .collect();
    if kept.is_empty() {
        return Err(RetrievalError::AllTrainingExcluded {
            models: wanted.len(),
        });
    }
    Ok(TrainingParams {
        models: TrainingModels::List(kept),
        ..training.clone()
    })
}

impl Stage for DictionaryStage {
    const NAME: &'static str = "dictionary";
    const ALGORITHM_VERSION: u32 = 1;
    const SCOPE: Scope = Scope::Dataset;
    const INPUTS: &'static [&'static str] = &["descriptor"];
    const USES_SEED: bool = true;
    const PEEKS: &'static [&'static str] = &["encoding.kind"];
    type Params = DictionaryStageParams;
    type Output = DictionaryModel;

    fn check(p: &DictionaryStageParams) -> Result<(), ParamError> {
        if p.size == 0 {
            return Err(ParamError::new("size", "at least 1 codeword / component"));
        }
        p.training
            .validate()
            .map_err(|e| ParamError::message("training", e.to_string()))?;
        p.model
            .validate()
            .map_err(|e| ParamError::message(super::untag(&p.model).0, e.to_string()))
    }

    fn compute(p: &DictionaryStageParams, ctx: &Ctx<'_>) -> Result<DictionaryModel, StageError> {
        // One training model's descriptors at a time: only the selected rows stay.
        let count = ctx.count(0)?;
        let training = without_excluded(&p.training, ctx.dataset)?;
        let in_dataset = |source| RetrievalError::TrainingSet {
            shapes: count,
            source,
        };
        let mut set = TrainingSet::new(&training, count, ctx.seed, false).map_err(in_dataset)?;
        for m in set.models().to_vec() {
            let x = ctx.item_value::<Mat<f64>>(0, m)?;
            set.add(m, x.as_ref(), None).map_err(in_dataset)?;
        }
        let (data, _) = set.finish();
        if data.nrows() < p.size {
            return Err(RetrievalError::SmallTrainingSet {
                size: p.size,
                rows: data.nrows(),
            }
            .into());
        }
        let model = p.model.fit(data.as_ref(), None, ctx.seed);
        Ok(model.map_err(RetrievalError::Fit)?)
    }

    fn encode(v: &DictionaryModel) -> Result<Vec<u8>, CodecError> {
        postcard_bytes(v)
    }

    fn decode(b: &[u8]) -> Result<DictionaryModel, CodecError> {
        postcard_value(b)
    }
}
