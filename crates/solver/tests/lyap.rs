//! The Lyapunov solvers against independent computations: `lyap` against the Kronecker
//! form `(I (x) A + A (x) I) vec(P) = -vec(W)` solved by LU, on random stable matrices of
//! orders 1 to 12 (normal, non-normal and with complex eigenvalues); `lyap_transient`
//! against its limit (the stationary `P` after fifty time constants of the slowest mode),
//! against a fine RK4 integration of `P' = A P + P A' + W`, and against itself on a
//! uniform and a non-uniform grid; `discretize` against the same integration. The direct
//! kernel (`Kernel::Direct`) against the same oracle, with and without states driven by
//! nothing else, and its refusals against the Schur path's.

use nalgebra::DMatrix;
use ridelab_solver::{discretize, lyap, lyap_transient, Kernel, LyapSettings, SolverError, Status};

mod common;

use common::TestRng as Rng;

/// `settings` on another kernel.
fn with_kernel(settings: &LyapSettings, kernel: Kernel) -> LyapSettings {
    LyapSettings {
        kernel,
        ..settings.clone()
    }
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

/// The largest eigenvalue of the symmetric part bounds the real parts of all eigenvalues.
fn sym_max(m: &DMatrix<f64>) -> f64 {
    let s = (m + m.transpose()) * 0.5;
    s.symmetric_eigenvalues().max()
}

/// Three kinds of stable matrices of order `n`:
/// 0: a random matrix shifted left of its numerical range (`M - (lmax(sym M) + margin) I`);
/// 1: `-(S S' + eps I)` plus a skew-symmetric part (complex eigenvalues);
/// 2: a non-normal upper triangle with a stable diagonal, rotated by an orthogonal matrix.
fn stable(rng: &mut Rng, n: usize, kind: usize) -> DMatrix<f64> {
    match kind % 3 {
        0 => {
            let m = rng.matrix(n, n) * 2.0;
            let margin = 0.1 + 0.5 * (rng.uniform() + 1.0);
            &m - DMatrix::identity(n, n) * (sym_max(&m) + margin)
        }
        1 => {
            let s = rng.matrix(n, n);
            let k = rng.matrix(n, n) * 3.0;
            -(&s * s.transpose() + DMatrix::identity(n, n) * 0.05) + (&k - k.transpose())
        }
        _ => {
            let mut t = rng.matrix(n, n);
            for c in 0..n {
                for r in 0..n {
                    if r > c {
                        t[(r, c)] = 0.0;
                    }
                }
                t[(c, c)] = -(0.2 + 2.0 * (rng.uniform() + 1.0));
            }
            let u = rng.matrix(n, n).qr().q();
            &u * t * u.transpose()
        }
    }
}

fn symmetric_psd(rng: &mut Rng, n: usize) -> DMatrix<f64> {
    let c = rng.matrix(n, n);
    &c * c.transpose()
}

fn symmetric(rng: &mut Rng, n: usize) -> DMatrix<f64> {
    let c = rng.matrix(n, n);
    &c + c.transpose()
}

/// `P` from `(I (x) A + A (x) I) vec(P) = -vec(W)` (column-major `vec`).
fn kron_oracle(a: &DMatrix<f64>, w: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let i = DMatrix::<f64>::identity(n, n);
    let op = i.kronecker(a) + a.kronecker(&i);
    let rhs = -DMatrix::from_column_slice(n * n, 1, w.as_slice());
    let v = op.lu().solve(&rhs).expect("Lyapunov operator non-singular");
    DMatrix::from_column_slice(n, n, v.as_slice())
}

#[test]
fn lyap_matches_kronecker_oracle() {
    let mut rng = Rng::new(0x5EED_0001);
    let mut worst = 0.0_f64;
    for n in 1..=12 {
        for kind in 0..6 {
            let a = stable(&mut rng, n, kind);
            let w = if kind < 3 {
                symmetric_psd(&mut rng, n)
            } else {
                symmetric(&mut rng, n)
            };
            let sol = lyap(&a, &w, &LyapSettings::default())
                .unwrap_or_else(|e| panic!("n={n} kind={kind}: {e}"));
            let want = kron_oracle(&a, &w);
            let err = rel(&sol.p, &want);
            worst = worst.max(err);
            assert!(
                err <= 1e-10,
                "n={n} kind={kind}: relative difference {err:e}"
            );
            assert_eq!(
                sol.p,
                sol.p.transpose(),
                "n={n} kind={kind}: P not symmetric"
            );
            assert_eq!(sol.report.status, Status::Converged);
            assert!(
                sol.report.residual <= 1e-13,
                "n={n}: residual {:e}",
                sol.report.residual
            );
            assert_eq!(sol.eigenvalues.len(), n);
            assert!(sol.eigenvalues.iter().all(|l| l.re < 0.0));
            // The eigenvalues reported are those of A: their sum is the trace.
            let tr: f64 = sol.eigenvalues.iter().map(|l| l.re).sum();
            assert!((tr - a.trace()).abs() <= 1e-10 * a.norm() * n as f64);
            let im: f64 = sol.eigenvalues.iter().map(|l| l.im).sum();
            assert!(im.abs() <= 1e-10 * a.norm() * n as f64);
            // A PSD W gives a PSD covariance.
            if kind < 3 {
                let min = sol.p.clone().symmetric_eigenvalues().min();
                assert!(
                    min >= -1e-12 * sol.p.norm(),
                    "n={n}: min eigenvalue {min:e}"
                );
            }
        }
    }
    assert!(worst <= 1e-10, "worst {worst:e}");
}

#[test]
fn lyap_closed_forms() {
    // Scalar: 2 a p + w = 0.
    let l = lyap(
        &DMatrix::from_element(1, 1, -4.0),
        &DMatrix::from_element(1, 1, 2.0),
        &LyapSettings::default(),
    )
    .expect("scalar");
    assert!((l.p[(0, 0)] - 0.25).abs() <= 1e-16);
    // Diagonal A: P_ij = -W_ij / (a_i + a_j).
    let d = [-1.0, -0.5, -3.0, -1e-3];
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&d));
    let w = DMatrix::from_fn(4, 4, |i, j| 1.0 + (i + j) as f64);
    let l = lyap(&a, &w, &LyapSettings::default()).expect("diagonal");
    let want = DMatrix::from_fn(4, 4, |i, j| -w[(i, j)] / (d[i] + d[j]));
    assert!(rel(&l.p, &want) <= 1e-14, "P = {}", l.p);
    // Damped oscillator x'' + 2 z w x' + w^2 x = white noise of intensity s:
    // var x = s / (4 z w^3), var x' = s / (4 z w), cov = 0.
    let (z, om, s) = (0.05, 3.0, 2.0);
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -om * om, -2.0 * z * om]);
    let w = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, s]);
    let l = lyap(&a, &w, &LyapSettings::default()).expect("oscillator");
    let want = DMatrix::from_row_slice(
        2,
        2,
        &[s / (4.0 * z * om.powi(3)), 0.0, 0.0, s / (4.0 * z * om)],
    );
    assert!(rel(&l.p, &want) <= 1e-14, "P = {}", l.p);
}

/// `P' = A P + P A' + W` by classical RK4 with step `h` from `p0` over `[0, t]`.
fn rk4(
    a: &DMatrix<f64>,
    w: &DMatrix<f64>,
    p0: &DMatrix<f64>,
    t: f64,
    steps: usize,
) -> DMatrix<f64> {
    let h = t / steps as f64;
    let f = |p: &DMatrix<f64>| {
        let ap = a * p;
        &ap + ap.transpose() + w
    };
    let mut p = p0.clone();
    for _ in 0..steps {
        let k1 = f(&p);
        let k2 = f(&(&p + &k1 * (0.5 * h)));
        let k3 = f(&(&p + &k2 * (0.5 * h)));
        let k4 = f(&(&p + &k3 * h));
        p += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    p
}

#[test]
fn transient_agrees_with_rk4() {
    let mut rng = Rng::new(0x5EED_0002);
    for n in [1, 2, 3, 5, 8] {
        for kind in 0..3 {
            let a = stable(&mut rng, n, kind);
            let w = symmetric_psd(&mut rng, n);
            let p0 = symmetric_psd(&mut rng, n) * 0.5;
            // Times in [0, 1]; RK4 with h = 1e-4 from 0 to each time.
            let times = [0.0, 0.1, 0.25, 0.5, 1.0];
            let got = lyap_transient(&a, &w, &p0, &times).expect("transient");
            assert_eq!(got.len(), times.len());
            assert_eq!(got[0], p0, "P(0) must be p0");
            for (i, &t) in times.iter().enumerate().skip(1) {
                let steps = (t / 1e-4).round() as usize;
                let want = rk4(&a, &w, &p0, t, steps);
                let err = rel(&got[i], &want);
                assert!(
                    err <= 1e-8,
                    "n={n} kind={kind} t={t}: relative difference {err:e}"
                );
            }
        }
    }
}

#[test]
fn transient_also_integrates_unstable_a() {
    // The transient solution is exact for any A: an unstable one grows as RK4 says.
    let a = DMatrix::from_row_slice(2, 2, &[0.3, 1.0, -0.5, 0.1]);
    let w = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.2, 0.5]);
    let p0 = DMatrix::zeros(2, 2);
    let got = lyap_transient(&a, &w, &p0, &[1.0]).expect("transient");
    let want = rk4(&a, &w, &p0, 1.0, 10_000);
    assert!(rel(&got[0], &want) <= 1e-8, "got {}, want {want}", got[0]);
}

#[test]
fn discretize_matches_rk4() {
    let mut rng = Rng::new(0x5EED_0003);
    for n in [1, 3, 6] {
        let a = stable(&mut rng, n, n);
        let w = symmetric_psd(&mut rng, n);
        let h = 0.37;
        let (phi, wd) = discretize(&a, &w, h).expect("valid input");
        // W_d is P(h) from P(0) = 0; Phi maps the homogeneous solution: Phi Phi' = P(h)
        // from P(0) = I with W = 0.
        let zero = DMatrix::zeros(n, n);
        let wd_want = rk4(&a, &w, &zero, h, 4000);
        assert!(rel(&wd, &wd_want) <= 1e-8, "n={n}: W_d");
        let pp_want = rk4(&a, &zero, &DMatrix::identity(n, n), h, 4000);
        assert!(
            rel(&(&phi * phi.transpose()), &pp_want) <= 1e-8,
            "n={n}: Phi Phi'"
        );
        // Phi = exp(A h) by a Taylor series (h ||A|| is small enough for 40 terms).
        let mut term = DMatrix::<f64>::identity(n, n);
        let mut e = term.clone();
        for k in 1..40 {
            term = &term * &a * (h / k as f64);
            e += &term;
        }
        assert!(rel(&phi, &e) <= 1e-12, "n={n}: Phi vs Taylor exp");
    }
}

#[test]
fn transient_approaches_stationary() {
    let mut rng = Rng::new(0x5EED_0004);
    for n in [1, 2, 4, 6, 9, 12] {
        for kind in 0..3 {
            let a = stable(&mut rng, n, kind);
            let w = symmetric_psd(&mut rng, n);
            let p0 = symmetric_psd(&mut rng, n);
            let st = lyap(&a, &w, &LyapSettings::default()).expect("stationary");
            let slowest = st
                .eigenvalues
                .iter()
                .map(|l| l.re.abs())
                .fold(f64::INFINITY, f64::min);
            let t_end = 50.0 / slowest;
            // On a uniform grid of 200 steps up to t_end.
            let times: Vec<f64> = (0..=200).map(|i| t_end * i as f64 / 200.0).collect();
            let got = lyap_transient(&a, &w, &p0, &times).expect("transient");
            let err = rel(got.last().expect("non-empty"), &st.p);
            assert!(
                err <= 1e-8,
                "n={n} kind={kind}: P(t_end) vs stationary {err:e}"
            );
            // Starting at the stationary value, it stays there.
            let still = lyap_transient(&a, &w, &st.p, &times[..20]).expect("transient");
            for p in &still {
                assert!(
                    rel(p, &st.p) <= 1e-10,
                    "n={n} kind={kind}: drift from stationary"
                );
            }
        }
    }
}

#[test]
fn nonuniform_grid_matches_uniform_grid() {
    let mut rng = Rng::new(0x5EED_0005);
    for n in [1, 3, 7] {
        let a = stable(&mut rng, n, n);
        let w = symmetric_psd(&mut rng, n);
        let p0 = symmetric_psd(&mut rng, n);
        let uniform: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
        // A grid with repeated times, tiny and large steps, sharing every fourth time.
        let mut nonuniform = vec![0.0, 0.0, 1e-9, 0.013, 0.2, 0.2];
        for i in 5..=10 {
            nonuniform.push(0.2 * i as f64 - 0.037);
            nonuniform.push(0.2 * i as f64);
        }
        let pu = lyap_transient(&a, &w, &p0, &uniform).expect("uniform");
        let pn = lyap_transient(&a, &w, &p0, &nonuniform).expect("non-uniform");
        let mut shared = 0;
        for (i, &tn) in nonuniform.iter().enumerate() {
            if let Some(j) = uniform.iter().position(|&tu| (tu - tn).abs() <= 1e-12) {
                let err = rel(&pn[i], &pu[j]);
                assert!(err <= 1e-12, "n={n} t={tn}: {err:e}");
                shared += 1;
            }
        }
        assert!(shared >= 8, "only {shared} shared times");
        // A repeated time repeats the value; an empty grid gives no values.
        assert_eq!(pn[0], pn[1]);
        assert_eq!(pn[4], pn[5]);
        assert!(lyap_transient(&a, &w, &p0, &[]).expect("empty").is_empty());
    }
}

/// `A = [[A_r, b], [0, d]]`: a stable `A_r` of order `n - 1` and a last state driven by
/// nothing else (a shaping filter), stable with `d < 0`.
fn with_isolated_state(rng: &mut Rng, n: usize, kind: usize) -> DMatrix<f64> {
    let a_r = stable(rng, n - 1, kind);
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (n - 1, n - 1)).copy_from(&a_r);
    for r in 0..n - 1 {
        a[(r, n - 1)] = 2.0 * rng.uniform();
    }
    a[(n - 1, n - 1)] = -(0.2 + (rng.uniform() + 1.0));
    a
}

/// A stable matrix whose state `n - 2` drives no other state (an isolated column) and whose
/// state `n - 1` is driven by no other state (an isolated row).
fn with_isolated_row_and_column(rng: &mut Rng, n: usize, kind: usize) -> DMatrix<f64> {
    let a_r = stable(rng, n - 2, kind);
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (n - 2, n - 2)).copy_from(&a_r);
    for c in 0..n - 2 {
        a[(n - 2, c)] = 2.0 * rng.uniform();
    }
    for r in 0..n - 1 {
        a[(r, n - 1)] = 2.0 * rng.uniform();
    }
    a[(n - 2, n - 2)] = -(0.2 + (rng.uniform() + 1.0));
    a[(n - 1, n - 1)] = -(0.2 + (rng.uniform() + 1.0));
    a
}

#[test]
fn direct_kernel_matches_kronecker_oracle() {
    let mut rng = Rng::new(0x5EED_0002);
    let settings = LyapSettings::default();
    let mut worst = 0.0_f64;
    for n in 1..=6 {
        for kind in 0..6 {
            // No isolated state, an isolated row, an isolated column (the transpose: the
            // Newton step's closed loop), and for n >= 3 one of each.
            for isolated in ["none", "row", "column", "both"] {
                let a = match isolated {
                    "row" if n > 1 => with_isolated_state(&mut rng, n, kind),
                    "column" if n > 1 => with_isolated_state(&mut rng, n, kind).transpose(),
                    "both" if n > 2 => with_isolated_row_and_column(&mut rng, n, kind),
                    _ => stable(&mut rng, n, kind),
                };
                // PSD, indefinite, and one noise input on the last state only.
                let w = match kind % 3 {
                    0 => symmetric_psd(&mut rng, n),
                    1 => symmetric(&mut rng, n),
                    _ => DMatrix::from_fn(
                        n,
                        n,
                        |r, c| if r == n - 1 && c == n - 1 { 0.7 } else { 0.0 },
                    ),
                };
                let tag = format!("n={n} kind={kind} isolated={isolated}");
                let sol = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct))
                    .unwrap_or_else(|e| panic!("{tag}: {e}"));
                // Solved by the kernel itself, not by the Schur path it falls back on.
                assert!(sol.eigenvalues.is_empty(), "{tag}: fell back");
                let want = kron_oracle(&a, &w);
                let err = rel(&sol.p, &want);
                worst = worst.max(err);
                assert!(err <= 1e-11, "{tag}: relative difference {err:e}");
                assert_eq!(sol.p, sol.p.transpose(), "{tag}: P not symmetric");
                assert_eq!(sol.report.status, Status::Converged);
                let residual = ridelab_solver::lyap_relative_residual(&a, &sol.p, &w);
                // The reported residual is the equation's (up to rounding in computing it).
                assert!(
                    (sol.report.residual - residual).abs() <= 0.01 * residual + 8.0 * f64::EPSILON,
                    "{tag}: reported {:e}, recomputed {residual:e}",
                    sol.report.residual
                );
                assert!(residual <= 1e-14, "{tag}: residual {residual:e}");
            }
        }
    }
    println!("worst relative difference from the Kronecker oracle: {worst:e}");
}

/// A random orthogonal similarity of `diag(d)`: no row zero off the diagonal.
fn rotated_diagonal(rng: &mut Rng, d: &[f64]) -> DMatrix<f64> {
    let n = d.len();
    let u = rng.matrix(n, n).qr().q();
    &u * DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(d)) * u.transpose()
}

#[test]
fn direct_kernel_refuses_what_the_schur_path_refuses() {
    let mut rng = Rng::new(0x5EED_0003);
    let settings = LyapSettings::default();
    let id3 = DMatrix::<f64>::identity(3, 3);
    let cases: Vec<(&str, DMatrix<f64>, DMatrix<f64>)> = vec![
        // Unstable with a non-singular operator and W = 0: P = 0 solves the equation
        // exactly and is positive semidefinite, so only the certificate can refuse it.
        (
            "unstable, W = 0",
            rotated_diagonal(&mut rng, &[1.0, -2.0, -3.0]),
            DMatrix::zeros(3, 3),
        ),
        (
            "unstable, W = I",
            rotated_diagonal(&mut rng, &[0.5, -2.0, -3.0]),
            id3.clone(),
        ),
        // Eigenvalues +-1: the operator is singular.
        (
            "eigenvalues +-1",
            rotated_diagonal(&mut rng, &[1.0, -1.0, -3.0]),
            id3.clone(),
        ),
        (
            "eigenvalue 0",
            rotated_diagonal(&mut rng, &[0.0, -1.0, -3.0]),
            id3.clone(),
        ),
        // An unstable state driven by nothing else.
        (
            "unstable isolated state",
            DMatrix::from_row_slice(2, 2, &[-1.0, 1.0, 0.0, 0.5]),
            DMatrix::identity(2, 2),
        ),
        (
            "marginal isolated state",
            DMatrix::from_row_slice(2, 2, &[-1.0, 1.0, 0.0, 0.0]),
            DMatrix::identity(2, 2),
        ),
    ];
    for (what, a, w) in cases {
        let direct = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct));
        let schur = lyap(&a, &w, &settings);
        assert!(
            matches!(direct, Err(SolverError::NotStable { .. })),
            "{what}: {direct:?}"
        );
        assert_eq!(direct, schur, "{what}");
    }
}

#[test]
fn direct_kernel_leaves_ill_conditioned_operators_to_the_schur_path() {
    let mut rng = Rng::new(0x5EED_0004);
    let settings = LyapSettings::default();
    // A mode at -1e-11 against ||A|| ~ 3: ||Q|| ||A|| ~ 1e11, above the kernel's limit.
    let a = rotated_diagonal(&mut rng, &[-1e-11, -1.0, -3.0]);
    let w = symmetric_psd(&mut rng, 3);
    let direct = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct)).expect("stable");
    assert_eq!(direct.eigenvalues.len(), 3, "the Schur path solved it");
    assert_eq!(Ok(direct), lyap(&a, &w, &settings));
    // A mode at -1e-7 (||Q|| ||A|| ~ 1e7) is the kernel's, with a step of refinement.
    let a = rotated_diagonal(&mut rng, &[-1e-7, -1.0, -3.0]);
    let direct = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct)).expect("stable");
    assert!(direct.eigenvalues.is_empty(), "the kernel solved it");
    let err = rel(&direct.p, &kron_oracle(&a, &w));
    assert!(err <= 1e-8, "relative difference {err:e}");
    // Below a stricter limit of the settings it is the Schur path's again.
    let strict = LyapSettings {
        direct_condition_limit: 1e5,
        ..with_kernel(&settings, Kernel::Direct)
    };
    let schur = lyap(&a, &w, &strict).expect("stable");
    assert_eq!(schur.eigenvalues.len(), 3, "the Schur path solved it");
    assert_eq!(Ok(schur), lyap(&a, &w, &settings));
}

/// Cases found by review: an accepted ill-conditioned operator (estimate 6e9) whose plain
/// refinement left a relative error of 5e-7 (the Schur path's is 4e-10), and reports of
/// padded (n < 6) solves that must be the order-n equation's.
#[test]
fn direct_kernel_review_cases() {
    let settings = LyapSettings::default();
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(3, 3, &[
        78.1467, 15.1434, 74.4449,
        0.5016, -2.4815, 0.4588,
        -82.2436, -15.9556, -78.2523,
    ]);
    let w = DMatrix::from_fn(3, 3, |r, c| if r == 2 && c == 2 { 1.0 } else { 0.0 });
    let direct = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct)).expect("stable");
    let schur = lyap(&a, &w, &with_kernel(&settings, Kernel::Dynamic)).expect("stable");
    let d = rel(&direct.p, &schur.p);
    assert!(d <= 1e-8, "direct and Schur differ by {d:e} relative");

    // A tiny A: the padded residual is normalized by the padding's -1 entries, the
    // order-3 one is not; with a tolerance between the two, the status is Auto's.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(3, 3, &[
        -1.0, 2.0, 0.3,
        -0.5, -0.7, 1.1,
        0.2, -1.3, -0.9,
    ]) * 1e-9;
    let w = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, 0.1, 0.2, 2.0, 0.3, 0.1, 0.3, 0.5]);
    let strict = LyapSettings {
        residual_tolerance: 3e-17,
        ..LyapSettings::default()
    };
    let direct = lyap(&a, &w, &with_kernel(&strict, Kernel::Direct)).expect("stable");
    let auto = lyap(&a, &w, &strict).expect("stable");
    assert_eq!(direct.report.status, auto.report.status);

    // Norms that underflow and overflow: never a NaN residual.
    let a = DMatrix::from_element(1, 1, -2.0186e-294);
    let w = DMatrix::from_element(1, 1, 1.0);
    let direct = lyap(&a, &w, &with_kernel(&settings, Kernel::Direct)).expect("stable");
    let auto = lyap(&a, &w, &settings).expect("stable");
    assert!(direct.report.residual <= 1e-15, "{:?}", direct.report);
    assert_eq!(direct.report.status, Status::Converged);
    assert_eq!((direct.p, direct.report), (auto.p, auto.report));
}

/// A subdiagonal entry whose square underflows: nalgebra's Hessenberg form and its `q`
/// disagreed (found by review), and the Schur path returned a wrong P (1% off, residual
/// 7e-3) for this well-conditioned problem.
#[test]
fn schur_path_with_an_underflowing_subdiagonal() {
    let settings = LyapSettings::default();
    for tiny in [-1e-315, -1e-300, -1e-200, -1e-160] {
        let a = DMatrix::from_row_slice(2, 2, &[-4.62, 0.03, tiny, -0.83]);
        let w = DMatrix::from_row_slice(2, 2, &[-1.3, 0.7, 0.7, 1.3]);
        let mut a0 = a.clone();
        a0[(1, 0)] = 0.0;
        let want = kron_oracle(&a0, &w);
        for kernel in [Kernel::Dynamic, Kernel::Auto, Kernel::Direct] {
            let sol = lyap(&a, &w, &with_kernel(&settings, kernel)).expect("stable");
            assert_eq!(sol.report.status, Status::Converged, "{tiny:e} {kernel:?}");
            let err = rel(&sol.p, &want);
            assert!(err <= 1e-14, "{tiny:e} {kernel:?}: relative error {err:e}");
        }
    }
    // The same at order 4, with tiny entries in the first column's tail.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        -3.0, 0.5, 0.2, 0.1,
        1.0, -2.0, 0.3, 0.4,
        1e-200, 0.7, -1.5, 0.2,
        -1e-210, 0.1, 0.9, -2.5,
    ]);
    let w = DMatrix::<f64>::identity(4, 4);
    let sol = lyap(&a, &w, &with_kernel(&settings, Kernel::Dynamic)).expect("stable");
    let err = rel(&sol.p, &kron_oracle(&a, &w));
    assert!(err <= 1e-13, "order 4: relative error {err:e}");
}

/// Norms whose squares overflow or underflow (||A|| ~ 1e200, ||P|| ~ 1e-200): the
/// residual is that of the equation, not inf or NaN from the norms.
#[test]
fn residuals_at_extreme_scales() {
    let settings = LyapSettings::default();
    let a = DMatrix::from_row_slice(2, 2, &[-1e200, 1.0, -1.0, -1e200]);
    let w = DMatrix::<f64>::identity(2, 2);
    for kernel in [Kernel::Auto, Kernel::Dynamic, Kernel::Direct] {
        let sol = lyap(&a, &w, &with_kernel(&settings, kernel)).expect("stable");
        assert_eq!(
            sol.report.status,
            Status::Converged,
            "{kernel:?}: {:?}",
            sol.report
        );
        assert!(sol.report.residual <= 1e-15, "{kernel:?}: {:?}", sol.report);
        assert!(
            (sol.p[(0, 0)] - 5e-201).abs() <= 1e-15 * 5e-201,
            "{kernel:?}: {}",
            sol.p
        );
    }
}

/// Regression: `U diag(0, -1, -3) U'` whose Schur form keeps the eigenvalues 0 and -3 in one
/// 2x2 block (its subdiagonal entry, 2e-7, passes the deflation test): the zero came out as
/// -2.2e-16 and the 4x4 elimination of the block met no small pivot, so `lyap` returned a
/// covariance of 1e15 instead of refusing. The eigenvalue sums of such blocks are tested.
#[test]
fn a_zero_eigenvalue_in_a_real_2x2_block_is_not_stable() {
    let a = DMatrix::from_row_slice(
        3,
        3,
        &[
            -0.4032148721108406,
            0.6209847689783234,
            -0.7964818749282387,
            0.6209847689783234,
            -1.828867974808729,
            0.81459122162196,
            -0.7964818749282387,
            0.8145912216219602,
            -1.7679171530804307,
        ],
    );
    let w = DMatrix::identity(3, 3);
    for kernel in [Kernel::Auto, Kernel::Dynamic, Kernel::Direct] {
        let settings = LyapSettings {
            kernel,
            ..LyapSettings::default()
        };
        let res = lyap(&a, &w, &settings);
        assert!(
            matches!(res, Err(SolverError::NotStable { re, .. }) if re.abs() < 1e-14),
            "{kernel:?}: {res:?}"
        );
    }
}
