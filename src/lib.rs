//! shapeprint: reproducible spectral non-rigid 3D shape retrieval.
//!
//! This crate is the `shapeprint` binary (`src/main.rs`, `src/cli/`: argument parsing
//! and calls into the layers) and one namespace over the layer crates, for the tests,
//! the benches and the Python package (see `ARCHITECTURE.md` for the crate graph):
//!
//! - [`shapeprint_numerics`]: shapes, datasets, geometry, operators, spectra,
//!   descriptors, dictionaries, encodings, distances, metrics;
//! - [`shapeprint_render`]: CSV/Markdown/SVG reports, thumbnails, the HTML page;
//! - [`shapeprint_engine`]: experiments, plans, the cache, the executor, manifests, Slurm;
//! - [`shapeprint_retrieval`]: the retrieval pipeline's stages and report files.

pub use shapeprint_engine::slurm;
pub use shapeprint_numerics::{
    convergence, dataset, descriptor, dictionary, distance, encoding, eval, figure, geometry,
    io_util, operator, rng, shape, spectrum,
};
pub use shapeprint_render::{html, render};

/// The score reports (`shapeprint_render::report`) and the run's timing table.
pub mod report {
    pub use shapeprint_render::report::*;
    pub use shapeprint_retrieval::timings;
}

/// The experiment engine and the pipelines of this build.
pub mod experiment {
    pub use shapeprint_engine::{
        Experiment, ExperimentError, LoadOptions, RunOptions, RunOutcome, cache, exec, manifest,
        plan, report, run, schema, stage, synthetic,
    };
    pub use shapeprint_retrieval::{control, load, pipelines};
    /// The retrieval pipeline's stages.
    pub mod retrieval {
        pub use shapeprint_retrieval::*;
    }
}
