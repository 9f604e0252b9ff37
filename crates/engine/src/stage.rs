//! The stage abstraction: one pure step of the pipeline, its parameters, its cache
//! identity and its value's (de)serialisation.
//!
//! A stage is a type implementing [`Stage`]; the engine sees it through the
//! object-safe [`DynStage`], which a blanket impl provides. Adding a stage is one small
//! file implementing `Stage` plus one line in a [`Pipeline`] list (see
//! `pipelines.rs`).

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::any::Any;
use std::path::PathBuf;
use std::sync::Arc;

/// A computed value, type-erased (each stage downcasts to its own types).
pub type Value = Arc<dyn Any + Send + Sync>;

/// Whether a stage runs once per item (shape) or once per dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// One node per item; nodes of one stage run in parallel across items.
    Item,
    /// One node per grid cell (deduplicated by key), after all its inputs.
    Dataset,
}

/// Which keys of its section a stage takes as parameters.
#[derive(Debug, Clone, Copy)]
pub enum Claim {
    /// Exactly these keys (absent ones take the struct's defaults).
    Keys(&'static [&'static str]),
    /// Every key of the section not claimed by another stage's `Keys`.
    Rest,
    /// No parameters at all.
    Nothing,
}

/// Pseudo-input: the item's source file (keyed by its bytes).
pub const SOURCE: &str = "@source";
/// Pseudo-input: the dataset's class / pose files and the list of item keys.
pub const DATASET: &str = "@dataset";
/// Pseudo-input of stages with [`Stage::USES_PRECISION`]: the storage precision (in the
/// key and the index record when it is not f64).
pub const PRECISION: &str = "@precision";

/// One item (shape file) of a dataset.
#[derive(Debug, Clone)]
pub struct ItemSource {
    /// Position in the dataset (sorted by file name).
    pub index: usize,
    /// File name without folder, as printed in reports.
    pub name: String,
    pub path: PathBuf,
    /// Its model id (`dataset::truth`: the file name's number, or its position).
    pub model: u64,
    /// Its position among all the folder's files (before any exclusion; equal to
    /// `index` when nothing is excluded).
    pub folder_index: usize,
    /// blake3 of the file's bytes (hex).
    pub content_key: String,
}

/// A shape left out of a dataset because one of its per-shape stages failed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExcludedItem {
    /// File name.
    pub name: String,
    pub path: PathBuf,
    /// The stage that failed and why.
    pub stage: String,
    pub reason: String,
}

/// The dataset as the stages see it.
#[derive(Debug, Clone)]
pub struct DatasetInfo {
    pub name: String,
    pub root: PathBuf,
    pub items: Vec<ItemSource>,
    pub classes: Option<shapeprint_numerics::dataset::ClassSource>,
    pub poses: Option<shapeprint_numerics::dataset::PoseSource>,
    /// The classes and poses of the items, resolved and checked (None without a class source).
    pub truth: Option<shapeprint_numerics::dataset::GroundTruth>,
    /// Shapes left out (`[dataset] on_failure = "exclude"`): not items, not scored.
    pub excluded: Vec<ExcludedItem>,
    /// blake3 over the items' keys, the class and pose sources (hex).
    pub key: String,
}

/// Why a stage could not compute, encode or decode a value. Its message is the
/// `reason` of the node's line in `failures.csv`.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The stage's own typed error (the pipeline's, wrapping the numeric layer's).
    #[error(transparent)]
    Stage(#[from] Box<dyn std::error::Error + Send + Sync>),
}

/// An input a stage asked for could not be delivered.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("input {index} is not a single value")]
    NotOne { index: usize },
    #[error("input {index} is not a per-item list")]
    NotItems { index: usize },
    #[error("input {index} has an unexpected type")]
    WrongType { index: usize },
    #[error("input {index} has no item {item}")]
    NoItem { index: usize, item: usize },
    /// The node of a per-item input failed (or was skipped, or is not in the cache).
    #[error("input {key} failed")]
    Failed { key: String },
    #[error("internal: parameters of another stage")]
    WrongParams,
    #[error("internal: value of another stage")]
    WrongValue,
    /// An item-scoped stage ran without its item.
    #[error("internal: {stage} without an item")]
    NoItemSource { stage: &'static str },
}

/// A cached value that does not decode (the entry is then recomputed).
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    #[error("payload truncated at byte {at}")]
    Truncated { at: usize },
    #[error("length does not fit in memory")]
    TooLong,
    #[error("{0} trailing bytes after the value")]
    Trailing(usize),
    #[error("undecodable value: {0}")]
    Postcard(#[from] postcard::Error),
    /// Well-formed bytes describing an impossible value (sizes that disagree, an index
    /// out of range): what is wrong.
    #[error("{0}")]
    Invalid(String),
}

/// What a stage's `compute` gets besides its parameters.
pub struct Ctx<'a> {
    pub dataset: &'a DatasetInfo,
    /// The item for item-scoped stages.
    pub item: Option<&'a ItemSource>,
    /// The grid cell's seed (an axis when `experiment.seed` is a list).
    pub seed: u64,
    /// The experiment's storage precision (`[cache] precision`), for stages with
    /// [`Stage::USES_PRECISION`].
    pub precision: Precision,
    /// The inputs, in the order of `Stage::INPUTS` (pseudo-inputs excluded).
    pub inputs: &'a [Input<'a>],
}

/// Reads the value of a node (by plan id) for a stage that consumes a per-item list:
/// from the cache, or computed when its stage is not stored.
pub type Fetch<'a> = &'a (dyn Fn(usize) -> Result<Value, InputError> + Sync);

/// One input as delivered to `compute`.
#[derive(Clone)]
pub enum Input<'a> {
    /// The value of an item-scoped input for this item, or of a dataset-scoped input.
    One(Value),
    /// All items' values of an item-scoped input, in dataset order (for dataset stages),
    /// fetched one at a time when the stage asks: a stage that reads a few of them, or
    /// one after another, never holds the whole dataset's values.
    All(Items<'a>),
}

/// The per-item values of an [`Input::All`]: the nodes and how to fetch one.
#[derive(Clone)]
pub struct Items<'a> {
    pub nodes: Vec<usize>,
    pub fetch: Fetch<'a>,
}

/// A fetched value of type `T` (holds the shared value; dereferences to `T`).
pub struct Got<T> {
    value: Value,
    _type: std::marker::PhantomData<fn() -> T>,
}

impl<T: 'static> Got<T> {
    fn new(value: Value, index: usize) -> Result<Self, InputError> {
        if value.downcast_ref::<T>().is_none() {
            return Err(InputError::WrongType { index });
        }
        Ok(Got {
            value,
            _type: std::marker::PhantomData,
        })
    }
}

impl<T: 'static> std::ops::Deref for Got<T> {
    type Target = T;
    fn deref(&self) -> &T {
        match self.value.downcast_ref::<T>() {
            Some(v) => v,
            // `Got::new` checked the type and the value cannot change.
            None => unreachable!("a fetched value changed type"),
        }
    }
}

impl Ctx<'_> {
    /// Input `i` as a single value of type `T`.
    pub fn one<T: 'static>(&self, index: usize) -> Result<&T, InputError> {
        match self.inputs.get(index) {
            Some(Input::One(v)) => v.downcast_ref::<T>().ok_or(InputError::WrongType { index }),
            _ => Err(InputError::NotOne { index }),
        }
    }

    fn items(&self, index: usize) -> Result<&Items<'_>, InputError> {
        match self.inputs.get(index) {
            Some(Input::All(items)) => Ok(items),
            _ => Err(InputError::NotItems { index }),
        }
    }

    /// The number of items of the per-item input `i`.
    pub fn count(&self, i: usize) -> Result<usize, InputError> {
        Ok(self.items(i)?.nodes.len())
    }

    /// The value of item `j` (in dataset order) of the per-item input `i`.
    pub fn item_value<T: 'static>(&self, i: usize, j: usize) -> Result<Got<T>, InputError> {
        let items = self.items(i)?;
        let node = *items
            .nodes
            .get(j)
            .ok_or(InputError::NoItem { index: i, item: j })?;
        Got::new((items.fetch)(node)?, i)
    }

    /// The item an item-scoped stage runs for.
    pub fn item(&self, stage: &'static str) -> Result<&ItemSource, InputError> {
        self.item.ok_or(InputError::NoItemSource { stage })
    }

    /// Input `i` as all items' values of type `T`, in dataset order (all fetched now:
    /// for small values such as encodings; read large ones with [`Ctx::item_value`]).
    pub fn all<T: 'static>(&self, i: usize) -> Result<Vec<Got<T>>, InputError> {
        (0..self.count(i)?).map(|j| self.item_value(i, j)).collect()
    }
}

/// The storage precision of the per-vertex arrays of stages with
/// [`Stage::USES_PRECISION`] (`[cache] precision`): their values are rounded to it when
/// computed, so a value read back from the cache equals the one computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Single precision (the default): half the bytes of f64.
    #[default]
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Whether a stage's values are written to the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// Written when computed, read back by each consumer.
    Stored,
    /// Computed where it is consumed, from its (stored) inputs, and not written, unless
    /// the experiment asks to keep it (`[cache] persist = ["<stage>"]`): for stages that
    /// cost a small fraction of reading their inputs back. Its key still exists (plans,
    /// provenance, the manifest).
    Derived,
}

/// An impossible parameter value: the key (relative to the stage's section) and what
/// was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    pub key: String,
    pub expected: String,
    /// `expected` is a complete message (from a library validation), shown as is.
    pub complete: bool,
}

impl ParamError {
    /// "impossible value: got <value>, expected <expected>".
    pub fn new(key: impl Into<String>, expected: impl Into<String>) -> Self {
        ParamError {
            key: key.into(),
            expected: expected.into(),
            complete: false,
        }
    }

    /// A library's own message about the value at `key` (which names its field).
    pub fn message(key: impl Into<String>, message: impl Into<String>) -> Self {
        ParamError {
            key: key.into(),
            expected: message.into(),
            complete: true,
        }
    }
}

/// Files and score columns a final stage contributes to the report.
#[derive(Debug, Clone, Default)]
pub struct CellReport {
    /// Columns of this cell's row in `scores.csv`, after the parameter columns.
    pub columns: Vec<(String, String)>,
    /// Extra files, relative to the report folder (e.g. `matrices/cell-3.txt`).
    pub files: Vec<(String, Vec<u8>)>,
}

/// A pure pipeline step. See the module docs for how to add one.
pub trait Stage: Send + Sync + 'static {
    /// Stage name: directory under `cache/`, key in the manifest.
    const NAME: &'static str;
    /// Bump on any change to the stage's mathematics or value encoding: it invalidates
    /// exactly this stage's entries and everything downstream.
    const ALGORITHM_VERSION: u32;
    const SCOPE: Scope;
    /// The experiment section the parameters come from (e.g. `"descriptor"`); by
    /// default the section named after the stage.
    const SECTION: &'static str = Self::NAME;
    /// Which keys of `SECTION` are this stage's; by default all of them.
    const CLAIM: Claim = Claim::Rest;
    /// Earlier stages (by name) or the pseudo-inputs [`SOURCE`], [`DATASET`].
    const INPUTS: &'static [&'static str];
    /// Whether the grid cell's seed enters the key and the computation.
    const USES_SEED: bool = false;
    /// Keys of other sections this stage also reads (`"encoding.kind"`): each value is
    /// copied into the stage's parameter table under that literal dotted key, so it
    /// enters the stage's canonical parameters (and key) like its own keys. The dictionary
    /// reads the encoding's kind this way to fit the kind of dictionary it needs.
    const PEEKS: &'static [&'static str] = &[];
    /// Whether the value is written to the cache (see [`Storage`]).
    const STORAGE: Storage = Storage::Stored;
    /// Whether the experiment's storage precision ([`Ctx::precision`]) enters the key
    /// and the computation (stages whose values are large per-vertex arrays).
    const USES_PRECISION: bool = false;

    /// Parameters, deserialised from the section (`#[serde(deny_unknown_fields,
    /// default)]` recommended).
    type Params: Serialize + DeserializeOwned + Send + Sync + 'static;
    type Output: Send + Sync + 'static;

    /// Reject impossible values (non-positive counts, ...).
    fn check(_params: &Self::Params) -> Result<(), ParamError> {
        Ok(())
    }

    fn compute(params: &Self::Params, ctx: &Ctx<'_>) -> Result<Self::Output, StageError>;

    /// Serialise a value for the cache (postcard, or raw little-endian arrays).
    fn encode(value: &Self::Output) -> Result<Vec<u8>, CodecError>;
    fn decode(bytes: &[u8]) -> Result<Self::Output, CodecError>;

    /// What a cell's final value contributes to the report (final stages only).
    fn report(_value: &Self::Output, _ctx: &ReportCtx<'_>) -> CellReport {
        CellReport::default()
    }

    /// Files summarising all cells' final values of one dataset together (final stages
    /// only): e.g. per-class tables and PR curves over every cell. Names are relative
    /// to the report folder.
    fn summarize(_cells: &[SummaryCell<'_, Self::Output>]) -> Vec<(String, Vec<u8>)> {
        Vec::new()
    }
}

/// One cell's final value, for [`Stage::summarize`].
pub struct SummaryCell<'a, T> {
    pub cell: usize,
    pub dataset: &'a DatasetInfo,
    /// The cell's values on the experiment's axes (key path, value), in axis order.
    pub axis_values: &'a [(String, serde_json::Value)],
    pub value: &'a T,
}

/// What `Stage::report` knows about the cell.
pub struct ReportCtx<'a> {
    pub dataset: &'a DatasetInfo,
    /// The cell's number in `scores.csv`.
    pub cell: usize,
}

/// Typed-erased parameters of one stage in one cell.
pub type DynParams = Arc<dyn Any + Send + Sync>;

/// The object-safe view of a [`Stage`] the engine works with.
pub trait DynStage: Send + Sync {
    fn name(&self) -> &'static str;
    fn version(&self) -> u32;
    fn scope(&self) -> Scope;
    fn section(&self) -> &'static str;
    fn claim(&self) -> Claim;
    fn inputs(&self) -> &'static [&'static str];
    fn uses_seed(&self) -> bool;
    fn peeks(&self) -> &'static [&'static str];
    fn storage(&self) -> Storage;
    fn uses_precision(&self) -> bool;
    /// Deserialise and check the parameters; returns them with their canonical JSON.
    fn parse(
        &self,
        table: toml::Spanned<toml::de::DeValue<'static>>,
    ) -> Result<(DynParams, serde_json::Value), ParseParamsError>;
    fn compute(&self, params: &DynParams, ctx: &Ctx<'_>) -> Result<Value, StageError>;
    fn encode(&self, value: &Value) -> Result<Vec<u8>, StageError>;
    fn decode(&self, bytes: &[u8]) -> Result<Value, CodecError>;
    fn report(&self, value: &Value, ctx: &ReportCtx<'_>) -> CellReport;
    fn summarize(&self, cells: &[SummaryCell<'_, Value>]) -> Vec<(String, Vec<u8>)>;
}

/// Why a stage's parameter table was rejected.
#[derive(Debug)]
pub enum ParseParamsError {
    /// From the deserialiser: message and span in the experiment file.
    Serde(toml::de::Error),
    /// From `Stage::check`.
    Check(ParamError),
}

/// Wraps a `Stage` type as a `DynStage` object.
pub struct Erased<S: Stage>(std::marker::PhantomData<S>);

impl<S: Stage> Erased<S> {
    pub fn boxed() -> Box<dyn DynStage> {
        Box::new(Erased::<S>(std::marker::PhantomData))
    }
}

impl<S: Stage> DynStage for Erased<S> {
    fn name(&self) -> &'static str {
        S::NAME
    }
    fn version(&self) -> u32 {
        S::ALGORITHM_VERSION
    }
    fn scope(&self) -> Scope {
        S::SCOPE
    }
    fn section(&self) -> &'static str {
        S::SECTION
    }
    fn claim(&self) -> Claim {
        S::CLAIM
    }
    fn inputs(&self) -> &'static [&'static str] {
        S::INPUTS
    }
    fn uses_seed(&self) -> bool {
        S::USES_SEED
    }
    fn peeks(&self) -> &'static [&'static str] {
        S::PEEKS
    }
    fn storage(&self) -> Storage {
        S::STORAGE
    }
    fn uses_precision(&self) -> bool {
        S::USES_PRECISION
    }
    fn parse(
        &self,
        table: toml::Spanned<toml::de::DeValue<'static>>,
    ) -> Result<(DynParams, serde_json::Value), ParseParamsError> {
        let de = toml::de::ValueDeserializer::from(table);
        let p: S::Params = serde::Deserialize::deserialize(de).map_err(ParseParamsError::Serde)?;
        S::check(&p).map_err(ParseParamsError::Check)?;
        let json = serde_json::to_value(&p).map_err(|e| {
            ParseParamsError::Check(ParamError::new(
                "",
                format!("serialisable parameters ({e})"),
            ))
        })?;
        Ok((Arc::new(p), json))
    }
    fn compute(&self, params: &DynParams, ctx: &Ctx<'_>) -> Result<Value, StageError> {
        let p = params
            .downcast_ref::<S::Params>()
            .ok_or(InputError::WrongParams)?;
        Ok(Arc::new(S::compute(p, ctx)?))
    }
    fn encode(&self, value: &Value) -> Result<Vec<u8>, StageError> {
        let v = value
            .downcast_ref::<S::Output>()
            .ok_or(InputError::WrongValue)?;
        Ok(S::encode(v)?)
    }
    fn decode(&self, bytes: &[u8]) -> Result<Value, CodecError> {
        Ok(Arc::new(S::decode(bytes)?))
    }
    fn report(&self, value: &Value, ctx: &ReportCtx<'_>) -> CellReport {
        match value.downcast_ref::<S::Output>() {
            Some(v) => S::report(v, ctx),
            None => CellReport::default(),
        }
    }
    fn summarize(&self, cells: &[SummaryCell<'_, Value>]) -> Vec<(String, Vec<u8>)> {
        let typed: Vec<SummaryCell<'_, S::Output>> = cells
            .iter()
            .filter_map(|c| {
                c.value.downcast_ref::<S::Output>().map(|v| SummaryCell {
                    cell: c.cell,
                    dataset: c.dataset,
                    axis_values: c.axis_values,
                    value: v,
                })
            })
            .collect();
        S::summarize(&typed)
    }
}

/// An ordered list of stages (each one's inputs come earlier) and the sections an
/// experiment for it may have.
pub struct Pipeline {
    pub name: &'static str,
    pub stages: Vec<Box<dyn DynStage>>,
    /// File extensions (lower case, no dot) of the dataset's items.
    pub item_extensions: &'static [&'static str],
    /// Whether its results are scores against the dataset's ground truth: its datasets
    /// need classes, and may ask for a shuffled-label control.
    pub scores_truth: bool,
    /// The pipeline's own report files (after the engine's).
    pub report: Option<&'static dyn super::report::ReportExtension>,
}

/// The pipelines an experiment file may name (`[experiment] pipeline = "..."`).
pub struct Registry {
    /// The pipeline of a file that names none.
    pub default: &'static str,
    pub names: &'static [&'static str],
    pub by_name: fn(&str) -> Option<Pipeline>,
}

impl Pipeline {
    pub fn stage_index(&self, name: &str) -> Option<usize> {
        self.stages.iter().position(|s| s.name() == name)
    }

    /// Sections any stage reads.
    pub fn sections(&self) -> Vec<&'static str> {
        let mut v: Vec<&'static str> = Vec::new();
        for s in &self.stages {
            if !v.contains(&s.section()) {
                v.push(s.section());
            }
        }
        v
    }

    /// The stages that no other stage consumes: their values are a cell's results.
    pub fn finals(&self) -> Vec<usize> {
        (0..self.stages.len())
            .filter(|&i| {
                let n = self.stages[i].name();
                !self.stages.iter().any(|s| s.inputs().contains(&n))
            })
            .collect()
    }
}

/// Helpers for stages' value encodings.
pub mod codec {
    use super::CodecError;

    /// Raw little-endian f64s.
    pub fn f64s_to_le(xs: &[f64]) -> Vec<u8> {
        let mut out = Vec::with_capacity(8 * xs.len());
        for x in xs {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }

    /// Inverse of [`f64s_to_le`].
    pub fn f64s_from_le(bytes: &[u8]) -> Result<Vec<f64>, CodecError> {
        if !bytes.len().is_multiple_of(8) {
            return Err(CodecError::Invalid(format!(
                "{} bytes is not a whole number of f64",
                bytes.len()
            )));
        }
        Ok(bytes
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                f64::from_le_bytes(a)
            })
            .collect())
    }

    /// A dense row-major matrix: rows, cols (u64 LE) then the f64s.
    pub fn matrix_to_le(rows: usize, cols: usize, data: &[f64]) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + 8 * data.len());
        out.extend_from_slice(&(rows as u64).to_le_bytes());
        out.extend_from_slice(&(cols as u64).to_le_bytes());
        out.extend_from_slice(&f64s_to_le(data));
        out
    }

    /// Inverse of [`matrix_to_le`]: (rows, cols, row-major data).
    pub fn matrix_from_le(bytes: &[u8]) -> Result<(usize, usize, Vec<f64>), CodecError> {
        if bytes.len() < 16 {
            return Err(CodecError::Truncated { at: bytes.len() });
        }
        let mut a = [0u8; 8];
        a.copy_from_slice(&bytes[0..8]);
        let rows = u64::from_le_bytes(a) as usize;
        a.copy_from_slice(&bytes[8..16]);
        let cols = u64::from_le_bytes(a) as usize;
        let data = f64s_from_le(&bytes[16..])?;
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(CodecError::Invalid(format!(
                "{rows}×{cols} matrix with {} values",
                data.len()
            )));
        }
        Ok((rows, cols, data))
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        #[test]
        fn matrix_roundtrip_and_rejects_bad_sizes() {
            let b = matrix_to_le(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, -0.0]);
            let (r, c, d) = matrix_from_le(&b).unwrap();
            assert_eq!((r, c), (2, 3));
            assert_eq!(d[5].to_bits(), (-0.0f64).to_bits());
            assert!(matrix_from_le(&b[..b.len() - 8]).is_err());
            assert!(f64s_from_le(&[0u8; 7]).is_err());
        }
    }
}
