//! The real Schur form against its definition, and its two instantiations against each
//! other.

use nalgebra::{Const, DMatrix, Dyn};

use super::*;
use crate::kernel::{load, store};

#[path = "../../../tests/common/mod.rs"]
mod common;

/// The backward error `||U T U' - A|| / ||A||` and `||U'U - I||`, after checking that
/// `T` is quasi-triangular without adjacent 2x2 blocks.
fn errors<D: Dim>(a: &Square<D>) -> (f64, f64)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let s = Schur::new(a).expect("converges");
    let (u, t) = (store(&s.u), store(&s.t));
    let n = a.nrows();
    for c in 0..n {
        for r in (c + 2)..n {
            assert_eq!(t[(r, c)], 0.0);
        }
    }
    for c in 0..n.saturating_sub(2) {
        assert!(
            t[(c + 1, c)] == 0.0 || t[(c + 2, c + 1)] == 0.0,
            "no adjacent 2x2 blocks"
        );
    }
    let a = store(a);
    let back = (&u * &t * u.transpose() - &a).norm() / a.norm().max(f64::MIN_POSITIVE);
    let orthogonality = (u.transpose() * &u - DMatrix::identity(n, n)).norm();
    (back, orthogonality)
}

fn check(a: &DMatrix<f64>) {
    let (back, orthogonality) = errors::<Dyn>(a);
    let n = a.nrows() as f64;
    assert!(
        back <= 1e-13 * n && orthogonality <= 1e-13 * n,
        "{back:e} {orthogonality:e}"
    );
}

#[test]
fn cyclic_permutation_needs_exceptional_shifts() {
    // The standard shifts do nothing on a cyclic shift; exceptional shifts break it.
    let n = 6;
    let a = DMatrix::from_fn(n, n, |r, c| if r == (c + 1) % n { 1.0 } else { 0.0 });
    check(&a);
}

#[test]
fn defective_triple_eigenvalue() {
    // A Jordan block of order three inside a larger matrix (as in CAREX #6) stalls the
    // local deflation test.
    let n = 7;
    let j = DMatrix::from_fn(n, n, |r, c| {
        if r == c {
            if r < 3 {
                -20.0
            } else {
                -(r as f64)
            }
        } else if c == r + 1 {
            1.0
        } else {
            0.0
        }
    });
    let m = DMatrix::from_fn(n, n, |r, c| {
        1.0 / (1.0 + r as f64 + c as f64) + if r == c { 1.0 } else { 0.0 }
    });
    let a = &m * j * m.try_inverse().expect("invertible");
    check(&a);
}

#[test]
fn random_matrices() {
    let mut rng = common::TestRng::new(12345);
    for n in [2, 3, 5, 8, 13, 30, 64] {
        check(&(rng.matrix(n, n) * 0.5));
    }
}

/// At order 6 the fixed-size instantiation and the dynamic one are backward stable and
/// give the same decomposition, bit for bit; with and without states driven by
/// nothing else (the permutation's case).
#[test]
fn fixed_and_dynamic_instantiations_agree() {
    let mut rng = common::TestRng::new(7);
    for case in 0..200 {
        let mut a = rng.matrix(6, 6) * 0.5;
        if case % 2 == 1 {
            for c in 0..5 {
                a[(5, c)] = 0.0;
            }
        }
        let fixed = Schur::new(&load::<Const<6>, Const<6>>(&a)).expect("converges");
        let dynamic = Schur::new(&a).expect("converges");
        assert_eq!(store(&fixed.u), dynamic.u, "case {case}");
        assert_eq!(store(&fixed.t), dynamic.t, "case {case}");
        assert_eq!(fixed.sweeps, dynamic.sweeps);
        let (back, orthogonality) = errors(&load::<Const<6>, Const<6>>(&a));
        assert!(
            back < 1e-14 && orthogonality < 1e-14,
            "case {case}: {back:e} {orthogonality:e}"
        );
    }
}
