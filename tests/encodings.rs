//! Dictionaries, encodings and distances against independent truth: sampled mixtures with
//! known parameters, closed forms, hand-computed cases, the Woodbury identity.

use faer::Mat;
use shapeprint::dictionary::{
    Dictionary, DictionaryModel, DictionaryParams, GmmModel, GmmParams, KMeansParams, Posterior,
    TrainingModels, TrainingParams, kmeans, select_training,
};
use shapeprint::distance::{
    Distance, DistanceParams, EmrParams, EuclideanParams, MrParams, PcaParams, emr,
    manifold_ranking, pca, scores_to_dissimilarities,
};
use shapeprint::encoding::{
    BofParams, Encoding, EncodingParams, FisherParams, LlcParams, Normalisation, SuperVectorParams,
    SvScaling, VqParams,
};
use shapeprint::rng::Rng;

/// Rows sampled from a diagonal mixture; returns (data, labels).
fn sample_mixture(
    n: usize,
    weights: &[f64],
    means: &[Vec<f64>],
    sds: &[Vec<f64>],
    seed: u64,
) -> (Mat<f64>, Vec<usize>) {
    let d = means[0].len();
    let mut rng = Rng::seed_from(seed);
    let mut x = Mat::<f64>::zeros(n, d);
    let mut labels = vec![];
    for i in 0..n {
        let u = rng.uniform();
        let mut acc = 0.0;
        let mut k = weights.len() - 1;
        for (a, w) in weights.iter().enumerate() {
            acc += w;
            if u < acc {
                k = a;
                break;
            }
        }
        labels.push(k);
        for j in 0..d {
            x[(i, j)] = means[k][j] + sds[k][j] * rng.normal();
        }
    }
    (x, labels)
}

fn gmm_model(weights: Vec<f64>, means: &[Vec<f64>], vars: &[Vec<f64>]) -> GmmModel {
    let (k, d) = (means.len(), means[0].len());
    GmmModel::from_parts(
        weights,
        Mat::from_fn(k, d, |a, j| means[a][j]),
        Mat::from_fn(k, d, |a, j| vars[a][j]),
    )
    .unwrap()
}

#[test]
fn a_gmm_from_parts_refuses_what_is_not_a_mixture() {
    let m = |k: usize, d: usize, v: f64| Mat::from_fn(k, d, |_, _| v);
    let err = |w: Vec<f64>, mu: Mat<f64>, var: Mat<f64>| {
        GmmModel::from_parts(w, mu, var).unwrap_err().to_string()
    };
    assert!(err(vec![0.5, 0.6], m(2, 3, 0.0), m(2, 3, 1.0)).contains("sum to 1"));
    assert!(err(vec![1.0], m(2, 3, 0.0), m(2, 3, 1.0)).contains("1 weights, 2×3 means"));
    assert!(err(vec![0.5, 0.5], m(2, 3, 0.0), m(2, 3, 0.0)).contains("variance 0"));
    assert!(err(vec![1.5, -0.5], m(2, 3, 0.0), m(2, 3, 1.0)).contains(">= 0"));
    assert!(err(vec![0.5, 0.5], m(2, 3, f64::NAN), m(2, 3, 1.0)).contains("mean NaN"));
    let g = GmmModel::from_parts(vec![0.25, 0.75], m(2, 3, 0.0), m(2, 3, 2.0)).unwrap();
    assert_eq!(g.info.iterations, 0);
}

fn random_mat(n: usize, d: usize, seed: u64) -> Mat<f64> {
    let mut rng = Rng::seed_from(seed);
    Mat::from_fn(n, d, |_, _| rng.normal())
}

#[test]
fn gmm_recovers_a_sampled_mixture() {
    let w = [0.2, 0.3, 0.5];
    let means = vec![
        vec![0.0, 0.0, 0.0],
        vec![6.0, 0.0, 3.0],
        vec![0.0, 7.0, -4.0],
    ];
    let sds = vec![
        vec![0.5, 1.0, 0.8],
        vec![1.2, 0.6, 0.7],
        vec![0.9, 0.9, 1.5],
    ];
    let (x, _) = sample_mixture(12_000, &w, &means, &sds, 11);
    let p = GmmParams {
        components: 3,
        tol: 1e-8,
        ..Default::default()
    };
    let m = p.fit(x.as_ref(), None, 5).unwrap();
    assert!(m.info.converged, "{:?}", m.info.log_likelihood);
    // Match fitted components to the truth by nearest mean.
    for (t, mu) in means.iter().enumerate() {
        let a = (0..3)
            .min_by(|&a, &b| {
                let da: f64 = (0..3).map(|j| (m.means[(a, j)] - mu[j]).powi(2)).sum();
                let db: f64 = (0..3).map(|j| (m.means[(b, j)] - mu[j]).powi(2)).sum();
                da.total_cmp(&db)
            })
            .unwrap();
        // n_k ≥ 2400: standard errors ≤ 1.5/√2400 ≈ 0.03 on means, ≈ 3% on variances.
        assert!(
            (m.weights[a] - w[t]).abs() < 0.02,
            "weight {} vs {}",
            m.weights[a],
            w[t]
        );
        for j in 0..3 {
            assert!(
                (m.means[(a, j)] - mu[j]).abs() < 0.12,
                "mean {t},{j}: {}",
                m.means[(a, j)]
            );
            let v = sds[t][j] * sds[t][j];
            assert!(
                (m.variances[(a, j)] / v - 1.0).abs() < 0.1,
                "var {t},{j}: {} vs {v}",
                m.variances[(a, j)]
            );
        }
    }
    // EM never decreases the likelihood.
    for p in m.info.log_likelihood.windows(2) {
        assert!(p[1] >= p[0] - 1e-9, "{:?}", m.info.log_likelihood);
    }
}

#[test]
fn weighted_statistics_equal_repeated_rows() {
    // Integer weights are the same as repeating rows: the log-likelihood of a fitted model
    // and a k-means fit started from the same seed on weights vs. repetitions.
    let x = random_mat(300, 2, 3);
    let w: Vec<f64> = (0..300).map(|i| (i % 3 + 1) as f64).collect();
    let mut rows = vec![];
    for i in 0..300 {
        for _ in 0..(i % 3 + 1) {
            rows.push(i);
        }
    }
    let xr = Mat::from_fn(rows.len(), 2, |r, j| x[(rows[r], j)]);
    let p = GmmParams {
        components: 2,
        max_iter: 5,
        tol: 0.0,
        ..Default::default()
    };
    let g = p.fit(x.as_ref(), Some(&w), 1).unwrap();
    let lw = g.mean_log_likelihood(x.as_ref(), Some(&w));
    let lr = g.mean_log_likelihood(xr.as_ref(), None);
    assert!((lw - lr).abs() < 1e-12, "{lw} vs {lr}");
    // The weighted fit improves the weighted likelihood over its initialisation.
    assert!(lw >= g.info.log_likelihood[0]);
}

#[test]
fn kmeans_finds_well_separated_clusters() {
    let means = vec![
        vec![0.0, 0.0],
        vec![10.0, 0.0],
        vec![0.0, 10.0],
        vec![10.0, 10.0],
    ];
    let sds = vec![vec![0.5, 0.5]; 4];
    let (x, labels) = sample_mixture(2000, &[0.25; 4], &means, &sds, 2);
    let m = kmeans::fit(
        x.as_ref(),
        None,
        &KMeansParams {
            k: 4,
            ..Default::default()
        },
        9,
    )
    .unwrap();
    assert!(m.info.converged);
    let mut mapped = [usize::MAX; 4];
    for (t, mu) in means.iter().enumerate() {
        let a = (0..4)
            .find(|&a| {
                (m.centres[(a, 0)] - mu[0]).abs() < 0.1 && (m.centres[(a, 1)] - mu[1]).abs() < 0.1
            })
            .unwrap_or_else(|| panic!("no centre near {mu:?}: {:?}", m.centres));
        mapped[t] = a;
    }
    let mut s = mapped.to_vec();
    s.sort();
    s.dedup();
    assert_eq!(s.len(), 4);
    // masses are the cluster sizes
    for t in 0..4 {
        let n = labels.iter().filter(|&&l| l == t).count() as f64;
        assert_eq!(m.masses[mapped[t]], n);
        // RMS radius of an isotropic 2-D Gaussian with sd 0.5: 0.5·√2
        assert!(
            (m.radii[mapped[t]] - 0.5 * 2f64.sqrt()).abs() < 0.05,
            "{}",
            m.radii[mapped[t]]
        );
    }
}

#[test]
fn kmeans_reseeds_empty_clusters_and_handles_duplicates() {
    // 3 distinct points, k = 3, repeated many times: each centre on one point.
    let pts = [[0.0, 0.0], [5.0, 5.0], [9.0, 0.0]];
    let x = Mat::from_fn(30, 2, |i, j| pts[i % 3][j]);
    let m = kmeans::fit(
        x.as_ref(),
        None,
        &KMeansParams {
            k: 3,
            ..Default::default()
        },
        4,
    )
    .unwrap();
    let mut found: Vec<[f64; 2]> = (0..3)
        .map(|a| [m.centres[(a, 0)], m.centres[(a, 1)]])
        .collect();
    found.sort_by(|a, b| a[0].total_cmp(&b[0]));
    assert_eq!(found, vec![[0.0, 0.0], [5.0, 5.0], [9.0, 0.0]]);
    assert_eq!(m.info.inertia.last().copied(), Some(0.0));
    // Too few points for k.
    let err = kmeans::fit(
        x.subrows(0, 2),
        None,
        &KMeansParams {
            k: 3,
            ..Default::default()
        },
        0,
    );
    assert!(matches!(
        err,
        Err(shapeprint::dictionary::DictionaryError::TooFewPoints { points: 2, k: 3 })
    ));
}

#[test]
fn fits_are_deterministic_per_seed_and_thread_count() {
    let x = random_mat(5000, 4, 8);
    let p = GmmParams {
        components: 5,
        max_iter: 20,
        ..Default::default()
    };
    let run = |threads: usize, seed: u64| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| p.fit(x.as_ref(), None, seed).unwrap())
    };
    let a = run(1, 3);
    let b = run(2, 3);
    let c = run(2, 3);
    assert_eq!(a, b);
    assert_eq!(b, c);
    let d = run(2, 4);
    assert_ne!(a.means, d.means);
}

#[test]
fn fisher_vector_of_one_component_is_the_normalised_moments() {
    let (t, d) = (500, 3);
    let mut x = random_mat(t, d, 21);
    for i in 0..t {
        x[(i, 1)] = 2.0 + 3.0 * x[(i, 1)];
    }
    let mu = vec![0.3, 1.0, -0.5];
    let var = vec![2.0, 4.0, 0.5];
    let model = DictionaryModel::Gmm(gmm_model(
        vec![1.0],
        std::slice::from_ref(&mu),
        std::slice::from_ref(&var),
    ));
    let raw = FisherParams {
        normalise: Normalisation::NONE,
        ..Default::default()
    };
    let fv = raw.encode(&model, x.as_ref(), None).unwrap();
    assert_eq!(fv.len(), 2 * d);
    for j in 0..d {
        let mean: f64 = (0..t).map(|i| x[(i, j)]).sum::<f64>() / t as f64;
        let m2: f64 = (0..t).map(|i| (x[(i, j)] - mu[j]).powi(2)).sum::<f64>() / t as f64;
        let u = (mean - mu[j]) / var[j].sqrt();
        let v = (m2 / var[j] - 1.0) / 2f64.sqrt();
        assert!((fv[j] - u).abs() < 1e-12, "u_{j}: {} vs {u}", fv[j]);
        assert!((fv[d + j] - v).abs() < 1e-12, "v_{j}: {} vs {v}", fv[d + j]);
    }
    // Default (PN + L2) is the normalised version of the same vector.
    let full = FisherParams::default()
        .encode(&model, x.as_ref(), None)
        .unwrap();
    let mut expect = fv.clone();
    for v in expect.iter_mut() {
        *v = v.signum() * v.abs().sqrt();
    }
    let n = expect.iter().map(|v| v * v).sum::<f64>().sqrt();
    for (a, b) in full.iter().zip(&expect) {
        assert!((a - b / n).abs() < 1e-12);
    }
}

#[test]
fn fisher_vector_matches_direct_formula_and_posteriors() {
    // Two components in 1-D, three points: compute eq. 4.5–4.7 by hand.
    let mus = [-1.0, 2.0];
    let vars = [0.5, 2.0];
    let ws = [0.3, 0.7];
    let xs = [-0.8, 0.4, 2.5];
    let model = DictionaryModel::Gmm(gmm_model(
        ws.to_vec(),
        &[vec![mus[0]], vec![mus[1]]],
        &[vec![vars[0]], vec![vars[1]]],
    ));
    let x = Mat::from_fn(3, 1, |i, _| xs[i]);
    for posterior in [Posterior::Standard, Posterior::ThesisLiteral] {
        let p = FisherParams {
            posterior,
            normalise: Normalisation::NONE,
        };
        let fv = p.encode(&model, x.as_ref(), None).unwrap();
        let mut u = [0.0; 2];
        let mut v = [0.0; 2];
        for &xt in &xs {
            let e: Vec<f64> = (0..2)
                .map(|k| {
                    let q = (-0.5 * (xt - mus[k]).powi(2) / vars[k]).exp();
                    match posterior {
                        Posterior::Standard => {
                            ws[k] * q / (2.0 * std::f64::consts::PI * vars[k]).sqrt()
                        }
                        Posterior::ThesisLiteral => q,
                    }
                })
                .collect();
            let s: f64 = e.iter().sum();
            for k in 0..2 {
                let q = e[k] / s;
                let z = (xt - mus[k]) / vars[k].sqrt();
                u[k] += q * z / (3.0 * ws[k].sqrt());
                v[k] += q * (z * z - 1.0) / (3.0 * (2.0 * ws[k]).sqrt());
            }
        }
        let expect = [u[0], u[1], v[0], v[1]];
        for (a, b) in fv.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-12, "{posterior:?}: {fv:?} vs {expect:?}");
        }
    }
}

#[test]
fn super_vector_closed_form_and_sizes() {
    let (t, d) = (200, 4);
    let x = random_mat(t, d, 5);
    let mu = vec![0.1, -0.2, 0.3, 0.0];
    let model = DictionaryModel::Gmm(gmm_model(
        vec![1.0],
        std::slice::from_ref(&mu),
        &[vec![1.0; d]],
    ));
    for (scaling, factor) in [(SvScaling::Mean, 1.0), (SvScaling::ThesisSum, t as f64)] {
        let p = SuperVectorParams {
            s: 2.5,
            scaling,
            normalise: Normalisation::NONE,
            ..Default::default()
        };
        let sv = p.encode(&model, x.as_ref(), None).unwrap();
        assert_eq!(sv.len(), d + 1);
        assert!((sv[0] - 2.5).abs() < 1e-12); // s √p with p = 1
        for j in 0..d {
            let mean: f64 = (0..t).map(|i| x[(i, j)]).sum::<f64>() / t as f64;
            assert!((sv[1 + j] - factor * (mean - mu[j])).abs() < 1e-9);
        }
    }
    // Sizes 2KD and K(D+1) on a fitted model, and PN + L2 gives unit norm.
    let data = random_mat(2000, 6, 9);
    let g = DictionaryParams::Gmm(GmmParams {
        components: 4,
        ..Default::default()
    })
    .fit(data.as_ref(), None, 1)
    .unwrap();
    let shape = random_mat(300, 6, 10);
    let fv = EncodingParams::Fisher(FisherParams::default());
    let sv = EncodingParams::SuperVector(SuperVectorParams::default());
    assert_eq!(fv.output_len(&g).unwrap(), 2 * 4 * 6);
    assert_eq!(sv.output_len(&g).unwrap(), 4 * 7);
    for e in [fv, sv] {
        let z = e.encode(&g, shape.as_ref(), None).unwrap();
        assert_eq!(z.len(), e.output_len(&g).unwrap());
        let n: f64 = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-12, "{n}");
    }
}

#[test]
fn power_and_l2_normalisation() {
    let mut z = vec![4.0, -9.0, 0.0, 0.25];
    Normalisation::default().apply(&mut z);
    let e = [2.0, -3.0, 0.0, 0.5];
    let n = (4.0f64 + 9.0 + 0.25).sqrt();
    for (a, b) in z.iter().zip(e) {
        assert!((a - b / n).abs() < 1e-15);
    }
    let mut zero = vec![0.0; 3];
    Normalisation::default().apply(&mut zero);
    assert_eq!(zero, vec![0.0; 3]);
}

fn codebook_1d(centres: &[f64]) -> DictionaryModel {
    DictionaryModel::KMeans(kmeans::KMeansModel {
        centres: Mat::from_fn(centres.len(), 1, |i, _| centres[i]),
        radii: vec![0.5; centres.len()],
        masses: vec![1.0; centres.len()],
        info: kmeans::KMeansInfo {
            iterations: 0,
            converged: true,
            inertia: vec![],
            reseeded: 0,
        },
    })
}

#[test]
fn vq_histogram_hand_case() {
    let cb = codebook_1d(&[0.0, 10.0]);
    let x = Mat::from_fn(3, 1, |i, _| [1.0, 2.0, 9.0][i]);
    let h = VqParams::default().encode(&cb, x.as_ref(), None).unwrap();
    assert!((h[0] - 2.0 / 3.0).abs() < 1e-15 && (h[1] - 1.0 / 3.0).abs() < 1e-15);
    let h = VqParams::default()
        .encode(&cb, x.as_ref(), Some(&[0.5, 1.5, 3.0]))
        .unwrap();
    assert_eq!(h, vec![2.0, 3.0]); // sums to the total weight
}

#[test]
fn bof_hand_case() {
    let cb = codebook_1d(&[0.0, 2.0]);
    let p = BofParams {
        sigma: Some(1.0),
        ..Default::default()
    };
    // x = 1 is equidistant: θ = (½, ½); weight 2 → Γ = (1, 1).
    let x = Mat::from_fn(1, 1, |_, _| 1.0);
    let h = p.encode(&cb, x.as_ref(), Some(&[2.0])).unwrap();
    assert!((h[0] - 1.0).abs() < 1e-15 && (h[1] - 1.0).abs() < 1e-15);
    // x = 0: θ ∝ (1, e^{-2}); plus x = 1 with weight 2 (area-weighted integral).
    let x = Mat::from_fn(2, 1, |i, _| [0.0, 1.0][i]);
    let h = p.encode(&cb, x.as_ref(), Some(&[1.0, 2.0])).unwrap();
    let e = (-2.0f64).exp();
    assert!((h[0] - (1.0 / (1.0 + e) + 1.0)).abs() < 1e-14);
    assert!((h[1] - (e / (1.0 + e) + 1.0)).abs() < 1e-14);
    // Default σ = 2 × median radius = 1.0 here.
    assert_eq!(BofParams::default().sigma_for(&cb), 1.0);
}

#[test]
fn llc_hand_case() {
    // Codewords 0, 2, 10 in 1-D; x = 1 with M = 2 → B = {0, 2}. The regularised system
    // (C + β tr C I) c = 1, C = [[1, -1], [-1, 1]] is symmetric in the two codewords, so
    // c = (½, ½); reconstruction B c = 1 = x.
    let cb = codebook_1d(&[0.0, 2.0, 10.0]);
    let p = LlcParams {
        neighbours: 2,
        normalise: Normalisation::NONE,
        ..Default::default()
    };
    let x = Mat::from_fn(1, 1, |_, _| 1.0);
    let c = p.encode(&cb, x.as_ref(), None).unwrap();
    assert!(
        (c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && c[2] == 0.0,
        "{c:?}"
    );
    // x = 0.5 → c ≈ (0.75, 0.25) (exact for β → 0); max pooling with x = 1 gives (0.75, 0.5).
    let x = Mat::from_fn(2, 1, |i, _| [0.5, 1.0][i]);
    let c = p.encode(&cb, x.as_ref(), None).unwrap();
    assert!(
        (c[0] - 0.75).abs() < 1e-3 && (c[1] - 0.5).abs() < 1e-12,
        "{c:?}"
    );
}

#[test]
fn encodings_reject_bad_input() {
    let cb = codebook_1d(&[0.0, 2.0]);
    let two_cols = Mat::<f64>::zeros(3, 2);
    assert!(
        VqParams::default()
            .encode(&cb, two_cols.as_ref(), None)
            .is_err()
    );
    assert!(
        FisherParams::default()
            .encode(&cb, Mat::<f64>::zeros(3, 1).as_ref(), None)
            .is_err()
    );
    let nan = Mat::from_fn(2, 1, |i, _| if i == 1 { f64::NAN } else { 0.0 });
    assert_eq!(
        VqParams::default().encode(&cb, nan.as_ref(), None),
        Err(shapeprint::encoding::EncodingError::NonFinite { row: 1, col: 0 })
    );
}

/// Two well-separated clusters of 15 signatures each in 5-D.
fn two_clusters() -> Mat<f64> {
    let mut rng = Rng::seed_from(77);
    Mat::from_fn(30, 5, |i, _| if i < 15 { 0.0 } else { 20.0 } + rng.normal())
}

fn within_cluster_first(d: &Mat<f64>) {
    for q in 0..30 {
        let mut order: Vec<usize> = (0..30).collect();
        order.sort_by(|&a, &b| d[(q, a)].total_cmp(&d[(q, b)]));
        let same = |j: usize| (j < 15) == (q < 15);
        assert!(order[..15].iter().all(|&j| same(j)), "query {q}: {order:?}");
    }
}

#[test]
fn mr_and_emr_rank_within_cluster_first() {
    let x = two_clusters();
    let mr = MrParams {
        neighbours: 5,
        ..Default::default()
    }
    .dissimilarities(x.as_ref())
    .unwrap();
    within_cluster_first(&mr);
    // s = 3 nearest anchors, not the default 5: k-means may split the 6 anchors 4/2
    // between the clusters, and with s = 5 every point of the 2-anchor cluster then links
    // to 3 anchors of the other one, which the normalised ranking amplifies. An
    // independent NumPy EMR (Xu et al. 2011) gives the same cross-cluster ranking there.
    let e = EmrParams {
        anchors: Some(6),
        neighbours: 3,
        ..Default::default()
    }
    .dissimilarities(x.as_ref())
    .unwrap();
    within_cluster_first(&e);
    for d in [&mr, &e] {
        for i in 0..30 {
            for j in 0..30 {
                assert!((0.0..=1.0).contains(&d[(i, j)]));
            }
        }
    }
}

#[test]
fn emr_with_every_point_an_anchor_is_mr_on_the_anchor_graph() {
    // With d = N anchors, k-means puts one anchor on every signature, Z is the N × N
    // anchor-graph matrix, and EMR must equal Manifold Ranking on the affinity
    // W = Z Zᵀ (the graph EMR defines), computed densely as (I − αS)^{-1}: this checks
    // the Woodbury evaluation against a direct inverse.
    let x = random_mat(40, 3, 13);
    let p = EmrParams {
        anchors: Some(40),
        neighbours: 5,
        ..Default::default()
    };
    let anchors = p.anchors_of(x.as_ref()).unwrap();
    // every point is an anchor
    for i in 0..40 {
        assert!((0..40).any(|a| (0..3).all(|j| anchors[(a, j)] == x[(i, j)])));
    }
    let z = emr::anchor_graph(x.as_ref(), anchors.as_ref(), 5);
    for i in 0..40 {
        let s: f64 = (0..40).map(|a| z[(i, a)]).sum();
        assert!((s - 1.0).abs() < 1e-14);
        assert_eq!((0..40).filter(|&a| z[(i, a)] > 0.0).count(), 4); // s-th gets weight 0
    }
    let f_emr = p.ranking(x.as_ref(), anchors.as_ref()).unwrap();
    let mut w = Mat::<f64>::zeros(40, 40);
    faer::linalg::matmul::matmul(
        w.as_mut(),
        faer::Accum::Replace,
        z.as_ref(),
        z.transpose(),
        1.0,
        faer::Par::Seq,
    );
    let f_mr = manifold_ranking::ranking_from_affinity(w.as_ref(), p.alpha).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..40 {
        for j in 0..40 {
            worst = worst.max((f_emr[(i, j)] - f_mr[(i, j)]).abs() / f_mr[(i, i)]);
        }
    }
    assert!(worst < 1e-9, "max relative difference {worst}");
}

#[test]
fn scores_to_dissimilarities_preserve_each_querys_ranking() {
    let mut rng = Rng::seed_from(1);
    let f = Mat::from_fn(6, 6, |_, _| rng.uniform() + 0.01);
    let d = scores_to_dissimilarities(f.as_ref());
    for i in 0..6 {
        for a in 0..6 {
            for b in 0..6 {
                assert_eq!(f[(i, a)] > f[(i, b)], d[(i, a)] < d[(i, b)]);
            }
        }
    }
}

#[test]
fn pca_recovers_known_principal_axes() {
    // Orthonormal axes in 3-D (a rotation), standard deviations 3, 1, 0.1.
    let (c, s) = (0.6f64, 0.8f64);
    let axes = [
        [c, s, 0.0],
        [-s * 0.6, c * 0.6, 0.8],
        [s * 0.8, -c * 0.8, 0.6],
    ];
    let sd = [3.0, 1.0, 0.1];
    let mut rng = Rng::seed_from(4);
    let n = 4000;
    let coef: Vec<[f64; 3]> = (0..n)
        .map(|_| [rng.normal(), rng.normal(), rng.normal()])
        .collect();
    let x = Mat::from_fn(n, 3, |i, j| {
        5.0 + (0..3).map(|a| sd[a] * coef[i][a] * axes[a][j]).sum::<f64>()
    });
    let p = pca(x.as_ref(), 3).unwrap();
    for a in 0..3 {
        let cos: f64 = (0..3).map(|j| p.components[(a, j)] * axes[a][j]).sum();
        assert!(cos.abs() > 0.999, "axis {a}: cos {cos}");
        assert!(
            (p.variances[a] / (sd[a] * sd[a]) - 1.0).abs() < 0.06,
            "{:?}",
            p.variances
        );
    }
    // d > rank: rank-2 data in 5-D with dims = 50 keeps 2 components and PCA distances
    // equal the Euclidean ones.
    let y = Mat::from_fn(30, 5, |i, j| {
        (i as f64) * [1.0, 2.0, 0.0, 0.0, 1.0][j]
            + ((i * i) % 7) as f64 * [0.0, 1.0, 1.0, 0.0, 0.0][j]
    });
    let q = pca(y.as_ref(), 50).unwrap();
    assert_eq!(q.components.nrows(), 2);
    let dp = PcaParams::default().dissimilarities(y.as_ref()).unwrap();
    let de = EuclideanParams::default()
        .dissimilarities(y.as_ref())
        .unwrap();
    for i in 0..30 {
        for j in 0..30 {
            assert!((dp[(i, j)] - de[(i, j)]).abs() < 1e-9 * (1.0 + de[(i, j)]));
        }
    }
}

#[test]
fn euclidean_hand_case() {
    let x = Mat::from_fn(3, 2, |i, j| [[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]][i][j]);
    let d = EuclideanParams::default()
        .dissimilarities(x.as_ref())
        .unwrap();
    let e = [[0.0, 5.0, 10.0], [5.0, 0.0, 5.0], [10.0, 5.0, 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert!((d[(i, j)] - e[i][j]).abs() < 1e-12);
        }
    }
}

#[test]
fn params_deserialise_validate_and_reject_unknown_keys() {
    let d: DistanceParams = toml::from_str("kind = \"emr\"\nanchors = 50\nseed = 3").unwrap();
    assert_eq!(
        d,
        DistanceParams::Emr(EmrParams {
            anchors: Some(50),
            seed: 3,
            ..Default::default()
        })
    );
    assert!(toml::from_str::<DistanceParams>("kind = \"emr\"\nanchor = 50").is_err());
    let e: EncodingParams =
        toml::from_str("kind = \"super-vector\"\ns = 0.5\nposterior = \"thesis-literal\"").unwrap();
    assert!(matches!(
        e,
        EncodingParams::SuperVector(SuperVectorParams {
            s: 0.5,
            posterior: Posterior::ThesisLiteral,
            ..
        })
    ));
    let g: DictionaryParams = toml::from_str("kind = \"gmm\"").unwrap();
    assert_eq!(g, DictionaryParams::default());
    let bad = DictionaryParams::Gmm(GmmParams {
        tol: -1.0,
        ..Default::default()
    });
    match bad.validate() {
        Err(shapeprint::dictionary::DictionaryError::InvalidParam { field, .. }) => {
            assert_eq!(field, "tol")
        }
        other => panic!("{other:?}"),
    }
    let bad = DistanceParams::Emr(EmrParams {
        alpha: 1.0,
        ..Default::default()
    });
    assert!(matches!(
        bad.validate(),
        Err(shapeprint::distance::DistanceError::InvalidParam { field: "alpha", .. })
    ));
    let t: TrainingParams = toml::from_str("models = [2, 0]").unwrap();
    assert_eq!(t.models, TrainingModels::List(vec![2, 0]));
    let t: TrainingParams = toml::from_str("").unwrap();
    assert_eq!(t.models, TrainingModels::First(29));
}

#[test]
fn training_selection() {
    let models: Vec<Mat<f64>> = (0..4)
        .map(|m| Mat::from_fn(10, 2, |i, j| (100 * m + 10 * i + j) as f64))
        .collect();
    let refs: Vec<_> = models.iter().map(|m| m.as_ref()).collect();
    let p = TrainingParams {
        models: TrainingModels::First(2),
        max_points_per_model: None,
    };
    let (x, w) = select_training(&refs, None, &p, 0).unwrap();
    assert_eq!((x.nrows(), w), (20, None));
    assert_eq!(x[(19, 1)], 191.0);
    let p = TrainingParams {
        models: TrainingModels::List(vec![3, 1]),
        max_points_per_model: Some(4),
    };
    let wts: Vec<Vec<f64>> = (0..4)
        .map(|_| (0..10).map(|i| i as f64 + 1.0).collect())
        .collect();
    let wr: Vec<&[f64]> = wts.iter().map(|v| v.as_slice()).collect();
    let (x, w) = select_training(&refs, Some(&wr), &p, 7).unwrap();
    let (x2, _) = select_training(&refs, Some(&wr), &p, 7).unwrap();
    assert_eq!(x, x2);
    assert_eq!(x.nrows(), 8);
    assert!(
        (0..4).all(|r| x[(r, 0)] >= 300.0) && (4..8).all(|r| (100.0..200.0).contains(&x[(r, 0)]))
    );
    let w = w.unwrap();
    // each model keeps its total weight 55
    assert!((w[..4].iter().sum::<f64>() - 55.0).abs() < 1e-12);
    assert!((w[4..].iter().sum::<f64>() - 55.0).abs() < 1e-12);
    let too_many = TrainingParams {
        models: TrainingModels::First(5),
        max_points_per_model: None,
    };
    assert!(select_training(&refs, None, &too_many, 0).is_err());
}
