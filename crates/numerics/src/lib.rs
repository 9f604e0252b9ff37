//! shapeprint's numeric layer: shapes and their files, datasets and their ground truth,
//! geometry, Laplace operators, the sparse generalized eigensolver, spectral descriptors,
//! dictionaries, encodings, distances and retrieval metrics.
//!
//! Dependencies inside the crate point one way:
//! `shape` ← `geometry` ← `operator` ← `spectrum` ← `descriptor`;
//! `dictionary` ← `encoding`, `distance`; `eval` reads only matrices and classes.
//!
//! Invariant: the numeric modules (`geometry`, `operator`, `spectrum`, `descriptor`,
//! `dictionary`, `encoding`, `distance`, the metric part of `eval`) do no I/O and hold no
//! global state: plain types in, plain types out. `shape`, `dataset` and `io_util` read
//! and write files; `convergence` and `figure` are the thesis's pure experiments.

pub mod convergence;
pub mod dataset;
pub mod descriptor;
pub mod dictionary;
pub mod distance;
pub mod encoding;
pub mod eval;
pub mod figure;
pub mod geometry;
pub mod io_util;
pub mod operator;
pub mod rng;
pub mod shape;
pub mod spectrum;
