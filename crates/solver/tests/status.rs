//! How a solve ended: `Converged` within the residual tolerance, `MaxIterations` when an
//! iteration limit ended it above that tolerance (provoked by tiny limits), on both
//! instantiations of the kernels.

use nalgebra::DMatrix;
use ridelab_solver::{care, care_lyap, CareSettings, Kernel, Status};

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

/// A damped oscillator with a stable road-like state driven by nothing else: 3 states (the
/// dynamic instantiation) and the same padded to 6 states (the fixed-size one).
fn problem(states: usize) -> [DMatrix<f64>; 6] {
    let mut a = DMatrix::<f64>::zeros(states, states);
    a[(0, 1)] = 1.0;
    a[(1, 0)] = -4.0;
    a[(1, 1)] = -0.4;
    a[(1, 2)] = 2.0;
    for i in 2..states {
        a[(i, i)] = -(i as f64);
    }
    let mut b = DMatrix::<f64>::zeros(states, 1);
    b[(1, 0)] = 1.0;
    let q = DMatrix::<f64>::identity(states, states);
    let r = m(1, 1, &[0.1]);
    let n = DMatrix::<f64>::zeros(states, 1);
    let mut w = DMatrix::<f64>::zeros(states, states);
    w[(2, 2)] = 1.0;
    [a, b, q, r, n, w]
}

#[test]
fn an_iteration_limit_that_ends_a_solve_is_max_iterations() {
    for states in [3, 6] {
        for kernel in [Kernel::Auto, Kernel::Dynamic] {
            let [a, b, q, r, n, w] = problem(states);
            let exact = care(&a, &b, &q, &r, Some(&n), &CareSettings::default()).expect("solves");
            assert_eq!(exact.report.status, Status::Converged);
            // One Newton step from a guess 1% off leaves a residual far above 1e-10.
            let guess = &exact.x * 1.01;
            let one_step = CareSettings {
                newton_max_iterations: 1,
                warm_start: Some(guess.clone()),
                kernel,
                ..CareSettings::default()
            };
            let sol = care(&a, &b, &q, &r, Some(&n), &one_step).expect("solves");
            assert_eq!(
                sol.report.status,
                Status::MaxIterations,
                "{states} states, {kernel:?}"
            );
            assert!(sol.report.residual > one_step.residual_tolerance);
            assert_eq!(sol.report.newton_iterations, 1);
            assert_eq!(sol.report.sign_iterations, 0);
            // No step at all: the guess itself, ended by the limit.
            let none = CareSettings {
                newton_max_iterations: 0,
                ..one_step.clone()
            };
            let sol = care(&a, &b, &q, &r, Some(&n), &none).expect("solves");
            assert_eq!(sol.report.status, Status::MaxIterations);
            assert_eq!(sol.report.newton_iterations, 0);
            assert_eq!(sol.x, guess);
            // The status travels with the combined solve.
            let (sol, cov) = care_lyap(&a, &b, &q, &r, Some(&n), &w, &one_step).expect("solves");
            assert_eq!(sol.report.status, Status::MaxIterations);
            assert_eq!(cov.report.status, Status::Converged);
            // The limit met with room to spare is not a limit that ended the solve.
            let enough = CareSettings {
                newton_max_iterations: 50,
                ..one_step
            };
            let sol = care(&a, &b, &q, &r, Some(&n), &enough).expect("solves");
            assert_eq!(sol.report.status, Status::Converged);
            assert!(sol.report.newton_iterations < 50);
        }
    }
}
