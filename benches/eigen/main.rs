//! Speed benchmark of the sparse generalized eigensolver against SciPy's
//! `eigsh(W, k, M=M, sigma=σ, which='LM')` on identical (W, M).
//!
//! ```text
//! cargo bench --bench eigen                      # sizes 5K 10K 20K 50K, k = 300
//! cargo bench --bench eigen -- --sizes 5000,10000 --k 300 --out /tmp/eigen-bench
//! ```
//!
//! For each size the parent process builds the operator (a cotangent Laplacian with
//! barycentric lumped mass of a bumpy torus mesh, or the mesh LBO once it exists), writes it
//! as Matrix Market (`W.mtx`, lower triangle, and `mass.txt`), then runs, one after the
//! other, a child process of itself (`--one`) that times shapeprint's solver and reports
//! its peak resident memory (VmHWM), and `python3 benches/eigen/scipy_peer.py` which times
//! SciPy on the same files and reports its peak memory (ru_maxrss). The parent prints a
//! table: times, ratio, memory, max relative eigenvalue difference.

/// The same allocator as the `shapeprint` binary (README, "Dependencies"), so the bench
/// measures what the binary does.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[path = "../common/mod.rs"]
mod common;

use faer::sparse::{SparseColMat, Triplet};
use shapeprint::io_util::{create_dir_all, write_atomic_with};
use shapeprint::operator::lbo::{LboOptions, lbo};
use shapeprint::shape::Mesh;
use shapeprint::spectrum::{EigenOptions, smallest_eigenpairs};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// A bumpy torus: nu × nv vertices on a (u, v) grid, R = 1, r = 0.4, the tube radius
/// modulated by 8% so the triangles are irregular. Returns (vertices, triangles).
fn torus(nu: usize, nv: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let tau = std::f64::consts::TAU;
    let mut verts = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            // Non-uniform parameter spacing as well.
            let u = tau * (i as f64 + 0.3 * (tau * i as f64 / nu as f64).sin()) / nu as f64;
            let v = tau * j as f64 / nv as f64;
            let r = 0.4 * (1.0 + 0.08 * (3.0 * u).sin() * (2.0 * v).cos());
            let rr = 1.0 + r * v.cos();
            verts.push([rr * u.cos(), rr * u.sin(), r * v.sin()]);
        }
    }
    let id = |i: usize, j: usize| (i % nu) * nv + (j % nv);
    let mut faces = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    (verts, faces)
}

fn problem(size: usize) -> (SparseColMat<usize, f64>, Vec<f64>) {
    // nu ≈ 2 nv keeps the triangles of the torus roughly isotropic.
    let nv = ((size as f64 / 2.0).sqrt()).round() as usize;
    let nu = size.div_ceil(nv);
    let (vertices, faces) = torus(nu, nv);
    // The production operator: cotangent W and mixed Voronoi mass (crates/numerics/src/operator/lbo.rs).
    let (op, _) = lbo(&Mesh { vertices, faces }, &LboOptions::default()).expect("LBO of the torus");
    (op.stiffness, op.mass)
}

fn write_problem(dir: &Path, w: &SparseColMat<usize, f64>, mass: &[f64]) {
    create_dir_all(dir).expect("create bench dir");
    let n = mass.len();
    let sym = w.symbolic();
    let mut entries = Vec::new();
    for j in 0..n {
        for (&i, &x) in sym.row_idx_of_col_raw(j).iter().zip(w.val_of_col(j)) {
            if i >= j {
                entries.push((i, j, x));
            }
        }
    }
    write_atomic_with(&dir.join("W.mtx"), |out| {
        writeln!(out, "%%MatrixMarket matrix coordinate real symmetric")?;
        writeln!(out, "{n} {n} {}", entries.len())?;
        for (i, j, x) in &entries {
            writeln!(out, "{} {} {:.17e}", i + 1, j + 1, x)?;
        }
        Ok(())
    })
    .expect("write W.mtx");
    write_atomic_with(&dir.join("mass.txt"), |out| {
        for m in mass {
            writeln!(out, "{m:.17e}")?;
        }
        Ok(())
    })
    .expect("write mass.txt");
}

fn read_problem(dir: &Path) -> (SparseColMat<usize, f64>, Vec<f64>) {
    let text = std::fs::read_to_string(dir.join("W.mtx")).expect("read W.mtx");
    let mut lines = text.lines().filter(|l| !l.starts_with('%'));
    let header: Vec<usize> = lines
        .next()
        .expect("header")
        .split_whitespace()
        .map(|x| x.parse().expect("int"))
        .collect();
    let n = header[0];
    let mut t = Vec::new();
    for l in lines {
        let mut it = l.split_whitespace();
        let i: usize = it.next().expect("i").parse().expect("i");
        let j: usize = it.next().expect("j").parse().expect("j");
        let x: f64 = it.next().expect("x").parse().expect("x");
        t.push(Triplet::new(i - 1, j - 1, x));
        if i != j {
            t.push(Triplet::new(j - 1, i - 1, x));
        }
    }
    let mass: Vec<f64> = std::fs::read_to_string(dir.join("mass.txt"))
        .expect("read mass")
        .lines()
        .map(|l| l.parse().expect("float"))
        .collect();
    (
        SparseColMat::try_new_from_triplets(n, n, &t).expect("triplets"),
        mass,
    )
}

fn vm_hwm_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|x| x.parse().ok()))
        })
        .unwrap_or(0)
}

/// Child: solve the problem in `dir`, write eigenvalues, print one JSON line.
fn run_one(dir: &Path, k: usize, opts: &EigenOptions) {
    let (w, mass) = read_problem(dir);
    let hwm_before = vm_hwm_kib();
    let t = Instant::now();
    let (spec, info) = smallest_eigenpairs(&w, &mass, k, opts).expect("solve");
    let secs = t.elapsed().as_secs_f64();
    // Peak memory of the solve itself, read before the verification below (which holds
    // another n × k matrix); the SciPy peer reads its peak right after eigsh likewise.
    let hwm = vm_hwm_kib();
    let orth = shapeprint::spectrum::orthogonality_error(&mass, spec.vectors.as_ref());
    write_atomic_with(&dir.join("shapeprint_values.txt"), |out| {
        for x in &spec.values {
            writeln!(out, "{x:.17e}")?;
        }
        Ok(())
    })
    .expect("write values");
    let summary = serde_json::json!({
        "seconds": secs,
        "vm_hwm_kib": hwm,
        "vm_hwm_before_kib": hwm_before,
        "max_residual": info.max_residual,
        "orthogonality": orth,
        "info": info,
    });
    println!("{summary}");
}

fn main() {
    let args = common::Args::from_env();
    let get = |flag: &str| args.value(flag);
    let k: usize = get("--k").map_or(300, |x| x.parse().expect("--k"));
    // Solver options (defaults unless given): --slices S, --block P, --rr-start F.
    let mut opts = EigenOptions::default();
    if let Some(x) = get("--slices") {
        opts.slices = Some(x.parse().expect("--slices"));
    }
    if let Some(x) = get("--block") {
        opts.block_size = x.parse().expect("--block");
    }
    if let Some(x) = get("--rr-start") {
        opts.rr_start_factor = x.parse().expect("--rr-start");
    }
    if let Some(dir) = get("--one") {
        run_one(Path::new(&dir), k, &opts);
        return;
    }
    let pass: Vec<String> = ["--slices", "--block", "--rr-start"]
        .iter()
        .filter_map(|f| get(f).map(|v| vec![f.to_string(), v]))
        .flatten()
        .collect();
    let sizes: Vec<usize> = get("--sizes")
        .unwrap_or_else(|| "5000,10000,20000,50000".into())
        .split(',')
        .map(|x| x.parse().expect("--sizes"))
        .collect();
    let out = get("--out")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("shapeprint-eigen-bench"));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/eigen/scipy_peer.py");
    let me = std::env::current_exe().expect("current exe");
    println!(
        "| n | shapeprint s | SciPy s | ratio | shapeprint peak MiB | SciPy peak MiB | max rel Δλ | shapeprint max residual | ‖ΦᵀMΦ−I‖ |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for &size in &sizes {
        let (w, mass) = problem(size);
        let dir = out.join(format!("n{}", mass.len()));
        write_problem(&dir, &w, &mass);
        drop(w);
        let ours = Command::new(&me)
            .args(["--one", dir.to_str().expect("utf8"), "--k", &k.to_string()])
            .args(&pass)
            .output()
            .expect("run child");
        let ours = common::json_line(&ours.stdout, "child");
        let peer = Command::new("python3")
            .args([script, dir.to_str().expect("utf8"), &k.to_string()])
            .output()
            .expect("run python3");
        if !peer.status.success() {
            eprintln!(
                "scipy_peer.py failed: {}",
                String::from_utf8_lossy(&peer.stderr)
            );
            continue;
        }
        let peer = common::json_line(&peer.stdout, "peer");
        let read_vals = |name: &str| -> Vec<f64> {
            std::fs::read_to_string(dir.join(name))
                .expect("values")
                .lines()
                .map(|l| l.parse().expect("float"))
                .collect()
        };
        let (a, b) = (
            read_vals("shapeprint_values.txt"),
            read_vals("scipy_values.txt"),
        );
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let diff = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs() / y.abs().max(1e-6 * scale))
            .fold(0.0f64, f64::max);
        let ts = ours["seconds"].as_f64().unwrap_or(f64::NAN);
        let tp = peer["seconds"].as_f64().unwrap_or(f64::NAN);
        println!(
            "| {} | {:.2} | {:.2} | {:.1}× | {:.0} | {:.0} | {:.1e} | {:.1e} | {:.1e} |",
            mass.len(),
            ts,
            tp,
            tp / ts,
            ours["vm_hwm_kib"].as_f64().unwrap_or(0.0) / 1024.0,
            peer["maxrss_kib"].as_f64().unwrap_or(0.0) / 1024.0,
            diff,
            ours["max_residual"].as_f64().unwrap_or(f64::NAN),
            ours["orthogonality"].as_f64().unwrap_or(f64::NAN),
        );
        let t = &ours["info"]["timings"];
        eprintln!(
            "n = {}: phases symbolic {:.3} bounds {:.3} boundaries {:.3} slices {:.3} cross {:.3} finish {:.3}; slices {}",
            mass.len(),
            t["symbolic"].as_f64().unwrap_or(0.0),
            t["bounds"].as_f64().unwrap_or(0.0),
            t["boundaries"].as_f64().unwrap_or(0.0),
            t["slices"].as_f64().unwrap_or(0.0),
            t["cross_slice"].as_f64().unwrap_or(0.0),
            t["finish"].as_f64().unwrap_or(0.0),
            ours["info"]["slices"]
                .as_array()
                .map(|s| s
                    .iter()
                    .map(|x| format!(
                        "[count {} basis {} steps {} solve {:.2}s orth {:.2}s rr {:.2}s]",
                        x["expected"],
                        x["basis_size"],
                        x["steps"],
                        x["solve_seconds"].as_f64().unwrap_or(0.0),
                        x["orthogonalization_seconds"].as_f64().unwrap_or(0.0),
                        x["rayleigh_ritz_seconds"].as_f64().unwrap_or(0.0)
                    ))
                    .collect::<Vec<_>>()
                    .join(" "))
                .unwrap_or_default()
        );
    }
}
