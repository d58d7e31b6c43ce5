//! The continuous-time algebraic Riccati equation with a cross term,
//!
//! ```text
//! A'X + XA - (XB + N) R^-1 (B'X + N') + Q = 0,   K = R^-1 (B'X + N'),
//! ```
//!
//! solved for the stabilizing `X` (every eigenvalue of `A - B K` in the open left half
//! plane). The cross term is removed first (`A_r = A - B R^-1 N'`, `Q_r = Q - N R^-1 N'`,
//! `G = B R^-1 B'`), giving `A_r'X + X A_r - X G X + Q_r = 0`.
//!
//! Method: the matrix sign function of the Hamiltonian `H = [A_r, -G; -Q_r, -A_r']` with
//! determinant scaling gives the stable invariant subspace `[I; X]` without an ordered
//! Schur form; its least-squares solution is then refined by Newton-Kleinman steps with
//! exact line search, which drive the residual to rounding level and repair what the sign
//! iteration loses on badly conditioned problems; a warm start always gets at least one
//! Newton step, and a step larger than 1e-7 relative is followed by another, because the
//! CAREX residual can be at rounding level while `X` is still wrong in its 9th digit.
//! Uncontrollable stable modes (the road pole of the quarter car) need no special care:
//! they are eigenvalues of `H` off the imaginary axis. A problem whose solution is large against the data is symplectically
//! rescaled (`X = D X_s D`) before it is solved.
//!
//! ## Reference
//!
//! - J. D. Roberts, "Linear model reduction and solution of the algebraic Riccati equation
//!   by use of the sign function", Int. J. Control 32(4), 1980.
//! - R. Byers, "Solving the algebraic Riccati equation with the matrix sign function",
//!   Linear Algebra Appl. 85, 1987 (determinant scaling).
//! - D. L. Kleinman, "On an iterative technique for Riccati equation computations", IEEE
//!   TAC 13(1), 1968.
//! - P. Benner and R. Byers, "An exact line search method for solving generalized
//!   continuous-time algebraic Riccati equations", IEEE TAC 43(1), 1998.

use nalgebra::{Complex, DMatrix};

use crate::check;
use crate::fixed::{self, ORDER};
use crate::lyap::{RealSchur, Status};
use crate::schur::sweep_limit;
use crate::{Kernel, Lyap, LyapSettings, NoStabilizingCause, SolverError};

/// Settings of [`care_with`]; the defaults suit problems of any size.
#[derive(Debug, Clone, PartialEq)]
pub struct CareSettings {
    /// Relative asymmetry of `Q` and `R` that is accepted (default 1e-10).
    pub symmetry_tolerance: f64,
    /// `Q - N R^-1 N'` may have eigenvalues down to `-psd_tolerance * max(||Q||_1, 1)`
    /// (default 1e-10).
    pub psd_tolerance: f64,
    /// Refuse an indefinite `Q - N R^-1 N'` (default true). Benchmark collections contain
    /// indefinite problems that still have a stabilizing solution; `false` admits them.
    pub require_psd_q: bool,
    /// Relative change of the sign iterate at which it has converged (default 1e-12).
    pub sign_tolerance: f64,
    /// Iteration limit of the sign function (default 100).
    pub sign_max_iterations: usize,
    /// Limit of Newton-Kleinman refinement steps (default 50; a warm start may need them).
    pub newton_max_iterations: usize,
    /// Relative residual at or below which the result is `Converged` (default 1e-10).
    pub residual_tolerance: f64,
}

impl Default for CareSettings {
    fn default() -> Self {
        Self {
            symmetry_tolerance: 1e-10,
            psd_tolerance: 1e-10,
            require_psd_q: true,
            sign_tolerance: 1e-12,
            sign_max_iterations: 100,
            newton_max_iterations: 50,
            residual_tolerance: 1e-10,
        }
    }
}

/// What a Riccati solve did and how good its answer is.
#[derive(Debug, Clone, PartialEq)]
pub struct CareReport {
    /// `Converged` when the relative residual is at most the settings' tolerance.
    pub status: Status,
    /// `||Res||_1 / (||Q_r||_1 + 2 ||A_r||_1 ||X||_1 + ||G||_1 ||X||_1^2)` (the CAREX measure).
    pub residual: f64,
    /// Sign iterations plus Newton steps.
    pub iterations: usize,
    pub sign_iterations: usize,
    pub newton_iterations: usize,
    /// Whether the problem was rescaled before it was solved.
    pub scaled: bool,
}

/// The stabilizing solution of the Riccati equation.
#[derive(Debug, Clone, PartialEq)]
pub struct Care {
    /// The symmetric positive semi-definite stabilizing solution.
    pub x: DMatrix<f64>,
    /// The optimal gain `K = R^-1 (B'X + N')` (`u = -K x`).
    pub k: DMatrix<f64>,
    /// The eigenvalues of `A - B K`, all with negative real parts.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    pub report: CareReport,
}

/// Solves the CARE with the default settings. `n` is the cross term (`None`: zero).
///
/// # Errors
///
/// See [`SolverError`]: dimension mismatch, non-finite or non-symmetric input, `R` not
/// positive definite, `Q - N R^-1 N'` not positive semi-definite, no stabilizing solution.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<Care, SolverError> {
    care_with(a, b, q, r, n, &CareSettings::default(), None)
}

/// [`care`] with explicit settings and an optional warm start: a stabilizing guess of `X`
/// (for instance the solution of a nearby problem) is refined by Newton-Kleinman alone,
/// which is several times faster than the sign function. A guess that does not stabilize
/// is ignored.
///
/// # Errors
///
/// As [`care`].
pub fn care_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
) -> Result<Care, SolverError> {
    solve(a, b, q, r, n, settings, initial, Kernel::Auto).map(|(sol, _)| sol)
}

/// [`care_with`] on a chosen [`Kernel`]: `Kernel::Dynamic` always takes the general path,
/// which the fixed-size path is checked and benchmarked against.
///
/// # Errors
///
/// As [`care`].
#[allow(clippy::too_many_arguments)] // the equation's five matrices, settings, start, kernel
pub fn care_with_kernel(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
    kernel: Kernel,
) -> Result<Care, SolverError> {
    solve(a, b, q, r, n, settings, initial, kernel).map(|(sol, _)| sol)
}

/// The Riccati solution and the stationary covariance of its optimal closed loop,
///
/// ```text
/// (A - B K) P + P (A - B K)' + W = 0,
/// ```
///
/// the pair the equivalent-linearization loop needs at every pass. On the fixed-size path
/// one real Schur form of the closed loop serves the Newton step's convergence test, the
/// closed-loop eigenvalues and the covariance; otherwise this is [`care_with`] followed by
/// [`lyap_with`](crate::lyap_with). `W` is checked as `lyap` checks it, with the tolerances
/// of `settings`; the `Lyap` report's residual is that of `lyap`.
///
/// # Errors
///
/// As [`care`], and as [`lyap`](crate::lyap) for `W` (shape, finiteness, symmetry).
#[allow(clippy::too_many_arguments)] // the equation's five matrices, W, settings, start
pub fn care_lyap_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    w: &DMatrix<f64>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
) -> Result<(Care, Lyap), SolverError> {
    let nx = check::square("A", a)?;
    check::shape("W", w, nx, nx)?;
    check::finite("W", w)?;
    check::symmetric("W", w, settings.symmetry_tolerance)?;
    let (sol, schur) = solve(a, b, q, r, n, settings, initial, Kernel::Auto)?;
    let closed = a - b * &sol.k;
    let lyap_settings = LyapSettings {
        require_stable: true,
        symmetry_tolerance: settings.symmetry_tolerance,
        residual_tolerance: settings.residual_tolerance,
    };
    let fast = schur.and_then(|schur| {
        let af = fixed::load::<ORDER>(&closed);
        crate::lyap::solve_on_schur(&schur, &af, w, lyap_settings.residual_tolerance)
    });
    let cov = match fast {
        Some(cov) => cov,
        None => crate::lyap::lyap_with(&closed, w, &lyap_settings)?,
    };
    Ok((sol, cov))
}

/// The Riccati solve behind [`care_with_kernel`]; on the fixed-size path it also returns
/// the Schur form of the closed loop `A - B K`.
#[allow(clippy::too_many_arguments)]
fn solve(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
    kernel: Kernel,
) -> Result<(Care, Option<fixed::Schur<ORDER>>), SolverError> {
    for (name, value) in [
        ("symmetry_tolerance", settings.symmetry_tolerance),
        ("psd_tolerance", settings.psd_tolerance),
        ("sign_tolerance", settings.sign_tolerance),
        ("residual_tolerance", settings.residual_tolerance),
    ] {
        check::positive_setting(name, value)?;
    }
    let nx = check::square("A", a)?;
    if b.nrows() != nx || b.ncols() == 0 {
        return Err(SolverError::DimensionMismatch {
            name: "B",
            rows: b.nrows(),
            cols: b.ncols(),
            expected: format!("{nx}xm with m >= 1"),
        });
    }
    let nu = b.ncols();
    check::shape("Q", q, nx, nx)?;
    check::shape("R", r, nu, nu)?;
    if let Some(n) = n {
        check::shape("N", n, nx, nu)?;
    }
    for (name, m) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        check::finite(name, m)?;
    }
    if let Some(n) = n {
        check::finite("N", n)?;
    }
    if let Some(x0) = initial {
        check::shape("initial X", x0, nx, nx)?;
        check::finite("initial X", x0)?;
    }
    check::symmetric("Q", q, settings.symmetry_tolerance)?;
    check::symmetric("R", r, settings.symmetry_tolerance)?;
    if kernel != Kernel::Dynamic && nx == ORDER && nu == 1 {
        if let Some(solved) = solve_fixed(a, b, q, r[(0, 0)], n, settings, initial) {
            return Ok(solved);
        }
    }

    let chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| SolverError::RNotPositiveDefinite {
            min_eigenvalue: min_symmetric_eigenvalue(r),
        })?;
    let rinv_bt = chol.solve(&b.transpose());
    let mut g = b * &rinv_bt;
    check::symmetrize(&mut g);
    let (ar, qr) = match n {
        Some(n) => {
            let rinv_nt = chol.solve(&n.transpose());
            let mut qr = q - n * &rinv_nt;
            check::symmetrize(&mut qr);
            (a - b * &rinv_nt, qr)
        }
        None => {
            let mut qr = q.clone();
            check::symmetrize(&mut qr);
            (a.clone(), qr)
        }
    };
    if settings.require_psd_q {
        check_psd(&qr, settings.psd_tolerance * check::norm1(q).max(1.0))?;
    }

    let reduced = Reduced { a: ar, g, q: qr };
    let mut solved = None;
    if let Some(x0) = initial {
        solved = refine(&reduced, x0.clone(), settings, true).ok();
    }
    let (x, sign_iterations, newton_iterations, scaled) = match solved {
        Some((x, newton)) => (x, 0, newton, false),
        None => solve_cold(&reduced, b, settings)?,
    };

    // K = R^-1 (B'X + N').
    let mut bx_n = b.transpose() * &x;
    if let Some(n) = n {
        bx_n += n.transpose();
    }
    let k = chol.solve(&bx_n);
    check::no_overflow("the gain K", &k)?;
    check::no_overflow("the Riccati solution X", &x)?;
    let closed = a - b * &k;
    let schur = RealSchur::new(&closed)?;
    let residual = reduced.relative_residual(&x);
    if schur.eigenvalues.iter().any(|l| l.re >= 0.0) {
        return Err(diagnose(&reduced, b, residual));
    }
    let status = if residual <= settings.residual_tolerance {
        Status::Converged
    } else {
        Status::Inaccurate
    };
    let care = Care {
        x,
        k,
        closed_loop_eigenvalues: schur.eigenvalues,
        report: CareReport {
            status,
            residual,
            iterations: sign_iterations + newton_iterations,
            sign_iterations,
            newton_iterations,
            scaled,
        },
    };
    Ok((care, None))
}

/// The fixed-size path of [`solve`] for `n = 6`, `m = 1`: the reduction
/// `G = b b' / r`, `A_r = A - b n' / r`, `Q_r = Q - n n' / r` and its PSD check on arrays,
/// then `fixed::care`. `None` (an `r` that is not positive, a `Q_r` that fails the
/// Cholesky test, a solve that does not finish cleanly, a gain that overflows) leaves
/// everything, errors included, to the general path.
fn solve_fixed(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: f64,
    n: Option<&DMatrix<f64>>,
    settings: &CareSettings,
    initial: Option<&DMatrix<f64>>,
) -> Option<(Care, Option<fixed::Schur<ORDER>>)> {
    if !(r > 0.0 && r.is_finite()) {
        return None;
    }
    let a0 = fixed::load::<ORDER>(a);
    let q0 = fixed::load::<ORDER>(q);
    let mut bv = [0.0; ORDER];
    let mut nv = [0.0; ORDER];
    for i in 0..ORDER {
        bv[i] = b[(i, 0)];
        nv[i] = n.map_or(0.0, |n| n[(i, 0)]);
    }
    let mut fast = fixed::Reduced::<ORDER> {
        a: a0,
        g: [[0.0; ORDER]; ORDER],
        q: q0,
        a0,
        b: bv,
        n: nv,
        r,
    };
    for i in 0..ORDER {
        for j in 0..ORDER {
            fast.g[i][j] = bv[i] * (bv[j] / r);
            fast.a[i][j] -= bv[i] * (nv[j] / r);
            fast.q[i][j] -= nv[i] * (nv[j] / r);
        }
    }
    fixed::symmetrize(&mut fast.q);
    if settings.require_psd_q
        && !fixed::positive_definite_shifted(
            &fast.q,
            settings.psd_tolerance * check::norm1(q).max(1.0),
        )
    {
        return None;
    }
    let sol = fixed::care::<ORDER, { 2 * ORDER }>(&fast, settings, initial)?;
    let x = fixed::store(&sol.x);
    let k = DMatrix::from_row_slice(1, ORDER, &fast.gain(&sol.x));
    if !k.iter().all(|v| v.is_finite()) {
        return None;
    }
    // The Schur form is that of A - B K, from the same K.
    let schur = sol.closed;
    let status = if sol.residual <= settings.residual_tolerance {
        Status::Converged
    } else {
        Status::Inaccurate
    };
    let care = Care {
        x,
        k,
        closed_loop_eigenvalues: schur.eigenvalues.to_vec(),
        report: CareReport {
            status,
            residual: sol.residual,
            iterations: sol.sign_iterations + sol.newton_iterations,
            sign_iterations: sol.sign_iterations,
            newton_iterations: sol.newton_iterations,
            scaled: false,
        },
    };
    Some((care, Some(schur)))
}

/// The Riccati equation without cross term: `A'X + XA - XGX + Q = 0`.
struct Reduced {
    a: DMatrix<f64>,
    g: DMatrix<f64>,
    q: DMatrix<f64>,
}

impl Reduced {
    fn residual(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let xa = x * &self.a;
        let mut res = &xa + xa.transpose() - x * &self.g * x + &self.q;
        check::symmetrize(&mut res);
        res
    }

    fn relative_residual(&self, x: &DMatrix<f64>) -> f64 {
        let nx = check::norm1(x);
        let scale = check::norm1(&self.q)
            + 2.0 * check::norm1(&self.a) * nx
            + check::norm1(&self.g) * nx * nx;
        let res = check::norm1(&self.residual(x));
        if scale == 0.0 {
            res
        } else {
            res / scale
        }
    }

    /// `D^-1 A D`, `D^-1 G D^-1`, `D Q D` for a diagonal `D`: the problem in `X_s = D^-1 X
    /// D^-1`.
    fn scaled(&self, d: &[f64]) -> Self {
        let n = d.len();
        let mut a = self.a.clone();
        let mut g = self.g.clone();
        let mut q = self.q.clone();
        for c in 0..n {
            for r in 0..n {
                a[(r, c)] *= d[c] / d[r];
                g[(r, c)] /= d[r] * d[c];
                q[(r, c)] *= d[r] * d[c];
            }
        }
        Self { a, g, q }
    }
}

/// Sign function, then Newton refinement; rescales and tries again when the plain problem
/// is too badly scaled for the sign function.
fn solve_cold(
    p: &Reduced,
    b: &DMatrix<f64>,
    settings: &CareSettings,
) -> Result<(DMatrix<f64>, usize, usize, bool), SolverError> {
    let plain = sign_solve(p, settings).and_then(|(x, its)| {
        let (x, newton) = refine(p, x, settings, false)?;
        Ok((x, its, newton))
    });
    let good = |x: &DMatrix<f64>| p.relative_residual(x) <= settings.residual_tolerance;
    match plain {
        Ok((x, its, newton)) if good(&x) => Ok((x, its, newton, false)),
        first => {
            // A symplectic diagonal scaling that equilibrates G and Q (X_s = D^-1 X D^-1).
            let d: Vec<f64> = (0..p.a.nrows())
                .map(|i| {
                    let gi = p.g[(i, i)].abs();
                    let qi = p.q[(i, i)].abs();
                    if gi > 0.0 && qi > 0.0 {
                        (gi / qi).powf(0.25).clamp(1e-150, 1e150)
                    } else {
                        1.0
                    }
                })
                .collect();
            let ps = p.scaled(&d);
            let second = sign_solve(&ps, settings).and_then(|(xs, its)| {
                let mut x = xs;
                for c in 0..d.len() {
                    for r in 0..d.len() {
                        x[(r, c)] *= d[r] * d[c];
                    }
                }
                let (x, newton) = refine(p, x, settings, false)?;
                Ok((x, its, newton))
            });
            match (first, second) {
                (Ok(f), Ok(s)) => {
                    if p.relative_residual(&s.0) < p.relative_residual(&f.0) {
                        Ok((s.0, s.1, s.2, true))
                    } else {
                        Ok((f.0, f.1, f.2, false))
                    }
                }
                (Ok(f), Err(_)) => Ok((f.0, f.1, f.2, false)),
                (Err(_), Ok(s)) => Ok((s.0, s.1, s.2, true)),
                (Err(_), Err(_)) => Err(diagnose(p, b, f64::INFINITY)),
            }
        }
    }
}

/// Why the sign iteration or the refinement gave up; the caller diagnoses the cause.
struct Failed;

impl From<SolverError> for Failed {
    fn from(_: SolverError) -> Self {
        Failed
    }
}

/// `X` from the sign of the Hamiltonian, and the number of iterations used.
fn sign_solve(p: &Reduced, settings: &CareSettings) -> Result<(DMatrix<f64>, usize), Failed> {
    let n = p.a.nrows();
    let n2 = 2 * n;
    let mut z = DMatrix::<f64>::zeros(n2, n2);
    z.view_mut((0, 0), (n, n)).copy_from(&p.a);
    z.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    z.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    let mut iterations = 0;
    let mut converged = false;
    let mut scaling = true;
    let mut last_change = f64::INFINITY;
    while iterations < settings.sign_max_iterations {
        iterations += 1;
        let lu = z.clone().lu();
        let inv = lu.try_inverse().ok_or(Failed)?;
        // Determinant scaling |det Z|^(-1/2n), computed from the LU factors in logarithms
        // so that it neither overflows nor underflows.
        let c = if scaling {
            let u = lu.u();
            let log_det: f64 = (0..n2).map(|i| u[(i, i)].abs().ln()).sum();
            let c = (-log_det / n2 as f64).exp();
            if c.is_finite() && c > 0.0 {
                c
            } else {
                1.0
            }
        } else {
            1.0
        };
        let next = (&z * c + inv * (1.0 / c)) * 0.5;
        if !next.iter().all(|v| v.is_finite()) {
            return Err(Failed);
        }
        let change = check::norm1(&(&next - &z)) / check::norm1(&next);
        z = next;
        // Near convergence the scaling only slows the quadratic phase; far from it (or
        // when an eigenvalue near the imaginary axis has just been thrown far out) it is
        // what keeps the iteration from crawling.
        scaling = change > 1e-2;
        if change <= settings.sign_tolerance {
            converged = true;
            break;
        }
        // On an ill-conditioned Hamiltonian (eigenvalues near the imaginary axis) rounding
        // stops the quadratic convergence at a level above the tolerance: once the change
        // is small and no longer falling fast, the iterate is as good as it gets and the
        // Newton refinement takes over.
        if change <= 1e-6 && change > 0.5 * last_change {
            converged = true;
            break;
        }
        last_change = change;
    }
    if !converged {
        // A slow sign iteration means eigenvalues near the imaginary axis; the least-
        // squares X may still be refinable, so go on and let the checks decide.
        if iterations >= settings.sign_max_iterations && !z.iter().all(|v| v.is_finite()) {
            return Err(Failed);
        }
    }
    // (S + I) [I; X] = 0  =>  [S12; S22 + I] X = -[S11 + I; S21].
    let mut lhs = DMatrix::<f64>::zeros(n2, n);
    let mut rhs = DMatrix::<f64>::zeros(n2, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&z.view((n, n), (n, n)));
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, 0), (n, n)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&z.view((n, 0), (n, n)));
    for i in 0..n {
        lhs[(n + i, i)] += 1.0;
        rhs[(i, i)] += 1.0;
    }
    rhs.neg_mut();
    let qr = lhs.qr();
    qr.q_tr_mul(&mut rhs);
    let r = qr.r();
    let top = rhs.rows(0, n).into_owned();
    let mut x = r.solve_upper_triangular(&top).ok_or(Failed)?;
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Failed);
    }
    check::symmetrize(&mut x);
    Ok((x, iterations))
}

/// A Newton step larger than this (relative to `X`) is followed by one more, even when the
/// residual is already at rounding level: Newton converges quadratically, so the error
/// after a step of relative size `d` is of order `d^2`, and the CAREX residual, dominated
/// by `||G|| ||X||^2`, can be at rounding level while `X` is still wrong in its 9th digit.
pub(crate) const NEWTON_STEP_FLOOR: f64 = 1e-7;

/// Newton-Kleinman with exact line search from a stabilizing `x` (`warm`: a caller's guess
/// rather than the sign function's solution); returns the refined `X` and the steps taken.
/// Fails when `x` does not stabilize `A - G X`.
fn refine(
    p: &Reduced,
    mut x: DMatrix<f64>,
    settings: &CareSettings,
    warm: bool,
) -> Result<(DMatrix<f64>, usize), Failed> {
    let mut res = p.residual(&x);
    let mut res_norm = res.norm();
    let mut steps = 0;
    let floor = 4.0 * f64::EPSILON;
    // A guess from outside (a warm start) is not trusted to be accurate for its small
    // residual alone: it gets at least one step.
    let mut last_step = if warm { f64::INFINITY } else { 0.0 };
    while steps < settings.newton_max_iterations {
        if p.relative_residual(&x) <= floor && last_step <= NEWTON_STEP_FLOOR {
            break;
        }
        let closed_t = (&p.a - &p.g * &x).transpose();
        let schur = RealSchur::new(&closed_t)?;
        // A guess whose closed loop is clearly unstable is not near the stabilizing
        // solution; one within rounding of the imaginary axis still refines.
        let axis = 1e-6 * closed_t.norm();
        if schur.eigenvalues.iter().any(|l| l.re >= axis) {
            return Err(Failed);
        }
        // (A - G X)' D + D (A - G X) + Res(X) = 0.
        let delta = schur.solve_lyapunov(&res)?;
        let v = &delta * &p.g * &delta;
        let t = line_search(&res, &v);
        let mut x_new = &x + &delta * t;
        check::symmetrize(&mut x_new);
        let res_new = p.residual(&x_new);
        let new_norm = res_new.norm();
        if new_norm.is_nan() || new_norm >= res_norm {
            break;
        }
        steps += 1;
        let slow = new_norm > 0.5 * res_norm;
        last_step = t * delta.norm() / x_new.norm().max(f64::MIN_POSITIVE);
        x = x_new;
        res = res_new;
        res_norm = new_norm;
        if slow && steps > 3 && p.relative_residual(&x) <= settings.residual_tolerance {
            break;
        }
    }
    Ok((x, steps))
}

/// The step `t` in `[0, 2]` minimizing `||(1 - t) R - t^2 V||_F` (Benner & Byers 1998).
fn line_search(res: &DMatrix<f64>, v: &DMatrix<f64>) -> f64 {
    line_search_coefficients(res.norm_squared(), res.dot(v), v.norm_squared())
}

/// [`line_search`] from `alpha = ||R||_F^2`, `beta = <R, V>` and `gamma = ||V||_F^2`.
pub(crate) fn line_search_coefficients(alpha: f64, beta: f64, gamma: f64) -> f64 {
    let f = |t: f64| alpha * (1.0 - t).powi(2) - 2.0 * beta * (1.0 - t) * t * t + gamma * t.powi(4);
    let df = |t: f64| {
        -2.0 * alpha * (1.0 - t) - 2.0 * beta * (2.0 * t - 3.0 * t * t) + 4.0 * gamma * t.powi(3)
    };
    let ddf = |t: f64| 2.0 * alpha - 2.0 * beta * (2.0 - 6.0 * t) + 12.0 * gamma * t * t;
    let mut t = 1.0_f64;
    for _ in 0..30 {
        let h = ddf(t);
        if h.is_nan() || h <= 0.0 {
            break;
        }
        let step = df(t) / h;
        t = (t - step).clamp(0.0, 2.0);
        if step.abs() < 1e-14 {
            break;
        }
    }
    [t, 1.0, 2.0, 0.5]
        .into_iter()
        .filter(|t| *t > 0.0)
        .min_by(|x, y| f(*x).total_cmp(&f(*y)))
        .unwrap_or(1.0)
}

/// Names the reason a stabilizing solution was not found: an unstabilizable mode (PBH
/// test), an eigenvalue of the Hamiltonian on the imaginary axis, or neither.
fn diagnose(p: &Reduced, b: &DMatrix<f64>, residual: f64) -> SolverError {
    let n = p.a.nrows();
    let a_norm = p.a.norm().max(f64::MIN_POSITIVE);
    // The open-loop A of the reduced problem has the same uncontrollable modes as A.
    // Reachability does not depend on the scale of B, so B is scaled to the norm of A
    // first: otherwise a mode far larger than B would look unreachable.
    let b_norm = b.norm();
    let b = if b_norm > 0.0 {
        b * (a_norm / b_norm)
    } else {
        b.clone()
    };
    if let Ok(schur) = RealSchur::new(&p.a) {
        let ab_norm = a_norm;
        for l in &schur.eigenvalues {
            if l.re < -1e-9 * a_norm.max(1.0) {
                continue;
            }
            let mut m = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
            for c in 0..n {
                for r in 0..n {
                    m[(r, c)] = Complex::new(p.a[(r, c)], 0.0);
                }
                m[(c, c)] -= l;
            }
            for c in 0..b.ncols() {
                for r in 0..n {
                    m[(r, n + c)] = Complex::new(b[(r, c)], 0.0);
                }
            }
            // An SVD that does not converge within its limit cannot tell whether the mode
            // is reachable: the mode is left undecided (the diagnosis may end NotFound).
            let Some(svd) = m.try_svd(false, false, f64::EPSILON, sweep_limit(n + b.ncols()))
            else {
                continue;
            };
            let smin = svd
                .singular_values
                .iter()
                .fold(f64::INFINITY, |acc, s| acc.min(*s));
            if smin <= 1e-8 * ab_norm {
                return SolverError::NoStabilizingSolution {
                    cause: NoStabilizingCause::Unstabilizable { re: l.re, im: l.im },
                };
            }
        }
    }
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&p.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    if let Ok(schur) = RealSchur::new(&h) {
        let h_norm = h.norm().max(f64::MIN_POSITIVE);
        if let Some(l) = schur
            .eigenvalues
            .iter()
            .min_by(|x, y| x.re.abs().total_cmp(&y.re.abs()))
        {
            if l.re.abs() <= 1e-8 * h_norm {
                return SolverError::NoStabilizingSolution {
                    cause: NoStabilizingCause::ImaginaryAxisEigenvalue { re: l.re, im: l.im },
                };
            }
        }
    }
    SolverError::NoStabilizingSolution {
        cause: NoStabilizingCause::NotFound { residual },
    }
}

/// Fails unless the symmetric `m` has no eigenvalue below `-tol`.
fn check_psd(m: &DMatrix<f64>, tol: f64) -> Result<(), SolverError> {
    // A Cholesky factorization of the shifted matrix settles the common case cheaply.
    let n = m.nrows();
    let shifted = m + DMatrix::<f64>::identity(n, n) * tol;
    if shifted.cholesky().is_some() {
        return Ok(());
    }
    let min_eigenvalue = min_symmetric_eigenvalue(m);
    if min_eigenvalue < -tol {
        return Err(SolverError::QNotPositiveSemidefinite {
            min_eigenvalue,
            tolerance: tol,
        });
    }
    Ok(())
}

/// The smallest eigenvalue of the symmetric part of `m`, for an error message or the PSD
/// test. Should nalgebra's (bounded) QL iteration not converge, Gershgorin's lower bound
/// `min_i (m_ii - sum_j |m_ij|)` stands in: it is what the error then reports, and it
/// refuses only matrices whose Cholesky test already failed.
fn min_symmetric_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let mut s = m.clone();
    check::symmetrize(&mut s);
    let n = s.nrows();
    match s.clone().try_symmetric_eigen(f64::EPSILON, sweep_limit(n)) {
        Some(eigen) => eigen
            .eigenvalues
            .iter()
            .fold(f64::INFINITY, |acc, v| acc.min(*v)),
        None => (0..n)
            .map(|i| {
                let off: f64 = (0..n).filter(|&j| j != i).map(|j| s[(i, j)].abs()).sum();
                s[(i, i)] - off
            })
            .fold(f64::INFINITY, f64::min),
    }
}
