//! The kernels' fixed-size instantiation (`Const<6>`, chosen by `Kernel::Auto` at the quarter
//! car's order) against their dynamic-size one (`Kernel::Dynamic`) on random quarter cars:
//! the same code, so the same numbers to the last bit, and both accurate (residuals, the
//! solutions within the bounds their residuals give); the direct (Kronecker) Lyapunov kernel,
//! a different algorithm, against them; and the shared-Schur `care_lyap` against `care`
//! followed by `lyap`.

use nalgebra::DMatrix;
use proptest::prelude::*;

mod common;

use common::TestRng;
use ridelab_solver::{
    care, care_lyap, care_lyap_from, care_lyap_in, lyap, lyap_in, CareSettings, Kernel,
    LyapSettings, Status, Workspace,
};

/// `settings` on another kernel.
fn with_kernel(settings: &LyapSettings, kernel: Kernel) -> LyapSettings {
    LyapSettings {
        kernel,
        ..settings.clone()
    }
}

/// The quarter car of docs/model.md sections 5 and 6 for the given parameters:
/// `[F, G, A, B, N, D Q_w D']`.
#[allow(clippy::too_many_arguments)]
fn quarter_car(
    bm: f64,
    m: f64,
    k: f64,
    c: f64,
    kt: f64,
    alpha: f64,
    c_h: f64,
    k_h: f64,
    av: f64,
    rho: [f64; 4],
) -> [DMatrix<f64>; 6] {
    let (ak, hk) = (alpha * k, (1.0 - alpha) * k);
    #[rustfmt::skip]
    let f = DMatrix::from_row_slice(6, 6, &[
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        -ak / bm, -c / bm, ak / bm, c / bm, -hk / bm, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        ak / m, c / m, -(ak + kt) / m, -c / m, hk / m, kt / m,
        0.0, -c_h, 0.0, c_h, -k_h, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, -av,
    ]);
    let g = DMatrix::from_column_slice(6, 1, &[0.0, 1.0 / bm, 0.0, -1.0 / m, 0.0, 0.0]);
    let fr = f.row(1).transpose();
    let eq = DMatrix::from_column_slice(6, 1, &[1.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
    let et = DMatrix::from_column_slice(6, 1, &[0.0, 0.0, 1.0, 0.0, 0.0, -1.0]);
    let a = &fr * fr.transpose() * rho[0]
        + &eq * eq.transpose() * rho[1]
        + &et * et.transpose() * rho[2];
    let n = DMatrix::from_column_slice(6, 1, (&fr * (rho[0] / bm)).as_slice());
    let b = DMatrix::from_element(1, 1, rho[0] / (bm * bm) + rho[3]);
    let mut w = DMatrix::zeros(6, 6);
    w[(5, 5)] = 2.0 * 9e-6 * av;
    [f, g, a, b, n, w]
}

/// The tolerance of an agreement: 1e-12 relative, or 64 eps times the condition estimate
/// `||A||_F / (2 min |Re lambda|)` of the Lyapunov operator of `a` when that is larger
/// (two backward-stable solutions differ by their forward errors, no less).
fn tolerance(a: &DMatrix<f64>, eigenvalues: &[nalgebra::Complex<f64>]) -> f64 {
    let gap = eigenvalues
        .iter()
        .map(|l| l.re.abs())
        .fold(f64::INFINITY, f64::min);
    let kappa = a.norm() / (2.0 * gap);
    1e-12_f64.max(64.0 * f64::EPSILON * kappa)
}

/// How far apart two approximate solutions of `A P + P A' + W = 0` can be given their
/// residuals: `||P1 - P2||_F <= (||R1||_F + ||R2||_F) / sigma_min(I (x) A + A (x) I)`, with
/// the rounding of the residuals themselves added.
fn lyap_distance_bound(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    p1: &DMatrix<f64>,
    p2: &DMatrix<f64>,
) -> f64 {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let op = id.kronecker(a) + a.kronecker(&id);
    let smin = op.singular_values().min();
    let res = |p: &DMatrix<f64>| (a * p + p * a.transpose() + w).norm();
    let rounding = 8.0 * f64::EPSILON * (2.0 * a.norm() * p1.norm() + w.norm());
    (res(p1) + res(p2) + 2.0 * rounding) / smin
}

/// Element-wise agreement relative to the matrix's largest entry.
fn elementwise(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax().max(f64::MIN_POSITIVE)
}

#[derive(Debug, Clone)]
struct Car {
    bm: f64,
    m: f64,
    k: f64,
    c: f64,
    kt: f64,
    alpha: f64,
    c_h: f64,
    k_h: f64,
    velocity: f64,
    rho: [f64; 4],
}

fn car() -> impl Strategy<Value = Car> {
    (
        (
            200.0..2000.0f64,
            20.0..200.0f64,
            1e4..1e5f64,
            200.0..5000.0f64,
        ),
        (1e5..1e6f64, 0.05..1.0f64, -3.0..-0.2f64, -3.0..1.0f64),
        (
            1.0..60.0f64,
            -1.0..1.0f64,
            2.0..4.0f64,
            3.0..5.0f64,
            -7.0..-4.0f64,
        ),
    )
        .prop_map(
            |((bm, m, k, c), (kt, alpha, c_h, log_kh), (velocity, r1, r2, r3, r4))| Car {
                bm,
                m,
                k,
                c,
                kt,
                alpha,
                c_h,
                k_h: 10f64.powf(log_kh),
                velocity,
                rho: [
                    10f64.powf(r1),
                    10f64.powf(r2),
                    10f64.powf(r3),
                    10f64.powf(r4),
                ],
            },
        )
}

fn matrices(p: &Car) -> [DMatrix<f64>; 6] {
    quarter_car(
        p.bm,
        p.m,
        p.k,
        p.c,
        p.kt,
        p.alpha,
        p.c_h,
        p.k_h,
        0.15 * p.velocity,
        p.rho,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn fixed_and_dynamic_care_agree(p in car()) {
        let [f, g, a, b, n, _] = matrices(&p);
        let s = CareSettings::default();
        let fast = care(&f, &g, &a, &b, Some(&n), &s);
        let slow = care(&f, &g, &a, &b, Some(&n), &CareSettings { kernel: Kernel::Dynamic, ..s.clone() });
        match (fast, slow) {
            (Ok(fast), Ok(slow)) => {
                // One source for both instantiations: the same numbers.
                prop_assert_eq!(&fast, &slow);
                prop_assert!(fast.report.residual <= 1e-13, "{:?}", fast.report);
                prop_assert!(
                    fast.report.residual <= 10.0 * slow.report.residual.max(1e-16),
                    "fixed {:?} vs dynamic {:?}", fast.report, slow.report
                );
                let tol = tolerance(&(&f - &g * &slow.k), &slow.closed_loop_eigenvalues);
                let dx = elementwise(&fast.x, &slow.x);
                let dk = elementwise(&fast.k, &slow.k);
                prop_assert!(dx <= tol && dk <= tol, "X {:e}, K {:e} (tolerance {:e})", dx, dk, tol);
                // Warm start from a nearby X, as the equivalent-linearization loop does.
                let nearby = &slow.x * (1.0 + 1e-4);
                let warm = CareSettings { warm_start: Some(nearby.clone()), ..s.clone() };
                let fast = care(&f, &g, &a, &b, Some(&n), &warm).expect("warm start solves");
                let warm_dynamic = CareSettings { kernel: Kernel::Dynamic, ..warm };
                prop_assert_eq!(&fast, &care(&f, &g, &a, &b, Some(&n), &warm_dynamic).expect("solves"));
                prop_assert!(fast.report.residual <= 1e-13, "{:?}", fast.report);
                let dx = elementwise(&fast.x, &slow.x);
                prop_assert!(dx <= tol, "warm X {:e} (tolerance {:e})", dx, tol);
            }
            (Err(fast), Err(slow)) => prop_assert_eq!(fast, slow),
            (fast, slow) => prop_assert!(false, "fixed {:?} vs dynamic {:?}", fast, slow),
        }
    }

    #[test]
    fn fixed_and_dynamic_lyap_agree(p in car()) {
        let [f, g, a, b, n, w] = matrices(&p);
        let s = LyapSettings::default();
        // The passive system and the optimal closed loop.
        let sol = care(&f, &g, &a, &b, Some(&n), &CareSettings { kernel: Kernel::Dynamic, ..CareSettings::default() })
            .expect("solvable");
        for sys in [f.clone(), &f - &g * &sol.k] {
            let slow = lyap(&sys, &w, &with_kernel(&s, Kernel::Dynamic));
            for kernel in [Kernel::Auto, Kernel::Direct] {
                let fast = lyap(&sys, &w, &with_kernel(&s, kernel));
                match (fast, slow.clone()) {
                    (Ok(fast), Ok(slow)) => {
                        if kernel == Kernel::Auto {
                            prop_assert_eq!(&fast, &slow);
                        }
                        prop_assert_eq!(fast.report.status, Status::Converged);
                        prop_assert_eq!(slow.report.status, Status::Converged);
                        prop_assert!(fast.report.residual <= 1e-12, "{:?}", fast.report);
                        prop_assert!(
                            fast.report.residual <= 100.0 * slow.report.residual.max(1e-17),
                            "fixed {:?} vs dynamic {:?}", fast.report, slow.report
                        );
                        let bound = lyap_distance_bound(&sys, &w, &fast.p, &slow.p);
                        let d = (&fast.p - &slow.p).norm();
                        prop_assert!(d <= bound, "P differs by {:e} (bound {:e})", d, bound);
                    }
                    (Err(fast), Err(slow)) => prop_assert_eq!(fast, slow),
                    (fast, slow) => prop_assert!(false, "{:?}: {:?} vs dynamic {:?}", kernel, fast, slow),
                }
            }
        }
    }

    /// `Kernel::Direct` for the Riccati solve (the Newton steps' Lyapunov equations and
    /// the closed loop's covariance by the Kronecker kernel, which certifies stability):
    /// cold, warm and with a single Newton step (the model's inexact pass), the same
    /// solution as the Schur path within the conditioning, and the covariance within the
    /// bound its residual gives.
    #[test]
    fn direct_care_lyap_matches_the_schur_path(p in car()) {
        let [f, g, a, b, n, w] = matrices(&p);
        let auto = CareSettings::default();
        let (sol, _) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &auto).expect("solvable");
        let nearby = &sol.x * (1.0 + 1e-4);
        for settings in [
            auto.clone(),
            CareSettings { warm_start: Some(nearby.clone()), ..auto.clone() },
            CareSettings { warm_start: Some(nearby.clone()), newton_max_iterations: 1, ..auto.clone() },
        ] {
            let (slow, slow_cov) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &settings).expect("solvable");
            let direct = CareSettings { kernel: Kernel::Direct, ..settings.clone() };
            let (fast, fast_cov) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &direct).expect("solvable");
            prop_assert_eq!(fast.report.status, slow.report.status);
            prop_assert_eq!(fast_cov.report.status, slow_cov.report.status);
            prop_assert_eq!(fast.report.newton_iterations, slow.report.newton_iterations);
            let closed = &f - &g * &fast.k;
            let tol = tolerance(&closed, &sol.closed_loop_eigenvalues);
            let (dx, dk) = (elementwise(&fast.x, &slow.x), elementwise(&fast.k, &slow.k));
            prop_assert!(dx <= tol && dk <= tol, "X {:e}, K {:e} (tolerance {:e})", dx, dk, tol);
            prop_assert!(fast_cov.report.residual <= 1e-12, "{:?}", fast_cov.report);
            // The gains differ by rounding: the covariance is compared on the fast gain's
            // closed loop, solved by the Schur path.
            let separate = lyap(&closed, &w, &LyapSettings::default()).expect("stable");
            let bound = lyap_distance_bound(&closed, &w, &fast_cov.p, &separate.p);
            let d = (&fast_cov.p - &separate.p).norm();
            prop_assert!(d <= bound, "P differs by {:e} (bound {:e})", d, bound);
            // Solved without a Schur form, or by the Schur path it falls back on.
            prop_assert_eq!(fast_cov.eigenvalues.is_empty(), fast.closed_loop_eigenvalues.is_empty());
        }
    }

    /// A `Workspace` kept along a sequence of nearby problems (the passes of equivalent
    /// linearization: coefficients that settle, each Riccati solve warm-started from the
    /// last) gives the answers of fresh solves within the conditioning, Riccati and
    /// covariance, active and passive.
    #[test]
    fn a_kept_workspace_matches_fresh_solves_along_nearby_problems(p in car()) {
        let direct = CareSettings { kernel: Kernel::Direct, ..CareSettings::default() };
        let lyap_direct = LyapSettings { kernel: Kernel::Direct, ..LyapSettings::default() };
        let (mut active, mut passive) = (Workspace::new(), Workspace::new());
        let mut from = Workspace::new();
        let mut warm: Option<DMatrix<f64>> = None;
        for step in 0..6 {
            let mut q = p.clone();
            q.c_h *= 1.0 + 1e-4 * 0.1f64.powi(step);
            q.c *= 1.0 - 1e-4 * 0.1f64.powi(step);
            let [f, g, a, b, n, w] = matrices(&q);
            let settings = CareSettings { warm_start: warm.clone(), ..direct.clone() };
            let (fresh, fresh_cov) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &settings).expect("solvable");
            let (kept, kept_cov) =
                care_lyap_in(&f, &g, &a, &b, Some(&n), &w, &settings, &mut active).expect("solvable");
            prop_assert_eq!(kept.report.status, fresh.report.status);
            prop_assert_eq!(kept_cov.report.status, fresh_cov.report.status);
            // The guess passed apart from the settings: the same solve, to the bit.
            let (given, given_cov) =
                care_lyap_from(&f, &g, &a, &b, Some(&n), &w, warm.as_ref(), &direct, &mut from)
                    .expect("solvable");
            prop_assert_eq!(&given.x, &kept.x);
            prop_assert_eq!(&given_cov.p, &kept_cov.p);
            let schur = care(&f, &g, &a, &b, Some(&n), &CareSettings::default()).expect("solvable");
            let closed = &f - &g * &kept.k;
            let tol = tolerance(&closed, &schur.closed_loop_eigenvalues);
            let (dx, dk) = (elementwise(&kept.x, &fresh.x), elementwise(&kept.k, &fresh.k));
            prop_assert!(dx <= tol && dk <= tol, "step {}: X {:e}, K {:e} (tolerance {:e})", step, dx, dk, tol);
            let separate = lyap(&closed, &w, &LyapSettings::default()).expect("stable");
            let bound = lyap_distance_bound(&closed, &w, &kept_cov.p, &separate.p);
            let d = (&kept_cov.p - &separate.p).norm();
            prop_assert!(d <= bound, "step {}: P differs by {:e} (bound {:e})", step, d, bound);
            warm = Some(kept.x);
            let fresh = lyap(&f, &w, &lyap_direct).expect("stable");
            let kept = lyap_in(&f, &w, &lyap_direct, &mut passive).expect("stable");
            let bound = lyap_distance_bound(&f, &w, &kept.p, &fresh.p);
            let d = (&kept.p - &fresh.p).norm();
            prop_assert!(d <= bound, "step {}: passive P differs by {:e} (bound {:e})", step, d, bound);
            prop_assert!(kept.report.residual <= 1e-12, "{:?}", kept.report);
        }
    }

    #[test]
    fn shared_schur_matches_separate_solves(p in car()) {
        let [f, g, a, b, n, w] = matrices(&p);
        let s = CareSettings::default();
        let (sol, cov) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &s).expect("solvable");
        let slow = care(&f, &g, &a, &b, Some(&n), &CareSettings { kernel: Kernel::Dynamic, ..s.clone() })
            .expect("solvable");
        // The covariance of the same gain by a separate, general solve.
        let closed = &f - &g * &sol.k;
        let slow_cov = lyap(&closed, &w, &with_kernel(&LyapSettings::default(), Kernel::Dynamic))
            .expect("stable");
        let tol = tolerance(&closed, &slow.closed_loop_eigenvalues);
        let dx = elementwise(&sol.x, &slow.x);
        prop_assert!(dx <= tol, "X differs by {:e} (tolerance {:e})", dx, tol);
        prop_assert_eq!(cov.report.status, Status::Converged);
        prop_assert!(cov.report.residual <= 1e-12, "{:?}", cov.report);
        prop_assert!(
            cov.report.residual <= 100.0 * slow_cov.report.residual.max(1e-17),
            "shared {:?} vs separate {:?}", cov.report, slow_cov.report
        );
        let bound = lyap_distance_bound(&closed, &w, &cov.p, &slow_cov.p);
        let d = (&cov.p - &slow_cov.p).norm();
        prop_assert!(d <= bound, "P differs by {:e} (bound {:e})", d, bound);
        // The eigenvalues come from the Schur form of the same closed loop.
        let mut a_eig: Vec<f64> = sol.closed_loop_eigenvalues.iter().map(|l| l.re).collect();
        let mut b_eig: Vec<f64> = slow_cov.eigenvalues.iter().map(|l| l.re).collect();
        a_eig.sort_by(f64::total_cmp);
        b_eig.sort_by(f64::total_cmp);
        for (x, y) in a_eig.iter().zip(&b_eig) {
            prop_assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{:?} vs {:?}", a_eig, b_eig);
        }
    }
}

/// Over many cars: both instantiations give the same numbers (care, lyap and the shared
/// Schur form); the direct kernel is as accurate as the Schur path (the median of the ratio
/// of their residuals at most 2: residuals differ from one rounding to another by an order
/// of magnitude either way), and the shared Schur form as a separate solve of the closed
/// loop.
#[test]
fn instantiations_agree_and_residuals_are_as_small_over_many_cars() {
    let mut rng = TestRng::new(0x5eed);
    let mut direct_ratios = Vec::new();
    let mut shared_ratios = Vec::new();
    let mut without_schur = 0;
    for _ in 0..300 {
        let p = Car {
            bm: rng.range(200.0, 2000.0),
            m: rng.range(20.0, 200.0),
            k: rng.range(1e4, 1e5),
            c: rng.range(200.0, 5000.0),
            kt: rng.range(1e5, 1e6),
            alpha: rng.range(0.05, 1.0),
            c_h: rng.range(-3.0, -0.2),
            k_h: 10f64.powf(rng.range(-3.0, 1.0)),
            velocity: rng.range(1.0, 60.0),
            rho: [
                10f64.powf(rng.range(-1.0, 1.0)),
                10f64.powf(rng.range(2.0, 4.0)),
                10f64.powf(rng.range(3.0, 5.0)),
                10f64.powf(rng.range(-7.0, -4.0)),
            ],
        };
        let [f, g, a, b, n, w] = matrices(&p);
        let s = CareSettings::default();
        let dynamic = CareSettings {
            kernel: Kernel::Dynamic,
            ..CareSettings::default()
        };
        let ls = LyapSettings::default();
        let lyap_dynamic = LyapSettings {
            kernel: Kernel::Dynamic,
            ..LyapSettings::default()
        };
        let direct = LyapSettings {
            kernel: Kernel::Direct,
            ..LyapSettings::default()
        };
        let fast = care(&f, &g, &a, &b, Some(&n), &s).expect("solvable");
        assert_eq!(
            fast,
            care(&f, &g, &a, &b, Some(&n), &dynamic).expect("solvable")
        );
        let schur = lyap(&f, &w, &ls).expect("stable");
        assert_eq!(schur, lyap(&f, &w, &lyap_dynamic).expect("stable"));
        let kronecker = lyap(&f, &w, &direct).expect("stable");
        direct_ratios.push(kronecker.report.residual / schur.report.residual.max(1e-30));
        let (sol, cov) = care_lyap(&f, &g, &a, &b, Some(&n), &w, &s).expect("solvable");
        let (sol_dynamic, cov_dynamic) =
            care_lyap(&f, &g, &a, &b, Some(&n), &w, &dynamic).expect("solvable");
        assert_eq!((&sol, &cov), (&sol_dynamic, &cov_dynamic));
        let closed = &f - &g * &sol.k;
        let separate = lyap(&closed, &w, &ls).expect("stable");
        shared_ratios.push(cov.report.residual / separate.report.residual.max(1e-30));
        let direct_care = CareSettings {
            kernel: Kernel::Direct,
            ..CareSettings::default()
        };
        let (_, direct_cov) =
            care_lyap(&f, &g, &a, &b, Some(&n), &w, &direct_care).expect("solvable");
        without_schur += usize::from(direct_cov.eigenvalues.is_empty());
    }
    // The direct kernel, not its fallback, solves the quarter car's closed loops.
    assert!(
        without_schur >= 290,
        "{without_schur} of 300 without a Schur form"
    );
    for (what, mut ratios) in [
        ("direct kernel against the Schur path", direct_ratios),
        (
            "shared Schur covariance against the direct kernel",
            shared_ratios,
        ),
    ] {
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        println!(
            "{what}: residual ratio median {median:.3}, 90th percentile {:.3}, max {:.3}",
            ratios[ratios.len() * 9 / 10],
            ratios[ratios.len() - 1]
        );
        assert!(median <= 2.0, "{what}: median ratio {median}");
    }
}

/// Two closed loops whose Lyapunov residual is ~1e-14 on both paths (the general one's is
/// the larger): the absolute bound of the property tests is 1e-12, not 1e-14, for them.
#[test]
fn regression_ill_conditioned_closed_loops() {
    for p in [
        Car {
            bm: 313.84561682380433,
            m: 123.59107396494157,
            k: 89881.62202332035,
            c: 1168.585556911439,
            kt: 948481.1744384932,
            alpha: 0.6416241523796864,
            c_h: -0.22952048403951433,
            k_h: 0.06557444564247009,
            velocity: 16.458965862370523,
            rho: [
                3.374501258537259,
                735.0379770311168,
                4164.226776932141,
                9.370905974221973e-7,
            ],
        },
        Car {
            bm: 438.5786169969389,
            m: 37.441825796273896,
            k: 10000.0,
            c: 200.0,
            kt: 925309.408276618,
            alpha: 0.05,
            c_h: -0.2,
            k_h: 0.006407273129416672,
            velocity: 1.0,
            rho: [6.363897562632539, 100.0, 1000.0, 1.0742275425727663e-7],
        },
    ] {
        let [f, g, a, b, n, w] = matrices(&p);
        let s = CareSettings::default();
        let sol = care(
            &f,
            &g,
            &a,
            &b,
            Some(&n),
            &CareSettings {
                kernel: Kernel::Dynamic,
                ..s.clone()
            },
        )
        .expect("solvable");
        let closed = &f - &g * &sol.k;
        let ls = LyapSettings::default();
        let fast = lyap(&closed, &w, &ls).expect("stable");
        let slow = lyap(&closed, &w, &with_kernel(&ls, Kernel::Dynamic)).expect("stable");
        assert_eq!(fast.report.status, Status::Converged);
        assert!(fast.report.residual <= 1e-12, "{:?}", fast.report);
        // Within twice the general path's residual, or at rounding level (100 eps) when
        // the general path is better still.
        assert!(
            fast.report.residual <= (2.0 * slow.report.residual).max(100.0 * f64::EPSILON),
            "{:?} vs {:?}",
            fast.report,
            slow.report
        );
    }
}

/// Input that has no solution (an indefinite `Q - N R^-1 N'`, a negative `R`) gets the
/// same error from both instantiations.
#[test]
fn errors_are_the_same_on_both_instantiations() {
    let p = Car {
        bm: 1000.0,
        m: 100.0,
        k: 36e3,
        c: 1518.0,
        kt: 360e3,
        alpha: 0.2,
        c_h: -1.4986,
        k_h: 0.030021,
        velocity: 20.0,
        rho: [1.0, 1e3, 1e4, 1e-6],
    };
    let [f, g, a, b, n, _] = matrices(&p);
    let s = CareSettings::default();
    let indefinite = &a - DMatrix::<f64>::identity(6, 6) * 10.0;
    let minus_r = -&b;
    for (q, r) in [(&indefinite, &b), (&a, &minus_r)] {
        let fast = care(&f, &g, q, r, Some(&n), &s);
        let slow = care(
            &f,
            &g,
            q,
            r,
            Some(&n),
            &CareSettings {
                kernel: Kernel::Dynamic,
                ..s.clone()
            },
        );
        assert!(fast.is_err(), "{fast:?}");
        assert_eq!(fast, slow);
    }
}
