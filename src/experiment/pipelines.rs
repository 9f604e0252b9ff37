//! The pipelines an experiment can name with `[experiment] pipeline = "..."`, and the
//! stage list of each. Adding a stage: implement `Stage` in its own file, add one
//! `Erased::<YourStage>::boxed()` line here (after the stages it reads).

use super::stage::{Erased, Pipeline};
use super::synthetic;

/// Pipeline names (`synthetic-test` is a test fixture).
pub const NAMES: &[&str] = &["retrieval", "synthetic-test"];

/// Built-in dataset generators available to `[dataset] builtin = "..."`.
pub const BUILTIN_DATASETS: &[&str] = super::builtin::NAMES;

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
        }),
        _ => None,
    }
}

/// The retrieval pipeline: load → operator → spectrum → descriptor → dictionary →
/// encoding → distance → score (`retrieval/`).
fn retrieval() -> Pipeline {
    use super::retrieval::{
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
    }
}
