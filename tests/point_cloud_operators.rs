//! PCDLaplace and PB-MHT through `shapeprint spectrum` and the experiment's operator
//! stage; point-cloud curvature in the operator stage; robustness of every
//! point-cloud operator on degenerate clouds (issue 6, §2, §3, §6).

use shapeprint::experiment::retrieval::operator::{
    Operator, OperatorKind, OperatorParams, build_on_points,
};
use shapeprint::experiment::stage::Stage;
use shapeprint::geometry::cloud_curvature::cloud_curvatures;
use shapeprint::geometry::knn::KnnError;
use shapeprint::geometry::primitives::icosphere;
use shapeprint::geometry::sampling::{SamplingParams, poisson_disk_sample};
use shapeprint::operator::LaplaceOperator;
use shapeprint::operator::cloud::CloudOperatorError;
use shapeprint::operator::gl::{GlParams, gl};
use shapeprint::operator::mflo::{MfloParams, mflo};
use shapeprint::operator::pbmht::{PbmhtParams, pbmht};
use shapeprint::operator::pcdl::{PcdlParams, pcdl};
use shapeprint::operator::wgl::{WglParams, wgl};
use shapeprint::shape::PointCloud;
use shapeprint::shape::off::write_cloud_off;
use shapeprint::spectrum::dense::smallest_eigenpairs_dense;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_shapeprint");

fn sphere_cloud(n: usize, seed: u64, r: f64) -> Vec<[f64; 3]> {
    let mesh = icosphere(3, 1.0).unwrap();
    let c = poisson_disk_sample(
        &mesh,
        &SamplingParams {
            points: n,
            seed,
            ..SamplingParams::default()
        },
    )
    .unwrap();
    c.points
        .iter()
        .map(|p| {
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            [r * p[0] / l, r * p[1] / l, r * p[2] / l]
        })
        .collect()
}

#[test]
fn spectrum_cli_pcdl_and_pbmht_on_a_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = dir.path().join("cloud.off");
    let pts = sphere_cloud(700, 2, 1.0);
    std::fs::write(&cloud, write_cloud_off(&PointCloud { points: pts })).unwrap();
    for op in ["pcdl", "pbmht"] {
        let vals = dir.path().join(format!("{op}.txt"));
        let out = Command::new(BIN)
            .args([
                "spectrum",
                cloud.to_str().unwrap(),
                "--operator",
                op,
                "--k",
                "9",
            ])
            .arg("--eigenvalues-out")
            .arg(&vals)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{op}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Vec<f64> = std::fs::read_to_string(&vals)
            .unwrap()
            .lines()
            .map(|l| l.parse().unwrap())
            .collect();
        assert_eq!(v.len(), 9);
        let m1 = (v[1] + v[2] + v[3]) / 3.0;
        let m2 = v[4..9].iter().sum::<f64>() / 5.0;
        assert!(v[0].abs() < 1e-6 * m1, "{op}: λ0 = {}", v[0]);
        assert!((m2 / m1 / 3.0 - 1.0).abs() < 0.1, "{op}: ratio {}", m2 / m1);
        for x in &v[1..4] {
            assert!((x / m1 - 1.0).abs() < 0.05, "{op}: l = 1 cluster {v:?}");
        }
    }
}

fn params(toml_text: &str) -> OperatorParams {
    toml::from_str(toml_text).unwrap()
}

#[test]
fn stage_parses_validates_and_keeps_old_canonical_forms() {
    let p = params("kind = \"pcdl\"\npcdl = { neighbours = 12 }\n");
    assert_eq!(p.kind, OperatorKind::Pcdl);
    assert_eq!(p.pcdl.as_ref().unwrap().neighbours, 12);
    assert!(p.pbmht.is_none() && p.mflo.is_none());
    let json = serde_json::to_value(&p).unwrap();
    assert_eq!(json["pcdl"]["neighbours"], 12);
    assert!(json["pcdl"]["t"].is_null());
    let p = params("kind = \"pbmht\"\n");
    assert_eq!(p.pbmht, Some(PbmhtParams::default()));
    // The canonical form of a mesh kind has no new keys (its cache key is unchanged);
    // a point-cloud kind's carries the curvature's orientation (its k₁ changed with the
    // tangency term, so its old cache entries must not be reused).
    let json = serde_json::to_value(params("kind = \"lbo\"\n")).unwrap();
    let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        ["kind", "mass", "max_cotangent", "non_manifold", "unit_area"]
    );
    let json = serde_json::to_value(params("kind = \"mflo\"\n")).unwrap();
    let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        [
            "curvature",
            "kind",
            "mass",
            "max_cotangent",
            "mflo",
            "non_manifold",
            "unit_area"
        ]
    );
    assert_eq!(json["curvature"]["orientation"], "tangency");
    assert_eq!(json["curvature"]["outward"], "flux");
    // The earlier outward rule is not written out: its keys are those of the runs made
    // before the option existed.
    let json = serde_json::to_value(params(
        "kind = \"mflo\"\ncurvature = { outward = \"farthest-point\" }\n",
    ))
    .unwrap();
    assert!(json["curvature"]["outward"].is_null());
    assert_eq!(json["curvature"]["orientation"], "tangency");
    let p = params("kind = \"gl\"\ncurvature = { orientation = \"hoppe\" }\n");
    assert_eq!(
        p.curvature.unwrap().orientation,
        shapeprint::geometry::cloud_curvature::Orientation::Hoppe
    );
    assert!(
        toml::from_str::<OperatorParams>("kind = \"gl\"\ncurvature = { bogus = 1 }\n").is_err()
    );
    // Validation names the key.
    let e = Operator::check(&params("kind = \"pcdl\"\npcdl = { t = -1.0 }\n")).unwrap_err();
    assert_eq!(e.key, "pcdl.t");
    let e = Operator::check(&params("kind = \"pbmht\"\npbmht = { neighbours = 0 }\n")).unwrap_err();
    assert_eq!(e.key, "pbmht.neighbours");
    assert!(Operator::check(&params("kind = \"pbmht\"\npbmht = { t = 0.01 }\n")).is_ok());
    // Unknown option keys are refused.
    assert!(toml::from_str::<OperatorParams>("kind = \"pcdl\"\npcdl = { k = 3 }\n").is_err());
}

#[test]
fn stage_fills_cloud_curvature_for_the_shift() {
    // k1 of a sphere of radius 2 is 1/2 at every point, for every cloud operator.
    let pts = sphere_cloud(1500, 4, 2.0);
    for kind in ["gl", "wgl", "mflo", "pcdl", "pbmht"] {
        let p = params(&format!("kind = \"{kind}\"\n"));
        let v = build_on_points(&pts, &p).unwrap();
        assert_eq!(v.k1.len(), pts.len(), "{kind}");
        for k in &v.k1 {
            assert!((k * 2.0 - 1.0).abs() < 0.04, "{kind}: k1 = {k}");
        }
        // The encoded value round-trips; a value without k1 (written before cloud
        // curvature existed) is refused so the engine recomputes it.
        let bytes = Operator::encode(&v).unwrap();
        let back = Operator::decode(&bytes).unwrap();
        assert_eq!(back.k1, v.k1);
        let mut old = v.clone();
        old.k1.clear();
        assert!(Operator::decode(&Operator::encode(&old).unwrap()).is_err());
    }
    // The descriptor's curvature shift then runs on the cloud.
    use shapeprint::descriptor::{DescriptorKind, DescriptorParams, HksParams};
    let p = params("kind = \"mflo\"\n");
    let v = build_on_points(&pts, &p).unwrap();
    let s = smallest_eigenpairs_dense(&v.operator.stiffness, &v.operator.mass, 20).unwrap();
    let d = DescriptorParams::new(DescriptorKind::Hks(HksParams::default()));
    assert!(d.shift.enabled, "the shift is on by default");
    let out = d.compute(&s, Some(&v.k1), &v.operator.mass).unwrap();
    let mut plain = d.clone();
    plain.shift.enabled = false;
    let base = plain.compute(&s, Some(&v.k1), &v.operator.mass).unwrap();
    // On a sphere k1 is constant, so the shift adds one constant to every entry.
    let delta = out[(0, 0)] - base[(0, 0)];
    assert!(delta.abs() > 0.0);
    for i in (0..pts.len()).step_by(97) {
        for c in 0..out.ncols() {
            assert!((out[(i, c)] - base[(i, c)] - delta).abs() < 0.05 * delta.abs().max(1e-3));
        }
    }
}

type Build = fn(&[[f64; 3]]) -> Result<LaplaceOperator, CloudOperatorError>;

fn all_operators() -> Vec<(&'static str, Build)> {
    vec![
        ("GL", |p| gl(p, &GlParams::default())),
        ("WGL", |p| wgl(p, &WglParams::default())),
        ("MFLO", |p| mflo(p, &MfloParams::default())),
        ("PCDL", |p| pcdl(p, &PcdlParams::default())),
        ("PBMHT", |p| pbmht(p, &PbmhtParams::default())),
    ]
}

#[test]
fn robustness_duplicates_nan_and_too_few_points() {
    let base = sphere_cloud(200, 9, 1.0);
    for (name, build) in all_operators() {
        let mut dup = base.clone();
        dup[150] = dup[40];
        match build(&dup) {
            Err(CloudOperatorError::Knn(KnnError::DuplicatePoint {
                first: 40,
                second: 150,
            })) => {}
            other => panic!("{name}: duplicate: {other:?}"),
        }
        let mut nan = base.clone();
        nan[17][2] = f64::NAN;
        match build(&nan) {
            Err(CloudOperatorError::Knn(KnnError::NonFinite {
                index: 17, axis: 2, ..
            })) => {}
            other => panic!("{name}: NaN: {other:?}"),
        }
        match build(&base[..10]) {
            Err(CloudOperatorError::Knn(KnnError::TooFewPoints { n: 10, k: 15 })) => {}
            other => panic!("{name}: too few: {other:?}"),
        }
        // The messages name the points.
        let msg = build(&dup).unwrap_err().to_string();
        assert!(msg.contains("40") && msg.contains("150"), "{msg}");
    }
    // Curvature gives the same typed errors.
    let mut nan = base.clone();
    nan[3][0] = f64::INFINITY;
    assert!(matches!(
        cloud_curvatures(&nan, 15),
        Err(KnnError::NonFinite { index: 3, .. })
    ));
}

#[test]
fn robustness_collinear_neighbourhoods() {
    // A planar patch plus a straight "whisker" of 20 points: the whisker's points
    // have collinear neighbourhoods. The graph operators (no tangent plane) still
    // give a finite spectrum; PCDL / PB-MHT name the first collinear point.
    let mut pts = Vec::new();
    for a in 0..15 {
        for b in 0..15 {
            pts.push([a as f64 * 0.1 + 0.013 * b as f64, b as f64 * 0.1, 0.0]);
        }
    }
    let first_whisker = pts.len();
    for i in 1..=20 {
        pts.push([-5.0 - i as f64 * 0.1, 0.0, 0.0]);
    }
    for (name, build) in all_operators() {
        match build(&pts) {
            Ok(op) => {
                assert!(matches!(name, "GL" | "WGL" | "MFLO"), "{name}");
                let s = smallest_eigenpairs_dense(&op.stiffness, &op.mass, 10).unwrap();
                assert!(s.values.iter().all(|v| v.is_finite()), "{name}");
                assert!(
                    s.vectors
                        .col_iter()
                        .all(|c| c.iter().all(|x| x.is_finite()))
                );
            }
            Err(CloudOperatorError::DegenerateNeighbourhood { index, .. }) => {
                assert!(matches!(name, "PCDL" | "PBMHT"), "{name}");
                assert!(index >= first_whisker, "{name}: point {index}");
            }
            Err(e) => panic!("{name}: {e}"),
        }
    }
    // Curvature: the whisker points are listed as degenerate, curvature 0, no NaN.
    let c = cloud_curvatures(&pts, 15).unwrap();
    assert!(c.degenerate.iter().all(|&i| i >= first_whisker));
    assert!(c.degenerate.len() >= 10, "{:?}", c.degenerate);
    assert!(c.k1.iter().chain(&c.k2).all(|k| k.is_finite()));
}
