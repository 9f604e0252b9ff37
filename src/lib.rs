//! shapeprint: reproducible spectral non-rigid 3D shape retrieval.
//!
//! The crate is layered (see `ARCHITECTURE.md`); dependencies point one way:
//! `shape` ← `geometry` ← `operator` ← `spectrum` ← `descriptor`;
//! `dictionary` ← `encoding`, `distance`; `eval` reads only matrices and classes;
//! `experiment` and `report` sit on top; the binary (`src/main.rs`, `src/cli/`) on them.
//!
//! Invariant: the numeric modules (`geometry`, `operator`, `spectrum`, `descriptor`,
//! `dictionary`, `encoding`, `distance`, the metric part of `eval`) do no I/O and hold no
//! global state: plain types in, plain types out.

pub mod convergence;
pub mod dataset;
pub mod descriptor;
pub mod dictionary;
pub mod distance;
pub mod encoding;
pub mod eval;
pub mod experiment;
pub mod figure;
pub mod geometry;
pub mod html;
pub mod io_util;
pub mod operator;
pub mod render;
pub mod report;
pub mod rng;
pub mod shape;
pub mod slurm;
pub mod spectrum;
