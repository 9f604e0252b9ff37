//! Declarative experiments: a TOML file describes a grid of pipeline parameters; the
//! engine expands it, builds a stage graph whose nodes are keyed by content, computes
//! what the cache lacks (per-item stages in parallel) and writes the report.
//!
//! - [`schema`]: parsing with spans, grid expansion, typed parameters, error messages.
//! - [`stage`]: the [`stage::Stage`] trait every pipeline step implements.
//! - [`pipelines`]: the stage lists (one registration line per stage).
//! - [`plan`]: the graph, its keys and the miss reasons.
//! - [`cache`]: the content-addressed store.
//! - [`exec`]: the executor; [`report`]: the report folder (and the hook a pipeline
//!   adds its own files with); [`manifest`]: `manifest.json`, typed; [`control`]: the
//!   shuffled-class-label control of a report.
//!
//! User documentation: `docs/experiments.md`.

pub mod cache;
pub mod exec;
pub mod manifest;
pub mod plan;
pub mod report;
pub mod schema;
pub mod slurm;
pub mod stage;
pub mod synthetic;

pub use exec::{RunOptions, RunOutcome, run};
pub use schema::{Experiment, ExperimentError, LoadOptions};
