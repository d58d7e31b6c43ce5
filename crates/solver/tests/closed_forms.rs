//! CARE solutions checked against closed forms derived by hand: the scalar equation with
//! and without a cross term (the positive root of a quadratic), the double integrator
//! (`X = [[sqrt 3, 1], [1, sqrt 3]]`), systems with an uncontrollable stable mode whose
//! blocks of `X` follow from the reduced problem, a Sylvester equation and a Lyapunov
//! equation, and a quarter-car-shaped 6-state problem with a cross term and a road pole
//! not reached by the input, swept from `aV = 0.01` to `aV = 10`, where the solution is
//! checked by its own residual, symmetry, semi-definiteness, closed-loop stability (also by
//! a Lyapunov certificate computed with Kronecker products) and gain.

use nalgebra::DMatrix;
use ridelab_solver::{care, lyap, Care, CareSettings, LyapSettings, Status};

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

/// `A'X + XA - (XB + N) R^-1 (B'X + N') + Q`, and the norm of its largest term, computed
/// here rather than taken from the solver's report.
fn residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> f64 {
    let zero = DMatrix::zeros(b.nrows(), b.ncols());
    let n = n.unwrap_or(&zero);
    let xb_n = x * b + n;
    let rinv = r.clone().try_inverse().expect("R invertible");
    let quad = &xb_n * &rinv * xb_n.transpose();
    let lin = a.transpose() * x;
    let res = &lin + lin.transpose() - &quad + q;
    let scale = q.norm() + 2.0 * lin.norm() + quad.norm();
    res.norm() / scale.max(f64::MIN_POSITIVE)
}

/// The gain `R^-1 (B'X + N')` computed from the returned `X`.
fn gain(
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> DMatrix<f64> {
    let mut bx = b.transpose() * x;
    if let Some(n) = n {
        bx += n.transpose();
    }
    r.clone().lu().solve(&bx).expect("R invertible")
}

fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
    let err = (got - want).abs() / want.abs().max(1.0);
    assert!(
        err <= tol,
        "{what}: got {got:e}, want {want:e} (relative error {err:e} > {tol:e})"
    );
}

/// Solution of `2 a x - (b x + n)^2 / r + q = 0` with `a - b (b x + n) / r < 0`.
///
/// Times `r`: `b^2 x^2 - 2 (a r - b n) x - (q r - n^2) = 0`, so
/// `x = ((a r - b n) +- sqrt((a r - b n)^2 + b^2 (q r - n^2))) / b^2`, and the closed loop is
/// `(a r - b n - b^2 x) / r = -+ sqrt(...) / r`: the `+` root is the stabilizing one.
fn scalar_x(a: f64, b: f64, q: f64, r: f64, n: f64) -> f64 {
    let ar = a * r - b * n;
    (ar + (ar * ar + b * b * (q * r - n * n)).sqrt()) / (b * b)
}

#[test]
fn scalar_care_without_cross_term() {
    // (a, b, q, r): stable, unstable, marginal, q = 0 with an unstable a (x = 2 a r / b^2),
    // large and small weights.
    let cases = [
        (-1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (0.0, 2.0, 3.0, 0.5),
        (2.0, 1.0, 0.0, 1.0),
        (3.0, 0.5, 1e4, 1e-3),
        (-0.2, 7.0, 1e-3, 10.0),
        (-5.0, 1.0, 0.0, 1.0),
    ];
    for (a, b, q, r) in cases {
        let want = scalar_x(a, b, q, r, 0.0);
        // Without a cross term the formula is (a r + sqrt(a^2 r^2 + b^2 q r)) / b^2.
        let plain = (a * r + (a * a * r * r + b * b * q * r).sqrt()) / (b * b);
        assert_close("formula", want, plain, 1e-15);
        let sol = care(
            &m(1, 1, &[a]),
            &m(1, 1, &[b]),
            &m(1, 1, &[q]),
            &m(1, 1, &[r]),
            None,
            &CareSettings::default(),
        )
        .unwrap_or_else(|e| panic!("a={a} b={b} q={q} r={r}: {e}"));
        let tag = format!("X for a={a} b={b} q={q} r={r}");
        assert_close(&tag, sol.x[(0, 0)], want, 1e-13);
        assert_close(&tag, sol.k[(0, 0)], b * want / r, 1e-13);
        // The closed loop is -sqrt(a^2 + b^2 q / r).
        let cl = -(a * a + b * b * q / r).sqrt();
        assert_close(&tag, sol.closed_loop_eigenvalues[0].re, cl, 1e-13);
        assert_eq!(sol.closed_loop_eigenvalues[0].im, 0.0);
        assert_eq!(sol.report.status, Status::Converged);
    }
}

#[test]
fn scalar_care_with_cross_term() {
    // (a, b, q, r, n) with q r - n^2 >= 0.
    let cases = [
        (1.0, 1.0, 2.0, 1.0, 1.0),
        (-1.0, 2.0, 1.0, 1.0, -0.5),
        (0.5, -1.0, 4.0, 0.25, 1.0), // q r - n^2 = 0
        (-3.0, 0.1, 10.0, 2.0, 4.0),
        (2.0, 3.0, 1.0, 4.0, 1.5),
    ];
    for (a, b, q, r, n) in cases {
        let want = scalar_x(a, b, q, r, n);
        let nm = m(1, 1, &[n]);
        let sol = care(
            &m(1, 1, &[a]),
            &m(1, 1, &[b]),
            &m(1, 1, &[q]),
            &m(1, 1, &[r]),
            Some(&nm),
            &CareSettings::default(),
        )
        .unwrap_or_else(|e| panic!("a={a} b={b} q={q} r={r} n={n}: {e}"));
        let tag = format!("X for a={a} b={b} q={q} r={r} n={n}");
        assert_close(&tag, sol.x[(0, 0)], want, 1e-13);
        assert_close(&tag, sol.k[(0, 0)], (b * want + n) / r, 1e-13);
        let ar = a * r - b * n;
        let cl = -(ar * ar + b * b * (q * r - n * n)).sqrt() / r;
        assert_close(&tag, sol.closed_loop_eigenvalues[0].re, cl, 1e-13);
        // Independent check of the equation itself.
        let res = 2.0 * a * sol.x[(0, 0)] - (b * sol.x[(0, 0)] + n).powi(2) / r + q;
        assert!(res.abs() <= 1e-13 * (q.abs() + (2.0 * a * want).abs() + 1.0));
    }
}

#[test]
fn double_integrator() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = m(1, 1, &[1.0]);
    let s3 = 3.0_f64.sqrt();
    let want = m(2, 2, &[s3, 1.0, 1.0, s3]);
    let sol = care(&a, &b, &q, &r, None, &CareSettings::default()).expect("double integrator");
    assert!(rel(&sol.x, &want) <= 1e-14, "X = {}", sol.x);
    assert!(rel(&sol.k, &m(1, 2, &[1.0, s3])) <= 1e-14, "K = {}", sol.k);
    // Closed loop s^2 + sqrt3 s + 1: eigenvalues (-sqrt3 +- i) / 2.
    let mut eig = sol.closed_loop_eigenvalues.clone();
    eig.sort_by(|x, y| x.im.total_cmp(&y.im));
    assert_close("Re", eig[0].re, -s3 / 2.0, 1e-14);
    assert_close("Re", eig[1].re, -s3 / 2.0, 1e-14);
    assert_close("Im", eig[0].im, -0.5, 1e-14);
    assert_close("Im", eig[1].im, 0.5, 1e-14);
    assert!(sol.report.residual <= 1e-15);
}

/// Double integrator plus a stable mode at `-s` that `B` does not reach and `Q` weights
/// with `qs`: `X = diag(X_di, X_s)` with `-2 s X_s + qs = 0`.
#[test]
fn uncontrollable_stable_mode_decoupled() {
    let s3 = 3.0_f64.sqrt();
    for (s, qs) in [(2.0, 1.0), (1e-2, 3.0), (10.0, 0.0), (0.5, 1e3)] {
        let a = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -s]);
        let b = m(3, 1, &[0.0, 1.0, 0.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.0, 1.0, qs]));
        let r = m(1, 1, &[1.0]);
        let sol = care(&a, &b, &q, &r, None, &CareSettings::default())
            .unwrap_or_else(|e| panic!("s={s}: {e}"));
        let x = &sol.x;
        let x11 = x.view((0, 0), (2, 2)).into_owned();
        assert!(
            rel(&x11, &m(2, 2, &[s3, 1.0, 1.0, s3])) <= 1e-13,
            "s={s}: X = {x}"
        );
        let scale = x.norm();
        assert!(x[(0, 2)].abs() <= 1e-13 * scale && x[(1, 2)].abs() <= 1e-13 * scale);
        // The (2,2) block solves A2' X22 + X22 A2 + Q22 = 0: lyap with A = A2'.
        let want = qs / (2.0 * s);
        let l = lyap(&m(1, 1, &[-s]), &m(1, 1, &[qs]), &LyapSettings::default()).expect("lyap");
        assert_close("lyap", l.p[(0, 0)], want, 1e-15);
        assert!(
            (x[(2, 2)] - want).abs() <= 1e-12 * scale.max(want),
            "s={s}: X22 = {:e}, want {want:e}",
            x[(2, 2)]
        );
        // The uncontrollable mode stays in the closed loop.
        assert!(sol
            .closed_loop_eigenvalues
            .iter()
            .any(|l| (l.re + s).abs() <= 1e-12 * s.max(1.0) && l.im == 0.0));
        assert!(residual(&a, &b, &q, &r, None, x) <= 1e-14);
    }
}

/// An uncontrollable stable block that drives the controllable part (`A12 != 0`) and a
/// coupling weight `Q12`. With `X = [[X11, X12], [X12', X22]]` and `B = [B1; 0]`, the
/// blocks of the equation are
///
/// - (1,1): the reduced CARE of `(A11, B1, Q11, R)`, so `X11` is the double integrator's;
/// - (1,2): `(A11 - G1 X11)' X12 + X12 A22 + X11 A12 + Q12 = 0` (a Sylvester equation);
/// - (2,2): `A22' X22 + X22 A22 + (A12' X12 + X12' A12 - X12' G1 X12 + Q22) = 0`, the
///   Lyapunov equation the uncontrollable block implies.
#[test]
fn uncontrollable_stable_block_coupled_one_way() {
    let s3 = 3.0_f64.sqrt();
    let x11 = m(2, 2, &[s3, 1.0, 1.0, s3]);
    let a11 = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b1 = m(2, 1, &[0.0, 1.0]);
    let g1 = &b1 * b1.transpose();
    let acl = &a11 - &g1 * &x11;
    // A 2x2 stable uncontrollable block with complex eigenvalues -0.3 +- 2i.
    let a22 = m(2, 2, &[-0.3, 2.0, -2.0, -0.3]);
    let a12 = m(2, 2, &[1.0, -0.5, 0.25, 2.0]);
    let q12 = m(2, 2, &[0.1, 0.0, -0.2, 0.3]);
    let q22 = m(2, 2, &[2.0, 0.5, 0.5, 1.0]);

    let mut a = DMatrix::zeros(4, 4);
    a.view_mut((0, 0), (2, 2)).copy_from(&a11);
    a.view_mut((0, 2), (2, 2)).copy_from(&a12);
    a.view_mut((2, 2), (2, 2)).copy_from(&a22);
    let mut b = DMatrix::zeros(4, 1);
    b.view_mut((0, 0), (2, 1)).copy_from(&b1);
    let mut q = DMatrix::zeros(4, 4);
    q.view_mut((0, 0), (2, 2))
        .copy_from(&DMatrix::identity(2, 2));
    q.view_mut((0, 2), (2, 2)).copy_from(&q12);
    q.view_mut((2, 0), (2, 2)).copy_from(&q12.transpose());
    q.view_mut((2, 2), (2, 2)).copy_from(&q22);
    let r = m(1, 1, &[1.0]);

    // Sylvester equation by Kronecker products (column-major vec):
    // vec(F' X12 + X12 A22) = (I (x) F' + A22' (x) I) vec(X12).
    let f_t = acl.transpose();
    let i2 = DMatrix::<f64>::identity(2, 2);
    let op = i2.kronecker(&f_t) + a22.transpose().kronecker(&i2);
    let rhs = -(&x11 * &a12 + &q12);
    let v = op
        .lu()
        .solve(&DMatrix::from_column_slice(4, 1, rhs.as_slice()))
        .expect("Sylvester solvable");
    let x12 = DMatrix::from_column_slice(2, 2, v.as_slice());
    let w22 = a12.transpose() * &x12 + x12.transpose() * &a12 - x12.transpose() * &g1 * &x12 + &q22;
    let x22 = lyap(&a22.transpose(), &w22, &LyapSettings::default())
        .expect("lyap")
        .p;

    // Q is positive definite (so the problem is in the solver's domain).
    assert!(q.symmetric_eigenvalues().min() > 0.0);
    let sol = care(&a, &b, &q, &r, None, &CareSettings::default()).expect("coupled block");
    let x = &sol.x;
    assert!(
        rel(&x.view((0, 0), (2, 2)).into_owned(), &x11) <= 1e-13,
        "X = {x}"
    );
    assert!(
        rel(&x.view((0, 2), (2, 2)).into_owned(), &x12) <= 1e-12,
        "X = {x}"
    );
    assert!(
        rel(&x.view((2, 2), (2, 2)).into_owned(), &x22) <= 1e-12,
        "X = {x}"
    );
    assert!(residual(&a, &b, &q, &r, None, x) <= 1e-14);
    // Closed loop: the double integrator's and the block's eigenvalues.
    let mut re: Vec<f64> = sol.closed_loop_eigenvalues.iter().map(|l| l.re).collect();
    re.sort_by(f64::total_cmp);
    for (got, want) in re.iter().zip([-s3 / 2.0, -s3 / 2.0, -0.3, -0.3]) {
        assert_close("closed-loop Re", *got, want, 1e-12);
    }
}

/// A quarter car with a Maxwell element and an active force `u` between body and wheel,
/// driven by a road velocity that is first-order filtered white noise:
///
/// `x = [zs - zu, zu - zr, zs', zu', y, zr']`, `y` the deflection of the Maxwell spring,
/// `zr'' = -aV zr' + w`. The cost weighs suspension and tire deflection and the body
/// acceleration `zs'' = (c'x + u) / ms`, which gives `Q = diag + c c'/ms^2`,
/// `N = c / ms^2`, `R = r + 1 / ms^2` (so `Q - N R^-1 N'` is PSD).
fn quarter_car(av: f64) -> [DMatrix<f64>; 5] {
    let (ms, mu) = (250.0, 35.0);
    let (ks, cs, kt, ct) = (16_000.0, 1_000.0, 160_000.0, 50.0);
    let (kb, cb) = (8_000.0, 2_000.0);
    let c = [-ks, 0.0, -cs, cs, -kb, 0.0];
    #[rustfmt::skip]
    let a = m(6, 6, &[
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0, -1.0,
        c[0] / ms, 0.0, c[2] / ms, c[3] / ms, c[4] / ms, 0.0,
        ks / mu, -kt / mu, cs / mu, -(cs + ct) / mu, kb / mu, ct / mu,
        0.0, 0.0, 1.0, -1.0, -kb / cb, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, -av,
    ]);
    let b = m(6, 1, &[0.0, 0.0, 1.0 / ms, -1.0 / mu, 0.0, 0.0]);
    let cv = DMatrix::from_column_slice(6, 1, &c);
    let (rho1, rho2, rw) = (1e4, 1e5, 1e-6);
    let mut q = &cv * cv.transpose() / (ms * ms);
    q[(0, 0)] += rho1;
    q[(1, 1)] += rho2;
    let n = &cv / (ms * ms);
    let r = m(1, 1, &[rw + 1.0 / (ms * ms)]);
    [a, b, q, r, n]
}

fn check_quarter_car(av: f64, sol: &Care, sys: &[DMatrix<f64>; 5]) {
    let [a, b, q, r, n] = sys;
    let x = &sol.x;
    let tag = format!("aV = {av}");
    assert!(
        sol.report.residual <= 1e-11,
        "{tag}: report residual {:e}",
        sol.report.residual
    );
    let own = residual(a, b, q, r, Some(n), x);
    assert!(own <= 1e-11, "{tag}: own residual {own:e}");
    let asym = (x - x.transpose()).norm() / x.norm();
    assert!(asym <= 1e-14, "{tag}: asymmetry {asym:e}");
    let min = x.clone().symmetric_eigenvalues().min();
    assert!(
        min >= -1e-10 * x.norm(),
        "{tag}: min eigenvalue {min:e}, ||X|| {:e}",
        x.norm()
    );
    assert!(
        sol.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0),
        "{tag}"
    );
    assert_eq!(sol.closed_loop_eigenvalues.len(), 6);
    // The road pole is not reached by u and stays in the closed loop.
    assert!(
        sol.closed_loop_eigenvalues
            .iter()
            .any(|l| (l.re + av).abs() <= 1e-9 * av.max(1.0) && l.im.abs() <= 1e-9),
        "{tag}: road pole missing from {:?}",
        sol.closed_loop_eigenvalues
    );
    // Independently of the returned eigenvalues: (A - BK)' P + P (A - BK) + I = 0, solved
    // by Kronecker products, has a positive definite solution iff A - BK is stable.
    let acl = (a - b * &sol.k).transpose();
    let i6 = DMatrix::<f64>::identity(6, 6);
    let op = i6.kronecker(&acl) + acl.kronecker(&i6);
    let rhs = -DMatrix::from_column_slice(36, 1, i6.as_slice());
    let cert = op.lu().solve(&rhs).expect("closed-loop operator regular");
    let cert = DMatrix::from_column_slice(6, 6, cert.as_slice());
    let cert = (&cert + cert.transpose()) * 0.5;
    assert!(
        cert.cholesky().is_some(),
        "{tag}: closed loop has no Lyapunov certificate"
    );
    let k = gain(b, r, Some(n), x);
    assert!(rel(&sol.k, &k) <= 1e-12, "{tag}: K = {}, want {k}", sol.k);
}

#[test]
fn quarter_car_with_cross_term_and_road_pole() {
    for av in [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0] {
        let sys = quarter_car(av);
        let [a, b, q, r, n] = &sys;
        let sol = care(a, b, q, r, Some(n), &CareSettings::default())
            .unwrap_or_else(|e| panic!("aV = {av}: {e}"));
        check_quarter_car(av, &sol, &sys);
        assert_eq!(sol.report.status, Status::Converged);
    }
}

/// The open-loop quarter car is stable; its stationary covariance exists (a sanity check on
/// the model, with the road noise entering the last state only).
#[test]
fn quarter_car_open_loop_is_stable() {
    for av in [0.01, 10.0] {
        let [a, ..] = quarter_car(av);
        let mut w = DMatrix::zeros(6, 6);
        w[(5, 5)] = 1.0;
        let l = lyap(&a, &w, &LyapSettings::default()).unwrap_or_else(|e| panic!("aV = {av}: {e}"));
        assert!(l.eigenvalues.iter().all(|l| l.re < 0.0));
        // The road velocity's variance is 1 / (2 aV).
        assert_close("var zr'", l.p[(5, 5)], 1.0 / (2.0 * av), 1e-10);
    }
}
