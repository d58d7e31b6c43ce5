//! Every solve returns, whatever the scale of its finite input: random matrices whose
//! entries are zero or of magnitude 1e-300 to 1e300 (either sign), of the quarter car's
//! order 6 with one input (the fixed-size instantiations) and of orders 1 to 4, go through
//! `care` and `care_lyap` on both instantiations, `lyap` on each kernel and `lyap_transient`. Each solve runs on its own
//! thread and must return within 10 s, without a panic, with an `Ok` free of NaN and
//! infinity (solution, gain, eigenvalues; the residual is infinite only when its norms
//! overflowed, and the status then says `Inaccurate`).

use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use nalgebra::DMatrix;
use proptest::prelude::*;
use ridelab_solver::{
    care, care_lyap, lyap, lyap_transient, CareSettings, Kernel, LyapSettings, Status,
};

/// Runs `f` on its own thread; `Err` if it does not return within 10 s or panics.
fn bounded<T: Send + 'static>(
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(v) => Ok(v),
        Err(RecvTimeoutError::Timeout) => Err(format!("{what} did not return within 10 s")),
        Err(RecvTimeoutError::Disconnected) => Err(format!("{what} panicked")),
    }
}

fn finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

/// A report's residual is a number; infinite (its norms overflowed) only for an
/// `Inaccurate` result.
fn honest(residual: f64, status: Status) -> bool {
    residual.is_finite() || (residual == f64::INFINITY && status == Status::Inaccurate)
}

/// An entry: zero (a third of the time, so that structure appears), or `+-10^e` with `e`
/// uniform in [-300, 300], or one of order one.
fn entry() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => Just(0.0),
        3 => (-300.0..300.0f64, any::<bool>())
            .prop_map(|(e, negative)| if negative { -(10f64.powf(e)) } else { 10f64.powf(e) }),
        3 => -2.0..2.0f64,
    ]
}

fn matrix(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(entry(), rows * cols)
        .prop_map(move |v| DMatrix::from_row_slice(rows, cols, &v))
}

/// `(A, B, C, r, N, D)` of order `n`: the weight `Q = C'C` and the noise `W = D D'` are
/// symmetric positive semi-definite by construction (or overflow, which the solvers refuse).
type Problem = (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    f64,
    DMatrix<f64>,
    DMatrix<f64>,
);

fn problem() -> impl Strategy<Value = Problem> {
    prop_oneof![3 => Just(6usize), 1 => 1usize..=4].prop_flat_map(|n| {
        (
            matrix(n, n),
            matrix(n, 1),
            matrix(n, n),
            (-300.0..300.0f64).prop_map(|e| 10f64.powf(e)),
            matrix(n, 1),
            matrix(n, n),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn every_solve_returns_and_an_ok_is_finite(problem in problem()) {
        let (a, b, c, r, n, d) = problem;
        let q = c.transpose() * &c;
        let w = &d * d.transpose();
        let r = DMatrix::from_element(1, 1, r);
        let tag = format!("A = {a}, B = {b}, Q = {q}, r = {r}, N = {n}, W = {w}");

        for kernel in [Kernel::Auto, Kernel::Dynamic] {
        let settings = CareSettings { kernel, ..CareSettings::default() };
        let (a1, b1, q1, r1, n1, s1) =
            (a.clone(), b.clone(), q.clone(), r.clone(), n.clone(), settings.clone());
        let res = bounded("care", move || care(&a1, &b1, &q1, &r1, Some(&n1), &s1))
            .map_err(TestCaseError::fail)?;
        if let Ok(sol) = &res {
            prop_assert!(finite(sol.x.iter().chain(sol.k.iter())), "care: {tag}");
            prop_assert!(honest(sol.report.residual, sol.report.status), "care: {tag}");
            prop_assert!(
                sol.closed_loop_eigenvalues.iter().all(|l| l.re.is_finite() && l.im.is_finite()),
                "care: {tag}"
            );
        }

        let (a1, b1, q1, r1, n1, w1) =
            (a.clone(), b.clone(), q.clone(), r.clone(), n.clone(), w.clone());
        let res = bounded("care_lyap", move || {
            care_lyap(&a1, &b1, &q1, &r1, Some(&n1), &w1, &settings)
        })
        .map_err(TestCaseError::fail)?;
        if let Ok((sol, cov)) = &res {
            prop_assert!(finite(sol.x.iter().chain(sol.k.iter())), "care_lyap: {tag}");
            prop_assert!(honest(sol.report.residual, sol.report.status), "{tag}");
            prop_assert!(finite(cov.p.iter()), "care_lyap: {tag}");
            prop_assert!(honest(cov.report.residual, cov.report.status), "{tag}");
        }
        }

        for kernel in [Kernel::Auto, Kernel::Dynamic, Kernel::Direct] {
            let (a1, w1) = (a.clone(), w.clone());
            let res = bounded("lyap", move || {
                lyap(&a1, &w1, &LyapSettings { kernel, ..LyapSettings::default() })
            })
            .map_err(TestCaseError::fail)?;
            if let Ok(sol) = &res {
                prop_assert!(finite(sol.p.iter()), "lyap {kernel:?}: {tag}");
                prop_assert!(honest(sol.report.residual, sol.report.status), "lyap: {tag}");
                prop_assert!(
                    sol.eigenvalues.iter().all(|l| l.re.is_finite() && l.im.is_finite()),
                    "lyap {kernel:?}: {tag}"
                );
            }
        }

        let (a1, w1) = (a.clone(), w.clone());
        let zero = DMatrix::zeros(a.nrows(), a.nrows());
        let res = bounded("lyap_transient", move || {
            lyap_transient(&a1, &w1, &zero, &[0.0, 1e-3, 1.0, 1e3])
        })
        .map_err(TestCaseError::fail)?;
        if let Ok(ps) = &res {
            prop_assert!(ps.iter().all(|p| finite(p.iter())), "lyap_transient: {tag}");
        }
    }
}

// Cases the property test found, each kept by name.

#[test]
fn a_matrix_whose_squares_overflow_has_finite_eigenvalues() {
    // A = [[0, 1], [c, 0]] with c = 2e242, B = 0: nalgebra's Hessenberg reflector squared
    // c, and care returned Ok with NaN closed-loop eigenvalues (NaN >= 0 is false:
    // "stable"). The solver's own Schur form does not square entries: the eigenvalues are
    // +-sqrt(c), and the unstable one is not stabilizable (B = 0).
    let c = 1.999_143_872_529_865_7e242_f64;
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, c, 0.0]);
    let res = care(
        &a,
        &DMatrix::zeros(2, 1),
        &DMatrix::zeros(2, 2),
        &DMatrix::identity(1, 1),
        None,
        &CareSettings::default(),
    );
    let root = c.sqrt();
    assert!(
        matches!(
            res,
            Err(ridelab_solver::SolverError::NoStabilizingSolution {
                cause: ridelab_solver::NoStabilizingCause::Unstabilizable { re, im }
            }) if (re - root).abs() <= 1e-14 * root && im == 0.0
        ),
        "{res:?}"
    );
}

#[test]
fn a_residual_whose_norms_overflow_is_infinite_not_nan() {
    // A scalar problem with R = 1e-179: X G X overflows in the residual and its scale.
    let one = |v: f64| DMatrix::from_element(1, 1, v);
    let c = 0.006_244_251_248_197_717_f64;
    let res = care(
        &one(1.771_904_049_842_194_7),
        &one(-1.017_606_091_558_513_2),
        &one(c * c),
        &one(9.745_809_299_874_738e-180),
        Some(&one(0.0)),
        &CareSettings::default(),
    );
    let sol = res.expect("a stabilizing solution");
    assert_eq!(sol.report.residual, f64::INFINITY);
    assert_eq!(sol.report.status, Status::Inaccurate);
    assert!(finite(sol.x.iter().chain(sol.k.iter())));
}

#[test]
fn eigenvalues_of_a_block_whose_discriminant_overflows_are_finite() {
    // The closed loop of this problem has a 2x2 block with entries near 1e188: its
    // discriminant overflowed (inf - inf) and the eigenvalues' imaginary parts were NaN.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 9.240_737_273_590_101e267, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 2.908_281_105_430_759_3e155]);
    let mut q = DMatrix::zeros(2, 2);
    q[(0, 0)] = 5.818_793_403_246_345e28_f64.powi(2);
    let r = DMatrix::from_element(1, 1, 1.235_420_095_498_985_5e148);
    let sol = care(&a, &b, &q, &r, None, &CareSettings::default()).expect("a stabilizing solution");
    assert!(
        sol.closed_loop_eigenvalues
            .iter()
            .all(|l| l.re.is_finite() && l.im.is_finite() && l.re < 0.0),
        "{:?}",
        sol.closed_loop_eigenvalues
    );
}
