//! Speed benchmark of the dictionary / encoding / distance stages, side by side
//! with scikit-learn (`benches/encoding/peer.py`), and data export for the scikit-learn
//! development check (`benches/encoding/sklearn_check.py`). Not run in CI.
//!
//! Release build, from the crate root:
//!
//! ```text
//! cargo bench --bench encoding -- [--out DIR] [--check-only] [--quick]
//! python3 benches/encoding/peer.py DIR          # same arrays, scikit-learn / NumPy
//! cargo bench --bench encoding -- --real NPYDIR # GMM fit on real descriptors
//! python3 benches/encoding/peer.py --real NPYDIR
//! cargo bench --bench encoding -- --real-seeds NPYDIR N # whole fit, seeds 0..N, medians
//! python3 benches/encoding/peer.py --real-seeds NPYDIR N
//! python3 benches/encoding/sklearn_check.py DIR # GMM, KMeans, PCA agreement
//! # Lloyd iteration counts from the same initial centres (see kmeans_iters.py):
//! python3 benches/encoding/kmeans_iters.py seeds NPYDIR DUMPDIR
//! cargo bench --bench encoding -- --real-kmeans-dump NPYDIR DUMPDIR [SEED ...]
//! python3 benches/encoding/kmeans_iters.py compare NPYDIR DUMPDIR
//! ```
//!
//! DIR defaults to `target/encoding-bench`. `--quick` shrinks the GMM training set to
//! 29 × 2,000 rows. Data are synthetic (seeded): GMM training descriptors from a random
//! 38-component diagonal mixture in 100-D, one 10,000 × 100 "shape", and 1200 signatures
//! of 7600 values (2KD for K = 38, D = 100) in 60 classes of 20. The synthetic mixture is
//! well separated (its k-means and EM stop after 2 iterations), so `--real NPYDIR` fits
//! the same GMM to real descriptors instead: every `.npy` in NPYDIR, concatenated (e.g.
//! `shapeprint describe MESH --descriptor hks --out NPYDIR/NAME.npy` for the 29 training
//! shapes of an experiment).

/// The same allocator as the `shapeprint` binary (README, "Dependencies"), so the bench
/// measures what the binary does.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use faer::Mat;
use shapeprint::dictionary::{Dictionary, DictionaryModel, GmmParams, KMeansParams, gmm, kmeans};
use shapeprint::distance::{Distance, EmrParams, pca};
use shapeprint::encoding::{Encoding, FisherParams, SuperVectorParams};
use shapeprint::io_util::{create_dir_all, write_atomic};
use shapeprint::rng::Rng;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn npy(path: &Path, m: &Mat<f64>) {
    let header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
        m.nrows(),
        m.ncols()
    );
    let total = 10 + header.len() + 1;
    let pad = total.div_ceil(64) * 64 - total;
    let mut bytes = Vec::with_capacity(total + pad + 8 * m.nrows() * m.ncols());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&((header.len() + pad + 1) as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend(std::iter::repeat_n(b' ', pad));
    bytes.push(b'\n');
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            bytes.extend_from_slice(&m[(i, j)].to_le_bytes());
        }
    }
    write_atomic(path, &bytes).expect("write npy");
}

fn col(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), 1, |i, _| v[i])
}

/// `n` rows from a random K-component diagonal mixture in `d` dimensions.
fn mixture(n: usize, k: usize, d: usize, seed: u64, data_seed: u64) -> Mat<f64> {
    let mut r = Rng::seed_from(seed);
    let means: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..d).map(|_| 3.0 * r.normal()).collect())
        .collect();
    let sds: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..d).map(|_| 0.5 + r.uniform()).collect())
        .collect();
    let mut r = Rng::seed_from(data_seed);
    let mut x = Mat::<f64>::zeros(n, d);
    for i in 0..n {
        let c = r.below(k);
        for j in 0..d {
            x[(i, j)] = means[c][j] + sds[c][j] * r.normal();
        }
    }
    x
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64())
}

fn check_data(dir: &Path) {
    // Small, well-separated data for the scikit-learn agreement check.
    let x = mixture(3000, 4, 5, 101, 102);
    npy(&dir.join("check_x.npy"), &x);
    let g = GmmParams {
        components: 4,
        tol: 1e-6,
        ..Default::default()
    }
    .fit(x.as_ref(), None, 0)
    .unwrap();
    npy(&dir.join("check_gmm_weights.npy"), &col(&g.weights));
    npy(&dir.join("check_gmm_means.npy"), &g.means);
    npy(&dir.join("check_gmm_variances.npy"), &g.variances);
    npy(
        &dir.join("check_gmm_ll.npy"),
        &col(&[g.mean_log_likelihood(x.as_ref(), None)]),
    );
    let k = kmeans::fit(
        x.as_ref(),
        None,
        &KMeansParams {
            k: 4,
            ..Default::default()
        },
        0,
    )
    .unwrap();
    npy(&dir.join("check_kmeans_centres.npy"), &k.centres);
    npy(
        &dir.join("check_kmeans_inertia.npy"),
        &col(&[*k.info.inertia.last().unwrap()]),
    );
    let p = pca(x.as_ref(), 3).unwrap();
    npy(&dir.join("check_pca_components.npy"), &p.components);
    npy(&dir.join("check_pca_variances.npy"), &col(&p.variances));
    println!("check data written to {}", dir.display());
}

/// A C-order `<f8` 2-D `.npy` file (what `shapeprint describe --out X.npy` writes).
fn read_npy(path: &Path) -> Mat<f64> {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        b.starts_with(b"\x93NUMPY"),
        "{}: not a .npy file",
        path.display()
    );
    let (hlen, start) = if b[6] == 1 {
        (u16::from_le_bytes([b[8], b[9]]) as usize, 10)
    } else {
        (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12)
    };
    let header = std::str::from_utf8(&b[start..start + hlen]).expect("npy header");
    assert!(
        header.contains("'<f8'") && header.contains("'fortran_order': False"),
        "{}: expected C-order <f8, got {header}",
        path.display()
    );
    let shape = &header[header.find("'shape': (").expect("npy shape") + 10..];
    let dims: Vec<usize> = shape[..shape.find(')').expect("npy shape")]
        .split(',')
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    let (r, c) = (dims[0], dims[1]);
    let data = &b[start + hlen..];
    Mat::from_fn(r, c, |i, j| {
        let o = 8 * (i * c + j);
        f64::from_le_bytes(data[o..o + 8].try_into().expect("8 bytes"))
    })
}

/// `--real DIR`: the GMM fit (defaults, K = 38) on the concatenated rows of every `.npy`
/// in DIR (sorted by name), e.g. the HKS of the 29 training shapes of an experiment.
fn real_gmm(dir: &Path) {
    let x = load_real(dir);
    time_gmm(&x, "real: ");
}

/// `--real-seeds DIR N`: the whole GMM fit (k-means++ and Lloyd, then EM; defaults, K = 38)
/// for seeds 0..N on the rows of DIR, with each seed's k-means and EM iteration counts and
/// the medians. The k-means iteration count depends on the k-means++ draw (on 290K FAUST HKS
/// rows, 237 Lloyd iterations for seed 0 but 60-83 for scikit-learn's random_state 0-2),
/// so one seed per side compares the draws as much as the code; `peer.py --real-seeds DIR N`
/// is the same over scikit-learn's random_state 0..N.
fn real_gmm_seeds(dir: &Path, n: u64) {
    let x = load_real(dir);
    let (mut t_fits, mut t_kms, mut kits) = (vec![], vec![], vec![]);
    for seed in 0..n {
        let p = KMeansParams {
            k: 38,
            ..Default::default()
        };
        let (km, t_km) = time(|| kmeans::fit(x.as_ref(), None, &p, seed).unwrap());
        let (g, t_fit) = time(|| GmmParams::default().fit(x.as_ref(), None, seed).unwrap());
        println!(
            "real seed {seed}: kmeans {:.3} s ({} Lloyd iterations, inertia {:.10e}); GMM fit {:.3} s ({} EM iterations, converged {}, mean log-lik {:.6})",
            t_km,
            km.info.iterations,
            km.info.inertia.last().unwrap(),
            t_fit,
            g.info.iterations,
            g.info.converged,
            g.info.log_likelihood.last().unwrap()
        );
        t_fits.push(t_fit);
        t_kms.push(t_km);
        kits.push(km.info.iterations as f64);
    }
    println!(
        "real seeds 0..{n}: median GMM fit {:.3} s, median kmeans {:.3} s, median Lloyd iterations {}",
        median(t_fits),
        median(t_kms),
        median(kits)
    );
}

/// The `.npy` files in `dir` whose names start with `prefix`, sorted by name.
fn npy_files(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "npy")
                && p.file_name()
                    .is_some_and(|f| f.to_string_lossy().starts_with(prefix))
        })
        .collect();
    files.sort();
    files
}

/// Every `.npy` in `dir` (sorted by name), rows concatenated.
fn load_real(dir: &Path) -> Mat<f64> {
    let files = npy_files(dir, "");
    let parts: Vec<Mat<f64>> = files.iter().map(|f| read_npy(f)).collect();
    let d = parts[0].ncols();
    let n: usize = parts.iter().map(|p| p.nrows()).sum();
    let mut x = Mat::<f64>::zeros(n, d);
    let mut at = 0;
    for p in &parts {
        x.subrows_mut(at, p.nrows()).copy_from(p);
        at += p.nrows();
    }
    println!("real descriptors: {} files, {n} × {d}", files.len());
    x
}

/// `--real-kmeans-dump NPYDIR DUMPDIR [SEED ...]` (development): our k-means++
/// centres for each SEED (default 0 to 4) as DUMPDIR/init_ours_sSEED.npy, then our Lloyd
/// iterations (K = 38, defaults) from every DUMPDIR/init_*.npy (also scikit-learn's, written
/// by `kmeans_iters.py seeds`), by the Hamerly path `fit` runs and by a plain full
/// assignment, with the per-iteration inertia and total squared centre shift written as
/// DUMPDIR/ours_{hamerly,plain}_NAME_{inertia,shift}.npy for `kmeans_iters.py compare`.
fn real_kmeans_dump(npydir: &Path, dump: &Path, seeds: &[u64]) {
    let x = load_real(npydir);
    create_dir_all(dump).unwrap();
    let p = KMeansParams {
        k: 38,
        ..Default::default()
    };
    for &s in seeds {
        let c0 = kmeans::kmeans_plus_plus(x.as_ref(), None, &p, s).unwrap();
        npy(&dump.join(format!("init_ours_s{s}.npy")), &c0);
    }
    let inits = npy_files(dump, "init_");
    for f in &inits {
        let stem = f.file_stem().unwrap().to_string_lossy();
        let name = &stem["init_".len()..];
        let c0 = read_npy(f);
        for (path, method) in [
            ("hamerly", kmeans::LloydMethod::Hamerly),
            ("plain", kmeans::LloydMethod::Full),
        ] {
            let (m, shifts) =
                kmeans::lloyd_from(x.as_ref(), None, &p, c0.as_ref(), method).unwrap();
            npy(
                &dump.join(format!("ours_{path}_{name}_inertia.npy")),
                &col(&m.info.inertia),
            );
            npy(
                &dump.join(format!("ours_{path}_{name}_shift.npy")),
                &col(&shifts),
            );
            println!(
                "{name} {path}: {} Lloyd iterations (converged {}), reseeded {}, final inertia {:.10e}, last shifts {:?}",
                m.info.iterations,
                m.info.converged,
                m.info.reseeded,
                m.info.inertia.last().unwrap(),
                &shifts[shifts.len().saturating_sub(3)..]
            );
        }
    }
}

/// The k-means initialisation alone, one EM iteration early in the fit (median of 3), the
/// GMM fit (defaults, K = 38), and one EM iteration at the fitted model (median of 3),
/// printed with `label` in front.
fn time_gmm(x: &Mat<f64>, label: &str) -> gmm::GmmModel {
    let (km, t_km) = time(|| {
        kmeans::fit(
            x.as_ref(),
            None,
            &KMeansParams {
                k: 38,
                ..Default::default()
            },
            0,
        )
        .unwrap()
    });
    println!(
        "{label}kmeans init (k-means++ + {} Lloyd iterations): {:.3} s",
        km.info.iterations, t_km
    );
    // An EM iteration early in the fit (at the model after one EM step from the k-means
    // initialisation) costs more than at the fitted model when overlapping components
    // leave many responsibilities far from 0; time both.
    let g1 = GmmParams {
        max_iter: 1,
        ..Default::default()
    }
    .fit(x.as_ref(), None, 0)
    .unwrap();
    let shift1 = g1.mixture_mean();
    let mut early = vec![];
    for _ in 0..3 {
        let (_, t) = time(|| g1.statistics(x.as_ref(), None, &shift1, gmm::Posterior::Standard));
        early.push(t);
    }
    println!(
        "{label}GMM one EM iteration after the first (E-step + M-step moments): median {:.3} s {:?}",
        median(early.clone()),
        early
    );
    let (g, t_fit) = time(|| GmmParams::default().fit(x.as_ref(), None, 0).unwrap());
    println!(
        "{label}GMM fit K=38 on {} × {}: {:.3} s, {} EM iterations (converged {}), mean log-lik {:.6}",
        x.nrows(),
        x.ncols(),
        t_fit,
        g.info.iterations,
        g.info.converged,
        g.info.log_likelihood.last().unwrap()
    );
    let shift: Vec<f64> = g.mixture_mean();
    let mut per_iter = vec![];
    for _ in 0..3 {
        let (_, t) = time(|| g.statistics(x.as_ref(), None, &shift, gmm::Posterior::Standard));
        per_iter.push(t);
    }
    println!(
        "{label}GMM one EM iteration (E-step + M-step moments): median {:.3} s {:?}",
        median(per_iter.clone()),
        per_iter
    );
    g
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--real-kmeans-dump") {
        let seeds: Vec<u64> = args
            .get(i + 3..)
            .unwrap_or_default()
            .iter()
            .map_while(|a| a.parse().ok())
            .collect();
        real_kmeans_dump(
            Path::new(args.get(i + 1).expect("--real-kmeans-dump NPYDIR DUMPDIR")),
            Path::new(args.get(i + 2).expect("--real-kmeans-dump NPYDIR DUMPDIR")),
            if seeds.is_empty() {
                &[0, 1, 2, 3, 4]
            } else {
                &seeds
            },
        );
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--real-seeds") {
        let n: u64 = args
            .get(i + 2)
            .and_then(|a| a.parse().ok())
            .expect("--real-seeds DIR N");
        real_gmm_seeds(Path::new(args.get(i + 1).expect("--real-seeds DIR N")), n);
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--real") {
        real_gmm(Path::new(args.get(i + 1).expect("--real DIR")));
        return;
    }
    let quick = args.iter().any(|a| a == "--quick");
    let check_only = args.iter().any(|a| a == "--check-only");
    let dir = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/target/encoding-bench"
            ))
        });
    create_dir_all(&dir).unwrap();
    println!("threads: {}", rayon::current_num_threads());
    check_data(&dir);
    if check_only {
        return;
    }

    // --- GMM: 29 models × 10,000 points × 100 dims, K = 38 ---------------------------
    let (k, d) = (38, 100);
    let per_model = if quick { 2000 } else { 10_000 };
    let x = mixture(29 * per_model, k, d, 1, 2);
    npy(&dir.join("gmm_train.npy"), &x);
    let g = time_gmm(&x, "");
    npy(&dir.join("gmm_weights.npy"), &col(&g.weights));
    npy(&dir.join("gmm_means.npy"), &g.means);
    npy(&dir.join("gmm_variances.npy"), &g.variances);

    // --- Fisher / Super Vector of one 10,000 × 100 shape -----------------------------
    let shape = mixture(10_000, k, d, 1, 3);
    npy(&dir.join("shape.npy"), &shape);
    let model = DictionaryModel::Gmm(g);
    let fv_p = FisherParams::default();
    let sv_p = SuperVectorParams::default();
    let mut fv = vec![];
    let mut t_fv = vec![];
    let mut t_sv = vec![];
    let mut sv = vec![];
    for _ in 0..20 {
        let (z, t) = time(|| fv_p.encode(&model, shape.as_ref(), None).unwrap());
        fv = z;
        t_fv.push(t);
        let (z, t) = time(|| sv_p.encode(&model, shape.as_ref(), None).unwrap());
        sv = z;
        t_sv.push(t);
    }
    println!(
        "Fisher Vector 10,000 × 100, K=38 (PN+L2): median {:.4} s",
        median(t_fv)
    );
    println!(
        "Super Vector 10,000 × 100, K=38 (PN+L2): median {:.4} s",
        median(t_sv)
    );
    npy(&dir.join("fv.npy"), &col(&fv));
    npy(&dir.join("sv.npy"), &col(&sv));

    // --- EMR on 1200 signatures -------------------------------------------------------
    let sig_d = 2 * k * d;
    let mut r = Rng::seed_from(5);
    let centres: Vec<Vec<f64>> = (0..60)
        .map(|_| (0..sig_d).map(|_| r.normal()).collect())
        .collect();
    let sig = Mat::from_fn(1200, sig_d, |i, j| centres[i / 20][j] + 0.7 * r.normal());
    npy(&dir.join("signatures.npy"), &sig);
    let emr = EmrParams::default();
    let mut t_emr = vec![];
    let mut dis = Mat::<f64>::zeros(0, 0);
    for _ in 0..3 {
        let (m, t) = time(|| emr.dissimilarities(sig.as_ref()).unwrap());
        dis = m;
        t_emr.push(t);
    }
    let nn_ok = (0..1200)
        .filter(|&q| {
            let best = (0..1200)
                .filter(|&j| j != q)
                .min_by(|&a, &b| dis[(q, a)].total_cmp(&dis[(q, b)]))
                .unwrap();
            best / 20 == q / 20
        })
        .count();
    println!(
        "EMR 1200 × {sig_d}, {} anchors, s = {}: median {:.3} s {:?}; nearest neighbour in class {}/1200",
        emr.anchor_count(1200),
        emr.neighbours,
        median(t_emr.clone()),
        t_emr,
        nn_ok
    );
}
