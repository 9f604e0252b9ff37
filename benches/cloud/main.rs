//! Speed benchmark of the MFLO pipeline (build + 100 smallest eigenpairs) against
//! `robust_laplacian.point_cloud_laplacian` + SciPy `eigsh` (shift-invert) on the same
//! points.
//!
//! ```text
//! cargo bench --bench cloud                          # 3000, 4000, 10000 points, k = 100
//! cargo bench --bench cloud -- --sizes 3000 --k 100 --repeats 3 --out /tmp/cloud-bench \
//!     --mesh ../shared/data/shrec10/T0.off [--peer-blas-threads]
//! ```
//!
//! For each size the points are a Poisson-disk sample (seed 0) of a mesh (`--mesh`, by
//! default the SHREC'10 `../shared/data/shrec10/T0.off` beside the crate if present,
//! otherwise a torus), written to `DIR/points.txt`. Then, one after the other (never concurrently), this process times
//! MFLO (k = 15) + `smallest_eigenpairs` (k eigenpairs, default options) and
//! `python3 benches/cloud/peer.py` times `robust_laplacian.point_cloud_laplacian`
//! (its default 30 neighbours) + `eigsh(L, k, M, sigma=1e-8)` on the same points. Each
//! side reports the median of `--repeats` runs of build and solve. The table gives both
//! and the ratio peer / ours of the totals; below it one line per size gives our solver's
//! deterministic work (factorisations, bound rounds, and per slice its count, basis size,
//! block steps and Rayleigh–Ritz extractions), which compares across runs where the times
//! do not.
//!
//! The peer runs with `OPENBLAS_NUM_THREADS=OMP_NUM_THREADS=MKL_NUM_THREADS=1`
//! unless `--peer-blas-threads` is given: SuperLU (the shift-invert factorisation) is
//! single-threaded anyway, and on a loaded 2-core machine threaded BLAS inside ARPACK
//! was 4–9× slower than one thread (measured while writing this bench), so one thread
//! is the peer's best configuration there.

/// The same allocator as the `shapeprint` binary (README, "Dependencies"), so the bench
/// measures what the binary does.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[path = "../common/mod.rs"]
mod common;

use shapeprint::geometry::primitives::torus;
use shapeprint::geometry::sampling::{SamplingParams, poisson_disk_sample};
use shapeprint::io_util::{create_dir_all, write_atomic_with};
use shapeprint::operator::mflo::{MfloParams, mflo};
use shapeprint::shape::{Shape, read_shape};
use shapeprint::spectrum::{EigenOptions, smallest_eigenpairs};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let args = common::Args::from_env();
    let get = |flag: &str| args.value(flag);
    let k: usize = get("--k").map_or(100, |x| x.parse().expect("--k"));
    let repeats: usize = get("--repeats").map_or(3, |x| x.parse().expect("--repeats"));
    let sizes: Vec<usize> = get("--sizes")
        .unwrap_or_else(|| "3000,4000,10000".into())
        .split(',')
        .map(|x| x.parse().expect("--sizes"))
        .collect();
    let out = PathBuf::from(get("--out").unwrap_or_else(|| "/tmp/shapeprint-cloud-bench".into()));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/cloud/peer.py");
    let default_mesh = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/shrec10/T0.off");
    let mesh_path = get("--mesh").unwrap_or_else(|| default_mesh.to_string());
    let data = Path::new(&mesh_path);
    let peer_blas_threads = args.has("--peer-blas-threads");
    let (mesh, source) = match read_shape(data) {
        Ok(Shape::Mesh(m)) => (m, data.display().to_string()),
        _ => (
            torus(1.0, 0.4, 120, 48).expect("torus"),
            format!("torus R = 1, r = 0.4 ({} absent)", data.display()),
        ),
    };
    println!("points: Poisson-disk samples of {source}; k = {k} eigenpairs; median of {repeats}");
    println!(
        "threads: shapeprint rayon {}; peer BLAS {}",
        rayon::current_num_threads(),
        if peer_blas_threads { "default" } else { "1" }
    );
    println!(
        "| n | MFLO build s | shapeprint eigen s | shapeprint total s | robust_laplacian build s | eigsh s | peer total s | ratio peer/ours |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut all_counts = Vec::new();
    for &n in &sizes {
        let pts = poisson_disk_sample(
            &mesh,
            &SamplingParams {
                points: n,
                seed: 0,
                ..SamplingParams::default()
            },
        )
        .expect("sampling")
        .points;
        let dir = out.join(format!("n{n}"));
        create_dir_all(&dir).expect("bench dir");
        write_atomic_with(&dir.join("points.txt"), |w| {
            for p in &pts {
                writeln!(w, "{:.17e} {:.17e} {:.17e}", p[0], p[1], p[2])?;
            }
            Ok(())
        })
        .expect("write points");
        let mut builds = Vec::new();
        let mut solves = Vec::new();
        let mut counts = String::new();
        for _ in 0..repeats {
            let t = Instant::now();
            let op = mflo(&pts, &MfloParams::default()).expect("MFLO");
            builds.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            let (s, info) =
                smallest_eigenpairs(&op.stiffness, &op.mass, k, &EigenOptions::default())
                    .expect("eigensolver");
            solves.push(t.elapsed().as_secs_f64());
            // Deterministic (same points, same seed): the same every repeat.
            let slices: Vec<String> = info
                .slices
                .iter()
                .map(|sl| {
                    format!(
                        "{}/{}/{}/{}",
                        sl.expected, sl.basis_size, sl.steps, sl.rayleigh_ritz
                    )
                })
                .collect();
            counts = format!(
                "n = {n}: {} factorisations in {} bound rounds, slices (count/basis/steps/extractions) {}, max residual {:.1e}",
                info.factorizations,
                info.bound_attempts,
                slices.join(" "),
                info.max_residual
            );
            assert_eq!(s.values.len(), k);
        }
        all_counts.push(counts);
        let (b, s) = (median(builds), median(solves));
        let mut cmd = Command::new("python3");
        cmd.args([
            script,
            dir.to_str().expect("utf8"),
            &k.to_string(),
            &repeats.to_string(),
        ]);
        if !peer_blas_threads {
            for var in ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"] {
                cmd.env(var, "1");
            }
        }
        let peer = cmd.output().expect("run python3");
        if !peer.status.success() {
            eprintln!("peer.py failed: {}", String::from_utf8_lossy(&peer.stderr));
            println!("| {n} | {b:.3} | {s:.3} | {:.3} | — | — | — | — |", b + s);
            continue;
        }
        let peer = common::json_line(&peer.stdout, "peer");
        let pb = peer["build_seconds"].as_f64().unwrap_or(f64::NAN);
        let ps = peer["eigsh_seconds"].as_f64().unwrap_or(f64::NAN);
        println!(
            "| {n} | {b:.3} | {s:.3} | {:.3} | {pb:.3} | {ps:.3} | {:.3} | {:.2}× |",
            b + s,
            pb + ps,
            (pb + ps) / (b + s)
        );
    }
    // The solver's work in deterministic counts: unlike the times above, comparable across
    // runs and machines (the times on this VM drift by 1.5–2× over minutes).
    println!();
    for c in &all_counts {
        println!("{c}");
    }
}
