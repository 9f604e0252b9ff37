//! The pipelines an experiment can name with `[experiment] pipeline = "..."`, and the
//! stage list of each. Adding a stage: implement `Stage` in its own file, add one
//! `Erased::<YourStage>::boxed()` line here (after the stages it reads).

use shapeprint_engine::schema::{Experiment, ExperimentError, LoadOptions};
use shapeprint_engine::stage::{Erased, Pipeline, Registry};
use shapeprint_engine::synthetic;
use std::path::Path;

/// Pipeline names (`synthetic-test` is a test fixture).
pub const NAMES: &[&str] = &["retrieval", "synthetic-test"];

/// The pipelines of this build; `retrieval` when a file names none.
pub const REGISTRY: Registry = Registry {
    default: "retrieval",
    names: NAMES,
    by_name,
};

/// Read, parse, expand and validate an experiment file naming one of [`NAMES`]
/// (`schema::load` with [`REGISTRY`]).
pub fn load(file: &Path, opts: &LoadOptions) -> Result<Experiment, Vec<ExperimentError>> {
    shapeprint_engine::schema::load(file, opts, &REGISTRY)
}

/// The pipeline of that name.
pub fn by_name(name: &str) -> Option<Pipeline> {
    match name {
        "retrieval" => Some(retrieval()),
        "synthetic-test" => Some(Pipeline {
            name: "synthetic-test",
            stages: vec![
                Erased::<synthetic::Load>::boxed(),
                Erased::<synthetic::Square>::boxed(),
                Erased::<synthetic::Scale>::boxed(),
                Erased::<synthetic::Sum>::boxed(),
            ],
            item_extensions: &["txt"],
            scores_truth: false,
            report: None,
        }),
        _ => None,
    }
}

/// The retrieval pipeline: load → operator → spectrum → descriptor → dictionary →
/// encoding → distance → score (`retrieval/`).
fn retrieval() -> Pipeline {
    use crate::{
        descriptor::DescriptorStage, dictionary::DictionaryStage, distance::DistanceStage,
        encoding::EncodingStage, load::Load, operator::Operator, score::ScoreStage,
        spectrum::SpectrumStage,
    };
    Pipeline {
        name: "retrieval",
        stages: vec![
            Erased::<Load>::boxed(),
            Erased::<Operator>::boxed(),
            Erased::<SpectrumStage>::boxed(),
            Erased::<DescriptorStage>::boxed(),
            Erased::<DictionaryStage>::boxed(),
            Erased::<EncodingStage>::boxed(),
            Erased::<DistanceStage>::boxed(),
            Erased::<ScoreStage>::boxed(),
        ],
        item_extensions: &["off", "obj", "ply"],
        scores_truth: true,
        report: Some(&crate::report::RetrievalReport),
    }
}
