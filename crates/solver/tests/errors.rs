//! The solvers' errors, each provoked on purpose (every `SolverError` variant and every
//! `NoStabilizingCause`): wrong shapes, NaN and infinite
//! entries in each input, asymmetric weights, an `R` that is not positive definite, a
//! `Q - N R^-1 N'` that is not positive semi-definite, problems without a stabilizing
//! solution (an unreachable unstable mode, an unreachable mode at zero, an unobserved mode
//! on the imaginary axis), an unstable or marginal `A` for `lyap`, a singular Lyapunov
//! operator, invalid time grids and settings, overflow, a Schur iteration that does not
//! converge, data whose residual cannot be evaluated, and a diagnosis of extremely scaled
//! data that must return. Each test matches the `Err` variant and its fields;
//! one test checks that `Ok` results contain no NaN.

use nalgebra::DMatrix;
use ridelab_solver::{
    care, care_lyap_from, discretize, lyap, lyap_transient, Care, CareSettings, LyapSettings,
    NoStabilizingCause, SolverError, Workspace,
};

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

/// A well-posed 2-state, 1-input problem to perturb: the double integrator.
fn good() -> [DMatrix<f64>; 5] {
    [
        m(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        m(2, 1, &[0.0, 1.0]),
        DMatrix::identity(2, 2),
        m(1, 1, &[1.0]),
        m(2, 1, &[0.1, 0.0]),
    ]
}

fn stable() -> DMatrix<f64> {
    m(2, 2, &[-1.0, 2.0, 0.0, -3.0])
}

fn rotation(theta: f64) -> DMatrix<f64> {
    let (s, c) = theta.sin_cos();
    m(2, 2, &[c, -s, s, c])
}

#[test]
fn dimension_mismatch() {
    let [a, b, q, r, n] = good();
    fn dim<T: std::fmt::Debug>(res: Result<T, SolverError>, want: &str) {
        assert!(
            matches!(&res, Err(SolverError::DimensionMismatch { name, .. }) if *name == want),
            "expected DimensionMismatch for {want}, got {res:?}"
        );
    }
    // care: A not square, A empty, B with the wrong row count, B with no column, Q, R and N
    // of the wrong shape, a warm start of the wrong shape.
    dim(
        care(
            &DMatrix::zeros(2, 3),
            &b,
            &q,
            &r,
            None,
            &CareSettings::default(),
        ),
        "A",
    );
    dim(
        care(
            &DMatrix::zeros(0, 0),
            &DMatrix::zeros(0, 1),
            &DMatrix::zeros(0, 0),
            &r,
            None,
            &CareSettings::default(),
        ),
        "A",
    );
    dim(
        care(
            &a,
            &DMatrix::zeros(3, 1),
            &q,
            &r,
            None,
            &CareSettings::default(),
        ),
        "B",
    );
    dim(
        care(
            &a,
            &DMatrix::zeros(2, 0),
            &q,
            &DMatrix::zeros(0, 0),
            None,
            &CareSettings::default(),
        ),
        "B",
    );
    dim(
        care(
            &a,
            &b,
            &DMatrix::identity(3, 3),
            &r,
            None,
            &CareSettings::default(),
        ),
        "Q",
    );
    dim(
        care(
            &a,
            &b,
            &DMatrix::zeros(2, 1),
            &r,
            None,
            &CareSettings::default(),
        ),
        "Q",
    );
    dim(
        care(
            &a,
            &b,
            &q,
            &DMatrix::identity(2, 2),
            None,
            &CareSettings::default(),
        ),
        "R",
    );
    dim(
        care(
            &a,
            &b,
            &q,
            &DMatrix::zeros(1, 2),
            None,
            &CareSettings::default(),
        ),
        "R",
    );
    dim(
        care(
            &a,
            &b,
            &q,
            &r,
            Some(&DMatrix::zeros(1, 2)),
            &CareSettings::default(),
        ),
        "N",
    );
    dim(
        care(
            &a,
            &b,
            &q,
            &r,
            Some(&DMatrix::zeros(2, 2)),
            &CareSettings::default(),
        ),
        "N",
    );
    dim(
        care(
            &a,
            &b,
            &q,
            &r,
            Some(&n),
            &CareSettings {
                warm_start: Some(DMatrix::zeros(3, 3).clone()),
                ..CareSettings::default()
            },
        ),
        "initial X",
    );
    dim(
        care_lyap_from(
            &a,
            &b,
            &q,
            &r,
            Some(&n),
            &q,
            Some(&DMatrix::zeros(3, 3)),
            &CareSettings::default(),
            &mut Workspace::new(),
        ),
        "initial X",
    );
    // lyap: A not square or empty, W of the wrong shape.
    dim(
        lyap(&DMatrix::zeros(2, 3), &q, &LyapSettings::default()),
        "A",
    );
    dim(
        lyap(
            &DMatrix::zeros(0, 0),
            &DMatrix::zeros(0, 0),
            &LyapSettings::default(),
        ),
        "A",
    );
    dim(
        lyap(
            &stable(),
            &DMatrix::identity(3, 3),
            &LyapSettings::default(),
        ),
        "W",
    );
    dim(
        lyap(&stable(), &DMatrix::zeros(2, 1), &LyapSettings::default()),
        "W",
    );
    // lyap_transient: A, W, P0.
    let t = [0.0, 1.0];
    dim(lyap_transient(&DMatrix::zeros(1, 2), &q, &q, &t), "A");
    dim(
        lyap_transient(&stable(), &DMatrix::identity(3, 3), &q, &t),
        "W",
    );
    dim(
        lyap_transient(&stable(), &q, &DMatrix::identity(1, 1), &t),
        "P0",
    );
    // The message names the shapes.
    let e = care(
        &a,
        &DMatrix::zeros(3, 1),
        &q,
        &r,
        None,
        &CareSettings::default(),
    )
    .expect_err("B has 3 rows");
    let text = e.to_string();
    assert!(
        text.contains('B') && text.contains("3x1"),
        "message: {text}"
    );
}

/// Puts `value` at `(i, j)` of a copy of `mat` (and at `(j, i)`, to keep it symmetric).
fn with(mat: &DMatrix<f64>, i: usize, j: usize, value: f64) -> DMatrix<f64> {
    let mut out = mat.clone();
    out[(i, j)] = value;
    out[(j, i)] = value;
    out
}

#[test]
fn non_finite_inputs() {
    let [a, b, q, r, n] = good();
    fn check<T: std::fmt::Debug>(res: Result<T, SolverError>, want: &str, bad: f64) {
        assert!(
            matches!(&res, Err(SolverError::NonFinite { name, value, .. })
                if *name == want && (value == &bad || (value.is_nan() && bad.is_nan()))),
            "expected NonFinite in {want} ({bad}), got {res:?}"
        );
    }
    let settings = CareSettings::default();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut ab = a.clone();
        ab[(0, 1)] = bad;
        check(
            care(&ab, &b, &q, &r, Some(&n), &CareSettings::default()),
            "A",
            bad,
        );
        let mut bb = b.clone();
        bb[(1, 0)] = bad;
        check(
            care(&a, &bb, &q, &r, Some(&n), &CareSettings::default()),
            "B",
            bad,
        );
        check(
            care(
                &a,
                &b,
                &with(&q, 0, 1, bad),
                &r,
                Some(&n),
                &CareSettings::default(),
            ),
            "Q",
            bad,
        );
        check(
            care(
                &a,
                &b,
                &with(&q, 1, 1, bad),
                &r,
                Some(&n),
                &CareSettings::default(),
            ),
            "Q",
            bad,
        );
        check(
            care(
                &a,
                &b,
                &q,
                &m(1, 1, &[bad]),
                Some(&n),
                &CareSettings::default(),
            ),
            "R",
            bad,
        );
        let mut nb = n.clone();
        nb[(1, 0)] = bad;
        check(
            care(&a, &b, &q, &r, Some(&nb), &CareSettings::default()),
            "N",
            bad,
        );
        let x0 = with(&DMatrix::identity(2, 2), 0, 0, bad);
        check(
            care(
                &a,
                &b,
                &q,
                &r,
                None,
                &CareSettings {
                    warm_start: Some(x0.clone()),
                    ..settings.clone()
                },
            ),
            "initial X",
            bad,
        );

        let mut sb = stable();
        sb[(1, 0)] = bad;
        check(lyap(&sb, &q, &LyapSettings::default()), "A", bad);
        check(
            lyap(&stable(), &with(&q, 1, 0, bad), &LyapSettings::default()),
            "W",
            bad,
        );

        let t = [0.5];
        check(lyap_transient(&sb, &q, &q, &t), "A", bad);
        check(
            lyap_transient(&stable(), &with(&q, 0, 0, bad), &q, &t),
            "W",
            bad,
        );
        check(
            lyap_transient(&stable(), &q, &with(&q, 0, 1, bad), &t),
            "P0",
            bad,
        );
    }
}

#[test]
fn not_symmetric() {
    let [a, b, _, r, _] = good();
    fn check<T: std::fmt::Debug>(res: Result<T, SolverError>, want: &str) {
        assert!(
            matches!(&res, Err(SolverError::NotSymmetric { name, asymmetry })
                if *name == want && *asymmetry > 1e-10 && asymmetry.is_finite()),
            "expected NotSymmetric for {want}, got {res:?}"
        );
    }
    let q = m(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    check(care(&a, &b, &q, &r, None, &CareSettings::default()), "Q");
    let b2 = m(2, 2, &[0.0, 1.0, 1.0, 0.0]);
    let r2 = m(2, 2, &[2.0, 0.3, 0.2, 2.0]);
    check(
        care(
            &a,
            &b2,
            &DMatrix::identity(2, 2),
            &r2,
            None,
            &CareSettings::default(),
        ),
        "R",
    );
    check(lyap(&stable(), &q, &LyapSettings::default()), "W");
    check(
        lyap_transient(&stable(), &q, &DMatrix::zeros(2, 2), &[1.0]),
        "W",
    );
    check(
        lyap_transient(&stable(), &DMatrix::identity(2, 2), &q, &[1.0]),
        "P0",
    );
    // An asymmetry within the tolerance is accepted.
    let nearly = m(2, 2, &[1.0, 0.5, 0.5 + 1e-13, 1.0]);
    assert!(care(&a, &b, &nearly, &r, None, &CareSettings::default()).is_ok());
    assert!(lyap(&stable(), &nearly, &LyapSettings::default()).is_ok());
}

#[test]
fn r_not_positive_definite() {
    let [a, b, q, _, _] = good();
    let res = care(
        &a,
        &b,
        &q,
        &m(1, 1, &[-1.0]),
        None,
        &CareSettings::default(),
    );
    assert!(
        matches!(res, Err(SolverError::RNotPositiveDefinite { min_eigenvalue }) if min_eigenvalue == -1.0),
        "{res:?}"
    );
    assert!(matches!(
        care(&a, &b, &q, &m(1, 1, &[0.0]), None, &CareSettings::default()),
        Err(SolverError::RNotPositiveDefinite { min_eigenvalue }) if min_eigenvalue == 0.0
    ));
    // A singular 2x2 R (rank one) and an indefinite one.
    let b2 = DMatrix::identity(2, 2);
    for (r2, min) in [
        (m(2, 2, &[1.0, 1.0, 1.0, 1.0]), 0.0),
        (m(2, 2, &[1.0, 2.0, 2.0, 1.0]), -1.0),
    ] {
        let res = care(&a, &b2, &q, &r2, None, &CareSettings::default());
        assert!(
            matches!(res, Err(SolverError::RNotPositiveDefinite { min_eigenvalue })
                if (min_eigenvalue - min).abs() <= 1e-14),
            "R = {r2}: {res:?}"
        );
    }
}

#[test]
fn q_not_positive_semidefinite() {
    let [a, b, _, r, _] = good();
    // Q itself indefinite.
    let q = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let res = care(&a, &b, &q, &r, None, &CareSettings::default());
    assert!(
        matches!(res, Err(SolverError::QNotPositiveSemidefinite { min_eigenvalue, tolerance })
            if (min_eigenvalue + 1.0).abs() <= 1e-14 && tolerance > 0.0 && tolerance < 1e-6),
        "{res:?}"
    );
    // Q = I is PSD, but Q - N R^-1 N' = diag(1 - 4, 1) is not.
    let n = m(2, 1, &[2.0, 0.0]);
    let res = care(
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &r,
        Some(&n),
        &CareSettings::default(),
    );
    assert!(
        matches!(res, Err(SolverError::QNotPositiveSemidefinite { min_eigenvalue, .. })
            if (min_eigenvalue + 3.0).abs() <= 1e-14),
        "{res:?}"
    );
    // At the boundary (Q - N R^-1 N' singular PSD) it is accepted.
    let n = m(2, 1, &[1.0, 0.0]);
    assert!(care(
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &r,
        Some(&n),
        &CareSettings::default()
    )
    .is_ok());
    // With require_psd_q = false the indefinite Q = diag(1, -1/2) is admitted; for the
    // double integrator it has the stabilizing solution X = [[s, 1], [1, s]], s = sqrt(3/2)
    // (from -x12^2 + 1 = 0, x11 = x12 x22 and 2 x12 - x22^2 - 1/2 = 0).
    let settings = CareSettings {
        require_psd_q: false,
        ..CareSettings::default()
    };
    let q = m(2, 2, &[1.0, 0.0, 0.0, -0.5]);
    let sol = care(&a, &b, &q, &r, None, &settings).expect("indefinite Q admitted");
    let s = 1.5_f64.sqrt();
    assert!(
        (&sol.x - m(2, 2, &[s, 1.0, 1.0, s])).norm() <= 1e-14,
        "X = {}",
        sol.x
    );
}

/// `A` is not stabilizable: a mode with `Re >= 0` is not reached by `B`.
fn assert_unstabilizable(res: Result<Care, SolverError>, re_want: f64, im_want: f64) {
    assert!(
        matches!(&res, Err(SolverError::NoStabilizingSolution {
            cause: NoStabilizingCause::Unstabilizable { re, im },
        }) if (re - re_want).abs() <= 1e-12 && (im.abs() - im_want).abs() <= 1e-12),
        "expected Unstabilizable at {re_want}+-{im_want}i, got {res:?}"
    );
}

/// The Hamiltonian has an eigenvalue on the imaginary axis at `+-i im_want`.
fn assert_axis(res: Result<Care, SolverError>, im_want: f64) {
    assert!(
        matches!(&res, Err(SolverError::NoStabilizingSolution {
            cause: NoStabilizingCause::ImaginaryAxisEigenvalue { re, im },
        }) if re.abs() <= 1e-8 && (im.abs() - im_want).abs() <= 1e-6),
        "expected ImaginaryAxisEigenvalue at +-{im_want}i, got {res:?}"
    );
}

#[test]
fn unstabilizable() {
    let r = m(1, 1, &[1.0]);
    let i2 = DMatrix::identity(2, 2);
    // An unstable mode at 1 that B does not reach.
    let a = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    assert_unstabilizable(
        care(&a, &b, &i2, &r, None, &CareSettings::default()),
        1.0,
        0.0,
    );
    // The same after an orthogonal change of coordinates.
    let u = rotation(0.7);
    assert_unstabilizable(
        care(
            &(&u * &a * u.transpose()),
            &(&u * &b),
            &i2,
            &r,
            None,
            &CareSettings::default(),
        ),
        1.0,
        0.0,
    );
    // A mode exactly at 0 that B does not reach (Q sees it).
    let a0 = m(2, 2, &[0.0, 0.0, 0.0, -1.0]);
    assert_unstabilizable(
        care(&a0, &b, &i2, &r, None, &CareSettings::default()),
        0.0,
        0.0,
    );
    // With a cross term (the reduced A - B R^-1 N' keeps the unreached mode).
    let n = m(2, 1, &[0.0, 0.5]);
    assert_unstabilizable(
        care(&a0, &b, &i2, &r, Some(&n), &CareSettings::default()),
        0.0,
        0.0,
    );
    // An unreached unstable complex pair (1 +- 2i) next to a controllable mode.
    let mut a3 = DMatrix::zeros(3, 3);
    a3.view_mut((0, 0), (2, 2))
        .copy_from(&m(2, 2, &[1.0, 2.0, -2.0, 1.0]));
    a3[(2, 2)] = 0.5;
    let b3 = m(3, 1, &[0.0, 0.0, 1.0]);
    assert_unstabilizable(
        care(
            &a3,
            &b3,
            &DMatrix::identity(3, 3),
            &r,
            None,
            &CareSettings::default(),
        ),
        1.0,
        2.0,
    );
    // B = 0 with an unstable A.
    let res = care(
        &m(1, 1, &[0.3]),
        &m(1, 1, &[0.0]),
        &m(1, 1, &[1.0]),
        &r,
        None,
        &CareSettings::default(),
    );
    assert_unstabilizable(res, 0.3, 0.0);
}

#[test]
fn imaginary_axis_eigenvalue() {
    let r = m(1, 1, &[1.0]);
    // An undamped oscillator (modes +-i), controllable, with Q = 0: the modes on the axis
    // are not seen by Q, so the Hamiltonian has eigenvalues +-i (twice).
    let a = m(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    assert_axis(
        care(
            &a,
            &b,
            &DMatrix::zeros(2, 2),
            &r,
            None,
            &CareSettings::default(),
        ),
        1.0,
    );
    // A controllable integrator (mode at 0) that Q does not see.
    assert_axis(
        care(
            &m(1, 1, &[0.0]),
            &m(1, 1, &[1.0]),
            &m(1, 1, &[0.0]),
            &r,
            None,
            &CareSettings::default(),
        ),
        0.0,
    );
    // The oscillator next to a stable mode, Q seeing only that mode.
    let mut a3 = DMatrix::zeros(3, 3);
    a3.view_mut((0, 0), (2, 2)).copy_from(&a);
    a3[(2, 2)] = -1.0;
    let b3 = m(3, 1, &[0.0, 1.0, 1.0]);
    let mut q3 = DMatrix::zeros(3, 3);
    q3[(2, 2)] = 1.0;
    assert_axis(care(&a3, &b3, &q3, &r, None, &CareSettings::default()), 1.0);
}

#[test]
fn not_stable() {
    let w = DMatrix::identity(2, 2);
    let check = |a: &DMatrix<f64>, re_want: f64, im_want: f64| {
        let res = lyap(a, &w, &LyapSettings::default());
        assert!(
            matches!(res, Err(SolverError::NotStable { re, im })
                if (re - re_want).abs() <= 1e-12 && (im.abs() - im_want).abs() <= 1e-12),
            "expected NotStable at {re_want}+-{im_want}i for A = {a}, got {res:?}"
        );
    };
    // An unstable real mode, an eigenvalue exactly at 0, a pair on the axis, an unstable
    // complex pair.
    check(&m(2, 2, &[0.5, 1.0, 0.0, -2.0]), 0.5, 0.0);
    check(&m(2, 2, &[0.0, 1.0, 0.0, -1.0]), 0.0, 0.0);
    check(&m(2, 2, &[0.0, 1.0, -1.0, 0.0]), 0.0, 1.0);
    check(&m(2, 2, &[0.1, 3.0, -3.0, 0.1]), 0.1, 3.0);
    let res = lyap(&m(1, 1, &[0.0]), &m(1, 1, &[1.0]), &LyapSettings::default());
    assert!(
        matches!(res, Err(SolverError::NotStable { re, im }) if re == 0.0 && im == 0.0),
        "{res:?}"
    );
}

#[test]
fn singular_lyapunov() {
    let settings = LyapSettings {
        require_stable: false,
        ..LyapSettings::default()
    };
    let w = DMatrix::identity(2, 2);
    // With A triangular, the two eigenvalues named (1x1 blocks of the Schur form) sum to
    // zero.
    let check = |a: &DMatrix<f64>| {
        let res = lyap(a, &w, &settings);
        assert!(
            matches!(res, Err(SolverError::SingularLyapunov { re_i, im_i, re_j, im_j })
                if (re_i + re_j).abs() <= 1e-12 && (im_i + im_j).abs() <= 1e-12
                    && (re_i.abs() - 1.0).abs() <= 1e-12),
            "expected SingularLyapunov for A = {a}, got {res:?}"
        );
    };
    check(&m(2, 2, &[1.0, 0.0, 0.0, -1.0]));
    check(&m(2, 2, &[-1.0, 5.0, 0.0, 1.0]));
    // Eigenvalues 1 and -1 after a rotation, and the pair +-i on the axis: the singular
    // pair lies inside one 2x2 block of the Schur form. (Only the variant is checked: the
    // eigenvalues the error names are then not the pair that sums to zero.)
    let u = rotation(0.3);
    let rotated = &u * m(2, 2, &[1.0, 0.0, 0.0, -1.0]) * u.transpose();
    for a in [rotated, m(2, 2, &[0.0, 1.0, -1.0, 0.0])] {
        let res = lyap(&a, &w, &settings);
        assert!(
            matches!(res, Err(SolverError::SingularLyapunov { .. })),
            "expected SingularLyapunov for A = {a}, got {res:?}"
        );
    }
    // Without require_stable an unstable A whose operator is regular is solved (and its
    // P satisfies the equation).
    let a = m(2, 2, &[1.0, 1.0, 0.0, 2.0]);
    let sol = lyap(&a, &w, &settings).expect("regular operator");
    let res = &a * &sol.p + &sol.p * a.transpose() + &w;
    assert!(res.norm() <= 1e-13 * sol.p.norm());
}

#[test]
fn invalid_time_grid() {
    let a = stable();
    let w = DMatrix::identity(2, 2);
    let p0 = DMatrix::zeros(2, 2);
    for times in [
        vec![1.0, 0.5],
        vec![0.0, 2.0, 1.0, 3.0],
        vec![-1.0],
        vec![-1e-300, 1.0],
        vec![f64::NAN],
        vec![0.0, f64::NAN, 1.0],
        vec![f64::INFINITY],
        vec![0.0, f64::NEG_INFINITY],
    ] {
        let res = lyap_transient(&a, &w, &p0, &times);
        assert!(
            matches!(res, Err(SolverError::InvalidTimeGrid { .. })),
            "times {times:?}: {res:?}"
        );
    }
}

fn all_finite<'a>(ms: impl IntoIterator<Item = &'a DMatrix<f64>>) -> bool {
    ms.into_iter().all(|m| m.iter().all(|v| v.is_finite()))
}

#[test]
fn ok_results_are_nan_free() {
    let [a, b, q, r, n] = good();
    let sol = care(&a, &b, &q, &r, Some(&n), &CareSettings::default())
        .expect("double integrator with cross term");
    let warm = care(
        &a,
        &b,
        &q,
        &r,
        Some(&n),
        &CareSettings {
            warm_start: Some(sol.x.clone()),
            ..CareSettings::default()
        },
    )
    .expect("warm start");
    let boundary = care(
        &a,
        &b,
        &q,
        &r,
        Some(&m(2, 1, &[1.0, 0.0])),
        &CareSettings::default(),
    )
    .expect("Q_r singular");
    let q_zero = care(
        &m(1, 1, &[-2.0]),
        &m(1, 1, &[1.0]),
        &m(1, 1, &[0.0]),
        &r,
        None,
        &CareSettings::default(),
    )
    .expect("Q = 0, stable A");
    for s in [&sol, &warm, &boundary, &q_zero] {
        assert!(all_finite([&s.x, &s.k]), "{s:?}");
        assert!(s.report.residual.is_finite());
        assert!(s
            .closed_loop_eigenvalues
            .iter()
            .all(|l| l.re.is_finite() && l.im.is_finite()));
    }
    // Q = 0 with a stable A: X = 0.
    assert_eq!(q_zero.x[(0, 0)], 0.0);

    let l = lyap(
        &stable(),
        &DMatrix::identity(2, 2),
        &LyapSettings::default(),
    )
    .expect("lyap");
    let l0 = lyap(&stable(), &DMatrix::zeros(2, 2), &LyapSettings::default()).expect("W = 0");
    for s in [&l, &l0] {
        assert!(all_finite([&s.p]) && s.report.residual.is_finite());
        assert!(s
            .eigenvalues
            .iter()
            .all(|l| l.re.is_finite() && l.im.is_finite()));
    }
    assert_eq!(l0.p, DMatrix::zeros(2, 2));

    let times = [0.0, 0.0, 1e-12, 0.5, 3.0, 30.0];
    let ps = lyap_transient(
        &stable(),
        &DMatrix::identity(2, 2),
        &DMatrix::zeros(2, 2),
        &times,
    )
    .expect("transient");
    assert!(all_finite(&ps));
    let (phi, wd) = discretize(&stable(), &DMatrix::identity(2, 2), 0.5).expect("valid");
    assert!(all_finite([&phi, &wd]));
}

#[test]
fn discretize_validates_its_input() {
    let i2 = DMatrix::identity(2, 2);
    assert!(matches!(
        discretize(&DMatrix::zeros(2, 3), &i2, 1.0),
        Err(SolverError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        discretize(&stable(), &DMatrix::identity(3, 3), 1.0),
        Err(SolverError::DimensionMismatch { .. })
    ));
    for h in [f64::NAN, f64::INFINITY, -1.0] {
        assert!(matches!(
            discretize(&stable(), &i2, h),
            Err(SolverError::InvalidSetting { name: "h", .. })
        ));
    }
    let mut bad = stable();
    bad[(0, 1)] = f64::NAN;
    assert!(matches!(
        discretize(&bad, &i2, 1.0),
        Err(SolverError::NonFinite { .. })
    ));
    // A long step of an unstable system overflows instead of returning inf.
    let unstable = DMatrix::from_row_slice(1, 1, &[5.0]);
    assert!(matches!(
        discretize(&unstable, &DMatrix::identity(1, 1), 1e3),
        Err(SolverError::Overflow { .. })
    ));
}

#[test]
fn settings_out_of_range_are_invalid_settings() {
    let a = DMatrix::from_row_slice(1, 1, &[-1.0]);
    let one = DMatrix::from_row_slice(1, 1, &[1.0]);
    for bad in [f64::NAN, -1.0, 0.0] {
        let s = LyapSettings {
            symmetry_tolerance: bad,
            ..LyapSettings::default()
        };
        assert!(matches!(
            lyap(&a, &one, &s),
            Err(SolverError::InvalidSetting {
                name: "symmetry_tolerance",
                ..
            })
        ));
        let s = LyapSettings {
            direct_condition_limit: bad,
            ..LyapSettings::default()
        };
        assert!(matches!(
            lyap(&a, &one, &s),
            Err(SolverError::InvalidSetting {
                name: "direct_condition_limit",
                ..
            })
        ));
        let s = CareSettings {
            psd_tolerance: bad,
            ..CareSettings::default()
        };
        assert!(matches!(
            care(&a, &one, &one, &one, None, &s),
            Err(SolverError::InvalidSetting {
                name: "psd_tolerance",
                ..
            })
        ));
    }
}

#[test]
fn overflow_is_an_error_not_a_nan() {
    // An unstable scalar over 800 s: exp(1600) overflows.
    let a = DMatrix::from_row_slice(1, 1, &[1.0]);
    let w = DMatrix::from_row_slice(1, 1, &[1.0]);
    let p0 = DMatrix::from_row_slice(1, 1, &[0.0]);
    assert!(matches!(
        ridelab_solver::lyap_transient(&a, &w, &p0, &[800.0]),
        Err(SolverError::Overflow { .. })
    ));
    // A long step of a stable system is fine (Van Loan on a substep, then doubling).
    let a = DMatrix::from_row_slice(1, 1, &[-1.0]);
    let p = ridelab_solver::lyap_transient(&a, &w, &p0, &[1000.0]).expect("stable");
    assert!((p[0][(0, 0)] - 0.5).abs() < 1e-14);
}

#[test]
fn singular_lyapunov_names_the_pair_that_sums_to_zero() {
    // An oscillator: eigenvalues +i and -i sit in one 2x2 Schur block.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let w = DMatrix::identity(2, 2);
    let s = LyapSettings {
        require_stable: false,
        ..LyapSettings::default()
    };
    match lyap(&a, &w, &s) {
        Err(SolverError::SingularLyapunov {
            re_i,
            im_i,
            re_j,
            im_j,
        }) => {
            assert!(
                (re_i + re_j).abs() < 1e-12 && (im_i + im_j).abs() < 1e-12,
                "{im_i} {im_j}"
            );
        }
        other => panic!("expected SingularLyapunov, got {other:?}"),
    }
}

#[test]
fn a_zero_eigenvalue_computed_slightly_negative_is_not_stable() {
    // U diag(0, -1) U' with a rotation: the zero eigenvalue comes out of the Schur form as
    // a rounding-level real part of either sign; either way the matrix is not stable and
    // the error says so (not a singular operator).
    for angle in [0.1, 0.3, 0.7, 1.1, 1.3] {
        let u = rotation(angle);
        let a = &u * m(2, 2, &[0.0, 0.0, 0.0, -1.0]) * u.transpose();
        let res = lyap(&a, &DMatrix::identity(2, 2), &LyapSettings::default());
        assert!(
            matches!(res, Err(SolverError::NotStable { re, .. }) if re.abs() < 1e-14),
            "angle {angle}: {res:?}"
        );
        // The message does not claim a non-negative real part it does not print.
        let Err(err @ SolverError::NotStable { re, .. }) = &res else {
            unreachable!("matched above")
        };
        let message = err.to_string();
        let claim = if *re >= 0.0 {
            "a non-negative real part"
        } else {
            "a real part at rounding level of zero"
        };
        assert!(message.contains(claim), "angle {angle}: {message}");
    }
}

#[test]
fn controllability_is_judged_independently_of_the_scale_of_b() {
    // Both modes are reachable (B has no zero entry); the marginal one with Q = 0 puts
    // Hamiltonian eigenvalues on the imaginary axis. The fast mode is 1e9 times larger
    // than B: a PBH test against ||A|| alone would call both modes unreachable.
    let a = m(2, 2, &[1e9, 0.0, 0.0, 0.0]);
    let b = m(2, 1, &[1.0, 1.0]);
    let q = DMatrix::zeros(2, 2);
    let r = DMatrix::identity(1, 1);
    let res = care(&a, &b, &q, &r, None, &CareSettings::default());
    assert!(
        matches!(
            res,
            Err(SolverError::NoStabilizingSolution {
                cause: NoStabilizingCause::ImaginaryAxisEigenvalue { .. }
            })
        ),
        "{res:?}"
    );
}

#[test]
fn stable_matrices_near_the_limits_are_still_solved() {
    // A large off-diagonal entry does not make a stable matrix unstable.
    let a = m(2, 2, &[-1.0, 1e15, 0.0, -1.0]);
    let sol = lyap(&a, &DMatrix::identity(2, 2), &LyapSettings::default()).expect("stable");
    assert!(sol.p.iter().all(|v| v.is_finite()));
    // A very slow stable pole (the road filter at 1e-11 m/s) is solved exactly.
    let a = m(1, 1, &[-1.5e-12]);
    let sol = lyap(&a, &DMatrix::identity(1, 1), &LyapSettings::default()).expect("stable");
    assert!((sol.p[(0, 0)] - 1.0 / 3e-12).abs() <= 1e-3 / 3e-12);
}

#[test]
fn a_schur_iteration_that_does_not_converge_is_an_error() {
    // Entries of 1e200 around a -1 diagonal: the QR sweeps' shifts and deflation tests
    // lose all precision, and the iteration limit is reached.
    let a = m(
        3,
        3,
        &[-1.0, 1e200, 0.0, -1e200, -1.0, 1e200, 0.0, -1e200, -1.0],
    );
    let res = lyap(&a, &DMatrix::identity(3, 3), &LyapSettings::default());
    assert!(
        matches!(res, Err(SolverError::SchurNotConverged { n: 3 })),
        "{res:?}"
    );
}

#[test]
fn no_stabilizing_solution_found_without_a_named_cause() {
    // A reachable, observable oscillator weighted by 1e300: the solution (about 1e150)
    // exists, but the residual of any candidate overflows, so none can be certified, and
    // neither the PBH test nor the Hamiltonian's spectrum names a cause.
    let a = m(2, 2, &[0.0, 1.0, -1.0, -1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = m(2, 2, &[1e300, 0.0, 0.0, 1e300]);
    let res = care(
        &a,
        &b,
        &q,
        &DMatrix::identity(1, 1),
        None,
        &CareSettings::default(),
    );
    assert!(
        matches!(
            res,
            Err(SolverError::NoStabilizingSolution {
                cause: NoStabilizingCause::NotFound { .. }
            })
        ),
        "{res:?}"
    );
}

/// Runs `f` on its own thread and waits at most `seconds` for its result: a solve that
/// does not return in time fails the test instead of hanging it.
fn within<T: Send + 'static>(seconds: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(std::time::Duration::from_secs(seconds)) {
        Ok(v) => v,
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => panic!("no result in {seconds} s"),
        Err(e) => panic!("the solve panicked ({e})"),
    }
}

#[test]
fn the_diagnosis_of_extremely_scaled_data_returns() {
    // The quarter car at V = 1e155 m/s (`ridelab eval --velocity 1e155`, issue 9): the road
    // pole -aV = -1.5e154 beside a hysteretic one at -9.4e-78. No candidate stabilizes, and
    // the PBH test of the diagnosis used to spin for ever in nalgebra's SVD of
    // [A - lambda I, B], which iterated without a limit.
    let f = m(
        6,
        6,
        &[
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0, //
            -7.2,
            -1.398,
            7.2,
            1.398,
            -28.8,
            0.0, //
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0, //
            72.0,
            13.98,
            -3672.0,
            -13.98,
            288.0,
            3600.0, //
            0.0,
            1.5,
            0.0,
            -1.5,
            -9.408808e-78,
            0.0, //
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            -1.4999999999999998e154,
        ],
    );
    let g = m(6, 1, &[0.0, 1e-3, 0.0, -1e-2, 0.0, 0.0]);
    let q = m(
        6,
        6,
        &[
            1.05184e3, 1.00656e1, -1.05184e3, -1.00656e1, 2.0736e2, 0.0, //
            1.00656e1, 1.954404, -1.00656e1, -1.954404, 4.02624e1, 0.0, //
            -1.05184e3, -1.00656e1, 1.105184e4, 1.00656e1, -2.0736e2, -1e4, //
            -1.00656e1, -1.954404, 1.00656e1, 1.954404, -4.02624e1, 0.0, //
            2.0736e2, 4.02624e1, -2.0736e2, -4.02624e1, 8.2944e2, 0.0, //
            0.0, 0.0, -1e4, 0.0, 0.0, 1e4,
        ],
    );
    let n = m(6, 1, &[-7.2e-3, -1.398e-3, 7.2e-3, 1.398e-3, -2.88e-2, 0.0]);
    let r = m(1, 1, &[2e-6]);
    let res = within(10, move || {
        care(&f, &g, &q, &r, Some(&n), &CareSettings::default())
    });
    assert!(
        matches!(res, Err(SolverError::NoStabilizingSolution { .. })),
        "{res:?}"
    );
}
