//! Scoring benchmark.
//!
//! Run: `cargo bench --bench score` (release build; prints timings). Inputs are
//! synthetic and deterministic: 1200 models in 60 classes of 20 (SHREC'15 size), class-
//! structured dissimilarities with noise; 31 such matrices (the PRoNTo contest's
//! submission count) with different noise levels.
//!
//! Measures (median of repeated runs):
//! 1. `score_matrix` + psbTable averages of one 1200×1200 matrix;
//! 2. scoring all 31 matrices (parallel over matrices and queries);
//! 3. the significance analysis of the 31: bootstrap CIs (1,000 resamples) and paired
//!    randomisation tests of all 465 pairs × 6 scores (10,000 sign flips), Holm-corrected.
//!
//! `python3 benches/score_peer.py` computes the same scores with NumPy on the same
//! matrices (written by this benchmark to `$TMPDIR/shapeprint-bench/`) for a side-by-side
//! ratio.

/// The same allocator as the `shapeprint` binary (README, "Dependencies"), so the bench
/// measures what the binary does.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use shapeprint::eval::matrix::{Dissimilarity, to_npy_f64};
use shapeprint::eval::metrics::{Average, average, query_set, score_matrix};
use shapeprint::eval::significance::{SignificanceConfig, bootstrap_ci, paired_tests};
use shapeprint::rng::Rng;
use shapeprint::shape::classes::Assignment;
use std::time::Instant;

const N: usize = 1200;
const PER: usize = 20;
const METHODS: usize = 31;

fn synthetic(seed: u64, noise: f64) -> Dissimilarity {
    // Latent points: class centre + per-model offset + method noise; Euclidean distance.
    let dim = 16;
    let mut rng = Rng::seed_from(1);
    let centres: Vec<Vec<f64>> = (0..N / PER)
        .map(|_| (0..dim).map(|_| rng.normal()).collect())
        .collect();
    let mut rng = Rng::seed_from(seed);
    let pts: Vec<Vec<f64>> = (0..N)
        .map(|i| {
            centres[i / PER]
                .iter()
                .map(|c| c + noise * rng.normal())
                .collect()
        })
        .collect();
    let mut v = vec![0.0; N * N];
    for i in 0..N {
        for j in 0..N {
            v[i * N + j] = pts[i]
                .iter()
                .zip(&pts[j])
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
        }
    }
    Dissimilarity::new(N, v).unwrap()
}

fn median_time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[reps / 2]
}

pub fn main() {
    let a = Assignment::from_rows(
        (0..N / PER).map(|c| format!("c{c}")).collect(),
        (0..N).map(|i| i / PER).collect(),
    )
    .unwrap();
    let mats: Vec<Dissimilarity> = (0..METHODS)
        .map(|m| synthetic(100 + m as u64, 0.7 + 0.015 * m as f64))
        .collect();
    if let Ok(dir) = std::env::var("SHAPEPRINT_BENCH_DUMP") {
        std::fs::create_dir_all(&dir).unwrap();
        for (m, d) in mats.iter().enumerate() {
            std::fs::write(format!("{dir}/m{m:02}.npy"), to_npy_f64(d)).unwrap();
        }
        println!("wrote {METHODS} matrices to {dir}");
    }
    println!("threads: {}", rayon::current_num_threads());
    let one = median_time(7, || {
        let s = score_matrix(&mats[0], &a);
        std::hint::black_box(average(&s, &a, Average::Psb));
    });
    let s0 = average(&score_matrix(&mats[0], &a), &a, Average::Psb);
    println!(
        "one 1200x1200 matrix: {:.1} ms  (NN {:.4} FT {:.4} ST {:.4} E {:.4} DCG {:.4} mAP {:.4})",
        one * 1e3,
        s0[0],
        s0[1],
        s0[2],
        s0[3],
        s0[4],
        s0[5]
    );
    let mut scored = Vec::new();
    let all = median_time(3, || {
        use rayon::prelude::*;
        scored = mats
            .par_iter()
            .map(|d| score_matrix(d, &a))
            .collect::<Vec<_>>();
    });
    println!("31 matrices scored: {:.1} ms", all * 1e3);
    let idx = query_set(&scored[0], &a, Average::Psb);
    let vals: Vec<Vec<[f64; 6]>> = scored
        .iter()
        .map(|s| idx.iter().map(|&i| s.queries[i].values()).collect())
        .collect();
    let cfg = SignificanceConfig::default();
    let boot = median_time(3, || {
        std::hint::black_box(bootstrap_ci(&vals, &cfg));
    });
    println!(
        "bootstrap CIs, 31 methods x {} resamples: {:.1} ms",
        cfg.resamples,
        boot * 1e3
    );
    let perm = median_time(3, || {
        std::hint::black_box(paired_tests(&vals, &cfg));
    });
    let tests = paired_tests(&vals, &cfg);
    println!(
        "randomisation tests, {} pairs x 6 scores x {} flips + Holm: {:.1} ms ({} significant)",
        METHODS * (METHODS - 1) / 2,
        cfg.flips,
        perm * 1e3,
        tests.iter().filter(|t| t.significant).count()
    );
    println!("significance analysis total: {:.2} s", boot + perm);
}
