//! Retrieval evaluation: dissimilarity-matrix readers and validation (`matrix`), the
//! psbTable/SHREC scores and PR curves (`metrics`), pose and class analysis
//! (`analysis`), bootstrap intervals and randomisation tests (`significance`), and the
//! chance levels of the scores under random rankings / shuffled labels (`chance`).
//!
//! Everything except the `read_*` helpers in `matrix` is pure: plain types in, plain
//! types out. Parallelism (rayon) is over queries, resamples and flips, with
//! fixed-order reductions, so results do not depend on the thread count.

pub mod analysis;
pub mod chance;
pub mod matrix;
pub mod metrics;
pub mod significance;
