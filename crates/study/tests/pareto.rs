//! Pareto fronts against the O(N^2) definition, with ties and duplicates forced by drawing
//! objectives from a few integers.

use proptest::prelude::*;
use ridelab_study::pareto::{front, front_brute_force};

fn small() -> impl Strategy<Value = f64> {
    prop_oneof![(0..6i32).prop_map(f64::from), -1e3..1e3f64]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn two_objectives(points in prop::collection::vec(prop::array::uniform2(small()), 0..60)) {
        prop_assert_eq!(front(&points), front_brute_force(&points));
    }

    #[test]
    fn three_objectives(points in prop::collection::vec(prop::array::uniform3(small()), 0..60)) {
        prop_assert_eq!(front(&points), front_brute_force(&points));
    }

    #[test]
    fn three_objectives_with_nan(points in prop::collection::vec(
        (small(), prop_oneof![Just(f64::NAN), small()], small()).prop_map(|(a, b, c)| [a, b, c]), 0..30)) {
        prop_assert_eq!(front(&points), front_brute_force(&points));
    }
}

#[test]
fn all_duplicates_are_all_on_the_front() {
    let p = vec![[1.0, 2.0, 3.0]; 5];
    assert_eq!(front(&p), vec![0, 1, 2, 3, 4]);
    let q = vec![[1.0, 2.0]; 4];
    assert_eq!(front(&q), vec![0, 1, 2, 3]);
}

#[test]
fn a_straight_trade_off_is_all_front() {
    let p: Vec<[f64; 2]> = (0..1000).map(|i| [i as f64, 1000.0 - i as f64]).collect();
    assert_eq!(front(&p).len(), 1000);
    let q: Vec<[f64; 3]> = (0..1000)
        .map(|i| [i as f64, 1000.0 - i as f64, (i % 7) as f64])
        .collect();
    assert_eq!(front(&q), front_brute_force(&q));
}

#[test]
fn negative_zero_equals_zero() {
    // -0.0 and 0.0 are equal objectives: neither dominates the other.
    let p = [[0.0, 1.0], [-0.0, 1.0]];
    assert_eq!(front_brute_force(&p), vec![0, 1]);
    assert_eq!(front(&p), vec![0, 1]);
}
