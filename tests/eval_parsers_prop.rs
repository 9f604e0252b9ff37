//! Property tests of the `.cla`, pose and matrix parsers: random bytes and mutated
//! valid files give `Ok` or `Err`, never a panic, and never an allocation driven by a
//! header count (huge counts are tried explicitly).
//!
//! CI runs the default number of cases; a longer run:
//! `PROPTEST_CASES=20000 cargo test --test eval_parsers_prop`.

#[path = "common/mutate.rs"]
mod mutate;

use mutate::mutate;
use proptest::prelude::*;
use shapeprint::eval::matrix::{
    Dissimilarity, Format, parse_matrix, to_binary_f32, to_npy_f32, to_npy_f64, to_text,
};
use shapeprint::shape::classes::{Order, parse_cla};
use shapeprint::shape::poses::{parse_pose_labels, parse_pose_names};
use std::path::Path;

const CLA: &str = "PSB 1\n3 7\n\ncat 0 3\n4\n0\n2\n\ndog 0 2\n1\n3\n\n-1 0 2\n5\n6\n";

fn valid_matrix() -> Dissimilarity {
    let n = 5;
    Dissimilarity::new(n, (0..n * n).map(|k| ((k * 7) % 11) as f64 * 0.5).collect()).unwrap()
}

fn check_cla(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(f) = parse_cla(&text, Path::new("x.cla")) {
        for order in [None, Some(Order::Cla), Some(Order::Id)] {
            if let Ok(a) = f.assign(order, "x.cla") {
                assert_eq!(a.len(), f.n_models);
                assert!(a.row_class.iter().all(|&c| c < a.class_names.len()));
            }
        }
    }
}

fn check_matrix(bytes: &[u8], n: usize) {
    for f in [Format::Auto, Format::Text, Format::Binary, Format::Npy] {
        if let Ok(m) = parse_matrix(bytes, Path::new("m"), f, n) {
            assert_eq!(m.n, n);
            assert_eq!(m.values.len(), n * n);
            assert!(m.values.iter().all(|v| v.is_finite()));
        }
    }
}

proptest! {
    #[test]
    fn cla_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        check_cla(&bytes);
    }

    #[test]
    fn cla_mutated(edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..8)) {
        check_cla(&mutate(CLA.as_bytes().to_vec(), &edits));
    }

    #[test]
    fn cla_huge_counts(a in 1u64..u64::MAX, b in 1u64..u64::MAX, c in 1u64..u64::MAX) {
        // Header and class counts up to 2^64 with almost no ids: must fail fast.
        let text = format!("PSB 1\n{a} {b}\nx 0 {c}\n1\n2\n");
        prop_assert!(parse_cla(&text, Path::new("h.cla")).is_err() || (a == 1 && b == 2 && c == 2));
    }

    #[test]
    fn poses_random(bytes in proptest::collection::vec(any::<u8>(), 0..200), n in 0usize..10) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(p) = parse_pose_labels(&text, Path::new("p"), n) {
            prop_assert_eq!(p.len(), n);
        }
        let re = regex::Regex::new(r"_(\w+)\.off$").unwrap();
        if let Ok(p) = parse_pose_names(&text, Path::new("p"), &re, n) {
            prop_assert_eq!(p.len(), n);
        }
    }

    #[test]
    fn matrix_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400), n in 0usize..12) {
        check_matrix(&bytes, n);
        check_matrix(&bytes, usize::MAX / 3);
    }

    #[test]
    fn matrix_mutated(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..6),
        which in 0usize..4,
    ) {
        let m = valid_matrix();
        let base = match which {
            0 => to_text(&m).into_bytes(),
            1 => to_binary_f32(&m),
            2 => to_npy_f32(&m),
            _ => to_npy_f64(&m),
        };
        check_matrix(&mutate(base, &edits), 5);
    }

    #[test]
    fn npy_huge_shape(r in any::<u64>(), c in any::<u64>(), fortran in any::<bool>()) {
        let h = format!(
            "{{'descr': '<f8', 'fortran_order': {}, 'shape': ({r}, {c}), }}\n",
            if fortran { "True" } else { "False" }
        );
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(&[0u8; 64]);
        // 64 data bytes hold 8 float64 values: anything claiming more is an error.
        let res = parse_matrix(&b, Path::new("h.npy"), Format::Npy, 2);
        if (r as u128) * (c as u128) != 8 {
            prop_assert!(res.is_err());
        }
    }
}
